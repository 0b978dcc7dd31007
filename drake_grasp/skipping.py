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
from pydrake.solvers import MathematicalProgram
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.optimize import nnls

from drake_grasp.errors import GraspInputError
from drake_grasp.programs import ReducedForceProgram
from drake_grasp.solvers import make_solver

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
    """

    kept: bool
    reason: str
    force_bound_N: float
    torque_bound_Nm: float
    gap_bound: float
    squeeze: float
    kept_in_row: int
    success: bool


def _check_tol(name, value):
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a number; got {value!r}") from exc
    if math.isnan(value) or value < 0:
        raise GraspInputError(f"{name} must be >= 0 (inf allowed); got {value!r}")
    return value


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
        max_x0_change_N: re-solve when ``||x0 - x0_prev||_2`` exceeds this [N] (a wrench jump:
            outside the region where the previous active set is worth trying).

    Raises:
        GraspInputError: a bad tolerance, max_skip_steps, carry or V_nominal.
    """

    def __init__(self, program: ReducedForceProgram, *, tolerance_N: float = 0.05, tolerance_Nm: float = 0.005,
                 gap_tolerance: float = math.inf, max_skip_steps: int = 10, feasibility_tol_N: float = 1e-9,
                 carry: str = "z", squeeze: bool = True, V_nominal=None, active_tol: float = 1e-4,
                 refine_iterations: int = 2, max_x0_change_N: float = 0.1):
        if not isinstance(program, ReducedForceProgram):
            raise GraspInputError(f"program must be a ReducedForceProgram; got {type(program).__name__}")
        if carry not in CARRIES:
            raise GraspInputError(f"carry must be one of {CARRIES}; got {carry!r}")
        if isinstance(max_skip_steps, bool) or int(max_skip_steps) != max_skip_steps or max_skip_steps < 0:
            raise GraspInputError(f"max_skip_steps must be an integer >= 0; got {max_skip_steps!r}")
        self.program = program
        self.tolerance_N = _check_tol("tolerance_N", tolerance_N)
        self.tolerance_Nm = _check_tol("tolerance_Nm", tolerance_Nm)
        self.gap_tolerance = _check_tol("gap_tolerance", gap_tolerance)
        self.feasibility_tol_N = _check_tol("feasibility_tol_N", feasibility_tol_N)
        self.active_tol = _check_tol("active_tol", active_tol)
        self.max_x0_change_N = _check_tol("max_x0_change_N", max_x0_change_N)
        self.max_skip_steps = int(max_skip_steps)
        if isinstance(refine_iterations, bool) or int(refine_iterations) != refine_iterations or refine_iterations < 0:
            raise GraspInputError(f"refine_iterations must be an integer >= 0; got {refine_iterations!r}")
        self.refine_iterations = int(refine_iterations)
        self.carry = carry
        n, q, d = program.n, program.q, program.d
        self.n, self.q, self.d = n, q, d
        self.mu = np.asarray(program.mu_design, dtype=float)
        self.f_min = float(program.min_normal_force)
        # Memory: [valid, kept_in_row, z (d), x (3n), a (3n), mu_lo (q), mu_hi (q), sum(nu), the active
        # set's masks (n, n, q, q), x0 (3n) of the last step].
        self._sl = {}
        i = 2
        for name, size in (("z", d), ("x", 3 * n), ("a", 3 * n), ("mu_lo", q), ("mu_hi", q), ("nu", 1),
                           ("act_cone", n), ("act_normal", n), ("act_lo", q), ("act_hi", q), ("x0", 3 * n)):
            self._sl[name] = slice(i, i + size)
            i += size
        self.memory_size = i
        self._eye_d = np.eye(d)
        self._slack = np.empty(2 * n + 2 * q)  # scratch of _feasible
        self._active_cache = {}
        self.u_squeeze = None
        if squeeze and V_nominal is not None:
            V_nominal = np.asarray(V_nominal, dtype=float)
            if V_nominal.shape != (3 * n, d):
                raise GraspInputError(f"V_nominal must have shape ({3 * n}, {d}); got {V_nominal.shape}")
            self.u_squeeze = _squeeze_direction(V_nominal, self.mu)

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
        sl = self._sl
        mem[sl["a"]], mem[sl["mu_lo"]], mem[sl["mu_hi"]], mem[sl["nu"]] = a, mu_lo, mu_hi, nu

    def _candidate(self, mem, V, x0):
        if self.carry == "z":
            z = mem[self._sl["z"]]
        else:
            z = np.linalg.lstsq(V, mem[self._sl["x"]] - x0, rcond=None)[0]
        return z, x0 + V @ z

    def _feasible(self, x, tau, lo, hi):
        """Every slack (cones, normal bounds, torque rows) >= -feasibility_tol_N, in one reduction."""
        X = x.reshape(-1, 3)
        n, q = self.n, self.q
        slack = self._slack
        slack[:n] = self.mu * X[:, 2] - np.hypot(X[:, 0], X[:, 1])
        slack[n : 2 * n] = X[:, 2] - self.f_min
        slack[2 * n : 2 * n + q] = tau - lo
        slack[2 * n + q :] = hi - tau
        return slack.min() >= -self.feasibility_tol_N

    def _squeeze(self, x, V):
        """Smallest t >= 0 with x + t V u_s inside every cone and normal bound (inf if none)."""
        s = V @ self.u_squeeze
        X, S = x.reshape(-1, 3), s.reshape(-1, 3)
        mu2 = self.mu ** 2
        an, bn = X[:, 2], S[:, 2]
        at, bt = X[:, :2], S[:, :2]
        h0 = self.mu * an - np.hypot(at[:, 0], at[:, 1])
        need = h0 < 0
        t = 0.0
        if need.any():
            A = (mu2 * bn * bn - (bt * bt).sum(1))[need]
            B = 2 * (mu2 * an * bn - (at * bt).sum(1))[need]
            C = (mu2 * an * an - (at * at).sum(1))[need]
            if (A <= 0).any() or (bn[need] <= 0).any():  # s not strictly inside that cone
                return math.inf, s
            disc = B * B - 4 * A * C
            if (disc < 0).any():
                return math.inf, s
            t = float(((-B + np.sqrt(disc)) / (2 * A)).max()) * (1 + 1e-9) + 1e-12
        low = an < self.f_min
        if low.any():
            if (bn[low] <= 0).any():
                return math.inf, s
            t = max(t, float(((self.f_min - an[low]) / bn[low]).max()) * (1 + 1e-9))
        return t, s

    def _bounds(self, mem, H, V, x0, lo, hi, tau_c, M, duals=None):
        """(force bound [N], torque bound [N·m], relative gap) of a feasible candidate, from the
        multipliers in ``mem`` or ``duals = (a, mu_lo, mu_hi, sum nu)``."""
        sl = self._sl
        a, mu_lo, mu_hi, nu = duals if duals is not None else \
            (mem[sl["a"]], mem[sl["mu_lo"]], mem[sl["mu_hi"]], mem[sl["nu"]][0])
        tau0 = H @ x0
        VT = V.T
        try:
            Y = np.linalg.solve(M.T, np.column_stack([VT @ a, VT]))
        except np.linalg.LinAlgError:
            return math.inf, math.inf, math.inf
        ya, B = Y[:, 0], Y[:, 1:]  # M^{-T} V^T a and (V M^{-1})^T
        eta = mu_lo - mu_hi
        y = ya + eta
        const = self.f_min * nu
        if mu_lo.any():
            const += float(mu_lo[np.isfinite(lo)] @ lo[np.isfinite(lo)])
        if mu_hi.any():
            const += -float(mu_hi[np.isfinite(hi)] @ hi[np.isfinite(hi)])
        L1 = float(ya @ tau0 - a @ x0 + const)
        yy = float(y @ y)
        g = L1 * L1 / yy if (L1 > 0 and yy > 0) else 0.0
        cost2 = float(tau_c @ tau_c)
        dtau = math.sqrt(max(cost2 - g, 0.0))
        Bf = B.ravel()
        kx = math.sqrt(float(Bf @ Bf))  # ||V M^{-1}||_F >= its 2-norm
        cost = math.sqrt(cost2)
        gap = (cost - math.sqrt(g)) / cost if cost > 0 else (0.0 if g == 0 else math.inf)
        return kx * dtau, dtau, gap

    def _multipliers(self, mem, x, tau, H, V, lo, hi, M):
        """Stores in ``mem`` the multipliers of the near-active constraints at a solve's optimum."""
        n, sl = self.n, self._sl
        X = x.reshape(-1, 3)
        mu = self.mu
        tn = np.hypot(X[:, 0], X[:, 1])
        scale = 1.0 + np.abs(X[:, 2])
        cone = np.flatnonzero(mu * X[:, 2] - tn <= self.active_tol * scale)
        normal = np.flatnonzero(X[:, 2] - self.f_min <= self.active_tol * scale) if self.f_min > 0 else \
            np.zeros(0, dtype=int)
        span = np.maximum(1.0, np.abs(tau))
        t_lo = np.flatnonzero(np.isfinite(lo) & (tau - lo <= self.active_tol * span))
        t_hi = np.flatnonzero(np.isfinite(hi) & (hi - tau <= self.active_tol * span))
        # Columns in x-space: cone i: K_i^T J s_i, s_i = (mu n, t1, t2), J = diag(1, -1, -1):
        # K_i^T (mu n, -t1, -t2) = (-t1, -t2, mu^2 n) at rows 3i..3i+2; normal i: e_{3i+2}.
        A = np.zeros((3 * n, cone.size + normal.size))
        for j, i in enumerate(cone):
            A[3 * i : 3 * i + 3, j] = (-X[i, 0], -X[i, 1], mu[i] ** 2 * X[i, 2])
        for j, i in enumerate(normal):
            A[3 * i + 2, cone.size + j] = 1.0
        try:
            W = np.linalg.solve(M.T, V.T @ A) if A.shape[1] else np.zeros((self.q, 0))
        except np.linalg.LinAlgError:
            W = None
        for name in ("a", "act_cone", "act_normal", "act_lo", "act_hi"):
            mem[sl[name]] = 0.0
        mem[sl["mu_lo"]] = 0.0
        mem[sl["mu_hi"]] = 0.0
        mem[sl["nu"]] = 0.0
        if W is None:
            return
        Eq = np.eye(self.q)
        cols = np.hstack([W, Eq[:, t_lo], -Eq[:, t_hi]])
        if cols.shape[1] == 0:
            return
        beta, _ = nnls(cols, 2.0 * tau)
        k = A.shape[1]
        for name, idx, b in (("act_cone", cone, beta[: cone.size]), ("act_normal", normal, beta[cone.size : k]),
                             ("act_lo", t_lo, beta[k : k + t_lo.size]), ("act_hi", t_hi, beta[k + t_lo.size :])):
            mask = np.zeros(self._sl[name].stop - self._sl[name].start)
            mask[idx[b > 0]] = 1.0
            mem[self._sl[name]] = mask
        mem[sl["a"]] = A @ beta[:k]
        mem[sl["nu"]] = beta[cone.size:k].sum()
        mem[sl["mu_lo"]][t_lo] = beta[k : k + t_lo.size]
        mem[sl["mu_hi"]][t_hi] = beta[k + t_lo.size :]

    def _refine(self, mem, H, V, x0, lo, hi, z, M):
        """The previous active set's optimum at the new data: Newton steps on its KKT system
        (the Lagrangian's Hessian includes the cones' curvature); a constraint whose
        multiplier turns negative is dropped and the steps repeated, once.

        Returns ``(z, duals, active)`` (duals as :meth:`_bounds` takes them, multipliers
        clipped at 0, which keeps the bound valid; active: the index arrays of the active
        set) or None when the KKT matrix is singular.
        """
        sl = self._sl
        cone = np.flatnonzero(mem[sl["act_cone"]])
        normal = np.flatnonzero(mem[sl["act_normal"]])
        t_lo, t_hi = np.flatnonzero(mem[sl["act_lo"]]), np.flatnonzero(mem[sl["act_hi"]])
        d = self.d
        Q = 2.0 * (M.T @ M)
        tau0 = H @ x0
        V3 = V.reshape(self.n, 3, d)
        X0 = x0.reshape(-1, 3)
        # Cone multipliers of mu n - |t| >= 0 from the stored a (a_i = beta_i / |t_i| (-t1, -t2, mu^2 n)).
        beta_cone = mem[sl["a"]][3 * cone + 2] / self.mu[cone]
        for attempt in range(2):
            mu = self.mu[cone]
            nc, nn, nl = cone.size, normal.size, t_lo.size
            m = nc + nn + nl + t_hi.size
            Vc, X0c = V3[cone], X0[cone]  # (nc, 3, d), (nc, 3)
            Vn, x0n = V3[normal, 2], X0[normal, 2]
            K = np.zeros((d + m, d + m))
            rhs = np.empty(d + m)
            C = K[d:, :d]  # the constraint rows (a view into K)
            C[nc : nc + nn] = Vn
            C[nc + nn : nc + nn + nl] = M[t_lo]
            C[nc + nn + nl :] = -M[t_hi]
            for _ in range(self.refine_iterations):
                Xc = X0c + Vc @ z
                tn = np.hypot(Xc[:, 0], Xc[:, 1])
                if (tn <= 0).any():
                    return None
                th0, th1 = Xc[:, 0] / tn, Xc[:, 1] / tn
                Ct = -(th0[:, None] * Vc[:, 0] + th1[:, None] * Vc[:, 1])  # grad of -|t| in z
                C[:nc] = Ct + mu[:, None] * Vc[:, 2]
                tau = tau0 + M @ z
                rhs[d : d + nc] = tn - mu * Xc[:, 2]
                rhs[d + nc : d + nc + nn] = self.f_min - x0n - Vn @ z
                rhs[d + nc + nn : d + nc + nn + nl] = lo[t_lo] - tau[t_lo]
                rhs[d + nc + nn + nl :] = tau[t_hi] - hi[t_hi]
                rhs[:d] = -2.0 * (M.T @ tau)
                # Hessian of the Lagrangian: Q + sum beta_i Vt_i^T (I - th th^T) Vt_i / |t_i|.
                wsq = np.sqrt(np.maximum(beta_cone, 0.0) / tn)
                Vw = (Vc[:, :2] * wsq[:, None, None]).reshape(-1, d)
                Cw = Ct * wsq[:, None]
                K[:d, :d] = Q + Vw.T @ Vw - Cw.T @ Cw
                K[:d, d:] = -C.T
                try:
                    sol = np.linalg.solve(K, rhs)
                except np.linalg.LinAlgError:
                    return None
                z = z + sol[:d]
                beta = sol[d:]
                beta_cone = beta[:nc]
            neg = beta < -1e-9 * max(1.0, float(np.abs(beta).max()))
            if attempt == 1 or not neg.any():
                break
            keep = ~neg
            cone, normal = cone[keep[:nc]], normal[keep[nc : nc + nn]]
            t_lo, t_hi = t_lo[keep[nc + nn : nc + nn + nl]], t_hi[keep[nc + nn + nl :]]
            beta_cone = beta_cone[keep[:nc]]
        beta = np.maximum(beta, 0.0)
        nc, nn = cone.size, normal.size
        Xc = X0[cone] + V3[cone] @ z
        tn = np.hypot(Xc[:, 0], Xc[:, 1])
        w = beta[:nc] / tn  # the gradient of mu n - |t| is a_i / |t_i| on the cone's surface
        a = np.zeros(3 * self.n)
        A3 = a.reshape(-1, 3)
        A3[cone, 0], A3[cone, 1], A3[cone, 2] = -w * Xc[:, 0], -w * Xc[:, 1], w * self.mu[cone] ** 2 * Xc[:, 2]
        A3[normal, 2] += beta[nc : nc + nn]
        mu_lo, mu_hi = np.zeros(self.q), np.zeros(self.q)
        mu_lo[t_lo] = beta[nc + nn : nc + nn + t_lo.size]
        mu_hi[t_hi] = beta[nc + nn + t_lo.size :]
        active = {"act_cone": cone, "act_normal": normal, "act_lo": t_lo, "act_hi": t_hi}
        return z, (a, mu_lo, mu_hi, float(beta[nc : nc + nn].sum())), active

    def _active(self, mem):
        """The stored active set as index arrays (decoded once per distinct set: a cache, not state)."""
        sl = self._sl
        key = mem[sl["act_cone"].start : sl["act_hi"].stop].tobytes()
        hit = self._active_cache.get(key)
        if hit is None:
            if len(self._active_cache) > 256:
                self._active_cache.clear()
            cone = np.flatnonzero(mem[sl["act_cone"]])
            normal = np.flatnonzero(mem[sl["act_normal"]])
            t_lo, t_hi = np.flatnonzero(mem[sl["act_lo"]]), np.flatnonzero(mem[sl["act_hi"]])
            hit = (cone, normal, t_lo, t_hi, self.mu[cone], 3 * cone + 2)
            self._active_cache[key] = hit
        return hit

    def _square(self, mem, H, V, x0, lo, hi, z, M):
        """The fast path of :meth:`_refine` (m <= d active constraints, at least one cone):
        with exactly d they alone fix z (Newton steps on them, the multipliers from
        stationarity ``C^T beta = 2 M^T tau``); with fewer, Newton steps on the KKT system
        with the cones' curvature in the Lagrangian's Hessian. The certificate in closed form.

        With the cones relaxed to their tangent half-spaces at the candidate (``mu n - t_hat . t
        >= 0`` holds on the whole cone for any unit ``t_hat``), the Lagrangian with these
        multipliers is ``||tau||² - beta^T (C z + e)``, whose infimum over z with the best scale
        of beta is ``g = L1² / ||y||²``, ``y = M^{-T} C^T beta = 2 tau_r`` (tau_r: the refined
        point's torque, when stationarity holds), ``L1 = y^T tau0 - beta^T e``. Returns None when
        the path does not apply (more than d constraints or no cone, a singular system, a negative
        multiplier: the active set changed), else ``(z, x, tau, reason, fb, tb, gap, t)``.
        """
        cone, normal, t_lo, t_hi, mu, cn = self._active(mem)
        nc, nn, nl = cone.size, normal.size, t_lo.size
        d = self.d
        m = nc + nn + nl + t_hi.size
        if m > d or nc == 0:
            return None
        tau0 = H @ x0
        V3 = V.reshape(self.n, 3, d)
        Vc = V3[cone]
        X0c = x0.reshape(-1, 3)[cone]
        C = np.empty((m, d))
        e = np.empty(m)
        if m > nc:  # the linear rows (constant in z): n - f_min, tau - lo, hi - tau
            C[nc : nc + nn] = V3[normal, 2]
            C[nc + nn : nc + nn + nl] = M[t_lo]
            C[nc + nn + nl :] = -M[t_hi]
            e[nc : nc + nn] = x0[3 * normal + 2] - self.f_min
            e[nc + nn : nc + nn + nl] = tau0[t_lo] - lo[t_lo]
            e[nc + nn + nl :] = hi[t_hi] - tau0[t_hi]
        square = m == d
        if not square:  # the KKT system [[Hess L, -C^T], [C, 0]] [dz; beta] = [-grad f; -r]
            Q = 2.0 * (M.T @ M)
            K = np.zeros((d + m, d + m))
            rhs = np.empty(d + m)
            beta = np.maximum(mem[self._sl["a"]][cn] / mu, 0.0)  # cone multipliers of the last step
            if m > nc:
                beta = np.concatenate([beta, np.zeros(m - nc)])
        for it in range(self.refine_iterations):
            Xc = X0c + Vc @ z
            tn = np.hypot(Xc[:, 0], Xc[:, 1])
            th0, th1 = Xc[:, 0] / tn, Xc[:, 1] / tn
            Ct = th0[:, None] * Vc[:, 0] + th1[:, None] * Vc[:, 1]  # t_hat . t in z
            C[:nc] = mu[:, None] * Vc[:, 2] - Ct
            # Residuals: mu n - |t| of the cones; C z + e of the linear rows.
            r = C @ z
            r[:nc] = mu * Xc[:, 2] - tn
            if m > nc:
                r[nc:] += e[nc:]
            if it > 0 and np.abs(r).max() <= 1e-12 * (1.0 + tn.max()):
                break  # converged: the active set's constraints hold to rounding
            if square:
                _, _, dz, info = _dgesv(C, r)
                if info != 0:
                    return None
                z = z - dz
                continue
            # Hessian of the Lagrangian: Q + sum beta_i Vt_i^T (I - th th^T) Vt_i / |t_i| (the cones' curvature).
            wsq = np.sqrt(np.maximum(beta[:nc], 0.0) / tn)
            Vw = (Vc[:, :2] * wsq[:, None, None]).reshape(-1, d)
            Cw = Ct * wsq[:, None]
            K[:d, :d] = Q + Vw.T @ Vw - Cw.T @ Cw
            K[:d, d:] = -C.T
            K[d:, :d] = C
            rhs[:d] = -2.0 * (M.T @ (tau0 + M @ z))
            rhs[d:] = -r
            _, _, sol, info = _dgesv(K, rhs)
            if info != 0:
                return None
            z = z + sol[:d]
            beta = sol[d:]
        tau_r = tau0 + M @ z
        if square:
            _, _, beta, info = _dgesv(C.T.copy(), 2.0 * (M.T @ tau_r))
            if info != 0:
                return None
        if beta.min() < 0:
            return None
        # The cones relaxed to half-spaces mu n - t_hat . t >= 0 with the last iteration's t_hat (valid
        # for any unit t_hat; C's cone rows are these): their constant part in z.
        e[:nc] = mu * X0c[:, 2] - th0 * X0c[:, 0] - th1 * X0c[:, 1]
        x = x0 + V @ z
        tau = tau_r
        t = 0.0
        if not self._feasible(x, tau, lo, hi):
            if self.u_squeeze is None:
                return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
            t, s = self._squeeze(x, V)
            if not math.isfinite(t):
                return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
            x = x + t * s
            z = z + t * self.u_squeeze
            tau = H @ x
            if not self._feasible(x, tau, lo, hi):
                return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
        # y = M^{-T} C^T beta is 2 tau_r up to the solve's rounding: computed, not assumed.
        _, _, Minv, info = _dgesv(M, self._eye_d)
        if info != 0:
            return z, x, tau, "singular", math.inf, math.inf, math.inf, t
        y = Minv.T @ (C.T @ beta)
        L1 = float(y @ tau0 - beta @ e)
        yy = float(y @ y)
        g = L1 * L1 / yy if (L1 > 0 and yy > 0) else 0.0
        cost2 = float(tau @ tau)
        tb = math.sqrt(max(cost2 - g, 0.0))
        F = (V @ Minv).ravel()
        fb = math.sqrt(float(F @ F)) * tb
        cost = math.sqrt(cost2)
        gap = (cost - math.sqrt(g)) / cost if cost > 0 else 0.0
        reason = "torque_bound" if tb > self.tolerance_Nm else "force_bound" if fb > self.tolerance_N else \
            "gap" if gap > self.gap_tolerance else "kept"
        if reason == "kept":  # the multipliers for the next step, in the layout of a
            sl = self._sl
            a = np.zeros(3 * self.n)
            a3 = a.reshape(-1, 3)
            bc = beta[:nc]
            a3[cone, 0], a3[cone, 1], a3[cone, 2] = -bc * th0, -bc * th1, bc * mu
            a3[normal, 2] += beta[nc : nc + nn]
            mem[sl["a"]] = a
            mem[sl["nu"]] = float(beta[nc : nc + nn].sum())
            mu_lo, mu_hi = mem[sl["mu_lo"]], mem[sl["mu_hi"]]
            mu_lo[:] = 0.0
            mu_hi[:] = 0.0
            mu_lo[t_lo] = beta[nc + nn : nc + nn + nl]
            mu_hi[t_hi] = beta[nc + nn + nl :]
        return z, x, tau, reason, fb, tb, gap, t

    def _check(self, mem, H, V, x0, lo, hi, z, x, M, duals=None):
        """Feasibility (with the squeeze) and the certificate of one candidate: (z, x, tau, reason, fb, tb, gap, t)."""
        tau = H @ x
        t = 0.0
        if not self._feasible(x, tau, lo, hi) and self.u_squeeze is not None:
            t, s = self._squeeze(x, V)
            if math.isfinite(t):
                x = x + t * s
                z = z + t * self.u_squeeze
                tau = H @ x
        if not self._feasible(x, tau, lo, hi):
            return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
        fb, tb, gap = self._bounds(mem, H, V, x0, lo, hi, tau, M, duals)
        if not math.isfinite(tb):
            reason = "singular"
        elif tb > self.tolerance_Nm:
            reason = "torque_bound"
        elif fb > self.tolerance_N:
            reason = "force_bound"
        elif gap > self.gap_tolerance:
            reason = "gap"
        else:
            reason = "kept"
        return z, x, tau, reason, fb, tb, gap, t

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
        q = self.q
        off = np.zeros(q) if tau_offset is None else tau_offset
        lo = (np.full(q, -np.inf) if tau_min is None else tau_min) - off
        hi = (np.full(q, np.inf) if tau_max is None else tau_max) - off
        inf = math.inf
        kept_in_row = int(mem[1])
        reason, fb, tb, gap, t = "first", inf, inf, inf, 0.0
        dx0 = x0 - mem[self._sl["x0"]]
        mem[self._sl["x0"]] = x0
        if mem[0] != 0 and kept_in_row >= self.max_skip_steps:
            reason = "max_skip_steps"
        elif mem[0] != 0 and math.sqrt(float(dx0 @ dx0)) > self.max_x0_change_N:
            reason = "jump"
        elif mem[0] != 0 and self.d != self.q:  # M = H V not square: no certificate here
            reason = "singular"
        elif mem[0] != 0:
            z, x = self._candidate(mem, V, x0)
            M = H @ V
            duals = None
            fast = self._square(mem, H, V, x0, lo, hi, z, M) if self.refine_iterations > 0 else None
            if fast is not None and fast[3] == "kept":
                z, x, tau, _, fb, tb, gap, t = fast
                mem[1] = kept_in_row + 1
                mem[self._sl["z"]] = z
                mem[self._sl["x"]] = x
                return x, tau, mem, SkipStats(True, "refined", fb, tb, gap, t, kept_in_row + 1, True)
            if self.refine_iterations > 0:  # the previous active set's optimum at this step's data
                refined = self._refine(mem, H, V, x0, lo, hi, z, M)
                if refined is not None:
                    z, duals, masks = refined
                    x = x0 + V @ z
            z, x, tau, reason, fb, tb, gap, t = self._check(mem, H, V, x0, lo, hi, z, x, M, duals)
            if reason == "kept" and duals is not None:
                reason = "refined"
                self._store_duals(mem, duals)
                for name, idx in masks.items():
                    mem[self._sl[name]] = 0.0
                    mem[self._sl[name]][idx] = 1.0
            if reason in ("kept", "refined"):
                mem[1] = kept_in_row + 1
                mem[self._sl["z"]] = z
                mem[self._sl["x"]] = x
                return x, tau, mem, SkipStats(True, reason, fb, tb, gap, t, kept_in_row + 1, True)
        fp.update_reduced(H, V, x0, tau_min, tau_max, tau_offset)
        x, success, _, _ = fp.solve(details=False)
        tau = fp.tau
        mem[1] = 0
        if success and math.isfinite(x.sum()):
            mem[0] = 1
            mem[self._sl["x"]] = x
            # z of x: V^T V z = V^T (x - x0) (V has full column rank whenever M is invertible).
            mem[self._sl["z"]] = np.linalg.lstsq(V, x - x0, rcond=None)[0]
            self._multipliers(mem, x, tau, H, V, lo, hi, H @ V)
        else:
            mem[0] = 0
        return x, tau, mem, SkipStats(False, reason, fb, tb, gap, 0.0, 0, bool(success))


def _squeeze_direction(V, mu):
    """u (d,) maximizing the smallest margin of ``V u`` in the cones ``||t|| <= mu n`` with ||u||_inf <= 1.

    Solved once (Clarabel). Returns None when no direction is strictly inside every cone.
    """
    n, d = V.shape[0] // 3, V.shape[1]
    prog = MathematicalProgram()
    u = prog.NewContinuousVariables(d, "u")
    m = prog.NewContinuousVariables(1, "m")
    prog.AddLinearCost([-1.0], 0.0, m)
    for i in range(n):
        Vi = V[3 * i : 3 * i + 3]
        A = np.zeros((3, d + 1))
        A[0, :d], A[0, d] = mu[i] * Vi[2], -1.0
        A[1, :d], A[2, :d] = Vi[0], Vi[1]
        prog.AddLorentzConeConstraint(A, np.zeros(3), np.concatenate([u, m]))
    prog.AddBoundingBoxConstraint(-1.0, 1.0, u)
    prog.AddBoundingBoxConstraint(-10.0, 10.0, m)
    solver, options = make_solver("clarabel")
    result = solver.Solve(prog, None, options)
    if not result.is_success() or result.GetSolution(m)[0] <= 0:
        return None
    return result.GetSolution(u)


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
        x, tau, self.memory, st = self.skipper.step(self.memory, H, V, x0, tau_min, tau_max, tau_offset)
        self.stats.append(st)
        return x, tau, st

    @property
    def kept_fraction(self) -> float:
        return float(np.mean([s.kept for s in self.stats])) if self.stats else 0.0
