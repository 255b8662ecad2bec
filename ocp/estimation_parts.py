"""Problems whose segments share nothing free, solved one part at a time: the parts' results
merged, profile fits of a value shared by the parts, their score tests and warm starts."""

from __future__ import annotations

from typing import Callable

import numpy as np

from ocp.estimation import EstimationSolver
from ocp.estimation_problem import FitProblem
from ocp.estimation_result import FitResult
from ocp.estimation_transcription import EstimationTranscription
from ocp.parallel import pmap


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
    share one compiled derivative library; their solvers are built here, one after the other,
    and solved on the machine's cores (:func:`ocp.parallel.pmap`).  Also returns each
    segment's solver and result (for score tests)."""
    import dataclasses

    if not independent(problem):
        raise ValueError("the segments share free parameters; solve them together")
    solvers = [EstimationSolver(EstimationTranscription(dataclasses.replace(
        problem, segments=[seg])), ipopt, progress) for seg in problem.segments]
    for s in solvers:
        s.warm_nlp()                 # built once here, not in every worker that re-solves
    results = pmap(lambda k: strategy(solvers[k]) if strategy else solvers[k].solve(),
                   len(solvers))
    parts = list(zip(solvers, results))
    return merge_results(list(problem.free), results), parts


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


def _held_at(solver: EstimationSolver, result: FitResult, name: str, value: float) -> bool:
    """Whether ``result`` of ``solver`` is an optimum with the shared ``name`` held at
    ``value`` (its decision bounds equal there, 1e-12 relative)."""
    tr, w = solver.tr, result.warm
    if not w or "lbx" not in w or not result.stats.get("success"):
        return False
    j = tr.free_names.index(name)
    lo, hi = w["lbx"][j] * tr.theta_scale[j], w["ubx"][j] * tr.theta_scale[j]
    return bool(lo == hi and abs(lo - value) <= 1e-12 * max(abs(value), 1.0))


def profile_fit(parts: list[tuple[EstimationSolver, FitResult]], name: str,
                bounds: tuple[float, float], start: float, information: float,
                tol: float = 0.05, max_iter: int = 15) -> FitResult:
    """Fit one shared parameter ``name`` over independent segments, each kept in its own
    solver: Newton's method on the profile objective ``F(theta) = sum_s F_s(theta)``, each
    ``F_s`` a segment's optimum with ``theta`` held (a warm re-solve), whose slope is the
    segment's score (the envelope theorem: :meth:`EstimationSolver.score`); over 60 lines by
    its docstring (the body is about 50), the Newton loop kept whole.  The curvature
    starts at ``information`` (the sum of the segments' score-test information at ``start``)
    and is updated by secants; a step that raises ``F`` is halved; it stops when the step is
    below ``tol`` standard errors (0.05: a twentieth of the estimate's own uncertainty).  Where
    the parts' results already hold ``name`` at ``start`` (the base fit a refit starts from),
    they are the profile's first point, not solved again.  The same optimum as the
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
        def one(k):
            r = parts[k][0].solve(warms[k], free={name: (value, value)})
            return r, (parts[k][0].score(r, [name])[name] if r.stats["success"] else np.nan)
        res, scores = zip(*pmap(one, len(parts)))
        ok = all(r.stats["success"] for r in res)
        return list(res), ok, (sum(scores) if ok else np.nan), sum(r.stats["objective"]
                                                                 for r in res)

    if all(_held_at(s, r, name, theta) for s, r in parts):
        res = [r for _, r in parts]
        g = sum(s.score(r, [name])[name] for s, r in parts)
        ok, F, iterations = True, sum(r.stats["objective"] for r in res), 0
    else:
        res, ok, g, F = at(theta)
        iterations = sum(r.stats["iterations"] for r in res)
    trace = [(theta, g, F)]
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
    tests = pmap(lambda k: parts[k][0].score_test(parts[k][1], names), len(parts))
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
