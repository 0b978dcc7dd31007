"""The paper's example (and its k-finger generalization) and the gravity wrench."""

import numpy as np
import pytest

from drake_grasp import GraspInputError, decompose, paper_example
from drake_grasp.example import gravity_wrench, paper_geometry


@pytest.mark.parametrize("k", [3, 4, 6])
def test_k_finger_example_sizes(k):
    grasp, w = paper_example(num_fingers=k)
    assert grasp.num_contacts == 1 + 2 * k and grasp.num_actuators == 2 * k
    assert grasp.contact_names[0] == "palm" and grasp.contact_names[-1] == f"finger{k}_link2"
    sub = decompose(grasp)
    assert sub.rank_G == 6 and sum(sub.dims.values()) == 3 * grasp.num_contacts
    np.testing.assert_allclose(w, [0, 0, 0, 0, 0, -0.5 * 9.81])


def test_four_fingers_is_the_paper_hand():
    g4, _ = paper_example(num_fingers=4)
    g, _ = paper_example()
    np.testing.assert_array_equal(g4.G, g.G)
    np.testing.assert_array_equal(g4.H, g.H)
    assert paper_geometry().p_WJ.shape == (4, 2, 3)


@pytest.mark.parametrize("kwargs, match", [
    (dict(num_fingers=0), "num_fingers must be a positive integer"),
    (dict(num_fingers=2.5), "num_fingers must be a positive integer"),
    (dict(radius=-1.0), "radius must be finite and > 0"),
])
def test_example_errors(kwargs, match):
    with pytest.raises(GraspInputError, match=match):
        paper_example(**kwargs)


def test_gravity_wrench():
    w = gravity_wrench(2.0, p_BoBcm_W=(0.1, 0.0, 0.0), g=10.0)
    np.testing.assert_allclose(w, [0.0, 2.0, 0.0, 0.0, 0.0, -20.0])  # r × f = (0.1, 0, 0) × (0, 0, -20)
    with pytest.raises(GraspInputError, match="mass must be a finite number >= 0"):
        gravity_wrench(-1.0)
    with pytest.raises(GraspInputError, match="g must be a finite number >= 0"):
        gravity_wrench(1.0, g=float("nan"))
