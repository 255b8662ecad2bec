"""The GG-V envelope (mintime/studies/envelope.py) against steady circles, the traction-limit
closed
form, the car's mirror symmetry, and its command line.

The references are independent of the envelope's NLP: steady circles come from the Newton
rootfinder of ``tests/steady.py`` on the same time-domain model, the traction limit from the
course notes' closed form (ch.04 eq.10) as in ``tests/test_vehicle.py``.  The solver runs
without compiled derivatives (its default): a test's few points are quicker than a compile.
"""

from __future__ import annotations

import argparse
import csv
import json
import math

import numpy as np
import pytest

import mintime.studies.envelope as envmod
from mintime.cli import main
from ocp.errors import InputError, SolveError
from mintime.studies.envelope import (EnvelopeSolver, check_directions, directions_arg, envelope,
                                      speeds_arg)
from vehicle.model import build_vehicle, load
from vehicle.tyre import MagicFormula, read_tir
from tests.steady import evaluate, solve_steady, steady_turn

G = 9.81
WHEELS = ("fl", "fr", "rl", "rr")
SPIN = tuple(f"omega_{w}" for w in WHEELS)


@pytest.fixture(scope="module")
def spec():
    return load()


@pytest.fixture(scope="module")
def solver(spec):
    """One limit NLP of the default car for the module (built once: ~1 s)."""
    return EnvelopeSolver(spec)


def steady_lateral_limit(spec, speed: float) -> float:
    """The largest lateral acceleration [m/s^2] of the steady circles at ``speed``.

    Steady turns (``v_x' = v_y' = psi_dot' = omega' = 0``, brakes off) are solved by Newton for
    a given steering-wheel angle, the radius free (``tests/steady.py``), continued from the
    0.8 g circle in steps of 0.01 rad past the largest a_y, which a golden-section search then
    refines to 1e-5 rad (a_y(delta) is smooth and flat at its peak: ~1e-9 in a_y).
    """
    model = build_vehicle(spec)
    p = model.parameter_values()
    keys = ("v_y", "psi_dot", "throttle", "a_x", "a_y") + SPIN

    def at(delta, guess):
        unknowns = {k: guess[k] for k in keys}
        return solve_steady(model, p, {"v_x": speed, "delta_sw": delta, "f_brake_pedal": 0.0},
                            unknowns, ("v_x", "v_y", "psi_dot") + SPIN)
    best = state = steady_turn(model, p, speed, speed**2 / (0.8 * G))
    delta, step = best["delta_sw"], 1e-2
    while delta < best["delta_sw"] + 2 * step:
        delta += step
        state = at(delta, state)
        best = state if state["a_y"] > best["a_y"] else best
    lo, hi = best["delta_sw"] - step, best["delta_sw"] + step
    ratio = (math.sqrt(5.0) - 1.0) / 2.0
    while hi - lo > 1e-5:
        d1, d2 = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        if at(d1, best)["a_y"] > at(d2, best)["a_y"]:
            hi = d2
        else:
            lo = d1
    return at((lo + hi) / 2, best)["a_y"]


@pytest.mark.parametrize("speed", [12.0, 20.0])
def test_lateral_limit_is_the_steady_circle_limit(solver, spec, speed):
    """At ax = 0 (direction 90 deg) the envelope's lateral limit equals the largest a_y of the
    full model's steady circles at the same speed.  Tolerance 1 % (the issue's); the two solve
    the same equations (ax = v_x' = 0 is a steady circle), so they agree to the solvers'
    precision (measured: 1e-5).  Directions 0-90 deg so that the 90 deg point has neighbours."""
    env = solver.solve_envelope([speed], np.radians([0.0, 30.0, 60.0, 90.0]))
    reference = steady_lateral_limit(spec, speed)
    assert reference > 1.3 * G                              # a real limit, not a light turn
    assert env.a_x[0, -1] == pytest.approx(0.0, abs=1e-6)
    assert env.a_y[0, -1] == pytest.approx(reference, rel=0.01)
    assert env.limit(90.0)[0] == pytest.approx(env.a_y[0, -1], rel=1e-12)


def test_traction_limit_is_the_closed_form(spec):
    """Pure forward acceleration (direction 0) of a rear-wheel-drive car at its traction limit:
    course notes ch.04 eq.10, ``a_x = mu g a / (L - mu h)``, with the front wheels' spin-up
    ``2 I a / R^2`` in the denominator as ``2 I L / (m R^2)``.

    The car of ``tests/test_vehicle.py::test_traction_limited_acceleration``: no aero, no power
    limit, ample motor torque and speed, camber and toe off, load-independent friction (PDX2 =
    0), wheel inertia 1e-3 kg m^2 and no motor inertia.  Tolerance 1e-4 against the corrected
    form (what the closed form leaves out: the rear tyres' rolling slip; measured 1e-6), 0.5 %
    against the plain one (the issue's).
    """
    car = spec.with_values(aero=False, power_limit=False, motor_torque_max=500.0,
                           motor_power_max=1e7, motor_speed_max=5000.0, wheel_inertia=1e-3,
                           motor_inertia=0.0, camber=False, toe_rear=0.0, toe_front=0.0)
    car.tyre_overrides.update({"PDX2": 0.0})
    mu = MagicFormula(read_tir(car["tyre_file"], car.tyre_overrides)).peak_friction(700.0, "x")
    m, L, a, h = car["mass"], car["wheelbase"], car["cg_to_front_axle"], car["cg_height"]
    r_t = car["tyre_radius"]
    a_ref = mu * G * a / (L - mu * h)
    a_corrected = mu * G * a / (L - mu * h + 2 * car["wheel_inertia"] * L / (m * r_t**2))
    env = envelope(car, [15.0], [0.0])
    assert env.a_y[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert env.a_x[0, 0] == pytest.approx(a_corrected, rel=1e-4)
    assert env.a_x[0, 0] == pytest.approx(a_ref, rel=5e-3)


def test_left_and_right_limits_are_mirror_images(solver):
    """The car is left-right symmetric, so the limit in direction -theta is the mirror image of
    that in theta: same ax, opposite ay.  Left and right are solved in separate calls (no
    mirror-image start between them).  Tolerance 1e-5 relative (IPOPT's tol 1e-9 on scaled
    variables of order one); the points differ by metres per second squared from each other,
    so a wrong sign or a one-sided effect would show."""
    left = np.radians([20.0, 90.0, 135.0])
    a = solver.solve_envelope([18.0], left)
    b = solver.solve_envelope([18.0], -left)
    assert np.all(a.a_y[0] > 3.0)
    assert b.a_x[0] == pytest.approx(a.a_x[0], rel=1e-5, abs=1e-6)
    assert b.a_y[0] == pytest.approx(-a.a_y[0], rel=1e-5)


def test_limit_points_are_quasi_steady_states_of_the_relaxed_model(solver, spec):
    """With ``[effects] tyre_relaxation`` the envelope is solved without the lag (its relaxed
    slips equal the kinematic ones in a quasi-steady state).  Check that claim on the model
    with the lag: at each limit point, with the relaxed slips set to the kinematic ones, every
    derivative is what the quasi-steady state asks -- v_y', psi_dot' and the relaxed slips'
    derivatives 0, omega' = omega v_x'/v_x -- and v_x' is the point's ax.  Tolerance 1e-7 in
    SI (IPOPT's tol 1e-9 on scaled equations); the points are limits of 10-17 m/s^2, and the
    lag's derivatives are (V / sigma) times a slip difference, so a wrong slip would show."""
    env = solver.solve_envelope([15.0], np.radians([0.0, 60.0, 90.0, 180.0]))
    relaxed = build_vehicle(spec.with_values(tyre_relaxation=True))
    p = relaxed.parameter_values()
    for k in range(len(env.directions)):
        c = {n: v[0, k] for n, v in env.channels.items()}
        x = {n: c[n] for n in relaxed.names("states") if n in c}
        x.update({f"{s}_relaxed_{w}": c[f"{s}_{w}"] for s in ("alpha", "kappa") for w in WHEELS})
        out = evaluate(relaxed, p, x, {n: c[n] for n in relaxed.names("algebraics")})
        xdot = dict(zip(relaxed.names("states"), out["xdot"]))
        assert xdot["v_x"] == pytest.approx(env.a_x[0, k], abs=1e-7)
        assert np.abs(out["res"]).max() < 1e-6                      # Newton's law [N]
        for name in ("v_y", "psi_dot", *(n for n in xdot if "_relaxed_" in n)):
            assert xdot[name] == pytest.approx(0.0, abs=1e-7), name
        for name in SPIN:
            assert xdot[name] == pytest.approx(c[name] * xdot["v_x"] / c["v_x"], abs=1e-6)
    assert env.a_y[0, 2] > 1.3 * G


def test_speed_direction_and_structure_errors(solver, spec):
    """Every InputError of the API names the option and what is allowed."""
    with pytest.raises(InputError, match=r"--speeds: 0.5 is no speed for the envelope; give "
                                         r"speeds from 2 to"):
        envelope(spec, [0.5, 10.0])
    with pytest.raises(InputError, match=r"--speeds: 50 is no speed .*chassis.speed_max"):
        solver.solve_envelope([50.0], 4)
    with pytest.raises(InputError, match=r"--speeds: none is no speed"):
        envelope(spec, [])
    with pytest.raises(InputError, match=r"--directions 3: give an integer from 4 to 360"):
        check_directions(3)
    with pytest.raises(InputError, match=r"switches other \[effects\] than the one it was built"):
        solver.solve_envelope([15.0], 4, spec=spec.with_values(compliance=True))


def test_no_convergence_is_a_solve_error(spec):
    """A point that converges from no start is a SolveError naming it and IPOPT's status."""
    tight = EnvelopeSolver(spec, ipopt={"max_iter": 1})
    with pytest.raises(SolveError, match=r"envelope point at 15 m/s, direction 45.0 deg: IPOPT "
                                         r"did not converge \(Maximum_Iterations_Exceeded\)"):
        tight.solve_envelope([15.0], [math.radians(45.0)])


@pytest.mark.parametrize("text, message", [
    ("10:30", r"must be START:STOP:COUNT"), ("10:30:0", r"COUNT 1..100"),
    ("fast", r"got 'fast'"), ("10,nan", r"speeds must be finite numbers in m/s")])
def test_speeds_option_errors(text, message):
    """--speeds: malformed ranges and lists."""
    with pytest.raises(argparse.ArgumentTypeError, match=message):
        speeds_arg(text)


def test_speeds_and_directions_options():
    """START:STOP:COUNT includes both ends (as the sweep's ranges); lists and one speed."""
    assert speeds_arg("10:30:5").tolist() == [10.0, 15.0, 20.0, 25.0, 30.0]
    assert speeds_arg("12,18.5").tolist() == [12.0, 18.5]
    assert directions_arg("24") == 24
    with pytest.raises(argparse.ArgumentTypeError, match=r"must be an integer from 4 to 360"):
        directions_arg("2.5")


@pytest.fixture()
def no_jit(monkeypatch):
    monkeypatch.setenv("MINTIME_JIT", "0")


def test_command_writes_csv_plot_and_summary(tmp_path, capsys, no_jit, solver):
    """``mintime envelope`` writes the CSV (the API's numbers, in m/s^2 and g), the plot and
    the summary, prints the limits and says the data are synthetic."""
    out = tmp_path / "env"
    assert main(["envelope", "--speeds", "15", "--directions", "4", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "synthetic" in printed and "ay, ax=0 left [g]" in printed
    assert sorted(p.name for p in out.iterdir()) == ["envelope.csv", "envelope.json",
                                                     "envelope.png"]
    lines = (out / "envelope.csv").read_text().splitlines()
    assert lines[0].startswith("# ") and "synthetic" in lines[0]
    rows = list(csv.DictReader(lines[1:]))
    assert [float(r["direction [deg]"]) for r in rows] == [0.0, 90.0, 180.0, 270.0]
    ref = solver.solve_envelope([15.0], 4)
    for k, row in enumerate(rows):
        assert float(row["ax [m/s^2]"]) == pytest.approx(ref.a_x[0, k], rel=1e-5, abs=1e-6)
        assert float(row["ay [g]"]) == pytest.approx(ref.a_y[0, k] / G, rel=1e-5, abs=1e-6)
    info = json.loads((out / "envelope.json").read_text())
    assert "synthetic" in info["note"] and info["directions"] == 4
    assert info["limits_by_speed"]["15"]["ay_at_ax0_left_m_s2"] == pytest.approx(ref.a_y[0, 1],
                                                                                 rel=1e-5)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]   # no temporaries


def test_command_errors_leave_no_output(tmp_path, capsys, no_jit, monkeypatch):
    """Bad options are exit 2, a foreign --out directory exit 2 untouched, and a point that
    does not converge exit 3 with nothing written."""
    assert main(["envelope", "--speeds", "10:30", "--out", str(tmp_path / "a")]) == 2
    assert "START:STOP:COUNT" in capsys.readouterr().err
    assert main(["envelope", "--speeds", "60", "--out", str(tmp_path / "a")]) == 2
    assert "--speeds: 60 is no speed" in capsys.readouterr().err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["envelope", "--speeds", "15", "--out", str(foreign)]) == 2
    assert "holds files mintime did not write (notes.txt)" in capsys.readouterr().err
    assert (foreign / "notes.txt").read_text() == "mine"
    monkeypatch.setitem(envmod.IPOPT, "max_iter", 1)
    assert main(["envelope", "--speeds", "15", "--directions", "4",
                 "--out", str(tmp_path / "b")]) == 3
    assert "did not converge" in capsys.readouterr().err
    assert not (tmp_path / "b").exists()
