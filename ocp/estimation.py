"""Time-domain least-squares estimation: the run of a model closest to measured data.

The fitting counterpart of :mod:`ocp.transcription`.  One or more *segments* (data sets, e.g.
logs), each on its own time grid, are transcribed by Radau collocation like the minimum-time
problem, and the objective is the weighted sum of squared differences between named model
quantities and their measurements,

    min  1/2 sum_segments sum_k sum_j ((y_j(t_k) - m_jk) / sigma_j)^2  +  regularisation,

subject to the model's DAE, path constraints and bounds.  Some parameters are *free*: shared by
every segment (e.g. a vehicle value), or *local* to a segment (e.g. a sensor offset per log).
Everything else about a segment -- states, controls, initial state -- is free as well, so the
result is the model's run nearest to the data (an output-error estimate with free inputs;
Tulleken's and Bock's multiple-shooting / collocation approach to parameter estimation in ODEs,
Biegler, *Nonlinear Programming*, ch. 10).

Measurements sit on the mesh nodes: the measured value of node ``k+1`` is compared with the model
at the last Radau point of interval ``k``, which is that node (``tau = 1``), so no residual is
interpolated; the first node (the free initial state) carries no residual.  A quantity listed in
``rates`` is measured through its time derivative (a gyro measuring the rate of an angle the model
computes): its model value at the node is the derivative at ``tau = 1`` of the polynomial through
its values at the interval's ``d`` collocation points (degree ``d - 1``; exact for polynomials of
that degree, an error of order ``h^(d-1)``, :func:`end_derivative_weights`).  The data enter the
interval function as inputs (``y``, ``wt``), so one compiled derivative library serves every
data set of the same model and free-parameter set.

Free parameters couple all intervals: each interval's Jacobian and Hessian blocks have columns
for them, and their Hessian block is summed over intervals (the arrow structure of estimation
problems).  A Gauss-Newton Hessian (``J_r^T J_r``, no constraint curvature; the generalised
Gauss-Newton method of system-identification codes) is an option beside the exact one.  The
covariance of the free parameters is the parameter block of the inverse of the Gauss-Newton KKT
matrix at the optimum (active bounds and inequality constraints as equalities), scaled by the
residual variance only if asked (``scale_by_chi2``).  This module knows nothing about cars.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import casadi as ca
import numpy as np

from ocp.derivatives import _assemble, _scatter
from ocp.jit import compiled_all
from ocp.model import Model
from ocp.solve import DEFAULT_IPOPT, WARM_IPOPT, _Progress, ipopt_solver, run_ipopt
from ocp.transcription import _scales, make_grid


@dataclass
class Segment:
    """One data set on its own time grid.

    Parameters
    ----------
    name : str
        Identifier (a log's name).
    mesh : numpy.ndarray
        Node times, strictly increasing (N + 1 values): measurements sit on ``mesh[1:]``.
    data : dict
        Measured quantity name -> N values at ``mesh[1:]`` (NaN where missing).
    sigma : dict
        Measured quantity name -> noise standard deviation (its unit).
    parameters : dict
        Fixed parameter values of this segment (override the model's defaults by name).
    guess : callable, optional
        Function of an array of times returning physical values of states, controls and
        algebraics by name (missing names start at zero).
    local_guess : dict
        First guess of this segment's local free parameters (physical).
    """

    name: str
    mesh: np.ndarray
    data: dict[str, np.ndarray]
    sigma: dict[str, float]
    parameters: dict[str, float] = field(default_factory=dict)
    guess: Callable[[np.ndarray], dict[str, np.ndarray]] | None = None
    local_guess: dict[str, float] = field(default_factory=dict)

    @property
    def n_intervals(self) -> int:
        """Number of mesh intervals N."""
        return len(self.mesh) - 1


@dataclass
class FitProblem:
    """Least-squares fit of ``model`` to ``segments``.

    Parameters
    ----------
    model : Model
        Time-domain model.
    segments : list of Segment
        The data sets.
    measured : tuple of str
        Model quantities (states, controls, algebraics or outputs) compared with the data, in
        this order; a segment may lack some (they are then not fitted there).
    free : dict
        Shared free parameter -> (lb, ub) physical bounds.
    local : dict
        Per-segment free parameter -> (lb, ub) physical bounds.
    regularisation : dict
        Control name -> weight ``w``: adds ``w * integral((u / scale)^2 dt)``.
    bounds : dict
        Variable name -> (lb, ub) overriding the declared bounds.
    hessian : str
        ``'exact'`` or ``'gauss-newton'``.
    degree : int
        Radau collocation degree.
    rates : tuple of str
        Those of ``measured`` whose data are the quantity's time derivative (its unit per second).
    priors : dict
        Free parameter (shared or local) -> (mean, sigma): a Gaussian prior, the term
        ``1/2 ((theta - mean) / sigma)^2`` in the objective (per segment for a local one); it
        enters the covariance as information ``1 / sigma^2`` and is not part of ``chi2``.
    """

    model: Model
    segments: list[Segment]
    measured: tuple[str, ...]
    free: dict[str, tuple[float, float]] = field(default_factory=dict)
    local: dict[str, tuple[float, float]] = field(default_factory=dict)
    regularisation: dict[str, float] = field(default_factory=dict)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    hessian: str = "exact"
    degree: int = 3
    rates: tuple[str, ...] = ()
    priors: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        stray = [n for n in self.rates if n not in self.measured]
        if stray:
            raise ValueError(f"rates {stray} are not among the measured quantities")
        stray = [n for n in self.priors if n not in self.free and n not in self.local]
        if stray:
            raise ValueError(f"priors {stray} are not free parameters of the fit")
        bad = [n for n, (_, s) in self.priors.items() if not s > 0]
        if bad:
            raise ValueError(f"priors {bad} need a positive sigma")


def end_derivative_weights(tau: np.ndarray) -> np.ndarray:
    """Weights ``w`` with ``sum_j w_j y(tau_j)`` the derivative at ``tau = 1`` of the polynomial of
    degree ``d - 1`` through the values ``y(tau_j)`` at the ``d`` points ``tau`` (Lagrange
    differentiation; per unit of ``tau``, so divide by the interval length for a time rate)."""
    tau = np.asarray(tau, float)
    d = len(tau)
    w = np.empty(d)
    for j in range(d):
        others = np.delete(tau, j)
        basis = np.poly(others) / np.prod(tau[j] - others)   # l_j, coefficients high to low
        w[j] = np.polyval(np.polyder(basis), 1.0) if d > 1 else 0.0
    return w


def _measure_function(model: Model, names: tuple[str, ...]) -> ca.Function:
    """``meas(x, u, z, p)``: the measured quantities of ``model`` by name."""
    x, u, z, p = (model.f.sx_in(i) for i in range(4))
    outs = dict(zip(model.outputs.name_out(), model.outputs.call([x, u, z, p])))
    for kind, sym in (("states", x), ("controls", u), ("algebraics", z)):
        for i, n in enumerate(model.names(kind)):
            outs.setdefault(n, sym[i])
    missing = [n for n in names if n not in outs]
    if missing:
        raise KeyError(f"model {model.name} has no quantity {missing}; measured quantities must "
                       "be states, controls, algebraics or outputs")
    return ca.Function("meas", [x, u, z, p], [ca.vertcat(*[outs[n] for n in names])],
                       ["x", "u", "z", "p"], ["y"])


def fit_interval_function(model: Model, tau: np.ndarray, measured: tuple[str, ...],
                          theta_index: list[int], theta_scale: np.ndarray,
                          rates: tuple[str, ...] = ()) -> ca.Function:
    """The equations and residuals of one interval, scaled, as an SX Function.

    Inputs: ``x0``, ``xc``, ``u``, ``zc`` (as :func:`ocp.transcription.interval_function`), ``th``
    (free parameters, scaled), ``pf`` (all parameters, physical; the free ones are replaced by
    ``theta_scale * th``), ``h`` (interval length), ``y`` (measured values at the interval's end),
    ``wt`` (1 / sigma, 0 where not measured), ``r`` (control weights, per unit time).
    Outputs: ``coll``, ``xend``, ``alg``, ``con`` as the min-time transcription, ``res`` (the
    weighted residuals ``wt (y_model - y)``) and ``reg`` (the regularisation cost).  ``y_model``
    is a quantity at the interval's end, or for one of ``rates`` its time derivative there.
    """
    if abs(tau[-1] - 1.0) > 1e-12:
        raise ValueError("fitting needs a scheme whose last collocation point is the interval end "
                         "(Radau)")
    nx, nu, nz, npar = (len(getattr(model, k)) for k in
                        ("states", "controls", "algebraics", "parameters"))
    d, nm, nth = len(tau), len(measured), len(theta_index)
    sx, su, sz = _scales(model.states), _scales(model.controls), _scales(model.algebraics)
    sres = np.array([c.scale for c in model.residuals]) if nz else np.zeros(0)
    scon = np.array([c.scale for c in model.constraints])
    C, D, B = (np.array(a) for a in ca.collocation_coeff(list(tau)))
    x0, xc, u, zc = ca.SX.sym("x0", nx), ca.SX.sym("xc", nx, d), ca.SX.sym("u", nu), \
        ca.SX.sym("zc", nz, d)
    th, pf, h = ca.SX.sym("th", nth), ca.SX.sym("pf", npar), ca.SX.sym("h")
    y, wt, r = ca.SX.sym("y", nm), ca.SX.sym("wt", nm), ca.SX.sym("r", nu)
    where = dict(zip(theta_index, range(nth)))
    p = ca.vertcat(*[th[where[i]] * theta_scale[where[i]] if i in where else pf[i]
                     for i in range(npar)])
    xall, up = ca.horzcat(x0, xc), u * su
    coll, alg, con = [], [], []
    for j in range(d):
        xj, zj = xc[:, j] * sx, zc[:, j] * sz
        coll.append((ca.mtimes(xall, C[:, j]) * sx - h * model.f(xj, up, zj, p)) / sx)
        if nz:
            alg.append(model.g(xj, up, zj, p) / sres)
        if len(scon):
            con.append(model.h(xj, up, zj, p) / scon)
    ym = _measured_values(model, tau, measured, rates, xc * sx, up, zc * sz, p, h)
    res = wt * (ym - y)
    reg = float(np.sum(B)) * h * ca.sum1(r * u**2)
    outs = [ca.horzcat(*coll), ca.mtimes(xall, D), ca.horzcat(*alg) if nz else ca.SX(0, d),
            ca.horzcat(*con) if len(scon) else ca.SX(0, d), res, reg]
    return ca.Function("fit_interval", [x0, xc, u, zc, th, pf, h, y, wt, r], outs,
                       ["x0", "xc", "u", "zc", "th", "pf", "h", "y", "wt", "r"],
                       ["coll", "xend", "alg", "con", "res", "reg"])


def _measured_values(model: Model, tau: np.ndarray, measured: tuple[str, ...],
                     rates: tuple[str, ...], xc, u, zc, p, h):
    """The model's value of each measured quantity at an interval's end (physical ``xc``, ``u``,
    ``zc``: states and algebraics at the collocation points), a rate by
    :func:`end_derivative_weights` over the collocation points."""
    meas = _measure_function(model, measured)
    end = meas(xc[:, -1], u, zc[:, -1], p)
    if not rates:
        return end
    w = end_derivative_weights(tau)
    rate = sum(w[j] * meas(xc[:, j], u, zc[:, j], p) for j in range(len(tau))) / h
    return ca.vertcat(*[rate[i] if n in rates else end[i] for i, n in enumerate(measured)])


def measured_value_function(model: Model, tau: np.ndarray, measured: tuple[str, ...],
                            rates: tuple[str, ...] = ()) -> ca.Function:
    """``values(xc, u, zc, p, h)``: the measured quantities at an interval's end (physical
    inputs; rates as in :func:`fit_interval_function`), for reporting fitted values."""
    d = len(tau)
    x, u, z, p = (model.f.sx_in(i) for i in range(4))
    xc, zc = ca.SX.sym("xc", x.numel(), d), ca.SX.sym("zc", z.numel(), d)
    h = ca.SX.sym("h")
    return ca.Function("fit_values", [xc, u, zc, p, h],
                       [_measured_values(model, tau, measured, rates, xc, u, zc, p, h)],
                       ["xc", "u", "zc", "p", "h"], ["y"])


class EstimationTranscription:
    """The NLP of a :class:`FitProblem`: decision variables, constraints, bounds, derivatives.

    Decision vector (scaled): the shared free parameters, then per segment its local free
    parameters and the blocks ``X`` (nx x N+1), ``XC`` (nx x N d), ``U`` (nu x N), ``ZC``
    (nz x N d) of :class:`ocp.transcription.Transcription`.
    """

    def __init__(self, problem: FitProblem):
        self.problem = pb = problem
        m = pb.model
        if pb.hessian not in ("exact", "gauss-newton"):
            raise ValueError(f"hessian must be 'exact' or 'gauss-newton', got {pb.hessian!r}")
        if not pb.segments:
            raise ValueError("a fit needs at least one segment of data")
        self.tau = np.array(ca.collocation_points(pb.degree, "radau"))
        self.nx, self.nu, self.nz = len(m.states), len(m.controls), len(m.algebraics)
        self.nh, self.nm = len(m.constraints), len(pb.measured)
        self.free_names, self.local_names = list(pb.free), list(pb.local)
        names = self.free_names + self.local_names
        self.theta_index = [m.index("parameters", n) for n in names]
        self.theta_scale = np.array([m.parameters[i].scale for i in self.theta_index])
        self.interval = fit_interval_function(m, self.tau, tuple(pb.measured), self.theta_index,
                                              self.theta_scale, tuple(pb.rates))
        self.values = measured_value_function(m, self.tau, tuple(pb.measured), tuple(pb.rates))
        self._layout()
        self._build()

    # -- layout -------------------------------------------------------------------------------
    def _layout(self) -> None:
        pb, d = self.problem, len(self.tau)
        ng, nl = len(self.free_names), len(self.local_names)
        self.ng, self.nl = ng, nl
        self.seg_index, i, r = [], ng, 0
        for seg in pb.segments:
            N = seg.n_intervals
            make_grid(seg.mesh, pb.degree, "radau")      # validates the mesh
            shapes = {"TH": (nl, 1), "X": (self.nx, N + 1), "XC": (self.nx, N * d),
                      "U": (self.nu, N), "ZC": (self.nz, N * d)}
            blocks = {}
            for key, (a, b) in shapes.items():
                blocks[key] = np.arange(i, i + a * b).reshape((a, b), order="F")
                i += a * b
            rows = {"coll": self.nx * N * d, "cont": self.nx * N, "alg": self.nz * N * d,
                    "con": self.nh * N * d}
            roff = {}
            for key, n in rows.items():
                roff[key] = r
                r += n
            self.seg_index.append({"blocks": blocks, "N": N, "rows": roff})
        self.n_var, self.n_con = i, r
        self._prior_layout()

    def _prior_layout(self) -> None:
        """Decision indices, scaled means and weights (scale / sigma) of the priors."""
        pb, idx, mean, wt = self.problem, [], [], []
        names = self.free_names + self.local_names
        for name, (mu, sig) in pb.priors.items():
            j = names.index(name)
            sc = self.theta_scale[j]
            cols = [j] if j < self.ng else [ix["blocks"]["TH"][j - self.ng, 0]
                                             for ix in self.seg_index]
            idx += cols
            mean += [mu / sc] * len(cols)
            wt += [sc / sig] * len(cols)
        self.prior_index = np.array(idx, dtype=int)
        self.prior_mean = np.array(mean, float)
        self.prior_weight = np.array(wt, float)

    def prior_cost(self, v):
        """The priors' term of the objective at ``v`` (numeric or symbolic)."""
        if not len(self.prior_index):
            return 0
        d = (v[self.prior_index.tolist()] - self.prior_mean) * self.prior_weight
        return 0.5 * ca.sumsqr(d) if isinstance(d, ca.MX) else 0.5 * float(np.sum(d**2))

    def _local_vars(self, s: int) -> np.ndarray:
        """Global indices of each interval's variables and the parameters it sees (N x nw)."""
        b, N, d = self.seg_index[s]["blocks"], self.seg_index[s]["N"], len(self.tau)
        theta = np.concatenate([np.arange(self.ng), b["TH"].ravel()])
        return np.array([np.concatenate([b["X"][:, k], b["XC"][:, k * d:(k + 1) * d].ravel("F"),
                                         b["U"][:, k], b["ZC"][:, k * d:(k + 1) * d].ravel("F"),
                                         theta]) for k in range(N)])

    def _local_rows(self, s: int) -> np.ndarray:
        """Global constraint rows of each interval of segment ``s`` (N x nc)."""
        ro, N, d = self.seg_index[s]["rows"], self.seg_index[s]["N"], len(self.tau)
        nx, nz, nh = self.nx, self.nz, self.nh
        return np.array([np.concatenate([ro["coll"] + k * d * nx + np.arange(nx * d),
                                         ro["alg"] + k * d * nz + np.arange(nz * d),
                                         ro["con"] + k * d * nh + np.arange(nh * d)])
                         for k in range(N)])

    def _segment_inputs(self, s: int) -> dict:
        """Numeric inputs of segment ``s``'s intervals: pf, h, y, wt, r (one column each)."""
        pb, seg = self.problem, self.problem.segments[s]
        N = seg.n_intervals
        y, wt = np.zeros((self.nm, N)), np.zeros((self.nm, N))
        for j, name in enumerate(pb.measured):
            if name not in seg.data:
                continue
            vals = np.asarray(seg.data[name], float)
            if vals.shape != (N,):
                raise ValueError(f"segment {seg.name}: {name} needs {N} values (one per node "
                                 f"after the first), got {vals.shape}")
            sigma = float(seg.sigma[name])
            if not sigma > 0:
                raise ValueError(f"segment {seg.name}: sigma of {name} must be > 0")
            ok = np.isfinite(vals)
            y[j, ok], wt[j, ok] = vals[ok], 1.0 / sigma
        pf = self.problem.model.parameter_values(seg.parameters)
        r = [pb.regularisation.get(v.name, 0.0) for v in self.problem.model.controls]
        return {"pf": np.repeat(pf[:, None], N, 1), "h": np.diff(seg.mesh)[None, :], "y": y,
                "wt": wt, "r": np.repeat(np.array(r, float)[:, None], N, 1)}

    # -- the NLP ------------------------------------------------------------------------------
    def _build(self) -> None:
        self.V = ca.MX.sym("V", self.n_var)
        self.inputs = [self._segment_inputs(s) for s in range(len(self.problem.segments))]
        self.g, self.f, self.residual_exprs = self.expressions()
        self.lbg, self.ubg = self._constraint_bounds()
        self.lbx, self.ubx = self._bounds()

    def expressions(self, interval: ca.Function | None = None) -> tuple[ca.MX, ca.MX, list]:
        """The NLP's constraints ``g(V)``, objective ``f(V)`` and each segment's residuals,
        evaluated with ``interval`` (an implementation of :attr:`interval`, e.g. compiled;
        default :attr:`interval` itself)."""
        g, f, residuals = [], 0, []
        for s, ix in enumerate(self.seg_index):
            b, N = ix["blocks"], ix["N"]
            blk = {k: ca.reshape(self.V[v.ravel("F").tolist()], *v.shape) for k, v in b.items()}
            th = ca.vertcat(self.V[:self.ng], blk["TH"])
            inp = self.inputs[s]
            coll, xend, alg, con, res, reg = (interval or self.interval).map(N)(
                blk["X"][:, :-1], blk["XC"], blk["U"], blk["ZC"], ca.repmat(th, 1, N),
                inp["pf"], inp["h"], inp["y"], inp["wt"], inp["r"])
            g += [ca.vec(coll), ca.vec(blk["X"][:, 1:] - xend), ca.vec(alg), ca.vec(con)]
            f += 0.5 * ca.sumsqr(res) + ca.sum2(reg)
            residuals.append(res)
        return ca.vertcat(*g), f + self.prior_cost(self.V), residuals

    def _constraint_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        m, d = self.problem.model, len(self.tau)
        lo = np.array([c.lb / c.scale for c in m.constraints])
        hi = np.array([c.ub / c.scale for c in m.constraints])
        lbg, ubg = [], []
        for ix in self.seg_index:
            N = ix["N"]
            zeros = np.zeros(self.nx * N * d + self.nx * N + self.nz * N * d)
            lbg += [zeros, np.tile(lo, N * d)]
            ubg += [zeros, np.tile(hi, N * d)]
        return np.concatenate(lbg), np.concatenate(ubg)

    def _var_bounds(self, vars_, n: int) -> tuple[np.ndarray, np.ndarray]:
        lo = np.array([self.problem.bounds.get(v.name, (v.lb, v.ub))[0] / v.scale for v in vars_])
        hi = np.array([self.problem.bounds.get(v.name, (v.lb, v.ub))[1] / v.scale for v in vars_])
        return np.repeat(lo[:, None], n, 1), np.repeat(hi[:, None], n, 1)

    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        m, pb = self.problem.model, self.problem
        lbx, ubx = np.empty(self.n_var), np.empty(self.n_var)
        for j, name in enumerate(self.free_names):
            if j < self.ng:
                lb, ub = pb.free[name]
                lbx[j], ubx[j] = lb / self.theta_scale[j], ub / self.theta_scale[j]
        kinds = {"X": m.states, "XC": m.states, "U": m.controls, "ZC": m.algebraics}
        for ix in self.seg_index:
            for key, idx in ix["blocks"].items():
                if key == "TH":
                    for j, name in enumerate(self.local_names):
                        sc = self.theta_scale[self.ng + j]
                        lbx[idx[j, 0]], ubx[idx[j, 0]] = pb.local[name][0] / sc, \
                            pb.local[name][1] / sc
                    continue
                lo, hi = self._var_bounds(kinds[key], idx.shape[1])
                lbx[idx.ravel("F")], ubx[idx.ravel("F")] = lo.ravel("F"), hi.ravel("F")
        return lbx, ubx

    def initial_guess(self) -> np.ndarray:
        """Scaled decision vector from the segments' guesses and the parameter values."""
        m, pb = self.problem.model, self.problem
        v = np.zeros(self.n_var)
        p0 = m.parameter_values()
        for j in range(self.ng):
            v[j] = p0[self.theta_index[j]] / self.theta_scale[j]
        for s, (seg, ix) in enumerate(zip(pb.segments, self.seg_index)):
            b, guess = ix["blocks"], seg.guess or (lambda t: {})
            pseg = m.parameter_values(seg.parameters)
            for j, name in enumerate(self.local_names):
                val = seg.local_guess.get(name, pseg[self.theta_index[self.ng + j]])
                v[b["TH"][j, 0]] = val / self.theta_scale[self.ng + j]
            mesh = seg.mesh
            colloc = (mesh[:-1, None] + np.diff(mesh)[:, None] * self.tau[None, :]).ravel()
            mid = 0.5 * (mesh[:-1] + mesh[1:])
            for key, vars_, t in (("X", m.states, mesh), ("XC", m.states, colloc),
                                  ("U", m.controls, mid), ("ZC", m.algebraics, colloc)):
                values = guess(t)
                for i, var in enumerate(vars_):
                    val = np.broadcast_to(np.asarray(values.get(var.name, 0.0), float), t.shape)
                    if not np.all(np.isfinite(val)):
                        raise ValueError(f"segment {seg.name}: the guess of {var.name} is not "
                                         "finite everywhere")
                    v[b[key][i]] = val / var.scale
        return np.clip(v, self.lbx, self.ubx)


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


@dataclass
class SegmentFit:
    """The fitted run of one segment, at its measurement times (``mesh[1:]``).

    ``model`` and ``data`` hold the measured quantities (model value and measurement, NaN where
    not measured), ``residual`` the normalised residuals ``(model - data) / sigma``, ``channels``
    every state, control, algebraic and output of the fitted run, ``parameters`` the parameter
    vector the segment ran with (free ones at their estimates), by name.
    """

    name: str
    t: np.ndarray
    model: dict[str, np.ndarray]
    data: dict[str, np.ndarray]
    residual: dict[str, np.ndarray]
    sigma: dict[str, float]
    channels: dict[str, np.ndarray]
    parameters: dict[str, float]
    initial: dict[str, float]


@dataclass
class FitResult:
    """Estimates, their covariance, the fitted runs and the fit statistics.

    ``covariance`` is over ``names`` (shared free parameters by name, then each segment's local
    ones as ``'segment:parameter'``), physical units, for residuals of unit variance (the data's
    sigmas taken as true).  ``chi2`` is the sum of squared normalised residuals; ``n_free`` the
    effective number of fitted parameters (the trace of the hat matrix of the linearised fit:
    every input value, initial state and free parameter the data determine); ``dof`` the
    number of residuals less ``n_free``.
    """

    estimates: dict[str, float]
    names: list[str]
    covariance: np.ndarray
    segments: list[SegmentFit]
    chi2: float
    n_residuals: int
    n_free: float
    stats: dict
    warm: dict = field(default_factory=dict, repr=False)
    bounds: tuple | None = field(default=None, repr=False)   # (lbx, ubx) scaled, of the solve

    @property
    def dof(self) -> float:
        """Degrees of freedom of the residual."""
        return max(self.n_residuals - self.n_free, 1.0)

    @property
    def chi2_per_dof(self) -> float:
        """chi^2 per degree of freedom (about 1 when the model explains the data to its noise)."""
        return self.chi2 / self.dof

    def stderr(self, name: str) -> float:
        """Standard error of an estimate (``name`` or ``'segment:name'``)."""
        i = self.names.index(name)
        return float(np.sqrt(max(self.covariance[i, i], 0.0)))


class EstimationSolver:
    """IPOPT on an :class:`EstimationTranscription` (built once, solvable from several starts).

    Parameters
    ----------
    tr : EstimationTranscription
    ipopt : dict, optional
        IPOPT options overriding :data:`ocp.solve.DEFAULT_IPOPT`.
    progress : file-like or None
        Stream for the progress display.
    """

    def __init__(self, tr: EstimationTranscription, ipopt: dict | None = None, progress=None):
        self.tr = tr
        t0 = time.perf_counter()
        der = estimation_derivatives(tr)
        self._local = der.pop("_local")
        f, g = (der.pop(k)(tr.V, ca.MX(0, 1)) for k in ("_f", "_g"))   # compiled interval
        self._exprs = {"x": tr.V, "f": f, "g": g}
        opts = {"ipopt": {**DEFAULT_IPOPT, **(ipopt or {})}, "print_time": False,
                "calc_lam_p": False, **der}
        self._progress = None
        if progress is not None:
            self._progress = _Progress(tr.n_var, tr.n_con, 0, progress)
            opts["iteration_callback"] = self._progress
        self.nlp = ipopt_solver("fit", self._exprs, opts)
        self._opts, self._warm_nlp = opts, None
        self.jac_g = der["jac_g"]
        self._grad = lambda v: der["grad_f"](v, ca.DM())[1]
        self.build_time_s = time.perf_counter() - t0

    def solve(self, warm: dict | None = None,
              free: dict[str, tuple[float, float]] | None = None,
              local: dict[str, tuple[float, float] | str] | None = None) -> FitResult:
        """Solve from the segments' guesses (or ``warm``: an earlier :attr:`FitResult.warm`).

        ``free``: physical bounds of shared free parameters for this solve, overriding the
        problem's (a held parameter -- equal bounds -- freed, or a free one held), with no
        rebuild: the bounds are numeric inputs of the NLP.  ``local``: the same for local
        parameters, in every segment; the value ``'guess'`` holds each segment's at its
        :attr:`Segment.local_guess` (or the model's value).
        """
        tr = self.tr
        lbx, ubx = self.bounds(free, local)
        args = {"lbx": lbx, "ubx": ubx, "lbg": tr.lbg, "ubg": tr.ubg}
        nlp = self.nlp
        if warm:
            freed = (lbx < ubx) & (warm["lbx"] == warm["ubx"]) if "lbx" in warm else \
                np.zeros(len(lbx), bool)
            warm = dict(warm, x=np.clip(warm["x"], lbx, ubx),
                        lam_x=np.where(freed, 0.0, warm["lam_x"]))
            nlp = self.warm_nlp()

        def guess():
            return np.clip(tr.initial_guess(), lbx, ubx)
        _, stats, w = run_ipopt(nlp, args, warm, guess, self._progress, self._opts["ipopt"])
        w.update(lbx=lbx, ubx=ubx)
        stats["build_time_s"] = self.build_time_s
        return self._result(w, stats, (lbx, ubx))

    def bounds(self, free: dict | None = None, local: dict | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """Scaled decision bounds with the overrides of :meth:`solve`."""
        tr = self.tr
        lbx, ubx = tr.lbx.copy(), tr.ubx.copy()
        for name, (lb, ub) in (free or {}).items():
            if name not in tr.free_names[:tr.ng]:
                raise ValueError(f"{name} is not a shared free parameter of this fit")
            j = tr.free_names.index(name)
            lbx[j], ubx[j] = lb / tr.theta_scale[j], ub / tr.theta_scale[j]
        p0 = tr.problem.model.parameter_values()
        for name, span in (local or {}).items():
            if name not in tr.local_names:
                raise ValueError(f"{name} is not a local free parameter of this fit")
            j = tr.local_names.index(name)
            sc = tr.theta_scale[tr.ng + j]
            for seg, ix in zip(tr.problem.segments, tr.seg_index):
                col = ix["blocks"]["TH"][j, 0]
                if span == "guess":
                    v = seg.local_guess.get(name, p0[tr.theta_index[tr.ng + j]])
                    v = float(np.clip(v / sc, tr.lbx[col], tr.ubx[col])) * sc
                    lb = ub = v
                else:
                    lb, ub = span
                lbx[col], ubx[col] = lb / sc, ub / sc
        return lbx, ubx

    def solve_staged(self, stages: list[dict]) -> FitResult:
        """Solve in stages, each from the optimum of the one before (warm): ``stages`` holds the
        keyword arguments ``free`` and ``local`` of :meth:`solve` for each.  A stage that does
        not converge ends the sequence.  The result's ``stats`` are the last stage's with
        ``iterations`` summed over the stages and ``stages`` (each stage's status, iterations
        and chi^2 per degree of freedom)."""
        res, done = None, []
        for k, stage in enumerate(stages):
            res = self.solve(res.warm if res is not None else None, **stage)
            done.append({"status": res.stats["status"], "iterations": res.stats["iterations"],
                         "chi2_per_dof": res.chi2_per_dof, "solve_time_s":
                         res.stats["solve_time_s"]})
            if not res.stats["success"]:
                break
        res.stats.update(iterations=sum(d["iterations"] for d in done),
                         solve_time_s=sum(d["solve_time_s"] for d in done), stages=done)
        return res

    def score(self, result: FitResult, names: list[str]) -> dict[str, float]:
        """The slope of the optimal objective in each held shared parameter of ``names`` at
        ``result`` (physical units; the gradient of the Lagrangian, the first part of
        :meth:`score_test` without its KKT solve)."""
        tr, v = self.tr, result.warm["x"]
        g = np.array(self._grad(v)).ravel()
        A = ca.DM(self.jac_g(v, ca.DM())[1])
        grad_l = g + np.array(ca.mtimes(A.T, ca.DM(result.warm["lam_g"]))).ravel()
        return {n: float(grad_l[tr.free_names.index(n)] / tr.theta_scale[
            tr.free_names.index(n)]) for n in names}

    def warm_nlp(self) -> ca.Function:
        """The NLP solver for warm starts (built on first use, same derivatives): IPOPT starts
        from the given primal-dual point with a small barrier (:data:`ocp.solve.WARM_IPOPT`) instead of
        pushing it back into the interior, so a refit near the base optimum takes a few
        iterations, not a cold solve's."""
        if self._warm_nlp is None:
            opts = dict(self._opts, ipopt={**self._opts["ipopt"], **WARM_IPOPT})
            self._warm_nlp = ipopt_solver("fit_warm", self._exprs, opts)
        return self._warm_nlp

    # -- results ------------------------------------------------------------------------------
    def _theta(self, v: np.ndarray, s: int) -> np.ndarray:
        b = self.tr.seg_index[s]["blocks"]
        return np.concatenate([v[:self.tr.ng], v[b["TH"].ravel()]])

    def _segment_fit(self, v: np.ndarray, s: int) -> SegmentFit:
        tr, m = self.tr, self.tr.problem.model
        seg, ix, inp = tr.problem.segments[s], tr.seg_index[s], tr.inputs[s]
        d, N = len(tr.tau), ix["N"]
        b = {k: v[idx.ravel("F")].reshape(idx.shape, order="F") for k, idx in ix["blocks"].items()}
        th = self._theta(v, s)
        p = inp["pf"][:, 0].copy()
        p[tr.theta_index] = th * tr.theta_scale
        xe = b["XC"][:, d - 1::d] * _scales(m.states)[:, None]
        ue = b["U"] * _scales(m.controls)[:, None]
        ze = b["ZC"][:, d - 1::d] * _scales(m.algebraics)[:, None]
        P = np.repeat(p[:, None], N, 1)
        outs = m.outputs.map(N).call([xe, ue, ze, P])
        ch = {n: np.array(o).ravel() for n, o in zip(m.outputs.name_out(), outs)}
        for kind, blk in (("states", xe), ("controls", ue), ("algebraics", ze)):
            for i, n in enumerate(m.names(kind)):
                ch.setdefault(n, blk[i])
        xc = b["XC"] * _scales(m.states)[:, None]
        zc = b["ZC"] * _scales(m.algebraics)[:, None]
        ym = np.array(tr.values.map(N)(xc, ue, zc, P, inp["h"]))
        model, data, resid = {}, {}, {}
        for j, name in enumerate(tr.problem.measured):
            if name not in seg.data:
                continue
            model[name] = ym[j]
            data[name] = np.where(inp["wt"][j] > 0, inp["y"][j], np.nan)
            resid[name] = (model[name] - data[name]) * np.where(inp["wt"][j] > 0, inp["wt"][j],
                                                               np.nan)
        x0 = b["X"][:, 0] * _scales(m.states)
        return SegmentFit(seg.name, seg.mesh[1:].copy(), model, data, resid, dict(seg.sigma), ch,
                          dict(zip(m.names("parameters"), p.tolist())),
                          dict(zip(m.names("states"), x0.tolist())))

    def _residual_jacobian(self, v: np.ndarray) -> tuple[ca.DM, ca.DM]:
        """Jacobian of all weighted residuals (rows: segment by segment, interval by interval)
        and the regularisation's Hessian (upper triangle), at ``v``."""
        tr, loc = self.tr, self._local
        jt, jv, ht, hv, off = [], [], [], [], 0
        for s, ix in enumerate(tr.seg_index):
            N, lv, inp = ix["N"], tr._local_vars(s), tr.inputs[s]
            a = [v[lv].T, inp["pf"], inp["h"], inp["y"], inp["wt"], inp["r"]]
            rows = off + np.arange(N * tr.nm).reshape(N, tr.nm)
            off += N * tr.nm
            jt.append(_scatter(loc["jres"].sparsity_out(0), rows, lv))
            jv.append(np.array(loc["jres"].map(N)(*a).nonzeros()))
            hr, hc = _scatter(loc["reg_hess"].sparsity_out(0), lv, lv)
            ht.append((np.minimum(hr, hc), np.maximum(hr, hc)))
            hv.append(np.array(loc["reg_hess"].map(N)(*a).nonzeros()))
        sp, sums = _assemble((off, tr.n_var), jt)           # no overlaps: one term each
        J = ca.DM(sp, np.concatenate(jv)[sums.permutation])
        sp_h, sum_h = _assemble((tr.n_var, tr.n_var), ht, add=True)
        R = ca.DM(sp_h, sum_h(ca.DM(np.concatenate(hv))))
        R = R + R.T - ca.diag(ca.diag(R))
        if len(tr.prior_index):           # the priors' information
            pi = tr.prior_index.tolist()
            R = R + ca.DM(ca.Sparsity.triplet(tr.n_var, tr.n_var, pi, pi), tr.prior_weight**2)
        return J, R

    def _theta_indices(self) -> np.ndarray:
        """Decision-vector indices of every shared and local free parameter."""
        tr = self.tr
        return np.concatenate([np.arange(tr.ng)] + [ix["blocks"]["TH"].ravel()
                                                    for ix in tr.seg_index]).astype(int)

    def _kkt(self, w: dict, bounds: tuple) -> tuple["_KKT", ca.DM, ca.DM]:
        """The Gauss-Newton KKT system at the optimum, as IPOPT's primal-dual system sees it:
        equality constraints as rows; bounds and inequality constraints through their barrier
        terms ``lambda / distance`` (large where active, negligible where not), which pins
        active ones without the rank loss of adding them as rows (an input on its bound over a
        whole stretch is held by its collocation equations too); variables with equal bounds
        (held parameters) left out.  Also the full Hessian, constraint Jacobian and residual
        Jacobian (for the couplings of held parameters)."""
        tr, v, cap = self.tr, w["x"], 1e10
        J, R = self._residual_jacobian(v)
        H = ca.mtimes(J.T, J) + R
        g, A = (ca.DM(a) for a in self.jac_g(v, ca.DM()))
        g = np.array(g).ravel()
        eq = tr.lbg == tr.ubg
        dist = np.minimum(g - tr.lbg, tr.ubg - g)[~eq]
        sig_g = np.minimum(np.abs(w["lam_g"][~eq]) / np.maximum(dist, 1e-12), cap)
        A_i = A[np.flatnonzero(~eq).tolist(), :]
        H += ca.mtimes([A_i.T, ca.diag(sig_g), A_i])
        lbx, ubx = bounds
        dist_x = np.minimum(v - lbx, ubx - v)
        sig_x = np.minimum(np.abs(w["lam_x"]) / np.maximum(dist_x, 1e-12), cap)
        held = lbx == ubx
        H_all = H
        H = H + ca.diag(np.where(held, 0.0, sig_x))
        A_e = A[np.flatnonzero(eq).tolist(), :]
        return _KKT(H, A_e, held, self._theta_indices()), H_all, A_e

    def _covariance(self, w: dict, bounds: tuple, probes: int = 8) -> tuple[np.ndarray, float]:
        """Covariance of the scaled free parameters, and the effective number of fitted
        parameters: the trace of the hat matrix ``J P J^T`` (``P`` the primal block of the
        inverse KKT matrix), estimated with ``probes`` Rademacher vectors (Hutchinson; for a
        projection of rank p its standard error is sqrt(2 p / probes))."""
        tr = self.tr
        kkt, _, _ = self._kkt(w, bounds)
        J, _ = self._residual_jacobian(w["x"])
        theta = self._theta_indices()
        lbx, ubx = bounds
        free_theta = theta[~(lbx[theta] == ubx[theta])]
        rng = np.random.default_rng(12345)
        Z = rng.choice([-1.0, 1.0], size=(J.shape[0], probes))
        rhs = np.zeros((tr.n_var, len(free_theta) + probes))
        rhs[free_theta, np.arange(len(free_theta))] = 1.0
        rhs[:, len(free_theta):] = np.array(ca.mtimes(J.T, ca.DM(Z)))
        X = kkt.solve(rhs)
        if not np.all(np.isfinite(X)):
            return np.full((len(theta),) * 2, np.nan), float("nan")
        p_eff = float(np.mean(np.sum(rhs[:, len(free_theta):] * X[:, len(free_theta):],
                                     axis=0)))
        cov = np.zeros((len(theta), len(theta)))
        pos = np.searchsorted(theta, free_theta) if np.all(np.diff(theta) > 0) else \
            np.array([list(theta).index(i) for i in free_theta])
        cov[np.ix_(pos, pos)] = X[free_theta][:, :len(free_theta)]
        return cov, p_eff

    def score_test(self, result: FitResult, names: list[str]) -> dict[str, dict]:
        """Lagrange-multiplier (score) test of shared parameters held fixed in ``result``.

        For each name (a shared free parameter whose bounds are equal, i.e. held at its value),
        without refitting: ``score`` = dL/dtheta at the optimum (envelope theorem: the slope of
        the optimal objective 1/2 chi^2 in that parameter, the others and every input and state
        re-optimised), ``information`` S = the curvature of the optimal chi^2/2 in it (the
        Schur complement of the Gauss-Newton KKT matrix; 1/S is the variance the parameter
        would have if freed), ``statistic`` = score^2 / S (chi^2 with one degree of freedom
        when the parameter's value is right and the data's sigmas are true: the drop of chi^2
        that freeing it would give, to first order), ``step`` = -score / S (the one-step
        estimate of its change), ``stderr`` = sqrt(1/S), all in physical units, and
        ``signature``: the change of the normalised residual vector per unit change of the
        parameter, the rest re-optimised (for telling candidates apart: parallel signatures
        cannot be told apart by these data).
        """
        tr, w = self.tr, result.warm
        bounds = result.bounds or (tr.lbx, tr.ubx)
        cols = [self.tr.free_names.index(n) for n in names]
        for n, j in zip(names, cols):
            if bounds[0][j] != bounds[1][j]:
                raise ValueError(f"{n} is free in this fit; the score test is for held ones")
        kkt, H, A_e = self._kkt(w, bounds)
        J, _ = self._residual_jacobian(w["x"])
        g = np.array(self._grad(w["x"])).ravel()
        A = ca.DM(self.jac_g(w["x"], ca.DM())[1])
        grad_l = g + np.array(ca.mtimes(A.T, ca.DM(w["lam_g"]))).ravel()
        Hc = np.array(ca.densify(H[:, cols]))
        Ac = np.array(ca.densify(A_e[:, cols]))
        h_cc = Hc[cols, np.arange(len(cols))]
        Y, Ym = kkt.solve(Hc, Ac, multipliers=True)
        S = h_cc - np.sum(Hc[~kkt.held] * Y[~kkt.held], axis=0) - np.sum(Ac * Ym, axis=0)
        dw = -Y
        dw[cols, np.arange(len(cols))] = 1.0
        sig = np.array(ca.mtimes(J, ca.DM(dw)))
        out = {}
        for k, (n, j) in enumerate(zip(names, cols)):
            sc = tr.theta_scale[j]
            s_k, S_k = grad_l[j], max(S[k], 1e-300)
            out[n] = {"score": s_k / sc, "information": S_k / sc**2,
                      "statistic": s_k**2 / S_k, "step": -s_k / S_k * sc,
                      "stderr": sc / np.sqrt(S_k), "signature": sig[:, k] / sc}
        return out

    def _result(self, w: dict, stats: dict, bounds: tuple) -> FitResult:
        tr = self.tr
        segs = [self._segment_fit(w["x"], s) for s in range(len(tr.problem.segments))]
        chi2 = float(sum(np.nansum(r**2) for sf in segs for r in sf.residual.values()))
        n_res = int(sum(np.sum(np.isfinite(r)) for sf in segs for r in sf.residual.values()))
        cov, n_free = self._covariance(w, bounds) if stats["success"] else \
            (np.full((tr.ng + tr.nl * len(segs),) * 2, np.nan), float("nan"))
        names = list(tr.free_names) + [f"{seg.name}:{n}" for seg in tr.problem.segments
                                       for n in tr.local_names]
        scale = np.concatenate([tr.theta_scale[:tr.ng]] +
                               [tr.theta_scale[tr.ng:]] * len(segs))
        cov = cov * np.outer(scale, scale)
        est = {n: float(w["x"][j]) * tr.theta_scale[j] for j, n in enumerate(tr.free_names)}
        for s, (seg, ix) in enumerate(zip(tr.problem.segments, tr.seg_index)):
            for j, n in enumerate(tr.local_names):
                est[f"{seg.name}:{n}"] = float(w["x"][ix["blocks"]["TH"][j, 0]]) * \
                    tr.theta_scale[tr.ng + j]
        return FitResult(est, names, cov, segs, chi2, n_res, n_free, stats, w, bounds)


def fit(problem: FitProblem, ipopt: dict | None = None, progress=None) -> FitResult:
    """Transcribe ``problem``, solve it with IPOPT and return the :class:`FitResult`."""
    return EstimationSolver(EstimationTranscription(problem), ipopt, progress).solve()


def independent(problem: FitProblem) -> bool:
    """Whether the segments of ``problem`` share nothing free (every shared parameter held at
    equal bounds), so that each can be solved on its own with the same result."""
    return all(lb == ub for lb, ub in problem.free.values())


def solve_segments(problem: FitProblem, ipopt: dict | None = None, progress=None,
                   strategy: Callable[[EstimationSolver], FitResult] | None = None
                   ) -> tuple[FitResult, list[tuple[EstimationSolver, FitResult]]]:
    """Solve a problem whose segments are :func:`independent` one segment at a time and merge
    the results into the :class:`FitResult` of the whole (chi^2, residual and fitted-value
    counts add up, the local parameters' covariance is block-diagonal; ``stats``: the worst
    status, the largest iteration count, summed times, and ``failed``: the names of the
    segments that did not converge -- every segment is solved, so all of them are named).
    ``strategy``: how a segment's solver is solved (default :meth:`EstimationSolver.solve`
    from the guess; e.g. stages, restarts).  The segments
    share one compiled derivative library.  Also returns each segment's solver and result (for
    score tests)."""
    import dataclasses

    if not independent(problem):
        raise ValueError("the segments share free parameters; solve them together")
    parts = []
    for seg in problem.segments:
        sub = dataclasses.replace(problem, segments=[seg])
        solver = EstimationSolver(EstimationTranscription(sub), ipopt, progress)
        parts.append((solver, strategy(solver) if strategy else solver.solve()))
    return merge_results(list(problem.free), [r for _, r in parts]), parts


def merge_results(free: list[str], results: list[FitResult]) -> FitResult:
    """The :class:`FitResult` of independent segment fits together (``free``: the shared
    parameters, all held or fitted alike in each): chi^2, residual and fitted-value counts add
    up, the local parameters' covariance is block-diagonal; ``stats``: the worst status, the
    largest iteration count, summed times, ``failed`` (the segments that did not converge)."""
    ng = len(free)
    names = list(free) + [n for r in results for n in r.names[ng:]]
    cov = np.zeros((len(names), len(names)))
    est = dict(results[0].estimates)
    i = ng
    for r in results:
        k = len(r.names) - ng
        cov[i:i + k, i:i + k] = r.covariance[ng:, ng:]
        est.update(r.estimates)
        i += k
    bad = [r for r in results if not r.stats["success"]]
    stats = dict((bad or results)[0].stats)
    stats.update(iterations=max(r.stats["iterations"] for r in results),
                 iterations_total=sum(r.stats["iterations"] for r in results),
                 solve_time_s=sum(r.stats["solve_time_s"] for r in results),
                 build_time_s=sum(r.stats.get("build_time_s", 0.0) for r in results),
                 objective=sum(r.stats["objective"] for r in results),
                 segments_solved=len(results),
                 failed=[r.segments[0].name for r in results if not r.stats["success"]])
    return FitResult(est, names, cov, [s for r in results for s in r.segments],
                     sum(r.chi2 for r in results), sum(r.n_residuals for r in results),
                     sum(r.n_free for r in results), stats)


def profile_fit(parts: list[tuple[EstimationSolver, FitResult]], name: str,
                bounds: tuple[float, float], start: float, information: float,
                tol: float = 1e-3, max_iter: int = 15) -> FitResult:
    """Fit one shared parameter ``name`` over independent segments, each kept in its own
    solver: Newton's method on the profile objective ``F(theta) = sum_s F_s(theta)``, each
    ``F_s`` a segment's optimum with ``theta`` held (a warm re-solve), whose slope is the
    segment's score (the envelope theorem: :meth:`EstimationSolver.score`).  The curvature
    starts at ``information`` (the sum of the segments' score-test information at ``start``)
    and is updated by secants; a step that raises ``F`` is halved.  The same optimum as the
    joint fit of all segments with ``name`` free (the joint problem's KKT conditions are the
    segments' plus ``sum_s score_s = 0``), at the memory of the largest segment instead of all.

    Returns the merged :class:`FitResult` at the optimum (``theta``'s variance the inverse
    curvature; ``stats['profile']``: each iterate's value, summed score and ``F``; ``success``
    False if a re-solve failed or the iteration did not settle within ``max_iter``).
    """
    lo, hi = bounds
    theta, H = float(np.clip(start, lo, hi)), max(float(information), 1e-300)
    warms = [r.warm for _, r in parts]

    def at(value):
        res = [s.solve(w, free={name: (value, value)}) for (s, _), w in zip(parts, warms)]
        ok = all(r.stats["success"] for r in res)
        score = sum(s.score(r, [name])[name] for (s, _), r in zip(parts, res)) if ok else np.nan
        return res, ok, score, sum(r.stats["objective"] for r in res)

    res, ok, g, F = at(theta)
    trace, iterations = [(theta, g, F)], sum(r.stats["iterations"] for r in res)
    converged = False
    for _ in range(max_iter):
        if not ok:
            break
        step = -g / H
        new = float(np.clip(theta + step, lo, hi))
        if abs(new - theta) <= tol / np.sqrt(H):
            converged = True
            break
        for _half in range(4):
            res2, ok2, g2, F2 = at(new)
            iterations += sum(r.stats["iterations"] for r in res2)
            if ok2 and F2 <= F + 1e-9 * abs(F):
                break
            new = theta + 0.5 * (new - theta)
        if not ok2:
            ok = False
            break
        if abs(new - theta) > 0 and (g2 - g) / (new - theta) > 0:
            H = (g2 - g) / (new - theta)            # the secant: the profile's curvature
        warms = [r.warm for r in res2]
        theta, res, g, F = new, res2, g2, F2
        trace.append((theta, g, F))
    merged = merge_results(list(parts[0][0].tr.problem.free), res)
    j = merged.names.index(name)
    merged.estimates[name] = theta
    merged.covariance[j, j] = 1.0 / H
    merged.n_free += 1.0
    merged.stats.update(success=bool(ok and converged), iterations=iterations,
                        profile=[{"value": t, "score": s, "objective": f} for t, s, f in trace])
    if ok and not converged:
        merged.stats["status"] = "Profile_Not_Settled"
    return merged


def merged_score_test(parts: list[tuple[EstimationSolver, FitResult]],
                      names: list[str]) -> dict[str, dict]:
    """:meth:`EstimationSolver.score_test` over independent segments: scores and information
    add up (the segments' data are independent), signatures are concatenated."""
    tests = [solver.score_test(res, names) for solver, res in parts]
    out = {}
    for n in names:
        s = sum(t[n]["score"] for t in tests)
        info = max(sum(t[n]["information"] for t in tests), 1e-300)
        out[n] = {"score": s, "information": info, "statistic": s * s / info,
                  "step": -s / info, "stderr": 1.0 / np.sqrt(info),
                  "signature": np.concatenate([t[n]["signature"] for t in tests])}
    return out


def merged_warm(parts: list[tuple[EstimationSolver, FitResult]]) -> dict:
    """The primal and dual values of independent segment fits (:func:`solve_segments`) as a
    warm start of the joint problem of all segments: its decision vector is the shared
    parameters, then each segment's block, and its constraints are each segment's in turn
    (:class:`EstimationTranscription`).  A shared parameter's bound multiplier is the sum of the
    segments' (the joint objective is the sum of theirs)."""
    ng = parts[0][0].tr.ng
    x = [parts[0][1].warm["x"][:ng]] + [r.warm["x"][ng:] for _, r in parts]
    lam_p = sum(r.warm["lam_x"][:ng] for _, r in parts)
    lam_x = [lam_p] + [r.warm["lam_x"][ng:] for _, r in parts]
    out = {"x": np.concatenate(x), "lam_x": np.concatenate(lam_x),
           "lam_g": np.concatenate([r.warm["lam_g"] for _, r in parts])}
    if all("lbx" in r.warm for _, r in parts):
        for k in ("lbx", "ubx"):
            out[k] = np.concatenate([parts[0][1].warm[k][:ng]] +
                                    [r.warm[k][ng:] for _, r in parts])
    return out
