"""Results of a run on disk: ``summary.json``, ``channels.csv`` and three PNG plots.

:func:`write_results` writes everything into a hidden temporary directory next to the output
directory and only then puts it in place, so a run that fails half-way leaves no half-written
results, and an existing results directory is either replaced as a whole or left untouched.
A directory that holds files mintime did not write is never replaced (:func:`check_out_dir`).

Before a solve (issue 11), :func:`check_out_dir` also finds every problem of the path itself
-- a parent that is a file, a name longer than the file system allows (with the hidden
siblings' suffix), a parent that cannot be written (probed by creating a file: permissions, a
read-only file system) -- and :func:`out_lock` claims the directory: a lock file
``.NAME.lock`` beside it holds the writer's pid under an exclusive ``flock``, so a second run
writing to the same ``--out`` is refused with that pid, and the lock of a killed run (the kernel
drops the ``flock`` with the process) is taken over.  The holder of the lock removes the hidden
``.NAME.tmp-PID-*`` directories of runs that are no longer alive; a ``.NAME.old-PID-*`` left by
a run killed between its two renames is the previous result and is put back if ``NAME`` is
missing.  A result whose time column does not increase strictly is never written
(:func:`check_time`).
"""

from __future__ import annotations

import contextlib
import csv
import errno
import fcntl
import json
import os
import shutil
import tempfile
import uuid
from datetime import datetime
from pathlib import Path
from typing import Callable

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from mintime import __version__
from mintime.errors import InputError, MintimeError, SolveError
from mintime.events.run import RunResult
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
        "solver_fallback": sol.stats.get("fallback"),   # a second IPOPT strategy (mintime.events.run)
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


# ------------------------------------------------------------------------ atomic output
def check_out_dir(out_dir: Path, files=RESULT_FILES, dirs=()) -> None:
    """Raise InputError unless ``out_dir`` may be (re)placed by a results directory.

    Allowed: a path that does not exist, an empty directory, or a directory holding only the
    ``files`` and subdirectories ``dirs`` mintime writes (a previous result).  Anything else
    would be lost on replacing it.
    """
    out_dir = Path(out_dir)
    _check_out_path(out_dir)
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
    """Every result file into ``tmp``; return the summary (SolveError: see :func:`check_time`)."""
    check_time(result.solution)
    info = summary(result)
    write_csv(result.solution, tmp / "channels.csv")
    plot_track(result, tmp / "track.png")
    plot_channels(result, tmp / "channels.png")
    plot_gg(result, tmp / "gg.png")
    (tmp / "summary.json").write_text(json.dumps(info, indent=2) + "\n")
    return info


SIBLING_OVERHEAD = 32   # characters the hidden siblings add to the name: '.', '.tmp-PID-8hex'


def _first_existing(path: Path) -> Path:
    """``path`` or its nearest ancestor that exists (lstat), InputError if the system refuses."""
    probe = path
    while True:
        try:
            os.lstat(probe)
            return probe
        except OSError as exc:
            if exc.errno not in (errno.ENOENT, errno.ENOTDIR, errno.ENAMETOOLONG):
                reason = exc.strerror or str(exc)
                raise InputError(f"--out '{_cut(path)}' is not a usable path ({reason}); give "
                                 "a path of plain names") from None
            if probe.parent == probe:
                return probe
            probe = probe.parent
        except ValueError as exc:
            reason = getattr(exc, "strerror", None) or str(exc)
            raise InputError(f"--out '{_cut(path)}' is not a usable path ({reason}); give a "
                             "shorter path of plain names") from None


def _cut(path: Path, limit: int = 120) -> str:
    """A path cut to ``limit`` characters for messages."""
    text = str(path)
    return text if len(text) <= limit else text[:limit // 2] + "..." + text[-limit // 2:]


def _check_out_path(out_dir: Path) -> None:
    """InputError for an ``--out`` that cannot be created or written, found before a solve.

    A NUL character, a name longer than the file system's ``NAME_MAX`` less
    :data:`SIBLING_OVERHEAD` (the hidden siblings next to it), an ancestor that is a file, and a
    nearest existing directory in which no file can be created (permissions, read-only file
    system; probed by creating and removing a file, since ``os.access`` says yes to root).
    """
    if "\0" in str(out_dir):
        raise InputError(f"--out {_cut(out_dir)!r} contains a NUL character; give a plain path")
    absolute = Path(os.path.abspath(out_dir))
    base = _first_existing(absolute)
    anchor = base if base.is_dir() else base.parent
    try:
        name_max = os.pathconf(anchor, "PC_NAME_MAX")
    except (OSError, ValueError):
        name_max = 255
    too_long = [p for p in absolute.parts if len(os.fsencode(p)) > name_max]
    if too_long or len(os.fsencode(absolute.name)) > name_max - SIBLING_OVERHEAD:
        raise InputError(f"--out '{_cut(out_dir)}': the name {_cut(Path((too_long or [absolute.name])[0]), 40)!r} "
                         f"is too long for the file system (at most {name_max - SIBLING_OVERHEAD} "
                         "characters for the results directory); give a shorter name")
    if base != absolute and not base.is_dir():
        raise InputError(f"--out '{_cut(out_dir)}' lies under '{base}', which is a file, not a "
                         "directory; give a path under a directory")
    _probe_writable(out_dir, base if base != absolute else absolute.parent)   # renames go there


def _probe_writable(out_dir: Path, directory: Path) -> None:
    """InputError unless a file can be created in ``directory``."""
    try:
        fd, name = tempfile.mkstemp(prefix=".mintime-probe-", dir=directory)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise InputError(f"--out '{_cut(out_dir)}' cannot be written: '{directory}' refuses new "
                         f"files ({exc.strerror or exc}); give a writable --out") from None


# ------------------------------------------------------------------- lock, stale siblings
_HELD: dict[str, int] = {}   # lock path -> nesting depth of out_lock in this process


def _pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists (a pid of another user counts as alive)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def lock_path(out_dir: Path) -> Path:
    """The lock file of ``out_dir``: ``.NAME.lock`` beside it (the directory is replaced)."""
    out_dir = Path(os.path.abspath(out_dir))
    return out_dir.parent / f".{out_dir.name}.lock"


def _acquire(lock: Path, out_dir: Path) -> int | None:
    """An open descriptor of ``lock`` under an exclusive flock holding our pid; InputError if
    another live process holds it.  None where the file system has no locks (then unlocked)."""
    for _ in range(10):
        fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip() or "unknown"
            os.close(fd)
            raise InputError(f"--out '{out_dir}' is being written by another mintime run (pid "
                             f"{holder}; lock '{lock}'); wait for it to finish or give another "
                             "--out") from None
        except OSError:
            os.close(fd)
            return None
        try:
            same = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if same:
            os.ftruncate(fd, 0)
            os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
            return fd
        os.close(fd)   # the holder removed it between our open and flock: try again
    raise InputError(f"--out '{out_dir}': could not take the lock '{lock}' (it keeps changing); "
                     "another run is using this --out")


def clean_stale(out_dir: Path) -> None:
    """Remove the hidden siblings of ``out_dir`` left by runs that are no longer alive.

    ``.NAME.tmp-PID-*``: half-written results, removed.  ``.NAME.old-PID-*``: the previous
    result of a run killed between its two renames: put back at ``out_dir`` if that is missing,
    else removed.  Siblings of live processes are left alone.
    """
    out_dir = Path(os.path.abspath(out_dir))
    prefix = f".{out_dir.name}."
    try:
        entries = [p for p in out_dir.parent.iterdir() if p.name.startswith(prefix)]
    except OSError:
        return
    for entry in sorted(entries):
        kind, _, rest = entry.name[len(prefix):].partition("-")
        pid = rest.partition("-")[0]
        if kind not in ("tmp", "old") or not pid.isdigit() or _pid_alive(int(pid)):
            continue
        if kind == "old" and not os.path.lexists(out_dir):
            with contextlib.suppress(OSError):
                os.replace(entry, out_dir)
                continue
        shutil.rmtree(entry, ignore_errors=True)


@contextlib.contextmanager
def out_lock(out_dir: Path):
    """Hold the lock of ``out_dir`` (see the module notes) for the ``with`` block.

    Creates the parent directories (so before a solve, the lock can be taken), removes stale
    siblings of dead runs once the lock is held.  Re-entrant within one process.

    Raises
    ------
    InputError
        Another live mintime process writes to ``out_dir``, or the lock cannot be created.
    """
    _check_out_path(Path(out_dir))
    lock = lock_path(out_dir)
    key = str(lock)
    if key in _HELD:
        _HELD[key] += 1
        try:
            yield
        finally:
            _HELD[key] -= 1
        return
    created = [d for d in (lock.parent, *lock.parent.parents) if not os.path.lexists(d)]
    try:
        lock.parent.mkdir(parents=True, exist_ok=True)
        fd = _acquire(lock, Path(out_dir))
    except OSError as exc:
        _remove_empty(created)
        raise InputError(f"--out '{_cut(Path(out_dir))}': cannot create the lock file '{lock}' "
                         f"({exc.strerror or exc}); give a writable --out") from None
    except InputError:
        _remove_empty(created)
        raise
    _HELD[key] = 1
    try:
        clean_stale(Path(out_dir))
        yield
    finally:
        del _HELD[key]
        if fd is not None:
            with contextlib.suppress(OSError):
                os.unlink(lock)
            os.close(fd)
        _remove_empty(created)


def _remove_empty(created: list[Path]) -> None:
    """Remove the directories ``out_lock`` created that are still empty (a failed run leaves
    nothing behind, not even the parents of ``--out``)."""
    for directory in created:        # deepest first
        with contextlib.suppress(OSError):
            os.rmdir(directory)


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
    with out_lock(out_dir):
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
