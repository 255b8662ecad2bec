"""The effects' contract (``vehicle/context.py``): what an effect reads and provides is declared.

A user writes an effect module and inserts it in a copy of the registry; here such modules are
made inside the tests (``types.ModuleType``).  A misspelt or undeclared read, a declared quantity
not provided and an undeclared one provided stop :func:`vehicle.model.build_vehicle` with a
:class:`ocp.errors.ModelError` naming the effect and the quantity.  A correct effect (rolling
resistance) changes the model by exactly its force, and every shipped effect's declarations
agree with what it does in every switch configuration.
"""

from __future__ import annotations

import types
from typing import Callable

import numpy as np
import pytest

from ocp.errors import ModelError
from vehicle import compliance, load_transfer, steering, tyres
from vehicle.context import WHEELS, Context, declaration, declarations, expand
from vehicle.declarations import Param
from vehicle.kinematics import KinematicFit
from vehicle.model import EFFECTS, assemble, build_vehicle, load

C_RR = Param("rolling_resistance", "c_rr", "-", "rolling resistance coefficient", default=0.0,
             lo=0.0, hi=0.1)


def _effect(name: str, apply: Callable[[Context], None], reads: tuple = (),
            provides: tuple = (), params: tuple = (), **extra) -> types.ModuleType:
    """A user's effect module, as ``vehicle/my_effect.py`` would define it."""
    module = types.ModuleType(name)
    module.NAME, module.PARAMS, module.READS, module.PROVIDES = name, list(params), reads, provides
    module.apply = apply
    for key, value in extra.items():
        setattr(module, key, value)
    return module


def _after(anchor: types.ModuleType, effect: types.ModuleType) -> list:
    """A copy of the registry with ``effect`` right after ``anchor``."""
    effects = list(EFFECTS)
    effects.insert(effects.index(anchor) + 1, effect)
    return effects


def _rolling_apply(ctx: Context) -> None:
    f_roll = ctx.p("c_rr") * sum(ctx.get(f"f_z_{w}") for w in WHEELS)
    ctx.put("f_roll", f_roll, "N", "rolling resistance of the four tyres")
    ctx.force_x.append(-f_roll)


ROLLING = _effect("rolling_resistance", _rolling_apply, reads=("f_z_{w}",),
                  provides=("f_roll",), params=(C_RR,))
WITH_ROLLING = _after(load_transfer, ROLLING)


@pytest.fixture(scope="module")
def spec():
    return load()


def _nothing(ctx: Context) -> None:
    """An apply that reads and provides nothing."""


# ------------------------------------------------------------------ wrong declarations
def _read(name: str) -> Callable[[Context], None]:
    return lambda ctx: ctx.get(name)


@pytest.mark.parametrize("reads, apply", [
    (("f_z_fll",), _read("f_z_fll")),      # declared misspelt: found before anything is applied
    (("f_z_{w}",), _read("f_z_fll")),      # declared right, read misspelt: found while running
], ids=["declared", "read"])
def test_misspelt_read(spec, reads, apply):
    """A misspelt quantity name is refused, with the name meant among the suggestions."""
    effect = _effect("user", apply, reads=reads)
    with pytest.raises(ModelError, match="effect 'user' reads 'f_z_fll'.*did you mean 'f_z_fl'"):
        build_vehicle(spec, effects=_after(load_transfer, effect))


@pytest.mark.parametrize("effect, anchor, match", [
    (_effect("user", _read("v_x")), load_transfer,
     "effect 'user' reads 'v_x' in apply without declaring it in READS"),
    (_effect("user", _nothing, reads=("alpha_fl",)), load_transfer,
     "effect 'user' reads 'alpha_fl' .READS., which effect 'tyres' provides only later"),
    (_effect("user", _nothing, finalize=_read("f_z_fl")), tyres,
     "effect 'user' reads 'f_z_fl' in finalize without declaring it in FINALIZE_READS"),
    (_effect("user", _nothing, FINALIZE_READS=("f_zz_fl",)), tyres,
     "effect 'user' reads 'f_zz_fl' .FINALIZE_READS., which no effect provides; did you mean "
     "'f_z_fl'"),
    (_effect("user", _read("_link_geometry")), compliance,
     "effect 'user' reads '_link_geometry', a private quantity of effect 'compliance'"),
], ids=["undeclared", "later", "finalize-undeclared", "finalize-misspelt", "private"])
def test_undeclared_or_unavailable_read(spec, effect, anchor, match):
    """A read the effect does not declare, or cannot have at its place in the registry."""
    with pytest.raises(ModelError, match=match):
        build_vehicle(spec, effects=_after(anchor, effect))


@pytest.mark.parametrize("effect, match", [
    (_effect("user", _nothing, provides=("f_roll",)),
     "effect 'user' declares 'f_roll' in PROVIDES but did not provide it in apply"),
    (_effect("user", lambda ctx: ctx.provide("f_roll", 0.0)),
     "effect 'user' provides 'f_roll' without declaring it in PROVIDES"),
    (_effect("user", _nothing, provides=("f_z_{w}",)),
     "quantity 'f_z_fl' is declared in PROVIDES of both effect 'load_transfer' and effect "
     "'user'"),
    (_effect("user", _nothing, finalize=lambda ctx: ctx.provide("f_roll", 0.0)),
     "effect 'user' provides 'f_roll' in finalize"),
], ids=["not-provided", "undeclared", "twice", "finalize"])
def test_wrong_provide(spec, effect, match):
    """A declared quantity not provided in apply, an undeclared one provided, one owned twice."""
    with pytest.raises(ModelError, match=match):
        build_vehicle(spec, effects=_after(load_transfer, effect))


@pytest.mark.parametrize("names, match", [
    (("f_z_{wheel}",), r"PROVIDES names 'f_z_\{wheel\}'"),
    (("f_z_{w",), r"PROVIDES names 'f_z_\{w'"),
    (("_mine",), "PROVIDES names '_mine'"),
    ("f_roll", "PROVIDES must be a tuple of quantity names"),
])
def test_malformed_declaration(names, match):
    """Only the placeholders {w} and {axle}; private names are not declared; a tuple, not a str."""
    with pytest.raises(ModelError, match=match):
        declaration(_effect("user", _nothing, provides=names))


def test_effect_registered_twice(spec):
    """Two effects of one NAME (a user's effect named like a shipped one) are refused."""
    with pytest.raises(ModelError, match="effect name 'aero' is registered twice"):
        build_vehicle(spec, effects=_after(load_transfer, _effect("aero", _nothing)))


def test_missing_declaration():
    """A module without READS (an effect written before the contract) is refused by name."""
    module = _effect("user", _nothing)
    del module.READS
    with pytest.raises(ModelError, match="effect 'user' has no READS"):
        declarations([module])


def test_expand():
    """``{w}`` over fl, fr, rl, rr and ``{axle}`` over front, rear, in that order."""
    assert expand(("f_z_{w}", "p_{axle}", "phi"), "e", "READS") == (
        "f_z_fl", "f_z_fr", "f_z_rl", "f_z_rr", "p_front", "p_rear", "phi")


# ------------------------------------------------------------------ a correct user effect
def _random_point(model, rng) -> dict:
    """States (positive, about their scale: speeds and spins forward), controls, algebraics."""
    def draw(kind: str, lo: float) -> np.ndarray:
        scale = np.array([v.scale for v in getattr(model, kind)])
        return scale * rng.uniform(lo, 1.0, len(scale))
    return {"x": draw("states", 0.2), "u": draw("controls", -1.0),
            "z": draw("algebraics", -1.0)}


def _parameters(model, values: dict) -> np.ndarray:
    return np.array([values[name] for name in model.names("parameters")])


def test_rolling_resistance_off_is_the_base_model(spec):
    """With c_rr = 0 the user's effect leaves every equation of the model as it was.

    Compared: ``f``, ``g``, ``h`` of both models at a random point, the parameters matched by
    name (the user's model has ``c_rr`` besides).  Tolerance 1e-12 relative: the same
    operations on the same numbers, plus the exact term ``-0 * sum f_z``.
    """
    base = build_vehicle(spec)
    user = build_vehicle(load(effects=WITH_ROLLING), effects=WITH_ROLLING)
    for kind in ("states", "controls", "algebraics"):
        assert user.names(kind) == base.names(kind)
    values = dict(zip(base.names("parameters"), base.parameter_values()), c_rr=0.0)
    point = _random_point(base, np.random.default_rng(7))
    for fn in ("f", "g", "h"):
        ref = np.array(getattr(base, fn)(*point.values(), base.parameter_values())).ravel()
        got = np.array(getattr(user, fn)(*point.values(), _parameters(user, values))).ravel()
        np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12, err_msg=fn)


def test_rolling_resistance_force(spec):
    """With c_rr > 0 the longitudinal force changes by exactly ``-c_rr sum f_z``.

    ``f_x_total`` at a random point with c_rr = 0.015 and 0; the wheel loads of that point
    (outputs ``f_z_<w>``, the same in both).  Tolerance 1e-9 N: the rounding of a sum of forces
    of order 1e3 N (the rolling resistance itself is ~40 N).
    """
    user_spec = load(effects=WITH_ROLLING)
    assert user_spec["c_rr"] == 0.0                    # the Param's default: the file has none
    user = build_vehicle(user_spec, effects=WITH_ROLLING)
    point = _random_point(user, np.random.default_rng(11))
    out = {c: user.outputs(**point, p=user.parameter_values({"c_rr": c})) for c in (0.0, 0.015)}
    f_z = sum(float(out[0.0][f"f_z_{w}"]) for w in WHEELS)
    assert all(float(out[0.015][f"f_z_{w}"]) == float(out[0.0][f"f_z_{w}"]) for w in WHEELS)
    change = float(out[0.015]["f_x_total"]) - float(out[0.0]["f_x_total"])
    assert change == pytest.approx(-0.015 * f_z, rel=0, abs=1e-9)
    assert float(out[0.015]["f_roll"]) == pytest.approx(0.015 * f_z, rel=1e-15)


# ------------------------------------------------------------------ the shipped effects
SWITCHES = {
    "default": {},
    "compliance": dict(compliance=True),
    "kinematics": dict(kinematics=True),
    "aligning_moment": dict(aligning_moment=True),
    "aero-off": dict(aero=False),
    "load_transfer-off": dict(load_transfer=False),
    "camber-off": dict(camber=False),
    "torque_vectoring": dict(differential="torque_vectoring"),
    "locked": dict(differential="locked"),
    "power_limit-off": dict(power_limit=False),
    "all-on": dict(compliance=True, kinematics=True, aligning_moment=True),
    "all-off": dict(aero=False, load_transfer=False, camber=False, power_limit=False),
}


@pytest.fixture(scope="module")
def records(spec) -> dict[str, Context]:
    """The assembled context of every switch configuration (each build checks the contract)."""
    return {case: assemble(spec.with_values(**changes)) for case, changes in SWITCHES.items()}


@pytest.mark.parametrize("case", SWITCHES)
def test_shipped_effects_keep_their_declarations(records, case):
    """Every shipped effect reads only what it declares and provides exactly its PROVIDES.

    The build itself checks it (it would raise ModelError); here the record says the same.
    """
    ctx = records[case]
    for decl in declarations(EFFECTS):
        provided = {n for n, e in ctx.provider.items() if e == decl.effect and n[0] != "_"}
        assert provided == set(decl.provides), decl.effect
        read = {n for n in ctx.reads.get(decl.effect, ()) if n[0] != "_"}
        assert read <= set(decl.reads + decl.finalize_reads + decl.provides), decl.effect


def test_no_stale_read(records):
    """Every declared read is read in some switch configuration (no declaration left over)."""
    for decl in declarations(EFFECTS):
        read = set().union(*(ctx.reads.get(decl.effect, set()) for ctx in records.values()))
        assert set(decl.reads + decl.finalize_reads) <= read, decl.effect


def test_absent_values(records):
    """Switched off, the owning effect provides its quantities as an explicit 0."""
    ctx = records["all-off"]
    for name in ("f_down_front", "f_down_rear", "pitch_transfer_drag", "delta_sw_twist",
                 "delta_compliance_fl", "gamma_compliance_rr"):
        assert ctx.get(name) == 0.0, name
    assert ctx.get("kinematic_fits") is None
    assert isinstance(records["kinematics"].get("kinematic_fits")["front"], KinematicFit)
    assert ctx.provider["delta_sw_twist"] == compliance.NAME
    assert steering.NAME in ctx.reads and "delta_sw_twist" in ctx.reads[steering.NAME]
