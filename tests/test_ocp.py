"""The transcription against closed forms, with a point-mass model (no vehicle package)."""

import io
import math

import numpy as np
import pytest

from ocp.solve import solve
from ocp.transcription import Problem, Transcription
from tests.pointmass import G, point_mass


def _circle_problem(mu, radius, half_lane, intervals, scheme="radau"):
    model = point_mass(mu)
    length = 2 * math.pi * radius
    v0 = math.sqrt(mu * G * radius)
    return Problem(
        model=model, mesh=np.linspace(0.0, length, intervals + 1),
        stage={"kappa": lambda s: np.full_like(s, 1.0 / radius)},
        bounds={"n": (-half_lane, half_lane)},
        initial={"t": 0.0}, periodic=("v_x", "n", "xi"),
        guess=lambda s: {"v_x": v0, "t": s / v0, "a_y": mu * G * 0.99},
        scheme=scheme,
    )


@pytest.mark.parametrize("scheme", ["radau", "legendre"])
def test_circle_lap_time_is_the_friction_limit(scheme):
    """One skid-pad circle (R = 9.125 m, lane +-1.5 m): the optimal line is the inner limit,
    R = 7.625 m, at constant speed, so T = 2 pi sqrt(R / (mu g)).  Tolerance 0.1 % (the issue's):
    the collocation polynomial of degree 3 represents the circle's arc to ~1e-6 at 60 intervals."""
    mu, r_c, half = 1.5, 9.125, 1.5
    sol = solve(Transcription(_circle_problem(mu, r_c, half, 60, scheme)))
    assert sol.stats["success"], sol.stats["status"]
    expected = 2 * math.pi * math.sqrt((r_c - half) / (mu * G))
    assert sol.elapsed(sol.mesh[0], sol.mesh[-1]) == pytest.approx(expected, rel=1e-3)
    assert np.allclose(sol["n"], half, atol=1e-3)   # hugs the inner limit (left on a left circle)


def test_standing_start_constant_acceleration():
    """Standing start, acceleration capped at a_max = 5 m/s^2 below friction: t = sqrt(2 L / a).
    The speed ~ sqrt(s) is singular at s = 0; a graded mesh keeps the error small: 0.1 %."""
    length = 50.0
    sol = solve(Transcription(_straight_problem(length)))
    assert sol.stats["success"], sol.stats["status"]
    assert sol.elapsed(0.0, length) == pytest.approx(math.sqrt(2 * length / 5.0), rel=1e-3)


def _straight_problem(length: float, weight=None) -> Problem:
    model = point_mass(mu=1.5, a_max=5.0)
    mesh = np.concatenate([[0.0], np.geomspace(1e-3, length, 60)])
    return Problem(model=model, mesh=mesh, stage={"kappa": lambda s: 0 * s},
                   bounds={"n": (-1.0, 1.0)}, initial={"t": 0.0, "v_x": 0.0, "n": 0.0, "xi": 0.0},
                   guess=lambda s: {"v_x": np.sqrt(2 * 5.0 * s) + 0.1, "t": np.sqrt(2 * s / 5.0)},
                   objective_weight=weight)


def test_weighted_objective_straight_line():
    """Interval weights w_i on the elapsed time (``Problem.objective_weight``).  From a standing
    start, full acceleration reaches every point as early as possible, so it stays optimal for
    any positive weights: t(L) = sqrt(2 L / a) within 0.1 % (as unweighted), and the objective
    is sum w_i (t_(i+1) - t_i) from the solution's node times (1e-6 relative)."""
    length = 50.0
    weight = lambda s: np.where(s < 20.0, 1.0, 0.05)        # noqa: E731
    sol = solve(Transcription(_straight_problem(length, weight)))
    assert sol.stats["success"], sol.stats["status"]
    assert sol.elapsed(0.0, length) == pytest.approx(math.sqrt(2 * length / 5.0), rel=1e-3)
    w = weight(0.5 * (sol.mesh[:-1] + sol.mesh[1:]))
    assert sol.stats["objective"] == pytest.approx(np.dot(w, np.diff(sol.nodes["t"])), rel=1e-6)
    with pytest.raises(ValueError, match="one finite weight >= 0 per interval"):
        Transcription(_straight_problem(length, lambda s: -np.ones_like(s)))


def test_weighted_objective_buys_a_run_up_on_the_circle():
    """On the periodic circle with the time of the first third weighted 1 and the rest 0.05,
    the car uses the cheap part as a run-up (wide and fast, then spiralling in): the heavy
    third takes less than a third of the steady lap 2 pi sqrt(R / (mu g)), which the
    unweighted optimum drives (by more than 1 %, far above the 0.1 % discretisation error;
    measured 1.332 s against 1.508 s),
    and the whole lap is slower than steady."""
    mu, r_c, half = 1.5, 9.125, 1.5
    pb = _circle_problem(mu, r_c, half, 60)
    third = pb.mesh[-1] / 3
    pb.mesh = np.unique(np.concatenate([pb.mesh, [third]]))
    pb.objective_weight = lambda s: np.where(s < third, 1.0, 0.05)
    sol = solve(Transcription(pb))
    assert sol.stats["success"], sol.stats["status"]
    steady = 2 * math.pi * math.sqrt((r_c - half) / (mu * G))
    assert sol.elapsed(0.0, third) < 0.99 * steady / 3
    assert sol.elapsed(0.0, pb.mesh[-1]) > steady


@pytest.mark.parametrize("scheme, shared_end", [("radau", True), ("radau", False),
                                                ("legendre", False)])
def test_structured_derivatives_equal_automatic_ones(scheme, shared_end):
    """The per-interval Jacobian and Hessian blocks, scattered into the NLP matrices, equal
    CasADi's automatic differentiation of the whole NLP at a random point (to round-off, 1e-9
    relative): an independent check of the block layout, including the linear continuity and
    periodicity rows, and, with Radau's end state shared by two intervals, of the Hessian
    entries the two intervals sum.  The constraints evaluated with the compiled interval equal
    CasADi's virtual machine on the transcription's own expression (same code, so to
    round-off)."""
    import casadi as ca

    from ocp.derivatives import structured_derivatives

    pb = _circle_problem(1.5, 9.125, 1.5, 12, scheme)
    pb.regularisation = {"a_y": 0.3}       # a non-zero cost gradient and Hessian
    pb.objective_weight = lambda s: np.where(s < 20.0, 1.0, 0.3)    # weighted elapsed time
    tr = Transcription(pb, shared_end=shared_end)
    assert tr.shared_end == shared_end
    funs = structured_derivatives(tr, tr.interval)
    rng = np.random.default_rng(1)
    v = rng.uniform(0.5, 1.5, tr.V.numel())
    p = tr.problem.model.parameter_values()
    lam_f, lam_g = 0.7, rng.normal(size=tr.g.numel())
    jac_auto = ca.Function("j", [tr.V, tr.P], [ca.jacobian(tr.g, tr.V)])(v, p)
    lag = lam_f * tr.f + ca.dot(ca.DM(lam_g), tr.g)
    hess_auto = ca.Function("h", [tr.V, tr.P], [ca.triu(ca.hessian(lag, tr.V)[0])])(v, p)
    grad_auto = ca.Function("g", [tr.V, tr.P], [ca.gradient(tr.f, tr.V)])(v, p)
    g_vm = ca.Function("g", [tr.V, tr.P], [tr.g])(v, p)
    g, jac = funs["jac_g"](v, p)
    hess = funs["hess_lag"](v, p, lam_f, lam_g)
    grad = funs["grad_f"](v, p)[1]
    for mine, auto in ((jac, jac_auto), (hess, hess_auto), (grad, grad_auto),
                       (g, g_vm), (funs["g"](v, p), g_vm)):     # g: compiled interval
        mine, auto = np.array(ca.densify(mine)), np.array(ca.densify(auto))
        assert np.allclose(mine, auto, rtol=1e-9, atol=1e-9 * np.abs(auto).max())


def test_shared_end_state_is_the_same_nlp_with_fewer_variables():
    """Radau's last collocation point is the interval's end: sharing that state with the next
    node removes nx N variables and the nx N continuity rows, and changes nothing else.  Both
    layouts reach the same optimum (objective 1e-8 relative, states 1e-6: IPOPT's tol 1e-8 on
    scaled variables) and the same multipliers of the rows they share (2e-3 of the largest:
    measured 4e-4; the optimum is degenerate, the lane bound active at every point, so IPOPT's
    final barrier, not the NLP, fixes the last digits of the multipliers);
    the layout maps a full vector back unchanged (:meth:`join` of :meth:`split`)."""
    import casadi as ca

    pb = _circle_problem(1.5, 9.125, 1.5, 30)
    a, b = Transcription(pb, shared_end=True), Transcription(pb, shared_end=False)
    N, nx, d = 30, a.nx, 3
    assert b.V.numel() - a.V.numel() == nx * N and b.g.numel() - a.g.numel() == nx * N
    sa, sb = solve(a), solve(b)
    assert sa.stats["success"] and sb.stats["success"]
    assert sa.stats["objective"] == pytest.approx(sb.stats["objective"], rel=1e-8)
    for name in ("v_x", "n", "xi", "t"):
        np.testing.assert_allclose(sa[name], sb[name], atol=1e-6 * max(1, np.abs(sb[name]).max()))
    la, lb = sa.warm["lam_g"], np.delete(sb.warm["lam_g"], np.s_[nx * N * d:nx * N * (d + 1)])
    assert np.max(np.abs(la - lb)) < 2e-3 * np.max(np.abs(lb))
    v = np.random.default_rng(0).normal(size=a.V.numel())
    blocks = {k: np.array(x) for k, x in a.split(ca.DM(v)).items()}
    np.testing.assert_array_equal(a.join(blocks), v)
    with pytest.raises(ValueError, match="shared_end needs a scheme whose last collocation"):
        Transcription(_circle_problem(1.5, 9.125, 1.5, 30, "legendre"), shared_end=True)


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize("stream_type", [io.StringIO, _Terminal])
def test_progress_display(stream_type):
    """On a terminal one line is overwritten each iteration (carriage returns, one final
    newline); in a log (not a terminal) one newline-terminated line every 10 iterations and no
    carriage return, so CI logs stay readable.  Counted against IPOPT's own iteration count."""
    stream = stream_type()
    sol = solve(Transcription(_circle_problem(1.5, 9.125, 1.5, 20)), progress=stream)
    assert sol.stats["success"], sol.stats["status"]
    text, its = stream.getvalue(), sol.stats["iterations"]
    if stream_type is _Terminal:
        assert text.count("\r") == its + 1 and text.count("\n") == 1   # IPOPT calls at it 0 too
    else:
        assert "\r" not in text and text.count("\n") == (its + 1) // 10


def test_stage_values_equal_the_symbolic_stage_matrix():
    """``Transcription.stage_values(p)`` (numbers, used for the output channels) equals the
    symbolic stage matrix the NLP is built with, evaluated at the same ``p`` (to round-off), on
    a stage parameter that varies along the mesh."""
    import casadi as ca
    pb = _circle_problem(1.5, 9.125, 1.5, 12)
    pb.stage = {"kappa": lambda s: 0.1 + 0.01 * np.sin(s)}
    tr = Transcription(pb)
    p = np.linspace(1.0, 2.0, tr.P.numel())
    expected = np.array(ca.Function("w", [tr.P], [tr._stage_matrix()])(p))
    assert np.allclose(tr.stage_values(p), expected, rtol=0, atol=1e-14)
    assert np.ptp(tr.stage_values(p)[pb.model.index("parameters", "kappa")]) > 0.01


@pytest.mark.parametrize("gathers", [1, 4, 100])
def test_summation_of_repeated_triplets(monkeypatch, gathers):
    """``ocp.derivatives._assemble(add=True)`` sums entries that fall on one nonzero -- some
    here 30 times over, like a fit's global parameter over every interval -- by gathers or,
    beyond ``MAX_GATHERS`` terms, by a sparse 0/1 product: both equal numpy's unbuffered
    ``np.add.at`` into a dense matrix (to round-off, 1e-12), as DM and as MX."""
    import casadi as ca
    import ocp.derivatives as der
    monkeypatch.setattr(der, "MAX_GATHERS", gathers)
    rng = np.random.default_rng(7)
    parts = [(rng.integers(0, 6, 40), rng.integers(0, 5, 40)) for _ in range(3)]
    parts.append((np.zeros(30, int), np.zeros(30, int)))          # one nonzero 30 times
    values = rng.normal(size=sum(len(r) for r, _ in parts))
    dense = np.zeros((6, 5))
    np.add.at(dense, (np.concatenate([r for r, _ in parts]),
                      np.concatenate([c for _, c in parts])), values)
    sp, sums = der._assemble((6, 5), parts, add=True)
    assert sums.terms > 30
    assert np.allclose(np.array(ca.DM(sp, sums(ca.DM(values)))), dense, atol=1e-12)
    x = ca.MX.sym("x", len(values))
    f = ca.Function("f", [x], [ca.MX(sp, sums(x))])
    assert np.allclose(np.array(f(values)), dense, atol=1e-12)
    with pytest.raises(RuntimeError, match="overlapping derivative blocks"):
        der._assemble((6, 5), parts)
