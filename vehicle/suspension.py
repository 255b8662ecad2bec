"""Inclination angle of every wheel from static camber, camber gain and body roll.

Seed thesis §4.7 eq. (27): ``IA = IA_static + dIA/dz (z_wheel - z_static)``, with the camber gain
``dIA/dz`` a constant over the travel (issue 3 replaces it by the kinematics of the hardpoints).
Camber ``c`` is signed as usual (negative: top of the wheel towards the car); the tyre receives the
ISO 8855 inclination angle ``gamma`` (rotation of the wheel about x, positive leaning to -y), so
``gamma_left = -c_left + phi`` and ``gamma_right = c_right + phi`` with the body roll ``phi``.
With ``[effects] kinematics`` the camber comes from the hardpoints over wheel and rack travel
(``vehicle.geometry``: KPI and caster make it change with steer).

Candidate effects (``vehicle.candidates``): the camber gains, and ``camber`` itself, the scale
``camber_scale`` of every inclination angle (static camber, gain and roll together: 1 the file's
geometry, 0 upright tyres, exactly the model with ``[effects] camber`` off), so that a file with
camber off is ranked in a build with camber on at scale 0 and the missing camber is found.
"""

from __future__ import annotations

from vehicle import geometry
from vehicle.context import LEFT, WHEELS, Context
from vehicle.declarations import BIG_STEP_STEER, STEADY_CIRCLE, Candidate, Param

NAME = "camber"
OPTIONAL = True
PARAMS = [
    Param("suspension", "camber_front", "rad", "static camber of the front wheels", lo=-0.15,
          hi=0.15),
    Param("suspension", "camber_rear", "rad", "static camber of the rear wheels", lo=-0.15,
          hi=0.15),
    Param("suspension", "camber_gain_front", "rad/m", "front camber change per wheel bump",
          default=0.0, lo=-5.0, hi=5.0),
    Param("suspension", "camber_gain_rear", "rad/m", "rear camber change per wheel bump",
          default=0.0, lo=-5.0, hi=5.0),
    Param("suspension", "camber_scale", "-", "scale of every wheel's inclination angle (1: the "
          "file's camber and roll; 0: upright tyres)", default=1.0, lo=0.0, hi=2.0),
]
CANDIDATES = [
    Candidate(f"camber_gain_{axle}", f"camber_gain_{axle}", null=0.0, lo=-2.0, hi=2.0,
              realistic=gain, unit="rad/m",
              doc=f"{axle} camber change per wheel bump (thesis §4.7 eq. 27); 0 leaves the "
                  "static camber and the roll; not in the model with [effects] kinematics "
                  "(camber from the hardpoints) or camber off", shown_by=shown)
    for axle, gain, shown in (("front", -0.35, (STEADY_CIRCLE,)),
                              ("rear", -0.30, (STEADY_CIRCLE, BIG_STEP_STEER)))
] + [
    Candidate("camber", "camber_scale", null=0.0, lo=0.0, hi=1.5, realistic=1.0, unit="-",
              needs=(NAME,),
              doc="the tyres' inclination angles, static camber, camber gain and body roll "
                  "together (thesis §4.7 eq. 27; camber thrust, Pacejka 2012 §4.3.2), scaled "
                  "by camber_scale; 0 gives gamma = 0 exactly, the model with [effects] camber "
                  "off", shown_by=(STEADY_CIRCLE, BIG_STEP_STEER)),
]
READS = ("v_x", "z_{w}", "x_rack", "phi", "kinematic_fits")
PROVIDES = ("gamma_{w}",)


def apply(ctx: Context) -> None:
    """Publish ``gamma_<wheel>`` (zero for every wheel when the effect is off)."""
    for w in WHEELS:
        if not ctx.on(NAME):
            ctx.put(f"gamma_{w}", 0.0 * ctx.get("v_x"), "rad", f"inclination angle of the {w} tyre")
            continue
        ax = "front" if w.startswith("f") else "rear"
        if ctx.on("kinematics"):
            camber = geometry.camber(ctx, w, ctx.get(f"z_{w}"), ctx.get("x_rack"))
        else:
            camber = ctx.p(f"camber_{ax}") + ctx.p(f"camber_gain_{ax}") * ctx.get(f"z_{w}")
        gamma = (-camber if w in LEFT else camber) + ctx.get("phi")
        scale = ctx.magnitude("camber_scale", 1.0)
        if scale is not None:
            gamma = scale * gamma
        ctx.put(f"gamma_{w}", gamma, "rad", f"inclination angle of the {w} tyre, ISO 8855")
