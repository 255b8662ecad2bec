"""``mintime sweep``: resumable parameter sweeps of one event for one car, locally or on Dask.

``mintime sweep EVENT --vehicle FILE --param arb_front=8000:20000:7 [--param cla=2.5:3.5:5]
[--param differential=open,locked] [--compliant] [--intervals N] --out DIR [--workers N]
[--scheduler tcp://HOST:8786]``, ``mintime sweep --study study.toml`` (the same in a file, any
number of axes) and ``mintime sweep --report DIR`` (re-plots from the table).

- Cases (:mod:`mintime.studies.sweep_case`) are keyed by the vehicle and tyre files' content, the
  overrides, the event and the options; each finished case is one row of ``DIR/sweep.sqlite``
  (:mod:`mintime.studies.sweep_store`: why SQLite), committed as it arrives, with its
  ``summary.json``
  (overrides and every effective value), ``channels.csv`` and ``warm.npz`` (the solution's
  primal and dual values) in ``DIR/cases/KEY/``.  Running
  the same command again solves only the keys missing from the table: a kill (Ctrl-C, kill -9)
  loses at most the cases in flight and never records one twice.
- A case that does not converge is recorded as failed with IPOPT's status after one retry from
  another first guess (:mod:`mintime.studies.sweep_worker`); it has no time and is not retried on
  resume.
- Each case starts from the nearest solved case of the same structure (primal and dual values),
  whether this run or an earlier one solved it (its ``warm.npz``): a resumed or extended sweep
  starts warm.  A worker builds one problem per structure and re-solves it with the case's
  parameter values.
- Parallel: one worker with ``workers=1`` runs in this process; more run, on Linux, as
  single-threaded worker processes forked from this one after it has built the first case's
  problem (:class:`_Forked`: one IPOPT per core, OMP_NUM_THREADS=1); elsewhere, or with
  ``--scheduler local``, on a dask.distributed ``LocalCluster``; or on the cluster of
  ``--scheduler ADDRESS`` (its workers must see the same paths: vehicle, tyre and track
  files).  The parent hands out one case per worker slot at a time, so every case can start
  from the latest solved neighbour, and is the table's only writer.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import logging
import math
import os
import sys
import time
import tomllib
import zipfile
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from mintime import files
from mintime.arguments import add_car_options
from ocp.errors import InputError, SolveError
from mintime.events import report
from mintime.events.run import RunResult
from mintime.studies.sweep_case import (KEY_VERSION, Axis, Case, axis_from_toml, cartesian,
                                        distance, event_identity, file_sha256, make_cases,
                                        parse_param)
from mintime.studies.sweep_report import PLOT, TABLE, grid_times, plot, write_table
from mintime.studies.sweep_store import FILE, Store
from mintime.studies.sweep_worker import intervals_of, prepare, solve_case
from tracks.events import Event, get_event
from vehicle import model as vehicle_model
from vehicle.parameters import VehicleSpec

CASES_DIR = "cases"
CASE_FILES = ("summary.json", "channels.csv", "warm.npz")
# warm.npz: the solved case's primal and dual values and structure key, to start the cases of a
# resumed or extended sweep from (skid-pad at 60 intervals: 67 kB, a quarter of channels.csv)
OUR_FILES = (FILE, f"{FILE}-journal", PLOT, TABLE)
KEEP_WARM = 32                  # solved neighbours kept in memory to start from
CONNECT_TIMEOUT = "10s"         # reaching a --scheduler
STUDY_KEYS = {"event", "vehicle", "out", "intervals", "compliant", "untimed_weight", "workers",
              "scheduler", "params"}


# ------------------------------------------------------------------------------- the result
@dataclass
class SweepResult:
    """The cases of one sweep's grid as recorded in its table.

    Attributes
    ----------
    out_dir : Path
        The sweep directory.
    axes : list of Axis
        The swept values, in grid order.
    rows : dict
        Grid values (a tuple, one per axis), in grid order -> the table's row (``status``,
        ``elapsed_time_s`` -- None when failed --, ``ipopt_status``, ``iterations``,
        ``attempts``, ``warm_from``, ``key``, ...).
    solved_now, failed_now, already : int
        Cases solved and failed by this call, and found in the table before it.
    """

    out_dir: Path
    axes: list[Axis]
    rows: dict[tuple, dict]
    units: dict[str, str] = field(default_factory=dict)
    solved_now: int = 0
    failed_now: int = 0
    already: int = 0

    def times(self) -> np.ndarray:
        """Elapsed times [s] on the grid (shape: one dimension per axis; NaN where failed)."""
        return grid_times(self.axes, self.rows)

    def best(self) -> tuple[tuple, float] | None:
        """The grid values of the fastest solved case and its time, or None."""
        solved = [(v, r["elapsed_time_s"]) for v, r in self.rows.items() if r["status"] == "solved"]
        return min(solved, key=lambda vt: vt[1]) if solved else None

    def failed(self) -> list[tuple]:
        """Grid values of the cases recorded as failed."""
        return [v for v, r in self.rows.items() if r["status"] == "failed"]


# ------------------------------------------------------------------------------- the pools
class _Serial:
    """One worker in this process (``workers=1``): a case runs when its result is asked for."""

    slots = 1

    def __init__(self):
        self._todo: OrderedDict = OrderedDict()

    def submit(self, case: Case, warm: dict | None):
        token = object()
        self._todo[token] = (case, warm)
        return token

    def next_done(self):
        token, (case, warm) = self._todo.popitem(last=False)
        return token, solve_case(case, warm)

    def close(self) -> None:
        self._todo.clear()


class _Dask:
    """Workers of a dask.distributed cluster: an embedded LocalCluster, or ``scheduler``'s."""

    def __init__(self, workers: int, scheduler: str | None):
        from distributed import Client, LocalCluster
        self.cluster = None
        if scheduler:
            try:
                self.client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError(f"--scheduler {scheduler}: cannot reach a Dask scheduler there "
                                 f"({type(exc).__name__}: {exc}); start one (dask scheduler, "
                                 "dask worker ADDRESS) or leave --scheduler out to use this "
                                 "machine's cores") from None
            self.slots = max(1, sum(self.client.nthreads().values()))
        else:
            os.environ["OMP_NUM_THREADS"] = "1"        # inherited by the worker processes
            self.cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
            self.slots = workers
        self.futures: dict = {}

    def submit(self, case: Case, warm: dict | None):
        fut = self.client.submit(solve_case, case, warm, pure=False)
        self.futures[fut.key] = fut
        return fut.key

    def next_done(self):
        from distributed import wait
        done, _ = wait(list(self.futures.values()), return_when="FIRST_COMPLETED")
        fut = next(iter(done))
        del self.futures[fut.key]
        return fut.key, fut.result()

    def close(self) -> None:
        for fut in self.futures.values():
            fut.cancel()
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


class _Forked:
    """Worker processes forked from this one (``concurrent.futures`` over ``multiprocessing``'s
    fork start method) after it has built the first case's problem: a worker starts with the
    modules imported, the problem built and its compiled derivatives loaded.

    Why not the LocalCluster here: a 20-case skid-pad sweep is about 8 s of solving on one
    core, and a LocalCluster of 2 workers spent 1.7-2.6 s starting and each worker 2-3 s more
    importing and building before its first solve (bench/bench_sweep.py), which left a
    speed-up of 0.9-1.3 on 2 cores.
    """

    def __init__(self, workers: int, first: Case):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor
        os.environ["OMP_NUM_THREADS"] = "1"        # inherited by the worker processes
        prepare(first)
        self.executor = ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork"),
                                            initializer=_exit_with_parent,
                                            initargs=(os.getpid(),))
        self.slots = workers
        self.futures: dict = {}

    def submit(self, case: Case, warm: dict | None):
        fut = self.executor.submit(solve_case, case, warm)
        self.futures[id(fut)] = fut
        return id(fut)

    def next_done(self):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool
        done, _ = wait(list(self.futures.values()), return_when=FIRST_COMPLETED)
        fut = next(iter(done))
        del self.futures[id(fut)]
        try:
            return id(fut), fut.result()
        except BrokenProcessPool:
            raise SolveError("a sweep worker process died (killed, or out of memory) while "
                             "solving; the finished cases are kept: run the same command again "
                             "to solve the rest, or use --workers 1") from None

    def close(self) -> None:
        self.executor.shutdown(wait=True, cancel_futures=True)


PARENT_POLL_S = 0.5             # how often a forked worker checks that its parent lives


def _exit_with_parent(parent: int) -> None:
    """In a forked worker: end this process when the sweep's process is gone (killed with
    SIGKILL it cannot stop its workers, and a worker blocked on the task queue would wait
    forever, holding its memory).  A daemon thread polls the parent's pid."""
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)
    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _pool(workers: int, scheduler: str | None, first: Case):
    """The pool for ``workers`` slots: this process, forked workers or a Dask cluster."""
    if workers == 1 and not scheduler:
        return _Serial()
    if scheduler is None and sys.platform.startswith("linux"):
        return _Forked(workers, first)     # macOS: forking after system libraries is unsafe
    return _Dask(workers, None if scheduler == "local" else scheduler)


# ------------------------------------------------------------------------------- progress
class Progress:
    """``sweep  12/20 done  1 failed  ~35 s left`` on a stream (overwritten on a terminal)."""

    def __init__(self, stream: TextIO | None, total: int, already: int):
        self.stream, self.total, self.done, self.failed = stream, total, already, 0
        self.start, self.new = time.perf_counter(), 0
        self.tty = bool(getattr(stream, "isatty", lambda: False)())
        self._show()

    def update(self, failed: bool) -> None:
        self.done, self.new = self.done + 1, self.new + 1
        self.failed += failed
        self._show()

    def _show(self) -> None:
        if self.stream is None:
            return
        left = self.total - self.done
        eta = "" if not self.new else \
            f"  ~{(time.perf_counter() - self.start) / self.new * left:.0f} s left"
        line = f"  sweep  {self.done}/{self.total} done  {self.failed} failed{eta}"
        self.stream.write(f"\r{line}   " if self.tty else line + "\n")
        if self.tty and left == 0:
            self.stream.write("\n")
        self.stream.flush()


# ---------------------------------------------------------------------------- the driver
def _check_dir(out_dir: Path) -> None:
    """InputError unless ``out_dir`` is new, empty or a sweep directory."""
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out '{out_dir}' exists and is not a directory; give a directory")
    if out_dir.is_dir():
        foreign = sorted(p.name for p in out_dir.iterdir()
                         if p.name not in OUR_FILES and not (p.name == CASES_DIR and p.is_dir()))
        if foreign:
            raise InputError(f"--out '{out_dir}' holds files that are not a sweep's "
                             f"({', '.join(foreign[:5])}); give a new or a sweep directory")


def _spec_path(spec: VehicleSpec | str | Path | None) -> tuple[Path, VehicleSpec]:
    """The vehicle file and its car; a VehicleSpec must be a file's car unchanged."""
    if isinstance(spec, VehicleSpec):
        path = spec.path or vehicle_model.load(None).path
        if vehicle_model.load(path).values != spec.values:
            raise InputError("the car was changed after loading it (with_values); a sweep "
                             "keys its cases by the vehicle file, so put the changes in a file "
                             "or sweep them as params")
        return Path(path), spec
    loaded = vehicle_model.load(spec)
    return Path(loaded.path), loaded


def _identity(base: dict) -> str:
    """Hash of the car, event and options of a sweep (not its axes)."""
    keep = {k: base[k] for k in ("vehicle_sha256", "tyre_sha256", "event_id", "compliant",
                                 "intervals", "untimed_weight")}
    text = json.dumps({"key_version": KEY_VERSION, **keep}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


def _open_store(out_dir: Path, base: dict, axes: list[Axis]) -> Store:
    """The directory's table, checked to be a sweep of the same car, event and options."""
    _check_dir(out_dir)
    (out_dir / CASES_DIR).mkdir(parents=True, exist_ok=True)
    store = Store(out_dir)
    ident, old = _identity(base), store.study()
    if old is not None and old[0] != ident:
        store.close()
        d = old[1]
        raise InputError(f"--out '{out_dir}' holds a sweep of another car, event or options "
                         f"(event {d['event']}, vehicle {d['vehicle_file']} sha256 "
                         f"{d['vehicle_sha256'][:12]}, intervals {d['intervals']}, compliant "
                         f"{d['compliant']}); give another --out to sweep this one")
    store.set_study(ident, {"event": base["event"], "vehicle_file": base["vehicle_path"],
                            "vehicle_sha256": base["vehicle_sha256"],
                            "tyre_sha256": base["tyre_sha256"], "intervals": base["intervals"],
                            "compliant": base["compliant"],
                            "untimed_weight": base["untimed_weight"],
                            "axes": [[a.name, list(a.values)] for a in axes]})
    return store


def _summary(case: Case, spec: VehicleSpec, event: Event, out: dict) -> dict:
    """``summary.json`` of a case: the run's summary (solved) plus the case's identity."""
    car = spec.with_values(**case.changes)
    info = {"event": event.name, "status": "failed", "elapsed_time_s": None}
    if out["solution"] is not None:
        solve = sum(a["solve_time_s"] for a in out["attempts"])
        result = RunResult(event, car, out["solution"], out["lap_times_s"],
                           out["elapsed_time_s"], {"build_s": out["build_time_s"],
                                                   "solve_s": solve,
                                                   "total_s": out["total_time_s"]},
                           case.untimed_weight)
        info = {**report.summary(result), "status": "solved"}
    info.update(files=list(CASE_FILES if out["solution"] is not None else CASE_FILES[:1]),
                case_key=case.key, case=case.identity(), overrides=dict(case.overrides),
                compliant=case.compliant, effective_values=car.values,
                tyre_sha256=case.tyre_sha256, attempts=out["attempts"],
                warm_from=out["warm_from"], structure=out["structure"], worker=out["worker"],
                worker_peak_rss_mb=out["worker_peak_rss_mb"], case_total_time_s=out["total_time_s"],
                case_cpu_time_s=out["cpu_time_s"])
    return info


def _record(store: Store, out_dir: Path, case: Case, spec: VehicleSpec, event: Event,
            out: dict) -> dict:
    """The case's files (atomically), then its row (one transaction); returns the row."""
    info = _summary(case, spec, event, out)

    def fill(tmp: Path) -> dict:
        (tmp / "summary.json").write_text(json.dumps(info, indent=2) + "\n")
        if out["solution"] is not None:
            report.write_csv(out["solution"], tmp / "channels.csv")
            np.savez(tmp / "warm.npz", structure=np.array(out["structure"]),
                     **{k: out["solution"].warm[k] for k in WARM_ARRAYS})
        return info
    files.write_atomically(out_dir / CASES_DIR / case.key, fill, CASE_FILES)
    last = out["attempts"][-1]
    row = {"key": case.key, "status": "solved" if out["solution"] is not None else "failed",
           "overrides": dict(case.overrides), "elapsed_time_s": out["elapsed_time_s"],
           "lap_times_s": out["lap_times_s"], "ipopt_status": last["status"],
           "iterations": sum(a["iterations"] for a in out["attempts"]),
           "attempts": out["attempts"], "warm_from": out["warm_from"],
           "solve_time_s": sum(a["solve_time_s"] for a in out["attempts"]),
           "structure": out["structure"], "worker": out["worker"]}
    store.add(row)
    return row


WARM_ARRAYS = ("x", "lam_x", "lam_g")


class _Neighbours:
    """Solved cases' primal and dual values, to start new cases from: the latest ones solved in
    this run (in memory), and the cases solved by an earlier run of the sweep directory (their
    ``warm.npz``, read when one of them is the nearest)."""

    def __init__(self, on_disk: dict[str, tuple[Case, Path]] | None = None):
        self.items: OrderedDict[str, tuple[Case, dict]] = OrderedDict()
        self.on_disk = dict(on_disk or {})

    def add(self, case: Case, out: dict) -> None:
        if out["solution"] is None:
            return
        self._keep(case, {"structure": out["structure"], "from": case.key,
                          **out["solution"].warm})

    def _keep(self, case: Case, warm: dict) -> None:
        self.items[case.key] = (case, warm)
        self.items.move_to_end(case.key)
        while len(self.items) > KEEP_WARM:
            self.items.popitem(last=False)

    def nearest(self, case: Case) -> dict | None:
        """The warm start of the solved case nearest to ``case`` (of its structure), or None;
        on a tie one solved in this run.  The files are searched only when no case of this run
        is next to ``case`` (no other case is nearer: a case at distance 0 is ``case``)."""
        mine = min(((distance(case, c), k) for k, (c, _) in self.items.items()), default=None)
        if mine is not None and mine[0] <= 1.0:
            return self.items[mine[1]][1]
        while True:
            disk = min(((distance(case, c), k) for k, (c, _) in self.on_disk.items()
                        if k not in self.items), default=None)
            if disk is None or (mine is not None and mine[0] <= disk[0]):
                break
            if math.isinf(disk[0]):
                return None
            solved, path = self.on_disk[disk[1]]
            warm = _read_warm(path, solved.key)
            if warm is not None:
                self._keep(solved, warm)
                return warm
            del self.on_disk[disk[1]]            # unreadable: try the next nearest
        return None if mine is None or math.isinf(mine[0]) else self.items[mine[1]][1]


def _read_warm(path: Path, key: str) -> dict | None:
    """The warm start in a case's ``warm.npz`` (as :attr:`Solution.warm`, with its structure
    and case key), or None if it is missing or unreadable: the case then starts from another
    neighbour or cold, never from bad numbers (the worker also checks the structure key)."""
    try:
        with np.load(path, allow_pickle=False) as f:
            warm = {k: np.asarray(f[k], float).ravel() for k in WARM_ARRAYS}
            structure = str(f["structure"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, EOFError):
        return None
    if not all(np.all(np.isfinite(v)) for v in warm.values()):
        return None
    return {"structure": structure, "from": key, **warm}


def _solved_on_disk(out_dir: Path, cases: list[Case], done: set[str]) -> dict:
    """The grid's cases solved by an earlier run that left a ``warm.npz``: key -> (case, path)."""
    found = {}
    for case in cases:
        path = out_dir / CASES_DIR / case.key / "warm.npz"
        if case.key in done and path.is_file():
            found[case.key] = (case, path)
    return found


def _chunks(todo: list[Case], slots: int) -> list[list[Case]]:
    """The cases (in grid order) cut into ``slots`` contiguous runs, one per worker slot."""
    size = math.ceil(len(todo) / slots)
    return [todo[i:i + size] for i in range(0, len(todo), size)]


def _next_case(chunks: list[list[Case]], slot: int) -> Case | None:
    """The next case of the slot's own run (its previous case is the nearest solved one), or,
    when that run is done, the last case of the longest other run (which that run reaches
    last)."""
    if chunks[slot]:
        return chunks[slot].pop(0)
    longest = max(chunks, key=len)
    return longest.pop() if longest else None


def _solve_missing(todo: list[Case], pool, store: Store, out_dir: Path, spec: VehicleSpec,
                   event: Event, progress: Progress, on_disk: dict | None = None
                   ) -> tuple[int, int]:
    """Hand out the cases one per free slot -- each slot walks its own run of neighbouring
    cases, so each case starts from the one solved before it, or from the nearest case an
    earlier run solved (``on_disk``, :func:`_solved_on_disk`) -- and record each as it
    finishes.  Returns (solved, failed)."""
    chunks, inflight, near = _chunks(todo, pool.slots), {}, _Neighbours(on_disk)
    solved = failed = 0

    def hand_out(slot: int) -> None:
        case = _next_case(chunks, slot)
        if case is not None:
            inflight[pool.submit(case, near.nearest(case))] = (case, slot)
    for slot in range(len(chunks)):
        hand_out(slot)
    while inflight:
        token, out = pool.next_done()
        case, slot = inflight.pop(token)
        near.add(case, out)
        hand_out(slot)          # before writing this case's files: the worker does not wait
        row = _record(store, out_dir, case, spec, event, out)
        ok = row["status"] == "solved"
        solved, failed = solved + ok, failed + (not ok)
        progress.update(not ok)
    return solved, failed


def _base(event_text: str, event: Event, path: Path, spec: VehicleSpec, compliant: bool,
          intervals: int | None, untimed_weight: float) -> dict:
    """The fields every case of a sweep shares."""
    if not 0.0 < untimed_weight <= 1.0:
        raise InputError(f"untimed weight {untimed_weight!r} is out of range; give a number in "
                         "(0, 1]")
    return {"vehicle_path": str(path.resolve()), "vehicle_sha256": spec.sha256,
            "tyre_sha256": file_sha256(spec["tyre_file"]), "event": event_text,
            "event_id": event_identity(event_text, event.name), "compliant": bool(compliant),
            "intervals": intervals_of(event, intervals), "untimed_weight": float(untimed_weight)}


def _axes(spec: VehicleSpec, params: dict[str, Any] | list[Axis]) -> list[Axis]:
    if isinstance(params, dict):
        return [axis_from_toml(spec, k, v, "sweep params") for k, v in params.items()]
    return list(params)


def _validate(cases: list[Case], spec: VehicleSpec) -> None:
    """Every case's car is valid (ranges, cross-checks): an InputError before any solve."""
    for case in cases:
        try:
            spec.with_values(**case.changes)
        except InputError as exc:
            values = ", ".join(f"{k}={v}" for k, v in case.overrides)
            raise InputError(f"sweep case {values}: {exc}") from None


def sweep(event: str, spec: VehicleSpec | str | Path | None, params: dict[str, Any] | list[Axis],
          out_dir: str | Path, workers: int | None = None, scheduler: str | None = None,
          intervals: int | None = None, compliant: bool = False, untimed_weight: float = 1.0,
          progress: TextIO | None = None) -> SweepResult:
    """Solve every case of a grid not yet in ``out_dir``'s table; return the grid's table.

    Parameters
    ----------
    event : str
        ``'skidpad'``, ``'acceleration'`` or a track file path.
    spec : VehicleSpec, path or None
        The car: a vehicle file (None: the default car) or a car loaded from one, unchanged.
    params : dict
        Vehicle value name -> its values: a list (``[8000.0, 12000.0]``, ``['open',
        'locked']``), ``'from:to:count'`` or ``{'from', 'to', 'count'}``; SI as in the file.
        The grid is every combination.
    out_dir : str or Path
        Sweep directory (created; resumed if it holds a sweep of the same car, event and
        options; an InputError if of another one).
    workers : int, optional
        Worker processes on this machine (default: every core; 1 solves in this process).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://HOST:8786``) instead of local workers, or
        ``'local'`` for an embedded dask.distributed LocalCluster of ``workers`` processes
        instead of forked ones.
    intervals, compliant, untimed_weight
        As ``mintime solve``.
    progress : file-like, optional
        Stream for the progress line (``sys.stderr``); None is silent.

    Returns
    -------
    SweepResult
        Every recorded case of the grid (``times()``, ``best()``, ``failed()``).
    """
    out_dir = Path(out_dir)
    ev = get_event(event)
    path, car = _spec_path(spec)
    axes = _axes(car, params)
    base = _base(event, ev, path, car, compliant, intervals, untimed_weight)
    cases = make_cases(axes, base)
    _validate(cases, car)
    workers = (os.cpu_count() or 1) if workers is None else workers
    if workers < 1:
        raise InputError(f"--workers {workers}: give at least 1")
    with files.out_lock(out_dir):          # one sweep process per directory
        result, todo = _run_locked(out_dir, base, axes, cases, car, ev, workers, scheduler,
                                   progress)
    result.already = len(cases) - len(todo)
    _outputs(result, ev.name)
    return result


def _run_locked(out_dir: Path, base: dict, axes: list[Axis], cases: list[Case],
                car: VehicleSpec, ev: Event, workers: int, scheduler: str | None,
                progress: TextIO | None) -> tuple[SweepResult, list[Case]]:
    """The body of :func:`sweep` under the directory's lock; the result and the cases that
    were missing."""
    store = _open_store(out_dir, base, axes)
    try:
        done = store.keys()
        todo = [c for c in cases if c.key not in done]
        bar = Progress(progress, len(cases), len(cases) - len(todo))
        solved = failed = 0
        if todo:
            pool = _pool(min(workers, len(todo)), scheduler, todo[0])
            try:
                solved, failed = _solve_missing(todo, pool, store, out_dir, car, ev, bar,
                                                _solved_on_disk(out_dir, cases, done))
            finally:
                pool.close()
        result = table(out_dir, store, axes, car)
    finally:
        store.close()
    result.solved_now, result.failed_now = solved, failed
    return result, todo


def table(out_dir: Path, store: Store, axes: list[Axis], spec: VehicleSpec | None) -> SweepResult:
    """The grid of ``axes`` as recorded in ``store``."""
    by_key = {r["key"]: r for r in store.rows()}
    names, found = [a.name for a in axes], {}
    for row in by_key.values():
        if set(row["overrides"]) == set(names):
            found[tuple(row["overrides"][n] for n in names)] = row
    rows = {v: found[v] for v in cartesian(axes) if v in found}       # in grid order
    units = {a.name: spec.params[a.name].unit for a in axes} if spec is not None else {}
    return SweepResult(out_dir, axes, rows, units)


def _outputs(result: SweepResult, event_name: str) -> None:
    """``sweep.csv`` and ``sweep.png`` from the table."""
    write_table(result.out_dir / TABLE, result.axes, result.rows, result.units)
    names = " x ".join(a.name for a in result.axes)
    plot(result.out_dir / PLOT, result.axes, result.rows,
         f"mintime sweep {event_name}: {names} (model results)", result.units)


# ------------------------------------------------------------------------- command line
def add_command(sub) -> None:
    """Add ``mintime sweep`` to the subparsers ``sub``."""
    sw = sub.add_parser(
        "sweep", help="solve an event over a grid of vehicle values (resumable, parallel)",
        description="Solve the event for every combination of the --param values, each case "
                    "started from a solved neighbour; results are appended per case to "
                    "DIR/sweep.sqlite (with DIR/cases/KEY/summary.json and channels.csv), so the "
                    "same command again solves only the missing cases. Values in SI as in the "
                    "vehicle file.")
    sw.add_argument("event", metavar="EVENT", nargs="?", default=None,
                    help="skidpad, acceleration or the path of a track file")
    sw.add_argument("--param", metavar="NAME=VALUES", action="append", default=[],
                    help="a swept value: NAME=from:to:count (e.g. arb_front=8000:20000:7) or "
                         "NAME=a,b,c (e.g. differential=open,locked); repeat for a grid")
    sw.add_argument("--study", metavar="FILE", type=Path, default=None,
                    help="TOML study file: event, vehicle, out, options and a [params] table")
    sw.add_argument("--report", metavar="DIR", type=Path, default=None,
                    help="only re-plot and print the table of the sweep in DIR")
    sw.add_argument("--out", metavar="DIR", type=Path, default=None,
                    help="sweep directory (resumed if it holds this sweep)")
    sw.add_argument("--workers", metavar="N", type=int, default=None,
                    help="worker processes (default: every core; 1: in this process)")
    sw.add_argument("--scheduler", metavar="ADDRESS", default=None,
                    help="a running Dask scheduler, e.g. tcp://HOST:8786 (workers need the "
                         "same files at the same paths), or 'local' for an embedded Dask "
                         "LocalCluster instead of forked worker processes")
    add_car_options(sw)


def _study(path: Path) -> dict:
    """A study file's settings (paths relative to the file), checked."""
    try:
        data = tomllib.loads(path.read_text())
    except OSError as exc:
        raise InputError(f"study file '{path}' cannot be read: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"study file '{path}' is not valid TOML: {exc}") from None
    unknown = sorted(set(data) - STUDY_KEYS)
    if unknown:
        raise InputError(f"study file '{path}': unknown key {unknown[0]!r} (keys: "
                         f"{', '.join(sorted(STUDY_KEYS))})")
    if "event" not in data or not isinstance(data.get("params"), dict) or not data["params"]:
        raise InputError(f"study file '{path}' needs event = \"skidpad\" (or acceleration, a "
                         "track file) and a [params] table, e.g. arb_front = "
                         "\"8000:20000:7\"")
    here = path.parent
    for key in ("vehicle", "out"):
        if key in data:
            data[key] = here / str(data[key])
    event = str(data["event"])
    if event.lower() not in ("skidpad", "skid-pad", "acceleration", "accel"):
        data["event"] = str(here / event)
    return data


def _settings(args: argparse.Namespace) -> dict:
    """The sweep's settings from the command line or the study file (flags win)."""
    if args.study is not None:
        if args.event is not None or args.param:
            raise InputError("give either --study FILE or EVENT with --param, not both")
        s = _study(args.study)
    else:
        if args.event is None or not args.param:
            raise InputError("mintime sweep needs EVENT and at least one --param NAME=VALUES "
                             "(or --study FILE, or --report DIR)")
        s = {"event": args.event}
    flags = {"vehicle": args.vehicle, "out": args.out, "workers": args.workers,
             "scheduler": args.scheduler, "intervals": args.intervals}
    s.update({k: v for k, v in flags.items() if v is not None})
    s["compliant"] = bool(s.get("compliant", False) or args.compliant)
    s.setdefault("untimed_weight", args.untimed_weight)
    if "out" not in s:
        raise InputError("mintime sweep needs --out DIR (the sweep directory; run the same "
                         "command again to resume)")
    return s


def format_table(result: SweepResult, title: str) -> str:
    """The printed table: one line per case of the grid, then the optimum."""
    names = [a.name for a in result.axes]
    width = max(12, *(len(n) + 2 for n in names))
    lines = [title, "  " + "".join(f"{n:>{width}}" for n in names) + f"{'time [s]':>12}  solver"]
    for values in cartesian(result.axes):
        row = result.rows.get(values)
        cells = "".join(f"{v:>{width}.6g}" if isinstance(v, float) else f"{str(v):>{width}}"
                        for v in values)
        if row is None:
            lines.append(f"  {cells}{'-':>12}  not solved yet")
        elif row["status"] == "failed":
            lines.append(f"  {cells}{'failed':>12}  {row['ipopt_status']} "
                         f"({len(row['attempts'])} attempts)")
        else:
            start = "warm" if row["warm_from"] else "cold"
            lines.append(f"  {cells}{row['elapsed_time_s']:>12.4f}  {row['ipopt_status']}, "
                         f"{row['iterations']} it., {start}")
    best = result.best()
    if best is not None:
        shown = ", ".join(f"{n}={v:g}" if isinstance(v, float) else f"{n}={v}"
                          for n, v in zip(names, best[0]))
        lines.append(f"  optimum: {shown}: {best[1]:.4f} s")
    lines.append(f"  {result.solved_now} solved and {result.failed_now} failed now, "
                 f"{result.already} already in '{result.out_dir}'; table {FILE}, plot {PLOT}")
    return "\n".join(lines)


def _report(out_dir: Path, stdout: TextIO) -> int:
    """``mintime sweep --report DIR``: re-plot and print from the table."""
    store = Store(out_dir, create=False)
    try:
        stored = store.study()
        if stored is None:
            raise InputError(f"'{out_dir}' holds an empty sweep table; run the sweep first")
        d = stored[1]
        axes = [Axis(n, tuple(v)) for n, v in d["axes"]]
        result = table(out_dir, store, axes, None)
    finally:
        store.close()
    try:
        params = vehicle_model.load(d["vehicle_file"]).params
        result.units = {a.name: params[a.name].unit for a in axes}
    except InputError:
        pass                     # the vehicle file moved: plot without units
    result.already = len(result.rows)
    _outputs(result, d["event"])
    print(format_table(result, f"mintime sweep --report {out_dir}  (event {d['event']})"),
          file=stdout)
    return 0


def run(args: argparse.Namespace, stdout: TextIO, stderr: TextIO) -> int:
    """``mintime sweep``: solve the missing cases, write the table and plot, print them."""
    if args.report is not None:
        if args.event or args.param or args.study:
            raise InputError("--report DIR only re-plots a sweep; give it alone")
        return _report(args.report, stdout)
    s = _settings(args)
    spec = vehicle_model.load(s.get("vehicle"))
    axes = [parse_param(spec, p) for p in args.param] if args.study is None else \
        [axis_from_toml(spec, k, v, f"study file '{args.study}'") for k, v in s["params"].items()]
    result = sweep(s["event"], spec, axes, s["out"], s.get("workers"), s.get("scheduler"),
                   s.get("intervals"), s["compliant"], float(s["untimed_weight"]),
                   None if args.quiet else stderr)
    print(format_table(result, f"mintime sweep {s['event']}  (vehicle: {spec.path})"),
          file=stdout)
    if result.best() is None:
        raise SolveError(f"no case of the sweep converged (IPOPT: "
                         f"{', '.join(sorted({r['ipopt_status'] for r in result.rows.values()}))})"
                         f"; the failures are recorded in '{result.out_dir}'. Hint: check the "
                         "swept range for implausible values, or try more --intervals")
    return 0
