"""Rolling resistance of the tyres: a torque opposing every wheel's spin, proportional to its load.

The course notes give the rolling resistance as a force at the tyre footprint proportional to the
load, ``R = C_r W`` (ch.01 eq. 10; ch.14, vehicle equation of motion ``(m + m_eq) a_x = F_x -
D - R`` with ``R = C_r m g``, "C_r typically 0.015 to 0.02").  ISO 28580 defines the coefficient
the same way, as the rolling resistance force over the wheel load (measured on a drum); racing
slicks on asphalt lie at about 0.010-0.020.  The Magic Formula carries it as the rolling
resistance moment ``M_y``, proportional to ``F_z R_0 (q_sy1 + ...)`` (Pacejka 2012 §4.3.2 eq.
4.E70), whose constant term ``q_sy1`` this coefficient is.

Here it acts where it arises, on the wheel: a torque ``-c_rr F_z,i R tanh(omega_i / 1 rad/s)`` on
each wheel i (smooth through standstill as the brakes' torque; ``R`` the loaded radius, through
which the tyre's ``F_x`` also acts).  The wheel slows, its slip ratio falls and the tyre's
longitudinal force carries the resistance to the body.  In a coast-down on a straight (no drive,
no brake, no aero) each wheel rolls with ``omega' = v'/R`` and ``I_i omega_i' = -F_x,i R - c_rr
F_z,i R``; summed with ``m v' = sum F_x,i`` this gives

    v' = -c_rr m g / m_eff,        m_eff = m + sum_i I_i / R^2,

the equivalent mass of the course notes (ch.14-15, referred inertias; ``I_i`` includes the motor
referred to the rear wheels).  With ``c_rr = 0`` (the default: a file without the key builds the
model it built before) the term is left out; it is a candidate effect (``vehicle.candidates``).
"""

from __future__ import annotations

import casadi as ca

from vehicle.context import WHEELS, Context
from vehicle.declarations import COASTDOWN, Candidate, Param

# NAME is not "rolling_resistance": that is the candidate's name, and the name a user's own
# rolling-resistance module (tests/test_effects.py) takes.
NAME = "rolling"
PARAMS = [
    Param("tyres", "rolling_resistance_coefficient", "-",
          "rolling resistance force per wheel load (ISO 28580 C_r; 0: none)", default=0.0,
          lo=0.0, hi=0.1),
]
READS = ("f_z_{w}", "omega_{w}")
PROVIDES: tuple[str, ...] = ()
CANDIDATES = [
    Candidate("rolling_resistance", "rolling_resistance_coefficient", null=0.0, lo=0.0, hi=0.05,
              realistic=0.015, unit="-",
              doc="rolling resistance torque c_rr F_z R on every wheel (course notes ch.14 "
                  "R = C_r m g, C_r 0.015-0.02; ISO 28580); 0 leaves the term out exactly",
              shown_by=(COASTDOWN,)),
]


def apply(ctx: Context) -> None:
    """Add ``-c_rr f_z R tanh(omega)`` to every wheel's torques (nothing when c_rr is absent)."""
    loads = {w: ctx.get(f"f_z_{w}") for w in WHEELS}
    spins = {w: ctx.get(f"omega_{w}") for w in WHEELS}
    c_rr = ctx.magnitude("rolling_resistance_coefficient", 0.0)
    if c_rr is None:
        return
    radius = ctx.p("tyre_radius")
    for w in WHEELS:
        torque = c_rr * loads[w] * radius
        ctx.b.output(f"t_roll_{w}", torque, "N m", f"rolling resistance torque of the {w} wheel")
        ctx.wheel_torque[w].append(-torque * ca.tanh(spins[w] / 1.0))
