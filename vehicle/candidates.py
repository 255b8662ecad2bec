"""Candidate physical effects: the effects a fit of the model to measured logs may free.

A *candidate* is a physical effect whose magnitude is one CasADi parameter of the vehicle model
(``cla`` for downforce, ``rolling_resistance_coefficient`` for rolling resistance, ...).  At its
*null* value the effect is absent and the model is exactly the model without it; any other value
switches it on.  So one build -- the *candidate build*, :func:`build_candidate_model` -- and one
compiled library serve the base fit and every candidate: freeing a candidate changes a
parameter's value, never the model's structure (issue 8, "The candidates").

Each effect module declares its candidates next to its ``PARAMS``::

    CANDIDATES = [Candidate("rolling_resistance", "rolling_resistance_coefficient", null=0.0,
                            lo=0.0, hi=0.05, realistic=0.015, unit="-", doc="...")]

and :func:`catalogue` collects them from the registry, so a user's new effect module (one file,
one line in ``vehicle.model.EFFECTS``) is in the catalogue with no other change.

Two kinds:

* ``missing`` (``null`` is a number): the user's file may lack the effect (its value at ``null``
  or its ``[effects]`` switch off); the fit finds it as a deviation from the null value.
* ``wrong`` (``null`` is None): the effect has no absent value (brake balance); the fit finds
  it as a deviation from the file's value.

A *threshold* candidate (``threshold`` given: the electrical power limit) acts only where an
operating quantity passes its magnitude; at a magnitude beyond every operating point (its null:
"no limit") the derivative of chi^2 is zero, so the score test cannot see it however large the
effect.  ``threshold`` maps a log's channels to that quantity, from which
:mod:`mintime.fit.thresholds` takes the values of a non-local test (a profile of chi^2 over the
threshold at the logged percentiles).

Both are found the same way, as a deviation from the value the candidate build holds
(:func:`candidate_spec`).  ``needs`` names the ``[effects]`` switches whose structure the
candidate needs in the model (``compliance``: the algebraic deflections); the candidate build
switches on the needs of every candidate and, where the file had a need switched off, puts the
candidates needing it at their null value, so that the candidate build equals the file's
ordinary build.  A candidate with ``own_build`` (tyre relaxation: it adds states) is left out of
the shared candidate build and gets its own (``build_candidate_model(spec, own=(name,))``).
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any, Sequence

from ocp.errors import InputError, ModelError
from ocp.model import Model
from vehicle.context import suggest
from vehicle.declarations import Candidate
from vehicle.model import EFFECTS, switch_params, assemble, declared_params
from vehicle.parameters import VehicleSpec

__all__ = ["catalogue", "find", "candidate_spec", "build_candidate_model",
           "changes", "hidden_value", "in_model"]


def _registry(effects: Sequence[ModuleType] | None) -> Sequence[ModuleType]:
    if effects is None:
        return EFFECTS
    return effects


def _check(c: Any, effect: str, params: dict, switches: set[str]) -> None:
    """Raise ModelError if candidate ``c`` of ``effect`` is malformed."""
    where = f"effect {effect!r}: candidate {getattr(c, 'name', c)!r}"
    if not isinstance(c, Candidate):
        raise ModelError(f"effect {effect!r}: CANDIDATES holds {c!r}; it must be a list of "
                         "vehicle.candidates.Candidate")
    p = params.get(c.parameter)
    if p is None or p.kind is not float:
        raise ModelError(f"{where} has parameter {c.parameter!r}, which is no numeric key of "
                         f"the vehicle file{suggest(c.parameter, params)}")
    numbers = [c.lo, c.hi, c.realistic] + ([] if c.null is None else [c.null])
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in numbers):
        raise ModelError(f"{where}: null, lo, hi and realistic must be finite numbers")
    if not c.lo < c.hi or not c.lo <= c.realistic <= c.hi:
        raise ModelError(f"{where}: needs lo < hi and realistic in [lo, hi], got lo={c.lo:g}, "
                         f"hi={c.hi:g}, realistic={c.realistic:g}")
    if c.null is not None and c.realistic == c.null:
        raise ModelError(f"{where}: realistic = null = {c.null:g}; a realistic magnitude "
                         "switches the effect on")
    if not all(isinstance(m, tuple) and len(m) == 2 and isinstance(m[0], str) and
               isinstance(m[1], dict) for m in c.shown_by):
        raise ModelError(f"{where}: shown_by must be a tuple of (manoeuvre name, options dict)")
    unknown = [n for n in c.needs if n not in switches]
    if unknown:
        raise ModelError(f"{where} needs {unknown[0]!r}, which is no [effects] switch"
                         f"{suggest(unknown[0], switches)}")


def catalogue(effects: Sequence[ModuleType] | None = None) -> list[Candidate]:
    """Every candidate the effect modules of ``effects`` declare (``CANDIDATES``), in order.

    Parameters
    ----------
    effects : sequence of modules, optional
        The registry (default ``vehicle.model.EFFECTS``).

    Raises
    ------
    ModelError
        If a candidate is not a :class:`Candidate`, names a parameter that is no numeric key of
        the registry, a need that is no ``[effects]`` switch, has an empty range or a
        realistic value outside it, or two candidates share a name or a parameter.
    """
    effects = _registry(effects)
    params = declared_params(effects)
    switches = {p.name for p in switch_params(effects)}
    out: list[Candidate] = []
    for module in effects:
        for c in getattr(module, "CANDIDATES", ()):
            _check(c, getattr(module, "NAME", module.__name__), params, switches)
            for other in out:
                if other.name == c.name or other.parameter == c.parameter:
                    raise ModelError(f"candidates {other.name!r} and {c.name!r} share a name "
                                     "or a parameter; each candidate has its own")
            out.append(c)
    return out


def find(name: str, effects: Sequence[ModuleType] | None = None) -> Candidate:
    """The candidate ``name`` of the catalogue (InputError with the close matches if none)."""
    cands = {c.name: c for c in catalogue(effects)}
    if name not in cands:
        raise InputError(f"no candidate effect {name!r}{suggest(name, cands)}; candidates: "
                         f"{', '.join(cands)}")
    return cands[name]


def _shared(spec: VehicleSpec, own: Sequence[str],
            effects: Sequence[ModuleType] | None) -> tuple[list[Candidate], list[Candidate]]:
    """(all candidates, those whose structure the build holds: shared ones plus ``own``)."""
    cands = catalogue(effects)
    chosen = [c for c in cands if not c.own_build] + [find(n, effects) for n in own]
    return cands, list(dict.fromkeys(chosen))


def _switch_on(spec: VehicleSpec, needs: set[str], cands: Sequence[Candidate],
               keep: Candidate | None = None) -> dict[str, Any]:
    """Changes that switch ``needs`` on, with the candidates needing a switch the file had off
    put at their absent value (except ``keep``)."""
    out: dict[str, Any] = {}
    for need in sorted(needs):
        if spec[need]:
            continue
        out[need] = True
        for c in cands:
            if need in c.needs and c is not keep and c.absent is not None:
                out[c.parameter] = c.absent
    return out


def candidate_spec(spec: VehicleSpec, own: Sequence[str] = (),
                   effects: Sequence[ModuleType] | None = None) -> VehicleSpec:
    """The vehicle of the candidate build: every need switched on, magnitudes as in the file.

    A candidate whose need the file has switched off holds its absent value (aero off:
    ``cla = cda = 0``; compliance off: both compliance scales 0), so the candidate build
    equals the file's ordinary build numerically.

    Parameters
    ----------
    spec : VehicleSpec
        The user's vehicle.
    own : sequence of str
        Names of ``own_build`` candidates whose structure is added (tyre relaxation).
    effects : sequence of modules, optional
        The registry (default ``vehicle.model.EFFECTS``).
    """
    cands, chosen = _shared(spec, own, effects)
    return spec.with_values(**_switch_on(spec, {n for c in chosen for n in c.needs}, cands))


def build_candidate_model(spec: VehicleSpec, own: Sequence[str] = (), name: str = "vehicle",
                          effects: Sequence[ModuleType] | None = None) -> Model:
    """The candidate build: one model in which every candidate is a parameter.

    The structure of :func:`candidate_spec`, assembled with ``candidates=True`` (every effect
    keeps its candidates' terms even at their null value, see
    :meth:`vehicle.context.Context.magnitude`).  ``model.meta['candidates']`` gives each
    candidate in the model and the value it holds.

    Parameters
    ----------
    spec : VehicleSpec
        The user's vehicle (validated with the same ``effects``).
    own : sequence of str
        ``own_build`` candidates to add (e.g. ``("relaxation_lateral",)``).
    name : str
        Name of the model.
    effects : sequence of modules, optional
        The registry (default ``vehicle.model.EFFECTS``).
    """
    effects = _registry(effects)
    cspec = candidate_spec(spec, own, effects)
    model = assemble(cspec, name, effects, candidates=True).b.build()
    present = set(model.names("parameters"))
    model.meta["candidates"] = {c.name: cspec[c.parameter] for c in catalogue(effects)
                                if c.parameter in present}
    return model


def hidden_value(spec: VehicleSpec, candidate: Candidate) -> float:
    """The magnitude a proof hides in a synthetic log: ``realistic``, or, where the file (as the
    candidate build holds it) already has that value, a quarter of the range above it (capped
    at ``hi``) -- so the hidden car always differs from the file."""
    held = candidate_spec(spec, (candidate.name,) if candidate.own_build else ())[
        candidate.parameter]
    if math.isclose(candidate.realistic, held, rel_tol=1e-9, abs_tol=1e-12):
        return min(held + 0.25 * (candidate.hi - candidate.lo), candidate.hi)
    return candidate.realistic


def in_model(model: Model, effects: Sequence[ModuleType] | None = None) -> list[Candidate]:
    """The candidates whose parameter ``model`` has (an ordinary build of a file that lacks a
    candidate's structure does not have it; the candidate build switches every need on, so
    only ``own_build`` candidates not asked for and the camber gains with ``kinematics`` on --
    camber from the hardpoints -- are not there)."""
    present = set(model.names("parameters"))
    return [c for c in catalogue(effects) if c.parameter in present]


def changes(spec: VehicleSpec, candidate: Candidate | str, value: float,
            effects: Sequence[ModuleType] | None = None) -> dict[str, Any]:
    """The vehicle-file changes that put ``candidate`` at ``value`` in an ordinary build.

    ``spec.with_values(**changes(spec, c, v))`` built ordinarily equals the candidate build
    with ``c`` at ``v``: the candidate's needs are switched on, and the other candidates that
    need a switch the file had off are put at their absent value (adding link compliance to a
    rigid car leaves the steering shaft rigid).  This is what a fit writes into the user's file.

    Raises
    ------
    InputError
        If ``value`` is outside the vehicle file's range of the parameter.
    """
    effects = _registry(effects)
    c = find(candidate, effects) if isinstance(candidate, str) else candidate
    out = _switch_on(spec, set(c.needs), catalogue(effects), keep=c)
    out[c.parameter] = float(value)
    spec.with_values(**out)                  # validates: InputError naming the key
    return out
