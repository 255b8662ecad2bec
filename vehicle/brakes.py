"""Hydraulic brakes: pedal force to wheel torque (course notes ch.16-17).

Pedal force ``F_p`` times the pedal ratio pushes the balance bar, which sends the share
``brake_balance_front`` to the front master cylinder; line pressure ``p = F_mc / A_mc``; each
caliper clamps its disc with ``p A_piston`` (piston area of one side) on two pads, so the brake
torque of one wheel is ``T_b = 2 mu_pad p A_piston r_eff``.  The torque opposes the wheel's spin,
``-T_b tanh(omega / 1 rad/s)`` (smooth near standstill).
"""

from __future__ import annotations

import casadi as ca

from vehicle.context import FRONT, WHEELS, Context
from vehicle.declarations import BRAKING, Candidate, Param

NAME = "brakes"
_POS = dict(lo=0.0, lo_open=True)
PARAMS = [
    Param("brakes", "pedal_ratio", "-", "pedal lever ratio", **_POS),
    Param("brakes", "brake_balance_front", "-", "balance-bar share to the front master cylinder",
          lo=0.0, hi=1.0),
    Param("brakes", "master_cylinder_area_front", "m^2", "front master cylinder bore area", **_POS),
    Param("brakes", "master_cylinder_area_rear", "m^2", "rear master cylinder bore area", **_POS),
    Param("brakes", "caliper_piston_area_front", "m^2", "front caliper piston area, one side",
          **_POS),
    Param("brakes", "caliper_piston_area_rear", "m^2", "rear caliper piston area, one side", **_POS),
    Param("brakes", "pad_friction", "-", "pad-disc friction coefficient", lo=0.0, hi=1.0,
          lo_open=True),
    Param("brakes", "disc_radius_front", "m", "effective radius of the front discs", **_POS),
    Param("brakes", "disc_radius_rear", "m", "effective radius of the rear discs", **_POS),
]
CANDIDATES = [
    Candidate("brake_balance", "brake_balance_front", null=None, lo=0.3, hi=0.8,
              realistic=0.55, unit="-",
              doc="balance-bar share to the front master cylinder (course notes ch.16-17); "
                  "no absent value: found as a deviation from the file's value ('wrong')",
              shown_by=(BRAKING,)),
]
READS = ("f_brake_pedal", "omega_{w}")
PROVIDES = ("p_brake_{axle}", "t_brake_{w}", "brake_share_front")


def torque_per_pedal_force(ctx: Context, axle: str):
    """Brake torque of one wheel of ``axle`` per newton of pedal force [N m / N]."""
    p = ctx.p
    share = p("brake_balance_front") if axle == "front" else 1 - p("brake_balance_front")
    pressure = p("pedal_ratio") * share / p(f"master_cylinder_area_{axle}")
    return 2 * p("pad_friction") * pressure * p(f"caliper_piston_area_{axle}") * \
        p(f"disc_radius_{axle}")


def apply(ctx: Context) -> None:
    """Publish line pressures and brake torques; add them to the wheels."""
    p, pedal = ctx.p, ctx.get("f_brake_pedal")
    gain = {ax: torque_per_pedal_force(ctx, ax) for ax in ("front", "rear")}
    for ax in ("front", "rear"):
        share = p("brake_balance_front") if ax == "front" else 1 - p("brake_balance_front")
        ctx.put(f"p_brake_{ax}", pedal * p("pedal_ratio") * share / p(f"master_cylinder_area_{ax}"),
                "Pa", f"{ax} brake line pressure")
    for w in WHEELS:
        ax = "front" if w in FRONT else "rear"
        t_b = ctx.put(f"t_brake_{w}", gain[ax] * pedal, "N m", f"brake torque of the {w} wheel")
        ctx.wheel_torque[w].append(-t_b * ca.tanh(ctx.get(f"omega_{w}") / 1.0))
    ctx.provide("brake_share_front", gain["front"] / (gain["front"] + gain["rear"]))
