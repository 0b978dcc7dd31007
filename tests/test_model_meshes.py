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
