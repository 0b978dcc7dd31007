"""ContactTracker and ContactSet on the paper hand's geometry (hand-object pairs only)."""

import copy

import numpy as np
import pytest

from drake_grasp.errors import GraspInputError
from drake_grasp.tracking import ContactSet, ContactTracker


@pytest.fixture(scope="module")
def setup(paper):
    scene, _, grasp = paper
    return scene, grasp


def _plant_context(scene, dz=0.0, dx=0.0):
    context = scene.create_context()
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    q = np.array(scene.q0)
    q[12] += dx
    q[14] += dz
    scene.plant.SetPositions(plant_context, q)
    return context, plant_context


def test_contact_set_is_immutable_state(setup):
    _, grasp = setup
    cs = ContactSet(grasp.contacts)
    assert cs.names == grasp.contact_names and len(cs) == 9
    assert copy.deepcopy(cs) is cs and copy.copy(cs) is cs
    assert "palm" in repr(cs)


@pytest.mark.parametrize("kwargs, match", [(dict(add_distance=-1.0), "add_distance"),
                                           (dict(drop_distance="abc"), "drop_distance"),
                                           (dict(add_distance=1e-3, drop_distance=1e-4), "must be <=")])
def test_bad_distances_are_named(setup, kwargs, match):
    scene, _ = setup
    with pytest.raises(GraspInputError, match=match):
        ContactTracker(scene.plant, scene.object_body, **kwargs)


def test_set_unchanged_at_the_grasp(setup):
    scene, grasp = setup
    tracker = ContactTracker(scene.plant, scene.object_body, add_distance=1e-7, drop_distance=2e-6)
    _, plant_context = _plant_context(scene)
    found = tracker.find(plant_context)
    assert {c.name for c in found} == set(grasp.contact_names)
    assert tracker.next_set(ContactSet(grasp.contacts), found) is None


def test_separated_contacts_drop_and_return(setup):
    scene, grasp = setup
    tracker = ContactTracker(scene.plant, scene.object_body, add_distance=1e-7, drop_distance=2e-6)
    nominal = ContactSet(grasp.contacts)
    _, plant_context = _plant_context(scene, dz=1e-3)  # lifted 1 mm: the palm and link-1 pads separate
    dropped = tracker.next_set(nominal, tracker.find(plant_context))
    assert dropped is not None and "palm" not in dropped.names and len(dropped) < 9
    _, plant_context = _plant_context(scene)
    back = tracker.next_set(dropped, tracker.find(plant_context))
    assert back is not None and set(back.names) == set(grasp.contact_names)


def test_hysteresis(setup):
    scene, grasp = setup
    tracker = ContactTracker(scene.plant, scene.object_body, add_distance=1e-7, drop_distance=2e-3)
    nominal = ContactSet(grasp.contacts)
    _, plant_context = _plant_context(scene, dz=1e-3)
    found = tracker.find(plant_context)
    assert tracker.next_set(nominal, found) is None  # within the drop distance: kept
    without_palm = ContactSet([c for c in grasp.contacts if c.name != "palm"])
    assert tracker.next_set(without_palm, found) is None  # beyond the add distance: does not join


def test_track_from_the_query_equals_find_and_next_set(setup):
    """The controller's path (distances only, contacts made on a change) gives the same sets and
    the same contacts as find + next_set, over random hand and object displacements."""
    scene, grasp = setup
    tracker = ContactTracker(scene.plant, scene.object_body, add_distance=1e-7, drop_distance=2e-6)
    rng = np.random.default_rng(3)
    sets, changes = [ContactSet(grasp.contacts)], 0
    for _ in range(40):
        _, plant_context = _plant_context(scene, dz=rng.choice([0.0, 3e-4, -1e-4]), dx=rng.choice([0.0, 2e-4]))
        q = scene.plant.GetPositions(plant_context)
        q[:8] += rng.normal(0.0, 1e-3, 8) * (rng.random(8) < 0.3)
        scene.plant.SetPositions(plant_context, q)
        current = sets[rng.integers(len(sets))]
        expected = tracker.next_set(current, tracker.find(plant_context))
        query = scene.plant.get_geometry_query_input_port().Eval(plant_context)
        got = tracker.track(query, plant_context, current)
        assert (got is None) == (expected is None)
        if expected is not None:
            changes += 1
            sets.append(got)
            assert got.names == expected.names
            for a, b in zip(got.contacts, expected.contacts, strict=True):
                for field in ("name", "body_index", "p_WC", "n_W", "R_WC", "p_BC", "n_B", "p_OC", "R_OC", "distance",
                              "mu", "hand_geometry", "object_geometry"):
                    np.testing.assert_array_equal(getattr(a, field), getattr(b, field))
    assert changes >= 5  # the comparison saw set changes, not only unchanged sets
