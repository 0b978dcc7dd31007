"""Contact forces predicted by the compliance model (:class:`~drake_grasp.compliance.GraspCompliance`).

* :func:`predict_contact_forces`: the quasistatic solution with unilateral contacts and
  friction (an active-set iteration; the equations are in :mod:`drake_grasp.compliance`);
* :func:`prediction_map`: the affine map from actuation and wrench to the predicted forces
  for a fixed contact state (what a robust Problem 6 constrains);
* :func:`predict_contact_history`: SAP's creep over time (regularized stiction as a damper); ``contact_law="sap"``
  solves each step's contact state as SAP does (cone projection, one convex problem: what ``simulate`` uses),
  ``dynamics=True`` adds the inertia and joint damping (needed on the Shadow hand: ``docs/compliance.md``).

Conventions of :mod:`drake_grasp.grasp`: x_i = (t1, t2, n), the hand's force on the object,
n into the object; wrenches [torque; force] about the object origin, in W.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError, check_choice
from drake_grasp.grasp import GraspModel, float_array, friction_cone_ratio, nonnegative_vector
from drake_grasp.subspaces import decompose

__all__ = ["ComplianceHistory", "CompliancePrediction", "predict_contact_forces", "predict_contact_history",
           "prediction_map"]


@array_equality
@dataclass(frozen=True)
class CompliancePrediction:
    """What :func:`predict_contact_forces` predicts (n contacts, nv hand velocities).

    Attributes:
        x: (3n,) contact forces, hand on object, contact frames (t1, t2, n) [N].
        parts: dict "AO", "PO", "AI", "PI" → (3n,), the four-subspace split of ``x``.
        delta_u: (6,) object displacement ``[δθ; δp]`` (rotation vector [rad], translation [m], in W).
        delta_q: (nv,) hand joint displacement [rad or m].
        released: (n,) contacts released (would pull); sliding: (n,) contacts on their cone.
        iterations: active-set solves used; converged: the set stopped changing.
        residual: max |G x + w_ext| and max |Jᵀ x + Kq Δq − (B u + τ_g)| (object, hand) [N, N·m].
        cone_ratio: (n,) ``|f_t| / f_n``.
    """

    x: np.ndarray
    parts: dict
    delta_u: np.ndarray
    delta_q: np.ndarray
    released: np.ndarray
    sliding: np.ndarray
    iterations: int
    converged: bool
    residual: tuple
    cone_ratio: np.ndarray

    @property
    def part_norms(self) -> dict:
        """The 2-norms [N] of the AO, PO, AI, PI parts of ``x`` (dict)."""
        return {k: float(np.linalg.norm(v)) for k, v in self.parts.items()}


def _check_iterations(max_iterations) -> int:
    """``max_iterations`` as an integer >= 1, or a GraspInputError naming it."""
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise GraspInputError(f"max_iterations must be an integer >= 1; got {max_iterations!r}")
    return int(max_iterations)


def _check_models(grasp, compliance) -> None:
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    if not isinstance(compliance, GraspCompliance):
        raise GraspInputError(f"compliance must be a GraspCompliance; got {type(compliance).__name__}")
    if compliance.J.shape[0] != grasp.num_forces:
        raise GraspInputError(f"compliance has {compliance.num_contacts} contacts, grasp {grasp.num_contacts}")


def _check_inputs(grasp, actuation, w_ext, compliance, preload):
    _check_models(grasp, compliance)
    nu = compliance.B.shape[1]
    try:
        u = np.asarray(actuation, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"actuation must be a numeric ({nu},) vector [N·m]; got {actuation!r}") from exc
    if u.shape != (nu,):
        raise GraspInputError(f"actuation must be a finite ({nu},) vector (actuator order) [N·m]; got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        raise GraspInputError(f"actuation has non-finite entries: {u.tolist()}")
    w = grasp.check_wrench(w_ext)
    lam0 = np.zeros(grasp.num_forces) if preload is None else grasp.check_force(preload, "preload")
    return u, w, lam0


def _contact_law(state, t_hat, k_t, k_n, mu, lam0):
    """(c, M) with λ = c + M δ for the contact states (0 stick, 1 slide, 2 released)."""
    n = state.size
    M = np.zeros((3 * n, 3 * n))
    c = np.zeros(3 * n)
    for i in range(n):
        s = slice(3 * i, 3 * i + 3)
        if state[i] == 0:
            M[s, s] = np.diag([k_t[i], k_t[i], k_n[i]])
            c[s] = lam0[s]
        elif state[i] == 1:
            row = np.zeros(3)
            row[2] = k_n[i]
            M[3 * i + 2, s] = row
            M[3 * i: 3 * i + 2, s] = mu[i] * np.outer(t_hat[i], row)
            c[3 * i + 2] = lam0[3 * i + 2]
            c[3 * i: 3 * i + 2] = mu[i] * t_hat[i] * lam0[3 * i + 2]
    return c, M


def _solve(A, M, c, Kq, f, K_extra=None):
    K = A.T @ M @ A
    K[6:, 6:] += Kq
    if K_extra is not None:
        K += K_extra
    return np.linalg.lstsq(K, f - A.T @ c, rcond=1e-12)[0]


def _cone_projection(z, m, mu):
    """SAP's projection of trial forces onto the friction cones, per contact.

    ``z`` (n, 3) trial forces (t1, t2, n), ``m`` (n, 3) the element stiffness (diagonal),
    ``mu`` (n,). Returns ``λ`` (n, 3), its Jacobian ``dλ/dz`` (n, 3, 3) and the states
    (0 stick, 1 slide, 2 released): ``λ`` is the projection of ``z`` onto the cone
    ``‖λ_t‖ <= μ λ_n`` in the ``m⁻¹`` metric (Drake's SapFrictionConeConstraint with ``R = m⁻¹``).
    """
    s = np.sqrt(m)  # z̃ = z / s lives where the projection is Euclidean, onto the cone of μ̃
    zt = z / s
    mt = mu * s[:, 2] / s[:, 0]
    t = zt[:, :2]
    nrm = np.linalg.norm(t, axis=1)
    zn = zt[:, 2]
    lam_t = zt.copy()
    D = np.broadcast_to(np.eye(3), (z.shape[0], 3, 3)).copy()
    state = np.zeros(z.shape[0], dtype=int)
    polar = (mt * nrm <= -zn) & (zn < 0)  # the apex z = 0 counts as stick (the Newton step needs a Hessian)
    lam_t[polar] = 0.0
    D[polar] = 0.0
    state[polar] = 2
    cone = ~polar & (nrm > mt * zn)
    for i in np.flatnonzero(cone):
        that = t[i] / nrm[i]
        a = 1.0 + mt[i] ** 2
        nn = (zn[i] + mt[i] * nrm[i]) / a
        lam_t[i, :2] = mt[i] * nn * that
        lam_t[i, 2] = nn
        Dt = (mt[i] ** 2 / a) * np.outer(that, that) + (mt[i] * nn / nrm[i]) * (np.eye(2) - np.outer(that, that))
        D[i, :2, :2] = Dt
        D[i, :2, 2] = mt[i] * that / a
        D[i, 2, :2] = mt[i] * that / a
        D[i, 2, 2] = 1.0 / a
        state[i] = 1
    lam = lam_t * s
    # dλ/dz = S D S⁻¹ in the original variables (S = diag(s)); symmetric after the δ chain rule.
    J = s[:, :, None] * D / s[:, None, :]
    return lam, J, state


def _convex_step(A, c, m, mu, K_extra, f, y0, *, max_newton: int = 100):
    """One step of the contact law as SAP solves it: minimizes the convex
    ``Σ_i ½‖λ_i‖²_{m_i⁻¹} + ½ yᵀ K̃ y − fᵀ y`` (``λ_i`` the cone projection of ``c_i + m_i δ_i``,
    ``δ = A y``) by Newton's method with a backtracking line search.
    Returns ``(y, λ (3n,), states (n,), converged)``."""
    n = c.size // 3
    C = c.reshape(n, 3)
    Mm = m.reshape(n, 3)

    def evaluate(y):
        z = C + Mm * (A @ y).reshape(n, 3)
        lam, dlam, st = _cone_projection(z, Mm, mu)
        phi = 0.5 * float(np.sum(lam * lam / Mm)) + 0.5 * y @ K_extra @ y - f @ y
        return phi, lam.reshape(-1), dlam, st, z

    y = y0.copy()
    phi, lam, dlam, st, _ = evaluate(y)
    scale = max(1.0, float(np.abs(f).max()), float(np.abs(A.T @ lam).max()))
    converged = False
    for _ in range(max_newton):
        g = A.T @ lam + K_extra @ y - f
        if float(np.abs(g).max()) <= 1e-10 * scale:
            converged = True
            break
        W = np.zeros((3 * n, 3 * n))
        for i in range(n):
            W[3 * i: 3 * i + 3, 3 * i: 3 * i + 3] = dlam[i] * Mm[i][None, :]  # dλ/dδ = (dλ/dz) diag(m)
        Hs = A.T @ W @ A + K_extra
        dy = -np.linalg.lstsq(Hs, g, rcond=1e-13)[0]
        slope = float(g @ dy)
        if slope >= 0:  # not a descent direction (singular Hessian): a gradient step
            dy = -g / max(float(np.abs(np.diag(Hs)).max()), float(m.max()) * float(np.abs(A).max()) ** 2)
            slope = float(g @ dy)
        alpha = 1.0
        for _ in range(40):
            trial = evaluate(y + alpha * dy)
            if trial[0] <= phi + 1e-4 * alpha * slope + 1e-14 * abs(phi):
                break
            alpha *= 0.5
        y = y + alpha * dy
        phi, lam, dlam, st, _ = trial
    return y, lam, st, converged


def predict_contact_forces(grasp: GraspModel, actuation, w_ext, compliance: GraspCompliance, *, preload=None,
                           mu=None, max_iterations: int = 50, unilateral: bool = True,
                           friction: bool = True) -> CompliancePrediction:
    """Contact forces of the grasp under an actuation and an external wrench (quasistatic, linearized).

    Solves the model of the module docstring: ``λ = λ0 + Kc (J Δq − Gᵀ Δu)``, ``G λ + w_ext = 0``,
    ``Jᵀ λ + Kq Δq = B u + τ_g``, with contacts that would pull released and contacts beyond
    their friction cone sliding (active-set iteration, at most ``max_iterations`` solves).

    Args:
        grasp: the grasp (G, H, mu) at the linearization configuration; ``grasp.G`` is used
            (``compliance.J`` gives the hand side).
        actuation: (nu,) actuation u [N·m], the plant's actuator order (what the plant's
            actuation port receives; a gravity-compensation part cancels ``τ_g``).
        w_ext: (6,) external wrench on the object, ``[torque; force]`` about its origin, in W,
            weight included.
        compliance: a :class:`GraspCompliance`.
        preload: (3n,) contact forces ``λ0`` at the configuration (before Δu, Δq) [N];
            default 0 (contacts at exact tangency).
        mu: true friction coefficient(s) for the sliding test; default ``grasp.mu``.
        max_iterations: bound on the active-set solves.
        unilateral, friction: turn the release / sliding tests off (a plain linear solve).

    Returns:
        :class:`CompliancePrediction`.
    """
    u, w, lam0 = _check_inputs(grasp, actuation, w_ext, compliance, preload)
    _check_iterations(max_iterations)
    n = grasp.num_contacts
    mu = grasp.mu if mu is None else nonnegative_vector("mu", mu, n, allow_zero=False)
    A = np.hstack([-grasp.G.T, compliance.J])
    f = np.concatenate([w, compliance.B @ u + compliance.tau_gravity])
    kt, kn = compliance.k_tangential, compliance.k_normal
    state = np.zeros(n, dtype=int)
    t_hat = np.zeros((n, 2))
    converged = False
    iterations = 0
    seen = set()
    while iterations < int(max_iterations):
        iterations += 1
        c, M = _contact_law(state, t_hat, kt, kn, mu, lam0)
        y = _solve(A, M, c, compliance.Kq, f)
        delta = A @ y
        lam = c + M @ delta
        trial = lam0 + compliance.Kc @ delta
        new_state = state.copy()
        new_t = t_hat.copy()
        tol = 1e-9 * max(1e-3, float(np.max(np.abs(trial))))  # [N]: zero-force contacts are released
        for i in range(n):
            tn = trial[3 * i + 2]
            tt = trial[3 * i: 3 * i + 2]
            if unilateral and tn <= tol:
                new_state[i] = 2
                continue
            if not friction:
                new_state[i] = 0
                continue
            ft = np.linalg.norm(tt)
            if state[i] == 1:
                # Plastic slip along t_hat must be >= 0, else stick again.
                slip = delta[3 * i: 3 * i + 2] - (lam[3 * i: 3 * i + 2] - lam0[3 * i: 3 * i + 2]) / max(kt[i], 1e-300)
                if kt[i] > 0 and slip @ t_hat[i] < 0:
                    new_state[i] = 0
                    continue
                new_state[i] = 1
                if ft > 0:  # relaxed fixed point t̂ = dir(trial(t̂)): plain substitution can oscillate
                    mid = t_hat[i] + tt / ft
                    new_t[i] = mid / np.linalg.norm(mid) if np.linalg.norm(mid) > 1e-12 else tt / ft
            elif ft > mu[i] * tn + tol:
                new_state[i] = 1
                new_t[i] = tt / ft
            else:
                new_state[i] = 0
        if np.array_equal(new_state, state) and np.allclose(new_t, t_hat, atol=1e-7):
            converged = True
            break
        key = (new_state.tobytes(), np.round(new_t, 9).tobytes())
        if key in seen:  # the active set cycles (a degenerate grasp, e.g. fingers with no torque)
            break
        seen.add(key)
        state, t_hat = new_state, new_t
    x = lam
    obj_res = float(np.max(np.abs(grasp.G @ x + w)))
    hand_res = float(np.max(np.abs(compliance.J.T @ x + compliance.Kq @ y[6:] - f[6:]))) if y.size > 6 else 0.0
    parts = decompose(grasp).split(x)
    return CompliancePrediction(x=x, parts=parts, delta_u=y[:6], delta_q=y[6:], released=state == 2,
                                sliding=state == 1, iterations=iterations, converged=converged,
                                residual=(obj_res, hand_res), cone_ratio=friction_cone_ratio(x, n))


def prediction_map(grasp: GraspModel, compliance: GraspCompliance, *, preload=None, stick=None):
    """The affine map of the all-stick (or given contact-state) prediction:
    ``x_pred = L_u u + L_w w_ext + l0``.

    With every contact sticking the prediction is linear in the actuation and the wrench (what
    :class:`~drake_grasp.robust.RobustProblem6` puts in its cones). ``stick`` (n,) bool: contacts
    to keep (others released; default all); ``preload`` (3n,) [N]. Raises GraspInputError.

    Returns:
        ``(L_u (3n, nu), L_w (3n, 6), l0 (3n,))``; ``l0`` holds the preload and finger gravity.
    """
    _check_models(grasp, compliance)
    n = grasp.num_contacts
    lam0 = np.zeros(grasp.num_forces) if preload is None else grasp.check_force(preload, "preload")
    if stick is not None and np.shape(stick) != (n,):
        raise GraspInputError(f"stick must be ({n},) booleans (one per contact); got shape {np.shape(stick)}")
    state = np.zeros(n, dtype=int) if stick is None else np.where(np.asarray(stick, dtype=bool), 0, 2)
    c, M = _contact_law(state, np.zeros((n, 2)), compliance.k_tangential, compliance.k_normal, np.ones(n), lam0)
    A = np.hstack([-grasp.G.T, compliance.J])
    K = A.T @ M @ A
    K[6:, 6:] += compliance.Kq
    P = M @ A @ np.linalg.pinv(K, rcond=1e-12)  # (3n, 6 + nv)
    L_w = P[:, :6]
    L_u = P[:, 6:] @ compliance.B
    l0 = c + P[:, 6:] @ compliance.tau_gravity - P @ (A.T @ c)
    return L_u, L_w, l0


# SAP's creep: the quasistatic model with dampers, integrated in time ---------------------


@array_equality
@dataclass(frozen=True)
class ComplianceHistory:
    """What :func:`predict_contact_history` predicts at each time (N times).

    Attributes:
        times: (N,) [s]; x: (N, 3n) contact forces [N]; delta_u: (N, 6); delta_q: (N, nv);
        slip_velocity: (N, n) tangential relative speed at each contact [m/s];
        sliding, released: (N, n) contact states.
        settled: (N,) the step's contact law settled (always, for "sap"; "active_set": its
            release/sliding tests stopped changing within ``max_iterations``; where not, contacts
            cycled between states and the step's forces may pull or break equilibrium).
    """

    times: np.ndarray
    x: np.ndarray
    delta_u: np.ndarray
    delta_q: np.ndarray
    slip_velocity: np.ndarray
    sliding: np.ndarray
    released: np.ndarray
    settled: np.ndarray | None = None


def predict_contact_history(grasp: GraspModel, times, actuation, w_ext, compliance: GraspCompliance, *,
                            preload=None, mu=None, max_iterations: int = 20, dynamics: bool = False,
                            contact_law: str = "active_set") -> ComplianceHistory:
    """The quasistatic model with the contact dampers, integrated over time (implicit Euler).

    Per contact ``λ = λ0 + Kc δ + Cc δ̇`` (``Cc = blkdiag(c_t, c_t, c_n)``): with SAP's
    parameters (:meth:`GraspCompliance.from_plant`, ``tangential_ratio=0``) the tangential
    element is SAP's regularized stiction, a pure damper, so a loaded contact creeps; the
    normal is SAP's Kelvin–Voigt element. Equilibrium as in :func:`predict_contact_forces`
    at every time; each step solves
    ``(Aᵀ (Kc + Cc/h) A + Kq̃) y_k = f_k − Aᵀ λ0 + Aᵀ (Cc/h) A y_{k−1}``,
    then the same release/sliding tests on that step's force (a sliding contact's
    tangential force is ``μ λ_n`` along its trial direction). Inertia is neglected unless
    ``dynamics``: then the object's and the hand's inertia and the hand's joint damping
    (``compliance.inertia``, ``compliance.joint_damping``, from :meth:`GraspCompliance.from_plant`)
    enter each step by implicit Euler, ``K̃ += M/h² + blkdiag(0, D/h)`` and the right-hand side
    ``+= M (y_{k−1}/h² + v_{k−1}/h) + blkdiag(0, D/h) y_{k−1}`` (``v`` the previous step's rate; at
    rest at ``times[0]``), so a finger whose contacts all release accelerates instead of leaving
    the quasistatic system singular.

    Args:
        grasp: the grasp at the linearization configuration (G and mu used).
        times: (N,) increasing times [s]; the state starts at rest (``y = 0``) at ``times[0]``.
        actuation: (N, nu) or (nu,) actuation at each time [N·m].
        w_ext: (N, 6) or (6,) external wrench at each time.
        compliance: a :class:`GraspCompliance` (damping from ``c_normal``, ``c_tangential``).
        preload: (3n,) ``λ0`` [N] (default 0). mu: true friction (default ``grasp.mu``).
        max_iterations: active-set solves per step.
        dynamics: include inertia and joint damping (see above; needs a compliance with
            ``inertia`` and ``joint_damping``, e.g. from :meth:`GraspCompliance.from_plant`).
        contact_law: "active_set" (the release/sliding tests above, radial return: the
            normal stays elastic) or "sap": each step minimizes the convex energy whose
            stationarity is the equilibrium with every contact force the projection of its
            trial force onto its friction cone in the metric of the element's stiffness (SAP's
            own contact law, ``R = (K + C/h)⁻¹``; Newton with a line search), so release and
            sliding follow from one convex problem and cannot cycle.

    Returns:
        :class:`ComplianceHistory`.
    """
    _check_models(grasp, compliance)
    t = float_array("times", times).reshape(-1)
    if t.size < 2 or not np.all(np.diff(t) > 0):
        raise GraspInputError("times must hold at least 2 strictly increasing values [s]")
    nu = compliance.B.shape[1]
    U, W = float_array("actuation", actuation), float_array("w_ext", w_ext)
    try:
        U = np.broadcast_to(U, (t.size, nu)) if U.ndim <= 1 else U
        W = np.broadcast_to(W, (t.size, 6)) if W.ndim <= 1 else W
    except ValueError:
        raise GraspInputError(f"actuation must be (N, {nu}) or ({nu},) and w_ext (N, 6) or (6,) with N = {t.size}; "
                              f"got {U.shape} and {W.shape}") from None
    if U.shape != (t.size, nu) or W.shape != (t.size, 6):
        raise GraspInputError(f"actuation must be (N, {nu}) and w_ext (N, 6) with N = {t.size}; got "
                              f"{U.shape} and {W.shape}")
    _, _, lam0 = _check_inputs(grasp, U[0], W[0], compliance, preload)
    _check_iterations(max_iterations)
    for name, a in (("actuation", U), ("w_ext", W)):  # every row, not only the first
        bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
        if bad.size:
            raise GraspInputError(f"{name} has non-finite entries at row(s) {bad[:5].tolist()}")
    n = grasp.num_contacts
    mu = grasp.mu if mu is None else nonnegative_vector("mu", mu, n, allow_zero=False)
    A = np.hstack([-grasp.G.T, compliance.J])
    kt, kn, ct, cn = compliance.k_tangential, compliance.k_normal, compliance.c_tangential, compliance.c_normal
    nv = compliance.num_velocities
    check_choice("contact_law", contact_law, ("active_set", "sap"))
    if dynamics and (compliance.inertia is None or compliance.joint_damping is None):
        raise GraspInputError("dynamics=True needs a compliance with inertia and joint_damping (from_plant)")
    y = np.zeros(6 + nv)
    rate = np.zeros(6 + nv)  # previous step's dy/dt (dynamics)
    out_x = np.zeros((t.size, 3 * n))
    out_y = np.zeros((t.size, 6 + nv))
    slip = np.zeros((t.size, n))
    sliding = np.zeros((t.size, n), dtype=bool)
    released = np.zeros((t.size, n), dtype=bool)
    state = np.zeros(n, dtype=int)
    t_hat = np.zeros((n, 2))
    settled = np.ones(t.size, dtype=bool)
    out_x[0] = lam0
    for k in range(1, t.size):
        h = t[k] - t[k - 1]
        f = np.concatenate([W[k], compliance.B @ U[k] + compliance.tau_gravity])
        delta_prev = A @ y
        k_stick_t = kt + ct / h  # the damper's implicit-Euler stiffness
        k_stick_n = kn + cn / h
        if dynamics:
            K_extra = compliance.inertia / h**2
            K_extra[6:, 6:] += compliance.joint_damping / h
            inertial_rhs = compliance.inertia @ (y / h**2 + rate / h)
            inertial_rhs[6:] += compliance.joint_damping @ y[6:] / h
        if contact_law == "sap":
            K_tilde = np.zeros((6 + nv, 6 + nv))
            K_tilde[6:, 6:] = compliance.Kq
            rhs = f
            if dynamics:
                K_tilde = K_tilde + K_extra
                rhs = f + inertial_rhs
            lam0_eff = lam0 - np.column_stack([ct / h, ct / h, cn / h]).reshape(-1) * delta_prev
            m_diag = np.column_stack([k_stick_t, k_stick_t, k_stick_n]).reshape(-1)
            m_diag = np.maximum(m_diag, 1e-12 * np.repeat(k_stick_n, 3))  # no zero-stiffness axis in the metric
            y_new, lam, state, _ = _convex_step(A, lam0_eff, m_diag, mu, K_tilde, rhs, y)
            delta = A @ y_new
        if contact_law == "active_set":
            settled[k] = False
        for _ in range(max(1, int(max_iterations)) if contact_law == "active_set" else 0):
            # λ = λ0 + K δ + C (δ − δ_prev)/h = c' + M δ with c' = λ0 − (C/h) δ_prev (stick).
            lam0_eff = lam0 - np.column_stack([ct / h, ct / h, cn / h]).reshape(-1) * delta_prev
            c, M = _contact_law(state, t_hat, k_stick_t, k_stick_n, mu, lam0_eff)
            if dynamics:
                y_new = _solve(A, M, c, compliance.Kq, f + inertial_rhs, K_extra)
            else:
                y_new = _solve(A, M, c, compliance.Kq, f)
            delta = A @ y_new
            lam = c + M @ delta
            trial = lam0_eff + np.diag(np.column_stack([k_stick_t, k_stick_t, k_stick_n]).reshape(-1)) @ delta
            new_state = state.copy()
            new_t = t_hat.copy()
            tol = 1e-9 * max(1e-3, float(np.max(np.abs(trial))))
            for i in range(n):
                tn, tt = trial[3 * i + 2], trial[3 * i: 3 * i + 2]
                ft = np.linalg.norm(tt)
                if tn <= tol:
                    new_state[i] = 2
                elif ft > mu[i] * tn + tol:
                    new_state[i] = 1
                    new_t[i] = tt / ft
                else:
                    new_state[i] = 0
            if np.array_equal(new_state, state) and np.allclose(new_t, t_hat, atol=1e-9):
                settled[k] = True
                break
            state, t_hat = new_state, new_t
        rate = (y_new - y) / h
        y = y_new
        out_x[k] = lam
        out_y[k] = y
        dv = (delta - delta_prev).reshape(n, 3)[:, :2] / h
        slip[k] = np.linalg.norm(dv, axis=1)
        sliding[k] = state == 1
        released[k] = state == 2
    if not settled.all():  # (its forces there may pull or break equilibrium)
        warnings.warn(f"predict_contact_history: the active-set law did not settle at {int((~settled).sum())} of "
                      f"{t.size} steps (history.settled); contact_law='sap' cannot cycle", stacklevel=2)
    return ComplianceHistory(times=t, x=out_x, delta_u=out_y[:, :6], delta_q=out_y[:, 6:], slip_velocity=slip,
                             sliding=sliding, released=released, settled=settled)

