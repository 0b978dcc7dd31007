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

from drake_grasp.grasp import GraspModel

__all__ = [
    "FixedDimensionBases",
    "ObjectFrameBasis",
    "Subspaces",
    "active_internal_basis",
    "decompose",
    "null_space",
    "passive_internal_basis",
    "range_space",
]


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


def passive_internal_basis(G: np.ndarray, H: np.ndarray, rtol: float = 1e-9) -> np.ndarray:
    """``V_PI``: orthonormal basis of U_PI = Ker G ∩ Ker H = Ker [G; H], from one SVD.

    The cheap path for a controller that needs only V_PI each step. Rows of G
    and H are scaled to unit norm first so that the units of the torque rows
    (N·m per N) do not decide the rank.
    """
    A = np.vstack([G, H])
    norms = np.linalg.norm(A, axis=1)
    A = A[norms > 0] / norms[norms > 0, None]
    return null_space(A, rtol) if A.shape[0] else np.eye(G.shape[1])


def active_internal_basis(G: np.ndarray, H: np.ndarray, w_ext=None, rtol: float = 1e-6):
    """A basis of U_AI and ``x0 = -G^+ w_ext`` without an SVD or QR: ``(V_AI, x0)``, or None.

    ``U_AI = Ker G ∩ U_PI^⊥ = Ker G ∩ range [G; H]^T`` is the projection of range H^T onto
    Ker G, ``P H^T`` with ``P = I - G^T (G G^T)^{-1} G``; its columns are orthonormalized
    with the Cholesky factor of their Gram matrix (the span is exact; orthonormality to
    ~1e-15 on the built-in hands, and only the span matters for the z-form of Problem 6).
    The controller's per-step path: two 6×6 / q×q factorizations instead of SVDs.

    Applies when rank G = 6 and dim U_AI = q (H injective on U_AI's complement in Ker G,
    as for the paper's hand). Returns None when G G^T or the Gram matrix is not positive
    definite, or a Cholesky pivot is below ``rtol`` times the largest (nearly rank deficient):
    use :func:`decompose` then.

    Args:
        G: (6, 3n); H: (q, 3n); w_ext: (6,) external wrench (None: x0 is None).

    Returns:
        V_AI (3n, q) orthonormal basis of U_AI; x0 (3n,) [N], in Ker G^⊥ with ``G x0 = -w_ext``.
    """
    if G.shape[0] != 6 or H.shape[0] == 0 or 6 + H.shape[0] > G.shape[1]:
        return None
    GT = G.T
    GG = G @ GT
    try:
        Lg = np.linalg.cholesky(GG)
    except np.linalg.LinAlgError:
        return None
    dg = Lg.diagonal()
    if dg.min() <= rtol * dg.max():
        return None
    rhs = G @ H.T if w_ext is None else np.column_stack([w_ext, G @ H.T])
    Y = np.linalg.solve(GG, rhs)
    V = H.T - GT @ (Y if w_ext is None else Y[:, 1:])  # P H^T
    C = V.T @ V
    try:
        L = np.linalg.cholesky(C)
    except np.linalg.LinAlgError:
        return None
    dl = L.diagonal()
    if dl.min() <= rtol * np.sqrt(C.diagonal().max()):
        return None
    V_AI = np.linalg.solve(L, V.T).T  # V L^{-T}: same span, V_AI^T V_AI = I
    x0 = None if w_ext is None else -(GT @ Y[:, 0])
    return V_AI, x0


class ObjectFrameBasis:
    """``(V, x0)`` for Problem 6's z-form each step when the contact frames are fixed on the object.

    With contact frames fixed on the object O, ``G = diag(R_WO, R_WO) G_O`` where ``G_O``
    (6, 3n) is the grasp map in O, a constant. Then ``Ker G = Ker G_O`` and
    ``G^+ = G_O^+ diag(R_WO, R_WO)^T``, so the projector ``P = I - G_O^+ G_O`` onto Ker G and
    ``G_O^+`` are computed once, and a step costs two matrix products, no factorization:

    * ``V = s P H^T`` (3n, q) spans ``U_AI = P range H^T`` (the spanning definition of U_AI,
      see the module docstring). It is not orthonormal: the z-form ``x = x0 + V z`` needs only
      its span, and every z gives a force with ``x - x0`` in U_AI. The scalar ``s`` brings V's
      columns to about unit norm at the nominal H (it keeps z in newtons);
    * ``x0 = -G^+ w_ext = -G_O^+ [R_WO^T tau; R_WO^T f]`` (3n,), the minimum-norm equilibrium force.

    Nothing is checked per step. Where H loses rank on Ker G (dim U_AI < q), V's columns
    become dependent but still span U_AI, so Problem 6 over z is the same problem with a
    redundant variable (x stays unique: ``H V z = 0`` implies ``V z = 0``, since
    ``V^T V = s H V``). :meth:`full_rank` is the check for a nominal configuration.

    Args:
        G_O: (6, 3n) grasp map in the object frame (``ContactKinematics.G_O``), rank 6.
        H_nominal: (q, 3n) an H at which to set the column scale (default: s = 1).

    Raises:
        ValueError: G_O is not (6, 3n) with 3n > 6, or its rank is below 6.
    """

    def __init__(self, G_O, H_nominal=None):
        G_O = np.asarray(G_O, dtype=float)
        if G_O.ndim != 2 or G_O.shape[0] != 6 or G_O.shape[1] <= 6:
            raise ValueError(f"G_O must have shape (6, 3n) with 3n > 6; got {G_O.shape}")
        s = np.linalg.svd(G_O, compute_uv=False)
        if s[-1] <= 1e-9 * s[0]:
            raise ValueError(f"G_O must have rank 6 (the object's wrench space); singular values {s}")
        self.G_O = G_O
        self.G_O_pinv = np.linalg.pinv(G_O)  # (3n, 6)
        self.P = np.eye(G_O.shape[1]) - self.G_O_pinv @ G_O  # onto Ker G_O = Ker G
        self.scale = 1.0
        if H_nominal is not None:
            norms = np.linalg.norm(self.P @ np.asarray(H_nominal, dtype=float).T, axis=0)
            if norms.size and norms.max() > 0:
                self.scale = float(1.0 / np.mean(norms[norms > 0]))
        self._sP = self.scale * self.P
        self._minus_G_O_pinv = -self.G_O_pinv

    def __call__(self, R_WO: np.ndarray, H: np.ndarray, w_ext: np.ndarray):
        """``(V, x0)`` at the object orientation ``R_WO`` (3, 3), force map H (q, 3n) and
        external wrench ``w_ext`` (6,) ``[torque; force]`` in W."""
        x0 = self._minus_G_O_pinv @ (w_ext.reshape(2, 3) @ R_WO).reshape(6)  # rows R_WO^T w_i
        return self._sP @ H.T, x0

    def full_rank(self, H: np.ndarray, rtol: float = 1e-6) -> bool:
        """dim U_AI = q at this H: the pivots of the Cholesky factor of ``V^T V`` all exceed
        ``rtol`` times the square root of its largest diagonal entry."""
        V = self._sP @ np.asarray(H, dtype=float).T
        C = V.T @ V
        try:
            L = np.linalg.cholesky(C)
        except np.linalg.LinAlgError:
            return False
        return bool(L.diagonal().min() > rtol * np.sqrt(C.diagonal().max()))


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
            raise ValueError(f"key must be one of 'AO', 'PO', 'AI', 'PI'; got {key!r}")
        V = getattr(self, f"V_{key}")
        return V @ V.T

    def split(self, x) -> dict:
        """The four orthogonal parts of a force x (3n,): dict "AO", "PO", "AI", "PI" → (3n,)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.shape != (self.V_AO.shape[0],):
            raise ValueError(f"x must have shape ({self.V_AO.shape[0]},); got {x.shape}")
        return {k: getattr(self, f"V_{k}") @ (getattr(self, f"V_{k}").T @ x) for k in ("AO", "PO", "AI", "PI")}

    def norms(self, x) -> dict:
        """2-norms of the four parts of x."""
        return {k: float(np.linalg.norm(v)) for k, v in self.split(x).items()}


def decompose(grasp: GraspModel, rtol: float = 1e-9) -> Subspaces:
    """Splits R^{3n} into active/passive × object/internal subspaces.

    Args:
        grasp: the grasp (only ``G`` and ``H`` are used).
        rtol: relative tolerance for the ranks of G and H and absolute
            tolerance on the sines of principal angles for intersections.

    Returns:
        :class:`Subspaces` with the spanning definition described in the module
        docstring, plus the strict dimensions and principal angles.
    """
    if not isinstance(grasp, GraspModel):
        raise TypeError(f"grasp must be a GraspModel; got {type(grasp).__name__}")
    if not (0 < rtol < 1):
        raise ValueError(f"rtol must be in (0, 1); got {rtol!r}")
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


class FixedDimensionBases:
    """Per-step bases of the four subspaces with dimensions fixed once (a controller's view).

    :func:`decompose` decides dimensions by a tolerance at each call; a controller whose
    programs have fixed sizes instead fixes them at construction (from ``decompose`` at the
    nominal grasp) and takes, each step, one SVD of G (6×3n) for Ker G^⊥ (R) and Ker G (K),
    then U_PO and U_PI as the ``dim_PO`` / ``dim_PI`` smallest singular directions of H R
    and H K. Calling it returns ``(R, K, V_PO, V_PI)``; :meth:`split` gives the four parts.
    """

    def __init__(self, rank_G: int, dim_PO: int, dim_PI: int):
        self.rank_G, self.dim_PO, self.dim_PI = rank_G, dim_PO, dim_PI

    def __call__(self, G: np.ndarray, H: np.ndarray):
        _, _, vt = np.linalg.svd(G, full_matrices=True)
        R = vt[: self.rank_G].T
        K = vt[self.rank_G :].T
        _, _, wt = np.linalg.svd(H @ K, full_matrices=True)
        V_PI = K @ wt[wt.shape[0] - self.dim_PI :].T if self.dim_PI else K[:, :0]
        _, _, ut = np.linalg.svd(H @ R, full_matrices=True)
        V_PO = R @ ut[ut.shape[0] - self.dim_PO :].T if self.dim_PO else R[:, :0]
        return R, K, V_PO, V_PI

    @staticmethod
    def split(x, R, K, V_PO, V_PI) -> dict:
        x_obj = R @ (R.T @ x)
        x_po = V_PO @ (V_PO.T @ x)
        x_pi = V_PI @ (V_PI.T @ x)
        return {"AO": x_obj - x_po, "PO": x_po, "AI": (x - x_obj) - x_pi, "PI": x_pi}

    def problem6_z(self, G, H, w):
        """``(V_AI, x0, V_PI)`` for Problem 6 in the z-form when no QR applies (fixed dimensions)."""
        R, K, _, V_PI = self(G, H)
        k = K - V_PI @ (V_PI.T @ K)  # the part of Ker G orthogonal to U_PI: U_AI
        u, _, _ = np.linalg.svd(k, full_matrices=False)
        x0 = -(R @ np.linalg.lstsq(G @ R, w, rcond=None)[0])
        return u[:, : K.shape[1] - self.dim_PI], x0, V_PI
