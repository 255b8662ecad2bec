"""Exact first and second derivatives of the transcribed NLP, assembled interval by interval.

The Lagrangian of a collocation NLP is a sum over mesh intervals, and each interval's terms depend
only on that interval's variables (the states at its first node and collocation points, its
controls and algebraics; the continuity and periodicity constraints are linear).  So the Jacobian
of the constraints and the Hessian of the Lagrangian are block-sparse: one small dense-ish block
per interval.  We build the block of ONE interval symbolically in SX (exact, cheap to build), map
it over the mesh and scatter its nonzeros into the global sparse matrices.  This gives the same
exact Hessian as expanding the whole NLP into SX, but is built in a fraction of a second instead
of tens of seconds and evaluates faster (the approach of structure-exploiting OCP solvers; see
CasADi's ``map`` documentation and Betts, *Practical Methods for Optimal Control*, ch. 4.6).
"""

from __future__ import annotations

import hashlib
import inspect

import casadi as ca
import numpy as np

from ocp.jit import cached_or_compiled, compiled_all


def local_layout(tr) -> tuple[np.ndarray, np.ndarray]:
    """Global indices of each interval's variables (N x nw) and constraint rows (N x nc).

    Two intervals share a variable where the transcription's :attr:`shared_end` makes the
    last collocation state of one the first node state of the next."""
    N, d = tr.grid.n_intervals, len(tr.grid.tau)
    idx = tr.split(ca.DM(np.arange(tr.V.numel())))
    X, XC, U, ZC = (np.array(idx[k], dtype=int) for k in ("X", "XC", "U", "ZC"))
    var = [np.concatenate([X[:, k], XC[:, k * d:(k + 1) * d].ravel(order="F"), U[:, k],
                           ZC[:, k * d:(k + 1) * d].ravel(order="F")]) for k in range(N)]
    nx, nz, nh = tr.nx, tr.nz, tr.nh
    off_alg = nx * N * d + tr.n_constraint_rows["continuity"]
    off_con = off_alg + nz * N * d
    rows = [np.concatenate([k * d * nx + np.arange(nx * d), off_alg + k * d * nz + np.arange(nz * d),
                            off_con + k * d * nh + np.arange(nh * d)]) for k in range(N)]
    return np.array(var), np.array(rows)


def _local_functions(tr, interval: ca.Function) -> dict:
    """Per-interval cost gradient, constraint Jacobian and Lagrangian Hessian (SX, compiled),
    the compiled interval itself, and the continuity map."""
    nx, nu, nz, npar = tr.nx, tr.nu, tr.nz, tr.np
    d = len(tr.grid.tau)
    x0, xc, u = ca.SX.sym("x0", nx), ca.SX.sym("xc", nx, d), ca.SX.sym("u", nu)
    zc, w, h = ca.SX.sym("zc", nz, d), ca.SX.sym("w", npar, d), ca.SX.sym("h")
    r = ca.SX.sym("r", interval.size1_in(6))
    wl = ca.vertcat(x0, ca.vec(xc), u, ca.vec(zc))
    coll, xend, alg, con, cost = interval(x0, xc, u, zc, w, h, r)

    def make() -> list[ca.Function]:
        c = ca.vertcat(ca.vec(coll), ca.vec(alg), ca.vec(con))
        lam, sigma = ca.SX.sym("lam", c.numel()), ca.SX.sym("sigma")
        hess = ca.triu(ca.hessian(sigma * cost + ca.dot(lam, c), wl)[0])
        return [ca.Function("grad_interval", [wl, w, h, r], [ca.gradient(cost, wl)]),
                ca.Function("jac_interval", [wl, w, h, r], [ca.jacobian(c, wl)]),
                ca.Function("hess_interval", [wl, w, h, r, lam, sigma], [hess]),
                interval]
    names = ["grad_interval", "jac_interval", "hess_interval", interval.name()]
    options = [{}, {}, {}, {"enable_fd": True}]       # see structured_derivatives
    recipe = _recipe(interval)
    if recipe is None:
        grad, jac, hess, values = compiled_all(make(), options)
    else:
        grad, jac, hess, values = cached_or_compiled(
            names, [recipe + part for part in ("grad", "jac", "hess", "g")], make, options)
    return {
        "grad": grad, "jac": jac, "hess": hess, "interval": values,
        "dxend": ca.evalf(ca.jacobian(xend, wl)),     # constant: xend is linear in wl
    }


def _recipe(interval: ca.Function) -> str | None:
    """What the per-interval derivative blocks are made from: the interval Function and the
    code of :func:`_local_functions` that derives them (the compiled cache's key; an edit of
    that code keys anew).  None if the code cannot be read (then each block is keyed by its
    own serialized form)."""
    try:
        code = inspect.getsource(_local_functions)
    except (OSError, TypeError):
        return None
    return hashlib.sha256(interval.serialize().encode() + code.encode()).hexdigest()


def _scatter(block_sp: ca.Sparsity, rows: np.ndarray, cols: np.ndarray,
             upper: bool = False) -> tuple:
    """Global (row, col) of every nonzero of every interval's block, in mapped order;
    ``upper``: of a symmetric block stored as one triangle, mirrored into the upper one."""
    r, c = block_sp.get_triplet()
    r, c = np.array(r, dtype=int), np.array(c, dtype=int)
    gr, gc = rows[:, r].ravel(), cols[:, c].ravel()
    return (np.minimum(gr, gc), np.maximum(gr, gc)) if upper else (gr, gc)


# Above this many entries summing to one nonzero, :class:`Summation` sums by a sparse 0/1 matrix
# instead of gathers: a fit's global parameters appear in every interval's Hessian block (1 550
# terms on a 63 s log), and one gather per term cost 40 s of building (O(terms x nonzeros)).
MAX_GATHERS = 4


class Summation:
    """How stacked triplet values sum into the nonzeros of an assembled sparsity
    (:func:`_assemble`): the stacked entry ``order[i]`` goes to nonzero ``target[i]``."""

    def __init__(self, target: np.ndarray, order: np.ndarray, nnz: int):
        self.target, self.order, self.nnz = target, order, nnz
        self.size = len(order)
        first = np.ones(len(target), dtype=bool)
        first[1:] = target[1:] != target[:-1]
        self.rank = np.arange(len(target)) - np.flatnonzero(first)[target]   # place in its sum
        self.terms = int(self.rank.max(initial=0)) + 1

    @property
    def permutation(self) -> np.ndarray:
        """The stacked position of every nonzero (one entry each: no overlaps)."""
        if self.terms != 1:
            raise RuntimeError("overlapping derivative blocks have no permutation")
        return self.order

    def __call__(self, stacked):
        """The assembled nonzeros of ``stacked`` (MX or DM column): a gather per term, or one
        sparse product when more than :data:`MAX_GATHERS` entries share a nonzero."""
        if self.terms > MAX_GATHERS:
            S = ca.DM(ca.Sparsity.triplet(self.nnz, self.size, self.target.tolist(),
                                          self.order.tolist()), 1.0)
            return ca.mtimes(S, stacked)
        ext = ca.vertcat(stacked, 0)
        out = None
        for j in range(self.terms):
            term = np.full(self.nnz, self.size)         # one past the end: the appended zero
            term[self.target[self.rank == j]] = self.order[self.rank == j]
            out = ext[term.tolist()] if out is None else out + ext[term.tolist()]
        return out


def _assemble(shape: tuple, parts: list[tuple], add: bool = False
              ) -> tuple[ca.Sparsity, Summation]:
    """Sparsity of the sum of triplet parts and the :class:`Summation` of their stacked values
    into its nonzeros.  Overlaps (two intervals sharing a variable) are summed if ``add``, else
    an error."""
    rows = np.concatenate([p[0] for p in parts])
    cols = np.concatenate([p[1] for p in parts])
    perm = np.lexsort((rows, cols))
    r, c = rows[perm], cols[perm]
    new = np.ones(len(r), dtype=bool)
    new[1:] = (r[1:] != r[:-1]) | (c[1:] != c[:-1])
    if not new.all() and not add:
        raise RuntimeError("overlapping derivative blocks: the transcription layout changed")
    sp = ca.Sparsity.triplet(shape[0], shape[1], r[new].tolist(), c[new].tolist())
    return sp, Summation(np.cumsum(new) - 1, perm, sp.nnz())


def _linear_jacobian(tr, var: np.ndarray, dxend: ca.DM) -> tuple:
    """Triplets of the constant Jacobian of continuity and periodicity rows."""
    N, nx = tr.grid.n_intervals, tr.nx
    idx = tr.split(ca.DM(np.arange(tr.V.numel())))
    X = np.array(idx["X"], dtype=int)
    off = nx * N * len(tr.grid.tau)
    r_d, c_d = (np.array(a, dtype=int) for a in dxend.sparsity().get_triplet())
    v_d = -np.array(dxend.nonzeros())
    rows, cols, vals = [np.zeros(0, int)], [np.zeros(0, int)], [np.zeros(0)]
    for k in range(N) if not tr.shared_end else ():       # shared: no continuity rows
        rows += [off + k * nx + np.arange(nx), off + k * nx + r_d]
        cols += [X[:, k + 1], var[k][c_d]]
        vals += [np.ones(nx), v_d]
    off_per = tr.g.numel() - len(tr.problem.periodic)
    for j, name in enumerate(tr.problem.periodic):
        i = tr.problem.model.index("states", name)
        rows.append(np.array([off_per + j, off_per + j]))
        cols.append(np.array([X[i, -1], X[i, 0]]))
        vals.append(np.array([1.0, -1.0]))
    return np.concatenate(rows), np.concatenate(cols), np.concatenate(vals)


# The keys of :func:`structured_derivatives` that are ``ca.nlpsol`` options.
NLPSOL_OPTIONS = ("jac_g", "hess_lag", "grad_f")


def structured_derivatives(tr, interval: ca.Function) -> dict[str, ca.Function]:
    """``jac_g``, ``hess_lag`` and ``grad_f`` Functions for ``ca.nlpsol`` (:data:`NLPSOL_OPTIONS`)
    built from per-interval blocks, and ``g``: the constraints ``g(x, p)`` evaluated with the
    compiled ``interval`` (the NLP's ``g`` for ``nlpsol``: skid-pad, 60 intervals, 3.6 ms per
    evaluation in CasADi's virtual machine, about ten times less compiled).

    ``nlpsol`` builds (but, with ``calc_lam_x`` and ``calc_lam_p`` off, never calls) a gradient
    of ``g``; compiled code has none, so the compiled ``interval`` may be differentiated by
    finite differences (``enable_fd``) to let it build.  Every derivative IPOPT uses is one of
    the exact ones here.
    """
    N = tr.grid.n_intervals
    var, rows = local_layout(tr)
    loc = _local_functions(tr, interval)
    V, P = tr.V, tr.P
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", tr.g.numel())
    wl = ca.reshape(V[var.ravel().tolist()], var.shape[1], N)
    W, h = tr._stage_matrix(), ca.DM(np.diff(tr.grid.mesh)).T
    r = ca.repmat(tr.weights, 1, N)

    jmap = loc["jac"].map(N)(wl, W, h, r)
    lin_r, lin_c, lin_v = _linear_jacobian(tr, var, loc["dxend"])
    jr, jc = _scatter(loc["jac"].sparsity_out(0), rows, var)
    sp_j, sum_j = _assemble((tr.g.numel(), V.numel()), [(jr, jc), (lin_r, lin_c)])
    jnz = sum_j(ca.vertcat(jmap.nz[:], ca.DM(lin_v)))
    g = tr.constraints(loc["interval"])
    jac = ca.Function("nlp_jac_g", [V, P], [g, ca.MX(sp_j, jnz)], ["x", "p"], ["g", "jac_g_x"])

    lam_loc = ca.reshape(lam_g[rows.ravel().tolist()], rows.shape[1], N)
    hmap = loc["hess"].map(N)(wl, W, h, r, lam_loc, ca.repmat(lam_f, 1, N))
    hr, hc = _scatter(loc["hess"].sparsity_out(0), var, var, upper=True)
    sp_h, sum_h = _assemble((V.numel(), V.numel()), [(hr, hc)], add=True)
    hess = ca.Function("nlp_hess_l", [V, P, lam_f, lam_g], [ca.MX(sp_h, sum_h(hmap.nz[:]))],
                       ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    return {"jac_g": jac, "hess_lag": hess,
            "grad_f": _gradient(tr, loc["grad"], var, wl, W, h, r),
            "g": ca.Function("nlp_g", [V, P], [g], ["x", "p"], ["g"])}


def _gradient(tr, grad: ca.Function, var: np.ndarray, wl, W, h, r) -> ca.Function:
    """``grad_f``: the objective's linear part plus the scattered per-interval cost gradients."""
    N, nV = tr.grid.n_intervals, tr.V.numel()
    X = np.array(tr.split(ca.DM(np.arange(nV)))["X"], dtype=int)
    io, c = tr.objective_index, tr.objective_node_weights
    nodes = np.flatnonzero(c)
    rows = np.concatenate([var.ravel(), X[io, nodes]]).tolist()
    scatter = ca.DM(ca.Sparsity.triplet(nV, len(rows), rows, list(range(len(rows)))), 1.0)
    values = ca.vertcat(ca.vec(grad.map(N)(wl, W, h, r)), ca.DM(c[nodes] * tr.objective_scale))
    g = ca.densify(ca.mtimes(scatter, values))     # sums where rows repeat
    return ca.Function("nlp_grad_f", [tr.V, tr.P], [tr.f, g], ["x", "p"], ["f", "grad_f_x"])
