"""Grasp quality: the standard measures of a grasp's wrench space.

:func:`grasp_quality` on a :class:`~drake_grasp.grasp.GraspModel` (matrices only, no plant):
the Ferrari–Canny ε of the grasp wrench space (GWS) built from linearized friction cones, in
its L1 and L∞ forms, the GWS volume, and σ_min(G) and the isotropy σ_min/σ_max of G. These
ignore the hand: every contact force inside its cone counts, whether the joints can produce it
or not. The ACTIVE measure (the paper's active/passive split as a quality axis) is in
:mod:`drake_grasp.resistance`; its names are re-exported here, where they were first defined.

Conventions (as everywhere in drake_grasp): contact force ``x_i = (t1, t2, n)`` [N], the
force the hand applies ON the object in contact frame C_i, n the unit normal INTO the
object; wrenches ``[torque; force]`` [N·m; N] in the world frame W about the object origin;
equilibrium ``G x + w_ext = 0``; ``tau = H x`` [N·m].

Torque units: every measure uses wrenches scaled as ``[torque / L; force]`` [N] with the
characteristic length ``L`` (``torque_scale``, [m]; see :mod:`drake_grasp.wrench_metric`). The
value used is part of every result.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.errors import GraspInputError, check_choice
from drake_grasp.grasp import GraspModel

# The active measures lived here first: keep ``drake_grasp.quality.active_epsilon`` etc. working.
from drake_grasp.resistance import (  # noqa: F401
    AXIS_LABELS,
    ActiveEpsilon,
    ResistanceProgram,
    ResistanceResult,
    active_epsilon,
    active_wrench_resistance,
    axis_directions,
    plot_resistance,
    sphere_directions,
)
from drake_grasp.wrench_metric import check_grasp, check_positive, default_torque_scale, scale_weights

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


# --------------------------------------------------------------------------------------------
# Standard measures


def edge_wrenches(grasp: GraspModel, num_edges: int, L: float) -> np.ndarray:
    """(n, m, 6) scaled wrenches ``[τ / L; f]`` [N] of the m cone edges of each contact (unit normal force).

    Edge k of contact i is ``f_k = n + mu_i (cos θ_k t1 + sin θ_k t2)`` in C_i, θ_k = 2πk/m;
    L [m] is the torque scale.
    """
    theta = 2.0 * np.pi * np.arange(num_edges) / num_edges
    out = np.empty((grasp.num_contacts, num_edges, 6))
    S = scale_weights(L)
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
    return check_choice("linf_method", method, LINF_METHODS)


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


_RANDOM_POOL = 16  # random directions sampled per random start kept (by smallest support value)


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
    if num_starts > 0:  # random unit directions too (seeded), the most promising of a larger sample: the
        # L1 facets' normals alone missed the nearest facet of a 6-contact cross (3.46 for 3.00)
        R = np.random.default_rng(0).normal(size=(_RANDOM_POOL * num_starts, 6))
        R /= np.linalg.norm(R, axis=1)[:, None]
        starts.append(R[np.argsort(_support_linf(W, R))[: max(1, num_starts // 2)]])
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


@array_equality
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
        volume: 6-volume of the L1 GWS [N^6] (0 if rank < 6). volume_linf: of the L∞ GWS (also when the
            grasp is not in force closure: it is 0 only if rank < 6).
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
                  linf_starts: int = 64, rtol: float = 1e-9) -> GraspQuality:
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
        vertex count and Qhull's time grow exponentially with the contact count: it suits
        grasps with few contacts and coarse cones.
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
        exact method on the grasps tested, the paper example with 4 edges included. It depends
        on its starts: from the L1 facets' normals alone, 32 starts ended at 5.21 on the paper
        example with 8 edges (100 found 4.968, below the smallest of 200,000 random directions'
        ``h_P(u)``, 5.09) and even 2,000 at 3.46 on a six-contact cross whose exact ε_L∞ is 3.00.
        So half as many seeded random directions (the most promising of 16 times as many) start
        chains too: with them 32 starts already find 4.968 and 3.00; the default is 64 (about
        0.7 s on the paper example). ``tests/test_quality.py`` checks both cases.

    * ε: the smallest distance from the origin to a facet of the hull (Qhull's facet
      equations); 0 when the origin is not strictly inside. A GWS of rank < 6 (e.g. two
      contacts: no torque about the line through them) gives ε = 0 and volume 0, not an error.

    Args:
        grasp: the grasp (only G and mu are used: the standard measures ignore H and the limits).
        num_edges: edges per cone, 3 to 64.
        torque_scale: L [m]; default :func:`default_torque_scale` (largest contact distance from the
            object origin). Pass 1.0 for unscaled [N·m; N].
        linf: compute the L∞ measures; linf_method: "auto", "exact" or "search" (above);
        max_points_linf: the "auto" switch ("exact" refuses more than 10 times it); linf_starts:
            L1-facet starts of the search (and half as many random ones).
        rtol: relative tolerance for ranks and for "strictly inside".

    Returns:
        :class:`GraspQuality`.
    """
    grasp = check_grasp(grasp)
    if not isinstance(linf, (bool, np.bool_)):  # ("no" would count as true)
        raise GraspInputError(f"linf must be True or False; got {linf!r}")
    _check_linf_method(linf_method)  # checked whether or not it is used
    if isinstance(num_edges, bool) or not isinstance(num_edges, (int, np.integer)) or not 3 <= num_edges <= 64:
        # (the hull of n (m + 1) points in R^6: 68 s for the L1 measure alone at m = 100 on the paper example)
        raise GraspInputError(f"num_edges must be an integer in [3, 64]; got {num_edges!r}")
    for name, value in (("linf_starts", linf_starts), ("max_points_linf", max_points_linf)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
            raise GraspInputError(f"{name} must be an integer >= 0; got {value!r}")
    if not (isinstance(rtol, (int, float, np.floating)) and 0 < rtol < 1):
        raise GraspInputError(f"rtol must be a number in (0, 1); got {rtol!r}")
    L = default_torque_scale(grasp) if torque_scale is None else check_positive("torque_scale", torque_scale)
    W = edge_wrenches(grasp, int(num_edges), L)
    n, m = W.shape[:2]
    Gs = grasp.G * scale_weights(L)[:, None]
    s = np.linalg.svd(Gs, compute_uv=False)
    rank = int(np.sum(s > rtol * s[0])) if s[0] > 0 else 0
    sigma_min, sigma_max = (float(s[5]) if rank == 6 else 0.0), float(s[0])
    eps1, vol1, normal, note, l1_normals = _ball_and_volume(W.reshape(n * m, 6), rtol)

    eps_inf = vol_inf = float("nan")
    num_inf, exact = 0, False
    if linf and rank < 6:  # both spaces flat: no ε, no volume
        eps_inf, vol_inf, exact = 0.0, 0.0, True
    elif linf:
        method = _check_linf_method(linf_method)
        verts = None
        # auto: exact only when even the unreduced sum, (m + 1)^n points, is small.
        points = float(m + 1) ** n
        if method == "exact" and points > 10 * max_points_linf:  # (4^9 points: 89 s on the paper example, m = 3)
            raise GraspInputError(f"linf_method='exact': the Minkowski sum has up to ({m} + 1)^{n} = {points:.3g} "
                                  f"points, beyond 10 x max_points_linf = {10 * max_points_linf}; use 'search' or "
                                  "'auto', or raise max_points_linf")
        if method == "exact" or (method == "auto" and points <= max_points_linf):
            verts = _minkowski_vertices(W, rtol, None)
        if verts is not None:
            num_inf, exact = int(verts.shape[0]), True
            eps_inf, vol_inf = _ball_and_volume(verts, rtol)[:2]
        elif eps1 > 0:
            eps_inf = _linf_search(W, l1_normals, int(linf_starts))
        # The edge wrenches positively span R^6 iff the origin is inside either GWS: ε_L1 = 0 is ε_L∞ = 0. (Not
        # the volume: a full-rank grasp short of closure had volume_linf 0 beside an L1 volume of 1.9e-4.)
        if eps1 == 0.0:
            eps_inf = 0.0
    return GraspQuality(
        epsilon_l1=eps1, epsilon_linf=eps_inf, volume=vol1, volume_linf=vol_inf, sigma_min=sigma_min,
        sigma_max=sigma_max, isotropy=sigma_min / sigma_max if sigma_max > 0 else 0.0, rank_G=rank,
        torque_scale=float(L), num_edges=int(num_edges), mu=np.array(grasp.mu, dtype=float),
        epsilon_direction=normal if eps1 > 0 else None, linf_exact=exact, num_points_linf=num_inf, note=note,
    )
