"""SimulationLog: the subspace split of x_sim - x_opt and the summary, on a 1 s paper-hand run."""

import numpy as np
import pytest

from drake_grasp.log import PARTS, SimulationLog
from drake_grasp.simulation import simulate

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def gravity_log():
    return simulate("paper_hand", duration=1.0)


@pytest.fixture(scope="module")
def force_only_log():
    """Pure force control (no pose regulation): x_opt balances exactly the weight."""
    return simulate("paper_hand", duration=1.0, controller={"regulation_bandwidth": None})


def test_rows_and_fields(gravity_log):
    log = gravity_log
    assert isinstance(log, SimulationLog) and PARTS == ("AO", "PO", "AI", "PI")
    n, N = len(log.contact_names), len(log.times)
    assert log.x_sim.shape == (N, 3 * n) and log.diff_parts.shape == (N, 4, 3 * n)
    np.testing.assert_allclose(np.diff(log.times), 1e-3, atol=1e-12)
    assert np.all(log.drift >= 0) and log.drift[0] == 0


def test_sim_forces_balance_the_weight(force_only_log):
    # At rest, G x_sim + w = 0; x_sim and x_opt share their Ker G^⊥ part (AO + PO), so the
    # difference is internal: tiny AO/PO parts are a check on frames, signs and matching.
    rows = force_only_log.times >= 0.5
    dn = force_only_log.diff_norms
    assert np.max(dn["AO"][rows] + dn["PO"][rows]) < 0.05  # [N], vs ~5 N of internal difference
    assert np.mean(dn["PI"][rows]) > 10 * np.mean(dn["AO"][rows] + 1e-9)


def test_regulated_forces_differ_by_the_restoring_wrench(gravity_log):
    # With pose regulation x_opt carries the restoring wrench w_r on top of the weight: at rest
    # G (x_sim - x_opt) = -w_r, so the Ker G^⊥ part of the difference is G^+ (-w_r) (nominal G: the
    # object moves by micrometres).
    from drake_grasp.contacts import grasp_from_plant
    from drake_grasp.scene import make_grasp_scene

    scene = make_grasp_scene("paper_hand")
    G = grasp_from_plant(scene.plant, scene.create_context(), scene.object_body).G
    log = gravity_log
    rows = log.times >= 0.5
    ker_perp = log.diff_parts[rows, 0] + log.diff_parts[rows, 1]  # AO + PO
    expected = -(np.linalg.pinv(G) @ log.w_restore[rows].T).T
    assert np.max(np.abs(log.w_restore[rows])) > 0.1  # the regulator is at work (fighting the creep)
    assert np.max(np.linalg.norm(ker_perp - expected, axis=1)) < 0.05


def test_summary_says_held(gravity_log):
    s = gravity_log.summary()
    assert s["held"] is True and s["verdict"] == "held" and s["grasp_lost_time"] is None
    assert s["status_counts"] == {"ok": len(gravity_log.times)}
    assert s["max_position_error_m"] < 1e-4 and s["rebuilds"] == 0


def test_passive_story_decomposition(gravity_log):
    log = gravity_log
    np.testing.assert_allclose(log.diff, log.x_sim - log.x_opt, atol=0)
    np.testing.assert_allclose(log.diff_parts.sum(axis=1), log.diff, atol=1e-9)
    for k in range(4):  # mutually orthogonal parts
        for j in range(k):
            dots = np.einsum("ni,ni->n", log.diff_parts[:, k], log.diff_parts[:, j])
            assert np.max(np.abs(dots)) < 1e-8
    s = log.summary()
    fractions = s["diff_energy_fractions"]
    assert set(fractions) == {"AO", "PO", "AI", "PI"}
    assert abs(sum(fractions.values()) - 1.0) < 1e-9
    assert 0.0 <= s["passive_internal_fraction"] <= 1.0
    print("passive-internal energy fraction:", s["passive_internal_fraction"], s["diff_rms_norms"])


def test_held_is_the_verdicts_a_transient_report_is_flagged(gravity_log):
    """summary()['held'] said False for runs the verdict called held (a grasp_lost reported for 10 steps at
    0.01 s, the object staying), and True for an object 3.9 mm off that the controller never called lost."""
    import dataclasses

    log = dataclasses.replace(gravity_log, grasp_lost=gravity_log.grasp_lost.copy(),
                              status=gravity_log.status.astype(object))
    log.grasp_lost[10:20], log.status[10:20] = True, "grasp_lost"  # reported for ten steps, then not
    s = log.summary()
    assert s["held"] and s["grasp_lost_reported"] and s["grasp_lost_time"] == pytest.approx(log.times[10])
    assert s["verdict"] != "lost"
    log.grasp_lost[-1], log.status[-1] = True, "grasp_lost"  # reported at the end: lost
    assert not log.summary()["held"] and log.summary()["verdict"] == "lost"
    assert gravity_log.summary()["grasp_lost_reported"] is False
