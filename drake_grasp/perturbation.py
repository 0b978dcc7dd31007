"""A perturbation study: many randomly perturbed copies of a grasp, evaluated in batch.

:func:`perturbation_study` makes a picklable generator of grasps whose contact points and
frames are perturbed (Gaussian offsets in the world frame W [m], rotations about Gaussian
rotation vectors [rad]); :func:`evaluate_perturbations` runs one on the paper example through
:func:`~drake_grasp.batch.evaluate_grasps` (the ``drake-grasp evaluate`` command) and
:func:`plot_batch_histograms` draws the resulting table.

Conventions: G's contact blocks are ``[p× R_WC; R_WC]`` (wrenches ``[torque; force]`` in W
about the object origin), ``H_i = J_i^T R_WC`` maps contact-frame forces to joint torques.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.batch import evaluate_grasps, read_table, table_format
from drake_grasp.errors import GraspInputError, check_flag
from drake_grasp.grasp import GraspModel, number_or_nan, skew
from drake_grasp.plotting import check_figure_path, finish_figure
from drake_grasp.wrench_metric import default_torque_scale

__all__ = ["PerturbationStudy", "evaluate_perturbations", "perturbation_study", "plot_batch_histograms"]


def _blocks(G: np.ndarray):
    """Contact points p_i (n, 3) [m] and frames R_WC (n, 3, 3) read back from G's blocks [p× R; R]."""
    B = G.reshape(6, -1, 3).transpose(1, 0, 2)  # (n, 6, 3)
    R = B[:, 3:].copy()
    P = B[:, :3] @ R.transpose(0, 2, 1)  # p× = (p× R) R^T
    return np.stack([P[:, 2, 1], P[:, 0, 2], P[:, 1, 0]], axis=1), R


def _rotations(rotvecs: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotation matrices of (n, 3) rotation vectors [rad] (Rodrigues' formula, all at once)."""
    theta = np.linalg.norm(rotvecs, axis=1)
    small = theta < 1e-15
    k = rotvecs / np.where(small, 1.0, theta)[:, None]
    K = np.zeros((rotvecs.shape[0], 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -k[:, 2], k[:, 1], -k[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = k[:, 2], -k[:, 1], k[:, 0]
    s, c = np.sin(theta)[:, None, None], (1.0 - np.cos(theta))[:, None, None]
    R = np.eye(3) + s * K + c * (K @ K)
    R[small] = np.eye(3)
    return R


@array_equality
@dataclass(frozen=True)
class PerturbationStudy:
    """A picklable generator of perturbed grasps: ``study(i) -> (GraspModel, w_ext)``; ``len(study) = num``.

    Grasp i perturbs every contact of the nominal grasp: its point by a Gaussian offset
    (std ``sigma_position`` [m] per axis, world frame) and its frame by a rotation about a
    Gaussian rotation vector (std ``sigma_normal`` [rad] per axis), so the normal tilts by
    about ``sigma_normal · √2``. G is rebuilt from
    :func:`~drake_grasp.grasp.contact_grasp_block`; H keeps the nominal world-frame Jacobian
    rows ``J_i^T = H_i R_i^T`` re-expressed in the new frame, ``H_i' = J_i^T R_i'`` (exact for
    the frame rotation; for the moved point it keeps the nominal point's Jacobian, an error of
    order ``sigma_position`` over the link length). mu, the torque limits and w_ext stay.
    The random numbers of grasp i come from ``default_rng([seed, i])``: the same grasps
    whatever the workers or the chunking.
    """

    G: np.ndarray
    H: np.ndarray
    mu: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    contact_names: tuple
    w_ext: np.ndarray
    num: int
    sigma_position: float
    sigma_normal: float
    seed: int

    def __len__(self) -> int:
        return self.num

    def __call__(self, i: int):
        rng = np.random.default_rng([self.seed, int(i)])
        p, R = _blocks(self.G)
        n = p.shape[0]
        dp = rng.normal(scale=self.sigma_position, size=(n, 3))
        rv = rng.normal(scale=self.sigma_normal, size=(n, 3))
        Rc = _rotations(rv) @ R  # (n, 3, 3) the perturbed contact frames R_WC'
        # G_i = [p_i'× R_i'; R_i'] for all contacts at once (contact_grasp_block, stacked)
        G = np.concatenate([skew(p + dp) @ Rc, Rc], axis=1).transpose(1, 0, 2).reshape(6, 3 * n)
        # H_i' = J_i^T R_i' with J_i^T = H_i R_i^T
        Hb = self.H.reshape(-1, n, 3).transpose(1, 0, 2)  # (n, q, 3)
        H = (Hb @ R.transpose(0, 2, 1) @ Rc).transpose(1, 0, 2).reshape(-1, 3 * n)
        grasp = GraspModel(G, H, self.mu, self.tau_min, self.tau_max, self.contact_names)
        return grasp, self.w_ext


def perturbation_study(grasp: GraspModel, w_ext, num: int = 10_000, *, sigma_position: float = 2e-3,
                       sigma_normal: float = 0.05, seed: int = 0) -> PerturbationStudy:
    """Random perturbations of a grasp's contact points and normals (see :class:`PerturbationStudy`).

    Args:
        grasp: the nominal grasp; its G must be made of contact blocks ``[p× R_WC; R_WC]``
            (as every grasp from :func:`~drake_grasp.example.paper_example` or a plant is).
        w_ext: (6,) external wrench [N·m; N], kept for every grasp.
        num: number of grasps. sigma_position: [m] per axis. sigma_normal: [rad] per axis.
        seed: the study's seed, an integer >= 0.

    Raises:
        GraspInputError: a bad argument, or a G whose force blocks are not rotations.
    """
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    w = grasp.check_wrench(w_ext)
    for name, v in (("sigma_position", sigma_position), ("sigma_normal", sigma_normal)):
        if not (math.isfinite(number_or_nan(v)) and v >= 0):
            raise GraspInputError(f"{name} must be finite and >= 0; got {v!r}")
    if isinstance(num, bool) or not isinstance(num, (int, np.integer)) or num < 1:
        raise GraspInputError(f"num must be an integer >= 1; got {num!r}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise GraspInputError(f"seed must be an integer >= 0; got {seed!r}")
    _, R = _blocks(grasp.G)
    err = np.abs(np.einsum("nij,nik->njk", R, R) - np.eye(3)).max()
    if err > 1e-6:
        raise GraspInputError(f"grasp.G's force blocks must be contact frames (rotations); off by {err:.2g}")
    return PerturbationStudy(grasp.G, grasp.H, grasp.mu, grasp.tau_min, grasp.tau_max, grasp.contact_names, w,
                             int(num), float(sigma_position), float(sigma_normal), int(seed))


def evaluate_perturbations(num: int = 10_000, workers: int = 1, backend: str = "process", out=None,
                           figure_path=None, *, grasp: GraspModel | None = None, w_ext=None, mu: float | None = None,
                           sigma_position: float = 2e-3, sigma_normal: float = 0.05, seed: int = 0,
                           chunk_size: int = 64, progress: bool = True, client=None) -> dict:
    """The ``drake-grasp evaluate`` entry: a perturbation study of a grasp, its table and figure.

    Perturbs ``grasp`` (default: :func:`~drake_grasp.example.paper_example` at ``mu``, default 1,
    its torque limits, its weight as w_ext) ``num`` times (:func:`perturbation_study`), evaluates
    closure, Problem 6 and the active ε (:func:`evaluate_grasps`; torques scaled by the nominal
    grasp's L for all) to ``out`` (a table path; None: no file, the rows are read for the stats in a
    temporary folder and discarded; ``drake-grasp evaluate`` writes ``perturbations.parquet``), and
    writes :func:`plot_batch_histograms` to ``figure_path`` if given.

    Args:
        grasp: the nominal grasp (any GraspModel from a plant, e.g. ``scene.grasp(context)`` or
            :func:`~drake_grasp.hand_analysis.hand_grasp`); with it, ``w_ext`` (6,) [N·m; N] is
            required and ``mu`` must be None (the grasp carries its own).
        mu: the paper example's friction coefficient (default 1.0).

    Returns:
        The :func:`evaluate_grasps` summary plus ``stats``: per metric the count of finite
        values, median, 5th and 95th percentiles, and the fraction closed / feasible.

    Raises:
        GraspInputError: ``w_ext`` without ``grasp`` or the reverse, ``mu`` with ``grasp``, or a bad argument.
    """
    progress = check_flag("progress", progress)
    if figure_path is not None:  # before the work, by its name (a bad suffix failed after the whole batch)
        check_figure_path(figure_path, "figure_path")
    if grasp is None:
        if w_ext is not None:
            raise GraspInputError("w_ext applies with grasp= (the paper example brings its weight)")
        from drake_grasp.example import paper_example

        grasp, w = paper_example(1.0 if mu is None else mu)
    else:
        if mu is not None:
            raise GraspInputError("mu applies to the paper example; a grasp= carries its own (GraspModel(mu=...))")
        if w_ext is None:
            raise GraspInputError("grasp= needs w_ext, the (6,) external wrench [torque; force] every perturbed "
                                  "grasp must hold (e.g. the object's weight)")
        w = w_ext
    study = perturbation_study(grasp, w, num, sigma_position=sigma_position, sigma_normal=sigma_normal, seed=seed)
    scratch = None
    if out is None:  # (it had written perturbations.parquet into whatever folder the caller ran in)
        scratch = tempfile.TemporaryDirectory(prefix="drake_grasp_perturbations_")
        out = os.path.join(scratch.name, "t.parquet" if table_format("x.parquet") == "parquet" else "t.npz")
    try:
        with warnings.catch_warnings():  # (out=None: a partial table's warning would name a file about to go)
            if scratch is not None:
                warnings.filterwarnings("ignore", message="evaluate_grasps stopped after")
            summary = evaluate_grasps(study, workers=workers, backend=backend, out=out, chunk_size=chunk_size,
                                      progress=progress, client=client, torque_scale=default_torque_scale(grasp))
        table = read_table(out, columns=("closure_margin", "problem6_cost", "active_epsilon", "error",
                                         "closure_closed", "problem6_success"))
        if figure_path is not None:
            summary["figure"] = os.fspath(plot_batch_histograms(out, figure_path))
    finally:
        if scratch is not None:
            scratch.cleanup()
    if scratch is not None:
        summary["out"] = None
    stats = {}
    for key in ("closure_margin", "problem6_cost", "active_epsilon"):
        v = table[key][np.isfinite(table[key])]
        stats[key] = {"finite": int(v.size), "median": float(np.median(v)) if v.size else float("nan"),
                      "p05": float(np.percentile(v, 5)) if v.size else float("nan"),
                      "p95": float(np.percentile(v, 95)) if v.size else float("nan")}
    # Fractions of the grasps evaluated without error (an errored row is neither closed nor feasible).
    ok = np.asarray(table["error"]) == ""
    stats["evaluated"] = int(np.count_nonzero(ok))
    stats["closed_fraction"] = float(np.mean(table["closure_closed"][ok])) if ok.any() else float("nan")
    stats["problem6_feasible_fraction"] = float(np.mean(table["problem6_success"][ok])) if ok.any() else float("nan")
    summary["stats"] = stats
    summary["sigma_position"], summary["sigma_normal"], summary["seed"] = sigma_position, sigma_normal, seed
    mu_all = np.asarray(grasp.mu, dtype=float).reshape(-1)
    summary["mu"] = float(mu_all[0]) if np.all(mu_all == mu_all[0]) else mu_all.tolist()  # one number when uniform
    return summary


def plot_batch_histograms(table_path, path=None):
    """Histograms of closure margin, Problem 6 cost and active ε from a batch table.

    Returns the figure, or writes a PNG and returns ``path``. matplotlib is imported lazily.
    """
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    t = read_table(table_path)
    panels = [("closure_margin", "force-closure margin (Prop. 1) [-]", "tab:green"),
              ("problem6_cost", "Problem 6 cost min ||tau|| [N·m]", "tab:orange"),
              ("active_epsilon", "active ε (12 axis directions) [N]", "tab:blue")]
    panels = [p for p in panels if p[0] in t]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.0 * len(panels), 3.8), squeeze=False)
    n = t["index"].size
    for ax, (key, label, color) in zip(axes[0], panels, strict=True):
        v = t[key]
        ok = np.isfinite(v)
        if ok.any():
            ax.hist(v[ok], bins=40, color=color, alpha=0.85)
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))  # counts of grasps
        else:  # e.g. Problem 6 infeasible for every grasp: say so, not an empty frame
            ax.text(0.5, 0.5, "no finite value\n(every grasp infeasible or failed)", ha="center", va="center",
                    transform=ax.transAxes, fontsize=9)
            ax.set_xticks([])
            ax.set_yticks([])
        ax.set_xlabel(label)
        ax.set_ylabel("grasps")
        ax.set_title(f"{int(ok.sum())} of {n} finite", fontsize=9)
        ax.grid(True, alpha=0.3)
    errors = int(np.count_nonzero(t["error"] != ""))
    caption = (f"{n} grasps, {errors} with errors. Problem 6 cost is NaN where the active problem is infeasible; "
               "active ε is 0 where the weight alone cannot be held actively. Look for the spread and for mass at 0.")
    return finish_figure(fig, caption, path, bottom=0.1)


