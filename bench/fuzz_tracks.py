"""Fuzz the track files and command lines: mutated tracks through ``load_track`` and through
``mintime solve``, and mutated command lines through ``mintime`` with real solves.

Usage::

    python bench/fuzz_tracks.py [-n 1000] [--commands 200] [--seed 0] [--timeout 120]
                                [--workers 2] [--intervals 20] [--keep DIR]

The cases are drawn by hypothesis (generation only, no shrinking) from the strategies of
``tests/test_tracks_properties.py`` (:func:`cases`: mutated CSV centrelines and cone maps,
paths that are no track) and ``tests/test_cli_properties.py`` (:func:`commands`: solve,
compare and simulate command lines with every kind of EVENT, ``--out``, ``--vehicle``,
``--intervals``, ``--untimed-weight``, ``--inputs``).  Three runs, each case in a process of
its own forked from this one (mintime imported and its derivative code compiled once, before):

1. ``load_track`` under the property tests' invariant: ``result`` (a line fit to solve on) or
   ``input error`` (short, naming the file); ``bad result`` if the invariant fails;
2. ``mintime solve TRACK --intervals N --out DIR --quiet`` for every track case: exit 0 is a
   ``result`` (then ``channels.csv``'s time must increase strictly and the elapsed time be
   finite and positive, else ``bad result``), exit 2 with ``mintime: error:`` an ``input
   error``, exit 3 with it a ``solve error``;
3. the command lines, solved for real (no stub): the same outcomes.

Any other exception or exit code is a ``traceback``; a process past ``--timeout`` is killed
and counted as a ``hang``.  The tables are printed with the time taken (the machine is shared:
times are inflated); the exit status is 1 when any case gave a bad result, a traceback or a
hang.  ``--keep DIR`` writes the files of those cases there.
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import io
import json
import multiprocessing
import multiprocessing.connection
import os
import sys
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Callable

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

from hypothesis import HealthCheck, Phase, given, seed, settings  # noqa: E402

import test_cli_properties as cp  # noqa: E402
import test_tracks_properties as tp  # noqa: E402
from mintime import cli  # noqa: E402

OUTCOMES = ("result", "input error", "solve error", "bad result", "traceback", "hang")
FAILURES = ("bad result", "traceback", "hang")


def generate(strategy, n: int, seed_value: int) -> list[Any]:
    """``n`` examples of ``strategy`` (reproducible by seed)."""
    drawn: list[Any] = []

    @seed(seed_value)
    @settings(max_examples=n, phases=[Phase.generate], database=None, deadline=None,
              suppress_health_check=list(HealthCheck))
    @given(item=strategy)
    def collect(item: Any) -> None:
        drawn.append(item)

    collect()
    return drawn[:n]


# ----------------------------------------------------------------------------- one case each
def load_case(case: tp.Case) -> tuple[str, str]:
    """(outcome, detail) of ``load_track`` on a case, under the invariant."""
    try:
        return tp.run_case(case), ""
    except AssertionError as e:
        return "bad result", f"AssertionError: {str(e)[:300]}"


def _check_result(out: Path) -> tuple[str, str]:
    """'result', or 'bad result' if the written time does not increase or is not finite."""
    try:
        with open(out / "channels.csv") as fh:
            rows = list(csv.reader(fh))
        col = rows[0].index("t [s]")
        t = [float(r[col]) for r in rows[1:]]
        info = json.loads((out / "summary.json").read_text())
    except (OSError, ValueError, IndexError) as e:
        return "bad result", f"result files unreadable: {e}"
    if any(b <= a for a, b in zip(t, t[1:])):
        return "bad result", "channels.csv: time does not increase strictly"
    if not 0.0 < info["elapsed_time_s"] < 1e5:
        return "bad result", f"elapsed time {info['elapsed_time_s']}"
    return "result", f"{info['elapsed_time_s']:.3f} s, {info['iterations']} iterations"


def run_cli(argv: list[str], out: Path | None) -> tuple[str, str]:
    """(outcome, detail) of ``mintime ARGV`` in this process (exit code and stderr)."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(argv)
    text = err.getvalue()
    last = text.strip().splitlines()[-1:] if text.strip() else [""]
    if "Traceback" in text or code not in (0, 2, 3):
        return "traceback", f"exit {code}: {last[0][:200]}"
    if code == 0:
        return _check_result(out) if out is not None else ("result", "")
    if code == 3 and not any(ln.startswith("mintime: error:") for ln in text.splitlines()):
        return "bad result", f"exit 3 without 'mintime: error:': {text[:200]!r}"
    if code == 2 and "error:" not in text:
        return "bad result", f"exit 2 without a message: {text[:200]!r}"
    return {2: "input error", 3: "solve error"}[code], last[0][:160]


def solve_case(case: tp.Case, intervals: int) -> tuple[str, str]:
    """(outcome, detail) of ``mintime solve`` on a track case."""
    with tempfile.TemporaryDirectory() as folder:
        path = case.write(Path(folder))
        out = Path(folder) / "out"
        argv = ["solve", str(path), "--intervals", str(intervals), "--out", str(out), "--quiet"]
        return run_cli(argv, out)


def command_case(command: cp.Command) -> tuple[str, str]:
    """(outcome, detail) of a drawn command line, solved for real, in a fresh folder."""
    with tempfile.TemporaryDirectory() as folder:
        argv = command.setup(Path(folder))
        os.chdir(folder)
        out = cp._out_arg(argv, Path(folder)) if argv and argv[0] == "solve" else None
        return run_cli(argv, out)


# ----------------------------------------------------------------------------- processes
def _child(conn, job: Callable[[], tuple[str, str]]) -> None:
    start = time.perf_counter()
    try:
        outcome, detail = job()
    except BaseException as e:  # what the fuzzing is for: anything escaping
        frame = traceback.extract_tb(e.__traceback__)[-1]
        outcome, detail = "traceback", (f"{type(e).__name__}: {str(e)[:200]} at "
                                        f"{Path(frame.filename).name}:{frame.lineno}")
    conn.send((outcome, detail, time.perf_counter() - start))
    conn.close()


def run_all(jobs: list[Callable[[], tuple[str, str]]], workers: int,
            timeout: float) -> list[tuple[str, str, float]]:
    """Every job in a forked process of its own, ``workers`` at a time; killed past timeout."""
    ctx = multiprocessing.get_context("fork")
    results: list[Any] = [None] * len(jobs)
    running: dict[int, tuple[Any, Any, float]] = {}
    todo = list(range(len(jobs)))[::-1]
    while todo or running:
        while todo and len(running) < workers:
            k = todo.pop()
            parent, child = ctx.Pipe(duplex=False)
            proc = ctx.Process(target=_child, args=(child, jobs[k]), daemon=True)
            proc.start()
            child.close()
            running[k] = (proc, parent, time.perf_counter())
        multiprocessing.connection.wait([p.sentinel for p, _, _ in running.values()], 0.5)
        for k, (proc, conn, since) in list(running.items()):
            if conn.poll():
                results[k] = conn.recv()
            elif not proc.is_alive():
                results[k] = ("traceback", f"process died (exit {proc.exitcode})",
                              time.perf_counter() - since)
            elif time.perf_counter() - since > timeout:
                proc.kill()
                results[k] = ("hang", f"killed after {timeout:g} s", timeout)
            else:
                continue
            proc.join()
            conn.close()
            del running[k]
            done = sum(r is not None for r in results)
            if done % 100 == 0:
                print(f"  {done}/{len(jobs)} done", file=sys.stderr, flush=True)
    return results


def kind_of(item: Any) -> str:
    """The family of a case for the table: csv, yaml, path, or the command's name."""
    if isinstance(item, cp.Command):
        return item.details[0]
    return item.label.split()[0]


def table(title: str, items: list[Any], outcomes: list[tuple[str, str, float]],
          seconds: float) -> str:
    """Counts of each outcome, overall and per kind of case, the slowest case and its time."""
    kinds = sorted({kind_of(c) for c in items})
    lines = [f"{title}: {len(items)} cases in {seconds:.1f} s (shared machine: inflated)",
             f"{'outcome':<12}{'all':>7}" + "".join(f"{k:>9}" for k in kinds)]
    for name in OUTCOMES:
        row = [sum(1 for r in outcomes if r[0] == name)]
        row += [sum(1 for c, r in zip(items, outcomes) if r[0] == name and kind_of(c) == k)
                for k in kinds]
        lines.append(f"{name:<12}{row[0]:>7}" + "".join(f"{v:>9}" for v in row[1:]))
    if outcomes:
        k = max(range(len(outcomes)), key=lambda i: outcomes[i][2])
        times = sorted(r[2] for r in outcomes)
        lines.append(f"median {times[len(times) // 2]:.2f} s per case; slowest "
                     f"{outcomes[k][2]:.1f} s: {outcomes[k][0]} {outcomes[k][1][:120]}")
    return "\n".join(lines)


def failures(items: list[Any], outcomes, keep: Path | None, tag: str) -> list[str]:
    """A line per failing case; its files written under ``keep``."""
    lines = []
    for k, (item, (outcome, detail, _)) in enumerate(zip(items, outcomes)):
        if outcome not in FAILURES:
            continue
        what = item.argv if isinstance(item, cp.Command) else item.details
        lines.append(f"  [{tag} {k}] {outcome}: {detail}\n      {what!r}"[:1500])
        if keep is not None:
            folder = keep / f"{tag}_{k:04d}"
            folder.mkdir(parents=True, exist_ok=True)
            with contextlib.suppress(OSError):
                item.setup(folder) if isinstance(item, cp.Command) else item.write(folder)
    return lines


def warm_up(intervals: int) -> None:
    """Solve a closed and an open track once here, so the forked cases share the compiled code."""
    import numpy as np

    with tempfile.TemporaryDirectory() as folder:
        for name, arc in (("closed.csv", 2 * np.pi), ("open.csv", np.pi / 2)):
            th = np.linspace(0, arc, 120, endpoint=arc < 2 * np.pi)
            rows = [f"{30 * np.cos(t):.9f},{30 * np.sin(t):.9f},2.5,2.5" for t in th]
            (Path(folder) / name).write_text("\n".join(rows) + "\n")
            code = cli.main(["solve", str(Path(folder) / name), "--intervals", str(intervals),
                             "--out", str(Path(folder) / f"out_{name}"), "--quiet"])
            print(f"warm-up {name}: exit {code}")


def main(argv: list[str] | None = None) -> int:
    """Draw the cases, run them, print the tables; 1 if any failed, else 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", type=int, default=1000, help="track cases (default 1000)")
    parser.add_argument("--commands", type=int, default=200, help="command lines (default 200)")
    parser.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    parser.add_argument("--timeout", type=float, default=120.0, help="s per case (default 120)")
    parser.add_argument("--workers", type=int, default=max(1, min(2, os.cpu_count() or 1)))
    parser.add_argument("--intervals", type=int, default=20,
                        help="mintime solve --intervals for the track cases (default 20)")
    parser.add_argument("--keep", type=Path, default=None, help="keep failing cases' files here")
    args = parser.parse_args(argv)

    start = time.perf_counter()
    tracks = generate(tp.cases(), args.n, args.seed)
    commands = generate(cp.commands(), args.commands, args.seed) if args.commands else []
    print(f"{len(tracks)} track cases, {len(commands)} command lines drawn in "
          f"{time.perf_counter() - start:.1f} s (seed {args.seed})")
    warm_up(args.intervals)
    report, bad = [], []
    runs = [("load_track", tracks, [lambda c=c: load_case(c) for c in tracks]),
            (f"mintime solve TRACK --intervals {args.intervals}", tracks,
             [lambda c=c: solve_case(c, args.intervals) for c in tracks]),
            ("mintime command lines (real solves)", commands,
             [lambda c=c: command_case(c) for c in commands])]
    for title, items, jobs in runs:
        if not items:
            continue
        start = time.perf_counter()
        outcomes = run_all(jobs, args.workers, args.timeout)
        report.append(table(title, items, outcomes, time.perf_counter() - start))
        print(report[-1], flush=True)
        bad += failures(items, outcomes, args.keep, title.split()[0] + str(len(report)))
    if bad:
        print(f"\n{len(bad)} failing case(s):")
        print("\n".join(bad))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
