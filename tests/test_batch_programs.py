"""The batch worker's direct Clarabel path gives the answers of the public Drake-based functions.

The batch table's closure margin, Problem 6 cost and per-direction resistances come from
:mod:`drake_grasp.batch_programs` (over the joint torques, Clarabel's own API) when the ``clarabel`` package is
installed; these tests compare them with :func:`active_wrench_resistance`,
:func:`active_epsilon`, :func:`force_closure` and :func:`optimize_forces` on grasps that cover
the branches: perturbed grasps, infinite torque limits, an infeasible Problem 6 (low mu), and a
grasp the reduced form does not cover (the Drake fallback).
"""

import numpy as np
import pytest

pytest.importorskip("clarabel")

from drake_grasp.analysis import force_closure, optimize_forces  # noqa: E402
from drake_grasp.batch import _Worker  # noqa: E402
from drake_grasp.example import paper_example  # noqa: E402
from drake_grasp.grasp import GraspModel  # noqa: E402
from drake_grasp.perturbation import perturbation_study  # noqa: E402
from drake_grasp.resistance import AXIS_LABELS, active_epsilon, active_wrench_resistance  # noqa: E402
from drake_grasp.wrench_metric import axis_directions, default_torque_scale  # noqa: E402

METRICS = ("closure", "problem6", "active_epsilon")


def _cases():
    grasp, w = paper_example()
    study = perturbation_study(grasp, w, 40, seed=11)
    tau_max = np.array(grasp.tau_max)
    tau_max[[1, 4]] = np.inf  # two unlimited actuators (upper side): a different row pattern
    half_open = GraspModel(grasp.G, grasp.H, grasp.mu, grasp.tau_min, tau_max)
    return [study(3), study(17), study(31), (grasp, w), (half_open, w), (grasp.with_mu(0.4), w)]


@pytest.fixture(scope="module")
def rows():
    worker = _Worker(METRICS, "clarabel")
    assert worker.direct is not None
    out = [worker.row(item, None) for item in _cases()]
    return worker, out


def test_direct_path_is_used(rows):
    worker, _ = rows
    assert worker.fallbacks == 0


def test_resistance_columns_match_active_wrench_resistance(rows):
    _, out = rows
    D = axis_directions()
    for (grasp, w), row in zip(_cases(), out, strict=True):
        L = default_torque_scale(grasp)
        for k in (0, 5, 6, 11):  # +tx, -tz, +fx, -fz: torque axes in N·m, force axes in N
            d = D[k] * (L if k < 6 else 1.0)
            r = active_wrench_resistance(grasp, w, d)
            expected = r.t * (L if k < 6 else 1.0)
            np.testing.assert_allclose(row[f"resistance_{AXIS_LABELS[k]}"], expected, rtol=1e-6, atol=1e-9,
                                       err_msg=AXIS_LABELS[k])


def test_epsilon_closure_and_problem6_match_direct_calls(rows):
    _, out = rows
    for (grasp, w), row in zip(_cases(), out, strict=True):
        e = active_epsilon(grasp, w)
        # the weakest direction (the symmetric paper grasp ties +tz and -tz: either label is right)
        np.testing.assert_allclose(e.t[AXIS_LABELS.index(row["active_epsilon_label"])], e.epsilon, rtol=1e-6)
        assert row["active_epsilon_feasible"] == bool(e.feasible.all())
        np.testing.assert_allclose(row["active_epsilon"], e.epsilon, rtol=1e-6, atol=1e-9)
        for lab, v in e.per_direction().items():
            np.testing.assert_allclose(row[f"resistance_{lab}"], v, rtol=1e-6, atol=1e-9, err_msg=lab)
        c = force_closure(grasp)
        assert row["closure_closed"] == c.closed
        np.testing.assert_allclose(row["closure_margin"], c.margin, rtol=1e-6)
        sol = optimize_forces(grasp, w, problem=6)
        assert row["problem6_success"] == sol.success
        if sol.success:
            np.testing.assert_allclose(row["problem6_cost"], sol.cost, rtol=1e-5)


def test_infeasible_problem6_gives_zero_resistance(rows):
    _, out = rows
    low_mu = out[-1]  # mu = 0.4: below the paper hand's Problem 6 threshold (~0.54)
    assert not low_mu["problem6_success"] and "Infeasible" in low_mu["problem6_status"]
    assert low_mu["active_epsilon"] == 0.0 and not low_mu["active_epsilon_feasible"]
    assert all(low_mu[f"resistance_{lab}"] == 0.0 for lab in AXIS_LABELS)


def test_direct_and_drake_workers_agree_and_fallback():
    grasp, w = paper_example()
    # A repeated actuator row: dim U_AI != q, so the reduced form does not apply (Drake path).
    H = np.vstack([grasp.H, grasp.H[-1:]])
    tau = np.append(grasp.tau_max, grasp.tau_max[-1])
    repeated = GraspModel(grasp.G, H, grasp.mu, -tau, tau)
    items = [*_cases()[:3], (repeated, w)]
    direct, drake = _Worker(METRICS, "clarabel"), _Worker(METRICS, "clarabel", direct=False)
    assert drake.direct is None
    for item in items:
        a, b = direct.row(item, None), drake.row(item, None)
        assert a.keys() == b.keys()
        for k, v in a.items():
            if isinstance(v, float):
                np.testing.assert_allclose(v, b[k], rtol=1e-5 if k == "problem6_cost" else 1e-6, err_msg=k)
            else:
                assert v == b[k], k
    assert direct.fallbacks == 1  # the repeated-row grasp: no reduced form, Drake programs for it


def test_idle_actuators_stay_on_the_direct_path():
    """Zero rows of H (idle actuators, as the Shadow hand's) are left out of the direct path: no fallback, the
    Drake programs' answers; an idle row whose limits exclude 0 makes every force infeasible (Drake path)."""
    grasp, w = paper_example()
    q = grasp.H.shape[0]
    H = np.vstack([grasp.H[:2], np.zeros((1, grasp.H.shape[1])), grasp.H[2:]])
    tau_min, tau_max = np.insert(grasp.tau_min, 2, -0.1), np.insert(grasp.tau_max, 2, 0.1)
    idle = GraspModel(grasp.G, H, grasp.mu, tau_min, tau_max)
    direct, drake = _Worker(METRICS, "clarabel"), _Worker(METRICS, "clarabel", direct=False)
    a, b = direct.row((idle, w), None), drake.row((idle, w), None)
    assert direct.fallbacks == 0 and H.shape[0] == q + 1
    for k, v in a.items():
        if isinstance(v, float):
            np.testing.assert_allclose(v, b[k], rtol=1e-5 if k == "problem6_cost" else 1e-6, err_msg=k)
    assert a["problem6_success"] and a["active_epsilon"] > 0
    np.testing.assert_allclose(a["problem6_cost"], direct.row((grasp, w), None)["problem6_cost"], rtol=1e-6)
    tau_min[2], tau_max[2] = 0.05, 0.1  # the idle actuator must push 0.05 N·m: nothing holds
    excluded = direct.row((GraspModel(grasp.G, H, grasp.mu, tau_min, tau_max), w), None)
    assert direct.fallbacks == 1 and not excluded["problem6_success"] and excluded["active_epsilon"] == 0.0
