"""Tests of drake_grasp.report (typed paper report, any hand, the run verdict) and drake_grasp.comparison."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest

from drake_grasp import comparison as cp
from drake_grasp import report as rp
from drake_grasp import text
from drake_grasp.analysis import ForceSolution
from drake_grasp.example import paper_example
from drake_grasp.grasp import GraspModel
from drake_grasp.solvers import available_solvers
from drake_grasp.subspaces import Subspaces
from drake_grasp.traces import IterationTrace

pytestmark = pytest.mark.skipif("clarabel" not in available_solvers(), reason="Clarabel not available")


@pytest.fixture(scope="module")
def paper():
    return rp.paper_report(1.0, quick=True, simulate=False)


@pytest.fixture(scope="module")
def infeasible():
    return rp.paper_report(0.5, quick=True, simulate=False)


def test_paper_report_numbers(paper):
    s = paper["subspaces"]
    assert s["dims"] == {"AO": 5, "PO": 1, "AI": 8, "PI": 13}
    assert s["strict_dims"] == {"AO": 0, "PO": 1, "AI": 3, "PI": 13}
    assert s["principal_angles_summary"]["zero"] == 13
    c = paper["closure"]
    assert c["active_force_closure"]["closed"] and c["force_closure"]["closed"]
    np.testing.assert_allclose(c["mu_threshold"]["active_closure"], 0.539, atol=2e-3)
    np.testing.assert_allclose(c["mu_threshold"]["active_feasibility"], 0.568, atol=2e-3)
    p = paper["problems"]
    assert p["4"]["cost"] < 1e-6 and p["4"]["passive_internal_norm"] > 4.0
    np.testing.assert_allclose([p["5"]["cost"], p["6"]["cost"], p["6z"]["cost"]], 0.2081, atol=1e-4)
    assert p["comparison"]["p5_minus_p6_x_max_abs"] < 1e-5
    assert paper["simulation"] == {"available": False, "reason": "not requested"}


def test_paper_report_is_typed(paper):
    assert isinstance(paper, rp.PaperReport)
    assert isinstance(paper.grasp, GraspModel) and paper.grasp.G.shape == (6, 27)
    assert isinstance(paper.subspaces, Subspaces) and paper.subspaces.dims["PI"] == 13
    assert set(paper.solutions) == {4, 5, 6} and all(isinstance(s, ForceSolution) for s in paper.solutions.values())
    assert set(paper.traces) == {"4", "5", "6", "6z"}
    assert all(isinstance(t, IterationTrace) for t in paper.traces.values())
    np.testing.assert_allclose(paper.grasp.G @ paper.solutions[6].x + paper.w_ext, 0.0, atol=1e-8)
    assert paper.sim_log is None and paper.verdict is None
    # the JSON section and the live object say the same thing
    assert paper["problems"]["6"]["cost"] == paper.solutions[6].cost
    assert paper["traces"]["5"]["converged_iterations"] == paper.traces["5"].converged_iterations


def test_paper_report_json(paper, tmp_path):
    data = json.loads(paper.to_json())
    assert {"meta", "paper", "subspaces", "closure", "problems", "traces", "simulation"} <= set(data)
    assert "_objects" not in data and "matrices" not in data
    path = tmp_path / "report.json"
    rp.save_report_json(paper, path, matrices=True)
    saved = json.loads(path.read_text())
    assert np.array(saved["matrices"]["G"]).shape == (6, 27)
    assert np.array(saved["matrices"]["V_PI"]).shape == (27, 13)
    np.testing.assert_array_equal(np.array(saved["matrices"]["H"]), paper.grasp.H)


def test_paper_report_item_assignment(paper):
    rep = rp.PaperReport(**{**paper.__dict__, "sections": dict(paper.sections), "figures": []})
    rep["figures"] = ["a.png"]
    assert rep.figures == ["a.png"] and rep["figures"] == ["a.png"] and "figures" in rep
    rep["meta"]["note"] = "kept"  # item access returns the section itself
    assert rep.to_dict()["meta"]["note"] == "kept"
    del rep["meta"]["note"]


def test_infeasible_problem6_is_reported_not_raised(infeasible):
    assert not infeasible.solutions[6].success
    p6 = infeasible["problems"]["6"]
    assert p6["success"] is False and "Infeasible" in p6["status"] and p6["cost"] is None
    assert "6" not in infeasible.traces and "6z" not in infeasible.traces
    assert infeasible.solutions[5].success and not infeasible["closure"]["active_feasibility"]["feasible"]
    json.loads(infeasible.to_json())


@pytest.fixture(scope="module")
def comparison():  # CSDP makes this ~6 s
    return rp.solver_comparison()


@pytest.mark.slow
def test_solver_comparison_agrees(comparison):
    rows = comparison.rows
    avail = comparison["available"]
    assert len(rows) == len(comparison.solvers) * 2 * 3
    for r in rows:
        if r["solver"] in avail:
            assert r["success"], r
    for p, dev in comparison.max_deviation.items():
        assert dev < 1e-5, (p, dev)
    clarabel = [r for r in rows if r["solver"] == "clarabel" and r["cone"] == "lorentz"]
    assert all(r["deviation"] == 0.0 for r in clarabel)
    assert all(isinstance(r["iterations"], int) for r in clarabel)
    assert json.loads(comparison.to_json())["max_deviation"] == comparison.max_deviation


def test_solver_comparison_lists_unavailable(monkeypatch):
    monkeypatch.setattr(cp, "available_solvers", lambda: ["clarabel"])
    cmp = rp.solver_comparison(solvers=["clarabel", "csdp"], cones=("lorentz",), problems=(6,))
    status = {r["solver"]: r["status"] for r in cmp["rows"]}
    assert status["csdp"] == "unavailable" and status["clarabel"].startswith("kSolutionFound")


def test_analyze_grasp_paper_example():
    grasp, w = paper_example(1.0)
    a = rp.analyze_grasp(grasp, w, name="paper")
    assert isinstance(a, rp.GraspAnalysis) and a.solutions[6].success
    assert a["subspaces"]["rank_G"] == 6 and a["subspaces"]["rank_H"] == 8
    assert a["closure"]["active_force_closure"]["closed"]
    np.testing.assert_allclose(a["problems"]["6"]["cost"], 0.2081, atol=1e-4)
    data = json.loads(json.dumps(a.to_dict(matrices=True)))
    assert np.array(data["matrices"]["G_syngrasp"]).shape == (6, 27)
    assert "matrices" not in a.to_dict()


# ---------------------------------------------------------------------------------------------------------------------
# the verdict, on hand-made logs (known answers)


def _log(fn, ratio, p_WO, dt=0.01, mu=1.0, safety=1.5):
    fn, ratio = np.asarray(fn, float), np.asarray(ratio, float)
    N, n = fn.shape
    x = np.zeros((N, n, 3))
    x[:, :, 2] = fn
    return SimpleNamespace(times=np.arange(N) * dt, contact_names=tuple(f"c{i}" for i in range(n)),
                           x_sim=x.reshape(N, -1), cone_ratio=ratio, p_WO=np.asarray(p_WO, float),
                           tau=np.zeros((N, 2)), mu=np.full(n, mu), mu_design=np.full(n, mu / safety))


def test_verdict_held_and_onset_transient():
    N = 50  # 0.5 s at 10 ms
    ratio = np.full((N, 2), 0.3)
    ratio[:5, 0] = 1.0  # the onset transient: at the cone's edge for t < 0.05 s
    ratio[30, 1] = 0.8  # above the design mu 0.667 at t = 0.3 s
    v = rp.simulation_verdict(_log(np.ones((N, 2)), ratio, np.zeros((N, 3))))
    assert v.held and v.verdict == "held" and v.lost_contacts == ()
    assert v.max_cone_ratio_onset == 1.0
    assert v.max_cone_ratio_after == 0.8 and np.isclose(v.max_cone_ratio_after_time_s, 0.3)
    assert v.over_design == ("c1",) and v.slipping == () and v.max_cone_ratio_final == 0.3
    assert v.to_dict()["verdict"] == "held"


def test_verdict_lost_by_drift_or_contact():
    N = 50
    drift = np.zeros((N, 3))
    drift[-1, 0] = 2e-3
    assert not rp.simulation_verdict(_log(np.ones((N, 2)), np.zeros((N, 2)), drift)).held
    fn = np.ones((N, 2))
    fn[20:30, 1] = 0.0  # contact c1 stops pushing for a while after settling: the object stays, held
    v = rp.simulation_verdict(_log(fn, np.zeros((N, 2)), np.zeros((N, 3))))
    assert v.held and not v.all_contacts_kept and v.verdict == "held, contacts opened"
    assert v.lost_contacts == ("c1",) and v.min_contacts == 1 and v.final_contacts == 2
    log = _log(fn, np.zeros((N, 2)), np.zeros((N, 3)))
    log.status = np.array(["ok"] * (N - 1) + ["grasp_lost"])  # the controller says lost at the end: lost
    v = rp.simulation_verdict(log)
    assert not v.held and v.verdict == "lost"
    fn = np.ones((N, 2))
    fn[:3, 1] = 0.0  # no force before the settle time is not a lost contact
    assert rp.simulation_verdict(_log(fn, np.zeros((N, 2)), np.zeros((N, 3)))).held


def test_verdict_lost_by_rotation_or_a_final_invalid_input():
    """A sphere spun 2.4 rad by an unknown torque, its last 286 steps invalid_input (Drake's state gone
    non-physical), moved 0.09 mm: it was "held, contacts opened" (an audit's find)."""
    N = 50
    log = _log(np.ones((N, 2)), np.zeros((N, 2)), np.zeros((N, 3)))
    angle = np.linspace(0.0, 0.3, N)  # about z
    log.quat_WO = np.stack([np.cos(angle / 2), 0 * angle, 0 * angle, np.sin(angle / 2)], axis=1)
    v = rp.simulation_verdict(log)
    assert not v.held and v.max_rotation_rad == pytest.approx(0.3) and v.rotation_limit_rad == 0.1
    assert "turned 0.3 rad (limit 0.1)" in text.format_verdict(v)[0]
    assert rp.simulation_verdict(log, rotation_limit=0.5).held
    log = _log(np.ones((N, 2)), np.zeros((N, 2)), np.zeros((N, 3)))
    log.status = np.array(["ok"] * (N - 1) + ["invalid_input"])
    v = rp.simulation_verdict(log)
    assert not v.held and v.final_status == "invalid_input"
    assert "reported invalid_input at the end" in text.format_verdict(v)[0]


def test_verdict_of_a_run_shorter_than_the_onset():
    v = rp.simulation_verdict(_log(np.ones((5, 1)), np.ones((5, 1)), np.zeros((5, 3))))
    assert np.isnan(v.max_cone_ratio_after) and v.cone_ratio_after == {} and v.over_design == ()
    assert v.to_dict()["max_cone_ratio_after"] is None


def test_analyze_grasp_reports_the_squeeze_headroom():
    """With torque limits, the largest min normal force Problems 6 and 5 admit (squeeze_limit); None without."""
    from drake_grasp import squeeze_limit
    from drake_grasp.text import format_analysis

    grasp, w = paper_example(1.0)
    a = rp.analyze_grasp(grasp.with_limits(-0.5 * np.ones(8), 0.5 * np.ones(8)), w, name="paper")
    f6, f5 = a["squeeze_limit_N"]["6"], a["squeeze_limit_N"]["5"]
    assert 0 < f6 <= f5 < np.inf  # Problem 5 may lean on passive forces too: never less room
    assert f6 == pytest.approx(squeeze_limit(a.grasp, w, 6), rel=2e-3)
    assert "largest squeeze under the torque limits" in format_analysis(a)
    unlimited = rp.analyze_grasp(grasp.with_limits(np.full(8, -np.inf), np.full(8, np.inf)), w)
    assert unlimited["squeeze_limit_N"] is None and "largest squeeze" not in format_analysis(unlimited)


def test_a_contact_on_the_cone_edge_is_slipping():
    """N05: a sliding contact sits on the cone, |f_t|/f_n = mu up to round-off (here 0.9995 mu, and mu exactly)."""
    N = 50
    ratio = np.full((N, 3), 0.3)
    ratio[20:, 0] = 0.9995  # mu = 1: at the edge within the 1e-3 relative tolerance
    ratio[20:, 1] = 1.0
    v = rp.simulation_verdict(_log(np.ones((N, 3)), ratio, np.zeros((N, 3))))
    assert v.slipping == ("c0", "c1")
