"""The controller's per-step bases: active_internal_basis, ObjectFrameBasis, FixedDimensionBases."""

import numpy as np
import pytest

from drake_grasp import decompose, paper_example
from drake_grasp._bases import ObjectFrameBasis, active_internal_basis
from tests.grasp_cases import random_whole_hand


def test_active_internal_basis_spans_U_AI(example):
    grasp, w, sub = example
    V_AI, x0 = active_internal_basis(grasp.G, grasp.H, w)
    assert V_AI.shape == sub.V_AI.shape
    np.testing.assert_allclose(V_AI.T @ V_AI, np.eye(V_AI.shape[1]), atol=1e-12)
    np.testing.assert_allclose(V_AI @ V_AI.T, sub.V_AI @ sub.V_AI.T, atol=1e-12)
    np.testing.assert_allclose(x0, -np.linalg.pinv(grasp.G) @ w, atol=1e-12)
    V_only, none = active_internal_basis(grasp.G, grasp.H)
    assert none is None and np.allclose(V_only, V_AI)


def test_active_internal_basis_declines_rank_deficient(example):
    grasp, w, _ = example
    H = grasp.H.copy()
    H[3] = 0.0  # an actuator that moves no contact: dim U_AI < q
    assert active_internal_basis(grasp.G, H, w) is None
    G = grasp.G.copy()
    G[5] = G[4]  # rank G = 5
    assert active_internal_basis(G, grasp.H, w) is None


def _rotation(seed):
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q * np.sign(np.linalg.det(q))


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_object_frame_basis_spans_U_AI_at_any_orientation(example, seed):
    # Take the paper's G as the object-frame map G_O; at orientation R the grasp map is
    # diag(R, R) G_O, and the basis must span that grasp's U_AI with x0 = -G^+ w.
    grasp, w, _ = example
    basis = ObjectFrameBasis(grasp.G, grasp.H)
    R = _rotation(seed) if seed else np.eye(3)
    G = np.kron(np.eye(2), R) @ grasp.G
    rng = np.random.default_rng(seed)
    H = grasp.H + 0.01 * rng.normal(size=grasp.H.shape) * (grasp.H != 0)  # another hand posture
    sub = decompose(type(grasp)(G, H, grasp.mu))
    V, x0 = basis(R, H, w)
    assert V.shape == sub.V_AI.shape
    Q, _ = np.linalg.qr(V)
    np.testing.assert_allclose(Q @ Q.T, sub.V_AI @ sub.V_AI.T, atol=1e-10)  # same span
    np.testing.assert_allclose(x0, -np.linalg.pinv(G) @ w, atol=1e-12)
    np.testing.assert_allclose(G @ (x0 + V @ rng.normal(size=V.shape[1])), -w, atol=1e-12)
    assert 0.5 < np.mean(np.linalg.norm(V, axis=0)) < 2.0  # columns scaled to about unit norm


def test_object_frame_basis_rank_deficient(example):
    grasp, w, _ = example
    basis = ObjectFrameBasis(grasp.G, grasp.H)
    H = grasp.H.copy()
    H[3] = 0.0  # an actuator that moves no contact: dim U_AI < q
    assert basis.full_rank(grasp.H) and not basis.full_rank(H)
    V, _ = basis(np.eye(3), H, w)  # still spans U_AI, with a redundant (zero) column
    Q = np.linalg.svd(V, full_matrices=False)[0][:, :7]
    sub = decompose(type(grasp)(grasp.G, H, grasp.mu))
    assert sub.V_AI.shape[1] == 7
    np.testing.assert_allclose(Q @ Q.T, sub.V_AI @ sub.V_AI.T, atol=1e-10)
    G = grasp.G.copy()
    G[5] = G[4]  # rank 5
    with pytest.raises(ValueError, match="rank 6"):
        ObjectFrameBasis(G)
    with pytest.raises(ValueError, match="shape"):
        ObjectFrameBasis(grasp.G[:5])


@pytest.mark.parametrize("seed", range(3))
def test_fixed_dimension_bases_match_decompose(seed):
    from drake_grasp._bases import FixedDimensionBases

    grasp = paper_example()[0] if seed == 0 else random_whole_hand(seed)
    sub = decompose(grasp)
    bases = FixedDimensionBases(sub.rank_G, sub.dims["PO"], sub.dims["PI"])
    R, K, V_PO, V_PI = bases(grasp.G, grasp.H)
    np.testing.assert_allclose(V_PI @ V_PI.T, sub.V_PI @ sub.V_PI.T, atol=1e-9)
    np.testing.assert_allclose(V_PO @ V_PO.T, sub.V_PO @ sub.V_PO.T, atol=1e-9)
    x = np.random.default_rng(seed).normal(size=grasp.num_forces)
    for key, part in FixedDimensionBases.split(x, R, K, V_PO, V_PI).items():
        np.testing.assert_allclose(part, sub.split(x)[key], atol=1e-9)


def test_split_batch_equals_the_split_of_each_row():
    """The log's stacked split (one SVD call per stack) gives each row's FixedDimensionBases split."""
    from drake_grasp._bases import FixedDimensionBases
    from drake_grasp.example import paper_example
    from drake_grasp.subspaces import decompose

    grasp, _ = paper_example()
    sub = decompose(grasp)
    bases = FixedDimensionBases(sub.rank_G, sub.V_PO.shape[1], sub.V_PI.shape[1])
    rng = np.random.default_rng(3)
    G = grasp.G + 1e-3 * rng.standard_normal((20, *grasp.G.shape))
    H = grasp.H + 1e-3 * rng.standard_normal((20, *grasp.H.shape))
    X = rng.standard_normal((20, grasp.G.shape[1]))
    parts = bases.split_batch(X, G, H)
    for k in range(20):
        one = bases.split(X[k], *bases(G[k], H[k]))
        np.testing.assert_allclose(parts[k], [one[p] for p in ("AO", "PO", "AI", "PI")], atol=1e-12)
