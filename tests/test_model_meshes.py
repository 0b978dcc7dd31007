"""A URDF hand with STL meshes, as third-party URDF hands ship them: converted into the cache, same answers."""

import re

import numpy as np
import pytest

pytest.importorskip("trimesh")

import trimesh  # noqa: E402

import drake_grasp as dg  # noqa: E402
from drake_grasp.errors import ModelError  # noqa: E402
from drake_grasp.scene import BUILTIN_MODELS, models_dir  # noqa: E402


def _stl_hand(tmp_path):
    """The three-finger hand with every box collision (and visual) as an STL mesh of the same box."""
    text = (models_dir() / "three_finger_hand.urdf").read_text()
    sizes = sorted(set(re.findall(r'<box size="([^"]+)"/>', text)))
    (tmp_path / "meshes").mkdir(parents=True)
    for k, size in enumerate(sizes):
        trimesh.creation.box(extents=[float(v) for v in size.split()]).export(tmp_path / "meshes" / f"box{k}.stl")
        text = text.replace(f'<box size="{size}"/>', f'<mesh filename="meshes/box{k}.stl"/>')
    (tmp_path / "hand.urdf").write_text(text)
    return tmp_path / "hand.urdf", len(sizes)


def _distances(scene):
    ctx = scene.create_context()
    pc = scene.plant.GetMyContextFromRoot(ctx)
    query = scene.plant.get_geometry_query_input_port().Eval(pc)
    inspector = query.inspector()
    obj = scene.plant.GetCollisionGeometriesForBody(scene.object_body)[0]
    out = {}
    for gid in inspector.GetAllGeometryIds():
        name = inspector.GetName(gid)
        if name.endswith("_collision") and gid != obj:
            out[name.split("::")[-1]] = query.ComputeSignedDistancePairClosestPoints(gid, obj).distance
    return out


def test_an_stl_urdf_hand_loads_and_analyses_as_its_box_twin(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path, converted = _stl_hand(tmp_path / "model")
    builtin = BUILTIN_MODELS["three_finger_hand"]
    cylinder = models_dir() / "cylinder_object.sdf"
    stl = dg.make_grasp_scene(path, object_body="cylinder", object_model=cylinder, q0=dict(builtin.q0_joints))
    boxes = dg.make_grasp_scene("three_finger_hand")
    assert len(list((tmp_path / "cache" / "meshes").glob("*.obj"))) == converted
    assert not list((tmp_path / "model").glob("*.obj")) and not list((tmp_path / "model" / "meshes").glob("*.obj"))
    a, b = stl.grasp(), boxes.grasp()
    assert a.contact_names == b.contact_names
    np.testing.assert_allclose(a.G, b.G, atol=1e-9)
    np.testing.assert_allclose(a.H, b.H, atol=1e-9)
    da, db = _distances(stl), _distances(boxes)
    assert da.keys() == db.keys() and len(da) >= 9
    for name in da:  # the converted box is the box (Drake collides a mesh's convex hull)
        assert da[name] == pytest.approx(db[name], abs=1e-7), name


def test_a_missing_stl_mesh_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path, _ = _stl_hand(tmp_path / "model")
    (tmp_path / "model" / "meshes" / "box0.stl").unlink()
    with pytest.raises(ModelError, match="box0.stl"):
        dg.make_grasp_scene(path, object_body="cylinder", object_model=models_dir() / "cylinder_object.sdf")


_TINY = '''<?xml version="1.0"?>
<robot name="tiny">
  <link name="palm"><inertial><mass value="0.1"/><inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/>
    </inertial><collision><geometry><box size="0.1 0.1 0.01"/></geometry></collision></link>
  <link name="finger"><inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
    </inertial><collision><origin xyz="0 0 0.03"/><geometry><mesh filename="link.stl"/></geometry></collision></link>
  <joint name="weld" type="fixed"><parent link="world"/><child link="palm"/></joint>
  <joint name="j" type="revolute"><parent link="palm"/><child link="finger"/><origin xyz="0.03 0 0.005" rpy="0 -0.4 0"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <transmission name="t"><type>transmission_interface/SimpleTransmission</type>
    <joint name="j"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m"><mechanicalReduction>1</mechanicalReduction></actuator></transmission>
</robot>'''
_BALL = '''<?xml version="1.0"?><sdf version="1.7"><model name="ball"><link name="ball"><inertial><mass>0.1</mass>
<inertia><ixx>1e-5</ixx><iyy>1e-5</iyy><izz>1e-5</izz><ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
<collision name="c"><geometry><sphere><radius>0.03</radius></sphere></geometry></collision></link></model></sdf>'''


def test_a_mesh_touching_a_sphere_gets_the_spheres_normal(tmp_path, monkeypatch):
    """At exact tangency Drake's mesh (GJK) normal was off by 31.5° here (36° on a user's STL hand):
    the contact normal is now the object's surface normal there."""
    import drake_grasp.proximity as proximity

    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    trimesh.creation.box(extents=(0.02, 0.02, 0.06)).export(tmp_path / "link.stl")
    (tmp_path / "tiny.urdf").write_text(_TINY)
    (tmp_path / "ball.sdf").write_text(_BALL)
    tilt = -0.4
    R = np.array([[np.cos(tilt), 0, np.sin(tilt)], [0, 1, 0], [-np.sin(tilt), 0, np.cos(tilt)]])
    n_out = R @ np.array([-1.0, 0.0, 0.0])  # the finger face's outward normal, into the ball
    centre = np.array([0.03, 0.0, 0.005]) + R @ np.array([-0.01, 0.0, 0.03]) + 0.03 * n_out

    def finger_normal():
        scene = dg.make_grasp_scene(tmp_path / "tiny.urdf", object_body="ball", object_model=tmp_path / "ball.sdf")
        q = scene.plant.GetDefaultPositions()
        q[1:5], q[5:8] = [1.0, 0.0, 0.0, 0.0], centre
        ctx = scene.create_context()
        scene.plant.SetPositions(scene.plant.GetMyMutableContextFromRoot(ctx), q)
        (c,) = [c for c in dg.find_contacts(scene.plant, ctx, scene.object_body) if c.body_name == "finger"]
        assert abs(c.distance) < 1e-6
        return np.degrees(np.arccos(np.clip(c.n_W @ n_out, -1.0, 1.0)))

    assert finger_normal() < 0.1
    monkeypatch.setattr(proximity, "TANGENT_DISTANCE", -1.0)  # Drake's own normal: what users got before
    assert finger_normal() > 10.0


def _mimic_hand(tmp_path):
    """The STL three-finger hand as a user's package: finger i's distal joint a <mimic> of its middle one
    (no transmission of its own), one mesh named by package://tfh/..., a package.xml beside the file."""
    path, _ = _stl_hand(tmp_path)
    text = path.read_text()
    for i in (1, 2, 3):
        joint = f'<joint name="finger{i}_joint3" type="revolute">'
        text = text.replace(joint, joint + f'\n    <mimic joint="finger{i}_joint2" multiplier="1"/>')
        text = re.sub(rf'  <transmission name="finger{i}_joint3_transmission">.*?</transmission>\n', "", text,
                      flags=re.S)
    text = text.replace('filename="meshes/box0.stl"', 'filename="package://tfh/meshes/box0.stl"', 1)
    path.write_text(text)
    (tmp_path / "package.xml").write_text('<?xml version="1.0"?><package format="2"><name>tfh</name>'
                                          "<version>0.0.1</version><description>test</description>"
                                          "<maintainer email='a@b.c'>a</maintainer><license>MIT</license></package>")
    return path


def test_a_user_urdf_with_mimic_joints_analyses_coupled(tmp_path, monkeypatch, capsys):
    """The <mimic> was lost on make_grasp_scene's route: H treated each distal joint as welded."""
    from drake_grasp.cli import main
    from drake_grasp.couplings import coupled_grasp

    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path = _mimic_hand(tmp_path / "model")
    q0 = {k: v for k, v in BUILTIN_MODELS["three_finger_hand"].q0_joints.items() if not k.endswith("joint3")}
    scene = dg.make_grasp_scene(path, object_body="cylinder", object_model=models_dir() / "cylinder_object.sdf",
                                q0=q0)
    assert [(c.joint0, c.joint1, c.ratio, c.source) for c in scene.couplings] == [
        (f"finger{i}_joint3", f"finger{i}_joint2", 1.0, "urdf mimic") for i in (1, 2, 3)]
    coupled, plain = scene.grasp(), scene.grasp(coupled=False)
    cg = coupled_grasp(scene.plant, scene.create_context(), scene.object_body, couplings=scene.couplings)
    np.testing.assert_allclose(coupled.H, cg.grasp.H, atol=1e-12)
    assert coupled.H.shape == plain.H.shape == (6, 3 * coupled.num_contacts)
    assert scene.grasp(distance_tol=1e-2).num_contacts >= coupled.num_contacts  # beyond coupled_grasp's near band
    assert np.abs(coupled.H - plain.H).max() > 1e-3  # the middle joints' rows gain the distal rows
    code = main(["analyze", str(path), "--object", "cylinder", "--object-model",
                 str(models_dir() / "cylinder_object.sdf"), "--q0",
                 ",".join(f"{k}={v}" for k, v in q0.items())])
    out = capsys.readouterr().out
    assert code == 0 and "couplings: finger1_joint3 = 1 finger1_joint2 (urdf mimic)" in out


def test_a_user_urdf_hand_closes_with_stl_meshes_and_a_joint_mapping(tmp_path, monkeypatch):
    """The palm_body route (make_hand_scene: closing, couplings) refused STL meshes, and a q0 mapping."""
    from drake_grasp.hands import make_hand_scene

    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path = _mimic_hand(tmp_path / "model")
    scene = make_hand_scene(path, palm_body="palm", object=models_dir() / "cylinder_object.sdf",
                            object_body="cylinder", q0={"finger1_joint1": 0.25})
    assert len(scene.couplings) == 3 and scene.q0[0] == pytest.approx(0.25)


def test_zero_effort_joints_are_named(tmp_path, monkeypatch):
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path, _ = _stl_hand(tmp_path / "model")
    path.write_text(path.read_text().replace('<limit lower="-0.6" upper="1.6" effort="2"',
                                             '<limit lower="-0.6" upper="1.6" effort="0"', 1))
    with pytest.warns(UserWarning, match=r"joints \['finger1_joint\d'\] have a transmission but effort limit 0"):
        dg.make_grasp_scene(path, object_body="cylinder", object_model=models_dir() / "cylinder_object.sdf")


def test_a_package_url_hand_keeps_its_mimic_joints(tmp_path, monkeypatch):
    """A hand named by package:// skipped the mimic reading (and the file's checks): H uncoupled."""
    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path = _mimic_hand(tmp_path / "model")
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(path.parent))
    q0 = {k: v for k, v in BUILTIN_MODELS["three_finger_hand"].q0_joints.items() if not k.endswith("joint3")}
    scene = dg.make_grasp_scene(f"package://tfh/{path.name}", object_body="cylinder",
                                object_model=models_dir() / "cylinder_object.sdf", q0=q0)
    assert [(c.joint0, c.joint1) for c in scene.couplings] == [(f"finger{i}_joint3", f"finger{i}_joint2")
                                                               for i in (1, 2, 3)]
    with pytest.raises(dg.ModelError, match="nowhere"):
        dg.make_grasp_scene("package://nowhere/hand.urdf", object_body="cylinder")


@pytest.mark.parametrize("declared", [True, False])
def test_drake_elements_survive_the_mesh_conversion(tmp_path, monkeypatch, declared):
    """A <drake:collision_filter_group> in a URDF whose meshes are converted reaches Drake's parser (the copy had
    renamed drake: to ns0:, and Drake dropped the filter); Drake reads drake: undeclared too, so must the copy."""
    from drake_grasp.model_meshes import prepare_model_file

    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path, _ = _stl_hand(tmp_path / "model")
    text = path.read_text()
    links = ["palm", "finger1_link2"]  # not adjacent: Drake alone does not filter them
    group = ('<drake:collision_filter_group name="quiet">' + "".join(f'<drake:member link="{n}"/>' for n in links[:2])
             + '<drake:ignored_collision_filter_group name="quiet"/></drake:collision_filter_group>')
    text = text.replace("</robot>", group + "</robot>")
    assert 'xmlns:drake="http://drake.mit.edu"' in text
    if not declared:
        text = text.replace(' xmlns:drake="http://drake.mit.edu"', "")
    path.write_text(text)
    copy = prepare_model_file(path)
    assert copy != path and "<drake:collision_filter_group" in copy.read_text() and "ns0:" not in copy.read_text()
    from pydrake.all import AddMultibodyPlantSceneGraph, DiagramBuilder, Parser

    plant, sg = AddMultibodyPlantSceneGraph(DiagramBuilder(), 1e-3)
    Parser(plant).AddModels(str(copy))
    plant.Finalize()
    a, b = (plant.GetCollisionGeometriesForBody(plant.GetBodyByName(n))[0] for n in links[:2])
    assert sg.model_inspector().CollisionFiltered(a, b)


def test_a_latin1_urdf_is_still_converted(tmp_path, monkeypatch):
    """A file in its declared non-UTF-8 encoding was returned as it was (its STL meshes unconverted): the review."""
    from drake_grasp.model_meshes import prepare_model_file

    monkeypatch.setenv("DRAKE_GRASP_CACHE", str(tmp_path / "cache"))
    path, _ = _stl_hand(tmp_path / "model")
    text = path.read_text()
    text = '<?xml version="1.0" encoding="ISO-8859-1"?>\n<!-- main d\u00e9pos\u00e9e -->\n' + text.split("?>", 1)[-1]
    path.write_bytes(text.encode("latin-1"))
    copy = prepare_model_file(path)
    assert copy != path and ".stl" not in copy.read_text(encoding="latin-1")
