"""The driver's inputs: steering wheel angle, throttle pedal, brake pedal force, with rate limits.

The three inputs the user sees (seed thesis §4: "steering wheel angle, throttle pedal %, brake
pedal force") are states of the model; the optimal-control controls are their time rates, bounded
by what a driver can do.  This keeps the inputs continuous (a real pedal cannot jump) and makes the
rate limits plain bounds.  At the edges of the program they are shown in degrees, % and kg.
"""

from __future__ import annotations

from vehicle.context import Context
from vehicle.declarations import Param

NAME = "driver"
PARAMS = [
    Param("driver", "steering_wheel_max", "rad", "largest steering wheel angle either way",
          lo=0.0, lo_open=True, hi=6.3),
    Param("driver", "steering_rate_max", "rad/s", "fastest steering wheel rate", lo=0.0,
          lo_open=True),
    Param("driver", "throttle_rate_max", "1/s", "fastest throttle pedal rate (fraction per s)",
          lo=0.0, lo_open=True),
    Param("driver", "brake_force_max", "N", "largest brake pedal force", lo=0.0, lo_open=True),
    Param("driver", "brake_rate_max", "N/s", "fastest brake pedal force rate", lo=0.0,
          lo_open=True),
]
READS: tuple[str, ...] = ()
PROVIDES = ("delta_sw", "throttle", "f_brake_pedal", "delta_sw_rate", "throttle_rate",
            "f_brake_pedal_rate", "pedal_overlap")


def apply(ctx: Context) -> None:
    """Declare the three inputs (states) and their rates (controls)."""
    sw_max, f_max = ctx.v("steering_wheel_max"), ctx.v("brake_force_max")
    b = ctx.b
    delta = ctx.state("delta_sw", "rad", 1.0, -sw_max, sw_max,
                      "steering wheel angle, positive to the left")
    thr = ctx.state("throttle", "-", 1.0, 0.0, 1.0, "throttle pedal position, 0 to 1")
    brk = ctx.state("f_brake_pedal", "N", 300.0, 0.0, f_max, "brake pedal force")
    r_sw, r_thr, r_brk = (ctx.v(k) for k in ("steering_rate_max", "throttle_rate_max",
                                             "brake_rate_max"))
    u_sw = b.control("delta_sw_rate", "rad/s", max(r_sw / 4, 0.1), -r_sw, r_sw,
                     "steering wheel rate")
    u_thr = b.control("throttle_rate", "1/s", max(r_thr / 4, 0.1), -r_thr, r_thr,
                      "throttle pedal rate")
    u_brk = b.control("f_brake_pedal_rate", "N/s", max(r_brk / 4, 1.0), -r_brk, r_brk,
                      "brake pedal force rate")
    b.set_der(delta, u_sw)
    b.set_der(thr, u_thr)
    b.set_der(brk, u_brk)
    for name, rate in (("delta_sw_rate", u_sw), ("throttle_rate", u_thr),
                       ("f_brake_pedal_rate", u_brk)):
        ctx.provide(name, rate)
    ctx.put("pedal_overlap", thr * brk / f_max, "-",
            "throttle times brake pedal force (relative): penalised, as no driver does both")
