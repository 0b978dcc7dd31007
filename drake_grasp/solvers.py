"""Choosing a MathematicalProgram solver and reading its result uniformly.

The names are lower case: ``"clarabel"``, ``"scs"``, ``"csdp"``. Clarabel and SCS
take Lorentz cones natively (Drake hands them 2×2 LMIs as size-3 second-order
cones); CSDP solves a real SDP.
"""

from __future__ import annotations

import copy
import logging
import math
from collections.abc import Mapping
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

from drake_grasp.errors import GraspInputError, SolverUnavailableError, check_choice

__all__ = [
    "PRESETS",
    "SOLVERS",
    "GuardPolicy",
    "SolveInfo",
    "available_solvers",
    "check_options",
    "fast_options",
    "make_solver",
    "quiet_solver_log",
    "safe_solve",
    "solver_preset",
    "is_infeasible",
    "solve_info",
    "solver_key",
]

SOLVERS = {"clarabel": ClarabelSolver, "scs": ScsSolver, "csdp": CsdpSolver}

# Tolerances tighter than the defaults so the three solvers agree to ~1e-6 on
# the paper's example; SCS is first order and needs many iterations for that.
_DEFAULT_OPTIONS = {
    "clarabel": {},
    "scs": {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 200000},
    # CSDP takes no free variables: Drake removes them through the null space of the equality rows (7-20x
    # faster here than a Lorentz-cone slack at the same accuracy, and it certifies infeasibility the slack
    # form left as return_code 7; measured on the k-finger examples, k = 4 and 6).
    "csdp": {"drake::RemoveFreeVariableMethod": int(RemoveFreeVariableMethod.kNullspace)},
}


# The controller's settings: Clarabel's tolerances loosened from 1e-8 to 1e-7 (torques within
# ~1e-7 N·m of the default-tolerance optimum) and no equilibration (it costs more than it gives on
# these small, well scaled problems).
_CONTROLLER_OPTIONS = {
    "clarabel": {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-7, "equilibrate_enable": 0},
    "scs": {},
    "csdp": {},
}
# The real-time preset: the controller's settings plus no iterative refinement and no presolve (it
# has nothing to remove: no infinite bounds reach Clarabel). benchmarks/README.md has the measurements.
_FAST_OPTIONS = {
    key: dict(opts, **({"iterative_refinement_enable": 0, "presolve_enable": 0} if key == "clarabel" else {}))
    for key, opts in _CONTROLLER_OPTIONS.items()
}
PRESETS = ("default", "controller", "fast")


# CSDP's parameters (its param.csdp names, read case-insensitively), beside Drake's "drake::..." options.
_CSDP_PARAMETERS = frozenset({"axtol", "atytol", "objtol", "pinftol", "dinftol", "maxiter", "minstepfrac",
                              "maxstepfrac", "minstepp", "minstepd", "usexzgap", "tweakgap", "affine",
                              "printlevel", "perturbobj", "fastmode"})


def solver_key(name) -> str:
    """The canonical (lower-case) name of a solver given in any case; GraspInputError for an unknown one."""
    key = name.lower() if isinstance(name, str) else None
    if key not in SOLVERS:
        raise GraspInputError(f"solver must be one of {sorted(SOLVERS)}; got {name!r}")
    return key


def solver_preset(name: str, preset: str = "default") -> dict:
    """Options for solver ``name`` under ``preset`` (a new dict, on top of drake_grasp's defaults).

    Args:
        name: "clarabel", "scs" or "csdp".
        preset: "default" (none beyond drake_grasp's defaults), "controller" (the
            controller's tolerances) or "fast" (the real-time preset of
            :class:`~drake_grasp.programs.ForceProgram` ``fast=True``).
    """
    key = solver_key(name)
    check_choice("preset", preset, PRESETS)
    table = {"default": {}, "controller": _CONTROLLER_OPTIONS[key], "fast": _FAST_OPTIONS[key]}
    return dict(table[preset])


def fast_options(name: str) -> dict:
    """Solver options for a real-time loop: ``solver_preset(name, "fast")``.

    Returns a new dict to pass as ``make_solver(name, options)``; empty for
    solvers without a preset. Raises ValueError for an unknown name.
    """
    return solver_preset(name, "fast")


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
        GraspInputError (a ValueError): an unknown name, or options that are not a mapping.
        SolverUnavailableError: when the
        solver is not available in this pydrake build.
    """
    key = solver_key(name)
    solver = SOLVERS[key]()
    if not (solver.available() and solver.enabled()):
        raise SolverUnavailableError(f"solver {key!r} is not available in this pydrake build")
    if options is not None and not isinstance(options, Mapping):
        raise GraspInputError(f"solver_options must be a dict of option names to values; got {options!r}")
    if key == "csdp":  # CSDP ignores a name it does not know (it prints a line and solves on)
        unknown = sorted(str(k) for k in (options or {}) if str(k).lower() not in _CSDP_PARAMETERS
                         and not str(k).startswith("drake::"))
        if unknown:
            raise GraspInputError(f"solver_options {unknown} are not CSDP parameters (CSDP would ignore them "
                                  f"silently); its parameters: {sorted(_CSDP_PARAMETERS)}")
    opts = SolverOptions()
    merged = dict(_DEFAULT_OPTIONS[key])
    merged.update(options or {})
    for option, value in merged.items():
        if isinstance(value, bool):
            value = int(value)
        try:
            opts.SetOption(solver.solver_id(), option, value)
        except TypeError:  # the binding takes str keys and int, float or str values only
            raise GraspInputError(f"solver_options[{option!r}] = {value!r}: option names are strings and values "
                                  "int, float or str") from None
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


# A reduced-accuracy answer (SCS "solved inaccurate", scs_status 2, e.g. stopped by max_iters) and every
# CSDP answer count as solved only if their primal and dual objectives agree to this,
# relative to max(1, |objectives|): feasibility alone (check_residuals) does not make it the optimum
# (an SCS capped at 100 iterations "solved" Problem 6 with cost 0.275 for 0.208). Clarabel's
# "AlmostSolved" has no objectives to compare in Drake's details: safe_solve re-solves it once with the
# equilibration toggled (a Problem 6 at forces of 1e6 N had come out 3.6 % high; the re-solve gives the
# optimum), and what stays AlmostSolved counts as solved, where the callers check its residuals
# (optimize_forces, active_feasibility, the resistances; the three-finger hand's check that the weight
# alone is held stays AlmostSolved either way).
INACCURATE_GAP_RTOL = 1e-4


def solve_info(name: str, result: MathematicalProgramResult) -> SolveInfo:
    """Reads a result's status, iteration count and time uniformly across solvers (``name`` in any case)."""
    name = str(name).lower()
    code = result.get_solution_result()
    sr = _RESULT_NAMES.get(int(code)) or code.name
    details = result.get_solver_details()
    iterations, solver_time, native, gap = None, None, None, None
    if name == "clarabel":
        iterations, solver_time, native = int(details.iterations), float(details.solve_time), details.status
    elif name == "scs":
        iterations = int(details.iter)
        solver_time = float(details.scs_solve_time) * 1e-3  # SCS reports milliseconds
        native = f"scs_status={details.scs_status}"
        if int(details.scs_status) == 2:
            gap = _relative_gap(details.primal_objective, details.dual_objective)
    elif name == "csdp":
        native = f"return_code={details.return_code}"
        # Every answer, not only a partial success (3): with Drake's free-variable removal CSDP said
        # return_code 0 on a resistance at 3.6e-4 of its optimum (primal 5.4e-11, dual 2.6e-3), and
        # with objtol=1 on a Problem 6 at 19 times its cost.
        gap = _relative_gap(details.primal_objective, details.dual_objective)
    status = sr if native is None else f"{sr} ({native})"
    success = code == SolutionResult.kSolutionFound
    if success and name == "clarabel" and native == "AlmostSolved":
        # Clarabel's reduced tolerances (safe_solve has already re-solved once with its equilibration toggled):
        # counted as solved (the callers check the residuals); Drake's details carry no objectives to check
        # the gap with, so the status says so.
        status += "; reduced accuracy, optimality not shown"
    if success and gap is not None and not gap <= INACCURATE_GAP_RTOL:
        success = False
        status += f"; reduced accuracy, not shown optimal: relative duality gap {gap:.2g} > {INACCURATE_GAP_RTOL:g}"
    return SolveInfo(success, status, iterations, solver_time)


def is_infeasible(status: str) -> bool:
    """A status (``SolveInfo.status``) that says the constraints are infeasible (primal), not "DualInfeasible"
    (an unbounded program, e.g. a resistance past Clarabel's range: a failed solve, not "holds nothing")."""
    return "kInfeasibleConstraints" in status or "PrimalInfeasible" in status


def _relative_gap(primal, dual) -> float:
    p, d = float(primal), float(dual)
    if not (math.isfinite(p) and math.isfinite(d)):
        return math.inf
    return abs(p - d) / max(1.0, abs(p), abs(d))


def safe_solve(solver, prog, options, name: str, result=None, retry_almost: bool = True):
    """``solver.Solve(prog, None, options[, result])``, with an exception turned into a failed solve.

    Returns ``(result, info)``; ``result`` is None when the solver raised (e.g. an unknown
    option), and ``info.status`` then names the exception. A controller must never let a
    solver error escape its update. Clarabel's "AlmostSolved" (not an optimum, see
    :func:`solve_info`) is solved once more with its equilibration toggled, which settles it on
    these programs (the three-finger hand's resistances: every direction), unless ``retry_almost``
    is False (a controller's fast path, which checks residuals instead).
    """
    name = str(name).lower()  # ("Clarabel" skipped the AlmostSolved re-solve: another answer than "clarabel")
    try:
        if result is None:
            result = solver.Solve(prog, None, options)
        else:
            solver.Solve(prog, None, options, result)
        if retry_almost and name == "clarabel" and result.get_solution_result() == SolutionResult.kSolutionFound \
                and result.get_solver_details().status == "AlmostSolved":
            retry = copy.copy(options) if options is not None else SolverOptions()
            current = retry.options.get("Clarabel", {}).get("equilibrate_enable", 1)
            retry.SetOption(solver.solver_id(), "equilibrate_enable", 0 if current else 1)
            again = solver.Solve(prog, None, retry)  # kept only if it settles: the first answer may be usable
            if again.get_solution_result() == SolutionResult.kSolutionFound \
                    and again.get_solver_details().status == "Solved":
                result = again
    except (RuntimeError, ValueError, TypeError) as exc:
        message = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        return None, SolveInfo(False, f"SolverException ({name}: {message})", None, None)
    return result, None


def check_options(solver, options, name: str) -> str | None:
    """Solves a one-variable LP with ``solver`` and ``options`` (SolverOptions): None if the
    solver accepts them, else the status naming its exception (e.g. an unknown option name).
    Drake checks option names only inside Solve; a controller checks them at construction."""
    from pydrake.solvers import MathematicalProgram

    prog = MathematicalProgram()
    v = prog.NewContinuousVariables(1, "v")
    prog.AddLinearCost([1.0], 0.0, v)
    prog.AddBoundingBoxConstraint(0.0, 1.0, v)
    result, info = safe_solve(solver, prog, options, str(name).lower())
    return None if result is not None else info.status


class _DropSolverStatus(logging.Filter):
    """Drops Drake's INFO line "Clarabel returns <status>" while active."""

    depth = 0

    def filter(self, record: logging.LogRecord) -> bool:
        return not (self.depth and record.levelno <= logging.INFO and str(record.msg).startswith("Clarabel returns"))


_DROP = _DropSolverStatus()
logging.getLogger("drake").addFilter(_DROP)


class _QuietSolverLog:
    """The context manager :func:`quiet_solver_log` returns (its count lives in ``_DROP``, so one
    instance serves nested and repeated blocks; a class, not a generator: a controller enters
    one every solve)."""

    __slots__ = ("active",)

    def __init__(self, active: bool):
        self.active = active

    def __enter__(self):
        if self.active:
            _DROP.depth += 1
        return None

    def __exit__(self, *exc_info):
        if self.active:
            _DROP.depth -= 1
        return False


_QUIET, _NOT_QUIET = _QuietSolverLog(True), _QuietSolverLog(False)


def quiet_solver_log(active: bool = True):
    """Silences Drake's "Clarabel returns <status>" INFO line inside the block (when ``active``).

    A fast attempt may stop with InsufficientProgress or NumericalError (e.g. on an infeasible
    Problem 6); it is then retried with the default settings, whose status is the one reported.
    Without this a controller on such a stretch logs a line every period. Only that message is
    dropped, only inside the block; the retry outside it logs as usual.
    """
    return _QUIET if active else _NOT_QUIET


@dataclass(frozen=True)
class GuardPolicy:
    """When to solve with the guard rows (torque limits, minimum normal forces) of a fast program.

    A fast program leaves its guard rows out of the first solve: the optimum over the larger
    set is optimal for the smaller one whenever it lies in it. When the optimum breaks a guard
    row the problem is re-solved with the rows in, and they stay in for the next
    ``hold_solves`` solves, so a hand working at its limits solves once a step, not twice.

    The count of solves left with the rows in is loop memory: its owner passes it in and
    keeps what :meth:`solve` returns (a controller keeps it in its Context).
    """

    hold_solves: int = 20

    def solve(self, solve_free, solve_guarded, violates, rows_hold: int):
        """Runs one guarded solve.

        Args:
            solve_free: ``() -> (x or None, info)``, the solve without the guard rows.
            solve_guarded: ``() -> (x or None, info)``, the solve with them.
            violates: ``(x) -> bool``, whether x breaks a guard row.
            rows_hold: solves left with the rows in (0: try without).

        Returns:
            ``(x, info, rows_hold_after, resolved)``; ``resolved`` is True when the free
            optimum broke a guard and the problem was solved again with the rows.
        """
        if rows_hold > 0:
            x, info = solve_guarded()
            return x, info, rows_hold - 1, False
        x, info = solve_free()
        if x is not None and violates(x):
            x, info = solve_guarded()
            return x, info, self.hold_solves, True
        return x, info, 0, False
