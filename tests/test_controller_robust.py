"""The controller's robust option: the robust Problem 6 (cones on the predicted total force) per step."""

import numpy as np
import pytest

from drake_grasp.contacts import grasp_from_plant
from drake_grasp.controller import WholeHandGraspController
from drake_grasp.errors import GraspInputError, ModelError


def _controller(gs, **kwargs):
    kwargs.setdefault("scene_graph", gs.scene_graph)
    return WholeHandGraspController(gs.plant, gs.object_body, grasp_positions=gs.q0, regulation_bandwidth=None,
                                    **kwargs)


def _steps(ctrl, gs, num=5, seed=0, amplitude=2e-3):
    """Diagnostics of ``num`` updates at states near the grasp (joints ± ``amplitude`` rad), one Context."""
    rng = np.random.default_rng(seed)
    plant = gs.plant
    ctx = ctrl.CreateDefaultContext()
    out = []
    hand = [plant.get_joint(j).position_start() for j in plant.GetJointIndices()
            if plant.get_joint(j).num_positions() == 1]
    for _ in range(num):
        q = np.array(gs.q0)
        q[hand] += rng.uniform(-amplitude, amplitude, len(hand))
        ctrl.get_plant_state_input_port().FixValue(ctx, np.concatenate([q, np.zeros(plant.num_velocities())]))
        out.append(ctrl.step(ctx))
    return out


def _cone_ratio(x):
    X = np.asarray(x).reshape(-1, 3)
    return np.hypot(X[:, 0], X[:, 1]) / X[:, 2]


def test_isotropic_torque_control_is_the_papers_problem6(paper_scene):
    """Isotropic contacts, no joint stiffness: the prediction is x itself (NOTES §7), so the robust
    step commands Problem 6's forces."""
    gs = paper_scene
    robust = _controller(gs, robust=dict(tangential_ratio=1.0))
    plain = _controller(gs)
    assert robust.robust is not None and plain.robust is None
    for dr, dp in zip(_steps(robust, gs), _steps(plain, gs), strict=True):
        assert dr.status == dp.status == "ok" and dr.problem == dp.problem == 6
        assert dr.solver_status.startswith("P6: robust")
        # equal up to the linearization: the maps are the nominal grasp's, the states 2 mrad off it
        np.testing.assert_allclose(dr.x_pred, dr.x, atol=0.02)
        np.testing.assert_allclose(dr.x, dp.x, atol=0.05)
        np.testing.assert_allclose(dr.tau, dp.tau, atol=5e-3)
        assert dp.x_pred.size == 0  # no prediction without the option
    # where the maps are made (the nominal grasp): equal to the solver's precision
    at_grasp = _steps(robust, gs, num=1, amplitude=0.0)[0]
    plain_at_grasp = _steps(plain, gs, num=1, amplitude=0.0)[0]
    np.testing.assert_allclose(at_grasp.x_pred, at_grasp.x, atol=1e-6 * np.abs(at_grasp.x).max())
    np.testing.assert_allclose(at_grasp.x, plain_at_grasp.x, atol=2e-3)


def test_servoed_joints_keep_the_predicted_forces_in_the_design_cones(paper_scene):
    """Joint stiffness (a servo at its set point) makes part of the force passive: the plain
    Problem 6's commanded forces then predict cone ratios beyond the design mu, the robust ones do not."""
    from drake_grasp.compliance import GraspCompliance
    from drake_grasp.prediction import prediction_map

    gs = paper_scene
    options = dict(joint_stiffness=10.0, k_normal=1e4, tangential_ratio=1.0)
    robust = _controller(gs, robust=options)
    plain = _controller(gs)
    mu_d = robust.mu / robust.mu_safety
    dr, dp = _steps(robust, gs, num=1)[0], _steps(plain, gs, num=1)[0]
    assert dr.status == "ok" and dr.problem == 6
    assert (_cone_ratio(dr.x_pred) <= mu_d + 1e-6).all()
    # the plain command through the same prediction (at the nominal grasp, where both plans are made)
    context = gs.create_context()
    gs.plant.SetPositions(gs.plant_context(context), gs.q0)
    grasp = grasp_from_plant(gs.plant, gs.plant_context(context), gs.object_body)
    comp = GraspCompliance.from_plant(gs.plant, context, grasp, object_body=gs.object_body, **options)
    L_u, L_w, l0 = prediction_map(grasp, comp)
    x_plain_pred = L_u @ dp.tau + L_w @ dp.w_ext + l0
    assert _cone_ratio(x_plain_pred).max() > mu_d.max() + 0.01  # what the robust option is for


def test_no_torque_fits_the_design_cones_falls_back(paper_scene):
    """Tangentially stiff contacts (k_t = 3 k_n, like SAP at contact onset): the link-1 forces sit on
    their true cone whatever the torques, the robust problem is infeasible; Problem 5 runs, and the
    status says so."""
    gs = paper_scene
    ctrl = _controller(gs, robust=dict(tangential_ratio=3.0), fallback_hold_steps=0)
    for d in _steps(ctrl, gs, num=2):
        assert d.status == "fallback" and d.problem == 5 and d.success
        assert "P6: robust" in d.solver_status and "Infeasible" in d.solver_status
        assert np.isfinite(d.tau).all() and (np.abs(d.tau) <= ctrl.tau_max + 1e-9).all()


@pytest.mark.parametrize("kwargs, match", [
    (dict(robust={"bogus": 1}), "unknown option"),
    (dict(robust="yes"), "robust must be"),
    (dict(robust=True, solve_skipping=True), "cannot be combined"),
    (dict(robust=True, fast=False), "reduced Problem 6"),
    (dict(robust=dict(tangential_ratio=-1.0)), "tangential_ratio"),
])
def test_bad_robust_options(paper_scene, kwargs, match):
    with pytest.raises(GraspInputError, match=match):
        _controller(paper_scene, **kwargs)


def test_robust_without_contact_parameters_names_the_option(paper_scene):
    gs = paper_scene
    context = gs.create_context()
    grasp = grasp_from_plant(gs.plant, gs.plant_context(context), gs.object_body)
    # contacts given, no scene graph: the compliance has no proximity properties to read
    with pytest.raises(ModelError, match="robust: .*k_normal"):
        _controller(gs, contacts=grasp, scene_graph=None, robust=True)


def test_closed_loop_cone_ratios_after_the_onset():
    """Under SAP (paper hand, 0.5 s): with the robust option (whose restoring force then stays in the
    design cones + 5 %), every simulated contact force is within 1.05 x the design mu from 0.2 s on
    (after the onset transient); the plain controller's regulation (true cones) goes beyond it."""
    from drake_grasp.simulation import simulate

    def worst_after(log, t0=0.2):
        return float(np.nan_to_num(log.cone_ratio)[log.times >= t0].max())

    safe = simulate("paper_hand", duration=0.5, controller=dict(robust=True))
    default = simulate("paper_hand", duration=0.5)
    mu_d = float(safe.mu_design.max())
    assert safe.summary()["held"] and set(safe.summary()["status_counts"]) == {"ok"}
    assert worst_after(safe) <= 1.05 * mu_d
    assert worst_after(default) > 1.05 * mu_d  # the regulator used the true cones' margin
    assert safe.summary()["max_drift_m"] < 1e-4


def test_robust_keeps_the_restoring_force_in_the_design_cones(paper_scene):
    gs = paper_scene
    assert _controller(gs, robust=True).regulation_mu_safety == pytest.approx(1.5 / 1.05)
    assert _controller(gs).regulation_mu_safety == 1.0
    assert _controller(gs, robust=True, regulation_mu_safety=1.0).regulation_mu_safety == 1.0


@pytest.mark.parametrize("value", [0.5, 2.0, float("nan"), "a"])
def test_bad_regulation_mu_safety(paper_scene, value):
    with pytest.raises(GraspInputError, match="regulation_mu_safety"):
        _controller(paper_scene, regulation_mu_safety=value)


def test_robust_with_couplings_builds_the_coupled_compliance():
    """The Shadow hand (couplings, idle actuators, an MJCF with no contact stiffness of its own):
    robust=True builds on the coupled compliance and its step runs."""
    from tests.hand_cases import require_hands_extra

    require_hands_extra()
    from drake_grasp.closing import close_hand
    from drake_grasp.scene import make_grasp_scene

    gs = make_grasp_scene("shadow_hand")
    close_hand(gs)
    ctrl = WholeHandGraspController(gs.plant, gs.object_body, scene_graph=gs.scene_graph, couplings=gs.couplings,
                                    grasp_positions=gs.q0, robust=True)
    assert ctrl.robust is not None and ctrl.regulation_mu_safety == pytest.approx(1.5 / 1.05)
    ctx = ctrl.CreateDefaultContext()
    ctrl.get_plant_state_input_port().FixValue(ctx, np.concatenate([gs.q0, np.zeros(gs.plant.num_velocities())]))
    d = ctrl.step(ctx)
    assert d.problem == 6 and d.success and d.x_pred.shape == d.x.shape
    assert (np.abs(d.tau) <= ctrl.tau_max + 1e-9).all()
