"""Solving a transcription with IPOPT (MUMPS, exact Hessian assembled interval by interval), or
with fatrop on the same NLP in stage order (:mod:`ocp.fatrop`)."""

from __future__ import annotations

import os
import time
from typing import Callable

import casadi as ca
import numpy as np

from ocp.errors import InputError
from ocp.derivatives import NLPSOL_OPTIONS, structured_derivatives
from ocp.solution import Solution
from ocp.transcription import Transcription

# Monotone barrier from mu = 0.01: on the vehicle problems the adaptive strategy drives mu to its
# floor while still far from the optimum and then crawls (skid-pad: > 400 iterations against 63).
DEFAULT_IPOPT = {
    "linear_solver": "mumps",
    "tol": 1e-8,
    "acceptable_tol": 1e-6,
    "max_iter": 1000,
    "mu_strategy": "monotone",
    "mu_init": 1e-2,
    # MUMPS' own scaling (MC64 permuting scaling and its row/column scaling) costs more than it
    # gives on these already-scaled, banded KKT systems: skid-pad 59 iterations against 108.
    "mumps_permuting_scaling": 0,
    "mumps_scaling": 0,
    # Approximate minimum degree ordering: half the factorisation time of MUMPS' automatic
    # choice (METIS) on the block-banded collocation KKT systems (skid-pad: 2.2 s against 4.1 s).
    "mumps_pivot_order": 0,
    # MUMPS allocates its work space afresh for every factorisation; IPOPT asks for 10x the
    # estimate (mumps_mem_percent 1000), and the kernel zero-fills those pages: 0.34 s of system
    # time in a 2.8 s skid-pad solve, 1.2 s in a 9.6 s FSG lap.  With 20 % extra (IPOPT
    # doubles it itself if MUMPS runs short) the system time is gone (bench/bench_solve.py).
    "mumps_mem_percent": 20,
    "print_level": 0,
    "sb": "yes",
}

# Warm start: IPOPT starts from the given primal and dual values (warm_start_init_point) with a
# barrier near the neighbour's final one and tiny pushes off the bounds, so that it does not
# throw the start away.  Skid-pad, 60 intervals, from arb_front 12000 N/m: +5 % in 10
# iterations, +33 % in 15, cla 3.0 -> 3.3 m^2 in 15, against 42 cold; with mu_init 1e-5 and
# pushes 1e-6: 21 (+5 %); 1e-4: 28.  Smaller than 1e-7 gains nothing (9-10 at +5 %).
WARM_PUSH = 1e-8
WARM_IPOPT = {"warm_start_init_point": "yes", "mu_init": 1e-7,
              "warm_start_bound_push": WARM_PUSH, "warm_start_bound_frac": WARM_PUSH,
              "warm_start_mult_bound_push": WARM_PUSH, "warm_start_slack_bound_frac": WARM_PUSH,
              "warm_start_slack_bound_push": WARM_PUSH}

# The second strategy, tried when the first ends without converging (see mintime.events.run): the
# monotone barrier from a ten times smaller mu, which keeps the first iterates nearer the guess
# and takes another path through the barrier problems.  The adaptive barrier (Nocedal, Waechter &
# Waltz 2009), the fallback while the events were collocated at degree 3, ends in a poorer local
# optimum at degree 2 (acceleration at 30 intervals: 4.072 against 3.783 s, Solve_Succeeded) and
# takes 2-9 x the iterations; mu_init 1e-3 reaches the default's optimum on the acceleration at
# 20, 30 and 40 intervals, FSG at 103 and 154 and the skid-pad (0.015 %) (2026-12-17).
FALLBACK_IPOPT = {"mu_init": 1e-3}
# How the fallback is named in messages, tables and summary.json.
FALLBACK_NAME = "a smaller first barrier, mu_init 1e-3"

# Threads of the BLAS / OpenMP runtime in casadi's MUMPS: 1 unless the user set them.  On these
# banded KKT systems extra threads give the same wall time and spin: ~6 s of system CPU per 8 s
# solve on 2 cores (issue 10; bench/bench_solve.py --threads measures it).  Read by the runtime
# when IPOPT's plugin is first loaded, so set before the first nlpsol.
THREADS_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def limit_threads(threads: int | None = None) -> None:
    """Set the BLAS/OpenMP thread count for the solver's linear algebra (default: the
    ``MINTIME_THREADS`` environment variable, else 1) unless the user has set it already."""
    value = str(threads or os.environ.get("MINTIME_THREADS", "1"))
    for name in THREADS_ENV:
        os.environ.setdefault(name, value)


class _Progress(ca.Callback):
    """IPOPT iteration callback: one overwritten progress line on a terminal; in a log (a
    stream that is not a terminal) one line every ``LOG_EVERY`` iterations."""

    LOG_EVERY = 10

    def __init__(self, nx: int, ng: int, np_: int, stream):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_, self.stream, self.it = nx, ng, np_, stream, 0
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self.every = 1 if self.tty else self.LOG_EVERY
        self.construct("progress", {})

    def get_n_in(self): return ca.nlpsol_n_out()
    def get_n_out(self): return 1
    def get_name_in(self, i): return ca.nlpsol_out(i)
    def get_name_out(self, i): return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        size = {"f": 1, "x": self.nx, "lam_x": self.nx, "g": self.ng, "lam_g": self.ng,
                "p": self.np_, "lam_p": self.np_}[n]
        return ca.Sparsity.dense(size, 1)

    def eval(self, arg):
        self.it += 1
        if self.stream is not None and self.it % self.every == 0:
            start, end = ("\r", "   ") if self.tty else ("", "\n")
            self.stream.write(f"{start}  iteration {self.it:4d}   objective "
                              f"{float(arg[1]):10.5f}{end}")
            self.stream.flush()
        return [0]


def _refused(options: dict, detail: str) -> str:
    """The message for IPOPT options IPOPT refused: those given beyond :data:`DEFAULT_IPOPT`
    (and ``max_wall_time``, which ``mintime.events.run`` always sets from a checked
    ``--max-time``)."""
    given = sorted(k for k, v in options.items()
                   if DEFAULT_IPOPT.get(k) != v and k != "max_wall_time")
    detail = (detail.split(": ", 1)[-1] if "ipopt_interface" in detail else detail).rstrip(".")
    return (f"IPOPT refused its options {given} ({detail}): a name it does not know or a value "
            "out of its range. Check them against IPOPT's option list "
            "(https://coin-or.github.io/Ipopt/OPTIONS.html)")


def ipopt_solver(name: str, nlp: dict, opts: dict) -> ca.Function:
    """``ca.nlpsol(name, 'ipopt', nlp, opts)``; an option IPOPT refuses (an unknown name, a
    value out of its range; ``opts['ipopt']``) is an :class:`InputError` naming it."""
    try:
        return ca.nlpsol(name, "ipopt", nlp, opts)
    except RuntimeError as exc:
        if "IPOPT option" not in str(exc) and "Invalid options" not in str(exc):
            raise
        raise InputError(_refused(opts.get("ipopt", {}), str(exc).splitlines()[-1])) from None


def run_ipopt(nlp: ca.Function, args: dict, warm: dict | None, guess: Callable,
              progress: "_Progress | None", options: dict | None = None
              ) -> tuple[dict, dict, dict]:
    """Call the solver ``nlp`` with ``args`` (bounds, parameters) from ``warm`` (primal and dual
    values of an earlier solution) or from ``guess()``; return IPOPT's result, the stats
    (``status``, ``success``, ``iterations``, ``solve_time_s`` wall time, ``objective``) and the
    primal and dual values to warm-start from.

    Raises
    ------
    InputError
        If IPOPT refused an option (``options``: the ones given, named in the message).
    """
    args = dict(args)
    if warm:
        args.update(x0=warm["x"], lam_x0=warm["lam_x"], lam_g0=warm["lam_g"])
    else:
        args["x0"] = guess()
    if progress is not None:
        progress.it = 0
    t0 = time.perf_counter()
    res = nlp(**args)
    wall = time.perf_counter() - t0
    if progress is not None and progress.tty:
        progress.stream.write("\n")
    st = nlp.stats()
    if st["return_status"] == "Invalid_Option":     # before any iteration (iter_count unset)
        raise InputError(_refused(options or {}, "a value it cannot use at solve time, e.g. "
                                                 "a linear solver it cannot load"))
    stats = {"status": st["return_status"], "success": bool(st["success"]),
             "iterations": int(st["iter_count"]), "solve_time_s": wall,
             "objective": float(res["f"])}
    return res, stats, {k: np.array(res[k]).ravel() for k in ("x", "lam_x", "lam_g")}


class Solver:
    """IPOPT on a :class:`Transcription`, built once and solvable for many parameter values.

    Parameters
    ----------
    tr : Transcription
        The transcribed problem.
    ipopt : dict, optional
        IPOPT options overriding :data:`DEFAULT_IPOPT`.
    progress : file-like or None
        Stream for a one-line progress display (``sys.stderr``), or None for silence.
    solver : {'ipopt', 'fatrop'}
        The NLP solver: IPOPT with the compiled per-interval derivatives, or fatrop
        (:class:`ocp.fatrop.StageNLP`: stage order, CasADi's own derivatives of the expanded
        NLP; no progress display, no warm start of the multipliers).
    """

    def __init__(self, tr: Transcription, ipopt: dict | None = None, progress=None,
                 derivatives: dict | None = None, solver: str = "ipopt"):
        t0 = time.perf_counter()
        limit_threads()
        self.tr, self.solver_name = tr, solver
        self.ipopt = {**DEFAULT_IPOPT, **(ipopt or {})}
        self.progress_stream = progress
        self._out = self._output_function()
        if solver == "fatrop":
            from ocp.fatrop import StageNLP
            if tr.shared_end:                   # fatrop's stages need the gap rows
                self.tr = tr = Transcription(tr.problem, shared_end=False)
            self.derivatives, self._progress = derivatives, None
            self.nlp = StageNLP(tr, self.ipopt)
            self.build_time_s = time.perf_counter() - t0
            return
        if solver != "ipopt":
            raise ValueError(f"solver {solver!r}: give 'ipopt' or 'fatrop'")
        self.derivatives = derivatives or structured_derivatives(tr, tr.interval)
        opts = {"ipopt": self.ipopt, "print_time": False, "calc_lam_p": False,
                **{k: v for k, v in self.derivatives.items() if k in NLPSOL_OPTIONS}}
        self._progress = None
        if progress is not None:
            self._progress = _Progress(tr.V.numel(), tr.g.numel(), tr.P.numel(), progress)
            opts["iteration_callback"] = self._progress
        g = self.derivatives["g"](tr.V, tr.P) if "g" in self.derivatives else tr.g
        nlp = {"x": tr.V, "p": tr.P, "f": tr.f, "g": g}
        self.nlp = ipopt_solver("mintime", nlp, opts)
        self.build_time_s = time.perf_counter() - t0   # derivatives (compile/load) and nlpsol

    def with_options(self, ipopt: dict) -> "Solver":
        """A solver of the same transcription with IPOPT options ``ipopt`` changed (the
        derivative Functions, compiled or loaded already, are shared)."""
        return Solver(self.tr, {**self.ipopt, **ipopt}, self.progress_stream, self.derivatives,
                      self.solver_name)

    def _output_function(self) -> Callable:
        m = self.tr.problem.model
        names = m.outputs.name_out()
        n = self.tr.grid.colloc.size
        return m.outputs.map(n), names

    def solve(self, parameters: dict[str, float] | None = None, warm: dict | None = None) -> Solution:
        """Solve with the model's default parameters (``parameters`` override by name).

        ``warm`` is a previous :attr:`Solution.warm` (primal and dual values) to start from.
        Returns the solution whatever IPOPT's status; the caller checks ``stats['success']``.
        """
        tr, m = self.tr, self.tr.problem.model
        p = m.parameter_values(parameters)
        args = {"p": p, "lbx": tr.lbx, "ubx": tr.ubx, "lbg": tr.lbg, "ubg": tr.ubg}
        res, stats, warm_out = run_ipopt(self.nlp, args, warm, tr.initial_guess, self._progress,
                                         self.ipopt)
        return self._solution(np.array(res["x"]).ravel(), p, stats, warm_out)

    def _solution(self, v: np.ndarray, p: np.ndarray, stats: dict, warm: dict) -> Solution:
        tr, m = self.tr, self.tr.problem.model
        b = tr.unscale(v)
        d = len(tr.grid.tau)
        s = tr.grid.colloc.reshape(-1)
        ch: dict[str, np.ndarray] = {}
        for kind, block in (("states", b["XC"]), ("algebraics", b["ZC"])):
            for i, var in enumerate(getattr(m, kind)):
                ch[var.name] = block[i]
        U = np.repeat(b["U"], d, axis=1)
        for i, var in enumerate(m.controls):
            ch[var.name] = U[i]
        W = tr.stage_values(p)
        fmap, names = self._out
        outs = fmap(b["XC"], U, b["ZC"], W)
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        for name, val in zip(names, outs):
            ch.setdefault(name, np.array(val).ravel())
        units = {v.name: v.unit for kind in ("states", "controls", "algebraics")
                 for v in getattr(m, kind)}
        units.update(m.output_units())
        nodes = {var.name: b["X"][i] for i, var in enumerate(m.states)}
        params = dict(zip(m.names("parameters"), p.tolist()))
        return Solution(s=s, channels=ch, units=units, mesh=tr.grid.mesh.copy(), nodes=nodes,
                        stats=stats, parameters=params, warm=warm)


def solve(tr: Transcription, parameters: dict[str, float] | None = None, ipopt: dict | None = None,
          progress=None) -> Solution:
    """Build an IPOPT solver for ``tr`` and solve once (see :class:`Solver`)."""
    return Solver(tr, ipopt, progress).solve(parameters)
