"""Choosing a MathematicalProgram solver and reading its result uniformly.

The names are lower case: ``"clarabel"``, ``"scs"``, ``"csdp"``. Clarabel and SCS
take Lorentz cones natively (Drake hands them 2×2 LMIs as size-3 second-order
cones); CSDP solves a real SDP.
"""

from __future__ import annotations

from dataclasses import dataclass

from pydrake.solvers import (
    ClarabelSolver,
    CsdpSolver,
    MathematicalProgramResult,
    RemoveFreeVariableMethod,
    ScsSolver,
    SolutionResult,
    SolverOptions,
)

from drake_grasp.errors import SolverUnavailableError

__all__ = ["SOLVERS", "available_solvers", "fast_options", "make_solver", "SolveInfo", "solve_info"]

SOLVERS = {"clarabel": ClarabelSolver, "scs": ScsSolver, "csdp": CsdpSolver}

# Tolerances tighter than the defaults so the three solvers agree to ~1e-6 on
# the paper's example; SCS is first order and needs many iterations for that.
_DEFAULT_OPTIONS = {
    "clarabel": {},
    "scs": {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 200000},
    "csdp": {"drake::RemoveFreeVariableMethod": int(RemoveFreeVariableMethod.kLorentzConeSlack)},
}


# The controller's preset (benchmarks/README.md has the measurements): Clarabel's
# tolerances loosened from 1e-8 to 1e-7, equilibration and iterative refinement
# off (they cost more than they give on these small, well scaled problems),
# presolve off (it has nothing to remove: no infinite bounds reach Clarabel).
_FAST_OPTIONS = {
    "clarabel": {
        "tol_gap_abs": 1e-7,
        "tol_gap_rel": 1e-7,
        "tol_feas": 1e-7,
        "equilibrate_enable": 0,
        "iterative_refinement_enable": 0,
        "presolve_enable": 0,
    },
    "scs": {},
    "csdp": {},
}


def fast_options(name: str) -> dict:
    """Solver options for a real-time loop (:class:`~drake_grasp.problems.ForceProgram` ``fast=True``).

    Returns a new dict to pass as ``make_solver(name, options)``; empty for
    solvers without a preset. Raises ValueError for an unknown name.
    """
    key = str(name).lower()
    if key not in SOLVERS:
        raise ValueError(f"solver must be one of {sorted(SOLVERS)}; got {name!r}")
    return dict(_FAST_OPTIONS[key])


def available_solvers() -> list[str]:
    """Names of the solvers usable here (available in the wheel and enabled)."""
    return [name for name, cls in SOLVERS.items() if cls().available() and cls().enabled()]


def make_solver(name: str, options: dict | None = None):
    """Returns ``(solver, SolverOptions)`` for a solver name.

    Args:
        name: "clarabel", "scs" or "csdp".
        options: solver-specific options passed through ``SetOption`` (they
            override drake_grasp's defaults; booleans become 0/1).

    Raises:
        ValueError: for an unknown name. SolverUnavailableError: when the
        solver is not available in this pydrake build.
    """
    key = str(name).lower()
    if key not in SOLVERS:
        raise ValueError(f"solver must be one of {sorted(SOLVERS)}; got {name!r}")
    solver = SOLVERS[key]()
    if not (solver.available() and solver.enabled()):
        raise SolverUnavailableError(f"solver {key!r} is not available in this pydrake build")
    opts = SolverOptions()
    merged = dict(_DEFAULT_OPTIONS[key])
    merged.update(options or {})
    for option, value in merged.items():
        if isinstance(value, bool):
            value = int(value)
        opts.SetOption(solver.solver_id(), option, value)
    return solver, opts


@dataclass(frozen=True)
class SolveInfo:
    """What a solve reported: Drake's SolutionResult name, the solver's own status,
    iterations (None where the solver reports none) and the solver's time [s]."""

    success: bool
    status: str
    iterations: int | None
    solver_time: float | None


_RESULT_NAMES = {int(v): k for k, v in SolutionResult.__members__.items()}


def solve_info(name: str, result: MathematicalProgramResult) -> SolveInfo:
    """Reads a result's status, iteration count and time uniformly across solvers."""
    code = result.get_solution_result()
    sr = _RESULT_NAMES.get(int(code)) or code.name
    details = result.get_solver_details()
    iterations, solver_time, native = None, None, None
    if name == "clarabel":
        iterations, solver_time, native = int(details.iterations), float(details.solve_time), details.status
    elif name == "scs":
        iterations = int(details.iter)
        solver_time = float(details.scs_solve_time) * 1e-3  # SCS reports milliseconds
        native = f"scs_status={details.scs_status}"
    elif name == "csdp":
        native = f"return_code={details.return_code}"
    status = sr if native is None else f"{sr} ({native})"
    return SolveInfo(code == SolutionResult.kSolutionFound, status, iterations, solver_time)
