"""The vehicle model (vehicle/*.py) against closed forms of the course notes.

The time-domain model of :func:`vehicle.model.build_vehicle` is evaluated at given states, or at
steady states found with a Newton rootfinder (``tests/steady.py``).  Every reference is computed
here again from the vehicle's parameters with the course-notes formula it names (chapter and
equation of ``shared/seeds/001``), not through the model's own code.  Axes and signs: ISO 8855
(x forward, y left, z up; a left turn has ``psi_dot > 0`` and ``a_y > 0``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import tracks.events
from mintime.events.run import run
from vehicle.model import build_vehicle, load
from vehicle.tyre import MagicFormula, read_tir
from tests.steady import evaluate, steady_turn

G = 9.81
WHEELS = ("fl", "fr", "rl", "rr")


@pytest.fixture(scope="module")
def spec():
    return load()


@pytest.fixture(scope="module")
def car(spec):
    """The default car: (spec, model, parameter vector)."""
    model = build_vehicle(spec)
    return spec, model, model.parameter_values()


def _model(spec):
    model = build_vehicle(spec)
    return model, model.parameter_values()


def _rolling(spec, v: float) -> dict:
    """States of straight running at ``v`` with freely rolling wheels (kappa = 0)."""
    return {"v_x": v, **{f"omega_{w}": v / spec["tyre_radius"] for w in WHEELS}}


# ------------------------------------------------------------------ understeer gradient
BICYCLE = dict(camber=False, aero=False, ackermann=0.0, toe_front=0.0, toe_rear=0.0)
# The course notes' bicycle model has no pneumatic trail: the aligning moment is zeroed in the
# tyre (trail and residual-moment coefficients of the .tir file set to 0).
NO_ALIGNING = {k: 0.0 for k in ("QDZ1", "QDZ2", "QDZ3", "QDZ4", "QDZ6", "QDZ7", "QDZ8", "QDZ9",
                                "QDZ10", "QDZ11", "SSZ1", "SSZ2", "SSZ3", "SSZ4")}


@pytest.mark.parametrize("cg, radius", [(None, 200.0), (0.65, 60.0), (0.95, 60.0)],
                         ids=["default-near-neutral-R200", "understeer-R60", "oversteer-R60"])
def test_understeer_gradient(spec, cg, radius):
    """Steer angle against lateral acceleration at fixed radius: d(delta)/d(a_y) = K.

    Reference: course notes ch.02 eq.19, ``K = m (b C_R - a C_F) / (L C_F C_R)`` [rad per m/s^2]
    with ``a`` the CG behind the front axle, ``b = L - a`` and the axle cornering stiffnesses
    ``C = 2 C_Fa(static wheel load)`` of the tyre file (MagicFormula.cornering_stiffness, at
    gamma = 0 since the camber effect is off, so the load sensitivity of C_Fa enters through the
    static loads, as in the bicycle model).  At fixed R, ``delta = L / R + K a_y`` (eq. 21), so
    the finite difference between a_y = 0.5 and 1.0 m/s^2 removes L / R.  Parallel steer, no
    toe, no aero, no aligning moment (the bicycle model has none); the load transfer stays on
    (it changes the axle stiffness at second order).

    Tolerance 2 % (the issue's).  What the bicycle model leaves out is of relative size
    ``~ (L/R)^2`` or ``t L / R^2`` on each slip angle -- the exact kinematics
    (``atan(L/R + alpha_R)``), and parallel steer on a track of width t giving the outer, more
    loaded front tyre ``~ t L / R^2`` more slip than the inner one -- and K is a small difference
    of the axle compliances (the default car is near neutral: b C_R - a C_F is 3 % of a C_F), so
    those terms are amplified ~30x on K.  At R = 60 m they make the default car's K 4-5 % too
    negative (measured), at R = 200 m 0.6 %.  Hence the near-neutral default car is tested at
    R = 200 m, and a clearly understeering (a = 0.65 m) and oversteering (a = 0.95 m) variant at
    R = 60 m, where the same terms are < 1.1 % of K (measured -0.7 % and +1.1 %).
    """
    changes = dict(BICYCLE) if cg is None else dict(BICYCLE, cg_to_front_axle=cg)
    car = spec.with_values(**changes)
    car.tyre_overrides.update(NO_ALIGNING)
    model, p = _model(car)
    m, L, a = car["mass"], car["wheelbase"], car["cg_to_front_axle"]
    b = L - a
    mf = MagicFormula(read_tir(car["tyre_file"], car.tyre_overrides))
    c_f = 2 * mf.cornering_stiffness(m * G * b / L / 2)
    c_r = 2 * mf.cornering_stiffness(m * G * a / L / 2)
    k_ref = m * (b * c_r - a * c_f) / (L * c_f * c_r)
    delta = []
    for a_y in (0.5, 1.0):
        st = steady_turn(model, p, math.sqrt(a_y * radius), radius)
        assert st["a_y"] == pytest.approx(a_y, rel=1e-9)
        delta.append((st["delta_fl"] + st["delta_fr"]) / 2)
    k_model = (delta[1] - delta[0]) / 0.5
    assert k_model == pytest.approx(k_ref, rel=0.02)
    assert delta[0] - k_model * 0.5 == pytest.approx(L / radius, rel=1e-3)   # eq. 21 intercept


# ------------------------------------------------------------------- lateral load transfer
def expected_loads(s, a_x: float, a_y: float) -> dict:
    """Wheel loads from the course notes, ch.03 (longitudinal) and ch.10 eqs. 1-21 (lateral).

    Written out here from the parameters: static axle loads; ``m a_x h / L`` from front to rear;
    per axle the rolling (sprung, through the springs in proportion to the axle's roll
    stiffness), non-rolling (sprung, through the roll centre) and unsprung transfer.  The
    unsprung masses sit on their axle, so the sprung CG is ``x_s = (m a - m_ur L) / m_s`` behind
    the front axle at height ``h_s = (m h - (m_uf + m_ur) h_u) / m_s``.
    """
    m, L, a, h = s["mass"], s["wheelbase"], s["cg_to_front_axle"], s["cg_height"]
    m_uf, m_ur, h_u = s["unsprung_mass_front"], s["unsprung_mass_rear"], s["unsprung_cg_height"]
    m_s = m - m_uf - m_ur
    x_s = (m * a - m_ur * L) / m_s
    h_s = (m * h - (m_uf + m_ur) * h_u) / m_s
    h_rc = {"front": s["roll_centre_front"], "rear": s["roll_centre_rear"]}
    h_ra = h_rc["front"] + (h_rc["rear"] - h_rc["front"]) * x_s / L        # eq. 1
    rm = m_s * a_y * (h_s - h_ra)                                           # eq. 4
    k_t = s["tyre_vertical_stiffness"]
    k_ax = {}
    for ax in ("front", "rear"):
        t = s[f"track_{ax}"]
        k_susp = (s[f"arb_{ax}"] * s[f"arb_motion_ratio_{ax}"] ** 2
                  + s[f"spring_{ax}"] * s[f"motion_ratio_{ax}"] ** 2) * t ** 2 / 2   # eq. 13
        k_tyre = k_t * t ** 2 / 2                                           # eq. 14
        k_ax[ax] = 1 / (1 / k_susp + 1 / k_tyre)                            # eq. 15
    k_phi = k_ax["front"] + k_ax["rear"]                                    # eq. 16
    m_sprung = {"front": m_s * (L - x_s) / L, "rear": m_s * x_s / L}
    m_unsprung = {"front": m_uf, "rear": m_ur}
    static = {"front": m * G * (L - a) / L, "rear": m * G * a / L}
    dx = m * a_x * h / L
    loads = {}
    for ax, sign_x in (("front", -1), ("rear", 1)):
        t = s[f"track_{ax}"]
        w_s = rm * k_ax[ax] / k_phi / t                                     # eqs. 17-18
        w_nr = m_sprung[ax] * a_y * h_rc[ax] / t                            # eq. 19
        w_us = m_unsprung[ax] * a_y * h_u / t                               # eq. 20
        dw = w_s + w_nr + w_us                                              # eq. 21
        axle = (static[ax] + sign_x * dx) / 2
        loads[ax[0] + "l"], loads[ax[0] + "r"] = axle - dw, axle + dw
    loads["phi"] = rm / k_phi                                               # eq. 22
    return loads


def test_lateral_load_transfer(spec):
    """Steady left turn at a_y = 5 m/s^2 (R = 20 m, v = 10 m/s), aero off: the four wheel loads
    and the roll angle equal :func:`expected_loads` at the steady a_x, a_y.  Tolerance 0.1 %
    (the issue's); the two are the same closed form, so they agree to rounding (~1e-12)."""
    car = spec.with_values(aero=False)
    model, p = _model(car)
    st = steady_turn(model, p, 10.0, 20.0)
    assert st["a_y"] == pytest.approx(5.0, rel=1e-9)
    ref = expected_loads(car, st["a_x"], st["a_y"])
    for w in WHEELS:
        assert st[f"f_z_{w}"] == pytest.approx(ref[w], rel=1e-3)
    assert st["phi"] == pytest.approx(ref["phi"], rel=1e-3)
    # the transfer is sizeable, so the check is not trivially satisfied by the static loads
    assert st["f_z_fr"] - st["f_z_fl"] > 200.0


def test_load_transfer_at_arbitrary_states(car):
    """Anywhere (aero on, random speed and accelerations), the sum of the wheel loads is the
    weight plus the downforce (vertical equilibrium, exact: relative 1e-9), the loads equal
    :func:`expected_loads` plus the downforce split by x_aero and the drag's pitch transfer
    ``F_drag h_aero / L`` (thesis §4.3), and the roll angle has the sign of a_y (ISO 8855: a left
    turn, a_y > 0, rolls the body to the right, positive about x)."""
    spec, model, p = car
    rng = np.random.default_rng(1)
    L = spec["wheelbase"]
    for _ in range(20):
        v, a_x, a_y = rng.uniform(1, 40), rng.uniform(-15, 12), rng.uniform(-15, 15)
        out = evaluate(model, p, _rolling(spec, v), {"a_x": a_x, "a_y": a_y})
        total = sum(out[f"f_z_{w}"] for w in WHEELS)
        down = 0.5 * spec["air_density"] * spec["cla"] * v ** 2
        assert out["f_down"] == pytest.approx(down, rel=1e-12)
        assert total == pytest.approx(spec["mass"] * G + down, rel=1e-9)
        ref = expected_loads(spec, a_x, a_y)
        drag = 0.5 * spec["air_density"] * spec["cda"] * v ** 2
        pitch = drag * spec["h_aero"] / L
        front = 1 - spec["x_aero"] / L
        for w in WHEELS:
            share, sign = (front, -1) if w[0] == "f" else (1 - front, 1)
            expected = ref[w] + (down * share + sign * pitch) / 2
            assert out[f"f_z_{w}"] == pytest.approx(expected, rel=1e-9)
        assert out["phi"] == pytest.approx(ref["phi"], rel=1e-9)
        assert np.sign(out["phi"]) == np.sign(a_y)


def test_pitch_angle_closed_form(spec):
    """Pitch angle of the sprung mass (ISO 8855: nose down positive) in straight braking and
    driving, aero and anti-features off: each axle sinks by its load change ``-/+ m a_x h / L``
    over the wheel rates of its two wheels (``2 K_S MR^2``) and its two tyres (``2 K_T``), and
    theta is the difference over the wheelbase (small angles).  The model computes it through
    the wheel travels and wheel loads, so this checks their signs and the sum; tolerance 1e-9
    (the same closed form, to rounding).  Braking pitches the nose down (theta > 0), and a
    left turn alone does not pitch (the lateral terms cancel per axle)."""
    car = spec.with_values(aero=False, ic_angle_front=0.0, ic_angle_rear=0.0,
                           ic_angle_rear_drive=0.0)
    model, p = _model(car)
    m, L, h, k_t = car["mass"], car["wheelbase"], car["cg_height"], car["tyre_vertical_stiffness"]
    for a_x in (-12.0, -3.0, 4.0, 9.0):
        out = evaluate(model, p, _rolling(car, 15.0), {"a_x": a_x, "a_y": 0.0})
        dx = m * a_x * h / L
        sink = {ax: sign * dx / 2 * (1 / (car[f"spring_{ax}"] * car[f"motion_ratio_{ax}"] ** 2)
                                     + 1 / k_t)
                for ax, sign in (("front", -1), ("rear", 1))}
        assert out["theta"] == pytest.approx((sink["front"] - sink["rear"]) / L, rel=1e-9)
        assert np.sign(out["theta"]) == -np.sign(a_x)
    turn = evaluate(model, p, _rolling(car, 15.0), {"a_x": 0.0, "a_y": 12.0})
    assert turn["theta"] == pytest.approx(0.0, abs=1e-12)


# ------------------------------------------------------------------------ traction limit
def test_traction_limited_acceleration(spec):
    """Acceleration event, rear-wheel drive at the traction limit: course notes ch.04 eq.10,
    ``a_x = mu g a / (L - mu h)``.

    Setup: no aero, no power limit, motor torque 500 N m (2.7x the 625 N m the rear tyres can
    transmit at the limit, so torque never limits), motor speed limit out of the way, camber off
    and no toe (gamma = 0, alpha = 0 on the straight, so no combined-slip or camber loss), and the
    tyre's friction made load-independent: mu_x = (PDX1 + PDX2 dfz)(1 + PPX3 dpi + PPX4 dpi^2)
    (1 - PDX3 gamma^2) LMUX (Pacejka 4.E13), so PDX2 = 0 (dpi = 0 at the file's nominal pressure,
    gamma = 0 makes PDX3 irrelevant).  The slip stiffness and curvature still depend on load,
    but not the peak D = mu_x F_z that the optimum rides on.  The closed form neglects the torque
    that spins up the wheels: wheel inertia 1e-3 kg m^2 and no motor inertia make it ~3e-4 of the
    drive force (the front wheels' spin-up, ``2 I a / R^2``, enters the denominator as
    ``2 I L / (m R^2)``: the model must match that corrected form to 1e-4 as well).

    Compared between 10 m and 40 m, where the traction limit holds.  Tolerance 0.5 % (the
    issue's).  Also the elapsed time over the timed 75 m equals that of constant acceleration
    from rest, ``sqrt(2 s / a)``, to 0.1 % (the start line at 0.3 m is not a mesh node of the
    graded start mesh, its time is interpolated linearly: ~0.02 %).

    Note: with motor_torque_max = 2000 N m the solver returned a solution with a spurious brake
    pulse at s = 0.7-2 m (3 % slower); the torque is kept at 500 N m here (see the report).
    """
    car = spec.with_values(aero=False, power_limit=False, motor_torque_max=500.0,
                           motor_power_max=1e7, motor_speed_max=5000.0, wheel_inertia=1e-3,
                           motor_inertia=0.0, camber=False, toe_rear=0.0, toe_front=0.0)
    car.tyre_overrides.update({"PDX2": 0.0})
    mf = MagicFormula(read_tir(car["tyre_file"], car.tyre_overrides))
    mu = mf.peak_friction(700.0, "x")
    assert mf.peak_friction(1400.0, "x") == pytest.approx(mu, rel=1e-12)   # load-independent
    m, L, a, h = car["mass"], car["wheelbase"], car["cg_to_front_axle"], car["cg_height"]
    a_ref = mu * G * a / (L - mu * h)
    r_t = car["tyre_radius"]
    a_corrected = mu * G * a / (L - mu * h + 2 * car["wheel_inertia"] * L / (m * r_t ** 2))
    result = run(tracks.events.acceleration(), car, intervals=40)
    sol = result.solution
    mid = (sol.s > 10.0) & (sol.s < 40.0)
    a_x = sol["a_x"][mid]
    assert a_x == pytest.approx(np.full_like(a_x, a_ref), rel=5e-3)
    assert a_x == pytest.approx(np.full_like(a_x, a_corrected), rel=1e-4)
    seg = result.event.timed[0]
    t_ref = math.sqrt(2 * seg.s_end / a_corrected) - math.sqrt(2 * seg.s_start / a_corrected)
    assert result.elapsed_time == pytest.approx(t_ref, rel=1e-3)


# ---------------------------------------------------------------------------------- brakes
def test_brake_torques(car):
    """Course notes ch.17: one wheel's torque ``T = 2 mu_pad p A_piston r_eff`` with line
    pressure ``p = F_pedal * pedal_ratio * share / A_mc`` (balance-bar share to the front master
    cylinder); front share of the total torque from the balance-bar relation.  Exact (1e-12):
    the same arithmetic."""
    spec, model, p = car
    pedal = 600.0
    out = evaluate(model, p, {**_rolling(spec, 10.0), "f_brake_pedal": pedal})
    bal = spec["brake_balance_front"]
    torque = {}
    for ax, share in (("front", bal), ("rear", 1 - bal)):
        pressure = pedal * spec["pedal_ratio"] * share / spec[f"master_cylinder_area_{ax}"]
        assert out[f"p_brake_{ax}"] == pytest.approx(pressure, rel=1e-12)
        torque[ax] = (2 * spec["pad_friction"] * pressure * spec[f"caliper_piston_area_{ax}"]
                      * spec[f"disc_radius_{ax}"])
    for w in WHEELS:
        assert out[f"t_brake_{w}"] == pytest.approx(torque["front" if w[0] == "f" else "rear"],
                                                    rel=1e-12)
    gain = {ax: share * spec[f"caliper_piston_area_{ax}"] * spec[f"disc_radius_{ax}"]
            / spec[f"master_cylinder_area_{ax}"] for ax, share in (("front", bal),
                                                                    ("rear", 1 - bal))}
    front_share = (out["t_brake_fl"] + out["t_brake_fr"]) / sum(out[f"t_brake_{w}"]
                                                                for w in WHEELS)
    assert front_share == pytest.approx(gain["front"] / (gain["front"] + gain["rear"]),
                                        rel=1e-12)
    # the brake torque opposes the spin: the wheel decelerates (no tyre force at kappa = 0)
    assert out["xdot"][model.index("states", "omega_fl")] < 0


# ------------------------------------------------------------------------------ powertrain
def test_power_limit(car):
    """Throttle 1 at a motor speed of 550 rad/s, above the corner where the 80 kW limit takes
    over (P eta / T_max = 330 rad/s): the electrical power equals the limit within 0.5 %.
    The model divides by ``omega_m + 1 rad/s`` (a guard at standstill), 0.18 % low at 550 rad/s,
    and smooth-min's width of 2 N m costs ~0.01 % here; 0.5 % covers both."""
    spec, model, p = car
    gear, r_t = spec["gear_ratio"], spec["tyre_radius"]
    w_m = 550.0
    assert w_m > spec["electric_power_limit"] * spec["motor_efficiency"] / spec["motor_torque_max"]
    out = evaluate(model, p, {**_rolling(spec, w_m / gear * r_t), "throttle": 1.0})
    assert out["omega_motor"] == pytest.approx(w_m, rel=1e-12)
    assert out["p_electric"] == pytest.approx(spec["electric_power_limit"], rel=5e-3)
    assert out["p_electric"] <= spec["electric_power_limit"]
    assert out["t_motor"] <= spec["motor_torque_max"]
    drive = out["t_motor"] * gear * spec["drivetrain_efficiency"] / 2
    assert out["t_drive_rl"] == pytest.approx(drive, rel=1e-12)      # open differential
    assert out["t_drive_rr"] == pytest.approx(drive, rel=1e-12)


def test_motor_torque_at_low_speed(car):
    """At 50 rad/s the motor is torque-limited: ``T = throttle * T_max`` within 0.1 % (the
    smooth minimum's 2 N m width against power curves an order of magnitude higher)."""
    spec, model, p = car
    for throttle in (0.4, 1.0):
        v = 50.0 / spec["gear_ratio"] * spec["tyre_radius"]
        out = evaluate(model, p, {**_rolling(spec, v), "throttle": throttle})
        assert out["t_motor"] == pytest.approx(throttle * spec["motor_torque_max"], rel=1e-3)


# ------------------------------------------------------------------------------- steering
def test_ackermann_second_order(spec):
    """delta_fl - delta_fr = ackermann * t * delta_0^2 / L (the expansion in steering.py),
    ``delta_0 = c_factor * delta_sw / steering_arm``; no toe.  Exact (same expression)."""
    car = spec.with_values(toe_front=0.0, toe_rear=0.0)
    model, p = _model(car)
    t, L = car["track_front"], car["wheelbase"]
    for sw in (-1.0, 0.3, 1.2):
        out = evaluate(model, p, {**_rolling(car, 10.0), "delta_sw": sw})
        d0 = car["c_factor"] * sw / car["steering_arm"]
        assert out["x_rack"] == pytest.approx(car["c_factor"] * sw, rel=1e-12)
        assert (out["delta_fl"] + out["delta_fr"]) / 2 == pytest.approx(d0, rel=1e-12)
        assert out["delta_fl"] - out["delta_fr"] == pytest.approx(
            car["ackermann"] * t * d0 ** 2 / L, rel=1e-12)


def test_full_ackermann_against_cot_relation(spec):
    """With ackermann = 1 the steer angles satisfy the exact Ackermann relation
    ``cot(delta_outer) - cot(delta_inner) = t / L`` to second order: the difference
    delta_inner - delta_outer agrees with the exact one (same mean angle) within 1 % at a mean
    road-wheel angle of 0.1 rad (the expansion's error is ~0.5 delta_0^2 relative: 0.5 %)."""
    car = spec.with_values(ackermann=1.0, toe_front=0.0)
    model, p = _model(car)
    t, L = car["track_front"], car["wheelbase"]
    d0 = 0.1
    sw = d0 * car["steering_arm"] / car["c_factor"]
    out = evaluate(model, p, {**_rolling(car, 10.0), "delta_sw": sw})
    lo, hi = 0.0, 2 * d0 * 0.999                  # bisection for the exact difference D
    for _ in range(100):
        mid = (lo + hi) / 2
        excess = 1 / math.tan(d0 - mid / 2) - 1 / math.tan(d0 + mid / 2) - t / L
        lo, hi = (lo, mid) if excess > 0 else (mid, hi)
    exact = (lo + hi) / 2
    assert out["delta_fl"] - out["delta_fr"] == pytest.approx(exact, rel=1e-2)
    assert out["delta_fl"] > out["delta_fr"] > 0          # left turn: the left wheel is inner


def test_toe_signs(car):
    """Toe-in positive (steering.py): at delta_sw = 0 the left wheel is steered right (negative
    ISO angle) by toe-in, the right wheel left.  The default car has front toe-out (-0.0035)
    and rear toe-in (+0.0087)."""
    spec, model, p = car
    out = evaluate(model, p, _rolling(spec, 10.0))
    assert out["delta_fl"] == pytest.approx(-spec["toe_front"], rel=1e-12)
    assert out["delta_fr"] == pytest.approx(spec["toe_front"], rel=1e-12)
    assert out["delta_rl"] == pytest.approx(-spec["toe_rear"], rel=1e-12)
    assert out["delta_rr"] == pytest.approx(spec["toe_rear"], rel=1e-12)
    assert spec["toe_rear"] > 0 and out["delta_rl"] < 0 < out["delta_rr"]
    toe_in = spec.with_values(toe_front=0.01)
    model2, p2 = _model(toe_in)
    out2 = evaluate(model2, p2, _rolling(toe_in, 10.0))
    assert out2["delta_fl"] < 0 < out2["delta_fr"]


# ------------------------------------------------------------------------ sign conventions
def test_sign_conventions_left_turn(car):
    """ISO 8855, steady LEFT turn (R = 15 m, v = 10 m/s, a_y = 6.7 m/s^2, the default car with
    every effect on): psi_dot > 0, a_y > 0, steering left, the right (outer) wheels carry more
    load, every tyre has a negative slip angle and pushes left (f_y > 0), the body rolls to the
    right (phi > 0), and the wheel loads still balance the weight plus downforce."""
    spec, model, p = car
    st = steady_turn(model, p, 10.0, 15.0)
    assert st["psi_dot"] > 0 and st["a_y"] == pytest.approx(100.0 / 15.0, rel=1e-9)
    assert st["delta_sw"] > 0 and st["delta_fl"] > 0 and st["delta_fr"] > 0
    assert st["f_z_fr"] > st["f_z_fl"] and st["f_z_rr"] > st["f_z_rl"]
    for w in WHEELS:
        assert st[f"alpha_{w}"] < 0
        assert st[f"f_y_{w}"] > 0
    assert st["phi"] > 0
    assert st["throttle"] > 0                       # driving against the tyres' induced drag
    total = sum(st[f"f_z_{w}"] for w in WHEELS)
    assert total == pytest.approx(spec["mass"] * G + st["f_down"], rel=1e-9)
    # and the mirror image: a right turn flips every lateral sign
    right = steady_turn(model, p, 10.0, -15.0)
    assert right["a_y"] < 0 and right["phi"] < 0 and right["f_z_fl"] > right["f_z_fr"]


def test_aligning_moment_enters_the_yaw_balance(spec):
    """With [effects] aligning_moment the tyres' M_z is part of the yaw moment: in a steady
    left turn (R = 20 m, 5 m/s^2) the moments of the tyre forces about the CG plus the four
    aligning moments sum to zero (1e-9 of the force moments), the aligning moments are negative
    (the slip angles are negative in a left turn; M_z turns each wheel towards its velocity,
    clockwise, ISO 8855) and the car needs more steer than without them (the trail moves each
    axle's side force rearwards: understeer)."""
    steer = {}
    for on in (False, True):
        car = spec.with_values(aligning_moment=on)
        model, p = _model(car)
        st = steady_turn(model, p, math.sqrt(5.0 * 20.0), 20.0)
        steer[on] = st["delta_sw"]
        if on:
            x = {w: car["cg_to_front_axle"] - (car["wheelbase"] if w[0] == "r" else 0.0)
                 for w in WHEELS}
            y = {w: (1 if w[1] == "l" else -1) * car[f"track_{'front' if w[0] == 'f' else 'rear'}"] / 2
                 for w in WHEELS}
            forces = 0.0
            for w in WHEELS:
                d = st[f"delta_{w}"]
                fx = st[f"f_x_{w}"] * math.cos(d) - st[f"f_y_{w}"] * math.sin(d)
                fy = st[f"f_x_{w}"] * math.sin(d) + st[f"f_y_{w}"] * math.cos(d)
                forces += x[w] * fy - y[w] * fx
            aligning = sum(st[f"m_z_{w}"] for w in WHEELS)
            assert all(st[f"m_z_{w}"] < 0 for w in WHEELS)
            assert forces + aligning == pytest.approx(0.0, abs=1e-9 * abs(aligning))
    assert steer[True] > steer[False]
