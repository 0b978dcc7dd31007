"""Small analytic and random grasps shared by the core tests (pure numpy)."""

import numpy as np

from drake_grasp import GraspModel, contact_frame_from_normal, contact_grasp_block


def two_contact_grasp(alpha: float, mu: float, half_width: float = 0.04) -> GraspModel:
    """Two fingertips on opposite sides (x = ±half_width), normals tilted by alpha from the x axis.

    The only internal forces push along the line joining the contacts; they lie in
    contact i's cone iff tan(alpha) <= mu (Nguyen's two-contact condition), and with
    the mean normal force normalized to 1 N the margin is exactly mu - tan(alpha).
    With point contacts in 3D rank G = 5 (no torque about the joining line).
    """
    blocks, H = [], np.zeros((6, 6))
    for k, side in enumerate((1.0, -1.0)):
        p = np.array([side * half_width, 0.0, 0.0])
        n = np.array([-side * np.cos(alpha), np.sin(alpha), 0.0])  # into the object, tilted
        R = contact_frame_from_normal(n, t1_hint_W=[0.0, 0.0, 1.0])
        blocks.append(contact_grasp_block(p, R))
        H[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = np.eye(3)
    return GraspModel(np.hstack(blocks), H, mu)


def fingertip_grasp(mu: float = 0.8, seed: int = 0) -> GraspModel:
    """Three 3-DOF fingertips on a sphere (equator, 120 deg apart): every contact fully actuated."""
    rng = np.random.default_rng(seed)
    R_s = 0.05
    blocks, H = [], np.zeros((9, 9))
    for k in range(3):
        v = 2 * np.pi * k / 3
        p = R_s * np.array([np.cos(v), np.sin(v), 0.0])
        blocks.append(contact_grasp_block(p, contact_frame_from_normal(-p)))
        J = rng.normal(size=(3, 3)) * 0.05 + 0.05 * np.eye(3)  # invertible contact Jacobian [m/rad]
        H[3 * k : 3 * k + 3, 3 * k : 3 * k + 3] = J.T
    return GraspModel(np.hstack(blocks), H, mu, tau_min=-np.ones(9), tau_max=np.ones(9))


def random_whole_hand(seed: int, fingers: int = 3, links: int = 3, mu: float = 0.7) -> GraspModel:
    """A random whole-hand grasp: a palm contact plus one contact per link, serial fingers."""
    rng = np.random.default_rng(seed)
    n = 1 + fingers * links
    blocks = []
    for _ in range(n):
        p = rng.normal(size=3)
        p *= 0.05 / np.linalg.norm(p)
        blocks.append(contact_grasp_block(p, contact_frame_from_normal(-p)))
    H = np.zeros((fingers * links, 3 * n))
    for f in range(fingers):
        for j in range(links):  # joint j moves links j.. of finger f
            for link in range(j, links):
                c = 1 + f * links + link
                H[f * links + j, 3 * c : 3 * c + 3] = rng.normal(size=3) * 0.03
    return GraspModel(np.hstack(blocks), H, mu)
