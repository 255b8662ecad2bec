"""The time-domain least-squares transcription of a :class:`FitProblem`: variables, constraints,
bounds, priors and the first guess, laid out segment by segment."""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.estimation_functions import fit_interval_function, measured_value_function
from ocp.estimation_problem import FitProblem
from ocp.transcription import make_grid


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
