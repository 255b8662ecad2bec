"""Steadier solves (issue 10): the FSG hairpin failure, mesh sweeps through tight hairpins, the
fallback strategy, the wall-clock guard and the reported build time.

A handful of meshes only (the CI budget); the full sweeps from 80 to 260 intervals are
``bench/bench_mesh.py FSG.yaml`` and ``bench/bench_mesh.py hairpin`` (figures in bench/README.md).
"""

import io
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

import mintime.events.run as runner
import ocp.solve
from mintime.cli import format_table, main
from ocp.errors import InputError, SolveError
from mintime.events import report
from mintime.events.run import run
from tracks.events import TRACK_MESH_GRADING, Event, TimedSegment, acceleration, get_event
from vehicle.model import load

sys.path.insert(0, str(Path(__file__).parent))
from hairpin import HAIRPIN_RADIUS, hairpin_event, hairpin_segments  # noqa: E402

FSG = Path("/work/shared/data/tracks/fssim/FSG.yaml")
# FSG lap of the default car at 260 intervals (bench/bench_mesh.py, degree 2, graded mesh,
# 2026-12-23: 80-308 intervals all within 0.022 % of it; solved here it would cost ~10 s of the
# CI budget).
FSG_FINE_S = 17.1976
# The hairpin track's lap at 220 and 260 intervals alike (bench/bench_mesh.py hairpin, degree 2,
# graded mesh, 2026-12-23; 80-260 intervals within 0.057 %).
HAIRPIN_FINE_S = 12.4982

# Mesh convergence: the time changes by < 0.1 % between meshes from 80 to 260 intervals (the
# criterion of issue 10; measured: FSG within 0.022 %, the hairpin track within 0.057 %).
MESH_RTOL = 1e-3


@pytest.fixture(scope="module")
def spec():
    return load()


@pytest.fixture(scope="module")
def fsg_103(spec):
    """The mesh that failed (Infeasible_Problem_Detected after 389-535 iterations)."""
    return run(get_event(str(FSG)), spec, 103, fallback=False)


def test_fsg_103_converges_without_fallback(fsg_103):
    """The root cause was the first guess (n and xi drifting over the lap, breaking
    periodicity): it converges at 103 intervals with the default strategy alone, to the time of
    the finest mesh of the sweep within MESH_RTOL."""
    assert fsg_103.solution.stats["success"] and "fallback" not in fsg_103.solution.stats
    assert fsg_103.elapsed_time == pytest.approx(FSG_FINE_S, rel=MESH_RTOL)


def test_closed_guess_is_periodic(spec):
    """The guess of a closed lap ends where it starts in the offset and heading (it drifted by
    0.55 m in n on FSG, violating the periodicity constraint), and its slope changed by no more
    than the drift over the lap (the kinematics the guess follows are kept)."""
    ev = get_event(str(FSG))
    guess = runner.initial_guess(ev, spec, runner.GUESS_MU)
    ends = guess(np.array([0.0, ev.line.length]))
    for name in ("n", "xi"):
        assert ends[name][0] == pytest.approx(ends[name][1], abs=1e-9), name   # round-off
    s = np.linspace(0.0, ev.line.length, 4001)
    raw = runner._periodic(s, np.linspace(0.0, 0.55, 4001))     # a pure drift is removed whole
    assert np.abs(raw).max() < 1e-12


def test_hairpin_track_geometry():
    """The test track closes (pose after one lap = start, +360 deg) and its tightest radius is
    the hairpin's: both from the segments, independent of the solver."""
    line = hairpin_event().line
    x, y, psi = line.pose(np.array([0.0, line.length - 1e-9]))
    assert abs(x[1] - x[0]) < 1e-6 and abs(y[1] - y[0]) < 1e-6      # m: closes to round-off
    assert psi[1] - psi[0] == pytest.approx(2 * np.pi, abs=1e-9)
    s = np.linspace(0, line.length, 5001)
    assert 1 / np.abs(line.curvature(s)).max() == pytest.approx(HAIRPIN_RADIUS)


# ------------------------------------------------------------------------ the graded mesh
def test_graded_mesh_equidistributes_the_density():
    """Within each piece between breakpoints every interval of a track's mesh holds the same
    share of ``mesh_density`` (integrated here afresh by the trapezoid rule on 200 points per
    interval: within 1 %, the trapezoid error on the density's kinks), and the breakpoints are
    nodes."""
    ev = hairpin_event()
    mesh = runner.make_mesh(ev, 93)
    assert set(ev.breakpoints) <= set(mesh.tolist())
    knots = [0.0, *ev.breakpoints, ev.line.length]
    for a, b in zip(knots[:-1], knots[1:]):
        nodes = mesh[(mesh >= a) & (mesh <= b)]
        shares = [np.trapezoid(runner.mesh_density(ev, x), x)
                  for x in (np.linspace(lo, hi, 200) for lo, hi in zip(nodes[:-1], nodes[1:]))]
        assert np.ptp(shares) <= 0.01 * np.mean(shares), (a, b)


def test_mesh_density_in_the_hairpin():
    """In the middle of the R 4.5 m hairpin (14 m of constant radius: the 1.5 m smoothing does
    not reach it) the nominal car corners at the friction limit, v = sqrt(mu g R) (course notes,
    steady cornering), so the density is (v_max / sqrt(mu g R))^q (1e-3: the speed profile's
    4001-point grid); and the interval there is shorter than the one where the density is
    lowest by the density ratio, to within the rounding of each piece's interval count to an
    integer (1 / (2 n) per piece of n intervals)."""
    ev = hairpin_event()
    pieces = np.cumsum([0.0, *(seg.length for seg in hairpin_segments())])
    apex = (pieces[3] + pieces[4]) / 2
    v = np.sqrt(runner.MESH_MU * 9.81 * HAIRPIN_RADIUS)
    expected = (runner.MESH_V_MAX / v) ** TRACK_MESH_GRADING
    assert runner.mesh_density(ev, np.array([apex]))[0] == pytest.approx(expected, rel=1e-3)
    mesh = runner.make_mesh(ev, 93)
    h, mid = np.diff(mesh), (mesh[1:] + mesh[:-1]) / 2
    dens = runner.mesh_density(ev, mid)
    i, j = int(np.argmin(abs(mid - apex))), int(np.argmin(dens))

    def count(k):                          # intervals of the piece holding interval k
        p = np.searchsorted(pieces, mid[k]) - 1
        return np.sum((mid > pieces[p]) & (mid < pieces[p + 1]))
    tol = 0.5 / count(i) + 0.5 / count(j)
    assert h[i] * dens[i] == pytest.approx(h[j] * dens[j], rel=tol)
    assert h[j] / h[i] > 1.5                   # the hairpin's nodes are much closer


def test_events_keep_an_even_mesh():
    """The skid-pad and the acceleration do not grade their meshes: even spacing within each
    piece (beyond the acceleration's graded first metres)."""
    for ev in (get_event("skidpad"), acceleration()):
        assert ev.mesh_grading == 0.0
        mesh = runner.make_mesh(ev, runner.default_intervals(ev))
        knots = [0.0, *ev.breakpoints, ev.line.length]
        for a, b in zip(knots[:-1], knots[1:]):
            h = np.diff(mesh[(mesh >= max(a, 10.0)) & (mesh <= b)])
            assert h.size == 0 or np.ptp(h) < 1e-9, (ev.name, a, b)


@pytest.mark.parametrize("q", [-0.1, 1.5])
def test_mesh_grading_out_of_range(q):
    line = hairpin_event().line
    with pytest.raises(InputError, match=r"mesh_grading .* must lie in \[0, 1\]"):
        Event("x", line, (TimedSegment("lap", 0.0, line.length),), "sum", "periodic", (), "x",
              mesh_grading=q)


def test_hairpin_default_mesh_is_converged(spec):
    """A R 4.5 m hairpin on a closed lap: the default mesh (2 m spacing, 93 intervals) converges
    without the fallback, to the time of the sweep's fine meshes within MESH_RTOL (the criterion
    the default spacing was chosen by); the hairpin is driven faster than walking pace (no
    spurious low-speed optimum: 5 m/s, against about 8 m/s for 1.4 g on a 4.5 m radius)."""
    ev = hairpin_event()
    n = runner.default_intervals(ev)
    assert 80 <= n <= 100                      # inside the 80-260 sweep, 2 m spacing
    a = run(ev, spec, fallback=False)
    assert a.elapsed_time == pytest.approx(HAIRPIN_FINE_S, rel=MESH_RTOL)
    assert min(a.solution["v_x"]) > 5.0


def test_fsg_coarse_meshes_are_converged(spec):
    """The coarsest mesh of the sweep and the one that was worst on even nodes (110 intervals,
    -0.109 % of the fine time, outside MESH_RTOL) converge without the fallback to the fine
    time within MESH_RTOL on the graded mesh."""
    for n in (80, 110):
        a = run(get_event(str(FSG)), spec, n, fallback=False)
        assert a.elapsed_time == pytest.approx(FSG_FINE_S, rel=MESH_RTOL), n


@pytest.mark.long
@pytest.mark.parametrize("track", ["fsg", "hairpin"])
def test_mesh_sweep_80_to_260_intervals(spec, track):
    """Issue 10's whole sweep (about a minute each on one core, so long, not in CI): every mesh
    from 80 to 260 intervals converges without the fallback, to the fine time within
    MESH_RTOL (measured: FSG within 0.022 %, the hairpin track within 0.057 %)."""
    ev, fine = (get_event(str(FSG)), FSG_FINE_S) if track == "fsg" else \
        (hairpin_event(), HAIRPIN_FINE_S)
    for n in range(80, 261, 20):
        a = run(ev, spec, n, fallback=False)
        assert a.elapsed_time == pytest.approx(fine, rel=MESH_RTOL), n


# ------------------------------------------------------------------------ the fallback
@pytest.fixture(scope="module")
def accel_reference(spec):
    return run(acceleration(), spec, 30)


def test_fallback_recovers_and_is_reported(monkeypatch, spec, accel_reference):
    """A first attempt that cannot converge (5 iterations) is solved again with the fallback
    strategy (here given room to converge), which reaches the same optimum as an ordinary solve
    (1e-6 relative: both converge to tol 1e-8); the progress stream, the table and summary.json
    say so."""
    monkeypatch.setattr(runner, "FALLBACK_IPOPT", {**runner.FALLBACK_IPOPT, "max_iter": 1000})
    monkeypatch.setitem(ocp.solve.DEFAULT_IPOPT, "max_iter", 5)
    stream = io.StringIO()
    result = run(acceleration(), spec, 30, progress=stream)
    assert "solving again with a smaller first barrier, mu_init 1e-3" in stream.getvalue()
    info = report.summary(result)
    assert "first attempt Maximum_Iterations_Exceeded" in format_table(result, Path("x"), info)
    fb = json.loads(json.dumps(info))["solver_fallback"]          # JSON-serialisable
    assert fb["first"]["status"] == "Maximum_Iterations_Exceeded" and fb["success"]
    assert fb["first"]["iterations"] == 5 and fb["options"]["mu_init"] == 1e-3
    assert result.elapsed_time == pytest.approx(accel_reference.elapsed_time, rel=1e-6)


def test_no_fallback_in_the_default_configuration(accel_reference):
    assert "fallback" not in accel_reference.solution.stats


def test_failure_after_fallback_hint(monkeypatch, spec):
    """When both strategies fail the message says the fallback was tried and does not send the
    user to more --intervals first."""
    monkeypatch.setitem(ocp.solve.DEFAULT_IPOPT, "max_iter", 2)
    with pytest.raises(SolveError, match=r"no strategy converged \(the fallback, a smaller "
                                         r"first barrier, mu_init 1e-3, was tried too\)") as err:
        run(acceleration(), spec, 10)
    assert not str(err.value).split("Hint: ")[1].startswith("try more")


@pytest.mark.parametrize("option, detail", [
    ({"no_such_option": 1}, "No such IPOPT option: no_such_option"),
    ({"tol": -1.0}, "Invalid options were detected by Ipopt"),
    ({"linear_solver": "ma27"}, "a linear solver it cannot load")])
def test_refused_ipopt_option_is_named(spec, option, detail):
    """An option IPOPT refuses (unknown, out of range, a solver library it cannot load) stops
    before any iteration with the option named; not a traceback, not a failed solve with an
    uninitialised iteration count and the fallback's hint."""
    with pytest.raises(InputError, match=rf"IPOPT refused its options \['{list(option)[0]}'\] "
                                         rf"\(.*{detail}"):
        run(acceleration(), spec, 10, ipopt=option)


# ------------------------------------------------------------------------ wall-clock guard
def test_max_time_stops_with_a_hint(spec):
    """A wall-clock limit far below the solve's time stops IPOPT (no retry: no time left)."""
    with pytest.raises(SolveError, match=r"Maximum_WallTime_Exceeded.*--max-time 0\.001 s"):
        run(acceleration(), spec, 10, max_time=1e-3)


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan")])
def test_max_time_must_be_positive(spec, value):
    with pytest.raises(InputError, match=r"--max-time .* must be a positive number of seconds"):
        run(acceleration(), spec, 10, max_time=value)


@pytest.mark.parametrize("value", ["0", "abc", "1e9"])
def test_max_time_option_exit_2(capsys, value):
    code = main(["solve", "acceleration", "--max-time", value])
    err = capsys.readouterr().err
    assert code == 2 and "--max-time" in err and "must be a number of seconds" in err


# ------------------------------------------------------------------------ timings, threads
def test_build_time_covers_everything_before_ipopt(accel_reference):
    """build_s (model, transcription, derivatives, nlpsol) and solve_s are disjoint parts of
    total_s, and build_s includes more than the nlpsol call alone (the model build)."""
    t = accel_reference.timings
    assert t["build_s"] + t["solve_s"] <= t["total_s"]
    assert t["build_s"] > 0 and t["total_s"] - t["build_s"] - t["solve_s"] < 0.5 * t["total_s"]


def test_thread_count_default_and_user_setting(monkeypatch):
    """1 thread unless set: MINTIME_THREADS, and a user's own OMP_NUM_THREADS wins."""
    for name in ocp.solve.THREADS_ENV + ("MINTIME_THREADS",):
        monkeypatch.delenv(name, raising=False)
    ocp.solve.limit_threads()
    assert all(os.environ[n] == "1" for n in ocp.solve.THREADS_ENV)
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")
    monkeypatch.setenv("MINTIME_THREADS", "3")
    ocp.solve.limit_threads()
    assert os.environ["OMP_NUM_THREADS"] == "2" and os.environ["OPENBLAS_NUM_THREADS"] == "3"
