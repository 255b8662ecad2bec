"""Writing logs: the mintime format, and MoTeC and AiM CSV exports of a :class:`Log` (tests
and SYNTHETIC logs use them)."""

from __future__ import annotations

import os
import tempfile
from datetime import datetime
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ocp.errors import InputError
from mintime.logs.channels import CHANNELS, WHEELS, _CORNER_WORDS, Log, _si_factor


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
