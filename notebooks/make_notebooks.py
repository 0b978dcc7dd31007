# ruff: noqa: E501  (markdown tables)
"""Writes the tutorial notebooks of drake_grasp (without outputs).

    python notebooks/make_notebooks.py

Edit the cells here, not the .ipynb files, and re-run. Every notebook reads
``DRAKE_GRASP_TEST_MODE=1`` (set by ``tests/test_notebooks.py``) for shorter
runs and no Meshcat.
"""

from __future__ import annotations

from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent

SETUP = """\
import os

import numpy as np
import matplotlib.pyplot as plt

# Short runs and no Meshcat when the notebooks run as tests.
TEST_MODE = os.environ.get("DRAKE_GRASP_TEST_MODE", "0") == "1"
%matplotlib inline"""


def _nb(cells):
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"display_name": "Python 3", "language": "python", "name": "python3"}
    nb.metadata["language_info"] = {"name": "python"}
    nb.cells = [new_markdown_cell(c[3:]) if c.startswith("md:") else new_code_cell(c) for c in cells]
    for i, cell in enumerate(nb.cells):
        cell.id = f"cell-{i:02d}"  # stable ids: regenerating does not churn the diff
    return nb


# ---------------------------------------------------------------------------------------------------------------------
REPRODUCTION = [
    """md:# 1. Reproducing Section VI of the paper

"Force Analysis of Whole Hand Grasp by Multifingered Robotic Hand": a 4-finger hand (2 links, 2 joints per finger)
holds a sphere with 9 contacts, palm first. We rebuild the example, decompose the contact-force space into the four
subspaces, test (active) force closure, solve Problems 4, 5 and 6, and redraw Figs. 5-7.

**Conventions** (used everywhere in `drake_grasp`): `x_i = (t1, t2, n)` is the force the hand applies on the object
in contact frame i, with `n` pointing *into* the object; wrenches are `[torque; force]` in the world frame about the
object origin; equilibrium is `G x + w_ext = 0`; `tau = H x`.""",
    SETUP,
    """from drake_grasp import decompose, paper_example
from drake_grasp import figures as fg
from drake_grasp import report as rp

grasp, w_ext = paper_example(mu=1.0)
sub = decompose(grasp)
print("G", grasp.G.shape, "rank", sub.rank_G, "| H", grasp.H.shape, "rank", sub.rank_H)
print("spanning dims:", sub.dims, " (sum", sum(sub.dims.values()), ")")
print("strict dims:  ", sub.strict_dims, " (sum", sum(sub.strict_dims.values()), ")")
assert sub.dims["AI"] == 8 and sub.dims["PI"] == 13  # the paper's V_AI 27x8, V_PI 27x13""",
    """md:## The whole report

`paper_report` runs everything `drake-grasp demo` prints (without the simulation here; notebook 3 has it).""",
    """rep = rp.paper_report(1.0, quick=TEST_MODE, simulate=False)
print(rp.format_report(rep))""",
    """md:## Figs. 5, 6 and 7: cost and passive internal force per iteration

Drake returns only the final iterate of a solve. The traces are obtained by re-solving the same
`MathematicalProgram` with Clarabel's iteration cap `max_iter = k`, k = 0, 1, ..., K: Clarabel is deterministic, so
the capped solve stops at the k-th iterate of the full run, and Drake still hands back that iterate (status
`kIterationLimit`). The replay reproduces the uncapped solution exactly (`replay_error` below). Interior-point
iterates are not feasible until convergence: hollow markers are iterates outside a friction cone.""",
    """traces = rep["_objects"]["traces"]
for key, t in traces.items():
    print(f"Problem {key}: K = {t.converged_iterations}, replay error {t.replay_error:.1e} N, "
          f"feasible from k = {int(np.argmax(t.feasible()))}")
fg.plot_cost_traces(traces);""",
    """fg.plot_passive_traces(traces);""",
    """fg.plot_problem6_trace(traces);""",
    """md:## Where the forces go

Problem 4 (min ||tau||) holds the sphere with zero torque: the palm carries the weight as a passive force, and a large
passive internal force (4.2 N) is part of the solution. Problem 5 (W1 = 1, W2 = 10) and Problem 6 need 0.21 N·m
but no passive internal force: every normal force is produced actively.""",
    """objs = rep["_objects"]
fg.plot_contact_forces(objs["grasp"], objs["solutions"], objs["subspaces"]);""",
    """md:## The friction coefficient the paper does not state

The paper gives no mu. Active force closure (Proposition 2) holds above mu ≈ 0.539; with the weight and
|tau| <= 2 N·m, Problem 2 is feasible above mu ≈ 0.568. Near the threshold Problem 6 needs far more torque.""",
    """from drake_grasp import optimize_forces

mus = np.linspace(0.57, 1.5, 8 if TEST_MODE else 40)
cost6 = []
for mu in mus:
    g, w = paper_example(mu=float(mu))
    s = optimize_forces(g, w, problem=6)
    cost6.append(s.cost if s.success else np.nan)
print("thresholds:", rep["closure"]["mu_threshold"])
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(mus, cost6, "o-")
ax.axvline(rep["closure"]["mu_threshold"]["active_feasibility"], ls="--", color="0.5", label="Problem 2 threshold")
ax.set_xlabel("mu"); ax.set_ylabel("Problem 6 optimum ||tau|| [N·m]"); ax.legend(); ax.grid(alpha=0.3);""",
    """md:## Paper vs. this implementation

| quantity | paper | ours | why it differs |
|---|---|---|---|
| wrench order, normal | `G_i` in `[force; torque]`, outward normal, `t2 = -e_v` | `[torque; force]` (Drake's `SpatialForce`), inward normal | convention only: same physics, columns re-signed/re-ordered |
| equilibrium | writes both `Gx = -w0` (1) and `Gx = w0` (Problem 4, (14)) | `G x + w_ext = 0` everywhere | only the first is consistent with (10) `x0 = -G^+ w0` |
| `V_AI`, `V_PI` | 27×8, 27×13 | 27×8, 27×13 (`U_AO` 5, `U_PO` 1) | the paper's literal intersections have dims 0, 3, 1, 13 (sum 17 ≠ 27): projectors onto Ker G and Ker H do not commute. We take `U_PI = Ker G ∩ Ker H` and `U_AI` its complement in Ker G (and likewise for the object part), which spans and gives the paper's sizes |
| active force closure | yes | yes (margin 0.254 at mu = 1) | paper states no mu; ours holds for mu > 0.539 |
| Problem 2 feasibility | not quantified | mu > 0.568 (torque limit 2 N·m, m = 0.5 kg) | needs a finger design and torque limits the paper omits |
| Problem 4 | converges, large x_PI | ‖tau‖ = 0, ‖x_PI‖ = 4.23 N | same qualitative story (Fig. 6a) |
| Problems 5, 6 | same active force; x_PI → 0 | both 0.2081 N·m; ‖x_PI‖ ~ 1e-13; x agree to ~1e-9 N | same (Figs. 5b, 6b, 7) |
| iterations P4/P5/P6 | 5 / 9 / 4 | Clarabel 11 / 13 / 17 (P6 over z_AI: 9) | solver-specific stopping rules and tolerances; the reduced P6 (8 variables) does take fewer iterations than P5, as Remark 1 says |

The next cell prints our side of the table from the report so the numbers above stay checked.""",
    """p, c = rep["problems"], rep["closure"]
print(f"active closure margin {c['active_force_closure']['margin']:.3f}, thresholds {c['mu_threshold']}")
for k in ("4", "5", "6", "6z"):
    print(f"Problem {k}: cost {p[k]['cost']:.4g}, ||x_PI|| {p[k]['passive_internal_norm']:.3g} N, "
          f"{p[k]['iterations']} iterations")
assert abs(p["5"]["cost"] - p["6"]["cost"]) < 1e-6
assert p["4"]["passive_internal_norm"] > 1.0 and p["5"]["passive_internal_norm"] < 1e-6""",
]

# ---------------------------------------------------------------------------------------------------------------------
OWN_HAND = [
    """md:# 2. Your own hand: G and H from a URDF

`drake_grasp.plant` loads a hand and an object into a `MultibodyPlant`, finds the contacts with a signed-distance
query, and builds `G` (6×3n) and `H` (q×3n) from the kinematics. Here: the built-in `three_finger_hand` (3 fingers,
3 links each, a palm pad) holding a 0.3 kg cylinder. Any URDF/SDFormat file works the same way:
`make_grasp_scene("my_hand.urdf", object_body="my_object")`.""",
    SETUP,
    """from drake_grasp.scene import make_grasp_scene, models_dir

scene = make_grasp_scene("three_finger_hand")
context = scene.create_context()
grasp = scene.grasp(context)
print("model files in", models_dir())
print(f"{grasp.num_contacts} contacts, {grasp.num_actuators} actuators; G {grasp.G.shape}, H {grasp.H.shape}")
for c in grasp.contacts:
    print(f"  {c.name:<15} on {c.body_name:<15} p_WC = {np.round(c.p_WC, 4)}  n_W = {np.round(c.n_W, 3)}  "
          f"mu = {c.mu}")""",
    """md:## The weight, the subspaces and closure

The external wrench is the object's weight about its frame origin (in W). `analyze_grasp` gathers what
`drake-grasp analyze` prints.""",
    """from drake_grasp import decompose
from drake_grasp import figures as fg
from drake_grasp import report as rp
from drake_grasp.cli import _object_weight

w_ext = _object_weight(scene, context)
a = rp.analyze_grasp(grasp, w_ext, name="three_finger_hand / cylinder")
print(rp.format_analysis(a))
sub = decompose(grasp)
fg.plot_principal_angles(sub);""",
    """md:## Feasibility against a growing push, and the friction thresholds

Problem 2 asks whether the hand can *actively* hold the object against a wrench within its torque limits. Push
sideways with a growing force and watch the margin fall.""",
    """from drake_grasp import active_feasibility, mu_threshold

pushes = np.linspace(0.0, 6.0, 4 if TEST_MODE else 13)
margins = []
for f in pushes:
    w = w_ext + np.array([0, 0, 0, f, 0, 0])
    margins.append(active_feasibility(grasp, w, subspaces=sub).margin)
print("mu threshold, active closure:", mu_threshold(grasp, "active_closure", tol=1e-3))
print("mu threshold, Problem 2 with the weight:", mu_threshold(grasp, "active_feasibility", w_ext, tol=1e-3))
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(pushes, margins, "o-")
ax.axhline(0, color="0.4", lw=0.8)
ax.set_xlabel("push along +x [N]"); ax.set_ylabel("Problem 2 margin [N]"); ax.grid(alpha=0.3);""",
    """md:## Optimal forces

Problem 6 (active force only) and Problem 5 (penalized passive internal force) against the weight.""",
    """from drake_grasp import optimize_forces

sols = {p: optimize_forces(grasp, w_ext, problem=p, subspaces=sub) for p in (4, 5, 6)}
for p, s in sols.items():
    print(f"Problem {p}: {s.status}, ||tau|| = {np.linalg.norm(s.tau):.4f} N·m, ||x_PI|| = "
          f"{s.passive_internal_norm:.2e} N, max |f_t|/f_n = {s.cone_ratio.max():.3f}")
fg.plot_contact_forces(grasp, sols, sub);""",
]

# ---------------------------------------------------------------------------------------------------------------------
CONTROLLER = [
    """md:# 3. The controller in a simulated diagram

`WholeHandGraspController` re-solves Problem 6 every millisecond from the plant state and commands
`u = H x* + u_g`. `drake_grasp.simulation.simulate` wires it to the paper hand in a `MultibodyPlant` (SAP contact),
optionally pushes the object, and logs the contact forces the plant actually produces. Meshcat is optional and
skipped in test mode.""",
    SETUP,
    """from drake_grasp.simulation import simulate

meshcat = None
if not TEST_MODE:
    from pydrake.geometry import StartMeshcat
    meshcat = StartMeshcat()
duration = 0.3 if TEST_MODE else 2.0
log = simulate(scene="paper_hand", duration=duration, meshcat=meshcat)
summary = log.summary()
for k, v in summary.items():
    print(f"{k:<28} {v}")""",
    """md:## Contact forces, cone ratios and the passive part of the real forces

Solid lines are the forces the plant produces, dashed the controller's optimum. The difference splits into the four
subspaces at the current configuration; its U_PI part is force the hand never commanded and cannot change: the
whole hand grasp is statically indeterminate, and the contact compliance, not the controller, decides it.""",
    """from drake_grasp import figures as fg
from drake_grasp import report as rp

fg.plot_simulation(log);
print(rp.simulation_extras(log))""",
    """md:## A push on the object

A 2 N step push along +x, once known to the controller (it re-solves with weight + push) and once unknown (it keeps
assuming the weight only).""",
    """push = {"profile": "step", "force": [2.0, 0.0, 0.0], "start": 0.1 if TEST_MODE else 0.5}
runs = {}
for known in (True, False):
    runs[known] = simulate(scene="paper_hand", duration=duration, disturbance=push, known_disturbance=known)
    s = runs[known].summary()
    print(f"known={known}: max drift {s['max_drift_m']:.2e} m, max |tau| {s['max_abs_tau']:.3f} N·m, "
          f"max cone ratio {s['max_cone_ratio']:.3f}, solve failures {s['solve_failures']}")
fig, ax = plt.subplots(figsize=(7, 3.5))
for known, lg in runs.items():
    ax.plot(lg.times, 1e3 * lg.drift, label=f"push {'known' if known else 'unknown'} to the controller")
ax.axvline(push["start"], color="m", ls=":")
ax.set_xlabel("time [s]"); ax.set_ylabel("object drift [mm]"); ax.legend(); ax.grid(alpha=0.3);""",
    """fg.plot_simulation(runs[True]);""",
    """md:## How much of the real force is passive internal?

The energy share of `x_sim - x_opt` in each subspace over the run (`summary()["diff_energy_fractions"]`).""",
    """for known, lg in runs.items():
    fr = lg.summary()["diff_energy_fractions"]
    print(f"known={known}: " + ", ".join(f"{k} {v:.3f}" for k, v in fr.items()))
fig, ax = plt.subplots(figsize=(7, 3.2))
lg = runs[True]
ax.plot(lg.times, lg.diff_norms["PI"], label="||(x_sim - x_opt)_PI||")
ax.plot(lg.times, lg.diff_norms["AI"], label="||(x_sim - x_opt)_AI||")
ax.set_ylim(0, 1.2 * max(lg.diff_norms["PI"][lg.times > 0.01].max(), 1e-9))
ax.set_xlabel("time [s]"); ax.set_ylabel("[N]"); ax.legend(); ax.grid(alpha=0.3);""",
]

# ---------------------------------------------------------------------------------------------------------------------
SOLVERS = [
    """md:# 4. Solver comparison

Problems 4, 5 and 6 on the paper's example under Clarabel, SCS and CSDP, with the friction cones written as Lorentz
cones or as the paper's 2×2 LMIs (eq. (3)). Drake hands 2×2 LMIs to Clarabel and SCS as size-3 second-order cones,
so only CSDP solves a real SDP. The objective deviation is measured against Clarabel with Lorentz cones.""",
    SETUP,
    """from drake_grasp import available_solvers
from drake_grasp import report as rp

print("available:", available_solvers())
cmp = rp.solver_comparison(solvers=["clarabel", "scs"] if TEST_MODE else None)
print(rp.format_solver_comparison(cmp))
assert all(v < 1e-5 for v in cmp["max_deviation"].values())""",
    """rows = [r for r in cmp["rows"] if r.get("success")]
labels = [f"{r['solver']}\\n{r['cone']}\\nP{r['problem']}" for r in rows]
fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
axes[0].bar(range(len(rows)), [1e3 * r["solve_time"] for r in rows], color="C0")
axes[0].set_yscale("log"); axes[0].set_ylabel("Solve wall time [ms]")
axes[1].bar(range(len(rows)), [max(r["deviation"], 1e-16) for r in rows], color="C3")
axes[1].set_yscale("log"); axes[1].set_ylabel("|cost - Clarabel-Lorentz|")
axes[1].set_xticks(range(len(rows))); axes[1].set_xticklabels(labels, fontsize=7)
for ax in axes:
    ax.grid(axis="y", alpha=0.3)
fig.tight_layout()""",
    """md:## Iterations, and the paper's reduced Problem 6

Iteration counts are a property of the solver and its stopping rule, not of the problem: Clarabel takes 11/13/17 on
Problems 4/5/6 (the paper's solver: 5/9/4). Writing Problem 6 over `z_AI` (8 variables, as the paper does) instead of
over `x` with `V_PI^T x = 0` gives the same optimum in fewer Clarabel iterations, which is the paper's Remark 1.""",
    """from drake_grasp import optimize_forces, paper_example
from drake_grasp import figures as fg
from drake_grasp.traces import iteration_trace, solve_problem6_reduced

grasp, w_ext = paper_example(1.0)
for p in (4, 5, 6):
    s = optimize_forces(grasp, w_ext, problem=p)
    print(f"Problem {p} over x: {s.iterations} iterations, cost {s.cost:.6g}")
red = solve_problem6_reduced(grasp, w_ext)
print(f"Problem 6 over z_AI ({red['num_variables']} variables): {red['iterations']} iterations, "
      f"cost {red['cost']:.6g}")
t6 = iteration_trace(grasp, w_ext, 6)
t6z = iteration_trace(grasp, w_ext, "6z")
fg.plot_problem6_trace({"6": t6, "6z": t6z});""",
]

NOTEBOOKS = {
    "01_paper_reproduction.ipynb": REPRODUCTION,
    "02_your_own_hand.ipynb": OWN_HAND,
    "03_controller_simulation.ipynb": CONTROLLER,
    "04_solver_comparison.ipynb": SOLVERS,
}


def main(out_dir: Path = HERE) -> list[Path]:
    """Writes the notebooks; returns their paths."""
    paths = []
    for name, cells in NOTEBOOKS.items():
        nb = _nb(cells)
        nbformat.validate(nb)
        path = Path(out_dir) / name
        nbformat.write(nb, path)
        paths.append(path)
    return paths


if __name__ == "__main__":
    for p in main():
        print(p)
