"""The candidate effects against a fit: ranked by the score test, the top ones refitted, the
verdict (significance, look-alikes, the manoeuvre that separates them) and ``--add``."""

from __future__ import annotations

import numpy as np

from ocp.errors import InputError, SolveError
from mintime.fit import significance, verdict_rules
from mintime.fit.analysis import channel_metrics
from mintime.fit.fitted import added_before
from mintime.fit.options import REFIT_TOP, VISIBLE, Options
from mintime.fit.separate import separating_manoeuvres
from ocp.estimation import EstimationSolver
from ocp.estimation_parts import merged_score_test, merged_warm, profile_fit
from ocp.estimation_problem import FitProblem
from ocp.estimation_result import FitResult
from ocp.estimation_transcription import EstimationTranscription
from vehicle.candidates import changes, find, in_model
from vehicle.parameters import VehicleSpec
from vehicle.ranges import range_of


def rank_candidates(parts: list, problem: FitProblem, alpha: float) -> list[dict]:
    """Every candidate effect held in the fit, ranked by its score statistic (a Lagrange-
    multiplier test from the optimum of the base fit, no refit: the chi^2 drop that freeing its
    magnitude would give, to first order), with the one-step estimate of its magnitude, its
    standard error, a significance verdict and its look-alikes.

    Significance: the statistic is chi^2 with one degree of freedom when the candidate's value
    is right; with n candidates tried, one is called significant above the (1 - alpha/n)
    quantile (Bonferroni: the chance that any of them passes by noise alone is at most alpha,
    default 1 %).  The ranking is by the statistic (the first-order chi^2 drop: what explains
    most); ``significant`` uses it with each channel's residuals weighted by the inverse of its
    dispersion (its residual variance over the noise's, with the one-step estimate applied:
    :mod:`mintime.fit.significance`), so that a misfit elsewhere is not taken for the effect.
    Look-alikes: candidates whose residual signatures (the change of the
    normalised residuals per unit change of the magnitude, the rest refitted) have a cosine
    above 0.9 in magnitude: these logs cannot tell them apart.
    """
    from statistics import NormalDist

    cands = {c.parameter: c for c in in_model(problem.model) if c.parameter in problem.free
             and problem.free[c.parameter][0] == problem.free[c.parameter][1]}
    if not cands:
        return []
    tests = merged_score_test(parts, list(cands))
    crit = NormalDist().inv_cdf(1 - alpha / (2 * len(cands))) ** 2
    sig = {p: t["signature"] / (np.linalg.norm(t["signature"]) or 1.0) for p, t in tests.items()}
    segs = [sf for _, r in parts for sf in r.segments]
    resid = significance.residual_vector(segs, problem.measured)
    n_res = sum(r.n_residuals for _, r in parts)
    share = max(n_res - sum(r.n_free for _, r in parts), 1.0) / max(n_res, 1)
    rows = []
    for p, t in tests.items():
        c = cands[p]
        value = problem.free[p][0]
        alike = [cands[q].name for q in tests if q != p and abs(float(sig[p] @ sig[q])) > 0.9]
        one_step = resid + t["signature"] * t["step"]      # the candidate fitted, to 1st order
        phi = significance.channel_dispersion(one_step, len(problem.measured), share)
        robust, var_ratio = significance.scaled_statistic(t["signature"], resid, phi)
        rows.append({"name": c.name, "parameter": p, "value": value,
                     "score": t["score"], "statistic": t["statistic"],
                     "statistic_robust": robust,
                     "dispersion": dict(zip((n.removeprefix("meas_") for n in problem.measured),
                                            phi.tolist())),
                     "information": t["information"],
                     "magnitude_one_step": value + t["step"],
                     "stderr": t["stderr"] * np.sqrt(var_ratio),
                     "significant": bool(robust > crit), "critical": crit,
                     "kind": c.kind, "look_alikes": alike, "_signature": t["signature"]})
    rows.sort(key=lambda r: -r["statistic"])
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    return rows


def joint_solver(parts: list, problem: FitProblem, ipopt: dict | None = None,
                 progress=None) -> tuple[EstimationSolver, dict]:
    """A solver of all segments together (a freed vehicle value is shared by every log) and
    the base fit's primal-dual point as its warm start: the one solver of a joint fit, or a new
    one over the independently solved segments (:func:`ocp.estimation_parts.merged_warm`)."""
    if len(parts) == 1:
        return parts[0][0], parts[0][1].warm
    solver = EstimationSolver(EstimationTranscription(problem), ipopt, progress)
    return solver, merged_warm(parts)


class Refitter:
    """Refits of a base fit with shared vehicle values freed.  Over logs solved apart, one
    value is refitted by :func:`ocp.estimation_parts.profile_fit` (each log in its own solver: the
    memory of the largest log, not of all together); several values, or a joint base fit, use
    the solver of all logs together (:func:`joint_solver`, built when first needed)."""

    def __init__(self, parts: list, problem: FitProblem, ipopt: dict | None = None):
        self.parts, self.problem, self.ipopt = parts, problem, ipopt
        self._joint: tuple | None = None

    @property
    def measured(self) -> tuple[str, ...]:
        return self.problem.measured

    def joint(self) -> tuple[EstimationSolver, dict]:
        if self._joint is None:
            self._joint = joint_solver(self.parts, self.problem, self.ipopt)
        return self._joint

    def fit(self, free: dict[str, tuple[float, float]], information: float | None = None
            ) -> FitResult:
        """The base fit with ``free`` (name -> bounds) freed, from the base optimum;
        ``information``: the score test's for a single value (the profile fit's first
        curvature)."""
        if len(self.parts) > 1 and len(free) == 1 and information:
            (name, bounds), = free.items()
            return profile_fit(self.parts, name, bounds, self.problem.free[name][0],
                               information)
        solver, warm = self.joint()
        return solver.solve(warm, free=free)


def _estimate(res: FitResult, name: str) -> dict:
    """A fitted value with its standard error and 95 % interval (1.96 standard errors)."""
    value, se = res.estimates[name], res.stderr(name)
    return {"magnitude": value, "stderr": se, "ci95": [value - 1.96 * se, value + 1.96 * se]}


def refit(refitter: Refitter, base: FitResult, candidate, critical: float, also: tuple = (),
          row: dict | None = None) -> dict:
    """Fit ``candidate``'s magnitude (free over its realistic range ``lo..hi``), everything
    else as in the base fit, started from the base fit's optimum; the candidates ``also``
    (effects added in earlier rounds) free with it, their magnitudes under ``together``.

    Returns the magnitude, its standard error and 95 % interval (Gauss-Newton covariance,
    ``1.96 sigma``), the chi^2 drop (the likelihood-ratio statistic: chi^2 with one degree of
    freedom when the candidate is absent and the model otherwise right), the per-channel NRMSE
    before and after, whether the magnitude ended on a limit of its realistic range (then it
    is no credible explanation: the data want more than a real car has), and the verdict
    ``significant``: drop above ``critical`` and not on a limit.
    """
    p = candidate.parameter
    res = refitter.fit({c.parameter: (c.lo, c.hi) for c in (candidate, *also)},
                       (row or {}).get("information"))
    if not res.stats["success"]:
        return {"converged": False, "status": res.stats["status"],
                "iterations": res.stats["iterations"]}
    est = _estimate(res, p)
    value = est["magnitude"]
    span = candidate.hi - candidate.lo
    on_limit = min(value - candidate.lo, candidate.hi - value) < 1e-3 * span
    before, after = channel_metrics(base), channel_metrics(res)
    drop_white = base.chi2 - res.chi2
    measured = refitter.measured
    r_base = significance.residual_vector(base.segments, measured)
    r_ref = significance.residual_vector(res.segments, measured)
    phi = significance.channel_dispersion(r_ref, len(measured), res.dof / res.n_residuals)
    drop = significance.scaled_drop(r_base, r_ref, phi)
    var_ratio = significance.scaled_statistic(row["_signature"], r_ref, phi)[1] \
        if row is not None and "_signature" in row else 1.0
    se = est["stderr"] * np.sqrt(var_ratio)
    est.update(stderr=se, ci95=[value - 1.96 * se, value + 1.96 * se])
    change = significance.largest_change(base.segments, res.segments)
    return {"converged": True, **est, "chi2_drop": drop, "chi2_drop_white": drop_white,
            "acting": verdict_rules.acting(base.segments, res.segments),
            "dispersion": dict(zip((n.removeprefix("meas_") for n in measured), phi.tolist())),
            "largest_change": change,
            "chi2_per_dof_after": res.chi2 / max(res.dof, 1.0), "on_limit": bool(on_limit),
            "significant": bool(drop > critical and not on_limit),
            "visible": bool(change["value"] >= VISIBLE),
            "nrmse_before": {c: m["nrmse"] for c, m in before.items()},
            "nrmse_after": {c: after[c]["nrmse"] for c in before if c in after},
            "rms_over_sigma_after": {c: after[c]["rms_over_sigma"] for c in before
                                     if c in after},
            "iterations": res.stats["iterations"], "solve_s": res.stats["solve_time_s"],
            "together": {c.name: {"parameter": c.parameter, **_estimate(res, c.parameter)}
                         for c in also},
            "_fit": res}


def refit_candidates(parts: list, problem: FitProblem, base: FitResult, rows: list[dict],
                     top: int = REFIT_TOP, ipopt: dict | None = None) -> tuple | None:
    """Refit the ``top`` candidates of the ranking ``rows`` one at a time and add the results
    to their rows (``refit``); ``rows[i]['refit']`` stays absent for the others.  Below the
    first, a candidate whose score statistic (dispersion-weighted) is under a quarter of the
    critical value is not refitted: to first order its refit's chi^2 drop is that statistic,
    so it cannot be significant, and on logs with nothing missing the refits were most of the
    ranking's time.  Beyond the top ones, candidates are refitted while their statistic
    promises more than the best refit found (:func:`_refit_while_promising`).  Returns the
    joint solver and its warm start (:func:`joint_solver`) for
    further refits, or None."""

    if not rows:
        return None
    cands = {c.parameter: c for c in in_model(problem.model)}
    refitter = Refitter(parts, problem, ipopt)
    for i, r in enumerate(rows[:top]):
        hopeless = i > 0 and r["statistic_robust"] < 0.25 * r["critical"]
        if "refit" not in r and r.get("test") != "profile" and not hopeless:
            r["refit"] = refit(refitter, base, cands[r["parameter"]], r["critical"], row=r)
    # The best refit's look-alikes by signature are refitted too, wherever they rank: the
    # verdict judges look-alikes from refits (two effects that explain the logs alike).
    done = [r for r in rows[:top] if (r.get("refit") or {}).get("converged")]
    best = max(done, key=lambda r: r["refit"]["chi2_drop"], default=None)
    for r in rows[top:]:
        if best is not None and r["name"] in best["look_alikes"] and "refit" not in r \
                and r.get("test") != "profile" and r["statistic_robust"] >= 0.25 * r["critical"]:
            r["refit"] = refit(refitter, base, cands[r["parameter"]], r["critical"], row=r)
    _refit_while_promising(rows, top, refitter, base, cands)
    return refitter


EXTRA_REFITS = 3     # refits beyond the top ones while a statistic promises more than the best


def _best_drop(rows: list[dict]) -> float | None:
    drops = [r["refit"]["chi2_drop"] for r in rows if (r.get("refit") or {}).get("converged")]
    return max(drops, default=None)


def _refit_while_promising(rows: list[dict], top: int, refitter, base: FitResult,
                           cands: dict) -> None:
    """Refit further candidates, in score order, whose statistic (the first-order chi^2 drop,
    dispersion-weighted) promises a significant finding -- above the critical value -- and more
    than the best refit's drop so far: the score test promised more than the refits found (a
    tiny information, the one-step estimate far outside the range: a brake balance on logs with
    hardly any braking, statistic 70, refit drop 1.3), so a candidate below it may explain
    more.  At most :data:`EXTRA_REFITS`; on logs where nothing is significant, none."""
    refitted = [r for r in rows if (r.get("refit") or {}).get("converged")]
    best = _best_drop(rows)
    if best is None or best >= 0.5 * max(r["statistic_robust"] for r in refitted):
        return                 # the refits found what the score test promised: none needed
    extra = 0
    for r in rows[top:]:
        best = _best_drop(rows)
        if best is None or extra >= EXTRA_REFITS:
            break
        if "refit" in r or r.get("test") == "profile" or \
                r["statistic_robust"] <= max(best, r["critical"]):
            continue
        r["refit"] = refit(refitter, base, cands[r["parameter"]], r["critical"], row=r)
        extra += 1


def _evidence(row: dict) -> float:
    """A refitted row's chi^2 drop, or its refit's in the widened range where that converged
    and explains more (an effect larger than the realistic range allows is not demoted below
    its look-alikes for stopping on the limit: the verdict gives both of its refits)."""
    drop = row["refit"]["chi2_drop"]
    wide = row.get("refit_widened") or {}
    return max(drop, wide["chi2_drop"]) if wide.get("converged") else drop


def order_by_refits(rows: list[dict]) -> None:
    """Rank again, in place, once the refits are in: the converged refits first, by their chi^2
    drop (the likelihood-ratio evidence of a refit, which the score statistic only approximates
    to first order), then the others by their statistic as before; ``rank`` renumbered.  Two
    candidates that explain alike to first order -- a brake balance and a rotor inertia both
    slowing the rear wheels of a stop -- are ordered by what their refits explain, so that the
    table's first is the candidate whose refit explains most (the verdict's).  A first-ranked
    candidate refitted in a widened range (:func:`widen_first`, run before) counts with the
    drop of that refit."""
    refitted = [r for r in rows if (r.get("refit") or {}).get("converged")]
    rest = [r for r in rows if r not in refitted]
    refitted.sort(key=lambda r: -_evidence(r))
    rows[:] = refitted + rest
    for i, r in enumerate(rows):
        r["rank"] = i + 1


def add_effect(spec: VehicleSpec, parts: list, problem: FitProblem, base: FitResult,
               rows: list[dict], name: str, ipopt: dict | None = None,
               joint: tuple | None = None) -> dict:
    """``--add EFFECT``: the candidate ``name`` fitted (its refit from the ranking, or a refit
    now if it was not among the top ones, with the ranking's ``joint`` solver and warm start
    when given), and the vehicle-file changes that put it at the fitted magnitude
    (:func:`vehicle.candidates.changes`).

    Effects that earlier rounds of ``--add`` fitted into this vehicle file
    (:func:`mintime.fit.fitted.added_before`) are refitted together with it: each was fitted while
    the effect added now was missing, so its value carries part of that effect (a power limit
    fitted on a log whose car also had a heavier rotor), and holding it would leave that part
    in the residual."""

    row = next((r for r in rows if r["name"] == name), None)
    if row is None:
        raise InputError(f"--add {name}: this effect is not a candidate of this car's model; "
                         f"candidates: {', '.join(r['name'] for r in rows)}")
    cands = {c.name: c for c in _candidates(problem)}
    also = tuple(cands[n] for n in added_before(spec) if n in cands and n != name)
    if "refit" not in row or also:      # the row keeps it: the verdict is of the added fit
        row["refit"] = refit(joint or Refitter(parts, problem, ipopt), base, cands[name],
                             row["critical"], also, row)
    f = row["refit"]
    if not f["converged"]:
        raise SolveError(f"IPOPT did not converge fitting {name} ({f['status']} after "
                         f"{f['iterations']} iterations); no fitted file was written. Hint: "
                         "fit it on more logs or a manoeuvre that excites it")
    moved = {}
    for other, t in f["together"].items():
        moved.update(changes(spec, other, t["magnitude"]))
    return {"name": name, "parameter": row["parameter"], **f,
            "changes": {**moved, **changes(spec, name, f["magnitude"])}}


def widen_first(rows: list[dict], base: FitResult, refitter) -> None:
    """The first-ranked candidate's refit stopped on a limit of its realistic range: refit it
    in a widened range too (:func:`mintime.fit.verdict_rules.widened`), kept as
    ``refit_widened`` of its row, so the verdict gives both results instead of passing to the
    next candidate."""
    if not rows or refitter is None:
        return
    top = rows[0]
    f = top.get("refit") or {}
    if not (f.get("converged") and f.get("on_limit") and top.get("significant")
            and f["chi2_drop"] > 0) or top.get("test") == "profile":
        return
    r = range_of(top["parameter"])
    hard = r.hard if r is not None else (-np.inf, np.inf)
    top["refit_widened"] = verdict_rules.widened(refit, refitter, base, find(top["name"]),
                                                 top["critical"], top, hard)


def separate_look_alikes(spec: VehicleSpec, rows: list[dict], v: dict,
                         options: Options) -> dict:
    """The manoeuvre that would tell the verdict's effect from its first look-alike
    (:func:`mintime.fit.separate.separating_manoeuvres`, both cars at their fitted magnitudes); the
    verdict's text says which."""

    by = {r["name"]: r for r in rows}
    a, b = by[v["effect"]], by[v["look_alikes"][0]]
    runs = separating_manoeuvres(spec, changes(spec, a["name"], a["refit"]["magnitude"]),
                                 changes(spec, b["name"], b["refit"]["magnitude"]),
                                 mesh_rate=options.mesh_rate)
    best = runs[0]
    tells = best["separation"] > v["critical"]
    v["text"] += (f"; to tell {a['name']} from {b['name']}, drive {best['description']} "
                  f"(the two fitted cars differ there by chi^2 {best['separation']:.0f})"
                  if tells else f"; none of the standard manoeuvres tells {a['name']} from "
                  f"{b['name']} (largest separation chi^2 {best['separation']:.1f})")
    return {"effects": [a["name"], b["name"]], "best": best if tells else None,
            "manoeuvres": runs}


def _candidates(problem: FitProblem) -> list:
    return in_model(problem.model)


def verdict(rows: list[dict], base: FitResult, alpha: float) -> dict:
    """What the refitted candidates say, in words and as figures.

    The rule: a candidate explains a significant part of the residual when its refit's chi^2
    drop exceeds the Bonferroni critical value over all candidates ranked (each drop is chi^2
    with one degree of freedom when that candidate is absent, so the chance that any passes by
    noise alone -- the false-alarm rate -- is at most ``alpha``) and its magnitude is inside its
    realistic range.  The remainder after the best candidate is reported as unexplained when
    its chi^2 per degree of freedom is still above 1 by more than three of its standard errors
    (sqrt(2 / dof)): part of the misfit is then something no candidate covers.  Two
    significant candidates are look-alikes on these logs when their refits' chi^2 differ by
    less than the critical value (the first-order ``look_alikes`` of the ranking, parallel
    signatures, only say where to look).  A significant candidate must also move the fitted
    channels towards the data where it acts and is flagged when its magnitude is not credible
    (:mod:`mintime.fit.verdict_rules`); a first-ranked candidate stopped on its range limit is
    reported with its refit in a widened range.
    """
    done = [r for r in rows if r.get("refit", {}).get("converged")]
    crit = rows[0]["critical"] if rows else float("nan")
    best = max(done, key=lambda r: r["refit"]["chi2_drop"], default=None)
    stat = [r for r in done if r["refit"]["significant"]]
    seen = [r for r in stat if r["refit"].get("visible", True)]
    sig = [r for r in seen if r["refit"].get("acting", {}).get("toward", True)]
    away = [r for r in seen if r not in sig]
    tests = rows[0].get("tests", len(rows)) if rows else 0
    out = {"rule": f"chi^2 drop > {crit:.2f} (alpha {alpha:g}, Bonferroni over {tests} "
                   "tests: the candidates, a threshold's profile starts each one, each "
                   "channel weighted by its dispersion) with the magnitude "
                   "inside its realistic range, moving some fitted channel by at least its "
                   "noise", "false_alarm_rate": alpha, "critical": crit, "effect": None,
           "chi2_per_dof_before": base.chi2_per_dof}
    if not sig:
        out["text"] = _no_finding(best, stat, away, crit)
        remainder = base.chi2_per_dof
    elif _small_share(max(sig, key=lambda r: r["refit"]["chi2_drop"]), base, out):
        remainder = base.chi2_per_dof
    else:
        top = max(sig, key=lambda r: r["refit"]["chi2_drop"])
        f = top["refit"]
        out["effect"] = top["name"]
        out["text"] = (f"{top['name']} explains a significant part of the residual: "
                       f"{top['parameter']} = {f['magnitude']:.4g} (95 % {f['ci95'][0]:.4g} .. "
                       f"{f['ci95'][1]:.4g}), chi^2 drop {f['chi2_drop']:.1f} > {crit:.1f}; "
                       f"{verdict_rules.where_text(f.get('acting'))}")
        flags = verdict_rules.magnitude_flags(f, find(top["name"]), top["value"])
        out["flags"] = flags
        if flags:
            out["text"] += f" (check the magnitude: {'; '.join(flags)})"
        # Told apart by these logs only if the best fit's chi^2 is below the other's by more
        # than the critical value (a likelihood-ratio test between the two refits).
        alike = [r["name"] for r in sig if r is not top and
                 r["refit"]["chi2_drop"] > f["chi2_drop"] - crit]
        out["look_alikes"] = alike
        if alike:
            out["text"] += (f"; but {', '.join(alike)} fit(s) these logs as well (chi^2 within "
                            f"{crit:.1f}): these logs cannot tell them apart")
        remainder = f["chi2_per_dof_after"]
    _widened_text(rows, out)
    dof = max(base.dof, 1.0)
    out["chi2_per_dof_after"] = remainder
    out["unexplained"] = bool(remainder > 1.0 + 3.0 * np.sqrt(2.0 / dof))
    if out["unexplained"]:
        out["text"] += (f"; a remainder no candidate explains is left (chi^2 per degree of "
                        f"freedom {remainder:.2f} after the best candidate)")
    return out


def _widened_text(rows: list[dict], out: dict) -> None:
    """The verdict of a first-ranked candidate stopped on its range limit: both refits."""
    wide = rows[0].get("refit_widened") if rows else None
    if not (wide and wide.get("converged")):
        return
    r0 = rows[0]
    out["widened"] = {"name": r0["name"], "range": wide["range"],
                      "magnitude": wide["magnitude"], "chi2_drop": wide["chi2_drop"]}
    out["text"] = (f"{r0['name']} ranks first but its refit stops on the limit of its realistic "
                   f"range ({r0['refit']['magnitude']:.4g}, chi^2 drop "
                   f"{r0['refit']['chi2_drop']:.1f}); in a range widened to "
                   f"{wide['range'][0]:.4g} .. {wide['range'][1]:.4g} it fits "
                   f"{wide['magnitude']:.4g} (chi^2 drop {wide['chi2_drop']:.1f}): the effect is "
                   "larger than a real car's range allows; " + out["text"])


SHARE_MIN = 0.1   # an effect named while a remainder is left takes at least this of the excess


def _small_share(top: dict, base: FitResult, out: dict) -> bool:
    """Whether the best significant candidate ``top`` takes too little of the misfit to be
    named: its refit leaves chi^2 per degree of freedom above the noise (by three standard
    errors) and removes less than :data:`SHARE_MIN` of the chi^2 above the degrees of freedom.
    A car richer than the file (tyre relaxation, a cornering stiffness the catalogue does not
    move) then gets its remainder reported as unexplained, not a wrong effect that soaks up a
    sliver of it; an effect that is really missing takes most of the excess.  Writes the text
    into ``out`` when it is."""
    f = top["refit"]
    dof = max(base.dof, 1.0)
    excess = base.chi2 - dof
    share = f["chi2_drop_white"] / excess if excess > 0 else 1.0
    out["best_share"] = share
    left = f["chi2_per_dof_after"] > 1.0 + 3.0 * np.sqrt(2.0 / dof)
    if not (left and share < SHARE_MIN):
        return False
    out["text"] = (f"no effect explains the residual: the best candidate, {top['name']} "
                   f"({top['parameter']} = {f['magnitude']:.4g}, chi^2 drop "
                   f"{f['chi2_drop']:.1f}), takes only {100 * share:.1f} % of the chi^2 above "
                   f"the noise ({f['chi2_drop_white']:.0f} of {excess:.0f}) and leaves chi^2 "
                   f"per degree of freedom {f['chi2_per_dof_after']:.2f}: the misfit is "
                   "something no candidate covers (an effect outside the catalogue, or a model "
                   "or sensor error)")
    return True


def _no_finding(best: dict | None, stat: list[dict], away: list[dict], crit: float) -> str:
    """The verdict's text when no candidate is a finding: none significant (the largest drop),
    a significant one that moves no channel by its noise, or one that moves the channels away
    from the data where it acts."""
    drop = best["refit"]["chi2_drop"] if best else 0.0
    text = (f"no effect explains a significant part of the residual (largest chi^2 "
               f"drop {drop:.1f} <= {crit:.1f}" +
               (f", {best['name']}" if best else "") + ")")
    if stat:
        top = max(stat, key=lambda r: r["refit"]["chi2_drop"])
        ch = top["refit"]["largest_change"]
        text = (f"no effect is a finding: {top['name']} is significant (chi^2 drop "
                   f"{top['refit']['chi2_drop']:.1f} > {crit:.1f}, {top['parameter']} = "
                   f"{top['refit']['magnitude']:.4g}) but moves no fitted channel by "
                   f"as much as its noise (largest {ch['value']:.2f} sigma, "
                   f"{ch['channel']}); logs nearer the limit where it acts would show "
                   "it")
    if away:
        top = max(away, key=lambda r: r["refit"]["chi2_drop"])
        text = (f"no effect is a finding: {top['name']} lowers chi^2 (drop "
                   f"{top['refit']['chi2_drop']:.1f} > {crit:.1f}) but moves the fitted "
                   f"channels away from the data where it acts: "
                   f"{verdict_rules.where_text(top['refit']['acting'])}")
    return text
