"""Benchmark: build, IPOPT and total time, iterations and chi^2/dof of correlate (median of runs).

Usage::

    python bench/bench_correlate.py [--repeat 3] [--quick] [--rank] [--only CASE]
                                    [--hidden KEY=VALUE ...] [--out FILE]

The logs are synthetic: the default car's minimum-time skid-pad run replayed by the
time-domain model (:func:`mintime.fit.synth.model_run`, made once; the car of ``--hidden``
values if given, e.g. ``--hidden cla=2.2`` as the shipped example logs), with sensor noise
and offsets from fixed seeds (:func:`mintime.fit.synth.add_sensor_errors`). Every log is written
with :func:`mintime.logs.write.write_log` to a temporary directory and read back with
:func:`mintime.logs.read.read_log`, as ``mintime correlate`` reads a file. Each case is then
fitted against the default car with the default :class:`mintime.fit.options.Options`:

- ``one log``: the skid-pad log at 100 Hz (21.5 s: entry, four laps, exit);
- ``six logs``: six skid-pad logs with their own seeds and sensor offsets fitted together
  (about 130 s of driving, offsets fitted per log);
- ``cut to N s``: the first N = 5, 10, 15, 20 s of the one log (``dataclasses.replace`` on
  the Log): how iterations and times grow with the log's length.

For each case it reports the median over ``--repeat`` runs of the build time (least-squares
problem, transcription and solver with its compiled derivatives, from the cache in
``~/.cache/mintime`` after the first run on a machine), the IPOPT time, the time after IPOPT
(``post``: the covariance of the offsets by sparse QR of the KKT matrix, the hat-matrix trace
and the analysis) and the total; and the iterations, chi^2 per degree of freedom and the number
of residuals of the first run. ``--quick`` runs only the one log, once. The machine (CPUs, CPU
model, Python, CasADi, NumPy) and the load average are printed: on a shared machine the times
are only as good as the load is low; iterations, chi^2/dof and residual counts do not depend
on it.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import platform
import statistics
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np

from mintime.fit import synth
from mintime.fit.correlate import correlate
from mintime.fit.options import Options
from mintime.fit.result import Correlation
from mintime.logs.channels import Log
from mintime.logs.read import read_log
from mintime.logs.write import write_log
from vehicle.model import load
from vehicle.parameters import VehicleSpec

SEED = 1
OFFSETS = {"ay": 0.1, "steering_wheel_angle": 0.005}   # m/s^2, rad: as the example logs
# Six logs: their own seeds and sensor offsets (a_y in m/s^2, steering wheel angle in rad).
SIX = [(11 + k, {"ay": ay, "steering_wheel_angle": sw}) for k, (ay, sw) in enumerate(
    [(0.1, 0.005), (-0.2, 0.0), (0.3, -0.01), (0.0, 0.017), (-0.1, -0.005), (0.2, 0.01)])]
CUTS = (5.0, 10.0, 15.0, 20.0)   # s


def machine() -> dict:
    """The machine the figures were taken on: CPUs, CPU model, Python, CasADi and NumPy."""
    model = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    return {"nproc": usable or os.cpu_count(), "cpu_count": os.cpu_count(), "cpu_model": model,
            "platform": platform.platform(), "python": platform.python_version(),
            "casadi": ca.__version__, "numpy": np.__version__,
            "jit": os.environ.get("MINTIME_JIT", "1") != "0", "load_start": load_average()}


def load_average() -> float | None:
    """The 1-minute load average (other processes share the CPUs: times above nproc are
    inflated), or None where the platform has none."""
    try:
        return round(os.getloadavg()[0], 2)
    except (AttributeError, OSError):
        return None


def make_log(run: dict, seed: int, offsets: dict[str, float], name: str,
             directory: Path) -> Log:
    """A synthetic log of ``run`` with noise (``seed``) and ``offsets``, through the file.

    Parameters
    ----------
    run : dict
        A noise-free model run (:func:`mintime.fit.synth.model_run`).
    seed : int
        Seed of the sensor noise.
    offsets : dict
        Log channel -> constant sensor offset [SI].
    name : str
        The file's stem, which becomes the log's name.
    directory : Path
        Where the CSV file is written.

    Returns
    -------
    Log
        The log as :func:`mintime.logs.read.read_log` reads it (one piece).
    """
    ch = synth.add_sensor_errors(run, np.random.default_rng(seed), True, offsets)
    path = directory / f"{name}.csv"
    write_log(path, ch["time"], {k: v for k, v in ch.items() if k != "time"},
              [synth.NOTE, f"bench_correlate: seed {seed}; offsets {offsets}"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pieces = read_log(path)
    if len(pieces) != 1:
        raise RuntimeError(f"{path}: read as {len(pieces)} pieces, expected one")
    return pieces[0]


def cut(log: Log, seconds: float) -> Log:
    """The first ``seconds`` of ``log``, as a Log of its own (named ``<name>_<seconds>s``)."""
    keep = log.t <= log.t[0] + seconds + 1e-9
    return dataclasses.replace(log, name=f"{log.name}_{seconds:g}s", t=log.t[keep],
                               channels={c: v[keep] for c, v in log.channels.items()})


def figures(spec: VehicleSpec, logs: list[Log], repeat: int, rank: bool = False) -> dict:
    """Median times and the fit figures of ``repeat`` correlations of ``logs`` against ``spec``.

    Parameters
    ----------
    spec : VehicleSpec
        The car the logs are fitted with.
    logs : list of Log
        The logs, fitted together.
    repeat : int
        Number of runs; times are their medians.

    Returns
    -------
    dict
        ``build_s``, ``ipopt_s``, ``post_s``, ``total_s`` (medians, s), ``iterations``,
        ``chi2_per_dof``, ``n_residuals``, ``status`` (of the first run), ``log_s`` (the
        logs' total duration, s), ``runs``.
    """
    runs: list[Correlation] = [correlate(spec, logs, Options(candidates=rank))
                               for _ in range(repeat)]
    first = runs[0]

    def median(key: str) -> float:
        return statistics.median(c.timings[key] for c in runs)

    post = statistics.median(c.timings["total_s"] - c.timings["build_s"] - c.timings["solve_s"]
                             for c in runs)
    iterations = sorted({c.fit.stats["iterations"] for c in runs})
    return {"logs": len(logs), "log_s": float(sum(log.t[-1] - log.t[0] for log in logs)),
            "build_s": median("build_s"), "ipopt_s": median("solve_s"), "post_s": post,
            "total_s": median("total_s"), "iterations": first.fit.stats["iterations"],
            "iterations_seen": iterations, "chi2_per_dof": first.fit.chi2_per_dof,
            "n_residuals": first.fit.n_residuals, "status": first.fit.stats["status"],
            "runs": len(runs), **(_rank_figures(runs) if rank else {})}


def _rank_figures(runs: list[Correlation]) -> dict:
    """With ``--rank``: the score test's and the refits' median times, the refits' iterations,
    and the ranking's cost in base fits (build + IPOPT of the base fit)."""
    rank = statistics.median(c.timings["rank_s"] for c in runs)
    refit = statistics.median(c.timings["refit_s"] for c in runs)
    base = statistics.median(c.timings["build_s"] + c.timings["solve_s"] for c in runs)
    first = runs[0]
    return {"rank_s": rank, "refit_s": refit, "rank_in_base_fits": rank / base,
            "rank_and_refit_in_base_fits": (rank + refit) / base,
            "refit_iterations": [r["refit"].get("iterations") for r in first.candidates
                                 if "refit" in r], "candidates": len(first.candidates),
            "verdict": first.verdict.get("text")}


HEADER = (f"{'case':<16}{'logs':>5}{'log [s]':>9}{'build [s]':>11}{'IPOPT [s]':>11}"
          f"{'post [s]':>10}{'total [s]':>11}{'iter':>6}{'chi2/dof':>10}{'n_resid':>9}")


def row(name: str, f: dict) -> str:
    """One line of the table."""
    it = f"{f['iterations']}" + ("*" if len(f["iterations_seen"]) > 1 else "")
    return (f"{name:<16}{f['logs']:>5}{f['log_s']:>9.1f}{f['build_s']:>11.2f}"
            f"{f['ipopt_s']:>11.2f}{f['post_s']:>10.2f}{f['total_s']:>11.2f}{it:>6}"
            f"{f['chi2_per_dof']:>10.3f}{f['n_residuals']:>9d}")


def main() -> None:
    """Run the cases and print the table (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", "--repeats", dest="repeat", type=int, default=3,
                    help="runs per case; times are their medians (default 3)")
    ap.add_argument("--quick", action="store_true", help="only the one skid-pad log, once")
    ap.add_argument("--hidden", nargs="*", default=[], metavar="KEY=VALUE",
                    help="vehicle values of the car that 'drove' the logs (default: the "
                         "default car itself, so the model is right)")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    ap.add_argument("--only", default=None, metavar="CASE",
                    help="run only the cases whose name contains this ('one', 'six', 'cut')")
    ap.add_argument("--rank", action="store_true",
                    help="also rank the candidate effects and refit the top ones (issue 8: the "
                         "ranking must cost less than three base fits)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    repeat = 1 if args.quick else args.repeat
    report = {"machine": machine(), "repeat": repeat, "cases": {}}
    m = report["machine"]
    print(f"machine: nproc {m['nproc']} (of {m['cpu_count']}), {m['cpu_model']}, "
          f"{m['platform']}")
    print(f"         Python {m['python']}, CasADi {m['casadi']}, NumPy {m['numpy']}, "
          f"compiled derivatives {'on' if m['jit'] else 'off (MINTIME_JIT=0)'}; "
          f"load average {m['load_start']} at the start")
    spec = load(None)
    hidden = synth.parse_assignments(args.hidden, "--hidden")
    report["hidden"] = hidden
    print(f"logs: synthetic skid-pad, car {hidden or 'as the file'}, fitted against the "
          f"default car; median of {repeat} run(s)", flush=True)
    run = synth.model_run(spec.with_values(**hidden) if hidden else spec, "skidpad")
    if run["_stopped"]:
        sys.exit(f"the skid-pad run could not be replayed: {run['_stopped']}")
    with tempfile.TemporaryDirectory() as tmp:
        base = make_log(run, SEED, OFFSETS, "skidpad", Path(tmp))
        cases = {"one log": [base]}
        if not args.quick:
            cases["six logs"] = [make_log(run, seed, off, f"skidpad_seed{seed}", Path(tmp))
                                 for seed, off in SIX]
            cases.update({f"cut to {s:g} s": [cut(base, s)] for s in CUTS})
    if args.only:
        cases = {k: v for k, v in cases.items() if args.only in k}
        if not cases:
            ap.error(f"--only {args.only!r} matches no case")
    for name, logs in cases.items():
        report["cases"][name] = figures(spec, logs, repeat, args.rank)
        print(json.dumps({"case": name, **report["cases"][name]}), flush=True)
    print()
    print(HEADER)
    for name, f in report["cases"].items():
        print(row(name, f))
    print("post: after IPOPT (covariance by sparse QR, hat-matrix trace, analysis); "
          "* iterations differed between runs")
    report["machine"]["load_end"] = load_average()
    print(f"load average {report['machine']['load_start']} at the start, "
          f"{report['machine']['load_end']} at the end (nproc {m['nproc']}: more means the "
          "times are inflated by other processes)")
    if args.out:
        args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
