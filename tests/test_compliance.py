"""Compliance of links and steering inside the optimal control problem (issue 3)."""

from pathlib import Path

import pytest

from ocp.errors import InputError
from mintime.events.compare import comparison, solve_both
from mintime.events.run import run
from tracks.events import skidpad
from vehicle.links import LINKS
from vehicle.model import load

DATA = Path(__file__).parents[1] / "vehicle" / "data"
N = 40   # both cases on the same (coarse) mesh: the comparisons are relative


@pytest.fixture(scope="module")
def spec():
    return load()


@pytest.fixture(scope="module")
def both(spec):
    return solve_both(skidpad(), spec, intervals=N)


def test_very_stiff_links_give_the_rigid_solution(spec, both):
    """With every link and the steering shaft 1e6 times stiffer, the compliant model's
    skid-pad time equals the rigid one within 1e-4 relative (the issue's criterion): the
    deflections scale by 1e-6, so what remains is the solver's tolerance."""
    stiff = {f"k_{axle}_{link}": spec[f"k_{axle}_{link}"] * 1e6
             for axle in ("front", "rear") for link in LINKS}
    stiff["shaft_shear_modulus"] = spec["shaft_shear_modulus"] * 1e6
    result = run(skidpad(), spec.with_values(compliance=True, **stiff), intervals=N)
    assert result.elapsed_time == pytest.approx(both["rigid"].elapsed_time, rel=1e-4)
    assert abs(result.solution["theta_z_fl"]).max() < 1e-8


def test_compliant_car_is_slower_and_corners_less(both):
    """Elastic links steer the loaded front wheel out of the turn and tilt it: the compliant car
    is slower (by more than 0.01 %, the mesh-independent part of the difference) and its mean
    radial acceleration on the timed laps lower.  Measured at the default mesh: +0.06 % time,
    -0.12 % mean radial acceleration (thesis: +0.28 %, -0.33 % max)."""
    info = comparison(both)
    assert info["difference"]["elapsed_time_s"]["change_pct"] > 0.01
    assert info["difference"]["mean_radial_accel_g"]["change_pct"] < 0.0


def test_compliance_steers_the_outer_front_wheel_out_of_the_turn(both):
    """On the right-hand circle (a_y < 0) the outer front wheel is the left one; its lateral
    force (towards -y) rotates it to the left (theta_z > 0), i.e. towards the outside: the
    compliance understeer every FS engineer measures on the K&C rig."""
    sol = both["compliant"].solution
    seg = both["compliant"].event.timed[0]
    mask = (sol.s > seg.s_start) & (sol.s < seg.s_end)
    assert (sol["theta_z_fl"][mask] > 0).all()


def _vehicle(tmp_path, replace_from, replace_to):
    text = (DATA / "default_car.toml").read_text()
    text = text.replace('tyre_file = "fs_10in.tir"', f'tyre_file = "{DATA / "fs_10in.tir"}"')
    assert replace_from in text
    path = tmp_path / "car.toml"
    path.write_text(text.replace(replace_from, replace_to, 1))
    return path


@pytest.mark.parametrize("old, new, match", [
    ('lower_front = "cfrp_18mm"', 'lower_front = "balsa"', "links.front.lower_front"),
    ("wheel_centre = [0.0000, 0.6200, 0.0000]", "wheel_centre = [0.0000, 0.7000, 0.0000]",
     "does not match chassis.track_front"),
    ("tie_outer    = [0.0750, 0.5550, 0.0150]", "tie_outer    = [0.0600, 0.1920, -0.0100]",
     "zero length"),
    ("lower_outer  = [0.0000, 0.5540, -0.0880]", "lower_outer  = [0.0, 0.554]",
     "hardpoints.front.lower_outer"),
])
def test_bad_hardpoints_and_materials(tmp_path, old, new, match):
    """Each bad compliance input gets one message naming the key and what is wrong."""
    with pytest.raises(InputError, match=match):
        load(_vehicle(tmp_path, old, new))
