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
    """``workers - 1`` spawned processes and this one evaluate the chunks: ``take(evaluate(*task_args(b)))``
    for every chunk ``b`` of ``bounds`` (``evaluate`` a module-level function, so it pickles).

    This process works too rather than only collecting: a spawned worker spends its first
    ~0.8 s importing drake_grasp (pydrake, scipy), and this process, which has them already,
    evaluates chunks meanwhile; afterwards collecting and writing a chunk's rows costs it well
    under 1 % of evaluating one. Results do not depend on which process evaluated a grasp.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn rather than fork: a forked copy of a process with pydrake and BLAS threads is not safe.
    ctx = multiprocessing.get_context("spawn")
    children = workers - 1
    it = iter(bounds)
    with one_blas_thread(), ProcessPoolExecutor(max_workers=children, mp_context=ctx) as pool:
        pending = []  # (bounds, future)
        exhausted = False
        while True:
            while not exhausted and len(pending) < 2 * children:  # keep each child two chunks ahead
                b = next(it, None)
                if b is None:
                    exhausted = True
                else:
                    pending.append((b, pool.submit(evaluate, *task_args(b))))
            for item in [p for p in pending if p[1].done()]:
                pending.remove(item)
                take(item[1].result())
            b = None if exhausted else next(it, None)
            if b is None:
                break
            take(evaluate(*task_args(b)))
        for _, f in pending:
            take(f.result())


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
