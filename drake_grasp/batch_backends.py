"""Where :func:`~drake_grasp.batch.evaluate_grasps` runs its chunks: a process pool or a Dask cluster.

Both call ``take(result)`` in this process for each chunk's result as it arrives (any order);
the chunks are ``(start, stop)`` bounds from :func:`chunk_bounds`. Each worker is one process
with one BLAS thread (:func:`one_blas_thread`).
"""

from __future__ import annotations

import contextlib
import itertools
import logging
import os
import signal
import sys
import threading
import time

import numpy as np

from drake_grasp.errors import GraspInputError

__all__ = ["ProcessPool", "chunk_bounds", "one_blas_thread", "run_dask", "run_pool"]


def chunk_bounds(total: int, chunk_size: int, workers: int) -> list:
    """``(start, stop)`` chunks of ``chunk_size`` grasps, shrinking near the end (guided scheduling).

    A chunk is at most a quarter of what is left per worker (at least 8 grasps, or chunk_size if
    smaller), so the workers finish within a few grasps of each other instead of one chunk.
    """
    bounds, start = [], 0
    while start < total:
        left = total - start
        size = min(chunk_size, max(min(8, chunk_size), -(-left // (4 * workers))))
        bounds.append((start, min(start + size, total)))
        start += size
    return bounds


@contextlib.contextmanager
def workers_ignore_sigint():
    """Worker processes started inside ignore SIGINT (Python keeps an inherited SIG_IGN), so a Ctrl-C
    reaches only this process, which stops the work and closes them: no traceback from every worker."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def one_blas_thread():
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


def _watch_parent(parent: int, period: float = 1.0):
    """A worker's initializer: ends the worker once its parent process is gone (a SIGKILLed or
    out-of-memory parent had left its spawned workers idle under init, 90 MB each)."""
    def watch():
        while os.getppid() == parent:
            time.sleep(period)
        os._exit(0)

    threading.Thread(target=watch, name="drake_grasp-parent-watch", daemon=True).start()


def _warm_worker(barrier=None, parent=None):
    """A spawned worker's initializer: the chunk function's modules (pydrake, the programs) imported
    once; then it waits at ``barrier`` (a :class:`ProcessPool` returns once every worker got there)."""
    if parent is not None:
        _watch_parent(parent)
    import drake_grasp.batch  # noqa: F401

    if barrier is not None:
        barrier.wait(_START_TIMEOUT_S)


def _ready(_):
    """A no-op task: returns the worker's pid."""
    return os.getpid()


_START_TIMEOUT_S = 300.0  # a worker that has not imported drake_grasp.batch by then is broken


class ProcessPool:
    """Worker processes kept for several :func:`~drake_grasp.batch.evaluate_grasps` calls, as a Dask client is.

    ``evaluate_grasps(..., pool=pool)`` runs its chunks on these workers instead of spawning
    ``workers`` new ones (each spawn pays a Python start-up and a pydrake import: 0.4–0.7 s
    on the 2-core CI machine, ``benchmarks/batch.py``'s ``process_startup_s``). The workers are
    spawned (not forked: a forked copy of a process with pydrake and BLAS threads is not safe),
    one BLAS thread each, and started here: the constructor returns once every worker has
    imported :mod:`drake_grasp.batch`. A worker keeps its programs between calls (they are
    rebuilt only when the sizes change). Close it (or use ``with ProcessPool(2) as pool:``);
    a script must create it under ``if __name__ == "__main__":`` (spawning re-imports the
    main module).

    Args:
        workers: the number of worker processes (an integer >= 1).

    Raises:
        GraspInputError: workers is not an integer >= 1.
    """

    def __init__(self, workers: int = 2):
        if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) or workers < 1:
            raise GraspInputError(f"workers must be an integer >= 1; got {workers!r}")
        workers = int(workers)
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        self.workers = workers
        ctx = multiprocessing.get_context("spawn")
        barrier = ctx.Barrier(workers + 1)
        with one_blas_thread():
            self._executor = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_warm_worker,
                                                 initargs=(barrier, os.getpid()))
            # Each submit with no idle worker spawns one (up to max_workers): all start now, in parallel.
            futures = [self._executor.submit(_ready, i) for i in range(workers)]
        try:
            barrier.wait(_START_TIMEOUT_S)  # every worker has imported drake_grasp.batch
        except threading.BrokenBarrierError as exc:
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = None
            raise GraspInputError(f"ProcessPool: {workers} workers did not all start within {_START_TIMEOUT_S:.0f} s"
                                  ) from exc
        for f in futures:
            f.result()

    @property
    def executor(self):
        """The :class:`concurrent.futures.ProcessPoolExecutor` (GraspInputError once closed)."""
        if self._executor is None:
            raise GraspInputError("pool is closed")
        return self._executor

    @property
    def closed(self) -> bool:
        """True once :meth:`close` ran (the pool takes no more work)."""
        return self._executor is None

    def close(self) -> None:
        """Stops the workers (idempotent)."""
        if self._executor is not None:
            self._executor.shutdown(wait=True)
            self._executor = None

    def __enter__(self) -> ProcessPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"ProcessPool(workers={self.workers}{', closed' if self.closed else ''})"


def run_pool(evaluate, bounds, task_args, take, workers, pool: ProcessPool | None = None):
    """``workers`` spawned processes evaluate the chunks: ``take(evaluate(*task_args(b)))`` for
    every chunk ``b`` of ``bounds`` (``evaluate`` a module-level function, so it pickles).

    This process only submits chunks and collects their results (``take`` in the order they
    finish), keeping at most ``2 × workers`` in flight. It used to evaluate chunks too, between
    collections; measured on 2 cores (5,000 paper-hand grasps) that starved the spawned
    worker, whose next chunk waited on this busy process: 1.79–1.81 CPU s per s and 504–549
    grasps/s, against 1.98 and 618–620 grasps/s with two spawned workers and this process
    collecting (collecting and writing a chunk's rows cost well under 1 % of evaluating it).
    Results do not depend on which process evaluated a grasp. ``pool``: a :class:`ProcessPool`
    to run on (its workers; none are spawned or stopped here).
    """
    if pool is not None:
        _collect(pool.executor, evaluate, bounds, task_args, take, pool.workers)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn rather than fork: a forked copy of a process with pydrake and BLAS threads is not safe.
    with one_blas_thread(), ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                                initializer=_watch_parent, initargs=(os.getpid(),)) as executor:
        _collect(executor, evaluate, bounds, task_args, take, workers)


def _collect(executor, evaluate, bounds, task_args, take, workers):
    """Submits the chunks (at most ``2 × workers`` in flight) and takes their results as they finish."""
    from concurrent.futures import FIRST_COMPLETED, wait

    window = 2 * workers
    it = iter(bounds)
    pending = {executor.submit(evaluate, *task_args(b)) for b in itertools.islice(it, window)}
    while pending:
        done, pending = wait(pending, return_when=FIRST_COMPLETED)
        for future in done:
            b = next(it, None)
            if b is not None:  # refill first: the worker is not kept waiting on take()
                pending.add(executor.submit(evaluate, *task_args(b)))
            take(future.result())


def worker_versions() -> tuple:
    """(drake_grasp, drake) versions of the process that runs it: what a cluster's workers are asked first."""
    from importlib.metadata import PackageNotFoundError, version

    import pydrake  # noqa: F401  (a worker without it fails here, by name)

    from drake_grasp import __version__

    try:
        return __version__, version("drake")
    except PackageNotFoundError:  # (a drake built from source)
        return __version__, "?"


def check_dask_workers(client) -> int:
    """The number of threads of ``client``'s workers, after asking each for its versions: a worker
    that cannot import drake_grasp (or runs other versions) is a GraspInputError naming it, not a run
    that waits forever (its task unpickling failed in its own log only: a cluster user's find)."""
    try:
        answers = client.run(worker_versions, on_error="return")
    except Exception as exc:  # (a scheduler that does not answer: the client's own error)
        raise GraspInputError(f"the dask cluster did not answer ({type(exc).__name__}: {exc})") from exc
    mine = worker_versions()
    bad = {addr: (f"{type(v).__name__}: {v}" if isinstance(v, BaseException) else f"versions {v}")
           for addr, v in answers.items() if isinstance(v, BaseException) or tuple(v) != mine}
    if bad:
        raise GraspInputError(f"dask workers {sorted(bad)} cannot run drake_grasp {mine[0]} with drake {mine[1]} "
                              f"(install the same in their environment): {bad}")
    threads = sum(client.nthreads().values())
    if not threads:
        raise GraspInputError("the dask cluster has no workers (start them: dask worker ADDRESS --nthreads 1)")
    return threads


def run_dask(evaluate, bounds, task_args, take, workers, client):
    """The same on a dask.distributed cluster: ``client``'s, or a LocalCluster of ``workers`` processes made here."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise GraspInputError('backend="dask" needs dask.distributed: pip install "drake_grasp[scale]"') from exc
    own = client is None
    cluster = None
    if own:
        with one_blas_thread(), workers_ignore_sigint():
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                                   silence_logs=logging.ERROR)
        client = Client(cluster)
    ac = None
    try:
        window = 2 * max(1, check_dask_workers(client) if not own else sum(client.nthreads().values()))
        it = iter(bounds)
        futures = [client.submit(evaluate, *task_args(b), pure=False) for b in itertools.islice(it, window)]
        ac = as_completed(futures)
        for f in ac:
            take(f.result())
            f.release()
            b = next(it, None)
            if b is not None:
                ac.add(client.submit(evaluate, *task_args(b), pure=False))
    except BaseException:
        if ac is not None and not own:  # (Ctrl-C with the user's client: the chunks in flight are not left running)
            client.cancel(list(ac.futures))
        raise
    finally:
        if own:
            if sys.exc_info()[0] is KeyboardInterrupt:  # the cluster's shutdown warnings say nothing more then
                logging.getLogger("distributed").setLevel(logging.CRITICAL)
            client.close()
            cluster.close()
