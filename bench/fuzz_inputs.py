"""Fuzz the vehicle inputs: N mutated vehicle / .tir files through ``load`` and ``mintime solve``.

Usage::

    python bench/fuzz_inputs.py [-n 1000] [--seed 0] [--timeout 30] [--workers 2]
                                [--solve-budget 1800] [--errors-cli 100] [--max-time 120]
                                [--grace 300] [--keep DIR]

The cases are drawn by hypothesis (generation only) from the strategies of
``tests/test_inputs_properties.py`` (:func:`cases`: the shipped car and tyre file, one of them
mutated one to three times).  Stage 1 runs every case through :func:`vehicle.model.load` in
worker processes under the tests' invariant (:func:`check_outcome`), each with a ``--timeout``
kill, and counts

- ``result``: a car inside every hard range, finite tyre forces;
- ``input error``: a short InputError naming the file;
- ``non-physical``: a car accepted outside a hard range (an AssertionError of the invariant
  saying "accepted non-physical");
- ``bad result``: another broken invariant (a message that does not name the file, ...);
- ``traceback``: any other exception (or a RuntimeWarning);
- ``hang``: past the timeout (the worker is killed and replaced).

Stage 2 runs cases through ``mintime solve skidpad --intervals 20 --quiet --max-time S``
(``--workers`` at a time, a kill at ``--max-time`` + ``--grace`` s: a new .tir file or switch is
a new model structure, whose code is compiled first, a minute or more here): every case that loaded, in drawing
order, until ``--solve-budget`` seconds have passed, and the first ``--errors-cli`` of the
input errors (exit 2 expected, with ``mintime: error:``, no traceback).  Exit 0 is a result
(``non-physical`` if the load stage did not accept that car), 2 an input error, 3 a solve error,
anything else or a ``Traceback`` a traceback, the kill a hang.  The compiled-code cache is used
(a first build per model structure compiles for ~30 s).

The tables are printed; the exit status is 1 when any case gave a non-physical car, a bad result,
a traceback or a hang.  ``--keep DIR`` writes the files of those cases there.  All timings are
from whatever machine runs it (the project's is a shared 2-core one: inflated).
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
import tempfile
import time
import traceback
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

import test_inputs_properties as props  # noqa: E402

OUTCOMES = ("result", "input error", "solve error", "non-physical", "bad result", "traceback",
            "hang", "not run")
FAILURES = ("non-physical", "bad result", "traceback", "hang")


def generate(n: int, seed_value: int) -> list[props.Case]:
    """``n`` cases drawn from :func:`test_inputs_properties.cases` (reproducible by seed)."""
    drawn: list[props.Case] = []

    @seed(seed_value)
    @settings(max_examples=n, phases=[Phase.generate], database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(case=props.cases())
    def collect(case: props.Case) -> None:
        drawn.append(case)

    collect()
    return drawn[:n]


def classify(case: props.Case, timeout: float) -> tuple[str, str]:
    """(outcome, detail) of one case through load, in this process."""
    try:
        with tempfile.TemporaryDirectory() as tmp, props.time_limit(timeout):
            outcome, message = props.check_outcome(case, Path(tmp))
        return outcome, message[:200]
    except props.Hang as e:
        return "hang", str(e)
    except AssertionError as e:
        kind = "non-physical" if "accepted non-physical" in str(e) else "bad result"
        return kind, f"AssertionError: {str(e)[:300]}"
    except Exception as e:  # what the fuzzing is for: anything but an InputError
        frame = traceback.extract_tb(e.__traceback__)[-1]
        return "traceback", (f"{type(e).__name__}: {str(e)[:200]} at "
                             f"{Path(frame.filename).name}:{frame.lineno} ({frame.name})")


def _worker(conn: Connection, timeout: float) -> None:
    """Read cases from ``conn`` until None, answer (outcome, detail, seconds) for each."""
    while True:
        case = conn.recv()
        if case is None:
            return
        start = time.perf_counter()
        outcome, detail = classify(case, timeout)
        conn.send((outcome, detail, time.perf_counter() - start))


class Pool:
    """Worker processes with a per-case timeout: a worker past it is killed and replaced."""

    def __init__(self, workers: int, timeout: float) -> None:
        self.timeout = timeout
        self.context = multiprocessing.get_context("fork")
        self.slots: list[dict[str, Any]] = [self._start() for _ in range(workers)]

    def _start(self) -> dict[str, Any]:
        parent, child = self.context.Pipe()
        proc = self.context.Process(target=_worker, args=(child, self.timeout), daemon=True)
        proc.start()
        child.close()
        return {"proc": proc, "conn": parent, "index": None, "since": 0.0}

    def run(self, items: list[props.Case]) -> list[tuple[str, str, float]]:
        """The outcome of every case, in order."""
        results: list[Any] = [None] * len(items)
        todo = collections.deque(range(len(items)))
        while todo or any(s["index"] is not None for s in self.slots):
            for slot in self.slots:
                if slot["index"] is None and todo:
                    slot["index"], slot["since"] = todo.popleft(), time.perf_counter()
                    slot["conn"].send(items[slot["index"]])
            busy = [s for s in self.slots if s["index"] is not None]
            ready = wait([s["conn"] for s in busy], timeout=1.0)
            for k, slot in enumerate(self.slots):
                if slot["index"] is None:
                    continue
                if slot["conn"] in ready:
                    try:
                        results[slot["index"]] = slot["conn"].recv()
                    except EOFError:  # the worker died (a crash in C code)
                        results[slot["index"]] = ("traceback", "worker process died", 0.0)
                        self.slots[k] = self._replace(slot)
                        continue
                    slot["index"] = None
                elif time.perf_counter() - slot["since"] > self.timeout + 10:
                    results[slot["index"]] = ("hang", f"killed after {self.timeout + 10:g} s",
                                              self.timeout + 10)
                    self.slots[k] = self._replace(slot)
        return results

    def _replace(self, slot: dict[str, Any]) -> dict[str, Any]:
        slot["proc"].kill()
        slot["proc"].join()
        return self._start()

    def close(self) -> None:
        for slot in self.slots:
            slot["conn"].send(None)
            slot["proc"].join(timeout=5)
            if slot["proc"].is_alive():
                slot["proc"].kill()


def cli_case(case: props.Case, loaded: bool, max_time: float,
             grace: float) -> tuple[str, str, float]:
    """(outcome, detail, seconds) of one case through ``mintime solve skidpad``."""
    with tempfile.TemporaryDirectory() as folder:
        car = case.write(Path(folder))
        command = [sys.executable, "-m", "mintime.cli", "solve", "skidpad", "--intervals", "20",
                   "--quiet", "--max-time", f"{max_time:g}", "--vehicle", str(car),
                   "--out", str(Path(folder) / "out")]
        env = {**os.environ, "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
               "PYTHONPATH": str(ROOT)}
        start = time.perf_counter()
        try:
            done = subprocess.run(command, capture_output=True, text=True, cwd=folder,
                                  timeout=max_time + grace, errors="replace", env=env)
        except subprocess.TimeoutExpired:
            return "hang", f"past {max_time + grace:g} s", max_time + grace
        seconds = time.perf_counter() - start
    err = done.stderr
    last = err.strip().splitlines()[-1:] if err.strip() else []
    if "Traceback" in err or done.returncode not in (0, 2, 3):
        return "traceback", f"exit {done.returncode}: {last}", seconds
    if done.returncode == 0:
        return ("result", "", seconds) if loaded else \
            ("non-physical", "a result from a car the load stage refused", seconds)
    if not any(ln.startswith("mintime: error:") for ln in err.splitlines()):
        return "bad result", f"exit {done.returncode} without 'mintime: error:'", seconds
    return {2: "input error", 3: "solve error"}[done.returncode], str(last)[:200], seconds


def run_cli(cases: list[props.Case], loaded: list[bool], workers: int, max_time: float,
            budget: float, grace: float) -> list[tuple[str, str, float]]:
    """The cases through the command line, ``workers`` at a time; none started past
    ``budget`` seconds (those are 'not run')."""
    start = time.perf_counter()

    def one(k: int) -> tuple[str, str, float]:
        if time.perf_counter() - start > budget:
            return "not run", "past the solve budget", 0.0
        return cli_case(cases[k], loaded[k], max_time, grace)
    with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, range(len(cases))))


def table(title: str, cases: list[props.Case], outcomes: list[tuple[str, str, float]],
          seconds: float) -> str:
    """The counts of each outcome, overall and per mutated file."""
    kinds = ("vehicle", "tir")
    lines = [f"{title}: {len(cases)} cases in {seconds:.1f} s",
             f"{'outcome':<14}{'all':>7}" + "".join(f"{k:>9}" for k in kinds)]
    for name in OUTCOMES:
        row = [sum(1 for r in outcomes if r[0] == name)]
        row += [sum(1 for c, r in zip(cases, outcomes) if r[0] == name and c.kind == k)
                for k in kinds]
        if row[0] or name in FAILURES:
            lines.append(f"{name:<14}{row[0]:>7}" + "".join(f"{v:>9}" for v in row[1:]))
    ran = [r[2] for r in outcomes if r[0] != "not run"]
    if ran:
        lines.append(f"seconds per case: median {statistics.median(ran):.2f}, max {max(ran):.2f}")
    return "\n".join(lines)


def failures(cases: list[props.Case], outcomes: list[tuple[str, str, float]], keep: Path | None,
             tag: str) -> list[str]:
    """A line per failing case (its mutations and what happened); their files kept."""
    lines = []
    for k, (case, (outcome, detail, _)) in enumerate(zip(cases, outcomes)):
        if outcome not in FAILURES:
            continue
        lines.append(f"  [{tag} {k}] {outcome}: {detail}\n      {case.kind}: {case.label}"[:1500])
        if keep is not None:
            folder = keep / f"{tag}_{k:04d}"
            folder.mkdir(parents=True, exist_ok=True)
            case.write(folder)
    return lines


def main(argv: list[str] | None = None) -> int:
    """Draw the cases, run them, print the tables; 1 if any failed (module doc), else 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", type=int, default=1000, help="cases (default 1000)")
    parser.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    parser.add_argument("--timeout", type=float, default=30.0, help="s per load (default 30)")
    parser.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)))
    parser.add_argument("--solve-budget", type=float, default=1800.0,
                        help="s of mintime solve runs over the loaded cases (default 1800)")
    parser.add_argument("--errors-cli", type=int, default=100,
                        help="input-error cases also run through mintime solve (default 100)")
    parser.add_argument("--max-time", type=float, default=120.0,
                        help="mintime solve --max-time (default 120 s)")
    parser.add_argument("--grace", type=float, default=300.0,
                        help="s past --max-time before a solve is killed as a hang (default "
                             "300: build and compile)")
    parser.add_argument("--keep", type=Path, default=None, help="keep failing cases' files here")
    args = parser.parse_args(argv)

    start = time.perf_counter()
    cases = generate(args.n, args.seed)
    print(f"{len(cases)} cases drawn in {time.perf_counter() - start:.1f} s (seed {args.seed})",
          flush=True)
    start = time.perf_counter()
    pool = Pool(args.workers, args.timeout)
    try:
        outcomes = pool.run(cases)
    finally:
        pool.close()
    report = [table("load", cases, outcomes, time.perf_counter() - start)]
    print(report[0], flush=True)
    bad = failures(cases, outcomes, args.keep, "load")
    errors = [k for k, r in enumerate(outcomes) if r[0] == "input error"][:args.errors_cli]
    loaded = [k for k, r in enumerate(outcomes) if r[0] == "result"]
    for tag, picked, budget in (("errors", errors, float("inf")),
                                ("loaded", loaded, args.solve_budget)):
        title = f"mintime solve, {'input errors' if tag == 'errors' else 'loaded cars'}"
        start = time.perf_counter()
        sub = [cases[k] for k in picked]
        cli = run_cli(sub, [outcomes[k][0] == "result" for k in picked], args.workers,
                      args.max_time, budget, args.grace)
        report.append(table(title, sub, cli, time.perf_counter() - start))
        print(report[-1], flush=True)
        bad += failures(sub, cli, args.keep, f"cli-{tag}")
    if bad:
        print(f"\n{len(bad)} failing case(s):")
        print("\n".join(bad))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
