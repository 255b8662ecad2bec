"""Forward simulation: the integrator against a closed form, the replay of optimal inputs
against the optimum, and every error of an inputs file."""

import numpy as np
import pytest

from mintime.cli import main
from ocp.errors import InputError
from mintime.events.run import run
from mintime.events.simulate import SimulationResult, read_inputs, replay_segment
from ocp.model import ModelBuilder
from ocp.simulate import SimulationError, simulate
from tracks.events import skidpad
from vehicle.model import build_vehicle, load


def test_integrator_matches_closed_form():
    """A DAE x' = z, 0 = z - (a0 + u) integrated with IDAS from x = 0: x(t) = (a0 + u) t^2 / 2
    for the ODE pair (x, v); tolerance 1e-6 (integrator tolerances 1e-8)."""
    b = ModelBuilder("box")
    x, v = b.state("x", "m"), b.state("v", "m/s")
    u = b.control("u", "m/s^2")
    a = b.algebraic("a", "m/s^2")
    a0 = b.parameter("a0", "m/s^2", 2.0)
    b.set_der(x, v)
    b.set_der(v, a)
    b.subject_to_eq("accel", a - (a0 + u), "m/s^2")
    m = b.build()
    t = np.linspace(0.0, 2.0, 41)
    ch = simulate(m, np.zeros(2), np.zeros(1), np.array([2.0]), t, np.full((1, 40), 1.0))
    assert np.allclose(ch["x"], 3.0 * t**2 / 2, atol=1e-6)


def test_integrator_failure_keeps_the_partial_run():
    """x' = x^2 from x = 1 blows up at t = 1 (x = 1 / (1 - t)): the integrator stops there with
    SimulationError at t within one 0.05 s step of 1, and the channels it reached follow the
    closed form (1e-5 relative: integrator tolerances 1e-8, x up to ~20)."""
    b = ModelBuilder("blowup")
    x = b.state("x", "-")
    u = b.control("u", "-")
    z = b.algebraic("z", "-")
    b.set_der(x, z + 0 * u)
    b.subject_to_eq("square", z - x**2, "-")
    t = np.linspace(0.0, 2.0, 41)
    with pytest.raises(SimulationError, match="failed at t") as info:
        simulate(b.build(), np.ones(1), np.ones(1), np.zeros(0), t, np.zeros((1, 40)))
    assert 0.9 <= info.value.t <= 1.0
    part = info.value.partial
    assert part["t"][-1] < 1.0 and len(part["t"]) >= 18
    assert np.allclose(part["x"], 1.0 / (1.0 - part["t"]), rtol=1e-5)


def test_simulation_table_marks_what_a_stopped_car_did_not_reach():
    """A case that stopped early shows dashes for the laps it did not complete, no change for
    them, and one line saying where and why it stopped."""
    from mintime.cli import format_simulation

    ch = {"a_y": np.array([0.0, 14.0])}
    rigid = SimulationResult(ch, [4.7, 4.71], "replay", entry_time=1.75)
    compliant = SimulationResult(ch, [7.9], "replay", entry_time=1.99,
                                 stopped="stopped at t = 12.88 s (IDAS: IDA_CONV_FAIL)")
    text = format_simulation("skidpad", {"rigid": rigid, "compliant": compliant})
    rows = {line[:36].strip(): line[36:].split() for line in text.splitlines()[2:]}
    assert rows["lap 2 [s]"] == ["4.710", "-"]
    assert rows["lap 1 [s]"] == ["4.700", "7.900", "+68.09%"]
    assert rows["start to the timing line [s]"][:2] == ["1.750", "1.990"]
    assert "compliant car: stopped at t = 12.88 s (IDAS: IDA_CONV_FAIL)" in text
    assert "rigid car:" not in text


def test_replayed_optimal_inputs_give_the_optimal_lap_time():
    """The issue's check: with the optimal inputs replayed (piecewise-linear between the
    collocation points) from the optimal state at the start of the timed right lap, the
    simulated lap time equals the optimal one within 0.5 % (measured: 0.002 %)."""
    spec, event = load(), skidpad()
    result = run(event, spec)
    model = build_vehicle(spec)
    sim = replay_segment(model, model.parameter_values(), event, result.solution,
                         event.timed[0])
    assert sim.lap_times, "the simulated car never completed the lap"
    assert sim.lap_times[0] == pytest.approx(result.lap_times["right lap"], rel=5e-3)


def _write(tmp_path, text):
    path = tmp_path / "inputs.csv"
    path.write_text(text)
    return str(path)


def test_inputs_file_user_units(tmp_path):
    """Columns in deg, % and kg are converted to SI (exact factors)."""
    path = _write(tmp_path, "t [s],delta_sw_deg [deg],throttle_pct [%],f_brake_pedal_kg [kg]\n"
                            "0,10,50,0\n1,20,100,10\n")
    inp = read_inputs(path)
    assert inp.values["delta_sw"][1] == pytest.approx(np.radians(20))
    assert inp.values["throttle"][0] == 0.5
    assert inp.values["f_brake_pedal"][1] == pytest.approx(98.1)


@pytest.mark.parametrize("text, match", [
    ("delta_sw [rad],throttle [-],f_brake_pedal [N]\n0,0,0\n1,0,0\n", "no time column"),
    ("t [s],throttle [-],f_brake_pedal [N]\n0,0,0\n1,0,0\n", "no column for delta_sw"),
    ("t [s],delta_sw [rad],throttle [-],f_brake_pedal [N]\n0,0,0,0\n", "at least two rows"),
    ("t [s],delta_sw [rad],throttle [-],f_brake_pedal [N]\n0,0,0,0\n0,1,0,0\n", "increase"),
    ("t [s],delta_sw [rad],throttle [-],f_brake_pedal [N]\n0,0,x,0\n1,0,0,0\n", "non-numeric"),
    ("t [s],delta_sw [furlong],throttle [-],f_brake_pedal [N]\n0,0,0,0\n1,0,0,0\n",
     "no column for delta_sw"),
])
def test_inputs_file_errors(tmp_path, text, match):
    """Each malformed inputs file gets one message naming the problem."""
    with pytest.raises(InputError, match=match):
        read_inputs(_write(tmp_path, text))


def test_inputs_file_missing():
    with pytest.raises(InputError, match="cannot be read"):
        read_inputs("/nonexistent/inputs.csv")


def test_simulate_command_errors(capsys, tmp_path):
    """Bad simulate options exit 2 with one message, no traceback."""
    assert main(["simulate", "acceleration", "--inputs", "constant"]) == 2
    assert "supports the skidpad event" in capsys.readouterr().err
    assert main(["simulate", "skidpad", "--inputs", str(tmp_path / "none.csv")]) == 2
    err = capsys.readouterr().err
    assert "cannot be read" in err and "Traceback" not in err


HEAD = "t [s],delta_sw [rad],throttle [-],f_brake_pedal [N]\n"


@pytest.mark.parametrize("text, match", [
    (HEAD + "".join(f"{1000 * i},0,0.5,0\n" for i in range(200)),
     r"span 199000 s, more than the 300 s .*median step is 1000, likely the times are in "
     r"milliseconds"),
    (HEAD + "0,0,0.5,0\n1e9,0,0.5,0\n", r"span 1e\+09 s, more than the 300 s a replay may last$"),
    (HEAD + "0,0,0.5,0\n1,0,0.5\n", r"line 3: 3 cells, the header has 4"),
    (HEAD + "0,0,0.5,0\n1,0,1e400,0\n", r"line 3: column 'throttle \[-\]' = '1e400' is not a "
                                        r"finite number \(nan, inf or too large\); give a number "
                                        r"within 0 \.\. 1$"),
    (HEAD + "0,30,0.5,0\n1,0,0.5,0\n", r"delta_sw reaches 30 rad.*likely degrees"),
    (HEAD + "0,0,50,0\n1,0,0.5,0\n", r"throttle reaches 50 -.*likely %"),
    (HEAD + "0,0,0.5,9000\n1,0,0.5,0\n", r"f_brake_pedal reaches 9000 N"),
    ("", r"is empty"),
])
def test_inputs_file_refused_with_the_likely_unit(tmp_path, text, match):
    """Times in ms (runs for minutes otherwise), a 1e9 s span (a 1.46 TiB grid otherwise), rows
    of another length, 1e400, inputs in the wrong unit: one InputError each."""
    with pytest.raises(InputError, match=match):
        read_inputs(_write(tmp_path, text))


def test_inputs_file_in_milliseconds_when_named_so(tmp_path):
    """'t [ms]' is converted: 0, 500, 1000 ms are 0, 0.5, 1 s (exact factor 1e-3)."""
    inp = read_inputs(_write(tmp_path, "t [ms],delta_sw [rad],throttle [-],f_brake_pedal [N]\n"
                                       "0,0,0.5,0\n500,0.1,0.5,0\n1000,0.2,0.5,0\n"))
    assert np.array_equal(inp.t, [0.0, 0.5, 1.0])


def test_inputs_file_that_is_no_text(tmp_path):
    """A binary file and a directory are input errors naming the file."""
    path = tmp_path / "bin.csv"
    path.write_bytes(b"t [s]\x00\x01")
    with pytest.raises(InputError, match=r"bin\.csv' cannot be read: is a binary file"):
        read_inputs(str(path))
    with pytest.raises(InputError, match="is a directory"):
        read_inputs(str(tmp_path))


# ------------------------------------------------------- inputs outside what the car can do
CAR_HEAD = "t [s],delta_sw_deg [deg],throttle_pct [%],f_brake_pedal [N]\n"


@pytest.mark.parametrize("rows, match", [
    ("0,0,50,0\n1.5,0,50,-1000\n",
     r"line 3 \(t = 1\.5 s\): column 'f_brake_pedal \[N\]' = -1000 N is outside 0 \.\. 1000 N "
     r"\(a pedal pushes, it cannot pull; at most driver\.brake_force_max = 1000 N of the vehicle "
     r"file\); correct the value"),
    ("0,0,50,0\n1,0,50,1200\n",
     r"line 3 \(t = 1 s\): column 'f_brake_pedal \[N\]' = 1200 N is outside 0 \.\. 1000 N"),
    ("0,0,-5,0\n1,0,50,0\n",
     r"line 2 \(t = 0 s\): column 'throttle_pct \[%\]' = -5 % is outside 0 \.\. 100 % \(a pedal "
     r"position from released to floored\)"),
    ("0,0,50,0\n1,0,120,0\n", r"column 'throttle_pct \[%\]' = 120 % is outside 0 \.\. 100 %"),
    ("0,0,50,0\n1,-120,50,0\n",
     r"line 3 \(t = 1 s\): column 'delta_sw_deg \[deg\]' = -120 deg is outside -90\.0002 \.\. "
     r"90\.0002 deg \(either way up to driver\.steering_wheel_max = 1\.5708 rad of the vehicle "
     r"file\)"),
    ("0,0,50,0\n1,nan,50,0\n",
     r"line 3: column 'delta_sw_deg \[deg\]' = 'nan' is not a finite number .*give a number "
     r"within -90\.0002 \.\. 90\.0002 deg"),
    ("0,0,50,0\n1,0,50,inf\n",
     r"line 3: column 'f_brake_pedal \[N\]' = 'inf' is not a finite number .*within 0 \.\. "
     r"1000 N"),
], ids=["pulled pedal", "pedal above brake_force_max", "negative throttle", "throttle > 100 %",
        "steering beyond steering_wheel_max", "nan", "inf"])
def test_simulate_refuses_inputs_the_car_cannot_have(capsys, tmp_path, rows, match):
    """A brake pedal force below 0 (-1000 N: a pedal that pulls) or above the default car's
    brake_force_max (1000 N), a throttle outside 0..100 %, a steering wheel angle beyond its
    steering_wheel_max (1.5708 rad = 90.0002 deg) and non-finite cells: exit 2, one message
    naming the column, the line and time, the value and the range in the column's unit."""
    import re
    path = _write(tmp_path, CAR_HEAD + rows)
    assert main(["simulate", "skidpad", "--inputs", path]) == 2
    err = capsys.readouterr().err
    assert re.search(match, err), err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_inputs_within_float_noise_of_the_bounds_are_accepted(tmp_path):
    """Float noise of mintime's own outputs (a pedal at -1e-9 N, a throttle 1e-9 above 1, the
    steering 1e-9 rad beyond its limit) is accepted and kept as it is: the tolerance is 1e-6 of
    each range's span (TOLERANCE); -1e-2 N on a 1000 N pedal (1e-5 of the span) is not."""
    from mintime.events.simulate import TOLERANCE, input_bounds
    bounds = input_bounds(load())
    sw = bounds["delta_sw"][1]
    inp = read_inputs(_write(tmp_path, f"{HEAD}0,{sw + 1e-9},1.000000001,-1e-9\n1,0,0.5,0\n"),
                      bounds)
    assert inp.values["f_brake_pedal"][0] == -1e-9
    assert TOLERANCE == 1e-6
    with pytest.raises(InputError, match=r"'f_brake_pedal \[N\]' = -0\.01 N is outside "
                                         r"0 \.\. 1000"):
        read_inputs(_write(tmp_path, f"{HEAD}0,0,0.5,-0.01\n1,0,0.5,0\n"), bounds)


def test_without_a_car_only_the_car_independent_ends_hold(tmp_path):
    """read_inputs without bounds: a pulled pedal and a throttle above 1 are refused (no car
    has them); 3 rad of steering (within LIMITS' two turns) and 3000 N of pedal pass."""
    with pytest.raises(InputError, match=r"= -5 N is outside 0 \.\. inf N \(a pedal pushes, it "
                                         r"cannot pull\)"):
        read_inputs(_write(tmp_path, f"{HEAD}0,0,0.5,-5\n1,0,0.5,0\n"))
    with pytest.raises(InputError, match=r"'throttle \[-\]' = 1\.2 is outside 0 \.\. 1 \("):
        read_inputs(_write(tmp_path, f"{HEAD}0,0,1.2,0\n1,0,0.5,0\n"))
    inp = read_inputs(_write(tmp_path, f"{HEAD}0,3,0.5,3000\n1,0,0.5,0\n"))
    assert inp.values["delta_sw"][0] == 3.0
