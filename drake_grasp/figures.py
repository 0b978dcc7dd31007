"""Matplotlib figures of the report: the paper's Figs. 5-7, contact forces, principal angles, the closed loop.

Every ``plot_*`` function returns the figure, or writes a PNG and returns
its path when given ``path``; :func:`save_figures` writes all of a
:func:`~drake_grasp.report.paper_report`'s figures. matplotlib is imported
lazily (in :func:`_pyplot`), so ``import drake_grasp`` does not import it,
and the backend stays the caller's choice.
"""

from __future__ import annotations

import numpy as np

from drake_grasp.grasp import GraspModel
from drake_grasp.report import _ZERO_ANGLE_DEG, PAPER_VALUES
from drake_grasp.subspaces import Subspaces, decompose
from drake_grasp.traces import TRACE_METHOD, IterationTrace

__all__ = [
    "plot_contact_forces",
    "plot_cost_traces",
    "plot_passive_traces",
    "plot_principal_angles",
    "plot_problem6_trace",
    "plot_simulation",
    "save_figures",
]

FEASIBILITY_NOTE = "hollow markers: iterate outside a friction cone or torque limit (interior-point iterates are " \
    "infeasible until convergence)"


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
