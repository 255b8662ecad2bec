"""The model against measured logs: fit the model's run to each log, show where it fails.

Open-loop replay of measured driver inputs diverges at the grip limit, so the comparison is an
estimation problem over the whole log (:mod:`ocp.estimation`): the time-domain vehicle model on
the log's time span, its driver inputs free but measured (pulled towards the logged steering,
throttle and brake with their noise), its initial state free, constant sensor offsets (a_y,
a_x, yaw rate, steering wheel angle) free per log, and the objective the sum over channels and
samples of ((measured - model) / sigma)^2.  The result is the run of the model closest to the
measurement: where even that run cannot follow, the model is wrong, not the driver.

Settings that shape the answer, all recorded in ``correlate.json``:

* the mesh: nodes on the log's samples, one node every ``k`` samples (``mesh_rate``, default
  25 Hz: ``k = 4`` at 100 Hz); the samples between nodes are not used (stated in the output).
  The driver inputs are piecewise linear between the nodes (their rates are the controls), so
  a finer mesh is also a finer input, which the data between nodes do not determine; the
  discretisation is therefore checked by raising the collocation ``degree`` (3 by default);
* sigma per channel: the noise standard deviation estimated from the data's high-frequency
  content (the median absolute second difference, which for white noise of standard deviation
  sigma has standard deviation sqrt(6) sigma; a smooth signal contributes h^2 x'' to it), floored
  at each channel's resolution, unless the user gives it;
* the failing stretches: where a channel's normalised residual stays beyond ``threshold``
  (default 3 sigma) for at least ``min_duration`` (default 0.3 s), isolated samples inside the
  stretch bridged;
* the operating envelope: residuals binned over speed, |a_y| and a_x;
* gyros on roll and pitch: compared with the time derivative of the model's roll and pitch
  angles (``rates`` of :class:`ocp.estimation_problem.FitProblem`), which are quasi-static
  (:mod:`vehicle.load_transfer`): a real body's lag through its roll and pitch modes after a
  fast input is a misfit the stretches show, not an error of the f"""

from __future__ import annotations

import time
from typing import Callable

from mintime.fit import thresholds, verdict_rules
from mintime.fit.analysis import analyse
from mintime.fit.options import Options
from mintime.fit.problem import INPUTS, _value, fit_problem, held
from mintime.fit.ranking import (add_effect, order_by_refits, rank_candidates,
                                 refit_candidates, separate_look_alikes, verdict, widen_first)
from mintime.fit.result import Correlation, FitNotConverged
from ocp import parallel
from ocp.estimation import EstimationSolver
from ocp.estimation_parts import independent, solve_segments
from ocp.estimation_result import FitResult
from ocp.estimation_transcription import EstimationTranscription
from vehicle.candidates import find
from vehicle.parameters import VehicleSpec


def correlate(spec: VehicleSpec, logs: list, options: Options | None = None, progress=None,
              ipopt: dict | None = None) -> Correlation:
    """Fit the model of ``spec`` to ``logs`` (see the module docstring); SolveError if IPOPT
    did not converge.  The logs' independent solves run on ``options.jobs`` worker processes
    (:mod:`ocp.parallel`; the same answer as one)."""
    options = options or Options()
    with parallel.jobs_limit(options.jobs):
        return _correlate(spec, logs, options, progress, ipopt)


def _correlate(spec: VehicleSpec, logs: list, options: Options, progress,
               ipopt: dict | None) -> Correlation:
    options.check_own()
    if options.add:
        if find(options.add).own_build and options.add not in options.own:
            options.own = (*options.own, options.add)        # its build of its own
        options.candidates = True
    if options.own:
        options.candidates = True
    t0 = time.perf_counter()
    problem, mesh, pieces = fit_problem(spec, logs, options)
    strategy = fit_strategy(options, progress)
    if independent(problem):          # nothing shared is free: one log at a time, same answer
        res, parts = solve_segments(problem, ipopt, progress, strategy)
        t_build = res.stats["build_time_s"]
    else:
        solver = EstimationSolver(EstimationTranscription(problem), ipopt, progress)
        t_build = time.perf_counter() - t0
        res = strategy(solver)
        parts = [(solver, res)]
        if not res.stats["success"]:         # which log: each alone, the car held
            joint = res.stats["status"]
            res, parts = solve_segments(held(problem), ipopt, progress, strategy)
            res.stats["joint_status"] = joint
    if not res.stats["success"]:
        raise not_converged(res, pieces, options, mesh)
    corr = Correlation(res, pieces, options, mesh)
    analyse(corr)
    if options.candidates:
        t1 = time.perf_counter()
        corr.candidates = rank_candidates(parts, problem, options.alpha)
        thresholds.search(parts, problem, res, corr.candidates, pieces, spec, options.alpha,
                          ipopt)
        t2 = time.perf_counter()
        corr.timings["rank_s"] = t2 - t1
        joint = refit_candidates(parts, problem, res, corr.candidates, options.refit, ipopt)
        widen_first(corr.candidates, res, joint)     # the score's first, before the order
        order_by_refits(corr.candidates)
        corr.catalogue = verdict_rules.catalogue_status(spec, corr.candidates, options,
                                                        problem.model)
        if options.add:
            corr.added = add_effect(spec, parts, problem, res, corr.candidates, options.add,
                                    ipopt, joint)
        corr.verdict = verdict(corr.candidates, res, options.alpha)
        if corr.verdict.get("look_alikes") and options.separate:
            corr.verdict["separating"] = separate_look_alikes(spec, corr.candidates,
                                                              corr.verdict, options)
        corr.timings["refit_s"] = time.perf_counter() - t2
    corr.timings.update(build_s=t_build, solve_s=res.stats["solve_time_s"],
                        total_s=time.perf_counter() - t0)
    return corr


CHI2_RETRY = 3.0   # a fit that ends above this chi^2 per degree of freedom is started again


def fit_strategy(options: Options, progress=None) -> Callable[[EstimationSolver], FitResult]:
    """How a fit is solved: from the quasi-static guess with everything free (with ``--free``,
    first with the freed vehicle values held at the file's, then free); if that does not
    converge or ends above :data:`CHI2_RETRY` chi^2 per degree of freedom, in stages from the
    same guess -- the sensor offsets held at their kinematic first values, then free -- and
    then by a homotopy in the channel weights (:func:`_homotopy`).  The converged attempt with
    the lowest chi^2 is the result (else the last); ``stats['attempts']`` records each
    attempt's start, status, iterations and chi^2 per degree of freedom, and ``iterations``
    counts them all.  Two converged attempts from different starts that end at the same chi^2
    (1e-6 relative) confirm the optimum: the misfit is then the model's, not a lost start, and
    no further attempt is made."""
    def run(solver: EstimationSolver) -> FitResult:
        pb = solver.tr.problem
        car = [n for n in options.free if n in pb.free and pb.free[n][0] < pb.free[n][1]]
        held_car = [{"free": {n: (_value(pb, n),) * 2 for n in car}}] if car else []
        held_offsets = [{"local": {n: "guess" for n in pb.local},
                         **(held_car[0] if held_car else {})}] if pb.local else []
        plans = [("the quasi-static guess", lambda: solver.solve_staged(held_car + [{}])),
                 ("the offsets held first", lambda: solver.solve_staged(
                     held_offsets + held_car + [{}])),
                 ("a homotopy in the channel weights", lambda: _homotopy(solver, progress))]
        tried, results = [], []
        for start, plan in plans:
            res = plan()
            results.append(res)
            tried.append({"start": start, "status": res.stats["status"],
                          "iterations": res.stats["iterations"],
                          "chi2_per_dof": res.chi2_per_dof})
            if res.stats["success"] and res.chi2_per_dof <= CHI2_RETRY:
                break
            if _confirmed(results):
                break
        ok = [r for r in results if r.stats["success"]]
        best = min(ok, key=lambda r: r.chi2) if ok else results[-1]
        best.stats.update(attempts=tried, iterations=sum(t["iterations"] for t in tried))
        return best
    return run


def _confirmed(results: list[FitResult]) -> bool:
    """Whether two converged results reached the same chi^2 (1e-6 relative)."""
    ok = [r.chi2 for r in results if r.stats["success"]]
    return any(abs(a - b) <= 1e-6 * max(abs(a), 1.0)
               for i, a in enumerate(ok) for b in ok[i + 1:])


HOMOTOPY_LOOSE = 10.0   # sigma factor of the measured outputs in the homotopy's first solve


def _homotopy(solver: EstimationSolver, progress=None) -> FitResult:
    """A homotopy in the channel weights: the fit first with every channel but the driver's
    inputs at :data:`HOMOTOPY_LOOSE` times its sigma (the run follows the logged inputs and
    the dynamics more than the other sensors: a smoother problem), then from that optimum with
    the true weights."""
    import dataclasses
    pb = solver.tr.problem
    inputs = {f"meas_{c}" for c in INPUTS}
    segs = [dataclasses.replace(s, sigma={k: v if k in inputs else HOMOTOPY_LOOSE * v
                                          for k, v in s.sigma.items()}) for s in pb.segments]
    loose = EstimationSolver(EstimationTranscription(dataclasses.replace(pb, segments=segs)),
                             solver._opts["ipopt"], progress)
    first = loose.solve()
    if not first.stats["success"]:
        return first
    res = solver.solve(first.warm)
    res.stats["iterations"] += first.stats["iterations"]
    res.stats["solve_time_s"] += first.stats["solve_time_s"]
    return res


def not_converged(res: FitResult, pieces: list, options: Options, mesh: dict) -> FitNotConverged:
    """The :class:`FitNotConverged` of a failed fit ``res``: the failing logs (every log was
    fitted alone), IPOPT's status, iterations per stage, and the last iterate's worst stretches."""
    corr = Correlation(res, pieces, options, mesh)
    try:
        analyse(corr)
    except (ValueError, FloatingPointError):     # a last iterate too far off to analyse
        corr.stretches = []
    failed = res.stats.get("failed") or [p.name for p in pieces]
    where = "; ".join(
        f"{s['log']} t {s['t_start']:.2f}-{s['t_end']:.2f} s ({', '.join(s['channels'])})"
        for s in sorted((s for s in corr.stretches if s["log"] in failed),
                        key=lambda s: s["t_start"] - s["t_end"])[:3])
    joint = (f" (the joint fit ended {res.stats['joint_status']}; fitted alone, with the car's "
             "values held)" if "joint_status" in res.stats else "")
    msg = (f"IPOPT did not converge fitting the model to {', '.join(failed)}{joint}: "
           f"{res.stats['status']} after {res.stats['iterations']} iterations. No result was "
           "written." + (f" The last iterate misfits most at {where}." if where else "") +
           " Hint: check that the logs are of this car and in ISO 8855 signs (a lateral "
           "channel with the wrong sign cannot be followed), give the noise of a channel with "
           "--sigma, cut the log before a stretch the car cannot drive (a spin), or fit fewer "
           "channels (a channel map that leaves one out).")
    return FitNotConverged(msg, corr)
