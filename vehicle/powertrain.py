"""Electric powertrain: one motor, single gear, rear-wheel drive, a choice of differential.

Motor torque ``T_m = throttle * T_avail(omega_m)`` with the available torque the smooth minimum of
the motor's peak torque, its peak power over speed, and -- the FS rules' power limit (80 kW at
the accumulator) -- ``P_limit eta_m / omega_m``.  The motor turns at
``omega_m = G (omega_rl + omega_rr) / 2``; the wheels receive ``G eta_d T_m`` (course notes ch.14-15,
gearing and efficiency).  The rotor inertia referred to the wheels, ``I_motor G^2``, is shared by the
two driven wheels (ch.15).  Differentials:

* ``open``: equal torque on both rear wheels;
* ``locked``: equal torque plus a stiff viscous coupling ``c (omega_rr - omega_rl)`` that keeps
  the rear wheels at (nearly) the same speed;
* ``torque_vectoring``: an ideal split, a control ``torque_split`` in [-1, 1] moving torque to the
  right (+) or left (-) wheel.
"""

from __future__ import annotations

import numpy as np

from vehicle.context import Context, smooth_min
from vehicle.declarations import ACCELERATION, Candidate, Param

NAME = "powertrain"
_POS = dict(lo=0.0, lo_open=True)
FS_LIMIT = 80e3      # W: the FS rules' limit (EV.3.3), the power limit's scale in a fit
NO_LIMIT = 1e6       # W: the power limit's null, "no limit" (the vehicle file's largest value)
def logged_power(channels: dict, spec) -> np.ndarray | None:
    """The electrical power drawn along a log [W], as the model's ``p_electric``:
    ``t_motor omega_motor / eta_motor`` with ``omega_motor = G (omega_rl + omega_rr) / 2``,
    from the logged ``motor_torque`` and rear wheel speeds (None if the log lacks one)."""
    need = ("motor_torque", "wheel_speed_rl", "wheel_speed_rr")
    if any(c not in channels for c in need):
        return None
    w_m = spec["gear_ratio"] * (channels["wheel_speed_rl"] + channels["wheel_speed_rr"]) / 2
    return channels["motor_torque"] * w_m / spec["motor_efficiency"]


PARAMS = [
    Param("powertrain", "motor_torque_max", "N m", "peak motor torque", **_POS),
    Param("powertrain", "motor_power_max", "W", "peak mechanical power of the motor", **_POS),
    Param("powertrain", "motor_speed_max", "rad/s", "highest motor speed", **_POS),
    Param("powertrain", "motor_efficiency", "-", "motor and inverter efficiency", lo=0.1, hi=1.0),
    Param("powertrain", "motor_inertia", "kg m^2", "rotor inertia", lo=0.0),
    Param("powertrain", "gear_ratio", "-", "motor speed per wheel speed", **_POS),
    Param("powertrain", "drivetrain_efficiency", "-", "gear and shaft efficiency", lo=0.1, hi=1.0),
    Param("powertrain", "electric_power_limit", "W", "electrical power limit (FS rules: 80 kW)",
          **_POS),
    Param("powertrain", "differential", "-", "rear differential", default="open", kind=str,
          choices=("open", "locked", "torque_vectoring")),
    Param("powertrain", "locking_coefficient", "N m s/rad",
          "viscous coupling of the locked differential", default=100.0, **_POS),
]
CANDIDATES = [
    Candidate("driveline_inertia", "motor_inertia", null=0.0, lo=0.0, hi=0.2,
              realistic=0.0383, unit="kg m^2",
              doc="motor rotor inertia referred to the rear wheels, I_motor G^2 shared by the "
                  "two (course notes ch.15); 0 adds exactly zero inertia",
              shown_by=(ACCELERATION,)),
    Candidate("power_limit", "electric_power_limit", null=NO_LIMIT, lo=20e3, hi=120e3,
              realistic=70e3, unit="W", needs=("power_limit",), threshold=logged_power,
              doc="electrical power limit at the accumulator (FS rules EV.3.3: 80 kW), "
                  "T <= P eta / omega_motor; a file with [effects] power_limit off is ranked in "
                  "a build with the limit at 1 MW (NO_LIMIT, 12 x an FS car's power: the "
                  "smooth minimum's torque there differs from the unlimited one by under "
                  "0.001 N m, 1/1000 of a torque sensor's noise); a threshold effect, tested "
                  "by a profile over the logged electrical power (mintime.fit.thresholds)",
              shown_by=(ACCELERATION,)),
]
READS = ("omega_rl", "omega_rr", "throttle")
PROVIDES = ("omega_motor", "t_motor", "p_electric", "t_drive_rl", "t_drive_rr")


def apply(ctx: Context) -> None:
    """Publish motor speed, torque and electrical power; drive the rear wheels."""
    p = ctx.p
    gear = p("gear_ratio")
    w_rl, w_rr = ctx.get("omega_rl"), ctx.get("omega_rr")
    w_m = ctx.put("omega_motor", gear * (w_rl + w_rr) / 2, "rad/s", "motor speed")
    t_avail = smooth_min(p("motor_torque_max"), p("motor_power_max") / (w_m + 1.0), 2.0)
    if ctx.on("power_limit"):
        limit = ctx.p("electric_power_limit", scale=FS_LIMIT)
        t_lim = limit * p("motor_efficiency") / (w_m + 1.0)
        t_avail = smooth_min(t_avail, t_lim, 2.0)
    t_m = ctx.put("t_motor", ctx.get("throttle") * t_avail, "N m", "motor torque")
    ctx.put("p_electric", t_m * w_m / p("motor_efficiency"), "W", "electrical power drawn")
    ctx.b.subject_to("motor_speed", w_m, "rad/s", ub=ctx.v("motor_speed_max"), scale=500.0,
                     doc="motor below its highest speed")
    t_axle = t_m * gear * p("drivetrain_efficiency")
    kind = ctx.v("differential")
    if kind == "torque_vectoring":
        split = ctx.b.control("torque_split", "-", 0.5, -1.0, 1.0,
                              "share of drive torque moved to the right wheel")
        t_l, t_r = t_axle * (1 - split) / 2, t_axle * (1 + split) / 2
    elif kind == "locked":
        lock = p("locking_coefficient") * (w_rr - w_rl)
        t_l, t_r = t_axle / 2 + lock, t_axle / 2 - lock
    else:
        t_l = t_r = t_axle / 2
    ctx.put("t_drive_rl", t_l, "N m", "drive torque at the rl wheel")
    ctx.put("t_drive_rr", t_r, "N m", "drive torque at the rr wheel")
    ctx.wheel_torque["rl"].append(t_l)
    ctx.wheel_torque["rr"].append(t_r)
    referred = p("motor_inertia") * gear**2 / 2
    for w in ("rl", "rr"):
        ctx.wheel_inertia[w] = ctx.wheel_inertia[w] + referred
