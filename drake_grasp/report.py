"""The analysis report: the paper's Section VI end to end, its terminal rendering, solver comparison, any hand.

Everything here sits on top of the analysis core (:mod:`drake_grasp.problems`,
:mod:`drake_grasp.subspaces`) and returns plain dicts of floats, ints, strings
and lists, so a report serializes straight to JSON (``report.json`` of
``drake-grasp demo``).

A report's iteration traces and reduced Problem 6 come from :mod:`drake_grasp.traces`;
its figures are drawn by :func:`drake_grasp.figures.save_figures`.
"""

from __future__ import annotations

import time

import numpy as np

from drake_grasp.analysis import (
    ForceSolution,
    active_feasibility,
    active_force_closure,
    force_closure,
    mu_threshold,
    optimize_forces,
)
from drake_grasp.errors import SolverUnavailableError
from drake_grasp.grasp import GraspModel
from drake_grasp.solvers import SOLVERS, available_solvers
from drake_grasp.subspaces import Subspaces, decompose
from drake_grasp.traces import TRACE_METHOD, _to_jsonable, iteration_trace, solve_problem6_reduced

__all__ = [
    "PAPER_VALUES",
    "analyze_grasp",
    "format_analysis",
    "format_report",
    "format_simulation_summary",
    "format_solver_comparison",
    "paper_report",
    "save_report_json",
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


_ZERO_ANGLE_DEG = 1e-3


def _noop(_msg: str) -> None:
    pass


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
