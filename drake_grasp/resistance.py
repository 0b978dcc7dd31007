"""Active wrench resistance: how large a disturbance the hand holds with ACTIVE forces.

The paper's active/passive split as a quality axis, on a :class:`~drake_grasp.grasp.GraspModel`
(matrices only, no plant). For a direction d in wrench space, :func:`active_wrench_resistance`
finds the largest t >= 0 such that the hand holds ``w_ext + t d`` with an ACTIVE force
(``x = x0 + V_AI z``, exactly the feasibility set of the paper's Problems 2 and 6) inside the
friction cones and the joint torque limits; ``passive=True`` also allows the passive internal
part (``V_PI``). :func:`active_epsilon` is its minimum over a set of directions (the 12 axis
directions, or a sample of the unit sphere), solved with one :class:`ResistanceProgram`.

Conventions as everywhere in drake_grasp (the README's); directions of the active ε live in the
scaled wrench space ``[torque / L; force]`` (L [m], see :mod:`drake_grasp.wrench_metric`).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_grasp._records import array_equality
from drake_grasp.errors import GraspInputError, check_flag
from drake_grasp.grasp import GraspModel
from drake_grasp.plotting import check_figure_path, finish_figure
from drake_grasp.residuals import check_residuals
from drake_grasp.solvers import is_infeasible, make_solver, safe_solve, solve_info, solver_key
from drake_grasp.subspaces import Subspaces, checked_subspaces
from drake_grasp.wrench_metric import (
    AXIS_LABELS,
    axis_directions,
    check_direction,
    check_grasp,
    check_positive,
    default_torque_scale,
    direction_set,
    scale_weights,
    sphere_directions,
)

__all__ = ["AXIS_LABELS", "ActiveEpsilon", "ResistanceProgram", "ResistanceResult", "active_epsilon",
           "active_wrench_resistance", "axis_directions", "plot_resistance", "sphere_directions"]


# --------------------------------------------------------------------------------------------
# Active wrench resistance


@array_equality
@dataclass(frozen=True)
class ResistanceResult:
    """The largest disturbance ``t d`` a grasp holds on top of ``w_ext`` (:func:`active_wrench_resistance`).

    Attributes:
        t: the largest t >= 0 such that every ``w_ext + s d``, 0 <= s <= t, is held [units that
            make ``t d`` a wrench: N·m and N for a unit axis direction]; 0 when ``w_ext`` alone
            cannot be held (``feasible`` False; ``status`` is that check's), ``nan`` when the
            solver failed otherwise. At most ``t_max``.
        feasible: ``w_ext`` (t = 0) can be held at all.
        capped: t reached ``t_max``: the resistance is unbounded or larger than the cap
            (e.g. no torque limits and a force-closure grasp).
        x: (3n,) maximizing contact forces [N] (contact frames; NaN if none), tau: (q,) ``H x`` [N·m].
        direction: (6,) d as used [torque; force]. passive: the V_PI part was allowed.
        status: Drake's SolutionResult and the solver's own status. solver: its name.
        success: the solve succeeded (False for an infeasible problem too).
    """

    t: float
    feasible: bool
    capped: bool
    x: np.ndarray
    tau: np.ndarray
    direction: np.ndarray
    passive: bool
    status: str
    solver: str
    success: bool

    def __float__(self) -> float:
        """``t``: ``float(active_wrench_resistance(grasp, w_ext, d))`` is the largest t."""
        return float(self.t)


class ResistanceProgram:
    """The wrench-resistance program, built once for (n, q, dim U_PI) and re-solved per direction.

    Variables ``(x, t)``, x (3n,) [N], t (1,). Maximize t subject to

    * ``G x + t d = -w_ext`` and, unless ``passive``, ``V_PI^T x = 0`` (so ``x = x0 + V_AI z``:
      the feasibility set of the paper's Problems 2 and 6), one linear equality on (x, t);
    * Lorentz cones ``||(t1, t2)|| <= (mu_i / mu_safety) n`` per contact;
    * ``tau_min <= H x <= tau_max`` (infinite bounds reach no solver);
    * ``0 <= t <= t_max``.

    :meth:`set_direction` rewrites only the t column of the equality
    (``UpdateCoefficients``), so many directions cost one solve each; :meth:`update` sets a
    new grasp of the same sizes (a batch worker's reuse), rebuilding only when sizes change
    (counted in ``build_count``). The first solve after an update also checks, once, that
    ``w_ext`` alone is held (t fixed at 0; :meth:`holds_w_ext`): the holdable t form an
    interval that need not contain 0, and the resistance is 0 when it does not.

    Args:
        grasp: the grasp. w_ext: (6,) external wrench on the object [N·m; N], gravity included.
        passive: allow the passive internal part (drop ``V_PI^T x = 0``).
        mu_safety: the cones use ``mu / mu_safety`` (> 0; >= 1 is conservative).
        solver: "clarabel" (default), "scs" or "csdp"; solver_options: passed to SetOption.
        t_max: cap on t, in [1e-3, 1e9], so the program stays bounded (beyond 1e9 Clarabel called the
            Shadow's bounded programs dual infeasible; t is in the scaled units: a small
            ``torque_scale`` L makes the torque axes' t = torque / L reach the cap sooner).
        subspaces: :func:`~drake_grasp.subspaces.decompose` of the grasp, if at hand.
    """

    def __init__(self, grasp: GraspModel, w_ext, *, passive: bool = False, mu_safety: float = 1.0,
                 solver: str = "clarabel", solver_options: dict | None = None, t_max: float = 1e4,
                 subspaces: Subspaces | None = None):
        self.passive = check_flag("passive", passive)
        self.mu_safety = check_positive("mu_safety", mu_safety)
        self.t_max = check_positive("t_max", t_max)
        if not 1e-3 <= self.t_max <= 1e9:
            raise GraspInputError(f"t_max must be in [1e-3, 1e9]; got {t_max!r}")
        self.solver_name = solver_key(solver)
        self._solver, self._options = make_solver(self.solver_name, solver_options)
        # Answers are checked (residuals.check_residuals) unless Clarabel runs at its own tolerances and iteration
        # cap: loosened ones returned t = 52.18 for 52.00 with a cone broken by 0.039 N, as a success.
        self._checked = self.solver_name != "clarabel" or any("tol" in str(k) or "max_iter" in str(k)
                                                              for k in (solver_options or {}))
        self.build_count = 0
        self._dims = None
        self.update(grasp, w_ext, subspaces=subspaces)

    def _build(self, n: int, q: int, r: int):
        prog = MathematicalProgram()
        m = 3 * n
        self.x = prog.NewContinuousVariables(m, "x")
        self.t = prog.NewContinuousVariables(1, "t")
        v = np.concatenate([self.x, self.t])
        rows = 6 + r
        self._A = np.zeros((rows, m + 1))
        self._b = np.zeros(rows)
        self._eq = prog.AddLinearEqualityConstraint(self._A, self._b, v)
        self._eq.evaluator().set_description("G x + t d = -w_ext" + ("" if self.passive else ", V_PI^T x = 0"))
        self._cones = []
        for i in range(n):
            c = prog.AddLorentzConeConstraint(np.zeros((3, 3)), np.zeros(3), self.x[3 * i : 3 * i + 3])
            c.evaluator().set_description(f"friction cone {i}")
            self._cones.append(c)
        self._torque = None
        if q:
            self._torque = prog.AddLinearConstraint(np.zeros((q, m)), np.full(q, -np.inf), np.full(q, np.inf), self.x)
            self._torque.evaluator().set_description("joint torque limits")
        self._t_bounds = prog.AddBoundingBoxConstraint(0.0, self.t_max, self.t)
        self._t_bounds.evaluator().set_description("0 <= t <= t_max")
        prog.AddLinearCost([-1.0], 0.0, self.t)
        self.prog = prog
        self._mu = None
        self._x_index = np.array(prog.FindDecisionVariableIndices(self.x))
        self._t_index = int(prog.FindDecisionVariableIndex(self.t[0]))
        self._dims = (n, q, r)
        self.build_count += 1

    def update(self, grasp: GraspModel, w_ext, *, subspaces: Subspaces | None = None):
        """Sets a new grasp and external wrench (validated); rebuilds only if n, q or dim U_PI changed."""
        grasp = check_grasp(grasp)
        w = grasp.check_wrench(w_ext)
        if self.passive:
            V_PI = np.zeros((grasp.num_forces, 0))
        else:
            V_PI = checked_subspaces(grasp, subspaces).V_PI  # (subspaces="x": an AttributeError before)
        dims = (grasp.num_contacts, grasp.num_actuators, V_PI.shape[1])
        if dims != self._dims:
            self._build(*dims)
        n, q, r = dims
        self._A[:6, :-1] = grasp.G
        self._A[6:, :-1] = V_PI.T
        self._b[:6] = -w
        mu = grasp.mu / self.mu_safety
        if self._mu is None or not np.array_equal(mu, self._mu):
            for i, c in enumerate(self._cones):
                A = np.array([[0.0, 0.0, mu[i]], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
                c.evaluator().UpdateCoefficients(A, np.zeros(3))
            self._mu = mu
        if self._torque is not None:
            self._torque.evaluator().UpdateCoefficients(grasp.H, grasp.tau_min, grasp.tau_max)
        self.grasp, self.w_ext = grasp, w
        self._direction = None
        self._base = None  # (feasible, status) of w_ext alone, found by the first solve()

    def _solve_raw(self):
        result, info = safe_solve(self._solver, self.prog, self._options, self.solver_name)  # (an unknown option)
        return result, solve_info(self.solver_name, result) if info is None else info

    def _checked_info(self, info, result, w):
        """``info``, failed with why when the answer's residuals break the tolerance (checked unless Clarabel
        ran at its own settings and settled: not AlmostSolved)."""
        if info.success and (self._checked or "AlmostSolved" in info.status):
            problem = check_residuals(self.grasp, w, result.get_x_val()[self._x_index], self._mu)[0]
            if problem is not None:
                return type(info)(False, f"{info.status} but {problem}", info.iterations, info.solver_time)
        return info

    def set_holds_w_ext(self, feasible: bool, status: str):
        """Records whether ``w_ext`` alone is held (known from elsewhere) instead of solving for it."""
        self._base = (bool(feasible), str(status))

    def holds_w_ext(self):
        """``(feasible, status)``: can the hand hold ``w_ext`` alone (t fixed at 0)? Cached per update.

        Needed because the t for which ``w_ext + t d`` is held form an interval that need not
        contain 0 (a push against the load can make an unholdable load holdable); the
        resistance is the top of that interval only when 0 is in it.
        """
        if self._base is None:
            ev = self._t_bounds.evaluator()
            ev.set_bounds([0.0], [0.0])
            try:
                if self._direction is None:  # any column will do with t = 0
                    self._A[:6, -1] = 0.0
                    self._eq.evaluator().UpdateCoefficients(self._A, self._b)
                result, info = self._solve_raw()
                info = self._checked_info(info, result, self.w_ext)
            finally:
                ev.set_bounds([0.0], [self.t_max])
            self._base = (bool(info.success), info.status)
        return self._base

    def set_direction(self, direction):
        """Sets d (6,) [torque; force] (validated: finite, nonzero); only the t column changes."""
        d = check_direction(direction)
        self._A[:6, -1] = d
        self._eq.evaluator().UpdateCoefficients(self._A, self._b)
        self._direction = d

    def solve(self, direction=None) -> ResistanceResult:
        """Solves for the current (or the given) direction; never raises on a failed solve."""
        if direction is not None:
            self.set_direction(direction)
        if self._direction is None:
            raise GraspInputError("direction must be given (to solve() or set_direction()) before solving")
        m, q = self.grasp.num_forces, self.grasp.num_actuators
        base_ok, base_status = self.holds_w_ext()
        if not base_ok:
            return ResistanceResult(0.0 if is_infeasible(base_status) else float("nan"), False, False,
                                    np.full(m, np.nan), np.full(q, np.nan), self._direction.copy(), self.passive,
                                    base_status, self.solver_name, False)
        result, info = self._solve_raw()
        t = max(float(result.get_x_val()[self._t_index]), 0.0) if info.success else 0.0
        info = self._checked_info(info, result, self.w_ext + t * self._direction)  # (a broken one: a failed solve)
        if info.success:
            x = result.get_x_val()[self._x_index]
            feasible, capped = True, t >= self.t_max * (1.0 - 1e-4)  # (1e-6 was below the solver's tolerance)
            tau = self.grasp.H @ x
        else:
            x, tau = np.full(m, np.nan), np.full(q, np.nan)
            infeasible = is_infeasible(info.status)
            t, feasible, capped = (0.0 if infeasible else float("nan")), False, False
        return ResistanceResult(t, feasible, capped, x, tau, self._direction.copy(), self.passive, info.status,
                                self.solver_name, info.success)


def active_wrench_resistance(grasp: GraspModel, w_ext, direction, *, passive: bool = False,
                             mu_safety: float = 1.0, solver: str = "clarabel", solver_options: dict | None = None,
                             t_max: float = 1e4, subspaces: Subspaces | None = None) -> ResistanceResult:
    """The largest t >= 0 such that the hand holds ``w_ext + t d`` with active forces.

    One convex program (an SOCP: Lorentz friction cones, linear torque limits; see
    :class:`ResistanceProgram`): maximize t subject to ``G x = -(w_ext + t d)``, ``V_PI^T x = 0``
    (x = x0 + V_AI z, the feasibility set of the paper's Problems 2 and 6; dropped with
    ``passive=True``), ``||(t1, t2)_i|| <= (mu_i / mu_safety) n_i`` and
    ``tau_min <= H x <= tau_max``.

    Args:
        grasp: the grasp. w_ext: (6,) external wrench on the object about its origin, in W
            [N·m; N] (its weight included); direction: (6,) d, [torque; force], nonzero, used
            as given (a unit vector makes t a magnitude: N·m along a torque axis, N along a force axis).
        passive: also allow the passive internal part of x.
        mu_safety: divisor of mu (> 0). solver: "clarabel", "scs" or "csdp".
        t_max: cap on t; ``capped`` says it binds (the resistance is unbounded or larger).

    Returns:
        :class:`ResistanceResult` (t, maximizing x and tau, status; ``float(result)`` is t).
        t = 0 and ``feasible=False`` when even ``w_ext`` cannot be held.

    Raises:
        GraspInputError: naming the argument (grasp, w_ext, direction, mu_safety, t_max).
    """
    grasp = check_grasp(grasp)
    grasp.check_wrench(w_ext)
    d = check_direction(direction)
    prog = ResistanceProgram(grasp, w_ext, passive=passive, mu_safety=mu_safety, solver=solver,
                             solver_options=solver_options, t_max=t_max, subspaces=subspaces)
    return prog.solve(d)


# Active ε: the resistance over a set of directions ------------------------------------------
@array_equality
@dataclass(frozen=True)
class ActiveEpsilon:
    """The wrench resistance over a set of directions and its minimum (:func:`active_epsilon`).

    Directions are unit vectors u in the scaled wrench space ``[torque / L; force]``; the
    physical direction solved is ``d = [L u_τ; u_f]``, so t is in N, and a pure torque
    direction resists ``L t`` N·m.

    Attributes:
        epsilon: ``min_k t_k`` [N]: the active ε (0 if ``w_ext`` alone cannot be held; nan if a
            solve failed and no direction was infeasible). When every direction is unbounded (no
            torque limits, say), it is the cap ``t_max``, not a resistance: ``epsilon_capped`` says so.
        argmin: index of the weakest direction; label: its label.
        t: (k,) resistance per direction [N, torque as its equivalent force at L].
        torque_magnitude: (k,) ``t |d_τ|`` [N·m]; force_magnitude: (k,) ``t |d_f|`` [N]: for an
            axis direction, the resistance in its own unit.
        directions: (k, 6) the unit scaled directions u; labels: (k,) names ("+tx", ... for
            the axis set, "s0".. for samples).
        capped, feasible: (k,) per direction (see :class:`ResistanceResult`); status: (k,) strings.
        kind: "axes", "sphere" or "array". passive, torque_scale (L [m]), solver, t_max, w_ext: as used.
    """

    epsilon: float
    argmin: int
    label: str
    t: np.ndarray
    torque_magnitude: np.ndarray
    force_magnitude: np.ndarray
    directions: np.ndarray
    labels: tuple
    capped: np.ndarray
    feasible: np.ndarray
    status: tuple
    kind: str
    passive: bool
    torque_scale: float
    solver: str
    t_max: float
    w_ext: np.ndarray

    @property
    def epsilon_capped(self) -> bool:  # the weakest direction reached t_max: epsilon is the cap, all unbounded
        return bool(np.asarray(self.capped)[self.argmin]) if len(self.capped) else False

    def to_dict(self) -> dict:
        """Plain floats, bools, strings and lists (JSON-ready)."""
        d = asdict(self)
        for key, value in d.items():
            if isinstance(value, np.ndarray):
                d[key] = value.tolist()
            elif isinstance(value, tuple):
                d[key] = list(value)
        return d

    def per_direction(self) -> dict:
        """label -> resistance in the direction's own unit (N·m for torque axes, N for force axes;
        N for mixed directions, scaled as in ``t``)."""
        out = {}
        for k, lab in enumerate(self.labels):
            tau_part = np.linalg.norm(self.directions[k, :3])
            f_part = np.linalg.norm(self.directions[k, 3:])
            if f_part == 0:
                out[lab] = float(self.torque_magnitude[k])
            elif tau_part == 0:
                out[lab] = float(self.force_magnitude[k])
            else:
                out[lab] = float(self.t[k])
        return out


def active_epsilon(grasp: GraspModel, w_ext, *, directions="axes", num_samples: int = 64, passive: bool = False,
                   mu_safety: float = 1.0, torque_scale: float | None = None, solver: str = "clarabel",
                   solver_options: dict | None = None, t_max: float = 1e4, subspaces: Subspaces | None = None,
                   program: ResistanceProgram | None = None, holds_w_ext=None) -> ActiveEpsilon:
    """The active wrench resistance over a set of directions, and its minimum: the "active ε".

    One :class:`ResistanceProgram` is built and only the direction column is updated per
    direction (one solve each).

    Args:
        grasp, w_ext: the grasp and the external wrench on the object [N·m; N] (weight included).
        directions: ``"axes"``: the 12 axis directions both ways (torques about and forces along
            x, y, z of W, the set grasp-synthesis benchmarks test); ``"sphere"``: ``num_samples``
            directions of :func:`sphere_directions` (a deterministic sample of S^5); or a (k, 6)
            array of directions [torque; force] in physical units (each row is normalized in the
            scaled metric: ``|[d_τ / L; d_f]| = 1``).
        passive: allow the passive internal part (see :func:`active_wrench_resistance`).
        torque_scale: L [m] for the scaled metric (default :func:`default_torque_scale`).
        program: a ResistanceProgram to reuse (its passive/mu_safety/solver/t_max settings apply;
            it is updated with this grasp and w_ext).
        holds_w_ext: ``(feasible, status)`` of ``w_ext`` alone if already known (e.g. from Problem 6
            on the same grasp: its feasible set is this program's at t = 0 when ``passive=False``,
            ``mu_safety`` matches and there is no minimum normal force); saves one solve.

    Returns:
        :class:`ActiveEpsilon`.
    """
    grasp = check_grasp(grasp)
    w = grasp.check_wrench(w_ext)
    L = default_torque_scale(grasp) if torque_scale is None else check_positive("torque_scale", torque_scale)
    U, labels, kind = direction_set(directions, num_samples)
    if kind == "array":  # physical rows -> unit vectors of the scaled metric
        U = U * scale_weights(L)
        U = U / np.linalg.norm(U, axis=1, keepdims=True)
    if program is None:
        program = ResistanceProgram(grasp, w, passive=passive, mu_safety=mu_safety, solver=solver,
                                    solver_options=solver_options, t_max=t_max, subspaces=subspaces)
    elif not isinstance(program, ResistanceProgram):
        raise GraspInputError(f"program must be a ResistanceProgram (or None); got {type(program).__name__}")
    else:
        program.update(grasp, w, subspaces=subspaces)
    if holds_w_ext is not None:
        if not (isinstance(holds_w_ext, tuple) and len(holds_w_ext) == 2 and isinstance(holds_w_ext[1], str)):
            raise GraspInputError(f"holds_w_ext must be (feasible, status); got {holds_w_ext!r}")
        program.set_holds_w_ext(*holds_w_ext)
    D = U * np.concatenate([np.full(3, L), np.ones(3)])  # physical directions d = [L u_τ; u_f]
    k = U.shape[0]
    t = np.empty(k)
    capped, feasible = np.zeros(k, bool), np.zeros(k, bool)
    status = []
    for j in range(k):
        r = program.solve(D[j])
        t[j], capped[j], feasible[j] = r.t, r.capped, r.feasible
        status.append(r.status)
    unheld = (~feasible) & (t == 0)  # w_ext alone not held: every direction reports that
    if unheld.any():
        arg = int(np.flatnonzero(unheld)[0])
        eps = 0.0
    elif np.all(np.isfinite(t)):
        arg = int(np.argmin(t))
        eps = float(t[arg])
    else:  # a solver failure somewhere: no minimum to trust
        arg = int(np.nanargmin(t)) if np.any(np.isfinite(t)) else 0
        eps = float("nan")
    return ActiveEpsilon(
        epsilon=eps, argmin=arg, label=labels[arg], t=t, torque_magnitude=t * np.linalg.norm(D[:, :3], axis=1),
        force_magnitude=t * np.linalg.norm(D[:, 3:], axis=1), directions=U, labels=labels, capped=capped,
        feasible=feasible, status=tuple(status), kind=kind, passive=program.passive, torque_scale=float(L),
        solver=program.solver_name, t_max=program.t_max, w_ext=w,
    )


def plot_resistance(result: ActiveEpsilon, path=None):
    """Plots the resistance over directions; returns the figure, or writes a PNG and returns ``path``.

    Axis set: two bar charts, torque directions in N·m and force directions in N, with the
    active ε marked. Samples or arrays: the resistance per direction sorted, ε marked, and
    coloured by the force share ``|u_f|²`` of the direction. matplotlib is imported lazily.
    """
    if not isinstance(result, ActiveEpsilon):
        raise GraspInputError(f"result must be an ActiveEpsilon; got {type(result).__name__}")
    if path is not None:
        check_figure_path(path)  # before the plotting work
    import matplotlib.pyplot as plt

    L = result.torque_scale
    mode = "active + passive" if result.passive else "active only"
    eps_name = "ε with the passive part" if result.passive else "active ε"
    if result.kind == "axes":
        fig, axes = plt.subplots(1, 2, figsize=(9, 4.2))
        for ax, sl, unit, mags, color in ((axes[0], slice(0, 6), "N·m", result.torque_magnitude, "tab:purple"),
                                          (axes[1], slice(6, 12), "N", result.force_magnitude, "tab:blue")):
            vals = mags[sl]
            hatch = ["//" if c else "" for c in result.capped[sl]]
            cap = result.capped[sl]
            top = 1.3 * max([*vals[~cap], result.epsilon * (L if unit == "N·m" else 1.0)])
            shown = np.where(cap, top / 1.05, vals) if cap.any() else vals  # a capped bar would dwarf the rest
            bars = ax.bar(result.labels[sl], shown, color=color, alpha=0.8)
            for b, h, c in zip(bars, hatch, cap, strict=True):
                b.set_hatch(h)
                if c:
                    ax.text(b.get_x() + b.get_width() / 2, top / 1.05, "≥ t_max", ha="center", va="bottom",
                            fontsize=7)
            if cap.any():
                ax.set_ylim(0, top)
            eps_unit = result.epsilon * (L if unit == "N·m" else 1.0)
            ax.axhline(eps_unit, color="k", ls="--", lw=1, label=f"{eps_name} = {result.epsilon:.3g} N"
                       + (f" (= {eps_unit:.3g} N·m at L)" if unit == "N·m" else ""))
            ax.set_ylabel(f"resistance [{unit}]")
            ax.grid(True, axis="y", alpha=0.3)
            ax.legend(fontsize=8, loc="lower right", framealpha=0.9)
        axes[0].set_title("torque directions")
        axes[1].set_title("force directions")
    else:
        fig, ax = plt.subplots(figsize=(7, 4.2))
        order = np.argsort(result.t)
        share = np.sum(result.directions[:, 3:] ** 2, axis=1)
        sc = ax.scatter(np.arange(order.size), result.t[order], c=share[order], cmap="viridis", vmin=0, vmax=1, s=14)
        fig.colorbar(sc, ax=ax, label="force share |u_f|² of the direction")
        capped = np.flatnonzero(result.capped[order])
        if capped.size:
            ax.plot(capped, result.t[order][capped], "kx", ms=7, label="capped at t_max")
        ax.axhline(result.epsilon, color="k", ls="--", lw=1, label=f"{eps_name} = {result.epsilon:.3g} N")
        ax.set_xlabel("direction (sorted by resistance)")
        ax.set_ylabel("resistance t [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    caption = (f"Largest extra wrench t·d the grasp holds on top of w_ext ({mode} forces, friction cones, torque "
               f"limits), per direction d; torques scaled by L = {L:.3g} m. Look at the shortest bar/point: that "
               f"direction (here {result.label}) is the {eps_name}."
               + (f" {'Hatched' if result.kind == 'axes' else 'Crossed'}: capped at t_max = {result.t_max:.3g} "
                  "(unbounded there)." if np.any(result.capped) else ""))
    return finish_figure(fig, caption, path, bottom=0.12)

