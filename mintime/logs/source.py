"""The file itself: it exists, is a readable file of a sane size, its text decodes, and which
format it is (mintime CSV, MoTeC or AiM export, MDF4)."""

from __future__ import annotations

import csv
import os
import stat
from pathlib import Path

from ocp.errors import InputError
from mintime.logs.channels import _shown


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
