"""Threshold effects: a non-local test of a limit that the logs may or may not reach.

A limit (the electrical power limit; any effect that acts only where an operating quantity
passes a threshold) held beyond every operating point of the logs changes no prediction, so the
derivative of chi^2 with respect to it is zero and the score test of the ranking
(:func:`mintime.fit.ranking.rank_candidates`) cannot see it however large the effect.  Such a
candidate (``Candidate.threshold``) is tested instead by a *profile* of chi^2 over the
threshold: the base fit re-solved, warm, with the limit held at a few values inside the logged
operating range -- the percentiles :data:`PERCENTILES` of the operating quantity the limit acts
on (for the power limit the electrical power along the logs,
:func:`vehicle.powertrain.logged_power`) -- and then refitted free from the best of them.

The statistic is the refit's chi^2 drop, each channel weighted by its dispersion as in the
refits of the ranking (:func:`mintime.significance.scaled_drop`).  False alarms: each start is
a local search of its own, so a threshold candidate counts as ``len(starts)`` tests in the
Bonferroni correction of the whole ranking (the critical value is the (1 - alpha / n) quantile
with n = the other candidates + every start), and the chance that any candidate or any start
passes by noise alone stays at most alpha.  A limit the logs never reach -- every start drops
chi^2 by nothing or raises it -- is not significant.
"""

from __future__ import annotations

import dataclasses
from statistics import NormalDist

import numpy as np

from mintime.fit import significance
from mintime.fit.ranking import Refitter, refit
from ocp.parallel import pmap
from vehicle.candidates import catalogue

PERCENTILES = (50.0, 75.0, 90.0, 97.5)   # of the operating quantity where it is positive


def operating(candidate, pieces: list, spec) -> tuple[np.ndarray | None, str | None]:
    """The operating quantity of threshold ``candidate`` over the logs' ``pieces`` (finite
    values, concatenated), or None and why (a log lacks a channel it needs)."""
    values = []
    for piece in pieces:
        q = candidate.threshold(piece.channels, spec)
        if q is None:
            return None, f"log '{piece.name}' lacks a channel its operating quantity needs"
        values.append(np.asarray(q, float))
    q = np.concatenate(values)
    return q[np.isfinite(q)], None


def starts(candidate, q: np.ndarray) -> tuple[list[float], str | None]:
    """The values a profile holds the threshold of ``candidate`` at: the :data:`PERCENTILES`
    of its operating quantity ``q`` (where positive), inside the candidate's range
    ``lo..hi``; and why there are none (the logs never come near the range)."""
    q = q[q > 0]
    if q.size == 0:
        return [], "the logs never reach a positive operating quantity"
    out = sorted({float(v) for v in np.percentile(q, PERCENTILES)
                  if candidate.lo <= v <= candidate.hi})
    if not out:
        return [], (f"the logged operating range ({q.min():.4g} .. {q.max():.4g} "
                    f"{candidate.unit}) does not meet the candidate's range {candidate.lo:.4g} "
                    f".. {candidate.hi:.4g}")
    return out, None


def critical(alpha: float, n_tests: int) -> float:
    """The Bonferroni critical value of a chi^2 with one degree of freedom over ``n_tests``."""
    return NormalDist().inv_cdf(1 - alpha / (2 * max(n_tests, 1))) ** 2


def held_at(parts: list, name: str, value: float) -> list:
    """The base fit's independent parts re-solved, warm, with ``name`` held at ``value`` (on
    the machine's cores, :func:`ocp.parallel.pmap`)."""
    done = pmap(lambda k: parts[k][0].solve(parts[k][1].warm, free={name: (value, value)}),
                len(parts))
    return [(solver, r) for (solver, _), r in zip(parts, done)]


def drop(base_segments, segments, measured: tuple, share: float) -> float:
    """The chi^2 drop from the base fit to ``segments``, each channel weighted by its
    dispersion (:func:`mintime.significance.scaled_drop`)."""
    r_base = significance.residual_vector(base_segments, measured)
    r_new = significance.residual_vector(segments, measured)
    phi = significance.channel_dispersion(r_new, len(measured), share)
    return significance.scaled_drop(r_base, r_new, phi)


def profile(parts: list, problem, base, candidate, values: list[float]) -> dict:
    """chi^2 over the threshold at ``values`` (each a warm re-solve of every part) and the
    best point's parts, from which the free refit starts.

    Returns ``points`` (value, chi^2 drop, converged) in the order of ``values``, ``best``
    (the value with the largest drop among the converged ones, or None) and ``_parts`` (the
    parts held at ``best``).
    """
    name, measured = candidate.parameter, problem.measured
    share = base.dof / max(base.n_residuals, 1)
    points, best, best_parts = [], None, None
    for v in values:
        held = held_at(parts, name, v)
        ok = all(r.stats["success"] for _, r in held)
        d = drop(base.segments, [sf for _, r in held for sf in r.segments], measured, share) \
            if ok else float("nan")
        points.append({"value": v, "chi2_drop": d, "converged": ok})
        if ok and (best is None or d > best["chi2_drop"]):
            best, best_parts = points[-1], held
    return {"points": points, "best": None if best is None else best["value"],
            "_parts": best_parts}


def search(parts: list, problem, base, rows: list[dict], pieces: list, spec, alpha: float,
           ipopt: dict | None = None) -> None:
    """Give every threshold candidate the score test is blind to a profile test, in place.

    For each such row of the ranking ``rows`` (its held value above every logged operating
    point): its starts (:func:`starts`), the profile
    (:func:`profile`) and the free refit from its best point (the ranking's refit,
    :func:`mintime.fit.ranking.refit`, over the parts held there); the row's ``statistic`` and
    ``statistic_robust`` become the refit's chi^2 drop (so that it ranks among the score
    tests), ``test`` says ``'profile'``, and every row's ``critical`` the Bonferroni value
    over the other candidates and every start.  A blind row without starts says why in
    ``not_tested``.  The rows are re-sorted by the statistic and re-numbered.
    """
    cands = {c.parameter: c for c in catalogue()}
    todo = []
    for r in rows:
        c = cands.get(r["parameter"])
        if c is None or c.threshold is None:
            continue
        q, why = operating(c, pieces, spec)
        # blind: the threshold held beyond every logged operating point (its null: no limit)
        if q is None or r["value"] > (q.max() if q.size else 0.0):
            values, why = ([], why) if q is None else starts(c, q)
            r["test"] = "profile"
            if why:
                r["not_tested"] = f"a threshold beyond the logs, no profile: {why}"
            todo.append((r, c, values))
    if not todo:
        return
    n = len(rows) - len(todo) + sum(max(len(v), 1) for _, _, v in todo)
    crit = critical(alpha, n)
    for r in rows:
        r["critical"], r["tests"] = crit, n
        r["significant"] = bool(r["statistic_robust"] > crit)
    for r, c, values in todo:
        r.update(statistic=0.0, statistic_robust=0.0, significant=False)
        if not values:
            continue
        prof = profile(parts, problem, base, c, values)
        r["profile"] = {"points": prof["points"], "best": prof["best"]}
        if prof["best"] is None:
            continue
        start = dataclasses.replace(problem, free={**problem.free,
                                                   c.parameter: (prof["best"],) * 2})
        held = prof["_parts"]
        info = sum(s.score_test(res, [c.parameter])[c.parameter]["information"]
                   for s, res in held)
        f = refit(Refitter(held, start, ipopt), base, c, crit,
                  row={"information": info})
        r["refit"] = f
        if f.get("converged"):
            r.update(statistic=max(f["chi2_drop"], 0.0),
                     statistic_robust=max(f["chi2_drop"], 0.0),
                     magnitude_one_step=f["magnitude"],
                     significant=bool(f["chi2_drop"] > crit))
    rows.sort(key=lambda r: -r["statistic"])
    for i, r in enumerate(rows):
        r["rank"] = i + 1
