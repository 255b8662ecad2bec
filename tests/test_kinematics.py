"""Double-wishbone kinematics (vehicle/kinematics.py) against independent constructions.

The corners are the TUM template's (shared/reference/fs-vehicle-figures.md).  References: the
linkage's own constraints (link lengths), the design pose itself, exact poses on a grid finer than
the fit's, a planar four-bar linkage and the classic graphical front-view construction solved here
with 2-D circle intersections, the instant screw of the 3-D linkage (velocity analysis, linear
algebra only), the graphical side-view construction (arm edges extended to the
wheel plane), the paths of the upright's points (virtual work), and the steering-axis angles from
the ball joints.  Axes ISO 8855 (x forward, y left, z up); every test states its tolerance.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from ocp.errors import InputError
from vehicle.kinematics import (CornerGeometry, KinematicFit, default_corners,
                                side_view, solve_pose, spin_axis_from, summary)

TRAVEL, RACK = 0.03, 0.04          # m: the fit's default range
RACK_MAX = {"front": RACK, "rear": 0.0}


@pytest.fixture(scope="module")
def corners():
    return default_corners()


@pytest.fixture(scope="module")
def fits(corners):
    return {ax: KinematicFit(c, rack_max=RACK_MAX[ax]) for ax, c in corners.items()}


def _norm(v) -> float:
    return float(np.linalg.norm(v))


# ----------------------------------------------------------------------------- the 3-point method

def _distances(c: CornerGeometry, p) -> dict[str, float]:
    """Link lengths and rigid upright distances of pose ``p`` (chassis points from ``c``; the
    design corner itself when ``p`` is ``c``)."""
    pairs = {"CA": (p.lower_outer, c.lower_rear), "CB": (p.lower_outer, c.lower_front),
             "FD": (p.upper_outer, c.upper_rear), "FE": (p.upper_outer, c.upper_front),
             "CF": (p.lower_outer, p.upper_outer), "QR": (p.tie_outer, p.tie_inner),
             "QC": (p.tie_outer, p.lower_outer), "QF": (p.tie_outer, p.upper_outer),
             "WC": (p.wheel_centre, p.lower_outer), "WF": (p.wheel_centre, p.upper_outer),
             "WQ": (p.wheel_centre, p.tie_outer),
             "PA": (p.push_outer, c.lower_rear), "PB": (p.push_outer, c.lower_front)}
    return {k: _norm(a - b) for k, (a, b) in pairs.items()}


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_link_lengths_conserved(corners, axle):
    """Every pose keeps all link lengths and the upright rigid, to 1e-9 m.

    These are the method's own constraints (sphere intersections, the lower arm's rotation about
    A-B), solved to round-off: 1e-9 m is a million times below the 0.1 mm that matters.
    """
    c = corners[axle]
    design = _distances(c, c)
    racks = np.linspace(-RACK, RACK, 5) if axle == "front" else np.linspace(-0.005, 0.005, 3)
    for t in np.linspace(-TRAVEL, TRAVEL, 7):
        for r in racks:
            p = solve_pose(c, t, r)
            for k, length in _distances(c, p).items():
                assert length == pytest.approx(design[k], abs=1e-9), (k, t, r)
            assert p.tie_inner == pytest.approx(c.tie_inner + [0.0, r, 0.0], abs=1e-15)
            assert _norm(p.spin_axis) == pytest.approx(1.0, abs=1e-12)
            if r == 0:   # travel is the wheel-centre rise at zero rack, by definition
                assert p.wheel_centre[2] - c.wheel_centre[2] == pytest.approx(t, abs=1e-12)


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_design_pose_reproduced(corners, axle):
    """Zero travel and rack give the design points, axis and static angles back (1e-12)."""
    c = corners[axle]
    p = solve_pose(c, 0.0, 0.0)
    for got, want in ((p.lower_outer, c.lower_outer), (p.upper_outer, c.upper_outer),
                      (p.tie_outer, c.tie_outer), (p.wheel_centre, c.wheel_centre),
                      (p.spin_axis, c.spin_axis), (p.contact_patch, c.contact_patch())):
        assert got == pytest.approx(want, abs=1e-12)
    camber, toe = {"front": (-1.0, -0.2), "rear": (-1.0, 0.5)}[axle]   # TUM static values
    assert p.camber == pytest.approx(math.radians(camber), abs=1e-12)
    assert p.toe == pytest.approx(math.radians(toe), abs=1e-12)
    assert p.track_change == pytest.approx(0.0, abs=1e-12)
    # contact patch of a cambered wheel: W - R (0, sin c, cos c) for zero toe (module docstring);
    # toe only turns the offset about z, so check its length and height
    off = c.wheel_centre - p.contact_patch
    cam = math.radians(camber)
    assert off[2] == pytest.approx(c.wheel_radius * math.cos(cam), abs=1e-12)
    assert math.hypot(off[0], off[1]) == pytest.approx(c.wheel_radius * abs(math.sin(cam)),
                                                       abs=1e-12)


def test_spin_axis_convention():
    """Negative camber tilts a left wheel's top inboard: its outboard axis points up; toe-in
    turns the wheel's front inboard: the axis points forward.  Exact to round-off."""
    a = spin_axis_from(math.radians(-2.0), 0.0)
    assert a[2] > 0 and a[0] == 0.0
    a = spin_axis_from(0.0, math.radians(1.0))
    heading = np.array([a[1], -a[0], 0.0])          # wheel heading: axis turned -90 deg about z
    assert heading[1] < 0 and a[0] > 0              # front of the left wheel points to -y


def test_unassemblable_travel_is_reported(corners):
    """A travel the arms cannot reach names the problem (InputError, a ValueError)."""
    with pytest.raises(InputError, match="cannot be assembled|no wishbone angle"):
        solve_pose(corners["front"], 0.6)
    with pytest.raises(InputError, match="spin_axis must be a unit vector"):
        CornerGeometry(**{**corners["front"].__dict__, "spin_axis": np.array([0.0, 2.0, 0.0])})
    with pytest.raises(InputError, match="hardpoint lower_outer"):
        CornerGeometry(**{**corners["front"].__dict__, "lower_outer": (0.0, 0.5)})


# ----------------------------------------------------------------------------- fits

@pytest.mark.parametrize("axle", ["front", "rear"])
def test_fit_error_below_criterion(corners, fits, axle):
    """The fits stay within 0.01 deg (angles) and 0.1 mm (lengths) of exact poses on a 23 x 27
    grid (finer than the fit's 17 x 17 Chebyshev nodes, and not on them), the issue's criterion;
    their CasADi SX evaluation equals the numpy one to 1e-12."""
    c, fit = corners[axle], fits[axle]
    travels = np.linspace(-TRAVEL, TRAVEL, 23)
    racks = np.linspace(-RACK, RACK, 27) if axle == "front" else np.zeros(1)
    worst = dict.fromkeys(fit.degree, 0.0)
    for t in travels:
        for r in racks:
            p = solve_pose(c, t, r)
            exact = {"camber": p.camber, "toe": p.toe, "track_change": p.track_change,
                     "wheel_centre_dx": p.wheel_centre[0] - c.wheel_centre[0],
                     "wheel_centre_dz": p.wheel_centre[2] - c.wheel_centre[2]}
            for k, v in exact.items():
                worst[k] = max(worst[k], abs(fit.evaluate(k, t, r) - v))
    for k, err in worst.items():
        tol = math.radians(0.01) if k in ("camber", "toe") else 1e-4
        assert err < tol, (k, err, fit.degree[k])
    s, r = ca.SX.sym("travel"), ca.SX.sym("rack")
    f = ca.Function("kin", [s, r], [fit.evaluate("camber", s, r), fit.evaluate("steer", s, r)])
    got = f(0.011, 0.017 if axle == "front" else 0.0)
    assert float(got[0]) == pytest.approx(fit.evaluate("camber", 0.011, 0.017), abs=1e-12)
    assert float(got[1]) == pytest.approx(-fit.evaluate("toe", 0.011, 0.017), abs=1e-12)
    grid = fit.evaluate("camber", travels[:, None], racks[None, :])
    assert grid.shape == (travels.size, racks.size)


# ----------------------------------------------------------------------------- planar front view

def _pierce(a: np.ndarray, b: np.ndarray, x: float) -> np.ndarray:
    """(y, z) where the line a-b crosses the plane at ``x``."""
    s = (x - a[0]) / (b[0] - a[0])
    return (a + s * (b - a))[1:]


def _circles(c1, r1, c2, r2, near) -> np.ndarray:
    """Intersection of two circles in a plane, the root nearest ``near``."""
    d = _norm(c2 - c1)
    a = (r1**2 - r2**2 + d**2) / (2 * d)
    h = math.sqrt(r1**2 - a**2)
    e = (c2 - c1) / d
    base, perp = c1 + a * e, np.array([-e[1], e[0]])
    return min((base + h * perp, base - h * perp), key=lambda p: _norm(p - near))


def _four_bar(c: CornerGeometry) -> dict:
    """Front-view four-bar: arms from the pivot axes' pierce points through the ball joints'
    transverse planes to the ball joints, upright C-F carrying the wheel centre."""
    yz = {k: getattr(c, k)[1:] for k in ("lower_outer", "upper_outer", "wheel_centre")}
    pl = _pierce(c.lower_rear, c.lower_front, c.lower_outer[0])
    pu = _pierce(c.upper_rear, c.upper_front, c.upper_outer[0])
    lengths = (_norm(yz["lower_outer"] - pl), _norm(yz["upper_outer"] - pu),
               _norm(yz["upper_outer"] - yz["lower_outer"]))
    cf = yz["upper_outer"] - yz["lower_outer"]
    u, v = cf / _norm(cf), np.array([-cf[1], cf[0]]) / _norm(cf)
    w_local = np.array([(yz["wheel_centre"] - yz["lower_outer"]) @ u,
                        (yz["wheel_centre"] - yz["lower_outer"]) @ v])
    return dict(pl=pl, pu=pu, lengths=lengths, yz=yz, w_local=w_local,
                alpha0=math.atan2(*(yz["lower_outer"] - pl)[::-1]))


def _four_bar_pose(fb: dict, alpha: float) -> tuple[float, float]:
    """Wheel-centre rise [m] and upright angle change [rad] at lower-arm angle ``alpha``."""
    ll, lu, lcf = fb["lengths"]
    cc = fb["pl"] + ll * np.array([math.cos(alpha), math.sin(alpha)])
    ff = _circles(cc, lcf, fb["pu"], lu, fb["yz"]["upper_outer"])
    u = (ff - cc) / lcf
    v = np.array([-u[1], u[0]])
    w = cc + fb["w_local"][0] * u + fb["w_local"][1] * v
    cf0 = fb["yz"]["upper_outer"] - fb["yz"]["lower_outer"]
    turn = math.atan2(u[1], u[0]) - math.atan2(cf0[1], cf0[0])
    return w[1] - fb["yz"]["wheel_centre"][1], turn


def _four_bar_camber(fb: dict, travel: float) -> float:
    """Camber change at a wheel travel: bisection on the lower-arm angle.  A counter-clockwise
    turn of the upright in the y-z plane tilts a left wheel's top inboard: camber -= turn."""
    lo, hi = fb["alpha0"] - 0.3, fb["alpha0"] + 0.3
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _four_bar_pose(fb, mid)[0] < travel else (lo, mid)
    return -_four_bar_pose(fb, 0.5 * (lo + hi))[1]


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_camber_gain_and_roll_centre_planar(corners, fits, axle):
    """Camber gain and roll-centre height within 2 % (the issue's criterion) of a planar
    front-view construction.

    The 2-D four-bar uses each arm's pivot point where its chassis axis pierces the transverse
    plane of its ball joint (the arms are swept, ~20 deg at the front lower arm, so the pierce
    point, not a projected pivot, is the arm's front-view centre of rotation); its camber gain is
    the central difference over +-5 mm.  The plane measures travel in the ball joints'
    transverse plane x_J = (x_C + x_F) / 2; the wheel centre lies x_W - x_J ahead of it (4 mm
    front, 32 mm rear) and the upright pitches in bump (caster change, -0.57 rad/m at the rear),
    so the wheel centre rises ``1 + (d caster / d travel) (x_W - x_J)`` times the joint plane's
    travel: that side-view factor (caster rate from exact poses) corrects the planar gain, 1.7 %
    at the rear, 0.3 % at the front.  What remains is the camber the bump steer adds through
    the caster (rear: 0.25 rad/m toe rate x sin 3 deg ~ 1.4 %) and the upper arm's plane (x_F,
    not x_C): within 2 %.  The roll centre is the classic construction: arms extended to the
    IC, line from the contact patch through the IC to the centre line.  ``front_view`` cuts the
    wishbone planes at x_W instead of through the ball joints: the same to 0.1 % at the front,
    but 6 % apart at the rear, whose joints sit 28-36 mm behind the wheel centre and whose toe
    link steers 0.25 rad/m in bump -- there the 2 % criterion is NOT met by either planar
    construction, which the exact (virtual-work) roll centre of ``kinematic_paths`` (30.1 mm)
    shows: 2-D 32.1 mm, planes 34.2 mm.  Rear tolerance 8 %, stated, not hidden; the 3-D
    construction that does hold there, the instant screw, is checked to 1e-4 in
    ``test_roll_centre_and_camber_gain_instant_screw``.
    """
    c, fit = corners[axle], fits[axle]
    fb = _four_bar(c)
    h = 0.005
    gain_2d = (_four_bar_camber(fb, h) - _four_bar_camber(fb, -h)) / (2 * h)
    caster_rate = (solve_pose(c, h).caster - solve_pose(c, -h).caster) / (2 * h)
    x_joints = 0.5 * (c.lower_outer[0] + c.upper_outer[0])
    gain_2d /= 1 + caster_rate * (c.wheel_centre[0] - x_joints)
    gain_3d = summary(c, fit)["camber_gain"]
    assert gain_3d == pytest.approx(gain_2d, rel=0.02)
    assert gain_3d < 0          # bump gives negative camber: a short upper arm
    # classic graphical roll centre
    l1 = np.cross([*fb["pl"], 1.0], [*fb["yz"]["lower_outer"], 1.0])
    l2 = np.cross([*fb["pu"], 1.0], [*fb["yz"]["upper_outer"], 1.0])
    ic = np.cross(l1, l2)
    ic = ic[:2] / ic[2]
    patch = c.contact_patch()[1:]
    z_rc = patch[1] + (0.0 - patch[0]) * (ic[1] - patch[1]) / (ic[0] - patch[0])
    rel = {"front": 0.02, "rear": 0.08}[axle]
    figures = summary(c, fit)
    assert figures["roll_centre_height"] == pytest.approx(z_rc - patch[1], rel=rel)
    assert figures["roll_centre_height_path"] == pytest.approx(z_rc - patch[1], rel=rel)


# ----------------------------------------------------------------------------- instant screw

_LINKS = (("lower_front", "lower_outer"), ("lower_rear", "lower_outer"),
          ("upper_front", "upper_outer"), ("upper_rear", "upper_outer"),
          ("tie_inner", "tie_outer"))


def _instant_twist(c: CornerGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Velocity ``v`` of the wheel centre and angular velocity ``w`` of the upright per metre of
    wheel-centre rise: the instant screw of the 3-D linkage, by linear algebra alone.

    A two-force link of direction ``u`` keeps its length: ``u . (v + w x r) = 0`` with ``r`` its
    upright end from the wheel centre, i.e. ``u . v + (r x u) . w = 0``; five links and
    ``v_z = 1`` are six linear equations.  This is the 3-D form of the graphical front-view
    construction: for a planar corner it IS that construction (``test_instant_screw_planar``).
    """
    rows = []
    for inner, outer in _LINKS:
        u = getattr(c, outer) - getattr(c, inner)
        r = getattr(c, outer) - c.wheel_centre
        rows.append(np.concatenate([u, np.cross(r, u)]))
    rows.append([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    sol = np.linalg.solve(np.array(rows), [0.0] * 5 + [1.0])
    return sol[:3], sol[3:]


def _screw_figures(c: CornerGeometry) -> tuple[float, float]:
    """Roll-centre height [m] (the force line normal to the contact patch's front-view path,
    where it meets the centre line) and camber gain [rad/m] from :func:`_instant_twist`."""
    v, w = _instant_twist(c)
    patch = c.contact_patch()
    vp = v + np.cross(w, patch - c.wheel_centre)
    a = c.spin_axis
    camber_rate = -np.cross(w, a)[2] / math.sqrt(1.0 - a[2] ** 2)    # camber = -asin(a_z)
    return patch[1] * vp[1] / vp[2], camber_rate


def test_instant_screw_planar():
    """For a planar corner (pivot axes along x, every upright point in the plane x = 0, so zero
    caster and trail) the instant screw's roll centre and camber gain equal the classic
    graphical front-view construction (IC of the arms' lines, line from the contact patch
    through it) and the 2-D four-bar's camber gain: 1e-9 m for the roll centre (round-off),
    1e-6 rad/m for the four-bar's +-0.1 mm central difference (O(h^2): 8e-8 at this step).
    The corner is an FS-like one: IC 1.7 m inboard, roll centre 29 mm, negative camber gain."""
    c = CornerGeometry(lower_rear=(-0.2, 0.20, -0.09), lower_front=(0.2, 0.20, -0.09),
                       lower_outer=(0.0, 0.56, -0.09), upper_rear=(-0.2, 0.28, 0.07),
                       upper_front=(0.2, 0.28, 0.07), upper_outer=(0.0, 0.53, 0.09),
                       tie_inner=(0.07, 0.21, 0.0), tie_outer=(0.07, 0.55, 0.0),
                       wheel_centre=(0.0, 0.60, 0.0), wheel_radius=0.2)
    fb = _four_bar(c)
    l1 = np.cross([*fb["pl"], 1.0], [*fb["yz"]["lower_outer"], 1.0])
    l2 = np.cross([*fb["pu"], 1.0], [*fb["yz"]["upper_outer"], 1.0])
    ic = np.cross(l1, l2)
    ic = ic[:2] / ic[2]
    patch = c.contact_patch()[1:]
    z_rc = (ic[1] - patch[1]) * patch[0] / (patch[0] - ic[0])
    h = 1e-4
    gain_2d = (_four_bar_camber(fb, h) - _four_bar_camber(fb, -h)) / (2 * h)
    rc, gain = _screw_figures(c)
    assert 0.02 < rc < 0.04 and gain < 0
    assert rc == pytest.approx(z_rc, abs=1e-9)
    assert gain == pytest.approx(gain_2d, abs=1e-6)


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_roll_centre_and_camber_gain_instant_screw(corners, fits, axle):
    """The library's roll centre (virtual work on the contact patch's path from exact poses,
    ``kinematic_paths``; used by ``[effects] kinematics``) and camber gain (the fit's slope)
    against the instant screw of the 3-D linkage, an independent linear-algebra construction
    (no pose solver, no fit).  The issue's criterion is 2 %; they are the same first-order
    quantity, so the check is tighter: roll centre 1e-4 relative (central difference at
    +-0.1 mm, O(h^2), and the pose solver's tolerance), camber gain 0.5 % (the fit's slope; the
    fit error is 0.0015 deg over +-30 mm).  At the rear the planar constructions miss by 6-13 %
    (``test_camber_gain_and_roll_centre_planar``): the screw carries the toe link's bump steer
    and the joints' offset behind the axle, which a front view cannot."""
    c = corners[axle]
    rc, gain = _screw_figures(c)
    figures = summary(c, fits[axle])
    assert figures["roll_centre_height_path"] == pytest.approx(rc, rel=1e-4)
    assert figures["camber_gain"] == pytest.approx(gain, rel=5e-3)
    assert 0.0 < rc < 0.1      # FS roll centres: a few cm above the ground


# ----------------------------------------------------------------------------- side view

def _edge_point(inner: np.ndarray, outer: np.ndarray, y: float) -> np.ndarray:
    """(x, z) where the arm edge inner -> outer, extended, reaches the plane at ``y``."""
    s = (y - inner[1]) / (outer[1] - inner[1])
    p = inner + s * (outer - inner)
    return np.array([p[0], p[2]])


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_side_view_ic_angle(corners, fits, axle):
    """Side-view IC angle: graphical construction, sign, and the exact paths.

    (1) Graphical: each wishbone's two edges (A-C, B-C and D-F, E-F) extended to the wheel plane
    y = y_W give its side-view line; the lines' intersection is the IC; the angle of the line
    from the contact patch to it must equal ``side_view`` to 1e-9 rad (same definition, another
    computation).  (2) Sign: the TUM geometry gives a positive angle at both axles, i.e.
    anti-dive at the front (IC 1.25 m behind, 0.15 m above the ground) and anti-lift/anti-squat
    at the rear (IC 1.79 m ahead).  (3) Virtual work: the contact-patch point of the upright
    moves along ``tan(angle) = +-dx/dz``; the plane-trace IC is exact only for ball joints in the
    wheel plane and no bump steer, so: 0.05 deg at the front (joints 70 mm inboard, bump steer
    0.03 deg over the travel), 1 deg at the rear (joints 70-120 mm inboard, KPI 20 deg, bump
    steer 0.9 deg).
    """
    c = corners[axle]
    y = c.wheel_centre[1]
    lines = []
    for a, b, o in ((c.lower_rear, c.lower_front, c.lower_outer),
                    (c.upper_rear, c.upper_front, c.upper_outer)):
        p, q = _edge_point(a, o, y), _edge_point(b, o, y)
        lines.append(np.cross([*p, 1.0], [*q, 1.0]))
    ic = np.cross(*lines)
    ic = ic[:2] / ic[2]
    patch = c.contact_patch()[[0, 2]]
    towards_car = 1.0 if axle == "front" else -1.0
    angle = math.atan((ic[1] - patch[1]) / (towards_car * (patch[0] - ic[0])))
    sv = side_view(c)
    assert sv["ic_angle"] == pytest.approx(angle, abs=1e-9)
    assert sv["sv_ic_x"] == pytest.approx(ic[0], abs=1e-9)
    assert sv["sv_ic_z"] == pytest.approx(ic[1], abs=1e-9)
    assert angle > 0 and towards_car * (patch[0] - ic[0]) > 0 and ic[1] > patch[1]
    # virtual work: the path of the upright's contact-patch point, from exact poses (Kabsch)
    moved = []
    for t in (1e-4, -1e-4):
        p = solve_pose(c, t)
        old = np.array([c.lower_outer, c.upper_outer, c.tie_outer])
        new = np.array([p.lower_outer, p.upper_outer, p.tie_outer])
        u, _, vt = np.linalg.svd((old - old.mean(0)).T @ (new - new.mean(0)))
        flip = np.diag([1.0, 1.0, np.sign(np.linalg.det(vt.T @ u.T))])   # three points: rank 2
        rot = vt.T @ flip @ u.T
        moved.append(new.mean(0) + rot @ (c.contact_patch() - old.mean(0)))
    d = moved[0] - moved[1]
    path = math.atan(towards_car * d[0] / d[2])
    tol = {"front": 0.05, "rear": 1.0}[axle]
    assert math.degrees(abs(path - angle)) < tol
    assert summary(c, fits[axle])["ic_angle_path"] == pytest.approx(path, abs=1e-6)


# ----------------------------------------------------------------------------- steering

def test_steering_sign_and_axis(corners, fits):
    """Rack to the left (+y) pushes the left tie rod out.  The front tie rod is AHEAD of the
    steering axis (Q at x = +0.075 m), so the wheel's front swings out: toe-out, a steer to the
    left (ISO delta > 0), as ``vehicle/steering.py`` assumes (rack travel = steering_arm *
    delta).  The rear toe link is BEHIND the axis (Q at x = -0.088 m): the same push gives
    toe-in.  Toe changes sign with the rack; exact poses, no tolerance needed beyond the sign.
    """
    front, rear = corners["front"], corners["rear"]
    toe0 = solve_pose(front, 0.0, 0.0).toe
    for r in (0.005, 0.02, 0.04):
        assert solve_pose(front, 0.0, r).toe < toe0 < solve_pose(front, 0.0, -r).toe
        assert solve_pose(front, 0.0, r).toe < 0 < solve_pose(front, 0.0, -r).toe
    assert fits["front"].evaluate("steer", 0.0, 0.04) > math.radians(25)   # TUM: 30 deg at 40 mm
    assert solve_pose(rear, 0.0, 0.002).toe > solve_pose(rear, 0.0, 0.0).toe
    # steering arm d rack / d steer near vehicle/steering.py's default 0.0764 m/rad (TUM 40 mm
    # for 30 deg): within 10 % (it is the slope at centre, the TUM figure a secant)
    assert summary(front, fits["front"])["steering_arm"] == pytest.approx(0.0764, rel=0.10)


@pytest.mark.parametrize("axle", ["front", "rear"])
def test_steering_axis_angles(corners, axle):
    """KPI, caster, scrub and trail from the C->F axis computed here again: angles between the
    axis's projections and the vertical by dot products, ground point by solving the line
    C + s (F - C) at the contact patch's height (1e-12).  Plausible FS front values: KPI and
    caster 0-10 deg, scrub 0-80 mm, trail 0-30 mm."""
    c = corners[axle]
    k = c.upper_outer - c.lower_outer
    kyz, kxz = np.array([0.0, k[1], k[2]]), np.array([k[0], 0.0, k[2]])
    kpi = math.copysign(math.acos(kyz[2] / _norm(kyz)), -k[1])
    caster = math.copysign(math.acos(kxz[2] / _norm(kxz)), -k[0])
    patch = c.contact_patch()
    s = (patch[2] - c.lower_outer[2]) / k[2]
    ground = c.lower_outer + s * k
    p = solve_pose(c, 0.0)
    assert p.kpi == pytest.approx(kpi, abs=1e-12)
    assert p.caster == pytest.approx(caster, abs=1e-12)
    assert p.scrub_radius == pytest.approx(patch[1] - ground[1], abs=1e-12)
    assert p.mechanical_trail == pytest.approx(ground[0] - patch[0], abs=1e-12)
    if axle == "front":
        assert 0 < math.degrees(p.kpi) < 10 and 0 < math.degrees(p.caster) < 10
        assert 0 < p.scrub_radius < 0.08 and 0 < p.mechanical_trail < 0.03
