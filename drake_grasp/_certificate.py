"""The certificate math of :class:`~drake_grasp.skipping.SolveSkipper` (private: imported by skipping only).

Each function takes the skipper ``sk`` first and reads only its public settings: the sizes
``n, q, d``, the design friction ``mu`` (n,) and normal bound ``f_min`` [N], the tolerances
(``tolerance_N`` [N], ``tolerance_Nm`` [N·m], ``gap_tolerance``, ``feasibility_tol_N``,
``active_tol``), ``refine_iterations``, the squeeze direction ``u_squeeze`` (d,) or None, and
``layout`` (name -> slice of the flat loop memory ``mem``). The rule and the proofs behind
the bounds are in :mod:`drake_grasp.skipping`'s docstring.

Conventions: x (3n,) [N] stacks contact forces ``(t1, t2, n)`` in the contact frames; tau (q,)
``H x`` [N·m]; ``x = x0 + V z`` with V (3n, d); ``M = H V`` (q, d); the torque rows are
``lo <= H x <= hi`` (q,) [N·m].
"""

from __future__ import annotations

import functools
import math

import numpy as np
from pydrake.solvers import MathematicalProgram
from scipy.linalg.lapack import dgesv as _dgesv
from scipy.optimize import nnls

from drake_grasp.solvers import make_solver

__all__ = ["ActiveSet", "bounds", "check", "feasible", "multipliers", "refine", "square", "squeeze",
           "squeeze_direction"]


_NO_INDEX = np.zeros(0, dtype=int)


@functools.cache
def _identity(d: int) -> np.ndarray:
    """The (d, d) identity, made once per size (read-only: LAPACK gets it as the right-hand side)."""
    eye = np.eye(d)
    eye.flags.writeable = False
    return eye


def feasible(sk, x, tau, lo, hi):
    """Every slack (cones, normal bounds, torque rows) >= -feasibility_tol_N, in one reduction."""
    X = x.reshape(-1, 3)
    n, q = sk.n, sk.q
    slack = np.empty(2 * n + 2 * q)
    slack[:n] = sk.mu * X[:, 2] - np.hypot(X[:, 0], X[:, 1])
    slack[n : 2 * n] = X[:, 2] - sk.f_min
    slack[2 * n : 2 * n + q] = tau - lo
    slack[2 * n + q :] = hi - tau
    return slack.min() >= -sk.feasibility_tol_N


def squeeze(sk, x, V):
    """Smallest t >= 0 with x + t V u_s inside every cone and normal bound (inf if none)."""
    s = V @ sk.u_squeeze
    X, S = x.reshape(-1, 3), s.reshape(-1, 3)
    mu2 = sk.mu ** 2
    an, bn = X[:, 2], S[:, 2]
    at, bt = X[:, :2], S[:, :2]
    h0 = sk.mu * an - np.hypot(at[:, 0], at[:, 1])
    need = h0 < 0
    t = 0.0
    if need.any():
        A = (mu2 * bn * bn - (bt * bt).sum(1))[need]
        B = 2 * (mu2 * an * bn - (at * bt).sum(1))[need]
        C = (mu2 * an * an - (at * at).sum(1))[need]
        if (A <= 0).any() or (bn[need] <= 0).any():  # s not strictly inside that cone
            return math.inf, s
        disc = B * B - 4 * A * C
        if (disc < 0).any():
            return math.inf, s
        t = float(((-B + np.sqrt(disc)) / (2 * A)).max()) * (1 + 1e-9) + 1e-12
    low = an < sk.f_min
    if low.any():
        if (bn[low] <= 0).any():
            return math.inf, s
        t = max(t, float(((sk.f_min - an[low]) / bn[low]).max()) * (1 + 1e-9))
    return t, s


def bounds(sk, mem, H, V, x0, lo, hi, tau_c, M, duals=None):
    """(force bound [N], torque bound [N·m], relative gap) of a feasible candidate, from the
    multipliers in ``mem`` or ``duals = (a, mu_lo, mu_hi, sum nu)``."""
    sl = sk.layout
    a, mu_lo, mu_hi, nu = duals if duals is not None else \
        (mem[sl["a"]], mem[sl["mu_lo"]], mem[sl["mu_hi"]], mem[sl["nu"]][0])
    tau0 = H @ x0
    VT = V.T
    try:
        Y = np.linalg.solve(M.T, np.column_stack([VT @ a, VT]))
    except np.linalg.LinAlgError:
        return math.inf, math.inf, math.inf
    ya, B = Y[:, 0], Y[:, 1:]  # M^{-T} V^T a and (V M^{-1})^T
    eta = mu_lo - mu_hi
    y = ya + eta
    const = sk.f_min * nu
    if mu_lo.any():
        const += float(mu_lo[np.isfinite(lo)] @ lo[np.isfinite(lo)])
    if mu_hi.any():
        const += -float(mu_hi[np.isfinite(hi)] @ hi[np.isfinite(hi)])
    L1 = float(ya @ tau0 - a @ x0 + const)
    yy = float(y @ y)
    g = L1 * L1 / yy if (L1 > 0 and yy > 0) else 0.0
    cost2 = float(tau_c @ tau_c)
    dtau = math.sqrt(max(cost2 - g, 0.0))
    Bf = B.ravel()
    kx = math.sqrt(float(Bf @ Bf))  # ||V M^{-1}||_F >= its 2-norm
    cost = math.sqrt(cost2)
    gap = (cost - math.sqrt(g)) / cost if cost > 0 else (0.0 if g == 0 else math.inf)
    return kx * dtau, dtau, gap


def multipliers(sk, mem, x, tau, H, V, lo, hi, M):
    """Stores in ``mem`` the multipliers of the near-active constraints at a solve's optimum."""
    n, sl = sk.n, sk.layout
    X = x.reshape(-1, 3)
    mu = sk.mu
    Xn = X[:, 2]
    tol = sk.active_tol * (1.0 + np.abs(Xn))
    cone = np.flatnonzero(mu * Xn - np.hypot(X[:, 0], X[:, 1]) <= tol)
    normal = np.flatnonzero(Xn - sk.f_min <= tol) if sk.f_min > 0 else _NO_INDEX
    span = sk.active_tol * np.maximum(1.0, np.abs(tau))
    t_lo = np.flatnonzero(np.isfinite(lo) & (tau - lo <= span))
    t_hi = np.flatnonzero(np.isfinite(hi) & (hi - tau <= span))
    nc, nn = cone.size, normal.size
    k = nc + nn
    # Columns in x-space: cone i: K_i^T J s_i, s_i = (mu n, t1, t2), J = diag(1, -1, -1):
    # K_i^T (mu n, -t1, -t2) = (-t1, -t2, mu^2 n) at rows 3i..3i+2; normal i: e_{3i+2}.
    A = np.zeros((3 * n, k))
    j = np.arange(nc)
    Xc = X[cone]
    A[3 * cone, j] = -Xc[:, 0]
    A[3 * cone + 1, j] = -Xc[:, 1]
    A[3 * cone + 2, j] = mu[cone] ** 2 * Xc[:, 2]
    A[3 * normal + 2, nc + np.arange(nn)] = 1.0
    # a, mu_lo, mu_hi, nu and the masks are one stretch of the layout: cleared at once.
    mem[sl["a"].start : sl["act_hi"].stop] = 0.0
    if k:
        if M.shape[0] != M.shape[1]:  # M^T W = V^T A has no solution to take (d != q)
            return
        _, _, W, info = _dgesv(M.T, V.T @ A)
        if info != 0:
            return
    else:
        W = np.zeros((sk.q, 0))
    if t_lo.size or t_hi.size:
        Eq = _identity(sk.q)
        cols = np.hstack([W, Eq[:, t_lo], -Eq[:, t_hi]])
    else:
        cols = W
    if cols.shape[1] == 0:
        return
    beta, _ = nnls(cols, 2.0 * tau)
    nl = t_lo.size
    mem[sl["act_cone"]][cone[beta[:nc] > 0]] = 1.0
    mem[sl["act_normal"]][normal[beta[nc:k] > 0]] = 1.0
    mem[sl["act_lo"]][t_lo[beta[k : k + nl] > 0]] = 1.0
    mem[sl["act_hi"]][t_hi[beta[k + nl :] > 0]] = 1.0
    mem[sl["a"]] = A @ beta[:k]
    mem[sl["nu"]] = beta[nc:k].sum()
    mem[sl["mu_lo"]][t_lo] = beta[k : k + nl]
    mem[sl["mu_hi"]][t_hi] = beta[k + nl :]


def refine(sk, mem, H, V, x0, lo, hi, z, M):
    """The previous active set's optimum at the new data: Newton steps on its KKT system
    (the Lagrangian's Hessian includes the cones' curvature); a constraint whose
    multiplier turns negative is dropped and the steps repeated, once.

    Returns ``(z, duals, active)`` (duals as :func:`bounds` takes them, multipliers
    clipped at 0, which keeps the bound valid; active: the index arrays of the active
    set) or None when the KKT matrix is singular.
    """
    sl = sk.layout
    cone = np.flatnonzero(mem[sl["act_cone"]])
    normal = np.flatnonzero(mem[sl["act_normal"]])
    t_lo, t_hi = np.flatnonzero(mem[sl["act_lo"]]), np.flatnonzero(mem[sl["act_hi"]])
    d = sk.d
    Q = 2.0 * (M.T @ M)
    tau0 = H @ x0
    V3 = V.reshape(sk.n, 3, d)
    X0 = x0.reshape(-1, 3)
    # Cone multipliers of mu n - |t| >= 0 from the stored a (a_i = beta_i / |t_i| (-t1, -t2, mu^2 n)).
    beta_cone = mem[sl["a"]][3 * cone + 2] / sk.mu[cone]
    for attempt in range(2):
        mu = sk.mu[cone]
        nc, nn, nl = cone.size, normal.size, t_lo.size
        m = nc + nn + nl + t_hi.size
        Vc, X0c = V3[cone], X0[cone]  # (nc, 3, d), (nc, 3)
        Vn, x0n = V3[normal, 2], X0[normal, 2]
        K = np.zeros((d + m, d + m))
        rhs = np.empty(d + m)
        C = K[d:, :d]  # the constraint rows (a view into K)
        C[nc : nc + nn] = Vn
        C[nc + nn : nc + nn + nl] = M[t_lo]
        C[nc + nn + nl :] = -M[t_hi]
        for _ in range(sk.refine_iterations):
            Xc = X0c + Vc @ z
            tn = np.hypot(Xc[:, 0], Xc[:, 1])
            if (tn <= 0).any():
                return None
            th0, th1 = Xc[:, 0] / tn, Xc[:, 1] / tn
            Ct = -(th0[:, None] * Vc[:, 0] + th1[:, None] * Vc[:, 1])  # grad of -|t| in z
            C[:nc] = Ct + mu[:, None] * Vc[:, 2]
            tau = tau0 + M @ z
            rhs[d : d + nc] = tn - mu * Xc[:, 2]
            rhs[d + nc : d + nc + nn] = sk.f_min - x0n - Vn @ z
            rhs[d + nc + nn : d + nc + nn + nl] = lo[t_lo] - tau[t_lo]
            rhs[d + nc + nn + nl :] = tau[t_hi] - hi[t_hi]
            rhs[:d] = -2.0 * (M.T @ tau)
            # Hessian of the Lagrangian: Q + sum beta_i Vt_i^T (I - th th^T) Vt_i / |t_i|.
            wsq = np.sqrt(np.maximum(beta_cone, 0.0) / tn)
            Vw = (Vc[:, :2] * wsq[:, None, None]).reshape(-1, d)
            Cw = Ct * wsq[:, None]
            K[:d, :d] = Q + Vw.T @ Vw - Cw.T @ Cw
            K[:d, d:] = -C.T
            try:
                sol = np.linalg.solve(K, rhs)
            except np.linalg.LinAlgError:
                return None
            z = z + sol[:d]
            beta = sol[d:]
            beta_cone = beta[:nc]
        neg = beta < -1e-9 * max(1.0, float(np.abs(beta).max()))
        if attempt == 1 or not neg.any():
            break
        keep = ~neg
        cone, normal = cone[keep[:nc]], normal[keep[nc : nc + nn]]
        t_lo, t_hi = t_lo[keep[nc + nn : nc + nn + nl]], t_hi[keep[nc + nn + nl :]]
        beta_cone = beta_cone[keep[:nc]]
    beta = np.maximum(beta, 0.0)
    nc, nn = cone.size, normal.size
    Xc = X0[cone] + V3[cone] @ z
    tn = np.hypot(Xc[:, 0], Xc[:, 1])
    w = beta[:nc] / tn  # the gradient of mu n - |t| is a_i / |t_i| on the cone's surface
    a = np.zeros(3 * sk.n)
    A3 = a.reshape(-1, 3)
    A3[cone, 0], A3[cone, 1], A3[cone, 2] = -w * Xc[:, 0], -w * Xc[:, 1], w * sk.mu[cone] ** 2 * Xc[:, 2]
    A3[normal, 2] += beta[nc : nc + nn]
    mu_lo, mu_hi = np.zeros(sk.q), np.zeros(sk.q)
    mu_lo[t_lo] = beta[nc + nn : nc + nn + t_lo.size]
    mu_hi[t_hi] = beta[nc + nn + t_lo.size :]
    active = {"act_cone": cone, "act_normal": normal, "act_lo": t_lo, "act_hi": t_hi}
    return z, (a, mu_lo, mu_hi, float(beta[nc : nc + nn].sum())), active


class ActiveSet:
    """A stored active set decoded once (a cache entry of the skipper, not state): its index
    arrays and the constants :func:`square` reads, so a kept step does no decoding.

    Attributes:
        cone, normal, t_lo, t_hi: the active cones, normal bounds and torque rows (index arrays).
        mu: (nc,) the active cones' design friction; cn: their normal rows of x (``3 cone + 2``).
        nc, nn, nl, m: counts (cones, normal bounds, lower torque rows, all); applies: the fast
        path applies (``0 < nc`` and ``m <= d``); square: ``m == d``.
        rows: (3 nc,) the rows of x of the active cones, t1 rows, then t2 rows, then n rows;
        rows_n: (nn,) the normal rows of the active normal bounds (``3 normal + 2``).
    """

    __slots__ = ("cone", "normal", "t_lo", "t_hi", "mu", "cn", "nc", "nn", "nl", "m", "applies", "square",
                 "rows", "rows_n", "rows_all", "mu_col")

    def __init__(self, d: int, mu_all, cone, normal, t_lo, t_hi):
        self.cone, self.normal, self.t_lo, self.t_hi = cone, normal, t_lo, t_hi
        self.mu = mu_all[cone]
        self.mu_col = self.mu[:, None]
        self.cn = 3 * cone + 2
        self.nc, self.nn, self.nl = cone.size, normal.size, t_lo.size
        self.m = self.nc + self.nn + self.nl + t_hi.size
        self.applies = 0 < self.nc and self.m <= d
        self.square = self.m == d
        self.rows = np.concatenate([3 * cone, 3 * cone + 1, self.cn])
        self.rows_n = 3 * normal + 2
        self.rows_all = np.concatenate([self.rows, self.rows_n])  # one gather of both


def square(sk, active: ActiveSet, mem, H, V, x0, lo, hi, z, M):
    """The fast path of :func:`refine` (m <= d active constraints, at least one cone):
    with exactly d they alone fix z (Newton steps on them, the multipliers from
    stationarity ``C^T beta = 2 M^T tau``); with fewer, Newton steps on the KKT system
    with the cones' curvature in the Lagrangian's Hessian. The certificate in closed form.

    With the cones relaxed to their tangent half-spaces at the candidate (``mu n - t_hat . t
    >= 0`` holds on the whole cone for any unit ``t_hat``), the Lagrangian with these
    multipliers is ``||tau||² - beta^T (C z + e)``, whose infimum over z with the best scale
    of beta is ``g = L1² / ||y||²``, ``y = M^{-T} C^T beta = 2 tau_r`` (tau_r: the refined
    point's torque, when stationarity holds), ``L1 = y^T tau0 - beta^T e``. Returns None when
    the path does not apply (more than d constraints or no cone, a singular system, a negative
    multiplier: the active set changed), else ``(z, x, tau, reason, fb, tb, gap, t)``.
    """
    if not active.applies:
        return None
    nc, nn, nl, m, mu = active.nc, active.nn, active.nl, active.m, active.mu
    t_lo, t_hi = active.t_lo, active.t_hi
    d = sk.d
    nc2 = 2 * nc
    tau0 = H @ x0
    # The active cones' rows of V and x0 gathered once: t1 rows, t2 rows, n rows (then the normal rows).
    nc3 = 3 * nc
    VG = V[active.rows_all]
    x0G = x0[active.rows_all]
    Vg, x0g = VG[:nc3], x0G[:nc3]
    Vt1, Vt2 = Vg[:nc], Vg[nc:nc2]
    muVn = active.mu_col * Vg[nc2:]
    C = np.empty((m, d))
    e = np.empty(m)
    # The linear rows (constant in z): n - f_min, tau - lo, hi - tau.
    if nn:
        C[nc : nc + nn] = VG[nc3:]
        np.subtract(x0G[nc3:], sk.f_min, out=e[nc : nc + nn])
    if nl:
        C[nc + nn : nc + nn + nl] = M[t_lo]
        e[nc + nn : nc + nn + nl] = tau0[t_lo] - lo[t_lo]
    if t_hi.size:
        C[nc + nn + nl :] = -M[t_hi]
        e[nc + nn + nl :] = hi[t_hi] - tau0[t_hi]
    is_square = active.square
    if not is_square:  # the KKT system [[Hess L, -C^T], [C, 0]] [dz; beta] = [-grad f; -r]
        MT = M.T
        Q = MT @ M
        Q *= 2.0
        grad0 = MT @ tau0  # -grad f = -2 M^T (tau0 + M z) = grad0 - Q z
        grad0 *= -2.0
        # Fortran order: LAPACK factors it in place (every block is set again each iteration).
        K = np.zeros((d + m, d + m), order="F")
        rhs = np.empty(d + m)
        beta = np.zeros(m)
        np.maximum(mem[sk.layout["a"]][active.cn] / mu, 0.0, out=beta[:nc])  # cone multipliers of the last step
        # The Hessian's curvature rows: the cones' t1 and t2 rows of V, then t_hat . t (set per iteration).
        S = np.empty((3 * nc, d))
        S[:nc2] = Vg[:nc2]
        Ct = S[nc2:]
        ww = np.empty(3 * nc)
    else:
        Ct = np.empty((nc, d))
    for it in range(sk.refine_iterations):
        Xg = x0g + Vg @ z
        X1, X2 = Xg[:nc], Xg[nc:nc2]
        tn = np.hypot(X1, X2)
        th0, th1 = X1 / tn, X2 / tn
        np.multiply(th0[:, None], Vt1, out=Ct)  # t_hat . t in z
        Ct += th1[:, None] * Vt2
        np.subtract(muVn, Ct, out=C[:nc])
        # Residuals: mu n - |t| of the cones; C z + e of the linear rows.
        r = C @ z
        r[:nc] = mu * Xg[nc2:] - tn
        if m > nc:
            r[nc:] += e[nc:]
        if it > 0 and np.abs(r).max() <= 1e-12 * (1.0 + tn.max()):
            break  # converged: the active set's constraints hold to rounding
        if is_square:
            _, _, dz, info = _dgesv(C, r)
            if info != 0:
                return None
            z = z - dz
            continue
        # Hessian of the Lagrangian: Q + sum w_i (Vt_i^T Vt_i - (V_i^T t_hat)(t_hat^T V_i)), w_i = beta_i / |t_i|
        # (the cones' curvature), as S^T diag(w, w, -w) S.
        w = np.maximum(beta[:nc], 0.0) / tn
        ww[:nc] = w
        ww[nc:nc2] = w
        np.negative(w, out=ww[nc2:])
        if it > 0:
            K[d:, d:] = 0.0  # the LU of the last iteration overwrote it
        np.add(Q, (S.T * ww) @ S, out=K[:d, :d])
        np.negative(C.T, out=K[:d, d:])
        K[d:, :d] = C
        np.subtract(grad0, Q @ z, out=rhs[:d])
        np.negative(r, out=rhs[d:])
        _, _, sol, info = _dgesv(K, rhs, overwrite_a=1, overwrite_b=1)
        if info != 0:
            return None
        z = z + sol[:d]
        beta = sol[d:]
    tau_r = tau0 + M @ z
    if is_square:
        _, _, beta, info = _dgesv(C.T, 2.0 * (M.T @ tau_r))
        if info != 0:
            return None
    if beta.min() < 0:
        return None
    # The cones relaxed to half-spaces mu n - t_hat . t >= 0 with the last iteration's t_hat (valid
    # for any unit t_hat; C's cone rows are these): their constant part in z.
    e[:nc] = mu * x0g[nc2:] - th0 * x0g[:nc] - th1 * x0g[nc:nc2]
    x = x0 + V @ z
    tau = tau_r
    t = 0.0
    if not feasible(sk, x, tau, lo, hi):
        if sk.u_squeeze is None:
            return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
        t, s = squeeze(sk, x, V)
        if not math.isfinite(t):
            return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
        x = x + t * s
        z = z + t * sk.u_squeeze
        tau = H @ x
        if not feasible(sk, x, tau, lo, hi):
            return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
    # y = M^{-T} C^T beta is 2 tau_r up to the solve's rounding: computed, not assumed. M^T is
    # M's memory in Fortran order: LAPACK reads it as is; MinvT = M^{-T}.
    _, _, MinvT, info = _dgesv(M.T, _identity(d))
    if info != 0:
        return z, x, tau, "singular", math.inf, math.inf, math.inf, t
    y = MinvT @ (C.T @ beta)
    L1 = float(y @ tau0 - beta @ e)
    yy = float(y @ y)
    g = L1 * L1 / yy if (L1 > 0 and yy > 0) else 0.0
    cost2 = float(tau @ tau)
    tb = math.sqrt(max(cost2 - g, 0.0))
    F = (V @ MinvT.T).ravel()
    fb = math.sqrt(float(F @ F)) * tb
    cost = math.sqrt(cost2)
    gap = (cost - math.sqrt(g)) / cost if cost > 0 else 0.0
    reason = "torque_bound" if tb > sk.tolerance_Nm else "force_bound" if fb > sk.tolerance_N else \
        "gap" if gap > sk.gap_tolerance else "kept"
    if reason == "kept":  # the multipliers for the next step, in the layout of a
        sl = sk.layout
        a = mem[sl["a"]]
        a[:] = 0.0
        bc = beta[:nc]
        nbc = -bc
        a[active.rows] = np.concatenate([nbc * th0, nbc * th1, bc * mu])
        if nn:
            a[active.rows_n] += beta[nc : nc + nn]
        mem[sl["nu"]] = float(beta[nc : nc + nn].sum())
        mem[sl["mu_lo"].start : sl["mu_hi"].stop] = 0.0  # adjacent in the layout
        if m > nc + nn:
            mem[sl["mu_lo"]][t_lo] = beta[nc + nn : nc + nn + nl]
            mem[sl["mu_hi"]][t_hi] = beta[nc + nn + nl :]
    return z, x, tau, reason, fb, tb, gap, t


def check(sk, mem, H, V, x0, lo, hi, z, x, M, duals=None):
    """Feasibility (with the squeeze) and the certificate of one candidate: (z, x, tau, reason, fb, tb, gap, t)."""
    tau = H @ x
    t = 0.0
    if not feasible(sk, x, tau, lo, hi) and sk.u_squeeze is not None:
        t, s = squeeze(sk, x, V)
        if math.isfinite(t):
            x = x + t * s
            z = z + t * sk.u_squeeze
            tau = H @ x
    if not feasible(sk, x, tau, lo, hi):
        return z, x, tau, "infeasible", math.inf, math.inf, math.inf, t
    fb, tb, gap = bounds(sk, mem, H, V, x0, lo, hi, tau, M, duals)
    if not math.isfinite(tb):
        reason = "singular"
    elif tb > sk.tolerance_Nm:
        reason = "torque_bound"
    elif fb > sk.tolerance_N:
        reason = "force_bound"
    elif gap > sk.gap_tolerance:
        reason = "gap"
    else:
        reason = "kept"
    return z, x, tau, reason, fb, tb, gap, t


def squeeze_direction(V, mu):
    """u (d,) maximizing the smallest margin of ``V u`` in the cones ``||t|| <= mu n`` with ||u||_inf <= 1.

    Solved once (Clarabel). Returns None when no direction is strictly inside every cone.
    """
    n, d = V.shape[0] // 3, V.shape[1]
    prog = MathematicalProgram()
    u = prog.NewContinuousVariables(d, "u")
    m = prog.NewContinuousVariables(1, "m")
    prog.AddLinearCost([-1.0], 0.0, m)
    for i in range(n):
        Vi = V[3 * i : 3 * i + 3]
        A = np.zeros((3, d + 1))
        A[0, :d], A[0, d] = mu[i] * Vi[2], -1.0
        A[1, :d], A[2, :d] = Vi[0], Vi[1]
        prog.AddLorentzConeConstraint(A, np.zeros(3), np.concatenate([u, m]))
    prog.AddBoundingBoxConstraint(-1.0, 1.0, u)
    prog.AddBoundingBoxConstraint(-10.0, 10.0, m)
    solver, options = make_solver("clarabel")
    result = solver.Solve(prog, None, options)
    if not result.is_success() or result.GetSolution(m)[0] <= 0:
        return None
    return result.GetSolution(u)
