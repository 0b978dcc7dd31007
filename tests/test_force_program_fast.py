"""ForceProgram(fast=True) gives the default solve's answer (within the stated tolerance)."""

import numpy as np
import pytest

from drake_grasp import decompose, paper_example
from drake_grasp.programs import ForceProgram


@pytest.fixture(scope="module")
def example():
    grasp, w = paper_example(mu=1.0)
    return grasp, w, decompose(grasp)


@pytest.mark.parametrize("problem", [4, 5, 6])
@pytest.mark.parametrize("min_normal_force", [0.0, 0.5])
def test_fast_equals_default(example, problem, min_normal_force):
    grasp, w, sub = example
    kw = dict(problem=problem, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1],
              min_normal_force=min_normal_force)
    ref, fast = ForceProgram(9, 8, **kw), ForceProgram(9, 8, fast=True, **kw)
    rng = np.random.default_rng(1)
    for _ in range(5):
        w_k = w + np.concatenate([rng.uniform(-0.02, 0.02, 3), rng.uniform(-1, 1, 3)])
        for fp in (ref, fast):
            fp.update(grasp.G, grasp.H, w_k, sub.V_PI, grasp.tau_min, grasp.tau_max)
        x0, ok0, _, _ = ref.solve()
        x1, ok1, _, _ = fast.solve()
        assert ok0 and ok1
        c0, c1 = ref.cost_at(x0), fast.cost_at(x1)
        assert abs(c1 - c0) <= 1e-5 * c0 + 1e-6  # Problem 4's optimum is ~0 N·m
        if problem != 4:  # Problem 4's optimum is not unique (passive internal force)
            np.testing.assert_allclose(x1, x0, atol=2e-3)
        assert np.max(np.abs(grasp.G @ x1 + w_k)) < 1e-6
        assert np.min(x1[2::3]) >= min_normal_force - 1e-6  # a guard row, applied when violated
    assert fast.build_count == 1
    if problem != 4 and min_normal_force == 0:  # Problem 4 (degenerate optimum) may need the
        assert fast.fallback_count == 0  # default-settings retry; n >= 0.5 binds here: re-solves


def test_fast_falls_back_when_a_torque_limit_binds(example):
    grasp, w, sub = example
    kw = dict(problem=6, mu=grasp.mu, num_passive_internal=sub.V_PI.shape[1])
    ref, fast = ForceProgram(9, 8, **kw), ForceProgram(9, 8, fast=True, **kw)
    offset = np.zeros(8)
    offset[2] = 1.97  # 0.03 N·m of headroom on one joint: the torque-free optimum (0.098 N·m) violates it
    for fp in (ref, fast):
        fp.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max, tau_offset=offset)
    x0, ok0, _, _ = ref.solve()
    x1, ok1, _, _ = fast.solve()
    assert ok0 == ok1
    assert fast.fallback_count == 1  # found only by re-solving with the torque rows
    if ok0:
        assert np.all(grasp.H @ x1 + offset <= grasp.tau_max + 1e-6)
        np.testing.assert_allclose(fast.cost_at(x1), ref.cost_at(x0), rtol=1e-5)
    # The rows stay in for GUARD_ROWS_HOLD solves (one solve a step at the limits), then go out;
    # either way the unconstrained step's answer is the default one.
    fast.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    ref.update(grasp.G, grasp.H, w, sub.V_PI, grasp.tau_min, grasp.tau_max)
    x_ref, _, _, _ = ref.solve()
    for k in range(ForceProgram.GUARD_ROWS_HOLD + 2):
        assert fast.rows_hold == max(ForceProgram.GUARD_ROWS_HOLD - k, 0)
        x2, ok2, _, _ = fast.solve()
        assert ok2 and fast.fallback_count == 1
        np.testing.assert_allclose(fast.cost_at(x2), ref.cost_at(x_ref), rtol=1e-5)
