"""The checks of a series: the time (increasing, no duplicates), channels that cannot be used
(dead, saturated, too few numbers) and magnitudes that betray a wrong unit."""

from __future__ import annotations

import math

import numpy as np

from ocp.errors import InputError
from mintime.logs.channels import (CHANNELS, MIN_RATE, REQUIRED, REQUIRED_ONE_OF, _KIND,
                                   _canonical_unit, _cut, _unit_key)
from mintime.logs.series import _Report, _Series


# Magnitudes that betray a wrong unit: channel kind -> (limit in SI, likely unit, why).
PLAUSIBLE: dict[str, tuple[float, str, str]] = {
    "speed": (60.0, "km/h", "no FS car exceeds 60 m/s (216 km/h)"),
    "angle": (2 * math.pi, "deg", "more than a full turn of the steering wheel"),
    "rate": (5.0, "deg/s", "a car body turns at most a few rad/s"),
    "acceleration": (50.0, "m/s^2", "more than 5 g"),
    "fraction": (1.5, "%", "a pedal travels from 0 to 1"),
    "length": (0.2, "mm", "more than 0.2 m of suspension travel"),
    "torque": (2000.0, "N m", "more than any FS motor gives"),
    "pressure": (3e7, "kPa", "more than 300 bar"),
    "force": (5000.0, "N", "more than 2.5 times the 2 kN the FS rules design a brake pedal for"),
}
POSITION_MAX = 1e8  # m, for x and y: 100 000 km from the origin is no position on a track
WHEEL_SPEED_MAX = 400.0  # rad/s: 80 m/s on a 0.2 m tyre; more is rpm or deg/s
SIDESLIP_MAX = math.pi / 2  # rad; more is degrees
PEDAL_FORCE_PEAK = (0.2, 1.5)  # N: a peak in this range is a 0..1 position or kN, not N
PRESSURE_PEAK = (2.0, 300.0)  # Pa: braking peaks of 2..300 bar labelled Pa land here
ACCEL_MIN_PEAK = 0.6  # m/s^2, with the speed varying by more than SPEED_VARIES: likely g
SPEED_VARIES = 5.0  # m/s
SATURATED_SHARE = 0.2  # share of samples stuck exactly at the maximum or the minimum
MIN_NUMERIC_SHARE = 0.5  # a channel with fewer numeric samples is excluded
# Pedal and brake channels whose rest is exactly 0: constant at 0, they say "released" (the
# driver off the pedal: a coast-down's throttle, a launch's brake), kept as data, not as dead
RELEASED_AT_ZERO = ("throttle", "brake_pedal_force", "brake_pressure_front",
                    "brake_pressure_rear")
MAX_UPSAMPLING = 10.0  # a uniform grid may have at most this many times a piece's samples
TIME_RESOLUTION = 0.01  # the float spacing of the times may be at most this share of the interval


def _clean_time(s: _Series, rep: _Report) -> None:
    """Drop rows without a time, refuse times going backwards, keep the first of repeated ones."""
    t = s.values["time"]
    bad = ~np.isfinite(t)
    if bad.all():
        raise InputError(f"{s.where}: {s.label('time')} has no numeric value")
    if bad.any():
        k = np.flatnonzero(bad)
        rep.warn(f"{s.where}: {len(k)} row(s) without a time dropped, first at {s.row(k[0])}")
        s.keep(~bad)
        t = s.values["time"]
    back = np.flatnonzero(np.diff(t) < 0)
    if len(back):
        i = back[0]
        raise InputError(f"{s.where}: time goes backwards from {t[i]:.6g} s at {s.row(i)} to "
                         f"{t[i + 1]:.6g} s at {s.row(i + 1)}; a log must be in time order (two "
                         f"logs appended? export them separately)")
    dup = np.r_[False, np.diff(t) == 0]
    if dup.any():
        k = np.flatnonzero(dup)
        rep.warn(f"{s.where}: {len(k)} repeated time(s) (first {t[k[0]]:.6g} s at {s.row(k[0])}):"
                 f" the first row of each is kept")
        s.keep(~dup)


def _median_interval(s: _Series) -> float:
    """The median sample interval; InputError below :data:`MIN_RATE` or with too few samples."""
    t = s.values["time"]
    if len(t) < 2:
        raise InputError(f"{s.where}: nothing usable: fewer than two samples with a time")
    dt = float(np.median(np.diff(t)))
    if 1 / dt < MIN_RATE:
        raise InputError(f"{s.where}: the median sample interval {dt:.4g} s is a rate of "
                         f"{1 / dt:.3g} Hz, below the {MIN_RATE:g} Hz needed; log faster, or if "
                         f"the time is in ms, say so ('time [ms]' or a channel map unit)")
    largest = float(np.max(np.abs(t)))
    resolution = float(np.spacing(largest))
    if resolution > TIME_RESOLUTION * dt:
        raise InputError(f"{s.where}: times as large as {largest:.6g} s are held to only "
                         f"{resolution:.3g} s (double precision), more than "
                         f"{100 * TIME_RESOLUTION:g} % of the {dt:.4g} s sample interval; the "
                         f"time column is not seconds of the run (a date stamp, or in µs or ns?):"
                         f" export the time from the start of the log, or give its unit")
    return dt


def _exclude(s: _Series, rep: _Report) -> dict[str, str]:
    """Leave out mostly-missing, constant and saturated channels; required ones are errors."""
    excluded = {}
    for channel in [c for c in s.values if c != "time"]:
        reason = _unusable(channel, s.values[channel])
        if reason is None:
            continue
        if channel in RELEASED_AT_ZERO and reason.startswith("constant") and \
                not np.any(np.nan_to_num(s.values[channel]) != 0.0):
            rep.warn(f"{s.where}: {s.label(channel)} is exactly 0 throughout: read as released "
                     "(the driver off the pedal) and fitted so; if the sensor was dead, remove "
                     "the column or leave it out of the channel map")
            continue
        if channel in REQUIRED:
            raise InputError(f"{s.where}: required channel {s.label(channel)} is unusable: "
                             f"{reason}; fix the logger channel or map another column")
        excluded[channel] = reason
        rep.warn(f"{s.where}: {s.label(channel)} excluded: {reason}")
        del s.values[channel]
    if not any(c in s.values for c in REQUIRED_ONE_OF):
        why = "; ".join(f"{c}: {excluded[c]}" for c in REQUIRED_ONE_OF if c in excluded)
        raise InputError(f"{s.where}: neither ay nor yaw_rate is usable ({why}); one of them is "
                         f"required")
    return excluded


def _unusable(channel: str, v: np.ndarray) -> str | None:
    """Why a channel cannot be used (see the module doc), or None."""
    ok = v[~np.isnan(v)]
    if len(ok) < MIN_NUMERIC_SHARE * len(v):
        return f"only {100 * len(ok) / len(v):.0f} % of its samples are numeric"
    lo, hi = float(ok.min()), float(ok.max())
    if hi - lo <= 1e-9 * max(1.0, abs(lo), abs(hi)):
        return f"constant at {hi:.6g} {CHANNELS[channel][0]}"
    for end, value in (("maximum", hi), ("minimum", lo)):
        share = np.count_nonzero(ok == value) / len(ok)
        exempt = value == 0 or (channel == "throttle" and value == 1.0)
        if share > SATURATED_SHARE and not exempt:
            return (f"saturated: {100 * share:.0f} % of its samples sit exactly at its {end} "
                    f"{value:.6g} {CHANNELS[channel][0]} (a clipped sensor or a wrong range)")
    return None


def _implausible(channel: str, peak: float) -> tuple[str, str] | None:
    """(why, likely unit) when a channel's peak magnitude betrays a wrong unit, or None."""
    kind = _KIND[channel]
    if channel.startswith("wheel_speed_"):
        if peak > WHEEL_SPEED_MAX:
            return f"more than {WHEEL_SPEED_MAX:g} rad/s (80 m/s on a 0.2 m tyre)", "rpm"
        return None
    if channel == "sideslip":
        return ("more than 90 degrees of side slip", "deg") if peak > SIDESLIP_MAX else None
    if channel in ("x", "y"):
        return (f"more than {POSITION_MAX / 1e3:.0f} km from the origin (GPS degrees scaled to "
                f"integers?)", "m") if peak > POSITION_MAX else None
    if channel == "brake_pedal_force" and PEDAL_FORCE_PEAK[0] < peak <= PEDAL_FORCE_PEAK[1]:
        return "a driver brakes with tens to hundreds of N (a 0..1 pedal position, or kN?)", "kN"
    if kind == "pressure" and PRESSURE_PEAK[0] < peak < PRESSURE_PEAK[1]:
        return "brake line pressures are tens of bar, millions of Pa", "bar"
    if kind in PLAUSIBLE and peak > PLAUSIBLE[kind][0]:
        return PLAUSIBLE[kind][2], PLAUSIBLE[kind][1]
    return None


def _peak(s: _Series, channel: str) -> float:
    """Largest magnitude of a channel's numeric samples (0 for a channel the log lacks)."""
    v = s.values.get(channel)
    return _peak_of(v) if v is not None else 0.0


def _peak_of(v: np.ndarray) -> float:
    """Largest magnitude of the numeric (not NaN) entries of ``v``; 0 if there are none."""
    ok = v[~np.isnan(v)]
    return float(np.max(np.abs(ok))) if len(ok) else 0.0


def _moves(s: _Series, channel: str) -> str | None:
    """Why the log shows the car accelerating along ``channel``'s axis (so a peak below
    :data:`ACCEL_MIN_PEAK` is likely in g), or None.

    ``ax``: the speed varies by more than :data:`SPEED_VARIES`.  ``ay``: speed times yaw rate
    (the lateral acceleration of steady cornering) exceeds twice :data:`ACCEL_MIN_PEAK` when the
    log has a yaw rate; without one, only when ``ax`` is small as well (a straight-line run has a
    small ``ay`` of its own, which says nothing about the unit).
    """
    speed = s.values["speed"]
    if channel == "ax":
        return (f"the speed varies by more than {SPEED_VARIES:g} m/s"
                if np.ptp(speed[~np.isnan(speed)]) > SPEED_VARIES else None)
    if "yaw_rate" in s.values:
        vr = _peak_of(speed * s.values["yaw_rate"])
        return f"speed x yaw rate reaches {vr:.3g} m/s^2" if vr > 2 * ACCEL_MIN_PEAK else None
    if "ax" in s.values and _peak(s, "ax") < ACCEL_MIN_PEAK and _moves(s, "ax"):
        return f"ax is as small and the speed varies by more than {SPEED_VARIES:g} m/s"
    return None


def _check_magnitudes(s: _Series, rep: _Report) -> None:
    """InputErrors for magnitudes that betray a wrong unit; a warning for accelerations in g."""
    for channel in [c for c in s.values if c != "time"]:
        peak = _peak(s, channel)
        bad = _implausible(channel, peak)
        unit = s.units_given[channel] or "no unit (SI)"
        if bad is not None:
            why, likely = bad
            if _KIND[channel] == "acceleration" and _unit_key(s.units_given[channel]) == "g":
                likely = "m/s^2"
            elif (_canonical_unit(channel, s.units_given[channel]) if s.units_given[channel]
                  else CHANNELS[channel][0]) == likely:  # no unit is SI
                likely = "another unit"
            raise InputError(
                f"{s.where}: {s.label(channel)} reaches {peak:.4g} {CHANNELS[channel][0]} read "
                f"with {unit}: {why}; likely the unit is {likely}, not {unit}. Give the right unit "
                f"in a channel map: [channels] \"{_cut(s.columns[channel])}\" = {{ channel = "
                f"\"{channel}\", unit = \"...\" }}")
        why = _moves(s, channel) if channel in ("ax", "ay") and peak < ACCEL_MIN_PEAK else None
        if why:
            rep.warn(f"{s.where}: {s.label(channel)} peaks at only {peak:.3g} m/s^2 (read with "
                     f"{unit}) while {why}: likely g labelled m/s^2 (give unit = \"g\" in a "
                     "channel map), or a very gentle run")
