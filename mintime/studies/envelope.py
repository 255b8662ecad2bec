"""The car's GG-V envelope: the quasi-steady limit of combined ax / ay at each speed.

For a speed ``V`` and a direction ``theta`` of the (ax, ay) plane (0 forward, 90 deg left,
180 deg braking, 270 deg right; ISO 8855 body axes) one small NLP on the time-domain vehicle
model of :func:`vehicle.model.build_vehicle` (the model every event is solved with) finds the
largest acceleration ``rho`` with ``ax = rho cos(theta)``, ``ay = rho sin(theta)`` that the car
can hold in a *quasi-steady* state (the quasi-steady-state method of GG-V diagrams, Milliken &
Milliken, *Race Car Vehicle Dynamics*, ch. 9; the seed thesis' steady circle is ``ax = 0``):

- ``v_x = V``; driver inputs held (input rates zero);
- yaw balance and no change of the lateral velocity, ``psi_dot' = 0`` and ``v_y' = 0`` (thesis
  §4.8 eqs. 32-34), while the speed may change: ``ax = v_x'``, the rate of change of the
  longitudinal speed, and ``ay = psi_dot v_x``, the lateral acceleration of the CG.  (The CG's
  body-axis ``a_x = v_x' - psi_dot v_y`` differs by ``psi_dot v_y``, under 1 m/s^2; it is the
  channel ``a_x``.)  So ``ax = 0`` is exactly a steady circle at constant speed;
- every wheel spins up with the car, ``omega' = omega v_x' / v_x``, which keeps its slip ratio
  ``kappa = (omega R - v_l) / V`` constant as the speed grows (so the wheels' spin inertia costs
  drive force, as in the time-domain model); every other state's derivative is zero (relaxed
  slips, when modelled);
- Newton's law and every other algebraic equation of the model hold, and so do its path
  constraints (wheel loads >= 0, slips within the tyre file's range, motor speed);
- every wheel and both axles on the rising side of their tyre curves (:func:`stability`).

The unknowns are the states other than ``v_x``, the algebraics and ``rho``; speed, direction
and every vehicle value are parameters of one NLP built once (:class:`EnvelopeSolver`), so the
points are solved one after another, each from its neighbours' solutions (primal and dual) and
from straight running, keeping the best (the problem has local optima).  Everything here is
computed from the model: the envelope is synthetic, not measured.

Python: ``envelope(spec, speeds, directions) -> Envelope``; command line: ``mintime envelope``.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence, TextIO

import casadi as ca
import numpy as np
from matplotlib.figure import Figure

from mintime.arguments import ranged_arg
from ocp.errors import InputError, SolveError
from mintime.files import check_out_dir, write_atomically
from ocp import jit
from ocp.model import Model
from vehicle.context import G
from vehicle.model import build_vehicle
from vehicle.model import load as load_vehicle
from vehicle.parameters import VehicleSpec
from vehicle.symmetry import mirror

WHEELS = ("fl", "fr", "rl", "rr")
SPIN_STATES = tuple(f"omega_{w}" for w in WHEELS)   # they grow with the speed: omega' = omega v'/v
RHO_SCALE = 10.0          # m/s^2, typical size of the limit acceleration
OVERLAP_WEIGHT = 1e-2     # weight of the pedal overlap against rho / RHO_SCALE (unique pedals)
SPEED_MIN = 2.0           # m/s: below this the tyre slips are floored (tyres.py, V >= 1 m/s)
DIRECTIONS_MIN, DIRECTIONS_MAX = 4, 360
FILES = ("envelope.csv", "envelope.png", "envelope.json")
IPOPT = {"tol": 1e-9, "acceptable_tol": 1e-7, "max_iter": 300, "mu_strategy": "adaptive",
         "print_level": 0, "sb": "yes"}
NOTE = ("computed from mintime's vehicle model (quasi-steady limit points), not measured: "
        "synthetic data")


@dataclass
class Envelope:
    """The limit accelerations of one car, ``a_x[i, k]``, ``a_y[i, k]`` at ``speeds[i]`` in
    direction ``directions[k]``.

    Attributes
    ----------
    speeds : ndarray
        Speeds [m/s], shape (n_s,).
    directions : ndarray
        Directions [rad] in the (a_x, a_y) plane, 0 forward, pi/2 left, shape (n_d,).
    a_x, a_y : ndarray
        Limit accelerations [m/s^2], ``a_x = v_x'`` and ``a_y = psi_dot v_x`` (module
        docstring; the CG's body-axis ``a_x`` is the channel of that name), shape (n_s, n_d).
    channels : dict of ndarray
        Every model output, state and algebraic at each point (``delta_sw``, ``throttle``,
        ``f_brake_pedal``, ``beta``, ``f_z_fl``, ...), each of shape (n_s, n_d).
    iterations : ndarray
        IPOPT iterations per point (of the successful attempt), shape (n_s, n_d).
    cold : list of (speed [m/s], direction [deg])
        Points whose best optimum came from straight running, not from a neighbour.
    solve_time_s : float
        Wall time of all the solves [s].
    """

    speeds: np.ndarray
    directions: np.ndarray
    a_x: np.ndarray
    a_y: np.ndarray
    channels: dict[str, np.ndarray] = field(default_factory=dict)
    iterations: np.ndarray | None = None
    cold: list = field(default_factory=list)
    solve_time_s: float = 0.0

    def limit(self, direction_deg: float) -> np.ndarray:
        """Radius ``sqrt(a_x^2 + a_y^2)`` [m/s^2] per speed in the direction nearest to
        ``direction_deg`` (0 forward, 90 left, 180 braking, 270 right)."""
        k = int(np.argmin(np.abs(np.angle(np.exp(1j * (self.directions
                                                        - np.radians(direction_deg)))))))
        return np.hypot(self.a_x[:, k], self.a_y[:, k])

    def as_dict(self) -> dict:
        """Plain lists: ``speed_m_s``, ``direction_deg``, ``a_x_m_s2``, ``a_y_m_s2`` (rows per
        speed), ``iterations``, ``cold``, ``solve_time_s``, ``note``."""
        return {"speed_m_s": self.speeds.tolist(),
                "direction_deg": np.degrees(self.directions).tolist(),
                "a_x_m_s2": self.a_x.tolist(), "a_y_m_s2": self.a_y.tolist(),
                "iterations": None if self.iterations is None else self.iterations.tolist(),
                "cold": [list(p) for p in self.cold], "solve_time_s": self.solve_time_s,
                "note": NOTE}


def quasi_steady_equations(model: Model, x, z, p) -> ca.SX:
    """Residuals of the quasi-steady state (module docstring), each scaled to order one.

    ``x, z`` are the model's states and algebraics (``x`` holds ``v_x``), ``p`` its parameters,
    the controls are zero.  Returns ``g / scale`` of every algebraic equation, then
    ``f_i / scale_i`` of every state whose derivative depends on the states or algebraics
    (those of the driver inputs are their rates, zero by construction), except ``v_x``, and
    ``f_i - x_i v_x' / v_x`` for the wheel spins.
    """
    u = ca.DM.zeros(len(model.controls))
    xdot, res = model.f(x, u, z, p), model.g(x, u, z, p)
    i_vx = model.index("states", "v_x")
    eqs = [res[k] / c.scale for k, c in enumerate(model.residuals)]
    xs, zs = ca.SX.sym("x", len(model.states)), ca.SX.sym("z", len(model.algebraics))
    free = model.f(xs, u, zs, ca.SX.sym("p", len(model.parameters)))
    dependent = set(ca.jacobian(free, ca.vertcat(xs, zs)).sparsity().row())
    for i, var in enumerate(model.states):
        if i == i_vx or i not in dependent:
            continue
        target = x[i] * xdot[i_vx] / x[i_vx] if var.name in SPIN_STATES else 0.0
        eqs.append((xdot[i] - target) / var.scale)
    return ca.vertcat(*eqs)


def stability(model: Model) -> ca.Function:
    """Slopes that a held limit point needs non-positive, as a Function of ``x, z, p``.

    - ``d(omega_w')/d(omega_w)`` of each wheel [1/s].  The spin equation ``I omega' = T - F_x
      R`` (``vehicle/wheels.py``) has two equilibria for a drive or brake torque below the
      tyre's peak: on the rising side of ``F_x(kappa)`` it is stable (``-(R / I) dF_x/d(omega) <
      0``); past the peak the wheel spins up or locks (Pacejka 2012 §1.3).
    - ``d(F_y,axle)/d(v_y)`` of the front and the rear axle [N s/m] / 1000, the other states and
      the accelerations held: the axle's lateral force must grow with its side slip (ISO 8855:
      positive slip angle, negative force), i.e. the axle is on the rising side of its
      ``F_y(alpha)`` curve.  A steady turn reached from straight running by steering more ends
      where the limiting axle's force peaks (the fold of the steady-state curve, course notes
      ch.02); past it are drift states (rear slip angles past their peak, counter-steer), which
      a quasi-steady envelope does not count (they reach 6 % more a_y in body axes at 15 m/s).

    Without these the NLP finds spurious optima with a wheel or an axle past its peak.
    """
    xs, zs = ca.SX.sym("x", len(model.states)), ca.SX.sym("z", len(model.algebraics))
    ps = ca.SX.sym("p", len(model.parameters))
    u = ca.DM.zeros(len(model.controls))
    xdot = model.f(xs, u, zs, ps)
    rows = [ca.jacobian(xdot[i], xs[i]) for i in (model.index("states", w) for w in SPIN_STATES)]
    out = model.outputs(x=xs, u=u, z=zs, p=ps)
    v_y = xs[model.index("states", "v_y")]
    for axle in ("f", "r"):
        force = out[f"f_y_{axle}l"] + out[f"f_y_{axle}r"]
        rows.append(ca.jacobian(force, v_y) / 1000.0)
    return ca.Function("stability", [xs, zs, ps], [ca.vertcat(*rows)], ["x", "z", "p"],
                       ["slopes"])


class EnvelopeSolver:
    """The limit-point NLP of a vehicle model, built once (speed, direction and every vehicle
    value are its parameters).

    Parameters
    ----------
    spec : VehicleSpec
        The car; its ``[effects]`` switches fix the model's structure, its numeric values are
        only the default parameter values (:meth:`solve_envelope` takes others).
    ipopt : dict, optional
        IPOPT options on top of :data:`IPOPT`.
    compile : bool
        Compile the Hessian and Jacobian to machine code (``ocp.jit``: cached per model
        structure) if a compiler is there (:func:`ocp.jit.enabled`).  Off by default: the
        solves are only ~25 % faster (36 points: 4.1 against 5.6 s of CPU), and a first compile
        costs more than that (~15 s of CPU; 57 s on the loaded shared machine).
    """

    def __init__(self, spec: VehicleSpec, ipopt: dict | None = None,
                 compile: bool = False):
        self.spec = spec
        self.model = model = build_vehicle(steady_spec(spec), name="envelope")
        self.unknowns = [v for v in model.states if v.name != "v_x"] + list(model.algebraics)
        n = len(self.unknowns)
        w = ca.SX.sym("w", n + 1)                        # scaled unknowns and rho
        speed, theta = ca.SX.sym("speed"), ca.SX.sym("theta")
        p = ca.SX.sym("p", len(model.parameters))
        phys = dict(zip((v.name for v in self.unknowns),
                        ca.vertsplit(w[:n] * ca.DM([v.scale for v in self.unknowns]))))
        phys["v_x"] = speed
        x = ca.vertcat(*[phys[v] for v in model.names("states")])
        z = ca.vertcat(*[phys[v] for v in model.names("algebraics")])
        rho = w[n] * RHO_SCALE
        u = ca.DM.zeros(len(model.controls))
        cons = ca.vertcat(model.h(x, u, z, p) / ca.DM([c.scale for c in model.constraints]),
                          stability(model)(x, z, p))
        u = ca.DM.zeros(len(model.controls))
        vx_dot = model.f(x, u, z, p)[model.index("states", "v_x")]
        ray = ca.vertcat(vx_dot - rho * ca.cos(theta),
                         phys["a_y"] - rho * ca.sin(theta)) / RHO_SCALE
        eqs = ca.vertcat(quasi_steady_equations(model, x, z, p), ray)
        overlap = model.outputs(x=x, u=u, z=z, p=p)["pedal_overlap"]
        self.n_eq = eqs.numel()
        nlp = {"x": w, "p": ca.vertcat(speed, theta, p), "g": ca.densify(ca.vertcat(eqs, cons)),
               "f": -w[n] + OVERLAP_WEIGHT * overlap}
        opts = {"ipopt": {**IPOPT, **(ipopt or {})}, "print_time": False}
        self.solver = ca.nlpsol("envelope", "ipopt", nlp, opts)
        if compile and jit.enabled():
            derivatives = [self.solver.get_function(n) for n in ("nlp_hess_l", "nlp_jac_g")]
            hess, jac = jit.compiled_all(derivatives)
            self.solver = ca.nlpsol("envelope", "ipopt", nlp,
                                    {**opts, "hess_lag": hess, "jac_g": jac})
        self.lbg = np.concatenate([np.zeros(self.n_eq),
                                   [c.lb / c.scale for c in model.constraints],
                                   np.full(len(SPIN_STATES) + 2, -np.inf)])
        self.ubg = np.concatenate([np.zeros(self.n_eq),
                                   [c.ub / c.scale for c in model.constraints],
                                   np.zeros(len(SPIN_STATES) + 2)])
        self.lbw = np.array([v.lb / v.scale for v in self.unknowns] + [0.0])
        self.ubw = np.array([v.ub / v.scale for v in self.unknowns] + [np.inf])
        self.point = ca.Function("point", [w, speed, p], [x, z])

    def cold_start(self, speed: float, theta: float, values: dict) -> dict:
        """Straight running at ``speed`` with rolling wheels and a moderate acceleration in
        direction ``theta``: the first guess of a point without a solved neighbour."""
        start = {v.name: 0.0 for v in self.unknowns}
        radius = values["tyre_radius"]
        start.update({w: speed / radius for w in SPIN_STATES})
        start.update(throttle=0.3 if np.cos(theta) > 0 else 0.0,
                     f_brake_pedal=0.0 if np.cos(theta) > 0 else 200.0,
                     a_x=5.0 * np.cos(theta), a_y=5.0 * np.sin(theta),
                     psi_dot=5.0 * np.sin(theta) / speed, delta_sw=0.05 * np.sin(theta))
        w0 = np.array([start[v.name] / v.scale for v in self.unknowns] + [0.5])
        return {"x0": w0}

    def solve_point(self, speed: float, theta: float, pvec: np.ndarray,
                    start: dict) -> tuple[bool, dict]:
        """Solve one point from ``start`` (``x0`` and optionally ``lam_x0``, ``lam_g0``);
        return (success, the warm start of its neighbours with ``it``, the iterations)."""
        keys = ("x0", "lam_x0", "lam_g0")
        sol = self.solver(**{k: start[k] for k in keys if k in start},
                          p=np.concatenate([[speed, theta], pvec]), lbx=self.lbw, ubx=self.ubw,
                          lbg=self.lbg, ubg=self.ubg)
        stats = self.solver.stats()
        out = {"x0": np.array(sol["x"]).ravel(), "lam_x0": np.array(sol["lam_x"]).ravel(),
               "lam_g0": np.array(sol["lam_g"]).ravel(), "it": stats["iter_count"],
               "status": stats["return_status"]}
        return bool(stats["success"]), out

    def channels(self, w: np.ndarray, speed: float, pvec: np.ndarray) -> dict[str, float]:
        """Every state, algebraic and output of the model at a solved point, by name."""
        x, z = self.point(w, speed, pvec)
        u = ca.DM.zeros(len(self.model.controls))
        out = self.model.outputs(x=x, u=u, z=z, p=pvec)
        values = {n: float(out[n]) for n in self.model.outputs.name_out()}
        values["v_x_dot"] = float(self.model.f(x, u, z, pvec)[self.model.index("states", "v_x")])
        values.update(zip(self.model.names("states"), np.array(x).ravel().tolist()))
        values.update(zip(self.model.names("algebraics"), np.array(z).ravel().tolist()))
        return values

    def solve_envelope(self, speeds: Sequence[float], directions: int | Sequence[float] = 36,
                       spec: VehicleSpec | None = None) -> Envelope:
        """The envelope at ``speeds`` [m/s] for ``directions`` (a count, spread evenly from 0,
        or angles in rad) of the car ``spec`` (default the solver's own; it must have the same
        ``[effects]`` switches, i.e. the same model structure).

        The limit problem has local optima (a poorer one, e.g., with the car turning on the
        'wrong' steer).  Each point is solved from every neighbour available -- the previous
        direction at this speed, this direction at the previous speed (both primal and dual) and
        the mirror image of the solved point in the mirrored direction (primal) -- and from
        straight running, and the largest converged acceleration is kept.  (A neighbour alone
        can lead into a poorer optimum: at 15 m/s and 90 deg one with the inner rear wheel held
        at its peak slip by the brake against the throttle, 5 % below the steady circle.)
        """
        spec = spec or self.spec
        speeds, thetas = check_speeds(speeds, spec), check_directions(directions)
        pvec = parameter_vector(self.model, spec)
        n_s, n_d = len(speeds), len(thetas)
        a_x, a_y, its = np.zeros((n_s, n_d)), np.zeros((n_s, n_d)), np.zeros((n_s, n_d), int)
        chans: dict[str, np.ndarray] = {}
        cold, previous = [], [None] * n_d
        t0 = time.perf_counter()
        for i, v in enumerate(speeds):
            current: list[dict | None] = [None] * n_d
            for k, th in enumerate(thetas):
                starts = [previous[k], current[k - 1] if k else None,
                          self._mirrored(current, thetas, th)]
                best = self._solve_from(v, th, pvec, [s for s in starts if s], spec.values, cold)
                current[k] = best
                point = self.channels(best["x0"], v, pvec)
                a_x[i, k], a_y[i, k], its[i, k] = point["v_x_dot"], point["a_y"], best["it"]
                for name, value in point.items():
                    chans.setdefault(name, np.zeros((n_s, n_d)))[i, k] = value
            previous = current
        return Envelope(speeds, thetas, a_x, a_y, chans, its, cold, time.perf_counter() - t0)

    def _mirrored(self, solved: list, thetas: np.ndarray, theta: float) -> dict | None:
        """The mirror image (``vehicle.symmetry.mirror``: y -> -y) of the solved point whose
        direction is the mirror of ``theta`` (``-theta``), as a primal start; None if there is
        none among ``solved``."""
        gap = np.abs(np.angle(np.exp(1j * (thetas + theta))))
        k = int(np.argmin(gap))
        if gap[k] > 1e-9 or solved[k] is None:
            return None
        names = [v.name for v in self.unknowns]
        w = solved[k]["x0"]
        image = np.empty_like(w)
        for j, name in enumerate(names):
            other, sign = mirror(name)
            image[j] = sign * w[names.index(other)] if other in names else w[j]
        image[-1] = w[-1]
        return {"x0": image}

    def _solve_from(self, v: float, th: float, pvec: np.ndarray, starts: list, values: dict,
                    cold: list) -> dict:
        """The best converged point from the ``starts`` and from straight running (recorded in
        ``cold`` when that one is the best though neighbours were there); SolveError if none
        converges.  (Straight running is tried even when two neighbours agree: at 30 m/s and
        120 deg both led to an optimum 6 % below the one straight running finds.)"""
        best, status, from_cold = None, "no attempt", False
        for n, start in enumerate(starts + [self.cold_start(v, th, values)]):
            ok, out = self.solve_point(v, th, pvec, start)
            if ok and (best is None or out["x0"][-1] > best["x0"][-1] + 1e-9):
                best, from_cold = out, n == len(starts)
            status = status if ok else out["status"]
        if best is None:
            raise SolveError(
                f"envelope point at {v:g} m/s, direction {np.degrees(th):.1f} deg: IPOPT did "
                f"not converge ({status}) from its neighbours nor from straight running. Hint: "
                "check the vehicle file for an implausible value, or leave this speed out of "
                "--speeds.")
        if from_cold and starts:
            cold.append((float(v), float(np.degrees(th))))
        return best


def steady_spec(spec: VehicleSpec) -> VehicleSpec:
    """``spec`` with ``[effects] tyre_relaxation`` off: in a quasi-steady state the relaxed
    slips equal the kinematic ones (Pacejka 2012 ch. 7: the lag only delays them), so the
    envelope is that of the car without the lag, and the slopes of :func:`stability` need the
    slips as functions of the velocities (the relaxed slips are states)."""
    return spec.with_values(tyre_relaxation=False) if spec.values.get("tyre_relaxation") \
        else spec


def parameter_vector(model: Model, spec: VehicleSpec) -> np.ndarray:
    """The model's parameter vector with the values of ``spec`` (the same structure)."""
    built = build_vehicle(steady_spec(spec), name="values")
    if built.names("parameters") != model.names("parameters") or \
            built.names("algebraics") != model.names("algebraics"):
        raise InputError("the vehicle given to the envelope solver switches other [effects] "
                         "than the one it was built for; build an EnvelopeSolver for it")
    return built.parameter_values()


def check_speeds(speeds: Sequence[float], spec: VehicleSpec) -> np.ndarray:
    """Speeds as an array; InputError unless each is in [SPEED_MIN, 0.95 speed_max]."""
    values = np.atleast_1d(np.asarray(speeds, dtype=float))
    top = 0.95 * spec["speed_max"]
    bad = [s for s in values if not SPEED_MIN <= s <= top]
    if values.size == 0 or bad:
        shown = f"{bad[0]:g}" if bad else "none"
        raise InputError(f"--speeds: {shown} is no speed for the envelope; "
                         f"give speeds from {SPEED_MIN:g} to {top:g} m/s (0.95 of the vehicle's "
                         "chassis.speed_max)")
    return values


def check_directions(directions: int | Sequence[float]) -> np.ndarray:
    """Directions [rad]: ``N`` spread evenly from 0 (forward), or given angles."""
    if np.ndim(directions) == 0:
        n = int(directions)
        if n != directions or not DIRECTIONS_MIN <= n <= DIRECTIONS_MAX:
            raise InputError(f"--directions {directions!r}: give an integer from "
                             f"{DIRECTIONS_MIN} to {DIRECTIONS_MAX} (directions in the a_x-a_y "
                             "plane)")
        return 2 * np.pi * np.arange(n) / n
    return np.asarray(directions, dtype=float)


def envelope(spec: VehicleSpec, speeds: Sequence[float] = (10.0, 15.0, 20.0, 25.0, 30.0),
             directions: int | Sequence[float] = 36, ipopt: dict | None = None,
             compile: bool = False) -> Envelope:
    """The GG-V envelope of the car ``spec``: quasi-steady limit accelerations per speed and
    direction (module docstring).

    Parameters
    ----------
    spec : VehicleSpec
        The car (:func:`vehicle.model.load`, ``spec.with_values(...)`` for a setup).
    speeds : sequence of float
        Speeds [m/s], each from :data:`SPEED_MIN` to 0.95 of ``chassis.speed_max``.
    directions : int or sequence of float
        Number of directions spread evenly from 0 (forward; 90 deg left, 180 braking, 270
        right), from 4 to 360, or the angles [rad].
    ipopt : dict, optional
        IPOPT options on top of :data:`IPOPT`.
    compile : bool
        Compile the derivatives (see :class:`EnvelopeSolver`; default off).

    Returns
    -------
    Envelope
        ``a_x``, ``a_y`` [m/s^2] of shape (speeds, directions), every channel at each point.

    Raises
    ------
    InputError
        A speed or the number of directions out of range.
    SolveError
        A point did not converge, neither from its neighbours nor from straight running.

    Examples
    --------
    >>> env = envelope(load(), speeds=[15.0], directions=8)        # doctest: +SKIP
    >>> env.limit(90.0) / 9.81     # lateral limit at 15 m/s in g  # doctest: +SKIP
    """
    check_speeds(speeds, spec), check_directions(directions)
    return EnvelopeSolver(spec, ipopt, compile).solve_envelope(speeds, directions)


# ------------------------------------------------------------------------------- output
def write_csv(env: Envelope, path: Path) -> None:
    """``envelope.csv``: one row per point, ``speed [m/s], direction [deg], ax [m/s^2], ay
    [m/s^2]`` (ax = dv_x/dt, ay = psi_dot v_x, module docstring), then the same in g and the
    CG's body-axis ``a_x [m/s^2]``, the driver's inputs and the side-slip angle; a first
    comment line says the data are synthetic."""
    with open(path, "w", newline="") as fh:
        fh.write(f"# {NOTE}\n")
        out = csv.writer(fh)
        out.writerow(["speed [m/s]", "direction [deg]", "ax [m/s^2]", "ay [m/s^2]", "ax [g]",
                      "ay [g]", "a_x_cg [m/s^2]", "delta_sw [rad]", "throttle [-]",
                      "f_brake_pedal [N]", "beta [rad]", "iterations"])
        for i, v in enumerate(env.speeds):
            for k, th in enumerate(env.directions):
                c = {n: env.channels[n][i, k] for n in
                     ("a_x", "delta_sw", "throttle", "f_brake_pedal", "beta")}
                out.writerow([f"{v:.6g}", f"{np.degrees(th):.6g}", f"{env.a_x[i, k]:.6g}",
                              f"{env.a_y[i, k]:.6g}", f"{env.a_x[i, k] / G:.6g}",
                              f"{env.a_y[i, k] / G:.6g}", f"{c['a_x']:.6g}",
                              f"{c['delta_sw']:.6g}", f"{c['throttle']:.6g}",
                              f"{c['f_brake_pedal']:.6g}", f"{c['beta']:.6g}",
                              int(env.iterations[i, k])])


def plot(envelopes: dict[str, Envelope], path: Path | None = None, title: str = "",
         fig: Figure | None = None) -> Figure:
    """GG-V slices: ax against ay [g] per speed, one closed curve per speed and car.

    ``envelopes`` maps a label to an :class:`Envelope` (several are overlaid: solid, dashed,
    dotted, ...); written to ``path`` if given.  Returns the figure.
    """
    fig = fig or Figure(figsize=(7, 6), layout="constrained")
    ax = fig.add_subplot()
    styles = ("-", "--", ":", "-.")
    speeds = np.unique(np.concatenate([e.speeds for e in envelopes.values()]))
    colours = {v: c for v, c in zip(speeds, _colours(len(speeds)))}
    for n, (label, env) in enumerate(envelopes.items()):
        for i, v in enumerate(env.speeds):
            loop = np.r_[np.arange(len(env.directions)), 0]
            ax.plot(env.a_y[i, loop] / G, env.a_x[i, loop] / G, styles[n % len(styles)],
                    color=colours[v], lw=1.4,
                    label=f"{label + ', ' if len(envelopes) > 1 else ''}{v * 3.6:.0f} km/h")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.axvline(0.0, color="0.5", lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("ay [g]  (left +)")
    ax.set_ylabel("ax = dv_x/dt [g]")
    ax.set_title(title or "GG-V envelope (quasi-steady limits, model output: synthetic)")
    ax.legend(fontsize=7, ncol=2 if len(envelopes) > 1 else 1, loc="center")
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def _colours(n: int) -> list:
    from matplotlib import colormaps
    cmap = colormaps["viridis"]
    return [cmap(x) for x in np.linspace(0.0, 0.9, n)]


def summary(env: Envelope, spec: VehicleSpec) -> dict:
    """``envelope.json``: the car, the limits per speed [m/s^2 and g], iterations, timing."""
    left, right = env.limit(90.0), env.limit(270.0)
    limits = {f"{v:g}": {"max_ax_m_s2": float(env.a_x[i].max()),
                         "max_braking_m_s2": float(-env.a_x[i].min()),
                         "ay_at_ax0_left_m_s2": float(left[i]),
                         "ay_at_ax0_right_m_s2": float(right[i]),
                         "max_ay_left_m_s2": float(env.a_y[i].max()),
                         "max_ay_right_m_s2": float(-env.a_y[i].min())}
              for i, v in enumerate(env.speeds)}
    return {"note": NOTE, "vehicle_file": str(spec.path), "vehicle_sha256": spec.sha256,
            "compliance": bool(spec.values.get("compliance", False)),
            "speeds_m_s": env.speeds.tolist(), "directions": len(env.directions),
            "limits_by_speed": limits, "iterations_total": int(env.iterations.sum()),
            "points_best_from_straight_running": [list(p) for p in env.cold],
            "solve_time_s": env.solve_time_s}


def write(env: Envelope, spec: VehicleSpec, out_dir: Path) -> dict:
    """``envelope.csv``, ``envelope.png`` and ``envelope.json`` into ``out_dir``, atomically
    (``mintime.files.write_atomically``: all or nothing)."""

    def fill(tmp: Path) -> dict:
        info = summary(env, spec)
        write_csv(env, tmp / "envelope.csv")
        plot({spec.path.stem if spec.path else "car": env}, tmp / "envelope.png")
        (tmp / "envelope.json").write_text(json.dumps(info, indent=2) + "\n")
        return info
    return write_atomically(out_dir, fill, files=FILES)


# ------------------------------------------------------------------------ command line
def speeds_arg(text: str) -> np.ndarray:
    """argparse type of ``--speeds``: ``START:STOP:COUNT`` (evenly spaced, both ends
    included, as ``mintime sweep``'s ranges), a list ``10,15,22`` or one speed [m/s]."""
    try:
        if ":" in text:
            start, stop, count = text.split(":")
            n = int(count)
            if n < 1 or n > 100:
                raise ValueError
            values = np.linspace(float(start), float(stop), n)
        else:
            values = np.array([float(t) for t in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be START:STOP:COUNT (e.g. 10:30:5, COUNT 1..100 speeds from 10 to 30 m/s), "
            f"a list 10,15,22 or one speed in m/s, got {text!r}") from None
    if not np.all(np.isfinite(values)):
        raise argparse.ArgumentTypeError(f"speeds must be finite numbers in m/s, got {text!r}")
    return values


# argparse type of ``--directions``: an integer in [4, 360]
directions_arg = ranged_arg(int, DIRECTIONS_MIN, DIRECTIONS_MAX, "directions in the ax-ay plane")


def add_command(sub) -> None:
    """The ``mintime envelope`` subparser."""
    env = sub.add_parser(
        "envelope", help="the car's GG-V envelope (quasi-steady ax/ay limits per speed)",
        description="For each speed, the quasi-steady limit of combined longitudinal and "
                    "lateral acceleration in every direction of the ax-ay plane (one small NLP "
                    "per point on the vehicle model); CSV, plot and JSON summary.")
    env.add_argument("--vehicle", metavar="FILE", type=Path, default=None,
                     help="vehicle TOML file (default: the shipped default car)")
    env.add_argument("--speeds", metavar="START:STOP:COUNT", type=speeds_arg,
                     default=np.linspace(10.0, 30.0, 5),
                     help="speeds in m/s: START:STOP:COUNT, a list 10,15,22 or one speed "
                          "(default 10:30:5)")
    env.add_argument("--directions", metavar="N", type=directions_arg, default=24,
                     help=f"directions in the ax-ay plane, {DIRECTIONS_MIN}..{DIRECTIONS_MAX} "
                          "(default 24, every 15 deg)")
    env.add_argument("--compliant", action="store_true",
                     help="elastic suspension links and steering shaft ([effects] compliance)")
    env.add_argument("--out", metavar="DIR", type=Path, default=None,
                     help="results directory (default: results/envelope/); replaced as a whole")


def format_table(env: Envelope, out_dir: Path) -> str:
    """The limits per speed in g (``ay, ax=0``: the directions nearest 90 and 270 deg, the
    steady-circle limits when the directions include them), the solver's effort, the files."""
    left, right = env.limit(90.0) / G, env.limit(270.0) / G
    lines = ["  speed [km/h]  max ax [g]  max braking [g]  ay, ax=0 left [g]  right [g]"
             "  max |ay| [g]"]
    for i, v in enumerate(env.speeds):
        lines.append(f"  {v * 3.6:>12.1f} {env.a_x[i].max() / G:>11.3f} "
                     f"{-env.a_x[i].min() / G:>16.3f} {left[i]:>18.3f} {right[i]:>10.3f} "
                     f"{np.abs(env.a_y[i]).max() / G:>13.3f}")
    n = env.a_x.size
    lines += [f"  solver: {n} points, {int(env.iterations.sum())} IPOPT iterations, "
              f"{env.solve_time_s:.1f} s",
              f"  {NOTE}", f"  results: {out_dir}/"]
    return "\n".join(lines)


def run(args: argparse.Namespace, stdout: TextIO, stderr: TextIO) -> int:
    """``mintime envelope``: load, check the output directory, solve every point, write."""
    spec = load_vehicle(args.vehicle)
    if args.compliant:
        spec = spec.with_values(compliance=True)
    out_dir = args.out if args.out is not None else Path("results") / "envelope"
    check_out_dir(out_dir, FILES)
    check_speeds(args.speeds, spec)
    print(f"mintime envelope  (vehicle: {spec.path})", file=stdout)
    env = envelope(spec, args.speeds, args.directions)
    write(env, spec, out_dir)
    print(format_table(env, out_dir), file=stdout)
    return 0
