"""Speed of the controller step against what users would pick instead (issue 6).

    python benchmarks/run.py [--quick] [--out FILE] [--steps N]

Cases, measured in one run and interleaved (round-robin over the methods, the
order rotated each step, so machine noise hits all alike); medians, p90, ratios:

(a) ``step``: the controller's per-step update as the LeafSystem runs it
    (``WholeHandGraspController(fast=True)``'s forced unrestricted update: plant state
    in, G and H by ``ContactKinematics.update``, V_AI and x0, Problem 6 in the z-form
    with the built-once ``ForceProgram(fast=True, form="z")``), split into the G/H part
    (kinematics + bases) and the solve part (``update`` + ``solve``), from the
    controller's own timers; ``step_default``: the same with ``fast=False`` (x-form,
    SVD bases) and Clarabel's default settings, the reference the results must equal.
(b) ``rebuild``: the same program with the MathematicalProgram rebuilt each step.
(c) ``cvxpy``: cvxpy with Parameters (DPP) on the same problem (x-form; ``cvxpy_z``:
    z-form), Clarabel via cvxpy.
(d) ``raw_clarabel``: the Clarabel Python API on the same formulation (z-form) and
    settings as the fast program, built once, ``solver.update(P=, q=, A=, b=)`` each
    step (``raw_clarabel_x``: the x-form).
(e) ``scaling``: Problems 4, 5, 6 on k-finger hands (n = 9, 17, 33, 65), Remark 1.
(f) ``real_time_factor_1khz``: ``simulation.simulate`` (SAP, 1 kHz control), and the
    plant alone with constant torques (the floor), plant + controller without the logger.

Writes JSON (default ``benchmarks/results.json``; not for committing) and prints a table.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import json
import os
import platform
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from closed_loop import real_time_factor  # noqa: E402
from hands import ring_hand  # noqa: E402
from methods import CvxpyProblem6, CvxpyProblem6Z, RawClarabelProblem6, RawClarabelProblem6Z  # noqa: E402

from drake_grasp.grasp import GraspModel  # noqa: E402
from drake_grasp.programs import ForceProgram, ReducedForceProgram  # noqa: E402
from drake_grasp.solvers import fast_options, make_solver  # noqa: E402
from drake_grasp.subspaces import decompose  # noqa: E402

# Results must equal the default solve (ForceProgram(fast=False), Clarabel defaults) within:
X_ATOL = 2e-3  # [N], max |x - x_default| (contact forces here are 0.5-3 N)
COST_RTOL = 1e-5  # relative, on ||H x||
TARGETS = {"ratio_cvxpy_over_step": 5.0, "ratio_solve_over_raw": 1.5, "step_ms_median": 0.5,
           "real_time_factor_1khz": 1.0}


def _stats(seconds) -> dict:
    a = np.asarray(seconds) * 1e3
    return {"median_ms": float(np.median(a)), "p90_ms": float(np.percentile(a, 90)),
            "min_ms": float(np.min(a)), "n": int(a.size)}


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def _machine() -> dict:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "drake": _version("drake"), "numpy": np.__version__,
            "cvxpy": _version("cvxpy"), "clarabel": _version("clarabel"),
            "OPENBLAS_CORETYPE": os.environ.get("OPENBLAS_CORETYPE")}


def _progress(label: str, i: int, total: int, t0: float):
    if total >= 20 and (i + 1) % max(1, total // 10) == 0:
        print(f"  {label}: {i + 1}/{total} ({time.perf_counter() - t0:.1f} s)", file=sys.stderr, flush=True)


def _round_robin(methods: dict, num_steps: int, warmup: int, label: str, block: int = 1, skip: int = 0) -> dict:
    """Runs each method on steps 0..num_steps-1, ``block`` consecutive steps at a time, the
    order rotating each block; returns times [s]. The first ``warmup`` blocks and the first
    ``skip`` steps of each block are untimed. block=1: every method on step k, then step k+1
    (caches shared between methods); block > 1: a tight loop per method (caches warm)."""
    names = list(methods)
    times = {k: [] for k in names}
    t0 = time.perf_counter()
    num_blocks = num_steps // block
    for b in range(num_blocks):
        shift = b % len(names)
        for name in names[shift:] + names[:shift]:
            for j in range(block):
                dt = methods[name](b * block + j)
                if b >= warmup and j >= skip:
                    times[name].append(dt)
        _progress(label, b, num_blocks, t0)
    return times


# ------------------------------------------------------------------------------------------
# Problem 6 in the three other tools, on the data (G, H, w, V_PI, lo, hi) of one step.




def _rebuild_problem6(kwargs, d):
    fp = ForceProgram(**kwargs)
    fp.update(d["G"], d["H"], d["w"], d["V"], d["lo"], d["hi"], V_AI=d["V_AI"], x0=d["x0"])
    x, ok, _, _ = fp.solve()
    return x if ok else None


# ------------------------------------------------------------------------------------------
# (a)-(d) on the controller's data


def _controller_cases(num_steps: int, warmup: int, seed: int = 0) -> dict:
    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.scene import make_grasp_scene

    scene = make_grasp_scene("paper_hand")
    plant = scene.plant

    def controller(fast: bool):
        kw = dict(scene_graph=scene.scene_graph, fast=fast)  # fast=True: the controller's default
        if not fast:
            kw["solver_options"] = {}  # Clarabel's defaults, x-form, SVD bases: the reference
        return WholeHandGraspController(plant, scene.object_body, **kw)

    ctrls = {"step": controller(True), "step_default": controller(False)}
    fast_fp = ctrls["step"].programs[6]
    if ctrls["step"].problem != 6:
        raise RuntimeError(f"the controller chose Problem {ctrls['step'].problem}, not 6")
    nv = plant.num_velocities()
    rng = np.random.default_rng(seed)
    q0 = np.array(scene.q0)
    # Small motions about the nominal grasp (object position ±0.2 mm, joints ±2 mrad) and a
    # disturbance of up to ~1 N / 0.02 N·m on top of the weight, different each step.
    states, wrenches = [], []
    ctx0 = plant.CreateDefaultContext()
    plant.SetPositions(ctx0, q0)
    from drake_grasp.scene import object_weight_wrench
    weight = object_weight_wrench(plant, ctx0, scene.object_body)
    for _ in range(num_steps):
        q = q0.copy()
        for j in plant.GetJointIndices():
            joint = plant.get_joint(j)
            if joint.num_positions() == 1:
                q[joint.position_start()] += rng.uniform(-2e-3, 2e-3)
        if scene.object_body.is_floating_base_body():
            start = scene.object_body.floating_positions_start()
            q[start + 4 : start + 7] += rng.uniform(-2e-4, 2e-4, 3)
        states.append(np.concatenate([q, np.zeros(nv)]))
        wrenches.append(weight + np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-1.0, 1.0, 3)]))

    contexts = {}
    for name, ctrl in ctrls.items():
        c = ctrl.CreateDefaultContext()
        contexts[name] = c
        contexts[name + "_out"] = c.Clone()  # holds the State the update writes into
    data = [None] * num_steps

    ctx_data = plant.CreateDefaultContext()

    def run_ctrl(name):
        ctrl, c, c_out = ctrls[name], contexts[name], contexts[name + "_out"]
        out = {"x": [], "gh": [], "solve": [], "cost": [], "problem": []}

        def f(k):
            ctrl.get_plant_state_input_port().FixValue(c, states[k])
            ctrl.get_external_wrench_input_port().FixValue(c, wrenches[k])
            st = c_out.get_mutable_state()  # (asked for each step: this marks c_out's outputs out of date)
            t0 = time.perf_counter()
            ctrl.calc_update(c, st)  # the update the periodic event runs, into another State
            dt = time.perf_counter() - t0
            diag = ctrl.get_diagnostics_output_port().Eval(c_out)
            out["x"].append(np.array(diag.x))
            out["gh"].append(diag.kinematics_time + diag.subspace_time)
            out["solve"].append(diag.solve_time)
            out["cost"].append(diag.cost)
            out["problem"].append(diag.problem)
            if name == "step" and data[k] is None:  # the exact data the fast program solved
                coef = ctrl.programs[6].coefficients()
                plant.SetPositionsAndVelocities(ctx_data, states[k])
                G = ctrl.kinematics.update(ctx_data)[0]
                V_PI = decompose(GraspModel(G, coef["H"])).V_PI
                data[k] = dict(G=G, H=coef["H"], w=np.array(wrenches[k]), V=V_PI, lo=coef["lo"], hi=coef["hi"],
                               V_AI=coef["V"], x0=coef["x0"])
            return dt
        return f, out

    f_step, out_step = run_ctrl("step")
    f_def, out_def = run_ctrl("step_default")
    # Collect the data of every step first (a pass of the fast controller, untimed).
    for k in range(num_steps):
        f_step(k)
    for v in out_step.values():
        v.clear()

    n, q, r = fast_fp.n, fast_fp.q, fast_fp.r
    mu_d, f_min = fast_fp.mu_design, fast_fp.min_normal_force
    settings = dict(fast_options("clarabel"))
    settings.update(ctrls["step"].solver_options)
    rebuild_kwargs = dict(num_contacts=n, num_actuators=q, problem=6, mu=fast_fp.mu_design * fast_fp.mu_safety,
                          mu_safety=fast_fp.mu_safety, min_normal_force=f_min, torque_limits=True,
                          num_passive_internal=r, solver_options=ctrls["step"].solver_options, fast=True,
                          form=fast_fp.form, num_active_internal=fast_fp.d)
    dz = fast_fp.d
    cvx = CvxpyProblem6(n, q, r, mu_d, f_min, settings)
    cvx_z = CvxpyProblem6Z(n, q, dz, mu_d, f_min, settings)
    pattern = np.any(np.abs(np.array([d["H"] for d in data])) > 0, axis=0)
    raw_x = RawClarabelProblem6(n, q, r, mu_d, f_min, settings, pattern)
    raw = RawClarabelProblem6Z(n, q, dz, mu_d, f_min, settings)
    xs = {k: [None] * num_steps for k in ("rebuild", "cvxpy", "cvxpy_z", "raw_clarabel", "raw_clarabel_x")}

    def timed(name, solve):
        def f(k):
            t0 = time.perf_counter()
            xs[name][k] = solve(data[k])
            return time.perf_counter() - t0
        return f

    methods = {"step": f_step, "step_default": f_def,
               "rebuild": timed("rebuild", lambda d: _rebuild_problem6(rebuild_kwargs, d)),
               "cvxpy": timed("cvxpy", cvx.solve), "cvxpy_z": timed("cvxpy_z", cvx_z.solve),
               "raw_clarabel": timed("raw_clarabel", raw.solve),
               "raw_clarabel_x": timed("raw_clarabel_x", raw_x.solve)}
    gc.collect()
    times = _round_robin(methods, num_steps, warmup, "controller step")

    # Equality with the default solve, step by step.
    x_ref = np.array(out_def["x"])
    dev = {"step": float(np.max(np.abs(np.array(out_step["x"]) - x_ref)))}
    for name in xs:
        X = xs[name]
        dev[name] = float(max(np.max(np.abs(X[k] - x_ref[k])) if X[k] is not None else np.inf
                              for k in range(num_steps)))
    cost_ref = np.array(out_def["cost"])
    cost_dev = float(np.max(np.abs(np.array(out_step["cost"]) - cost_ref) / np.maximum(cost_ref, 1e-12)))
    result = {name: _stats(t) for name, t in times.items()}
    n_gh, n_def = len(out_step["gh"]), len(out_def["gh"])
    result["step_gh"] = _stats(out_step["gh"][warmup:n_gh])
    result["step_solve"] = _stats(out_step["solve"][warmup:n_gh])
    result["step_default_gh"] = _stats(out_def["gh"][warmup:n_def])
    result["step_default_solve"] = _stats(out_def["solve"][warmup:n_def])
    # The same methods in blocks of consecutive steps (a tight loop: warm caches), after the
    # per-step interleaved run above (which is what the targets use).
    block, skip = 25, 5
    num_blocks = max(2, min(num_steps, 500) // block)
    warm = _round_robin({k: (lambda i, f=f: f(i % num_steps)) for k, f in methods.items()},
                        num_blocks * block, 0, "controller step, blocks", block=block, skip=skip)
    warm_stats = {name: _stats(t) for name, t in warm.items()}
    gh_w = [v for i, v in enumerate(out_step["gh"][n_gh:]) if i % block >= skip]
    solve_w = [v for i, v in enumerate(out_step["solve"][n_gh:]) if i % block >= skip]
    warm_stats["step_gh"], warm_stats["step_solve"] = _stats(gh_w), _stats(solve_w)
    return {
        "times": result, "warm_loop_times": warm_stats, "warm_loop_block": block,
        "max_abs_dev_x_N": dev, "max_rel_dev_cost_step": cost_dev,
        "problems_used": sorted({int(p) for p in out_step["problem"] if p is not None}),
        "fast_fallbacks": int(ctrls["step"].programs[6].fallback_count),
        "raw_guard_violations": raw.violations,
        "fast_form": fast_fp.form,
        "dims": {"n": n, "3n": 3 * n, "q": q, "dim_U_PI": r, "dim_U_AI": dz},
        "mu_design": float(np.min(mu_d)), "min_normal_force": f_min, "settings": settings,
    }


# ------------------------------------------------------------------------------------------
# (e) scaling and Remark 1


def _reduced_program(grasp, sub, w, basis):
    """Problem 4 over z in Ker G (basis V_G) or Problem 6 over z in U_AI (basis V_AI): x = x0 + V z."""
    fp = ReducedForceProgram(grasp.num_contacts, grasp.num_actuators, mu=grasp.mu,
                             num_passive_internal=sub.V_PI.shape[1], num_active_internal=basis.shape[1])
    fp.update_reduced(grasp.H, basis, grasp.object_force(w), grasp.tau_min, grasp.tau_max)
    return fp


def _scaling(ks, num_steps: int, warmup: int, seed: int = 1) -> list:
    rows = []
    solver, opts = make_solver("clarabel")
    for k in ks:
        grasp, weight = ring_hand(k)
        sub = decompose(grasp)
        n, q, r = grasp.num_contacts, grasp.num_actuators, sub.V_PI.shape[1]
        rng = np.random.default_rng(seed)
        W = [weight + np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-1, 1, 3)]) for _ in range(num_steps)]
        fps = {p: ForceProgram(n, q, problem=p, mu=grasp.mu, num_passive_internal=r) for p in (4, 5, 6)}
        fps["6_fast"] = ForceProgram(n, q, problem=6, mu=grasp.mu, num_passive_internal=r, fast=True)
        # The paper's reduced forms, built for the nominal wrench and re-solved as is (solve only).
        red = {"4_reduced": _reduced_program(grasp, sub, weight, sub.V_G),
               "6_reduced": _reduced_program(grasp, sub, weight, sub.V_AI)}
        iters, ok, costs = {}, {}, {}

        def fp_method(name, fp, grasp=grasp, sub=sub, W=W, iters=iters, ok=ok, costs=costs):
            def f(i):
                t0 = time.perf_counter()
                fp.update(grasp.G, grasp.H, W[i], sub.V_PI, grasp.tau_min, grasp.tau_max)
                x, success, info, _ = fp.solve()
                dt = time.perf_counter() - t0
                iters.setdefault(name, []).append(info.iterations)
                ok[name] = ok.get(name, True) and success
                costs.setdefault(name, []).append(fp.cost_at(x) if success else np.nan)
                return dt
            return f

        def red_method(name, prog, iters=iters, ok=ok):
            def f(i):
                t0 = time.perf_counter()
                res = solver.Solve(prog, None, opts)
                dt = time.perf_counter() - t0
                iters.setdefault(name, []).append(int(res.get_solver_details().iterations))
                ok[name] = ok.get(name, True) and res.is_success()
                return dt
            return f

        methods = {name: fp_method(name, fp) for name, fp in fps.items()}
        methods.update({name: red_method(name, fp.prog) for name, fp in red.items()})
        times = _round_robin(methods, num_steps, warmup, f"scaling n={n}")
        rows.append({
            "k_fingers": k, "n": n, "3n": 3 * n, "q": q, "dim_ker_G": sub.V_G.shape[1],
            "dim_U_AI": sub.V_AI.shape[1], "dim_U_PI": r,
            "times": {name: _stats(t) for name, t in times.items()},
            "iterations_median": {name: float(np.median(v)) for name, v in iters.items()},
            "success": ok,
            "p6_fast_max_rel_cost_dev": float(np.nanmax(np.abs(np.array(costs["6_fast"]) - np.array(costs[6]))
                                                        / np.array(costs[6]))),
        })
    return rows


# ------------------------------------------------------------------------------------------
# (f) closed loop


# ------------------------------------------------------------------------------------------


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="few steps (a smoke test, well under a minute)")
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "results.json"))
    ap.add_argument("--steps", type=int, default=None, help="steps for (a)-(d) (default 2000, quick 60)")
    ap.add_argument("--no-sim", action="store_true", help="skip (f)")
    args = ap.parse_args(argv)
    quick = args.quick
    steps = args.steps or (60 if quick else 2000)
    warmup = min(20, steps // 4)
    t_start = time.perf_counter()
    print(f"drake_grasp benchmarks ({'quick' if quick else 'full'}): {steps} steps for (a)-(d)", file=sys.stderr)

    ctl = _controller_cases(steps, warmup)
    T = ctl["times"]
    ks = (4, 8) if quick else (4, 8, 16, 32)
    scale_steps = 10 if quick else 200
    print("(e) scaling", file=sys.stderr)
    scaling = _scaling(ks, scale_steps, min(3, scale_steps // 4))
    rtf = None
    if not args.no_sim:
        print("(f) closed loop", file=sys.stderr)
        rtf = real_time_factor(0.2 if quick else 2.0, repeats=1 if quick else 3)

    step, solve, gh = T["step"]["median_ms"], T["step_solve"]["median_ms"], T["step_gh"]["median_ms"]
    res = {
        "quick": quick,
        "machine": _machine(),
        "steps": steps, "warmup": warmup,
        "step_ms_median": step, "step_ms_p90": T["step"]["p90_ms"],
        "gh_ms_median": gh, "solve_ms_median": solve,
        "step_default_ms_median": T["step_default"]["median_ms"],
        "rebuild_ms_median": T["rebuild"]["median_ms"],
        "cvxpy_ms_median": T["cvxpy"]["median_ms"],
        "raw_clarabel_ms_median": T["raw_clarabel"]["median_ms"],
        "raw_clarabel_x_ms_median": T["raw_clarabel_x"]["median_ms"],
        "cvxpy_z_ms_median": T["cvxpy_z"]["median_ms"],
        # the user's alternative step: the same G/H part, then cvxpy
        "ratio_cvxpy_over_step": (gh + T["cvxpy"]["median_ms"]) / step,
        "ratio_cvxpy_over_solve": T["cvxpy"]["median_ms"] / solve,
        # the faster of the two cvxpy forms (the z-form gets our V_AI and x0 for free)
        "ratio_best_cvxpy_over_step": (gh + min(T["cvxpy"]["median_ms"], T["cvxpy_z"]["median_ms"])) / step,
        # against raw Clarabel on the x-form (the previous formulation) for reference
        "ratio_solve_over_raw_x": solve / T["raw_clarabel_x"]["median_ms"],
        "ratio_solve_over_raw": solve / T["raw_clarabel"]["median_ms"],
        "ratio_rebuild_over_solve": T["rebuild"]["median_ms"] / solve,
        "ratio_default_over_step": T["step_default"]["median_ms"] / step,
        "real_time_factor_1khz": None if rtf is None else rtf["real_time_factor"],
        "warm_loop": _warm_summary(ctl),
        "plant_only_rtf": None if rtf is None else rtf["plant_only_rtf"],
        "closed_loop": rtf,
        "controller": ctl,
        "scaling": scaling,
        "tolerance": {"x_atol_N": X_ATOL, "cost_rtol": COST_RTOL,
                      "reference": "ForceProgram(fast=False), Clarabel default settings (tol 1e-8)"},
        "max_abs_dev_x_N": ctl["max_abs_dev_x_N"]["step"],
        "settings": {"fast_options": fast_options("clarabel"), "controller_solver_options": ctl["settings"]},
    }
    met = {}
    for key, target in TARGETS.items():
        value = res.get(key)
        if value is None:
            met[key] = None
        elif key == "step_ms_median" or key == "ratio_solve_over_raw":
            met[key] = bool(value <= target) if key == "ratio_solve_over_raw" else bool(value < target)
        else:
            met[key] = bool(value >= target)
    res["targets"] = {k: {"target": TARGETS[k], "value": res.get(k), "met": met[k]} for k in TARGETS}
    res["elapsed_s"] = time.perf_counter() - t_start

    ok_x = ctl["max_abs_dev_x_N"]["step"] <= X_ATOL and ctl["max_abs_dev_x_N"]["rebuild"] <= X_ATOL
    ok_cost = ctl["max_rel_dev_cost_step"] <= COST_RTOL
    res["results_equal_default"] = bool(ok_x and ok_cost)
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    with open(args.out, "w") as f:
        json.dump(res, f, indent=2, default=lambda o: o.item() if hasattr(o, "item") else str(o))
    _print_table(res)
    print(f"wrote {args.out}")
    assert res["results_equal_default"], (
        f"fast step differs from the default solve: max |dx| {ctl['max_abs_dev_x_N']} N (tol {X_ATOL}), "
        f"cost rel {ctl['max_rel_dev_cost_step']:.2e} (tol {COST_RTOL})")
    return res


def _warm_summary(ctl: dict) -> dict:
    """The block-interleaved (tight loop, warm caches) medians and the same ratios."""
    W = ctl["warm_loop_times"]
    step, gh, solve = W["step"]["median_ms"], W["step_gh"]["median_ms"], W["step_solve"]["median_ms"]
    return {"block": ctl["warm_loop_block"], "step_ms_median": step, "gh_ms_median": gh, "solve_ms_median": solve,
            "cvxpy_ms_median": W["cvxpy"]["median_ms"], "raw_clarabel_ms_median": W["raw_clarabel"]["median_ms"],
            "rebuild_ms_median": W["rebuild"]["median_ms"],
            "ratio_cvxpy_over_step": (gh + W["cvxpy"]["median_ms"]) / step,
            "ratio_solve_over_raw": solve / W["raw_clarabel"]["median_ms"], "times": W}


def _print_table(res):
    T = res["controller"]["times"]
    print(f"\nmachine: {res['machine']['cpu']}, {res['machine']['cores']} cores, python {res['machine']['python']}, "
          f"drake {res['machine']['drake']}; {res['steps']} steps ({res['warmup']} warm-up)")
    print(f"{'(a)-(d) Problem 6, paper hand (n=9)':44s} {'median ms':>10s} {'p90 ms':>9s}  max|x - x_default| N")
    labels = [("step", "(a) controller step, fast"), ("step_gh", "    G/H part (kinematics + V_PI)"),
              ("step_solve", "    solve part (update + solve)"), ("step_default", "    step, ForceProgram defaults"),
              ("rebuild", "(b) program rebuilt each step"), ("cvxpy", "(c) cvxpy with Parameters, x-form"),
              ("cvxpy_z", "    cvxpy with Parameters, z-form"),
              ("raw_clarabel", "(d) raw Clarabel, update(), fast's form"),
              ("raw_clarabel_x", "    raw Clarabel, update(), x-form")]
    dev = res["controller"]["max_abs_dev_x_N"]
    for key, label in labels:
        d = dev.get(key)
        print(f"{label:44s} {T[key]['median_ms']:10.3f} {T[key]['p90_ms']:9.3f}  {'' if d is None else f'{d:.1e}'}")
    print("ratios: (gh+cvxpy)/step {:.2f} (best cvxpy form {:.2f}; solve only {:.2f}), solve/raw {:.2f} "
          "(vs raw x-form {:.2f}), rebuild/solve {:.2f}, default/step {:.2f}".format(
              res["ratio_cvxpy_over_step"], res["ratio_best_cvxpy_over_step"], res["ratio_cvxpy_over_solve"],
              res["ratio_solve_over_raw"], res["ratio_solve_over_raw_x"], res["ratio_rebuild_over_solve"],
              res["ratio_default_over_step"]))
    wl = res["warm_loop"]
    print(f"warm loop (blocks of {wl['block']} consecutive steps per method): step {wl['step_ms_median']:.3f} ms "
          f"(G/H {wl['gh_ms_median']:.3f}, solve {wl['solve_ms_median']:.3f}), cvxpy {wl['cvxpy_ms_median']:.3f}, "
          f"raw Clarabel {wl['raw_clarabel_ms_median']:.3f}; (gh+cvxpy)/step {wl['ratio_cvxpy_over_step']:.2f}, "
          f"solve/raw {wl['ratio_solve_over_raw']:.2f}")
    print("\n(e) scaling, median ms per solve (iterations)")
    names = list(res["scaling"][0]["times"])
    print(f"{'n':>4s} {'3n':>4s} {'U_AI':>5s} {'U_PI':>5s} " + " ".join(f"{str(nm):>15s}" for nm in names))
    for row in res["scaling"]:
        cells = [f"{row['times'][nm]['median_ms']:9.3f} ({row['iterations_median'][nm]:.0f})" for nm in names]
        print(f"{row['n']:4d} {row['3n']:4d} {row['dim_U_AI']:5d} {row['dim_U_PI']:5d} " +
              " ".join(f"{c:>15s}" for c in cells))
    cl = res["closed_loop"]
    if cl:
        print(f"\n(f) closed loop, SAP, 1 kHz control, {cl['duration_s']} s: real-time factor "
              f"{cl['real_time_factor']:.2f} (median of {cl['repeats']}: "
              + ", ".join(f"{v:.2f}" for v in cl["real_time_factor_runs"])
              + f"; controller step median {cl.get('step_time_median_ms', float('nan')):.3f} ms in the loop, "
              f"fast={cl['controller_fast']})")
        print(f"    plant alone (constant torques) {cl['plant_only_rtf']:.2f}, plant + fast controller (no logger) "
              f"{cl['plant_controller_rtf']:.2f}, plant + default controller {cl['plant_controller_default_rtf']:.2f}; "
              "wall s per sim s: " + ", ".join(f"{k} {v:.2f}" for k, v in cl["wall_s_per_sim_s"].items()))
    print("\ntargets:")
    for k, v in res["targets"].items():
        val = v["value"]
        print(f"  {k:26s} target {v['target']:<5} value {'n/a' if val is None else f'{val:.3f}':>8s}  "
              f"{'MET' if v['met'] else ('not run' if v['met'] is None else 'NOT MET')}")
    print(f"results equal default within |dx| <= {X_ATOL} N, cost rel <= {COST_RTOL}: {res['results_equal_default']}")


if __name__ == "__main__":
    main()
