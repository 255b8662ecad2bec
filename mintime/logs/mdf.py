"""ASAM MDF 4 files (``.mf4``, through asammdf): the signals resampled onto the fastest
channel's time base, in SI."""

from __future__ import annotations

import contextlib
import gc
import logging
import math
import sys
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from ocp.errors import InputError
from mintime.logs.channel_map import _Pick, _check_required, _pick_columns
from mintime.logs.channels import _shown, _si_factor
from mintime.logs.csv_tables import _to_si
from mintime.logs.series import _Report, _Series


@contextlib.contextmanager
def _quiet_logger(name: str) -> Iterator[None]:
    """Silence a library's logger (asammdf logs ERROR lines, even ``NoneType: None``, for a
    damaged file, before the one InputError that says what is wrong)."""
    logger = logging.getLogger(name)
    disabled, logger.disabled = logger.disabled, True
    try:
        yield
    finally:
        logger.disabled = disabled


def _brief(e: BaseException, limit: int = 200) -> str:
    """An exception as one short line: its type and the start of its message's first line."""
    lines = str(e).strip().splitlines()
    text = lines[0] if lines else ""
    text = text if len(text) <= limit else text[:limit] + "..."
    return f"{type(e).__name__}: {text}" if text else type(e).__name__


def _mdf_signals(path: Path):
    """(names, loader) of the non-master channels of an MDF file; loader(name) -> Signal."""
    try:
        from asammdf import MDF
    except ImportError:
        raise InputError(f"{path}: reading MDF files needs asammdf; install the mdf extra: "
                         f"pip install -e '.[mdf]'") from None
    hook, sys.unraisablehook = sys.unraisablehook, lambda unraisable: None
    try:  # asammdf's __del__ of a half-made reader raises: keep that off the user's screen
        try:
            mdf, error = MDF(str(path)), None
        except Exception as e:  # asammdf raises many types for a damaged file
            mdf, error = None, _brief(e)
        gc.collect()
    finally:
        sys.unraisablehook = hook
    if error is not None:
        raise InputError(f"{path}: not a readable MDF file ({error})")
    where = {}
    for name, occurrences in mdf.channels_db.items():
        group, index = occurrences[0]
        if mdf.masters_db.get(group) != index:
            where[name] = (group, index)
    return mdf, where


def _fastest(signals: dict[str, Any]) -> str:
    """The channel whose time stamps have the smallest median interval (first on a tie)."""
    def interval(s):
        return float(np.median(np.diff(s.timestamps))) if len(s.timestamps) > 1 else math.inf
    return min(signals, key=lambda c: interval(signals[c]))


def _read_mdf(path: Path, cmap: dict, tyre_radius: float | None, rep: _Report) -> _Series:
    """An MDF 4 file as a :class:`_Series` on the fastest used channel's time base."""
    mdf, where = _mdf_signals(path)
    try:
        names = list(where)
        picks = _pick_columns(names, cmap, str(path), rep)
        picks.pop("time", None)  # MDF time comes from the channels' own time stamps
        _check_required({**picks, "time": _Pick(-1, "time stamps", None)}, names, str(path))
        signals = {c: mdf.get(p.name, group=where[p.name][0], index=where[p.name][1])
                   for c, p in picks.items()}
    except InputError:
        raise
    except Exception as e:
        raise InputError(f"{path}: a channel cannot be read ({_brief(e)})") from None
    finally:
        mdf.close()
    base_channel = _fastest(signals)
    base = np.asarray(signals[base_channel].timestamps, dtype=float)
    values, units_given = {"time": base}, {"time": "s"}
    for channel, sig in signals.items():
        values[channel], units_given[channel] = _mdf_values(path, channel, picks[channel], sig,
                                                            base, tyre_radius)
    columns = {c: p.name for c, p in picks.items()}
    columns["time"] = f"time stamps of {_shown(picks[base_channel].name)}"
    return _Series(str(path), "mdf", values, columns, units_given, None)


def _mdf_values(path: Path, channel: str, pick: _Pick, sig: Any, base: np.ndarray,
                tyre_radius: float | None) -> tuple[np.ndarray, str]:
    """One MDF channel in SI on the common time base (NaN outside its own time range)."""
    where = f"{path}: MDF channel {_shown(pick.name)}"
    samples = np.asarray(sig.samples)
    if samples.dtype.kind not in "biuf":
        raise InputError(f"{where} ({channel}): not numeric ({samples.dtype}); map another channel")
    ts = np.asarray(sig.timestamps, dtype=float)
    if samples.ndim != 1 or samples.shape != ts.shape:
        raise InputError(f"{where} ({channel}): {samples.shape} samples for {ts.shape} time "
                         f"stamps (an array channel?); map a scalar channel")
    if np.any(np.diff(ts) < 0):
        raise InputError(f"{where} ({channel}): its time stamps go backwards")
    unit = pick.entry["unit"] if pick.entry and pick.entry["unit"] else str(sig.unit or "")
    factor = _si_factor(channel, unit, tyre_radius, where) * (pick.entry["scale"]
                                                              if pick.entry else 1.0)
    raw = samples.astype(float)
    raw[~np.isfinite(raw)] = np.nan
    v = _to_si(raw, factor, where, channel, lambda k: f"sample {k + 1}", _Report())
    known = np.isfinite(ts) & np.isfinite(v)
    if not known.all() or ts.shape != base.shape or np.any(ts != base):
        if not known.any():  # no sample with a time and a value: missing everywhere
            return np.full(base.shape, np.nan), unit.strip()
        v = np.interp(base, ts[known], v[known], left=np.nan, right=np.nan)
    return v, unit.strip()
