"""Write a fitted value into the user's vehicle file: ``vehicle_fitted.toml``.

``mintime correlate --add EFFECT`` frees one candidate effect's magnitude, fits it to the logs
and writes the user's vehicle file again with that value set, everything else as the user wrote
it (comments, order, layout), and a comment above each changed key saying what was fitted, its
95 % confidence interval, from which logs and when.  Running ``correlate`` on the written file
then shows the smaller error and the next candidate.

The file is edited as text, not re-serialised: TOML keeps a user's comments only that way.  A
key is found as ``name = ...`` on its own line inside its ``[section]`` table; a key the file
lacks is added at the end of its table (the table is added at the end of the file if it is
missing too).  A file path given relative to the vehicle file (the tyre file) is written as an
absolute path, since the fitted file lives in the results directory.  The result is read back and checked against the intended values before it is
written, so a file this editor cannot handle (a key inside an inline table, a multi-line value)
is an error, never a silently wrong car.
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path
from typing import Any

from ocp.errors import InputError
from vehicle.parameters import VehicleSpec

DEFAULT_CAR = Path(__file__).resolve().parents[2] / "vehicle" / "data" / "default_car.toml"


ADDED = re.compile(r"#\s*fitted by mintime correlate --add (\w+)")


def added_before(spec: VehicleSpec) -> list[str]:
    """The effects earlier rounds of ``--add`` fitted into ``spec``'s file (the comments this
    module writes), each once, in the file's order; [] for the default car or a file never
    fitted."""
    if spec.path is None:
        return []
    try:
        text = Path(spec.path).read_text(encoding="utf-8")
    except OSError:
        return []
    return list(dict.fromkeys(ADDED.findall(text)))


def _toml_value(value: Any) -> str:
    """A value written as TOML: booleans lower case, floats with full precision."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def _tables(lines: list[str]) -> list[tuple[str, int, int]]:
    """``(table name, first line, end line)`` of each ``[table]`` (top level: name '')."""
    heads = [(0, "")]
    for i, line in enumerate(lines):
        m = re.match(r"\s*\[([^\[\]]+)\]\s*(#.*)?$", line)
        if m:
            heads.append((i, m.group(1).strip()))
    out = []
    for k, (i, name) in enumerate(heads):
        end = heads[k + 1][0] if k + 1 < len(heads) else len(lines)
        out.append((name, i, end))
    return out


def set_values(text: str, values: dict[tuple[str, str], Any], comment: str,
               comments: dict[tuple[str, str], str] | None = None) -> str:
    """``text`` (a TOML file) with each ``(table, key)`` of ``values`` set, a ``# comment``
    line above each changed or added key (``comments[(table, key)]`` where given)."""
    lines = text.splitlines()
    for (table, key), value in values.items():
        comment_k = (comments or {}).get((table, key), comment)
        spans = [t for t in _tables(lines) if t[0] == table]
        new = f"{key} = {_toml_value(value)}"
        if not spans:
            lines += ["", f"[{table}]", f"# {comment_k}", new]
            continue
        _, start, end = spans[0]
        pat = re.compile(rf"\s*{re.escape(key)}\s*=")
        hit = next((i for i in range(start, end) if pat.match(lines[i])), None)
        if hit is None:
            last = end
            while last > start + 1 and not lines[last - 1].strip():
                last -= 1
            lines[last:last] = [f"# {comment_k}", new]
        else:
            tail = re.search(r"\s+#[^\"']*$", lines[hit])
            lines[hit:hit + 1] = [f"# {comment_k}", new + (tail.group(0) if tail else "")]
    return "\n".join(lines) + "\n"


def _paths(spec: VehicleSpec, text: str) -> dict[tuple[str, str], str]:
    """File paths the vehicle file gives relative to itself (the tyre file), made absolute:
    the fitted file is written elsewhere (the results directory)."""
    raw = tomllib.loads(text)
    out = {}
    for name, p in spec.params.items():
        if not name.endswith("_file") or name not in spec.values:
            continue
        given = (raw.get(p.section, {}) if p.section else raw).get(p.table_key)
        if isinstance(given, str) and not Path(given).is_absolute():
            out[(p.section, p.table_key)] = str(Path(spec[name]).resolve())
    return out


def fitted_text(spec: VehicleSpec, changes: dict[str, Any], comment: str,
                comments: dict[str, str] | None = None) -> str:
    """The text of ``spec``'s vehicle file with ``changes`` (parameter name -> value) set, a
    comment above each (``comments[name]`` where given, else ``comment``).

    Raises
    ------
    InputError
        If a change names no key of the vehicle file, or if the edited text does not read back
        as the intended values.
    """
    source = spec.path if spec.path is not None else DEFAULT_CAR
    text = Path(source).read_text(encoding="utf-8")
    where: dict[tuple[str, str], Any] = {}
    notes: dict[tuple[str, str], str] = {}
    for name, value in changes.items():
        p = spec.params.get(name)
        if p is None:
            raise InputError(f"cannot write {name!r} into the vehicle file: it is not a key of "
                             "the vehicle file")
        where[(p.section, p.table_key)] = value
        if comments and name in comments:
            notes[(p.section, p.table_key)] = comments[name]
    for k, path in _paths(spec, text).items():
        where[k] = path
        notes[k] = ("path made absolute by mintime correlate --add: this file is written to the "
                    "results directory")
    out = set_values(text, where, comment, notes)
    data = tomllib.loads(out)
    for (table, key), value in where.items():
        got = data.get(table, {}).get(key) if table else data.get(key)
        if got != value:
            raise InputError(f"could not write {table}.{key} = {value!r} into '{source}' (the "
                             "key is in a form this editor does not change, e.g. an inline "
                             "table); set it by hand")
    return out
