"""Suspension link loads and compliance (vehicle/links.py) against independent references.

Geometry: the TUM generic FS front-left corner (``shared/reference/fs-vehicle-figures.md``:
SimonFrankTUM/AdvancedDualTrackModel, hardpoints from the axle centre, x forward, y left, z up)
with a push rod of our choice from the lower wishbone near C up to a chassis rocker.  Each test
names its reference and why its tolerance is what it is.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from ocp.errors import InputError
from vehicle import links

A_, B_, C_ = (-0.136, 0.187, -0.084), (0.305, 0.028, -0.097), (0.000, 0.554, -0.088)
D_, E_, F_ = (-0.262, 0.240, 0.020), (0.158, 0.236, 0.069), (-0.008, 0.544, 0.086)
R_, Q_ = (0.060, 0.192, -0.010), (0.075, 0.555, 0.015)
PUSH_OUTER, PUSH_INNER = (0.010, 0.520, -0.070), (0.010, 0.260, 0.200)   # [chosen]
# order of links.LINKS: lower front, lower rear, upper front, upper rear, tie rod, push rod
OUTER = np.array([C_, C_, F_, F_, Q_, PUSH_OUTER])
INNER = np.array([B_, A_, E_, D_, R_, PUSH_INNER])
PATCH = np.array([0.0, 0.62, -0.2032])     # half the 1.24 m track, 10-inch tyre radius
LENGTHS = np.linalg.norm(INNER - OUTER, axis=1)
STEEL = 210e9
AREA_20X1 = math.pi * (0.020**2 - 0.018**2) / 4


@pytest.fixture(scope="module")
def amat():
    return links.upright_equilibrium(OUTER, INNER, PATCH, corner="fl")


def _loads(rng, n):
    """Random contact-patch loads of FS size: forces ~1 kN, moments ~50 N m."""
    return rng.normal(0, 1000.0, (n, 3)), rng.normal(0, 50.0, (n, 3))


# ----------------------------------------------------------------------------- equilibrium

def test_equilibrium_balances_load_independent_assembly(amat):
    """Link loads balance F and M: residual of the force sum and of the moments about the WHEEL
    CENTRE (not the patch) from the raw link vectors, and equal to an np.linalg.lstsq solve of
    the six equations written with moments about the origin.  Tolerance 1e-9 relative: a
    well-conditioned 6x6 solve in double precision loses far less.
    """
    rng = np.random.default_rng(1)
    centre = np.array([0.0, 0.62, 0.0])
    u = (INNER - OUTER) / LENGTHS[:, None]
    m_origin = np.vstack([u.T, np.cross(OUTER, u).T])       # moments about the origin
    for f, m in zip(*_loads(rng, 20)):
        t = links.link_loads(amat, f, m)
        link_f = t[:, None] * u
        res_f = link_f.sum(axis=0) + f
        res_m = np.cross(OUTER - centre, link_f).sum(axis=0) + m + np.cross(PATCH - centre, f)
        scale = np.abs(t).max()
        assert np.abs(res_f).max() < 1e-9 * scale
        assert np.abs(res_m).max() < 1e-9 * scale * 0.5
        rhs = -np.concatenate([f, m + np.cross(PATCH, f)])
        t_ref = np.linalg.lstsq(m_origin, rhs, rcond=None)[0]
        np.testing.assert_allclose(t, t_ref, rtol=0, atol=1e-9 * scale)


def test_casadi_equals_numpy(amat):
    """The CasADi path (SX 3-vectors, MX, lists of SX) equals the numpy path to 1e-12 relative
    (the same constant matrix times the same vector: only rounding differs).
    """
    fs, ms = ca.SX.sym("f", 3), ca.SX.sym("m", 3)
    fun = ca.Function("loads", [fs, ms], [links.link_loads(amat, fs, ms)], ["f", "m"], ["t"])
    fm, mm = ca.MX.sym("f", 3), ca.MX.sym("m", 3)
    fun_mx = ca.Function("loads_mx", [fm, mm], [links.link_loads(amat, fm, mm)])
    sx = [ca.SX.sym(f"f{i}") for i in range(3)]
    fun_list = ca.Function("loads_list", [ca.vertcat(*sx)],
                           [links.link_loads(amat, sx, [0.0, 0.0, 0.0])])
    rng = np.random.default_rng(2)
    for f, m in zip(*_loads(rng, 5)):
        ref = links.link_loads(amat, f, m)
        tol = 1e-12 * np.abs(ref).max()
        np.testing.assert_allclose(np.array(fun(f, m)).ravel(), ref, rtol=0, atol=tol)
        np.testing.assert_allclose(np.array(fun_mx(f, m)).ravel(), ref, rtol=0, atol=tol)
        ref0 = links.link_loads(amat, f, np.zeros(3))
        np.testing.assert_allclose(np.array(fun_list(f)).ravel(), ref0, rtol=0,
                                   atol=1e-12 * np.abs(ref0).max())


def test_lateral_load_signs(amat):
    """A +y force at the left patch points away from the car and acts below both ball joints:
    moments about the upper joint put the lower wishbone in tension and the upper one in
    compression (a free-body sketch of the upright).
    """
    t = links.link_loads(amat, [0.0, 1000.0, 0.0], np.zeros(3))
    assert t[2] + t[3] < 0 < t[0] + t[1]


def test_singular_links_raise():
    """Links that cannot hold the upright (all parallel to y) raise InputError naming the corner;
    a zero-length link too (doc/develop.md: every message has a pytest.raises).
    """
    inner = OUTER + np.array([0.0, -0.3, 0.0])
    with pytest.raises(InputError, match="corner 'rl'.*cannot hold the upright"):
        links.upright_equilibrium(OUTER, inner, PATCH, corner="rl")
    inner = INNER.copy()
    inner[4] = OUTER[4]
    with pytest.raises(InputError, match="corner 'fr'.*tie_rod have zero length"):
        links.upright_equilibrium(OUTER, inner, PATCH, corner="fr")
    with pytest.raises(InputError, match="shape"):
        links.upright_equilibrium(OUTER[:5], INNER, PATCH)


# ------------------------------------------------------------------------------ compliance

def _rotation(theta):
    """Rodrigues' rotation matrix of the rotation vector ``theta``."""
    angle = np.linalg.norm(theta)
    k = theta / angle
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def test_compliance_symmetric_positive_definite_and_scaling(amat):
    """C is symmetric (1e-10 relative, rounding) and positive definite; with every stiffness
    x1e6 the displacement under 1 kN lateral scales by 1e-6 (C is linear in 1/k: 1e-10 relative).
    """
    k = STEEL * AREA_20X1 / LENGTHS
    c = links.compliance_matrix(amat, k)
    assert np.abs(c - c.T).max() < 1e-10 * np.abs(c).max()
    assert np.linalg.eigvalsh(0.5 * (c + c.T)).min() > 0
    w = np.array([0.0, 1000.0, 0.0, 0.0, 0.0, 0.0])
    q, q_stiff = c @ w, links.compliance_matrix(amat, 1e6 * k) @ w
    np.testing.assert_allclose(q_stiff, 1e-6 * q, rtol=1e-10, atol=0)


def test_compliance_against_finite_rigid_motion(amat):
    """Independent kinematics: move the upright by ``q = C w`` exactly (Rodrigues rotation about
    the patch), measure the link lengths, and compare the elongations with ``t_i / k_i`` of the
    equilibrium; virtual work ``w . q = sum t_i^2 / k_i``.  A 0.01 N load keeps the motion
    ~5e-9 m: the second-order error (q^2 / L ~ 1e-16 m) and the rounding of the lengths
    (~1e-16 m) stay below 1e-6 of the elongations.
    """
    k = STEEL * AREA_20X1 / LENGTHS * np.linspace(0.5, 1.5, 6)
    c = links.compliance_matrix(amat, k)
    rng = np.random.default_rng(3)
    for f, m in zip(*_loads(rng, 5)):
        w = np.concatenate([f, m]) / 1e5
        q = c @ w
        moved = PATCH + q[:3] + (OUTER - PATCH) @ _rotation(q[3:]).T
        stretch = np.linalg.norm(INNER - moved, axis=1) - LENGTHS
        t = links.link_loads(amat, w[:3], w[3:])
        np.testing.assert_allclose(stretch, t / k, rtol=0, atol=1e-6 * np.abs(t / k).max())
        assert w @ q == pytest.approx(np.sum(t**2 / k), rel=1e-10)


def test_toe_camber_map_signs():
    """ISO 8855 / mintime conventions: a rotation about +z (steer left) is toe-out on the left
    wheel and toe-in on the right; a rotation about +x leans the top to -y: +gamma on both
    sides, camber -theta_x on the left (top outwards) and +theta_x on the right.
    """
    q = np.array([0, 0, 0, 0.01, 0, 0.02])
    np.testing.assert_allclose(links.toe_camber_map("left") @ q, [-0.02, 0.01, -0.01])
    np.testing.assert_allclose(links.toe_camber_map("right") @ q, [0.02, 0.01, 0.01])
    with pytest.raises(InputError, match="side must be 'left' or 'right'"):
        links.toe_camber_map("front")


# ------------------------------------------------------------------------- link stiffness

def test_hooke_steel_tube():
    """Thesis eq. 37: steel link 0.3 m, 20x1 mm tube, 1 kN: dl = F l / (E A) with
    A = pi (20^2 - 18^2)/4 mm^2 = 59.69 mm^2 -> 0.02393 mm (closed form, 1e-12 relative).
    """
    area = links.tube_area(0.020, 0.018)
    assert area == pytest.approx(59.69026041820607e-6, rel=1e-12)
    k = links.metal_link_stiffness(0.3, area, 210e9)
    assert 1000.0 / k == pytest.approx(1000.0 * 0.3 / (210e9 * 59.69026041820607e-6), rel=1e-12)
    assert 1000.0 / k == pytest.approx(2.3933e-5, rel=1e-4)
    with pytest.raises(InputError, match="must be > 0"):
        links.metal_link_stiffness(0.0, area, 210e9)


@pytest.mark.parametrize("tube", ["18mm", "10mm"])
def test_volkersen_integrates_to_load_and_peaks_at_ends(tube):
    """Volkersen's stress integrates to the load (40-point Gauss-Legendre, exact for cosh to
    machine precision: 1e-9 relative) and peaks at both ends (minimum inside), highest where the
    less stiff tube carries the load (x = 0) -- the textbook shape (Adams, Comyn & Wake 1996).
    """
    joint = links.SPECIMENS[tube].joint
    xg, wg = np.polynomial.legendre.leggauss(40)
    x = 0.5 * joint.overlap * (xg + 1)
    force = 3000.0
    total = 0.5 * joint.overlap * np.sum(wg * joint.shear_stress(x, force)) * joint.width
    assert total == pytest.approx(force, rel=1e-9)
    grid = np.linspace(0, joint.overlap, 201)
    tau = joint.shear_stress(grid, force)
    assert joint.e1t1 < joint.e2t2
    assert tau[0] == tau.max() and tau[0] > tau[-1]
    assert tau[-1] > tau[-2] and 0 < np.argmin(tau) < len(tau) - 1
    assert joint.end_slip(force) == pytest.approx(
        tau[0] * joint.thickness / joint.shear_modulus, rel=1e-12)


def test_volkersen_compliant_adhesive_is_uniform_shear():
    """Limit: for a very compliant adhesive (G x 1e-6, omega l ~ 5e-3) the stress is the uniform
    F / (w l) (the error is O((omega l)^2) ~ 1e-5; tolerance 1e-4).
    """
    spec = links.SPECIMENS["18mm"]
    joint = links.LapJoint(spec.joint.width, spec.joint.overlap, spec.joint.e1t1,
                           spec.joint.e2t2, spec.joint.thickness, 0.8e3)
    assert joint.omega * joint.overlap < 1e-2
    tau = joint.shear_stress(np.linspace(0, joint.overlap, 11), 1000.0)
    np.testing.assert_allclose(tau, 1000.0 / (joint.width * joint.overlap), rtol=1e-4)


def test_overlap_elongation_two_ways():
    """The exact stretch across the overlap, ``s(0) + int n2/(E2 t2)`` (closed form), equals
    ``s(l) + int n1/(E1 t1)`` built here by nested Gauss quadrature of tau (1e-9 relative).
    """
    joint = links.SPECIMENS["10mm"].joint
    force, q = 2000.0, 2000.0 / joint.width
    xg, wg = np.polynomial.legendre.leggauss(40)

    def n2(x):
        s = 0.5 * x * (xg + 1)
        return 0.5 * x * np.sum(wg * joint.shear_stress(s, force))

    x = 0.5 * joint.overlap * (xg + 1)
    n1 = np.array([q - n2(xi) for xi in x])
    stretch1 = 0.5 * joint.overlap * np.sum(wg * n1) / joint.e1t1
    slip_l = joint.shear_stress(joint.overlap, force) * joint.thickness / joint.shear_modulus
    assert joint.overlap_elongation(force) == pytest.approx(slip_l + stretch1, rel=1e-9)


@pytest.mark.parametrize("tube, exact", [("18mm", 0.653), ("10mm", 0.531)])
def test_table1_error_ratio_and_corrected_model(tube, exact):
    """Thesis Table 1 and eqs. 44-45: ER = 1 - dl_theory / dl_exp is 65 % / 53 % as printed
    (0.653 / 0.531 to three decimals, also row by row), and the default CFRP link of the 70 mm
    specimen reproduces the experimental elongations at 1, 3 and 5 kN within 0.5 % (Table 1's
    theoretical values are rounded to 3-4 digits).  The strain column is dl_exp / 70 mm.
    """
    row = links.TABLE_1[tube]
    er = links.table_error_ratio(tube)
    assert round(100 * er) == round(100 * row["error_printed"])
    assert round(er, 3) == exact
    assert np.all(np.round(links.error_ratio(row["dl_theory"], row["dl_exp"]), 3) == exact)
    np.testing.assert_allclose(np.array(row["dl_exp"]) / row["strain"], links.SPECIMEN_LENGTH,
                               rtol=2e-3)
    k = links.cfrp_link_stiffness(tube)
    np.testing.assert_allclose(np.array(row["load"]) / k, row["dl_exp"], rtol=5e-3)
    corrected = np.array(row["dl_theory"]) / (1 - er)
    np.testing.assert_allclose(corrected, row["dl_exp"], rtol=5e-3)


def test_cfrp_link_model_and_lengths():
    """The Volkersen link model with the chosen specimen geometry lands within 10 % of Table 1's
    theory at 1 kN (the abstract does not give the geometry, so this only checks plausibility);
    ER scales it as eq. 45; a longer default link adds the tube compliance ``dL / (E A)``,
    corrected by ER or not (closed form, 1e-12).
    """
    for tube in ("18mm", "10mm"):
        spec = links.SPECIMENS[tube]
        assert spec.theoretical_elongation(1e3) == pytest.approx(
            links.TABLE_1[tube]["dl_theory"][0], rel=0.10)
        er = links.table_error_ratio(tube)
        corrected = links.CfrpLink(**{**spec.__dict__, "error_ratio": er})
        assert corrected.elongation(1e3) == pytest.approx(
            spec.theoretical_elongation(1e3) / (1 - er), rel=1e-12)
        c70 = 1 / links.cfrp_link_stiffness(tube)
        c_tube = 0.28 / (spec.tube_modulus * spec.tube_area)
        assert 1 / links.cfrp_link_stiffness(tube, 0.35) == pytest.approx(
            c70 + c_tube / (1 - er), rel=1e-12)
        assert 1 / links.cfrp_link_stiffness(tube, 0.35, correct_tube=False) == pytest.approx(
            c70 + c_tube, rel=1e-12)
    with pytest.raises(InputError, match="not in thesis Table 1"):
        links.cfrp_link_stiffness("12mm")
    with pytest.raises(InputError, match="must exceed"):
        links.cfrp_link_stiffness("18mm", 0.03)


# ------------------------------------------------------------------------------- steering

def test_pinion_torque_virtual_work():
    """Virtual work: T d(delta_sw) = F_rack dx_rack with x_rack = c_factor delta_sw
    (vehicle.steering), for the default car's c_factor (1e-12 relative).
    """
    c_factor, f_rack = 0.02546, 740.0
    torque = links.pinion_torque(f_rack, c_factor)
    d_sw = 1e-3
    x_rack = lambda sw: c_factor * sw       # noqa: E731 -- the steering relation itself
    assert torque * d_sw == pytest.approx(f_rack * (x_rack(0.3 + d_sw) - x_rack(0.3)), rel=1e-9)
    sym = ca.SX.sym("f")
    assert float(ca.Function("t", [sym], [links.pinion_torque(sym, c_factor)])(f_rack)) == \
        pytest.approx(torque, rel=1e-12)


def test_rack_force_from_tie_rod(amat):
    """The rack takes the reaction of the tie rod's pull on the upright: its y component with
    the opposite sign (Newton's third law, 1e-12 relative).
    """
    t = links.link_loads(amat, [300.0, 1200.0, 0.0], [0.0, 0.0, 40.0])[4]
    e = (np.array(Q_) - np.array(R_)) / LENGTHS[4]
    on_upright = t * (np.array(R_) - np.array(Q_)) / LENGTHS[4]
    assert links.rack_force(t, e) == pytest.approx(-on_upright[1], rel=1e-12)


def test_shaft_torsion_closed_form():
    """k = G J / L with J = int 2 pi r^3 dr over the annulus (Gauss quadrature, exact for the
    polynomial: 1e-12); a steel 20x16 mm shaft 0.5 m long: ~1471 N m/rad.
    """
    g, d_out, d_in, length = 79.3e9, 0.020, 0.016, 0.5
    xg, wg = np.polynomial.legendre.leggauss(4)
    r = 0.25 * (d_out - d_in) * (xg + 1) + d_in / 2
    j = 0.25 * (d_out - d_in) * np.sum(wg * 2 * math.pi * r**3)
    k = links.shaft_torsion_stiffness(g, d_out, d_in, length)
    assert k == pytest.approx(g * j / length, rel=1e-12)
    assert k == pytest.approx(1471.0, rel=1e-3)
    with pytest.raises(InputError, match="steering shaft"):
        links.shaft_torsion_stiffness(g, 0.016, 0.020, length)
