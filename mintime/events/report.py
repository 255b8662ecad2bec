"""Results of a run on disk: ``summary.json``, ``channels.csv`` and three PNG plots.

:func:`write_results` writes them as a whole or not at all (:func:`mintime.files.write_atomically`:
an existing results directory is either replaced as a whole or left untouched, and one that holds
files mintime did not write is never replaced).  A result whose time column does not increase
strictly is never written (:func:`check_time`).
"""

from __future__ import annotations

import csv
import json
from datetime import datetime
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from mintime import __version__, files
from ocp.errors import SolveError
from mintime.events.run import RunResult
from ocp.solution import Solution
from vehicle.context import G

# Below this an acceleration is not a figure of the event (the radial one of a straight-line
# run): tables give its change in g, not in % of almost nothing.
MIN_ACCEL_FOR_PCT_G = 0.05


def change(a: float, b: float, accel: bool = False) -> dict:
    """Change from ``a`` to ``b``: ``change`` (b - a) and ``change_pct`` (100 (b - a) / a), the
    latter None for an acceleration [g] (``accel``) below :data:`MIN_ACCEL_FOR_PCT_G`."""
    small = accel and abs(a) < MIN_ACCEL_FOR_PCT_G
    return {"change": b - a, "change_pct": None if small else 100 * (b - a) / a}

WHEELS = ("fl", "fr", "rl", "rr")
RESULT_FILES = ("summary.json", "channels.csv", "track.png", "channels.png", "gg.png")
UNITS_NOTE = ("SI units unless the key or column says otherwise: *_s in s, *_g in multiples of "
              f"g = {G} m/s^2, *_kmh in km/h; channels.csv gives each column's unit in its header "
              "as 'name [unit]' (angles in rad, driver inputs also in deg, % and kg)")


# ----------------------------------------------------------------------------- channels
def _speed(sol: Solution) -> np.ndarray:
    """Speed of the CG [m/s] (the ``speed`` channel, else from ``v_x``, ``v_y``)."""
    if "speed" in sol:
        return np.asarray(sol["speed"])
    return np.hypot(sol["v_x"], sol["v_y"] if "v_y" in sol else 0.0)


def _accel_g(sol: Solution, axis: str) -> np.ndarray:
    """Acceleration ``a_x`` or ``a_y`` of the CG in g."""
    if f"{axis}_g" in sol:
        return np.asarray(sol[f"{axis}_g"])
    return np.asarray(sol[axis]) / G


def user_channels(sol: Solution) -> dict[str, tuple[np.ndarray, str]]:
    """Driver inputs and speed in user units, by column name: ``(values, unit)``."""
    extra = {"speed_kmh": (_speed(sol) * 3.6, "km/h")}
    if "delta_sw" in sol:
        extra["delta_sw_deg"] = (np.degrees(sol["delta_sw"]), "deg")
    if "throttle" in sol:
        extra["throttle_pct"] = (100.0 * np.asarray(sol["throttle"]), "%")
    if "f_brake_pedal" in sol:
        extra["f_brake_pedal_kg"] = (np.asarray(sol["f_brake_pedal"]) / G, "kg")
    return extra


def table(sol: Solution) -> dict[str, tuple[np.ndarray, str]]:
    """Every column of ``channels.csv`` in order: ``s``, ``t``, SI channels, user-unit channels."""
    cols = {"s": (np.asarray(sol.s), "m")}
    if "t" in sol:
        cols["t"] = (np.asarray(sol["t"]), sol.units.get("t", "s"))
    for name, values in sol.channels.items():
        if name not in cols:
            cols[name] = (np.asarray(values), sol.units.get(name, "-"))
    for name, col in user_channels(sol).items():
        cols.setdefault(name, col)
    return cols


def check_time(sol: Solution) -> None:
    """Raise SolveError unless the solution's time ``t`` is finite and increases strictly.

    A time that stands still or runs back is no physical result: it is what a solve gives where
    the curvilinear coordinates fold (``1 - n kappa <= 0``: ``dt/ds < 0``).
    """
    if "t" not in sol:
        return
    t = np.asarray(sol["t"], dtype=float)
    step = np.diff(t)
    bad = np.flatnonzero(~np.isfinite(step) | (step <= 0.0))
    if bad.size or not np.all(np.isfinite(t)):
        i = int(bad[0]) if bad.size else 0
        raise SolveError(f"the solution's time does not increase strictly at s = "
                         f"{float(sol.s[i]):.2f} m (t = {t[i]:.6g} s, then {t[i + 1]:.6g} s), so it "
                         "is no physical result and nothing was written; the track's curvilinear "
                         "coordinates probably fold there (a corner too tight for its width): "
                         "check the track there or use more --intervals")


def write_csv(sol: Solution, path: Path) -> None:
    """``channels.csv``: one header row ``name [unit]``, one row per collocation point."""
    cols = table(sol)
    data = np.column_stack([np.broadcast_to(v, sol.s.shape) for v, _ in cols.values()])
    with open(path, "w", newline="") as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow([f"{name} [{unit}]" for name, (_, unit) in cols.items()])
        np.savetxt(f, data, fmt="%.12g", delimiter=",")     # one format per row: 1.8 x faster


# ------------------------------------------------------------------------------ summary
def _jsonable(values: dict) -> dict:
    """``values`` with JSON types only (numbers as float, others as text)."""
    out = {}
    for key, value in dict(values or {}).items():
        if isinstance(value, bool) or value is None or isinstance(value, str):
            out[str(key)] = value
        elif isinstance(value, (int, float, np.number)):
            out[str(key)] = float(value)
        else:
            out[str(key)] = str(value)
    return out


def summary(result: RunResult) -> dict:
    """The content of ``summary.json`` (JSON types only)."""
    ev, sol, spec = result.event, result.solution, result.spec
    return {
        "event": ev.name,
        "description": ev.description,
        "elapsed_time_s": float(result.elapsed_time),
        "lap_times_s": {k: float(v) for k, v in result.lap_times.items()},
        "score": ev.score,
        "timed_segments": [{"name": seg.name, "s_start_m": seg.s_start, "s_end_m": seg.s_end}
                           for seg in ev.timed],
        "max_lateral_accel_g": float(np.max(np.abs(_accel_g(sol, "a_y")))),
        "max_longitudinal_accel_g": float(np.max(np.abs(_accel_g(sol, "a_x")))),
        "max_speed_kmh": float(np.max(_speed(sol)) * 3.6),
        "solver": sol.stats.get("solver", "ipopt"),
        "solver_status": sol.stats["status"],
        "iterations": int(sol.stats["iterations"]),
        "solve_time_s": float(result.timings.get("solve_s", sol.stats["solve_time_s"])),
        "build_time_s": float(result.timings.get("build_s", float("nan"))),
        "total_time_s": float(result.timings.get("total_s", float("nan"))),
        "intervals": int(len(sol.mesh) - 1),
        "untimed_weight": float(result.untimed_weight),
        "mirror_check": sol.stats.get("mirror"),
        "solver_fallback": sol.stats.get("fallback"),   # a second IPOPT strategy (run.py)
        "vehicle_file": str(spec.path) if spec.path is not None else None,
        "vehicle_sha256": spec.sha256,
        "vehicle_warnings": list(getattr(spec, "warnings", [])),
        "vehicle_defaulted": list(getattr(spec, "defaulted", ())),
        "vehicle_overrides": _jsonable(getattr(spec, "overrides", {})),
        "tyre_overrides": _jsonable(getattr(spec, "tyre_overrides", {})),
        "mintime_version": __version__,
        "created": datetime.now().astimezone().isoformat(timespec="seconds"),
        "units": UNITS_NOTE,
        "files": list(RESULT_FILES),
    }


# -------------------------------------------------------------------------------- plots
def _save(fig: Figure, path: Path) -> None:
    fig.savefig(path, dpi=120)


def _track_size(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Figure size [in] fitting the track's aspect ratio (plus room for the colorbar)."""
    dx, dy = np.ptp(x), np.ptp(y)
    height = float(np.clip(8.0 * dy / max(dx, 1e-9), 2.5, 9.0))
    return 9.5, height + 1.0


def plot_track(result: RunResult, path: Path) -> None:
    """``track.png``: track limits and the driven line coloured by speed, equal aspect."""
    line, sol = result.event.line, result.solution
    x_l, y_l, x_r, y_r = line.boundaries()
    fig = Figure(figsize=_track_size(np.concatenate([x_l, x_r]), np.concatenate([y_l, y_r])),
                 layout="constrained")
    ax = fig.add_subplot()
    ax.plot(x_l, y_l, color="0.3", lw=1.0, label="track limits")
    ax.plot(x_r, y_r, color="0.3", lw=1.0)
    x, y = line.to_xy(sol.s, sol["n"] if "n" in sol else np.zeros_like(sol.s))
    points = np.column_stack([x, y]).reshape(-1, 1, 2)
    speed = _speed(sol) * 3.6
    lc = LineCollection(np.concatenate([points[:-1], points[1:]], axis=1), cmap="viridis", lw=2.5)
    lc.set_array(0.5 * (speed[:-1] + speed[1:]))
    ax.add_collection(lc)
    fig.colorbar(lc, ax=ax, label="speed [km/h]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{result.event.name}: {result.elapsed_time:.3f} s")
    ax.legend(loc="best")
    _save(fig, path)


def _panels(sol: Solution) -> list[tuple[str, dict[str, np.ndarray]]]:
    """Stacked panels of ``channels.png``: y label and the curves by legend name."""
    panels = [("speed [km/h]", {"speed": _speed(sol) * 3.6})]
    if "delta_sw" in sol:
        panels.append(("delta_sw [deg]", {"delta_sw": np.degrees(sol["delta_sw"])}))
    if "throttle" in sol:
        panels.append(("throttle [%]", {"throttle": 100.0 * np.asarray(sol["throttle"])}))
    if "f_brake_pedal" in sol:
        panels.append(("f_brake_pedal [kg]", {"f_brake_pedal": np.asarray(sol["f_brake_pedal"]) / G}))
    panels.append(("a_x, a_y [g]", {"a_x": _accel_g(sol, "a_x"), "a_y": _accel_g(sol, "a_y")}))
    loads = {f"f_z_{w}": sol[f"f_z_{w}"] for w in WHEELS if f"f_z_{w}" in sol}
    if loads:
        panels.append(("f_z [N]", loads))
    return panels


def plot_channels(result: RunResult, path: Path) -> None:
    """``channels.png``: stacked channels against distance, timed segments shaded."""
    sol = result.solution
    panels = _panels(sol)
    fig = Figure(figsize=(10, 2.0 * len(panels) + 1), layout="constrained")
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (label, curves) in zip(axes, panels):
        for seg in result.event.timed:
            ax.axvspan(seg.s_start, seg.s_end, color="0.92", zorder=0)
        for name, values in curves.items():
            ax.plot(sol.s, values, lw=1.2, label=name)
        ax.set_ylabel(label)
        ax.grid(True, lw=0.4)
        if len(curves) > 1:
            ax.legend(loc="upper right", fontsize="small", ncols=len(curves))
    axes[-1].set_xlabel("s [m]")
    axes[0].set_title(f"{result.event.name}: channels against distance (timed segments shaded)")
    _save(fig, path)


def plot_gg(result: RunResult, path: Path) -> None:
    """``gg.png``: lateral against longitudinal acceleration in g."""
    sol = result.solution
    fig = Figure(figsize=(6, 6), layout="constrained")
    ax = fig.add_subplot()
    sc = ax.scatter(_accel_g(sol, "a_y"), _accel_g(sol, "a_x"), c=_speed(sol) * 3.6, s=8,
                    cmap="viridis")
    fig.colorbar(sc, ax=ax, label="speed [km/h]")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.axvline(0.0, color="0.5", lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("a_y [g]")
    ax.set_ylabel("a_x [g]")
    ax.set_title(f"{result.event.name}: g-g diagram")
    _save(fig, path)


def write_files(result: RunResult, tmp: Path) -> dict:
    """Every result file into ``tmp``; return the summary (SolveError: see :func:`check_time`)."""
    check_time(result.solution)
    info = summary(result)
    write_csv(result.solution, tmp / "channels.csv")
    plot_track(result, tmp / "track.png")
    plot_channels(result, tmp / "channels.png")
    plot_gg(result, tmp / "gg.png")
    (tmp / "summary.json").write_text(json.dumps(info, indent=2) + "\n")
    return info


def write_results(result: RunResult, out_dir: Path) -> dict:
    """Write the results of ``result`` to ``out_dir`` atomically.

    Parameters
    ----------
    result : RunResult
        A converged run.
    out_dir : Path
        Results directory; created (with its parents) or, if it holds a previous result, replaced
        as a whole.  Files: ``summary.json``, ``channels.csv``, ``track.png``, ``channels.png``,
        ``gg.png``.

    Returns
    -------
    dict
        The content of ``summary.json``.

    Raises
    ------
    InputError
        ``out_dir`` is not a directory or holds files mintime did not write.
    MintimeError
        The files could not be written (the message has the operating system's reason); nothing
        is left behind then and a previous result is untouched.
    """
    return files.write_atomically(out_dir, lambda tmp: write_files(result, tmp), RESULT_FILES)
