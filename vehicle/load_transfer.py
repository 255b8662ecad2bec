"""Wheel loads: static, aerodynamic and the load transfer, as algebraic equations.

Course notes ch.03 and ch.10 (eq. numbers of ch.10 "Lateral weight transfer"):

* longitudinal: ``dW_x = m a_x h / L + F_drag h_aero / L`` moves load from the front axle to the
  rear (ch.03; drag term thesis §4.3);
* lateral, per axle (front shown; ``a_s`` = sprung CG behind the front axle):
  roll moment ``RM = m_s a_y (h_s - h_ra)`` about the roll axis, whose height under the sprung CG
  is ``h_ra = h_RCf + (h_RCr - h_RCf) a_s / L``;
  suspension roll stiffness ``K_susp,f = (K_ARB,f MR_ARB,f^2 + K_S,f MR_f^2) t_f^2 / 2`` (eq. 13),
  tyre roll stiffness ``K_ax,f = K_T t_f^2 / 2`` (eq. 14), in series: ``K_f`` (eq. 15),
  ``K_phi = K_f + K_r`` (eq. 16);
  elastic (rolling) transfer ``RM K_f / K_phi / t_f`` (eqs. 17-18), geometric (non-rolling)
  ``m_sf a_y h_RCf / t_f`` (eq. 19), unsprung ``m_uf a_y h_u / t_f`` (eq. 20), summed (eq. 21);
  roll angle ``phi = RM / K_phi`` (eq. 22), positive (ISO 8855, about x) in a left-hand turn.
* anti-dive / anti-squat (course notes ch.09 eqs. 10-12, 20-21): the share ``A`` of the
  longitudinal transfer that the links carry, from the side-view instant-centre angles ``theta``:
  front in braking ``A_f = tan(theta_f) k L / h`` (k: front share of the brake torque), rear in
  braking ``tan(theta_r) (1 - k) L / h``, rear in traction ``tan(theta_r) L / h``.  Only the
  rest, ``1 - A``, compresses the springs; the wheel loads are the same (the anti-features change
  the suspension travel, and through the camber gain, the inclination angle).

Wheel travel (bump positive) is the spring load change over the wheel rate ``K_S MR^2`` (heave,
pitch) plus the suspension's share of the roll angle times half the track.  The pitch angle of
the sprung mass (ISO 8855: about y, nose down positive) is the difference of the axles' sink --
mean wheel travel plus the tyre's deflection under the axle's load change, over the tyre's
vertical stiffness -- over the wheelbase (small angles; zero at rest without downforce).  Roll and
pitch are quasi-static: the angles follow the accelerations without the roll and pitch modes'
dynamics, so their rates (what a gyro logs) are right only for inputs slower than those modes.
"""

from __future__ import annotations

import casadi as ca

from ocp.errors import InputError
from vehicle.context import FRONT, G, LEFT, WHEELS, Context
from vehicle.declarations import Param

NAME = "load_transfer"
OPTIONAL = True
_POS = dict(lo=0.0, lo_open=True)
PARAMS = [
    Param("suspension", "unsprung_mass_front", "kg", "unsprung mass of the front axle (both sides)",
          lo=0.0),
    Param("suspension", "unsprung_mass_rear", "kg", "unsprung mass of the rear axle (both sides)",
          lo=0.0),
    Param("suspension", "unsprung_cg_height", "m", "CG height of the unsprung masses", lo=0.0),
    Param("suspension", "roll_centre_front", "m", "front roll-centre height", lo=-0.5, hi=1.0),
    Param("suspension", "roll_centre_rear", "m", "rear roll-centre height", lo=-0.5, hi=1.0),
    Param("suspension", "spring_front", "N/m", "front spring stiffness, at the spring", **_POS),
    Param("suspension", "spring_rear", "N/m", "rear spring stiffness, at the spring", **_POS),
    Param("suspension", "motion_ratio_front", "-", "front spring travel per wheel travel", **_POS),
    Param("suspension", "motion_ratio_rear", "-", "rear spring travel per wheel travel", **_POS),
    Param("suspension", "arb_front", "N/m", "front anti-roll bar stiffness, at its link", lo=0.0),
    Param("suspension", "arb_rear", "N/m", "rear anti-roll bar stiffness, at its link", lo=0.0),
    Param("suspension", "arb_motion_ratio_front", "-", "front ARB link travel per wheel travel",
          **_POS),
    Param("suspension", "arb_motion_ratio_rear", "-", "rear ARB link travel per wheel travel",
          **_POS),
    Param("suspension", "ic_angle_front", "rad",
          "side-view angle of the front contact patch to instant-centre line (anti-dive)",
          default=0.0, lo=-0.7, hi=0.7),
    Param("suspension", "ic_angle_rear", "rad",
          "side-view angle of the rear contact patch to instant-centre line (anti-lift)",
          default=0.0, lo=-0.7, hi=0.7),
    Param("suspension", "ic_angle_rear_drive", "rad",
          "side-view angle of the rear wheel centre to instant-centre line (anti-squat of an "
          "inboard drive; default: ic_angle_rear)", default=None, lo=-0.7, hi=0.7),
]
READS = ("a_x", "a_y", "f_down_front", "f_down_rear", "pitch_transfer_drag",
         "brake_share_front")
PROVIDES = ("phi", "theta", "f_z_{w}", "z_{w}", "anti_dive", "anti_squat")


def check(values: dict, where: str) -> None:
    """The unsprung masses must leave a sprung mass; the drive angle defaults to the braking one."""
    if values.get("ic_angle_rear_drive") is None:
        values["ic_angle_rear_drive"] = values["ic_angle_rear"]
    mu = values["unsprung_mass_front"] + values["unsprung_mass_rear"]
    if mu >= values["mass"]:
        raise InputError(f"{where}: unsprung masses ({mu:g} kg) must be less than chassis.mass "
                         f"({values['mass']:g} kg)")


def roll_stiffness(ctx: Context, axle: str) -> tuple:
    """Suspension, tyre and series roll stiffness of one axle [N m/rad] (ch.10 eqs. 13-15)."""
    p, t = ctx.p, ctx.p(f"track_{axle}")
    k_susp = (p(f"arb_{axle}") * p(f"arb_motion_ratio_{axle}") ** 2
              + p(f"spring_{axle}") * p(f"motion_ratio_{axle}") ** 2) * t**2 / 2
    k_tyre = p("tyre_vertical_stiffness") * t**2 / 2
    return k_susp, k_tyre, k_susp * k_tyre / (k_susp + k_tyre)


def sprung_geometry(ctx: Context) -> dict:
    """Sprung mass, its CG height and position, and the roll-axis height under it."""
    p = ctx.p
    m, L, a, h = p("mass"), p("wheelbase"), p("cg_to_front_axle"), p("cg_height")
    muf, mur, hu = p("unsprung_mass_front"), p("unsprung_mass_rear"), p("unsprung_cg_height")
    ms = m - muf - mur
    hs = (m * h - (muf + mur) * hu) / ms
    a_s = (m * a - mur * L) / ms
    h_ra = p("roll_centre_front") + (p("roll_centre_rear") - p("roll_centre_front")) * a_s / L
    return {"ms": ms, "hs": hs, "a_s": a_s, "h_ra": h_ra,
            "msf": ms * (L - a_s) / L, "msr": ms * a_s / L, "muf": muf, "mur": mur, "hu": hu}


def _lateral(ctx: Context, a_y) -> tuple[dict, object, dict]:
    """Lateral transfer per axle (to the right wheel for a_y > 0), roll angle, suspension roll."""
    sg = sprung_geometry(ctx)
    rm = sg["ms"] * a_y * (sg["hs"] - sg["h_ra"])
    k = {ax: roll_stiffness(ctx, ax) for ax in ("front", "rear")}
    k_total = k["front"][2] + k["rear"][2]
    dw, phi_susp = {}, {}
    for ax, m_s, m_u in (("front", sg["msf"], sg["muf"]), ("rear", sg["msr"], sg["mur"])):
        t, couple = ctx.p(f"track_{ax}"), rm * k[ax][2] / k_total
        dw[ax] = (couple + m_s * a_y * ctx.p(f"roll_centre_{ax}") + m_u * a_y * sg["hu"]) / t
        phi_susp[ax] = couple / k[ax][0]
    return dw, rm / k_total, phi_susp


def _anti(ctx: Context, a_x) -> tuple:
    """Shares of the longitudinal transfer carried by the links, front and rear (ch.09)."""
    L, h = ctx.p("wheelbase"), ctx.p("cg_height")
    k = ctx.get("brake_share_front")                # vehicle.brakes, earlier in the registry
    traction = 0.5 * (1 + ca.tanh(a_x / 0.5))       # smooth switch, width 0.5 m/s^2
    tf, tr = ca.tan(ctx.p("ic_angle_front")), ca.tan(ctx.p("ic_angle_rear"))
    td = ca.tan(ctx.p("ic_angle_rear_drive"))
    a_f = (1 - traction) * tf * k * L / h
    a_r = (1 - traction) * tr * (1 - k) * L / h + traction * td * L / h
    return a_f, a_r


def apply(ctx: Context) -> None:
    """Publish ``f_z_<wheel>``, roll angle ``phi``, pitch angle ``theta`` and suspension travel
    ``z_<wheel>``."""
    p, on = ctx.p, ctx.on(NAME)
    m, L, a = p("mass"), p("wheelbase"), p("cg_to_front_axle")
    a_x, a_y = (ctx.get("a_x"), ctx.get("a_y")) if on else (0, 0)
    down = {"front": ctx.get("f_down_front"), "rear": ctx.get("f_down_rear")}
    static = {"front": m * G * (L - a) / L, "rear": m * G * a / L}
    dw_inertia = m * a_x * p("cg_height") / L
    dw_drag = ctx.get("pitch_transfer_drag") if on else 0
    dw_lat, phi, phi_susp = _lateral(ctx, a_y)
    a_f, a_r = _anti(ctx, a_x)
    spring_share = {"front": -(dw_inertia * (1 - a_f) + dw_drag), "rear":
                    dw_inertia * (1 - a_r) + dw_drag}
    ctx.put("phi", phi, "rad", "roll angle of the sprung mass, ISO 8855 (about x)")
    sink = {"front": 0, "rear": 0}
    for w in WHEELS:
        ax = "front" if w in FRONT else "rear"
        side = -1 if w in LEFT else 1
        sign_x = -1 if ax == "front" else 1
        f_z = (static[ax] + down[ax] + sign_x * (dw_inertia + dw_drag)) / 2 + side * dw_lat[ax]
        ctx.put(f"f_z_{w}", f_z, "N", f"vertical load on the {w} tyre")
        ctx.b.subject_to(f"f_z_{w}_min", f_z, "N", lb=0.0, scale=1000.0,
                         doc=f"{w} wheel stays on the ground")
        k_wheel = p(f"spring_{ax}") * p(f"motion_ratio_{ax}") ** 2
        travel = (spring_share[ax] + down[ax]) / 2 / k_wheel
        travel += side * phi_susp[ax] * p(f"track_{ax}") / 2
        ctx.put(f"z_{w}", travel, "m", f"suspension travel of the {w} wheel, bump positive")
        tyre = (f_z - static[ax] / 2) / p("tyre_vertical_stiffness")
        sink[ax] += (travel + tyre) / 2
    ctx.put("theta", (sink["front"] - sink["rear"]) / L, "rad",
            "pitch angle of the sprung mass, ISO 8855 (about y, nose down positive)")
    ctx.put("anti_dive", a_f, "-", "share of the front longitudinal transfer through the links")
    ctx.put("anti_squat", a_r, "-", "share of the rear longitudinal transfer through the links")
