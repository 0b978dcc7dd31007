"""The command line in the environments users run it in: logs and pipes, a missing extra, a broken
matplotlib backend, a file where a folder should be, an interrupted run."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

from drake_grasp.cli import main


def test_evaluate_progress_in_a_log_is_whole_lines(tmp_path, monkeypatch, capsys):
    """tqdm's carriage-return redraws garbled a CI log; into a non-terminal the progress is whole lines."""
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "--num", "40", "--out", "t.npz"]) == 0
    err = capsys.readouterr().err
    assert "\r" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("evaluate_grasps:")]
    assert lines and lines[-1].startswith("evaluate_grasps: 40/40 grasps (100%)")


def test_evaluate_default_table_without_pyarrow_is_npz(tmp_path, monkeypatch, capsys):
    """--help promised '.npz without pyarrow', but the default .parquet failed without the scale extra."""
    monkeypatch.chdir(tmp_path)
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "pyarrow" else real(name, *a))
    assert main(["evaluate", "--num", "10"]) == 0
    assert (tmp_path / "perturbations.npz").is_file() and not (tmp_path / "perturbations.parquet").exists()
    assert main(["evaluate", "--num", "10", "--out", "x.parquet"]) == 1
    assert "--out: .parquet needs pyarrow" in capsys.readouterr().err


def test_a_broken_matplotlib_backend_is_caught_before_the_work(tmp_path):
    """MPLBACKEND=bogus failed at the figure, after the whole study (in a fresh process: matplotlib reads
    it once, at import)."""
    env = dict(os.environ, MPLBACKEND="bogus")
    run = subprocess.run([sys.executable, "-m", "drake_grasp", "evaluate", "--num", "10", "--out", "m.npz",
                          "--figure", "m.png"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert run.returncode == 1 and "MPLBACKEND" in run.stderr
    assert not (tmp_path / "m.npz").exists()


def test_a_file_where_a_folder_should_be(tmp_path, capsys):
    (tmp_path / "afile").write_text("")
    assert main(["demo", "--quick", "--out", str(tmp_path / "afile" / "sub")]) == 1
    assert "afile is a file, not a folder" in capsys.readouterr().err
    assert main(["analyze", "paper_hand", "--export", str(tmp_path / "afile" / "x.npz")]) == 1
    assert "is a file, not a folder" in capsys.readouterr().err


def test_library_warnings_are_tool_lines(tmp_path, monkeypatch, capsys):
    import drake_grasp.perturbation as perturbation

    def stop(*a, **k):
        import warnings

        warnings.warn("evaluate_grasps stopped after 3 of 10 grasps", stacklevel=2)
        raise KeyboardInterrupt

    monkeypatch.setattr(perturbation, "evaluate_grasps", stop)
    monkeypatch.chdir(tmp_path)
    assert main(["evaluate", "--num", "10", "--out", "t.npz"]) == 130
    err = capsys.readouterr().err.splitlines()
    assert "drake-grasp: warning: evaluate_grasps stopped after 3 of 10 grasps" in err
    assert err[-1] == "drake-grasp: error: interrupted"


def test_an_ascii_terminal_does_not_end_a_run(tmp_path):
    """'N·m' in --help and a user's 'ü' in a path ended the run with UnicodeEncodeError on an ASCII terminal."""
    env = dict(os.environ, PYTHONIOENCODING="ascii")
    run = subprocess.run([sys.executable, "-m", "drake_grasp", "simulate", "--help"], env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0 and "Traceback" not in run.stderr and "N\\xb7m" in run.stdout


def test_line_progress_prints_each_tenth_once(capsys):
    from drake_grasp.batch_progress import _LineProgress

    for total, step in ((100, 1), (1000, 7), (10, 1), (3, 1)):
        bar = _LineProgress(total)
        for _ in range(0, total, step):
            bar.update(min(step, total - bar.done))
        bar.close()
        lines = capsys.readouterr().err.splitlines()
        assert len(lines) == min(total, 10) and len(set(lines)) == len(lines), (total, lines)
