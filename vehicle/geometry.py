"""Suspension kinematics from the hardpoints, used by the model (issue 3, seed thesis §4.7).

With ``[effects] kinematics = true`` the corners of ``[hardpoints.front]`` / ``[hardpoints.rear]``
replace the typed-in suspension figures:

* the inclination angle and the steer angle of every wheel are the smooth fits of
  ``vehicle.kinematics.KinematicFit`` (3-point method) over wheel travel and rack travel, instead
  of a constant camber gain, a steering arm and an Ackermann fraction;
* the roll-centre heights and the side-view instant-centre angles of ``vehicle.load_transfer``
  are computed from the hardpoints instead of being typed in: from the exact paths of the
  upright's points in bump (``kinematic_paths``, virtual work: the contact patch's path for the
  roll centre and for braking; the wheel centre's for the inboard motor's traction), which the
  classic plane-trace constructions (``front_view``, ``side_view``) approximate -- well at the
  front, within ~12 % at the TUM rear corner, whose ball joints sit 30 mm behind the axle.

The right corners mirror the left: ``steer_r(z, x) = -steer_l(z, -x)``,
``camber_r(z, x) = camber_l(z, -x)``.  The static camber and toe of the vehicle file set the
design spin axis, so they are part of the fits.
"""

from __future__ import annotations

from vehicle.context import Context
from vehicle.kinematics import (HARDPOINTS, KinematicFit, check_corner, corner_from_values,
                                kinematic_paths)

NAME = "kinematics"
OPTIONAL = True
DEFAULT_ON = False
PARAMS: list = []
READS: tuple[str, ...] = ()
PROVIDES = ("kinematic_fits",)
TRAVEL_MAX = 0.04   # m, fitted wheel travel either way
RACK_MAX = 0.045    # m, fitted rack travel either way (the default rack reaches 0.040 m)


_PASSED: dict[tuple, dict | None] = {}   # corner inputs that passed -> their paths (if asked)
_PASSED_MAX = 64


def _corner_inputs(values: dict, axle: str) -> tuple:
    """Everything :func:`vehicle.kinematics.corner_from_values` reads, as a hashable key."""
    return (axle, values.get("tyre_radius"), values[f"camber_{axle}"], values[f"toe_{axle}"],
            tuple(tuple(float(c) for c in values[f"hp_{axle}_{pt}"]) for pt in HARDPOINTS))


def _checked_corner(values: dict, axle: str, where: str, paths: bool) -> dict | None:
    """:func:`vehicle.kinematics.check_corner` of one axle, and its kinematic paths if
    ``paths``; remembered for corners that passed, so that a copy of the car with another
    spring or aero value (a sweep case, a fit's candidate) is not checked over the whole
    travel again.  A corner that fails is checked (and its message raised) every time."""
    key = _corner_inputs(values, axle)
    if key not in _PASSED:
        check_corner(corner_from_values(values, axle), f"{where}: [hardpoints.{axle}]",
                     TRAVEL_MAX, RACK_MAX if axle == "front" else 0.0)
        if len(_PASSED) >= _PASSED_MAX:
            _PASSED.pop(next(iter(_PASSED)))
        _PASSED[key] = None
    if paths and _PASSED[key] is None:
        _PASSED[key] = kinematic_paths(corner_from_values(values, axle))
    return _PASSED[key]


def check(values: dict, where: str) -> None:
    """Check the hardpoints of both axles (:func:`vehicle.kinematics.check_corner`, whether
    kinematics is on or not: compliance uses them too); with kinematics on, replace the roll
    centres and instant-centre angles by those of the hardpoints."""
    for axle in ("front", "rear"):
        _checked_corner(values, axle, where, paths=False)
    if not values.get(NAME):
        return
    for axle in ("front", "rear"):
        paths = _checked_corner(values, axle, where, paths=True)
        values[f"roll_centre_{axle}"] = paths["roll_centre_height_path"]
        values[f"ic_angle_{axle}"] = paths["ic_angle_path"]
        if axle == "rear":
            values["ic_angle_rear_drive"] = paths["ic_angle_path_wheel_centre"]


def fits(ctx: Context) -> dict[str, KinematicFit]:
    """The kinematic fits of both axles (quantity ``kinematic_fits``: read by the caller)."""
    return ctx.get("kinematic_fits")


def steer(ctx: Context, w: str, travel, rack):
    """Steer angle of wheel ``w`` [rad, ISO 8855] at ``travel``, ``rack`` [m]."""
    fit = fits(ctx)["front" if w[0] == "f" else "rear"]
    rack = rack if w[0] == "f" else 0.0
    return fit.evaluate("steer", travel, rack) if w[1] == "l" else \
        -fit.evaluate("steer", travel, -rack)


def camber(ctx: Context, w: str, travel, rack):
    """Camber of wheel ``w`` [rad, negative: top towards the car] at ``travel``, ``rack``."""
    fit = fits(ctx)["front" if w[0] == "f" else "rear"]
    rack = rack if w[0] == "f" else 0.0
    return fit.evaluate("camber", travel, rack if w[1] == "l" else -rack)


def apply(ctx: Context) -> None:
    """Provide the fits of both axles (``None`` when the effect is off).

    Nothing is declared in the model: steering and suspension call :func:`steer` and
    :func:`camber`, which read the fits.
    """
    if not ctx.on(NAME):
        ctx.provide("kinematic_fits", None)
        return
    ctx.provide("kinematic_fits", {
        "front": KinematicFit(corner_from_values(ctx.values, "front"), TRAVEL_MAX, RACK_MAX),
        "rear": KinematicFit(corner_from_values(ctx.values, "rear"), TRAVEL_MAX, 0.0)})
