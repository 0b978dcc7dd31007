"""Contact discovery and grasp_from_plant: the paper hand against the analytic example, a second hand."""

import numpy as np
import pytest
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable

from drake_grasp.contacts import DeclaredContact, find_contacts, grasp_from_plant
from drake_grasp.example import paper_example, paper_geometry
from drake_grasp.scene import make_grasp_scene
from tests.plant_cases import TINY_URDF, TRANSMISSION, actuated_position_indices, moved_context


def test_no_hand_hand_contact_at_nominal(any_hand):
    scene, context, _ = any_hand
    plant, pc = scene.plant, scene.plant_context(context)
    query = plant.get_geometry_query_input_port().Eval(pc)
    object_ids = set(plant.GetCollisionGeometriesForBody(scene.object_body))
    pairs = query.ComputeSignedDistancePairwiseClosestPoints(max_distance=2e-3)
    hand_hand = [p for p in pairs if p.id_A not in object_ids and p.id_B not in object_ids]
    assert hand_hand == []


def _in_example_frames(grasp, ref):
    """Plant G, H with columns rotated into the example's contact frames (a rotation about n)."""
    order = [grasp.contact_names.index(name) for name in ref.contact_names]
    geo = paper_geometry(0.05)
    G, H = np.zeros_like(ref.G), np.zeros_like(ref.H)
    for k, i in enumerate(order):
        c = grasp.contacts[i]
        Q = geo.R_WC[k].T @ c.R_WC  # x_ours = Q x_plant
        np.testing.assert_allclose(Q[:, 2], [0.0, 0.0, 1.0], atol=1e-12)  # same normal
        G[:, 3 * k : 3 * k + 3] = grasp.G[:, 3 * i : 3 * i + 3] @ Q.T
        H[:, 3 * k : 3 * k + 3] = grasp.H[:, 3 * i : 3 * i + 3] @ Q.T
    return G, H


def test_paper_hand_G_H_equal_the_analytic_example(paper):
    _, _, grasp = paper
    ref, _ = paper_example()
    assert sorted(grasp.contact_names) == sorted(ref.contact_names)
    geo = paper_geometry(0.05)
    for k, name in enumerate(ref.contact_names):
        c = grasp.contacts[grasp.contact_names.index(name)]
        np.testing.assert_allclose(c.n_W, geo.R_WC[k][:, 2], atol=1e-12)
        np.testing.assert_allclose(c.p_WC, geo.p_WC[k], atol=1e-12)
    G, H = _in_example_frames(grasp, ref)
    np.testing.assert_allclose(G, ref.G, atol=1e-9)
    np.testing.assert_allclose(H, ref.H, atol=1e-9)
    np.testing.assert_allclose(grasp.tau_max, 2.0)
    np.testing.assert_allclose(grasp.tau_min, -2.0)
    np.testing.assert_allclose(grasp.mu, 1.0)


def test_paper_hand_contacts_are_ordered_palm_first(paper):
    scene, _, grasp = paper
    assert grasp.contact_names == paper_geometry().contact_names  # palm, finger1_link1, ...
    indices = [c.body_index for c in grasp.contacts]
    assert indices[1:] == sorted(indices[1:])
    assert scene.plant.GetBodyByName("palm").index() in [
        b.index() for b in scene.plant.GetBodiesWeldedTo(scene.plant.world_body())
    ]


def test_contacts_are_frozen_through(paper):
    """A Contact's arrays were writable: a Context's contact set is shared by its clones (a framework
    user's find), so writing one would have changed every clone."""
    import copy

    _, _, grasp = paper
    c = grasp.contacts[1]
    for name in ("p_WC", "n_W", "R_WC", "p_BC", "n_B", "p_OC", "R_OC"):
        with pytest.raises(ValueError):
            getattr(c, name)[0] = 1.0
    assert copy.deepcopy(c) == c and copy.copy(c) == c


def test_paper_hand_subspace_dimensions(paper):
    from drake_grasp.subspaces import decompose

    sub = decompose(paper[2])
    assert (sub.V_AO.shape[1], sub.V_PO.shape[1], sub.V_AI.shape[1], sub.V_PI.shape[1]) == (5, 1, 8, 13)


def test_palm_columns_zero_and_link1_has_no_joint2(paper):
    scene, _, grasp = paper
    H = grasp.H
    np.testing.assert_array_equal(H[:, 0:3], 0.0)
    for i in range(4):
        c1 = grasp.contact_names.index(f"finger{i + 1}_link1")
        c2 = grasp.contact_names.index(f"finger{i + 1}_link2")
        assert np.all(H[2 * i + 1, 3 * c1 : 3 * c1 + 3] == 0.0)  # joint 2 does not move link 1
        assert np.linalg.norm(H[2 * i, 3 * c1 : 3 * c1 + 3]) > 1e-3
        assert np.linalg.norm(H[2 * i + 1, 3 * c2 : 3 * c2 + 3]) > 1e-3
        other = [r for r in range(8) if r // 2 != i]
        assert np.all(H[other][:, 3 * c1 : 3 * c1 + 3] == 0.0)  # other fingers' joints


def test_H_equals_finite_difference_of_contact_points(any_hand):
    """Row j of H, block i: R_WC_i^T d p_WC_i / d q_j of the hand-fixed contact point."""
    scene, _, grasp = any_hand
    plant = scene.plant
    pc = plant.CreateDefaultContext()
    h = 1e-6
    for row, iq in enumerate(actuated_position_indices(plant)):
        dp = []
        for sign in (1.0, -1.0):
            q = scene.q0.copy()
            q[iq] += sign * h
            plant.SetPositions(pc, q)
            dp.append(
                np.array(
                    [
                        plant.CalcPointsPositions(
                            pc,
                            plant.get_body(BodyIndex(c.body_index)).body_frame(),
                            c.p_BC,
                            plant.world_frame(),
                        ).ravel()
                        for c in grasp.contacts
                    ]
                )
            )
        dp_dq = (dp[0] - dp[1]) / (2 * h)  # (n, 3)
        expected = np.concatenate([c.R_WC.T @ d for c, d in zip(grasp.contacts, dp_dq, strict=True)])
        np.testing.assert_allclose(grasp.H[row], expected, atol=1e-8)


def test_G_transpose_maps_object_twist_to_contact_point_velocities(any_hand):
    scene, context, grasp = any_hand
    plant, pc = scene.plant, scene.plant_context(context)
    body = scene.object_body
    start = body.floating_velocities_start_in_v()  # free body: v = [w_WO; v_WO], both in W
    for i, c in enumerate(grasp.contacts):
        J = plant.CalcJacobianTranslationalVelocity(
            pc, JacobianWrtVariable.kV, body.body_frame(), c.p_OC, plant.world_frame(), plant.world_frame()
        )[:, start : start + 6]
        np.testing.assert_allclose(grasp.G[:, 3 * i : 3 * i + 3].T, c.R_WC.T @ J, atol=1e-12)


@pytest.mark.parametrize(
    "dp_W",
    [(0.0, 0.0, 0.0), (0.0, 0.0, 1e-6), (0.0, 0.0, -1e-4), (1e-6, 0.0, 0.0), (-1e-4, 5e-5, 1e-6)],
    ids=["tangent", "up_1um", "down_0.1mm", "x_1um", "mixed_0.1mm"],
)
def test_contacts_found_with_gap_and_penetration(any_hand, dp_W):
    """Every nominal contact is found after a small object translation, with distance ≈ -dp·n_in."""
    scene, _, nominal = any_hand
    context = moved_context(scene, dp_W)
    contacts = find_contacts(scene.plant, context, scene.object_body, distance_tol=1e-3)
    assert [c.name for c in contacts] == list(nominal.contact_names)
    expected = np.array([np.dot(dp_W, c.n_W) for c in nominal.contacts])
    # exact for flat faces; a sideways shift of the cylinder adds |dp_t|^2 / (2 (R + r_pad)) <= 1.4e-7
    np.testing.assert_allclose([c.distance for c in contacts], expected, atol=2e-7)
    if np.linalg.norm(dp_W) <= 1e-6:
        np.testing.assert_allclose([c.distance for c in contacts], expected, atol=1e-10)


def test_contact_counts_and_nowhere_else(paper, three):
    for (scene, context, grasp), n in ((paper, 9), (three, 10)):
        assert grasp.num_contacts == n
        # With a tolerance large enough for hand-hand pairs, still only hand-object pairs count.
        plant = scene.plant
        object_ids = set(plant.GetCollisionGeometriesForBody(scene.object_body))
        wide = find_contacts(plant, context, scene.object_body, distance_tol=0.02)
        assert all(c.object_geometry in object_ids and c.hand_geometry not in object_ids for c in wide)
        np.testing.assert_allclose([c.distance for c in grasp.contacts], 0.0, atol=1e-12)
    # Lifting the sphere 2 mm opens the palm and link-1 gaps beyond 1 mm; link 2 penetrates.
    scene = paper[0]
    lifted = find_contacts(scene.plant, moved_context(scene, (0, 0, 2e-3)), scene.object_body)
    assert [c.name for c in lifted] == [f"finger{i}_link2" for i in (1, 2, 3, 4)]
    query = scene.plant.get_geometry_query_input_port().Eval(scene.plant_context(paper[1]))
    assert (
        len(query.ComputeSignedDistancePairwiseClosestPoints(max_distance=0.02)) > 9
    )  # hand-hand pairs exist


def test_three_finger_hand_is_a_valid_whole_hand_grasp(three):
    scene, context, grasp = three
    from drake_grasp.subspaces import decompose

    assert grasp.G.shape == (6, 30) and grasp.H.shape == (9, 30)
    assert np.linalg.matrix_rank(grasp.G) == 6
    assert grasp.contact_names[0] == "palm"
    np.testing.assert_allclose(grasp.contacts[0].n_W, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(grasp.H[:, :3], 0.0)
    for f in range(3):
        for k in range(3):  # link k+1 depends on joints 1..k+1 of its own finger only
            c = grasp.contact_names.index(f"finger{f + 1}_link{k + 1}")
            block = grasp.H[:, 3 * c : 3 * c + 3]
            nonzero = {r for r in range(9) if np.linalg.norm(block[r]) > 1e-12}
            assert nonzero == set(range(3 * f, 3 * f + k + 1))
            np.testing.assert_allclose(grasp.contacts[c].n_W[2], 0.0, atol=1e-12)  # on the side
    sub = decompose(grasp)
    assert sub.dims == {"AO": 5, "PO": 1, "AI": 9, "PI": 15}
    assert scene.mass == pytest.approx(0.3)
    joint = scene.plant.GetJointByName("finger2_joint1")
    assert scene.q0[joint.position_start()] == pytest.approx(0.25)


def test_declared_contacts_reproduce_discovery(any_hand):
    scene, context, grasp = any_hand
    declared = [DeclaredContact(c.body_name, c.p_BC, c.n_B, name=c.name) for c in grasp.contacts]
    plant_context = scene.plant.CreateDefaultContext()  # no scene graph needed with contacts=
    again = grasp_from_plant(scene.plant, plant_context, scene.object_body, contacts=declared)
    np.testing.assert_allclose(again.G, grasp.G, atol=1e-12)
    np.testing.assert_allclose(again.H, grasp.H, atol=1e-12)
    assert again.contact_names == grasp.contact_names
    np.testing.assert_allclose(again.mu, grasp.mu)  # from the body's geometry properties


def test_user_model_and_friction_combination(tmp_path):
    path = tmp_path / "tiny.urdf"
    path.write_text(TINY_URDF.format(transmission=TRANSMISSION))
    scene = make_grasp_scene(path, object_body="ball")
    grasp = scene.grasp()
    assert grasp.contact_names == ("pusher",) and grasp.H.shape == (1, 3)
    np.testing.assert_allclose(grasp.mu, 2 * 0.5 * 1.0 / 1.5)  # Drake's combination rule
    np.testing.assert_allclose(grasp.tau_max, 3.0)
    np.testing.assert_allclose(grasp.contacts[0].n_W, [0, 0, 1], atol=1e-12)


def test_reevaluated_contacts_keep_their_geometry_pair(paper):
    """grasp_from_plant(contacts=<found Contacts>) keeps each contact's geometry pair, so a grasp a
    controller re-evaluates still names the geometries (the compliance model reads their properties)."""
    scene, context, grasp = paper
    again = grasp_from_plant(scene.plant, context, scene.object_body, contacts=grasp.contacts)
    assert [(c.hand_geometry, c.object_geometry) for c in again.contacts] == \
        [(c.hand_geometry, c.object_geometry) for c in grasp.contacts]
    assert all(c.hand_geometry is not None for c in again.contacts)


def test_a_hand_body_is_no_object(paper):
    """grasp_from_plant(object_body=palm) returned a 4-contact 'grasp' of hand-on-hand contacts."""
    from drake_grasp.errors import ModelError

    scene, context, _ = paper
    for name in ("palm", "finger2_link2"):
        with pytest.raises(ModelError, match=rf"object_body '{name}' is part of the hand: actuated joint"):
            find_contacts(scene.plant, context, scene.plant.GetBodyByName(name))


def test_an_object_welded_to_the_world_is_still_an_object():
    """The hand-body check grouped a world-welded object with the fixed palm (a reviewer's find)."""
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
    from pydrake.systems.framework import DiagramBuilder

    from drake_grasp.scene import configure_parser

    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(time_step=1e-3), builder)
    parser = configure_parser(Parser(plant))
    parser.AddModels(url="package://drake_grasp_models/paper_hand.urdf")
    parser.AddModels(url="package://drake_grasp_models/sphere_object.sdf")
    sphere = plant.GetBodyByName("sphere")
    scene = make_grasp_scene("paper_hand")
    X_WO = scene.plant.EvalBodyPoseInWorld(scene.plant.GetMyContextFromRoot(scene.create_context()), scene.object_body)
    plant.WeldFrames(plant.world_frame(), sphere.body_frame(), X_WO)
    plant.Finalize()
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    plant.SetPositions(plant_context, scene.q0[: plant.num_positions()])
    assert len(find_contacts(plant, plant_context, sphere)) == 9


def test_unnamed_declared_contacts_on_one_body_get_distinct_names():
    """Two unnamed pads on the palm (the README's DeclaredContact(body, p_BC, n_B)) both took the body's name, which
    GraspModel now refuses (a reviewer's find): they are named as discovery names them; names given twice are an
    error naming them."""
    import drake_grasp as dg
    from drake_grasp.errors import ModelError

    scene = dg.make_grasp_scene("paper_hand")
    context = scene.plant_context(scene.create_context())
    pads = [dg.DeclaredContact("palm", (0.0, 0.01, 0.0), (0, 0, 1)),
            dg.DeclaredContact("palm", (0.0, -0.01, 0.0), (0, 0, 1)),
            dg.DeclaredContact("finger1_link2", (0, 0, 0), (1, 0, 0))]
    grasp = dg.grasp_from_plant(scene.plant, context, scene.object_body, contacts=pads)
    assert grasp.contact_names == ("palm[1]", "palm[2]", "finger1_link2")
    twice = [dg.DeclaredContact("palm", (0, 0, 0), (0, 0, 1), name="pad"),
             dg.DeclaredContact("palm", (0, 0.01, 0), (0, 0, 1), name="pad")]
    with pytest.raises(ModelError, match=r"the names \['pad'\] are given to more than one contact"):
        dg.grasp_from_plant(scene.plant, context, scene.object_body, contacts=twice)
