"""ControlPlan and ForceStep: per-contact-set plans, the residual check, the torque-made restoring force."""

import numpy as np
import pytest

from drake_grasp.contact_plans import make_plan
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.force_step import ForceStep, ResidualTolerance, StepSettings


@pytest.fixture(scope="module")
def plan_and_step(paper):
    scene, context, grasp = paper
    plant = scene.plant
    plant_context = plant.GetMyContextFromRoot(context)
    args = dict(actuation=plant.MakeActuationMatrix().T, problem="auto", solver="clarabel", solver_options=None,
                weights=(1.0, 10.0), mu_safety=1.5, min_normal_force=0.5, fast=True, torque_limited=True)
    plan = make_plan(plant, plant_context, scene.object_body, grasp.contacts, grasp=grasp, **args)
    settings = StepSettings(plant, plant.CreateDefaultContext(), scene.object_body, np.array(grasp.tau_min),
                            np.array(grasp.tau_max), plant.MakeActuationMatrix().T, True, 20, ResidualTolerance())
    return plan, ForceStep(settings, plan), grasp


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
