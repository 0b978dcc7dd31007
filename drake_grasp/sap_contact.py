"""SAP's contact parameters read from a plant, for the compliance model (:mod:`drake_grasp.compliance`).

SAP's contact model (Drake 1.51, ``multibody/contact_solvers/sap/sap_friction_cone_constraint.{h,cc}``,
``multibody/plant/sap_driver.cc``, ``multibody/plant/contact_properties.cc``,
``discrete_update_manager.cc``), which :meth:`GraspCompliance.from_plant` reads:

* the pair stiffness is the series combination ``k = k_A k_B / (k_A + k_B)`` of the two
  geometries' ``point_contact_stiffness``; the dissipation time scale is the SUM of their
  ``relaxation_time`` (default 0.1 s each); ``hunt_crossley_dissipation`` is ignored by SAP;
* normal: ``γ_n/δt = (−k φ − τ_d k v_n)₊`` (a Kelvin–Voigt element, damping ``c_n = τ_d k``),
  unless the contact is near-rigid: ``R_n = max(β²/(4π²) w, 1/(δt k (δt + τ_d)))`` with
  ``β = plant.get_sap_near_rigid_threshold()`` (1.0) and ``w`` the contact's Delassus estimate;
  the static stiffness is then ``k_eff = 1/(δt (δt + τ_d) R_n) <= k``;
* friction is regularized: in stiction ``γ_t = −v_t/R_t`` with ``R_t = σ w``, ``σ = 1e-3``
  (hard-coded in ``sap_driver.cc``): a viscous element of damping ``c_t = 1/(σ w δt)`` [N·s/m]
  and NO tangential spring. A loaded SAP contact therefore creeps at ``v_t = f_t / c_t``; its
  static tangential stiffness is zero. :func:`predict_contact_history` integrates that;
  the static :func:`predict_contact_forces` uses ``k_t`` (an elastic pad, the real-hand case);
* ``w = ‖W_i‖_F / 3``, ``W_i = J_i diag(M + δt D)⁻¹ J_iᵀ`` (``SapModel::CalcDelassusDiagonalApproximation``:
  the inverse of the DIAGONAL of each tree's dynamics matrix, ``D`` the joint damping), ``J_i``
  the relative velocity Jacobian of the pair.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable

from drake_grasp._records import array_equality
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.grasp import real_number

__all__ = ["SAP_SIGMA", "HandJacobians", "SapParameters", "actuator_joint_stiffness", "contact_penetrations",
           "geometry_parameters", "hand_jacobians", "joint_damping_vector", "sap_parameters", "series_stiffness"]

SAP_SIGMA = 1.0e-3
"""SAP's friction regularization σ (``sap_driver.cc``, not exposed by MultibodyPlant)."""

DEFAULT_RELAXATION_TIME = 0.1  # [s] per geometry, discrete_update_manager.cc


def series_stiffness(k1: float, k2: float) -> float:
    """``k1 k2 / (k1 + k2)``, the stiffness of two springs in series (inf acts as rigid)."""
    if np.isinf(k1):
        return k2
    if np.isinf(k2):
        return k1
    return k1 * k2 / (k1 + k2)


@array_equality
@dataclass(frozen=True)
class HandJacobians:
    """The hand's velocity coordinates and the contacts' Jacobians at a configuration.

    Attributes:
        J: (3n, nv) the hand points' velocity Jacobians in contact frames (hand velocities only).
        J_rel: n × (3, nv_plant) relative (hand point minus object point) Jacobians in W.
        v_idx: (nv,) plant velocity indices of the hand (joints of model instances with actuators).
        v_names: their names. B: (nv, nu) the actuation matrix's rows of those velocities.
        inspector: the SceneGraph inspector, or None. object_body: the object body, or None.
        geometry_context: the SceneGraph context the inspector reads (kept alive with it), or None.
    """

    J: np.ndarray
    J_rel: list
    v_idx: np.ndarray
    v_names: tuple
    B: np.ndarray
    inspector: Any
    object_body: Any
    geometry_context: Any = None


def hand_jacobians(plant, context, contacts: Sequence, *, object_body=None, scene_graph=None) -> HandJacobians:
    """:class:`HandJacobians` of ``contacts`` (Contact objects) at the plant ``context``."""
    inspector = geometry_context = None
    port = plant.get_geometry_query_input_port()
    if port.HasValue(context):
        inspector = port.Eval(context).inspector()
    elif scene_graph is not None:
        # A context's inspector, not model_inspector(): the SceneGraph fills in the proximity
        # properties a model leaves out (its config's default point stiffness, ...) in the geometry
        # state of a context, which is what SAP then uses (e.g. every MJCF hand geometry).
        geometry_context = scene_graph.CreateDefaultContext()
        inspector = scene_graph.get_query_output_port().Eval(geometry_context).inspector()
    if inspector is not None:
        known = set(inspector.GetAllGeometryIds())
        foreign = [c.name for c in contacts for gid in (c.hand_geometry, c.object_geometry)
                   if gid is not None and gid not in known]
        if foreign:
            raise ModelError(f"contacts {sorted(set(foreign))}: their geometry is not in this plant's SceneGraph "
                             f"(a grasp of another scene?)")
    # Hand velocities: those of the joints of model instances that own an actuator.
    instances = {plant.get_joint_actuator(i).joint().model_instance() for i in plant.GetJointActuatorIndices()}
    v_idx, v_names = [], []
    for instance in sorted(instances, key=int):
        for j in plant.GetJointIndices(instance):
            joint = plant.get_joint(j)
            for k in range(joint.num_velocities()):
                v_idx.append(joint.velocity_start() + k)
                v_names.append(joint.name() if joint.num_velocities() == 1 else f"{joint.name()}[{k}]")
    order = np.argsort(v_idx)
    v_idx = np.array(v_idx, dtype=int)[order]
    v_names = tuple(np.array(v_names, dtype=object)[order])
    n = len(contacts)
    B = plant.MakeActuationMatrix()[v_idx]
    world = plant.world_frame()
    J = np.zeros((3 * n, v_idx.size))
    J_rel = []
    if isinstance(object_body, str):
        if not plant.HasBodyNamed(object_body):
            raise ModelError(f"object_body '{object_body}' is not a body of the plant")
        object_body = plant.GetBodyByName(object_body)
    for i, c in enumerate(contacts):
        body = plant.get_body(BodyIndex(c.body_index))
        Jv = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV, body.body_frame(), c.p_BC,
                                                     world, world)
        J[3 * i: 3 * i + 3] = c.R_WC.T @ Jv[:, v_idx]
        J_rel.append(Jv)
        if inspector is not None and c.object_geometry is not None and object_body is None:
            object_body = plant.GetBodyFromFrameId(inspector.GetFrameId(c.object_geometry))
    if object_body is not None:
        X_WO = plant.EvalBodyPoseInWorld(context, object_body)
        for i, c in enumerate(contacts):
            p_OC = X_WO.inverse().multiply(c.p_WC)
            Jo = plant.CalcJacobianTranslationalVelocity(context, JacobianWrtVariable.kV,
                                                         object_body.body_frame(), p_OC, world, world)
            J_rel[i] = J_rel[i] - Jo
    return HandJacobians(J, J_rel, v_idx, v_names, B, inspector, object_body, geometry_context)


def joint_damping_vector(plant, context) -> np.ndarray:
    """(nv,) every joint's viscous damping [N·m·s/rad or N·s/m] on the plant's velocities (0 where none)."""
    damping = np.zeros(plant.num_velocities())
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.num_velocities():
            start = joint.velocity_start()
            damping[start : start + joint.num_velocities()] = joint.GetDampingVector(context)
    return damping


def geometry_parameters(inspector, contacts: Sequence):
    """Per contact: the series ``point_contact_stiffness`` of its two geometries (NaN if unknown),
    the sum of their ``relaxation_time`` (NaN without geometries) and what was read (a dict)."""
    n = len(contacts)
    info: dict[str, Any] = dict(source="plant", contacts=[])
    k_geom = np.full(n, np.nan)
    tau_d = np.full(n, np.nan)
    for i, c in enumerate(contacts):
        entry = dict(name=c.name)
        if inspector is not None and c.hand_geometry is not None and c.object_geometry is not None:
            ks, taus = [], []
            for gid in (c.hand_geometry, c.object_geometry):
                props = inspector.GetProximityProperties(gid)
                k_g = None
                if props is not None and props.HasProperty("material", "point_contact_stiffness"):
                    k_g = float(props.GetProperty("material", "point_contact_stiffness"))
                ks.append(k_g)
                t_g = DEFAULT_RELAXATION_TIME
                if props is not None and props.HasProperty("material", "relaxation_time"):
                    t_g = float(props.GetProperty("material", "relaxation_time"))
                taus.append(t_g)
                entry.setdefault("hunt_crossley_dissipation", []).append(
                    float(props.GetProperty("material", "hunt_crossley_dissipation"))
                    if props is not None and props.HasProperty("material", "hunt_crossley_dissipation") else None)
            entry.update(point_contact_stiffness=ks, relaxation_time=taus)
            if all(k is not None for k in ks):
                k_geom[i] = series_stiffness(*ks)
            tau_d[i] = sum(taus)
        info["contacts"].append(entry)
    return k_geom, tau_d, info


@array_equality
@dataclass(frozen=True)
class SapParameters:
    """SAP's effective contact parameters (None/zeros for a plant that is not discrete SAP).

    Attributes:
        k_effective: (n,) static normal stiffness [N/m] (near-rigid regime included) or None.
        tau_d: (n,) dissipation time scale [s]. c_t: (n,) regularized-stiction damping [N·s/m].
        info: what was computed (Delassus estimates, near-rigid flags, ...).
    """

    k_effective: np.ndarray | None
    tau_d: np.ndarray
    c_t: np.ndarray
    info: dict


def sap_parameters(plant, context, kn: np.ndarray, tau_d: np.ndarray, J_rel, *, sigma: float = SAP_SIGMA
                   ) -> SapParameters:
    """SAP's near-rigid regime, normal damping and regularized stiction for contacts of stiffness ``kn``."""
    sigma = real_number("sigma", sigma)
    if not (math.isfinite(sigma) and sigma > 0):
        raise GraspInputError(f"sigma (SAP's friction regularization) must be finite and > 0; got {sigma!r}")
    n = kn.size
    time_step = float(plant.time_step())
    sap = time_step > 0 and "Sap" in str(plant.get_discrete_contact_approximation())
    info = dict(time_step=time_step, sap=bool(sap), sigma=float(sigma))
    taud = np.where(np.isfinite(tau_d), tau_d, 2 * DEFAULT_RELAXATION_TIME)
    if not sap:
        return SapParameters(None, taud, np.zeros(n), info)
    M = plant.CalcMassMatrix(context)
    damping = joint_damping_vector(plant, context)
    A_inv = 1.0 / (np.diag(M) + time_step * damping)
    beta = float(plant.get_sap_near_rigid_threshold())
    w = np.array([np.linalg.norm((Jr * A_inv) @ Jr.T) / 3.0 for Jr in J_rel])
    Rn_compliant = 1.0 / (time_step * kn * (time_step + taud))
    Rn_rigid = beta**2 / (4 * np.pi**2) * w
    near_rigid = Rn_rigid > Rn_compliant
    k_eff = 1.0 / (time_step * (time_step + taud) * np.maximum(Rn_rigid, Rn_compliant))
    with np.errstate(divide="ignore", invalid="ignore"):
        c_t = np.where(w > 0, 1.0 / (sigma * w * time_step), 0.0)
    info.update(delassus=w.tolist(), near_rigid=near_rigid.tolist(), k_geometry=kn.tolist(),
                dissipation_time_scale=taud.tolist(), near_rigid_threshold=beta,
                creep_velocity_per_newton=(1.0 / c_t).tolist())
    return SapParameters(k_eff, taud, c_t, info)


def actuator_joint_stiffness(plant, v_idx: np.ndarray) -> np.ndarray:
    """(nv, nv) joint stiffness from the actuators: Kp of PD-controlled ones, 0 for torque actuators."""
    nv = v_idx.size
    Kq = np.zeros((nv, nv))
    pos = {int(v): k for k, v in enumerate(v_idx)}
    for a in plant.GetJointActuatorIndices():
        act = plant.get_joint_actuator(a)
        if act.has_controller():
            joint = act.joint()
            for k in range(joint.num_velocities()):
                r = pos[joint.velocity_start() + k]
                Kq[r, r] += float(act.get_controller_gains().p)
    return Kq


def contact_penetrations(plant, context, object_body, contacts: Sequence, *, max_distance: float = 5e-3) -> np.ndarray:
    """(n,) penetration depth [m] (``max(0, −signed distance)``) of each contact's hand geometry into the
    object at ``context`` (a root context of the scene's diagram, or a plant context whose geometry port
    is connected): what a kinematic closing (:func:`~drake_grasp.closing.close_hand`) leaves, and what
    :func:`~drake_grasp.prediction.predict_contact_history` takes as the preload ``λ0_n = k_n · depth``.
    Contacts are matched to the hand–object pairs by their ``hand_geometry`` (the deepest pair of that
    geometry); a contact without a geometry or without a pair within ``max_distance`` gets 0.
    ``grasp_from_plant`` re-evaluates contacts at distance 0, so ask the geometry here."""
    from drake_grasp.hand_contacts import find_hand_contacts  # hand_contacts builds on scenes and proximity

    found = find_hand_contacts(plant, context, object_body, distance_tol=max_distance, near_distance=max_distance)
    deepest: dict = {}
    for c in list(found.touching) + list(found.near):
        deepest[c.hand_geometry] = min(deepest.get(c.hand_geometry, np.inf), float(c.distance))
    return np.array([max(0.0, -deepest.get(c.hand_geometry, 0.0)) if c.hand_geometry is not None else 0.0
                     for c in contacts])
