"""Checks of a model and a scene before Drake uses them, where Drake would end the process or load
something wrong without saying so: a model file's XML (joint limits, link masses), an MJCF file
sent to the plain parser, the object body (a free body of positive mass) and a ``q0`` beyond the
joint limits. :mod:`drake_grasp.scene` and :mod:`drake_grasp.hands` call them.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any
from xml.etree import ElementTree

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_grasp.errors import ModelError

__all__ = ["LIMIT_SLACK", "apply_joint_positions", "check_contact_model", "check_loaded_plant", "check_model_xml",
           "check_object_body", "check_within_limits", "is_mjcf", "massless_inertia", "scene_builder"]


def is_mjcf(path: Path) -> bool:
    """Whether ``path`` is an XML file whose root element is <mujoco>."""
    if path.suffix.lower() not in (".xml", ".mjcf") or not path.is_file():
        return False
    try:
        for _, element in ElementTree.iterparse(path, events=("start",)):
            return element.tag == "mujoco"
    except (ElementTree.ParseError, OSError):
        return False
    return False


def check_model_xml(path: Path, allow_massless_inertia: bool = False) -> dict:
    """Checks a URDF or SDF file before Drake's parser sees it; returns its links' masses {name: kg}.

    A joint whose lower position limit is above its upper one is a ModelError naming the joint
    (Drake's parser would end the process on it), so are a link mass Drake would replace by 1 kg (< 0,
    or 0 with a nonzero inertia unless ``allow_massless_inertia``: model_meshes.prepare_model_file
    then zeroes that inertia in its copy) and a primitive size <= 0. Other files, and files that are
    not XML, are left to Drake's parser and its messages (empty dict)."""
    suffix = path.suffix.lower()
    if suffix not in (".urdf", ".sdf"):
        return {}
    try:
        root = ElementTree.parse(path).getroot()
    except (ElementTree.ParseError, OSError):
        return {}
    for joint in root.iter("joint"):
        if suffix == ".urdf":
            limit = joint.find("limit")
            pairs = [] if limit is None else [(limit.get("lower"), limit.get("upper"))]
        else:
            pairs = [(lim.findtext("lower"), lim.findtext("upper")) for lim in joint.iter("limit")]
        for lower, upper in pairs:
            try:
                lo, hi = float(lower), float(upper)
            except (TypeError, ValueError):
                continue
            if lo > hi:
                raise ModelError(f"{path}: joint '{joint.get('name')}' has lower limit {lo:g} above its "
                                 f"upper limit {hi:g}")
    if suffix == ".urdf":
        _warn_zero_effort(path, root)
    _check_shapes(path, root, suffix)
    masses = {}
    for link in root.iter("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        text = inertial.find("mass").get("value") if suffix == ".urdf" and inertial.find("mass") is not None \
            else inertial.findtext("mass")
        try:
            mass = masses[link.get("name")] = float(text)
        except (TypeError, ValueError):
            continue
        spinning = massless_inertia(inertial, suffix) is not None
        if not mass >= 0 or (mass == 0 and spinning and not allow_massless_inertia):  # Drake: both 1 kg, silently
            raise ModelError(f"{path}: link '{link.get('name')}' has mass {text}" + (" with a nonzero inertia"
                             if mass == 0 else "") + ": Drake would load it as 1 kg; give its mass (> 0), or 0 with a "
                             "zero inertia for a massless frame")
    return masses


def massless_inertia(inertial, suffix: str):
    """The ``<inertia>`` element of an ``<inertial>`` whose mass is 0 but whose moments are not (Drake
    loads that link as 1 kg), else None."""
    text = inertial.find("mass").get("value") if suffix == ".urdf" and inertial.find("mass") is not None \
        else inertial.findtext("mass")
    inertia = inertial.find("inertia")
    if _number(text) != 0.0 or inertia is None:
        return None
    moments = [inertia.get(k) if suffix == ".urdf" else inertia.findtext(k) for k in ("ixx", "iyy", "izz")]
    return inertia if any(_number(v) != 0.0 for v in moments if v is not None) else None


def _number(text) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return float("nan")


def _check_shapes(path: Path, root, suffix: str) -> None:
    """A primitive shape with a size <= 0 or not finite is a ModelError naming it: sdformat puts its default in
    (a sphere of radius 0 or -0.05 loaded as a 1 m sphere, 0.95 m "inside" every finger)."""
    for shape in ("sphere", "cylinder", "capsule", "box"):
        for el in root.iter(shape):
            if suffix == ".urdf":
                values = [el.get(k) for k in ("radius", "length", "size") if el.get(k) is not None]
                values = [v for text in values for v in text.split()]
            else:
                values = [v for k in ("radius", "length", "size") if el.findtext(k) is not None
                          for v in el.findtext(k).split()]
            if any(not 0 < _number(v) < math.inf for v in values):
                raise ModelError(f"{path}: a <{shape}> has size {' '.join(values)}: every radius, length and side "
                                 "must be a finite number > 0")


def _warn_zero_effort(path: Path, root) -> None:
    """Drake's URDF parser makes no actuator for a transmission whose joint has effort 0 (a warning that
    names a cache copy at best): the joint is then unactuated, its torque held at zero."""
    driven = {j.get("name") for t in root.iter("transmission") for j in t.findall("joint")}
    zero = []
    for joint in root.iter("joint"):
        limit = joint.find("limit")
        try:
            effort = float(limit.get("effort")) if limit is not None and limit.get("effort") is not None else None
        except ValueError:
            continue
        if joint.get("name") in driven and effort == 0.0:
            zero.append(joint.get("name"))
    if zero:
        warnings.warn(f"{path}: joints {zero} have a transmission but effort limit 0: Drake makes no actuator for "
                      f"them, so they carry no torque (give them their real effort limits)", stacklevel=5)


def check_plant(plant, name: str = "plant"):
    """``plant`` if it is a finalized MultibodyPlant; a ModelError naming ``name`` otherwise (a string there had
    raised AttributeErrors from deep inside)."""
    if not isinstance(plant, MultibodyPlant):
        raise ModelError(f"{name} must be a finalized MultibodyPlant; got {type(plant).__name__}")
    if not plant.is_finalized():
        raise ModelError(f"{name} is not finalized: call plant.Finalize() first")
    return plant


def check_object_body(plant: MultibodyPlant, body, file_mass: float | None = None) -> None:
    """The object must be a free (floating) body of positive, finite mass: a ModelError otherwise.

    ``file_mass``: the mass its model file gives [kg], if known (Drake replaces a mass <= 0 by
    1 kg with only a warning, so the plant alone cannot tell)."""
    if not body.is_floating_base_body():
        raise ModelError(f"object_body '{body.name()}' is not a free body (it is welded or jointed to "
                         "another body): the object must be a floating body the hand holds")
    mass = body.default_mass() if file_mass is None else file_mass
    if not (np.isfinite(mass) and mass > 0):
        raise ModelError(f"object_body '{body.name()}' has mass {mass:g} kg in its model file; it must be > 0")


def check_not_a_hand_body(plant: MultibodyPlant, object_body) -> None:
    """A ModelError when ``object_body`` is (welded to) a body an actuated joint moves or carries: the palm
    as the object gave a 4-contact 'grasp' of hand-on-hand contacts (make_grasp_scene refuses it too)."""
    group = {int(b.index()) for b in plant.GetBodiesWeldedTo(object_body)} | {int(object_body.index())}
    if int(plant.world_body().index()) in group:  # an object welded to the world: not to a fixed palm through it
        group = {int(object_body.index())}
    for i in plant.GetJointActuatorIndices():
        joint = plant.get_joint_actuator(i).joint()
        ends = {int(joint.parent_body().index()), int(joint.child_body().index())}
        if ends & group:
            raise ModelError(f"object_body '{object_body.name()}' is part of the hand: actuated joint "
                             f"'{joint.name()}' connects it; name the object's own body")


LIMIT_SLACK = 1e-4  # [rad or m] a q0 this far beyond a joint limit still passes (e.g. a state SAP ended in)


def check_within_limits(plant: MultibodyPlant, q) -> None:
    """A ModelError naming the first joint whose position in ``q`` (nq,) lies beyond its limits by more
    than :data:`LIMIT_SLACK` (a q0 the hand cannot take: its simulation would start by snapping back)."""
    if not np.abs(q).max(initial=0.0) < 1e6:  # (1e200 m surfaced as "n_W must be a finite nonzero 3-vector")
        raise ModelError(f"q0 entries must be finite and within 1e6 (m or rad); got max |q0| = {np.abs(q).max():g}")
    for index in plant.GetFloatingBaseBodies():  # a zero quaternion: a raw RuntimeError later (object_weight)
        body = plant.get_body(index)
        i = body.floating_positions_start()
        if body.has_quaternion_dofs() and not np.linalg.norm(q[i : i + 4]) > 1e-6:
            raise ModelError(f"q0: the quaternion of '{body.name()}' (entries {i}..{i + 3}) is zero")
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    bad = np.flatnonzero((q < lower - LIMIT_SLACK) | (q > upper + LIMIT_SLACK))
    if bad.size:
        k = int(bad[0])
        for i in plant.GetJointIndices():
            joint = plant.get_joint(i)
            if joint.position_start() <= k < joint.position_start() + joint.num_positions():
                raise ModelError(f"q0 puts joint '{joint.name()}' at {q[k]:g}, outside its limits "
                                 f"[{lower[k]:g}, {upper[k]:g}]")
        raise ModelError(f"q0[{k}] = {q[k]:g} is outside its limits [{lower[k]:g}, {upper[k]:g}]")


def check_loaded_plant(plant: MultibodyPlant, scene_graph, contact_model: str, model=None) -> None:
    """After Finalize: a warning for actuators of a user's ``model`` file with no effort limit (Drake reads
    a URDF ``<limit>`` without ``effort`` and an SDFormat joint without ``<effort>`` as unlimited: the
    analysis then "holds" with any torque), and :func:`check_contact_model`."""
    if model is not None:
        unlimited = [plant.get_joint_actuator(a).name() for a in plant.GetJointActuatorIndices()
                     if not np.isfinite(plant.get_joint_actuator(a).effort_limit())]
        if unlimited:
            warnings.warn(f"{Path(os.fspath(model)).name}: actuators {unlimited} have no effort limit: the analysis "
                          "and the controller treat their torques as unlimited (give the joints their effort limits, "
                          "or torque_limits= to the controller)", UserWarning, stacklevel=3)
    check_contact_model(plant, scene_graph, contact_model)


def check_contact_model(plant: MultibodyPlant, scene_graph, contact_model: str) -> None:
    """``contact_model="hydroelastic"`` needs every collision geometry to have a hydroelastic
    representation, or Drake fails at the first contact query (a ModelError here, naming them)."""
    if contact_model != "hydroelastic":
        return
    inspector = scene_graph.model_inspector()
    bare = [inspector.GetName(g) for g in inspector.GetAllGeometryIds()
            if inspector.GetProximityProperties(g) is not None
            and not inspector.GetProximityProperties(g).HasProperty("hydroelastic", "compliance_type")]
    if bare:
        raise ModelError(f"contact_model='hydroelastic' needs hydroelastic proximity properties on every collision "
                         f"geometry; {len(bare)} have none (e.g. {bare[:3]}): use 'point' or "
                         "'hydroelastic_with_fallback' (point contact where they are missing)")


def apply_joint_positions(plant, q, joint_positions: Mapping[str, Any]) -> np.ndarray:
    """``q`` (nq,) with the named joints' positions set (a mapping joint name -> value(s) [rad or m]);
    a ModelError names an unknown joint or a value of the wrong size."""
    q = np.array(q, dtype=float)
    for joint_name, value in joint_positions.items():
        if not isinstance(joint_name, str):  # (HasJointNamed raised a raw TypeError)
            raise ModelError(f"q0 mapping keys are joint names; got {joint_name!r}")
        if not plant.HasJointNamed(joint_name):
            names = [plant.get_joint(i).name() for i in plant.GetJointIndices()]
            raise ModelError(f"q0 names joint '{joint_name}', which is not in the plant; joints: {names}")
        joint = plant.GetJointByName(joint_name)
        try:
            values = np.atleast_1d(np.asarray(value, dtype=float))
        except (TypeError, ValueError):
            raise ModelError(f"q0['{joint_name}'] must be numeric; got {value!r}") from None
        if values.shape != (joint.num_positions(),) or not np.all(np.isfinite(values)):
            raise ModelError(
                f"q0['{joint_name}'] must have {joint.num_positions()} finite value(s); got {values.tolist()}"
            )
        q[joint.position_start() : joint.position_start() + joint.num_positions()] = values
    return q


def scene_builder(builder):
    """``builder`` (a new DiagramBuilder if None) that a scene's plant can go into: a ModelError for
    something else, a built one, or one that holds a scene already (two plants named "plant" end
    the process in Drake's Build, a failed DRAKE_DEMAND)."""
    from pydrake.systems.framework import DiagramBuilder

    if builder is None:
        return DiagramBuilder()
    if not isinstance(builder, DiagramBuilder):
        raise ModelError(f"builder must be a pydrake DiagramBuilder; got {type(builder).__name__}")
    if builder.already_built():
        raise ModelError("builder has been built already: give a new DiagramBuilder")
    taken = [name for name in ("plant", "scene_graph") if builder.HasSubsystemNamed(name)]
    if taken:
        raise ModelError(f"builder already holds a system named {taken} (Drake names every MultibodyPlant 'plant'): "
                         "rename the first scene's (scene.plant.set_name('plant_a'), scene.scene_graph.set_name"
                         "('scene_graph_a')) before adding another, or build it in its own builder")
    return builder
