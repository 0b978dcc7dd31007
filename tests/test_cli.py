"""Tests of the drake-grasp command line, in-process through main([...]) and once as ``python -m drake_grasp``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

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


def test_q0_beyond_limits_is_an_error_and_deep_contacts_are_warned(capsys):
    assert main(["analyze", "paper_hand", "--q0", "finger1_joint1=100"]) == 1
    assert "'finger1_joint1' at 100, outside its limits [-0.5, 1.5]" in _error_line(capsys)
    # Within the limits but 40 mm into the sphere: analysed, with a warning per deep contact.
    assert main(["analyze", "paper_hand", "--q0", "finger1_joint1=1", "--json"]) == 0
    err = capsys.readouterr().err
    assert "warning: the object starts inside the hand ('finger1_link1' 40.4 mm, 'finger1_link2' 32.6 mm deep" in err
    assert err.count("starts inside the hand") == 1 and "finger2" not in err  # said once, by the library


def test_simulate_options_that_would_do_nothing(capsys):
    assert main(["simulate", "--unknown-disturbance"]) == 1
    assert "--unknown-disturbance needs --disturbance" in _error_line(capsys)
    assert main(["simulate", "--disturbance-start", "0.1"]) == 1
    assert "--disturbance-start needs --disturbance" in _error_line(capsys)
    assert main(["simulate", "--wait"]) == 1
    assert "--wait needs --meshcat" in _error_line(capsys)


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
    # Non-finite numbers and repeated joints are argument errors naming the option, not user errors later on.
    assert main(["simulate", "--disturbance", "nan,0,0"]) == 2
    assert "--disturbance" in _error_line(capsys)
    assert main(["analyze", "paper_hand", "--q0", "finger1_joint1=inf"]) == 2
    assert "--q0" in _error_line(capsys)
    assert main(["analyze", "paper_hand", "--q0", "finger1_joint1=0.1,finger1_joint1=0.2"]) == 2
    assert "given twice" in _error_line(capsys)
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


def test_simulate_solve_skipping(capsys):
    pytest.importorskip("drake_grasp.simulation")
    assert main(["simulate", "paper_hand", "--duration", "0.05", "--solve-skipping", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["summary"]["solve_skipped_fraction"] > 0.5  # the option reached the controller
    assert main(["simulate", "paper_hand", "--duration", "0.02", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["solve_skipped_fraction"] == 0.0


def test_simulate_takes_the_plant_step_and_contact_solver(capsys):
    """The CLI had no way to the plant settings simulate() takes (a Drake user's find)."""
    pytest.importorskip("drake_grasp.simulation")
    assert main(["simulate", "paper_hand", "--duration", "0.1", "--time-step", "0.002",
                 "--contact-approximation", "lagged", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["summary"]["steps"] == 51  # a 2 ms plant: its controller at 2 ms
    assert main(["simulate", "--contact-approximation", "pgs"]) == 2
    assert "invalid choice: 'pgs'" in capsys.readouterr().err


def test_simulate_lost_grasp_exits_3(capsys):
    """An unknown +z 200 N push throws the sphere out of the hand: lost, exit status 3."""
    pytest.importorskip("drake_grasp.simulation")
    code = main(["simulate", "--duration", "0.3", "--disturbance", "0,0,200", "--disturbance-start", "0.05",
                 "--unknown-disturbance"])
    out = capsys.readouterr().out
    assert code == EXIT_LOST == 3
    assert "LOST" in out and "contacts that stopped pushing" in out and "onset transient" in out


def test_simulate_held_with_contacts_opened_exits_0(capsys):
    """An unknown 30 N sideways push opens a few contacts for a while but the sphere stays (drift well under
    1 mm): "held, contacts opened", exit 0, the opened contacts named (the palm among them)."""
    pytest.importorskip("drake_grasp.simulation")
    code = main(["simulate", "--duration", "0.3", "--disturbance", "30,0,0", "--disturbance-start", "0.05",
                 "--unknown-disturbance", "--json"])
    v = json.loads(capsys.readouterr().out)["verdict"]
    assert code == 0 and v["verdict"] == "held, contacts opened" and v["held"] and not v["all_contacts_kept"]
    assert "palm" in v["lost_contacts"] and v["max_drift_m"] < 1e-3
    assert v["min_contacts"] < v["num_contacts"] and v["final_contacts"] >= v["min_contacts"]


def test_simulate_object_model_on_a_builtin_is_one_line(capsys):
    # A built-in scene brings its own object: --object-model is refused before any work.
    assert main(["simulate", "paper_hand", "--object-model", __file__]) == 1
    assert "--object-model applies to a user model file" in _error_line(capsys)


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


# ---------------------------------------------------------------------------------------------------------------------
# third-party hands (the ``hands`` extra)

_HAS_HANDS = all(__import__("importlib.util").util.find_spec(m) is not None
                 for m in ("gymnasium_robotics", "trimesh", "mujoco"))
needs_hands = pytest.mark.skipif(not _HAS_HANDS, reason='needs pip install "drake_grasp[hands]"')
R_J0 = 0.00805 / 0.00705  # Shadow's tendon T_FFJ1c: q_FFJ0 = 1.1418 q_FFJ1


@pytest.mark.parametrize("argv,words", [
    (["analyze", "shadow_hand", "--object", "teapot"], "expected one of sphere, cylinder, box or an object model"),
    (["analyze", "shadow_hand", "--q0", "robot0:FFJ1=0.2"], "--q0 does not apply to a third-party hand"),
    (["simulate", "shadow_hand", "--object-model", __file__], "--object-model does not apply"),
    (["analyze", "shadow_hand", "--object", __file__], "--object-body BODY"),
    (["analyze", "shadow_hand", "--object-body", "ball"], "--object sphere is built in"),
    (["analyze", "paper_hand", "--wrist", "free"], "--wrist applies to a third-party hand"),
    (["simulate", "paper_hand", "--object-body", "ball"], "--object-body applies to a third-party hand"),
    (["analyze", "paper_hand", "--object-mass", "0.3"], "--object-mass applies to a third-party hand"),
    (["analyze", "shadow_hand", "--object", __file__, "--object-body", "b", "--object-mass", "2"],
     "--object-mass and --object-size apply to a built-in object"),
])
def test_hand_options_checked_first(argv, words, capsys):
    assert main(argv) == 1
    assert words in _error_line(capsys)


@needs_hands
def test_wrist_joints_of_your_own_hand_file(tmp_path, capsys):
    """--wrist-joints names a hand file's wrist: welded by default (the palm passive), kept with --wrist free."""
    hand = Path(__file__).with_name("data") / "user_hand.xml"
    for wrist, actuated in ((None, False), ("free", True)):
        argv = ["analyze", str(hand), "--palm-body", "palm", "--wrist-joints", "WRJ0", "--json"]
        assert main(argv + ([] if wrist is None else ["--wrist", wrist])) == 0
        data = json.loads(capsys.readouterr().out)
        assert data["wrist"] == ("free" if actuated else "fixed") and data["wrist_joints"] == ["WRJ0"]
        assert any("WRJ0" in a for a in data["actuators"]) == actuated
    assert main(["analyze", str(hand), "--palm-body", "palm", "--wrist", "free"]) == 1
    assert "--wrist with --palm-body needs --wrist-joints" in _error_line(capsys)
    assert main(["analyze", "shadow_hand", "--wrist-joints", "robot0:WRJ0"]) == 1
    assert "--wrist-joints is for your own hand file" in _error_line(capsys)


def test_bad_wrist_choice_exits_2(capsys):
    assert main(["analyze", "shadow_hand", "--wrist", "loose"]) == 2
    assert "--wrist" in _error_line(capsys)


@pytest.mark.parametrize("module", ["gymnasium_robotics", "trimesh", "mujoco"])
@pytest.mark.parametrize("cmd", ["analyze", "simulate"])
def test_missing_hands_extra_is_one_line(cmd, module, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, module, None)  # find_spec now answers None: the package is not installed
    assert main([cmd, "shadow_hand", "--object", "sphere"]) == 1
    line = _error_line(capsys)
    assert 'pip install "drake_grasp[hands]"' in line and module in line


def test_help_tells_object_kind_from_body(capsys):
    for cmd in ("analyze", "simulate"):
        assert main([cmd, "--help"]) == 0
        text = " ".join(capsys.readouterr().out.split())
        assert "the name of the object's body" in text and "shadow_hand" in text
        assert "a third-party hand: the object it is closed on, one of sphere (default), cylinder, box" in text
        assert "--wrist {fixed,free}" in text


@needs_hands
@pytest.mark.slow
def test_analyze_shadow_hand_json(capsys):
    assert main(["analyze", "shadow_hand", "--object", "sphere", "--json", "--matrices"]) == 0
    out, err = capsys.readouterr()
    assert "warning" not in err.lower()  # Drake's MuJoCo parser warnings are silenced without --debug
    data = json.loads(out)
    assert data["model"] == "shadow_hand" and data["object"] == "sphere" and data["wrist"] == "fixed"
    closing, touching = data["closing"], data["contacts"]["touching"]
    assert closing["power_grasp"] and closing["palm_touching"] and len(closing["fingers_touching"]) >= 4
    assert closing["max_penetration_m"] < 1e-3 and closing["time_s"] > 0
    assert touching[0]["name"] == "robot0:palm" and len(touching) >= 8
    assert all(c["distance_m"] <= 2e-6 for c in touching)  # the contacts the controller keeps (TOUCHING_DISTANCE)
    assert all(2e-6 < c["distance_m"] <= 5e-3 for c in data["contacts"]["near"])
    n = 3 * len(touching)
    coupled, uncoupled = data["verdicts"]["coupled"], data["verdicts"]["uncoupled"]
    for v in (coupled, uncoupled):
        assert v["G_shape"] == [6, n] and v["G_rank"] == 6
        assert v["H_shape"] == [18, n]  # 20 servos less the two welded wrist joints
        assert sum(v["dims"].values()) == n
        assert {"active_closure_margin", "mu_threshold", "heaviest_held_kg"} <= set(v)
    assert coupled["active_closure_margin"] > 0 and coupled["heaviest_held_kg"] > 0.1
    pairs = {c["actuator"]: c for c in data["coupled_actuators"]}
    assert set(pairs) == {f"robot0:A_{f}FJ1" for f in ("F", "M", "R", "L")}
    assert pairs["robot0:A_FFJ1"]["coupled_joint"] == "robot0:FFJ0"
    assert pairs["robot0:A_FFJ1"]["ratio"] == pytest.approx(R_J0, rel=1e-6)
    a = data["analysis"]
    assert a["num_contacts"] == len(touching) and a["subspaces"]["dims"] == coupled["dims"]
    # an idle actuator is a zero row of the coupled H (no contact on any link it moves); the others are not
    H = np.array(a["matrices"]["H"])
    assert len(data["actuators"]) == H.shape[0] == 18
    idle = [data["actuators"].index(name) for name in data["idle_actuators"]]
    assert not np.any(H[idle]) and np.all(np.abs(np.delete(H, idle, axis=0)).max(axis=1) > 0)
    assert a["problems"]["6"]["success"]


@needs_hands
@pytest.mark.slow
def test_analyze_shadow_hand_text_box_wrist_free(tmp_path, capsys):
    g = tmp_path / "shadow_box.npz"
    assert main(["analyze", "shadow_hand", "--object", "box", "--wrist", "free", "--export", str(g)]) == 0
    out = capsys.readouterr().out
    assert "closed on a box" in out and "wrist free" in out
    for words in ("touching (", "near (", "distance [mm]", "max penetration hand-object", "idle actuators",
                  "coupled actuators", "robot0:A_FFJ1 (robot0:FFJ1 + 1.142 robot0:FFJ0)", "coupled", "uncoupled",
                  "active force closure (margin)", "mu threshold (active closure)", "heaviest object held [kg]",
                  "Problem 6"):
        assert words in out, words
    from drake_grasp.grasp import GraspModel

    assert GraspModel.load(g).H.shape[0] == 20  # the wrist's two actuators too


@needs_hands
@pytest.mark.slow
def test_analyze_shadow_hand_object_file(tmp_path, capsys):
    sdf = tmp_path / "ball.sdf"
    sdf.write_text("""<?xml version="1.0"?><sdf version="1.9"><model name="ball"><link name="ball">
<inertial><mass>0.1</mass><inertia><ixx>6.4e-5</ixx><iyy>6.4e-5</iyy><izz>6.4e-5</izz></inertia></inertial>
<collision name="c"><geometry><sphere><radius>0.04</radius></sphere></geometry></collision>
</link></model></sdf>""")
    assert main(["analyze", "shadow_hand", "--object", str(sdf), "--object-body", "ball", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["object_body"] == "ball" and data["closing"]["power_grasp"]
    assert data["verdicts"]["coupled"]["G_rank"] == 6
    assert main(["analyze", "shadow_hand", "--object", str(sdf), "--object-body", "nope"]) == 1
    err = capsys.readouterr().err.strip().splitlines()  # (after the "loading" progress line)
    assert "object_body 'nope' is not a body" in err[-1] and "internal error" not in err[-1]


@needs_hands
@pytest.mark.slow
def test_simulate_shadow_hand_short(capsys):
    code = main(["simulate", "shadow_hand", "--object", "sphere", "--duration", "0.2", "--json"])
    out, err = capsys.readouterr()
    assert code in (0, EXIT_LOST)
    assert "warning" not in err.lower() and "simulated 0.2 s in" in err
    data = json.loads(out)
    assert data["verdict"]["verdict"] in (("held", "held, contacts opened") if code == 0 else ("lost",))
    hand = data["hand"]
    assert hand["object"] == "sphere" and hand["wrist"] == "fixed" and hand["closing"]["power_grasp"]
    assert {c["actuator"] for c in hand["coupled_actuators"]} == {f"robot0:A_{f}FJ1" for f in ("F", "M", "R", "L")}
    assert isinstance(hand["idle_actuators"], list)
    s = data["summary"]
    assert s["all_finite"] and s["solve_failures"] == 0
    assert s["num_controller_contacts"] == len(hand["contacts"]["touching"])  # the controller runs at the closed grasp
    assert s["max_drift_m"] < 1e-3


def test_evaluate_json_and_table(tmp_path, capsys):
    out = tmp_path / "p.npz"
    assert main(["evaluate", "--num", "12", "--out", str(out), "--json", "--seed", "3"]) == 0
    summary = json.loads(capsys.readouterr().out)
    stats = summary["stats"]
    assert stats["closure_margin"]["finite"] == 12 and stats["closed_fraction"] == 1.0
    assert 0 < stats["problem6_cost"]["median"] < 1.0 and stats["active_epsilon"]["median"] > 0
    from drake_grasp.batch import read_table

    table = read_table(out)
    assert len(table["closure_margin"]) == 12


def test_evaluate_chunk_size(tmp_path, capsys, monkeypatch):
    """--chunk-size reaches evaluate_grasps (a cluster user had no CLI way to set it): the same table."""
    import drake_grasp.perturbation as perturbation
    from drake_grasp.batch import read_table

    seen, original = [], perturbation.evaluate_grasps
    monkeypatch.setattr(perturbation, "evaluate_grasps",
                        lambda *a, **k: seen.append(k["chunk_size"]) or original(*a, **k))
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    assert main(["evaluate", "--num", "10", "--out", str(a), "--json", "--chunk-size", "3"]) == 0
    assert main(["evaluate", "--num", "10", "--out", str(b), "--json"]) == 0
    capsys.readouterr()
    assert seen == [3, 64]
    np.testing.assert_array_equal(read_table(a)["active_epsilon"], read_table(b)["active_epsilon"])
    assert main(["evaluate", "--chunk-size", "0"]) == 2


def test_evaluate_a_model_perturbs_its_grasp_not_the_paper_example(tmp_path, capsys):
    """MODEL's nominal grasp (three-finger hand: 10 contacts, its 0.3 kg cylinder) is the one perturbed."""
    from drake_grasp.batch import read_table

    out = tmp_path / "t.npz"
    assert main(["evaluate", "three_finger_hand", "--num", "6", "--out", str(out), "--json", "--mu", "0.8"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["num"] == 6 and summary["stats"]["evaluated"] == 6 and summary["mu"] == 0.8
    table = read_table(out)
    assert len(table["closure_margin"]) == 6
    paper = tmp_path / "p.npz"
    assert main(["evaluate", "--num", "6", "--out", str(paper), "--json"]) == 0
    capsys.readouterr()
    assert not np.allclose(read_table(paper)["problem6_cost"], table["problem6_cost"])


@needs_hands
def test_evaluate_a_third_party_hand_closes_it_first(tmp_path, capsys):
    assert main(["evaluate", "shadow_hand", "--num", "4", "--out", str(tmp_path / "s.npz")]) == 0
    out, err = capsys.readouterr()
    assert "closing shadow_hand onto sphere" in err and "perturbed grasps of shadow_hand / sphere" in out
    assert "in force closure 100.0%" in out


@pytest.mark.parametrize("argv, match", [
    (["evaluate", "--object", "sphere"], "--object applies to a MODEL"),
    (["evaluate", "--wrist", "free"], "--wrist applies to a MODEL"),
    (["evaluate", "no_such_model.urdf"], "model file not found: no_such_model.urdf"),
    (["evaluate", "--num", "0"], "expected a positive integer"),
    (["evaluate", "--seed=-1"], "argument --seed: expected an integer >= 0"),
    (["evaluate", "--sigma-position=-1e-3"], "argument --sigma-position: expected a finite number >= 0"),
    (["evaluate", "--out", "x.csv"], "expected a file ending in .parquet or .npz"),
    (["evaluate", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler needs --backend dask"),
])
def test_evaluate_errors_are_one_line(argv, match, capsys):
    assert main(argv) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]


def test_simulate_auto_squeeze_holds_the_unknown_push_the_default_loses(capsys):
    """The push of test_simulate_lost_grasp_exits_3 (30 N sideways, unknown), with --min-normal-force auto."""
    pytest.importorskip("drake_grasp.simulation")
    code = main(["simulate", "--duration", "0.3", "--disturbance", "30,0,0", "--disturbance-start", "0.05",
                 "--unknown-disturbance", "--min-normal-force", "auto", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["verdict"]["verdict"] == "held"
    assert data["summary"]["min_normal_force"] > 4 * 0.5  # "auto" resolved, far above the default
    assert main(["simulate", "--min-normal-force", "-1"]) == 2
    assert "expected 'auto' or a force >= 0" in capsys.readouterr().err


def test_simulate_switch_regulation_keeps_the_object_under_an_unknown_upward_push(capsys):
    """+z 20 N unknown from 0.3 s, --regulation-mode switch: the object stays within 1 mm (the "torque"
    mode loses it, test_simulation's twin), but five contacts open for a while: "held, contacts opened",
    exit 0; the summary says how often the restoring wrench went through the force problems."""
    pytest.importorskip("drake_grasp.simulation")
    code = main(["simulate", "--duration", "1.0", "--disturbance", "0,0,20", "--disturbance-start", "0.3",
                 "--unknown-disturbance", "--regulation-mode", "switch", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["verdict"]["verdict"] == "held, contacts opened"
    assert data["summary"]["held"] and data["summary"]["max_drift_m"] < 1e-3
    assert 0.3 < data["summary"]["restore_wrench_fraction"] < 1.0
    assert main(["simulate", "--regulation-mode", "fast"]) == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.slow
def test_sigterm_keeps_the_partial_table_as_ctrl_c_does(tmp_path):
    """A batch system's time limit (SIGTERM) left no table, only a hidden .tmp (a cluster user's find)."""
    import re
    import signal
    import time

    from drake_grasp.batch import read_table

    out, log = tmp_path / "t.parquet", tmp_path / "err.txt"
    with open(log, "w") as err_file:
        proc = subprocess.Popen([sys.executable, "-m", "drake_grasp", "evaluate", "--num", "100000", "--out", str(out)],
                                stdout=subprocess.DEVNULL, stderr=err_file, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not re.search(r"[1-9]\d*/100000", log.read_text()):
            time.sleep(0.5)  # until the progress shows rows done
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    partial, err = tmp_path / "t.partial.parquet", log.read_text()
    assert proc.returncode == 143 and "terminated (SIGTERM)" in err
    assert len(read_table(partial)["index"]) > 0 and not out.exists()


@pytest.mark.slow
def test_sigterm_during_simulate_is_still_sigterm(tmp_path):
    """simulate() turned the CLI's SIGTERM into its own interrupt: exit 130 and "interrupted" (a reviewer's find;
    batch systems and timeout read the status)."""
    import signal
    import time

    log = tmp_path / "err.txt"
    with open(log, "w") as err_file:
        proc = subprocess.Popen([sys.executable, "-m", "drake_grasp", "simulate", "--duration", "60"],
                                stdout=subprocess.DEVNULL, stderr=err_file, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and "simulating paper_hand" not in log.read_text() and proc.poll() is None:
            time.sleep(0.3)
        time.sleep(2.0)  # the run under way
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=60)
    err = log.read_text()
    assert proc.returncode == 143 and "terminated (SIGTERM)" in err and "interrupted at t = " in err


@needs_hands
def test_object_mass_of_a_third_party_hands_object(capsys):
    """The CLI had no way to weigh the built-in object (always 0.1 kg)."""
    assert main(["analyze", "shadow_hand", "--object-mass", "0.3", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    w = np.asarray(data["analysis"]["w_ext"] if "analysis" in data else data["w_ext"], dtype=float)
    assert w[5] == pytest.approx(-0.3 * 9.81, rel=1e-9)

