"""What a physical effect module declares: the keys of the vehicle file it reads
(:class:`Param`), the candidate effects whose magnitude a fit may free (:class:`Candidate`) and
the manoeuvres whose logs show them.

A leaf: the effect modules import these, :mod:`vehicle.model` assembles the effects,
:mod:`vehicle.parameters` loads a file against the ``Param`` declarations and
:mod:`vehicle.candidates` collects the ``Candidate`` declarations into the catalogue.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

REQUIRED = object()


@dataclass(frozen=True)
class Param:
    """Declaration of one key of the vehicle file.

    Parameters
    ----------
    section, name : str
        TOML table and key; ``name`` is also the CasADi parameter's name, unique over all sections.
    unit : str
        SI unit of the value (``'-'`` if dimensionless).
    doc : str
        What the value is, for error messages and the documentation.
    default : object
        Value used when the key is absent; :data:`REQUIRED` if it must be given.
    lo, hi : float or None
        Allowed range; ``lo_open``/``hi_open`` make the bound strict.
    kind : type
        ``float`` (also a CasADi parameter), ``str``, ``bool`` or ``list`` (a point: three
        numbers, e.g. a suspension hardpoint [m]).
    choices : tuple of str
        Allowed values of a ``str`` key.
    """

    section: str
    name: str
    unit: str
    doc: str
    default: Any = REQUIRED
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    kind: type = float
    choices: tuple[str, ...] = ()
    file_key: str = ""

    @property
    def table_key(self) -> str:
        """The key inside its table (``file_key`` if given, else ``name``)."""
        return self.file_key or self.name

    @property
    def key(self) -> str:
        """Dotted key as written in error messages (``chassis.mass``)."""
        return f"{self.section}.{self.table_key}"

    def allowed(self) -> str:
        """Human description of the allowed values."""
        if self.kind is str:
            return "one of " + ", ".join(repr(c) for c in self.choices) if self.choices else "a string"
        if self.kind is bool:
            return "true or false"
        if self.kind is list:
            return f"a point [x, y, z] of three numbers [{self.unit}]"
        lo = "" if self.lo is None else f"{'>' if self.lo_open else '>='} {self.lo:g}"
        hi = "" if self.hi is None else f"{'<' if self.hi_open else '<='} {self.hi:g}"
        rng = " and ".join(r for r in (lo, hi) if r)
        return f"a number {rng} [{self.unit}]" if rng else f"a number [{self.unit}]"


# Manoeuvres that show effects (``Candidate.shown_by``): short, so that proving every candidate
# on its own logs stays affordable in CI (seconds of log each, 100 Hz).
ACCELERATION = ("acceleration", {})                 # the minimum-time 75 m run
COASTDOWN = ("coastdown", {"speed": 24.0, "end_speed": 10.0})
BRAKING = ("braking", {"speed": 20.0})              # 400 N on the pedal: below the grip limit
# 700 N: at the grip limit with 15 % less friction, not past it (a locking wheel's speed then
# needs a finer mesh than the default 25 Hz: wheel_speed_fl 1.22 sigma after the refit at 1000 N)
HARD_BRAKING = ("braking", {"speed": 20.0, "pedal_force": 700.0, "pedal_rate": 5000.0})
# 1000 N in 0.2 s: fast into the slip peak, where the tyre's longitudinal lag shows
PANIC_BRAKING = ("braking", {"speed": 20.0, "pedal_force": 1000.0, "pedal_rate": 5000.0})
STEADY_CIRCLE = ("steady_circle", {"radius": 15.0, "ramp": 1.0})   # 8 m/s to the limit
BIG_STEP_STEER = ("step_steer", {"duration": 4.0, "steer": 0.25, "speed": 18.0})
FAST_STEP_STEER = ("step_steer", {"duration": 3.0, "steer": 0.15, "rise_time": 0.05})


@dataclass(frozen=True)
class Candidate:
    """A physical effect whose magnitude is one parameter of the vehicle model.

    Parameters
    ----------
    name : str
        Short identifier (``downforce``, ``rolling_resistance``), unique in the catalogue.
    parameter : str
        The vehicle value (a float key of the vehicle file, hence the CasADi parameter's name)
        whose value is the magnitude.
    null : float or None
        The value at which the effect is absent: the model is then exactly the model without
        it.  None for a ``wrong``-only candidate, which has no absent value.
    lo, hi : float
        A realistic range for a fit of the magnitude.
    realistic : float
        A typical magnitude of a real car (for tests and synthetic logs); for a ``wrong``-only
        candidate a plausible value other than the default car's.
    unit : str
        SI unit of the magnitude.
    doc : str
        What the effect is, its source and how its null value is exact.
    needs : tuple of str
        ``[effects]`` switches the candidate's structure needs in the model.
    own_build : bool
        True if the needs change the model's states (tyre relaxation): the candidate is fitted
        in a build of its own, not in the shared candidate build.
    exact_null : bool
        False if the null value cannot be built exactly (a relaxation length of 0 in the state
        form); the candidate build then holds ``lo``, the nearest value that is well posed.
    threshold : callable, optional
        For a threshold effect: ``threshold(channels, spec)`` -> the operating quantity the
        magnitude limits (the candidate's unit), along a log of those channels (name -> array),
        or None if the log lacks a channel it needs.
    shown_by : tuple of (str, dict)
        Manoeuvres whose logs show the effect: ``(name, options)`` of :mod:`mintime.fit.synth`
        (the presets below).  With the effect hidden at :func:`hidden_value` in SYNTHETIC logs
        of these manoeuvres, it ranks first of the whole catalogue and is refitted within 15 %
        (``tests/test_hidden_effects.py`` checks this for every candidate that declares them).
    """

    name: str
    parameter: str
    null: float | None
    lo: float
    hi: float
    realistic: float
    unit: str
    doc: str
    needs: tuple[str, ...] = ()
    own_build: bool = False
    exact_null: bool = True
    shown_by: tuple[tuple[str, dict[str, float]], ...] = field(default=(), hash=False,
                                                              compare=False)
    threshold: Callable[[dict, Any], Any] | None = field(default=None, hash=False,
                                                         compare=False)

    @property
    def kind(self) -> str:
        """``'missing'`` (it has a null value) or ``'wrong'`` (found only as a deviation)."""
        return "wrong" if self.null is None else "missing"

    @property
    def absent(self) -> float | None:
        """The value the candidate build holds when the file lacks the effect: ``null``, or
        ``lo`` where the null value cannot be built exactly; None for a ``wrong`` candidate."""
        if self.null is None:
            return None
        return self.null if self.exact_null else self.lo
