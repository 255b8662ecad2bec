"""Side by side with TUM's opt_mintime (TUMFTM/global_racetrajectory_optimization) on the same
reference lines at the same node spacing: total time, NLP time, iterations, NLP size.

Usage::

    python bench/bench_tum.py --tum PATH --tum-python PYTHON [--tracks handling_track,berlin_2018]
                              [--spacing 3.0] [--repeats 3]

Nothing is fetched at run time.  Setup, once (TUM's code needs numpy < 1.24; it pins casadi
3.5.1, the comparison uses one casadi for both, so its version check is skipped)::

    git clone https://github.com/TUMFTM/global_racetrajectory_optimization PATH
    python3 -m venv /tmp/tum-venv
    /tmp/tum-venv/bin/pip install "numpy<1.24" "casadi==3.8.2" scipy matplotlib \\
        scikit-learn quadprog==0.1.12
    /tmp/tum-venv/bin/pip install --no-deps trajectory_planning_helpers==0.76

(``--no-deps``: trajectory_planning_helpers 0.76 pins quadprog 0.1.7, whose source build fails
with today's compilers; 0.1.12 has wheels and the same API.)

The runs are interleaved (TUM, mintime, TUM, ...) and each tool is in its own process, so they
share the machine's load alike; medians are printed.  The two cars differ (TUM: a 1200 kg race
car with a point-mass-like two-track model; mintime: the default FS car), so compare times and
iterations, not lap times.  TUM's ``main_globaltraj.py`` is run from a copy (``_bench_main.py``
in the checkout, removed afterwards) with the track, the spacing (``stepsize_reg``) and the
plots switched off; its printed ``NLP solving time``, ``Runtime from import to final
trajectory`` and IPOPT's ``Number of Iterations`` / ``Total number of variables`` are parsed.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path


def tum_script(checkout: Path, track: str, ini: str) -> str:
    """TUM's main script for ``track`` and the params file ``ini``, plots and version check off."""
    src = (checkout / "main_globaltraj.py").read_text()
    src = re.sub(r'^file_paths\["track_name"\] = .*$', f'file_paths["track_name"] = "{track}"',
                 src, count=1, flags=re.M)
    src = src.replace('file_paths = {"veh_params_file": "racecar.ini"}',
                      f'file_paths = {{"veh_params_file": "{ini}"}}')
    src = src.replace("pkg_resources.require(dependencies)", "pass  # bench: one casadi for both")
    src = src.replace("# set import options", "plot_opts = {k: False for k in plot_opts}\n"
                                              "# set import options", 1)
    return SCIPY_SHIM + src


# Compatibility of TUM's 2020 code with today's libraries, applied to the copy only:
# trajectory_planning_helpers 0.76 gives scipy's euclidean a (2, 1) array, which scipy >= 1.8
# refuses (and no older scipy is built for Python 3.11): the inputs are ravelled; numpy 1.23 makes
# object arrays of its ragged bound lists, which casadi 3.8 takes for a symbolic call (the solver
# is then never evaluated): they are flattened to float arrays before the call.
SCIPY_SHIM = """import numpy as _np, scipy.spatial.distance as _dist, casadi as _ca
_euclidean = _dist.euclidean
_dist.euclidean = lambda u, v, w=None: _euclidean(_np.ravel(u), _np.ravel(v), w)
_call = _ca.Function.__call__
def _flat(v):
    if isinstance(v, _np.ndarray) and v.dtype == object:
        return _np.concatenate([_np.ravel(_np.asarray(e, dtype=float)) for e in v])
    return v
_ca.Function.__call__ = lambda self, *a, **k: _call(self, *a, **{n: _flat(v) for n, v in k.items()})
"""


def run_tum(checkout: Path, python: str, track: str, spacing: float) -> dict:
    """One run of TUM's opt_mintime; its figures parsed from the output."""
    ini = "_bench_racecar.ini"
    params = (checkout / "params" / "racecar.ini").read_text()
    params = re.sub(r'"stepsize_reg":\s*[0-9.]+', f'"stepsize_reg": {spacing}', params)
    (checkout / "params" / ini).write_text(params)
    script = checkout / "_bench_main.py"
    script.write_text(tum_script(checkout, track, ini))
    try:
        t0 = time.perf_counter()
        done = subprocess.run([python, str(script)], cwd=checkout, capture_output=True, text=True,
                              env=dict(os.environ, MPLBACKEND="Agg"), timeout=3600)
        wall = time.perf_counter() - t0
    finally:
        script.unlink(missing_ok=True)
        (checkout / "params" / ini).unlink(missing_ok=True)
    out = done.stdout + done.stderr
    if done.returncode != 0:
        raise RuntimeError(f"TUM run failed on {track}:\n{out[-2000:]}")

    def num(pattern):
        m = re.search(pattern, out)
        return float(m.group(1)) if m else float("nan")
    return {"tool": "TUM", "total_s": num(r"Runtime from import to final trajectory was ([0-9.]+)"),
            "nlp_s": num(r"NLP solving time: ([0-9.]+)"), "wall_s": wall,
            "iterations": num(r"Number of Iterations\.*:\s*(\d+)"),
            "variables": num(r"Total number of variables\.*:\s*(\d+)"),
            "lap_s": num(r"INFO: Laptime: ([0-9.]+)")}


def run_mintime(track_csv: Path, spacing: float) -> dict:
    """One mintime run (its own process) on the same reference line at the same spacing."""
    code = f"""
import json, time
t0 = time.perf_counter()
from mintime.events.run import run
from tracks.events import get_event
from vehicle.model import load
ev = get_event({str(track_csv)!r})
r = run(ev, load(), max(50, round(ev.line.length / {spacing})))
st = r.solution.stats
print(json.dumps({{"total_s": time.perf_counter() - t0, "nlp_s": st["solve_time_s"],
                  "iterations": st["iterations"], "variables": len(r.solution.warm["x"]),
                  "intervals": len(r.solution.mesh) - 1, "lap_s": r.elapsed_time}}))
"""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True, timeout=3600)
    row = json.loads(done.stdout.strip().splitlines()[-1])
    row.update(tool="mintime", wall_s=time.perf_counter() - t0)
    return row


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tum", type=Path, required=True, help="checkout of TUM's repository")
    ap.add_argument("--tum-python", required=True, help="python of TUM's environment")
    ap.add_argument("--tracks", default="handling_track,berlin_2018")
    ap.add_argument("--spacing", type=float, default=3.0, help="node spacing [m] of both")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    a = ap.parse_args()
    table = []
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; spacing "
          f"{a.spacing:g} m; median of {a.repeats} (upper bounds on a shared machine)")
    print(f"{'track':<16}{'tool':<9}{'vars':>8}{'iter':>6}{'NLP s':>8}{'total s':>9}"
          f"{'wall s':>8}{'lap s':>9}")
    for track in a.tracks.split(","):
        csv = a.tum / "inputs" / "tracks" / f"{track}.csv"
        rows = {"TUM": [], "mintime": []}
        for _ in range(a.repeats):
            rows["TUM"].append(run_tum(a.tum, a.tum_python, track, a.spacing))
            rows["mintime"].append(run_mintime(csv, a.spacing))
        for tool, runs in rows.items():
            med = {k: statistics.median(r[k] for r in runs)
                   for k in ("total_s", "nlp_s", "wall_s", "iterations", "variables", "lap_s")}
            med.update(track=track, tool=tool)
            table.append(med)
            print(f"{track:<16}{tool:<9}{med['variables']:>8.0f}{med['iterations']:>6.0f}"
                  f"{med['nlp_s']:>8.1f}{med['total_s']:>9.1f}{med['wall_s']:>8.1f}"
                  f"{med['lap_s']:>9.3f}", flush=True)
        tum, ours = table[-2], table[-1]
        print(f"{'':<16}mintime / TUM total time {ours['total_s'] / tum['total_s']:.2f}")
    if a.out:
        a.out.write_text(json.dumps(table, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
