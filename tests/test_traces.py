"""Tests of drake_grasp.traces: the iteration traces (the paper's Figs. 5-7) and the reduced Problem 6."""

from __future__ import annotations

import json

import numpy as np
import pytest

from drake_grasp import decompose, optimize_forces, paper_example
from drake_grasp.solvers import available_solvers
from drake_grasp.traces import iteration_trace, solve_problem6_reduced

pytestmark = pytest.mark.skipif("clarabel" not in available_solvers(), reason="Clarabel not available")


@pytest.fixture(scope="module")
def example():
    grasp, w = paper_example(1.0)
    return grasp, w, decompose(grasp)


@pytest.fixture(scope="module")
def traces(example):
    grasp, w, sub = example
    return {str(p): iteration_trace(grasp, w, p, subspaces=sub) for p in (4, 5, 6, "6z")}


@pytest.mark.parametrize("key", ["4", "5", "6", "6z"])
def test_trace_replays_the_full_solve(traces, key):
    t = traces[key]
    assert t.iterations[0] == 0 and t.iterations[-1] == t.converged_iterations
    assert len(t.cost) == t.converged_iterations + 1
    # the capped solve at K is the uncapped solve (Clarabel is deterministic)
    assert t.replay_error <= 1e-9
    np.testing.assert_allclose(t.cost[-1], t.final_cost, rtol=1e-9, atol=1e-12)
    assert t.statuses[0] == "kIterationLimit" and t.statuses[-1] == "kSolutionFound"


@pytest.mark.parametrize("key", ["4", "5", "6", "6z"])
def test_trace_converges_monotonically_at_the_end(traces, key):
    t = traces[key]
    gap = np.abs(t.cost - t.final_cost)
    tail = gap[-5:]
    # the last iterates approach the optimum (interior-point iterates early on need not)
    assert np.all(np.diff(tail) <= 1e-9 + 1e-6 * abs(t.final_cost)), tail
    assert gap[-1] <= 1e-8 * max(1.0, abs(t.final_cost))
    assert gap[0] > gap[-1]
    # iterates start outside the cones and end inside
    assert t.feasible()[-1]
    assert t.cone_violation[0] > 1e-3
    # equilibrium holds along the way in this formulation (G x = -w is a zero cone)
    assert np.max(t.equilibrium_residual) < 1e-9


def test_passive_internal_force_traces(traces):
    p4, p5, p6 = traces["4"], traces["5"], traces["6"]
    assert p4.passive_internal_norm[-1] > 1.0  # Fig. 6a: large (4.23 N measured)
    np.testing.assert_allclose(p4.passive_internal_norm[-1], 4.2336, atol=5e-3)
    assert p5.passive_internal_norm[-1] < 1e-9  # Fig. 6b: ~0
    assert np.max(p6.passive_internal_norm) < 1e-9  # V_PI^T x = 0 holds at every iterate
    np.testing.assert_allclose(p5.final_cost, p6.final_cost, rtol=1e-6)
    np.testing.assert_allclose(traces["6z"].final_cost, p6.final_cost, rtol=1e-6)


def test_reduced_problem6_matches_and_has_fewer_variables(example):
    grasp, w, sub = example
    red = solve_problem6_reduced(grasp, w, subspaces=sub)
    full = optimize_forces(grasp, w, problem=6, subspaces=sub)
    assert red["success"] and full.success
    assert red["num_variables"] == sub.dims["AI"] + 1
    np.testing.assert_allclose(red["cost"], full.cost, rtol=1e-6)
    np.testing.assert_allclose(red["x"], full.x, atol=1e-5)
    np.testing.assert_allclose(grasp.G @ red["x"] + w, 0.0, atol=1e-9)


def test_trace_rejects_bad_problem(example):
    grasp, w, sub = example
    with pytest.raises(ValueError, match="problem must be 4, 5, 6 or '6z'"):
        iteration_trace(grasp, w, 7, subspaces=sub)


def test_trace_max_iterations_caps_length(example):
    grasp, w, sub = example
    t = iteration_trace(grasp, w, 4, subspaces=sub, max_iterations=3)
    assert list(t.iterations) == [0, 1, 2, 3]
    assert np.isnan(t.replay_error)


def test_trace_to_dict_is_json(traces):
    d = traces["5"].to_dict()
    text = json.dumps(d)
    assert "max_iter" in d["method"]
    assert json.loads(text)["converged_iterations"] == traces["5"].converged_iterations
