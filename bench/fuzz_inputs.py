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
from whatever machine runs it (the project's is a shared 2-core one: inflated).  The options,
worker processes, tables and kept files are ``bench/_fuzz.py``'s, shared with the other fuzz
scripts.
"""

from __future__ import annotations

import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import _fuzz  # puts the repository and tests/ on sys.path

import test_inputs_properties as props  # noqa: E402
from _properties import time_limit  # noqa: E402

OUTCOMES = ("result", "input error", "solve error", "non-physical", "bad result", "traceback",
            "hang", "not run")
FAILURES = ("non-physical", "bad result", "traceback", "hang")
TALLY = _fuzz.Tally(OUTCOMES, FAILURES, kind_of=lambda c: c.kind,
                    describe=lambda c: f"{c.kind}: {c.label}",
                    write=lambda c, folder: c.write(folder))


def classify(case: props.Case, timeout: float) -> tuple[str, str]:
    """(outcome, detail) of one case through load, in this process (a worker): the tests'
    invariant, an AssertionError saying "accepted non-physical" a ``non-physical`` car, any
    other a ``bad result`` (a hang or another exception: :func:`_fuzz.judge_safely`)."""
    try:
        with tempfile.TemporaryDirectory() as tmp, time_limit(timeout):
            outcome, message = props.check_outcome(case, Path(tmp))
        return outcome, message[:200]
    except AssertionError as e:
        kind = "non-physical" if "accepted non-physical" in str(e) else "bad result"
        return kind, f"AssertionError: {str(e)[:300]}"


def cli_case(case: props.Case, loaded: bool, max_time: float,
             grace: float) -> _fuzz.Outcome:
    """(outcome, detail, seconds) of one case through ``mintime solve skidpad``; a result from
    a car the load stage refused is ``non-physical``."""
    with tempfile.TemporaryDirectory() as folder:
        car = case.write(Path(folder))
        outcome = _fuzz.run_mintime(
            ["solve", "skidpad", "--intervals", "20", "--quiet", "--max-time", f"{max_time:g}",
             "--vehicle", str(car), "--out", str(Path(folder) / "out")], folder,
            max_time + grace)
    if outcome[0] == "result" and not loaded:
        return "non-physical", "a result from a car the load stage refused", outcome[2]
    return outcome


def run_cli(cases: list[props.Case], loaded: list[bool], workers: int, max_time: float,
            budget: float, grace: float) -> list[_fuzz.Outcome]:
    """The cases through the command line, ``workers`` at a time; none started past
    ``budget`` seconds (those are 'not run')."""
    start = time.perf_counter()

    def one(k: int) -> _fuzz.Outcome:
        if time.perf_counter() - start > budget:
            return "not run", "past the solve budget", 0.0
        return cli_case(cases[k], loaded[k], max_time, grace)
    return _fuzz.run_threads(range(len(cases)), one, workers)


def main(argv: list[str] | None = None) -> int:
    """Draw the cases, run them, print the tables; 1 if any failed (module doc), else 0."""
    parser = _fuzz.parser(__doc__, timeout_help="s per load")
    parser.add_argument("--solve-budget", type=float, default=1800.0,
                        help="s of mintime solve runs over the loaded cases (default 1800)")
    parser.add_argument("--errors-cli", type=int, default=100,
                        help="input-error cases also run through mintime solve (default 100)")
    parser.add_argument("--max-time", type=float, default=120.0,
                        help="mintime solve --max-time (default 120 s)")
    parser.add_argument("--grace", type=float, default=300.0,
                        help="s past --max-time before a solve is killed as a hang (default "
                             "300: build and compile)")
    args = parser.parse_args(argv)

    cases = _fuzz.draw(props.cases(), args.n, args.seed)
    outcomes, bad = TALLY.run("load", cases, partial(classify, timeout=args.timeout),
                              args.workers, args.timeout + 10, args.keep, "load")
    errors = [k for k, r in enumerate(outcomes) if r[0] == "input error"][:args.errors_cli]
    loaded = [k for k, r in enumerate(outcomes) if r[0] == "result"]
    for tag, picked, budget in (("errors", errors, float("inf")),
                                ("loaded", loaded, args.solve_budget)):
        title = f"mintime solve, {'input errors' if tag == 'errors' else 'loaded cars'}"
        start = time.perf_counter()
        sub = [cases[k] for k in picked]
        cli = run_cli(sub, [outcomes[k][0] == "result" for k in picked], args.workers,
                      args.max_time, budget, args.grace)
        bad += TALLY.report(title, sub, cli, time.perf_counter() - start, args.keep,
                            f"cli-{tag}")
    return _fuzz.finish(bad)


if __name__ == "__main__":
    sys.exit(main())
