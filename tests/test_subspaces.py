"""The four subspaces: identities on the paper example and on seeded random grasps."""

import numpy as np
import pytest

from drake_grasp import decompose, paper_example
from tests.grasp_cases import fingertip_grasp, random_whole_hand


def _check_identities(grasp, sub):
    m = grasp.num_forces
    B = np.hstack([sub.V_AO, sub.V_PO, sub.V_AI, sub.V_PI])
    assert B.shape == (m, m), "the four subspaces must span R^{3n}"
    np.testing.assert_allclose(B.T @ B, np.eye(m), atol=1e-10)  # orthonormal, mutually orthogonal
    scale_G, scale_H = np.linalg.norm(grasp.G, 2), max(np.linalg.norm(grasp.H, 2), 1e-300)
    np.testing.assert_allclose(grasp.G @ sub.V_AI / scale_G, 0, atol=1e-10)
    np.testing.assert_allclose(grasp.G @ sub.V_PI / scale_G, 0, atol=1e-10)
    np.testing.assert_allclose(grasp.H @ sub.V_PI / scale_H, 0, atol=1e-10)
    np.testing.assert_allclose(grasp.H @ sub.V_PO / scale_H, 0, atol=1e-10)
    # V_AO and V_PO lie in Ker G^⊥; V_AI has no component in Ker H (relative to V_PI).
    np.testing.assert_allclose(sub.V_G.T @ sub.V_AO, 0, atol=1e-10)
    np.testing.assert_allclose(sub.V_G.T @ sub.V_PO, 0, atol=1e-10)
    assert sub.V_AI.shape[1] + sub.V_PI.shape[1] == m - sub.rank_G
    assert sub.V_PO.shape[1] + sub.V_PI.shape[1] <= m - sub.rank_H
    # The strict (paper's literal) dimensions never exceed the spanning ones.
    for k in ("AO", "PO", "AI", "PI"):
        assert sub.strict_dims[k] <= sub.dims[k]


def test_paper_example_dimensions():
    grasp, _ = paper_example()
    sub = decompose(grasp)
    _check_identities(grasp, sub)
    assert sub.rank_G == 6 and sub.rank_H == 8
    assert sub.V_AI.shape == (27, 8) and sub.V_PI.shape == (27, 13)  # as the paper reports
    assert sub.dims == {"AO": 5, "PO": 1, "AI": 8, "PI": 13}
    # The paper's literal intersections do not span: 0 + 1 + 3 + 13 = 17 of 27.
    assert sub.strict_dims == {"AO": 0, "PO": 1, "AI": 3, "PI": 13}
    assert not sub.commuting
    # 21 + 19 - 27 = 13 angles are zero (the intersection), the rest are strictly between.
    angles = sub.principal_angles
    assert np.sum(angles < 1e-6) == 13 and angles.max() <= np.pi / 2 + 1e-12


def test_split_reassembles_and_is_orthogonal():
    grasp, w = paper_example()
    sub = decompose(grasp)
    x = np.random.default_rng(3).normal(size=27)
    parts = sub.split(x)
    np.testing.assert_allclose(sum(parts.values()), x, atol=1e-12)
    np.testing.assert_allclose(sum(np.linalg.norm(p) ** 2 for p in parts.values()), x @ x, rtol=1e-12)
    # The object force x0 = -G^+ w has no internal part.
    p0 = sub.split(grasp.object_force(w))
    assert np.linalg.norm(p0["AI"]) < 1e-12 and np.linalg.norm(p0["PI"]) < 1e-12
    with pytest.raises(ValueError, match=r"x must have shape \(27,\)"):
        sub.split(np.zeros(5))


@pytest.mark.parametrize("seed", range(8))
def test_random_whole_hand_identities(seed):
    grasp = random_whole_hand(seed, fingers=2 + seed % 3, links=2 + seed % 2)
    _check_identities(grasp, decompose(grasp))


def test_fingertip_grasp_has_no_passive_forces():
    grasp = fingertip_grasp()
    sub = decompose(grasp)
    _check_identities(grasp, sub)
    assert sub.dims["PI"] == 0 and sub.dims["PO"] == 0
    assert sub.commuting  # Ker H = {0}: the strict definition spans too


def test_no_actuators_means_everything_passive():
    grasp = random_whole_hand(0).__class__(random_whole_hand(0).G, np.zeros((0, 30)), 0.5)
    sub = decompose(grasp)
    assert sub.dims["AI"] == 0 and sub.dims["AO"] == 0 and sub.dims["PI"] == 24 and sub.dims["PO"] == 6


def test_rtol_too_large_for_the_intersections_is_refused():
    """At rtol = 0.1 (accepted before) the intersections' sine tolerance 1.0 made PI 24 of 27 on the paper example."""
    from drake_grasp.errors import GraspInputError

    grasp, _ = paper_example()
    for rtol in (0.05, 0.1, 0.0, float("nan")):
        with pytest.raises(GraspInputError, match=r"rtol must be in \(0, 1e-3\]"):
            decompose(grasp, rtol=rtol)
    assert decompose(grasp, rtol=1e-3).dims == decompose(grasp).dims
