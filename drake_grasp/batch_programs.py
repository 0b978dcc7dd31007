"""The batch worker's conic programs handed to Clarabel directly (the optional ``clarabel`` package).

:func:`~drake_grasp.batch.evaluate_grasps` solves, per grasp, the force-closure margin
(Proposition 1), the paper's Problem 6 and 12 axis resistances: 14 small conic programs. Through
Drake's ``MathematicalProgram`` every ``Solve`` re-reads the program's bindings before Clarabel
runs, which costs about what Clarabel itself does on problems this small. Here the same programs
are given to Clarabel's own Python API with their sparsity fixed once (rebuilt only when the
sizes or the pattern of finite torque limits change) and only the numbers updated per solve,
single-threaded (``max_threads=1``: one worker process per core).

Problem 6 and the resistance are written over the joint torques ``u = H x`` [N·m]: with V
(3n, q) a basis of U_AI and ``x0 = -G^+ w_ext`` (from
:func:`~drake_grasp._bases.active_internal_basis`, two Cholesky factorizations, no SVD), every
``x = x0 + V z`` is an equilibrium force with no passive internal part, and ``M = H V`` (q, q) is
invertible (H is injective on U_AI), so ``z = M^{-1} (u - H x0)``. The equality rows
``G x = -w_ext, V_PI^T x = 0`` disappear, q + 1 variables replace 3n + 1 (9 for 28 on the paper
hand), the torque limits become bounds on u (one entry a row) and Problem 6's cost is ``||u||²``.
For the resistance along d the disturbance adds ``-t G^+ d`` to x. (Measured on the
perturbation study: ~10 % less time per resistance solve than the same program over z.) The
force-closure margin keeps the x-form with ``G x = 0`` (Clarabel failed on a dense-basis form
of it, NOTES §4). Which problems these are, constraint by constraint:

* closure: maximize t s.t. ``G x = 0``, ``sum n_i = n``, ``||(t1, t2)_i|| <= mu_i n_i - t``
  (:func:`~drake_grasp.analysis.force_closure`);
* Problem 6: minimize ``||H x||²`` (the minimizer of ``||H x||``) s.t. cones and
  ``tau_min <= H x <= tau_max`` (:class:`~drake_grasp.programs.ForceProgram`,
  ``problem=6``); its feasibility is whether ``w_ext`` alone is held;
* resistance: maximize t s.t. cones, torque limits and ``0 <= t <= t_max`` on
  ``x = x0 - t G^+ d + V z`` (:class:`~drake_grasp.resistance.ResistanceProgram`).

Conventions (as everywhere in drake_grasp): contact force ``x_i = (t1, t2, n)`` [N], the force
the hand applies ON the object in contact frame C_i, n the unit normal INTO the object; wrenches
``[torque; force]`` [N·m; N] in W about the object origin; ``G x + w_ext = 0``; ``tau = H x``.

A solve that ends in anything but Clarabel's ``Solved`` (or ``PrimalInfeasible`` where that is
an answer) is reported as not ``ok``; the caller then uses the Drake programs for that grasp.
"""

from __future__ import annotations

import numpy as np

__all__ = ["BatchPrograms", "available", "moving_rows"]

# The resistance's Clarabel tolerance: its t within ~1e-7 relative of a 1e-10 solve on the
# perturbation study (1e-8 measured 6 % more time for ~2e-8); the table is compared at 1e-6.
_RESISTANCE_TOL = 1e-7

# Statuses as Drake's solve_info spells them, so a table's status column reads the same either way.
_STATUS = {"Solved": "kSolutionFound (Solved)", "PrimalInfeasible": "kInfeasibleConstraints (PrimalInfeasible)"}


def available() -> bool:
    """True when the ``clarabel`` package imports (``pip install drake_grasp[scale]``)."""
    try:
        import clarabel  # noqa: F401
    except ImportError:
        return False
    return True


def moving_rows(grasp):
    """``(H, tau_min, tau_max)`` of the actuators whose row of H is not zero (an idle actuator's
    torque is 0 whatever x: its row constrains nothing when its limits admit 0, and takes no part
    in the cost ||H x||); ``(None, None, None)`` when an idle row's limits exclude 0 (then no force
    holds: the Drake programs report it)."""
    H, lo, hi = grasp.H, grasp.tau_min, grasp.tau_max
    moving = np.any(H != 0.0, axis=1)
    if moving.all():
        return H, lo, hi
    if not (np.all(lo[~moving] <= 0.0) and np.all(hi[~moving] >= 0.0)):
        return None, None, None
    return H[moving], lo[moving], hi[moving]


def _settings(equilibrate: bool, refine: bool = False, tol: float = 1e-8):
    """Clarabel settings: tolerances ``tol`` (1e-8: Clarabel's and Drake's default), one thread, no
    presolve or chordal decomposition (either would forbid the data updates), no iterative refinement.

    Equilibration only where it pays: on the resistance it saves iterations; on the closure
    margin and Problem 6 it costs more than it saves. ``refine``: both on and tolerance 1e-8, for
    the retry of a solve that ended short of Solved.
    """
    import clarabel

    s = clarabel.DefaultSettings()
    s.verbose = False
    s.max_threads = 1
    s.presolve_enable = False
    s.chordal_decomposition_enable = False
    s.direct_solve_method = "qdldl"
    s.iterative_refinement_enable = bool(refine)
    s.equilibrate_enable = bool(equilibrate)
    if not refine:
        s.tol_gap_abs = s.tol_gap_rel = s.tol_feas = float(tol)
    return s


class _FixedConic:
    """``min ½ vᵀ P v + qᵀ v  s.t.  A v + s = b, s ∈ K`` with A's and P's sparsity fixed at build.

    ``A`` and ``P`` are written into dense Fortran-ordered buffers (``self.A``, ``self.P``, upper
    triangle); :meth:`solve` gathers the structural entries in CSC order and hands Clarabel the
    numbers only. K: ``zero`` equality rows, then ``nonneg`` rows, then ``soc`` cones of size 3.
    """

    def __init__(self, A_mask: np.ndarray, P_mask: np.ndarray | None, zero: int, nonneg: int, soc: int,
                 equilibrate: bool, tol: float = 1e-8):
        import clarabel
        import scipy.sparse as sp

        self.rows, self.cols = A_mask.shape
        self.A = np.zeros(A_mask.shape, order="F")
        self.P = np.zeros((self.cols, self.cols), order="F")
        self.b = np.zeros(self.rows)
        self.q = np.zeros(self.cols)
        A_pat = sp.csc_matrix(A_mask.astype(float))
        A_pat.sort_indices()
        self._A_csc = A_pat
        self._A_pos = self._positions(A_pat, self.rows)
        # per column: (positions in A's data, rows), for a partial update of that column
        self._col_index = [(np.arange(A_pat.indptr[c], A_pat.indptr[c + 1]),
                            A_pat.indices[A_pat.indptr[c]:A_pat.indptr[c + 1]].copy()) for c in range(self.cols)]
        P_mask = np.zeros((self.cols, self.cols), bool) if P_mask is None else np.triu(P_mask)
        P_pat = sp.csc_matrix(P_mask.astype(float))
        P_pat.sort_indices()
        self._P_csc = P_pat
        self._P_pos = self._positions(P_pat, self.cols)
        self._cones = ([clarabel.ZeroConeT(zero)] if zero else []) + ([clarabel.NonnegativeConeT(nonneg)] if nonneg
                                                                      else []) + [clarabel.SecondOrderConeT(3)] * soc
        assert zero + nonneg + 3 * soc == self.rows
        self._settings = _settings(equilibrate, tol=tol)
        self.equilibrate = bool(equilibrate)
        self._solver = None
        self.retries = 0

    def new_data(self):
        """Marks a new grasp: with equilibration the next solve makes a new Clarabel solver.

        Clarabel keeps the equilibration scaling of its first data through later updates, so
        without this an answer would depend on which grasp a worker saw first (the same grasp
        must give the same row whatever the chunking).
        """
        if self.equilibrate:
            self._solver = None

    @staticmethod
    def _positions(pattern, rows: int) -> np.ndarray:
        cols = np.repeat(np.arange(pattern.shape[1]), np.diff(pattern.indptr))
        return cols * rows + pattern.indices

    def solve(self, column: int | None = None):
        """Solves with the buffers' current numbers; returns ``(v, clarabel status name)``.

        ``column``: only that column of A changed since the last solve (and not P, q, b): a
        partial update of its entries only.
        """
        if self._solver is None:
            import clarabel

            self._A_csc.data[:] = self.A.ravel(order="F")[self._A_pos]
            self._P_csc.data[:] = self.P.ravel(order="F")[self._P_pos]
            self._solver = clarabel.DefaultSolver(self._P_csc, self.q, self._A_csc, self.b, self._cones,
                                                  self._settings)
        elif column is not None:
            index, rows = self._col_index[column]
            self._solver.update(A=(index, self.A[rows, column]))
        else:
            kw = {"A": self.A.ravel(order="F")[self._A_pos], "q": self.q, "b": self.b}
            if self._P_pos.size:
                kw["P"] = self.P.ravel(order="F")[self._P_pos]
            self._solver.update(**kw)
        sol = self._solver.solve()
        status = str(sol.status)
        if status not in ("Solved", "PrimalInfeasible"):
            # Near Clarabel's tolerance (e.g. AlmostSolved, ~0.1 % of the resistance solves on the
            # perturbation study): again from scratch with iterative refinement, equilibration
            # toggled first (each of the two settled cases the other missed).
            import clarabel

            self._A_csc.data[:] = self.A.ravel(order="F")[self._A_pos]
            self._P_csc.data[:] = self.P.ravel(order="F")[self._P_pos]
            for equilibrate in (not self.equilibrate, self.equilibrate):
                self.retries += 1
                sol = clarabel.DefaultSolver(self._P_csc, self.q, self._A_csc, self.b, self._cones,
                                             _settings(equilibrate, refine=True)).solve()
                status = str(sol.status)
                if status in ("Solved", "PrimalInfeasible"):
                    break
        return np.asarray(sol.x), status


def _cone_map(mu: np.ndarray):
    """``(perm, scale)`` with ``x[perm] * scale`` (rows of ``X[perm] * scale[:, None]``) stacking
    ``(mu_i n_i, t1_i, t2_i)`` per contact, the Lorentz-cone order (a row permutation and scaling)."""
    n = mu.size
    perm = (3 * np.arange(n)[:, None] + np.array([2, 0, 1])).ravel()
    scale = np.ones(3 * n)
    scale[0::3] = mu
    return perm, scale


class BatchPrograms:
    """Closure margin, Problem 6 and resistances of one grasp at a time, on Clarabel directly.

    Built once per worker; each program is rebuilt only when its sizes (n, q, d) or the pattern
    of finite torque limits change. Methods return ``ok`` False when Clarabel did not end in a
    status that answers the question (the caller falls back to the Drake programs).

    Args:
        t_max: cap on the resistance t (as :class:`~drake_grasp.resistance.ResistanceProgram`).
    """

    def __init__(self, t_max: float = 1e4):
        self.t_max = float(t_max)
        self._closure = self._p6 = self._res = None
        self._keys = {}

    # ---------------------------------------------------------------- closure (x-form)
    def closure_margin(self, G: np.ndarray, mu: np.ndarray):
        """Proposition 1's margin: ``(ok, margin, status)``; margin dimensionless (mean normal force 1 N)."""
        m = G.shape[1]
        n = m // 3
        if self._keys.get("closure") != n:
            A = np.zeros((7 + m, m + 1), bool)
            A[:6, :m] = True
            A[6, 2:m:3] = True
            i3 = 3 * np.arange(n)
            A[7 + i3, i3 + 2] = A[7 + i3, m] = True
            A[8 + i3, i3] = A[9 + i3, i3 + 1] = True
            self._closure = _FixedConic(A, None, zero=7, nonneg=0, soc=n, equilibrate=False)
            c = self._closure
            c.A[6, 2:m:3] = 1.0
            c.b[6] = n
            c.A[7 + i3, m] = 1.0  # s = mu n - t
            c.A[8 + i3, i3] = c.A[9 + i3, i3 + 1] = -1.0
            c.q[m] = -1.0
            self._keys["closure"] = n
        c = self._closure
        c.A[:6, :m] = G
        c.A[7 + 3 * np.arange(n), 3 * np.arange(n) + 2] = -mu
        v, status = c.solve()
        ok = status == "Solved"
        return ok, (float(v[m]) if ok else float("nan")), _STATUS.get(status, status)

    # ---------------------------------------------------------------- the torque form
    def set_grasp(self, H, mu, tau_min, tau_max, V, x0) -> bool:
        """Sets the data Problem 6 and the resistance share; False if the torque form does not apply.

        Args: H (q, 3n); mu (n,); tau_min, tau_max (q,) [N·m] (±inf allowed); V (3n, q) spanning
        U_AI; x0 (3n,) = ``-G^+ w_ext`` [N]. The variables are the joint torques ``u = H x``
        [N·m]: ``M = H V`` is invertible (H is injective on U_AI, and dim U_AI = q here), so
        ``z = M^{-1} (u - H x0)`` and the torque limits become bounds on u. Returns False when
        M is singular to 1e-9 relative (the caller uses the Drake programs then).
        """
        M, tau0 = H @ V, H @ x0
        if M.shape[0] != M.shape[1]:
            return False
        sv = np.linalg.svd(M, compute_uv=False)
        if not sv[-1] > 1e-9 * sv[0]:
            return False
        perm, scale = self._cone = _cone_map(np.asarray(mu, dtype=float))
        # Cone rows K x = K x0 + K V z = c0 + KVM u, with KVM = K V M^{-1} and c0 = K x0 - KVM tau0.
        self._KVM = np.linalg.solve(M.T, (V[perm] * scale[:, None]).T).T
        self._c0 = x0[perm] * scale - self._KVM @ tau0
        self._H = H
        self._hi, self._lo = np.flatnonzero(np.isfinite(tau_max)), np.flatnonzero(np.isfinite(tau_min))
        self._b_hi, self._b_lo = tau_max[self._hi], -tau_min[self._lo]
        self._pattern = (V.shape[0], M.shape[0], tuple(self._hi), tuple(self._lo))
        return True

    def _torque_rows(self, A_mask, conic_A):
        """Marks (mask) and writes (the conic's A, once) the bound rows u_i <= hi_i, -u_i <= -lo_i."""
        nh = self._hi.size
        A_mask[np.arange(nh), self._hi] = True
        A_mask[nh + np.arange(self._lo.size), self._lo] = True
        if conic_A is not None:
            conic_A[np.arange(nh), self._hi] = 1.0
            conic_A[nh + np.arange(self._lo.size), self._lo] = -1.0

    def problem6(self):
        """``(ok, cost ||H x|| [N·m], status)``; ok False (status PrimalInfeasible) when w_ext is not held.

        Minimizes ``||u||²`` (P = 2 I) over the torques u: the minimizer of ``||H x||``.
        """
        m, q = self._KVM.shape
        nb = self._hi.size + self._lo.size
        if self._keys.get("p6") != self._pattern:
            A = np.zeros((nb + m, q), bool)
            self._torque_rows(A, None)
            A[nb:] = True
            p = self._p6 = _FixedConic(A, np.eye(q, dtype=bool), zero=0, nonneg=nb, soc=m // 3,
                                       equilibrate=False)
            self._torque_rows(A, p.A)
            p.P[:] = 2.0 * np.eye(q)
            self._keys["p6"] = self._pattern
        p = self._p6
        p.A[nb:] = -self._KVM
        p.b[:self._hi.size], p.b[self._hi.size:nb], p.b[nb:] = self._b_hi, self._b_lo, self._c0
        v, status = p.solve()
        if status == "Solved":
            return True, float(np.linalg.norm(v)), _STATUS[status]
        return False, float("nan"), _STATUS.get(status, status)

    def resistances(self, G, D: np.ndarray):
        """The resistance t along each row of D (k, 6) [torque; force], w_ext held (t = 0 feasible).

        With ``x = x0 - t G^+ d + V z`` the torques are ``u = H x``, so z = M^{-1} (u - H x0 + t H G^+ d)
        and the cone rows gain the t column ``KVM H G^+ d - K G^+ d``; the bounds stay on u.

        Returns ``(ok, t (k,), capped (k,))``; ok is False if any direction did not end Solved.
        """
        m, q = self._KVM.shape
        nb = self._hi.size + self._lo.size
        if self._keys.get("res") != self._pattern:
            A = np.zeros((nb + 2 + m, q + 1), bool)
            self._torque_rows(A, None)
            A[nb:nb + 2, q] = True
            A[nb + 2:] = True
            r = self._res = _FixedConic(A, None, zero=0, nonneg=nb + 2, soc=m // 3, equilibrate=True,
                                      tol=_RESISTANCE_TOL)
            self._torque_rows(A, r.A)
            r.A[nb, q], r.A[nb + 1, q] = 1.0, -1.0  # t <= t_max, -t <= 0
            r.q[q] = -1.0
            self._keys["res"] = self._pattern
        r = self._res
        r.new_data()
        r.A[nb + 2:, :q] = -self._KVM
        r.b[:self._hi.size], r.b[self._hi.size:nb], r.b[nb] = self._b_hi, self._b_lo, self.t_max
        r.b[nb + 2:] = self._c0
        # g = G^+ d = Gᵀ (G Gᵀ)^{-1} d (G has full row rank here).
        Gd = G.T @ np.linalg.solve(G @ G.T, D.T)
        perm, scale = self._cone
        T = self._KVM @ (self._H @ Gd) - Gd[perm] * scale[:, None]  # (m, k): s = c0 + KVM u + t T
        k = D.shape[0]
        t = np.empty(k)
        r.A[nb + 2:, q] = -T[:, 0]
        v, status = r.solve()
        if status != "Solved":
            return False, None, None
        t[0] = v[q]
        # The other directions differ in t's column only: its entries (t's two bound rows, then the
        # cone rows, CSC order) as one partial update each, straight to the solver.
        index, rows = r._col_index[q]
        assert rows[0] == nb and rows[1] == nb + 1 and rows.size == m + 2
        cols = np.empty((k, m + 2))
        cols[:, 0], cols[:, 1], cols[:, 2:] = 1.0, -1.0, -T.T
        solver = r._solver
        for j in range(1, k):
            solver.update(A=(index, cols[j]))
            sol = solver.solve()
            if str(sol.status) != "Solved":  # the retries (and the buffers they read) go through r.solve
                r.A[nb + 2:, q] = -T[:, j]
                v, status = r.solve(column=q)
                if status != "Solved":
                    return False, None, None
                t[j] = v[q]
            else:
                t[j] = sol.x[q]
        np.maximum(t, 0.0, out=t)
        return True, t, t >= self.t_max * (1.0 - 1e-6)
