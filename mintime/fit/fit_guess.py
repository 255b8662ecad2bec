"""The first guess of a fit to a log: states, inputs and sensor offsets from the log itself.

A fit of the time-domain model to a log (:mod:`mintime.fit.correlate`) starts from a guess of
every state, input and algebraic variable at every collocation point.  A guess that loses the
turn -- a side-slip on the wrong side, a spinning wheel -- starts IPOPT in another basin, from
which it may never come back (a tight circle then looked like a straight line with its lateral
acceleration explained by a sensor offset).  So the guess is the model's own *quasi-static*
state along the measured path, at any radius and speed:

1. the path: speed as measured; yaw rate as measured (less the yaw-rate offset that the
   position channels show, :func:`offset_guesses`), or the speed times the path curvature of
   ``x, y`` (course angle differentiated over distance), or ``a_y / v``;
2. at each guess sample, the states the log does not give -- side-slip velocity ``v_y``,
   steering wheel angle, throttle, the four wheel spins -- and the algebraic variables solve
   the model's equations in the quasi-static sense of a steady-state (ramp) test (ISO 4138):
   Newton's law ``g = 0``; ``v_x'`` and ``psi_dot'`` equal to the measured ones (the derivatives
   of the smoothed speed and yaw rate); ``v_y' = 0``; each wheel spin accelerating with the car,
   ``omega' = omega v_x' / v_x`` (constant slip); any other state of the model steady.  Seven
   state equations and ``g`` for seven states and the algebraics: a square system, solved by a
   damped Gauss-Newton (Levenberg-Marquardt) iteration per sample with step acceptance, from
   the kinematic turn (``v_y = b r``, the rear axle rolling without side-slip: course notes,
   "steady-state handling", low-speed turning; wheels rolling at the speed of their contact
   point).  The measured steering and throttle enter only as weak priors (a singular direction
   -- throttle while braking -- keeps its measured value);
3. below :data:`CONSISTENT_SPEED` the tyre slips are floored (``vehicle.tyres.V_MIN``) and the
   kinematic values are kept.

The sensor offsets' first values (:func:`offset_guesses`) are kinematic, independent of the
model: the yaw-rate offset is the mean of the measured yaw rate less the mean course-angle rate
of the position channels (their difference, the side-slip rate, averages to its change over the
log divided by its length); the a_y and a_x offsets are the means of the measured accelerations
less those of the kinematics (``a_y = v_y' + v_x r``, ``a_x = v_x' - v_y r``, with the guessed
``v_y``).  A fit holds them there first and frees them next (:mod:`mintime.fit.correlate`).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.model import Model
from vehicle.parameters import VehicleSpec

WHEELS = ("fl", "fr", "rl", "rr")
CONSISTENT_SPEED = 5.0   # m/s: the guess solves the model's equations above this speed
FIXED = ("v_x", "psi_dot", "f_brake_pedal", "x_pos", "y_pos", "psi")   # from the log
# Weights in the quasi-static solve: the measured inputs' priors (per unit of their scale:
# 0.1 rad of steering weighs as 0.03 rad/s^2 of yaw acceleration, so a saturated front axle,
# insensitive to steering, keeps the measured angle), and Newton's law (always solvable for the
# accelerations, so it holds and the state equations take what the log cannot give).
PRIOR_WEIGHT = 3.0
NEWTON_WEIGHT = 100.0
SHIFT_WEIGHT = 0.1       # per rad/s of a wheel pair's common spin change (:class:`_QuasiStatic`)
LM_ITERATIONS = 40
GUESS_RATE = 10.0        # Hz: the quasi-static solve (interpolated between: the fit refines it)


def smooth(values: np.ndarray, n: int) -> np.ndarray:
    """Centred moving average over ``n`` samples (edges: shorter windows)."""
    if n <= 1:
        return values
    kernel = np.ones(n) / n
    num = np.convolve(values, kernel, mode="same")
    den = np.convolve(np.ones_like(values), kernel, mode="same")
    return num / den


def course(t: np.ndarray, x: np.ndarray, y: np.ndarray, n: int) -> np.ndarray:
    """Unwrapped course angle of the path ``x, y`` (smoothed over ``n`` samples)."""
    xs, ys = smooth(np.asarray(x, float), n), smooth(np.asarray(y, float), n)
    return np.unwrap(np.arctan2(np.gradient(ys, t), np.gradient(xs, t)))


def heading(t: np.ndarray, sm: dict, speed: np.ndarray, yaw_rate: np.ndarray | None,
            n: int) -> np.ndarray:
    """Yaw angle guess: ``yaw_rate`` integrated from the course angle where the car first moves
    briskly (> 3 m/s); without a yaw rate the course angle of the moving part."""
    chi = course(t, sm["x"], sm["y"], n)
    moving = np.flatnonzero(speed > 3.0)
    if len(moving) == 0:
        return np.zeros_like(t)
    if yaw_rate is not None:
        psi = np.concatenate([[0.0], np.cumsum(np.diff(t) * 0.5 * (yaw_rate[1:] +
                                                                  yaw_rate[:-1]))])
        return psi + chi[moving[0]] - psi[moving[0]]
    return np.interp(t, t[moving], chi[moving])


def _mean_rate(t: np.ndarray, v: np.ndarray, sel: np.ndarray, window: int) -> float:
    """Mean of ``v'`` over the samples ``sel``: the change of ``v`` (averaged over ``window``
    samples at both ends) over the time between."""
    idx = np.flatnonzero(sel)
    if len(idx) < 2 * window + 2:
        return 0.0
    a, b = idx[:window], idx[-window:]
    dt = float(np.mean(t[b]) - np.mean(t[a]))
    return float((np.mean(v[b]) - np.mean(v[a])) / dt) if dt > 0 else 0.0


def offset_guesses(log, offsets: set[str], v_y: np.ndarray | None = None,
                   rear: float = 0.0) -> dict[str, float]:
    """Kinematic first values of the sensor offsets named in ``offsets`` (see the module
    docstring); an offset the log cannot show from kinematics alone is 0.  Without ``v_y``, the
    low-speed turn's ``v_y = rear r`` (``rear``: the CG's distance to the rear axle)."""
    ch, t = log.channels, np.asarray(log.t, float)
    n = max(1, int(round(0.5 * log.sample_rate)))
    speed = np.asarray(ch["speed"], float)
    sel = smooth(speed, n) > 3.0
    window = max(1, int(round(0.5 * log.sample_rate)))
    out: dict[str, float] = {}
    r_true = None
    if "yaw_rate" in ch and "x" in ch and "y" in ch and sel.sum() > 4 * window:
        chi = course(t, ch["x"], ch["y"], n)
        bias = float(np.mean(np.asarray(ch["yaw_rate"], float)[sel])) - \
            _mean_rate(t, chi, sel, window)
        if "offset_yaw_rate" in offsets:
            out["offset_yaw_rate"] = bias
        r_true = np.asarray(ch["yaw_rate"], float) - bias
    r_kin = r_true if r_true is not None else np.asarray(ch.get("yaw_rate", np.zeros_like(t)),
                                                         float)
    vy = rear * r_kin if v_y is None else v_y
    if "offset_ay" in offsets and "ay" in ch and r_true is not None and sel.any():
        out["offset_ay"] = float(np.mean((np.asarray(ch["ay"], float) - speed * r_true)[sel]) -
                                 _mean_rate(t, vy, sel, window))
    if "offset_ax" in offsets and "ax" in ch and sel.any():
        r = r_true if r_true is not None else np.zeros_like(t)
        out["offset_ax"] = float(np.mean((np.asarray(ch["ax"], float) + vy * r)[sel]) -
                                 _mean_rate(t, speed, sel, window))
    return out


def guess_table(log, spec: VehicleSpec, yaw_offset: float = 0.0, ax_offset: float = 0.0,
                ay_offset: float = 0.0) -> dict[str, np.ndarray]:
    """States and algebraics as the log shows them, before the quasi-static solve: speed, yaw
    rate (less ``yaw_offset``) and inputs as measured (smoothed over 0.1 s), the path's yaw
    rate where no gyro is logged, the kinematic side-slip and wheel spins, the pose from the
    position channels, the measured derivatives ``d_v_x``, ``d_psi_dot`` (smoothed over
    0.5 s) and the accelerometers ``ax_meas``, ``ay_meas`` less their offsets (over 0.25 s)."""
    ch, t = log.channels, np.asarray(log.t, float)
    n = max(1, int(round(0.1 * log.sample_rate)))
    sm = {k: smooth(np.asarray(v, float), n) for k, v in ch.items()}
    speed = np.maximum(sm["speed"], 0.0)
    if "yaw_rate" in sm:
        r = sm["yaw_rate"] - yaw_offset
    elif "x" in sm and "y" in sm:
        n_c = max(1, int(round(0.5 * log.sample_rate)))
        r = smooth(np.gradient(course(t, ch["x"], ch["y"], n_c), t), n_c)
    else:
        r = sm["ay"] / np.maximum(speed, 1.0)
    b = spec["wheelbase"] - spec["cg_to_front_axle"]
    table = {"v_x": speed, "psi_dot": r, "v_y": np.clip(b * r, -0.3 * speed, 0.3 * speed),
             "delta_sw": sm["steering_wheel_angle"],
             "throttle": np.clip(sm.get("throttle", np.zeros_like(t)), 0.0, 1.0),
             "f_brake_pedal": np.clip(sm.get("brake_pedal_force", np.zeros_like(t)), 0.0, None),
             "a_y": speed * r}
    n_d = max(1, int(round(0.5 * log.sample_rate)))
    table["d_v_x"] = smooth(np.gradient(smooth(speed, n_d), t), n_d)
    table["d_psi_dot"] = smooth(np.gradient(smooth(r, n_d), t), n_d)
    table["a_x"] = table["d_v_x"] - table["v_y"] * r
    n_a = max(1, int(round(0.25 * log.sample_rate)))
    for c, off in (("ax", ax_offset), ("ay", ay_offset)):      # the accelerometers, no lag
        if c in ch:
            table[f"{c}_meas"] = smooth(np.asarray(ch[c], float), n_a) - off
    for w in WHEELS:
        if f"wheel_speed_{w}" in sm:
            table[f"omega_{w}"] = sm[f"wheel_speed_{w}"]
        else:
            side = 0.5 * (spec["track_front"] if w[0] == "f" else spec["track_rear"])
            table[f"omega_{w}"] = np.maximum(speed - (side if w[1] == "l" else -side) * r,
                                             0.0) / spec["tyre_radius"]
    if "x" in sm and "y" in sm:
        table["x_pos"], table["y_pos"] = sm["x"], sm["y"]
        table["psi"] = heading(t, sm, speed, r if "yaw_rate" in sm else None, n)
    return table


class _QuasiStatic:
    """The quasi-static equations of ``model`` at one sample, mapped over many (see the module
    docstring): unknowns ``w`` (scaled), the sample's fixed values ``c`` and targets.

    States in ``fixed`` come from the log.  A wheel pair whose spins are both logged (in
    ``fixed``) gets one unknown, a common change of the pair's spins (``shift_front``,
    ``shift_rear``, weighed towards 0 by :data:`SHIFT_WEIGHT`), and one equation, the pair's
    summed spin equation: the logged slips near the grip limit (a launch, the skid-pad's exits)
    keep the guess on the measured branch of the tyre curve, and the shift removes the bias
    the smoothed noise of the wheel speeds would put on the longitudinal force.
    """

    def __init__(self, model: Model, n: int, fixed: tuple[str, ...] = FIXED,
                 accelerometers: tuple[str, ...] = ()):
        states = model.names("states")
        self.fixed, self.model = fixed, model
        algs = model.names("algebraics")
        self.acc = tuple(a for a in accelerometers if {"ax": "a_x", "ay": "a_y"}[a] in algs)
        self.unknown_x = [s for s in states if s not in fixed]
        self.priors = [s for s in ("delta_sw", "throttle") if s in self.unknown_x]
        self.shifts = [a for a in ("front", "rear") if all(
            f"omega_{a[0]}{side}" in fixed for side in "lr")]
        sx = {v.name: v.scale for v in model.states}
        self.scale = np.array([sx[s] for s in self.unknown_x] + [60.0] * len(self.shifts) +
                              [v.scale for v in model.algebraics])
        nw, nu_x, nf = len(self.scale), len(self.unknown_x) + len(self.shifts), len(fixed)
        w, c = ca.SX.sym("w", nw), ca.SX.sym("c", nf + 2 + len(self.acc) + len(self.priors))
        phys = w * self.scale
        val = dict(zip(self.unknown_x + [f"shift_{a}" for a in self.shifts],
                       ca.vertsplit(phys[:nu_x])))
        given = dict(zip(fixed, ca.vertsplit(c[:nf])))
        d_vx, d_r = c[nf], c[nf + 1]
        acc = dict(zip(self.acc, ca.vertsplit(c[nf + 2:nf + 2 + len(self.acc)])))
        meas = c[nf + 2 + len(self.acc):]
        for a in self.shifts:
            for side in "lr":
                given[f"omega_{a[0]}{side}"] = given[f"omega_{a[0]}{side}"] + val[f"shift_{a}"]
        # v_x from the measured speed (given as "v_x") and the unknown side-slip velocity
        spd, vy = given["v_x"], val.get("v_y", 0.0)
        given["v_x"] = ca.sqrt(ca.fmax(spd**2 - vy**2, 0.01 * spd**2 + 1e-6))
        x = ca.vertcat(*[val[s] if s in val else given.get(s, 0.0) for s in states])
        z = phys[nu_x:]
        u = ca.DM.zeros(len(model.controls))
        p = ca.SX.sym("p", len(model.parameters))
        xdot = model.f(x, u, z, p)
        spin = {s: (xdot[i] - x[i] * d_vx / ca.fmax(given["v_x"], 1.0)) / sx[s]
                for i, s in enumerate(states) if s.startswith("omega_")}
        zs = dict(zip(algs, ca.vertsplit(z)))
        rows = []
        for i, s in enumerate(states):
            if s == "v_x":       # the accelerometer measures the body acceleration itself
                rows.append(zs["a_x"] - acc["ax"] if "ax" in acc else xdot[i] - d_vx)
            elif s == "v_y" and "ay" in acc:
                rows.append(zs["a_y"] - acc["ay"])
            elif s == "psi_dot":
                rows.append(xdot[i] - d_r)
            elif s in spin and s in self.unknown_x:
                rows.append(spin[s])
            elif s in self.unknown_x and s not in ("delta_sw", "throttle"):
                rows.append(xdot[i] / sx[s])
        for a in self.shifts:
            rows.append(spin[f"omega_{a[0]}l"] + spin[f"omega_{a[0]}r"])
            rows.append(SHIFT_WEIGHT * val[f"shift_{a}"])
        if len(model.residuals):
            sres = np.array([r.scale for r in model.residuals])
            rows.append(NEWTON_WEIGHT * model.g(x, u, z, p) / sres)
        for k, s in enumerate(self.priors):
            rows.append(PRIOR_WEIGHT * (val[s] - meas[k]) / sx[s])
        res = ca.vertcat(*rows)
        self.f = ca.Function("quasi_static", [w, c, p], [res, ca.jacobian(res, w)]).map(n)
        self.nw, self.n_states = nw, nu_x
        self.states_of = ca.Function("x_of", [w, c, p], [x]).map(n)

    def columns(self, table: dict, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Start values ``W`` (scaled) and fixed values ``C`` at the samples ``idx``."""
        k = len(idx)
        W = np.array([np.asarray(table[n], float)[idx] if n in table else np.zeros(k)
                      for n in (*self.unknown_x, *(f"shift_{a}" for a in self.shifts),
                                *self.model.names("algebraics"))])
        W = W / self.scale[:, None]
        C = np.array([np.asarray(table[n], float)[idx] if n in table else np.zeros(k)
                      for n in self.fixed] +
                     [table["d_v_x"][idx], table["d_psi_dot"][idx]] +
                     [table[f"{a}_meas"][idx] for a in self.acc] +
                     [table[s][idx] for s in self.priors])
        return W, C


def quasi_static(model: Model, table: dict[str, np.ndarray], every: int,
                 p: np.ndarray | None = None, measured: tuple[str, ...] = ()
                 ) -> dict[str, np.ndarray]:
    """``table`` with the unknown states and the algebraics replaced by the model's
    quasi-static solution at every ``every``-th sample above :data:`CONSISTENT_SPEED`
    (its change of a logged value interpolated between, so that the log's fast content stays),
    ``v_x`` from the speed and that side-slip.  The states in
    ``measured`` (wheel spins a log has) keep their table values and drop their equations:
    near the grip limit a measured slip is a better guess than the steady one."""
    n_all = len(table["v_x"])
    idx = np.arange(0, n_all, every)
    if idx[-1] != n_all - 1:
        idx = np.append(idx, n_all - 1)
    fast = table["v_x"][idx] >= CONSISTENT_SPEED
    if not fast.any() or "v_y" not in model.names("states"):
        return table
    idx = idx[fast]
    qs = _QuasiStatic(model, len(idx), FIXED + tuple(measured),
                      tuple(a for a in ("ax", "ay") if f"{a}_meas" in table))
    p = model.parameter_values() if p is None else p
    P = np.repeat(np.asarray(p, float).reshape(-1, 1), len(idx), 1)
    W, C = qs.columns(table, idx)
    W = _levenberg_marquardt(qs, W, C, P, _box(model, qs))
    out = dict(table)
    X = np.array(qs.states_of(W, C, P))
    t_all = np.arange(n_all)
    keep = table["v_x"] >= CONSISTENT_SPEED
    for i, name in enumerate(model.names("states")):
        if not (name in qs.unknown_x or name == "v_x" or name.startswith("omega_")):
            continue
        if name in table:    # the solve's change, interpolated: the log's fast content kept
            new = table[name] + np.interp(t_all, idx, X[i] - table[name][idx])
        else:
            new = np.interp(t_all, idx, X[i])
        out[name] = np.where(keep, new, table.get(name, 0.0))
    nxu = qs.n_states
    for i, v in enumerate(model.algebraics):
        out[v.name] = np.where(keep, np.interp(t_all, idx, W[nxu + i] * v.scale),
                               table.get(v.name, 0.0))
    return out


def _box(model: Model, qs: _QuasiStatic) -> tuple[np.ndarray, np.ndarray]:
    """Scaled bounds of the unknowns (the states' and algebraics' declared bounds; ``v_y`` held
    within a side-slip of 0.3 rad)."""
    b = {v.name: (v.lb, v.ub) for v in (*model.states, *model.algebraics)}
    b.update({f"shift_{a}": (-np.inf, np.inf) for a in qs.shifts})
    names = (*qs.unknown_x, *(f"shift_{a}" for a in qs.shifts), *model.names("algebraics"))
    lo = np.array([b[n][0] for n in names]) / qs.scale
    hi = np.array([b[n][1] for n in names]) / qs.scale
    return lo, hi


def _levenberg_marquardt(qs: _QuasiStatic, W: np.ndarray, C: np.ndarray, P: np.ndarray,
                         box: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """Damped Gauss-Newton on every sample at once: a step is taken where it lowers that
    sample's cost (its damping then falls), else refused (its damping rises); the unknowns
    are kept inside ``box`` and the side-slip within 0.3 rad of the speed.  Stops after two
    iterations in which no sample's cost fell by more than 1e-8 of itself."""
    lo, hi = (np.broadcast_to(b[:, None], W.shape) for b in box)
    iy = qs.unknown_x.index("v_y") if "v_y" in qs.unknown_x else None
    speed = C[qs.fixed.index("v_x")]
    if iy is not None:
        lo, hi = lo.copy(), hi.copy()
        lo[iy] = np.maximum(lo[iy], -0.3 * speed / qs.scale[iy])
        hi[iy] = np.minimum(hi[iy], 0.3 * speed / qs.scale[iy])
    W = np.clip(W, lo, hi)
    lam = np.full(W.shape[1], 1e-2)
    r, J = _evaluate(qs, W, C, P)
    cost = np.sum(r**2, axis=0)
    still = 0
    for _ in range(LM_ITERATIONS):
        JtJ = np.einsum("kij,kil->kjl", J, J)
        diag = np.einsum("kjj->kj", JtJ)
        A = JtJ + (lam[:, None] * (diag + 1e-6))[:, :, None] * np.eye(qs.nw)
        b = np.einsum("kij,ik->kj", J, r)
        trial = np.clip(W - np.linalg.solve(A, b[..., None])[..., 0].T, lo, hi)
        r_t, J_t = _evaluate(qs, trial, C, P)
        c_t = np.sum(r_t**2, axis=0)
        better = c_t < cost
        gain = np.where(better, cost - c_t, 0.0)
        W = np.where(better, trial, W)
        r = np.where(better, r_t, r)
        J = np.where(better[:, None, None], J_t, J)
        cost = np.where(better, c_t, cost)
        lam = np.where(better, np.maximum(lam / 3.0, 1e-7), np.minimum(lam * 4.0, 1e7))
        still = still + 1 if np.all(gain <= 1e-8 * cost + 1e-16) else 0
        if still >= 2:           # two iterations in a row without a gain anywhere
            break
    return W


def _evaluate(qs: _QuasiStatic, W: np.ndarray, C: np.ndarray, P: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """The residuals (rows x samples) and Jacobians (samples x rows x unknowns) at ``W``."""
    r, J = qs.f(W, C, P)
    r = r.full()
    J = J.full().reshape(r.shape[0], W.shape[1], qs.nw).transpose(1, 0, 2)
    return r, J
