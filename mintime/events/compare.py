"""Rigid against compliant: the same event solved twice, the differences tabulated and plotted
(the seed thesis' Table 2: maximum radial acceleration and elapsed time, rigid vs compliant)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from mintime import files
from mintime.events import report
from mintime.events.run import RunResult, run
from vehicle.context import G
from vehicle.links import LINKS

CASES = ("rigid", "compliant")
FILES = ("comparison.json", "compare.png")
THESIS = {"time_change_pct": 0.28, "radial_accel_change_pct": -0.33}   # seed thesis Table 2


def timed_mask(result: RunResult) -> np.ndarray:
    """Collocation points inside the event's timed segments."""
    return result.event.timed_mask(result.solution.s)


def figures(result: RunResult) -> dict:
    """Elapsed time, laps and accelerations of one case on the timed segments: radial |a_y|
    maximum and mean (the steady cornering the thesis compares) and the maximum longitudinal
    |a_x| (what an acceleration run compares)."""
    mask = timed_mask(result)
    a_y = np.abs(result.solution["a_y"][mask]) / G
    a_x = np.abs(result.solution["a_x"][mask]) / G
    return {"elapsed_time_s": result.elapsed_time, "lap_times_s": dict(result.lap_times),
            "max_radial_accel_g": float(a_y.max()), "mean_radial_accel_g": float(a_y.mean()),
            "max_longitudinal_accel_g": float(a_x.max())}


def _change(a: float, b: float, key: str) -> dict:
    """Compliant-minus-rigid change (see :func:`mintime.events.report.change`)."""
    return report.change(a, b, accel=key.endswith("_g"))


def solve_both(event, spec, intervals=None, progress=None,
               untimed_weight: float = 1.0, **options) -> dict[str, RunResult]:
    """The event for the car with compliance off, then on (started from the rigid optimum);
    ``options`` (``max_time``, ...) go to :func:`mintime.events.run.run`."""
    rigid = run(event, spec.with_values(compliance=False), intervals, progress,
                untimed_weight=untimed_weight, **options)
    compliant = run(event, spec.with_values(compliance=True), intervals, progress,
                    start=rigid.solution, untimed_weight=untimed_weight, **options)
    return {"rigid": rigid, "compliant": compliant}


def comparison(results: dict[str, RunResult]) -> dict:
    """Both cases' figures and the compliant-minus-rigid differences (absolute and %)."""
    fig = {case: figures(r) for case, r in results.items()}
    diff = {}
    for key in ("elapsed_time_s", "max_radial_accel_g", "mean_radial_accel_g",
                "max_longitudinal_accel_g"):
        diff[key] = _change(fig["rigid"][key], fig["compliant"][key], key)
    for lap in fig["rigid"]["lap_times_s"]:
        diff[f"{lap} [s]"] = _change(fig["rigid"]["lap_times_s"][lap],
                                     fig["compliant"]["lap_times_s"][lap], lap)
    name = results["rigid"].event.name
    out = {"event": name, **fig, "difference": diff}
    if name == "skidpad":            # the thesis compares the skid-pad only
        out["thesis_table_2"] = THESIS
    return out


def most_loaded_corner(result: RunResult) -> str:
    """The wheel with the largest vertical load on the timed laps."""
    mask = timed_mask(result)
    return max(("fl", "fr", "rl", "rr"), key=lambda w: result.solution[f"f_z_{w}"][mask].max())


def plot(results: dict[str, RunResult], path: Path) -> None:
    """Inclination angles, link deflections of the most loaded corner, path radius and radial
    acceleration, rigid and compliant overlaid, against distance."""
    fig = Figure(figsize=(10, 12), constrained_layout=True)
    axs = fig.subplots(4, 1, sharex=True)
    corner = most_loaded_corner(results["compliant"])
    for case, style in zip(CASES, ("-", "--")):
        sol = results[case].solution
        for w in ("fl", "fr", "rl", "rr"):
            gamma = sol[f"gamma_{w}"] + (sol[f"theta_x_{w}"] if f"theta_x_{w}" in sol else 0)
            axs[0].plot(sol.s, np.degrees(gamma), style, label=f"gamma_{w} {case}")
        if case == "compliant":
            for link in LINKS:
                axs[1].plot(sol.s, 1e3 * sol[f"e_{corner}_{link}"], label=f"e_{corner}_{link}")
        radius = np.abs(sol["speed"] ** 2 / np.where(np.abs(sol["a_y"]) > 1e-3, sol["a_y"], np.nan))
        axs[2].plot(sol.s, radius, style, label=f"path radius {case}")
        axs[3].plot(sol.s, np.abs(sol["a_y"]) / G, style, label=f"|a_y| {case}")
    labels = ("gamma [deg]", f"link elongation, {corner} [mm]", "path radius [m]",
              "radial acceleration [g]")
    for ax, label in zip(axs, labels):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=4)
    axs[2].set_ylim(0, 30)
    axs[-1].set_xlabel("s [m]")
    fig.suptitle(f"{results['rigid'].event.name}: rigid (solid) vs compliant (dashed)")
    fig.savefig(path, dpi=110)


def check_out_dir(out_dir: Path) -> None:
    """Raise InputError unless ``out_dir`` is new, empty or a previous comparison."""
    files.check_out_dir(out_dir, FILES, CASES)


def write(results: dict[str, RunResult], out_dir: Path) -> dict:
    """``rigid/`` and ``compliant/`` (as ``mintime solve``), ``comparison.json``, ``compare.png``,
    written into a temporary directory and moved into place as a whole."""
    def fill(tmp: Path) -> dict:
        for case, result in results.items():
            (tmp / case).mkdir()
            report.write_files(result, tmp / case)
        info = comparison(results)
        (tmp / "comparison.json").write_text(json.dumps(info, indent=2) + "\n")
        plot(results, tmp / "compare.png")
        return info
    return files.write_atomically(out_dir, fill, FILES, CASES)
