"""Property-based tests of every log input: mutated logs and channel maps through ``read_log``.

The strategies start from valid logs -- a mintime CSV (``write_log``), a CSV with ``name [unit]``
headers, a MoTeC i2 and an AiM Race Studio export (``write_motec_csv`` / ``write_aim_csv``), an
MDF 4 file (asammdf) -- and a channel map TOML, and mutate them: rows and columns deleted,
duplicated, swapped; cells blanked or replaced by garbage (text, NaN, inf, 1e400, integers of
thousands of digits, strings longer than the csv module's field limit); units wrong or unknown;
headers renamed; the time column reversed, constant, in ms, jittered, with huge gaps or offsets;
every channel constant; files cut at a random byte, with non-UTF-8 or NUL bytes, CR/LF mixes,
a BOM, semicolons, decimal commas, extra separators; channel maps with wrong types, unknown
targets, nested tables, huge integers, bad TOML; paths that are missing, directories, too long.

The invariant (:func:`check_outcome`): ``read_log`` either

- returns a non-empty list of :class:`~mintime.logs.channels.Log`, each on a finite, strictly
increasing,
  uniform time grid (steps equal to 1e-9 of the step plus four float spacings of the largest
  time: the grid is ``t0 + k * step``) lasting at least ``min_duration``, with the required
  channels, every channel a finite float array on that grid, in its SI unit and inside the
  module's own plausibility limits (a value the reader would refuse must not come out of it by
  interpolation either); or
- raises :class:`~ocp.errors.InputError` whose message is non-empty, at most three lines and
  4000 characters, and names the log file or the channel map file,

and nothing else: any other exception fails the test, and so does an example running longer than
:data:`TIME_LIMIT` (a SIGALRM guard, which also interrupts a blocking read) or hypothesis'
deadline.  numpy's RuntimeWarnings (an overflow inside the reader) count as failures too.

Two metamorphic properties check what the invariant cannot, that valid input is read right:
changes that must not matter (comments and metadata of any text, ``,`` ``;`` or tab between
cells with decimal commas where allowed, any line end, quoting, a BOM, a trailing separator, the
columns in any order, unknown extra columns of any text) give exactly the same logs, and a
channel map naming the columns as what they are gives the same logs, ``scale = -1.0`` negating
exactly its channel.

Profiles: the default (CI) runs a few hundred examples in total in well under a minute;
``HYPOTHESIS_PROFILE=fuzz`` runs about thirty times more, and ``pytest -m fuzz`` runs the fuzz
profile of the CSV property alone.  ``bench/fuzz_logs.py`` draws its cases from :func:`cases`.

Below the properties, one regression test per bug the properties found, with the input that
triggered it.
"""

from __future__ import annotations

import csv
import json
import math
import os
import re
import tempfile
import warnings
from dataclasses import dataclass, field, replace
from functools import lru_cache, partial
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pytest
from hypothesis import event, given
from hypothesis import strategies as st

from ocp.errors import InputError
from mintime.logs.channels import ALIASES, UNITS, WHEELS, _KIND, LogWarning, _name_key, _si_factor
from mintime.logs.checks import PLAUSIBLE, POSITION_MAX, SIDESLIP_MAX, WHEEL_SPEED_MAX
from mintime.logs.csv_tables import _split_header
from mintime.logs.write import LOGGER_NAMES
from mintime.logs.channel_map import read_channel_map
from mintime.logs.channels import CHANNELS, Log
from mintime.logs.read import read_log
from mintime.logs.write import write_aim_csv, write_log, write_motec_csv

import _properties
from _properties import TIME_LIMIT, skip_unless_fuzz, time_limit

try:
    import asammdf
except ImportError:  # the mdf extra is not installed: MDF cases are skipped
    asammdf = None

EXAMPLES = {  # examples per property and profile
    "ci": {"csv": 200, "map": 80, "mdf": 50, "path": 25},
    "fuzz": {"csv": 6000, "map": 2500, "mdf": 1500, "path": 400},
}
DEADLINE_MS = 5000  # hypothesis' deadline per example (CI machines are slow)
# profile_settings(test, profile=None): one property's settings in a profile
profile_settings = partial(_properties.profile_settings, EXAMPLES, deadline_ms=DEADLINE_MS)


# ----------------------------------------------------------------------------- the invariant


REQUIRED_ONE_OF = ("ay", "yaw_rate")


def _peak_limit(channel: str) -> float:
    """The largest magnitude the reader accepts for a channel (its own limits), inf if none."""
    if channel.startswith("wheel_speed_"):
        return WHEEL_SPEED_MAX
    if channel == "sideslip":
        return SIDESLIP_MAX
    if channel in ("x", "y"):
        return POSITION_MAX
    kind = _KIND[channel]
    return PLAUSIBLE[kind][0] if kind in PLAUSIBLE else math.inf


def check_logs(result: Any, min_duration: float = 1.0) -> None:
    """Assert that ``result`` is what :func:`read_log` promises (see the module docstring)."""
    assert isinstance(result, list) and result, f"not a non-empty list: {result!r}"
    for log in result:
        assert isinstance(log, Log) and log.name
        t = log.t
        assert isinstance(t, np.ndarray) and t.dtype == np.float64 and t.ndim == 1, t
        assert len(t) >= 2 and np.all(np.isfinite(t)), f"{log.name}: time not finite"
        steps = np.diff(t)
        assert np.all(steps > 0), f"{log.name}: time not strictly increasing"
        step = (t[-1] - t[0]) / (len(t) - 1)
        tol = 1e-9 * step + 4 * np.spacing(np.max(np.abs(t)))
        assert np.max(np.abs(steps - step)) <= tol, f"{log.name}: time grid not uniform"
        assert t[-1] - t[0] >= min_duration - 1e-9, f"{log.name}: shorter than min_duration"
        assert math.isfinite(log.sample_rate) and math.isclose(
            log.sample_rate, 1 / (t[1] - t[0]), rel_tol=1e-6), (log.sample_rate, t[:2])
        assert {"speed", "steering_wheel_angle"} <= set(log.channels), log.channels.keys()
        assert any(c in log.channels for c in REQUIRED_ONE_OF), log.channels.keys()
        for channel, v in log.channels.items():
            assert channel in CHANNELS and channel != "time", channel
            assert isinstance(v, np.ndarray) and v.dtype == np.float64 and v.shape == t.shape
            assert np.all(np.isfinite(v)), f"{log.name}: {channel} not finite"
            assert np.max(np.abs(v)) <= _peak_limit(channel), f"{log.name}: {channel} implausible"
            assert log.units[channel] == CHANNELS[channel][0]


def check_error(error: InputError, names: tuple[str, ...]) -> None:
    """Assert that an InputError's message is short, non-empty and names one of ``names``."""
    message = str(error)
    assert message.strip(), "empty message"
    assert len(message) <= 4000 and message.count("\n") <= 2, f"message too long: {message[:300]}"
    assert any(n in message for n in names), f"message names none of {names}: {message[:300]}"


def check_outcome(read: Callable[[], list[Log]], names: tuple[str, ...],
                  min_duration: float = 1.0, limit: float = TIME_LIMIT) -> str:
    """Run ``read`` under the invariant; 'result' or 'input error' (anything else propagates).

    ``names`` are the strings of which an error message must contain one (the log path, the
    channel map path).  LogWarnings are silenced; numpy's RuntimeWarnings are errors, so that
    an overflow or an invalid operation inside the reader is found where it happens.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        warnings.simplefilter("error", RuntimeWarning)
        try:
            with time_limit(limit):
                result = read()
        except InputError as e:
            check_error(e, names)
            return "input error"
    check_logs(result, min_duration)
    return "result"


# ----------------------------------------------------------------------------- valid logs


RADIUS = 0.2  # m
FORMATS = ("mintime", "units", "motec", "aim")
RATES = (20.0, 100.0)  # Hz
DURATIONS = (2.5, 4.0)  # s, over min_duration = 1 s so that rows can go
UNITS_WRITTEN = {"speed": ("km/h", 3.6), "ay": ("g", 1 / 9.81), "ax": ("g", 1 / 9.81),
                 "yaw_rate": ("deg/s", 180 / math.pi),
                 "steering_wheel_angle": ("deg", 180 / math.pi), "throttle": ("%", 100.0),
                 "brake_pedal_force": ("kg", 1 / 9.81), "brake_pressure_front": ("bar", 1e-5),
                 "wheel_speed_fl": ("rpm", 30 / math.pi), "suspension_travel_fl": ("mm", 1e3)}


def base_channels(duration: float, rate: float, full: bool) -> tuple[np.ndarray, dict]:
    """A smooth, plausible run in SI: the required channels, and every channel if ``full``."""
    t = np.arange(int(round(duration * rate))) / rate
    ch = {"speed": 12 + 3 * np.sin(0.5 * t), "ay": 8 * np.sin(0.9 * t) + 0.3,
          "yaw_rate": 0.6 * np.sin(0.9 * t) + 0.02,
          "steering_wheel_angle": 1.2 * np.sin(0.9 * t) + 0.01}
    if full:
        ch.update({"ax": 4 * np.cos(0.5 * t), "throttle": 0.5 + 0.45 * np.sin(0.3 * t),
                   "brake_pedal_force": 300 + 250 * np.cos(0.4 * t),
                   "brake_pressure_front": 2e6 + 1e6 * np.sin(t),
                   "motor_torque": 80 + 60 * np.sin(t), "x": 12 * t, "y": np.sin(0.2 * t),
                   "sideslip": 0.04 * np.sin(0.9 * t), "roll_rate": 0.1 * np.sin(t)})
        ch.update({f"wheel_speed_{w}": (ch["speed"] + 0.1 * k * np.sin(t)) / RADIUS
                   for k, w in enumerate(WHEELS)})
        ch.update({f"suspension_travel_{w}": 0.01 * np.sin(t + k)
                   for k, w in enumerate(WHEELS)})
    return t, ch


@dataclass
class Doc:
    """A CSV log as editable parts: cells are text; ``meaning`` is each column's channel."""

    fmt: str  # 'mintime', 'units' (both: comments, then 'name [unit]' headers), 'motec', 'aim'
    comments: list[str]  # mintime: the '#' lines; loggers: the header block as rows of cells
    head: list[list[str]]
    names: list[str]
    units: list[str]
    meaning: list[str | None]
    rows: list[list[str]]
    units_row: bool = True  # loggers: the row of units is written
    blank_rows: int = 2  # loggers: blank rows between the units and the data

    def copy(self) -> "Doc":
        return replace(self, comments=list(self.comments), head=[list(r) for r in self.head],
                       names=list(self.names), units=list(self.units),
                       meaning=list(self.meaning), rows=[list(r) for r in self.rows])

    @property
    def logger(self) -> bool:
        return self.fmt in ("motec", "aim")


def _parse_mintime(text: str, fmt: str, meaning: list[str | None]) -> Doc:
    lines = text.splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    header, *data = [ln for ln in lines if not ln.startswith("#")]
    split = [_split_header(c) for c in header.split(",")]
    return Doc(fmt, comments, [], [n for n, _ in split], [u for _, u in split], meaning,
               [r.split(",") for r in data])


def _parse_logger(text: str, fmt: str, meaning: list[str | None]) -> Doc:
    rows = list(csv.reader(text.splitlines()))
    k = next(i for i, r in enumerate(rows) if r and r[0] == "Time" and len(r) > 2)
    data = [r for r in rows[k + 2:] if r]
    return Doc(fmt, [], rows[:k], rows[k], rows[k + 1], meaning, data,
               blank_rows=2 if fmt == "motec" else 1)


@lru_cache(maxsize=None)
def base_text(fmt: str, duration: float, rate: float, full: bool) -> tuple[str, tuple]:
    """A valid log of one format as text, and the channel of each of its columns."""
    t, ch = base_channels(duration, rate, full)
    meaning = ("time", *ch)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "base.csv"
        if fmt == "units":
            header = ["time [s]"] + [f"{c} [{UNITS_WRITTEN[c][0]}]" if c in UNITS_WRITTEN else c
                                     for c in ch]
            cols = [t] + [v * UNITS_WRITTEN[c][1] if c in UNITS_WRITTEN else v
                          for c, v in ch.items()]
            lines = [",".join(header)] + [",".join(f"{c[i]:.10g}" for c in cols)
                                          for i in range(len(t))]
            path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        else:
            write_log(path, t, ch, comments=["a base log of the property tests"])
            if fmt in ("motec", "aim"):
                log = read_log(path)[0]
                (write_motec_csv if fmt == "motec" else write_aim_csv)(path, log)
        return path.read_text(encoding="utf-8"), meaning


def base_doc(fmt: str, duration: float, rate: float, full: bool) -> Doc:
    """A fresh, editable copy of a valid log."""
    text, meaning = base_text(fmt, duration, rate, full)
    parse = _parse_logger if fmt in ("motec", "aim") else _parse_mintime
    return parse(text, fmt, list(meaning))


# ----------------------------------------------------------------------------- rendering


@dataclass(frozen=True)
class Style:
    """How a :class:`Doc` is written out."""

    delimiter: str = ","
    decimal_comma: bool = False  # ',' in numbers (with ';' between cells, as Excel in Europe)
    newline: str = "\n"  # or '\r\n', '\r', 'mixed' (each line ends differently)
    bom: bool = False
    quote: bool | None = None  # None: as the format writes them (loggers quote every cell)
    trailing: bool = False  # an extra separator at the end of every row


NUMBER = re.compile(r"^[+-]?\d+\.\d*(e[+-]?\d+)?$", re.IGNORECASE)


def render(doc: Doc, style: Style = Style()) -> bytes:
    """The bytes of a document written in a style."""
    quote = doc.logger if style.quote is None else style.quote
    end = style.delimiter if style.trailing else ""

    def row(cells: list[str], data: bool = False) -> str:
        out = []
        for c in cells:
            if data and style.decimal_comma and NUMBER.match(c):
                c = c.replace(".", ",")
            out.append('"' + c.replace('"', '""') + '"' if quote else c)
        return style.delimiter.join(out) + end

    if doc.logger:
        lines = [row(r) if r else "" for r in doc.head] + [row(doc.names)]
        lines += ([row(doc.units)] if doc.units_row else []) + [""] * doc.blank_rows
    else:
        lines = list(doc.comments) + [row([f"{n} [{u}]" if u else n
                                           for n, u in zip(doc.names, doc.units)])]
    lines += [row(r, data=True) for r in doc.rows]
    if style.newline == "mixed":
        text = "".join(ln + ("\n", "\r\n", "\r")[k % 3] for k, ln in enumerate(lines))
    else:
        text = style.newline.join(lines) + style.newline
    return (b"\xef\xbb\xbf" if style.bom else b"") + text.encode("utf-8", "surrogatepass")


# ----------------------------------------------------------------------------- mutations


def _time_column(doc: Doc) -> int | None:
    keys = [_name_key(n) for n in doc.names]
    return keys.index("time") if "time" in keys else None


def _floats(doc: Doc, j: int) -> np.ndarray:
    def value(c: str) -> float:
        try:
            return float(c.strip().strip('"'))
        except ValueError:
            return math.nan
    return np.array([value(r[j]) if j < len(r) else math.nan for r in doc.rows])


def _set_floats(doc: Doc, j: int, v: np.ndarray, fmt: str = "%.10g") -> None:
    for r, x in zip(doc.rows, v):
        if j < len(r):
            r[j] = "" if math.isnan(x) else fmt % x


@dataclass(frozen=True)
class Rows:
    """Delete, duplicate or swap data rows, or keep only the first ``i`` ('head')."""

    op: str
    i: int
    j: int = 0

    def apply(self, doc: Doc) -> None:
        n = len(doc.rows)
        if n == 0:
            return
        i, j = self.i % n, self.j % n
        if self.op == "delete":
            del doc.rows[i]
        elif self.op == "duplicate":
            doc.rows.insert(i, list(doc.rows[i]))
        elif self.op == "swap":
            doc.rows[i], doc.rows[j] = doc.rows[j], doc.rows[i]
        elif self.op == "head":
            del doc.rows[self.i % 4:]  # 0 to 3 rows left


@dataclass(frozen=True)
class Columns:
    """Delete, duplicate or swap whole columns (name, unit and cells)."""

    op: str
    i: int
    j: int = 0

    def apply(self, doc: Doc) -> None:
        n = len(doc.names)
        if n == 0:
            return
        i, j = self.i % n, self.j % n
        parts = [doc.names, doc.units, doc.meaning] + doc.rows
        for p in parts:
            if i >= len(p) or j >= len(p):
                continue
            if self.op == "delete":
                del p[i]
            elif self.op == "duplicate":
                p.insert(i, p[i])
            elif self.op == "swap":
                p[i], p[j] = p[j], p[i]


@dataclass(frozen=True)
class Cell:
    """One data cell, or every cell of a column ('column'), replaced by some text."""

    i: int
    j: int
    text: str
    column: bool = False

    def apply(self, doc: Doc) -> None:
        if not doc.rows:
            return
        rows = doc.rows if self.column else [doc.rows[self.i % len(doc.rows)]]
        for r in rows:
            if r:
                r[self.j % len(r)] = self.text


@dataclass(frozen=True)
class Header:
    """Rename a column, or give it another unit."""

    what: str  # 'name' or 'unit'
    j: int
    text: str

    def apply(self, doc: Doc) -> None:
        cells = doc.names if self.what == "name" else doc.units
        if cells:
            cells[self.j % len(cells)] = self.text


@dataclass(frozen=True)
class Time:
    """Edit the time column: reversed, constant, scaled, jittered, with gaps, offsets, ..."""

    op: str
    amount: float = 0.0
    i: int = 0

    def apply(self, doc: Doc) -> None:
        j = _time_column(doc)
        if j is None or not doc.rows:
            return
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN medians
            self._edit(doc, j, _floats(doc, j))

    def _edit(self, doc: Doc, j: int, t: np.ndarray) -> None:
        n, i = len(t), self.i % len(t)
        rng = np.random.default_rng(self.i)
        step = float(np.nanmedian(np.diff(t))) if n > 2 else 0.01
        if self.op == "reverse":
            t = t[::-1]
        elif self.op == "constant":
            t = np.full(n, t[0])
        elif self.op == "scale":  # e.g. ms written as s
            t = t * self.amount
        elif self.op == "jitter":  # amount in sample intervals
            t = t + rng.uniform(-self.amount, self.amount, n) * step
        elif self.op == "gap":  # amount in s, from row i on
            t[i:] += self.amount
        elif self.op == "offset":
            t = t + self.amount
        elif self.op == "swap":
            k = (i + 1) % n
            t[i], t[k] = t[k], t[i]
        elif self.op == "repeat":
            t[i:i + 1 + int(self.amount) % 5] = t[i]
        elif self.op == "interleave":  # every other row a moment after the previous one
            t[1::2] = t[0:-1:2][:len(t[1::2])] + self.amount
        elif self.op == "round":
            t = np.round(t, int(self.amount) % 4)
        _set_floats(doc, j, t, "%.17g" if self.op in ("offset", "interleave") else "%.10g")


@dataclass(frozen=True)
class Values:
    """Edit one channel's values (or every channel's: j = -1): constant, scaled, clipped, holes."""

    op: str
    j: int
    amount: float = 0.0
    i: int = 0

    def apply(self, doc: Doc) -> None:
        if not doc.rows or not doc.names:
            return
        time = _time_column(doc)
        columns = [c for c in range(len(doc.names)) if c != time] if self.j < 0 else [
            self.j % len(doc.names)]
        for j in columns:
            v = _floats(doc, j)
            n, i = len(v), self.i % len(v)
            if self.op == "constant":
                v = np.full(n, self.amount)
            elif self.op == "scale":
                with np.errstate(all="ignore"):
                    v = v * self.amount
            elif self.op == "clip":
                v = np.minimum(v, np.nanquantile(v, 0.5) if np.isfinite(v).any() else 0.0)
            elif self.op == "holes":  # a run of missing values from row i, amount rows long
                v[i:i + int(self.amount)] = math.nan
            _set_floats(doc, j, v)


@dataclass(frozen=True)
class Lines:
    """Edit the lines around the table: a comment, the header block, units and blank rows."""

    op: str
    i: int = 0
    text: str = ""

    def apply(self, doc: Doc) -> None:
        if self.op == "comment":
            if doc.logger:
                doc.head.insert(self.i % (len(doc.head) + 1), [self.text, "x"])
            else:
                doc.comments.insert(self.i % (len(doc.comments) + 1), "# " + self.text)
        elif self.op == "drop_head" and doc.head:
            del doc.head[self.i % len(doc.head)]
        elif self.op == "format" and doc.head:
            doc.head[0] = ["Format", self.text]
        elif self.op == "units_row":
            doc.units_row = not doc.units_row
        elif self.op == "blank_rows":
            doc.blank_rows = self.i % 4
        elif self.op == "no_names":
            doc.names = list(doc.units)


@dataclass(frozen=True)
class Bytes:
    """A byte-level damage: cut at a byte, insert or overwrite bytes, another encoding."""

    op: str
    at: float  # where, as a fraction of the length
    data: bytes = b""

    def apply(self, raw: bytes) -> bytes:
        k = int(self.at * len(raw))
        if self.op == "cut":
            return raw[:k]
        if self.op == "insert":
            return raw[:k] + self.data + raw[k:]
        if self.op == "overwrite":
            return raw[:k] + self.data + raw[k + len(self.data):]
        if self.op == "encode":  # the text in another encoding
            text = raw.decode("utf-8", "replace")
            return text.encode(self.data.decode(), "replace")
        return raw


# ----------------------------------------------------------------------------- strategies


GARBAGE_CELLS = ["", " ", "nan", "NaN", "inf", "-inf", "Infinity", "1e400", "-1e400", "1e308",
                 "-1.7e308", "5e-324", "0", "-0", "ERR", "---", "#N/A", "null", "1,5", "1.5.5",
                 "0x10", "1_000", "１２", "٣", "1e", "e5", "+", "-", '"', '""', "'", "\\", "[",
                 "[km/h]", "é", "\ufeff", "\x00", "\t", "\r", "\n", "a\nb", "\x85", "\u2028"]
UNITS = sorted({u for table in UNITS.values() for u in table} | {
    "", " ", "kph", "G", "°", "°C", "#", "furlong", "knots", "[", "]", "g/s", "%%", "1/s",
    "deg/s/s", "m/s^3", "ms", "µs", "h", "km/h ", "K", "\x00"})
NAMES = sorted({*CHANNELS, *(a for names in ALIASES.values() for a in names),
                *(n for row in LOGGER_NAMES.values() for n in row[:2]), "", " ", "Time",
                "GPS Latitude", "Lap Number", "Sensor 7", "time [s]", "speed [", "x]", "[]"})


LONG_TEXT = st.one_of(  # up to past the csv module's field limit; spaces inside a cell
    st.sampled_from([300, 5000, 140_000]).map(lambda k: "x" * k),
    st.sampled_from([300, 5000, 130_000]).map(lambda k: "a" + " " * k + "b"))


def cell_texts() -> st.SearchStrategy[str]:
    """Garbage for a cell: known trouble, numbers of any size, any text, very long strings."""
    return st.one_of(
        st.sampled_from(GARBAGE_CELLS),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.integers(-10**30, 10**30).map(str),
        st.integers(300, 5000).map(lambda k: "9" * k),  # an integer no float can hold
        LONG_TEXT,
        st.text(max_size=20))


def doc_mutations(n_rows: int = 500) -> st.SearchStrategy:
    """Any one edit of a :class:`Doc`."""
    index = st.integers(0, n_rows)
    return st.one_of(
        st.builds(Rows, st.sampled_from(["delete", "duplicate", "swap", "head"]), index, index),
        st.builds(Columns, st.sampled_from(["delete", "duplicate", "swap"]), index, index),
        st.builds(Cell, index, index, cell_texts(), st.booleans()),
        st.builds(Header, st.just("name"), index, st.one_of(st.sampled_from(NAMES), st.text(
            max_size=12), LONG_TEXT)),
        st.builds(Header, st.just("unit"), index, st.one_of(st.sampled_from(UNITS), st.text(
            max_size=6))),
        st.builds(Time, st.sampled_from(["reverse", "constant", "swap", "repeat", "round"]),
                  st.integers(0, 4).map(float), index),
        st.builds(Time, st.just("scale"), st.sampled_from([1e3, 1e-3, 1e6, 60.0, -1.0, 0.0])),
        st.builds(Time, st.just("jitter"), st.sampled_from([1e-3, 0.02, 0.3, 0.6, 2.0]), index),
        st.builds(Time, st.just("gap"), st.sampled_from([0.05, 0.2, 1.5, 1e3, 1e9, 1e300]),
                  index),
        st.builds(Time, st.just("offset"), st.sampled_from([-1e5, 1e6, 1.7e9, 1e13, 1e16,
                                                            1e300])),
        st.builds(Time, st.just("interleave"), st.sampled_from([1e-9, 1e-6, 1e-4])),
        st.builds(Values, st.sampled_from(["constant"]), st.integers(-1, 40),
                  st.sampled_from([0.0, 1.0, -3.5, 1e300])),
        st.builds(Values, st.just("scale"), st.integers(-1, 40),
                  st.sampled_from([-1.0, 1e3, 1e-3, 1e300, -1e308, 1e-300, 0.0])),
        st.builds(Values, st.just("clip"), st.integers(0, 40)),
        st.builds(Values, st.just("holes"), st.integers(-1, 40), st.sampled_from(
            [1.0, 3.0, 30.0, 300.0]), index),
        st.builds(Lines, st.sampled_from(["comment", "drop_head", "format", "units_row",
                                          "blank_rows", "no_names"]), index,
                  st.one_of(st.sampled_from(["a; b; c", "x,y", "Format", "Time", "MoTeC"]),
                            st.text(max_size=15), LONG_TEXT)))


def byte_mutations() -> st.SearchStrategy[Bytes]:
    """Any one byte-level damage of a file."""
    where = st.floats(0, 1)
    junk = st.one_of(st.sampled_from([b"\xff", b"\xe9", b"\xc3", b"\x00", b"\xef\xbb\xbf",
                                      b"\r", b"\n", b"\r\n", b'"', b";", b",", b",,", b"\t",
                                      b"MDF", b"\x00" * 70000]), st.binary(max_size=8))
    return st.one_of(st.builds(Bytes, st.just("cut"), where),
                     st.builds(Bytes, st.sampled_from(["insert", "overwrite"]), where, junk),
                     st.builds(Bytes, st.just("encode"), st.just(0.0),
                               st.sampled_from([b"utf-16", b"latin-1", b"cp1252", b"utf-32"])))


def styles() -> st.SearchStrategy[Style]:
    """Separators, decimal commas, line ends, BOM, quoting, trailing separators."""
    return st.builds(Style, st.sampled_from([",", ",", ",", ";", "\t"]), st.booleans(),
                     st.sampled_from(["\n", "\r\n", "\r", "mixed"]), st.booleans(),
                     st.sampled_from([None, None, True, False]), st.booleans())


# ----------------------------------------------------------------------------- channel maps


@dataclass(frozen=True)
class Raw:
    """A TOML value written as is (a date, or something that is not TOML)."""

    text: str


def toml_key(key: str) -> str:
    return json.dumps(key, ensure_ascii=False)


def toml_value(v: Any) -> str:
    """A Python value as TOML (inline tables and arrays)."""
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return "nan" if math.isnan(v) else repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(v)


def toml_text(tables: dict[str, Any], top: dict[str, Any]) -> str:
    """Top-level keys, then one ``[name]`` section per table."""
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in top.items()]
    for name, table in tables.items():
        lines.append(f"[{name}]")
        lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def _python_values() -> st.SearchStrategy:
    """Values of the wrong type for any map field."""
    leaf = st.one_of(st.booleans(), st.integers(-10**3, 10**3),
                     st.sampled_from([10**400, -10**400, 2**63, 2**64]),
                     st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
                     st.just(Raw("1979-05-27T07:32:00Z")), st.just(Raw("07:32:00")))
    return st.recursive(leaf, lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.sampled_from(
            ["channel", "unit", "scale", "gain", "x"]), inner, max_size=3)), max_leaves=6)


def map_entries(doc: Doc) -> st.SearchStrategy[tuple[str, Any]]:
    """One ``[channels]`` entry: right for one of the document's columns, or wrong somehow."""
    columns = list(range(len(doc.names)))

    def right(j: int, flip: bool, plain: bool, restyle: bool) -> tuple[str, Any]:
        key = doc.names[j].upper().replace(" ", "_") if restyle else doc.names[j]
        channel = doc.meaning[j] or "speed"
        if plain:
            return key, channel
        entry = {"channel": channel, "scale": -1.0 if flip else 1.0}
        if doc.units[j].strip():
            entry["unit"] = doc.units[j]
        return key, entry

    wrong = st.tuples(
        st.one_of(st.sampled_from(doc.names or ["x"]), st.sampled_from(NAMES), st.text(max_size=8)),
        st.one_of(
            st.sampled_from(list(CHANNELS) + ["sped", "", "Time", "speed "]),
            st.fixed_dictionaries(
                {"channel": st.one_of(st.sampled_from(list(CHANNELS)), _python_values())},
                optional={"unit": st.one_of(st.sampled_from(UNITS), _python_values()),
                          "scale": st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                                             _python_values()),
                          "gain": st.just(2.0)}),
            _python_values()))
    return st.one_of(st.builds(right, st.sampled_from(columns), st.booleans(), st.booleans(),
                               st.booleans()), wrong) if columns else wrong


@dataclass
class MapCase:
    """A channel map as given to read_log: a TOML file (its bytes), a dict, or a path kind."""

    text: bytes | None = None
    data: dict | None = None
    kind: str = "file"  # 'file', 'dict', 'missing', 'directory', 'fifo'

    def __repr__(self) -> str:
        shown = self.text if self.text is None or len(self.text) < 300 else self.text[:300] + b"..."
        return f"MapCase({self.kind}, {shown!r}, {self.data!r})"[:600]


@st.composite
def channel_maps(draw: st.DrawFn, doc: Doc) -> MapCase | None:
    """No map, a map of the document's columns, or a damaged one."""
    kind = draw(st.sampled_from(["none"] * 4 + ["file"] * 4 + ["dict"] * 2 + ["broken"] * 3 + [
        "missing", "directory", "fifo"]))
    if kind == "none":
        return None
    if kind in ("missing", "directory", "fifo"):
        return MapCase(kind=kind)
    entries = dict(draw(st.lists(map_entries(doc), min_size=0, max_size=4)))
    top, tables = {}, {"channels": entries}
    shape = draw(st.sampled_from(["plain"] * 6 + ["top", "other", "nested", "array", "none"]))
    if shape == "top":
        top = {"title": "x"}
    elif shape == "other":
        tables["meta"] = {"a": 1}
    elif shape == "nested":
        tables["channels.speed.deep"] = {"channel": "speed"}
    elif shape == "array":
        tables, top = {}, {"channels": [1, 2]}
    elif shape == "none":
        tables = {}
    if kind == "dict":
        data = {**top, **tables} if draw(st.booleans()) else entries
        if all(isinstance(k, str) for k in data):
            return MapCase(data=_plain(data), kind="dict")
    raw = toml_text(tables, top).encode("utf-8", "surrogatepass")
    if kind == "broken":
        raw = draw(st.one_of(
            byte_mutations().map(lambda m: m.apply(raw)),
            st.sampled_from([b"[channels\n", b"[channels]\n\"a\" = \n", b"= 1\n",
                             b"x = " + b"[" * 3000 + b"]" * 3000 + b"\n",
                             b"x = " + b"{a = " * 3000 + b"1" + b"}" * 3000 + b"\n",
                             raw + raw, b"\xff\xfe[\x00c\x00", b"[channels]\n" * 2]).map(
                lambda b: b)))
    return MapCase(text=raw)


def _plain(v: Any) -> Any:
    """A value as read_log gets it from Python (Raw text as the string it stands for)."""
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


# ----------------------------------------------------------------------------- cases


@dataclass
class Case:
    """One input to read_log: the log file's bytes (or a path kind), a channel map, options."""

    label: str
    log: bytes | None
    log_name: str = "log.csv"
    log_kind: str = "file"  # 'file', 'missing', 'directory', 'long name', 'nul', 'empty path'
    channel_map: MapCase | None = None
    tyre_radius: float | None = None
    details: list[str] = field(default_factory=list)

    def __repr__(self) -> str:
        return f"Case({self.label}: {'; '.join(self.details)})"

    def write(self, folder: Path) -> tuple[str, Any, tuple[str, ...]]:
        """Write the files into ``folder``: (log path, channel_map argument, names an error
        message may name)."""
        path = folder / self.log_name
        if self.log_kind == "file":
            path.write_bytes(self.log or b"")
        elif self.log_kind == "directory":
            path.mkdir()
        log_arg = {"long name": str(folder / ("x" * 300 + ".csv")), "nul": str(folder / "a\0.csv"),
                   "empty path": ""}.get(self.log_kind, str(path))
        names = (log_arg, ".") if log_arg == "" else (log_arg,)
        m = self.channel_map
        if m is None:
            return log_arg, None, names
        if m.kind == "dict":
            return log_arg, m.data, names + ("channel map",)
        map_path = folder / "map.toml"
        if m.kind == "file":
            map_path.write_bytes(m.text or b"")
        elif m.kind == "directory":
            map_path.mkdir()
        elif m.kind == "fifo":
            os.mkfifo(map_path)
        return log_arg, str(map_path), names + (str(map_path),)


@st.composite
def base_docs(draw: st.DrawFn) -> tuple[str, Doc]:
    """(label, document) of a valid CSV log of any format, length, rate and channel set."""
    fmt, duration, rate, full = (draw(st.sampled_from(FORMATS)), draw(st.sampled_from(DURATIONS)),
                                 draw(st.sampled_from(RATES)), draw(st.booleans()))
    label = f"{fmt} {duration:g} s at {rate:g} Hz{' full' if full else ''}"
    return label, base_doc(fmt, duration, rate, full)


@st.composite
def csv_cases(draw: st.DrawFn, map_share: float = 0.4) -> Case:
    """A valid CSV log of any format, mutated, with or without a channel map."""
    label, doc = draw(base_docs())
    edits = draw(st.lists(doc_mutations(len(doc.rows)), max_size=4))
    for edit in edits:
        edit.apply(doc)
    style = draw(st.one_of(st.just(Style()), styles()))
    raw = render(doc, style)
    damage = draw(st.one_of(st.just([]), st.just([]), st.lists(byte_mutations(), max_size=2)))
    for d in damage:
        raw = d.apply(raw)
    cmap = draw(channel_maps(doc)) if draw(st.floats(0, 1)) < map_share else None
    radius = draw(st.sampled_from([None, RADIUS]))
    name = draw(st.sampled_from(["log.csv"] * 8 + ["my log (1).csv", "lög.txt", "log.mf4",
                                                   "LOG", ".csv"]))
    details = [repr(e) for e in edits] + ([repr(style)] if style != Style() else [])
    details += [repr(d) for d in damage] + ([f"map {cmap}"] if cmap else [])
    return Case(label, raw, name, channel_map=cmap, tyre_radius=radius, details=details)


@st.composite
def map_cases(draw: st.DrawFn) -> Case:
    """A valid log with a channel map that is right, wrong or broken."""
    label, doc = draw(base_docs())
    cmap = draw(channel_maps(doc).filter(lambda m: m is not None))
    return Case(label, render(doc), channel_map=cmap,
                tyre_radius=draw(st.sampled_from([None, RADIUS])), details=[f"map {cmap}"])


@st.composite
def path_cases(draw: st.DrawFn) -> Case:
    """Paths that are no log file: missing, a directory, too long a name, a NUL, empty."""
    kind = draw(st.sampled_from(["missing", "directory", "long name", "nul", "empty path"]))
    case = Case(f"path: {kind}", None, log_kind=kind)
    if draw(st.booleans()):
        case.channel_map = draw(channel_maps(base_doc("mintime", 2.5, 20.0, False)))
        case.details.append(f"map {case.channel_map}")
    return case


def mdf_signal_edits() -> st.SearchStrategy[tuple[str, str]]:
    return st.tuples(
        st.sampled_from(["ok"] * 40 + ["reversed", "empty", "single", "nan", "inf", "offset",
                                       "slow", "duplicate", "ms"]),
        st.sampled_from(["ok"] * 40 + ["constant", "nan", "inf", "int", "huge", "bool",
                                       "text"]))


def _mdf_signal(channel: str, t: np.ndarray, v: np.ndarray, name: str, unit: str,
                edit: tuple[str, str]) -> Any:
    """One asammdf Signal of a channel, its time stamps and samples edited."""
    times, samples = edit
    t, v = t.copy(), v.copy()
    if times == "reversed":
        t = t[::-1].copy()
    elif times == "empty":
        t, v = t[:0], v[:0]
    elif times == "single":
        t, v = t[:1], v[:1]
    elif times == "nan":
        t[len(t) // 2] = math.nan
    elif times == "inf":
        t[-1] = math.inf
    elif times == "offset":
        t = t + 1e12
    elif times == "slow":
        t, v = t[::20], v[::20]
    elif times == "duplicate":
        t[1:4] = t[1]
    elif times == "ms":
        t = t * 1000
    if samples == "constant":
        v[:] = 1.0
    elif samples == "nan":
        v[::3] = math.nan
    elif samples == "inf":
        v[len(v) // 2:] = math.inf
    elif samples == "int":
        v = np.round(v).astype(np.int32)
    elif samples == "huge":
        v = v * 1e300
    elif samples == "bool":
        v = v > np.median(v) if len(v) else v.astype(bool)
    elif samples == "text":
        return asammdf.Signal(np.array([b"abc"] * len(v)), t, name=name, unit=unit,
                              encoding="utf-8")
    return asammdf.Signal(v, t, name=name, unit=unit)


@st.composite
def mdf_cases(draw: st.DrawFn) -> Case:
    """An MDF 4 file of a run, its channels' names, units, time stamps and samples edited, maybe
    damaged byte-wise."""
    t, ch = base_channels(draw(st.sampled_from(DURATIONS)), draw(st.sampled_from(RATES)),
                          draw(st.booleans()))
    lateral = draw(st.sampled_from(REQUIRED_ONE_OF))
    used = [c for c in ch if c in ("speed", "steering_wheel_angle", lateral) or draw(
        st.booleans())]
    signals, details = [], []
    for c in used:
        motec, _, unit = LOGGER_NAMES[c]
        unit = "rpm" if c.startswith("wheel_speed_") else unit
        factor = _si_factor(c, unit, None, c)
        name, written_unit = motec, unit  # one in ten renamed, one in ten another unit
        if draw(st.integers(0, 9)) == 0:
            name = draw(st.sampled_from([n for n in NAMES if n.strip()]))  # asammdf: no ''
        if draw(st.integers(0, 9)) == 0:
            written_unit = draw(st.sampled_from(UNITS))
        edit = draw(mdf_signal_edits())
        signals.append(_mdf_signal(c, t, ch[c] / factor, name, written_unit, edit))
        if edit != ("ok", "ok") or name != motec or written_unit != unit:
            details.append(f"{c}: {name!r} [{written_unit!r}] {edit}")
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "run.mf4"
        mdf = asammdf.MDF(version="4.10")
        try:
            for s in signals:
                mdf.append([s])
            mdf.save(path, overwrite=True)
        finally:
            mdf.close()
        raw = path.read_bytes()
    damage = draw(st.one_of(st.just([]), st.just([]), st.lists(st.one_of(
        st.builds(Bytes, st.just("cut"), st.floats(0, 1)),
        st.builds(Bytes, st.just("overwrite"), st.floats(0, 1), st.binary(min_size=1,
                                                                          max_size=8))),
        max_size=3)))
    for d in damage:
        raw = d.apply(raw)
    details += [repr(d) for d in damage]
    return Case("mdf", raw, "run.mf4", channel_map=None, details=details)


def cases() -> st.SearchStrategy[Case]:
    """Every kind of case, in the proportions the bench uses."""
    kinds = [csv_cases(), csv_cases(), csv_cases(), map_cases(), path_cases()]
    return st.one_of(*kinds, *([mdf_cases()] if asammdf is not None else []))


def run_case(case: Case, limit: float = TIME_LIMIT) -> str:
    """Write a case into a temporary folder and check read_log's outcome on it."""
    with tempfile.TemporaryDirectory() as folder:
        log_arg, map_arg, names = case.write(Path(folder))
        return check_outcome(lambda: read_log(log_arg, channel_map=map_arg,
                                              tyre_radius=case.tyre_radius), names, limit=limit)


# ----------------------------------------------------------------------------- harmless changes


EXTRA_NAMES = ["Water Temp", "Lap Number", "GPS Latitude", "Sensor 7", "Oil Pressure"]


def _free_text(quoted: bool, max_size: int = 40) -> st.SearchStrategy[str]:
    """Any text a cell can hold without changing the table: no NUL (a binary file); unquoted,
    no separator, quote or line end either."""
    banned = "\x00" + ("" if quoted else ",;\t\"\r\n")
    return st.text(st.characters(blacklist_characters=banned, blacklist_categories=("Cs",)),
                   max_size=max_size)


@st.composite
def harmless_variants(draw: st.DrawFn) -> tuple[str, Doc, Doc, Style, list[str]]:
    """(label, base, variant, style, what changed): a valid log and the same log with changes
    that must not change what is read -- comments or metadata of any text, another separator,
    line end, quoting, BOM or trailing separator, the columns in another order, unknown extra
    columns of any text, blank lines between the rows."""
    label, doc = draw(base_docs())
    style = draw(styles())
    if style.delimiter == ",":  # decimal commas only where the cells are not comma-separated
        style = replace(style, decimal_comma=False)
    quoted = doc.logger if style.quote is None else style.quote
    variant, changes = doc.copy(), [repr(style)]
    for _ in range(draw(st.integers(0, 3))):
        text = draw(_free_text(quoted and doc.logger))
        if doc.logger:  # a metadata value (not the Format row's)
            k = draw(st.integers(1, len(doc.head) - 1))
            if len(variant.head[k]) >= 2:
                variant.head[k][1] = text
                changes.append(f"metadata row {k} = {text!r}")
        else:
            k = draw(st.integers(0, len(variant.comments)))
            variant.comments.insert(k, "#" + text.replace("\r", "").replace("\n", ""))
            changes.append(f"comment {text!r} at {k}")
    order = draw(st.permutations(range(len(doc.names))))
    for part in [variant.names, variant.units, variant.meaning] + variant.rows:
        part[:] = [part[j] for j in order]
    changes.append(f"columns {order}")
    for _ in range(draw(st.integers(0, 2))):
        name = draw(st.sampled_from(EXTRA_NAMES))
        cells = draw(st.lists(_free_text(quoted, 200), min_size=1, max_size=5))
        at = draw(st.integers(0, len(variant.names)))
        for part, value in ((variant.names, name), (variant.units, ""), (variant.meaning, None)):
            part.insert(at, value)
        for i, row in enumerate(variant.rows):
            row.insert(at, cells[i % len(cells)])
        changes.append(f"column {name!r} of {cells!r} at {at}")
    return label, doc, variant, style, changes


def _read_quietly(path: Path, **kw: Any) -> list[Log]:
    with warnings.catch_warnings(), time_limit(TIME_LIMIT):
        warnings.simplefilter("ignore", LogWarning)
        return read_log(path, **kw)


def assert_same_logs(got: list[Log], want: list[Log], flipped: str | None = None) -> None:
    """Same pieces, times, channels and values (``flipped``: that channel negated), exactly."""
    assert [g.name for g in got] == [w.name for w in want]
    for g, w in zip(got, want):
        assert g.source_format == w.source_format
        np.testing.assert_array_equal(g.t, w.t)
        assert g.channels.keys() == w.channels.keys()
        for c, v in w.channels.items():
            np.testing.assert_array_equal(g.channels[c], -v if c == flipped else v, err_msg=c)


# ----------------------------------------------------------------------------- properties


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("full", [False, True])
def test_the_unmutated_bases_read_back(fmt, full):
    """Every base log the strategies start from is itself valid: a result, within the invariant,
    with the channels written (so the mutations start from a log that reads)."""
    for duration in DURATIONS:
        for rate in RATES:
            case = Case("base", render(base_doc(fmt, duration, rate, full)))
            with tempfile.TemporaryDirectory() as folder:
                log_arg, _, names = case.write(Path(folder))
                assert check_outcome(lambda: read_log(log_arg), names) == "result"
                [log] = read_log(log_arg)
            _, ch = base_channels(duration, rate, full)
            expected = set(ch) - ({f"wheel_speed_{w}" for w in WHEELS} if fmt in (
                "motec", "aim") else set())  # rpm without a tyre radius: still rad/s
            assert expected <= set(log.channels)


@given(case=csv_cases())
@profile_settings("csv")
def test_mutated_csv_logs_give_a_result_or_an_input_error(case):
    """Any mutation of a mintime, name [unit], MoTeC or AiM CSV log (with or without a channel
    map): a valid result or an InputError naming the file; never another exception or a hang."""
    event(run_case(case))


@given(case=map_cases())
@profile_settings("map")
def test_mutated_channel_maps_give_a_result_or_an_input_error(case):
    """A valid log with a right, wrong-typed, unknown-target, nested or broken channel map (a
    file, a dict, a missing path, a directory, a FIFO): the same invariant."""
    event(run_case(case))


@given(case=path_cases())
@profile_settings("path")
def test_paths_that_are_no_log_give_an_input_error(case):
    """A missing file, a directory, a name too long for the file system, a NUL in the name, an
    empty path: an InputError naming the path."""
    assert run_case(case) == "input error"


@pytest.mark.skipif(asammdf is None, reason="asammdf (the mdf extra) is not installed")
@given(case=mdf_cases())
@profile_settings("mdf")
def test_mutated_mdf_logs_give_a_result_or_an_input_error(case):
    """MDF 4 files with renamed channels, wrong units, reversed/empty/NaN/inf/ms time stamps,
    constant/NaN/inf/integer/boolean/text samples, cut or overwritten bytes: the same invariant."""
    event(run_case(case))


@given(variant=harmless_variants())
@profile_settings("map")
def test_harmless_changes_do_not_change_what_is_read(variant):
    """Comments and metadata of any text, ',' ';' or tab between cells (decimal commas with ';'),
    any line end, quotes, a BOM, a trailing separator, the columns in any order, extra unknown
    columns of any text: the same pieces, times and values as the plain file, exactly (the same
    digits are parsed)."""
    label, doc, changed, style, changes = variant
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "a").mkdir()
        (Path(folder) / "b").mkdir()
        plain, other = Path(folder) / "a" / "log.csv", Path(folder) / "b" / "log.csv"
        plain.write_bytes(render(doc))
        other.write_bytes(render(changed, style))
        assert_same_logs(_read_quietly(other), _read_quietly(plain))


@given(data=st.data())
@profile_settings("map")
def test_a_right_channel_map_reads_the_same_and_its_scale_flips_signs(data):
    """Mapping columns to the channels they already are, with the units of the file, changes
    nothing; scale = -1.0 on one of them negates exactly that channel."""
    label, doc = data.draw(base_docs())
    picked = data.draw(st.lists(st.sampled_from(range(len(doc.names))), min_size=1, max_size=4,
                                unique=True))
    flip = data.draw(st.sampled_from([None] + [j for j in picked if doc.meaning[j] != "time"]))
    cmap = {doc.names[j]: {"channel": doc.meaning[j], "scale": -1.0 if j == flip else 1.0,
                           **({"unit": doc.units[j]} if doc.units[j].strip() else {})}
            for j in picked}
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "log.csv"
        path.write_bytes(render(doc))
        (Path(folder) / "map.toml").write_text(toml_text({"channels": cmap}, {}), "utf-8")
        want = _read_quietly(path)
        flipped = None if flip is None else doc.meaning[flip]
        for given_map in (cmap, Path(folder) / "map.toml"):
            assert_same_logs(_read_quietly(path, channel_map=given_map), want, flipped)


@pytest.mark.fuzz
def test_fuzz_profile_of_the_csv_property(request):
    """The CSV property with the fuzz profile's examples (``pytest -m fuzz``; skipped otherwise)."""
    skip_unless_fuzz(request)

    @given(case=csv_cases())
    @profile_settings("csv", "fuzz")
    def prop(case):
        event(run_case(case))
    prop()


# ----------------------------------------------------------------------------- regressions
# One test per bug the properties and the bench found, with the input that triggered it (the
# shrunk example, written out), and what happened before the fix.


def write_plain(path: Path, comments: tuple[str, ...] = (), delimiter: str = ",",
                decimal_comma: bool = False, header: list[str] | None = None) -> Doc:
    """The 20 Hz, 2.5 s mintime base log with other comments, separator or header cells."""
    doc = base_doc("mintime", 2.5, 20.0, False)
    doc.comments = [f"#{c}" for c in comments]
    if header is not None:
        doc.names, doc.units = header, [""] * len(header)
    path.write_bytes(render(doc, Style(delimiter=delimiter, decimal_comma=decimal_comma)))
    return doc


def test_a_fifo_as_channel_map_or_log_is_refused_not_waited_on(tmp_path):
    """A named pipe given as the channel map: read_channel_map waited forever on it (hang);
    as the log: 'the file is empty' (its size is 0).  Now both: not a regular file."""
    write_plain(tmp_path / "log.csv")
    os.mkfifo(tmp_path / "map.toml")
    os.mkfifo(tmp_path / "pipe.csv")
    with time_limit(10), pytest.raises(InputError, match=r"channel map .*map\.toml: not a regular "
                                                         r"file \(a pipe, socket or device\)"):
        read_log(tmp_path / "log.csv", channel_map=tmp_path / "map.toml")
    with time_limit(10), pytest.raises(InputError, match=r"pipe\.csv: not a regular file"):
        read_log(tmp_path / "pipe.csv")


@pytest.mark.parametrize("name, match", [
    ("x" * 300 + ".csv", r"x{200}.*\.csv: cannot be opened \(File name too long\); check the path"),
    ("a\0.csv", r"a\x00\.csv: not a valid path \(it contains a NUL character\)")])
def test_paths_the_system_refuses(tmp_path, name, match):
    """A file name longer than the file system allows: OSError from Path.exists (traceback).  A
    NUL character: 'no such file', now said as it is."""
    with pytest.raises(InputError, match=match):
        read_log(str(tmp_path / name))
    with pytest.raises(InputError, match=r"channel map .*" + match.split(":")[0]):
        read_channel_map(str(tmp_path / name))


def test_interleaved_time_stamps_are_refused_not_resampled_into_gigabytes(tmp_path):
    """Every other row a nanosecond after the one before (the AiM base log, twice
    Time('interleave', 1e-9)): the median interval was 1 ns, so the uniform grid of 4 s had
    3.9e9 samples (MemoryError: 29.1 GiB).  Now an InputError saying why."""
    doc = base_doc("aim", 4.0, 20.0, False)
    Time("interleave", 1e-9).apply(doc)
    (tmp_path / "i.csv").write_bytes(render(doc))
    with pytest.raises(InputError, match=r"i\.csv: i: the sample intervals range from 1e-09 to "
                                         r"0\.1 s around a median of 1e-09 s: a uniform grid at "
                                         r"the median would have 3\.9e\+09 samples for the 80 "
                                         r"measured.*no sampling clock"):
        read_log(tmp_path / "i.csv")


def test_deeply_nested_toml_is_a_toml_error(tmp_path):
    """x = [[[...]]] 3000 deep: tomllib's RecursionError escaped read_channel_map."""
    (tmp_path / "map.toml").write_text("x = " + "[" * 3000 + "]" * 3000 + "\n", "utf-8")
    with pytest.raises(InputError, match=r"channel map .*map\.toml: not valid TOML: arrays or "
                                         r"tables nested too deeply"):
        read_channel_map(tmp_path / "map.toml")


@pytest.mark.parametrize("entry, match", [
    ('{ channel = ["speed"] }', r"'G': unknown channel \['speed'\]; mintime channels"),
    ('{ channel = { x = 1 } }', r"'G': unknown channel \{'x': 1\}; mintime channels"),
    ('{ unit = "g" }', r"'G': no channel; mintime channels"),
    ('{ channel = "ay", scale = 123456789012345678901234567890' + "0" * 400 + " }",
     r"'G': scale = 1234567890.*\.\.\. must be a finite, nonzero number of magnitude 1e-09 to "
     r"1e\+09"),
    ('{ channel = "ay", scale = 1e300 }', r"'G': scale = 1e\+300 must be a finite, nonzero"),
])
def test_channel_map_values_of_the_wrong_type(tmp_path, entry, match):
    """A channel that is a list or a table: TypeError (unhashable) from 'channel not in CHANNELS';
    a scale of 400 digits (TOML integers are unbounded): OverflowError from math.isfinite; a
    scale of 1e300 was accepted and overflowed the values to inf."""
    (tmp_path / "map.toml").write_text(f'[channels]\n"G" = {entry}\n', "utf-8")
    with pytest.raises(InputError, match=r"channel map .*map\.toml: \[channels\] " + match):
        read_channel_map(tmp_path / "map.toml")


def test_a_dict_channel_map_with_keys_that_are_not_text():
    """{'G': {1: 'x', 'channel': 'ay'}}: sorted() of mixed int and str keys raised TypeError."""
    with pytest.raises(InputError, match=r"channel map: \[channels\] 'G': unknown key\(s\) 1; "
                                         r"allowed: channel, unit, scale"):
        read_log("any.csv", channel_map={"G": {1: "x", "channel": "ay"}})


def test_a_value_that_overflows_in_si_is_missing_not_inf(tmp_path):
    """1e308 g is inf m/s^2: numpy's overflow warning, then an error 'reaches inf', and for x
    (no magnitude check; or a map's scale) inf in the result.  Now the value is missing,
    interpolated, and said so."""
    doc = base_doc("units", 2.5, 20.0, False)
    assert (doc.names[2], doc.units[2]) == ("ay", "g")
    doc.rows[10][2] = "1e308"
    (tmp_path / "o.csv").write_bytes(render(doc))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        [log] = read_log(tmp_path / "o.csv")
    messages = [str(w.message) for w in caught]
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], messages
    assert any("column 'ay' (ay): 1 value(s) too large for a number in SI (e.g. 1e+308 at "
               "line 12): read as missing" in m for m in messages), messages
    assert np.all(np.isfinite(log.channels["ay"]))


def test_an_empty_mdf_channel_is_missing_not_a_crash(tmp_path):
    """An MDF channel with no samples: np.interp raised 'array of sample points is empty'."""
    mdf_module = pytest.importorskip("asammdf")
    t = np.arange(200) / 100.0
    mdf = mdf_module.MDF(version="4.10")
    mdf.append([mdf_module.Signal(36 + t, t, name="Ground Speed", unit="km/h"),
                mdf_module.Signal(np.sin(t), t, name="G Force Lat", unit="g")])
    mdf.append([mdf_module.Signal(np.array([]), np.array([]), name="Steered Angle", unit="deg")])
    mdf.save(tmp_path / "e.mf4", overwrite=True)
    mdf.close()
    with pytest.raises(InputError, match=r"e\.mf4: required channel steering_wheel_angle \(column "
                                         r"'Steered Angle'\) is unusable: only 0 % of its samples"):
        read_log(tmp_path / "e.mf4")


def test_a_damaged_mdf_file_logs_nothing_besides_the_error(tmp_path, capfd, caplog):
    """One block id damaged (b'##CN' -> b'\\xa5#CN'): asammdf printed 'asammdf - ERROR -
    Expected "##CN" block ...' and 'NoneType: None' on stderr before the InputError."""
    mdf_module = pytest.importorskip("asammdf")
    t = np.arange(200) / 100.0
    mdf = mdf_module.MDF(version="4.10")
    mdf.append([mdf_module.Signal(36 + t, t, name="Ground Speed", unit="km/h")])
    mdf.save(tmp_path / "ok.mf4", overwrite=True)
    mdf.close()
    raw = (tmp_path / "ok.mf4").read_bytes()
    k = raw.index(b"##CN")
    (tmp_path / "d.mf4").write_bytes(raw[:k] + b"\xa5#CN" + raw[k + 4:])
    with pytest.raises(InputError, match=r"d\.mf4: not a readable MDF file \(MdfException: "
                                         r"Expected \"##CN\" block"):
        read_log(tmp_path / "d.mf4")
    assert capfd.readouterr().err == ""
    assert not [r for r in caplog.records if r.name.startswith("asammdf")]


@pytest.mark.parametrize("comment", [" run 3; dry; 20 C", " a\tb\tc", " a\x85b", " a\u2028b",
                                     " a\x0cb"])
def test_comments_say_nothing_about_the_table(tmp_path, comment):
    """A comment with ';' or tabs: the separator was chosen from the first line, the comment, so
    the header became one cell ('no channel for time, speed, ...').  U+0085, U+2028, a form
    feed: str.splitlines split the comment there and its tail became the header."""
    write_plain(tmp_path / "c.csv", comments=(comment,))
    [log] = read_log(tmp_path / "c.csv")
    assert {"speed", "ay", "yaw_rate", "steering_wheel_angle"} <= set(log.channels)


@pytest.mark.parametrize("delimiter", [";", "\t"])
def test_decimal_commas_with_semicolons_or_tabs_after_a_comment(tmp_path, delimiter):
    """Tab-separated with decimal commas (a German Excel export) was read as non-numeric; ';'
    worked only without a comment line before the header."""
    write_plain(tmp_path / "eu.csv", comments=(" exported",), delimiter=delimiter,
                decimal_comma=True)
    write_plain(tmp_path / "plain.csv")
    [got], [want] = read_log(tmp_path / "eu.csv"), read_log(tmp_path / "plain.csv")
    for c, v in want.channels.items():
        np.testing.assert_array_equal(got.channels[c], v, err_msg=c)


def test_a_cell_past_the_csv_field_limit_in_the_first_line(tmp_path):
    """A first line of 140 000 characters (a comment or a header cell): csv.Error escaped the
    format detection.  A comment is no CSV: it now reads; a header cell that long is an error."""
    write_plain(tmp_path / "c.csv", comments=("x" * 140_000,))
    assert read_log(tmp_path / "c.csv")
    write_plain(tmp_path / "l.csv", header=["x" * 140_000, "speed", "ay", "steering_wheel_angle"])
    with pytest.raises(InputError, match=r"l\.csv: line 1: a cell longer than 131072 characters, "
                                         r"which no log has"):
        read_log(tmp_path / "l.csv")
    (tmp_path / "b.csv").write_bytes(b"\n \n" + (tmp_path / "l.csv").read_bytes())
    with pytest.raises(InputError, match=r"b\.csv: line 3: a cell longer than 131072"):
        read_log(tmp_path / "b.csv")  # the line it is, after blank ones


def test_long_column_names_give_a_short_message(tmp_path):
    """Column names of 5000 characters: the 'no channel for speed' message listed them whole
    (about 20 000 characters); names are now cut to 40."""
    header = ["time", "y" * 5000, "ay", "yaw_rate", "steering_wheel_angle"]
    write_plain(tmp_path / "n.csv", header=header)
    with pytest.raises(InputError, match=r"n\.csv: no channel for speed; the file has 'time', "
                                         r"'y{39}\.\.\., 'ay'") as caught:
        read_log(tmp_path / "n.csv")
    assert len(str(caught.value)) < 1000


def test_spaces_inside_a_header_cell_are_read_in_linear_time(tmp_path):
    """A header cell 'a' + 130 000 spaces + 'b': the 'name [unit]' regular expression backtracked
    quadratically (16 s a cell; four cells: a minute).  Now a second at most."""
    header = ["time", "speed", "ay", "steering_wheel_angle"] + ["a" + " " * 130_000 + "b"] * 4
    doc = write_plain(tmp_path / "s.csv", header=header[:4])
    doc.names, doc.units = header, [""] * len(header)
    doc.rows = [r[:4] + ["1"] * 4 for r in doc.rows]
    (tmp_path / "s.csv").write_bytes(render(doc))
    with time_limit(10), warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        assert read_log(tmp_path / "s.csv")[0].column_names["speed"] == "speed"


def test_times_too_large_for_their_resolution(tmp_path):
    """Times offset by 1e14 s (a date stamp in ms read as s, say): doubles hold them to 0.016 s,
    so 20 Hz samples collapsed into repeats and a grid of rounding.  Now an InputError."""
    doc = base_doc("mintime", 2.5, 20.0, False)
    Time("offset", 1e14).apply(doc)
    (tmp_path / "big.csv").write_bytes(render(doc))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", LogWarning)
        with pytest.raises(InputError, match=r"big\.csv: times as large as 1e\+14 s are held to "
                                             r"only 0\.0156 s \(double precision\).*the time "
                                             r"column is not seconds of the run"):
            read_log(tmp_path / "big.csv")


@pytest.mark.parametrize("channel, value, match", [
    ("brake_pedal_force", 3e300, r"brake_pedal_force \(column 'brake_pedal_force'\) reaches "
                                 r"3\.3e\+300 N read with no unit \(SI\): more than 2\.5 times the "
                                 r"2 kN .*likely the unit is another unit"),
    ("x", 2e9, r"x \(column 'x'\) reaches 2\.2e\+09 m read with no unit \(SI\): more than 100000 "
               r"km from the origin")])
def test_non_physical_pedal_forces_and_positions(tmp_path, channel, value, match):
    """A pedal force of 3e300 N or a position 2e9 m from the origin was accepted as measured
    (forces and x, y had no magnitude check)."""
    t, ch = base_channels(2.5, 20.0, False)
    ch[channel] = value * (1 + 0.1 * np.sin(t))
    write_log(tmp_path / "p.csv", t, ch)
    with pytest.raises(InputError, match=r"p\.csv: " + match):
        read_log(tmp_path / "p.csv")


@pytest.mark.parametrize("kw, match", [
    ({"tyre_radius": 10**400}, r"tyre_radius = 1000.*\.\.\. m: give the loaded tyre radius"),
    ({"max_gap": "0.1"}, None), ({"max_gap": "soon"}, r"max_gap = 'soon' s must be a number"),
    ({"min_duration": None}, r"min_duration = None s must be a number >= 0")])
def test_options_that_are_no_numbers(tmp_path, kw, match):
    """tyre_radius = 10**400: OverflowError from math.isfinite; a string or None: TypeError.  A
    number given as text is used as the number."""
    write_plain(tmp_path / "o.csv")
    if match is None:
        assert read_log(tmp_path / "o.csv", **kw)
    else:
        with pytest.raises(InputError, match=match):
            read_log(tmp_path / "o.csv", **kw)


def test_a_channel_map_saved_with_a_bom_is_toml(tmp_path):
    """Windows editors write a BOM: it was 'Invalid statement (at line 1, column 1)'."""
    (tmp_path / "map.toml").write_bytes(b'\xef\xbb\xbf[channels]\n"Steer" = '
                                        b'"steering_wheel_angle"\n')
    assert read_channel_map(tmp_path / "map.toml")["Steer"]["channel"] == "steering_wheel_angle"


def test_warnings_point_at_the_caller_of_read_log(tmp_path):
    """LogWarnings had stacklevel=4 at any depth: they pointed at lines inside logs.py, and the
    command line printed those lines' source ('return _logs(series, p, ...)') after each one."""
    doc = base_doc("mintime", 2.5, 20.0, False)
    doc.rows[5][1] = "ERR"
    (tmp_path / "w.csv").write_bytes(render(doc))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        read_log(tmp_path / "w.csv")
    assert len(caught) == 2  # the non-numeric cell, the gap it leaves
    assert {w.filename for w in caught} == {__file__}, [w.filename for w in caught]


@pytest.mark.parametrize("content, line", [(b'"', 1), (b"# c\n,,,\n", 2), (b'\n  \n"\n\n', 3)])
def test_a_header_line_of_empty_cells_is_no_header(tmp_path, content, line):
    """A MoTeC export cut after its first byte, '"' (the fuzz profile's find): csv reads the lone
    quote as one empty cell, so no row was left for the header (IndexError).  ',,,' likewise."""
    (tmp_path / "q.csv").write_bytes(content)
    with pytest.raises(InputError, match=rf"q\.csv: line {line}: no header row of channel names: "
                                         r"from there on only empty cells"):
        read_log(tmp_path / "q.csv")
