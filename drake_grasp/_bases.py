"""Per-step subspace bases for the controller, with dimensions fixed once (internal).

:func:`~drake_grasp.subspaces.decompose` decides dimensions by a tolerance at every call;
a controller's programs have fixed sizes, so it fixes the dimensions at its nominal
grasp and then updates bases cheaply each step:

* :class:`ObjectFrameBasis`: ``(V_AI, x0)`` for Problem 6's z-form from two matrix
  products when the contact frames are fixed on the object;
* :class:`FixedDimensionBases`: the four bases from SVDs with fixed dimensions (the
  general path, and the split of a force into its four parts);
* :func:`active_internal_basis`: ``(V_AI, x0)`` from two Cholesky factorizations.

Conventions as in :mod:`drake_grasp.subspaces` (x in R^{3n}, w_ext = [torque; force]).
"""

from __future__ import annotations

import numpy as np

__all__ = ["FixedDimensionBases", "ObjectFrameBasis", "active_internal_basis"]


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
        rows: indices of the rows of H whose projections span U_AI (default: all); leave out
            idle actuators (zero rows of H), so V keeps dim U_AI independent columns.

    Raises:
        ValueError: G_O is not (6, 3n) with 3n > 6, or its rank is below 6.
    """

    def __init__(self, G_O, H_nominal=None, rows=None):
        G_O = np.asarray(G_O, dtype=float)
        if G_O.ndim != 2 or G_O.shape[0] != 6 or G_O.shape[1] <= 6:
            raise ValueError(f"G_O must have shape (6, 3n) with 3n > 6; got {G_O.shape}")
        s = np.linalg.svd(G_O, compute_uv=False)
        if s[-1] <= 1e-9 * s[0]:
            raise ValueError(f"G_O must have rank 6 (the object's wrench space); singular values {s}")
        self.G_O = G_O
        self.G_O_pinv = np.linalg.pinv(G_O)  # (3n, 6)
        self.P = np.eye(G_O.shape[1]) - self.G_O_pinv @ G_O  # onto Ker G_O = Ker G
        # The rows of H that span U_AI (default all): an idle actuator (no contact on any link it
        # moves) has a zero row, which would add a zero column to V.
        self.rows = None if rows is None else np.asarray(rows, dtype=int)
        self.scale = 1.0
        if H_nominal is not None:
            norms = np.linalg.norm(self.P @ self._select(np.asarray(H_nominal, dtype=float)).T, axis=0)
            if norms.size and norms.max() > 0:
                self.scale = float(1.0 / np.mean(norms[norms > 0]))
        self._sP = self.scale * self.P
        self._minus_G_O_pinv = -self.G_O_pinv

    def _select(self, H):
        return H if self.rows is None else H[self.rows]

    def __call__(self, R_WO: np.ndarray, H: np.ndarray, w_ext: np.ndarray):
        """``(V, x0)`` at the object orientation ``R_WO`` (3, 3), force map H (q, 3n) and
        external wrench ``w_ext`` (6,) ``[torque; force]`` in W."""
        x0 = self._minus_G_O_pinv @ (w_ext.reshape(2, 3) @ R_WO).reshape(6)  # rows R_WO^T w_i
        return self._sP @ self._select(H).T, x0

    def full_rank(self, H: np.ndarray, rtol: float = 1e-6) -> bool:
        """dim U_AI = q at this H: the pivots of the Cholesky factor of ``V^T V`` all exceed
        ``rtol`` times the square root of its largest diagonal entry."""
        V = self._sP @ self._select(np.asarray(H, dtype=float)).T
        C = V.T @ V
        try:
            L = np.linalg.cholesky(C)
        except np.linalg.LinAlgError:
            return False
        return bool(L.diagonal().min() > rtol * np.sqrt(C.diagonal().max()))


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

    def split_batch(self, X: np.ndarray, G: np.ndarray, H: np.ndarray) -> np.ndarray:
        """:meth:`split` of N forces at once: X (N, 3n), G (N, 6, 3n), H (N, q, 3n) -> (N, 4, 3n), the
        AO, PO, AI, PI parts (numpy's stacked SVDs: the same LAPACK routine per matrix as a call each)."""
        r, N = self.rank_G, X.shape[0]
        vt = np.linalg.svd(G, full_matrices=True)[2]
        R, K = vt[:, :r].transpose(0, 2, 1), vt[:, r:].transpose(0, 2, 1)
        out = np.empty((N, 4, X.shape[1]))

        def proj(B, v):  # B (N, 3n, k) orthonormal columns: B B^T v per sample
            return np.einsum("nik,nk->ni", B, np.einsum("nik,ni->nk", B, v))

        def smallest(B, k):  # the k smallest right singular directions of H B, mapped back
            if not k:
                return B[:, :, :0]
            wt = np.linalg.svd(H @ B, full_matrices=True)[2]
            return B @ wt[:, wt.shape[1] - k :].transpose(0, 2, 1)

        x_obj, x_po, x_pi = proj(R, X), proj(smallest(R, self.dim_PO), X), proj(smallest(K, self.dim_PI), X)
        out[:, 0], out[:, 1], out[:, 2], out[:, 3] = x_obj - x_po, x_po, (X - x_obj) - x_pi, x_pi
        return out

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
