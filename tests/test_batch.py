"""Tests of drake_grasp.batch: backends agree with serial evaluation, errors are recorded, files round-trip."""

import matplotlib

matplotlib.use("Agg")

import os

import numpy as np
import pytest

from drake_grasp.analysis import force_closure, optimize_forces
from drake_grasp.batch import ProcessPool, evaluate_grasps, read_table
from drake_grasp.errors import GraspInputError
from drake_grasp.example import paper_example
from drake_grasp.grasp import GraspModel
from drake_grasp.perturbation import evaluate_perturbations, perturbation_study, plot_batch_histograms
from drake_grasp.resistance import active_epsilon

N = 40


@pytest.fixture(scope="module")
def study():
    grasp, w = paper_example()
    return perturbation_study(grasp, w, N, seed=7)


@pytest.fixture(scope="module")
def serial(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("batch") / "serial.parquet"
    summary = evaluate_grasps(study, workers=1, out=out, chunk_size=8, progress=False)
    return summary, read_table(out)


def assert_tables_equal(a, b, rtol=1e-9):
    assert a.keys() == b.keys()
    for k in a:
        if a[k].dtype.kind == "f":
            np.testing.assert_allclose(a[k], b[k], rtol=rtol, equal_nan=True, err_msg=k)
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


class NaNAt:
    """A source whose grasp 3 has a NaN in G (and 5 is not a grasp at all)."""

    def __init__(self, study):
        self.study = study

    def __len__(self):
        return 8

    def __call__(self, i):
        grasp, w = self.study(i)
        if i == 3:
            G = np.array(grasp.G)
            G[0, 0] = np.nan
            return (G, grasp.H, grasp.mu, grasp.tau_min, grasp.tau_max, w)
        if i == 5:
            return "not a grasp"
        return grasp, w


def test_serial_matches_direct_calls(study, serial):
    summary, table = serial
    assert summary["num"] == N and summary["errors"] == 0 and summary["format"] == "parquet"
    np.testing.assert_array_equal(table["index"], np.arange(N))
    for i in (0, 17):
        grasp, w = study(i)
        eps = active_epsilon(grasp, w)
        np.testing.assert_allclose(table["active_epsilon"][i], eps.epsilon, rtol=1e-6)
        np.testing.assert_allclose(table["resistance_+fz"][i], eps.per_direction()["+fz"], rtol=1e-6)
        np.testing.assert_allclose(table["closure_margin"][i], force_closure(grasp).margin, rtol=1e-6)
        np.testing.assert_allclose(table["problem6_cost"][i], optimize_forces(grasp, w).cost, rtol=1e-5)


def test_two_processes_match_serial(study, serial, tmp_path):
    out = tmp_path / "two.parquet"
    summary = evaluate_grasps(study, workers=2, out=out, chunk_size=8, progress=False)
    assert summary["errors"] == 0 and summary["workers"] == 2
    assert_tables_equal(read_table(out), serial[1])


def test_process_pool_serves_several_calls(study, serial, tmp_path):
    with ProcessPool(2) as pool:
        pids = set(pool.executor._processes)  # started by the constructor
        assert len(pids) == 2 and not pool.closed
        for k, chunk in enumerate((8, 5)):  # two calls on the same workers, differently chunked
            out = tmp_path / f"pool{k}.parquet"
            summary = evaluate_grasps(study, pool=pool, out=out, chunk_size=chunk, progress=False)
            assert summary["errors"] == 0 and summary["workers"] == 2
            assert_tables_equal(read_table(out), serial[1])
        closure = evaluate_grasps(study, metrics=("closure",), pool=pool, workers=2, num=6, progress=False)
        assert closure["num"] == 6 and closure["errors"] == 0
        assert set(pool.executor._processes) == pids  # no worker was spawned for the later calls
        with pytest.raises(GraspInputError, match="does not match"):
            evaluate_grasps(study, pool=pool, workers=3)
        with pytest.raises(GraspInputError, match="backend='process'"):
            evaluate_grasps(study, pool=pool, backend="dask")
    assert pool.closed and "closed" in repr(pool)
    with pytest.raises(GraspInputError, match="closed"):
        evaluate_grasps(study, pool=pool)
    pool.close()  # idempotent


def test_process_pool_bad_arguments(study):
    with pytest.raises(GraspInputError, match="workers"):
        ProcessPool(0)
    with pytest.raises(GraspInputError, match="workers"):
        ProcessPool(2.0)
    with pytest.raises(GraspInputError, match="ProcessPool"):
        evaluate_grasps(study, pool=object())


@pytest.mark.slow
def test_dask_local_cluster_matches_serial(study, serial, tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None)
    try:
        with distributed.Client(cluster) as client:
            out = tmp_path / "dask.parquet"
            summary = evaluate_grasps(study, backend="dask", client=client, out=out, chunk_size=8, progress=False)
    finally:
        cluster.close()
    assert summary["errors"] == 0 and summary["backend"] == "dask" and summary["workers"] == 2  # the cluster's
    assert_tables_equal(read_table(out), serial[1])


def test_errors_recorded_not_raised(study, tmp_path):
    out = tmp_path / "bad.npz"
    summary = evaluate_grasps(NaNAt(study), out=out, chunk_size=3, progress=False)
    table = read_table(out)
    assert summary["errors"] == 2 and summary["format"] == "npz"
    assert "GraspInputError" in table["error"][3] and "G has non-finite" in table["error"][3]
    assert "a grasp must be a GraspModel" in table["error"][5]
    assert np.isnan(table["active_epsilon"][3]) and np.isnan(table["closure_margin"][5])
    good = np.setdiff1d(np.arange(8), [3, 5])
    assert np.all(table["error"][good] == "") and np.all(np.isfinite(table["active_epsilon"][good]))


def test_npz_and_parquet_round_trip_equal(study, serial, tmp_path):
    out = tmp_path / "serial.npz"
    evaluate_grasps(study, out=out, chunk_size=16, progress=False)
    assert_tables_equal(read_table(out), serial[1])


def test_item_forms_and_shared_w_ext(tmp_path):
    grasp, w = paper_example()
    items = [grasp, (grasp.with_mu(0.8), 1.5 * w), (grasp.G, grasp.H, 1.2, grasp.tau_min, grasp.tau_max)]
    out = tmp_path / "forms.parquet"
    evaluate_grasps(items, w_ext=w, metrics=("active_epsilon",), out=out, progress=False, torque_scale=0.1)
    table = read_table(out)
    expected = [active_epsilon(grasp, w, torque_scale=0.1).epsilon,
                active_epsilon(grasp.with_mu(0.8), 1.5 * w, torque_scale=0.1).epsilon,
                active_epsilon(grasp.with_mu(1.2), w, torque_scale=0.1).epsilon]
    np.testing.assert_allclose(table["active_epsilon"], expected, rtol=1e-6)
    assert "closure_margin" not in table


def test_a_later_metrics_error_keeps_the_earlier_ones(tmp_path):
    """A grasp with no actuators: Problem 6 raises, its closure verdict was lost with the row (a user's find)."""
    grasp, w = paper_example()
    bare = GraspModel(grasp.G, np.zeros((0, grasp.num_forces)), grasp.mu)
    out = tmp_path / "bare.npz"
    summary = evaluate_grasps([grasp, bare], w_ext=w, metrics=("closure", "problem6"), out=out, progress=False)
    table = read_table(out)
    assert summary["errors"] == 1 and "no actuators" in table["error"][1] and table["error"][0] == ""
    assert table["closure_closed"][1] == force_closure(bare).closed and np.isfinite(table["closure_margin"][1])
    assert table["num_contacts"][1] == grasp.num_contacts and np.isnan(table["problem6_cost"][1])


def test_missing_w_ext_is_a_recorded_error():
    grasp, _ = paper_example()
    summary = evaluate_grasps([grasp], out=None, progress=False)
    assert summary["errors"] == 1


def test_bad_arguments(study):
    with pytest.raises(GraspInputError, match="metrics"):
        evaluate_grasps(study, metrics=("closure", "volume"))
    with pytest.raises(GraspInputError, match="backend"):
        evaluate_grasps(study, backend="ray")
    with pytest.raises(GraspInputError, match="workers"):
        evaluate_grasps(study, workers=0)
    with pytest.raises(GraspInputError, match="chunk_size"):
        evaluate_grasps(study, chunk_size=0)
    with pytest.raises(GraspInputError, match="num is required"):
        evaluate_grasps(lambda i: study(i))
    with pytest.raises(GraspInputError, match="w_ext"):
        evaluate_grasps(study, w_ext=[1.0, 2.0])
    # Raw TypeError / AttributeError before (a fuzzer's runs).
    for source in (None, 5):
        with pytest.raises(GraspInputError, match="grasps_or_configurations must be a sequence"):
            evaluate_grasps(source)
    with pytest.raises(GraspInputError, match="out must be None or a table path"):
        evaluate_grasps(study, out=5)
    with pytest.raises(GraspInputError, match="client must be a dask.distributed.Client"):
        evaluate_grasps(study, backend="dask", client="x")


def test_perturbation_study():
    grasp, w = paper_example()
    zero = perturbation_study(grasp, w, 3, sigma_position=0.0, sigma_normal=0.0)
    g0, w0 = zero(2)
    np.testing.assert_allclose(g0.G, grasp.G, atol=1e-15)
    np.testing.assert_allclose(g0.H, grasp.H, atol=1e-15)
    np.testing.assert_array_equal(w0, w)
    study = perturbation_study(grasp, w, 5, seed=1)
    a, b = study(4)[0], study(4)[0]
    np.testing.assert_array_equal(a.G, b.G)  # per-index seeds: reproducible in any worker
    assert not np.allclose(study(3)[0].G, a.G)
    # H keeps tau = J^T f for the same world force: H_i' x_i' = H_i x_i when R_i' x_i' = R_i x_i.
    f_W = np.array([0.3, -0.2, 1.0])
    for c in (1, 4):
        R, Rp = grasp.G[3:, 3 * c : 3 * c + 3], a.G[3:, 3 * c : 3 * c + 3]
        tau_new = a.H[:, 3 * c : 3 * c + 3] @ (Rp.T @ f_W)
        np.testing.assert_allclose(tau_new, grasp.H[:, 3 * c : 3 * c + 3] @ (R.T @ f_W), atol=1e-12)
    with pytest.raises(GraspInputError, match="sigma_normal"):
        perturbation_study(grasp, w, 5, sigma_normal=-1.0)
    with pytest.raises(GraspInputError, match="num"):
        perturbation_study(grasp, w, 0)
    for seed in (-1, 1.5, True):  # numpy's generator would raise on every grasp, recorded as 100 % errors
        with pytest.raises(GraspInputError, match="seed must be an integer >= 0"):
            perturbation_study(grasp, w, 5, seed=seed)
    with pytest.raises(GraspInputError, match="rotations"):
        perturbation_study(GraspModel(2 * grasp.G, grasp.H, 1.0), w, 5)


def test_evaluate_perturbations_and_histograms(tmp_path):
    out, fig = tmp_path / "p.parquet", tmp_path / "hist.png"
    summary = evaluate_perturbations(12, out=out, figure_path=fig, progress=False, chunk_size=6)
    assert summary["num"] == 12 and summary["errors"] == 0
    assert fig.exists() and fig.stat().st_size > 10_000
    stats = summary["stats"]
    assert stats["closed_fraction"] == 1.0 and stats["active_epsilon"]["finite"] == 12
    assert stats["active_epsilon"]["p05"] <= stats["active_epsilon"]["median"] <= stats["active_epsilon"]["p95"]
    assert len(plot_batch_histograms(out).axes) == 3


def test_evaluate_perturbations_of_a_given_grasp(tmp_path):
    """A grasp= is perturbed as given (its mu, limits and w_ext): the paper example at mu 0.7 passed as a
    grasp gives the same table as the default at mu=0.7; a doubled weight costs more torque."""
    grasp, w = paper_example(0.7)
    a, b, c = (tmp_path / f"{k}.npz" for k in "abc")
    evaluate_perturbations(8, out=a, mu=0.7, progress=False, seed=2)
    summary = evaluate_perturbations(8, out=b, grasp=grasp, w_ext=w, progress=False, seed=2)
    assert summary["mu"] == 0.7
    assert_tables_equal(read_table(a), read_table(b))
    evaluate_perturbations(8, out=c, grasp=grasp, w_ext=2 * w, progress=False, seed=2)
    assert np.all(read_table(c)["problem6_cost"] > read_table(b)["problem6_cost"])
    with pytest.raises(GraspInputError, match="grasp= needs w_ext"):
        evaluate_perturbations(4, out=c, grasp=grasp, progress=False)
    with pytest.raises(GraspInputError, match="mu applies to the paper example"):
        evaluate_perturbations(4, out=c, grasp=grasp, w_ext=w, mu=0.5, progress=False)
    with pytest.raises(GraspInputError, match="w_ext applies with grasp="):
        evaluate_perturbations(4, out=c, w_ext=w, progress=False)


@pytest.mark.slow
def test_batch_benchmark_quick_writes_the_keys(tmp_path):
    import json
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "batch.py"
    out = tmp_path / "batch.json"
    proc = subprocess.run([sys.executable, str(script), "--quick", "--out", str(out)], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    for key in ("batch_grasps_per_s", "batch_speedup_2_workers", "dask_over_process", "profile", "targets",
                "batch_grasps_per_cpu_s", "process_startup_s", "process_pool_startup_s", "batch_speedup_2_workers_cold",
                "batch_grasps_per_s_cold", "dask_over_process_cold"):
        assert key in res, key
    assert all(res["results_equal_serial"].values())
    assert res["runs"]["serial"]["errors"] == 0


def test_problem6_at_a_tiny_mu_agrees_with_optimize_forces(tmp_path):
    """Three equator contacts holding 0.2 kg by friction alone, H = I, no torque limits: Problem 6 needs
    ~1/mu of squeeze. The fast preset called mu = 1e-5 infeasible and answered mu = 1e-6 "AlmostSolved"
    beyond the cones (0.25 N of tangential force over 0.1 N of friction); the batch checks the residuals
    as optimize_forces does and solves again at the default settings: the same verdict and cost."""
    from drake_grasp import contact_frame_from_normal, contact_grasp_block, optimize_forces

    blocks = []
    for k in range(3):
        a = 2 * np.pi * k / 3
        p = 0.05 * np.array([np.cos(a), np.sin(a), 0.0])
        blocks.append(contact_grasp_block(p, contact_frame_from_normal(-p)))
    G, w = np.hstack(blocks), np.array([0.0, 0.0, 0.0, 0.0, 0.0, -9.81 * 0.2])
    items = [(GraspModel(G, np.eye(9), mu), w) for mu in (1e-2, 1e-5, 1e-6)]
    out = tmp_path / "tiny.npz"
    evaluate_grasps(items, metrics=("problem6",), progress=False, out=out)
    table = read_table(out)
    for i, (g, wi) in enumerate(items):
        ref = optimize_forces(g, wi, 6)
        assert ref.success and table["problem6_success"][i], table["problem6_status"][i]
        assert table["problem6_cost"][i] == pytest.approx(ref.cost, rel=1e-4)


def test_arguments_and_outputs_checked_before_any_work(tmp_path, monkeypatch):
    grasp, w = paper_example()
    items = [(grasp, w)] * 3
    for out, match in ((tmp_path / "missing" / "t.npz", "does not exist"), (tmp_path / "t.csv", "must end in"),
                       (tmp_path, "must end in")):
        with pytest.raises(GraspInputError, match=match):
            evaluate_grasps(items, out=out, progress=False)
    (tmp_path / "d.npz").mkdir()
    with pytest.raises(GraspInputError, match="is a directory"):
        evaluate_grasps(items, out=tmp_path / "d.npz", progress=False)
    for kwargs, match in ((dict(solver="gurobi"), "solver must be one of"), (dict(torque_scale=0.0), "torque_scale"),
                          (dict(num=-1), "num must be None or an integer >= 0")):
        with pytest.raises(GraspInputError, match=match):
            evaluate_grasps(items, progress=False, **kwargs)
    with pytest.raises(GraspInputError, match="must pickle"):
        evaluate_grasps(lambda i: (grasp, w), num=2, workers=2, progress=False)
    # "~" is expanded for the check and the writer alike (the writer got the raw path, after all the work).
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.setenv("HOME", str(home))
    evaluate_grasps(items, metrics="closure", out="~/t.npz", progress=False)
    assert (home / "t.npz").is_file()
    # One metric given as a string; an upper-case suffix is the same format.
    s = evaluate_grasps(items, metrics="closure", out=tmp_path / "T.NPZ", progress=False)
    assert s["format"] == "npz" and read_table(tmp_path / "T.NPZ")["closure_closed"].all()


def test_an_empty_input_writes_an_empty_table(tmp_path):
    grasp, w = paper_example()
    for name in ("empty.npz", "empty.parquet"):
        s = evaluate_grasps([], w_ext=w, out=tmp_path / name, progress=False)
        table = read_table(tmp_path / name)
        assert s["num"] == 0 and set(table) == set(s["columns"]) and all(len(v) == 0 for v in table.values())


def test_an_unbounded_resistance_is_marked_capped(tmp_path):
    """No torque limits: nothing bounds the resistance; the table says the epsilon is the cap (a lower bound)."""
    grasp, w = paper_example()
    free = GraspModel(grasp.G, grasp.H, grasp.mu)
    evaluate_grasps([(free, w), (grasp, w)], metrics=("active_epsilon",), out=tmp_path / "c.npz", progress=False)
    table = read_table(tmp_path / "c.npz")
    assert table["active_epsilon_capped"].tolist() == [True, False]


def test_another_solver_gets_no_clarabel_options(study, serial, tmp_path):
    """solver='scs' failed every row: the batch gave SCS its Clarabel-only options."""
    out = tmp_path / "scs.npz"
    summary = evaluate_grasps([study(i) for i in range(4)], workers=1, out=out, progress=False, solver="scs")
    table = read_table(out)
    assert summary["errors"] == 0, table.get("error")
    np.testing.assert_allclose(table["active_epsilon"], serial[1]["active_epsilon"][:4], rtol=1e-3)


def test_chunks_on_two_threads_of_one_process_match_the_serial_table(study, serial):
    """A Dask worker with two threads shared one set of programs and solvers: "Already borrowed" errors and
    rows with wrong values (a cluster user's run). Workers are per thread now."""
    from concurrent.futures import ThreadPoolExecutor

    from drake_grasp.batch import _evaluate_chunk

    metrics = ("closure", "problem6", "active_epsilon")
    with ThreadPoolExecutor(2) as pool:
        chunks = list(pool.map(lambda b: _evaluate_chunk(study, b, b + 10, metrics, None, "clarabel"),
                               range(0, N, 10)))
    table = {k: np.concatenate([c[k] for c in chunks]) for k in chunks[0]}
    assert not any(table["error"])
    for key in ("closure_margin", "problem6_cost", "active_epsilon"):
        np.testing.assert_allclose(table[key], serial[1][key], rtol=1e-9, err_msg=key)


def test_dask_workers_are_asked_first():
    """A cluster whose worker could not import drake_grasp waited forever (its task's unpickling failed in its
    own log only: a cluster user's find); workers that cannot, or run other versions, or none, are named."""
    from drake_grasp.batch_backends import check_dask_workers, worker_versions

    class Client:
        def __init__(self, answers, threads):
            self.answers, self.threads = answers, threads

        def run(self, function, on_error):
            assert function is worker_versions and on_error == "return"
            return self.answers

        def nthreads(self):
            return self.threads

    mine = worker_versions()
    assert check_dask_workers(Client({"tcp://a": mine, "tcp://b": mine}, {"tcp://a": 1, "tcp://b": 2})) == 3
    with pytest.raises(GraspInputError, match=r"dask workers \['tcp://b'\] cannot run drake_grasp.*No module named"):
        check_dask_workers(Client({"tcp://a": mine, "tcp://b": ModuleNotFoundError("No module named 'drake_grasp'")},
                                  {"tcp://a": 1}))
    with pytest.raises(GraspInputError, match=r"versions \('0.0.1'"):
        check_dask_workers(Client({"tcp://a": ("0.0.1", mine[1])}, {"tcp://a": 1}))
    with pytest.raises(GraspInputError, match="has no workers"):
        check_dask_workers(Client({}, {}))


def test_small_chunks_share_parquet_row_groups_and_columns_read_alone(tmp_path):
    """10,000 one-grasp chunks made 10,000 row groups (~20 kB of writer metadata each: +207 MB, a cluster
    user's run); chunks are gathered into row groups of ROW_GROUP_ROWS; read_table reads chosen columns."""
    pq = pytest.importorskip("pyarrow.parquet")
    from drake_grasp.batch_table import ROW_GROUP_ROWS, TableWriter

    out = tmp_path / "t.parquet"
    writer = TableWriter(out, "parquet")
    n = ROW_GROUP_ROWS + 10
    for i in range(n):
        writer.write({"index": np.array([n - 1 - i]), "x": np.array([float(i)])})
    assert writer.close() == str(out)
    assert pq.ParquetFile(out).metadata.num_row_groups == 2
    table = read_table(out, columns=("x",))
    assert set(table) == {"index", "x"} and len(table["x"]) == n
    np.testing.assert_array_equal(table["index"], np.arange(n))  # sorted by index
    np.testing.assert_array_equal(table["x"], np.arange(n)[::-1])


def test_table_writer_refuses_a_format_it_does_not_write(tmp_path):
    """TableWriter(path, "csv") wrote an .npz under the csv name (a fuzzer's find)."""
    from drake_grasp.batch_table import TableWriter

    with pytest.raises(ValueError, match="fmt must be 'parquet', 'npz' or 'none'.*got 'csv'"):
        TableWriter(tmp_path / "x.csv", "csv")
    assert not list(tmp_path.iterdir())


def _children(pid: int) -> list[int]:
    """Live (not zombie) processes whose parent is ``pid`` (Linux /proc)."""
    out = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as fh:
                    fields = fh.read().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                out.append(int(entry))
    return out


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.skipif(not os.path.isdir("/proc"), reason="reads /proc")
def test_workers_end_when_their_parent_is_killed(tmp_path):
    """A SIGKILLed (or out-of-memory) evaluate left its two spawned workers idle under init, 90 MB each (a
    long-run user's find); they now watch their parent and end within a few seconds of it."""
    import signal
    import subprocess
    import sys
    import time

    p = subprocess.Popen([sys.executable, "-m", "drake_grasp", "evaluate", "--num", "100000", "--workers", "2",
                          "--out", str(tmp_path / "t.npz")], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while len(_children(p.pid)) < 2 and time.monotonic() < deadline and p.poll() is None:
            time.sleep(0.5)
        kids = _children(p.pid)
        assert len(kids) >= 2, "the workers did not start"
        time.sleep(2.0)
    finally:
        p.send_signal(signal.SIGKILL)
        p.wait()
    deadline = time.monotonic() + 20
    while any(_alive(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.5)
    left = [k for k in kids if _alive(k)]
    for k in left:
        os.kill(k, signal.SIGKILL)
    assert not left, f"workers {left} outlived their killed parent"


def test_the_dask_backend_without_dask_is_one_error_before_any_work(tmp_path, monkeypatch, capsys):
    """Without the scale extra, backend="dask" had printed a progress line and a warning about a table it
    never wrote before its error (a packaging user's find)."""
    import importlib.util

    from drake_grasp.batch import evaluate_grasps
    from drake_grasp.errors import GraspInputError
    from drake_grasp.example import paper_example

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "distributed" else real(name, *a))
    g, w = paper_example()
    with pytest.raises(GraspInputError, match=r'needs dask.distributed: pip install "drake_grasp\[scale\]"'):
        evaluate_grasps([g] * 3, w_ext=w, backend="dask", out=tmp_path / "t.npz", metrics=("closure",))
    assert not list(tmp_path.iterdir()) and not capsys.readouterr().err


def test_evaluate_perturbations_without_out_writes_no_file(tmp_path, monkeypatch):
    """out=None wrote perturbations.parquet into the caller's folder (an API reviewer's find): a library call
    run in a notebook's or a worker's folder left a file there. Now no file; the stats are there still."""
    from drake_grasp.perturbation import evaluate_perturbations

    monkeypatch.chdir(tmp_path)
    summary = evaluate_perturbations(4, progress=False)
    assert summary["out"] is None and summary["stats"]["evaluated"] == 4 and not list(tmp_path.iterdir())


def test_an_interrupted_evaluate_perturbations_without_out_names_no_file(monkeypatch):
    """With out=None an interrupted study warned that its rows were in a temporary file it then deleted (a
    reviewer's find): that warning is left out; the interrupt itself still reaches the caller."""
    import warnings

    import drake_grasp.batch as batch
    from drake_grasp.perturbation import evaluate_perturbations

    calls = {"n": 0}
    real = batch._evaluate_chunk

    def interrupting(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    monkeypatch.setattr(batch, "_evaluate_chunk", interrupting)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(KeyboardInterrupt):
            evaluate_perturbations(6, progress=False, chunk_size=3)
    assert not [w for w in caught if "stopped after" in str(w.message)]
