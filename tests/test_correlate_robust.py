"""Correlation on logs the tests' friendly settings never wrote: tight circles at low speed in
both directions, noise-free and quantised driver inputs, input steps faster than the mesh, a
channel present in one log only, sensor offsets past any realistic size, a fit that cannot
converge, and a null car whose logs misfit one channel.

Every log here is SYNTHETIC (mintime's own model, ``mintime.fit.synth``, with white noise of known
sigma and nothing hidden unless a test says so), so the right answer is known: the fit reaches
the noise (chi^2 per degree of freedom about 1), no offset sits on its bound, and no candidate
effect is called significant.  The whole matrix of radii and speeds and the test day of eight
logs are ``long`` tests; CI runs a sample of each kind.
"""

import numpy as np
import pytest

from mintime.cli import main
from mintime.fit import significance, synth
from mintime.fit import correlate as cor
from mintime.fit.options import Options
from mintime.fit.problem import input_sigma, mesh_samples, quantum
from mintime.fit.result import FitNotConverged
from mintime.logs import read as logs
from mintime.logs.channels import Log
from mintime.logs.write import write_log
from vehicle import model as vm

XDIST_SPLIT = True
MAX_ITERATIONS = 150      # every stage of a fit together
MAX_CHI2_PER_DOF = 1.2    # 1.2 x the noise: the criterion of the hidden-effect proofs


@pytest.fixture(scope="module")
def spec():
    return vm.load(None)


def _write(tmp_path, ch, name):
    path = tmp_path / f"{name}.csv"
    write_log(path, ch["time"], {k: v for k, v in ch.items() if k != "time"}, [synth.NOTE])
    return path


def _log(tmp_path, spec, manoeuvre, seed, name=None, offsets=None, clean=(), scale=None,
         **params):
    """A SYNTHETIC log file of ``manoeuvre``: white noise, ``offsets``, the channels ``clean``
    noise-free (a saturated or digital sensor), ``scale`` channel -> factor (a calibration
    error of the logger)."""
    run = synth.model_run(spec, manoeuvre, **params)
    ch = synth.add_sensor_errors(run, np.random.default_rng(seed), True, offsets)
    for c in clean:
        ch[c] = run[c].copy()
    for c, f in (scale or {}).items():
        ch[c] = ch[c] * f
    return _write(tmp_path, ch, name or manoeuvre)


def _check_at_the_noise(c):
    st = c.fit.stats
    assert st["success"], st["status"]
    assert st["iterations"] <= MAX_ITERATIONS, st
    assert c.fit.chi2_per_dof <= MAX_CHI2_PER_DOF
    for log, info in c.per_log.items():
        for name, o in info["offsets"].items():
            assert not o["at_bound"], (log, name, o)


CIRCLES_CI = [(9.125, 5.0), (-9.125, 8.0), (5.0, 5.0)]
CIRCLES_LONG = [(5.0, 7.0), (-5.0, 5.0), (9.125, 7.0), (15.0, 5.0), (15.0, 12.0),
                (-15.0, 10.0), (30.0, 8.0), (30.0, 16.0), (-30.0, 14.0)]


def _circle(tmp_path, spec, radius, speed):
    """Steady-state circle test (ISO 4138, constant radius) ramped at 0.3 m/s^2 for 12 s, or
    to the limit: from ``speed`` on ``radius``, as a fit sees it."""
    path = _log(tmp_path, spec, "steady_circle", seed=int(abs(radius) * 10 + speed),
                name=f"circle_{radius:g}_{speed:g}", radius=radius, speed=speed, ramp=0.3,
                duration=12.0)
    return cor.correlate(spec, logs.read_log(path))


@pytest.mark.slow
@pytest.mark.parametrize("radius, speed", CIRCLES_CI)
def test_a_tight_circle_at_low_speed_fits_to_the_noise(tmp_path, spec, radius, speed):
    """The FS skid-pad radius and a 5 m circle, left and right, at the lowest speeds a fit takes
    (the slips are floored below 5 m/s): the fit converges within the iteration budget, to the
    noise, with every offset near zero (within 4 standard errors: the logs have none) -- the
    guess no longer loses the turn (before, R 9.125 m at 5 m/s took over 1000 iterations and
    failed, and at 8 m/s the offsets absorbed the turn)."""
    c = _circle(tmp_path, spec, radius, speed)
    _check_at_the_noise(c)
    for info in c.per_log.values():
        for name, o in info["offsets"].items():
            assert abs(o["value"]) < 4 * o["stderr"] + 1e-9, (name, o)


@pytest.mark.long
@pytest.mark.parametrize("radius, speed", CIRCLES_LONG)
def test_the_circle_matrix_fits_to_the_noise(tmp_path, spec, radius, speed):
    """The rest of the matrix of radii (5 to 30 m, both ways) and speeds (5 m/s to near the
    limit): the same criteria."""
    _check_at_the_noise(_circle(tmp_path, spec, radius, speed))


@pytest.mark.slow
def test_noise_free_throttle_and_brake_do_not_dominate(tmp_path, spec):
    """The minimum-time acceleration run with throttle and brake pedal logged with no noise
    (a saturated pedal: exactly 1.0, then its steps at the braking point): their sigma is the
    parametrisation error and resolution, not the 0.001 floor, the mesh has nodes at the
    steps, and the fit ends at the noise with neither input above 1.2 sigma (before: throttle
    alone gave chi^2/dof 142)."""
    path = _log(tmp_path, spec, "acceleration", seed=3,
                clean=("throttle", "brake_pedal_force"))
    c = cor.correlate(spec, logs.read_log(path))
    _check_at_the_noise(c)
    for ch in ("throttle", "brake_pedal_force"):
        assert c.channels[ch]["rms_over_sigma"] < 1.2, (ch, c.channels[ch])


def test_input_steps_get_mesh_nodes_and_their_sigma_its_resolution():
    """Nodes on both sides of a one-sample step; a quantised channel's quantum found exactly
    and its sigma at least q / sqrt(12); a smooth noisy input's sigma stays its noise (the
    parametrisation term removes the noise's share of the interpolation error: within 10 %,
    the spread of a variance estimate from 500 samples is ~6 %)."""
    t = np.arange(0.0, 5.0, 0.01)
    thr = np.where(t < 2.503, 1.0, 0.0)
    log = Log(name="x", path=None, t=t, units={}, source_format="mintime",
                   channels={"speed": 10 + t, "throttle": thr,
                             "steering_wheel_angle": np.zeros_like(t)}, sample_rate=100.0)
    nodes = mesh_samples(log, 4, {"throttle": 1e-3})
    i = int(np.flatnonzero(np.diff(thr))[0])
    assert {i, i + 1} <= set(nodes.tolist())
    assert input_sigma(thr, nodes, 0.0, 1e-3) == pytest.approx(1e-3)   # followed exactly
    q = 1.0 / 255.0
    ramp = np.round(np.clip(0.3 * t, 0, 1) / q) * q
    assert quantum(ramp) == pytest.approx(q, rel=1e-9)
    assert input_sigma(ramp, np.arange(0, len(t), 4), 0.0, 1e-3) >= q / np.sqrt(12)
    rng = np.random.default_rng(0)
    smooth = 0.5 + 0.3 * np.sin(t) + rng.normal(0.0, 0.01, t.shape)
    assert input_sigma(smooth, np.arange(0, len(t), 4), 0.01, 1e-3) == \
        pytest.approx(0.01, rel=0.1)


def test_a_misfitting_channel_is_weighted_by_its_dispersion():
    """Two channels, 5000 residuals each: white unit noise on the first, a misfit of variance 9
    on the second.  The dispersions are 1 (floored) and 9 within 5 % (the relative standard
    error of a variance from 5000 samples is 2 %); a candidate whose signature lives in the
    misfitting channel keeps a ninth of its statistic (exactly: one channel), one living in
    the white channel keeps all of it (within that channel's 5 %), and a refit that trades the misfit channel's chi^2
    against the other's gains nothing."""
    rng = np.random.default_rng(3)
    n = 5000
    r = np.column_stack([rng.normal(size=n), 3.0 * rng.normal(size=n)]).ravel()
    phi = significance.channel_dispersion(r, 2, 1.0)
    assert phi[0] == pytest.approx(1.0, abs=0.05) and phi[1] == pytest.approx(9.0, rel=0.05)
    sig = np.zeros((n, 2))
    sig[:, 1] = 1.0
    bias = r + 0.05 * sig.ravel()
    white = (sig.ravel() @ bias) ** 2 / (sig.ravel() @ sig.ravel())
    scaled, ratio = significance.scaled_statistic(sig.ravel(), bias, phi)
    assert scaled == pytest.approx(white / phi[1], rel=1e-12)
    assert ratio == pytest.approx(phi[1], rel=1e-12)
    sig = np.zeros((n, 2))
    sig[:, 0] = 1.0
    white = (sig.ravel() @ r) ** 2 / n
    assert significance.scaled_statistic(sig.ravel(), r, phi)[0] == pytest.approx(white, rel=0.05)
    refit = r.reshape(n, 2) * [1.04, 0.97]      # 6 % of chi^2 off the misfit, 8 % onto the white
    assert significance.scaled_drop(r, refit.ravel(), phi) < 0 < \
        float(np.sum(r**2) - np.sum(refit**2))


@pytest.mark.slow
def test_a_channel_in_one_log_only_runs_through_every_analysis(tmp_path, spec, capsys):
    """Two logs, the coast-down's throttle a dropped-out channel (all but 10 % of its samples
    empty: excluded, with a warning) and the acceleration's present: no traceback, every
    analysis runs, and the result equals that of the same logs with the throttle column
    removed from the coast-down file (chi^2 within 1e-9 relative: the same data reach the
    fit)."""
    acc = _log(tmp_path, spec, "acceleration", seed=1)
    run = synth.model_run(spec, "coastdown", speed=20.0, end_speed=12.0)
    ch = synth.add_sensor_errors(run, np.random.default_rng(2), True)
    ch["throttle"] = np.where(np.arange(len(ch["throttle"])) % 10 == 0, ch["throttle"], np.nan)
    dead = _write(tmp_path, ch, "coast_dead")
    gone = _write(tmp_path, {k: v for k, v in ch.items() if k != "throttle"}, "coast_gone")
    results = []
    for coast in (dead, gone):
        out = tmp_path / f"out_{coast.stem}"
        assert main(["correlate", str(acc), str(coast), "--out", str(out), "--quiet"]) == 0
        import json
        results.append(json.loads((out / "correlate.json").read_text()))
        assert (out / "residual_map.png").exists()
    assert results[0]["chi2"] == pytest.approx(results[1]["chi2"], rel=1e-9)
    excluded = [lg["excluded_channels"] for lg in results[0]["logs"]]
    assert any("throttle" in e for e in excluded)
    assert "throttle" in results[0]["envelope"]["speed"]


@pytest.mark.slow
def test_an_offset_larger_than_any_sensor_has_is_reported_on_its_bound(tmp_path, spec):
    """An a_y offset of 2 m/s^2 (a sensor mounted 12 deg off level, or the wrong channel):
    beyond the 1.5 m/s^2 bound (5 x the 0.3 prior), so the offset ends on its bound and the
    findings say so first, instead of the offset silently absorbing the turn."""
    path = _log(tmp_path, spec, "steady_circle", seed=5, offsets={"ay": 2.0}, radius=15.0,
                speed=8.0, ramp=0.5, duration=10.0)
    c = cor.correlate(spec, logs.read_log(path))
    o = next(iter(c.per_log.values()))["offsets"]["offset_ay"]
    assert o["at_bound"] and o["value"] == pytest.approx(1.5, rel=1e-3)
    assert "on its bound" in c.findings[0] and c.findings[0].startswith("ay of")


def test_a_fit_that_does_not_converge_names_the_log_and_exits_3(tmp_path, spec, capsys,
                                                                monkeypatch):
    """IPOPT stopped after 3 iterations: the error names the log that failed, IPOPT's status
    and the stretches, the printed table is flagged NOT CONVERGED, the exit code is 3 and no
    result directory is written."""
    acc = _log(tmp_path, spec, "acceleration", seed=1, name="the_acceleration")
    with pytest.raises(FitNotConverged, match="the_acceleration.*Maximum_Iterations"):
        cor.correlate(spec, logs.read_log(acc), ipopt={"max_iter": 3})
    from ocp import solve
    monkeypatch.setitem(solve.DEFAULT_IPOPT, "max_iter", 3)
    out = tmp_path / "out"
    assert main(["correlate", str(acc), "--out", str(out), "--quiet"]) == 3
    cap = capsys.readouterr()
    assert "NOT CONVERGED" in cap.out and "the_acceleration" in cap.err
    assert "Traceback" not in cap.err and not out.exists()


@pytest.mark.slow
def test_a_null_car_whose_logs_misfit_one_channel_gives_no_finding(tmp_path, spec):
    """The default car's own acceleration and stop logs, nothing hidden, but the logger's motor
    torque reads 2 % high (a torque-constant error): chi^2/dof well above 1 from that channel,
    yet no candidate is significant -- the statistics carry the block dispersion of the
    misfitting residuals and a finding must move a fitted channel by more than its noise."""
    paths = [_log(tmp_path, spec, "acceleration", seed=11, scale={"motor_torque": 1.02}),
             _log(tmp_path, spec, "braking", seed=12, speed=20.0, scale={"motor_torque": 1.02})]
    c = cor.correlate(spec, [lg for p in paths for lg in logs.read_log(p)],
                      Options(candidates=True, separate=False))
    assert c.fit.chi2_per_dof > 1.3
    assert c.verdict["effect"] is None, c.verdict["text"]


def _synth_log(tmp_path, spec, manoeuvre, seed, name=None, **kw):
    """A SYNTHETIC log file through ``mintime.fit.synth.synth`` (its pedal and past-the-limit
    options), written and read back, and its truth."""
    log, truth = synth.synth(spec, manoeuvre, {}, True, seed, {}, **kw)
    path = _write(tmp_path, log, name or manoeuvre)
    return path, truth


@pytest.mark.slow
def test_a_ramp_past_the_limit_fits_and_only_past_it_may_fail(tmp_path, spec):
    """ISO 4138 ramp on the skid-pad radius from 6 m/s at 0.5 m/s^2, driven 3 s past the limit
    (the car leaves the circle, the path controller saturated): the fit converges to the noise;
    a failing stretch, if any, lies after the limit (the model drives the same car, so none is
    expected; stated so the test says what is allowed)."""
    path, truth = _synth_log(tmp_path, spec, "steady_circle", 21, radius=9.125, speed=6.0,
                             ramp=0.5, past=3.0)
    c = cor.correlate(spec, logs.read_log(path))
    _check_at_the_noise(c)
    for s in c.stretches:
        assert s["t_end"] >= truth["limit_time_s"], s


@pytest.mark.slow
@pytest.mark.parametrize("pedals", ["clean", "quantised"])
def test_a_traction_limited_launch_with_clean_or_quantised_pedals_fits(tmp_path, spec, pedals):
    """A launch whose logged throttle is an ECU traction limiter's torque request (cut to 0 and
    back within one 10 ms sample, over a dozen times), then a lift-off step, the pedals logged
    noise-free or quantised (throttle in 1/255): the mesh has nodes at the steps, the input
    rates are free within a sample, and the fit reaches the noise with the throttle within
    1.2 sigma (before: chi^2/dof 196 at 25 Hz)."""
    path, _ = _synth_log(tmp_path, spec, "launch", 31, pedals=pedals)
    c = cor.correlate(spec, logs.read_log(path))
    _check_at_the_noise(c)
    assert c.channels["throttle"]["rms_over_sigma"] < 1.2
    assert next(iter(c.mesh.values()))["step_nodes"] > 20
    if pedals == "quantised":
        assert next(iter(c.mesh.values()))["input_sigma"]["throttle"] >= \
            (1 / 255) / np.sqrt(12) * 0.999


@pytest.mark.slow
def test_released_pedals_logged_exactly_0_hold_the_fit_off_the_pedals(tmp_path, spec):
    """A clean coast-down lifted before the log: throttle and brake exactly 0 in every sample.
    Read as released (kept, not excluded as dead), the fit holds both inputs at 0 -- within
    2 % pedal and 5 N, far less than the drive (0.03 throttle holds 20 m/s) or braking the
    road load's misfit would need -- instead of leaving them free to invent drive or braking,
    and reaches the noise."""
    path, _ = _synth_log(tmp_path, spec, "coastdown", 41, pedals="clean", lift=0.1,
                         speed=22.0, end_speed=8.0)
    with pytest.warns(Warning, match="exactly 0 throughout: read as released"):
        pieces = logs.read_log(path)
    assert not pieces[0].excluded
    c = cor.correlate(spec, pieces)
    _check_at_the_noise(c)
    sf = c.fit.segments[0]
    assert np.max(np.abs(sf.model["meas_throttle"])) < 0.02
    assert np.max(np.abs(sf.model["meas_brake_pedal_force"])) < 5.0


DAY = [("acceleration", {}), ("skidpad", {}), ("coastdown", {}), ("step_steer", {}),
       ("steady_circle", {"radius": 20.0, "speed": 8.0, "ramp": 0.3}),
       ("steady_circle", {"radius": -20.0, "speed": 8.0, "ramp": 0.3}),
       ("steady_circle", {"radius": 9.125, "speed": 5.0, "ramp": 0.2}),
       ("steady_circle", {"radius": -9.125, "speed": 5.0, "ramp": 0.2})]


@pytest.mark.long
def test_the_whole_test_day_fits_and_ranks_nothing_on_a_null_car(tmp_path, spec):
    """Eight logs of a test day (about 4 minutes of driving: the minimum-time acceleration and
    skid-pad, a coast-down, a step steer, four circles both ways at 20 m and the skid-pad
    radius), nothing hidden: every log converges within the iteration budget, the whole fit
    is at the noise, and ``--rank`` finds nothing significant."""
    pieces = []
    for k, (man, opts) in enumerate(DAY):
        path, _ = _synth_log(tmp_path, spec, man, 40 + k, name=f"day_{k}_{man}", **opts)
        pieces += logs.read_log(path)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False))
    _check_at_the_noise(c)
    assert c.verdict["effect"] is None, c.verdict["text"]


@pytest.mark.long
@pytest.mark.parametrize("manoeuvre, opts", [
    ("acceleration", {"pedals": "clean"}),
    ("step_steer", {}),
    ("coastdown", {"lift": 0.5}),
    ("steady_circle", {"radius": 30.0, "speed": 10.0, "ramp": 0.5, "past": 2.0})])
def test_the_rest_of_the_matrix_fits_to_the_noise(tmp_path, spec, manoeuvre, opts):
    """The rest of the matrix's manoeuvres: the minimum-time acceleration with its pedals clean
    (throttle exactly 1.0, then a step at the braking point), a step steer, a coast-down whose
    throttle is constant after a lift-off, and a wide circle ramped past the limit: the same
    criteria as the circles."""
    path, _ = _synth_log(tmp_path, spec, manoeuvre, 50, **opts)
    _check_at_the_noise(cor.correlate(spec, logs.read_log(path)))


@pytest.mark.long
def test_a_null_car_with_noise_free_pedals_ranks_nothing(tmp_path, spec):
    """The null matrix's other misfit: acceleration and skid-pad logs with the pedals logged
    noise-free (a digital pedal); ranked, nothing is significant."""
    pieces = []
    for k, man in enumerate(("acceleration", "skidpad")):
        path, _ = _synth_log(tmp_path, spec, man, 70 + k, pedals="clean")
        pieces += logs.read_log(path)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False))
    assert c.fit.stats["success"]
    assert c.verdict["effect"] is None, c.verdict["text"]


RICHER = {"tyre_relaxation": None, "cornering_stiffness": 0.9}


@pytest.mark.long
def test_a_richer_car_converges_and_its_remainder_is_left_unexplained(tmp_path, spec):
    """Logs of a car richer than any file the fit holds (tyre relaxation on, cornering
    stiffness 10 % below the file's: the .tir's LKY, which no candidate moves) driving a
    traction-limited launch (the ECU's chatter), a step steer and a circle ramped to the
    limit, correlated with the default file and ranked: the fit converges (within the
    iteration budget of the matrix), the misfit shows (chi^2/dof above the 1.2 of a right
    model), and the verdict names no effect but reports the remainder as unexplained."""
    pieces = []
    for k, (man, opts) in enumerate([("launch", {}), ("step_steer", {}),
                                     ("steady_circle", {"radius": 15.0, "speed": 8.0,
                                                        "ramp": 0.5})]):
        path, _ = _synth_log(tmp_path, spec, man, 60 + k, name=f"richer_{man}",
                             model_extra=RICHER, **opts)
        pieces += logs.read_log(path)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False))
    assert c.fit.stats["success"], c.fit.stats["status"]
    assert c.fit.chi2_per_dof > MAX_CHI2_PER_DOF
    assert c.verdict["effect"] is None, c.verdict["text"]
    assert c.verdict["unexplained"], c.verdict["text"]
