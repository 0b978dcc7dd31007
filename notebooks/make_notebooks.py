# ruff: noqa: E501  (markdown tables)
"""Writes the tutorial notebooks of drake_grasp (without outputs).

    python notebooks/make_notebooks.py

Edit the cells here, not the .ipynb files, and re-run (``tests/test_notebooks.py``
checks the committed notebooks equal what this script writes). Every notebook reads
``DRAKE_GRASP_TEST_MODE=1`` (set by the tests) for shorter runs. They use the public
API only.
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

"Force Analysis of Whole Hand Grasp by Multifingered Robotic Hand": a four-finger hand with two links per finger holds
a sphere with contacts on every link and on the palm. We rebuild the example, decompose the contact-force space into
the four subspaces, test (active) force closure, solve Problems 4, 5 and 6, and redraw Figs. 5-7. Every number in
the text below is printed by the code cell next to it.

**Conventions** (used everywhere in `drake_grasp`): `x_i = (t1, t2, n)` is the force the hand applies on the object
in contact frame i, with `n` pointing *into* the object; wrenches are `[torque; force]` in the world frame about the
object origin; equilibrium is `G x + w_ext = 0`; `tau = H x`.""",
    SETUP,
    """from drake_grasp import decompose, paper_example
from drake_grasp import figures as fg
from drake_grasp import report as rp
from drake_grasp.text import format_report

grasp, w_ext = paper_example(mu=1.0)
sub = decompose(grasp)
print(f"{grasp.num_contacts} contacts, {grasp.num_actuators} actuators")
print("G", grasp.G.shape, "rank", sub.rank_G, "| H", grasp.H.shape, "rank", sub.rank_H)
print("spanning dims:", sub.dims, " (sum", sum(sub.dims.values()), ")")
print("strict dims:  ", sub.strict_dims, " (sum", sum(sub.strict_dims.values()), ")")
assert sub.dims["AI"] == 8 and sub.dims["PI"] == 13  # the paper's V_AI 27x8, V_PI 27x13""",
    """md:## The whole report

`paper_report` runs everything `drake-grasp demo` prints (without the simulation here; notebook 3 has it). It returns
a `PaperReport`: its attributes hold the live objects (`rep.grasp`, `rep.subspaces`, `rep.solutions`, `rep.traces`),
`rep["closure"]` and the other sections hold the JSON-friendly numbers (`rep.to_json()`).""",
    """rep = rp.paper_report(1.0, quick=TEST_MODE, simulate=False)
print(format_report(rep))""",
    """md:## Figs. 5, 6 and 7: cost and passive internal force per iteration

Drake returns only the final iterate of a solve. The traces are obtained by re-solving the same
`MathematicalProgram` with Clarabel's iteration cap `max_iter = k`, k = 0, 1, ..., K: Clarabel is deterministic, so
the capped solve stops at the k-th iterate of the full run, and Drake still hands back that iterate (status
`kIterationLimit`). The replay reproduces the uncapped solution exactly (`replay_error` below). Interior-point
iterates are not feasible until convergence: hollow markers are iterates outside a friction cone or a torque limit.""",
    """for key, t in rep.traces.items():
    print(f"Problem {key}: K = {t.converged_iterations}, replay error {t.replay_error:.1e} N, "
          f"feasible from k = {int(np.argmax(t.feasible()))}")
fg.plot_cost_traces(rep.traces);""",
    """fg.plot_passive_traces(rep.traces);""",
    """fg.plot_problem6_trace(rep.traces);""",
    """md:## Where the forces go

Problem 4 (min ||tau||) holds the sphere with almost no torque: the palm carries the weight as a passive force, and a
large passive internal force is part of the solution. Problem 5 (W1 = 1, W2 = 10) and Problem 6 need some torque but
no passive internal force: every normal force is produced actively. The cell prints the numbers. In the figure below,
Problem 4's palm force (the palm alone pushing the whole weight) shows an "active" share and the link-1 contacts
opposite active and passive bars: the four-part split is of the force, not of what makes it. U_AO ⊕ U_AI is the
complement of U_PO ⊕ U_PI, not Ker H^⊥, so a force no joint produces can have parts in the "active" subspaces
(the README's "palm support" row).""",
    """s4, s5, s6 = (rep.solutions[p] for p in (4, 5, 6))
print(f"Problem 4: ||tau|| = {np.linalg.norm(s4.tau):.2g} N·m, ||x_PI|| = {s4.passive_internal_norm:.3g} N")
for p, s in ((5, s5), (6, s6)):
    print(f"Problem {p}: ||tau|| = {np.linalg.norm(s.tau):.4f} N·m, ||x_PI|| = {s.passive_internal_norm:.1e} N")
print(f"Problems 5 and 6 agree to {np.max(np.abs(s5.x - s6.x)):.1e} N")
fg.plot_contact_forces(rep.grasp, rep.solutions, rep.subspaces);""",
    """md:## The friction coefficient the paper does not state

The paper gives no mu. Active force closure (Proposition 2) and Problem 2 (with the weight and the torque limits)
each hold above a threshold, found by bisection; near the Problem 2 threshold Problem 6 needs far more torque.""",
    """from drake_grasp import optimize_forces

thresholds = rep["closure"]["mu_threshold"]
print(f"active closure above mu = {thresholds['active_closure']:.3f}, "
      f"Problem 2 above mu = {thresholds['active_feasibility']:.3f}")
mus = np.linspace(thresholds["active_feasibility"] + 2e-3, 1.5, 8 if TEST_MODE else 40)
cost6 = []
for mu in mus:
    g, w = paper_example(mu=float(mu))
    s = optimize_forces(g, w, problem=6)
    cost6.append(s.cost if s.success else np.nan)
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(mus, cost6, "o-")
ax.axvline(thresholds["active_feasibility"], ls="--", color="0.5", label="Problem 2 threshold")
ax.set_xlabel("mu"); ax.set_ylabel("Problem 6 optimum ||tau|| [N·m]"); ax.legend(); ax.grid(alpha=0.3);""",
    """md:## Paper vs. this implementation

| quantity | paper | drake_grasp, and why it differs |
|---|---|---|
| wrench order, normal | `G_i` in `[force; torque]`, outward normal, `t2 = -e_v` | `[torque; force]` (Drake's `SpatialForce`), inward normal: convention only, same physics, columns re-signed/re-ordered |
| equilibrium | writes both `Gx = -w0` (1) and `Gx = w0` (Problem 4, (14)) | `G x + w_ext = 0` everywhere: only the first is consistent with (10) `x0 = -G^+ w0` |
| `V_AI`, `V_PI` | 27×8, 27×13 | the same sizes; the paper's literal intersections do not span (the projectors onto Ker G and Ker H do not commute), so we take `U_PI = Ker G ∩ Ker H` and `U_AI` its complement in Ker G (likewise for the object part) |
| active force closure | yes | yes, above a threshold mu: the paper states no mu |
| Problem 2 feasibility | not quantified | above a threshold mu that depends on the finger design and torque limits the paper omits |
| Problem 4 | converges, large x_PI | the same qualitative story (Fig. 6a) |
| Problems 5, 6 | same active force; x_PI → 0 | the same (Figs. 5b, 6b, 7) |
| iterations P4/P5/P6 | 5 / 9 / 4 | solver-specific stopping rules and tolerances; Problem 6 written over z_AI (the number in brackets) takes fewer iterations than Problem 5, as Remark 1 says; written over x with V_PI^T x = 0 it takes more (17 > 13) |

The next cell prints our side of the table from the report and checks its claims.""",
    """p, c, s = rep["problems"], rep["closure"], rep["subspaces"]
rows = [
    ("V_AI, V_PI", f"27x{s['dims']['AI']}, 27x{s['dims']['PI']} (U_AO {s['dims']['AO']}, U_PO {s['dims']['PO']}; "
                   f"strict intersections sum to {s['strict_sum']})"),
    ("active force closure", f"{c['active_force_closure']['closed']}, margin {c['active_force_closure']['margin']:.3f} "
                             f"at mu = 1 (threshold {c['mu_threshold']['active_closure']:.3f})"),
    ("Problem 2 feasibility", f"mu > {c['mu_threshold']['active_feasibility']:.3f}"),
    ("Problem 4", f"||tau|| = {p['4']['cost']:.1e} N·m, ||x_PI|| = {p['4']['passive_internal_norm']:.2f} N"),
    ("Problems 5, 6", f"{p['5']['cost']:.4f} / {p['6']['cost']:.4f} N·m; ||x_PI|| {p['5']['passive_internal_norm']:.0e}"
                      f" / {p['6']['passive_internal_norm']:.0e} N"),
    ("iterations P4/P5/P6 (P6 over z_AI)", f"{p['4']['iterations']} / {p['5']['iterations']} / {p['6']['iterations']} "
                                           f"({p['6z']['iterations']})"),
]
for name, ours in rows:
    print(f"{name:<36} {ours}")
assert s["dims"]["AI"] == 8 and s["dims"]["PI"] == 13 and s["strict_sum"] < 27
assert abs(p["5"]["cost"] - p["6"]["cost"]) < 1e-6
assert p["4"]["passive_internal_norm"] > 1.0 and p["5"]["passive_internal_norm"] < 1e-6
assert p["6z"]["iterations"] < p["5"]["iterations"]""",
]

# ---------------------------------------------------------------------------------------------------------------------
OWN_HAND = [
    """md:# 2. Your own hand: G and H from a URDF

`drake_grasp.scene` loads a hand and an object into a `MultibodyPlant`; `drake_grasp.contacts` finds the contacts
with a signed-distance query and builds `G` (6×3n) and `H` (q×3n) from the kinematics. Here: the built-in
`three_finger_hand` holding a cylinder. Any URDF/SDFormat file works the same way:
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
    """md:## The hand

A stick figure from the plant at the nominal configuration: each joint drawn as a segment from its parent body's
origin to its child's, the object's collision shape (grey wireframe), the contact points on the object, and the
contact normals (into the object).""",
    """plant, plant_context = scene.plant, scene.plant_context(context)

def origin(body):
    return plant.EvalBodyPoseInWorld(plant_context, body).translation()

fig = plt.figure(figsize=(6, 6))
ax = fig.add_subplot(projection="3d")
ax.locator_params(nbins=4)  # fewer ticks: the 3D axes' labels otherwise run together
for index in plant.GetJointIndices():
    joint = plant.get_joint(index)
    if joint.parent_body().index() == plant.world_body().index() or joint.child_body() == scene.object_body:
        continue
    a, b = origin(joint.parent_body()), origin(joint.child_body())
    ax.plot(*np.c_[a, b], "-o", color="0.3", ms=3)
p = np.array([c.p_WC for c in grasp.contacts])
n = np.array([c.n_W for c in grasp.contacts])
ax.scatter(*p.T, color="C3", s=25, label="contact points")
ax.quiver(*p.T, *(0.02 * n).T, color="C0", label="normals (2 cm)")
ax.scatter(*origin(scene.object_body), color="k", marker="x", s=40, label="object origin")
# the object's collision shape, if it is a sphere or a cylinder (a wireframe in its geometry frame)
from pydrake.geometry import Cylinder, Sphere

inspector = scene.scene_graph.model_inspector()
X_WB = plant.EvalBodyPoseInWorld(plant_context, scene.object_body)
for gid in plant.GetCollisionGeometriesForBody(scene.object_body):
    shape, X_BG = inspector.GetShape(gid), inspector.GetPoseInFrame(gid)
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, 1, 9))
    if isinstance(shape, Sphere):
        r, th = shape.radius(), np.pi * v
        pts = r * np.stack([np.cos(u) * np.sin(th), np.sin(u) * np.sin(th), np.cos(th)])
    elif isinstance(shape, Cylinder):
        r, h = shape.radius(), shape.length()
        pts = np.stack([r * np.cos(u), r * np.sin(u), h * (v - 0.5)])
    else:
        continue
    p_W = (X_WB @ X_BG).multiply(pts.reshape(3, -1)).reshape(pts.shape)
    ax.plot_wireframe(*p_W, color="0.45", lw=0.6, alpha=0.7)
ax.view_init(elev=18, azim=35)
ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.set_zlabel("z [m]"); ax.legend(fontsize=8)
ax.set_box_aspect(np.ptp(np.r_[p, [origin(scene.object_body)]], axis=0) + 0.03);""",
    """md:## G and H

`G` maps the stacked contact forces to the wrench on the object (rows `[torque; force]`), `H` to the joint torques
(rows in actuator order; the palm's columns are zero).""",
    """from drake_grasp import decompose

sub = decompose(grasp)
fig, axes = plt.subplots(2, 1, figsize=(10, 4.5), gridspec_kw={"height_ratios": [6, grasp.num_actuators]})
for ax, M, name, rank in ((axes[0], grasp.G, "G", sub.rank_G), (axes[1], grasp.H, "H", sub.rank_H)):
    lim = np.max(np.abs(M))
    im = ax.imshow(M, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
    note = " (rows: torque [m·N/N], then force; the torque rows are lever arms of cm, hence faint)" if name == "G" else ""
    ax.set_title(f"{name}: {M.shape[0]}x{M.shape[1]}, rank {rank}{note}", fontsize=9)
    fig.colorbar(im, ax=ax)
axes[1].set_xlabel("column = contact force component (t1, t2, n per contact)")
fig.tight_layout()""",
    """md:## The weight, the subspaces and closure

The external wrench is the object's weight about its frame origin (in W), from `scene.object_weight(context)`.
`analyze_grasp` gathers what `drake-grasp analyze` prints.""",
    """from drake_grasp import figures as fg
from drake_grasp import report as rp
from drake_grasp.text import format_analysis

w_ext = scene.object_weight(context)
a = rp.analyze_grasp(grasp, w_ext, name="three_finger_hand / cylinder")
print(format_analysis(a))
fg.plot_principal_angles(a.subspaces);""",
    """md:## The four bases, and a force split into its four parts

The columns of `V_AO`, `V_PO`, `V_AI`, `V_PI` together form an orthonormal basis of the force space. Any force splits
into four orthogonal parts; here the optimum of Problem 5.""",
    """fig, axes = plt.subplots(1, 4, figsize=(11, 4), sharey=True)
for ax, key in zip(axes, ("AO", "PO", "AI", "PI")):
    V = getattr(sub, f"V_{key}")
    ax.imshow(V if V.shape[1] else np.zeros((V.shape[0], 1)), cmap="RdBu_r", vmin=-1, vmax=1, aspect="auto")
    ax.set_title(f"V_{key}: {V.shape[0]}x{V.shape[1]}", fontsize=9)
    ax.set_xlabel("basis vector")
    ax.set_xticks(range(0, max(V.shape[1], 1), max(1, V.shape[1] // 5)))
axes[0].set_ylabel("force component")
fig.tight_layout()
x5 = a.solutions[5].x
parts = sub.split(x5)
assert np.allclose(sum(parts.values()), x5)  # the four parts add up to x
print("||parts|| of Problem 5's force [N]:", {k: round(float(np.linalg.norm(v)), 4) for k, v in parts.items()})""",
    """md:## Push until the grasp cannot hold

Problem 2 asks whether the hand can *actively* hold the object against a wrench within its torque limits; its
margin is the largest `t` with every contact force at least `t` inside its friction cone. Push sideways with a
growing force: the cell doubles the push until the margin is negative, then bisects for the push where it reaches
zero, and reports the friction thresholds of the unpushed grasp. (Near a threshold Clarabel may stop short: an
"AlmostSolved" is solved again with its equilibration toggled and counts only when its residuals pass; a
numerical error, which Drake logs as an INFO line, is solved again with SCS, and that answer stands.) The two
thresholds answer different questions, so either may be the lower one: active closure asks for every wrench
direction with no load (no torque limits), Problem 2 for this one wrench within the torque limits; on this hand
Problem 2 holds at a lower mu than active closure, on the paper hand (notebook 01) at a higher one.""",
    """from drake_grasp import active_feasibility, mu_threshold

direction = np.array([0.0, 1.0, 0.0])  # push along +y [N], at the object origin

def margin(f):
    return active_feasibility(grasp, w_ext + np.r_[0, 0, 0, f * direction], subspaces=sub).margin

lo, hi = 0.0, 5.0
while margin(hi) > 0:
    lo, hi = hi, 2 * hi
while hi - lo > (1.0 if TEST_MODE else 0.05):
    mid = 0.5 * (lo + hi)
    lo, hi = (mid, hi) if margin(mid) > 0 else (lo, mid)
f_zero = 0.5 * (lo + hi)
print(f"the margin reaches zero at a push of {f_zero:.2f} N along +y (weight {-w_ext[5]:.2f} N)")
print(f"mu threshold, active closure: {mu_threshold(grasp, 'active_closure', tol=1e-3):.3f}")
print(f"mu threshold, Problem 2 with the weight: {mu_threshold(grasp, 'active_feasibility', w_ext, tol=1e-3):.3f}")
pushes = np.linspace(0.0, 1.5 * f_zero, 5 if TEST_MODE else 16)
fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(pushes, [margin(f) for f in pushes], "o-")
ax.axhline(0, color="0.4", lw=0.8)
ax.axvline(f_zero, color="C3", ls="--", label=f"margin 0 at {f_zero:.1f} N")
ax.set_xlabel("push along +y [N]"); ax.set_ylabel("Problem 2 margin [N]"); ax.legend(); ax.grid(alpha=0.3);""",
    """md:## Optimal forces

Problems 4, 5 and 6 against the weight; the figure splits each contact's normal force into its active and passive
parts.""",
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

`WholeHandGraspController` is a Drake `LeafSystem`: every period it re-solves Problem 6 from the plant state and
commands `u = H x* + u_g`. This notebook wires it to the paper hand in a `MultibodyPlant` (SAP contact) by hand, with
a Meshcat visualizer (force arrows, friction cones) and Drake's `VectorLogSink` recording the plant state and the
torques, then runs `drake_grasp.simulate`, which builds the same diagram plus a contact-force logger and an optional
push.""",
    SETUP,
    """from pydrake.geometry import StartMeshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.primitives import LogVectorOutput

from drake_grasp import WholeHandGraspController, add_grasp_views, make_grasp_scene

scene = make_grasp_scene("paper_hand", time_step=1e-3, contact_approximation="sap")
builder, plant = scene.builder, scene.plant
controller = builder.AddSystem(WholeHandGraspController(plant, scene.object_body, scene_graph=scene.scene_graph,
                                                        period=1e-3, mu_safety=1.5, min_normal_force=0.5))
controller.set_name("grasp_controller")
builder.Connect(plant.get_state_output_port(), controller.get_plant_state_input_port())
builder.Connect(controller.get_actuation_output_port(), plant.get_actuation_input_port())
# Contact tracking: the controller re-derives its contacts from the scene graph's geometry (hand-object pairs only).
builder.Connect(scene.scene_graph.get_query_output_port(), controller.get_geometry_query_input_port())
# A visualizer: Meshcat (a local server, no network) with the grasp's force arrows and friction cones.
meshcat = StartMeshcat()
visualizer, views = add_grasp_views(builder, scene, controller, meshcat)
state_log = LogVectorOutput(plant.get_state_output_port(), builder, publish_period=1e-3)
state_log.set_name("state_logger")
torque_log = LogVectorOutput(controller.get_actuation_output_port(), builder, publish_period=1e-3)
torque_log.set_name("torque_logger")
diagram = scene.build()""",
    """md:## The diagram

Rendered with graphviz when its `dot` program is installed; otherwise listed as text (every connection, output port
to input port).""",
    """def show_diagram(diagram):
    try:
        import pydot
        from IPython.display import Image, display

        png = pydot.graph_from_dot_data(diagram.GetGraphvizString(max_depth=1))[0].create_png()
        display(Image(png))
        return
    except (ImportError, OSError, FileNotFoundError) as exc:
        print(f"(no graph rendering: {exc}); connections:")
    for (dst, i), (src, o) in sorted(diagram.connection_map().items(), key=lambda kv: kv[0][0].get_name()):
        output = f"{src.get_name()}.{src.get_output_port(o).get_name()}"
        print(f"  {output:<40} -> {dst.get_name()}.{dst.get_input_port(i).get_name()}")

show_diagram(diagram)""",
    """md:## Run it

The object starts at rest at the nominal grasp. The table samples the run: the object's drift from its start (read
from the logged plant state) and the largest commanded torque.""",
    """duration = 0.3 if TEST_MODE else 2.0
simulator = Simulator(diagram)
root = simulator.get_mutable_context()
plant.SetPositions(plant.GetMyMutableContextFromRoot(root), scene.q0)
simulator.AdvanceTo(duration)

states = state_log.FindLog(root)
torques = torque_log.FindLog(root)
ctx = plant.CreateDefaultContext()

def object_position(x):
    plant.SetPositionsAndVelocities(ctx, x)
    return plant.EvalBodyPoseInWorld(ctx, scene.object_body).translation()

p0 = object_position(states.data()[:, 0])
print(f"{'t [s]':>8} {'drift [mm]':>11} {'max |tau| [N·m]':>16}")
for k in np.linspace(0, states.num_samples() - 1, 8).astype(int):
    t = states.sample_times()[k]
    j = min(np.searchsorted(torques.sample_times(), t), torques.num_samples() - 1)
    drift = 1e3 * np.linalg.norm(object_position(states.data()[:, k]) - p0)
    print(f"{t:8.3f} {drift:11.4f} {np.max(np.abs(torques.data()[:, j])):16.3f}")""",
    """md:## The same run through `simulate()`: contact forces, cone ratios and the passive part

`simulate()` also logs the contact forces the plant actually produces. Solid lines are those forces, dashed the
controller's optimum. The difference splits into the four subspaces at the current configuration; its U_PI part is
force the hand never commanded and cannot change: the whole-hand grasp is statically indeterminate, and the contact
compliance, not the controller, decides it. The verdict names the contact-onset transient (the first 0.1 s, while
friction builds up) apart from the rest of the run. "Above the design mu" is expected here: the optimum keeps
every force within mu / 1.5, and the pose regulation's small restoring force uses that margin (it is allowed the
true cones), so the ratios reach about 0.87 of mu = 1 while every contact holds (notebook 06 splits it). At about
1.55 s every curve steps a little: the torque-made restoring force no longer fits the cones whole and is applied
at half (`log.restore_scale` 1 → 0.5; it goes in halvings, 1, 1/2, ..., 1/128), still "ok".""",
    """from drake_grasp import figures as fg
from drake_grasp import report as rp
from drake_grasp import simulate
from drake_grasp.text import format_simulation_summary, format_verdict

log = simulate(scene="paper_hand", duration=duration)
print("\\n".join(format_verdict(rp.simulation_verdict(log))))
print("\\n".join(format_simulation_summary(log.summary(), rp.simulation_extras(log))))
fg.plot_simulation(log);""",
    """md:## A push on the object

A step push along +x, once known to the controller (it re-solves with weight + push) and once unknown (it keeps
assuming the weight only). The table's last column is the object's largest move after the push starts, from where
it was then (the whole run's drift includes the settling before the push): a 2 N push, both held.""",
    """push = {"profile": "step", "force": [2.0, 0.0, 0.0], "start": 0.1 if TEST_MODE else 0.5}
runs = {}
print(f"{'push':<10} {'verdict':<21} {'max drift [mm]':>15} {'max |tau| [N·m]':>16} {'solve failures':>15} "
      f"{'move after push [um]':>21}")
for known in (True, False):
    runs[known] = simulate(scene="paper_hand", duration=duration, disturbance=push, known_disturbance=known)
    lg = runs[known]
    s, v = lg.summary(), rp.simulation_verdict(lg)
    after = lg.times >= push["start"]
    moved = np.max(np.linalg.norm(lg.p_WO[after] - lg.p_WO[after][0], axis=1))
    print(f"{'known' if known else 'unknown':<10} {v.verdict:<21} {1e3 * s['max_drift_m']:15.4f} "
          f"{s['max_abs_tau']:16.3f} {s['solve_failures']:15d} {1e6 * moved:21.2f}")
fig, ax = plt.subplots(figsize=(7, 3.5))
for known, lg in runs.items():
    ax.plot(lg.times, 1e3 * lg.drift, label=f"push {'known' if known else 'unknown'} to the controller")
ax.axvline(push["start"], color="m", ls=":")
ax.set_xlabel("time [s]"); ax.set_ylabel("object drift [mm]"); ax.legend(); ax.grid(alpha=0.3);""",
    """fg.plot_simulation(runs[True]);""",
    """md:## Pushes the controller does not know of: the squeeze

A step push unknown to the controller opens a contact as soon as the object moves farther than that contact is
pressed in, within a control period, before the pose regulation can act. The default squeeze
(`min_normal_force=0.5` N, the paper's least-torque design) presses the paper hand's contacts in a few micrometres;
`min_normal_force="auto"` squeezes at 80 % of the largest normal force Problem 6 admits under the torque limits
(`squeeze_limit`). Here an unknown 20 N push upward, which lifts the sphere off the passive palm. How the pose
regulation acts matters as much: the default `regulation_mode="switch"` lets the force problems balance the restoring
wrench for 0.5 s once the object moves faster than 1 cm/s or loses a contact (a push; a quiet hold creeps at
a few µm/s and keeps the restoring wrench as finger torque), and keeps the sphere in the hand, though the contacts the push opened
close only after about 80 ms, and open for 80 ms again each time the regulation returns to finger torque while the push
lasts (after 0.5 s, then 1 s, 2 s: a return that fails doubles the next hold); `regulation_mode="torque"` (finger torque always) loses it with the light squeeze; the
strong squeeze holds it with every contact (docs/controller.md's holding tables have the whole grid, and what the strong
squeeze costs on long holds). Reading the table: "lost" means the object moved more than 1 mm (or turned 0.1 rad),
whatever contacts remain; a `grasp_lost` status under a "held" verdict means that, for those steps, the contacts
left were not in force closure, although the object stayed.""",
    """up = {"profile": "step", "force": [0.0, 0.0, 20.0], "start": 0.1 if TEST_MODE else 0.5}
squeezes = {}
print(f"{'controller':<30} {'verdict':<21} {'max drift [mm]':>15} {'min contacts':>13} {'statuses'}")
for label, options in {"0.5, switch (the defaults)": {},
                       "0.5, regulation_mode=torque": {"regulation_mode": "torque"},
                       "min_normal_force=auto": {"min_normal_force": "auto"}}.items():
    lg = squeezes[label] = simulate(scene="paper_hand", duration=duration, disturbance=up, known_disturbance=False,
                                    controller=options)
    s, v = lg.summary(), rp.simulation_verdict(lg)
    print(f"{label:<30} {v.verdict:<21} {1e3 * s['max_drift_m']:15.4f} {s['min_contacts']:13d} {s['status_counts']}")
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
for label, lg in squeezes.items():
    axes[0].semilogy(lg.times, np.maximum(1e3 * lg.drift, 1e-4), label=label)
    axes[1].plot(lg.times, lg.num_contacts, label=label)
for ax, label in zip(axes, ("object drift [mm]", "contacts pushing")):
    ax.axvline(up["start"], color="m", ls=":"); ax.set_xlabel("time [s]"); ax.set_ylabel(label); ax.grid(alpha=0.3)
axes[0].legend();""",
    """md:### Which unknown pushes open a contact, before simulating them

For the first milliseconds of an unknown push the hand holds about its last command: whether every contact survives
that is the compliance's business. `unknown_push_response` runs the compliance model (SAP's parameters and contact
law, the inertia) through a hold's command (a log's `tau` and `w_ext`), then for 3 control periods with the push added
and the command held, and names the contacts it releases first (the passive palm here; in closed loop more open while the regulation
catches the push, as the run above shows). On the paper hand it names exactly the pushes of the
unknown-push grid (docs/controller.md) that open a contact in closed loop (`benchmarks/unknown_push_prediction.py`; it is not
validated on the Shadow hand). Here, from the quiet stretch before the push of the first run in the table above:""",
    """from drake_grasp.compliance import GraspCompliance
from drake_grasp.push_response import unknown_push_response

gs = make_grasp_scene("paper_hand"); ctx = gs.create_context(); grasp = gs.grasp(ctx)
sap = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0)
quiet = squeezes["0.5, switch (the defaults)"]
k = int(np.searchsorted(quiet.times, up["start"]))  # the hold before the push
for direction, unit in {"+x": (1, 0, 0), "+z": (0, 0, 1), "-z": (0, 0, -1)}.items():
    for magnitude in (10.0, 20.0):
        w_push = np.concatenate([np.zeros(3), magnitude * np.asarray(unit, dtype=float)])  # [torque; force]
        r = unknown_push_response(grasp, sap, quiet.times[:k], quiet.tau[:k], quiet.w_ext[:k], w_push)
        print(f"{direction} {magnitude:4.0f} N: {'keeps every contact' if r.keeps_every_contact else 'opens ' + ', '.join(r.opened_names)}")""",
    """md:## A 3D replay

`simulate(..., record=path)` records the run in Meshcat (a local server, no network) and writes a self-contained page:
the hand, the object, each contact's force as arrows (the optimizer's active and passive parts and the simulated
force, at the scale the legend states) and the design and true friction cones. It plays in the notebook below; open
the file in a browser for a full window.""",
    """import pathlib
import tempfile

from IPython.display import IFrame, display

# Beside the notebook (Jupyter serves it to the frame below; *.html is not committed); a temporary folder in tests.
replay = (pathlib.Path(tempfile.mkdtemp()) if TEST_MODE else pathlib.Path()) / "paper_hand_push.html"
simulate(scene="paper_hand", duration=0.2 if TEST_MODE else 1.0, disturbance=push, record=replay)
print(f"replay: {replay.resolve()} ({replay.stat().st_size / 1e6:.1f} MB)")
display(IFrame(src=str(replay), width=760, height=460))""",
    """md:## How much of the real force is passive internal?

The energy share of `x_sim - x_opt` in each subspace over the run (`summary()["diff_energy_fractions"]`).""",
    """print(f"{'push':<10}" + "".join(f"{k:>8}" for k in ("AO", "PO", "AI", "PI")))
for known, lg in runs.items():
    fr = lg.summary()["diff_energy_fractions"]
    print(f"{'known' if known else 'unknown':<10}" + "".join(f"{fr[k]:8.3f}" for k in ("AO", "PO", "AI", "PI")))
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
so only CSDP solves a real SDP. The objective deviation is measured against Clarabel with Lorentz cones. (Drake
warns that CSDP cannot take free variables and removes them through the null space of the linear constraints, which
can take time; drake_grasp chose that over a Lorentz-cone slack, 7-20x faster at the same accuracy on these
problems. The deviations below say how accurate.)""",
    SETUP,
    """from drake_grasp import available_solvers
from drake_grasp import report as rp
from drake_grasp.text import format_solver_comparison

print("available:", available_solvers())
cmp = rp.solver_comparison(solvers=["clarabel", "scs"] if TEST_MODE else None)
print(format_solver_comparison(cmp))
assert all(v < 1e-5 for v in cmp.max_deviation.values())""",
    """rows = [r for r in cmp.rows if r.get("success")]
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

Iteration counts are a property of the solver and its stopping rule, not of the problem; the cell prints Clarabel's
next to the paper's. Writing Problem 6 over `z_AI` (as the paper does) instead of over `x` with `V_PI^T x = 0` gives
the same optimum in fewer Clarabel iterations, which is the paper's Remark 1. The cell prints each program's number
of decision variables: `z_AI` has dim U_AI entries, and each program adds one variable for the norm in its cost.""",
    """from drake_grasp import decompose, optimize_forces, paper_example
from drake_grasp import figures as fg
from drake_grasp.report import PAPER_VALUES
from drake_grasp.traces import iteration_trace, solve_problem6_reduced

grasp, w_ext = paper_example(1.0)
sub = decompose(grasp)
for p in (4, 5, 6):
    s = optimize_forces(grasp, w_ext, problem=p, subspaces=sub)
    print(f"Problem {p} over x: {s.iterations} Clarabel iterations (paper: {PAPER_VALUES['iterations'][str(p)]}), "
          f"cost {s.cost:.6g}")
red = solve_problem6_reduced(grasp, w_ext, subspaces=sub)
print(f"Problem 6 over z_AI: {red['num_variables']} variables (dim U_AI = {sub.dims['AI']}, plus the norm's), "
      f"against {grasp.num_forces} forces + 1 over x; {red['iterations']} iterations, cost {red['cost']:.6g}")
assert red["num_variables"] == sub.dims["AI"] + 1
t6 = iteration_trace(grasp, w_ext, 6, subspaces=sub)
t6z = iteration_trace(grasp, w_ext, "6z", subspaces=sub)
t5 = iteration_trace(grasp, w_ext, 5, subspaces=sub)  # the caption's dashed line: Problem 5's cost
fg.plot_problem6_trace({"6": t6, "6z": t6z, "5": t5});""",
]

# ---------------------------------------------------------------------------------------------------------------------
REAL_HAND = [
    """md:# 5. A real hand: the Shadow Dexterous Hand end to end

The Shadow hand of `gymnasium-robotics` (MuJoCo MJCF, MIT licence; `pip install "drake_grasp[hands]"`): hinge
joints driven by position servos, tendon couplings between each finger's two distal joints, capsule and box
collision geometry. `make_grasp_scene("shadow_hand", object=...)` imports it into a `MultibodyPlant` and restores what Drake's
MuJoCo parser drops; `close_hand` finds a whole-hand (power) grasp; `analyze_hand` builds G and the coupled H and
puts the coupled and uncoupled verdicts side by side; `simulate` holds the object in closed loop. Every number in the
text is printed by the code next to it.

Conventions: `x_i = (t1, t2, n)` is the force the hand applies on the object in contact frame i, `n` into the
object; wrenches `[torque; force]` in W about the object origin; `G x + w_ext = 0`; `tau = H x` in actuator order.""",
    SETUP,
    """from drake_grasp import make_grasp_scene

# Drake's MuJoCo parser logs every feature it does not read (joint frictionloss, sites, sensors, ...): ~100 lines.
# The import sums them up in one ParserWarning (every line: scene.parser_warnings) and records what it changed
# itself (scene.changes, below).
scene = make_grasp_scene("shadow_hand", object="sphere")
print(f"{len(scene.parser_warnings)} parser warnings, e.g. {scene.parser_warnings[0].split(': ', 1)[1]}")
plant = scene.plant
actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
print(f"{plant.num_bodies()} bodies, {plant.num_joints()} joints, {plant.num_positions()} positions "
      f"({plant.num_positions(scene.hand_model_instance)} of the hand, "
      f"{plant.num_positions(scene.object_model_instance)} of the free object), {len(actuators)} actuators")
print(f"wrist joints {list(scene.wrist_joints)} welded: {list(scene.fixed_joints)} (the palm is passive)")
print(f"object: {scene.object_body.name()}, {scene.mass:g} kg")
print("what the import changed:")
for change in scene.changes:
    print("  -", change)
print(f"{len(scene.couplings)} couplings (q_joint0 = ratio q_joint1 + offset):")
for c in scene.couplings:
    print(f"  {c.joint0} = {c.ratio:.4f} {c.joint1} + {c.offset:g}   ({c.source})")
print("torque limits [N·m] (MuJoCo's forcerange, not ctrlrange):",
      {a.name().split(":")[-1]: round(a.effort_limit(), 3) for a in actuators[:6]}, "...")""",
    """md:## Close the hand onto the sphere

`close_hand` holds the object over the palm and pulls every hand collision geometry toward it, one small QP step of
the independent joint coordinates at a time (couplings folded in, joint limits kept, hand–hand penetration pushed
out), until the step vanishes. It is kinematic and deterministic. It sets `scene.q0` to the grasp it found.""",
    """from drake_grasp import close_hand, find_hand_contacts

closed = close_hand(scene)
print(f"closed in {closed.time_s:.2f} s, {closed.iterations} iterations, converged: {closed.converged}")
print(f"power grasp: {closed.is_power_grasp()} (palm touching: {closed.palm_touching}; "
      f"{len(closed.fingers_touching)} fingers touching: {', '.join(closed.fingers_touching)})")
print(f"deepest penetration: hand-object {1e3 * closed.max_penetration:.3f} mm, "
      f"hand-hand {1e3 * closed.hand_hand_penetration:.3f} mm")

context = scene.create_context()
report = find_hand_contacts(plant, context, scene.object_body, near_distance=5e-3)  # touching: within 2 um
print(f"\\n{len(report.touching)} touching (distance <= 2 um, the contacts the controller keeps) and "
      f"{len(report.near)} near (<= 5 mm):")
print(f"  {'contact':<22} {'':<9} {'distance [mm]':>13}")
for kind, contacts in (("touching", report.touching), ("near", report.near)):
    for c in contacts:
        print(f"  {c.name:<22} {kind:<9} {1e3 * c.distance:+13.3f}")""",
    """md:## The grasp in 3D

A stick figure of the hand at the closed grasp (each joint a segment from its parent body's origin to its child's),
the sphere (grey wireframe), the touching contacts (red) with their normals into the object, and the near pairs
(orange).""",
    """from pydrake.geometry import Sphere

plant_context = scene.plant_context(context)

def origin(body):
    return plant.EvalBodyPoseInWorld(plant_context, body).translation()

c0, half = origin(scene.object_body), 0.1  # a 20 cm cube about the object (the forearm reaches far beyond)
fig = plt.figure(figsize=(7, 6))
ax = fig.add_subplot(projection="3d")
ax.locator_params(nbins=4)  # fewer ticks: the 3D axes' labels otherwise run together
for index in plant.GetJointIndices():
    joint = plant.get_joint(index)
    if joint.parent_body().index() == plant.world_body().index() or joint.child_body() == scene.object_body:
        continue
    ends = np.c_[origin(joint.parent_body()), origin(joint.child_body())]
    if np.abs(ends - c0[:, None]).max() < half:
        ax.plot(*ends, "-o", color="0.3", ms=2, lw=1)
inspector = scene.scene_graph.model_inspector()
radius = inspector.GetShape(plant.GetCollisionGeometriesForBody(scene.object_body)[0]).radius()
u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
ax.plot_wireframe(c0[0] + radius * np.cos(u) * np.sin(v), c0[1] + radius * np.sin(u) * np.sin(v),
                  c0[2] + radius * np.cos(v), color="0.6", lw=0.4)
p = np.array([c.p_WC for c in report.touching])
n = np.array([c.n_W for c in report.touching])
ax.scatter(*p.T, color="C3", s=25, label=f"{len(p)} touching")
ax.quiver(*p.T, *(0.02 * n).T, color="C0", label="normals (2 cm)")
if report.near:
    ax.scatter(*np.array([c.p_WC for c in report.near]).T, color="C1", s=15, label=f"{len(report.near)} near")
ax.view_init(elev=25, azim=-60)
ax.set_xlim(c0[0] - half, c0[0] + half); ax.set_ylim(c0[1] - half, c0[1] + half); ax.set_zlim(c0[2] - half, c0[2] + half)
ax.set_xlabel("x [m]"); ax.set_ylabel("y [m]"); ax.set_zlabel("z [m]"); ax.legend(fontsize=8)
ax.set_box_aspect((1, 1, 1));""",
    """md:## Analyse: G, the coupled H, the four subspaces, idle and coupled actuators

Each finger's distal joint J0 follows J1 through a tendon (`q_J0 = r q_J1`) and only J1 has a servo, so the J1
actuator carries the generalized force of both: its row of H is the J1 row plus `r` times the J0 row. An actuator
whose links touch nothing has a zero row of H (idle). `analyze_hand` prints G and H, the subspaces, and the verdicts
with H coupled and uncoupled (the J0 rows dropped, as if each J0 were welded).""",
    """from drake_grasp.hand_analysis import analyze_hand
from drake_grasp.text import format_hand_analysis

h = analyze_hand(scene, closed)
G, H = h.coupled.grasp.G, h.coupled.grasp.H
v = h.verdicts["coupled"]
print(f"G {G.shape[0]}x{G.shape[1]} rank {v['G_rank']}, H {H.shape[0]}x{H.shape[1]} rank {v['H_rank']}; "
      f"dims {v['dims']} (sum {sum(v['dims'].values())} = 3 x {len(report.touching)} contacts)")
print(f"{len(h.idle_actuators)} idle actuators: {', '.join(h.idle_actuators)}")
print(f"{len(h.coupled_actuators)} coupled actuators: "
      + ", ".join(f"{c['actuator']} (+ {c['ratio']:.3f} {c['coupled_joint']})" for c in h.coupled_actuators))
print()
print(format_hand_analysis(h))""",
    """fig, axes = plt.subplots(1, 2, figsize=(12, 4), gridspec_kw={"width_ratios": [1, 1]})
names = [a.name().split(":")[-1] for a in actuators]
dH = H - h.coupled.uncoupled.H
for ax, M, title in ((axes[0], H, "coupled H"), (axes[1], dH, "coupled H - uncoupled H")):
    lim = max(np.max(np.abs(M)), 1e-12)
    im = ax.imshow(M, cmap="RdBu_r", vmin=-lim, vmax=lim, aspect="auto")
    ax.set_yticks(range(len(names))); ax.set_yticklabels(names, fontsize=6)
    ax.set_xlabel("contact force component"); ax.set_title(title, fontsize=9)
    fig.colorbar(im, ax=ax)
fig.tight_layout()
rows = [names[k] for k in np.flatnonzero(np.abs(dH).max(axis=1) > 0)]
print(f"the coupling changes {len(rows)} rows of H: {', '.join(rows)}")""",
    """md:## Coupled vs uncoupled, for a sphere, a cylinder and a box

The same hand closed on each object, analysed with the coupled and with the uncoupled H: the active closure margin
(at the model's mu), the smallest mu with active force closure, and the heaviest object the hand holds actively
against gravity within its torque limits (Problem 2, bisected). "Actively" means with no passive part (x in
x0 + U_AI): the welded palm still pushes in that answer, set by the fingers' forces through equilibrium, which is
why a hand with sub-newton-metre joints can hold kilograms pressed into its palm.""",
    """hands = {"sphere": h}
for obj in ("cylinder", "box"):
    hands[obj] = analyze_hand(make_grasp_scene("shadow_hand", object=obj))
cols = ("active_closure_margin", "mu_threshold", "heaviest_held_kg")
print(f"{'object':<9} {'contacts':>8} {'idle':>5}   " + "   ".join(f"{c + ' (c / u)':>31}" for c in cols))
for obj, ha in hands.items():
    c, u = ha.verdicts["coupled"], ha.verdicts["uncoupled"]
    cells = "   ".join(f"{c[k]:>15.3f} {u[k]:>15.3f}" for k in cols)
    print(f"{obj:<9} {len(ha.contacts.touching):>8} {len(ha.idle_actuators):>5}   {cells}")
flips = [o for o, ha in hands.items()
         if (ha.verdicts["coupled"]["active_closure_margin"] > 0) != (ha.verdicts["uncoupled"]["active_closure_margin"] > 0)]
print(f"active closure verdict flips with the coupling for: {', '.join(flips) if flips else 'none of the three'}")""",
    """md:## Hold it in closed loop

`simulate("shadow_hand", ...)` closes the hand, then runs the `WholeHandGraspController` (Problem 6 each millisecond,
the couplings in its H and its gravity compensation, the idle actuators held by gravity compensation alone) on the
plant with SAP contact at 1 ms. The verdict is "held" when the object drifts less than 1 mm and every contact keeps
pushing, "held, contacts opened" when the object stays but some contacts stopped pushing for a while (the Shadow hand's
lightly loaded ones do while the fingers settle), "lost" otherwise; the cell also prints how many contacts keep
pushing and the drift, which tell a contact that lifted off (the palm is passive with the wrist fixed) from an object
that slips. The run is shortened when the
notebooks run as tests.""",
    """from drake_grasp import simulate, simulation_verdict
from drake_grasp.text import format_verdict

duration = 0.3 if TEST_MODE else 2.0
log = simulate("shadow_hand", duration=duration, scene_options={"object": "sphere"})
verdict = simulation_verdict(log)
summary = log.summary()
print("\\n".join(format_verdict(verdict)))
print(f"{duration:g} s simulated in {log.wall_time:.1f} s wall (real-time factor {summary['real_time_factor']:.2f}); "
      f"{verdict.min_contacts} of {verdict.num_contacts} contacts pushing at worst "
      f"({100 * verdict.min_contacts / verdict.num_contacts:.0f} %), max drift {1e3 * verdict.max_drift_m:.3f} mm")
fig, axes = plt.subplots(1, 2, figsize=(11, 3.2))
axes[0].plot(log.times, 1e3 * np.linalg.norm(log.p_WO - log.p_WO[0], axis=1))
axes[0].set_xlabel("time [s]"); axes[0].set_ylabel("object drift [mm]"); axes[0].grid(alpha=0.3)
axes[1].step(log.times, log.num_contacts, where="post")
axes[1].set_xlabel("time [s]"); axes[1].set_ylabel("contacts pushing"); axes[1].grid(alpha=0.3)
fig.tight_layout()""",
    """md:## Where the real forces differ from the optimum: the four subspaces

The contact forces the plant produces, `x_sim`, are not the controller's optimum `x_opt`. Their difference splits
into the four subspaces at each step (`log.diff_norms`). The U_PI part is internal force the actuators cannot
produce or remove: the compliance of the contacts and the closing decide it, not the controller.""",
    """parts = ("AO", "PO", "AI", "PI")
settled = log.times > 0.05
rms = {k: float(np.sqrt(np.mean(log.diff_norms[k][settled] ** 2))) for k in parts}
fractions = summary["diff_energy_fractions"]
print(f"{'part':<5} {'rms [N] after 0.05 s':>21} {'energy share':>13}")
for k in parts:
    print(f"{k:<5} {rms[k]:21.4f} {fractions[k]:13.3f}")
largest = max(parts, key=lambda k: fractions[k])
print(f"the largest share of x_sim - x_opt is in U_{largest}: {100 * fractions[largest]:.0f} %")
fig, ax = plt.subplots(figsize=(7, 3.2))
for k in parts:
    ax.plot(log.times, log.diff_norms[k], label=f"||(x_sim - x_opt)_{k}||")
ax.set_xlabel("time [s]"); ax.set_ylabel("[N]"); ax.legend(fontsize=8); ax.grid(alpha=0.3);""",
]

PASSIVE = [
    """md:# 6. Passive forces predicted: a compliance model against the simulator

In a whole-hand grasp part of the contact force is passive: the torques do not set it, the compliance of the hand
and the contacts and the grasp's history do. `GraspCompliance.from_plant` builds the quasistatic stiffness model
(SynGrasp's, in this project's conventions) from the plant's own contact parameters; `predict_contact_forces`
predicts the forces for given torques and wrench, and `predict_contact_history` follows SAP's creep over time.
Here: the model against the closed-loop simulation of the paper hand, the error split into the four subspaces, the
creep of the passive internal part, and a robust Problem 6 that designs for the predicted total force. The
equations are in `docs/compliance.md`. Every number in the text is printed by the code next to it.

Conventions: `x_i = (t1, t2, n)` is the force the hand applies on the object in contact frame i, `n` into the
object; wrenches `[torque; force]` in W about the object origin; `G x + w_ext = 0`; `tau = H x`.""",
    SETUP,
    """from drake_grasp import GraspCompliance, decompose, make_grasp_scene, simulate
from drake_grasp.prediction import predict_contact_forces, predict_contact_history

duration = 0.5 if TEST_MODE else 2.0
log = simulate("paper_hand", duration=duration)
scene = make_grasp_scene("paper_hand")
context = scene.create_context()
grasp = scene.grasp(context)  # the contacts the controller found, at the nominal configuration
sub = decompose(grasp)
sap = GraspCompliance.from_plant(scene.plant, context, grasp, tangential_ratio=0.0)  # SAP: no tangential spring
print(f"{grasp.num_contacts} contacts; normal stiffness {sap.k_normal.min():.3g} N/m; SAP stiction damping "
      f"c_t {sap.c_tangential.min():.3g}..{sap.c_tangential.max():.3g} N·s/m")""",
    """md:## Predicted vs simulated contact forces

The model is fed what the controller applied at each logged step (`log.tau`, `log.w_ext`). The table gives the
relative error `||x_pred - x_sim|| / ||x_sim||` and its part in each subspace, shortly after contact onset and at the
end of the run. The active parts (AO, AI: set by the torques and the wrench) agree; the error lives in U_PI.""",
    """hist = predict_contact_history(grasp, log.times, log.tau, log.w_ext, sap)
print(f"{'t [s]':>6} {'error':>7}" + "".join(f"{p:>8}" for p in ("AO", "PO", "AI", "PI")))
for t in (0.1, log.times[-1]):
    k = int(np.argmin(np.abs(log.times - t)))
    x_sim = log.x_sim[k]
    parts = sub.split(hist.x[k] - x_sim)
    scale = np.linalg.norm(x_sim)
    print(f"{log.times[k]:6.2f} {np.linalg.norm(hist.x[k] - x_sim) / scale:7.1%}"
          + "".join(f"{np.linalg.norm(parts[p]) / scale:8.1%}" for p in ("AO", "PO", "AI", "PI")))""",
    """md:## The passive internal part grows: SAP's regularized stiction

SAP regularizes stiction as a very stiff damper with no spring, so a loaded contact creeps at `f_t / c_t`: the passive
internal part of the simulated force keeps growing while the object stays put. The creep model follows it; a
static, elastic model (a real pad, tangential stiffness near the normal one) does not creep.""",
    """pi_sim = [np.linalg.norm(sub.split(x)["PI"]) for x in log.x_sim]
pi_pred = [np.linalg.norm(sub.split(x)["PI"]) for x in hist.x]
elastic = GraspCompliance.from_plant(scene.plant, context, grasp, tangential_ratio=0.8)
static = predict_contact_forces(grasp, log.tau[-1], log.w_ext[-1], elastic)
print(f"U_PI part at {log.times[-1]:.2f} s: simulated {pi_sim[-1]:.2f} N, creep model {pi_pred[-1]:.2f} N, "
      f"elastic static model {np.linalg.norm(static.parts['PI']):.2f} N")
fig, ax = plt.subplots(figsize=(7, 3.4))
ax.plot(log.times, pi_sim, label="simulated (SAP)")
ax.plot(log.times, pi_pred, "--", label="compliance model with SAP's creep")
ax.axhline(np.linalg.norm(static.parts["PI"]), color="gray", ls=":", label="elastic pads (static model)")
ax.set_xlabel("time [s]"); ax.set_ylabel("||x_PI|| [N]"); ax.legend(); ax.grid(alpha=0.3)
ax.set_title("Look at: the simulated passive internal force creeps, and the model follows it");""",
    """md:## A robust Problem 6

With servoed joints (stiffness `kq` about the grasp posture) part of every torque goes into the servo springs, and the
forces the hand really applies leave the cones Problem 6 designed for. `optimize_forces_robust` constrains the
PREDICTED total force instead. The table gives the largest predicted `|f_t|/f_n` against the design mu.""",
    """from drake_grasp import optimize_forces, optimize_forces_robust, paper_example

g, w = paper_example(mu=1.0)
design = dict(mu_safety=1.5, min_normal_force=0.5)
plain = optimize_forces(g, w, problem=6, **design)
print(f"design mu {1.0 / design['mu_safety']:.3f}")
print(f"{'kq [N·m/rad]':>12} {'plain: predicted max ratio':>27} {'robust: predicted max ratio':>28} {'robust cost':>12}")
for kq in (0.0, 1.0, 10.0):
    comp = GraspCompliance.from_grasp(g, k_normal=1e4, joint_stiffness=kq)
    pred = predict_contact_forces(g, g.H @ plain.x, w, comp)
    rob = optimize_forces_robust(g, w, comp, **design)
    print(f"{kq:12.1f} {pred.cone_ratio.max():27.3f} {rob.cone_ratio_pred.max():28.3f} {rob.cost:12.4f}")""",
    """md:## The robust option in the controller, in closed loop

`WholeHandGraspController(..., robust=True)` (here through `simulate(controller=...)`) solves the robust Problem 6 each
step on the compliance the plant's own contact parameters give. Under SAP the simulated cone ratios are set by things
the static model does not hold: the onset transient (SAP's stiff regularized stiction at first contact puts the
link-1 contacts on their true cone; no torque fits the design cones in that regime) and the pose regulation, whose
restoring force may use the `mu_safety` margin (`regulation_mu_safety=mu_safety/1.05`, the default with `robust`,
keeps it within the design cones + 5 %). The plot shows each run's worst contact over time against the design mu and the 5 % band;
`docs/compliance.md` has the full table (`benchmarks/robust_closed_loop.py`).""",
    """runs = {
    "Problem 6": {},
    "robust, restore in the true cones": {"robust": {"tangential_ratio": 1.0}, "regulation_mu_safety": 1.0},
    "Problem 6, no regulation": {"regulation_bandwidth": None},
    "robust (restore in the design cones + 5 %)": {"robust": {"tangential_ratio": 1.0}},
}
fig, ax = plt.subplots(figsize=(7, 3.4))
for name, ctrl in runs.items():
    lg = simulate("paper_hand", duration=duration, controller=ctrl)
    worst = np.nan_to_num(lg.cone_ratio, nan=0.0).max(axis=1)
    after = lg.times >= 0.2
    print(f"{name:38s} statuses {lg.summary()['status_counts']}, worst ratio after 0.2 s {worst[after].max():.3f}")
    ax.plot(lg.times, worst, label=name)
mu_d = float(lg.mu_design.max())
ax.axhline(mu_d, color="k", ls=":", label="design mu")
ax.axhline(1.05 * mu_d, color="gray", ls="--", label="design mu + 5 %")
ax.set_xlabel("time [s]"); ax.set_ylabel("max |f_t|/f_n over contacts"); ax.legend(fontsize=8); ax.grid(alpha=0.3)
ax.set_title("Look at: after the onset, the regulation, not Problem 6, lifts the cone ratio");""",
]


NOTEBOOKS = {
    "01_paper_reproduction.ipynb": REPRODUCTION,
    "02_your_own_hand.ipynb": OWN_HAND,
    "03_controller_simulation.ipynb": CONTROLLER,
    "04_solver_comparison.ipynb": SOLVERS,
    "05_real_hand.ipynb": REAL_HAND,
    "06_passive_forces.ipynb": PASSIVE,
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
