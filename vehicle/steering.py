"""Steering: steering wheel angle -> rack travel -> road-wheel steer angles (seed thesis §4.7).

``x_rack = c_factor * delta_sw`` (the c-factor: rack travel per steering-wheel angle), and the
mean front steer angle ``delta_0 = x_rack / steering_arm``.  The Ackermann geometry is the
second-order expansion of ``cot(delta_outer) - cot(delta_inner) = t / L``:
``delta_fl,fr = delta_0 +- ackermann * t delta_0^2 / (2 L)`` (``ackermann`` = 1 full Ackermann,
0 parallel steer, negative anti-Ackermann).  Static toe, positive toe-in (ISO 8855 steer angles
are positive to the left, so toe-in turns the left wheel right).  With compliance on, the
steering-shaft twist is added to the steering wheel angle before the rack.  With
``[effects] kinematics`` the steer angles come from the hardpoints instead (``vehicle.geometry``:
rack and wheel travel through the 3-point-method fits, bump steer included).
"""

from __future__ import annotations

from vehicle import geometry
from vehicle.context import Context
from vehicle.declarations import Param

NAME = "steering"
PARAMS = [
    Param("steering", "c_factor", "m/rad", "rack travel per steering wheel angle", lo=0.0,
          lo_open=True),
    Param("steering", "steering_arm", "m", "rack travel per front wheel steer angle", lo=0.0,
          lo_open=True),
    Param("steering", "ackermann", "-", "Ackermann fraction (1 full, 0 parallel)", default=0.0,
          lo=-2.0, hi=2.0),
    Param("steering", "toe_front", "rad", "static toe-in of each front wheel", default=0.0,
          lo=-0.1, hi=0.1),
    Param("steering", "toe_rear", "rad", "static toe-in of each rear wheel", default=0.0,
          lo=-0.1, hi=0.1),
]
READS = ("delta_sw", "delta_sw_twist", "z_{w}", "kinematic_fits")
PROVIDES = ("x_rack", "delta_{w}")


def apply(ctx: Context) -> None:
    """Publish ``x_rack`` and the steer angle ``delta_<wheel>`` of every wheel."""
    p = ctx.p
    sw = ctx.get("delta_sw") + ctx.get("delta_sw_twist")   # shaft twist (vehicle.compliance)
    rack = ctx.put("x_rack", p("c_factor") * sw, "m", "steering rack travel")
    if ctx.on("kinematics"):
        for w in ("fl", "fr", "rl", "rr"):
            ctx.put(f"delta_{w}", geometry.steer(ctx, w, ctx.get(f"z_{w}"), rack), "rad",
                    f"steer angle of the {w} wheel, positive left (hardpoint kinematics)")
        return
    d0 = rack / p("steering_arm")
    ack = p("ackermann") * p("track_front") * d0**2 / (2 * p("wheelbase"))
    tf, tr = p("toe_front"), p("toe_rear")
    for w, expr in (("fl", d0 + ack - tf), ("fr", d0 - ack + tf), ("rl", -tr), ("rr", tr)):
        ctx.put(f"delta_{w}", expr, "rad", f"steer angle of the {w} wheel, positive left")
