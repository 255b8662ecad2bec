"""Synthetic logs: runs of the project's own vehicle model written as if logged, with noise.

The project ships no measured Formula Student logs (none are public).  To show and test the
comparison with measurements, it generates logs from its own model: the minimum-time run of an
event for a car (any vehicle value changed: the "hidden effect"), its optimal driver inputs
replayed through the time-domain model by the DAE integrator (IDAS, tolerance 1e-8) from the
event's start, sampled at 100 Hz, with white sensor noise and constant sensor offsets added.
With ``gyros`` the log also has roll and pitch rates: the central differences of the model's
(quasi-static) roll and pitch angles on the integrator's 200 Hz output grid.
Every such log says so in its header comment, and so does every output made from it.
The driven manoeuvres ``steady_circle``, ``coastdown``, ``step_steer``, ``braking`` and
``launch`` need no OCP: a driver model steers, throttles and brakes the same time-domain model
(:mod:`mintime.events.manoeuvres`; options ``--param``, :data:`mintime.events.manoeuvres.PARAMS`).

What real data brings, each hidden and recorded in the truth: constant sensor offsets; a mass
off by ``mass_error`` % (the car that drives is heavier than its file, a hidden override of
``mass``); timestamp jitter (:func:`jittered`: the logger's clock errs, white with a given std,
clipped so times keep increasing; the values are those of the true instants); and a car
*richer* than any vehicle file the fit can hold (:data:`EXTRAS`: the tyres' cornering or slip
stiffness scaled through the .tir scale factors LKY/LKX, which no candidate effect moves, or
the aligning moments or tyre relaxation switched on).  Not hidden but recorded: pedal
channels as a logger records them (``pedals``, :func:`pedal_channel`: noisy, clean -- a digital
pedal, exactly 0 released and 1 at full throttle -- or quantised to 8-bit / ADC steps).

Sensor noise (standard deviations, :data:`NOISE`): speed 0.05 m/s (optical/GPS speed sensor),
a_x and a_y 0.15 m/s^2 (a MEMS IMU on a vibrating chassis after the logger's anti-alias
filter), yaw, roll and pitch rates 0.005 rad/s (0.3 deg/s), steering wheel angle 0.002 rad (0.1 deg, encoder),
throttle 0.3 %, brake pedal force 5 N, wheel speeds 0.2 rad/s (hall sensors), position 0.05 m
(RTK GNSS), motor torque 1 N m (the inverter's estimate).  These are figures of the project's
choosing, typical of FS data loggers; they are not taken from a data sheet.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ocp.errors import InputError
from mintime.events import run as runner
from mintime.events import simulate as sim
from mintime.events.manoeuvres import DRIVEN, describe, drive
from mintime.events.simulate import NOTE, SOURCE
from mintime.files import write_atomically
from mintime.logs.write import write_log
from tracks.events import get_event
from vehicle.context import suggest
from vehicle.model import build_vehicle
from vehicle.parameters import VehicleSpec
from vehicle.tyre import read_tir

RATE = 100.0  # Hz
NOISE = {"speed": 0.05, "ax": 0.15, "ay": 0.15, "yaw_rate": 0.005,
         "steering_wheel_angle": 0.002, "throttle": 0.003, "brake_pedal_force": 5.0,
         **{f"wheel_speed_{w}": 0.2 for w in ("fl", "fr", "rl", "rr")},
         "x": 0.05, "y": 0.05, "motor_torque": 1.0, "roll_rate": 0.005, "pitch_rate": 0.005}
# Log channel <- model angle whose time derivative it is (the roll and pitch gyros).
RATES = {"roll_rate": "phi", "pitch_rate": "theta"}
OFFSETS = ("ax", "ay", "yaw_rate", "steering_wheel_angle")
# How the pedal channels are recorded (``pedals``): see :func:`pedal_channel`.
PEDALS = ("noisy", "clean", "quantised")
PEDAL_CHANNELS = ("throttle", "brake_pedal_force")
# Resolution of ``quantised`` pedals as (numerator, denominator) of one step [SI]: the
# throttle an 8-bit value (1/255: a CAN byte of the pedal position or torque request), the
# brake pedal force a 12-bit ADC over an 8 kN load cell's range (8190 N / 4095 = 2 N).
QUANTUM = {"throttle": (1.0, 255.0), "brake_pedal_force": (2.0, 1.0)}
PEDAL_RANGE = {"throttle": (0.0, 1.0), "brake_pedal_force": (0.0, np.inf)}
STOP_TOLERANCE = 1e-9   # SI: a pedal this close to a stop is at it (the integrator's round-off)
MIN_TIME = ("skidpad", "acceleration")
MANOEUVRES = MIN_TIME + DRIVEN
MASS_ERROR_MAX = 10.0   # %: largest --mass-error
JITTER_MAX = 0.002      # s: largest --jitter (a fifth of the 100 Hz sample time)
JITTER_CLIP = 0.45      # the timestamp error is clipped to +-0.45 samples: times stay increasing


@dataclass(frozen=True)
class Extra:
    """A way the car that drove differs from any vehicle file the fit can hold (``--model-extra``).

    ``tir`` names the .tir scale factor it sets (a ``scale`` on the file's value), or ``switch``
    the ``[effects]`` switch it turns on; ``default`` is the value when none is given.
    """

    doc: str
    tir: str | None = None
    switch: str | None = None
    default: float = 1.0
    lo: float = 0.5
    hi: float = 1.5


EXTRAS = {
    "cornering_stiffness": Extra("scale of the tyres' cornering stiffness, the .tir file's LKY "
                                 "(Pacejka 2012 §4.3.2 eq. 4.E25); no candidate moves it",
                                 tir="LKY", default=0.9),
    "slip_stiffness": Extra("scale of the tyres' longitudinal slip stiffness, the .tir file's "
                            "LKX (Pacejka 2012 eq. 4.E15); no candidate moves it", tir="LKX",
                            default=0.9),
    "aligning_moment": Extra("the tyres' aligning moments on ([effects] aligning_moment, Magic "
                             "Formula M_z); the fitted model usually has them off",
                             switch="aligning_moment"),
    "tyre_relaxation": Extra("first-order slip lags over the file's relaxation lengths "
                             "([effects] tyre_relaxation, Pacejka 2012 ch. 7)",
                             switch="tyre_relaxation"),
}


def model_run(spec: VehicleSpec, manoeuvre: str, intervals: int | None = None, *,
              gyros: bool = False, **params: float) -> dict:
    """The noise-free run: ``time`` [s] at :data:`RATE` and every log channel (SI); the roll and
    pitch gyros (:data:`RATES`) only with ``gyros`` (a fit with rate channels costs more: the
    default logs are those of the channels without them).

    ``skidpad`` and ``acceleration``: the minimum-time run replayed through the time-domain
    model (``intervals`` its mesh; no ``params``).  The driven manoeuvres of
    :mod:`mintime.events.manoeuvres`: ``params`` are their options.  ``_stopped`` says why a replay
    failed (None if it did not), ``_ended`` why a driven run ended (None: its duration),
    ``_options`` the options used and ``_description`` the run in words.
    """
    if manoeuvre not in MANOEUVRES:
        raise InputError(f"unknown manoeuvre {manoeuvre!r}; give one of {', '.join(MANOEUVRES)}")
    if manoeuvre in DRIVEN:
        ch, ended, opts, marks = drive(spec, manoeuvre, params)
        if ch["t"][-1] < 1.0:
            raise InputError(f"the {manoeuvre} run of this car ended after "
                             f"{ch['t'][-1]:.2f} s ({ended}); change the options (a lower "
                             "--param speed, a larger radius) or the car")
        out = _sampled(ch, ch["t"][-1], gyros)
        out.update(_stopped=None, _ended=ended, _options=opts, _marks=marks,
                   _description=describe(manoeuvre, opts))
        return out
    if params:
        raise InputError(f"{manoeuvre} (a minimum-time run) takes no --param; the driven "
                         f"manoeuvres {', '.join(DRIVEN)} do")
    ch, stopped = _min_time_run(spec, manoeuvre, intervals)
    out = _sampled(ch, ch["t"][-1], gyros)
    out.update(_stopped=stopped, _ended=None, _options={}, _marks={},
               _description=f"the minimum-time {manoeuvre} run")
    return out


def _sampled(ch: dict, t_end: float, gyros: bool = False) -> dict:
    """The log channels of a model run ``ch``, at :data:`RATE` from 0 to ``t_end`` (with the
    gyros of :data:`RATES` if ``gyros``)."""
    t = np.arange(0.0, t_end + 1e-9, 1.0 / RATE)
    out = {"time": t}
    out.update({k: np.interp(t, ch["t"], ch[v]) for k, v in SOURCE.items()})
    out.update({k: np.interp(t, ch["t"], np.gradient(ch[v], ch["t"])) for k, v in RATES.items()
                if gyros and v in ch})
    return out


# Collocation degree of the minimum-time runs that are replayed: the replay follows the input
# trace between the collocation points open loop, and a run at the limit drifts from a sparse
# trace (at the events' degree 2 the acceleration replay passes 5 m/s at 0.86 s instead of near
# 0.5 s); degree 3 gives three input samples per interval, as the shipped logs were made.
REPLAY_DEGREE = 3


def _min_time_run(spec: VehicleSpec, manoeuvre: str, intervals: int | None):
    """The minimum-time run of ``manoeuvre`` replayed by IDAS from the event's start."""

    event = get_event(manoeuvre)
    sol = runner.run(event, spec, intervals, degree=REPLAY_DEGREE).solution
    inputs = sim.DriverInputs(sol["t"], {k: sol[k] for k in sim.INPUTS})
    model = build_vehicle(spec)
    x, y, psi = (float(v[0]) for v in event.line.pose(np.array([0.0])))
    return sim.run_inputs(model, inputs, {"x_pos": x, "y_pos": y, "psi": psi},
                          model.parameter_values(), float(sol["t"][-1]))


def add_sensor_errors(run: dict, rng: np.random.Generator, noise: bool = True,
                      offsets: dict[str, float] | None = None, pedals: str = "noisy") -> dict:
    """The channels of ``run`` as a logger would record them: plus constant ``offsets`` (log
    channel -> SI value) and white noise of :data:`NOISE`; the pedal channels as ``pedals``
    says (:func:`pedal_channel`).  The pedals' noise is drawn in every mode, so that a seed
    gives the other channels the same noise whatever the pedals."""
    check_pedals(pedals)
    out = {"time": run["time"].copy()}
    for k in [*SOURCE, *(r for r in RATES if r in run)]:   # rates last: the others' noise
        # draws are those of logs written before the gyros were added
        v = run[k] + (offsets or {}).get(k, 0.0)
        if noise:
            draw = rng.normal(0.0, NOISE[k], v.shape)
            if k not in PEDAL_CHANNELS or pedals == "noisy":
                v = v + draw
        out[k] = pedal_channel(k, v, pedals) if k in PEDAL_CHANNELS else v
    return out


def check_pedals(pedals: str) -> None:
    """InputError unless ``pedals`` is one of :data:`PEDALS`."""
    if pedals not in PEDALS:
        raise InputError(f"--pedals {pedals!r} is unknown; give one of {', '.join(PEDALS)}")


def pedal_channel(channel: str, v: np.ndarray, pedals: str) -> np.ndarray:
    """A pedal channel (:data:`PEDAL_CHANNELS`) as the logger records it.

    ``noisy``: ``v`` as it is (the noise, if any, added by the caller: an analogue sensor).
    ``clean``: no noise, and at the pedal's stops exactly the stop's value (a digital or
    saturated pedal: released is exactly 0, full throttle exactly 1): values within
    :data:`STOP_TOLERANCE` of a stop or beyond it are the stop (the integrator leaves
    round-off of ~1e-16 there).  ``quantised``: no noise, rounded to the sensor's step of
    :data:`QUANTUM` (throttle 1/255: an 8-bit value; brake pedal force 2 N: a 12-bit ADC on an
    8 kN load cell), within the pedal's range.
    """
    lo, hi = PEDAL_RANGE[channel]
    if pedals == "noisy":
        return v
    if pedals == "quantised":
        num, den = QUANTUM[channel]
        return np.clip(np.round(v * den / num) * num / den, lo, hi) + 0.0   # no -0
    out = np.clip(v, lo, hi) + 0.0
    out[np.abs(out - lo) <= STOP_TOLERANCE] = lo
    out[np.abs(out - hi) <= STOP_TOLERANCE] = hi
    return out


def parse_assignments(items: list[str], what: str) -> dict:
    """``['key=value', ...]`` -> {key: value}: numbers as floats, true/false as bools, else
    strings; InputError naming a malformed item."""
    out = {}
    for item in items or []:
        key, sep, text = item.partition("=")
        if not sep or not key.strip() or not text.strip():
            raise InputError(f"{what} {item!r} is not KEY=VALUE; e.g. {what} cla=2.5")
        text = text.strip()
        if text.lower() in ("true", "false"):
            value = text.lower() == "true"
        else:
            try:
                value = float(text)
            except ValueError:
                value = text
        out[key.strip()] = value
    return out


def hidden_car(spec: VehicleSpec, overrides: dict, mass_error: float = 0.0,
               model_extra: dict | None = None) -> tuple[VehicleSpec, dict]:
    """The car that drives the log: ``spec`` with ``overrides`` (the hidden effect), its mass
    off by ``mass_error`` % (a hidden override of ``mass``, applied after ``overrides``) and the
    ``model_extra`` differences of :data:`EXTRAS` (name -> value; None: the default).

    Returns the car and the record of what was hidden (for ``truth.json``): the overrides,
    the mass error, the model extras and ``changed``, every value of the car that differs
    from the file's (file and true value; derived values included).
    """
    if not -MASS_ERROR_MAX <= mass_error <= MASS_ERROR_MAX:
        raise InputError(f"--mass-error {mass_error:g} % is outside +-{MASS_ERROR_MAX:g} %; real "
                         "cars are within 1-2 % of their files")
    car = spec.with_values(**overrides) if overrides else spec
    hidden: dict = {"overrides": dict(overrides), "mass_error_pct": mass_error,
                    "model_extra": {}}
    if mass_error:
        mass = car["mass"] * (1.0 + mass_error / 100.0)
        hidden.update(mass_file_kg=car["mass"], mass_true_kg=mass)
        car = car.with_values(mass=mass)
    for name, value in (model_extra or {}).items():
        car, hidden["model_extra"][name] = _extra(car, name, value)
    hidden["changed"] = {k: {"file": spec[k], "true": v} for k, v in car.values.items()
                         if isinstance(v, (bool, int, float)) and v != spec.values.get(k)}
    if car.tyre_overrides != spec.tyre_overrides:
        hidden["changed"]["tyre_overrides"] = {"file": spec.tyre_overrides,
                                               "true": car.tyre_overrides}
    return car, hidden


def _extra(car: VehicleSpec, name: str, value) -> tuple[VehicleSpec, dict]:
    """``car`` with the model extra ``name`` at ``value``, and its record."""

    if name not in EXTRAS:
        raise InputError(f"--model-extra {name!r} is unknown{suggest(name, EXTRAS)}; give one "
                         f"of {', '.join(EXTRAS)}")
    ex = EXTRAS[name]
    if ex.switch is not None:
        if value not in (None, True):
            raise InputError(f"--model-extra {name} is a switch; give it without a value")
        return car.with_values(**{ex.switch: True}), {"switch": ex.switch, "doc": ex.doc}
    scale = ex.default if value is None else value
    if isinstance(scale, bool) or not isinstance(scale, float) or not ex.lo <= scale <= ex.hi:
        raise InputError(f"--model-extra {name}={value!r} must be a scale from {ex.lo:g} to "
                         f"{ex.hi:g} (default {ex.default:g})")
    base = read_tir(car["tyre_file"], car.tyre_overrides).number(ex.tir)
    tyre = dict(car.tyre_overrides, **{ex.tir: base * scale})
    return dataclasses.replace(car, tyre_overrides=tyre), {
        "tir": ex.tir, "scale": scale, "file_value": base, "true_value": base * scale,
        "doc": ex.doc}


def jittered(t: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Timestamps ``t`` with white errors of std ``sigma`` [s], clipped to +-:data:`JITTER_CLIP`
    samples so that they stay strictly increasing (the values stay those of the true instants:
    the logger's clock is wrong, not its sampling)."""
    if not 0.0 <= sigma <= JITTER_MAX:
        raise InputError(f"--jitter {sigma:g} s is outside 0..{JITTER_MAX:g} s (a fifth of the "
                         f"{1e3 / RATE:g} ms sample time)")
    if sigma == 0.0:
        return t.copy()
    limit = JITTER_CLIP / RATE
    return t + np.clip(rng.normal(0.0, sigma, t.shape), -limit, limit)


def synth(spec: VehicleSpec, manoeuvre: str, overrides: dict, noise: bool, seed: int,
          offsets: dict[str, float], *, mass_error: float = 0.0, jitter: float = 0.0,
          model_extra: dict | None = None, intervals: int | None = None,
          gyros: bool = False, pedals: str = "noisy", **params: float) -> tuple[dict, dict]:
    """A synthetic log of ``manoeuvre`` and its truth.

    Over 60 lines by its docstring and the truth record only (the body is some 30 lines): one
    function is one place where every hidden value reaches ``truth.json``.

    Parameters
    ----------
    spec : VehicleSpec
        The vehicle file's car.
    manoeuvre : str
        One of :data:`MANOEUVRES`.
    overrides : dict
        Vehicle values changed in the car that drives (the hidden effect).
    noise : bool
        White sensor noise of :data:`NOISE` on every channel.
    seed : int
        Seed of the noise and of the timestamp jitter.
    offsets : dict
        Constant sensor offsets, log channel (:data:`OFFSETS`) -> SI value.
    mass_error : float
        The driving car's mass off by this many % (hidden).
    jitter : float
        Std of the timestamp error [s] (:func:`jittered`).
    model_extra : dict, optional
        :data:`EXTRAS` name -> value (None: its default): a car richer than any vehicle file.
    intervals : int, optional
        Mesh of the minimum-time runs.
    gyros : bool
        Log the roll and pitch rates as well (:data:`RATES`).
    pedals : str
        How the throttle and brake pedal force are recorded (:data:`PEDALS`,
        :func:`pedal_channel`): ``noisy`` (default: with the noise of :data:`NOISE` if
        ``noise``), ``clean`` (no noise, the stops exact) or ``quantised`` (no noise, the
        steps of :data:`QUANTUM`).
    **params : float
        Options of a driven manoeuvre (:data:`mintime.events.manoeuvres.PARAMS`).

    Returns
    -------
    (dict, dict)
        The channels (``time`` included) and the truth (every hidden value, the noise, offsets,
        jitter, mass error, options, seed and the SYNTHETIC note).
    """
    for k, v in offsets.items():
        if k not in OFFSETS:
            raise InputError(f"--offset names {k!r}; sensor offsets are given for "
                             f"{', '.join(OFFSETS)}")
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise InputError(f"--offset {k}={v!r} must be a number [SI]")
    if manoeuvre not in MANOEUVRES:
        raise InputError(f"unknown manoeuvre {manoeuvre!r}; give one of {', '.join(MANOEUVRES)}")
    check_pedals(pedals)
    car, hidden = hidden_car(spec, overrides, mass_error, model_extra)
    jittered(np.zeros(1), jitter, np.random.default_rng(0))           # checks the range first
    run = model_run(car, manoeuvre, intervals, gyros=gyros, **params)
    if run["_stopped"]:
        raise InputError(f"the {manoeuvre} run of this car could not be replayed in time "
                         f"({run['_stopped']}); change the overrides")
    log = add_sensor_errors(run, np.random.default_rng(seed), noise, offsets, pedals)
    log["time"] = jittered(run["time"], jitter, np.random.default_rng([seed, 1]))
    truth = {"note": NOTE, "manoeuvre": manoeuvre, "description": run["_description"],
             "options": run["_options"],
             "ended": run["_ended"], **hidden, "offsets": offsets,
             "noise_sigma": _noise_record(noise, pedals), "pedals": pedals,
             "pedal_step": ({k: n / d for k, (n, d) in QUANTUM.items()}
                            if pedals == "quantised" else None),
             **run["_marks"], "seed": seed, "gyros": gyros,
             "timestamp_jitter_s": jitter, "jitter_clip_s": JITTER_CLIP / RATE,
             "sample_rate_hz": RATE, "duration_s": float(run["time"][-1]),
             "vehicle_file": str(spec.path) if spec.path is not None else None,
             "vehicle_sha256": spec.sha256}
    return log, truth


def _noise_record(noise: bool, pedals: str) -> dict | None:
    """The noise std per channel that the log got (None: no noise)."""
    if not noise:
        return None
    if pedals == "noisy":
        return NOISE
    return {k: 0.0 if k in PEDAL_CHANNELS else v for k, v in NOISE.items()}


def write(out_dir, manoeuvre: str, log: dict, truth: dict) -> None:
    """``DIR/MANOEUVRE.csv`` (mintime log format, saying it is synthetic) and
    ``DIR/truth.json`` beside it (what was hidden; never read by ``correlate``), atomically."""
    import json
    from pathlib import Path

    def fill(tmp: Path) -> dict:
        comments = [NOTE, f"manoeuvre {manoeuvre}; overrides {truth['overrides'] or 'none'}; "
                          f"seed {truth['seed']}; truth in truth.json"]
        write_log(tmp / f"{manoeuvre}.csv", log["time"],
                  {k: v for k, v in log.items() if k != "time"}, comments)
        (tmp / "truth.json").write_text(json.dumps(truth, indent=2) + "\n")
        return truth
    write_atomically(Path(out_dir), fill, (f"{manoeuvre}.csv", "truth.json"))
