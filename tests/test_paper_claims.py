"""Two places where the paper's wording needs a condition the README states (an audit's findings)."""

import numpy as np
import pytest
import scipy.linalg

import drake_grasp as dg
from drake_grasp.example import paper_example


@pytest.fixture(scope="module")
def example():
    return paper_example()


def test_the_strict_active_internal_subspace_has_no_palm_force(example):
    """Strict U_AI = Ker G ∩ Ker H^⊥: H's palm columns are 0, so every vector of it has a zero palm
    force and Proposition 2 (every normal > 0) cannot hold; the spanning U_AI gives margin 0.254."""
    g, _ = example
    ker_G = scipy.linalg.null_space(g.G)
    row_H = scipy.linalg.orth(g.H.T)
    # Ker G ∩ Ker H^⊥ = Ker G ∩ range(H^T): z with ker_G a = row_H b
    both = scipy.linalg.null_space(np.hstack([ker_G, -row_H]))
    strict = ker_G @ both[: ker_G.shape[1]]
    assert strict.shape[1] == dg.decompose(g).strict_dims["AI"] == 3
    np.testing.assert_allclose(strict[:3], 0.0, atol=1e-12)  # the palm's (t1, t2, n) rows
    assert dg.active_force_closure(g).margin == pytest.approx(0.2543, abs=1e-3)


def test_problem5_drives_the_passive_internal_force_to_zero_only_above_a_weight_ratio(example):
    """The norm penalty is exact: x_PI = 0 only when W2/W1 exceeds the multiplier of V_PI^T x = 0 in
    Problem 6 (0.580 here); below it Problem 5 trades passive internal force for torque."""
    g, w = example
    p6 = dg.optimize_forces(g, w, problem=6)
    low = dg.optimize_forces(g, w, problem=5, weights=(1.0, 0.5))
    high = dg.optimize_forces(g, w, problem=5, weights=(1.0, 0.7))
    assert np.linalg.norm(low.parts["PI"]) > 0.3 and np.linalg.norm(low.tau) < 0.03
    assert np.linalg.norm(high.parts["PI"]) < 1e-6
    assert np.linalg.norm(high.tau) == pytest.approx(np.linalg.norm(p6.tau), rel=1e-5)
