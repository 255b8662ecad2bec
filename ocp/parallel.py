"""Independent solves on the machine's cores: forked worker processes, results sent back.

A fit whose logs share nothing free (:func:`ocp.estimation_parts.independent`) is a set of
independent NLPs; so are the re-solves of a profile fit at one value and the score tests of the
parts.  :func:`pmap` runs such a set in forked processes: each child inherits the parent's
solvers as they are (built, compiled, warm starts in memory; nothing is pickled on the way in)
and sends back its result (a :class:`~ocp.estimation_result.FitResult` or a dict of arrays,
pickled).  The answer is the serial one: every task is the same deterministic solve, only run
elsewhere (tested bit for bit, ``tests/test_parallel.py``).

How many processes: :func:`jobs` -- the ``with jobs_limit(n)`` in force (``mintime correlate
--jobs N``), else the environment variable ``MINTIME_JOBS``, else the cores this process may
use.  One job, one task, a platform without ``fork`` (Windows) or a call from inside a worker
runs serially in this process.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
from typing import Callable, Iterator, TypeVar

from ocp.errors import InputError

T = TypeVar("T")

ENV = "MINTIME_JOBS"
_TASK: Callable[[int], object] | None = None
_LIMIT: list[int] = []
_IN_WORKER = False


def cores() -> int:
    """The number of cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:                      # not on Linux
        return os.cpu_count() or 1


def jobs() -> int:
    """The number of worker processes :func:`pmap` uses now (see the module docstring);
    InputError for a ``MINTIME_JOBS`` that is no positive integer."""
    if _LIMIT:
        return _LIMIT[-1]
    raw = os.environ.get(ENV, "").strip()
    if not raw:
        return cores()
    if not raw.isdigit() or int(raw) < 1:
        raise InputError(f"environment variable {ENV}={raw!r} must be a positive integer "
                         "(worker processes of a fit); unset it to use every core")
    return int(raw)


@contextlib.contextmanager
def jobs_limit(n: int | None) -> Iterator[None]:
    """Within the block, :func:`pmap` uses ``n`` processes (None: leave :func:`jobs` as it
    is)."""
    if n is None:
        yield
        return
    _LIMIT.append(int(n))
    try:
        yield
    finally:
        _LIMIT.pop()


def _run(k: int) -> object:
    global _IN_WORKER
    _IN_WORKER = True
    return _TASK(k)


def pmap(task: Callable[[int], T], n: int) -> list[T]:
    """``[task(k) for k in range(n)]``, the tasks spread over :func:`jobs` forked processes
    (in order of ``k``, one at a time to whichever process is free; a worker ends after its
    task, so that what a solve allocated is returned, not kept for the next).  ``task`` may be
    any closure (it is inherited, not pickled); its results must pickle.  An exception in a task
    is raised here."""
    global _TASK
    n_jobs = min(jobs(), n)
    if n_jobs <= 1 or _IN_WORKER or "fork" not in multiprocessing.get_all_start_methods():
        return [task(k) for k in range(n)]
    _TASK = task
    try:
        with multiprocessing.get_context("fork").Pool(n_jobs, maxtasksperchild=1) as pool:
            return pool.map(_run, range(n), chunksize=1)
    finally:
        _TASK = None
