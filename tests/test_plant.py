"""G and H from a MultibodyPlant: the paper hand against the analytic example, a second hand,
contact discovery, the per-step kinematic update and the errors a user can trigger."""

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable
from pydrake.systems.framework import DiagramBuilder

from drake_grasp.contacts import DeclaredContact, find_contacts, grasp_from_plant
from drake_grasp.errors import ModelError
from drake_grasp.example import paper_example, paper_geometry
from drake_grasp.kinematics import ContactKinematics
from drake_grasp.scene import BUILTIN_MODELS, configure_parser, make_grasp_scene, models_dir, package_xml_path

KIN_TOL = 1e-9  # kinematic identities (exact up to rounding)


@pytest.fixture(scope="module")
def paper():
    scene = make_grasp_scene("paper_hand")
    context = scene.create_context()
    return scene, context, grasp_from_plant(scene.plant, context, scene.object_body)


@pytest.fixture(scope="module")
def three():
    scene = make_grasp_scene("three_finger_hand")
    context = scene.create_context()
    return scene, context, grasp_from_plant(scene.plant, context, scene.object_body)


@pytest.fixture(params=["paper", "three"])
def any_hand(request):
    return request.getfixturevalue(request.param)


def _moved_context(scene, dp_W=(0.0, 0.0, 0.0), dq_hand=None):
    """A diagram context at q0 with the object translated by dp_W [m] and hand positions offset."""
    context = scene.create_context()
    plant, pc = scene.plant, scene.plant_context(context)
    q = scene.q0.copy()
    if dq_hand is not None:
        for index, dq in dq_hand.items():
            q[index] += dq
    plant.SetPositions(pc, q)
    X_WO = plant.GetFreeBodyPose(pc, scene.object_body)
    X_WO.set_translation(X_WO.translation() + np.asarray(dp_W))
    plant.SetFreeBodyPose(pc, scene.object_body, X_WO)
    return context


def _actuated_position_indices(plant):
    return [plant.get_joint_actuator(i).joint().position_start() for i in plant.GetJointActuatorIndices()]


# ---------------------------------------------------------------------------------- models


def test_models_resolve_as_a_package():
    assert (models_dir() / "paper_hand.urdf").is_file()
    assert package_xml_path().name == "package.xml"
    plant = MultibodyPlant(0.0)
    parser = configure_parser(Parser(plant))
    for spec in BUILTIN_MODELS.values():
        assert parser.package_map().ResolveUrl(spec.hand_url).endswith(".urdf")
        assert parser.package_map().ResolveUrl(spec.object_url).endswith(".sdf")


def test_paper_hand_model_matches_the_design(paper):
    scene, context, _ = paper
    plant, pc = scene.plant, scene.plant_context(context)
    geo = paper_geometry(0.05)
    names = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
    assert names == [f"finger{i}_joint{j}" for i in (1, 2, 3, 4) for j in (1, 2)]
    for i in range(4):
        for j in range(2):
            joint = plant.GetJointByName(f"finger{i + 1}_joint{j + 1}")
            X_WJ = joint.frame_on_child().CalcPoseInWorld(pc)
            np.testing.assert_allclose(X_WJ.translation(), geo.p_WJ[i, j], atol=1e-12)
            np.testing.assert_allclose(
                X_WJ.rotation().matrix() @ joint.revolute_axis(), geo.axis_W[i], atol=1e-12
            )
            assert joint.position_lower_limit() < 0 < joint.position_upper_limit()
            assert 0 < joint.default_damping() < 0.1
            assert 0.02 <= plant.GetBodyByName(f"finger{i + 1}_link{j + 1}").default_mass() <= 0.04
    assert scene.mass == pytest.approx(0.5)
    np.testing.assert_allclose(
        scene.object_body.default_rotational_inertia().CopyToFullMatrix3(), 0.4 * 0.5 * 0.05**2 * np.eye(3)
    )


def test_no_hand_hand_contact_at_nominal(any_hand):
    scene, context, _ = any_hand
    plant, pc = scene.plant, scene.plant_context(context)
    query = plant.get_geometry_query_input_port().Eval(pc)
    object_ids = set(plant.GetCollisionGeometriesForBody(scene.object_body))
    pairs = query.ComputeSignedDistancePairwiseClosestPoints(max_distance=2e-3)
    hand_hand = [p for p in pairs if p.id_A not in object_ids and p.id_B not in object_ids]
    assert hand_hand == []


# ---------------------------------------------------------------------------------- paper hand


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


# ---------------------------------------------------------------------------------- both hands


def test_H_equals_finite_difference_of_contact_points(any_hand):
    """Row j of H, block i: R_WC_i^T d p_WC_i / d q_j of the hand-fixed contact point."""
    scene, _, grasp = any_hand
    plant = scene.plant
    pc = plant.CreateDefaultContext()
    h = 1e-6
    for row, iq in enumerate(_actuated_position_indices(plant)):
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
    context = _moved_context(scene, dp_W)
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
    lifted = find_contacts(scene.plant, _moved_context(scene, (0, 0, 2e-3)), scene.object_body)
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


def test_scene_on_a_given_builder():
    builder = DiagramBuilder()
    scene = make_grasp_scene("paper_hand", builder=builder, time_step=2e-3, q0={"finger1_joint1": 0.1})
    assert scene.builder is builder and scene.diagram is None
    assert scene.plant.time_step() == 2e-3
    context = scene.create_context()
    assert scene.diagram is not None and scene.build() is scene.diagram
    q = scene.plant.GetPositions(scene.plant_context(context))
    assert q[scene.plant.GetJointByName("finger1_joint1").position_start()] == pytest.approx(0.1)
    np.testing.assert_allclose(q, scene.q0)


# ---------------------------------------------------------------------------------- kinematic update


def _assert_same(G, H, grasp, atol):
    np.testing.assert_allclose(G, grasp.G, atol=atol)
    np.testing.assert_allclose(H, grasp.H, atol=atol)


def test_contact_kinematics_at_nominal(any_hand):
    scene, context, grasp = any_hand
    kin = ContactKinematics.from_grasp(scene.plant, scene.object_body, grasp)
    G, H = kin.update(scene.plant_context(context))
    _assert_same(G, H, grasp, 1e-12)
    assert kin.grasp(scene.plant_context(context)).contact_names == grasp.contact_names
    # One Jacobian per finger (the outermost contact link), shared by the links inboard of it.
    fingers = {name.split("_")[0] for name in kin.jacobian_bodies}
    assert len(kin.jacobian_bodies) == len(fingers) < len({c.body_name for c in grasp.contacts}) - 1


def test_contact_kinematics_after_object_translation(paper, three):
    # Flat link faces on the sphere: a translated sphere keeps its contact points object-fixed, so
    # the update equals rediscovery.
    scene, _, grasp = paper
    context = _moved_context(scene, (1e-4, -5e-5, 2e-5))
    G, H = ContactKinematics.from_grasp(scene.plant, scene.object_body, grasp).update(
        scene.plant_context(context)
    )
    _assert_same(G, H, grasp_from_plant(scene.plant, context, scene.object_body), KIN_TOL)
    # Sphere pads on a cylinder shifted along its axis: the real contacts stay on the pads (they
    # slide by dp on the object) while the update keeps them object-fixed; normals agree exactly,
    # lever arms (torque rows of G, entries of H) differ by at most |dp|.
    scene, _, grasp = three
    dp = 3e-4
    context = _moved_context(scene, (0.0, 0.0, dp))
    G, H = ContactKinematics.from_grasp(scene.plant, scene.object_body, grasp).update(
        scene.plant_context(context)
    )
    fresh = grasp_from_plant(scene.plant, context, scene.object_body)
    np.testing.assert_allclose(G[3:], fresh.G[3:], atol=1e-12)
    assert np.abs(G[:3] - fresh.G[:3]).max() <= dp * (1 + 1e-6)
    assert np.abs(H - fresh.H).max() <= dp * (1 + 1e-6)
    assert np.abs(H - fresh.H).max() > 0.1 * dp  # the difference is real: contacts slid


def test_contact_kinematics_after_finger_motion(any_hand):
    scene, _, grasp = any_hand
    plant = scene.plant
    iq = _actuated_position_indices(plant)
    dq = {iq[k]: 2e-3 * (-1) ** k for k in range(len(iq))}
    context = _moved_context(scene, (2e-5, 1e-5, -1e-5), dq)
    pc = scene.plant_context(context)
    kin = ContactKinematics.from_grasp(plant, scene.object_body, grasp)
    G, H = kin.update(pc)
    # Exactly the straightforward evaluation of the same object-fixed points and frames ...
    X_WO = plant.EvalBodyPoseInWorld(pc, scene.object_body)
    declared = []
    for c in grasp.contacts:
        X_WB = plant.EvalBodyPoseInWorld(pc, plant.get_body(BodyIndex(c.body_index)))
        p_WC = X_WO.multiply(c.p_OC)
        n_W = X_WO.rotation().matrix() @ c.R_OC[:, 2]
        declared.append(
            DeclaredContact(c.body_name, X_WB.inverse().multiply(p_WC), X_WB.rotation().inverse() @ n_W)
        )
    _assert_same(G, H, grasp_from_plant(plant, pc, scene.object_body, contacts=declared), 1e-12)
    # ... and within first order of rediscovery (links rotated by up to 4 mrad roll the contacts).
    fresh = grasp_from_plant(plant, context, scene.object_body)
    assert fresh.contact_names == grasp.contact_names
    scale = max(np.abs(grasp.G).max(), np.abs(grasp.H).max())
    assert np.abs(G - fresh.G).max() < 1e-2 * scale
    assert np.abs(H - fresh.H).max() < 1e-2 * scale


# ---------------------------------------------------------------------------------- errors

_TINY = """<?xml version="1.0"?>
<robot name="tiny" xmlns:drake="http://drake.mit.edu">
  <link name="world"/>
  <link name="pusher">
    <inertial><mass value="0.03"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/></inertial>
    <collision><origin xyz="0 0 -0.025"/><geometry><box size="0.04 0.04 0.01"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="0.5"/><drake:mu_static value="0.5"/>
      </drake:proximity_properties></collision>
  </link>
  <joint name="slide" type="revolute"><parent link="world"/><child link="pusher"/>
    <origin xyz="0 0 0"/><axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="3"/></joint>
  <link name="ball">
    <inertial><mass value="0.1"/>
      <inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/></inertial>
    <collision><geometry><sphere radius="0.02"/></geometry>
      <drake:proximity_properties><drake:mu_dynamic value="1.0"/><drake:mu_static value="1.0"/>
      </drake:proximity_properties></collision>
  </link>
  {transmission}
</robot>
"""
_TRANSMISSION = """<transmission name="t"><type>transmission_interface/SimpleTransmission</type>
    <joint name="slide"/><actuator name="slide"/></transmission>"""


def test_user_model_and_friction_combination(tmp_path):
    path = tmp_path / "tiny.urdf"
    path.write_text(_TINY.format(transmission=_TRANSMISSION))
    scene = make_grasp_scene(path, object_body="ball")
    grasp = scene.grasp()
    assert grasp.contact_names == ("pusher",) and grasp.H.shape == (1, 3)
    np.testing.assert_allclose(grasp.mu, 2 * 0.5 * 1.0 / 1.5)  # Drake's combination rule
    np.testing.assert_allclose(grasp.tau_max, 3.0)
    np.testing.assert_allclose(grasp.contacts[0].n_W, [0, 0, 1], atol=1e-12)


def test_errors_name_the_problem(tmp_path, paper):
    with pytest.raises(ModelError, match=r"object_body 'nope' is not a body.*'sphere'"):
        make_grasp_scene("paper_hand", object_body="nope")
    with pytest.raises(ModelError, match=r"unknown model 'robot_arm'"):
        make_grasp_scene("robot_arm")
    with pytest.raises(ModelError, match=r"model file not found: .*missing\.urdf"):
        make_grasp_scene(tmp_path / "missing.urdf", object_body="ball")
    bad = tmp_path / "bad.urdf"
    bad.write_text("this is <not> a robot")
    with pytest.raises(ModelError, match=r"cannot parse model file .*bad\.urdf: "):
        make_grasp_scene(bad, object_body="ball")
    passive = tmp_path / "passive.urdf"
    passive.write_text(_TINY.format(transmission=""))
    with pytest.raises(ModelError, match=r"has no actuators"):
        make_grasp_scene(passive, object_body="ball")
    with pytest.raises(ModelError, match=r"object_body is required"):
        make_grasp_scene(passive)
    scene, context, _ = paper
    with pytest.raises(ModelError, match=r"object_body 'ball' is not a body.*finger1_link1"):
        grasp_from_plant(scene.plant, context, "ball")
    with pytest.raises(ModelError, match=r"geometry_query input port"):
        grasp_from_plant(scene.plant, scene.plant.CreateDefaultContext(), scene.object_body)
    with pytest.raises(ModelError, match=r"no hand contact within distance_tol"):
        grasp_from_plant(scene.plant, _moved_context(scene, (0, 0, 0.2)), scene.object_body)
    with pytest.raises(ModelError, match=r"contact_approximation must be one of .*'foo'"):
        make_grasp_scene("paper_hand", contact_approximation="foo")
    with pytest.raises(ModelError, match=r"q0 must be a finite \(15,\) vector"):
        make_grasp_scene("paper_hand", q0=np.zeros(3))


def test_committed_models_are_what_the_generator_writes(tmp_path):
    # models/*.urdf|sdf are generated by models/generate_hands.py: they must not drift apart.
    import importlib.util
    from pathlib import Path

    models = Path(__file__).resolve().parents[1] / "models"
    spec = importlib.util.spec_from_file_location("generate_hands", models / "generate_hands.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    gen.main(tmp_path)
    for name in ("paper_hand.urdf", "sphere_object.sdf", "three_finger_hand.urdf", "cylinder_object.sdf"):
        assert (tmp_path / name).read_text() == (models / name).read_text(), name
