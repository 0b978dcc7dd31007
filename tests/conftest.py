"""Shared fixtures: the paper example (pure numpy) and the two built-in scenes.

Built once per test session; tests must not mutate them (plants are finalized, GraspModels
frozen; a test that needs a changed context makes its own).
"""

import pytest

from drake_grasp import decompose, optimize_forces, paper_example
from drake_grasp.contacts import grasp_from_plant
from drake_grasp.scene import make_grasp_scene


@pytest.fixture(scope="session")
def example():
    """(grasp, w_ext, subspaces) of the paper's Section VI example, mu = 1."""
    grasp, w = paper_example(mu=1.0)
    return grasp, w, decompose(grasp)


@pytest.fixture(scope="session")
def reference(example):
    """Problems 4, 5, 6 on the example with Clarabel's defaults."""
    grasp, w, sub = example
    return {p: optimize_forces(grasp, w, problem=p, subspaces=sub) for p in (4, 5, 6)}


def _scene_with_grasp(name):
    scene = make_grasp_scene(name)
    context = scene.create_context()
    return scene, context, grasp_from_plant(scene.plant, context, scene.object_body)


@pytest.fixture(scope="session")
def paper():
    """(scene, diagram context at q0, grasp) of the paper hand."""
    return _scene_with_grasp("paper_hand")


@pytest.fixture(scope="session")
def three():
    """(scene, diagram context at q0, grasp) of the three-finger hand."""
    return _scene_with_grasp("three_finger_hand")


@pytest.fixture(params=["paper", "three"])
def any_hand(request):
    return request.getfixturevalue(request.param)


@pytest.fixture(scope="session")
def paper_scene():
    """A paper-hand scene for controllers (its diagram is never built by the tests that use it)."""
    return make_grasp_scene("paper_hand")


def pytest_collection_modifyitems(config, items):
    # Notebook tests are slow by nature: `-m "not slow"` leaves them out too.
    for item in items:
        if item.path.name == "test_notebooks.py":
            item.add_marker(pytest.mark.notebook)
        if "notebook" in item.keywords:
            item.add_marker(pytest.mark.slow)



