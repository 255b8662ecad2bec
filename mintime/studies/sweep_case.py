"""The cases of a sweep: parameter axes, the grid, and a case as a value object with a stable key.

A :class:`Case` is everything that determines one solve: the vehicle file's content (its
SHA-256 and that of the tyre file it names), the overrides, the event (its name, and for a track
file the file's SHA-256) and the options (``--compliant``, the mesh intervals, the untimed
weight).  Its :attr:`Case.key` is a hash of exactly these, so a results table can never mix two
different cars: a case of an edited vehicle or tyre file, or of another event or mesh, has
another key (``doc/develop.md``, "Sweeps").  The file's path is carried to load it, but is not
part of the key (the same file moved gives the same key).

Values are SI, as in the vehicle file (angles in rad).
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ocp.errors import InputError
from vehicle.parameters import VehicleSpec, closest

KEY_VERSION = 1          # bump when the meaning of a case's fields changes
MAX_CASES = 100_000      # a grid larger than this is a typo, not a study
MAX_COUNT = 10_000       # points of one axis


@dataclass(frozen=True)
class Axis:
    """One swept vehicle value: its name and the values it takes (SI, or strings/bools)."""

    name: str
    values: tuple

    @property
    def numeric(self) -> bool:
        """Whether the values are numbers (a float key of the vehicle file)."""
        return all(isinstance(v, float) for v in self.values)


@dataclass(frozen=True)
class Case:
    """One solve of a sweep, as a value object (hashable, picklable, comparable).

    Parameters
    ----------
    vehicle_path : str
        Where the vehicle file is read from (not part of the key).
    vehicle_sha256, tyre_sha256 : str
        SHA-256 of the vehicle file's bytes and of the tyre file's bytes.
    event : str
        The event as given (``skidpad``, ``acceleration`` or a track file path).
    event_id : str
        The event's identity in the key: its canonical name, and for a track file the SHA-256
        of its content.
    overrides : tuple of (str, value)
        Vehicle values changed from the file, sorted by name (SI).
    compliant : bool
        ``--compliant``: the compliance effect switched on.
    intervals : int
        Mesh intervals (resolved: the event's default if not given).
    untimed_weight : float
        See :func:`mintime.events.run.make_problem`.
    index : tuple of int
        Position in the sweep's grid (not part of the key).
    """

    vehicle_path: str
    vehicle_sha256: str
    tyre_sha256: str
    event: str
    event_id: str
    overrides: tuple[tuple[str, Any], ...]
    compliant: bool
    intervals: int
    untimed_weight: float
    index: tuple[int, ...] = ()

    def identity(self) -> dict:
        """The fields that make the key (JSON types)."""
        return {"key_version": KEY_VERSION, "vehicle_sha256": self.vehicle_sha256,
                "tyre_sha256": self.tyre_sha256, "event": self.event_id,
                "overrides": [[k, v] for k, v in self.overrides], "compliant": self.compliant,
                "intervals": self.intervals, "untimed_weight": self.untimed_weight}

    @property
    def key(self) -> str:
        """Stable key: SHA-256 (first 20 hex digits) of the canonical JSON of :meth:`identity`."""
        text = json.dumps(self.identity(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:20]

    @property
    def changes(self) -> dict[str, Any]:
        """The vehicle changes to apply to the file's car (overrides and ``compliance``)."""
        out = dict(self.overrides)
        if self.compliant:
            out["compliance"] = True
        return out

    @property
    def hint(self) -> tuple:
        """What changes the problem's structure among the overrides (strings, switches): cases
        with the same hint are expected to share one built problem (the worker checks it)."""
        return tuple((k, v) for k, v in self.overrides if not isinstance(v, float)) + \
            (("compliant", self.compliant),)


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def event_identity(event_text: str, event_name: str) -> str:
    """The event's part of the key: the name, and for a track file its content's SHA-256."""
    path = Path(event_text)
    if event_text.strip().lower() in ("skidpad", "skid-pad", "acceleration", "accel"):
        return event_name
    return f"{event_name}:{file_sha256(path)}" if path.is_file() else event_name


# ---------------------------------------------------------------------------------- parsing
def _number(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise InputError(f"{where}: {text!r} is not a number; give SI values such as "
                         "arb_front=8000:20000:7 (from:to:count) or cla=2.5,3.0")
    return value


def _range(name: str, text: str) -> tuple[float, ...]:
    """``from:to:count`` -> count evenly spaced values."""
    where = f"--param {name}={text}"
    parts = text.split(":")
    if len(parts) != 3:
        raise InputError(f"{where}: a range is from:to:count, e.g. {name}=8000:20000:7")
    lo, hi = _number(parts[0], where), _number(parts[1], where)
    try:
        count = int(parts[2])
    except ValueError:
        count = 0
    if not 1 <= count <= MAX_COUNT or (count == 1 and lo != hi):
        raise InputError(f"{where}: the count must be an integer from 2 to {MAX_COUNT} (or 1 "
                         f"with from = to), got {parts[2]!r}")
    return tuple(float(v) for v in np.linspace(lo, hi, count))


def _typed(spec: VehicleSpec, name: str, items: list, where: str) -> tuple:
    """``items`` (strings or TOML values) converted to the kind of vehicle key ``name``."""
    kind = spec.params[name].kind
    if kind is list:
        raise InputError(f"{where}: {name} is a point [x, y, z]; sweeps take numbers, strings "
                         "or switches (sweep one coordinate by editing copies of the file)")
    out = []
    for item in items:
        if kind is float:
            out.append(_number("bool" if isinstance(item, bool) else str(item), where))
        elif kind is bool:
            text = str(item).strip().lower()
            if text not in ("true", "false"):
                raise InputError(f"{where}: {name} is a switch; give true,false")
            out.append(text == "true")
        else:
            out.append(str(item).strip())
    if len(set(out)) != len(out):
        raise InputError(f"{where}: a value is given twice")
    return tuple(out)


def _check_name(spec: VehicleSpec, name: str, where: str) -> None:
    if name not in spec.params:
        raise InputError(f"{where}: the vehicle has no value {name!r}{closest(name, spec.params)}"
                         " (names as in the vehicle file, e.g. arb_front, cla, differential)")


def parse_param(spec: VehicleSpec, text: str) -> Axis:
    """One ``--param NAME=from:to:count`` or ``NAME=a,b,c`` as an :class:`Axis`.

    Raises
    ------
    InputError
        No ``=``, an unknown name, a bad range or list, a value of the wrong kind.
    """
    name, sep, values = text.partition("=")
    name, values = name.strip(), values.strip()
    if not sep or not name or not values:
        raise InputError(f"--param {text!r}: write NAME=from:to:count or NAME=a,b,c, e.g. "
                         "arb_front=8000:20000:7 or differential=open,locked")
    where = f"--param {text}"
    _check_name(spec, name, where)
    if ":" in values:
        if spec.params[name].kind is not float:
            raise InputError(f"{where}: from:to:count needs a numeric value; {name} takes "
                             f"{spec.params[name].allowed()}: list them, a,b,c")
        return Axis(name, _range(name, values))
    return Axis(name, _typed(spec, name, [v for v in values.split(",")], where))


def axis_from_toml(spec: VehicleSpec, name: str, value: Any, where: str) -> Axis:
    """An axis of a study file: a list, ``"from:to:count"`` or ``{from, to, count}``."""
    _check_name(spec, name, where)
    if isinstance(value, dict):
        if set(value) != {"from", "to", "count"}:
            raise InputError(f"{where}: params.{name} as a table needs exactly from, to, count")
        value = f"{value['from']}:{value['to']}:{value['count']}"
    if isinstance(value, str):
        return parse_param(spec, f"{name}={value}")
    if isinstance(value, list) and value:
        return Axis(name, _typed(spec, name, value, f"{where}: params.{name}"))
    raise InputError(f"{where}: params.{name} must be a list, \"from:to:count\" or a table "
                     "{from, to, count}")


# ------------------------------------------------------------------------------------ grid
def snake(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    """Every index of a grid of ``shape`` in boustrophedon order: consecutive indices differ by
    one step along one axis, so each case has a solved neighbour to start from."""
    if not shape:
        return [()]
    inner = snake(shape[1:])
    order = []
    for i in range(shape[0]):
        order += [(i, *rest) for rest in (inner if i % 2 == 0 else inner[::-1])]
    return order


def make_cases(axes: list[Axis], base: dict) -> list[Case]:
    """The grid of ``axes`` as cases (in :func:`snake` order, list axes outermost); ``base``
    holds the other fields of :class:`Case`.  Duplicate names are an InputError."""
    names = [a.name for a in axes]
    if not axes:
        raise InputError("no --param given: name at least one vehicle value to sweep, e.g. "
                         "--param arb_front=8000:20000:7")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"--param {dup[0]} is given twice; give each value once")
    total = math.prod(len(a.values) for a in axes)
    if total > MAX_CASES:
        raise InputError(f"the grid has {total} cases, more than {MAX_CASES}; use fewer values")
    # list axes (strings, switches: another structure) outermost, so that the cases of one
    # structure come one after another, each next to a solved one
    perm = sorted(range(len(axes)), key=lambda k: axes[k].numeric)
    cases = []
    for order in snake(tuple(len(axes[k].values) for k in perm)):
        idx = [0] * len(axes)
        for k, i in zip(perm, order):
            idx[k] = i
        over = tuple(sorted((a.name, a.values[i]) for a, i in zip(axes, idx)))
        cases.append(Case(**base, overrides=over, index=tuple(idx)))
    return cases


def distance(a: Case, b: Case) -> float:
    """Grid distance of two cases (steps along the axes); infinite across structures."""
    if a.hint != b.hint or len(a.index) != len(b.index):
        return math.inf
    return float(sum(abs(i - j) for i, j in zip(a.index, b.index)))


def cartesian(axes: list[Axis]) -> list[tuple]:
    """Every combination of the axes' values, in grid order (for tables and plots)."""
    return list(itertools.product(*[a.values for a in axes]))
