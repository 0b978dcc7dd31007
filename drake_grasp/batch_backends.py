"""Where :func:`~drake_grasp.batch.evaluate_grasps` runs its chunks: a process pool or a Dask cluster.

Both call ``take(result)`` in this process for each chunk's result as it arrives (any order);
the chunks are ``(start, stop)`` bounds from :func:`chunk_bounds`. Each worker is one process
with one BLAS thread (:func:`one_blas_thread`).
"""

from __future__ import annotations

import contextlib
import itertools
import os

from drake_grasp.errors import GraspInputError

__all__ = ["chunk_bounds", "one_blas_thread", "run_dask", "run_pool"]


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


def run_pool(evaluate, bounds, task_args, take, workers):
    """``workers`` spawned processes evaluate the chunks: ``take(evaluate(*task_args(b)))`` for
    every chunk ``b`` of ``bounds`` (``evaluate`` a module-level function, so it pickles).

    This process only submits chunks and collects their results (``take`` in the order they
    finish), keeping at most ``2 × workers`` in flight. It used to evaluate chunks too, between
    collections; measured on 2 cores (5,000 paper-hand grasps) that starved the spawned
    worker, whose next chunk waited on this busy process: 1.79–1.81 CPU s per s and 504–549
    grasps/s, against 1.98 and 618–620 grasps/s with two spawned workers and this process
    collecting (collecting and writing a chunk's rows cost well under 1 % of evaluating it).
    Results do not depend on which process evaluated a grasp.
    """
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

    # spawn rather than fork: a forked copy of a process with pydrake and BLAS threads is not safe.
    ctx = multiprocessing.get_context("spawn")
    window = 2 * workers
    it = iter(bounds)
    with one_blas_thread(), ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
        pending = {pool.submit(evaluate, *task_args(b)) for b in itertools.islice(it, window)}
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                b = next(it, None)
                if b is not None:  # refill first: the worker is not kept waiting on take()
                    pending.add(pool.submit(evaluate, *task_args(b)))
                take(future.result())


def run_dask(evaluate, bounds, task_args, take, workers, client):
    """The same on a dask.distributed cluster: ``client``'s, or a LocalCluster of ``workers`` processes made here."""
    try:
        from dask.distributed import Client, LocalCluster, as_completed
    except ImportError as exc:
        raise GraspInputError("backend='dask' needs dask[distributed]: pip install drake_grasp[scale]") from exc
    own = client is None
    cluster = None
    if own:
        with one_blas_thread():
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None)
        client = Client(cluster)
    try:
        window = 2 * max(1, sum(client.nthreads().values()))
        it = iter(bounds)
        futures = [client.submit(evaluate, *task_args(b), pure=False) for b in itertools.islice(it, window)]
        ac = as_completed(futures)
        for f in ac:
            take(f.result())
            f.release()
            b = next(it, None)
            if b is not None:
                ac.add(client.submit(evaluate, *task_args(b), pure=False))
    finally:
        if own:
            client.close()
            cluster.close()
