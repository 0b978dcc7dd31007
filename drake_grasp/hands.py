"""Third-party hands (Shadow, Adroit, a user's MJCF/URDF/SDF): scenes, couplings, contacts.

:func:`make_hand_scene` loads a hand through :func:`drake_grasp.mjcf.prepare_mjcf`
(MJCF) or Drake's parser (URDF/SDF), adds an object sized to fit over the palm,
and restores what Drake's MuJoCo parser drops:

- contype/conaffinity, ``<pair>`` and ``<exclude>`` become SceneGraph collision
  filters (a hand–hand pair collides only if MuJoCo would let it);
- servos are torque motors with the real limits (``JointActuator.effort_limit()``);
- couplings become ``plant.AddCouplerConstraint`` (SAP plants) and are listed on
  the scene (``scene.couplings``) for the analysis;
- ``fix_wrist=True`` welds the wrist joints, so the palm is passive.

Frames: W world (gravity -z), P the palm body frame, O the object frame. An MJCF hand, and a URDF/SDF
hand whose root has no joint to the world (:mod:`drake_grasp.hand_mount`), is posed with its palm facing
+z_W and the object origin at W's origin; a URDF/SDF hand joined to the world stays where its file puts
it, the object over its palm. Contacts follow :mod:`drake_grasp.grasp` (``x_i = (t1, t2, n)`` on the
object, ``n`` into it; ``tau = H x`` in the plant's actuator order).

Couplings in H: with ``q0 = r q1 + offset`` the velocities are ``v = T v_ind``;
the actuated generalized force of a coupled pair is ``tau1 + r tau0``, i.e.
``H = (T^T B)_A^+ (T^T J^T R)_A`` on the actuated independent coordinates A.
An independent hand coordinate with no actuator must carry zero torque: its row
``(T^T J^T R)_U`` is returned as ``zero_rows`` (``zero_rows @ x = 0``), never
dropped (dropping it would treat the joint as welded).
"""

from __future__ import annotations

import importlib.util
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    AddContactMaterial,
    Box,
    CollisionFilterDeclaration,
    Cylinder,
    GeometrySet,
    ProximityProperties,
    Sphere,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlant, CoulombFriction, MultibodyPlantConfig
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import DiagramBuilder

from drake_grasp.errors import ModelError, check_choice, check_flag
from drake_grasp.grasp import number_or_nan
from drake_grasp.hand_contacts import ContactReport, find_hand_contacts
from drake_grasp.hand_mount import no_actuators_message, palm_rotation, warn_actuated_base, weld_free_roots, wrist_names
from drake_grasp.mjcf import Coupling, MjcfModel, prepare_mjcf, require_extra
from drake_grasp.mjcf_semantics import urdf_mimics
from drake_grasp.model_checks import (
    apply_joint_positions,
    check_loaded_plant,
    check_model_xml,
    check_object_body,
    check_within_limits,
    scene_builder,
)
from drake_grasp.parser_log import collect_parser_warnings, warn_parser_summary
from drake_grasp.scene import GraspScene, resolve_body

__all__ = [
    "HAND_MODELS",
    "ContactReport",
    "HandScene",
    "as_couplings",
    "find_hand_contacts",
    "make_hand_scene",
]

# Palm frame P of the Shadow-style hands: fingers along +z_P, palm face at y_P = -0.0111 (C_palm0).
_PALM_FACE_Y = -0.0111
# R_WP: the palm normal -y_P points up (+z_W), the fingers (+z_P) along +x_W.


@dataclass(frozen=True)
class _HandSpec:
    directory: str  # under gymnasium_robotics/envs/assets
    text: str
    palm_body: str
    wrist_joints: tuple
    description: str


_SHADOW = """<mujoco model="shadow_hand"><compiler angle="radian" meshdir="../stls/hand"/>
<include file="shared.xml"/><asset><include file="shared_asset.xml"/></asset>
<worldbody><include file="robot.xml"/></worldbody></mujoco>"""
_ADROIT = """<mujoco model="adroit_hand"><include file="adroit_assets.xml"/>
<worldbody><body name="forearm" pos="0 0 0">
<inertial pos="0.001 -0.002 0.29" quat="0.982037 -0.0160006 0 -0.188007" mass="4" diaginertia="0.01 0.01 0.0075"/>
<geom name="C_forearm1" class="DC_Hand" size="0.05 0.033" pos="0 0 0.29" type="capsule"/>
<include file="adroit_model.xml"/></body></worldbody></mujoco>"""

HAND_MODELS: Mapping[str, _HandSpec] = {
    "shadow_hand": _HandSpec("hand", _SHADOW, "robot0:palm", ("robot0:WRJ1", "robot0:WRJ0"),
                             "Shadow Dexterous Hand (gymnasium-robotics, MIT): 24 joints, 20 servos, tendon couplings"),
    "adroit_hand": _HandSpec("adroit_hand", _ADROIT, "palm", ("WRJ1", "WRJ0"),
                             "Adroit hand (gymnasium-robotics, Apache-2.0): 24 joints, each actuated"),
}
"""Third-party hands :func:`make_hand_scene` (and ``make_grasp_scene``) know by name."""

_OBJECTS = ("sphere", "cylinder", "box")


@dataclass
class HandScene(GraspScene):
    """A :class:`GraspScene` of a third-party hand, with what the analysis needs to know.

    Attributes (beyond GraspScene's):
        couplings: the :class:`Coupling` s in force (also coupler constraints in a SAP plant).
        fixed_joints: joint names welded on import.
        wrist_joints: the base joints behind the palm (welded if ``fix_wrist``; else
            actuated, and held still by :func:`close_hand`).
        palm_body: name of the palm body (P).
        changes: record of what import changed (meshes, actuators, limits, filters).
        mjcf: the :class:`MjcfModel` (None for URDF/SDF).
        options: the keyword arguments that rebuild this scene (for :func:`close_hand`'s twin).
    """

    couplings: tuple = ()
    fixed_joints: tuple = ()
    wrist_joints: tuple = ()
    palm_body: str | None = None
    changes: tuple = ()
    mjcf: MjcfModel | None = None
    options: dict = field(default_factory=dict)


def _gym_assets() -> Path:
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise ModelError('the Shadow and Adroit hand models need gymnasium-robotics: pip install "drake_grasp[hands]"')
    return Path(next(iter(spec.submodule_search_locations))) / "envs" / "assets"


def _object_geometry(kind, size):
    """(shape, X_OG, inertia factory, half-extent along the palm normal, p_PO)."""
    if kind == "sphere":
        r = 0.04 if size is None else float(size)
        return Sphere(r), RigidTransform(), lambda m: SpatialInertia.SolidSphereWithMass(m, r), r, (0.0, 0.07)
    if kind == "cylinder":
        r, length = (0.035, 0.08) if size is None else (float(size[0]), float(size[1]))
        X = RigidTransform(RotationMatrix.MakeXRotation(math.pi / 2))  # axis along the palm's width (y_W)
        return (Cylinder(r, length), X,
                lambda m: SpatialInertia.SolidCylinderWithMass(m, r, length, [0.0, 1.0, 0.0]), r, (-0.006, 0.075))
    if kind == "box":
        lx, ly, lz = (0.04, 0.06, 0.05) if size is None else (float(v) for v in size)
        return Box(lx, ly, lz), RigidTransform(), lambda m: SpatialInertia.SolidBoxWithMass(m, lx, ly, lz), lz / 2, (
            -0.011, 0.075)
    raise ModelError(f"object must be one of {_OBJECTS} or a model file; got {kind!r}")


def _validate_options(object, object_mass, object_size, time_step):
    mass = number_or_nan(object_mass)
    if not (math.isfinite(mass) and mass > 0):
        raise ModelError(f"object_mass must be a positive number [kg]; got {object_mass!r}")
    try:
        size_ok = object_size is None or bool(np.all(np.asarray(object_size, dtype=float) > 0)
                                              and np.all(np.isfinite(np.asarray(object_size, dtype=float))))
    except (TypeError, ValueError):
        size_ok = False
    if not size_ok or isinstance(object_size, (bool, str)):
        raise ModelError(f"object_size must be positive finite numbers [m]; got {object_size!r}")
    step = number_or_nan(time_step)
    if not (math.isfinite(step) and (step == 0 or step >= 1e-6)):
        raise ModelError(f"time_step must be 0 (a continuous plant) or finite and >= 1e-06 [s]; got {time_step!r}")


def _palm_pose_mujoco(path: Path, palm: str, source) -> RigidTransform:
    """The palm's pose in the prepared model at ``path`` (``source``: the user's file, for messages)."""
    mujoco = require_extra("mujoco")
    m = mujoco.MjModel.from_xml_path(str(path))
    bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, palm)
    if bid < 0:
        bodies = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) for i in range(1, m.nbody)]
        raise ModelError(f"palm_body '{palm}' is not a body of {source}; bodies: {bodies}")
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    return RigidTransform(RotationMatrix(np.asarray(d.xmat[bid]).reshape(3, 3)), np.asarray(d.xpos[bid]))


def _mujoco_filters(plant, scene_graph, mj: MjcfModel, instance) -> int:
    """Excludes every hand geometry pair MuJoCo would not collide; returns how many."""
    inspector = scene_graph.model_inspector()
    prefix = f"{mj.model_name}::"
    ids = []
    for b in plant.GetBodyIndices(instance):
        for gid in plant.GetCollisionGeometriesForBody(plant.get_body(b)):
            gname = inspector.GetName(gid)
            gname = gname[len(prefix):] if gname.startswith(prefix) else gname
            if gname in mj.geoms:
                ids.append((gid, gname))
    pairs = {frozenset(p) for p in mj.pairs}
    excludes = {frozenset(p) for p in mj.excludes}
    decl = CollisionFilterDeclaration()
    count = 0
    for i, (ga, na) in enumerate(ids):
        ba, cta, caa = mj.geoms[na]
        for gb, nb in ids[i + 1:]:
            bb, ctb, cab = mj.geoms[nb]
            if frozenset((na, nb)) in pairs:
                continue
            wa, wb = mj.weld.get(ba, ba), mj.weld.get(bb, bb)  # weld groups: MuJoCo's filter works on them
            collide = (
                wa != wb
                and not (mj.parent.get(ba) == wb or mj.parent.get(bb) == wa)
                and frozenset((ba, bb)) not in excludes
                and bool((cta & cab) or (ctb & caa))
            )
            if not collide:
                decl.ExcludeBetween(GeometrySet(ga), GeometrySet(gb))
                count += 1
    scene_graph.collision_filter_manager().Apply(decl)
    return count


def as_couplings(couplings, what="couplings") -> tuple:
    """Coupling objects from Couplings or ``(joint0, joint1, ratio[, offset])`` tuples."""
    out = []
    for k, c in enumerate(couplings):
        if isinstance(c, Coupling):
            out.append(c)
            continue
        try:
            j0, j1, ratio, *rest = c
            out.append(Coupling(str(j0), str(j1), float(ratio), float(rest[0]) if rest else 0.0, "user"))
        except (TypeError, ValueError) as exc:
            raise ModelError(f"{what}[{k}] must be a Coupling or (joint0, joint1, ratio[, offset]); got {c!r}") from exc
    return tuple(out)


def make_hand_scene(
    model: str | os.PathLike = "shadow_hand",
    *,
    object: str | os.PathLike = "sphere",
    object_mass: float = 0.1,
    object_size=None,
    object_body: str | None = None,
    object_in_palm=None,
    palm_body: str | None = None,
    palm_normal=None,
    finger_axis=None,
    fix_wrist: bool = True,
    wrist_joints: Sequence[str] | None = None,
    couplings=None,
    torque_limits: Mapping[str, float] | None = None,
    time_step: float = 1e-3,
    contact_approximation: str = "sap",
    contact_model: str = "point",
    cache: str | os.PathLike | None = None,
    q0=None,
    builder: DiagramBuilder | None = None,
    root_pose: str = "palm_up",
) -> HandScene:
    """A third-party hand with an object over its palm, palm facing up (+z_W).

    Args:
        model: ``"shadow_hand"``, ``"adroit_hand"`` (:data:`HAND_MODELS`) or an MJCF
            (``.xml``, ``.mjcf``), URDF or SDF file.
        object: ``"sphere"`` (r = 4 cm), ``"cylinder"`` (r = 3.5 cm, 8 cm long across
            the palm), ``"box"`` (4 × 6 × 5 cm in W), or a model file holding the object
            (then ``object_body`` names its body).
        object_mass: mass of a built-in object [kg].
        object_size: sphere radius, (radius, length) or box (lx, ly, lz) in W [m].
        object_body: the object's body name, for an object file.
        object_in_palm: the object centre in the palm frame P [m]: (3,) ``p_PO``, or (2,)
            offsets ``(dx, z_P)`` of the Shadow-style palm (face at y_P = -0.0111, centre
            x_P = 0.011; fingers along +z_P, palm normal -y_P), ``y_P`` then putting the
            object against the face. Default per object, (0, 0.07) for the sphere. (An MJCF
            hand, and a URDF/SDF hand with no joint to the world, is posed so that this palm
            faces up; one joined to the world stays where its file puts it, the object at
            ``p_PO`` in its palm frame.) A palm frame that is not
            Shadow-like (another normal, another face offset) needs ``(3,)`` here (and
            ``palm_normal``/``finger_axis``), or the object lands beside the palm (a user's
            upright URDF hand held 1.2 kg that way, 30 kg with the object in its palm).
        palm_body: palm body name (known for the built-in hands).
        palm_normal, finger_axis: (3,) in P, the direction out of the palm face and the one the
            fingers extend along; the hand is posed with them along +z_W and +x_W. Default: the
            Shadow palm's, (0, -1, 0) and (0, 0, 1). Another hand's palm frame (e.g. robosuite's
            Inspire: normal -x_P) needs them, with a (3,) ``object_in_palm``; otherwise its palm
            faces sideways or down.
        fix_wrist: weld ``wrist_joints`` (MJCF: removed on import; URDF/SDF: made fixed in the cached copy).
        wrist_joints: the base joints behind the palm (known for the built-in hands).
        couplings: None = the file's (tendons, equalities, URDF mimic); a list of
            :class:`Coupling` or ``(joint0, joint1, ratio[, offset])`` replaces them; ``()`` = none.
        torque_limits: ``{actuator name: limit}`` overriding the file's.
        time_step, contact_approximation, contact_model: the plant's (coupler
            constraints need ``time_step > 0`` and "sap", "similar" or "lagged": Drake's SAP solver).
        cache: cache folder for converted files (default ``$DRAKE_GRASP_CACHE`` or
            ``~/.cache/drake_grasp``).
        q0: (nq,) nominal positions (e.g. ``close_hand(...).q``); default the open hand.
        builder: a DiagramBuilder to add to.
        root_pose: a URDF/SDF hand with no joint to the world is welded there (Drake would let it
            fall): "palm_up" posed as an MJCF hand, or "file" at the file's pose (:mod:`drake_grasp.hand_mount`).

    Returns:
        A :class:`HandScene` (not built), ``q0`` = the open hand.

    Raises:
        ModelError: unknown model, missing extra, a file that cannot be read or
            converted, a model with no actuators, a coupling naming a missing joint.
    """
    options = dict(object=object, object_mass=object_mass, object_size=object_size, object_body=object_body,
                   object_in_palm=object_in_palm, palm_body=palm_body, palm_normal=palm_normal,
                   finger_axis=finger_axis, fix_wrist=fix_wrist,
                   wrist_joints=wrist_joints, couplings=couplings, torque_limits=torque_limits,
                   time_step=time_step, contact_approximation=contact_approximation,
                   contact_model=contact_model, cache=cache, root_pose=root_pose)
    _validate_options(object, object_mass, object_size, time_step)
    check_choice("root_pose", root_pose, ("palm_up", "file"), error=ModelError)
    if palm_body is not None and not isinstance(palm_body, str):
        raise ModelError(f"palm_body must be a body name (a str); got {palm_body!r}")
    wrist_joints = wrist_names(wrist_joints)  # (one name, not its letters; checked, duplicates dropped)
    fix_wrist = check_flag("fix_wrist", fix_wrist)
    spec = HAND_MODELS.get(model) if isinstance(model, str) else None
    if spec is None:
        path = Path(os.fspath(model)).expanduser()
        if path.suffix.lower() not in (".xml", ".mjcf", ".urdf", ".sdf"):
            raise ModelError(f"unknown hand model {model!r}: expected one of {sorted(HAND_MODELS)} or an "
                             ".xml/.mjcf/.urdf/.sdf file")
        if not path.is_file():
            raise ModelError(f"hand model file not found: {path}")
        if palm_body is None:
            raise ModelError(f"palm_body is required for the hand file {path}: name the palm's body")
        wrist = tuple(wrist_joints or ())
    else:
        palm_body = palm_body or spec.palm_body
        wrist = tuple(spec.wrist_joints if wrist_joints is None else wrist_joints)
    changes: list[str] = []
    builtin_object = isinstance(object, str) and object in _OBJECTS
    if not builtin_object:
        obj_path = Path(os.fspath(object)).expanduser() if isinstance(object, (str, os.PathLike)) else None
        if obj_path is None or not obj_path.is_file():  # (object=5: a raw TypeError before)
            raise ModelError(f"object must be one of {_OBJECTS} or an existing model file; got {object!r}")
        if object_body is None:
            raise ModelError(f"object_body is required with the object file {obj_path}")
    shape = _object_geometry(object, object_size) if builtin_object else None
    R_WP = palm_rotation(palm_normal, finger_axis)
    custom_palm = palm_normal is not None or finger_axis is not None
    try:
        xz = np.asarray(object_in_palm if object_in_palm is not None else (shape[4] if shape else (0.0, 0.07)),
                        dtype=float).reshape(-1)
    except (TypeError, ValueError):
        xz = np.zeros(0)
    if xz.shape not in ((2,), (3,)) or not np.all(np.isfinite(xz)) or (custom_palm and xz.shape != (3,)):
        raise ModelError("object_in_palm must be finite (x_P, z_P) offsets of a Shadow-like palm or (x_P, y_P, z_P) "
                         f"[m]{' ((3,) with palm_normal/finger_axis)' if custom_palm else ''}; got {object_in_palm!r}")
    half = shape[3] if shape else 0.04
    p_PO = xz if xz.shape == (3,) else np.array([0.011 + xz[0], _PALM_FACE_Y - half, xz[1]])
    X_WP = RigidTransform(RotationMatrix(R_WP), -R_WP @ p_PO)

    mj = None
    if spec is not None or path.suffix.lower() in (".xml", ".mjcf"):
        if root_pose != "palm_up":
            raise ModelError("root_pose applies to a URDF/SDF hand with no joint to the world; an MJCF hand is posed "
                             "palm up")
        fixed = wrist if fix_wrist else ()
        if spec is not None:
            base = _gym_assets() / spec.directory
            src, text, name = base / f"{model}.xml", spec.text, model
        else:
            base, src, text, name = path.parent, path, None, None
        mj0 = prepare_mjcf(src, cache=cache, base_dir=base, text=text, fixed_joints=fixed,
                           torque_limits=torque_limits, model_name=name)
        X_cur = _palm_pose_mujoco(mj0.path, palm_body, src)
        X = X_WP.multiply(X_cur.inverse())
        quat = X.rotation().ToQuaternion()
        mj = prepare_mjcf(src, cache=cache, base_dir=base, text=text, fixed_joints=fixed,
                          torque_limits=torque_limits, model_name=name,
                          root_pose=(X.translation(), (quat.w(), quat.x(), quat.y(), quat.z())))
        changes.extend(mj.changes)
        hand_file, file_couplings = mj.path, mj.couplings
    else:  # (the wrist, if fixed, is welded in the cached copy: model_meshes; limits checked before Drake's)
        check_model_xml(path, allow_massless_inertia=True)
        hand_file, file_couplings = path, urdf_mimics(path) if path.suffix.lower() == ".urdf" else ()
        if fix_wrist and wrist:
            file_couplings = tuple(c for c in file_couplings if c.joint0 not in wrist and c.joint1 not in wrist)
    chosen = file_couplings if couplings is None else as_couplings(couplings)
    builder = scene_builder(builder)
    config = MultibodyPlantConfig(time_step=float(time_step),
                                  discrete_contact_approximation=contact_approximation if time_step > 0 else "",
                                  contact_model=contact_model)
    plant, scene_graph = AddMultibodyPlant(config, builder)
    parser = Parser(plant)
    if mj is None:  # a URDF/SDF hand: its package.xml, and meshes Drake cannot read converted (model_meshes)
        from drake_grasp.model_meshes import add_nearby_packages, prepare_model_file  # (trimesh: when needed)
        add_nearby_packages(parser.package_map(), hand_file)
        hand_file = prepare_model_file(hand_file, parser.package_map(), cache, wrist if fix_wrist else ())
    try:
        with collect_parser_warnings() as parser_lines:  # (one ParserWarning for them, below)
            instances = parser.AddModels(str(hand_file))
    except (RuntimeError, ValueError, SystemExit) as exc:  # validate first; Drake may exit on some input
        source = model if spec is not None else path if hand_file == path else f"{path} (as its copy {hand_file})"
        raise ModelError(f"Drake cannot parse the hand model {source}: {str(exc).splitlines()[0]}") from exc
    warn_parser_summary(parser_lines, model if spec else path.name, mujoco=mj is not None, key=None if spec else path)
    hand_instance = instances[0]
    welded = [] if mj else weld_free_roots(plant, instances, hand_file, parser.package_map(), palm_body, X_WP,
                                           root_pose)
    if welded:
        changes.append(f"root bodies {welded} had no joint to the world (Drake would let the hand fall): welded "
                       + ("with the palm posed as an MJCF hand's" if root_pose == "palm_up" else "at the file's pose"))
        repose = f"{path.name}: {changes[-1]} (root_pose='file' keeps the file's pose)"  # warned once it loads
    # The object.
    if builtin_object:
        obj_instance = plant.AddModelInstance("object")
        geom, X_OG, inertia, _, _ = shape
        body = plant.AddRigidBody(object if isinstance(object, str) else "object", obj_instance,
                                  inertia(float(object_mass)))
        props = ProximityProperties()
        AddContactMaterial(friction=CoulombFriction(1.0, 1.0), properties=props)
        plant.RegisterCollisionGeometry(body, X_OG, geom, f"{object}_collision", props)
        plant.RegisterVisualGeometry(body, X_OG, geom, f"{object}_visual", np.array([0.8, 0.3, 0.2, 1.0]))
        plant.SetDefaultFloatingBaseBodyPose(body, RigidTransform())
    else:
        try:
            object_masses = check_model_xml(obj_path)
            with collect_parser_warnings() as object_lines:
                parser.AddModels(str(obj_path))
            warn_parser_summary(object_lines, obj_path.name, key=obj_path)
            parser_lines += object_lines
        except ModelError:  # ours (check_model_xml), already naming the problem
            raise
        except (RuntimeError, ValueError, SystemExit) as exc:  # (NaN in a pose: a raw ValueError before)
            raise ModelError(f"cannot parse the object file {obj_path}: {str(exc).splitlines()[0]}") from exc
    # Couplings (validated before Finalize).
    for k, c in enumerate(chosen):
        for jn in (c.joint0, c.joint1):
            if not plant.HasJointNamed(jn, hand_instance):
                raise ModelError(f"couplings[{k}] names joint '{jn}', which is not a joint of the hand "
                                 f"(fixed joints: {list(wrist) if fix_wrist else []})")
    if time_step > 0 and contact_approximation in ("sap", "similar", "lagged"):  # Drake's SAP solver
        for c in chosen:
            if c.source == "urdf mimic":
                continue  # Drake's URDF parser already made it a coupler constraint
            plant.AddCouplerConstraint(joint0=plant.GetJointByName(c.joint0, hand_instance),
                                       joint1=plant.GetJointByName(c.joint1, hand_instance),
                                       gear_ratio=c.ratio, offset=c.offset)
        if chosen:
            changes.append(f"{len(chosen)} coupler constraint(s) added to the plant")
    elif chosen:
        changes.append("coupler constraints need a discrete plant on Drake's SAP solver: not added to the plant "
                       "(analysis uses them)")
        warnings.warn(f"{len(chosen)} coupling(s) of {model} are not enforced by the plant: coupler constraints need "
                      f"time_step > 0 and contact_approximation 'sap', 'similar' or 'lagged' (got {time_step:g} s, "
                      f"{contact_approximation!r}); the analysis and the controller still assume them", stacklevel=2)
    plant.Finalize()
    check_loaded_plant(plant, scene_graph, contact_model, None if spec is not None else path)
    if plant.num_actuators() == 0:
        raise ModelError(no_actuators_message(model, wrist if fix_wrist else (), str(hand_file).endswith(".urdf")))
    if mj is not None:
        n = _mujoco_filters(plant, scene_graph, mj, hand_instance)
        changes.append(f"{n} hand-hand geometry pair(s) filtered (MuJoCo contype/conaffinity, pairs, excludes)")
    if not plant.HasBodyNamed(palm_body, hand_instance):
        names = sorted(plant.get_body(b).name() for b in plant.GetBodyIndices(hand_instance))
        raise ModelError(f"palm_body '{palm_body}' is not a body of the hand; its bodies: {names}")
    warn_actuated_base(plant, plant.GetBodyByName(palm_body, hand_instance), wrist, model, mj is None or not fix_wrist)
    if mj is None and builtin_object:  # URDF/SDF: the object goes over the palm (where the file or the weld put it)
        ctx = plant.CreateDefaultContext()
        X_WPfile = plant.EvalBodyPoseInWorld(ctx, plant.GetBodyByName(palm_body, hand_instance))
        plant.SetDefaultFloatingBaseBodyPose(plant.GetBodyByName(object, obj_instance),
                                             X_WPfile.multiply(RigidTransform(RotationMatrix(R_WP.T), p_PO)))
    if builtin_object:
        obj = plant.GetBodyByName(object)
    else:
        obj = resolve_body(plant, object_body)
        check_object_body(plant, obj, object_masses.get(obj.name()))
    if q0 is None:  # the defaults, with every coupled joint where its coupling puts it (offsets included)
        from drake_grasp.couplings import satisfy_couplings  # (couplings builds on this module)

        q0 = satisfy_couplings(plant, plant.GetDefaultPositions(), chosen)
        plant.SetDefaultPositions(q0)
    else:
        if isinstance(q0, Mapping):  # joint name -> position(s), the rest the defaults (as make_grasp_scene)
            q0 = apply_joint_positions(plant, plant.GetDefaultPositions(), q0)
        try:
            q0 = np.asarray(q0, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ModelError(f"q0 must be a finite ({plant.num_positions()},) vector or a mapping of joint "
                             f"names; got {q0!r}") from None
        if q0.shape != (plant.num_positions(),) or not np.all(np.isfinite(q0)):
            raise ModelError(f"q0 must be a finite ({plant.num_positions()},) vector; got shape {q0.shape}")
        check_within_limits(plant, q0)
        plant.SetDefaultPositions(q0)
    if welded:
        warnings.warn(repose, stacklevel=2)
    return HandScene(builder=builder, plant=plant, scene_graph=scene_graph, object_body=obj,
                     hand_model_instance=hand_instance, object_model_instance=obj.model_instance(), q0=q0,
                     mass=float(obj.default_mass()), model=str(model), couplings=tuple(chosen),
                     fixed_joints=tuple(wrist) if fix_wrist else (), wrist_joints=tuple(wrist), palm_body=palm_body,
                     changes=tuple(changes), mjcf=mj, options=dict(options, model=model),
                     parser_warnings=tuple(parser_lines))
