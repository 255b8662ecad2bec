"""Results of a run on disk: ``summary.json``, ``channels.csv`` and three PNG plots.

:func:`write_results` writes everything into a hidden temporary directory next to the output
directory and only then puts it in place, so a run that fails half-way leaves no half-written
results, and an existing results directory is either replaced as a whole or left untouched.
A directory that holds files mintime did not write is never replaced (:func:`check_out_dir`).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import uuid
from datetime import datetime
from pathlib import Path
from typing import Callable

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from mintime import __version__
from mintime.errors import InputError, MintimeError
from mintime.run import RunResult
from ocp.solution import Solution
from vehicle.context import G  # the a_x_g, a_y_g channels use the same g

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


def write_csv(sol: Solution, path: Path) -> None:
    """``channels.csv``: one header row ``name [unit]``, one row per collocation point."""
    cols = table(sol)
    data = np.column_stack([np.broadcast_to(v, sol.s.shape) for v, _ in cols.values()])
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow([f"{name} [{unit}]" for name, (_, unit) in cols.items()])
        writer.writerows([[f"{x:.12g}" for x in row] for row in data])


# ------------------------------------------------------------------------------ summary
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
        "solver_status": sol.stats["status"],
        "iterations": int(sol.stats["iterations"]),
        "solve_time_s": float(result.timings.get("solve_s", sol.stats["solve_time_s"])),
        "build_time_s": float(result.timings.get("build_s", float("nan"))),
        "total_time_s": float(result.timings.get("total_s", float("nan"))),
        "intervals": int(len(sol.mesh) - 1),
        "untimed_weight": float(result.untimed_weight),
        "mirror_check": sol.stats.get("mirror"),
        "solver_fallback": sol.stats.get("fallback"),   # a second IPOPT strategy (mintime.run)
        "vehicle_file": str(spec.path) if spec.path is not None else None,
        "vehicle_sha256": spec.sha256,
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


# ------------------------------------------------------------------------ atomic output
def check_out_dir(out_dir: Path, files=RESULT_FILES, dirs=()) -> None:
    """Raise InputError unless ``out_dir`` may be (re)placed by a results directory.

    Allowed: a path that does not exist, an empty directory, or a directory holding only the
    ``files`` and subdirectories ``dirs`` mintime writes (a previous result).  Anything else
    would be lost on replacing it.
    """
    out_dir = Path(out_dir)
    if out_dir.resolve() in (Path.cwd(), *Path.cwd().parents):
        raise InputError(f"--out '{out_dir}' is the working directory or one above it; mintime "
                         "replaces the whole results directory, so give a new subdirectory")
    if not out_dir.exists() and not out_dir.is_symlink():
        return
    if out_dir.is_symlink() or not out_dir.is_dir():
        raise InputError(f"--out '{out_dir}' exists and is not a directory; give a directory "
                         "for the results")
    foreign = sorted(p.name for p in out_dir.iterdir()
                     if not (p.name in dirs and p.is_dir()) and (p.name not in files or p.is_dir()))
    if foreign:
        shown = ", ".join(foreign[:5]) + (", ..." if len(foreign) > 5 else "")
        raise InputError(f"--out '{out_dir}' holds files mintime did not write ({shown}); "
                         "it would replace the whole directory, so choose another --out")


def write_files(result: RunResult, tmp: Path) -> dict:
    """Every result file into ``tmp``; return the summary."""
    info = summary(result)
    write_csv(result.solution, tmp / "channels.csv")
    plot_track(result, tmp / "track.png")
    plot_channels(result, tmp / "channels.png")
    plot_gg(result, tmp / "gg.png")
    (tmp / "summary.json").write_text(json.dumps(info, indent=2) + "\n")
    return info


def _sibling(out_dir: Path, kind: str) -> Path:
    """A fresh hidden path next to ``out_dir`` (``.NAME.KIND-UNIQUE``)."""
    return out_dir.parent / f".{out_dir.name}.{kind}-{os.getpid()}-{uuid.uuid4().hex[:8]}"


def _swap(tmp: Path, out_dir: Path) -> None:
    """Put the directory ``tmp`` at ``out_dir``, replacing a previous result as a whole."""
    old = None
    if out_dir.exists():
        old = _sibling(out_dir, "old")
        os.replace(out_dir, old)
    try:
        os.replace(tmp, out_dir)
    except OSError:
        if old is not None:
            os.replace(old, out_dir)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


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
    return write_atomically(out_dir, lambda tmp: write_files(result, tmp))


def write_atomically(out_dir: Path, fill: Callable[[Path], dict], files=RESULT_FILES,
                     dirs=()) -> dict:
    """Call ``fill(tmp)`` on a fresh directory next to ``out_dir``, then put it at ``out_dir``
    as a whole (see :func:`write_results`); ``files``, ``dirs`` as :func:`check_out_dir`."""
    check_out_dir(out_dir, files, dirs)
    out_dir = Path(out_dir).resolve()
    tmp = None
    try:
        out_dir.parent.mkdir(parents=True, exist_ok=True)
        tmp = _sibling(out_dir, "tmp")
        tmp.mkdir()
        info = fill(tmp)
        _swap(tmp, out_dir)
    except OSError as exc:
        raise MintimeError(f"cannot write the results to '{out_dir}': {exc}") from None
    finally:
        if tmp is not None and tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return info
