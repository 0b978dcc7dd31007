"""Batch evaluation of many grasps: a table of metrics, streamed to a file, on processes or Dask.

:func:`evaluate_grasps` evaluates grasps given as :class:`~drake_grasp.grasp.GraspModel`
objects, as ``(G, H, mu, tau_min, tau_max[, w_ext])`` tuples, or by a callable ``f(i)`` that
makes grasp i (e.g. :func:`~drake_grasp.perturbation.perturbation_study`): force closure (Proposition 1), the paper's
Problem 6 (min ||tau|| with active forces) and the active ε of
:func:`~drake_grasp.resistance.active_epsilon` over the 12 axis directions, optionally the
standard measures of :func:`~drake_grasp.quality.grasp_quality`. One row per grasp; a grasp
that fails (bad matrices, a solver exception) gets its message in the ``error`` column, the
metrics computed before the failure, and the empty value of each other column (NaN for numbers,
False for flags, -1 for ``num_contacts``, "" for labels): read a flag only where ``error`` is
"". A closure solve that fails leaves its margin NaN (``closed`` False); nothing is raised.

* With the ``clarabel`` package (the ``scale`` extra) and ``solver="clarabel"``, the closure
  margin, Problem 6 and the resistances are handed to Clarabel directly
  (:mod:`drake_grasp.batch_programs`: the same programs, Problem 6 and the resistance with the
  joint torques u = H x as variables, no :func:`~drake_grasp.subspaces.decompose`); a grasp or
  solve that path does not cover falls back to the Drake programs, metric by metric. The table is the same either
  way to the solvers' tolerance (~1e-7 relative; ``tests/test_batch_programs.py``) on the paper hand. The
  direct path leaves out the rows of idle actuators (zero rows of H: the Shadow hand's two; their torque is 0
  whatever x), which made the whole grasp fall back before (1.5x slower).

* Work is cut into chunks of ``chunk_size`` grasps (smaller ones at the end, so the workers
  finish together); one worker evaluates one chunk with
  programs built once per worker process and updated per grasp (rebuilt only when the sizes
  change), and returns the chunk's columns (~1.3 kB a grasp as numpy columns, most of it
  the fixed-width error and status strings; forces are not kept).
  At most ``2 × workers`` chunks are in flight, so memory stays bounded whatever ``num``.
* ``backend="process"``: ``workers`` spawned processes of a
  :class:`concurrent.futures.ProcessPoolExecutor`, one BLAS thread each, this process
  submitting and collecting (``workers=1`` runs in this process only); or the workers of a
  :class:`~drake_grasp.batch_backends.ProcessPool` (``pool=``) started once for many calls,
  as a Dask client is. Spawning re-imports
  the caller's main module: a script must call :func:`evaluate_grasps` under
  ``if __name__ == "__main__":``. Each worker pays one pydrake import at start-up.
  ``backend="dask"``: the same chunk function on a ``dask.distributed``
  Client: ``client=`` one you made (``Client("tcp://host:8786")`` for a real scheduler, whose
  workers need drake_grasp installed), or a ``LocalCluster(n_workers=workers,
  threads_per_worker=1)`` made and closed here.
* Output: Parquet (pyarrow) streamed one row group per chunk, or, without pyarrow or for a path
  ending ``.npz``, a NumPy ``.npz`` written at the end (the columns are held in memory
  until then: ~1.3 kB a grasp). Rows are written as chunks finish (not in index order);
  :func:`read_table` returns them sorted by ``index``.

The Dask and pyarrow pieces, and tqdm's progress bar, come with the ``scale`` extra
(``pip install drake_grasp[scale]``); without tqdm there is no bar.
"""

from __future__ import annotations

import importlib.util
import logging
import os
import pickle
import threading
import time
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from drake_grasp import batch_programs
from drake_grasp._bases import active_internal_basis
from drake_grasp.analysis import active_force_closure, force_closure
from drake_grasp.batch_backends import ProcessPool, chunk_bounds, run_dask, run_pool
from drake_grasp.batch_progress import progress_bar
from drake_grasp.batch_table import TableWriter, check_output, read_table, table_format
from drake_grasp.errors import GraspInputError, check_choice, check_flag
from drake_grasp.grasp import GraspModel, float_array
from drake_grasp.programs import ForceProgram
from drake_grasp.quality import grasp_quality
from drake_grasp.residuals import check_residuals
from drake_grasp.resistance import AXIS_LABELS, ResistanceProgram, active_epsilon, axis_directions
from drake_grasp.solvers import is_infeasible, make_solver
from drake_grasp.subspaces import decompose
from drake_grasp.wrench_metric import check_positive, default_torque_scale

__all__ = [
    "BACKENDS",
    "METRICS",
    "ProcessPool",
    "evaluate_grasps",
    "read_table",
    "table_format",
]

METRICS = ("closure", "active_closure", "problem6", "active_epsilon", "quality")
BACKENDS = ("process", "dask")

# Clarabel without equilibration and iterative refinement: about half the time per solve on
# these small, well-scaled problems, the same resistances to ~1e-9 (measured on the paper example).
_BATCH_OPTIONS = {"equilibrate_enable": 0, "iterative_refinement_enable": 0}
_RANK_RTOL = 1e-9  # decompose's default rtol for rank G
_CLOSURE_TOL = 1e-6  # force_closure's default tol (relative to min mu)
_AXES = axis_directions()  # (12, 6) unit axis directions in AXIS_LABELS order


def _axis_unit_scale(L: float) -> np.ndarray:
    """(12,) factor from t [N] to each axis's own unit: L for torque axes (N·m), 1 for force axes (N)."""
    return np.where(np.arange(12) < 6, L, 1.0)


def _columns(metrics) -> dict:
    """Column name -> numpy dtype, in table order."""
    cols = {"index": np.int64, "error": "U200", "num_contacts": np.int64}
    if "closure" in metrics:
        cols.update({"closure_closed": np.bool_, "closure_margin": np.float64})
    if "active_closure" in metrics:
        cols.update({"active_closure_closed": np.bool_, "active_closure_margin": np.float64})
    if "problem6" in metrics:
        cols.update({"problem6_success": np.bool_, "problem6_cost": np.float64, "problem6_status": "U80"})
    if "active_epsilon" in metrics:
        cols.update({"active_epsilon": np.float64, "active_epsilon_label": "U8", "active_epsilon_feasible": np.bool_,
                     "active_epsilon_capped": np.bool_})
        cols.update({f"resistance_{lab}": np.float64 for lab in AXIS_LABELS})
    if "quality" in metrics:
        cols.update({k: np.float64 for k in ("epsilon_l1", "epsilon_linf", "volume", "sigma_min", "isotropy")})
    return cols


def _empty(dtype):
    if dtype == np.float64:
        return float("nan")
    if dtype == np.bool_:
        return False
    if dtype == np.int64:
        return -1
    return ""


def _as_grasp(item, w_default):
    """(GraspModel, w_ext) from a GraspModel, a (grasp, w_ext) pair or a (G, H, mu, tau_min, tau_max[, w]) tuple."""
    if isinstance(item, GraspModel):
        grasp, w = item, w_default
    elif isinstance(item, tuple) and len(item) == 2 and isinstance(item[0], GraspModel):
        grasp, w = item
    elif isinstance(item, (tuple, list)) and len(item) in (5, 6):
        grasp = GraspModel(item[0], item[1], item[2], item[3], item[4])
        w = item[5] if len(item) == 6 else w_default
    else:
        raise GraspInputError(
            "a grasp must be a GraspModel, (GraspModel, w_ext) or (G, H, mu, tau_min, tau_max[, w_ext]); "
            f"got {type(item).__name__}")
    if w is None:
        raise GraspInputError("w_ext is required (give it to evaluate_grasps or with each grasp)")
    return grasp, grasp.check_wrench(w)


class _Worker:
    """Per-process state: programs built once and updated per grasp (rebuilt when sizes change).

    With the ``clarabel`` package and ``solver="clarabel"`` the closure margin, Problem 6 and the
    resistances go to Clarabel directly (:class:`~drake_grasp.batch_programs.BatchPrograms`:
    the same programs, Problem 6 and the resistance over the joint torques u = H x); a grasp the
    direct path does not cover (rank G < 6, dim U_AI != q, a solve not ending Solved after its
    retries) falls back, per metric, to the Drake programs below. ``direct=False`` uses the Drake programs only.
    """

    def __init__(self, metrics, solver, direct: bool = True):
        self.metrics, self.solver = tuple(metrics), solver
        self.p6 = None
        self.res = None
        self.direct = None
        if direct and solver == "clarabel" and batch_programs.available():
            self.direct = batch_programs.BatchPrograms()
        self.fallbacks = 0  # grasps (metrics) the direct path handed to the Drake programs

    def problem6(self, grasp, sub, w):
        """``(ok, cost, status)`` of Problem 6: the controller's fast preset first (with its retry at
        default settings on a numerical failure); an answer beyond the residual tolerances (as
        :func:`~drake_grasp.analysis.optimize_forces` checks them) or an infeasibility claim is solved
        again at Clarabel's default settings, whose answer stands (the fast preset called a grasp
        with mu = 1e-5 infeasible that the default settings solve)."""
        r = sub.V_PI.shape[1]
        key = (grasp.num_contacts, grasp.num_actuators, tuple(grasp.mu), grasp.has_torque_limits)
        if self.p6 is None or self.p6[0] != key:
            self.p6 = (key, *(ForceProgram(grasp.num_contacts, grasp.num_actuators, problem=6, solver=self.solver,
                                           fast=fast, mu=grasp.mu, torque_limits=grasp.has_torque_limits,
                                           num_passive_internal=r) for fast in (True, False)))
        status = ""
        for fp in self.p6[1:]:
            fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
            x, success, info, _ = fp.solve()
            status = f"{status}; then {info.status}" if status else info.status
            if success:
                problem, _, _ = check_residuals(grasp, w, x, fp.mu_design, fp.min_normal_force)
                if problem is None:
                    return True, fp.cost_at(x), status
                status = f"{status}; {problem}"
        return False, float("nan"), status

    def epsilon(self, grasp, sub, w, holds=None, torque_scale=None):
        if self.res is None:
            self.res = ResistanceProgram(grasp, w, solver=self.solver, subspaces=sub,
                                         solver_options=_BATCH_OPTIONS if self.solver == "clarabel" else None)
        e = active_epsilon(grasp, w, program=self.res, subspaces=sub, holds_w_ext=holds, torque_scale=torque_scale)
        return e.epsilon, e.label, bool(e.feasible.all()), e.per_direction(), bool(e.capped[int(np.argmin(e.t))])

    def _closure(self, grasp, subspaces, active: bool):
        if not active and self.direct is not None:
            s = np.linalg.svd(grasp.G, compute_uv=False)
            rank = int(np.sum(s > _RANK_RTOL * s[0])) if s[0] > 0 else 0  # decompose's rule for rank G
            ok, margin, _ = self.direct.closure_margin(grasp.G, grasp.mu)
            if ok:
                return rank == 6 and margin > _CLOSURE_TOL * float(np.min(grasp.mu)), margin
            self.fallbacks += 1
        f = active_force_closure if active else force_closure
        c = f(grasp, solver=self.solver, subspaces=subspaces())
        return c.closed, c.margin

    def _direct_epsilon(self, grasp, holds, torque_scale):
        """(epsilon, label, feasible, per-direction dict) on the direct path, or None to fall back."""
        L = default_torque_scale(grasp) if torque_scale is None else check_positive("torque_scale", torque_scale)
        if not holds[0]:  # w_ext alone not held: every direction resists 0 (as active_epsilon reports)
            return 0.0, AXIS_LABELS[0], False, dict.fromkeys(AXIS_LABELS, 0.0), False
        ok, t, capped = self.direct.resistances(grasp.G, _AXES * np.array([L, L, L, 1.0, 1.0, 1.0]))
        if not ok:
            return None
        arg = int(np.argmin(t))
        mags = t * _axis_unit_scale(L)  # N·m for torque axes (t L), N for force axes
        return float(t[arg]), AXIS_LABELS[arg], True, dict(zip(AXIS_LABELS, mags.tolist(), strict=True)), \
            bool(capped[arg])

    def row(self, item, w_default, torque_scale=None, out: dict | None = None) -> dict:
        """The metrics of one grasp, written into ``out`` as they come (a later metric's exception
        keeps the earlier ones)."""
        grasp, w = _as_grasp(item, w_default)
        row = {} if out is None else out
        row["num_contacts"] = grasp.num_contacts
        m = self.metrics
        cache = []

        def subspaces():  # decompose only where a metric needs it (the Drake path, active closure)
            if not cache:
                cache.append(decompose(grasp))
            return cache[0]

        if "closure" in m:
            row["closure_closed"], row["closure_margin"] = self._closure(grasp, subspaces, False)
        if "active_closure" in m:
            row["active_closure_closed"], row["active_closure_margin"] = self._closure(grasp, subspaces, True)
        basis = None
        if self.direct is not None and ("problem6" in m or "active_epsilon" in m):
            H, lo, hi = batch_programs.moving_rows(grasp)
            basis = None if H is None else active_internal_basis(grasp.G, H, w)
            if basis is None or not self.direct.set_grasp(H, grasp.mu, lo, hi, *basis):
                basis = None
                self.fallbacks += 1
        holds = None
        if "problem6" in m or (basis is not None and "active_epsilon" in m):
            ok = None
            if basis is not None:
                ok, cost, status = self.direct.problem6()
                if not ok and not is_infeasible(status):
                    ok = None
                    self.fallbacks += 1
            if ok is None:
                ok, cost, status = self.problem6(grasp, subspaces(), w)
            if "problem6" in m:
                row.update(problem6_success=ok, problem6_cost=cost, problem6_status=status[:80])
            # Problem 6's feasible set is the resistance program's at t = 0: its answer saves a solve
            # (the last solve's verdict: "...; then ..." when the default settings solved again).
            if ok or is_infeasible(status.rsplit("; then ", 1)[-1]):
                holds = (ok, status)
        if "active_epsilon" in m:
            e = None
            if basis is not None and holds is not None:
                e = self._direct_epsilon(grasp, holds, torque_scale)
                if e is None:
                    self.fallbacks += 1
            if e is None:
                e = self.epsilon(grasp, subspaces(), w, holds, torque_scale)
            row["active_epsilon"], row["active_epsilon_label"], row["active_epsilon_feasible"] = e[:3]
            row["active_epsilon_capped"] = e[4]  # the weakest direction reached the cap: epsilon is a lower bound
            row.update({f"resistance_{k}": v for k, v in e[3].items()})
        if "quality" in m:
            q = grasp_quality(grasp, linf_method="search")
            row.update(epsilon_l1=q.epsilon_l1, epsilon_linf=q.epsilon_linf, volume=q.volume,
                       sigma_min=q.sigma_min, isotropy=q.isotropy)
        return row


# The per-thread workers (their programs and solver objects are not thread-safe: a Dask worker with two
# threads shared one, and a user's run got "Already borrowed" errors and 13 rows of wrong values).
_WORKERS = threading.local()


def _quiet(record) -> bool:
    return not (record.levelno <= logging.INFO and str(record.msg).startswith("Clarabel returns"))


_QUIET = _quiet


def _evaluate_chunk(source, start: int, stop: int, metrics, w_ext, solver, torque_scale=None) -> dict:
    """Evaluates grasps start..stop-1 of ``source`` (a callable of the index, or the chunk's own items).

    Returns the chunk's columns as numpy arrays. The worker (programs built once) is kept per
    thread of the process (a thread-local module global), so it lives as long as the thread.
    """
    key = (tuple(metrics), solver)
    workers = _WORKERS.__dict__
    worker = workers.get(key)
    if worker is None:
        worker = workers[key] = _Worker(metrics, solver)
    cols = _columns(metrics)
    rows = []
    drake_log = logging.getLogger("drake")
    drake_log.addFilter(_QUIET)  # statuses are in the table; no INFO line per failed solve
    try:
        for k, i in enumerate(range(start, stop)):
            row = {"index": i, "error": ""}
            try:
                item = source(i) if callable(source) else source[k]
                worker.row(item, w_ext, torque_scale, out=row)
            except Exception as exc:  # recorded, never raised: one bad grasp must not end a batch
                row["error"] = f"{type(exc).__name__}: {exc}"[:200]
            rows.append(row)
    finally:
        drake_log.removeFilter(_QUIET)
    return {name: np.array([r.get(name, _empty(dt)) for r in rows], dtype=dt) for name, dt in cols.items()}


def evaluate_grasps(grasps_or_configurations, *, metrics=("closure", "problem6", "active_epsilon"), w_ext=None,
                    num: int | None = None, workers: int = 1, backend: str = "process", out=None,
                    chunk_size: int = 64, progress: bool = True, client=None, solver: str = "clarabel",
                    torque_scale: float | None = None, pool=None) -> dict:
    """Evaluates many grasps; streams one row per grasp to ``out``; returns a summary.

    Args:
        grasps_or_configurations: a sequence of GraspModel, ``(GraspModel, w_ext)`` or
            ``(G, H, mu, tau_min, tau_max[, w_ext])`` items; or a callable ``f(i)`` returning such
            an item for index i (with ``num``, or an object with ``__len__``): only indices
            travel to the workers then, and memory stays bounded whatever ``num``; a generator or
            another iterable is read into a list first. For ``workers > 1`` the items or the
            callable must pickle (a callable is checked before any work).
        metrics: any of :data:`METRICS`: "closure" (Proposition 1 margin, dimensionless),
            "active_closure" (Proposition 2), "problem6" (the min ||tau|| [N·m] with active forces,
            with its status), "active_epsilon" (N; the 12 axis resistances, N·m for torque axes
            and N for force axes, see :func:`~drake_grasp.resistance.active_epsilon`), "quality"
            (:func:`~drake_grasp.quality.grasp_quality` with the L∞ search: the slowest metric).
        w_ext: (6,) external wrench [N·m; N] for items that carry none.
        num: number of grasps for a callable source.
        workers: processes (or Dask workers for a LocalCluster made here); with ``pool``, the
            pool's (1, the default, or the same number).
        backend: "process" (default) or "dask".
        out: table path (".parquet" streams with pyarrow; ".npz": NumPy, written at the end), or None;
            checked before any work (suffix, folder). An empty input writes an empty table.
        chunk_size: grasps per task. progress: a tqdm bar when tqdm is installed.
        client: a ``dask.distributed.Client`` for ``backend="dask"`` (default: a LocalCluster).
        pool: a :class:`~drake_grasp.batch_backends.ProcessPool` for ``backend="process"``: its
            workers, started once for many calls (as ``client`` is for Dask), instead of
            ``workers`` processes spawned for this call.
        solver: "clarabel" (default), "scs" or "csdp".
        torque_scale: L [m] of the active ε's scaled metric for every grasp (default: each
            grasp's own :func:`~drake_grasp.wrench_metric.default_torque_scale`; give one L to compare
            the ε of many grasps on one scale). The per-axis resistances are in N·m / N either way.

    The ``active_epsilon`` columns carry ``active_epsilon_capped``: the weakest direction reached the
    resistance program's cap (no torque limit bounds it), so the value is a lower bound.

    Returns:
        dict: ``num``, ``errors`` (rows with an error), ``seconds``, ``grasps_per_s``, ``out``,
        ``format``, ``backend``, ``workers``, ``metrics``, ``columns``.

    Raises:
        GraspInputError: for bad arguments (unknown metric, backend or solver, workers < 1, num < 0,
            no length, torque_scale <= 0, an ``out`` that cannot be written, a callable that does not
            pickle for workers, a pool that is closed, not a ProcessPool, with another backend or
            another workers count), before any grasp is evaluated.
    """
    source = grasps_or_configurations
    if metrics is None or not isinstance(metrics, (str, Sequence, set, frozenset)):
        raise GraspInputError(f"metrics must be names from {METRICS}; got {metrics!r}")
    metrics = (metrics,) if isinstance(metrics, str) else tuple(metrics)
    bad = [m for m in metrics if m not in METRICS]
    if bad or not metrics:
        raise GraspInputError(f"metrics must be a nonempty subset of {METRICS}; got {metrics!r}")
    check_choice("backend", backend, BACKENDS)
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise GraspInputError(f"workers must be an integer >= 1; got {workers!r}")
    if pool is not None:
        if not isinstance(pool, ProcessPool):
            raise GraspInputError(f"pool must be a drake_grasp.batch.ProcessPool; got {type(pool).__name__}")
        if backend != "process":
            raise GraspInputError(f"pool is for backend='process'; got backend={backend!r} (Dask takes client=)")
        if pool.closed:
            raise GraspInputError("pool is closed")
        if workers not in (1, pool.workers):
            raise GraspInputError(f"workers={workers!r} does not match the pool's {pool.workers} workers")
        workers = pool.workers
    if client is not None and backend != "dask":
        raise GraspInputError(f"client is for backend='dask'; got backend={backend!r} (the process backend: pool=)")
    if backend == "dask" and importlib.util.find_spec("distributed") is None:  # before any work or output
        raise GraspInputError('backend="dask" needs dask.distributed: pip install "drake_grasp[scale]"')
    if client is not None and not (hasattr(client, "submit") and hasattr(client, "nthreads")):
        raise GraspInputError(f"client must be a dask.distributed.Client; got {type(client).__name__}")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise GraspInputError(f"chunk_size must be an integer >= 1; got {chunk_size!r}")
    if w_ext is not None:
        w_ext = float_array("w_ext", w_ext)
        if w_ext.shape != (6,) or not np.all(np.isfinite(w_ext)):
            raise GraspInputError(f"w_ext must be a finite (6,) [torque; force]; got shape {w_ext.shape}")
    progress = False if progress is None else check_flag("progress", progress)  # ("x" had been taken as true)
    if num is not None and (isinstance(num, bool) or not isinstance(num, (int, np.integer)) or num < 0):
        raise GraspInputError(f"num must be None or an integer >= 0; got {num!r}")
    if torque_scale is not None:
        torque_scale = check_positive("torque_scale", torque_scale)
    make_solver(solver)  # an unknown or unavailable solver is the call's error, not every row's
    if out is not None:  # one path for the check and the writer ("~" expanded once)
        if not isinstance(out, (str, os.PathLike)):
            raise GraspInputError(f"out must be None or a table path (.parquet or .npz); got {out!r}")
        out = Path(os.fspath(out)).expanduser()
    check_output(out)
    if callable(source) and not isinstance(source, (GraspModel, Sequence)) and (workers > 1 or backend == "dask"):
        try:
            pickle.dumps(source)
        except (pickle.PicklingError, AttributeError, TypeError) as exc:
            raise GraspInputError(f"a callable source must pickle for workers > 1 or Dask (define it at module "
                                  f"level, or use functools.partial): {exc}") from None
    if callable(source) and not isinstance(source, (GraspModel, Sequence)):
        total = num if num is not None else (len(source) if hasattr(source, "__len__") else None)
        if total is None:
            raise GraspInputError("num is required for a callable source without __len__")
    else:
        if isinstance(source, GraspModel):
            source = [source]
        if isinstance(source, (str, bytes)) or not hasattr(source, "__iter__"):  # (None, 5: a raw TypeError)
            raise GraspInputError("grasps_or_configurations must be a sequence of grasps or (grasp, w_ext), or a "
                                  f"callable i -> grasp with num=; got {type(source).__name__}")
        source = list(source) if not isinstance(source, Sequence) else source
        total = len(source) if num is None else min(int(num), len(source))
    total = int(total)
    fmt = table_format(out)
    writer = TableWriter(None if out is None else os.fspath(out), fmt, _columns(metrics))
    bounds = chunk_bounds(total, int(chunk_size), int(workers))

    def task_args(b):
        start, stop = b
        src = source if callable(source) else source[start:stop]
        return (src, start, stop, metrics, w_ext, solver, torque_scale)

    bar = progress_bar(total, progress)
    errors = 0
    t0 = time.perf_counter()

    def take(chunk):
        nonlocal errors
        writer.write(chunk)
        errors += int(np.count_nonzero(chunk["error"] != ""))
        if bar is not None:
            bar.update(len(chunk["index"]))

    complete = False
    try:
        if backend == "process" and workers == 1 and pool is None:
            for b in bounds:
                take(_evaluate_chunk(*task_args(b)))
        elif backend == "process":
            run_pool(_evaluate_chunk, bounds, task_args, take, workers, pool)
        else:
            run_dask(_evaluate_chunk, bounds, task_args, take, workers, client)
        complete = True
    finally:
        written = writer.close(complete)
        if bar is not None:
            bar.close()
        if not complete and out is not None:  # interrupted or failed: say what was kept, out untouched
            warnings.warn(f"evaluate_grasps stopped after {writer.rows} of {total} grasps: "
                          + (f"their rows are in {written}; " if written else "no rows kept; ")
                          + f"{os.fspath(out)} was left as it was",
                          stacklevel=2)
    seconds = time.perf_counter() - t0
    if client is not None:  # the cluster's workers, not the workers argument (unused with a client)
        try:
            workers = len(client.scheduler_info().get("workers", {})) or workers
        except Exception:  # a client that cannot say: the argument's count stands
            pass
    return {"num": total, "errors": errors, "seconds": seconds, "grasps_per_s": total / seconds if seconds else 0.0,
            "out": None if out is None else os.fspath(out), "format": fmt, "backend": backend, "workers": int(workers),
            "metrics": list(metrics), "columns": list(_columns(metrics))}


_MOVED = ("PerturbationStudy", "evaluate_perturbations", "perturbation_study", "plot_batch_histograms")


def __getattr__(name: str):
    """The perturbation study moved to :mod:`drake_grasp.perturbation`; its names still import from here.

    Looked up lazily (PEP 562): perturbation imports this module, so an import at the top would be circular.
    """
    if name in _MOVED:
        from drake_grasp import perturbation

        return getattr(perturbation, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
