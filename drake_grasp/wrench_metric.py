"""The scaled wrench metric, its direction sets and the input checks shared by the quality measures.

A wrench ``[torque; force]`` [N·m; N] mixes units, so a ball in wrench space (the
Ferrari–Canny ε) or a "unit" direction needs a length. The quality measures
(:mod:`drake_grasp.quality`, :mod:`drake_grasp.resistance`) use wrenches scaled as
``[torque / L; force]`` [N] with the characteristic length ``L`` (``torque_scale``, [m]); by
default ``L`` is the largest contact distance from the object origin, read off G as
``max_i ||G_i^τ||_2 / ||G_i^f||_2`` (for a contact block ``[p× R; R]`` this is ``|p|``).
Directions (:func:`axis_directions`, :func:`sphere_directions`) are unit vectors of that
scaled space.
"""

from __future__ import annotations

import numpy as np

from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel, real_array, real_number

__all__ = [
    "AXIS_LABELS",
    "axis_directions",
    "check_direction",
    "check_grasp",
    "check_positive",
    "default_torque_scale",
    "direction_set",
    "scale_weights",
    "sphere_directions",
]

AXIS_LABELS = ("+tx", "-tx", "+ty", "-ty", "+tz", "-tz", "+fx", "-fx", "+fy", "-fy", "+fz", "-fz")


def check_grasp(grasp) -> GraspModel:
    """``grasp`` if it is a :class:`~drake_grasp.grasp.GraspModel`; GraspInputError otherwise."""
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    return grasp


def check_positive(name: str, value, allow_inf: bool = False) -> float:
    """``value`` as a float > 0 (finite unless ``allow_inf``); GraspInputError naming ``name`` otherwise."""
    value = real_number(name, value)
    if np.isnan(value) or value <= 0 or (np.isinf(value) and not allow_inf):
        raise GraspInputError(f"{name} must be {'> 0' if allow_inf else 'finite and > 0'}; got {value!r}")
    return value


def default_torque_scale(grasp: GraspModel) -> float:
    """The default characteristic length L [m]: the largest contact distance from the object origin.

    Read off G as ``max_i ||G_i^τ||_2 / ||G_i^f||_2`` over contacts whose force block is
    nonzero (for a physical block ``[p× R_WC; R_WC]`` the ratio is exactly ``|p|``, the
    spectral norm of a skew matrix being the norm of its vector). 1.0 when that is 0 or
    undefined (every contact at the origin, or a synthetic G with zero force rows).
    """
    G = check_grasp(grasp).G
    blocks = G.reshape(6, -1, 3).transpose(1, 0, 2)  # (n, 6, 3): contact i's columns
    f = np.linalg.norm(blocks[:, 3:], 2, axis=(1, 2))  # one batched SVD for all contacts
    tau = np.linalg.norm(blocks[:, :3], 2, axis=(1, 2))
    keep = f > 1e-12
    best = float(np.max(tau[keep] / f[keep])) if keep.any() else 0.0
    return float(best) if best > 1e-12 else 1.0


def scale_weights(L: float) -> np.ndarray:
    """(6,) the weights ``[1/L, 1/L, 1/L, 1, 1, 1]`` that scale a wrench to ``[torque / L; force]`` (L [m])."""
    return np.concatenate([np.full(3, 1.0 / L), np.ones(3)])


def check_direction(direction, name: str = "direction") -> np.ndarray:
    """(6,) float wrench direction ``[torque; force]``, finite and nonzero; GraspInputError naming ``name``."""
    real_array(name, direction)
    try:
        d = np.asarray(direction, dtype=float)
    except (TypeError, ValueError) as exc:
        raise GraspInputError(f"{name} must be a numeric 6-vector [torque; force]; got {direction!r}") from exc
    if d.shape != (6,):
        raise GraspInputError(f"{name} must have shape (6,) ([torque; force]); got shape {d.shape}")
    if not np.all(np.isfinite(d)):
        raise GraspInputError(f"{name} has non-finite entries (NaN or inf): {d.tolist()}")
    if np.linalg.norm(d) == 0:  # (1e-200 is not zero: its norm underflows)
        raise GraspInputError(f"{name} must be nonzero; got {d.tolist()}" if not np.any(d) else
                              f"{name} is too small to use (its norm underflows to 0): scale it up; got {d.tolist()}")
    return d


def axis_directions() -> np.ndarray:
    """(12, 6) the axis directions both ways, in :data:`AXIS_LABELS` order (+tx, -tx, ..., -fz)."""
    E = np.eye(6)
    return np.vstack([s * E[j] for j in range(6) for s in (1.0, -1.0)])


MAX_SAMPLES = 100_000  # sphere_directions' bound: one program solve each


def sphere_directions(num_samples: int = 64) -> np.ndarray:
    """(num_samples, 6) a deterministic, nearly uniform sample of the unit sphere S^5.

    Points 1..num_samples of the unscrambled 6-D Halton sequence (bases 2, 3, 5, 7, 11, 13;
    point 0 is the origin and is skipped) mapped by the inverse normal CDF and normalized: a
    normalized Gaussian vector is uniform on the sphere, and the quasi-random sequence makes
    the sample deterministic and evenly spread. Directions live in the scaled wrench space
    ``[torque / L; force]`` when :func:`active_epsilon` uses them.
    """
    if isinstance(num_samples, bool) or not isinstance(num_samples, (int, np.integer)) or not \
            1 <= num_samples <= MAX_SAMPLES:  # (1e9 grew to 24 GB before failing)
        raise GraspInputError(f"num_samples must be an integer in [1, {MAX_SAMPLES}]; got {num_samples!r}")
    from scipy.stats import norm, qmc

    u = qmc.Halton(d=6, scramble=False).random(int(num_samples) + 1)[1:]
    g = norm.ppf(u)
    return g / np.linalg.norm(g, axis=1, keepdims=True)


def direction_set(directions, num_samples: int):
    """``(U (k, 6), labels, kind)`` for ``"axes"``, ``"sphere"`` or a (k, 6) array of directions [torque; force].

    kind is "axes", "sphere" or "array"; array rows are returned as given (validated: finite, nonzero).
    """
    if isinstance(directions, str):
        if directions == "axes":
            return axis_directions(), AXIS_LABELS, "axes"
        if directions == "sphere":
            U = sphere_directions(num_samples)
            return U, tuple(f"s{k}" for k in range(U.shape[0])), "sphere"
        raise GraspInputError(f"directions must be 'axes', 'sphere' or a (k, 6) array; got {directions!r}")
    real_array("directions", directions)  # (complex rows lost their imaginary part with a warning only)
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
