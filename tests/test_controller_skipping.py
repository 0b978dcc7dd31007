"""The controller's solve_skipping option in closed loop: a twin controller solving every step
sees the same plant state; the kept answers stay within the skipper's tolerances of it."""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import GraspInputError
from drake_grasp.scene import make_grasp_scene
from drake_grasp.simulation import Disturbance, ObjectWrenchSource

TOL_N, TOL_NM = 0.05, 0.005


@pytest.fixture(scope="module")
def twin_run():
    """0.4 s of the paper hand under a known push, driven by the skipping controller; a twin solving
    every step reads the same state and wrench. Per step: both controllers' diagnostics."""
    gs = make_grasp_scene("paper_hand", time_step=1e-3, contact_model="point")
    b, plant = gs.builder, gs.plant
    common = dict(scene_graph=gs.scene_graph, grasp_positions=gs.q0)
    skip = b.AddSystem(WholeHandGraspController(plant, gs.object_body, solve_skipping=dict(
        tolerance_N=TOL_N, tolerance_Nm=TOL_NM, max_skip_steps=10), **common))
    every = b.AddSystem(WholeHandGraspController(plant, gs.object_body, **common))
    # a sinusoidal push known to both controllers: 1.5 N along x, 0.01 N·m about z
    push = b.AddSystem(ObjectWrenchSource(plant, gs.object_body, [
        Disturbance(profile="sinusoid", force=(1.5, 0, 0), start=0.0, period=2 * np.pi / 15),
        Disturbance(profile="sinusoid", torque=(0, 0, 0.01), start=0.0, period=2 * np.pi / 20)]))
    b.Connect(plant.get_body_poses_output_port(), push.get_input_port(0))
    b.Connect(push.get_output_port(0), plant.get_applied_spatial_force_input_port())
    for c in (skip, every):
        b.Connect(plant.get_state_output_port(), c.get_plant_state_input_port())
        b.Connect(gs.scene_graph.get_query_output_port(), c.get_geometry_query_input_port())
        b.Connect(push.get_output_port(1), c.get_external_wrench_input_port())
    b.Connect(skip.get_actuation_output_port(), plant.get_actuation_input_port())
    sim = Simulator(gs.build())
    ctx = sim.get_mutable_context()
    plant.SetPositions(plant.GetMyMutableContextFromRoot(ctx), gs.q0)
    sim.Initialize()
    cs, ce = skip.GetMyContextFromRoot(ctx), every.GetMyContextFromRoot(ctx)
    rows = []
    for k in range(400):
        sim.AdvanceTo((k + 1) * 1e-3)
        rows.append((skip.get_diagnostics_output_port().Eval(cs), every.get_diagnostics_output_port().Eval(ce)))
    return rows


def test_kept_answers_stay_within_the_tolerance_of_solving_every_step(twin_run):
    kept = [ds for ds, _ in twin_run if ds.solve_skipped]
    assert len(kept) > 0.5 * len(twin_run)  # it does skip: most steps keep the previous optimum
    for ds, de in twin_run:
        assert ds.step == de.step and ds.problem == de.problem == 6
        assert ds.status == de.status == "ok"
        # the solver's own tolerance on top of the skipper's certified one
        assert np.linalg.norm(ds.x - de.x) <= TOL_N + 1e-3
        assert np.linalg.norm(ds.tau - de.tau) <= TOL_NM + 1e-4
        if ds.solve_skipped:
            assert ds.skip_force_bound <= TOL_N and ds.skip_torque_bound <= TOL_NM
            assert ds.skip_reason in ("kept", "refined") and ds.solver_status.startswith("P6: kept")
            # inside every cone: x* in the design cones, x* + x_r (the regulator's restoring force,
            # in diagnostics.x) in the true ones (mu = 1.5 mu_design)
            X = ds.x.reshape(-1, 3)
            assert (1.5 * ds.mu_design * X[:, 2] - np.hypot(X[:, 0], X[:, 1])).min() >= -1e-9
    # at least one solve every max_skip_steps + 1 steps
    reasons = [ds.skip_reason for ds, _ in twin_run]
    assert "max_skip_steps" in reasons
    run = 0
    for ds, _ in twin_run:
        run = run + 1 if ds.solve_skipped else 0
        assert run <= 10


def test_skip_memory_lives_in_the_context(paper_scene):
    gs = paper_scene
    ctrl = WholeHandGraspController(gs.plant, gs.object_body, scene_graph=gs.scene_graph, grasp_positions=gs.q0,
                                    solve_skipping=True)
    x_state = np.concatenate([gs.q0, np.zeros(gs.plant.num_velocities())])
    a, b = ctrl.CreateDefaultContext(), ctrl.CreateDefaultContext()
    for c in (a, b):
        ctrl.get_plant_state_input_port().FixValue(c, x_state)
    first = ctrl.step(a)
    assert not first.solve_skipped and first.skip_reason == "first"
    second = ctrl.step(a)
    assert second.solve_skipped  # the same data: the previous optimum is kept
    np.testing.assert_allclose(second.tau, first.tau, atol=1e-6)
    # another Context of the same controller has no previous optimum of its own
    other = ctrl.step(b)
    assert not other.solve_skipped and other.skip_reason == "first"


@pytest.mark.parametrize("option, match", [
    ({"bogus": 1}, "unknown option"),
    ({"tolerance_N": -1.0}, "tolerance_N"),
    ({"max_skip_steps": 1.5}, "max_skip_steps"),
    ({"carry": "y"}, "carry"),
    ("yes", "solve_skipping must be"),
])
def test_bad_skipping_options(paper_scene, option, match):
    gs = paper_scene
    with pytest.raises(GraspInputError, match=match):
        WholeHandGraspController(gs.plant, gs.object_body, scene_graph=gs.scene_graph, solve_skipping=option)


def test_skipping_needs_the_reduced_problem6(paper_scene):
    gs = paper_scene
    for kwargs in (dict(fast=False), dict(problem=5)):
        with pytest.raises(GraspInputError, match="reduced Problem 6"):
            WholeHandGraspController(gs.plant, gs.object_body, scene_graph=gs.scene_graph, solve_skipping=True,
                                     **kwargs)
