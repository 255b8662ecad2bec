"""Pacejka Magic Formula tyre forces from standard ``.tir`` property files, symbolic in CasADi.

Two versions of the Magic Formula are read:

* **MF5.2 / PAC2002** (``FITTYP`` = 6, 21 or 52): no inflation-pressure terms, camber enters
  through PDY3, PEY3/PEY4, PKY3, PHY3 and PVY3/PVY4, scaled by LGAX/LGAY.
* **MF6.1** (``FITTYP`` = 61 or 62): Pacejka, *Tyre and Vehicle Dynamics*, 3rd ed. (2012),
  section 4.3.2, equations (4.E1)-(4.E67), with pressure terms PPX*/PPY*, PKY4-PKY7, PEY5 and the
  camber stiffness K_yγ0 moved into S_Hy / S_Vy.  Turn slip is not modelled (all ζ_i = 1), the
  speed dependence of friction (LMUV) is not modelled (λ*_μ = λ_μ).

Beyond the file's scaling factors, a *load-sensitivity scaling* multiplies PDX2 and PDY2, the
fall-off of the peak friction with load in (4.E13) and (4.E23) (a candidate effect of
``vehicle.tyres``; 1 is the file's tyre).  Where the file holds PDX2 or PDY2 at 0 (a tyre
fitted without load sensitivity) the scaling moves it from a reference slope instead,
``PD2 = (lambda - 1) LOAD_FALL_REFERENCE``, so that the effect can be found on such a file.

The steady-state forces F_x, F_y and the self-aligning moment M_z are computed (no overturning
or rolling-resistance moment, no relaxation); see :meth:`MagicFormula.aligning_moment` for the
M_z equations (4.E31)-(4.E47) and (4.E71)-(4.E78) and their simplifications.

Sign conventions (ISO 8855 / TYDEX W axes: x forward in the wheel plane, y to the left, z up)
--------------------------------------------------------------------------------------------
* slip ratio ``kappa = (ω R_e − v_x) / |v_x|``: positive when driving, giving ``f_x > 0``.
* slip angle ``alpha = atan(v_y / v_x)`` of the wheel-centre velocity in wheel axes, positive
  counter-clockwise seen from above.  A wheel with ``v_y > 0`` slides to the left (+y); the
  friction force opposes the sliding, so ``f_y < 0`` for ``alpha > 0``.  ``.tir`` files fitted in
  ISO axes encode this with a negative PKY1 (K_yα < 0 in (4.E25)); ``f_y ≈ −C_Fα α`` with the
  positive cornering stiffness ``C_Fα`` returned by :meth:`MagicFormula.cornering_stiffness`.
* inclination angle ``gamma``: rotation of the wheel plane about the wheel x axis, positive
  clockwise looking forward (top of the wheel leaning to the right, towards −y).  The camber
  thrust points to where the top leans, so ``f_y < 0`` at ``alpha = 0`` for ``gamma > 0``
  (negative PKY6 for MF6.1; negative PVY3 / positive PHY3 for MF5.2 files).
* aligning moment ``m_z`` about the wheel z axis (up) at the contact centre, positive
  counter-clockwise seen from above.  The side force acts a pneumatic trail t > 0 *behind* the
  contact centre, at x = −t, so its moment is ``x·F_y − y·F_x = −t·F_y`` (4.E31, 4.E72): for
  ``alpha > 0`` (velocity rotated counter-clockwise from the wheel heading) ``f_y < 0`` and
  ``m_z > 0``, which turns the wheel counter-clockwise, towards its velocity (it *aligns*).  The
  book's M_z = −t F_y + M_zr + s F_x holds unchanged in these axes (only the axes, not the sign of
  α, enter it), so the ISO-fitted coefficients (QBZ1, QDZ1 > 0) are used as they are.

Mounting side
-------------
A ``.tir`` file is fitted for the side named by TYRESIDE ('LEFT' if absent, 'SYMMETRIC' allowed).
A tyre mounted on the other side is the mirror image in the x-z plane: y, v_y, α, γ and F_y change
sign, F_x does not.  Hence, with ``file`` the formula evaluated with the file's coefficients,
``f_y(κ, α, γ) = −f_y_file(κ, −α, −γ)``, ``f_x(κ, α, γ) = f_x_file(κ, −α, −γ)`` and (M_z is a
moment about z, which changes sign under the mirror y → −y) ``m_z(κ, α, γ) = −m_z_file(κ, −α, −γ)``.

Smoothness (for gradient-based optimisers)
------------------------------------------
No branch depends on a symbolic value.  ``sgn(x)`` is replaced by ``x / sqrt(x² + ε²)`` and
``|x|`` by ``sqrt(x² + ε²) − ε`` (both exact at 0, ε = :data:`SMOOTH_EPS`); the wheel load is
clamped by a softplus to ``≥`` :data:`FZ_MIN` (exact to machine precision above ~400 N, so a
lifted wheel gives a small finite force, never NaN); divisions are guarded by small ε that carry
the sign of the nominal denominator.  Pacejka's α* = tan(α) is replaced by α itself (identical to
first order, bounded at large slip).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Union

import casadi as ca
import numpy as np

from ocp.errors import InputError
from vehicle.context import suggest
from vehicle.files import read_text

__all__ = ["TirData", "read_tir", "MagicFormula", "FZ_MIN", "SMOOTH_EPS", "EPS_EQ"]

FZ_MIN = 10.0       # [N] smooth lower bound of the wheel load
FZ_SMOOTH = 10.0    # [N] width of the softplus that clamps the load
SMOOTH_EPS = 1e-3   # [-] / [rad] width of the smooth sign / abs
EPS_DIV = 1e-6      # guard of the divisions B = K / (C D + ε), S_Hy = ... / (K_yα + ε)
EPS_EQ = 1e-6       # [rad] smoothing of the equivalent slip angles α_t,eq, α_r,eq (4.E77-78)
LOAD_FALL_REFERENCE = -0.15  # [-] PDX2, PDY2 a zero-valued file is scaled from: the shipped
#   fs_10in.tir's -0.15 (peak friction 9 % lower at twice FNOMIN), typical of FS tyres

Num = Union[float, np.ndarray, ca.SX, ca.MX, ca.DM]

REQUIRED_SECTIONS = ("MODEL", "DIMENSION", "VERTICAL", "LONGITUDINAL_COEFFICIENTS",
                     "LATERAL_COEFFICIENTS")
REQUIRED_KEYS = ("FITTYP", "FNOMIN", "UNLOADED_RADIUS", "PCX1", "PDX1", "PKX1",
                 "PCY1", "PDY1", "PKY1", "PKY2")
NUMERIC_SECTIONS = ("DIMENSION", "VERTICAL", "OPERATING_CONDITIONS", "INERTIA",
                    "LONGITUDINAL_COEFFICIENTS", "LATERAL_COEFFICIENTS",
                    "SCALING_COEFFICIENTS", "ALIGNING_COEFFICIENTS",
                    "OVERTURNING_COEFFICIENTS", "ROLLING_COEFFICIENTS")
VERSIONS = {6: "MF5.2", 21: "MF5.2", 52: "MF5.2", 61: "MF6.1", 62: "MF6.1"}
SI_UNITS = {"LENGTH": ("METER", "METRE", "M"), "FORCE": ("NEWTON", "N"),
            "ANGLE": ("RADIAN", "RADIANS", "RAD"), "MASS": ("KG", "KILOGRAM"),
            "TIME": ("SECOND", "SEC", "S")}
# Hard ranges of the coefficients the model uses (issue 11): (lo, hi, source); lo/hi exclusive
# where a zero would divide or make the tyre force-free.  Pacejka = Tyre and Vehicle Dynamics, 3rd
# ed. 2012, ch. 4 (the MF6.1 / MF5.2 equations and the typical values of its Tables 4.2-4.4).
_PAC = "Pacejka 2012 ch. 4"
COEFFICIENT_RANGES: dict[str, tuple[float, float, str]] = {
    "FNOMIN": (50.0, 20000.0, f"nominal load, a divisor of dfz (4.E2a); FS 0.6-1.1 kN, {_PAC}"),
    "UNLOADED_RADIUS": (0.1, 1.0, "free radius; 10-13 in FS tyres 0.20-0.26 m"),
    "WIDTH": (0.05, 1.0, "section width; FS 0.15-0.25 m"),
    "VERTICAL_STIFFNESS": (1e4, 1e7, "a divisor of the loaded radius; FS ~1e5 N/m"),
    "NOMPRES": (1e4, 1e6, "nominal pressure, a divisor of dpi (4.E2b); FS 0.6-1 bar"),
    "INFLATION_PRESSURE": (1e4, 1e6, "pressure; FS 0.6-1 bar"),
    "LFZO": (0.1, 10.0, f"scales FNOMIN, a divisor (4.E1), {_PAC} §4.3.2"),
    "LMUX": (1e-3, 10.0, f"peak friction scaling, > 0 or the tyre has no grip, {_PAC} §4.3.2"),
    "LMUY": (1e-3, 10.0, f"peak friction scaling, > 0 or the tyre has no grip, {_PAC} §4.3.2"),
    "PCX1": (0.1, 5.0, f"shape factor C_x (4.E11), ~1.65, {_PAC}"),
    "PCY1": (0.1, 5.0, f"shape factor C_y (4.E21), ~1.3, {_PAC}"),
    "PDX1": (0.1, 5.0, f"peak friction mu_x at FNOMIN (4.E13), FS ~1.6, {_PAC}"),
    "PDY1": (0.1, 5.0, f"peak friction mu_y at FNOMIN (4.E23), FS ~1.6, {_PAC}"),
    "PKX1": (0.1, 500.0, f"slip stiffness K_xk / Fz (4.E15), ~15-40, {_PAC}"),
    "KPUMAX": (1e-3, 2.0, "upper bound of the fitted slip ratio, > 0"),
    "KPUMIN": (-2.0, -1e-3, "lower bound of the fitted slip ratio, < 0"),
    "ALPMAX": (1e-3, 1.57, "upper bound of the fitted slip angle [rad], > 0"),
    "ALPMIN": (-1.57, -1e-3, "lower bound of the fitted slip angle [rad], < 0"),
}
# |value| range of coefficients that may be of either sign but must not be 0 (divisors)
NONZERO_RANGES: dict[str, tuple[float, float, str]] = {
    "PKY1": (0.1, 500.0, f"cornering stiffness K_ya / Fz (4.E25), ISO files ~ -15..-40, {_PAC}"),
    "PKY2": (0.01, 100.0, f"load of the K_ya peak / FNOMIN, a divisor in (4.E25), {_PAC}"),
    "PKY4": (0.1, 10.0, f"curvature of K_ya(Fz) (4.E25), 2 when absent, {_PAC}"),
}

# Signs fixed by the sign convention of the file.  MF 5.2 / PAC2002 and MF 6.1 property files
# (every FITTYP read here) are fitted in ISO axes (TYDEX W: x forward, y left, z up; slip angle
# alpha = atan(v_y / v_x) of the wheel as in ISO 8855, which is how vehicle/tyres.py computes it):
# fs_10in.tir says so in its header ("Sign convention: ISO 8855 / TYDEX W axes (PKY1 < 0 ...)"),
# and no [MODEL] key of the format selects another.  TYRESIDE does not change these signs (the
# mirror image flips alpha and F_y together).  With D = mu F_z > 0 and C > 0, F_y = D sin(C atan(B
# alpha)) has the sign of B = K_ya / (C D) at small slip, so the cornering stiffness K_ya =
# PKY1 F'z0 sin(PKY4 atan(F_z / (PKY2 F'z0))) (4.E25) must be negative: positive alpha, the wheel
# sliding to +y, gives a force to -y.  A positive one pushes the wheel the way it slides (a fit
# in SAE or adapted-ISO axes, or a lost minus sign).  The other sign-fixed coefficients are
# magnitudes, positive in every convention (the sign of F_y is in K_ya alone):
CONVENTION = ("the ISO sign convention of MF 5.2 / 6.1 .tir files (TYDEX W axes, slip angle "
              "alpha = atan(v_y / v_x) as ISO 8855)")
POSITIVE = {
    "PCX1": "the shape factor C_x (4.E11)", "PCY1": "the shape factor C_y (4.E21)",
    "PDX1": "the peak friction mu_x at FNOMIN, D_x = mu_x F_z (4.E13)",
    "PDY1": "the peak friction mu_y at FNOMIN, D_y = mu_y F_z (4.E23); the sign of F_y comes "
            "from K_ya (PKY1 < 0)",
    "PKX1": "the slip stiffness K_xk / F_z at FNOMIN (4.E15): driving slip gives a driving "
            "force",
}
# Plausibility (soft) ranges: outside them the file loads and VehicleSpec.warnings gets a line
# (printed by the run, summary.json vehicle_warnings), as for the vehicle file's soft ranges
# (vehicle/ranges.py).  key -> (lo, hi, source; the scaling factor the value is multiplied by
# before the comparison, or None).  Sources: [figs] shared/reference/fs-vehicle-figures.md (a
# 10-inch FS slick on asphalt: peak friction 1.5-1.7 near its nominal load of 650-700 N, lower
# at higher load); [Pacejka] Tyre and Vehicle Dynamics, 3rd ed. 2012, ch. 4 (what each
# coefficient means; C_x ~1.65, C_y ~1.3 for the shape factors; E <= 1 (4.E14, 4.E24));
# [mfeval] the MF 6.1 car tyre of mfeval's readTIR defaults (FNOMIN 4000 N, 200 kN/m, PCX1
# 1.65, PCY1 1.3, PDX1 1.3, PDY1 1.1, PKX1 20, PKY1 -20, PKY2 1, PKY4 2, QDZ1 0.12): the other
# end from an FS slick; [shipped] the project's own fs_10in.tir (its header gives the targets:
# 22 kN/rad at 700 N, a 25 mm trail); [phys] what the coefficient is.
PLAUSIBLE_RANGES: dict[str, tuple[float, float, str, str | None]] = {
    "FNOMIN": (300.0, 2000.0, "[figs] FS tyres are fitted near their static load, 650-700 N; "
               "[mfeval] a car tyre 4 kN", None),
    "UNLOADED_RADIUS": (0.18, 0.30, "[phys] 10-13 in FS tyres, 16-20.5 in diameter: "
                        "0.20-0.26 m", None),
    "WIDTH": (0.12, 0.28, "[phys] FS tyres 6-10 in wide: 0.15-0.25 m", None),
    "VERTICAL_STIFFNESS": (4e4, 4e5, "[shipped] a 10-in FS slick ~1e5 N/m; [mfeval] a car "
                           "tyre 2e5 N/m", None),
    "NOMPRES": (4e4, 1.6e5, "[phys] FS slicks run 8-16 psi, 55-110 kPa", None),
    "INFLATION_PRESSURE": (4e4, 1.6e5, "[phys] FS slicks run 8-16 psi, 55-110 kPa", None),
    "PCX1": (1.0, 2.0, "[Pacejka] 1 < C < 2: a peak, and a sliding force D sin(C pi/2) of the "
             "slip's sign; typical C_x 1.65", None),
    "PCY1": (1.0, 2.0, "[Pacejka] 1 < C < 2: a peak, and a sliding force D sin(C pi/2) of the "
             "slip's sign; typical C_y 1.3", None),
    "PDX1": (1.0, 2.2, "[figs] peak friction of an FS slick on asphalt 1.5-1.7; above ~2 a fit "
             "to a test-rig belt, to be scaled to the road with LMUX; [mfeval] a car tyre 1.3",
             "LMUX"),
    "PDY1": (1.0, 2.2, "[figs] peak friction of an FS slick on asphalt 1.5-1.7; above ~2 a fit "
             "to a test-rig belt, to be scaled to the road with LMUY; [mfeval] a car tyre 1.1",
             "LMUY"),
    "PDX2": (-0.6, 0.05, "[figs] friction falls with load: PDX2 < 0 (the shipped -0.15: 1.60 "
             "at FNOMIN, 1.45 at twice)", None),
    "PDY2": (-0.6, 0.05, "[figs] friction falls with load: PDY2 < 0 (the shipped -0.15: 1.60 "
             "at FNOMIN, 1.45 at twice)", None),
    "PEX1": (-10.0, 1.0, "[Pacejka] the curvature E_x must stay <= 1 (4.E14)", None),
    "PEY1": (-10.0, 1.0, "[Pacejka] the curvature E_y must stay <= 1 (4.E24)", None),
    "PKX1": (10.0, 100.0, "slip stiffness per unit load: [mfeval] 20 for a car tyre; "
             "[shipped] 40 for the FS slick", None),
    "PKY1": (-100.0, -10.0, "cornering stiffness per unit nominal load: [mfeval] -20 for a car "
             "tyre; [shipped] -39 for the FS slick (22 kN/rad at 700 N)", None),
    "PKY2": (0.5, 5.0, "[Pacejka] the load of the K_ya peak in units of FNOMIN (4.E25): "
             "[mfeval] 1, [shipped] 2", None),
    "PKY4": (1.0, 2.5, "[Pacejka] the curvature of K_ya(F_z), 2 in MF 5.2 (4.E25); above 2 the "
             "stiffness falls back to 0 at a finite load", None),
    "QDZ1": (0.02, 0.3, "[phys] pneumatic trail D_t = QDZ1 R0 at FNOMIN (4.E42): 4-60 mm on a "
             "10-in tyre, a/3 of the brush model (Pacejka 2012 ch. 3) for half contact "
             "lengths a of 12-180 mm; [mfeval] 0.12, [shipped] 0.123 (25 mm)", None),
    "LMUX": (0.3, 1.5, "the road friction scaling's range of the friction candidates "
             "(vehicle/tyres.py)", None),
    "LMUY": (0.3, 1.5, "the road friction scaling's range of the friction candidates "
             "(vehicle/tyres.py)", None),
}


def _expand(names: str) -> frozenset[str]:
    """``"PDX1-3 QBZ9"`` -> {PDX1, PDX2, PDX3, QBZ9}: numbered families written as ranges."""
    out = set()
    for name in names.split():
        match = re.fullmatch(r"(.*?)(\d+)-(\d+)", name)
        if match:
            stem, first, last = match.group(1), int(match.group(2)), int(match.group(3))
            out.update(f"{stem}{i}" for i in range(first, last + 1))
        else:
            out.add(name)
    return frozenset(out)


# The numeric keys a Magic Formula property file may hold: the coefficients of MF 6.1
# (MF-Tyre / MF-Swift 6.1, the names of Pacejka 2012 §4.3.2; 6.2's few additions), of MF 5.2 /
# PAC2002 (camber scalings LGAX/LGAY/LGAZ, relaxation PTX*/PTY*, PHY3) and the file's model,
# dimension, inertia, vertical, structural, contact-patch and validity keys -- the numeric keys
# mfeval's readTIR (MATLAB) declares, plus INFLATION_PRESSURE (read by this module), IZZ (in
# fs_10in.tir) and LMUV (lambda_muV of (4.E7)).  A [tyres.overrides] key must be one of these
# or a numeric key of the file itself: anything else would be added to the coefficients and
# never read.
TIR_KEYS = _expand(
    # [MDI_HEADER], [MODEL], [DIMENSION], [OPERATING_CONDITIONS], [INERTIA]
    "FILE_VERSION FITTYP LONGVL VXLOW USE_MODE USER_SUB_ID N_TIRE_STATES HMAX_LOCAL "
    "TIME_SWITCH_INTEG SWITCH_INTEG ROAD_INCREMENT ROAD_DIRECTION "
    "UNLOADED_RADIUS WIDTH ASPECT_RATIO RIM_RADIUS RIM_WIDTH "
    "INFLPRES INFLATION_PRESSURE NOMPRES "
    "MASS IXX IYY IZZ BELT_MASS BELT_IXX BELT_IYY GRAVITY "
    # [VERTICAL], [STRUCTURAL], [CONTACT_PATCH]
    "FNOMIN VERTICAL_STIFFNESS VERTICAL_DAMPING MC_CONTOUR_A MC_CONTOUR_B BREFF DREFF FREFF "
    "Q_RE0 Q_V1 Q_V2 Q_FZ2 Q_FCX Q_FCY Q_FCY2 Q_CAM Q_CAM1-3 Q_FYS1-3 PFZ1 BOTTOM_OFFST "
    "BOTTOM_STIFF Q_A1 Q_A2 "
    "LONGITUDINAL_STIFFNESS LATERAL_STIFFNESS YAW_STIFFNESS FREQ_LONG FREQ_LAT FREQ_YAW "
    "FREQ_WINDUP DAMP_LONG DAMP_LAT DAMP_YAW DAMP_WINDUP DAMP_RESIDUAL DAMP_VLOW Q_BVX Q_BVT "
    "PCFX1-3 PCFY1-3 PCMZ1 "
    "Q_RA1 Q_RA2 Q_RB1 Q_RB2 ELLIPS_SHIFT ELLIPS_LENGTH ELLIPS_HEIGHT ELLIPS_ORDER "
    "ELLIPS_MAX_STEP ELLIPS_NWIDTH ELLIPS_NLENGTH ENV_C1 ENV_C2 "
    # validity ranges
    "PRESMIN PRESMAX FZMIN FZMAX KPUMIN KPUMAX ALPMIN ALPMAX CAMMIN CAMMAX "
    # [SCALING_COEFFICIENTS]
    "LFZO LCX LMUX LEX LKX LHX LVX LCY LMUY LEY LKY LKYC LKZC LHY LVY LTR LRES LXAL LYKA LVYKA "
    "LS LMX LVMX LMY LMP LMUV LGAX LGAY LGAZ LSGKP LSGAL LGYR "
    # [LONGITUDINAL_COEFFICIENTS], [OVERTURNING_COEFFICIENTS]
    "PCX1 PDX1-3 PEX1-4 PKX1-3 PHX1-2 PVX1-2 PPX1-4 RBX1-3 RCX1 REX1-2 RHX1 PTX1-3 "
    "QSX1-14 PPMX1 "
    # [LATERAL_COEFFICIENTS], [ROLLING_COEFFICIENTS]
    "PCY1 PDY1-3 PEY1-5 PKY1-7 PHY1-3 PVY1-4 PPY1-5 RBY1-4 RCY1 REY1-2 RHY1-2 RVY1-6 PTY1-2 "
    "QSY1-8 "
    # [ALIGNING_COEFFICIENTS]
    "QBZ1-6 QBZ9-10 QCZ1 QDZ1-4 QDZ6-11 QEZ1-5 QHZ1-4 PPZ1-2 SSZ1-4 "
    # [TURNSLIP_COEFFICIENTS]
    "PDXP1-3 PKYP1 PDYP1-4 PHYP1-4 PECP1-2 QDTP1 QCRP1-2 QBRP1 QDRP1")
COEFFICIENT_MAX = 1e4   # |P*, Q*, R*, S*| of any fit (Pacejka's tables: |c| < 100)
SCALING_MAX = 100.0     # scaling factors L*: multiplicative, 1 = as fitted
_COEFFICIENT = re.compile(r"^[PQRS][A-Z]{1,3}[0-9]+$")
_MISSING = object()
_SECTION = re.compile(r"^\[\s*([A-Za-z0-9_]+)\s*\]")
_KEY = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)$")


# ----------------------------------------------------------------------------------- reading
@dataclass
class TirData:
    """Contents of a ``.tir`` property file.

    Attributes
    ----------
    path : Path
        The file that was read.
    sections : dict[str, dict[str, float | str]]
        Upper-case section name -> upper-case key -> value (float, or str for quoted values).
    """

    path: Path
    sections: dict[str, dict[str, Union[float, str]]] = field(default_factory=dict)
    lines: dict[str, int] = field(default_factory=dict)   # upper-case key -> line of the file
    warnings: list[str] = field(default_factory=list)     # soft-range warnings (PLAUSIBLE_RANGES)

    def where(self, key: str) -> str:
        """``"tyre file 'x.tir' line 12: KEY"`` (or ``[tyres.overrides]`` for an override)."""
        line = self.lines.get(key.upper())
        at = f" line {line}" if line else " ([tyres.overrides] of the vehicle file)"
        return f"tyre file '{self.path}'{at}: {key.upper()}"

    def get(self, key: str, default: Any = _MISSING) -> Any:
        """Value of ``key`` from whichever section holds it (case-insensitive).

        Raises
        ------
        InputError
            If the key is absent and no default is given.
        """
        key = key.upper()
        for values in self.sections.values():
            if key in values:
                return values[key]
        if default is _MISSING:
            raise InputError(f"tyre file '{self.path}' has no coefficient {key}; "
                             "add it to the property file")
        return default

    def number(self, key: str, default: Any = _MISSING) -> float:
        """Like :meth:`get`, but the value must be a number (InputError otherwise)."""
        value = self.get(key, default)
        if not isinstance(value, float):
            raise InputError(f"tyre file '{self.path}': {key.upper()} = {value!r} is not a "
                             "number; give a numeric value")
        return value


def read_tir(path: Union[str, Path], overrides: dict[str, Any] | None = None) -> TirData:
    """Read and check a ``.tir`` tyre property file.

    Parameters
    ----------
    path : str or Path
        The property file (``[SECTION]`` headers, ``KEY = value $ comment`` lines, ``!``/``$``
        comment lines; table rows such as those of ``[SHAPE]`` are ignored).
    overrides : dict, optional
        ``KEY -> value`` replacing (or adding) coefficients after reading, e.g. ``{"LMUY": 0.9}``.

    Returns
    -------
    TirData

    Raises
    ------
    InputError
        Missing file, missing required section ([MODEL], [DIMENSION], [VERTICAL],
        [LONGITUDINAL_COEFFICIENTS], [LATERAL_COEFFICIENTS]; a missing [SCALING_COEFFICIENTS]
        means all scaling factors are 1), unsupported FITTYP, non-SI units, a non-numeric value
        in a coefficient section, a missing required coefficient, an override key that is no
        .tir coefficient (:data:`TIR_KEYS`), or a coefficient of the wrong sign for the ISO
        convention (:data:`POSITIVE`, a positive cornering stiffness).  Coefficients outside
        their plausible ranges (:data:`PLAUSIBLE_RANGES`) are kept in ``TirData.warnings``.
    """
    path = Path(path)
    text = read_text(path, f"tyre file '{path}'", "a Magic Formula .tir property file")
    lines: dict[str, int] = {}
    tir = TirData(path=path, sections=_parse(text, path, lines), lines=lines)
    _apply_overrides(tir, overrides or {})
    _check(tir)
    tir.warnings = plausibility_warnings(tir)
    return tir


def _parse(text: str, path: Path, lines: dict[str, int] | None = None
           ) -> dict[str, dict[str, Union[float, str]]]:
    """Split the file text into sections of ``KEY -> value``; ``lines`` gets each key's line.

    A key given twice in one section, or in two coefficient sections, is an InputError (the
    last one used to win silently).
    """
    sections: dict[str, dict[str, Union[float, str]]] = {}
    current: dict[str, Union[float, str]] = sections.setdefault("", {})
    lines = {} if lines is None else lines
    home: dict[str, tuple[str, int]] = {}
    name = ""
    for number, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line[0] in "!${%#":
            continue
        match = _SECTION.match(line)
        if match:
            name = match.group(1).upper()
            current = sections.setdefault(name, {})
            continue
        match = _KEY.match(line)
        if match:
            key = match.group(1).upper()
            _duplicate(path, key, name, number, home)
            current[key] = _value(match.group(2), path, number, key)
            if name in _COEFF_SECTIONS or key not in lines:
                lines[key] = number
        elif not _is_table_row(line):
            raise InputError(f"tyre file '{path}' line {number}: cannot read {raw.strip()!r}; "
                             "expected [SECTION], KEY = value or a comment")
    return sections


_RANGE_SECTIONS = ("LONG_SLIP_RANGE", "SLIP_ANGLE_RANGE", "VERTICAL_FORCE_RANGE",
                   "INCLINATION_ANGLE_RANGE")   # numbers only, like NUMERIC_SECTIONS
_COEFF_SECTIONS = NUMERIC_SECTIONS + _RANGE_SECTIONS + ("MODEL",)


def _duplicate(path: Path, key: str, section: str, number: int,
               home: dict[str, tuple[str, int]]) -> None:
    """InputError if ``key`` was seen in ``section``, or in another section when one of the two
    holds coefficients (lookups search every section: a PDY1 in [MDI_HEADER] shadowed the
    lateral one).  [UNITS] is a namespace of its own (its MASS is not [INERTIA]'s)."""
    if section == "UNITS":
        return
    seen = home.get(key)
    if seen is not None:
        other, line = seen
        if other == section or other in _COEFF_SECTIONS or section in _COEFF_SECTIONS:
            raise InputError(f"tyre file '{path}' line {number}: {key} is given again (first on "
                             f"line {line}, [{other or 'no section'}]); keep one of them")
    home[key] = (section, number)


def _value(text: str, path: Path, number: int, key: str = "") -> Union[float, str]:
    """Value of ``KEY = value $ comment``: a quoted string, a number, or a bare word."""
    text = text.strip()
    if not re.split(r"[$!]", text, maxsplit=1)[0].strip():
        raise InputError(f"tyre file '{path}' line {number}: {key} has no value (the line is "
                         f"cut after '='); give KEY = value")
    if text[:1] in "'\"":
        end = text.find(text[0], 1)
        if end < 0:
            raise InputError(f"tyre file '{path}' line {number}: unterminated string {text!r}")
        return text[1:end]
    text = re.split(r"[$!]", text, maxsplit=1)[0].strip()
    try:
        return float(text.replace("D", "E").replace("d", "e"))
    except ValueError:
        return text


def _is_table_row(line: str) -> bool:
    """True for the numeric rows of table sections such as [SHAPE]."""
    try:
        [float(item) for item in line.replace(",", " ").split()]
    except ValueError:
        return False
    return True


def _apply_overrides(tir: TirData, overrides: dict[str, Any]) -> None:
    """Replace coefficients in the section that holds them (else in section OVERRIDES).

    Raises
    ------
    InputError
        For a key that is neither a numeric key of the .tir format (:data:`TIR_KEYS`) nor a
        numeric key of this file (a misspelt ``PYD1`` would be added and never read), with the
        close matches.
    """
    known = TIR_KEYS | {k for values in tir.sections.values() for k, v in values.items()
                        if isinstance(v, float)}
    for key, value in overrides.items():
        key = key.upper()
        value = value if isinstance(value, str) else float(value)
        if key not in known:
            raise InputError(f"tyre file '{tir.path}' ([tyres.overrides] of the vehicle file): "
                             f"{key} = {value!r} is not a coefficient of a Magic Formula .tir "
                             f"file (MF 5.2 / 6.1: PDY1, LMUY, QDZ1, ...) nor a key of this "
                             f"file; correct the name or remove it{_close(key, known)}")
        home = next((s for s in tir.sections.values() if key in s), None)
        tir.lines.pop(key, None)   # messages then name [tyres.overrides], not the file's line
        if home is None:
            home = tir.sections.setdefault("OVERRIDES", {})
        home[key] = value


def _close(key: str, known: frozenset[str] | set[str]) -> str:
    """``"; did you mean 'PDY1'?"``: the keys with the same characters first (two swapped, as
    PYD1 for PDY1, which plain similarity ranks below PVY1), else the close matches."""
    swapped = [k for k in known if sorted(k) == sorted(key)]
    return suggest(key, swapped) or suggest(key, known)


def _check(tir: TirData) -> None:
    """Raise InputError for what :func:`read_tir` cannot accept."""
    for name in REQUIRED_SECTIONS:
        if name not in tir.sections:
            raise InputError(f"tyre file '{tir.path}' has no [{name}] section; a Magic Formula "
                             f"property file needs {', '.join(f'[{s}]' for s in REQUIRED_SECTIONS)}")
    for name in NUMERIC_SECTIONS + _RANGE_SECTIONS:
        for key, value in tir.sections.get(name, {}).items():
            if not isinstance(value, float):
                raise InputError(f"tyre file '{tir.path}' [{name}] {key} = {value!r} is not a "
                                 "number; give a numeric value")
    for key in REQUIRED_KEYS:
        if tir.get(key, None) is None:
            raise InputError(f"tyre file '{tir.path}' has no required coefficient {key}; "
                             "add it to the property file")
        tir.number(key)
    fittyp = tir.number("FITTYP")
    if fittyp not in VERSIONS:
        raise InputError(f"tyre file '{tir.path}': FITTYP = {fittyp:g} is not supported; use "
                         "6, 21 or 52 (MF5.2 / PAC2002) or 61, 62 (MF6.1)")
    _check_units(tir)
    _check_coefficients(tir)
    _check_cornering_sign(tir)


def _check_coefficients(tir: TirData) -> None:
    """Every number finite; the coefficients the model uses inside their physical ranges.

    :data:`COEFFICIENT_RANGES` (closed; their sources), :data:`NONZERO_RANGES` (either sign,
    magnitude in range: divisors), Magic Formula coefficients ``P*``, ``Q*``, ``R*``, ``S*``
    within ±:data:`COEFFICIENT_MAX` and scaling factors ``L*`` in 0 .. :data:`SCALING_MAX`
    (Pacejka 2012 §4.3.2: multiplicative, 1 as fitted).  KPUMIN < KPUMAX, ALPMIN < ALPMAX.
    """
    for name, values in tir.sections.items():
        if name not in _COEFF_SECTIONS and name != "OVERRIDES":
            continue
        for key, value in values.items():
            if isinstance(value, float):
                _check_coefficient(tir, key, value)


def _check_coefficient(tir: TirData, key: str, value: float) -> None:
    where = f"{tir.where(key)} = {value!r}"
    if not math.isfinite(value):
        raise InputError(f"{where} is not a finite number; give the fitted value")
    if key in POSITIVE and value < 0.0:
        lo, hi, _ = COEFFICIENT_RANGES[key]
        raise InputError(f"{where} has the wrong sign: {CONVENTION} requires {key} > 0, "
                         f"{lo:g} .. {hi:g} ({POSITIVE[key]}, Pacejka 2012 ch. 4); check the "
                         f"file's sign convention or give {-value!r}")
    if key in COEFFICIENT_RANGES:
        lo, hi, why = COEFFICIENT_RANGES[key]
        if not lo <= value <= hi:
            raise InputError(f"{where} is outside {lo:g} .. {hi:g} ({why}); check the file")
    elif key in NONZERO_RANGES:
        lo, hi, why = NONZERO_RANGES[key]
        if not lo <= abs(value) <= hi:
            raise InputError(f"{where}: its magnitude must be {lo:g} .. {hi:g} ({why}); check "
                             f"the file")
    elif _COEFFICIENT.match(key) and abs(value) > COEFFICIENT_MAX:
        raise InputError(f"{where} is beyond ±{COEFFICIENT_MAX:g}, far outside any Magic Formula "
                         f"fit (Pacejka 2012 ch. 4 tables); check the file")
    elif key in tir.sections.get("SCALING_COEFFICIENTS", {}) and not 0.0 <= value <= SCALING_MAX:
        raise InputError(f"{where} is outside 0 .. {SCALING_MAX:g} (a scaling factor, 1: as "
                         f"fitted, Pacejka 2012 §4.3.2); check the file")
    for lo_key, hi_key in (("KPUMIN", "KPUMAX"), ("ALPMIN", "ALPMAX")):
        if key == hi_key and not tir.number(lo_key, -math.inf) < value:
            raise InputError(f"{where} is not above {lo_key} = {tir.get(lo_key)!r}; the fitted "
                             f"range must not be empty")


def _nominal_cornering_stiffness(tir: TirData) -> float:
    """The fit's K_ya [N/rad] of (4.E25) at F_z = FNOMIN, no camber, the nominal pressure
    (MF 5.2: PKY4 = 2), before LKY (a scaling >= 0, which cannot change its sign):
    ``PKY1 F'z0 sin(PKY4 atan(FNOMIN / (PKY2 F'z0)))``, F'z0 = FNOMIN LFZO."""
    fz0 = tir.number("FNOMIN") * tir.number("LFZO", 1.0)
    pky4 = 2.0 if VERSIONS[int(tir.number("FITTYP"))] == "MF5.2" else tir.number("PKY4", 2.0)
    ratio = tir.number("FNOMIN") / (tir.number("PKY2") * fz0)
    return tir.number("PKY1") * fz0 * math.sin(pky4 * math.atan(ratio))


def _check_cornering_sign(tir: TirData) -> None:
    """InputError unless the cornering stiffness at FNOMIN is negative, as :data:`CONVENTION`
    requires (see the notes at :data:`POSITIVE`); the message names PKY1 (its line, its value)
    and the sign it needs."""
    k_ya = _nominal_cornering_stiffness(tir)
    if k_ya < 0.0:
        return
    pky1, pky2 = tir.number("PKY1"), tir.number("PKY2")
    law = ("K_ya = PKY1 FNOMIN sin(PKY4 atan(F_z / (PKY2 FNOMIN))), Pacejka 2012 (4.E25): a "
           "positive slip angle gives a negative side force")
    if pky1 > 0.0 and pky2 > 0.0:
        raise InputError(f"{tir.where('PKY1')} = {pky1!r} has the wrong sign: {CONVENTION} "
                         f"requires PKY1 < 0, a negative cornering stiffness ({law}); it gives "
                         f"K_ya = {k_ya:+.4g} N/rad at FNOMIN.  A fit in SAE or adapted-ISO "
                         f"axes has it reversed: give PKY1 = {-pky1!r} (and check the other "
                         f"lateral coefficients) or use an ISO fit")
    raise InputError(f"{tir.where('PKY1')} = {pky1!r} with PKY2 = {pky2!r} gives K_ya = "
                     f"{k_ya:+.4g} N/rad at FNOMIN; {CONVENTION} requires K_ya < 0 ({law}): "
                     f"PKY1 < 0 with PKY2 > 0 and PKY4 <= 2; check their signs")


def plausibility_warnings(tir: TirData) -> list[str]:
    """One warning per coefficient outside its soft range (:data:`PLAUSIBLE_RANGES`), as the
    vehicle file's (``vehicle/ranges.py``); PDX1 / PDY1 are compared as the friction the file
    gives, times LMUX / LMUY."""
    out = []
    for key, (lo, hi, why, scale) in PLAUSIBLE_RANGES.items():
        value = tir.get(key, None)
        if not isinstance(value, float):
            continue
        factor = tir.number(scale, 1.0) if scale else 1.0
        if lo <= value * factor <= hi:
            continue
        times = f" (times {scale} = {factor!r}: {value * factor:.4g})" if factor != 1.0 else ""
        out.append(f"{tir.where(key)} = {value!r}{times} is outside the usual range {lo:g} .. "
                   f"{hi:g} ({why}); check it")
    return out


def _check_units(tir: TirData) -> None:
    """Only SI files are accepted (the coefficients are not converted)."""
    for key, value in tir.sections.get("UNITS", {}).items():
        allowed = SI_UNITS.get(key)
        if allowed and str(value).upper() not in allowed:
            raise InputError(f"tyre file '{tir.path}' [UNITS] {key} = {value!r} is not SI; "
                             f"use {allowed[0].lower()!r}")


# ----------------------------------------------------------------------------- smooth helpers
def smooth_sign(x: Num, eps: float = SMOOTH_EPS) -> Num:
    """``x / sqrt(x² + ε²)``: smooth replacement of ``sgn(x)``, exact 0 at 0."""
    return x / ca.sqrt(x * x + eps * eps)


def smooth_abs(x: Num, eps: float = SMOOTH_EPS) -> Num:
    """``sqrt(x² + ε²) − ε``: smooth replacement of ``|x|``, exact 0 at 0."""
    return ca.sqrt(x * x + eps * eps) - eps


def softplus_clamp(x: Num, low: float = FZ_MIN, width: float = FZ_SMOOTH) -> Num:
    """Smooth ``max(x, low)``: ``low + w·ln(1 + exp((x − low)/w))`` in an overflow-free form."""
    u = (x - low) / width
    return low + width * (ca.fmax(u, 0) + ca.log1p(ca.exp(-ca.fabs(u))))


def _magic(b: Num, c: Num, d: Num, e: Num, x: Num) -> Num:
    """The Magic Formula ``D sin(C atan(B x − E (B x − atan(B x))))`` (4.E9, 4.E19)."""
    bx = b * x
    return d * ca.sin(c * ca.atan(bx - e * (bx - ca.atan(bx))))


def _weight(b: Num, c: Num, e: Num, x: Num, shift: Num) -> Num:
    """Combined-slip weighting ``cos(C atan(B x − E(B x − atan B x)))`` normalised at x = shift.

    (4.E51)-(4.E53) for G_xα and (4.E59)-(4.E61) for G_yκ; ``x`` already includes the shift.
    """
    def shape(s: Num) -> Num:
        bs = b * s
        return ca.cos(c * ca.atan(bs - e * (bs - ca.atan(bs))))
    return shape(x) / shape(shift)


def _is_symbolic(*args: Any) -> bool:
    """True if any argument is a CasADi SX or MX expression."""
    return any(isinstance(a, (ca.SX, ca.MX)) for a in args)


def _evaluate(fn: Any, *args: Any) -> Any:
    """``fn(*args)`` on symbols, else on broadcast DM columns, returned as float / ndarray."""
    if _is_symbolic(*args):
        return fn(*args)
    arrays = np.broadcast_arrays(*[np.asarray(_to_array(a), dtype=float) for a in args])
    shape = arrays[0].shape
    out = fn(*[ca.DM(a.reshape(-1)) for a in arrays])
    out = np.asarray(ca.DM(out).full(), dtype=float).reshape(shape)
    return float(out) if out.ndim == 0 else out


def _to_array(value: Any) -> Any:
    """A CasADi DM becomes a numpy array, anything else is returned as it is."""
    return value.full() if isinstance(value, ca.DM) else value


# ------------------------------------------------------------------------------------ model
class MagicFormula:
    """Steady-state Magic Formula F_x, F_y and M_z of one ``.tir`` file (MF5.2 or MF6.1).

    Parameters
    ----------
    tir : TirData
        A property file read by :func:`read_tir`.

    Attributes
    ----------
    version : str
        'MF5.2' (PAC2002) or 'MF6.1'.
    nominal_load : float
        FNOMIN [N].
    unloaded_radius : float
        UNLOADED_RADIUS [m].
    vertical_stiffness : float or None
        VERTICAL_STIFFNESS [N/m], None if the file has none.
    width : float or None
        WIDTH [m], None if the file has none.
    tyre_side : str
        'left', 'right' or 'symmetric': the side the file was fitted for (TYRESIDE).

    Notes
    -----
    Coefficients absent from the file are 0, scaling factors absent are 1 (also when the whole
    [SCALING_COEFFICIENTS] section is absent), PKY4 is 2 when absent (and always 2 for MF5.2).
    A file without [ALIGNING_COEFFICIENTS] therefore gives m_z = 0 (all Q* = 0).
    """

    def __init__(self, tir: TirData) -> None:
        self.tir = tir
        self.version = VERSIONS[int(tir.number("FITTYP"))]
        self.nominal_load = tir.number("FNOMIN")
        self.unloaded_radius = tir.number("UNLOADED_RADIUS")
        self.vertical_stiffness = self._optional("VERTICAL_STIFFNESS")
        self.width = self._optional("WIDTH")
        self.tyre_side = self._read_side()
        self._fz0 = self.nominal_load * self._lam("LFZO")           # Fz0' (4.E1)
        nompres = self._optional("NOMPRES")
        pressure = self._optional("INFLATION_PRESSURE") or nompres
        self._dpi = (pressure - nompres) / nompres if nompres else 0.0  # (4.E2b)
        self._pky4 = 2.0 if self.version == "MF5.2" else self._p("PKY4", 2.0)
        self._functions: dict[str, ca.Function] = {}

    # ------------------------------------------------------------------ file access
    def _p(self, key: str, default: float = 0.0) -> float:
        """Coefficient ``key`` of the file, ``default`` (0) when absent."""
        return self.tir.number(key, default)

    def _lam(self, key: str) -> float:
        """Scaling factor ``key`` of the file, 1 when absent."""
        return self.tir.number(key, 1.0)

    def _optional(self, key: str) -> float | None:
        """Numeric value of ``key`` or None when absent."""
        return None if self.tir.get(key, None) is None else self.tir.number(key)

    def _read_side(self) -> str:
        """TYRESIDE of the file as 'left', 'right' or 'symmetric'."""
        side = str(self.tir.get("TYRESIDE", "LEFT")).strip().lower()
        if side not in ("left", "right", "symmetric"):
            raise InputError(f"tyre file '{self.tir.path}': TYRESIDE = {side.upper()!r} is not "
                             "supported; use 'LEFT', 'RIGHT' or 'SYMMETRIC'")
        return side

    # ------------------------------------------------------------------ common terms
    def _load(self, f_z: Num) -> tuple[Num, Num]:
        """Clamped load and its normalised change ``dfz = (Fz − Fz0')/Fz0'`` (4.E2a)."""
        f_z = softplus_clamp(f_z)
        return f_z, (f_z - self._fz0) / self._fz0

    def _camber(self, gamma: Num) -> tuple[Num, Num]:
        """Camber variables (γ_x, γ_y): MF5.2 γ·LGAX, γ·LGAY; MF6.1 γ* = sin γ (4.E4)."""
        if self.version == "MF5.2":
            return gamma * self._lam("LGAX"), gamma * self._lam("LGAY")
        return ca.sin(gamma), ca.sin(gamma)

    def _lambda_prime(self, lam_mu: Num) -> Num:
        """λ'_μ of the vertical shifts: MF6.1 degressive form (4.E8, A_μ = 10), MF5.2 λ_μ."""
        if self.version == "MF5.2":
            return lam_mu
        return 10.0 * lam_mu / (1.0 + 9.0 * lam_mu)

    @staticmethod
    def _guard(denominator: Num, nominal_sign: float) -> Num:
        """``denominator + ε·sign`` with the sign of the nominal (file) denominator."""
        return denominator + EPS_DIV * (1.0 if nominal_sign >= 0 else -1.0)

    def _load_fall(self, key: str, lam_ls: Num) -> Num:
        """PDX2 or PDY2 under the load-sensitivity scaling ``lam_ls``:
        ``PD2 + (lam_ls - 1) PD2_ref``, with ``PD2_ref`` the file's own value, or
        :data:`LOAD_FALL_REFERENCE` where the file holds 0 (a tyre fitted without load
        sensitivity).  So ``lam_ls = 1`` is the file exactly, a file value other than 0 is
        scaled by ``lam_ls`` (``PD2 lam_ls``), and a zero is not a value the scaling cannot
        move."""
        value = self._p(key)
        if isinstance(lam_ls, (int, float)) and lam_ls == 1.0:
            return value
        ref = value if abs(value) >= 1e-6 else LOAD_FALL_REFERENCE
        return value + (lam_ls - 1.0) * ref

    # ------------------------------------------------------------------ pure longitudinal
    def _mu_x(self, dfz: Num, g_x: Num, lam_mux: Num, lam_ls: Num = 1.0) -> Num:
        """Longitudinal friction coefficient μ_x (4.E13); ``lam_ls`` scales PDX2 (the fall-off
        of friction with load)."""
        dpi = self._dpi
        return ((self._p("PDX1") + self._load_fall("PDX2", lam_ls) * dfz)
                * (1 + self._p("PPX3") * dpi + self._p("PPX4") * dpi ** 2)
                * (1 - self._p("PDX3") * g_x ** 2) * lam_mux)

    def _k_x(self, f_z: Num, dfz: Num) -> Num:
        """Slip stiffness K_xκ = Fz (PKX1 + PKX2 dfz) exp(PKX3 dfz) (1 + PPX1 dpi + ...) (4.E15)."""
        dpi = self._dpi
        return (f_z * (self._p("PKX1") + self._p("PKX2") * dfz) * ca.exp(self._p("PKX3") * dfz)
                * (1 + self._p("PPX1") * dpi + self._p("PPX2") * dpi ** 2) * self._lam("LKX"))

    def _fx0(self, kappa: Num, f_z: Num, dfz: Num, g_x: Num, lam_mux: Num,
             lam_ls: Num = 1.0) -> Num:
        """Pure longitudinal force F_x0 (4.E9)-(4.E18)."""
        kappa_x = kappa + (self._p("PHX1") + self._p("PHX2") * dfz) * self._lam("LHX")
        c_x = self._p("PCX1") * self._lam("LCX")
        d_x = self._mu_x(dfz, g_x, lam_mux, lam_ls) * f_z
        e_x = ((self._p("PEX1") + self._p("PEX2") * dfz + self._p("PEX3") * dfz ** 2)
               * (1 - self._p("PEX4") * smooth_sign(kappa_x)) * self._lam("LEX"))
        b_x = self._k_x(f_z, dfz) / self._guard(c_x * d_x, c_x * self._p("PDX1"))
        s_vx = (f_z * (self._p("PVX1") + self._p("PVX2") * dfz) * self._lam("LVX")
                * self._lambda_prime(lam_mux))
        return _magic(b_x, c_x, d_x, e_x, kappa_x) + s_vx

    # ------------------------------------------------------------------ pure lateral
    def _mu_y(self, dfz: Num, g_y: Num, lam_muy: Num, lam_ls: Num = 1.0) -> Num:
        """Lateral friction coefficient μ_y (4.E23); ``lam_ls`` scales PDY2."""
        dpi = self._dpi
        return ((self._p("PDY1") + self._load_fall("PDY2", lam_ls) * dfz)
                * (1 + self._p("PPY3") * dpi + self._p("PPY4") * dpi ** 2)
                * (1 - self._p("PDY3") * g_y ** 2) * lam_muy)

    def _k_ya(self, f_z: Num, g_y: Num) -> Num:
        """Cornering stiffness K_yα (4.E25); MF5.2: PKY4 = 2, PKY5 = PPY* = 0. Negative (ISO)."""
        dpi, fz0 = self._dpi, self._fz0
        load = f_z / ((self._p("PKY2") + self._p("PKY5") * g_y ** 2)
                      * (1 + self._p("PPY2") * dpi) * fz0)
        return (self._p("PKY1") * fz0 * (1 + self._p("PPY1") * dpi)
                * (1 - self._p("PKY3") * smooth_abs(g_y))
                * ca.sin(self._pky4 * ca.atan(load)) * self._lam("LKY"))

    def _shifts_y(self, f_z: Num, dfz: Num, g_y: Num, k_ya: Num, lam_muy: Num) -> tuple[Num, Num]:
        """Horizontal and vertical shifts (S_Hy, S_Vy) of F_y0 (4.E27)-(4.E30).

        MF5.2: S_Hy = (PHY1 + PHY2 dfz) λ_Hy + PHY3 γ_y,
        S_Vy = Fz {(PVY1 + PVY2 dfz) λ_Vy + (PVY3 + PVY4 dfz) γ_y} λ_μy.
        MF6.1: S_Hy = (PHY1 + PHY2 dfz) λ_Hy + (K_yγ0 γ* − S_Vyγ)/K_yα, S_Vy = S_Vy0 + S_Vyγ.
        """
        lam_p = self._lambda_prime(lam_muy)
        lam_kyc = 1.0 if self.version == "MF5.2" else self._lam("LKYC")
        s_vy0 = f_z * (self._p("PVY1") + self._p("PVY2") * dfz) * self._lam("LVY") * lam_p
        s_vyg = f_z * (self._p("PVY3") + self._p("PVY4") * dfz) * g_y * lam_kyc * lam_p
        s_hy = (self._p("PHY1") + self._p("PHY2") * dfz) * self._lam("LHY")
        if self.version == "MF5.2":
            return s_hy + self._p("PHY3") * g_y, s_vy0 + s_vyg
        k_yg0 = (f_z * (self._p("PKY6") + self._p("PKY7") * dfz)
                 * (1 + self._p("PPY5") * self._dpi) * lam_kyc)
        s_hy = s_hy + (k_yg0 * g_y - s_vyg) / self._guard(k_ya, self._p("PKY1"))
        return s_hy, s_vy0 + s_vyg

    def _fy0(self, alpha: Num, f_z: Num, dfz: Num, g_y: Num, lam_muy: Num,
             lam_ls: Num = 1.0) -> tuple[Num, Num]:
        """Pure lateral force F_y0 (4.E19)-(4.E30) and the friction coefficient μ_y."""
        k_ya = self._k_ya(f_z, g_y)
        s_hy, s_vy = self._shifts_y(f_z, dfz, g_y, k_ya, lam_muy)
        alpha_y = alpha + s_hy
        c_y = self._p("PCY1") * self._lam("LCY")
        mu_y = self._mu_y(dfz, g_y, lam_muy, lam_ls)
        d_y = mu_y * f_z
        e_y = ((self._p("PEY1") + self._p("PEY2") * dfz)
               * (1 + self._p("PEY5") * g_y ** 2
                  - (self._p("PEY3") + self._p("PEY4") * g_y) * smooth_sign(alpha_y))
               * self._lam("LEY"))
        b_y = k_ya / self._guard(c_y * d_y, c_y * self._p("PDY1"))
        return _magic(b_y, c_y, d_y, e_y, alpha_y) + s_vy, mu_y

    # ------------------------------------------------------------------ combined slip
    def _g_xa(self, kappa: Num, alpha: Num, g_x: Num, dfz: Num) -> Num:
        """Weighting G_xα of F_x under side slip (4.E51)-(4.E57)."""
        b = ((self._p("RBX1") + self._p("RBX3") * g_x ** 2)
             * ca.cos(ca.atan(self._p("RBX2") * kappa)) * self._lam("LXAL"))
        e = self._p("REX1") + self._p("REX2") * dfz
        shift = self._p("RHX1")
        return _weight(b, self._p("RCX1"), e, alpha + shift, shift)

    def _g_yk(self, kappa: Num, alpha: Num, g_y: Num, dfz: Num) -> Num:
        """Weighting G_yκ of F_y under longitudinal slip (4.E59)-(4.E65)."""
        b = ((self._p("RBY1") + self._p("RBY4") * g_y ** 2)
             * ca.cos(ca.atan(self._p("RBY2") * (alpha - self._p("RBY3")))) * self._lam("LYKA"))
        e = self._p("REY1") + self._p("REY2") * dfz
        shift = self._p("RHY1") + self._p("RHY2") * dfz
        return _weight(b, self._p("RCY1"), e, kappa + shift, shift)

    def _s_vyk(self, kappa: Num, alpha: Num, f_z: Num, dfz: Num, g_y: Num, mu_y: Num) -> Num:
        """κ-induced side force S_Vyκ (4.E66)-(4.E67)."""
        d_vyk = (mu_y * f_z * (self._p("RVY1") + self._p("RVY2") * dfz + self._p("RVY3") * g_y)
                 * ca.cos(ca.atan(self._p("RVY4") * alpha)))
        return (d_vyk * ca.sin(self._p("RVY5") * ca.atan(self._p("RVY6") * kappa))
                * self._lam("LVYKA"))

    def _file_forces(self, kappa: Num, alpha: Num, gamma: Num, f_z: Num,
                     lam_mx: Num, lam_my: Num, moment: bool = False,
                     lam_ls: Num = 1.0) -> tuple[Num, ...]:
        """Combined-slip (F_x, F_y[, M_z]) with the file's own side convention (4.E50, 4.E58).

        ``lam_ls`` scales PDX2 and PDY2, the fall-off of the peak friction with load (4.E13,
        4.E23): 1 is the file's tyre exactly (``PDX2 * 1.0`` is PDX2), 0 a tyre whose friction
        does not depend on load.
        """
        f_z, dfz = self._load(f_z)
        g_x, g_y = self._camber(gamma)
        lam_mux, lam_muy = self._lam("LMUX") * lam_mx, self._lam("LMUY") * lam_my
        f_x0 = self._fx0(kappa, f_z, dfz, g_x, lam_mux, lam_ls)
        f_y0, mu_y = self._fy0(alpha, f_z, dfz, g_y, lam_muy, lam_ls)
        f_x = self._g_xa(kappa, alpha, g_x, dfz) * f_x0
        f_y = (self._g_yk(kappa, alpha, g_y, dfz) * f_y0
               + self._s_vyk(kappa, alpha, f_z, dfz, g_y, mu_y))
        if not moment:
            return f_x, f_y
        return f_x, f_y, self._m_z(kappa, alpha, gamma, f_z, dfz, lam_muy, f_x, f_y, lam_ls)

    # ------------------------------------------------------------------ aligning moment
    def _gamma_z(self, gamma: Num) -> Num:
        """Camber variable of M_z: MF5.2 γ_z = γ·LGAZ; MF6.1 γ* = sin γ (4.E4)."""
        if self.version == "MF5.2":
            return gamma * self._lam("LGAZ")
        return ca.sin(gamma)

    def _trail_factors(self, f_z: Num, dfz: Num, g_z: Num, alpha_t: Num,
                       lam_muy: Num) -> tuple[Num, Num, Num, Num]:
        """(B_t, C_t, D_t, E_t) of the pneumatic trail (4.E40)-(4.E44), ζ_i = 1, V_cx > 0.

        MF6.1 (book): B_t = (QBZ1 + QBZ2 dfz + QBZ3 dfz²)(1 + QBZ5|γ*| + QBZ6 γ*²) λ_Kyα/λ_μy,
        D_t = Fz (R0/Fz0')(QDZ1 + QDZ2 dfz)(1 − PPZ1 dpi) λ_t (1 + QDZ3|γ*| + QDZ4 γ*²).
        MF5.2 (PAC2002): B_t = (...)(1 + QBZ4 γ_z + QBZ5|γ_z|) λ_Kyα/λ_μy,
        D_t = Fz (R0/Fz0')(QDZ1 + QDZ2 dfz)(1 + QDZ3 γ_z + QDZ4 γ_z²) λ_t.
        E_t = (QEZ1 + QEZ2 dfz + QEZ3 dfz²)(1 + (QEZ4 + QEZ5 γ)(2/π) atan(B_t C_t α_t)) (not
        clamped to ≤ 1: the file must respect that), C_t = QCZ1.
        """
        p = self._p
        g_abs = smooth_abs(g_z)
        b_t = p("QBZ1") + p("QBZ2") * dfz + p("QBZ3") * dfz ** 2
        d_t = (f_z * (self.unloaded_radius / self._fz0) * (p("QDZ1") + p("QDZ2") * dfz)
               * self._lam("LTR"))
        if self.version == "MF5.2":
            b_t = b_t * (1 + p("QBZ4") * g_z + p("QBZ5") * g_abs)
            d_t = d_t * (1 + p("QDZ3") * g_z + p("QDZ4") * g_z ** 2)
        else:
            b_t = b_t * (1 + p("QBZ5") * g_abs + p("QBZ6") * g_z ** 2)
            d_t = d_t * (1 - p("PPZ1") * self._dpi) * (1 + p("QDZ3") * g_abs + p("QDZ4") * g_z ** 2)
        b_t = b_t * self._lam("LKY") / lam_muy
        c_t = p("QCZ1")
        e_t = ((p("QEZ1") + p("QEZ2") * dfz + p("QEZ3") * dfz ** 2)
               * (1 + (p("QEZ4") + p("QEZ5") * g_z) * (2 / np.pi) * ca.atan(b_t * c_t * alpha_t)))
        return b_t, c_t, d_t, e_t

    def _residual_peak(self, f_z: Num, dfz: Num, g_z: Num, alpha: Num, lam_muy: Num) -> Num:
        """D_r of the residual moment (4.E47), including cos α; ζ_i = 1, V_cx > 0.

        MF6.1: Fz R0 [(QDZ6 + QDZ7 dfz) λ_r + {(QDZ8 + QDZ9 dfz)(1 + PPZ2 dpi)
        + (QDZ10 + QDZ11 dfz)|γ*|} γ* λ_Kzγ] λ_μy cos α;
        MF5.2: Fz R0 [(QDZ6 + QDZ7 dfz) λ_r + (QDZ8 + QDZ9 dfz) γ_z] λ_μy cos α.
        """
        p = self._p
        camber = p("QDZ8") + p("QDZ9") * dfz
        if self.version != "MF5.2":
            camber = ((camber * (1 + p("PPZ2") * self._dpi)
                       + (p("QDZ10") + p("QDZ11") * dfz) * smooth_abs(g_z)) * self._lam("LKZC"))
        return (f_z * self.unloaded_radius
                * ((p("QDZ6") + p("QDZ7") * dfz) * self._lam("LRES") + camber * g_z)
                * lam_muy * ca.cos(alpha))

    @staticmethod
    def _equivalent_slip(alpha: Num, k_ratio_kappa: Num) -> Num:
        """|α_eq| = sqrt(α² + (K_xκ/K'_yα)² κ²) of (4.E77)-(4.E78), smoothed.

        ``sqrt(α² + (K_xκ κ/K'_yα)² + ε²) − ε`` with ε = :data:`EPS_EQ`.  The book's factor
        sgn(α) is dropped: t(·) and M_zr(·) are even functions of the equivalent slip (E_t is
        evaluated with α_t itself), so only the magnitude matters, and dropping it avoids the
        jump at α = 0.  The error is below ε (1e-6 rad) and the expression is smooth with bounded
        first and second derivatives of t(α_eq) and M_zr(α_eq).
        """
        return ca.sqrt(alpha * alpha + k_ratio_kappa * k_ratio_kappa + EPS_EQ * EPS_EQ) - EPS_EQ

    def _m_z(self, kappa: Num, alpha: Num, gamma: Num, f_z: Num, dfz: Num, lam_muy: Num,
             f_x: Num, f_y: Num, lam_ls: Num = 1.0) -> Num:
        """Combined-slip aligning moment, file's side convention (4.E71)-(4.E78).

        ``f_z`` is the clamped load, ``f_x``, ``f_y`` the combined forces of the same point.
        """
        p = self._p
        g_z = self._gamma_z(gamma)
        g_y = self._camber(gamma)[1]
        # lateral quantities with camber: K_yα, S_Hy, S_Vy, B_y C_y (4.E20-4.E30)
        k_ya = self._k_ya(f_z, g_y)
        k_yp = self._guard(k_ya, p("PKY1"))                                 # K'_yα (4.E39)
        s_hy, s_vy = self._shifts_y(f_z, dfz, g_y, k_ya, lam_muy)
        c_y = p("PCY1") * self._lam("LCY")
        d_y = self._mu_y(dfz, g_y, lam_muy, lam_ls) * f_z
        b_y = k_ya / self._guard(c_y * d_y, c_y * p("PDY1"))
        # F'_y: the lateral force at γ = 0 (camber shifts removed) and without S_Vyκ (4.E74)
        f_y0_flat = self._fy0(alpha, f_z, dfz, 0.0, lam_muy, lam_ls)[0]
        f_y_prime = self._g_yk(kappa, alpha, 0.0, dfz) * f_y0_flat
        # slip angles of trail and residual moment (4.E34)-(4.E38), α* = α
        alpha_t = alpha + p("QHZ1") + p("QHZ2") * dfz + (p("QHZ3") + p("QHZ4") * dfz) * g_z
        alpha_r = alpha + s_hy + s_vy / k_yp
        k_ratio_kappa = self._k_x(f_z, dfz) / k_yp * kappa
        alpha_t_eq = self._equivalent_slip(alpha_t, k_ratio_kappa)           # (4.E77)
        alpha_r_eq = self._equivalent_slip(alpha_r, k_ratio_kappa)           # (4.E78)
        # pneumatic trail (4.E73) and residual moment (4.E75), B_r (4.E45), C_r = 1 (4.E46)
        b_t, c_t, d_t, e_t = self._trail_factors(f_z, dfz, g_z, alpha_t, lam_muy)
        bx = b_t * alpha_t_eq
        trail = d_t * ca.cos(c_t * ca.atan(bx - e_t * (bx - ca.atan(bx)))) * ca.cos(alpha)
        b_r = p("QBZ9") * self._lam("LKY") / lam_muy + p("QBZ10") * b_y * c_y
        m_zr = (self._residual_peak(f_z, dfz, g_z, alpha, lam_muy)
                * ca.cos(ca.atan(b_r * alpha_r_eq)))
        # arm of F_x (4.E76)
        arm = (self.unloaded_radius * self._lam("LS")
               * (p("SSZ1") + p("SSZ2") * f_y / self._fz0 + (p("SSZ3") + p("SSZ4") * dfz) * g_z))
        return -trail * f_y_prime + m_zr + arm * f_x                         # (4.E71)

    # ------------------------------------------------------------------ public API
    def mirrored(self, side: str = "left") -> bool:
        """True if a tyre mounted on ``side`` is the mirror image of the file's tyre."""
        side = str(side).lower()
        if side not in ("left", "right"):
            raise InputError(f"tyre side {side!r} is not supported; use 'left' or 'right'")
        return self.tyre_side != "symmetric" and side != self.tyre_side

    def _numeric(self, side: str, args: tuple) -> list[Any]:
        """Outputs (f_x, f_y, m_z) of :meth:`function` for numeric, broadcast inputs."""
        fn = self.function(side)
        arrays = np.broadcast_arrays(*[np.asarray(_to_array(a), dtype=float) for a in args])
        shape = arrays[0].shape
        out = fn(*[ca.DM(a.reshape(1, -1)) for a in arrays])
        out = [np.asarray(o.full(), dtype=float).reshape(shape) for o in out]
        return [float(o) for o in out] if len(shape) == 0 else out

    def forces(self, kappa: Num, alpha: Num, gamma: Num, f_z: Num, lambda_mu_x: Num = 1.0,
               lambda_mu_y: Num = 1.0, side: str = "left") -> tuple[Num, Num]:
        """Combined-slip tyre forces (f_x, f_y) [N] in ISO 8855 wheel axes.

        Parameters
        ----------
        kappa : float, array or CasADi SX/MX
            Slip ratio ``(ω R_e − v_x)/|v_x|`` [-], positive when driving.
        alpha : float, array or CasADi SX/MX
            Slip angle ``atan(v_y / v_x)`` [rad]; positive α gives f_y < 0.
        gamma : float, array or CasADi SX/MX
            Inclination angle [rad], positive with the wheel top leaning to −y (right).
        f_z : float, array or CasADi SX/MX
            Wheel load [N]; smoothly clamped to >= :data:`FZ_MIN`.
        lambda_mu_x, lambda_mu_y : float or CasADi SX/MX
            Friction scaling multiplied on top of the file's LMUX / LMUY.
        side : {'left', 'right'}
            Mounting side; for the side opposite TYRESIDE the file's tyre is mirrored:
            ``f_y = −f_y_file(κ, −α, −γ)``, ``f_x = f_x_file(κ, −α, −γ)``.

        Returns
        -------
        (f_x, f_y)
            CasADi expressions for symbolic input, else floats (scalars) or numpy arrays
            (broadcast shape of the inputs).
        """
        args = (kappa, alpha, gamma, f_z, lambda_mu_x, lambda_mu_y)
        if _is_symbolic(*args):
            return self._side_forces(*args, mirrored=self.mirrored(side))
        f_x, f_y, _ = self._numeric(side, args)
        return f_x, f_y

    def aligning_moment(self, kappa: Num, alpha: Num, gamma: Num, f_z: Num,
                        lambda_mu_x: Num = 1.0, lambda_mu_y: Num = 1.0,
                        side: str = "left") -> Num:
        """Combined-slip self-aligning moment m_z [N m] about the wheel z axis (ISO 8855).

        Same arguments as :meth:`forces`.  The moment is taken at the contact centre about the
        upward z axis, positive counter-clockwise seen from above.

        Equations (Pacejka 2012, 4.E31-4.E47 pure slip, 4.E71-4.E78 combined slip), ζ_i = 1,
        V_cx > 0, α* = tan α ≈ α (as for the forces)::

            m_z    = −t · F'_y + M_zr + s · F_x                                  (4.E71, 4.E72)
            t      = D_t cos[C_t atan{B_t α_t,eq − E_t (B_t α_t,eq − atan(B_t α_t,eq))}] cos α
            M_zr   = D_r cos[atan(B_r α_r,eq)]                    (C_r = 1; D_r holds cos α)
            α_t    = α + QHZ1 + QHZ2 dfz + (QHZ3 + QHZ4 dfz) γ_z                (4.E34-35)
            α_r    = α + S_Hy + S_Vy / K'_yα                                   (4.E36-38)
            α_·,eq = sqrt(α_·² + (K_xκ / K'_yα)² κ²)                          (4.E77-78)
            B_r    = QBZ9 λ_Kyα/λ_μy + QBZ10 B_y C_y                               (4.E45)
            s      = R0 (SSZ1 + SSZ2 F_y/F'z0 + (SSZ3 + SSZ4 dfz) γ_z) λ_s          (4.E76)

        with B_t, C_t, D_t, E_t of :meth:`_trail_factors` and D_r of :meth:`_residual_peak`
        (MF5.2: γ_z = γ·LGAZ; MF6.1: γ_z = γ* = sin γ, pressure terms PPZ1/PPZ2 with dpi).

        Choices and simplifications:

        * F'_y (4.E74) is the combined lateral force with the camber and κ-induced parts
          removed: ``G_yκ(γ = 0) · F_y0(γ = 0)`` (no S_Vyκ), as the TNO solver / mfeval do; F_y
          in the arm s is the full combined force.
        * sgn(α) in α_t,eq, α_r,eq is dropped and the root smoothed (see
          :meth:`_equivalent_slip`): t and M_zr are even in the equivalent slip, so this only
          removes a jump at α = 0; exact (to < 1e-6 rad) otherwise.
        * |γ| is :func:`smooth_abs`; E_t is not clamped; no turn slip, no speed effects.
        * MF6.1 follows the book (QBZ5|γ*| + QBZ6 γ*², QDZ3|γ*|); note that the TNO solver
          uses the linear forms QBZ4 γ*, QDZ3 γ* of Besselink et al. (2010) instead.

        Sign: with t > 0 the side force acts behind the contact centre, so m_z = −t F_y; for
        α > 0, f_y < 0 and m_z > 0 (counter-clockwise from above: the wheel turns towards its
        velocity, the *aligning* sense).  Beyond the angle where the trail's cosine changes sign
        t < 0 and m_z reverses.  Small slip: m_z ≈ −D_t(α→0) f_y.

        Mounting side: for the side opposite TYRESIDE, ``m_z(κ, α, γ) = −m_z_file(κ, −α, −γ)``.

        Returns
        -------
        m_z
            CasADi expression for symbolic input, else float or numpy array.
        """
        args = (kappa, alpha, gamma, f_z, lambda_mu_x, lambda_mu_y)
        if _is_symbolic(*args):
            return self._side_forces(*args, mirrored=self.mirrored(side), moment=True)[2]
        return self._numeric(side, args)[2]

    def _side_forces(self, kappa: Num, alpha: Num, gamma: Num, f_z: Num, lam_mx: Num,
                     lam_my: Num, mirrored: bool, moment: bool = False,
                     lam_ls: Num = 1.0) -> tuple[Num, ...]:
        """(f_x, f_y[, m_z]) of the tyre mounted as the file (``mirrored=False``) or mirrored."""
        if not mirrored:
            return self._file_forces(kappa, alpha, gamma, f_z, lam_mx, lam_my, moment, lam_ls)
        out = self._file_forces(kappa, -alpha, -gamma, f_z, lam_mx, lam_my, moment, lam_ls)
        return (out[0],) + tuple(-o for o in out[1:])

    def function(self, side: str = "left", load_sensitivity: bool = False) -> ca.Function:
        """``ca.Function('tyre', [kappa, alpha, gamma, f_z, lambda_mu_x, lambda_mu_y],
        [f_x, f_y, m_z])``.

        Built once per side with SX scalars; inputs and outputs carry those names.  Callers
        that only need the forces unpack three outputs (``f_x, f_y, _ = fn(...)``) or use
        ``fn(...)[:2]``.  With ``load_sensitivity`` the function has a seventh input,
        ``lambda_load_sensitivity``, the scaling of PDX2 and PDY2 (:meth:`_file_forces`); at 1
        it gives the six-input function's values exactly.
        """
        mirrored = self.mirrored(side)
        key = ("mirrored" if mirrored else "file") + ("_ls" if load_sensitivity else "")
        if key not in self._functions:
            names = ["kappa", "alpha", "gamma", "f_z", "lambda_mu_x", "lambda_mu_y"]
            names += ["lambda_load_sensitivity"] if load_sensitivity else []
            syms = [ca.SX.sym(name) for name in names]
            outs = self._side_forces(*syms[:6], mirrored=mirrored, moment=True,
                                     lam_ls=syms[6] if load_sensitivity else 1.0)
            self._functions[key] = ca.Function("tyre", syms, list(outs), names,
                                               ["f_x", "f_y", "m_z"])
        return self._functions[key]

    def cornering_stiffness(self, f_z: Num, gamma: Num = 0.0) -> Num:
        """Cornering stiffness ``C_Fα = −∂f_y/∂α`` [N/rad] at zero slip (positive for ISO files).

        Closed form ``−K_yα`` (4.E25): MF5.2 ``PKY1 Fz0' sin(2 atan(Fz/(PKY2 Fz0'))) (1 − PKY3|γ|)
        λ_Kyα``; MF6.1 ``PKY1 Fz0' (1 + PPY1 dpi)(1 − PKY3|γ*|) sin(PKY4 atan(Fz/((PKY2 + PKY5
        γ*²)(1 + PPY2 dpi) Fz0'))) λ_Kyα``.  The slope is taken where α_y = α + S_Hy = 0.
        """
        return _evaluate(lambda fz, g: -self._k_ya(self._load(fz)[0], self._camber(g)[1]),
                         f_z, gamma)

    def slip_stiffness(self, f_z: Num) -> Num:
        """Longitudinal slip stiffness K_xκ = ∂f_x/∂κ [N per unit slip] (4.E15)."""
        return _evaluate(lambda fz: self._k_x(*self._load(fz)), f_z)

    def peak_friction(self, f_z: Num, direction: str = "y", gamma: Num = 0.0,
                      lambda_load_sensitivity: float = 1.0) -> Num:
        """Peak friction coefficient μ = D/F_z of the pure-slip curve (4.E13, 4.E23).

        The peak of ``F − S_V`` is D when E < 1; the file's LMUX / LMUY are included, PDX2 /
        PDY2 scaled by ``lambda_load_sensitivity``.
        """
        if direction not in ("x", "y"):
            raise InputError(f"friction direction {direction!r} is not supported; use 'x' or 'y'")

        def mu(fz: Num, g: Num) -> Num:
            dfz = self._load(fz)[1]
            g_x, g_y = self._camber(g)
            if direction == "x":
                return self._mu_x(dfz, g_x, self._lam("LMUX"), lambda_load_sensitivity)
            return self._mu_y(dfz, g_y, self._lam("LMUY"), lambda_load_sensitivity)
        return _evaluate(mu, f_z, gamma)
