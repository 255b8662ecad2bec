"""The ``mintime`` command line.

``mintime solve EVENT [--vehicle FILE] [--intervals N] [--out DIR] [--quiet] [--compliant]
[--untimed-weight W]`` solves one event (``skidpad``, ``acceleration`` or a track file) for one
car, prints a summary table and writes the results (see :mod:`mintime.events.report`); ``compare``
solves rigid and compliant, ``simulate`` integrates the model with given driver inputs.  Every
error the user can fix is one line ``mintime: error: <message>`` on stderr and an exit code (2
bad input, 3 no convergence), never a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
from pathlib import Path
from types import ModuleType
from typing import Sequence, TextIO

from mintime import __version__, files
from mintime.arguments import (MAX_TIME_HELP, add_car_options, max_time_arg, positive_arg,
                               ranged_arg)
from ocp.errors import InputError, MintimeError, SolveError
from mintime.events import compare, report
from mintime.events import run as runner
from mintime.events import simulate as sim
from mintime.events.manoeuvres import PARAMS
from mintime.events.run import RunResult
from mintime.fit import correlate_report, synth
from mintime.fit import correlate as cor
from mintime.fit.correlate_report import SYNTHETIC_NOTE, synthetic
from mintime.fit.observations import BY_CHANNEL
from mintime.fit.options import MAX_JOBS, REFIT_TOP, Options
from mintime.fit.result import FitNotConverged
from mintime.fit.synth import (EXTRAS, JITTER_MAX, MANOEUVRES, MASS_ERROR_MAX, PEDALS,
                               parse_assignments)
from mintime.logs.channel_map import read_channel_map
from mintime.logs.read import read_log
from mintime.studies import envelope, sensitivities, sweep
from ocp.solve import FALLBACK_NAME
from tracks.events import get_event
from vehicle import model as vehicle_model
from vehicle.context import G

# Commands that live in their own module: name -> module exposing ``add_command(sub)`` (adds its
# subparser) and ``run(args, stdout, stderr) -> int``.  A new command is one module and one line.
COMMANDS: dict[str, ModuleType] = {
    "sensitivities": sensitivities,
    "sweep": sweep,
    "envelope": envelope,
}
LABEL_WIDTH = 38  # column where the values start


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``mintime``."""
    parser = argparse.ArgumentParser(
        prog="mintime", description="Minimum-time manoeuvres of Formula Student cars.")
    parser.add_argument("--version", action="version", version=f"mintime {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    solve = sub.add_parser("solve", help="solve one event for one car",
                           description="Solve the minimum-time manoeuvre of one event.")
    solve.add_argument("event", metavar="EVENT",
                       help="skidpad, acceleration or the path of a track file (.csv, .yaml)")
    add_car_options(solve)
    solve.add_argument("--max-time", metavar="S", type=max_time_arg, default=runner.MAX_TIME_S,
                       help=MAX_TIME_HELP)
    solve.add_argument("--out", metavar="DIR", type=Path, default=None,
                       help="results directory (default: results/EVENT/); replaced as a whole")
    solve.add_argument("--solver", choices=tuple(runner.SOLVERS), default="ipopt",
                       help="NLP solver (default ipopt; fatrop: the structure-exploiting "
                            "interior-point solver of CasADi, slower on these problems, see "
                            "the README)")
    comp = sub.add_parser("compare", help="solve rigid and compliant and compare them",
                          description="Solve the event with rigid and with compliant suspension "
                                      "links and steering, and compare (seed thesis Table 2).")
    comp.add_argument("event", metavar="EVENT", help="skidpad, acceleration or a track file")
    add_car_options(comp, compliant=False)
    comp.add_argument("--out", metavar="DIR", type=Path, default=None,
                      help="write rigid/, compliant/, comparison.json and compare.png here")
    comp.add_argument("--max-time", metavar="S", type=max_time_arg, default=runner.MAX_TIME_S,
                      help=MAX_TIME_HELP)
    sim = sub.add_parser("simulate", help="forward-simulate the car with given driver inputs",
                         description="Integrate the vehicle model in time with driver inputs "
                                     "held constant (skid-pad, as the seed thesis) or read "
                                     "from a CSV (columns as channels.csv).")
    sim.add_argument("event", metavar="EVENT", help="skidpad")
    sim.add_argument("--inputs", required=True, metavar="constant|FILE",
                     help="'constant' or a CSV with t [s], delta_sw, throttle, f_brake_pedal")
    sim.add_argument("--vehicle", metavar="FILE", type=Path, default=None,
                     help="vehicle TOML file (default: the shipped default car)")
    sim.add_argument("--out", metavar="DIR", type=Path, default=None,
                     help="write rigid.csv and compliant.csv in the mintime log format here "
                          "(readable by mintime correlate)")
    _add_correlate(sub)
    _add_synth(sub)
    for module in COMMANDS.values():
        module.add_command(sub)
    return parser


def _add_correlate(sub) -> None:
    cor = sub.add_parser(
        "correlate", help="fit the model to measured logs and show where it fails",
        description="Fit the model's run to each log (driver inputs, initial state and sensor "
                    "offsets free, the model's equations as constraints) and report per channel "
                    "the error against the noise, chi^2 per degree of freedom, the stretches "
                    "where the model cannot follow and the residuals over the operating "
                    "envelope.")
    cor.add_argument("logs", metavar="LOG", nargs="+", type=Path,
                     help="log files: mintime CSV, MoTeC i2 or AiM CSV export, MDF4 (.mf4)")
    cor.add_argument("--vehicle", metavar="FILE", type=Path, default=None,
                     help="vehicle TOML file (default: the shipped default car)")
    cor.add_argument("--channels", metavar="MAP", type=Path, default=None,
                     help="channel map TOML: log channel name -> mintime channel and unit")
    cor.add_argument("--out", metavar="DIR", type=Path, default=None,
                     help="results directory (default: results/correlate/); replaced as a whole")
    cor.add_argument("--mesh-rate", metavar="HZ", type=positive_arg(2, 200, "Hz"), default=25.0,
                     help="mesh nodes per second (default 25; the samples between are not used)")
    cor.add_argument("--min-speed", metavar="V", type=positive_arg(0.5, 30, "m/s"), default=5.0,
                     help="fit the stretches above this speed [m/s] (default 5)")
    cor.add_argument("--threshold", metavar="N", type=positive_arg(1, 20, "sigma"), default=3.0,
                     help="a stretch fails where |residual| > N sigma (default 3)")
    cor.add_argument("--min-duration", metavar="S", type=positive_arg(0.01, 60, "s"),
                     default=0.3, help="... for at least S seconds (default 0.3)")
    cor.add_argument("--sigma", metavar="CH=VALUE", action="append", default=[],
                     help="noise standard deviation of a channel [SI] (default: estimated)")
    cor.add_argument("--no-offsets", action="store_true", help="fit no sensor offsets")
    cor.add_argument("--offset-prior", metavar="CH=SIGMA", action="append", default=[],
                     help="prior standard deviation of a sensor offset [SI] (defaults: ax, ay "
                          "0.3 m/s^2, yaw_rate 0.03 rad/s, steering_wheel_angle 0.035 rad); "
                          "its bound is 5 of these")
    cor.add_argument("--rank", action="store_true",
                     help="rank the candidate physical effects by a score test (which value of "
                          "the car, changed, would explain the residual best)")
    cor.add_argument("--add", metavar="EFFECT", default=None,
                     help="fit this candidate effect's magnitude, print the error before and "
                          "after, and write OUT/vehicle_fitted.toml (your file with the fitted "
                          "value; effects added to it before are refitted with it); implies "
                          "--rank, but only this effect is refitted (with --rank also the top "
                          "ones)")
    cor.add_argument("--own", metavar="EFFECT", action="append", default=[],
                     help="rank also this candidate that adds states to the model (tyre "
                          "relaxation: relaxation_lateral, relaxation_longitudinal), in a build "
                          "of its own; implies --rank (--add of such an effect implies it)")
    cor.add_argument("--jobs", metavar="N", type=ranged_arg(int, 1, MAX_JOBS, "processes"),
                     default=None,
                     help="worker processes for the logs' independent solves (default: every "
                          "core this process may use, or the environment's MINTIME_JOBS)")
    cor.add_argument("--quiet", action="store_true", help="no progress display on stderr")


def _add_synth(sub) -> None:
    opts = "; ".join(f"{m}: " + ", ".join(f"{k} {o.default:g} {o.unit}" for k, o in t.items())
                     for m, t in PARAMS.items())
    syn = sub.add_parser(
        "synth", help="write a synthetic log generated by the project's own model",
        description="Write a log of the car (with --set values changed: the hidden effect) "
                    "driving a manoeuvre: skidpad and acceleration are the minimum-time runs "
                    "replayed through the time-domain model; steady_circle, coastdown, "
                    "step_steer, braking and launch are driven by a driver model (no "
                    "optimisation). Sensor noise, offsets, a wrong mass, timestamp jitter, "
                    "clean or quantised pedal channels and a car richer than the file can be "
                    "added; the truth goes to truth.json. The log says it is synthetic.")
    syn.add_argument("manoeuvre", metavar="MANOEUVRE", help=", ".join(MANOEUVRES))
    syn.add_argument("--vehicle", metavar="FILE", type=Path, default=None,
                     help="vehicle TOML file (default: the shipped default car)")
    syn.add_argument("--set", metavar="KEY=VALUE", action="append", default=[],
                     help="change a vehicle value (SI), e.g. --set cla=2.0")
    syn.add_argument("--param", metavar="NAME=VALUE", action="append", default=[],
                     help=f"option of a driven manoeuvre (SI; defaults: {opts})")
    syn.add_argument("--offset", metavar="CH=VALUE", action="append", default=[],
                     help="constant sensor offset [SI], e.g. --offset ay=0.3")
    syn.add_argument("--noise", choices=("default", "none"), default="default",
                     help="sensor noise (default: the figures in mintime/fit/synth.py)")
    syn.add_argument("--pedals", choices=PEDALS, default="noisy",
                     help="how the throttle and brake pedal force are logged: noisy (default: "
                          "with the sensor noise), clean (no noise, released exactly 0, full "
                          "throttle exactly 1) or quantised (no noise, throttle in steps of "
                          "1/255, brake pedal force in steps of 2 N)")
    syn.add_argument("--mass-error", metavar="PCT", type=float, default=0.0,
                     help=f"the car that drove is PCT %% heavier than the file (hidden; "
                          f"+-{MASS_ERROR_MAX:g} %%)")
    syn.add_argument("--jitter", metavar="S", type=float, default=0.0,
                     help=f"std of the timestamp error [s], 0..{JITTER_MAX:g}")
    syn.add_argument("--model-extra", metavar="NAME[=VALUE]", action="append", default=[],
                     help=f"the car differs from any vehicle file: {', '.join(EXTRAS)} (e.g. "
                          "--model-extra cornering_stiffness=0.9)")
    syn.add_argument("--seed", metavar="N", type=int, default=0, help="noise seed (default 0)")
    syn.add_argument("--gyros", action="store_true",
                     help="log the roll and pitch rates too (the model's quasi-static angles' "
                          "rates; a fit with them costs more)")
    syn.add_argument("--out", metavar="DIR", type=Path, required=True,
                     help="directory for MANOEUVRE.csv and truth.json")


def _rows(rows: list[tuple[str, str, int]]) -> list[str]:
    """Aligned ``label  value`` lines; rows are ``(label, value, indent)``."""
    width = max([LABEL_WIDTH] + [indent + len(label) + 2 for label, _, indent in rows])
    return [f"{' ' * indent}{label:<{width - indent}}{value}" for label, value, indent in rows]


def format_table(result: RunResult, out_dir: Path, info: dict) -> str:
    """The summary table printed after a successful solve."""
    ev, stats = result.event, result.solution.stats
    how = "mean of timed laps" if ev.score == "mean" else "sum of timed segments"
    vehicle = result.spec.path if result.spec.path is not None else "default"
    rows = [(f"elapsed time ({how})", f"{result.elapsed_time:.3f} s", 2)]
    rows += [(name, f"{t:.3f} s", 4) for name, t in result.lap_times.items()]
    rows += [
        ("max lateral acceleration", f"{info['max_lateral_accel_g']:.2f} g", 2),
        ("max longitudinal acceleration", f"{info['max_longitudinal_accel_g']:.2f} g", 2),
        ("max speed", f"{info['max_speed_kmh']:.1f} km/h", 2),
        ("solver", f"{stats['status']}, {stats['iterations']} iterations", 2),
    ]
    fallback = stats.get("fallback")
    if fallback:
        first = fallback["first"]
        rows.append(("", f"(first attempt {first['status']} after {first['iterations']} "
                         f"iterations: solved again with {FALLBACK_NAME})", 2))
    mirror = stats.get("mirror") or {}
    if mirror.get("resolved"):
        kept = "kept" if mirror["improved"] else "not better, first kept"
        rows.append(("", f"(laps differed by {100 * abs(mirror['asymmetry']):.1f} %: solved "
                         f"again from the faster lap's mirror image, {kept})", 2))
    rows += [
        ("build time (model, NLP, compiled code)", f"{info['build_time_s']:.1f} s", 2),
        (f"solve time ({runner.SOLVERS[info.get('solver', 'ipopt')]})",
         f"{info['solve_time_s']:.1f} s", 2),
        ("total time", f"{info['total_time_s']:.1f} s", 2),
        ("results", f"{out_dir}/", 2),
    ]
    return "\n".join([f"mintime solve {ev.name}  (vehicle: {vehicle})"] + _rows(rows))


def _previous_note(out_dir: Path) -> str:
    """Sentence about an earlier result left in ``out_dir`` by a failed solve ('' if none)."""
    try:
        created = json.loads((out_dir / "summary.json").read_text()).get("created", "unknown")
    except (OSError, ValueError, AttributeError):
        return ""
    return (f" The results in '{out_dir}' are from an earlier run (created {created}) and were "
            "left unchanged.")


def cmd_solve(args: argparse.Namespace, stdout: TextIO, stderr: TextIO) -> int:
    """``mintime solve``: load, check the output directory, solve, write, print."""
    event = get_event(args.event)
    spec = vehicle_model.load(args.vehicle)
    if args.compliant:
        spec = spec.with_values(compliance=True)
    out_dir = args.out if args.out is not None else Path("results") / event.name
    files.check_out_dir(out_dir, report.RESULT_FILES)
    print_warnings(spec, stderr)
    with files.out_lock(out_dir):   # a second run into the same --out is refused
        try:
            result = runner.run(event, spec, args.intervals, None if args.quiet else stderr,
                                untimed_weight=args.untimed_weight, max_time=args.max_time,
                                solver=args.solver)
        except SolveError as exc:
            raise SolveError(f"{exc}{_previous_note(out_dir)}") from None
        info = report.write_results(result, out_dir)
    print(format_table(result, out_dir, info), file=stdout)
    return 0


def print_warnings(spec, stderr: TextIO) -> None:
    """The vehicle file's soft-range warnings and defaulted keys, one line each, on stderr."""
    for text in getattr(spec, "warnings", []):
        print(f"mintime: warning: {text}", file=stderr)
    defaulted = list(getattr(spec, "defaulted", ()))
    if defaulted:
        print(f"mintime: note: defaulted (not in the vehicle file): {', '.join(defaulted)}",
              file=stderr)


def _change_cell(change: dict) -> str:
    """The 'change' column: in %, or in g where :func:`mintime.events.report.change` gives no %."""
    pct = change["change_pct"]
    return f"{pct:>+9.2f}%" if pct is not None else f"{change['change']:>+8.3f} g"


def format_comparison(info: dict) -> str:
    """The rigid-vs-compliant table (as the seed thesis' Table 2)."""
    r, c, d = info["rigid"], info["compliant"], info["difference"]
    head = f"  {'':34}{'rigid':>10}{'compliant':>11}{'change':>10}"
    rows = [("max radial acceleration [g]", "max_radial_accel_g"),
            ("mean radial acc., timed laps [g]", "mean_radial_accel_g"),
            ("max longitudinal acceleration [g]", "max_longitudinal_accel_g"),
            ("elapsed time [s]", "elapsed_time_s")]
    cells = [(label, r[key], c[key], d[key]) for label, key in rows]
    cells += [(f"  {lap} [s]", r["lap_times_s"][lap], c["lap_times_s"][lap], d[f"{lap} [s]"])
              for lap in r["lap_times_s"]]
    lines = [f"mintime compare {info['event']}", head]
    for label, a, b, change in cells:
        lines.append(f"  {label:<34}{a:>10.3f}{b:>11.3f}{_change_cell(change)}")
    th = info.get("thesis_table_2")
    if th:
        lines.append(f"  seed thesis (FST 05e): time {th['time_change_pct']:+.2f} %, max radial "
                     f"acceleration {th['radial_accel_change_pct']:+.2f} %")
    return "\n".join(lines)


def cmd_compare(args: argparse.Namespace, stdout: TextIO, stderr: TextIO) -> int:
    """``mintime compare``: rigid and compliant, the table, optionally the files."""
    event = get_event(args.event)
    spec = vehicle_model.load(args.vehicle)
    if args.out is not None:
        compare.check_out_dir(args.out)
    print_warnings(spec, stderr)
    with files.out_lock(args.out) if args.out is not None else contextlib.nullcontext():
        results = compare.solve_both(event, spec, args.intervals, None if args.quiet else stderr,
                                     args.untimed_weight, max_time=args.max_time)
        info = compare.write(results, args.out) if args.out is not None else \
            compare.comparison(results)
    print(format_comparison(info), file=stdout)
    return 0


def cmd_simulate(args: argparse.Namespace, stdout: TextIO) -> int:
    """``mintime simulate``: the skid-pad with given driver inputs, rigid and compliant."""
    event = get_event(args.event)
    if event.name != "skidpad":
        raise InputError(f"mintime simulate supports the skidpad event, not {event.name!r}")
    spec = vehicle_model.load(args.vehicle)
    if args.out is not None:
        files.check_out_dir(args.out, sim.LOG_FILES)
    if args.inputs == "constant":
        rigid_opt = runner.run(event, spec.with_values(compliance=False)).solution
        results = sim.both_cases(spec, event, None, rigid_opt)
    else:
        inputs = sim.read_inputs(args.inputs, sim.input_bounds(spec))
        results = sim.both_cases(spec, event, inputs)
    if args.out is not None:
        sim.write_logs(results, args.out)
    print(format_simulation(event.name, results), file=stdout)
    if args.out is not None:
        print(f"  runs written as logs (mintime log format): {args.out}/", file=stdout)
    return 0


def format_simulation(name: str, results: dict) -> str:
    """Rigid vs compliant table of two simulations; a value one case did not reach (it
    stopped, or no lap was completed) is shown as a dash."""
    r, c = results["rigid"], results["compliant"]
    lines = [f"mintime simulate {name}  ({r.description})",
             f"  {'':34}{'rigid':>10}{'compliant':>11}{'change':>10}"]

    def cell(v):
        return f"{v:.3f}" if v is not None else "-"

    def row(label, a, b, accel=False):
        shown = "" if a is None or b is None else _change_cell(report.change(a, b, accel))
        lines.append(f"  {label:<34}{cell(a):>10}{cell(b):>11}{shown}")
    row("max radial acceleration [g]", r.max_lateral_accel_g, c.max_lateral_accel_g, True)
    if r.entry_time is not None or c.entry_time is not None:
        row("start to the timing line [s]", r.entry_time, c.entry_time)
    n = max(len(r.lap_times), len(c.lap_times))
    for i in range(n):
        a, b = (x.lap_times[i] if i < len(x.lap_times) else None for x in (r, c))
        row(f"lap {i + 1} [s]" if n > 1 else "lap time [s]", a, b)
    if n == 0:
        lines.append("  no lap completed in the simulated time")
    for case, res in results.items():
        if res.stopped:
            lines.append(f"  {case} car: {res.stopped}: it left the states the model can be "
                         "integrated through (it spun, or a wheel locked or lifted); its rows "
                         "above are what it completed before")
    return "\n".join(lines)


def format_correlation(corr, spec, out_dir: Path | None) -> str:
    """The table printed by ``mintime correlate``."""
    fit = corr.fit
    dur = sum(log.t[-1] - log.t[0] for log in corr.logs)
    rates = sorted({round(m["mesh_rate_hz"], 1) for m in corr.mesh.values()})
    lines = [f"mintime correlate  (vehicle: {spec.path}; {len(corr.logs)} stretch(es), "
             f"{dur:.1f} s fitted, mesh {', '.join(f'{r:g}' for r in rates)} Hz)"]
    if synthetic(corr):
        lines.append(f"  {SYNTHETIC_NOTE}")
    lines.append(f"  {'channel':<24}{'RMS error':>14}{'NRMSE':>9}{'error/sigma':>13}"
                 f"{'sigma':>13}")
    for ch, m in corr.channels.items():
        unit = corr_unit(ch)
        lines.append(f"  {ch:<24}{m['rms']:>10.4g} {unit:<4}{100 * m['nrmse']:>7.2f} %"
                     f"{m['rms_over_sigma']:>11.2f}  {m['sigma']:>9.3g} {unit}")
    lines.append(f"  chi^2 per degree of freedom   {fit.chi2_per_dof:.3f}  ({fit.n_residuals} "
                 f"residuals, {fit.n_free:.0f} fitted values)")
    for name, info in corr.per_log.items():
        offs = ", ".join(f"{k.removeprefix('offset_')} {v['value']:+.4g} +- {v['stderr']:.2g}"
                         for k, v in info["offsets"].items())
        if offs:
            lines.append(f"  sensor offsets ({name}): {offs}")
    if corr.stretches:
        lines.append(f"  the model fails ({len(corr.stretches)} stretch(es), |residual| > "
                     f"{corr.options.threshold:g} sigma for >= {corr.options.min_duration:g} s):")
        for s in corr.stretches[:10]:
            lines.append(f"    {s['log']}: t {s['t_start']:.2f}-{s['t_end']:.2f} s, s "
                         f"{s['s_start']:.0f}-{s['s_end']:.0f} m, {3.6 * s['speed_mean']:.0f} "
                         f"km/h, mean |a_y| {s['abs_ay_mean'] / G:.2f} g: "
                         f"{', '.join(s['channels'])}")
    else:
        lines.append("  the model follows every channel within the threshold (no failing "
                     "stretch)")
    if corr.findings:
        lines.append("  where in the envelope (worst first; all in correlate.json):")
        lines += [f"    {f}" for f in corr.findings[:8]]
    if corr.candidates:
        lines += format_candidates(corr)
    if corr.added:
        lines += format_added(corr)
    st = fit.stats
    lines.append(f"  solver                         {st['status']}, {st['iterations']} "
                 f"iterations, IPOPT {st['solve_time_s']:.1f} s, total "
                 f"{corr.timings.get('total_s', st.get('solve_time_s', 0.0)):.1f} s")
    if out_dir is not None:
        lines.append(f"  results                        {out_dir}/")
    return "\n".join(lines)


def format_candidates(corr) -> list[str]:
    """The ranking (score statistic: first-order chi^2 drop, no refit), the refits of the top
    candidates (magnitude, 95 % interval, chi^2 drop) and the verdict."""
    lines = ["  candidate effects, ranked by score statistic (first-order chi^2 drop of freeing "
             "it), the top ones refitted:",
             f"    {'':3}{'effect':<22}{'statistic':>10}{'file value':>12}{'refit value':>13}"
             f"{'95 % interval':>24}{'chi^2 drop':>12}  look-alikes"]
    for r in corr.candidates[:8]:
        f = r.get("refit") or {}
        mark = "*" if f.get("significant") else " "
        if f.get("converged"):
            lo, hi = f["ci95"]
            fit = (f"{f['magnitude']:>13.4g}{lo:>13.4g} ..{hi:>9.4g}{f['chi2_drop']:>12.1f}"
                   + (" (limit)" if f["on_limit"] else ""))
        elif f:
            fit = f"{'not converged: ' + f['status']:>62}"
        else:
            fit = f"{'(one step ' + format(r['magnitude_one_step'], '.4g') + ')':>37}{'':>25}"
        off = {e["name"] for e in corr.catalogue if e.get("file_off")}
        held = f"{'off':>12}" if r["name"] in off else f"{r['value']:>12.4g}"
        test = " (profile)" if r.get("test") == "profile" else ""
        lines.append(f"    {r['rank']:>2}{mark}{r['name']:<22}{r['statistic']:>10.1f}"
                     f"{held}{fit}  {', '.join(r['look_alikes']) or '-'}{test}")
    if any(e.get("file_off") for e in corr.catalogue):
        lines.append("    off: the file has the effect's [effects] switch off; ranked in a build "
                     "with it on at its null (--add switches it on)")
    for e in corr.catalogue:
        if not e["ranked"]:
            lines.append(f"    not ranked: {e['name']}: {e['why']}")
    v = corr.verdict
    if v:
        lines.append(f"    * significant: {v['rule']}")
        lines.append(f"  verdict: {v['text']}")
    return lines


def format_added(corr) -> list[str]:
    """``--add``: the fitted value and the error per channel before and after."""
    a = corr.added
    lines = [f"  added {a['name']}: {a['parameter']} = {a['magnitude']:.5g} (95 % "
             f"{a['ci95'][0]:.4g} .. {a['ci95'][1]:.4g}), chi^2 drop {a['chi2_drop']:.1f}, "
             f"chi^2/dof {corr.fit.chi2_per_dof:.3f} -> {a['chi2_per_dof_after']:.3f}",
             *[f"    refitted with it (added before): {t['parameter']} = {t['magnitude']:.5g} "
               f"(95 % {t['ci95'][0]:.4g} .. {t['ci95'][1]:.4g})"
               for t in a["together"].values()],
             f"    {'channel':<24}{'NRMSE before':>14}{'after':>10}{'error/sigma after':>20}"]
    for ch, before in a["nrmse_before"].items():
        after = a["nrmse_after"].get(ch, float("nan"))
        lines.append(f"    {ch:<24}{100 * before:>12.2f} %{100 * after:>8.2f} %"
                     f"{a['rms_over_sigma_after'].get(ch, float('nan')):>20.2f}")
    lines.append(f"  written: vehicle_fitted.toml (your vehicle file with {a['parameter']} set; "
                 "correlate it again to see the next candidate)")
    return lines


def corr_unit(channel: str) -> str:
    """SI unit of a fitted log channel."""
    return BY_CHANNEL[channel].unit


def cmd_correlate(args: argparse.Namespace, stdout: TextIO, stderr: TextIO) -> int:
    """``mintime correlate``: read the logs, fit, print, write."""
    spec = vehicle_model.load(args.vehicle)
    sigma = {k: v for k, v in synth_assign(args.sigma, "--sigma").items()}
    for k, v in sigma.items():
        if not isinstance(v, float):
            raise InputError(f"--sigma {k}={v!r} must be a number [SI]")
    options = Options(mesh_rate=args.mesh_rate, min_speed=args.min_speed,
                      threshold=args.threshold, min_duration=args.min_duration,
                      sigma=sigma, offsets=not args.no_offsets,
                      offset_prior=synth_assign(args.offset_prior, "--offset-prior"),
                      candidates=args.rank or args.add is not None or bool(args.own),
                      add=args.add, own=tuple(args.own),
                      # --add alone refits only that effect; --rank refits the top ones
                      refit=0 if args.add and not args.rank else REFIT_TOP, jobs=args.jobs)
    options.check()
    options.check_own()
    out_dir = args.out if args.out is not None else Path("results") / "correlate"
    files.check_out_dir(out_dir, correlate_report.FILES, correlate_report.DIRS)
    cmap = read_channel_map(args.channels) if args.channels is not None else None
    logs = [piece for path in args.logs for piece in
            read_log(path, channel_map=cmap, tyre_radius=spec["tyre_radius"])]
    try:
        corr = cor.correlate(spec, logs, options, None if args.quiet else stderr)
    except FitNotConverged as exc:      # what the last iterate shows, flagged, then exit 3
        print("NOT CONVERGED: the figures below are IPOPT's last iterate, not a result\n" +
              format_correlation(exc.corr, spec, None), file=stdout)
        raise
    correlate_report.write(corr, spec, out_dir)
    print(format_correlation(corr, spec, out_dir), file=stdout)
    return 0


def synth_assign(items, what):
    """KEY=VALUE items as a dict (see :func:`mintime.fit.synth.parse_assignments`)."""
    return parse_assignments(items, what)


def cmd_synth(args: argparse.Namespace, stdout: TextIO) -> int:
    """``mintime synth``: a synthetic log of the project's own model."""
    spec = vehicle_model.load(args.vehicle)
    if args.manoeuvre not in synth.MANOEUVRES:
        raise InputError(f"unknown manoeuvre {args.manoeuvre!r}; give one of "
                         f"{', '.join(synth.MANOEUVRES)}")
    overrides = synth_assign(args.set, "--set")
    offsets = synth_assign(args.offset, "--offset")
    params = synth_assign(args.param, "--param")
    extras = {}
    for item in args.model_extra:
        name, sep, _ = item.partition("=")
        extras.update(synth_assign([item], "--model-extra") if sep else {name.strip(): None})
    files.check_out_dir(args.out, (f"{args.manoeuvre}.csv", "truth.json"))
    log, truth = synth.synth(spec, args.manoeuvre, overrides, args.noise == "default",
                             args.seed, offsets, mass_error=args.mass_error, jitter=args.jitter,
                             model_extra=extras, gyros=args.gyros, pedals=args.pedals,
                             **params)
    synth.write(args.out, args.manoeuvre, log, truth)
    ended = f"; {truth['ended']}" if truth.get("ended") else ""
    print(f"mintime synth {args.manoeuvre}: {truth['duration_s']:.2f} s at "
          f"{synth.RATE:g} Hz{ended} -> {args.out}/{args.manoeuvre}.csv ({synth.NOTE}); truth "
          f"in {args.out}/truth.json", file=stdout)
    return 0


def _parse(argv: Sequence[str] | None) -> argparse.Namespace | int:
    """Parsed arguments, or the exit code of argparse (--help, --version, usage errors)."""
    try:
        return build_parser().parse_args(argv)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 2)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit code.

    Parameters
    ----------
    argv : sequence of str, optional
        Arguments without the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 on success, 2 for bad input (including usage errors), 3 if the solver did not
        converge, 1 for other mintime errors, 130 if interrupted.
    """
    args = _parse(argv)
    if isinstance(args, int):
        return args
    try:
        if args.command in COMMANDS:
            return COMMANDS[args.command].run(args, sys.stdout, sys.stderr)
        if args.command == "simulate":
            return cmd_simulate(args, sys.stdout)
        if args.command == "correlate":
            return cmd_correlate(args, sys.stdout, sys.stderr)
        if args.command == "synth":
            return cmd_synth(args, sys.stdout)
        if args.command == "compare":
            return cmd_compare(args, sys.stdout, sys.stderr)
        return cmd_solve(args, sys.stdout, sys.stderr)
    except MintimeError as exc:
        print(f"mintime: error: {one_line(str(exc))}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("\nmintime: interrupted", file=sys.stderr)
        return 130


def one_line(message: str) -> str:
    """``message`` with its control characters written as escapes (``\\r``, ``\\n``, ``\\x1b``):
    an error is one line however its input was spelt (a file name or an argument holding a
    carriage return would otherwise split it)."""
    return re.sub(r"[\x00-\x1f\x7f]", lambda m: repr(m.group())[1:-1], message)


if __name__ == "__main__":
    sys.exit(main())
