"""Mirror symmetry (vehicle/symmetry.py): the model is left-right symmetric, the reflection of a
solution is a guess, and the skid-pad's lap-asymmetry check (mintime.events.run) does what it
says."""

import json
from pathlib import Path

import numpy as np
import pytest

import mintime.events.run as runner
from mintime.cli import format_table
from mintime.events import report
from mintime.events.guess import mirrored
from tracks.events import TimedSegment, skidpad
from vehicle.model import build_spatial, load
from vehicle.symmetry import mirror


def _reflect(model, kind: str, values: np.ndarray) -> np.ndarray:
    names = model.names(kind)
    out = np.empty_like(values)
    for i, name in enumerate(names):
        other, sign = mirror(name)
        out[i] = sign * values[names.index(other)]
    return out


@pytest.mark.parametrize("effects", [{}, {"compliance": True, "aligning_moment": True},
                                     {"kinematics": True}])
def test_model_is_mirror_symmetric(effects):
    """At a random point, the reflected state, controls and algebraics with the curvature's
    sign changed give the reflected state derivatives, f(Mx, Mu, Mz, -kappa) = M f(x, u, z,
    kappa), and the same residuals up to order and sign: the car is left-right symmetric and
    the reflection table covers every variable (1e-9 relative; any wrong sign or missing swap
    gives O(1))."""
    model = build_spatial(load().with_values(**effects))
    rng = np.random.default_rng(7)
    x = np.array([rng.uniform(0.5, 1.5) * v.scale for v in model.states])
    u = np.array([rng.uniform(-0.5, 0.5) * v.scale for v in model.controls])
    z = np.array([rng.uniform(-0.5, 0.5) * v.scale for v in model.algebraics])
    p = model.parameter_values()
    ik = model.index("parameters", "kappa")
    p[ik] = 1.0 / 9.125
    pm = p.copy()
    pm[ik] = -p[ik]
    xm, um, zm = (_reflect(model, k, v) for k, v in
                  (("states", x), ("controls", u), ("algebraics", z)))
    f, fm = (np.array(model.f(*a)).ravel() for a in ((x, u, z, p), (xm, um, zm, pm)))
    assert np.allclose(fm, _reflect(model, "states", f), rtol=1e-9, atol=1e-9 * np.abs(f).max())
    g, gm = (np.array(model.g(*a)).ravel() for a in ((x, u, z, p), (xm, um, zm, pm)))
    assert np.allclose(np.sort(np.abs(gm)), np.sort(np.abs(g)), rtol=1e-9,
                       atol=1e-9 * np.abs(g).max())


class _Sol:
    """The few attributes of ocp.solution.Solution that mirrored() reads."""

    def __init__(self, s, channels):
        self.s, self.channels = s, channels


def test_mirrored_guess():
    """Inside the target stretch [b0 - run-up, b1] the guess is the source stretch reflected
    (lateral offset negated, left and right wheels swapped), outside it the solution itself; the
    time stays continuous at both ends and runs inside as the source's.  Tolerances: 1e-12 for
    channels linear in s (interpolation is exact), 1e-4 for the sines (linear interpolation on
    the 0.1 m grid, error ~3e-5)."""
    s = np.linspace(0.0, 100.0, 1001)
    sol = _Sol(s, {"n": np.sin(s / 7), "omega_fl": 10 + s / 50, "omega_fr": 12 - s / 40,
                   "v_x": 10 + np.cos(s / 5), "t": s / 10 + 0.01 * np.sin(s / 3)})
    src, dst = TimedSegment("a", 20.0, 40.0), TimedSegment("b", 60.0, 80.0)
    guess = mirrored(sol, src, dst, 10.0, mirror)
    q = np.linspace(0.0, 100.0, 777)
    g = guess(q)
    inside = (q >= 50.0) & (q <= 80.0)
    assert np.allclose(g["n"][inside], -np.sin((q[inside] - 40.0) / 7), atol=1e-4)
    assert np.allclose(g["omega_fl"][inside], 12 - (q[inside] - 40.0) / 40, atol=1e-12)
    assert np.allclose(g["v_x"][~inside], 10 + np.cos(q[~inside] / 5), atol=1e-4)
    t = guess(np.array([50.0 - 1e-9, 50.0, 80.0, 80.0 + 1e-9, 65.0]))["t"]
    t_src = lambda a: np.interp(a, s, sol.channels["t"])          # noqa: E731
    assert t[0] == pytest.approx(t[1], abs=1e-9) and t[2] == pytest.approx(t[3], abs=1e-9)
    assert t[4] - t[1] == pytest.approx(t_src(25.0) - t_src(10.0), abs=1e-12)


def test_asymmetric_laps_are_solved_again_from_the_mirror(monkeypatch):
    """With the asymmetry tolerance forced to 0 the skid-pad is solved a second time from the
    faster lap's mirror image: the result is the better of the two optima (its objective is not
    above the first one's), still converged, and the bookkeeping says what was done."""
    monkeypatch.setattr(runner, "MIRROR_TOL", 0.0)
    first = runner.run(skidpad(), load(), intervals=30)
    info = first.solution.stats["mirror"]
    assert info["resolved"] and first.solution.stats["success"]
    assert first.solution.stats["iterations"] > info["iterations_first"]
    info_json = json.loads(json.dumps(report.summary(first)))      # serialisable, as written
    assert info_json["mirror_check"]["resolved"] is True
    table = format_table(first, Path("out"), report.summary(first))
    assert "solved again from the faster lap's mirror image" in table
    monkeypatch.setattr(runner, "MIRROR_TOL", 1.0)
    plain = runner.run(skidpad(), load(), intervals=30)
    assert not plain.solution.stats["mirror"]["resolved"]
    assert first.solution.stats["objective"] <= plain.solution.stats["objective"] + 1e-9
