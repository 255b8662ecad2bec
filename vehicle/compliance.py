"""Elastic deformation of the suspension links and the steering, inside the optimal control
problem (seed thesis §5; issue 3).

Each corner's upright is held by six two-force links (``vehicle.links.LINKS``) whose ends are the
hardpoints of the vehicle file.  The road's force on the tyre, applied at the contact patch, loads
the links (thesis §5.2, static equilibrium of the upright: ``t = -A^-1 w``); the links stretch
(``e_i = t_i / k_i``: Hooke's law for metal tubes, eq. 37, or the thesis' CFRP tube with bonded
inserts corrected by the tensile tests, eqs. 38-45 and Table 1); the upright moves by the small
rigid-body motion ``q = -A^-T e`` (virtual work), whose rotation about z changes the wheel's steer
angle and about x its inclination angle.  The tie-rod loads push the rack, the pinion torque
``T = F_rack c_factor`` (eq. 35) twists the steering shaft (``GJ/L``) and the steering wheel
angle reaching the rack grows by ``T / k_shaft``.

Link and shaft compliance are candidate effects (``vehicle.candidates``): scales ``s`` on the
compliances, ``e = s t / k`` and ``twist = s T / k_shaft``, written as products so that ``s = 0``
gives the rigid solution ``theta = 0`` of well-posed residuals (their Jacobian in the deflections
is then the identity), not a division by a zero stiffness.  With compliance on and a scale of 1
(the default) the factor is left out, as before.

The loop tyre force -> link load -> deflection -> slip angle and camber -> tyre force is closed by
algebraic variables (``theta_x_<w>``, ``theta_z_<w>``, ``delta_sw_twist``) and their residuals:
the NLP solves it, nothing is iterated outside.  Rigid and compliant are the same model with the
``[effects] compliance`` switch off or on; the link loads are output channels in both.

Simplifications (stated): all road forces act at the contact patch (outboard brakes; with the
inboard motor the drive force really enters at the wheel centre), the load is the change from the
static load (the alignment is set on the loaded car), the links' geometry is that of the design
position, the right corners mirror the left ones.  The tyre's aligning moment is applied about
the vertical axis at the contact patch (it loads the tie rods through the upright).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from ocp.errors import InputError
from vehicle import links
from vehicle.context import FRONT, G, LEFT, WHEELS, Context, expand
from vehicle.declarations import STEADY_CIRCLE, Candidate, Param
from vehicle.kinematics import default_corners
from vehicle.kinematics import HARDPOINTS as POINTS
from vehicle.kinematics import corner_from_values as corner

NAME = "compliance"
OPTIONAL = True
DEFAULT_ON = False
TWIST_SCALE = 5e-3   # rad
_OUTER = ("lower_outer", "lower_outer", "upper_outer", "upper_outer", "tie_outer", "push_outer")
_INNER = ("lower_front", "lower_rear", "upper_front", "upper_rear", "tie_inner", "push_inner")
# Link materials: (kind, outer diameter, wall or tube name, Young's modulus).  Steel E 205 GPa,
# aluminium 7075 E 71.7 GPa (handbook values); CFRP from the thesis' Table 1 (vehicle.links).
MATERIALS = {
    "cfrp_18mm": ("cfrp", "18mm"), "cfrp_10mm": ("cfrp", "10mm"),
    "steel_tube_16x1": ("metal", 0.016, 0.001, 205e9),
    "steel_tube_12x1": ("metal", 0.012, 0.001, 205e9),
    "steel_rod_8": ("metal", 0.008, 0.004, 205e9),
    "aluminium_tube_16x2": ("metal", 0.016, 0.002, 71.7e9),
}
_DEFAULT_MATERIAL = {"lower_front": "cfrp_18mm", "lower_rear": "cfrp_18mm",
                     "upper_front": "cfrp_18mm", "upper_rear": "cfrp_18mm",
                     "tie_rod": "cfrp_10mm", "push_rod": "cfrp_18mm"}


def _params() -> list[Param]:
    corners = default_corners()
    out = []
    for axle in ("front", "rear"):
        for pt in POINTS:
            out.append(Param(f"hardpoints.{axle}", f"hp_{axle}_{pt}", "m",
                             f"{axle} left-corner hardpoint {pt} (from the axle centre at "
                             "wheel-centre height)", default=list(getattr(corners[axle], pt)),
                             kind=list, file_key=pt))
        for link in links.LINKS:
            out.append(Param(f"links.{axle}", f"link_{axle}_{link}", "-",
                             f"material of the {axle} {link}", default=_DEFAULT_MATERIAL[link],
                             kind=str, choices=tuple(MATERIALS), file_key=link))
            out.append(Param("compliance", f"k_{axle}_{link}", "N/m",
                             f"axial stiffness of the {axle} {link} (default: from its material "
                             "and length)", default=None, lo=0.0, lo_open=True))
    out += [
        Param("compliance", "shaft_shear_modulus", "Pa", "steering shaft shear modulus",
              default=79e9, lo=0.0, lo_open=True),
        Param("compliance", "shaft_outer_diameter", "m", "steering shaft outer diameter",
              default=0.020, lo=0.0, lo_open=True),
        Param("compliance", "shaft_inner_diameter", "m", "steering shaft inner diameter",
              default=0.016, lo=0.0),
        Param("compliance", "shaft_length", "m", "steering shaft length", default=0.50,
              lo=0.0, lo_open=True),
        Param("compliance", "link_compliance_scale", "-",
              "scale on the links' compliances 1/k with compliance on (1: the materials'; 0: "
              "rigid links)", default=1.0, lo=0.0, hi=10.0),
        Param("compliance", "steering_compliance_scale", "-",
              "scale on the steering shaft's torsional compliance L/(GJ) with compliance on "
              "(1: the shaft's; 0: a rigid shaft)", default=1.0, lo=0.0, hi=10.0),
    ]
    return out


PARAMS = _params()
CANDIDATES = [
    Candidate("link_compliance", "link_compliance_scale", null=0.0, lo=0.0, hi=3.0,
              realistic=1.0, unit="-",
              doc="elastic suspension links: elongation e = s t / k of every link (thesis §5, "
                  "eqs. 37-45); s = 0 gives e = 0 and upright rotations exactly 0 (the rigid "
                  "model), 1 the links' materials", needs=("compliance",),
              shown_by=(STEADY_CIRCLE,)),
    Candidate("steering_compliance", "steering_compliance_scale", null=0.0, lo=0.0, hi=3.0,
              realistic=1.0, unit="-",
              doc="steering-shaft twist s T L/(GJ) (thesis eq. 35); s = 0 gives a twist of "
                  "exactly 0 (a rigid shaft), 1 the shaft of the file", needs=("compliance",),
              shown_by=(STEADY_CIRCLE,)),
]
READS: tuple[str, ...] = ()
FINALIZE_READS = ("f_body_{w}", "f_z_{w}", "m_z_{w}")
PROVIDES = ("delta_sw_twist", "delta_compliance_{w}", "gamma_compliance_{w}")


def _stiffness(material: str, length: float) -> float:
    spec = MATERIALS[material]
    if spec[0] == "cfrp":
        return links.cfrp_link_stiffness(spec[1], length)
    _, od, wall, modulus = spec
    return links.metal_link_stiffness(length, links.tube_area(od, od - 2 * wall), modulus)


def check(values: dict, where: str) -> None:
    """Hardpoints must hold the upright; fill the link stiffnesses from materials and lengths."""
    for axle in ("front", "rear"):
        c = corner(values, axle)
        half = values[f"track_{axle}"] / 2
        if abs(c.wheel_centre[1] - half) > 0.005:
            raise InputError(f"{where}: hardpoints.{axle}.wheel_centre y = {c.wheel_centre[1]:g} m "
                             f"does not match chassis.track_{axle} / 2 = {half:g} m; make them "
                             "agree within 5 mm")
        outer = np.array([getattr(c, p) for p in _OUTER])
        inner = np.array([getattr(c, p) for p in _INNER])
        try:
            links.upright_equilibrium(outer, inner, c.contact_patch(), f"{axle} left")
        except InputError as exc:
            raise InputError(f"{where}: [hardpoints.{axle}]: {exc}") from None
        for i, link in enumerate(links.LINKS):
            if values.get(f"k_{axle}_{link}") is None:
                length = float(np.linalg.norm(inner[i] - outer[i]))
                values[f"k_{axle}_{link}"] = _stiffness(values[f"link_{axle}_{link}"], length)


def _geometry(values: dict, w: str) -> dict:
    """Numeric matrices of one wheel's corner (right corners mirror the left ones)."""
    axle = "front" if w in FRONT else "rear"
    c = corner(values, axle)
    flip = np.array([1.0, 1.0, 1.0]) if w in LEFT else np.array([1.0, -1.0, 1.0])
    outer = np.array([getattr(c, p) for p in _OUTER]) * flip
    inner = np.array([getattr(c, p) for p in _INNER]) * flip
    a = links.upright_equilibrium(outer, inner, c.contact_patch() * flip, w)
    u = (inner - outer) / np.linalg.norm(inner - outer, axis=1)[:, None]
    return {"axle": axle, "ginv": np.linalg.inv(a), "tie_y": -u[4, 1]}


def apply(ctx: Context) -> None:
    """Declare the deflection algebraics (compliance on) and publish their effect.

    Switched off, the deflections are absent: the shaft twist and every wheel's compliant steer
    and inclination change are 0.
    """
    ctx.provide("_link_geometry", {w: _geometry(ctx.values, w) for w in WHEELS})
    if not ctx.on(NAME):
        for name in expand(PROVIDES, NAME, "PROVIDES"):
            ctx.provide(name, 0.0)
        return
    b = ctx.b
    for w in WHEELS:
        tx = b.algebraic(f"theta_x_{w}", "rad", 1e-3, -0.1, 0.1,
                         f"compliant rotation of the {w} upright about x (inclination change)")
        tz = b.algebraic(f"theta_z_{w}", "rad", 1e-3, -0.1, 0.1,
                         f"compliant rotation of the {w} upright about z (steer change)")
        ctx.provide(f"gamma_compliance_{w}", tx)
        ctx.provide(f"delta_compliance_{w}", tz)
    # Scales: the deflections' typical size on the default car's skid-pad (measured maxima:
    # upright rotations 2-5 mrad, shaft twist 8.5 mrad).
    ctx.provide("delta_sw_twist", b.algebraic(
        "delta_sw_twist", "rad", TWIST_SCALE, -1.0, 1.0,
        "steering-shaft twist added to the steering wheel angle"))


def _shaft_stiffness(ctx: Context):
    p = ctx.p
    j = math.pi * (p("shaft_outer_diameter") ** 4 - p("shaft_inner_diameter") ** 4) / 32
    return p("shaft_shear_modulus") * j / p("shaft_length")


def _scales(ctx: Context) -> tuple:
    """The link and shaft compliance scales (None: the factor 1 left out, or compliance off)."""
    if not ctx.on(NAME):
        return None, None
    return (ctx.magnitude("link_compliance_scale", 1.0),
            ctx.magnitude("steering_compliance_scale", 1.0))


def finalize(ctx: Context) -> None:
    """Link loads and elongations (outputs); the deflection residuals when compliance is on."""
    geo, m, L, a = ctx.get("_link_geometry"), ctx.p("mass"), ctx.p("wheelbase"), \
        ctx.p("cg_to_front_axle")
    link_scale, shaft_scale = _scales(ctx)
    static = {"front": m * G * (L - a) / L / 2, "rear": m * G * a / L / 2}
    rack = 0
    for w in WHEELS:
        g = geo[w]
        fx_b, fy_b = ctx.get(f"f_body_{w}")
        load = ca.vertcat(fx_b, fy_b, ctx.get(f"f_z_{w}") - static[g["axle"]], 0, 0,
                          ctx.get(f"m_z_{w}"))
        t = -ca.mtimes(ca.DM(g["ginv"]), load)
        k = ca.vertcat(*[ctx.p(f"k_{g['axle']}_{link}") for link in links.LINKS])
        e = t / k if link_scale is None else link_scale * t / k
        for i, link in enumerate(links.LINKS):
            ctx.b.output(f"t_{w}_{link}", t[i], "N", f"axial load of the {w} {link}, tension +")
            ctx.b.output(f"e_{w}_{link}", e[i], "m", f"elongation of the {w} {link}")
        q = -ca.mtimes(ca.DM(g["ginv"]).T, e)
        if w in FRONT:
            rack += t[4] * g["tie_y"]
        if ctx.on(NAME):
            ctx.b.subject_to_eq(f"theta_x_{w}_def", ctx.get(f"gamma_compliance_{w}") - q[3],
                                "rad", 1e-3)
            ctx.b.subject_to_eq(f"theta_z_{w}_def", ctx.get(f"delta_compliance_{w}") - q[5],
                                "rad", 1e-3)
    ctx.b.output("f_rack", rack, "N", "force of the tie rods on the rack along +y")
    twist = rack * ctx.p("c_factor") / _shaft_stiffness(ctx)
    if shaft_scale is not None:
        twist = shaft_scale * twist
    if ctx.on(NAME):
        ctx.b.subject_to_eq("delta_sw_twist_def", ctx.get("delta_sw_twist") - twist, "rad",
                            TWIST_SCALE)
