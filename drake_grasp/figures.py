"""Matplotlib figures of the report: the paper's Figs. 5-7, contact forces, principal angles, the closed loop.

Every ``plot_*`` function returns the figure, or writes a PNG and returns
its path when given ``path``; :func:`save_figures` writes all of a
:class:`~drake_grasp.report.PaperReport`'s figures. Each figure carries a caption
at its foot saying what to look at. matplotlib is imported lazily (in
:func:`_pyplot`), so ``import drake_grasp`` does not import it, and the backend
stays the caller's choice.
"""

from __future__ import annotations

import numpy as np

from drake_grasp.grasp import GraspModel
from drake_grasp.report import PAPER_VALUES, ZERO_ANGLE_DEG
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


def _caption(fig, extra="", *, traces=True):
    """Writes the caption at the figure's foot (what to look at; for traces also how they were made);
    returns its number of lines."""
    import textwrap

    width = int(fig.get_figwidth() * 16.5)  # characters per line at 7 pt
    parts = (extra, TRACE_METHOD, FEASIBILITY_NOTE) if traces else (extra,)
    text = "\n".join(textwrap.fill(t, width) for t in parts if t)
    fig.text(0.01, 0.01, text, fontsize=7, ha="left", va="bottom", color="0.25")
    return text.count("\n") + 1


def _bottom(fig, lines: int) -> float:
    """The fraction of the figure height a caption of ``lines`` lines at 7 pt takes (plus a gap)."""
    return (lines * 7 * 1.25 + 10) / (72 * fig.get_figheight())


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
    lines = _caption(fig, "Look at: (a) Problem 4 falls to an optimum of 0 (the palm carries the weight passively; "
                          "log axis), (b) Problem 5 settles at the same torque cost as Problem 6 (Fig. 7).")
    fig.tight_layout(rect=(0, _bottom(fig, lines), 1, 1))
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
    lines = _caption(fig, "Look at the final values: Problem 4's optimum set is not unique and keeps a large "
                          "passive internal force (a); Problem 5 drives it to ~0 (b, log axis).")
    fig.tight_layout(rect=(0, _bottom(fig, lines), 1, 1))
    return _finish(fig, path)


def plot_problem6_trace(traces: dict, path=None):
    """Fig. 7 of the paper: the cost per iteration of Problem 6 (over x, and over z_AI as the paper writes it)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.6))
    for key, label, color in (("6", "Problem 6 over x (with V_PI^T x = 0)", "C2"),
                              ("6z", "Problem 6 over z_AI (the paper's reduced form)", "C3")):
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
    lines = _caption(fig, "Look at: both forms reach the same optimum, equal to Problem 5's (dashed); the reduced "
                          "one needs fewer iterations (the paper's Remark 1).")
    fig.tight_layout(rect=(0, _bottom(fig, lines), 1, 1))
    return _finish(fig, path)


def plot_contact_forces(grasp: GraspModel, solutions: dict, sub: Subspaces | None = None, path=None):
    """Per-contact normal force of Problems 4/5/6, split into active (AO+AI) and passive (PO+PI) parts."""
    plt = _pyplot()
    sub = sub if sub is not None else decompose(grasp)
    keys = [p for p in (4, 5, 6) if p in solutions and solutions[p].success]
    if not keys:
        fig, ax = plt.subplots(figsize=(10, 2.5))
        ax.axis("off")
        ax.text(0.5, 0.5, "Problems 4, 5, 6: no solution (infeasible) - no forces to show", ha="center",
                va="center", fontsize=11)
        return _finish(fig, path)
    fig, axes = plt.subplots(len(keys), 1, figsize=(10, 2.5 * len(keys) + 1.3), sharex=True, squeeze=False)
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
    axes[0, 0].legend(fontsize=8, ncol=3, loc="lower left", bbox_to_anchor=(0.0, 1.12), frameon=False)
    axes[-1, 0].set_xticks(idx)
    axes[-1, 0].set_xticklabels([n.replace("finger", "f").replace("_link", " l") for n in grasp.contact_names],
                                fontsize=8)
    fig.suptitle("Normal contact forces split into active and passive parts", fontsize=11)
    lines = _caption(fig, "Look at the red bars: Problem 4 (min ||tau||) lets passive forces (red) hold the object, "
                          "e.g. the palm; Problems 5 and 6 produce every normal force actively (blue), so the red "
                          "bars vanish. The black tick is the total normal force of each contact.", traces=False)
    fig.tight_layout(rect=(0, _bottom(fig, lines), 1, 1))
    return _finish(fig, path)


#: Zero-degree principal angles are drawn this tall [deg] so they can be seen (their value is 0).
ZERO_BAR_DEG = 4.0


def plot_principal_angles(sub: Subspaces, path=None):
    """Principal angles between Ker G and Ker H (0 deg ⇔ a direction in U_PI = Ker G ∩ Ker H).

    Zero angles are drawn as short red bars of :data:`ZERO_BAR_DEG` (a marker, not their value).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 3.9))
    ang = np.degrees(sub.principal_angles)
    idx = np.arange(ang.size)
    zero = ang < ZERO_ANGLE_DEG
    right = ang > 90 - ZERO_ANGLE_DEG
    mid = ~zero & ~right
    ax.bar(idx[zero], np.full(zero.sum(), ZERO_BAR_DEG), color="C3",
           label=f"0° ({zero.sum()}): a direction in U_PI (drawn {ZERO_BAR_DEG:g}° tall)")
    if zero.any():
        ax.text(float(np.mean(idx[zero])), ZERO_BAR_DEG + 1.5, f"{int(zero.sum())} × 0°", ha="center",
                va="bottom", fontsize=8, color="C3")
    ax.bar(idx[mid], ang[mid], color="C4", label=f"between ({mid.sum()}): Ker G and Ker H oblique")
    ax.bar(idx[right], ang[right], color="C0", label=f"90° ({right.sum()})")
    ax.set_xlabel("index (ascending angle)")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.set_ylabel("angle [deg]")
    ax.set_ylim(0, 95)
    ax.set_title(f"Principal angles between Ker G ({sub.V_G.shape[1]}-dim) and Ker H ({sub.V_H.shape[1]}-dim): "
                 f"{int(zero.sum())} at 0 deg = dim U_PI", fontsize=9)
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="upper left")
    lines = _caption(fig, "Look at the angles strictly between 0° and 90° (purple): had every angle been 0° or "
                          "90°, the projectors onto Ker G and Ker H would commute and the paper's strict "
                          "intersections would span the force space; they do not.", traces=False)
    fig.tight_layout(rect=(0, _bottom(fig, lines), 1, 1))
    return _finish(fig, path)


def _finish(fig, path):
    if path is None:
        return fig
    import matplotlib.pyplot as plt

    from drake_grasp.plotting import check_figure_path

    try:
        fig.savefig(check_figure_path(path), dpi=110)
    finally:  # written or refused, the figure is not left open
        plt.close(fig)
    return str(path)


def save_figures(report, out_dir) -> list[str]:
    """Writes a :class:`~drake_grasp.report.PaperReport`'s figures as PNG into ``out_dir``; returns the paths.

    Uses its public attributes ``traces``, ``grasp``, ``solutions``, ``subspaces`` and ``sim_log``.
    """
    from pathlib import Path

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    traces, paths = report.traces, []
    if "4" in traces or "5" in traces:
        paths.append(plot_cost_traces(traces, out / "fig5_cost_problems_4_5.png"))
        paths.append(plot_passive_traces(traces, out / "fig6_passive_internal_force.png"))
    if "6" in traces or "6z" in traces:
        paths.append(plot_problem6_trace(traces, out / "fig7_cost_problem_6.png"))
    paths.append(plot_contact_forces(report.grasp, report.solutions, report.subspaces, out / "contact_forces.png"))
    paths.append(plot_principal_angles(report.subspaces, out / "principal_angles.png"))
    if report.sim_log is not None:
        paths.append(plot_simulation(report.sim_log, out / "simulation.png"))
    return paths


def _equal_curves(*series) -> list[list[int]]:
    """Groups the contacts (columns) whose curves are equal in every series (to 1e-6 of the scale)."""
    n = series[0].shape[1]
    scale = max(float(np.nanmax(np.abs(s))) if np.isfinite(s).any() else 0.0 for s in series) or 1.0
    groups: list[list[int]] = []
    for i in range(n):
        for g in groups:
            if all(np.allclose(s[:, i], s[:, g[0]], atol=1e-6 * scale, rtol=0, equal_nan=True) for s in series):
                g.append(i)
                break
        else:
            groups.append([i])
    return groups


def _group_label(names: list[str]) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(", ".join(names), 30)) if len(names) > 1 else names[0]


def plot_simulation(log, path=None, *, settle_time: float = 0.01):
    """The closed loop from a :class:`~drake_grasp.simulation.SimulationLog`.

    (a) simulated normal forces (solid) vs. the controller's optimum (dashed), one colour per contact,
    (b) friction-cone ratios ``|f_t|/f_n`` of the simulated forces with mu and the design mu, (c) the norms
    of the AO/PO/AI/PI parts of ``x_sim - x_opt``: the U_PI part is force the hand did not command and
    cannot change (statically indeterminate, set by the contact compliance). The contacts' legend sits
    outside the axes, at the right; contacts with equal curves (a symmetric grasp) share one curve and entry.
    """
    plt = _pyplot()
    from matplotlib.lines import Line2D

    t = np.asarray(log.times)
    n = len(log.contact_names)
    fn_sim = np.asarray(log.x_sim).reshape(len(t), n, 3)[:, :, 2]
    fn_opt = np.asarray(log.x_opt).reshape(len(t), n, 3)[:, :, 2]
    ratio = np.where(fn_sim > 1e-6, np.asarray(log.cone_ratio), np.nan)
    groups = _equal_curves(fn_sim, fn_opt, ratio)  # symmetric contacts draw one curve, named once
    fig, axes = plt.subplots(3, 1, figsize=(11.5, 10), sharex=True)
    m = len(groups)
    cmap = plt.get_cmap("tab10" if m <= 10 else "viridis")
    colors = [cmap(k % 10) if m <= 10 else cmap(k / max(m - 1, 1)) for k in range(m)]
    for k, group in enumerate(groups):
        i = group[0]
        axes[0].plot(t, fn_sim[:, i], "-", color=colors[k], lw=1.1)
        axes[0].plot(t, fn_opt[:, i], "--", color=colors[k], lw=0.9)
        axes[1].plot(t, ratio[:, i], color=colors[k], lw=1.0)
    axes[0].set_ylabel("f_n [N]")
    axes[0].set_title("(a) normal forces: simulated (solid) vs. the controller's optimum (dashed)", fontsize=9)
    mu, mu_d = float(np.min(log.mu)), float(np.min(log.mu_design))
    axes[1].axhline(mu, color="k", lw=1.0)
    axes[1].axhline(mu_d, color="0.45", ls="-.", lw=1.0)
    axes[1].set_ylabel("|f_t| / f_n")
    axes[1].set_title("(b) friction-cone ratio of the simulated contact forces", fontsize=9)
    for key, color in zip(("AO", "PO", "AI", "PI"), ("C0", "C1", "C2", "C3"), strict=True):
        axes[2].plot(t, log.diff_norms[key], color=color, lw=1.2, label=f"||(x_sim - x_opt)_{key}||")
    axes[2].set_ylabel("[N]")
    axes[2].set_xlabel("time [s]")
    axes[2].set_title("(c) where the real forces differ from the optimum: the U_PI part is passive "
                      "(uncommanded, statically indeterminate)", fontsize=9)
    axes[2].legend(fontsize=7, ncol=4, loc="upper left")
    after = t >= settle_time  # the contact-onset transient of the first steps would dwarf the rest
    clipped = ""
    if after.any() and after.sum() < len(t):
        top_a = np.nanmax(np.concatenate([fn_sim[after].ravel(), fn_opt[after].ravel()]))
        top_c = np.nanmax(np.column_stack([log.diff_norms[k][after] for k in ("AO", "PO", "AI", "PI")]))
        if np.isfinite(top_a) and top_a > 0:
            axes[0].set_ylim(min(0.0, np.nanmin(fn_sim[after])), 1.15 * top_a)
        if np.isfinite(top_c) and top_c > 0:
            axes[2].set_ylim(0.0, 1.15 * top_c)
        clipped = f" The y axes of (a) and (c) are scaled to t >= {settle_time:g} s (the contact onset is clipped)."
    dist = getattr(log, "disturbance", None)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        if dist is not None:
            ax.axvline(dist.start, color="m", ls=":", lw=1.0)
    names = log.contact_names
    handles = [Line2D([], [], color=colors[k], lw=2, label=_group_label([names[i] for i in g]))
               for k, g in enumerate(groups)]
    handles += [Line2D([], [], color="0.2", ls="-", label="simulated"),
                Line2D([], [], color="0.2", ls="--", label="controller's optimum"),
                Line2D([], [], color="k", lw=1.0, label=f"(b) true mu = {mu:g}"),
                Line2D([], [], color="0.45", ls="-.", label=f"(b) design mu = {mu_d:.3g}")]
    if dist is not None:
        handles.append(Line2D([], [], color="m", ls=":", label="push starts"))
    fig.legend(handles=handles, loc="upper left", bbox_to_anchor=(0.805, 0.93), fontsize=8, frameon=False,
               title="contacts" + (" (equal curves merged)" if m < n else ""), title_fontsize=8)
    known = "" if dist is None else (f"; push {np.round(dist.force, 2).tolist()} N from t = {dist.start:g} s "
                                     f"({'known' if log.known_disturbance else 'unknown'} to the controller)")
    fig.suptitle(f"Closed-loop simulation of {log.scene}{known}", fontsize=10)
    lines = _caption(fig, "Look at: (a) where a solid curve leaves its dashed optimum; (b) which ratios stay above "
                          "the design mu after the contact-onset transient (the first ~0.1 s, friction building up "
                          "as the fingers close) - a ratio at the true mu is a sliding contact; (c) the red U_PI "
                          "part: force the hand never commanded, which explains (a) and (b)." + clipped, traces=False)
    fig.tight_layout(rect=(0, _bottom(fig, lines), 0.8, 0.97))
    return _finish(fig, path)
