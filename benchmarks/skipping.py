"""The controller step with solve skipping (issue 15 part 3) against every-step solving, raw
Clarabel and cvxpy, on the paper hand's closed-loop data; and the robust Problem 6 step (issue 14).

    python benchmarks/skipping.py [--duration 2.0] [--out benchmarks/skipping_results.json]

1. **Record** a closed loop: ``paper_hand``, SAP at 1 ms, the default
   ``WholeHandGraspController`` (solving every step), a known disturbance (a 2 N step push
   at 0.5 s, a 1 N / 0.02 N·m sinusoid from 1.0 s), with ``VectorLogSink`` s on the plant
   state and on the wrench the controller is given (the simulation log has no joint
   positions). Built here like ``simulation.simulate`` builds it; the controller is not changed.
2. **Replay** every logged (state, wrench) through a second controller's forced update
   (``calc_update``): its diagnostics give the every-step answer (x, tau) and its own timers
   ``kinematics_time + subspace_time`` (the G/H/basis part); its Problem 6 program's
   ``coefficients()`` give H, V, x0, lo, hi of that step.
3. **Time**, interleaved round-robin per step (the order rotating each step), medians after
   a warm-up:

   - ``ctrl_skip`` / ``ctrl_every``: the controller itself, ``WholeHandGraspController.step``
     (the whole update, diagnostics included) with ``solve_skipping`` on and off, each on its
     own Context (loop memory carried), same inputs: THE controller step with skipping;
   - ``step_skip``: the skipper path alone = that step's G/H/basis part (the controller's own
     timers from the replay update of the same round) + ``SolveSkipper.step`` (the check, and
     the update + solve when it solves), without the framework and regulation around it;
   - ``step_every``: the controller's whole forced update (``calc_update``, solving every step);
   - ``solve_every``: update + solve of the same ReducedForceProgram every step (no G/H);
   - ``raw_clarabel``: ``methods.RawClarabelProblem6Z`` (built once, ``update``) on the same data;
   - ``cvxpy_z``: ``methods.CvxpyProblem6Z`` (Parameters, DPP) on the same data;
   - ``robust_step`` / ``plain_step``: :class:`drake_grasp.robust.RobustStep` beside the plain
     reduced Problem 6 (``ReducedForceProgram`` update + solve) on the same per-step inputs
     (H, V_AI, x0, w, limits, u_g), the prediction maps held at the nominal grasp.

Keys: ``ratio_step_over_raw`` (ctrl_skip / raw_clarabel medians; target <= 1.0),
``ratio_cvxpy_over_step`` (cvxpy_z / ctrl_skip; target >= 12), ``controller`` (the twins:
their medians, kept fraction and largest x / tau differences), the skipper path's own ratios
(``ratio_skipper_path_over_raw``, ``ratio_cvxpy_over_skipper_path``), ``kept_fraction``,
``max_force_dev_N`` / ``max_torque_dev_Nm`` (the skipper's answers vs Problem 6 solved every step on the same
coefficients, 2-norms; before, against the controller's applied force, which adds the torque-made restoring
force to the optimum: 30.7 N of that, not of skipping),
``four_way`` (a second pass: fresh twins, raw Clarabel and cvxpy taking turns alone, so the Python
step's caches are less evicted: its medians and the same ratios),
``ratio_robust_over_plain_step`` (the controller with ``robust=True`` over the plain one, whole
steps, same inputs; target <= 1.5) and ``ratio_robust_over_plain_program`` (RobustStep over the
plain program's update + solve). Writes JSON
(gitignored) and prints it; asserts nothing.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import VectorLogSink

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from methods import CvxpyProblem6Z, RawClarabelProblem6Z  # noqa: E402

from drake_grasp.compliance import GraspCompliance  # noqa: E402
from drake_grasp.controller import WholeHandGraspController  # noqa: E402
from drake_grasp.programs import ReducedForceProgram  # noqa: E402
from drake_grasp.robust import RobustStep  # noqa: E402
from drake_grasp.scene import make_grasp_scene  # noqa: E402
from drake_grasp.simulation import Disturbance, ObjectWrenchSource  # noqa: E402
from drake_grasp.skipping import SolveSkipper  # noqa: E402
from drake_grasp.solvers import fast_options  # noqa: E402

TOL_N, TOL_NM = 0.05, 0.005
DISTURBANCES = (Disturbance(profile="step", force=(2.0, 0.0, 0.0), start=0.5),
                Disturbance(profile="sinusoid", force=(0.0, 1.0, 0.0), torque=(0.0, 0.0, 0.02), start=1.0,
                            period=0.5))


def record(duration: float):
    """The closed loop with the every-step controller: (states (N, nx), wrenches (N, 6), wall s)."""
    gs = make_grasp_scene("paper_hand", time_step=1e-3, contact_approximation="sap", contact_model="point")
    builder, plant = gs.builder, gs.plant
    ctrl = builder.AddSystem(WholeHandGraspController(plant, gs.object_body, scene_graph=gs.scene_graph,
                                                      grasp_positions=gs.q0))
    src = builder.AddSystem(ObjectWrenchSource(plant, gs.object_body, DISTURBANCES))
    builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
    builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    builder.Connect(plant.get_body_poses_output_port(), src.get_input_port(0))
    builder.Connect(src.get_output_port(0), plant.get_applied_spatial_force_input_port())
    builder.Connect(src.get_output_port(1), ctrl.get_external_wrench_input_port())
    nx = plant.num_positions() + plant.num_velocities()
    log_x = builder.AddSystem(VectorLogSink(nx, publish_period=ctrl.period))
    log_w = builder.AddSystem(VectorLogSink(6, publish_period=ctrl.period))
    builder.Connect(plant.get_state_output_port(), log_x.get_input_port())
    builder.Connect(src.get_output_port(1), log_w.get_input_port())
    diagram = gs.build()
    sim = Simulator(diagram)
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), gs.q0)
    t0 = time.perf_counter()
    sim.Initialize()
    sim.AdvanceTo(duration)
    wall = time.perf_counter() - t0
    X = log_x.FindLog(ctx).data().T
    W = log_w.FindLog(ctx).data().T
    return X, W, wall


def _program_like(ctrl):
    fp = ctrl.programs[6]
    return ReducedForceProgram(fp.n, fp.q, solver_options=ctrl.solver_options, mu=fp.mu_design * fp.mu_safety,
                               mu_safety=fp.mu_safety, min_normal_force=fp.min_normal_force,
                               num_passive_internal=fp.r, fast=True, num_active_internal=fp.d)


def _stats(seconds):
    a = np.asarray(seconds) * 1e3
    return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)), "n": int(a.size)}


def run(duration: float = 2.0, warmup: int = 50) -> dict:
    X, W, wall = record(duration)
    gs = make_grasp_scene("paper_hand")
    plant = gs.plant
    ctrl = WholeHandGraspController(plant, gs.object_body, scene_graph=gs.scene_graph, grasp_positions=gs.q0)
    fp_ctrl = ctrl.programs[6]
    c, c_out = ctrl.CreateDefaultContext(), None
    c_out = c.Clone()
    num = len(X)
    # Pass 1 (untimed): the every-step answers and the data of every step. ``x`` is the controller's
    # applied force (its Problem 6 optimum plus the torque-made restoring force); ``x_p6`` the
    # optimum alone, from a separate program on the same coefficients: what the skipper is compared with.
    data = []
    reference = _program_like(ctrl)
    for k in range(num):
        ctrl.get_plant_state_input_port().FixValue(c, X[k])
        ctrl.get_external_wrench_input_port().FixValue(c, W[k])
        ctrl.calc_update(c, c_out.get_mutable_state())
        diag = ctrl.get_diagnostics_output_port().Eval(c_out)
        coef = fp_ctrl.coefficients()
        data.append(dict(coef, V_AI=coef["V"], x=np.array(diag.x), tau=coef["H"] @ diag.x, problem=diag.problem,
                         w=np.array(W[k]), u_g=np.array(diag.tau_gravity)))
        reference.update_reduced(coef["H"], coef["V"], coef["x0"], coef["lo"], coef["hi"])
        x_p6, ok, _, _ = reference.solve(details=False)
        data[-1].update(x_p6=np.array(x_p6) if ok else np.full(3 * fp_ctrl.n, np.nan), tau_p6=np.array(reference.tau))
    problems = Counter(int(d["problem"]) for d in data if d["problem"] is not None)
    usable = [d["problem"] == 6 for d in data]

    n, q, dz = fp_ctrl.n, fp_ctrl.q, fp_ctrl.d
    settings = dict(fast_options("clarabel"))
    settings.update(ctrl.solver_options)
    raw = RawClarabelProblem6Z(n, q, dz, fp_ctrl.mu_design, fp_ctrl.min_normal_force, settings)
    cvx = CvxpyProblem6Z(n, q, dz, fp_ctrl.mu_design, fp_ctrl.min_normal_force, settings)
    every = _program_like(ctrl)
    skipper = SolveSkipper(_program_like(ctrl), tolerance_N=TOL_N, tolerance_Nm=TOL_NM, max_skip_steps=10,
                           V_nominal=data[0]["V"])
    memory = skipper.initial_memory()
    # Robust vs plain reduced Problem 6 on the same per-step inputs; compliance at the nominal grasp.
    grasp = ctrl.nominal_grasp
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, tangential_ratio=0.5, joint_stiffness=1.0)
    robust = RobustStep(grasp, comp, mu_safety=ctrl.mu_safety, min_normal_force=ctrl.min_normal_force,
                        solver_options=ctrl.solver_options)
    plain = _program_like(ctrl)

    out = {"skip_x": [None] * num, "skip_tau": [None] * num, "stats": [None] * num, "gh": [0.0] * num,
           "robust_ok": [None] * num}

    def m_step_every(k):
        ctrl.get_plant_state_input_port().FixValue(c, X[k])
        ctrl.get_external_wrench_input_port().FixValue(c, W[k])
        st = c_out.get_mutable_state()
        t0 = time.perf_counter()
        ctrl.calc_update(c, st)
        dt = time.perf_counter() - t0
        diag = ctrl.get_diagnostics_output_port().Eval(c_out)
        out["gh"][k] = diag.kinematics_time + diag.subspace_time
        return dt

    def m_step_skip(k):
        nonlocal memory
        d = data[k]
        t0 = time.perf_counter()
        x, tau, memory, s = skipper.step(memory, d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        dt = time.perf_counter() - t0
        out["skip_x"][k], out["skip_tau"][k], out["stats"][k] = x, tau, s
        return dt  # + gh[k], added below (gh of the same round)

    def m_solve_every(k):
        d = data[k]
        t0 = time.perf_counter()
        every.update_reduced(d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        every.solve(details=False)
        return time.perf_counter() - t0

    def m_raw(k):
        t0 = time.perf_counter()
        raw.solve(data[k])
        return time.perf_counter() - t0

    def m_cvx(k):
        t0 = time.perf_counter()
        cvx.solve(data[k])
        return time.perf_counter() - t0

    def m_plain(k):
        d = data[k]
        t0 = time.perf_counter()
        plain.update_reduced(d["H"], d["V"], d["x0"], ctrl.tau_min, ctrl.tau_max, d["u_g"])
        plain.solve(details=False)
        return time.perf_counter() - t0

    def m_robust(k):
        d = data[k]
        t0 = time.perf_counter()
        sol = robust.solve(d["H"], d["V"], d["x0"], d["w"], ctrl.tau_min, ctrl.tau_max, d["u_g"])
        dt = time.perf_counter() - t0
        out["robust_ok"][k] = sol.success
        return dt

    # The controllers themselves, each stepped in place on its own Context (loop memory carried):
    # solve_skipping on, and a twin solving every step, on the same inputs.
    skip_opts = dict(tolerance_N=TOL_N, tolerance_Nm=TOL_NM, max_skip_steps=10)
    twins = {}
    for name, opts in (("ctrl_skip", dict(solve_skipping=skip_opts)), ("ctrl_every", {}),
                       ("ctrl_robust", dict(robust=True))):
        cc = WholeHandGraspController(plant, gs.object_body, scene_graph=gs.scene_graph, grasp_positions=gs.q0,
                                      **opts)
        twins[name] = dict(ctrl=cc, context=cc.CreateDefaultContext(), x=[None] * num, tau=[None] * num,
                           skipped=[False] * num, ok=[False] * num)

    def twin_step(name):
        tw = twins[name]
        cc, ctx = tw["ctrl"], tw["context"]

        def f(k):
            cc.get_plant_state_input_port().FixValue(ctx, X[k])
            cc.get_external_wrench_input_port().FixValue(ctx, W[k])
            t0 = time.perf_counter()
            diag = cc.step(ctx)
            dt = time.perf_counter() - t0
            tw["x"][k], tw["tau"][k], tw["skipped"][k] = diag.x, diag.tau, diag.solve_skipped
            tw["ok"][k] = diag.problem == 6
            return dt
        return f

    methods = {"ctrl_skip": twin_step("ctrl_skip"), "ctrl_every": twin_step("ctrl_every"),
               "ctrl_robust": twin_step("ctrl_robust"),
               "step_every": m_step_every, "step_skip": m_step_skip, "solve_every": m_solve_every,
               "raw_clarabel": m_raw, "cvxpy_z": m_cvx, "plain_step": m_plain, "robust_step": m_robust}
    names = list(methods)
    times = {k: [] for k in names}
    gc.collect()
    for k in range(num):
        shift = k % len(names)
        for name in names[shift:] + names[:shift]:
            times[name].append(methods[name](k))
    # step_skip = the skipper's time + this step's G/H/basis part (measured in the same round).
    times["step_skip"] = [t + g for t, g in zip(times["step_skip"], out["gh"], strict=True)]
    sel = [k for k in range(warmup, num) if usable[k]]
    set_sel = set(sel)
    med = {name: _stats([times[name][k] for k in sel]) for name in names}
    med["gh_part"] = _stats([out["gh"][k] for k in sel])
    stats = [out["stats"][k] for k in range(num)]
    stats_all, xs_all = stats, out["skip_x"]
    kept = np.array([s.kept for s in stats])
    xs, taus = np.array(out["skip_x"]), np.array(out["skip_tau"])
    x_ref, tau_ref = np.array([d["x_p6"] for d in data]), np.array([d["tau_p6"] for d in data])
    dx = np.linalg.norm(xs - x_ref, axis=1)[usable]
    dtau = np.linalg.norm(taus - tau_ref, axis=1)[usable]
    kept_times = [times["step_skip"][k] for k in sel if kept[k]]
    solved_times = [times["step_skip"][k] for k in sel if not kept[k]]
    m = {name: v["median_ms"] for name, v in med.items()}
    # Against a tight solve (Clarabel's default tolerances, norm cost), every 10th step: how far the
    # kept answers and the every-step (fast preset) answers are from the optimum itself.
    fp = fp_ctrl
    tight = ReducedForceProgram(fp.n, fp.q, solver_options={}, mu=fp.mu_design * fp.mu_safety, mu_safety=fp.mu_safety,
                                min_normal_force=fp.min_normal_force, num_passive_internal=fp.r, fast=False,
                                num_active_internal=fp.d)
    dev_tight = {"skip_kept": [], "every_step": []}
    for k in range(0, num, 10):
        d = data[k]
        tight.update_reduced(d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        x_t, ok, _, _ = tight.solve()
        if not ok:
            continue
        if stats_all[k].kept:
            dev_tight["skip_kept"].append(float(np.linalg.norm(xs_all[k] - x_t)))
        dev_tight["every_step"].append(float(np.linalg.norm(d["x"] - x_t)))
    # The same in tight loops (warm caches), one method at a time, for context: the skipper alone
    # (a fresh one over the same data) and raw Clarabel.
    warm_skipper = SolveSkipper(_program_like(ctrl), tolerance_N=TOL_N, tolerance_Nm=TOL_NM, max_skip_steps=10,
                                V_nominal=data[0]["V"])
    mem_w, warm_kept, warm_raw = warm_skipper.initial_memory(), [], []
    for k in range(num):
        d = data[k]
        t0 = time.perf_counter()
        _, _, mem_w, s = warm_skipper.step(mem_w, d["H"], d["V"], d["x0"], d["lo"], d["hi"])
        dt = time.perf_counter() - t0
        if s.kept and k in set_sel:
            warm_kept.append(dt)
    for k in sel:
        warm_raw.append(m_raw(k))
    # A second pass with fewer methods taking turns: fresh twins, raw Clarabel and cvxpy only (the ten-way
    # rotation above evicts the Python step's caches more than the solvers'; this is the other view).
    for name, opts in (("ctrl_skip", dict(solve_skipping=skip_opts)), ("ctrl_every", {})):
        cc = WholeHandGraspController(plant, gs.object_body, scene_graph=gs.scene_graph, grasp_positions=gs.q0,
                                      **opts)
        twins[name].update(ctrl=cc, context=cc.CreateDefaultContext())
    few = {"ctrl_skip": twin_step("ctrl_skip"), "ctrl_every": twin_step("ctrl_every"), "raw_clarabel": m_raw,
           "cvxpy_z": m_cvx}
    few_names, few_times = list(few), {name: [] for name in few}
    for k in range(num):
        shift = k % len(few_names)
        for name in few_names[shift:] + few_names[:shift]:
            few_times[name].append(few[name](k))
    few_med = {name: float(np.median([few_times[name][k] for k in sel]) * 1e3) for name in few_names}
    both = [k for k in range(num) if twins["ctrl_skip"]["ok"][k] and twins["ctrl_every"]["ok"][k]]
    tw_dx = max(float(np.linalg.norm(twins["ctrl_skip"]["x"][k] - twins["ctrl_every"]["x"][k])) for k in both)
    tw_dtau = max(float(np.linalg.norm(twins["ctrl_skip"]["tau"][k] - twins["ctrl_every"]["tau"][k])) for k in both)
    controller = {
        "step_skip_ms_median": m["ctrl_skip"], "step_every_ms_median": m["ctrl_every"],
        "ratio_skip_over_every": m["ctrl_skip"] / m["ctrl_every"],
        "step_robust_ms_median": m["ctrl_robust"],
        "ratio_robust_over_plain_step": m["ctrl_robust"] / m["ctrl_every"],
        "kept_fraction": float(np.mean([twins["ctrl_skip"]["skipped"][k] for k in sel])),
        "max_force_dev_N": tw_dx, "max_torque_dev_Nm": tw_dtau, "steps_compared": len(both),
        "note": "the whole controller update (WholeHandGraspController.step, diagnostics included), "
                "solve_skipping on vs off, each on its own Context, same inputs",
    }
    return {
        "machine": {"platform": platform.platform(), "cores": os.cpu_count(), "python": platform.python_version()},
        "controller": controller,
        "ratio_step_over_raw": m["ctrl_skip"] / m["raw_clarabel"],
        "ratio_cvxpy_over_step": m["cvxpy_z"] / m["ctrl_skip"],
        "ratio_skipper_path_over_raw": m["step_skip"] / m["raw_clarabel"],
        "ratio_cvxpy_over_skipper_path": m["cvxpy_z"] / m["step_skip"],
        "duration_s": duration, "steps": num, "record_wall_s": wall, "problems_used": dict(problems),
        "timed_steps": len(sel), "times": med,
        "ratio_every_step_over_raw": m["step_every"] / m["raw_clarabel"],
        "ratio_solve_every_over_raw": m["solve_every"] / m["raw_clarabel"],
        "kept_fraction": float(kept[usable].mean()),
        "reasons": dict(Counter(s.reason for s in stats)),
        "step_skip_kept_ms_median": float(np.median(kept_times) * 1e3) if kept_times else None,
        "step_skip_solved_ms_median": float(np.median(solved_times) * 1e3) if solved_times else None,
        "max_force_dev_N": float(dx.max()), "max_torque_dev_Nm": float(dtau.max()),
        "max_dev_from_tight_solve_N": {k: float(max(v)) if v else None for k, v in dev_tight.items()},
        "max_certified_force_bound_N": float(max((s.force_bound_N for s in stats if s.kept), default=0.0)),
        "tolerance_N": TOL_N, "tolerance_Nm": TOL_NM, "max_skip_steps": skipper.max_skip_steps,
        "warm_loop": {"skip_check_kept_ms_median": float(np.median(warm_kept) * 1e3),
                      "raw_clarabel_ms_median": float(np.median(warm_raw) * 1e3),
                      "gh_part_ms_median": m["gh_part"],
                      "ratio_gh_plus_check_over_raw": (m["gh_part"] + float(np.median(warm_kept) * 1e3))
                      / float(np.median(warm_raw) * 1e3)},
        "four_way": {"ms_median": few_med, "ratio_step_over_raw": few_med["ctrl_skip"] / few_med["raw_clarabel"],
                     "ratio_cvxpy_over_step": few_med["cvxpy_z"] / few_med["ctrl_skip"],
                     "ratio_skip_over_every": few_med["ctrl_skip"] / few_med["ctrl_every"],
                     "note": "fresh twins, raw Clarabel and cvxpy taking turns alone, same data"},
        "robust_step_ms_median": m["robust_step"], "plain_step_ms_median": m["plain_step"],
        "ratio_robust_over_plain_step": m["ctrl_robust"] / m["ctrl_every"],
        "ratio_robust_over_plain_program": m["robust_step"] / m["plain_step"],
        "robust_failures": int(sum(1 for k in sel if not out["robust_ok"][k])),
        "targets": {"ratio_step_over_raw": "<= 1.0", "ratio_cvxpy_over_step": ">= 12",
                    "ratio_robust_over_plain_step": "<= 1.5"},
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--out", default=str(Path(__file__).resolve().parent / "skipping_results.json"))
    args = parser.parse_args(argv)
    result = run(args.duration)
    Path(args.out).write_text(json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
