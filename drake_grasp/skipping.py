"""Solving less: keep the previous Problem 6 optimum while a certificate says it is still good.

A controller re-solves the paper's Problem 6 every period, in the z-form of
:class:`~drake_grasp.programs.ReducedForceProgram` (``x = x0 + V z``; every z is an
equilibrium force ``G x = -w_ext`` with no passive internal part). Between two periods
the data (H, V, x0, the torque limits) change little, and so does the optimum.
:class:`SolveSkipper` decides, per step, whether the previous optimum (or its update on
the previous active set) may be used instead of a solve.

Conventions: ``x_i = (t1, t2, n)`` the force the hand applies ON the object in contact
frame C_i, ``n`` into the object; x (3n,) [N] stacks contacts; ``tau = H x`` (q,) [N·m]
in actuator order; the applied actuation is ``H x + tau_offset`` (the controller's
gravity compensation) and the torque rows are ``lo <= H x <= hi`` with ``lo = tau_min -
tau_offset``, ``hi = tau_max - tau_offset`` (as ``ReducedForceProgram.coefficients()``).
The design cones are ``||(t1, t2)|| <= mu_d n`` with the program's ``mu_design``, the
normal bound ``n >= f_min`` its ``min_normal_force``.

The rule, for one step with data ``H, V, x0, lo, hi``:

0. **Solve** on the first step, after ``max_skip_steps`` steps without a solve, and when
   ``||x0 - x0_prev|| > max_x0_change_N`` (a wrench jump).
1. **Candidate.** The previous optimum mapped to this step's basis: ``carry="z"`` keeps z,
   ``x_c = x0 + V z_prev`` (right when V's columns are continuous in time, as the
   controller's object-frame basis ``V = s P H^T`` is, P constant: the columns move with
   H only; chosen by default since it costs nothing); ``carry="x"`` keeps the previous
   force's internal part, ``z = argmin ||V z - (x_prev - x0)||`` (least squares; for a
   basis recomputed by SVD each step, whose columns may rotate or flip). Equilibrium
   holds exactly either way. An optimum sits on its active cones, so a data change moves
   a kept one out of them half the time, and its cost gap is first order in the change:
   with ``refine_iterations > 0`` (default 2) the candidate is replaced by the optimum of
   the previous solve's active set at the new data (active cones on their surface,
   active normal and torque rows at their bounds, the rest ignored): Newton steps on that
   active set's KKT system, started at the mapped z (numpy, one (d+m)-square solve per
   step, m the active constraints; this is the first-order sensitivity of the optimum
   taken to convergence). Constraints whose multiplier turns negative are dropped once.
2. **Feasibility** (numpy, slack ``feasibility_tol_N``, 1e-9 by default): every design
   cone, every normal bound and every torque row. If it fails and a squeeze direction is
   known (``V_nominal`` given), the candidate is moved along ``s = V u_s`` (``u_s``
   maximizes the smallest cone margin of ``V_nominal u`` with ``||u||_inf <= 1``, solved
   once at construction) by the smallest ``t >= 0`` that restores every cone and normal
   bound (closed form per contact); still infeasible: solve.
3. **Certificate: a Lagrangian dual bound.** The fast program minimizes ``f = ||tau||²``
   (the same minimizer as ``||tau||``). Multipliers: after a solve, those of its
   near-active constraints from the KKT stationarity ``2 tau* = M^{-T} V^T a + eta``
   (M = H V) by non-negative least squares, each cone's along its complementary ray
   ``lambda_i = beta_i (s0, -s1, -s2)``, s the cone's slack ``(mu_d n, t1, t2)``, which is
   in the self-dual Lorentz cone for every ``beta_i >= 0``; after a refinement, its own
   KKT multipliers (negatives clipped to 0). They are kept in contact coordinates
   (``a`` (3n,), the torque-row and normal-row multipliers), which do not depend on the
   basis. For ANY non-negative multipliers the dual function, with the best scale
   ``alpha >= 0``, is in closed form a lower bound on the new optimum ``p*² = min ||tau||²``
   (weak duality):

       g = L1² / ||y||² if L1 > 0, else 0,       y = M^{-T} V^T a + eta,
       L1 = (M^{-T} V^T a)^T tau0 - a^T x0 + f_min sum(nu) + mu_lo^T lo - mu_hi^T hi,

   ``tau0 = H x0``, ``eta = mu_lo - mu_hi``. After a refinement the same bound is taken with
   each active cone relaxed to its half-space ``mu_d n - t_hat . t >= 0`` (``t_hat`` the unit
   tangential direction of the refined point; the half-space holds on the whole cone for
   any unit ``t_hat``), whose multipliers the refinement's KKT solve gives directly. Since
   ``||tau||²`` is 1-strongly convex in tau
   and the feasible set is convex, a feasible candidate has ``||tau_c - tau*||² <=
   ||tau_c||² - p*² <= ||tau_c||² - g`` (the torque bound), and ``x_c - x* = V M^{-1}
   (tau_c - tau*)`` gives the force bound ``||V M^{-1}||_F`` times it.
4. **Keep** the candidate when it is feasible, its force bound is at most ``tolerance_N``,
   its torque bound at most ``tolerance_Nm`` and its relative cost gap ``(||tau_c|| -
   sqrt(g)) / ||tau_c||`` at most ``gap_tolerance``; otherwise solve.

What it guarantees: a kept answer is an exact equilibrium with no passive internal part
(by construction of the z-form), inside every design cone, normal bound and torque row
up to ``feasibility_tol_N``, and within ``tolerance_N`` (2-norm over x) and
``tolerance_Nm`` (2-norm over tau) of the exact optimum of THIS step's Problem 6 (and
within ``gap_tolerance`` of its cost). These are proofs (weak duality and strong
convexity), not estimates: no step of the argument assumes the active set is right.
What it does not guarantee: closeness to what the solver would have returned beyond
that (a solver's answer is itself only within its tolerance of the optimum: add it);
anything when M = H V is singular or not square (d != q: the bound is then not computed,
every step solves); the Problem 5
fallback (not covered: a controller calls the skipper for the primary Problem 6 only),
and Problem 6 becoming infeasible is noticed at the next solve unless the candidate
fails its checks first (then a solve says so). The check is numpy only: a few small
products and three LAPACK solves of at most (d+m)-square systems; it replaces most solves but
is not free (``benchmarks/skipping.py`` measures it against a raw Clarabel solve).

Loop memory (the previous z, x, x0, multipliers, active set and the count of steps kept
in a row) is one flat vector (:attr:`SolveSkipper.memory_size`) passed to and returned by
:meth:`SolveSkipper.step`, so a LeafSystem keeps it in its Context;
:class:`SkippingProgram` keeps it for a plain loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgels as _dgels

from drake_grasp._certificate import ActiveSet, check, multipliers, refine, square, squeeze_direction
from drake_grasp.errors import GraspInputError, check_choice, check_flag
from drake_grasp.programs import ReducedForceProgram

__all__ = ["SkipStats", "SkippingProgram", "SolveSkipper"]

CARRIES = ("z", "x")


@dataclass(frozen=True)
class SkipStats:
    """What :meth:`SolveSkipper.step` did at one step.

    Attributes:
        kept: the previous optimum (possibly squeezed) was kept; False: solved.
        reason: "kept" (the previous optimum as is), "refined" (the previous active set's
            optimum at the new data), or why it solved: "first", "max_skip_steps", "jump",
            "infeasible", "torque_bound", "force_bound", "gap", "singular".
        force_bound_N: certified ``||x_c - x*||`` [N] of the candidate (inf if not computed).
        torque_bound_Nm: certified ``||tau_c - tau*||`` [N·m] (inf if not computed).
        gap_bound: certified relative cost gap ``(||tau_c|| - p*) / ||tau_c||`` (inf if not computed).
        squeeze: the squeeze step t applied to the candidate (0 if none) [N per unit of u_s].
        kept_in_row: steps kept in a row after this step (0 after a solve).
        success: the answer is usable (a kept answer, or a successful solve).
        solver_status: the solve's status ("" when kept).
    """

    kept: bool
    reason: str
    force_bound_N: float
    torque_bound_Nm: float
    gap_bound: float
    squeeze: float
    kept_in_row: int
    success: bool
    solver_status: str = ""


def _check_tol(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a number; got {value!r}") from exc
    if math.isnan(value) or value < 0:
        raise GraspInputError(f"{name} must be >= 0 (inf allowed); got {value!r}")
    return value


class _Slices:
    """The memory layout's slices as attributes (the hot path reads them without dict lookups)."""

    def __init__(self, layout):
        for name, sl in layout.items():
            setattr(self, name, sl)


def _z_of(V, dx):
    """z with ``V z = dx`` (least squares; V (3n, d) of full column rank whenever M = H V is
    invertible): a QR solve (LAPACK gels), the SVD one (numpy's lstsq) if gels finds V rank-deficient."""
    _, sol, info = _dgels(V, dx)
    if info == 0:
        return sol[: V.shape[1]]
    return np.linalg.lstsq(V, dx, rcond=None)[0]


class SolveSkipper:
    """Keeps the previous Problem 6 optimum while it is feasible and certified near-optimal.

    See the module docstring for the rule and its guarantees.

    Args:
        program: the :class:`~drake_grasp.programs.ReducedForceProgram` (Problem 6, z-form)
            it solves with; its ``mu_design`` and ``min_normal_force`` are the checked ones.
        tolerance_N: largest certified force deviation ``||x_c - x*||_2`` kept [N].
        tolerance_Nm: largest certified torque deviation ``||tau_c - tau*||_2`` kept [N·m].
        gap_tolerance: largest certified relative cost gap kept (inf: not used).
        max_skip_steps: k, the most steps kept in a row (a solve at least every k + 1 steps); 0: never keep.
        feasibility_tol_N: slack allowed on the cones, normal bounds and torque rows [N] (N·m for torques).
        carry: "z" (keep z; V continuous) or "x" (keep x's internal part by least squares).
        squeeze: restore feasibility along a squeeze direction (needs ``V_nominal``).
        V_nominal: (3n, d) a basis at the nominal grasp for the squeeze direction (None: no squeeze).
        active_tol: relative slack under which a constraint counts as active for the multipliers.
        refine_iterations: Newton steps of the active-set refinement (0: keep the previous optimum as is).
        rows: indices of the torque rows that depend on x (default all). Idle actuators (zero rows
            of H: no contact on a link they move) carry ``H x = 0`` whatever x; the certificate
            works on the other rows (``M = H[rows] V`` square when ``d = len(rows)``) and the
            idle rows are checked once per step (``lo <= 0 <= hi`` within ``feasibility_tol_N``).
        max_x0_change_N: re-solve when ``||x0 - x0_prev||_2`` exceeds this [N] (a wrench jump:
            outside the region where the previous active set is worth trying).

    Attributes:
        layout: name -> slice of the flat loop memory (``memory_size``,): "z", "x", the multipliers
            "a", "mu_lo", "mu_hi", "nu", the active set's masks "act_*" and the last "x0"; entries 0
            and 1 are "a previous optimum is stored" and the steps kept in a row.

    Raises:
        GraspInputError: a bad tolerance, max_skip_steps, carry or V_nominal.
    """

    def __init__(self, program: ReducedForceProgram, *, tolerance_N: float = 0.05, tolerance_Nm: float = 0.005,
                 gap_tolerance: float = math.inf, max_skip_steps: int = 10, feasibility_tol_N: float = 1e-9,
                 carry: str = "z", squeeze: bool = True, V_nominal=None, active_tol: float = 1e-4,
                 refine_iterations: int = 2, max_x0_change_N: float = 0.1, rows=None):
        if not isinstance(program, ReducedForceProgram):
            raise GraspInputError(f"program must be a ReducedForceProgram; got {type(program).__name__}")
        check_choice("carry", carry, CARRIES)
        if isinstance(max_skip_steps, bool) or not isinstance(max_skip_steps, (int, np.integer, float)) \
                or not math.isfinite(max_skip_steps) or int(max_skip_steps) != max_skip_steps or max_skip_steps < 0:
            raise GraspInputError(f"max_skip_steps must be an integer >= 0; got {max_skip_steps!r}")
        self.program = program
        self.tolerance_N = _check_tol("tolerance_N", tolerance_N)
        self.tolerance_Nm = _check_tol("tolerance_Nm", tolerance_Nm)
        self.gap_tolerance = _check_tol("gap_tolerance", gap_tolerance)
        self.feasibility_tol_N = _check_tol("feasibility_tol_N", feasibility_tol_N)
        if not math.isfinite(self.feasibility_tol_N):  # the certificate's proof needs a feasible candidate
            raise GraspInputError(f"feasibility_tol_N must be finite; got {feasibility_tol_N!r}")
        self.active_tol = _check_tol("active_tol", active_tol)
        self.max_x0_change_N = _check_tol("max_x0_change_N", max_x0_change_N)
        self.max_skip_steps = int(max_skip_steps)
        if isinstance(refine_iterations, bool) or int(refine_iterations) != refine_iterations or refine_iterations < 0:
            raise GraspInputError(f"refine_iterations must be an integer >= 0; got {refine_iterations!r}")
        self.refine_iterations = int(refine_iterations)
        self.carry = carry
        squeeze = check_flag("squeeze", squeeze)  # ("no" read as true before)
        n, q, d = program.n, program.q, program.d
        self.rows = self.idle = None
        if rows is not None:
            rows = np.asarray(rows)
            if rows.ndim != 1 or rows.size == 0 or rows.dtype.kind not in "iu" or rows.min() < 0 or \
                    rows.max() >= q or np.unique(rows).size != rows.size:
                raise GraspInputError(f"rows must be distinct actuator indices in [0, {q}); got {rows!r}")
            if rows.size < q:
                self.rows = np.sort(rows)
                self.idle = np.setdiff1d(np.arange(q), self.rows)
                q = rows.size
        self.q_program = program.q
        self.n, self.q, self.d = n, q, d  # q: the rows the certificate uses
        self.mu = np.asarray(program.mu_design, dtype=float)
        self.f_min = float(program.min_normal_force)
        # Memory: [valid, kept_in_row, z (d), x (3n), a (3n), mu_lo (q), mu_hi (q), sum(nu), the active
        # set's masks (n, n, q, q), x0 (3n) of the last step].
        self.layout = {}
        i = 2
        for name, size in (("z", d), ("x", 3 * n), ("a", 3 * n), ("mu_lo", q), ("mu_hi", q), ("nu", 1),
                           ("act_cone", n), ("act_normal", n), ("act_lo", q), ("act_hi", q), ("x0", 3 * n)):
            self.layout[name] = slice(i, i + size)
            i += size
        self.memory_size = i
        self._sl = _Slices(self.layout)
        self._active_cache = {}
        self.u_squeeze = None
        if squeeze and V_nominal is not None:
            V_nominal = np.asarray(V_nominal, dtype=float)
            if V_nominal.shape != (3 * n, d) or not np.all(np.isfinite(V_nominal)):
                raise GraspInputError(f"V_nominal must be a finite ({3 * n}, {d}) basis; got shape {V_nominal.shape}")
            self.u_squeeze = squeeze_direction(V_nominal, self.mu)

    def initial_memory(self) -> np.ndarray:
        """The memory before the first step (no previous optimum: the first step solves)."""
        return np.zeros(self.memory_size)

    def invalidate(self, memory) -> np.ndarray:
        """A copy of ``memory`` with no previous optimum (the next step solves): for a step
        on which the caller did not use the skipper (e.g. a Problem 5 fallback stretch)."""
        mem = np.array(memory, dtype=float)
        mem[0] = mem[1] = 0.0
        return mem

    # -------------------------------------------------------------------------------------
    def _store_duals(self, mem, duals):
        a, mu_lo, mu_hi, nu = duals
        sl = self.layout
        mem[sl["a"]], mem[sl["mu_lo"]], mem[sl["mu_hi"]], mem[sl["nu"]] = a, mu_lo, mu_hi, nu

    def _candidate_z(self, mem, V, x0):
        """z of the candidate (its force is ``x0 + V z``): the previous z, or the previous force's internal part."""
        if self.carry == "z":
            return mem[self._sl.z]
        return np.linalg.lstsq(V, mem[self._sl.x] - x0, rcond=None)[0]

    def _active(self, mem):
        """The stored active set as index arrays (decoded once per distinct set: a cache, not state)."""
        sl = self.layout
        key = mem[sl["act_cone"].start : sl["act_hi"].stop].tobytes()
        hit = self._active_cache.get(key)
        if hit is None:
            if len(self._active_cache) > 256:
                self._active_cache.clear()
            hit = ActiveSet(self.d, self.mu, np.flatnonzero(mem[sl["act_cone"]]), np.flatnonzero(mem[sl["act_normal"]]),
                            np.flatnonzero(mem[sl["act_lo"]]), np.flatnonzero(mem[sl["act_hi"]]))
            self._active_cache[key] = hit
        return hit

    # -------------------------------------------------------------------------------------
    def step(self, memory, H, V, x0, tau_min=None, tau_max=None, tau_offset=None):
        """One step: keep the previous optimum or update the program and solve.

        Args:
            memory: (memory_size,) loop memory from the previous step (or :meth:`initial_memory`).
            H, V, x0, tau_min, tau_max, tau_offset: this step's reduced coefficients, as
                :meth:`~drake_grasp.programs.ReducedForceProgram.update_reduced` takes them.

        Returns:
            ``(x, tau, memory, stats)``: x (3n,) [N] the contact forces (NaN if the solve
            failed), tau (q,) ``H x`` [N·m], the new memory (a new array) and a
            :class:`SkipStats`. A kept step leaves the program untouched.
        """
        fp = self.program
        mem = np.array(memory, dtype=float)
        q = self.q_program
        lo = np.full(q, -np.inf) if tau_min is None else tau_min
        hi = np.full(q, np.inf) if tau_max is None else tau_max
        if tau_offset is not None:
            lo, hi = lo - tau_offset, hi - tau_offset
        H_full = H
        idle_ok = True
        if self.rows is not None:  # the certificate on the rows that depend on x
            tol = self.feasibility_tol_N
            idle = self.idle
            idle_ok = bool(lo[idle].max() <= tol and hi[idle].min() >= -tol)  # False on NaN too
            rows = self.rows
            H, lo, hi = H[rows], lo[rows], hi[rows]
        kept_in_row = int(mem[1])
        sl = self._sl
        valid = mem[0] != 0
        dx0 = x0 - mem[sl.x0]
        mem[sl.x0] = x0
        reason, fb, tb, gap, t = "first", math.inf, math.inf, math.inf, 0.0
        if valid and kept_in_row >= self.max_skip_steps:
            reason = "max_skip_steps"
        elif valid and not idle_ok:
            reason = "infeasible"
        elif valid and math.sqrt(float(dx0 @ dx0)) > self.max_x0_change_N:
            reason = "jump"
        elif valid and self.d != self.q:  # M = H V not square: no certificate here
            reason = "singular"
        elif valid:
            z = self._candidate_z(mem, V, x0)
            M = H @ V
            if self.refine_iterations > 0:
                fast = square(self, self._active(mem), mem, H, V, x0, lo, hi, z, M)
                if fast is not None and fast[3] == "kept":
                    z, x, tau, _, fb, tb, gap, t = fast
                    mem[1] = kept_in_row + 1
                    mem[sl.z] = z
                    mem[sl.x] = x
                    return x, self._full(tau), mem, SkipStats(True, "refined", fb, tb, gap, t, kept_in_row + 1, True)
            x = x0 + V @ z
            duals = None
            if self.refine_iterations > 0:  # the previous active set's optimum at this step's data
                refined = refine(self, mem, H, V, x0, lo, hi, z, M)
                if refined is not None:
                    z, duals, masks = refined
                    x = x0 + V @ z
            z, x, tau, reason, fb, tb, gap, t = check(self, mem, H, V, x0, lo, hi, z, x, M, duals)
            if reason == "kept" and duals is not None:
                reason = "refined"
                self._store_duals(mem, duals)
                for name, idx in masks.items():
                    mem[self.layout[name]] = 0.0
                    mem[self.layout[name]][idx] = 1.0
            if reason in ("kept", "refined"):
                mem[1] = kept_in_row + 1
                mem[sl.z] = z
                mem[sl.x] = x
                return x, self._full(tau), mem, SkipStats(True, reason, fb, tb, gap, t, kept_in_row + 1, True)
        fp.update_reduced(H_full, V, x0, tau_min, tau_max, tau_offset)
        x, success, info, _ = fp.solve(details=False)
        tau = fp.tau
        mem[1] = 0
        if success and math.isfinite(x.sum()):
            mem[0] = 1
            mem[sl.x] = x
            mem[sl.z] = _z_of(V, x - x0)
            tau_c = tau if self.rows is None else tau[self.rows]
            multipliers(self, mem, x, tau_c, H, V, lo, hi, H @ V)
        else:
            mem[0] = 0
        return x, tau, mem, SkipStats(False, reason, fb, tb, gap, 0.0, 0, bool(success), info.status)

    def _full(self, tau):
        """(q,) torques of every actuator from those of the certificate's rows (idle rows: 0)."""
        if self.rows is None:
            return tau
        full = np.zeros(self.q_program)
        full[self.rows] = tau
        return full


class SkippingProgram:
    """A :class:`SolveSkipper` with its memory kept here: for a plain loop (not a LeafSystem).

    ``solve(H, V, x0, tau_min, tau_max, tau_offset) -> (x, tau, stats)``; :attr:`stats` lists
    every step's :class:`SkipStats`.
    """

    def __init__(self, program: ReducedForceProgram, **kwargs):
        self.skipper = SolveSkipper(program, **kwargs)
        self.memory = self.skipper.initial_memory()
        self.stats: list[SkipStats] = []

    def solve(self, H, V, x0, tau_min=None, tau_max=None, tau_offset=None):
        """One step: ``(x (3n,) [N], tau (q,) [N·m], SkipStats)``, kept or solved (see :class:`SolveSkipper`)."""
        x, tau, self.memory, st = self.skipper.step(self.memory, H, V, x0, tau_min, tau_max, tau_offset)
        self.stats.append(st)
        return x, tau, st

    @property
    def kept_fraction(self) -> float:
        """The share of the steps so far that kept the previous optimum."""
        return float(np.mean([s.kept for s in self.stats])) if self.stats else 0.0
