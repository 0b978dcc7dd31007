"""Preload: what closing leaves in U_PI, and closing torques for a chosen preload."""

import numpy as np
import pytest

from drake_grasp.analysis import optimize_forces
from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError
from drake_grasp.example import paper_example
from drake_grasp.prediction import predict_contact_forces
from drake_grasp.preload import closing_actuation_for_preload, closing_preload, penetration_preload
from drake_grasp.scene import make_grasp_scene


@pytest.fixture(scope="module")
def paper6():
    grasp, w = paper_example(mu=1.0)
    x6 = optimize_forces(grasp, w, problem=6, mu_safety=1.5, min_normal_force=0.5).x
    return grasp.with_mu(5.0), w, grasp.H @ x6  # true mu 5: nothing slides once loaded


def _creeping(grasp):
    return GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.0, c_normal=1e3, c_tangential=3e4)


def test_elastic_grasp_forgets_its_closing(paper6):
    grasp, w, u6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.3)
    r = closing_preload(grasp, comp, 1.5 * u6, w, duration=0.05, hold_actuation=u6, hold_time=0.05)
    static = predict_contact_forces(grasp, u6, w, comp)
    np.testing.assert_allclose(r.x, static.x, atol=1e-9)  # path independent
    # Torque control and isotropic contacts: no preload, and no closing torque makes one.
    iso = GraspCompliance.from_grasp(grasp, k_normal=1e5)
    d = closing_actuation_for_preload(grasp, iso, np.ones(27), w, duration=0.01, base_actuation=u6)
    assert d.rank == 0 and d.achieved.preload_norm < 1e-9


def test_creeping_grasp_remembers_its_closing(paper6):
    grasp, w, u6 = paper6
    comp = _creeping(grasp)
    hard = closing_preload(grasp, comp, 1.5 * u6, w, duration=0.2, time_step=2e-3, hold_actuation=u6, hold_time=0.1)
    soft = closing_preload(grasp, comp, u6, w, duration=0.3, time_step=2e-3)
    assert hard.preload_norm > soft.preload_norm + 0.1
    np.testing.assert_allclose(grasp.G @ hard.x + w, 0.0, atol=1e-8)
    np.testing.assert_allclose(grasp.H @ hard.x, u6, atol=1e-8)  # same torques at the end, other preload


@pytest.mark.parametrize("kind", ["creeping", "servo"])
def test_closing_actuation_reaches_a_reachable_preload(paper6, kind):
    grasp, w, u6 = paper6
    if kind == "creeping":
        comp, duration = _creeping(grasp), 0.2
    else:
        comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.5, joint_stiffness=1.0)
        duration = 0.004
    u_ref = u6 * (1.0 + 0.2 * np.random.default_rng(0).normal(size=8))
    target = closing_preload(grasp, comp, u_ref, w, duration=duration, time_step=2e-3).x_PI
    d = closing_actuation_for_preload(grasp, comp, target, w, duration=duration, time_step=2e-3, base_actuation=u6)
    assert d.rank > 0
    if kind == "servo":  # elastic: the map is affine, the fit exact
        assert d.error <= 1e-6 * np.linalg.norm(target)
        assert not d.achieved.sliding.any() and not d.achieved.released.any()
    else:  # the onset slides (normal forces start at 0, the tangential dampers are stiff): Gauss-Newton
        assert d.error <= 1e-2 * np.linalg.norm(target)


def test_bad_input(paper6):
    grasp, w, u6 = paper6
    comp = _creeping(grasp)
    with pytest.raises(GraspInputError, match="duration must be finite and > 0"):
        closing_preload(grasp, comp, u6, w, duration=0.0)
    with pytest.raises(GraspInputError, match=r"closing_actuation and hold_actuation must have shape \(8,\)"):
        closing_preload(grasp, comp, u6[:3], w, duration=0.1)


def test_penetration_preload_of_a_closed_grasp_held_by_servos():
    # A grasp closed a little too far (as a kinematic closing leaves it): fingers 1 and 3 curled by
    # 3 mrad, finger 2's distal joint by 2 mrad; the hand then holds that posture with PD servos.
    scene = make_grasp_scene("paper_hand", q0={"finger1_joint1": 0.003, "finger3_joint1": 0.003,
                                               "finger2_joint2": 0.002})
    ctx = scene.create_context()
    grasp = scene.grasp(ctx)
    comp = GraspCompliance.from_plant(scene.plant, ctx, grasp, joint_stiffness=5.0, tangential_ratio=0.8)
    lam0 = penetration_preload(grasp, comp)
    depth = np.array([max(0.0, -c.distance) for c in grasp.contacts])
    assert depth.max() > 1e-4
    np.testing.assert_allclose(lam0[2::3], 1e5 * depth, rtol=1e-12)
    np.testing.assert_allclose(lam0.reshape(-1, 3)[:, :2], 0.0)
    u_g = -comp.B.T @ comp.tau_gravity  # gravity compensation only
    w = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -0.5 * 9.81])
    settled = predict_contact_forces(grasp, u_g, w, comp, preload=lam0)
    assert settled.converged and max(settled.residual) < 1e-9
    assert np.all(settled.cone_ratio <= 1.0 + 1e-9) and settled.sliding.any()
    assert np.linalg.norm(settled.parts["PI"]) > 0.5  # [N]: the closing left a passive internal force
