"""The model against logs (``mintime correlate``), checked on logs the model itself generated
(``mintime.fit.synth``: the minimum-time run replayed by IDAS at 1e-8, sampled at 100 Hz, with
white noise of known sigma): the model fits its own run to the noise (chi^2 per degree of
freedom 1), finds the sensor offsets added to the log, and fails where a wrong car file says it
must (too little grip at high lateral acceleration)."""

import dataclasses

import numpy as np
import pytest

from mintime.cli import main
from ocp.errors import InputError
from mintime.fit import synth
from mintime.fit import correlate as cor
from mintime.fit.options import Options
from mintime.fit.problem import estimate_sigma, moving_pieces
from mintime.logs import read as logs
from mintime.logs.write import write_aim_csv, write_log, write_motec_csv
from vehicle import model as vm

XDIST_SPLIT = True   # a parallel run spreads these tests over its workers (tests/conftest.py)

STEER_OFFSET = np.radians(1.0)


@pytest.fixture(scope="module")
def spec():
    return vm.load(None)


class _Runs(dict):
    """The noise-free model runs of the events, made when first asked for (seconds each)."""

    def __init__(self, spec):
        super().__init__()
        self.spec = spec

    def __missing__(self, manoeuvre):
        self[manoeuvre] = synth.model_run(self.spec, manoeuvre)
        return self[manoeuvre]


@pytest.fixture(scope="module")
def runs(spec):
    """Model runs shared by the tests of this module."""
    return _Runs(spec)


def _log(tmp_path, run, seed, offsets=None, name="log"):
    """A synthetic log file written and read back through the log reader."""
    ch = synth.add_sensor_errors(run, np.random.default_rng(seed), True, offsets)
    path = tmp_path / f"{name}.csv"
    write_log(path, ch["time"], {k: v for k, v in ch.items() if k != "time"}, [synth.NOTE])
    return logs.read_log(path)


def test_noise_estimate_recovers_white_noise():
    """sigma from second differences on a smooth signal plus white noise of 0.15: within 5 %
    (2000 samples: the MAD's relative standard error is ~2 %)."""
    t = np.arange(0.0, 20.0, 0.01)
    x = 3.0 * np.sin(0.7 * t) + np.random.default_rng(0).normal(0.0, 0.15, t.shape)
    assert estimate_sigma(x, 1e-6) == pytest.approx(0.15, rel=0.05)


def test_own_run_fits_to_the_noise(tmp_path, spec, runs):
    """Acceleration run, noise, no offsets: chi^2 per degree of freedom within 10 % of 1 (the
    issue's criterion; ~1200 residuals give a standard error of ~4 %), no failing stretch,
    every fitted offset within 2 standard errors of zero, every measured channel's error near
    its noise (error/sigma 0.7-1.3) and the driver inputs' below it (0.25-1.1: they are fitted
    per node, pinned by their own measurement and only loosely by the dynamics, so the fitted
    throttle follows most of its noise; on this run 0.43)."""
    c = cor.correlate(spec, _log(tmp_path, runs["acceleration"], seed=1))
    assert c.fit.chi2_per_dof == pytest.approx(1.0, abs=0.1)
    assert c.stretches == []
    for name, value in c.fit.estimates.items():
        assert abs(value) < 2 * c.fit.stderr(name), name
    inputs = ("throttle", "brake_pedal_force", "steering_wheel_angle")
    for ch, m in c.channels.items():
        lo, hi = (0.25, 1.1) if ch in inputs else (0.7, 1.3)
        assert lo < m["rms_over_sigma"] < hi, ch


@pytest.mark.slow
def test_known_sensor_offsets_are_recovered(tmp_path, spec, runs):
    """Skid-pad run with a_y +0.3 m/s^2 and steering +1 deg added: both recovered within 10 %
    (the issue's criterion) and within 3 standard errors; the fit still matches the noise."""
    log = _log(tmp_path, runs["skidpad"], seed=2,
               offsets={"ay": 0.3, "steering_wheel_angle": STEER_OFFSET})
    c = cor.correlate(spec, log)
    est = {k.split(":")[1]: (v, c.fit.stderr(k)) for k, v in c.fit.estimates.items()}
    ay, se_ay = est["offset_ay"]
    st, se_st = est["offset_steering"]
    assert ay == pytest.approx(0.3, rel=0.1) and abs(ay - 0.3) < 3 * se_ay
    assert st == pytest.approx(STEER_OFFSET, rel=0.1) and abs(st - STEER_OFFSET) < 3 * se_st
    assert c.fit.chi2_per_dof == pytest.approx(1.0, abs=0.1)
    assert c.stretches == []


@pytest.mark.long
def test_own_skidpad_with_gyros_fits_to_the_noise_on_50_hz_nodes(tmp_path, spec):
    """The minimum-time skid-pad logged with roll and pitch gyros, fitted on 50 Hz nodes (the
    README's advice for gyro logs of abrupt manoeuvres): its own run fits to the noise, chi^2/dof
    below the verdict's "unexplained remainder" bound 1 + 3 sqrt(2/dof) (3 standard deviations
    of a chi^2 per degree of freedom; on the default 25 Hz nodes it is 1.09, above it), roll
    rate within 0.85-1.1 sigma (1.11 on 25 Hz nodes) and no failing stretch.  Long (a minute
    on 2 cores): ``pytest -m long`` or ``MINTIME_LONG=1``."""
    run = synth.model_run(spec, "skidpad", gyros=True)
    c = cor.correlate(spec, _log(tmp_path, run, seed=3, name="gyros"), Options(mesh_rate=50))
    assert c.mesh["gyros"]["mesh_rate_hz"] == 50.0
    assert c.fit.chi2_per_dof < 1.0 + 3.0 * np.sqrt(2.0 / c.fit.dof)
    assert 0.85 < c.channels["roll_rate"]["rms_over_sigma"] < 1.1
    assert c.stretches == []


@pytest.mark.slow
def test_wrong_car_fails_where_the_physics_says(tmp_path, spec, runs):
    """The skid-pad log of the default car against a car file without downforce and with 10 %
    less friction: that car cannot corner as the log does, so chi^2/dof is far above 1, the
    model fails over the timed laps, and the lateral acceleration is underpredicted where it is
    high (bins above 1.25 g: mean residual below -5 sigma) while it holds on the straight run-in
    (|a_y| < 0.25 g: within 2 sigma); the findings say so.  (Logged without roll and pitch
    gyros, as synthetic logs are by default: with them IPOPT needs 362 iterations instead of 104
    for this car that cannot follow the log; measured.)"""
    log = _log(tmp_path, runs["skidpad"], seed=3)
    wrong = spec.with_values(cla=0.0, lambda_mu_x=0.9, lambda_mu_y=0.9)
    c = cor.correlate(wrong, log)
    assert c.fit.chi2_per_dof > 3.0
    assert c.stretches and max(s["abs_ay_mean"] for s in c.stretches) > 9.81
    cells = c.envelope["abs_ay"]["ay"]
    high = [x for x in cells if x["lo"] >= 1.25 * 9.81 and x["n"] >= 20]
    low = [x for x in cells if x["hi"] <= 0.25 * 9.81 + 1e-9 and x["n"] >= 20]
    assert high and all(x["mean"] < -5.0 for x in high)
    assert low and all(abs(x["mean"]) < 2.0 for x in low)
    assert any(f.startswith("ay: the model underpredicts it at |a_y|") for f in c.findings)


def test_logger_exports_give_the_same_fit(tmp_path, spec, runs):
    """The same run written as a MoTeC i2 and an AiM CSV export (logger units, rounded to their
    decimals) fits as the plain file: offsets within a tenth of their standard error, chi^2/dof
    within 2 % (the rounding adds a little noise)."""
    plain = _log(tmp_path, runs["acceleration"], seed=4, offsets={"ay": 0.2})
    ref = cor.correlate(spec, plain)
    for writer, name in ((write_motec_csv, "motec"), (write_aim_csv, "aim")):
        path = tmp_path / f"{name}.csv"
        writer(path, plain[0], tyre_radius=spec["tyre_radius"])
        got = cor.correlate(spec, logs.read_log(path, tyre_radius=spec["tyre_radius"]))
        assert got.fit.chi2_per_dof == pytest.approx(ref.fit.chi2_per_dof, rel=0.02), name
        for k, v in ref.fit.estimates.items():
            k2 = k.replace("log:", f"{path.stem}:")
            assert abs(got.fit.estimates[k2] - v) < 0.1 * ref.fit.stderr(k), (name, k)


def test_fit_is_converged_in_the_discretisation(tmp_path, spec, runs):
    """The default fit (25 Hz mesh, Radau degree 3) against degree 4 on the same mesh and data
    (the inputs keep their parametrisation, only the states' polynomials grow): the offsets
    agree within a tenth of their standard error and chi^2 within 2 %, so the discretisation
    error of the fit is well below the noise."""
    log = _log(tmp_path, runs["acceleration"], seed=5, offsets={"ay": 0.3})
    a = cor.correlate(spec, log, Options())
    b = cor.correlate(spec, log, Options(degree=4))
    assert a.mesh["log"]["mesh_rate_hz"] == 25.0 and b.fit.n_residuals == a.fit.n_residuals
    assert b.fit.chi2 == pytest.approx(a.fit.chi2, rel=0.02)
    for k, v in a.fit.estimates.items():
        assert abs(b.fit.estimates[k] - v) < 0.1 * a.fit.stderr(k), k


def test_several_logs_share_the_car(tmp_path, spec, runs):
    """Two logs fitted together: each has its own offsets (a_y +0.3 and -0.2 m/s^2, recovered
    within 3 standard errors), with one chi^2 for both."""
    a = _log(tmp_path, runs["acceleration"], seed=6, offsets={"ay": 0.3}, name="a")
    b = _log(tmp_path, runs["acceleration"], seed=7, offsets={"ay": -0.2}, name="b")
    c = cor.correlate(spec, a + b)
    for name, truth in (("a", 0.3), ("b", -0.2)):
        key = f"{name}:offset_ay"
        assert abs(c.fit.estimates[key] - truth) < 3 * c.fit.stderr(key)
    assert c.fit.chi2_per_dof == pytest.approx(1.0, abs=0.1)
    assert set(c.per_log) == {"a", "b"}


def test_standing_parts_are_not_fitted(tmp_path, spec, runs):
    """The acceleration run starts from rest: the fit starts where the speed first exceeds
    --min-speed (5 m/s, at about 0.5 s), and a log that never does is refused."""
    log = _log(tmp_path, runs["acceleration"], seed=8)
    pieces = moving_pieces(log[0], 5.0)
    assert len(pieces) == 1 and 0.3 < pieces[0].t[0] < 0.8
    slow = dataclasses.replace(log[0], channels={**log[0].channels,
                                                 "speed": 0.5 * np.ones_like(log[0].t)})
    with pytest.raises(InputError, match="no stretch of at least 1 s above 5 m/s"):
        cor.correlate(spec, [slow])


@pytest.mark.parametrize("opt, match", [
    (dict(mesh_rate=1.0), "mesh-rate 1 Hz is out of range"),
    (dict(threshold=0.1), "threshold 0.1 is out of range"),
    (dict(min_speed=100.0), "min-speed 100 m/s is out of range"),
    (dict(sigma={"ay": -1.0}), "sigma ay=-1.0 must be a positive number"),
    (dict(sigma={"lap_time": 1.0}), "'lap_time', which is not a fitted channel"),
    (dict(free=("massx",)), "--free names 'massx'"),
    (dict(jobs=0), "--jobs 0 is out of range; give 1 to 256"),
])
def test_bad_options(tmp_path, spec, runs, opt, match):
    """Options out of range are input errors naming the option and the allowed range."""
    log = _log(tmp_path, runs["acceleration"], seed=9)
    with pytest.raises(InputError, match=match):
        cor.correlate(spec, log, Options(**opt))


def test_cli_synth_then_correlate(tmp_path, capsys):
    """``mintime synth`` writes a log that says it is synthetic and its truth; ``mintime
    correlate`` reads it, prints the table (saying the data are synthetic) and writes the
    results directory whole."""
    assert main(["synth", "acceleration", "--out", str(tmp_path / "syn"), "--offset", "ay=0.3",
                 "--seed", "3"]) == 0
    text = (tmp_path / "syn" / "acceleration.csv").read_text()
    assert text.startswith("# SYNTHETIC LOG")
    assert (tmp_path / "syn" / "truth.json").exists()
    out = tmp_path / "cor"
    assert main(["correlate", str(tmp_path / "syn" / "acceleration.csv"), "--out", str(out),
                 "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "SYNTHETIC DATA" in printed and "chi^2 per degree of freedom" in printed
    import json
    info = json.loads((out / "correlate.json").read_text())
    assert info["synthetic"] is True and info["failing_stretches"] == []
    assert 0.9 < info["chi2_per_dof"] < 1.1
    for f in ("residual_map.png", "gg.png", "logs/acceleration/fit.csv",
              "logs/acceleration/overlay.png"):
        assert (out / f).exists(), f
    assert (out / "logs/acceleration/fit.csv").read_text().startswith("# SYNTHETIC DATA")


@pytest.mark.parametrize("args, match", [
    (["correlate", "missing.csv"], "missing.csv"),
    (["correlate", "LOG", "--sigma", "ay"], "--sigma 'ay' is not KEY=VALUE"),
    (["correlate", "LOG", "--sigma", "ay=abc"], "--sigma ay='abc' must be a number"),
    (["synth", "figure8", "--out", "OUT"], "unknown manoeuvre 'figure8'"),
    (["synth", "acceleration", "--out", "OUT", "--offset", "speed=1"], "--offset names 'speed'"),
    (["synth", "acceleration", "--out", "OUT", "--set", "massx=3"], "no parameter 'massx'"),
    (["correlate", "LOG", "--own", "relaxation_lateal"],
     r"unknown candidate effect 'relaxation_lateal'; candidates: .*did you mean "
     r"'relaxation_lateral'"),
    (["correlate", "LOG", "--add", "dragg"], r"unknown candidate effect 'dragg'"),
    (["correlate", "LOG", "--jobs", "0"], r"--jobs: must be an integer from 1 to 256.*'0'"),
    (["correlate", "LOG", "--jobs", "two"], r"--jobs: must be an integer .*'two'"),
    (["correlate", "LOG", "--own", "drag"], r"--own drag: this candidate is in the shared build "
                                            r"and ranked anyway; --own takes .*relaxation_lateral"),
])
def test_cli_errors(tmp_path, capsys, args, match):
    """Bad command lines: one message naming what is wrong, exit code 2, no traceback."""
    log = tmp_path / "log.csv"
    log.write_text("time,speed,steering_wheel_angle,ay\n" +
                   "".join(f"{i / 100},{10 + i / 100},0.1,{i % 7 / 10}\n" for i in range(300)))
    args = [str(log) if a == "LOG" else str(tmp_path / "o") if a == "OUT" else
            str(tmp_path / a) if a.endswith(".csv") else a for a in args]
    assert main(args) == 2
    err = capsys.readouterr().err
    import re
    # argparse's own range check says "mintime correlate: error:"
    assert re.search(r"mintime( correlate)?: error:", err) and "Traceback" not in err, err
    assert re.search(match, err), err


@pytest.mark.slow
def test_simulate_out_round_trip(tmp_path, capsys, runs):
    """``mintime simulate --out`` writes the rigid car's replayed run as a log; correlated with
    the same car (noise-free log: the sigmas are the channels' resolutions) its error is tiny
    compared with sensor noise (error/sigma of the default noise < 0.2 on speed and a_y).  The
    first 8 s of the minimum-time skid-pad's inputs (run-in and the first right lap) keep the
    two replays (rigid, compliant) and the fit short."""
    inputs = tmp_path / "inputs.csv"
    run = runs["skidpad"]
    lines = ["t [s],delta_sw [rad],throttle [-],f_brake_pedal [N]"]
    for i in range(0, int(np.searchsorted(run["time"], 8.0)), 2):
        lines.append(f"{run['time'][i]},{run['steering_wheel_angle'][i]},{run['throttle'][i]},"
                     f"{run['brake_pedal_force'][i]}")
    inputs.write_text("\n".join(lines) + "\n")
    assert main(["simulate", "skidpad", "--inputs", str(inputs), "--out",
                 str(tmp_path / "sim")]) == 0
    log = logs.read_log(tmp_path / "sim" / "rigid.csv")
    assert "SYNTHETIC" in log[0].comments[0]
    sigma = {k: synth.NOISE[k] for k in synth.NOISE}
    c = cor.correlate(vm.load(None), log, Options(sigma=sigma, offsets=False))
    assert c.channels["speed"]["rms_over_sigma"] < 0.2
    assert c.channels["ay"]["rms_over_sigma"] < 0.2


def test_hidden_downforce_ranks_first(spec):
    """The shipped synthetic acceleration log (the car that drove it had cla 2.2 m^2, the file
    says 3.0): ranked by the score test without refitting, downforce comes first and its
    one-step magnitude is within 15 % of the truth (the issue's criterion); one straight-line
    run cannot tell it from its look-alikes (cosine of the residual signatures > 0.9), and the
    ranking says so."""
    from pathlib import Path
    path = Path(__file__).parents[1] / "notebooks" / "data" / "acceleration_synthetic.csv"
    c = cor.correlate(spec, logs.read_log(path), Options(candidates=True))
    top = c.candidates[0]
    assert top["name"] == "downforce" and top["parameter"] == "cla"
    assert top["magnitude_one_step"] == pytest.approx(2.2, rel=0.15)
    assert top["look_alikes"]
    assert [r["rank"] for r in c.candidates] == list(range(1, len(c.candidates) + 1))


@pytest.mark.slow
def test_hidden_downforce_from_both_example_logs(spec, capsys, tmp_path):
    """Both shipped logs together (skid-pad and acceleration): ``mintime correlate --add
    downforce`` prints the ranking with downforce first, its one-step magnitude within 2 % of
    2.2 m^2 and its refit within 1 % (the issue asks 15 %; measured 0.3 %), the truth inside the
    refit's 95 % interval widened by 1 % (the interval is the noise's alone: the collocation and
    the estimated sigmas are not in it), the verdict names it, and the fitted file holds it.
    (``--add`` alone refits only that effect: the top three, with ``--rank``, cost a minute
    more on 2 cores; ``test_hidden_downforce_ranks_first`` checks the ranking's look-alikes.)"""
    import json
    from pathlib import Path
    data = Path(__file__).parents[1] / "notebooks" / "data"
    files = [str(data / "skidpad_synthetic.csv"), str(data / "acceleration_synthetic.csv")]
    out_dir = tmp_path / "o"
    assert main(["correlate", *files, "--add", "downforce", "--quiet", "--out",
                 str(out_dir)]) == 0
    out = capsys.readouterr().out
    assert "candidate effects, ranked" in out and "verdict: downforce" in out
    first = [line for line in out.splitlines() if line.strip().startswith("1")][0]
    assert "downforce" in first
    info = json.loads((out_dir / "correlate.json").read_text())
    top = info["candidates"][0]
    assert top["name"] == "downforce"
    assert top["magnitude_one_step"] == pytest.approx(2.2, rel=0.02)
    assert top["refit"]["magnitude"] == pytest.approx(2.2, rel=0.01)
    lo, hi = top["refit"]["ci95"]
    assert 0.99 * lo < 2.2 < 1.01 * hi
    assert info["verdict"]["effect"] == "downforce"
    assert vm.load(out_dir / "vehicle_fitted.toml")["cla"] == pytest.approx(
        top["refit"]["magnitude"])


def test_duplicate_log_names_are_kept_apart(tmp_path, spec, runs):
    """Two files of one name (in two folders) are two logs with their own offsets."""
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    la = _log(tmp_path / "a", runs["acceleration"], seed=12, offsets={"ay": 0.3}, name="run")
    lb = _log(tmp_path / "b", runs["acceleration"], seed=13, offsets={"ay": -0.2}, name="run")
    c = cor.correlate(spec, la + lb)
    assert set(c.per_log) == {"run", "run_2"}
    assert abs(c.fit.estimates["run:offset_ay"] - 0.3) < 3 * c.fit.stderr("run:offset_ay")
    assert abs(c.fit.estimates["run_2:offset_ay"] + 0.2) < 3 * c.fit.stderr("run_2:offset_ay")


def _roll_mode(run: dict, f_n: float = 2.0, zeta: float = 0.5) -> dict:
    """``run`` with its roll rate replaced by that of a car whose body follows the quasi-static
    roll angle through a roll mode (natural frequency ``f_n`` Hz, damping ratio ``zeta``):
    ``phi'' = w^2 (phi_qs - phi) - 2 zeta w phi'``, integrated at 1 kHz."""
    t, rate = run["time"], run["roll_rate"]
    dt = (t[1] - t[0]) / 10
    phi_qs = np.interp(np.arange(0.0, t[-1] + dt / 2, dt), t, np.concatenate(
        [[0.0], np.cumsum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))]))
    w, phi, om, out = 2 * np.pi * f_n, 0.0, 0.0, []
    for k, target in enumerate(phi_qs):
        if k % 10 == 0:
            out.append(om)
        om += (w**2 * (target - phi) - 2 * zeta * w * om) * dt
        phi += om * dt
    return {**run, "roll_rate": np.array(out[:len(t)])}


def test_roll_and_pitch_rates_are_fitted_and_a_roll_lag_is_found(tmp_path, spec):
    """A step steer (0.08 rad in 0.15 s at 15 m/s) logged with roll and pitch gyros: the model's
    rates are those of its quasi-static roll and pitch angles, so on its own run both fit to the
    noise (error/sigma 0.6-1.3; measured 1.15 and 0.71: the free throttle follows part of the
    pitch gyro's noise) with no failing stretch.  The same log from a car whose body rolls
    through a 2 Hz roll mode (damping 0.5; the quasi-static model has none) fails on roll_rate
    alone, in a stretch that starts at the step (t = 1 s, within 0.1 s) and ends within 0.5 s of
    it: the comparison says where and in which channel the model's roll is too simple."""
    run = synth.model_run(spec, "step_steer", duration=4.0, gyros=True)
    assert np.max(np.abs(run["roll_rate"])) > 8 * synth.NOISE["roll_rate"]
    own = cor.correlate(spec, _log(tmp_path, run, seed=1, name="own"))
    for ch in ("roll_rate", "pitch_rate"):
        assert 0.6 < own.channels[ch]["rms_over_sigma"] < 1.3, ch
    assert own.stretches == []
    lag = cor.correlate(spec, _log(tmp_path, _roll_mode(run), seed=1, name="lag"))
    assert lag.channels["roll_rate"]["rms_over_sigma"] > 1.4
    assert len(lag.stretches) == 1 and lag.stretches[0]["channels"] == ["roll_rate"]
    assert 1.0 <= lag.stretches[0]["t_start"] <= 1.1 and lag.stretches[0]["t_end"] <= 1.5


