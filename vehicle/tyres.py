"""Tyre slips and forces of the four wheels, added to the body (seed thesis §4.6, §4.8).

Contact-patch velocity of wheel i at (x_i, y_i) from the CG, body axes:
``v_x,i = v_x - r y_i``, ``v_y,i = v_y + r x_i``; rotated into the wheel's axes by its steer angle
``delta_i``: longitudinal ``v_l`` and lateral ``v_t``.  ISO 8855 slips:

    alpha_i = atan(v_t / V),    kappa_i = (omega_i R - v_l) / V,    V = smooth_max(v_l, 1 m/s)

(``V`` is the wheel's forward speed, floored smoothly at 1 m/s so a standing start is well posed
-- the usual low-speed treatment; above ~2 m/s it is exact).  Forces from the Magic Formula of the
``.tir`` file (``vehicle/tyre.py``), rotated back to body axes (thesis eq. 31):
``F_x,i = f_x cos delta - f_y sin delta``, ``F_y,i = f_x sin delta + f_y cos delta``; yaw moment
``x_i F_y,i - y_i F_x,i`` plus, with ``[effects] aligning_moment``, the tyre's aligning moment
``M_z`` (Magic Formula; it also loads the links and the steering: ``vehicle.compliance``); the
wheel feels ``-f_x R``.

Candidate effects (``vehicle.candidates``): the road friction scalings ``lambda_mu_x``,
``lambda_mu_y`` (null 1), a scaling of the tyre's friction fall-off with load
``lambda_load_sensitivity`` (PDX2, PDY2 of the .tir file; null 1, then the tyre function is the
file's exactly) and, with ``[effects] tyre_relaxation``, first-order lags of the slips over
relaxation lengths (:func:`_relaxed`; eight states, so it has its own candidate build).
"""

from __future__ import annotations

import hashlib
from functools import lru_cache
from pathlib import Path

import casadi as ca

from ocp.errors import InputError
from vehicle.context import LEFT, WHEELS, Context, smooth_max
from vehicle.declarations import (FAST_STEP_STEER, HARD_BRAKING, PANIC_BRAKING, STEADY_CIRCLE,
                                  Candidate, Param)
from vehicle.files import MAX_BYTES
from vehicle.ranges import RANGES
from vehicle.tyre import MagicFormula, read_tir

NAME = "tyres"
PARAMS = [
    Param("tyres", "tyre_file", "-", "Magic Formula .tir property file (relative to this file)",
          kind=str),
    Param("tyres", "lambda_mu_x", "-", "longitudinal friction scaling on top of the file's LMUX",
          default=1.0, lo=0.0, lo_open=True, hi=3.0),
    Param("tyres", "lambda_mu_y", "-", "lateral friction scaling on top of the file's LMUY",
          default=1.0, lo=0.0, lo_open=True, hi=3.0),
    Param("tyres", "tyre_vertical_stiffness", "N/m",
          "tyre vertical stiffness (default: VERTICAL_STIFFNESS of the .tir file)", default=None,
          lo=0.0, lo_open=True),
    Param("tyres", "tyre_radius", "m",
          "loaded radius (default: UNLOADED_RADIUS - FNOMIN / VERTICAL_STIFFNESS of the file)",
          default=None, lo=0.05, hi=0.6),
    Param("tyres", "lambda_load_sensitivity", "-",
          "scaling of the file's fall-off of friction with load, PDX2 and PDY2 (1: the file)",
          default=1.0, lo=0.0, hi=3.0),
    Param("tyres", "relaxation_length_lateral", "m",
          "lateral relaxation length sigma_alpha ([effects] tyre_relaxation)", default=0.2,
          lo=0.01, hi=2.0),
    Param("tyres", "relaxation_length_longitudinal", "m",
          "longitudinal relaxation length sigma_kappa ([effects] tyre_relaxation)",
          default=0.1, lo=0.01, hi=2.0),
]
_RELAXATION = ("the slip reaching the tyre lags the wheel's kinematic slip over a relaxation "
               "length, sigma d{s}'/dt + V {s}' = V {s} (Pacejka 2012 ch. 7, §7.2, the "
               "single-contact-point transient model; ch. 8); it adds a state per wheel, so it "
               "has its own build; its null (no lag, sigma = 0) cannot be built in the state "
               "form: the build holds sigma >= 0.01 m (a lag of 0.01 m / V, < 1 ms above "
               "10 m/s), found as a deviation from there")
CANDIDATES = [
    Candidate("load_sensitivity", "lambda_load_sensitivity", null=1.0, lo=0.0, hi=3.0,
              realistic=2.0, unit="-",
              doc="scaling of the Magic Formula's fall-off of peak friction with load, PDX2 and "
                  "PDY2 in mu = (PD1 + PD2 dfz) ... (Pacejka 2012 eqs. 4.E13, 4.E23); 1 is the "
                  "file's tyre exactly; a file holding PD2 = 0 is moved from the reference "
                  "slope -0.15 (vehicle.tyre.LOAD_FALL_REFERENCE), PD2 = -0.15 (lambda - 1)", shown_by=(STEADY_CIRCLE,)),
    Candidate("friction_x", "lambda_mu_x", null=1.0, lo=0.3, hi=1.5, realistic=0.85,
              unit="-", doc="road friction scaling of the longitudinal peak friction, on top "
                            "of the file's LMUX (Pacejka 2012 §4.3.2, lambda_mu_x); 1 is the "
                            "file's tyre exactly", shown_by=(HARD_BRAKING,)),
    Candidate("friction_y", "lambda_mu_y", null=1.0, lo=0.3, hi=1.5, realistic=0.85,
              unit="-", doc="road friction scaling of the lateral peak friction, on top of the "
                            "file's LMUY (Pacejka 2012 §4.3.2, lambda_mu_y); 1 is the file's "
                            "tyre exactly", shown_by=(STEADY_CIRCLE,)),
    Candidate("relaxation_lateral", "relaxation_length_lateral", null=0.0, lo=0.01, hi=1.0,
              realistic=0.2, unit="m", doc=_RELAXATION.format(s="alpha"),
              needs=("tyre_relaxation",), own_build=True, exact_null=False,
              shown_by=(FAST_STEP_STEER,)),
    Candidate("relaxation_longitudinal", "relaxation_length_longitudinal", null=0.0, lo=0.01,
              hi=1.0, realistic=0.1, unit="m", doc=_RELAXATION.format(s="kappa"),
              needs=("tyre_relaxation",), own_build=True, exact_null=False,
              shown_by=(PANIC_BRAKING,)),
]
READS = ("v_x", "v_y", "psi_dot", "x_wheel", "y_wheel", "omega_{w}", "delta_{w}",
         "delta_compliance_{w}", "gamma_{w}", "gamma_compliance_{w}", "f_z_{w}")
PROVIDES = ("alpha_{w}", "kappa_{w}", "f_x_{w}", "f_y_{w}", "m_z_{w}", "f_body_{w}")
V_MIN = 1.0   # m/s, floor of the slip denominators


def check(values: dict, where: str, overrides: dict | None = None) -> None:
    """Read the .tir file and fill the defaults that come from it."""
    path, extra = Path(values["tyre_file"]), tuple(sorted((overrides or {}).items()))
    stiffness, unloaded, nominal, tir_path, _ = _figures(path, extra)
    if values.get("tyre_vertical_stiffness") is None:
        if stiffness is None:
            raise InputError(f"{where}: tyre file '{tir_path}' has no VERTICAL_STIFFNESS; add it "
                             "or give tyres.tyre_vertical_stiffness [N/m]")
        values["tyre_vertical_stiffness"] = stiffness
    if values.get("tyre_radius") is None:
        values["tyre_radius"] = unloaded - nominal / values["tyre_vertical_stiffness"]
    _check_derived(values, where, tir_path)


def tyre_warnings(values: dict, overrides: dict | None = None) -> list[str]:
    """The .tir file's plausibility warnings (``vehicle.tyre.PLAUSIBLE_RANGES``, overrides
    applied), for ``VehicleSpec.warnings``; the file was read by :func:`check` (cached)."""
    extra = tuple(sorted((overrides or {}).items()))
    return list(_figures(Path(values["tyre_file"]), extra)[4])


def _figures(path: Path, extra: tuple) -> tuple:
    """:func:`_tyre_figures` of the file as it is now (an unreadable file is not cached)."""
    stamp = _file_stamp(path)
    figures = _tyre_figures.__wrapped__ if stamp is None else _tyre_figures   # unreadable: no cache
    return figures(path, stamp, extra)


def _file_stamp(path: Path) -> str | None:
    """The SHA-256 of the file's bytes (not its time stamp: a file rewritten within the clock's
    tick keeps it), None if it cannot be read or is too large to be a .tir file
    (:func:`read_tir` then says why)."""
    try:
        if path.stat().st_size > MAX_BYTES:
            return None
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


@lru_cache(maxsize=32)
def _tyre_figures(path: Path, stamp: str | None, overrides: tuple) -> tuple:
    """The .tir figures a vehicle file's defaults come from: vertical stiffness (None if the file
    has none), unloaded radius, nominal load, the file's path, and its plausibility warnings.
    Cached per file content (its ``stamp``): a sweep validates every case's car, and each would
    read and check the file again (0.2 s per 20 cases)."""
    tir = read_tir(path, dict(overrides))
    mf = MagicFormula(tir)
    stiffness = None if mf.vertical_stiffness is None else float(mf.vertical_stiffness)
    return (stiffness, float(mf.unloaded_radius), float(mf.nominal_load), tir.path,
            tuple(tir.warnings))


def _check_derived(values: dict, where: str, tir_path: Path) -> None:
    """The radius and stiffness taken from the .tir file must lie in the hard ranges of the keys
    they stand for (vehicle/ranges.py): the loaded radius UNLOADED_RADIUS - FNOMIN /
    VERTICAL_STIFFNESS of a soft tyre under a large nominal load can be near zero."""
    for name, unit in (("tyre_radius", "m"), ("tyre_vertical_stiffness", "N/m")):
        lo, hi = RANGES[name].hard
        if not lo <= values[name] <= hi:
            raise InputError(f"{where}: tyres.{name} = {values[name]:.4g} {unit} (from tyre "
                             f"file '{tir_path}') is outside {lo:g} .. {hi:g} {unit} "
                             f"({RANGES[name].source}); fix the file or give tyres.{name}")


def _steer(ctx: Context, w: str):
    """Steer angle the tyre sees: kinematic plus the compliant change (vehicle.compliance)."""
    return ctx.get(f"delta_{w}") + ctx.get(f"delta_compliance_{w}")


def _wheel_velocity(ctx: Context, w: str) -> tuple:
    r = ctx.get("psi_dot")
    vx = ctx.get("v_x") - r * ctx.get("y_wheel")[w]
    vy = ctx.get("v_y") + r * ctx.get("x_wheel")[w]
    d = _steer(ctx, w)
    return vx * ca.cos(d) + vy * ca.sin(d), -vx * ca.sin(d) + vy * ca.cos(d)


def _slip_range(ctx: Context, mf: MagicFormula, w: str, kappa, alpha) -> None:
    """Keep the slips inside the range the .tir file was fitted for.

    [LONG_SLIP_RANGE] KPUMIN/KPUMAX and [SLIP_ANGLE_RANGE] ALPMIN/ALPMAX (defaults -0.3..0.3 and
    -0.35..0.35 rad, beyond the force peaks of any FS tyre): outside them the fit is an
    extrapolation, and beyond the peak the optimiser would only find spinning or sliding
    wheels, never a faster car.
    """
    k_lo, k_hi = mf.tir.get("KPUMIN", -0.3), mf.tir.get("KPUMAX", 0.3)
    a_lo, a_hi = mf.tir.get("ALPMIN", -0.35), mf.tir.get("ALPMAX", 0.35)
    ctx.b.subject_to(f"kappa_{w}_range", kappa, "-", lb=k_lo, ub=k_hi, scale=0.1,
                     doc=f"slip ratio of the {w} tyre within the fitted range")
    ctx.b.subject_to(f"alpha_{w}_range", alpha, "rad", lb=a_lo, ub=a_hi, scale=0.1,
                     doc=f"slip angle of the {w} tyre within the fitted range")


def _relaxed(ctx: Context, w: str, alpha, kappa, speed) -> tuple:
    """The slips the tyre sees: with ``[effects] tyre_relaxation`` first-order lags.

    Pacejka 2012 ch. 7 (§7.2, single-contact-point transient model, linear carcass):
    ``sigma_alpha d(alpha_r)/dt + V alpha_r = V alpha`` for the relaxed slip angle ``alpha_r``
    (state ``alpha_relaxed_<w>``) and likewise for kappa, with ``V`` the wheel's forward speed
    (floored at 1 m/s as the slips' denominators).  One state per slip and wheel; the
    relaxation lengths are parameters (>= 0.01 m: the lag stays well posed).  The kinematic
    slips are output as ``alpha_steady_<w>``, ``kappa_steady_<w>``; ``alpha_<w>`` and
    ``kappa_<w>`` are then the relaxed ones, which the Magic Formula and the slip range see.
    """
    if not ctx.on("tyre_relaxation"):
        return alpha, kappa
    b = ctx.b
    ctx.b.output(f"alpha_steady_{w}", alpha, "rad", f"kinematic slip angle of the {w} tyre")
    ctx.b.output(f"kappa_steady_{w}", kappa, "-", f"kinematic slip ratio of the {w} tyre")
    lagged = []
    for name, slip, unit, length in (("alpha", alpha, "rad", "relaxation_length_lateral"),
                                     ("kappa", kappa, "-", "relaxation_length_longitudinal")):
        state = b.state(f"{name}_relaxed_{w}", unit, 0.05, -1.0, 1.0,
                        f"{name} of the {w} tyre after the relaxation lag")
        b.set_der(state, speed * (slip - state) / ctx.p(length))
        lagged.append(state)
    return tuple(lagged)


def _forces(ctx: Context, fn: ca.Function, w: str, kappa, alpha, lam_ls) -> tuple:
    """(f_x, f_y, m_z) of the Magic Formula at the slips, inclination and load of wheel ``w``."""
    gamma = ctx.get(f"gamma_{w}") + ctx.get(f"gamma_compliance_{w}")
    args = [kappa, alpha, gamma, ctx.get(f"f_z_{w}"), ctx.p("lambda_mu_x"),
            ctx.p("lambda_mu_y")]
    return fn(*args, *([] if lam_ls is None else [lam_ls]))


def apply(ctx: Context) -> None:
    """Publish slips and forces of each wheel; add them to the body and the wheels.

    The load-sensitivity scaling enters only where it is a candidate's term
    (:meth:`Context.magnitude`: the candidate build, or a file value other than 1); the slips
    lag with ``[effects] tyre_relaxation`` (:func:`_relaxed`).
    """
    mf: MagicFormula = ctx.values["_tyre_model"]
    lam_ls = ctx.magnitude("lambda_load_sensitivity", 1.0)
    fns = {side: mf.function(side, lam_ls is not None) for side in ("left", "right")}
    radius = ctx.p("tyre_radius")
    for w in WHEELS:
        v_l, v_t = _wheel_velocity(ctx, w)
        speed = smooth_max(v_l, V_MIN, 0.5)
        alpha, kappa = _relaxed(ctx, w, ca.atan(v_t / speed),
                                (ctx.get(f"omega_{w}") * radius - v_l) / speed, speed)
        ctx.put(f"alpha_{w}", alpha, "rad", f"slip angle of the {w} tyre")
        ctx.put(f"kappa_{w}", kappa, "-", f"slip ratio of the {w} tyre")
        f_x, f_y, m_z = _forces(ctx, fns["left" if w in LEFT else "right"], w, kappa, alpha,
                                lam_ls)
        if not ctx.on("aligning_moment"):
            m_z = 0.0 * m_z
        _slip_range(ctx, mf, w, kappa, alpha)
        ctx.put(f"f_x_{w}", f_x, "N", f"longitudinal force of the {w} tyre, wheel axes")
        ctx.put(f"f_y_{w}", f_y, "N", f"lateral force of the {w} tyre, wheel axes")
        ctx.put(f"m_z_{w}", m_z, "N m", f"aligning moment of the {w} tyre")
        d = _steer(ctx, w)
        fx_b, fy_b = f_x * ca.cos(d) - f_y * ca.sin(d), f_x * ca.sin(d) + f_y * ca.cos(d)
        ctx.provide(f"f_body_{w}", (fx_b, fy_b))
        ctx.force_x.append(fx_b)
        ctx.force_y.append(fy_b)
        ctx.moment_z.append(ctx.get("x_wheel")[w] * fy_b - ctx.get("y_wheel")[w] * fx_b + m_z)
        ctx.wheel_torque[w].append(-f_x * radius)
