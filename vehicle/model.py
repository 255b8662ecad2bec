"""The assembled vehicle model: the registry of physical effects.

Each entry of :data:`EFFECTS` is one module, one physical effect (see ``vehicle/context.py`` for
the contract).  To add an effect, write ``vehicle/my_effect.py`` with ``NAME``, ``PARAMS``,
``READS``, ``PROVIDES`` and ``apply(ctx)`` and add one line here.  Optional effects
(``OPTIONAL = True``) are switched in the vehicle file's ``[effects]`` table.  Every numeric vehicle
value becomes a CasADi parameter of the model, so it can be changed between solves without
rebuilding the problem.  :func:`build_vehicle` checks the effects' declarations before and while
it applies them (:func:`vehicle.context.declarations`, :meth:`vehicle.context.Context.running`).
Effects also declare ``CANDIDATES``, effects whose magnitude is a parameter with a null value
(``vehicle/declarations.py``); :func:`vehicle.candidates.build_candidate_model` (a module above
this one) is the build in which all of them are present, :func:`build_vehicle` the model of the
file as it is.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType
from typing import Sequence

from ocp.model import Model, ModelBuilder
from ocp.spatial import to_spatial
from vehicle import (aero, brakes, chassis, compliance, driver, geometry, load_transfer,
                     powertrain, rolling_resistance, steering, suspension, tyres, wheels)
from vehicle.context import Context, declarations
from vehicle.declarations import Param
from vehicle.parameters import VehicleSpec, load_vehicle
from vehicle.tyre import MagicFormula, read_tir

EFFECTS: list[ModuleType] = [
    chassis,        # body states, CG accelerations, Newton-Euler (finalize)
    driver,         # steering wheel, throttle, brake pedal and their rates
    wheels,         # wheel spin states and equations (finalize)
    aero,           # drag, downforce and its distribution
    brakes,         # pedal force -> wheel torques
    powertrain,     # motor, power limit, gear, differential -> rear wheel torques
    geometry,       # hardpoint kinematics for steer, camber, roll centres, anti (switchable)
    load_transfer,  # wheel loads, roll, suspension travel
    compliance,     # link loads; elastic toe, camber and steering-shaft twist (switchable)
    steering,       # road-wheel steer angles
    suspension,     # inclination angles
    tyres,          # slips, Magic Formula forces -> body and wheels
    rolling_resistance,  # rolling resistance torque on every wheel (a candidate: 0 = absent)
]


def switch_params(effects: Sequence[ModuleType] = EFFECTS) -> list[Param]:
    """The ``[effects]`` switches of the registry ``effects``: one per optional effect, and the
    switches of structure inside an effect (power limit, aligning moments, tyre relaxation)."""
    return [Param("effects", m.NAME, "-", f"switch the {m.NAME} effect on or off",
                  default=getattr(m, "DEFAULT_ON", True), kind=bool)
            for m in effects if getattr(m, "OPTIONAL", False)] + [
        Param("effects", "power_limit", "-", "apply the electrical power limit", default=True,
              kind=bool),
        Param("effects", "aligning_moment", "-", "tyre aligning moments (yaw and steering)",
              default=False, kind=bool),
        Param("effects", "tyre_relaxation", "-", "first-order lag of the tyre slips over the "
              "relaxation lengths (adds eight states)", default=False, kind=bool)]


def declared_params(effects: Sequence[ModuleType] = EFFECTS) -> dict[str, Param]:
    """All keys of the vehicle file of the registry ``effects``, by parameter name."""
    params: dict[str, Param] = {}
    for p in [p for m in effects for p in m.PARAMS] + switch_params(effects):
        if p.name in params:
            raise ValueError(f"parameter {p.name!r} declared twice")
        params[p.name] = p
    return params


def declared_checks(effects: Sequence[ModuleType] = EFFECTS) -> list:
    """The effects' cross-checks, in registry order (the tyre check runs in :func:`load`)."""
    return [m.check for m in effects if hasattr(m, "check") and m is not tyres]


def load(path: str | Path | None = None,
         effects: Sequence[ModuleType] = EFFECTS) -> VehicleSpec:
    """Read and validate a vehicle file, including its tyre file.

    Parameters
    ----------
    path : str or Path, optional
        The vehicle file (the default car if omitted).
    effects : sequence of modules
        The registry whose ``PARAMS`` the file is checked against (default :data:`EFFECTS`).
    """
    spec = load_vehicle(path, declared_params(effects), checks=())
    overrides = spec.tyre_overrides

    def tyre_check(values: dict, where: str) -> None:
        tyres.check(values, where, overrides)
    spec.checks = (tyre_check, *declared_checks(effects))   # the tyre first: it gives the radius
    for check in spec.checks:
        check(spec.values, f"vehicle file '{spec.path}'")
    spec.warnings = spec.warnings + tyres.tyre_warnings(spec.values, overrides)
    return spec


def assemble(spec: VehicleSpec, name: str = "vehicle",
             effects: Sequence[ModuleType] = EFFECTS, candidates: bool = False) -> Context:
    """Apply and finalize every effect of ``effects`` on a new :class:`Context`.

    Parameters
    ----------
    spec : VehicleSpec
        The validated vehicle (:func:`load` with the same ``effects``).
    name : str
        Name of the model.
    effects : sequence of modules
        The registry, applied in order (default :data:`EFFECTS`).
    candidates : bool
        True for the candidate build: every candidate's term is in the model, its magnitude a
        parameter even at its null value (:meth:`Context.magnitude`).  Use
        :func:`vehicle.candidates.build_candidate_model`, which also switches on the structure
        the candidates need.

    Returns
    -------
    Context
        With the model's builder ``ctx.b`` and the record of who read and provided what.

    Raises
    ------
    ModelError
        If an effect reads a quantity no earlier effect provides, or reads or provides other
        quantities than its ``READS``/``PROVIDES`` declare (``vehicle/context.py``).
    """
    decls = declarations(effects)
    values = dict(spec.values)
    if values.get("tyre_radius") is None:
        tyres.check(values, "vehicle", spec.tyre_overrides)
    values["_tyre_model"] = MagicFormula(read_tir(values["tyre_file"], spec.tyre_overrides))
    enabled = {p.name: values[p.name] for p in switch_params(effects)}
    units = {k: p.unit for k, p in spec.params.items()}
    ctx = Context(ModelBuilder(name), values, units, enabled, candidates)
    for effect, decl in zip(effects, decls):
        with ctx.running(decl, "apply"):
            effect.apply(ctx)
    for effect, decl in zip(effects, decls):
        if hasattr(effect, "finalize"):
            with ctx.running(decl, "finalize"):
                effect.finalize(ctx)
    ctx.b.meta.update(vehicle_sha256=spec.sha256, car_width=values["width"],
                      tyre_radius=values["tyre_radius"])
    return ctx


def build_vehicle(spec: VehicleSpec, name: str = "vehicle",
                  effects: Sequence[ModuleType] = EFFECTS) -> Model:
    """The time-domain vehicle model of ``spec`` (states, controls, algebraics by name).

    ``effects`` is the registry (default :data:`EFFECTS`); a :class:`ocp.errors.ModelError`
    if the effects' declarations are wrong (:func:`assemble`).  The candidate build, in which
    every candidate effect of :func:`vehicle.candidates.catalogue` is present with its
    magnitude a parameter, is :func:`vehicle.candidates.build_candidate_model`.
    """
    return assemble(spec, name, effects).b.build()


def build_spatial(spec: VehicleSpec, effects: Sequence[ModuleType] = EFFECTS) -> Model:
    """The vehicle model with distance along the reference line as independent variable."""
    return to_spatial(build_vehicle(spec, effects=effects), n_scale=1.0, t_scale=5.0)
