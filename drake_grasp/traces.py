"""Iteration traces of Problems 4, 5, 6 (the paper's Figs. 5-7) and the paper's reduced Problem 6 over z_AI.

Drake hands back only the final
iterate of a solve, so a trace is obtained by re-solving the SAME
MathematicalProgram from scratch with Clarabel's iteration cap
``max_iter = k`` for k = 0, 1, ..., K (K = the iterations of the uncapped
solve). Clarabel is deterministic, so the k-th capped solve stops at the k-th
iterate of the full run; at the cap Drake reports ``kIterationLimit`` and
``result.GetSolution`` still returns that iterate (checked: the capped solve
with k = K reproduces the full solve's x, recorded as ``replay_error``).
Interior-point iterates are not feasible before convergence: they satisfy
``G x = -w`` (to round-off, in this formulation) but may lie outside friction
cones, so each trace records the cone and torque-limit violation per iterate
and :mod:`drake_grasp.figures` marks infeasible iterates with hollow markers.

:func:`solve_problem6_reduced` is Problem 6 as the paper writes it, over
z_AI instead of over x with ``V_PI^T x = 0`` (the paper's Remark 1); its
trace is problem "6z". :meth:`IterationTrace.to_dict` makes its arrays JSON-friendly with
:func:`drake_grasp.export.to_jsonable`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.analysis import ForceSolution, optimize_forces
from drake_grasp.export import to_jsonable
from drake_grasp.grasp import GraspModel, friction_cone_ratio
from drake_grasp.programs import ForceProgram, ReducedForceProgram
from drake_grasp.solvers import make_solver, solve_info
from drake_grasp.subspaces import Subspaces, decompose

__all__ = [
    "TRACE_METHOD",
    "IterationTrace",
    "iteration_trace",
    "solve_problem6_reduced",
]

TRACE_METHOD = (
    "Clarabel re-solved from scratch with max_iter = k (k = 0..K) on the same MathematicalProgram; "
    "Drake returns the capped iterate (kIterationLimit)."
)


@array_equality
@dataclass(frozen=True)
class IterationTrace:
    """The iterates of one Clarabel solve of Problem 4, 5 or 6 (see the module docstring for how).

    Attributes (arrays indexed by iteration k = 0..K; k = 0 is Clarabel's initial point):
        problem: 4, 5, 6, or "6z" (Problem 6 written over z_AI, :func:`solve_problem6_reduced`).
        iterations: (K+1,) k.
        cost: the problem's objective evaluated at the iterate x_k (||tau||, or
            W1||tau|| + W2||x_PI||) [N·m, mixed units for Problem 5].
        solver_objective: the objective Drake reports for the capped solve (the
            epigraph slacks, c^T of the conic program); equals ``cost`` at convergence.
        passive_internal_norm: ||x_PI|| of x_k [N].
        torque_norm: ||H x_k|| [N·m].
        cone_violation: max over contacts of ``|f_t| - mu f_n`` [N]; > 0 means outside a cone.
        torque_violation: max amount by which ``H x_k`` exceeds the torque limits [N·m] (<= 0 inside).
        equilibrium_residual: ``max |G x_k + w_ext|`` [N, N·m].
        statuses: Drake SolutionResult names per k.
        converged_iterations: K, the iterations of the uncapped solve.
        final: the uncapped solve as a :class:`ForceSolution` (None for "6z").
        final_cost: the uncapped solve's objective.
        replay_error: ``max |x_K(capped) - x(uncapped)|`` [N]; ~0 confirms the replay.
        method: how the iterates were obtained (for captions).
    """

    problem: object
    iterations: np.ndarray
    cost: np.ndarray
    solver_objective: np.ndarray
    passive_internal_norm: np.ndarray
    torque_norm: np.ndarray
    cone_violation: np.ndarray
    torque_violation: np.ndarray
    equilibrium_residual: np.ndarray
    statuses: tuple
    converged_iterations: int
    final: ForceSolution | None
    final_cost: float
    replay_error: float
    method: str = TRACE_METHOD

    def feasible(self, tol: float = 1e-6) -> np.ndarray:
        """(K+1,) bool: iterate inside every friction cone and torque limit to ``tol``."""
        return (self.cone_violation <= tol) & (self.torque_violation <= tol)

    def to_dict(self) -> dict:
        """JSON-friendly view (arrays as lists)."""
        return to_jsonable({
            "problem": str(self.problem),
            "iterations": self.iterations,
            "cost": self.cost,
            "solver_objective": self.solver_objective,
            "passive_internal_norm": self.passive_internal_norm,
            "torque_norm": self.torque_norm,
            "cone_violation": self.cone_violation,
            "torque_violation": self.torque_violation,
            "equilibrium_residual": self.equilibrium_residual,
            "feasible": self.feasible(),
            "statuses": list(self.statuses),
            "converged_iterations": self.converged_iterations,
            "final_cost": self.final_cost,
            "replay_error": self.replay_error,
            "method": self.method,
        })


def _violations(grasp: GraspModel, x: np.ndarray):
    xt = x.reshape(-1, 3)
    cone = float(np.max(np.linalg.norm(xt[:, :2], axis=1) - grasp.mu * xt[:, 2]))
    tau = grasp.H @ x
    over = np.concatenate([tau - grasp.tau_max, grasp.tau_min - tau]) if tau.size else np.zeros(1)
    over = over[np.isfinite(over)]
    return cone, float(np.max(over)) if over.size else -np.inf


def _capped_solves(prog, x_of, grasp, w, sub, cost_of, K, solver_options):
    """Solves ``prog`` with max_iter = 0..K; x_of(result) → x (3n,)."""
    rows = []
    for k in range(K + 1):
        options = dict(solver_options or {})
        options["max_iter"] = k
        solver, opts = make_solver("clarabel", options)
        result = solver.Solve(prog, None, opts)
        x = x_of(result)
        cone, torque = _violations(grasp, x)
        rows.append((
            k,
            cost_of(x),
            float(result.get_optimal_cost()),
            float(np.linalg.norm(sub.V_PI.T @ x)) if sub.V_PI.size else 0.0,
            float(np.linalg.norm(grasp.H @ x)),
            cone,
            torque,
            float(np.max(np.abs(grasp.G @ x + w))),
            result.get_solution_result().name,
            x,
        ))
    return rows


def iteration_trace(grasp: GraspModel, w_ext, problem=4, *, weights=(1.0, 10.0), cone: str = "lorentz",
                    solver_options: dict | None = None, subspaces: Subspaces | None = None,
                    max_iterations: int | None = None) -> IterationTrace:
    """The iterates of Clarabel on Problem 4, 5, 6 (over x) or "6z" (Problem 6 over z_AI).

    Args:
        grasp, w_ext: the grasp and the external wrench ``[torque; force]`` on the object.
        problem: 4, 5, 6 or "6z".
        weights: (W1, W2) for Problem 5.
        cone: "lorentz" or "lmi".
        solver_options: extra Clarabel options (``max_iter`` is set here).
        max_iterations: cap on K (defaults to the uncapped solve's count).

    Returns:
        :class:`IterationTrace`.

    Raises:
        SolverUnavailableError: Clarabel is not in this pydrake build.
        ValueError: bad ``problem``.
    """
    w = grasp.check_wrench(w_ext)
    sub = subspaces if subspaces is not None else decompose(grasp)
    if problem == "6z":
        return _reduced_trace(grasp, w, sub, solver_options, max_iterations)
    if problem not in (4, 5, 6):
        raise ValueError(f"problem must be 4, 5, 6 or '6z'; got {problem!r}")
    final = optimize_forces(grasp, w, problem=problem, weights=weights, solver="clarabel", cone=cone,
                            solver_options=solver_options, subspaces=sub)
    if not final.success or final.iterations is None:
        raise ValueError(f"Problem {problem} did not solve ({final.status}); no trace to record")
    fp = ForceProgram(grasp.num_contacts, grasp.num_actuators, problem=problem, weights=weights, solver="clarabel",
                      solver_options=solver_options, cone=cone, mu=grasp.mu,
                      torque_limits=grasp.has_torque_limits, num_passive_internal=sub.V_PI.shape[1])
    fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    K = final.iterations if max_iterations is None else min(final.iterations, int(max_iterations))
    rows = _capped_solves(fp.prog, lambda r: r.GetSolution(fp.x), grasp, w, sub, fp.cost_at, K, solver_options)
    replay = float(np.max(np.abs(rows[-1][-1] - final.x))) if K == final.iterations else float("nan")
    return _trace_from_rows(problem, rows, final.iterations, final, final.cost, replay)


def _trace_from_rows(problem, rows, K, final, final_cost, replay) -> IterationTrace:
    cols = list(zip(*rows, strict=True))
    return IterationTrace(
        problem=problem,
        iterations=np.array(cols[0], dtype=int),
        cost=np.array(cols[1]),
        solver_objective=np.array(cols[2]),
        passive_internal_norm=np.array(cols[3]),
        torque_norm=np.array(cols[4]),
        cone_violation=np.array(cols[5]),
        torque_violation=np.array(cols[6]),
        equilibrium_residual=np.array(cols[7]),
        statuses=tuple(cols[8]),
        converged_iterations=int(K),
        final=final,
        final_cost=float(final_cost),
        replay_error=replay,
    )


def _reduced_program(grasp: GraspModel, w: np.ndarray, sub: Subspaces) -> ReducedForceProgram:
    """Problem 6 as the paper writes it: variables z_AI (l = dim U_AI), x = x0 + V_AI z."""
    fp = ReducedForceProgram(grasp.num_contacts, grasp.num_actuators, mu=grasp.mu,
                             torque_limits=grasp.has_torque_limits, num_passive_internal=sub.V_PI.shape[1],
                             num_active_internal=sub.V_AI.shape[1])
    fp.update_reduced(grasp.H, sub.V_AI, grasp.object_force(w), grasp.tau_min, grasp.tau_max)
    return fp


def solve_problem6_reduced(grasp: GraspModel, w_ext, *, subspaces: Subspaces | None = None,
                           solver: str = "clarabel", solver_options: dict | None = None) -> dict:
    """Problem 6 over z_AI ∈ R^l (the paper's reduced form) instead of over x with ``V_PI^T x = 0``.

    Same optimum as ``optimize_forces(problem=6)``; fewer variables (8 vs 27+1
    on the paper's example), which is the paper's Remark 1.

    Returns:
        dict: success, status, cost, x, tau, iterations, solve_time [s], num_variables, passive_internal_norm.
    """
    w = grasp.check_wrench(w_ext)
    sub = subspaces if subspaces is not None else decompose(grasp)
    fp = _reduced_program(grasp, w, sub)
    s, opts = make_solver(solver, solver_options)
    t0 = time.perf_counter()
    result = s.Solve(fp.prog, None, opts)
    wall = time.perf_counter() - t0
    info = solve_info(solver, result)
    x = fp.invert(result.GetSolution(fp.z)) if info.success else np.full(grasp.num_forces, np.nan)
    tau = grasp.H @ x
    return {
        "success": info.success,
        "status": info.status,
        "cost": float(np.linalg.norm(tau)) if info.success else float("nan"),
        "x": x,
        "tau": tau,
        "tau_norm": float(np.linalg.norm(tau)) if info.success else float("nan"),
        "tau_max_abs": float(np.max(np.abs(tau))) if info.success and tau.size else float("nan"),
        "max_cone_ratio": float(np.max(friction_cone_ratio(x))) if info.success else float("nan"),
        "iterations": info.iterations,
        "solve_time": wall,
        "num_variables": fp.prog.num_vars(),
        "passive_internal_norm": float(np.linalg.norm(sub.V_PI.T @ x)) if info.success else float("nan"),
    }


def _reduced_trace(grasp, w, sub, solver_options, max_iterations) -> IterationTrace:
    final = solve_problem6_reduced(grasp, w, subspaces=sub, solver_options=solver_options)
    if not final["success"]:
        raise ValueError(f"Problem 6 (over z_AI) did not solve ({final['status']}); no trace to record")
    fp = _reduced_program(grasp, w, sub)
    K = final["iterations"] if max_iterations is None else min(final["iterations"], int(max_iterations))
    rows = _capped_solves(fp.prog, lambda r: fp.invert(r.GetSolution(fp.z)), grasp, w, sub,
                          lambda x: float(np.linalg.norm(grasp.H @ x)), K, solver_options)
    replay = float(np.max(np.abs(rows[-1][-1] - final["x"]))) if K == final["iterations"] else float("nan")
    return _trace_from_rows("6z", rows, final["iterations"], None, final["cost"], replay)
