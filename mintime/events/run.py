"""One event for one car: build the problem, solve it, check it converged, report its timing.

This is the glue between the vehicle model (``vehicle``), the event (``tracks``) and the optimal
control machinery (``ocp``); the three do not know each other.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ocp.errors import InputError, SolveError
from mintime.events.guess import mirrored, speed_profile
from ocp.model import Model
from ocp.solution import Solution
from ocp.solve import FALLBACK_IPOPT, FALLBACK_NAME, Solver
from ocp.transcription import Problem, Transcription
from tracks.events import Event
from vehicle.context import G
from vehicle.model import build_spatial
from vehicle.parameters import VehicleSpec
from vehicle.symmetry import mirror

# Default intervals of the two events: the time changes by < 0.1 % from N to 2N (tests).  At
# :data:`DEGREE` 2 the skid-pad 60 -> 120: 0.018 % (the whole run 0.084 %), the acceleration
# 20 -> 40: 0.011 % (2026-12-17; at degree 3 0.067 % and 0.015 %).
DEFAULT_INTERVALS = {"skidpad": 60, "acceleration": 20}
# m per mesh interval on other tracks, chosen by convergence (issue 10): doubling the mesh from
# this spacing changes the lap time by < 0.1 % with a margin of 2 or more (bench/bench_mesh.py,
# degree 2: FSG 154 -> 308 intervals 0.025 %, the R 4.5 m hairpin test track 93 -> 186 0.012 %;
# at degree 3 0.033 % and 0.030 %, TUM's handling track and berlin_2018 3 m -> 1 m 0.015 % and
# 0.0002 %); the old 1 m cost 2-3 x more.
DEFAULT_SPACING = 2.0
# Collocation degree (Radau IIA, order 2 d - 1) of the events.  The optimum is not smooth (piece-
# wise constant input rates, pedals switching, curvature jumping at the skid-pad's and tracks'
# breakpoints), so a higher order buys no accuracy per collocation point there (the h-method
# argument: Betts, *Practical Methods for Optimal Control*, 2nd ed., ch. 4.7): at the default
# meshes degree 2 is as close to the converged time as degree 3 (skid-pad score 0.05 % against
# 0.09 % from its 240-interval value, FSG lap 17.1949 against 17.2035 s with 17.1993 at twice
# the mesh) and each iteration costs half (its interval blocks are two thirds the size): skid-pad
# 1.29 against 2.18 s, acceleration 0.36 against 0.68 s, FSG 2.85 against 5.55 s in one phase of
# the host (2026-12-17).  Degree 1 (implicit Euler) is 0.2-0.3 % off at twice the mesh.
DEGREE = 2
# Regularisation of the driver's input rates [s]: w * mean((rate / scale)^2) is added to the
# elapsed time.  Small enough to change the time by < 0.01 % (checked in tests), large enough to
# remove the chattering of inputs that do not affect the time (e.g. braking while off throttle).
RATE_WEIGHTS = {"delta_sw_rate": 1e-3, "throttle_rate": 1e-3, "f_brake_pedal_rate": 1e-3}

# Weight [s] of the mean pedal overlap (throttle x brake force / its maximum): a driver does not
# press both; without it the optimum is not unique where braking with throttle costs no time.
OVERLAP_WEIGHT = 1e-2

# Relative difference of mirror-image timed laps (skid-pad right and left) above which the
# solve is repeated from the faster lap's mirror image.  The default car: 0.09 % at the default
# mesh, 0.7 % at 30 intervals (discretisation); a poor local optimum: several %.
MIRROR_TOL = 1e-2

# Friction coefficient of the first guess's point mass, scaled by the tyre file's friction
# scalings (the shipped tyre peaks near 1.4 with the default car's loads).
GUESS_MU = 1.4

# The nominal car of the graded mesh (:func:`mesh_density`): an FS car's grip [-] and top speed
# [m/s]; its speed floor [m/s] keeps a standing start's density finite (the first metres are
# graded apart).
MESH_MU, MESH_V_MAX, MESH_V_MIN = 1.4, 30.0, 3.0


@dataclass
class RunResult:
    """A converged solution with its timing."""

    event: Event
    spec: VehicleSpec
    solution: Solution
    lap_times: dict[str, float]
    elapsed_time: float
    timings: dict[str, float] = field(default_factory=dict)
    untimed_weight: float = 1.0


def default_intervals(event: Event) -> int:
    """Mesh intervals when the user gives none: the event's own figure, else one interval per
    :data:`DEFAULT_SPACING` metres (at least 50)."""
    return DEFAULT_INTERVALS.get(event.name) or max(50, int(event.line.length / DEFAULT_SPACING))


def mesh_density(event: Event, s: np.ndarray) -> np.ndarray:
    """Relative node density of the mesh at ``s`` [m]: ``(v_max / v(s))^q`` with ``q`` the
    event's ``mesh_grading`` and ``v`` the point-mass speed profile (:mod:`mintime.events.guess`)
    of a
    nominal car (:data:`MESH_MU`, :data:`MESH_V_MAX`; not the car being solved, so that every
    case of a sweep shares one mesh) on the curvature smoothed over 1.5 m, at least
    :data:`MESH_V_MIN`."""
    if event.mesh_grading == 0.0:
        return np.ones_like(s)
    line = event.line
    grid = np.linspace(0.0, line.length, 4001)
    kappa = _smooth(grid, line.curvature(grid), 1.5, line.closed)
    v0 = 0.0 if event.start == "standing" else event.v_start
    v = speed_profile(grid, kappa, MESH_MU, v0, MESH_V_MAX, line.closed)
    return np.interp(s, grid, (MESH_V_MAX / np.maximum(v, MESH_V_MIN)) ** event.mesh_grading)


def _graded(a: float, b: float, n: int, cum: Callable) -> np.ndarray:
    """``n`` intervals on [a, b] with equal shares of the density integral ``cum`` (nodes a to
    b, b excluded)."""
    grid = np.linspace(a, b, 64 * n + 1)
    c = cum(grid)
    return np.interp(np.linspace(c[0], c[-1], n + 1)[:-1], c, grid)


def make_mesh(event: Event, intervals: int) -> np.ndarray:
    """Mesh of about ``intervals`` intervals with nodes on every breakpoint of the event, spaced
    by :func:`mesh_density` (evenly in ``s`` unless the event grades its mesh).

    For a standing start the first 5 m are graded geometrically from 2 mm, where the speed grows
    like sqrt(s) and the time integrand 1/v is singular.
    """
    if intervals < 10:
        raise InputError(f"--intervals {intervals} is too few; use at least 10")
    length = event.line.length
    knots = sorted({0.0, length, *[b for b in event.breakpoints if 0.0 < b < length]})
    fine = np.linspace(0.0, length, 8001)
    dens = mesh_density(event, fine)
    total = np.concatenate([[0.0], np.cumsum((dens[1:] + dens[:-1]) / 2 * np.diff(fine))])

    def cum(x):
        return np.interp(x, fine, total)
    pieces = []
    for a, b in zip(knots[:-1], knots[1:]):
        n = max(1, int(round(intervals * (cum(b) - cum(a)) / total[-1])))
        pieces.append(_graded(a, b, n, cum))
    mesh = np.concatenate(pieces + [[length]])
    if event.start == "standing":
        head = min(5.0, mesh[-1] / 4)
        graded = np.geomspace(2e-3, head, 12)
        kept = [k for k in knots if 0.0 < k <= head * 1.05]     # breakpoints stay nodes
        graded = graded[[min(abs(g - k) for k in kept) > 0.2 * g if kept else True
                         for g in graded]]
        mesh = np.unique(np.concatenate([[0.0], graded, kept, mesh[mesh > head * 1.05]]))
    return mesh


def _bounds(event: Event, width: float) -> dict:
    """Track limits as bounds on the lateral offset ``n`` (less half the car's width)."""
    line, half = event.line, width / 2

    def lo(s):
        return -(line.width_right(s) - half)

    def hi(s):
        return line.width_left(s) - half
    test = np.linspace(0, line.length, 2001)
    if np.any(hi(test) <= lo(test)):
        raise InputError(f"event {event.name!r}: the track is narrower than the car "
                         f"({width:.2f} m) somewhere; check the track widths")
    return {"n": (lo, hi)}


def _smooth(s: np.ndarray, values: np.ndarray, width: float, closed: bool) -> np.ndarray:
    """Gaussian moving average of ``values`` on the uniform grid ``s`` (std ``width`` [m])."""
    ds = s[1] - s[0]
    half = int(np.ceil(3 * width / ds))
    kernel = np.exp(-0.5 * (np.arange(-half, half + 1) * ds / width) ** 2)
    kernel /= kernel.sum()
    mode = "wrap" if closed else "edge"
    padded = np.pad(values, half, mode=mode)
    return np.convolve(padded, kernel, mode="valid")


def initial_guess(event: Event, spec: VehicleSpec, mu: float):
    """Initial guess from the point-mass speed profile (see :mod:`mintime.events.guess`).

    The curvature is smoothed over a few metres first, and the heading and lateral offset that
    follow from driving the smoothed curvature are integrated, so the guess nearly satisfies the
    kinematics even where the reference line's curvature jumps.
    """
    line = event.line
    s = np.linspace(0.0, line.length, 4001)
    kappa = line.curvature(s)
    k_s = _smooth(s, kappa, 1.5, line.closed)
    v0 = 0.0 if event.start == "standing" else None
    v = speed_profile(s, k_s, mu, v0, 0.9 * spec["speed_max"], line.closed, _drive(spec, mu))
    v = _smooth(s, np.maximum(v, 0.3), 1.0, line.closed)
    ds = s[1] - s[0]
    t = np.concatenate([[0.0], np.cumsum(ds * 2 / (v[1:] + v[:-1]))])
    xi = np.concatenate([[0.0], np.cumsum((k_s - kappa)[1:] * ds)])
    n = np.concatenate([[0.0], np.cumsum(xi[1:] * ds)])
    if line.closed:
        xi, n = _periodic(s, xi), _periodic(s, n)
    a_x = np.gradient(v**2 / 2, s)
    steer = spec["wheelbase"] * k_s * spec["steering_arm"] / spec["c_factor"]
    table = {"v_x": v, "psi_dot": v * k_s, "t": t, "xi": xi, "n": n, "a_y": v**2 * k_s,
             "a_x": a_x, "delta_sw": steer, "throttle": np.clip(a_x / 8.0, 0.05, 1.0),
             "f_brake_pedal": np.clip(-a_x * 40, 0, None)}
    table.update({f"omega_{w}": v / spec["tyre_radius"] for w in ("fl", "fr", "rl", "rr")})

    def guess(x):
        return {k: np.interp(x, s, val) for k, val in table.items()}
    return guess


def _periodic(s: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` less the linear drift that makes them end where they start (a closed lap).

    The heading and offset integrated from the smoothed curvature drift over a lap (FSG: n ends
    0.55 m from where it started), so the guess broke the periodicity constraints; IPOPT then
    began far from feasible in the slowest corner and on FSG at 103 intervals lost itself there
    (Infeasible_Problem_Detected after 389 iterations; with the drift removed 55 iterations,
    issue 10).  The drift is spread evenly: the slope it adds (FSG: 0.002 rad) is negligible.
    """
    return values - (values[-1] - values[0]) * (s - s[0]) / (s[-1] - s[0])


def _drive(spec: VehicleSpec, mu: float):
    """Forward acceleration the powertrain allows at speed v: traction, torque, power [m/s^2]."""
    m, L, a, h = spec["mass"], spec["wheelbase"], spec["cg_to_front_axle"], spec["cg_height"]
    traction = mu * G * a / (L - mu * h)          # course notes ch.04 eq. 10 (RWD)
    gear = spec["gear_ratio"] * spec["drivetrain_efficiency"]
    torque = spec["motor_torque_max"] * gear / spec["tyre_radius"] / m
    power = spec["electric_power_limit"] * spec["motor_efficiency"] * \
        spec["drivetrain_efficiency"] / m
    return lambda v: min(traction, torque, power / max(v, 0.1))


def timed_weight(event: Event, untimed_weight: float):
    """Objective weight per interval: 1 inside the event's timed segments, ``untimed_weight``
    elsewhere (interval midpoints; the segments' ends are mesh nodes, see :func:`make_mesh`)."""
    return lambda s: np.where(event.timed_mask(s), 1.0, untimed_weight)


def make_problem(event: Event, spec: VehicleSpec, model: Model, intervals: int,
                 untimed_weight: float = 1.0, degree: int = DEGREE) -> Problem:
    """The minimum-time problem of ``event`` for the car ``spec``.

    The objective is the elapsed time of the whole run with the time outside the timed segments
    weighted by ``untimed_weight`` (0 < w <= 1): 1 minimises the whole run, whose timed laps are
    then near steady state; a small weight minimises the event's score itself, the untimed
    parts becoming the run-up to the timed ones.
    """
    if not 0.0 < untimed_weight <= 1.0:
        raise InputError(f"untimed weight {untimed_weight!r} is out of range; give a number in "
                         "(0, 1]: 1 for the whole run, about 0.02 for the score alone")
    line = event.line
    if event.start == "standing":
        initial = {k: 0.0 for k in ("v_x", "v_y", "psi_dot", "n", "xi", "t", "f_brake_pedal",
                                    "omega_fl", "omega_fr", "omega_rl", "omega_rr")}
        periodic = ()
    else:
        initial = {"t": 0.0}
        periodic = tuple(v.name for v in model.states if v.name != "t")
    return Problem(
        model=model, mesh=make_mesh(event, intervals),
        stage={"kappa": lambda s: line.curvature(s - 1e-7)},   # interval's own side of a jump
        bounds=_bounds(event, spec["width"]), initial=initial, periodic=periodic,
        regularisation=dict(RATE_WEIGHTS), lagrange={"pedal_overlap": OVERLAP_WEIGHT},
        guess=initial_guess(event, spec, GUESS_MU * min(spec["lambda_mu_x"], spec["lambda_mu_y"])),
        objective_weight=None if untimed_weight == 1.0 else timed_weight(event, untimed_weight),
        degree=degree,
    )


def lap_times(event: Event, sol: Solution) -> dict[str, float]:
    """Elapsed time of every timed segment [s]."""
    return {seg.name: sol.elapsed(seg.s_start, seg.s_end) for seg in event.timed}


def score(event: Event, laps: dict[str, float]) -> float:
    """The event's result: mean (skid-pad) or sum of the timed segments [s]."""
    values = list(laps.values())
    return float(np.mean(values)) if event.score == "mean" else float(np.sum(values))


def guess_from(sol: Solution):
    """Initial guess interpolated from an earlier solution of the same event (variables it does
    not have, e.g. the compliance algebraics of a rigid solution, start at zero)."""
    def guess(x):
        return {k: np.interp(x, sol.s, v) for k, v in sol.channels.items()}
    return guess


def mirror_check(event: Event, problem: Problem, solver: Solver, sol: Solution) -> Solution:
    """For an event with mirror-image timed segments (the skid-pad's right and left laps): if
    their times differ by more than :data:`MIRROR_TOL`, solve again from the faster one's
    mirror image on the slower one's stretch and keep the better optimum.

    The car is left-right symmetric, so the two laps can only differ through what comes after
    them (the crossover, the exit): a larger difference means IPOPT stopped in a poorer local
    optimum on one side (seen on low-grip cars).  ``stats['mirror']`` records what was done.
    """
    a, b, run_up = event.mirror
    seg = {s.name: s for s in event.timed}
    laps = lap_times(event, sol)
    gap = (laps[b] - laps[a]) / min(laps[a], laps[b])
    sol.stats["mirror"] = {"asymmetry": gap, "resolved": False}
    if abs(gap) <= MIRROR_TOL:
        return sol
    src, dst = (seg[a], seg[b]) if gap > 0 else (seg[b], seg[a])
    problem.guess = mirrored(sol, src, dst, run_up, mirror)
    again = solver.solve()
    iterations = sol.stats["iterations"] + again.stats["iterations"]
    best = again if again.stats["success"] and \
        again.stats["objective"] < sol.stats["objective"] else sol
    best.stats["mirror"] = {"asymmetry": gap, "resolved": True, "improved": best is again,
                            "iterations_first": sol.stats["iterations"]}
    best.stats["solve_time_s"] = sol.stats["solve_time_s"] + again.stats["solve_time_s"]
    best.stats["iterations"] = iterations
    return best


# Wall-clock limit of one IPOPT solve [s] (``--max-time``): the default events take seconds and
# a 2.3 km track about a minute alone on 2 cores, but several times that on a loaded machine
# (FSG at 260 intervals: 237 s at load 12); past 10 minutes a solve is not worth waiting for.
MAX_TIME_S = 600.0

# The NLP solvers of --solver and their names in messages (ocp.solve.Solver).
SOLVERS = {"ipopt": "IPOPT", "fatrop": "fatrop"}

# IPOPT statuses after which the fallback strategy is not tried: out of time, or stopped.
NO_RETRY = ("Maximum_WallTime_Exceeded", "Maximum_CpuTime_Exceeded", "User_Requested_Stop")


def _fallback(solver: Solver, sol: Solution) -> Solution:
    """Solve again from the first guess with :data:`ocp.solve.FALLBACK_IPOPT` after a first
    attempt that did not converge; ``stats['fallback']`` records both attempts."""
    first = {"status": sol.stats["status"], "iterations": sol.stats["iterations"],
             "solve_time_s": sol.stats["solve_time_s"]}
    again = solver.with_options(FALLBACK_IPOPT)
    second = again.solve()
    second.stats["fallback"] = {"first": first, "options": dict(FALLBACK_IPOPT),
                                "build_time_s": again.build_time_s,
                                "success": second.stats["success"]}
    second.stats["solve_time_s"] += first["solve_time_s"]
    second.stats["iterations"] += first["iterations"]
    return second


def _failure_hint(sol: Solution, max_time: float) -> str:
    """What to try after a failed solve, for the way it failed."""
    status = sol.stats["status"]
    if status == "Maximum_WallTime_Exceeded":
        return (f"the solve ran past --max-time {max_time:g} s. Give a larger --max-time, or "
                "fewer --intervals for a first look; if the iterations were not progressing, "
                "check the vehicle file for an implausible value")
    tried = f" (the fallback, {FALLBACK_NAME}, was tried too)" if "fallback" in sol.stats else ""
    return (f"no strategy converged{tried}. Check the vehicle file for an implausible value "
            "(e.g. too little grip, power or steering lock for the event's tightest corner), "
            "switch effects off in [effects] to find the cause, or try a different --intervals "
            "(a mesh that resolves the tightest corner: nodes every 1-2 m there)")


def run(event: Event, spec: VehicleSpec, intervals: int | None = None, progress=None,
        ipopt: dict | None = None, start: Solution | None = None,
        untimed_weight: float = 1.0, max_time: float = MAX_TIME_S,
        fallback: bool = True, solver: str = "ipopt", degree: int = DEGREE) -> RunResult:
    """Solve ``event`` for ``spec``; raise :class:`SolveError` if IPOPT did not converge.

    ``start``: an earlier solution of the same event to start from (e.g. the rigid car's for the
    compliant one); the barrier then starts small (``mu_init`` 1e-4), as the guess is close.
    ``untimed_weight``: see :func:`make_problem`.  ``max_time``: wall-clock limit of each IPOPT
    solve [s].  ``fallback``: after a first attempt that does not converge, solve again with
    :data:`ocp.solve.FALLBACK_IPOPT` (recorded in ``solution.stats['fallback']``; IPOPT only).
    ``solver``: ``'ipopt'`` or ``'fatrop'`` (:mod:`ocp.fatrop`; ``max_time`` does not apply).
    ``degree``: the collocation degree (:data:`DEGREE`).
    ``timings``: ``build_s`` everything before IPOPT starts (model, transcription, compiling or
    loading the derivatives), ``solve_s`` IPOPT, ``total_s`` the whole call.
    """
    if not max_time > 0:
        raise InputError(f"--max-time {max_time!r} must be a positive number of seconds")
    if solver not in SOLVERS:
        raise InputError(f"--solver {solver!r} is unknown; give one of {', '.join(SOLVERS)}")
    if solver == "fatrop" and event.start == "periodic":
        raise InputError(f"--solver fatrop solves open events (skid-pad, acceleration); "
                         f"{event.name!r} is a closed lap, whose end is tied to its start, "
                         "which fatrop's stage recursion cannot hold: use --solver ipopt "
                         "(the default)")
    t0 = time.perf_counter()
    n = intervals or default_intervals(event)
    model = build_spatial(spec)
    problem = make_problem(event, spec, model, n, untimed_weight, degree)
    ipopt = {"max_wall_time": float(max_time), **(ipopt or {})}
    if start is not None:
        problem.guess = guess_from(start)
        ipopt = {"mu_init": 1e-4, **ipopt}
    nlp = Solver(Transcription(problem), ipopt, progress, solver=solver)
    build_s = time.perf_counter() - t0
    sol = nlp.solve()
    if not sol.stats["success"] and fallback and solver == "ipopt" and \
            sol.stats["status"] not in NO_RETRY:
        if progress is not None:
            progress.write(f"  IPOPT: {sol.stats['status']} after {sol.stats['iterations']} "
                           f"iterations; solving again with {FALLBACK_NAME}\n")
        sol = _fallback(nlp, sol)
        build_s += sol.stats["fallback"]["build_time_s"]
    if sol.stats["success"] and event.mirror is not None:
        sol = mirror_check(event, problem, nlp, sol)
    if not sol.stats["success"]:
        raise SolveError(
            f"{SOLVERS[solver]} did not converge on {event.name!r}: {sol.stats['status']} after "
            f"{sol.stats['iterations']} iterations. No result was written. Hint: "
            f"{_failure_hint(sol, max_time)}.")
    sol.stats["solver"] = solver
    laps = lap_times(event, sol)
    timings = {"build_s": build_s, "solve_s": sol.stats["solve_time_s"],
               "total_s": time.perf_counter() - t0}
    return RunResult(event, spec, sol, laps, score(event, laps), timings, untimed_weight)

