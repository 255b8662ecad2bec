"""Mirror symmetry of the car: the same manoeuvre driven the other way round.

Reflecting a manoeuvre in the vehicle's x-z plane (ISO 8855: y -> -y) gives another manoeuvre
of the same car, provided the car is left-right symmetric (the vehicle file describes the left
corners, the right ones mirror them).  Under the reflection lateral quantities and rotations
about x and z change sign -- lateral velocity and acceleration, yaw rate, steer, lateral offset
and heading, the uprights' compliant rotations, the torque split -- longitudinal and vertical
ones keep it, and each left wheel's quantity becomes the right wheel's.  The skid-pad's left
circle is the mirror image of its right circle, which lets the solver test a lap against its
mirror (``mintime.events.run``).
"""

from __future__ import annotations

from vehicle.context import WHEELS

_SWAP = {"fl": "fr", "fr": "fl", "rl": "rr", "rr": "rl"}
# Quantities that change sign (per-wheel names: the prefix before _<wheel>): lateral ones,
# rotations about x (roll, inclination) and about z (yaw, steer, slip angle).
FLIP = frozenset({
    "v_y", "psi_dot", "delta_sw", "delta_sw_rate", "n", "xi", "a_y", "a_y_g", "beta",
    "delta_sw_twist", "torque_split", "theta_x", "theta_z", "alpha", "f_y", "m_z", "gamma",
    "delta", "phi", "f_y_total", "m_z_total", "x_rack", "f_rack", "alpha_relaxed",
    "alpha_steady"})


def mirror(name: str) -> tuple[str, float]:
    """The variable that ``name`` becomes under the reflection, and the sign it takes.

    Examples
    --------
    >>> mirror("psi_dot")
    ('psi_dot', -1.0)
    >>> mirror("omega_rl")
    ('omega_rr', 1.0)
    >>> mirror("theta_z_fl")
    ('theta_z_fr', -1.0)
    """
    base, _, wheel = name.rpartition("_")
    if wheel in WHEELS and base:
        return f"{base}_{_SWAP[wheel]}", -1.0 if base in FLIP else 1.0
    return name, -1.0 if name in FLIP else 1.0
