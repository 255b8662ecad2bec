"""Suspension link loads and compliance: upright equilibrium, link stiffness, steering (thesis §5).

Seed thesis §5.2 (link loads from the contact-patch forces and moments) and §5.3 (deformation
analysis: Hooke's law for metal links, eq. 37; CFRP tubes with bonded aluminium inserts by
Volkersen's shear-lag theory, eqs. 38-45 and Table 1; steering rack force and pinion torque,
eq. 35; steering-shaft torsion).  Everything is SI and ISO 8855 (x forward, y left, z up).

The upright is held by six two-force links (``LINKS``): lower front, lower rear, upper front,
upper rear, tie rod (toe link at the rear) and push/pull rod.  The functions take plain numpy
arrays of link end points, ``outer`` on the upright and ``inner`` on the chassis (rack, rocker),
so any hardpoint description can feed them.

Equilibrium (§5.2).  ``u_i = (inner_i - outer_i) / |inner_i - outer_i|`` points from the upright
to the chassis, so a link in tension (``t_i > 0``) pulls the upright with ``t_i u_i``.  For a force
``F`` and moment ``M`` applied to the upright at ``point`` (the contact patch)::

    sum_i t_i u_i + F = 0,    sum_i (r_i - point) x t_i u_i + M = 0,

i.e. ``A t + [F; M] = 0`` with column ``i`` of ``A`` equal to ``[u_i; (r_i - point) x u_i]``, so
``t = -A^-1 [F; M]`` (:func:`link_loads`; ``A^-1`` is numeric, the loads are linear in the force
and work on CasADi symbols).

Compliance.  A small rigid-body motion of the upright, translation ``d`` of ``point`` and rotation
``theta``, moves the outer end ``r_i`` by ``d + theta x (r_i - point)`` and lengthens link ``i`` by
``e_i = -u_i . (d + theta x rho_i) = -[u_i; rho_i x u_i] . [d; theta]``, i.e. ``e = -A^T q``
(the same matrix as the equilibrium, as the principle of virtual work requires).  The links are
springs, ``e_i = t_i / k_i``, hence ``-A^T q = K^-1 t = -K^-1 A^-1 w`` and::

    q = C w,    C = A^-T K^-1 A^-1   (= B^-1 K^-1 B^-T with B = A^T the link-direction matrix),

symmetric and positive definite; ``w^T q = t^T K^-1 t`` (work of the load = strain energy x 2).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca
import numpy as np

from ocp.errors import InputError

LINKS = ("lower_front", "lower_rear", "upper_front", "upper_rear", "tie_rod", "push_rod")
RCOND_MIN = 1e-8    # smallest reciprocal condition number of the scaled equilibrium matrix


# --------------------------------------------------------------------------- equilibrium (§5.2)

def _points(name: str, value: Any, shape: tuple[int, ...], corner: str) -> np.ndarray:
    """``value`` as a float array of ``shape``, else InputError naming the corner."""
    arr = np.asarray(value, dtype=float)
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise InputError(f"suspension corner '{corner}': {name} must be a finite array of shape "
                         f"{shape} (metres), got shape {arr.shape}")
    return arr


def upright_equilibrium(link_points_outer: np.ndarray, link_points_inner: np.ndarray,
                        point: np.ndarray, corner: str = "corner") -> np.ndarray:
    """Equilibrium matrix ``A`` of the upright held by six two-force links.

    Parameters
    ----------
    link_points_outer : (6, 3) array
        Link ends on the upright [m], in the order of ``LINKS``.
    link_points_inner : (6, 3) array
        Link ends on the chassis, rack or rocker [m].
    point : (3,) array
        Where the load acts (the contact patch) [m]; moments are taken about it.
    corner : str
        Name of the corner (``'fl'``...) for the error message.

    Returns
    -------
    (6, 6) array
        ``A`` with ``A t + [F; M] = 0`` for link loads ``t`` [N] (tension positive).

    Raises
    ------
    InputError
        If a link has zero length or the links cannot hold the upright (``A`` singular).
    """
    outer = _points("link_points_outer", link_points_outer, (6, 3), corner)
    inner = _points("link_points_inner", link_points_inner, (6, 3), corner)
    p = _points("point", point, (3,), corner)
    d = inner - outer
    length = np.linalg.norm(d, axis=1)
    short = [LINKS[i] for i in np.flatnonzero(length < 1e-6)]
    if short:
        raise InputError(f"suspension corner '{corner}': link(s) {', '.join(short)} have zero "
                         f"length (inner and outer point coincide)")
    u = d / length[:, None]
    rho = outer - p
    a = np.vstack([u.T, np.cross(rho, u).T])
    _check_conditioning(a, rho, corner)
    return a


def _check_conditioning(a: np.ndarray, rho: np.ndarray, corner: str) -> None:
    """Raise InputError if ``A`` (moment rows scaled by a lever length) is near singular."""
    lever = max(float(np.max(np.linalg.norm(rho, axis=1))), 1e-3)
    s = np.linalg.svd(np.vstack([a[:3], a[3:] / lever]), compute_uv=False)
    rcond = s[-1] / s[0]
    if not rcond > RCOND_MIN:
        raise InputError(
            f"suspension corner '{corner}': the six links cannot hold the upright (equilibrium "
            f"matrix singular, reciprocal condition number {rcond:.1e} <= {RCOND_MIN:.0e}); the "
            f"link lines must not all meet one line or be parallel to one plane, check the "
            f"hardpoints")


def _is_casadi(x: Any) -> bool:
    if isinstance(x, (ca.SX, ca.MX)):
        return True
    return isinstance(x, (list, tuple)) and any(isinstance(v, (ca.SX, ca.MX)) for v in x)


def _column(x: Any) -> Any:
    return ca.vec(ca.vertcat(*x)) if isinstance(x, (list, tuple)) else ca.vec(x)


def link_loads(a: np.ndarray, force: Any, moment: Any) -> Any:
    """Axial link loads ``t = -A^-1 [F; M]`` [N], tension positive, in the order of ``LINKS``.

    Parameters
    ----------
    a : (6, 6) array
        From :func:`upright_equilibrium`.
    force, moment : (3,) array, list of scalars, or CasADi SX/MX 3-vector
        Force [N] and moment [N m] applied to the upright at the equilibrium's ``point``.

    Returns
    -------
    (6,) numpy array, or a 6x1 CasADi expression (a constant matrix times ``[F; M]``).
    """
    g = -np.linalg.inv(np.asarray(a, dtype=float))
    if _is_casadi(force) or _is_casadi(moment):
        return ca.mtimes(ca.DM(g), ca.vertcat(_column(force), _column(moment)))
    w = np.concatenate([np.asarray(force, float).reshape(3), np.asarray(moment, float).reshape(3)])
    return g @ w


# ------------------------------------------------------------------------ compliance (§5.3)

def compliance_matrix(a: np.ndarray, k: Sequence[float]) -> np.ndarray:
    """Upright displacement per unit load at ``point``: ``[d; theta] = C [F; M]``.

    ``C = A^-T K^-1 A^-1`` (module docstring: link elongation ``e = -A^T q`` and ``e = t / k``).

    Parameters
    ----------
    a : (6, 6) array
        From :func:`upright_equilibrium`.
    k : (6,) sequence of float
        Axial stiffness of each link [N/m] (:func:`metal_link_stiffness`,
        :func:`cfrp_link_stiffness`), in the order of ``LINKS``.  The push rod's is the rod
        alone (spring locked: elastokinematics); put the spring and rocker in series with it
        (``1/k = 1/k_rod + MR^2/k_spring``) to include the suspension travel.

    Returns
    -------
    (6, 6) array
        Symmetric positive definite; blocks [m/N, m/(N m); rad/N, rad/(N m)].
    """
    k = np.asarray(k, dtype=float).reshape(6)
    if not np.all(k > 0):
        raise InputError(f"link stiffnesses must be > 0 N/m, got {k.tolist()}")
    g = np.linalg.inv(np.asarray(a, dtype=float))
    return g.T @ np.diag(1.0 / k) @ g


def toe_camber_map(side: str) -> np.ndarray:
    """Rows mapping ``[d; theta]`` to (toe, inclination, camber) changes [rad].

    * toe, positive toe-in (as ``vehicle.steering``): toe-in turns the left wheel to the right,
      a rotation about -z, so ``dtoe = -theta_z`` on the left and ``+theta_z`` on the right;
    * inclination ``gamma`` (ISO 8855, positive when the wheel top leans to -y): a rotation about
      +x moves the top to -y, so ``dgamma = theta_x`` on both sides;
    * camber (negative: top towards the car, as ``vehicle.suspension``): ``dcamber = -theta_x``
      on the left and ``+theta_x`` on the right.

    Parameters
    ----------
    side : {'left', 'right'}

    Returns
    -------
    (3, 6) array
    """
    if side not in ("left", "right"):
        raise InputError(f"side must be 'left' or 'right', got {side!r}")
    s = 1.0 if side == "left" else -1.0
    m = np.zeros((3, 6))
    m[0, 5] = -s
    m[1, 3] = 1.0
    m[2, 3] = -s
    return m


# --------------------------------------------------------------- link stiffness (§5.3, eq. 37)

def tube_area(outer_diameter: float, inner_diameter: float) -> float:
    """Cross-section of a round tube [m^2] (``inner_diameter = 0`` for a solid bar)."""
    if not 0.0 <= inner_diameter < outer_diameter:
        raise InputError(f"tube diameters must satisfy 0 <= inner < outer, got inner "
                         f"{inner_diameter} m, outer {outer_diameter} m")
    return math.pi * (outer_diameter**2 - inner_diameter**2) / 4.0


def metal_link_stiffness(length: float, area: float, youngs_modulus: float) -> float:
    """Axial stiffness of a metal link, Hooke's law (thesis eq. 37 ``dl = F l0 / (E A)``) [N/m].

    Parameters
    ----------
    length : float
        Length between the joint centres [m].
    area : float
        Cross-section [m^2] (:func:`tube_area`).
    youngs_modulus : float
        [Pa], e.g. 210e9 for steel, 71e9 for 7075 aluminium.
    """
    if not (length > 0 and area > 0 and youngs_modulus > 0):
        raise InputError(f"link length, area and Young's modulus must be > 0, got {length} m, "
                         f"{area} m^2, {youngs_modulus} Pa")
    return youngs_modulus * area / length


# ------------------------------------------------------- Volkersen bonded joint (eqs. 38-42)

@dataclass(frozen=True)
class LapJoint:
    """A bonded overlap treated as Volkersen's single-lap joint (thesis eqs. 38-40).

    Adherend 1 is the CFRP tube, adherend 2 the aluminium insert.  ``x`` runs along the overlap
    from the end where the tube carries the whole load (``x = 0``, the inner end of the insert)
    to the end where the insert carries it (``x = overlap``, the tube's free end).

    Attributes
    ----------
    width : float
        Bond width [m]: circumference of the bond line, ``pi (D_i - h)`` (eq. 39 read as
        ``2 pi (D_i/2 - h/2)``, the mid-bondline radius; ``~ pi D_i`` for a thin bond line).
    overlap : float
        Bonded length [m].
    e1t1, e2t2 : float
        Membrane stiffness per unit width of tube and insert, ``E t`` [N/m].
    thickness : float
        Adhesive (bond line) thickness ``h`` [m].
    shear_modulus : float
        Adhesive shear modulus ``G_a`` [Pa].
    """

    width: float
    overlap: float
    e1t1: float
    e2t2: float
    thickness: float
    shear_modulus: float

    @property
    def omega(self) -> float:
        """Shear-lag parameter ``omega = sqrt(G/h (1/(E1 t1) + 1/(E2 t2)))`` [1/m]."""
        return math.sqrt(self.shear_modulus / self.thickness * (1 / self.e1t1 + 1 / self.e2t2))

    def _coefficients(self, force: float) -> tuple[float, float]:
        """``tau = a cosh(omega x) + b sinh(omega x)`` for an axial ``force`` [N]."""
        q = force / self.width
        w, wl, gh = self.omega, self.omega * self.overlap, self.shear_modulus / self.thickness
        b = -gh * q / (w * self.e1t1)
        a = gh * q * (1 / self.e2t2 + math.cosh(wl) / self.e1t1) / (w * math.sinh(wl))
        return a, b

    def shear_stress(self, x: np.ndarray, force: float) -> np.ndarray:
        """Volkersen's adhesive shear stress ``tau(x)`` [Pa] (Adams, Comyn & Wake 1996).

        Tube tension ``n1`` and insert tension ``n2`` per unit width, ``n1 + n2 = F / w``,
        ``dn2/dx = tau``, slip ``s = u2 - u1 = tau h / G``, ``du_j/dx = n_j / (E_j t_j)`` give
        ``tau'' = omega^2 tau`` with ``tau'(0) = -G/h F/(w E1 t1)`` and
        ``tau'(l) = G/h F/(w E2 t2)``; the stress peaks at the ends, highest at the end where the
        less stiff adherend carries the load, and ``int_0^l tau w dx = F``.
        """
        a, b = self._coefficients(force)
        wx = self.omega * np.asarray(x, dtype=float)
        return a * np.cosh(wx) + b * np.sinh(wx)

    def end_slip(self, force: float) -> float:
        """Adhesive distortion at the most stressed end, ``h tan(gamma) = h tau_max / G`` [m].

        This is the thesis' joint displacement (eqs. 41-42: "the stress is taken at the
        extremities of the bonded joint").
        """
        tau = self.shear_stress(np.array([0.0, self.overlap]), force)
        return float(np.max(np.abs(tau))) * self.thickness / self.shear_modulus

    def overlap_elongation(self, force: float) -> float:
        """Exact stretch across the overlap, ``u2(l) - u1(0) = s(0) + int_0^l n2/(E2 t2) dx`` [m].

        The displacement of the insert where it leaves the overlap relative to the tube where it
        enters it: the slip at the tube-loaded end plus the insert's stretch inside the overlap
        (``n2 = (a sinh(omega x) + b (cosh(omega x) - 1)) / omega``).  An alternative to the
        thesis' :meth:`end_slip`, for comparison.
        """
        a, b = self._coefficients(force)
        w, wl = self.omega, self.omega * self.overlap
        slip0 = a * self.thickness / self.shear_modulus
        return slip0 + (a * (math.cosh(wl) - 1) + b * (math.sinh(wl) - wl)) / (w**2 * self.e2t2)


# ------------------------------------------------------------ CFRP link (eqs. 43-45, Table 1)

@dataclass(frozen=True)
class CfrpLink:
    """CFRP tube with two bonded aluminium inserts (thesis Fig. 17, eqs. 38-45).

    Attributes
    ----------
    tube_inner_diameter, tube_wall : float
        CFRP tube ``D_i`` and wall ``t1`` [m].
    tube_modulus : float
        Equivalent axial modulus of the laminate [Pa].
    tube_length : float
        Free tube length between the two overlaps [m] (eq. 37 applied to the tube).
    overlap : float
        Bonded length of each insert [m].
    insert_bore : float
        Inner diameter of the insert's bonded spigot [m]; its wall is
        ``t2 = D_i/2 - h - bore/2`` (eq. 40).
    insert_modulus : float
        [Pa] (7075-T6 about 71.7 GPa).
    adhesive_thickness, adhesive_shear_modulus : float
        Bond line ``h`` [m] and ``G_a`` [Pa].
    error_ratio : float
        ``ER`` of eq. 44 from the tensile tests (:func:`error_ratio`); 0 for the bare theory.
    """

    tube_inner_diameter: float
    tube_wall: float
    tube_modulus: float
    tube_length: float
    overlap: float
    insert_bore: float
    insert_modulus: float
    adhesive_thickness: float
    adhesive_shear_modulus: float
    error_ratio: float = 0.0

    @property
    def tube_area(self) -> float:
        """[m^2]"""
        d = self.tube_inner_diameter
        return tube_area(d + 2 * self.tube_wall, d)

    @property
    def joint(self) -> LapJoint:
        """The bonded overlap as a single-lap joint (eqs. 39-40)."""
        h, d = self.adhesive_thickness, self.tube_inner_diameter
        t2 = d / 2 - h - self.insert_bore / 2
        if t2 <= 0:
            raise InputError(f"CFRP link: insert wall D_i/2 - h - bore/2 = {t2} m must be > 0")
        return LapJoint(math.pi * (d - h), self.overlap, self.tube_modulus * self.tube_wall,
                        self.insert_modulus * t2, h, self.adhesive_shear_modulus)

    def theoretical_elongation(self, force: float) -> float:
        """Eq. 43: ``dl = F l_CFRP / (E A) + 2 dl_adhesive`` [m] (Volkersen end slip)."""
        tube = force * self.tube_length / (self.tube_modulus * self.tube_area)
        return tube + 2 * self.joint.end_slip(force)

    def elongation(self, force: float) -> float:
        """Eq. 45: the theory corrected by the tests, ``dl_theory / (1 - ER)`` [m]."""
        return self.theoretical_elongation(force) / (1.0 - self.error_ratio)

    def stiffness(self) -> float:
        """Axial stiffness ``F / dl`` [N/m] (the model is linear in F)."""
        return 1.0 / self.elongation(1.0)


# Thesis Table 1: tensile tests of bonded CFRP specimens (loads [N], strain [-], elongations [m]).
TABLE_1 = {
    "18mm": {"load": (1e3, 3e3, 5e3), "strain": (0.000245, 0.000734, 0.001223),
             "dl_exp": (0.017125382e-3, 0.051376147e-3, 0.085626911e-3),
             "dl_theory": (0.00594e-3, 0.01783e-3, 0.02971e-3), "error_printed": 0.65},
    "10mm": {"load": (1e3, 3e3, 5e3), "strain": (0.000365, 0.001095, 0.001824),
             "dl_exp": (0.025541852e-3, 0.076625556e-3, 0.127709261e-3),
             "dl_theory": (0.01198e-3, 0.03593e-3, 0.05989e-3), "error_printed": 0.53},
}
# The strain column is dl_exp / 70 mm for all six rows: the specimens are 70 mm long.
SPECIMEN_LENGTH = 0.070

# Specimen geometry [chosen; the abstract gives only the tube inner diameters]: 1 mm CFRP wall,
# E = 100 GPa (quasi-UD filament-wound tube), 20 mm overlaps, 30 mm free tube (70 mm specimen
# with 5 mm of insert outside each tube end), 7075 inserts (bore 10 / 5 mm), epoxy bond line
# 0.15 mm with G = 0.8 GPa.  With these, eq. 43 gives 0.0063 mm (18 mm) and 0.0109 mm (10 mm)
# at 1 kN, close to Table 1's 0.00594 / 0.01198 mm.
SPECIMENS = {
    "18mm": CfrpLink(0.018, 0.001, 100e9, 0.030, 0.020, 0.010, 71.7e9, 0.15e-3, 0.8e9),
    "10mm": CfrpLink(0.010, 0.001, 100e9, 0.030, 0.020, 0.005, 71.7e9, 0.15e-3, 0.8e9),
}


def error_ratio(dl_theory: Any, dl_exp: Any) -> Any:
    """Thesis eq. 44: ``ER = (dl_exp - dl_theory) / dl_exp = 1 - dl_theory / dl_exp``."""
    return 1.0 - np.asarray(dl_theory, dtype=float) / np.asarray(dl_exp, dtype=float)


def _fit_compliance(load: Sequence[float], dl: Sequence[float]) -> float:
    """Least-squares compliance ``c`` of ``dl = c F`` through the origin [m/N]."""
    f, d = np.asarray(load, dtype=float), np.asarray(dl, dtype=float)
    return float(f @ d / (f @ f))


def _table(tube: str) -> dict:
    if tube not in TABLE_1:
        raise InputError(f"CFRP tube {tube!r} is not in thesis Table 1; use one of "
                         f"{', '.join(TABLE_1)}")
    return TABLE_1[tube]


def table_error_ratio(tube: str) -> float:
    """ER of eq. 44 from Table 1: one minus the ratio of the fitted theoretical and experimental
    compliances (``dl = c F`` through the three loads); 0.653 for ``'18mm'``, 0.531 for ``'10mm'``.
    """
    row = _table(tube)
    return 1.0 - _fit_compliance(row["load"], row["dl_theory"]) / _fit_compliance(
        row["load"], row["dl_exp"])


def cfrp_link_stiffness(tube: str = "18mm", length: float = SPECIMEN_LENGTH,
                        correct_tube: bool = True) -> float:
    """Default axial stiffness of a CFRP link [N/m] from the thesis' own numbers (Table 1).

    The theoretical compliance of the 70 mm specimen (Table 1, linear in the load),
    ``c_spec = dl_theory / F``, plus the compliance of the extra tube length,
    ``c_tube = (length - 70 mm) / (E A)`` with the tube of ``SPECIMENS[tube]``, corrected by the
    tests as eq. 45 (the error "applied as a multiplication factor to (43)", i.e. to the whole
    link): ``c = (c_spec + c_tube) / (1 - ER)``.  At ``length = 70 mm`` this reproduces the
    experimental elongations of Table 1.

    Parameters
    ----------
    tube : {'18mm', '10mm'}
        Tube inner diameter of Table 1.
    length : float
        Link length between the joint centres [m]; longer than the two inserts (40 mm).
    correct_tube : bool
        True (thesis eq. 45): the extra tube length is corrected by ER too.  False: only the
        specimen (joints) is, ``c = c_spec / (1 - ER) + c_tube`` -- the thesis blames the error
        mostly on the bond line, so this is the stiffer, arguably more physical, alternative.
    """
    row, spec = _table(tube), SPECIMENS[tube]
    shortest = SPECIMEN_LENGTH - spec.tube_length
    if not length > shortest:
        raise InputError(f"CFRP link length {length} m must exceed {shortest} m (two inserts)")
    keep = 1.0 - table_error_ratio(tube)
    c_spec = _fit_compliance(row["load"], row["dl_theory"])
    c_tube = (length - SPECIMEN_LENGTH) / (spec.tube_modulus * spec.tube_area)
    c = (c_spec + c_tube) / keep if correct_tube else c_spec / keep + c_tube
    return 1.0 / c


# ------------------------------------------------------------------ steering (eq. 35, §5.3)

def rack_force(tie_rod_load: Any, tie_rod_direction: Sequence[float]) -> Any:
    """Force of one tie rod on the rack along the rack axis y [N].

    Parameters
    ----------
    tie_rod_load : float or CasADi scalar
        Axial tie-rod load, tension positive (:func:`link_loads`, entry ``'tie_rod'``).
    tie_rod_direction : (3,) array
        Unit vector from the rack end to the upright end of the tie rod; a tie rod in tension
        pulls the rack towards the upright, ``F_rack = t (e . y)``.  The rack carries the sum of
        the left and right contributions.
    """
    return tie_rod_load * float(np.asarray(tie_rod_direction, dtype=float)[1])


def pinion_torque(rack_force: Any, c_factor: float) -> Any:
    """Steering-pinion torque balancing a rack force [N m] (thesis eq. 35, for our c-factor).

    mintime's ``c_factor`` is rack travel per steering-wheel angle [m/rad] (``vehicle.steering``:
    ``x_rack = c_factor delta_sw``), so virtual work, ``T d(delta_sw) = F_rack dx_rack``, gives
    ``T = F_rack c_factor``.  The printed eq. 35 reads ``T = F_rack c_factor / 2(pi)``: its
    c-factor is rack travel per steering-wheel *revolution* [m/rev] and the pi was lost with the
    other Greek symbols in the PDF text (as in eq. 39, ``w = 2 pi ...``); ``c_rev / (2 pi)`` is
    our ``c_factor``, so the two agree.
    """
    return rack_force * c_factor


def shaft_torsion_stiffness(shear_modulus: float, outer_diameter: float, inner_diameter: float,
                            length: float) -> float:
    """Torsional stiffness ``k = G J / L`` [N m/rad] of a constant-section steering shaft.

    ``J = pi (D^4 - d^4) / 32``; the steering wheel loses ``T / k`` of angle under a pinion
    torque ``T`` (the thesis' shaft is of constant section, §5.3).
    """
    if not (shear_modulus > 0 and length > 0 and 0 <= inner_diameter < outer_diameter):
        raise InputError(f"steering shaft: need G > 0, L > 0, 0 <= d < D, got G {shear_modulus} "
                         f"Pa, D {outer_diameter} m, d {inner_diameter} m, L {length} m")
    j = math.pi * (outer_diameter**4 - inner_diameter**4) / 32.0
    return shear_modulus * j / length
