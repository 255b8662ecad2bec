"""Aerodynamic drag and downforce acting at an aerodynamic reference point (seed thesis §4.3).

    F_drag = 1/2 rho CdA v_x^2,      F_down = 1/2 rho ClA v_x^2   (ClA > 0 means downforce)

The reference point lies ``x_aero`` behind the front axle and ``h_aero`` above the ground.  Its x
position sets the lift distribution, thesis eq. (8): the front axle carries the share
``LD = 1 - x_aero / L`` of the downforce (eqs. 18-19), and the drag, acting at height ``h_aero``,
moves ``F_drag h_aero / L`` of load from the front to the rear axle.  Still air, no side wind.
Downforce and drag are candidate effects (``vehicle.candidates``): with ``cla = cda = 0`` every
force is an exact zero, so the model equals the aero-off model numerically.
"""

from __future__ import annotations

from vehicle.context import Context
from vehicle.declarations import ACCELERATION, COASTDOWN, Candidate, Param

NAME = "aero"
OPTIONAL = True
PARAMS = [
    Param("aero", "air_density", "kg/m^3", "density of the air", default=1.225, lo=0.5, hi=1.5),
    Param("aero", "cda", "m^2", "drag coefficient times frontal area", lo=0.0),
    Param("aero", "cla", "m^2", "downforce coefficient times frontal area (positive = downforce)"),
    Param("aero", "x_aero", "m", "aerodynamic reference point behind the front axle"),
    Param("aero", "h_aero", "m", "height of the aerodynamic reference point", lo=0.0, hi=2.0),
]
CANDIDATES = [
    Candidate("downforce", "cla", null=0.0, lo=0.0, hi=6.0, realistic=3.0, unit="m^2",
              doc="aerodynamic downforce 1/2 rho ClA v_x^2 at the reference point x_aero "
                  "(thesis §4.3); ClA = 0 adds exactly zero load (the aero-off model)",
              needs=("aero",), shown_by=(ACCELERATION,)),
    Candidate("drag", "cda", null=0.0, lo=0.0, hi=3.0, realistic=1.5, unit="m^2",
              doc="aerodynamic drag 1/2 rho CdA v_x^2 and its pitch transfer (thesis §4.3); "
                  "CdA = 0 adds exactly zero force (the aero-off model)", needs=("aero",),
              shown_by=(COASTDOWN,)),
]
READS = ("v_x",)
PROVIDES = ("f_drag", "f_down", "f_down_front", "f_down_rear", "pitch_transfer_drag")


def apply(ctx: Context) -> None:
    """Publish drag, front and rear downforce; add the drag to the body forces.

    Switched off, every force is absent: 0, and no output channel.
    """
    if not ctx.on(NAME):
        for name in PROVIDES:
            ctx.provide(name, 0.0)
        return
    q = 0.5 * ctx.p("air_density") * ctx.get("v_x") ** 2
    drag = ctx.put("f_drag", ctx.p("cda") * q, "N", "aerodynamic drag")
    down = ctx.put("f_down", ctx.p("cla") * q, "N", "aerodynamic downforce")
    share_front = 1 - ctx.p("x_aero") / ctx.p("wheelbase")
    ctx.put("f_down_front", down * share_front, "N", "downforce on the front axle")
    ctx.put("f_down_rear", down * (1 - share_front), "N", "downforce on the rear axle")
    ctx.provide("pitch_transfer_drag", drag * ctx.p("h_aero") / ctx.p("wheelbase"))
    ctx.force_x.append(-drag)
