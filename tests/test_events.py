"""The default car on the two FS events: mesh convergence, agreement between transcriptions,
regression of the elapsed times, and the physics of the optimal runs.

Each solve takes a few seconds (the default meshes); they are shared through module fixtures.
"""

import numpy as np
import pytest

from mintime.events.run import DEFAULT_INTERVALS, run
from tracks.events import acceleration, skidpad
from vehicle.context import G
from vehicle.model import load

# Regression values of the default car (vehicle/data/default_car.toml, fs_10in.tir) at the
# default meshes, measured on 2026-12-13, collocated at degree 2 since 2026-12-17 (degree 3:
# skid-pad 4.71268 s, laps 4.71488 / 4.71048 s, acceleration 3.7841 s; the skid-pad's converged
# score, at 240 intervals, is 4.7082-4.7086 s).  Tolerance 5e-4 relative (~2 ms): IPOPT
# converges to 1e-8, so different BLAS/compilers move the result by < 1e-5; any change of the
# model or the transcription that matters to an engineer moves it by more.
SKIDPAD_S = 4.71067
SKIDPAD_LAPS_S = {"right lap": 4.71284, "left lap": 4.70850}
ACCELERATION_S = 3.7839         # default mesh 20 intervals since 2026-12-17 (30: 3.7834)
REGRESSION_RTOL = 5e-4


@pytest.fixture(scope="module")
def spec():
    return load()


@pytest.fixture(scope="module")
def skid(spec):
    return run(skidpad(), spec)


@pytest.fixture(scope="module")
def accel(spec):
    return run(acceleration(), spec)


def test_skidpad_regression(skid):
    """Mean of the timed laps and each lap against the stored values (see REGRESSION_RTOL)."""
    assert skid.elapsed_time == pytest.approx(SKIDPAD_S, rel=REGRESSION_RTOL)
    for name, value in SKIDPAD_LAPS_S.items():
        assert skid.lap_times[name] == pytest.approx(value, rel=REGRESSION_RTOL)


def test_acceleration_regression(accel):
    """Elapsed time over the 75 m against the stored value (see REGRESSION_RTOL)."""
    assert accel.elapsed_time == pytest.approx(ACCELERATION_S, rel=REGRESSION_RTOL)


def test_score_objective_trades_the_run_for_the_timed_laps(spec):
    """``untimed_weight`` w < 1 minimises timed + w untimed.  Optimality of both solves gives
    T(w) + w U(w) <= T(1) + w U(1) and T(1) + U(1) <= T(w) + U(w), hence U(w) >= U(1) and
    T(w) <= T(1): the timed laps get faster and the rest of the run slower.  Checked on the
    skid-pad at 30 intervals (w = 0.02): measured T 4.724 -> 4.647 s (-1.6 %, the wide, fast
    run-up lap), whole run 21.40 -> 21.83 s.  The margins (0.5 %, 0.5 %) are far above the
    solver tolerance, so a regression of the weighting (or a local optimum) is caught."""
    whole = run(skidpad(), spec, intervals=30)
    score = run(skidpad(), spec, intervals=30, untimed_weight=0.02)
    assert score.untimed_weight == 0.02
    assert score.elapsed_time < 0.995 * whole.elapsed_time
    assert score.solution.nodes["t"][-1] > 1.005 * whole.solution.nodes["t"][-1]


@pytest.mark.parametrize("event, result", [("skidpad", "skid"), ("acceleration", "accel")])
def test_mesh_convergence(event, result, spec, request):
    """Doubling the default number of intervals changes the elapsed time by less than 0.1 %
    (the issue's criterion); measured: skid-pad 0.067 % (60 -> 120), acceleration 0.015 %
    (20 -> 40)."""
    base = request.getfixturevalue(result)
    maker = skidpad if event == "skidpad" else acceleration
    fine = run(maker(), spec, intervals=2 * DEFAULT_INTERVALS[event])
    assert abs(fine.elapsed_time - base.elapsed_time) / fine.elapsed_time < 1e-3


def test_radau_and_legendre_agree(spec, accel, monkeypatch):
    """Two different collocation schemes (Radau IIA and Gauss-Legendre points) give the same
    acceleration time within 0.05 %: both converge to the same continuous optimum."""
    import mintime.events.run as runner
    original = runner.make_problem

    def legendre(*args, **kwargs):
        pb = original(*args, **kwargs)
        pb.scheme = "legendre"
        return pb
    monkeypatch.setattr(runner, "make_problem", legendre)
    other = runner.run(acceleration(), spec)
    assert other.elapsed_time == pytest.approx(accel.elapsed_time, rel=5e-4)


def test_skidpad_run_is_physical(skid, spec):
    """The optimal run respects what the model promises: the line stays inside the lane less
    half the car's width (bound, 1e-6 m), the two timed laps are close (mirror events, the car
    is almost symmetric: toe/camber/Ackermann are, the open differential too; 0.5 %), the wheel
    loads sum to weight plus downforce at every point (equilibrium, 1e-9 relative), and the
    steady lateral acceleration is within the tyre's reach (below the peak friction 1.7 g)."""
    sol = skid.solution
    half = skidpad().line.width_left(sol.s) - spec["width"] / 2
    assert np.all(np.abs(sol["n"]) <= half + 1e-6)
    laps = list(skid.lap_times.values())
    assert abs(laps[0] - laps[1]) / np.mean(laps) < 5e-3
    total = sum(sol[f"f_z_{w}"] for w in ("fl", "fr", "rl", "rr"))
    assert np.allclose(total, spec["mass"] * G + sol["f_down"], rtol=1e-9)
    assert 1.3 < np.max(np.abs(sol["a_y"])) / G < 1.7


def test_acceleration_run_is_physical(accel, spec):
    """Standing start (v = 0), the power never exceeds the 80 kW limit (smooth minimum: 0.5 %),
    nothing brakes, and once traction no longer limits (beyond 15 m) the throttle is fully open
    until the motor reaches its highest speed (5500 rpm: 111 km/h with the 3.636 gear), where
    the throttle holds that speed."""
    sol = accel.solution
    assert sol.node_value("v_x", 0.0) == 0.0
    assert np.max(sol["p_electric"]) <= spec["electric_power_limit"] * 1.005
    assert np.max(sol["f_brake_pedal"]) < 1.0
    free = (sol.s > 15.0) & (sol["omega_motor"] < 0.99 * spec["motor_speed_max"])
    assert free.sum() > 5 and np.all(sol["throttle"][free] > 0.95)
    assert np.max(sol["omega_motor"]) <= spec["motor_speed_max"] * (1 + 1e-6)


def test_parameters_change_without_rebuilding(spec, accel):
    """Every vehicle value is a CasADi parameter: re-solving the built problem with a heavier
    car (parameter override, no rebuild) gives the same time as building the problem for the
    heavier car (1e-5 relative: both converge to tol 1e-8), and the time grows with mass."""
    from mintime.events.run import make_problem
    from ocp.solve import Solver
    from ocp.transcription import Transcription
    from vehicle.model import build_spatial

    event = acceleration()
    solver = Solver(Transcription(make_problem(event, spec, build_spatial(spec),
                                               DEFAULT_INTERVALS["acceleration"])))
    heavy = solver.solve(parameters={"mass": 320.0}, warm=accel.solution.warm)
    assert heavy.stats["success"]
    rebuilt = run(event, spec.with_values(mass=320.0))
    seg = event.timed[0]
    assert heavy.elapsed(seg.s_start, seg.s_end) == pytest.approx(rebuilt.elapsed_time, rel=1e-5)
    assert rebuilt.elapsed_time > accel.elapsed_time


def test_torque_vectoring_is_not_slower_than_open(spec):
    """An ideal torque-vectoring differential can reproduce the open one (split = 0), so its
    optimal skid-pad time cannot be longer (inclusion of feasible sets; 1e-4 for the solver's
    tolerance); the locked differential solves too.  Coarse mesh (40) to keep the test short:
    the comparison is at equal mesh."""
    times = {kind: run(skidpad(), spec.with_values(differential=kind), intervals=40).elapsed_time
             for kind in ("open", "torque_vectoring", "locked")}
    assert times["torque_vectoring"] <= times["open"] * (1 + 1e-4)
    assert 4.0 < times["locked"] < 5.5


def test_closed_track_from_csv_is_a_periodic_lap(spec, tmp_path):
    """A closed track file (a 25 m circle, 4 m wide, as centreline CSV) is solved as a periodic
    flying lap: the optimum is steady cornering, so the speed is constant along the lap (0.5 %)
    and the lap time equals the driven path length over that speed (0.5 %, the path length from
    the lateral offset n along the lap)."""
    from tracks.events import get_event

    theta = np.linspace(0, 2 * np.pi, 241)[:-1]
    rows = ["x,y,w_left,w_right"] + [f"{25 * np.cos(t):.6f},{25 * np.sin(t):.6f},2.0,2.0"
                                     for t in theta]
    path = tmp_path / "circle.csv"
    path.write_text("\n".join(rows) + "\n")
    event = get_event(str(path))
    assert event.start == "periodic"
    result = run(event, spec, intervals=40)
    sol = result.solution
    v = sol["speed"]
    assert (v.max() - v.min()) / v.mean() < 5e-3
    # the driven length over the whole lap: the collocation points leave out [0, first point),
    # which periodicity closes with the last point one lap back
    ds = (1 - sol["n"] / 25.0) / np.cos(sol["xi"])                      # left turn
    s = np.concatenate([[sol.s[-1] - sol.mesh[-1]], sol.s])
    driven = np.trapezoid(np.concatenate([[ds[-1]], ds]), s)
    assert result.elapsed_time == pytest.approx(driven / v.mean(), rel=5e-3)
