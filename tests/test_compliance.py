"""The quasistatic compliance model: NOTES §7's identities, signs, the active set, SAP's parameters."""

import numpy as np
import pytest

from drake_grasp.analysis import optimize_forces
from drake_grasp.compliance import GraspCompliance
from drake_grasp.contacts import DeclaredContact, grasp_from_plant
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.example import paper_example
from drake_grasp.prediction import predict_contact_forces, predict_contact_history, prediction_map
from drake_grasp.scene import make_grasp_scene
from drake_grasp.subspaces import decompose
from tests.grasp_cases import fingertip_grasp, random_whole_hand, two_contact_grasp


@pytest.fixture(scope="module")
def paper6():
    grasp, w = paper_example(mu=1.0)
    sol = optimize_forces(grasp, w, problem=6, mu_safety=1.5, min_normal_force=0.5)
    assert sol.success
    return grasp, w, sol.x


def _linear(grasp, u, w, comp, **kw):
    return predict_contact_forces(grasp, u, w, comp, unilateral=False, friction=False, **kw)


@pytest.mark.parametrize("k", [1e2, 1e5, 3e7])
@pytest.mark.parametrize("case", ["paper", "whole_hand", "fingertip"])
def test_isotropic_prediction_is_the_pseudoinverse(case, k, paper6):
    rng = np.random.default_rng(3)
    if case == "paper":
        grasp, w, _ = paper6
    elif case == "whole_hand":
        grasp, w = random_whole_hand(1), rng.normal(size=6)
    else:
        grasp, w = fingertip_grasp(), rng.normal(size=6)
    # A torque consistent with some equilibrium force (H of a force with G x = -w).
    x_any = -np.linalg.pinv(grasp.G) @ w + decompose(grasp).V_G @ rng.normal(size=decompose(grasp).V_G.shape[1])
    tau = grasp.H @ x_any
    comp = GraspCompliance.from_grasp(grasp, k_normal=k)
    pred = _linear(grasp, tau, w, comp)
    ref = np.linalg.pinv(np.vstack([grasp.G, grasp.H])) @ np.concatenate([-w, tau])
    scale = max(1.0, np.abs(ref).max())
    np.testing.assert_allclose(pred.x, ref, atol=1e-8 * scale)
    assert np.linalg.norm(pred.parts["PI"]) <= 1e-8 * scale
    assert max(pred.residual) <= 1e-9 * scale


def test_isotropic_prediction_of_problem6_torques_is_problem6(paper6):
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5)
    pred = predict_contact_forces(grasp, grasp.H @ x6, w, comp)
    assert pred.converged and not pred.released.any() and not pred.sliding.any()
    np.testing.assert_allclose(pred.x, x6, atol=1e-9)


@pytest.mark.parametrize("ratio", [0.01, 0.3, 2.0])
def test_anisotropy_gives_passive_internal_force(paper6, ratio):
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=ratio)
    pred = _linear(grasp, grasp.H @ x6, w, comp)
    assert np.linalg.norm(pred.parts["PI"]) > 0.1  # [N]; x6 has none
    # Only U_PI changes: the active part and the object force are fixed by tau and w.
    for part in ("AO", "PO", "AI"):
        np.testing.assert_allclose(pred.parts[part], decompose(grasp).split(x6)[part], atol=1e-9)
    assert max(pred.residual) < 1e-9
    np.testing.assert_allclose(grasp.G @ pred.x + w, 0.0, atol=1e-9)
    np.testing.assert_allclose(grasp.H @ pred.x, grasp.H @ x6, atol=1e-9)


def test_joint_stiffness_moves_the_active_internal_part_and_holds_equilibrium(paper6):
    """With one isotropic k, joint stiffness takes torque from the contacts (Kq dq): the active internal part
    moves, and no passive internal force appears (the solution stays in Im G^T + Im H^T)."""
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, joint_stiffness=5.0)
    assert comp.is_uniform
    pred = _linear(grasp, grasp.H @ x6, w, comp)
    np.testing.assert_allclose(grasp.G @ pred.x + w, 0.0, atol=1e-9)
    np.testing.assert_allclose(grasp.H @ pred.x + 5.0 * pred.delta_q, grasp.H @ x6, atol=1e-9)
    assert np.linalg.norm(pred.delta_q) > 0
    sub = decompose(grasp)
    parts = sub.split(pred.x - x6)
    assert np.linalg.norm(parts["AI"]) > 1e-2 and np.linalg.norm(parts["PI"]) < 1e-9


def test_contacts_of_different_stiffness_make_passive_internal_force(paper6):
    """Each contact isotropic but the palm twice as stiff: not Kc = k I, and the identity x_pred = x fails."""
    grasp, w, x6 = paper6
    k = np.full(grasp.num_contacts, 1e5)
    k[0] = 2e5
    comp = GraspCompliance.from_grasp(grasp, k_normal=k)
    assert comp.is_isotropic and not comp.is_uniform
    pred = _linear(grasp, grasp.H @ x6, w, comp)
    assert np.linalg.norm(decompose(grasp).split(pred.x)["PI"]) > 0.1


def test_signs_weight_pushes_on_the_palm_and_the_object_sinks():
    grasp, w = paper_example(mu=1.0)
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4)
    pred = _linear(grasp, np.zeros(8), w, comp)  # bilateral, zero torque
    assert pred.x[2] > 1.0  # the palm pushes up (normal into the object > 0)
    np.testing.assert_allclose(grasp.G @ pred.x + w, 0.0, atol=1e-9)
    assert pred.delta_u[5] < 0 and pred.delta_u[5] == pytest.approx(-pred.x[2] / 1e4, rel=1e-9)  # sinks f/k
    # Fingers squeezing with Problem 6's torques: every contact pushes.
    sol = optimize_forces(grasp, w, problem=6, mu_safety=1.5, min_normal_force=0.5)
    pred = predict_contact_forces(grasp, grasp.H @ sol.x, w, comp)
    assert pred.converged and np.all(pred.x[2::3] > 0.4)


def test_active_set_reports_a_cycle_instead_of_looping(paper6):
    grasp, w, _ = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4)
    pred = predict_contact_forces(grasp, np.zeros(8), w, comp, max_iterations=50)  # torque-free fingers
    assert not pred.converged and pred.iterations < 50  # stopped at the repeated set, and says so


def test_signs_squeeze_pushes_and_pull_releases():
    grasp = two_contact_grasp(alpha=0.0, mu=0.5)
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4)
    # H = I: the actuation is each fingertip's force in its contact frame; a squeeze along n.
    squeeze = np.array([0.0, 0.0, 2.0, 0.0, 0.0, 2.0])
    pred = predict_contact_forces(grasp, squeeze, np.zeros(6), comp)
    np.testing.assert_allclose(pred.x, squeeze, atol=1e-9)
    assert not pred.released.any()
    # Pulling one finger while the other pushes: the puller is released.
    pred = predict_contact_forces(grasp, [0.0, 0.0, -1.0, 0.0, 0.0, 1.0], np.zeros(6), comp)
    assert pred.released[0] and pred.x[2] == 0.0


@pytest.mark.parametrize("mu", [0.9, 0.6, 0.4])
def test_sliding_contacts_saturate_at_the_cone(mu):
    grasp, w = paper_example(mu=1.0)
    sol = optimize_forces(grasp, w, problem=6)  # design mu = 1: link-2 contacts on the cone edge
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4)
    pred = predict_contact_forces(grasp, grasp.H @ sol.x, w, comp, mu=mu)
    assert pred.converged and pred.iterations <= 10
    assert pred.sliding.any()
    np.testing.assert_allclose(pred.cone_ratio[pred.sliding], mu, rtol=1e-9)
    assert np.all(pred.cone_ratio <= mu * (1 + 1e-9))
    assert max(pred.residual) < 1e-9


def test_prediction_map_is_the_linear_prediction(paper6):
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.2, joint_stiffness=1.0)
    L_u, L_w, l0 = prediction_map(grasp, comp, preload=np.full(27, 0.1))
    for u in (grasp.H @ x6, np.linspace(-0.3, 0.3, 8)):
        pred = _linear(grasp, u, w, comp, preload=np.full(27, 0.1))
        np.testing.assert_allclose(L_u @ u + L_w @ w + l0, pred.x, atol=1e-9)


def test_history_with_springs_only_is_the_static_prediction(paper6):
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.3)
    hist = predict_contact_history(grasp, [0.0, 0.5, 1.0], grasp.H @ x6, w, comp)
    static = predict_contact_forces(grasp, grasp.H @ x6, w, comp)
    np.testing.assert_allclose(hist.x[-1], static.x, atol=1e-9)


def test_history_says_where_the_active_set_law_did_not_settle(paper6):
    """Its tests cycled under a researcher's 16 N push (normals of -261 N, unflagged); a step whose contact
    states still change after max_iterations solves is flagged and warned about; SAP's law always settles."""
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.0, c_normal=1e3, c_tangential=3e4)
    t = np.linspace(0.0, 0.1, 51)
    with pytest.warns(UserWarning, match=r"active-set law did not settle at \d+ of 51 steps"):
        short = predict_contact_history(grasp, t, 1.5 * grasp.H @ x6, w, comp, max_iterations=1)
    assert not short.settled.all() and short.settled[0]
    assert predict_contact_history(grasp, t, 1.5 * grasp.H @ x6, w, comp).settled.all()
    assert predict_contact_history(grasp, t, 1.5 * grasp.H @ x6, w, comp, contact_law="sap").settled.all()


def test_history_creep_relaxes_towards_the_soft_tangential_limit(paper6):
    grasp, w, x6 = paper6
    # A tangential damper beside a stiff tangential spring would never creep; with only
    # the damper (SAP), the force starts at the isotropic value and the U_PI part grows.
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.0, c_normal=1e3,
                                      c_tangential=1e5)
    times = np.linspace(0.0, 5.0, 501)
    hist = predict_contact_history(grasp, times, grasp.H @ x6, w, comp)
    sub = decompose(grasp)
    pi = np.array([np.linalg.norm(sub.split(x)["PI"]) for x in hist.x[1:]])
    assert pi[-1] > 4 * pi[0] and np.all(np.diff(pi[20:]) > 0)  # after the normal dampers' ~10 ms
    assert np.all(hist.slip_velocity[-1] < hist.slip_velocity[2] + 1e-12)
    np.testing.assert_allclose(grasp.G @ hist.x[-1] + w, 0.0, atol=1e-8)


def test_bad_inputs_name_the_argument(paper6):
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5)
    with pytest.raises(GraspInputError, match="actuation must be a finite \\(8,\\)"):
        predict_contact_forces(grasp, np.zeros(7), w, comp)
    with pytest.raises(GraspInputError, match="w_ext must have shape"):
        predict_contact_forces(grasp, np.zeros(8), np.zeros(5), comp)
    with pytest.raises(GraspInputError, match="k_normal must be finite and > 0"):
        GraspCompliance.from_grasp(grasp, k_normal=-1.0)
    with pytest.raises(GraspInputError, match="k_tangential or tangential_ratio, not both"):
        GraspCompliance.from_grasp(grasp, k_normal=1.0, k_tangential=1.0, tangential_ratio=1.0)
    with pytest.raises(GraspInputError, match="joint_stiffness must be"):
        GraspCompliance.from_grasp(grasp, k_normal=1.0, joint_stiffness=np.ones((3, 3)))
    U = np.tile(grasp.H @ x6, (5, 1))
    U[3, 0] = np.nan  # a later row (only the first was checked: NaN forces from row 3 on)
    with pytest.raises(GraspInputError, match=r"actuation has non-finite entries at row\(s\) \[3\]"):
        predict_contact_history(grasp, np.linspace(0.0, 0.4, 5), U, w, comp)


# ------------------------------------------------------------------------------------------
# From a plant


@pytest.fixture(scope="module")
def paper_scene():
    gs = make_grasp_scene("paper_hand")
    ctx = gs.create_context()
    return gs, ctx, gs.grasp(ctx)


def test_from_plant_reads_sap_parameters(paper_scene):
    gs, ctx, grasp = paper_scene
    comp = GraspCompliance.from_plant(gs.plant, ctx, grasp, tangential_ratio=0.0)
    # 2e5 N/m on both geometries in series; relaxation times 5 ms each, summed.
    np.testing.assert_allclose(comp.k_normal, 1e5)
    np.testing.assert_allclose(comp.c_normal, 0.01 * 1e5)
    assert comp.info["sap"] and not any(comp.info["near_rigid"])
    np.testing.assert_allclose(comp.c_tangential, 1.0 / (1e-3 * np.array(comp.info["delassus"]) * 1e-3))
    np.testing.assert_allclose(comp.k_tangential, 0.0)
    assert comp.J.shape == (27, 8) and np.allclose((comp.J @ comp.B).T, grasp.H)
    assert comp.info["joint_stiffness"] == "torque control (0)" and not comp.Kq.any()
    # The controller's gravity compensation u_g = -B^T tau_g cancels tau_g in the hand balance.
    plant_ctx = gs.plant.GetMyContextFromRoot(ctx)
    u_g = -gs.plant.MakeActuationMatrix().T @ gs.plant.CalcGravityGeneralizedForces(plant_ctx)
    np.testing.assert_allclose(comp.B @ u_g + comp.tau_gravity, 0.0, atol=1e-12)


def test_from_plant_gravity_compensated_problem6_is_problem6(paper_scene):
    gs, ctx, grasp = paper_scene
    comp = GraspCompliance.from_plant(gs.plant, ctx, grasp)  # isotropic elastic contact
    w = np.array([0, 0, 0, 0, 0, -0.5 * 9.81])
    sol = optimize_forces(grasp, w, problem=6, mu_safety=1.5, min_normal_force=0.5)
    u = grasp.H @ sol.x - comp.B.T @ comp.tau_gravity
    pred = predict_contact_forces(grasp, u, w, comp)
    np.testing.assert_allclose(pred.x, sol.x, atol=1e-8)


def test_from_plant_declared_contacts_need_explicit_stiffness(paper_scene):
    gs, ctx, _ = paper_scene
    declared = [DeclaredContact("palm", [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
                DeclaredContact("finger1_link2", [0.0, 0.0, 0.0], [1.0, 0.0, 0.0])]
    grasp = grasp_from_plant(gs.plant, ctx, gs.object_body, contacts=declared)
    with pytest.raises(ModelError, match="declared contacts .*pass k_normal="):
        GraspCompliance.from_plant(gs.plant, ctx, grasp)
    comp = GraspCompliance.from_plant(gs.plant, ctx, grasp, k_normal=5e4, tangential_ratio=0.5,
                                      object_body="sphere")
    np.testing.assert_allclose(comp.k_tangential, 2.5e4)
    assert np.all(comp.c_tangential > 0)


def test_from_plant_pd_actuators_give_joint_stiffness():
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.multibody.tree import PdControllerGains
    from pydrake.systems.framework import DiagramBuilder

    from drake_grasp.scene import configure_parser

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3, discrete_contact_approximation="sap"), builder)
    parser = configure_parser(Parser(plant))
    parser.AddModels(url="package://drake_grasp_models/paper_hand.urdf")
    parser.AddModels(url="package://drake_grasp_models/sphere_object.sdf")
    for k, i in enumerate(plant.GetJointActuatorIndices()):
        plant.get_joint_actuator(i).set_controller_gains(PdControllerGains(p=1.0 + k, d=0.1))
    plant.Finalize()
    ctx = builder.Build().CreateDefaultContext()
    grasp = grasp_from_plant(plant, ctx, plant.GetBodyByName("sphere"))
    comp = GraspCompliance.from_plant(plant, ctx, grasp)
    assert comp.info["joint_stiffness"] == "PD gains"
    np.testing.assert_allclose(comp.Kq, np.diag(1.0 + np.arange(8)))  # actuator k on joint k (velocity order)
    np.testing.assert_allclose(GraspCompliance.from_plant(plant, ctx, grasp, joint_stiffness=0.0).Kq, 0.0)


# ------------------------------------------------------------------------------------------
# Couplings (q_j0 = r q_j1, e.g. the Shadow hand's J0-J1 tendons) and SAP's contact law

# On the paper hand: each finger's joint 2 follows its joint 1 (both keep their actuators, which
# then share the coupled coordinate's generalized force: the min-norm split of actuation_map).
PAPER_COUPLINGS = tuple((f"finger{i}_joint2", f"finger{i}_joint1", 0.8) for i in range(1, 5))


@pytest.fixture(scope="module")
def coupled_paper(paper_scene):
    from drake_grasp.couplings import coupled_grasp

    gs, ctx, grasp = paper_scene
    cg = coupled_grasp(gs.plant, ctx, gs.object_body, couplings=PAPER_COUPLINGS, contacts=list(grasp.contacts))
    comp = GraspCompliance.from_plant(gs.plant, ctx, cg.grasp, couplings=PAPER_COUPLINGS)
    return gs, ctx, cg.grasp, comp


def test_no_couplings_reproduces_the_uncoupled_model_exactly(paper_scene):
    gs, ctx, grasp = paper_scene
    for kw in (dict(), dict(tangential_ratio=0.0), dict(joint_stiffness=2.0, tangential_ratio=0.5)):
        a = GraspCompliance.from_plant(gs.plant, ctx, grasp, **kw)
        b = GraspCompliance.from_plant(gs.plant, ctx, grasp, couplings=(), **kw)
        for key in ("k_normal", "k_tangential", "Kq", "J", "G", "H", "B", "tau_gravity", "c_normal", "c_tangential"):
            assert np.array_equal(getattr(a, key), getattr(b, key)), key
        assert a.velocity_names == b.velocity_names and b.coupling_map is None
    w = np.array([0, 0, 0, 0, 0, -0.5 * 9.81])
    u = np.linspace(0.05, 0.2, 8)
    pa = predict_contact_forces(grasp, u, w, a)
    pb = predict_contact_forces(grasp, u, w, b)
    assert np.array_equal(pa.x, pb.x) and np.array_equal(pa.delta_q, pb.delta_q)


def test_coupled_compliance_is_the_projected_model(coupled_paper):
    gs, ctx, grasp, comp = coupled_paper
    T = comp.coupling_map
    assert T.shape == (8, 4) and comp.J.shape == (27, 4) and comp.B.shape == (4, 8)
    assert comp.velocity_names == tuple(f"finger{i}_joint1" for i in range(1, 5))
    np.testing.assert_allclose(T[1::2].sum(axis=1), 0.8)  # joint 2 rows: 0.8 × their joint 1
    uncoupled = GraspCompliance.from_plant(gs.plant, ctx, gs.grasp(ctx))
    np.testing.assert_allclose(comp.J, uncoupled.J @ T, atol=1e-15)
    np.testing.assert_allclose(comp.tau_gravity, T.T @ uncoupled.tau_gravity, atol=1e-15)
    np.testing.assert_allclose(comp.inertia[6:, 6:], T.T @ uncoupled.inertia[6:, 6:] @ T, atol=1e-15)
    # The coupled H the controller uses (coupled_grasp): H = B_A^+ (J_c^T)_A.
    np.testing.assert_allclose(np.linalg.pinv(comp.B) @ comp.J.T, grasp.H, atol=1e-9 * np.abs(grasp.H).max())


@pytest.mark.parametrize("ratio", [1.0, 0.3])
def test_coupled_prediction_holds_both_equilibria(coupled_paper, ratio):
    gs, ctx, grasp, comp = coupled_paper
    comp = comp.with_stiffness(k_tangential=ratio * comp.k_normal)
    w = np.array([0, 0, 0, 0, 0, -0.5 * 9.81])
    sub = decompose(grasp)  # one dof per finger: Problem 6 is infeasible, any equilibrium force will do
    x_any = -np.linalg.pinv(grasp.G) @ w + sub.V_G @ np.random.default_rng(5).normal(size=sub.V_G.shape[1])
    u_g = -np.linalg.pinv(comp.B) @ comp.tau_gravity  # the coupled gravity compensation
    u = grasp.H @ x_any + u_g
    pred = _linear(grasp, u, w, comp)
    assert max(pred.residual) < 1e-9
    np.testing.assert_allclose(grasp.G @ pred.x + w, 0.0, atol=1e-9)
    np.testing.assert_allclose(grasp.H @ pred.x, u - u_g, atol=1e-9)  # the coupled H x = applied torques
    if ratio == 1.0:  # isotropic, torque control: pinv([G; H]) [-w; tau] (NOTES §7), U_PI = 0
        ref = np.linalg.pinv(np.vstack([grasp.G, grasp.H])) @ np.concatenate([-w, grasp.H @ x_any])
        np.testing.assert_allclose(pred.x, ref, atol=1e-8)
        assert np.linalg.norm(pred.parts["PI"]) < 1e-8
    else:
        assert np.linalg.norm(pred.parts["PI"]) > 1e-3
    L_u, L_w, l0 = prediction_map(grasp, comp)  # robust.py's map works on the coupled compliance
    np.testing.assert_allclose(L_u @ u + L_w @ w + l0, pred.x, atol=1e-9)


def test_coupled_compliance_errors_name_the_joint_and_the_uncoupled_H(paper_scene):
    gs, ctx, grasp = paper_scene
    with pytest.raises(ModelError, match="'finger9_joint2'"):
        GraspCompliance.from_plant(gs.plant, ctx, grasp, couplings=[("finger9_joint2", "finger1_joint1", 1.0)])
    with pytest.raises(ModelError, match="uncoupled H"):
        GraspCompliance.from_plant(gs.plant, ctx, grasp, couplings=PAPER_COUPLINGS)
    with pytest.raises(ModelError, match="does not match"):  # a coupled H without couplings=
        from drake_grasp.couplings import coupled_grasp

        cg = coupled_grasp(gs.plant, ctx, gs.object_body, couplings=PAPER_COUPLINGS, contacts=list(grasp.contacts))
        GraspCompliance.from_plant(gs.plant, ctx, cg.grasp)


def test_sap_contact_law_with_springs_only_is_the_static_prediction(paper6):
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5, tangential_ratio=0.3)
    hist = predict_contact_history(grasp, [0.0, 0.5, 1.0], grasp.H @ x6, w, comp, contact_law="sap")
    static = predict_contact_forces(grasp, grasp.H @ x6, w, comp)
    assert not static.sliding.any() and not static.released.any()
    np.testing.assert_allclose(hist.x[-1], static.x, atol=1e-8)


@pytest.mark.parametrize("mu", [0.9, 0.5])
def test_sap_contact_law_keeps_every_force_in_its_cone(mu):
    grasp, w = paper_example(mu=1.0)
    sol = optimize_forces(grasp, w, problem=6)  # design mu = 1: on the cone edge
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e4, tangential_ratio=0.0, c_normal=10.0, c_tangential=1e5)
    hist = predict_contact_history(grasp, np.linspace(0.0, 0.2, 201), grasp.H @ sol.x, w, comp, mu=mu,
                                   contact_law="sap")
    f = hist.x.reshape(hist.x.shape[0], -1, 3)
    assert np.all(f[..., 2] >= -1e-12)
    assert np.all(np.linalg.norm(f[..., :2], axis=2) <= mu * f[..., 2] * (1 + 1e-9) + 1e-12)
    assert hist.sliding[1:].any()
    # Quasistatic (no inertia): the object balance holds at every step.
    np.testing.assert_allclose(np.einsum("ij,kj->ki", grasp.G, hist.x[1:]) + w, 0.0, atol=1e-7)


def test_dynamics_needs_the_plant_inertia(paper6, paper_scene):
    grasp, w, x6 = paper6
    comp = GraspCompliance.from_grasp(grasp, k_normal=1e5)
    with pytest.raises(GraspInputError, match="dynamics=True needs"):
        predict_contact_history(grasp, [0.0, 1e-3], grasp.H @ x6, w, comp, dynamics=True)
    with pytest.raises(GraspInputError, match="contact_law must be"):
        predict_contact_history(grasp, [0.0, 1e-3], grasp.H @ x6, w, comp, contact_law="lcp")
    gs, ctx, g = paper_scene
    plant_comp = GraspCompliance.from_plant(gs.plant, ctx, g)
    m = gs.object_body.default_mass()
    np.testing.assert_allclose(plant_comp.inertia[3:6, 3:6], m * np.eye(3), rtol=1e-12)
    assert np.all(np.linalg.eigvalsh(plant_comp.inertia[6:, 6:]) > 0)


@pytest.mark.parametrize("approximation", ["lagged", "tamsi"])
def test_the_model_of_sap_warns_on_other_contact_solvers(approximation):
    """from_plant on a TAMSI or Lagged plant read no SAP parameters and said nothing; the predictions were
    0.73 and 0.42 off the simulated forces (a Drake user's runs; Lagged is MultibodyPlant's own default)."""
    scene = make_grasp_scene("paper_hand", contact_approximation=approximation)
    context = scene.create_context()
    with pytest.warns(UserWarning, match=f"the {approximation.capitalize()} contact approximation, not SAP"):
        compliance = GraspCompliance.from_plant(scene.plant, scene.plant_context(context), scene.grasp(context))
    assert compliance.info["sap"] is False
