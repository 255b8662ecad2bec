"""Driven manoeuvres for synthetic logs: open- and closed-loop driver inputs through the model.

The minimum-time runs of :mod:`mintime.fit.synth` (``skidpad``, ``acceleration``) need an OCP; the
manoeuvres here need none.  A *driver* -- a function of the time and the states, at the log's
sample rate (a digital driver holding each input's rate for one sample) -- sets the steering
wheel angle, throttle and brake pedal force, and the time-domain vehicle model
(:func:`vehicle.model.build_vehicle`, with the ground pose of :func:`ocp.simulate.add_planar_pose`)
is integrated by IDAS (tolerance 1e-8) over each sample.  The model's controls are the input
rates, bounded by the vehicle file's driver limits; a driver's target is reached at the rate
needed, clipped to those limits.  Manoeuvres (:data:`PARAMS` lists every option, its default
and range):

``steady_circle``
    Constant-radius test with the speed ramped slowly (ISO 4138, "constant radius" method): a
    path controller holds the circle of radius ``radius`` (> 0 a left turn) -- the yaw-rate
    reference is the circle's ``v / R`` plus a second-order correction of the distance and
    heading errors, ``r_ref = v (1/R + e / l^2 + 2 o / l)`` (``e`` outward distance error, ``o``
    outward heading error of the velocity, ``l`` the preview length: critically damped error
    dynamics ``e'' + 2 (v/l) e' + (v/l)^2 e = 0``), and a proportional-integral yaw-rate loop
    from the Ackermann feed-forward steers to it.  A PI speed loop ramps ``v_ref = speed + ramp
    t``.  The run stops when the car can no longer hold the radius (distance error above
    ``tolerance``, the steering wheel at its stop, or a side-slip above 0.2 rad) -- or, with
    ``past`` > 0, that many seconds after the distance error first passed ``tolerance`` (the
    limit, ``limit_time_s`` of the truth), the speed still ramping and the path controller's
    steering saturated at the lock of the largest lateral acceleration, the car running wide
    at its limit (:func:`circle_driver`).
``coastdown``
    From ``speed`` straight ahead, throttle and brakes off, until the speed falls to
    ``end_speed`` or ``duration`` has passed (SAE J2263 coast-down).  The driver lifts off at
    the log's first sample, or ``lift`` seconds before it (then every logged pedal sample is
    0).
``step_steer``
    At ``speed`` held by the PI speed loop, straight for ``t_step``, then the steering wheel
    ramps to ``steer`` in ``rise_time`` and is held (ISO 7401 step steer input).
``braking``
    At ``speed`` for ``cruise`` seconds (the speed loop), then throttle off and the pedal force
    ramped at ``pedal_rate`` to ``pedal_force`` and held until the speed falls to ``end_speed``
    (straight-line braking; the stop ends the run).
``launch``
    From a rolling start at ``speed``, the pedal floored at the file's throttle rate, an ECU
    traction limiter at every 100 Hz sample: an on/off torque cut with hysteresis on the
    driven wheels' slip ratio ``kappa = omega R / v_x - 1`` (cut above ``slip_target +
    band/2``, torque back below ``slip_target - band/2``); at ``lift_speed`` the torque
    request steps to 0 within one sample and the car coasts for ``coast`` seconds.  The logged
    ``throttle`` is the ECU's torque request after the limiter (what the inverter is told,
    what loggers record), so a model without traction control can follow the log if its
    throttle may move that fast; the log's model is built with the throttle's rate limit
    raised to one full step per sample (:func:`launch_model`).  Default car, default options:
    16 cuts from 0.11 s to 1.07 s (6 to 15.6 m/s: above that the downforce gives the rear
    tyres the grip), lift-off at 2.16 s at 25.05 m/s, 3.66 s in all.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Callable

import casadi as ca
import numpy as np

from ocp.errors import InputError
from ocp.model import Model
from ocp.simulate import add_planar_pose, consistent_algebraics, quiet_stderr
from vehicle.context import suggest
from vehicle.model import build_vehicle
from vehicle.parameters import VehicleSpec


@dataclass(frozen=True)
class Option:
    """One option of a manoeuvre: default, range [lo, hi] (SI) and what it is."""

    default: float
    lo: float
    hi: float
    unit: str
    doc: str


PARAMS: dict[str, dict[str, Option]] = {
    "steady_circle": {
        "radius": Option(15.0, -200.0, 200.0, "m", "circle radius, > 0 left turn (|R| >= 5)"),
        "speed": Option(8.0, 5.0, 30.0, "m/s", "speed at the start of the ramp"),
        "ramp": Option(0.1, 0.02, 1.0, "m/s^2", "rate of the speed ramp (slow: quasi-steady)"),
        "duration": Option(150.0, 10.0, 600.0, "s", "longest run (it ends at the limit)"),
        "tolerance": Option(0.5, 0.1, 5.0, "m", "distance from the circle that ends the run"),
        "preview": Option(6.0, 1.0, 50.0, "m", "preview length l of the path controller"),
        "past": Option(0.0, 0.0, 10.0, "s", "ramp continued past the limit, the car leaving "
                       "the circle (0: the run ends at the limit)"),
    },
    "coastdown": {
        "speed": Option(25.0, 8.0, 40.0, "m/s", "speed at the start"),
        "end_speed": Option(5.0, 2.0, 30.0, "m/s", "speed that ends the run"),
        "duration": Option(60.0, 1.0, 600.0, "s", "longest run"),
        "lift": Option(0.0, 0.0, 0.5, "s", "lift-off this long before the log starts (0: at "
                       "its first sample, the throttle falling over the first 50 ms)"),
    },
    "step_steer": {
        "speed": Option(15.0, 5.0, 35.0, "m/s", "speed, held by the speed loop"),
        "steer": Option(0.08, -1.5, 1.5, "rad", "steering wheel step, > 0 left (a_y ~4 m/s^2)"),
        "rise_time": Option(0.15, 0.0, 2.0, "s", "time of the steering ramp (ISO 7401: fast)"),
        "t_step": Option(1.0, 0.2, 20.0, "s", "straight running before the step"),
        "duration": Option(12.0, 1.0, 600.0, "s", "length of the run"),
    },
    "braking": {
        "speed": Option(25.0, 6.0, 40.0, "m/s", "speed before braking"),
        "cruise": Option(2.0, 0.2, 30.0, "s", "constant-speed running before braking"),
        "pedal_force": Option(400.0, 10.0, 1000.0, "N", "held brake pedal force"),
        "pedal_rate": Option(2000.0, 100.0, 10000.0, "N/s", "rate of the pedal force ramp"),
        "end_speed": Option(3.0, 1.0, 20.0, "m/s", "speed that ends the run"),
    },
    "launch": {
        "speed": Option(6.0, 5.0, 15.0, "m/s", "rolling-start speed (from correlate's "
                        "lowest fitted speed, 5 m/s)"),
        "slip_target": Option(0.10, 0.03, 0.25, "-", "traction limiter's rear slip ratio "
                              "target"),
        "band": Option(0.04, 0.0, 0.1, "-", "hysteresis band of the limiter: cut above "
                       "target + band/2, torque back below target - band/2"),
        "lift_speed": Option(25.0, 8.0, 30.0, "m/s", "speed at which the driver lifts off"),
        "coast": Option(1.5, 0.2, 10.0, "s", "coasting after the lift-off"),
        "duration": Option(30.0, 1.0, 120.0, "s", "longest run"),
    },
}
DRIVEN = tuple(PARAMS)
RATE = 100.0            # Hz: driver and log samples
SLIP_LIMIT = 0.2        # rad: side-slip at which the car has spun (the run ends)
HOLD = 5                # samples per driver update (20 Hz)
SETTLE = 1.0            # s: run before t = 0 from the rolling start, not logged
LAUNCH_GAIN = 3.0       # m/s: least speed gained by a launch before its lift-off


def options(manoeuvre: str, given: dict) -> dict[str, float]:
    """The manoeuvre's options: defaults replaced by ``given``; InputError naming an unknown
    option (with the close match), a value that is no number or is out of range."""
    table = PARAMS[manoeuvre]
    out = {k: o.default for k, o in table.items()}
    for key, value in given.items():
        if key not in table:
            raise InputError(f"{manoeuvre} has no option {key!r}{suggest(key, table)}; options: "
                             f"{', '.join(table)}")
        o = table[key]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                not np.isfinite(value):
            raise InputError(f"--param {key}={value!r} must be a number [{o.unit}]")
        if not o.lo <= value <= o.hi:
            raise InputError(f"--param {key}={value:g} is outside {o.lo:g}..{o.hi:g} {o.unit} "
                             f"({o.doc})")
        out[key] = float(value)
    if manoeuvre == "launch" and out["lift_speed"] < out["speed"] + LAUNCH_GAIN:
        raise InputError(f"--param lift_speed={out['lift_speed']:g} m/s must be at least "
                         f"{LAUNCH_GAIN:g} m/s above speed={out['speed']:g} m/s (the launch "
                         "needs a run before the lift-off)")
    if manoeuvre == "steady_circle" and abs(out["radius"]) < 5.0:
        raise InputError(f"--param radius={out['radius']:g} m: |radius| must be at least 5 m "
                         "(> 0 a left turn, < 0 a right turn)")
    return out


def describe(manoeuvre: str, opts: dict) -> str:
    """The manoeuvre in words, for a user told which run to drive (``opts`` complete, as
    :func:`options` gives them): e.g. 'a coast-down from 25 m/s'."""
    o = opts
    if manoeuvre == "steady_circle":
        side = "left" if o["radius"] > 0 else "right"
        past = f" and {o['past']:g} s past it" if o.get("past", 0.0) > 0 else ""
        return (f"a steady circle of radius {abs(o['radius']):g} m ({side}), the speed ramped "
                f"from {o['speed']:g} m/s at {o['ramp']:g} m/s^2 to the limit{past}")
    if manoeuvre == "coastdown":
        return f"a coast-down from {o['speed']:g} m/s to {o['end_speed']:g} m/s"
    if manoeuvre == "step_steer":
        return (f"a step steer of {np.degrees(o['steer']):.3g} deg at the steering wheel at "
                f"{o['speed']:g} m/s")
    if manoeuvre == "braking":
        return (f"a straight-line stop from {o['speed']:g} m/s with {o['pedal_force']:g} N on "
                "the brake pedal")
    if manoeuvre == "launch":
        return (f"a launch from {o['speed']:g} m/s at full throttle with a traction limiter "
                f"(rear slip target {o['slip_target']:g}), lifting off at "
                f"{o['lift_speed']:g} m/s and coasting {o['coast']:g} s")
    raise InputError(f"unknown driven manoeuvre {manoeuvre!r}; give one of {', '.join(DRIVEN)}")


Driver = Callable[[float, dict], "dict[str, float] | str"]


class ClosedLoop:
    """The vehicle model with its ground pose, integrated one driver update at a time.

    Parameters
    ----------
    model : Model
        The time-domain vehicle model.
    p : array
        Its parameter vector.
    dt : float
        Sample time of the log [s].
    hold : int
        Samples per driver update: the driver acts at ``1 / (hold dt)`` (20 Hz by default, a
        quick human driver's bandwidth is a few Hz) and each input's rate is held between
        updates (one IDAS call per update: a restart of IDAS costs more than its steps).
    """

    def __init__(self, model: Model, p: np.ndarray, dt: float = 1.0 / RATE, hold: int = HOLD):
        self.model, self.sim, self.p, self.dt = model, add_planar_pose(model), np.asarray(p), dt
        self.hold, self.dt_driver = hold, hold * dt
        sim = self.sim
        xs, zs = ca.SX.sym("x", len(sim.states)), ca.SX.sym("z", len(sim.algebraics))
        us, ps = ca.SX.sym("u", len(sim.controls)), ca.SX.sym("p", len(sim.parameters))
        dae = {"x": xs, "z": zs, "p": ca.vertcat(us, ps), "ode": sim.f(xs, us, zs, ps),
               "alg": sim.g(xs, us, zs, ps)}
        grid = [dt * (i + 1) for i in range(hold)]
        self.step = ca.integrator("step", "idas", dae, 0.0, grid, {
            "abstol": 1e-8, "reltol": 1e-8, "disable_internal_warnings": True})
        self.states = sim.names("states")
        self.bounds = {v.name: (v.lb, v.ub) for v in sim.states}

    def run(self, x0: dict[str, float], driver: Driver, duration: float, settle: float = 0.0
            ) -> tuple[dict[str, np.ndarray], str | None]:
        """Integrate from ``x0`` (states by name, others 0) for up to ``duration`` seconds.

        The run starts at ``t = -settle``: the driver holds the start condition while the wheel
        slips and the side-slip settle from ``x0`` (a rolling start is no equilibrium), and
        only ``t >= 0`` is returned.

        ``driver(t, states)`` returns the input targets (``delta_sw``, ``throttle``,
        ``f_brake_pedal``; missing ones held) for the next update, or a string: the
        reason to end the run there.  Returns the channels (``t``, every state, algebraic and
        output) and None, or the reason the run ended early (the driver's, or where IDAS
        stopped: the car spun, a wheel locked).
        """
        x = np.array([float(x0.get(n, 0.0)) for n in self.states])
        u = np.zeros(len(self.sim.controls))
        z_guess = np.array([x0.get("v_x", 0.0) * x0.get("psi_dot", 0.0) if v.name == "a_y"
                            else 0.0 for v in self.sim.algebraics])
        z = consistent_algebraics(self.sim, x, u, self.p, z_guess)
        X, Z, U, reason = [x], [z], [], None
        for k in range(int(np.ceil((duration + settle) / self.dt_driver - 1e-9))):
            t = k * self.dt_driver - settle
            target = driver(t, dict(zip(self.states, x)))
            if isinstance(target, str):
                reason = f"{target} at t = {t:.2f} s"
                break
            u = self._rates(x, target)
            try:
                with quiet_stderr():
                    res = self.step(x0=x, z0=z, p=np.concatenate([u, self.p]))
            except RuntimeError as exc:
                status = re.search(r"IDA_[A-Z_]+", str(exc))
                reason = f"the integrator stopped at t = {t:.2f} s (IDAS: " \
                         f"{status.group(0) if status else 'failed'}; the car spun or a wheel " \
                         "locked)"
                break
            xs, zs = np.array(res["xf"]), np.array(res["zf"])
            X += list(xs.T)
            Z += list(zs.T)
            U += [u] * self.hold
            x, z = xs[:, -1], zs[:, -1]
        U.append(U[-1] if U else u)
        ch = self._channels(np.array(X).T, np.array(Z).T, np.array(U).T)
        keep = (ch["t"] >= settle - 1e-9) & (ch["t"] <= settle + duration + 1e-9)
        return {k: v[keep] - (settle if k == "t" else 0.0) for k, v in ch.items()}, reason

    def _rates(self, x: np.ndarray, target: dict[str, float]) -> np.ndarray:
        """Control vector: the input rates reaching ``target`` at the next driver update,
        within the rate limits."""
        u = np.zeros(len(self.sim.controls))
        for i, c in enumerate(self.sim.controls):
            name = c.name.removesuffix("_rate")
            if name not in target:
                continue
            lo, hi = self.bounds[name]
            now = x[self.states.index(name)]
            goal = float(np.clip(target[name], lo, hi))
            u[i] = float(np.clip((goal - now) / self.dt_driver, c.lb, c.ub))
        return u

    def _channels(self, X: np.ndarray, Z: np.ndarray, U: np.ndarray) -> dict[str, np.ndarray]:
        n = X.shape[1]
        ch = {"t": np.arange(n) * self.dt}
        ch.update({v.name: X[i] for i, v in enumerate(self.sim.states)})
        ch.update({v.name: Z[i] for i, v in enumerate(self.sim.algebraics)})
        outs = self.sim.outputs.map(n)(X, U, Z, np.repeat(self.p[:, None], n, 1))
        outs = outs if isinstance(outs, (list, tuple)) else [outs]
        for name, val in zip(self.sim.outputs.name_out(), outs):
            ch.setdefault(name, np.array(val).ravel())
        return ch


# --- drivers -----------------------------------------------------------------------------------

class SpeedLoop:
    """PI throttle loop holding ``v_ref(t)``: the throttle that gives the drive force
    ``m (k_p e + k_i int e)`` plus the feed-forward of the drag (gains from the car: the drive
    force per unit throttle is ``T_max G eta / R``; closed-loop bandwidth about 4 rad/s)."""

    def __init__(self, spec: VehicleSpec, v_ref: Callable[[float], float], dt: float):
        self.spec, self.v_ref, self.dt, self.integral = spec, v_ref, dt, 0.0
        self.force_per_throttle = spec["motor_torque_max"] * spec["gear_ratio"] * \
            spec["drivetrain_efficiency"] / spec["tyre_radius"]

    def __call__(self, t: float, v: float) -> float:
        s = self.spec
        err = self.v_ref(t) - v
        self.integral = float(np.clip(self.integral + err * self.dt, -20.0, 20.0))
        drag = 0.5 * s["air_density"] * s["cda"] * v**2 if s["aero"] else 0.0
        force = drag + s["mass"] * (4.0 * err + 4.0 * self.integral)
        return float(np.clip(force / self.force_per_throttle, 0.0, 1.0))


def _steering_ratio(spec: VehicleSpec) -> float:
    """Steering wheel angle per mean front road-wheel angle (``steering_arm / c_factor``)."""
    return spec["steering_arm"] / spec["c_factor"]


def _speed(x: dict) -> float:
    return float(np.hypot(x["v_x"], x["v_y"]))


def circle_driver(spec: VehicleSpec, o: dict, dt: float, marks: dict | None = None) -> Driver:
    """The path and speed loops of ``steady_circle`` (see the module docstring).

    With ``o["past"] > 0`` the first driver update with the distance error above ``tolerance``
    is the limit (``marks["limit_time_s"]``, its log time, and ``limit_speed_mps``); the loops go
    on for ``past`` seconds -- the speed demand still ramping, the path controller steering
    for the circle the car is leaving -- unless the car spins first.  Past the limit the
    controller's output saturates at the steering wheel angle of the largest lateral
    acceleration ``v r`` before it (``marks["held_lock_rad"]``; its integral stops, an
    anti-windup): past the front tyres' peak more lock turns the car less, and a driver at the
    limit holds that lock (uncapped, the controller winds the wheel to its stop within 0.4 s
    and the front tyres slide, a_y 13 % down, on the default car).
    """
    marks = {} if marks is None else marks
    R, sign = abs(o["radius"]), float(np.sign(o["radius"]))
    centre = np.array([0.0, o["radius"]])
    L, ratio, l_p = spec["wheelbase"], _steering_ratio(spec), o["preview"]
    speed = SpeedLoop(spec, lambda t: o["speed"] + o["ramp"] * max(t, 0.0), dt)
    sw_max = spec["steering_wheel_max"]
    state = {"integral": 0.0, "a_y_peak": 0.0, "lock": sw_max, "limit": ""}

    def drive(t: float, x: dict) -> dict | str:
        v = _speed(x)
        rho = np.array([x["x_pos"], x["y_pos"]]) - centre
        dist = float(np.hypot(*rho))
        e = dist - R
        course = x["psi"] + np.arctan2(x["v_y"], x["v_x"])
        tangent = np.arctan2(sign * rho[0], -sign * rho[1])
        o_out = -sign * float(np.angle(np.exp(1j * (course - tangent))))
        past = "limit_time_s" in marks
        if t > 0.0 and abs(e) > o["tolerance"] and not past:
            held = f"the car could no longer hold the radius ({e:+.2f} m off the circle)"
            if o["past"] <= 0.0:
                return held
            past, state["limit"] = True, f"{held} at t = {t:.2f} s"
            marks.update(limit_time_s=round(float(t), 6), limit_speed_mps=float(v),
                         held_lock_rad=float(state["lock"]))
        if past and t >= marks["limit_time_s"] + o["past"] - 1e-9:
            return (f"{state['limit']}; ran {o['past']:g} s past the limit ({e:+.2f} m off "
                    "the circle)")
        if abs(np.arctan2(x["v_y"], x["v_x"])) > SLIP_LIMIT:
            return "the car spun (side-slip above 0.2 rad)"
        if t > 0.0 and not past and sign * v * x["psi_dot"] > state["a_y_peak"]:
            state.update(a_y_peak=sign * v * x["psi_dot"], lock=abs(x["delta_sw"]))
        r_ref = sign * v * (1.0 / R + e / l_p**2 + 2.0 * o_out / l_p)
        err = r_ref - x["psi_dot"]
        gain = ratio * L / max(v, 1.0)          # steering wheel per yaw rate, kinematic
        state["integral"] += err * dt
        sw = sign * ratio * L / R + gain * (1.0 * err + 4.0 * state["integral"])
        if past and abs(sw) > state["lock"]:
            state["integral"] -= err * dt
            sw = sign * state["lock"]
        if t > 0.0 and abs(sw) >= sw_max:
            return "the steering wheel reached its stop"
        return {"delta_sw": sw, "throttle": speed(t, v), "f_brake_pedal": 0.0}
    return drive


def coast_driver(spec: VehicleSpec, o: dict, dt: float) -> Driver:
    """Inputs off (before ``t = -lift`` the speed held); the run ends at ``end_speed``.

    With ``lift`` >= one driver update (50 ms) the throttle has reached 0 when the log
    starts: every logged pedal sample is the released pedal.
    """
    speed = SpeedLoop(spec, lambda t: o["speed"], dt)

    def drive(t: float, x: dict) -> dict | str:
        if t < -o["lift"]:
            return {"delta_sw": 0.0, "throttle": speed(t, _speed(x)), "f_brake_pedal": 0.0}
        if _speed(x) <= o["end_speed"]:
            return f"the speed fell to {o['end_speed']:g} m/s"
        return {"delta_sw": 0.0, "throttle": 0.0, "f_brake_pedal": 0.0}
    return drive


def step_driver(spec: VehicleSpec, o: dict, dt: float) -> Driver:
    """Steering ramp to ``steer`` over ``rise_time`` after ``t_step``; speed held."""
    speed = SpeedLoop(spec, lambda t: o["speed"], dt)

    def drive(t: float, x: dict) -> dict:
        frac = 1.0 if o["rise_time"] <= 0 else (t + dt - o["t_step"]) / o["rise_time"]
        sw = o["steer"] * float(np.clip(frac, 0.0, 1.0)) if t + dt > o["t_step"] > 0 else 0.0
        return {"delta_sw": sw, "throttle": speed(t, _speed(x)), "f_brake_pedal": 0.0}
    return drive


def braking_driver(spec: VehicleSpec, o: dict, dt: float) -> Driver:
    """Cruise at ``speed``, then throttle off and the pedal force ramped and held."""
    speed = SpeedLoop(spec, lambda t: o["speed"], dt)

    def drive(t: float, x: dict) -> dict | str:
        v = _speed(x)
        if t < o["cruise"]:
            return {"delta_sw": 0.0, "throttle": speed(t, v), "f_brake_pedal": 0.0}
        if v <= o["end_speed"]:
            return f"the car slowed to {o['end_speed']:g} m/s"
        force = min(o["pedal_force"], o["pedal_rate"] * (t + dt - o["cruise"]))
        return {"delta_sw": 0.0, "throttle": 0.0, "f_brake_pedal": force}
    return drive


def rear_slip(spec: VehicleSpec, x: dict) -> float:
    """The larger slip ratio of the driven wheels as the ECU computes it from the wheel speeds
    and the car's speed: ``kappa = omega R / v_x - 1`` (ISO 8855; the model's own slip has the
    wheel's forward speed floored at 1 m/s, the same above ~2 m/s)."""
    v = max(x["v_x"], 1.0)
    return max(x[f"omega_{w}"] * spec["tyre_radius"] / v - 1.0 for w in ("rl", "rr"))


def launch_driver(spec: VehicleSpec, o: dict, dt: float, marks: dict) -> Driver:
    """Floor it, an ECU traction limiter, lift off at ``lift_speed`` and coast (``launch``).

    Before ``t = 0`` the speed loop holds ``speed``.  Then the pedal rises at the file's
    ``throttle_rate_max`` to 1 (the foot) while the ECU, every sample, compares the driven
    wheels' slip ratio (:func:`rear_slip`) with its thresholds: above ``slip_target + band/2``
    it cuts the torque request to 0, below ``slip_target - band/2`` it gives the pedal's
    request back (on/off with hysteresis).  The returned throttle is that request.  At
    ``lift_speed`` the request is 0 from the next sample on, and ``coast`` seconds later the
    run ends.  ``marks`` gets the number of cuts, the first and the last cut's times (the
    stretch where the limiter acts) and the lift-off's time and speed.
    """
    speed = SpeedLoop(spec, lambda t: o["speed"], dt)
    rate = spec["throttle_rate_max"]
    cut_above = o["slip_target"] + o["band"] / 2
    back_below = o["slip_target"] - o["band"] / 2
    st = {"pedal": 0.0, "cut": False}
    marks.update(tc_cuts=0, first_cut_s=None, last_cut_s=None, lift_time_s=None,
                 lift_speed_mps=None)

    def drive(t: float, x: dict) -> dict | str:
        if t < 0:
            st["pedal"] = x["throttle"]
            return {"delta_sw": 0.0, "throttle": speed(t, _speed(x)), "f_brake_pedal": 0.0}
        if marks["lift_time_s"] is None and x["v_x"] >= o["lift_speed"]:
            marks.update(lift_time_s=round(float(t), 6), lift_speed_mps=float(x["v_x"]))
        if marks["lift_time_s"] is not None:
            if t >= marks["lift_time_s"] + o["coast"] - 1e-9:
                return f"coasted {o['coast']:g} s after the lift-off at {o['lift_speed']:g} m/s"
            return {"delta_sw": 0.0, "throttle": 0.0, "f_brake_pedal": 0.0}
        st["pedal"] = min(1.0, st["pedal"] + rate * dt)
        kappa = rear_slip(spec, x)
        if not st["cut"] and kappa > cut_above:
            st["cut"] = True
            marks["tc_cuts"] += 1
            marks["last_cut_s"] = round(float(t), 6)
            if marks["first_cut_s"] is None:
                marks["first_cut_s"] = round(float(t), 6)
        elif st["cut"] and kappa < back_below:
            st["cut"] = False
        return {"delta_sw": 0.0, "throttle": 0.0 if st["cut"] else st["pedal"],
                "f_brake_pedal": 0.0}
    return drive


def initial_state(spec: VehicleSpec, v: float, yaw_rate: float = 0.0,
                  delta_sw: float = 0.0, throttle: float = 0.0) -> dict[str, float]:
    """A rolling start: ``v_x = v``, wheels at free rolling ``v / R_tyre``, pose at the origin
    heading along ground x."""
    spin = v / spec["tyre_radius"]
    return {"v_x": v, "psi_dot": yaw_rate, "delta_sw": delta_sw, "throttle": throttle,
            **{f"omega_{w}": spin for w in ("fl", "fr", "rl", "rr")}}


def drive(spec: VehicleSpec, manoeuvre: str, params: dict, model: Model | None = None
          ) -> tuple[dict[str, np.ndarray], str | None, dict, dict]:
    """Run a driven manoeuvre of ``spec``: the model's channels at :data:`RATE`, why it ended
    early (None: it ran its duration), the options used and the run's marks (times and figures
    the driver noted: ``limit_time_s`` of a circle driven ``past`` its limit, the launch's
    cuts and lift-off; empty for the others).  Controls other than the three inputs' rates (a
    torque-vectoring split) are held at 0.

    Parameters
    ----------
    spec : VehicleSpec
        The car that drives (hidden values included).
    manoeuvre : str
        One of :data:`DRIVEN`.
    params : dict
        Options replacing the defaults of :data:`PARAMS`.
    model : Model, optional
        The time-domain model of ``spec`` (built if not given; ``launch`` builds its own, see
        :func:`launch_model`).
    """

    if manoeuvre not in PARAMS:
        raise InputError(f"unknown driven manoeuvre {manoeuvre!r}; give one of "
                         f"{', '.join(DRIVEN)}")
    o = options(manoeuvre, params)
    marks: dict = {}
    if manoeuvre == "launch":
        ch, why = _launch(spec, o, marks)
        return ch, why, o, marks
    model = model if model is not None else build_vehicle(spec)
    loop = ClosedLoop(model, model.parameter_values())
    dt = loop.dt_driver
    if manoeuvre == "steady_circle":
        ratio = _steering_ratio(spec)
        x0 = initial_state(spec, o["speed"], o["speed"] / o["radius"],
                           ratio * spec["wheelbase"] / o["radius"], 0.05)
        ch, why = loop.run(x0, circle_driver(spec, o, dt, marks), o["duration"], SETTLE)
    elif manoeuvre == "coastdown":
        ch, why = loop.run(initial_state(spec, o["speed"], throttle=0.05),
                           coast_driver(spec, o, dt), o["duration"], SETTLE)
    elif manoeuvre == "step_steer":
        ch, why = loop.run(initial_state(spec, o["speed"], throttle=0.05),
                           step_driver(spec, o, dt), o["duration"], SETTLE)
    else:
        ch, why = loop.run(initial_state(spec, o["speed"], throttle=0.05),
                           braking_driver(spec, o, dt), 600.0, SETTLE)
    return ch, why, o, marks


def launch_model(spec: VehicleSpec) -> Model:
    """The model of ``launch``: ``spec`` with the throttle's rate limit raised to one full step
    per sample, :data:`RATE` = 100 /s.

    The throttle the ECU commands is a torque request, not a foot: it may go from full to
    none within one 10 ms sample (a lift-off, a traction cut), which the file's pedal rate
    (10 /s in the default car) forbids.  The foot's rate stays the file's in the driver
    (:func:`launch_driver`).
    """

    return build_vehicle(spec.with_values(throttle_rate_max=RATE))


def _launch(spec: VehicleSpec, o: dict, marks: dict) -> tuple[dict, str | None]:
    """The ``launch`` run: the ECU acts every sample (a :class:`ClosedLoop` with ``hold=1``)."""
    top = spec["motor_speed_max"] / spec["gear_ratio"] * spec["tyre_radius"]
    highest = top / (1.0 + o["slip_target"] + o["band"] / 2)
    if o["lift_speed"] > highest:
        raise InputError(f"--param lift_speed={o['lift_speed']:g} m/s is above {highest:.1f} "
                         f"m/s: at the limiter's slip the motor would pass its highest speed "
                         f"({spec['motor_speed_max']:g} rad/s, the car's top speed {top:.1f} "
                         "m/s); give a lower lift_speed")
    model = launch_model(spec)
    loop = ClosedLoop(model, model.parameter_values(), hold=1)
    return loop.run(initial_state(spec, o["speed"], throttle=0.05),
                    launch_driver(spec, o, loop.dt_driver, marks), o["duration"], SETTLE)
