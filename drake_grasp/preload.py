"""Preload: the passive internal force a grasp ends with after closing, and closing torques for a chosen one.

Built on :mod:`drake_grasp.compliance` (conventions there: ``x_i = (t1, t2, n)`` hand on object
in C_i, ``n`` into the object; wrenches ``[torque; force]`` about the object origin in W).

What sets the preload (the U_PI part of the contact force, which no torque changes
instantaneously):

* a purely ELASTIC grasp (springs only, all contacts sticking) is path independent: the
  force is the static prediction for the final actuation, whatever the closing did. With
  torque control and isotropic contacts its U_PI part is zero; anisotropy and joint servos
  (``Kq``) give a U_PI part that is a linear function of the final actuation
  (:func:`closing_actuation_for_preload` finds it; ``rank`` says how many preload directions
  the actuators reach);
* a grasp with dampers (SAP's regularized stiction, a viscoelastic pad) remembers: the
  closing phase's actuation and duration set the preload left when the hand switches to its
  holding actuation. The forces after a constant closing actuation held for ``duration`` are
  affine in it while no contact slides or releases, which :func:`closing_actuation_for_preload`
  uses (finite differences over ``nu + 1`` runs of :func:`~drake_grasp.prediction.predict_contact_history`);
* sliding and releasing during the closing: the maps are then only piecewise affine (with
  dampers the onset itself slides: the normal forces start at zero while the tangential
  dampers are stiff), so :func:`closing_actuation_for_preload` iterates (Gauss–Newton) and its
  check run reports the error and the contacts that slid or released.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.compliance import GraspCompliance
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel
from drake_grasp.prediction import ComplianceHistory, predict_contact_history
from drake_grasp.subspaces import decompose

__all__ = ["PreloadDesign", "PreloadReport", "closing_actuation_for_preload", "closing_preload", "penetration_preload"]


@array_equality
@dataclass(frozen=True)
class PreloadReport:
    """The state after a closing (and optional hold) phase.

    Attributes:
        x: (3n,) contact forces at the end [N]; x_PI: (3n,) their U_PI part (the preload);
        preload_norm: ``‖x_PI‖`` [N]; history: the :class:`~drake_grasp.prediction.ComplianceHistory`;
        sliding, released: (n,) contacts that slid / released at any time of the run.
    """

    x: np.ndarray
    x_PI: np.ndarray
    preload_norm: float
    history: ComplianceHistory
    sliding: np.ndarray
    released: np.ndarray


@array_equality
@dataclass(frozen=True)
class PreloadDesign:
    """Closing actuation for a chosen preload.

    Attributes:
        actuation: (nu,) the closing actuation [N·m] (minimum change from ``base_actuation``).
        achieved: the :class:`PreloadReport` of a check run with it (active set on).
        target_PI: (3n,) the target projected onto U_PI [N]; error: ``‖achieved.x_PI − target_PI‖`` [N].
        rank: how many independent U_PI directions the closing actuation reaches.
    """

    actuation: np.ndarray
    achieved: PreloadReport
    target_PI: np.ndarray
    error: float
    rank: int


def _times(duration: float, time_step: float, hold_time: float) -> np.ndarray:
    for name, v, allow_zero in (("duration", duration, False), ("time_step", time_step, False),
                                ("hold_time", hold_time, True)):
        if not np.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
            raise GraspInputError(f"{name} must be finite and {'>=' if allow_zero else '>'} 0 [s]; got {v!r}")
    total = duration + hold_time
    steps = max(2, int(np.ceil(total / time_step)) + 1)
    return np.linspace(0.0, total, steps)


def closing_preload(grasp: GraspModel, compliance: GraspCompliance, closing_actuation, w_ext, *, duration: float,
                    time_step: float = 1e-3, hold_actuation=None, hold_time: float = 0.0,
                    preload=None, contact_law: str = "sap") -> PreloadReport:
    """The contact forces and their passive internal part after closing with a constant actuation.

    Args:
        grasp, compliance: the grasp and its compliance (dampers as in the compliance).
        closing_actuation: (nu,) actuation during the closing phase [N·m].
        w_ext: (6,) external wrench on the object (weight included) during the whole run.
        duration: closing time [s]; time_step: the integration step [s].
        hold_actuation: (nu,) actuation after the closing (default: the closing one);
            hold_time: how long it is held [s].
        preload: (3n,) forces at the start [N] (default 0: contacts at tangency).
        contact_law: of :func:`~drake_grasp.prediction.predict_contact_history`: "sap" (SAP's convex
            law, the default since it cannot cycle) or "active_set" (the default before 2026-12-15).
    """
    times = _times(float(duration), float(time_step), float(hold_time))
    nu = compliance.B.shape[1]
    u_close = np.asarray(closing_actuation, dtype=float).reshape(-1)
    u_hold = u_close if hold_actuation is None else np.asarray(hold_actuation, dtype=float).reshape(-1)
    if u_close.shape != (nu,) or u_hold.shape != (nu,):
        raise GraspInputError(f"closing_actuation and hold_actuation must have shape ({nu},); got "
                              f"{u_close.shape} and {u_hold.shape}")
    U = np.where((times <= duration + 1e-12)[:, None], u_close, u_hold)
    hist = predict_contact_history(grasp, times, U, w_ext, compliance, preload=preload, contact_law=contact_law)
    x = hist.x[-1]
    x_pi = decompose(grasp).split(x)["PI"]
    return PreloadReport(x=x, x_PI=x_pi, preload_norm=float(np.linalg.norm(x_pi)), history=hist,
                         sliding=hist.sliding.any(axis=0), released=hist.released.any(axis=0))


def closing_actuation_for_preload(grasp: GraspModel, compliance: GraspCompliance, target, w_ext, *,
                                  duration: float, time_step: float = 1e-3, base_actuation=None,
                                  rcond: float = 1e-6, iterations: int = 4, tol: float = 1e-9) -> PreloadDesign:
    """The closing actuation (held for ``duration``) whose final passive internal force is ``target``.

    Gauss–Newton on ``x_PI(u)``: each iteration linearizes it by finite differences
    (``nu + 1`` history runs; exact while no contact changes state, where the map is affine) and
    takes the least-squares fit with minimum ``‖u − base_actuation‖``; at most ``iterations``
    of them, then a check run with the full model.

    Args:
        target: (3n,) desired preload [N]; only its U_PI part counts.
        base_actuation: (nu,) the actuation to stay close to (default 0).
        rcond: relative cut-off for the map's singular values (``rank`` counts those above).
        iterations: Gauss–Newton iterations; tol: stop when the actuation changes less [N·m].
    """
    nu = compliance.B.shape[1]
    sub = decompose(grasp)
    target = grasp.check_force(target, "target")
    V = sub.V_PI
    u0 = np.zeros(nu) if base_actuation is None else np.asarray(base_actuation, dtype=float).reshape(-1)
    if u0.shape != (nu,):
        raise GraspInputError(f"base_actuation must have shape ({nu},); got {u0.shape}")
    target_p = V.T @ target
    u = u0.copy()
    rank = 0
    for _ in range(max(1, int(iterations))):
        # Linearize x_PI(u) about u by finite differences (small steps keep the contact states).
        base = closing_preload(grasp, compliance, u, w_ext, duration=duration, time_step=time_step)
        p0 = V.T @ base.x
        step = 1e-4 * max(1.0, float(np.max(np.abs(u))))
        M = np.zeros((V.shape[1], nu))
        for j in range(nu):
            du = np.zeros(nu)
            du[j] = step
            r = closing_preload(grasp, compliance, u + du, w_ext, duration=duration, time_step=time_step)
            M[:, j] = (V.T @ r.x - p0) / step
        s = np.linalg.svd(M, compute_uv=False)
        rank = int(np.sum(s > rcond * max(1.0, float(s[0])))) if s.size else 0
        if rank == 0:
            break
        # Minimum change from the base actuation among the least-squares fits of the target.
        du = np.linalg.lstsq(M, target_p - p0 - M @ (u0 - u), rcond=rcond)[0]
        u_new = u0 + du
        if np.allclose(u_new, u, rtol=0.0, atol=tol):
            u = u_new
            break
        u = u_new
    check = closing_preload(grasp, compliance, u, w_ext, duration=duration, time_step=time_step)
    target_pi = V @ (V.T @ target)
    return PreloadDesign(actuation=u, achieved=check, target_PI=target_pi,
                         error=float(np.linalg.norm(check.x_PI - target_pi)), rank=rank)


def penetration_preload(grasp: GraspModel, compliance: GraspCompliance) -> np.ndarray:
    """The contact forces a kinematically closed grasp starts with: ``λ0_i = k_n,i · max(0, −d_i) n``.

    A kinematic closing (e.g. :func:`drake_grasp.closing.close_hand`) leaves the hand
    penetrating the object by ``−d_i`` at contact i (``Contact.distance``, negative when
    penetrating); when the hand then holds that posture, each penetration is a compressed
    contact spring. Pass the result as ``preload=`` to
    :func:`~drake_grasp.prediction.predict_contact_forces` (with the holding actuation and the
    joint stiffness of the hold, e.g. the PD gains) to get the forces the grasp settles to; their
    U_PI part is the preload the closing left.

    Returns:
        (3n,) forces in the contact frames [N] (normal components only).

    Raises:
        GraspInputError: ``grasp.contacts`` missing or without ``distance``.
    """
    contacts = grasp.contacts
    if contacts is None or any(not hasattr(c, "distance") for c in contacts):
        raise GraspInputError("grasp.contacts must hold Contact objects with a distance (from grasp_from_plant)")
    depth = np.maximum(0.0, -np.array([float(c.distance) for c in contacts]))
    lam0 = np.zeros(grasp.num_forces)
    lam0[2::3] = compliance.k_normal * depth
    return lam0
