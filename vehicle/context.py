"""What the physical effects share while the vehicle model is assembled, and their contract.

Each effect module (``vehicle/chassis.py``, ``vehicle/aero.py``, ...) exposes ``NAME``, ``PARAMS``
(its keys in the vehicle file), ``READS`` and ``PROVIDES`` (the quantities it reads and publishes),
``apply(ctx)`` and optionally ``FINALIZE_READS``, ``finalize(ctx)`` and ``check(values, where)``.
``apply`` runs in registry order (``vehicle/model.py``): an effect reads the quantities of the
effects before it with :meth:`Context.get`, publishes its own with :meth:`Context.put` (an output
channel too) or :meth:`Context.provide`, and adds forces, moments and wheel torques to the
accumulators.  ``finalize`` runs after every ``apply``, so equations that need every contribution
(Newton's law for the body, the wheels' spin) are written there; it may read any quantity it
declares in ``FINALIZE_READS`` and its own ``PROVIDES``.

The declarations are checked twice, and every failure is a :class:`ocp.errors.ModelError`
naming the effect and the quantity: before anything is applied, :func:`declarations` checks that
each name in ``READS`` is provided by an earlier effect (``FINALIZE_READS``: by any effect), with
the close matches of a misspelt name; while an effect runs, the :class:`Context` knows which one
it is and refuses a read or a provide it did not declare, and after its ``apply`` a declared
quantity it did not provide.  An effect switched off still provides its quantities, with their
explicit absent value (compliance off: ``delta_sw_twist = 0``); no reader assumes a default.
Names may hold the placeholders ``{w}`` (the wheels ``fl, fr, rl, rr``) and ``{axle}``
(``front, rear``).  A name beginning with ``_`` is private to the effect that provides it
(undeclared, and only that effect may read it).
"""

from __future__ import annotations

import difflib
import itertools
from contextlib import contextmanager
from dataclasses import dataclass, field
from math import inf
from string import Formatter
from types import ModuleType
from typing import Any, Iterable, Iterator, Sequence

import casadi as ca

from ocp.errors import ModelError
from ocp.model import ModelBuilder

WHEELS = ("fl", "fr", "rl", "rr")
FRONT, REAR = ("fl", "fr"), ("rl", "rr")
LEFT = ("fl", "rl")
AXLES = ("front", "rear")
PLACEHOLDERS = {"w": WHEELS, "axle": AXLES}
G = 9.81  # m/s^2, standard gravity (ISO 80000-3 value 9.80665 rounded as in the course notes)


def smooth_max(a, b, eps: float):
    """max(a, b) smoothed over a width ``eps`` (same unit as a, b): exact for |a - b| >> eps."""
    return 0.5 * (a + b + ca.sqrt((a - b) ** 2 + eps**2))


def smooth_min(a, b, eps: float):
    """min(a, b) smoothed over a width ``eps``."""
    return 0.5 * (a + b - ca.sqrt((a - b) ** 2 + eps**2))


def suggest(name: str, names: Iterable[str]) -> str:
    """``"; did you mean 'a' or 'b'?"`` with the close matches of ``name`` (difflib), or ``""``."""
    close = [repr(n) for n in difflib.get_close_matches(name, sorted(set(names)), n=3)]
    if not close:
        return ""
    if len(close) > 1:
        close = [", ".join(close[:-1]) + " or " + close[-1]]
    return f"; did you mean {close[0]}?"


@dataclass(frozen=True)
class Declaration:
    """The quantities one effect reads and provides, placeholders expanded.

    Parameters
    ----------
    effect : str
        The effect's ``NAME``.
    reads : tuple of str
        ``READS``: read in ``apply``, provided by an earlier effect.
    finalize_reads : tuple of str
        ``FINALIZE_READS``: read in ``finalize``, provided by any effect.
    provides : tuple of str
        ``PROVIDES``: published in ``apply``, whether the effect is switched on or off.
    """

    effect: str
    reads: tuple[str, ...]
    finalize_reads: tuple[str, ...]
    provides: tuple[str, ...]


def expand(names: Sequence[str], effect: str, attr: str) -> tuple[str, ...]:
    """The names of ``attr`` (``READS``, ...) of ``effect`` with ``{w}`` and ``{axle}`` expanded.

    Raises
    ------
    ModelError
        If ``names`` is not a sequence of strings, or a name is private or has an unknown
        placeholder.
    """
    if isinstance(names, str) or not all(isinstance(n, str) for n in names):
        raise ModelError(f"effect {effect!r}: {attr} must be a tuple of quantity names (str), "
                         f"got {names!r}")
    out: list[str] = []
    for name in names:
        try:
            fields = [f for _, f, _, _ in Formatter().parse(name) if f is not None]
        except ValueError:              # an unmatched brace
            fields = [""]
        unknown = [f for f in fields if f not in PLACEHOLDERS]
        if unknown or name.startswith("_") or not name:
            raise ModelError(f"effect {effect!r}: {attr} names {name!r}; a quantity name is "
                             "not empty, does not begin with '_' (private) and has only the "
                             "placeholders {w} (wheels) and {axle} (front, rear)")
        keys = list(dict.fromkeys(fields))
        for combo in itertools.product(*(PLACEHOLDERS[k] for k in keys)):
            out.append(name.format(**dict(zip(keys, combo))))
    return tuple(dict.fromkeys(out))


def declaration(module: ModuleType) -> Declaration:
    """The expanded declaration of one effect module (``ModelError`` if READS/PROVIDES miss)."""
    effect = getattr(module, "NAME", module.__name__)
    for attr in ("READS", "PROVIDES"):
        if not hasattr(module, attr):
            raise ModelError(f"effect {effect!r} has no {attr}; every effect module declares "
                             "READS and PROVIDES, tuples of the quantity names it reads and "
                             "provides (empty if none)")
    return Declaration(effect, expand(module.READS, effect, "READS"),
                       expand(getattr(module, "FINALIZE_READS", ()), effect, "FINALIZE_READS"),
                       expand(module.PROVIDES, effect, "PROVIDES"))


def _providers(decls: Sequence[Declaration]) -> dict[str, str]:
    """Quantity name -> the effect that declares it in PROVIDES (each name exactly once)."""
    provider: dict[str, str] = {}
    for d in decls:
        for name in d.provides:
            if name in provider:
                raise ModelError(f"quantity {name!r} is declared in PROVIDES of both effect "
                                 f"{provider[name]!r} and effect {d.effect!r}; one effect "
                                 "owns each quantity")
            provider[name] = d.effect
    return provider


def declarations(effects: Sequence[ModuleType]) -> list[Declaration]:
    """Check the declarations of a registry, in order; return them expanded.

    Every name of an effect's ``READS`` must be provided by an effect before it (or by itself),
    every name of ``FINALIZE_READS`` by any effect.

    Raises
    ------
    ModelError
        Naming the effect, the quantity and the close matches among all provided names.
    """
    decls = [declaration(m) for m in effects]
    names = [d.effect for d in decls]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise ModelError(f"effect name {twice[0]!r} is registered twice; each effect has its "
                         "own NAME")
    provider = _providers(decls)
    seen: set[str] = set()
    for d in decls:
        for name in d.reads:
            if name in seen or name in d.provides:
                continue
            if name in provider:
                raise ModelError(
                    f"effect {d.effect!r} reads {name!r} (READS), which effect "
                    f"{provider[name]!r} provides only later in the registry; register "
                    f"{d.effect!r} after {provider[name]!r}, or read it in finalize "
                    "(FINALIZE_READS)")
            raise ModelError(f"effect {d.effect!r} reads {name!r} (READS), which no effect "
                             f"provides{suggest(name, provider)}")
        seen.update(d.provides)
    for d in decls:
        for name in d.finalize_reads:
            if name not in provider:
                raise ModelError(f"effect {d.effect!r} reads {name!r} (FINALIZE_READS), which "
                                 f"no effect provides{suggest(name, provider)}")
    return decls


@dataclass
class _Run:
    """The effect running now: its declaration, the phase, what it read."""

    decl: Declaration
    phase: str
    reads: set[str] = field(default_factory=set)

    def readable(self) -> tuple[str, ...]:
        """Names this run may read: its phase's declared reads and its own provides."""
        own = self.decl.reads if self.phase == "apply" else self.decl.finalize_reads
        return own + self.decl.provides

    @property
    def attr(self) -> str:
        return "READS" if self.phase == "apply" else "FINALIZE_READS"


class Context:
    """The model under construction: the builder, parameter symbols, quantities, accumulators.

    Parameters
    ----------
    builder : ModelBuilder
        Receives the declared variables and equations.
    values : dict
        Validated vehicle values by parameter name (floats become CasADi parameters).
    units : dict
        SI unit of every parameter, by name.
    enabled : dict
        Effect name -> bool.
    candidates : bool
        True in the candidate build (``vehicle.candidates``): :meth:`magnitude` keeps every
        candidate's term, even at its null value.

    Notes
    -----
    Quantities are reached only through :meth:`get`, :meth:`put`, :meth:`provide` and
    :meth:`state`; while an effect runs (:meth:`running`) each of them is checked against its
    declaration and recorded in :attr:`reads` and :attr:`provider`.
    """

    def __init__(self, builder: ModelBuilder, values: dict[str, Any], units: dict[str, str],
                 enabled: dict[str, bool], candidates: bool = False):
        self.b = builder
        self.candidates = candidates
        self.values = values
        self.enabled = enabled
        self._units = units
        self._p: dict[str, ca.SX] = {}
        self._q: dict[str, Any] = {}
        self._run: _Run | None = None
        self.provider: dict[str, str] = {}          # quantity -> effect that provided it
        self.reads: dict[str, set[str]] = {}        # effect -> quantities it read
        self.force_x: list = []
        self.force_y: list = []
        self.moment_z: list = []
        self.wheel_torque: dict[str, list] = {w: [] for w in WHEELS}
        self.wheel_inertia: dict[str, Any] = {}

    def p(self, name: str, scale: float | None = None) -> ca.SX:
        """The CasADi parameter ``name`` (declared on first use with the file's value, scaled
        by ``scale`` or by that value)."""
        if name not in self._p:
            value = float(self.values[name])
            self._p[name] = self.b.parameter(name, self._units.get(name, "-"), value, scale)
        return self._p[name]

    def magnitude(self, name: str, identity: float) -> ca.SX | None:
        """The parameter ``name`` of a candidate's term, or None where the term is left out.

        ``identity`` is the value at which the term leaves the equations as they are without
        it (a coefficient 0, a scale 1).  In the candidate build (``candidates=True``) the
        parameter is always there, so that a fit can move it from any value; in an ordinary
        build only when the file's value differs from ``identity``, so that a file without the
        effect builds exactly the model it built before the candidate existed (same structure,
        same compiled code).  The caller writes its term only when the result is not None.
        """
        if self.candidates or float(self.values[name]) != identity:
            return self.p(name)
        return None

    def v(self, name: str) -> Any:
        """The plain value of a vehicle key (for structure: strings, bools, bounds)."""
        return self.values[name]

    @contextmanager
    def running(self, decl: Declaration, phase: str) -> Iterator[None]:
        """Run one effect's ``apply`` or ``finalize`` (``phase``) under its declaration.

        After ``apply``, every name of ``decl.provides`` must have been provided.
        """
        if phase not in ("apply", "finalize"):
            raise ValueError(f"phase must be 'apply' or 'finalize', got {phase!r}")
        if self._run is not None:
            raise ModelError(f"effect {decl.effect!r} started inside effect "
                             f"{self._run.decl.effect!r}; effects run one after another")
        self._run = _Run(decl, phase)
        try:
            yield
        finally:
            run, self._run = self._run, None
        self.reads.setdefault(decl.effect, set()).update(run.reads)
        missing = [n for n in decl.provides if self.provider.get(n) != decl.effect]
        if phase == "apply" and missing:
            them = "it" if len(missing) == 1 else "them"
            raise ModelError(f"effect {decl.effect!r} declares {', '.join(map(repr, missing))} "
                             f"in PROVIDES but did not provide {them} in apply; an effect "
                             "provides every declared quantity, with its absent value (e.g. 0) "
                             "when it is switched off")

    def _who(self) -> str:
        return f"effect {self._run.decl.effect!r}" if self._run else "a caller outside the effects"

    def provide(self, name: str, value: Any) -> Any:
        """Publish quantity ``name`` for later effects (no output channel); returns ``value``."""
        run = self._run
        if run is not None and run.phase == "finalize":
            raise ModelError(f"{self._who()} provides {name!r} in finalize; quantities are "
                             "provided in apply (every apply has run before any finalize)")
        if run is not None and not name.startswith("_") and name not in run.decl.provides:
            raise ModelError(f"{self._who()} provides {name!r} without declaring it in "
                             f"PROVIDES{suggest(name, run.decl.provides)}")
        if name in self._q:
            raise ModelError(f"{self._who()} provides {name!r}, already provided by effect "
                             f"{self.provider[name]!r}")
        self._q[name] = value
        self.provider[name] = run.decl.effect if run else ""
        return value

    def put(self, name: str, expr, unit: str, doc: str = "", output: bool = True):
        """Publish quantity ``name`` for later effects and (``output``) as an output channel."""
        self.provide(name, expr)
        if output:
            self.b.output(name, expr, unit, doc)
        return expr

    def get(self, name: str) -> Any:
        """A quantity provided by an earlier effect (or by the running effect itself).

        Raises
        ------
        ModelError
            If the running effect does not declare ``name`` (``READS`` in apply,
            ``FINALIZE_READS`` in finalize, or its own ``PROVIDES``), if ``name`` is another
            effect's private quantity, or if nothing has provided it.
        """
        run = self._run
        if run is not None:
            self._check_read(run, name)
            run.reads.add(name)
        if name not in self._q:
            raise ModelError(f"{self._who()} reads {name!r}, which no earlier effect "
                             f"provides{suggest(name, self._q)}")
        return self._q[name]

    def _check_read(self, run: _Run, name: str) -> None:
        effect = run.decl.effect
        if name.startswith("_"):
            owner = self.provider.get(name, effect)
            if owner != effect:
                raise ModelError(f"effect {effect!r} reads {name!r}, a private quantity of "
                                 f"effect {owner!r}; declare a public one in its PROVIDES")
        elif name not in run.readable():
            raise ModelError(f"effect {effect!r} reads {name!r} in {run.phase} without "
                             f"declaring it in {run.attr}{suggest(name, run.readable())}")

    def on(self, effect: str) -> bool:
        """Whether the optional effect is switched on in the vehicle file."""
        return self.enabled.get(effect, True)

    def state(self, name: str, unit: str, scale: float, lb: float = -inf, ub: float = inf,
              doc: str = "") -> ca.SX:
        """Declare a state and provide it as a quantity."""
        return self.provide(name, self.b.state(name, unit, scale, lb, ub, doc))
