"""Benchmark: a whole test day fitted and ranked -- wall time, peak memory, iterations per log.

Usage::

    python bench/bench_day.py [--repeat 1] [--no-rank] [--only-each] [--out FILE]

The day is eight SYNTHETIC logs (the default car's own model, :func:`mintime.fit.synth.synth`,
white sensor noise from fixed seeds, nothing hidden; about 4 minutes of driving): the
minimum-time acceleration and skid-pad runs, a coast-down, a step steer, and four ISO 4138
circles ramped in speed, both ways at R 20 m and at the skid-pad radius R 9.125 m (from
5 m/s) -- the set of ``tests/test_correlate_robust.py``'s day test. Each log is written
and read back as ``mintime correlate`` reads a file.

Cases, each in a subprocess of its own so that its peak resident memory (``ru_maxrss`` of
the child) is its own:

- ``each``: every log fitted alone (wall time, IPOPT iterations, chi^2/dof): no log over
  60 s, iterations not growing with the log's length;
- ``day``: the eight logs fitted together and, unless ``--no-rank``, the whole catalogue of
  candidate effects ranked and the top ones refitted (``Options(candidates=True)``): the
  whole day under 5 minutes on 2 cores and under 4 GB.

Times are medians over ``--repeat`` runs (the day's default is one run: it takes minutes);
the machine and the load average are printed, as by ``bench/bench_correlate.py``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import warnings
from pathlib import Path

from bench_correlate import load_average, machine

from mintime.fit import correlate as cor
from mintime.fit import synth
from mintime.fit.options import Options
from mintime.logs import read as logs
from mintime.logs.write import write_log
from ocp import parallel
from vehicle.model import load

DAY = [("acceleration", {}), ("skidpad", {}), ("coastdown", {}), ("step_steer", {}),
       ("steady_circle", {"radius": 20.0, "speed": 8.0, "ramp": 0.3}),
       ("steady_circle", {"radius": -20.0, "speed": 8.0, "ramp": 0.3}),
       ("steady_circle", {"radius": 9.125, "speed": 5.0, "ramp": 0.2}),
       ("steady_circle", {"radius": -9.125, "speed": 5.0, "ramp": 0.2})]
SEED = 40


def write_day(directory: Path) -> list[Path]:
    """The day's logs written as CSV files in ``directory`` (one per manoeuvre)."""
    spec = load(None)
    paths = []
    for k, (man, opts) in enumerate(DAY):
        log, _ = synth.synth(spec, man, {}, True, SEED + k, {}, **opts)
        path = directory / f"day_{k}_{man}.csv"
        write_log(path, log["time"], {c: v for c, v in log.items() if c != "time"},
                       [synth.NOTE, f"bench_day: {man} {opts}, seed {SEED + k}"])
        paths.append(path)
    return paths


def _tree_rss_gb() -> float:
    """Memory of this process and its children (the fit's forked workers): the sum of their
    proportional set sizes (``Pss`` of /proc/PID/smaps_rollup: a page shared by n processes
    -- the parent's memory inherited by a fork -- counts 1/n in each, so the sum is the
    memory the tree takes, which a sum of resident sizes would count n times)."""
    def pss(pid: str) -> float:
        try:
            for line in Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines():
                if line.startswith("Pss:"):
                    return float(line.split()[1]) / 1024**2
        except OSError:
            pass
        return 0.0
    me = str(os.getpid())
    try:
        kids = Path(f"/proc/{me}/task/{me}/children").read_text().split()
    except OSError:
        kids = []
    return pss(me) + sum(pss(k) for k in kids)


class TreePeak(threading.Thread):
    """The largest :func:`_tree_rss_gb` seen, sampled every 0.2 s while it runs (a peak
    shorter than that may be missed)."""

    def __init__(self):
        super().__init__(daemon=True)
        self.peak, self._halt = 0.0, threading.Event()

    def run(self) -> None:
        while not self._halt.wait(0.2):
            self.peak = max(self.peak, _tree_rss_gb())

    def stop(self) -> float:
        self._halt.set()
        self.join()
        return self.peak


def fit(paths: list[str], rank: bool) -> dict:
    """Correlate ``paths`` together (in this process, its independent solves on the cores of
    :func:`ocp.parallel.jobs`) and return the figures; ``peak_rss_gb`` is the whole process
    tree's (this process and its workers, proportional set sizes sampled every 0.2 s),
    ``peak_self_gb`` this process's own resident peak."""
    spec = load(None)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        pieces = [lg for p in paths for lg in logs.read_log(Path(p))]
    sampler = TreePeak()
    sampler.start()
    t0 = time.perf_counter()
    c = cor.correlate(spec, pieces, Options(candidates=rank, separate=False))
    wall = time.perf_counter() - t0
    self_gb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    out = {"wall_s": wall, "iterations": c.fit.stats["iterations"],
           "chi2_per_dof": c.fit.chi2_per_dof, "log_s": float(sum(lg.t[-1] - lg.t[0]
                                                                  for lg in pieces)),
           "timings": c.timings, "jobs": parallel.jobs(), "peak_self_gb": self_gb,
           "peak_rss_gb": max(sampler.stop(), self_gb)}
    if rank:
        out["verdict"] = c.verdict.get("text")
        out["significant"] = [r["name"] for r in c.candidates if r.get("significant")]
    return out


def in_child(paths: list[Path], rank: bool) -> dict:
    """:func:`fit` in a fresh Python process (its own peak memory)."""
    cmd = [sys.executable, __file__, "--child", *map(str, paths)] + (["--rank-child"]
                                                                      if rank else [])
    done = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed:\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def median_of(runs: list[dict]) -> dict:
    """The first run's figures with the wall time and peak memory their medians."""
    out = dict(runs[0])
    out["wall_s"] = statistics.median(r["wall_s"] for r in runs)
    out["peak_rss_gb"] = statistics.median(r["peak_rss_gb"] for r in runs)
    out["runs"] = len(runs)
    out["wall_s_each"] = [r["wall_s"] for r in runs]
    return out


def main() -> None:
    """Write the day, run the cases, print the table (see the module docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=1, help="runs per case (default 1)")
    ap.add_argument("--no-rank", action="store_true", help="fit the day without ranking")
    ap.add_argument("--only-each", action="store_true", help="only the logs one by one")
    ap.add_argument("--only-day", action="store_true", help="only the day, not each log")
    ap.add_argument("--jobs", type=int, default=None,
                    help="worker processes of the fit (default: the cores; MINTIME_JOBS)")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    ap.add_argument("--child", nargs="+", help=argparse.SUPPRESS)
    ap.add_argument("--rank-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(fit(args.child, args.rank_child)))
        return
    if args.repeat < 1:
        ap.error("--repeat must be at least 1")
    if args.jobs is not None:
        if args.jobs < 1:
            ap.error("--jobs must be at least 1")
        os.environ[parallel.ENV] = str(args.jobs)        # read by the children
    report = {"machine": machine(), "repeat": args.repeat, "each": {}}
    m = report["machine"]
    print(f"machine: nproc {m['nproc']}, {m['cpu_model']}, Python {m['python']}, CasADi "
          f"{m['casadi']}; load average {m['load_start']} at the start; fit jobs "
          f"{parallel.jobs()}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        paths = write_day(Path(tmp))
        for p in ([] if args.only_day else paths):
            f = median_of([in_child([p], False) for _ in range(args.repeat)])
            report["each"][p.stem] = f
            print(f"{p.stem:<28} {f['log_s']:6.1f} s of log  {f['wall_s']:7.1f} s  "
                  f"{f['iterations']:4d} iterations  chi2/dof {f['chi2_per_dof']:.3f}  "
                  f"{f['peak_rss_gb']:.2f} GB", flush=True)
        if not args.only_each:
            rank = not args.no_rank
            f = median_of([in_child(paths, rank) for _ in range(args.repeat)])
            report["day"] = f
            print(f"{'day (8 logs' + (', ranked)' if rank else ')'):<28} {f['log_s']:6.1f} s "
                  f"of log  {f['wall_s']:7.1f} s  {f['iterations']:4d} iterations  chi2/dof "
                  f"{f['chi2_per_dof']:.3f}  {f['peak_rss_gb']:.2f} GB", flush=True)
            if rank:
                print(f"verdict: {f['verdict']}")
    report["machine"]["load_end"] = load_average()
    print(f"load average {report['machine']['load_end']} at the end (nproc {m['nproc']}: "
          "more means the times are inflated by other processes)")
    if args.out:
        args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
