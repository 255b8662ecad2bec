"""Candidate effects (``vehicle/candidates.py``): each switched by a parameter's value.

One candidate build serves the base fit and every candidate, so each candidate's null value must
give exactly the base model and its realistic value must change it; a user's effect module with
``CANDIDATES`` joins the catalogue with no other change; the new physics is checked against closed
forms: the coast-down of rolling resistance (course notes ch.14-15) and the Magic Formula's peak
friction with a scaled load sensitivity (Pacejka 2012 eqs. 4.E13, 4.E23).

Models are compared at one random point with variables and parameters matched by name
(:func:`_point`, :func:`_compare`); the candidate build's extra algebraics (the compliance
deflections) sit at their exact zero solution and the relaxed slips at the kinematic ones.
"""

from __future__ import annotations

import types

import casadi as ca
import numpy as np
import pytest

from ocp.errors import InputError, ModelError
from ocp.model import Model
from vehicle import candidates as cd
from vehicle.candidates import build_candidate_model, catalogue
from vehicle.context import G, WHEELS, Context
from vehicle.declarations import Candidate, Param
from vehicle.model import EFFECTS, build_vehicle, load
from vehicle.symmetry import mirror
from vehicle.tyre import MagicFormula, read_tir

TOL = 1e-10   # relative: the same operations on the same numbers, plus exact zeros (0 * x, + 0)
SHARED = [c for c in catalogue() if not c.own_build]
OWN = [c for c in catalogue() if c.own_build]


@pytest.fixture(scope="module")
def spec():
    return load()


@pytest.fixture(scope="module")
def base(spec) -> Model:
    """The ordinary rigid build of the default car."""
    return build_vehicle(spec)


@pytest.fixture(scope="module")
def shared(spec) -> Model:
    """The shared candidate build of the default car."""
    return build_candidate_model(spec)


@pytest.fixture(scope="module")
def relaxed(spec) -> Model:
    """The own build of the tyre-relaxation candidates."""
    return build_candidate_model(spec, own=[c.name for c in OWN])


# ------------------------------------------------------------------ points and comparisons
def _draw(rng: np.random.Generator, v_ref: float = 20.0) -> dict[str, float]:
    """Values by name of a moving car: 15-25 m/s, wheels rolling with small slip, both pedals
    partly pressed, accelerations of a few m/s^2.  Names not listed get scale * U(-1, 1)."""
    v = rng.uniform(0.75, 1.25) * v_ref
    point = {"v_x": v, "v_y": rng.uniform(-0.5, 0.5), "psi_dot": rng.uniform(-0.5, 0.5),
             "delta_sw": rng.uniform(-0.3, 0.3), "throttle": rng.uniform(0.2, 0.8),
             "f_brake_pedal": rng.uniform(0.0, 200.0), "a_x": rng.uniform(-8, 8),
             "a_y": rng.uniform(-12, 12)}
    radius = 0.1962                                    # the default car's loaded radius [m]
    point.update({f"omega_{w}": v / radius * rng.uniform(0.97, 1.03) for w in WHEELS})
    return point


def _vector(model: Model, kind: str, values: dict, rng: np.random.Generator,
            zero: tuple[str, ...] = ()) -> np.ndarray:
    """The ``kind`` vector of ``model``: ``values`` by name, names starting with one of
    ``zero`` at 0, the rest drawn (scale * U(-1, 1), so both models of a pair get the same)."""
    out = []
    for var in getattr(model, kind):
        if var.name not in values:
            values[var.name] = 0.0 if var.name.startswith(zero) else \
                var.scale * rng.uniform(-1.0, 1.0)
        out.append(values[var.name])
    return np.array(out, dtype=float)


def _params(model: Model, values: dict[str, float]) -> np.ndarray:
    """The parameter vector of ``model``: ``values`` by name, the model's own otherwise."""
    own = dict(zip(model.names("parameters"), model.parameter_values()))
    return np.array([values.get(n, own[n]) for n in model.names("parameters")])


ZERO = ("theta_x_", "theta_z_", "delta_sw_twist")   # compliance deflections: exact solution 0


def _point(models: list[Model], seed: int = 7) -> dict[str, float]:
    """One random point for every model of ``models`` (shared names get shared values)."""
    rng = np.random.default_rng(seed)
    values = _draw(rng)
    for m in models:
        for kind in ("states", "controls", "algebraics"):
            _vector(m, kind, values, rng, ZERO)
    return values


def _steady_slips(model: Model, values: dict, p: np.ndarray) -> dict:
    """``values`` with the relaxed slip states at the kinematic slips (their steady value)."""
    names = model.outputs.name_out()
    if "alpha_steady_fl" not in names:
        return values
    args = [_vector(model, k, values, None) for k in ("states", "controls", "algebraics")]
    out = model.outputs(*args, p)
    steady = dict(values)
    for w in WHEELS:
        for s in ("alpha", "kappa"):
            steady[f"{s}_relaxed_{w}"] = float(out[names.index(f"{s}_steady_{w}")])
    return steady


def _equations(model: Model, values: dict, p: np.ndarray,
               scaled: bool = True) -> dict[str, dict[str, float]]:
    """f by state name, g by residual name, h by constraint name at the point ``values``;
    ``scaled``: each divided by its declared scale (the NLP's view, every entry order one)."""
    args = [_vector(model, k, values, None) for k in ("states", "controls", "algebraics")]
    out = {}
    for key, fn, decl in (("f", model.f, model.states), ("g", model.g, model.residuals),
                          ("h", model.h, model.constraints)):
        scale = np.array([d.scale if scaled else 1.0 for d in decl])
        out[key] = dict(zip([d.name for d in decl], np.array(fn(*args, p)).ravel() / scale))
    return out


def _compare(ref: Model, p_ref: dict, other: Model, p_other: dict, values: dict) -> float:
    """Largest difference of f, g, h between two models, each entry divided by its declared
    scale and the difference by the vector's largest entry; the other model's extra residuals
    and extra states' derivatives count as differences from 0 (they vanish at the consistent
    point)."""
    values = _steady_slips(other, values, _params(other, p_other))
    a = _equations(ref, values, _params(ref, p_ref))
    b = _equations(other, values, _params(other, p_other))
    worst = 0.0
    for key in ("f", "g", "h"):
        size = max(abs(v) for v in a[key].values())
        assert set(a[key]) <= set(b[key]), key
        worst = max(worst, *(abs(b[key][n] - a[key][n]) / size for n in a[key]))
        if key != "h":
            worst = max(worst, 0.0, *(abs(b[key][n]) / size for n in set(b[key]) - set(a[key])))
    return worst


def _at(c: Candidate, spec, value: float | None = None) -> dict[str, float]:
    """Parameter values putting ``c`` at ``value`` (default: its null, or the file's value)."""
    if value is None:
        value = spec[c.parameter] if c.null is None else c.absent
    return {c.parameter: value}


# ------------------------------------------------------------------ (a) null and realistic
@pytest.mark.parametrize("c", catalogue(), ids=lambda c: c.name)
def test_null_is_the_base_model(spec, base, shared, relaxed, c):
    """At its null value (a ``wrong`` candidate: at the file's value) the candidate build's f, g,
    h equal the ordinary rigid model's, 1e-10 relative (the same operations on the same numbers,
    plus exact zeros); at its realistic value they differ by more than 1e-6.

    The base model holds the same value where it has the parameter (camber gain, cla), so the
    check says that nothing else of the candidate build differs.  For tyre relaxation the null
    (no lag) is not buildable: at any length the relaxed slips at the kinematic ones give the
    base model exactly, and the lag's derivative is checked in :func:`test_relaxation_lag`.
    """
    model = relaxed if c.own_build else shared
    if c.parameter not in base.names("parameters") and c.needs:
        # a structure the ordinary build holds only as the switch (camber: 1 is no parameter):
        # its null is the ordinary build with that switch off
        base = build_vehicle(spec.with_values(**{n: False for n in c.needs}))
    values = _point([base, model])
    null = _at(c, spec)
    assert _compare(base, null, model, null, values) < TOL
    if c.own_build:
        return
    real = _at(c, spec, c.realistic)
    assert _compare(base, null, model, real, values) > 1e-6


def test_candidate_build_is_the_file(base, shared):
    """At the file's values the candidate build equals the ordinary build (1e-10): the base fit
    in the candidate build is the fit of the user's model.  Files: the default car (rigid, aero
    on) -- and below with aero off (cla = cda = 0 with aero on is the aero-off model), compliance
    on, power limit off, kinematics on."""
    assert _compare(base, {}, shared, {}, _point([base, shared])) < TOL


@pytest.mark.parametrize("changes", [dict(aero=False), dict(compliance=True),
                                     dict(power_limit=False), dict(kinematics=True),
                                     dict(aero=False, camber=False, load_transfer=False)],
                         ids=["aero-off", "compliance", "power_limit-off", "kinematics",
                              "all-off"])
def test_candidate_build_of_other_files(spec, changes):
    """As above for other switch settings (1e-10); every switch's candidates are in the model
    whatever the file switches on (power limit, camber), the camber gains not with kinematics
    on.  With power_limit off the build holds the limit at 1 MW, "no limit": the smooth
    minimum then takes under 0.001 N m off the motor torque (vehicle.powertrain.NO_LIMIT), so
    the tolerance there is 1e-5 of the largest residual entry (measured 4e-7)."""
    car = spec.with_values(**changes)
    ordinary, cand = build_vehicle(car), build_candidate_model(car)
    tol = TOL if car["power_limit"] else 1e-5
    assert _compare(ordinary, {}, cand, {}, _point([ordinary, cand])) < tol
    names = {c.name for c in cd.in_model(cand)}
    assert {"power_limit", "camber", "downforce", "link_compliance"} <= names
    assert ("camber_gain_front" in names) == (not car["kinematics"])
    if not car["aero"]:
        assert cand.meta["candidates"]["downforce"] == cand.meta["candidates"]["drag"] == 0.0


# ------------------------------------------------------------------ (e) compliance
def test_link_compliance_scale_one_is_todays_compliance(spec, shared):
    """Both compliance scales at 1 in the candidate build of the rigid car equal today's
    ``[effects] compliance = true`` model (1e-10), with the deflections at the same random
    values (not at 0: the residuals are compared where they are not trivially satisfied)."""
    compliant = build_vehicle(spec.with_values(compliance=True))
    ones = {"link_compliance_scale": 1.0, "steering_compliance_scale": 1.0}
    values = _point([compliant, shared])
    rng = np.random.default_rng(3)
    values.update({n: 2e-3 * rng.uniform(-1, 1) for n in compliant.names("algebraics")
                   if n.startswith(ZERO)})
    assert _compare(compliant, {}, shared, ones, values) < TOL


def test_compliance_scale_zero_is_well_posed(shared):
    """With the scales at 0 the deflections' residuals are ``theta - 0``: their Jacobian in the
    deflections is the identity (exactly), so theta = 0 is their unique, regular solution."""
    x, u, z, p = (ca.SX.sym(k, n) for k, n in zip("xuzp", (len(shared.states),
                  len(shared.controls), len(shared.algebraics), len(shared.parameters))))
    idx = [i for i, n in enumerate(shared.names("algebraics")) if n.startswith(ZERO)]
    res = [i for i, c in enumerate(shared.residuals) if c.name.startswith(ZERO)]
    jac = ca.Function("j", [x, u, z, p], [ca.jacobian(shared.g(x, u, z, p)[res], z[idx])])
    values = _point([shared])
    args = [_vector(shared, k, values, None) for k in ("states", "controls", "algebraics")]
    np.testing.assert_array_equal(np.array(jac(*args, shared.parameter_values())),
                                  np.eye(len(idx)))


# ------------------------------------------------------------------ changes() round trip
@pytest.mark.parametrize("c", catalogue(), ids=lambda c: c.name)
def test_changes_build_the_candidate(spec, shared, relaxed, c):
    """``changes(spec, c, realistic)`` written into the file and built ordinarily equals the
    candidate build with ``c`` at its realistic value (1e-10): what a fit writes back into the
    user's file is the model it fitted."""
    car = spec.with_values(**cd.changes(spec, c, c.realistic))
    ordinary, model = build_vehicle(car), relaxed if c.own_build else shared
    real = _at(c, spec, c.realistic)
    assert _compare(ordinary, {}, model, real, _point([ordinary, model])) < TOL


# ------------------------------------------------------------------ (b) a user's candidate
HUB_DRAG = Param("wheels", "hub_drag", "N m s/rad", "viscous drag of the wheel bearings and seals",
                 default=0.0, lo=0.0, hi=1.0)


def _hub_apply(ctx: Context) -> None:
    spins = {w: ctx.get(f"omega_{w}") for w in WHEELS}
    c = ctx.magnitude("hub_drag", 0.0)
    if c is not None:
        for w in WHEELS:
            ctx.wheel_torque[w].append(-c * spins[w])


def _user_module(**extra) -> types.ModuleType:
    """A user's ``vehicle/hub_drag.py``: a viscous torque on every wheel, declared a candidate."""
    module = types.ModuleType("hub_drag")
    module.NAME, module.PARAMS, module.READS, module.PROVIDES = \
        "hub_drag", [HUB_DRAG], ("omega_{w}",), ()
    module.apply = _hub_apply
    module.CANDIDATES = [Candidate("hub_drag", "hub_drag", null=0.0, lo=0.0, hi=0.1,
                                   realistic=0.01, unit="N m s/rad", doc="bearing drag")]
    for key, value in extra.items():
        setattr(module, key, value)
    return module


def test_user_candidate_joins_the_catalogue(spec):
    """One module and one registration line: the candidate is in the catalogue and in the
    candidate build, its null value leaves the model as it was (1e-10) and its realistic value
    changes the rear wheels' spin equations."""
    effects = [*EFFECTS, _user_module()]
    names = [c.name for c in catalogue(effects)]
    assert names == [c.name for c in catalogue()] + ["hub_drag"]
    user_spec = load(effects=effects)
    model = build_candidate_model(user_spec, effects=effects)
    assert "hub_drag" in model.meta["candidates"]
    base = build_vehicle(spec)
    values = _point([base, model])
    assert _compare(base, {}, model, {"hub_drag": 0.0}, values) < TOL
    assert _compare(base, {}, model, {"hub_drag": 0.01}, values) > 1e-6
    assert build_vehicle(user_spec, effects=effects).names("parameters") == \
        base.names("parameters")                       # ordinary build: nothing added at 0


@pytest.mark.parametrize("candidate, match", [
    ("hub_drag", "CANDIDATES holds 'hub_drag'; it must be a list of"),
    (Candidate("hub", "hub_dragg", 0.0, 0.0, 0.1, 0.01, "-", ""),
     "parameter 'hub_dragg', which is no numeric key.*did you mean 'hub_drag'"),
    (Candidate("hub", "hub_drag", 0.0, 0.0, 0.1, 0.5, "-", ""), "realistic in \\[lo, hi\\]"),
    (Candidate("hub", "hub_drag", 0.0, 0.0, 0.1, 0.0, "-", ""), "realistic = null"),
    (Candidate("hub", "hub_drag", 0.0, 0.0, 0.1, 0.01, "-", "", needs=("complaince",)),
     "needs 'complaince', which is no \\[effects\\] switch; did you mean 'compliance'"),
    (Candidate("drag", "hub_drag", 0.0, 0.0, 0.1, 0.01, "-", ""),
     "candidates 'drag' and 'drag' share a name"),
    (Candidate("hub", "hub_drag", 0.0, 0.0, 0.1, 0.01, "-", "", shown_by=("coastdown",)),
     "shown_by must be a tuple of \\(manoeuvre name, options dict\\)"),
], ids=["not-a-candidate", "misspelt-parameter", "realistic-outside", "realistic-null",
        "misspelt-need", "duplicate-name", "malformed-shown-by"])
def test_malformed_candidate(candidate, match):
    """A malformed declaration is a ModelError naming the effect and the candidate."""
    with pytest.raises(ModelError, match=match):
        catalogue([*EFFECTS, _user_module(CANDIDATES=[candidate])])


def test_unknown_candidate_and_bad_values(spec, tmp_path):
    """A misspelt candidate name and values outside a key's range (in the file, in an override,
    in a fitted value) are InputErrors naming them."""
    text = spec.path.read_text().replace('"fs_10in.tir"', f'"{spec["tyre_file"]}"')
    bad = tmp_path / "car.toml"
    bad.write_text(text.replace("rolling_resistance_coefficient = 0.0",
                                "rolling_resistance_coefficient = -0.01"))
    with pytest.raises(InputError, match=r"car\.toml'?: tyres\.rolling_resistance_coefficient "
                                         r"= -0\.01 is not allowed"):
        load(bad)
    with pytest.raises(InputError, match="no candidate effect 'downforse'.*did you mean "
                                         "'downforce'"):
        cd.find("downforse")
    with pytest.raises(InputError, match=r"tyres\.rolling_resistance_coefficient = 0\.5"):
        cd.changes(spec, "rolling_resistance", 0.5)
    for key, value, rule in [("lambda_load_sensitivity", 3.5, "<= 3"),
                             ("link_compliance_scale", -1.0, ">= 0"),
                             ("steering_compliance_scale", -1.0, ">= 0"),
                             ("rolling_resistance_coefficient", -0.01, ">= 0"),
                             ("relaxation_length_lateral", 0.0, ">= 0.01"),
                             ("relaxation_length_longitudinal", 0.0, ">= 0.01")]:
        with pytest.raises(InputError, match=f"{spec.params[key].key} = .* {rule}"):
            spec.with_values(**{key: value})


# ------------------------------------------------------------------ (c) rolling resistance
def _coast(model: Model, p: np.ndarray, v: float) -> dict[str, float]:
    """The coasting state at ``v`` on a straight: every wheel decelerates with the car,
    ``omega_i' R = v_x'``, and ``g = 0``; unknowns: the wheel spins and the algebraics.

    Newton (CasADi rootfinder) from free rolling; returns the states and algebraics by name.
    """
    i_w = [model.index("states", f"omega_{w}") for w in WHEELS]
    i_v = model.index("states", "v_x")
    radius = model.parameter_values()[model.index("parameters", "tyre_radius")]
    w, z = ca.SX.sym("w", 4), ca.SX.sym("z", len(model.algebraics))
    place = ca.DM.zeros(len(model.states))
    place[i_v] = v
    spin = ca.SX.zeros(len(model.states))
    for k, i in enumerate(i_w):
        spin[i] = w[k]
    x = ca.Function("x", [w], [place + spin])
    u = ca.DM.zeros(len(model.controls))
    xdot, res = model.f(x(w), u, z, p), model.g(x(w), u, z, p)
    eqs = ca.vertcat(*[xdot[i] * radius - xdot[i_v] for i in i_w], res)
    rf = ca.rootfinder("coast", "newton", ca.Function("F", [ca.vertcat(w, z)], [eqs]),
                       {"abstol": 1e-13})
    start = np.concatenate([np.full(4, v / radius), np.zeros(len(model.algebraics))])
    sol = np.array(rf(start)).ravel()
    out = dict(zip(model.names("algebraics"), sol[4:]))
    out.update({f"omega_{wh}": sol[k] for k, wh in enumerate(WHEELS)})
    out["v_x_dot"] = float(model.f(x(sol[:4]), u, sol[4:], p)[i_v])
    return out


def test_rolling_resistance_coast_down(spec, shared):
    """Coast-down on a straight with cda = cla = 0, no pedals, toe 0 (so no side force enters
    the x balance): the deceleration is ``c_rr g m / m_eff``, ``m_eff = m + sum_i I_i / R^2``.

    Derivation (``vehicle/rolling_resistance.py``): wheel i spins with ``I_i omega_i' = -F_x,i R
    - c_rr F_z,i R`` (tanh(omega) = 1 to machine precision at 100 rad/s), the car with ``m v' =
    sum F_x,i``; with ``omega_i' R = v'`` (the coasting state) and ``sum F_z,i = m g`` (no
    downforce): ``(m + sum I_i / R^2) v' = -c_rr m g``.  ``I_rl = I_rr = I_w + I_motor G^2 / 2``
    (course notes ch.15).  Tolerance 1e-9 relative: a Newton solution to 1e-13 of equations of
    order 1e3 N.  Without rolling resistance the same state does not decelerate (1e-12 m/s^2).
    """
    car = spec.with_values(toe_front=0.0, toe_rear=0.0)
    model = build_candidate_model(car)
    c_rr = 0.015
    p = _params(model, {"cda": 0.0, "cla": 0.0, "rolling_resistance_coefficient": c_rr})
    sol = _coast(model, p, 20.0)
    m, r = car["mass"], car["tyre_radius"]
    inertia = 4 * car["wheel_inertia"] + car["motor_inertia"] * car["gear_ratio"] ** 2
    expected = -c_rr * G * m / (m + inertia / r**2)
    assert sol["v_x_dot"] == pytest.approx(expected, rel=1e-9, abs=0)
    assert sol["a_x"] == pytest.approx(expected, rel=1e-9, abs=0)
    p0 = _params(model, {"cda": 0.0, "cla": 0.0, "rolling_resistance_coefficient": 0.0})
    assert abs(_coast(model, p0, 20.0)["v_x_dot"]) < 1e-12


# ------------------------------------------------------------------ (d) load sensitivity
@pytest.fixture(scope="module")
def tyre(spec) -> MagicFormula:
    return MagicFormula(read_tir(spec["tyre_file"], spec.tyre_overrides))


def test_load_sensitivity_one_is_the_file(tyre):
    """The tyre function with the load-sensitivity input at 1 gives the file's forces and
    moment bit for bit (PDX2 * 1.0 is PDX2) at 200 random points, both mounting sides."""
    rng = np.random.default_rng(5)
    n = 200
    args = [rng.uniform(-0.2, 0.2, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.05, 0.05, n),
            rng.uniform(100, 2500, n), rng.uniform(0.6, 1.2, n), rng.uniform(0.6, 1.2, n)]
    for side in ("left", "right"):
        plain = tyre.function(side)(*[ca.DM(a).T for a in args])
        scaled = tyre.function(side, load_sensitivity=True)(*[ca.DM(a).T for a in args],
                                                             ca.DM.ones(1, n))
        for a, b in zip(plain, scaled):
            np.testing.assert_array_equal(np.array(a), np.array(b))


def _peak(fn, lam: float, f_z: float, direction: str) -> float:
    """(max - min) / 2 of the pure-slip force curve over slip in [-1, 1]: the peak D (the
    vertical shift S_V cancels; E < 1, so sin(...) reaches +-1).  Each extremum: the best of a
    grid of 2001 slips, then Newton on dF/ds = 0 to 1e-14 (D's error is of second order in
    the slip's, far below 1e-12 relative)."""
    s = ca.SX.sym("s")
    slips = (s, 0.0) if direction == "x" else (0.0, s)
    force = fn(*slips, 0.0, f_z, 1.0, 1.0, lam)[0 if direction == "x" else 1]
    curve = ca.Function("F", [s], [force])
    newton = ca.rootfinder("peak", "newton", ca.Function("dF", [s], [ca.gradient(force, s)]),
                           {"abstol": 1e-14})
    grid = np.linspace(-1.0, 1.0, 2001)
    values = np.array(curve(grid.reshape(1, -1))).ravel()
    top, low = (float(curve(newton(grid[i]))) for i in (values.argmax(), values.argmin()))
    return (top - low) / 2


@pytest.mark.parametrize("lam", [0.0, 2.0, 3.0])
@pytest.mark.parametrize("direction", ["x", "y"])
def test_load_sensitivity_scales_the_peak_friction(tyre, lam, direction):
    """The peak of the pure-slip force is ``D = mu F_z`` with ``mu = (PD1 + lam PD2 dfz) (1 +
    PP3 dpi + PP4 dpi^2) LMU`` (Pacejka 2012 eqs. 4.E13 / 4.E23 at zero camber), computed here
    from the .tir coefficients; at 1400 N (dfz = 1) and lam = 2 the default tyre's lateral
    friction falls from 1.45 to 1.30.  Tolerance 1e-9 relative: the numerical peak search."""
    tir, f_z = tyre.tir, 1400.0
    dfz = (f_z - tir.number("FNOMIN") * tir.number("LFZO", 1.0)) / \
        (tir.number("FNOMIN") * tir.number("LFZO", 1.0))
    nom, pres = tir.number("NOMPRES", 0.0), tir.number("INFLATION_PRESSURE", 0.0)
    dpi = (pres - nom) / nom if nom else 0.0
    d = direction.upper()
    mu = ((tir.number(f"PD{d}1") + lam * tir.number(f"PD{d}2", 0.0) * dfz)
          * (1 + tir.number(f"PP{d}3", 0.0) * dpi + tir.number(f"PP{d}4", 0.0) * dpi**2)
          * tir.number(f"LMU{d}", 1.0))
    fn = tyre.function("left", load_sensitivity=True)
    assert _peak(fn, lam, f_z, direction) == pytest.approx(mu * f_z, rel=1e-9)
    assert tyre.peak_friction(f_z, direction, lambda_load_sensitivity=lam) == \
        pytest.approx(mu, rel=1e-12)


# ------------------------------------------------------------------ tyre relaxation
def test_relaxation_lag(spec, relaxed):
    """The relaxed slips follow ``sigma s' = V (s_kin - s)`` (Pacejka 2012 ch. 7): 0.01 off the
    kinematic slip they move back at ``V * 0.01 / sigma``, V the floored forward speed of the
    wheel (``vehicle/tyres.py``: 1/2 (v_l + 1 + sqrt((v_l - 1)^2 + 0.5^2)), the smooth max
    of v_l and 1 m/s) with v_l computed here from the body velocities; 1e-9 relative (the
    rounding of a few operations)."""
    sigma = {"alpha": 0.2, "kappa": 0.1}
    p = _params(relaxed, {"relaxation_length_lateral": sigma["alpha"],
                          "relaxation_length_longitudinal": sigma["kappa"]})
    values = _steady_slips(relaxed, _point([relaxed]), p)
    for w in WHEELS:
        for s in sigma:
            values[f"{s}_relaxed_{w}"] += 0.01
    eq = _equations(relaxed, values, p, scaled=False)["f"]
    outs = relaxed.outputs(*[_vector(relaxed, k, values, None)
                             for k in ("states", "controls", "algebraics")], p)
    names = relaxed.outputs.name_out()
    for w in WHEELS:
        v_l = _wheel_forward_speed(spec, values, float(outs[names.index(f"delta_{w}")]), w)
        speed = 0.5 * (v_l + 1.0 + np.sqrt((v_l - 1.0) ** 2 + 0.25))
        for s in sigma:
            assert eq[f"{s}_relaxed_{w}"] == pytest.approx(-speed * 0.01 / sigma[s], rel=1e-9)


def _wheel_forward_speed(spec, values: dict, delta: float, w: str) -> float:
    """The wheel's velocity along its heading (thesis §4.6: body velocity plus yaw rate times
    the wheel's position, rotated by its steer angle)."""
    a, L = spec["cg_to_front_axle"], spec["wheelbase"]
    x = a if w[0] == "f" else a - L
    y = spec[f"track_{'front' if w[0] == 'f' else 'rear'}"] / 2 * (1 if w[1] == "l" else -1)
    vx = values["v_x"] - values["psi_dot"] * y
    vy = values["v_y"] + values["psi_dot"] * x
    return vx * np.cos(delta) + vy * np.sin(delta)


@pytest.mark.parametrize("own", [False, True], ids=["shared", "relaxation"])
def test_candidate_builds_are_mirror_symmetric(spec, shared, relaxed, own):
    """The candidate builds are left-right symmetric and ``vehicle.symmetry.FLIP`` covers their
    new variables: the reflected point gives the reflected derivatives and the same residuals
    up to order and sign (1e-9 relative, as ``tests/test_symmetry.py``; the random candidate
    magnitudes are non-null, so their terms are in the check)."""
    model = relaxed if own else shared
    rng = np.random.default_rng(9)
    vecs = {k: np.array([rng.uniform(-0.5, 0.5) * v.scale for v in getattr(model, k)])
            for k in ("states", "controls", "algebraics")}
    vecs["states"] = np.abs(vecs["states"]) + 0.5 * np.array([v.scale for v in model.states])
    p = _params(model, {c.parameter: c.realistic for c in cd.in_model(model)})

    def reflect(kind: str, v: np.ndarray) -> np.ndarray:
        names = model.names(kind)
        return np.array([mirror(n)[1] * v[names.index(mirror(n)[0])] for n in names])
    ref = [reflect(k, vecs[k]) for k in ("states", "controls", "algebraics")]
    f, fm = (np.array(model.f(*a, p)).ravel() for a in (vecs.values(), ref))
    assert np.allclose(fm, reflect("states", f), rtol=1e-9, atol=1e-9 * np.abs(f).max())
    g, gm = (np.array(model.g(*a, p)).ravel() for a in (vecs.values(), ref))
    assert np.allclose(np.sort(np.abs(gm)), np.sort(np.abs(g)), rtol=1e-9,
                       atol=1e-9 * np.abs(g).max())
