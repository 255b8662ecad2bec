"""The model against measured logs: fit the model's run to each log, show where it fails.

Open-loop replay of measured driver inputs diverges at the grip limit, so the comparison is an
estimation problem over the whole log (:mod:`ocp.estimation`): the time-domain vehicle model on
the log's time span, its driver inputs free but measured (pulled towards the logged steering,
throttle and brake with their noise), its initial state free, constant sensor offsets (a_y,
a_x, yaw rate, steering wheel angle) free per log, and the objective the sum over channels and
samples of ((measured - model) / sigma)^2.  The result is the run of the model closest to the
measurement: where even that run cannot follow, the model is wrong, not the driver.

Settings that shape the answer, all recorded in ``correlate.json``:

* the mesh: nodes on the log's samples, one node every ``k`` samples (``mesh_rate``, default
  25 Hz: ``k = 4`` at 100 Hz); the samples between nodes are not used (stated in the output).
  The driver inputs are piecewise linear between the nodes (their rates are the controls), so
  a finer mesh is also a finer input, which the data between nodes do not determine; the
  discretisation is therefore checked by raising the collocation ``degree`` (3 by default);
* sigma per channel: the noise standard deviation estimated from the data's high-frequency
  content (the median absolute second difference, which for white noise of standard deviation
  sigma has standard deviation sqrt(6) sigma; a smooth signal contributes h^2 x'' to it), floored
  at each channel's resolution, unless the user gives it;
* the failing stretches: where a channel's normalised residual stays beyond ``threshold``
  (default 3 sigma) for at least ``min_duration`` (default 0.3 s), isolated samples inside the
  stretch bridged;
* the operating envelope: residuals binned over speed, |a_y| and a_x;
* gyros on roll and pitch: compared with the time derivative of the model's roll and pitch
  angles (``rates`` of :class:`ocp.estimation.FitProblem`), which are quasi-static
  (:mod:`vehicle.load_transfer`): a real body's lag through its roll and pitch modes after a
  fast input is a misfit the stretches show, not an error of the fit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from mintime.errors import InputError, SolveError
from mintime.fit import fit_guess, significance
from mintime.fit.fitted import added_before
from mintime.fit.separate import separating_manoeuvres
from ocp.estimation import (EstimationSolver, EstimationTranscription, FitProblem, FitResult,
                            Segment, independent, merged_score_test, merged_warm, profile_fit,
                            solve_segments)
from ocp.model import Model, Var, extend
from ocp.simulate import add_planar_pose
from vehicle.candidates import build_candidate_model, catalogue, changes, find, in_model
from vehicle.context import G, suggest
from vehicle.model import build_vehicle
from vehicle.parameters import VehicleSpec

WHEELS = ("fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class Observation:
    """A log channel and the model quantity it measures (``offset``: the name of a constant
    sensor-offset parameter fitted per log, or None); ``floor``: the smallest sigma [SI] (the
    channel's resolution), ``lateral``: its sign follows the turn's direction; ``rate``: the
    channel is the time derivative of the quantity (a gyro on an angle the model computes)."""

    channel: str
    quantity: str
    unit: str
    floor: float
    offset: str | None = None
    lateral: bool = False
    rate: bool = False


OBSERVATIONS: tuple[Observation, ...] = (
    Observation("speed", "speed", "m/s", 0.005),
    Observation("ax", "a_x", "m/s^2", 0.005, "offset_ax"),
    Observation("ay", "a_y", "m/s^2", 0.005, "offset_ay", lateral=True),
    Observation("yaw_rate", "psi_dot", "rad/s", 1e-4, "offset_yaw_rate", lateral=True),
    Observation("steering_wheel_angle", "delta_sw", "rad", 2e-4, "offset_steering",
                lateral=True),
    Observation("throttle", "throttle", "-", 1e-3),
    Observation("brake_pedal_force", "f_brake_pedal", "N", 0.5),
    *(Observation(f"wheel_speed_{w}", f"omega_{w}", "rad/s", 0.01) for w in WHEELS),
    Observation("x", "x_pos", "m", 0.005),
    Observation("y", "y_pos", "m", 0.005),
    Observation("motor_torque", "t_motor", "N m", 0.1),
    Observation("brake_pressure_front", "p_brake_front", "Pa", 1e3),
    Observation("brake_pressure_rear", "p_brake_rear", "Pa", 1e3),
    *(Observation(f"suspension_travel_{w}", f"z_{w}", "m", 1e-5) for w in WHEELS),
    Observation("sideslip", "beta", "rad", 1e-4, lateral=True),
    # The rates of the quasi-static roll and pitch angles (vehicle.load_transfer): right for
    # inputs slower than the roll and pitch modes; a fast transient shows as a failing stretch.
    Observation("roll_rate", "phi", "rad/s", 1e-4, lateral=True, rate=True),
    Observation("pitch_rate", "theta", "rad/s", 1e-4, rate=True),
)
BY_CHANNEL = {o.channel: o for o in OBSERVATIONS}
# Weight of the squared input rates (per second, on rates / their scale): small against the
# chi^2 of a log (hundreds), it only removes the input wiggles no measurement sees.
RATE_WEIGHT = 1e-4
BOUND_WIDENING = 6.0     # noise sigmas by which a measured input's bounds are widened
REFIT_TOP = 3            # candidates refitted after the ranking
VISIBLE = 1.0            # noise sigmas a finding must move some fitted channel by
# Gaussian priors of the sensor offsets (standard deviation, SI, by log channel): the size a
# real offset has.  An IMU mounted within 1 deg of level sees 0.17 m/s^2 of gravity on a_x or
# a_y, plus a MEMS bias of ~0.05 m/s^2: 0.3 m/s^2; an automotive MEMS gyro's bias is within
# ~1 deg/s: 0.03 rad/s; a steering encoder is zeroed on the car within 1-2 deg: 2 deg.  The
# offsets' bounds are OFFSET_BOUND of these, so that no offset can absorb a manoeuvre (a
# circle's a_y of 3 m/s^2 or more); one that ends on its bound is reported as a finding.
OFFSET_PRIOR = {"ax": 0.3, "ay": 0.3, "yaw_rate": 0.03, "steering_wheel_angle": np.radians(2.0)}
OFFSET_BOUND = 5.0


@dataclass
class Options:
    """Settings of a correlation (see the module docstring)."""

    mesh_rate: float = 25.0
    degree: int = 3
    min_speed: float = 5.0
    threshold: float = 3.0
    min_duration: float = 0.3
    sigma: dict[str, float] = field(default_factory=dict)
    free: tuple[str, ...] = ()
    offsets: bool = True
    offset_prior: dict[str, float] = field(default_factory=dict)
    hessian: str = "exact"
    candidates: bool = False
    alpha: float = 0.01
    refit: int = REFIT_TOP
    add: str | None = None
    separate: bool = True
    own: tuple[str, ...] = ()

    def check_own(self) -> None:
        """InputError for an ``own`` (or ``add``) name that is no candidate, or for ``own``
        naming a candidate of the shared build."""
        cands = {c.name: c for c in catalogue()}
        for name in (*self.own, *([self.add] if self.add else [])):
            if name not in cands:
                raise InputError(f"unknown candidate effect {name!r}; candidates: "
                                 f"{', '.join(cands)}{suggest(name, cands)}")
        shared = [n for n in self.own if not cands[n].own_build]
        if shared:
            own = [n for n, c in cands.items() if c.own_build]
            raise InputError(f"--own {shared[0]}: this candidate is in the shared build and "
                             f"ranked anyway; --own takes the effects that add states "
                             f"({', '.join(own)})")

    def prior(self, channel: str) -> float:
        """The prior standard deviation of ``channel``'s sensor offset (SI)."""
        return float(self.offset_prior.get(channel, OFFSET_PRIOR[channel]))

    def check(self) -> None:
        """InputError for an option out of range."""
        for ch, val in self.offset_prior.items():
            if ch not in OFFSET_PRIOR:
                raise InputError(f"--offset-prior names {ch!r}; sensor offsets are fitted for "
                                 f"{', '.join(OFFSET_PRIOR)}")
            if isinstance(val, bool) or not isinstance(val, (int, float)) or \
                    not (np.isfinite(val) and val > 0):
                raise InputError(f"--offset-prior {ch}={val!r} must be a positive number "
                                 f"[{BY_CHANNEL[ch].unit}] (default {OFFSET_PRIOR[ch]:.3g})")
        if not 2.0 <= self.mesh_rate <= 200.0:
            raise InputError(f"--mesh-rate {self.mesh_rate:g} Hz is out of range; give 2 to "
                             "200 Hz (default 25)")
        if self.degree not in (2, 3, 4, 5):
            raise InputError(f"collocation degree {self.degree!r} must be 2, 3, 4 or 5")
        if not 0.5 <= self.min_speed <= 30.0:
            raise InputError(f"--min-speed {self.min_speed:g} m/s is out of range; give 0.5 "
                             "to 30 m/s (default 5)")
        if not 1.0 <= self.threshold <= 20.0:
            raise InputError(f"--threshold {self.threshold:g} is out of range; give 1 to 20 "
                             "(in noise standard deviations, default 3)")
        if not 0.0 < self.min_duration <= 60.0:
            raise InputError(f"--min-duration {self.min_duration:g} s is out of range; give "
                             "(0, 60] s (default 0.3)")
        for ch, val in self.sigma.items():
            if ch not in BY_CHANNEL:
                raise InputError(f"--sigma names {ch!r}, which is not a fitted channel; "
                                 f"channels: {', '.join(BY_CHANNEL)}")
            if not (np.isfinite(val) and val > 0):
                raise InputError(f"--sigma {ch}={val!r} must be a positive number [SI unit of "
                                 f"{ch}: {BY_CHANNEL[ch].unit}]")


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


def measurement_model(model: Model, channels: set[str], offsets: bool = True) -> Model:
    """The time-domain vehicle model with the sensors of ``channels``: outputs ``meas_<channel>``
    (the measured quantity plus, where the sensor has one, its offset parameter
    ``offset_<...>``, default 0), and the ground pose (``x_pos``, ``y_pos``, ``psi``) when the
    log has a position."""
    if channels & {"x", "y"}:
        model = add_planar_pose(model)
    obs = [BY_CHANNEL[c] for c in sorted(channels, key=list(BY_CHANNEL).index)]

    params = tuple(Var(o.offset, o.unit, 1.0, doc=f"sensor offset of {o.channel}", value=0.0)
                   for o in obs if o.offset and offsets)

    def outputs(q):
        out = {}
        for o in obs:
            if o.quantity not in q:
                raise InputError(f"the log has {o.channel}, but this car's model has no "
                                 f"{o.quantity}; remove the channel or switch on the effect "
                                 "that provides it")
            expr = q[o.quantity] + (q[o.offset] if o.offset and offsets else 0)
            out[f"meas_{o.channel}"] = (expr, o.unit.removesuffix("/s") if o.rate else o.unit)
        return out
    return _extend(model, params, outputs)


def _extend(model, params, outputs):
    return extend(model, params, outputs, name=model.name + "_sensors")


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


@dataclass
class Correlation:
    """A fit of the model to logs and what it says: figures per log and channel, the stretches
    where the model fails, residuals over the operating envelope."""

    fit: FitResult
    logs: list
    options: Options
    mesh: dict
    channels: dict = field(default_factory=dict)
    per_log: dict = field(default_factory=dict)
    stretches: list = field(default_factory=list)
    envelope: dict = field(default_factory=dict)
    findings: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    candidates: list = field(default_factory=list)
    verdict: dict = field(default_factory=dict)
    added: dict = field(default_factory=dict)


def correlate(spec: VehicleSpec, logs: list, options: Options | None = None, progress=None,
              ipopt: dict | None = None) -> Correlation:
    """Fit the model of ``spec`` to ``logs`` (see the module docstring); SolveError if IPOPT
    did not converge."""
    import time

    options = options or Options()
    options.check_own()
    if options.add:
        if find(options.add).own_build and options.add not in options.own:
            options.own = (*options.own, options.add)        # its build of its own
        options.candidates = True
    if options.own:
        options.candidates = True
    t0 = time.perf_counter()
    problem, mesh, pieces = fit_problem(spec, logs, options)
    strategy = fit_strategy(options, progress)
    if independent(problem):          # nothing shared is free: one log at a time, same answer
        res, parts = solve_segments(problem, ipopt, progress, strategy)
        t_build = res.stats["build_time_s"]
    else:
        solver = EstimationSolver(EstimationTranscription(problem), ipopt, progress)
        t_build = time.perf_counter() - t0
        res = strategy(solver)
        parts = [(solver, res)]
        if not res.stats["success"]:         # which log: each alone, the car held
            joint = res.stats["status"]
            res, parts = solve_segments(held(problem), ipopt, progress, strategy)
            res.stats["joint_status"] = joint
    if not res.stats["success"]:
        raise not_converged(res, pieces, options, mesh)
    corr = Correlation(res, pieces, options, mesh)
    analyse(corr)
    if options.candidates:
        t1 = time.perf_counter()
        corr.candidates = rank_candidates(parts, problem, options.alpha)
        t2 = time.perf_counter()
        corr.timings["rank_s"] = t2 - t1
        joint = refit_candidates(parts, problem, res, corr.candidates, options.refit, ipopt)
        if options.add:
            corr.added = add_effect(spec, parts, problem, res, corr.candidates, options.add,
                                    ipopt, joint)
        corr.verdict = verdict(corr.candidates, res, options.alpha)
        if corr.verdict.get("look_alikes") and options.separate:
            corr.verdict["separating"] = separate_look_alikes(spec, corr.candidates,
                                                              corr.verdict, options)
        corr.timings["refit_s"] = time.perf_counter() - t2
    corr.timings.update(build_s=t_build, solve_s=res.stats["solve_time_s"],
                        total_s=time.perf_counter() - t0)
    return corr


CHI2_RETRY = 3.0   # a fit that ends above this chi^2 per degree of freedom is started again


def fit_strategy(options: Options, progress=None) -> Callable[[EstimationSolver], FitResult]:
    """How a fit is solved: from the quasi-static guess with everything free (with ``--free``,
    first with the freed vehicle values held at the file's, then free); if that does not
    converge or ends above :data:`CHI2_RETRY` chi^2 per degree of freedom, in stages from the
    same guess -- the sensor offsets held at their kinematic first values, then free -- and
    then by a homotopy in the channel weights (:func:`_homotopy`).  The converged attempt with
    the lowest chi^2 is the result (else the last); ``stats['attempts']`` records each
    attempt's start, status, iterations and chi^2 per degree of freedom, and ``iterations``
    counts them all."""
    def run(solver: EstimationSolver) -> FitResult:
        pb = solver.tr.problem
        car = [n for n in options.free if n in pb.free and pb.free[n][0] < pb.free[n][1]]
        held_car = [{"free": {n: (_value(pb, n),) * 2 for n in car}}] if car else []
        held_offsets = [{"local": {n: "guess" for n in pb.local},
                         **(held_car[0] if held_car else {})}] if pb.local else []
        plans = [("the quasi-static guess", lambda: solver.solve_staged(held_car + [{}])),
                 ("the offsets held first", lambda: solver.solve_staged(
                     held_offsets + held_car + [{}])),
                 ("a homotopy in the channel weights", lambda: _homotopy(solver, progress))]
        tried, results = [], []
        for start, plan in plans:
            res = plan()
            results.append(res)
            tried.append({"start": start, "status": res.stats["status"],
                          "iterations": res.stats["iterations"],
                          "chi2_per_dof": res.chi2_per_dof})
            if res.stats["success"] and res.chi2_per_dof <= CHI2_RETRY:
                break
        ok = [r for r in results if r.stats["success"]]
        best = min(ok, key=lambda r: r.chi2) if ok else results[-1]
        best.stats.update(attempts=tried, iterations=sum(t["iterations"] for t in tried))
        return best
    return run


HOMOTOPY_LOOSE = 10.0   # sigma factor of the measured outputs in the homotopy's first solve


def _homotopy(solver: EstimationSolver, progress=None) -> FitResult:
    """A homotopy in the channel weights: the fit first with every channel but the driver's
    inputs at :data:`HOMOTOPY_LOOSE` times its sigma (the run follows the logged inputs and
    the dynamics more than the other sensors: a smoother problem), then from that optimum with
    the true weights."""
    import dataclasses
    pb = solver.tr.problem
    inputs = {f"meas_{c}" for c in INPUTS}
    segs = [dataclasses.replace(s, sigma={k: v if k in inputs else HOMOTOPY_LOOSE * v
                                          for k, v in s.sigma.items()}) for s in pb.segments]
    loose = EstimationSolver(EstimationTranscription(dataclasses.replace(pb, segments=segs)),
                             solver._opts["ipopt"], progress)
    first = loose.solve()
    if not first.stats["success"]:
        return first
    res = solver.solve(first.warm)
    res.stats["iterations"] += first.stats["iterations"]
    res.stats["solve_time_s"] += first.stats["solve_time_s"]
    return res


def _value(problem: FitProblem, name: str) -> float:
    m = problem.model
    return float(m.parameters[m.index("parameters", name)].value)


def held(problem: FitProblem) -> FitProblem:
    """``problem`` with every shared free parameter held at its model value (so that its
    segments are :func:`ocp.estimation.independent`)."""
    import dataclasses
    return dataclasses.replace(problem, free={p: (_value(problem, p),) * 2
                                              for p in problem.free})


class FitNotConverged(SolveError):
    """IPOPT did not converge on a fit: the message names the logs that failed, their status
    and the stretches where the last iterate misfits; ``corr`` is the analysis of that last
    iterate (not a result: no file is written from it)."""

    def __init__(self, message: str, corr: "Correlation"):
        super().__init__(message)
        self.corr = corr


def not_converged(res: FitResult, pieces: list, options: Options, mesh: dict) -> FitNotConverged:
    """The :class:`FitNotConverged` of a failed fit ``res``: the failing logs (every log was
    fitted alone), IPOPT's status, iterations per stage, and the last iterate's worst stretches."""
    corr = Correlation(res, pieces, options, mesh)
    try:
        analyse(corr)
    except (ValueError, FloatingPointError):     # a last iterate too far off to analyse
        corr.stretches = []
    failed = res.stats.get("failed") or [p.name for p in pieces]
    where = "; ".join(
        f"{s['log']} t {s['t_start']:.2f}-{s['t_end']:.2f} s ({', '.join(s['channels'])})"
        for s in sorted((s for s in corr.stretches if s["log"] in failed),
                        key=lambda s: s["t_start"] - s["t_end"])[:3])
    joint = (f" (the joint fit ended {res.stats['joint_status']}; fitted alone, with the car's "
             "values held)" if "joint_status" in res.stats else "")
    msg = (f"IPOPT did not converge fitting the model to {', '.join(failed)}{joint}: "
           f"{res.stats['status']} after {res.stats['iterations']} iterations. No result was "
           "written." + (f" The last iterate misfits most at {where}." if where else "") +
           " Hint: check that the logs are of this car and in ISO 8855 signs (a lateral "
           "channel with the wrong sign cannot be followed), give the noise of a channel with "
           "--sigma, cut the log before a stretch the car cannot drive (a spin), or fit fewer "
           "channels (a channel map that leaves one out).")
    return FitNotConverged(msg, corr)


def rank_candidates(parts: list, problem: FitProblem, alpha: float) -> list[dict]:
    """Every candidate effect held in the fit, ranked by its score statistic (a Lagrange-
    multiplier test from the optimum of the base fit, no refit: the chi^2 drop that freeing its
    magnitude would give, to first order), with the one-step estimate of its magnitude, its
    standard error, a significance verdict and its look-alikes.

    Significance: the statistic is chi^2 with one degree of freedom when the candidate's value
    is right; with n candidates tried, one is called significant above the (1 - alpha/n)
    quantile (Bonferroni: the chance that any of them passes by noise alone is at most alpha,
    default 1 %).  The ranking is by the statistic (the first-order chi^2 drop: what explains
    most); ``significant`` uses it with each channel's residuals weighted by the inverse of its
    dispersion (its residual variance over the noise's, with the one-step estimate applied:
    :mod:`mintime.fit.significance`), so that a misfit elsewhere is not taken for the effect.
    Look-alikes: candidates whose residual signatures (the change of the
    normalised residuals per unit change of the magnitude, the rest refitted) have a cosine
    above 0.9 in magnitude: these logs cannot tell them apart.
    """
    from statistics import NormalDist

    cands = {c.parameter: c for c in in_model(problem.model) if c.parameter in problem.free
             and problem.free[c.parameter][0] == problem.free[c.parameter][1]}
    if not cands:
        return []
    tests = merged_score_test(parts, list(cands))
    crit = NormalDist().inv_cdf(1 - alpha / (2 * len(cands))) ** 2
    sig = {p: t["signature"] / (np.linalg.norm(t["signature"]) or 1.0) for p, t in tests.items()}
    segs = [sf for _, r in parts for sf in r.segments]
    resid = significance.residual_vector(segs, problem.measured)
    n_res = sum(r.n_residuals for _, r in parts)
    share = max(n_res - sum(r.n_free for _, r in parts), 1.0) / max(n_res, 1)
    rows = []
    for p, t in tests.items():
        c = cands[p]
        value = problem.free[p][0]
        alike = [cands[q].name for q in tests if q != p and abs(float(sig[p] @ sig[q])) > 0.9]
        one_step = resid + t["signature"] * t["step"]      # the candidate fitted, to 1st order
        phi = significance.channel_dispersion(one_step, len(problem.measured), share)
        robust, var_ratio = significance.scaled_statistic(t["signature"], resid, phi)
        rows.append({"name": c.name, "parameter": p, "value": value,
                     "score": t["score"], "statistic": t["statistic"],
                     "statistic_robust": robust,
                     "dispersion": dict(zip((n.removeprefix("meas_") for n in problem.measured),
                                            phi.tolist())),
                     "information": t["information"],
                     "magnitude_one_step": value + t["step"],
                     "stderr": t["stderr"] * np.sqrt(var_ratio),
                     "significant": bool(robust > crit), "critical": crit,
                     "kind": c.kind, "look_alikes": alike, "_signature": t["signature"]})
    rows.sort(key=lambda r: -r["statistic"])
    for i, r in enumerate(rows):
        r["rank"] = i + 1
    return rows


def channel_metrics(fit: FitResult) -> dict[str, dict]:
    """Per-channel figures of a fit over all its segments (as ``Correlation.channels``)."""
    parts: dict[str, list] = {}
    for sf in fit.segments:
        for name, r in sf.residual.items():
            parts.setdefault(name.removeprefix("meas_"), []).append(
                (sf.model[name], sf.data[name], r, sf.sigma[name]))
    out = {}
    for ch, ps in parts.items():
        m, d, r = (np.concatenate([p[i] for p in ps]) for i in range(3))
        out[ch] = _metrics(m, d, r, float(np.mean([p[3] for p in ps])))
    return out


def joint_solver(parts: list, problem: FitProblem, ipopt: dict | None = None,
                 progress=None) -> tuple[EstimationSolver, dict]:
    """A solver of all segments together (a freed vehicle value is shared by every log) and
    the base fit's primal-dual point as its warm start: the one solver of a joint fit, or a new
    one over the independently solved segments (:func:`ocp.estimation.merged_warm`)."""
    if len(parts) == 1:
        return parts[0][0], parts[0][1].warm
    solver = EstimationSolver(EstimationTranscription(problem), ipopt, progress)
    return solver, merged_warm(parts)


class Refitter:
    """Refits of a base fit with shared vehicle values freed.  Over logs solved apart, one
    value is refitted by :func:`ocp.estimation.profile_fit` (each log in its own solver: the
    memory of the largest log, not of all together); several values, or a joint base fit, use
    the solver of all logs together (:func:`joint_solver`, built when first needed)."""

    def __init__(self, parts: list, problem: FitProblem, ipopt: dict | None = None):
        self.parts, self.problem, self.ipopt = parts, problem, ipopt
        self._joint: tuple | None = None

    @property
    def measured(self) -> tuple[str, ...]:
        return self.problem.measured

    def joint(self) -> tuple[EstimationSolver, dict]:
        if self._joint is None:
            self._joint = joint_solver(self.parts, self.problem, self.ipopt)
        return self._joint

    def fit(self, free: dict[str, tuple[float, float]], information: float | None = None
            ) -> FitResult:
        """The base fit with ``free`` (name -> bounds) freed, from the base optimum;
        ``information``: the score test's for a single value (the profile fit's first
        curvature)."""
        if len(self.parts) > 1 and len(free) == 1 and information:
            (name, bounds), = free.items()
            return profile_fit(self.parts, name, bounds, self.problem.free[name][0],
                               information)
        solver, warm = self.joint()
        return solver.solve(warm, free=free)


def _estimate(res: FitResult, name: str) -> dict:
    """A fitted value with its standard error and 95 % interval (1.96 standard errors)."""
    value, se = res.estimates[name], res.stderr(name)
    return {"magnitude": value, "stderr": se, "ci95": [value - 1.96 * se, value + 1.96 * se]}


def refit(refitter: Refitter, base: FitResult, candidate, critical: float, also: tuple = (),
          row: dict | None = None) -> dict:
    """Fit ``candidate``'s magnitude (free over its realistic range ``lo..hi``), everything
    else as in the base fit, started from the base fit's optimum; the candidates ``also``
    (effects added in earlier rounds) free with it, their magnitudes under ``together``.

    Returns the magnitude, its standard error and 95 % interval (Gauss-Newton covariance,
    ``1.96 sigma``), the chi^2 drop (the likelihood-ratio statistic: chi^2 with one degree of
    freedom when the candidate is absent and the model otherwise right), the per-channel NRMSE
    before and after, whether the magnitude ended on a limit of its realistic range (then it
    is no credible explanation: the data want more than a real car has), and the verdict
    ``significant``: drop above ``critical`` and not on a limit.
    """
    p = candidate.parameter
    res = refitter.fit({c.parameter: (c.lo, c.hi) for c in (candidate, *also)},
                       (row or {}).get("information"))
    if not res.stats["success"]:
        return {"converged": False, "status": res.stats["status"],
                "iterations": res.stats["iterations"]}
    est = _estimate(res, p)
    value = est["magnitude"]
    span = candidate.hi - candidate.lo
    on_limit = min(value - candidate.lo, candidate.hi - value) < 1e-3 * span
    before, after = channel_metrics(base), channel_metrics(res)
    drop_white = base.chi2 - res.chi2
    measured = refitter.measured
    r_base = significance.residual_vector(base.segments, measured)
    r_ref = significance.residual_vector(res.segments, measured)
    phi = significance.channel_dispersion(r_ref, len(measured), res.dof / res.n_residuals)
    drop = significance.scaled_drop(r_base, r_ref, phi)
    var_ratio = significance.scaled_statistic(row["_signature"], r_ref, phi)[1] \
        if row is not None and "_signature" in row else 1.0
    se = est["stderr"] * np.sqrt(var_ratio)
    est.update(stderr=se, ci95=[value - 1.96 * se, value + 1.96 * se])
    change = significance.largest_change(base.segments, res.segments)
    return {"converged": True, **est, "chi2_drop": drop, "chi2_drop_white": drop_white,
            "dispersion": dict(zip((n.removeprefix("meas_") for n in measured), phi.tolist())),
            "largest_change": change,
            "chi2_per_dof_after": res.chi2 / max(res.dof, 1.0), "on_limit": bool(on_limit),
            "significant": bool(drop > critical and not on_limit),
            "visible": bool(change["value"] >= VISIBLE),
            "nrmse_before": {c: m["nrmse"] for c, m in before.items()},
            "nrmse_after": {c: after[c]["nrmse"] for c in before if c in after},
            "rms_over_sigma_after": {c: after[c]["rms_over_sigma"] for c in before
                                     if c in after},
            "iterations": res.stats["iterations"], "solve_s": res.stats["solve_time_s"],
            "together": {c.name: {"parameter": c.parameter, **_estimate(res, c.parameter)}
                         for c in also},
            "_fit": res}


def refit_candidates(parts: list, problem: FitProblem, base: FitResult, rows: list[dict],
                     top: int = REFIT_TOP, ipopt: dict | None = None) -> tuple | None:
    """Refit the ``top`` candidates of the ranking ``rows`` one at a time and add the results
    to their rows (``refit``); ``rows[i]['refit']`` stays absent for the others.  Returns the
    joint solver and its warm start (:func:`joint_solver`) for further refits, or None."""

    if not rows:
        return None
    cands = {c.parameter: c for c in in_model(problem.model)}
    refitter = Refitter(parts, problem, ipopt)
    for r in rows[:top]:
        r["refit"] = refit(refitter, base, cands[r["parameter"]], r["critical"], row=r)
    return refitter


def add_effect(spec: VehicleSpec, parts: list, problem: FitProblem, base: FitResult,
               rows: list[dict], name: str, ipopt: dict | None = None,
               joint: tuple | None = None) -> dict:
    """``--add EFFECT``: the candidate ``name`` fitted (its refit from the ranking, or a refit
    now if it was not among the top ones, with the ranking's ``joint`` solver and warm start
    when given), and the vehicle-file changes that put it at the fitted magnitude
    (:func:`vehicle.candidates.changes`).

    Effects that earlier rounds of ``--add`` fitted into this vehicle file
    (:func:`mintime.fit.fitted.added_before`) are refitted together with it: each was fitted while
    the effect added now was missing, so its value carries part of that effect (a power limit
    fitted on a log whose car also had a heavier rotor), and holding it would leave that part
    in the residual."""

    row = next((r for r in rows if r["name"] == name), None)
    if row is None:
        raise InputError(f"--add {name}: this effect is not a candidate of this car's model; "
                         f"candidates: {', '.join(r['name'] for r in rows)}")
    cands = {c.name: c for c in _candidates(problem)}
    also = tuple(cands[n] for n in added_before(spec) if n in cands and n != name)
    if "refit" not in row or also:      # the row keeps it: the verdict is of the added fit
        row["refit"] = refit(joint or Refitter(parts, problem, ipopt), base, cands[name],
                             row["critical"], also, row)
    f = row["refit"]
    if not f["converged"]:
        raise SolveError(f"IPOPT did not converge fitting {name} ({f['status']} after "
                         f"{f['iterations']} iterations); no fitted file was written. Hint: "
                         "fit it on more logs or a manoeuvre that excites it")
    moved = {}
    for other, t in f["together"].items():
        moved.update(changes(spec, other, t["magnitude"]))
    return {"name": name, "parameter": row["parameter"], **f,
            "changes": {**moved, **changes(spec, name, f["magnitude"])}}


def separate_look_alikes(spec: VehicleSpec, rows: list[dict], v: dict,
                         options: Options) -> dict:
    """The manoeuvre that would tell the verdict's effect from its first look-alike
    (:func:`mintime.fit.separate.separating_manoeuvres`, both cars at their fitted magnitudes); the
    verdict's text says which."""

    by = {r["name"]: r for r in rows}
    a, b = by[v["effect"]], by[v["look_alikes"][0]]
    runs = separating_manoeuvres(spec, changes(spec, a["name"], a["refit"]["magnitude"]),
                                 changes(spec, b["name"], b["refit"]["magnitude"]),
                                 mesh_rate=options.mesh_rate)
    best = runs[0]
    tells = best["separation"] > v["critical"]
    v["text"] += (f"; to tell {a['name']} from {b['name']}, drive {best['description']} "
                  f"(the two fitted cars differ there by chi^2 {best['separation']:.0f})"
                  if tells else f"; none of the standard manoeuvres tells {a['name']} from "
                  f"{b['name']} (largest separation chi^2 {best['separation']:.1f})")
    return {"effects": [a["name"], b["name"]], "best": best if tells else None,
            "manoeuvres": runs}


def _candidates(problem: FitProblem) -> list:
    return in_model(problem.model)


def verdict(rows: list[dict], base: FitResult, alpha: float) -> dict:
    """What the refitted candidates say, in words and as figures.

    The rule: a candidate explains a significant part of the residual when its refit's chi^2
    drop exceeds the Bonferroni critical value over all candidates ranked (each drop is chi^2
    with one degree of freedom when that candidate is absent, so the chance that any passes by
    noise alone -- the false-alarm rate -- is at most ``alpha``) and its magnitude is inside its
    realistic range.  The remainder after the best candidate is reported as unexplained when
    its chi^2 per degree of freedom is still above 1 by more than three of its standard errors
    (sqrt(2 / dof)): part of the misfit is then something no candidate covers.  Two
    significant candidates are look-alikes on these logs when their refits' chi^2 differ by
    less than the critical value (the first-order ``look_alikes`` of the ranking, parallel
    signatures, only say where to look).
    """
    done = [r for r in rows if r.get("refit", {}).get("converged")]
    crit = rows[0]["critical"] if rows else float("nan")
    best = max(done, key=lambda r: r["refit"]["chi2_drop"], default=None)
    stat = [r for r in done if r["refit"]["significant"]]
    sig = [r for r in stat if r["refit"].get("visible", True)]
    out = {"rule": f"chi^2 drop > {crit:.2f} (alpha {alpha:g}, Bonferroni over {len(rows)} "
                   "candidates, each channel weighted by its dispersion) with the magnitude "
                   "inside its realistic range, moving some fitted channel by at least its "
                   "noise", "false_alarm_rate": alpha, "critical": crit, "effect": None,
           "chi2_per_dof_before": base.chi2_per_dof}
    if not sig:
        drop = best["refit"]["chi2_drop"] if best else 0.0
        out["text"] = (f"no effect explains a significant part of the residual (largest chi^2 "
                       f"drop {drop:.1f} <= {crit:.1f}" +
                       (f", {best['name']}" if best else "") + ")")
        if stat:
            top = max(stat, key=lambda r: r["refit"]["chi2_drop"])
            ch = top["refit"]["largest_change"]
            out["text"] = (f"no effect is a finding: {top['name']} is significant (chi^2 drop "
                           f"{top['refit']['chi2_drop']:.1f} > {crit:.1f}, {top['parameter']} = "
                           f"{top['refit']['magnitude']:.4g}) but moves no fitted channel by "
                           f"as much as its noise (largest {ch['value']:.2f} sigma, "
                           f"{ch['channel']}); logs nearer the limit where it acts would show "
                           "it")
        remainder = base.chi2_per_dof
    else:
        top = max(sig, key=lambda r: r["refit"]["chi2_drop"])
        f = top["refit"]
        out["effect"] = top["name"]
        out["text"] = (f"{top['name']} explains a significant part of the residual: "
                       f"{top['parameter']} = {f['magnitude']:.4g} (95 % {f['ci95'][0]:.4g} .. "
                       f"{f['ci95'][1]:.4g}), chi^2 drop {f['chi2_drop']:.1f} > {crit:.1f}")
        # Told apart by these logs only if the best fit's chi^2 is below the other's by more
        # than the critical value (a likelihood-ratio test between the two refits).
        alike = [r["name"] for r in sig if r is not top and
                 r["refit"]["chi2_drop"] > f["chi2_drop"] - crit]
        out["look_alikes"] = alike
        if alike:
            out["text"] += (f"; but {', '.join(alike)} fit(s) these logs as well (chi^2 within "
                            f"{crit:.1f}): these logs cannot tell them apart")
        remainder = f["chi2_per_dof_after"]
    dof = max(base.dof, 1.0)
    out["chi2_per_dof_after"] = remainder
    out["unexplained"] = bool(remainder > 1.0 + 3.0 * np.sqrt(2.0 / dof))
    if out["unexplained"]:
        out["text"] += (f"; a remainder no candidate explains is left (chi^2 per degree of "
                        f"freedom {remainder:.2f} after the best candidate)")
    return out


def _metrics(model: np.ndarray, data: np.ndarray, resid: np.ndarray, sigma: float) -> dict:
    ok = np.isfinite(resid)
    err = (model - data)[ok]
    rms = float(np.sqrt(np.mean(err**2))) if ok.any() else float("nan")
    rng = float(np.ptp(data[ok])) if ok.any() else float("nan")
    return {"rms": rms, "nrmse": rms / rng if rng > 0 else float("nan"),
            "rms_over_sigma": float(np.sqrt(np.mean(resid[ok] ** 2))) if ok.any() else
            float("nan"), "sigma": sigma, "chi2": float(np.sum(resid[ok] ** 2)),
            "n": int(ok.sum()), "bias_over_sigma": float(np.mean(resid[ok])) if ok.any() else
            float("nan")}


def analyse(corr: Correlation) -> None:
    """Fill the figures, stretches, envelope bins and findings of ``corr``."""
    all_r: dict[str, list] = {}
    for log, sf in zip(corr.logs, corr.fit.segments):
        per = {}
        for name, r in sf.residual.items():
            ch = name.removeprefix("meas_")
            per[ch] = _metrics(sf.model[name], sf.data[name], r, sf.sigma[name])
            all_r.setdefault(ch, []).append((sf.model[name], sf.data[name], r, sf.sigma[name]))
        offsets = {k.split(":", 1)[1]: _offset_entry(corr, k, v)
                   for k, v in corr.fit.estimates.items() if k.startswith(sf.name + ":")}
        corr.per_log[sf.name] = {"channels": per, "offsets": offsets, **corr.mesh[sf.name]}
        corr.stretches += failing_stretches(log, sf, corr.options)
    for ch, parts in all_r.items():
        m, d, r = (np.concatenate([p[i] for p in parts]) for i in range(3))
        corr.channels[ch] = _metrics(m, d, r, float(np.mean([p[3] for p in parts])))
    corr.envelope = envelope(corr)
    corr.findings = offsets_at_bound(corr) + findings(corr)


OFFSET_OF = {o.offset: o for o in OBSERVATIONS if o.offset}


def _offset_entry(corr: Correlation, key: str, value: float) -> dict:
    """A fitted sensor offset: value, standard error, prior, bound and whether it is on it."""
    o = OFFSET_OF.get(key.split(":", 1)[1])
    out = {"value": value, "stderr": corr.fit.stderr(key)}
    if o is not None:
        prior = corr.options.prior(o.channel)
        bound = OFFSET_BOUND * prior
        out.update(prior_sigma=prior, bound=bound, at_bound=bool(abs(value) > bound * 0.999))
    return out


def offsets_at_bound(corr: Correlation) -> list[str]:
    """Findings for the sensor offsets that ended on their bounds."""
    lines = []
    for name, info in corr.per_log.items():
        for key, o in info["offsets"].items():
            if o.get("at_bound"):
                ch = OFFSET_OF[key].channel
                lines.append(f"{ch} of {name}: its sensor offset is on its bound "
                             f"({o['value']:+.3g} {BY_CHANNEL[ch].unit}, {OFFSET_BOUND:g} x its "
                             f"prior sigma {o['prior_sigma']:.3g}): the log differs from the model "
                             "by more than a sensor offset can; check the channel's sign, unit "
                             "and mounting, or the model (--offset-prior widens the prior)")
    return lines


def operating(log, sf) -> dict[str, np.ndarray]:
    """Measured speed, a_y, a_x and distance at the fit's measurement times."""
    t = sf.t
    ch = log.channels
    speed = np.interp(t, log.t, ch["speed"])
    if "ay" in ch:
        ay = np.interp(t, log.t, ch["ay"])
    else:
        ay = speed * np.interp(t, log.t, ch["yaw_rate"])
    ax = np.interp(t, log.t, ch["ax"]) if "ax" in ch else np.gradient(speed, t)
    dist = np.concatenate([[0.0], np.cumsum(np.diff(log.t) * 0.5 * (ch["speed"][1:] +
                                                                   ch["speed"][:-1]))])
    return {"speed": speed, "ay": ay, "ax": ax, "distance": np.interp(t, log.t, dist)}


def _runs(mask: np.ndarray, bridge: int = 1) -> list[tuple[int, int]]:
    """Index ranges [i, j] of True runs in ``mask``, gaps of up to ``bridge`` samples joined."""
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > bridge + 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    ends = np.concatenate([idx[breaks], [idx[-1]]])
    return list(zip(starts.tolist(), ends.tolist()))


def failing_stretches(log, sf, options: Options) -> list[dict]:
    """Where the normalised residual of a channel stays beyond ``options.threshold`` for at
    least ``options.min_duration``: merged over channels, with the operating point."""
    op = operating(log, sf)
    spans = []
    for name, r in sf.residual.items():
        bad = np.nan_to_num(np.abs(r)) > options.threshold
        for i, j in _runs(bad):
            if sf.t[j] - sf.t[i] + (sf.t[1] - sf.t[0]) >= options.min_duration:
                spans.append([i, j, {name.removeprefix("meas_")}])
    spans.sort()
    merged = []
    for i, j, chans in spans:
        if merged and i <= merged[-1][1] + 1:
            merged[-1][1] = max(merged[-1][1], j)
            merged[-1][2] |= chans
        else:
            merged.append([i, j, set(chans)])
    out = []
    for i, j, chans in merged:
        sl = slice(i, j + 1)
        worst = {c: float(np.nanmax(np.abs(sf.residual[f"meas_{c}"][sl]))) for c in chans}
        out.append({"log": sf.name, "t_start": float(sf.t[i]), "t_end": float(sf.t[j]),
                    "s_start": float(op["distance"][i]), "s_end": float(op["distance"][j]),
                    "speed_mean": float(np.mean(op["speed"][sl])),
                    "ay_mean": float(np.mean(op["ay"][sl])),
                    "abs_ay_mean": float(np.mean(np.abs(op["ay"][sl]))),
                    "ax_mean": float(np.mean(op["ax"][sl])),
                    "channels": sorted(chans), "max_abs_residual": worst})
    return out


SPEED_BIN, ACC_BIN = 5.0, 0.25 * G   # m/s, m/s^2


def envelope(corr: Correlation) -> dict:
    """Residuals binned over the operating envelope: per channel and per bin of speed, |a_y| and
    a_x, the count, the mean and the RMS of the normalised residual (lateral channels signed
    with the turn, so positive means the model overpredicts the magnitude)."""
    rows = {"speed": [], "abs_ay": [], "ax": []}
    res: dict[str, list] = {}
    channels = [n.removeprefix("meas_") for n in dict.fromkeys(
        n for sf in corr.fit.segments for n in sf.residual)]
    for log, sf in zip(corr.logs, corr.fit.segments):
        op = operating(log, sf)
        rows["speed"].append(op["speed"])
        rows["abs_ay"].append(np.abs(op["ay"]))
        rows["ax"].append(op["ax"])
        turn = np.sign(op["ay"])
        for ch in channels:     # a channel this log lacks (absent, excluded): NaN, not fitted
            r = sf.residual.get(f"meas_{ch}", np.full(len(sf.t), np.nan))
            res.setdefault(ch, []).append(r * turn if BY_CHANNEL[ch].lateral else r)
    op = {k: np.concatenate(v) for k, v in rows.items()}
    out = {}
    for axis, width in (("speed", SPEED_BIN), ("abs_ay", ACC_BIN), ("ax", ACC_BIN)):
        edges = np.arange(np.floor(op[axis].min() / width), np.ceil(op[axis].max() / width) + 1)
        edges = edges * width if len(edges) > 1 else np.array([0.0, width])
        which = np.clip(np.digitize(op[axis], edges) - 1, 0, len(edges) - 2)
        table = {}
        for ch, parts in res.items():
            r = np.concatenate(parts)
            cells = []
            for b in range(len(edges) - 1):
                sel = (which == b) & np.isfinite(r)
                cells.append({"lo": float(edges[b]), "hi": float(edges[b + 1]),
                              "n": int(sel.sum()),
                              "mean": float(np.mean(r[sel])) if sel.any() else None,
                              "rms": float(np.sqrt(np.mean(r[sel] ** 2))) if sel.any() else None})
            table[ch] = cells
        out[axis] = table
    return out


def findings(corr: Correlation, min_count: int = 20, level: float = 2.0) -> list[str]:
    """Sentences saying where in the envelope the model does not hold, worst first.

    A bin fails for a channel when its mean normalised residual exceeds ``level`` in magnitude
    (a bias of two noise standard deviations, sustained over at least ``min_count`` samples);
    neighbouring failing bins of the same sign make one sentence, which also says how many of
    the channel's other populated bins hold.
    """
    lines = []
    unit = {"speed": ("m/s", 1.0), "abs_ay": ("g", G), "ax": ("g", G)}
    label = {"speed": "speed", "abs_ay": "|a_y|", "ax": "a_x"}
    for axis, table in corr.envelope.items():
        u, f = unit[axis]
        for ch, cells in table.items():
            full = [c for c in cells if c["n"] >= min_count]
            bad = [abs(c["mean"]) > level for c in full]
            groups, run = [], []
            for c, is_bad in zip(full, bad):
                if is_bad and (not run or (np.sign(c["mean"]) == np.sign(run[-1]["mean"]) and
                                           np.isclose(c["lo"], run[-1]["hi"]))):
                    run.append(c)
                    continue
                if run:
                    groups.append(run)
                run = [c] if is_bad else []
            if run:
                groups.append(run)
            n_ok = len(full) - sum(bad)
            for g in groups:
                worst = max((c["mean"] for c in g), key=abs)
                word = "overpredicts" if worst > 0 else "underpredicts"
                lines.append((abs(worst), f"{ch}: the model {word} it at {label[axis]} "
                                          f"{g[0]['lo'] / f:.2f}-{g[-1]['hi'] / f:.2f} {u} "
                                          f"(mean residual {worst:+.1f} sigma; {n_ok} of "
                                          f"{len(full)} bins hold)"))
    return [text for _, text in sorted(lines, key=lambda x: -x[0])]
