"""The robust Problem 6: cones on the predicted total force."""

import numpy as np
import pytest

from drake_grasp.analysis import optimize_forces
from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError
from drake_grasp.example import paper_example
from drake_grasp.grasp import GraspModel
from drake_grasp.prediction import predict_contact_forces, prediction_map
from drake_grasp.robust import RobustProblem6, RobustStep, optimize_forces_robust
from drake_grasp.subspaces import decompose

DESIGN = dict(mu_safety=1.5, min_normal_force=0.5)


@pytest.fixture(scope="module")
def paper6():
    grasp, w = paper_example(mu=1.0)
    plain = optimize_forces(grasp, w, problem=6, **DESIGN)
    assert plain.success
    return grasp, w, plain


@pytest.mark.parametrize("k", [1e3, 1e5])
def test_isotropic_robust_is_plain(paper6, k):
    grasp, w, plain = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=k)
    rob = optimize_forces_robust(grasp, w, comp, **DESIGN)
    assert rob.success
    np.testing.assert_allclose(rob.x, plain.x, atol=1e-5)
    np.testing.assert_allclose(rob.x_pred, rob.x, atol=1e-8)  # no passive part to predict
    assert rob.cost == pytest.approx(plain.cost, rel=1e-6)


@pytest.mark.parametrize("kq", [1.0, 10.0])
def test_robust_keeps_predicted_forces_in_the_design_cones(paper6, kq):
    grasp, w, plain = paper6
    # Servoed joints (PD, stiffness kq N·m/rad about the grasp posture): part of the torque goes
    # into the servo springs and the forces the hand gets leave Problem 6's cones.
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, joint_stiffness=kq)
    mu_design = 1.0 / DESIGN["mu_safety"]
    plain_pred = predict_contact_forces(grasp, grasp.H @ plain.x, w, comp)
    assert plain_pred.cone_ratio.max() > mu_design * 1.05
    rob = optimize_forces_robust(grasp, w, comp, **DESIGN)
    assert rob.success
    check = predict_contact_forces(grasp, rob.tau, w, comp)  # the active-set prediction agrees
    assert check.converged and not check.sliding.any() and not check.released.any()
    np.testing.assert_allclose(check.x, rob.x_pred, atol=1e-7)
    assert check.cone_ratio.max() <= mu_design * (1 + 1e-5)
    assert check.x[2::3].min() >= DESIGN["min_normal_force"] - 1e-6
    np.testing.assert_allclose(grasp.G @ check.x + w, 0.0, atol=1e-8)


def test_tangentially_stiff_contacts_make_it_infeasible_and_it_says_so(paper6):
    grasp, w, plain = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, tangential_ratio=2.0)
    # Plain Problem 6's torques put the link-1 contacts on the TRUE cone's edge (mu = 1) ...
    assert predict_contact_forces(grasp, grasp.H @ plain.x, w, comp).cone_ratio.max() == pytest.approx(1.0)
    rob = optimize_forces_robust(grasp, w, comp, **DESIGN)
    assert not rob.success and "Infeasible" in rob.status  # ... and no torque fits the design cones
    assert np.all(np.isnan(rob.x))


def test_built_once_updates_match_one_shot(paper6):
    grasp, w, _ = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, tangential_ratio=0.5, joint_stiffness=1.0)
    sub = decompose(grasp)
    L_u, L_w, l0 = prediction_map(grasp, comp)
    rp = RobustProblem6(9, 8, num_passive_internal=sub.V_PI.shape[1], mu=1.0, **DESIGN)
    for push in ([0, 0, 0, 0, 0, 0], [0, 0, 0, 0.5, 0, 0], [0, 0.01, 0, 0, 0.3, 0]):
        w_k = w + np.array(push, dtype=float)
        rp.update(grasp.G, grasp.H, w_k, sub.V_PI, L_u, L_w @ w_k + l0, tau_min=grasp.tau_min, tau_max=grasp.tau_max)
        step = rp.solve()
        one = optimize_forces_robust(grasp, w_k, comp, **DESIGN)
        assert step.success and one.success
        np.testing.assert_allclose(step.x_pred, one.x_pred, atol=1e-6)
        np.testing.assert_allclose(step.tau, one.tau, atol=1e-6)


def test_bad_input(paper6):
    grasp, w, _ = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4)
    with pytest.raises(GraspInputError, match="problem must be 6"):
        optimize_forces_robust(grasp, w, comp, problem=5)
    with pytest.raises(GraspInputError, match="u_g must be a finite"):  # (reported PrimalInfeasible before)
        optimize_forces_robust(grasp, w, comp, u_g=np.full(8, np.nan))
    seven = GraspModel(grasp.G[:, :21], grasp.H[:, :21], grasp.mu[:7], grasp.tau_min, grasp.tau_max)
    with pytest.raises(GraspInputError, match="compliance has 9 contacts, grasp 7"):  # (numpy's concatenate error)
        optimize_forces_robust(seven, w, comp)
    with pytest.raises(GraspInputError, match="mu_safety must be finite and >= 1"):
        RobustProblem6(9, 8, num_passive_internal=13, mu_safety=0.5)
    rp = RobustProblem6(9, 8, num_passive_internal=13)
    with pytest.raises(GraspInputError, match="call update"):
        rp.solve()
    with pytest.raises(GraspInputError, match=r"V_PI must have shape \(27, 13\)"):
        rp.update(grasp.G, grasp.H, w, np.zeros((27, 12)), np.zeros((27, 8)), np.zeros(27))


@pytest.mark.parametrize("kq", [0.0, 1.0])
def test_z_form_equals_x_form(paper6, kq):
    grasp, w, _ = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, tangential_ratio=0.5, joint_stiffness=kq)
    x_form = optimize_forces_robust(grasp, w, comp, **DESIGN)
    z_form = optimize_forces_robust(grasp, w, comp, form="z", **DESIGN)
    assert x_form.success and z_form.success
    np.testing.assert_allclose(z_form.tau, x_form.tau, atol=1e-5)
    np.testing.assert_allclose(z_form.x_pred, x_form.x_pred, atol=1e-5)
    np.testing.assert_allclose(grasp.G @ z_form.x + w, 0.0, atol=1e-9)
    np.testing.assert_allclose(decompose(grasp).V_PI.T @ z_form.x, 0.0, atol=1e-9)


@pytest.mark.parametrize("fast", [False, True])
def test_robust_step_equals_one_shot(paper6, fast):
    grasp, w, _ = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, tangential_ratio=0.5, joint_stiffness=1.0)
    ref = optimize_forces_robust(grasp, w, comp, **DESIGN)
    assert ref.success
    step = RobustStep(grasp, comp, fast=fast, **DESIGN)
    sub = decompose(grasp)
    # The controller's inputs: a basis of U_AI (any, only its span matters) and x0 = -G^+ w.
    V = sub.V_AI @ np.linalg.qr(np.random.default_rng(0).normal(size=(sub.V_AI.shape[1],) * 2))[0]
    x0 = -np.linalg.pinv(grasp.G) @ w
    for _ in range(2):  # built once: a second solve with the same inputs gives the same answer
        sol = step.solve(grasp.H, V, x0, w, grasp.tau_min, grasp.tau_max)
        assert sol.success
        np.testing.assert_allclose(sol.x, ref.x, atol=1e-5 if not fast else 2e-3)
        np.testing.assert_allclose(sol.x_pred, ref.x_pred, atol=1e-5 if not fast else 2e-3)
        np.testing.assert_allclose(grasp.G @ sol.x, -w, atol=1e-9)
    # update_reduced writes what update writes (z form).
    rp = RobustProblem6(grasp.num_contacts, grasp.num_actuators, num_passive_internal=sub.V_PI.shape[1],
                        mu=grasp.mu, form="z", num_active_internal=sub.V_AI.shape[1], **DESIGN)
    L_u, L_w, l0 = prediction_map(grasp, comp)
    u_g = 0.01 * np.ones(grasp.num_actuators)
    rp.update(grasp.G, grasp.H, w, sub.V_PI, L_u, L_w @ w + l0, tau_min=grasp.tau_min, tau_max=grasp.tau_max,
              u_g=u_g, V_AI=V, x0=x0)
    a = rp.solve()
    rp.update_reduced(grasp.H, V, x0, L_u, L_w @ w + l0, tau_min=grasp.tau_min, tau_max=grasp.tau_max, u_g=u_g)
    b = rp.solve()
    np.testing.assert_allclose(a.x, b.x, atol=1e-12)
    np.testing.assert_allclose(a.x_pred, b.x_pred, atol=1e-12)


def test_robust_step_bad_input(paper6):
    grasp, _, _ = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4)
    with pytest.raises(GraspInputError, match="grasp"):
        RobustStep("grasp", comp)
    with pytest.raises(GraspInputError, match="compliance"):
        RobustStep(grasp, "compliance")
    rp = RobustProblem6(grasp.num_contacts, grasp.num_actuators, form="x")
    with pytest.raises(GraspInputError, match="update_reduced"):
        rp.update_reduced(grasp.H, np.zeros((27, 8)), np.zeros(27), np.zeros((27, 8)), np.zeros(27))
