"""Parametric sensitivity of a solved NLP: d phi(x*(p), p) / dp at the optimum.

For the NLP ``min f(x, p)  s.t.  lbg <= g(x, p) <= ubg,  lbx <= x <= ubx`` solved at ``p`` with
optimum ``x*`` and multipliers ``lam_g``, ``lam_x`` (CasADi's convention: positive at an upper
bound), the optimum moves with ``p`` so that the KKT conditions stay satisfied (Fiacco 1976,
*Sensitivity analysis for nonlinear programming using penalty methods*, Math. Programming 10;
the method of sIPOPT: Pirnay, López-Negrete & Biegler 2012, *Optimal sensitivity based on
IPOPT*, Math. Prog. Comp. 4).  We differentiate IPOPT's own primal-dual equations at its final
iterate, the barrier KKT system

    [ H + Sigma_x   A^T   ] [ dx/dp   ]      [ d(grad_x L)/dp ]
    [ A            -D_g   ] [ dlam/dp ]  = - [ d g / dp       ]

with ``L = f + lam_g' g`` the Lagrangian, ``H`` its Hessian in ``x`` (exact), ``A`` the
constraint Jacobian, ``Sigma_x = |lam_x| / distance to the bound`` of every bounded variable and
``D_g = distance / |lam_g|`` of every inequality row (0 for equality rows; rows with
``D_g > DROP`` are decoupled and left out; fixed variables ``lbx == ubx`` are held).  A strongly
active bound has ``Sigma -> inf`` (``dx = 0``: held), an inactive one ``Sigma -> 0``: in the limit
of IPOPT's barrier parameter (~1e-9 at ``tol`` 1e-8) this is the active-set sensitivity, but it
stays nonsingular where the active-set matrix is not -- a state held at its bound on every
collocation point makes that interval's collocation rows linearly dependent (no LICQ), as the
brake pedal at zero does.  Weakly active bounds (multiplier and distance both ~sqrt(mu)) get the
derivative interpolated between the two one-sided ones; their count is reported
(:attr:`KKTSensitivity.weak`).  For a scalar (or a few) ``phi(x, p)`` the adjoint form needs one
solve whatever the number of parameters: solve ``K y = [phi_x; 0]`` (``K`` is symmetric), then

    d phi / dp = phi_p - d/dp [ y_x' grad_x L(x*, lam*, p) + y_g' g(x*, p) ]

where the bracket is differentiated at fixed ``x*``, ``lam*``, ``y`` (a forward-over-reverse
second derivative: one sweep for all parameters).  ``K`` is factorised once by sparse QR
(CasADi's ``qr`` Linsol, as :mod:`ocp.estimation`).

This module knows nothing of vehicles (``ocp`` never imports ``vehicle``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

# IPOPT's default bound_relax_factor: its barrier measures the distance to bounds moved out by
# this fraction of max(1, |bound|).
RELAX = 1e-8
# An inequality row whose barrier compliance (distance / multiplier) exceeds this is decoupled
# from the solution: left out of the KKT system (its multiplier's change is nil).
DROP = 1e6
SINGULAR = ("the KKT matrix at the optimum is singular: the optimum does not depend smoothly "
            "on the parameters (a degenerate optimum)")

# Margin of the "weakly active" count: multiplier and distance both below this (scaled NLP).
WEAK = 1e-4


@dataclass
class NLPPoint:
    """A solved NLP: the point and the bounds it was solved with (all in the NLP's variables).

    Attributes
    ----------
    x, lam_x, lam_g : numpy.ndarray
        Optimal primal values and multipliers (``Solution.warm`` holds the three).
    p : numpy.ndarray
        Parameter values of the solve.
    lbx, ubx, lbg, ubg : numpy.ndarray
        Bounds of the variables and of the constraints.
    """

    x: np.ndarray
    lam_x: np.ndarray
    lam_g: np.ndarray
    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


@dataclass
class Gradients:
    """Derivatives of ``k`` functions of the optimum with respect to the parameters and to every
    bound (rows: the functions; see :meth:`KKTSensitivity.gradients`)."""

    p: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray


def active_set(value: np.ndarray, lam: np.ndarray, lb: np.ndarray, ub: np.ndarray,
               active_ratio: float = 1.0) -> tuple[np.ndarray, np.ndarray, int]:
    """Which bounds of ``value`` hold as equalities at an interior-point optimum.

    Parameters
    ----------
    value, lam, lb, ub : numpy.ndarray
        Values, their multipliers (positive at the upper bound) and bounds.
    active_ratio : float
        A bound is active when ``|lam| > active_ratio * distance to it``.

    Returns
    -------
    fixed : numpy.ndarray of bool
        Equal bounds (``lb == ub``): always held.
    active : numpy.ndarray of bool
        Inequalities whose bound on the multiplier's side is active.
    weak : int
        How many of the inequalities have multiplier and distance both below :data:`WEAK`.
    """
    value, lam = np.asarray(value, float), np.asarray(lam, float)
    lb, ub = np.asarray(lb, float), np.asarray(ub, float)
    fixed = lb == ub
    with np.errstate(invalid="ignore"):
        dist = np.where(lam > 0, ub - value, value - lb)
    dist = np.where(np.isfinite(dist), np.maximum(dist, 0.0), np.inf)
    active = ~fixed & (np.abs(lam) > active_ratio * dist)
    weak = int(np.sum(~fixed & (np.abs(lam) < WEAK) & (dist < WEAK)))
    return fixed, active, weak


def _barrier_weight(value: np.ndarray, lam: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                    relax: float = RELAX) -> np.ndarray:
    """IPOPT's primal-dual barrier weight ``Sigma = |lam| / distance`` of every bounded value:
    the distance to the bound on the multiplier's side (positive: upper), relaxed as IPOPT
    relaxes it (``bound_relax_factor``).  Zero where the multiplier is zero."""
    value, lam = np.asarray(value, float), np.asarray(lam, float)
    lb, ub = np.asarray(lb, float), np.asarray(ub, float)
    with np.errstate(invalid="ignore"):
        bound = np.where(lam > 0, ub, lb)
        dist = np.where(lam > 0, ub - value, value - lb)
    dist = dist + relax * np.maximum(1.0, np.abs(np.where(np.isfinite(bound), bound, 0.0)))
    dist = np.where(np.isfinite(dist), np.maximum(dist, 1e-300), np.inf)
    return np.abs(lam) / dist


def _full_hessian(H: ca.DM) -> ca.DM:
    """The symmetric matrix of a Hessian given by one triangle (or already full)."""
    sp = H.sparsity()
    if sp.is_triu() or sp.is_tril():
        return H + H.T - ca.diag(ca.diag(H))
    if float(ca.mmax(ca.fabs(H - H.T))) > 1e-12 * (1.0 + float(ca.mmax(ca.fabs(H)))):
        raise ValueError("hess_lag gives neither one triangle nor a symmetric matrix")
    return H


class KKTSensitivity:
    """The primal-dual KKT matrix of a solved NLP, factorised once; gives d phi/dp.

    Parameters
    ----------
    x, p : casadi.MX or casadi.SX
        The NLP's variable and parameter symbols.
    f, g : casadi.MX or casadi.SX
        Objective and constraints, expressions of ``x`` and ``p`` (as given to ``nlpsol``).
    point : NLPPoint
        The optimum and the bounds it was solved with.
    jac_g, hess_lag : casadi.Function, optional
        The NLP's own ``jac_g(x, p) -> (g, jac_g_x)`` and ``hess_lag(x, p, lam_f, lam_g) ->
        hess`` (one triangle or full), as given to ``nlpsol`` (e.g. the structured ones of
        :func:`ocp.derivatives.structured_derivatives`); derived from ``f``, ``g`` if omitted.
    active_ratio : float
        See :func:`active_set` (only for the counts of :attr:`counts`).
    relax : float
        IPOPT's ``bound_relax_factor`` of the solve (default its default, 1e-8).
    drop : float
        Inequality rows with ``D_g`` above this are left out.

    Raises
    ------
    ValueError
        If the sizes of ``point`` do not match the NLP, or the KKT matrix is singular (no
        unique sensitivity).
    """

    def __init__(self, x, p, f, g, point: NLPPoint, jac_g: ca.Function | None = None,
                 hess_lag: ca.Function | None = None, active_ratio: float = 1.0,
                 relax: float = RELAX, drop: float = DROP):
        self.x_sym, self.p_sym, self.f, self.g = x, p, f, g
        self.point = pt = point
        self.n, self.m, self.np = x.numel(), g.numel(), p.numel()
        self._check_sizes()
        xf, active_x, weak_x = active_set(pt.x, pt.lam_x, pt.lbx, pt.ubx, active_ratio)
        gval = self._g_value()
        gf, active_g, weak_g = active_set(gval, pt.lam_g, pt.lbg, pt.ubg, active_ratio)
        sigma_x = _barrier_weight(pt.x, pt.lam_x, pt.lbx, pt.ubx, relax)
        with np.errstate(divide="ignore"):
            d_g = 1.0 / _barrier_weight(gval, pt.lam_g, pt.lbg, pt.ubg, relax)
        d_g[gf] = 0.0
        self.held = xf                                  # fixed variables: dx = 0
        self.rows = np.flatnonzero(d_g <= drop)         # rows that bind (the rest decouple)
        self.free = np.flatnonzero(~self.held)
        self.weak = weak_x + weak_g
        self.counts = {"variables": self.n, "fixed": int(xf.sum()),
                       "active_bounds": int(active_x.sum()), "constraints": self.m,
                       "equality_rows": int(gf.sum()), "active_rows": int(active_g.sum()),
                       "kept_rows": len(self.rows), "weakly_active": self.weak}
        keep = np.zeros(self.m, bool)
        keep[self.rows] = True
        self.lam = np.where(keep, pt.lam_g, 0.0)        # decoupled rows carry no multiplier
        H, A = self._matrices(jac_g, hess_lag)
        W, R = self.free.tolist(), self.rows.tolist()
        held = np.flatnonzero(self.held).tolist()
        self._held_cols = ca.vertcat(H[W, held], A[R, held])   # fixed variables' columns
        self.sigma_x, self._lower_x = sigma_x, pt.lam_x < 0
        self._lower_g = pt.lam_g < 0
        H = H[W, W] + ca.DM(ca.Sparsity.diag(len(W)), sigma_x[self.free])
        D = ca.DM(ca.Sparsity.diag(len(R)), -d_g[self.rows])
        self.K = ca.sparsify(ca.blockcat([[H, A[R, W].T], [A[R, W], D]]))
        self._lin = ca.Linsol("sensitivity_kkt", "qr", self.K.sparsity())
        try:
            self._lin.sfact(self.K)
            self._lin.nfact(self.K)
        except RuntimeError:
            raise ValueError(SINGULAR) from None
        self._mixed = None

    def _check_sizes(self) -> None:
        pt = self.point
        for name, size in (("x", self.n), ("lam_x", self.n), ("lbx", self.n), ("ubx", self.n),
                           ("lam_g", self.m), ("lbg", self.m), ("ubg", self.m), ("p", self.np)):
            if np.asarray(getattr(pt, name)).size != size:
                raise ValueError(f"NLPPoint.{name} has {np.asarray(getattr(pt, name)).size} "
                                 f"values; the NLP has {size}")

    def _g_value(self) -> np.ndarray:
        fn = ca.Function("sens_g", [self.x_sym, self.p_sym], [self.g])
        return np.array(fn(self.point.x, self.point.p)).ravel()

    def _matrices(self, jac_g, hess_lag) -> tuple[ca.DM, ca.DM]:
        """Lagrangian Hessian (full, symmetric) and constraint Jacobian at the optimum."""
        x, p, pt = self.x_sym, self.p_sym, self.point
        if jac_g is None:
            jac_g = ca.Function("sens_jac_g", [x, p], [self.g, ca.jacobian(self.g, x)])
        if hess_lag is None:
            lf, lg = type(x).sym("lam_f"), type(x).sym("lam_g", self.m)
            hess = ca.hessian(lf * self.f + ca.dot(lg, self.g), x)[0]
            hess_lag = ca.Function("sens_hess", [x, p, lf, lg], [hess])
        A = ca.DM(jac_g(pt.x, pt.p)[1])
        H = _full_hessian(ca.DM(hess_lag(pt.x, pt.p, 1.0, self.lam)))
        return H, A

    def _solve(self, rhs: np.ndarray) -> np.ndarray:
        """Solve ``K z = rhs`` (columns); ValueError if K is singular."""
        z = np.array(self._lin.solve(self.K, ca.DM(rhs)))
        resid = np.array(ca.mtimes(self.K, ca.DM(z))) - rhs
        scale = 1.0 + np.max(np.abs(rhs))
        if not np.all(np.isfinite(z)) or np.max(np.abs(resid), initial=0.0) > 1e-6 * scale:
            raise ValueError(SINGULAR)
        return z

    def _mixed_function(self) -> ca.Function:
        """``(x, p, lam, yx, yc) -> d/dp [yx' grad_x L + yc' g]`` at fixed x, lam, y."""
        if self._mixed is None:
            x, p = self.x_sym, self.p_sym
            S = type(x)
            lam, yx, yc = S.sym("lam", self.m), S.sym("yx", self.n), S.sym("yc", self.m)
            lag = self.f + ca.dot(lam, self.g)
            psi = ca.jtimes(lag, x, yx) + ca.dot(yc, self.g)
            self._mixed = ca.Function("sens_mixed", [x, p, lam, yx, yc],
                                      [ca.densify(ca.gradient(psi, p))])
        return self._mixed

    def gradient(self, phi: ca.Function) -> np.ndarray:
        """Total derivative of ``phi(x, p)`` along the optimum: d phi(x*(p), p) / dp.

        Parameters
        ----------
        phi : casadi.Function
            Inputs ``(x, p)`` (the NLP's sizes), one output of ``k`` values (a column).

        Returns
        -------
        numpy.ndarray
            ``k x np`` (a 1-D array of ``np`` values if ``k`` is 1).
        """
        grads = self.gradients(phi)
        return grads.p[0] if grads.p.shape[0] == 1 else grads.p

    def gradients(self, phi: ca.Function) -> "Gradients":
        """d phi(x*, p)/dp and d phi/d(bound) of every bound, from one adjoint solve.

        The derivative with respect to a bound is that of moving the bound alone: for a bound
        on the multiplier's side ``y_x Sigma_x`` (variables) or ``y_g`` (rows), 0 on the other
        side (in the limit of IPOPT's barrier, the inactive side's).  An equality row or a fixed
        variable has one value, given for both its bounds (moving both together).  All in the
        NLP's own (scaled) variables: divide by the scale to get it per physical unit.

        Returns
        -------
        Gradients
            ``p`` (``k x np``), ``lbx``, ``ubx`` (``k x n``), ``lbg``, ``ubg`` (``k x m``).
        """
        if phi.n_in() != 2 or phi.numel_in(0) != self.n or phi.numel_in(1) != self.np:
            sizes = [phi.numel_in(i) for i in range(phi.n_in())]
            raise ValueError(f"phi must be a Function of (x, p) with {self.n} and {self.np} "
                             f"values; got inputs of {sizes}")
        pt = self.point
        xs, ps = ca.MX.sym("x", self.n), ca.MX.sym("p", self.np)
        out = phi(xs, ps)
        d = ca.Function("sens_phi", [xs, ps], [ca.densify(ca.jacobian(out, xs)),
                                              ca.densify(ca.jacobian(out, ps))])
        phi_x, phi_p = (np.array(a) for a in d(pt.x, pt.p))
        k, nf = phi_x.shape[0], len(self.free)
        rhs = np.vstack([phi_x[:, self.free].T, np.zeros((len(self.rows), k))])
        z = self._solve(rhs)
        mixed = self._mixed_function()
        dp = phi_p.copy()
        yx, yg = np.zeros((k, self.n)), np.zeros((k, self.m))
        yx[:, self.free] = z[:nf].T
        yg[:, self.rows] = z[nf:].T
        for j in range(k):
            dp[j] -= np.array(mixed(pt.x, pt.p, self.lam, yx[j], yg[j])).ravel()
        bx = yx * self.sigma_x
        held = np.flatnonzero(self.held)
        bx[:, held] = phi_x[:, held] - np.array(ca.mtimes(ca.DM(z.T), self._held_cols))
        lbx = np.where(self._lower_x | self.held, bx, 0.0)
        ubx = np.where(~self._lower_x | self.held, bx, 0.0)
        eq = self.point.lbg == self.point.ubg
        lbg = np.where(self._lower_g | eq, yg, 0.0)
        ubg = np.where(~self._lower_g | eq, yg, 0.0)
        return Gradients(dp, lbx, ubx, lbg, ubg)

    def primal(self) -> np.ndarray:
        """The whole primal sensitivity dx*/dp (``n x np``; zero rows at fixed variables).

        One solve per parameter (the factorisation is shared); for a few scalar functions of
        the optimum, :meth:`gradient` is cheaper.
        """
        x, p, pt = self.x_sym, self.p_sym, self.point
        S = type(x)
        lam = S.sym("lam", self.m)
        grad_l = ca.gradient(self.f + ca.dot(lam, self.g), x)
        blocks = ca.Function("sens_blocks", [x, p, lam],
                             [ca.densify(ca.jacobian(grad_l, p)),
                              ca.densify(ca.jacobian(self.g, p))])
        lxp, gp = (np.array(a) for a in blocks(pt.x, pt.p, self.lam))
        rhs = -np.vstack([lxp[self.free], gp[self.rows]])
        z = self._solve(rhs)
        dx = np.zeros((self.n, self.np))
        dx[self.free] = z[:len(self.free)]
        return dx
