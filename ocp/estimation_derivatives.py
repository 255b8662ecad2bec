"""Exact derivatives of the estimation NLP, block by block, and the factorisation of its KKT
matrix for the covariance and the score test."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.derivatives import _assemble, _scatter
from ocp.estimation_transcription import EstimationTranscription
from ocp.jit import compiled_all


def _factor(K: ca.DM) -> ca.Linsol:
    """Sparse QR factorisation of a KKT matrix (CasADi's MUMPS interface returns the right-hand
    side unchanged on these matrices without an error, so it is not used)."""
    lin = ca.Linsol("kkt", "qr", K.sparsity())
    lin.sfact(K)
    lin.nfact(K)
    return lin


class _KKT:
    """Solves ``[[H, A^T], [A, 0]] [x; y] = [b; c]`` over the variables not held (``held``:
    equal bounds, left out, x = 0 there), with the parameters ``dense`` (which touch every
    interval: dense rows and columns that make a sparse factorisation fill in) eliminated by
    their Schur complement: the banded rest is factorised once by sparse QR, the parameter
    block is a small dense system."""

    def __init__(self, H: ca.DM, A: ca.DM, held: np.ndarray, dense: np.ndarray):
        self.n, self.held, self.m = H.shape[0], held, A.shape[0]
        keep = np.flatnonzero(~held)
        dense = np.array([i for i in dense if not held[i]], dtype=int)
        self.D = dense
        self.W = np.setdiff1d(keep, dense)
        W, D = self.W.tolist(), self.D.tolist()
        K = ca.blockcat([[H[W, W], A[:, W].T], [A[:, W], ca.DM(self.m, self.m)]])
        try:
            self.lin = _factor(K)
        except RuntimeError:
            # A direction no datum and no constraint determines (e.g. the first node's state
            # against the first interval's input when neither is measured there): regularise
            # it slightly, as IPOPT's inertia correction does.
            delta = 1e-9 * float(np.max(np.abs(np.array(ca.diag(H)))))
            d = np.concatenate([np.full(len(W), delta), np.full(self.m, -delta)])
            K = K + ca.DM(ca.Sparsity.diag(K.shape[0]), d)
            self.lin = _factor(K)
        self.K = K
        self.C = np.array(ca.densify(ca.vertcat(H[W, D], A[:, D]))) if D else \
            np.zeros((K.shape[0], 0))
        self.Z = self._inner(self.C)
        self.S = np.array(ca.densify(H[D, D])) - self.C.T @ self.Z if D else np.zeros((0, 0))

    def _inner(self, B: np.ndarray) -> np.ndarray:
        if B.shape[1] == 0:
            return B
        return np.array(self.lin.solve(self.K, ca.DM(B)))

    def solve(self, b: np.ndarray, c: np.ndarray | None = None, multipliers: bool = False):
        """``x`` (n x k; 0 at held variables) for right-hand sides ``b`` (n x k) and ``c``
        (m x k, default 0); with ``multipliers`` also ``y``."""
        b = np.asarray(b, float).reshape(self.n, -1)
        c = np.zeros((self.m, b.shape[1])) if c is None else np.asarray(c, float)
        rhs = np.vstack([b[self.W], c])
        y0 = self._inner(rhs)
        x = np.zeros_like(b)
        if len(self.D):
            xd = np.linalg.solve(self.S, b[self.D] - self.C.T @ y0)
            y0 = y0 - self.Z @ xd
            x[self.D] = xd
        x[self.W] = y0[:len(self.W)]
        return (x, y0[len(self.W):]) if multipliers else x


def _local_derivatives(tr: EstimationTranscription, hessian: str) -> dict:
    """Per-interval gradient, constraint Jacobian and Lagrangian Hessian over the interval's
    variables and the parameters it sees (the order of :meth:`EstimationTranscription._local_vars`)."""
    it = tr.interval
    x0, xc, u, zc, th, pf, h, y, wt, r = (it.sx_in(i) for i in range(10))
    w = ca.vertcat(x0, ca.vec(xc), u, ca.vec(zc), th)
    coll, xend, alg, con, res, reg = it(x0, xc, u, zc, th, pf, h, y, wt, r)
    c = ca.vertcat(ca.vec(coll), ca.vec(alg), ca.vec(con))
    cost = 0.5 * ca.sumsqr(res) + reg
    lam, sigma = ca.SX.sym("lam", c.numel()), ca.SX.sym("sigma")
    jres = ca.jacobian(res, w)
    if hessian == "exact":
        hess = ca.hessian(sigma * cost + ca.dot(lam, c), w)[0]
    else:
        hess = sigma * (ca.mtimes(jres.T, jres) + ca.hessian(reg, w)[0])
    args = [w, pf, h, y, wt, r]
    grad, jac, hess_fn, values = compiled_all([
        ca.Function("fit_grad_interval", args, [ca.gradient(cost, w)]),
        ca.Function("fit_jac_interval", args, [ca.jacobian(c, w)]),
        ca.Function(f"fit_hess_{hessian.replace('-', '_')}_interval", args + [lam, sigma],
                    [ca.triu(hess)]),
        it], [{}, {}, {}, {"enable_fd": True}])   # see ocp.derivatives.structured_derivatives
    return {"grad": grad, "jac": jac, "hess": hess_fn, "interval": values,
            "dxend": ca.evalf(ca.jacobian(xend, w)),
            "jres": ca.Function("fit_jres_interval", args, [jres]),
            "reg_hess": ca.Function("fit_reg_hess_interval", args,
                                    [ca.triu(ca.hessian(reg, w)[0])])}


def _continuity(tr: EstimationTranscription, s: int, cols: np.ndarray, dxend: ca.DM) -> tuple:
    """Triplets of the constant Jacobian of segment ``s``'s continuity rows."""
    ix, nx = tr.seg_index[s], tr.nx
    X, off = ix["blocks"]["X"], ix["rows"]["cont"]
    r_d, c_d = (np.array(a, dtype=int) for a in dxend.sparsity().get_triplet())
    v_d = -np.array(dxend.nonzeros())
    rows, cc, vals = [], [], []
    for k in range(ix["N"]):
        rows += [off + k * nx + np.arange(nx), off + k * nx + r_d]
        cc += [X[:, k + 1], cols[k][c_d]]
        vals += [np.ones(nx), v_d]
    return np.concatenate(rows), np.concatenate(cc), np.concatenate(vals)


def estimation_derivatives(tr: EstimationTranscription, hessian: str | None = None) -> dict:
    """``grad_f``, ``jac_g`` and ``hess_lag`` Functions of the fit NLP from per-interval blocks
    (parameter rows and columns summed over intervals)."""
    hessian = hessian or tr.problem.hessian
    loc = _local_derivatives(tr, hessian)
    g_fast, f_fast, _ = tr.expressions(loc["interval"])
    V, lam_f, lam_g = tr.V, ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tr.n_con)
    jt, jnz, ht, hnz, gt, gnz = [], [], [], [], [], []
    for s, ix in enumerate(tr.seg_index):
        N, cols, rows, inp = ix["N"], tr._local_vars(s), tr._local_rows(s), tr.inputs[s]
        W = ca.reshape(V[cols.ravel().tolist()], cols.shape[1], N)
        a = [W, inp["pf"], inp["h"], inp["y"], inp["wt"], inp["r"]]
        jt.append(_scatter(loc["jac"].sparsity_out(0), rows, cols))
        jnz.append(loc["jac"].map(N)(*a).nz[:])
        lr, lc, lv = _continuity(tr, s, cols, loc["dxend"])
        jt.append((lr, lc))
        jnz.append(ca.DM(lv))
        lam = ca.reshape(lam_g[rows.ravel().tolist()], rows.shape[1], N)
        hr, hc = _scatter(loc["hess"].sparsity_out(0), cols, cols)
        ht.append((np.minimum(hr, hc), np.maximum(hr, hc)))
        hnz.append(loc["hess"].map(N)(*a, lam, ca.repmat(lam_f, 1, N)).nz[:])
        gt.append(cols.ravel())
        gnz.append(ca.vec(loc["grad"].map(N)(*a)))
    sp_j, sum_j = _assemble((tr.n_con, tr.n_var), jt)
    jac = ca.Function("fit_jac_g", [V, ca.MX.sym("p", 0)],
                      [g_fast, ca.MX(sp_j, sum_j(ca.vertcat(*jnz)))], ["x", "p"],
                      ["g", "jac_g_x"])
    sp_h, sum_h = _assemble((tr.n_var, tr.n_var), ht, add=True)
    hess_l = ca.MX(sp_h, sum_h(ca.vertcat(*hnz)))
    rows = np.concatenate(gt)
    scatter = ca.DM(ca.Sparsity.triplet(tr.n_var, len(rows), rows.tolist(),
                                        list(range(len(rows)))), 1.0)
    grad_f = ca.densify(ca.mtimes(scatter, ca.vertcat(*gnz)))
    if len(tr.prior_index):            # the priors' gradient and (diagonal) Hessian
        pi, w2 = tr.prior_index.tolist(), tr.prior_weight**2
        pick = ca.DM(ca.Sparsity.triplet(tr.n_var, len(pi), pi, list(range(len(pi)))), 1.0)
        grad_f = grad_f + ca.mtimes(pick, w2 * (V[pi] - tr.prior_mean))
        hess_l = hess_l + lam_f * ca.DM(ca.Sparsity.triplet(tr.n_var, tr.n_var, pi, pi), w2)
    hess = ca.Function("fit_hess_l", [V, ca.MX.sym("p", 0), lam_f, lam_g], [hess_l],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    grad = ca.Function("fit_grad_f", [V, ca.MX.sym("p", 0)], [f_fast, grad_f], ["x", "p"],
                       ["f", "grad_f_x"])
    p0 = ca.MX.sym("p", 0)
    return {"jac_g": jac, "hess_lag": hess, "grad_f": grad, "_local": loc,
            "_f": ca.Function("fit_f", [V, p0], [f_fast]),
            "_g": ca.Function("fit_g", [V, p0], [g_fast])}
