"""Benchmark: IPOPT time, iterations and end-to-end time of the default events (median of runs).

Usage::

    python bench/bench.py [--repeats 3] [--scaling 60,120,240] [--out bench/results.json]

Reports, for the default car: the acceleration and skid-pad solves at the default mesh (NLP build
time, IPOPT wall time, iterations), how the skid-pad solve grows with the number of intervals, the
compliant skid-pad against the rigid one, the skid-pad with the score objective and for a wet
car, and the wall time of ``mintime solve skidpad`` end to end (plots included, a fresh process
each time).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mintime.events.run import DEFAULT_INTERVALS, run
from tracks.events import get_event
from vehicle.model import load


def solve_figures(event_name: str, intervals: int, repeats: int) -> dict:
    """Median build and solve time and the iterations of ``repeats`` solves."""
    spec, event = load(), get_event(event_name)
    rows = []
    for _ in range(repeats):
        r = run(event, spec, intervals=intervals)
        rows.append((r.timings["build_s"], r.solution.stats["solve_time_s"],
                     r.solution.stats["iterations"], r.elapsed_time))
    return {"event": event_name, "intervals": intervals,
            "build_s": statistics.median(x[0] for x in rows),
            "ipopt_s": statistics.median(x[1] for x in rows),
            "iterations": statistics.median(x[2] for x in rows),
            "elapsed_time_s": rows[0][3], "runs": len(rows)}


def variant_figures(repeats: int) -> dict:
    """Skid-pad variants beyond the default: the score objective (``untimed_weight`` 0.02) and
    a wet car (friction scalings 0.6): median IPOPT time and iterations, and whether the
    lap-symmetry check solved again."""
    spec, event = load(), get_event("skidpad")
    cases = {"score_objective": ({}, 0.02),
             "wet_lambda_0.6": ({"lambda_mu_x": 0.6, "lambda_mu_y": 0.6}, 1.0)}
    out = {}
    for name, (values, weight) in cases.items():
        rows = [run(event, spec.with_values(**values), untimed_weight=weight)
                for _ in range(repeats)]
        out[name] = {"ipopt_s": statistics.median(r.solution.stats["solve_time_s"] for r in rows),
                     "iterations": statistics.median(r.solution.stats["iterations"] for r in rows),
                     "elapsed_time_s": rows[0].elapsed_time,
                     "mirror": rows[0].solution.stats.get("mirror")}
    return out


def compliance_figures(repeats: int) -> dict:
    """Skid-pad rigid, compliant from cold, and compliant started from the rigid optimum (as
    ``mintime compare`` does): median IPOPT time and iterations."""
    spec, event = load(), get_event("skidpad")
    rows = {"rigid": [], "compliant_cold": [], "compliant_from_rigid": []}
    for _ in range(repeats):
        rigid = run(event, spec)
        cold = run(event, spec.with_values(compliance=True))
        warm = run(event, spec.with_values(compliance=True), start=rigid.solution)
        for key, r in (("rigid", rigid), ("compliant_cold", cold),
                       ("compliant_from_rigid", warm)):
            rows[key].append((r.solution.stats["solve_time_s"], r.solution.stats["iterations"],
                              r.elapsed_time))
    return {k: {"ipopt_s": statistics.median(x[0] for x in v),
                "iterations": statistics.median(x[1] for x in v), "elapsed_time_s": v[0][2]}
            for k, v in rows.items()}


def end_to_end(repeats: int) -> float:
    """Median wall time of ``mintime solve skidpad`` in a fresh process [s]."""
    times = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            subprocess.run([sys.executable, "-m", "mintime.cli", "solve", "skidpad", "--quiet",
                            "--out", str(Path(tmp) / "out")], check=True, stdout=subprocess.DEVNULL)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--scaling", default="60,120,240", help="skid-pad intervals to time")
    ap.add_argument("--out", type=Path, default=None, help="write the figures as JSON here")
    args = ap.parse_args()
    report = {"machine": {"cpu_count": os.cpu_count(), "platform": platform.platform(),
                          "python": platform.python_version()}, "solves": []}
    for name in ("acceleration", "skidpad"):
        report["solves"].append(solve_figures(name, DEFAULT_INTERVALS[name], args.repeats))
        print(json.dumps(report["solves"][-1]), flush=True)
    report["scaling"] = []
    for n in (int(x) for x in args.scaling.split(",") if x):
        report["scaling"].append(solve_figures("skidpad", n, 1))
        print(json.dumps(report["scaling"][-1]), flush=True)
    report["compliance"] = compliance_figures(args.repeats)
    print(json.dumps(report["compliance"]), flush=True)
    report["variants"] = variant_figures(args.repeats)
    print(json.dumps(report["variants"]), flush=True)
    report["end_to_end_skidpad_s"] = end_to_end(args.repeats)
    print(json.dumps({"end_to_end_skidpad_s": report["end_to_end_skidpad_s"]}))
    if args.out:
        args.out.write_text(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
