"""Planar rigid body of the car: longitudinal and lateral velocity, yaw rate (ISO 8855 axes).

Newton-Euler equations of the sprung and unsprung masses as one rigid body moving in the ground
plane, written in body axes (seed thesis §4.8 eqs. 32-34; course notes ch.06):

    m (v_x' - r v_y) = sum F_x,     m (v_y' + r v_x) = sum F_y,     I_zz r' = sum M_z

The accelerations of the centre of gravity ``a_x = v_x' - r v_y`` and ``a_y = v_y' + r v_x`` are
algebraic variables, because the wheel loads (hence the tyre forces) depend on them: the load
transfer is an algebraic equation, not a lag.  ``apply`` declares the states and the two algebraics;
``finalize`` closes Newton's law once every effect has added its forces.
"""

from __future__ import annotations

import casadi as ca

from ocp.errors import InputError
from vehicle.context import G, Context
from vehicle.declarations import Param

NAME = "chassis"
PARAMS = [
    Param("chassis", "mass", "kg", "total mass with driver", lo=1.0, lo_open=True),
    Param("chassis", "yaw_inertia", "kg m^2", "yaw moment of inertia about the CG", lo=0.0,
          lo_open=True),
    Param("chassis", "wheelbase", "m", "distance front to rear axle", lo=0.5, hi=5.0),
    Param("chassis", "cg_to_front_axle", "m", "horizontal distance CG behind the front axle",
          lo=0.0, lo_open=True),
    Param("chassis", "cg_height", "m", "height of the CG above the ground", lo=0.0, lo_open=True,
          hi=2.0),
    Param("chassis", "track_front", "m", "front track width", lo=0.3, hi=3.0),
    Param("chassis", "track_rear", "m", "rear track width", lo=0.3, hi=3.0),
    Param("chassis", "width", "m", "overall width of the car (for track limits)", lo=0.3, hi=3.0),
    Param("chassis", "speed_max", "m/s", "upper bound on the speed of the model", default=45.0,
          lo=1.0, hi=150.0),
]
READS: tuple[str, ...] = ()
PROVIDES = ("v_x", "v_y", "psi_dot", "a_x", "a_y", "x_wheel", "y_wheel", "weight")


def check(values: dict, where: str) -> None:
    """The CG must lie between the axles (0 < cg_to_front_axle < wheelbase)."""
    a, L = values["cg_to_front_axle"], values["wheelbase"]
    if not a < L:
        raise InputError(f"{where}: chassis.cg_to_front_axle = {a:g} m puts the CG outside the "
                         f"wheelbase ({L:g} m); it must be between 0 and chassis.wheelbase")


def apply(ctx: Context) -> None:
    """Declare the body states and the CG accelerations; publish geometry."""
    vmax = ctx.v("speed_max")
    ctx.state("v_x", "m/s", 15.0, 0.0, vmax, "longitudinal velocity of the CG, body axes")
    ctx.state("v_y", "m/s", 1.0, -10.0, 10.0, "lateral velocity of the CG, body axes")
    ctx.state("psi_dot", "rad/s", 1.0, -5.0, 5.0, "yaw rate")
    ctx.provide("a_x", ctx.b.algebraic("a_x", "m/s^2", 10.0, -40.0, 40.0,
                                       "longitudinal acceleration of the CG, body axes"))
    ctx.provide("a_y", ctx.b.algebraic("a_y", "m/s^2", 10.0, -40.0, 40.0,
                                       "lateral acceleration of the CG, body axes"))
    L, a = ctx.p("wheelbase"), ctx.p("cg_to_front_axle")
    ctx.provide("x_wheel", {"fl": a, "fr": a, "rl": a - L, "rr": a - L})
    tf, tr = ctx.p("track_front"), ctx.p("track_rear")
    ctx.provide("y_wheel", {"fl": tf / 2, "fr": -tf / 2, "rl": tr / 2, "rr": -tr / 2})
    ctx.provide("weight", ctx.p("mass") * G)


def finalize(ctx: Context) -> None:
    """Newton's law in body axes with every force the effects added; the yaw equation."""
    m, b = ctx.p("mass"), ctx.b
    v_x, v_y, r = ctx.get("v_x"), ctx.get("v_y"), ctx.get("psi_dot")
    a_x, a_y = ctx.get("a_x"), ctx.get("a_y")
    fx, fy, mz = ca.sum1(ca.vertcat(*ctx.force_x)), ca.sum1(ca.vertcat(*ctx.force_y)), \
        ca.sum1(ca.vertcat(*ctx.moment_z))
    b.subject_to_eq("newton_x", m * a_x - fx, "N", 1000.0)
    b.subject_to_eq("newton_y", m * a_y - fy, "N", 1000.0)
    b.set_der(v_x, a_x + r * v_y)
    b.set_der(v_y, a_y - r * v_x)
    b.set_der(r, mz / ctx.p("yaw_inertia"))
    b.output("f_x_total", fx, "N", "sum of longitudinal forces on the car, body axes")
    b.output("f_y_total", fy, "N", "sum of lateral forces on the car, body axes")
    b.output("m_z_total", mz, "N m", "sum of yaw moments about the CG")
    b.output("a_x_g", a_x / G, "g", "longitudinal acceleration of the CG")
    b.output("a_y_g", a_y / G, "g", "lateral acceleration of the CG")
    b.output("speed", ca.sqrt(v_x**2 + v_y**2), "m/s", "speed of the CG")
    b.output("beta", ca.atan2(v_y, v_x), "rad", "side-slip angle of the CG")
