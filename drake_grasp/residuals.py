"""A solver's answer checked, not assumed: the residuals of equilibrium, cones, normal bound and torque limits.

Used by :func:`~drake_grasp.analysis.optimize_forces` and the batch evaluation: SCS's "solved
inaccurate" or Clarabel's "AlmostSolved" counts as solved only when these pass. Conventions as
everywhere in drake_grasp: ``x`` (3n,) contact forces ``(t1, t2, n)`` [N], ``G x + w = 0``,
``tau = H x`` [N·m].
"""

from __future__ import annotations

import math

import numpy as np

from drake_grasp.grasp import GraspModel

__all__ = ["RESIDUAL_TOLERANCE", "check_residuals"]

# Relative residual tolerance of a solver's answer (equilibrium, cones), times the force scale.
RESIDUAL_TOLERANCE = 1e-5


def check_residuals(grasp: GraspModel, w, x, mu_design,
                    min_normal_force: float = 0.0) -> tuple[str | None, float, float]:
    """A solver's answer checked, not assumed (e.g. SCS "solved inaccurate" or Clarabel "AlmostSolved"
    is reported as solved): equilibrium ``G x + w = 0`` and the normal bound relative to the force
    scale ``max(1 N, ||w||, sum of normal forces)``, the design cones ``mu_design n >= |f_t|``
    relative to the friction scale ``max(1 N, ||w||, sum of mu_design n)``, the torque limits
    relative to theirs (``max(1 N·m, the largest finite limit)``), each times
    :data:`RESIDUAL_TOLERANCE`.

    Returns ``(problem, equilibrium residual [N], smallest cone margin [N])``: ``problem`` is None
    when every residual is within its tolerance, else what is beyond it (for the status).
    """
    xt = x.reshape(-1, 3)
    cone_margin = float(np.min(mu_design * xt[:, 2] - np.linalg.norm(xt[:, :2], axis=1)))
    residual = float(np.max(np.abs(grasp.G @ x + w)))
    load = max(1.0, float(np.linalg.norm(w)))
    tol = RESIDUAL_TOLERANCE * max(load, float(np.abs(xt[:, 2]).sum()))
    # The cones against the friction the contacts can carry (sum of mu n), not the normal forces: at
    # mu = 1e-6 a 0.25 N tangential excess is small beside 1e5 N of squeeze but 2.5x what friction holds.
    cone_tol = RESIDUAL_TOLERANCE * max(load, float(np.abs(mu_design * xt[:, 2]).sum()))
    normal_margin = float(np.min(xt[:, 2])) - min_normal_force
    over, tau_tol = 0.0, math.inf
    if grasp.has_torque_limits and grasp.num_actuators:
        tau = grasp.H @ x
        over = float(max(np.max(tau - grasp.tau_max), np.max(grasp.tau_min - tau)))
        limits = np.abs(np.concatenate([grasp.tau_min, grasp.tau_max]))
        tau_tol = RESIDUAL_TOLERANCE * max(1.0, float(np.max(limits[np.isfinite(limits)], initial=1.0)))
    if residual > tol or cone_margin < -cone_tol or normal_margin < -tol or over > tau_tol:
        return (f"residuals beyond tolerance {tol:.3g} N (cones {cone_tol:.3g} N, torques {tau_tol:.3g} N·m): "
                f"equilibrium {residual:.3g} N, cone {cone_margin:.3g} N, normal bound {normal_margin:.3g} N, "
                f"torque limits {over:.3g} N·m"), residual, cone_margin
    return None, residual, cone_margin
