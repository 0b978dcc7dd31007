"""Tests of drake_grasp.report (the paper report, solver comparison, any hand) and its figures."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from drake_grasp import paper_example  # noqa: E402
from drake_grasp import report as rp  # noqa: E402
from drake_grasp.figures import plot_simulation, save_figures  # noqa: E402
from drake_grasp.solvers import available_solvers  # noqa: E402

pytestmark = pytest.mark.skipif("clarabel" not in available_solvers(), reason="Clarabel not available")


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    rep = rp.paper_report(1.0, quick=True, simulate=False)
    out = tmp_path_factory.mktemp("figs")
    rep["figures"] = save_figures(rep, out)
    rp.save_report_json(rep, out / "report.json")
    return rep, out


def test_paper_report_numbers(paper):
    rep, _ = paper
    s = rep["subspaces"]
    assert s["dims"] == {"AO": 5, "PO": 1, "AI": 8, "PI": 13}
    assert s["strict_dims"] == {"AO": 0, "PO": 1, "AI": 3, "PI": 13}
    assert s["principal_angles_summary"]["zero"] == 13
    c = rep["closure"]
    assert c["active_force_closure"]["closed"] and c["force_closure"]["closed"]
    np.testing.assert_allclose(c["mu_threshold"]["active_closure"], 0.539, atol=2e-3)
    np.testing.assert_allclose(c["mu_threshold"]["active_feasibility"], 0.568, atol=2e-3)
    p = rep["problems"]
    assert p["4"]["cost"] < 1e-6 and p["4"]["passive_internal_norm"] > 4.0
    np.testing.assert_allclose([p["5"]["cost"], p["6"]["cost"], p["6z"]["cost"]], 0.2081, atol=1e-4)
    assert p["comparison"]["p5_minus_p6_x_max_abs"] < 1e-5
    assert rep["simulation"] == {"available": False, "reason": "not requested"}


def test_paper_report_files(paper):
    rep, out = paper
    names = {p.name for p in out.glob("*.png")}
    assert {"fig5_cost_problems_4_5.png", "fig6_passive_internal_force.png", "fig7_cost_problem_6.png",
            "contact_forces.png", "principal_angles.png"} <= names
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000
    data = json.loads((out / "report.json").read_text())
    assert {"meta", "paper", "subspaces", "closure", "problems", "traces", "simulation"} <= set(data)
    assert "_objects" not in data
    text = rp.format_report(rep)
    for needle in ("27x8", "27x13", "0.539", "Problem 6", "max_iter"):
        assert needle in text


@pytest.fixture(scope="module")
def comparison():
    return rp.solver_comparison()


def test_solver_comparison_agrees(comparison):
    rows = comparison["rows"]
    avail = comparison["available"]
    assert len(rows) == len(comparison["solvers"]) * 2 * 3
    for r in rows:
        if r["solver"] in avail:
            assert r["success"], r
    for p, dev in comparison["max_deviation"].items():
        assert dev < 1e-5, (p, dev)
    clarabel = [r for r in rows if r["solver"] == "clarabel" and r["cone"] == "lorentz"]
    assert all(r["deviation"] == 0.0 for r in clarabel)
    assert all(isinstance(r["iterations"], int) for r in clarabel)
    json.dumps(comparison)
    assert "max deviation" in rp.format_solver_comparison(comparison)


def test_solver_comparison_lists_unavailable(monkeypatch):
    monkeypatch.setattr(rp, "available_solvers", lambda: ["clarabel"])
    cmp = rp.solver_comparison(solvers=["clarabel", "csdp"], cones=("lorentz",), problems=(6,))
    status = {r["solver"]: r["status"] for r in cmp["rows"]}
    assert status["csdp"] == "unavailable" and status["clarabel"].startswith("kSolutionFound")


def test_analyze_grasp_paper_example():
    grasp, w = paper_example(1.0)
    a = rp.analyze_grasp(grasp, w, name="paper")
    assert a["subspaces"]["rank_G"] == 6 and a["subspaces"]["rank_H"] == 8
    assert a["closure"]["active_force_closure"]["closed"]
    np.testing.assert_allclose(a["problems"]["6"]["cost"], 0.2081, atol=1e-4)
    json.dumps(a)
    assert "Problem 6" in rp.format_analysis(a)


def test_plot_simulation_from_a_short_run(tmp_path):
    simulation = pytest.importorskip("drake_grasp.simulation")
    log = simulation.simulate(scene="paper_hand", duration=0.05)
    path = plot_simulation(log, tmp_path / "sim.png")
    assert (tmp_path / "sim.png").stat().st_size > 10_000 and path.endswith("sim.png")
    extras = rp.simulation_extras(log)
    assert extras["min_contacts_after_settle"] >= 1
    lines = rp.format_simulation_summary(log.summary(), extras)
    assert any("max object drift" in line for line in lines)
