"""A log longer than a lap fitted in one problem (issue 7): a SYNTHETIC steady-circle log of the
default car (``mintime.fit.synth``, speed ramped until the car can no longer hold 15 m; ~75 s at
100 Hz, noise of ``mintime.fit.synth.NOISE``), correlated at the default mesh (25 Hz nodes,
Radau degree 3) and again with degree 4, which shows the fit is mesh-converged: chi^2 per
degree of freedom and the sensor offsets change by less than a tenth of their standard errors.

Usage::

    python bench/bench_long_log.py [--duration 150]

Prints the log length, mesh, iterations, build/IPOPT/total time and the two fits' figures.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from mintime.fit import synth
from mintime.fit import correlate as cor
from mintime.fit.options import Options
from mintime.logs import read as logs
from mintime.logs.write import write_log
from vehicle import model as vm


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=150.0, help="longest run [s]")
    a = ap.parse_args(argv)
    spec = vm.load(None)
    log, truth = synth.synth(spec, "steady_circle", {}, True, 1, {"ay": 0.1},
                             duration=a.duration)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "steady_circle.csv"
        write_log(path, log["time"], {k: v for k, v in log.items() if k != "time"},
                  [synth.NOTE])
        pieces = logs.read_log(path)
    dur = sum(p.t[-1] - p.t[0] for p in pieces)
    print(f"{synth.NOTE}\nsteady circle: {truth['duration_s']:.1f} s logged, {dur:.1f} s above "
          f"5 m/s fitted, 100 Hz")
    fits = {}
    for degree in (3, 4):
        t0 = time.perf_counter()
        c = cor.correlate(spec, pieces, Options(degree=degree))
        wall = time.perf_counter() - t0
        st = c.fit.stats
        offs = {k.split(":")[1]: (v, c.fit.stderr(k)) for k, v in c.fit.estimates.items()}
        fits[degree] = (c.fit.chi2_per_dof, offs)
        nodes = sum(m["nodes"] for m in c.mesh.values())
        print(f"degree {degree}: {nodes} nodes (25 Hz), {st['iterations']} iterations, build "
              f"{c.timings['build_s']:.1f} s, IPOPT {st['solve_time_s']:.1f} s, total "
              f"{wall:.1f} s; chi^2/dof {c.fit.chi2_per_dof:.4f}; offsets " +
              ", ".join(f"{k} {v:+.4g} +- {s:.2g}" for k, (v, s) in offs.items()))
    (c3, o3), (c4, o4) = fits[3], fits[4]
    worst = max(abs(o3[k][0] - o4[k][0]) / o3[k][1] for k in o3)
    print(f"mesh convergence (degree 3 -> 4): chi^2/dof changes by {abs(c4 - c3):.2e}, offsets "
          f"by at most {worst:.3f} standard errors")
    return 0


if __name__ == "__main__":
    sys.exit(main())
