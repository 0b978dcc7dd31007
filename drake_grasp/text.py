"""Terminal text of the reports (what ``drake-grasp`` prints); the numbers come from :mod:`drake_grasp.report`.

Every function takes a report object or its JSON-friendly dict (both support
``report["section"]``) and returns text; a missing number (an infeasible or failed
solve, JSON ``null``) prints as "infeasible" or "-", never raises.
"""

from __future__ import annotations

from drake_grasp.traces import TRACE_METHOD

__all__ = [
    "format_analysis",
    "format_closing",
    "format_hand_analysis",
    "format_hand_actuators",
    "format_report",
    "format_simulation",
    "format_simulation_summary",
    "format_solver_comparison",
    "format_verdict",
]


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


def _missing(status) -> str:
    return "infeasible" if "nfeasible" in str(status) else "failed"


def _vector(values) -> str:
    return " ".join("-" if t is None else f"{t:+.3f}" for t in values)


_SIM_KEYS = (
    ("max_drift_m", "max object drift [m]", ".3g"),
    ("min_contacts", "min contacts (pushing)", "d"),
    ("max_cone_ratio", "max |f_t|/f_n incl. onset transient", ".3f"),
    ("mu_design", "design mu (mu / safety)", ".3g"),
    ("min_normal_force", "squeeze (min normal force) [N]", ".3g"),
    ("max_abs_tau", "max |tau| [N*m]", ".3g"),
    ("max_restore_force_N", "largest restoring force [N]", ".3g"),
    ("restore_over_wrench", "  over the weight and known push", ".3g"),
    ("tau_limit", "smallest torque limit [N*m]", ".3g"),
    ("torques_within_limits", "every torque within its limits", ""),
    ("all_finite", "all finite", ""),
    ("solve_failures", "solve failures", "d"),
    ("fallback_steps", "fallback steps", "d"),
    ("problems_used", "problems used", ""),
    ("step_time_median_ms", "control step median [ms]", ".3g"),
    ("solve_skipped_fraction", "steps that kept the previous optimum", ".2f"),
    ("real_time_factor", "real-time factor", ".2f"),
    ("passive_internal_fraction", "share of (x_sim - x_opt) in U_PI", ".3f"),
)


def format_simulation_summary(summary: dict, extras: dict | None = None) -> list[str]:
    """Lines for the headline numbers of ``SimulationLog.summary()`` (unknown keys are skipped)."""
    lines = []
    for key, label, spec in _SIM_KEYS:
        if key in summary:
            v = summary[key]
            lines.append(f"  {label:<38} {_fmt(v, spec) if spec else _fmt(v) if isinstance(v, bool) else v}")
    rms = summary.get("diff_rms_norms")
    if isinstance(rms, dict):
        lines.append(f"  {'rms of x_sim - x_opt parts [N]':<38} "
                     + ", ".join(f"{k} {_fmt(v, '.3g')}" for k, v in rms.items()))
    if extras:
        lines.append(f"  {'min contacts after ' + format(extras['settle_time_s'], 'g') + ' s':<38} "
                     f"{extras['min_contacts_after_settle']}")
    return lines


def format_verdict(verdict) -> list[str]:
    """Lines for a :class:`~drake_grasp.report.SimulationVerdict` (or its dict): held/lost, then the friction use
    in the contact-onset transient and after it, beside the design mu."""
    v = verdict if isinstance(verdict, dict) else verdict.to_dict()
    kept = (f"{v['min_contacts']} of {v['num_contacts']} contacts pushing at worst after {v['settle_time_s']:g} s, "
            f"{v.get('final_contacts', '?')} at the end")
    why = (f"max drift {_fmt(v['max_drift_m'], '.2g')} m {'<' if v['held'] else 'vs'} "
           f"{_fmt(1e3 * v['drift_limit_m'], 'g')} mm; {kept}")
    drift = v["max_drift_m"]
    rotation, rotation_limit = v.get("max_rotation_rad"), v.get("rotation_limit_rad")
    if not v["held"] and isinstance(drift, (int, float)) and drift < v["drift_limit_m"]:
        if isinstance(rotation, (int, float)) and rotation_limit is not None and not rotation < rotation_limit:
            why += f"; the object turned {_fmt(rotation, '.2g')} rad (limit {rotation_limit:g})"
        else:  # the controller's own report
            why += f"; the controller reported {v.get('final_status') or 'grasp_lost'} at the end"
    lines = [f"  {'verdict':<38} {v['verdict'].upper()} ({why})"]
    if v["lost_contacts"]:
        lines.append(f"  {'contacts that stopped pushing':<38} {', '.join(v['lost_contacts'])}")
    lines.append(f"  {'|f_t|/f_n in the onset transient':<38} {_fmt(v['max_cone_ratio_onset'], '.3f')} "
                 f"(t < {v['onset_s']:g} s: the fingers close on the object, friction builds up)")
    if v["max_cone_ratio_after"] is None:
        lines.append(f"  {'|f_t|/f_n after the onset':<38} - (the run is shorter than {v['onset_s']:g} s)")
    else:
        over = v["over_design"]
        lines.append(f"  {'|f_t|/f_n after the onset':<38} {v['max_cone_ratio_after']:.3f} at "
                     f"t = {v['max_cone_ratio_after_time_s']:.3g} s, {_fmt(v.get('max_cone_ratio_final'), '.3f')} "
                     f"at the end; design mu {v['mu_design']:.3g}, mu {v['mu']:g}")
        lines.append(f"  {'  above the design mu':<38} " + (", ".join(over) if over else "none"))
        if v["slipping"]:
            lines.append(f"  {'  at the true mu (sliding)':<38} " + ", ".join(v["slipping"]))
    return lines


def format_simulation(result: dict) -> str:
    """Text of ``drake-grasp simulate`` from its JSON result (scene, durations, disturbance, summary, verdict)."""
    d = result.get("disturbance")
    push = ""
    if d:
        push = (f", push {d['force']} N from t = {d['start']:g} s "
                f"({'known' if result.get('known_disturbance', True) else 'unknown'} to the controller)")
    lines = [f"Closed-loop simulation of {result['scene']}: {result['duration_s']:g} s in "
             f"{result['wall_time_s']:.1f} s wall{push}"]
    hand = result.get("hand")
    if hand:
        lines.append(f"  object: {_object(hand['object'])}, {_wrist(hand['wrist'])}")
        lines.extend("  " + line for line in format_closing(hand))
        lines.append("  controller")
        lines.extend("  " + line for line in format_hand_actuators(hand["idle_actuators"], hand["coupled_actuators"]))
    lines.extend(format_verdict(result["verdict"]))
    lines.extend(format_simulation_summary(result["summary"], result.get("extras")))
    if result.get("record"):
        lines.append(f"  replay: {result['record']}")
    return "\n".join(lines)


def _threshold(v) -> str:
    if v is None or v == "inf":
        return "none (mu <= 10)"
    return "any mu > 0" if v <= 1.001e-3 else f"{v:.3f}"


_PROBLEM_ROWS = (("cost", "cost", ".4g"), ("||tau|| [N*m]", "tau_norm", ".4g"),
                 ("max |tau| [N*m]", "tau_max_abs", ".4g"), ("||x_PI|| [N]", "passive_internal_norm", ".3g"),
                 ("max |f_t|/f_n", "max_cone_ratio", ".3f"), ("iterations", "iterations", "d"),
                 ("solve time [ms]", "solve_time", ".2f"))


def _problem_cell(r: dict, key: str, spec: str) -> str:
    v = r.get(key)
    if key == "solve_time" and v is not None:
        v = 1e3 * v
    if key not in ("iterations", "solve_time") and not r.get("success", True):
        return _missing(r.get("status"))
    return _fmt(v, spec)


def format_report(report) -> str:
    """The terminal rendering of :func:`~drake_grasp.report.paper_report` (a PaperReport or its dict)."""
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
    feas = clo["active_feasibility"]
    lines.append(f"  active feasibility (Problem 2)  {_fmt(feas['feasible'])}   margin {_fmt(feas['margin'])} N"
                 + ("" if feas["feasible"] else "   -> infeasible: Problem 6 has no solution at this mu"))
    if "mu_threshold" in clo:
        t = clo["mu_threshold"]
        lines.append(f"  mu thresholds (paper states no mu): closure {_threshold(t['closure'])}, "
                     f"active closure {_threshold(t['active_closure'])}, "
                     f"Problem 2 (weight, torque limits) {_threshold(t['active_feasibility'])}")
    lines.append("")
    lines.append("Grasp force optimization (Clarabel, Lorentz cones)")
    lines.append(f"  {'':<26}{'Problem 4':>14}{'Problem 5':>14}{'Problem 6':>14}{'P6 over z_AI':>14}{'paper':>12}")
    paper_it = paper["iterations"]
    for label, key, spec in _PROBLEM_ROWS:
        vals = [_problem_cell(pro[p], key, spec) for p in ("4", "5", "6", "6z")]
        extra = f"{paper_it['4']}/{paper_it['5']}/{paper_it['6']}" if key == "iterations" else "-"
        lines.append(f"  {label:<26}" + "".join(f"{v:>14}" for v in vals) + f"{extra:>12}")
    lines.append("  (the paper prints iteration counts only; its costs and ||x_PI|| are the curves of Figs. 5-7)")
    for p in ("4", "5", "6"):
        r = pro[p]
        text = _vector(r["tau"]) if r["success"] else f"{_missing(r['status'])} ({r['status']})"
        lines.append(f"  tau P{p} [N*m]: {text}")
    if "comparison" in pro:
        c = pro["comparison"]
        lines.append(f"  P5 x - P6 x: max {_fmt(c['p5_minus_p6_x_max_abs'], '.2e')} N "
                     "(the paper: P6's optimum = the active part of P5's)")
    if report.get("traces"):
        lines.append("  iteration traces: " + TRACE_METHOD)
        for k, t in report["traces"].items():
            first = next((i for i, f in enumerate(t["feasible"]) if f), None)
            lines.append(f"    Problem {k}: {t['converged_iterations']} iterations, first cone-feasible iterate "
                         f"k = {first}, replay error {_fmt(t['replay_error'], '.1e')} N")
    missing = [k for k in ("4", "5", "6", "6z") if k not in (report.get("traces") or {})]
    if missing:
        lines.append(f"    no trace for Problem {', '.join(missing)} (infeasible or failed)")
    lines.append("")
    sim = report.get("simulation") or {}
    lines.append("Closed-loop simulation")
    if not sim.get("available"):
        lines.append(f"  unavailable: {sim.get('reason')}")
    else:
        lines.append(f"  scene {sim['scene']} (its model's own friction), {sim['duration_s']:g} s simulated in "
                     f"{sim['wall_time_s']:.1f} s wall")
        if sim.get("verdict"):
            lines.extend(format_verdict(sim["verdict"]))
        lines.extend(format_simulation_summary(sim["summary"], sim.get("extras")))
    if report.get("figures"):
        lines.append("")
        lines.append("Figures")
        for f in report["figures"]:
            lines.append(f"  {f}")
    return "\n".join(lines)


def format_solver_comparison(cmp) -> str:
    """Terminal table of :func:`~drake_grasp.report.solver_comparison`."""
    lines = ["Solver comparison: objective deviation from Clarabel-Lorentz, iterations, wall time of Solve",
             f"  {'solver':<10}{'cone':<9}{'problem':>8}{'cost':>14}{'deviation':>12}{'iterations':>12}"
             f"{'time [ms]':>11}  status"]
    for r in cmp["rows"]:
        if r["status"] == "unavailable":
            lines.append(f"  {r['solver']:<10}{r['cone']:<9}{r['problem']:>8}{'-':>14}{'-':>12}{'-':>12}{'-':>11}"
                         "  unavailable")
            continue
        t = r.get("solve_time")
        cost = _fmt(r.get("cost"), ".6g") if r.get("success") else _missing(r.get("status"))
        lines.append(f"  {r['solver']:<10}{r['cone']:<9}{r['problem']:>8}{cost:>14}"
                     f"{_fmt(r.get('deviation'), '.1e'):>12}{_fmt(r.get('iterations'), 'd'):>12}"
                     f"{_fmt(None if t is None else 1e3 * t, '.1f'):>11}  {r['status']}")
    lines.append("  max deviation per problem (solved rows): " + ", ".join(f"P{k} {_fmt(v, '.1e')}"
                                                                         for k, v in cmp["max_deviation"].items()))
    for k, verdicts in (cmp.get("disagreements", {}) if isinstance(cmp, dict) else cmp["disagreements"]).items():
        lines.append(f"  the solvers DISAGREE on P{k}: " + ", ".join(f"{pair} {v}" for pair, v in verdicts.items()))
    lines.append("  (CSDP reports no iteration count; Drake hands 2x2 LMIs to Clarabel/SCS as size-3 SOCs)")
    return "\n".join(lines)


def format_analysis(a) -> str:
    """Terminal rendering of :func:`~drake_grasp.report.analyze_grasp` (a GraspAnalysis or its dict)."""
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
            lines.append(f"  Problem {p}: {_missing(r['status'])} ({r['status']})")
    squeeze = a.get("squeeze_limit_N")
    if squeeze:
        parts = [f"Problem {p} {_fmt(squeeze[p], '.3g')} N" for p in ("6", "5") if squeeze.get(p) is not None]
        lines.append("  largest squeeze under the torque limits (min normal force still feasible): "
                     + (", ".join(parts) + ' (the controller\'s min_normal_force="auto" takes 80 % of it with its mu '
                        'safety)' if parts else "none (Problems 6 and 5 infeasible even without a squeeze)"))
    return "\n".join(lines)


def _wrist(wrist: str) -> str:
    return "no wrist joints" if wrist == "none" else f"wrist {wrist}"


def _object(kind: str) -> str:
    return f"a {kind}" if kind in ("sphere", "cylinder", "box") else f"the object of {kind}"


def _mm(v) -> str:
    return "-" if v is None else f"{1e3 * v:+.3f}"


def format_closing(h) -> list[str]:
    """Lines for the closing and the contacts of a :class:`~drake_grasp.hand_analysis.HandAnalysis` (or its dict)."""
    c, ct = h["closing"], h["contacts"]
    state = "converged" if c["converged"] else f"cut short by {c['cut_short']}" if c["cut_short"] else "not converged"
    fingers = c["fingers_touching"]
    lines = [f"Closing (close_hand, kinematic): {c['iterations']} iterations in {c['time_s']:.2f} s ({state}); "
             f"power grasp {_fmt(c['power_grasp'])}: palm {'touching' if c['palm_touching'] else 'not touching'}, "
             f"{len(fingers)} fingers with a touching link (named by their root body: {', '.join(fingers)})",
             *([f"  not a power grasp: {'; '.join(c['power_grasp_misses'])}"] if c.get("power_grasp_misses") else []),
             f"  max penetration hand-object {1e3 * c['max_penetration_m']:.3f} mm, hand-hand "
             f"{1e3 * c['hand_hand_penetration_m']:.3f} mm (< 0 distance = penetration)",
             f"  {'touching (' + str(len(ct['touching'])) + ')':<34} distance [mm]"]
    lines.extend(f"    {r['name']:<32} {_mm(r['distance_m']):>10}" for r in ct["touching"])
    lines.append(f"  {'near (' + str(len(ct['near'])) + ')':<34} distance [mm]")
    lines.extend(f"    {r['name']:<32} {_mm(r['distance_m']):>10}" for r in ct["near"])
    if not ct["near"]:
        lines.append("    none")
    return lines


def format_hand_actuators(idle, coupled) -> list[str]:
    """Lines naming the idle actuators (zero rows of H) and the coupled ones (``coupled_actuators`` dicts)."""
    pairs = [f"{c['actuator']} ({c['joint']} + {c['ratio']:.4g} {c['coupled_joint']})" for c in coupled]
    return [f"  {'idle actuators (zero row of H)':<38} " + (", ".join(idle) if idle else "none"),
            f"  {'coupled actuators (tau1 + r tau0)':<38} " + (", ".join(pairs) if pairs else "none")]


def _closure_cell(v) -> str:
    """'yes (0.3238)': Proposition 2's verdict and the LMI's margin (positive margins occur with rank G < 6)."""
    verdict = f"{_fmt(v['active_closure'])} " if "active_closure" in v else ""
    return f"{verdict}({_fmt(v['active_closure_margin'], '.4f')})"


_VERDICT_ROWS = (("G", lambda v: f"{v['G_shape'][0]}x{v['G_shape'][1]} rank {v['G_rank']}"),
                 ("H", lambda v: f"{v['H_shape'][0]}x{v['H_shape'][1]} rank {v['H_rank']}"),
                 ("dims AO / PO / AI / PI", lambda v: " / ".join(str(v["dims"][k]) for k in ("AO", "PO", "AI", "PI"))),
                 ("active force closure (margin)", lambda v: _closure_cell(v)),
                 ("mu threshold (active closure)", lambda v: _threshold(v["mu_threshold"])),
                 ("heaviest object held [kg]", lambda v: (">= " if v.get("heaviest_held_capped") else "")
                  + _fmt(v["heaviest_held_kg"], ".3f")))


def format_hand_analysis(h) -> str:
    """Terminal rendering of :func:`~drake_grasp.hand_analysis.analyze_hand` (a HandAnalysis or its dict)."""
    h = h.to_dict() if hasattr(h, "to_dict") else h
    v = h["verdicts"]
    lines = [f"Hand {h['model']} closed on {_object(h['object'])} ('{h['object_body']}', {h['mass_kg']:g} kg), "
             f"{_wrist(h['wrist'])}"]
    lines.extend(format_closing(h))
    lines.append("")
    lines.append("Coupled analysis (H of coupled pairs: the J1 actuator carries tau1 + ratio tau0)")
    lines.extend(format_hand_actuators(h["idle_actuators"], h["coupled_actuators"]))
    if h["free_joints"]:
        lines.append(f"  {'unactuated joints (zero torque rows)':<38} {', '.join(h['free_joints'])}")
    lines.append(f"  {'':<32}{'coupled':>22}{'uncoupled':>22}")
    for label, cell in _VERDICT_ROWS:
        lines.append(f"  {label:<32}{cell(v['coupled']):>22}{cell(v['uncoupled']):>22}")
    lines.append("  (uncoupled: the rows of coupled joint0s dropped, as if each were welded)")
    lines.append("")
    lines.append(format_analysis(h["analysis"]))
    return "\n".join(lines)
