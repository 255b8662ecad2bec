"""Mesh sweep: lap time, IPOPT status, iterations and time of one event over many meshes.

Usage::

    python bench/bench_mesh.py EVENT [--intervals 80,103,...] [--jobs 2] [--no-fallback]
                               [--ipopt '{"mu_init": 0.1}'] [--out FILE.json]

``EVENT``: ``skidpad``, ``acceleration``, ``hairpin`` (the closed test track of
``tests/hairpin.py``, R 4.5 m hairpin) or a track file.  Prints one row per mesh and the spread
of the converged times, so that the mesh a default spacing gives can be chosen by convergence
(the time changes by < 0.1 % when the mesh is doubled) and spurious failures are seen.  Runs in
``--jobs`` worker processes (each with one BLAS thread); times are upper bounds on a shared
machine.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def get(event_name: str):
    """The event by name (``hairpin``: the test track)."""
    if event_name == "hairpin":
        from hairpin import hairpin_event
        return hairpin_event()
    from tracks.events import get_event
    return get_event(event_name)


def one(event_name: str, n: int, ipopt: dict, fallback: bool) -> dict:
    """Solve once at ``n`` intervals; the row of the table."""
    from ocp.errors import SolveError
    from mintime.events.run import run
    from vehicle.model import load
    ev = get(event_name)
    row = {"intervals": n}
    try:
        r = run(ev, load(), n, ipopt=ipopt, fallback=fallback)
        st = r.solution.stats
        fb = st.get("fallback")
        row.update(status=st["status"], iterations=st["iterations"], time_s=r.elapsed_time,
                   ipopt_s=st["solve_time_s"], build_s=r.timings["build_s"],
                   first=fb["first"]["status"] if fb else None)
    except SolveError as exc:
        row.update(status="FAILED", error=str(exc)[:160])
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("event")
    ap.add_argument("--intervals", default="80,100,103,120,140,160,180,200,220,240,260")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--ipopt", default="{}", help="IPOPT options (JSON)")
    ap.add_argument("--no-fallback", action="store_true")
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    meshes = [int(x) for x in a.intervals.split(",")]
    ipopt = json.loads(a.ipopt)
    with ProcessPoolExecutor(a.jobs) as pool:
        rows = list(pool.map(one, [a.event] * len(meshes), meshes, [ipopt] * len(meshes),
                             [not a.no_fallback] * len(meshes)))
    print(f"{a.event}  ipopt {ipopt}  fallback {not a.no_fallback}")
    print(f"{'N':>5} {'status':<26}{'iter':>5} {'time [s]':>10} {'IPOPT s':>8} {'build s':>8}  first")
    for r in rows:
        if r["status"] == "FAILED":
            print(f"{r['intervals']:>5} FAILED  {r['error']}")
            continue
        print(f"{r['intervals']:>5} {r['status']:<26}{r['iterations']:>5} {r['time_s']:>10.4f} "
              f"{r['ipopt_s']:>8.1f} {r['build_s']:>8.2f}  {r['first'] or ''}")
    times = [r["time_s"] for r in rows if "time_s" in r]
    if times:
        print(f"converged {len(times)}/{len(rows)}; spread {100 * (max(times) - min(times)) / min(times):.4f} %")
    if a.out:
        a.out.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
