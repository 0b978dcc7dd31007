"""Analytic k-finger hands on a sphere for the scaling benchmark (case e).

The paper's construction with k fingers instead of 4
(:func:`drake_grasp.example.paper_example` with ``num_fingers=k``): n = 1 + 2k contacts,
q = 2k joints, the same conventions as drake_grasp.
"""

from __future__ import annotations

from drake_grasp.example import paper_example


def ring_hand(k: int, *, mu: float = 1.0, radius: float = 0.05, mass: float = 0.5, tau_limit: float = 2.0):
    """Returns ``(grasp, w_ext)`` for a k-finger, 2-links-per-finger hand holding a sphere."""
    return paper_example(mu, radius=radius, mass=mass, tau_limit=tau_limit, num_fingers=k)
