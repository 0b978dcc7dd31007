"""Scenes: the models package, make_grasp_scene on built-in and user models, the generator."""

import warnings

import numpy as np
import pytest
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_grasp.contacts import grasp_from_plant
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.example import paper_geometry
from drake_grasp.scene import BUILTIN_MODELS, configure_parser, make_grasp_scene, models_dir, package_xml_path
from tests.plant_cases import TINY_URDF, TRANSMISSION, moved_context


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


def test_a_builder_built_outside_the_scene_gets_a_way_on():
    """The README's diagram snippet built with scene.builder.Build(); create_context(), grasp() and
    object_weight() then raised Drake's raw "Build() or BuildInto() has already been called" (a user's find)."""
    scene = make_grasp_scene("paper_hand")
    diagram = scene.builder.Build()
    with pytest.raises(ModelError, match=r"built outside the scene .*scene\.build\(\).*set scene\.diagram"):
        scene.grasp()
    scene.diagram = diagram  # the way on the message gives
    assert scene.grasp().num_contacts == 9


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
    passive.write_text(TINY_URDF.format(transmission=""))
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
        grasp_from_plant(scene.plant, moved_context(scene, (0, 0, 0.2)), scene.object_body)
    with pytest.raises(ModelError, match=r"contact_approximation must be one of .*'foo'"):
        make_grasp_scene("paper_hand", contact_approximation="foo")
    with pytest.raises(ModelError, match=r"q0 must be a finite \(15,\) vector"):
        make_grasp_scene("paper_hand", q0=np.zeros(3))


def test_model_checks_before_drake(tmp_path):
    """What Drake's parser would end the process on, or load silently wrong, is a ModelError naming it."""
    inverted = tmp_path / "inverted.urdf"
    inverted.write_text(TINY_URDF.format(transmission=TRANSMISSION).replace('lower="-1" upper="1"',
                                                                            'lower="1" upper="-1"'))
    with pytest.raises(ModelError, match=r"joint 'slide' has lower limit 1 above its upper limit -1"):
        make_grasp_scene(inverted, object_body="ball")
    weightless = tmp_path / "weightless.urdf"  # Drake would load a 0 kg ball as 1 kg, with a warning only
    weightless.write_text(TINY_URDF.format(transmission=TRANSMISSION).replace('<mass value="0.1"/>',
                                                                              '<mass value="0"/>'))
    with pytest.warns(UserWarning, match="which Drake loads as 1 kg"), \
            pytest.raises(ModelError, match=r"object_body 'ball' has mass 0 kg in its model file; it must be > 0"):
        make_grasp_scene(weightless, object_body="ball")
    hand, ball = models_dir() / "paper_hand.urdf", models_dir() / "sphere_object.sdf"
    with pytest.raises(ModelError, match=r"object_body 'palm' is not a free body"):
        make_grasp_scene(hand, object_body="palm", object_model=ball)
    with pytest.raises(ModelError, match=r"is a directory, not a file"):
        make_grasp_scene(tmp_path, object_body="ball")
    scene = make_grasp_scene(hand, object_body="sphere", object_model=ball)  # the same files, right: loads
    assert scene.mass > 0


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


def test_object_model_is_checked(tmp_path):
    with pytest.raises(ModelError, match="object_model applies to a user model file, not the built-in"):
        make_grasp_scene("paper_hand", object_model=tmp_path / "x.sdf")
    with pytest.raises(ModelError, match="model file not found: .*hand.urdf"):  # the hand's file first
        make_grasp_scene(tmp_path / "hand.urdf", object_body="ball", object_model=tmp_path / "missing.sdf")
    (tmp_path / "hand.urdf").write_text('<robot name="h"/>')
    with pytest.raises(ModelError, match="object_model file not found"):
        make_grasp_scene(tmp_path / "hand.urdf", object_body="ball", object_model=tmp_path / "missing.sdf")


def test_strict_hydroelastic_needs_hydroelastic_geometry():
    """'hydroelastic' was accepted and failed at the first simulation step (a RuntimeError deep in Drake)."""
    with pytest.raises(ModelError, match="needs hydroelastic proximity properties on every collision geometry"):
        make_grasp_scene("paper_hand", contact_model="hydroelastic")
    make_grasp_scene("paper_hand", contact_model="hydroelastic_with_fallback")  # point contact where missing


def test_one_scene_per_builder():
    """A second scene in the same builder ended the process at Build (Drake's duplicate-name DRAKE_DEMAND)."""
    builder = DiagramBuilder()
    first = make_grasp_scene("paper_hand", builder=builder)
    with pytest.raises(ModelError, match=r"builder already holds a system named .*scene\.plant\.set_name"):
        make_grasp_scene("paper_hand", builder=builder)
    first.plant.set_name("plant_a")  # what the message says: renamed, a second scene fits in the same builder
    first.scene_graph.set_name("scene_graph_a")
    second = make_grasp_scene("paper_hand", builder=builder)
    assert second.plant.get_name() == "plant" and len(builder.Build().GetSystems()) == 4  # two plants, two graphs
    with pytest.raises(ModelError, match="builder must be a pydrake DiagramBuilder"):
        make_grasp_scene("paper_hand", builder="x")
    from pydrake.systems.primitives import ConstantVectorSource

    built = DiagramBuilder()
    built.AddSystem(ConstantVectorSource([0.0]))
    built.Build()
    with pytest.raises(ModelError, match="built already"):
        make_grasp_scene("paper_hand", builder=built)


def test_masses_and_sizes_drake_would_replace_are_refused(tmp_path):
    """A hand link of mass -1 (or 0 with an inertia) loaded as 1 kg; a sphere of radius 0 or -0.05 as a 1 m sphere."""
    hand, ball = models_dir() / "paper_hand.urdf", models_dir() / "sphere_object.sdf"
    text = hand.read_text()
    first_mass = text[text.index("<mass value="):text.index("/>", text.index("<mass value=")) + 2]
    (tmp_path / "hand.urdf").write_text(text.replace(first_mass, '<mass value="-1"/>', 1))
    with pytest.raises(ModelError, match=r"link '\w+' has mass -1: Drake would load it as 1 kg"):
        make_grasp_scene(tmp_path / "hand.urdf", object_body="sphere", object_model=ball)
    # A link of mass 0 with a nonzero inertia (a dummy link of many robot URDFs; Drake: 1 kg) loads massless.
    (tmp_path / "dummy.urdf").write_text(text.replace(first_mass, '<mass value="0"/>', 1))
    with pytest.warns(UserWarning, match=r"have mass 0 with a nonzero inertia, which Drake loads as 1 kg"):
        scene = make_grasp_scene(tmp_path / "dummy.urdf", object_body="sphere", object_model=ball)
    link = text[text.rindex("<link name=", 0, text.index(first_mass)):].split('"')[1]
    assert scene.plant.GetBodyByName(link).default_mass() == 0.0
    for radius in ("0", "-0.05", "nan"):
        (tmp_path / "ball.sdf").write_text(ball.read_text().replace("<radius>0.05</radius>",
                                                                     f"<radius>{radius}</radius>"))
        with pytest.raises(ModelError, match=rf"a <sphere> has size {radius}: every radius"):
            make_grasp_scene(hand, object_body="sphere", object_model=tmp_path / "ball.sdf")


def test_absurd_q0_is_refused():
    """An object at 1e200 m surfaced as 'n_W must be a finite nonzero 3-vector'; a zero quaternion as a raw
    RuntimeError in scene.object_weight() (a fuzzer's runs)."""
    scene = make_grasp_scene("paper_hand")
    start = scene.object_body.floating_positions_start()
    far, zero = scene.q0.copy(), scene.q0.copy()
    far[start + 4] = 1e200
    zero[start : start + 4] = 0.0
    with pytest.raises(ModelError, match=r"q0 entries must be finite and within 1e6"):
        make_grasp_scene("paper_hand", q0=far)
    with pytest.raises(ModelError, match=r"q0: the quaternion of 'sphere'.* is zero"):
        make_grasp_scene("paper_hand", q0=zero)


def test_more_raw_errors_name_their_argument(tmp_path):
    """A q0 key that is no joint name and a NaN in a URDF pose raised raw TypeError / ValueError (a fuzzer's runs)."""
    with pytest.raises(ModelError, match="q0 mapping keys are joint names; got 1"):
        make_grasp_scene("paper_hand", q0={1: 0.1})
    hand = models_dir() / "paper_hand.urdf"
    text = hand.read_text()
    first = text.index('xyz="')
    end = text.index('"', first + 5)
    (tmp_path / "hand.urdf").write_text(text[:first] + 'xyz="nan 0 0' + text[end:])
    with pytest.raises(ModelError, match=r"cannot parse model file .*hand\.urdf"):
        make_grasp_scene(tmp_path / "hand.urdf", object_body="sphere", object_model=models_dir() / "sphere_object.sdf")


def test_scene_grasp_counts_what_the_controller_counts_and_names_the_near_pairs():
    """scene.grasp() counted pairs up to 1 mm apart while the controller drops those beyond 2 µm: on a
    user's hand the analysis had a palm 0.4 mm away as a contact and gave torques 26x too low."""
    import warnings

    from drake_grasp.controller import WholeHandGraspController

    scene = make_grasp_scene("paper_hand", q0={"finger1_joint2": -0.005})  # link 2 lifted 0.25 mm off the sphere
    with pytest.warns(UserWarning, match=r"not contacts.*finger1_link2 0\.2\d\d mm from the object"):
        grasp = scene.grasp()
    assert "finger1_link2" not in [c.name for c in grasp.contacts] and grasp.num_contacts == 8
    ctrl = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                    grasp_positions=scene.q0)
    assert tuple(ctrl.contact_names) == tuple(c.name for c in grasp.contacts)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        assert scene.grasp(distance_tol=1e-3).num_contacts == 9  # asked for: counted, no warning
        assert make_grasp_scene("paper_hand").grasp().num_contacts == 9


def test_a_user_hand_with_no_world_joint_is_welded_and_deep_starts_are_warned_of(tmp_path):
    """make_grasp_scene(file, object_body=...) left a URDF hand with no joint to the world floating: a
    helper's hand fell 1.28 m in a run reported "lost" with no word why, and its ball, left at the origin
    30 mm inside the palm, was analysed as two contacts at distance 0."""
    base = ('<link name="base"><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" '
            'iyz="0" izz="1e-5"/></inertial></link>')
    path = tmp_path / "floating.urdf"
    path.write_text(TINY_URDF.format(transmission=TRANSMISSION).replace('<link name="world"/>', base)
                    .replace('<parent link="world"/>', '<parent link="base"/>'))
    with warnings.catch_warnings(record=True) as caught:  # a misspelt object: its error, no weld warning first
        warnings.simplefilter("always")
        with pytest.raises(ModelError, match="bal"):
            make_grasp_scene(path, object_body="bal")
    assert not [w for w in caught if "no joint to the world" in str(w.message)]
    # The hand's own free root named as the object: refused by make_grasp_scene (it was only at grasp()), with
    # no weld warning about the object before it.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        with pytest.raises(ModelError, match=r"object_body 'base' is part of the hand: actuated joint"):
            make_grasp_scene(path, object_body="base")
    assert not [w for w in caught if "no joint to the world" in str(w.message)]
    with pytest.warns(UserWarning, match=r"floating\.urdf: root bodies \['base'\] had no joint to the world"):
        scene = make_grasp_scene(path, object_body="ball")
    plant = scene.plant
    assert [plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()] == ["ball"]  # the object stays free
    context = scene.create_context()
    X = plant.EvalBodyPoseInWorld(scene.plant_context(context), plant.GetBodyByName("base"))
    np.testing.assert_allclose(X.translation(), 0.0, atol=1e-15)  # where the file puts it
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert scene.grasp(context).num_contacts == 1  # tangent: no warning
    with pytest.warns(UserWarning, match=r"the object starts inside the hand \('pusher' 3\.0 mm deep"):
        scene.grasp(moved_context(scene, dp_W=(0.0, 0.0, -0.003)))
    lifted = moved_context(scene, dp_W=(0.0, 0.0, 1e-4))  # no pair within 2 µm: the error names the near ones
    with pytest.raises(ModelError, match=r"no hand contact within .*within 1 mm: pusher 0\.100 mm.*distance_tol=1e-3"):
        scene.grasp(lifted)
    assert scene.grasp(lifted, distance_tol=1e-3).num_contacts == 1


def test_an_actuator_with_no_effort_limit_is_warned_of(tmp_path):
    """A URDF <limit> without effort= loads as an unlimited actuator, and the analysis then held a
    5.5 kg object with it (a helper's hand): the load says so."""
    path = tmp_path / "unlimited.urdf"
    path.write_text(TINY_URDF.format(transmission=TRANSMISSION).replace(' effort="3"', ""))
    with pytest.warns(UserWarning, match=r"unlimited\.urdf: actuators \['slide'\] have no effort limit"):
        scene = make_grasp_scene(path, object_body="ball")
    assert not np.isfinite(scene.plant.get_joint_actuator(scene.plant.GetJointActuatorIndices()[0]).effort_limit())


def test_scene_grasp_checks_distance_tol_and_warns_of_deep_starts_at_any_tolerance():
    """An explicit distance_tol (even the 1e-3 the no-contact error suggests) silenced the deep-start
    warning, and the coupled path raised raw TypeErrors on a str (an API fuzzer's finds)."""
    scene = make_grasp_scene("paper_hand", q0={"finger1_joint1": 0.3})
    for tol in (None, 1e-3):
        with pytest.warns(UserWarning, match=r"the object starts inside the hand \(.*'finger1_link2' 13\.\d mm"):
            scene.grasp() if tol is None else scene.grasp(distance_tol=tol)
    for bad in ("x", float("nan"), -1.0):
        with pytest.raises(GraspInputError, match="distance_tol"):
            scene.grasp(distance_tol=bad)
