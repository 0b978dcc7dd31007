"""Problems 4, 5, 6 under every solver × cone: :func:`solver_comparison` → :class:`SolverComparison`.

The objective of each solve is compared with Clarabel's on Lorentz cones (the reference);
the text is :func:`drake_grasp.text.format_solver_comparison`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

from drake_grasp.analysis import optimize_forces
from drake_grasp.errors import GraspInputError
from drake_grasp.export import to_jsonable
from drake_grasp.grasp import GraspModel
from drake_grasp.solvers import SOLVERS, available_solvers, is_infeasible
from drake_grasp.subspaces import decompose

__all__ = ["SolverComparison", "solver_comparison"]


def _noop(_msg: str) -> None:
    pass




@dataclass
class SolverComparison:
    """What :func:`solver_comparison` measured (item access ``cmp["rows"]`` works as before).

    Attributes:
        rows: one dict per solver × cone × problem: solver, cone, problem, success, status, cost,
            deviation (|cost - Clarabel-Lorentz cost|), iterations, solve_time [s], passive_internal_norm.
        reference: Clarabel-Lorentz cost per problem ("4", "5", "6").
        max_deviation: per problem, over the successful rows.
        available, solvers, cones, problems: what was available and asked for.
        disagreements: per problem ("6") on which the available solver × cone pairs do not all say
            the same (solved, infeasible or failed), each pair's verdict ({"scs/lorentz": "solved", ...});
            empty when they agree. The deviation covers the solved rows only: a solver calling
            "solved" what another calls infeasible shows here, not there.
    """

    rows: list
    reference: dict
    max_deviation: dict
    available: list
    solvers: list
    cones: list
    problems: list
    disagreements: dict = field(default_factory=dict)

    def to_json(self, **kwargs) -> str:
        """:meth:`to_dict` as a JSON string (default indent 2)."""
        kwargs.setdefault("indent", 2)
        return json.dumps(self.to_dict(), **kwargs)

    def __getitem__(self, key: str):
        return self.to_dict()[key]

    def to_dict(self) -> dict:
        """The fields as a JSON-friendly dict (keys "rows", "reference", "max_deviation", "available", ...)."""
        return to_jsonable({"rows": self.rows, "reference": self.reference, "max_deviation": self.max_deviation,
                            "available": self.available, "solvers": self.solvers, "cones": self.cones,
                            "problems": self.problems, "disagreements": self.disagreements})


def solver_comparison(grasp: GraspModel | None = None, w_ext=None, *, problems=(4, 5, 6), solvers=None,
                      cones=("lorentz", "lmi"), weights=(1.0, 10.0), progress=None) -> SolverComparison:
    """Problems 4, 5, 6 under every solver × cone; objective deviation from Clarabel-Lorentz.

    Args:
        grasp, w_ext: defaults to the paper's example at mu = 1.
        solvers: names (default: all of "clarabel", "scs", "csdp"; unavailable ones are listed with
            status "unavailable").

    Returns:
        :class:`SolverComparison`.
    """
    progress = progress or _noop
    if grasp is None:
        from drake_grasp.example import paper_example

        grasp, w_ext = paper_example(1.0)
    w = grasp.check_wrench(w_ext)
    sub = decompose(grasp)
    if isinstance(solvers, str):
        solvers = [solvers]
    if isinstance(solvers, (bytes, bytearray)):
        raise GraspInputError(f"solvers must be a solver name or a list of them (None: all); got {solvers!r}")
    try:  # any iterable of names (a set, a generator)
        solvers = None if solvers is None else list(solvers)
    except TypeError:
        solvers = [solvers]
    if solvers is not None and (not solvers or not all(isinstance(n, str) for n in solvers)):
        raise GraspInputError(f"solvers must be a solver name or a list of them (None: all); got {solvers!r}")
    solvers = [name.lower() for name in solvers] if solvers is not None else list(SOLVERS)
    unknown = [name for name in solvers if name not in SOLVERS]
    if unknown:  # (e.g. "mosek": drake_grasp drives Clarabel, SCS and CSDP only, licensed or not)
        raise GraspInputError(f"solvers must be among {sorted(SOLVERS)}; got {unknown}")
    avail = available_solvers()
    reference = {}
    if "clarabel" in avail:
        for p in problems:
            ref = optimize_forces(grasp, w, problem=p, weights=weights, subspaces=sub)
            reference[str(p)] = ref.cost if ref.success else float("nan")
    rows = []
    for name in solvers:
        for cone in cones:
            for p in problems:
                if name not in avail:
                    rows.append({"solver": name, "cone": cone, "problem": p, "success": False,
                                 "status": "unavailable"})
                    continue
                progress(f"{name} / {cone} / Problem {p}")
                sol = optimize_forces(grasp, w, problem=p, weights=weights, solver=name, cone=cone, subspaces=sub)
                ref = reference.get(str(p), float("nan"))
                rows.append({
                    "solver": name, "cone": cone, "problem": p, "success": sol.success, "status": sol.status,
                    "cost": sol.cost, "deviation": abs(sol.cost - ref) if sol.success else float("nan"),
                    "iterations": sol.iterations, "solve_time": sol.solve_time,
                    "passive_internal_norm": sol.passive_internal_norm,
                })
    max_dev, disagree = {}, {}
    for p in problems:
        devs = [r["deviation"] for r in rows if r["problem"] == p and r.get("success")]
        max_dev[str(p)] = max(devs) if devs else float("nan")
        verdicts = {f"{r['solver']}/{r['cone']}": "solved" if r["success"] else
                    "infeasible" if is_infeasible(r["status"]) else "failed"
                    for r in rows if r["problem"] == p and r["status"] != "unavailable"}
        if len(set(verdicts.values())) > 1:
            disagree[str(p)] = verdicts
    return SolverComparison(rows=to_jsonable(rows), reference=to_jsonable(reference),
                            max_deviation=to_jsonable(max_dev), available=list(avail), solvers=solvers,
                            cones=list(cones), problems=list(problems), disagreements=disagree)
