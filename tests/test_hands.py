"""Third-party hands: MJCF import, collision filters, couplings in H, per-pair contacts, closing."""

from __future__ import annotations

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from tests.hand_cases import R_J0, require_hands_extra

require_hands_extra()

from pydrake.multibody.tree import BodyIndex, JacobianWrtVariable  # noqa: E402

import drake_grasp as dg  # noqa: E402
from drake_grasp.analysis import active_force_closure  # noqa: E402
from drake_grasp.closing import close_hand  # noqa: E402
from drake_grasp.contacts import find_contacts  # noqa: E402
from drake_grasp.couplings import actuation_map, coupled_grasp  # noqa: E402
from drake_grasp.errors import GraspInputError, ModelError  # noqa: E402
from drake_grasp.hand_contacts import TOUCHING_DISTANCE, find_hand_contacts  # noqa: E402
from drake_grasp.hands import make_hand_scene  # noqa: E402
from drake_grasp.mjcf import prepare_mjcf  # noqa: E402
from drake_grasp.scene import make_grasp_scene  # noqa: E402
from drake_grasp.subspaces import decompose  # noqa: E402


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("drake_grasp_cache")


@pytest.fixture(scope="module")
def closed_sphere(cache):
    scene = make_hand_scene("shadow_hand", object="sphere", cache=cache)
    closed = close_hand(scene)
    return scene, closed, scene.create_context()


def _names(scene, ids):
    inspector = scene.scene_graph.model_inspector()
    return {inspector.GetName(g).split("::")[-1]: g for g in ids}


# --------------------------------------------------------------------------------------------
# Import


def test_import_converts_meshes_once_into_the_cache(cache):
    scene = make_hand_scene("shadow_hand", object="sphere", cache=cache, fix_wrist=False)
    mj = scene.mjcf
    assert mj.path.parent == cache and mj.path.is_file()
    objs = sorted((cache / "meshes").glob("*.obj"))
    assert len(objs) == 12
    stamps = [p.stat().st_mtime_ns for p in objs]
    again = make_hand_scene("shadow_hand", object="sphere", cache=cache, fix_wrist=False)
    assert [p.stat().st_mtime_ns for p in objs] == stamps  # keyed by content: not converted again
    assert again.mjcf.path == mj.path  # same hand and placement -> same rewritten file
    assert "site-packages" not in str(mj.path)


def test_servos_become_motors_with_forcerange_limits(cache):
    scene = make_hand_scene("shadow_hand", object="sphere", cache=cache, fix_wrist=False)
    plant = scene.plant
    acts = {plant.get_joint_actuator(i).name(): plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()}
    assert len(acts) == 20
    assert not any(a.has_controller() for a in acts.values())
    for name, limit in [("robot0:A_WRJ1", 4.785), ("robot0:A_WRJ0", 2.175), ("robot0:A_THJ2", 0.99),
                        ("robot0:A_FFJ3", 0.9), ("robot0:A_FFJ1", 0.7245)]:
        assert acts[name].effort_limit() == pytest.approx(limit)
    assert any("servo actuator(s) made torque motors" in c for c in scene.changes)


def test_fix_wrist_welds_the_wrist(cache):
    scene = make_hand_scene("shadow_hand", object="sphere", cache=cache)
    plant = scene.plant
    assert not plant.HasJointNamed("robot0:WRJ1") and plant.num_actuators() == 18
    palm = plant.GetBodyByName("robot0:palm")
    assert palm.index() in {b.index() for b in plant.GetBodiesWeldedTo(plant.world_body())}


def test_couplings_from_the_tendons(cache):
    scene = make_hand_scene("shadow_hand", object="sphere", cache=cache)
    assert {(c.joint0, c.joint1) for c in scene.couplings} == {
        (f"robot0:{f}J0", f"robot0:{f}J1") for f in ("FF", "MF", "RF", "LF")}
    for c in scene.couplings:
        assert c.ratio == pytest.approx(R_J0) and c.offset == pytest.approx(0.0)
    assert scene.plant.num_constraints() == 4


def test_mujoco_collision_semantics_become_filters(cache):
    scene = make_hand_scene("shadow_hand", object="sphere", cache=cache)
    inspector = scene.scene_graph.model_inspector()
    ids = _names(scene, inspector.GetAllGeometryIds())

    def collide(a, b):
        return not inspector.CollisionFiltered(ids[a], ids[b])

    assert not collide("robot0:C_thproximal", "robot0:C_thmiddle")  # contype 1, conaffinity 0, no pair
    assert not collide("robot0:C_ffdistal", "robot0:C_mfmiddle")
    assert collide("robot0:C_ffdistal", "robot0:C_thdistal")  # an explicit <pair>
    assert collide("robot0:C_lfmiddle", "robot0:C_rfmiddle")
    assert collide("robot0:C_thmiddle", "sphere_collision")  # hand-object stays


def test_make_grasp_scene_dispatches_third_party_names(cache):
    scene = make_grasp_scene("shadow_hand", object="cylinder", cache=cache)
    assert type(scene).__name__ == "HandScene" and scene.object_body.name() == "cylinder"
    with pytest.raises(ModelError, match="third-party hands only"):
        make_grasp_scene("paper_hand", object="box")


# --------------------------------------------------------------------------------------------
# Bad input

_TINY = """<mujoco model="tiny"><worldbody><body name="palm"><geom type="box" size="0.05 0.01 0.05"/>
<body name="f" pos="0 0 0.06"><joint name="j" type="hinge" axis="1 0 0" range="0 1.5"/>
<geom type="capsule" size="0.01 0.02" pos="0 0 0.02"/></body></body></worldbody>{extra}</mujoco>"""


def test_a_model_with_no_actuators(tmp_path, cache):
    path = tmp_path / "tiny.xml"
    path.write_text(_TINY.format(extra=""))
    with pytest.raises(ModelError, match="no actuators"):
        make_hand_scene(path, palm_body="palm", fix_wrist=False, cache=cache)


def test_a_coupling_naming_a_missing_joint(tmp_path, cache):
    path = tmp_path / "tiny.xml"
    path.write_text(_TINY.format(extra='<actuator><motor joint="j" ctrlrange="-1 1"/></actuator>'))
    with pytest.raises(ModelError, match=r"couplings\[0\] names joint 'nope'"):
        make_hand_scene(path, palm_body="palm", couplings=[("nope", "j", 1.0)], cache=cache)


def test_a_mesh_that_cannot_be_converted(tmp_path, cache):
    (tmp_path / "bad.stl").write_bytes(b"this is not an stl file")
    text = '<mujoco model="m"><asset><mesh name="bad" file="bad.stl"/></asset><worldbody/></mujoco>'
    with pytest.raises(ModelError, match="bad.stl"):
        prepare_mjcf(tmp_path / "m.xml", text=text, cache=cache)
    text = '<mujoco model="m"><asset><mesh name="gone" file="gone.stl"/></asset><worldbody/></mujoco>'
    with pytest.raises(ModelError, match="gone.stl.*not found"):
        prepare_mjcf(tmp_path / "m.xml", text=text, cache=cache)


def test_a_missing_extra_names_it(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh now raises ImportError
    (tmp_path / "a.stl").write_bytes(b"solid a\nendsolid a\n")
    text = '<mujoco model="m"><asset><mesh name="a" file="a.stl"/></asset><worldbody/></mujoco>'
    with pytest.raises(ModelError, match=r'pip install "drake_grasp\[hands\]"'):
        prepare_mjcf(tmp_path / "m.xml", text=text, cache=tmp_path / "c")


def test_bad_options(cache):
    with pytest.raises(ModelError, match="object must be one of"):
        make_hand_scene("shadow_hand", object="teapot", cache=cache)
    with pytest.raises(ModelError, match="torque_limits names"):
        make_hand_scene("shadow_hand", torque_limits={"robot0:A_NOPE": 1.0}, cache=cache)
    with pytest.raises(ModelError, match="object_mass"):
        make_hand_scene("shadow_hand", object_mass=-1.0, cache=cache)


def test_an_unreachable_object(cache):
    scene = make_hand_scene("shadow_hand", object="sphere", object_in_palm=(0.0, 0.4), cache=cache)
    with pytest.raises(ModelError, match=r"cannot be reached: .*; closest: body .robot0:\w+. \(.*\) at [0-9.]+ mm"):
        close_hand(scene, max_iters=30)


# --------------------------------------------------------------------------------------------
# Contacts, couplings, closing, analysis


def test_power_grasp_of_the_sphere(closed_sphere):
    scene, closed, _ = closed_sphere
    assert closed.is_power_grasp()
    assert closed.palm_touching and "robot0:thbase" in closed.fingers_touching
    assert closed.max_penetration < 1e-3 and closed.hand_hand_penetration < 1e-4
    assert np.array_equal(scene.q0, closed.q)
    assert closed.power_grasp_misses() == ()
    import dataclasses

    miss = dataclasses.replace(closed, palm_touching=False, hand_hand_penetration=1.7e-3)
    assert not miss.is_power_grasp()
    assert miss.power_grasp_misses() == ("the palm does not touch the object", "hand-hand penetration 1.70 mm (>= "
                                         "0.1; two links of the hand overlap: in the open hand too if its file "
                                         "leaves them unfiltered)")


def test_closing_is_deterministic(closed_sphere, cache):
    _, closed, _ = closed_sphere
    again = close_hand(make_hand_scene("shadow_hand", object="sphere", cache=cache))
    np.testing.assert_array_equal(again.q, closed.q)


def test_closing_keeps_the_couplings(closed_sphere):
    scene, closed, _ = closed_sphere
    plant = scene.plant
    for c in scene.couplings:
        q0 = closed.q[plant.GetJointByName(c.joint0).position_start()]
        q1 = closed.q[plant.GetJointByName(c.joint1).position_start()]
        assert q0 == pytest.approx(c.ratio * q1 + c.offset, abs=1e-9)


@pytest.mark.parametrize("object_first", [False, True])
def test_contacts_with_the_object_as_a_or_b(closed_sphere, object_first):
    scene, closed, context = closed_sphere
    base = find_hand_contacts(scene.plant, context, scene.object_body)
    rep = find_hand_contacts(scene.plant, context, scene.object_body, object_first=object_first)
    assert [c.name for c in rep.touching] == [c.name for c in base.touching] == [c.name for c in closed.contacts]
    for a, b in zip(rep.touching, base.touching, strict=True):
        np.testing.assert_allclose(a.p_WC, b.p_WC, atol=1e-12)
        np.testing.assert_allclose(a.n_W, b.n_W, atol=1e-12)
    assert all(TOUCHING_DISTANCE < c.distance <= 5e-3 for c in rep.near)
    assert all(c.distance <= TOUCHING_DISTANCE for c in rep.touching)


def test_find_contacts_uses_the_per_pair_query(closed_sphere):
    scene, closed, context = closed_sphere
    found = find_contacts(scene.plant, context, scene.object_body, distance_tol=TOUCHING_DISTANCE)  # all-pairs hung
    assert [c.name for c in found] == [c.name for c in closed.contacts]


def test_coupled_rows_agree_with_finite_differences(closed_sphere):
    """tau_J1 = (J1 row + r J0 row) x: the virtual work of x on a coupled motion of J1."""
    scene, _, context = closed_sphere
    plant = scene.plant
    cg = coupled_grasp(plant, context, scene.object_body, couplings=scene.couplings)
    grasp = cg.grasp
    pc = plant.GetMyContextFromRoot(context)
    q = plant.GetPositions(pc).copy()
    names = [plant.get_joint_actuator(i).name() for i in plant.GetJointActuatorIndices()]
    x = np.random.default_rng(0).normal(size=grasp.num_forces)
    eps = 1e-6
    for c in scene.couplings[:2]:
        a = names.index(c.joint1.replace("robot0:", "robot0:A_"))
        i0 = plant.GetJointByName(c.joint0).position_start()
        i1 = plant.GetJointByName(c.joint1).position_start()
        work = 0.0
        for sign in (1.0, -1.0):
            qq = q.copy()
            qq[i1] += sign * eps
            qq[i0] += sign * eps * c.ratio
            plant.SetPositions(pc, qq)
            for k, con in enumerate(grasp.contacts):
                body = plant.get_body(BodyIndex(con.body_index))
                p = plant.EvalBodyPoseInWorld(pc, body).multiply(con.p_BC)
                work += sign * (con.R_WC @ x[3 * k:3 * k + 3]) @ p
        plant.SetPositions(pc, q)
        assert grasp.H[a] @ x == pytest.approx(work / (2 * eps), rel=1e-6, abs=1e-9)
        # and it is the J1 row plus r times the J0 row
        J0 = np.zeros(grasp.num_forces)
        J1 = np.zeros(grasp.num_forces)
        for k, con in enumerate(grasp.contacts):
            J = plant.CalcJacobianTranslationalVelocity(pc, JacobianWrtVariable.kV, plant.get_body(
                BodyIndex(con.body_index)).body_frame(), con.p_BC, plant.world_frame(), plant.world_frame())
            JtR = J.T @ con.R_WC
            J0[3 * k:3 * k + 3] = JtR[plant.GetJointByName(c.joint0).velocity_start()]
            J1[3 * k:3 * k + 3] = JtR[plant.GetJointByName(c.joint1).velocity_start()]
        np.testing.assert_allclose(grasp.H[a], J1 + c.ratio * J0, atol=1e-12)
        np.testing.assert_allclose(cg.uncoupled.H[a], J1, atol=1e-12)


def test_uncoupled_joints_give_zero_torque_rows(closed_sphere):
    scene, _, context = closed_sphere
    amap = actuation_map(scene.plant, ())
    assert set(amap.free_joints) == {f"robot0:{f}J0" for f in ("FF", "MF", "RF", "LF")}
    cg = coupled_grasp(scene.plant, context, scene.object_body, couplings=())
    assert cg.zero_rows.shape == (4, cg.grasp.num_forces)
    assert cg.grasp_with_zero_rows.H.shape[0] == scene.plant.num_actuators() + 4
    np.testing.assert_allclose(cg.grasp_with_zero_rows.tau_max[-4:], 0.0, atol=1e-9)


def test_analysis_on_the_closed_grasp(closed_sphere):
    scene, closed, context = closed_sphere
    cg = coupled_grasp(scene.plant, context, scene.object_body, couplings=scene.couplings)
    g = cg.grasp
    n = len(closed.contacts)
    assert g.G.shape == (6, 3 * n) and np.linalg.matrix_rank(g.G) == 6
    assert g.H.shape == (scene.plant.num_actuators(), 3 * n)
    dims = decompose(g).dims
    assert dims["AO"] + dims["PO"] == 6 and sum(dims.values()) == 3 * n
    report = active_force_closure(g)
    assert report.closed and report.margin > 0.05
    for a in cg.idle_actuators:
        row = [plant_a.name() for plant_a in map(scene.plant.get_joint_actuator,
                                                 scene.plant.GetJointActuatorIndices())].index(a)
        assert not np.any(g.H[row])


@pytest.mark.parametrize("obj", ["cylinder", "box"])
def test_power_grasps_of_cylinder_and_box(obj, cache):
    closed = close_hand(make_hand_scene("shadow_hand", object=obj, cache=cache))
    assert closed.is_power_grasp(), closed


@pytest.mark.parametrize("obj", ["cylinder", "box"])
def test_close_hand_on_another_object(obj, closed_sphere, cache):
    """close_hand(scene, object=...) closes the scene's hand on another object, as a scene of that object would."""
    scene, closed, _ = closed_sphere
    before = scene.q0.copy()
    other = close_hand(scene, object=obj)
    assert other.object == obj and closed.object == "sphere"
    assert other.is_power_grasp(), other
    np.testing.assert_array_equal(scene.q0, before)  # not applied: the scene's object is the sphere
    direct = close_hand(make_hand_scene("shadow_hand", object=obj, cache=cache))
    np.testing.assert_array_equal(other.q, direct.q)
    assert [c.name for c in other.contacts] == [c.name for c in direct.contacts]


def test_close_hand_object_errors(closed_sphere):
    scene, _, _ = closed_sphere
    with pytest.raises(ModelError, match="apply=True closes the scene's hand on 'box'"):
        close_hand(scene, object="box", apply=True)
    with pytest.raises(ModelError, match="object must be one of"):
        close_hand(scene, object="teapot")
    with pytest.raises(ModelError, match="object must be 'sphere', 'cylinder', 'box' or a model file; got 3"):
        close_hand(scene, object=3)


def test_a_second_hand_import_close_analyse(cache):
    """The Adroit hand: another MJCF, <general> servos, every joint actuated; same path."""
    scene = make_hand_scene("adroit_hand", object="sphere", cache=cache)
    assert scene.plant.num_actuators() == 22 and scene.couplings == ()
    closed = close_hand(scene)
    assert closed.is_power_grasp()
    cg = coupled_grasp(scene.plant, scene.create_context(), scene.object_body, couplings=scene.couplings)
    assert np.linalg.matrix_rank(cg.grasp.G) == 6
    assert active_force_closure(cg.grasp).closed


_URDF = """<robot name="mini">
  <link name="base"/>
  <link name="palm"><collision><geometry><box size="0.1 0.02 0.1"/></geometry></collision>
    <inertial><mass value="0.1"/><inertia ixx="1e-4" iyy="1e-4" izz="1e-4" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="fix" type="fixed"><parent link="base"/><child link="palm"/></joint>
  <link name="l1"><collision><origin xyz="0 0 0.02"/><geometry><capsule radius="0.01" length="0.04"/></geometry>
    </collision><inertial><mass value="0.02"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial></link>
  <link name="l2"><collision><origin xyz="0 0 0.02"/><geometry><capsule radius="0.01" length="0.04"/></geometry>
    </collision><inertial><mass value="0.02"/><inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/>
    </inertial></link>
  <joint name="j1" type="revolute"><parent link="palm"/><child link="l1"/><origin xyz="0 0 0.06"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1.5" effort="0.5"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="0 0 0.05"/>
    <axis xyz="1 0 0"/><limit lower="0" upper="1.5" effort="0.5"/><mimic joint="j1" multiplier="0.5"/></joint>
  <transmission type="SimpleTransmission" name="t1"><actuator name="a1"/>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint></transmission>
</robot>"""


def test_a_urdf_hand_keeps_drakes_semantics_and_exposes_its_mimic(tmp_path, cache):
    path = tmp_path / "mini.urdf"
    path.write_text(_URDF)
    with pytest.warns(UserWarning, match="root bodies .'base'. had no joint to the world"):
        scene = make_hand_scene(path, palm_body="palm", fix_wrist=False, cache=cache)
    assert [(c.joint0, c.joint1, c.ratio) for c in scene.couplings] == [("j2", "j1", 0.5)]
    assert scene.plant.num_constraints() == 1  # Drake's own, not added twice
    amap = actuation_map(scene.plant, scene.couplings)
    np.testing.assert_allclose(amap.E[0, [scene.plant.GetJointByName(n).velocity_start() for n in ("j1", "j2")]],
                               [1.0, 0.5])
    plant = scene.plant
    context = plant.GetMyContextFromRoot(scene.create_context())
    X_WO = plant.EvalBodyPoseInWorld(context, scene.object_body)
    X_WP = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName("palm"))
    np.testing.assert_allclose(X_WP.inverse().multiply(X_WO).translation(), [0.011, -0.0111 - 0.04, 0.07], atol=1e-12)
    # No world joint in the file: its root is welded (it would fall with the object), the palm posed facing up.
    assert {plant.get_body(b).name() for b in plant.GetFloatingBaseBodies()} == {scene.object_body.name()}
    assert any("root bodies ['base'] had no joint to the world" in c for c in scene.changes)
    np.testing.assert_allclose(X_WP.rotation().matrix() @ [0, -1, 0], [0, 0, 1], atol=1e-12)  # palm normal up
    np.testing.assert_allclose(X_WO.translation(), 0, atol=1e-12)  # the object at W's origin, as for MJCF hands


_INERT = '<inertial><mass>0.05</mass><inertia><ixx>1e-5</ixx><iyy>1e-5</iyy><izz>1e-5</izz></inertia></inertial>'
_NESTED_SDF = (  # a hand with a nested <model>: Drake makes two model instances of it
    '<sdf version="1.9"><model name="hand"><link name="palm">' + _INERT + '<collision name="c"><geometry><box>'
    '<size>0.1 0.02 0.1</size></box></geometry></collision></link><model name="finger"><link name="l1"><pose>0 0 '
    '0.08 0 0 0</pose>' + _INERT + '<collision name="c"><geometry><capsule><radius>0.01</radius><length>0.04'
    '</length></capsule></geometry></collision></link></model><joint name="j1" type="revolute"><parent>palm</parent>'
    '<child>finger::l1</child><axis><xyz>1 0 0</xyz><limit><lower>0</lower><upper>1.5</upper><effort>0.5</effort>'
    '</limit></axis></joint></model></sdf>')


def test_a_free_hand_with_nested_models_and_the_file_pose_option(tmp_path, cache):
    """An SDF hand with a nested model (two instances: "too many values to unpack" in the review) is welded;
    root_pose="file" welds the root where the file puts it (the palm at W's origin) instead of palm up."""
    path = tmp_path / "nested.sdf"
    path.write_text(_NESTED_SDF)
    with pytest.warns(UserWarning, match=r"root bodies \['palm'\] had no joint .*\(root_pose='file' keeps"):
        up = make_hand_scene(path, palm_body="palm", fix_wrist=False, cache=cache)
    assert {up.plant.get_body(b).name() for b in up.plant.GetFloatingBaseBodies()} == {"sphere"}
    with pytest.warns(UserWarning, match="welded at the file's pose"):
        kept = make_hand_scene(path, palm_body="palm", fix_wrist=False, cache=cache, root_pose="file")
    plant = kept.plant
    X_WP = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(kept.create_context()), plant.GetBodyByName("palm"))
    np.testing.assert_allclose(X_WP.GetAsMatrix4(), np.eye(4), atol=1e-12)
    with pytest.raises(ModelError, match="root_pose must be one of"):
        make_hand_scene(path, palm_body="palm", fix_wrist=False, cache=cache, root_pose="up")


def test_a_urdf_hand_joined_to_the_world_stays_where_its_file_puts_it(tmp_path, cache):
    mount = ('<link name="world"/><link name="base"/><joint name="mount" type="fixed"><parent link="world"/>'
             '<child link="base"/><origin xyz="0.1 0.2 0.3"/></joint>')
    mounted = _URDF.replace('<link name="base"/>', mount)
    path = tmp_path / "mounted.urdf"
    path.write_text(mounted)
    scene = make_hand_scene(path, palm_body="palm", fix_wrist=False, cache=cache)
    plant = scene.plant
    X_WP = plant.EvalBodyPoseInWorld(plant.GetMyContextFromRoot(scene.create_context()), plant.GetBodyByName("palm"))
    np.testing.assert_allclose(X_WP.translation(), [0.1, 0.2, 0.3], atol=1e-12)
    assert not any("root bodies" in c for c in scene.changes)


def test_urdf_hand_messages_name_the_fix(tmp_path, cache):
    path = tmp_path / "mini.urdf"
    path.write_text(_URDF)
    with pytest.raises(ModelError, match=r"palm_body 'hand' is not a body of the hand; its bodies: \['base', 'l1'"):
        make_hand_scene(path, palm_body="hand", fix_wrist=False, cache=cache)
    bare = tmp_path / "bare.urdf"
    bare.write_text(_URDF[: _URDF.index("  <transmission")] + "</robot>")
    with pytest.raises(ModelError, match="has no actuators .*a URDF declares them as <transmission> elements"):
        make_hand_scene(bare, palm_body="palm", fix_wrist=False, cache=cache)


def test_controller_on_the_closed_shadow_grasp(closed_sphere):
    """Couplings enter the controller's H (equal to coupled_grasp's), idle actuators are named and left
    out of the reduced basis, so the fast path holds (no per-step SVDs); the first step is Problem 6."""
    from drake_grasp.controller import WholeHandGraspController
    from drake_grasp.couplings import coupled_grasp

    scene, closed, context = closed_sphere
    ctrl = WholeHandGraspController(scene.plant, scene.object_body, contacts=closed.contacts,
                                    couplings=scene.couplings, grasp_positions=scene.q0)
    cg = coupled_grasp(scene.plant, context, scene.object_body, couplings=scene.couplings, contacts=closed.contacts)
    np.testing.assert_allclose(ctrl.nominal_grasp.H, cg.grasp.H, atol=1e-12)
    assert set(ctrl.idle_actuators) == set(cg.idle_actuators) and ctrl.idle_actuators
    assert ctrl.programs[6].form == "z" and ctrl.problem_order == (6, 5)
    c = ctrl.CreateDefaultContext()
    x = np.concatenate([scene.q0, np.zeros(scene.plant.num_velocities())])
    ctrl.get_plant_state_input_port().FixValue(c, x)
    diag = ctrl.step(c)
    assert diag.status == "ok" and diag.problem == 6
    u = ctrl.get_actuation_output_port().Eval(c)
    assert np.all(np.abs(u) <= ctrl.tau_max + 1e-12)


@pytest.mark.slow
def test_shadow_hand_holds_the_sphere_in_closed_loop():
    from drake_grasp.simulation import simulate

    log = simulate("shadow_hand", duration=1.0)
    s = log.summary()
    assert s["all_finite"] and s["solve_failures"] == 0 and s["held"]
    assert s["max_drift_m"] < 1e-3
    # Contacts may flicker while the fingers settle; at the end >= 80 % of the grasp's still push.
    assert log.num_contacts[-1] >= 0.8 * s["num_controller_contacts"]


# --------------------------------------------------------------------------------------------
# A user-made MJCF hand (tests/data/user_hand.xml) and the MuJoCo semantics it exercises

USER_HAND = Path(__file__).with_name("data") / "user_hand.xml"


def _user_hand(tmp_path, cache, *edits, **options):
    """The user hand with text ``edits`` ((old, new) pairs) made, loaded (wrist WRJ0 welded by default)."""
    path = tmp_path / "user_hand.xml"
    text = USER_HAND.read_text()
    for old, new in edits:
        assert old in text
        text = text.replace(old, new)
    path.write_text(text)
    options.setdefault("wrist_joints", ["WRJ0"])
    return make_hand_scene(path, palm_body="palm", cache=cache, **options)


def _q(scene, q, joint):
    return q[scene.plant.GetJointByName(joint).position_start()]


def test_a_hand_in_a_second_worldbody_is_posed_as_in_the_first(tmp_path, cache):
    """The scene.xml + <include> layout (orca_sim, MuJoCo Menagerie): the hand's bodies sit in a second
    <worldbody>, which MuJoCo merges; the palm is posed and the object placed as with the hand file alone."""
    (tmp_path / "user_hand.xml").write_text(USER_HAND.read_text())
    (tmp_path / "scene.xml").write_text('<mujoco model="scene"><worldbody><light pos="0 0 1"/></worldbody>'
                                        '<include file="user_hand.xml"/></mujoco>')
    poses = []
    for name in ("user_hand.xml", "scene.xml"):
        scene = make_hand_scene(tmp_path / name, palm_body="palm", wrist_joints=["WRJ0"], cache=cache)
        plant = scene.plant
        context = plant.GetMyContextFromRoot(scene.create_context())
        poses.append([plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(b)).GetAsMatrix4()
                      for b in ("palm", scene.object_body.name())])
    np.testing.assert_allclose(poses[1], poses[0], atol=1e-12)
    np.testing.assert_allclose(poses[1][0][:3, :3] @ [0, -1, 0], [0, 0, 1], atol=1e-12)  # the palm faces up


def test_hand_file_options_of_the_wrong_kind_are_named(tmp_path, cache):
    """A fuzzer's inputs: palm_body=3 (a raw pybind TypeError), wrist_joints="WRJ0" (split into letters),
    root_pose="file" on an MJCF hand (ignored)."""
    path = tmp_path / "hand.xml"
    path.write_text(USER_HAND.read_text())
    with pytest.raises(ModelError, match="palm_body must be a body name"):
        make_hand_scene(path, palm_body=3, cache=cache)
    scene = make_hand_scene(path, palm_body="palm", wrist_joints="WRJ0", cache=cache)
    assert scene.fixed_joints == ("WRJ0",)
    with pytest.raises(ModelError, match="root_pose applies to a URDF/SDF hand"):
        make_hand_scene(path, palm_body="palm", wrist_joints=["WRJ0"], cache=cache, root_pose="file")


def test_an_mjcf_file_may_end_in_mjcf(tmp_path, cache):
    """orca_sim ships its hands as .mjcf (MuJoCo reads any name): loaded as MJCF, not refused."""
    path = tmp_path / "hand.mjcf"
    path.write_text(USER_HAND.read_text())
    scene = make_grasp_scene(path, palm_body="palm", wrist_joints=["WRJ0"], cache=cache)
    assert scene.mjcf is not None and scene.plant.num_actuators() > 0


def test_a_coupling_offset_holds_at_the_start_and_after_closing(tmp_path, cache):
    """MFJ1 = 0.8 MFJ2 + 0.3 (a joint equality): the defaults and the closed grasp lie on it (closing moved
    along dq0 = r dq1 from an all-zero start before, 0.3 rad off, and the controller lost its contacts)."""
    scene = _user_hand(tmp_path, cache)
    (c,) = scene.couplings
    assert (c.joint0, c.joint1) == ("MFJ1", "MFJ2") and c.ratio == pytest.approx(0.8) and c.offset == pytest.approx(0.3)
    closed = close_hand(scene)
    for q in (scene.plant.GetDefaultPositions(), closed.q):
        assert _q(scene, q, "MFJ1") == pytest.approx(0.8 * _q(scene, q, "MFJ2") + 0.3, abs=1e-9)
    assert _q(scene, closed.q, "MFJ2") > 0.05  # the finger did close


def test_an_inactive_equality_is_left_out(tmp_path, cache):
    scene = _user_hand(tmp_path, cache, ('<joint name="eqFF"', '<joint name="eqFF" active="false"'))
    assert scene.couplings == () and any("inactive equality" in c for c in scene.changes)


def test_the_joint_actuator_force_range_bounds_the_torque_too(tmp_path, cache):
    """MuJoCo clamps an actuator to its forcerange and the joint's total to actuatorfrcrange: the smaller wins."""
    scene = _user_hand(tmp_path, cache, ('<joint name="MFJ2" type="hinge" axis="1 0 0" range="0 1.6"/>',
                                         '<joint name="MFJ2" type="hinge" axis="1 0 0" range="0 1.6" '
                                         'actuatorfrcrange="-0.2 0.2"/>'))
    limits = {scene.plant.get_joint_actuator(i).name(): scene.plant.get_joint_actuator(i).effort_limit()
              for i in scene.plant.GetJointActuatorIndices()}
    assert limits["A_MFJ2"] == pytest.approx(0.2) and limits["A_FFJ2"] == pytest.approx(0.8)


def test_a_free_base_is_welded(tmp_path, cache):
    """A <freejoint> on the hand's top body (MuJoCo allows it there only) could not sit under the mount."""
    scene = _user_hand(tmp_path, cache, ('<joint name="WRJ0" type="hinge" axis="0 1 0" range="-0.5 0.5"/>',
                                         '<freejoint name="root"/>'),
                       ('<position name="A_WRJ0" joint="WRJ0" kp="10" ctrlrange="-0.5 0.5" forcerange="-3 3"/>', ""),
                       wrist_joints=[])
    assert any("free base of body 'palm' welded" in c for c in scene.changes)
    assert not scene.plant.HasJointNamed("root") and close_hand(scene).contacts


def test_an_mjcf_file_without_palm_body_is_pointed_to_the_hand_import(tmp_path, cache):
    """Drake's MuJoCo parser alone drops tendons, servos' limits and collision filters: refused, with the way."""
    path = tmp_path / "user_hand.xml"
    path.write_text(USER_HAND.read_text())
    with pytest.raises(ModelError, match=r"is a MuJoCo \(MJCF\) model: load it as a hand.*palm_body"):
        make_grasp_scene(path, object_body="ball", object_model=path)
    # Without object_body too (simulate(path) said "object_body is required" when palm_body was missing).
    with pytest.raises(ModelError, match=r"is a MuJoCo \(MJCF\) model.*scene_options=\{'palm_body'"):
        dg.simulate(path, duration=0.01)


def test_cli_analyzes_a_user_hand_file_with_palm_body(tmp_path, cache, monkeypatch, capsys):
    import json

    from drake_grasp.cli import main

    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(cache))
    path = tmp_path / "user_hand.xml"
    path.write_text(USER_HAND.read_text().replace('<joint name="eqFF"', '<joint name="eqFF" active="false"'))
    assert main(["analyze", str(path), "--palm-body", "palm", "--object", "sphere", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["contacts"]["touching"] and data["closing"]["iterations"] > 0
    assert data["verdicts"]["coupled"]["G_rank"] == 6
    assert main(["analyze", "shadow_hand", "--palm-body", "robot0:palm"]) == 1  # the built-in knows its palm
    assert "--palm-body is for your own hand file" in capsys.readouterr().err
    # Placing and sizing the object, and the palm's frame, from the command line (a helper's Inspire hand
    # could not be placed: the error named object_in_palm, which the CLI did not have).
    assert main(["analyze", str(path), "--palm-body", "palm", "--palm-normal=0,-1,0", "--finger-axis", "0,0,1",
                 "--object-in-palm=0.011,-0.046,0.07", "--object-size", "0.035", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["wrist"] == "none" and data["contacts"]["touching"]
    for argv, message in (([str(path), "--palm-body", "palm", "--wrist", "free"], "needs --wrist-joints"),
                          (["paper_hand", "--object-in-palm", "0,0,0"], "--object-in-palm applies to a third-party"),
                          (["shadow_hand", "--palm-normal", "0,1,0"], "--palm-normal and --finger-axis are for your")):
        assert main(["analyze", *argv]) == 1
        assert message in capsys.readouterr().err


def test_a_body_welded_to_a_link_is_filtered_as_mujoco_does(tmp_path, cache):
    """A joint-less tip body under FF3 belongs to FF3's weld group: MuJoCo filters it against FF2 (FF3's parent)."""
    tip = ('<geom name="FF_g3" type="capsule" size="0.008" fromto="0 0 0 0 0 0.025" contype="1" conaffinity="0"/>',
           '<geom name="FF_g3" type="capsule" size="0.008" fromto="0 0 0 0 0 0.025" contype="1" conaffinity="0"/>'
           '<body name="FFtip" pos="0 0 0.025"><geom name="FF_tip" type="sphere" size="0.008" contype="1" '
           'conaffinity="1"/></body>')
    scene = _user_hand(tmp_path, cache, tip, ('conaffinity="0"/>\n      <body name="FF2"',
                                              'conaffinity="1"/>\n      <body name="FF2"'))
    insp = scene.scene_graph.model_inspector()
    ids = {insp.GetName(g).split("::")[-1]: g for g in insp.GetAllGeometryIds()}
    assert insp.CollisionFiltered(ids["FF_g2"], ids["FF_tip"])  # FF_tip (group FF3) against FF3's parent FF2
    assert not insp.CollisionFiltered(ids["FF_g1"], ids["FF_tip"])  # two groups away: MuJoCo lets them collide


def test_a_controller_without_the_hands_couplings_warns(closed_sphere):
    """Without couplings= the Shadow hand's tendon-coupled J0 joints have no actuator: the controller's
    H would treat them as welded, silently before."""
    from drake_grasp.controller import WholeHandGraspController

    scene, closed, _ = closed_sphere
    with pytest.warns(UserWarning, match=r"robot0:FFJ0.*no actuator and no coupling"):
        WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph,
                                 grasp_positions=closed.q)


@pytest.mark.parametrize("approximation", ["lagged", "similar"])
def test_couplers_under_every_sap_solver_approximation(approximation, cache):
    """lagged and similar run on Drake's SAP solver too: the couplers were dropped there, silently."""
    scene = make_hand_scene("shadow_hand", contact_approximation=approximation, cache=cache)
    assert scene.plant.num_constraints() == len(scene.couplings) == 4


def test_couplings_a_plant_cannot_enforce_are_warned_of(cache):
    with pytest.warns(UserWarning, match=r"4 coupling\(s\) of shadow_hand are not enforced by the plant"):
        scene = make_hand_scene("shadow_hand", contact_approximation="tamsi", cache=cache)
    assert scene.plant.num_constraints() == 0 and len(scene.couplings) == 4


def test_massless_frames_and_mesh_masses_follow_mujoco(tmp_path, cache):
    """robosuite's hands carry welded frames with <inertial mass="0" diaginertia="0 0 0"/>: Drake's process
    exited on them (3 of 4 files). Masses are MuJoCo's compiled ones (Drake's own mesh inertia differs)."""
    import mujoco

    frame = '<body name="eef" pos="0 0 0.2"><inertial mass="0" diaginertia="0 0 0" pos="0 0 0"/></body>'
    visual = '<geom name="palm_shell" type="box" size="0.04 0.01 0.04" pos="0.011 0 0.05" contype="0" conaffinity="0"/>'
    scene = _user_hand(tmp_path, cache, ('<geom name="palm_visual"', frame + visual + '<geom name="palm_visual"'),
                       ('<inertial pos="0.011 0 0.05" mass="0.3" diaginertia="1e-4 1e-4 1e-4"/>', ""))
    assert scene.plant.GetBodyByName("eef").default_mass() == 0.0
    compiled = mujoco.MjModel.from_xml_path(str(tmp_path / "user_hand.xml"))
    palm = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_BODY, "palm")
    assert scene.plant.GetBodyByName("palm").default_mass() == pytest.approx(compiled.body_mass[palm], rel=1e-12)
    assert any("massless" in c for c in scene.changes)


def test_a_palm_frame_that_is_not_shadow_like_is_posed_face_up(tmp_path, cache):
    """The pose assumed the Shadow palm frame (normal -y_P, fingers +z_P): robosuite's Inspire palm (normal
    -x_P) faced sideways, the Fourier one down, and the object hung under it."""
    default = _user_hand(tmp_path, cache)
    same = _user_hand(tmp_path, cache, palm_normal=(0, -2, 0), finger_axis=(0, 0.5, 1),
                      object_in_palm=(0.011, -0.051, 0.07))
    for scene in (default, same):
        R = scene.plant.EvalBodyPoseInWorld(scene.plant.CreateDefaultContext(),
                                            scene.plant.GetBodyByName("palm")).rotation().matrix()
        np.testing.assert_allclose(R @ [0, -1, 0], [0, 0, 1], atol=1e-12)  # palm face up
        np.testing.assert_allclose(R @ [0, 0, 1], [1, 0, 0], atol=1e-12)  # fingers along +x_W (orthogonalized)
    turned = _user_hand(tmp_path, cache, palm_normal=(1, 0, 0), finger_axis=(0, 0, 1), object_in_palm=(0.1, 0, 0.07))
    R = turned.plant.EvalBodyPoseInWorld(turned.plant.CreateDefaultContext(),
                                         turned.plant.GetBodyByName("palm")).rotation().matrix()
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 0, 1], atol=1e-12)
    for kwargs, match in ((dict(palm_normal=(0, 0, 1), finger_axis=(0, 0, 2)), "parallel"),
                          (dict(palm_normal=(np.nan, 0, 1)), "palm_normal must be a finite nonzero"),
                          (dict(palm_normal=(1, 0, 0)), r"\(3,\) with palm_normal"),
                          (dict(object_in_palm=(np.nan, 0, 0)), "object_in_palm must be finite")):
        with pytest.raises(ModelError, match=match):
            _user_hand(tmp_path, cache, **kwargs)


def test_an_object_placed_inside_the_palm_is_refused(tmp_path, cache):
    """close_hand 'converged' with the sphere 49 mm inside a helper's Inspire palm (3 contacts)."""
    scene = _user_hand(tmp_path, cache, object_in_palm=(0.011, -0.005, 0.05))
    with pytest.raises(ModelError, match=r"the object starts \d+\.\d mm inside 'palm'.*object_in_palm"):
        close_hand(scene)


def test_an_object_that_is_no_name_nor_path_is_refused(cache):
    with pytest.raises(ModelError, match="object must be one of"):
        make_hand_scene("shadow_hand", object=5, cache=cache)


@pytest.mark.parametrize("setting", ["true", "auto"])
def test_inertiafromgeom_is_honoured(tmp_path, cache, setting):
    """With inertiafromgeom="true" Drake ignored the compiled inertials written into the copy (a reviewer's find:
    MuJoCo takes the palm's 0.2 kg of geoms over its <inertial mass=5>, Drake must too)."""
    import mujoco

    edits = [('<compiler angle="radian"/>', f'<compiler angle="radian" inertiafromgeom="{setting}"/>'),
             ('mass="0.3" diaginertia', 'mass="5" diaginertia')]
    scene = _user_hand(tmp_path, cache, *edits)
    compiled = mujoco.MjModel.from_xml_path(str(tmp_path / "user_hand.xml"))
    palm = mujoco.mj_name2id(compiled, mujoco.mjtObj.mjOBJ_BODY, "palm")
    assert scene.plant.GetBodyByName("palm").default_mass() == pytest.approx(compiled.body_mass[palm], rel=1e-12)


def test_simulate_keeps_a_closed_scene_and_closes_an_open_one(cache):
    """simulate(scene) closed a HandScene again from its grasp, moving the Shadow's joints by up to 0.04 rad."""
    import drake_grasp as dg

    closed_scene = make_hand_scene("shadow_hand", cache=cache)
    close_hand(closed_scene)
    q_closed = closed_scene.q0.copy()
    dg.simulate(closed_scene, duration=0.005)
    np.testing.assert_array_equal(closed_scene.q0, q_closed)
    open_scene = make_hand_scene("shadow_hand", cache=cache)
    q_open = open_scene.q0.copy()
    log = dg.simulate(open_scene, duration=0.005)
    assert np.abs(open_scene.q0 - q_open).max() > 0.1 and len(log.contact_names) >= 8



@pytest.mark.parametrize("floor", [
    '<geom name="floor" type="plane" size="1 1 0.1" pos="0 0 -0.5" contype="1" conaffinity="1"/>',
    '<geom name="floor" class="ground" size="1 1 0.1" pos="0 0 -0.5"/>'])
def test_a_floor_in_the_hand_file_is_dropped(tmp_path, cache, floor):
    """The worldbody's content is re-posed with the hand (under a mount body): a floor plane in the file
    tilted with it, and sat in the hand's weld group, filtered against every palm child."""
    defaults = '<default class="ground"><geom type="plane" contype="1" conaffinity="1"/></default>'
    scene = _user_hand(tmp_path, cache, ('<worldbody>', f'<default>{defaults}</default>\n  <worldbody>\n    {floor}'),
                       ('<pair geom1="FF_g3" geom2="MF_g3"/>',  # a pair naming the floor did not compile once dropped
                        '<pair geom1="FF_g3" geom2="MF_g3"/><pair geom1="floor" geom2="FF_g3"/>'))
    insp = scene.scene_graph.model_inspector()
    names = {insp.GetName(g).split("::")[-1] for g in insp.GetAllGeometryIds()}
    assert "floor" not in names and "palm_g" in names
    assert any("world plane geom 'floor' dropped" in c and "1 contact pair(s)" in c for c in scene.changes)


def test_an_object_pressed_into_the_palm_is_warned_of(tmp_path, cache):
    """close_hand moves only the fingers: an object placed 0.9 mm into the palm (deeper than the 0.5 mm
    floor, shallower than the refusal) 'converged' with no word, and the controller's pose regulation then
    fought a 25x-the-weight palm force (a helper's own hand)."""
    scene = _user_hand(tmp_path, cache, object_in_palm=(0.011, -0.0502, 0.07))
    with pytest.warns(UserWarning, match=r"pressed into a body the closing cannot move \(palm 0\.\d\d mm"):
        closed = close_hand(scene)
    assert closed.converged and closed.max_penetration > 5e-4
    against = _user_hand(tmp_path, cache, object_in_palm=(0.011, -0.0515, 0.07))  # against it: no warning
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        close_hand(against)
    assert not [w for w in caught if "close_hand" in str(w.message)]


WRIST_URDF = """<?xml version="1.0"?>
<robot name="wristhand">
  <link name="base"><inertial><mass value="0.2"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial></link>
  <link name="carpal"><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial></link>
  <link name="palm"><inertial><mass value="0.1"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial><collision><origin xyz="0 0 -0.005"/><geometry><box size="0.08 0.08 0.01"/></geometry></collision></link>
  <link name="finger"><inertial><mass value="0.02"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial><collision><origin xyz="0 0 0.02"/><geometry><box size="0.01 0.01 0.04"/></geometry></collision></link>
  <joint name="wrist_yaw" type="revolute"><parent link="base"/><child link="carpal"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="5"/></joint>
  <joint name="wrist_pitch" type="revolute"><parent link="carpal"/><child link="palm"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="5"/></joint>
  <joint name="knuckle" type="revolute"><parent link="palm"/><child link="finger"/><origin xyz="0.04 0 0"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1.5" effort="1"/></joint>
  <transmission name="t_yaw"><type>transmission_interface/SimpleTransmission</type><joint name="wrist_yaw"/>
    <actuator name="yaw_motor"/></transmission>
  <transmission name="t_pitch"><type>transmission_interface/SimpleTransmission</type><joint name="wrist_pitch"/>
    <actuator name="pitch_motor"/></transmission>
  <transmission name="t_knuckle"><type>transmission_interface/SimpleTransmission</type><joint name="knuckle"/>
    <actuator name="knuckle_motor"/></transmission>
</robot>
"""


def test_a_urdf_hands_wrist_joints_are_welded_or_warned_of(tmp_path, cache):
    """A URDF hand's wrist could not be named ("weld the joints in the file"; the CLI said a URDF hand
    welds its own): close_hand turned it 0.15 rad and the grasp was lost. Named, it is made fixed in the
    cached copy (transmissions dropped); unnamed, the actuated joints behind the palm are warned of."""
    path = tmp_path / "wristhand.urdf"
    path.write_text(WRIST_URDF)
    kwargs = dict(palm_body="palm", palm_normal=(0, 0, 1), finger_axis=(1, 0, 0), object="sphere",
                  object_in_palm=(0.0, 0.0, 0.05), cache=cache)
    with pytest.warns(UserWarning, match=r"actuated joints \['wrist_yaw', 'wrist_pitch'\] lie between the world"):
        loose = make_hand_scene(path, **kwargs)
    assert loose.plant.num_actuators() == 3
    welded = make_hand_scene(path, wrist_joints=["wrist_yaw", "wrist_pitch"], **kwargs)
    plant = welded.plant
    assert [plant.get_joint_actuator(a).name() for a in plant.GetJointActuatorIndices()] == ["knuckle_motor"]
    assert plant.GetJointByName("wrist_yaw").num_positions() == 0 and path.read_text() == WRIST_URDF
    closed = close_hand(welded)  # (a welded wrist joint has no dof: it froze the first finger dof, an IndexError)
    assert closed.converged and closed.num_fingers == 1
    assert closed.q[plant.GetJointByName("knuckle").position_start()] != 0.0  # the finger closed
    free = make_hand_scene(path, wrist_joints=["wrist_yaw", "wrist_pitch"], fix_wrist=False, **kwargs)
    assert free.plant.num_actuators() == 3 and free.wrist_joints == ("wrist_yaw", "wrist_pitch")
    with pytest.raises(ModelError, match=r"wrist_joints \['wrist_roll'\] are not joints of wristhand\.urdf"):
        make_hand_scene(path, wrist_joints=["wrist_roll"], **kwargs)
    follower = ('<link name="finger2"><inertial><mass value="0.02"/><inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" '
                'iyz="0" izz="1e-6"/></inertial></link><joint name="knuckle2" type="revolute"><parent link="palm"/>'
                '<child link="finger2"/><origin xyz="-0.04 0 0"/><axis xyz="0 1 0"/><limit lower="-1" upper="1.5" '
                'effort="1"/><mimic joint="wrist_pitch" multiplier="-1"/></joint></robot>')
    (tmp_path / "mimic.urdf").write_text(WRIST_URDF.replace("</robot>", follower))
    with pytest.warns(UserWarning, match=r"mimic\.urdf: joints \['knuckle2'\] followed a welded wrist joint"):
        make_hand_scene(tmp_path / "mimic.urdf", wrist_joints=["wrist_yaw", "wrist_pitch"], **kwargs)


def test_a_urdf_hand_with_inverted_limits_is_refused_before_drake(tmp_path, cache):
    """The palm route skipped the user-model route's checks: Drake's own assertion came out, naming the
    cached copy and not the joint."""
    path = tmp_path / "inverted.urdf"
    path.write_text(WRIST_URDF.replace('lower="-1" upper="1.5"', 'lower="1.5" upper="-1"'))
    with pytest.raises(ModelError, match=r"inverted\.urdf: joint 'knuckle' has lower limit 1\.5 above its upper"):
        make_hand_scene(path, palm_body="palm", palm_normal=(0, 0, 1), finger_axis=(1, 0, 0), object="sphere",
                        object_in_palm=(0.0, 0.0, 0.05), wrist_joints=["wrist_yaw", "wrist_pitch"], cache=cache)


def test_a_three_finger_hand_can_make_a_power_grasp():
    """'not a power grasp: 3 fingers touch (fewer than 4)' on a 3-finger hand touching with all three:
    the default asks for three fingers and the thumb, or every finger of a hand with fewer."""
    from drake_grasp.closing import ClosedGrasp

    def closed(num_fingers, touching):
        return ClosedGrasp(q=np.zeros(1), contacts=(), near=(), max_penetration=5e-4, hand_hand_penetration=0.0,
                           fingers_touching=tuple(f"f{k}" for k in range(touching)), palm_touching=True,
                           iterations=1, time_s=0.0, converged=True, cut_short="", num_fingers=num_fingers)

    assert closed(3, 3).is_power_grasp() and not closed(3, 2).is_power_grasp()
    assert closed(5, 3).power_grasp_misses() == ("3 fingers of the hand's 5 touch (fewer than 4)",)
    assert closed(0, 3).power_grasp_misses() == ("3 fingers touch (fewer than 4)",)  # not counted: 4
    assert closed(3, 3).power_grasp_misses(min_fingers=4) == ("3 fingers of the hand's 3 touch (fewer than 4)",)


def test_wrist_joints_must_lie_between_the_world_and_the_palm(tmp_path, cache):
    """A finger joint named as the wrist froze the finger (0 fingers touching, Problem 6 infeasible) and
    a misspelt name was kept with fix_wrist=False (an API fuzzer's finds); names are checked, a str is one
    name, duplicates are dropped."""
    path = tmp_path / "wristhand.urdf"
    path.write_text(WRIST_URDF)
    kwargs = dict(palm_body="palm", palm_normal=(0, 0, 1), finger_axis=(1, 0, 0), object="sphere",
                  object_in_palm=(0.0, 0.0, 0.05), cache=cache)
    for names, fix in ((["knuckle"], False), (["nope"], False), (["knuckle"], True)):
        with pytest.raises(ModelError, match=r"wrist_joints \['(knuckle|nope)'\]"):
            make_hand_scene(path, wrist_joints=names, fix_wrist=fix, **kwargs)
    with pytest.raises(ModelError, match="wrist_joints must be joint names"):
        make_hand_scene(path, wrist_joints=5, **kwargs)
    scene = make_hand_scene(path, wrist_joints=["wrist_yaw", "wrist_pitch", "wrist_yaw"], fix_wrist=False, **kwargs)
    assert scene.wrist_joints == ("wrist_yaw", "wrist_pitch")
    closed = close_hand(scene)
    with pytest.raises(GraspInputError, match="min_fingers must be an integer >= 1"):
        closed.power_grasp_misses(min_fingers="3")
    with pytest.raises(GraspInputError, match="max_penetration must be a number > 0"):
        closed.is_power_grasp(max_penetration=None)
