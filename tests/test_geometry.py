"""Hardpoint kinematics inside the vehicle model ([effects] kinematics)."""

import numpy as np
import pytest

from vehicle import geometry
from vehicle.kinematics import corner_from_values as corner
from vehicle.kinematics import KinematicFit, front_view, kinematic_paths, side_view
from vehicle.model import build_vehicle, load


@pytest.fixture(scope="module")
def spec():
    return load().with_values(kinematics=True)


def _outputs(model, values):
    """Model outputs at a state given by name (others zero), controls zero."""
    x = np.array([values.get(v.name, 0.0) for v in model.states])
    z = np.array([values.get(v.name, 0.0) for v in model.algebraics])
    out = model.outputs(x, np.zeros(len(model.controls)), z, model.parameter_values())
    return dict(zip(model.outputs.name_out(), [float(o) for o in out]))


def test_derived_suspension_figures(spec):
    """Roll centres and instant-centre angles are the hardpoints' -- the exact bump paths, which
    at the front agree with the plane-trace constructions (front_view / side_view) within 1 %
    -- not the typed-in values."""
    for axle in ("front", "rear"):
        c = corner(spec.values, axle)
        paths = kinematic_paths(c)
        assert spec[f"roll_centre_{axle}"] == pytest.approx(paths["roll_centre_height_path"])
        assert spec[f"ic_angle_{axle}"] == pytest.approx(paths["ic_angle_path"])
    front = corner(spec.values, "front")
    assert spec["roll_centre_front"] == pytest.approx(front_view(front)["roll_centre_height"],
                                                      rel=1e-2)
    assert spec["ic_angle_front"] == pytest.approx(side_view(front)["ic_angle"], rel=1e-2)
    assert spec["roll_centre_front"] != load()["roll_centre_front"]


def test_static_alignment_at_rest(spec):
    """Standing still (no travel, no roll, rack centred) every wheel has its static camber and
    toe: left gamma = -camber, right gamma = +camber; steer = -toe on the left, +toe on the right
    (ISO 8855), to the fit's tolerance (0.01 deg)."""
    out = _outputs(build_vehicle(spec), {})
    tol = np.radians(0.01)
    for axle, (l, r) in (("front", ("fl", "fr")), ("rear", ("rl", "rr"))):
        cam, toe = spec[f"camber_{axle}"], spec[f"toe_{axle}"]
        assert out[f"gamma_{l}"] == pytest.approx(-cam, abs=tol)
        assert out[f"gamma_{r}"] == pytest.approx(cam, abs=tol)
        assert out[f"delta_{l}"] == pytest.approx(-toe, abs=tol)
        assert out[f"delta_{r}"] == pytest.approx(toe, abs=tol)


def test_steering_and_mirror_symmetry(spec):
    """A left steer turns both front wheels left, the inner (left) one more with the TUM
    geometry's Ackermann; the right wheel's steer is the mirror of the left one's:
    steer_r(z, x) = -steer_l(z, -x) exactly (same fit)."""
    fit = KinematicFit(corner(spec.values, "front"), geometry.TRAVEL_MAX, geometry.RACK_MAX)
    x, z = 0.02, 0.01
    left = fit.evaluate("steer", z, x)
    right_mirror = -fit.evaluate("steer", z, -x)
    assert left > 0 and right_mirror > 0
    model = build_vehicle(spec)
    sw = x / spec["c_factor"]
    out = _outputs(model, {"delta_sw": sw})
    assert out["delta_fl"] > out["delta_fr"] > 0
    assert out["delta_fl"] == pytest.approx(fit.evaluate("steer", out["z_fl"], out["x_rack"]),
                                            abs=1e-12)
    assert out["delta_fr"] == pytest.approx(-fit.evaluate("steer", out["z_fr"], -out["x_rack"]),
                                            abs=1e-12)


# ---------------------------------------------------- hardpoint validity checks (issue 11)
from dataclasses import replace as _replace  # noqa: E402

from ocp.errors import InputError  # noqa: E402
from vehicle.kinematics import check_corner, default_corners, solve_pose  # noqa: E402

_FRONT = default_corners()["front"]
# a point on the line of the lower pivots A -> B, half of |B - A| beyond B: an exactly
# degenerate lower wishbone triangle
_ON_LOWER_AXIS = _FRONT.lower_front + 0.5 * (_FRONT.lower_front - _FRONT.lower_rear)


def _corner(**points):
    return _replace(_FRONT, **{k: np.array(v, dtype=float) for k, v in points.items()})


def test_template_corners_are_valid():
    """The TUM corners pass, and do assemble over the checked travel and rack (independently:
    solve_pose at the extremes gives the asked travel)."""
    for axle, c in default_corners().items():
        check_corner(c, axle)
        for travel in (-0.04, 0.04):
            pose = solve_pose(c, travel, 0.045 if axle == "front" else 0.0)
            assert pose.travel == travel


@pytest.mark.parametrize("points, match", [
    ({"upper_outer": _FRONT.lower_outer}, r"upper_outer \(z = -0\.088 m\) is not above "
                                         r"lower_outer.*upright is not held"),
    ({"tie_outer": _FRONT.tie_inner}, r"tie_inner and tie_outer coincide \(a tie rod of zero"),
    ({"upper_outer": [-0.008, 0.544, -0.2]}, r"upper_outer \(z = -0\.2 m\) is not above"),
    ({"lower_outer": [0.0, 0.1, -0.088]}, r"lower_outer \(y = 0\.1 m\) is not outboard of "
                                          r"lower_front and lower_rear"),
    ({"wheel_centre": [0.0, 0.1, 0.0]}, r"wheel_centre \(y = 0\.1 m\) is inside the chassis"),
    ({"lower_outer": _ON_LOWER_AXIS},
     r"lower_outer lies on the line of lower_front and lower_rear"),
    ({"upper_front": _FRONT.upper_rear}, r"upper_front and upper_rear coincide"),
    ({k: [0.0, 0.0, 0.0] for k in ("lower_front", "lower_rear", "lower_outer", "upper_front",
                                   "upper_rear", "upper_outer", "tie_inner", "tie_outer")},
     r"lower_front and lower_rear coincide"),
    ({"push_outer": _FRONT.push_inner}, r"push_inner and push_outer coincide"),
], ids=["coincident ball joints", "zero tie rod", "upper below lower", "outer inboard",
        "wheel inside", "collinear wishbone", "coincident pivots", "all zero", "zero push rod"])
def test_invalid_corner_names_the_points(points, match):
    """Each of the issue's degenerate corners is refused naming the points."""
    with pytest.raises(InputError, match=r"front is no valid double wishbone: .*" + match):
        check_corner(_corner(**points), "front")


def test_linkage_unsolvable_over_travel():
    """Upper pivots 30 mm inboard of the ball joint: F can rise at most 30 mm, C must rise ~40
    mm at full bump, so the spheres of eq. 28 miss (found by check_corner, with no static
    problem)."""
    bad = _corner(upper_front=[0.158, 0.514, 0.086], upper_rear=[-0.262, 0.514, 0.086])
    with pytest.raises(InputError, match=r"front: the linkage cannot be assembled at wheel "
                                         r"travel [-+]40 mm, rack \+0 mm .*spheres miss"):
        check_corner(bad, "front")


@pytest.mark.parametrize("kinematics", [False, True])
def test_vehicle_file_hardpoints_checked_either_way(tmp_path, kinematics):
    """A vehicle file whose front upper ball joint sits below the lower one is refused with
    kinematics on and off (compliance uses the hardpoints too)."""
    from vehicle.parameters import DEFAULT_VEHICLE
    tir = DEFAULT_VEHICLE.with_name("fs_10in.tir")
    text = DEFAULT_VEHICLE.read_text().replace('tyre_file = "fs_10in.tir"',
                                               f'tyre_file = "{tir.as_posix()}"')
    text = text.replace("upper_outer  = [-0.0080, 0.5440, 0.0860]",
                        "upper_outer  = [-0.0080, 0.5440, -0.2000]", 1)
    text = text.replace("kinematics = false", f"kinematics = {str(kinematics).lower()}", 1)
    (tmp_path / "car.toml").write_text(text)
    with pytest.raises(InputError, match=r"car\.toml': \[hardpoints\.front\] is no valid double "
                                         r"wishbone: upper_outer \(z = -0\.2 m\) is not above"):
        load(tmp_path / "car.toml")


def test_corner_check_remembered_only_when_passed(monkeypatch):
    """A copy of the car with a non-geometric value changed (a sweep case) does not check the
    corners over the whole travel again; changed hardpoints are checked, and a bad corner is
    refused every time it is given (the memo holds only corners that passed)."""
    from vehicle import kinematics
    calls = []
    real = kinematics.check_corner
    monkeypatch.setattr(geometry, "check_corner", lambda *a, **k: (calls.append(a[1]),
                                                                  real(*a, **k)))
    car = load()
    geometry._PASSED.clear()
    calls.clear()
    car.with_values(arb_front=12000.0)
    assert len(calls) == 2                        # both axles, once
    car.with_values(arb_front=15000.0, cla=3.0)
    assert len(calls) == 2
    moved = list(car["hp_front_upper_outer"])
    moved[2] += 0.005
    car.with_values(hp_front_upper_outer=moved)
    assert len(calls) == 3                        # the front, whose points moved
    moved[2] = -0.2
    for _ in range(2):
        with pytest.raises(InputError, match=r"upper_outer \(z = -0\.2 m\) is not above"):
            car.with_values(hp_front_upper_outer=moved)
    assert len(calls) == 5
