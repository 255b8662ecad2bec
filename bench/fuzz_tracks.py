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
hang.  ``--keep DIR`` writes the files of those cases there.  The options, processes, tables
and kept files are ``bench/_fuzz.py``'s, shared with the other fuzz scripts.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import _fuzz  # puts the repository and tests/ on sys.path

import test_cli_properties as cp  # noqa: E402
import test_tracks_properties as tp  # noqa: E402
from mintime import cli  # noqa: E402

OUTCOMES = ("result", "input error", "solve error", "bad result", "traceback", "hang")
FAILURES = ("bad result", "traceback", "hang")


def kind_of(item: Any) -> str:
    """The family of a case for the table: csv, yaml, path, or the command's name."""
    if isinstance(item, cp.Command):
        return item.details[0]
    return item.label.split()[0]


def _describe(item: Any) -> str:
    return repr(item.argv if isinstance(item, cp.Command) else item.details)


def _write(item: Any, folder: Path) -> None:
    item.setup(folder) if isinstance(item, cp.Command) else item.write(folder)


TALLY = _fuzz.Tally(OUTCOMES, FAILURES, kind_of, _describe, _write)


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
    """(outcome, detail) of ``mintime ARGV`` in this process (exit code and stderr); a result
    with ``out`` has its written files checked."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(argv)
    outcome = _fuzz.judge_exit(code, err.getvalue())
    return _check_result(out) if outcome[0] == "result" and out is not None else outcome


def solve_case(case: tp.Case, intervals: int) -> tuple[str, str]:
    """(outcome, detail) of ``mintime solve`` on a track case."""
    with tempfile.TemporaryDirectory() as folder:
        path = case.write(Path(folder))
        out = Path(folder) / "out"
        argv = ["solve", str(path), "--intervals", str(intervals), "--out", str(out), "--quiet"]
        return run_cli(argv, out)


def command_case(command: cp.Command) -> tuple[str, str]:
    """(outcome, detail) of a drawn command line, solved for real, in a fresh folder (the
    process is the case's own: it changes directory)."""
    with tempfile.TemporaryDirectory() as folder:
        argv = command.setup(Path(folder))
        os.chdir(folder)
        out = cp._out_arg(argv, Path(folder)) if argv and argv[0] == "solve" else None
        return run_cli(argv, out)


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
    parser = _fuzz.parser(__doc__, n_help="track cases", timeout=120.0)
    parser.add_argument("--commands", type=int, default=200, help="command lines (default 200)")
    parser.add_argument("--intervals", type=int, default=20,
                        help="mintime solve --intervals for the track cases (default 20)")
    args = parser.parse_args(argv)

    tracks = _fuzz.draw(tp.cases(), args.n, args.seed, "track cases")
    commands = _fuzz.draw(cp.commands(), args.commands, args.seed, "command lines") \
        if args.commands else []
    warm_up(args.intervals)
    bad: list[str] = []
    runs = [("load_track", tracks, load_case),
            (f"mintime solve TRACK --intervals {args.intervals}", tracks,
             lambda c: solve_case(c, args.intervals)),
            ("mintime command lines (real solves)", commands, command_case)]
    for k, (title, items, judge) in enumerate(runs):
        if not items:
            continue
        bad += TALLY.run(title, items, judge, args.workers, args.timeout, args.keep,
                         title.split()[0] + str(k + 1), fresh=True)[1]
    return _fuzz.finish(bad)


if __name__ == "__main__":
    sys.exit(main())
