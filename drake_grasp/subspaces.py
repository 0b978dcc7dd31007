"""The four contact-force subspaces of a whole-hand grasp (paper Section III).

The paper defines ``U_AO = Ker G^⊥ ∩ Ker H^⊥``, ``U_AI = Ker G ∩ Ker H^⊥``,
``U_PO = Ker G^⊥ ∩ Ker H`` and ``U_PI = Ker G ∩ Ker H``. These are mutually
orthogonal but sum to the whole force space only when the projectors onto
Ker G and Ker H commute; in the paper's own example they have dimensions
0, 3, 1, 13 (sum 17 of 27). drake_grasp therefore uses the definition that
always spans and reproduces the paper's ``V_AI`` (27×8) and ``V_PI`` (27×13):

* ``U_PI = Ker G ∩ Ker H`` and ``U_AI`` = the orthogonal complement of
  ``U_PI`` inside Ker G: internal forces with no passive-internal part;
* ``U_PO = Ker G^⊥ ∩ Ker H`` and ``U_AO`` = the complement of ``U_PO`` inside
  Ker G^⊥.

The paper's literal intersections are reported as ``strict_dims``, and the
principal angles between Ker G and Ker H show how far a grasp is from the
commuting case (all angles 0 or 90 deg).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_grasp._records import array_equality
from drake_grasp.errors import GraspInputError
from drake_grasp.grasp import GraspModel, float_array

__all__ = ["Subspaces", "checked_subspaces", "decompose", "null_space", "range_space"]


def _svd_rank(s: np.ndarray, rtol: float, scale: float | None = None) -> int:
    if s.size == 0:
        return 0
    ref = s[0] if scale is None else scale
    return int(np.sum(s > rtol * ref)) if ref > 0 else 0


def null_space(A: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis (columns) of Ker A; singular values below ``rtol·σ_max`` count as 0."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    _, s, vt = np.linalg.svd(A, full_matrices=True)
    r = _svd_rank(s, rtol)
    return vt[r:].T.copy()


def range_space(A: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """Orthonormal basis of the row space of A (= Ker A^⊥)."""
    A = np.atleast_2d(np.asarray(A, dtype=float))
    _, s, vt = np.linalg.svd(A, full_matrices=True)
    r = _svd_rank(s, rtol)
    return vt[:r].T.copy()


def _intersect(U: np.ndarray, W_perp: np.ndarray, tol: float) -> np.ndarray:
    """Basis of span(U) ∩ span(W_perp)^⊥, U orthonormal: vectors of U with no part in W_perp."""
    if U.shape[1] == 0:
        return U.copy()
    if W_perp.shape[1] == 0:
        return U.copy()
    M = W_perp.T @ U  # entries are cosines, so an absolute tolerance fits
    _, s, vt = np.linalg.svd(M, full_matrices=True)
    r = int(np.sum(s > tol))
    return U @ vt[r:].T


def _complement_in(U: np.ndarray, V: np.ndarray, tol: float) -> np.ndarray:
    """Orthonormal basis of the part of span(U) orthogonal to span(V) (V ⊂ span(U), orthonormal)."""
    if V.shape[1] == 0:
        return U.copy()
    R = U - V @ (V.T @ U)
    u, s, _ = np.linalg.svd(R, full_matrices=False)
    k = U.shape[1] - V.shape[1]
    assert np.all(s[:k] > tol), "complement rank deficient"
    return u[:, :k]


@array_equality
@dataclass(frozen=True)
class Subspaces:
    """Orthonormal bases of the four subspaces of R^{3n} (columns).

    Attributes:
        V_AO, V_PO, V_AI, V_PI: (3n, d) bases; together an orthonormal basis of R^{3n}.
        V_G: (3n, 3n - rank G) basis of Ker G (internal forces).
        V_H: (3n, 3n - rank H) basis of Ker H (passive forces).
        rank_G, rank_H: numerical ranks.
        strict_dims: the paper's literal intersections' dimensions, a dict
            with keys "AO", "PO", "AI", "PI" (they need not sum to 3n).
        principal_angles: angles [rad] between Ker G and Ker H, ascending.
        rtol: relative tolerance used for ranks; intersections use ``rtol``
            on the sines of principal angles.
    """

    V_AO: np.ndarray
    V_PO: np.ndarray
    V_AI: np.ndarray
    V_PI: np.ndarray
    V_G: np.ndarray
    V_H: np.ndarray
    rank_G: int
    rank_H: int
    strict_dims: dict
    principal_angles: np.ndarray
    rtol: float

    @property
    def dims(self) -> dict:
        """Dimensions of the spanning subspaces, keys "AO", "PO", "AI", "PI"."""
        return {k: getattr(self, f"V_{k}").shape[1] for k in ("AO", "PO", "AI", "PI")}

    @property
    def commuting(self) -> bool:
        """True when the paper's strict intersections span the whole space."""
        return sum(self.strict_dims.values()) == self.V_AO.shape[0]

    def projector(self, key: str) -> np.ndarray:
        """Orthogonal projector (3n×3n) onto subspace ``key`` ("AO", "PO", "AI" or "PI")."""
        if key not in ("AO", "PO", "AI", "PI"):
            raise GraspInputError(f"key must be one of 'AO', 'PO', 'AI', 'PI'; got {key!r}")
        V = getattr(self, f"V_{key}")
        return V @ V.T

    def split(self, x) -> dict:
        """The four orthogonal parts of a force x (3n,): dict "AO", "PO", "AI", "PI" → (3n,)."""
        x = float_array("x", x).reshape(-1)
        if x.shape != (self.V_AO.shape[0],):
            raise GraspInputError(f"x must have shape ({self.V_AO.shape[0]},); got {x.shape}")
        return {k: getattr(self, f"V_{k}") @ (getattr(self, f"V_{k}").T @ x) for k in ("AO", "PO", "AI", "PI")}

    def norms(self, x) -> dict:
        """2-norms of the four parts of x."""
        return {k: float(np.linalg.norm(v)) for k, v in self.split(x).items()}

    def save(self, path) -> str:
        """Writes the bases, ranks, strict dimensions and principal angles to ``path`` (``.npz`` or
        MATLAB ``.mat``, by suffix; names in :mod:`drake_grasp.export`); returns the path."""
        from drake_grasp.export import save_subspaces  # export imports this module

        return save_subspaces(self, path)

    @classmethod
    def load(cls, path) -> Subspaces:
        """Reads subspaces written by :meth:`save` (``.npz`` or ``.mat``); exact round trip."""
        from drake_grasp.export import load_subspaces

        return load_subspaces(path)


def decompose(grasp: GraspModel, rtol: float = 1e-9) -> Subspaces:
    """Splits R^{3n} into active/passive × object/internal subspaces.

    Args:
        grasp: the grasp (only ``G`` and ``H`` are used).
        rtol: relative tolerance for the ranks of G and H, in (0, 1e-3]; ``10 rtol`` bounds the
            sines of the principal angles of the intersections (at rtol = 0.1 every subspace met
            every other: PI 24 of 27 on the paper example, with ``|H V_PI|`` = 0.06).

    Returns:
        :class:`Subspaces` with the spanning definition described in the module
        docstring, plus the strict dimensions and principal angles.
    """
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    try:
        ok = 0 < rtol <= 1e-3
    except TypeError:
        ok = False
    if not ok:
        raise GraspInputError(f"rtol must be in (0, 1e-3] (a rank tolerance; 10 rtol bounds the intersections' "
                              f"principal-angle sines); got {rtol!r}")
    G, H = grasp.G, grasp.H
    KG, RG = null_space(G, rtol), range_space(G, rtol)
    if H.shape[0] == 0:  # no actuators: every force is passive
        KH, RH = np.eye(G.shape[1]), np.zeros((G.shape[1], 0))
    else:
        KH, RH = null_space(H, rtol), range_space(H, rtol)
    tol = 10 * rtol
    V_PI = _intersect(KG, RH, tol)  # in Ker G with no part in Ker H^⊥
    V_PO = _intersect(RG, RH, tol)  # in Ker G^⊥ with no part in Ker H^⊥
    V_AI = _complement_in(KG, V_PI, tol)
    V_AO = _complement_in(RG, V_PO, tol)
    strict = {
        "AO": _intersect(RG, KH, tol).shape[1],
        "PO": V_PO.shape[1],
        "AI": _intersect(KG, KH, tol).shape[1],
        "PI": V_PI.shape[1],
    }
    if KG.shape[1] and KH.shape[1]:
        cosines = np.clip(np.linalg.svd(KG.T @ KH, compute_uv=False), 0.0, 1.0)
        angles = np.sort(np.arccos(cosines))
    else:
        angles = np.zeros(0)
    return Subspaces(
        V_AO=V_AO,
        V_PO=V_PO,
        V_AI=V_AI,
        V_PI=V_PI,
        V_G=KG,
        V_H=KH,
        rank_G=RG.shape[1],
        rank_H=RH.shape[1],
        strict_dims=strict,
        principal_angles=angles,
        rtol=rtol,
    )


def checked_subspaces(grasp: GraspModel, subspaces) -> Subspaces:
    """``subspaces`` checked against ``grasp`` (shapes; U_PI in Ker G and Ker H), or decompose(grasp)."""
    if not isinstance(grasp, GraspModel):
        raise GraspInputError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    if subspaces is None:
        return decompose(grasp)
    if not isinstance(subspaces, Subspaces):
        raise GraspInputError(f"subspaces must be a Subspaces from decompose(grasp); got {type(subspaces).__name__}")
    m = grasp.num_forces
    bases = (subspaces.V_AO, subspaces.V_PO, subspaces.V_AI, subspaces.V_PI)
    if any(np.shape(V)[0] != m for V in bases) or sum(np.shape(V)[1] for V in bases) != m:
        raise GraspInputError(f"subspaces do not belong to this grasp: bases of {[np.shape(V) for V in bases]} for "
                              f"{m} forces; pass decompose(grasp) of this grasp")
    V = subspaces.V_PI
    scale = max(1.0, float(np.abs(grasp.G).max()), float(np.abs(grasp.H).max()) if grasp.H.size else 1.0)
    if V.size and (np.abs(grasp.G @ V).max() > 1e-6 * scale
                   or (grasp.H.size and np.abs(grasp.H @ V).max() > 1e-6 * scale)):
        raise GraspInputError("subspaces do not belong to this grasp: V_PI is not in Ker G ∩ Ker H; "
                              "pass decompose(grasp) of this grasp")
    return subspaces
