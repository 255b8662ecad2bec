"""The transcription's NLP in stage order, solved by fatrop (``--solver fatrop``).

fatrop (Vanroye, Sathya, De Schutter & Decré, "FATROP: a fast constrained optimal control
problem solver for robot trajectory optimization and control", IROS 2023; shipped with CasADi
3.8) is an interior-point method whose linear algebra is a Riccati recursion over the stages of
an optimal control problem instead of a sparse factorisation of the whole KKT matrix.  It needs
the NLP in stage order:

* variables ``[x_0, u_0, x_1, u_1, ..., x_N]``: here the stage state ``x_k`` is the states at
  mesh node ``k`` and the stage "control" ``u_k`` is everything else of interval ``k`` (its
  collocation-point states, its controls and algebraics);
* constraints, per stage, the gap ``x_{k+1} - F(x_k, u_k) = 0`` (the continuity rows, linear)
  and then the stage's path constraints (its collocation, algebraic and inequality rows).

A closed lap's periodicity (``x_N = x_0``) couples the last stage to the first, which a stage
recursion cannot hold.  Carrying a copy of the start state along as extra states (``c_0 = x_0``,
``c_{k+1} = c_k``, ``x_N = c_N``) makes it stage-wise, but fatrop 1.1.8 did not get past its
first iteration on it (FSG, 20 and 60 intervals, minutes), so closed laps are refused with a
message and solved by IPOPT.

:class:`StageNLP` builds this from a :class:`ocp.transcription.Transcription` (no model
knowledge) and behaves like the IPOPT ``nlpsol`` Function of :mod:`ocp.solve`: called with the
transcription's ``x0``, bounds and multipliers, it returns them in the transcription's order.
CasADi's fatrop interface does not take the transcription's compiled per-interval derivatives
(the ``jac_g``/``hess_lag`` options of IPOPT's), so the NLP is expanded to SX and CasADi derives
it again: slower to build and to evaluate (measured by ``bench/bench_solve.py --solvers
ipopt,fatrop``; figures in the README).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.errors import InputError
from ocp.derivatives import local_layout

# IPOPT options with the same meaning in fatrop; the others (MUMPS, wall time, ...) do not apply.
SHARED_OPTIONS = ("tol", "max_iter", "mu_init")


class StageNLP:
    """fatrop on the stage-ordered NLP of ``tr``, called like an IPOPT ``nlpsol`` Function.

    Parameters
    ----------
    tr : Transcription
        The transcribed problem; open (no periodic states).
    ipopt : dict
        The IPOPT options of the solve; those of :data:`SHARED_OPTIONS` are passed on.

    Raises
    ------
    InputError
        For a closed lap (periodic states), see the module docstring.
    """

    def __init__(self, tr, ipopt: dict):
        if tr.problem.periodic:
            raise InputError("--solver fatrop solves open events (skid-pad, acceleration); a "
                             "closed lap couples its end to its start, which fatrop's stage "
                             "recursion cannot hold: use --solver ipopt (the default)")
        self.tr = tr
        N, nx = tr.grid.n_intervals, tr.nx
        var, path = local_layout(tr)
        X = np.array(tr.split(ca.DM(np.arange(tr.V.numel())))["X"], dtype=int)
        order = np.concatenate([*var, X[:, N]])          # stage order: x_k, then the rest of k
        self.w_of_v = np.empty_like(order)
        self.w_of_v[order] = np.arange(len(order))
        off = nx * N * len(tr.grid.tau)                   # the continuity rows (the gaps)
        self.rows = np.concatenate([np.concatenate([off + k * nx + np.arange(nx), path[k]])
                                    for k in range(N)])
        W = ca.MX.sym("W", len(order))
        f, g = ca.Function("fg", [tr.V, tr.P], [tr.f, tr.g])(W[self.w_of_v.tolist()], tr.P)
        self.lbg, self.ubg = tr.lbg[self.rows], tr.ubg[self.rows]
        fatrop = {"print_level": 0, **{k: ipopt[k] for k in SHARED_OPTIONS if k in ipopt}}
        opts = {"structure_detection": "manual", "N": N, "nx": [nx] * (N + 1),
                "nu": [var.shape[1] - nx] * N + [0], "ng": [path.shape[1]] * N + [0],
                "equality": (self.lbg == self.ubg).tolist(), "expand": True,
                "print_time": False, "fatrop": fatrop}
        self.solver = ca.nlpsol("mintime_fatrop", "fatrop",
                                {"x": W, "p": tr.P, "f": f, "g": g[self.rows.tolist()]}, opts)
        self._stats: dict = {}

    def __call__(self, **args) -> dict:
        """Solve from ``x0`` (the transcription's order; multipliers are not used) with the
        bounds ``lbx``, ``ubx`` and parameters ``p``; ``x``, ``f``, ``lam_x``, ``lam_g`` in the
        transcription's order."""
        bounds = {}
        for key in ("x0", "lbx", "ubx"):
            w = np.empty(len(self.w_of_v))
            w[self.w_of_v] = np.asarray(args[key], dtype=float).ravel()
            bounds[key] = w
        res = self.solver(**bounds, p=args["p"], lbg=self.lbg, ubg=self.ubg)
        self._stats = self.solver.stats()
        lam_g = np.zeros(self.tr.g.numel())
        lam_g[self.rows] = np.array(res["lam_g"]).ravel()
        return {"x": ca.DM(np.array(res["x"]).ravel()[self.w_of_v]), "f": res["f"],
                "lam_x": ca.DM(np.array(res["lam_x"]).ravel()[self.w_of_v]),
                "lam_g": ca.DM(lam_g)}

    def stats(self) -> dict:
        """IPOPT-like stats of the last call: ``return_status``, ``success``, ``iter_count``."""
        st = self._stats
        ok = bool(st.get("success"))
        return {"return_status": "Solve_Succeeded" if ok else
                f"fatrop_failed (return status {st.get('return_status')})",
                "success": ok, "iter_count": int(st.get("iter_count", -1))}
