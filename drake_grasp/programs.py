"""The paper's force problems built once as MathematicalPrograms: :class:`ForceProgram`.

A controller re-solves Problem 4, 5 or 6 every step for a new (G, H, w_ext); building a
program in Python costs about as much as solving it, so the program is built once and
only its coefficients change (``update``), then ``solve``.

Friction cones are written either as Lorentz cones ``||(t1, t2)|| <= mu n``
(``cone="lorentz"``) or as the paper's 2×2 LMIs
``[[mu n + t1, t2], [t2, mu n - t1]] ⪰ 0`` (``cone="lmi"``, eq. (3)); the two
describe the same set. Costs are norms, not squared norms: with squared norms
Problem 5 does not drive the passive internal force to zero.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.solvers import MathematicalProgram, MathematicalProgramResult

from drake_grasp._bases import active_internal_basis
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel
from drake_grasp.program_base import (
    CONES,
    PROBLEMS,
    BuiltOnceProgram,
    add_friction_cone,
    check_cone,
    check_positive,
)
from drake_grasp.subspaces import decompose

__all__ = ["CONES", "PROBLEMS", "ForceProgram", "ReducedForceProgram", "add_friction_cone", "check_cone",
           "check_positive"]

_reduce = np.add.reduce


def _check_finite(*named) -> None:
    """A GraspInputError naming the first non-finite coefficient array (None entries skipped): Drake's
    UpdateCoefficients ends the process on NaN (a failed DRAKE_DEMAND). One reduction per array, summed
    (~1 µs each; the names are looked for only when the sum is not finite)."""
    total = 0.0
    for _, value in named:
        if value is not None:
            total += _reduce(value, axis=None) if isinstance(value, np.ndarray) else _reduce(np.ravel(value))
    if not math.isfinite(total):
        for name, value in named:
            if value is not None and not np.all(np.isfinite(value)):
                raise GraspInputError(f"{name} has non-finite entries (NaN or inf)")


class ForceProgram(BuiltOnceProgram):
    """Problem 4, 5 or 6 over the contact forces x, built once, re-solved with new coefficients.

    Decision variables: the stacked contact force x (3n,) and one slack per norm in the
    cost. Constraints: ``G x = -w_ext`` (Problem 6 adds ``V_PI^T x = 0``, i.e. x = x0 +
    V_AI z), a friction cone per contact with ``mu / mu_safety``, ``n_i >= min_normal_force``,
    and ``tau_min - tau_offset <= H x <= tau_max - tau_offset``.

    Args:
        num_contacts, num_actuators: n and q, fixed for the program's life.
        problem: 4 (min ||tau||), 5 (min W1||tau|| + W2||x_PI||) or 6 (min ||tau||, x_PI = 0).
        weights: (W1, W2) for Problem 5.
        solver: "clarabel", "scs" or "csdp"; solver_options: passed to SetOption
            (with ``fast=True`` they override :func:`~drake_grasp.solvers.fast_options`).
        cone: "lorentz" or "lmi".
        mu: scalar or (n,) friction coefficients; mu_safety: divisor (>= 1 makes the design
            cone narrower than the true one).
        min_normal_force: lower bound on every normal force [N].
        torque_limits: include the torque-limit rows.
        num_passive_internal: r = dim U_PI (Problems 5 and 6); a different r in ``update``
            rebuilds the program (counted in ``build_count``).
        fast: the controller's preset, same problem and optimum, fewer rows: the solver's
            fast options; no ``n_i >= 0`` rows when ``min_normal_force`` is 0 (the cone
            implies them); the torque and min-normal-force rows as guard rows (see
            :meth:`solve`); Problem 6 on Clarabel minimizes ``||H x||²`` as a QP (one
            minimizer with ``||H x||``: H is injective on U_AI).
        form: "x" (this class) or "z": ``ForceProgram(form="z", ...)`` returns a
            :class:`ReducedForceProgram` for Problem 6 (kept for compatibility).
    """

    def __new__(cls, *args, form: str = "x", **kwargs):
        if form == "z":
            if kwargs.get("problem", 6) != 6 or kwargs.get("cone", "lorentz") != "lorentz":
                raise ValueError(f"form='z' is for Problem 6 with cone='lorentz'; got problem="
                                 f"{kwargs.get('problem')!r}, cone={kwargs.get('cone')!r}")
            kwargs.pop("problem", None), kwargs.pop("cone", None), kwargs.pop("weights", None)
            return ReducedForceProgram(*args, **kwargs)
        if form != "x":
            raise ValueError(f"form must be one of ('x', 'z'); got {form!r}")
        return super().__new__(cls)

    def __init__(self, num_contacts: int, num_actuators: int, *, problem: int = 6, weights=(1.0, 10.0),
                 solver: str = "clarabel", solver_options: dict | None = None, cone: str = "lorentz",
                 mu=1.0, mu_safety: float = 1.0, min_normal_force: float = 0.0, torque_limits: bool = True,
                 num_passive_internal: int = 0, fast: bool = False, form: str = "x"):
        if problem not in PROBLEMS:
            raise GraspInputError(f"problem must be one of {PROBLEMS}; got {problem!r}")
        self.form = "x"
        self.cone = check_cone(cone)
        try:
            w1, w2 = (float(v) for v in weights)
        except (TypeError, ValueError):
            raise GraspInputError(f"weights must be a pair (W1, W2) of numbers; got {weights!r}") from None
        if not (np.isfinite(w1) and np.isfinite(w2) and w1 > 0 and w2 >= 0):
            raise GraspInputError(f"weights must be (W1 > 0, W2 >= 0), finite; got {weights!r}")
        self.weights = (w1, w2)
        self._setup(num_contacts, num_actuators, problem=problem, solver=solver, solver_options=solver_options,
                    mu=mu, mu_safety=mu_safety, min_normal_force=min_normal_force, torque_limits=torque_limits,
                    fast=fast)
        # ||H x||² has the minimizer of ||H x|| only where that is unique (Problem 6, not 4 or 5).
        self._squared = self.fast and self.problem == 6 and str(solver).lower() == "clarabel"
        self._build(int(num_passive_internal))

    def _build(self, r: int):
        n, q, m = self.n, self.q, 3 * self.n
        prog = self.prog = MathematicalProgram()
        self.r = r
        self.x = prog.NewContinuousVariables(m, "x")
        self._tau_cone = self._quad_cost = self._pi_cone = None
        if self._squared:
            self._quad_cost = prog.AddQuadraticCost(np.zeros((m, m)), np.zeros(m), self.x, is_convex=True)
            self._quad_cost.evaluator().set_description("||H x||^2")
        else:
            self.s_tau = prog.NewContinuousVariables(1, "s_tau")
            prog.AddLinearCost([self.weights[0] if self.problem == 5 else 1.0], 0.0, self.s_tau)
            self._A_tau = np.zeros((1 + q, 1 + m))
            self._A_tau[0, 0] = 1.0
            self._tau_cone = prog.AddLorentzConeConstraint(self._A_tau, np.zeros(1 + q),
                                                           np.concatenate([self.s_tau, self.x]))
            self._tau_cone.evaluator().set_description("||H x|| <= s_tau")
        if self.problem == 5 and r > 0:
            self.s_pi = prog.NewContinuousVariables(1, "s_pi")
            prog.AddLinearCost([self.weights[1]], 0.0, self.s_pi)
            self._A_pi = np.zeros((1 + r, 1 + m))
            self._A_pi[0, 0] = 1.0
            self._pi_cone = prog.AddLorentzConeConstraint(self._A_pi, np.zeros(1 + r),
                                                          np.concatenate([self.s_pi, self.x]))
            self._pi_cone.evaluator().set_description("||V_PI^T x|| <= s_pi")
        rows = 6 + (r if self.problem == 6 else 0)
        self._A_eq, self._b_eq = np.zeros((rows, m)), np.zeros(rows)
        self._eq = prog.AddLinearEqualityConstraint(self._A_eq, np.zeros(rows), self.x)
        self._eq.evaluator().set_description("G x = -w_ext" + (", V_PI^T x = 0" if self.problem == 6 else ""))
        self._cones = [add_friction_cone(prog, self.x[3 * i : 3 * i + 3], float(self.mu_design[i]), self.cone)
                       for i in range(n)]
        for i, c in enumerate(self._cones):
            c.evaluator().set_description(f"friction cone {i}")
        self._normal_bound = None
        if not (self.fast and self.min_normal_force == 0.0):  # mu n >= |f_t| already gives n >= 0
            # Fast: a guard row, out of the first solve (an infinite bound reaches no solver).
            self._normal_bound = prog.AddBoundingBoxConstraint(
                self._minus_inf_n if self.fast else np.full(n, self.min_normal_force), self._inf_n, self.x[2::3])
            self._normal_bound.evaluator().set_description("min normal force")
        self._add_torque_rows(self.x)
        self._x_index = np.array(prog.FindDecisionVariableIndices(self.x))
        self._result = MathematicalProgramResult()  # reused by every solve
        self.build_count += 1

    def update(self, G, H, w_ext, V_PI=None, tau_min=None, tau_max=None, tau_offset=None):
        """Sets the coefficients for the next :meth:`solve` (hot path: only a finiteness check, GraspInputError).

        Args:
            G: (6, 3n); H: (q, 3n); w_ext: (6,) [torque; force] on the object about its origin, in W.
            V_PI: (3n, r) orthonormal basis of U_PI (Problems 5 and 6).
            tau_min, tau_max: (q,) limits [N·m]; tau_offset: (q,) torque added to H x by the
                caller (e.g. gravity compensation) [N·m].
        """
        _check_finite(("G", G), ("H", H), ("w_ext", w_ext), ("V_PI", V_PI))  # Drake ends the process on NaN
        r = 0 if V_PI is None else V_PI.shape[1]
        if self.problem in (5, 6) and r != self.r:
            self._build(r)
        if self._squared:
            self._quad_cost.evaluator().UpdateCoefficients(2.0 * (H.T @ H), np.zeros(3 * self.n), 0.0, True)
        else:
            self._A_tau[1:, 1:] = H
            self._tau_cone.evaluator().UpdateCoefficients(self._A_tau, np.zeros(1 + self.q))
        if self._pi_cone is not None:
            self._A_pi[1:, 1:] = V_PI.T
            self._pi_cone.evaluator().UpdateCoefficients(self._A_pi, np.zeros(1 + self.r))
        A_eq, b_eq = self._A_eq, self._b_eq
        A_eq[:6] = G
        np.negative(w_ext, out=b_eq[:6])
        if self.problem == 6 and self.r:
            A_eq[6:] = V_PI.T
        self._eq.evaluator().UpdateCoefficients(A_eq, b_eq)
        self._G, self._H, self._w, self._V_PI = G, H, w_ext, V_PI
        if self._torque is not None:
            self._set_limits(tau_min, tau_max, tau_offset)

    def _set_torque_rows(self, on: bool):
        ev = self._torque.evaluator()
        if on:
            ev.UpdateCoefficients(self._H, *self._row_bounds())
        else:
            ev.UpdateCoefficients(np.zeros(self._H.shape), self._inf_q_lo, self._inf_q_hi)

    def _set_normal_rows(self, on: bool):
        self._normal_bound.evaluator().UpdateLowerBound(np.full(self.n, self.min_normal_force) if on
                                                        else self._minus_inf_n)

    def _x_from(self, values):
        return values[self._x_index]

    def coefficients(self) -> dict:
        """A copy of the current coefficients: G, H, w_ext, V_PI and the torque-row bounds lo, hi on H x."""
        lo, hi = self._row_bounds() if self._limits is not None else (self._inf_q_lo, self._inf_q_hi)
        return {k: None if v is None else np.array(v) for k, v in
                dict(G=self._G, H=self._H, w_ext=self._w, V_PI=self._V_PI, lo=lo, hi=hi).items()}

    def cost_at(self, x) -> float:
        """The objective of this problem at x for the current coefficients (norms, also in fast mode)."""
        c = float(np.linalg.norm(self._H @ x))
        if self.problem == 5:
            c = self.weights[0] * c
            if self.r:
                c += self.weights[1] * float(np.linalg.norm(self._V_PI.T @ x))
        return c


class ReducedForceProgram(BuiltOnceProgram):
    """min ||H x|| over ``x = x0 + V z`` (variables z), built once: the z-form reduction.

    With ``V`` spanning U_AI and ``x0 = -G^+ w_ext`` this is the paper's Problem 6 over z_AI
    (every z gives an equilibrium force with no passive internal part, so those rows
    vanish: d variables instead of 3n, a smaller, faster solve, the same optimum); with V
    spanning Ker G it is Problem 4. Like a cvxpy reduction it has two halves: ``update``
    takes the reduced coefficients (V, x0, H) and :meth:`invert` maps a z back to x. Friction
    cones (Lorentz, ``mu / mu_safety``), ``n_i >= min_normal_force`` and the torque rows
    are affine in z.

    Args:
        num_contacts, num_actuators: n and q.
        num_active_internal: d, the number of columns of V (default ``3n - 6 -
            num_passive_internal``, i.e. dim U_AI); V's columns need not be orthonormal,
            only its span matters.
        fast: as :class:`ForceProgram`; on Clarabel the cost is ``||H x||²`` as a QP.
        Others as :class:`ForceProgram`.
    """

    form = "z"
    cone = "lorentz"

    def __init__(self, num_contacts: int, num_actuators: int, *, solver: str = "clarabel",
                 solver_options: dict | None = None, mu=1.0, mu_safety: float = 1.0, min_normal_force: float = 0.0,
                 torque_limits: bool = True, num_passive_internal: int = 0, fast: bool = False,
                 num_active_internal: int | None = None):
        self._setup(num_contacts, num_actuators, problem=6, solver=solver, solver_options=solver_options, mu=mu,
                    mu_safety=mu_safety, min_normal_force=min_normal_force, torque_limits=torque_limits, fast=fast)
        self.weights = (1.0, 0.0)
        self._squared = self.fast and str(solver).lower() == "clarabel"
        r = int(num_passive_internal)
        self._build(r, 3 * self.n - 6 - r if num_active_internal is None else int(num_active_internal))

    def _build(self, r: int, d: int):
        n, q = self.n, self.q
        prog = self.prog = MathematicalProgram()
        self.r, self.d = r, d
        self.z = prog.NewContinuousVariables(d, "z")
        self.x = None
        if self._squared:
            self._quad_cost = prog.AddQuadraticCost(np.eye(d), np.zeros(d), self.z, is_convex=True)
            self._quad_cost.evaluator().set_description("||H (x0 + V z)||^2 - const")
            self._quad_update = self._quad_cost.evaluator().UpdateCoefficients
        else:
            self.s_tau = prog.NewContinuousVariables(1, "s_tau")
            prog.AddLinearCost([1.0], 0.0, self.s_tau)
            self._A_tau, self._b_tau = np.zeros((1 + q, 1 + d)), np.zeros(1 + q)
            self._A_tau[0, 0] = 1.0
            self._tau_cone = prog.AddLorentzConeConstraint(self._A_tau, self._b_tau,
                                                           np.concatenate([self.s_tau, self.z]))
            self._tau_cone.evaluator().set_description("||H (x0 + V z)|| <= s_tau")
        # Cone i: (mu n_i, t1_i, t2_i) of x_i = x0_i + V_i z, i.e. rows 3i..3i+2 of K V and K x0 with
        # K this (3n, 3n) permutation-and-scaling matrix; written per step into these buffers.
        K = np.zeros((3 * n, 3 * n))
        i3 = 3 * np.arange(n)
        K[i3, i3 + 2] = self.mu_design
        K[i3 + 1, i3] = 1.0
        K[i3 + 2, i3 + 1] = 1.0
        self._cone_map = K
        self._cone_blocks_T = np.ascontiguousarray(
            np.stack([K[3 * i : 3 * i + 3, 3 * i : 3 * i + 3].T for i in range(n)]))  # (n, 3, 3): K_i^T
        cones = [prog.AddLorentzConeConstraint(np.zeros((3, d)), np.zeros(3), self.z) for _ in range(n)]
        for i, c in enumerate(cones):
            c.evaluator().set_description(f"friction cone {i}")
        # K V is written as (n, d, 3): cone i's (3, d) block is then _cone_AT[i].T, column-major,
        # which the binding takes without a transposing copy (~0.3 us less per cone).
        self._cone_AT, self._cone_b = np.zeros((n, d, 3)), np.zeros(3 * n)
        self._cone_updates = [(c.evaluator().UpdateCoefficients, self._cone_AT[i].T,
                               self._cone_b[3 * i : 3 * i + 3]) for i, c in enumerate(cones)]
        self._normal_bound = None
        if self.min_normal_force > 0.0:  # the cones already give n >= 0
            # Fast: rows with both bounds infinite reach no solver (guard rows, see solve()).
            lb = self._minus_inf_n if self.fast else np.full(n, self.min_normal_force)
            self._normal_bound = prog.AddLinearConstraint(np.zeros((n, d)), lb, self._inf_n, self.z)
            self._normal_bound.evaluator().set_description("min normal force")
        self._add_torque_rows(self.z)
        self._z_index = np.array(prog.FindDecisionVariableIndices(self.z))
        # z is the program's only variable vector when the cost is the QP (no slack): no gather.
        self._z_all = bool(np.array_equal(self._z_index, np.arange(prog.num_vars())))
        self._result = MathematicalProgramResult()  # reused by every solve
        self.build_count += 1

    def update_reduced(self, H, V, x0, tau_min=None, tau_max=None, tau_offset=None):
        """Sets the reduced coefficients for the next :meth:`solve` (hot path: a finiteness check only).

        Args:
            H: (q, 3n) force-to-torque map; V: (3n, d) the basis (spanning U_AI for Problem 6);
            x0: (3n,) the particular equilibrium force ``-G^+ w_ext`` [N];
            tau_min, tau_max, tau_offset: as :meth:`ForceProgram.update`.
        """
        _check_finite(("H", H), ("V", V), ("x0", x0))  # Drake ends the process on a NaN coefficient
        if V.shape[1] != self.d:
            self._build(self.r, V.shape[1])
        M = H @ V  # tau = H x0 + M z
        tau0 = H @ x0
        if self._squared:
            # ||M z + tau0||^2 less its constant (the same minimizer): Q = 2 M^T M, b = 2 M^T tau0
            # (the factor on M^T first: scaling by 2 is exact, so the same values, one product less).
            MT2 = 2.0 * M.T
            self._quad_update(MT2 @ M, MT2 @ tau0, 0.0, True)
        else:
            self._A_tau[1:, 1:] = M
            self._b_tau[1:] = tau0
            self._tau_cone.evaluator().UpdateCoefficients(self._A_tau, self._b_tau)
        # (K V)^T per cone, (V_i^T K_i^T) for the 3-row blocks V_i, as one stacked product (K_i has one
        # non-zero per row, so the values are those of K V)
        np.matmul(V.reshape(self.n, 3, -1).transpose(0, 2, 1), self._cone_blocks_T, out=self._cone_AT)
        np.matmul(self._cone_map, x0, out=self._cone_b)
        for update, A_i, b_i in self._cone_updates:
            update(A_i, b_i)
        self._H, self._M, self._tau0, self._V, self._x0 = H, M, tau0, V, x0
        if self._normal_bound is not None and not self._normal_guard:  # a guard is set by solve() when needed
            self._set_normal_rows(True)
        if self._torque is not None:
            self._set_limits(tau_min, tau_max, tau_offset)

    def update(self, G, H, w_ext, V_PI=None, tau_min=None, tau_max=None, tau_offset=None, *, V_AI=None, x0=None):
        """:meth:`update_reduced` from the full coefficients (the signature of :meth:`ForceProgram.update`).

        V_AI and x0 are computed from G, H and w_ext when omitted (Cholesky path, SVDs if it does not apply).
        """
        if V_AI is None or x0 is None:
            basis = active_internal_basis(G, H, w_ext)
            if basis is not None:
                V_AI, x0 = basis
            else:
                V_AI, x0 = decompose(GraspModel(G, H, 1.0)).V_AI, -(np.linalg.pinv(G) @ w_ext)
        self._G, self._w, self._V_PI = G, w_ext, V_PI
        self.update_reduced(H, V_AI, x0, tau_min, tau_max, tau_offset)

    def _set_torque_rows(self, on: bool):
        ev = self._torque.evaluator()
        if on:
            lo, hi = self._row_bounds()
            ev.UpdateCoefficients(self._M, lo - self._tau0, hi - self._tau0)
        else:
            ev.UpdateCoefficients(np.zeros(self._M.shape), self._inf_q_lo, self._inf_q_hi)

    def _set_normal_rows(self, on: bool):  # n(z) = x0_n + V_n z >= f_min
        lb = self.min_normal_force - self._x0[2::3] if on else self._minus_inf_n
        self._normal_bound.evaluator().UpdateCoefficients(self._V[2::3], lb, self._inf_n)

    def invert(self, z) -> np.ndarray:
        """x = x0 + V z (3n,) [N] for a z of the current reduction."""
        return self._x0 + self._V @ z

    def _x_from(self, values):
        return self._x0 + self._V @ (values if self._z_all else values[self._z_index])

    def coefficients(self) -> dict:
        """A copy of the current coefficients: H, V, x0 and the torque-row bounds lo, hi on H x."""
        lo, hi = self._row_bounds() if self._limits is not None else (self._inf_q_lo, self._inf_q_hi)
        return {k: np.array(v) for k, v in dict(H=self._H, V=self._V, x0=self._x0, lo=lo, hi=hi).items()}

    def cost_at(self, x) -> float:
        """``||H x||`` for the current H."""
        return float(np.linalg.norm(self._H @ x))
