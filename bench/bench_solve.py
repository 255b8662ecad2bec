"""Benchmark of the default solves: skid-pad, compliant skid-pad, acceleration, FSG at the
default mesh: median build, IPOPT and total time, iterations, and the CPU time (user and system)
of the whole process, per BLAS/OpenMP thread count.

Usage::

    python bench/bench_solve.py [--cases skidpad,compliant,acceleration,fsg] [--repeats 3]
                                [--threads 1,2] [--solvers ipopt,fatrop] [--out bench/solve.json]
                                [--ref PATH]

``--ref PATH`` runs a checkout of another commit (``git worktree add PATH COMMIT``) after each
run of this one, so both see the same phases of the shared host: a before/after in one table.

``--solvers ipopt,fatrop`` solves each case with both NLP solvers (``mintime solve --solver``);
fatrop takes open events only, so FSG (a closed lap) is IPOPT's alone.

Every run is a fresh process (``--child``), so its CPU time (``resource.getrusage`` of the
child: user and system seconds, threads included) is the solve's alone; the thread count is set
in the child's environment (``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS``), which
:func:`ocp.solve.limit_threads` leaves alone when set.  The compiled derivative cache is warmed by
one untimed run per case first.  Times on a shared machine are upper bounds: quote the load,
and the ``host s`` column (:func:`host_speed`, a fixed workload timed after each run), which
says how fast the machine was meanwhile.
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
import time
from pathlib import Path

FSG = "/work/shared/data/tracks/fssim/FSG.yaml"
CASES = {"skidpad": ("skidpad", False), "compliant": ("skidpad", True),
         "acceleration": ("acceleration", False), "fsg": (FSG, False)}


def inertia_corrections(log: Path) -> tuple[int, int]:
    """Iterations of an IPOPT log (file_print_level 5) and how many of them needed an inertia
    correction (a regularisation ``lg(rg)`` other than ``-``: the KKT matrix had the wrong
    inertia, i.e. the Hessian was not positive definite on the constraints' null space)."""
    rows = [line.split() for line in log.read_text().splitlines()]
    its = [r for r in rows if len(r) >= 10 and r[0].rstrip("r").isdigit()
           and r[0] != "0" and r[1][0] in "-0123456789"]
    return len(its), sum(1 for r in its if r[6] != "-")


def child(case: str) -> None:
    """Solve ``case`` once at its default mesh and print the figures as JSON."""
    t0 = time.perf_counter()
    from mintime.events.run import run
    from tracks.events import get_event
    from vehicle.model import load
    name, compliant = CASES[case]
    spec = load()
    log = os.environ.get("BENCH_IPOPT_LOG")
    options = {"ipopt": {"output_file": log, "file_print_level": 5}} if log else {}
    options["solver"] = os.environ.get("BENCH_SOLVER", "ipopt")
    from ocp.errors import SolveError
    try:
        if compliant:
            from mintime.events.compare import solve_both
            r = solve_both(get_event(name), spec, **options)["compliant"]
        else:
            r = run(get_event(name), spec, **options)
    except SolveError as exc:                    # a failed case is a figure too
        print(json.dumps({"failed": str(exc).split(". No result")[0]}))
        return
    st = r.solution.stats
    extra = {}
    if log:
        extra["ipopt_log_iterations"], extra["inertia_corrections"] = \
            inertia_corrections(Path(log))
    print(json.dumps({**extra, "build_s": r.timings["build_s"], "ipopt_s": st["solve_time_s"],
                      "total_s": r.timings["total_s"], "process_s": time.perf_counter() - t0,
                      "iterations": st["iterations"], "intervals": len(r.solution.mesh) - 1,
                      "time_s": r.elapsed_time, "fallback": "fallback" in st}))


def host_speed() -> float:
    """Seconds of a fixed single-threaded workload (pure Python arithmetic), timed beside each
    case: the shared host's speed varies by up to 1.8 x between minutes, and this says in which
    phase a figure was taken (about 0.2 s in a fast phase of the 2-core machine)."""
    t0 = time.perf_counter()
    sum(i * i % 7 for i in range(2_000_000))
    return time.perf_counter() - t0


def measure(case: str, threads: int, log: Path | None = None, solver: str = "ipopt",
            ref: Path | None = None) -> dict:
    """One child run: its JSON plus wall, user and system CPU seconds (``log``: write IPOPT's
    iteration log there and count the inertia corrections)."""
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), OPENBLAS_NUM_THREADS=str(threads),
               BENCH_SOLVER=solver)
    if log is not None:
        env["BENCH_IPOPT_LOG"] = str(log)
    if ref is not None:              # another checkout's packages first on the path
        env["PYTHONPATH"] = os.pathsep.join([str(ref), env.get("PYTHONPATH", "")])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, __file__, "--child", case], env=env,
                          capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    row = json.loads(done.stdout.strip().splitlines()[-1])
    if "failed" in row:
        raise RuntimeError(row["failed"])
    row.update(wall_s=wall, user_s=after.ru_utime - before.ru_utime,
               sys_s=after.ru_stime - before.ru_stime, host_s=host_speed())
    return row


def _print_ref(case: str, ref: Path, rows: list[dict]) -> None:
    """The reference checkout's figures for ``case`` (median of its interleaved runs)."""
    med = {k: statistics.median(r[k] for r in rows) for k in
           ("ipopt_s", "total_s", "iterations", "host_s")}
    print(f"{case:<13}   ref '{ref}': {med['iterations']:.0f} iterations, IPOPT "
          f"{med['ipopt_s']:.2f} s, total {med['total_s']:.2f} s, host {med['host_s']:.2f} s, "
          f"time {rows[0]['time_s']:.4f} s", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--threads", default="1")
    ap.add_argument("--solvers", default="ipopt", help="comma-separated: ipopt, fatrop")
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--inertia", action="store_true",
                    help="also count IPOPT's inertia corrections (one extra run per case)")
    ap.add_argument("--ref", type=Path, default=None,
                    help="a checkout of another commit (git worktree add PATH COMMIT): each run "
                         "of this code is followed by one of that code, same case and options")
    ap.add_argument("--child", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        child(a.child)
        return 0
    cases, threads = a.cases.split(","), [int(t) for t in a.threads.split(",")]
    table = []
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (upper bounds)")
    print(f"{'case':<13}{'solver':>7}{'thr':>4}{'N':>5}{'iter':>6}{'build s':>9}{'solve s':>9}"
          f"{'total s':>9}{'wall s':>8}{'user s':>8}{'sys s':>7}{'host s':>7}  time [s]")
    for case in cases:
        measure(case, threads[0])                       # warm the compiled-code cache
        if a.inertia:
            with tempfile.TemporaryDirectory() as tmp:
                r = measure(case, threads[0], Path(tmp) / "ipopt.log")
            print(f"{case}: {r['inertia_corrections']} of {r['ipopt_log_iterations']} "
                  "iterations needed an inertia correction (last attempt)", flush=True)
        for t, solver in [(t, sv) for sv in a.solvers.split(",") for t in threads]:
            if solver == "fatrop" and case == "fsg":
                print(f"{case:<13}{solver:>7}   -  closed lap: fatrop takes open events only")
                continue
            try:
                if solver != "ipopt":
                    measure(case, t, solver=solver)          # its first run, untimed too
                if a.ref is not None:
                    measure(case, t, solver=solver, ref=a.ref)     # its cache warmed too
                    rows, ref_rows = [], []
                    for _ in range(a.repeats):                    # interleaved: same phases
                        rows.append(measure(case, t, solver=solver))
                        ref_rows.append(measure(case, t, solver=solver, ref=a.ref))
                    _print_ref(case, a.ref, ref_rows)
                else:
                    rows = [measure(case, t, solver=solver) for _ in range(a.repeats)]
            except RuntimeError as exc:
                print(f"{case:<13}{solver:>7}{t:>4}  FAILED: {exc}", flush=True)
                table.append({"case": case, "solver": solver, "threads": t,
                              "failed": str(exc)})
                continue
            med = {k: statistics.median(r[k] for r in rows) for k in
                   ("build_s", "ipopt_s", "total_s", "wall_s", "user_s", "sys_s", "iterations",
                    "host_s")}
            med.update(case=case, solver=solver, threads=t, intervals=rows[0]["intervals"],
                       time_s=rows[0]["time_s"], fallback=any(r["fallback"] for r in rows),
                       runs=len(rows))
            table.append(med)
            print(f"{case:<13}{solver:>7}{t:>4}{med['intervals']:>5}{med['iterations']:>6.0f}"
                  f"{med['build_s']:>9.2f}{med['ipopt_s']:>9.2f}{med['total_s']:>9.2f}"
                  f"{med['wall_s']:>8.1f}{med['user_s']:>8.1f}{med['sys_s']:>7.1f}"
                  f"{med['host_s']:>7.2f}  "
                  f"{med['time_s']:.4f}{'  (fallback)' if med['fallback'] else ''}", flush=True)
    if a.out:
        a.out.write_text(json.dumps({"load": os.getloadavg(), "rows": table}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
