"""The analysis report: the paper's Section VI end to end, iteration traces, figures, solver comparison.

Everything here sits on top of the analysis core (:mod:`drake_grasp.problems`,
:mod:`drake_grasp.subspaces`) and returns plain dicts of floats, ints, strings
and lists, so a report serializes straight to JSON (``report.json`` of
``drake-grasp demo``).

Iteration traces (the paper's Figs. 5-7). Drake hands back only the final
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
and the figures mark infeasible iterates with hollow markers.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_grasp.errors import SolverUnavailableError
from drake_grasp.grasp import GraspModel, friction_cone_ratio
from drake_grasp.problems import (
    ForceProgram,
    ForceSolution,
    active_feasibility,
    active_force_closure,
    force_closure,
    mu_threshold,
    optimize_forces,
)
from drake_grasp.solvers import SOLVERS, available_solvers, make_solver, solve_info
from drake_grasp.subspaces import Subspaces, decompose

__all__ = [
    "PAPER_VALUES",
    "IterationTrace",
    "analyze_grasp",
    "format_analysis",
    "format_report",
    "format_simulation_summary",
    "format_solver_comparison",
    "iteration_trace",
    "paper_report",
    "plot_contact_forces",
    "plot_cost_traces",
    "plot_passive_traces",
    "plot_principal_angles",
    "plot_problem6_trace",
    "plot_simulation",
    "save_figures",
    "save_report_json",
    "solve_problem6_reduced",
    "solution_summary",
    "solver_comparison",
    "simulation_extras",
]

#: What the paper's Section VI states, for the side-by-side table.
PAPER_VALUES = {
    "G_shape": [6, 27],
    "H_shape": [8, 27],
    "dims": {"AO": None, "PO": None, "AI": 8, "PI": 13},
    "active_force_closure": True,
    "mu": None,  # the paper states no friction coefficient
    "iterations": {"4": 5, "5": 9, "6": 4},
    "weights": [1.0, 10.0],
}

TRACE_METHOD = (
    "Clarabel re-solved from scratch with max_iter = k (k = 0..K) on the same MathematicalProgram; "
    "Drake returns the capped iterate (kIterationLimit)."
)
FEASIBILITY_NOTE = "hollow markers: iterate outside a friction cone or torque limit (interior-point iterates are " \
    "infeasible until convergence)"


def _to_jsonable(value):
    """Numpy scalars/arrays, tuples and non-finite floats → JSON-friendly Python values."""
    if isinstance(value, dict):
        return {str(k): _to_jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_to_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _to_jsonable(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if math.isnan(v):
            return None
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return v
    return value


_ZERO_ANGLE_DEG = 1e-3


def _noop(_msg: str) -> None:
    pass


# ---------------------------------------------------------------------------------------------------------------------
# iteration traces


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
        return _to_jsonable({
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


def _reduced_program(grasp: GraspModel, w: np.ndarray, sub: Subspaces):
    """Problem 6 as the paper writes it: variables z_AI (l = dim U_AI), x = x0 + V_AI z."""
    x0 = -np.linalg.pinv(grasp.G) @ w
    V = sub.V_AI
    n, q, dim_ai = grasp.num_contacts, grasp.num_actuators, V.shape[1]
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(dim_ai, "z_AI")
    s = prog.NewContinuousVariables(1, "s_tau")
    prog.AddLinearCost([1.0], 0.0, s)
    A = np.zeros((1 + q, 1 + dim_ai))
    A[0, 0] = 1.0
    A[1:, 1:] = grasp.H @ V
    b = np.concatenate([[0.0], grasp.H @ x0])
    prog.AddLorentzConeConstraint(A, b, np.concatenate([s, z])).evaluator().set_description("||H x|| <= s_tau")
    for i in range(n):
        M = np.array([[0.0, 0.0, grasp.mu[i]], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        c = prog.AddLorentzConeConstraint(M @ V[3 * i : 3 * i + 3], M @ x0[3 * i : 3 * i + 3], z)
        c.evaluator().set_description(f"friction cone {i}")
    if grasp.has_torque_limits and q:
        HV = grasp.H @ V
        prog.AddLinearConstraint(HV, grasp.tau_min - grasp.H @ x0, grasp.tau_max - grasp.H @ x0,
                                 z).evaluator().set_description("joint torque limits")
    return prog, z, x0, V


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
    prog, z, x0, V = _reduced_program(grasp, w, sub)
    s, opts = make_solver(solver, solver_options)
    t0 = time.perf_counter()
    result = s.Solve(prog, None, opts)
    wall = time.perf_counter() - t0
    info = solve_info(solver, result)
    x = x0 + V @ result.GetSolution(z) if info.success else np.full(grasp.num_forces, np.nan)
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
        "num_variables": prog.num_vars(),
        "passive_internal_norm": float(np.linalg.norm(sub.V_PI.T @ x)) if info.success else float("nan"),
    }


def _reduced_trace(grasp, w, sub, solver_options, max_iterations) -> IterationTrace:
    final = solve_problem6_reduced(grasp, w, subspaces=sub, solver_options=solver_options)
    if not final["success"]:
        raise ValueError(f"Problem 6 (over z_AI) did not solve ({final['status']}); no trace to record")
    prog, z, x0, V = _reduced_program(grasp, w, sub)
    K = final["iterations"] if max_iterations is None else min(final["iterations"], int(max_iterations))
    rows = _capped_solves(prog, lambda r: x0 + V @ r.GetSolution(z), grasp, w, sub,
                          lambda x: float(np.linalg.norm(grasp.H @ x)), K, solver_options)
    replay = float(np.max(np.abs(rows[-1][-1] - final["x"]))) if K == final["iterations"] else float("nan")
    return _trace_from_rows("6z", rows, final["iterations"], None, final["cost"], replay)


# ---------------------------------------------------------------------------------------------------------------------
# summaries


def solution_summary(sol: ForceSolution, sub: Subspaces | None = None) -> dict:
    """The numbers the report shows for one Problem 4/5/6 solution (JSON-friendly)."""
    out = {
        "problem": sol.problem,
        "solver": sol.solver,
        "cone": sol.cone,
        "success": sol.success,
        "status": sol.status,
        "cost": sol.cost,
        "tau": sol.tau,
        "tau_norm": float(np.linalg.norm(sol.tau)) if sol.success else float("nan"),
        "tau_max_abs": float(np.max(np.abs(sol.tau))) if sol.success and sol.tau.size else float("nan"),
        "passive_internal_norm": sol.passive_internal_norm,
        "part_norms": {k: float(np.linalg.norm(v)) for k, v in sol.parts.items()},
        "normal_forces": sol.x[2::3],
        "max_cone_ratio": float(np.max(sol.cone_ratio)) if sol.success else float("nan"),
        "iterations": sol.iterations,
        "solve_time": sol.solve_time,
        "residual": sol.residual,
        "x": sol.x,
    }
    return _to_jsonable(out)


def _subspace_section(grasp: GraspModel, sub: Subspaces) -> dict:
    ang = np.degrees(sub.principal_angles)
    # arccos near 1 loses half the digits: angles of ~1e-6 deg are round-off zeros
    zero = int(np.sum(ang < _ZERO_ANGLE_DEG))
    right = int(np.sum(ang > 90 - _ZERO_ANGLE_DEG))
    inner = ang[(ang >= _ZERO_ANGLE_DEG) & (ang <= 90 - _ZERO_ANGLE_DEG)]
    return _to_jsonable({
        "G_shape": list(grasp.G.shape),
        "H_shape": list(grasp.H.shape),
        "rank_G": sub.rank_G,
        "rank_H": sub.rank_H,
        "dim_ker_G": sub.V_G.shape[1],
        "dim_ker_H": sub.V_H.shape[1],
        "dims": sub.dims,
        "strict_dims": sub.strict_dims,
        "strict_sum": int(sum(sub.strict_dims.values())),
        "commuting": sub.commuting,
        "principal_angles_deg": ang,
        "principal_angles_summary": {
            "count": int(ang.size),
            "zero": zero,
            "ninety": right,
            "between_min": float(inner.min()) if inner.size else float("nan"),
            "between_max": float(inner.max()) if inner.size else float("nan"),
        },
    })


def _closure_section(grasp, w, sub, progress, thresholds=True, threshold_tol=1e-4) -> dict:
    fc = force_closure(grasp, subspaces=sub)
    afc = active_force_closure(grasp, subspaces=sub)
    feas = active_feasibility(grasp, w, subspaces=sub)
    out = {
        "mu": grasp.mu,
        "force_closure": {"closed": fc.closed, "margin": fc.margin, "status": fc.status, "solver": fc.solver},
        "active_force_closure": {"closed": afc.closed, "margin": afc.margin, "status": afc.status,
                                 "solver": afc.solver},
        "active_feasibility": {"feasible": feas.feasible, "margin": feas.margin, "status": feas.status,
                               "solver": feas.solver},
    }
    if thresholds:
        progress("bisecting the friction thresholds (closure, active closure, Problem 2)")
        out["mu_threshold"] = {
            "closure": mu_threshold(grasp, "closure", tol=threshold_tol),
            "active_closure": mu_threshold(grasp, "active_closure", tol=threshold_tol),
            "active_feasibility": mu_threshold(grasp, "active_feasibility", w, tol=threshold_tol),
        }
    return _to_jsonable(out)


def _problems_section(grasp, w, sub, weights) -> tuple[dict, dict]:
    sols = {p: optimize_forces(grasp, w, problem=p, weights=weights, subspaces=sub) for p in (4, 5, 6)}
    out = {str(p): solution_summary(s, sub) for p, s in sols.items()}
    red = solve_problem6_reduced(grasp, w, subspaces=sub)
    out["6z"] = _to_jsonable({k: v for k, v in red.items()})
    if sols[5].success and sols[6].success:
        no_pi5 = sols[5].x - sols[5].parts["PI"]
        out["comparison"] = _to_jsonable({
            "p5_minus_p6_x_max_abs": float(np.max(np.abs(sols[5].x - sols[6].x))),
            "p5_without_PI_minus_p6_max_abs": float(np.max(np.abs(no_pi5 - sols[6].x))),
            "p6_minus_p6z_cost": float(sols[6].cost - red["cost"]) if red["success"] else float("nan"),
        })
    return out, sols


# ---------------------------------------------------------------------------------------------------------------------
# the paper's example


def paper_report(mu: float = 1.0, *, quick: bool = False, simulate: bool = True, sim_duration: float | None = None,
                 weights=(1.0, 10.0), progress=None) -> dict:
    """The paper's Section VI example end to end, as a JSON-friendly dict.

    Args:
        mu: friction coefficient (the paper states none).
        quick: coarser thresholds (tol 1e-3), a 0.5 s simulation.
        simulate: run the closed-loop simulation (needs :mod:`drake_grasp.simulation`).
        sim_duration: simulation length [s]; default 2.0 (0.5 if quick).
        progress: callable(str) for progress lines (e.g. printing to stderr).

    Returns:
        dict with keys "meta", "subspaces", "closure", "problems", "traces", "simulation", "paper";
        the :class:`IterationTrace` objects and the ForceSolutions are in the private key "_objects"
        (dropped by :func:`save_report_json`).
    """
    from drake_grasp.example import paper_example

    progress = progress or _noop
    t_start = time.perf_counter()
    grasp, w = paper_example(mu)
    sub = decompose(grasp)
    progress("subspaces and principal angles")
    report = {
        "meta": _to_jsonable({"example": "paper Section VI (4 fingers x 2 links + palm, 9 contacts)", "mu": mu,
                              "weights": list(weights), "w_ext": w, "quick": quick,
                              "conventions": "x_i = (t1, t2, n), n into the object; wrench [torque; force] in W "
                                             "about the object origin; G x + w_ext = 0; tau = H x"}),
        "paper": PAPER_VALUES,
        "subspaces": _subspace_section(grasp, sub),
    }
    progress("force closure, active force closure, active feasibility")
    report["closure"] = _closure_section(grasp, w, sub, progress, threshold_tol=1e-3 if quick else 1e-4)
    progress("Problems 4, 5, 6 (and 6 over z_AI)")
    report["problems"], sols = _problems_section(grasp, w, sub, weights)
    progress("iteration traces (re-solving with max_iter = 0..K)")
    traces = {}
    for p in (4, 5, 6, "6z"):
        try:
            traces[str(p)] = iteration_trace(grasp, w, p, weights=weights, subspaces=sub)
        except (ValueError, SolverUnavailableError) as exc:
            progress(f"  trace of Problem {p} unavailable: {exc}")
    report["traces"] = {k: t.to_dict() for k, t in traces.items()}
    report["simulation"] = _simulation_section(simulate, quick, sim_duration, progress)
    report["meta"]["elapsed_s"] = time.perf_counter() - t_start
    report["_objects"] = {"grasp": grasp, "w_ext": w, "subspaces": sub, "solutions": sols, "traces": traces,
                          "sim_log": report["simulation"].pop("_log", None)}
    return report


def _simulation_section(simulate: bool, quick: bool, duration: float | None, progress) -> dict:
    if not simulate:
        return {"available": False, "reason": "not requested"}
    try:
        from drake_grasp.simulation import simulate as run_simulation
    except ImportError as exc:
        return {"available": False, "reason": f"drake_grasp.simulation unavailable ({exc})"}
    duration = duration if duration is not None else (0.5 if quick else 2.0)
    progress(f"closed-loop simulation of the paper hand ({duration:g} s)")
    t0 = time.perf_counter()
    log = run_simulation(scene="paper_hand", duration=duration)
    out = {"available": True, "scene": "paper_hand", "duration_s": duration,
           "wall_time_s": time.perf_counter() - t0, "summary": _to_jsonable(log.summary())}
    try:
        out["extras"] = simulation_extras(log)
    except (AttributeError, KeyError, ValueError):
        pass
    out["_log"] = log
    return out


def save_report_json(report: dict, path) -> None:
    """Writes the report (without its private "_objects") as JSON."""
    import json
    from pathlib import Path

    public = {k: v for k, v in report.items() if not k.startswith("_")}
    Path(path).write_text(json.dumps(_to_jsonable(public), indent=2) + "\n")


def _fmt(v, spec=".4g"):
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "yes" if v else "no"
    try:
        return format(v, spec)
    except (TypeError, ValueError):
        return str(v)


_SIM_KEYS = (
    ("max_drift_m", "max object drift [m]", ".3g"),
    ("min_contacts", "min contacts (pushing)", "d"),
    ("max_cone_ratio", "max |f_t|/f_n (simulated)", ".3f"),
    ("mu_design", "design mu (mu / safety)", ".3g"),
    ("max_abs_tau", "max |tau| [N*m]", ".3g"),
    ("tau_limit", "torque limit [N*m]", ".3g"),
    ("all_finite", "all finite", ""),
    ("solve_failures", "solve failures", "d"),
    ("fallback_steps", "fallback steps", "d"),
    ("problems_used", "problems used", ""),
    ("step_time_median_ms", "control step median [ms]", ".3g"),
    ("real_time_factor", "real-time factor", ".2f"),
    ("passive_internal_fraction", "share of (x_sim - x_opt) in U_PI", ".3f"),
)


def format_simulation_summary(summary: dict, extras: dict | None = None) -> list[str]:
    """Lines for the headline numbers of ``SimulationLog.summary()`` (unknown keys are skipped)."""
    lines = []
    for key, label, spec in _SIM_KEYS:
        if key in summary:
            v = summary[key]
            lines.append(f"  {label:<36} {_fmt(v, spec) if spec else _fmt(v) if isinstance(v, bool) else v}")
    rms = summary.get("diff_rms_norms")
    if isinstance(rms, dict):
        lines.append(f"  {'rms of x_sim - x_opt parts [N]':<36} "
                     + ", ".join(f"{k} {_fmt(v, '.3g')}" for k, v in rms.items()))
    if extras:
        lines.append(f"  {'min contacts after ' + format(extras['settle_time_s'], 'g') + ' s':<36} "
                     f"{extras['min_contacts_after_settle']}")
    return lines


def _threshold(v) -> str:
    if v is None or v == "inf":
        return "none found up to mu = 10"
    return "any mu > 0" if v <= 1.001e-3 else f"{v:.3f}"


def format_report(report: dict) -> str:
    """The terminal rendering of :func:`paper_report`."""
    lines = []
    meta, sub, clo, pro = report["meta"], report["subspaces"], report["closure"], report["problems"]
    paper = report["paper"]
    lines.append("drake_grasp: the paper's Section VI example")
    lines.append(f"  {meta['example']}; mu = {meta['mu']:g}; W1, W2 = {meta['weights'][0]:g}, {meta['weights'][1]:g};"
                 f" w_ext = weight {-meta['w_ext'][5]:.4g} N (-z)")
    lines.append(f"  conventions: {meta['conventions']}")
    lines.append("")
    lines.append("Subspaces (R^27)                 paper     ours(spanning)  strict intersection")
    lines.append(f"  G                              {'6x27':<9} {sub['G_shape'][0]}x{sub['G_shape'][1]:<13}"
                 f" rank {sub['rank_G']}")
    lines.append(f"  H                              {'8x27':<9} {sub['H_shape'][0]}x{sub['H_shape'][1]:<13}"
                 f" rank {sub['rank_H']}")
    names = {"AO": "U_AO active object", "PO": "U_PO passive object", "AI": "U_AI active internal",
             "PI": "U_PI passive internal"}
    for k in ("AO", "AI", "PO", "PI"):
        pv = paper["dims"][k]
        pv = "-" if pv is None else f"27x{pv}"
        lines.append(f"  {names[k]:<30} {pv:<9} 27x{sub['dims'][k]:<13} {sub['strict_dims'][k]}")
    lines.append(f"  sum                            27        {sum(sub['dims'].values()):<16}"
                 f"{sub['strict_sum']}  (the paper's strict intersections do not span)")
    s = sub["principal_angles_summary"]
    lines.append(f"  principal angles Ker G vs Ker H: {s['count']} angles, {s['zero']} at 0 deg (= dim U_PI), "
                 f"{s['ninety']} at 90 deg, others in [{_fmt(s['between_min'], '.1f')}, "
                 f"{_fmt(s['between_max'], '.1f')}] deg -> projectors do not commute")
    lines.append("")
    lines.append("Closure (margin: largest t with P_i(x) >= t I at mean normal force 1 N)")
    lines.append(f"  force closure (Prop. 1)         {_fmt(clo['force_closure']['closed'])}"
                 f"   margin {_fmt(clo['force_closure']['margin'])}")
    lines.append(f"  active force closure (Prop. 2)  {_fmt(clo['active_force_closure']['closed'])}"
                 f"   margin {_fmt(clo['active_force_closure']['margin'])}   (paper: yes)")
    lines.append(f"  active feasibility (Problem 2)  {_fmt(clo['active_feasibility']['feasible'])}"
                 f"   margin {_fmt(clo['active_feasibility']['margin'])} N")
    if "mu_threshold" in clo:
        t = clo["mu_threshold"]
        lines.append(f"  mu thresholds (paper states no mu): closure {_threshold(t['closure'])}, "
                     f"active closure {_threshold(t['active_closure'])}, "
                     f"Problem 2 (weight, torque limits) {_threshold(t['active_feasibility'])}")
    lines.append("")
    lines.append("Grasp force optimization (Clarabel, Lorentz cones)")
    header = f"  {'':<26}{'Problem 4':>14}{'Problem 5':>14}{'Problem 6':>14}{'P6 over z_AI':>14}{'paper':>12}"
    lines.append(header)
    rows = [("cost", "cost", ".4g"), ("||tau|| [N*m]", "tau_norm", ".4g"), ("max |tau| [N*m]", "tau_max_abs", ".4g"),
            ("||x_PI|| [N]", "passive_internal_norm", ".3g"), ("max |f_t|/f_n", "max_cone_ratio", ".3f"),
            ("iterations", "iterations", "d"), ("solve time [ms]", "solve_time", ".2f")]
    paper_it = paper["iterations"]
    for label, key, spec in rows:
        vals = []
        for p in ("4", "5", "6", "6z"):
            v = pro[p].get(key)
            if key == "solve_time" and v is not None:
                v = 1e3 * v
            vals.append(_fmt(v, spec))
        extra = f"{paper_it['4']}/{paper_it['5']}/{paper_it['6']}" if key == "iterations" else ""
        lines.append(f"  {label:<26}" + "".join(f"{v:>14}" for v in vals) + f"{extra:>12}")
    for p in ("4", "5", "6"):
        lines.append(f"  tau P{p} [N*m]: " + " ".join(f"{t:+.3f}" for t in pro[p]["tau"]))
    if "comparison" in pro:
        c = pro["comparison"]
        lines.append(f"  P5 x - P6 x: max {_fmt(c['p5_minus_p6_x_max_abs'], '.2e')} N "
                     "(the paper: P6's optimum = the active part of P5's)")
    if report.get("traces"):
        lines.append("  iteration traces: " + TRACE_METHOD)
        for k, t in report["traces"].items():
            feas = t["feasible"]
            first = next((i for i, f in enumerate(feas) if f), None)
            lines.append(f"    Problem {k}: {t['converged_iterations']} iterations, first cone-feasible iterate "
                         f"k = {first}, replay error {_fmt(t['replay_error'], '.1e')} N")
    lines.append("")
    sim = report.get("simulation", {})
    lines.append("Closed-loop simulation")
    if not sim.get("available"):
        lines.append(f"  unavailable: {sim.get('reason')}")
    else:
        lines.append(f"  scene {sim['scene']}, {sim['duration_s']:g} s simulated in {sim['wall_time_s']:.1f} s wall")
        lines.extend(format_simulation_summary(sim["summary"], sim.get("extras")))
    if report.get("figures"):
        lines.append("")
        lines.append("Figures")
        for f in report["figures"]:
            lines.append(f"  {f}")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------------------
# figures


def _pyplot():
    # The backend is the caller's choice (the CLI picks Agg; a notebook keeps inline).
    import matplotlib.pyplot as plt

    return plt


def _trace_axes(ax, trace: IterationTrace, values, label, color, log=False):
    k = trace.iterations
    feas = trace.feasible()
    ax.plot(k, values, "-", color=color, lw=1.2, label=label)
    ax.plot(k[feas], values[feas], "o", color=color, ms=5)
    ax.plot(k[~feas], values[~feas], "o", mfc="white", mec=color, ms=5)
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("iteration k")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.grid(True, alpha=0.3)


def _caption(fig, extra=""):
    import textwrap

    width = int(fig.get_figwidth() * 19)  # characters per line at 7 pt
    text = "\n".join(textwrap.fill(t, width) for t in (TRACE_METHOD, FEASIBILITY_NOTE, extra) if t)
    fig.text(0.01, 0.01, text, fontsize=7, ha="left", va="bottom", color="0.25")
    return text.count("\n") + 1


def plot_cost_traces(traces: dict, path=None):
    """Fig. 5 of the paper: the cost per iteration of (a) Problem 4 and (b) Problem 5."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    for ax, key, tag, color in ((axes[0], "4", "(a) Problem 4: ||tau||", "C0"),
                                (axes[1], "5", "(b) Problem 5: W1||tau|| + W2||x_PI||", "C1")):
        t = traces.get(key)
        if t is None:
            ax.set_visible(False)
            continue
        positive = np.maximum(t.cost, 1e-16)
        _trace_axes(ax, t, positive if key == "4" else t.cost, "cost at x_k", color, log=(key == "4"))
        ax.axhline(max(t.final_cost, 1e-16) if key == "4" else t.final_cost, ls="--", color="0.5", lw=0.8,
                   label=f"optimum {t.final_cost:.4g}")
        ax.set_title(f"{tag}\nconverged after {t.converged_iterations} iterations (paper: "
                     f"{PAPER_VALUES['iterations'][key]})", fontsize=9)
        ax.set_ylabel("cost [N·m]" + (" (log)" if key == "4" else ""))
        ax.legend(fontsize=8)
    fig.suptitle("Cost index per iteration (paper Fig. 5)", fontsize=11)
    _caption(fig, "Problem 4's optimum is 0 (the palm carries the weight passively), hence the log axis.")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return _finish(fig, path)


def plot_passive_traces(traces: dict, path=None):
    """Fig. 6 of the paper: ||x_PI|| per iteration of (a) Problem 4 and (b) Problem 5."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4))
    for ax, key, tag, color in ((axes[0], "4", "(a) Problem 4", "C0"), (axes[1], "5", "(b) Problem 5", "C1")):
        t = traces.get(key)
        if t is None:
            ax.set_visible(False)
            continue
        log = key == "5"
        vals = np.maximum(t.passive_internal_norm, 1e-16) if log else t.passive_internal_norm
        _trace_axes(ax, t, vals, "||x_PI|| at x_k", color, log=log)
        ax.set_title(f"{tag}: final ||x_PI|| = {t.passive_internal_norm[-1]:.3g} N", fontsize=9)
        ax.set_ylabel("||x_PI|| [N]" + (" (log)" if log else ""))
        ax.legend(fontsize=8)
    fig.suptitle("Norm of the passive internal force per iteration (paper Fig. 6)", fontsize=11)
    _caption(fig, "Problem 4's optimum set is not unique: it keeps a large passive internal force; "
                  "Problem 5 drives it to ~0.")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    return _finish(fig, path)


def plot_problem6_trace(traces: dict, path=None):
    """Fig. 7 of the paper: the cost per iteration of Problem 6 (over x, and over z_AI as the paper writes it)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.6))
    for key, label, color in (("6", "Problem 6 over x (27 forces, V_PI^T x = 0)", "C2"),
                              ("6z", "Problem 6 over z_AI (8 variables, the paper's form)", "C3")):
        t = traces.get(key)
        if t is None:
            continue
        _trace_axes(ax, t, t.cost, f"{label}: {t.converged_iterations} it.", color)
    t5 = traces.get("5")
    if t5 is not None:
        ax.axhline(t5.final_cost, ls="--", color="0.5", lw=0.8, label=f"Problem 5 optimum {t5.final_cost:.4g}")
    ax.set_ylabel("||tau|| [N·m]")
    ax.set_title(f"Cost index of Problem 6 per iteration (paper Fig. 7; paper: {PAPER_VALUES['iterations']['6']} "
                 "iterations)", fontsize=10)
    ax.legend(fontsize=8)
    lines = _caption(fig, "Both forms have the same optimum; the reduced one needs fewer iterations (Remark 1).")
    fig.tight_layout(rect=(0, 0.035 * lines + 0.01, 1, 1))
    return _finish(fig, path)


def plot_contact_forces(grasp: GraspModel, solutions: dict, sub: Subspaces | None = None, path=None):
    """Per-contact normal force of Problems 4/5/6, split into active (AO+AI) and passive (PO+PI) parts."""
    plt = _pyplot()
    sub = sub if sub is not None else decompose(grasp)
    keys = [p for p in (4, 5, 6) if p in solutions and solutions[p].success]
    fig, axes = plt.subplots(len(keys), 1, figsize=(10, 2.5 * len(keys) + 0.8), sharex=True, squeeze=False)
    idx = np.arange(grasp.num_contacts)
    for ax, p in zip(axes[:, 0], keys, strict=True):
        parts = sub.split(solutions[p].x)
        active = (parts["AO"] + parts["AI"])[2::3]
        passive = (parts["PO"] + parts["PI"])[2::3]
        ax.bar(idx - 0.18, active, 0.36, color="C0", label="active part (AO + AI)")
        ax.bar(idx + 0.18, passive, 0.36, color="C3", label="passive part (PO + PI)")
        ax.plot(idx, solutions[p].x[2::3], "k_", ms=18, mew=2, label="total normal force")
        ax.axhline(0, color="0.3", lw=0.6)
        ax.set_ylabel("f_n [N]")
        ax.set_title(f"Problem {p}: ||tau|| = {np.linalg.norm(solutions[p].tau):.3g} N·m, "
                     f"||x_PI|| = {solutions[p].passive_internal_norm:.3g} N", fontsize=9)
        ax.grid(True, axis="y", alpha=0.3)
    axes[0, 0].legend(fontsize=8, ncol=3, loc="upper right")
    axes[-1, 0].set_xticks(idx)
    axes[-1, 0].set_xticklabels([n.replace("finger", "f").replace("_link", " l") for n in grasp.contact_names],
                                fontsize=8)
    fig.suptitle("Normal contact forces split into active and passive parts", fontsize=11)
    fig.tight_layout()
    return _finish(fig, path)


def plot_principal_angles(sub: Subspaces, path=None):
    """Principal angles between Ker G and Ker H (0 deg ⇔ a direction in U_PI)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.4))
    ang = np.degrees(sub.principal_angles)
    ax.bar(np.arange(ang.size), ang, color="C4")
    ax.set_xlabel("index")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("angle [deg]")
    ax.set_ylim(0, 95)
    ax.set_title(f"Principal angles between Ker G ({sub.V_G.shape[1]}-dim) and Ker H ({sub.V_H.shape[1]}-dim): "
                 f"{int(np.sum(ang < _ZERO_ANGLE_DEG))} at 0 deg = dim U_PI", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    return _finish(fig, path)


def _finish(fig, path):
    if path is None:
        return fig
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return str(path)


def save_figures(report: dict, out_dir) -> list[str]:
    """Writes the report's figures as PNG into ``out_dir``; returns the paths."""
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    obj = report["_objects"]
    traces, paths = obj["traces"], []
    if "4" in traces or "5" in traces:
        paths.append(plot_cost_traces(traces, out / "fig5_cost_problems_4_5.png"))
        paths.append(plot_passive_traces(traces, out / "fig6_passive_internal_force.png"))
    if "6" in traces or "6z" in traces:
        paths.append(plot_problem6_trace(traces, out / "fig7_cost_problem_6.png"))
    paths.append(plot_contact_forces(obj["grasp"], obj["solutions"], obj["subspaces"], out / "contact_forces.png"))
    paths.append(plot_principal_angles(obj["subspaces"], out / "principal_angles.png"))
    log = obj.get("sim_log")
    if log is not None:
        p = _plot_simulation(log, out / "simulation.png")
        if p:
            paths.append(p)
    return paths


def _plot_simulation(log, path):
    try:
        return plot_simulation(log, path)
    except (AttributeError, KeyError, ValueError, IndexError):  # a log without the expected fields
        return None


def plot_simulation(log, path=None, *, settle_time: float = 0.01):
    """The closed loop from a :class:`~drake_grasp.simulation.SimulationLog`.

    (a) simulated normal forces (solid) vs. the controller's optimum (dashed), (b) friction-cone
    ratios ``|f_t|/f_n`` of the simulated forces with mu and the design mu, (c) the norms of the
    AO/PO/AI/PI parts of ``x_sim - x_opt``: the U_PI part is force the hand did not command and
    cannot change (statically indeterminate, set by the contact compliance).
    """
    plt = _pyplot()
    t = np.asarray(log.times)
    n = len(log.contact_names)
    fn_sim = np.asarray(log.x_sim).reshape(len(t), n, 3)[:, :, 2]
    fn_opt = np.asarray(log.x_opt).reshape(len(t), n, 3)[:, :, 2]
    fig, axes = plt.subplots(3, 1, figsize=(10, 9), sharex=True)
    colors = plt.get_cmap("tab10")
    for i, name in enumerate(log.contact_names):
        axes[0].plot(t, fn_sim[:, i], "-", color=colors(i % 10), lw=1.0, label=name)
        axes[0].plot(t, fn_opt[:, i], "--", color=colors(i % 10), lw=0.8)
        axes[1].plot(t, np.where(fn_sim[:, i] > 1e-6, np.asarray(log.cone_ratio)[:, i], np.nan), color=colors(i % 10),
                     lw=1.0)
    axes[0].set_ylabel("f_n [N]")
    axes[0].set_title("(a) normal forces: simulated (solid) vs. the controller's optimum (dashed)", fontsize=9)
    axes[0].legend(fontsize=7, ncol=5, loc="upper right")
    mu, mu_d = float(np.min(log.mu)), float(np.min(log.mu_design))
    axes[1].axhline(mu, color="k", lw=0.8, label=f"mu = {mu:g}")
    axes[1].axhline(mu_d, color="0.5", ls="--", lw=0.8, label=f"design mu = {mu_d:.3g}")
    axes[1].set_ylabel("|f_t| / f_n")
    axes[1].set_title("(b) friction-cone ratio of the simulated contact forces", fontsize=9)
    axes[1].legend(fontsize=7)
    for key, color in zip(("AO", "PO", "AI", "PI"), ("C0", "C1", "C2", "C3"), strict=True):
        axes[2].plot(t, log.diff_norms[key], color=color, lw=1.0, label=f"||(x_sim - x_opt)_{key}||")
    axes[2].set_ylabel("[N]")
    axes[2].set_xlabel("time [s]")
    axes[2].set_title("(c) where the real forces differ from the optimum: the U_PI part is passive "
                      "(uncommanded, statically indeterminate)", fontsize=9)
    axes[2].legend(fontsize=7, ncol=4)
    after = t >= settle_time  # the contact-onset transient of the first steps would dwarf the rest
    if after.any() and after.sum() < len(t):
        top_a = np.nanmax(np.concatenate([fn_sim[after].ravel(), fn_opt[after].ravel()]))
        top_c = np.nanmax(np.column_stack([log.diff_norms[k][after] for k in ("AO", "PO", "AI", "PI")]))
        if np.isfinite(top_a) and top_a > 0:
            axes[0].set_ylim(min(0.0, np.nanmin(fn_sim[after])), 1.15 * top_a)
        if np.isfinite(top_c) and top_c > 0:
            axes[2].set_ylim(0.0, 1.15 * top_c)
        axes[2].text(0.005, 0.04, f"y axes of (a), (c) scaled to t >= {settle_time:g} s (contact onset clipped)",
                     transform=axes[2].transAxes, fontsize=7, va="bottom", color="0.3")
    dist = getattr(log, "disturbance", None)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if dist is not None:
            ax.axvline(dist.start, color="m", ls=":", lw=1.0)
    known = "" if dist is None else (f"; push {np.round(dist.force, 2).tolist()} N from t = {dist.start:g} s "
                                     f"({'known' if log.known_disturbance else 'unknown'} to the controller)")
    fig.suptitle(f"Closed-loop simulation of {log.scene}{known}", fontsize=10)
    fig.tight_layout()
    return _finish(fig, path)


def simulation_extras(log, *, settle_time: float = 0.01) -> dict:
    """Numbers the summary leaves out: contact count after the first ``settle_time`` s (at t = 0 the
    discrete contact results are still empty) and the final passive-internal part of x_sim - x_opt."""
    t = np.asarray(log.times)
    after = t >= settle_time
    pi = log.diff_norms["PI"]
    return _to_jsonable({
        "settle_time_s": settle_time,
        "min_contacts_after_settle": int(np.min(log.num_contacts[after])) if after.any() else None,
        "final_passive_internal_diff_N": float(pi[-1]),
        "max_passive_internal_diff_N": float(np.nanmax(pi)),
    })


# ---------------------------------------------------------------------------------------------------------------------
# solver comparison


def solver_comparison(grasp: GraspModel | None = None, w_ext=None, *, problems=(4, 5, 6), solvers=None,
                      cones=("lorentz", "lmi"), weights=(1.0, 10.0), progress=None) -> dict:
    """Problems 4, 5, 6 under every solver × cone; objective deviation from Clarabel-Lorentz.

    Args:
        grasp, w_ext: defaults to the paper's example at mu = 1.
        solvers: names (default: all of "clarabel", "scs", "csdp"; unavailable ones are listed with
            status "unavailable").

    Returns:
        dict: "rows" (one per solver/cone/problem: solver, cone, problem, success, status, cost,
        deviation, iterations, solve_time, passive_internal_norm), "reference" (the Clarabel-Lorentz
        cost per problem), "max_deviation" (per problem, over the successful rows) and "available".
    """
    progress = progress or _noop
    if grasp is None:
        from drake_grasp.example import paper_example

        grasp, w_ext = paper_example(1.0)
    w = grasp.check_wrench(w_ext)
    sub = decompose(grasp)
    solvers = list(solvers) if solvers is not None else list(SOLVERS)
    avail = available_solvers()
    reference = {}
    if "clarabel" in avail:
        for p in problems:
            ref = optimize_forces(grasp, w, problem=p, weights=weights, subspaces=sub)
            reference[str(p)] = ref.cost if ref.success else float("nan")
    rows = []
    for name in solvers:
        for cone in cones:
            for p in problems:
                if name not in avail:
                    rows.append({"solver": name, "cone": cone, "problem": p, "success": False,
                                 "status": "unavailable"})
                    continue
                progress(f"{name} / {cone} / Problem {p}")
                sol = optimize_forces(grasp, w, problem=p, weights=weights, solver=name, cone=cone, subspaces=sub)
                ref = reference.get(str(p), float("nan"))
                rows.append({
                    "solver": name, "cone": cone, "problem": p, "success": sol.success, "status": sol.status,
                    "cost": sol.cost, "deviation": abs(sol.cost - ref) if sol.success else float("nan"),
                    "iterations": sol.iterations, "solve_time": sol.solve_time,
                    "passive_internal_norm": sol.passive_internal_norm,
                })
    max_dev = {}
    for p in problems:
        devs = [r["deviation"] for r in rows if r["problem"] == p and r.get("success")]
        max_dev[str(p)] = max(devs) if devs else float("nan")
    return _to_jsonable({"rows": rows, "reference": reference, "max_deviation": max_dev, "available": avail,
                         "solvers": solvers, "cones": list(cones), "problems": list(problems)})


def format_solver_comparison(cmp: dict) -> str:
    """Terminal table of :func:`solver_comparison`."""
    lines = ["Solver comparison: objective deviation from Clarabel-Lorentz, iterations, wall time of Solve",
             f"  {'solver':<10}{'cone':<9}{'problem':>8}{'cost':>14}{'deviation':>12}{'iterations':>12}"
             f"{'time [ms]':>11}  status"]
    for r in cmp["rows"]:
        if r["status"] == "unavailable":
            lines.append(f"  {r['solver']:<10}{r['cone']:<9}{r['problem']:>8}{'-':>14}{'-':>12}{'-':>12}{'-':>11}"
                         "  unavailable")
            continue
        t = r.get("solve_time")
        lines.append(f"  {r['solver']:<10}{r['cone']:<9}{r['problem']:>8}{_fmt(r.get('cost'), '.6g'):>14}"
                     f"{_fmt(r.get('deviation'), '.1e'):>12}{_fmt(r.get('iterations'), 'd'):>12}"
                     f"{_fmt(None if t is None else 1e3 * t, '.1f'):>11}  {r['status']}")
    lines.append("  max deviation per problem: " + ", ".join(f"P{k} {_fmt(v, '.1e')}"
                                                           for k, v in cmp["max_deviation"].items()))
    lines.append("  (CSDP reports no iteration count; Drake hands 2x2 LMIs to Clarabel/SCS as size-3 SOCs)")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------------------------------
# any hand


def analyze_grasp(grasp: GraspModel, w_ext, *, weights=(1.0, 10.0), name: str = "") -> dict:
    """G/H shapes and ranks, subspaces, closure, active closure, Problem 2, Problems 6 and 5 against ``w_ext``."""
    w = grasp.check_wrench(w_ext)
    sub = decompose(grasp)
    out = {"name": name, "num_contacts": grasp.num_contacts, "num_actuators": grasp.num_actuators,
           "contact_names": list(grasp.contact_names), "w_ext": w, "mu": grasp.mu,
           "subspaces": _subspace_section(grasp, sub),
           "closure": _closure_section(grasp, w, sub, _noop, thresholds=False)}
    problems = {}
    for p in (6, 5):
        problems[str(p)] = solution_summary(optimize_forces(grasp, w, problem=p, weights=weights, subspaces=sub), sub)
    out["problems"] = problems
    return _to_jsonable(out)


def format_analysis(a: dict) -> str:
    """Terminal rendering of :func:`analyze_grasp`."""
    s, c = a["subspaces"], a["closure"]
    lines = [f"Grasp {a['name']}: {a['num_contacts']} contacts ({', '.join(a['contact_names'])}), "
             f"{a['num_actuators']} actuators",
             f"  G {s['G_shape'][0]}x{s['G_shape'][1]} rank {s['rank_G']}; H {s['H_shape'][0]}x{s['H_shape'][1]} "
             f"rank {s['rank_H']}; dim Ker G {s['dim_ker_G']}, dim Ker H {s['dim_ker_H']}",
             "  subspaces (spanning): " + ", ".join(f"{k} {v}" for k, v in s["dims"].items())
             + "; strict: " + ", ".join(f"{k} {v}" for k, v in s["strict_dims"].items()),
             f"  mu {', '.join(f'{m:g}' for m in sorted(set(a['mu'])))}; w_ext [torque; force] = "
             + "[" + ", ".join(f"{v + 0.0:.3g}" for v in a["w_ext"]) + "]",
             f"  force closure {_fmt(c['force_closure']['closed'])} (margin {_fmt(c['force_closure']['margin'])}); "
             f"active force closure {_fmt(c['active_force_closure']['closed'])} "
             f"(margin {_fmt(c['active_force_closure']['margin'])}); active feasibility (Problem 2) "
             f"{_fmt(c['active_feasibility']['feasible'])}"]
    for p in ("6", "5"):
        r = a["problems"][p]
        if r["success"]:
            lines.append(f"  Problem {p}: cost {_fmt(r['cost'])}, ||tau|| {_fmt(r['tau_norm'])} N*m, ||x_PI|| "
                         f"{_fmt(r['passive_internal_norm'], '.3g')} N, {r['iterations']} iterations, "
                         f"tau = [" + ", ".join(f"{t:+.3f}" for t in r["tau"]) + "]")
        else:
            lines.append(f"  Problem {p}: no solution ({r['status']})")
    return "\n".join(lines)
