"""A robust Problem 6: active forces chosen so that the PREDICTED total forces fit the design cones.

The paper's Problem 6 (:func:`~drake_grasp.analysis.optimize_forces`) puts its cones on the
commanded force ``x`` (its passive internal part zero). The hand then applies ``u = H x + u_g``
and the contact forces it gets are set by the grasp's compliance
(:mod:`drake_grasp.compliance`): with every contact sticking, the prediction is affine in the
actuation and the wrench,

    x_pred = L_u u + L_w w_ext + l0          (prediction_map)
           = (L_u H) x + (L_u u_g + L_w w_ext + l0),

so its cones are second-order cones in ``x`` as well. The robust problem keeps Problem 6's
objective and equalities and moves the cones and the squeeze margin onto ``x_pred``:

    min ‖H x‖   s.t.   G x = −w_ext,   V_PIᵀ x = 0,
                       ‖x_pred,i,t‖ <= (μ_i / mu_safety) x_pred,i,n,   x_pred,i,n >= f_min,
                       tau_min − u_g <= H x <= tau_max − u_g.

Conventions as everywhere: ``x_i = (t1, t2, n)`` hand on object in C_i, ``n`` into the object;
wrenches ``[torque; force]`` about the object origin in W. Since ``x_pred`` sticks at every
contact, pushes (``f_min >= 0``) and lies inside the true cone (``mu_safety >= 1``), the
all-stick map is self-consistent: the active-set prediction returns the same forces.

With an isotropic contact stiffness and no joint stiffness, ``x_pred = x`` for every feasible
``x`` (NOTES §7), and the robust problem is Problem 6.

:class:`RobustProblem6` is built once; :meth:`RobustProblem6.update` changes only coefficients
(``UpdateCoefficients`` on the cones, the equality and the torque rows), so a controller can
call it every step with the current G, H, V_PI, wrench, gravity compensation and prediction
map (the map from :func:`~drake_grasp.prediction.prediction_map` at the nominal grasp, or
recomputed per step: one (6+nv)-square pseudo-inverse).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel, friction_cone_ratio
from drake_grasp.prediction import prediction_map
from drake_grasp.solvers import make_solver, solve_info
from drake_grasp.subspaces import decompose

__all__ = ["RobustProblem6", "RobustSolution", "optimize_forces_robust"]


@dataclass(frozen=True)
class RobustSolution:
    """The robust Problem 6's answer.

    Attributes:
        x: (3n,) the commanded (active) contact force [N] (NaN if the solve failed).
        x_pred: (3n,) the predicted total force ``L x + l`` [N].
        tau: (nu,) ``H x`` [N·m] (the controller adds its gravity compensation).
        success: the solver found a solution; status: the solver's status string.
        cost: ``‖H x‖``; cone_ratio_pred: (n,) ``|f_t|/f_n`` of ``x_pred``; solve_time: wall time [s].
        iterations: the solver's iterations (None if not reported).
    """

    x: np.ndarray
    x_pred: np.ndarray
    tau: np.ndarray
    success: bool
    status: str
    cost: float
    cone_ratio_pred: np.ndarray
    solve_time: float
    iterations: int | None = None


class RobustProblem6:
    """The robust Problem 6 as a MathematicalProgram built once (see the module docstring).

    Forms: ``"x"``: variables x (3n,) with one linear equality ``[G; V_PIᵀ] x = [−w; 0]``;
    ``"z"``: variables z (d = dim U_AI,), ``x = x0 + V_AI z`` with ``x0 = −G⁺ w`` (no equality
    rows, fewer variables: the form the controller's fast path uses for Problem 6). Both add one
    slack for ``‖H x‖`` and keep for updates: one Lorentz cone per contact on ``x_pred``, the
    normal rows ``n(x_pred) >= f_min``, the torque rows, the cost cone ``(s, H x)``.

    Args:
        num_contacts, num_actuators: n and nu (fixed).
        num_passive_internal: dim U_PI (fixed; a change needs a new program).
        mu: true friction coefficient(s); mu_safety: the design cones use ``mu / mu_safety``.
        min_normal_force: lower bound on each predicted normal force [N].
        torque_limits: include the torque rows.
        solver, solver_options: see :func:`~drake_grasp.solvers.make_solver`.
        form: "x" or "z"; num_active_internal: d for "z" (default ``3n − 6 − num_passive_internal``).
    """

    def __init__(self, num_contacts: int, num_actuators: int, *, num_passive_internal: int = 0, mu=1.0,
                 mu_safety: float = 1.0, min_normal_force: float = 0.0, torque_limits: bool = True,
                 solver: str = "clarabel", solver_options: dict | None = None, form: str = "x",
                 num_active_internal: int | None = None):
        n, q, r = int(num_contacts), int(num_actuators), int(num_passive_internal)
        if n < 1 or q < 1 or r < 0:
            raise GraspInputError(f"need num_contacts >= 1, num_actuators >= 1, num_passive_internal >= 0; "
                                  f"got {num_contacts}, {num_actuators}, {num_passive_internal}")
        if form not in ("x", "z"):
            raise GraspInputError(f"form must be 'x' or 'z'; got {form!r}")
        mu = np.broadcast_to(np.asarray(mu, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(mu)) or np.any(mu <= 0):
            raise GraspInputError(f"mu must be finite and > 0; got {mu!r}")
        if not (np.isfinite(mu_safety) and mu_safety > 0):
            raise GraspInputError(f"mu_safety must be finite and > 0; got {mu_safety!r}")
        if not (np.isfinite(min_normal_force) and min_normal_force >= 0):
            raise GraspInputError(f"min_normal_force must be finite and >= 0 [N]; got {min_normal_force!r}")
        self.n, self.q, self.r = n, q, r
        self.form = form
        self.d = 3 * n if form == "x" else (3 * n - 6 - r if num_active_internal is None else int(num_active_internal))
        self.mu_design = mu / float(mu_safety)
        self.min_normal_force = float(min_normal_force)
        self.solver_name = solver
        self._solver, self._options = make_solver(solver, solver_options)
        prog = MathematicalProgram()
        self.prog = prog
        m = self.d
        self._v = prog.NewContinuousVariables(m, "x" if form == "x" else "z")
        self._s = prog.NewContinuousVariables(1, "s")
        prog.AddLinearCost([1.0], 0.0, self._s)
        self._cost = prog.AddLorentzConeConstraint(np.zeros((q + 1, m + 1)), np.zeros(q + 1),
                                                   np.concatenate([self._s, self._v]))
        self._cost.evaluator().set_description("cost: s >= ||H x||")
        self._eq = None
        if form == "x":
            self._eq = prog.AddLinearEqualityConstraint(np.zeros((6 + r, m)), np.zeros(6 + r), self._v)
            self._eq.evaluator().set_description("equilibrium G x = -w and V_PI^T x = 0")
        self._cones = []
        for i in range(n):
            c = prog.AddLorentzConeConstraint(np.zeros((3, m)), np.zeros(3), self._v)
            c.evaluator().set_description(f"predicted friction cone, contact {i}")
            self._cones.append(c)
        self._normal = prog.AddLinearConstraint(np.zeros((n, m)), np.full(n, -np.inf), np.full(n, np.inf), self._v)
        self._normal.evaluator().set_description("predicted normal force >= min_normal_force")
        self._torque = None
        if torque_limits:
            self._torque = prog.AddLinearConstraint(np.zeros((q, m)), np.full(q, -np.inf), np.full(q, np.inf),
                                                    self._v)
            self._torque.evaluator().set_description("torque limits")
        self._E = self._e = self._H = self._L = self._l = None
        self._updated = False

    def update(self, G, H, w_ext, V_PI, L_u, x_offset, *, tau_min=None, tau_max=None, u_g=None, V_AI=None,
               x0=None):
        """New coefficients (no rebuild).

        Args:
            G: (6, 3n) grasp map; H: (nu, 3n); w_ext: (6,) external wrench [N·m; N].
            V_PI: (3n, dim U_PI) basis of U_PI (the dimension given at construction; "x" form).
            L_u: (3n, nu) the prediction's actuation map (``prediction_map``'s first output).
            x_offset: (3n,) the prediction's constant part at this step, ``L_w w_ext + l0`` (the
                gravity-compensation part ``L_u u_g`` is added here from ``u_g``).
            tau_min, tau_max: (nu,) limits on the applied actuation ``H x + u_g`` [N·m].
            u_g: (nu,) the actuation the controller adds to ``H x`` (gravity compensation); default 0.
            V_AI, x0: "z" form: (3n, d) basis of U_AI and (3n,) ``−G⁺ w`` (e.g. from
                :class:`~drake_grasp.subspaces.ObjectFrameBasis`); computed here by SVD when omitted.
        """
        n, q, r = self.n, self.q, self.r
        G = np.asarray(G, dtype=float)
        H = np.asarray(H, dtype=float)
        w = np.asarray(w_ext, dtype=float).reshape(-1)
        V_PI = np.asarray(V_PI, dtype=float).reshape(3 * n, -1)
        L_u = np.asarray(L_u, dtype=float)
        offset = np.asarray(x_offset, dtype=float).reshape(-1)
        u_g = np.zeros(q) if u_g is None else np.asarray(u_g, dtype=float).reshape(-1)
        shapes = dict(G=(G.shape, (6, 3 * n)), H=(H.shape, (q, 3 * n)), w_ext=(w.shape, (6,)),
                      V_PI=(V_PI.shape, (3 * n, r)), L_u=(L_u.shape, (3 * n, q)), x_offset=(offset.shape, (3 * n,)),
                      u_g=(u_g.shape, (q,)))
        for name, (got, want) in shapes.items():
            if got != want:
                raise GraspInputError(f"{name} must have shape {want}; got {got}")
        if self.form == "x":
            E, e = None, None
            self._eq.evaluator().UpdateCoefficients(np.vstack([G, V_PI.T]), np.concatenate([-w, np.zeros(r)]))
        else:
            if V_AI is None or x0 is None:
                V_AI, x0 = _active_internal(G, V_PI, w, self.d)
            E = np.asarray(V_AI, dtype=float)
            e = np.asarray(x0, dtype=float).reshape(-1)
            if E.shape != (3 * n, self.d) or e.shape != (3 * n,):
                raise GraspInputError(f"V_AI must have shape {(3 * n, self.d)} and x0 {(3 * n,)}; got "
                                      f"{E.shape} and {e.shape}")
        L = L_u @ H
        offset = offset + L_u @ u_g
        # In the program's variables v: x = E v + e (x-form: E = I, e = 0).
        HE = H if E is None else H @ E
        LE = L if E is None else L @ E
        if e is not None:
            He, pred0 = H @ e, L @ e + offset
        else:
            He, pred0 = np.zeros(q), offset
        A = np.zeros((q + 1, self.d + 1))
        A[0, 0] = 1.0
        A[1:, 1:] = HE
        self._cost.evaluator().UpdateCoefficients(A, np.concatenate([[0.0], He]))
        for i, c in enumerate(self._cones):
            rows = [3 * i + 2, 3 * i, 3 * i + 1]
            scale = np.array([self.mu_design[i], 1.0, 1.0])[:, None]
            c.evaluator().UpdateCoefficients(scale * LE[rows], scale[:, 0] * pred0[rows])
        self._normal.evaluator().UpdateCoefficients(LE[2::3], self.min_normal_force - pred0[2::3],
                                                    np.full(n, np.inf))
        if self._torque is not None:
            lo = np.full(q, -np.inf) if tau_min is None else np.asarray(tau_min, dtype=float) - u_g
            hi = np.full(q, np.inf) if tau_max is None else np.asarray(tau_max, dtype=float) - u_g
            self._torque.evaluator().UpdateCoefficients(HE, lo - He, hi - He)
        self._E, self._e, self._H, self._L, self._l = E, e, H, L, offset
        self._updated = True

    def solve(self) -> RobustSolution:
        """Solves with the current coefficients; a failure is reported, not raised."""
        if not self._updated:
            raise GraspInputError("call update(...) before solve()")
        t0 = time.perf_counter()
        result = self._solver.Solve(self.prog, None, self._options)
        wall = time.perf_counter() - t0
        info = solve_info(self.solver_name, result)
        if info.success:
            v = result.GetSolution(self._v)
            x = v if self._E is None else self._E @ v + self._e
        else:
            x = np.full(3 * self.n, np.nan)
        x_pred = self._L @ x + self._l
        tau = self._H @ x
        return RobustSolution(x=x, x_pred=x_pred, tau=tau, success=info.success, status=info.status,
                              cost=float(np.linalg.norm(tau)), cone_ratio_pred=friction_cone_ratio(x_pred, self.n),
                              solve_time=wall, iterations=info.iterations)


def _active_internal(G, V_PI, w, d):
    """(V_AI (3n, d), x0 = −G⁺ w): U_AI = Ker G ⊖ U_PI by SVD."""
    _, s, Vt = np.linalg.svd(G)
    rank = int(np.sum(s > 1e-9 * s[0]))
    K = Vt[rank:].T  # Ker G
    K = K - V_PI @ (V_PI.T @ K)
    u, _, _ = np.linalg.svd(K, full_matrices=False)
    return u[:, :d], -np.linalg.pinv(G) @ w


def optimize_forces_robust(grasp: GraspModel, w_ext, compliance: GraspCompliance, *, problem: int = 6,
                           mu_safety: float = 1.0, min_normal_force: float = 0.0, preload=None,
                           u_g=None, solver: str = "clarabel", solver_options: dict | None = None,
                           form: str = "x") -> RobustSolution:
    """One robust Problem 6 solve (see the module docstring).

    Args:
        grasp: the grasp (G, H, mu, torque limits; the limits apply to ``H x + u_g``).
        w_ext: (6,) external wrench ``[torque; force]`` on the object about its origin, in W.
        compliance: the grasp's :class:`~drake_grasp.compliance.GraspCompliance` (its ``τ_g``
            enters the prediction; ``u_g`` is what the controller adds to cancel it).
        problem: only 6 (the robust form of Problems 4 and 5 is not implemented).
        mu_safety: design cones ``mu / mu_safety`` on the predicted force.
        min_normal_force: lower bound on every predicted normal force [N].
        preload: (3n,) contact forces at the configuration [N] (default 0).
        u_g: (nu,) actuation added to ``H x`` (default ``−Bᵀ τ_g`` of ``compliance``, i.e. gravity
            compensation of the fingers, when B is square; else 0).
        form: "x" or "z" (see :class:`RobustProblem6`; same optimum).

    Returns:
        :class:`RobustSolution`.
    """
    if problem != 6:
        raise GraspInputError(f"problem must be 6 (only the robust Problem 6 exists); got {problem!r}")
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    if not isinstance(compliance, GraspCompliance):
        raise GraspInputError(f"compliance must be a GraspCompliance; got {type(compliance).__name__}")
    w = grasp.check_wrench(w_ext)
    sub = decompose(grasp)
    L_u, L_w, l0 = prediction_map(grasp, compliance, preload=preload)
    if u_g is None:
        B = compliance.B
        u_g = -np.linalg.pinv(B) @ compliance.tau_gravity if B.shape[0] == B.shape[1] else np.zeros(B.shape[1])
    rp = RobustProblem6(grasp.num_contacts, grasp.num_actuators, num_passive_internal=sub.V_PI.shape[1],
                        mu=grasp.mu, mu_safety=mu_safety, min_normal_force=min_normal_force,
                        torque_limits=grasp.has_torque_limits, solver=solver, solver_options=solver_options,
                        form=form, num_active_internal=sub.V_AI.shape[1])
    rp.update(grasp.G, grasp.H, w, sub.V_PI, L_u, L_w @ w + l0, tau_min=grasp.tau_min, tau_max=grasp.tau_max,
              u_g=u_g)
    return rp.solve()
