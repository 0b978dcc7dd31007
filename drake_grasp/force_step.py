"""The controller's per-step computation: :class:`ForceStep` over a
:class:`~drake_grasp.contact_plans.ControlPlan` (everything built once for one contact set,
:func:`~drake_grasp.contact_plans.make_plan`).

A :class:`ForceStep` runs one step of a plan: plant state, external wrench, the regulator's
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
from typing import TYPE_CHECKING

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_grasp.diagnostics import (
    STATUS_FALLBACK,
    STATUS_HOLD,
    STATUS_INVALID,
    STATUS_OK,
    STATUS_SOLVER_ERROR,
    LazyParts,
)
from drake_grasp.grasp import weight_wrench_map
from drake_grasp.regulation import restore_by_torque
from drake_grasp.solvers import solver_preset

if TYPE_CHECKING:
    from drake_grasp.contact_plans import ControlPlan

__all__ = ["DEFAULT_SOLVER_OPTIONS", "ForceStep", "ResidualTolerance", "StepSettings"]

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

    ``step(x_state, w, w_restore, skips, holds, u_prev, skip_memory, restore_mode=None) -> (u, fields,
    skips, holds, skip_memory)``: the plant state ``[q; v]``, the external wrench (None: the weight), the
    restoring wrench the hand is to add (6,) (None: none), the loop memory read from the Context
    (fallback steps left, guard-row holds per program, the plan's
    :class:`~drake_grasp.skipping.SolveSkipper` memory or None) and the last command (or a
    callable returning it, called only when the step holds it). It returns
    the command (finite, clipped), the diagnostics' fields and the memory to write back. The
    programs get ``w_design = w - w_restore``; ``restore_mode`` ("torque" or "wrench", None:
    the settings' ``restore_mode``) is how this step applies the restoring wrench.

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
        # "clipped": the command beyond these, each limit widened by its own slack (a side's, so that an
        # unlimited side's 1e6 stand-in does not widen the other, finite, side by 100 N·m)
        self._clip_lo_slack = self.clip_lo - s.residuals.rel * np.maximum(1.0, np.abs(self.clip_lo))
        self._clip_hi_slack = self.clip_hi + s.residuals.rel * np.maximum(1.0, np.abs(self.clip_hi))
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
            unreachable = plan.restore_unreachable  # (None when the fingers make every direction: nothing per step)
            self.unreachable_O = unreachable if unreachable is not None and unreachable.shape[1] else None
        else:
            self.programs, self.order, self.n, self.skipper, self.robust = {}, (), 0, None, None
            self.unreachable_O = None
        body, plant = self.object_body, self.plant
        f_W = body.get_mass(self.context) * plant.gravity_field().gravity_vector()
        self.weight_A, self.weight_c = weight_wrench_map(body.CalcCenterOfMassInBodyFrame(self.context), f_W)

    def hold(self, u_prev, u_none=None) -> np.ndarray:
        """The last command (nu,) (or a callable returning it: the controller reads it only to
        hold it), finite and clipped; when it is None (no step has succeeded yet: nothing to hold),
        ``u_none`` (e.g. the gravity compensation) or zeros."""
        u = u_prev() if callable(u_prev) else u_prev
        if u is None:
            u = np.zeros(self.clip_lo.size) if u_none is None else u_none
        u = np.asarray(u, dtype=float)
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

    def __call__(self, x_state, w, w_restore, skips, holds, u_prev, skip_memory=None, restore_mode=None):
        plant, ctx = self.plant, self.context
        restore_mode = self.restore_mode if restore_mode is None else restore_mode  # the "switch" mode's choice
        t0 = time.perf_counter()
        plant.SetPositionsAndVelocities(ctx, x_state)
        R_WO = plant.EvalBodyPoseInWorld(ctx, self.object_body).GetAsMatrix34()[:, :3]  # one call, not three
        if w is None:
            w = self.weight_A @ R_WO.ravel() + self.weight_c  # = weight_wrench(R_WO, p_BoBcm_B, f_W)
        if not math.isfinite(_sum(w)):
            return self.hold(u_prev), self.failed(STATUS_INVALID, "external_wrench has non-finite entries"), skips, \
                holds, skip_memory
        w_ext = w
        if w_restore is not None and restore_mode == "wrench":  # its active part, rotated O -> W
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
            return self.hold(u_prev, u_g), kwargs, skips, holds, skip_memory
        if skip_memory is not None and problem != self.order[0]:
            skip_memory = self.skipper.invalidate(skip_memory)  # the fallback ran: the next primary step solves
        scale = 1.0
        if w_restore is not None and restore_mode == "torque" and _count(w_restore):
            if G is None:
                G = self.kinematics.G_at(R_WO)
            x, u, w_restore, scale = self.torque_restore(fp, x, u, G, H, w_restore, R_WO)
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
            restore_scale=scale, restore_mode="" if w_restore is None else restore_mode,
            x_pred=x_pred if x_pred is not None and primary else _EMPTY)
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

    def torque_restore(self, fp, x, u, G, H, w_restore, R_WO=None):
        """Adds the restoring wrench as torque: ``x_r = H^T y`` with ``G H^T y = w_restore`` (least
        norm; the wrenches finger torques produce, see :class:`StepSettings`), scaled by the
        largest ``a`` in (0, 1] (halving) that keeps ``x + a x_r`` in the cones ``mu /
        restore_mu_safety`` (1 by default: the true cones, the regulator may use the ``mu_safety``
        margin the optimum keeps) and
        ``u + a H x_r`` within the torque limits; the plan's unreachable directions (rotated by
        ``R_WO``) left out. Returns (x, u, applied restoring wrench, a)."""
        N = self.unreachable_O
        if N is not None and R_WO is not None:
            N = np.vstack([R_WO @ N[:3], R_WO @ N[3:]])
        return restore_by_torque(x, u, G, H, w_restore, fp.mu_design * (fp.mu_safety / self.restore_mu_safety),
                                 self.clip_lo, self.clip_hi, N)


def _skip_fields(stats) -> dict:
    """The diagnostics' solve-skipping fields of a step (none without a skipper)."""
    if stats is None:
        return {}
    return dict(solve_skipped=stats.kept, skip_reason=stats.reason, skip_force_bound=stats.force_bound_N,
                skip_torque_bound=stats.torque_bound_Nm)
