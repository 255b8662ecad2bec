"""What a refitted candidate must show before the verdict names it, and what the catalogue says.

Three rules on top of the significance of :func:`mintime.fit.ranking.verdict`:

- *Where it acts, towards the data.*  An effect explains the logs only if, where its refit
  changes a fitted channel by at least its noise (the samples where it *acts*: a power limit at
  high speed and full throttle), the refit's predictions move towards the measurements: the
  white chi^2 of those samples falls (:func:`acting`).  A refit that lowers the total chi^2 by
  trading channels elsewhere while moving the channels away from the data where the effect
  acts is no explanation.  The output gives the samples, the channels and the operating range
  (speed, throttle) where it acts.
- *Magnitude.*  A refit on a limit of its realistic range, or at more than :data:`FEW` times
  the file's value (or less than 1/FEW of it), is flagged in the verdict's text
  (:func:`magnitude_flags`); it is not a credible value of a real car as it stands.
- *Stopped on the range limit.*  When the first-ranked candidate's refit stops on a limit of its
  realistic range, it is refitted in a range widened by its own span on each side (within the
  vehicle file's hard range) and both results are given (:func:`widened`): the effect is
  larger than a real car's range allows, and the next candidate is not named in silence.

And the catalogue (:func:`catalogue_status`): every candidate, whether it was ranked, by which
test (``score`` or ``profile``), and if not, why; and whether the file has its structure off
(then it was ranked in a build with the structure on at its null, and ``--add`` switches it on).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from vehicle.candidates import catalogue

FEW = 3.0       # a refit above FEW x (or below 1/FEW of) the file's value is flagged
ACTS = 1.0      # noise sigmas: a sample where the refit moves a channel this much is "acted on"


def acting(base: list, refit: list) -> dict:
    """Where the refit (``SegmentFit`` list) changes a fitted channel by at least :data:`ACTS`
    noise sigmas from the base fit's, and whether it moves towards the data there.

    Returns ``samples`` (count of channel samples acted on), ``channels`` (count per channel),
    ``chi2_before`` and ``chi2_after`` (white chi^2 over those samples), ``toward`` (after <
    before), and the operating range there: ``speed`` (min, max, m/s) and ``throttle`` (mean)
    of the refitted run, where it has them.
    """
    n, before, after, per, speed, thr = 0, 0.0, 0.0, {}, [], []
    for a, b in zip(base, refit):
        hit = np.zeros(len(a.t), bool)
        for name in a.model:
            if name not in b.model:
                continue
            d = np.abs(b.model[name] - a.model[name]) / a.sigma[name]
            on = (d >= ACTS) & np.isfinite(a.data[name])
            if on.any():
                per[name.removeprefix("meas_")] = per.get(name.removeprefix("meas_"), 0) + \
                    int(on.sum())
                before += float(np.sum(a.residual[name][on] ** 2))
                after += float(np.sum(b.residual[name][on] ** 2))
                n += int(on.sum())
                hit |= on
        if hit.any():
            for key, out in (("v_x", speed), ("throttle", thr)):
                if key in b.channels and len(b.channels[key]) == len(hit):
                    out.append(np.asarray(b.channels[key])[hit])
    res = {"samples": n, "channels": per, "chi2_before": before, "chi2_after": after,
           "toward": bool(n > 0 and after < before)}
    if speed:
        v = np.concatenate(speed)
        res["speed"] = [float(v.min()), float(v.max())]
    if thr:
        res["throttle"] = float(np.mean(np.concatenate(thr)))
    return res


def where_text(act: dict) -> str:
    """``acting`` in words: the samples, channels and operating range where the effect acts."""
    if not act or not act["samples"]:
        return "it moves no fitted channel by its noise anywhere"
    chans = ", ".join(f"{c} ({k})" for c, k in sorted(act["channels"].items(),
                                                        key=lambda x: -x[1])[:3])
    where = []
    if "speed" in act:
        where.append(f"{act['speed'][0]:.1f}-{act['speed'][1]:.1f} m/s")
    if "throttle" in act:
        where.append(f"mean throttle {100 * act['throttle']:.0f} %")
    return (f"where it acts ({act['samples']} samples of {chans}"
            + (f"; {', '.join(where)}" if where else "") +
            f") chi^2 {act['chi2_before']:.0f} -> {act['chi2_after']:.0f}")


def magnitude_flags(refit: dict, candidate, file_value: float | None) -> list[str]:
    """Why a refitted magnitude is not credible as it stands: on a limit of the realistic
    range, or beyond :data:`FEW` times the file's value (a file value of the effect present,
    not its null)."""
    out = []
    if not refit.get("converged"):
        return out
    m = refit["magnitude"]
    if refit.get("on_limit"):
        out.append(f"on the limit of its realistic range {candidate.lo:.4g} .. "
                   f"{candidate.hi:.4g} {candidate.unit}")
    if file_value and file_value != candidate.null and np.sign(m) == np.sign(file_value):
        ratio = m / file_value
        if ratio > FEW or ratio < 1 / FEW:
            out.append(f"{ratio:.2g} x the file's value {file_value:.4g} {candidate.unit}")
    return out


def widen(candidate, spec_range: tuple[float, float]):
    """``candidate`` with its realistic range widened by its span on each side, within the
    vehicle file's hard range ``spec_range`` of the parameter."""
    span = candidate.hi - candidate.lo
    lo = max(spec_range[0], candidate.lo - span)
    hi = min(spec_range[1], candidate.hi + span)
    return dataclasses.replace(candidate, lo=lo, hi=hi)


def widened(refit_fn, refitter, base, candidate, critical: float, row: dict,
            spec_range: tuple[float, float]) -> dict:
    """The refit of ``candidate`` in its widened range (:func:`widen`), with the range."""
    wide = widen(candidate, spec_range)
    f = refit_fn(refitter, base, wide, critical, row=row)
    f["range"] = [wide.lo, wide.hi]
    return f


def catalogue_status(spec, rows: list[dict], options, model) -> list[dict]:
    """Every candidate of the catalogue: ``ranked`` (and by which ``test``), or why not; and
    ``file_off``: the ``[effects]`` switches it needs that the file has off (it was ranked in
    a build with them on at its null; ``--add`` switches them on)."""
    by = {r["name"]: r for r in rows}
    present = set(model.names("parameters"))
    out = []
    for c in catalogue():
        off = [n for n in c.needs if not spec[n]]
        entry = {"name": c.name, "parameter": c.parameter, "file_off": off}
        r = by.get(c.name)
        if r is not None and "not_tested" in r:
            entry.update(ranked=False, why=r["not_tested"])
        elif r is not None:
            entry.update(ranked=True, test=r.get("test", "score"), rank=r["rank"])
        elif c.own_build and c.name not in options.own:
            entry.update(ranked=False, why=f"it adds states (a build of its own): rank it with "
                                           f"--own {c.name}")
        elif c.parameter in options.free:
            entry.update(ranked=False, why="fitted freely (--free)")
        elif c.parameter not in present:
            entry.update(ranked=False, why=f"{c.parameter} is no parameter of this model's "
                                           "structure (the camber gains with [effects] "
                                           "kinematics: camber from the hardpoints)")
        else:
            entry.update(ranked=False, why="not held in the fit")
        out.append(entry)
    return out
