"""Plots and the CSV export of a sweep's table (``sweep.png``, ``sweep.csv``).

One numeric axis: the elapsed time against the value, the optimum marked, failed cases as
crosses on the axis (they have no time).  One list axis (strings, switches): bars.  Two axes:
a heat map of the time over a numeric grid (failed cells grey, the optimum marked), or one line
per value of a list axis.  More axes: no plot (the table has every case).
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from mintime.studies.sweep_case import Axis, cartesian

PLOT, TABLE = "sweep.png", "sweep.csv"


def _label(axis: Axis, units: dict[str, str]) -> str:
    unit = units.get(axis.name, "")
    return f"{axis.name} [{unit}]" if unit and unit != "-" else axis.name


def grid_times(axes: list[Axis], by_values: dict[tuple, dict]) -> np.ndarray:
    """Elapsed times on the grid of ``axes`` (NaN where failed or not solved yet)."""
    shape = tuple(len(a.values) for a in axes)
    out = np.full(shape, np.nan)
    for flat, values in enumerate(cartesian(axes)):
        row = by_values.get(values)
        if row is not None and row["status"] == "solved":
            out[np.unravel_index(flat, shape)] = row["elapsed_time_s"]
    return out


def _one_axis(ax, axis: Axis, times: np.ndarray, failed: np.ndarray, units: dict) -> None:
    if axis.numeric:
        x = np.array(axis.values)
        ax.plot(x, times, "o-", color="C0", label="elapsed time")
        if failed.any():
            lo = np.nanmin(times) if np.isfinite(times).any() else 0.0
            ax.plot(x[failed], np.full(failed.sum(), lo), "x", color="C3", ms=9,
                    label="did not converge")
    else:
        x = np.arange(len(axis.values))
        ax.bar(x, np.nan_to_num(times), color=["C3" if f else "C0" for f in failed])
        ax.set_xticks(x, [str(v) for v in axis.values])
        finite = times[np.isfinite(times)]
        if finite.size:
            span = max(finite.max() - finite.min(), 1e-3 * finite.max())
            ax.set_ylim(finite.min() - span, finite.max() + span)
        x = x.astype(float)
    if np.isfinite(times).any():
        i = int(np.nanargmin(times))
        ax.plot(x[i], times[i], "*", color="C1", ms=16, label=f"optimum {times[i]:.3f} s")
    ax.set_xlabel(_label(axis, units))
    ax.set_ylabel("elapsed time [s]")
    ax.grid(alpha=0.3)
    ax.legend()


def _heat_map(fig, ax, axes: list[Axis], times: np.ndarray, units: dict) -> None:
    a, b = axes
    mesh = ax.pcolormesh(np.arange(len(b.values) + 1) - 0.5, np.arange(len(a.values) + 1) - 0.5,
                         np.ma.masked_invalid(times), cmap="viridis_r", shading="flat")
    ax.set_facecolor("0.8")      # failed / missing cells
    fig.colorbar(mesh, ax=ax, label="elapsed time [s]")
    ax.set_xticks(np.arange(len(b.values)), [f"{v:g}" for v in b.values], rotation=45)
    ax.set_yticks(np.arange(len(a.values)), [f"{v:g}" for v in a.values])
    ax.set_xlabel(_label(b, units))
    ax.set_ylabel(_label(a, units))
    if np.isfinite(times).any():
        i, j = np.unravel_index(int(np.nanargmin(times)), times.shape)
        ax.plot(j, i, "*", color="C3", ms=16, label=f"optimum {times[i, j]:.3f} s")
        ax.legend(loc="upper right")


def _lines(ax, axes: list[Axis], times: np.ndarray, units: dict) -> None:
    """Two axes, one of them a list: a line over the numeric one per list value."""
    num, lst = (0, 1) if axes[0].numeric else (1, 0)
    t = times if num == 0 else times.T
    x = np.array(axes[num].values) if axes[num].numeric else np.arange(len(axes[num].values))
    for k, value in enumerate(axes[lst].values):
        ax.plot(x, t[:, k], "o-", label=f"{axes[lst].name} = {value}")
    if np.isfinite(times).any():
        i, k = np.unravel_index(int(np.nanargmin(t)), t.shape)
        ax.plot(x[i], t[i, k], "*", color="C3", ms=16, label=f"optimum {t[i, k]:.3f} s")
    ax.set_xlabel(_label(axes[num], units))
    ax.set_ylabel("elapsed time [s]")
    ax.grid(alpha=0.3)
    ax.legend()


def plot(path: Path, axes: list[Axis], by_values: dict[tuple, dict], title: str,
         units: dict[str, str]) -> bool:
    """Write the sweep's plot to ``path`` (atomically); False if it has more than two axes."""
    if len(axes) > 2:
        return False
    times = grid_times(axes, by_values)
    failed = np.array([by_values.get(v, {}).get("status") == "failed"
                       for v in cartesian(axes)]).reshape(times.shape)
    fig = Figure(figsize=(7.5, 5.0), layout="constrained")
    ax = fig.add_subplot()
    if len(axes) == 1:
        _one_axis(ax, axes[0], times, failed, units)
    elif axes[0].numeric and axes[1].numeric:
        _heat_map(fig, ax, axes, times, units)
    else:
        _lines(ax, axes, times, units)
    ax.set_title(title, fontsize=10)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.png")
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, path)
    return True


def write_table(path: Path, axes: list[Axis], by_values: dict[tuple, dict],
                units: dict[str, str]) -> None:
    """``sweep.csv``: one row per case of the grid that has finished (atomic write)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.csv")
    with open(tmp, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["key", "status", *[_label(a, units) for a in axes], "elapsed_time [s]",
                    "ipopt_status", "iterations", "attempts", "warm_from", "solve_time [s]"])
        for values in cartesian(axes):
            row = by_values.get(values)
            if row is None:
                continue
            t = row["elapsed_time_s"]
            w.writerow([row["key"], row["status"], *values,
                        "" if t is None or math.isnan(t) else f"{t:.6f}", row["ipopt_status"],
                        row["iterations"], len(row["attempts"]), row["warm_from"] or "",
                        f"{row['solve_time_s']:.3f}"])
    os.replace(tmp, path)
