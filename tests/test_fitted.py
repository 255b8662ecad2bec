"""Writing a fitted value into the user's vehicle file (``mintime.fit.fitted``): the value lands in
its table, everything else -- comments, other keys, layout -- is as the user wrote it, and the
written file reads back as the same car with that value changed."""

import tomllib

import pytest

from ocp.errors import InputError
from mintime.fit.fitted import added_before, fitted_text, set_values
from vehicle import model as vm

TEXT = """# my car
[chassis]
mass = 280.0   # kg, with driver

[aero]
cda = 1.5
"""


def test_an_existing_key_is_replaced_keeping_its_comment():
    """The key's line gets the new value, keeps its trailing comment and gets the fit's comment
    above it; the other lines are unchanged."""
    out = set_values(TEXT, {("chassis", "mass"): 285.5}, "fitted: mass")
    assert tomllib.loads(out)["chassis"]["mass"] == 285.5
    assert "mass = 285.5   # kg, with driver" in out
    assert "# fitted: mass\nmass = 285.5" in out
    assert out.replace("# fitted: mass\n", "").replace("285.5", "280.0") == TEXT


def test_a_missing_key_and_a_missing_table_are_added():
    """A key the table lacks is added at the end of that table (not after the next table's
    header); a table the file lacks is appended."""
    out = set_values(TEXT, {("chassis", "izz"): 110.0, ("effects", "compliance"): True}, "fit")
    data = tomllib.loads(out)
    assert data["chassis"] == {"mass": 280.0, "izz": 110.0}
    assert data["aero"] == {"cda": 1.5}
    assert data["effects"] == {"compliance": True}


def test_the_default_car_written_with_a_fitted_value_is_the_same_car_but_that_value(tmp_path):
    """The shipped file with cla changed: loaded again, every value equals the original's except
    cla (a full-precision float: read back exactly), though written to another folder (the
    tyre file, relative to the default car's folder, is written as an absolute path)."""
    spec = vm.load(None)
    text = fitted_text(spec, {"cla": 2.1927497229196136}, "fitted by a test")
    path = tmp_path / "vehicle_fitted.toml"   # elsewhere: the tyre path is made absolute
    path.write_text(text)
    again = vm.load(path)
    assert again["cla"] == 2.1927497229196136
    changed = {k for k in spec.values if again.values[k] != spec.values[k]}
    assert changed == {"cla"}


def test_a_value_that_is_not_a_key_of_the_file_is_refused():
    """A name no key of the vehicle file has (a derived value) cannot be written."""
    spec = vm.load(None)
    with pytest.raises(InputError, match="not a key of the vehicle file"):
        fitted_text(spec, {"no_such_value": 1.0}, "x")


def test_earlier_rounds_of_add_are_read_back_from_the_comments(tmp_path):
    """The effects an earlier ``--add`` fitted, as the comments above their keys name them, each
    once (in the file's order) (a second round's file carries the first round's comment too); the
    tyre path made absolute gets a comment of its own, so it names no effect; the shipped car
    names none."""
    spec = vm.load(None)
    one = tmp_path / "one.toml"
    one.write_text(fitted_text(spec, {"electric_power_limit": 70e3},
                               "fitted by mintime correlate --add power_limit on a day"))
    two = tmp_path / "two.toml"
    two.write_text(fitted_text(vm.load(one), {"motor_inertia": 0.09, "electric_power_limit": 7e4},
                               "fitted by mintime correlate --add driveline_inertia on a day",
                               {"electric_power_limit": "fitted by mintime correlate --add "
                                                        "power_limit again, together with it"}))
    assert added_before(vm.load(one)) == ["power_limit"]
    assert added_before(vm.load(two)) == ["driveline_inertia", "power_limit"]   # file order
    assert "# path made absolute by mintime correlate" in one.read_text()
    assert added_before(spec) == []
