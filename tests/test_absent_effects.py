"""Effects the vehicle file does not have at all are ranked and found.

Every candidate of the catalogue is ranked whatever the file switches on: a candidate whose
structure the file has off is ranked in a build with that structure on at its null (the power
limit at 1 MW, the camber scale at 0, the aero coefficients at 0), a load sensitivity is found
on a tyre file that holds PDX2 = PDY2 = 0, and a limit the score test is blind to gets a profile
test over the logged operating range (:mod:`mintime.fit.thresholds`).

Every log here is SYNTHETIC: the project's own model (``mintime.fit.synth``) driving the car with
the effect hidden, white sensor noise of known sigma, correlated with the file that lacks it.
The criteria are the hidden-effect proofs' (``tests/test_hidden_effects.py``): ranked first,
refitted within 15 % (the power limit, a threshold, within 5 %), after adding it chi^2/dof
<= 1.2; and on logs with nothing hidden, nothing significant.
"""

from __future__ import annotations

import pytest

from mintime.fit import correlate as cor
from mintime.fit import correlate_report
from mintime.fit import synth
from mintime.fit.options import Options
from mintime.logs import read as logs
from mintime.logs.write import write_log
from vehicle import model as vm
from vehicle.candidates import changes, find
from vehicle.declarations import ACCELERATION, BIG_STEP_STEER, STEADY_CIRCLE
from vehicle.tyre import LOAD_FALL_REFERENCE

XDIST_SPLIT = True


def _logs(tmp_path, spec, hidden: dict, manoeuvres, seed: int, tyre: dict | None = None):
    """SYNTHETIC logs of ``manoeuvres`` driven by ``spec`` with ``hidden`` values (and the
    tyre overrides ``tyre``), written and read back."""
    import dataclasses
    car = spec if tyre is None else dataclasses.replace(
        spec, tyre_overrides={**spec.tyre_overrides, **tyre})
    pieces = []
    for k, (man, opts) in enumerate(manoeuvres):
        log, _ = synth.synth(car, man, hidden, True, seed + k, {}, **opts)
        path = tmp_path / f"{man}_{k}.csv"
        write_log(path, log["time"], {c: v for c, v in log.items() if c != "time"},
                       [synth.NOTE])
        pieces += logs.read_log(path)
    return pieces


def _ranked_first_and_refitted(c, name: str, truth: float, rel: float) -> dict:
    ranked = [r["name"] for r in c.candidates]
    assert ranked[0] == name, [(r["name"], round(r["statistic"], 1)) for r in c.candidates[:4]]
    f = c.candidates[0]["refit"]
    assert f["converged"] and f["significant"], f.get("status")
    assert f["magnitude"] == pytest.approx(truth, rel=rel)
    assert f["chi2_per_dof_after"] <= 1.2
    assert c.verdict["effect"] == name, c.verdict["text"]
    return f


@pytest.mark.slow
def test_a_power_limit_the_file_has_switched_off_is_found(tmp_path):
    """The default car with ``[effects] power_limit = false``; its acceleration run driven with
    a 60 kW limit: the power limit is ranked (by its profile test: the score test is blind at
    "no limit") first, refitted within 5 %, ``--add`` writes the switch on with the value, and
    the fit with it added is at the noise.  The catalogue says it was ranked with the file's
    switch off."""
    spec = vm.load(None).with_values(power_limit=False)
    pieces = _logs(tmp_path, spec, {"power_limit": True, "electric_power_limit": 60e3},
                   [ACCELERATION], 5)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False,
                                                add="power_limit"))
    _ranked_first_and_refitted(c, "power_limit", 60e3, 0.05)
    assert c.candidates[0]["test"] == "profile"
    assert c.added["changes"]["power_limit"] is True
    assert c.added["changes"]["electric_power_limit"] == pytest.approx(60e3, rel=0.05)
    entry = next(e for e in c.catalogue if e["name"] == "power_limit")
    assert entry["ranked"] and entry["file_off"] == ["power_limit"]
    assert "where it acts" in c.verdict["text"]
    assert {e["name"] for e in c.catalogue if not e["ranked"]} == \
        {"relaxation_lateral", "relaxation_longitudinal"}


@pytest.mark.long
def test_a_limit_the_logs_never_reach_is_not_significant(tmp_path):
    """A 200 kW limit on an FS car whose motor gives 100 kW: never reached, so the logs are those
    of a car without it; the profile's starts inside the logged power range only raise chi^2,
    and with the Bonferroni count over every start nothing is significant."""
    spec = vm.load(None).with_values(power_limit=False)
    pieces = _logs(tmp_path, spec, {"power_limit": True, "electric_power_limit": 200e3},
                   [ACCELERATION], 7)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False))
    row = next(r for r in c.candidates if r["name"] == "power_limit")
    assert row["test"] == "profile" and not row["significant"]
    assert c.verdict["effect"] is None, c.verdict["text"]


@pytest.mark.long
def test_camber_the_file_has_switched_off_is_found(tmp_path):
    """``[effects] camber = false`` (upright tyres) while the car that drove has the default
    car's static camber, camber gains and roll: ``camber`` (the scale of every inclination
    angle, 0 in the file's build) ranks first and is significant, the truth 1 inside its 95 %
    interval.  The shipped tyre's camber thrust is small: on these logs the refit moves no
    channel by its noise (measured: 1.30, 95 % 0.94 .. 1.65, largest change 0.7 sigma), so the
    15 % of the other proofs would need some 25 times the data; the verdict then names no
    effect but says that camber is significant and which logs would show it -- never another
    effect in its place.  ``--add camber`` writes the switch on and the fitted scale into the
    fitted file, which loads back as a car with camber."""
    spec = vm.load(None).with_values(camber=False)
    cand = find("camber")
    pieces = _logs(tmp_path, spec, changes(spec, cand, 1.0), cand.shown_by, 11)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False, refit=1,
                                            add="camber"))
    assert c.candidates[0]["name"] == "camber"
    f = c.candidates[0]["refit"]
    assert f["significant"] and f["ci95"][0] <= 1.0 <= f["ci95"][1], f["ci95"]
    assert f["chi2_per_dof_after"] <= 1.2
    assert c.added["changes"]["camber"] is True
    assert c.added["changes"]["camber_scale"] == pytest.approx(f["magnitude"])
    path = tmp_path / "vehicle_fitted.toml"
    path.write_text(correlate_report.fitted_file(c, spec))
    fitted = vm.load(path)
    assert fitted["camber"] is True
    assert fitted["camber_scale"] == pytest.approx(f["magnitude"], rel=1e-5)
    assert "SYNTHETIC" in path.read_text()
    assert c.verdict["effect"] in (None, "camber"), c.verdict["text"]
    if c.verdict["effect"] is None:
        assert "camber is significant" in c.verdict["text"], c.verdict["text"]


@pytest.mark.long
def test_downforce_the_file_has_switched_off_is_found(tmp_path):
    """``[effects] aero = false`` while the car that drove has the default car's downforce (no
    drag: a pure downforce difference): downforce ranks first and refits within 15 %."""
    spec = vm.load(None).with_values(aero=False)
    cand = find("downforce")
    pieces = _logs(tmp_path, spec, changes(spec, cand, 3.0), cand.shown_by, 13)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False, refit=1))
    _ranked_first_and_refitted(c, "downforce", 3.0, 0.15)


@pytest.mark.long
def test_load_sensitivity_on_a_tyre_file_without_it_is_found_or_named_with_friction(tmp_path):
    """The .tir's PDX2 = PDY2 = 0 in the file, -0.16 in the car that drove (friction falling
    with load): on circles at two speeds (two load levels through the downforce) the load
    sensitivity ranks first and refits to 1 + 0.16 / 0.15 within 15 % -- or, where the logs
    cannot tell it from road friction, it is named with friction as its look-alike together
    with the manoeuvre that separates them."""
    import dataclasses
    base = vm.load(None)
    spec = dataclasses.replace(base, tyre_overrides={"PDX2": 0.0, "PDY2": 0.0})
    logs_ = _logs(tmp_path, spec, {}, [STEADY_CIRCLE, BIG_STEP_STEER], 17,
                  tyre={"PDX2": -0.16, "PDY2": -0.16})
    c = cor.correlate(spec, logs_, Options(candidates=True, separate=True))
    truth = 1.0 + -0.16 / LOAD_FALL_REFERENCE
    v = c.verdict
    if c.candidates[0]["name"] == "load_sensitivity" and v["effect"] == "load_sensitivity":
        assert c.candidates[0]["refit"]["magnitude"] == pytest.approx(truth, rel=0.15)
    else:
        named = {v["effect"], *v.get("look_alikes", [])}
        assert "load_sensitivity" in named and named & {"friction_y", "friction_x"}, v["text"]
        assert "to tell" in v["text"], v["text"]


@pytest.mark.long
def test_a_null_car_with_every_switch_off_finds_nothing(tmp_path):
    """Aero, camber and power limit switched off in the file and in the car that drove
    (nothing hidden): every candidate is ranked in the build with those structures on at their
    nulls, the profile test included, and none is significant."""
    spec = vm.load(None).with_values(aero=False, camber=False, power_limit=False)
    pieces = _logs(tmp_path, spec, {}, [ACCELERATION, STEADY_CIRCLE], 19)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False))
    assert c.fit.stats["success"]
    assert c.verdict["effect"] is None, c.verdict["text"]
    assert all(e["ranked"] for e in c.catalogue if not e["name"].startswith("relaxation"))


@pytest.mark.long
def test_an_effect_beyond_its_realistic_range_is_refitted_wider_and_both_given(tmp_path):
    """A steering column 1.7 x softer than the realistic range's stiffest end allows
    (``steering_compliance_scale`` 5 against the range's 3): ranked first, its refit stops on
    the limit; the verdict says so and gives the refit in the widened range (within 15 % of
    the truth) instead of passing to the next candidate in silence."""
    spec = vm.load(None)
    cand = find("steering_compliance")
    pieces = _logs(tmp_path, spec, changes(spec, cand, 5.0), cand.shown_by, 23)
    c = cor.correlate(spec, pieces, Options(candidates=True, separate=False))
    top = c.candidates[0]
    assert top["name"] == "steering_compliance" and top["refit"]["on_limit"]
    assert top["refit_widened"]["magnitude"] == pytest.approx(5.0, rel=0.15)
    assert "widened" in c.verdict["text"], c.verdict["text"]
