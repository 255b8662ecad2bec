"""Solving one case of a sweep in a worker process (local, or a Dask worker on another machine).

Each worker keeps the problems it has built, one per *structure* (:func:`structure_key`: the
model's CasADi Functions, variable names, scales and bounds, the parameters' names, and what
the transcription takes from the car outside the model, the width): a case whose changed values
are all CasADi parameters (every float key of the vehicle file, and values derived from them
such as link stiffnesses) reuses the built problem and its compiled derivative code, and is
solved with ``Solver.solve(parameters=...)`` -- the parameter vector taken from the case, so
derived values are right.  A string key (``differential``) or a switch (``--compliant``) gives
another structure and another build.  A car whose values outside the model's parameters equal
those of a built problem's car (:func:`_signature`) is solved on it without building its model.

Starts: from a solved neighbour's primal and dual values (IPOPT's warm start with a small
barrier; :data:`ocp.solve.WARM_IPOPT`) when the parent sends one of the same structure (and
sizes), else cold from the case's own first guess (:func:`mintime.events.run.make_problem`).  A
case that does not converge is
tried once more from a different first guess -- cold if the first start was warm, else the
point-mass guess at 80 % of the friction -- and each attempt's IPOPT status is returned.
"""

from __future__ import annotations

import hashlib
import os
import resource
import socket
import time
from collections import OrderedDict
from dataclasses import dataclass

from ocp.errors import InputError
from mintime.events.run import (GUESS_MU, MAX_TIME_S, default_intervals, initial_guess, lap_times,
                                make_problem, mirror_check, score)
from mintime.studies.sweep_case import Case, file_sha256
from ocp.model import Model
from ocp.solve import WARM_IPOPT, Solver
from ocp.transcription import Problem, Transcription
from tracks.events import Event, get_event
from vehicle.model import build_spatial, load
from vehicle.parameters import VehicleSpec

CAUTIOUS_MU = 0.8        # retry guess: the point mass at 80 % of the friction of the first guess
MAX_GROUPS = 4           # built problems kept per worker (least recently used dropped)


@dataclass
class _Group:
    """A built problem of one structure: the transcription, its two solvers, the names of the
    model's vehicle parameters and the :func:`_signature` of the car it was built for."""

    problem: Problem
    cold: Solver
    names: tuple[str, ...]
    signature: tuple
    warm: Solver | None = None


_GROUPS: "OrderedDict[str, _Group]" = OrderedDict()
_SPECS: dict[tuple[str, str], VehicleSpec] = {}


def intervals_of(event: Event, intervals: int | None) -> int:
    """Mesh intervals of ``event``: given, or the default of :func:`mintime.events.run.run`."""
    return intervals or default_intervals(event)


def case_spec(case: Case) -> VehicleSpec:
    """The case's car: the vehicle file (checked to be the file the case was made from) with
    the case's changes applied."""
    cache = (case.vehicle_path, case.vehicle_sha256)
    if cache not in _SPECS:
        spec = load(case.vehicle_path)
        tyre = file_sha256(spec["tyre_file"])
        if spec.sha256 != case.vehicle_sha256 or tyre != case.tyre_sha256:
            raise InputError(f"vehicle file '{case.vehicle_path}' or its tyre file changed since "
                             "the sweep started (SHA-256 differs); a sweep solves one car, so "
                             "run it again to sweep the new file")
        _SPECS.clear()
        _SPECS[cache] = spec
    return _SPECS[cache].with_values(**case.changes)


def structure_key(model: Model, spec: VehicleSpec, case: Case) -> str:
    """Hash of what a built problem depends on besides parameter values (see module doc)."""
    h = hashlib.sha256()
    for f in (model.f, model.g, model.h, model.outputs):
        h.update(f.serialize().encode())
    for kind in ("states", "controls", "algebraics"):
        h.update(repr([(v.name, v.scale, v.lb, v.ub) for v in getattr(model, kind)]).encode())
    h.update(repr(model.names("parameters")).encode())   # values (and their scales) are inputs
    for chans in (model.residuals, model.constraints):
        h.update(repr([(c.name, c.scale, c.lb, c.ub) for c in chans]).encode())
    h.update(repr((spec["width"], case.event_id, case.intervals, case.untimed_weight)).encode())
    return h.hexdigest()[:20]


def _signature(spec: VehicleSpec, names: tuple[str, ...], case: Case) -> tuple:
    """Every value of the car that is not one of the model's parameters ``names`` (strings,
    switches, points, values read as plain numbers, e.g. ``width``), with the event and mesh.

    The vehicle effects declare a parameter with the car's value of the same name
    (``Context.p``), so two cars of equal signature build the same structure, and the case's
    parameter vector is its values of ``names``.  A value that is a parameter only away from
    its null value (``Context.magnitude``) is outside ``names`` at the null value (another
    signature: built and keyed anew), inside otherwise (the null value gives exact zeros in the
    built terms, so the same numbers as the model without them).
    """
    rest = sorted((k, repr(v)) for k, v in spec.values.items()
                  if k not in names and not k.startswith("_"))
    return (case.event_id, case.intervals, case.untimed_weight, tuple(rest))


def _known(spec: VehicleSpec, case: Case) -> str | None:
    """The structure key of a built problem whose signature is the car's, or None."""
    for key, group in _GROUPS.items():
        if _signature(spec, group.names, case) == group.signature:
            _GROUPS.move_to_end(key)
            return key
    return None


def _group(key: str, event: Event, spec: VehicleSpec, model: Model,
           case: Case) -> tuple[_Group, float]:
    """The built problem of structure ``key`` (built now if new); and the build time [s]."""
    if key in _GROUPS:
        _GROUPS.move_to_end(key)
        return _GROUPS[key], 0.0
    t0 = time.perf_counter()
    problem = make_problem(event, spec, model, case.intervals, case.untimed_weight)
    names = tuple(n for n in model.names("parameters") if n in spec.values)
    solver = Solver(Transcription(problem), {"max_wall_time": MAX_TIME_S})
    group = _Group(problem, solver, names, _signature(spec, names, case))
    _GROUPS[key] = group
    while len(_GROUPS) > MAX_GROUPS:
        _GROUPS.popitem(last=False)
    return group, time.perf_counter() - t0


def _lookup(case: Case, event: Event, spec: VehicleSpec) -> tuple[str, _Group, float]:
    """The structure key and built problem of the case's car (built now if its signature is
    new), and the build time [s]."""
    key = _known(spec, case)
    if key is not None:
        return key, _GROUPS[key], 0.0
    model = build_spatial(spec)         # a car of a new signature: build its model to key it
    key = structure_key(model, spec, case)
    group, build = _group(key, event, spec, model, case)
    return key, group, build


def prepare(case: Case) -> float:
    """Build the problem of the case's structure in this process without solving it, so that
    worker processes forked from it afterwards start with it built; the build time [s]."""
    return _lookup(case, get_event(case.event), case_spec(case))[2]


class _WithParameters:
    """A solver whose ``solve()`` uses the case's parameters (for the mirror check)."""

    def __init__(self, solver: Solver, parameters: dict):
        self.solver, self.parameters = solver, parameters

    def solve(self):
        return self.solver.solve(self.parameters)


def _attempt(group: _Group, start: str, params: dict, warm: dict | None, event: Event,
             spec: VehicleSpec):
    """One solve from ``start`` ('warm', 'cold' or 'cautious'), with the mirror check."""
    problem = group.problem
    if start == "warm":
        if group.warm is None:
            group.warm = group.cold.with_options(WARM_IPOPT)     # shares the derivatives
        sol = group.warm.solve(params, warm=warm)
    else:
        mu = GUESS_MU * min(spec["lambda_mu_x"], spec["lambda_mu_y"])
        cautious = CAUTIOUS_MU if start == "cautious" else 1.0
        problem.guess = initial_guess(event, spec, mu * cautious)
        sol = group.cold.solve(params)
    if sol.stats["success"] and event.mirror is not None:
        sol = mirror_check(event, problem, _WithParameters(group.cold, params), sol)
    return sol


def _sizes(group: _Group) -> dict[str, int]:
    """Lengths of the primal and dual vectors of the group's NLP (a warm start's arrays)."""
    tr = group.cold.tr
    return {"x": tr.V.numel(), "lam_x": tr.V.numel(), "lam_g": tr.g.numel()}


def _cpu() -> float:
    """CPU time of the calling thread [s] (user + system; the solve runs in it)."""
    r = resource.getrusage(resource.RUSAGE_THREAD)
    return r.ru_utime + r.ru_stime


def solve_case(case: Case, warm: dict | None = None) -> dict:
    """Solve ``case``; return its outcome (picklable).

    Parameters
    ----------
    case : Case
        The case.
    warm : dict, optional
        ``{'structure': key, 'from': case key, 'x', 'lam_x', 'lam_g'}``: a solved neighbour's
        :attr:`Solution.warm`; used only if its structure is the case's.

    Returns
    -------
    dict
        ``solution`` (a :class:`ocp.solution.Solution`, or None if every attempt failed),
        ``elapsed_time_s``, ``lap_times_s``, ``attempts`` (start, IPOPT status, iterations,
        solve time each), ``structure``, ``warm_from``, ``build_time_s``, ``total_time_s``,
        ``cpu_time_s`` (of the solving thread), ``worker`` (host:pid), ``worker_peak_rss_mb``
        (the process' peak resident memory, Linux).
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    t0, cpu0 = time.perf_counter(), _cpu()
    event = get_event(case.event)
    spec = case_spec(case)
    key, group, build = _lookup(case, event, spec)
    params = {n: float(spec.values[n]) for n in group.names}
    usable = warm is not None and warm.get("structure") == key and \
        all(len(warm[k]) == n for k, n in _sizes(group).items())
    starts = ["warm", "cold"] if usable else ["cold", "cautious"]
    attempts, sol = [], None
    for start in starts:
        sol = _attempt(group, start, params, warm if start == "warm" else None, event, spec)
        st = sol.stats
        if st["status"] == "User_Requested_Stop":    # Ctrl-C inside IPOPT: not a failed case
            raise KeyboardInterrupt
        attempts.append({"start": start, "status": st["status"], "success": st["success"],
                         "iterations": st["iterations"], "solve_time_s": st["solve_time_s"]})
        if st["success"]:
            break
    ok = sol is not None and sol.stats["success"]
    laps = lap_times(event, sol) if ok else {}
    return {"solution": sol if ok else None, "elapsed_time_s": score(event, laps) if ok else None,
            "lap_times_s": laps, "attempts": attempts, "structure": key,
            "warm_from": warm.get("from") if usable and attempts[0]["success"] else None,
            "build_time_s": build, "total_time_s": time.perf_counter() - t0,
            "cpu_time_s": _cpu() - cpu0,
            "worker": f"{socket.gethostname()}:{os.getpid()}",
            "worker_peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
