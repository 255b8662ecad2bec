"""Benchmark of ``mintime sweep``: warm against cold solves, and 1 against 2 workers.

1. A 1-D sweep of ``arb_front`` (``--cases`` values, default 20) on the skid-pad: the median
   time per case of warm-started cases (one built problem, started from the solved
   neighbour's primal and dual values) against cold solves of the same cases on the same
   built problem from the point-mass guess, each pair solved one after the other (so that
   both see the same load), and against separate ``mintime solve`` runs
   (``mintime.events.run.run``: build and solve); then the sweep itself (files, table).  Target:
   warm <= 40 % of cold.
2. The whole sweep's wall time with 1 worker (in this process) and with 2 (forked worker
   processes, the default, or with ``--pool local`` a Dask LocalCluster, its start included),
   each in a fresh directory and building its problem anew, the runs interleaved; the
   speed-up.
3. ``--parts scaling``: the same with ``--scaling`` case counts over the same range (default
   20, 40, 80), and Amdahl's law for them from the 1-worker run's own figures: the first
   case's build b and cold solve c, the warm cases' mean w and the serial rest s (the wall time
   less every case's), and the 2-worker run's cold cases c2 (summed).  Two workers must each
   start one case cold (nothing is solved yet to start from), so at best they take
   (c2 + (n-2) w) / 2 of solving: the speed-up is at most (c + (n-1) w) / ((c2 + (n-2) w) / 2)
   with no serial time at all, and with s and b added to both; and the s + b that would still
   allow the target 1.7.
4. ``--parts extend``: a sweep of 10 values refined to 19 (the 9 midpoints added) in the same
   directory with 1 worker, the new cases starting from the first run's solutions
   (``warm.npz``), against the same with those files deleted (every new start then is cold
   until a new case is solved): wall time and iterations of the extension.
5. ``--parts big``: a 2-D sweep (``cla`` x ``arb_front``, 10 x 20 = 200 cases, coarse mesh) on a
   LocalCluster of 2 workers: each worker's peak resident memory after its first and its last
   cases (a growth would show as a rise between them).

Every figure is the median of ``--repeat`` runs.  The machine this runs on may be shared: the
times are then inflated and the speed-up lower than on an idle machine; say so when quoting.

    python bench/bench_sweep.py [--cases 20] [--intervals 60] [--repeat 1]
                                [--parts paired,wall,scaling,extend,big] [--scaling 20,40,80]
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

from mintime.events.run import run
from mintime.studies import sweep_worker
from mintime.studies.sweep import sweep
from mintime.studies.sweep_store import Store
from tracks.events import get_event
from vehicle.model import load


def _cases(out: Path) -> list[dict]:
    return [json.loads(p.read_text()) for p in sorted((out / "cases").glob("*/summary.json"))]


def _warm(out: dict, case) -> dict:
    return {"structure": out["structure"], "from": case.key, **out["solution"].warm}


def warm_vs_cold(values: list[float], intervals: int, tmp: Path, cold_count: int) -> dict:
    """Per case: warm from the previous case's solution and, for ``cold_count`` of them, cold
    from the point-mass guess on the same built problem right after (paired, so that both see
    the same load on a shared machine); then a cold ``run()`` (build and solve) of each of
    those.  Medians of the worker's wall time per case, of IPOPT's, and of the iterations."""
    cases = _case_objects(values, intervals)
    prev = sweep_worker.solve_case(cases[0], None)          # builds the problem
    picks = set(range(1, len(cases), max(1, (len(cases) - 1) // cold_count))[:cold_count])
    warm, cold, ratio, runs = [], [], [], []
    spec, event = load(None), get_event("skidpad")
    for i, case in enumerate(cases[1:], start=1):
        out = sweep_worker.solve_case(case, _warm(prev, cases[i - 1]))
        warm.append(out)
        if i in picks:
            c = sweep_worker.solve_case(case, None)
            cold.append(c)
            ratio.append(out["total_time_s"] / c["total_time_s"])
            t0 = time.perf_counter()
            run(event, spec.with_values(arb_front=values[i]), intervals=intervals)
            runs.append(time.perf_counter() - t0)
        prev = out

    def med(outs, what):
        if what == "iterations":
            return statistics.median(sum(a["iterations"] for a in o["attempts"]) for o in outs)
        if what == "ipopt":
            return statistics.median(sum(a["solve_time_s"] for a in o["attempts"]) for o in outs)
        return statistics.median(o["total_time_s"] for o in outs)
    out_dir = tmp / "sweep"
    t0 = time.perf_counter()
    sweep("skidpad", None, {"arb_front": values}, out_dir, workers=1, intervals=intervals)
    in_sweep = [i["case_total_time_s"] for i in _cases(out_dir) if i["warm_from"]]
    return {"warm_case_s": med(warm, "total"), "warm_ipopt_s": med(warm, "ipopt"),
            "warm_iterations": med(warm, "iterations"), "cold_case_s": med(cold, "total"),
            "cold_ipopt_s": med(cold, "ipopt"), "cold_iterations": med(cold, "iterations"),
            "paired_ratio": statistics.median(ratio), "cold_run_s": statistics.median(runs),
            "sweep_warm_case_s": statistics.median(in_sweep)}


def _case_objects(values: list[float], intervals: int):
    from mintime.studies.sweep import _base
    from mintime.studies.sweep_case import Axis, make_cases
    spec, event = load(None), get_event("skidpad")
    base = _base("skidpad", event, Path(spec.path), spec, False, intervals, 1.0)
    return make_cases([Axis("arb_front", tuple(values))], base)


def wall(values: list[float], intervals: int, tmp: Path, workers: int,
         scheduler: str | None = None) -> tuple[float, float]:
    """Wall time of the whole sweep in a fresh directory [s], and the CPU time of the busiest
    worker's solves [s] (what the wall time would be on idle cores, less start-up)."""
    out = tmp / f"wall{workers}-{time.monotonic_ns()}"
    sweep_worker._GROUPS.clear()          # every run builds its problem, as a fresh process does
    t0 = time.perf_counter()
    sweep("skidpad", None, {"arb_front": values}, out, workers=workers, intervals=intervals,
          scheduler=scheduler)
    cpu: dict[str, float] = {}
    for info in _cases(out):
        cpu[info["worker"]] = cpu.get(info["worker"], 0.0) + info["case_cpu_time_s"]
    return time.perf_counter() - t0, max(cpu.values())


TARGET = 1.7       # issue 9's speed-up of 2 workers over 1


def _ipopt_s(info: dict) -> float:
    return sum(a["solve_time_s"] for a in info["attempts"])


def amdahl(one: Path, wall_1: float, two: Path) -> dict:
    """Amdahl's law for 2 workers from the sweeps in ``one`` (1 worker, wall time ``wall_1``
    [s]) and ``two`` (2 workers).

    A warm case takes ``w`` (the 1-worker run's mean), of which ``o`` is outside IPOPT; a cold
    case its IPOPT time plus ``o``: ``c`` for the 1-worker run's first case, ``c2`` summed over
    the 2-worker run's cold cases (one per worker).  The rest of the first case is the build
    ``b``, the rest of the 1-worker wall time the serial rest ``s``.  Returns these and the
    speed-up bounds without and with ``s`` and ``b`` (see the module's docstring)."""
    infos, infos_2 = _cases(one), _cases(two)
    first = [i for i in infos if not i["warm_from"]]
    warm = [i for i in infos if i["warm_from"]]
    cold_2 = [i for i in infos_2 if not i["warm_from"]]
    if len(first) != 1 or not warm or len(infos_2) != len(infos):
        raise RuntimeError(f"expected one cold case and {len(infos) - 1} warm ones with 1 worker "
                           f"and as many cases with 2, got {len(first)} cold, {len(warm)} warm "
                           f"and {len(infos_2)}")
    n = len(infos)
    w = statistics.fmean(i["case_total_time_s"] for i in warm)
    o = statistics.fmean(i["case_total_time_s"] - _ipopt_s(i) for i in warm)
    c = _ipopt_s(first[0]) + o
    b = first[0]["case_total_time_s"] - c
    c2 = sum(_ipopt_s(i) + o for i in cold_2)
    s = wall_1 - sum(i["case_total_time_s"] for i in infos)
    serial, parallel = c + (n - 1) * w, (c2 + (n - len(cold_2)) * w) / 2
    return {"b": b, "c": c, "w": w, "s": s, "c2": c2, "cold_2": len(cold_2),
            "bound": serial / parallel, "bound_serial": (s + b + serial) / (s + b + parallel),
            "allowed": (serial - TARGET * parallel) / (TARGET - 1.0)}


def scaling(args, tmp: Path) -> list[dict]:
    """Per case count: the median wall times with 1 and 2 workers, and :func:`amdahl`'s figures
    (medians over the runs)."""
    rows = []
    for n in (int(k) for k in args.scaling.split(",")):
        values = [8000.0 + 12000.0 * i / (n - 1) for i in range(n)]
        r1, r2, model = [], [], []
        for _ in range(args.repeat):
            r1.append(wall(values, args.intervals, tmp, 1)[0])
            r2.append(wall(values, args.intervals, tmp, 2)[0])
            model.append(amdahl(_last(tmp, 1), r1[-1], _last(tmp, 2)))
        m = {k: statistics.median(x[k] for x in model) for k in model[0]}
        rows.append({"cases": n, "wall_1": statistics.median(r1),
                     "wall_2": statistics.median(r2), **m})
    return rows


def _last(tmp: Path, workers: int) -> Path:
    """The newest ``wall()`` directory of ``workers``."""
    return max(tmp.glob(f"wall{workers}-*"), key=lambda p: int(p.name.split("-")[1]))


def extend(tmp: Path, intervals: int, keep_files: bool) -> tuple[float, int, int]:
    """10 ``arb_front`` values, then 19 in the same directory: the second run's wall time [s],
    its iterations in all and its cold starts."""
    out = tmp / f"extend-{time.monotonic_ns()}"
    sweep_worker._GROUPS.clear()
    sweep("skidpad", None, {"arb_front": "8000:20000:10"}, out, workers=1, intervals=intervals)
    if not keep_files:
        for path in (out / "cases").glob("*/warm.npz"):
            path.unlink()
    sweep_worker._GROUPS.clear()          # as a new process: the build is in the time
    t0 = time.perf_counter()
    res = sweep("skidpad", None, {"arb_front": "8000:20000:19"}, out, workers=1,
                intervals=intervals)
    wall_s = time.perf_counter() - t0
    store = Store(out, create=False)
    order = store.rows()[10:]                # the extension's cases, in the order they finished
    store.close()
    if res.already != 10 or len(order) != 9:
        raise RuntimeError(f"the 19 values did not hold the first 10 ({res.already} found)")
    return (wall_s, sum(r["iterations"] for r in order),
            sum(1 for r in order if r["warm_from"] is None))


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


def report_paired(args, values: list[float], tmp: Path) -> None:
    runs = [warm_vs_cold(values, args.intervals, tmp / f"r{k}", args.cold)
            for k in range(args.repeat)]
    m = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
    print(f"skid-pad, arb_front {args.cases} cases, {args.intervals} intervals "
          f"(median of {args.repeat} run(s); shared machine: times inflated)")
    print(f"  warm case, from its neighbour {m['warm_case_s']:7.2f} s  (IPOPT "
          f"{m['warm_ipopt_s']:.2f} s, {m['warm_iterations']:.0f} iterations)")
    print(f"  cold case, same built problem {m['cold_case_s']:7.2f} s  (IPOPT "
          f"{m['cold_ipopt_s']:.2f} s, {m['cold_iterations']:.0f} iterations)")
    print(f"  warm / cold, paired            {100 * m['paired_ratio']:6.0f} %  (IPOPT alone "
          f"{100 * m['warm_ipopt_s'] / m['cold_ipopt_s']:.0f} %)")
    print(f"  cold run() (build + solve)    {m['cold_run_s']:7.2f} s  -> warm / cold "
          f"{100 * m['warm_case_s'] / m['cold_run_s']:.0f} %")
    print(f"  warm case inside the sweep    {m['sweep_warm_case_s']:7.2f} s  (worker time)")


def report_wall(args, values: list[float], tmp: Path) -> None:
    r1, r2 = [], []
    for _ in range(args.repeat):              # interleaved: both see the same phases of load
        r1.append(wall(values, args.intervals, tmp, 1))
        r2.append(wall(values, args.intervals, tmp, 2, "local" if args.pool == "local" else None))
    (w1, c1), (w2, c2) = ([statistics.median(x) for x in zip(*r)] for r in (r1, r2))
    print(f"skid-pad, arb_front {args.cases} cases, {args.intervals} intervals, whole sweep "
          f"(median of {args.repeat} run(s); shared machine)")
    print(f"  wall time, 1 worker           {w1:7.1f} s  (CPU of the solves {c1:.1f} s)")
    start = "LocalCluster start" if args.pool == "local" else "build before the fork"
    print(f"  wall time, 2 workers          {w2:7.1f} s  ({args.pool} pool, {start} included; "
          f"CPU of the busiest worker {c2:.1f} s)")
    print(f"  speed-up                      {w1 / w2:7.2f}  (wall)   {c1 / c2:.2f} (CPU of the "
          "busiest worker: idle cores)")


def report_scaling(args, values: list[float], tmp: Path) -> None:
    rows = scaling(args, tmp)
    print(f"skid-pad, arb_front 8000-20000 N/m, {args.intervals} intervals, 1 against 2 workers "
          f"(median of {args.repeat} run(s); shared machine)")
    print("  cases  wall 1  wall 2  speed-up | 1 worker: build b  cold c  warm w  serial s | "
          "2 workers: cold c2 | bound: s = b = 0  measured | s + b allowed for "
          f"{TARGET}")
    for r in rows:
        print(f"  {r['cases']:5d} {r['wall_1']:6.2f} s {r['wall_2']:5.2f} s "
              f"{r['wall_1'] / r['wall_2']:7.2f}  | {r['b']:15.2f} s {r['c']:5.2f} s "
              f"{r['w']:5.3f} s {r['s']:6.2f} s | {r['c2']:9.2f} s ({r['cold_2']:.0f}) | "
              f"{r['bound']:15.2f} {r['bound_serial']:9.2f} | {r['allowed']:8.2f} s")


def report_extend(args, values: list[float], tmp: Path) -> None:
    runs = {keep: [extend(tmp, args.intervals, keep) for _ in range(args.repeat)]
            for keep in (True, False)}
    print(f"skid-pad, arb_front 10 values refined to 19, {args.intervals} intervals, 1 worker "
          f"(median of {args.repeat} run(s); shared machine)")
    for keep, label in ((True, "from the first run's warm.npz"), (False, "without those files")):
        wall_s, its, cold = (statistics.median(x) for x in zip(*runs[keep]))
        print(f"  9 new cases, {label:30s} {wall_s:6.2f} s  {its:4.0f} iterations  "
              f"{cold:.0f} cold")


def report_big(args, values: list[float], tmp: Path) -> None:
    b = big(tmp)
    print(f"200-case 2-D sweep (cla x arb_front, 30 intervals, 2 workers): "
          f"{b['wall_s']:.0f} s, {b['solved']} solved, {b['failed']} failed")
    for w, (first, last, n) in b["rss_mb"].items():
        print(f"  worker {w}: {n} cases, peak RSS {first:.0f} MB after its first 10, "
              f"{last:.0f} MB after its last 10")


PARTS = {"paired": report_paired, "wall": report_wall, "scaling": report_scaling,
         "extend": report_extend, "big": report_big}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20)
    ap.add_argument("--pool", choices=("fork", "local"), default="fork",
                    help="the 2-worker pool of --parts wall: forked processes (the default of "
                         "mintime sweep) or a Dask LocalCluster (--scheduler local)")
    ap.add_argument("--intervals", type=int, default=60)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--cold", type=int, default=5, help="cases solved cold for the comparison")
    ap.add_argument("--parts", default="paired,wall",
                    help="comma-separated: paired, wall, scaling, extend, big (the 200-case 2-D "
                         "sweep)")
    ap.add_argument("--scaling", default="20,40,80",
                    help="case counts of --parts scaling, comma-separated")
    args = ap.parse_args()
    values = [8000.0 + 12000.0 * i / (args.cases - 1) for i in range(args.cases)]
    tmp = Path(tempfile.mkdtemp(prefix="bench_sweep_"))
    try:
        for part in args.parts.split(","):
            PARTS[part.strip()](args, values, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
