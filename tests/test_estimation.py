"""The time-domain least-squares transcription (``ocp.estimation``) on a first-order system with
a closed-form solution (no vehicle package): exact recovery without noise, unbiased estimates
and a covariance that matches the scatter of repeated noisy fits, derivatives equal to CasADi's
automatic differentiation, shared and per-segment parameters."""

import casadi as ca
import numpy as np
import pytest

from ocp.estimation import EstimationSolver, fit
from ocp.estimation_derivatives import estimation_derivatives
from ocp.estimation_functions import end_derivative_weights
from ocp.estimation_problem import FitProblem, Segment
from ocp.estimation_transcription import EstimationTranscription
from ocp.model import ModelBuilder

K_TRUE, OMEGA = 2.0, 2.0
SIGMA = {"y_x": 0.02, "s": 0.05}


def _model():
    """x' = -k x + s, s' = u (an input held as a state, its rate the control, as the car's
    driver inputs); measured: y_x = x + c (c a sensor offset) and s."""
    b = ModelBuilder("decay")
    x = b.state("x", "-", 1.0)
    s = b.state("s", "-", 1.0, -5.0, 5.0)
    u = b.control("u", "1/s", 2.0, -50.0, 50.0)
    k = b.parameter("k", "1/s", 1.0)
    c = b.parameter("c", "-", 0.0)
    b.set_der(x, -k * x + s)
    b.set_der(s, u)
    b.output("y_x", x + c, "-")
    return b.build()


def _truth(t, x0=0.3, k=K_TRUE):
    """Closed form of x' = -k x + s for s(t) linear between the nodes ``t`` through
    sin(w t_i) (the input the model can represent: its rate is constant per interval):
    on each interval, with s = a + b tau, x = (a + b tau)/k - b/k^2 + (x_i - a/k + b/k^2) e^(-k tau)."""
    s = np.sin(OMEGA * t)
    x = np.empty_like(t)
    x[0] = x0
    for i, h in enumerate(np.diff(t)):
        a, b = s[i], (s[i + 1] - s[i]) / h
        x[i + 1] = (a + b * h) / k - b / k**2 + (x[i] - a / k + b / k**2) * np.exp(-k * h)
    return x, s


def _segment(name, t, offset=0.0, rng=None, x0=0.3):
    x, s = _truth(t, x0)
    data = {"y_x": x[1:] + offset, "s": s[1:]}
    if rng is not None:
        data = {k: v + rng.normal(0.0, SIGMA[k], v.shape) for k, v in data.items()}
    return Segment(name, t, data, dict(SIGMA),
                   guess=lambda tt: {"x": np.interp(tt, t, _truth(t, x0)[0]) * 0.8,
                                     "s": np.interp(tt, t, _truth(t, x0)[1]) * 0.8})


def _problem(segments, local=True, hessian="exact"):
    return FitProblem(_model(), segments, ("y_x", "s"), free={"k": (0.1, 10.0)},
                      local={"c": (-1.0, 1.0)} if local else {},
                      regularisation={"u": 1e-8}, hessian=hessian)


def test_noise_free_data_give_the_true_parameter():
    """Data from the closed form, no noise: k and the offset come back to the collocation's
    discretisation error (degree-3 Radau at h = 0.05 s, order 5 at the nodes: ~1e-9 on x;
    tolerance 1e-6)."""
    t = np.linspace(0.0, 4.0, 81)
    res = fit(_problem([_segment("a", t, offset=0.1)]))
    assert res.stats["success"], res.stats["status"]
    assert res.estimates["k"] == pytest.approx(K_TRUE, abs=1e-6)
    assert res.estimates["a:c"] == pytest.approx(0.1, abs=1e-6)
    assert res.chi2 < 1e-6


def test_covariance_matches_the_scatter_of_repeated_fits():
    """40 noisy data sets: the estimates scatter about the truth (mean within 3 standard errors of
    the mean) with the standard deviation the Gauss-Newton covariance predicts (within 35 %:
    the sample standard deviation of 40 draws is uncertain by ~11 %, so this is a 3-sigma
    band), and chi^2 per degree of freedom averages 1 (within 5 %: 40 x ~150 residuals)."""
    t = np.linspace(0.0, 4.0, 81)
    rng = np.random.default_rng(1)
    tr = EstimationTranscription(_problem([_segment("a", t, 0.1, rng)]))
    est, se, chi = [], [], []
    for _ in range(40):
        seg = _segment("a", t, 0.1, rng)
        tr.problem.segments[0] = seg
        tr2 = EstimationTranscription(tr.problem)
        res = EstimationSolver(tr2).solve()
        assert res.stats["success"]
        est.append([res.estimates["k"], res.estimates["a:c"]])
        se.append([res.stderr("k"), res.stderr("a:c")])
        chi.append(res.chi2_per_dof)
    est, se = np.array(est), np.array(se)
    assert abs(est[:, 0].mean() - K_TRUE) < 3 * est[:, 0].std() / np.sqrt(40)
    assert abs(est[:, 1].mean() - 0.1) < 3 * est[:, 1].std() / np.sqrt(40)
    np.testing.assert_allclose(est.std(axis=0), se.mean(axis=0), rtol=0.35)
    assert np.mean(chi) == pytest.approx(1.0, rel=0.05)


def test_shared_and_local_parameters_over_two_segments():
    """Two segments with different offsets and initial states share k: both offsets and k come
    back (noise-free, 1e-4), and each run follows its own data from its first measurement on
    (the state at the first node, which carries no measurement, is not identifiable: the first
    interval's input and initial state trade off)."""
    t1, t2 = np.linspace(0.0, 3.0, 61), np.linspace(10.0, 12.0, 41)
    segs = [_segment("a", t1, 0.2, x0=0.3), _segment("b", t2, -0.1, x0=-0.2)]
    res = fit(_problem(segs))
    assert res.stats["success"]
    assert res.estimates["k"] == pytest.approx(K_TRUE, abs=1e-4)
    assert res.estimates["a:c"] == pytest.approx(0.2, abs=1e-4)
    assert res.estimates["b:c"] == pytest.approx(-0.1, abs=1e-4)
    assert res.segments[1].channels["x"][0] == pytest.approx(_truth(t2, -0.2)[0][1], abs=1e-6)
    assert res.names == ["k", "a:c", "b:c"]


@pytest.mark.parametrize("hessian", ["exact", "gauss-newton"])
def test_structured_derivatives_equal_automatic_differentiation(hessian):
    """grad_f, jac_g and (exact) hess_lag assembled from the per-interval blocks, with the
    parameter blocks summed over intervals and segments, equal CasADi's AD of the whole NLP at
    a random point (1e-9 relative: the same arithmetic in another order).  The Gauss-Newton
    Hessian equals J_r^T J_r of the residual vector (plus the regularisation).  The objective
    and constraints of the compiled interval equal the interpreted ones (same code)."""
    segs = [_segment("a", np.linspace(0, 1, 11), 0.1), _segment("b", np.linspace(0, 1, 8), 0.0)]
    tr = EstimationTranscription(_problem(segs, hessian=hessian))
    der = estimation_derivatives(tr)
    rng = np.random.default_rng(0)
    v, lam = rng.normal(size=tr.n_var), rng.normal(size=tr.n_con)
    e = ca.DM()
    grad = ca.Function("g", [tr.V], [ca.gradient(tr.f, tr.V)])(v)
    assert np.allclose(np.array(der["grad_f"](v, e)[1]), np.array(grad), rtol=1e-9, atol=1e-12)
    jac = ca.Function("j", [tr.V], [ca.jacobian(tr.g, tr.V)])(v)
    assert np.allclose(np.array(ca.densify(der["jac_g"](v, e)[1])), np.array(ca.densify(jac)),
                       rtol=1e-9, atol=1e-12)
    lg = ca.MX.sym("l", tr.n_con)
    if hessian == "exact":
        ref = ca.Function("h", [tr.V, lg], [ca.triu(ca.hessian(0.7 * tr.f + ca.dot(lg, tr.g),
                                                               tr.V)[0])])(v, lam)
    else:
        r = ca.vertcat(*[ca.vec(x) for x in tr.residual_exprs])
        J = ca.jacobian(r, tr.V)
        reg = tr.f - 0.5 * ca.sumsqr(r)
        ref = ca.Function("h", [tr.V], [ca.triu(0.7 * (ca.mtimes(J.T, J) +
                                                       ca.hessian(reg, tr.V)[0]))])(v)
    got = der["hess_lag"](v, e, 0.7, lam)
    assert np.allclose(np.array(ca.densify(got)), np.array(ca.densify(ref)), rtol=1e-9,
                       atol=1e-12)
    # f and g evaluated with the compiled interval (the NLP's own) equal the interpreted ones
    f_vm, g_vm = (ca.Function("v", [tr.V], [x])(v) for x in (tr.f, tr.g))
    for mine, ref in ((der["_f"](v, e), f_vm), (der["_g"](v, e), g_vm),
                      (der["grad_f"](v, e)[0], f_vm), (der["jac_g"](v, e)[0], g_vm)):
        assert np.allclose(np.array(mine), np.array(ref), rtol=1e-12, atol=1e-12)


def test_gauss_newton_and_exact_hessians_find_the_same_fit():
    """The Hessian is only the method: both reach the same optimum (1e-6 on k)."""
    t = np.linspace(0.0, 4.0, 81)
    seg = _segment("a", t, 0.1, np.random.default_rng(3))
    a, b = fit(_problem([seg])), fit(_problem([seg], hessian="gauss-newton"))
    assert a.stats["success"] and b.stats["success"]
    assert a.estimates["k"] == pytest.approx(b.estimates["k"], abs=1e-6)


def test_missing_measurements_are_not_fitted():
    """NaN data carry no residual: with every other y_x missing the residual count is 40 + 80
    and k still comes back (noise-free, 1e-4); a quantity a segment lacks is not fitted there."""
    t = np.linspace(0.0, 4.0, 81)
    seg = _segment("a", t)
    seg.data["y_x"] = np.where(np.arange(80) % 2 == 0, seg.data["y_x"], np.nan)
    res = fit(_problem([seg], local=False))
    assert res.stats["success"]
    assert res.n_residuals == 120
    assert np.isnan(res.segments[0].residual["y_x"][1])
    assert res.estimates["k"] == pytest.approx(K_TRUE, abs=1e-4)
    only_s = _segment("b", t)
    del only_s.data["y_x"]
    res = fit(FitProblem(_model(), [only_s], ("y_x", "s"), regularisation={"u": 1e-8}))
    assert res.n_residuals == 80 and "y_x" not in res.segments[0].residual


def test_score_test_predicts_the_drop_of_chi2_from_freeing_a_parameter():
    """k held at a wrong value (1.7 instead of 2.0): the score statistic score^2 / S equals the
    drop of chi^2 that refitting with k free gives, and the one-step estimate lands near the
    refitted k (one Newton step on a problem mildly nonlinear in k: 5 % on the drop, 10 % of
    the change on k); its stderr is that of the free fit to 15 % (it is the curvature at the held
    value, 1.7, not at the refitted 2.05: the model's sensitivity to k changes between them).  Held at the true value with no
    noise, the score is ~0."""
    t = np.linspace(0.0, 4.0, 81)
    seg = _segment("a", t, 0.1, np.random.default_rng(11))
    held = FitProblem(_model(), [seg], ("y_x", "s"), free={"k": (1.7, 1.7)},
                      local={"c": (-1.0, 1.0)}, regularisation={"u": 1e-8})
    solver = EstimationSolver(EstimationTranscription(held))
    base = solver.solve()
    st = solver.score_test(base, ["k"])["k"]
    free = fit(_problem([seg]))
    drop = base.chi2 - free.chi2
    assert drop > 100
    assert st["statistic"] == pytest.approx(drop, rel=0.05)
    assert 1.7 + st["step"] == pytest.approx(free.estimates["k"], abs=0.1 * abs(
        free.estimates["k"] - 1.7))
    assert st["stderr"] == pytest.approx(free.stderr("k"), rel=0.15)
    exact = FitProblem(_model(), [_segment("b", t, 0.1)], ("y_x", "s"),
                       free={"k": (K_TRUE, K_TRUE)}, local={"c": (-1.0, 1.0)},
                       regularisation={"u": 1e-8})
    s2 = EstimationSolver(EstimationTranscription(exact))
    assert s2.score_test(s2.solve(), ["k"])["k"]["statistic"] < 1e-6


def test_independent_segments_solved_apart_equal_the_joint_fit():
    """With k held, two segments share nothing free: solving them one at a time
    (``solve_segments``) gives the joint fit's chi^2, offsets and standard errors (1e-6
    relative: the same optimum), and the merged score test equals the joint one."""
    from ocp.estimation_parts import merged_score_test, solve_segments
    rng = np.random.default_rng(21)
    segs = [_segment("a", np.linspace(0, 3, 61), 0.2, rng),
            _segment("b", np.linspace(5, 8, 61), -0.1, rng, x0=-0.2)]
    pb = FitProblem(_model(), segs, ("y_x", "s"), free={"k": (1.8, 1.8)},
                    local={"c": (-1.0, 1.0)}, regularisation={"u": 1e-8})
    solver = EstimationSolver(EstimationTranscription(pb))
    joint = solver.solve()
    merged, parts = solve_segments(pb)
    assert merged.chi2 == pytest.approx(joint.chi2, rel=1e-6)
    assert merged.n_residuals == joint.n_residuals
    for n in ("a:c", "b:c"):
        assert merged.estimates[n] == pytest.approx(joint.estimates[n], rel=1e-6)
        assert merged.stderr(n) == pytest.approx(joint.stderr(n), rel=1e-4)
    a = solver.score_test(joint, ["k"])["k"]
    b = merged_score_test(parts, ["k"])["k"]
    assert b["statistic"] == pytest.approx(a["statistic"], rel=1e-4)
    assert b["step"] == pytest.approx(a["step"], rel=1e-4)


def test_freeing_a_held_parameter_by_bounds_equals_a_fit_built_with_it_free():
    """``solve(free=...)`` frees a held parameter through the NLP's bounds, with no rebuild:
    from the held fit's optimum it lands on the optimum of a problem built with k free (same
    k, chi^2 and standard error to 1e-6 relative: one optimum), and the freed fit's result
    knows its bounds (the score test then refuses k as free)."""
    t = np.linspace(0.0, 4.0, 81)
    seg = _segment("a", t, 0.1, np.random.default_rng(11))
    held = FitProblem(_model(), [seg], ("y_x", "s"), free={"k": (1.7, 1.7)},
                      local={"c": (-1.0, 1.0)}, regularisation={"u": 1e-8})
    solver = EstimationSolver(EstimationTranscription(held))
    base = solver.solve()
    freed = solver.solve(base.warm, free={"k": (0.1, 10.0)})
    built = fit(_problem([seg]))
    assert freed.estimates["k"] == pytest.approx(built.estimates["k"], rel=1e-6)
    assert freed.chi2 == pytest.approx(built.chi2, rel=1e-6)
    assert freed.stderr("k") == pytest.approx(built.stderr("k"), rel=1e-4)
    with pytest.raises(ValueError, match="free in this fit"):
        solver.score_test(freed, ["k"])
    with pytest.raises(ValueError, match="not a shared free parameter"):
        solver.solve(base.warm, free={"q": (0.0, 1.0)})


def test_merged_warm_start_is_the_joint_optimum():
    """Two segments solved apart, their primal-dual points merged (``merged_warm``): the joint
    solver started there stays at it: chi^2 the sum of the parts to 1e-8 relative and the
    offsets unmoved to 1e-6 relative (the input rates, regularised by 1e-8 only, may drift along
    directions that change nothing), so a refit over all logs starts from the base fit."""
    from ocp.estimation_parts import merged_warm, solve_segments
    rng = np.random.default_rng(21)
    segs = [_segment("a", np.linspace(0, 3, 61), 0.2, rng),
            _segment("b", np.linspace(5, 8, 61), -0.1, rng, x0=-0.2)]
    pb = FitProblem(_model(), segs, ("y_x", "s"), free={"k": (1.8, 1.8)},
                    local={"c": (-1.0, 1.0)}, regularisation={"u": 1e-8})
    merged, parts = solve_segments(pb)
    warm = merged_warm(parts)
    joint = EstimationSolver(EstimationTranscription(pb)).solve(warm)
    assert joint.chi2 == pytest.approx(merged.chi2, rel=1e-8)
    for n in ("a:c", "b:c"):
        assert joint.estimates[n] == pytest.approx(merged.estimates[n], rel=1e-6)


def test_an_input_on_its_bound_is_unbiased_only_with_the_bound_widened():
    """The input s held at its upper bound 1 (the truth: a full-throttle stretch), measured with
    noise of both signs.  With the bound kept, the fitted s can follow only the noise below it:
    the mean fitted s sits ~0.4 sigma low (half-normal mean sqrt(2/pi)/2 ~ 0.40 sigma for a
    node on its own; the dynamics pool neighbours, so more than 0.15 sigma is asserted), and k
    is biased (here: more than 3 of its standard errors).  With the bound widened by 6 sigma
    (``mintime.fit.problem.widened_bounds``' rule) the mean is within 0.1 sigma of 1 and k within
    3 standard errors of the truth."""
    t = np.linspace(0.0, 4.0, 161)
    rng = np.random.default_rng(3)
    x = 1.0 / K_TRUE + (0.3 - 1.0 / K_TRUE) * np.exp(-K_TRUE * t)   # s = 1 throughout
    sig = {"y_x": 0.002, "s": 0.05}
    data = {"y_x": x[1:] + rng.normal(0.0, sig["y_x"], t.size - 1),
            "s": 1.0 + rng.normal(0.0, sig["s"], t.size - 1)}

    def fitted(bounds):
        seg = Segment("a", t, data, sig, guess=lambda tt: {"x": np.interp(tt, t, x),
                                                            "s": np.ones_like(tt)})
        pb = FitProblem(_model(), [seg], ("y_x", "s"), free={"k": (0.1, 10.0)},
                        regularisation={"u": 1e-8}, bounds=bounds)
        res = fit(pb)
        return res, float(np.mean(res.segments[0].model["s"]))
    kept, s_kept = fitted({"s": (-5.0, 1.0)})
    wide, s_wide = fitted({"s": (-5.0, 1.0 + 6 * sig["s"])})
    assert 1.0 - s_kept > 0.15 * sig["s"]
    assert abs(kept.estimates["k"] - K_TRUE) > 3 * kept.stderr("k")
    assert abs(s_wide - 1.0) < 0.1 * sig["s"]
    assert abs(wide.estimates["k"] - K_TRUE) < 3 * wide.stderr("k")


@pytest.mark.parametrize("degree", [2, 3, 4, 5])
def test_end_derivative_weights_differentiate_polynomials_exactly(degree):
    """The weights give the derivative at tau = 1 of every polynomial of degree d - 1 through
    the Radau points exactly (to rounding, 1e-10), and that of t^d with the Lagrange remainder's
    error (nonzero: the rule is of order d - 1, not better)."""
    tau = np.array(ca.collocation_points(degree, "radau"))
    w = end_derivative_weights(tau)
    for k in range(degree):
        assert w @ tau**k == pytest.approx(k * 1.0, abs=1e-10)
    assert abs(w @ tau**degree - degree) > 1e-6


def _rate_model():
    """The decay model with a quantity q = x^2 whose rate a sensor measures."""
    b = ModelBuilder("decay_rate")
    x = b.state("x", "-", 1.0)
    s = b.state("s", "-", 1.0, -5.0, 5.0)
    u = b.control("u", "1/s", 2.0, -50.0, 50.0)
    k = b.parameter("k", "1/s", 1.0)
    b.set_der(x, -k * x + s)
    b.set_der(s, u)
    b.output("q", x**2, "-")
    return b.build()


def _rate_fit(n: int):
    """k from the rate of q alone (and s), noise-free data on n intervals over 4 s: the true
    rate at the nodes is dq/dt = 2 x (-k x + s) (closed form)."""
    t = np.linspace(0.0, 4.0, n + 1)
    x, s = _truth(t)
    rate = 2 * x * (-K_TRUE * x + s)
    seg = Segment("a", t, {"q": rate[1:], "s": s[1:]}, {"q": 0.01, "s": 0.05},
                  guess=lambda tt: {"x": np.interp(tt, t, x), "s": np.interp(tt, t, s)})
    res = fit(FitProblem(_rate_model(), [seg], ("q", "s"), free={"k": (0.1, 10.0)},
                         regularisation={"u": 1e-8}, rates=("q",)))
    assert res.stats["success"], res.stats["status"]
    return res, rate[1:]


def test_a_rate_measurement_fits_the_derivative_and_converges_at_its_order():
    """A gyro-like channel: only the rate of q = x^2 is measured.  The fit recovers k and
    reports the fitted rate; the error in k falls with the mesh at the rule's order (degree 3:
    order 2 in h, so halving h divides it by ~4: between 3 and 5 asserted; measured 4.0 from
    h = 0.2 to 0.025 s) and is below 2e-3 at h = 0.05 s (measured 1.5e-3)."""
    coarse, _ = _rate_fit(40)
    fine, rate = _rate_fit(80)
    e_coarse, e_fine = (abs(r.estimates["k"] - K_TRUE) for r in (coarse, fine))
    assert e_fine < 2e-3
    assert 3.0 < e_coarse / e_fine < 5.0
    assert np.max(np.abs(fine.segments[0].model["q"] - rate)) < 0.05 * np.max(np.abs(rate))


def test_a_rate_must_be_measured():
    with pytest.raises(ValueError, match=r"rates \['q'\] are not among the measured"):
        FitProblem(_rate_model(), [], ("s",), rates=("q",))


@pytest.mark.parametrize("option, detail", [({"no_such_option": 1}, "No such IPOPT option"),
                                            ({"linear_solver": "ma27"}, "cannot load")])
def test_refused_ipopt_option_of_a_fit_is_named(option, detail):
    """A fit refuses an IPOPT option it cannot use with the option named, as a solve does
    (ocp.solve.ipopt_solver, run_ipopt), not a traceback or a count of no iterations."""
    from ocp.errors import InputError
    tr = EstimationTranscription(_problem([_segment("a", np.linspace(0, 1, 11), 0.1)]))
    with pytest.raises(InputError, match=rf"IPOPT refused its options \['{list(option)[0]}'\] "
                                         rf"\(.*{detail}"):
        EstimationSolver(tr, option).solve()


def test_a_gaussian_prior_combines_with_the_data_as_the_closed_form_says():
    """With k held the model is linear in the offset c, the initial state and the inputs, so
    the fit is a linear-Gaussian estimate: a prior N(0, s^2) on c gives the posterior of the
    closed form, mean c_data v^-1 / (v^-1 + s^-2) and variance 1 / (v^-1 + s^-2), with
    (c_data, v) the fit without the prior (tolerance 1e-3 relative: IPOPT's 1e-8 tolerance and
    the 1e-8 input regularisation).  chi^2 counts the data only: the prior's term is the rest
    of the objective.  Held at its guess by a stage, then freed warm, the offset ends where a
    one-stage fit ends."""
    t = np.linspace(0.0, 4.0, 81)
    seg = _segment("a", t, offset=0.1, rng=np.random.default_rng(7))
    free = {"k": (K_TRUE, K_TRUE)}
    plain = fit(FitProblem(_model(), [seg], ("y_x", "s"), free=free, local={"c": (-1.0, 1.0)},
                           regularisation={"u": 1e-8}))
    c_data, v = plain.estimates["a:c"], plain.stderr("a:c") ** 2
    s = 2.0 * np.sqrt(v)
    pb = FitProblem(_model(), [seg], ("y_x", "s"), free=free, local={"c": (-1.0, 1.0)},
                    regularisation={"u": 1e-8}, priors={"c": (0.0, s)})
    solver = EstimationSolver(EstimationTranscription(pb))
    res = solver.solve()
    assert res.stats["success"]
    w = (1 / v) / (1 / v + 1 / s**2)
    assert res.estimates["a:c"] == pytest.approx(w * c_data, rel=1e-3)
    assert res.stderr("a:c") ** 2 == pytest.approx(1 / (1 / v + 1 / s**2), rel=1e-3)
    prior_term = 0.5 * (res.estimates["a:c"] / s) ** 2
    assert res.stats["objective"] == pytest.approx(0.5 * res.chi2 + prior_term, rel=1e-6,
                                                   abs=1e-6)
    staged = solver.solve_staged([{"local": {"c": "guess"}}, {}])
    assert [st["status"] for st in staged.stats["stages"]] == ["Solve_Succeeded"] * 2
    assert staged.estimates["a:c"] == pytest.approx(res.estimates["a:c"], abs=1e-7)


def test_priors_must_be_on_free_parameters_with_a_positive_sigma():
    t = np.linspace(0.0, 1.0, 11)
    with pytest.raises(ValueError, match="not free parameters"):
        FitProblem(_model(), [_segment("a", t)], ("y_x",), priors={"c": (0.0, 1.0)})
    with pytest.raises(ValueError, match="positive sigma"):
        FitProblem(_model(), [_segment("a", t)], ("y_x",), local={"c": (-1.0, 1.0)},
                   priors={"c": (0.0, 0.0)})


def test_a_profile_fit_over_segments_solved_apart_equals_the_joint_fit():
    """k freed over two segments that are kept in their own solvers (Newton on the profile
    objective, each segment re-solved warm at every k): the joint fit's k, chi^2 and standard
    error (k within 1e-5 of its value: the profile's stopping rule at 1e-3 standard errors;
    within 0.05 standard errors at the default rule;
    chi^2 1e-6; the standard error, the inverse secant curvature against the Gauss-Newton
    covariance, within 5 %), and the slope of the optimal objective (``score``) equals the
    score test's."""
    from ocp.estimation_parts import merged_score_test, profile_fit, solve_segments
    rng = np.random.default_rng(21)
    segs = [_segment("a", np.linspace(0, 3, 61), 0.2, rng),
            _segment("b", np.linspace(5, 8, 61), -0.1, rng, x0=-0.2)]
    pb = FitProblem(_model(), segs, ("y_x", "s"), free={"k": (1.8, 1.8)},
                    local={"c": (-1.0, 1.0)}, regularisation={"u": 1e-8})
    joint = EstimationSolver(EstimationTranscription(pb)).solve(free={"k": (0.1, 10.0)})
    merged, parts = solve_segments(pb)
    st = merged_score_test(parts, ["k"])["k"]
    assert sum(s.score(r, ["k"])["k"] for s, r in parts) == pytest.approx(st["score"],
                                                                         rel=1e-6)
    quick = profile_fit(parts, "k", (0.1, 10.0), 1.8, st["information"])   # default 0.05
    assert quick.stats["success"], quick.stats
    assert abs(quick.estimates["k"] - joint.estimates["k"]) <= 0.05 * joint.stderr("k")
    prof = profile_fit(parts, "k", (0.1, 10.0), 1.8, st["information"], tol=1e-3)
    assert prof.stats["success"], prof.stats
    assert prof.estimates["k"] == pytest.approx(joint.estimates["k"], abs=1e-5)
    assert prof.chi2 == pytest.approx(joint.chi2, rel=1e-6)
    assert prof.stderr("k") == pytest.approx(joint.stderr("k"), rel=0.05)
