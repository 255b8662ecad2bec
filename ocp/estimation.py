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

import casadi as ca
import numpy as np

from ocp.derivatives import _assemble, _scatter
from ocp.estimation_derivatives import _KKT, estimation_derivatives
from ocp.estimation_problem import FitProblem
from ocp.estimation_result import FitResult, SegmentFit
from ocp.estimation_transcription import EstimationTranscription
from ocp.solve import DEFAULT_IPOPT, WARM_IPOPT, _Progress, ipopt_solver, run_ipopt
from ocp.transcription import _scales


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
