"""The paper's Section VI example, built analytically (no plant).

A 4-finger hand, 2 links and 2 revolute joints per finger, grasps a sphere of
radius R with 9 contacts: the palm first, then (finger 1 link 1, finger 1 link
2, finger 2 link 1, ...). The paper gives contact coordinates but no finger
design; the one used here (and in ``models/paper_hand``) is:

* finger i lies in the vertical plane at azimuth ``v_i = 0, 90, 180, 270`` deg;
  both joint axes are ``a_i = e_r(v_i) × e_z`` (perpendicular to that plane), so
  a positive joint angle curls the finger towards the object;
* the palm is the plane ``z = -R`` below the sphere centre (the object origin);
* link 1 lies on the tangent line at elevation ``u = -45`` deg, link 2 on the
  tangent at ``u = +45`` deg; joint 1 is where link 1 meets the palm plane
  (radial ``(√2 - 1) R``, ``z = -R``), joint 2 where the tangents meet
  (radial ``√2 R``, ``z = 0``).

Contact ``(u, v)`` sits at ``p = R (cos u cos v, cos u sin v, sin u)``; its frame
is ``t1 = e_u``, ``t2 = e_v``, ``n = -p/R`` (into the object). The paper prints
``G_i`` in ``[force; torque]`` order with the outward normal and ``t2 = -e_v``;
the matrices here follow drake_grasp's conventions instead (see
:mod:`drake_grasp.grasp`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel, contact_grasp_block, float_array, number_or_nan, real_number, weight_wrench

__all__ = ["PaperHandGeometry", "paper_example", "paper_geometry", "gravity_wrench"]

STANDARD_GRAVITY = 9.81  # [m/s²], the value MultibodyPlant uses by default


@array_equality
@dataclass(frozen=True)
class PaperHandGeometry:
    """World-frame geometry of the paper's example (object origin at W's origin).

    Attributes:
        radius: sphere radius R [m].
        contact_names: the 9 names, palm first.
        contact_uv: (9, 2) the paper's local coordinates (u, v) [rad].
        p_WC: (9, 3) contact points [m].
        R_WC: (9, 3, 3) contact frames, columns (t1, t2, n) in W.
        p_WJ: (4, 2, 3) joint positions (finger, joint) [m].
        axis_W: (4, 3) joint axis of each finger (both joints share it).
    """

    radius: float
    contact_names: tuple
    contact_uv: np.ndarray
    p_WC: np.ndarray
    R_WC: np.ndarray
    p_WJ: np.ndarray
    axis_W: np.ndarray


def _sphere_frame(u: float, v: float) -> np.ndarray:
    e_u = np.array([-np.sin(u) * np.cos(v), -np.sin(u) * np.sin(v), np.cos(u)])
    e_v = np.array([-np.sin(v), np.cos(v), 0.0])
    n_out = np.array([np.cos(u) * np.cos(v), np.cos(u) * np.sin(v), np.sin(u)])
    return np.column_stack([e_u, e_v, -n_out])


def paper_geometry(radius: float = 0.05, *, num_fingers: int = 4) -> PaperHandGeometry:
    """The contact points, contact frames and joint placement of the example.

    ``num_fingers`` generalizes the paper's 4 fingers to k (finger i in the vertical plane at
    azimuth ``2 pi i / k``; the scaling benchmark uses it); 4 is the paper's hand.
    """
    radius = real_number("radius", radius, " [m]")
    if not (np.isfinite(radius) and radius > 0):
        raise GraspInputError(f"radius must be finite and > 0 [m]; got {radius!r}")
    if isinstance(num_fingers, (bool, str)) or not isinstance(num_fingers, numbers.Real) \
            or not float(num_fingers).is_integer() or num_fingers < 1:
        raise GraspInputError(f"num_fingers must be a positive integer; got {num_fingers!r}")
    R, k = float(radius), int(num_fingers)
    azimuths = 2 * np.pi * np.arange(k) / k
    uv = [(-np.pi / 2, 0.0)]
    names = ["palm"]
    for i, v in enumerate(azimuths):
        for j, u in enumerate((-np.pi / 4, np.pi / 4)):
            uv.append((u, v))
            names.append(f"finger{i + 1}_link{j + 1}")
    uv = np.array(uv)
    R_WC = np.array([_sphere_frame(u, v) for u, v in uv])
    p_WC = -R * R_WC[:, :, 2]
    p_WJ = np.zeros((k, 2, 3))
    axis = np.zeros((k, 3))
    e_z = np.array([0.0, 0.0, 1.0])
    for i, v in enumerate(azimuths):
        e_r = np.array([np.cos(v), np.sin(v), 0.0])
        p_WJ[i, 0] = (np.sqrt(2) - 1) * R * e_r - R * e_z
        p_WJ[i, 1] = np.sqrt(2) * R * e_r
        axis[i] = np.cross(e_r, e_z)
    return PaperHandGeometry(R, tuple(names), uv, p_WC, R_WC, p_WJ, axis)


def gravity_wrench(mass: float, p_BoBcm_W=(0.0, 0.0, 0.0), g: float = STANDARD_GRAVITY) -> np.ndarray:
    """The weight of a body as ``[torque; force]`` about its origin Bo, in W (gravity along -z).

    Args:
        mass: [kg], finite and >= 0. p_BoBcm_W: (3,) centre of mass from Bo, in W [m].
        g: gravitational acceleration [m/s²], finite and >= 0.
    """
    for name, value in (("mass", mass), ("g", g)):
        v = number_or_nan(value)  # (not True, not "2")
        if not (np.isfinite(v) and v >= 0):
            raise GraspInputError(f"{name} must be a finite number >= 0; got {value!r}")
    p = float_array("p_BoBcm_W", p_BoBcm_W)  # (its own name: weight_wrench's message named p_BoBcm_B)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise GraspInputError(f"p_BoBcm_W must be a finite (3,) point [m]; got {p.tolist()}")
    return weight_wrench(np.eye(3), p, np.array([0.0, 0.0, -float(mass) * float(g)]))


def paper_example(
    mu=1.0,
    *,
    radius: float = 0.05,
    mass: float = 0.5,
    tau_limit: float = 2.0,
    tau_min=None,
    tau_max=None,
    num_fingers: int = 4,
):
    """The :class:`GraspModel` of the paper's Section VI and its gravity wrench.

    Args:
        mu: friction coefficient (the paper states none; ~0.54 is the threshold
            below which the example is no longer active force closure).
        radius: sphere radius R [m].
        mass: sphere mass [kg]; gravity is -z, 9.81 m/s².
        tau_limit: symmetric joint-torque limit [N·m] used when ``tau_min`` /
            ``tau_max`` are not given.
        num_fingers: k fingers at azimuths ``2 pi i / k`` (4: the paper's hand; n = 1 + 2k
            contacts, q = 2k joints).

    Returns:
        ``(grasp, w_ext)``: the 9-contact GraspModel (G 6×27, H 8×27, actuators
        ordered finger1_joint1, finger1_joint2, finger2_joint1, ...) and the
        weight ``[0, 0, 0, 0, 0, -m g]``.
    """
    geo = paper_geometry(radius, num_fingers=num_fingers)
    k = geo.axis_W.shape[0]
    G = np.hstack([contact_grasp_block(p, R) for p, R in zip(geo.p_WC, geo.R_WC, strict=True)])
    H = np.zeros((2 * k, G.shape[1]))
    for i in range(k):
        for j in range(2):  # joint j of finger i
            row = 2 * i + j
            for link in range(j, 2):  # links at or beyond the joint move with it
                c = 1 + 2 * i + link
                J_W = np.cross(geo.axis_W[i], geo.p_WC[c] - geo.p_WJ[i, j])
                H[row, 3 * c : 3 * c + 3] = geo.R_WC[c].T @ J_W
    q = H.shape[0]
    if tau_min is None or tau_max is None:
        tau_limit = real_number("tau_limit", tau_limit, " [N·m]")
        if not (math.isfinite(tau_limit) and tau_limit > 0):
            raise GraspInputError(f"tau_limit must be finite and > 0 [N·m]; got {tau_limit!r}")
    grasp = GraspModel(
        G,
        H,
        mu,
        tau_min=np.full(q, -tau_limit) if tau_min is None else tau_min,
        tau_max=np.full(q, tau_limit) if tau_max is None else tau_max,
        contact_names=geo.contact_names,
    )
    return grasp, gravity_wrench(mass)
