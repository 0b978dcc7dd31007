"""Speed of batch grasp evaluation (issue 15): grasps per second, 2-worker speedup, Dask vs processes.

    python benchmarks/batch.py [--num N] [--repeats R] [--quick] [--chunk-size C] [--out FILE]

The workload is :func:`drake_grasp.perturbation.perturbation_study` of the paper example (9 contacts,
8 actuators: "paper-hand-size" grasps), each grasp evaluated for force closure (Proposition 1),
Problem 6 and the active ε over the 12 axis directions (:func:`drake_grasp.batch.evaluate_grasps`'s
default metrics). Measured in one run:

* ``serial``: ``workers=1`` (in this process, no pool);
* ``process_2_pool``: ``evaluate_grasps(pool=ProcessPool(2))`` on a pool of two spawned
  workers made once before the rounds (its start-up is ``process_pool_startup_s``, not in the
  run's time: the parity with Dask's cluster below; a study that evaluates many batches pays it once);
* ``process_2``: ``backend="process", workers=2`` (two processes spawned for the call, this one
  collecting: the time includes the workers' start-up, reported on its own as
  ``process_startup_s``);
* ``dask_2``: ``backend="dask"`` on a ``LocalCluster(n_workers=2, threads_per_worker=1)`` made
  beforehand (its start-up is ``dask_cluster_startup_s``, not in the run's time);
* ``profile``: where one grasp's CPU time goes in one process, by part, on the direct Clarabel
  path (make the grasp, closure, the U_AI basis, Problem 6, the 12 resistances) and on the
  Drake MathematicalProgram path (decompose, closure, Problem 6, active ε).

The four runs are repeated ``--repeats`` times in interleaved rounds (serial, process_2_pool,
process_2, dask_2, serial, ...). Keys: ``batch_grasps_per_s`` (the pool's 2-process rate, median
round), ``batch_speedup_2_workers`` (process_2_pool over serial, the median of the per-round
ratios), ``dask_over_process`` (Dask's rate over the pool's, 1.0 = equal, median of the
per-round ratios; both on workers started beforehand), with the issue's targets beside them; the
same with the workers spawned inside the call: ``batch_grasps_per_s_cold``,
``batch_speedup_2_workers_cold``, ``dask_over_process_cold``; ``rounds`` has every round's rate,
with its CPU-over-wall and load average; ``quiet`` the same keys over the rounds that had the
machine (process_2_pool at >= 1.85 CPU seconds per second, serial at >= 0.95).
The default size, 10,000 grasps, is the issue's study. Writes JSON (default
``benchmarks/batch_results.json``; not for committing) and prints a summary. The 2-core
machine may be shared: the load average before and after, and each run's CPU seconds over wall
seconds (``cpu_per_wall``: ~2 for two busy workers that had both cores) are recorded.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import sys
import tempfile
import time

import numpy as np

TARGETS = {"batch_grasps_per_s": ">= 500 on 2 cores", "batch_speedup_2_workers": ">= 1.8",
           "dask_over_process": "within 20 % (>= 0.8)"}


def _profile(study, n: int) -> dict:
    """Per-grasp CPU time by part in this process, with the batch worker's own programs.

    ``direct``: the default path with the ``clarabel`` package (closure margin, Problem 6 and
    the 12 resistances handed to Clarabel directly, :mod:`drake_grasp.batch_programs`);
    ``drake``: the same metrics through Drake's MathematicalProgram (the fallback path). The
    two are interleaved grasp by grasp, so a busy machine slows both alike. CPU seconds
    (``time.process_time``), not wall seconds.
    """
    from drake_grasp import batch_programs
    from drake_grasp._bases import active_internal_basis
    from drake_grasp.analysis import force_closure
    from drake_grasp.batch import _AXES, _Worker
    from drake_grasp.subspaces import decompose
    from drake_grasp.wrench_metric import default_torque_scale

    clock = time.process_time
    metrics = ("closure", "problem6", "active_epsilon")
    drake = _Worker(metrics, "clarabel", direct=False)
    direct = batch_programs.BatchPrograms() if batch_programs.available() else None
    parts = {"direct": dict.fromkeys(("make_grasp", "closure", "basis", "problem6", "active_epsilon"), 0.0),
             "drake": dict.fromkeys(("decompose", "closure", "problem6", "active_epsilon"), 0.0)}
    for i in range(n + 5):
        t0 = clock()
        grasp, w = study(i)
        t1 = clock()
        if direct is not None:
            direct.closure_margin(grasp.G, grasp.mu)
            t2 = clock()
            V, x0 = active_internal_basis(grasp.G, grasp.H, w)
            direct.set_grasp(grasp.H, grasp.mu, grasp.tau_min, grasp.tau_max, V, x0)
            t3 = clock()
            direct.problem6()
            t4 = clock()
            L = default_torque_scale(grasp)
            direct.resistances(grasp.G, _AXES * np.array([L, L, L, 1.0, 1.0, 1.0]))
            t5 = clock()
            if i >= 5:  # the first five warm up
                for k, dt in zip(parts["direct"], (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4), strict=True):
                    parts["direct"][k] += dt
        t5 = clock()
        sub = decompose(grasp)
        t6 = clock()
        force_closure(grasp, subspaces=sub)
        t7 = clock()
        ok, _, status = drake.problem6(grasp, sub, w)
        t8 = clock()
        drake.epsilon(grasp, sub, w, (ok, status))
        t9 = clock()
        if i >= 5:
            for k, dt in zip(parts["drake"], (t6 - t5, t7 - t6, t8 - t7, t9 - t8), strict=True):
                parts["drake"][k] += dt
    out = {"grasps": n, "clock": "CPU seconds of this process (time.process_time)"}
    for path, p in parts.items():
        if path == "direct" and direct is None:
            out[path] = None
            continue
        total = sum(p.values()) + (parts["direct"]["make_grasp"] if path == "drake" else 0.0)
        out[path] = {"ms_per_grasp": 1e3 * total / n, "ms_per_grasp_by_part": {k: 1e3 * v / n for k, v in p.items()}}
    if direct is not None:
        out["direct"]["retries"] = {"closure": direct._closure.retries, "problem6": direct._p6.retries,
                                    "resistance": direct._res.retries}
    out["drake"]["note"] = "make_grasp as on the direct path; decompose is needed on this path only"
    out["solves_per_grasp"] = {"closure": 1, "problem6": 1, "active_epsilon": 12,
                               "note": "the check that w_ext alone is held reuses Problem 6's answer"}
    return out


def _pool_cpu_s(pool) -> float | None:
    """CPU seconds so far of a ProcessPool's workers (not reaped: not in RUSAGE_CHILDREN), from /proc."""
    total = 0.0
    try:
        for pid in pool.executor._processes:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")  # utime + stime
    except (OSError, ValueError, IndexError, AttributeError):
        return None
    return total


def _timed(evaluate_grasps, study, out, chunk_size, **kwargs) -> dict:
    pool = kwargs.get("pool")
    pool0 = _pool_cpu_s(pool) if pool is not None else 0.0
    cpu0, kids0 = time.process_time(), resource.getrusage(resource.RUSAGE_CHILDREN)
    s = evaluate_grasps(study, out=out, chunk_size=chunk_size, progress=False, **kwargs)
    kids1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (time.process_time() - cpu0) + (kids1.ru_utime + kids1.ru_stime - kids0.ru_utime - kids0.ru_stime)
    if pool is not None:
        pool1 = _pool_cpu_s(pool)
        cpu = None if pool0 is None or pool1 is None else cpu + pool1 - pool0
    # CPU seconds of this process and its (reaped) workers: cpu / seconds near the worker
    # count means the run had its cores; well below it, the cores were busy with others.
    # (Dask's workers are not children of this process: no CPU figure for them.)
    r = {"seconds": s["seconds"], "grasps_per_s": s["grasps_per_s"], "errors": s["errors"]}
    if kwargs.get("backend", "process") == "process" and cpu is not None:
        r.update(cpu_seconds=cpu, cpu_per_wall=cpu / s["seconds"])
    return r


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--num", type=int, default=10_000, help="grasps per backend run (the issue's study size)")
    ap.add_argument("--repeats", type=int, default=3,
                    help="rounds of serial / process_2_pool / process_2 / dask_2, interleaved")
    ap.add_argument("--quick", action="store_true", help="tiny counts (a smoke test, not a measurement)")
    ap.add_argument("--chunk-size", type=int, default=64)
    ap.add_argument("--out", default=os.path.join(os.path.dirname(os.path.abspath(__file__)), "batch_results.json"))
    args = ap.parse_args(argv)
    num = 40 if args.quick else args.num
    repeats = 1 if args.quick else max(1, args.repeats)

    from drake_grasp.batch import ProcessPool, evaluate_grasps, read_table
    from drake_grasp.batch_programs import available
    from drake_grasp.example import paper_example
    from drake_grasp.perturbation import perturbation_study

    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        Client = LocalCluster = None

    grasp, w = paper_example()
    study = perturbation_study(grasp, w, num, seed=0)
    res = {"machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                       "python": sys.version.split()[0], "load_average_before": list(os.getloadavg())},
           "num": num, "repeats": repeats, "chunk_size": args.chunk_size, "targets": TARGETS,
           "direct_clarabel": available()}
    names = ("serial", "process_2_pool", "process_2", "dask_2")
    rounds = {k: [] for k in names}
    startups = {"process_startup_s": [], "dask_cluster_startup_s": [], "process_pool_startup_s": []}
    t0 = time.perf_counter()
    pool = ProcessPool(2)
    startups["process_pool_startup_s"].append(time.perf_counter() - t0)
    tables = {}
    load = []  # 1-minute load average at the start of each round
    with tempfile.TemporaryDirectory() as tmp:
        for rep in range(repeats):  # interleaved rounds: a busy spell slows one round, not one backend
            load.append(os.getloadavg()[0])
            for name, kwargs in (("serial", {"workers": 1}), ("process_2_pool", {"pool": pool}),
                                 ("process_2", {"workers": 2})):
                out = os.path.join(tmp, f"{name}.parquet")
                rounds[name].append(_timed(evaluate_grasps, study, out, args.chunk_size, **kwargs))
                if rep == 0:
                    tables[name] = read_table(out)
            # process start-up alone: a 2-grasp run through a fresh pool (two spawned workers)
            t0 = time.perf_counter()
            evaluate_grasps(study, num=2, workers=2, chunk_size=1, progress=False)
            startups["process_startup_s"].append(time.perf_counter() - t0)
            if LocalCluster is None:
                continue
            t0 = time.perf_counter()
            cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
            client = Client(cluster)
            client.submit(sum, [1, 2]).result()
            startups["dask_cluster_startup_s"].append(time.perf_counter() - t0)
            try:
                out = os.path.join(tmp, "dask_2.parquet")
                cpu0 = sum(client.run(time.process_time).values())  # the Dask workers' CPU seconds
                r = _timed(evaluate_grasps, study, out, args.chunk_size, backend="dask", client=client)
                r["cpu_per_wall"] = (sum(client.run(time.process_time).values()) - cpu0) / r["seconds"]
                rounds["dask_2"].append(r)
                if rep == 0:
                    tables["dask_2"] = read_table(out)
            finally:
                client.close()
                cluster.close()
    ref = tables["serial"]
    res["results_equal_serial"] = {
        k: bool(all(np.allclose(t[c], ref[c], rtol=1e-9, equal_nan=True) if t[c].dtype.kind == "f"
                    else np.array_equal(t[c], ref[c]) for c in ref))
        for k, t in tables.items() if k != "serial"}

    def median_run(rs):  # the round with the median rate, whole (its CPU figures with it)
        return sorted(rs, key=lambda r: r["grasps_per_s"])[len(rs) // 2] if rs else None

    runs = {k: median_run(v) for k, v in rounds.items()}
    res["runs"] = runs
    res["rounds"] = {k: [r["grasps_per_s"] for r in v] for k, v in rounds.items()}
    res["rounds_cpu_per_wall"] = {k: [r.get("cpu_per_wall") for r in v] for k, v in rounds.items()}
    res["rounds_load_average"] = load
    # Rounds that had the machine: both workers of process_2_pool busy (cpu/wall >= 1.85) and the serial
    # run on its core (>= 0.95). Their medians are the figures for an unshared 2-core machine; the
    # keys above are over all rounds.
    pool.close()
    quiet = [i for i in range(repeats) if (rounds["process_2_pool"][i]["cpu_per_wall"] or 0) >= 1.85
             and rounds["serial"][i]["cpu_per_wall"] >= 0.95]
    res["quiet_rounds"] = quiet
    if quiet:
        res["quiet"] = {
            "batch_grasps_per_s": float(np.median([rounds["process_2_pool"][i]["grasps_per_s"] for i in quiet])),
            "batch_speedup_2_workers": float(np.median([rounds["process_2_pool"][i]["grasps_per_s"]
                                                        / rounds["serial"][i]["grasps_per_s"] for i in quiet])),
        }
        if rounds["dask_2"]:
            res["quiet"]["dask_over_process"] = float(np.median([rounds["dask_2"][i]["grasps_per_s"]
                                                                 / rounds["process_2_pool"][i]["grasps_per_s"]
                                                                 for i in quiet]))
    for k, v in startups.items():
        if v:
            res[k] = float(np.median(v))
    res["batch_grasps_per_s"] = runs["process_2_pool"]["grasps_per_s"]
    res["batch_grasps_per_s_cold"] = runs["process_2"]["grasps_per_s"]
    res["batch_grasps_per_s_serial"] = runs["serial"]["grasps_per_s"]
    # Robust to a shared machine: grasps per CPU second (x2 is what two free cores would give).
    res["batch_grasps_per_cpu_s"] = {k: num / r["cpu_seconds"] for k, r in runs.items() if r and "cpu_seconds" in r}
    # Ratios within each round (the two runs of a round saw about the same machine), then the median.
    def speedup(name):
        return float(np.median([p["grasps_per_s"] / s["grasps_per_s"]
                                for s, p in zip(rounds["serial"], rounds[name], strict=True)]))

    res["batch_speedup_2_workers"] = speedup("process_2_pool")
    res["batch_speedup_2_workers_cold"] = speedup("process_2")
    steady = [s["seconds"] / (p["seconds"] - st) for s, p, st in
              zip(rounds["serial"], rounds["process_2"], startups["process_startup_s"], strict=True)
              if p["seconds"] > st]
    res["batch_speedup_2_workers_without_startup"] = float(np.median(steady)) if steady else None
    if rounds["dask_2"]:
        for key, name in (("dask_over_process", "process_2_pool"), ("dask_over_process_cold", "process_2")):
            res[key] = float(np.median([d["grasps_per_s"] / p["grasps_per_s"] for p, d in
                                        zip(rounds[name], rounds["dask_2"], strict=True)]))
    res["profile"] = _profile(study, 20 if args.quick else 300)
    res["machine"]["load_average_after"] = list(os.getloadavg())
    with open(args.out, "w") as f:
        json.dump(res, f, indent=2)
    print(json.dumps({k: res[k] for k in res if k not in ("machine", "targets")}, indent=2))
    return res


if __name__ == "__main__":
    main()
