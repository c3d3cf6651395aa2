"""The exact second-order data of the Heun NLP (`pmp_shoot.direct.nlp`), assembled cell by cell.

The NLP is separable: cell k couples only z_k = (x_k, u_k[, u_{k+1}][, h_k]) through its defect
x_{k+1} - Phi(z_k) and its running cost ell(z_k); the terminal cost g and manifold psi touch x_N
alone; the smoothing term is a constant quadratic form in U; the step equalities h_{k+1} = h_k
are linear.  So the Hessian of the Lagrangian

    sigma (sum_k ell(z_k) + g(x_N) + smoothing) + sum_k mu_k . (x_{k+1} - Phi(z_k)) + nu . psi(x_N)

is a sum of small dense blocks, one per cell (the Hessian in z_k of sigma ell - mu_k . Phi, a
casadi SX function of the problem's own expressions, mapped over the N cells), and the
constraint Jacobian likewise (-dPhi/dz_k, identities, +-1 and dpsi/dx_N).  Each is put in place
by one constant sparse matrix (block values -> the nonzeros of the global matrix, adding where
blocks overlap: u_{k+1} is shared by cells k and k+1 with nodal controls).

casadi's own derivatives of the same NLP (an MX graph of the mapped step) give the same matrices
(tests/test_direct.py compares them entry by entry) but cost 3-5 times more per evaluation: the
vehicle at N = 10^4, 130 ms for the Hessian against 28 ms here, and IPOPT evaluates both once per
iteration.  ``expand`` (casadi's MX -> SX) is as fast to evaluate but takes 16 s to set up at
N = 10^4; these take 0.5 s.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .heun import HeunFunctions


@dataclass(frozen=True)
class NLPLayout:
    """Where the NLP's variables and constraints live (`pmp_shoot.direct.nlp`).

    x = [vec(X) (n x (N+1), column-major), vec(U) (m x nU), h (N steps, free t_f only)];
    g = [vec(defects) (n x N), h_{k+1} - h_k (N - 1, free t_f with N > 1), psi(x_N) (r)].
    """

    n: int
    m: int
    N: int
    nodal: int
    tf_free: bool
    r: int

    @property
    def nU(self) -> int:
        return self.N + self.nodal

    @property
    def nX(self) -> int:
        return self.n * (self.N + 1)

    @property
    def nx(self) -> int:
        return self.nX + self.m * self.nU + (self.N if self.tf_free else 0)

    @property
    def n_step_rows(self) -> int:
        return self.N - 1 if self.tf_free and self.N > 1 else 0

    @property
    def ng(self) -> int:
        return self.n * self.N + self.n_step_rows + self.r

    def cell_columns(self) -> np.ndarray:
        """(N, len(z)) the global index of every entry of z_k, cell by cell."""
        n, m, N = self.n, self.m, self.N
        k = np.arange(N)[:, None]
        cols = [k * n + np.arange(n), self.nX + k * m + np.arange(m)]
        if self.nodal:
            cols.append(self.nX + (k + 1) * m + np.arange(m))
        if self.tf_free:
            cols.append(self.nX + m * self.nU + k)
        return np.hstack(cols)


def _cell_inputs(fns: HeunFunctions, nodal: int, tf_free: bool, h_fixed: float | None):
    """One cell in SX: (z, the symbols that make it up -- x, u0[, u1][, h] -- as a cell function's
    inputs, x_next = Phi(z), ell(z)); with a fixed t_f, h is the number ``h_fixed``, not a symbol."""
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    n, m = fns.n, fns.m
    x, u0, u1 = ca.SX.sym("x", n), ca.SX.sym("u0", m), ca.SX.sym("u1", m)
    h = ca.SX.sym("h") if tf_free else ca.SX(float(h_fixed))
    if nodal:
        x_next, ell = fns.step_nodal(x, u0, u1, h)
    else:
        x_next, ell = fns.step(x, u0, h)
    z = [x, u0] + ([u1] if nodal else []) + ([h] if tf_free else [])
    return ca.vertcat(*z), z, x_next, ell


def _nonzeros(ca: Any, M) -> tuple[Any, np.ndarray, np.ndarray]:
    """(the structural nonzeros of the SX matrix M as a column, their rows, their columns)."""
    rows, cols = M.sparsity().get_triplet()
    vals = ca.vertcat(*[M[i, j] for i, j in zip(rows, cols)]) if rows else ca.SX(0, 1)
    return vals, np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)


def _place(ca: Any, shape: tuple[int, int], rows: np.ndarray, cols: np.ndarray, sources: np.ndarray,
           values) -> Any:
    """The MX matrix of ``shape`` whose entry (rows[j], cols[j]) adds values[sources[j]]."""
    import scipy.sparse as sps

    nrow, ncol = shape
    key = cols.astype(np.int64) * nrow + rows
    unique, position = np.unique(key, return_inverse=True)
    A = sps.csc_matrix((np.ones(len(sources)), (position, sources)), shape=(len(unique), values.size1()))
    A.sort_indices()
    gather = ca.DM(ca.Sparsity(A.shape[0], A.shape[1], A.indptr.tolist(), A.indices.tolist()), A.data)
    colind = np.searchsorted(unique // nrow, np.arange(ncol + 1))
    pattern = ca.Sparsity(nrow, ncol, colind.tolist(), (unique % nrow).tolist())
    return ca.MX(pattern, ca.mtimes(gather, values))


def _cell_arguments(ca: Any, lay: NLPLayout, X, U, H) -> list:
    """The mapped cell function's arguments from the NLP's symbols X, U (and steps H)."""
    N = lay.N
    args = [X[:, :-1], U[:, :N]] + ([U[:, 1:]] if lay.nodal else [])
    return args + ([H] if lay.tf_free else [])


def lagrangian_hessian(fns: HeunFunctions, lay: NLPLayout, x, X, U, H, *, smoothing_weights: np.ndarray | None,
                       h_fixed: float | None) -> Any:
    """casadi Function (x, p, lam_f, lam_g) -> the upper triangle of the Hessian of the Lagrangian
    (module docstring), for IPOPT's ``hess_lag``.

    ``x``: the NLP's variable vector (vertcat of the symbols X, U and, free t_f, the steps H);
    ``smoothing_weights``: c_i of the smoothing term sum_i c_i sum_k (u_{k+1,i} - u_{k,i})^2, or None.
    """
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    n, N = lay.n, lay.N
    z, zin, x_next, ell = _cell_inputs(fns, lay.nodal, lay.tf_free, h_fixed)
    mu, sigma = ca.SX.sym("mu", n), ca.SX.sym("sigma")
    block = ca.triu(ca.hessian(sigma * ell - ca.dot(mu, x_next), z)[0])
    vals, lr, lc = _nonzeros(ca, ca.cse(block))
    cell = ca.Function("cell_hessian", zin + [mu, sigma], [vals])
    lam_f = ca.MX.sym("lam_f")
    lam_g = ca.MX.sym("lam_g", lay.ng)
    mus = ca.reshape(lam_g[:n * N], n, N)
    values = [ca.vec(cell.map(N)(*_cell_arguments(ca, lay, X, U, H), mus, ca.repmat(lam_f, 1, N)))]
    G = lay.cell_columns()
    gr, gc = G[:, lr], G[:, lc]
    rows, cols = [np.minimum(gr, gc).ravel()], [np.maximum(gr, gc).ravel()]
    sources = [np.arange(N * len(lr))]
    count = N * len(lr)
    # the terminal cost and manifold on x_N
    xN, s, nu = ca.SX.sym("xN", n), ca.SX.sym("s"), ca.SX.sym("nu", lay.r)
    end = s * fns.mayer(xN) + (ca.dot(nu, fns.manifold(xN)) if lay.r else 0)
    evals, er, ec = _nonzeros(ca, ca.triu(ca.hessian(end, xN)[0]))
    if er.size:
        terminal = ca.Function("terminal_hessian", [xN, s, nu], [evals])
        values.append(terminal(X[:, -1], lam_f, lam_g[lay.ng - lay.r:]))
        rows.append(N * n + er)
        cols.append(N * n + ec)
        sources.append(count + np.arange(er.size))
        count += er.size
    # the smoothing term: 2 c_i (1, 2, ..., 2, 1) on the diagonal of u_i, -2 c_i beside it
    if smoothing_weights is not None and lay.nU > 1:
        j = np.arange(lay.nU)
        ends = np.where((j == 0) | (j == lay.nU - 1), 1.0, 2.0)
        sr, sc, sv = [], [], []
        for i, c in enumerate(np.asarray(smoothing_weights, float)):
            idx = lay.nX + j * lay.m + i
            sr += [idx, idx[:-1]]
            sc += [idx, idx[1:]]
            sv += [2 * c * ends, np.full(lay.nU - 1, -2 * c)]
        sv = np.concatenate(sv)
        values.append(lam_f * ca.DM(sv))
        rows.append(np.concatenate(sr))
        cols.append(np.concatenate(sc))
        sources.append(count + np.arange(sv.size))
    hess = _place(ca, (lay.nx, lay.nx), np.concatenate(rows), np.concatenate(cols), np.concatenate(sources),
                  ca.vertcat(*values))
    return ca.Function("hess_lag", [x, ca.MX.sym("p", 0), lam_f, lam_g], [hess],
                       ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])


def constraint_jacobian(fns: HeunFunctions, lay: NLPLayout, x, X, U, H, g, *, h_fixed: float | None) -> Any:
    """casadi Function (x, p) -> (g, dg/dx) for IPOPT's ``jac_g``: per cell -dPhi/dz_k and the
    identity in x_{k+1}, the +-1 of the step equalities, dpsi/dx_N."""
    import casadi as ca  # optional heavy dependency: only the direct method needs it

    n, N = lay.n, lay.N
    z, zin, x_next, _ = _cell_inputs(fns, lay.nodal, lay.tf_free, h_fixed)
    vals, lr, lc = _nonzeros(ca, ca.cse(-ca.jacobian(x_next, z)))
    cell = ca.Function("cell_jacobian", zin, [vals])
    values = [ca.vec(cell.map(N)(*_cell_arguments(ca, lay, X, U, H)))]
    G = lay.cell_columns()
    k = np.arange(N)[:, None]
    rows, cols = [(k * n + lr).ravel()], [G[:, lc].ravel()]
    sources = [np.arange(N * len(lr))]
    count = N * len(lr)
    constants = [np.ones(n * N)]                               # + x_{k+1}
    rows.append(np.arange(n * N))
    cols.append(np.arange(n, n * (N + 1)))
    if lay.n_step_rows:
        base, hcol = n * N, lay.nX + lay.m * lay.nU
        step = np.arange(N - 1)
        rows += [base + step, base + step]
        cols += [hcol + step + 1, hcol + step]
        constants += [np.ones(N - 1), -np.ones(N - 1)]
    constants = np.concatenate(constants)
    values.append(ca.DM(constants))
    sources.append(count + np.arange(constants.size))
    count += constants.size
    if lay.r:
        xN = ca.SX.sym("xN", n)
        pvals, pr, pc = _nonzeros(ca, ca.jacobian(fns.manifold(xN), xN))
        if pr.size:
            values.append(ca.Function("manifold_jacobian", [xN], [pvals])(X[:, -1]))
            rows.append(lay.ng - lay.r + pr)
            cols.append(n * N + pc)
            sources.append(count + np.arange(pr.size))
    jac = _place(ca, (lay.ng, lay.nx), np.concatenate(rows), np.concatenate(cols), np.concatenate(sources),
                 ca.vertcat(*values))
    return ca.Function("jac_g", [x, ca.MX.sym("p", 0)], [g, jac], ["x", "p"], ["g", "jac_g_x"])
