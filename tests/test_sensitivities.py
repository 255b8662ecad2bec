"""Parametric sensitivities: ocp.sensitivity on NLPs with a closed-form optimum, the event's score
sensitivities against central finite differences of warm-started re-solves, physics signs, the
ranking, the command and its errors."""

from __future__ import annotations

import dataclasses
import json
import math

import casadi as ca
import numpy as np
import pytest

from mintime.cli import main
from ocp.errors import InputError, SolveError
from mintime.events import run as runner
from mintime.studies import sensitivities
from mintime.studies.sensitivities import STEPS, compute, realistic_change, row, transcription_of
from ocp.sensitivity import SINGULAR, KKTSensitivity, NLPPoint
from ocp.solve import Solver
from tracks.events import get_event
from vehicle import model as vehicle_model

QUIET = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes"}


def _solve(x, p, f, g, pv, lbx, ubx, lbg, ubg) -> NLPPoint:
    nlp = ca.nlpsol("tiny", "ipopt", {"x": x, "p": p, "f": f, "g": g}, QUIET)
    r = nlp(x0=0.1, p=pv, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    assert nlp.stats()["success"]
    return NLPPoint(*(np.array(r[k]).ravel() for k in ("x", "lam_x", "lam_g")),
                    np.asarray(pv, float), *(np.asarray(b, float) for b in (lbx, ubx, lbg, ubg)))


def _projection():
    """min |x12 - p12|^2 + (x3 - p1)^2 s.t. x1 + x2 <= p3, x3 <= 0; at p = (1, 2, 1.5) both
    constraints bind: x12 = p12 - (p1 + p2 - p3)/2 (1, 1), x3 = 0 (closed form)."""
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 3)
    f = (x[0] - p[0]) ** 2 + (x[1] - p[1]) ** 2 + (x[2] - p[0]) ** 2
    g = ca.vertcat(x[0] + x[1] - p[2], ca.sumsqr(x))          # the second row never binds
    pt = _solve(x, p, f, g, [1.0, 2.0, 1.5], [-10] * 3, [10, 10, 0], [-np.inf] * 2, [0, 100])
    return x, p, f, g, pt


def test_tiny_nlp_primal_and_adjoint_match_the_closed_form():
    x, p, f, g, pt = _projection()
    kkt = KKTSensitivity(x, p, f, g, pt)
    exact = np.array([[0.5, -0.5, 0.5], [-0.5, 0.5, 0.5], [0.0, 0.0, 0.0]])
    # IPOPT stops at barrier parameter ~1e-9: the barrier KKT system differs from the
    # active-set one by O(mu / lam^2), lam = 1.5 here
    np.testing.assert_allclose(kkt.primal(), exact, atol=1e-6)
    # phi = x1 p2: d phi/dp = p2 dx1/dp + (0, x1, 0), x1 = 0.25
    phi = ca.Function("phi", [x, p], [x[0] * p[1]])
    np.testing.assert_allclose(kkt.gradient(phi), [1.0, -0.75, 1.0], atol=1e-6)
    assert kkt.counts["active_bounds"] == 1 and kkt.counts["active_rows"] == 1
    # bounds: x1 + x2 - p3 <= c is p3 moved by c, so d phi/d ubg_1 = d phi/d p3; x3 sits on
    # its bound u = 0, so d x3/d ubx_3 = 1; inactive sides and the free row give 0
    both = ca.Function("both", [x, p], [ca.vertcat(x[0] * p[1], x[2])])
    grads = kkt.gradients(both)
    np.testing.assert_allclose(grads.ubg, [[1.0, 0.0], [0.0, 0.0]], atol=1e-6)
    np.testing.assert_allclose(grads.ubx, [[0, 0, 0], [0, 0, 1]], atol=1e-6)
    np.testing.assert_allclose(grads.lbx, 0.0, atol=1e-6)


def test_tiny_nlp_fixed_variable_bound():
    """min (y2 - q)^2 + (y2 - 2 y1)^2 with y1 fixed at b = 0.5: y2 = (q + 2 b) / 2, so
    d y2/d b = 1 (for both bounds, moved together) and d y2/d q = 1/2."""
    y, q = ca.SX.sym("y", 2), ca.SX.sym("q")
    f, g = (y[1] - q) ** 2 + (y[1] - 2 * y[0]) ** 2, y[0] + y[1]
    pt = _solve(y, q, f, g, [1.0], [0.5, -10], [0.5, 10], [-np.inf], [np.inf])
    grads = KKTSensitivity(y, q, f, g, pt).gradients(ca.Function("phi", [y, q], [y[1]]))
    np.testing.assert_allclose(grads.p, [[0.5]], rtol=1e-7)
    np.testing.assert_allclose([grads.lbx[0, 0], grads.ubx[0, 0]], [1.0, 1.0], rtol=1e-7)


def test_tiny_nlp_nonlinear_equality_needs_the_lagrangian_hessian():
    """min -x1 - x2 s.t. x1^2 + x2^2 = p^2: x = p (1, 1)/sqrt 2; the KKT matrix holds the
    constraint's curvature through lam, and phi = x1 x2 = p^2 / 2 has d phi/dp = p."""
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p")
    f, g = -x[0] - x[1], ca.sumsqr(x) - p ** 2
    pt = _solve(x, p, f, g, [2.0], [-10, -10], [10, 10], [0.0], [0.0])
    kkt = KKTSensitivity(x, p, f, g, pt)
    # equality only: exact up to IPOPT's tol 1e-8
    np.testing.assert_allclose(kkt.primal().ravel(), [1 / math.sqrt(2)] * 2, rtol=1e-7)
    phi = ca.Function("phi", [x, p], [ca.vertcat(x[0] * x[1], x[0])])
    np.testing.assert_allclose(kkt.gradient(phi).ravel(), [2.0, 1 / math.sqrt(2)], rtol=1e-7)


def test_tiny_nlp_errors():
    x, p, f, g, pt = _projection()
    with pytest.raises(ValueError, match=r"NLPPoint.lam_g has 1 values; the NLP has 2"):
        KKTSensitivity(x, p, f, g, dataclasses.replace(pt, lam_g=pt.lam_g[:1]))
    kkt = KKTSensitivity(x, p, f, g, pt)
    with pytest.raises(ValueError, match=r"phi must be a Function of \(x, p\) with 3 and 3"):
        kkt.gradient(ca.Function("bad", [x], [x[0]]))
    lf, lg = ca.SX.sym("lf"), ca.SX.sym("lg", 2)
    skew = ca.Function("skew", [x, p, lf, lg], [ca.DM([[2, 1, 0], [0, 2, 0], [1, 0, 2]])])
    with pytest.raises(ValueError, match="neither one triangle nor a symmetric matrix"):
        KKTSensitivity(x, p, f, g, pt, hess_lag=skew)
    # the same equality twice: its multiplier is not unique, the KKT matrix singular
    y, q = ca.SX.sym("y", 2), ca.SX.sym("q")
    g2 = ca.vertcat(y[0] - q, y[0] - q)
    pt2 = NLPPoint(np.array([1.0, 0.0]), np.zeros(2), np.zeros(2), np.array([1.0]),
                   np.full(2, -10.0), np.full(2, 10.0), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="KKT matrix at the optimum is singular"):
        KKTSensitivity(y, q, ca.sumsqr(y), g2, pt2)


# ------------------------------------------------------------------ the event's score
# Warm starts for the re-solves: from the optimum's primal and dual values, a tiny barrier.
HOT = {"warm_start_init_point": "yes", "mu_init": 1e-7, "warm_start_bound_push": 1e-9,
       "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9}
CHECKED = ("mass", "cla", "cda", "lambda_mu_y", "arb_front", "brake_balance_front")


@pytest.fixture(scope="module")
def skidpad():
    """The default car on the skid-pad at a coarse mesh (30 intervals), its sensitivities and
    a solver for warm-started re-solves on the same transcription."""
    event = get_event("skidpad")
    result = runner.run(event, vehicle_model.load(None), 30)
    # values that are no parameter: three of the kinds (bounds, plain number, unused)
    sens = compute(result, indirect=("width", "steering_rate_max", "relaxation_length_lateral"))
    solver = Solver(transcription_of(result), HOT)
    return event, result, sens, solver


def _central(event, result, solver, name: str, rel: float) -> float:
    v = result.solution.parameters[name]
    h = rel * abs(v)
    times = []
    for sign in (1.0, -1.0):
        sol = solver.solve({name: v + sign * h}, warm=result.solution.warm)
        assert sol.stats["success"], sol.stats["status"]
        times.append(runner.score(event, runner.lap_times(event, sol)))
    return (times[0] - times[1]) / (2 * h)


@pytest.mark.slow
@pytest.mark.parametrize("name", CHECKED)
def test_score_sensitivity_equals_central_difference(skidpad, name):
    event, result, sens, solver = skidpad
    # step 1e-4 of the value: the active set changes within 0.1 % of lambda_mu_y (one-sided
    # differences at 1e-3 differ by 5 %, at 1e-4 by 0.2 %); the re-solves' own error (tol 1e-8
    # on a score change of ~1e-4 s) stays below 1e-4 relative
    fd = _central(event, result, solver, name, 1e-4)
    kkt = sens.gradient[name]
    scale = 0.01 * abs(result.solution.parameters[name])      # dT of +1 % [s]
    if max(abs(fd), abs(kkt)) * scale < 1e-7:                 # both near zero: < 0.1 us per 1 %
        return
    assert kkt == pytest.approx(fd, rel=0.02)                 # the brief's 2 %


@pytest.mark.slow
def test_bound_sensitivity_equals_central_difference(skidpad):
    """The car's width is no parameter: it sets the bounds of the lateral offset n.  Its
    sensitivity (through the bounds) against re-solves on transcriptions built for width +- h
    (same equations, other bounds; the solver takes the bounds of ``solver.tr`` per call)."""
    event, result, sens, solver = skidpad
    assert sens.through["width"] == "bounds"
    spec, w = result.spec, result.spec["width"]
    h, times = 1e-4 * w, []
    base_tr = solver.tr
    try:
        for sign in (1.0, -1.0):
            other = dataclasses.replace(result, spec=spec.with_values(width=w + sign * h))
            solver.tr = transcription_of(other)
            sol = solver.solve(warm=result.solution.warm)
            assert sol.stats["success"], sol.stats["status"]
            times.append(runner.score(event, runner.lap_times(event, sol)))
    finally:
        solver.tr = base_tr
    fd = (times[0] - times[1]) / (2 * h)
    assert fd > 0                                   # a wider car has less track: slower
    assert sens.gradient["width"] == pytest.approx(fd, rel=0.02)


@pytest.mark.slow
def test_score_sensitivity_signs_and_ranking(skidpad):
    _, result, sens, _ = skidpad
    g = sens.gradient
    assert g["mass"] > 0                          # more mass, slower
    assert g["lambda_mu_y"] < 0 and g["cla"] < 0  # more grip, more downforce: faster
    assert g["cda"] > 0                           # more drag: slower
    ranked = sens.ranked()
    effects = [abs(r["dT_s"]) for r in ranked if r["dT_s"] is not None]
    assert effects == sorted(effects, reverse=True)
    # the score is the mean of the two timed laps: its gradient the mean of theirs
    laps = list(sens.lap_gradients.values())
    assert len(laps) == 2
    assert g["mass"] == pytest.approx(0.5 * (laps[0]["mass"] + laps[1]["mass"]), rel=1e-9)
    keys = {n["key"] for n in sens.not_covered}
    assert "chassis.width" not in keys                 # covered through the bounds of n
    reasons = {n["key"]: n["reason"] for n in sens.not_covered}
    assert "plain number" in reasons["driver.steering_rate_max"]   # scales the control
    assert "not used" in reasons["tyres.relaxation_length_lateral"]  # tyre_relaxation off
    assert "compliance effect is switched off" in reasons["compliance.link_compliance_scale"]
    # ic_angle_rear_drive is not in the file: derived from ic_angle_rear, whose total
    # sensitivity then holds both (a +-h change of the file value moves both parameters)
    assert "ic_angle_rear_drive" in sens.derived
    assert sens.through["ic_angle_rear"] == "parameter and derived parameters"
    assert any(k.startswith("tyre file") for k in keys)
    assert "tyres.rolling_resistance_coefficient" in keys   # candidate at its null value


def test_realistic_change_per_unit():
    # +1 % of a value; angles and zero values one step of their unit (STEPS)
    step, label = realistic_change(280.0, "kg")
    assert step == pytest.approx(2.8, rel=1e-12) and label == "+1 %"
    assert realistic_change(-0.02, "rad") == STEPS["rad"]
    assert STEPS["rad"][0] == pytest.approx(math.pi / 1800)
    assert realistic_change(0.0, "-") == (0.01, "+0.01")
    assert realistic_change(0.0, "furlong") is None
    r = row("mass", 280.0, "kg", 2e-3)
    assert r["dT_s"] == pytest.approx(5.6e-3) and r["dT_dp_unit"] == "s/kg"
    assert row("arb_front", 1.2e4, "N/m", 1e-6)["dT_dp_unit"] == "s/(N/m)"


@pytest.mark.slow
def test_compute_errors(skidpad, monkeypatch):
    result = skidpad[1]
    bare = dataclasses.replace(result, solution=dataclasses.replace(result.solution, warm={}))
    with pytest.raises(InputError, match="holds no primal and dual values"):
        compute(bare)

    def singular(*args, **kwargs):
        raise ValueError(SINGULAR)
    monkeypatch.setattr(sensitivities, "KKTSensitivity", singular)
    with pytest.raises(SolveError, match="no sensitivities of 'skidpad': the KKT matrix"):
        compute(result, indirect=False)


# --------------------------------------------------------------------------- the command
def test_command_writes_ranked_json_and_chart(tmp_path, capsys):
    out = tmp_path / "sens"
    code = main(["sensitivities", "acceleration", "--intervals", "10", "--out", str(out),
                 "--quiet", "--top", "5", "--no-indirect"])   # indirect: see the skid-pad tests
    assert code == 0
    text = capsys.readouterr().out
    assert "lambda_mu_x" in text and "not covered" in text
    info = json.loads((out / "sensitivities.json").read_text())
    assert (out / "sensitivities.png").stat().st_size > 0
    rows = info["parameters"]
    assert rows[0]["name"] in ("lambda_mu_x", "wheelbase", "cg_to_front_axle")
    by = {r["name"]: r for r in rows}
    assert by["lambda_mu_x"]["dT_s"] < 0 < by["mass"]["dT_s"]   # grip faster, mass slower
    assert "synthetic" in info["note"]
    assert "chassis.width" in {n["key"] for n in info["not_covered"]}   # --no-indirect


def test_command_errors(tmp_path, capsys):
    assert main(["sensitivities", "acceleration", "--top", "0", "--out",
                 str(tmp_path / "o")]) == 2
    assert "argument --top: must be an integer of at least 1 (rows to print), got '0'" in \
        capsys.readouterr().err
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    assert main(["sensitivities", "acceleration", "--out", str(foreign)]) == 2
    assert "holds files mintime did not write" in capsys.readouterr().err
    assert (foreign / "notes.txt").read_text() == "mine"
    assert main(["sensitivities", "skidpad", "--untimed-weight", "2"]) == 2   # as solve's
    assert "must be a number in (0, 1]" in capsys.readouterr().err
