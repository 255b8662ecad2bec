"""Property-based tests of the vehicle inputs: mutated vehicle and .tir files through ``load``.

The strategies start from the shipped car (``vehicle/data/default_car.toml``) and its tyre file
(``vehicle/data/fs_10in.tir``) and mutate them (:func:`cases`): a key's value replaced by a huge,
tiny, negative, zero, NaN or infinite number, a 400-digit integer, a unit error (x 1e-3 .. 1e6), a
string, a boolean, a list or a table; a hardpoint coordinate changed; a switch flipped (the
kinematics and compliance checks); lines deleted, duplicated or cut; the file truncated at a
random byte; binary bytes or pathological nesting inserted.  One to three mutations per file.

The invariant (:func:`check_outcome`): :func:`vehicle.model.load` either

- returns a :class:`~vehicle.parameters.VehicleSpec` whose every number (typed in or derived:
  the tyre radius and stiffness from the .tir, link stiffnesses, roll centres from hardpoints)
  lies inside its hard range (``vehicle/ranges.py``), whose ``warnings`` are strings and
  ``defaulted`` declared keys, and whose tyre gives finite forces at its nominal load; or
- raises :class:`~ocp.errors.InputError` with a non-empty message of at most three lines
  that names the file (the case's directory appears in it),

and nothing else: any other exception fails, and so does a RuntimeWarning (an overflow or a
division by zero inside the checks), an example past :data:`TIME_LIMIT` (SIGALRM) or past
hypothesis' deadline.  No solve: the solver side is ``bench/fuzz_inputs.py``.

Profiles: the default (CI) runs :data:`EXAMPLES` ``["ci"]`` (220 loads, ~12 s on a quiet 2-core
machine, several times that on the shared one); ``HYPOTHESIS_PROFILE=fuzz`` thirty times
more.  ``bench/fuzz_inputs.py`` draws from :func:`cases`.
"""

from __future__ import annotations

import math
import re
import tempfile
import warnings
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from ocp.errors import InputError
from vehicle.parameters import DEFAULT_VEHICLE, VehicleSpec
from vehicle.ranges import range_of

import _properties
from _properties import TIME_LIMIT, time_limit

EXAMPLES = {"ci": {"vehicle": 120, "tir": 100}, "fuzz": {"vehicle": 3600, "tir": 3000}}
DEADLINE_MS = 5000   # per example: a load takes ~0.1 s here (shared 2-core machine)
# _settings(kind): the settings of one property in HYPOTHESIS_PROFILE's profile
_settings = partial(_properties.profile_settings, EXAMPLES, deadline_ms=DEADLINE_MS)
TIR = DEFAULT_VEHICLE.with_name("fs_10in.tir")
VEHICLE_TEXT = DEFAULT_VEHICLE.read_text()
TIR_TEXT = TIR.read_text()
_KEY_LINE = re.compile(r"^(\s*)([A-Za-z_][A-Za-z0-9_]*)(\s*=\s*)(.*?)(\s*(#.*)?)$")
_TIR_LINE = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(\s*=\s*)(\S*)(.*)$")


@dataclass(frozen=True)
class Case:
    """One mutated input: the vehicle file's and the .tir file's bytes, and what was done."""

    kind: str          # 'vehicle' or 'tir': which file was mutated
    label: str         # the mutations, for the tables and failure reports
    vehicle: bytes
    tir: bytes

    def write(self, directory: Path) -> Path:
        """Write ``car.toml`` and ``car.tir`` into ``directory``; the path of the car."""
        (directory / "car.tir").write_bytes(self.tir)
        car = directory / "car.toml"
        car.write_bytes(self.vehicle)
        return car


# ------------------------------------------------------------------------------ strategies
HUGE_INT = "1" + "0" * 400
NUMBERS = ["1e30", "-1e30", "1e-30", "-1e-30", "0", "0.0", "-1", "-1.0", HUGE_INT, "1e308",
           "-1e308", "nan", "inf", "-inf", "+inf", "1e400"]
OTHER_VALUES = ['"text"', '""', "true", "false", "[1.0, 2.0, 3.0]", "[]", "{ a = 1 }",
                "[0.0, 0.0, 0.0]", '["a", "b", "c"]', "[nan, 0.0, 0.0]", f"[{HUGE_INT}, 0, 0]",
                "1979-05-27"]
FACTORS = [1e-6, 1e-3, 1e-2, -1.0, 0.5, 2.0, 10.0, 1e3, 1e6]


def _toml_float(x: float) -> str:
    if math.isnan(x):
        return "nan"
    if math.isinf(x):
        return "inf" if x > 0 else "-inf"
    return repr(float(x))


def _key_lines(lines: list[str], pattern: re.Pattern) -> list[int]:
    return [i for i, line in enumerate(lines) if pattern.match(line) and not
            line.lstrip().startswith(("#", "$", "!"))]


@st.composite
def _vehicle_value(draw: st.DrawFn, old: str) -> tuple[str, str]:
    """A new value for a vehicle key whose value was ``old`` (and a label)."""
    choice = draw(st.sampled_from(["number", "other", "factor", "float", "coordinate"]))
    if choice == "number":
        v = draw(st.sampled_from(NUMBERS))
    elif choice == "other":
        v = draw(st.sampled_from(OTHER_VALUES))
    elif choice == "float":
        v = _toml_float(draw(st.floats(allow_nan=True, allow_infinity=True)))
    else:
        nums = [float(x) for x in re.findall(r"-?\d+\.?\d*(?:e-?\d+)?", old)]
        if not nums:
            v = draw(st.sampled_from(NUMBERS))
        elif choice == "factor" or not old.startswith("["):
            f = draw(st.sampled_from(FACTORS))
            v = (f"[{', '.join(_toml_float(n * f) for n in nums)}]" if old.startswith("[")
                 else _toml_float(nums[0] * f))
        else:
            i = draw(st.integers(0, len(nums) - 1))
            nums[i] = draw(st.sampled_from([0.0, -nums[i], nums[i] + 0.3, nums[i] - 0.3, 5.0,
                                            nums[i] * 1e-3, 1e30]))
            v = f"[{', '.join(_toml_float(n) for n in nums)}]"
    return v, choice


@st.composite
def _vehicle_mutation(draw: st.DrawFn, text: str) -> tuple[str, str]:
    """One mutation of the vehicle file's text."""
    lines = text.split("\n")
    keys = _key_lines(lines, _KEY_LINE)
    op = draw(st.sampled_from(["value", "value", "value", "value", "delete", "duplicate",
                               "switch", "truncate", "junk", "nest"]))
    if op in ("value", "delete", "duplicate") and keys:
        i = draw(st.sampled_from(keys))
        m = _KEY_LINE.match(lines[i])
        key = m.group(2)
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        else:
            value, how = draw(_vehicle_value(m.group(4)))
            lines[i] = f"{m.group(1)}{key}{m.group(3)}{value}"
            return "\n".join(lines), f"{key} = {value[:40]} ({how})"
        return "\n".join(lines), f"{op} {key}"
    if op == "switch":
        name = draw(st.sampled_from(["kinematics", "compliance", "aero", "load_transfer",
                                     "camber", "aligning_moment", "tyre_relaxation"]))
        on = draw(st.booleans())
        new, n = re.subn(rf"^{name}\s*=\s*\w+", f"{name} = {str(on).lower()}", text, count=1,
                         flags=re.M)
        return new, f"{name} = {str(on).lower()}"
    if op == "truncate":
        at = draw(st.integers(0, len(text)))
        return text[:at], f"truncated at {at}"
    if op == "junk":
        at = draw(st.integers(0, len(text)))
        junk = draw(st.sampled_from(["\0\0\x01", "\ufffd", "[", "]]", "= =", "\x00MDF",
                                    "[chassis]\n", "[[chassis]]\n", "\"\"\"", "\udcff"]))
        return text[:at] + junk + text[at:], f"junk {junk!r} at {at}"
    depth = draw(st.sampled_from([50, 300, 2000, 20000]))
    return text + f"\nx = {'[' * depth}{']' * depth}\n", f"nested {depth}"


@st.composite
def _tir_mutation(draw: st.DrawFn, text: str) -> tuple[str, str]:
    """One mutation of the .tir file's text."""
    lines = text.split("\n")
    keys = _key_lines(lines, _TIR_LINE)
    op = draw(st.sampled_from(["value", "value", "value", "value", "delete", "duplicate",
                               "cut line", "truncate", "section", "junk"]))
    heads = [i for i, line in enumerate(lines) if line.startswith("[")]
    if (op in ("value", "delete", "duplicate", "cut line") and not keys) or \
            (op == "section" and not heads):
        op = "junk"                                   # the file was cut before any of them
    if op in ("value", "delete", "duplicate", "cut line"):
        i = draw(st.sampled_from(keys))
        m = _TIR_LINE.match(lines[i])
        key = m.group(1)
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i + 1, lines[i])
        elif op == "cut line":
            at = draw(st.integers(0, len(lines[i])))
            lines[i] = lines[i][:at]
        else:
            try:
                old = float(m.group(3))
            except ValueError:
                old = 1.0
            value = draw(st.one_of(
                st.sampled_from(["nan", "NaN", "inf", "-inf", "0", "-0.0", "1e30", "-1e30",
                                 "1e-30", "1e400", "abc", "''", "'LEFT'", "1.0.0", "1D3"]),
                st.sampled_from(FACTORS).map(lambda f: repr(old * f)),
                st.floats(allow_nan=True, allow_infinity=True).map(repr)))
            lines[i] = f"{key}{m.group(2)}{value}{m.group(4)}"
            return "\n".join(lines), f"{key} = {value[:40]}"
        return "\n".join(lines), f"{op} {key}"
    if op == "truncate":
        at = draw(st.integers(0, len(text)))
        return text[:at], f"truncated at {at}"
    if op == "section":
        i = draw(st.sampled_from(heads))
        label = f"section {lines[i]} removed"
        lines[i] = "$"
        return "\n".join(lines), label
    at = draw(st.integers(0, len(text)))
    junk = draw(st.sampled_from(["\0", "\x01\x02", "[", "= 3", "\ufffd", "\udcff", "PDY1 = 1"]))
    return text[:at] + junk + text[at:], f"junk {junk!r} at {at}"


def _encode(text: str) -> bytes:
    return text.encode("utf-8", errors="surrogateescape")


@st.composite
def cases(draw: st.DrawFn, kind: str | None = None) -> Case:
    """A vehicle file and a .tir file, one of them mutated 1-3 times."""
    kind = kind or draw(st.sampled_from(["vehicle", "tir"]))
    vehicle = VEHICLE_TEXT.replace('tyre_file = "fs_10in.tir"', 'tyre_file = "car.tir"')
    tir, labels = TIR_TEXT, []
    for _ in range(draw(st.integers(1, 3))):
        if kind == "vehicle":
            vehicle, label = draw(_vehicle_mutation(vehicle))
        else:
            tir, label = draw(_tir_mutation(tir))
        labels.append(label)
    return Case(kind, "; ".join(labels), _encode(vehicle), _encode(tir))


# ------------------------------------------------------------------------------ the invariant
def check_spec(spec: VehicleSpec) -> None:
    """A loaded car: every number inside its hard range, warnings and defaulted well formed,
    finite tyre forces at the nominal load (AssertionError otherwise)."""
    for p in spec.params.values():
        value, rng = spec.values.get(p.name), range_of(p.name, p.kind)
        if rng is None or value is None:
            continue
        for v in value if p.kind is list else [value]:
            assert isinstance(v, float) and rng.hard[0] <= v <= rng.hard[1], \
                f"accepted non-physical {p.key} = {v!r} (hard range {rng.hard})"
    assert all(isinstance(w, str) and w for w in spec.warnings)
    keys = {p.key for p in spec.params.values()}
    assert set(spec.defaulted) <= keys, spec.defaulted
    from vehicle.tyre import MagicFormula, read_tir
    mf = MagicFormula(read_tir(spec["tyre_file"], spec.tyre_overrides))
    forces = mf.forces(0.05, 0.05, 0.01, mf.nominal_load)
    assert all(math.isfinite(float(f)) for f in forces), forces


def check_outcome(case: Case, directory: Path) -> tuple[str, str]:
    """Load the case's car (in ``directory``); ('result', '') or ('input error', message).

    Raises AssertionError when the outcome breaks the invariant; any other exception (and a
    RuntimeWarning, turned into one) is passed on: the caller counts it as a traceback.
    """
    from vehicle.model import load
    car = case.write(directory)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            spec = load(car)
        except InputError as exc:
            message = str(exc)
            assert message.strip(), "empty message"
            assert message.count("\n") <= 2, f"message of {message.count(chr(10)) + 1} lines"
            assert str(directory) in message, f"message does not name the file: {message}"
            return "input error", message
        check_spec(spec)
    return "result", ""


def _run(case: Case) -> None:
    with tempfile.TemporaryDirectory() as tmp, time_limit(TIME_LIMIT):
        check_outcome(case, Path(tmp))


@_settings("vehicle")
@given(case=cases("vehicle"))
def test_mutated_vehicle_file(case: Case) -> None:
    """Any mutation of the vehicle file: a plausible car or an InputError naming the file."""
    _run(case)


@_settings("tir")
@given(case=cases("tir"))
def test_mutated_tir_file(case: Case) -> None:
    """Any mutation of the .tir file: a plausible car or an InputError naming the file."""
    _run(case)


# -------------------------------------------------- the invariant itself can fail (not vacuous)
def test_invariant_catches_a_non_physical_car():
    """check_spec refuses a spec with a value outside its hard range (made with with_values,
    which lets a programmatic override through): the property would see such a car."""
    from vehicle.model import load
    with pytest.raises(AssertionError, match=r"accepted non-physical chassis\.mass = 1e\+30"):
        check_spec(load().with_values(mass=1e30))


def test_unmutated_case_loads(tmp_path):
    """The strategies' starting point is a valid car (so 'result' is reachable)."""
    case = Case("vehicle", "none", _encode(VEHICLE_TEXT.replace(
        'tyre_file = "fs_10in.tir"', 'tyre_file = "car.tir"')), _encode(TIR_TEXT))
    assert check_outcome(case, tmp_path) == ("result", "")
