"""The CSV layouts: the mintime format (``name [unit]`` headers) and the MoTeC i2 and AiM Race
Studio exports (metadata rows, then names and units), parsed into SI series."""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from ocp.errors import InputError
from mintime.logs.channel_map import _check_required, _pick_columns
from mintime.logs.channels import _cut, _shown, _si_factor
from mintime.logs.series import _Report, _Series
from mintime.logs.source import _comment, _csv_error, _delimiter, _detect, _lines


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
