"""Closed-loop tests: the controller holding the object in a SAP simulation."""

import numpy as np
import pytest

from drake_grasp.errors import GraspInputError
from drake_grasp.simulation import Disturbance, SimulationLog, simulate

PUSH = dict(profile="step", force=(2.0, 0.0, 0.0), start=0.5)


@pytest.fixture(scope="module")
def gravity_log():
    return simulate("paper_hand", duration=2.0)


@pytest.fixture(scope="module")
def known_push_log():
    return simulate("paper_hand", duration=2.0, disturbance=PUSH, known_disturbance=True)


@pytest.fixture(scope="module")
def unknown_push_log():
    return simulate("paper_hand", duration=2.0, disturbance=PUSH, known_disturbance=False)


def _check_holds(summary, contacts):
    assert summary["all_finite"]
    assert summary["max_drift_m"] < 1e-3
    assert summary["min_contacts"] == contacts and not summary["lost_contact"]
    assert summary["solve_failures"] == 0
    assert summary["max_abs_tau"] <= summary["tau_limit"] + 1e-12 and summary["torques_within_limits"]


@pytest.mark.slow
def test_paper_hand_holds_under_gravity(gravity_log):
    s = gravity_log.summary()
    print("gravity:", {k: s[k] for k in ("max_drift_m", "max_cone_ratio", "max_cone_ratio_settled",
                                          "passive_internal_fraction", "real_time_factor", "step_time_median_ms")})
    _check_holds(s, 9)
    assert s["steps"] == 2001 and s["problems_used"] == [6]
    assert s["real_time_factor"] > 0


@pytest.mark.slow
def test_known_push_is_held(known_push_log):
    s = known_push_log.summary()
    print("known push:", s["max_drift_m"], s["max_abs_tau"])
    _check_holds(s, 9)
    after = known_push_log.times >= 0.5 + 1e-9
    np.testing.assert_allclose(known_push_log.w_ext[after, 3], 2.0, atol=1e-12)  # the controller knew


@pytest.mark.slow
def test_unknown_push_is_reported(unknown_push_log, known_push_log):
    s = unknown_push_log.summary()
    print("unknown push:", s["max_drift_m"], s["min_contacts"], s["max_cone_ratio"])
    assert s["all_finite"]
    assert s["disturbance"]["known"] is False and s["disturbance"]["force"] == [2.0, 0.0, 0.0]
    np.testing.assert_allclose(unknown_push_log.w_ext[:, 3:], [[0.0, 0.0, -4.905]] * len(unknown_push_log.times),
                               atol=1e-12)  # weight only: the controller did not know
    # same commands as without any disturbance until the push; the logs differ after it
    assert np.max(np.abs(unknown_push_log.p_WO - known_push_log.p_WO)) > 0


@pytest.mark.slow
def test_three_finger_hand_holds():
    s = simulate("three_finger_hand", duration=2.0).summary()
    print("three finger:", s["max_drift_m"], s["max_cone_ratio"], s["passive_internal_fraction"])
    _check_holds(s, 10)


@pytest.mark.slow
def test_simulated_forces_in_cones(gravity_log, known_push_log):
    for log in (gravity_log, known_push_log):
        s = log.summary()
        assert s["max_cone_ratio"] <= s["mu"] + 1e-6
        # the palm carries the weight mostly as a normal force; every contact pushes
        x = log.x_sim.reshape(len(log.times), -1, 3)
        settled = log.times >= 0.05
        assert np.all(x[settled, :, 2] > 0)


@pytest.mark.slow
def test_record_writes_html(tmp_path):
    path = tmp_path / "grasp.html"
    log = simulate("paper_hand", duration=0.05, record=path)
    assert log.html == str(path) and path.is_file()
    text = path.read_text()
    assert "<html" in text.lower() and len(text) > 10_000
    assert '<script src="http' not in text  # self-contained: no network needed to view it


def test_disturbance_profiles():
    step = Disturbance("step", force=(1, 2, 3), start=0.1)
    assert step.scale(0.05) == 0.0 and step.scale(0.2) == 1.0
    np.testing.assert_allclose(step.wrench(0.2), [0, 0, 0, 1, 2, 3])
    ramp = Disturbance.from_spec(dict(profile="ramp", force=(1, 0, 0), start=0.0, ramp_time=0.5))
    assert ramp.scale(0.25) == pytest.approx(0.5) and ramp.scale(2.0) == 1.0
    sine = Disturbance("sinusoid", torque=(0, 0, 0.1), start=0.0, period=0.4)
    assert sine.scale(0.1) == pytest.approx(1.0)
    assert Disturbance("step", force=(1, 0, 0), start=0.0, stop=0.3).scale(0.5) == 0.0
    with pytest.raises(GraspInputError, match="profile must be"):
        Disturbance("square")
    with pytest.raises(GraspInputError, match="unknown disturbance keys"):
        Disturbance.from_spec(dict(forse=(1, 0, 0)))
    with pytest.raises(GraspInputError, match="force must be a finite 3-vector"):
        Disturbance(force=(1, 0))


@pytest.mark.slow
def test_sinusoid_run_and_controller_kwargs():
    log = simulate("paper_hand", duration=0.3, disturbance=dict(profile="sinusoid", force=(0, 1.0, 0), start=0.05,
                                                               period=0.1),
                   controller=dict(min_normal_force=1.0))
    assert isinstance(log, SimulationLog)
    s = log.summary()
    assert s["all_finite"] and s["max_drift_m"] < 1e-3 and s["solve_failures"] == 0


def test_bad_arguments():
    with pytest.raises(GraspInputError, match="duration must be"):
        simulate("paper_hand", duration=-1.0)
    with pytest.raises(GraspInputError, match=r"controller: unknown option\(s\) \['nonsense'\]"):
        simulate("paper_hand", duration=0.01, controller={"nonsense": 3})
    with pytest.raises(GraspInputError, match="at most twice the time step"):  # sampled at 1 ms it would vanish
        simulate("paper_hand", duration=0.01, disturbance={"profile": "sinusoid", "force": (0, 0, 20), "period": 2e-3})
    with pytest.raises(GraspInputError, match="min_normal_force must be a number"):
        simulate("paper_hand", duration=0.01, controller={"min_normal_force": True})


def test_asymmetric_limits_are_logged_and_kept():
    log = simulate("paper_hand", duration=0.05, controller={"torque_limits": (-0.3, 2.0)})
    np.testing.assert_allclose(log.tau_min, -0.3)
    np.testing.assert_allclose(log.tau_limit, 2.0)
    assert log.summary()["torques_within_limits"] and np.all(log.tau >= -0.3 - 1e-12)


def test_the_log_keeps_the_true_friction_and_a_design_above_it_is_warned(caplog):
    """mu=1.6 given to the controller over geometry of mu 1: the log's mu (the verdict's "sliding" test) is the
    geometry's, and the run warns that the design cones (1.6 / 1.5) are wider than the real ones."""
    with caplog.at_level("WARNING", logger="drake_grasp"):
        log = simulate("paper_hand", duration=0.05, controller={"mu": 1.6})
    np.testing.assert_allclose(log.mu, 1.0)
    np.testing.assert_allclose(log.mu_design, 1.6 / 1.5)
    assert any("above the true friction" in r.getMessage() for r in caplog.records)


@pytest.mark.slow
def test_fast_attempts_log_nothing_at_the_torque_limits():
    # A known 20 N push: Problem 6 is infeasible, Problem 5 runs at the torque limits with the
    # guard rows held in; its fast attempts that stop early are retried with the default
    # settings, and must not log "Clarabel returns ..." every period (10 lines in 0.3 s before).
    import logging

    records = []

    class _Keep(logging.Handler):
        def emit(self, record):
            records.append(record.getMessage())

    handler = _Keep(level=logging.DEBUG)
    logger = logging.getLogger("drake")
    logger.addHandler(handler)
    try:
        log = simulate("paper_hand", duration=0.8, known_disturbance=True,
                       disturbance={"profile": "step", "force": (20.0, 0.0, 0.0), "start": 0.5})
    finally:
        logger.removeHandler(handler)
    s = log.summary()
    assert 5 in s["problems_used"] and s["fallback_steps"] > 0 and s["solve_failures"] == 0
    assert s["max_drift_m"] < 5e-4  # held
    assert not [r for r in records if r.startswith("Clarabel returns")]


@pytest.mark.parametrize("kwargs, match", [
    (dict(start=float("nan")), "start must be finite"),
    (dict(start=-1.0), "start must be finite and >= 0"),
    (dict(start=0.5, stop=0.2), "stop must be after start"),
    (dict(stop="abc"), "stop must be a number"),
    (dict(force=(1.0, "x", 0.0)), "force must be a finite 3-vector"),
    (dict(period=0.0), "period must be finite and > 0"),
])
def test_disturbance_rejects_bad_times_and_values(kwargs, match):
    with pytest.raises(GraspInputError, match=match):
        Disturbance(**kwargs)


@pytest.mark.parametrize("kwargs, match", [
    (dict(controller=[1, 2]), "controller must be None or a dict"),
    (dict(duration="abc"), "duration must be a number"),
    (dict(progress=3), "progress must be None or a callable"),
    # These two hung (t + 1e-300 == t; a plant step of 1e-300 s), and the message said "disturbance progress_period".
    (dict(progress=print, progress_period=1e-300), r"^progress_period must be finite and >= 1e-06 \[s\]"),
    # Checked before the run (a bad record path failed only after it; a negative rate was accepted).
    (dict(record="/nonexistent/dir/x.html"), r"record '/nonexistent/dir/x.html': the folder"),
    (dict(realtime_rate=-1), "realtime_rate must be a finite number >= 0"),
    (dict(realtime_rate="x"), "realtime_rate must be a finite number >= 0"),
])
def test_simulate_names_bad_arguments(kwargs, match):
    with pytest.raises(GraspInputError, match=match):
        simulate("paper_hand", **kwargs)


def test_a_failed_plant_step_is_a_simulation_error():
    """The Shadow hand under TAMSI: Drake's solver does not converge (the plant alone too). A raw
    RuntimeError escaped simulate, no log; now the error says when and under which setting."""
    import importlib.util

    from drake_grasp.errors import SimulationError

    if importlib.util.find_spec("gymnasium_robotics") is None:
        pytest.skip("the hands extra is not installed")
    with pytest.warns(UserWarning, match="not enforced by the plant"):
        with pytest.raises(SimulationError, match=r"shadow_hand failed at t = 0\.0\d+ s \(contact_approximation="
                                                  r"'tamsi'.*failed to converge.*'sap'"):
            simulate("shadow_hand", duration=0.05, contact_approximation="tamsi")


def test_a_coarse_plant_gets_a_controller_at_its_step():
    """A 5 ms plant under the 1 ms controller got 5 updates per plant step and 250 rad/s (a helper's
    three-finger hand lost its cylinder to an unknown 5 N push)."""
    import warnings

    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.scene import make_grasp_scene

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # simulate picks period = the plant's step: no warning
        log = simulate("paper_hand", duration=0.05, time_step=5e-3)
    assert np.allclose(np.diff(log.times), 5e-3) and log.summary()["held"]
    scene = make_grasp_scene("paper_hand", time_step=5e-3)
    with pytest.warns(UserWarning, match=r"the plant steps every 0.005 s and the controller every 0.001 s"):
        ctrl = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, period=1e-3)
    assert ctrl.regulator.gains.bandwidth == pytest.approx(100.0)  # "auto" at the 5 ms sampling, not 250
    assert ctrl.regulator.period == pytest.approx(1e-3)  # the integrators advance every update (a reviewer's find)


def test_simulate_takes_a_scene_and_refuses_conflicting_options():
    from drake_grasp.scene import make_grasp_scene

    scene = make_grasp_scene("paper_hand", time_step=2e-3)
    log = simulate(scene, duration=0.02)
    assert np.allclose(np.diff(log.times), 2e-3)
    with pytest.raises(GraspInputError, match=r"diagram is built already .*simulate\('paper_hand', q0=scene\.q0"):
        simulate(scene, duration=0.02)
    with pytest.raises(GraspInputError, match=r"leave \['q0', 'time_step'\] unset"):
        simulate(make_grasp_scene("paper_hand"), duration=0.02, q0=np.zeros(15), time_step=2e-3)
    # An explicit value equal to the default is still a conflicting setting (it was taken for "unset").
    with pytest.raises(GraspInputError, match=r"leave \['time_step'\] unset"):
        simulate(make_grasp_scene("paper_hand", time_step=2e-3), duration=0.02, time_step=1e-3)
    with pytest.raises(GraspInputError, match=r"leave \['contact_approximation'\] unset"):
        simulate(make_grasp_scene("paper_hand"), duration=0.02, contact_approximation="sap")
    with pytest.raises(GraspInputError, match=r"scene_options \['contact_model'\]: pass them to simulate itself"):
        simulate("paper_hand", duration=0.02, scene_options={"contact_model": "hydroelastic"})


def test_a_plant_step_too_small_to_simulate_is_refused():
    from drake_grasp.errors import ModelError

    with pytest.raises(ModelError, match=r"time_step must be 0 \(a continuous plant\) or finite and >= 1e-06"):
        simulate("paper_hand", duration=0.05, time_step=1e-300)


def test_progress_is_reported():
    seen = []
    simulate("paper_hand", duration=0.05, progress=lambda t, wall: seen.append((t, wall)), progress_period=0.02)
    times = [t for t, _ in seen]
    assert times == pytest.approx([0.02, 0.04, 0.05])
    assert all(w > 0 for _, w in seen)


@pytest.mark.slow
def test_a_lost_grasp_is_reported_in_time():
    """An unknown 30 N upward push takes the sphere out of the hand with the "torque" regulation mode
    (the default "switch" keeps it): grasp_lost, within 20 ms of the object passing the lost
    tolerance, and the summary says it was not held."""
    log = simulate("paper_hand", duration=1.0, disturbance=dict(force=(0.0, 0.0, 30.0), start=0.5),
                   known_disturbance=False, controller={"regulation_mode": "torque"})
    s = log.summary()
    assert s["held"] is False and s["verdict"] == "lost" and s["grasp_lost_time"] >= 0.5
    passed = log.times[np.flatnonzero(log.position_error > 5e-3)[0]]
    assert s["grasp_lost_time"] - passed <= 0.02
    assert "grasp_lost" in s["status_counts"] and s["all_finite"]
    assert np.all(np.abs(log.tau) <= log.tau_limit + 1e-12)


@pytest.mark.slow
def test_unknown_push_is_rejected_by_the_regulator(unknown_push_log):
    s = unknown_push_log.summary()
    assert s["held"] and s["max_drift_m"] < 1e-4 and s["min_contacts"] == 9  # 2 N: back within 0.1 mm


@pytest.mark.slow
def test_tracking_without_geometry_port():
    log = simulate("paper_hand", duration=0.2, track_contacts=False)
    assert np.all(log.tracking_time == 0) and log.summary()["held"]


@pytest.mark.slow
def test_user_model_with_a_separate_object_file():
    """A hand file and an object file (here the three-finger hand's, loaded as a user would)."""
    from drake_grasp.scene import BUILTIN_MODELS, models_dir

    log = simulate(models_dir() / "three_finger_hand.urdf", duration=0.3, object_body="cylinder",
                   object_model=models_dir() / "cylinder_object.sdf",
                   q0=dict(BUILTIN_MODELS["three_finger_hand"].q0_joints))
    s = log.summary()
    assert s["num_controller_contacts"] == 10 and s["max_drift_m"] < 1e-3 and s["all_finite"]


@pytest.mark.slow
def test_predicted_forces_beside_the_simulated_ones():
    """simulate(predict_forces=True): the compliance model's x_pred per row, within 15 % of x_sim after onset."""
    log = simulate("paper_hand", duration=0.3, predict_forces=True)
    assert log.x_pred is not None and log.x_pred.shape == log.x_sim.shape
    k = int(np.argmin(np.abs(log.times - 0.1)))
    assert np.linalg.norm(log.x_pred[k] - log.x_sim[k]) < 0.15 * np.linalg.norm(log.x_sim[k])
    assert simulate("paper_hand", duration=0.05).x_pred is None  # off by default


@pytest.mark.slow
def test_predicted_forces_under_a_push_push_and_balance():
    """A known +x 16 N push (Problem 6 holds it, 9 of 9 contacts): the active-set law had cycled, x_pred held
    normals of -261 N and broke equilibrium by 16 N (a researcher's run); SAP's own law follows the push."""
    from drake_grasp.scene import make_grasp_scene

    log = simulate("paper_hand", duration=0.8, disturbance=dict(force=(16, 0, 0), start=0.5), predict_forces=True)
    grasp = make_grasp_scene("paper_hand").grasp()
    after = log.times >= 0.05
    assert log.x_pred[:, 2::3].min() >= -1e-9
    assert np.abs(log.x_pred[after] @ grasp.G.T + log.w_ext[after]).max() < 0.05
    err = np.linalg.norm(log.x_pred[after] - log.x_sim[after], axis=1) / np.linalg.norm(log.x_sim[after], axis=1)
    assert np.median(err) < 0.1


def test_object_wrench_source_sums_its_disturbances(paper_scene):
    from drake_grasp.simulation import ObjectWrenchSource

    gs = paper_scene
    a = Disturbance(force=(1.0, 0, 0), start=0.0)
    b = Disturbance(profile="ramp", torque=(0, 0, 0.2), start=0.0, ramp_time=1.0)
    src = ObjectWrenchSource(gs.plant, gs.object_body, [a, b], known=True, lead=0.0)  # told as it acts
    ctx = src.CreateDefaultContext()
    ctx.SetTime(0.5)
    plant_ctx = gs.plant.CreateDefaultContext()
    src.get_input_port(0).FixValue(ctx, gs.plant.get_body_poses_output_port().Eval(plant_ctx))
    forces = src.get_output_port(0).Eval(ctx)
    assert len(forces) == 1 and forces[0].body_index == gs.object_body.index()
    np.testing.assert_allclose(forces[0].F_Bq_W.translational(), [1.0, 0, 0])
    np.testing.assert_allclose(forces[0].F_Bq_W.rotational(), [0, 0, 0.1])
    weight = gs.object_weight()
    np.testing.assert_allclose(src.get_output_port(1).Eval(ctx), weight + np.r_[0, 0, 0.1, 1.0, 0, 0], atol=1e-12)
    ahead = ObjectWrenchSource(gs.plant, gs.object_body, [a, b])  # the default lead: the plant's step (1 ms)
    actx = ahead.CreateDefaultContext()
    actx.SetTime(0.5)
    ahead.get_input_port(0).FixValue(actx, gs.plant.get_body_poses_output_port().Eval(plant_ctx))
    np.testing.assert_allclose(ahead.get_output_port(1).Eval(actx), weight + np.r_[0, 0, 0.1002, 1.0, 0, 0],
                               atol=1e-12)
    np.testing.assert_allclose(ahead.get_output_port(0).Eval(actx)[0].F_Bq_W.rotational(), [0, 0, 0.1])
    unknown = ObjectWrenchSource(gs.plant, gs.object_body, a, known=False)
    uctx = unknown.CreateDefaultContext()
    unknown.get_input_port(0).FixValue(uctx, gs.plant.get_body_poses_output_port().Eval(plant_ctx))
    np.testing.assert_allclose(unknown.get_output_port(1).Eval(uctx), weight, atol=1e-12)
    with pytest.raises(GraspInputError, match="disturbance"):
        ObjectWrenchSource(gs.plant, gs.object_body, 3.0)


def test_switch_mode_keeps_the_unknown_upward_push_the_torque_mode_drops():
    """+z 20 N, unknown, from 0.3 s: "torque" loses the grasp; "switch" (the default) balances the
    restoring wrench in the programs while the object moves and keeps it, with every contact back."""
    push = dict(force=[0.0, 0.0, 20.0], start=0.3)
    torque = simulate("paper_hand", duration=1.0, disturbance=push, known_disturbance=False,
                      controller={"regulation_mode": "torque"})
    switch = simulate("paper_hand", duration=1.0, disturbance=push, known_disturbance=False)
    assert not torque.summary()["held"] and "wrench" not in set(torque.restore_mode)
    s = switch.summary()
    assert s["held"] and np.max(switch.drift) < 1e-3 and switch.num_contacts[-1] == len(switch.contact_names)
    before, after = switch.times < 0.3, switch.times > 0.31
    assert set(switch.restore_mode[1:][before[1:]]) == {"torque"}  # quiet until the push
    assert 0.3 < s["restore_wrench_fraction"] and np.any(switch.restore_mode[after] == "wrench")


def test_switch_mode_stays_on_torque_in_a_quiet_hold():
    log = simulate("paper_hand", duration=1.0)  # the default mode is "switch"
    assert log.summary()["restore_wrench_fraction"] == 0.0 and set(log.status[1:]) == {"ok"}


def test_a_push_while_the_grasp_settles_is_grasp_lost_in_time():
    """For its first 50 ms the desired pose follows the object (the grasp settles): an unknown +z 200 N
    push from 5 ms took the sphere 17 mm out of its place while the status said contact_lost, grasp_lost
    only at 0.14 s (an audit's find). The desired pose is now checked against the grasp's place, during the
    settling and after it (the object trapped 17 mm off stays grasp_lost)."""
    log = simulate("paper_hand", duration=0.1, known_disturbance=False,
                   disturbance=Disturbance(profile="step", force=(0, 0, 200), start=0.005))
    drift = np.linalg.norm(log.p_WO - log.p_WO[0], axis=1)
    status = np.asarray(log.status)
    assert (drift > 5e-3).any() and (status == "grasp_lost").any()
    crossed, lost = log.times[np.argmax(drift > 5e-3)], log.times[np.argmax(status == "grasp_lost")]
    assert lost - crossed <= 0.02  # issue 13: within 20 ms of the moment it happens
    assert not log.summary()["held"] and status[-1] == "grasp_lost"


def test_a_known_push_meets_the_command_made_for_it():
    """The controller's command computed at t reaches the plant at its next step, so a known push told at
    t acted one step unopposed: a known +z 40 N step opened contacts (the upward pushes kept all 9 at no
    size). simulate tells it one plant step ahead (ObjectWrenchSource's lead): all 9 kept (a researcher's find)."""
    log = simulate("paper_hand", duration=0.8, disturbance=Disturbance(profile="step", force=(0, 0, 40), start=0.5))
    s = log.summary()
    assert s["verdict"] == "held" and s["max_drift_m"] < 1e-4
    with pytest.raises(GraspInputError, match="lead must be a finite number >= 0"):
        from drake_grasp.scene import make_grasp_scene
        from drake_grasp.simulation import ObjectWrenchSource

        scene = make_grasp_scene("paper_hand")
        ObjectWrenchSource(scene.plant, scene.object_body, lead=-1e-3)


def test_simulate_refuses_a_hanging_period_a_given_scene_graph_and_a_run_under_one_period():
    """A closed-loop fuzzer's finds: period 1e-9 s updated 1e6 times a plant step (a hang, after a warning);
    controller={"scene_graph": 5} was silently replaced; a 0.5 ms run had one row and read "held, contacts
    opened"; "no" for the skipper's squeeze and the compliance's gravity read as true."""
    with pytest.raises(GraspInputError, match=r"period must be at least 1e-06 \[s\]"):
        simulate("paper_hand", duration=0.01, controller={"period": 1e-9})
    with pytest.raises(GraspInputError, match=r"tracking_period must be at least 1e-06"):
        simulate("paper_hand", duration=0.01, controller={"tracking_period": 1e-12})
    with pytest.raises(GraspInputError, match=r"unknown option\(s\) \['scene_graph'\]"):
        simulate("paper_hand", duration=0.01, controller={"scene_graph": 5})
    with pytest.raises(GraspInputError, match="shorter than one control period"):
        simulate("paper_hand", duration=5e-4)
    with pytest.raises(GraspInputError, match="squeeze must be True or False"):
        simulate("paper_hand", duration=0.01, controller={"solve_skipping": {"squeeze": "no"}})
    with pytest.raises(GraspInputError, match="gravity must be True or False"):
        simulate("paper_hand", duration=0.01, controller={"robust": {"gravity": "no"}})


def test_restoring_force_figure_and_the_windup_warning(monkeypatch):
    """A user's quiet hold wound the pose regulation up to 49.7 N on a 1.96 N sphere (the object
    started pressed into the palm) while every step said "ok": the summary gives the figure and
    simulate() warns when it passes RESTORE_WARNING times the force the controller was told."""
    from types import SimpleNamespace

    import drake_grasp.simulation as sim
    from drake_grasp.log import SimulationLog

    fake = SimpleNamespace(w_restore=np.array([[0, 0, 0, 0, 0, 1.0], [0, 0, 0, 3.0, 0, -4.0]]),
                           w_ext=np.array([[0, 0, 0, 0, 0, -2.0], [0, 0, 0, 0, 0, -2.0]]))
    assert SimulationLog.restoring_force(fake) == {"max_restore_force_N": 5.0, "restore_over_wrench": 2.5}
    log = simulate("paper_hand", duration=0.05)
    s = log.summary()
    assert 0 <= s["max_restore_force_N"] and s["restore_over_wrench"] < sim.RESTORE_WARNING
    monkeypatch.setattr(sim, "RESTORE_WARNING", 0.0)  # any restoring force at all now counts as wound up
    with pytest.warns(UserWarning, match=r"the pose regulation pushed up to .* the weight and known push"):
        simulate("paper_hand", duration=0.05)


def test_a_start_deep_in_the_object_is_warned_of():
    """A q0 4.9 mm into the object ran to "lost" with no word why (the CLI's own check had gone)."""
    with pytest.warns(UserWarning, match=r"the object starts inside the hand \(.*'finger1_link2' 4\.9 mm"):
        simulate("paper_hand", duration=0.01, q0={"finger1_joint1": 0.1})


def test_hydroelastic_contacts_are_logged():
    """A scene made compliant-hydroelastic (SceneGraphConfig) was logged as "no contact": min_contacts 0,
    mean simulated force 0, while ContactResults held 9 hydroelastic contacts carrying the 4.9 N weight (a
    Drake user's find). Now each surface's resultant is the contact's force, and it balances the weight."""
    from pydrake.geometry import SceneGraphConfig

    from drake_grasp.scene import make_grasp_scene

    G = make_grasp_scene("paper_hand").grasp().G  # the nominal grasp map (the sphere moves < 0.5 mm)
    scene = make_grasp_scene("paper_hand", contact_model="hydroelastic_with_fallback")
    config = SceneGraphConfig()
    config.default_proximity_properties.compliance_type = "compliant"
    config.default_proximity_properties.hydroelastic_modulus = 5e6
    config.default_proximity_properties.resolution_hint = 0.005
    scene.scene_graph.set_config(config)
    log = simulate(scene, duration=0.2)
    assert log.summary()["min_pairs"] == 9 and int(log.num_contacts[-1]) == 9
    residual = G @ log.x_sim[-1] + log.w_ext[-1]  # G x + w_ext = 0 at rest
    assert np.abs(residual).max() < 0.01 * abs(log.w_ext[-1][5])
    assert np.all(np.isfinite(log.cone_ratio[-1])) and log.cone_ratio[-1].max() < 1.0


def test_a_decimated_log_is_every_kth_row_and_the_logger_lets_its_rows_go():
    """A 60 s run had peaked 2.2 GB over its start, and every run kept its raw rows after returning (Drake keeps
    Python systems alive: +26 MB per 2 s run in a sweep; a long-run user's measurements). log_period logs less;
    the logger holds nothing once the log is made, and what it held was slim (no GraspDiagnostics)."""
    import gc

    from drake_grasp.log import GraspLogger

    before = {id(o) for o in gc.get_objects() if isinstance(o, GraspLogger)}
    full = simulate("paper_hand", duration=0.2)
    every = simulate("paper_hand", duration=0.2, log_period=0.005)
    assert len(every.times) == 41 and len(full.times) == 201
    np.testing.assert_array_equal(every.times, full.times[::5])
    np.testing.assert_array_equal(every.x_sim, full.x_sim[::5])
    np.testing.assert_array_equal(every.tau, full.tau[::5])
    loggers = [o for o in gc.get_objects() if isinstance(o, GraspLogger) and id(o) not in before]  # (ours)
    assert loggers and all(not o.raw for o in loggers)
    with pytest.raises(GraspInputError, match=r"log_period 0\.0005 s must be a whole multiple of the controller's"):
        simulate("paper_hand", duration=0.1, log_period=5e-4)
    with pytest.raises(GraspInputError, match=r"log_period 0\.0015 s must be a whole multiple"):  # (rows half a
        simulate("paper_hand", duration=0.1, log_period=1.5e-3)                                 # step off)
    with pytest.raises(GraspInputError, match="log_period with predict_forces"):
        simulate("paper_hand", duration=0.1, log_period=0.01, predict_forces=True)
    # The run's end is a row (a lost grasp after the last multiple had read "held"; a reviewer's repro).
    ends = simulate("paper_hand", duration=0.2, log_period=0.03)
    np.testing.assert_allclose(ends.times, [0, 0.03, 0.06, 0.09, 0.12, 0.15, 0.18, 0.2], atol=1e-12)
    np.testing.assert_array_equal(ends.x_sim[-1], full.x_sim[-1])
    assert ends.duration == 0.2 and len(simulate("paper_hand", duration=0.05, log_period=0.1).times) == 2
    with pytest.raises(GraspInputError, match="log_period must be finite and > 0"):
        simulate("paper_hand", duration=0.1, log_period=float("nan"))


def test_ctrl_c_keeps_the_run_so_far():
    """Ctrl-C in a long simulate() stopped at once but threw away everything simulated (a long-run user's
    find). It is a KeyboardInterrupt still, carrying the log up to the moment it came."""
    from drake_grasp.errors import SimulationInterrupted

    def progress(t, wall):
        if t >= 0.15:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt, match=r"interrupted at t = 0\.15 s of 5 s") as info:
        simulate("paper_hand", duration=5.0, progress=progress, progress_period=0.05)
    assert isinstance(info.value, SimulationInterrupted)
    log = info.value.log
    import pickle  # a worker process's interrupt reaches its parent whole (it had broken the pool)

    again = pickle.loads(pickle.dumps(info.value))
    assert isinstance(again, SimulationInterrupted) and str(again) == str(info.value) and again.log == log
    assert log.duration == pytest.approx(0.15) and len(log.times) == 151
    assert log.summary()["verdict"] == "held"


def test_the_force_split_is_the_same_across_the_logs_blocks():
    """process() splits x_sim - x_opt in blocks of 1024 rows (bounding its memory): rows past a block's end
    get the split of their own data (a full log's rows against a decimated one's, whose blocks fall elsewhere)."""
    from drake_grasp.log import _SPLIT_BLOCK

    full = simulate("paper_hand", duration=1.1)
    every = simulate("paper_hand", duration=1.1, log_period=0.002)
    assert len(full.times) > _SPLIT_BLOCK > len(every.times)
    np.testing.assert_allclose(every.diff_parts, full.diff_parts[::2], atol=1e-9, rtol=0)
