"""The vehicle parameter file: declared keys, loading and validation.

Every physical effect module declares the keys it reads as :class:`Param` entries (section, name,
SI unit, allowed range, default).  :func:`load_vehicle` reads a TOML file, checks every key against
those declarations and returns a :class:`VehicleSpec`.  Anything wrong -- a missing key, a key
nobody declared, a wrong type, a value outside its physical range, a tyre file that does not exist --
raises one :class:`ocp.errors.InputError` that names the file, the key, the value and what is
allowed.  Units in the file are SI (angles in rad); see ``doc/develop.md``.

Plausibility (issue 11): on top of a key's declared ``lo``/``hi``, every number has a hard and
a soft range (``vehicle/ranges.py``, with their sources): outside the hard range the file is
refused, outside the soft range it loads with a warning in ``VehicleSpec.warnings``.  Keys with a
default that the file leaves out are listed in ``VehicleSpec.defaulted``; cross-key checks
(:func:`check_consistency`: CG inside the wheelbase, width >= track, shaft bore < diameter,
unsprung < total mass) run before the effects' own checks.  Unreadable files (permissions, a
directory, binary, not UTF-8, over 1 MB, nested past the parser's recursion) are InputErrors
too (``vehicle/files.py``).
"""

from __future__ import annotations

import difflib
import hashlib
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

from ocp.errors import InputError
from vehicle.declarations import REQUIRED, Param
from vehicle.files import parse_toml, read_text
from vehicle.ranges import range_of
from vehicle.tyres import tyre_warnings

DEFAULT_VEHICLE = Path(__file__).with_name("data") / "default_car.toml"
@dataclass
class VehicleSpec:
    """A validated vehicle: values by parameter name, plus where they came from."""

    values: dict[str, Any]
    path: Path | None = None
    sha256: str = ""
    params: dict[str, Param] = field(default_factory=dict)
    tyre_overrides: dict[str, float] = field(default_factory=dict)
    raw: dict[str, Any] = field(default_factory=dict)       # as given, before derived values
    checks: tuple = ()                                      # check(values, where) to re-run
    warnings: list[str] = field(default_factory=list)       # soft-range warnings, as printed
    defaulted: tuple[str, ...] = ()                         # dotted keys left to their default

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def with_values(self, **changes: Any) -> "VehicleSpec":
        """A copy with some values changed, validated like the file; values derived from others
        (link stiffnesses from materials, roll centres from hardpoints, ...) are derived again
        unless given.

        Programmatic overrides (tests, synthetic logs, candidate studies) may leave the hard
        plausibility range -- a 10 MW motor stands for 'no power limit' -- within the declared
        ``lo``/``hi``; such a value is recorded in :attr:`warnings` as not a real car."""
        raw = dict(self.raw or self.values)
        warnings = list(self.warnings)
        for k, v in changes.items():
            if k not in self.params:
                raise InputError(f"vehicle has no parameter {k!r}{closest(k, self.params)}")
            raw[k] = _check_value(self.params[k], v, "override", hard=False)
            warnings = [w for w in warnings if not w.startswith(f"{self.params[k].key} = ")]
            warnings += _soft_warnings(self.params[k], raw[k], implausible=True)
        values = dict(raw)
        check_consistency(values, "override")
        for check in self.checks:
            check(values, "override")
        if "tyre_file" in changes:   # the .tir file's own soft-range warnings follow the file
            warnings = [w for w in warnings if not w.startswith("tyre file ")]
            warnings += tyre_warnings(values, self.tyre_overrides)
        defaulted = tuple(d for d in self.defaulted
                          if not any(self.params[k].key == d for k in changes))
        return VehicleSpec(values, self.path, self.sha256, self.params, dict(self.tyre_overrides),
                           raw, self.checks, warnings, defaulted)


def closest(name: str, names: Iterable[str]) -> str:
    """``"; did you mean 'a'?"`` with the closest of ``names`` to ``name``, or ``""``."""
    close = difflib.get_close_matches(name, list(names), n=1)
    return f"; did you mean {close[0]!r}?" if close else ""


def _number(value: Any) -> float | None:
    """``value`` as a finite float, None if it is no number, not finite or too large for one
    (a TOML integer of 400 digits overflows ``float``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        value = float(value)
    except OverflowError:
        return None
    return value if math.isfinite(value) else None


def _short(value: Any) -> str:
    """``repr(value)`` cut to 60 characters (a 400-digit integer stays readable)."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _check_value(p: Param, value: Any, where: str, hard: bool = True) -> Any:
    """Return ``value`` converted to ``p.kind`` or raise InputError saying what is allowed.

    Numbers must also lie inside their hard plausibility range (``vehicle/ranges.py``) unless
    ``hard`` is False (then only the declared ``lo``/``hi`` hold).
    """
    bad = f"{where}: {p.key} = {_short(value)} is not allowed ({p.doc}); it must be {p.allowed()}"
    if p.kind is bool:
        if not isinstance(value, bool):
            raise InputError(bad)
        return value
    if p.kind is list:
        if not (isinstance(value, list) and len(value) == 3):
            raise InputError(bad)
        point = [_number(v) for v in value]
        if any(v is None for v in point):
            raise InputError(bad)
        if hard:
            _check_hard(p, point, where)
        return point
    if p.kind is str:
        if not isinstance(value, str) or (p.choices and value not in p.choices):
            raise InputError(bad)
        return value
    number = _number(value)
    if number is None:
        raise InputError(bad)
    if p.lo is not None and (number < p.lo or (p.lo_open and number == p.lo)):
        raise InputError(bad)
    if p.hi is not None and (number > p.hi or (p.hi_open and number == p.hi)):
        raise InputError(bad)
    if hard:
        _check_hard(p, [number], where)
    return number


def _check_hard(p: Param, numbers: list[float], where: str) -> None:
    """InputError if a number of ``p`` is outside its hard range (vehicle/ranges.py)."""
    rng = range_of(p.name, p.kind)
    if rng is None:
        return
    lo, hi = rng.hard
    for v in numbers:
        if not lo <= v <= hi:
            shown = _short(numbers if p.kind is list else numbers[0])
            raise InputError(f"{where}: {p.key} = {shown} {p.unit} is outside the range "
                             f"{lo:g} .. {hi:g} {p.unit} any Formula Student car has "
                             f"({rng.source}); give {p.doc} in SI units")


def _soft_warnings(p: Param, value: Any, implausible: bool = False) -> list[str]:
    """The warning for a value outside its soft range (none inside or without a range); with
    ``implausible``, a value outside the hard range too (an override: no FS car)."""
    rng = range_of(p.name, p.kind)
    if rng is None or value is None or p.kind not in (float, list):
        return []
    numbers = value if p.kind is list else [value]
    (lo, hi), (hard_lo, hard_hi) = rng.soft, rng.hard
    if implausible and not all(hard_lo <= v <= hard_hi for v in numbers):
        return [f"{p.key} = {_short(value)} {p.unit} is outside the range {hard_lo:g} .. "
                f"{hard_hi:g} {p.unit} of any Formula Student car ({rng.source}): not a real "
                f"car (set by an override)"]
    if all(lo <= v <= hi for v in numbers):
        return []
    return [f"{p.key} = {_short(value)} {p.unit} is outside the usual range {lo:g} .. {hi:g} "
            f"{p.unit} of Formula Student cars ({rng.source}); check it"]


def check_consistency(values: dict[str, Any], where: str) -> None:
    """Cross-key checks on the typed-in values (before the effects derive anything).

    * the overall width holds the wider track (a car narrower than its track has wheels
      outside its body: the track-limit constraint would be wrong), [phys];
    * the steering shaft's bore is smaller than its diameter (a tube, polar moment
      pi (D^4 - d^4) / 32 > 0), [phys];
    * the unsprung masses are less than the car's mass (a sprung mass is left), [phys];
    * the CG lies between the axles, 0 < cg_to_front_axle < wheelbase, [phys].
    """
    def get(name: str) -> Any:
        return values.get(name)

    width, tracks = get("width"), [get("track_front"), get("track_rear")]
    if width is not None and None not in tracks and width < max(tracks):
        raise InputError(f"{where}: chassis.width = {width:g} m is less than the track "
                         f"({max(tracks):g} m); the overall width includes the tyres, so it must "
                         f"be at least chassis.track_front and chassis.track_rear")
    d_out, d_in = get("shaft_outer_diameter"), get("shaft_inner_diameter")
    if d_out is not None and d_in is not None and not d_in < d_out:
        raise InputError(f"{where}: compliance.shaft_inner_diameter = {d_in:g} m is not less "
                         f"than compliance.shaft_outer_diameter = {d_out:g} m; a hollow shaft's "
                         f"bore must be smaller than its diameter (0 for a solid one)")
    mass, mu = get("mass"), [get("unsprung_mass_front"), get("unsprung_mass_rear")]
    if mass is not None and None not in mu and sum(mu) >= mass:
        raise InputError(f"{where}: unsprung masses ({sum(mu):g} kg) must be less than "
                         f"chassis.mass ({mass:g} kg)")
    a, wheelbase = get("cg_to_front_axle"), get("wheelbase")
    if a is not None and wheelbase is not None and not 0.0 < a < wheelbase:
        raise InputError(f"{where}: chassis.cg_to_front_axle = {a:g} m puts the CG outside the "
                         f"wheelbase ({wheelbase:g} m); it must be between 0 and "
                         f"chassis.wheelbase")


def _read_toml(path: Path) -> dict:
    where = f"vehicle file '{path}'"
    text = read_text(path, where, f"a vehicle TOML file (the default car is {DEFAULT_VEHICLE})")
    return parse_toml(text, where)


def _flatten(data: dict) -> dict:
    """``{'hardpoints': {'front': {...}}}`` -> ``{'hardpoints.front': {...}}`` (one level; the
    tyre file's ``[tyres.overrides]`` stays where it is)."""
    flat = {}
    for section, table in data.items():
        subs = {k: v for k, v in table.items() if isinstance(v, dict)} \
            if isinstance(table, dict) and section != "tyres" else {}
        if subs:
            rest = {k: v for k, v in table.items() if k not in subs}
            if rest:
                flat[section] = rest
            flat.update({f"{section}.{k}": v for k, v in subs.items()})
        else:
            flat[section] = table
    return flat


def _collect(data: dict, params: dict[str, Param], where: str) -> dict[str, Any]:
    """Check the tables of ``data`` against ``params``; return values by parameter name."""
    data = _flatten(data)
    sections = {p.section for p in params.values()} | {"tyres"}
    for section, table in data.items():
        if section not in sections:
            raise InputError(f"{where}: unknown section [{section}]{closest(section, sections)}"
                             f" (sections: {', '.join(sorted(sections))})")
        if not isinstance(table, dict):
            raise InputError(f"{where}: [{section}] must be a table of keys")
        known = {p.table_key for p in params.values() if p.section == section}
        for key in table:
            if key not in known and not (section == "tyres" and key == "overrides"):
                raise InputError(f"{where}: unknown key {section}.{key}{closest(key, known)}")
    values = {}
    for p in params.values():
        table = data.get(p.section, {})
        if p.table_key in table:
            values[p.name] = _check_value(p, table[p.table_key], where)
        elif p.default is REQUIRED:
            raise InputError(f"{where}: missing key {p.key} ({p.doc}); add it to "
                             f"[{p.section}] as {p.allowed()}")
        else:
            values[p.name] = p.default
    return values


def defaulted_keys(data: dict, params: dict[str, Param]) -> tuple[str, ...]:
    """Dotted keys the file leaves out whose declared default is a value (not derived: a
    default of None means 'computed from other inputs', e.g. the tyre radius from the .tir)."""
    data = _flatten(data)
    return tuple(p.key for p in params.values()
                 if p.default is not REQUIRED and p.default is not None
                 and p.table_key not in data.get(p.section, {}))


def soft_warnings(values: dict[str, Any], params: dict[str, Param]) -> list[str]:
    """Warnings for every value outside its soft range (vehicle/ranges.py)."""
    return [w for p in params.values() for w in _soft_warnings(p, values.get(p.name))]


def load_vehicle(path: str | Path | None, params: dict[str, Param],
                 checks: Iterable = ()) -> VehicleSpec:
    """Read and validate a vehicle TOML file.

    Parameters
    ----------
    path : str or Path or None
        The file; the shipped default car if None.
    params : dict
        Declarations by name: those of all registered effects are
        :func:`vehicle.model.declared_params` (:func:`vehicle.model.load` reads a file with them
        and its tyre file).
    checks : iterable of callables
        Cross-checks ``check(values, where)`` that raise InputError
        (:func:`vehicle.model.declared_checks`: the effects').

    Raises
    ------
    InputError
        Naming the key, its value and what is allowed.
    """
    path = Path(path) if path is not None else DEFAULT_VEHICLE
    data = _read_toml(path)
    where = f"vehicle file '{path}'"
    values = _collect(data, params, where)
    tyre_overrides = _tyre_overrides(data, where)
    if "tyre_file" in values:
        tir = Path(values["tyre_file"])
        values["tyre_file"] = str(tir if tir.is_absolute() else (path.parent / tir))
    raw = dict(values)
    check_consistency(values, where)
    for check in checks:
        check(values, where)
    digest = hashlib.sha256(path.read_bytes()).hexdigest()
    return VehicleSpec(values, path, digest, params, tyre_overrides, raw, tuple(checks),
                       soft_warnings(values, params), defaulted_keys(data, params))


def _tyre_overrides(data: dict, where: str) -> dict[str, float]:
    """``[tyres.overrides]`` as upper-case coefficient -> finite float."""
    tyres = data.get("tyres", {})
    overrides = tyres.get("overrides", {}) if isinstance(tyres, dict) else {}
    if not isinstance(overrides, dict):
        raise InputError(f"{where}: [tyres.overrides] must map .tir coefficient names to numbers")
    out = {}
    for key, value in overrides.items():
        number = _number(value)
        if number is None:
            raise InputError(f"{where}: tyres.overrides.{key} = {_short(value)} is not a finite "
                             f"number; [tyres.overrides] maps .tir coefficient names to numbers")
        out[key.upper()] = number
    return out
