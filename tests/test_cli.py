"""Tests of the drake-grasp command line, in-process through main([...]) and once as ``python -m drake_grasp``."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from drake_grasp.cli import EXIT_LOST, build_parser, main

REPORT_KEYS = {"meta", "paper", "subspaces", "closure", "problems", "traces", "simulation", "figures"}
FIGURES = {"fig5_cost_problems_4_5.png", "fig6_passive_internal_force.png", "fig7_cost_problem_6.png",
           "contact_forces.png", "principal_angles.png"}


def _error_line(capsys):
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err  # one line, and no progress line: the check came before any work
    assert err[0].startswith("drake-grasp: error: "), err
    assert "Traceback" not in err[0]
    return err[0]


@pytest.fixture(scope="module")
def demo_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    code = main(["demo", "--quick", "--out", str(out), "--sim-duration", "0.1", "--matrices"])
    assert code == 0
    return out


@pytest.mark.slow
def test_demo_writes_figures_and_report(demo_dir):
    assert FIGURES <= {p.name for p in demo_dir.glob("*.png")}
    data = json.loads((demo_dir / "report.json").read_text())
    assert REPORT_KEYS <= set(data)
    assert data["subspaces"]["dims"]["AI"] == 8 and data["subspaces"]["dims"]["PI"] == 13
    assert set(data["problems"]) >= {"4", "5", "6", "6z"}
    assert np.array(data["matrices"]["G"]).shape == (6, 27)
    for f in data["figures"]:
        assert f.endswith(".png")
    sim = data["simulation"]
    if sim["available"]:
        assert (demo_dir / "simulation.png").exists()
        for key in ("max_drift_m", "min_contacts", "max_cone_ratio", "max_abs_tau", "all_finite", "solve_failures",
                    "real_time_factor"):
            assert key in sim["summary"]
        assert sim["summary"]["all_finite"] is True
        assert sim["verdict"]["verdict"] == "held"


def test_demo_prints_report(tmp_path, capsys):
    assert main(["demo", "--quick", "--no-sim", "--out", str(tmp_path / "new")]) == 0
    out, err = capsys.readouterr()
    assert "Subspaces" in out and "27x13" in out and "Problem 5" in out
    assert "[drake-grasp]" in err  # progress lines go to stderr
    assert (tmp_path / "new" / "report.json").exists()


def test_demo_infeasible_mu_prints_its_report(tmp_path, capsys):
    assert main(["demo", "--mu", "0.5", "--quick", "--no-sim", "--out", str(tmp_path)]) == 0
    out, err = capsys.readouterr()
    assert "tau P6 [N*m]: infeasible" in out and "Traceback" not in out + err
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["problems"]["6"]["success"] is False and data["problems"]["6"]["cost"] is None


def test_demo_out_checks_come_first(tmp_path, capsys):
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    assert main(["demo", "--out", str(a_file)]) == 1
    assert "exists and is not a folder" in _error_line(capsys)
    assert main(["demo", "--out", str(tmp_path / "missing" / "deeper")]) == 1
    assert "does not exist" in _error_line(capsys)


def test_analyze_paper_hand_json(capsys):
    assert main(["analyze", "paper_hand", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["num_contacts"] == 9 and data["num_actuators"] == 8
    assert data["subspaces"]["G_shape"] == [6, 27] and data["subspaces"]["rank_G"] == 6
    assert data["subspaces"]["dims"] == {"AO": 5, "PO": 1, "AI": 8, "PI": 13}
    assert data["closure"]["active_force_closure"]["closed"]
    assert abs(data["problems"]["6"]["cost"] - 0.2081) < 1e-3
    assert abs(data["w_ext"][5] + 0.5 * 9.81) < 1e-6  # the sphere's weight
    assert "matrices" not in data


def test_analyze_matrices_and_export(tmp_path, capsys):
    from drake_grasp.grasp import GraspModel
    from drake_grasp.subspaces import Subspaces

    g, s = tmp_path / "hand.mat", tmp_path / "sub.npz"
    assert main(["analyze", "three_finger_hand", "--json", "--matrices", "--export", str(g),
                 "--export-subspaces", str(s)]) == 0
    data = json.loads(capsys.readouterr().out)
    G = np.array(data["matrices"]["G"])
    loaded = GraspModel.load(g)
    np.testing.assert_array_equal(loaded.G, G)
    assert Subspaces.load(s).dims == data["subspaces"]["dims"]
    assert np.array(data["matrices"]["V_AI"]).shape == (G.shape[1], data["subspaces"]["dims"]["AI"])


def test_analyze_text(capsys):
    assert main(["analyze", "three_finger_hand", "--mu", "0.8", "--q0", "finger1_joint1=0.25"]) == 0
    out = capsys.readouterr().out
    assert "three_finger_hand" in out and "Problem 6" in out and "mu 0.8" in out


def test_analyze_bad_path(tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "missing.urdf"), "--object", "ball"]) == 1
    assert "missing.urdf" in _error_line(capsys)
    assert main(["analyze", "paper_hand", "--object-model", str(tmp_path / "nope.sdf")]) == 1
    assert "--object-model file not found" in _error_line(capsys)
    assert main(["analyze", "paper_hand", "--export", str(tmp_path / "g.csv")]) == 1
    assert ".npz or .mat" in _error_line(capsys)


def test_analyze_unparsable_file(tmp_path, capsys):
    bad = tmp_path / "bad.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    assert main(["analyze", str(bad), "--object", "a"]) == 1
    _error_line(capsys)


def test_analyze_unknown_body_and_joint(capsys):
    assert main(["analyze", "paper_hand", "--object", "nobody"]) == 1
    assert "nobody" in _error_line(capsys)
    assert main(["analyze", "paper_hand", "--q0", "nojoint=1"]) == 1
    assert "nojoint" in _error_line(capsys)


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_anywhere_reraises(tmp_path, where):
    cmd = ["analyze", str(tmp_path / "missing.urdf"), "--object", "ball"]
    with pytest.raises(FileNotFoundError):
        main(["--debug", *cmd] if where == "before" else [*cmd, "--debug"])


def test_bad_arguments_exit_2_with_one_line(capsys):
    assert main(["simulate", "--disturbance", "1,2"]) == 2
    line = _error_line(capsys)
    assert "FX,FY,FZ" in line and "simulate --help" in line
    assert main(["simulate", "--q0", "finger1_joint1"]) == 2
    assert "JOINT=VALUE" in _error_line(capsys)
    assert main([]) == 2
    _error_line(capsys)


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("drake-grasp ")
    assert main(["--version"]) == 0


@pytest.mark.parametrize("cmd,words", [("demo", "end to end"), ("analyze", "Finds the contacts"),
                                       ("simulate", "verdict"), ("compare-solvers", "every available solver")])
def test_subcommands_have_descriptions(cmd, words, capsys):
    assert main([cmd, "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert words in text and "--debug" in text


@pytest.mark.slow
def test_compare_solvers_json(capsys):
    assert main(["compare-solvers", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert {"rows", "reference", "max_deviation", "available"} <= set(data)
    for dev in data["max_deviation"].values():
        assert dev < 1e-5


def test_simulate_record_checked_first(tmp_path, capsys):
    assert main(["simulate", "--record", str(tmp_path / "missing" / "x.html")]) == 1
    assert "does not exist" in _error_line(capsys)
    assert main(["simulate", "--record", str(tmp_path / "x.txt")]) == 1
    assert ".html" in _error_line(capsys)


def test_simulate_json_with_model_options(capsys):
    pytest.importorskip("drake_grasp.simulation")
    assert main(["simulate", "paper_hand", "--duration", "0.05", "--disturbance", "1,0,0", "--mu", "0.9",
                 "--q0", "finger1_joint1=0", "--json"]) == 0
    out, err = capsys.readouterr()
    data = json.loads(out)
    assert data["disturbance"]["force"] == [1.0, 0.0, 0.0]
    assert data["summary"]["all_finite"] is True
    assert data["verdict"]["verdict"] == "held"
    assert data["summary"]["mu_design"] == pytest.approx(0.9 / 1.5)  # the controller designs with --mu
    assert "simulated 0.05 s in" in err  # progress on stderr


def test_simulate_lost_grasp_exits_3(capsys):
    pytest.importorskip("drake_grasp.simulation")
    code = main(["simulate", "--duration", "0.3", "--disturbance", "30,0,0", "--disturbance-start", "0.05",
                 "--unknown-disturbance"])
    out = capsys.readouterr().out
    assert code == EXIT_LOST == 3
    assert "LOST" in out and "contacts lost" in out and "onset transient" in out


def test_simulate_object_model(tmp_path, capsys):
    import inspect

    from drake_grasp.simulation import simulate

    if "object_model" in inspect.signature(simulate).parameters:
        pytest.skip("simulate() takes object_model: covered by the simulation tests")
    assert main(["simulate", "paper_hand", "--object-model", __file__]) == 1
    assert "--object-model" in _error_line(capsys)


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


def test_simulation_progress_prints_quarters(capsys):
    from drake_grasp.cli import SimulationProgress

    progress = SimulationProgress(2.0)
    for k in range(1, 21):
        progress(0.1 * k, 0.05 * k)
    lines = capsys.readouterr().err.strip().splitlines()
    assert [line.split("simulated ")[1].split(" of")[0] for line in lines] == ["0.50", "1.00", "1.50", "2.00"]
    assert lines[-1].endswith("(100 %), 1.0 s wall")
