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
