"""Which manoeuvre would tell two look-alike candidate effects apart: computed, not looked up.

Two candidates are look-alikes on a set of logs when both refits explain them equally well
(:func:`mintime.fit.ranking.verdict`).  To tell them apart the user needs a log on which the two
fitted cars -- the file's car with candidate A at its fitted magnitude, and with candidate B at
its -- behave differently.  For each standard manoeuvre (:data:`MANOEUVRES`, driven by the
closed-loop drivers of :mod:`mintime.events.manoeuvres`, no OCP) both cars are simulated without
noise
and the *separation* is the chi^2 by which one log of that manoeuvre would tell them apart:
the sum over the log channels and the samples at the fit's mesh rate of
``((run_A - run_B) / sigma)^2``, with the sensor noise of :data:`mintime.fit.synth.NOISE`.  Above
the critical value of the candidate test the manoeuvre separates them; the one with the
largest separation is named (e.g. "a coast-down from 25 m/s to 5 m/s").
"""

from __future__ import annotations

import numpy as np

from ocp.errors import InputError, MintimeError
from mintime.fit.synth import NOISE, RATE, model_run
from vehicle.parameters import VehicleSpec

# The standard manoeuvres tried, as (manoeuvre, options): a second circle radius is what tells
# grip that grows with speed (downforce) from grip that does not (friction).
MANOEUVRES: tuple[tuple[str, dict], ...] = (
    ("coastdown", {}),
    ("braking", {}),
    ("step_steer", {}),
    ("steady_circle", {"radius": 15.0, "ramp": 0.3}),
    ("steady_circle", {"radius": 40.0, "ramp": 0.3, "speed": 10.0}),
)


def _run(spec: VehicleSpec, manoeuvre: str, opts: dict) -> dict | None:
    """Noise-free run of ``manoeuvre`` for ``spec`` (None if the car cannot drive it)."""

    try:
        return model_run(spec, manoeuvre, **opts)
    except MintimeError:
        return None


def separation(a: dict, b: dict, mesh_rate: float = 25.0) -> float:
    """chi^2 by which a log of one run would tell it from the other: the squared difference of
    every log channel over the noise, at ``mesh_rate`` (the fit's nodes), over the common
    time span."""

    n = min(len(a["time"]), len(b["time"]))
    k = max(1, int(round(RATE / mesh_rate)))
    return float(sum(np.sum(((a[c][:n:k] - b[c][:n:k]) / s) ** 2) for c, s in NOISE.items()
                     if c in a and c in b))


def separating_manoeuvres(spec: VehicleSpec, changes_a: dict, changes_b: dict,
                          manoeuvres=None, mesh_rate: float = 25.0) -> list[dict]:
    """The separation of the cars ``spec + changes_a`` and ``spec + changes_b`` on each
    manoeuvre (default :data:`MANOEUVRES`), largest first: ``{manoeuvre, options,
    description, separation}`` (a manoeuvre one of the cars cannot drive is left out).

    Raises
    ------
    InputError
        If neither car can drive any of the manoeuvres.
    """
    car_a, car_b = spec.with_values(**changes_a), spec.with_values(**changes_b)
    out = []
    for name, opts in (MANOEUVRES if manoeuvres is None else manoeuvres):
        ra, rb = _run(car_a, name, opts), _run(car_b, name, opts)
        if ra is None or rb is None:
            continue
        out.append({"manoeuvre": name, "options": ra["_options"],
                    "description": ra["_description"], "separation": separation(ra, rb,
                                                                                mesh_rate)})
    if not out:
        raise InputError("none of the standard manoeuvres could be driven by the two fitted "
                         "cars; no separating manoeuvre can be named")
    return sorted(out, key=lambda r: -r["separation"])
