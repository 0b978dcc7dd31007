"""Couplings in H: actuated generalized forces of coupled joints, zero-torque rows, verdicts.

With couplings ``q0 = r q1 + offset`` the hand's velocities are ``v = T v_ind``
(a coupled joint0's column folded into its joint1's). The generalized force the
contacts load an independent coordinate with is ``T^T J^T R x``; on the actuated
ones A, ``tau = (T^T B)_A^{-1} (T^T J^T R)_A x`` — for a coupled pair the J1
actuator row is the J1 row plus ``r`` times the J0 row (``tau1 + r tau0``). An
independent hand coordinate U with no actuator (unactuated, uncoupled) cannot
resist: ``(T^T J^T R)_U x = 0`` is a constraint of every force problem,
returned as ``zero_rows``; dropping it instead would treat the joint as welded.

Conventions of :mod:`drake_grasp.grasp`: ``x_i = (t1, t2, n)`` the force the hand
applies on the object in contact frame C_i (n into the object), ``J`` the
translational velocity Jacobian (w.r.t. v) of the hand-fixed contact point in W,
``R = R_WC``; ``tau`` [N·m] in the plant's actuator order.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.analysis import active_feasibility, active_force_closure, mu_threshold
from drake_grasp.contacts import grasp_from_plant
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.example import gravity_wrench
from drake_grasp.grasp import GraspModel
from drake_grasp.hand_contacts import TOUCHING_DISTANCE, find_hand_contacts
from drake_grasp.hands import as_couplings
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.model_checks import check_plant
from drake_grasp.scene import plant_context_of
from drake_grasp.subspaces import decompose
from drake_grasp.wrench_metric import check_positive

__all__ = ["ActuationMap", "CoupledGrasp", "actuation_map", "compare_verdicts", "coupled_grasp", "heaviest_held",
           "satisfy_couplings"]

_ZERO_TORQUE = 1e-9  # [N·m] the "zero" torque limit of an unactuated, uncoupled joint


@array_equality
@dataclass(frozen=True)
class ActuationMap:
    """From per-joint generalized forces to actuator torques, couplings included.

    Attributes:
        E: (nu, nv) ``tau_act = E @ tau_v`` for generalized forces ``tau_v`` balancing
            the contacts (rows in actuator order; a J1 row adds ``r`` times the J0 column).
        Z: (nz, nv) rows of the unactuated, uncoupled hand coordinates: ``Z @ tau_v = 0``.
        T: (nv, n_ind) ``v = T v_ind`` (identity columns; a coupled joint0 column folded
            into its joint1 column).
        free_joints: names of the ``Z`` rows' joints.
        couplings: the couplings used.
    """

    E: np.ndarray
    Z: np.ndarray
    T: np.ndarray
    free_joints: tuple
    couplings: tuple


def satisfy_couplings(plant, q, couplings: Sequence = ()) -> np.ndarray:
    """``q`` (nq,) with every coupled joint set from its driver: ``q[joint0] = ratio q[joint1] + offset``
    (a configuration the plant's coupler constraints accept; a closing that moves along
    ``dq0 = ratio dq1`` from it keeps it so). Joints the plant does not have are left alone (the
    couplings are checked where they are added)."""
    q = np.array(q, dtype=float)
    for c in as_couplings(couplings):
        if plant.HasJointNamed(c.joint0) and plant.HasJointNamed(c.joint1):
            j0, j1 = plant.GetJointByName(c.joint0), plant.GetJointByName(c.joint1)
            if j0.num_positions() == 1 and j1.num_positions() == 1:
                q[j0.position_start()] = c.ratio * q[j1.position_start()] + c.offset
    return q


def actuation_map(plant, couplings: Sequence = (), *, hand_instances=None) -> ActuationMap:
    """The :class:`ActuationMap` of a plant's hand joints under ``couplings``.

    Raises:
        ModelError: a coupling naming a joint that is not in the plant or not single-dof,
            or actuators that do not map one-to-one onto independent coordinates.
    """
    couplings = as_couplings(couplings)
    nv = check_plant(plant).num_velocities()
    if hand_instances is None:
        hand_instances = {plant.get_joint_actuator(i).joint().model_instance()
                          for i in plant.GetJointActuatorIndices()}
    hand_dofs = []
    names = {}
    for j in plant.GetJointIndices():
        joint = plant.get_joint(j)
        if joint.model_instance() in hand_instances and joint.num_velocities() == 1:
            hand_dofs.append(joint.velocity_start())
            names[joint.velocity_start()] = joint.name()
    index = {}
    for k, c in enumerate(couplings):
        for jn in (c.joint0, c.joint1):
            if not plant.HasJointNamed(jn) or plant.GetJointByName(jn).num_velocities() != 1:
                raise ModelError(f"couplings[{k}] names '{jn}', which is not a one-dof joint of the plant")
        index[plant.GetJointByName(c.joint0).velocity_start()] = (plant.GetJointByName(c.joint1).velocity_start(),
                                                                  c.ratio)
    T = np.eye(nv)
    for dep in index:
        root, factor, seen = dep, 1.0, set()
        while root in index:
            if root in seen:
                raise ModelError(f"couplings form a cycle through joint '{names.get(root, root)}'")
            seen.add(root)
            root, r = index[root]
            factor *= r
        T[dep, :] = 0.0
        T[dep, root] = factor
    independent = [i for i in range(nv) if i not in index]
    T = T[:, independent]
    B = plant.MakeActuationMatrix()
    TB = T.T @ B  # (n_ind, nu)
    hand_ind = [k for k, i in enumerate(independent) if i in names]
    act = [k for k in hand_ind if np.any(TB[k] != 0.0)]
    free = [k for k in hand_ind if not np.any(TB[k] != 0.0)]
    TBa = TB[act]
    if TBa.shape[0] > TBa.shape[1] or np.linalg.matrix_rank(TBa) < TBa.shape[0]:
        raise ModelError(f"{TBa.shape[1]} actuators cannot drive {TBa.shape[0]} independent coordinates")
    # One actuator per coordinate: the inverse. Redundant actuators (more than coordinates)
    # share the generalized force by the minimum-norm split.
    E = np.linalg.pinv(TBa) @ T.T[act]
    return ActuationMap(E=E, Z=T.T[free], T=T, free_joints=tuple(names[independent[k]] for k in free),
                        couplings=couplings)


@array_equality
@dataclass(frozen=True)
class CoupledGrasp:
    """A grasp whose H accounts for couplings.

    Attributes:
        grasp: GraspModel with the coupled H (nu × 3n) and the plant's torque limits.
        zero_rows: (nz, 3n) ``zero_rows @ x = 0`` for unactuated, uncoupled joints.
        grasp_with_zero_rows: GraspModel with H stacked ``[H; zero_rows]`` and limits
            ±1e-9 N·m on those rows (GraspModel needs tau_min < tau_max), so every
            torque-limited problem enforces them.
        idle_actuators: names of actuators whose H row is zero (no contact on any link they move).
        free_joints: names of the joints of ``zero_rows``.
        uncoupled: the GraspModel of :func:`grasp_from_plant` (coupled joints' rows dropped).
    """

    grasp: GraspModel
    zero_rows: np.ndarray
    grasp_with_zero_rows: GraspModel
    idle_actuators: tuple
    free_joints: tuple
    uncoupled: GraspModel


def coupled_grasp(plant, context, object_body, *, couplings=(), contacts=None, mu=None,
                  distance_tol: float = TOUCHING_DISTANCE) -> CoupledGrasp:
    """G and the coupled H at ``context`` (contacts discovered per pair, or given).

    ``H = E J^T R`` with ``J`` (3×nv per contact) the translational Jacobian of the
    hand-fixed contact point in W and ``R = R_WC`` (see :class:`ActuationMap`).
    """
    plant_context = plant_context_of(plant, context)
    if contacts is None:
        contacts = find_hand_contacts(plant, plant_context, object_body, distance_tol=distance_tol,
                                      near_distance=max(5e-3, distance_tol)).touching
        if not contacts:
            raise ModelError(f"no hand contact within distance_tol={distance_tol} m of the object")
    base = grasp_from_plant(plant, plant_context, object_body, mu=mu, contacts=contacts)
    amap = actuation_map(plant, couplings)
    # H = E J^T R and the zero rows Z J^T R, the same way the controller updates H per step.
    H = ContactKinematics(plant, object_body, base.contacts, actuation=amap.E).update_H(plant_context)
    Zx = ContactKinematics(plant, object_body, base.contacts, actuation=amap.Z).update_H(plant_context) \
        if amap.Z.shape[0] else np.zeros((0, H.shape[1]))
    names = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
    idle = tuple(nm for nm, row in zip(names, H, strict=True) if not np.any(np.abs(row) > 1e-12))
    kw = dict(contact_names=base.contact_names, contacts=base.contacts)
    grasp = GraspModel(base.G, H, base.mu, tau_min=base.tau_min, tau_max=base.tau_max, **kw)
    z = np.full(Zx.shape[0], _ZERO_TORQUE)
    with_rows = GraspModel(base.G, np.vstack([H, Zx]), base.mu, tau_min=np.concatenate([base.tau_min, -z]),
                           tau_max=np.concatenate([base.tau_max, z]), **kw)
    return CoupledGrasp(grasp, Zx, with_rows, idle, amap.free_joints, base)



def heaviest_held(grasp: GraspModel, *, m_hi: float = 50.0, tol: float = 1e-3, solver: str = "clarabel") -> float:
    """The largest object mass [kg] the hand holds ACTIVELY against gravity (-z_W), within its torque limits.

    Bisection on Problem 2 (:func:`drake_grasp.analysis.active_feasibility`) with
    ``w_ext = [0; 0; 0; 0; 0; -m g]`` about the object origin (the centre of mass there).

    Args:
        grasp: the grasp (its G, H, mu and torque limits). m_hi: the upper end of the search [kg], > 0.
        tol: relative width at which the bisection stops (> 0; at most 60 halvings). solver: as
            :func:`~drake_grasp.analysis.active_feasibility`.

    Returns:
        The mass [kg] (a float): 0 if even a massless object is not held, ``m_hi`` if ``m_hi`` is.

    Raises:
        GraspInputError: a grasp that is not a GraspModel, an m_hi or tol that is not finite and > 0
            (tol = 0 had never returned), an unknown solver.
    """
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    m_hi, tol = check_positive("m_hi", m_hi), check_positive("tol", tol)
    sub = decompose(grasp)

    def held(m):
        return active_feasibility(grasp, gravity_wrench(m), solver=solver, subspaces=sub).feasible

    if not held(0.0):
        return 0.0
    if held(m_hi):
        return float(m_hi)
    lo, hi = 0.0, m_hi
    for _ in range(60):
        if hi - lo <= tol * max(1.0, lo):
            break
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if held(mid) else (lo, mid)
    return float(lo)


def compare_verdicts(cg: CoupledGrasp, *, solver: str = "clarabel") -> dict:
    """Coupled vs uncoupled (coupled joints' rows dropped, as before) verdicts, side by side.

    Returns:
        ``{"coupled": {...}, "uncoupled": {...}}`` each with ``active_closure`` (Proposition 2 at
        the grasp's mu: rank G = 6 and a positive margin), ``active_closure_margin`` (the LMI's
        margin, which can be positive while rank G < 6: then not closed), ``mu_threshold``
        (smallest mu with active force closure), ``heaviest_held_kg``, ``heaviest_held_capped``
        (the bisection's upper end, 50 kg, was held: a lower bound) and ``dims`` (the four subspaces).
    """
    out = {}
    m_hi = 50.0
    for label, g in (("coupled", cg.grasp_with_zero_rows if cg.zero_rows.shape[0] else cg.grasp),
                     ("uncoupled", cg.uncoupled)):
        closure = active_force_closure(g, solver=solver)
        heaviest = heaviest_held(g, m_hi=m_hi, solver=solver)
        out[label] = {
            "active_closure": bool(closure.closed),
            "active_closure_margin": float(closure.margin),
            "mu_threshold": float(mu_threshold(g, solver=solver)),
            "heaviest_held_kg": heaviest,
            "heaviest_held_capped": bool(heaviest >= m_hi),
            "dims": dict(decompose(g).dims),
        }
    return out
