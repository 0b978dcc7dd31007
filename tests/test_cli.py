"""Tests of the drake-grasp command line, in-process through main([...]) and once as ``python -m drake_grasp``."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from drake_grasp.cli import main

REPORT_KEYS = {"meta", "paper", "subspaces", "closure", "problems", "traces", "simulation", "figures"}
FIGURES = {"fig5_cost_problems_4_5.png", "fig6_passive_internal_force.png", "fig7_cost_problem_6.png",
           "contact_forces.png", "principal_angles.png"}


def _error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("drake-grasp: error: "), err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    code = main(["demo", "--quick", "--out", str(out), "--sim-duration", "0.1"])
    assert code == 0
    return out


def test_demo_writes_figures_and_report(demo_dir):
    assert FIGURES <= {p.name for p in demo_dir.glob("*.png")}
    data = json.loads((demo_dir / "report.json").read_text())
    assert REPORT_KEYS <= set(data)
    assert data["subspaces"]["dims"]["AI"] == 8 and data["subspaces"]["dims"]["PI"] == 13
    assert set(data["problems"]) >= {"4", "5", "6", "6z"}
    for f in data["figures"]:
        assert f.endswith(".png")
    sim = data["simulation"]
    if sim["available"]:
        assert (demo_dir / "simulation.png").exists()
        for key in ("max_drift_m", "min_contacts", "max_cone_ratio", "max_abs_tau", "all_finite", "solve_failures",
                    "real_time_factor"):
            assert key in sim["summary"]
        assert sim["summary"]["all_finite"] is True


def test_demo_prints_report(tmp_path, capsys):
    assert main(["demo", "--quick", "--no-sim", "--out", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    assert "Subspaces" in out and "27x13" in out and "Problem 5" in out
    assert "[drake-grasp]" in err  # progress lines go to stderr
    assert (tmp_path / "report.json").exists()


def test_analyze_paper_hand_json(capsys):
    assert main(["analyze", "paper_hand", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["num_contacts"] == 9 and data["num_actuators"] == 8
    assert data["subspaces"]["G_shape"] == [6, 27] and data["subspaces"]["rank_G"] == 6
    assert data["subspaces"]["dims"] == {"AO": 5, "PO": 1, "AI": 8, "PI": 13}
    assert data["closure"]["active_force_closure"]["closed"]
    assert abs(data["problems"]["6"]["cost"] - 0.2081) < 1e-3
    assert abs(data["w_ext"][5] + 0.5 * 9.81) < 1e-6  # the sphere's weight


def test_analyze_text(capsys):
    assert main(["analyze", "three_finger_hand", "--mu", "0.8"]) == 0
    out = capsys.readouterr().out
    assert "three_finger_hand" in out and "Problem 6" in out and "mu 0.8" in out


def test_analyze_bad_path(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "missing.urdf"), "--object", "ball"]) == 1
    assert "missing.urdf" in _error_line(capsys)


def test_analyze_unparsable_file(tmp_path, capsys):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    assert main(["analyze", str(bad), "--object", "a"]) == 1
    _error_line(capsys)


def test_analyze_unknown_body(capsys):
    assert main(["analyze", "paper_hand", "--object", "nobody"]) == 1
    assert "nobody" in _error_line(capsys)


def test_debug_reraises(tmp_path):
    with pytest.raises(FileNotFoundError):
        main(["--debug", "analyze", str(tmp_path / "missing.urdf"), "--object", "ball"])


def test_bad_arguments_exit_2(capsys):
    assert main(["simulate", "--disturbance", "1,2"]) == 2
    assert "FX,FY,FZ" in capsys.readouterr().err
    assert main([]) == 2


def test_compare_solvers_json(capsys):
    assert main(["compare-solvers", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"rows", "reference", "max_deviation", "available"} <= set(data)
    for dev in data["max_deviation"].values():
        assert dev < 1e-5


def test_simulate_json(capsys):
    pytest.importorskip("drake_grasp.simulation")
    assert main(["simulate", "paper_hand", "--duration", "0.05", "--disturbance", "1,0,0", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["disturbance"]["force"] == [1.0, 0.0, 0.0]
    assert data["summary"]["all_finite"] is True


def test_python_dash_m(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "drake_grasp", "analyze", str(tmp_path / "nope.sdf"),
                           "--object", "x"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert lines == [lines[0]] and lines[0].startswith("drake-grasp: error: model file not found")
    proc = subprocess.run([sys.executable, "-m", "drake_grasp", "--help"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0
    for cmd in ("demo", "analyze", "simulate", "compare-solvers"):
        assert cmd in proc.stdout
