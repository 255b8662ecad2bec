"""Benchmark of ``mintime sweep``: warm against cold solves, and 1 against 2 workers.

1. A 1-D sweep of ``arb_front`` (``--cases`` values, default 20) on the skid-pad: the median
   wall time per case of the sweep's warm-started cases (one built problem, started from the
   solved neighbour's primal and dual values) against the median of cold solves of the same
   cases -- on the same built problem from the point-mass guess (IPOPT alone), and as separate
   ``mintime solve`` runs (``mintime.run.run``: build and solve).  Target: warm <= 40 % of cold.
2. The whole sweep's wall time with 1 worker (in this process) and with 2 (a LocalCluster,
   its start included), each in a fresh directory; the speed-up.
3. ``--big``: a 2-D sweep (``cla`` x ``arb_front``, 10 x 20 = 200 cases, coarse mesh) on a
   LocalCluster of 2 workers: each worker's peak resident memory after its first and its last
   cases (a growth would show as a rise between them).

Every figure is the median of ``--repeat`` runs.  The machine this runs on may be shared: the
times are then inflated and the speed-up lower than on an idle machine; say so when quoting.

    python bench/bench_sweep.py [--cases 20] [--intervals 60] [--repeat 1] [--big]
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from mintime import sweep_worker
from mintime.run import run
from mintime.sweep import sweep
from mintime.sweep_store import Store
from tracks.events import get_event
from vehicle.model import load


def _cases(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "cases").glob("*/summary.json"))]


def warm_vs_cold(values: list[float], intervals: int, tmp: Path, cold_count: int) -> dict:
    """Median per-case wall time: warm in the sweep, cold on the built problem, cold run()."""
    out = tmp / "warm"
    sweep("skidpad", None, {"arb_front": values}, out, workers=1, intervals=intervals)
    infos = _cases(out)
    warm = [i["case_total_time_s"] for i in infos if i["warm_from"]]
    iters_warm = [i["iterations"] for i in infos if i["warm_from"]]
    spec, event = load(None), get_event("skidpad")
    picks = values[1::max(1, len(values) // cold_count)][:cold_count]
    cold_built, cold_run, iters_cold = [], [], []
    for v in picks:      # cold on the problem the sweep built (the worker's cache)
        case = next(c for c in _case_objects(values, intervals) if c.overrides[0][1] == v)
        res = sweep_worker.solve_case(case, None)
        cold_built.append(res["total_time_s"])
        iters_cold.append(sum(a["iterations"] for a in res["attempts"]))
        t0 = time.perf_counter()
        run(event, spec.with_values(arb_front=v), intervals=intervals)
        cold_run.append(time.perf_counter() - t0)
    return {"warm_case_s": statistics.median(warm),
            "warm_iterations": statistics.median(iters_warm),
            "cold_built_case_s": statistics.median(cold_built),
            "cold_iterations": statistics.median(iters_cold),
            "cold_run_s": statistics.median(cold_run), "warm_cases": len(warm)}


def _case_objects(values: list[float], intervals: int):
    from mintime.sweep import _base
    from mintime.sweep_case import Axis, make_cases
    spec, event = load(None), get_event("skidpad")
    base = _base("skidpad", event, Path(spec.path), spec, False, intervals, 1.0)
    return make_cases([Axis("arb_front", tuple(values))], base)


def wall(values: list[float], intervals: int, tmp: Path, workers: int) -> float:
    """Wall time of the whole sweep in a fresh directory [s]."""
    out = tmp / f"wall{workers}-{time.monotonic_ns()}"
    t0 = time.perf_counter()
    sweep("skidpad", None, {"arb_front": values}, out, workers=workers, intervals=intervals)
    return time.perf_counter() - t0


def big(tmp: Path) -> dict:
    """200 cases on 2 workers: peak RSS per worker after its first and last 10 cases [MB]."""
    out = tmp / "big"
    t0 = time.perf_counter()
    res = sweep("skidpad", None, {"cla": "2.5:3.5:10", "arb_front": "8000:20000:20"}, out,
                workers=2, intervals=30)
    infos = {i["case_key"]: i for i in _cases(out)}
    store = Store(out, create=False)
    order = [r["key"] for r in store.rows()]          # the order the cases finished in
    store.close()
    by_worker: dict[str, list[float]] = {}
    for key in order:
        by_worker.setdefault(infos[key]["worker"], []).append(infos[key]["worker_peak_rss_mb"])
    return {"wall_s": time.perf_counter() - t0, "solved": int(np.isfinite(res.times()).sum()),
            "failed": len(res.failed()),
            "rss_mb": {w: (statistics.median(r[:10]), statistics.median(r[-10:]), len(r))
                       for w, r in by_worker.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--intervals", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--cold", type=int, default=5, help="cases solved cold for the comparison")
    ap.add_argument("--big", action="store_true", help="also the 200-case 2-D sweep")
    args = ap.parse_args()
    values = [8000.0 + 12000.0 * i / (args.cases - 1) for i in range(args.cases)]
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        runs = [warm_vs_cold(values, args.intervals, tmp / f"r{k}", args.cold)
                for k in range(args.repeat)]
        m = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        print(f"skid-pad, arb_front {args.cases} cases, {args.intervals} intervals "
              f"(median of {args.repeat} run(s); shared machine: times inflated)")
        print(f"  warm case (sweep)           {m['warm_case_s']:7.2f} s  "
              f"{m['warm_iterations']:.0f} iterations  ({m['warm_cases']:.0f} warm cases)")
        print(f"  cold case (built problem)   {m['cold_built_case_s']:7.2f} s  "
              f"{m['cold_iterations']:.0f} iterations  -> warm/cold "
              f"{100 * m['warm_case_s'] / m['cold_built_case_s']:.0f} %")
        print(f"  cold run() (build + solve)  {m['cold_run_s']:7.2f} s  -> warm/cold "
              f"{100 * m['warm_case_s'] / m['cold_run_s']:.0f} %")
        w1 = statistics.median(wall(values, args.intervals, tmp, 1) for _ in range(args.repeat))
        w2 = statistics.median(wall(values, args.intervals, tmp, 2) for _ in range(args.repeat))
        print(f"  wall time, 1 worker         {w1:7.1f} s")
        print(f"  wall time, 2 workers        {w2:7.1f} s  (LocalCluster start included)"
              f"  speed-up {w1 / w2:.2f}")
        if args.big:
            b = big(tmp)
            print(f"  200-case 2-D sweep (cla x arb_front, 30 intervals, 2 workers): "
                  f"{b['wall_s']:.0f} s, {b['solved']} solved, {b['failed']} failed")
            for w, (first, last, n) in b["rss_mb"].items():
                print(f"    worker {w}: {n} cases, peak RSS {first:.0f} MB after its first 10, "
                      f"{last:.0f} MB after its last 10")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
