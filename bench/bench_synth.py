"""Wall time of ``mintime synth`` for the driven manoeuvres (no OCP) at their default options.

For each of ``steady_circle``, ``coastdown``, ``step_steer`` and ``braking``: the median over
``--repeat`` runs of the wall time of :func:`mintime.fit.synth.synth` (model build, the driver
and IDAS over the whole run, noise), the simulated duration, the wall time per simulated
second, why the run ended, the speed range, the peak |a_y| and the share of samples above
5 m/s (the fit of ``mintime correlate`` uses only those above ``--min-speed``).

    python bench/bench_synth.py [--repeat N] [--quick]

``--quick``: runs cut to a few seconds (steady_circle with a fast ramp).  Timings depend on
the machine and its load; say which when quoting them.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from mintime.fit import synth
from vehicle.context import G
from vehicle.model import load

QUICK = {"steady_circle": {"speed": 12.0, "ramp": 0.5}, "coastdown": {"duration": 5.0},
         "step_steer": {"duration": 4.0}, "braking": {}}


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs per manoeuvre (median)")
    ap.add_argument("--quick", action="store_true", help="short runs")
    args = ap.parse_args()
    spec = load(None)
    print(f"{'manoeuvre':<15}{'simulated':>10}{'wall':>9}{'wall/sim':>10}{'speed':>15}"
          f"{'max|ay|':>9}{'>5 m/s':>8}  ended")
    for man in ("steady_circle", "coastdown", "step_steer", "braking"):
        params = QUICK[man] if args.quick else {}
        walls = []
        for i in range(args.repeat):
            t0 = time.perf_counter()
            log, truth = synth.synth(spec, man, {}, True, i, {}, **params)
            walls.append(time.perf_counter() - t0)
        wall, dur = statistics.median(walls), truth["duration_s"]
        v = log["speed"]
        print(f"{man:<15}{dur:>8.1f} s{wall:>7.1f} s{wall / dur:>10.3f}{v.min():>7.1f}-"
              f"{v.max():<4.1f}m/s{np.max(np.abs(log['ay'])) / G:>7.2f} g"
              f"{100 * np.mean(v > 5.0):>7.0f}%  {truth['ended'] or 'its duration'}")


if __name__ == "__main__":
    main()
