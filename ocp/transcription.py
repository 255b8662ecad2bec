"""Direct collocation of an optimal control problem on a mesh of the independent variable.

Each mesh interval ``[s_k, s_k+1]`` carries a Lagrange polynomial of degree ``d`` through the state
at ``s_k`` and at ``d`` collocation points (Radau IIA or Gauss-Legendre roots, coefficients from
``ca.collocation_coeff``); the model's derivative is enforced at the collocation points, its
algebraic equations and path constraints there too, controls are constant over an interval.  All
decision variables are scaled to order one with the model's declared scales.  The per-interval
equations are one SX Function mapped over the mesh, so the expanded NLP has an exact, sparse
Hessian (the recipe of CasADi's ``direct_collocation.py`` example and of the fast public min-time
solvers).  This module never imports ``vehicle``: it works on any :class:`ocp.model.Model`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from ocp.model import Model

Bound = float | Callable[[np.ndarray], np.ndarray]


@dataclass
class Problem:
    """A minimum-``objective`` problem for ``model`` over ``mesh``.

    Parameters
    ----------
    model : Model
        Model whose independent variable is sampled by ``mesh``.
    mesh : numpy.ndarray
        Interval boundaries, strictly increasing (N + 1 values for N intervals).
    objective : str
        State whose increase over the mesh is minimised (``'t'``: elapsed time).
    stage : dict
        Stage parameter name -> function of the independent variable giving its values.
    bounds : dict
        Variable name -> (lb, ub), each a number or a function of the independent variable;
        overrides the declared bounds.
    initial, final : dict
        State name -> value fixed at the first / last mesh node.
    periodic : tuple of str
        States whose last value must equal their first.
    regularisation : dict
        Control name -> weight ``w`` [objective unit]: adds ``w * mean((u / scale)^2)``.
    lagrange : dict
        Output name -> weight ``w`` [objective unit per output unit]: adds ``w * mean(output)``
        (the mean over the independent variable, by the collocation quadrature).
    guess : callable
        Function of an array of the independent variable returning a dict of physical values of
        states, controls and algebraics (missing names start at zero).
    degree, scheme : int, str
        Collocation degree and ``'radau'`` or ``'legendre'``.
    """

    model: Model
    mesh: np.ndarray
    objective: str = "t"
    stage: dict[str, Callable[[np.ndarray], np.ndarray]] = field(default_factory=dict)
    bounds: dict[str, tuple[Bound, Bound]] = field(default_factory=dict)
    initial: dict[str, float] = field(default_factory=dict)
    final: dict[str, float] = field(default_factory=dict)
    periodic: tuple[str, ...] = ()
    regularisation: dict[str, float] = field(default_factory=dict)
    lagrange: dict[str, float] = field(default_factory=dict)
    guess: Callable[[np.ndarray], dict[str, np.ndarray]] | None = None
    degree: int = 3
    scheme: str = "radau"
    objective_weight: Callable[[np.ndarray], np.ndarray] | None = None


@dataclass
class Grid:
    """Where the variables live: mesh nodes and collocation points."""

    mesh: np.ndarray        # (N+1,) interval boundaries
    tau: np.ndarray         # (d,) collocation points in [0, 1]
    colloc: np.ndarray      # (N, d) independent variable at the collocation points

    @property
    def n_intervals(self) -> int:
        """Number of mesh intervals N."""
        return len(self.mesh) - 1


def make_grid(mesh: np.ndarray, degree: int, scheme: str) -> Grid:
    """Collocation points of every interval of ``mesh``."""
    mesh = np.asarray(mesh, dtype=float)
    if mesh.ndim != 1 or len(mesh) < 2 or np.any(np.diff(mesh) <= 0):
        raise ValueError("mesh must be a strictly increasing 1-D array of at least two values")
    tau = np.array(ca.collocation_points(degree, scheme))
    h = np.diff(mesh)
    return Grid(mesh, tau, mesh[:-1, None] + h[:, None] * tau[None, :])


def _scales(vars_) -> np.ndarray:
    return np.array([v.scale for v in vars_], dtype=float)


def interval_function(model: Model, tau: np.ndarray,
                      lagrange: tuple[str, ...] = ()) -> ca.Function:
    """The equations of one mesh interval in scaled variables, as an SX Function.

    Inputs ``x0`` (nx), ``xc`` (nx x d), ``u`` (nu), ``zc`` (nz x d), ``p`` (np, physical),
    ``w`` (np x d: parameter values per collocation point, physical), ``h`` (interval length),
    ``r`` (nu + len(lagrange): weights of the squared scaled controls and of the ``lagrange``
    outputs, already divided by the mesh length).  The weights are an input, not constants, so
    the Function -- and its compiled derivatives -- do not change with the event.
    Outputs ``coll`` (nx x d collocation residuals / state scale), ``xend`` (scaled state at the
    interval's end), ``alg`` (nz x d residuals / residual scale), ``con`` (nh x d constraint values
    / scale) and ``reg`` (the interval's regularisation cost).
    """
    nx, nu, nz = len(model.states), len(model.controls), len(model.algebraics)
    npar, d = len(model.parameters), len(tau)
    sx, su, sz = _scales(model.states), _scales(model.controls), _scales(model.algebraics)
    sres = np.array([c.scale for c in model.residuals]) if nz else np.zeros(0)
    scon = np.array([c.scale for c in model.constraints]) if model.constraints else np.zeros(0)
    C, D, B = (np.array(a) for a in ca.collocation_coeff(list(tau)))

    x0, xc = ca.SX.sym("x0", nx), ca.SX.sym("xc", nx, d)
    u, zc = ca.SX.sym("u", nu), ca.SX.sym("zc", nz, d)
    w, h = ca.SX.sym("w", npar, d), ca.SX.sym("h")
    r = ca.SX.sym("r", nu + len(lagrange))
    reg, wts = r[:nu], r[nu:]
    xall = ca.horzcat(x0, xc)                            # scaled, nx x (d+1)
    up = u * su
    coll, alg, con, cost = [], [], [], 0
    out_names = model.outputs.name_out()
    lagrange = {out_names.index(k): wts[i] for i, k in enumerate(lagrange)}
    for j in range(d):
        xj, zj = xc[:, j] * sx, zc[:, j] * sz
        if lagrange:
            outs = model.outputs(xj, up, zj, w[:, j])
            cost += B[j] * h * sum(wt * outs[i] for i, wt in lagrange.items())
        dx = ca.mtimes(xall, C[:, j]) * sx               # h * dx/ds at tau_j, physical
        coll.append((dx - h * model.f(xj, up, zj, w[:, j])) / sx)
        if nz:
            alg.append(model.g(xj, up, zj, w[:, j]) / sres)
        if len(scon):
            con.append(model.h(xj, up, zj, w[:, j]) / scon)
        cost += B[j] * h * ca.sum1(reg * u ** 2)
    xend = ca.mtimes(xall, D)
    outs = [ca.horzcat(*coll), xend, ca.horzcat(*alg) if nz else ca.SX(0, d),
            ca.horzcat(*con) if len(scon) else ca.SX(0, d), cost]
    return ca.Function("interval", [x0, xc, u, zc, w, h, r], outs,
                       ["x0", "xc", "u", "zc", "w", "h", "r"],
                       ["coll", "xend", "alg", "con", "reg"])


class Transcription:
    """The NLP of a :class:`Problem`: decision variables, constraints, bounds, initial guess.

    Blocks (all scaled): states at the mesh nodes ``X`` (nx x N+1), states at the collocation
    points ``XC`` (nx x N d), controls ``U`` (nu x N), algebraics ``ZC`` (nz x N d).
    The NLP parameter is the model's physical parameter vector (stage parameters excluded from its
    effect: they are set per collocation point from ``problem.stage``).

    ``shared_end`` (default: whenever the scheme's last collocation point is the interval's end,
    as Radau's is): the state at an interval's last collocation point IS the state at the next
    mesh node, one decision variable, so the continuity rows ``X_k+1 = xend_k`` and their
    variables are not in the NLP (Radau IIA's stage value at ``tau = 1`` is the step's result;
    Hairer & Wanner, *Solving ODEs II*, IV.5).  The skid-pad NLP loses a fifth of its variables
    and an eighth of its rows; :meth:`split` still gives the full ``XC`` block (its last column
    of each interval read from ``X``), so nothing outside the layout sees the difference.
    ``False`` keeps them apart (fatrop's stage structure needs the gap rows).
    """

    def __init__(self, problem: Problem, shared_end: bool | None = None):
        self.problem = pb = problem
        m = pb.model
        self.grid = make_grid(pb.mesh, pb.degree, pb.scheme)
        self.nx, self.nu, self.nz = len(m.states), len(m.controls), len(m.algebraics)
        self.np = len(m.parameters)
        self.nh = len(m.constraints)
        N, d = self.grid.n_intervals, len(self.grid.tau)
        at_end = bool(self.grid.tau[-1] == 1.0)
        if shared_end and not at_end:
            raise ValueError(f"shared_end needs a scheme whose last collocation point is the "
                             f"interval's end ('radau'), not {pb.scheme!r}")
        self.shared_end = at_end if shared_end is None else bool(shared_end)
        self.shapes = {"X": (self.nx, N + 1), "XC": (self.nx, N * d), "U": (self.nu, N),
                       "ZC": (self.nz, N * d)}
        self.index = self._layout()
        self.V = ca.MX.sym("V", 1 + max(int(a.max(initial=-1)) for a in self.index.values()))
        self.P = ca.MX.sym("P", self.np)
        self._check_problem()
        self._build()

    # -- layout -------------------------------------------------------------------------------
    def _layout(self) -> dict[str, np.ndarray]:
        """Index into the decision vector of every entry of every block (shape :attr:`shapes`).

        Stored in order ``X``, ``XC``, ``U``, ``ZC``, column-major; with :attr:`shared_end` only
        the first d - 1 collocation columns of each interval are stored, the last one is the
        next node's ``X``."""
        N, d, nx = self.grid.n_intervals, len(self.grid.tau), self.nx
        index, start = {}, 0
        for key, (r, c) in self.shapes.items():
            stored = N * (d - 1) if key == "XC" and self.shared_end else c
            index[key] = start + np.arange(r * stored).reshape(r, stored, order="F")
            start += r * stored
        if self.shared_end:
            own = index["XC"].reshape(nx, N, d - 1)
            xc = np.concatenate([own, index["X"][:, 1:, None]], axis=2)
            index["XC"] = xc.reshape(nx, N * d)
        return index

    def split(self, v):
        """Split a (numeric or symbolic) decision vector into its named blocks."""
        return {key: ca.reshape(v[idx.ravel(order="F").tolist()], *idx.shape)
                for key, idx in self.index.items()}

    def join(self, blocks: dict[str, np.ndarray]) -> np.ndarray:
        """Inverse of :meth:`split` for numeric blocks (column-major, as CasADi).  Where two
        blocks name one variable (:attr:`shared_end`), the node's ``X`` value is taken."""
        out = np.empty(self.V.numel())
        for key in ("XC", "U", "ZC", "X"):
            out[self.index[key].ravel(order="F")] = \
                np.asarray(blocks[key], dtype=float).reshape(-1, order="F")
        return out

    def _check_problem(self) -> None:
        m, pb = self.problem.model, self.problem
        known = set(m.names("states")) | set(m.names("controls")) | set(m.names("algebraics"))
        for name in list(pb.bounds) + list(pb.regularisation):
            if name not in known:
                raise KeyError(f"problem names {name!r}, which is not a variable of {m.name}")
        for name in pb.lagrange:
            if name not in m.outputs.name_out():
                raise KeyError(f"problem names {name!r}, which is not an output of {m.name}")
        for name in list(pb.initial) + list(pb.final) + list(pb.periodic) + [pb.objective]:
            m.index("states", name)
        for name in pb.stage:
            m.index("parameters", name)

    def _stage_matrix(self) -> ca.MX:
        """Parameter values at every collocation point (np x N d): NLP parameter or stage value."""
        s = self.grid.colloc.reshape(-1)
        rows = []
        for i, v in enumerate(self.problem.model.parameters):
            if v.name in self.problem.stage:
                rows.append(ca.DM(np.asarray(self.problem.stage[v.name](s), float)).T)
            else:
                rows.append(ca.repmat(self.P[i], 1, len(s)))
        return ca.vertcat(*rows)

    def stage_values(self, p: np.ndarray) -> np.ndarray:
        """:meth:`_stage_matrix` in numbers for the parameter vector ``p`` (np x N d); the
        stage rows are evaluated once and kept."""
        if not hasattr(self, "_stage_rows"):
            s = self.grid.colloc.reshape(-1)
            self._stage_rows = {i: np.asarray(self.problem.stage[v.name](s), float)
                                for i, v in enumerate(self.problem.model.parameters)
                                if v.name in self.problem.stage}
        p = np.asarray(p, float).ravel()
        W = np.repeat(p[:, None], self.grid.colloc.size, axis=1)
        for i, row in self._stage_rows.items():
            W[i] = row
        return W

    def _build(self) -> None:
        pb, m = self.problem, self.problem.model
        N, d = self.grid.n_intervals, len(self.grid.tau)
        length = self.grid.mesh[-1] - self.grid.mesh[0]
        reg = [pb.regularisation.get(v.name, 0.0) / length for v in m.controls]
        names = tuple(pb.lagrange)
        self.weights = ca.DM(reg + [pb.lagrange[k] / length for k in names])
        self.interval = interval_function(m, self.grid.tau, names)
        b = self.split(self.V)
        h = ca.DM(np.diff(self.grid.mesh)).T
        r = ca.repmat(self.weights, 1, N)
        sx = _scales(m.states)
        n_cont = 0 if self.shared_end else self.nx * N
        lbg = [np.zeros(self.nx * N * d), np.zeros(n_cont), np.zeros(self.nz * N * d)]
        ubg = list(lbg)
        if m.constraints:
            lo = np.array([c.lb / c.scale for c in m.constraints])
            hi = np.array([c.ub / c.scale for c in m.constraints])
            lbg.append(np.tile(lo, N * d))
            ubg.append(np.tile(hi, N * d))
        lbg.append(np.zeros(len(pb.periodic)))
        ubg.append(np.zeros(len(pb.periodic)))
        io = m.index("states", pb.objective)
        args = self.interval.sx_in()
        cost_fn = ca.Function("interval_cost", args, [self.interval.call(args)[4]])
        cost = cost_fn.map(N)(b["X"][:, :-1], b["XC"], b["U"], b["ZC"], self._stage_matrix(), h, r)
        self.objective_index, self.objective_scale = io, sx[io]
        self.objective_node_weights = self._node_weights()
        self.f = ca.dot(ca.DM(self.objective_node_weights), b["X"][io, :].T) * sx[io] + \
            ca.sum2(cost)
        self.g = self.constraints()
        self.lbg, self.ubg = np.concatenate(lbg), np.concatenate(ubg)
        self.n_constraint_rows = {"collocation": self.nx * N * d, "continuity": n_cont}
        self.lbx, self.ubx = self._bounds()

    def constraints(self, interval: ca.Function | None = None) -> ca.MX:
        """The NLP's constraint vector ``g(V, P)``: collocation, continuity (unless
        :attr:`shared_end`), algebraic and path rows of every interval, then the periodicity rows.

        ``interval`` is an implementation of :attr:`interval` to evaluate them with (the same
        Function compiled, :func:`ocp.derivatives.structured_derivatives`); default
        :attr:`interval` itself (CasADi's virtual machine).
        """
        pb, N = self.problem, self.grid.n_intervals
        b = self.split(self.V)
        h = ca.DM(np.diff(self.grid.mesh)).T
        F = (interval or self.interval).map(N)
        coll, xend, alg, con, _ = F(b["X"][:, :-1], b["XC"], b["U"], b["ZC"],
                                    self._stage_matrix(), h, ca.repmat(self.weights, 1, N))
        g = [ca.vec(coll), ca.vec(alg), ca.vec(con)]
        if not self.shared_end:
            g.insert(1, ca.vec(b["X"][:, 1:] - xend))
        for name in pb.periodic:
            i = pb.model.index("states", name)
            g.append(b["X"][i, -1] - b["X"][i, 0])
        return ca.vertcat(*g)

    def _node_weights(self) -> np.ndarray:
        """Coefficients ``c_k`` of the objective state at the mesh nodes: the objective
        ``sum_i w_i (x_(i+1) - x_i) = sum_k c_k x_k`` with ``w_i`` the interval weights
        (``problem.objective_weight`` at the interval midpoints, default 1)."""
        mesh = self.grid.mesh
        if self.problem.objective_weight is None:
            w = np.ones(len(mesh) - 1)
        else:
            w = np.asarray(self.problem.objective_weight(0.5 * (mesh[:-1] + mesh[1:])), float)
            if w.shape != (len(mesh) - 1,) or not np.all(np.isfinite(w)) or np.any(w < 0):
                raise ValueError("objective_weight must give one finite weight >= 0 per interval")
        return np.concatenate([[0.0], w]) - np.concatenate([w, [0.0]])

    def _var_bounds(self, vars_, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        lo = np.empty((len(vars_), len(s)))
        hi = np.empty_like(lo)
        for i, v in enumerate(vars_):
            lb, ub = self.problem.bounds.get(v.name, (v.lb, v.ub))
            lo[i] = (lb(s) if callable(lb) else lb) / v.scale
            hi[i] = (ub(s) if callable(ub) else ub) / v.scale
        return lo, hi

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        m, g = self.problem.model, self.grid
        mid = 0.5 * (g.mesh[:-1] + g.mesh[1:])
        lo, hi = {}, {}
        lo["X"], hi["X"] = self._var_bounds(m.states, g.mesh)
        lo["XC"], hi["XC"] = self._var_bounds(m.states, g.colloc.reshape(-1))
        lo["U"], hi["U"] = self._var_bounds(m.controls, mid)
        lo["ZC"], hi["ZC"] = self._var_bounds(m.algebraics, g.colloc.reshape(-1))
        for fixed, col in ((self.problem.initial, 0), (self.problem.final, -1)):
            for name, value in fixed.items():
                i = m.index("states", name)
                lo["X"][i, col] = hi["X"][i, col] = value / m.states[i].scale
        return self.join(lo), self.join(hi)

    def initial_guess(self) -> np.ndarray:
        """Scaled decision vector from ``problem.guess`` (clipped into the bounds)."""
        m, g = self.problem.model, self.grid
        mid = 0.5 * (g.mesh[:-1] + g.mesh[1:])
        guess = self.problem.guess or (lambda s: {})

        def block(vars_, s):
            values = guess(s)
            return np.array([np.broadcast_to(np.asarray(values.get(v.name, 0.0), float), s.shape)
                             / v.scale for v in vars_]).reshape(len(vars_), len(s))

        x0 = self.join({"X": block(m.states, g.mesh), "XC": block(m.states, g.colloc.reshape(-1)),
                        "U": block(m.controls, mid), "ZC": block(m.algebraics, g.colloc.reshape(-1))})
        return np.clip(x0, self.lbx, self.ubx)

    def unscale(self, v: np.ndarray) -> dict[str, np.ndarray]:
        """Physical values of a numeric decision vector, by block (rows follow the model)."""
        m = self.problem.model
        b = {k: np.array(val) for k, val in self.split(ca.DM(v)).items()}
        b["X"] *= _scales(m.states)[:, None]
        b["XC"] *= _scales(m.states)[:, None]
        b["U"] *= _scales(m.controls)[:, None]
        b["ZC"] *= _scales(m.algebraics)[:, None]
        return b
