"""Time ``mintime envelope`` (the GG-V envelope of mintime/studies/envelope.py): median of runs.

For the default car at the command's defaults (speeds 10:30:5, 24 directions: 120 points) it
reports the NLP build time, the solve time of all points (wall and CPU of this process), the
IPOPT solves and iterations per point, with and without compiled derivatives (``--compile``;
the first compile is timed separately and not counted in the median).

    python bench/bench_envelope.py [--repeat 3] [--quick] [--compile]

``--quick``: 2 speeds x 8 directions.  The machine's load inflates wall times: quote the CPU
figure next to them.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from mintime.studies.envelope import EnvelopeSolver
from vehicle.model import load


class _Counting(EnvelopeSolver):
    """Counts the IPOPT solves (each point is solved from several starts)."""

    solves = 0

    def solve_point(self, *args, **kwargs):
        _Counting.solves += 1
        return super().solve_point(*args, **kwargs)


def once(speeds, directions: int, compile: bool) -> dict:
    """One envelope: build, solve, counts."""
    spec = load()
    _Counting.solves = 0
    w0, c0 = time.perf_counter(), time.process_time()
    solver = _Counting(spec, compile=compile)
    w1, c1 = time.perf_counter(), time.process_time()
    env = solver.solve_envelope(speeds, directions)
    w2, c2 = time.perf_counter(), time.process_time()
    points = env.a_x.size
    return {"build_s": w1 - w0, "build_cpu_s": c1 - c0, "solve_s": w2 - w1,
            "solve_cpu_s": c2 - c1, "points": points, "solves_per_point": _Counting.solves / points,
            "iterations_per_point": float(env.iterations.mean()),
            "lateral_limit_g": (env.limit(90.0) / 9.81).round(3).tolist()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--compile", action="store_true")
    args = parser.parse_args()
    speeds = [10.0, 30.0] if args.quick else list(np.linspace(10.0, 30.0, 5))
    directions = 8 if args.quick else 24
    if args.compile:
        first = once(speeds[:1], 4, True)
        print(f"first build with compile (cached afterwards): {first['build_s']:.1f} s wall, "
              f"{first['build_cpu_s']:.1f} s CPU of this process (the compiler runs apart)")
    runs = [once(speeds, directions, args.compile) for _ in range(args.repeat)]
    med = {k: statistics.median(r[k] for r in runs) for k in runs[0] if k != "lateral_limit_g"}
    print(f"envelope of the default car: {len(speeds)} speeds x {directions} directions = "
          f"{med['points']:.0f} points, compiled derivatives: {args.compile}, median of "
          f"{args.repeat}")
    print(f"  build        {med['build_s']:7.2f} s wall  {med['build_cpu_s']:7.2f} s CPU")
    print(f"  solve        {med['solve_s']:7.2f} s wall  {med['solve_cpu_s']:7.2f} s CPU  "
          f"({1e3 * med['solve_cpu_s'] / med['points']:.0f} ms CPU per point)")
    print(f"  IPOPT solves per point {med['solves_per_point']:.2f}, iterations of the best "
          f"{med['iterations_per_point']:.1f}")
    print(f"  lateral limit at ax = 0 [g] by speed: {runs[0]['lateral_limit_g']}")


if __name__ == "__main__":
    main()
