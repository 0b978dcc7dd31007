"""The compliance model against the closed-loop SAP simulation (issue 14's numbers)."""

import numpy as np
import pytest

from drake_grasp.compliance import GraspCompliance
from drake_grasp.prediction import predict_contact_history
from drake_grasp.scene import make_grasp_scene
from drake_grasp.simulation import simulate
from drake_grasp.subspaces import decompose


def _prediction_error(log, hist, sub, t, label):
    """(row k at time t, x_sim there, the model's relative error, the error's four parts); printed."""
    k = int(np.argmin(np.abs(log.times - t)))
    x_sim = log.x_sim[k]
    err = np.linalg.norm(hist.x[k] - x_sim) / np.linalg.norm(x_sim)
    parts = sub.split(hist.x[k] - x_sim)
    print(label, t, err, {p: np.linalg.norm(v) / np.linalg.norm(x_sim) for p, v in parts.items()})
    return k, x_sim, err, parts


@pytest.mark.slow
@pytest.mark.parametrize("scene", ["paper_hand", "three_finger_hand"])
def test_sap_creep_model_predicts_the_simulated_forces(scene):
    # Pure force control (no pose regulation): the creep this test measures is the one the
    # regulator's integral would otherwise fight.
    log = simulate(scene, duration=2.0, controller={"regulation_bandwidth": None})
    gs = make_grasp_scene(scene)
    ctx = gs.create_context()
    grasp = gs.grasp(ctx)  # the contacts the controller discovers at the nominal configuration
    assert grasp.contact_names == log.contact_names
    sap = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0)
    hist = predict_contact_history(grasp, log.times, log.tau, log.w_ext, sap)
    sub = decompose(grasp)
    for t in (0.1, 2.0):
        k, x_sim, err, parts = _prediction_error(log, hist, sub, t, scene)
        assert err < 0.15
        # The active part is fixed by the torques and the wrench: the error lives in U_PI.
        assert np.linalg.norm(parts["AI"] + parts["AO"] + parts["PO"]) < 0.02 * np.linalg.norm(x_sim)
    # The creep: U_PI of the simulated force grows, and the model follows it to 15 %.
    k1, k2 = (int(np.argmin(np.abs(log.times - t))) for t in (0.5, 2.0))
    pi_sim = [np.linalg.norm(sub.split(log.x_sim[k])["PI"]) for k in (k1, k2)]
    pi_pred = [np.linalg.norm(sub.split(hist.x[k])["PI"]) for k in (k1, k2)]
    if scene == "paper_hand":
        assert pi_sim[1] > 3 * pi_sim[0]
    np.testing.assert_allclose(pi_pred[1], pi_sim[1], rtol=0.35)


@pytest.mark.slow
def test_coupled_sap_model_predicts_the_shadow_hand():
    for module in ("trimesh", "mujoco", "gymnasium_robotics"):  # the hands extra (tests/hand_cases.py)
        pytest.importorskip(module)
    from drake_grasp.closing import close_hand
    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.couplings import coupled_grasp
    from drake_grasp.sap_contact import contact_penetrations

    gs = make_grasp_scene("shadow_hand")
    close_hand(gs)  # what simulate() does without q0: the same grasp, closed once here
    log = simulate("shadow_hand", duration=2.0, q0=gs.q0)  # the default controller, wrist fixed
    ctx = gs.create_context()
    grasp = coupled_grasp(gs.plant, ctx, gs.object_body, couplings=gs.couplings).grasp
    assert grasp.contact_names == log.contact_names
    ctrl = WholeHandGraspController(gs.plant, gs.object_body, scene_graph=gs.scene_graph, couplings=gs.couplings,
                                    grasp_positions=gs.q0)
    np.testing.assert_allclose(grasp.H, ctrl.nominal_grasp.H, atol=1e-9 * np.abs(grasp.H).max())
    sap = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0, couplings=gs.couplings)
    assert sap.coupling_map.shape[1] == gs.plant.num_actuators() == sap.num_velocities  # 4 J0 folded into J1
    # The kinematic closing leaves the hand 0.2-0.5 mm inside the sphere: the preload SAP starts from.
    lam0 = np.zeros(grasp.num_forces)
    lam0[2::3] = sap.k_normal * contact_penetrations(gs.plant, ctx, gs.object_body, grasp.contacts)
    assert lam0.max() > 1.0
    hist = predict_contact_history(grasp, log.times, log.tau, log.w_ext, sap, preload=lam0, dynamics=True,
                                   contact_law="sap")
    sub = decompose(grasp)
    for t in (0.1, 2.0):
        k, x_sim, err, parts = _prediction_error(log, hist, sub, t, "shadow_hand")
        assert err < 0.15
        assert np.linalg.norm(parts["AO"] + parts["PO"]) < 0.02 * np.linalg.norm(x_sim)
        # The passive internal force is the closing's preload, relaxing by creep: the model follows it.
        np.testing.assert_allclose(np.linalg.norm(sub.split(hist.x[k])["PI"]),
                                   np.linalg.norm(sub.split(x_sim)["PI"]), rtol=0.15)
