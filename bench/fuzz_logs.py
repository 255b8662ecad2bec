"""Fuzz the log reader: N mutated log files and channel maps through ``read_log`` (and the CLI).

Usage::

    python bench/fuzz_logs.py [-n 1000] [--seed 0] [--timeout 30] [--workers 2] [--cli auto]
                              [--vehicle FILE] [--mesh-rate 2] [--jit] [--keep DIR]

The cases are drawn by hypothesis (generation only, no shrinking) from the strategies of
``tests/test_logs_properties.py`` (:func:`cases`: mutated mintime / ``name [unit]`` / MoTeC /
AiM CSV logs, channel maps right, wrong or broken, paths that are no log, mutated MDF 4 files).
Each case runs in a worker process under the tests' invariant (:func:`check_outcome`) and is
counted as

- ``result``: a list of Logs within the invariant (uniform, finite, plausible);
- ``input error``: an InputError whose message is short and names the file;
- ``bad result``: a result or an InputError that breaks the invariant (an AssertionError);
- ``traceback``: any other exception;
- ``hang``: still running after ``--timeout`` seconds (the worker is killed and replaced).

With ``--cli auto`` (default) every case also runs through ``mintime correlate LOG [--channels
MAP] --mesh-rate 2`` when that command exists (the coarsest mesh: the fuzzing is about the
inputs, not the fit) and ``MINTIME_JIT=0`` (each new set of channels would otherwise compile
its derivative code first, about 30 s here, silent under ``--quiet``; ``--jit`` keeps that),
``--workers`` at a time: exit 0 is a result, exit 2 with ``mintime:
error:`` an input error, exit 3 with it a ``solve error`` (the fit did not converge, said so), a
traceback or another exit code a traceback, past ``--timeout`` a hang (the process is killed).
Cases not expressible on a command line (a dict channel map, a NUL in the path) are skipped.
The tables are printed; the exit status is 1 when any case gave a bad result, a traceback or a
hang.  ``--keep DIR`` writes the files of those cases there to reproduce them.  The options,
worker processes, tables and kept files are ``bench/_fuzz.py``'s, shared with the other fuzz
scripts (timings: the machine's, inflated when shared).
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import _fuzz  # puts the repository and tests/ on sys.path

import test_logs_properties as props  # noqa: E402

OUTCOMES = ("result", "input error", "solve error", "bad result", "traceback", "hang",
            "skipped")
FAILURES = ("bad result", "traceback", "hang")


def kind_of(case: props.Case) -> str:
    """The family of a case, for the table: csv, map, path or mdf."""
    if case.label.startswith("path"):
        return "path"
    if case.label == "mdf":
        return "mdf"
    if case.channel_map is not None and not any(d for d in case.details if not d.startswith(
            "map ")):
        return "map"
    return "csv"


TALLY = _fuzz.Tally(OUTCOMES, FAILURES, kind_of, describe=repr,
                    write=lambda c, folder: c.write(folder))


def classify(case: props.Case, timeout: float) -> tuple[str, str]:
    """(outcome, detail) of one case through read_log, in this process (a worker): the tests'
    invariant, an AssertionError a ``bad result`` (a hang or another exception:
    :func:`_fuzz.judge_safely`)."""
    try:
        return props.run_case(case, limit=timeout), ""
    except AssertionError as e:
        return "bad result", f"AssertionError: {str(e)[:300]}"


def cli_available() -> bool:
    """Whether ``mintime correlate`` exists (its help exits 0)."""
    try:
        done = subprocess.run([sys.executable, "-m", "mintime.cli", "correlate", "--help"],
                              capture_output=True, text=True, timeout=60, cwd=_fuzz.ROOT)
    except subprocess.TimeoutExpired:
        return False
    return done.returncode == 0


def cli_case(case: props.Case, timeout: float, mesh_rate: float, vehicle: Path | None = None,
             jit: bool = False) -> _fuzz.Outcome:
    """(outcome, detail, seconds) of one case through ``mintime correlate``."""
    with tempfile.TemporaryDirectory() as folder:
        log_arg, map_arg, _ = case.write(Path(folder))
        if "\0" in log_arg or isinstance(map_arg, dict):
            return "skipped", "not expressible on a command line", 0.0
        args = ["correlate", log_arg, "--quiet", "--mesh-rate", f"{mesh_rate:g}", "--out",
                str(Path(folder) / "out")]
        args += ["--channels", map_arg] if map_arg else []
        args += ["--vehicle", str(vehicle)] if vehicle else []
        return _fuzz.run_mintime(args, folder, timeout, {} if jit else {"MINTIME_JIT": "0"})


def main(argv: list[str] | None = None) -> int:
    """Draw the cases, run them, print the tables; 1 if any failed (module doc), else 0."""
    parser = _fuzz.parser(__doc__)
    parser.add_argument("--cli", choices=["auto", "yes", "no"], default="auto",
                        help="also run mintime correlate (auto: when it exists)")
    parser.add_argument("--vehicle", type=Path, default=None,
                        help="mintime correlate --vehicle (default: the shipped default car)")
    parser.add_argument("--mesh-rate", type=float, default=2.0,
                        help="mintime correlate --mesh-rate (default 2 Hz, the coarsest)")
    parser.add_argument("--jit", action="store_true",
                        help="let mintime correlate compile its derivative code (slow first runs)")
    args = parser.parse_args(argv)

    cases = _fuzz.draw(props.cases(), args.n, args.seed)
    _, bad = TALLY.run("read_log", cases, partial(classify, timeout=args.timeout),
                       args.workers, args.timeout + 10, args.keep, "read_log")
    if args.cli == "yes" or (args.cli == "auto" and cli_available()):
        start = time.perf_counter()
        cli = _fuzz.run_threads(cases, lambda c: cli_case(c, args.timeout, args.mesh_rate,
                                                          args.vehicle, args.jit), args.workers)
        bad += TALLY.report("mintime correlate", cases, cli, time.perf_counter() - start,
                            args.keep, "cli")
    else:
        print("mintime correlate: not available, not run")
    return _fuzz.finish(bad)


if __name__ == "__main__":
    sys.exit(main())
