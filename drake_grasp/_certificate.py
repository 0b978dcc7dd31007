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

__all__ = ["bounds", "check", "feasible", "multipliers", "refine", "square", "squeeze", "squeeze_direction"]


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
    tn = np.hypot(X[:, 0], X[:, 1])
    scale = 1.0 + np.abs(X[:, 2])
    cone = np.flatnonzero(mu * X[:, 2] - tn <= sk.active_tol * scale)
    normal = np.flatnonzero(X[:, 2] - sk.f_min <= sk.active_tol * scale) if sk.f_min > 0 else \
        np.zeros(0, dtype=int)
    span = np.maximum(1.0, np.abs(tau))
    t_lo = np.flatnonzero(np.isfinite(lo) & (tau - lo <= sk.active_tol * span))
    t_hi = np.flatnonzero(np.isfinite(hi) & (hi - tau <= sk.active_tol * span))
    # Columns in x-space: cone i: K_i^T J s_i, s_i = (mu n, t1, t2), J = diag(1, -1, -1):
    # K_i^T (mu n, -t1, -t2) = (-t1, -t2, mu^2 n) at rows 3i..3i+2; normal i: e_{3i+2}.
    A = np.zeros((3 * n, cone.size + normal.size))
    for j, i in enumerate(cone):
        A[3 * i : 3 * i + 3, j] = (-X[i, 0], -X[i, 1], mu[i] ** 2 * X[i, 2])
    for j, i in enumerate(normal):
        A[3 * i + 2, cone.size + j] = 1.0
    try:
        W = np.linalg.solve(M.T, V.T @ A) if A.shape[1] else np.zeros((sk.q, 0))
    except np.linalg.LinAlgError:
        W = None
    for name in ("a", "act_cone", "act_normal", "act_lo", "act_hi"):
        mem[sl[name]] = 0.0
    mem[sl["mu_lo"]] = 0.0
    mem[sl["mu_hi"]] = 0.0
    mem[sl["nu"]] = 0.0
    if W is None:
        return
    Eq = np.eye(sk.q)
    cols = np.hstack([W, Eq[:, t_lo], -Eq[:, t_hi]])
    if cols.shape[1] == 0:
        return
    beta, _ = nnls(cols, 2.0 * tau)
    k = A.shape[1]
    for name, idx, b in (("act_cone", cone, beta[: cone.size]), ("act_normal", normal, beta[cone.size : k]),
                         ("act_lo", t_lo, beta[k : k + t_lo.size]), ("act_hi", t_hi, beta[k + t_lo.size :])):
        mask = np.zeros(sk.layout[name].stop - sk.layout[name].start)
        mask[idx[b > 0]] = 1.0
        mem[sk.layout[name]] = mask
    mem[sl["a"]] = A @ beta[:k]
    mem[sl["nu"]] = beta[cone.size:k].sum()
    mem[sl["mu_lo"]][t_lo] = beta[k : k + t_lo.size]
    mem[sl["mu_hi"]][t_hi] = beta[k + t_lo.size :]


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


def square(sk, active, mem, H, V, x0, lo, hi, z, M):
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
    cone, normal, t_lo, t_hi, mu, cn = active
    nc, nn, nl = cone.size, normal.size, t_lo.size
    d = sk.d
    m = nc + nn + nl + t_hi.size
    if m > d or nc == 0:
        return None
    tau0 = H @ x0
    V3 = V.reshape(sk.n, 3, d)
    Vc = V3[cone]
    X0c = x0.reshape(-1, 3)[cone]
    C = np.empty((m, d))
    e = np.empty(m)
    if m > nc:  # the linear rows (constant in z): n - f_min, tau - lo, hi - tau
        C[nc : nc + nn] = V3[normal, 2]
        C[nc + nn : nc + nn + nl] = M[t_lo]
        C[nc + nn + nl :] = -M[t_hi]
        e[nc : nc + nn] = x0[3 * normal + 2] - sk.f_min
        e[nc + nn : nc + nn + nl] = tau0[t_lo] - lo[t_lo]
        e[nc + nn + nl :] = hi[t_hi] - tau0[t_hi]
    square = m == d
    if not square:  # the KKT system [[Hess L, -C^T], [C, 0]] [dz; beta] = [-grad f; -r]
        Q = 2.0 * (M.T @ M)
        K = np.zeros((d + m, d + m))
        rhs = np.empty(d + m)
        beta = np.maximum(mem[sk.layout["a"]][cn] / mu, 0.0)  # cone multipliers of the last step
        if m > nc:
            beta = np.concatenate([beta, np.zeros(m - nc)])
    for it in range(sk.refine_iterations):
        Xc = X0c + Vc @ z
        tn = np.hypot(Xc[:, 0], Xc[:, 1])
        th0, th1 = Xc[:, 0] / tn, Xc[:, 1] / tn
        Ct = th0[:, None] * Vc[:, 0] + th1[:, None] * Vc[:, 1]  # t_hat . t in z
        C[:nc] = mu[:, None] * Vc[:, 2] - Ct
        # Residuals: mu n - |t| of the cones; C z + e of the linear rows.
        r = C @ z
        r[:nc] = mu * Xc[:, 2] - tn
        if m > nc:
            r[nc:] += e[nc:]
        if it > 0 and np.abs(r).max() <= 1e-12 * (1.0 + tn.max()):
            break  # converged: the active set's constraints hold to rounding
        if square:
            _, _, dz, info = _dgesv(C, r)
            if info != 0:
                return None
            z = z - dz
            continue
        # Hessian of the Lagrangian: Q + sum beta_i Vt_i^T (I - th th^T) Vt_i / |t_i| (the cones' curvature).
        wsq = np.sqrt(np.maximum(beta[:nc], 0.0) / tn)
        Vw = (Vc[:, :2] * wsq[:, None, None]).reshape(-1, d)
        Cw = Ct * wsq[:, None]
        K[:d, :d] = Q + Vw.T @ Vw - Cw.T @ Cw
        K[:d, d:] = -C.T
        K[d:, :d] = C
        rhs[:d] = -2.0 * (M.T @ (tau0 + M @ z))
        rhs[d:] = -r
        _, _, sol, info = _dgesv(K, rhs)
        if info != 0:
            return None
        z = z + sol[:d]
        beta = sol[d:]
    tau_r = tau0 + M @ z
    if square:
        _, _, beta, info = _dgesv(C.T.copy(), 2.0 * (M.T @ tau_r))
        if info != 0:
            return None
    if beta.min() < 0:
        return None
    # The cones relaxed to half-spaces mu n - t_hat . t >= 0 with the last iteration's t_hat (valid
    # for any unit t_hat; C's cone rows are these): their constant part in z.
    e[:nc] = mu * X0c[:, 2] - th0 * X0c[:, 0] - th1 * X0c[:, 1]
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
    # y = M^{-T} C^T beta is 2 tau_r up to the solve's rounding: computed, not assumed.
    _, _, Minv, info = _dgesv(M, _identity(sk.d))
    if info != 0:
        return z, x, tau, "singular", math.inf, math.inf, math.inf, t
    y = Minv.T @ (C.T @ beta)
    L1 = float(y @ tau0 - beta @ e)
    yy = float(y @ y)
    g = L1 * L1 / yy if (L1 > 0 and yy > 0) else 0.0
    cost2 = float(tau @ tau)
    tb = math.sqrt(max(cost2 - g, 0.0))
    F = (V @ Minv).ravel()
    fb = math.sqrt(float(F @ F)) * tb
    cost = math.sqrt(cost2)
    gap = (cost - math.sqrt(g)) / cost if cost > 0 else 0.0
    reason = "torque_bound" if tb > sk.tolerance_Nm else "force_bound" if fb > sk.tolerance_N else \
        "gap" if gap > sk.gap_tolerance else "kept"
    if reason == "kept":  # the multipliers for the next step, in the layout of a
        sl = sk.layout
        a = np.zeros(3 * sk.n)
        a3 = a.reshape(-1, 3)
        bc = beta[:nc]
        a3[cone, 0], a3[cone, 1], a3[cone, 2] = -bc * th0, -bc * th1, bc * mu
        a3[normal, 2] += beta[nc : nc + nn]
        mem[sl["a"]] = a
        mem[sl["nu"]] = float(beta[nc : nc + nn].sum())
        mu_lo, mu_hi = mem[sl["mu_lo"]], mem[sl["mu_hi"]]
        mu_lo[:] = 0.0
        mu_hi[:] = 0.0
        mu_lo[t_lo] = beta[nc + nn : nc + nn + nl]
        mu_hi[t_hi] = beta[nc + nn + nl :]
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
