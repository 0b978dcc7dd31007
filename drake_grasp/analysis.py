"""The paper's analysis on a :class:`~drake_grasp.grasp.GraspModel`: closure, feasibility, optimal forces.

* :func:`force_closure` (Proposition 1) and :func:`active_force_closure`
  (Proposition 2): rank test plus a margin problem.
* :func:`active_feasibility` (Problem 2, with torque limits) and :func:`mu_threshold`.
* :func:`optimize_forces` (Problems 4, 5, 6), one solve of a
  :class:`~drake_grasp.programs.ForceProgram`.

Each returns a typed result with the solver's status; an infeasible or failed
problem is reported, never raised.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_grasp._records import array_equality
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import MU_MAX, GraspModel, float_array, friction_cone_ratio, real_number
from drake_grasp.programs import ForceProgram, add_friction_cone, check_cone, check_positive
from drake_grasp.residuals import RESIDUAL_TOLERANCE, check_residuals
from drake_grasp.solvers import is_infeasible, make_solver, safe_solve, solve_info, solver_key
from drake_grasp.subspaces import Subspaces, checked_subspaces, decompose

__all__ = [
    "ClosureReport",
    "FeasibilityReport",
    "ForceSolution",
    "active_feasibility",
    "active_force_closure",
    "force_closure",
    "mu_threshold",
    "optimize_forces",
    "squeeze_limit",
]

_MAX_BISECTIONS = 200  # mu_threshold's bound: 200 halvings reach any tol > 0 on [lo, hi] in floats


def _solve_with_fallback(prog, solver: str, fallbacks=("scs", "csdp"), options=None):
    """Solves; if the first solver hits a numerical error, tries the fallbacks."""
    solver, tried = solver_key(solver), []
    for name in (solver,) + tuple(f for f in fallbacks if f != solver):
        s, opts = make_solver(name, options if name == solver else None)
        result, info = safe_solve(s, prog, opts, name)  # an exception (CSDP's fatal error at mu = 1e300) fails over
        info = solve_info(name, result) if info is None else info
        tried.append(f"{name}: {info.status}")
        if info.success or result is not None and "NumericalError" not in info.status \
                and "kSolverSpecificError" not in info.status:
            return name, result, info, tried
    return name, result, info, tried


@array_equality
@dataclass(frozen=True)
class ClosureReport:
    """Result of :func:`force_closure` / :func:`active_force_closure`.

    Attributes:
        closed: rank(G) = 6 and margin > tol · min(mu) (a tolerance relative to the cones).
        margin: the largest t such that every ``P_i(x) ⪰ t I`` for an internal
            force x (active internal, for active closure) whose mean normal
            force is 1 N; dimensionless, at most min(mu). ``nan`` if unsolved.
        x: (3n,) the maximizing internal force [N], or NaN.
        rank_G: numerical rank of G.
        active: True for Proposition 2 (x restricted to U_AI).
        status: solver status (with the solvers tried if a fallback ran).
        solver: the solver that produced the answer.
    """

    closed: bool
    margin: float
    x: np.ndarray
    rank_G: int
    active: bool
    status: str
    solver: str


def _closure(grasp: GraspModel, active: bool, solver: str, cone: str, tol: float, subspaces):
    check_cone(cone)
    tol = check_positive("tol", tol, allow_zero=True)  # (a negative tol would call a non-closure grasp closed)
    sub = checked_subspaces(grasp, subspaces)
    n, m = grasp.num_contacts, grasp.num_forces
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(m, "x")
    t = prog.NewContinuousVariables(1, "t")
    # Written over x with G x = 0 (not over a Ker G basis): Clarabel returned
    # NumericalError on the dense-basis form of this margin problem.
    A_eq = grasp.G if not active else np.vstack([grasp.G, sub.V_PI.T])
    prog.AddLinearEqualityConstraint(A_eq, np.zeros(A_eq.shape[0]), x).evaluator().set_description(
        "internal force" + (" (active)" if active else "")
    )
    prog.AddLinearEqualityConstraint(np.ones((1, n)), [float(n)], x[2::3]).evaluator().set_description(
        "mean normal force = 1 N"
    )
    for i in range(n):
        add_friction_cone(prog, x[3 * i : 3 * i + 3], float(grasp.mu[i]), cone, t)
    prog.AddLinearCost([-1.0], 0.0, t)
    name, result, info, tried = _solve_with_fallback(prog, solver)
    status = info.status if len(tried) == 1 else "; ".join(tried)
    if info.success:
        margin = float(result.GetSolution(t)[0])
        xs = result.GetSolution(x)
    else:
        margin, xs = float("nan"), np.full(m, np.nan)
    # Relative to the cones: the margin is at most min(mu) (mean normal force 1 N), so a fixed
    # tolerance would call any grasp open at a tiny mu and hide a broken cone at a large one.
    closed = sub.rank_G == 6 and info.success and margin > tol * float(np.min(grasp.mu))
    return ClosureReport(closed, margin, xs, sub.rank_G, active, status, name)


def force_closure(grasp: GraspModel, *, solver: str = "clarabel", cone: str = "lorentz", tol: float = 1e-6,
                  subspaces: Subspaces | None = None) -> ClosureReport:
    """Proposition 1 (force closure): rank G = 6 and an internal force ``x`` (``G x = 0``) strictly
    inside every friction cone exists, the margin ``max t`` with ``P_i(x_i) ⪰ t I`` and a mean
    normal force of 1 N.

    Args:
        grasp: the grasp (G, mu; H is not used).
        solver: "clarabel", "scs" or "csdp". cone: "lorentz" (second-order cones) or "lmi"
            (the paper's 2×2 LMIs of eq. (3), ``P_i(x_i) ⪰ t I``).
        tol: the verdict's tolerance, relative to the force scale (the margin is dimensionless,
            for a mean normal force of 1 N) and to the cones: closed when the margin exceeds
            ``tol · min(mu)``.
        subspaces: the grasp's :func:`~drake_grasp.subspaces.decompose` if already made.

    Returns:
        :class:`ClosureReport`: ``closed``, the margin and the internal force that attains it.
        A failed solve is ``closed=False`` with the solver's status; it does not raise.

    Raises:
        GraspInputError: a grasp that is not a GraspModel, an unknown solver or cone, a bad tol.
    """
    return _closure(grasp, False, solver, cone, tol, subspaces)


def active_force_closure(grasp: GraspModel, *, solver: str = "clarabel", cone: str = "lorentz",
                         tol: float = 1e-6, subspaces: Subspaces | None = None) -> ClosureReport:
    """Proposition 2 (active force closure): rank G = 6 and an ACTIVE internal force (in U_AI, the
    joint torques can produce it) strictly inside every friction cone. With the spanning split
    of :func:`~drake_grasp.subspaces.decompose` (the strict one gives every palm force 0, so it
    can never hold with a palm contact: README, "where the paper is loose").

    Args:
        grasp: the grasp (G, H, mu; the torque limits are not used: closure is about directions).
        solver, cone, tol, subspaces: as :func:`force_closure` (closed when rank G = 6 and the
            margin exceeds ``tol · min(mu)``).

    Returns:
        :class:`ClosureReport`: ``closed``, the margin and the active internal force (3n,) [N, contact
        frames] that attains it. A failed solve is ``closed=False`` with the solver's status.

    Raises:
        GraspInputError: a grasp that is not a GraspModel, an unknown solver or cone, a bad tol.
    """
    return _closure(grasp, True, solver, cone, tol, subspaces)


@array_equality
@dataclass(frozen=True)
class FeasibilityReport:
    """Result of :func:`active_feasibility` (Problem 2).

    Attributes:
        feasible: an actively generated x = x0 + V_AI z meets the cones and
            torque limits: margin >= -tol · min(mu) · s with the load scale ``s = max(1 N,
            ||w_ext||)``, and the answer's residuals within their tolerances
            (:func:`~drake_grasp.residuals.check_residuals`, on force scales that include the
            normal forces: the margin is maximized, so the forces grow with it; at ~100 N of
            squeeze the solver's equilibrium error was 7.8e-6 N), its passive part as well.
        margin: the largest t with every ``P_i(x) ⪰ t I`` [N], capped at
            ``margin_cap``; ``nan`` when the problem has no solution at all.
        x: (3n,) the maximizing force [N] (NaN if none), tau: (q,) = H x [N·m].
        status, solver: as reported.
    """

    feasible: bool
    margin: float
    x: np.ndarray
    tau: np.ndarray
    status: str
    solver: str


def active_feasibility(grasp: GraspModel, w_ext, *, solver: str = "clarabel", cone: str = "lorentz",
                       tol: float = 1e-7, margin_cap: float = 1e3, subspaces: Subspaces | None = None
                       ) -> FeasibilityReport:
    """Problem 2: can the hand actively hold the object against ``w_ext`` within its torque limits?

    Args:
        grasp: the grasp. w_ext: (6,) external wrench ``[torque; force]`` on
            the object about its origin, in W [N·m; N] (gravity included).
        solver, cone: as :func:`force_closure`. tol: relative tolerance of the verdict (see
            :class:`FeasibilityReport`). subspaces: the grasp's decomposition if made.
        margin_cap: bound on the margin [N] so the problem stays bounded when
            the torque limits do not bound the internal force.

    Returns:
        :class:`FeasibilityReport` (a failed solve is ``feasible=False`` with its status).

    Raises:
        GraspInputError: a bad grasp, w_ext, solver, cone, tol or margin_cap.
    """
    sub = checked_subspaces(grasp, subspaces)
    w = grasp.check_wrench(w_ext)
    check_cone(cone)
    check_positive("margin_cap", margin_cap)
    tol = check_positive("tol", tol, allow_zero=True)
    n, m = grasp.num_contacts, grasp.num_forces
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(m, "x")
    t = prog.NewContinuousVariables(1, "t")
    A_eq = np.vstack([grasp.G, sub.V_PI.T])  # x = x0 + V_AI z  <=>  G x = -w, V_PI^T x = 0
    b_eq = np.concatenate([-w, np.zeros(sub.V_PI.shape[1])])
    prog.AddLinearEqualityConstraint(A_eq, b_eq, x).evaluator().set_description("equilibrium, active only")
    for i in range(n):
        add_friction_cone(prog, x[3 * i : 3 * i + 3], float(grasp.mu[i]), cone, t)
    if grasp.has_torque_limits:
        prog.AddLinearConstraint(grasp.H, grasp.tau_min, grasp.tau_max, x).evaluator().set_description(
            "joint torque limits"
        )
    prog.AddBoundingBoxConstraint(-np.inf, margin_cap, t)
    prog.AddLinearCost([-1.0], 0.0, t)
    name, result, info, tried = _solve_with_fallback(prog, solver)
    status = info.status if len(tried) == 1 else "; ".join(tried)
    if info.success:
        margin, xs = float(result.GetSolution(t)[0]), result.GetSolution(x)
    else:
        margin, xs = float("nan"), np.full(m, np.nan)
    scale = max(1.0, float(np.linalg.norm(w)))
    feasible = bool(info.success and margin >= -tol * float(np.min(grasp.mu)) * scale)
    if feasible:  # the answer checked as every solver's is (residuals.check_residuals), and its passive part
        problem = check_residuals(grasp, w, xs, grasp.mu)[0]
        passive = float(np.max(np.abs(sub.V_PI.T @ xs), initial=0.0))
        if problem is None and passive > RESIDUAL_TOLERANCE * max(scale, float(np.abs(xs[2::3]).sum())):
            problem = f"a passive internal part of {passive:.3g} N"
        if problem is not None:
            feasible = False
            status += f"; {problem}"
    return FeasibilityReport(feasible, margin, xs, grasp.H @ xs, status, name)


def mu_threshold(grasp: GraspModel, test: str = "active_closure", w_ext=None, *, lo: float = 1e-3,
                 hi: float = 10.0, tol: float = 1e-4, solver: str = "clarabel") -> float:
    """The smallest mu (by bisection on [lo, hi]) at which ``test`` holds.

    Args:
        grasp: the grasp (its G, H, torque limits; its own mu is replaced by each trial mu).
        test: "closure" (Prop. 1), "active_closure" (Prop. 2) or
            "active_feasibility" (Problem 2 against ``w_ext``, torque limits
            included).
        w_ext: (6,) [N·m; N] the external wrench on the object about its origin in W, its weight
            included (``active_feasibility`` only; the others ignore it).
        lo, hi: the bracket, ``0 < lo < hi``. tol: the bracket's final width.
        solver: as :func:`force_closure`.

    Returns:
        The threshold to within ``tol``; ``inf`` if the test fails at ``hi``,
        ``lo`` if it already holds at ``lo``.

    Raises:
        GraspInputError: an unknown test, no w_ext for "active_feasibility", a bad bracket or tol.
    """
    if test not in ("closure", "active_closure", "active_feasibility"):
        raise GraspInputError(f"test must be 'closure', 'active_closure' or 'active_feasibility'; got {test!r}")
    if test == "active_feasibility" and w_ext is None:
        raise GraspInputError("w_ext is required for test='active_feasibility'")
    lo, hi = real_number("lo", lo), real_number("hi", hi)
    if not 0 < lo < hi <= MU_MAX:
        raise GraspInputError(f"need 0 < lo < hi <= {MU_MAX:g} (the widest cone a grasp may have); got lo={lo!r}, "
                              f"hi={hi!r}")
    tol = check_positive("tol", tol)
    sub = decompose(grasp)

    def holds(mu):
        g = grasp.with_mu(mu)
        if test == "closure":
            return force_closure(g, solver=solver, subspaces=sub).closed
        if test == "active_closure":
            return active_force_closure(g, solver=solver, subspaces=sub).closed
        return active_feasibility(g, w_ext, solver=solver, subspaces=sub).feasible

    if holds(lo):
        return lo
    if not holds(hi):
        return float("inf")
    for _ in range(_MAX_BISECTIONS):  # (a tol below float spacing would never be reached)
        if hi - lo <= tol:
            break
        mid = 0.5 * (lo + hi)
        if not lo < mid < hi:
            break
        lo, hi = (lo, mid) if holds(mid) else (mid, hi)
    return hi


@array_equality
@dataclass(frozen=True)
class ForceSolution:
    """A grasp-force optimization result.

    Attributes:
        x: (3n,) contact forces [N] in contact frames (NaN if the solve failed).
        tau: (q,) ``H @ x`` [N·m], the torques that produce x (no offsets).
        cost: the problem's objective evaluated at x.
        parts: dict "AO", "PO", "AI", "PI" → (3n,) orthogonal parts of x.
        success: the solver found a solution; status: Drake's SolutionResult
            and the solver's own status.
        solver, cone, problem: what was solved.
        iterations: the solver's iteration count (None for CSDP).
        solve_time: wall time of ``Solve`` [s]; solver_time: the solver's own [s].
        residual: ``max |G x + w_ext|``.
        cone_margin: min over contacts of ``mu_design n - |f_t|`` [N] (>= 0 inside).
    """

    x: np.ndarray
    tau: np.ndarray
    cost: float
    parts: dict
    success: bool
    status: str
    solver: str
    cone: str
    problem: int
    iterations: int | None
    solve_time: float = field(compare=False)  # wall clock: not part of ==
    solver_time: float | None = field(compare=False)
    residual: float
    cone_margin: float

    @property
    def passive_internal_norm(self) -> float:
        """||x_PI|| [N]."""
        return float(np.linalg.norm(self.parts["PI"])) if self.success else float("nan")

    @property
    def cone_ratio(self) -> np.ndarray:
        """|f_t| / f_n per contact; 0 at a contact carrying no force (norm within 1e-7 of the largest
        force entry, or of 1 N: the solver's tolerance, not a pulling force)."""
        x = np.asarray(self.x, dtype=float)
        scale = float(np.max(np.abs(x))) if x.size and np.all(np.isfinite(x)) else 1.0
        return friction_cone_ratio(x, floor=1e-7 * max(1.0, scale))


def optimize_forces(grasp: GraspModel, w_ext, problem: int = 6, weights=(1.0, 10.0), solver: str = "clarabel",
                    cone: str = "lorentz", min_normal_force: float = 0.0, mu_safety: float = 1.0, *,
                    solver_options: dict | None = None, subspaces: Subspaces | None = None) -> ForceSolution:
    """Solves the paper's Problem 4, 5 or 6 for one grasp and external wrench.

    Args:
        grasp: the grasp (G, H, mu, torque limits).
        w_ext: (6,) external wrench ``[torque; force]`` on the object about its
            origin, in W [N·m; N]; equilibrium is ``G x + w_ext = 0``.
        problem: 4: min ||tau||; 5: min W1 ||tau|| + W2 ||x_PI||; 6: min ||tau||
            with x_PI = 0 (for active-force-closure grasps).
        weights: (W1, W2) of Problem 5 (the paper uses (1, 10)).
        solver: "clarabel", "scs" or "csdp". cone: "lorentz" or "lmi".
        min_normal_force: lower bound on each normal force [N].
        mu_safety: the cones use ``mu / mu_safety``.
        solver_options: options for the solver (``SetOption`` names, e.g. Clarabel's ``tol_gap_abs``).
        subspaces: the grasp's :func:`~drake_grasp.subspaces.decompose` if already made.

    Returns:
        :class:`ForceSolution`. An infeasible or failed problem gives
        ``success=False`` and the solver's status; it does not raise. A solver's answer counts
        only if its residuals pass :func:`~drake_grasp.residuals.check_residuals`.

    Raises:
        GraspInputError: a bad grasp (or one with no actuators), w_ext, problem, weights, solver, cone,
            min_normal_force, mu_safety or solver_options that are not a mapping. Options the solver itself rejects
            (an unknown name) give ``success=False`` with a status naming them (the controller
            refuses them at construction); a reduced-accuracy answer (SCS stopped by ``max_iters``)
            counts only with a small duality gap (:data:`~drake_grasp.solvers.INACCURATE_GAP_RTOL`).
    """
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    sub = checked_subspaces(grasp, subspaces)
    w = grasp.check_wrench(w_ext)
    fp = _force_program(grasp, sub, w, problem, weights, solver, cone, min_normal_force, mu_safety, solver_options)
    x, success, info, wall = fp.solve()
    return _solution(fp, grasp, sub, w, x, success, info, wall)


def _force_program(grasp, sub, w, problem, weights, solver, cone, min_normal_force, mu_safety, solver_options,
                   tau_offset=None) -> ForceProgram:
    """A ForceProgram of ``problem`` with the grasp's coefficients set (the torque rows on H x + tau_offset)."""
    if grasp.num_actuators < 1:
        raise GraspInputError("grasp has no actuators (H has 0 rows): the force problems need active forces; "
                              "every force is passive (see force_closure)")
    fp = ForceProgram(grasp.num_contacts, grasp.num_actuators, problem=problem, weights=weights, solver=solver,
                      solver_options=solver_options, cone=cone, mu=grasp.mu, mu_safety=mu_safety,
                      min_normal_force=min_normal_force, torque_limits=grasp.has_torque_limits,
                      num_passive_internal=sub.V_PI.shape[1])
    fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max, tau_offset)
    return fp


def squeeze_limit(grasp: GraspModel, w_ext, problem: int = 6, *, mu_safety: float = 1.0, tau_offset=None,
                  weights=(1.0, 10.0), solver: str = "clarabel", rtol: float = 1e-3, max_solves: int = 60,
                  subspaces: Subspaces | None = None) -> float:
    """The largest squeeze: the largest ``min_normal_force`` [N] at which Problem ``problem`` (4,
    5 or 6, as :func:`optimize_forces`) is still feasible for ``w_ext``.

    A larger lower bound on every normal force keeps contacts pressed against pushes the
    controller does not know of (a contact opens once the object moves away from it by more
    than the contact's compression); the torque limits bound it: every actuator's torque
    ``H x + tau_offset`` must stay within ``[tau_min, tau_max]`` (the grasp's) while every
    normal force grows. The controller's ``min_normal_force="auto"`` uses a fraction of this
    limit at its nominal grasp.

    Args:
        grasp: the grasp (G, H, mu, torque limits).
        w_ext: (6,) external wrench ``[torque; force]`` on the object about its origin, in W
            [N·m; N] (e.g. its weight).
        problem: 4, 5 or 6. mu_safety: the cones use ``mu / mu_safety``.
        tau_offset: (q,) torque the actuators carry besides ``H x`` (e.g. the gravity
            compensation) [N·m]; default zero.
        rtol: relative tolerance of the bisection; max_solves: bound on the feasibility solves
            (doubling, then bisection; the search is cut short there and its lower end returned).

    Returns:
        The limit [N] (to within ``rtol``); ``inf`` when nothing bounds it (feasible at every
        doubling up to 2^20 N ~ 1e6 N, beyond any physical squeeze); ``-inf`` when the problem
        is infeasible even with no squeeze (``min_normal_force = 0``); ``nan`` when that first solve
        fails otherwise (e.g. a NumericalError: nothing is known).

    Raises:
        GraspInputError: a bad problem, mu_safety, rtol, max_solves or tau_offset shape.
    """
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    if problem not in (4, 5, 6):
        raise GraspInputError(f"problem must be 4, 5 or 6; got {problem!r}")
    rtol = check_positive("rtol", rtol)
    if isinstance(max_solves, bool) or not isinstance(max_solves, (int, np.integer)) or max_solves < 2:
        raise GraspInputError(f"max_solves must be an integer >= 2; got {max_solves!r}")
    if tau_offset is not None:
        tau_offset = float_array("tau_offset", tau_offset)
        if tau_offset.shape != (grasp.num_actuators,) or not np.isfinite(tau_offset).all():
            raise GraspInputError(f"tau_offset must be a finite ({grasp.num_actuators},) vector [N·m]; "
                                  f"got shape {tau_offset.shape}")
    sub = checked_subspaces(grasp, subspaces)
    w = grasp.check_wrench(w_ext)
    solves = 0

    def feasible(f, status=None):
        nonlocal solves
        solves += 1
        fp = _force_program(grasp, sub, w, problem, weights, solver, "lorentz", f, mu_safety, None, tau_offset)
        _, success, info, *_ = fp.solve(details=False)
        if status is not None:
            status.append(info.status)
        return success

    first = []
    if not feasible(0.0, first):  # infeasible, or a failed solve (NumericalError at tau_offset = 1e300): not known
        return -float("inf") if is_infeasible(first[0]) else float("nan")
    lo, hi = 0.0, 1.0
    while feasible(hi):  # doubling to a bracket
        lo, hi = hi, 2.0 * hi
        if hi > 2.0 ** 20 or solves >= max_solves:
            return float("inf") if hi > 2.0 ** 20 else lo
    while hi - lo > rtol * hi and solves < max_solves:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo


def _solution(fp: ForceProgram, grasp, sub: Subspaces, w, x, success, info, wall) -> ForceSolution:
    status = info.status
    if success:
        problem, residual, cone_margin = check_residuals(grasp, w, x, fp.mu_design, fp.min_normal_force)
        if problem is not None:
            success = False
            status = f"{status}; {problem}"
    if success:
        parts = sub.split(x)
        cost = fp.cost_at(x)
    else:
        nan = np.full(grasp.num_forces, np.nan)
        parts = {k: nan for k in ("AO", "PO", "AI", "PI")}
        cone_margin = residual = cost = float("nan")
    return ForceSolution(x=x, tau=grasp.H @ x, cost=cost, parts=parts, success=success, status=status,
                         solver=fp.solver_name, cone=fp.cone, problem=fp.problem, iterations=info.iterations,
                         solve_time=wall, solver_time=info.solver_time, residual=residual, cone_margin=cone_margin)
