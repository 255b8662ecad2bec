"""Synthetic logs of the driven manoeuvres (``mintime.events.manoeuvres`` through
``mintime.fit.synth``)
held against physics that does not come from the simulation: closed forms of the course notes
(coast-down and braking with the equivalent mass, the linear bicycle's yaw-rate gain), the
circle's kinematics ``a_y = v^2 / R``, the steady-state cornering limit found by a Newton solve
of the model's equations (``tests/steady.py``), and the statistics of the timestamp jitter.

Short runs (a few seconds of driving, noise off where the physics is checked) keep the file at
a few seconds of CI.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from mintime.cli import main
from ocp.errors import InputError
from mintime.events import manoeuvres
from mintime.fit import synth
from mintime.logs.channels import LogWarning
from mintime.logs.read import read_log
from vehicle.context import G
from vehicle.model import build_vehicle, load
from vehicle.tyre import MagicFormula, read_tir
from tests.steady import steady_turn


@pytest.fixture(scope="module")
def spec():
    """The default car without static toe: toe-in makes a tyre drag ``C_alpha toe^2`` that the
    closed forms below leave out (0.8 % of the coast-down deceleration)."""
    return load(None).with_values(toe_front=0.0, toe_rear=0.0)


def equivalent_mass(s) -> float:
    """``m + sum I / R^2`` (course notes ch.14-15): four wheels and the motor referred to the
    rear wheels by the gear ratio squared."""
    inertia = 4 * s["wheel_inertia"] + s["motor_inertia"] * s["gear_ratio"] ** 2
    return s["mass"] + inertia / s["tyre_radius"] ** 2


def road_load(s, v: np.ndarray) -> np.ndarray:
    """Drag ``1/2 rho CdA v^2`` plus rolling resistance ``C_r (m g + F_down)`` [N] (course
    notes ch.14; the downforce loads the tyres too)."""
    q = 0.5 * s["air_density"] * v ** 2
    return s["cda"] * q + s["rolling_resistance_coefficient"] * (s["mass"] * G + s["cla"] * q)


def test_coastdown_deceleration_is_road_load_over_equivalent_mass(spec):
    """Coast-down with rolling resistance and a hidden 1.5 % mass error: ``a_x = -(drag + C_r
    (m g + F_down)) / m_eff`` with the TRUE mass at every sample after 0.3 s.  Tolerance 0.2 %:
    the neglected term is the change of the wheels' slip ratio (|kappa| ~ 1e-3, so the wheels'
    spin-down differs from ``v' / R`` by ~0.1 %).  With the file's mass the error is 1.3 %: the
    test sees the hidden mass."""
    log, truth = synth.synth(spec, "coastdown", {"rolling_resistance_coefficient": 0.015},
                             False, 0, {}, mass_error=1.5, duration=3.0)
    assert truth["mass_true_kg"] == pytest.approx(spec["mass"] * 1.015)
    true_car = spec.with_values(rolling_resistance_coefficient=0.015,
                                mass=truth["mass_true_kg"])
    k = log["time"] > 0.3
    v, ax = log["speed"][k], log["ax"][k]
    predicted = -road_load(true_car, v) / equivalent_mass(true_car)
    assert np.max(np.abs(ax / predicted - 1)) < 2e-3
    file_car = spec.with_values(rolling_resistance_coefficient=0.015)
    assert np.min(np.abs(ax / (-road_load(file_car, v) / equivalent_mass(file_car)) - 1)) > 1e-2
    assert log["speed"][0] == pytest.approx(25.0, rel=0.01)      # the option's start speed


def brake_gain(s, axle: str) -> float:
    """Brake torque of one wheel per newton of pedal force (course notes ch.16-17):
    ``2 mu_pad (F_p ratio share / A_mc) A_piston r_disc / F_p``."""
    share = s["brake_balance_front"] if axle == "front" else 1 - s["brake_balance_front"]
    pressure = s["pedal_ratio"] * share / s[f"master_cylinder_area_{axle}"]
    return 2 * s["pad_friction"] * pressure * s[f"caliper_piston_area_{axle}"] * \
        s[f"disc_radius_{axle}"]


def test_gyros_are_logged_only_when_asked_and_pitch_rate_follows_a_x(spec):
    """``gyros``: a straight stop logs roll and pitch rates besides the same other channels
    (identical, noise-free).  The pitch angle in straight braking is proportional to a_x
    (load transfer m a_x h / L through springs and tyres, the anti-dive share constant:
    course notes ch.09), theta = -c a_x with c > 0 (ISO 8855: braking pitches the nose down),
    so on the pedal ramp pitch_rate / (d a_x / dt) is a negative constant: within 5 % (the
    drag's pitch transfer falls with the speed; measured 2.8 %)."""
    kw = dict(speed=15.0, cruise=0.5, pedal_force=300.0, pedal_rate=600.0)
    plain, _ = synth.synth(spec, "braking", {}, False, 0, {}, **kw)
    with_g, truth = synth.synth(spec, "braking", {}, False, 0, {}, gyros=True, **kw)
    assert truth["gyros"] and not set(synth.RATES) & set(plain)
    for k, v in plain.items():
        assert np.array_equal(v, with_g[k]), k
    t = with_g["time"]
    ramp = (t > 0.6) & (t < 0.5 + 300.0 / 600.0 - 0.1)
    dax = np.gradient(with_g["ax"], t)[ramp]
    ratio = with_g["pitch_rate"][ramp] / dax
    assert np.all(dax < 0) and np.all(ratio < 0)
    assert np.ptp(ratio) < 0.05 * np.max(np.abs(ratio))


def test_braking_deceleration_is_pedal_force_times_brake_gains(spec):
    """Held pedal force: ``a_x = -(F_p sum_i g_i / R + drag) / m_eff``.  Tolerance 0.5 %: the
    slip ratio grows with the braking force and stays constant only once the pedal is held,
    so samples from 0.3 s after the ramp; the remainder is the slip's slow change with the
    falling drag."""
    log, truth = synth.synth(spec, "braking", {}, False, 0, {}, speed=20.0, cruise=0.5,
                             pedal_force=300.0)
    assert truth["ended"].startswith("the car slowed to 3 m/s")
    gains = 2 * (brake_gain(spec, "front") + brake_gain(spec, "rear"))
    t, fp = log["time"], log["brake_pedal_force"]
    held = t > 0.5 + 300.0 / 2000.0 + 0.3
    assert np.all(fp[held] == pytest.approx(300.0))
    v, ax = log["speed"][held], log["ax"][held]
    predicted = -(fp[held] * gains / spec["tyre_radius"] + road_load(spec, v)) / \
        equivalent_mass(spec)
    assert np.max(np.abs(ax / predicted - 1)) < 5e-3
    assert np.mean(log["speed"] > 5.0) > 0.5                     # usable by correlate


def bicycle_yaw_gain(s, speed: float) -> float:
    """Steady-state yaw rate per steering wheel angle of the linear bicycle model (course notes
    eq. 20): ``r / delta = U / (L + K U^2)``, ``K = m (b C_R - a C_F) / (L C_F C_R)`` (eq. 19),
    divided by the steering ratio; axle cornering stiffnesses ``C`` = 2 x the slope of the
    .tir file's ``F_y(alpha)`` at alpha = 0 and the static wheel load, downforce and the drag's
    pitch transfer included."""
    mf = MagicFormula(read_tir(s["tyre_file"], s.tyre_overrides))
    m, L, a = s["mass"], s["wheelbase"], s["cg_to_front_axle"]
    b = L - a
    q = 0.5 * s["air_density"] * speed ** 2
    share = 1 - s["x_aero"] / L
    pitch = s["cda"] * q * s["h_aero"] / L
    loads = ((m * G * b / L + s["cla"] * q * share - pitch) / 2,
             (m * G * a / L + s["cla"] * q * (1 - share) + pitch) / 2)
    h = 1e-5
    c_f, c_r = (-(mf.forces(0.0, h, 0.0, fz)[1] - mf.forces(0.0, -h, 0.0, fz)[1]) / h
                for fz in loads)                                  # 2 tyres x slope (2 h)
    k = m * (b * c_r - a * c_f) / (L * c_f * c_r)
    return speed / (L + k * speed ** 2) / (s["steering_arm"] / s["c_factor"])


@pytest.fixture(scope="module")
def bicycle_car(spec):
    """An understeering car (CG forward: K U^2 = 0.28 L at 20 m/s, the gain 15 % below the
    kinematic one) with the assumptions of the linear bicycle: no camber (the body roll would
    tilt the wheels: camber thrust), no toe."""
    return spec.with_values(cg_to_front_axle=0.65, camber=False)


@pytest.mark.parametrize("scale", [None, 0.9])
def test_step_steer_yaw_gain_is_the_linear_bicycle(bicycle_car, scale):
    """Step steer at 20 m/s, 0.03 rad at the wheel (a_y 2.2 m/s^2): the steady yaw-rate gain
    equals the bicycle's within 0.5 % (the neglected lateral load transfer, 15 % of a wheel's
    load, lowers the axle stiffness in second order: ~0.1 %).  With the richer model (the
    tyres' cornering stiffness x 0.9, --model-extra) it equals the bicycle with that tyre and
    not the file's (1.7 % apart)."""
    extra = {} if scale is None else {"cornering_stiffness": scale}
    log, truth = synth.synth(bicycle_car, "step_steer", {}, False, 0, {}, model_extra=extra,
                             speed=20.0, steer=0.03, t_step=0.5, duration=4.0)
    steady = log["time"] > 3.0
    gain = np.mean(log["yaw_rate"][steady]) / 0.03
    speed = float(np.mean(log["speed"][steady]))
    car, _ = synth.hidden_car(bicycle_car, {}, 0.0, extra)
    assert gain == pytest.approx(bicycle_yaw_gain(car, speed), rel=5e-3)
    if scale is not None:
        assert truth["model_extra"]["cornering_stiffness"]["true_value"] == scale
        assert abs(gain / bicycle_yaw_gain(bicycle_car, speed) - 1) > 1e-2


def steady_limit(model, p, radius: float, lo: float, hi: float) -> float:
    """Largest speed [m/s] at which the model has a steady turn on ``radius`` (bisection on
    the Newton solve of the steady-state equations, to 0.01 m/s)."""
    while hi - lo > 0.01:
        v = (lo + hi) / 2
        try:
            st = steady_turn(model, p, v, radius)
            ok = abs(st["delta_sw"]) < 1.5 and np.max(np.abs(st["res"])) < 1e-6
        except RuntimeError:
            ok = False
        lo, hi = (v, hi) if ok else (lo, v)
    return lo


def test_steady_circle_holds_the_radius_and_ends_at_the_limit(spec):
    """Fast ramp (0.5 m/s^2 from 13 m/s, 6 s): the car holds the 15 m circle within 0.05 m over
    more than half of the run (the rest: running wide at the limit); there ``a_y = v^2 / R``
    within 1.5 % (0.3 % from the 0.05 m, the rest the side-slip turning part of the
    tangential acceleration into the body y axis).  The run ends because the radius cannot be
    held (the car runs wide: its path's curvature falls below 1/R), its peak a_y within 2 % of
    the steady-state limit of the model's equations (the ramp is not quasi-steady at this rate:
    the default ramp, 0.1 m/s^2, ends within 0.1 %)."""
    log, truth = synth.synth(spec, "steady_circle", {}, False, 0, {}, speed=13.0, ramp=0.5)
    assert truth["ended"].startswith("the car could no longer hold the radius")
    held = np.abs(np.hypot(log["x"], log["y"] - 15.0) - 15.0) < 0.05
    assert np.mean(held) > 0.5
    assert np.max(np.abs(log["ay"][held] / (log["speed"][held] ** 2 / 15.0) - 1)) < 0.015
    model = build_vehicle(spec)
    v_lim = steady_limit(model, model.parameter_values(), 15.0, 12.0, 18.0)
    assert np.max(log["ay"]) == pytest.approx(v_lim ** 2 / 15.0, rel=0.02)


def test_steady_circle_past_the_limit_runs_wide_at_the_limit(spec):
    """``past`` (ISO 4138 driven past the limit): the run with ``past=3`` is the run without it
    up to the limit (bit for bit: the option changes nothing before it) and goes on for 3 s
    after ``limit_time_s`` (within one 50 ms driver update).  Before the limit the car is within
    ``tolerance`` of the circle (to the driver update before it: the driver checks at 20 Hz),
    after it the distance grows past ``tolerance`` monotonically (the car spirals out).  From
    0.5 s after the limit (the lock backed off to the one of the largest a_y) a_y is the
    model's steady-state limit on the car's ever wider, faster path: not below the 15 m
    circle's limit by more than 1 % (the run is not quasi-steady: speed ramping at 0.5 m/s^2,
    lock held; measured 0.07 % below) and not above the limit on the widest radius it reaches
    (more speed, more downforce: 15 m 1.58 g, 20 m 1.64 g)."""
    kw = dict(speed=13.0, ramp=0.5)
    log, truth = synth.synth(spec, "steady_circle", {}, False, 0, {}, past=3.0, **kw)
    base, _ = synth.synth(spec, "steady_circle", {}, False, 0, {}, **kw)
    n = len(base["time"])
    assert all(np.array_equal(base[k], log[k][:n]) for k in base)
    t_lim = truth["limit_time_s"]
    assert truth["ended"].startswith("the car could no longer hold the radius")
    assert "ran 3 s past the limit" in truth["ended"] and truth["options"]["past"] == 3.0
    assert truth["duration_s"] == pytest.approx(t_lim + 3.0, abs=0.051)
    assert base["time"][-1] == pytest.approx(t_lim, abs=1e-9)
    t = log["time"]
    e = np.hypot(log["x"], log["y"] - 15.0) - 15.0
    assert np.max(np.abs(e[t <= t_lim - 0.05])) <= 0.5
    assert np.all(e[t > t_lim] > 0.5) and np.all(np.diff(e[t > t_lim]) > 0)
    model = build_vehicle(spec)
    p = model.parameter_values()
    a_15 = steady_limit(model, p, 15.0, 12.0, 18.0) ** 2 / 15.0
    wide = 15.0 + float(np.max(e))
    a_wide = steady_limit(model, p, wide, 12.0, 22.0) ** 2 / wide
    ay = log["ay"][t > t_lim + 0.5]
    assert np.min(ay) > 0.99 * a_15 and np.max(ay) < a_wide


def test_jitter_keeps_times_increasing_with_the_given_spread():
    """1e5 timestamps with 1 ms jitter: strictly increasing (the errors are clipped at 0.45
    samples, 4.5 sigma, so the spread is the normal one within 1 %: the standard error of a
    standard deviation from 1e5 samples is 0.2 %); without jitter the times are untouched."""
    t = np.arange(100000) / synth.RATE
    out = synth.jittered(t, 1e-3, np.random.default_rng(1))
    assert np.all(np.diff(out) > 0)
    assert np.std(out - t) == pytest.approx(1e-3, rel=0.01)
    assert np.max(np.abs(out - t)) <= synth.JITTER_CLIP / synth.RATE
    assert np.array_equal(synth.jittered(t, 0.0, np.random.default_rng(1)), t)


def test_cli_writes_a_log_correlate_can_read_and_the_whole_truth(tmp_path, capsys):
    """``mintime synth coastdown`` with every real-data effect: the log reads back (jittered
    times strictly increasing, said to be synthetic), and truth.json holds every hidden value."""
    out = tmp_path / "syn"
    assert main(["synth", "coastdown", "--param", "duration=1", "--mass-error", "1.5",
                 "--jitter", "0.001", "--model-extra", "cornering_stiffness=0.95",
                 "--model-extra", "aligning_moment", "--offset", "ay=0.2", "--seed", "4",
                 "--set", "cda=1.2", "--out", str(out)]) == 0
    assert "coastdown: 1.00 s" in capsys.readouterr().out
    rows = [r for r in (out / "coastdown.csv").read_text().splitlines() if not r.startswith("#")]
    assert rows[0].split(",")[0] == "time"
    times = np.array([float(r.split(",")[0]) for r in rows[1:]])
    assert np.all(np.diff(times) > 0)
    assert 0.0005 < np.std(times - np.arange(len(times)) / synth.RATE) < 0.002   # 101 samples
    with pytest.warns(Warning):      # uneven sampling is reported (and resampled)
        log = read_log(out / "coastdown.csv")[0]
    assert any("SYNTHETIC" in c for c in log.comments)
    truth = json.loads((out / "truth.json").read_text())
    assert "SYNTHETIC" in truth["note"] and truth["seed"] == 4
    assert truth["overrides"] == {"cda": 1.2} and truth["offsets"] == {"ay": 0.2}
    assert set(truth["changed"]) == {"cda", "mass", "aligning_moment", "tyre_overrides"}
    assert truth["mass_true_kg"] == pytest.approx(truth["mass_file_kg"] * 1.015)
    assert truth["model_extra"]["cornering_stiffness"]["tir"] == "LKY"
    assert truth["model_extra"]["aligning_moment"]["switch"] == "aligning_moment"
    assert truth["timestamp_jitter_s"] == 0.001 and truth["noise_sigma"]["ay"] == 0.15
    assert truth["options"] == {"speed": 25.0, "end_speed": 5.0, "duration": 1.0, "lift": 0.0}
    assert truth["pedals"] == "noisy" and truth["pedal_step"] is None
    assert truth["description"] == "a coast-down from 25 m/s to 5 m/s"


@pytest.mark.parametrize("call, match", [
    (dict(manoeuvre="steady_circle", radiuss=10.0), "steady_circle has no option 'radiuss'"),
    (dict(manoeuvre="steady_circle", radius=3.0), "must be at least 5 m"),
    (dict(manoeuvre="steady_circle", radius=500.0), "radius=500 is outside -200..200 m"),
    (dict(manoeuvre="coastdown", speed="fast"), "--param speed='fast' must be a number"),
    (dict(manoeuvre="skidpad", speed=10.0), "skidpad .a minimum-time run. takes no --param"),
    (dict(manoeuvre="figure8"), "unknown manoeuvre 'figure8'"),
    (dict(manoeuvre="coastdown", jitter=0.01), "--jitter 0.01 s is outside 0..0.002 s"),
    (dict(manoeuvre="coastdown", mass_error=20.0), "--mass-error 20 % is outside"),
    (dict(manoeuvre="coastdown", model_extra={"tyre_magic": None}),
     "--model-extra 'tyre_magic' is unknown"),
    (dict(manoeuvre="coastdown", model_extra={"aligning_moment": 2.0}), "is a switch"),
    (dict(manoeuvre="coastdown", model_extra={"cornering_stiffness": 3.0}),
     "must be a scale from 0.5 to 1.5"),
    (dict(manoeuvre="coastdown", offsets={"ay": "x"}), "--offset ay='x' must be a number"),
    (dict(manoeuvre="braking", speed=6.0, cruise=0.2, end_speed=20.0),
     "the braking run of this car ended after 0.20 s"),
    (dict(manoeuvre="coastdown", pedals="analog"), "--pedals 'analog' is unknown; give one "
     "of noisy, clean, quantised"),
    (dict(manoeuvre="steady_circle", past=20.0), "past=20 is outside 0..10 s"),
    (dict(manoeuvre="coastdown", lift=1.0), "lift=1 is outside 0..0.5 s"),
    (dict(manoeuvre="launch", speed=2.0), "speed=2 is outside 5..15 m/s"),
    (dict(manoeuvre="launch", lift_speed=8.0), "lift_speed=8 m/s must be at least 3 m/s above "
     "speed=6 m/s"),
    (dict(manoeuvre="launch", lift_speed=29.0), "lift_speed=29 m/s is above 27.7 m/s: at the "
     "limiter's slip the motor would pass its highest speed"),
])
def test_errors(spec, call, match):
    """Every input error names what is wrong (the last: the run ends before 1 s)."""
    call = dict(call)
    manoeuvre, offsets = call.pop("manoeuvre"), call.pop("offsets", {})
    with pytest.raises(InputError, match=match):
        synth.synth(spec, manoeuvre, {}, False, 0, offsets, **call)


def test_drive_refuses_a_min_time_event(spec):
    """``manoeuvres.drive`` runs (and ``describe`` words) only the driven manoeuvres."""
    with pytest.raises(InputError, match="unknown driven manoeuvre 'skidpad'"):
        manoeuvres.drive(spec, "skidpad", {})
    with pytest.raises(InputError, match="unknown driven manoeuvre 'skidpad'"):
        manoeuvres.describe("skidpad", {})


# --- pedal channels as a logger records them -----------------------------------------------------

def test_pedal_modes_change_only_the_pedals(spec):
    """``pedals``: a stop from 12 m/s (speed-loop throttle, then the brake ramp) logged noisy,
    clean and quantised with one seed.  Every other channel is the same array in all three (the
    pedals' noise is drawn and dropped: a seed's noise on the others does not depend on the
    mode).  Noisy minus clean is the sensor noise of :data:`mintime.fit.synth.NOISE`: its std
    within
    15 % (about 200 samples: the standard error of a std is 5 %).  Quantised is clean rounded to
    the sensor's step: integer multiples of 1/255 and 2 N, at most half a step from clean."""
    kw = dict(speed=12.0, cruise=0.5, pedal_force=301.0, end_speed=6.0)
    logs = {mode: synth.synth(spec, "braking", {}, True, 3, {}, pedals=mode, **kw)
            for mode in synth.PEDALS}
    for k in logs["noisy"][0]:
        if k not in synth.PEDAL_CHANNELS:
            assert all(np.array_equal(logs["noisy"][0][k], logs[m][0][k]) for m in synth.PEDALS)
    assert logs["clean"][1]["noise_sigma"]["throttle"] == 0.0
    assert logs["quantised"][1]["pedal_step"] == {"throttle": 1 / 255, "brake_pedal_force": 2.0}
    for k, step in (("throttle", 1 / 255), ("brake_pedal_force", 2.0)):
        clean, quant = logs["clean"][0][k], logs["quantised"][0][k]
        noise = logs["noisy"][0][k] - clean
        assert np.std(noise) == pytest.approx(synth.NOISE[k], rel=0.15)
        assert np.all(np.abs(quant - clean) <= step / 2 + 1e-12)
        assert np.allclose(quant / step, np.round(quant / step), rtol=0, atol=1e-9)
        assert np.ptp(clean) > 5 * step                  # the pedal moved (throttle 0.034)
    assert logs["clean"][0]["brake_pedal_force"][0] == 0.0       # released: exactly 0
    assert np.max(logs["quantised"][0]["brake_pedal_force"]) == 302.0   # 301 N: the 2 N step


def test_clean_coastdown_pedals_are_read_as_released_not_dead(spec, tmp_path):
    """``--pedals clean`` coast-down lifted off before the log (``lift=0.1``): every throttle and
    brake sample is exactly 0.  ``read_log`` keeps both as data -- the driver off the pedals, which
    the fit must hold, not inputs left free to invent drive or braking -- with a warning each
    saying so and how to drop a dead sensor.  Lifting at the log's first sample (``lift=0``,
    the default) the first samples still show the throttle falling."""
    log, truth = synth.synth(spec, "coastdown", {}, True, 0, {}, pedals="clean", duration=2.0,
                             lift=0.1)
    assert np.all(log["throttle"] == 0.0) and np.all(log["brake_pedal_force"] == 0.0)
    synth.write(tmp_path, "coastdown", log, truth)
    with pytest.warns(LogWarning) as seen:
        read = read_log(tmp_path / "coastdown.csv")[0]
    messages = [str(w.message) for w in seen]
    for k in synth.PEDAL_CHANNELS:
        assert k not in read.excluded and np.all(read.channels[k] == 0.0)
        assert any(f"{k} (column '{k}') is exactly 0 throughout: read as released" in m
                   for m in messages), messages
    early, _ = synth.synth(spec, "coastdown", {}, False, 0, {}, pedals="clean", duration=1.0)
    assert early["throttle"][0] > 0.1 and np.all(early["throttle"][5:] == 0.0)


# --- launch with the ECU's traction limiter ------------------------------------------------------

@pytest.fixture(scope="module")
def launch(spec):
    """The default launch of the default car (no toe), noise off, clean pedals."""
    return synth.synth(spec, "launch", {}, False, 0, {}, pedals="clean")


def rear_slip(log, s) -> np.ndarray:
    """The rear-left slip ratio from the log's channels, ``omega R / v - 1`` (the open
    differential on a straight: both rear wheels alike)."""
    return log["wheel_speed_rl"] * s["tyre_radius"] / log["speed"] - 1.0


def rear_grip_bound(s, drive: float, speed: float) -> float:
    """An upper bound of the rear axle's traction [N] at ``speed`` under the drive force
    ``drive``: the static rear load, the longitudinal load transfer ``drive h / L`` (course
    notes ch.04, as if all of the force accelerated the car) and all of the downforce on the
    two rear tyres, each upright at the peak of the .tir file's ``F_x(kappa)`` at its load."""
    mf = MagicFormula(read_tir(s["tyre_file"], s.tyre_overrides))
    load = (s["mass"] * G * s["cg_to_front_axle"] + drive * s["cg_height"]) / s["wheelbase"] + \
        0.5 * s["air_density"] * s["cla"] * speed ** 2
    return 2 * max(float(mf.forces(k, 0.0, 0.0, load / 2)[0]) for k in np.linspace(0, 0.3, 61))


def test_launch_limiter_cuts_on_the_slip_thresholds(spec, launch):
    """The limiter seen from the log alone: every torque cut (the request falling to 0 at the
    next sample) starts where the logged rear slip is above ``slip_target + band/2`` = 0.12 and
    every return of the torque where it is below 0.08 (the hysteresis, checked from the
    wheel-speed and speed channels, not from the driver's state); the cuts in the log are those
    of the truth, more than 10: the limiter must act, as the full-throttle drive force
    ``T_max G eta / R`` (3.9 kN) exceeds the rear tyres' peak force even with every newton of
    load transfer and downforce at 6 m/s on the rear axle (:func:`rear_grip_bound`: 3.3 kN).
    Between the first and the last cut the mean
    slip is inside the band 0.08..0.12 (the on/off cycle's sawtooth: a cut drops the slip to
    about 0.01 within a sample, the torque back brings it up over ~6 samples; measured 0.088);
    the request is only ever 0 or the floored pedal's exact 1.0 there (a clean digital
    channel)."""
    log, truth = launch
    o = truth["options"]
    drive = spec["motor_torque_max"] * spec["gear_ratio"] * spec["drivetrain_efficiency"] / \
        spec["tyre_radius"]
    assert drive > 1.1 * rear_grip_bound(spec, drive, o["speed"])
    hi, lo = o["slip_target"] + o["band"] / 2, o["slip_target"] - o["band"] / 2
    t, thr, kappa = log["time"], log["throttle"], rear_slip(log, spec)
    before_lift = t < truth["lift_time_s"] - 1e-9
    cuts = np.flatnonzero((thr[1:] == 0.0) & (thr[:-1] > 0.0) & before_lift[:-1])
    backs = np.flatnonzero((thr[1:] > 0.0) & (thr[:-1] == 0.0) & before_lift[:-1])
    assert len(cuts) == truth["tc_cuts"] > 10
    assert np.all(kappa[cuts] > hi) and np.all(kappa[backs] < lo)
    acting = (t >= truth["first_cut_s"]) & (t <= truth["last_cut_s"])
    assert lo < np.mean(kappa[acting]) < hi
    assert set(np.unique(thr[acting])) == {0.0, 1.0}


def test_launch_lift_off_is_one_sample_then_the_coast_down_closed_form(spec, launch):
    """Lift-off at ``lift_speed``: the request is 1.0 at the lift sample and exactly 0 from the
    next one on (a 10 ms step: the model's throttle rate raised to 100 /s for the ECU), the
    speed there within one sample's gain (< 0.05 m/s) above 25 m/s, and the run ends ``coast``
    later.  From 0.2 s after the lift the deceleration is road load over the equivalent mass
    within 0.2 % (the coast-down test's tolerance and reason; before it the rear wheels, at
    3.6 % slip at the lift, give their spin back: measured 2e-4 beyond 0.1 s)."""
    log, truth = launch
    t, thr = log["time"], log["throttle"]
    i = int(np.argmin(np.abs(t - truth["lift_time_s"])))
    assert thr[i] == 1.0 and np.all(thr[i + 1:] == 0.0)
    assert 25.0 <= truth["lift_speed_mps"] < 25.05
    assert log["speed"][i] == pytest.approx(truth["lift_speed_mps"], abs=1e-9)
    assert truth["duration_s"] == pytest.approx(truth["lift_time_s"] + 1.5, abs=1e-9)
    coast = t > truth["lift_time_s"] + 0.2
    predicted = -road_load(spec, log["speed"][coast]) / equivalent_mass(spec)
    assert np.max(np.abs(log["ax"][coast] / predicted - 1)) < 2e-3


def test_cli_launch_with_quantised_pedals(tmp_path, capsys):
    """``mintime synth launch --pedals quantised``: the written throttle is whole 1/255 steps
    (to the CSV's 10 digits), truth.json records the mode, the steps, the cuts and the
    lift-off, and the log says it is synthetic."""
    out = tmp_path / "launch"
    assert main(["synth", "launch", "--pedals", "quantised", "--param", "coast=0.5",
                 "--out", str(out)]) == 0
    assert "launch: " in capsys.readouterr().out
    with pytest.warns(LogWarning, match="brake_pedal_force .* exactly 0 throughout: read as "
                                        "released"):
        log = read_log(out / "launch.csv")[0]                   # no braking: released, kept
    assert any("SYNTHETIC" in c for c in log.comments)
    truth = json.loads((out / "truth.json").read_text())
    assert truth["pedals"] == "quantised" and truth["pedal_step"]["throttle"] == 1 / 255
    assert truth["tc_cuts"] > 10 and truth["lift_time_s"] > truth["last_cut_s"]
    assert truth["noise_sigma"]["throttle"] == 0.0 and truth["noise_sigma"]["ay"] == 0.15
    steps = log.channels["throttle"] * 255
    assert np.max(np.abs(steps - np.round(steps))) < 1e-6
