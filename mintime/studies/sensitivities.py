"""``mintime sensitivities``: how much the event's score moves with every vehicle value.

One solve, then the parametric sensitivity of the optimum (:mod:`ocp.sensitivity`: the KKT
system on the active set with the mixed second-derivative blocks) chained with the derivative of
the event's score (the mean of the timed laps on the skid-pad, the timed run on the
acceleration) with respect to the solution.  This is d(score)/dp of the discretised optimal
control problem -- the derivative a pair of re-solves approaches as the step goes to zero -- not
the multiplier of the NLP objective, which is the whole run plus regularisation.

Every numeric vehicle value that is a CasADi parameter of the model is covered directly.  A
value that is none but sets bounds of the NLP (``speed_max``, the driver's limits, the car's
width on the track) or parameters derived from it is covered through them: the derivative of
the optimum with respect to every bound comes from the same adjoint solve
(:meth:`ocp.sensitivity.KKTSensitivity.gradients`), times the change of the bounds per unit of
the value (two builds).  The rest is listed as not covered, with the reason: values that enter
the equations as plain numbers, values not used with the effects switched on, candidate
effects at their null value, suspension hardpoints (numbers in the kinematics fits) and the
tyre file's Magic Formula coefficients (only the ``lambda_*`` scalings are parameters).

Ranking: each value's effect is dT for a realistic change, +1 % of the value, except where a
percentage makes no sense -- angles, and values that are zero -- where it is one typical step of
the unit (:data:`STEPS`).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, TextIO

import casadi as ca
import numpy as np
from matplotlib.figure import Figure

from mintime import __version__, files
from mintime.arguments import add_car_options, ranged_arg
from ocp.errors import InputError, SolveError
from mintime.events import run as runner
from mintime.events.run import RunResult, make_problem
from ocp.derivatives import structured_derivatives
from ocp.sensitivity import KKTSensitivity, NLPPoint
from ocp.transcription import Transcription
from tracks.events import get_event
from vehicle import model as vehicle_model
from vehicle.candidates import catalogue
from vehicle.model import EFFECTS, build_spatial

FILES = ("sensitivities.json", "sensitivities.png")

# Typical step [SI] of a value where +1 % makes no sense, by unit, with its label.  Angles always
# (a camber or toe of -0.02 rad is set in tenths of a degree, not in percent); other units only
# for a value of zero.  Chosen as one click of a setup change (a shim, a spring step).
STEPS: dict[str, tuple[float, str]] = {
    "rad": (math.radians(0.1), "+0.1 deg"),
    "m": (0.005, "+5 mm"),
    "-": (0.01, "+0.01"),
    "kg": (1.0, "+1 kg"),
    "kg m^2": (1.0, "+1 kg m^2"),
    "N/m": (1000.0, "+1 kN/m"),
    "m^2": (0.1, "+0.1 m^2"),
    "rad/m": (0.01, "+0.01 rad/m"),
    "N m s/rad": (0.01, "+0.01 N m s/rad"),
}
PERCENT = 0.01     # the +1 % change
PLOT_ROWS = 25     # bars in the chart

NOT_A_PARAMETER = ("not a CasADi parameter of this model (its effect through bounds and "
                   "derived values was not computed: indirect=False)")


@dataclass
class Sensitivities:
    """Derivatives of an event's score with respect to the vehicle values at the optimum.

    Attributes
    ----------
    event : str
        Event name.
    score : float
        The event's score [s] (:func:`mintime.events.run.score`).
    laps : dict
        Timed segment -> time [s].
    gradient : dict
        Parameter -> d score / d parameter [s per SI unit of the parameter].
    lap_gradients : dict
        Timed segment -> (parameter -> d lap / d parameter).
    values, units : dict
        Parameter -> value (SI) and unit.
    derived : tuple of str
        Parameters whose value the vehicle file does not give but derives from other keys; their
        sensitivity is their own, not chained to the keys they derive from.
    not_covered : list of dict
        ``{"key", "reason"}`` of numeric vehicle values with no sensitivity.
    kkt : dict
        Sizes and active-set counts of the KKT system (:attr:`KKTSensitivity.counts`).
    timings : dict
        ``build_s`` (transcription and derivatives), ``kkt_s`` (factorisation and solves),
        ``indirect_s`` (the builds of :func:`_indirect`) [s].
    through : dict
        Name -> how it acts: ``parameter`` (a CasADi parameter), ``bounds``, ``derived
        parameters`` or both (a value that is no parameter, see :func:`_indirect`).
    """

    event: str
    score: float
    laps: dict[str, float]
    gradient: dict[str, float]
    lap_gradients: dict[str, dict[str, float]]
    values: dict[str, float]
    units: dict[str, str]
    derived: tuple[str, ...] = ()
    not_covered: list[dict] = field(default_factory=list)
    kkt: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)
    through: dict = field(default_factory=dict)

    def ranked(self) -> list[dict]:
        """One row per parameter, largest effect of a realistic change first (see
        :func:`realistic_change`); rows without a defined change last."""
        rows = [{**row(name, self.values[name], self.units[name], self.gradient[name],
                       name in self.derived), "through": self.through.get(name, "parameter")}
                for name in self.gradient]
        return sorted(rows, key=lambda r: (r["dT_s"] is None, -abs(r["dT_s"] or 0.0), r["name"]))


def realistic_change(value: float, unit: str) -> tuple[float, str] | None:
    """The change of a value its effect is ranked by: (step in SI, label), or None.

    +1 % of the value, except for angles (unit ``rad``) and values of zero, which take the
    unit's typical step of :data:`STEPS` (None if the unit has none).
    """
    if unit == "rad" or value == 0.0:
        return STEPS.get(unit)
    return PERCENT * abs(value), "+1 %"


def per_unit(unit: str) -> str:
    """Unit of dT/dp: ``s`` per the parameter's unit (``s/kg``, ``s/(N/m)``)."""
    if unit == "-":
        return "s"
    return f"s/({unit})" if any(c in unit for c in " /^") else f"s/{unit}"


def row(name: str, value: float, unit: str, grad: float, derived: bool = False) -> dict:
    """The table / JSON row of one parameter (JSON types only)."""
    change = realistic_change(value, unit)
    step = STEPS.get(unit)
    return {
        "name": name, "value": value, "unit": unit,
        "dT_dp": grad, "dT_dp_unit": per_unit(unit),
        "change": change[1] if change else None,
        "change_si": change[0] if change else None,
        "dT_s": grad * change[0] if change else None,
        "dT_1pct_s": grad * PERCENT * abs(value) if value != 0.0 else None,
        "dT_step_s": grad * step[0] if step else None,
        "step": step[1] if step else None,
        "derived": derived,
    }


def transcription_of(result: RunResult) -> Transcription:
    """The transcription ``result`` was solved on (same model, mesh, objective): the layout of
    its ``solution.warm``."""
    model = build_spatial(result.spec)
    problem = make_problem(result.event, result.spec, model, 10, result.untimed_weight)
    problem.mesh = np.array(result.solution.mesh, dtype=float)
    return Transcription(problem)


def score_function(tr: Transcription, result: RunResult) -> ca.Function:
    """``(V, P) -> [score; lap_1; ...]`` of the scaled decision vector: the elapsed-time state at
    the timed segments' ends (mesh nodes, interpolated linearly otherwise, as
    :meth:`Solution.node_value`)."""
    event, mesh = result.event, tr.grid.mesh
    idx = np.array(tr.split(ca.DM(np.arange(tr.V.numel())))["X"], dtype=int)
    row_t, scale = idx[tr.objective_index], tr.objective_scale
    eye = np.eye(len(mesh))

    def t_at(s: float):
        w = np.array([np.interp(s, mesh, eye[k]) for k in range(len(mesh))])
        nz = np.flatnonzero(w)
        return sum(w[k] * scale * tr.V[int(row_t[k])] for k in nz)
    laps = [t_at(seg.s_end) - t_at(seg.s_start) for seg in event.timed]
    total = sum(laps)
    value = total / len(laps) if event.score == "mean" else total
    return ca.Function("score", [tr.V, tr.P], [ca.vertcat(value, *laps)], ["x", "p"], ["score"])


def _candidate_null(result: RunResult, key: str) -> float | None:
    """The null value of the candidate effect whose magnitude is ``key``, if the file holds it
    (the term is then left out of the model), else None."""
    nulls = {c.parameter: c.null for c in catalogue() if c.null is not None}
    return nulls[key] if key in nulls and result.spec[key] == nulls[key] else None


def _not_covered(result: RunResult, covered: set[str], reasons: dict[str, str]) -> list[dict]:
    spec = result.spec

    magnitudes = {c.parameter for c in catalogue()}

    def reason(name: str) -> str:
        null = _candidate_null(result, name)
        if null is not None:
            return (f"candidate effect at its null value {null:g}: its term is left out of "
                    "the model (vehicle/candidates.py); give another value in the file to "
                    "cover it")
        if name in magnitudes and reasons.get(name, "").startswith("enters"):
            return ("a candidate effect's magnitude at the value that leaves its term out of "
                    "the ordinary build (ctx.magnitude, vehicle/candidates.py): any other value "
                    "changes the model's structure; give one in the file to cover it")
        return reasons.get(name, NOT_A_PARAMETER)
    out = [{"key": p.key, "reason": reason(p.name)}
           for p in spec.params.values()
           if p.kind is float and p.name not in covered and isinstance(spec[p.name], float)]
    hardpoints = sorted({p.section for p in spec.params.values() if p.kind is list})
    if hardpoints:
        out.append({"key": ", ".join(f"{s}.*" for s in hardpoints),
                    "reason": "suspension hardpoints: numbers in the kinematics fits (roll "
                              "centres, anti angles derived from them are covered where they "
                              "are parameters)"})
    tyre = spec.values.get("tyre_file")
    if tyre:
        out.append({"key": f"tyre file {Path(tyre).name} (Magic Formula coefficients)",
                    "reason": "baked into the tyre model as numbers; the vehicle file's "
                              "lambda_* scalings are covered"})
    return out


def _indirect(result: RunResult, tr: Transcription, grads, key: str) -> tuple:
    """d(score, laps)/d(key) of a vehicle value that is no parameter of the model, through what
    it changes: the NLP's bounds (``speed_max``, ``steering_wheel_max``, the car's width on the
    track) and the parameters derived from it, each by the exact derivative of the optimum with
    respect to them (``grads``), times the change per unit of the key (a difference quotient of
    two builds, exact where the bounds are linear in the key).

    Returns ``(gradient, through)`` or ``(None, reason)`` where the key enters the equations as
    a plain number (no derivative of the optimum with respect to it) or changes nothing.
    """
    spec, p0 = result.spec, np.array([result.solution.parameters[v.name]
                                      for v in tr.problem.model.parameters])
    h = _step(spec, key)
    other = dataclasses.replace(result, spec=_rederive(spec, key, float(spec[key]) + h))
    tr2 = transcription_of(other)
    m, m2 = tr.problem.model, tr2.problem.model
    if m.names("parameters") != m2.names("parameters") or tr.V.numel() != tr2.V.numel() \
            or tr.g.numel() != tr2.g.numel() \
            or tr.interval.serialize() != tr2.interval.serialize():
        return None, ("enters the model's equations as a plain number (or changes its "
                      "structure): no derivative of the optimum with respect to it")
    total, through = np.zeros(grads.p.shape[0]), []
    dp = (m2.parameter_values() - p0) / h
    if np.any(dp != 0.0):
        total += grads.p @ dp
        through.append("derived parameters")
    moved = False
    for name in ("lbx", "ubx", "lbg", "ubg"):
        a, b = getattr(tr, name), getattr(tr2, name)
        same = (a == b) | (np.isinf(a) & np.isinf(b))
        if not np.all(same):
            delta = np.zeros(len(a))
            delta[~same] = (b[~same] - a[~same]) / h
            total += getattr(grads, name) @ delta
            moved = True
    if moved:
        through.append("bounds")
    if not through:
        return None, "not used by this model (its effect is switched off, or structure only)"
    return total, " and ".join(through)


def _step(spec, key: str) -> float:
    """Difference step of a file value: 1e-3 of it (1e-6 at zero), downwards at its upper limit."""
    value, prm = float(spec[key]), spec.params[key]
    h = 1e-3 * max(abs(value), 1e-3)
    return -h if prm.hi is not None and value + h > prm.hi else h


def _rederive(spec, key: str, value: float):
    """``spec`` with ``key`` at ``value`` and the derived values derived again: the checks of
    :meth:`VehicleSpec.with_values`, but with kinematics off not the hardpoint check
    (``vehicle.geometry``: 0.2 s, and it then derives nothing)."""
    raw = dict(spec.raw or spec.values)
    raw[key] = value
    values = dict(raw)
    skip = "" if spec.values.get("kinematics") else "vehicle.geometry"
    for check in spec.checks:
        if getattr(check, "__module__", "") != skip:
            check(values, f"sensitivity step of {key}")
    return dataclasses.replace(spec, values=values, raw=raw)


def _derived_chain(result: RunResult, model, p: np.ndarray, grads, derived) -> dict:
    """Total d(score, laps)/d(key) of the file's parameters from which others are derived
    (``ic_angle_rear_drive`` defaults to ``ic_angle_rear``): the direct derivative plus the
    derived parameters' times their change per unit of the key (the file's checks re-run,
    :func:`_rederive`; no model build).  Only keys whose change moves a derived
    parameter are returned."""
    spec, names = result.spec, model.names("parameters")
    col = {n: i for i, n in enumerate(names)}
    if not derived:
        return {}
    out = {}
    for key in names:
        if key in derived or key not in spec.params or spec.params[key].kind is not float:
            continue
        h = _step(spec, key)
        other = _rederive(spec, key, float(spec[key]) + h).values
        dp = np.zeros(len(names))
        for d in derived:
            new = other.get(d)
            if isinstance(new, float) and new != p[col[d]]:
                dp[col[d]] = (new - p[col[d]]) / h
        if np.any(dp):
            dp[col[key]] = 1.0
            out[key] = grads.p @ dp
    return out


def _switched_off(result: RunResult) -> dict[str, str]:
    """Keys declared by an optional effect that is switched off -> that effect's name."""
    spec = result.spec
    return {p.name: m.NAME for m in EFFECTS if getattr(m, "OPTIONAL", False)
            and spec.values.get(m.NAME) is False for p in m.PARAMS}


def compute(result: RunResult, active_ratio: float = 1.0,
            indirect: bool | Iterable[str] = True) -> Sensitivities:
    """Sensitivities of ``result``'s score to every parameter of its model and, with
    ``indirect``, to every other numeric vehicle value through the bounds and derived
    parameters it changes (:func:`_indirect`; one model build each, ~0.6 s): True for all,
    False for none, or the names of the keys to try (the others are listed as not covered).
    Over 60 lines by its docstring only (the body is 58 lines).

    Raises
    ------
    InputError
        If the solution holds no dual values.
    SolveError
        If the optimum has no unique sensitivity (singular KKT matrix).
    """
    t0 = time.perf_counter()
    sol = result.solution
    if not sol.warm:
        raise InputError("the run's solution holds no primal and dual values (Solution.warm); "
                         "solve it with mintime.events.run.run to get its sensitivities")
    tr = transcription_of(result)
    m = tr.problem.model
    names = [v.name for v in m.parameters if v.name not in tr.problem.stage]
    derivs = structured_derivatives(tr, tr.interval)
    p = np.array([sol.parameters[v.name] for v in m.parameters])
    point = NLPPoint(sol.warm["x"], sol.warm["lam_x"], sol.warm["lam_g"], p,
                     tr.lbx, tr.ubx, tr.lbg, tr.ubg)
    t1 = time.perf_counter()
    try:
        kkt = KKTSensitivity(tr.V, tr.P, tr.f, tr.g, point, derivs["jac_g"],
                             derivs["hess_lag"], active_ratio)
        grads = kkt.gradients(score_function(tr, result))
    except ValueError as exc:
        raise SolveError(f"no sensitivities of {result.event.name!r}: {exc}. Hint: try "
                         "another --intervals") from None
    t2 = time.perf_counter()
    col = {v.name: i for i, v in enumerate(m.parameters)}
    table = {n: grads.p[:, col[n]] for n in names}
    values = {n: float(p[col[n]]) for n in names}
    units = {v.name: v.unit for v in m.parameters if v.name in values}
    raw = result.spec.raw or {}
    derived = tuple(n for n in names if raw.get(n) is None or raw.get(n) != values[n])
    through, reasons = {n: "parameter" for n in names}, {}
    for key, grad in _derived_chain(result, m, p, grads, derived).items():
        table[key], through[key] = grad, "parameter and derived parameters"
    wanted = None if indirect is True else set(indirect or ())
    off = _switched_off(result)
    for key, prm in result.spec.params.items():
        if prm.kind is not float or key in table or not isinstance(result.spec[key], float) \
                or _candidate_null(result, key) is not None:
            continue
        if key in off:
            reasons[key] = f"not used by this model: the {off[key]} effect is switched off"
            continue
        if wanted is not None and key not in wanted:
            continue
        grad, how = _indirect(result, tr, grads, key)
        if grad is None:
            reasons[key] = how
            continue
        table[key], values[key], units[key], through[key] = grad, result.spec[key], prm.unit, how
    t3 = time.perf_counter()
    laps = [seg.name for seg in result.event.timed]
    return Sensitivities(
        event=result.event.name, score=result.elapsed_time, laps=dict(result.lap_times),
        gradient={n: float(g[0]) for n, g in table.items()},
        lap_gradients={lap: {n: float(g[1 + j]) for n, g in table.items()}
                       for j, lap in enumerate(laps)},
        values=values, units=units, derived=derived,
        not_covered=_not_covered(result, set(table), reasons), kkt=dict(kkt.counts),
        timings={"build_s": t1 - t0, "kkt_s": t2 - t1, "indirect_s": t3 - t2},
        through=through)


# ------------------------------------------------------------------------------ output
def to_json(sens: Sensitivities, result: RunResult) -> dict:
    """The content of ``sensitivities.json`` (JSON types only)."""
    spec = result.spec
    return {
        "event": sens.event, "score": result.event.score, "score_s": sens.score,
        "lap_times_s": sens.laps,
        "method": "parametric sensitivity of the NLP optimum (IPOPT's primal-dual KKT matrix "
                  "at the optimum with the mixed second-derivative blocks, adjoint solve), "
                  "chained with d(score)/d(solution)",
        "note": "computed from the model (synthetic), not from measurements; derivatives of "
                "the discretised problem at the solved mesh",
        "intervals": int(len(result.solution.mesh) - 1),
        "untimed_weight": float(result.untimed_weight),
        "vehicle_file": str(spec.path) if spec.path is not None else None,
        "vehicle_sha256": spec.sha256,
        "steps": {unit: {"step_si": s, "label": label} for unit, (s, label) in STEPS.items()},
        "parameters": sens.ranked(),
        "lap_gradients": sens.lap_gradients,
        "not_covered": sens.not_covered,
        "kkt": sens.kkt,
        "timings_s": {**sens.timings, "solve_s": float(result.timings.get("solve_s", 0.0))},
        "mintime_version": __version__,
    }


def plot(sens: Sensitivities, path: Path, rows: int = PLOT_ROWS) -> None:
    """Horizontal bar chart of the largest effects dT [ms] of a realistic change."""
    ranked = [r for r in sens.ranked() if r["dT_s"] is not None][:rows][::-1]
    fig = Figure(figsize=(9.0, 1.2 + 0.3 * max(len(ranked), 1)))
    ax = fig.add_subplot()
    dt = np.array([1e3 * r["dT_s"] for r in ranked])
    ax.barh(range(len(ranked)), dt, color=np.where(dt > 0, "tab:red", "tab:green"))
    ax.set_yticks(range(len(ranked)), [f"{r['name']} ({r['change']})" for r in ranked],
                  fontsize=8)
    ax.axvline(0.0, color="k", lw=0.8)
    ax.set_xlabel("change of the score dT [ms] (red: slower, green: faster)")
    ax.set_title(f"{sens.event}: score {sens.score:.3f} s, sensitivities "
                 "(model, synthetic)", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def format_table(sens: Sensitivities, out_dir: Path | None, limit: int | None = None) -> str:
    """The printed table: rank, parameter, value, change, dT [ms], dT/dp."""
    lines = [f"  {sens.event}: score {sens.score:.4f} s "
             f"({', '.join(f'{k} {v:.4f} s' for k, v in sens.laps.items())})",
             f"  {'#':>3}  {'parameter':<28}{'value':>12} {'unit':<9}{'change':>10}"
             f"{'dT [ms]':>10}{'dT/dp':>13}  unit of dT/dp"]
    ranked = sens.ranked()
    for i, r in enumerate(ranked[:limit] if limit else ranked, 1):
        dt = f"{1e3 * r['dT_s']:>+10.3f}" if r["dT_s"] is not None else f"{'-':>10}"
        mark = " (derived)" if r["derived"] else \
            (f" (through {r['through']})" if r["through"] != "parameter" else "")
        lines.append(f"  {i:>3}  {r['name']:<28}{r['value']:>12.5g} {r['unit']:<9}"
                     f"{r['change'] or '-':>10}{dt}{r['dT_dp']:>+13.4e}  {r['dT_dp_unit']}{mark}")
    lines.append(f"  not covered ({len(sens.not_covered)}): "
                 + ", ".join(n["key"] for n in sens.not_covered))
    lines.append(f"  KKT: {sens.kkt.get('variables')} variables, {sens.kkt.get('kept_rows')} "
                 f"binding rows, {sens.kkt.get('active_bounds')} active bounds, "
                 f"{sens.kkt.get('weakly_active')} weakly active; sensitivity step "
                 f"{sens.timings.get('kkt_s', 0.0):.2f} s")
    if out_dir is not None:
        lines.append(f"  written: {out_dir}/ ({', '.join(FILES)})")
    return "\n".join(lines)


def write(sens: Sensitivities, result: RunResult, out_dir: Path) -> dict:
    """Write ``sensitivities.json`` and the chart into ``out_dir`` atomically."""
    info = to_json(sens, result)

    def fill(tmp: Path) -> dict:
        (tmp / "sensitivities.json").write_text(json.dumps(info, indent=2) + "\n")
        plot(sens, tmp / "sensitivities.png")
        return info
    return files.write_atomically(out_dir, fill, FILES)


# ------------------------------------------------------------------------------ command
def add_command(sub) -> None:
    """Add ``mintime sensitivities`` to the subparsers ``sub``."""
    cmd = sub.add_parser(
        "sensitivities", help="d(score)/d(value) for every numeric vehicle value",
        description="Solve the event once and rank every numeric vehicle value by the change "
                    "of the event's score for a realistic change of the value (+1 %, or one "
                    "typical step for angles and zero values), from the parametric "
                    "sensitivity of the optimum.")
    cmd.add_argument("event", metavar="EVENT", help="skidpad, acceleration or a track file")
    add_car_options(cmd)
    cmd.add_argument("--out", metavar="DIR", type=Path, default=None,
                     help="write sensitivities.json and sensitivities.png here (default: "
                          "results/EVENT-sensitivities/)")
    cmd.add_argument("--top", metavar="K", type=ranged_arg(int, 1, None, "rows to print"),
                     default=None,
                     help="print only the K largest effects (the files hold all)")
    cmd.add_argument("--no-indirect", action="store_true",
                     help="only the values that are CasADi parameters (skips one model build "
                          "per other value: the bounds they set are not differentiated)")


def run(args: argparse.Namespace, stdout: TextIO, stderr: TextIO) -> int:
    """``mintime sensitivities``: solve, differentiate, write, print."""
    event = get_event(args.event)
    spec = vehicle_model.load(args.vehicle)
    if args.compliant:
        spec = spec.with_values(compliance=True)
    out_dir = args.out if args.out is not None else Path("results") / f"{event.name}-sensitivities"
    files.check_out_dir(out_dir, FILES)
    result = runner.run(event, spec, args.intervals, None if args.quiet else stderr,
                        untimed_weight=args.untimed_weight)
    sens = compute(result, indirect=not args.no_indirect)
    write(sens, result, out_dir)
    print(format_table(sens, out_dir, args.top), file=stdout)
    return 0
