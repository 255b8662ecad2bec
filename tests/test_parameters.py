"""Validation of the vehicle file (vehicle/parameters.py, vehicle/model.py ``load``).

Every bad vehicle file must raise one :class:`InputError` whose message names the offending key
and what is allowed (the project's error contract, ocp/errors.py).  Each test writes a copy of
the shipped default car with one defect to ``tmp_path`` (the tyre file rewritten to the absolute
path of the shipped .tir, so the copy is self-contained) and loads it with
:func:`vehicle.model.load`.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from ocp.errors import InputError
from vehicle.model import declared_params, load
from vehicle.parameters import DEFAULT_VEHICLE

TIR = DEFAULT_VEHICLE.with_name("fs_10in.tir")


def default_text() -> str:
    """The default car's TOML with ``tyre_file`` as an absolute path."""
    text = DEFAULT_VEHICLE.read_text()
    text, n = re.subn(r'^tyre_file\s*=\s*"[^"]*"', f'tyre_file = "{TIR.as_posix()}"', text,
                      flags=re.M)
    assert n == 1
    return text


def replace_line(text: str, key: str, new: str | None) -> str:
    """Replace (or, with ``new=None``, delete) the line ``key = ...`` of ``text``."""
    pattern = rf"^{re.escape(key)}\s*=.*$"
    assert re.search(pattern, text, flags=re.M), key
    return re.sub(pattern, "" if new is None else new, text, count=1, flags=re.M)


def write(tmp_path: Path, text: str, name: str = "car.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def load_with(tmp_path: Path, key: str, new: str | None):
    return load(write(tmp_path, replace_line(default_text(), key, new)))


# ------------------------------------------------------------------------------ the good file
def test_default_car_loads():
    """Sanity: the shipped car and its copy load; mass 280 kg as the file says."""
    spec = load()
    assert spec["mass"] == 280.0
    assert spec["differential"] == "open"
    assert spec["tyre_vertical_stiffness"] == 100000.0          # from the .tir file
    assert spec["tyre_radius"] == pytest.approx(0.2032 - 700.0 / 100000.0)


def test_copy_loads(tmp_path):
    spec = load(write(tmp_path, default_text()))
    assert spec.values == {**load().values, "tyre_file": str(TIR)}


def test_every_param_is_documented():
    """Every declared key has a unit and a description (used in error messages and docs)."""
    params = declared_params()
    assert len(params) > 50
    for p in params.values():
        assert p.unit, p.key
        assert p.doc and len(p.doc) > 5, p.key


# ---------------------------------------------------------------------------- bad values
def test_missing_key(tmp_path):
    with pytest.raises(InputError, match=r"missing key chassis\.mass"):
        load_with(tmp_path, "mass", None)


@pytest.mark.parametrize("key, line, match", [
    ("mass", 'mass = "heavy"', r"chassis\.mass = 'heavy'.*a number"),
    ("mass", "mass = -280.0", r"chassis\.mass = -280.*> 1"),
    ("motion_ratio_front", "motion_ratio_front = 0.0",
     r"suspension\.motion_ratio_front = 0\.0.*> 0"),
    ("cg_to_front_axle", "cg_to_front_axle = 2.0",
     r"cg_to_front_axle = 2 m .*outside the wheelbase"),
    ("brake_balance_front", "brake_balance_front = 1.5",
     r"brakes\.brake_balance_front = 1\.5.*<= 1"),
    ("differential", 'differential = "spool"',
     r"powertrain\.differential = 'spool'.*one of 'open', 'locked', 'torque_vectoring'"),
    ("aero", "aero = 1", r"effects\.aero = 1 .*true or false"),
    ("mass", "mass = = 280", r"is not valid TOML"),
], ids=["wrong type", "negative mass", "motion ratio zero", "cg outside wheelbase",
        "brake balance above one", "string choice", "bool given a number", "invalid toml"])
def test_one_bad_line(tmp_path, key, line, match):
    """A single bad line: one message naming the key, the value and what is allowed."""
    with pytest.raises(InputError, match=match):
        load_with(tmp_path, key, line)


def test_unsprung_heavier_than_car(tmp_path):
    text = replace_line(default_text(), "unsprung_mass_front", "unsprung_mass_front = 150.0")
    text = replace_line(text, "unsprung_mass_rear", "unsprung_mass_rear = 150.0")
    with pytest.raises(InputError, match=r"unsprung masses \(300 kg\) must be less than "
                                         r"chassis\.mass"):
        load(write(tmp_path, text))


def test_unknown_key_suggests(tmp_path):
    text = default_text().replace("[chassis]\n", "[chassis]\nmas = 280\n", 1)
    with pytest.raises(InputError, match=r"unknown key chassis\.mas; did you mean 'mass'\?"):
        load(write(tmp_path, text))


def test_unknown_section(tmp_path):
    text = default_text() + "\n[chasis]\nfoo = 1.0\n"
    with pytest.raises(InputError, match=r"unknown section \[chasis\]; did you mean 'chassis'"):
        load(write(tmp_path, text))


def test_vehicle_file_missing(tmp_path):
    with pytest.raises(InputError, match=r"vehicle file '.*nothere\.toml' does not exist"):
        load(tmp_path / "nothere.toml")


def test_tyre_file_missing(tmp_path):
    with pytest.raises(InputError, match=r"tyre file '.*nothere\.tir' does not exist"):
        load_with(tmp_path, "tyre_file", 'tyre_file = "nothere.tir"')


def test_tyre_file_lacking_section(tmp_path):
    """A .tir copy without [LATERAL_COEFFICIENTS] (the header and its keys removed)."""
    lines, out, skip = TIR.read_text().splitlines(), [], False
    for line in lines:
        if line.startswith("["):
            skip = line.strip().upper() == "[LATERAL_COEFFICIENTS]"
        if not skip:
            out.append(line)
    tir = tmp_path / "no_lateral.tir"
    tir.write_text("\n".join(out) + "\n")
    with pytest.raises(InputError, match=r"has no \[LATERAL_COEFFICIENTS\] section"):
        load_with(tmp_path, "tyre_file", f'tyre_file = "{tir.as_posix()}"')


def test_tyre_file_rewritten_in_place_is_read_again(tmp_path):
    """The .tir figures are cached per file content, not per path or time stamp: a copy
    rewritten at once with another UNLOADED_RADIUS (same length, so the same size and
    possibly the same mtime) moves the loaded radius by exactly the change (radius =
    UNLOADED_RADIUS - FNOMIN / VERTICAL_STIFFNESS, the defaults' rule)."""
    tir = tmp_path / "copy.tir"
    text = TIR.read_text()
    assert "UNLOADED_RADIUS          = 0.2032 " in text
    tir.write_text(text)
    car = lambda: load_with(tmp_path, "tyre_file", f'tyre_file = "{tir.as_posix()}"')  # noqa: E731
    before = car()["tyre_radius"]
    tir.write_text(text.replace("UNLOADED_RADIUS          = 0.2032 ",
                                "UNLOADED_RADIUS          = 0.2132 "))
    assert car()["tyre_radius"] == pytest.approx(before + 0.01, abs=1e-12)


def test_with_values_validates():
    """Overrides go through the same checks as the file."""
    spec = load()
    assert spec.with_values(mass=300.0)["mass"] == 300.0
    assert spec["mass"] == 280.0                                 # the original is unchanged
    with pytest.raises(InputError, match=r"chassis\.mass = -1"):
        spec.with_values(mass=-1.0)
    with pytest.raises(InputError, match=r"did you mean 'mass'"):
        spec.with_values(mas=300.0)


# ------------------------------------------------------------- files that cannot be read (issue 11)
def test_vehicle_file_unreadable(tmp_path, monkeypatch):
    """No read permission: an InputError naming the file, not a PermissionError.  The tests run
    as root, who reads anything, so ``open`` is made to refuse as it does for other users."""
    import vehicle.files

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")
    path = write(tmp_path, default_text())
    monkeypatch.setattr(vehicle.files, "open", refuse, raising=False)
    with pytest.raises(InputError, match=r"vehicle file '.*car\.toml' cannot be read \(Permission "
                                         r"denied\); check its permissions"):
        load(path)


@pytest.mark.parametrize("content, match", [
    (None, r"vehicle file '.*' is a directory; give the path of a vehicle TOML file"),
    (b"mass = 280\0\0\0", r"is a binary file \(it holds NUL bytes\)"),
    (b"# caf\xe9\n", r"is not UTF-8 text \(byte 0xe9 at offset 5\)"),
    (b"# " + b"x" * 1_000_001, r"has 1000003 bytes, more than the 1000000 bytes"),
    (b"x = " + b"[" * 5000 + b"]" * 5000, r"nested too deeply|not valid TOML"),
], ids=["directory", "binary", "not utf-8", "huge", "deeply nested"])
def test_vehicle_file_not_text(tmp_path, content, match):
    """Every way a path can fail to be a vehicle file is one InputError naming it."""
    path = tmp_path / "car.toml"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    with pytest.raises(InputError, match=match):
        load(path)


def test_deeply_nested_is_an_input_error(tmp_path):
    """tomllib recurses per nesting level: a RecursionError is turned into an InputError
    (provoked here with a low recursion limit and a few hundred nested arrays, which is what
    a pathological file does at the default limit on a smaller stack)."""
    import sys
    path = tmp_path / "car.toml"
    path.write_text("x = " + "[" * 400 + "]" * 400 + "\n")
    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(250)
    try:
        with pytest.raises(InputError, match=r"nested too deeply to be read"):
            load(path)
    finally:
        sys.setrecursionlimit(limit)


def test_integer_too_large_for_a_float(tmp_path):
    """``mass = 10**400`` overflows float(): an InputError with the value cut short."""
    with pytest.raises(InputError, match=r"chassis\.mass = 1000000000.*\.\.\. is not allowed"):
        load_with(tmp_path, "mass", "mass = 1" + "0" * 400)
    text = default_text().replace("lower_front  = [0.3050,", "lower_front  = [3" + "0" * 400
                                  + ",", 1)
    with pytest.raises(InputError, match=r"hardpoints\.front\.lower_front = \[3000"):
        load(write(tmp_path, text))


def test_tyre_override_not_a_number(tmp_path):
    text = default_text() + "\n[tyres.overrides]\nLMUY = 1" + "0" * 400 + "\n"
    with pytest.raises(InputError, match=r"tyres\.overrides\.LMUY = 1000.* is not a finite"):
        load(write(tmp_path, text))


# ------------------------------------------------------------- plausibility ranges (issue 11)
def test_every_number_has_a_range():
    """Every numeric key (and every hardpoint) has a hard and a soft range with a source, the
    soft inside the hard, and the hard inside the declared lo/hi where they overlap."""
    from vehicle.ranges import range_of
    for p in declared_params().values():
        if p.kind not in (float, list):
            continue
        rng = range_of(p.name, p.kind)
        assert rng is not None, f"{p.key} has no plausibility range in vehicle/ranges.py"
        assert rng.source.strip(), p.key
        assert rng.hard[0] <= rng.soft[0] <= rng.soft[1] <= rng.hard[1], p.key


def test_default_car_is_plausible():
    """The shipped car sits inside every soft range (no warning) and every value it derives
    from its files (tyre radius and stiffness, link stiffnesses) inside the hard ranges."""
    from vehicle.ranges import range_of
    spec = load()
    assert spec.warnings == []
    for p in spec.params.values():
        rng, value = range_of(p.name, p.kind), spec[p.name]
        if rng is None or value is None:
            continue
        for v in value if p.kind is list else [value]:
            assert rng.hard[0] <= v <= rng.hard[1], (p.key, v)


@pytest.mark.parametrize("key, line, match", [
    ("mass", "mass = 1e30", r"chassis\.mass = 1e\+30 kg is outside the range 50 \.\. 1000 kg"),
    ("yaw_inertia", "yaw_inertia = 1e30", r"chassis\.yaw_inertia = 1e\+30"),
    ("cg_height", "cg_height = 1e-30", r"chassis\.cg_height = 1e-30 m is outside the range "
                                       r"0\.05 \.\. 1 m"),
    ("spring_front", "spring_front = 1e-30", r"suspension\.spring_front = 1e-30 N/m"),
    ("motion_ratio_rear", "motion_ratio_rear = 1e30", r"motion_ratio_rear = 1e\+30"),
    ("caliper_piston_area_front", "caliper_piston_area_front = 1e30", r"caliper_piston_area"),
    ("pad_friction", "pad_friction = 1e-30", r"brakes\.pad_friction = 1e-30"),
    ("disc_radius_rear", "disc_radius_rear = 1e30", r"disc_radius_rear = 1e\+30"),
    ("shaft_outer_diameter", "shaft_outer_diameter = 1e30", r"shaft_outer_diameter"),
    ("c_factor", "c_factor = 1e-30", r"steering\.c_factor = 1e-30"),
    ("steering_wheel_max", "steering_wheel_max = 1e-30", r"driver\.steering_wheel_max"),
    ("gear_ratio", "gear_ratio = 1e30", r"powertrain\.gear_ratio = 1e\+30"),
], ids=lambda v: v if isinstance(v, str) and " " not in v and "\\" not in v else None)
def test_outside_hard_range_refused(tmp_path, key, line, match):
    """Magnitudes no FS car has are refused with the key, value, range and its source (the
    hard ranges of vehicle/ranges.py; 1e30 of a mass used to run IPOPT for minutes)."""
    with pytest.raises(InputError, match=match + r".*any Formula Student car has \(\["):
        load_with(tmp_path, key, line)


def test_hardpoint_outside_hard_range(tmp_path):
    text = default_text().replace("lower_front  = [0.3050,", "lower_front  = [1e30,", 1)
    with pytest.raises(InputError, match=r"hardpoints\.front\.lower_front = \[1e\+30.*outside "
                                         r"the range -2 \.\. 2 m"):
        load(write(tmp_path, text))


def test_soft_range_warns(tmp_path):
    """A value inside the hard but outside the soft range loads, with one warning naming the
    key, the value and the usual range (a 1.4 m wheelbase breaks FSAE V.1.2's 1525 mm)."""
    spec = load_with(tmp_path, "wheelbase", "wheelbase = 1.4")
    assert spec["wheelbase"] == 1.4
    assert len(spec.warnings) == 1
    assert re.search(r"chassis\.wheelbase = 1\.4 m is outside the usual range 1\.525 \.\. 2 m "
                     r"of Formula Student cars \(\[FSAE\]", spec.warnings[0])


def test_override_outside_hard_range_is_recorded():
    """with_values keeps the declared bounds but lets a test leave the hard range -- and says
    so in the warnings; changing the value back removes the warning."""
    spec = load()
    big = spec.with_values(motor_power_max=1e7)
    assert big["motor_power_max"] == 1e7
    assert any("motor_power_max" in w and "not a real car" in w for w in big.warnings)
    assert big.with_values(motor_power_max=1e5).warnings == []


@pytest.mark.parametrize("changes, match", [
    ({"width": "width = 1.0"}, r"chassis\.width = 1 m is less than the track \(1\.24 m\)"),
    ({"shaft_inner_diameter": "shaft_inner_diameter = 0.02"},
     r"shaft_inner_diameter = 0\.02 m is not less than compliance\.shaft_outer_diameter"),
], ids=["narrower than track", "shaft bore >= diameter"])
def test_cross_key_checks(tmp_path, changes, match):
    text = default_text()
    for key, line in changes.items():
        text = replace_line(text, key, line)
    with pytest.raises(InputError, match=match):
        load(write(tmp_path, text))


# ----------------------------------------------------------------- defaulted keys (issue 11)
DEFAULTED = ("ic_angle_front", "camber_gain_front", "camber_gain_rear", "ackermann", "toe_front",
             "toe_rear", "lambda_mu_x", "lambda_mu_y", "air_density", "differential")


def test_default_car_defaults():
    """The shipped file gives every key but the two documented as defaulted."""
    assert load().defaulted == ("chassis.speed_max", "powertrain.locking_coefficient")


@pytest.mark.parametrize("name", DEFAULTED)
def test_missing_defaulted_key_is_recorded(tmp_path, name):
    """The keys the issue found silently defaulted: still defaulted (their declared value, a
    documented neutral choice), now listed in spec.defaulted by their dotted key."""
    params = declared_params()
    spec = load_with(tmp_path, name, None)
    assert spec[name] == params[name].default
    assert params[name].key in spec.defaulted
    line = re.search(rf"^{name}\s*=.*$", DEFAULT_VEHICLE.read_text(), flags=re.M).group(0)
    assert "[defaulted" in line, f"default_car.toml does not document {name} as defaulted"


def test_required_keys_are_refused_when_missing(tmp_path):
    """A key without a default stops with its name (the rest of the required keys are the
    same code path: _collect)."""
    with pytest.raises(InputError, match=r"missing key suspension\.spring_front"):
        load_with(tmp_path, "spring_front", None)
