"""ControlPlan and ForceStep: per-contact-set plans, the residual check, the torque-made restoring force."""

import numpy as np
import pytest

from drake_grasp.contact_plans import make_plan
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.force_step import ForceStep, ResidualTolerance, StepSettings


def _plan_step(paper, torque_limited=True, tau_min=None, tau_max=None, gravity_compensation=True):
    """(plan, ForceStep, grasp, x_state) of the paper hand's nominal grasp; limits: the grasp's, or these (N·m)."""
    scene, context, grasp = paper
    plant = scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    args = dict(actuation=plant.MakeActuationMatrix().T, problem="auto", solver="clarabel", solver_options=None,
                weights=(1.0, 10.0), mu_safety=1.5, min_normal_force=0.5, fast=True, torque_limited=torque_limited)
    plan = make_plan(plant, plant_context, scene.object_body, grasp.contacts, grasp=grasp, **args)
    lo = np.array(grasp.tau_min) if tau_min is None else np.full(grasp.num_actuators, tau_min)
    hi = np.array(grasp.tau_max) if tau_max is None else np.full(grasp.num_actuators, tau_max)
    settings = StepSettings(plant, plant.CreateDefaultContext(), scene.object_body, lo, hi,
                            plant.MakeActuationMatrix().T, gravity_compensation, 20, ResidualTolerance())
    return plan, ForceStep(settings, plan), grasp, plant.GetPositionsAndVelocities(plant_context)


@pytest.fixture(scope="module")
def plan_and_step(paper):
    return _plan_step(paper)[:3]


def test_plan_of_the_nominal_set(plan_and_step):
    plan, _, grasp = plan_and_step
    assert plan.contact_names == grasp.contact_names and plan.problem_order == (6, 5)
    assert plan.force_closed and plan.build_count == 2
    A = plan.active_wrench_map  # G_O P_AO G_O^+: identity on G(U_AO), zero on G(U_PO)
    G_O = plan.kinematics.G_O
    np.testing.assert_allclose(A @ (G_O @ plan.subspaces.V_AO), G_O @ plan.subspaces.V_AO, atol=1e-9)
    np.testing.assert_allclose(A @ (G_O @ plan.subspaces.V_PO), 0, atol=1e-9)


def test_residual_check(plan_and_step):
    plan, step, grasp = plan_and_step
    fp = plan.programs[5]  # an x-form program: equilibrium is checked
    w = np.array([0, 0, 0, 0, 0, -4.905])
    from drake_grasp.analysis import optimize_forces

    sol = optimize_forces(grasp, w, problem=5, mu_safety=1.5, min_normal_force=0.5)
    assert step.residual_error(fp, sol.x, grasp.G, w) is None
    off = sol.x.copy()
    off[2] += 0.05  # 0.05 N more palm push: equilibrium broken beyond 1e-4 of the force scale
    assert "equilibrium" in step.residual_error(fp, off, grasp.G, w)
    cone = sol.x.copy()
    cone[3] += cone[5]  # contact 1's tangential force beyond mu_design n
    zform = plan.programs[6]  # the z-form meets equilibrium by construction: only the cones are checked
    assert "friction cone" in step.residual_error(zform, cone, grasp.G, w)


def test_torque_restore_is_made_by_torques(plan_and_step):
    plan, step, grasp = plan_and_step
    fp = plan.programs[5]
    x = np.zeros(27)
    x[2::3] = 3.0  # inside every cone
    u = np.zeros(8)
    w_r = np.array([0, 0, 0, 0.2, 0, 0.1])
    xa, ua, applied, scale = step.torque_restore(fp, x, u, grasp.G, grasp.H, w_r)
    assert scale == 1.0
    np.testing.assert_allclose(applied, w_r, atol=1e-9)  # in the range of G H^T
    dx = xa - x
    np.testing.assert_allclose(dx, grasp.H.T @ np.linalg.lstsq(grasp.H.T, dx, rcond=None)[0], atol=1e-9)  # in range H^T
    np.testing.assert_allclose(ua, grasp.H @ dx, atol=1e-12)
    xa, ua, applied, scale = step.torque_restore(fp, x, u, grasp.G, grasp.H, 1e3 * w_r)  # too big: scaled
    assert 0 <= scale < 1 and np.all(np.abs(ua) <= 2.0 + 1e-12)


def test_controller_keeps_one_step_per_contact_set(paper_scene):
    c = WholeHandGraspController(paper_scene.plant, paper_scene.object_body, scene_graph=paper_scene.scene_graph)
    assert c.build_count == 2  # Problem 6 and its Problem 5 fallback of the nominal set
    assert c.closure_nominal


def _step(paper, torque_limited, tau_min, tau_max, gravity_compensation=True):
    plan, step, _, x_state = _plan_step(paper, torque_limited, tau_min, tau_max, gravity_compensation)
    u, fields, *_ = step(x_state, None, None, 0, [0] * len(plan.problem_order), None, step.initial_skip_memory())
    return u, fields


def test_an_optimum_beyond_the_limits_is_clipped_and_flagged_on_either_side(paper):
    """M19/M20: programs without torque rows (torque_limited=False) may ask for torques beyond the limits
    the step is given; the command is clipped into [tau_min, tau_max] and flagged 'clipped', below as above."""
    u_free, f_free = _step(paper, False, -1e6, 1e6)
    assert f_free["success"] and not f_free["clipped"]
    mid = float(np.median(u_free))
    assert np.min(u_free) < mid < np.max(u_free)
    for lo, hi in ((mid, 10.0), (-10.0, mid)):  # only the lower limit binds, then only the upper
        u, fields = _step(paper, False, lo, hi)
        assert fields["success"] and fields["clipped"], (lo, hi)
        assert np.all(u >= lo) and np.all(u <= hi)


@pytest.fixture(scope="module")
def plan_step_grasp(paper):
    return _plan_step(paper)


def test_a_step_on_the_fallback_is_reported_as_fallback(plan_step_grasp):
    """M21: with the primary skipped (skips > 0) Problem 5 solves: status 'fallback', not 'ok'."""
    plan, step, grasp, x_state = plan_step_grasp
    holds = [0] * len(plan.problem_order)
    _, ok, *_ = step(x_state, None, None, 0, list(holds), None, step.initial_skip_memory())
    assert ok["success"] and ok["problem"] == 6 and ok["status"] == "ok"
    _, fb, skips, *_ = step(x_state, None, None, 3, list(holds), None, step.initial_skip_memory())
    assert fb["success"] and fb["problem"] == 5 and fb["status"] == "fallback" and skips == 2


def test_residual_check_uses_the_design_cones(plan_step_grasp):
    """M22: a force inside the true cone (mu = 1) but outside the design cone (mu / 1.5) is refused."""
    plan, step, grasp, _ = plan_step_grasp
    w = np.array([0, 0, 0, 0, 0, -4.905])
    from drake_grasp.analysis import optimize_forces

    sol = optimize_forces(grasp, w, problem=5, mu_safety=1.5, min_normal_force=0.5)
    x = sol.x.copy()
    k = int(np.argmax(x[2::3]))
    n = x[3 * k + 2]
    x[3 * k : 3 * k + 2] = [0.85 * n, 0.0]  # |f_t| = 0.85 n: within mu = 1, beyond mu_design = 0.667
    assert "friction cone" in step.residual_error(plan.programs[6], x, grasp.G, w)


def test_torque_restore_may_use_the_true_cones(plan_step_grasp):
    """M23: with restore_mu_safety = 1 the restoring force may use the margin mu_safety leaves: a force on the
    edge of every design cone still takes a small restoring wrench in full."""
    plan, step, grasp, _ = plan_step_grasp
    fp = plan.programs[5]
    x = np.zeros(27)
    x[2::3] = 3.0
    x[0::3] = fp.mu_design * 3.0 * (1 - 1e-9)  # on the design cones' edge, 1/3 of n inside the true ones
    w_r = 1e-3 * np.array([0, 0, 0, 0.2, 0, 0.1])
    _, _, applied, scale = step.torque_restore(fp, x, np.zeros(8), grasp.G, grasp.H, w_r)
    assert scale == 1.0
    np.testing.assert_allclose(applied, w_r, atol=1e-9)


def test_torque_restore_respects_the_torque_limits(plan_step_grasp):
    """M24: the restoring torque is scaled down so that u + a H x_r stays within [lo, hi]."""
    from drake_grasp.regulation import restore_by_torque

    plan, step, grasp, _ = plan_step_grasp
    x = np.zeros(27)
    x[2::3] = 3.0
    w_r = np.array([0, 0, 0, 0.2, 0, 0.1])
    lo, hi = -np.full(8, 1e-3), np.full(8, 1e-3)
    free = restore_by_torque(x, np.zeros(8), grasp.G, grasp.H, w_r, 1.0, -np.full(8, 1e6), np.full(8, 1e6))
    assert free[3] == 1.0 and np.abs(free[1]).max() > 1e-3  # the full restore needs more than 1e-3 N·m
    _, ua, _, scale = restore_by_torque(x, np.zeros(8), grasp.G, grasp.H, w_r, 1.0, lo, hi)
    assert scale < 1.0
    assert np.all(ua <= hi) and np.all(ua >= lo)


def test_a_clip_at_a_finite_limit_is_flagged_when_the_other_side_is_unlimited(paper):
    """The "clipped" slack is per side: an unlimited upper side (clipped at its 1e6 stand-in) once
    widened the finite lower limit by 100 N·m, so a command clipped there read unclipped."""
    u_free, _ = _step(paper, False, -1e6, 1e6)
    mid = float(np.median(u_free))
    for lo, hi in ((mid, np.inf), (-np.inf, mid)):
        u, fields = _step(paper, False, lo, hi)
        assert fields["success"] and fields["clipped"], (lo, hi)
        assert np.all(u >= min(lo, 1e6)) and np.all(u <= hi)
