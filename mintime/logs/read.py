"""Measured data-logger files read into SI channels, with validation.

Everything is converted to **the mintime log format**: a CSV file whose ``#`` lines before the
header are comments (kept in :attr:`Log.comments`), a header row of channel names and one row per
sample, SI units and ISO 8855 signs (x forward, y left, z up).  The channels are :data:`CHANNELS`;
``time``, ``speed``, ``steering_wheel_angle`` and at least one of ``ay`` / ``yaw_rate`` are required
(:data:`REQUIRED`, :data:`REQUIRED_ONE_OF`), any other subset is fine.  A header cell may also be
``name [unit]`` (as mintime's own ``channels.csv`` writes: ``speed [km/h]``); the unit is converted
to SI (:data:`UNITS` lists the units accepted for each kind of channel; no unit means SI).

Readers (:func:`read_log` detects the format from the file's first bytes and line)
---------------------------------------------------------------------------------
- ``mintime``: the format above.
- ``motec``: MoTeC i2 "Export Data" CSV.  MoTeC publish no description of it; the layout below is
  the one several independent public readers, writers and test fixtures found by code search agree
  on (e.g. readers of Assetto Corsa / ACC exports and ``.ld``-to-CSV converters); no file written
  by i2 itself was found in the searchable corpus.  Every cell double-quoted; a header block of
  key/value rows with a second key/value pair in columns 5-6 on most rows::

      "Format","MoTeC CSV File",,,"Workbook",""
      "Venue","...",,,"Worksheet",""
      "Vehicle","...",,,"Vehicle Desc",""
      "Driver","...",,,"Engine ID",""
      "Device","ADL"
      "Comment","",,,"Session",""
      "Log Date","14/04/2026",,,"Origin Time","0.000","s"
      "Log Time","15:30:33",,,"Start Time","0.000","s"
      "Sample Rate","200.000","Hz",,"End Time","500.000","s"
      "Duration","500.000","s",,"Start Distance","0","m"
      "Range","entire outing",,,"End Distance","20000","m"
      "Beacon Markers","110.962 226.789 342.038"

  then two blank rows, the row of channel names (``"Time","Ground Speed",...``), the row of units
  (``"s","km/h",...``), two blank rows and the data.  Some writers leave out the blank rows; the
  reader skips any number of them.
- ``aim``: AiM Race Studio CSV export, checked against a real Race Studio 3 export of an SFJ at
  Fuji (repository ``m3rlin45/libxrk``, ``tests/test_data/SFJ/CMD_SFJ_Fuji GP Sh_Generic
  testing_a_0101.csv``) and the reader/writer of the same layout in ``Zenardi/racestudio-macos``
  (``core/racestudio-io/src/csv_import.rs``, ``csv_export.rs``, which notes that AiM publish no
  description either).  Every cell double-quoted; key/value rows ``Format`` ("AiM CSV File"),
  ``Session``, ``Vehicle``, ``Racer``, ``Championship``, ``Comment``, ``Date`` ("Tuesday, December
  16, 2025"), ``Time`` ("11:49 AM"), ``Sample Rate``, ``Duration``, ``Segment``, ``Beacon Markers``
  (one cell per marker, the last the end of the export), ``Segment Times`` ("2:25.982"); one blank
  row, channel names, units (``"km/h"``, ``"g"``, ``"deg/s"``, ``"°C"``, ``" "`` for none), one
  blank row, the data.  That export's channel names include ``GPS Speed``, ``LateralAcc``,
  ``InlineAcc``, ``YawRate``, ``RollRate``, ``PitchRate``, ``steering``; all are in the alias table.
- ``mdf``: ASAM MDF 4 (``.mf4``/``.mdf``, or a file starting ``MDF``) through the optional
  ``asammdf`` package (``pip install -e '.[mdf]'``).  Channels are found by name and unit as in a
  CSV file.  Each MDF channel has its own time stamps; **the common time base is the time stamps of
  the fastest of the channels used** (smallest median interval; the first such channel on a tie),
  and every other channel is linearly interpolated onto it; outside a channel's own time range it
  counts as missing (so the ends of the log are trimmed to where every channel has data).

Channel names
-------------
A column is matched, case-insensitively and ignoring spaces, underscores and hyphens, first against
the user's channel map (:func:`read_channel_map`; it wins over everything), then against the
mintime channel names, then against the built-in :data:`ALIASES` of the usual MoTeC / AiM / mintime
``channels.csv`` names.  When several columns match one channel, the map's first key, else the
earlier alias, else the first column wins, and a warning names the others.  **The aliases assume
the logger already uses ISO 8855 signs** (lateral acceleration and yaw rate positive in a left-hand
turn, steering positive to the left); a logger with the opposite sign needs a channel map entry
with ``scale = -1.0``.  ``Damper Pos`` aliases are taken as suspension travel, bump positive, as
written: apply the motion ratio with ``scale``.  ``GPS Latitude`` / ``GPS Longitude`` are angles,
not the ground-frame ``x`` / ``y``, and are never matched.  Logger wheel speeds are usually linear
speeds (km/h): converting them to rad/s needs ``tyre_radius``.

Validation
----------
Every problem is an :class:`~mintime.errors.InputError` naming the file, the channel, the value and
the fix, or a :class:`LogWarning` (emitted with :func:`warnings.warn` and kept in
:attr:`Log.warnings`):

- the file: missing, a directory, not a regular file (a pipe would be waited on forever), a path
  the system refuses (too long, a NUL), empty, over ``max_bytes``, binary, not UTF-8, no header, a
  header only, rows with a different number of cells than the header, a cell longer than the csv
  module's field limit: errors.  Lines end at ``\\n``, ``\\r\\n`` or ``\\r`` only; the separator
  (``,``, ``;`` or tab) is the header's, never a comment's; ``;`` and tab allow decimal commas.
- a channel map: the same file checks (and at most :data:`MAP_MAX_BYTES`), UTF-8 (a BOM is
  fine), valid TOML; each entry a channel name or a table of ``channel`` (a mintime channel),
  ``unit`` (one it accepts) and ``scale`` (magnitude within :data:`SCALE_RANGE`): errors.
- a missing required channel: an error listing the file's columns with close matches (difflib).
- time: an empty or non-numeric time cell drops the row (warning); a repeated time keeps the first
  row (warning); a time going backwards is an error naming the lines and times.  Times so large
  that doubles hold them more coarsely than :data:`TIME_RESOLUTION` of the interval (a date stamp
  in ms read as s) are an error.
- sample rate: the median interval must give at least :data:`MIN_RATE` (10 Hz), else an error.
  Times further from the uniform grid between the first and the last time than 1 % of the
  interval (or 1 ms, twice the rounding of times written with three decimals, while that is under
  10 % of the interval) are resampled onto a uniform grid at the median interval by linear
  interpolation (warning with the jitter figures); times within it are only made exactly uniform.
  A grid of more than :data:`MAX_UPSAMPLING` times the samples (intervals from 1 ns to 0.1 s: no
  sampling clock) is an error.
- missing values (empty, ``nan``, ``inf``, non-numeric cells, values that overflow a float in SI
  such as 1e308 g; non-numeric and overflowing ones are counted in a warning): a gap up to
  ``max_gap`` seconds long (the time without a value: the interval between the samples bracketing
  it less one median sample interval) is interpolated linearly (warning naming channel, count and
  times); a longer gap, and a time step whose interval less one median interval exceeds
  ``max_gap``, split the log into pieces (one :class:`Log` each, named ``<stem>_partK``, warning);
  missing values at the start or end are trimmed; a piece shorter than ``min_duration`` is dropped
  (warning); a channel with fewer than half its samples numeric is excluded; nothing left is an
  error.
- units betrayed by magnitudes (:data:`PLAUSIBLE`, and :data:`POSITION_MAX` for ``x``, ``y``):
  errors naming the likely unit, except an acceleration peak below 0.6 m/s^2 while the car
  plainly accelerates along that axis (``ax``: the speed varies by more than 5 m/s; ``ay``: speed
  times yaw rate exceeds 1.2 m/s^2, or without a yaw rate ``ax`` is small too), which is a
  warning (likely g labelled m/s^2, or a very gentle run).
- a constant channel (peak-to-peak at most 1e-9 of its size) or a saturated one (more than 20 % of
  its samples exactly at its maximum or at its minimum; exact zero, where a car at rest or a
  released pedal sits, and a throttle at its full travel 1.0 do not count) is excluded
  (:attr:`Log.excluded`, warning); an excluded required channel is an error.
"""

from __future__ import annotations

import contextlib
import csv
import difflib
import gc
import logging
import math
import os
import re
import stat
import sys
import tempfile
import tomllib
import warnings
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any, Iterable, Iterator

import numpy as np

from mintime.errors import InputError
from vehicle.context import G

WHEELS = ("fl", "fr", "rl", "rr")

CHANNELS: dict[str, tuple[str, str]] = {
    "time": ("s", "time"),
    "speed": ("m/s", "speed over ground"),
    "ax": ("m/s^2", "longitudinal acceleration, body axes at the CG, gravity removed"),
    "ay": ("m/s^2", "lateral acceleration, body axes at the CG, gravity removed (left +)"),
    "yaw_rate": ("rad/s", "yaw rate (left +)"),
    "steering_wheel_angle": ("rad", "steering wheel angle (left +)"),
    "throttle": ("1", "throttle pedal, 0..1"),
    "brake_pedal_force": ("N", "brake pedal force"),
    **{f"wheel_speed_{w}": ("rad/s", f"wheel spin rate {w}") for w in WHEELS},
    "x": ("m", "position x, ground frame"),
    "y": ("m", "position y, ground frame"),
    "motor_torque": ("N m", "torque at the motor shaft"),
    "brake_pressure_front": ("Pa", "front brake line pressure"),
    "brake_pressure_rear": ("Pa", "rear brake line pressure"),
    **{f"suspension_travel_{w}": ("m", f"suspension travel {w} (bump +)") for w in WHEELS},
    "roll_rate": ("rad/s", "roll rate about x"),
    "pitch_rate": ("rad/s", "pitch rate about y"),
    "sideslip": ("rad", "side-slip angle of the CG"),
}
REQUIRED: tuple[str, ...] = ("time", "speed", "steering_wheel_angle")
REQUIRED_ONE_OF: tuple[str, ...] = ("ay", "yaw_rate")  # at least one of these
MIN_RATE = 10.0  # Hz
SOURCE_FORMATS = ("mintime", "motec", "aim", "mdf")

_KIND = {"time": "time", "speed": "speed", "ax": "acceleration", "ay": "acceleration",
         "yaw_rate": "rate", "roll_rate": "rate", "pitch_rate": "rate",
         "steering_wheel_angle": "angle", "sideslip": "angle", "throttle": "fraction",
         "brake_pedal_force": "force", "x": "length", "y": "length", "motor_torque": "torque",
         "brake_pressure_front": "pressure", "brake_pressure_rear": "pressure",
         **{f"wheel_speed_{w}": "rate" for w in WHEELS},
         **{f"suspension_travel_{w}": "length" for w in WHEELS}}

UNITS: dict[str, dict[str, float]] = {  # kind of channel -> {unit: factor to SI}
    "time": {"s": 1.0, "ms": 1e-3},
    "speed": {"m/s": 1.0, "km/h": 1 / 3.6, "mph": 0.44704},
    "acceleration": {"m/s^2": 1.0, "g": G},
    "angle": {"rad": 1.0, "deg": math.pi / 180},
    "rate": {"rad/s": 1.0, "deg/s": math.pi / 180, "rpm": 2 * math.pi / 60},
    "fraction": {"1": 1.0, "%": 0.01},
    "force": {"N": 1.0, "kN": 1e3, "kg": G, "lbf": 4.4482216152605},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "mbar": 1e2,
                 "psi": 6894.757293168},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "torque": {"N m": 1.0, "kN m": 1e3},
}
_SPELLINGS = {  # other spellings (compared lower-case without spaces, dots, '*', '·') -> unit
    "sec": "s", "msec": "ms", "kph": "km/h", "kmh": "km/h", "km/hr": "km/h", "kmph": "km/h",
    "mps": "m/s", "m/s/s": "m/s^2", "m/s2": "m/s^2", "ms^-2": "m/s^2", "ms-2": "m/s^2",
    "degrees": "deg", "degree": "deg", "radians": "rad", "deg/sec": "deg/s", "dps": "deg/s",
    "rad/sec": "rad/s", "rev/min": "rpm", "1/min": "rpm", "-": "1", "ratio": "1",
    "kgf": "kg", "nm": "N m", "knm": "kN m", "n": "N", "kn": "kN",
}
_EXTRA_LINEAR_SPEED = "a linear speed (km/h, mph, m/s) with tyre_radius"


def _unit_key(unit: str) -> str:
    """A unit as compared: lower case, no spaces, dots, '*' or '·', '²' as '^2', '°' as 'deg'."""
    key = unit.strip().lower().replace("²", "^2").replace("°", "deg").replace("º", "deg")
    return re.sub(r"[\s.*·]", "", key)


_UNIT_LOOKUP = {_unit_key(u): u for table in UNITS.values() for u in table}
_UNIT_LOOKUP.update({_unit_key(k): v for k, v in _SPELLINGS.items()})

ALIASES: dict[str, tuple[str, ...]] = {  # earlier names win when a file has several
    "time": ("Time", "Elapsed Time", "Session Time", "t"),
    "speed": ("Ground Speed", "Corr Speed", "GPS Speed", "Vehicle Speed", "Speed"),
    "ax": ("G Force Long", "G Long", "Longitudinal Acceleration", "Accel Long", "Long Accel",
           "InlineAcc", "Accel Longitudinal", "a_x"),
    "ay": ("G Force Lat", "G Lat", "Lateral Acceleration", "Accel Lat", "Lat Accel",
           "LateralAcc", "Accel Lateral", "a_y"),
    "yaw_rate": ("Yaw Rate", "Gyro Z", "Yaw Velocity", "psi_dot"),
    "roll_rate": ("Roll Rate", "Gyro X"),
    "pitch_rate": ("Pitch Rate", "Gyro Y"),
    "steering_wheel_angle": ("Steering Wheel Angle", "Steered Angle", "Steering Angle",
                             "Steer Angle", "Steering", "delta_sw"),
    "throttle": ("Throttle Pos", "Throttle Pedal", "TPS", "Throttle Position", "Throttle",
                 "Accel Pedal Pos", "APPS", "Throttle pct"),
    "brake_pedal_force": ("Brake Pedal Force", "Brake Force", "Pedal Force", "f_brake_pedal"),
    "motor_torque": ("Motor Torque", "Motor Trq", "t_motor"),
    "brake_pressure_front": ("Brake Pres Front", "Brake Pressure Front", "Brake Pres F",
                             "Brake Pressure F", "Brake Press Front", "p_brake_front"),
    "brake_pressure_rear": ("Brake Pres Rear", "Brake Pressure Rear", "Brake Pres R",
                            "Brake Pressure R", "Brake Press Rear", "p_brake_rear"),
    "x": ("Position X", "Pos X"),
    "y": ("Position Y", "Pos Y"),
    "sideslip": ("Sideslip", "Side Slip", "Sideslip Angle", "Body Slip Angle",
                 "Vehicle Slip Angle", "beta"),
}
_CORNER_WORDS = {"fl": ("FL", "Front Left", "LF"), "fr": ("FR", "Front Right", "RF"),
                 "rl": ("RL", "Rear Left", "LR"), "rr": ("RR", "Rear Right")}
for _w, _words in _CORNER_WORDS.items():
    ALIASES[f"wheel_speed_{_w}"] = tuple(f"{base} {c}" for c in _words for base in (
        "Wheel Speed", "Wheel Spd", "WheelSpeed")) + (f"Speed {_words[0]}", f"omega_{_w}")
    ALIASES[f"suspension_travel_{_w}"] = tuple(f"{base} {c}" for c in _words for base in (
        "Damper Pos", "Damper Position", "Susp Pos", "Suspension Travel", "Damper Travel")) + (
        f"z_{_w}",)


def _name_key(name: str) -> str:
    """A column or channel name as compared: lower case without spaces, '_' or '-'."""
    return re.sub(r"[\s_\-]", "", name.strip().lower())


_ALIAS_LOOKUP: dict[str, tuple[str, int]] = {}
for _ch, _names in ALIASES.items():
    for _rank, _alias in enumerate(_names):
        _ALIAS_LOOKUP.setdefault(_name_key(_alias), (_ch, _rank))
_CHANNEL_KEYS = {_name_key(c): c for c in CHANNELS}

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
MAX_UPSAMPLING = 10.0  # a uniform grid may have at most this many times a piece's samples
TIME_RESOLUTION = 0.01  # the float spacing of the times may be at most this share of the interval
MAP_MAX_BYTES = 1e6  # a channel map is a few lines of TOML


class LogWarning(UserWarning):
    """Something in a log that was repaired or left out: it is also kept in :attr:`Log.warnings`."""


@dataclass
class Log:
    """One uninterrupted piece of a measured log, uniformly sampled, in SI units.

    Attributes
    ----------
    name : str
        The file's stem, with ``_partK`` (K from 1) when the file was split into pieces.
    path : Path or None
        The file it came from.
    t : numpy.ndarray
        Uniform sample times in s, starting at the first kept sample's time (not shifted to 0).
    channels : dict
        mintime channel name -> SI values on ``t`` (``time`` itself is not included).
    units : dict
        SI unit of each channel in ``channels``.
    source_format : str
        ``'mintime'``, ``'motec'``, ``'aim'`` or ``'mdf'``.
    sample_rate : float
        Hz, ``1 / (t[1] - t[0])``.
    warnings : list of str
        Every warning about the file and about this piece.
    excluded : dict
        Channel -> why it was left out (constant, saturated, mostly missing).
    comments : list of str
        The ``#`` lines before the header of a mintime CSV, without the ``#``.
    column_names : dict
        mintime channel (``time`` included) -> the column (or MDF channel) it came from.
    meta : dict
        A logger export's header block (``Venue``, ``Driver``, ``Session`` ...), as text.
    """

    name: str
    path: Path | None
    t: np.ndarray
    channels: dict[str, np.ndarray]
    units: dict[str, str]
    source_format: str
    sample_rate: float
    warnings: list[str] = field(default_factory=list)
    excluded: dict[str, str] = field(default_factory=dict)
    comments: list[str] = field(default_factory=list)
    column_names: dict[str, str] = field(default_factory=dict)
    meta: dict[str, str] = field(default_factory=dict)


# ----------------------------------------------------------------------------- units


def _accepted_units(channel: str) -> list[str]:
    accepted = list(UNITS[_KIND[channel]])
    return accepted + [_EXTRA_LINEAR_SPEED] if channel.startswith("wheel_speed_") else accepted


def _canonical_unit(channel: str, unit: str) -> str | None:
    """The unit of :data:`UNITS` a spelling stands for, if it is one this channel accepts."""
    canon = _UNIT_LOOKUP.get(_unit_key(unit))
    if canon in UNITS[_KIND[channel]]:
        return canon
    if channel.startswith("wheel_speed_") and canon in UNITS["speed"]:
        return canon
    return None


def _si_factor(channel: str, unit: str, tyre_radius: float | None, where: str) -> float:
    """Factor from ``unit`` to the channel's SI unit; ``where`` names the file and column."""
    if not unit.strip():
        return 1.0
    canon = _canonical_unit(channel, unit)
    if canon is None:
        raise InputError(f"{where} ({channel}): unknown unit {_shown(unit)}; units accepted for "
                         f"{channel}: {', '.join(_accepted_units(channel))}. Fix the header or "
                         f"give the unit in a channel map")
    if canon in UNITS[_KIND[channel]]:
        return UNITS[_KIND[channel]][canon]
    if tyre_radius is None:
        raise InputError(f"{where} ({channel}): a linear wheel speed in {_shown(unit)}; converting "
                         f"it to rad/s needs the tyre radius: pass tyre_radius (m) to the reader")
    return UNITS["speed"][canon] / tyre_radius


# ----------------------------------------------------------------------------- channel map


def _cut(text: str, limit: int = 60) -> str:
    """``text`` cut to ``limit`` characters, '...' marking the cut."""
    return text if len(text) <= limit else text[:limit] + "..."


def _shown(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a message stays one readable line)."""
    return _cut(repr(value), limit)


SCALE_RANGE = (1e-9, 1e9)  # magnitude of a channel map's scale: a sign, a gain, a motion ratio


def _map_scale(key: str, scale: Any, where: str) -> float:
    """A channel map entry's scale as a float; an InputError unless a number in range."""
    lo, hi = SCALE_RANGE
    try:
        ok = not isinstance(scale, bool) and isinstance(scale, (int, float)) and lo <= abs(
            float(scale)) <= hi
    except OverflowError:  # an integer no float can hold
        ok = False
    if not ok:
        raise InputError(f"{where}: [channels] {_shown(key)}: scale = {_shown(scale)} must be a "
                         f"finite, nonzero number of magnitude {lo:g} to {hi:g} (-1.0 flips the "
                         f"sign)")
    return float(scale)


def _map_entry(key: str, value: Any, where: str) -> dict[str, Any]:
    """One channel-map entry checked: ``{'channel', 'unit' (or None), 'scale'}``."""
    if isinstance(value, str):
        value = {"channel": value}
    if not isinstance(value, dict):
        raise InputError(f"{where}: [channels] {_shown(key)} = {_shown(value)}: write a channel "
                         f'name or a table {{ channel = "speed", unit = "km/h", scale = 1.0 }}')
    unknown = sorted(str(k) for k in set(value) - {"channel", "unit", "scale"})
    if unknown:
        raise InputError(f"{where}: [channels] {_shown(key)}: unknown key(s) "
                         f"{_cut(', '.join(unknown))}; allowed: channel, unit, scale")
    channel = value.get("channel")
    if not isinstance(channel, str) or channel not in CHANNELS:
        close = difflib.get_close_matches(str(channel)[:100], list(CHANNELS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close and isinstance(channel, str) else ""
        what = "no channel" if channel is None else f"unknown channel {_shown(channel)}"
        raise InputError(f"{where}: [channels] {_shown(key)}: {what}{hint}; mintime channels: "
                         f"{', '.join(CHANNELS)}")
    unit = value.get("unit")
    if unit is not None and (not isinstance(unit, str) or _canonical_unit(channel, unit) is None):
        raise InputError(f"{where}: [channels] {_shown(key)}: unknown unit {_shown(unit)} for "
                         f"{channel}; accepted: {', '.join(_accepted_units(channel))}")
    return {"channel": channel, "unit": unit, "scale": _map_scale(key, value.get("scale", 1.0),
                                                                  where)}


def _map_table(data: dict, where: str) -> dict[str, dict[str, Any]]:
    """The checked ``[channels]`` table of a parsed channel map."""
    extra = sorted(str(k) for k in set(data) - {"channels"})
    if extra:
        raise InputError(f"{where}: unknown table or key(s) {_cut(', '.join(extra))}; a "
                         f"channel map has one [channels] table")
    table = data.get("channels")
    if not isinstance(table, dict):
        raise InputError(f'{where}: no [channels] table; write e.g. [channels] "Ground Speed" = '
                         f'{{ channel = "speed", unit = "km/h" }}')
    return {str(k): _map_entry(str(k), v, where) for k, v in table.items()}


def read_channel_map(path: str | os.PathLike) -> dict[str, dict[str, Any]]:
    """Read a TOML channel map: which file column is which mintime channel.

    Parameters
    ----------
    path : str or PathLike
        A TOML file with one ``[channels]`` table whose keys are column names and whose values
        are a channel name (``"Steer" = "steering_wheel_angle"``, unit from the file) or a table
        ``{ channel = "ay", unit = "g", scale = -1.0 }`` (``unit`` overrides the file's, ``scale``
        multiplies after the unit conversion: a sign flip or a gain).

    Returns
    -------
    dict
        Column name -> ``{'channel': str, 'unit': str or None, 'scale': float}``.

    Raises
    ------
    InputError
        The file cannot be read, is not TOML, or an entry names an unknown channel or unit.
    """
    p = Path(path)
    where = f"channel map {p}"
    raw = _read_bytes(p, where=where, max_bytes=MAP_MAX_BYTES)
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"{where}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset "
                         f"{e.start}); save it as UTF-8") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{where}: not valid TOML: {e}") from None
    except RecursionError:
        raise InputError(f"{where}: not valid TOML: arrays or tables nested too deeply; a "
                         f"channel map is one [channels] table of names and inline "
                         f"tables") from None
    return _map_table(data, where)


def _as_map(channel_map: Any) -> dict[str, dict[str, Any]]:
    """A channel map given as a path, a :func:`read_channel_map` result or ``None``."""
    if channel_map is None:
        return {}
    if isinstance(channel_map, (str, os.PathLike)):
        return read_channel_map(channel_map)
    if isinstance(channel_map, dict):
        table = channel_map.get("channels", channel_map)
        return _map_table({"channels": table}, "channel map")
    raise InputError(f"channel_map must be a TOML file path or a dict, not {_shown(channel_map)}")


# ----------------------------------------------------------------------------- matching


@dataclass
class _Pick:
    """The column chosen for one channel."""

    index: int
    name: str
    entry: dict[str, Any] | None  # the channel map's entry, if the map named it


def _match(name: str, cmap_keys: dict[str, tuple[int, dict]]) -> tuple[str, tuple, dict] | None:
    """(channel, priority, map entry) of one column, or None when it is no channel."""
    key = _name_key(name)
    if key in cmap_keys:
        order, entry = cmap_keys[key]
        return entry["channel"], (0, order), entry
    if key in _CHANNEL_KEYS:
        return _CHANNEL_KEYS[key], (1, 0), None
    if key in _ALIAS_LOOKUP:
        channel, rank = _ALIAS_LOOKUP[key]
        return channel, (2, rank), None
    return None


def _pick_columns(names: list[str], cmap: dict, where: str,
                  rep: _Report) -> dict[str, _Pick]:
    """The column of each channel found, by map, mintime name and alias (see the module doc)."""
    cmap_keys = {_name_key(k): (i, e) for i, (k, e) in enumerate(cmap.items())}
    found: dict[str, list[tuple[tuple, int, dict | None]]] = {}
    used_keys = set()
    for i, name in enumerate(names):
        hit = _match(name, cmap_keys)
        if hit is None:
            continue
        channel, prio, entry = hit
        if entry is not None:
            used_keys.add(_name_key(name))
        found.setdefault(channel, []).append((prio, i, entry))
    for key, (order, _) in cmap_keys.items():
        if key not in used_keys:
            rep.warn(f"{where}: channel map key {_shown(list(cmap)[order])} matches no column")
    picks = {}
    for channel, cands in found.items():
        cands.sort(key=lambda c: (c[0], c[1]))
        prio, i, entry = cands[0]
        picks[channel] = _Pick(i, names[i], entry)
        rivals = [c for c in cands[1:] if c[0][0] == prio[0]]  # as good a match as the winner
        if rivals:
            others = _cut(", ".join(_shown(names[c[1]]) for c in rivals), 300)
            rep.warn(f"{where}: {channel}: using column {_shown(names[i])}; also found {others} "
                     f"(not used; a channel map chooses)")
    return picks


def _check_required(picks: dict, names: list[str], where: str) -> None:
    """An InputError naming the missing required channels, with close matches in the file."""
    missing = [c for c in REQUIRED if c not in picks]
    if not any(c in picks for c in REQUIRED_ONE_OF):
        missing.append(" or ".join(REQUIRED_ONE_OF))
    if not missing:
        return
    unused = [n for i, n in enumerate(names) if i not in {p.index for p in picks.values()}]
    by_key = {_name_key(n): n for n in unused}
    guesses = []
    for m in missing:
        for channel in m.split(" or "):
            for alias in (channel, *ALIASES.get(channel, ())):
                for k in difflib.get_close_matches(_name_key(alias), list(by_key), n=1, cutoff=0.7):
                    if by_key[k] not in guesses:
                        guesses.append(by_key[k])
    listed = ", ".join(_shown(n, 40) for n in names[:40]) + (", ..." if len(names) > 40 else "")
    hint = f" did you mean {', '.join(_shown(g, 40) for g in guesses[:5])}?" if guesses else ""
    raise InputError(f"{where}: no channel for {', '.join(missing)}; the file has {listed}.{hint} "
                     f"Map it in a channel map (--channels map.toml): [channels] "
                     f'"<column>" = {{ channel = "{missing[0].split(" or ")[0]}", unit = "..." }}')


# ----------------------------------------------------------------------------- reports


class _Report:
    """Warnings of one file: emitted once, kept for every Log made from it."""

    def __init__(self) -> None:
        self.messages: list[str] = []

    def warn(self, message: str) -> None:
        warnings.warn(LogWarning(message), stacklevel=_outside_level())
        self.messages.append(message)


def _outside_level() -> int:
    """The ``stacklevel`` of the first frame outside this module: a warning points at the code
    that called :func:`read_log` (a fixed level pointed at a line of this module, which the
    command line printed with its source, at whatever depth the warning was made)."""
    frame, level = sys._getframe(1), 1
    while frame is not None and frame.f_code.co_filename == __file__:
        frame, level = frame.f_back, level + 1
    return level


@dataclass
class _Series:
    """A log's channels in SI before the time checks: NaN where a value is missing."""

    where: str
    fmt: str
    values: dict[str, np.ndarray]  # 'time' included
    columns: dict[str, str]
    units_given: dict[str, str]
    lines: np.ndarray | None  # file line of each sample (CSV); None: sample numbers (MDF)
    comments: list[str] = field(default_factory=list)
    meta: dict[str, str] = field(default_factory=dict)

    def row(self, i: int) -> str:
        return f"line {self.lines[i]}" if self.lines is not None else f"sample {i + 1}"

    def keep(self, mask: np.ndarray) -> None:
        self.values = {k: v[mask] for k, v in self.values.items()}
        if self.lines is not None:
            self.lines = self.lines[mask]

    def label(self, channel: str) -> str:
        return f"{channel} (column {_shown(self.columns[channel])})"


# ----------------------------------------------------------------------------- files


def _stat(path: Path, where: str, what: str, missing: str = "no such file") -> os.stat_result:
    """The status of a path that must be a regular file; an InputError for anything else.

    A path the system refuses (a name too long, a NUL character, no permission to look) is an
    InputError too, as is a directory, a pipe or a device (reading a pipe would wait forever).
    """
    try:
        info = path.stat()
    except FileNotFoundError:
        raise InputError(f"{where}: {missing}") from None
    except ValueError:  # os.stat refuses a NUL character
        raise InputError(f"{where}: not a valid path (it contains a NUL character)") from None
    except OSError as e:
        raise InputError(f"{where}: cannot be opened ({e.strerror or e}); check the path") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{where}: is a directory; give {what}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{where}: not a regular file (a pipe, socket or device); give {what}")
    return info


def _check_file(path: Path, max_bytes: float) -> None:
    """An InputError for a path that is no readable, non-empty file of acceptable size."""
    size = _stat(path, str(path), "a log file").st_size
    if size == 0:
        raise InputError(f"{path}: the file is empty")
    if size > max_bytes:
        raise InputError(f"{path}: {size / 1e6:.0f} MB is more than the limit of "
                         f"{max_bytes / 1e6:.0f} MB; export only the runs you need (or raise "
                         f"max_bytes)")


def _read_bytes(path: Path, count: int | None = None, where: str | None = None,
                max_bytes: float | None = None) -> bytes:
    """The bytes of a file (the first ``count``); ``max_bytes`` refuses larger files first."""
    where = where or str(path)
    if max_bytes is not None:
        size = _stat(path, where, "a TOML file", "cannot be read (no such file)").st_size
        if size > max_bytes:
            raise InputError(f"{where}: {size} bytes is more than the {max_bytes:.0f} bytes a "
                             f"channel map can have; give the channel map's TOML file")
    try:
        with open(path, "rb") as f:
            return f.read() if count is None else f.read(count)
    except (OSError, ValueError) as e:
        why = e.strerror if isinstance(e, OSError) and e.strerror else e
        raise InputError(f"{where}: cannot be read ({why})") from None


def _decode(path: Path, raw: bytes) -> str:
    """The file's text; binary and non-UTF-8 files are InputErrors."""
    if b"\0" in raw[:65536]:
        raise InputError(f"{path}: a binary file, not a CSV log (MDF files must start with 'MDF' "
                         f"or end in .mf4/.mdf)")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise InputError(f"{path}: not UTF-8 text (byte 0x{raw[e.start]:02x} at offset {e.start});"
                         f" export or save the log as UTF-8 CSV") from None


def _is_mdf(path: Path) -> bool:
    return path.suffix.lower() in (".mf4", ".mdf") or _read_bytes(path, 3) == b"MDF"


def _delimiter(line: str) -> str:
    return max((",", ";", "\t"), key=line.count)


def _lines(text: str) -> list[str]:
    """The lines of a text, split at ``\\n``, ``\\r\\n`` and ``\\r`` only, as the csv module
    does (``str.splitlines`` also splits at form feeds, U+0085, U+2028, ... inside a cell)."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    if lines[-1] == "":
        lines.pop()
    return lines


def _comment(line: str) -> bool:
    return line.lstrip().startswith("#")


def _detect(path: Path, first: str, number: int, delim: str) -> str:
    """'motec', 'aim' or 'mintime' from the first non-blank line (line ``number``)."""
    try:
        cells = [c.strip() for c in next(csv.reader([first], delimiter=delim), [])]
    except csv.Error as e:
        raise InputError(f"{path}: line {number}: {_csv_error(e)}") from None
    if len(cells) >= 2 and cells[0].lower() == "format":
        if "motec" in cells[1].lower():
            return "motec"
        if "aim" in cells[1].lower():
            return "aim"
        raise InputError(f"{path}: \"Format\" {_shown(cells[1])} is neither a MoTeC (\"MoTeC CSV "
                         f"File\") nor an AiM (\"AiM CSV File\") export; export from i2 or Race "
                         f"Studio, or convert to the mintime CSV format")
    return "mintime"


def _csv_error(e: csv.Error) -> str:
    """What a csv module error means for a log file."""
    if "field limit" in str(e):
        return (f"a cell longer than {csv.field_size_limit()} characters, which no log has (a "
                f"damaged file, or not a log?)")
    return f"not CSV ({e})"


# ----------------------------------------------------------------------------- CSV layouts


@dataclass
class _Table:
    """A CSV log split into its parts: cells still text."""

    names: list[str]
    units: list[str]
    rows: list[list[str]]
    lines: list[int]
    comments: list[str] = field(default_factory=list)
    meta: dict[str, str] = field(default_factory=dict)


def _rows(lines: list[str], start: int, delim: str) -> Iterable[tuple[int, list[str]]]:
    """(1-based line number, cells) of every line from ``start``; blank lines give []."""
    reader = csv.reader(lines[start:], delimiter=delim)
    try:
        for cells in reader:
            yield start + reader.line_num, cells
    except csv.Error as e:
        raise InputError(f"line {start + reader.line_num}: {_csv_error(e)}") from None


def _blank(cells: list[str]) -> bool:
    if cells and cells[0].strip():  # the usual row, decided at once
        return False
    return not any(c.strip() for c in cells)


def _split_header(cell: str) -> tuple[str, str]:
    """'speed [km/h]' -> ('speed', 'km/h'); 'speed' -> ('speed', '').

    The unit is the text between the last '[' and a final ']', without brackets; there must be
    a name before it.  (Found with str.rfind: the regular expression this was backtracked
    quadratically over a long run of spaces inside a cell.)
    """
    text = cell.strip()
    k = text.rfind("[")
    if not text.endswith("]") or k < 0 or "]" in text[k + 1:-1]:
        return text, ""
    name = text[:k].rstrip()
    return (name, text[k + 1:-1].strip()) if name else (text, "")


def _mintime_table(lines: list[str], delim: str) -> _Table:
    """``#`` comments, a header of ``name`` or ``name [unit]`` cells, data rows."""
    comments, i = [], 0
    while i < len(lines) and (not lines[i].strip() or _comment(lines[i])):
        if lines[i].strip():
            comments.append(lines[i].lstrip()[1:].strip())
        i += 1
    if i == len(lines):
        raise InputError("no header row (only comments or blank lines)")
    body = [(n, c) for n, c in _rows(lines, i, delim) if not _blank(c)]
    if not body:  # e.g. a lone '"': a quote that never closes holds the rest of the file
        raise InputError(f"line {i + 1}: no header row of channel names: from there on only empty "
                         f"cells (or a quote '\"' that is never closed)")
    names, units = zip(*(_split_header(c) for c in body[0][1]))
    return _Table(list(names), list(units), [c for _, c in body[1:]], [n for n, _ in body[1:]],
                  comments=comments)


def _logger_meta(rows: list[tuple[int, list[str]]]) -> tuple[dict[str, str], int]:
    """The key/value header block of a MoTeC/AiM export, and the index of the row after it."""
    meta, k = {}, 0
    while k < len(rows) and not _blank(rows[k][1]):
        cells = [c.strip() for c in rows[k][1]]
        if cells[0].lower() == "time" and sum(bool(c) for c in cells) >= 4:
            break  # a writer that put no blank row before the channel names
        if cells[0] in ("Beacon Markers", "Segment Times"):  # one cell each (AiM) or one cell
            meta[cells[0]] = " ".join(c for c in cells[1:] if c)
            k += 1
            continue
        meta[cells[0]] = cells[1] if len(cells) > 1 else ""
        if len(cells) > 5 and cells[4]:  # MoTeC's second column of keys
            meta[cells[4]] = cells[5]
        k += 1
    return meta, k


def _numeric_share(cells: list[str]) -> float:
    filled = [c for c in cells if c.strip()]
    return sum(_is_number(c) for c in filled) / len(filled) if filled else 0.0


def _is_number(cell: str) -> bool:
    try:
        float(cell)
    except ValueError:
        return False
    return True


def _logger_table(lines: list[str], delim: str) -> _Table:
    """MoTeC i2 / AiM Race Studio export: header block, names, units, data (module doc)."""
    rows = list(_rows(lines, 0, delim))
    first = next(k for k, (_, c) in enumerate(rows) if not _blank(c))
    meta, k = _logger_meta(rows[first:])
    body = [r for r in rows[first + k:] if not _blank(r[1])]
    if not body:
        raise InputError("a header block but no row of channel names after it")
    names = [c.strip() for c in body[0][1]]
    units = [""] * len(names)
    data = body[1:]
    if data and _numeric_share(data[0][1]) < 0.5:
        units = [c.strip() for c in data[0][1]] + [""] * max(0, len(names) - len(data[0][1]))
        data = data[1:]
    return _Table(names, units[:len(names)], [c for _, c in data], [n for n, _ in data], meta=meta)


def _check_table(table: _Table) -> None:
    """Ragged rows and empty tables are InputErrors (without the file name: the caller adds it)."""
    while table.names and not table.names[-1]:
        table.names.pop()
    width = len(table.names)
    if width == 0:
        raise InputError("no channel names in the header row")
    if not table.rows:
        raise InputError(f"a header ({_cut(', '.join(table.names[:8]), 200)}...) but no data "
                         f"rows")
    for k, (row, line) in enumerate(zip(table.rows, table.lines)):
        if len(row) > width and _blank(row[width:]):
            table.rows[k] = row = row[:width]
        if len(row) != width:
            raise InputError(f"line {line} has {len(row)} cells where the header has {width}: "
                             f"a cut or malformed row (a decimal comma in a comma-separated file?)")


def _column(table: _Table, index: int, decimal_comma: bool) -> tuple[np.ndarray, list[int]]:
    """A column as floats (NaN where empty or not finite) and the rows of non-numeric text."""
    cells = [r[index].strip() for r in table.rows]
    if decimal_comma:
        cells = [c.replace(",", ".") for c in cells]
    try:
        values = np.array(cells, dtype=float)
        bad: list[int] = []
    except ValueError:
        values, bad = np.full(len(cells), np.nan), []
        for k, c in enumerate(cells):
            try:
                values[k] = float(c)
            except ValueError:
                if c:
                    bad.append(k)
    values[~np.isfinite(values)] = np.nan
    return values, bad


def _to_si(raw: np.ndarray, factor: float, where: str, channel: str, row: Any,
           rep: _Report) -> np.ndarray:
    """``raw * factor``, a value that overflows a float (1e308 g) missing, with a warning."""
    with np.errstate(over="ignore", invalid="ignore"):
        v = raw * factor
    over = np.isfinite(raw) & ~np.isfinite(v)
    if over.any():
        k = int(np.flatnonzero(over)[0])
        v[over] = np.nan
        rep.warn(f"{where} ({channel}): {int(over.sum())} value(s) too large for a number in SI "
                 f"(e.g. {raw[k]:.4g} at {row(k)}): read as missing")
    return v


def _read_csv(path: Path, text: str, cmap: dict, tyre_radius: float | None,
              rep: _Report) -> _Series:
    """A mintime, MoTeC or AiM CSV file as a :class:`_Series`."""
    lines = _lines(text)
    number = next((k for k, ln in enumerate(lines, start=1) if ln.strip()), None)
    if number is None:
        raise InputError(f"{path}: the file has no text")
    first = lines[number - 1]
    header = next((ln for ln in lines if ln.strip() and not _comment(ln)), first)
    delim = _delimiter(header)  # a comment's ';' or ',' says nothing about the table's
    fmt = "mintime" if _comment(first) else _detect(path, first, number, delim)
    try:
        table = _logger_table(lines, delim) if fmt != "mintime" else _mintime_table(lines, delim)
        _check_table(table)
    except InputError as e:
        raise InputError(f"{path}: {e}") from None
    picks = _pick_columns(table.names, cmap, str(path), rep)
    _check_required(picks, table.names, str(path))
    values, units_given = {}, {}
    for channel, pick in picks.items():
        unit = pick.entry["unit"] if pick.entry and pick.entry["unit"] else table.units[pick.index]
        scale = pick.entry["scale"] if pick.entry else 1.0
        where = f"{path}: column {_shown(pick.name)}"
        factor = _si_factor(channel, unit, tyre_radius, where) * scale
        raw, bad = _column(table, pick.index, delim != ",")  # ';' or tab: decimal commas
        if bad:
            rep.warn(f"{where} ({channel}): {len(bad)} non-numeric cell(s) read as missing, e.g. "
                     f"{_shown(table.rows[bad[0]][pick.index])} at line {table.lines[bad[0]]}")
        values[channel] = _to_si(raw, factor, where, channel, lambda k: f"line {table.lines[k]}",
                                 rep)
        units_given[channel] = unit.strip()
    return _Series(str(path), fmt, values, {c: p.name for c, p in picks.items()}, units_given,
                   np.array(table.lines), table.comments, table.meta)


# ----------------------------------------------------------------------------- MDF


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


# ----------------------------------------------------------------------------- time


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


# ----------------------------------------------------------------------------- channel checks


def _exclude(s: _Series, rep: _Report) -> dict[str, str]:
    """Leave out mostly-missing, constant and saturated channels; required ones are errors."""
    excluded = {}
    for channel in [c for c in s.values if c != "time"]:
        reason = _unusable(channel, s.values[channel])
        if reason is None:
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


# ----------------------------------------------------------------------------- gaps and pieces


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


def _number(value: Any) -> float:
    """An option as a float (nan when it is no number a float can hold: checked by the caller)."""
    if isinstance(value, bool):
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError, OverflowError):
        return math.nan


def _check_arguments(tyre_radius: Any, max_gap: Any, min_duration: Any,
                     max_bytes: Any) -> tuple[float | None, float, float, float]:
    """The options as floats; an InputError for one that is no number in its range."""
    radius = None if tyre_radius is None else _number(tyre_radius)
    if radius is not None and not (math.isfinite(radius) and 0 < radius < 2):
        raise InputError(f"tyre_radius = {_shown(tyre_radius)} m: give the loaded tyre radius, "
                         f"> 0 m (and under 2 m)")
    gap, duration = _number(max_gap), _number(min_duration)
    if not (math.isfinite(gap) and gap >= 0):
        raise InputError(f"max_gap = {_shown(max_gap)} s must be a number >= 0")
    if not (math.isfinite(duration) and duration >= 0):
        raise InputError(f"min_duration = {_shown(min_duration)} s must be a number >= 0")
    size = _number(max_bytes)
    if not size > 0:
        raise InputError(f"max_bytes = {_shown(max_bytes)} must be a number > 0")
    return radius, gap, duration, size


def read_log(path: str | os.PathLike, channel_map: str | os.PathLike | dict | None = None,
             tyre_radius: float | None = None, max_gap: float = 0.1, min_duration: float = 1.0,
             max_bytes: float = 500e6) -> list[Log]:
    """Read a measured log into checked, uniformly sampled SI channels.

    Parameters
    ----------
    path : str or PathLike
        A mintime CSV, a MoTeC i2 or AiM Race Studio CSV export, or an MDF 4 file (module doc).
    channel_map : str, PathLike or dict, optional
        A TOML channel map file (:func:`read_channel_map`) or its result; it wins over the
        built-in aliases.
    tyre_radius : float, optional
        Loaded tyre radius in m, to convert linear wheel speeds (km/h, mph, m/s) to rad/s.
    max_gap : float
        s; missing stretches up to this long are interpolated, longer ones split the log.
    min_duration : float
        s; pieces shorter than this are dropped.
    max_bytes : float
        Files larger than this are refused.

    Returns
    -------
    list of Log
        One per uninterrupted piece (usually one), in time order.

    Raises
    ------
    InputError
        For every unreadable or unusable file, naming the file, channel, value and the fix.

    Warns
    -----
    LogWarning
        For everything repaired or left out; also kept in :attr:`Log.warnings`.
    """
    tyre_radius, max_gap, min_duration, max_bytes = _check_arguments(
        tyre_radius, max_gap, min_duration, max_bytes)
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"the log path must be a file name, not {_shown(path)}")
    p = Path(path)
    cmap = _as_map(channel_map)
    _check_file(p, max_bytes)
    rep = _Report()
    if _is_mdf(p):
        with _quiet_logger("asammdf"):
            series = _read_mdf(p, cmap, tyre_radius, rep)
    else:
        series = _read_csv(p, _decode(p, _read_bytes(p)), cmap, tyre_radius, rep)
    return _logs(series, p, max_gap, min_duration, rep)


# ----------------------------------------------------------------------------- writers


def _atomic_write(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then rename it over ``path``."""
    p = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    except OSError as e:
        raise InputError(f"{p}: cannot be written ({e.strerror or e})") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as f:
            f.write(text)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _checked_columns(t: Any, channels: dict[str, Any], where: str) -> tuple[np.ndarray, dict]:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise InputError(f"{where}: t must be a 1-D array of at least two times")
    out = {}
    for name, v in channels.items():
        if name not in CHANNELS or name == "time":
            raise InputError(f"{where}: unknown channel {name!r}; mintime channels: "
                             f"{', '.join(c for c in CHANNELS if c != 'time')}")
        out[name] = np.asarray(v, dtype=float)
        if out[name].shape != t.shape:
            raise InputError(f"{where}: channel {name!r} has {out[name].shape} values, t has "
                             f"{t.shape}")
    return t, out


def _format_columns(columns: list[np.ndarray], formats: list[str]) -> list[str]:
    """Rows of text, one cell per column formatted by its %-format (NaN as an empty cell)."""
    data = np.column_stack(columns)
    row = ",".join(formats)
    lines = [row % tuple(r) for r in data.tolist()]
    if np.isnan(data).any():  # no number written contains the letters 'nan'
        lines = [line.replace("nan", "") for line in lines]
    return lines


def write_log(path: str | os.PathLike, t: Any, channels: dict[str, Any],
              comments: Iterable[str] = ()) -> None:
    """Write channels in the mintime log format (SI, plain header), atomically.

    Parameters
    ----------
    path : str or PathLike
        The CSV file; written to a temporary file in the same directory, then renamed.
    t : array_like
        Times in s.
    channels : dict
        mintime channel name (see :data:`CHANNELS`, ``time`` excluded) -> SI values on ``t``.
        NaN is written as an empty cell.
    comments : iterable of str
        Lines written first, each as ``# line``.
    """
    t, columns = _checked_columns(t, channels, f"write_log {path}")
    lines = [f"# {line}" for c in comments for line in (str(c).splitlines() or [""])]
    lines.append(",".join(["time", *columns]))
    lines += _format_columns([t, *columns.values()], ["%.10g"] * (len(columns) + 1))
    _atomic_write(path, "\n".join(lines) + "\n")


LOGGER_NAMES: dict[str, tuple[str, str, str]] = {  # channel -> (MoTeC name, AiM name, unit)
    "speed": ("Ground Speed", "GPS Speed", "km/h"),
    "ax": ("G Force Long", "InlineAcc", "g"),
    "ay": ("G Force Lat", "LateralAcc", "g"),
    "yaw_rate": ("Yaw Rate", "YawRate", "deg/s"),
    "roll_rate": ("Roll Rate", "RollRate", "deg/s"),
    "pitch_rate": ("Pitch Rate", "PitchRate", "deg/s"),
    "steering_wheel_angle": ("Steered Angle", "Steering", "deg"),
    "throttle": ("Throttle Pos", "TPS", "%"),
    "brake_pedal_force": ("Brake Pedal Force", "Brake Pedal Force", "N"),
    "brake_pressure_front": ("Brake Pres Front", "Brake Pressure Front", "bar"),
    "brake_pressure_rear": ("Brake Pres Rear", "Brake Pressure Rear", "bar"),
    "motor_torque": ("Motor Torque", "Motor Torque", "Nm"),
    "x": ("Position X", "Position X", "m"),
    "y": ("Position Y", "Position Y", "m"),
    "sideslip": ("Sideslip Angle", "Sideslip Angle", "deg"),
    **{f"wheel_speed_{w}": (f"Wheel Speed {w.upper()}", f"Wheel Speed {c[1]}", "km/h")
       for w, c in _CORNER_WORDS.items()},
    **{f"suspension_travel_{w}": (f"Damper Pos {w.upper()}", f"Susp Pos {w.upper()}", "mm")
       for w in WHEELS},
}
LOGGER_DECIMALS = {"s": 3, "g": 5}  # decimals written per unit; 4 for the others


def _logger_columns(log: Log, which: int, tyre_radius: float | None) -> list[tuple]:
    """(name, unit, values in that unit) of a log's channels as a logger exports them."""
    columns = [("Time", "s", log.t)]
    for channel, v in log.channels.items():
        names = LOGGER_NAMES[channel]
        unit = names[2]
        if channel.startswith("wheel_speed_") and tyre_radius is None:
            unit = "rpm"
        factor = _si_factor(channel, unit, tyre_radius, f"{log.name}: {channel}")
        columns.append((names[which], unit, np.asarray(v, dtype=float) / factor))
    return columns


def _quoted(cells: list[str | None]) -> str:
    """A row of double-quoted cells; None is an empty, unquoted cell (as MoTeC writes)."""
    return ",".join("" if c is None else '"' + str(c).replace('"', '""') + '"' for c in cells)


def _logger_rows(columns: list[tuple]) -> tuple[list[str], list[str]]:
    formats = ['"%.{}f"'.format(LOGGER_DECIMALS.get(u, 4)) for _, u, _ in columns]
    return [_quoted([n for n, _, _ in columns]), _quoted([u for _, u, _ in columns])], \
        _format_columns([v for _, _, v in columns], formats)


def write_motec_csv(path: str | os.PathLike, log: Log, tyre_radius: float | None = None) -> None:
    """Write a log as a MoTeC i2 "Export Data" CSV (the layout in the module doc).

    Channels get MoTeC-style names and units (:data:`LOGGER_NAMES`: km/h, g, deg, deg/s, %, bar,
    mm, Nm); wheel speeds are written in km/h when ``tyre_radius`` (m) is given, else in rpm.
    Values have :data:`LOGGER_DECIMALS` decimals (4 unless listed).
    """
    now, t0, t1 = datetime.now(), float(log.t[0]), float(log.t[-1])
    meta, comment = log.meta, log.comments[0] if log.comments else ""
    head = [["Format", "MoTeC CSV File", None, None, "Workbook", ""],
            ["Venue", meta.get("Venue", ""), None, None, "Worksheet", ""],
            ["Vehicle", meta.get("Vehicle", ""), None, None, "Vehicle Desc", ""],
            ["Driver", meta.get("Driver", ""), None, None, "Engine ID", ""],
            ["Device", "mintime"],
            ["Comment", comment, None, None, "Session", meta.get("Session", "")],
            ["Log Date", now.strftime("%d/%m/%Y"), None, None, "Origin Time", "0.000", "s"],
            ["Log Time", now.strftime("%H:%M:%S"), None, None, "Start Time", f"{t0:.3f}", "s"],
            ["Sample Rate", f"{log.sample_rate:.3f}", "Hz", None, "End Time", f"{t1:.3f}", "s"],
            ["Duration", f"{t1 - t0:.3f}", "s", None, "Start Distance", "0", "m"],
            ["Range", "entire outing", None, None, "End Distance", "0", "m"],
            ["Beacon Markers", ""]]
    names_units, data = _logger_rows(_logger_columns(log, 0, tyre_radius))
    lines = [_quoted(r) for r in head] + ["", ""] + names_units + ["", ""] + data
    _atomic_write(path, "\r\n".join(lines) + "\r\n")


def write_aim_csv(path: str | os.PathLike, log: Log, tyre_radius: float | None = None) -> None:
    """Write a log as an AiM Race Studio CSV export (the layout in the module doc).

    Channels get AiM-style names and units (:data:`LOGGER_NAMES`); wheel speeds in km/h when
    ``tyre_radius`` (m) is given, else in rpm.  The one beacon marker is the end of the export.
    """
    now, t0, t1 = datetime.now(), float(log.t[0]), float(log.t[-1])
    minutes, seconds = divmod(t1 - t0, 60.0)
    meta, comment = log.meta, log.comments[0] if log.comments else ""
    head = [["Format", "AiM CSV File"], ["Session", meta.get("Session", log.name)],
            ["Vehicle", meta.get("Vehicle", "")], ["Racer", meta.get("Racer", "")],
            ["Championship", ""], ["Comment", comment],
            ["Date", now.strftime("%A, %B %d, %Y")], ["Time", now.strftime("%I:%M %p")],
            ["Sample Rate", f"{log.sample_rate:g}"], ["Duration", f"{t1 - t0:.3f}"],
            ["Segment", "Session"], ["Beacon Markers", f"{t1:.3f}"],
            ["Segment Times", f"{int(minutes)}:{seconds:06.3f}"]]
    names_units, data = _logger_rows(_logger_columns(log, 1, tyre_radius))
    lines = [_quoted(r) for r in head] + [""] + names_units + [""] + data
    _atomic_write(path, "\r\n".join(lines) + "\r\n")
