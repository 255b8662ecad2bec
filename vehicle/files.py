"""Reading the vehicle's input files (vehicle TOML, ``.tir``): every failure an InputError.

:func:`read_text` returns the text of a small UTF-8 file, and turns everything else into one
:class:`ocp.errors.InputError` naming the file and what to do: a missing path, a directory, a
pipe or device (reading a pipe would wait forever), a path the system refuses (a name too long,
a NUL character, no permission), a file larger than the limit, a binary file (a NUL byte) and a
file that is not UTF-8.  :func:`parse_toml` adds TOML syntax errors and files nested so deeply
that the parser runs out of recursion (``RecursionError``).
"""

from __future__ import annotations

import os
import stat
import tomllib
from pathlib import Path

from ocp.errors import InputError

MAX_BYTES = 1_000_000   # a vehicle file is ~10 kB, a .tir ~20 kB: 1 MB is no such file


def _stat(path: Path, where: str, what: str) -> os.stat_result:
    """Status of ``path``, which must be a regular file; InputError otherwise."""
    try:
        info = path.stat()
    except FileNotFoundError:
        raise InputError(f"{where} does not exist; give the path of {what}") from None
    except ValueError:
        raise InputError(f"{where} is not a valid path (it contains a NUL character); give the "
                         f"path of {what}") from None
    except OSError as exc:
        raise InputError(f"{where} cannot be opened ({exc.strerror or exc}); check the path "
                         f"and its permissions") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{where} is a directory; give the path of {what}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{where} is not a regular file (a pipe, socket or device); give the "
                         f"path of {what}")
    return info


def read_text(path: Path, where: str, what: str, max_bytes: int = MAX_BYTES) -> str:
    """The text of a UTF-8 input file (a BOM is dropped).

    Parameters
    ----------
    path : Path
        The file.
    where : str
        How messages name it, e.g. ``"vehicle file 'car.toml'"``.
    what : str
        What the file should be, for the hint (``"a vehicle TOML file"``).
    max_bytes : int
        Larger files are refused before they are read.

    Raises
    ------
    InputError
        For every way the file cannot be read as text (see the module docstring).
    """
    size = _stat(path, where, what).st_size
    if size > max_bytes:
        raise InputError(f"{where} has {size} bytes, more than the {max_bytes} bytes {what} can "
                         f"have; give the right file")
    try:
        with open(path, "rb") as f:
            raw = f.read(max_bytes + 1)
    except (OSError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise InputError(f"{where} cannot be read ({why}); check its permissions") from None
    if b"\0" in raw:
        raise InputError(f"{where} is a binary file (it holds NUL bytes), not {what}")
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise InputError(f"{where} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset "
                         f"{exc.start}); save it as UTF-8") from None


def parse_toml(text: str, where: str) -> dict:
    """``tomllib.loads(text)`` with syntax errors and runaway nesting as InputErrors."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{where} is not valid TOML: {exc}") from None
    except RecursionError:
        raise InputError(f"{where} is nested too deeply to be read (arrays or tables inside "
                         f"each other hundreds of levels deep); a vehicle file has tables one or "
                         f"two levels deep") from None
