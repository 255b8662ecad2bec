"""Gaps and pieces: a series cut where a channel stops or the time jumps, pieces too short
dropped, each piece resampled onto a uniform grid."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ocp.errors import InputError
from mintime.logs.channels import CHANNELS, Log
from mintime.logs.checks import (MAX_UPSAMPLING, _check_magnitudes, _clean_time, _exclude,
                                 _median_interval)
from mintime.logs.series import _Report, _Series


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in ``mask``; stop exclusive."""
    d = np.diff(np.r_[0, mask.astype(np.int8), 0])
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _at(t: np.ndarray, idx: list[int], limit: int = 4) -> str:
    shown = ", ".join(f"{t[i]:.3f}" for i in idx[:limit])
    return f"t = {shown}{', ...' if len(idx) > limit else ''} s"


def _channel_gaps(s: _Series, channel: str, dt: float, max_gap: float, drop: np.ndarray,
                  rep: _Report) -> None:
    """Mark a channel's missing values at the ends and in long gaps in ``drop``; report them."""
    t, n, label = s.values["time"], len(s.values["time"]), s.label(channel)
    short = []
    for a, b in _runs(np.isnan(s.values[channel])):
        if a == 0 or b == n:
            drop[a:b] = True
            side = f"before t = {t[b]:.3f} s" if a == 0 else f"after t = {t[a - 1]:.3f} s"
            rep.warn(f"{s.where}: {label} has no values {side}: {b - a} sample(s) trimmed")
        elif t[b] - t[a - 1] - dt > max_gap:
            drop[a:b] = True
            rep.warn(f"{s.where}: {label} has no values for {t[b] - t[a - 1] - dt:.3g} s, from "
                     f"t = {t[a - 1]:.3f} s to {t[b]:.3f} s (more than max_gap = {max_gap:g} s): "
                     f"the log is split there")
        else:
            short.append((a, b))
    if short:
        count = sum(b - a for a, b in short)
        longest = max(t[b] - t[a - 1] - dt for a, b in short)
        rep.warn(f"{s.where}: {label}: {count} missing sample(s) in {len(short)} gap(s) of up to "
                 f"{longest:.3g} s at {_at(t, [a - 1 for a, _ in short])}: linearly interpolated")


def _gaps(s: _Series, dt: float, max_gap: float, rep: _Report) -> tuple[np.ndarray, np.ndarray]:
    """Rows to drop, and ``cut[i]``: the log splits between rows i and i + 1."""
    t = s.values["time"]
    drop = np.zeros(len(t), dtype=bool)
    for channel in [c for c in s.values if c != "time"]:
        _channel_gaps(s, channel, dt, max_gap, drop, rep)
    steps = np.diff(t)
    cut = (steps - dt > max_gap) & (steps > 1.5 * dt)
    for i in np.flatnonzero(cut):
        rep.warn(f"{s.where}: no samples for {steps[i]:.3g} s between t = {t[i]:.3f} s "
                 f"({s.row(i)}) and {t[i + 1]:.3f} s ({s.row(i + 1)}), more than max_gap = "
                 f"{max_gap:g} s: the log is split there")
    return drop, cut


def _spans(s: _Series, drop: np.ndarray, cut: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each piece between dropped rows and cuts, trimmed to valid ends."""
    keep = ~drop
    prev_ok = np.r_[False, keep[:-1] & ~cut]
    next_ok = np.r_[keep[1:] & ~cut, False]
    starts = np.flatnonzero(keep & ~prev_ok)
    stops = np.flatnonzero(keep & ~next_ok) + 1
    valid = np.all([~np.isnan(v) for v in s.values.values()], axis=0)
    spans = []
    for a, b in zip(starts.tolist(), stops.tolist()):
        ok = np.flatnonzero(valid[a:b])
        if len(ok):
            spans.append((a + int(ok[0]), a + int(ok[-1]) + 1))
    return spans


def _long_enough(s: _Series, spans: list[tuple[int, int]], min_duration: float,
                 rep: _Report) -> list[tuple[int, tuple[int, int]]]:
    """(piece number from 1, span) of the pieces lasting ``min_duration``; the rest reported."""
    t = s.values["time"]
    kept = []
    for k, (a, b) in enumerate(spans, start=1):
        duration = t[b - 1] - t[a]
        if b - a >= 2 and duration >= min_duration:
            kept.append((k, (a, b)))
        else:
            rep.warn(f"{s.where}: piece {k} from t = {t[a]:.3f} s to {t[b - 1]:.3f} s lasts "
                     f"{duration:.3g} s, less than min_duration = {min_duration:g} s: dropped")
    if not kept:
        longest = max((t[b - 1] - t[a] for a, b in spans), default=0.0)
        raise InputError(f"{s.where}: nothing usable: every piece between gaps is shorter than "
                         f"min_duration = {min_duration:g} s (the longest lasts {longest:.3g} s); "
                         f"see the warnings for the gaps")
    if len(spans) > 1:
        parts = "; ".join(f"part{k}: t = {t[a]:.3f} to {t[b - 1]:.3f} s" for k, (a, b) in kept)
        rep.warn(f"{s.where}: split into {len(kept)} piece(s), each its own log: {parts}")
    return kept


def _fill(t: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Interior missing values interpolated linearly (the ends are valid by construction)."""
    bad = np.isnan(v)
    if not bad.any():
        return v
    v = v.copy()
    v[bad] = np.interp(t[bad], t[~bad], v[~bad])
    return v


def _uniform(t: np.ndarray, dt: float, where: str) -> tuple[np.ndarray, str | None]:
    """A uniform time grid for ``t`` and, when ``t`` was uneven, the warning saying so.

    Times that all lie within 1 % of the mean interval of the uniform grid from the first to the
    last time, or within 1 ms of it while that is under 10 % of the interval (times written with
    three decimals are 0.5 ms off, and so are the grid's ends), are uniform: the grid is then
    ``t[0] + k * mean`` and the values are kept.  Otherwise the grid steps at the median interval
    ``dt`` of the whole file and the values are to be interpolated onto it; a grid of more than
    :data:`MAX_UPSAMPLING` times the samples is an InputError (``where`` names the file and
    piece): the median interval then does not describe the sampling.
    """
    steps = np.diff(t)
    mean = (t[-1] - t[0]) / (len(t) - 1)
    grid = t[0] + np.arange(len(t)) * mean
    if np.max(np.abs(t - grid)) <= max(0.01 * mean, min(1e-3, 0.1 * mean)):
        return grid, None
    count = math.floor((t[-1] - t[0]) / dt + 1e-9) + 1
    if count > MAX_UPSAMPLING * len(t):
        raise InputError(f"{where}: the sample intervals range from {steps.min():.3g} to "
                         f"{steps.max():.3g} s around a median of {dt:.3g} s: a uniform grid at "
                         f"the median would have {count:.3g} samples for the {len(t)} measured, "
                         f"so the time column is no sampling clock (two time bases interleaved? "
                         f"rows written twice?); export the channels on one time base")
    grid = t[0] + np.arange(count) * dt
    gaps = int(np.count_nonzero(steps > 1.5 * dt))
    note = (f"sampling is uneven (intervals from {steps.min() * 1e3:.4g} to {steps.max() * 1e3:.4g}"
            f" ms, median {dt * 1e3:.4g} ms, standard deviation {steps.std() * 1e3:.3g} ms"
            f"{f', {gaps} short gap(s) in time' if gaps else ''}): resampled onto a uniform "
            f"{1 / dt:.6g} Hz grid by linear interpolation")
    return grid, note


def _piece(s: _Series, span: tuple[int, int], dt: float, name: str,
           rep: _Report) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """One piece's uniform time grid and channels (interpolated where needed)."""
    a, b = span
    t = s.values["time"][a:b]
    values = {c: _fill(t, v[a:b]) for c, v in s.values.items() if c != "time"}
    grid, note = _uniform(t, dt, f"{s.where}: {name}")
    if note is not None:
        rep.warn(f"{s.where}: {name}: {note}")
        values = {c: np.interp(grid, t, v) for c, v in values.items()}
    return grid, values


def _logs(s: _Series, path: Path, max_gap: float, min_duration: float, rep: _Report) -> list[Log]:
    """The checked pieces of a series as Logs (see the module doc for every check)."""
    _clean_time(s, rep)
    dt = _median_interval(s)
    excluded = _exclude(s, rep)
    _check_magnitudes(s, rep)
    drop, cut = _gaps(s, dt, max_gap, rep)
    spans = _spans(s, drop, cut)
    kept = _long_enough(s, spans, min_duration, rep)
    pieces = []
    for k, span in kept:
        name = path.stem if len(spans) == 1 else f"{path.stem}_part{k}"
        own = _Report()
        grid, values = _piece(s, span, dt, name, own)
        pieces.append((name, grid, values, own.messages))
    return [Log(name=name, path=path, t=grid, channels=values,
                units={c: CHANNELS[c][0] for c in values}, source_format=s.fmt,
                sample_rate=float(1 / (grid[1] - grid[0])), warnings=rep.messages + own,
                excluded=dict(excluded), comments=list(s.comments), column_names=dict(s.columns),
                meta=dict(s.meta))
            for name, grid, values, own in pieces]
