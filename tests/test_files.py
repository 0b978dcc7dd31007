"""Files a user hands back to the library: '~' paths, truncated or foreign files, figure suffixes."""

import os

import numpy as np
import pytest

import drake_grasp as dg
from drake_grasp.errors import GraspInputError
from drake_grasp.example import paper_example


@pytest.fixture()
def home(tmp_path, monkeypatch):
    monkeypatch.setenv("HOME", str(tmp_path))
    return tmp_path


def test_loaders_expand_the_home_folder_as_the_savers_do(home):
    g, w = paper_example()
    dg.save_grasp(g, "~/g.npz")
    assert dg.load_grasp("~/g.npz") == g
    dg.save_subspaces(dg.decompose(g), "~/s.mat")
    assert dg.load_subspaces("~/s.mat") == dg.decompose(g)
    dg.evaluate_grasps([g], w_ext=w, out="~/t.npz", progress=False, metrics=("closure",))
    assert dg.read_table("~/t.npz")["closure_closed"].tolist() == [True]


def test_bad_files_are_input_errors_naming_the_file(tmp_path):
    g, _ = paper_example()
    (tmp_path / "junk.mat").write_bytes(b"MATLAB 5.0 truncated")
    with pytest.raises(GraspInputError, match="junk.mat"):
        dg.load_grasp(tmp_path / "junk.mat")
    arrays = dict(np.load(dg.save_grasp(g, tmp_path / "g.npz")))
    arrays["H"] = np.zeros(5)
    np.savez(tmp_path / "bad.npz", **arrays)
    with pytest.raises(GraspInputError, match="bad.npz: not a well-formed GraspModel"):
        dg.load_grasp(tmp_path / "bad.npz")
    with pytest.raises(GraspInputError, match="must end in .parquet or .npz"):
        dg.read_table(tmp_path / "junk.mat")
    with pytest.raises(GraspInputError, match="no 'index' column"):
        dg.read_table(tmp_path / "g.npz")
    (tmp_path / "t.npz").write_bytes(b"not a zip")
    with pytest.raises(GraspInputError, match="not a readable .npz table"):
        dg.read_table(tmp_path / "t.npz")
    with pytest.raises(FileNotFoundError):
        dg.read_table(tmp_path / "missing.npz")


def test_figure_paths_are_checked_before_plotting(tmp_path, home):
    g, w = paper_example()
    eps = dg.active_epsilon(g, w)
    with pytest.raises(GraspInputError, match="a figure file ends in one of"):
        dg.plot_resistance(eps, tmp_path / "x.txt")
    with pytest.raises(GraspInputError, match="does not exist"):
        dg.plot_resistance(eps, tmp_path / "nowhere" / "x.png")
    dg.plot_resistance(eps, "~/r.png")
    assert (home / "r.png").stat().st_size > 0


class _Interrupting:
    """A grasp source that is interrupted (Ctrl-C) at one index."""

    def __init__(self, grasp, at):
        self.grasp, self.at = grasp, at

    def __call__(self, i):
        if i == self.at:
            raise KeyboardInterrupt
        return self.grasp


@pytest.mark.parametrize("suffix", [".npz", ".parquet"])
def test_an_interrupted_batch_keeps_its_rows_apart_and_the_old_table(tmp_path, suffix):
    """Ctrl-C used to leave a partial table under the final name, replacing the earlier complete one."""
    pytest.importorskip("pyarrow") if suffix == ".parquet" else None
    g, w = paper_example()
    out = tmp_path / f"t{suffix}"
    dg.evaluate_grasps([g] * 5, w_ext=w, out=out, progress=False, metrics=("closure",))
    before = out.read_bytes()
    with pytest.warns(UserWarning, match=r"stopped after \d+ of 50 grasps: their rows are in .*t\.partial") as seen:
        with pytest.raises(KeyboardInterrupt):
            dg.evaluate_grasps(_Interrupting(g, 30), num=50, w_ext=w, out=out, chunk_size=10, progress=False,
                               metrics=("closure",))
    assert out.read_bytes() == before
    partial = dg.read_table(tmp_path / f"t.partial{suffix}")
    kept = partial["index"].size
    assert 0 < kept <= 30 and partial["index"].tolist() == list(range(kept))  # the whole chunks before the stop
    assert f"stopped after {kept} of 50" in str(seen[0].message)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]
    # A second interrupted run keeps the first one's partial table (it had replaced it without a word).
    first = (tmp_path / f"t.partial{suffix}").read_bytes()
    with pytest.warns(UserWarning, match=rf"their rows are in .*t\.partial-2\{suffix}"):
        with pytest.raises(KeyboardInterrupt):
            dg.evaluate_grasps(_Interrupting(g, 20), num=50, w_ext=w, out=out, chunk_size=10, progress=False,
                               metrics=("closure",))
    assert (tmp_path / f"t.partial{suffix}").read_bytes() == first and (tmp_path / f"t.partial-2{suffix}").exists()


def test_figures_go_to_file_objects_and_suffixless_names_and_never_stay_open(tmp_path):
    import io

    import matplotlib.pyplot as plt

    g, w = paper_example()
    eps = dg.active_epsilon(g, w)
    buf = io.BytesIO()
    dg.plot_resistance(eps, buf)
    assert buf.getvalue()[:4] == b"\x89PNG"
    dg.plot_resistance(eps, tmp_path / "no_suffix")
    assert (tmp_path / "no_suffix.png").read_bytes()[:4] == b"\x89PNG"  # (Matplotlib appends .png)
    before = len(plt.get_fignums())
    with pytest.raises(GraspInputError):
        dg.plot_resistance(eps, tmp_path / "nowhere" / "x.png")
    assert len(plt.get_fignums()) == before


def test_a_killed_runs_temporary_table_is_removed_by_the_next_run(tmp_path):
    """A SIGKILLed evaluate left `.t.parquet.<pid>.tmp` (no footer, unreadable) for good (a long-run user's
    find). The next run to the same table removes those whose process is gone, and keeps a live one's."""
    import subprocess
    import sys

    from drake_grasp.batch_table import _WHO

    g, w = paper_example()
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".t.npz.{_WHO}.{int(dead.stdout)}.tmp"
    live = tmp_path / f".t.npz.{_WHO}.{os.getppid()}.tmp"  # (a process that exists)
    # Another host's or pid namespace's pid says nothing here (a reviewer's repro: a live run's table removed
    # from another namespace, its summary returned as if written); nor does an absurd one crash the run.
    elsewhere = tmp_path / f".t.npz.otherhost-1.{int(dead.stdout)}.tmp"
    absurd = tmp_path / f".t.npz.{_WHO}.99999999999999999999.tmp"
    for f in (stale, live, elsewhere, absurd):
        f.write_bytes(b"PK")
    dg.evaluate_grasps([g] * 2, w_ext=w, out=tmp_path / "t.npz", progress=False, metrics=("closure",))
    assert not stale.exists() and live.exists() and elsewhere.exists() and absurd.exists()
    assert (tmp_path / "t.npz").exists()


def test_a_table_whose_temporary_vanished_is_an_error_not_a_silent_loss(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")  # noqa: F841
    from drake_grasp.batch_table import ROW_GROUP_ROWS, TableWriter

    writer = TableWriter(tmp_path / "t.parquet", "parquet")
    writer.write({"index": np.arange(ROW_GROUP_ROWS), "x": np.zeros(ROW_GROUP_ROWS)})  # one row group: on disk
    (tmp := [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]) and tmp[0].unlink()
    with pytest.raises(FileNotFoundError, match=rf"\({ROW_GROUP_ROWS} rows\) was removed before the run completed"):
        writer.close()
