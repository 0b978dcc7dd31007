"""Numbers must be numbers: booleans, strings and complex values are refused where a user could
pass them by mistake (float(True) is 1.0: force_closure(tol=True) flipped the verdict, a
time_step=True built a plant with a 1 s step)."""

import numpy as np
import pytest

import drake_grasp as dg
from drake_grasp.errors import GraspInputError, ModelError
from drake_grasp.example import paper_example
from drake_grasp.hands import _validate_options


@pytest.fixture(scope="module")
def example():
    return paper_example()


@pytest.mark.parametrize("call, name", [
    (lambda g, w: dg.force_closure(g, tol=True), "tol"),
    (lambda g, w: dg.optimize_forces(g, [True] * 6), "w_ext"),
    (lambda g, w: dg.optimize_forces(g, ["1"] * 6), "w_ext"),
    (lambda g, w: dg.optimize_forces(g, np.ones(6) * 1j), "w_ext"),
    (lambda g, w: dg.optimize_forces(g, w, min_normal_force=True), "min_normal_force"),
    (lambda g, w: dg.optimize_forces(g, w, mu_safety="2"), "mu_safety"),
    (lambda g, w: g.check_force("abc"), "x"),
    (lambda g, w: dg.active_wrench_resistance(g, w, [True, False, False, False, False, False]), "direction"),
])
def test_analysis_refuses_non_numbers(example, call, name):
    g, w = example
    with pytest.raises(GraspInputError, match=name):
        call(g, w)


@pytest.mark.parametrize("time_step", [True, "1e-3"])
def test_scene_time_step_must_be_a_number(time_step):
    with pytest.raises(ModelError, match="time_step"):
        dg.make_grasp_scene("paper_hand", time_step=time_step)


@pytest.mark.parametrize("bad", [dict(object_mass=True), dict(time_step=True), dict(object_size="x"),
                                 dict(object_size=[np.nan])])
def test_hand_scene_options_must_be_numbers(bad):
    options = dict(object_mass=0.1, object_size=None, time_step=1e-3)
    options.update(bad)
    with pytest.raises(ModelError, match=next(iter(bad))):
        _validate_options("sphere", **options)


def test_compliance_of_a_foreign_grasp_and_a_bad_sigma_are_named():
    scene = dg.make_grasp_scene("paper_hand")
    other = dg.make_grasp_scene("paper_hand").grasp()
    with pytest.raises(ModelError, match="not in this plant's SceneGraph"):
        dg.GraspCompliance.from_plant(scene.plant, scene.create_context(), other)
    with pytest.raises(GraspInputError, match="sigma"):
        dg.GraspCompliance.from_plant(scene.plant, scene.create_context(), scene.grasp(), sigma=0)


def test_plant_queries_name_their_arguments():
    scene = dg.make_grasp_scene("paper_hand")
    ctx = scene.create_context()
    with pytest.raises(ModelError, match="object_body must be a body of this plant"):
        dg.grasp_from_plant(scene.plant, ctx, 5)
    with pytest.raises(ModelError, match="context is neither"):
        dg.grasp_from_plant(scene.plant, None, scene.object_body)
    with pytest.raises(GraspInputError, match="distance_tol"):
        dg.grasp_from_plant(scene.plant, ctx, scene.object_body, distance_tol="a")
    with pytest.raises(ModelError, match="contacts must be a sequence"):
        dg.grasp_from_plant(scene.plant, ctx, scene.object_body, contacts=5)
    bad = dg.DeclaredContact("finger1_link1", [np.nan, 0, 0], [0, 0, 1])
    with pytest.raises(ModelError, match=r"contacts\[0\]"):
        dg.grasp_from_plant(scene.plant, ctx, scene.object_body, contacts=[bad])


def test_example_arguments_are_named():
    with pytest.raises(GraspInputError, match="tau_limit"):
        paper_example(tau_limit=-1)
    with pytest.raises(GraspInputError, match="lo must be a number"):
        dg.mu_threshold(paper_example()[0], lo=True)
    with pytest.raises(GraspInputError, match="radius"):
        dg.paper_geometry("a")
