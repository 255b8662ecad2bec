"""What ``bench/fuzz_inputs.py``, ``fuzz_logs.py`` and ``fuzz_tracks.py`` share.

Each script keeps its cases (drawn from a property-test module's strategies) and how one case
is judged; the rest is here: the common options (:func:`parser`), drawing the cases
(:func:`draw`), running them in worker processes with a kill past a time limit (:class:`Pool`),
judging a ``mintime`` exit (:func:`judge_exit`, :func:`run_mintime`), the table of outcomes, the
failing cases and their kept files (:class:`Tally`, :func:`finish`).

An outcome is ``(name, detail, seconds)``; the names are the script's ``OUTCOMES``, its
``FAILURES`` make the exit status 1.  Importing this module puts the repository and ``tests/``
on ``sys.path`` (the strategies live in the property-test modules).
"""

from __future__ import annotations

import argparse
import collections
import concurrent.futures
import multiprocessing
import os
import statistics
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any, Callable, Sequence

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

from _properties import Hang  # noqa: E402

Outcome = tuple[str, str, float]
Judge = Callable[[Any], tuple[str, str]]
NOT_TIMED = ("not run", "skipped")  # outcomes of cases that did not run


# ----------------------------------------------------------------------------- options, cases
def parser(doc: str, n_help: str = "cases", timeout: float = 30.0,
           timeout_help: str = "s per case") -> argparse.ArgumentParser:
    """The options every fuzz script has: ``-n``, ``--seed``, ``--timeout``, ``--workers``,
    ``--keep`` (the description is the first paragraph of ``doc``)."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("-n", type=int, default=1000, help=f"{n_help} (default 1000)")
    p.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    p.add_argument("--timeout", type=float, default=timeout,
                   help=f"{timeout_help} (default {timeout:g})")
    p.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)))
    p.add_argument("--keep", type=Path, default=None, help="keep failing cases' files here")
    return p


def draw(strategy: Any, n: int, seed_value: int, what: str = "cases") -> list[Any]:
    """``n`` examples of the hypothesis ``strategy`` (generation only; reproducible by seed),
    said on stdout as ``N WHAT drawn in S s (seed K)``."""
    start = time.perf_counter()
    drawn: list[Any] = []

    @seed(seed_value)
    @settings(max_examples=n, phases=[Phase.generate], database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(item=strategy)
    def collect(item: Any) -> None:
        drawn.append(item)

    collect()
    print(f"{len(drawn[:n])} {what} drawn in {time.perf_counter() - start:.1f} s (seed "
          f"{seed_value})", flush=True)
    return drawn[:n]


# ----------------------------------------------------------------------------- running cases
def where(exc: BaseException) -> str:
    """``Type: message at file:line (function)`` of an exception, for a traceback outcome."""
    frame = traceback.extract_tb(exc.__traceback__)[-1]
    return (f"{type(exc).__name__}: {str(exc)[:200]} at {Path(frame.filename).name}:"
            f"{frame.lineno} ({frame.name})")


def judge_safely(judge: Judge, item: Any) -> tuple[str, str]:
    """``judge(item)``; a :class:`Hang` is a ``hang``, anything else escaping a ``traceback``."""
    try:
        return judge(item)
    except Hang as e:
        return "hang", str(e)
    except BaseException as e:  # what the fuzzing is for: anything escaping the judge
        return "traceback", where(e)


def _serve(conn: Connection, judge: Judge, fresh: bool) -> None:
    """A worker: judge the items read from ``conn`` until None (one only if ``fresh``)."""
    while True:
        item = conn.recv()
        if item is None:
            return
        start = time.perf_counter()
        outcome, detail = judge_safely(judge, item)
        conn.send((outcome, detail, time.perf_counter() - start))
        if fresh:
            return


class Pool:
    """Forked worker processes judging cases, ``workers`` at a time; a worker busy past
    ``kill_after`` seconds is killed (the case is a ``hang``) and replaced.

    Parameters
    ----------
    judge : callable
        ``judge(item) -> (outcome, detail)``, run in the workers (inherited by fork, so it may
        be a closure; the items are pickled).
    workers : int
        Processes at a time.
    kill_after : float
        Seconds of one case before its worker is killed.
    fresh : bool
        A process of its own per case (forked from this one, so what it imported and compiled
        before is shared), instead of workers that judge case after case.
    """

    def __init__(self, judge: Judge, workers: int, kill_after: float, fresh: bool = False):
        self.judge, self.kill_after, self.fresh = judge, kill_after, fresh
        self.context = multiprocessing.get_context("fork")
        self.slots: list[dict[str, Any]] = [{"proc": None, "index": None}
                                            for _ in range(max(1, workers))]

    def _start(self, slot: dict[str, Any]) -> None:
        parent, child = self.context.Pipe()
        proc = self.context.Process(target=_serve, args=(child, self.judge, self.fresh),
                                    daemon=True)
        proc.start()
        child.close()
        slot.update(proc=proc, conn=parent)

    def _stop(self, slot: dict[str, Any], kill: bool) -> None:
        if kill:
            slot["proc"].kill()
        slot["proc"].join(timeout=None if kill else 5)
        if slot["proc"].is_alive():
            slot["proc"].kill()
            slot["proc"].join()
        slot["conn"].close()
        slot["proc"] = None

    def run(self, items: Sequence[Any]) -> list[Outcome]:
        """The outcome of every item, in order (progress every 100 on stderr)."""
        results: list[Any] = [None] * len(items)
        todo = collections.deque(range(len(items)))
        while todo or any(s["index"] is not None for s in self.slots):
            for slot in self.slots:
                if slot["index"] is None and todo:
                    if slot["proc"] is None:
                        self._start(slot)
                    slot["index"], slot["since"] = todo.popleft(), time.perf_counter()
                    slot["conn"].send(items[slot["index"]])
            busy = [s for s in self.slots if s["index"] is not None]
            ready = wait([s["conn"] for s in busy], timeout=1.0)
            for slot in busy:
                if slot["conn"] in ready or time.perf_counter() - slot["since"] > self.kill_after:
                    results[slot["index"]] = self._collect(slot, slot["conn"] in ready)
                    slot["index"] = None
                    done = sum(r is not None for r in results)
                    if done % 100 == 0:
                        print(f"  {done}/{len(items)} done", file=sys.stderr, flush=True)
        return results

    def _collect(self, slot: dict[str, Any], ready: bool) -> Outcome:
        """The outcome of a slot's case: its answer, its death or its kill."""
        if ready:
            try:
                outcome = slot["conn"].recv()
            except EOFError:  # the worker died (a crash in C code)
                slot["proc"].join()
                outcome = ("traceback", f"worker process died (exit {slot['proc'].exitcode})",
                           time.perf_counter() - slot["since"])
                self._stop(slot, kill=False)
                return outcome
            if self.fresh:
                self._stop(slot, kill=False)
            return outcome
        self._stop(slot, kill=True)
        return "hang", f"killed after {self.kill_after:g} s", self.kill_after

    def close(self) -> None:
        """Stop the workers."""
        for slot in self.slots:
            if slot["proc"] is not None:
                slot["conn"].send(None)
                self._stop(slot, kill=False)


def run_pool(items: Sequence[Any], judge: Judge, workers: int, kill_after: float,
             fresh: bool = False) -> list[Outcome]:
    """Every item through ``judge`` in a :class:`Pool`; the outcomes in order."""
    pool = Pool(judge, workers, kill_after, fresh)
    try:
        return pool.run(items)
    finally:
        pool.close()


def run_threads(items: Sequence[Any], one: Callable[[Any], Outcome],
                workers: int) -> list[Outcome]:
    """``one(item)`` for every item, ``workers`` threads at a time (each runs a subprocess)."""
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, workers)) as pool:
        return list(pool.map(one, items))


# ----------------------------------------------------------------------------- mintime runs
def judge_exit(code: int, err: str) -> tuple[str, str]:
    """The outcome of a ``mintime`` exit ``code`` with stderr ``err`` (0: ``result``, for the
    script to check further): a traceback or another code is a ``traceback``; exit 2 or 3
    without a ``mintime...: error:`` line (ours, or argparse's for exit 2) a ``bad result``."""
    last = err.strip().splitlines()[-1][:200] if err.strip() else ""
    if "Traceback" in err or code not in (0, 2, 3):
        return "traceback", f"exit {code}: {last}"
    if code == 0:
        return "result", ""
    lines = err.splitlines()
    ours = any(ln.startswith("mintime: error:") for ln in lines)
    argparse_ = code == 2 and any(ln.startswith("mintime ") and ": error:" in ln for ln in lines)
    if not (ours or argparse_):
        return "bad result", f"exit {code} without 'mintime: error:': {err[:200]!r}"
    return {2: "input error", 3: "solve error"}[code], last


def run_mintime(args: list[str], cwd: str | Path, timeout: float,
                env: dict[str, str] | None = None) -> Outcome:
    """``python -m mintime.cli ARGS`` in a subprocess (one thread each for the linear algebra,
    ``env`` added), judged by :func:`judge_exit`; past ``timeout`` s killed: a ``hang``."""
    command = [sys.executable, "-m", "mintime.cli", *args]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
           "PYTHONPATH": str(ROOT), **(env or {})}
    start = time.perf_counter()
    try:
        done = subprocess.run(command, capture_output=True, text=True, cwd=cwd,
                              timeout=timeout, errors="replace", env=env)
    except subprocess.TimeoutExpired:
        return "hang", f"past {timeout:g} s", timeout
    return (*judge_exit(done.returncode, done.stderr), time.perf_counter() - start)


# ----------------------------------------------------------------------------- reports
@dataclass(frozen=True)
class Tally:
    """How a script reports its cases: the outcome names in table order, the failing ones,
    a case's kind (a table column), a one-line description, and how its files are written."""

    outcomes: tuple[str, ...]
    failing: tuple[str, ...]
    kind_of: Callable[[Any], str]
    describe: Callable[[Any], str]
    write: Callable[[Any, Path], Any]

    def table(self, title: str, items: Sequence[Any], outcomes: Sequence[Outcome],
              seconds: float) -> str:
        """The counts of each outcome (a row where any, and every failure's row), overall and
        per kind, the median and slowest time per case (the machine's: shared, inflated)."""
        kinds = sorted({self.kind_of(c) for c in items})
        width = max([9] + [len(k) + 2 for k in kinds])
        lines = [f"{title}: {len(items)} cases in {seconds:.1f} s",
                 f"{'outcome':<14}{'all':>7}" + "".join(f"{k:>{width}}" for k in kinds)]
        for name in self.outcomes:
            row = [sum(1 for r in outcomes if r[0] == name)]
            row += [sum(1 for c, r in zip(items, outcomes) if r[0] == name and
                        self.kind_of(c) == k) for k in kinds]
            if row[0] or name in self.failing:
                lines.append(f"{name:<14}{row[0]:>7}" + "".join(f"{v:>{width}}" for v in row[1:]))
        ran = [k for k, r in enumerate(outcomes) if r[0] not in NOT_TIMED]
        if ran:
            k = max(ran, key=lambda i: outcomes[i][2])
            median = statistics.median(outcomes[i][2] for i in ran)
            name, detail, most = outcomes[k]
            lines.append(f"seconds per case: median {median:.2f}, max {most:.2f} ({name}"
                         f"{': ' + detail if detail else ''}; {self.describe(items[k])})"[:300])
        return "\n".join(lines)

    def failures(self, items: Sequence[Any], outcomes: Sequence[Outcome], keep: Path | None,
                 tag: str) -> list[str]:
        """A line per failing case (what it is and what happened); its files written under
        ``keep/TAG_K``."""
        lines = []
        for k, (item, (outcome, detail, _)) in enumerate(zip(items, outcomes)):
            if outcome not in self.failing:
                continue
            lines.append(f"  [{tag} {k}] {outcome}: {detail}\n      {self.describe(item)}"[:1500])
            if keep is not None:
                folder = keep / f"{tag}_{k:04d}"
                folder.mkdir(parents=True, exist_ok=True)
                try:
                    self.write(item, folder)
                except OSError as e:
                    lines.append(f"      (not kept: {e})")
        return lines

    def report(self, title: str, items: Sequence[Any], outcomes: Sequence[Outcome],
               seconds: float, keep: Path | None, tag: str) -> list[str]:
        """Print the table of a run; its failing cases' lines (files kept)."""
        print(self.table(title, items, outcomes, seconds), flush=True)
        return self.failures(items, outcomes, keep, tag)

    def run(self, title: str, items: Sequence[Any], judge: Judge, workers: int,
            kill_after: float, keep: Path | None, tag: str,
            fresh: bool = False) -> tuple[list[Outcome], list[str]]:
        """Every item through ``judge`` in a :class:`Pool` (see there), the table printed;
        the outcomes and the failing cases' lines."""
        start = time.perf_counter()
        outcomes = run_pool(items, judge, workers, kill_after, fresh)
        return outcomes, self.report(title, items, outcomes, time.perf_counter() - start, keep,
                                     tag)


def finish(bad: list[str]) -> int:
    """Print the failing cases; the exit status (1 if any, else 0)."""
    if bad:
        print(f"\n{len(bad)} failing case(s):")
        print("\n".join(bad))
    return 1 if bad else 0
