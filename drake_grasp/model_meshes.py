"""URDF and SDF hands whose meshes Drake's parser cannot read (``.stl``, ``.dae``, ``.ply``, ...).

Third-party URDF hands (Allegro, Leap, ...) ship STL meshes; Drake 1.51 reads ``.obj``, ``.vtk``
and ``.gltf`` only ("MakeConvexHull only applies to .obj, .vtk, and .gltf meshes"). For a model
file with such meshes, :func:`prepare_model_file` writes a copy into the cache (never the user's
tree: :func:`~drake_grasp.mjcf.cache_dir`) in which each such mesh names its ``.obj`` conversion
(trimesh, once per file content, as for MJCF hands) and every other relative file reference is
made absolute; a model with none is parsed as it is. ``package://`` and ``model://`` references
are resolved with the parser's package map (unknown packages are left to Drake's parser, whose
error names them). Collision geometry from a mesh is its convex hull in Drake, as from an .obj.
"""

from __future__ import annotations

import hashlib
import io
import os
import re
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

from drake_grasp.errors import ModelError
from drake_grasp.mjcf import cache_dir, cache_subdir, convert_mesh, write_atomic
from drake_grasp.model_checks import massless_inertia

__all__ = ["DRAKE_MESH_SUFFIXES", "add_nearby_packages", "prepare_model_file"]

DRAKE_MESH_SUFFIXES = (".obj", ".vtk", ".gltf")
_DRAKE_MIMIC = "{http://drake.mit.edu}mimic"
_MOVING_JOINT_TAGS = ("axis", "axis2", "limit", "dynamics", "mimic", _DRAKE_MIMIC, "safety_controller")  # (welded)


def prepare_model_file(path: Path, package_map=None, cache=None, fixed_joints=()) -> Path:
    """``path`` itself when Drake reads all of its meshes, else the cached copy with converted meshes.

    Args:
        path: a .urdf or .sdf file. package_map: a pydrake PackageMap for ``package://`` URIs.
        cache: the cache folder (default :func:`~drake_grasp.mjcf.cache_dir`).
        fixed_joints: joint names made ``fixed`` in the copy (a hand's wrist: the palm is then passive),
            their URDF ``<transmission>`` s and ``<mimic>`` s dropped.

    Raises:
        ModelError: a mesh that is missing or cannot be converted, a fixed joint the file does not
            have, or the ``hands`` extra missing.
    """
    suffix = path.suffix.lower()
    if suffix not in (".urdf", ".sdf"):
        return path
    try:
        tree, namespaces = _parse(path)
    except (ET.ParseError, OSError):
        return path  # Drake's parser reports it
    refs = _references(tree.getroot(), suffix)
    # Links of mass 0 with a nonzero inertia, which Drake loads as 1 kg: massless frames in the copy (warned).
    massless = [(link.get("name"), inertia) for link in tree.getroot().iter("link")
                for inertial in link.findall("inertial") if (inertia := massless_inertia(inertial, suffix)) is not None]
    if not massless and not fixed_joints and not any(mesh and Path(_strip(text)).suffix.lower() not in
                                                     DRAKE_MESH_SUFFIXES for _, _, text, mesh in refs):
        return path
    _weld_joints(tree.getroot(), path, tuple(fixed_joints))
    for _, inertia in massless:
        for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
            if suffix == ".urdf":
                inertia.set(k, "0")
            elif inertia.find(k) is not None:
                inertia.find(k).text = "0"
    if massless:
        warnings.warn(f"{path.name}: links {[name for name, _ in massless]} have mass 0 with a nonzero inertia, which "
                      "Drake loads as 1 kg: drake_grasp parses a copy that makes them massless (zero inertia)",
                      stacklevel=3)
    out_dir = cache_dir(cache)
    mesh_dir = cache_subdir(out_dir, "meshes")
    for el, attr, text, mesh in refs:
        source = _resolve(text, path.parent, package_map)
        if source is None:
            continue  # an unknown package: Drake's parser names it
        if mesh and source.suffix.lower() not in DRAKE_MESH_SUFFIXES:
            if not source.is_file():
                raise ModelError(f"{path}: mesh {text!r} not found (looked for {source})")
            source = convert_mesh(source, mesh_dir)
        _set(el, attr, str(source))
    for prefix, uri in namespaces.items():
        try:
            ET.register_namespace(prefix, uri)
        except ValueError:  # a reserved prefix (ns0, ...): ElementTree's own name for it is as good
            pass
    data = ET.tostring(tree.getroot(), encoding="utf-8", xml_declaration=True)
    out = out_dir / f"{path.stem}-{hashlib.sha256(data).hexdigest()[:20]}{suffix}"
    try:
        intact = out.read_bytes() == data
    except OSError:
        intact = False
    if not intact:
        write_atomic(out, data)
    return out


def _weld_joints(root, path: Path, names: tuple) -> None:
    """Makes the joints ``names`` fixed in the parsed tree (their axes, limits and dynamics dropped), and
    drops the URDF transmissions and mimics that name them."""
    found = [j for j in root.iter("joint") if j.get("type") is not None]
    joints = {j.get("name"): j for j in found}
    missing = [n for n in names if n not in joints]
    if missing:
        raise ModelError(f"wrist_joints {missing} are not joints of {path.name}; its joints: {sorted(joints)}")
    twice = [n for n in names if sum(j.get("name") == n for j in found) > 1]
    if twice:  # (an SDF with nested models: the local name does not say which)
        raise ModelError(f"wrist_joints {twice} name joints of several models in {path.name}: weld them in the file")
    for name in names:
        joint = joints[name]
        joint.set("type", "fixed")
        for child in [c for c in joint if c.tag in _MOVING_JOINT_TAGS]:
            joint.remove(child)
    freed = []
    for parent in list(root.iter()):
        for child in list(parent):
            if child.tag == "transmission" and any(j.get("name") in names for j in child.iter("joint")):
                parent.remove(child)
            elif child.tag in ("mimic", _DRAKE_MIMIC) and child.get("joint") in names:
                parent.remove(child)
                if parent.get("name") not in names:
                    freed.append(parent.get("name"))
    if freed:
        warnings.warn(f"{path.name}: joints {freed} followed a welded wrist joint (<mimic>): they are free, unactuated "
                      "joints now (weld them too if they should stay put: wrist_joints)", UserWarning, stacklevel=4)


def _parse(path: Path):
    """``(ElementTree, {prefix: uri})``. The prefixes are kept in the copy: ElementTree writes
    unregistered ones as ns0:, ..., and Drake reads <drake:...> elements by that literal prefix (a
    user's collision filters were dropped silently). Drake also reads ``drake:`` undeclared, which
    XML does not: the declaration is added then. Bytes throughout: the file's own encoding applies."""
    data = path.read_bytes()
    try:
        root = ET.fromstring(data)
    except ET.ParseError as exc:
        if "unbound prefix" not in str(exc) or b"xmlns:drake" in data:
            raise
        data = re.sub(rb"<(robot|sdf)\b", rb'<\1 xmlns:drake="http://drake.mit.edu"', data, count=1)
        root = ET.fromstring(data)
    namespaces = {prefix: uri for _, (prefix, uri) in ET.iterparse(io.BytesIO(data), events=("start-ns",))}
    return ET.ElementTree(root), namespaces


def _references(root: ET.Element, suffix: str) -> list:
    """(element, attribute or None for its text, the reference, whether a mesh) of every file reference."""
    if suffix == ".urdf":  # meshes, and any other filename (a material's texture) made absolute in the copy too
        return [(el, "filename", el.get("filename"), el.tag == "mesh") for el in root.iter() if el.get("filename")]
    mesh_uris = {id(u) for m in root.iter("mesh") for u in m.findall("uri")}
    return [(el, None, el.text.strip(), id(el) in mesh_uris) for el in root.iter("uri") if el.text and el.text.strip()]


def _strip(text: str) -> str:
    return text[len("file://"):] if text.startswith("file://") else text


def _resolve(text: str, here: Path, package_map) -> Path | None:
    """The file a reference names, or None (an unknown package)."""
    for scheme in ("package://", "model://"):
        if text.startswith(scheme):
            package, _, rest = text[len(scheme):].partition("/")
            if package_map is None or not package_map.Contains(package):
                return None
            return Path(package_map.GetPath(package)) / rest
    if "://" in text and not text.startswith("file://"):
        return None  # (https://, a Fuel URL, ...): left to Drake's parser
    text = _strip(text)
    p = Path(text).expanduser()
    return p if p.is_absolute() else (here / p).resolve()


def _set(el: ET.Element, attr, value: str) -> None:
    if attr is None:
        el.text = value
    else:
        el.set(attr, value)


def add_nearby_packages(package_map, path, levels: int = 3) -> list[str]:
    """Adds the ``package.xml`` in ``path``'s folder and up to ``levels`` folders above it (a ROS-style
    package the model's ``package://`` URIs name) and, if set, ``$ROS_PACKAGE_PATH``; returns the
    packages added. A package the map knows already is left as it is."""
    added = []
    folder = Path(path).expanduser().resolve().parent
    for d in [folder, *folder.parents][: levels + 1]:
        xml = d / "package.xml"
        if not xml.is_file():
            continue
        try:
            name = ET.parse(xml).getroot().findtext("name")
        except (ET.ParseError, OSError):
            continue
        if name and not package_map.Contains(name.strip()):
            package_map.AddPackageXml(str(xml))
            added.append(name.strip())
    if os.environ.get("ROS_PACKAGE_PATH"):  # crawled only for a package the file names and the map lacks
        try:
            named = set(re.findall(r"package://([^/\"'\s<>]+)/", Path(path).expanduser().read_text(errors="replace")))
        except OSError:
            named = set()
        if any(not package_map.Contains(name) for name in named):
            package_map.PopulateFromRosPackagePath()
    return added
