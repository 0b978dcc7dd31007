"""Analytic k-finger hands on a sphere for the scaling benchmark (case e).

Extends the construction of :func:`drake_grasp.example.paper_example` from 4
fingers to k: finger i lies in the vertical plane at azimuth ``2 pi i / k``,
both joint axes ``e_r × e_z``, link 1 on the tangent at elevation -45 deg
(joint 1 where it meets the palm plane z = -R), link 2 on the tangent at +45
deg (joint 2 where the tangents meet). One contact per link plus the palm:
n = 1 + 2k contacts, q = 2k joints, same conventions as drake_grasp (x_i =
(t1, t2, n) on the object, n inward; wrenches [torque; force] in W about the
sphere centre). k = 4 reproduces ``paper_example()`` exactly.
"""

from __future__ import annotations

import numpy as np

from drake_grasp.example import _sphere_frame, gravity_wrench
from drake_grasp.grasp import GraspModel, contact_grasp_block


def ring_hand(k: int, *, mu: float = 1.0, radius: float = 0.05, mass: float = 0.5, tau_limit: float = 2.0):
    """Returns ``(grasp, w_ext)`` for a k-finger, 2-links-per-finger hand holding a sphere.

    Args:
        k: number of fingers (>= 3 for a grasp that closes).
        mu: friction coefficient; radius [m]; mass [kg]; tau_limit: symmetric limit [N·m].
    """
    if int(k) != k or k < 1:
        raise ValueError(f"k must be a positive integer; got {k!r}")
    k = int(k)
    R = float(radius)
    azimuths = 2 * np.pi * np.arange(k) / k
    uv = [(-np.pi / 2, 0.0)] + [(u, v) for v in azimuths for u in (-np.pi / 4, np.pi / 4)]
    names = ["palm"] + [f"finger{i + 1}_link{j + 1}" for i in range(k) for j in range(2)]
    R_WC = np.array([_sphere_frame(u, v) for u, v in uv])
    p_WC = -R * R_WC[:, :, 2]
    n = len(uv)
    G = np.hstack([contact_grasp_block(p, Rc) for p, Rc in zip(p_WC, R_WC, strict=True)])
    H = np.zeros((2 * k, 3 * n))
    e_z = np.array([0.0, 0.0, 1.0])
    for i, v in enumerate(azimuths):
        e_r = np.array([np.cos(v), np.sin(v), 0.0])
        axis = np.cross(e_r, e_z)
        p_J = ((np.sqrt(2) - 1) * R * e_r - R * e_z, np.sqrt(2) * R * e_r)
        for j in range(2):  # joint j moves links j..1 of finger i
            for link in range(j, 2):
                c = 1 + 2 * i + link
                H[2 * i + j, 3 * c : 3 * c + 3] = R_WC[c].T @ np.cross(axis, p_WC[c] - p_J[j])
    q = 2 * k
    grasp = GraspModel(G, H, mu, tau_min=np.full(q, -tau_limit), tau_max=np.full(q, tau_limit),
                       contact_names=tuple(names))
    return grasp, gravity_wrench(mass)
