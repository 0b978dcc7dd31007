"""MuJoCo (MJCF) models made ready for Drake's parser, and the semantics it drops.

Drake 1.51's MuJoCo parser reads only ``.obj`` meshes, ignores ``<include>``-d
tendons, ``<equality><joint>``, contype/conaffinity and ``<contact>``, and loads
``<position>``/``<general>`` servos as PD-controlled actuators whose effort limit
is the ctrlrange. :func:`prepare_mjcf` writes, into a cache directory (never the
user's tree), a flattened copy of the model in which

- ``<include>`` elements are replaced by the included files' children;
- meshes Drake cannot read (``.stl``, ``.ply``, ...) are converted to ``.obj``
  with trimesh, once per file content (keyed by its SHA-256);
- every geom has a name (so SceneGraph geometries map back to MJCF geoms);
- joints listed in ``fixed_joints`` are removed (their bodies are welded), with
  the actuators, tendons, sensors and equalities that name them;
- every joint actuator becomes a ``<motor>`` (a torque source, gear 1) whose
  ctrlrange is the real torque limit: the user's ``torque_limits[name]``, else
  the actuator's ``forcerange`` (times gear), else the joint's
  ``actuatorfrcrange``, else (a servo ``kp (ctrl - q)``) kp times the ctrlrange
  span, else unlimited;
- optionally the whole ``<worldbody>`` is wrapped in one body at a given pose.

The semantics Drake ignores are read with MuJoCo's own compiler (the ``mujoco``
package, which resolves default classes; :mod:`drake_grasp.mjcf_semantics`) and returned in :class:`MjcfModel`:
per-geom contype/conaffinity, explicit pairs and body excludes, and couplings
(two-joint fixed tendons held at a constant length, ``<equality><tendon>``,
``<equality><joint>``). :mod:`drake_grasp.hands` turns them into Drake
collision filters and coupler constraints.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.errors import ModelError
from drake_grasp.mjcf_semantics import COUPLING_BAND_RAD, Coupling, MjcfActuator, read_semantics

__all__ = ["COUPLING_BAND_RAD", "Coupling", "MjcfActuator", "MjcfModel", "cache_dir", "convert_mesh", "prepare_mjcf",
           "require_extra", "write_atomic"]

_CACHE_ENV = "DRAKE_GRASP_CACHE"
_DRAKE_MESHES = (".obj",)
_ACTUATOR_TAGS = ("general", "motor", "position", "velocity", "intvelocity", "damper", "cylinder", "muscle")


def require_extra(module: str):
    """Imports ``module`` or raises ModelError naming the ``hands`` extra."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ModelError(
            f"third-party hand models need the optional package '{module}': "
            'pip install "drake_grasp[hands]"'
        ) from exc


def cache_dir(path: str | os.PathLike | None = None) -> Path:
    """The cache folder for converted meshes and models.

    ``path`` if given, else ``$DRAKE_GRASP_CACHE``, else ``$XDG_CACHE_HOME/drake_grasp``,
    else ``~/.cache/drake_grasp`` (an empty variable counts as unset). Created if missing; made
    absolute (the prepared model names its meshes by this path, which MuJoCo would otherwise
    resolve against the model's own folder).
    """
    if path is None:
        path = os.environ.get(_CACHE_ENV) or None
    if path is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        path = os.path.join(base, "drake_grasp")
    out = Path(path).expanduser().absolute()
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelError(f"the cache folder {out} cannot be created: {exc}; set {_CACHE_ENV} (or XDG_CACHE_HOME) "
                         f"to a writable folder") from exc
    return out


def cache_subdir(out: Path, name: str) -> Path:
    """``out / name``, created if missing; a ModelError naming the way on if it cannot be (a file there)."""
    sub = out / name
    try:
        sub.mkdir(parents=True, exist_ok=True)
    except OSError as exc:  # (a file named "meshes" gave a bare "[Errno 17] File exists")
        raise ModelError(f"the cache folder {sub} cannot be created: {exc}; remove what is there, or set "
                         f"{_CACHE_ENV} to another folder") from exc
    return sub


@array_equality
@dataclass(frozen=True)
class MjcfModel:
    """A Drake-ready MJCF file and the semantics Drake's parser drops.

    Attributes:
        path: the rewritten MJCF in the cache (parse this with Drake).
        source: the file it came from.
        model_name: ``<mujoco model=...>`` (Drake prefixes geometry names with it and ``::``).
        geoms: ``{geom name: (body name, contype, conaffinity)}`` for geoms Drake registers
            for collision (contype or conaffinity nonzero).
        pairs: explicit ``<contact><pair>`` geom-name pairs (always collide).
        excludes: ``<contact><exclude>`` body-name pairs (never collide).
        parent: ``{body name: the parent of its weld group}``; weld: ``{body name: its weld group}`` (a
            body joined to its parent with no joint is in the parent's group). MuJoCo filters pairs
            within a group and between a group and its parent group (the world excepted).
        actuators: the motors, in file order.
        couplings: couplings found in the file.
        joints: names of the remaining joints (hinge/slide), in file order.
        changes: human-readable record of what was changed.
    """

    path: Path
    source: Path
    model_name: str
    geoms: dict
    pairs: tuple
    excludes: tuple
    parent: dict
    weld: dict
    actuators: tuple
    couplings: tuple
    joints: tuple
    changes: tuple = field(default=())


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:20]


def _load_root(path: Path) -> ET.Element:
    try:
        return ET.parse(path).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ModelError(f"cannot read MJCF file {path}: {exc}") from exc


def _flatten(elem: ET.Element, here: Path, main_dir: Path, depth: int = 0) -> None:
    """Replaces each ``<include file=...>`` under ``elem`` by the included root's children."""
    if depth > 20:
        raise ModelError(f"MJCF includes nested deeper than 20 levels under {here}")
    for child in list(elem):
        if child.tag == "include":
            name = child.get("file")
            candidates = [Path(name)] if Path(name).is_absolute() else [here / name, main_dir / name]
            target = next((c for c in candidates if c.is_file()), None)
            if target is None:
                raise ModelError(f"MJCF include file '{name}' not found (looked in {here} and {main_dir})")
            sub = _load_root(target)
            _flatten(sub, target.parent, main_dir, depth + 1)
            idx = list(elem).index(child)
            elem.remove(child)
            for k, grandchild in enumerate(list(sub)):
                elem.insert(idx + k, grandchild)
        else:
            _flatten(child, here, main_dir, depth)


def convert_mesh(src: Path, meshes: Path) -> Path:
    trimesh = require_extra("trimesh")
    try:
        data = src.read_bytes()
    except OSError as exc:
        raise ModelError(f"mesh file {src} cannot be read: {exc}") from exc
    out = meshes / f"{src.stem}-{_sha(data)}.obj"
    check = out.with_name(out.name + ".sha")  # the .obj's own digest: a damaged entry is converted again
    if out.is_file() and check.is_file() and _cached_intact(out, check):
        return out
    try:
        mesh = trimesh.load(str(src), force="mesh")
        if mesh.is_empty:
            raise ValueError("the mesh has no triangles")
        text = mesh.export(file_type="obj").encode()
    except Exception as exc:  # trimesh raises many types on bad files
        raise ModelError(f"mesh file {src} cannot be converted to .obj: {exc}") from exc
    write_atomic(out, text)
    write_atomic(check, _sha(text).encode())
    return out


def _cached_intact(path: Path, check: Path) -> bool:
    try:
        return _sha(path.read_bytes()) == check.read_text().strip()
    except OSError:
        return False


def write_atomic(path: Path, data: bytes) -> None:
    """Writes ``data`` to a temporary file beside ``path``, then renames it (readers never see a part)."""
    tmp = path.with_name(f"{path.name}.tmp{os.getpid()}")
    try:
        tmp.write_bytes(data)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ModelError(f"the cache entry {path} cannot be written: {exc}; set {_CACHE_ENV} to a writable "
                         f"folder") from exc


def _remove_where(root: ET.Element, pred) -> int:
    count = 0
    for parent in root.iter():
        for child in list(parent):
            if pred(child):
                parent.remove(child)
                count += 1
    return count


def _floats(text, n=None):
    vals = [float(v) for v in (text or "").split()]
    return vals if n is None or len(vals) >= n else None


def _geom_type(root, geom) -> str:
    """A worldbody geom's type: its own attribute, else its class's (or that class's ancestors'), else MuJoCo's
    default "sphere"."""
    if geom.get("type"):
        return geom.get("type")
    parents = {c: p for p in root.iter("default") for c in p if c.tag == "default"}
    cls = geom.get("class")
    node = next((d for d in root.iter("default") if d.get("class") == cls), None) if cls else root.find("default")
    while node is not None:
        g = node.find("geom")
        if g is not None and g.get("type"):
            return g.get("type")
        node = parents.get(node)
    return "sphere"


def _compiled_inertias(root, model, changes: list) -> None:
    """Every body's ``<inertial>`` made MuJoCo's compiled one (mass, ``ipos``, ``iquat``, principal
    inertia), so Drake simulates the masses MuJoCo does: Drake's parser computes a mesh geom's inertia
    its own way (a helper's Inspire palm: 0.20 kg in Drake, 0.50 in MuJoCo). A massless body (a
    welded frame such as robosuite's ``eef``) gets none: Drake refuses ``mass="0"`` with an inertia
    (its process exits). Bodies map to MuJoCo's ids in document order (depth first), as the compiler
    numbers them."""
    import mujoco  # (present: the caller compiled the model)

    bodies = [b for wb in root.iter("worldbody") for b in wb.iter("body")]
    names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, k) for k in range(1, model.nbody)]
    if len(bodies) != len(names) or any(b.get("name") not in (None, nm) for b, nm in zip(bodies, names, strict=True)):
        return  # (not expected: the compiled model is this tree's, in document order)
    for comp in root.iter("compiler"):  # "true" would make Drake ignore the inertials, "false" refuse the massless
        comp.set("inertiafromgeom", "auto")
    massless = 0
    for k, body in enumerate(bodies, start=1):
        for old in [c for c in body if c.tag == "inertial"]:
            body.remove(old)
        mass = float(model.body_mass[k])
        if mass <= 1e-12:
            massless += 1
            continue
        fmt = lambda v: " ".join(f"{float(x):.17g}" for x in v)  # noqa: E731
        body.insert(0, ET.Element("inertial", mass=f"{mass:.17g}", pos=fmt(model.body_ipos[k]),
                                  quat=fmt(model.body_iquat[k]), diaginertia=fmt(model.body_inertia[k])))
    changes.append(f"body inertias from MuJoCo's compiler ({len(bodies) - massless} bodies"
                   + (f"; {massless} massless one(s) without <inertial>, which Drake refuses at mass 0)" if massless
                      else ")"))


def prepare_mjcf(
    source: str | os.PathLike,
    *,
    cache: str | os.PathLike | None = None,
    base_dir: str | os.PathLike | None = None,
    text: str | None = None,
    fixed_joints=(),
    torque_limits=None,
    root_pose=None,
    model_name: str | None = None,
) -> MjcfModel:
    """Writes a Drake-ready copy of an MJCF model into the cache and reads its semantics.

    Args:
        source: the MJCF file (or, with ``text``, a name for the model text).
        cache: cache folder (see :func:`cache_dir`).
        base_dir: folder relative paths (includes, meshdir) resolve against; default
            ``source``'s folder.
        text: MJCF text to use instead of reading ``source``.
        fixed_joints: joint names to remove (their child bodies become welded).
        torque_limits: ``{actuator name: limit [N·m or N]}`` overriding the file's.
        root_pose: ``(pos (3,), quat wxyz (4,))`` of a body wrapping the worldbody, or None.
        model_name: ``<mujoco model=...>`` to set (Drake needs one).

    Returns:
        An :class:`MjcfModel`.

    Raises:
        ModelError: unreadable file or include, a mesh that cannot be converted,
            a fixed joint or torque-limit name not in the model, MuJoCo's compiler
            rejecting the model, a missing ``hands`` extra.
    """
    mujoco = require_extra("mujoco")
    source = Path(source).expanduser().resolve()
    main_dir = Path(base_dir).resolve() if base_dir is not None else source.parent
    if text is None:
        if not source.is_file():
            raise ModelError(f"MJCF model file not found: {source}")
        root = _load_root(source)
    else:
        try:
            root = ET.fromstring(text)
        except ET.ParseError as exc:
            raise ModelError(f"MJCF text for {source} is not XML: {exc}") from exc
    if root.tag != "mujoco":
        raise ModelError(f"{source} is not an MJCF model (root <{root.tag}>, expected <mujoco>)")
    _flatten(root, main_dir, main_dir)
    # MuJoCo merges every <worldbody> (a scene file with the hand in an included file has two); so does
    # the copy, so that re-posing, welding a free base and dropping the floor reach the hand in either.
    worlds = [c for c in root if c.tag == "worldbody"]
    for extra in worlds[1:]:
        worlds[0].extend(list(extra))
        root.remove(extra)
    out_dir = cache_dir(cache)
    meshes = cache_subdir(out_dir, "meshes")
    changes: list[str] = []

    # Asset folders (MuJoCo merges <compiler> elements; the last setting wins).
    meshdir = texturedir = None
    for comp in root.iter("compiler"):
        assetdir = comp.get("assetdir")
        meshdir = comp.get("meshdir", assetdir if assetdir is not None else meshdir)
        texturedir = comp.get("texturedir", assetdir if assetdir is not None else texturedir)
        for key in ("meshdir", "texturedir", "assetdir"):
            comp.attrib.pop(key, None)
        if comp.get("coordinate") == "local":
            comp.attrib.pop("coordinate")  # the default; newer MuJoCo rejects the attribute
    mesh_base = main_dir / meshdir if meshdir else main_dir
    tex_base = main_dir / texturedir if texturedir else main_dir
    converted = 0
    for mesh in root.iter("mesh"):
        name = mesh.get("file")
        if name is None:
            continue
        path = Path(name) if Path(name).is_absolute() else mesh_base / name
        if not path.is_file():
            raise ModelError(f"mesh file {path} (mesh '{mesh.get('name', name)}') not found")
        if mesh.get("name") is None:
            mesh.set("name", Path(name).stem)  # MuJoCo's implicit name, kept when the file changes
        if path.suffix.lower() not in _DRAKE_MESHES:
            path = convert_mesh(path, meshes)
            converted += 1
        mesh.set("file", str(path))
    if converted:
        changes.append(f"converted {converted} mesh(es) to .obj in {meshes}")
    for tag in ("texture", "hfield", "skin"):
        for el in root.iter(tag):
            if el.get("file") is not None and not Path(el.get("file")).is_absolute():
                el.set("file", str((tex_base if tag == "texture" else main_dir) / el.get("file")))

    # Names for unnamed geoms, so Drake's geometries map back to them.
    bodies = [b for wb in root.iter("worldbody") for b in wb.iter() if b.tag in ("worldbody", "body")]
    for body in bodies:
        for k, geom in enumerate(g for g in body if g.tag == "geom"):
            if geom.get("name") is None:
                geom.set("name", f"{body.get('name', 'world')}_geom{k}")

    for section in root.iter("actuator"):
        for k, el in enumerate(section):
            if el.tag in _ACTUATOR_TAGS and el.get("name") is None:
                el.set("name", f"{el.get('joint') or el.get('tendon') or 'actuator'}_{el.tag}{k}")
    fixed = set(fixed_joints or ())
    joints_found = {j.get("name") for j in root.iter("joint") if j.get("name")}
    missing = sorted(fixed - joints_found)
    if missing:
        raise ModelError(f"the wrist joints to weld (wrist_joints, fix_wrist) {missing} are not joints of {source}; "
                         f"joints: {sorted(joints_found)}")
    if fixed:
        gone = set(fixed)
        refs = ("joint", "joint1", "joint2", "jointinparent", "actuator", "tendon", "tendon1", "tendon2")
        removed = 0
        while True:  # an actuator on a welded joint goes, then the sensors naming that actuator, ...
            def names_gone(el, gone=frozenset(gone)):
                if el.tag == "joint" and el.get("name") in gone and el.get("joint") is None:
                    return True
                if {el.get(k) for k in refs} & gone:
                    return True
                return el.tag == "fixed" and any(c.get("joint") in gone for c in el)

            doomed = [el for el in root.iter() if names_gone(el)]
            new_names = {el.get("name") for el in doomed if el.get("name")} - gone
            removed += _remove_where(root, names_gone)
            if not new_names:
                break
            gone |= new_names
        changes.append(f"welded joints {sorted(fixed)} (removed {removed} element(s) naming them)")
    if root_pose is not None:
        pos, quat = root_pose
        wb = root.find("worldbody")
        if wb is None:
            raise ModelError(f"{source} has no <worldbody>")
        # A free base (<freejoint>, or <joint type="free">, on a top-level body) cannot sit under the mount
        # (MuJoCo allows it at the top level only) and has no base to react the grasp: welded at its pose.
        for body in [c for c in wb if c.tag == "body"]:
            free = [j for j in body if j.tag == "freejoint" or (j.tag == "joint" and j.get("type") == "free")]
            for j in free:
                body.remove(j)
            if free:
                changes.append(f"free base of body '{body.get('name')}' welded at its pose (the grasp needs a base "
                               "that reacts it)")
        # A plane in the worldbody is the file's floor, not the hand's: re-posed with the hand it would tilt
        # and cut through the scene, so it is dropped (the grasp scene has no floor).
        for geom in [c for c in wb if c.tag == "geom" and _geom_type(root, c) == "plane"]:
            wb.remove(geom)
            name = geom.get("name")
            pairs = _remove_where(root, lambda el, name=name: el.tag == "pair"  # (they would not compile)
                                  and name in (el.get("geom1"), el.get("geom2"))) if name else 0
            changes.append(f"world plane geom '{name or '(unnamed)'}' dropped (a floor; the hand is re-posed and the "
                           "grasp scene has none)" + (f", with the {pairs} contact pair(s) naming it" if pairs else ""))
        wrapper = ET.Element("body", name="drake_grasp_mount",
                             pos=" ".join(f"{v:.17g}" for v in pos), quat=" ".join(f"{v:.17g}" for v in quat))
        for child in [c for c in wb if c.tag in ("body", "geom", "site", "frame")]:
            wb.remove(child)
            wrapper.append(child)
        wb.append(wrapper)
    name = model_name or root.get("model") or source.stem
    root.set("model", name)

    # MuJoCo's compiler resolves classes, defaults and includes' semantics for us.
    semantic_text = ET.tostring(root, encoding="unicode")
    try:
        model = mujoco.MjModel.from_xml_string(semantic_text)
    except ValueError as exc:
        raise ModelError(f"MuJoCo rejects the model {source}: {exc}") from exc
    sem = read_semantics(mujoco, model, torque_limits, source, changes)
    _compiled_inertias(root, model, changes)

    # Servo actuators become motors with the real torque limits.
    act_parent = [a for a in root.iter("actuator")]
    by_name = {a.name: a for a in sem["actuators"]}
    for section in act_parent:
        for k, el in enumerate(list(section)):
            if el.tag not in _ACTUATOR_TAGS:
                continue
            act = by_name.get(el.get("name"))
            section.remove(el)
            if act is None:
                continue
            lim = act.effort_limit
            motor = ET.Element("motor", name=act.name, joint=act.joint, gear="1")
            if np.isfinite(lim):
                motor.set("ctrllimited", "true")
                motor.set("ctrlrange", f"{-lim:.17g} {lim:.17g}")
            else:
                motor.set("ctrllimited", "false")
            section.insert(k, motor)
    text = ET.tostring(root, encoding="utf-8", xml_declaration=True)
    out = out_dir / f"{name.replace(':', '_').replace('/', '_')}-{_sha(text)}.xml"
    try:
        intact = out.read_bytes() == text  # a damaged entry is written again
    except OSError:
        intact = False
    if not intact:
        write_atomic(out, text)
    return MjcfModel(
        path=out,
        source=source,
        model_name=name,
        geoms=sem["geoms"],
        pairs=sem["pairs"],
        excludes=sem["excludes"],
        parent=sem["parent"], weld=sem["weld"],
        actuators=tuple(sem["actuators"]),
        couplings=tuple(sem["couplings"]),
        joints=sem["joints"],
        changes=tuple(changes),
    )
