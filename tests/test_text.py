"""Tests of drake_grasp.text: the terminal rendering of the reports, including infeasible and lost cases."""

from __future__ import annotations

import json

import pytest

from drake_grasp import report as rp
from drake_grasp import text
from drake_grasp.example import paper_example
from drake_grasp.solvers import available_solvers

pytestmark = pytest.mark.skipif("clarabel" not in available_solvers(), reason="Clarabel not available")


@pytest.fixture(scope="module")
def paper():
    return rp.paper_report(1.0, quick=True, simulate=False)


def test_format_report(paper):
    out = text.format_report(paper)
    for needle in ("27x8", "27x13", "0.539", "Problem 6", "max_iter", "not requested"):
        assert needle in out
    assert "infeasible" not in out
    # the JSON dict renders the same text as the typed report (report.json can be re-printed)
    assert text.format_report(json.loads(paper.to_json())) == out
    assert rp.format_report is text.format_report  # the old name still works


def test_format_report_infeasible_problem6():
    rep = rp.paper_report(0.5, quick=True, simulate=False)
    out = text.format_report(rep)
    assert "tau P6 [N*m]: infeasible (kInfeasibleConstraints" in out
    cost_row = next(line for line in out.splitlines() if line.strip().startswith("cost"))
    assert cost_row.split()[-3:] == ["infeasible", "infeasible", "-"]  # Problem 6, 6 over z_AI; the paper: -
    assert "no trace for Problem 6, 6z" in out
    assert "active feasibility (Problem 2)  no" in out


def test_format_analysis_and_comparison():
    grasp, w = paper_example(1.0)
    out = text.format_analysis(rp.analyze_grasp(grasp, w, name="paper"))
    assert "Grasp paper: 9 contacts" in out and "Problem 6: cost 0.208" in out
    grasp, w = paper_example(0.5)
    assert "Problem 6: infeasible (kInfeasibleConstraints" in text.format_analysis(rp.analyze_grasp(grasp, w))
    cmp = rp.solver_comparison(solvers=["clarabel"], cones=("lorentz",), problems=(6,))
    assert "max deviation per problem (solved rows): P6 0.0e+00" in text.format_solver_comparison(cmp)


def _verdict(**kw):
    base = dict(verdict="held", held=True, max_drift_m=1.2e-5, drift_limit_m=1e-3, settle_time_s=0.05,
                max_rotation_rad=0.0, rotation_limit_rad=0.1, final_status="ok",
                num_contacts=9, min_contacts=9, lost_contacts=[], onset_s=0.1, max_cone_ratio_onset=1.0,
                max_cone_ratio_after=0.848, max_cone_ratio_after_time_s=0.1, cone_ratio_after={},
                max_cone_ratio_final=0.6,
                mu=1.0, mu_design=2 / 3, over_design=["f1"], slipping=[])
    base.update(kw)
    return base


def test_format_verdict_names_the_onset_transient():
    lines = text.format_verdict(_verdict())
    assert lines[0].split()[:2] == ["verdict", "HELD"]
    assert any("onset transient" in line and "1.000" in line for line in lines)
    assert any("after the onset" in line and "0.848" in line and "0.600 at the end" in line
               and "design mu 0.667" in line for line in lines)
    assert any("above the design mu" in line and line.endswith("f1") for line in lines)
    lost = text.format_verdict(_verdict(verdict="lost", held=False, lost_contacts=["palm"], slipping=["palm"],
                                        max_cone_ratio_after=None))
    assert "LOST" in lost[0] and any(line.endswith("palm") for line in lost)
    assert any("shorter than 0.1 s" in line for line in lost)


def test_format_simulation():
    result = {"scene": "paper_hand", "duration_s": 2.0, "wall_time_s": 1.5, "known_disturbance": False,
              "disturbance": {"force": [20.0, 0, 0], "start": 0.5}, "verdict": _verdict(),
              "summary": {"max_drift_m": 1e-5, "all_finite": True}, "extras": None, "record": "x.html"}
    out = text.format_simulation(result)
    assert "push [20.0, 0, 0] N from t = 0.5 s (unknown to the controller)" in out
    assert "HELD" in out and "all finite" in out and out.endswith("replay: x.html")
