"""Result records compare, copy and pickle as a user expects (arrays by value, plant grasps to workers)."""

import copy
import pickle

import numpy as np
import pytest

import drake_grasp as dg
from drake_grasp.example import paper_example
from drake_grasp.scene import make_grasp_scene


@pytest.fixture(scope="module")
def plant_grasp():
    scene = make_grasp_scene("paper_hand")
    return scene.grasp(), scene.object_weight()


def test_a_plant_grasp_pickles_without_its_geometry_ids(plant_grasp):
    """Its Contacts carry pydrake GeometryIds, which do not pickle: batch workers got a raw TypeError."""
    g, _ = plant_grasp
    assert g.contacts[0].hand_geometry is not None
    back = pickle.loads(pickle.dumps(g))
    assert back == g and back.contacts[0].hand_geometry is None and back.contacts[0].object_geometry is None
    assert back.contacts == g.contacts  # geometry ids are not compared
    assert not back.G.flags.writeable  # checked and read-only, as any GraspModel
    deep = copy.deepcopy(g)
    assert deep == g and deep.contacts[0].hand_geometry == g.contacts[0].hand_geometry  # copies keep them
    assert copy.copy(g.contacts[1]).hand_geometry == g.contacts[1].hand_geometry


def test_batch_workers_take_plant_grasps(plant_grasp):
    g, w = plant_grasp
    summary = dg.evaluate_grasps([g] * 3, w_ext=w, workers=2, chunk_size=1, progress=False)
    assert summary["num"] == 3 and summary["errors"] == 0


def test_results_compare_by_value():
    g, w = paper_example()
    a, b = dg.optimize_forces(g, w), dg.optimize_forces(g, w)
    assert a == b  # arrays by value, wall-clock times not compared
    assert dg.decompose(g) == dg.decompose(g)
    assert dg.force_closure(g) == dg.force_closure(g)
    q = dg.grasp_quality(g, linf=False)
    assert np.isnan(q.volume_linf) and q == dg.grasp_quality(g, linf=False)  # NaN where both are NaN
    assert a != dg.optimize_forces(g, w, problem=4)
    with pytest.raises(TypeError, match="unhashable"):
        hash(a)


def test_reprs_summarize_instead_of_dumping_arrays():
    g, _ = paper_example()
    text = repr(g)
    assert len(text) < 200 and "9 contacts" in text and "8 actuators" in text and "-2..2 N·m" in text
    c = dg.GraspCompliance.from_grasp(g, k_normal=1e5)
    assert len(repr(c)) < 200 and "k_normal 100000..100000 N/m" in repr(c)


def test_equal_diagnostics_compare_equal_and_hashable_records_stay_hashable():
    """GraspDiagnostics.parts is a lazy Mapping, not a dict: two identical steps compared unequal; and
    a DeclaredContact of tuples was hashable before the array-aware equality, and must stay so."""
    from drake_grasp.controller import WholeHandGraspController
    from tests.controller_steps import step

    scene = make_grasp_scene("paper_hand")
    c = WholeHandGraspController(scene.plant, scene.object_body, scene_graph=scene.scene_graph)
    x = scene.plant.GetPositionsAndVelocities(scene.plant.CreateDefaultContext())
    _, a, _ = step(c, x)
    _, b, _ = step(c, x)
    assert not isinstance(a.parts, dict) and a == b
    d = dg.DeclaredContact("palm", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))
    assert len({d, dg.DeclaredContact("palm", (0.0, 0.0, 0.0), (0.0, 0.0, 1.0))}) == 1
