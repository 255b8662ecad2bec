"""Wheel spin dynamics (seed thesis §4.6 eq. 23; course notes ch.06).

``I_w omega' = T_drive + T_brake - F_x R``, one state per wheel, so the slip ratio is a real
quantity.  The spin inertia of the rear wheels includes the motor rotor and gears referred to the
wheel (course notes ch.15: ``I_ref = I_motor G^2``, shared by the two driven wheels) -- the
powertrain adds it through ``ctx.wheel_inertia``.  ``R`` is the tyre's loaded radius.
"""

from __future__ import annotations

import casadi as ca

from vehicle.context import WHEELS, Context
from vehicle.declarations import Param

NAME = "wheels"
PARAMS = [
    Param("wheels", "wheel_inertia", "kg m^2", "spin inertia of one wheel with tyre and hub",
          lo=0.0, lo_open=True),
]
READS: tuple[str, ...] = ()
PROVIDES = ("omega_{w}",)


def apply(ctx: Context) -> None:
    """Declare the spin rate ``omega_<wheel>`` of each wheel."""
    radius = ctx.v("tyre_radius")
    omega_max = 1.3 * ctx.v("speed_max") / radius
    for w in WHEELS:
        ctx.state(f"omega_{w}", "rad/s", 60.0, 0.0, omega_max, f"spin rate of the {w} wheel")
        ctx.wheel_inertia[w] = ctx.p("wheel_inertia")


def finalize(ctx: Context) -> None:
    """Spin equation of every wheel with all torques the effects added."""
    for w in WHEELS:
        torque = ca.sum1(ca.vertcat(*ctx.wheel_torque[w]))
        ctx.b.set_der(ctx.get(f"omega_{w}"), torque / ctx.wheel_inertia[w])
