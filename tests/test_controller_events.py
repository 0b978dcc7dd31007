"""The controller as a Drake user drives it by hand: Drake's own event calls, a re-initialized
Context, the object body it accepts, the lost checks without regulation and the regulation's rate."""

import warnings

import numpy as np
import pytest

from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.scene import make_grasp_scene
from tests.controller_steps import step as _step


@pytest.fixture(scope="module")
def scene():
    return make_grasp_scene("paper_hand")


@pytest.fixture(scope="module")
def x_nominal(scene):
    return scene.plant.GetPositionsAndVelocities(scene.plant.CreateDefaultContext())


@pytest.fixture(scope="module")
def controller(scene):
    return WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)


def _step_count(controller, context) -> int:
    return controller.get_diagnostics_output_port().Eval(context).step


def test_forced_unrestricted_update_runs_one_update(controller, x_nominal):
    """Drake's way to unit-test an update (it returned without doing anything before)."""
    ctx = controller.CreateDefaultContext()
    controller.get_plant_state_input_port().FixValue(ctx, x_nominal)
    scratch = ctx.Clone()
    controller.CalcForcedUnrestrictedUpdate(ctx, scratch.get_mutable_state())
    assert _step_count(controller, ctx) == 0  # the update went into the given State
    diag = controller.get_diagnostics_output_port().Eval(scratch)
    assert diag.step == 1 and diag.status == "ok"
    controller.ExecuteForcedEvents(ctx)
    assert _step_count(controller, ctx) == 1  # ExecuteForcedEvents: the update in place


def test_initialization_keeps_a_context_that_has_run(controller, x_nominal):
    """A Context cloned mid-run and put into a new Simulator: Initialize() must not add an update."""
    ctx = controller.CreateDefaultContext()
    controller.get_plant_state_input_port().FixValue(ctx, x_nominal)
    controller.ExecuteInitializationEvents(ctx)
    assert _step_count(controller, ctx) == 1
    for _ in range(3):
        controller.step(ctx)
    u = controller.get_actuation_output_port().Eval(ctx).copy()
    controller.ExecuteInitializationEvents(ctx)
    assert _step_count(controller, ctx) == 4
    np.testing.assert_array_equal(controller.get_actuation_output_port().Eval(ctx), u)


@pytest.mark.parametrize("body", ["palm", "finger1_link1"])
def test_a_body_that_is_not_free_is_a_model_error(scene, body):
    """Welded or jointed bodies ended the process (Drake's failed check is a SystemExit)."""
    with pytest.raises(ModelError, match="free body"):
        WholeHandGraspController(scene.plant, body, scene_graph=scene.scene_graph)


def test_a_body_of_another_plant_is_a_model_error(scene):
    other = make_grasp_scene("paper_hand")
    with pytest.raises(ModelError, match="must be a body of this plant"):
        WholeHandGraspController(scene.plant, other.object_body,
                                 scene_graph=scene.scene_graph)
    with pytest.raises(ModelError, match="object_body"):
        WholeHandGraspController(scene.plant, 5, scene_graph=scene.scene_graph)


def test_without_regulation_the_lost_check_still_measures(scene, x_nominal):
    """regulation_bandwidth=None used to report position_error 0 and "ok" with the object 15 mm away."""
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                 regulation_bandwidth=None)
    assert c.regulator is None
    _, diag, ctx = _step(c, x_nominal)
    assert diag.status == "ok" and diag.position_error == pytest.approx(0.0, abs=1e-12)
    x = x_nominal.copy()
    x[14] += 8e-3
    _, diag, _ = _step(c, x, context=ctx)
    assert diag.position_error == pytest.approx(8e-3) and diag.status == "grasp_lost"
    assert "from its pose in the grasp" in diag.grasp_lost_reason  # (no regulator, no commanded pose)
    desired = np.concatenate([x[12:15], x[8:12]])  # a commanded pose there: measured from it
    ctx2 = c.CreateDefaultContext()
    c.get_object_pose_input_port().FixValue(ctx2, desired)
    _, diag, _ = _step(c, x, context=ctx2)
    assert diag.position_error == pytest.approx(0.0, abs=1e-12)


def test_untracked_object_beyond_the_tolerance_of_its_place_is_lost(controller, x_nominal):
    """15 mm from its place in the grasp (within 4x the tolerance): reported lost, forces still commanded."""
    x = x_nominal.copy()
    x[12] += 15e-3
    _, diag, _ = _step(controller, x)
    assert diag.status == "grasp_lost" and "from its place in the grasp" in diag.grasp_lost_reason
    assert diag.x.size == 27 and np.any(diag.x != 0)


def test_regulation_bandwidth_follows_the_period(scene):
    """"auto": 0.5 / period rad/s, at most 250 (250 at 1 kHz); a given ω with ω·period > 1 warns
    (250 rad/s at 10 ms threw the object out of the hand)."""
    slow = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, period=1e-2)
    assert slow.regulator.gains.bandwidth == pytest.approx(50.0)
    fast = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)
    assert fast.regulator.gains.bandwidth == pytest.approx(250.0)
    with pytest.warns(UserWarning, match="loses its damping"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, period=1e-2,
                                 regulation_bandwidth=250.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, period=1e-2,
                                 regulation_bandwidth=40.0)


def test_construction_warns_of_what_a_user_would_want_to_know(scene):
    three = make_grasp_scene("three_finger_hand")
    straight = three.plant.GetDefaultPositions()
    straight[:-7] = 0.0  # the fingers straight (the URDF's zero positions): only the palm touches
    with pytest.warns(UserWarning, match="not in force closure"):
        WholeHandGraspController(three.plant, three.object_body, scene_graph=three.scene_graph,
                                 grasp_positions=straight)
    with pytest.warns(UserWarning, match="widens the friction cones"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, mu_safety=0.5)
    with pytest.warns(UserWarning, match="beyond the model's effort limits"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                 torque_limits=(-5.0, 5.0))


def test_bad_grasp_positions_and_foreign_scene_graph(scene):
    q = scene.plant.GetDefaultPositions()
    q[8:12] = 0.0
    with pytest.raises(GraspInputError, match="quaternion of 'sphere'"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph, grasp_positions=q)
    other = make_grasp_scene("paper_hand")
    with pytest.raises(ModelError, match="scene_graph must be the SceneGraph"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=other.scene_graph)
