"""The estimation problem of a set of logs: the noise of each channel, the mesh (nodes at the
inputs' steps), the first guess, the bounds of the measured inputs, one segment per moving
stretch of a log."""

from __future__ import annotations

import numpy as np

from ocp.errors import InputError
from mintime.fit import fit_guess
from mintime.fit.observations import (BY_CHANNEL, OBSERVATIONS, OFFSET_BOUND, WHEELS,
                                      measurement_model)
from mintime.fit.options import Options
from ocp.estimation_problem import FitProblem, Segment
from ocp.model import Model
from vehicle.candidates import build_candidate_model, in_model
from vehicle.model import build_vehicle
from vehicle.parameters import VehicleSpec


# Weight of the squared input rates (per second, on rates / their scale): small against the
# chi^2 of a log (hundreds), it only removes the input wiggles no measurement sees.
RATE_WEIGHT = 1e-4
BOUND_WIDENING = 6.0     # noise sigmas by which a measured input's bounds are widened


def estimate_sigma(values: np.ndarray, floor: float) -> float:
    """Noise standard deviation of a sampled signal from its second differences.

    For white noise of standard deviation s, ``x[i+1] - 2 x[i] + x[i-1]`` has standard
    deviation ``sqrt(6) s``; the median absolute deviation (x 1.4826 for a normal distribution)
    makes it robust against the few large second differences of real manoeuvres (a pedal
    stab).  Floored at ``floor`` (quantised or noise-free channels give zero).
    """
    v = np.asarray(values, float)
    v = v[np.isfinite(v)]
    if len(v) < 5:
        return floor
    d2 = v[2:] - 2 * v[1:-1] + v[:-2]
    mad = 1.4826 * np.median(np.abs(d2 - np.median(d2)))
    return float(max(mad / np.sqrt(6.0), floor))


def _guess(log, spec: VehicleSpec, model: Model, offsets: set[str] = frozenset()):
    """The first guess of the fit (:mod:`mintime.fit.fit_guess`): the log's path with the model's
    quasi-static states along it, clipped into the model's bounds, as a function of time; and
    the kinematic first values of the sensor ``offsets``."""
    t = log.t
    first = fit_guess.offset_guesses(log, offsets,
                                     rear=spec["wheelbase"] - spec["cg_to_front_axle"])
    table = fit_guess.guess_table(log, spec, first.get("offset_yaw_rate", 0.0),
                                  first.get("offset_ax", 0.0), first.get("offset_ay", 0.0))
    spins = tuple(f"omega_{w}" for w in WHEELS if f"wheel_speed_{w}" in log.channels)
    table = fit_guess.quasi_static(model, table,
                                   max(1, int(log.sample_rate // fit_guess.GUESS_RATE)),
                                   measured=spins)
    local = {**first, **fit_guess.offset_guesses(log, offsets, table["v_y"])}
    bounds = {v.name: (v.lb, v.ub) for v in (*model.states, *model.algebraics)}
    for k, v in table.items():
        lo, hi = bounds.get(k, (-np.inf, np.inf))
        table[k] = np.clip(v, lo, hi)

    def guess(tt):
        return {k: np.interp(tt, t, v) for k, v in table.items()}
    return guess, local


def moving_pieces(log, min_speed: float, min_duration: float = 1.0) -> list:
    """The stretches of ``log`` where the car moves at ``min_speed`` or more (measured speed
    smoothed over 0.1 s), each at least ``min_duration`` long, as logs of their own.

    Below a few m/s the tyre slips are floored (``vehicle.tyres.V_MIN``) and a standing car's
    states are not observable (a stationary wheel's slip, the lateral velocity), so standing
    starts and stops are not fitted.
    """
    import dataclasses

    n = max(1, int(round(0.1 * log.sample_rate)))
    moving = fit_guess.smooth(np.asarray(log.channels["speed"], float), n) >= min_speed
    runs = [(i, j) for i, j in _runs(moving, bridge=0)
            if log.t[j] - log.t[i] >= min_duration]
    pieces = []
    for k, (i, j) in enumerate(runs):
        name = log.name if len(runs) == 1 else f"{log.name}_moving{k + 1}"
        pieces.append(dataclasses.replace(
            log, name=name, t=log.t[i:j + 1],
            channels={c: v[i:j + 1] for c, v in log.channels.items()}))
    return pieces


INPUTS = ("steering_wheel_angle", "throttle", "brake_pedal_force")   # the driver's, measured
STEP = 0.05    # an input step: a change over one sample of this share of the logged range


def step_nodes(log, sigma: dict[str, float]) -> np.ndarray:
    """Samples on both sides of every step of a measured input: a change over one sample
    larger than :data:`STEP` of the channel's logged range and than 10 of its noise sigmas
    (lift-off, a brake stab, a traction-control cut)."""
    out = []
    for ch in INPUTS:
        if ch not in log.channels:
            continue
        v = np.asarray(log.channels[ch], float)
        rng = float(np.ptp(v)) if len(v) else 0.0
        jump = np.abs(np.diff(v)) > max(STEP * rng, 10.0 * sigma.get(ch, 0.0), 1e-12)
        i = np.flatnonzero(jump)
        out += [i, i + 1]
    return np.unique(np.concatenate(out)) if out else np.zeros(0, int)


def mesh_samples(log, k: int, sigma: dict[str, float]) -> np.ndarray:
    """The samples that are mesh nodes: every ``k``-th, the last, and both sides of every
    input step (:func:`step_nodes`), so that a piecewise-linear input can follow a step within
    one sample."""
    n = len(log.t)
    idx = np.union1d(np.arange(0, n, k), step_nodes(log, sigma))
    return idx


def quantum(values: np.ndarray) -> float:
    """The resolution of a quantised channel: the largest ``q`` -- the smallest step between
    distinct values, or that divided by 2..10 -- of which every step between distinct values is
    a whole multiple (within 2 % of ``q``); 0 if there is none (not quantised, or too few
    values to tell)."""
    u = np.unique(np.asarray(values, float)[np.isfinite(values)])
    if len(u) < 3:
        return 0.0
    d = np.diff(u)
    for k in range(1, 11):
        q = float(d.min()) / k
        if q > 0 and np.max(np.abs(d / q - np.round(d / q))) <= 0.02:
            return q
    return 0.0


def input_sigma(values: np.ndarray, nodes: np.ndarray, noise: float, floor: float) -> float:
    """The sigma of a measured driver input in the fit (doc/develop.md, "Inputs faster than the
    mesh"): its noise, its resolution (a quantum q adds q^2 / 12, the variance of rounding) and
    the parametrisation error -- what a piecewise-linear input through the node samples misses
    at the samples between (less the share of the noise in it), all added as variances."""
    v = np.asarray(values, float)
    q = quantum(v)
    between = np.setdiff1d(np.arange(len(v)), nodes)
    par = 0.0
    if len(between) and len(nodes) > 1:
        pl = np.interp(between, nodes, v[nodes])
        lo = np.clip(np.searchsorted(nodes, between) - 1, 0, len(nodes) - 2)
        a = (between - nodes[lo]) / np.maximum(nodes[lo + 1] - nodes[lo], 1)
        noise_share = noise**2 * np.mean(1.0 + (1.0 - a)**2 + a**2)
        par = max(float(np.mean((v[between] - pl) ** 2)) - noise_share, 0.0)
    return float(max(np.sqrt(noise**2 + q**2 / 12.0 + par), floor))


def _segment(log, spec: VehicleSpec, model: Model, options: Options, measured: tuple,
             sigma: dict[str, float], offsets: set[str] = frozenset()) -> tuple:
    """A moving stretch of a log as a fit segment: mesh on every k-th sample and at the input
    steps (:func:`mesh_samples`), data per channel, the noise ``sigma`` of the whole log (a
    measured input's with its resolution and parametrisation error, :func:`input_sigma`)."""
    k = max(1, int(round(log.sample_rate / options.mesh_rate)))
    idx = mesh_samples(log, k, sigma)
    sigma = dict(sigma)
    for ch in INPUTS:
        if ch in log.channels and ch in sigma and ch not in options.sigma:
            sigma[ch] = input_sigma(log.channels[ch], idx, sigma[ch], BY_CHANNEL[ch].floor)
    data = {}
    for name in measured:
        ch = name.removeprefix("meas_")
        if ch in log.channels:
            data[name] = np.asarray(log.channels[ch], float)[idx[1:]]
    guess, local = _guess(log, spec, model, offsets)
    seg = Segment(log.name, np.asarray(log.t, float)[idx], data,
                  {f"meas_{c}": v for c, v in sigma.items() if f"meas_{c}" in data},
                  guess=guess, local_guess=local)
    return seg, {"decimation": k, "mesh_rate_hz": log.sample_rate / k,
                 "samples": len(log.t), "nodes": len(idx),
                 "step_nodes": int(len(idx) - len(np.union1d(np.arange(0, len(log.t), k),
                                                             [len(log.t) - 1]))),
                 "t_start": float(log.t[0]), "t_end": float(log.t[-1]),
                 "input_sigma": {c: sigma[c] for c in INPUTS if c in sigma}}


def log_sigma(log, options: Options) -> dict[str, float]:
    """Noise standard deviation of every fitted channel of ``log`` (given or estimated)."""
    return {c: float(options.sigma.get(c, estimate_sigma(v, BY_CHANNEL[c].floor)))
            for c, v in log.channels.items() if c in BY_CHANNEL}


def fit_problem(spec: VehicleSpec, logs: list, options: Options) -> tuple[FitProblem, dict,
                                                                           list]:
    """The least-squares problem of ``logs`` for the car ``spec``, what went into it per
    fitted piece, and the pieces (the logs' moving stretches, :func:`moving_pieces`)."""
    options.check()
    if not logs:
        raise InputError("no log to correlate; give one or more log files")
    pieces, sigmas, seen = [], [], {}
    for log in logs:
        if log.name in seen:            # two files of one name: tell their results apart
            import dataclasses
            seen[log.name] += 1
            log = dataclasses.replace(log, name=f"{log.name}_{seen[log.name]}")
        seen.setdefault(log.name, 1)
        parts = moving_pieces(log, options.min_speed)
        if not parts:
            raise InputError(f"log '{log.name}' has no stretch of at least 1 s above "
                             f"{options.min_speed:g} m/s to fit; give a log of the car moving "
                             "or lower --min-speed")
        pieces += parts
        sigmas += [log_sigma(log, options)] * len(parts)
    present = [set(p.channels) & set(BY_CHANNEL) for p in pieces]
    channels = set().union(*present)
    base = build_vehicle(spec)
    held: dict[str, tuple[float, float]] = {}
    if options.candidates:
        base = build_candidate_model(spec, own=options.own)
        for c in in_model(base):
            if (not c.own_build or c.name in options.own) and c.parameter not in options.free:
                v = base.parameters[base.index("parameters", c.parameter)].value
                held[c.parameter] = (v, v)
    model = measurement_model(base, channels, options.offsets)
    names = set(model.names("parameters"))
    for p in options.free:
        if p not in names:
            raise InputError(f"--free names {p!r}, which is not a numeric value of this car")
    measured = tuple(f"meas_{c}" for c in BY_CHANNEL if c in channels)
    # A sensor offset is fitted where every log has its channel (elsewhere it is unobservable).
    offsets = [o for o in OBSERVATIONS
               if o.offset and options.offsets and all(o.channel in s for s in present)]
    span = {o.offset: OFFSET_BOUND * options.prior(o.channel) for o in offsets}
    local = {n: (-s, s) for n, s in span.items()}
    priors = {o.offset: (0.0, options.prior(o.channel)) for o in offsets}
    segs, info = [], {}
    for piece, sigma in zip(pieces, sigmas):
        seg, inf = _segment(piece, spec, model, options, measured, sigma, set(local))
        segs.append(seg)
        info[piece.name] = inf
    free = {**held, **{p: _free_bounds(model, p) for p in options.free}}
    problem = FitProblem(model, segs, measured, free=free, local=local, priors=priors,
                         regularisation={v.name: RATE_WEIGHT for v in model.controls},
                         bounds={**widened_bounds(model, sigmas),
                                 **input_rate_bounds(model, min(p.sample_rate for p in pieces))},
                         hessian=options.hessian,
                         degree=options.degree,
                         rates=tuple(n for n in measured
                                     if BY_CHANNEL[n.removeprefix("meas_")].rate))
    return problem, info, pieces


def widened_bounds(model: Model, sigmas: list[dict[str, float]],
                   k: float = BOUND_WIDENING) -> dict[str, tuple[float, float]]:
    """Bounds of the measured states (the driver's inputs) widened by ``k`` times their noise.

    A driver input that sits on its bound (full throttle, brake released) is logged as the
    bound plus noise of both signs.  With the bound kept, the fitted input can follow only the
    noise on the allowed side: the least-squares input is biased inwards by about 0.4 sigma (the
    mean of a half-normal), a systematic loss of drive or a phantom brake force that the fit
    then blames on the car (on the default car's own logs: drag 2 % low, 4 standard errors).
    With the bound widened the input follows the noise on both sides, unbiased; the model's
    equations are smooth there (torque linear in the throttle, brake torque linear in the pedal
    force), so beyond the bound they are the physical law's continuation, by less than the noise.
    """
    out = {}
    for o in OBSERVATIONS:
        if o.quantity not in model.names("states"):
            continue
        sig = max((s[o.channel] for s in sigmas if o.channel in s), default=None)
        if sig is None:
            continue
        v = model.states[model.index("states", o.quantity)]
        out[o.quantity] = (v.lb - k * sig, v.ub + k * sig)
    return out


def input_rate_bounds(model: Model, sample_rate: float) -> dict[str, tuple[float, float]]:
    """Bounds of the driver-input rates in a fit: a measured input may cross its whole range
    within one sample.  The vehicle file's rate limits say what a driver's foot or hands can do
    in a minimum-time run; a logged input is what it is (a traction-control cut or a lift-off
    steps within 10 ms), and a fit that cannot follow it puts the misfit on the car."""
    out = {}
    for o in OBSERVATIONS:
        if o.channel not in INPUTS or o.quantity not in model.names("states"):
            continue
        rate = f"{o.quantity}_rate"
        if rate not in model.names("controls"):
            continue
        v = model.states[model.index("states", o.quantity)]
        u = model.controls[model.index("controls", rate)]
        top = max(u.ub, (v.ub - v.lb) * sample_rate)
        out[rate] = (-top, top)
    return out


def _free_bounds(model: Model, name: str) -> tuple[float, float]:
    """Bounds of a freed vehicle value: from 0 to ten times its value (either sign)."""
    value = model.parameters[model.index("parameters", name)].value
    span = 10 * abs(value) if value != 0 else 10.0
    return (min(0.0, -span if value < 0 else 0.0), max(span, 0.0)) if value >= 0 else \
        (-span, 0.0)


def _value(problem: FitProblem, name: str) -> float:
    m = problem.model
    return float(m.parameters[m.index("parameters", name)].value)


def held(problem: FitProblem) -> FitProblem:
    """``problem`` with every shared free parameter held at its model value (so that its
    segments are :func:`ocp.estimation_parts.independent`)."""
    import dataclasses
    return dataclasses.replace(problem, free={p: (_value(problem, p),) * 2
                                              for p in problem.free})


def _runs(mask: np.ndarray, bridge: int = 1) -> list[tuple[int, int]]:
    """Index ranges [i, j] of True runs in ``mask``, gaps of up to ``bridge`` samples joined."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > bridge + 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return list(zip(starts.tolist(), ends.tolist()))
