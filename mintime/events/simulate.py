"""Forward simulation of the car with given driver inputs (the seed thesis' kind of simulation).

Driver inputs are the steering wheel angle, throttle and brake pedal force as functions of time:
either constant (the thesis holds steering and throttle fixed and lets the car run one lap) or
read from a CSV with a time column (``t [s]``) and input columns named as mintime's own channels
(``delta_sw [rad]`` or ``delta_sw_deg [deg]``, ``throttle [-]`` or ``throttle_pct [%]``,
``f_brake_pedal [N]`` or ``f_brake_pedal_kg [kg]``), so a result's ``channels.csv`` -- or a
logged run with those headers -- can be replayed.  The model is the optimiser's own (rates of the
inputs are its controls: piecewise-linear inputs give piecewise-constant rates).  Inputs the car
cannot have are refused, as the optimiser's bounds (:func:`input_bounds`): a brake pedal force
below 0 or above ``brake_force_max``, a throttle outside 0..1, a steering wheel angle beyond
``steering_wheel_max``, within float noise (:data:`TOLERANCE`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.errors import InputError
from mintime.files import write_atomically
from mintime.logs.write import write_log
from ocp.model import Model
from ocp.simulate import SimulationError, add_planar_pose, simulate
from tracks.loaders import read_text_file
from vehicle.context import G
from vehicle.model import build_vehicle

INPUTS = ("delta_sw", "throttle", "f_brake_pedal")
UNIT_FACTORS = {"delta_sw": {"rad": 1.0, "deg": np.pi / 180}, "throttle": {"-": 1.0, "%": 0.01},
                "f_brake_pedal": {"N": 1.0, "kg": G}}
DT = 0.005  # s, control grid of the simulation (inputs interpolated on it)


@dataclass
class DriverInputs:
    """Driver inputs against time, SI: ``t`` [s], ``delta_sw`` [rad], ``throttle`` [-],
    ``f_brake_pedal`` [N]."""

    t: np.ndarray
    values: dict[str, np.ndarray]

    def at(self, t: np.ndarray) -> dict[str, np.ndarray]:
        """Inputs interpolated linearly at times ``t`` (held constant beyond the ends)."""
        return {k: np.interp(t, self.t, v) for k, v in self.values.items()}


def constant_inputs(delta_sw: float, throttle: float, f_brake_pedal: float = 0.0) -> DriverInputs:
    """Inputs held fixed for all time."""
    return DriverInputs(np.array([0.0, 1e6]), {"delta_sw": np.full(2, delta_sw),
                                               "throttle": np.full(2, throttle),
                                               "f_brake_pedal": np.full(2, f_brake_pedal)})


def _column(header: list[str], name: str, path: str) -> tuple[int, float]:
    """Index and SI factor of the input ``name`` in a CSV header of 'name [unit]' cells."""
    for i, cell in enumerate(header):
        base, _, unit = cell.strip().partition("[")
        base, unit = base.strip(), unit.rstrip("]").strip()
        for alias, wanted in ((name, None), (f"{name}_deg", "deg"), (f"{name}_pct", "%"),
                              (f"{name}_kg", "kg")):
            if base == alias and unit in UNIT_FACTORS[name] and (wanted in (None, unit)):
                return i, UNIT_FACTORS[name][unit]
    raise InputError(f"inputs file '{path}' has no column for {name}; give one of "
                     f"'{name} [{'|'.join(UNIT_FACTORS[name])}]' or the _deg/_pct/_kg variants")


MAX_SPAN = 300.0  # [s] longest replay: a skid-pad run is ~25 s; 1e9 s would need 1.5 TiB
MAX_BYTES = 50_000_000   # an inputs CSV at 1 kHz for MAX_SPAN is ~10 MB
TIME_UNITS = {"t": 1.0, "t [s]": 1.0, "t [ms]": 1e-3}
LIMITS = {"delta_sw": (4 * np.pi, "rad", "two turns of the steering wheel; likely degrees: "
                       "use 'delta_sw_deg [deg]'"),
          "throttle": (1.5, "-", "a fraction 0..1; likely %: use 'throttle_pct [%]'"),
          "f_brake_pedal": (5000.0, "N", "5 kN, more than a driver can push; likely another "
                            "unit: give N or 'f_brake_pedal_kg [kg]'")}
INPUTS_HINT = ("a CSV with a header row 't [s]', 'delta_sw [rad]', 'throttle [-]', "
               "'f_brake_pedal [N]'")
# Float noise allowed beyond an input's range, as a fraction of the range's span: mintime's own
# outputs stay inside the bounds to ~1e-8 (IPOPT's bound_relax_factor 1e-8 on scaled variables;
# IDAS integrates the inputs from their rates at abstol/reltol 1e-8), e.g. a pedal force of
# -1e-9 N in a replayed channels.csv; 1e-6 of the span (1e-3 N of a 1000 N pedal, 1e-6 of the
# throttle) passes that noise and is far below any sensor's resolution (synth.NOISE: 5 N of
# pedal force, 0.003 of throttle), so no real excursion is let through.  A range open at one
# end (no vehicle given) takes a span of 1 (SI).
TOLERANCE = 1e-6


def input_bounds(spec=None) -> dict[str, tuple[float, float, str]]:
    """Allowed range (SI) of each driver input and why: the throttle a pedal position 0..1,
    the brake pedal force 0..``driver.brake_force_max`` (a pedal pushes, it cannot pull), the
    steering wheel within +-``driver.steering_wheel_max`` -- the bounds the optimiser's inputs
    have (``vehicle/driver.py``).  Without a vehicle ``spec`` only the car-independent ends
    hold (no steering limit, no largest pedal force)."""
    sw = np.inf if spec is None else float(spec["steering_wheel_max"])
    f_max = np.inf if spec is None else float(spec["brake_force_max"])
    car = ("", "") if spec is None else (
        f"either way up to driver.steering_wheel_max = {sw:.6g} rad of the vehicle file",
        f"; at most driver.brake_force_max = {f_max:.6g} N of the vehicle file")
    return {"delta_sw": (-sw, sw, car[0] or "any car's steering wheel"),
            "throttle": (0.0, 1.0, "a pedal position from released to floored"),
            "f_brake_pedal": (0.0, f_max, f"a pedal pushes, it cannot pull{car[1]}")}


def _unit(cell: str) -> str:
    """The unit of a header cell 'name [unit]' ('' without one)."""
    return cell.partition("[")[2].rstrip("]").strip()


def _span(lo: float, hi: float, unit: str) -> str:
    """``"0 .. 100 %"`` (``"0 .. inf N"`` open at one end): a range in a column's unit, ``-``
    left out."""
    return f"{lo:.6g} .. {hi:.6g}" + ("" if unit in ("", "-") else f" {unit}")


def _check_range(path: str, cell: str, numbers: list[int], t: np.ndarray, raw: np.ndarray,
                 factor: float, bounds: tuple[float, float, str]) -> None:
    """InputError at the first value of a column (``raw``, in its own unit; ``factor`` to SI)
    outside ``bounds`` (SI) by more than :data:`TOLERANCE` of the span, naming the column, the
    line, the time, the value and the range in the column's unit."""
    lo, hi, why = bounds
    span = hi - lo if np.isfinite(hi - lo) else 1.0
    si = raw * factor
    bad = np.flatnonzero((si < lo - TOLERANCE * span) | (si > hi + TOLERANCE * span))
    if bad.size == 0:
        return
    k = int(bad[0])
    unit = _unit(cell)
    shown = f"{raw[k]:.6g}" + ("" if unit in ("", "-") else f" {unit}")
    raise InputError(f"inputs file '{path}' line {numbers[k]} (t = {t[k]:.6g} s): column "
                     f"'{cell}' = {shown} is outside {_span(lo / factor, hi / factor, unit)} "
                     f"({why}); correct the value or clip it to the range")


def _rows(path: str, lines: list[tuple[int, str]], header: list[str],
          allowed: dict[int, str] | None = None) -> np.ndarray:
    """``(n, len(header))`` numbers of the data lines; InputError naming the line (and the
    column of a non-finite cell, with its range ``allowed[column]`` if given)."""
    width = len(header)
    data = np.empty((len(lines), width))
    for k, (number, line) in enumerate(lines):
        cells = line.split(",")
        if len(cells) != width:
            raise InputError(f"inputs file '{path}' line {number}: {len(cells)} cells, the header "
                             f"has {width}; fix or remove the line")
        try:
            data[k] = [float(c) for c in cells]
        except ValueError:
            raise InputError(f"inputs file '{path}' line {number}: non-numeric cell in "
                             f"{line[:60]!r}; every cell must be a number") from None
        if not np.all(np.isfinite(data[k])):
            i = int(np.flatnonzero(~np.isfinite(data[k]))[0])
            within = f" within {allowed[i]}" if allowed and i in allowed else ""
            raise InputError(f"inputs file '{path}' line {number}: column "
                             f"'{header[i].strip()}' = {cells[i].strip()[:30]!r} is not a finite "
                             f"number (nan, inf or too large); give a number{within}")
    return data


def _time(path: str, t: np.ndarray) -> np.ndarray:
    """Times from 0 [s]; InputError unless strictly increasing within :data:`MAX_SPAN`."""
    if np.any(np.diff(t) <= 0):
        i = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise InputError(f"inputs file '{path}': times must increase strictly (row {i + 2}: "
                         f"{t[i + 1]:g} after {t[i]:g})")
    span = float(t[-1] - t[0])
    if span > MAX_SPAN:
        step = float(np.median(np.diff(t)))
        likely = (f"; its median step is {step:g}, likely the times are in milliseconds: name "
                  "the column 't [ms]' or give seconds") if step >= 1.0 and span / 1e3 <= MAX_SPAN else ""
        raise InputError(f"inputs file '{path}': the times span {span:.6g} s, more than the "
                         f"{MAX_SPAN:g} s a replay may last{likely}")
    return t - t[0]


def read_inputs(path: str, bounds: dict | None = None) -> DriverInputs:
    """Driver inputs from a CSV (see the module docstring); InputError naming what is wrong.

    Refused besides a file that cannot be read as text (:func:`tracks.loaders.read_text_file`):
    a missing time column, rows of another length than the header, non-numeric or non-finite
    cells, times not strictly increasing or spanning more than :data:`MAX_SPAN` (a column in
    milliseconds is named as such), inputs beyond :data:`LIMITS` (with the likely unit), and
    inputs outside ``bounds`` (:func:`input_bounds` of the car; default: of any car) by more
    than :data:`TOLERANCE` -- a negative pedal force, a throttle outside 0..1 (0..100 %), a
    steering wheel angle beyond ``driver.steering_wheel_max`` -- naming the column, the line,
    the time, the value and the range in the column's unit.
    """

    text = read_text_file(path, f"inputs file '{path}' cannot be read", INPUTS_HINT, MAX_BYTES)
    lines = [(n, line.strip()) for n, line in enumerate(text.splitlines(), start=1) if line.strip()]
    if not lines:
        raise InputError(f"inputs file '{path}' is empty; give {INPUTS_HINT}")
    header = lines[0][1].split(",")
    ti = next((i for i, c in enumerate(header) if " ".join(c.split()) in TIME_UNITS), None)
    if ti is None:
        raise InputError(f"inputs file '{path}' has no time column 't [s]' (or 't [ms]')")
    columns = {name: _column(header, name, path) for name in INPUTS}
    if len(lines) < 3:
        raise InputError(f"inputs file '{path}' needs at least two rows of numbers and no "
                         "empty or non-numeric cells")
    bounds = input_bounds() if bounds is None else bounds
    allowed = {i: _span(bounds[name][0] / f, bounds[name][1] / f, _unit(header[i]))
               for name, (i, f) in columns.items()}
    data = _rows(path, lines[1:], header, allowed)
    t_file = data[:, ti] * TIME_UNITS[" ".join(header[ti].split())]
    t = _time(path, t_file)
    numbers = [n for n, _ in lines[1:]]
    values = {}
    for name, (i, factor) in columns.items():
        values[name] = data[:, i] * factor
        limit, unit, why = LIMITS[name]
        worst = float(np.max(np.abs(values[name])))
        if worst > limit:
            raise InputError(f"inputs file '{path}': {name} reaches {worst:.4g} {unit}, beyond "
                             f"{limit:.4g} {unit} ({why})")
        _check_range(path, header[i].strip(), numbers, t_file, data[:, i], factor,
                     bounds[name])
    return DriverInputs(t, values)


def run_inputs(model: Model, inputs: DriverInputs, x0: dict[str, float], p: np.ndarray,
               duration: float, stop=None) -> tuple[dict[str, np.ndarray], str | None]:
    """Simulate the time-domain ``model`` (with pose states added) driven by ``inputs``.

    Returns the channels and None, or -- if the integrator could not go on (the car spun, a
    wheel locked or lifted: states the DAE cannot be integrated through) -- the channels up to
    there and a note saying where and why it stopped.
    """
    sim = add_planar_pose(model)
    t = np.arange(0.0, duration + DT / 2, DT)
    drive = inputs.at(t)
    rates = {k: np.diff(v) / DT for k, v in drive.items()}
    u = np.zeros((len(sim.controls), len(t) - 1))
    for i, c in enumerate(sim.controls):
        base = c.name.removesuffix("_rate")
        if base in rates:
            u[i] = rates[base]
    state0 = dict(x0)
    state0.update({k: float(v[0]) for k, v in drive.items()})
    x = np.array([state0.get(v.name, 0.0) for v in sim.states])
    z0 = np.array([state0.get("v_x", 0.0) * state0.get("psi_dot", 0.0) if v.name == "a_y"
                   else 0.0 for v in sim.algebraics])
    try:
        return simulate(sim, x, z0, p, t, u, stop), None
    except SimulationError as exc:
        return exc.partial, f"stopped at t = {exc.t:.2f} s (IDAS: {exc.reason})"


@dataclass
class SimulationResult:
    """A simulated run: channels against time, lap times from the crossings of the timing line,
    what was simulated.  ``entry_time`` [s] is the time from the start to the first crossing
    when the run starts off the line (a replay from the event's start), else None; ``stopped``
    says where and why the integration ended early (None: it ran to the end)."""

    channels: dict[str, np.ndarray]
    lap_times: list[float]
    description: str
    entry_time: float | None = None
    stopped: str | None = None

    @property
    def max_lateral_accel_g(self) -> float:
        """Largest |a_y| [g] (the radial acceleration on a circle)."""
        return float(np.max(np.abs(self.channels["a_y"])) / G)


def line_start_state(event, sol, s_at: float) -> dict[str, float]:
    """States of an optimal solution at distance ``s_at`` (a mesh node) with the ground pose."""
    k = int(np.argmin(np.abs(sol.mesh - s_at)))
    state = {name: float(values[k]) for name, values in sol.nodes.items()}
    s = np.array([sol.mesh[k]])
    x, y = event.line.to_xy(s, np.array([state["n"]]))
    state.update(x_pos=float(x[0]), y_pos=float(y[0]),
                 psi=float(event.line.pose(s)[2][0] + state["xi"]))
    return state


class _Crossings:
    """Stop rule and record: upward crossings of x = 0 (the skid-pad timing line)."""

    def __init__(self, laps: int, t_min: float = 1.0):
        self.laps, self.t_min, self.prev, self.times = laps, t_min, None, []

    def __call__(self, t: float, x: dict) -> bool:
        if self.prev is not None and self.prev[1] < 0.0 <= x["x_pos"] and t > self.t_min:
            t0, x_prev = self.prev
            self.times.append(t0 + (t - t0) * (0.0 - x_prev) / (x["x_pos"] - x_prev))
            self.t_min = t + 1.0
        self.prev = (t, x["x_pos"])
        return len(self.times) >= self.laps


def skidpad_constant(model: Model, p: np.ndarray, event, sol) -> SimulationResult:
    """The thesis' simulation: from the start of the optimal timed right lap, steering wheel and
    throttle held at their mean over that lap, one lap integrated."""
    seg = event.timed[0]
    on_lap = (sol.s >= seg.s_start) & (sol.s <= seg.s_end)
    held = {k: float(np.mean(sol[k][on_lap])) for k in INPUTS}
    inputs = constant_inputs(held["delta_sw"], held["throttle"], held["f_brake_pedal"])
    stop = _Crossings(laps=1)
    ch, stopped = run_inputs(model, inputs, line_start_state(event, sol, seg.s_start), p, 15.0,
                             stop)
    laps = [stop.times[0]] if stop.times else []
    text = (f"constant inputs: delta_sw {np.degrees(held['delta_sw']):.1f} deg, throttle "
            f"{100 * held['throttle']:.1f} %, from the start of the timed right lap")
    return SimulationResult(ch, laps, text, stopped=stopped)


def both_cases(spec, event, inputs: DriverInputs | None, sol=None) -> dict:
    """Rigid and compliant simulations with the same inputs (constant: from the rigid optimum
    ``sol``; else replayed from the event's start)."""

    out = {}
    for case in ("rigid", "compliant"):
        model = build_vehicle(spec.with_values(compliance=(case == "compliant")))
        p = model.parameter_values()
        if inputs is None:
            out[case] = skidpad_constant(model, p, event, sol)
        else:
            x, y, psi = (float(v[0]) for v in event.line.pose(np.array([0.0])))
            out[case] = replay(model, p, inputs, {"x_pos": x, "y_pos": y, "psi": psi})
    return out


def replay(model: Model, p: np.ndarray, inputs: DriverInputs, x0: dict) -> SimulationResult:
    """Inputs from a file, from the state ``x0`` (the event's start, before the timing line),
    for the file's duration: the time to the first crossing of the timing line is the entry,
    the times between later crossings are the laps."""
    stop = _Crossings(laps=10**6, t_min=0.5)
    ch, stopped = run_inputs(model, inputs, x0, p, float(inputs.t[-1]), stop)
    entry = stop.times[0] if stop.times else None
    return SimulationResult(ch, list(np.diff(stop.times)), f"inputs replayed for "
                            f"{inputs.t[-1]:.2f} s", entry, stopped)


def replay_segment(model: Model, p: np.ndarray, event, sol, seg) -> SimulationResult:
    """Replay the optimal inputs of ``sol`` from the start of the timed segment ``seg`` until
    the car crosses the timing line again: the simulated lap time of that segment."""
    start = line_start_state(event, sol, seg.s_start)
    t0 = start["t"]
    keep = sol["t"] >= t0 - 0.1
    inputs = DriverInputs(sol["t"][keep] - t0, {k: sol[k][keep] for k in INPUTS})
    stop = _Crossings(laps=1)
    ch, stopped = run_inputs(model, inputs, start, p, 2.0 * sol.elapsed(seg.s_start, seg.s_end),
                             stop)
    return SimulationResult(ch, stop.times[:1], f"optimal inputs replayed over {seg.name}",
                            stopped=stopped)


LOG_FILES = ("rigid.csv", "compliant.csv")
# The first comment line of every log written from the model's own runs (here and by
# :mod:`mintime.fit.synth`): correlate and its outputs repeat it.
NOTE = ("SYNTHETIC LOG - generated by mintime's own vehicle model, not a measurement "
        "(mintime ships no measured logs)")
# Log channel <- model channel of the simulated run.
SOURCE = {"speed": "speed", "ax": "a_x", "ay": "a_y", "yaw_rate": "psi_dot",
          "steering_wheel_angle": "delta_sw", "throttle": "throttle",
          "brake_pedal_force": "f_brake_pedal",
          **{f"wheel_speed_{w}": f"omega_{w}" for w in ("fl", "fr", "rl", "rr")},
          "x": "x_pos", "y": "y_pos", "motor_torque": "t_motor"}


def write_logs(results: dict, out_dir) -> None:
    """Write each simulated run (``rigid``, ``compliant``) in the mintime log format, so that
    ``mintime correlate`` can read it back; the files say they are synthetic."""
    from pathlib import Path

    def fill(tmp: Path) -> dict:
        for case, res in results.items():
            ch = res.channels
            write_log(tmp / f"{case}.csv", ch["t"], {k: ch[v] for k, v in SOURCE.items()},
                      [NOTE, f"mintime simulate: {case} car, {res.description}"
                             + (f"; {res.stopped}" if res.stopped else "")])
        return {}
    write_atomically(Path(out_dir), fill, LOG_FILES)
