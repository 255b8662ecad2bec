"""Double-wishbone kinematics from hardpoints: the seed thesis' 3-point method (§4.7, eq. 28).

One LEFT corner of an axle is described by its hardpoints in the chassis frame (ISO 8855: x
forward, y left, z up; origin on the axle centre line at the design wheel-centre height, like the
TUM template data).  The corner has one degree of freedom in bump and one in steer:

* the lower ball joint ``C`` rotates about the lower arm's chassis axis ``A -> B`` by the angle
  ``theta`` (right-handed about the unit vector from ``A`` to ``B``; ``theta > 0`` lifts ``C`` on
  a left corner whose axis points forward);
* the upper ball joint ``F`` is the intersection of the three spheres centred on ``C``, ``D``,
  ``E`` with the design lengths ``|F-C|``, ``|F-D|``, ``|F-E|`` -- the thesis' eq. (28): "the
  unknown point from its known distances to three known points";
* the outer tie-rod (toe-link) point ``Q`` is the intersection of the spheres centred on ``C``,
  ``F`` and the inner tie-rod point moved by the rack, ``R + rack * y``;
* of the two roots of every sphere intersection, the one nearest the design point is taken;
* the upright is the rigid body through ``C``, ``F``, ``Q``: the wheel centre and the spin axis
  follow it by the rigid transform between the orthonormal frames built on ``C, F, Q`` at the
  design and at the new pose.

Wheel travel (bump positive) is the vertical displacement of the wheel centre relative to the
chassis *of the corner with the rack at zero*, at the same wishbone angle ``theta``: it is a
function of ``theta`` alone (what the spring sees).  At ``rack = 0`` it is exactly
``W_z - W_z,design``; with the rack moved the wheel centre rises or falls by the steering jacking
of the inclined steering axis, returned by the fit ``wheel_centre_dz``.  ``theta`` is found from the
travel with a scalar Newton iteration (:func:`_theta_for_travel`).

The wheel's orientation is its unit spin axis ``a``, pointing outboard (``+y`` for a left wheel
with zero camber and toe).  :func:`spin_axis_from` builds it from camber ``c`` and toe ``t``
(left wheel; camber negative with the top of the wheel towards the car centre, toe positive
toe-in): ``a = (sin t cos c, cos t cos c, -sin c)``, i.e. the rotation ``Rz(-t) Rx(-c)`` of
``(0, 1, 0)``; :func:`camber_toe` inverts it: ``c = -asin a_z``, ``t = atan2(a_x, a_y)``.  ISO 8855
inclination ``gamma = -c`` and steer angle ``delta = -t`` on the left wheel.  Camber and toe are
measured in the chassis frame (the road parallel to the chassis x-y plane).

Contact patch: the lowest point, along the chassis ``-z`` (the road normal), of the wheel's
mid-plane circle of radius ``wheel_radius`` (the loaded radius) about the wheel centre:
``P = W - R u`` with ``u = (z - (z.a) a) / |z - (z.a) a|``, the road normal projected into the
wheel plane.  For camber ``c`` and no toe this is ``P = W - R (0, sin c, cos c)``: a wheel with
negative camber has its contact patch ``R |sin c|`` outboard of the wheel centre and
``R (1 - cos c)`` higher.  Tyre lateral deflection and the tyre's section are not modelled.

Mirror symmetry gives the right corner: with the rack displacement ``rack`` (positive to the
left) the right wheel has ``camber_R(travel, rack) = camber_L(travel, -rack)``, the same for toe,
track change (outward positive: ``-y`` on the right) and the wheel centre's x and z; its ISO steer
angle is ``delta_R = +toe_R``.

Numpy only: this module precomputes; the CasADi vehicle model uses the smooth polynomial fits of
:class:`KinematicFit`, whose :meth:`KinematicFit.evaluate` takes floats, numpy arrays or CasADi
symbols.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from ocp.errors import InputError

_Z = np.array([0.0, 0.0, 1.0])
_Y = np.array([0.0, 1.0, 0.0])
_POINTS = ("lower_front", "lower_rear", "lower_outer", "upper_front", "upper_rear",
           "upper_outer", "tie_inner", "tie_outer", "wheel_centre")


def spin_axis_from(camber: float, toe: float) -> np.ndarray:
    """Unit spin axis of a LEFT wheel, outboard, from camber and toe [rad].

    Parameters
    ----------
    camber : float
        Camber angle [rad], negative with the top of the wheel towards the car centre.
    toe : float
        Toe angle [rad], positive toe-in (the front of the wheel towards the car centre).

    Returns
    -------
    numpy.ndarray
        ``(sin toe cos camber, cos toe cos camber, -sin camber)``.
    """
    return np.array([math.sin(toe) * math.cos(camber), math.cos(toe) * math.cos(camber),
                     -math.sin(camber)])


def camber_toe(axis: np.ndarray) -> tuple[float, float]:
    """Camber and toe [rad] of a LEFT wheel from its unit spin axis (inverse of spin_axis_from)."""
    return -math.asin(float(np.clip(axis[2], -1.0, 1.0))), math.atan2(axis[0], axis[1])


def contact_patch(centre: np.ndarray, axis: np.ndarray, radius: float) -> np.ndarray:
    """Lowest point of the wheel's mid-plane circle: ``W - R`` (road normal in the wheel plane).

    Parameters
    ----------
    centre : numpy.ndarray
        Wheel centre [m], shape (3,).
    axis : numpy.ndarray
        Unit spin axis, shape (3,).
    radius : float
        Loaded radius [m].
    """
    u = _Z - (_Z @ axis) * axis
    return centre - radius * u / np.linalg.norm(u)


def _vec(v: Any, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise InputError(f"hardpoint {name} must be 3 finite numbers [m], got {v!r}")
    return a


@dataclass(frozen=True)
class CornerGeometry:
    """Hardpoints of the LEFT double-wishbone corner of one axle [m], ISO 8855 chassis axes.

    Origin on the axle centre line at the design wheel-centre height.  Letters of the TUM
    template (shared/reference/fs-vehicle-figures.md) in brackets.

    Attributes
    ----------
    lower_front, lower_rear : numpy.ndarray
        Lower wishbone chassis pivots, front (B) and rear (A).
    lower_outer : numpy.ndarray
        Lower ball joint on the upright (C).
    upper_front, upper_rear : numpy.ndarray
        Upper wishbone chassis pivots, front (E) and rear (D).
    upper_outer : numpy.ndarray
        Upper ball joint on the upright (F).
    tie_inner, tie_outer : numpy.ndarray
        Tie rod / toe link: inner end at the rack or chassis (R), outer end on the upright (Q).
    wheel_centre : numpy.ndarray
        Wheel centre at the design position (W).
    wheel_radius : float
        Loaded tyre radius [m].
    spin_axis : numpy.ndarray
        Unit spin axis at the design position, outboard (static camber and toe:
        :func:`spin_axis_from`).  Default ``(0, 1, 0)``.
    push_inner, push_outer : numpy.ndarray or None
        Push/pull rod: rocker end (chassis side) and outer end, optional.
    push_body : str
        The body that carries ``push_outer``: ``'lower'``, ``'upper'`` wishbone or ``'upright'``.
    axle : str
        ``'front'`` or ``'rear'``: which way the car's centre lies, for the sign of the side-view
        instant-centre angle (positive: anti-dive at the front, anti-squat / anti-lift at the rear).
    """

    lower_front: np.ndarray
    lower_rear: np.ndarray
    lower_outer: np.ndarray
    upper_front: np.ndarray
    upper_rear: np.ndarray
    upper_outer: np.ndarray
    tie_inner: np.ndarray
    tie_outer: np.ndarray
    wheel_centre: np.ndarray
    wheel_radius: float
    spin_axis: np.ndarray = field(default_factory=lambda: _Y.copy())
    push_inner: np.ndarray | None = None
    push_outer: np.ndarray | None = None
    push_body: str = "lower"
    axle: str = "front"

    def __post_init__(self) -> None:
        for name in _POINTS:
            object.__setattr__(self, name, _vec(getattr(self, name), name))
        for name in ("push_inner", "push_outer"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _vec(getattr(self, name), name))
        if (self.push_inner is None) != (self.push_outer is None):
            raise InputError("give both push_inner and push_outer, or neither")
        axis = _vec(self.spin_axis, "spin_axis")
        if abs(np.linalg.norm(axis) - 1.0) > 1e-9:
            raise InputError(f"spin_axis must be a unit vector, got |a| = "
                             f"{np.linalg.norm(axis):.12g}")
        object.__setattr__(self, "spin_axis", axis)
        if not self.wheel_radius > 0:
            raise InputError(f"wheel_radius must be > 0 m, got {self.wheel_radius!r}")
        if self.push_body not in ("lower", "upper", "upright"):
            raise InputError(f"push_body must be 'lower', 'upper' or 'upright', "
                             f"got {self.push_body!r}")
        if self.axle not in ("front", "rear"):
            raise InputError(f"axle must be 'front' or 'rear', got {self.axle!r}")

    def contact_patch(self) -> np.ndarray:
        """Contact patch at the design position [m]."""
        return contact_patch(self.wheel_centre, self.spin_axis, self.wheel_radius)


# TUM template hardpoints (SimonFrankTUM/AdvancedDualTrackModel, MATLAB/vehicles/
# Formula_Student.m, BSD-3-Clause, as quoted in shared/reference/fs-vehicle-figures.md).
_TUM = {
    "front": dict(lower_rear=(-0.136, 0.187, -0.084), lower_front=(0.305, 0.028, -0.097),
                  lower_outer=(0.000, 0.554, -0.088), upper_rear=(-0.262, 0.240, 0.020),
                  upper_front=(0.158, 0.236, 0.069), upper_outer=(-0.008, 0.544, 0.086),
                  tie_inner=(0.060, 0.192, -0.010), tie_outer=(0.075, 0.555, 0.015)),
    "rear": dict(lower_rear=(-0.032, 0.176, -0.101), lower_front=(0.160, 0.176, -0.089),
                 lower_outer=(-0.028, 0.507, -0.083), upper_rear=(-0.150, 0.180, 0.012),
                 upper_front=(0.160, 0.180, 0.002), upper_outer=(-0.036, 0.452, 0.067),
                 tie_inner=(-0.109, 0.178, -0.030), tie_outer=(-0.088, 0.515, 0.014)),
}
_TUM_HALF_TRACK = {"front": 1.24 / 2, "rear": 1.15 / 2}
_TUM_STATIC = {"front": (math.radians(-1.0), math.radians(-0.2)),   # camber, toe [rad]
               "rear": (math.radians(-1.0), math.radians(0.5))}
# [chosen] push rods: outer end on the lower wishbone 10 % of the way from C to the middle of the
# chassis pivots, 15 mm above the arm; rocker end 0.30 m inboard and 0.25 m higher.
_PUSH_ALONG, _PUSH_UP, _ROCKER = 0.10, 0.015, np.array([0.0, -0.30, 0.25])


def _push_points(points: dict) -> tuple[np.ndarray, np.ndarray]:
    c = np.array(points["lower_outer"])
    mid = 0.5 * (np.array(points["lower_front"]) + np.array(points["lower_rear"]))
    outer = c + _PUSH_ALONG * (mid - c) + _PUSH_UP * _Z
    return outer + _ROCKER, outer


def default_corners(wheel_radius: float = 0.196) -> dict[str, CornerGeometry]:
    """The TUM template's front and rear left corners.

    The hardpoints are the TUM ones unchanged; the wheel centre is put at ``(0, t/2, 0)`` with
    the TUM half-tracks 0.620 m / 0.575 m (not the mintime default car's 1.22 / 1.18 m tracks:
    moving the wheel without moving the upright points would invent an offset that the template
    does not have).  Static camber and toe are the TUM ones (front -1.0 deg / -0.2 deg, rear
    -1.0 deg / +0.5 deg).  The push-rod points are chosen (no source gives them): the outer end
    on the lower wishbone near ``C``, the rocker end 0.30 m inboard and 0.25 m up.  Override any
    of it with :func:`dataclasses.replace`.

    Parameters
    ----------
    wheel_radius : float
        Loaded radius [m] (default 0.196 m: the 10-inch tyre's 0.2032 m unloaded radius less
        about 7 mm of deflection).
    """
    corners = {}
    for axle, pts in _TUM.items():
        inner, outer = _push_points(pts)
        corners[axle] = CornerGeometry(
            **{k: np.array(v) for k, v in pts.items()},
            wheel_centre=np.array([0.0, _TUM_HALF_TRACK[axle], 0.0]), wheel_radius=wheel_radius,
            spin_axis=spin_axis_from(*_TUM_STATIC[axle]), push_inner=inner, push_outer=outer,
            push_body="lower", axle=axle)
    return corners


HARDPOINTS = ("lower_front", "lower_rear", "lower_outer", "upper_front", "upper_rear",
              "upper_outer", "tie_inner", "tie_outer", "push_inner", "push_outer",
              "wheel_centre")   # the keys of a vehicle file's [hardpoints.<axle>] table


def corner_from_values(values: dict, axle: str) -> CornerGeometry:
    """The left corner of ``axle`` from validated vehicle values (``hp_<axle>_<point>`` [m],
    ``camber_<axle>`` and ``toe_<axle>`` [rad], ``tyre_radius`` [m])."""
    base = default_corners(values.get("tyre_radius") or 0.196)[axle]
    pts = {pt: np.array(values[f"hp_{axle}_{pt}"]) for pt in HARDPOINTS}
    spin = spin_axis_from(values[f"camber_{axle}"], values[f"toe_{axle}"])
    return replace(base, **pts, spin_axis=spin)


# ---------------------------------------------------------------------------- validity checks

MIN_LINK = 0.02      # m: a link or wishbone leg shorter than 20 mm is no link (FS: 0.15-0.45 m)
MIN_SPREAD = 0.02    # m: pivots, ball joints closer than this are one point (FS: >= 0.1 m)
MIN_HEIGHT = 0.02    # m: distance of a ball joint from its wishbone's pivot axis, of the upright


def _distance_to_line(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Distance of ``p`` from the line through ``a``, ``b`` (``|a - b| > 0``)."""
    return float(np.linalg.norm(np.cross(p - a, b - a)) / np.linalg.norm(b - a))


def _corner_problems(c: CornerGeometry) -> list[str]:
    """What makes ``c`` no valid double wishbone (empty if it is one), naming the points."""
    problems = []
    for arm in ("lower", "upper"):
        front, rear, outer = (getattr(c, f"{arm}_{k}") for k in ("front", "rear", "outer"))
        if np.linalg.norm(front - rear) < MIN_SPREAD:
            problems.append(f"{arm}_front and {arm}_rear coincide (the {arm} wishbone has no "
                            f"pivot axis)")
        elif _distance_to_line(outer, front, rear) < MIN_HEIGHT:
            problems.append(f"{arm}_outer lies on the line of {arm}_front and {arm}_rear (the "
                            f"{arm} wishbone is a degenerate triangle)")
        if not outer[1] > max(front[1], rear[1]) + MIN_SPREAD / 2:
            problems.append(f"{arm}_outer (y = {outer[1]:g} m) is not outboard of {arm}_front and"
                            f" {arm}_rear (y = {front[1]:g}, {rear[1]:g} m)")
    if not c.upper_outer[2] > c.lower_outer[2] + MIN_HEIGHT:
        problems.append(f"upper_outer (z = {c.upper_outer[2]:g} m) is not above lower_outer "
                        f"(z = {c.lower_outer[2]:g} m)")
    if np.linalg.norm(c.tie_outer - c.tie_inner) < MIN_LINK:
        problems.append("tie_inner and tie_outer coincide (a tie rod of zero length)")
    elif not c.tie_outer[1] > c.tie_inner[1]:
        problems.append(f"tie_outer (y = {c.tie_outer[1]:g} m) is not outboard of tie_inner "
                        f"(y = {c.tie_inner[1]:g} m)")
    upright = (c.lower_outer, c.upper_outer, c.tie_outer)
    if min(np.linalg.norm(upright[i] - upright[j]) for i, j in ((0, 1), (0, 2), (1, 2))) \
            < MIN_SPREAD or _distance_to_line(c.tie_outer, c.lower_outer, c.upper_outer) \
            < MIN_HEIGHT / 2:
        problems.append("lower_outer, upper_outer and tie_outer are (nearly) on one line or "
                        "coincide: the upright is not held")
    inner_y = max(c.lower_front[1], c.lower_rear[1], c.upper_front[1], c.upper_rear[1])
    if not c.wheel_centre[1] > inner_y:
        problems.append(f"wheel_centre (y = {c.wheel_centre[1]:g} m) is inside the chassis "
                        f"pivots (y up to {inner_y:g} m)")
    if c.push_inner is not None and np.linalg.norm(c.push_outer - c.push_inner) < MIN_LINK:
        problems.append("push_inner and push_outer coincide (a push rod of zero length)")
    return problems


def check_corner(corner: CornerGeometry, where: str, travel_max: float = 0.04,
                 rack_max: float = 0.045) -> None:
    """InputError unless ``corner`` is a valid double wishbone over its whole travel.

    Static checks (:func:`_corner_problems`, thresholds :data:`MIN_LINK`, :data:`MIN_SPREAD`,
    :data:`MIN_HEIGHT`: millimetre-scale, far below any FS corner): non-degenerate wishbone
    triangles, ball joints outboard of their pivots, the upper ball joint above the lower, a tie
    rod of non-zero length outboard of its inner end, an upright held by three distinct
    non-collinear points, the wheel centre outboard of the chassis pivots.  Then the linkage
    must assemble (the 3-point method, thesis eq. 28) at full bump and rebound,
    +-``travel_max``, with the rack at 0 and, for a front corner, at +-``rack_max`` (the
    extremes: the spheres of eq. 28 part first there; the design pose assembles by
    construction).

    Parameters
    ----------
    corner : CornerGeometry
        The left corner.
    where : str
        Prefix of the message (``"vehicle file 'car.toml': [hardpoints.front]"``).
    """
    problems = _corner_problems(corner)
    if problems:
        raise InputError(f"{where} is no valid double wishbone: {'; '.join(problems)}; fix "
                         f"these hardpoints")
    racks = (0.0, -rack_max, rack_max) if corner.axle == "front" and rack_max > 0 else (0.0,)
    with np.errstate(all="raise"):
        for travel in (-travel_max, travel_max):
            for rack in racks:
                try:
                    pose = solve_pose(corner, float(travel), rack)
                    ok = np.all(np.isfinite(pose.wheel_centre)) and np.all(
                        np.isfinite(pose.spin_axis))
                except (InputError, FloatingPointError, ZeroDivisionError, ValueError,
                        np.linalg.LinAlgError) as exc:
                    ok, why = False, str(exc)
                else:
                    why = "a non-finite pose"
                if not ok:
                    raise InputError(f"{where}: the linkage cannot be assembled at wheel travel "
                                     f"{travel * 1000:+.0f} mm, rack {rack * 1000:+.0f} mm "
                                     f"({why}); the wishbones, upright points and tie rod "
                                     f"(lower_*, upper_*, tie_*) do not fit together over the "
                                     f"travel: fix these hardpoints")


# ---------------------------------------------------------------------------- 3-point method

def sphere_intersection(centres: tuple, radii: tuple, near: np.ndarray) -> np.ndarray:
    """The point at the given distances from three points (thesis eq. 28), root nearest ``near``.

    Parameters
    ----------
    centres : tuple of numpy.ndarray
        Three sphere centres [m], not on one line.
    radii : tuple of float
        The three distances [m].
    near : numpy.ndarray
        Of the two mirror-image roots, the one nearest this point is returned.

    Raises
    ------
    ocp.errors.InputError
        If the spheres do not meet (the linkage cannot be assembled).
    """
    p1, p2, p3 = centres
    r1, r2, r3 = radii
    d = np.linalg.norm(p2 - p1)
    ex = (p2 - p1) / d
    i = ex @ (p3 - p1)
    ey = p3 - p1 - i * ex
    j = np.linalg.norm(ey)
    ey = ey / j
    ez = np.cross(ex, ey)
    x = (r1**2 - r2**2 + d**2) / (2 * d)
    y = (r1**2 - r3**2 + i**2 + j**2) / (2 * j) - i * x / j
    z2 = r1**2 - x**2 - y**2
    if z2 < 0:
        raise InputError(f"the linkage cannot be assembled: spheres miss by {-z2:.3g} m^2")
    base = p1 + x * ex + y * ey
    z = math.sqrt(z2) * ez
    return base + z if np.linalg.norm(base + z - near) <= np.linalg.norm(base - z - near) \
        else base - z


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues' rotation of ``v`` about the unit ``axis`` by ``angle`` [rad]."""
    c, s = math.cos(angle), math.sin(angle)
    return v * c + np.cross(axis, v) * s + axis * (axis @ v) * (1 - c)


def _frame(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
    """Orthonormal frame (columns) on three points: e1 along p0->p1, e2 towards p2."""
    e1 = (p1 - p0) / np.linalg.norm(p1 - p0)
    e2 = p2 - p0 - ((p2 - p0) @ e1) * e1
    e2 = e2 / np.linalg.norm(e2)
    return np.column_stack((e1, e2, np.cross(e1, e2)))


def _rigid(old: tuple, new: tuple) -> tuple[np.ndarray, np.ndarray]:
    """Rotation and the origin pair ``(R, o_old, o_new)`` mapping three points onto three."""
    rot = _frame(*new) @ _frame(*old).T
    return rot, old[0], new[0]


def _lengths(c: CornerGeometry) -> dict[str, float]:
    n = np.linalg.norm
    return {"FC": n(c.upper_outer - c.lower_outer), "FD": n(c.upper_outer - c.upper_rear),
            "FE": n(c.upper_outer - c.upper_front), "QC": n(c.tie_outer - c.lower_outer),
            "QF": n(c.tie_outer - c.upper_outer), "QR": n(c.tie_outer - c.tie_inner)}


def _links(c: CornerGeometry, theta: float, rack: float) -> tuple:
    """Ball joints C, F, outer tie point Q and moved inner tie point R' at ``theta``, ``rack``."""
    ln = _lengths(c)
    axis = (c.lower_front - c.lower_rear) / np.linalg.norm(c.lower_front - c.lower_rear)
    lc = c.lower_rear + _rotate(c.lower_outer - c.lower_rear, axis, theta)
    uf = sphere_intersection((lc, c.upper_rear, c.upper_front), (ln["FC"], ln["FD"], ln["FE"]),
                             c.upper_outer)
    r = c.tie_inner + rack * _Y
    q = sphere_intersection((lc, uf, r), (ln["QC"], ln["QF"], ln["QR"]), c.tie_outer)
    return lc, uf, q, r


def _wheel(c: CornerGeometry, theta: float, rack: float) -> tuple:
    """Wheel centre, spin axis, links (C, F, Q, R') and upright rotation at ``theta``, ``rack``."""
    links = _links(c, theta, rack)
    rot, o_old, o_new = _rigid((c.lower_outer, c.upper_outer, c.tie_outer), links[:3])
    return o_new + rot @ (c.wheel_centre - o_old), rot @ c.spin_axis, links, rot


def _theta_for_travel(c: CornerGeometry, travel: float, tol: float = 1e-14,
                      max_iter: int = 50) -> float:
    """Lower-arm angle [rad] that gives the wheel-centre travel [m] at zero rack (Newton)."""
    def residual(th: float) -> float:
        return _wheel(c, th, 0.0)[0][2] - c.wheel_centre[2] - travel

    lever = np.linalg.norm(np.cross(c.wheel_centre - c.lower_rear,
                                    c.lower_front - c.lower_rear)) \
        / np.linalg.norm(c.lower_front - c.lower_rear)
    theta, h = travel / lever, 1e-7
    for _ in range(max_iter):
        f = residual(theta)
        if abs(f) <= tol:
            return theta
        slope = (residual(theta + h) - residual(theta - h)) / (2 * h)
        step = f / slope
        theta -= step
        if abs(step) < 1e-15:
            return theta
    raise InputError(f"no wishbone angle gives a wheel travel of {travel:g} m "
                     f"(Newton residual {f:.3g} m after {max_iter} iterations)")


# ---------------------------------------------------------------------------- poses

@dataclass(frozen=True)
class Pose:
    """The corner at one wheel travel and rack displacement (points [m], angles [rad]).

    Attributes
    ----------
    travel, rack : float
        The requested wheel travel (bump positive) and rack displacement (positive to +y).
    theta : float
        Lower-arm rotation about ``A -> B`` [rad].
    lower_outer, upper_outer, tie_outer, tie_inner : numpy.ndarray
        Ball joints C and F, outer tie-rod point Q and the moved inner tie-rod point R'.
    wheel_centre, spin_axis, contact_patch : numpy.ndarray
        Wheel centre, unit spin axis (outboard) and contact patch (module docstring).
    camber, toe : float
        Left-wheel camber (negative: top towards the car) and toe (positive toe-in); ISO 8855
        inclination ``-camber`` and steer angle ``-toe``.
    track_change : float
        ``y`` of the contact patch minus its design value (outboard positive on a left wheel).
    kpi, caster : float
        Steering axis C -> F: kingpin inclination (positive: top inboard) in the y-z plane and
        caster (positive: top rearward) in the x-z plane.
    scrub_radius : float
        ``y`` of the contact patch minus ``y`` where the steering axis meets the ground plane
        through the contact patch (positive: axis meets the ground inboard).
    mechanical_trail : float
        ``x`` of that ground point minus ``x`` of the contact patch (positive: ahead).
    push_outer : numpy.ndarray or None
        Outer end of the push/pull rod, moved with its body.
    push_rod_length : float or None
        Distance between the rocker end (fixed here: the rocker is not solved) and the outer end.
    rotation : numpy.ndarray
        Rotation (3, 3) of the upright from its design attitude (see :meth:`upright_point`).
    """

    travel: float
    rack: float
    theta: float
    lower_outer: np.ndarray
    upper_outer: np.ndarray
    tie_outer: np.ndarray
    tie_inner: np.ndarray
    wheel_centre: np.ndarray
    spin_axis: np.ndarray
    contact_patch: np.ndarray
    camber: float
    toe: float
    track_change: float
    kpi: float
    caster: float
    scrub_radius: float
    mechanical_trail: float
    push_outer: np.ndarray | None = None
    push_rod_length: float | None = None
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))

    def upright_point(self, corner: CornerGeometry, point: np.ndarray) -> np.ndarray:
        """Where a point fixed to the upright, at ``point`` in the design pose, is now [m]."""
        return self.lower_outer + self.rotation @ (np.asarray(point, float) - corner.lower_outer)


def steering_axis(lower: np.ndarray, upper: np.ndarray, patch: np.ndarray) -> dict[str, float]:
    """KPI, caster [rad], scrub radius and mechanical trail [m] of the axis lower -> upper.

    See :class:`Pose` for the signs (left corner).
    """
    k = (upper - lower) / np.linalg.norm(upper - lower)
    ground = lower + (patch[2] - lower[2]) / k[2] * k
    return {"kpi": math.atan2(-k[1], k[2]), "caster": math.atan2(-k[0], k[2]),
            "scrub_radius": patch[1] - ground[1], "mechanical_trail": ground[0] - patch[0]}


def _push(c: CornerGeometry, theta: float, links: tuple) -> tuple:
    """Outer push-rod point and push-rod length at the pose (None without push-rod points)."""
    if c.push_outer is None:
        return None, None
    if c.push_body == "lower":
        axis = (c.lower_front - c.lower_rear) / np.linalg.norm(c.lower_front - c.lower_rear)
        p = c.lower_rear + _rotate(c.push_outer - c.lower_rear, axis, theta)
    else:
        old = (c.upper_rear, c.upper_front, c.upper_outer) if c.push_body == "upper" \
            else (c.lower_outer, c.upper_outer, c.tie_outer)
        new = (c.upper_rear, c.upper_front, links[1]) if c.push_body == "upper" else links[:3]
        rot, o_old, o_new = _rigid(old, new)
        p = o_new + rot @ (c.push_outer - o_old)
    return p, float(np.linalg.norm(p - c.push_inner))


def solve_pose(corner: CornerGeometry, travel: float, rack: float = 0.0) -> Pose:
    """The corner at wheel travel ``travel`` [m] and rack displacement ``rack`` [m].

    Parameters
    ----------
    corner : CornerGeometry
        The left corner.
    travel : float
        Wheel travel, bump positive (module docstring: at the same wishbone angle, the
        wheel-centre rise of the corner with zero rack).
    rack : float
        Rack displacement, positive towards +y (left).

    Raises
    ------
    ocp.errors.InputError
        If the linkage cannot be assembled or the travel is not reached.
    """
    return _pose(corner, _theta_for_travel(corner, float(travel)), travel, rack)


def _pose(corner: CornerGeometry, theta: float, travel: float, rack: float) -> Pose:
    """The pose at the lower-arm angle ``theta`` (which gives ``travel``) and ``rack``."""
    centre, axis, links, rot = _wheel(corner, theta, float(rack))
    axis = axis / np.linalg.norm(axis)
    patch = contact_patch(centre, axis, corner.wheel_radius)
    camber, toe = camber_toe(axis)
    push_outer, push_len = _push(corner, theta, links)
    return Pose(travel=float(travel), rack=float(rack), theta=theta, lower_outer=links[0],
                upper_outer=links[1], tie_outer=links[2], tie_inner=links[3],
                wheel_centre=centre, spin_axis=axis, contact_patch=patch, camber=camber, toe=toe,
                track_change=patch[1] - corner.contact_patch()[1],
                **steering_axis(links[0], links[1], patch), push_outer=push_outer,
                push_rod_length=push_len, rotation=rot)


# ---------------------------------------------------------------------------- smooth fits

FIT_NAMES = ("camber", "toe", "track_change", "wheel_centre_dx", "wheel_centre_dz")
ANGLE_TOL = math.radians(0.01)     # rad: 0.01 deg, the criterion for angles
LENGTH_TOL = 1e-4                  # m: 0.1 mm, the criterion for lengths


def _grid_values(corner: CornerGeometry, travels: np.ndarray, racks: np.ndarray) -> dict:
    """Fitted quantities on the grid ``travels x racks`` (arrays of shape (nt, nr))."""
    out = {k: np.empty((travels.size, racks.size)) for k in FIT_NAMES}
    for i, t in enumerate(travels):
        theta = _theta_for_travel(corner, float(t))
        for j, r in enumerate(racks):
            p = _pose(corner, theta, t, r)
            d = p.wheel_centre - corner.wheel_centre
            for k, v in zip(FIT_NAMES, (p.camber, p.toe, p.track_change, d[0], d[2])):
                out[k][i, j] = v
    return out


def _horner(coef: np.ndarray, s: Any, r: Any) -> Any:
    """``sum_ij coef[i, j] s^i r^j`` with + and * only (floats, numpy arrays, CasADi symbols)."""
    def row(c: np.ndarray) -> Any:
        acc = float(c[-1])
        for cj in c[-2::-1]:
            acc = acc * r + float(cj)
        return acc

    acc = row(coef[-1])
    for ci in coef[-2::-1]:
        acc = acc * s + row(ci)
    return acc


class KinematicFit:
    """Bivariate least-squares polynomials of the corner's kinematics over travel and rack.

    ``q(travel, rack) = sum_{i+j<=n} c_ij s^i r^j`` with ``s = travel / travel_max`` and
    ``r = rack / rack_max`` (``r = 0`` when ``rack_max = 0``: a rear corner, fitted in travel
    only), fitted on a Chebyshev grid of ``n_fit`` x ``n_fit`` exact poses (:func:`solve_pose`).
    For each quantity the total degree ``n`` is the smallest (up to ``max_degree``) whose largest
    error on a uniform ``n_check`` x ``n_check`` grid, which includes the range's edges, is below
    half the tolerance (0.01 deg for angles, 0.1 mm for lengths): the factor 2 keeps the error
    between the check points below the tolerance itself.

    Quantities (:data:`FIT_NAMES`, left corner, SI): ``camber``, ``toe`` [rad], ``track_change``,
    ``wheel_centre_dx``, ``wheel_centre_dz`` [m] (wheel-centre displacement from design); and
    ``steer`` = ``-toe`` (ISO 8855 steer angle of the left wheel).

    Attributes
    ----------
    degree : dict[str, int]
        The chosen total degree of each quantity.
    max_error : dict[str, float]
        Its largest error on the check grid [rad or m].
    tolerance : dict[str, float]
        The tolerance it was fitted to.
    """

    def __init__(self, corner: CornerGeometry, travel_max: float = 0.03, rack_max: float = 0.04,
                 n_fit: int = 17, n_check: int = 41, max_degree: int = 12) -> None:
        if not travel_max > 0 or rack_max < 0:
            raise InputError(f"need travel_max > 0 and rack_max >= 0, got {travel_max!r}, "
                             f"{rack_max!r}")
        self.corner, self.travel_max, self.rack_max = corner, float(travel_max), float(rack_max)
        node = np.cos(np.pi * (np.arange(n_fit) + 0.5) / n_fit)[::-1]
        check = np.linspace(-1.0, 1.0, n_check)
        rn = (node, check) if rack_max > 0 else (np.zeros(1), np.zeros(1))
        fit = _grid_values(corner, node * travel_max, rn[0] * rack_max)
        ref = _grid_values(corner, check * travel_max, rn[1] * rack_max)
        self.coef, self.degree, self.max_error, self.tolerance = {}, {}, {}, {}
        for name in FIT_NAMES:
            tol = ANGLE_TOL if name in ("camber", "toe") else LENGTH_TOL
            self.tolerance[name] = tol
            for n in range(1, max_degree + 1):
                coef = self._lstsq(node, rn[0], fit[name], n)
                err = float(np.max(np.abs(_horner(coef, check[:, None], rn[1][None, :])
                                          - ref[name])))
                if err < 0.5 * tol:
                    break
            self.coef[name], self.degree[name], self.max_error[name] = coef, n, err

    def _lstsq(self, s: np.ndarray, r: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
        """Coefficients ``c[i, j]`` (zero where ``i + j > n``, or ``j > 0`` without rack)."""
        jmax = n if self.rack_max > 0 else 0
        terms = [(i, j) for i in range(n + 1) for j in range(min(n - i, jmax) + 1)]
        ss, rr = np.meshgrid(s, r, indexing="ij")
        a = np.column_stack([(ss**i * rr**j).ravel() for i, j in terms])
        c, *_ = np.linalg.lstsq(a, values.ravel(), rcond=None)
        coef = np.zeros((n + 1, n + 1))
        for (i, j), v in zip(terms, c):
            coef[i, j] = v
        return coef

    def _coef(self, name: str) -> tuple[np.ndarray, float]:
        if name == "steer":
            return self.coef["toe"], -1.0
        if name not in self.coef:
            raise KeyError(f"no fit named {name!r}; there are {', '.join(FIT_NAMES)}, steer")
        return self.coef[name], 1.0

    def _scaled(self, travel: Any, rack: Any) -> tuple[Any, Any]:
        s = travel * (1.0 / self.travel_max)
        r = rack * (1.0 / self.rack_max) if self.rack_max > 0 else 0.0 * rack
        return s, r

    def evaluate(self, name: str, travel: Any, rack: Any = 0.0) -> Any:
        """The fitted quantity ``name`` at ``travel``, ``rack`` [m].

        Works on floats, numpy arrays (broadcast) and CasADi SX/MX/DM (only + and *).
        """
        coef, sign = self._coef(name)
        s, r = self._scaled(travel, rack)
        return sign * _horner(coef, s, r)

    def derivative(self, name: str, travel: Any, rack: Any = 0.0, wrt: str = "travel") -> Any:
        """Partial derivative of the fit w.r.t. ``'travel'`` or ``'rack'`` [unit/m]."""
        coef, sign = self._coef(name)
        s, r = self._scaled(travel, rack)
        if wrt == "travel":
            d = (coef * np.arange(coef.shape[0])[:, None])[1:] / self.travel_max
            d = np.vstack((d, np.zeros((1, coef.shape[1]))))
        elif wrt == "rack":
            if self.rack_max == 0:
                return 0.0 * s
            d = (coef * np.arange(coef.shape[1])[None, :])[:, 1:] / self.rack_max
            d = np.hstack((d, np.zeros((coef.shape[0], 1))))
        else:
            raise InputError(f"wrt must be 'travel' or 'rack', got {wrt!r}")
        return sign * _horner(d, s, r)


# ---------------------------------------------------------------------------- instant centres

def _plane_line(p0: np.ndarray, p1: np.ndarray, p2: np.ndarray, axis: int,
                value: float) -> np.ndarray:
    """Homogeneous 2-D line where the plane through three points meets ``x[axis] = value``.

    The 2-D coordinates are the two remaining components in order (y, z or x, z).
    """
    n = np.cross(p1 - p0, p2 - p0)
    keep = [k for k in range(3) if k != axis]
    return np.array([n[keep[0]], n[keep[1]], n[axis] * value - n @ p0])


def _ic(c: CornerGeometry, axis: int, value: float) -> np.ndarray:
    """Homogeneous intersection of the two wishbone planes' traces in the plane x[axis]=value."""
    lower = _plane_line(c.lower_rear, c.lower_front, c.lower_outer, axis, value)
    upper = _plane_line(c.upper_rear, c.upper_front, c.upper_outer, axis, value)
    return np.cross(lower, upper)


def front_view(corner: CornerGeometry) -> dict[str, float]:
    """Front-view instant centre and roll centre of the corner at the design position.

    The wishbone planes (through A, B, C and D, E, F) are cut by the transverse plane through
    the wheel centre, ``x = x_W``; their traces meet at the instant centre (IC).  The line from
    the contact patch through the IC meets the car's centre line ``y = 0`` at the roll centre
    (both sides symmetric).  An IC at infinity (parallel traces) is handled: the line from the
    contact patch is then parallel to them.

    Returns
    -------
    dict
        ``fv_ic_y``, ``fv_ic_z`` [m] (chassis frame; ``inf`` if the traces are parallel) and
        ``roll_centre_height`` [m] above the ground through the contact patch.
    """
    ic = _ic(corner, 0, corner.wheel_centre[0])
    p = corner.contact_patch()
    patch = np.array([p[1], p[2], 1.0])
    rc = np.cross(np.cross(patch, ic), np.array([1.0, 0.0, 0.0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        y, z = ic[0] / ic[2], ic[1] / ic[2]
    return {"fv_ic_y": float(y), "fv_ic_z": float(z),
            "roll_centre_height": float(rc[1] / rc[2] - p[2])}


def _angle(num: float, den: float) -> float:
    """``atan(num / den)`` in (-pi/2, pi/2], defined for ``den = 0``."""
    a = math.atan2(num, den)
    return a - math.pi if a > math.pi / 2 else a + math.pi if a <= -math.pi / 2 else a


def side_view(corner: CornerGeometry) -> dict[str, float]:
    """Side-view instant centre and its angles at the design position.

    The wishbone planes are cut by the longitudinal plane through the wheel centre,
    ``y = y_W``; their traces meet at the side-view IC.  ``ic_angle`` is the angle of the line
    from the contact patch to the IC above the ground, ``atan(h_IC / l)``, with ``l`` the IC's
    distance from the contact patch towards the car's centre (rearward for a front corner,
    forward for a rear one): positive gives anti-dive at the front and anti-lift / anti-squat at
    the rear with the longitudinal force at the contact patch (outboard brakes or hub motors),
    the angle ``ic_angle_front`` / ``ic_angle_rear`` of ``vehicle/load_transfer.py``.
    ``ic_angle_wheel_centre`` is the same from the wheel centre: the angle for a force reacted
    inboard (inboard brakes, a chassis-mounted motor driving through half-shafts).

    Returns
    -------
    dict
        ``sv_ic_x``, ``sv_ic_z`` [m] (``inf`` if the traces are parallel), ``ic_angle``,
        ``ic_angle_wheel_centre`` [rad].
    """
    ic = _ic(corner, 1, corner.wheel_centre[1])
    towards_car = 1.0 if corner.axle == "front" else -1.0
    out = {}
    for key, point in (("ic_angle", corner.contact_patch()),
                       ("ic_angle_wheel_centre", corner.wheel_centre)):
        out[key] = _angle(ic[1] - point[2] * ic[2], towards_car * (point[0] * ic[2] - ic[0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        out.update(sv_ic_x=float(ic[0] / ic[2]), sv_ic_z=float(ic[1] / ic[2]))
    return out


def kinematic_paths(corner: CornerGeometry, h: float = 1e-4) -> dict[str, float]:
    """Side-view angles and roll centre from the exact motion: paths of the upright's points.

    The anti-feature of a longitudinal force applied at a point of the upright is set, by
    virtual work, by that point's path relative to the chassis: ``tan(angle) = +-dx/dz``, positive
    (as in :func:`side_view`) when the point moves away from the car's centre as the wheel rises:
    forward at the front, rearward at the rear.  This is what :func:`side_view`'s
    plane-trace IC approximates; the two agree when the ball joints lie near the wheel plane and
    the bump steer is small.  Likewise a lateral force at the contact patch jacks the body by
    its front-view path: the force line perpendicular to it meets the centre line at the
    height ``y_P v_y / v_z`` above the ground (``v``: the point's velocity in bump), the
    kinematic roll centre that :func:`front_view` approximates.  Central difference of exact
    poses at ``+-h`` [m].

    Returns
    -------
    dict
        ``ic_angle_path`` (the upright point at the design contact patch),
        ``ic_angle_path_wheel_centre`` [rad] and ``roll_centre_height_path`` [m].
    """
    up, down = solve_pose(corner, h), solve_pose(corner, -h)
    away = 1.0 if corner.axle == "front" else -1.0
    out = {}
    for key, point in (("ic_angle_path", corner.contact_patch()),
                       ("ic_angle_path_wheel_centre", corner.wheel_centre)):
        d = up.upright_point(corner, point) - down.upright_point(corner, point)
        out[key] = math.atan(away * d[0] / d[2])
        if key == "ic_angle_path":
            out["roll_centre_height_path"] = float(point[1] * d[1] / d[2])
    return out


def summary(corner: CornerGeometry, fit: KinematicFit | None = None) -> dict[str, float]:
    """The design figures of a corner, SI: what the vehicle file's suspension keys take.

    ``camber_gain`` [rad/m] is ``d camber / d travel`` of the fit at zero travel and rack;
    ``steering_arm`` [m/rad] is ``d rack / d steer`` there (front corners);
    ``motion_ratio_push`` [-] is ``-d(push-rod length)/d travel`` with the rocker held (central
    difference of exact poses, +-0.1 mm), if the corner has push-rod points.
    """
    fit = fit or KinematicFit(corner)
    design = solve_pose(corner, 0.0, 0.0)
    out = {"camber_gain": float(fit.derivative("camber", 0.0, 0.0)),
           "camber": design.camber, "toe": design.toe, "kpi": design.kpi,
           "caster": design.caster, "scrub_radius": design.scrub_radius,
           "mechanical_trail": design.mechanical_trail}
    if fit.rack_max > 0:
        out["steering_arm"] = 1.0 / float(fit.derivative("steer", 0.0, 0.0, "rack"))
    out.update(front_view(corner))
    out.update(side_view(corner))
    out.update(kinematic_paths(corner))
    if corner.push_outer is not None:
        h = 1e-4
        out["motion_ratio_push"] = -(solve_pose(corner, h).push_rod_length
                                     - solve_pose(corner, -h).push_rod_length) / (2 * h)
    return out
