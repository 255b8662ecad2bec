"""Tests of vehicle/tyre.py: Magic Formula MF6.1 / MF5.2 (PAC2002) from .tir files.

Independent references are the closed-form Magic Formula quantities of Pacejka, *Tyre and
Vehicle Dynamics* (3rd ed., 2012), written out again here from the file's own coefficients
(read straight from :class:`TirData`, not through :class:`MagicFormula`), plus exact symmetry
identities of the ISO 8855 axis system.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from ocp.errors import InputError
from vehicle.tyre import MagicFormula, TirData, read_tir

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "vehicle" / "data" / "fs_10in.tir"
PAC2002 = ROOT / "tests" / "data" / "pac2002_test.tir"
FILES = [SHIPPED, PAC2002]


@pytest.fixture(scope="module")
def tyres() -> dict[Path, MagicFormula]:
    """One MagicFormula per test file (built once: the ca.Function is cached)."""
    return {path: MagicFormula(read_tir(path)) for path in FILES}


def _c(tir: TirData, key: str, default: float = 0.0) -> float:
    """Coefficient of the file (0 when absent)."""
    return float(tir.get(key, default))


def _load(tir: TirData, f_z: float) -> tuple[float, float]:
    """Fz0' = FNOMIN·LFZO and dfz = (Fz − Fz0')/Fz0' (Pacejka 4.E1, 4.E2a)."""
    fz0 = _c(tir, "FNOMIN") * _c(tir, "LFZO", 1.0)
    return fz0, (f_z - fz0) / fz0


def _dpi(tir: TirData) -> float:
    """(p − p0)/p0 (4.E2b), 0 without pressure data."""
    p0 = _c(tir, "NOMPRES", 0.0)
    return (_c(tir, "INFLATION_PRESSURE", p0) - p0) / p0 if p0 else 0.0


def _k_ya_closed_form(tir: TirData, f_z: float) -> float:
    """K_yα at γ = 0: MF6.1 (4.E25) with PKY4, PPY1, PPY2; MF5.2 sin(2 atan(Fz/(PKY2 Fz0')))."""
    fz0, _ = _load(tir, f_z)
    pky1, pky2, lky = _c(tir, "PKY1"), _c(tir, "PKY2"), _c(tir, "LKY", 1.0)
    if _c(tir, "FITTYP") in (61, 62):
        dpi = _dpi(tir)
        return (pky1 * fz0 * (1 + _c(tir, "PPY1") * dpi) * lky
                * math.sin(_c(tir, "PKY4", 2.0)
                           * math.atan(f_z / (pky2 * (1 + _c(tir, "PPY2") * dpi) * fz0))))
    return pky1 * fz0 * math.sin(2 * math.atan(f_z / (pky2 * fz0))) * lky


def _k_xk_closed_form(tir: TirData, f_z: float) -> float:
    """K_xκ = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz)(1 + PPX1 dpi + PPX2 dpi²) λ_Kxκ (4.E15)."""
    _, dfz = _load(tir, f_z)
    dpi = _dpi(tir)
    return (f_z * (_c(tir, "PKX1") + _c(tir, "PKX2") * dfz) * math.exp(_c(tir, "PKX3") * dfz)
            * (1 + _c(tir, "PPX1") * dpi + _c(tir, "PPX2") * dpi ** 2) * _c(tir, "LKX", 1.0))


# ----------------------------------------------------------------------------- stiffnesses
@pytest.mark.parametrize("path", FILES, ids=["MF6.1", "PAC2002"])
def test_cornering_stiffness_matches_closed_form(tyres, path):
    """Central difference (h = 1e-6 rad) of f_y at α_y = α + S_Hy = 0, κ = γ = 0, Fz = FNOMIN.

    Reference: K_yα of (4.E25) written in `_k_ya_closed_form`; S_Hy = (PHY1 + PHY2 dfz) λ_Hy
    at γ = 0 (4.E27).  Tolerance 1e-6 relative (difference error ~ (B h)² ~ 1e-10).
    """
    mf, tir = tyres[path], tyres[path].tir
    f_z = _c(tir, "FNOMIN")
    _, dfz = _load(tir, f_z)
    a0 = -(_c(tir, "PHY1") + _c(tir, "PHY2") * dfz) * _c(tir, "LHY", 1.0)
    h = 1e-6
    slope = (mf.forces(0.0, a0 + h, 0.0, f_z)[1] - mf.forces(0.0, a0 - h, 0.0, f_z)[1]) / (2 * h)
    expected = _k_ya_closed_form(tir, f_z)
    assert expected < 0                                  # ISO file: PKY1 < 0
    assert slope == pytest.approx(expected, rel=1e-6)
    assert mf.cornering_stiffness(f_z) == pytest.approx(-expected, rel=1e-9)


@pytest.mark.parametrize("path", FILES, ids=["MF6.1", "PAC2002"])
def test_slip_stiffness_matches_closed_form(tyres, path):
    """Central difference of f_x at κ_x = κ + S_Hx = 0, α = γ = 0, Fz = FNOMIN.

    Reference: K_xκ (4.E15) in `_k_xk_closed_form`, S_Hx = (PHX1 + PHX2 dfz) λ_Hx (4.E17).
    Tolerance 1e-6 relative.
    """
    mf, tir = tyres[path], tyres[path].tir
    f_z = _c(tir, "FNOMIN")
    _, dfz = _load(tir, f_z)
    k0 = -(_c(tir, "PHX1") + _c(tir, "PHX2") * dfz) * _c(tir, "LHX", 1.0)
    h = 1e-6
    slope = (mf.forces(k0 + h, 0.0, 0.0, f_z)[0] - mf.forces(k0 - h, 0.0, 0.0, f_z)[0]) / (2 * h)
    expected = _k_xk_closed_form(tir, f_z)
    assert slope == pytest.approx(expected, rel=1e-6)
    assert mf.slip_stiffness(f_z) == pytest.approx(expected, rel=1e-9)


# ----------------------------------------------------------------------------- peak friction
@pytest.mark.parametrize("path", FILES, ids=["MF6.1", "PAC2002"])
@pytest.mark.parametrize("f_z", [500.0, 700.0, 1400.0])
def test_peak_lateral_force_is_d(tyres, path, f_z):
    """max over α ∈ [−25°, 25°] (0.005° steps) of |f_y − S_Vy| equals D_y = μ_y F_z.

    Reference: the Magic Formula sine has amplitude D when E < 1 (4.E19); μ_y = (PDY1 + PDY2
    dfz) λ_μy at γ = 0 (4.E23); S_Vy = Fz (PVY1 + PVY2 dfz) λ_Vy λ_μy (4.E28, MF5.2 form; 0 for
    the shipped file).  Tolerance 0.5 %.
    """
    mf, tir = tyres[path], tyres[path].tir
    _, dfz = _load(tir, f_z)
    lmuy = _c(tir, "LMUY", 1.0)
    s_vy = f_z * (_c(tir, "PVY1") + _c(tir, "PVY2") * dfz) * _c(tir, "LVY", 1.0) * lmuy
    mu_y = (_c(tir, "PDY1") + _c(tir, "PDY2") * dfz) * lmuy
    alpha = np.radians(np.linspace(-25.0, 25.0, 10001))
    f_y = mf.forces(0.0, alpha, 0.0, f_z)[1]
    assert np.max(np.abs(f_y - s_vy)) / f_z == pytest.approx(mu_y, rel=5e-3)
    assert mf.peak_friction(f_z) == pytest.approx(mu_y, rel=1e-12)


def test_shipped_tyre_is_a_plausible_fs_slick(tyres):
    """μ_y(700 N) in [1.5, 1.7] (fs-vehicle-figures.md), falling with load, peak α in 5°-9°.

    Reference: published FS slick figures (1.5-1.7 near 650-700 N); sweep 0-20° in 0.002°.
    """
    mf = tyres[SHIPPED]
    alpha = np.radians(np.linspace(0.0, 20.0, 10001))
    mu = []
    for f_z in (700.0, 1050.0, 1400.0):
        f_y = mf.forces(0.0, alpha, 0.0, f_z)[1]
        mu.append(np.max(-f_y) / f_z)
        if f_z == 700.0:
            assert 5.0 <= math.degrees(alpha[np.argmax(-f_y)]) <= 9.0
    assert 1.5 <= mu[0] <= 1.7
    assert mu[0] > mu[1] > mu[2]
    assert 20e3 <= mf.cornering_stiffness(700.0) <= 25e3


# ----------------------------------------------------------------------------- combined slip
@pytest.mark.parametrize("path", FILES, ids=["MF6.1", "PAC2002"])
def test_combined_slip_lowers_both_forces(tyres, path):
    """At α = 5°, κ = 0.05: |f_x| < |f_x(κ, 0)| and |f_y| < |f_y(0, α)| (G_xα, G_yκ < 1)."""
    mf = tyres[path]
    f_z, alpha, kappa = _c(mf.tir, "FNOMIN"), math.radians(5.0), 0.05
    f_x, f_y = mf.forces(kappa, alpha, 0.0, f_z)
    assert abs(f_x) < abs(mf.forces(kappa, 0.0, 0.0, f_z)[0])
    assert abs(f_y) < abs(mf.forces(0.0, alpha, 0.0, f_z)[1])


# ----------------------------------------------------------------------------- symmetry, signs
def test_shipped_tyre_is_side_symmetric(tyres):
    """Shipped file has no asymmetric terms: f_y(κ, −α, −γ) = −f_y(κ, α, γ), f_x unchanged.

    Reference: mirror symmetry in the x-z plane; tolerance 1e-9 relative (+1e-9 N).
    """
    mf = tyres[SHIPPED]
    k, a, g = np.meshgrid([-0.1, 0.0, 0.07], np.radians([-9, -2, 0, 3, 12]), np.radians([-2, 0, 1]))
    f_x, f_y = mf.forces(k, a, g, 800.0)
    f_xm, f_ym = mf.forces(k, -a, -g, 800.0)
    np.testing.assert_allclose(f_ym, -f_y, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(f_xm, f_x, rtol=1e-9, atol=1e-9)


def test_opposite_side_is_the_mirror_image(tyres):
    """Asymmetric PAC2002 file: left f_y(κ, α, γ) = −right f_y(κ, −α, −γ), f_x equal; 1e-12.

    Reference: the definition of mounting on the other side (mirror in the x-z plane).  The
    file really is asymmetric (checked first), so the identity is not trivially satisfied.
    """
    mf = tyres[PAC2002]
    k, a, g = np.meshgrid([-0.1, 0.0, 0.07], np.radians([-9, -2, 0, 3, 12]), np.radians([-2, 0, 1]))
    f_x, f_y = mf.forces(k, a, g, 900.0, side="left")
    assert np.max(np.abs(mf.forces(k, -a, -g, 900.0)[1] + f_y)) > 1.0
    f_xr, f_yr = mf.forces(k, -a, -g, 900.0, side="right")
    np.testing.assert_allclose(f_yr, -f_y, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f_xr, f_x, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("side", ["left", "right"])
def test_iso_8855_signs(tyres, side):
    """ISO 8855: α > 0 → f_y < 0; κ > 0 → f_x > 0; γ > 0 (top to −y) at α = 0 → f_y < 0."""
    mf = tyres[SHIPPED]
    assert mf.forces(0.0, math.radians(3.0), 0.0, 700.0, side=side)[1] < 0
    assert mf.forces(0.0, math.radians(-3.0), 0.0, 700.0, side=side)[1] > 0
    assert mf.forces(0.05, 0.0, 0.0, 700.0, side=side)[0] > 0
    assert mf.forces(-0.05, 0.0, 0.0, 700.0, side=side)[0] < 0
    assert mf.forces(0.0, 0.0, math.radians(2.0), 700.0, side=side)[1] < 0


# ----------------------------------------------------------------------------- smoothness
def test_lifted_wheel_gives_small_finite_force_and_gradient(tyres):
    """f_z = 0 and −100 N: finite forces below 50 N and a finite CasADi Jacobian."""
    mf = tyres[PAC2002]
    x = ca.SX.sym("x", 4)
    f_x, f_y = mf.forces(x[0], x[1], x[2], x[3], side="right")
    jac = ca.Function("jacobian_f", [x], [ca.jacobian(ca.vertcat(f_x, f_y), x)])
    for f_z in (0.0, -100.0):
        for kappa, alpha in ((0.0, 0.0), (0.1, 0.1), (-0.3, -0.2)):
            forces = np.array(mf.forces(kappa, alpha, 0.01, f_z))
            assert np.all(np.isfinite(forces)) and np.hypot(*forces) < 50.0
            assert np.all(np.isfinite(jac([kappa, alpha, 0.01, f_z]).full()))


def test_symbolic_mx_and_float_paths_agree(tyres):
    """MX expressions, the ca.Function and the float path give the same numbers (1e-12)."""
    mf = tyres[SHIPPED]
    sym = ca.MX.sym("s", 6)
    f_x, f_y = mf.forces(*[sym[i] for i in range(6)], side="right")
    value = [0.04, -0.06, 0.01, 900.0, 0.9, 0.8]
    out = ca.Function("g", [sym], [f_x, f_y])(value)
    floats = mf.forces(*value, side="right")
    assert float(out[0]) == pytest.approx(floats[0], rel=1e-12)
    assert float(out[1]) == pytest.approx(floats[1], rel=1e-12)


def test_friction_scaling_parameters(tyres):
    """lambda_mu_y = 0.5 halves the peak of f_y (MF6.1: S_Vy = 0 at γ = 0); 1 % tolerance."""
    mf = tyres[SHIPPED]
    alpha = np.radians(np.linspace(0.0, 30.0, 3001))
    full = np.max(-mf.forces(0.0, alpha, 0.0, 700.0)[1])
    half = np.max(-mf.forces(0.0, alpha, 0.0, 700.0, lambda_mu_y=0.5)[1])
    assert half == pytest.approx(0.5 * full, rel=1e-2)
    over = MagicFormula(read_tir(SHIPPED, overrides={"lmuy": 0.5}))
    assert over.peak_friction(700.0) == pytest.approx(0.8, rel=1e-12)


def test_function_names(tyres):
    """ca.Function 'tyre' with the documented input and output names."""
    f = tyres[SHIPPED].function("right")
    assert f.name() == "tyre"
    assert f.name_in() == ["kappa", "alpha", "gamma", "f_z", "lambda_mu_x", "lambda_mu_y"]
    assert f.name_out() == ["f_x", "f_y", "m_z"]
    f_x, f_y, m_z = f(0.03, 0.05, 0.01, 650.0, 1.0, 1.0)
    assert float(m_z) == pytest.approx(
        tyres[SHIPPED].aligning_moment(0.03, 0.05, 0.01, 650.0, side="right"), rel=1e-12)
    assert (float(f_x), float(f_y)) == pytest.approx(
        tyres[SHIPPED].forces(0.03, 0.05, 0.01, 650.0, side="right"), rel=1e-12)


# ----------------------------------------------------------------------------- aligning moment
def _trail_closed_form(tir: TirData, f_z: float) -> float:
    """D_t(α → 0) at γ = 0, MF6.1 (4.E42-4.E43): Fz (R0/Fz0')(QDZ1 + QDZ2 dfz)(1 − PPZ1 dpi) λ_t."""
    fz0, dfz = _load(tir, f_z)
    return (f_z * _c(tir, "UNLOADED_RADIUS") / fz0 * (_c(tir, "QDZ1") + _c(tir, "QDZ2") * dfz)
            * (1 - _c(tir, "PPZ1") * _dpi(tir)) * _c(tir, "LTR", 1.0))


@pytest.mark.parametrize("f_z", [500.0, 700.0, 1400.0])
def test_pneumatic_trail_at_small_slip_matches_closed_form(tyres, f_z):
    """Shipped (symmetric) file, κ = γ = 0, α = 1e-4 rad: −m_z/f_y = D_t(α→0), 1e-6 relative.

    With no shifts (QHZ*, PHY*, PVY* = 0), no residual moment (QDZ6/7 = 0, γ = 0) and F_x = 0,
    m_z = −t F_y exactly, and t(α) = D_t (1 − (B_t C_t α)²/2 + ...) cos α: the bias at
    α = 1e-4 is about (4.5·1.8·1e-4)²/2 ≈ 3e-7 < 1e-6.
    """
    mf, tir = tyres[SHIPPED], tyres[SHIPPED].tir
    alpha = 1e-4
    f_y = mf.forces(0.0, alpha, 0.0, f_z)[1]
    m_z = mf.aligning_moment(0.0, alpha, 0.0, f_z)
    expected = _trail_closed_form(tir, f_z)
    assert expected > 0
    assert -m_z / f_y == pytest.approx(expected, rel=1e-6)


def _trail_zero(tir: TirData, f_z: float) -> float:
    """Slip angle where C_t atan(B_t x − E_t(B_t x − atan B_t x)) = π/2 (γ = 0, MF6.1, 4.E73).

    B_t = (QBZ1 + QBZ2 dfz + QBZ3 dfz²) λ_Kyα/λ_μy, E_t = QEZ1 + QEZ2 dfz + QEZ3 dfz² (QEZ4 = 0);
    solved by bisection, the argument being increasing for E_t ≤ 1.
    """
    _, dfz = _load(tir, f_z)
    b_t = ((_c(tir, "QBZ1") + _c(tir, "QBZ2") * dfz + _c(tir, "QBZ3") * dfz ** 2)
           * _c(tir, "LKY", 1.0) / _c(tir, "LMUY", 1.0))
    e_t = _c(tir, "QEZ1") + _c(tir, "QEZ2") * dfz + _c(tir, "QEZ3") * dfz ** 2
    target = math.tan(math.pi / (2 * _c(tir, "QCZ1")))
    lo, hi = 0.0, 1.0
    for _ in range(100):
        x = 0.5 * (lo + hi)
        bx = b_t * x
        lo, hi = (x, hi) if bx - e_t * (bx - math.atan(bx)) < target else (lo, x)
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("side", ["left", "right"])
def test_aligning_moment_sign(tyres, side):
    """ISO 8855, z up: α > 0 → f_y < 0 and m_z = −t f_y > 0 (turns the wheel towards v).

    The trail t = −m_z/f_y is positive at small slip; m_z changes sign exactly where the
    closed-form trail cosine does (`_trail_zero`, here ≈ 8.1°, beyond the f_y peak at ≈ 7°).
    """
    mf = tyres[SHIPPED]
    for deg in (0.5, 3.0, 6.0):
        a = math.radians(deg)
        assert mf.forces(0.0, a, 0.0, 700.0, side=side)[1] < 0
        assert mf.aligning_moment(0.0, a, 0.0, 700.0, side=side) > 0
        assert mf.aligning_moment(0.0, -a, 0.0, 700.0, side=side) < 0
    a = 0.01
    trail = -mf.aligning_moment(0.0, a, 0.0, 700.0, side=side) / mf.forces(
        0.0, a, 0.0, 700.0, side=side)[1]
    assert trail > 0
    zero = _trail_zero(mf.tir, 700.0)
    assert math.radians(7.0) < zero < math.radians(10.0)
    assert mf.aligning_moment(0.0, zero - 1e-4, 0.0, 700.0, side=side) > 0
    assert mf.aligning_moment(0.0, zero + 1e-4, 0.0, 700.0, side=side) < 0


def test_shipped_aligning_moment_is_side_symmetric(tyres):
    """Shipped file: m_z(κ, −α, −γ) = −m_z(κ, α, γ), 1e-9 relative (+1e-9 N m)."""
    mf = tyres[SHIPPED]
    k, a, g = np.meshgrid([-0.1, 0.0, 0.07], np.radians([-9, -2, 0, 3, 12]), np.radians([-2, 0, 1]))
    m_z = mf.aligning_moment(k, a, g, 800.0)
    np.testing.assert_allclose(mf.aligning_moment(k, -a, -g, 800.0), -m_z, rtol=1e-9, atol=1e-9)


def test_opposite_side_aligning_moment_is_the_mirror_image(tyres):
    """Asymmetric PAC2002 file: right m_z(κ, −α, −γ) = −left m_z(κ, α, γ), 1e-12.

    The file's m_z really is asymmetric (checked first: QHZ*, QDZ6, QEZ4, SSZ1, PHY1, ...).
    """
    mf = tyres[PAC2002]
    k, a, g = np.meshgrid([-0.1, 0.0, 0.07], np.radians([-9, -2, 0, 3, 12]), np.radians([-2, 0, 1]))
    m_z = mf.aligning_moment(k, a, g, 900.0, side="left")
    assert np.max(np.abs(mf.aligning_moment(k, -a, -g, 900.0) + m_z)) > 0.5
    m_zr = mf.aligning_moment(k, -a, -g, 900.0, side="right")
    np.testing.assert_allclose(m_zr, -m_z, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("kappa", [-0.1, -0.03, 0.03, 0.1])
def test_combined_slip_lowers_trail_moment(tyres, kappa):
    """Shipped file, α = 3°, γ = 0: |−t F'_y| at κ ≠ 0 is below |m_z| at κ = 0 (4.E71-4.E77).

    α_t,eq = sqrt(α² + (K_xκ κ/K_yα)²) > α moves t down its falling cosine and |F'_y| =
    G_yκ |F_y0| < |F_y0|.  The trail part is m_z − s f_x with s = R0 SSZ2 f_y/Fz0' (SSZ1, SSZ3
    terms 0 here, 4.E76).  The whole m_z need not fall: s f_x adds to it when driving and
    subtracts when braking; with the shipped file's symmetry (trail part and f_y even in κ, f_x
    odd) m_z(κ) − m_z(−κ) = 2 s f_x(κ).
    """
    mf, tir = tyres[SHIPPED], tyres[SHIPPED].tir
    alpha, f_z = math.radians(3.0), 700.0
    fz0, _ = _load(tir, f_z)
    f_x, f_y = mf.forces(kappa, alpha, 0.0, f_z)
    m_z = mf.aligning_moment(kappa, alpha, 0.0, f_z)
    arm = _c(tir, "UNLOADED_RADIUS") * _c(tir, "SSZ2") * f_y / fz0 * _c(tir, "LS", 1.0)
    pure = mf.aligning_moment(0.0, alpha, 0.0, f_z)
    assert pure > 0
    assert 0 < m_z - arm * f_x < pure
    assert abs(arm * f_x) > 0.1
    m_z_mirror = mf.aligning_moment(-kappa, alpha, 0.0, f_z)
    assert m_z - m_z_mirror == pytest.approx(2 * arm * f_x, rel=1e-9)


def test_lifted_wheel_gives_small_finite_aligning_moment(tyres):
    """f_z = 0 and −100 N: finite |m_z| < 1 N m and a finite CasADi gradient (both files)."""
    for path in FILES:
        mf = tyres[path]
        x = ca.SX.sym("x", 4)
        m_z = mf.aligning_moment(x[0], x[1], x[2], x[3], side="right")
        grad = ca.Function("grad_m_z", [x], [ca.gradient(m_z, x)])
        for f_z in (0.0, -100.0):
            for kappa, alpha in ((0.0, 0.0), (0.1, 0.1), (-0.3, -0.2)):
                value = mf.aligning_moment(kappa, alpha, 0.01, f_z, side="right")
                assert math.isfinite(value) and abs(value) < 1.0
                assert np.all(np.isfinite(grad([kappa, alpha, 0.01, f_z]).full()))


def test_aligning_moment_gradient_is_finite_at_zero_slip(tyres):
    """The smoothed α_eq (4.E77-78) keeps the Hessian finite at κ = α = γ = 0."""
    mf = tyres[PAC2002]
    x = ca.SX.sym("x", 4)
    m_z = mf.aligning_moment(x[0], x[1], x[2], x[3])
    hess = ca.Function("hessian_m_z", [x], [ca.hessian(m_z, x)[0]])
    for point in ([0.0, 0.0, 0.0, 1100.0], [0.05, 0.0, 0.0, 1100.0], [0.0, 1e-7, 0.0, 900.0]):
        assert np.all(np.isfinite(hess(point).full()))


def test_aligning_moment_symbolic_and_float_paths_agree(tyres):
    """MX expression and float path give the same m_z (1e-12)."""
    mf = tyres[PAC2002]
    sym = ca.MX.sym("s", 6)
    m_z = mf.aligning_moment(*[sym[i] for i in range(6)], side="right")
    value = [0.04, -0.06, 0.01, 900.0, 0.9, 0.8]
    out = float(ca.Function("g", [sym], [m_z])(value))
    assert out == pytest.approx(mf.aligning_moment(*value, side="right"), rel=1e-12)


def test_shipped_aligning_moment_is_plausible(tyres):
    """700 N, κ = γ = 0: trail 15-25 mm, peak m_z 20-35 N m at α in 3°-4°, m_z(7°) < 35 % peak.

    Reference: the targets stated in the file header (illustrative project choice).
    """
    mf = tyres[SHIPPED]
    alpha = np.radians(np.linspace(0.0, 15.0, 7501))
    m_z = mf.aligning_moment(0.0, alpha, 0.0, 700.0)
    peak = np.argmax(np.abs(m_z))
    assert 0.015 <= _trail_closed_form(mf.tir, 700.0) <= 0.025
    assert 20.0 <= m_z[peak] <= 35.0
    assert 3.0 <= math.degrees(alpha[peak]) <= 4.0
    assert abs(mf.aligning_moment(0.0, math.radians(7.0), 0.0, 700.0)) < 0.35 * m_z[peak]


# ----------------------------------------------------------------------------- reading, errors
def test_reader_sections_strings_and_tables():
    """Quoted strings, case-insensitive keys, [SHAPE] table rows ignored, comments stripped."""
    tir = read_tir(PAC2002)
    assert tir.get("tyreside") == "LEFT"
    assert tir.get("PROPERTY_FILE_FORMAT") == "PAC2002"
    assert tir.sections["VERTICAL"]["FNOMIN"] == 1100.0
    assert tir.sections["SHAPE"] == {}
    assert tir.get("NOT_THERE", None) is None
    assert MagicFormula(tir).version == "MF5.2"
    assert MagicFormula(read_tir(SHIPPED)).version == "MF6.1"


def _broken(tmp_path: Path, pattern: str, replacement: str) -> Path:
    """Copy of the shipped file with one regex substitution (must match once)."""
    text, count = re.subn(pattern, replacement, SHIPPED.read_text(), flags=re.M)
    assert count == 1
    path = tmp_path / "broken.tir"
    path.write_text(text)
    return path


def test_error_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"tyre file '.*x\.tir' does not exist; give the path"):
        read_tir(tmp_path / "x.tir")


@pytest.mark.parametrize("pattern, replacement, match", [
    (r"^\[LATERAL_COEFFICIENTS\]", "[LATERAL]",
     r"broken\.tir' has no \[LATERAL_COEFFICIENTS\] section"),
    (r"^FITTYP\s*=\s*61", "FITTYP = 5", r"broken\.tir': FITTYP = 5 is not supported"),
    (r"^PDY1\s*=\s*1\.60", "PDY1 = 1.6O",
     r"\[LATERAL_COEFFICIENTS\] PDY1 = '1\.6O' is not a num"),
    (r"^PKY1\s*=.*$", "", r"broken\.tir' has no required coefficient PKY1"),
    (r"^LENGTH\s*=\s*'meter'", "LENGTH = 'mm'", r"\[UNITS\] LENGTH = 'mm' is not SI"),
], ids=["missing section", "unsupported FITTYP", "non-numeric value", "missing coefficient",
        "non-SI units"])
def test_error_broken_file(tmp_path, pattern, replacement, match):
    """One edit of the shipped file: one message naming the file, the key and the fault."""
    path = _broken(tmp_path, pattern, replacement)
    with pytest.raises(InputError, match=match):
        read_tir(path)


def test_missing_scaling_section_means_unit_scaling(tmp_path):
    """Documented choice: without [SCALING_COEFFICIENTS] all λ = 1 (same forces here)."""
    path = _broken(tmp_path, r"^\[SCALING_COEFFICIENTS\]", "[SCALING_UNUSED]")
    mf = MagicFormula(read_tir(path, overrides={}))
    assert mf.forces(0.03, 0.05, 0.01, 650.0) == MagicFormula(read_tir(SHIPPED)).forces(
        0.03, 0.05, 0.01, 650.0)




# ------------------------------------------------- every bad .tir is an InputError (issue 11)
@pytest.mark.parametrize("key, value, match", [
    ("QDZ1", "nan", r"line 186: QDZ1 = nan is not a finite number"),
    ("PDY1", "inf", r"line 134: PDY1 = inf is not a finite number"),
    ("KPUMAX", "nan", r"line 75: KPUMAX = nan is not a finite number"),
    ("FNOMIN", "0", r"line 66: FNOMIN = 0\.0 is outside 50 \.\. 20000 \(nominal load, a divisor"),
    ("FNOMIN", "-700", r"line 66: FNOMIN = -700\.0 is outside 50"),
    ("VERTICAL_STIFFNESS", "0", r"line 67: VERTICAL_STIFFNESS = 0\.0 is outside 10000"),
    ("VERTICAL_STIFFNESS", "-1e5", r"line \d+: VERTICAL_STIFFNESS = -100000\.0 is outside"),
    ("PDY1", "0", r"line 134: PDY1 = 0\.0 is outside 0\.1 \.\. 5 \(peak friction mu_y"),
    ("PDY1", "-1.6", r"line \d+: PDY1 = -1\.6 has the wrong sign: the ISO sign convention .* "
                     r"requires PDY1 > 0, 0\.1 \.\. 5 \(the peak friction"),
    ("PKY2", "0", r"line 143: PKY2 = 0\.0: its magnitude must be 0\.01 \.\. 100 \(.*a divisor"),
    ("PKY1", "0", r"line 142: PKY1 = 0\.0: its magnitude must be"),
    ("KPUMAX", "-0.5", r"line \d+: KPUMAX = -0\.5 is outside 0\.001 \.\. 2"),
    ("UNLOADED_RADIUS", "1e30", r"line 49: UNLOADED_RADIUS = 1e\+30 is outside 0\.1 \.\. 1"),
    ("LMUY", "0", r"line 88: LMUY = 0\.0 is outside 0\.001 \.\. 10"),
    ("QBZ1", "1e30", r"line 177: QBZ1 = 1e\+30 is beyond ±10000"),
    ("PCX1", "1e400", r"line 105: PCX1 = inf is not a finite number"),
], ids=lambda v: v if isinstance(v, str) and len(v) < 20 else None)
def test_error_non_physical_coefficient(tmp_path, key, value, match):
    """Non-finite or non-physical coefficients (the issue's NaN QDZ1, FNOMIN <= 0, NaN KPUMAX,
    PDY1 <= 0, zero divisors) name the file, the line and the coefficient, against the ranges of
    vehicle/tyre.py COEFFICIENT_RANGES (Pacejka 2012 ch. 4)."""
    path = _broken(tmp_path, rf"^{key}(\s*=\s*)\S+", rf"{key}\g<1>{value}")
    with pytest.raises(InputError, match=r"tyre file '.*broken\.tir' " + match):
        read_tir(path)


def test_error_override_names_the_vehicle_file():
    """A bad [tyres.overrides] value names the override, not a line of the .tir file."""
    with pytest.raises(InputError, match=r"\(\[tyres\.overrides\] of the vehicle file\): LMUY = "
                                         r"-1\.0 is outside"):
        read_tir(SHIPPED, overrides={"LMUY": -1.0})


def test_error_empty_slip_range(tmp_path):
    path = _broken(tmp_path, r"^KPUMIN(\s*=\s*)\S+", r"KPUMIN\g<1>-0.3")
    path.write_text(path.read_text().replace("KPUMAX                   = 0.3",
                                             "KPUMAX                   = 0.0005"))
    with pytest.raises(InputError, match=r"KPUMAX = 0\.0005 is outside 0\.001"):
        read_tir(path)


@pytest.mark.parametrize("pattern, replacement, match", [
    (r"^(PDY1\s*=\s*1\.60.*)$", r"\1\nPDY1 = 1.2",
     r"line 135: PDY1 is given again \(first on line 134, \[LATERAL_COEFFICIENTS\]\)"),
    (r"^(QDZ1\s*=.*)$", r"\1\n[LATERAL_COEFFICIENTS]\nPDY1 = 1.2",
     r"line 188: PDY1 is given again \(first on line 134"),
    (r"^FNOMIN\s*=.*$", "FNOMIN =", r"line 66: FNOMIN has no value \(the line is cut"),
    (r"^FNOMIN\s*=.*$", "FNOMIN = $ nominal load", r"line 66: FNOMIN has no value"),
    (r"^FNOMIN\s*=.*$", "FNOM", r"line 66: cannot read 'FNOM'"),
], ids=["duplicate", "duplicate in another section", "cut after =", "only a comment",
        "cut in the key"])
def test_error_duplicate_or_truncated_line(tmp_path, pattern, replacement, match):
    """A coefficient given twice (the last used to win silently) and a line cut short (an
    IndexError before) are InputErrors naming the line."""
    path = _broken(tmp_path, pattern, replacement)
    with pytest.raises(InputError, match=r"tyre file '.*broken\.tir' " + match):
        read_tir(path)


def test_error_truncated_file(tmp_path):
    """The shipped file cut in the middle of its lateral section: a missing coefficient."""
    text = SHIPPED.read_text()
    path = tmp_path / "cut.tir"
    path.write_text(text[:text.index("\nPKY1 ") + 1])
    with pytest.raises(InputError, match=r"cut\.tir' has no required coefficient PKY1"):
        read_tir(path)


@pytest.mark.parametrize("content, match", [
    (None, r"is a directory; give the path of a Magic Formula \.tir property file"),
    (b"[MODEL]\0\0", r"is a binary file"),
    (b"$ \xff\n", r"is not UTF-8 text \(byte 0xff at offset 2\)"),
    (b"$" * 1_000_001, r"has 1000001 bytes, more than the 1000000 bytes"),
], ids=["directory", "binary", "not utf-8", "huge"])
def test_error_file_not_text(tmp_path, content, match):
    path = tmp_path / "t.tir"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    with pytest.raises(InputError, match=r"tyre file '.*t\.tir' " + match):
        read_tir(path)


def test_error_unreadable(tmp_path, monkeypatch):
    """PermissionError (made by ``open``: the tests run as root) is an InputError."""
    import vehicle.files

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(vehicle.files, "open", refuse, raising=False)
    with pytest.raises(InputError, match=r"tyre file '.*' cannot be read \(Permission denied\)"):
        read_tir(SHIPPED)


def test_shipped_files_pass_every_range():
    """Both shipped files pass the coefficient checks (read_tir runs them), and every
    coefficient they hold that has a declared range is inside it (checked again here, apart
    from read_tir, against the table)."""
    from vehicle.tyre import COEFFICIENT_RANGES
    for path in FILES:
        tir = read_tir(path)
        for key, (lo, hi, _) in COEFFICIENT_RANGES.items():
            value = tir.get(key, None)
            if value is not None:
                assert lo <= value <= hi, (path.name, key)


def test_derived_radius_out_of_range(tmp_path):
    """A soft tyre under a large nominal load: UNLOADED_RADIUS - FNOMIN / VERTICAL_STIFFNESS =
    0.2032 - 15000 / 1e5 = 0.053 m, inside the file's ranges but no FS loaded radius (hard range
    of tyres.tyre_radius 0.05..0.6 m would just pass: make it 0.2032 - 19000/1e5 = 0.013 m)."""
    from vehicle.model import load
    from vehicle.parameters import DEFAULT_VEHICLE
    tir = _broken(tmp_path, r"^FNOMIN(\s*=\s*)\S+", r"FNOMIN\g<1>19000.0")
    car = DEFAULT_VEHICLE.read_text().replace('tyre_file = "fs_10in.tir"',
                                              f'tyre_file = "{tir.as_posix()}"')
    (tmp_path / "car.toml").write_text(car)
    with pytest.raises(InputError, match=r"tyres\.tyre_radius = 0\.0132 m \(from tyre file "
                                         r"'.*broken\.tir'\) is outside 0\.05 \.\. 0\.6 m"):
        load(tmp_path / "car.toml")


def test_error_slip_range_not_a_number(tmp_path):
    """Regression (found by the fuzz profile of tests/test_inputs_properties.py): KPUMIN = abc
    in [LONG_SLIP_RANGE] was kept as a string and compared with KPUMAX (TypeError); the
    range sections are numeric like the coefficient sections."""
    path = _broken(tmp_path, r"^KPUMIN(\s*=\s*)\S+", r"KPUMIN\g<1>abc")
    with pytest.raises(InputError, match=r"broken\.tir' \[LONG_SLIP_RANGE\] KPUMIN = 'abc' is "
                                         r"not a number"):
        read_tir(path)


def test_error_coefficient_shadowed_from_another_section(tmp_path):
    """Regression (bench/fuzz_inputs.py: a skid-pad of 5.87 s instead of 4.77 s): a line
    'PDY1 = 1' in [MDI_HEADER] was read first by lookups and silently replaced the lateral
    friction 1.6; a coefficient given in two sections is an InputError.  [UNITS] MASS next to
    [INERTIA] MASS (the shipped file) stays allowed."""
    path = _broken(tmp_path, r"^(FILE_FORMAT\s*=.*)$", r"\1\nPDY1 = 1")
    with pytest.raises(InputError, match=r"line 135: PDY1 is given again \(first on line 5, "
                                         r"\[MDI_HEADER\]\)"):
        read_tir(path)
    assert read_tir(SHIPPED).get("MASS") == "kg"


# ------------------------------------------------ [tyres.overrides] keys, signs, soft ranges
def _car(tmp_path: Path, tir: Path = SHIPPED, overrides: str = "") -> Path:
    """The default car with the tyre file ``tir`` and ``overrides`` (TOML lines) in
    [tyres.overrides]."""
    from vehicle.parameters import DEFAULT_VEHICLE
    text = DEFAULT_VEHICLE.read_text().replace('tyre_file = "fs_10in.tir"',
                                               f'tyre_file = "{tir.as_posix()}"')
    if overrides:
        text += f"\n[tyres.overrides]\n{overrides}\n"
    path = tmp_path / "car.toml"
    path.write_text(text)
    return path


def _refused(tmp_path: Path, capsys, monkeypatch, car: Path) -> str:
    """stderr of ``mintime solve skidpad --vehicle car``, which must exit 2 before solving."""
    import mintime.events.run
    from mintime.cli import main

    def no_run(*args, **kwargs):
        raise AssertionError("the file must be refused before solving")
    monkeypatch.setattr(mintime.events.run, "run", no_run)
    assert main(["solve", "skidpad", "--vehicle", str(car), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mintime: error: ") and err.count("\n") == 1 and "Traceback" not in err
    return err


@pytest.mark.parametrize("line, match", [
    ("PDY99 = 1.0", r"PDY99 = 1\.0 is not a coefficient of a Magic Formula \.tir file \(MF "
                    r"5\.2 / 6\.1: .*\) nor a key of this file; correct the name or remove it; "
                    r"did you mean 'PDY3', 'PDY2' or 'PDY1'\?$"),
    ("PYD1 = 1.5", r"PYD1 = 1\.5 is not a coefficient .*; did you mean 'PDY1'\?$"),
    ("lmuyy = 0.9", r"LMUYY = 0\.9 is not a coefficient .*; did you mean 'LMUY', 'LMY' or "
                    r"'LMUX'\?$"),
], ids=["no such coefficient", "two letters swapped", "lower case, one letter too many"])
def test_override_of_no_tir_coefficient_is_refused(tmp_path, capsys, monkeypatch, line, match):
    """An override key that no Magic Formula file has (PDY99) or a misspelt one (PYD1 for PDY1,
    which would be added to the file's coefficients and never read): exit 2, naming the key, its
    value and the close matches (a key with the same letters first)."""
    err = _refused(tmp_path, capsys, monkeypatch, _car(tmp_path, overrides=line))
    where = r"tyre file '.*fs_10in\.tir' \(\[tyres\.overrides\] of the vehicle file\): "
    assert re.search(where + match, err.strip()), err


def test_known_keys_cover_the_files_and_the_model():
    """TIR_KEYS holds every numeric key of both test files and every coefficient
    vehicle/tyre.py reads (found in its source: ``_p("PDX1")``, ``_lam("LMUX")``, ...)."""
    from vehicle import tyre
    from vehicle.tyre import TIR_KEYS
    for path in FILES:
        tir = read_tir(path)
        numeric = {k for values in tir.sections.values() for k, v in values.items()
                   if isinstance(v, float)}
        assert numeric - TIR_KEYS == set(), path.name
    source = Path(tyre.__file__).read_text()
    read = set(re.findall(r"""(?:_p|_lam|\bp|number|_optional|(?<!sections\.)get)"""
                          r"""\(["']([A-Z][A-Z0-9_]+)["']""", source))
    assert len(read) > 100
    assert read - TIR_KEYS == {"TYRESIDE"}    # a string, never a numeric override


def test_overrides_of_scaling_factors_and_of_the_files_own_keys_are_accepted(tmp_path):
    """Scaling factors are coefficients (LKY in the file, LMUV and LGAX of the format though
    not in the file); a numeric key the file itself has may be overridden too."""
    tir = read_tir(SHIPPED, overrides={"LKY": 1.1, "lmuv": 0.9, "LGAX": 1.0})
    assert (tir.get("LKY"), tir.get("LMUV"), tir.get("LGAX")) == (1.1, 0.9, 1.0)
    own = _broken(tmp_path, r"^(FNOMIN\s*=.*)$", r"\1\nTEAM_LOAD_FACTOR = 1.0")
    assert read_tir(own, overrides={"TEAM_LOAD_FACTOR": 2.0}).get("TEAM_LOAD_FACTOR") == 2.0


def test_positive_cornering_stiffness_is_refused(tmp_path, capsys, monkeypatch):
    """PKY1 = 39.0 instead of the file's -39.0 (its header states the ISO convention, PKY1 <
    0): the car would be pushed the way its tyres slide.  Exit 2 naming the file, the line, the
    key, the value and the sign, with K_ya at FNOMIN computed independently from (4.E25):
    39 * 700 N * sin(2 atan(1 / 2)) = 39 * 700 * 0.8 = +21840 N/rad (exact: sin(2 atan x) =
    2x / (1 + x^2)).  The same value as an override names [tyres.overrides]."""
    tir = _broken(tmp_path, r"^PKY1(\s*=\s*)-39\.0", r"PKY1\g<1>39.0")
    err = _refused(tmp_path, capsys, monkeypatch, _car(tmp_path, tir))
    assert re.search(r"tyre file '.*broken\.tir' line 142: PKY1 = 39\.0 has the wrong sign: the "
                     r"ISO sign convention of MF 5\.2 / 6\.1 \.tir files \(TYDEX W axes.*\) "
                     r"requires PKY1 < 0, a negative cornering stiffness .*; it gives K_ya = "
                     r"\+2\.184e\+04 N/rad at FNOMIN\..*give PKY1 = -39\.0", err), err
    err = _refused(tmp_path, capsys, monkeypatch, _car(tmp_path, overrides="PKY1 = 39.0"))
    assert "([tyres.overrides] of the vehicle file): PKY1 = 39.0 has the wrong sign" in err


@pytest.mark.parametrize("key, value, match", [
    ("PKX1", "-40.0", r"line 113: PKX1 = -40\.0 has the wrong sign: .* requires PKX1 > 0, "
                      r"0\.1 \.\. 500 \(the slip stiffness"),
    ("PCY1", "-1.35", r"line 133: PCY1 = -1\.35 has the wrong sign: .* requires PCY1 > 0"),
    ("PCX1", "-1.60", r"line 105: PCX1 = -1\.6 has the wrong sign: .* requires PCX1 > 0"),
    ("PDX1", "-1.60", r"line 106: PDX1 = -1\.6 has the wrong sign: .* requires PDX1 > 0"),
    ("PKY2", "-2.0", r"line 142: PKY1 = -39\.0 with PKY2 = -2\.0 gives K_ya = \+2\.184e\+04 "
                     r"N/rad at FNOMIN; the ISO sign convention .* requires K_ya < 0"),
])
def test_coefficients_of_the_wrong_sign_are_refused(tmp_path, key, value, match):
    """Coefficients whose sign the convention fixes: the shape factors, the peak friction and
    the slip stiffness are positive in it, the cornering stiffness K_ya at FNOMIN negative
    (a negative PKY2 flips it as a positive PKY1 does)."""
    path = _broken(tmp_path, rf"^{key}(\s*=\s*)\S+", rf"{key}\g<1>{value}")
    with pytest.raises(InputError, match=r"tyre file '.*broken\.tir' " + match):
        read_tir(path)


def test_the_sign_rule_is_on_the_cornering_stiffness(tyres):
    """PKY1 = +39 with PKY2 = -2 is the same tyre as -39 with 2 (MF 6.1, PKY4 = 2:
    sin(2 atan(-x)) = -sin(2 atan x)), so it is accepted -- with soft-range warnings for both --
    and gives the same forces (1e-9 relative: one rounding of the sine)."""
    mf = MagicFormula(read_tir(SHIPPED, overrides={"PKY1": 39.0, "PKY2": -2.0}))
    assert len(mf.tir.warnings) == 2
    args = (0.02, np.radians(np.array([-6.0, -1.0, 2.0, 8.0])), 0.01, 800.0)
    assert np.allclose(mf.forces(*args), tyres[SHIPPED].forces(*args), rtol=1e-9, atol=1e-9)


def test_shipped_tyres_have_no_plausibility_warning():
    """Both files sit inside every soft range (PLAUSIBLE_RANGES), checked apart from
    read_tir against the table; the default car's spec has no warning (the tyre's included)."""
    from vehicle.model import load
    from vehicle.tyre import PLAUSIBLE_RANGES
    for path in FILES:
        tir = read_tir(path)
        assert tir.warnings == [], path.name
        for key, (lo, hi, _, scale) in PLAUSIBLE_RANGES.items():
            value = tir.get(key, None)
            if value is not None:
                assert lo <= value * (tir.get(scale, 1.0) if scale else 1.0) <= hi, key
    assert load().warnings == []


def test_implausible_coefficient_warns_and_is_recorded(tmp_path, capsys, monkeypatch):
    """PDY1 = 2.6 (a test-rig friction, inside the hard 0.1 .. 5): the car solves, the warning
    names the override, the value and the usual range 1 .. 2.2, is printed and is in
    summary.json's vehicle_warnings; with LMUY = 0.6 (a friction of 1.56 on the road) there is
    none.  One acceleration solve on 10 intervals without compiling (MINTIME_JIT=0, ~1 s)."""
    import json

    from mintime.cli import main
    from vehicle.model import load
    monkeypatch.setenv("MINTIME_JIT", "0")
    car = _car(tmp_path, overrides="PDY1 = 2.6")
    out = tmp_path / "res"
    assert main(["solve", "acceleration", "--vehicle", str(car), "--intervals", "10", "--out",
                 str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    warning = (f"tyre file '{SHIPPED}' ([tyres.overrides] of the vehicle file): PDY1 = 2.6 is "
               "outside the usual range 1 .. 2.2 ([figs] peak friction of an FS slick on asphalt")
    assert f"mintime: warning: {warning}" in err
    recorded = json.loads((out / "summary.json").read_text())["vehicle_warnings"]
    assert len(recorded) == 1 and recorded[0].startswith(warning)
    assert load(_car(tmp_path, overrides="PDY1 = 2.6\nLMUY = 0.6")).warnings == []


def test_tyre_warnings_follow_a_changed_tyre_file(tmp_path):
    """with_values(tyre_file=...) (a sweep over tyre files) replaces the old file's warnings by
    the new file's: none for the shipped file, one for a copy with PDY1 = 2.4, none again."""
    from vehicle.model import load
    spec = load()
    implausible = _broken(tmp_path, r"^PDY1(\s*=\s*)\S+", r"PDY1\g<1>2.4")
    other = spec.with_values(tyre_file=str(implausible))
    assert len(other.warnings) == 1
    assert re.match(r"tyre file '.*broken\.tir' line 134: PDY1 = 2\.4 is outside the usual range "
                    r"1 \.\. 2\.2", other.warnings[0])
    assert other.with_values(tyre_file=str(SHIPPED)).warnings == []


def test_load_sensitivity_scales_the_file_and_moves_a_zero_from_the_reference(tyres):
    """The load-sensitivity scaling lambda: on the shipped file (PDY2 = -0.15) mu(F_z) is
    PDY1 + lambda PDY2 dfz (closed form of 4.E23, 1e-12); on the same tyre with PDX2 = PDY2 = 0
    it moves the slope from the reference -0.15, so lambda = 1 + 0.16 / 0.15 gives exactly the
    tyre whose PD2 is -0.16 (the hidden car of a load-sensitivity proof on a flat file) and
    lambda = 1 the flat file itself."""
    from vehicle.tyre import LOAD_FALL_REFERENCE
    mf = tyres[SHIPPED]
    f_z = np.array([350.0, 700.0, 1400.0])
    dfz = (f_z - 700.0) / 700.0
    for lam in (0.0, 1.0, 2.0):
        assert mf.peak_friction(f_z, "y", lambda_load_sensitivity=lam) == \
            pytest.approx(1.60 + lam * -0.15 * dfz, rel=1e-12)
    flat = MagicFormula(read_tir(SHIPPED, overrides={"PDX2": 0.0, "PDY2": 0.0}))
    true = MagicFormula(read_tir(SHIPPED, overrides={"PDX2": -0.16, "PDY2": -0.16}))
    lam = 1.0 + -0.16 / LOAD_FALL_REFERENCE
    for d in ("x", "y"):
        assert flat.peak_friction(f_z, d) == pytest.approx(1.60, rel=1e-12)
        assert flat.peak_friction(f_z, d, lambda_load_sensitivity=lam) == \
            pytest.approx(true.peak_friction(f_z, d), rel=1e-12)
    fn_flat, fn_true = flat.function("left", True), true.function("left", True)
    for alpha in np.radians([1.0, 5.0, 12.0]):
        got = fn_flat(0.05, alpha, 0.0, 1400.0, 1.0, 1.0, lam)
        want = fn_true(0.05, alpha, 0.0, 1400.0, 1.0, 1.0, 1.0)
        for g, w in zip(got, want):
            assert float(g) == pytest.approx(float(w), rel=1e-9, abs=1e-9)
