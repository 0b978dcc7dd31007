"""Mounting a URDF/SDF hand whose root has no joint to the world.

Drake gives every body without an inboard joint a floating joint at ``Finalize``. Most
third-party hand URDFs have no world joint (on the robot, the arm is the hand's base), so the
hand would fall with its object while the analysis treats its palm as fixed (a user's Dexmate
F5D6 hand: 1.23 m of free fall in 0.5 s, reported "lost"). :func:`weld_free_roots` welds each
such root of the hand to the world before ``Finalize``, at the pose that puts the palm where an
MJCF hand is posed (:func:`~drake_grasp.hands.make_hand_scene`: ``palm_normal`` along +z_W,
``finger_axis`` along +x_W, the object's centre at the origin). The palm's pose relative to the
roots, at the default joint positions, comes from a second parse of the file into a scratch
plant (no geometry: a fraction of the first parse). A hand joined to the world in its file is
left where the file puts it.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from drake_grasp.errors import ModelError, check_choice
from drake_grasp.model_checks import check_not_a_hand_body
from drake_grasp.parser_log import collect_parser_warnings

__all__ = ["free_roots", "no_actuators_message", "palm_rotation", "warn_actuated_base", "weld_at_file_pose",
           "weld_free_roots", "wrist_names"]


def free_roots(plant, instance) -> list:
    """The bodies of model ``instance`` that no joint has as its child (before ``Finalize``): the
    ones Drake would make floating."""
    world = plant.world_body().index()
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    return [plant.get_body(b) for b in plant.GetBodyIndices(instance) if b not in children and b != world]


def palm_rotation(palm_normal, finger_axis) -> np.ndarray:
    """R_WP turning the palm normal (out of the palm face, in P) to +z_W and the finger axis (in P,
    made orthogonal to it) to +x_W; None, None: the Shadow palm's (-y_P, +z_P)."""
    vectors = []
    for name, v, default in (("palm_normal", palm_normal, (0.0, -1.0, 0.0)), ("finger_axis", finger_axis,
                                                                             (0.0, 0.0, 1.0))):
        try:
            a = np.asarray(default if v is None else v, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            a = np.zeros(0)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 1e-9:
            raise ModelError(f"{name} must be a finite nonzero (3,) vector in the palm frame; got {v!r}")
        vectors.append(a / np.linalg.norm(a))
    n, f = vectors
    f = f - (f @ n) * n
    if not np.linalg.norm(f) > 1e-6:
        raise ModelError(f"finger_axis {finger_axis!r} is parallel to palm_normal {palm_normal!r}")
    f /= np.linalg.norm(f)
    return np.vstack([f, np.cross(n, f), n])  # rows: R_WP maps f -> x_W, n x f -> y_W, n -> z_W


def weld_free_roots(plant, instances, hand_file, package_map, palm_body: str, X_WP, root_pose: str = "palm_up") -> list:
    """Welds the free roots of the hand's model ``instances`` (all that ``hand_file`` made: an SDF
    with nested models makes several) to the world: ``root_pose="palm_up"`` so that the palm body
    sits at ``X_WP`` (a RigidTransform) at the default joint positions, ``"file"`` at their poses in
    the file (the file's frame at W's origin; a hand that was floating, analysed as the file poses it).

    Args:
        plant: the (not finalized) MultibodyPlant holding the hand. instances: its model instances.
        hand_file: the file they were parsed from; package_map: the parser's PackageMap.
        palm_body: the palm's body name. X_WP: the palm's pose in W. root_pose: "palm_up" or "file".

    Returns:
        The names of the welded bodies ([] when the file joins the hand to the world).

    Raises:
        ModelError: ``palm_body`` is not a body of the hand (the message lists them), or the file
            does not parse again.
    """
    check_choice("root_pose", root_pose, ("palm_up", "file"), error=ModelError)
    roots = [body for instance in instances for body in free_roots(plant, instance)]
    if not roots:
        return []
    X_WF = RigidTransform()  # the file's frame F in W
    if root_pose == "palm_up":
        scratch = MultibodyPlant(0.0)
        parser = Parser(scratch)
        parser.package_map().AddMap(package_map)
        try:
            with collect_parser_warnings():  # (the first parse reported them)
                copies = parser.AddModels(str(hand_file))
        except (RuntimeError, ValueError, SystemExit) as exc:
            raise ModelError(f"Drake cannot parse the hand model {hand_file} again: {str(exc).splitlines()[0]}") \
                from exc
        palm = [scratch.GetBodyByName(palm_body, c) for c in copies if scratch.HasBodyNamed(palm_body, c)]
        if not palm:
            names = sorted(scratch.get_body(b).name() for c in copies for b in scratch.GetBodyIndices(c))
            raise ModelError(f"palm_body '{palm_body}' is not a body of the hand; its bodies: {names}")
        for body in (b for c in copies for b in free_roots(scratch, c)):
            scratch.WeldFrames(scratch.world_frame(), body.body_frame(), scratch.GetDefaultFloatingBaseBodyPose(body))
        scratch.Finalize()
        X_FP = scratch.EvalBodyPoseInWorld(scratch.CreateDefaultContext(), palm[0])
        X_WF = X_WP.multiply(X_FP.inverse())
    for body in roots:
        X_FB = plant.GetDefaultFloatingBaseBodyPose(body)  # the file's pose of the root (identity in a URDF)
        plant.WeldFrames(plant.world_frame(), body.body_frame(), X_WF.multiply(X_FB))
    return [body.name() for body in roots]


def weld_at_file_pose(plant, instances, object_body, file_name: str) -> list:
    """The user-model route (``make_grasp_scene(file, object_body=...)``): welds the free roots of
    ``instances`` but the object body (named ``object_body``) to the world at their poses in the file,
    with a warning (Drake would let such a hand fall: a helper's URDF hand fell 1.28 m in a run
    reported "lost" with no word why). Returns the welded bodies' names."""
    if isinstance(object_body, str) and not plant.HasBodyNamed(object_body):
        return []  # (a misspelt object: its error comes next, with no weld warning about the object before it)
    free = [b for instance in instances for b in free_roots(plant, instance)]
    named = [b for b in free if isinstance(object_body, str) and b.name() == object_body]
    if named:  # the hand's free root named as the object: its error now, before a weld warning about the object
        check_not_a_hand_body(plant, named[0])
    roots = [b for b in free if b not in named]
    for body in roots:
        plant.WeldFrames(plant.world_frame(), body.body_frame(), plant.GetDefaultFloatingBaseBodyPose(body))
    if roots:
        warnings.warn(f"{file_name}: root bodies {[b.name() for b in roots]} had no joint to the world (Drake would "
                      "let the hand fall): welded at the file's pose", UserWarning, stacklevel=3)
    return [b.name() for b in roots]


def wrist_names(wrist_joints):
    """``wrist_joints`` as a tuple of names (a str is one name; None stays None), duplicates dropped."""
    if wrist_joints is None:
        return None
    names = [wrist_joints] if isinstance(wrist_joints, str) else wrist_joints
    try:
        names = list(names)
    except TypeError:
        raise ModelError(f"wrist_joints must be joint names (a str or a sequence of str); got {wrist_joints!r}") \
            from None
    if not all(isinstance(n, str) for n in names):
        raise ModelError(f"wrist_joints must be joint names (a str or a sequence of str); got {wrist_joints!r}")
    return tuple(dict.fromkeys(names))


def warn_actuated_base(plant, palm, named, model, check_named: bool = False) -> list:
    """Warns of actuated joints between the world and the ``palm`` body that are not in ``named`` (the
    wrist joints the caller knows): ``close_hand`` moves them as finger joints and the palm's forces are
    active (a helper's URDF wrist turned 0.15 rad while closing and the grasp was lost). Returns them.
    ``check_named``: ``named`` must be joints of that chain (a ModelError otherwise: a finger joint named as
    the wrist froze the finger, a misspelt name was kept); False where an import removed them (MJCF)."""
    parent_joint = {int(plant.get_joint(j).child_body().index()): plant.get_joint(j) for j in plant.GetJointIndices()}
    actuated = {plant.get_joint_actuator(a).joint().name() for a in plant.GetJointActuatorIndices()}
    found, body, chain = [], palm, set()
    while int(body.index()) in parent_joint:
        joint = parent_joint[int(body.index())]
        chain.add(joint.name())
        if joint.name() in actuated and joint.name() not in named:
            found.append(joint.name())
        body = joint.parent_body()
    off = [name for name in named if name not in chain] if check_named else []
    if off:  # (a finger joint named as the wrist froze the finger; a misspelt one was kept)
        raise ModelError(f"wrist_joints {off} are not joints between the world and the palm; those are "
                         f"{sorted(chain)}")
    if found:
        warnings.warn(f"{Path(str(model)).name}: actuated joints {found[::-1]} lie between the world and the palm: "
                      "close_hand moves them and the palm's forces are active; name them wrist_joints (--wrist-joints) "
                      "to weld them (fix_wrist, the default) or to keep them (fix_wrist=False)", UserWarning,
                      stacklevel=3)
    return found


def no_actuators_message(model, welded, urdf: bool) -> str:
    """The error for a hand with no actuators, with the fix a URDF needs."""
    text = f"hand model {model} has no actuators (after welding {list(welded)})"
    if urdf:
        text += ("; a URDF declares them as <transmission> elements (a SimpleTransmission with an <actuator> and a "
                 "<joint> each, which Drake reads); effort limits alone make none")
    return text
