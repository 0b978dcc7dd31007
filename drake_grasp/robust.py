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

With one isotropic contact stiffness at every contact (``Kc = k I``) and no joint stiffness,
``x_pred = x`` for every feasible ``x`` (NOTES §7), and the robust problem is Problem 6.

:class:`RobustProblem6` is built once; :meth:`RobustProblem6.update` changes only coefficients
(``UpdateCoefficients`` on the cones, the equality and the torque rows), so a controller can
call it every step with the current G, H, V_PI, wrench, gravity compensation and prediction
map (the map from :func:`~drake_grasp.prediction.prediction_map` at the nominal grasp, or
recomputed per step: one (6+nv)-square pseudo-inverse). :class:`RobustStep` is that per-step
use packaged for a controller: the maps held at the nominal grasp, the reduced inputs the
controller's Problem 6 already has (H, V_AI, x0, w, limits, u_g) in, a solution out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_grasp._records import array_equality
from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel, friction_cone_ratio
from drake_grasp.prediction import prediction_map
from drake_grasp.solvers import fast_options, make_solver, solve_info, solver_key
from drake_grasp.subspaces import decompose

__all__ = ["RobustProblem6", "RobustSolution", "RobustStep", "optimize_forces_robust"]


@array_equality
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
        squared_cost: minimize ``‖H x‖²`` as a QP instead of ``‖H x‖`` with a slack and a cone
            (the controller's fast preset does the same): one minimizer when H is injective on
            the feasible directions (U_AI in Problem 6, where dim U_AI = rank H on Ker G);
            Clarabel solves the QP faster.
    """

    def __init__(self, num_contacts: int, num_actuators: int, *, num_passive_internal: int = 0, mu=1.0,
                 mu_safety: float = 1.0, min_normal_force: float = 0.0, torque_limits: bool = True,
                 solver: str = "clarabel", solver_options: dict | None = None, form: str = "x",
                 num_active_internal: int | None = None, squared_cost: bool = False):
        n, q, r = int(num_contacts), int(num_actuators), int(num_passive_internal)
        if n < 1 or q < 1 or r < 0:
            raise GraspInputError(f"need num_contacts >= 1, num_actuators >= 1, num_passive_internal >= 0; "
                                  f"got {num_contacts}, {num_actuators}, {num_passive_internal}")
        if form not in ("x", "z"):
            raise GraspInputError(f"form must be 'x' or 'z'; got {form!r}")
        mu = np.broadcast_to(np.asarray(mu, dtype=float), (n,)).copy()
        if not np.all(np.isfinite(mu)) or np.any(mu <= 0):
            raise GraspInputError(f"mu must be finite and > 0; got {mu!r}")
        if not (np.isfinite(mu_safety) and mu_safety >= 1):  # inside the true cone: the self-consistency argument
            raise GraspInputError(f"mu_safety must be finite and >= 1; got {mu_safety!r}")
        if not (np.isfinite(min_normal_force) and min_normal_force >= 0):
            raise GraspInputError(f"min_normal_force must be finite and >= 0 [N]; got {min_normal_force!r}")
        self.n, self.q, self.r = n, q, r
        self.form = form
        self.d = 3 * n if form == "x" else (3 * n - 6 - r if num_active_internal is None else int(num_active_internal))
        self.mu_design = mu / float(mu_safety)
        self.min_normal_force = float(min_normal_force)
        self.solver_name = solver_key(solver)
        self._solver, self._options = make_solver(solver, solver_options)
        prog = MathematicalProgram()
        self.prog = prog
        m = self.d
        self._v = prog.NewContinuousVariables(m, "x" if form == "x" else "z")
        self.squared_cost = bool(squared_cost)
        if self.squared_cost:  # ||H x||² as a QP: the same minimizer when H is injective on U_AI
            self._cost = None
            self._quad = prog.AddQuadraticCost(np.eye(m), np.zeros(m), self._v, is_convex=True)
            self._quad.evaluator().set_description("cost: ||H x||^2")
        else:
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
        self._E = self._e = self._H = self._L_u = self._u_g = self._offset = None
        # Cone i's rows (mu n, t1, t2) of a force x: rows _cone_rows of x scaled by _cone_scale.
        i3 = 3 * np.arange(n)
        self._cone_rows = np.column_stack([i3 + 2, i3, i3 + 1]).ravel()
        self._cone_scale = np.column_stack([self.mu_design, np.ones(n), np.ones(n)]).ravel()
        self._cone_updates = [c.evaluator().UpdateCoefficients for c in self._cones]
        self._A_cost = np.zeros((q + 1, self.d + 1))
        self._A_cost[0, 0] = 1.0
        self._b_cost = np.zeros(q + 1)
        self._inf_n, self._inf_q = np.full(n, np.inf), np.full(q, np.inf)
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
        self._set(H, E, e, L_u, offset, u_g, tau_min, tau_max)

    def update_reduced(self, H, V_AI, x0, L_u, x_offset, *, tau_min=None, tau_max=None, u_g=None):
        """New coefficients of the "z" form from the reduced data a controller has per step
        (no G, no V_PI, no validation: the hot path; :meth:`update` validates).

        Args:
            H: (nu, 3n); V_AI: (3n, d) basis of U_AI (only its span matters; e.g. the
                controller's object-frame basis); x0: (3n,) ``−G⁺ w`` [N].
            L_u, x_offset, tau_min, tau_max, u_g: as :meth:`update` (u_g None: 0).
        """
        if self.form != "z":
            raise GraspInputError("update_reduced is for form='z'; use update for form='x'")
        self._set(H, V_AI, x0, L_u, x_offset, np.zeros(self.q) if u_g is None else u_g, tau_min, tau_max)

    def _set(self, H, E, e, L_u, offset, u_g, tau_min, tau_max):
        """Writes every coefficient for ``x = E v + e`` (x form: E, e = None)."""
        q = self.q
        # In the program's variables v: x = E v + e; x_pred = L_u (H x + u_g) + offset.
        HE = H if E is None else H @ E
        He = np.zeros(q) if e is None else H @ e
        LE = L_u @ HE
        pred0 = L_u @ (He + u_g) + offset
        if self.squared_cost:
            HET = HE.T
            self._quad.evaluator().UpdateCoefficients(2.0 * (HET @ HE), 2.0 * (HET @ He), 0.0, True)
        else:
            A, b = self._A_cost, self._b_cost
            A[1:, 1:] = HE
            b[1:] = He
            self._cost.evaluator().UpdateCoefficients(A, b)
        rows, scale = self._cone_rows, self._cone_scale
        A_c = scale[:, None] * LE[rows]
        b_c = scale * pred0[rows]
        for i, update in enumerate(self._cone_updates):
            update(A_c[3 * i : 3 * i + 3], b_c[3 * i : 3 * i + 3])
        self._normal.evaluator().UpdateCoefficients(LE[2::3], self.min_normal_force - pred0[2::3], self._inf_n)
        if self._torque is not None:
            lo = -self._inf_q if tau_min is None else np.asarray(tau_min, dtype=float) - u_g
            hi = self._inf_q if tau_max is None else np.asarray(tau_max, dtype=float) - u_g
            self._torque.evaluator().UpdateCoefficients(HE, lo - He, hi - He)
        self._E, self._e, self._H, self._L_u, self._u_g, self._offset = E, e, H, L_u, u_g, offset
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
        tau = self._H @ x
        x_pred = self._L_u @ (tau + self._u_g) + self._offset
        return RobustSolution(x=x, x_pred=x_pred, tau=tau, success=info.success, status=info.status,
                              cost=float(np.linalg.norm(tau)), cone_ratio_pred=friction_cone_ratio(x_pred, self.n),
                              solve_time=wall, iterations=info.iterations)


class RobustStep:
    """The robust Problem 6 as a controller calls it each step: the prediction maps are
    held at the nominal grasp, the per-step inputs are those of the controller's reduced
    Problem 6 (``ReducedForceProgram.update_reduced``'s H, V_AI, x0 plus the wrench).

    Built once: ``prediction_map(grasp, compliance)`` → ``(L_u, L_w, l0)`` and a
    :class:`RobustProblem6` in the "z" form (d = dim U_AI at the nominal grasp). Each
    :meth:`solve` computes the offset ``L_w w_ext + l0`` and calls
    :meth:`RobustProblem6.update_reduced` and :meth:`RobustProblem6.solve`. The maps are a
    linearization about the nominal grasp (contacts fixed on the object, all sticking): valid
    while the grasp stays near it, like the controller's body-fixed contacts.

    Args:
        grasp: the nominal GraspModel (the controller's ``nominal_grasp``).
        compliance: its :class:`~drake_grasp.compliance.GraspCompliance` (e.g.
            ``GraspCompliance.from_plant(plant, context, grasp)``).
        mu_safety, min_normal_force: the design cones ``mu / mu_safety`` and the normal bound
            [N], on the predicted force.
        preload: (3n,) contact forces at the nominal configuration [N] (default 0).
        solver, solver_options: as :class:`RobustProblem6`; ``fast=True`` puts
            ``solver_options`` on top of :func:`~drake_grasp.solvers.fast_options` (the
            controller's real-time preset, as its own programs do) and, when dim U_AI = nu,
            minimizes ``‖H x‖²`` as a QP (``squared_cost``).
        torque_limits: include the torque rows (default: the grasp has finite limits).
    """

    def __init__(self, grasp: GraspModel, compliance: GraspCompliance, *, mu_safety: float = 1.0,
                 min_normal_force: float = 0.0, preload=None, solver: str = "clarabel",
                 solver_options: dict | None = None, fast: bool = True, torque_limits: bool | None = None):
        if not isinstance(grasp, GraspModel):
            raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
        if not isinstance(compliance, GraspCompliance):
            raise GraspInputError(f"compliance must be a GraspCompliance; got {type(compliance).__name__}")
        self.grasp = grasp
        self.L_u, self.L_w, self.l0 = prediction_map(grasp, compliance, preload=preload)
        sub = decompose(grasp)
        options = dict(fast_options(solver)) if fast else {}
        options.update(solver_options or {})
        # fast: the cost as the QP ||H x||² (one minimizer: H is injective on U_AI when dim U_AI = nu).
        squared = fast and sub.V_AI.shape[1] == grasp.num_actuators
        self.problem = RobustProblem6(
            grasp.num_contacts, grasp.num_actuators, num_passive_internal=sub.V_PI.shape[1], mu=grasp.mu,
            mu_safety=mu_safety, min_normal_force=min_normal_force,
            torque_limits=grasp.has_torque_limits if torque_limits is None else bool(torque_limits),
            solver=solver, solver_options=options, form="z", num_active_internal=sub.V_AI.shape[1],
            squared_cost=squared)

    @property
    def mu_design(self) -> np.ndarray:
        """(n,) the design friction ``mu / mu_safety`` of the cones."""
        return self.problem.mu_design

    def solve(self, H, V_AI, x0, w_ext, tau_min=None, tau_max=None, u_g=None) -> RobustSolution:
        """One step (no validation: the hot path).

        Args:
            H: (nu, 3n) this step's force-to-torque map; V_AI: (3n, d) basis of U_AI; x0: (3n,)
                ``−G⁺ w_ext`` [N] (the controller's object-frame basis gives both).
            w_ext: (6,) external wrench ``[torque; force]`` on the object about its origin, in W.
            tau_min, tau_max: (nu,) limits on the applied actuation ``H x + u_g`` [N·m].
            u_g: (nu,) the actuation added to ``H x`` (gravity compensation) [N·m]; None: 0.

        Returns:
            :class:`RobustSolution` (``tau = H x``: add ``u_g`` for the command).
        """
        self.problem.update_reduced(H, V_AI, x0, self.L_u, self.L_w @ w_ext + self.l0, tau_min=tau_min,
                                    tau_max=tau_max, u_g=u_g)
        return self.problem.solve()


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
    if compliance.J.shape[0] != grasp.num_forces:
        raise GraspInputError(f"compliance has {compliance.num_contacts} contacts, grasp {grasp.num_contacts}: "
                              "build it from this grasp")
    sub = decompose(grasp)
    L_u, L_w, l0 = prediction_map(grasp, compliance, preload=preload)
    if u_g is None:
        B = compliance.B
        u_g = -np.linalg.pinv(B) @ compliance.tau_gravity if B.shape[0] == B.shape[1] else np.zeros(B.shape[1])
    else:
        u_g = np.asarray(u_g, dtype=float).reshape(-1)
        if u_g.shape != (grasp.num_actuators,) or not np.all(np.isfinite(u_g)):
            raise GraspInputError(f"u_g must be a finite ({grasp.num_actuators},) vector [N·m]; got {u_g.tolist()}")
    rp = RobustProblem6(grasp.num_contacts, grasp.num_actuators, num_passive_internal=sub.V_PI.shape[1],
                        mu=grasp.mu, mu_safety=mu_safety, min_normal_force=min_normal_force,
                        torque_limits=grasp.has_torque_limits, solver=solver, solver_options=solver_options,
                        form=form, num_active_internal=sub.V_AI.shape[1])
    rp.update(grasp.G, grasp.H, w, sub.V_PI, L_u, L_w @ w + l0, tau_min=grasp.tau_min, tau_max=grasp.tau_max,
              u_g=u_g)
    return rp.solve()
