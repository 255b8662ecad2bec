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
Every problem is an :class:`~ocp.errors.InputError` naming the file, the channel, the value and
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
  (:attr:`Log.excluded`, warning); an excluded required channel is an error.  A pedal or brake
  channel (:data:`mintime.logs.checks.RELEASED_AT_ZERO`) exactly 0 throughout is not dead but
  released -- a coast-down's throttle, a launch's brake -- and kept as data (warning: so the fit
  cannot invent drive or braking there; a dead sensor's column is removed by the user).
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any

from ocp.errors import InputError
from mintime.logs.channel_map import _as_map
from mintime.logs.channels import Log, _shown
from mintime.logs.csv_tables import _read_csv
from mintime.logs.mdf import _quiet_logger, _read_mdf
from mintime.logs.pieces import _logs
from mintime.logs.series import _Report
from mintime.logs.source import _check_file, _decode, _is_mdf, _read_bytes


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
