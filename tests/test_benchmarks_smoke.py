"""Smoke test of benchmarks/run.py: runs with tiny counts, checks the JSON (no wall-clock assertions)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

RUN = Path(__file__).resolve().parents[1] / "benchmarks" / "run.py"

pytest.importorskip("cvxpy")
pytest.importorskip("clarabel")


@pytest.mark.slow
def test_quick_benchmark_writes_the_keys(tmp_path):
    out = tmp_path / "results.json"
    proc = subprocess.run([sys.executable, str(RUN), "--quick", "--steps", "24", "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    res = json.loads(out.read_text())
    for key in ("step_ms_median", "gh_ms_median", "solve_ms_median", "rebuild_ms_median", "cvxpy_ms_median",
                "raw_clarabel_ms_median", "ratio_cvxpy_over_step", "ratio_solve_over_raw",
                "real_time_factor_1khz", "scaling", "machine", "settings", "targets", "max_abs_dev_x_N"):
        assert key in res, key
    assert res["results_equal_default"] is True
    assert res["max_abs_dev_x_N"] <= res["tolerance"]["x_atol_N"]
    assert {"cpu", "cores", "python", "drake"} <= set(res["machine"])
    assert [row["n"] for row in res["scaling"]] == [9, 17]
    # the warm-loop pass timed every method on blocks of steps, and (f) recorded its runs
    warm = res["warm_loop"]
    assert warm["times"]["step"]["n"] > 0 and warm["step_ms_median"] > 0
    assert set(warm["times"]) >= {"step", "cvxpy", "raw_clarabel", "step_gh", "step_solve"}
    assert len(res["closed_loop"]["real_time_factor_runs"]) == res["closed_loop"]["repeats"] == 1
    split = res["closed_loop"]["wall_split_ms_per_s"]  # where the closed loop's wall time went
    assert {"plant_and_framework", "controller_step", "solve", "tracking", "logger", "total"} <= set(split)


def test_shadow_step_profiler_targets_exist():
    """benchmarks/shadow_step.py wraps library functions by name: each must still exist (a move
    of one made the script fail with AttributeError)."""
    sys.path.insert(0, str(RUN.parent))
    try:
        import shadow_step
    finally:
        sys.path.remove(str(RUN.parent))
    for owner, name, key in shadow_step._targets():
        assert callable(getattr(owner, name, None)), f"{owner.__name__}.{name} ({key}) is gone"
