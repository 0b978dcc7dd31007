"""The alternatives the controller step is measured against (cases (c) and (d) of run.py).

Each solves the controller's Problem 6 for one step's data ``d`` (a dict of G, H, w, V = V_PI,
lo, hi, V_AI, x0 as the fast program solved them) with the same settings: cvxpy with
Parameters (x- and z-forms) and the raw Clarabel Python API (z- and x-forms), each built once.
"""

from __future__ import annotations

import clarabel
import cvxpy as cp
import numpy as np
import scipy.sparse as sp


def clarabel_settings(settings: dict):
    """clarabel.DefaultSettings with the fast preset's values (presolve off, quiet)."""
    s = clarabel.DefaultSettings()
    s.verbose = False
    s.presolve_enable = False
    for k, v in settings.items():
        setattr(s, k, bool(v) if k.endswith("_enable") else v)
    return s

class CvxpyProblem6:
    """min ||H x|| s.t. G x = -w, V_PI^T x = 0, ||(t1, t2)|| <= mu n, n >= f_min, lo <= H x <= hi (DPP)."""

    def __init__(self, n, q, r, mu_design, f_min, settings):
        m = 3 * n
        self.G, self.Vt, self.H = cp.Parameter((6, m)), cp.Parameter((r, m)), cp.Parameter((q, m))
        self.w, self.lo, self.hi = cp.Parameter(6), cp.Parameter(q), cp.Parameter(q)
        self.x = x = cp.Variable(m)
        tau = self.H @ x
        cons = [self.G @ x == -self.w, self.Vt @ x == 0,
                cp.SOC(cp.multiply(mu_design, x[2::3]), cp.vstack([x[0::3], x[1::3]]), axis=0),
                x[2::3] >= f_min, tau <= self.hi, tau >= self.lo]
        self.prob = cp.Problem(cp.Minimize(cp.norm(tau, 2)), cons)
        assert self.prob.is_dpp()
        self.settings = {k: bool(v) if k.endswith("_enable") else v for k, v in settings.items()}

    def solve(self, d):
        self.G.value, self.Vt.value, self.H.value = d["G"], d["V"].T, d["H"]
        self.w.value, self.lo.value, self.hi.value = d["w"], d["lo"], d["hi"]
        self.prob.solve(solver=cp.CLARABEL, **self.settings)
        return self.x.value if self.prob.status in ("optimal", "optimal_inaccurate") else None


class CvxpyProblem6Z:
    """Problem 6 over z (x = x0 + V_AI z), DPP: Parameters M = H V_AI, tau0 = H x0, V_AI, x0, limits."""

    def __init__(self, n, q, d, mu_design, f_min, settings):
        m = 3 * n
        self.M, self.tau0 = cp.Parameter((q, d)), cp.Parameter(q)
        self.V, self.x0 = cp.Parameter((m, d)), cp.Parameter(m)
        self.lo, self.hi = cp.Parameter(q), cp.Parameter(q)
        self.z = z = cp.Variable(d)
        x = self.x0 + self.V @ z
        tau = self.tau0 + self.M @ z
        cons = [cp.SOC(cp.multiply(mu_design, x[2::3]), cp.vstack([x[0::3], x[1::3]]), axis=0),
                x[2::3] >= f_min, tau <= self.hi, tau >= self.lo]
        self.prob = cp.Problem(cp.Minimize(cp.norm(tau, 2)), cons)
        assert self.prob.is_dpp()
        self.settings = {k: bool(v) if k.endswith("_enable") else v for k, v in settings.items()}

    def solve(self, d):
        self.M.value, self.tau0.value = d["H"] @ d["V_AI"], d["H"] @ d["x0"]
        self.V.value, self.x0.value = d["V_AI"], d["x0"]
        self.lo.value, self.hi.value = d["lo"], d["hi"]
        self.prob.solve(solver=cp.CLARABEL, **self.settings)
        if self.prob.status not in ("optimal", "optimal_inaccurate"):
            return None
        return d["x0"] + d["V_AI"] @ self.z.value


class RawClarabelProblem6Z:
    """The fast ForceProgram's z-form in Clarabel's own form, built once, data updated.

    min z^T (M^T M) z + 2 (M^T tau0)^T z, M = H V_AI, tau0 = H x0, s.t. (mu n_i, t1_i, t2_i)(z)
    in SOC(3); x = x0 + V_AI z; the guard rows (torque limits, n_i >= f_min) checked afterwards,
    as the fast program does (counted in ``violations``). Dense P (upper triangle) and A.
    """

    def __init__(self, n, q, dz, mu_design, f_min, settings):
        self.n, self.d, self.f_min = n, dz, f_min
        rows = 3 * n
        self.A = sp.csc_matrix(np.ones((rows, dz)))
        self.A.sort_indices()
        iu = np.triu_indices(dz)
        self.P = sp.csc_matrix((np.ones(iu[0].size), iu), shape=(dz, dz))
        self.P.sort_indices()
        self.P_rows, self.P_cols = self.P.nonzero()
        order = np.lexsort((self.P_rows, self.P_cols))  # CSC order
        self.P_rows, self.P_cols = self.P_rows[order], self.P_cols[order]
        self.cones = [clarabel.SecondOrderConeT(3)] * n
        self.scale = np.ones((n, 3, 1))
        self.scale[:, 0, 0] = mu_design
        self.settings = clarabel_settings(settings)
        self.solver = None
        self.violations = 0

    def solve(self, d):
        H, V, x0 = d["H"], d["V_AI"], d["x0"]
        n, dz = self.n, self.d
        M = H @ V
        tau0 = H @ x0
        Pdata = 2.0 * (M.T @ M)[self.P_rows, self.P_cols]
        qv = 2.0 * (M.T @ tau0)
        V3, x3 = V.reshape(n, 3, dz), x0.reshape(n, 3)
        A = -(V3[:, [2, 0, 1], :] * self.scale).reshape(3 * n, dz)
        b = (x3[:, [2, 0, 1]] * self.scale[:, :, 0]).reshape(-1)
        Adata = A.T.ravel()  # dense CSC: column-major
        if self.solver is None:
            self.A.data[:] = Adata
            self.P.data[:] = Pdata
            self.solver = clarabel.DefaultSolver(self.P, qv, self.A, b, self.cones, self.settings)
        else:
            self.solver.update(P=Pdata, q=qv, A=Adata, b=b)
        sol = self.solver.solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        x = x0 + V @ np.asarray(sol.x)
        tau = H @ x
        if (tau < d["lo"]).any() or (tau > d["hi"]).any() or x[2::3].min() < self.f_min:
            self.violations += 1
        return x


class RawClarabelProblem6:
    """The fast ForceProgram's formulation in Clarabel's own form, built once, data updated.

    min x^T (H^T H) x s.t. [G; V_PI^T] x = [-w; 0] (zero cone), (mu n_i, t1_i, t2_i) in SOC(3);
    the guard rows (torque limits, n_i >= f_min) checked afterwards (as the fast program does).
    Fixed sparsity: G and V_PI^T dense, P on the union pattern of H^T H over the run.
    """

    def __init__(self, n, q, r, mu_design, f_min, settings, H_pattern):
        m = 3 * n
        self.m, self.r = m, r
        rows = 6 + r
        dense = np.ones((rows, m), dtype=bool)
        blocks = [dense]
        vals = [np.zeros((rows, m))]
        b = [np.zeros(rows)]
        cones = [clarabel.ZeroConeT(rows)]
        self.f_min = f_min
        for i in range(n):
            Ac = np.zeros((3, m))
            Ac[0, 3 * i + 2], Ac[1, 3 * i], Ac[2, 3 * i + 1] = -mu_design[i], -1.0, -1.0
            blocks.append(Ac != 0)
            vals.append(Ac)
            b.append(np.zeros(3))
            cones.append(clarabel.SecondOrderConeT(3))
        mask, A0 = np.vstack(blocks), np.vstack(vals)
        cols, rws = np.nonzero(mask.T)  # column-major = CSC order
        self.A = sp.csc_matrix((A0[rws, cols], (rws, cols)), shape=mask.shape)
        self.A.sort_indices()
        # positions in A.data of the [G; V^T] entries, row-major over the (rows, m) block
        pos = np.full(mask.shape, -1)
        pos[rws, cols] = np.arange(rws.size)
        self.eq_pos = pos[:rows].ravel()
        P_mask = np.triu(H_pattern.T.astype(float) @ H_pattern.astype(float) > 0)
        pc, pr = np.nonzero(P_mask.T)
        self.P_rows, self.P_cols = pr, pc
        self.P = sp.csc_matrix((np.zeros(pr.size), (pr, pc)), shape=(m, m))
        self.P.sort_indices()
        self.b = np.concatenate(b)
        self.settings = clarabel_settings(settings)
        self.cones = cones
        self.solver = None
        self.Adata = self.A.data.copy()
        self.violations = 0

    def solve(self, d):
        G, H, w, V = d["G"], d["H"], d["w"], d["V"]
        self.Adata[self.eq_pos] = np.vstack([G, V.T]).ravel()
        Pdata = 2.0 * (H.T @ H)[self.P_rows, self.P_cols]
        self.b[:6] = -w
        if self.solver is None:
            self.A.data[:] = self.Adata
            self.P.data[:] = Pdata
            self.solver = clarabel.DefaultSolver(self.P, np.zeros(self.m), self.A, self.b, self.cones, self.settings)
        else:
            self.solver.update(P=Pdata, A=self.Adata, b=self.b)
        sol = self.solver.solve()
        if str(sol.status) not in ("Solved", "AlmostSolved"):
            return None
        x = np.asarray(sol.x)
        tau = H @ x
        if (tau < d["lo"]).any() or (tau > d["hi"]).any() or x[2::3].min() < self.f_min:
            self.violations += 1
        return x


