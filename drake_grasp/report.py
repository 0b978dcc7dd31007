"""The analysis reports as typed results: the paper's Section VI and any hand (a closed-loop run's verdict,
:mod:`drake_grasp.verdict`, is re-exported here).

Each function returns a dataclass whose public attributes hold the live objects
(:class:`~drake_grasp.grasp.GraspModel`, :class:`~drake_grasp.subspaces.Subspaces`,
:class:`~drake_grasp.analysis.ForceSolution`, :class:`~drake_grasp.traces.IterationTrace`,
:class:`~drake_grasp.simulation.SimulationLog`) and whose :meth:`to_dict` / :meth:`to_json`
give the JSON-friendly sections (``report.json`` of ``drake-grasp demo``). Item access
``report["closure"]`` reads those sections, as the dicts returned before did.

Nothing here prints: the terminal text is :mod:`drake_grasp.text` (the ``format_*``
names are re-exported here for old callers); figures are :mod:`drake_grasp.figures`;
the solver comparison is :mod:`drake_grasp.comparison` (re-exported here too).
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.analysis import (
    ForceSolution,
    active_feasibility,
    active_force_closure,
    force_closure,
    mu_threshold,
    optimize_forces,
    squeeze_limit,
)
from drake_grasp.comparison import SolverComparison, solver_comparison
from drake_grasp.errors import SolverUnavailableError
from drake_grasp.export import matrices_section, to_jsonable
from drake_grasp.grasp import GraspModel
from drake_grasp.subspaces import Subspaces, decompose
from drake_grasp.text import (
    format_analysis,
    format_report,
    format_simulation_summary,
    format_solver_comparison,
)
from drake_grasp.traces import iteration_trace, solve_problem6_reduced
from drake_grasp.verdict import SimulationVerdict, simulation_extras, simulation_verdict
from drake_grasp.wrench_metric import check_grasp

__all__ = [
    "PAPER_VALUES",
    "ZERO_ANGLE_DEG",
    "GraspAnalysis",
    "PaperReport",
    "SimulationVerdict",
    "SolverComparison",
    "analyze_grasp",
    "format_analysis",
    "format_report",
    "format_simulation_summary",
    "format_solver_comparison",
    "matrices_section",
    "paper_report",
    "save_report_json",
    "simulation_extras",
    "simulation_verdict",
    "solution_summary",
    "solver_comparison",
]

#: What the paper's Section VI states, for the side-by-side table.
PAPER_VALUES = {
    "G_shape": [6, 27],
    "H_shape": [8, 27],
    "dims": {"AO": None, "PO": None, "AI": 8, "PI": 13},
    "active_force_closure": True,
    "mu": None,  # the paper states no friction coefficient
    "iterations": {"4": 5, "5": 9, "6": 4},
    "weights": [1.0, 10.0],
}

#: Principal angles below this [deg] count as zero (arccos near 1 loses half the digits: angles of ~1e-6 deg are
#: round-off zeros), above 90 minus this as right angles.
ZERO_ANGLE_DEG = 1e-3


def _noop(_msg: str) -> None:
    pass


class _Sections:
    """Item access to the JSON-friendly sections (``report["closure"]``), as the old dict results had."""

    def to_dict(self) -> dict:  # pragma: no cover - every subclass defines it
        raise NotImplementedError

    def to_json(self, **kwargs) -> str:
        """The sections as a JSON string (``json.dumps`` keyword arguments pass through; default indent 2)."""
        kwargs.setdefault("indent", 2)
        return json.dumps(self.to_dict(), **kwargs)

    def _items(self) -> dict:
        return self.to_dict()

    def __getitem__(self, key: str):
        return self._items()[key]

    def __contains__(self, key) -> bool:
        return key in self._items()

    def keys(self):
        return self._items().keys()

    def get(self, key, default=None):
        return self._items().get(key, default)


# ---------------------------------------------------------------------------------------------------------------------
# sections


def solution_summary(sol: ForceSolution, sub: Subspaces | None = None) -> dict:
    """The numbers the report shows for one Problem 4/5/6 solution (JSON-friendly; NaN → None if unsolved)."""
    ok = sol.success
    out = {
        "problem": sol.problem,
        "solver": sol.solver,
        "cone": sol.cone,
        "success": ok,
        "status": sol.status,
        "cost": sol.cost,
        "tau": sol.tau,
        "tau_norm": float(np.linalg.norm(sol.tau)) if ok else float("nan"),
        "tau_max_abs": float(np.max(np.abs(sol.tau))) if ok and sol.tau.size else float("nan"),
        "passive_internal_norm": sol.passive_internal_norm,
        "part_norms": {k: float(np.linalg.norm(v)) for k, v in sol.parts.items()},
        "normal_forces": sol.x[2::3],
        "max_cone_ratio": float(np.max(sol.cone_ratio)) if ok else float("nan"),
        "iterations": sol.iterations,
        "solve_time": sol.solve_time,
        "residual": sol.residual,
        "x": sol.x,
    }
    return to_jsonable(out)


def _subspace_section(grasp: GraspModel, sub: Subspaces) -> dict:
    ang = np.degrees(sub.principal_angles)
    zero = int(np.sum(ang < ZERO_ANGLE_DEG))
    right = int(np.sum(ang > 90 - ZERO_ANGLE_DEG))
    inner = ang[(ang >= ZERO_ANGLE_DEG) & (ang <= 90 - ZERO_ANGLE_DEG)]
    return to_jsonable({
        "G_shape": list(grasp.G.shape),
        "H_shape": list(grasp.H.shape),
        "rank_G": sub.rank_G,
        "rank_H": sub.rank_H,
        "dim_ker_G": sub.V_G.shape[1],
        "dim_ker_H": sub.V_H.shape[1],
        "dims": sub.dims,
        "strict_dims": sub.strict_dims,
        "strict_sum": int(sum(sub.strict_dims.values())),
        "commuting": sub.commuting,
        "principal_angles_deg": ang,
        "principal_angles_summary": {
            "count": int(ang.size),
            "zero": zero,
            "ninety": right,
            "between_min": float(inner.min()) if inner.size else float("nan"),
            "between_max": float(inner.max()) if inner.size else float("nan"),
        },
    })


def _closure_section(grasp, w, sub, progress, thresholds=True, threshold_tol=1e-4) -> dict:
    fc = force_closure(grasp, subspaces=sub)
    afc = active_force_closure(grasp, subspaces=sub)
    feas = active_feasibility(grasp, w, subspaces=sub)
    out = {
        "mu": grasp.mu,
        "force_closure": {"closed": fc.closed, "margin": fc.margin, "status": fc.status, "solver": fc.solver},
        "active_force_closure": {"closed": afc.closed, "margin": afc.margin, "status": afc.status,
                                 "solver": afc.solver},
        "active_feasibility": {"feasible": feas.feasible, "margin": feas.margin, "status": feas.status,
                               "solver": feas.solver},
    }
    if thresholds:
        progress("bisecting the friction thresholds (closure, active closure, Problem 2)")
        out["mu_threshold"] = {
            "closure": mu_threshold(grasp, "closure", tol=threshold_tol),
            "active_closure": mu_threshold(grasp, "active_closure", tol=threshold_tol),
            "active_feasibility": mu_threshold(grasp, "active_feasibility", w, tol=threshold_tol),
        }
    return to_jsonable(out)


def _problems_section(grasp, w, sub, weights) -> tuple[dict, dict]:
    sols = {p: optimize_forces(grasp, w, problem=p, weights=weights, subspaces=sub) for p in (4, 5, 6)}
    out = {str(p): solution_summary(s, sub) for p, s in sols.items()}
    red = solve_problem6_reduced(grasp, w, subspaces=sub)
    out["6z"] = to_jsonable(dict(red))
    if sols[5].success and sols[6].success:
        no_pi5 = sols[5].x - sols[5].parts["PI"]
        out["comparison"] = to_jsonable({
            "p5_minus_p6_x_max_abs": float(np.max(np.abs(sols[5].x - sols[6].x))),
            "p5_without_PI_minus_p6_max_abs": float(np.max(np.abs(no_pi5 - sols[6].x))),
            "p6_minus_p6z_cost": float(sols[6].cost - red["cost"]) if red["success"] else float("nan"),
        })
    return out, sols


# ---------------------------------------------------------------------------------------------------------------------
# the paper's example


@array_equality
@dataclass
class PaperReport(_Sections):
    """What :func:`paper_report` computed.

    Attributes (live objects):
        grasp: the paper's example (:func:`~drake_grasp.example.paper_example`).
        w_ext: (6,) the external wrench ``[torque; force]`` in W about the object origin [N·m; N].
        subspaces: its :class:`~drake_grasp.subspaces.Subspaces`.
        solutions: ``{4: ForceSolution, 5: ..., 6: ...}``.
        traces: ``{"4": IterationTrace, "5", "6", "6z"}`` (a trace is missing if its problem did not solve).
        sim_log: the closed loop's :class:`~drake_grasp.simulation.SimulationLog`, or None.
        verdict: the run's :class:`SimulationVerdict`, or None.
        sections: the JSON-friendly sections "meta", "paper", "subspaces", "closure", "problems", "traces",
            "simulation" (what ``report["..."]`` reads; note ``report["subspaces"]`` is the summary dict,
            ``report.subspaces`` the bases).
        figures: paths of the figures written for it (set by the caller, e.g. the CLI).
    """

    grasp: GraspModel
    w_ext: np.ndarray
    subspaces: Subspaces
    solutions: dict
    traces: dict
    sim_log: Any
    verdict: SimulationVerdict | None
    sections: dict
    figures: list = field(default_factory=list)

    def to_dict(self, *, matrices: bool = False) -> dict:
        """The sections (plus "figures" when set, "matrices" on request), JSON-friendly."""
        out = dict(self.sections)
        if self.figures:
            out["figures"] = [str(f) for f in self.figures]
        if matrices:
            out["matrices"] = matrices_section(self.grasp, self.subspaces)
        return to_jsonable(out)

    def _items(self) -> dict:  # the sections themselves, not copies: report["meta"]["x"] = ... sticks
        return {**self.sections, "figures": [str(f) for f in self.figures]} if self.figures else self.sections

    def __setitem__(self, key: str, value) -> None:  # the old dict's rep["figures"] = ... keeps working
        if key == "figures":
            self.figures = list(value)
        else:
            self.sections[key] = value

    def save_json(self, path, *, matrices: bool = False) -> str:
        """Writes :meth:`to_dict` as JSON; returns the path."""
        Path(path).write_text(json.dumps(self.to_dict(matrices=matrices), indent=2) + "\n")
        return str(path)


def paper_report(mu: float = 1.0, *, quick: bool = False, simulate: bool = True, sim_duration: float | None = None,
                 weights=(1.0, 10.0), progress=None) -> PaperReport:
    """The paper's Section VI example end to end.

    Args:
        mu: friction coefficient of the analysis (the paper states none). The simulation
            uses the model's own friction (mu = 1 in ``models/``).
        quick: coarser thresholds (tol 1e-3), a 0.5 s simulation.
        simulate: run the closed-loop simulation (needs :mod:`drake_grasp.simulation`).
        sim_duration: simulation length [s]; default 2.0 (0.5 if quick).
        weights: (W1, W2) of Problem 5.
        progress: callable(str) for progress lines (e.g. printing to stderr).

    Returns:
        :class:`PaperReport`. An infeasible problem (e.g. Problem 6 at mu < 0.568) is reported with
        its status and NaN (JSON null) numbers, and its iteration trace is left out.
    """
    from drake_grasp.example import paper_example

    progress = progress or _noop
    t_start = time.perf_counter()
    grasp, w = paper_example(mu)
    sub = decompose(grasp)
    progress("subspaces and principal angles")
    sections = {
        "meta": to_jsonable({"example": "paper Section VI (4 fingers x 2 links + palm, 9 contacts)", "mu": mu,
                             "weights": list(weights), "w_ext": w, "quick": quick,
                             "conventions": "x_i = (t1, t2, n), n into the object; wrench [torque; force] in W "
                                            "about the object origin; G x + w_ext = 0; tau = H x"}),
        "paper": PAPER_VALUES,
        "subspaces": _subspace_section(grasp, sub),
    }
    progress("force closure, active force closure, active feasibility")
    sections["closure"] = _closure_section(grasp, w, sub, progress, threshold_tol=1e-3 if quick else 1e-4)
    progress("Problems 4, 5, 6 (and 6 over z_AI)")
    sections["problems"], sols = _problems_section(grasp, w, sub, weights)
    progress("iteration traces (re-solving with max_iter = 0..K)")
    traces = {}
    for p in (4, 5, 6, "6z"):
        try:
            traces[str(p)] = iteration_trace(grasp, w, p, weights=weights, subspaces=sub)
        except (ValueError, SolverUnavailableError) as exc:
            progress(f"  trace of Problem {p} unavailable: {exc}")
    sections["traces"] = {k: t.to_dict() for k, t in traces.items()}
    sim, log, verdict = _simulation_section(simulate, quick, sim_duration, progress)
    sections["simulation"] = sim
    sections["meta"]["elapsed_s"] = time.perf_counter() - t_start
    return PaperReport(grasp=grasp, w_ext=w, subspaces=sub, solutions=sols, traces=traces, sim_log=log,
                       verdict=verdict, sections=sections)


def _simulation_section(simulate: bool, quick: bool, duration: float | None, progress):
    if not simulate:
        return {"available": False, "reason": "not requested"}, None, None
    try:
        from drake_grasp.simulation import simulate as run_simulation
    except ImportError as exc:
        return {"available": False, "reason": f"drake_grasp.simulation unavailable ({exc})"}, None, None
    duration = duration if duration is not None else (0.5 if quick else 2.0)
    progress(f"closed-loop simulation of the paper hand ({duration:g} s)")
    t0 = time.perf_counter()
    marks = [duration * k / 4 for k in (1, 2, 3)]  # simulated / wall time every quarter

    def sim_progress(t, wall):
        if marks and t >= marks[0] - 1e-9:
            marks.pop(0)
            progress(f"  simulated {t:.2f} of {duration:g} s, {wall:.1f} s wall")

    log = run_simulation(scene="paper_hand", duration=duration, progress=sim_progress)
    verdict = simulation_verdict(log)
    out = {"available": True, "scene": "paper_hand", "duration_s": duration,
           "wall_time_s": time.perf_counter() - t0, "summary": to_jsonable(log.summary()),
           "verdict": verdict.to_dict()}
    try:
        out["extras"] = simulation_extras(log)
    except (AttributeError, KeyError, ValueError):
        pass
    return out, log, verdict


def save_report_json(report: PaperReport, path, *, matrices: bool = False) -> None:
    """Writes the report's JSON sections (:meth:`PaperReport.save_json`; a plain dict's public keys also work)."""
    if isinstance(report, PaperReport):
        report.save_json(path, matrices=matrices)
        return
    public = {k: v for k, v in report.items() if not str(k).startswith("_")}
    Path(path).write_text(json.dumps(to_jsonable(public), indent=2) + "\n")


# ---------------------------------------------------------------------------------------------------------------------
# any hand


@array_equality
@dataclass
class GraspAnalysis(_Sections):
    """What :func:`analyze_grasp` computed (item access ``a["closure"]`` works as before).

    Attributes:
        grasp, w_ext, subspaces: the inputs and the decomposition.
        solutions: ``{6: ForceSolution, 5: ForceSolution}`` against ``w_ext``.
        sections: JSON-friendly "name", "num_contacts", "num_actuators", "contact_names", "w_ext", "mu",
            "subspaces", "closure", "problems", "squeeze_limit_N" (the largest min normal force [N]
            Problems 6 and 5 admit under the torque limits, :func:`~drake_grasp.analysis.squeeze_limit`;
            None without torque limits, or for a problem infeasible without one).
    """

    grasp: GraspModel
    w_ext: np.ndarray
    subspaces: Subspaces
    solutions: dict
    sections: dict

    def to_dict(self, *, matrices: bool = False) -> dict:
        """The report as plain JSON-ready values (dict of sections)."""
        out = dict(self.sections)
        if matrices:
            out["matrices"] = matrices_section(self.grasp, self.subspaces)
        return to_jsonable(out)

    def _items(self) -> dict:
        return self.sections


def analyze_grasp(grasp: GraspModel, w_ext, *, weights=(1.0, 10.0), name: str = "") -> GraspAnalysis:
    """G/H shapes and ranks, subspaces, closure, active closure, Problem 2, Problems 6 and 5 against ``w_ext``.

    Args:
        grasp: any grasp. w_ext: (6,) ``[torque; force]`` on the object in W about its origin [N·m; N].
        weights: (W1, W2) of Problem 5. name: a label for the text.
    """
    w = check_grasp(grasp).check_wrench(w_ext)
    sub = decompose(grasp)
    sols = {p: optimize_forces(grasp, w, problem=p, weights=weights, subspaces=sub) for p in (6, 5)}
    # The squeeze headroom: the largest min normal force each problem admits under the torque limits.
    squeeze = {str(p): squeeze_limit(grasp, w, p, weights=weights, subspaces=sub) if sols[p].success else None
               for p in (6, 5)} if grasp.has_torque_limits else None
    sections = {"name": name, "num_contacts": grasp.num_contacts, "num_actuators": grasp.num_actuators,
                "contact_names": list(grasp.contact_names), "w_ext": w, "mu": grasp.mu,
                "subspaces": _subspace_section(grasp, sub),
                "closure": _closure_section(grasp, w, sub, _noop, thresholds=False),
                "problems": {str(p): solution_summary(s, sub) for p, s in sols.items()},
                "squeeze_limit_N": squeeze}
    return GraspAnalysis(grasp=grasp, w_ext=w, subspaces=sub, solutions=sols, sections=to_jsonable(sections))
