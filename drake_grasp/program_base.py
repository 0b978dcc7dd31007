"""What the built-once force programs share (:mod:`drake_grasp.programs` builds on it).

The friction-cone constraint in either form (Lorentz cone or the paper's 2×2 LMI, eq. (3)),
argument checks, and :class:`BuiltOnceProgram`: the solver with its presets, the guard rows of
a fast program (:class:`~drake_grasp.solvers.GuardPolicy`) and the solve with its retries.
"""

from __future__ import annotations

import time
from collections.abc import Mapping

import numpy as np

from drake_grasp.errors import GraspInputError, ModelError, check_choice
from drake_grasp.grasp import real_number
from drake_grasp.solvers import (
    GuardPolicy,
    SolveInfo,
    check_options,
    fast_options,
    is_infeasible,
    make_solver,
    quiet_solver_log,
    safe_solve,
    solve_info,
    solver_key,
)

__all__ = ["CONES", "PROBLEMS", "BuiltOnceProgram", "add_friction_cone", "check_cone", "check_positive"]

CONES = ("lorentz", "lmi")
PROBLEMS = (4, 5, 6)

# 2×2 LMI of eq. (3) for x_i = (t1, t2, n): P = F_t1 t1 + F_t2 t2 + F_n n.
_F_T1 = np.array([[1.0, 0.0], [0.0, -1.0]])
_F_T2 = np.array([[0.0, 1.0], [1.0, 0.0]])


def check_cone(cone: str) -> str:
    return check_choice("cone", cone, CONES)


def check_positive(name: str, value: float, allow_zero: bool = False) -> float:
    value = real_number(name, value)
    if not np.isfinite(value) or value < 0 or (value == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise GraspInputError(f"{name} must be finite and {bound}; got {value!r}")
    return value


def add_friction_cone(prog, x_i, mu: float, cone: str, margin_var=None):
    """Adds ``P_i(x_i) ⪰ t I`` (t = margin_var, or 0) to prog; returns the binding."""
    if cone == "lorentz":
        A = np.array([[0.0, 0.0, mu], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
        if margin_var is None:
            return prog.AddLorentzConeConstraint(A, np.zeros(3), x_i)
        A = np.hstack([A, np.array([[-1.0], [0.0], [0.0]])])
        return prog.AddLorentzConeConstraint(A, np.zeros(3), np.concatenate([x_i, margin_var]))
    F = [np.zeros((2, 2)), _F_T1, _F_T2, mu * np.eye(2)]
    if margin_var is None:
        return prog.AddLinearMatrixInequalityConstraint(F, x_i)
    return prog.AddLinearMatrixInequalityConstraint(F + [-np.eye(2)], np.concatenate([x_i, margin_var]))


_SOLVED = SolveInfo(True, "kSolutionFound", None, None)  # solve(details=False) after a success
_NOT_CHECKED = (None, None)
_count = np.count_nonzero
_GUARDS = GuardPolicy()


class BuiltOnceProgram:
    """What the x-form and the reduced (z-form) programs share: the solver and its presets,
    the guard rows of a fast program and the solve with its retries.

    Subclasses build ``self.prog`` and set ``_torque`` (the torque-limit rows or None),
    ``_normal_bound`` (the min-normal-force rows or None) and implement ``_x_from``,
    ``_set_torque_rows`` and ``_set_normal_rows``.
    """

    GUARD_ROWS_HOLD = _GUARDS.hold_solves  # fast mode: solves that keep the guard rows in after a violation

    def _setup(self, num_contacts, num_actuators, *, problem, solver, solver_options, mu, mu_safety,
               min_normal_force, torque_limits, fast):
        self.problem = int(problem)
        self.n, self.q = int(num_contacts), int(num_actuators)
        if self.q < 1:
            raise ModelError("the force programs need at least one actuator (a grasp with no actuators has no "
                             "active forces: every force is passive, see force_closure)")
        if self.n < 1:
            raise ModelError("the force programs need at least one contact")
        mu = np.broadcast_to(np.asarray(mu, dtype=float), (self.n,))
        if not np.all(np.isfinite(mu)) or np.any(mu <= 0):
            raise GraspInputError(f"mu must be finite and > 0; got {mu!r}")
        self.mu_safety = check_positive("mu_safety", mu_safety)
        self.mu_design = mu / self.mu_safety
        self.min_normal_force = check_positive("min_normal_force", min_normal_force, allow_zero=True)
        self.torque_limits = bool(torque_limits)
        self.fast = bool(fast)
        self.solver_name = solver_key(solver)
        if solver_options is not None and not isinstance(solver_options, Mapping):
            raise GraspInputError(f"solver_options must be a dict of option names to values; got {solver_options!r}")
        options = dict(fast_options(solver)) if self.fast else {}
        options.update(solver_options or {})
        self._solver, self._options = make_solver(solver, options)
        self._user_options = solver_options
        self._default_options = None  # made on first use by a fast solve's retry
        self.build_count = 0
        self.fallback_count = 0
        self.rows_hold = 0  # fast mode: solves left with the guard rows in (its owner may set it)
        self.tau = None  # H x of the last solve() (q,) [N·m]
        self._limits = None  # (tau_min, tau_max, tau_offset) from update()
        self._inf_q_lo, self._inf_q_hi = np.full(self.q, -np.inf), np.full(self.q, np.inf)
        self._inf_n, self._minus_inf_n = np.full(self.n, np.inf), np.full(self.n, -np.inf)
        self._H = None
        self._tau_of = _NOT_CHECKED  # (x, H x) of the last guard check in this solve

    def _add_torque_rows(self, variables):
        """The torque-limit rows over ``variables`` (x or z); coefficients set by update/solve. Called
        last in a build (it also records whether the min-normal-force rows are a guard).

        Rows with both bounds infinite reach no solver: that is how a fast solve leaves them out.
        """
        self._torque = None
        # The min-normal-force rows are a guard of a fast program (the subclasses' _build set
        # _normal_bound before adding the torque rows, last).
        self._normal_guard = self.fast and self._normal_bound is not None
        if self.torque_limits and self.q > 0:
            self._torque = self.prog.AddLinearConstraint(np.zeros((self.q, len(variables))), self._inf_q_lo,
                                                         self._inf_q_hi, variables)
            self._torque.evaluator().set_description("joint torque limits")

    def _set_limits(self, tau_min, tau_max, tau_offset):
        """Keeps the torque limits: the rows are ``tau_min <= H x + tau_offset <= tau_max``."""
        self._limits = (self._inf_q_lo if tau_min is None else np.asarray(tau_min, dtype=float),
                        self._inf_q_hi if tau_max is None else np.asarray(tau_max, dtype=float), tau_offset)
        if self._torque is not None and not self.fast:  # fast: applied by solve() only if violated
            self._set_torque_rows(True)

    def _row_bounds(self):
        """(lo, hi) of the torque rows on H x: the limits less the offset."""
        lo, hi, offset = self._limits
        return (lo, hi) if offset is None else (lo - offset, hi - offset)

    def _has_guards(self) -> bool:
        """Fast mode with guard rows to apply: torque limits (given to update) or min normal forces."""
        return self.fast and ((self._torque is not None and self._limits is not None) or self._normal_guard)

    def _violates_guards(self, x) -> bool:
        if self._torque is not None and self._limits is not None:
            lo, hi, offset = self._limits
            tau = self._H @ x
            self._tau_of = (x, tau)  # solve() takes it when x is the answer
            u = tau if offset is None else tau + offset
            if _count(u < lo) or _count(u > hi):
                return True
        # "some n_i < f_min": for a finite x the test min() < f_min was (count_nonzero: no numpy Python wrapper)
        return self._normal_guard and bool(_count(x[2::3] < self.min_normal_force))

    def _set_guard_rows(self, on: bool):
        if self._torque is not None and self._limits is not None:
            self._set_torque_rows(on)
        if self._normal_guard:
            self._set_normal_rows(on)

    def check_options(self) -> str | None:
        """None if the solver accepts this program's options, else why (:func:`~drake_grasp.solvers.check_options`)."""
        return check_options(self._solver, self._options, self.solver_name)

    def _solve_once(self, options, details=True):
        result, info = safe_solve(self._solver, self.prog, options, self.solver_name, self._result,
                                  retry_almost=details)
        if result is None:
            return None, info
        if details or not result.is_success():
            info = solve_info(self.solver_name, result)
            if not info.success:
                return None, info
        else:
            info = _SOLVED
        return self._x_from(result.get_x_val()), info

    def _with_guard_rows(self, options, details=True):
        """Solves with the guard rows (torque limits, min normal forces) in, then takes them out."""
        self._set_guard_rows(True)
        try:
            return self._solve_once(options, details)
        finally:
            self._set_guard_rows(False)

    def solve(self, details: bool = True):
        """Solves with the current coefficients. Returns ``(x, success, info, wall_time_s)``;
        ``x`` (3n,) [N] is NaN when the solve failed. Sets ``tau`` to ``H x`` (q,) [N·m] (NaN when failed).

        A fast program solves without its guard rows and re-solves with them only when the
        optimum breaks one (:class:`~drake_grasp.solvers.GuardPolicy`; ``rows_hold`` is the
        count of solves left with the rows in, read and updated here). A failed fast solve
        other than an infeasibility is retried with the solver's default options, all rows
        in. A solver exception is a failed solve (its status names it), never raised.

        ``details=False`` skips reading the solver's details after a success (a controller's
        hot path): ``info.status`` is then "kSolutionFound", without the solver's own status,
        iterations or time. A failure always reports them.
        """
        t0 = time.perf_counter()
        guarded = self._has_guards()
        with quiet_solver_log(self.fast):  # every fast attempt; a failure is retried below
            if guarded:
                x, info, self.rows_hold, resolved = _GUARDS.solve(
                    lambda: self._solve_once(self._options, details),
                    lambda: self._with_guard_rows(self._options, details),
                    self._violates_guards, self.rows_hold)
                self.fallback_count += int(resolved)
            else:
                x, info = self._solve_once(self._options, details)
        if self.fast and x is None and not is_infeasible(info.status):
            # A numerical failure of the loose settings: the default settings, all rows in.
            self.fallback_count += 1
            if self._default_options is None:
                self._default_options = make_solver(self.solver_name, self._user_options)[1]
            x, info = self._with_guard_rows(self._default_options, details) if guarded else \
                self._solve_once(self._default_options, details)
        if x is None:
            x, self.tau = np.full(3 * self.n, np.nan), np.full(self.q, np.nan)
        else:
            checked, tau = self._tau_of
            self.tau = tau if checked is x else self._H @ x
        self._tau_of = _NOT_CHECKED
        return x, info.success, info, time.perf_counter() - t0


