"""Benchmark: the sensitivity step of ``mintime sensitivities`` against one solve (median of runs).

Usage::

    python bench/bench_sensitivities.py [--repeat 3] [--events skidpad acceleration]
                                        [--intervals N] [--out FILE]

For each event (default car, default mesh unless ``--intervals``) and each of ``--repeat`` runs:
one cold solve (:func:`mintime.events.run.run`: ``build_s`` before IPOPT, ``solve_s`` IPOPT,
``total_s``)
and the sensitivities of its score to every parameter
(:func:`mintime.studies.sensitivities.compute`:
``sens_build_s`` the transcription and its structured derivatives, ``sens_kkt_s`` the KKT
assembly, factorisation, adjoint solve and mixed-derivative sweep, ``sens_indirect_s`` the
values that are no parameter: one model build each, and the derived-value chain).  For
comparison it times three warm-started re-solves at a parameter changed by 1e-4 (as the tests'
finite differences) and gives what central differences of every parameter would cost (2
re-solves each; an estimate from their median).  The medians over the runs are printed as a table and, with
``--out``, written as JSON.  The machine (CPUs, Python, CasADi) and the load average are
printed: on a shared machine the times are only as good as the load is low.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time

import casadi as ca

from mintime.events import run as runner
from mintime.studies.sensitivities import compute, transcription_of
from ocp.solve import Solver
from tracks.events import get_event
from vehicle import model as vehicle_model

HOT = {"warm_start_init_point": "yes", "mu_init": 1e-7, "warm_start_bound_push": 1e-9,
       "warm_start_mult_bound_push": 1e-9, "warm_start_slack_bound_push": 1e-9}
RESOLVE = ("mass", "cla", "lambda_mu_y")


def one_run(event_name: str, intervals: int | None) -> dict:
    """Times of one cold solve, its sensitivities and three warm re-solves [s]."""
    event = get_event(event_name)
    result = runner.run(event, vehicle_model.load(None), intervals)
    t0 = time.perf_counter()
    sens = compute(result)
    sens_total = time.perf_counter() - t0
    solver = Solver(transcription_of(result), HOT)
    warm = []
    for name in RESOLVE:
        v = result.solution.parameters[name]
        sol = solver.solve({name: v * (1 + 1e-4)}, warm=result.solution.warm)
        warm.append(sol.stats["solve_time_s"])
    return {"intervals": len(result.solution.mesh) - 1, "parameters": len(sens.gradient),
            "iterations": result.solution.stats["iterations"], **result.timings,
            "sens_build_s": sens.timings["build_s"], "sens_kkt_s": sens.timings["kkt_s"],
            "sens_indirect_s": sens.timings["indirect_s"],
            "sens_total_s": sens_total, "warm_resolve_s": statistics.median(warm),
            "variables": sens.kkt["variables"], "kept_rows": sens.kkt["kept_rows"]}


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print the table (and write ``--out``)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--events", nargs="+", default=["skidpad", "acceleration"])
    ap.add_argument("--intervals", type=int, default=None)
    ap.add_argument("--out", default=None)
    args = ap.parse_args(argv)
    print(f"machine: {os.cpu_count()} CPUs, {platform.processor() or platform.machine()}, "
          f"Python {platform.python_version()}, CasADi {ca.__version__}, "
          f"load average {os.getloadavg()[0]:.1f} (shared machine: times inflated)")
    table = {}
    for name in args.events:
        runs = [one_run(name, args.intervals) for _ in range(args.repeat)]
        med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        med["fd_all_estimate_s"] = 2 * med["parameters"] * med["warm_resolve_s"]
        table[name] = med
        print(f"{name}: {med['intervals']:.0f} intervals, {med['variables']:.0f} variables, "
              f"{med['parameters']:.0f} parameters, {med['iterations']:.0f} iterations "
              f"(median of {args.repeat})")
        print(f"  cold solve: build {med['build_s']:.2f} s, IPOPT {med['solve_s']:.2f} s, "
              f"total {med['total_s']:.2f} s")
        print(f"  sensitivities: derivatives {med['sens_build_s']:.2f} s, KKT "
              f"{med['sens_kkt_s']:.2f} s, values that are no parameter "
              f"{med['sens_indirect_s']:.2f} s, total {med['sens_total_s']:.2f} s "
              f"({med['sens_total_s'] / med['total_s']:.2f} x the cold solve)")
        print(f"  warm re-solve {med['warm_resolve_s']:.2f} s: central differences of every "
              f"parameter ~{med['fd_all_estimate_s']:.0f} s")
    if args.out:
        with open(args.out, "w") as fh:
            json.dump(table, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
