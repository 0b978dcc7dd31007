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

import clarabel  # noqa: E402
import cvxpy as cp  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from hands import ring_hand  # noqa: E402
from pydrake.solvers import MathematicalProgram  # noqa: E402

from drake_grasp.grasp import GraspModel  # noqa: E402
from drake_grasp.programs import ForceProgram  # noqa: E402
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
            "cvxpy": cp.__version__, "clarabel": clarabel.__version__,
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




def _clarabel_settings(settings: dict):
    """clarabel.DefaultSettings with the fast preset's values (presolve off, quiet)."""
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.presolve_enable = False
    for k, v in settings.items():
        setattr(s, k, bool(v) if k.endswith("_enable") else v)
    return s

class CvxpyProblem6:
    """min ||H x|| s.t. G x = -w, V_PI^T x = 0, ||(t1, t2)|| <= mu n, n >= f_min, lo <= H x <= hi (DPP)."""

    def __init__(self, n, q, r, mu_design, f_min, settings):
        m = 3 * n
        self.G, self.Vt, self.H = cp.Parameter((6, m)), cp.Parameter((r, m)), cp.Parameter((q, m))
        self.w, self.lo, self.hi = cp.Parameter(6), cp.Parameter(q), cp.Parameter(q)
        self.x = x = cp.Variable(m)
        tau = self.H @ x
        cons = [self.G @ x == -self.w, self.Vt @ x == 0,
                cp.SOC(cp.multiply(mu_design, x[2::3]), cp.vstack([x[0::3], x[1::3]]), axis=0),
                x[2::3] >= f_min, tau <= self.hi, tau >= self.lo]
        self.prob = cp.Problem(cp.Minimize(cp.norm(tau, 2)), cons)
        assert self.prob.is_dpp()
        self.settings = {k: bool(v) if k.endswith("_enable") else v for k, v in settings.items()}

    def solve(self, d):
        self.G.value, self.Vt.value, self.H.value = d["G"], d["V"].T, d["H"]
        self.w.value, self.lo.value, self.hi.value = d["w"], d["lo"], d["hi"]
        self.prob.solve(solver=cp.CLARABEL, **self.settings)
        return self.x.value if self.prob.status in ("optimal", "optimal_inaccurate") else None


class CvxpyProblem6Z:
    """Problem 6 over z (x = x0 + V_AI z), DPP: Parameters M = H V_AI, tau0 = H x0, V_AI, x0, limits."""

    def __init__(self, n, q, d, mu_design, f_min, settings):
        m = 3 * n
        self.M, self.tau0 = cp.Parameter((q, d)), cp.Parameter(q)
        self.V, self.x0 = cp.Parameter((m, d)), cp.Parameter(m)
        self.lo, self.hi = cp.Parameter(q), cp.Parameter(q)
        self.z = z = cp.Variable(d)
        x = self.x0 + self.V @ z
        tau = self.tau0 + self.M @ z
        cons = [cp.SOC(cp.multiply(mu_design, x[2::3]), cp.vstack([x[0::3], x[1::3]]), axis=0),
                x[2::3] >= f_min, tau <= self.hi, tau >= self.lo]
        self.prob = cp.Problem(cp.Minimize(cp.norm(tau, 2)), cons)
        assert self.prob.is_dpp()
        self.settings = {k: bool(v) if k.endswith("_enable") else v for k, v in settings.items()}

    def solve(self, d):
        self.M.value, self.tau0.value = d["H"] @ d["V_AI"], d["H"] @ d["x0"]
        self.V.value, self.x0.value = d["V_AI"], d["x0"]
        self.lo.value, self.hi.value = d["lo"], d["hi"]
        self.prob.solve(solver=cp.CLARABEL, **self.settings)
        if self.prob.status not in ("optimal", "optimal_inaccurate"):
            return None
        return d["x0"] + d["V_AI"] @ self.z.value


class RawClarabelProblem6Z:
    """The fast ForceProgram's z-form in Clarabel's own form, built once, data updated.

    min z^T (M^T M) z + 2 (M^T tau0)^T z, M = H V_AI, tau0 = H x0, s.t. (mu n_i, t1_i, t2_i)(z)
    in SOC(3); x = x0 + V_AI z; the guard rows (torque limits, n_i >= f_min) checked afterwards,
    as the fast program does (counted in ``violations``). Dense P (upper triangle) and A.
    """

    def __init__(self, n, q, dz, mu_design, f_min, settings):
        self.n, self.d, self.f_min = n, dz, f_min
        rows = 3 * n
        self.A = sp.csc_matrix(np.ones((rows, dz)))
        self.A.sort_indices()
        iu = np.triu_indices(dz)
        self.P = sp.csc_matrix((np.ones(iu[0].size), iu), shape=(dz, dz))
        self.P.sort_indices()
        self.P_rows, self.P_cols = self.P.nonzero()
        order = np.lexsort((self.P_rows, self.P_cols))  # CSC order
        self.P_rows, self.P_cols = self.P_rows[order], self.P_cols[order]
        self.cones = [clarabel.SecondOrderConeT(3)] * n
        self.scale = np.ones((n, 3, 1))
        self.scale[:, 0, 0] = mu_design
        self.settings = _clarabel_settings(settings)
        self.solver = None
        self.violations = 0

    def solve(self, d):
        H, V, x0 = d["H"], d["V_AI"], d["x0"]
        n, dz = self.n, self.d
        M = H @ V
        tau0 = H @ x0
        Pdata = 2.0 * (M.T @ M)[self.P_rows, self.P_cols]
        qv = 2.0 * (M.T @ tau0)
        V3, x3 = V.reshape(n, 3, dz), x0.reshape(n, 3)
        A = -(V3[:, [2, 0, 1], :] * self.scale).reshape(3 * n, dz)
        b = (x3[:, [2, 0, 1]] * self.scale[:, :, 0]).reshape(-1)
        Adata = A.T.ravel()  # dense CSC: column-major
        if self.solver is None:
            self.A.data[:] = Adata
            self.P.data[:] = Pdata
            self.solver = clarabel.DefaultSolver(self.P, qv, self.A, b, self.cones, self.settings)
        else:
            self.solver.update(P=Pdata, q=qv, A=Adata, b=b)
        sol = self.solver.solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        x = x0 + V @ np.asarray(sol.x)
        tau = H @ x
        if (tau < d["lo"]).any() or (tau > d["hi"]).any() or x[2::3].min() < self.f_min:
            self.violations += 1
        return x


class RawClarabelProblem6:
    """The fast ForceProgram's formulation in Clarabel's own form, built once, data updated.

    min x^T (H^T H) x s.t. [G; V_PI^T] x = [-w; 0] (zero cone), (mu n_i, t1_i, t2_i) in SOC(3);
    the guard rows (torque limits, n_i >= f_min) checked afterwards (as the fast program does).
    Fixed sparsity: G and V_PI^T dense, P on the union pattern of H^T H over the run.
    """

    def __init__(self, n, q, r, mu_design, f_min, settings, H_pattern):
        m = 3 * n
        self.m, self.r = m, r
        rows = 6 + r
        dense = np.ones((rows, m), dtype=bool)
        blocks = [dense]
        vals = [np.zeros((rows, m))]
        b = [np.zeros(rows)]
        cones = [clarabel.ZeroConeT(rows)]
        self.f_min = f_min
        for i in range(n):
            Ac = np.zeros((3, m))
            Ac[0, 3 * i + 2], Ac[1, 3 * i], Ac[2, 3 * i + 1] = -mu_design[i], -1.0, -1.0
            blocks.append(Ac != 0)
            vals.append(Ac)
            b.append(np.zeros(3))
            cones.append(clarabel.SecondOrderConeT(3))
        mask, A0 = np.vstack(blocks), np.vstack(vals)
        cols, rws = np.nonzero(mask.T)  # column-major = CSC order
        self.A = sp.csc_matrix((A0[rws, cols], (rws, cols)), shape=mask.shape)
        self.A.sort_indices()
        # positions in A.data of the [G; V^T] entries, row-major over the (rows, m) block
        pos = np.full(mask.shape, -1)
        pos[rws, cols] = np.arange(rws.size)
        self.eq_pos = pos[:rows].ravel()
        P_mask = np.triu(H_pattern.T.astype(float) @ H_pattern.astype(float) > 0)
        pc, pr = np.nonzero(P_mask.T)
        self.P_rows, self.P_cols = pr, pc
        self.P = sp.csc_matrix((np.zeros(pr.size), (pr, pc)), shape=(m, m))
        self.P.sort_indices()
        self.b = np.concatenate(b)
        self.settings = _clarabel_settings(settings)
        self.cones = cones
        self.solver = None
        self.Adata = self.A.data.copy()
        self.violations = 0

    def solve(self, d):
        G, H, w, V = d["G"], d["H"], d["w"], d["V"]
        self.Adata[self.eq_pos] = np.vstack([G, V.T]).ravel()
        Pdata = 2.0 * (H.T @ H)[self.P_rows, self.P_cols]
        self.b[:6] = -w
        if self.solver is None:
            self.A.data[:] = self.Adata
            self.P.data[:] = Pdata
            self.solver = clarabel.DefaultSolver(self.P, np.zeros(self.m), self.A, self.b, self.cones, self.settings)
        else:
            self.solver.update(P=Pdata, A=self.Adata, b=self.b)
        sol = self.solver.solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        x = np.asarray(sol.x)
        tau = H @ x
        if (tau < d["lo"]).any() or (tau > d["hi"]).any() or x[2::3].min() < self.f_min:
            self.violations += 1
        return x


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


def _reduced_program(grasp, sub, w, basis, problem):
    """Problem 4 over z in Ker G (x = x0 + V_G z) or Problem 6 over z in U_AI (x = x0 + V_AI z), norm cost."""
    n = grasp.num_contacts
    x0 = -np.linalg.pinv(grasp.G) @ w
    prog = MathematicalProgram()
    d = basis.shape[1]
    z = prog.NewContinuousVariables(d, "z")
    s = prog.NewContinuousVariables(1, "s")
    prog.AddLinearCost([1.0], 0.0, s)
    M = grasp.H @ basis
    A = np.block([[np.ones((1, 1)), np.zeros((1, d))], [np.zeros((M.shape[0], 1)), M]])
    prog.AddLorentzConeConstraint(A, np.concatenate([[0.0], grasp.H @ x0]), np.concatenate([s, z]))
    K = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    for i in range(n):
        Ki = K * np.array([[grasp.mu[i]], [1.0], [1.0]])
        prog.AddLorentzConeConstraint(Ki @ basis[3 * i : 3 * i + 3], Ki @ x0[3 * i : 3 * i + 3], z)
    tau0 = grasp.H @ x0
    prog.AddLinearConstraint(M, grasp.tau_min - tau0, grasp.tau_max - tau0, z)
    return prog, z, x0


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
        red = {"4_reduced": _reduced_program(grasp, sub, weight, sub.V_G, 4),
               "6_reduced": _reduced_program(grasp, sub, weight, sub.V_AI, 6)}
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
        methods.update({name: red_method(name, v[0]) for name, v in red.items()})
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


def _rtf_diagram(duration: float, with_controller: bool, fast: bool, u_const=None) -> float:
    """Real-time factor of the plant alone (constant torques ``u_const``) or plant + controller,
    no logger and no wrench source; the same scene and SAP settings as ``simulate``."""
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.primitives import ConstantVectorSource

    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.scene import make_grasp_scene

    gs = make_grasp_scene("paper_hand", time_step=1e-3, contact_approximation="sap", contact_model="point")
    builder, plant = gs.builder, gs.plant
    if with_controller:
        ctrl = builder.AddSystem(WholeHandGraspController(plant, gs.object_body, scene_graph=gs.scene_graph,
                                                          fast=fast))
        builder.Connect(plant.get_state_output_port(), ctrl.get_plant_state_input_port())
        builder.Connect(ctrl.get_actuation_output_port(), plant.get_actuation_input_port())
    else:
        src = builder.AddSystem(ConstantVectorSource(np.asarray(u_const, dtype=float)))
        builder.Connect(src.get_output_port(), plant.get_actuation_input_port())
    simulator = Simulator(gs.build())
    plant.SetPositions(plant.GetMyMutableContextFromRoot(simulator.get_mutable_context()), gs.q0)
    t0 = time.perf_counter()
    simulator.Initialize()
    simulator.AdvanceTo(duration)
    return duration / (time.perf_counter() - t0)


def _real_time_factor(duration: float, repeats: int = 1) -> dict:
    """(f) with ``repeats`` runs of each diagram, interleaved; the medians are reported (the
    machine's speed drifts between runs), all runs in ``*_runs``."""
    from drake_grasp.simulation import simulate

    logs, plant_only, plant_ctrl, plant_default = [], [], [], []
    for _ in range(repeats):
        logs.append(simulate("paper_hand", duration=duration, controller={"fast": True}, time_step=1e-3,
                             contact_approximation="sap"))
        u0 = np.array(logs[-1].tau[1]) if len(logs[-1].tau) > 1 else np.array(logs[-1].tau[0])
        plant_only.append(_rtf_diagram(duration, False, True, u0))
        plant_ctrl.append(_rtf_diagram(duration, True, True))
        plant_default.append(_rtf_diagram(duration, True, False))
    rtfs = [lg.summary()["real_time_factor"] for lg in logs]
    log = logs[int(np.argsort(rtfs)[len(rtfs) // 2])]  # the median run
    s = log.summary()
    keys = ("real_time_factor", "wall_time_s", "steps", "step_time_median_ms", "step_time_p95_ms",
            "kinematics_time_median_ms", "subspace_time_median_ms", "solve_time_median_ms", "max_drift_m",
            "solve_failures", "fallback_steps", "problems_used")
    out = {k: s[k] for k in keys if k in s}
    out["duration_s"] = duration
    out["controller_fast"] = True
    out["repeats"] = repeats
    out["real_time_factor_runs"] = rtfs
    # The floor and the parts: the plant alone holding the first command (no controller, no
    # logger), then plant + controller without simulate()'s logger and wrench source.
    out["plant_only_rtf"] = float(np.median(plant_only))
    out["plant_controller_rtf"] = float(np.median(plant_ctrl))
    out["plant_controller_default_rtf"] = float(np.median(plant_default))
    out["plant_only_rtf_runs"], out["plant_controller_rtf_runs"] = plant_only, plant_ctrl
    T = duration
    out["wall_s_per_sim_s"] = {
        "plant": 1.0 / out["plant_only_rtf"],
        "controller_fast": 1.0 / out["plant_controller_rtf"] - 1.0 / out["plant_only_rtf"],
        "logger": out["wall_time_s"] / T - 1.0 / out["plant_controller_rtf"],
    }
    return out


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
        rtf = _real_time_factor(0.2 if quick else 2.0, repeats=1 if quick else 3)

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
