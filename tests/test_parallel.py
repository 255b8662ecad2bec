"""The independent solves on several cores (:mod:`ocp.parallel`) give the serial answer.

The check is against the serial run itself: the same deterministic solves in another process
must return the same numbers bit for bit (tolerance 0: nothing is recomputed differently, the
results are only pickled back), for a closure over unpicklable state, and through the whole
correlation (fits, score tests, the profile test of a threshold, a refit).
"""

from __future__ import annotations

import os
import warnings

import casadi as ca
import numpy as np
import pytest

from mintime.fit import correlate as cor
from mintime.fit import synth
from mintime.fit.options import Options
from mintime.logs import read as logs
from mintime.logs.write import write_log
from ocp import parallel
from ocp.errors import InputError
from vehicle import model as vm
from vehicle.declarations import ACCELERATION


def test_pmap_is_the_serial_map_for_an_unpicklable_closure():
    """A closure over a CasADi Function (not picklable) runs in the forked workers and gives,
    in order, what the serial list gives."""
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [ca.sin(x) * x])
    task = lambda k: (os.getpid(), float(f(0.1 * k)))      # noqa: E731
    with parallel.jobs_limit(2):
        got = parallel.pmap(task, 6)
    with parallel.jobs_limit(1):
        serial = parallel.pmap(task, 6)
    assert [v for _, v in got] == [v for _, v in serial]
    assert {p for p, _ in serial} == {os.getpid()}
    if "fork" in __import__("multiprocessing").get_all_start_methods():
        assert os.getpid() not in {p for p, _ in got}


def test_an_error_in_a_worker_is_raised_here():
    def task(k):
        if k == 2:
            raise RuntimeError("task 2 failed")
        return k
    with parallel.jobs_limit(2), pytest.raises(RuntimeError, match="task 2 failed"):
        parallel.pmap(task, 4)


def test_a_pmap_inside_a_worker_is_serial():
    """A worker does not fork workers of its own (a nested map runs in the worker)."""
    def inner(k):
        return os.getpid()

    def outer(k):
        return os.getpid(), set(parallel.pmap(inner, 3))
    with parallel.jobs_limit(2):
        for pid, inner_pids in parallel.pmap(outer, 2):
            assert inner_pids == {pid}


@pytest.mark.parametrize("raw", ["0", "-1", "two", "1.5"])
def test_a_bad_jobs_variable_is_an_input_error(monkeypatch, raw):
    monkeypatch.setenv(parallel.ENV, raw)
    with pytest.raises(InputError, match=f"MINTIME_JOBS={raw!r} must be a positive integer"):
        parallel.jobs()


def test_the_jobs_default_and_its_limit(monkeypatch):
    monkeypatch.delenv(parallel.ENV, raising=False)
    assert parallel.jobs() == parallel.cores() >= 1
    monkeypatch.setenv(parallel.ENV, "3")
    assert parallel.jobs() == 3
    with parallel.jobs_limit(1):
        assert parallel.jobs() == 1
        with parallel.jobs_limit(None):
            assert parallel.jobs() == 1
    assert parallel.jobs() == 3


@pytest.mark.slow
def test_a_correlation_on_two_processes_is_the_serial_one(tmp_path):
    """Two SYNTHETIC acceleration runs (the default car's own model, two noise seeds, a 60 kW
    limit hidden so that the ranking has a threshold's profile test and a refit to do),
    correlated with one worker and with two: chi^2, every candidate's statistic and the refit
    are identical."""
    spec = vm.load(None).with_values(power_limit=False)
    pieces = []
    for k, (man, opts) in enumerate((ACCELERATION, ACCELERATION)):
        log, _ = synth.synth(spec, man, {"power_limit": True, "electric_power_limit": 60e3},
                             True, 31 + k, {}, **opts)
        path = tmp_path / f"{man}_{k}.csv"
        write_log(path, log["time"], {c: v for c, v in log.items() if c != "time"},
                  [synth.NOTE])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            pieces += logs.read_log(path)
    out = [cor.correlate(spec, pieces, Options(candidates=True, separate=False, refit=1,
                                               jobs=n)) for n in (1, 2)]
    a, b = out
    assert a.fit.chi2 == b.fit.chi2
    assert [(r["name"], r["statistic"]) for r in a.candidates] == \
        [(r["name"], r["statistic"]) for r in b.candidates]
    ra, rb = a.candidates[0].get("refit") or {}, b.candidates[0].get("refit") or {}
    assert ra.get("magnitude") == rb.get("magnitude")
    assert a.candidates[0]["name"] == "power_limit" and a.candidates[0]["test"] == "profile"
    assert np.isfinite(a.fit.chi2)
