"""The per-interval functions of the estimation transcription: the model's measured quantities
at the collocation points, their residuals against the data and the rates' end derivatives."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.model import Model
from ocp.transcription import _scales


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
