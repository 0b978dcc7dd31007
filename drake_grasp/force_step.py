"""The controller's per-step computation: :class:`ForceStep` over a :class:`ControlPlan`.

A :class:`ControlPlan` is everything built once for one contact set: the per-step kinematics
(:class:`~drake_grasp.kinematics.ContactKinematics`), the fixed-dimension bases and the
built-once programs (Problem 6 and its Problem 5 fallback, or one named problem). The
controller builds one for its nominal contacts and, when contact tracking changes the set, one
for the new set (:func:`make_plan`; only then, so the per-step path builds no program). A
:class:`ForceStep` runs one step of a plan: plant state, external wrench, the regulator's
restoring wrench and the loop memory in; command, diagnostics fields and memory out. It keeps
nothing between steps (its plant context and programs are scratch, fully set every step).

Conventions as in :mod:`drake_grasp.grasp`: x_i = (t1, t2, n), hand on object, n into the
object; wrenches ``[torque; force]`` about the object origin in W; ``G x + w = 0``; ``tau = H x``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import partial

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_grasp._bases import FixedDimensionBases, ObjectFrameBasis
from drake_grasp.analysis import active_force_closure, force_closure
from drake_grasp.contacts import grasp_from_plant
from drake_grasp.diagnostics import (
    STATUS_FALLBACK,
    STATUS_HOLD,
    STATUS_INVALID,
    STATUS_OK,
    STATUS_SOLVER_ERROR,
    LazyParts,
)
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.grasp import GraspModel, weight_wrench_map
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.programs import ForceProgram, ReducedForceProgram
from drake_grasp.regulation import restore_by_torque
from drake_grasp.robust import RobustStep
from drake_grasp.skipping import SolveSkipper
from drake_grasp.solvers import solver_preset
from drake_grasp.subspaces import decompose

__all__ = ["DEFAULT_SOLVER_OPTIONS", "ControlPlan", "ForceStep", "ResidualTolerance", "StepSettings",
           "make_plan"]

# The controller's solver settings (solvers.solver_preset(name, "controller")); with fast=True the
# programs put them on top of the fast preset.
DEFAULT_SOLVER_OPTIONS = {"clarabel": solver_preset("clarabel", "controller")}

# The per-step reductions on a few entries: ndarray.sum() and .any() go through numpy's Python
# wrappers (~0.3-0.5 us each); add.reduce is the same sum, count_nonzero the same "any".
_sum, _count = np.add.reduce, np.count_nonzero
# Read-only constants the steps' diagnostics share (each step's own arrays are made read-only there).
_ZEROS6, _EMPTY = np.zeros(6), np.zeros(0)
_ZEROS6.setflags(write=False)
_EMPTY.setflags(write=False)


@dataclass(frozen=True)
class ResidualTolerance:
    """When a solver's answer counts as a solution: its residuals, checked, not assumed.

    With ``s = max(1 N, ||w||, sum of the normal forces)`` the force scale of the step:
    ``max |G x + w| <= rel * s`` (equilibrium), ``mu_design n_i - |f_t,i| >= -rel * s`` (design
    cones) and the applied torque within ``[tau_min, tau_max]`` widened by
    ``rel * max(1, |limit|)`` [N·m]. An answer outside is a failed solve (fallback, then hold),
    whatever the solver's status says (e.g. SCS "solved inaccurate").
    """

    rel: float = 1e-4


@dataclass(frozen=True)
class ControlPlan:
    """What a controller builds once for one contact set (see the module docstring).

    Attributes:
        contacts: the contacts (tuple of :class:`~drake_grasp.contacts.Contact`), in the order of x.
        grasp: the GraspModel at the configuration the plan was built in.
        kinematics, subspaces, bases, frame_basis: per-step G and H, and the bases.
        programs: {problem: program}; problem_order: (primary,) or (primary, fallback).
        closure: the active-closure test of ``problem="auto"`` (or None).
        force_closed: the contact set is in force closure with the true mu (Proposition 1).
        solver_options: the options the programs got.
        active_wrench_map: (6, 6) ``A_O = G_O P_AO G_O^+`` in the object frame: the part of a
            wrench the hand produces with ACTIVE object forces (U_AO), along the oblique split
            ``w = G x_AO + G x_PO``. The regulator's restoring wrench goes through it: a passive
            direction (U_PO, e.g. the palm pushing the object up) cannot be commanded, and asking
            for it would only wind up the integrator and push Problem 6 out of its cones.
        skipper: the :class:`~drake_grasp.skipping.SolveSkipper` of the primary Problem 6 (the
            controller's ``solve_skipping``), or None: solve every step.
        robust: the :class:`~drake_grasp.robust.RobustStep` that replaces the primary Problem 6
            (the controller's ``robust``: cones on the predicted total force), or None.
    """

    contacts: tuple
    grasp: GraspModel
    kinematics: ContactKinematics
    subspaces: object
    bases: FixedDimensionBases
    frame_basis: ObjectFrameBasis | None
    programs: dict
    problem_order: tuple
    closure: object
    force_closed: bool
    solver_options: dict
    active_wrench_map: np.ndarray
    skipper: SolveSkipper | None = None
    robust: RobustStep | None = None

    @property
    def contact_names(self) -> tuple:
        return tuple(c.name for c in self.contacts)

    @property
    def build_count(self) -> int:
        return sum(fp.build_count for fp in self.programs.values())


def make_plan(plant: MultibodyPlant, plant_context, object_body, contacts, *, actuation, problem, solver,
              solver_options, weights, mu_safety, min_normal_force, fast, torque_limited, mu=None,
              grasp: GraspModel | None = None, skipping: dict | None = None, robust: dict | None = None,
              scene_graph=None, strict: bool = True) -> ControlPlan:
    """Builds the plan of a contact set at the positions of ``plant_context``.

    Args:
        contacts: a non-empty sequence of Contact. grasp: their grasp already made (else made here).
        actuation: (nu, nv) map from generalized forces to actuator torques (couplings).
        skipping: keyword arguments of :class:`~drake_grasp.skipping.SolveSkipper` (None: solve
            every step). Applies when the primary program is the reduced Problem 6; its squeeze
            direction comes from this grasp's basis, and ``carry`` is "z" on the object-frame
            basis (columns continuous in time) and "x" on the SVD one, unless given.
        robust: keyword arguments of :meth:`GraspCompliance.from_plant
            <drake_grasp.compliance.GraspCompliance.from_plant>` (None: the paper's Problem 6): the
            primary reduced Problem 6 is replaced by a :class:`~drake_grasp.robust.RobustStep` on
            this set's compliance (read from the plant's contact parameters through
            ``scene_graph`` or the context's geometry query). ``strict=False`` (a tracked set): a
            compliance that cannot be made leaves the plan with the plain Problem 6.
        Others: the controller's settings (see :class:`~drake_grasp.controller.WholeHandGraspController`).
    """
    contacts = tuple(contacts)
    if grasp is None:
        grasp = grasp_from_plant(plant, plant_context, object_body, mu=mu, contacts=list(contacts))
    kinematics = ContactKinematics.from_grasp(plant, object_body, grasp, actuation=actuation)
    grasp = kinematics.grasp(plant_context)  # H with the couplings
    nu = grasp.num_actuators
    sub = decompose(grasp)
    bases = FixedDimensionBases(sub.rank_G, sub.V_PO.shape[1], sub.V_PI.shape[1])
    if solver_options is None:
        solver_options = DEFAULT_SOLVER_OPTIONS.get(str(solver).lower(), {})
    solver_options = dict(solver_options)
    mu_arr = np.array(grasp.mu)
    closed = force_closure(grasp, subspaces=sub).closed
    if problem == "auto":
        closure = active_force_closure(grasp.with_mu(mu_arr / mu_safety), subspaces=sub)
        primary, fallback = (6, 5) if closure.closed else (5, None)
    else:
        closure = None
        primary, fallback = int(problem), None
    common = dict(solver=solver, solver_options=solver_options, mu=mu_arr, mu_safety=mu_safety,
                  min_normal_force=min_normal_force, fast=fast, torque_limits=torque_limited,
                  num_passive_internal=sub.V_PI.shape[1])
    # The reduced form needs Lorentz cones (Clarabel/SCS) and rank G = 6; the cheap basis (constant
    # projector onto Ker G in the object frame) applies when dim U_AI = nu at the plan's grasp (else
    # SVDs every step). Idle actuators (zero rows of H) are left out of the basis.
    active = np.flatnonzero(np.abs(grasp.H).max(axis=1) > 0) if grasp.H.size else np.zeros(0, dtype=int)
    frame_basis = None
    if sub.rank_G == 6 and active.size and sub.V_AI.shape[1] == active.size:
        candidate = ObjectFrameBasis(kinematics.G_O, grasp.H, rows=None if active.size == nu else active)
        if candidate.full_rank(grasp.H):
            frame_basis = candidate
    reduced = fast and primary == 6 and sub.rank_G == 6 and str(solver).lower() != "csdp" and sub.V_AI.shape[1]
    n = grasp.num_contacts
    programs = {primary: ReducedForceProgram(n, nu, num_active_internal=sub.V_AI.shape[1], **common) if reduced
                else ForceProgram(n, nu, problem=primary, weights=weights, **common)}
    if fallback is not None:
        programs[fallback] = ForceProgram(n, nu, problem=fallback, weights=weights, **common)
    order = (primary,) if fallback is None else (primary, fallback)
    G_O = kinematics.G_O
    active_map = G_O @ sub.V_AO @ (sub.V_AO.T @ np.linalg.pinv(G_O))
    skipper = None
    if skipping is not None and isinstance(programs[primary], ReducedForceProgram):
        R_WO = plant.EvalBodyPoseInWorld(plant_context, object_body).rotation().matrix()
        skipper = _make_skipper(programs[primary], R_WO, grasp, frame_basis, bases, active, dict(skipping))
    robust_step = None
    if robust is not None and isinstance(programs[primary], ReducedForceProgram):
        robust_step = _make_robust(plant, plant_context, object_body, grasp, robust, scene_graph, strict,
                                   mu_safety=mu_safety, min_normal_force=min_normal_force, solver=solver,
                                   solver_options=solver_options, fast=fast, torque_limits=torque_limited)
    return ControlPlan(contacts, grasp, kinematics, sub, bases, frame_basis, programs, order, closure, closed,
                       solver_options, active_map, skipper, robust_step)


def _make_robust(plant, plant_context, object_body, grasp, kwargs, scene_graph, strict, **settings):
    """The plan's RobustStep on this grasp's compliance (None when not strict and it cannot be made)."""
    from drake_grasp.compliance import GraspCompliance  # compliance builds on contacts and SAP's parameters

    try:
        compliance = GraspCompliance.from_plant(plant, plant_context, grasp, object_body=object_body,
                                                scene_graph=scene_graph, **kwargs)
        return RobustStep(grasp, compliance, **settings)
    except (ModelError, GraspInputError) as exc:
        if strict:
            raise type(exc)(f"robust: {exc}") from exc
        return None


def _make_skipper(program, R_WO, grasp, frame_basis, bases, active, kwargs) -> SolveSkipper:
    """The plan's SolveSkipper: V_nominal in the coordinates the steps' V will have (the same basis
    at this grasp), the certificate on the actuators with contacts (idle rows of H carry no torque)."""
    w0 = np.zeros(6)
    if frame_basis is not None:
        V = frame_basis(R_WO, grasp.H, w0)[0]
        kwargs.setdefault("carry", "z")
    else:
        V = bases.problem6_z(grasp.G, grasp.H, w0)[0]
        kwargs.setdefault("carry", "x")  # SVD columns may rotate or flip between steps
    if active.size < grasp.num_actuators:
        kwargs.setdefault("rows", active)
    return SolveSkipper(program, V_nominal=V, **kwargs)


@dataclass(frozen=True)
class StepSettings:
    """The controller settings a :class:`ForceStep` reads (shared by every plan).

    Attributes:
        plant, context, object_body: the plant, a scratch context of it, the object body.
        tau_min, tau_max: (nu,) torque limits [N·m] (±inf: none).
        actuation: (nu, nv) ``E`` with ``u_g = -E tau_g``.
        gravity_compensation: add ``u_g``. fallback_hold_steps: see the controller.
        residuals: the :class:`ResidualTolerance`.
        restore_mode: how the regulator's restoring wrench reaches the hand: "torque" (default)
            adds ``x_r = H^T y``, ``G H^T y = w_restore``, to the programs' optimum for the
            external wrench: a force the finger torques produce, so the object feels it (with an
            isotropic contact stiffness a torque change ``dtau`` changes the contact forces by
            ``H^+ dtau``, NOTES §7); "wrench": the programs balance ``w_ext - w_restore``
            themselves, which lets Problem 6 meet the restoring part with passive forces (the
            palm, link tangents in Ker H) that no torque produces, so the object never feels it.
        restore_mu_safety: the "torque" restoring force keeps ``x* + x_r`` inside the cones
            ``mu / restore_mu_safety`` (1: the true cones, the margin ``mu_safety`` leaves is
            the regulator's; ``mu_safety / 1.05``: the design cones + 5 %).
    """

    plant: MultibodyPlant
    context: object
    object_body: object
    tau_min: np.ndarray
    tau_max: np.ndarray
    actuation: np.ndarray
    gravity_compensation: bool
    fallback_hold_steps: int
    residuals: ResidualTolerance
    restore_mode: str = "torque"
    restore_mu_safety: float = 1.0


class ForceStep:
    """One control step of a :class:`ControlPlan`, apart from the systems framework.

    ``step(x_state, w, w_restore, skips, holds, u_prev, skip_memory) -> (u, fields, skips, holds,
    skip_memory)``: the plant state ``[q; v]``, the external wrench (None: the weight), the
    restoring wrench the hand is to add (6,) (None: none), the loop memory read from the Context
    (fallback steps left, guard-row holds per program, the plan's
    :class:`~drake_grasp.skipping.SolveSkipper` memory or None) and the last command (or a
    callable returning it, called only when the step holds it). It returns
    the command (finite, clipped), the diagnostics' fields and the memory to write back. The
    programs get ``w_design = w - w_restore``.

    With a skipper, the primary Problem 6 goes through :meth:`SolveSkipper.step
    <drake_grasp.skipping.SolveSkipper.step>`: a kept answer (certified feasible and within the
    skipper's tolerances of this step's optimum) passes the same residual check as a solve,
    and is re-solved if it does not; a step on the fallback clears the memory (the next
    primary step solves).
    """

    def __init__(self, settings: StepSettings, plan: ControlPlan | None, message: str = ""):
        s = settings
        self.message = message  # why there is no plan (plan None)
        self.plant, self.context, self.object_body = s.plant, s.context, s.object_body
        self.plan = plan
        self.tau_min, self.tau_max = s.tau_min, s.tau_max
        # Finite stand-ins for clipping (an unlimited actuator is clipped at ±1e6 N·m).
        self.clip_lo = np.where(np.isfinite(s.tau_min), s.tau_min, -1e6)
        self.clip_hi = np.where(np.isfinite(s.tau_max), s.tau_max, 1e6)
        self.tau_slack = s.residuals.rel * np.maximum(1.0, np.maximum(np.abs(self.clip_lo), np.abs(self.clip_hi)))
        # "clipped": the command beyond these (the limits widened by the slack)
        self._clip_lo_slack, self._clip_hi_slack = self.clip_lo - self.tau_slack, self.clip_hi + self.tau_slack
        self.rel = s.residuals.rel
        self.restore_mode = s.restore_mode
        self.restore_mu_safety = s.restore_mu_safety
        self.minus_BT = -np.ascontiguousarray(s.actuation)  # u_g = -E tau_g (E = B^T without couplings)
        self.gravity_compensation = s.gravity_compensation
        self.fallback_hold_steps = s.fallback_hold_steps
        if plan is not None:
            self.kinematics, self.bases, self.frame_basis = plan.kinematics, plan.bases, plan.frame_basis
            self.programs, self.order = plan.programs, plan.problem_order
            self.n = plan.grasp.num_contacts
            self.active_map = plan.active_wrench_map
            self.skipper, self.robust = plan.skipper, plan.robust
        else:
            self.programs, self.order, self.n, self.skipper, self.robust = {}, (), 0, None, None
        body, plant = self.object_body, self.plant
        f_W = body.get_mass(self.context) * plant.gravity_field().gravity_vector()
        self.weight_A, self.weight_c = weight_wrench_map(body.CalcCenterOfMassInBodyFrame(self.context), f_W)

    def hold(self, u_prev) -> np.ndarray:
        """The last command (nu,) (or a callable returning it: the controller reads it only to
        hold it), finite and clipped."""
        u = np.asarray(u_prev() if callable(u_prev) else u_prev, dtype=float)
        return np.clip(np.where(np.isfinite(u), u, 0.0), self.clip_lo, self.clip_hi)

    def failed(self, status: str, message: str) -> dict:
        nan = np.full(3 * self.n, np.nan)
        return dict(status=status, problem=None, success=False, x=nan,
                    parts={k: nan for k in ("AO", "PO", "AI", "PI")}, solver_status=message)

    def residual_error(self, fp, x, G, w, cones_only: bool = False) -> str | None:
        """None when x meets equilibrium and the design cones within the :class:`ResidualTolerance`,
        else what it breaks (torques beyond the limits are clipped and reported as such).
        ``cones_only``: the cones only (a robust step checks them on its predicted force)."""
        n = x[2::3]
        floor = max(1.0, math.sqrt(w @ w))
        tol = None  # rel * max(floor, sum |n_i|), made when needed
        if fp.form != "z" and not cones_only:  # the z-form meets G x = -w by construction (x0 + V z, V in Ker G)
            tol = self.rel * max(floor, float(_sum(np.abs(n))))
            eq = float(np.abs(G @ x + w).max())
            if eq > tol:
                return f"equilibrium residual {eq:.3g} N > {tol:.3g} N"
        margin = fp.mu_design * n - np.hypot(x[0::3], x[1::3])
        # Within rel * floor <= tol the cones pass whatever tol is (the common case: no sum needed);
        # else the smallest margin against the tolerance, as the check (a NaN margin passes it).
        if _count(margin < -self.rel * floor):
            if tol is None:
                tol = self.rel * max(floor, float(_sum(np.abs(n))))
            cone = float(margin.min())
            if cone < -tol:
                return f"friction cone broken by {-cone:.3g} N > {tol:.3g} N"
        return None

    def release(self, x_state, w, message: str, status: str):
        """No contact to push on: the gravity compensation only (no contact force commanded)."""
        plant, ctx = self.plant, self.context
        plant.SetPositionsAndVelocities(ctx, x_state)
        u_g = self.minus_BT @ plant.CalcGravityGeneralizedForces(ctx) if self.gravity_compensation else \
            np.zeros(plant.num_actuators())
        kwargs = self.failed(status, message)
        kwargs.update(tau_gravity=u_g, w_ext=np.zeros(6) if w is None else w)
        return np.clip(u_g, self.clip_lo, self.clip_hi), kwargs

    def initial_skip_memory(self):
        """The skipper's memory before this plan's first step (None: no skipper)."""
        return None if self.skipper is None else self.skipper.initial_memory()

    def __call__(self, x_state, w, w_restore, skips, holds, u_prev, skip_memory=None):
        plant, ctx = self.plant, self.context
        t0 = time.perf_counter()
        plant.SetPositionsAndVelocities(ctx, x_state)
        R_WO = plant.EvalBodyPoseInWorld(ctx, self.object_body).GetAsMatrix34()[:, :3]  # one call, not three
        if w is None:
            w = self.weight_A @ R_WO.ravel() + self.weight_c  # = weight_wrench(R_WO, p_BoBcm_B, f_W)
        if not math.isfinite(_sum(w)):
            return self.hold(u_prev), self.failed(STATUS_INVALID, "external_wrench has non-finite entries"), skips, \
                holds, skip_memory
        w_ext = w
        if w_restore is not None and self.restore_mode == "wrench":  # its active part, rotated O -> W
            R_T = R_WO.T
            a = self.active_map @ np.concatenate([R_T @ w_restore[:3], R_T @ w_restore[3:]])
            w_restore = np.concatenate([R_WO @ a[:3], R_WO @ a[3:]])
            w = w - w_restore
        # G = diag(R_WO, R_WO) G_O: the fast basis needs only G_O and R_WO, so G is made when used.
        H = self.kinematics.update_H(ctx)
        G = None if self.frame_basis is not None else self.kinematics.G_at(R_WO)
        u_g = self.minus_BT @ plant.CalcGravityGeneralizedForces(ctx) if self.gravity_compensation else \
            np.zeros(plant.num_actuators())
        t1 = time.perf_counter()
        order = self.order[1:] if skips > 0 and len(self.order) > 1 else self.order
        V_AI = x0 = V_PI = None
        if self.programs[order[0]].form == "z":  # the reduced basis, only if that program is tried
            if self.frame_basis is not None:
                V_AI, x0 = self.frame_basis(R_WO, H, w)  # V_PI only if Problem 5 runs
            else:  # dim U_AI != nu at the plan's grasp: SVDs, fixed dimensions
                V_AI, x0, V_PI = self.bases.problem6_z(G, H, w)
        else:
            if G is None:
                G = self.kinematics.G_at(R_WO)
            V_PI = self.bases(G, H)[3]
        t2 = time.perf_counter()
        statuses, solve_time, raised = [], 0.0, False
        skip_stats = x_pred = None
        skipper = self.skipper if skip_memory is not None and order[0] == self.order[0] else None
        for problem in order:
            fp, k = self.programs[problem], self.order.index(problem)
            t_solve = time.perf_counter()
            fp.rows_hold = holds[k]  # the guard-row memory of this Context
            bad = ""  # the residual check's verdict when already made ("": not yet)
            if self.robust is not None and k == 0:  # cones on the predicted total force
                x, tau, success, status, x_pred = self._robust(H, V_AI, x0, w, u_g)
            elif skipper is not None and k == 0:
                x, tau, skip_memory, skip_stats = skipper.step(skip_memory, H, V_AI, x0, self.tau_min, self.tau_max,
                                                               u_g)
                success = skip_stats.success
                status = skip_stats.solver_status if not skip_stats.kept else f"kept ({skip_stats.reason})"
                if skip_stats.kept:  # a kept answer that fails the check (not expected) is re-solved
                    bad = self.residual_error(fp, x, G, w)
                    if bad is not None:
                        skip_memory = skipper.invalidate(skip_memory)
                        x, tau, skip_memory, skip_stats = skipper.step(skip_memory, H, V_AI, x0, self.tau_min,
                                                                       self.tau_max, u_g)
                        success, status, bad = skip_stats.success, skip_stats.solver_status, ""
            else:
                if fp.form == "z":
                    fp.update_reduced(H, V_AI, x0, self.tau_min, self.tau_max, u_g)
                else:
                    if G is None:
                        G = self.kinematics.G_at(R_WO)
                    if V_PI is None:
                        V_PI = self.bases(G, H)[3]
                    fp.update(G, H, w, V_PI, self.tau_min, self.tau_max, u_g)
                x, success, info, _ = fp.solve(details=False)
                tau, status = fp.tau, info.status
            holds[k] = fp.rows_hold
            solve_time += time.perf_counter() - t_solve  # update + solve
            raised = raised or status.startswith("SolverException")
            if success and math.isfinite(_sum(x)):
                u = tau + u_g
                if bad == "":
                    bad = self.residual_error(fp, x, G, w) if x_pred is None or k != 0 else \
                        self.residual_error(fp, x_pred, G, w, cones_only=True)
                if bad is None:
                    statuses.append(f"P{problem}: {status}")
                    break
                status = f"{status} but {bad}"
            statuses.append(f"P{problem}: {status}")
        else:
            kwargs = self.failed(STATUS_SOLVER_ERROR if raised else STATUS_HOLD, "; ".join(statuses))
            kwargs.update(tau_gravity=u_g, w_ext=w_ext, w_design=w, kinematics_time=t1 - t0, subspace_time=t2 - t1,
                          solve_time=solve_time, w_restore=np.zeros(6) if w_restore is None else w_restore)
            if skip_memory is not None and self.skipper is not None:
                skip_memory = self.skipper.invalidate(skip_memory)
            return self.hold(u_prev), kwargs, skips, holds, skip_memory
        if skip_memory is not None and problem != self.order[0]:
            skip_memory = self.skipper.invalidate(skip_memory)  # the fallback ran: the next primary step solves
        scale = 1.0
        if w_restore is not None and self.restore_mode == "torque" and _count(w_restore):
            if G is None:
                G = self.kinematics.G_at(R_WO)
            x, u, w_restore, scale = self.torque_restore(fp, x, u, G, H, w_restore)
        tau = u - u_g  # H x
        clipped = bool(_count(u < self._clip_lo_slack) or _count(u > self._clip_hi_slack))
        np.minimum(np.maximum(u, self.clip_lo, out=u), self.clip_hi, out=u)  # u is ours: clipped in place
        primary = problem == self.order[0]
        if primary:
            skips = 0
        elif skips > 0:  # the primary was skipped this step
            skips -= 1
        else:  # the primary failed this step and the fallback solved
            skips = self.fallback_hold_steps
        cost = fp.cost_at(x) if problem == 5 else math.sqrt(tau @ tau)  # ||H x|| for 4 and 6
        parts = LazyParts(self.bases, G if G is not None else partial(self.kinematics.G_at, R_WO), H, x)
        fields = dict(
            status=STATUS_OK if primary else STATUS_FALLBACK, problem=problem, success=True, cost=cost, x=x,
            parts=parts, mu_design=fp.mu_design, tau_gravity=u_g, w_ext=w_ext, w_design=w, clipped=clipped,
            solver_status="; ".join(statuses), kinematics_time=t1 - t0,
            subspace_time=t2 - t1, solve_time=solve_time, w_restore=_ZEROS6 if w_restore is None else w_restore,
            restore_scale=scale, x_pred=x_pred if x_pred is not None and primary else _EMPTY)
        if skip_stats is not None:
            fields.update(_skip_fields(skip_stats))
        return u, fields, skips, holds, skip_memory

    def _robust(self, H, V_AI, x0, w, u_g):
        """The robust Problem 6 of this step: (x, tau, success, status, x_pred); an exception is a failed solve."""
        try:
            sol = self.robust.solve(H, V_AI, x0, w, self.tau_min, self.tau_max, u_g)
        except (RuntimeError, ValueError) as exc:
            nan = np.full(3 * self.n, np.nan)
            return nan, np.full(H.shape[0], np.nan), False, f"SolverException: {exc}", nan
        status = "robust: " + ("kSolutionFound" if sol.success else sol.status)
        return sol.x, sol.tau, sol.success, status, sol.x_pred

    def torque_restore(self, fp, x, u, G, H, w_restore):
        """Adds the restoring wrench as torque: ``x_r = H^T y`` with ``G H^T y = w_restore`` (least
        norm; the wrenches finger torques produce, see :class:`StepSettings`), scaled by the
        largest ``a`` in (0, 1] (halving) that keeps ``x + a x_r`` in the cones ``mu /
        restore_mu_safety`` (1 by default: the true cones, the regulator may use the ``mu_safety``
        margin the optimum keeps) and
        ``u + a H x_r`` within the torque limits. Returns (x, u, applied restoring wrench, a)."""
        return restore_by_torque(x, u, G, H, w_restore, fp.mu_design * (fp.mu_safety / self.restore_mu_safety),
                                 self.clip_lo, self.clip_hi)


def _skip_fields(stats) -> dict:
    """The diagnostics' solve-skipping fields of a step (none without a skipper)."""
    if stats is None:
        return {}
    return dict(solve_skipped=stats.kept, skip_reason=stats.reason, skip_force_bound=stats.force_bound_N,
                skip_torque_bound=stats.torque_bound_Nm)
