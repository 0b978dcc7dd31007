"""Grasp quality: the standard measures and an ACTIVE wrench-resistance measure.

Two families of measures on a :class:`~drake_grasp.grasp.GraspModel` (matrices only, no plant):

* :func:`grasp_quality`: the standard ones. The Ferrari–Canny ε of the grasp wrench space
  (GWS) built from linearized friction cones, in its L1 and L∞ forms, the GWS volume, and
  σ_min(G) and the isotropy σ_min/σ_max of G. These ignore the hand: every contact force
  inside its cone counts, whether the joints can produce it or not.
* :func:`active_wrench_resistance` and :func:`active_epsilon`: the paper's active/passive
  split as a quality axis. For a direction d in wrench space, the largest t >= 0 such
  that the hand holds ``w_ext + t d`` with an ACTIVE force (``x = x0 + V_AI z``, exactly the
  feasibility set of the paper's Problems 2 and 6) inside the friction cones and the joint
  torque limits. ``passive=True`` also allows the passive internal part (``V_PI``).

Conventions (as everywhere in drake_grasp): contact force ``x_i = (t1, t2, n)`` [N], the
force the hand applies ON the object in contact frame C_i, n the unit normal INTO the
object; wrenches ``[torque; force]`` [N·m; N] in the world frame W about the object origin;
equilibrium ``G x + w_ext = 0``; ``tau = H x`` [N·m].

Torque units. A wrench mixes N·m and N, so a ball in wrench space (ε) or a "unit" direction
needs a length. Every measure here uses wrenches scaled as ``[torque / L; force]`` [N] with
the characteristic length ``L`` (``torque_scale``, [m]); by default ``L`` is the largest
contact distance from the object origin, read off G as ``max_i ||G_i^τ||_2 / ||G_i^f||_2``
(for a contact block ``[p× R; R]`` this is ``|p|``). The value used is part of every result.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np
from pydrake.solvers import MathematicalProgram

from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel
from drake_grasp.solvers import make_solver, solve_info
from drake_grasp.subspaces import Subspaces, decompose

__all__ = [
    "AXIS_LABELS",
    "ActiveEpsilon",
    "GraspQuality",
    "ResistanceProgram",
    "ResistanceResult",
    "active_epsilon",
    "active_wrench_resistance",
    "axis_directions",
    "edge_wrenches",
    "grasp_quality",
    "plot_resistance",
    "sphere_directions",
    "default_torque_scale",
]

AXIS_LABELS = ("+tx", "-tx", "+ty", "-ty", "+tz", "-tz", "+fx", "-fx", "+fy", "-fy", "+fz", "-fz")


# --------------------------------------------------------------------------------------------
# Input checks


def _check_grasp(grasp) -> GraspModel:
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    return grasp


def _check_positive(name: str, value, allow_inf: bool = False) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a number; got {value!r}") from exc
    if np.isnan(value) or value <= 0 or (np.isinf(value) and not allow_inf):
        raise GraspInputError(f"{name} must be {'> 0' if allow_inf else 'finite and > 0'}; got {value!r}")
    return value


def _check_direction(direction, name: str = "direction") -> np.ndarray:
    try:
        d = np.asarray(direction, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a numeric 6-vector [torque; force]; got {direction!r}") from exc
    if d.shape != (6,):
        raise GraspInputError(f"{name} must have shape (6,) ([torque; force]); got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise GraspInputError(f"{name} has non-finite entries (NaN or inf): {d.tolist()}")
    if np.linalg.norm(d) == 0:
        raise GraspInputError(f"{name} must be nonzero; got {d.tolist()}")
    return d


def default_torque_scale(grasp: GraspModel) -> float:
    """The default characteristic length L [m]: the largest contact distance from the object origin.

    Read off G as ``max_i ||G_i^τ||_2 / ||G_i^f||_2`` over contacts whose force block is
    nonzero (for a physical block ``[p× R_WC; R_WC]`` the ratio is exactly ``|p|``, the
    spectral norm of a skew matrix being the norm of its vector). 1.0 when that is 0 or
    undefined (every contact at the origin, or a synthetic G with zero force rows).
    """
    G = _check_grasp(grasp).G
    best = 0.0
    for i in range(grasp.num_contacts):
        block = G[:, 3 * i : 3 * i + 3]
        f = np.linalg.norm(block[3:], 2)
        if f > 1e-12:
            best = max(best, np.linalg.norm(block[:3], 2) / f)
    return float(best) if best > 1e-12 else 1.0


def _scale(L: float) -> np.ndarray:
    return np.concatenate([np.full(3, 1.0 / L), np.ones(3)])


# --------------------------------------------------------------------------------------------
# Standard measures


def edge_wrenches(grasp: GraspModel, num_edges: int, L: float) -> np.ndarray:
    """(n, m, 6) scaled wrenches ``[τ / L; f]`` [N] of the m cone edges of each contact (unit normal force).

    Edge k of contact i is ``f_k = n + mu_i (cos θ_k t1 + sin θ_k t2)`` in C_i, θ_k = 2πk/m;
    L [m] is the torque scale.
    """
    theta = 2.0 * np.pi * np.arange(num_edges) / num_edges
    out = np.empty((grasp.num_contacts, num_edges, 6))
    S = _scale(L)
    for i in range(grasp.num_contacts):
        mu = float(grasp.mu[i])
        F = np.vstack([mu * np.cos(theta), mu * np.sin(theta), np.ones(num_edges)])  # (3, m) in C_i
        out[i] = ((grasp.G[:, 3 * i : 3 * i + 3] @ F) * S[:, None]).T
    return out


def _span(points: np.ndarray, rtol: float) -> np.ndarray:
    """Orthonormal basis (6, r) of the linear span of the rows of ``points``."""
    if points.shape[0] == 0:
        return np.zeros((points.shape[1], 0))
    _, s, vt = np.linalg.svd(points, full_matrices=False)
    r = int(np.sum(s > rtol * max(s[0], 1e-300))) if s.size and s[0] > 0 else 0
    return vt[:r].T


def _hull_vertices(points: np.ndarray, rtol: float) -> np.ndarray:
    """The rows of ``points`` that are vertices of their convex hull (the origin among the points).

    Works in the span of the points (Qhull needs full dimension); exact up to Qhull's precision.
    """
    basis = _span(points, rtol)
    r = basis.shape[1]
    if r == 0:
        return points[:1]
    y = points @ basis
    if r == 1:
        return points[[int(np.argmin(y[:, 0])), int(np.argmax(y[:, 0]))]]
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(y)
    except QhullError:  # flat in its own span (numerically): keep every point
        return points
    return points[hull.vertices]


def _ball_and_volume(points: np.ndarray, rtol: float):
    """(ε, volume, nearest facet's normal or None, note, all facet normals) of conv(points) in R^6.

    ε is 0 when the hull is not full-dimensional or the origin is not strictly inside.
    """
    if np.linalg.matrix_rank(points - points.mean(axis=0), tol=rtol * max(np.abs(points).max(), 1e-300)) < 6:
        return 0.0, 0.0, None, "degenerate: the wrench points span fewer than 6 dimensions", None
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = ConvexHull(points)
    except QhullError as exc:
        return 0.0, 0.0, None, f"Qhull failed: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", None
    # Qhull's facets: normal . y + offset <= 0 inside, unit normals; the distance of the origin is -offset.
    dist = -hull.equations[:, -1]
    k = int(np.argmin(dist))
    eps = float(dist[k])
    note = ""
    if eps <= rtol * max(np.abs(points).max(), 1.0):
        eps, note = 0.0, "the origin is not strictly inside the hull"
    return eps, float(hull.volume), hull.equations[k, :-1].copy(), note, hull.equations[:, :-1]


LINF_METHODS = ("auto", "exact", "search")


def _check_linf_method(method: str) -> str:
    if method not in LINF_METHODS:
        raise GraspInputError(f"linf_method must be one of {LINF_METHODS}; got {method!r}")
    return method


def _minkowski_vertices(W: np.ndarray, rtol: float, max_points: int | None):
    """Vertices of ``⊕_i conv({0} ∪ W[i])`` by a hull of sums, one contact at a time; None past max_points."""
    verts = np.zeros((1, 6))
    for i in range(W.shape[0]):
        summand = np.vstack([np.zeros((1, 6)), W[i]])
        cand = (verts[:, None, :] + summand[None, :, :]).reshape(-1, 6)
        if max_points is not None and cand.shape[0] > max_points:
            return None
        verts = _hull_vertices(cand, rtol)
    return verts


def _support_linf(W: np.ndarray, U: np.ndarray) -> np.ndarray:
    """Support function of the L∞ GWS at the rows of U: ``Σ_i max(0, max_k u·w_ik)``."""
    dots = np.einsum("nkj,dj->dnk", W, U)
    return np.maximum(dots.max(axis=2), 0.0).sum(axis=1)


def _linf_search(W: np.ndarray, start_normals, num_starts: int, max_iterations: int = 20) -> float:
    """ε of the L∞ GWS P from facets found by local search on its polar (an upper bound; see grasp_quality).

    A vertex u of the polar ``P° = {u : h_P(u) <= 1}`` is the facet ``u·y = 1`` of P, at distance
    ``1/|u|``; ε is ``1 / max_{u∈P°} |u|``. From a start c, ``u+ = argmax_{u∈P°} c·u`` (an LP
    over (u, s): ``s_i >= 0``, ``s_i >= w_ik·u``, ``Σ s_i <= 1``) repeated with c = u+ never
    decreases |u| and stops at a vertex: an exact facet distance.
    """
    from scipy.optimize import linprog

    n, m, _ = W.shape
    starts = [np.eye(6), -np.eye(6)]
    if start_normals is not None and len(start_normals):
        h = _support_linf(W, start_normals)
        starts.append(start_normals[np.argsort(h)[:num_starts]])
    U0 = np.vstack(starts)
    # rows: w_ik·u - s_i <= 0 ; Σ s <= 1
    A = np.zeros((n * m + 1, 6 + n))
    A[: n * m, :6] = W.reshape(n * m, 6)
    A[np.arange(n * m), 6 + np.repeat(np.arange(n), m)] = -1.0
    A[-1, 6:] = 1.0
    b = np.zeros(n * m + 1)
    b[-1] = 1.0
    bounds = [(None, None)] * 6 + [(0, None)] * n
    best = np.inf
    for c in U0:
        u = c / np.linalg.norm(c)
        for _ in range(max_iterations):
            res = linprog(np.concatenate([-u, np.zeros(n)]), A_ub=A, b_ub=b, bounds=bounds, method="highs")
            if res.status != 0:
                break
            u_next = res.x[:6]
            if np.linalg.norm(u_next - u) <= 1e-10 * max(1.0, np.linalg.norm(u_next)):
                u = u_next
                break
            u = u_next
        else:
            pass
        hu = _support_linf(W, u[None])[0]
        if np.linalg.norm(u) > 0 and hu > 0:
            best = min(best, hu / np.linalg.norm(u))
    return float(best)


@dataclass(frozen=True)
class GraspQuality:
    """The standard grasp measures of :func:`grasp_quality`.

    All wrench-space quantities use scaled wrenches ``[torque / L; force]`` [N] with
    ``L = torque_scale`` [m], and cone edges carrying a unit normal force (1 N).

    Attributes:
        epsilon_l1: Ferrari–Canny ε of the L1 GWS (sum of normal forces <= 1 N): the radius [N]
            of the largest ball about the origin inside it; 0 when the origin is not strictly
            inside (no force closure with the linearized cones) or the GWS has rank < 6.
        epsilon_linf: the same for the L∞ GWS (every normal force <= 1 N); ``nan`` if not
            computed (``linf=False``).
        volume: 6-volume of the L1 GWS [N^6] (0 if rank < 6). volume_linf: of the L∞ GWS.
        sigma_min, sigma_max: extreme singular values of the scaled grasp map
            ``diag(I/L, I) G`` [dimensionless: N per N]; isotropy: ``sigma_min / sigma_max``.
        rank_G: numerical rank of G.
        torque_scale: L [m]. num_edges: edges per linearized cone. mu: (n,) friction used.
        epsilon_direction: (6,) unit outward normal (scaled wrench space) of the L1 facet nearest
            the origin, the direction the grasp resists worst; None if ε = 0.
        linf_exact: ε_L∞ and volume_linf come from the full hull; False: ε_L∞ is the search's
            upper bound (the nearest facet found) and volume_linf is ``nan``.
        num_points_linf: vertices of the L∞ GWS (exact method; its cost grows with them).
        note: why an ε is 0, when it is.
    """

    epsilon_l1: float
    epsilon_linf: float
    volume: float
    volume_linf: float
    sigma_min: float
    sigma_max: float
    isotropy: float
    rank_G: int
    torque_scale: float
    num_edges: int
    mu: np.ndarray
    epsilon_direction: np.ndarray | None = field(default=None, compare=False)
    linf_exact: bool = False
    num_points_linf: int = 0
    note: str = ""

    def to_dict(self) -> dict:
        """Plain floats, ints, strings and lists (JSON-ready)."""
        d = asdict(self)
        for key, value in d.items():
            if isinstance(value, np.ndarray):
                d[key] = value.tolist()
        return d


def grasp_quality(grasp: GraspModel, *, num_edges: int = 8, torque_scale: float | None = None,
                  linf: bool = True, linf_method: str = "auto", max_points_linf: int = 3_000,
                  linf_starts: int = 32, rtol: float = 1e-9) -> GraspQuality:
    """Ferrari–Canny ε (L1 and L∞), GWS volume, σ_min(G) and isotropy of G.

    Each contact's friction cone is linearized by ``num_edges`` edges on the cone surface
    (inscribed polyhedral cone): ``f_k = n + mu_i (cos θ_k t1 + sin θ_k t2)``, θ_k = 2πk/m,
    a unit normal force. Their wrenches ``w_ik = G_i f_k`` are scaled to ``[τ / L; f]``.

    * L1 GWS (Ferrari–Canny's W_L1): ``conv(∪_i {w_ik})``, the wrenches of all forces in the
      linearized cones with total normal force <= 1 N. Hull by Qhull (``scipy.spatial.ConvexHull``).
    * L∞ GWS: ``P = ⊕_i conv({0} ∪ {w_ik}_k)``, the wrenches of forces with every normal force
      <= 1 N (Ferrari and Canny write the Minkowski sum over the edges only; with the origin in
      each summand the set is the exact image of that force set and contains the L1 GWS, so
      ε_L1 <= ε_L∞ <= n ε_L1). Two ways (``linf_method``):

      - ``"exact"``: a hull of sums, one contact at a time, keeping only the hull vertices after
        each step (the sum's vertices are sums of the summands' vertices). Exact, but the
        vertex count and Qhull's time explode with the contact count: the paper example (9
        contacts) with 4 edges ends at 22,471 vertices after 3-7 min (measured), 8 edges is
        out of reach.
        ``"auto"`` (default) uses it when ``(num_edges + 1)^n <= max_points_linf`` (at most that
        many points ever reach Qhull: e.g. 3 contacts with 8 edges, 4 with 6) and the search
        otherwise.
      - ``"search"``: the support-function formulation. A facet ``u·y = 1`` of P is a vertex u
        of the polar ``P° = {u : h_P(u) <= 1}``, ``h_P(u) = Σ_i max(0, max_k u·w_ik)``, at
        distance ``1/|u|``. From the 12 axis directions and the ``linf_starts`` L1-facet normals
        with the smallest ``h_P``, a chain of LPs (HiGHS, ``scipy.optimize.linprog``) climbs
        to a vertex of P° (``u+ = argmax_{u∈P°} u·u_k``, never decreasing |u|). Each end point
        is an exact facet distance, so the result is an UPPER bound on ε_L∞, equal to it when
        the nearest facet is among those found; ``linf_exact`` says which. It matched the
        exact method on the grasps tested, the paper example with 4 edges included (ε_L∞ =
        4.000 both ways: 0.8 s against 440 s). ~0.2-1 s for the paper example.

    * ε: the smallest distance from the origin to a facet of the hull (Qhull's facet
      equations); 0 when the origin is not strictly inside. A GWS of rank < 6 (e.g. two
      contacts: no torque about the line through them) gives ε = 0 and volume 0, not an error.

    Args:
        grasp: the grasp (only G and mu are used: the standard measures ignore H and the limits).
        num_edges: edges per cone, >= 3.
        torque_scale: L [m]; default :func:`default_torque_scale` (largest contact distance from the
            object origin). Pass 1.0 for unscaled [N·m; N].
        linf: compute the L∞ measures; linf_method: "auto", "exact" or "search" (above);
        max_points_linf: the "auto" switch; linf_starts: extra starts of the search.
        rtol: relative tolerance for ranks and for "strictly inside".

    Returns:
        :class:`GraspQuality`.
    """
    grasp = _check_grasp(grasp)
    if isinstance(num_edges, bool) or not isinstance(num_edges, (int, np.integer)) or num_edges < 3:
        raise GraspInputError(f"num_edges must be an integer >= 3; got {num_edges!r}")
    L = default_torque_scale(grasp) if torque_scale is None else _check_positive("torque_scale", torque_scale)
    W = edge_wrenches(grasp, int(num_edges), L)
    n, m = W.shape[:2]
    Gs = grasp.G * _scale(L)[:, None]
    s = np.linalg.svd(Gs, compute_uv=False)
    rank = int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0
    sigma_min, sigma_max = (float(s[5]) if rank == 6 else 0.0), float(s[0])
    eps1, vol1, normal, note, l1_normals = _ball_and_volume(W.reshape(n * m, 6), rtol)

    eps_inf = vol_inf = float("nan")
    num_inf, exact = 0, False
    if linf and eps1 == 0.0:
        # The edge wrenches positively span R^6 iff the origin is inside either GWS: both ε are 0.
        eps_inf, vol_inf, exact = 0.0, 0.0, True
    elif linf:
        method = _check_linf_method(linf_method)
        verts = None
        # auto: exact only when even the unreduced sum, (m + 1)^n points, is small.
        if method == "exact" or (method == "auto" and float(m + 1) ** n <= max_points_linf):
            verts = _minkowski_vertices(W, rtol, None)
        if verts is not None:
            num_inf, exact = int(verts.shape[0]), True
            eps_inf, vol_inf = _ball_and_volume(verts, rtol)[:2]
        else:
            eps_inf = _linf_search(W, l1_normals, int(linf_starts))
    return GraspQuality(
        epsilon_l1=eps1, epsilon_linf=eps_inf, volume=vol1, volume_linf=vol_inf, sigma_min=sigma_min,
        sigma_max=sigma_max, isotropy=sigma_min / sigma_max if sigma_max > 0 else 0.0, rank_G=rank,
        torque_scale=float(L), num_edges=int(num_edges), mu=np.array(grasp.mu, dtype=float),
        epsilon_direction=normal if eps1 > 0 else None, linf_exact=exact, num_points_linf=num_inf, note=note,
    )


# --------------------------------------------------------------------------------------------
# Active wrench resistance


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
        t_max: cap on t (> 0, finite) so the program stays bounded.
        subspaces: :func:`~drake_grasp.subspaces.decompose` of the grasp, if at hand.
    """

    def __init__(self, grasp: GraspModel, w_ext, *, passive: bool = False, mu_safety: float = 1.0,
                 solver: str = "clarabel", solver_options: dict | None = None, t_max: float = 1e4,
                 subspaces: Subspaces | None = None):
        self.passive = bool(passive)
        self.mu_safety = _check_positive("mu_safety", mu_safety)
        self.t_max = _check_positive("t_max", t_max)
        self.solver_name = str(solver).lower()
        self._solver, self._options = make_solver(self.solver_name, solver_options)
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
        grasp = _check_grasp(grasp)
        w = grasp.check_wrench(w_ext)
        if self.passive:
            V_PI = np.zeros((grasp.num_forces, 0))
        else:
            V_PI = (subspaces if subspaces is not None else decompose(grasp)).V_PI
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
        result = self._solver.Solve(self.prog, None, self._options)
        return result, solve_info(self.solver_name, result)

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
                _, info = self._solve_raw()
            finally:
                ev.set_bounds([0.0], [self.t_max])
            self._base = (bool(info.success), info.status)
        return self._base

    def set_direction(self, direction):
        """Sets d (6,) [torque; force] (validated: finite, nonzero); only the t column changes."""
        d = _check_direction(direction)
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
            return ResistanceResult(0.0 if "Infeasible" in base_status else float("nan"), False, False,
                                    np.full(m, np.nan), np.full(q, np.nan), self._direction.copy(), self.passive,
                                    base_status, self.solver_name, False)
        result, info = self._solve_raw()
        if info.success:
            v = result.get_x_val()
            x = v[self._x_index]
            t = max(float(v[self._t_index]), 0.0)
            feasible, capped = True, t >= self.t_max * (1.0 - 1e-6)
            tau = self.grasp.H @ x
        else:
            x, tau = np.full(m, np.nan), np.full(q, np.nan)
            infeasible = "Infeasible" in info.status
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
        :class:`ResistanceResult` (t, maximizing x and tau, status). t = 0 and
        ``feasible=False`` when even ``w_ext`` cannot be held.

    Raises:
        GraspInputError: naming the argument (grasp, w_ext, direction, mu_safety, t_max).
    """
    grasp = _check_grasp(grasp)
    grasp.check_wrench(w_ext)
    d = _check_direction(direction)
    prog = ResistanceProgram(grasp, w_ext, passive=passive, mu_safety=mu_safety, solver=solver,
                             solver_options=solver_options, t_max=t_max, subspaces=subspaces)
    return prog.solve(d)


# --------------------------------------------------------------------------------------------
# Active ε: the resistance over a set of directions


def axis_directions() -> np.ndarray:
    """(12, 6) the axis directions both ways, in :data:`AXIS_LABELS` order (+tx, -tx, ..., -fz)."""
    E = np.eye(6)
    return np.vstack([s * E[j] for j in range(6) for s in (1.0, -1.0)])


def sphere_directions(num_samples: int = 64) -> np.ndarray:
    """(num_samples, 6) a deterministic, nearly uniform sample of the unit sphere S^5.

    Points 1..num_samples of the unscrambled 6-D Halton sequence (bases 2, 3, 5, 7, 11, 13;
    point 0 is the origin and is skipped) mapped by the inverse normal CDF and normalized: a
    normalized Gaussian vector is uniform on the sphere, and the quasi-random sequence makes
    the sample deterministic and evenly spread. Directions live in the scaled wrench space
    ``[torque / L; force]`` when :func:`active_epsilon` uses them.
    """
    if isinstance(num_samples, bool) or not isinstance(num_samples, (int, np.integer)) or num_samples < 1:
        raise GraspInputError(f"num_samples must be an integer >= 1; got {num_samples!r}")
    from scipy.stats import norm, qmc

    u = qmc.Halton(d=6, scramble=False).random(int(num_samples) + 1)[1:]
    g = norm.ppf(u)
    return g / np.linalg.norm(g, axis=1, keepdims=True)


@dataclass(frozen=True)
class ActiveEpsilon:
    """The wrench resistance over a set of directions and its minimum (:func:`active_epsilon`).

    Directions are unit vectors u in the scaled wrench space ``[torque / L; force]``; the
    physical direction solved is ``d = [L u_τ; u_f]``, so t is in N, and a pure torque
    direction resists ``L t`` N·m.

    Attributes:
        epsilon: ``min_k t_k`` [N]: the active ε (0 if ``w_ext`` alone cannot be held; nan if a
            solve failed and no direction was infeasible).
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


def _direction_set(directions, num_samples):
    if isinstance(directions, str):
        if directions == "axes":
            return axis_directions(), AXIS_LABELS, "axes"
        if directions == "sphere":
            U = sphere_directions(num_samples)
            return U, tuple(f"s{k}" for k in range(U.shape[0])), "sphere"
        raise GraspInputError(f"directions must be 'axes', 'sphere' or a (k, 6) array; got {directions!r}")
    try:
        U = np.asarray(directions, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"directions must be 'axes', 'sphere' or a (k, 6) array; got {directions!r}") from exc
    if U.ndim == 1:
        U = U[None]
    if U.ndim != 2 or U.shape[1] != 6 or U.shape[0] == 0:
        raise GraspInputError(f"directions must have shape (k, 6) ([torque; force] rows); got shape {U.shape}")
    if not np.all(np.isfinite(U)):
        raise GraspInputError("directions has non-finite entries (NaN or inf)")
    norms = np.linalg.norm(U, axis=1)
    if np.any(norms == 0):
        raise GraspInputError(f"directions has zero rows at index {np.flatnonzero(norms == 0).tolist()}")
    return U, tuple(f"d{k}" for k in range(U.shape[0])), "array"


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
    grasp = _check_grasp(grasp)
    w = grasp.check_wrench(w_ext)
    L = default_torque_scale(grasp) if torque_scale is None else _check_positive("torque_scale", torque_scale)
    U, labels, kind = _direction_set(directions, num_samples)
    if kind == "array":  # physical rows -> unit vectors of the scaled metric
        U = U * _scale(L)
        U = U / np.linalg.norm(U, axis=1, keepdims=True)
    if program is None:
        program = ResistanceProgram(grasp, w, passive=passive, mu_safety=mu_safety, solver=solver,
                                    solver_options=solver_options, t_max=t_max, subspaces=subspaces)
    else:
        program.update(grasp, w, subspaces=subspaces)
    if holds_w_ext is not None:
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
    import textwrap

    import matplotlib.pyplot as plt

    L = result.torque_scale
    mode = "active + passive" if result.passive else "active only"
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
            ax.axhline(eps_unit, color="k", ls="--", lw=1, label=f"active ε = {result.epsilon:.3g} N"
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
        ax.axhline(result.epsilon, color="k", ls="--", lw=1, label=f"active ε = {result.epsilon:.3g} N")
        ax.set_xlabel("direction (sorted by resistance)")
        ax.set_ylabel("resistance t [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    caption = (f"Largest extra wrench t·d the grasp holds on top of w_ext ({mode} forces, friction cones, torque "
               f"limits), per direction d; torques scaled by L = {L:.3g} m. Look at the shortest bar/point: that "
               f"direction (here {result.label}) is the active ε. {'Hatched' if result.kind == 'axes' else 'Crossed'}: "
               f"capped at t_max = {result.t_max:.3g} (unbounded there).")
    fig.text(0.01, 0.01, textwrap.fill(caption, int(fig.get_figwidth() * 17)), fontsize=7, ha="left",
             va="bottom", color="0.25")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    if path is None:
        return fig
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
