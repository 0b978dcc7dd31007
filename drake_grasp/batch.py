"""Batch evaluation of many grasps: a table of metrics, streamed to a file, on processes or Dask.

:func:`evaluate_grasps` evaluates grasps given as :class:`~drake_grasp.grasp.GraspModel`
objects, as ``(G, H, mu, tau_min, tau_max[, w_ext])`` tuples, or by a callable ``f(i)`` that
makes grasp i (e.g. :func:`perturbation_study`): force closure (Proposition 1), the paper's
Problem 6 (min ||tau|| with active forces) and the active ε of
:func:`~drake_grasp.quality.active_epsilon` over the 12 axis directions, optionally the
standard measures of :func:`~drake_grasp.quality.grasp_quality`. One row per grasp; a grasp
that fails (bad matrices, a solver exception) gets its message in the ``error`` column and
NaN metrics; nothing is raised for it.

* Work is cut into chunks of ``chunk_size`` grasps; one worker evaluates one chunk with
  programs built once per worker process and updated per grasp (rebuilt only when the sizes
  change), and returns the chunk's columns (~1.3 kB a grasp as numpy columns, most of it
  the fixed-width error and status strings; forces are not kept).
  At most ``2 × workers`` chunks are in flight, so memory stays bounded whatever ``num``.
* ``backend="process"``: :class:`concurrent.futures.ProcessPoolExecutor` with spawned
  processes, one BLAS thread each (``workers=1`` runs in this process). Spawning re-imports
  the caller's main module: a script must call :func:`evaluate_grasps` under
  ``if __name__ == "__main__":``. Start-up is ~0.5-1 s for two workers (importing pydrake).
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

import contextlib
import itertools
import logging
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drake_grasp.analysis import active_force_closure, force_closure
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel
from drake_grasp.programs import ForceProgram
from drake_grasp.quality import AXIS_LABELS, ResistanceProgram, active_epsilon, default_torque_scale, grasp_quality
from drake_grasp.subspaces import decompose

__all__ = [
    "BACKENDS",
    "METRICS",
    "PerturbationStudy",
    "evaluate_grasps",
    "evaluate_perturbations",
    "perturbation_study",
    "plot_batch_histograms",
    "read_table",
]

METRICS = ("closure", "active_closure", "problem6", "active_epsilon", "quality")
BACKENDS = ("process", "dask")

# Clarabel without equilibration and iterative refinement: about half the time per solve on
# these small, well-scaled problems, the same resistances to ~1e-9 (measured on the paper example).
_BATCH_OPTIONS = {"equilibrate_enable": 0, "iterative_refinement_enable": 0}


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
        cols.update({"active_epsilon": np.float64, "active_epsilon_label": "U8", "active_epsilon_feasible": np.bool_})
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
    """Per-process state: programs built once and updated per grasp (rebuilt when sizes change)."""

    def __init__(self, metrics, solver):
        self.metrics, self.solver = tuple(metrics), solver
        self.p6 = None
        self.res = None

    def problem6(self, grasp, sub, w):
        r = sub.V_PI.shape[1]
        key = (grasp.num_contacts, grasp.num_actuators, tuple(grasp.mu), grasp.has_torque_limits)
        if self.p6 is None or self.p6[0] != key:
            # fast=True: the controller's preset, with its retry at default settings on a numerical failure.
            fp = ForceProgram(grasp.num_contacts, grasp.num_actuators, problem=6, solver=self.solver, fast=True,
                              mu=grasp.mu, torque_limits=grasp.has_torque_limits, num_passive_internal=r)
            self.p6 = (key, fp)
        fp = self.p6[1]
        fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
        x, success, info, _ = fp.solve()
        return success, (fp.cost_at(x) if success else float("nan")), info.status

    def epsilon(self, grasp, sub, w, holds=None, torque_scale=None):
        if self.res is None:
            self.res = ResistanceProgram(grasp, w, solver=self.solver, solver_options=_BATCH_OPTIONS, subspaces=sub)
        return active_epsilon(grasp, w, program=self.res, subspaces=sub, holds_w_ext=holds,
                              torque_scale=torque_scale)

    def row(self, item, w_default, torque_scale=None) -> dict:
        grasp, w = _as_grasp(item, w_default)
        row = {"num_contacts": grasp.num_contacts}
        m = self.metrics
        sub = decompose(grasp)
        if "closure" in m:
            c = force_closure(grasp, solver=self.solver, subspaces=sub)
            row.update(closure_closed=c.closed, closure_margin=c.margin)
        if "active_closure" in m:
            c = active_force_closure(grasp, solver=self.solver, subspaces=sub)
            row.update(active_closure_closed=c.closed, active_closure_margin=c.margin)
        holds = None
        if "problem6" in m:
            ok, cost, status = self.problem6(grasp, sub, w)
            row.update(problem6_success=ok, problem6_cost=cost, problem6_status=status[:80])
            # Problem 6's feasible set is the resistance program's at t = 0: its answer saves a solve.
            if ok or "Infeasible" in status:
                holds = (ok, status)
        if "active_epsilon" in m:
            e = self.epsilon(grasp, sub, w, holds, torque_scale)
            row.update(active_epsilon=e.epsilon, active_epsilon_label=e.label,
                       active_epsilon_feasible=bool(e.feasible.all()))
            row.update({f"resistance_{k}": v for k, v in e.per_direction().items()})
        if "quality" in m:
            q = grasp_quality(grasp, linf_method="search")
            row.update(epsilon_l1=q.epsilon_l1, epsilon_linf=q.epsilon_linf, volume=q.volume,
                       sigma_min=q.sigma_min, isotropy=q.isotropy)
        return row


_WORKERS: dict = {}


def _quiet(record) -> bool:
    return not (record.levelno <= logging.INFO and str(record.msg).startswith("Clarabel returns"))


_QUIET = _quiet


def _evaluate_chunk(source, start: int, stop: int, metrics, w_ext, solver, torque_scale=None) -> dict:
    """Evaluates grasps start..stop-1 of ``source`` (a callable of the index, or the chunk's own items).

    Returns the chunk's columns as numpy arrays. The per-process worker (programs built once)
    is kept in a module global, so it lives as long as the process.
    """
    key = (tuple(metrics), solver)
    worker = _WORKERS.get(key)
    if worker is None:
        worker = _WORKERS[key] = _Worker(metrics, solver)
    cols = _columns(metrics)
    rows = []
    drake_log = logging.getLogger("drake")
    drake_log.addFilter(_QUIET)  # statuses are in the table; no INFO line per failed solve
    try:
        for k, i in enumerate(range(start, stop)):
            row = {"index": i, "error": ""}
            try:
                item = source(i) if callable(source) else source[k]
                row.update(worker.row(item, w_ext, torque_scale))
            except Exception as exc:  # recorded, never raised: one bad grasp must not end a batch
                row["error"] = f"{type(exc).__name__}: {exc}"[:200]
            rows.append(row)
    finally:
        drake_log.removeFilter(_QUIET)
    return {name: np.array([r.get(name, _empty(dt)) for r in rows], dtype=dt) for name, dt in cols.items()}


class _TableWriter:
    """Streams chunks to Parquet (one row group each) or collects them for one .npz at the end."""

    def __init__(self, path, fmt):
        self.path, self.fmt = path, fmt
        self._writer = None
        self._parts = []

    def write(self, chunk: dict):
        if self.path is None:
            return
        if self.fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.table({k: v for k, v in chunk.items()})
            if self._writer is None:
                self._writer = pq.ParquetWriter(self.path, table.schema)
            self._writer.write_table(table)
        else:
            self._parts.append(chunk)

    def close(self):
        if self.path is None:
            return
        if self.fmt == "parquet":
            if self._writer is not None:
                self._writer.close()
        elif self._parts:
            keys = self._parts[0].keys()
            np.savez(self.path, **{k: np.concatenate([p[k] for p in self._parts]) for k in keys})
            self._parts = []


def _table_format(out) -> str:
    if out is None:
        return "none"
    if str(out).endswith(".npz"):
        return "npz"
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return "npz"
    return "parquet"


def read_table(path) -> dict:
    """Reads a table written by :func:`evaluate_grasps` (Parquet or .npz): column -> array, sorted by index."""
    path = os.fspath(path)
    if path.endswith(".npz"):
        with np.load(path) as data:
            cols = {k: data[k] for k in data.files}
    else:
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        cols = {k: table.column(k).to_numpy(zero_copy_only=False) for k in table.column_names}
        for k, v in cols.items():
            if v.dtype == object:
                cols[k] = v.astype(str)
    order = np.argsort(cols["index"], kind="stable")
    return {k: v[order] for k, v in cols.items()}


def _progress(total, enabled):
    if not enabled:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:
        return None
    return tqdm(total=total, unit="grasp", desc="evaluate_grasps")


def evaluate_grasps(grasps_or_configurations, *, metrics=("closure", "problem6", "active_epsilon"), w_ext=None,
                    num: int | None = None, workers: int = 1, backend: str = "process", out=None,
                    chunk_size: int = 64, progress: bool = True, client=None, solver: str = "clarabel",
                    torque_scale: float | None = None) -> dict:
    """Evaluates many grasps; streams one row per grasp to ``out``; returns a summary.

    Args:
        grasps_or_configurations: a sequence of GraspModel, ``(GraspModel, w_ext)`` or
            ``(G, H, mu, tau_min, tau_max[, w_ext])`` items; or a callable ``f(i)`` returning such
            an item for index i (with ``num``, or an object with ``__len__``): only indices
            travel to the workers then. For ``workers > 1`` the items or the callable must pickle.
        metrics: any of :data:`METRICS`: "closure" (Proposition 1 margin, dimensionless),
            "active_closure" (Proposition 2), "problem6" (the min ||tau|| [N·m] with active forces,
            with its status), "active_epsilon" (N; the 12 axis resistances, N·m for torque axes
            and N for force axes, see :func:`~drake_grasp.quality.active_epsilon`), "quality"
            (:func:`~drake_grasp.quality.grasp_quality` with the L∞ search: ~0.3 s a grasp).
        w_ext: (6,) external wrench [N·m; N] for items that carry none.
        num: number of grasps for a callable source.
        workers: processes (or Dask workers for a LocalCluster made here).
        backend: "process" (default) or "dask".
        out: table path (".parquet" streams with pyarrow; ".npz" or no pyarrow: NumPy), or None.
        chunk_size: grasps per task. progress: a tqdm bar when tqdm is installed.
        client: a ``dask.distributed.Client`` for ``backend="dask"`` (default: a LocalCluster).
        solver: "clarabel" (default), "scs" or "csdp".
        torque_scale: L [m] of the active ε's scaled metric for every grasp (default: each
            grasp's own :func:`~drake_grasp.quality.default_torque_scale`; give one L to compare
            the ε of many grasps on one scale). The per-axis resistances are in N·m / N either way.

    Returns:
        dict: ``num``, ``errors`` (rows with an error), ``seconds``, ``grasps_per_s``, ``out``,
        ``format``, ``backend``, ``workers``, ``metrics``, ``columns``.

    Raises:
        GraspInputError: for bad arguments (unknown metric or backend, workers < 1, no length).
    """
    source = grasps_or_configurations
    metrics = tuple(metrics)
    bad = [m for m in metrics if m not in METRICS]
    if bad or not metrics:
        raise GraspInputError(f"metrics must be a nonempty subset of {METRICS}; got {metrics!r}")
    if backend not in BACKENDS:
        raise GraspInputError(f"backend must be one of {BACKENDS}; got {backend!r}")
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
        raise GraspInputError(f"workers must be an integer >= 1; got {workers!r}")
    if isinstance(chunk_size, bool) or not isinstance(chunk_size, (int, np.integer)) or chunk_size < 1:
        raise GraspInputError(f"chunk_size must be an integer >= 1; got {chunk_size!r}")
    if w_ext is not None:
        w_ext = np.asarray(w_ext, dtype=float)
        if w_ext.shape != (6,) or not np.all(np.isfinite(w_ext)):
            raise GraspInputError(f"w_ext must be a finite (6,) [torque; force]; got shape {w_ext.shape}")
    if callable(source) and not isinstance(source, (GraspModel, Sequence)):
        total = num if num is not None else (len(source) if hasattr(source, "__len__") else None)
        if total is None:
            raise GraspInputError("num is required for a callable source without __len__")
    else:
        if isinstance(source, GraspModel):
            source = [source]
        source = list(source) if not isinstance(source, Sequence) else source
        total = len(source) if num is None else min(int(num), len(source))
    total = int(total)
    fmt = _table_format(out)
    writer = _TableWriter(None if out is None else os.fspath(out), fmt)
    bounds = [(s, min(s + chunk_size, total)) for s in range(0, total, chunk_size)]

    def task_args(b):
        start, stop = b
        src = source if callable(source) else source[start:stop]
        return (src, start, stop, metrics, w_ext, solver, torque_scale)

    bar = _progress(total, progress)
    errors = 0
    t0 = time.perf_counter()

    def take(chunk):
        nonlocal errors
        writer.write(chunk)
        errors += int(np.count_nonzero(chunk["error"] != ""))
        if bar is not None:
            bar.update(len(chunk["index"]))

    try:
        if backend == "process" and workers == 1:
            for b in bounds:
                take(_evaluate_chunk(*task_args(b)))
        elif backend == "process":
            _run_pool(bounds, task_args, take, workers)
        else:
            _run_dask(bounds, task_args, take, workers, client)
    finally:
        writer.close()
        if bar is not None:
            bar.close()
    seconds = time.perf_counter() - t0
    return {"num": total, "errors": errors, "seconds": seconds, "grasps_per_s": total / seconds if seconds else 0.0,
            "out": None if out is None else os.fspath(out), "format": fmt, "backend": backend, "workers": int(workers),
            "metrics": list(metrics), "columns": list(_columns(metrics))}


@contextlib.contextmanager
def _one_blas_thread():
    """Sets OMP/OpenBLAS/MKL threads to 1 (where the caller has not) for the worker processes started inside.

    Every worker is one process on one core; a BLAS pool per worker only oversubscribes them.
    """
    keys = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
    added = [k for k in keys if k not in os.environ]
    for k in added:
        os.environ[k] = "1"
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


def _run_pool(bounds, task_args, take, workers):
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # spawn rather than fork: a forked copy of a process with pydrake and BLAS threads is not safe.
    ctx = multiprocessing.get_context("spawn")
    with _one_blas_thread(), ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = set()
        it = iter(bounds)
        for b in it:
            pending.add(pool.submit(_evaluate_chunk, *task_args(b)))
            if len(pending) >= 2 * workers:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    take(f.result())
        for f in pending:
            take(f.result())


def _run_dask(bounds, task_args, take, workers, client):
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise GraspInputError("backend='dask' needs dask[distributed]: pip install drake_grasp[scale]") from exc
    own = client is None
    cluster = None
    if own:
        with _one_blas_thread():
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        window = 2 * max(1, sum(client.nthreads().values()))
        it = iter(bounds)
        futures = [client.submit(_evaluate_chunk, *task_args(b), pure=False) for b in itertools.islice(it, window)]
        ac = as_completed(futures)
        for f in ac:
            take(f.result())
            f.release()
            b = next(it, None)
            if b is not None:
                ac.add(client.submit(_evaluate_chunk, *task_args(b), pure=False))
    finally:
        if own:
            client.close()
            cluster.close()


# --------------------------------------------------------------------------------------------
# A perturbation study


def _blocks(G: np.ndarray):
    """Contact points p_i (n, 3) [m] and frames R_WC (n, 3, 3) read back from G's blocks [p× R; R]."""
    n = G.shape[1] // 3
    p = np.zeros((n, 3))
    R = np.zeros((n, 3, 3))
    for i in range(n):
        Ri = G[3:, 3 * i : 3 * i + 3]
        P = G[:3, 3 * i : 3 * i + 3] @ Ri.T
        R[i] = Ri
        p[i] = (P[2, 1], P[0, 2], P[1, 0])
    return p, R


def _rotation(rotvec: np.ndarray) -> np.ndarray:
    theta = np.linalg.norm(rotvec)
    if theta < 1e-15:
        return np.eye(3)
    k = rotvec / theta
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(theta) * K + (1 - np.cos(theta)) * (K @ K)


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
        from drake_grasp.grasp import contact_grasp_block

        blocks, H = [], self.H.copy()
        for c in range(n):
            Rc = _rotation(rv[c]) @ R[c]
            blocks.append(contact_grasp_block(p[c] + dp[c], Rc))
            JT = self.H[:, 3 * c : 3 * c + 3] @ R[c].T
            H[:, 3 * c : 3 * c + 3] = JT @ Rc
        grasp = GraspModel(np.hstack(blocks), H, self.mu, self.tau_min, self.tau_max, self.contact_names)
        return grasp, self.w_ext


def perturbation_study(grasp: GraspModel, w_ext, num: int = 10_000, *, sigma_position: float = 2e-3,
                       sigma_normal: float = 0.05, seed: int = 0) -> PerturbationStudy:
    """Random perturbations of a grasp's contact points and normals (see :class:`PerturbationStudy`).

    Args:
        grasp: the nominal grasp; its G must be made of contact blocks ``[p× R_WC; R_WC]``
            (as every grasp from :func:`~drake_grasp.example.paper_example` or a plant is).
        w_ext: (6,) external wrench [N·m; N], kept for every grasp.
        num: number of grasps. sigma_position: [m] per axis. sigma_normal: [rad] per axis.
        seed: the study's seed.

    Raises:
        GraspInputError: a bad argument, or a G whose force blocks are not rotations.
    """
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    w = grasp.check_wrench(w_ext)
    for name, v in (("sigma_position", sigma_position), ("sigma_normal", sigma_normal)):
        if not (np.isfinite(v) and v >= 0):
            raise GraspInputError(f"{name} must be finite and >= 0; got {v!r}")
    if isinstance(num, bool) or not isinstance(num, (int, np.integer)) or num < 1:
        raise GraspInputError(f"num must be an integer >= 1; got {num!r}")
    _, R = _blocks(grasp.G)
    err = np.abs(np.einsum("nij,nik->njk", R, R) - np.eye(3)).max()
    if err > 1e-6:
        raise GraspInputError(f"grasp.G's force blocks must be contact frames (rotations); off by {err:.2g}")
    return PerturbationStudy(grasp.G, grasp.H, grasp.mu, grasp.tau_min, grasp.tau_max, grasp.contact_names, w,
                             int(num), float(sigma_position), float(sigma_normal), int(seed))


def evaluate_perturbations(num: int = 10_000, workers: int = 1, backend: str = "process", out=None,
                           figure_path=None, *, mu: float = 1.0, sigma_position: float = 2e-3,
                           sigma_normal: float = 0.05, seed: int = 0, chunk_size: int = 64, progress: bool = True,
                           client=None) -> dict:
    """The ``drake-grasp evaluate`` entry: a perturbation study of the paper example, its table and figure.

    Perturbs :func:`~drake_grasp.example.paper_example` (``mu``, its torque limits, its weight
    as w_ext) ``num`` times (:func:`perturbation_study`), evaluates closure, Problem 6 and the
    active ε (:func:`evaluate_grasps`; torques scaled by the nominal grasp's L for all) to
    ``out`` (default ``perturbations.parquet``, or ``.npz`` without pyarrow), and writes
    :func:`plot_batch_histograms` to ``figure_path`` if given.

    Returns:
        The :func:`evaluate_grasps` summary plus ``stats``: per metric the count of finite
        values, median, 5th and 95th percentiles, and the fraction closed / feasible.
    """
    from drake_grasp.example import paper_example

    grasp, w = paper_example(mu)
    study = perturbation_study(grasp, w, num, sigma_position=sigma_position, sigma_normal=sigma_normal, seed=seed)
    if out is None:
        out = "perturbations.parquet" if _table_format("x.parquet") == "parquet" else "perturbations.npz"
    summary = evaluate_grasps(study, workers=workers, backend=backend, out=out, chunk_size=chunk_size,
                              progress=progress, client=client, torque_scale=default_torque_scale(grasp))
    table = read_table(out)
    stats = {}
    for key in ("closure_margin", "problem6_cost", "active_epsilon"):
        v = table[key][np.isfinite(table[key])]
        stats[key] = {"finite": int(v.size), "median": float(np.median(v)) if v.size else float("nan"),
                      "p05": float(np.percentile(v, 5)) if v.size else float("nan"),
                      "p95": float(np.percentile(v, 95)) if v.size else float("nan")}
    stats["closed_fraction"] = float(np.mean(table["closure_closed"]))
    stats["problem6_feasible_fraction"] = float(np.mean(table["problem6_success"]))
    summary["stats"] = stats
    summary["sigma_position"], summary["sigma_normal"], summary["mu"], summary["seed"] = (
        sigma_position, sigma_normal, mu, seed)
    if figure_path is not None:
        summary["figure"] = os.fspath(plot_batch_histograms(out, figure_path))
    return summary


def plot_batch_histograms(table_path, path=None):
    """Histograms of closure margin, Problem 6 cost and active ε from a batch table.

    Returns the figure, or writes a PNG and returns ``path``. matplotlib is imported lazily.
    """
    import textwrap

    import matplotlib.pyplot as plt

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
        ax.hist(v[ok], bins=40, color=color, alpha=0.85)
        ax.set_xlabel(label)
        ax.set_ylabel("grasps")
        ax.set_title(f"{int(ok.sum())} of {n} finite", fontsize=9)
        ax.grid(True, alpha=0.3)
    errors = int(np.count_nonzero(t["error"] != ""))
    caption = (f"{n} grasps, {errors} with errors. Problem 6 cost is NaN where the active problem is infeasible; "
               "active ε is 0 where the weight alone cannot be held actively. Look for the spread and for mass at 0.")
    fig.text(0.01, 0.01, textwrap.fill(caption, int(fig.get_figwidth() * 17)), fontsize=7, ha="left", va="bottom",
             color="0.25")
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    if path is None:
        return fig
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path

