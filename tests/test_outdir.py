"""``--out`` handling (issue 11): every path problem found before the solve, one writer per
results directory (a pid lock), stale hidden directories of killed runs cleaned up, no result
with a time that does not increase, the vehicle file's warnings in the output."""

from __future__ import annotations

import dataclasses
import fcntl
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mintime.events.run
from mintime import files
from mintime.cli import main
from ocp.errors import InputError, SolveError
from mintime.events import report
from ocp.solution import Solution
from vehicle import model as vehicle_model


@pytest.fixture
def no_solve(monkeypatch):
    """mintime.events.run.run replaced by a function that fails the test: the error must come
    first."""
    def never(*args, **kwargs):
        raise AssertionError("the solve started although --out is unusable")
    monkeypatch.setattr(mintime.events.run, "run", never)


def _dead_pid() -> int:
    """The pid of a process that has exited (reaped: no such process now)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    assert proc.wait() == 0
    return proc.pid


# ------------------------------------------------------------------ path problems, before the solve
def test_out_under_a_file_exits_2_before_the_solve(tmp_path, capsys, no_solve):
    (tmp_path / "plain").write_text("x")
    code = main(["solve", "acceleration", "--out", str(tmp_path / "plain" / "res"), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "lies under" in err and "which is a file" in err
    assert "Traceback" not in err


def test_out_name_too_long_exits_2_before_the_solve(tmp_path, capsys, no_solve):
    """A 300-character name (NAME_MAX is 255 on Linux file systems) was a traceback."""
    code = main(["solve", "acceleration", "--out", str(tmp_path / ("r" * 300)), "--quiet"])
    err = capsys.readouterr().err
    assert code == 2 and "too long for the file system" in err and "Traceback" not in err
    with pytest.raises(InputError, match=r"too long for the file system \(at most \d+ characters"):
        files.check_out_dir(tmp_path / ("r" * 240))   # fits, but its hidden siblings would not


def test_out_read_only_parent(tmp_path, monkeypatch):
    """A directory that refuses new files (probed by creating one): as root permissions do not
    refuse, so the file system's answer EROFS is simulated at the probe."""
    def refuse(*args, **kwargs):
        raise OSError(30, "Read-only file system")
    monkeypatch.setattr(files.tempfile, "mkstemp", refuse)
    with pytest.raises(InputError, match=r"cannot be written: .* refuses new files \(Read-only"):
        files.check_out_dir(tmp_path / "res")


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only directories")
def test_out_read_only_parent_by_permissions(tmp_path):
    parent = tmp_path / "ro"
    parent.mkdir(mode=0o555)
    with pytest.raises(InputError, match="cannot be written"):
        files.check_out_dir(parent / "res")


def test_out_with_nul(tmp_path):
    with pytest.raises(InputError, match="NUL character"):
        files.check_out_dir(Path(str(tmp_path) + "/a\0b"))


# ------------------------------------------------------------------ one writer per --out
def _hold_lock(out: Path) -> subprocess.Popen:
    """Another process holding the lock of ``out`` the way the protocol says (flock of the lock
    file, its pid inside), written independently of mintime.files."""
    code = ("import fcntl, os, sys, time\n"
            f"fd = os.open({str(files.lock_path(out))!r}, os.O_RDWR | os.O_CREAT)\n"
            "fcntl.flock(fd, fcntl.LOCK_EX)\n"
            "os.write(fd, f'{os.getpid()}\\n'.encode())\n"
            "print('locked', flush=True)\n"
            "time.sleep(60)\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "locked"
    return proc


def test_second_writer_is_refused_and_a_dead_ones_lock_taken_over(tmp_path, capsys, no_solve):
    out = tmp_path / "res"
    holder = _hold_lock(out)
    try:
        code = main(["solve", "acceleration", "--out", str(out), "--quiet"])
        err = capsys.readouterr().err
        assert code == 2 and f"being written by another mintime run (pid {holder.pid}" in err
    finally:
        holder.kill()
        holder.wait()
    assert files.lock_path(out).read_text().strip() == str(holder.pid)   # left behind
    with files.out_lock(out):          # the dead run's lock is taken over
        assert files.lock_path(out).read_text().strip() == str(os.getpid())
        with files.out_lock(out):      # re-entrant in one process
            pass
        fd = os.open(files.lock_path(out), os.O_RDWR)
        with pytest.raises(BlockingIOError):   # and really held: a third party cannot flock it
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        os.close(fd)
    assert not files.lock_path(out).exists()


def test_stale_siblings_of_killed_runs_are_cleaned(tmp_path):
    """A dead run's .NAME.tmp-PID-* is removed, its .NAME.old-PID-* (the previous result, moved
    aside just before it was killed) is put back; a live process's siblings stay."""
    dead = _dead_pid()
    out = tmp_path / "res"
    stale = tmp_path / f".res.tmp-{dead}-0123abcd"
    old = tmp_path / f".res.old-{dead}-89abcdef"
    live = tmp_path / f".res.tmp-{os.getpid()}-feedbeef"
    for d in (stale, old, live):
        d.mkdir()
        (d / "summary.json").write_text("{}")
    files.clean_stale(out)
    assert not stale.exists() and live.exists() and not old.exists()
    assert (out / "summary.json").read_text() == "{}"
    stale.mkdir()
    info = files.write_atomically(out, lambda tmp: {"ok": True}, files=("summary.json",))
    assert info == {"ok": True} and not stale.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [live.name, "res"]


# ------------------------------------------------------------------ time must increase
def _solution(t: np.ndarray) -> Solution:
    s = np.linspace(0.0, 10.0, t.size)
    return Solution(s, {"t": t}, {"t": "s"}, s, {"t": t}, {"status": "Solve_Succeeded"}, {})


def test_result_with_time_not_increasing_is_never_written(tmp_path):
    """t = 0, 1, 2, 1.5, 3 (what a folding track gave): SolveError naming s, nothing written
    (neither the directory nor a hidden sibling)."""
    report.check_time(_solution(np.array([0.0, 1.0, 2.0, 3.0, 4.0])))   # increasing: fine
    bad = _solution(np.array([0.0, 1.0, 2.0, 1.5, 3.0]))

    def fill(tmp):
        report.check_time(bad)
        return {}
    with pytest.raises(SolveError, match=r"does not increase strictly at s = 5\.00 m \(t = 2 s, "
                                         r"then 1\.5 s\).*nothing was written"):
        files.write_atomically(tmp_path / "res", fill, files=("summary.json",))
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(SolveError, match="does not increase strictly"):
        report.check_time(_solution(np.array([0.0, 1.0, np.nan, 3.0])))


# ------------------------------------------------------------------ warnings of the vehicle file
def test_vehicle_warnings_printed_and_in_summary(tmp_path, capsys, monkeypatch):
    """A car whose spec carries a soft-range warning and a defaulted key: both on stderr
    before the solve and in summary.json (one small real solve, acceleration, 10 intervals)."""
    real = vehicle_model.load

    def load(path=None):
        spec = real(path)
        return dataclasses.replace(spec, warnings=["cla = 9 m^2 is unusual (soft range 0-5)"],
                                   defaulted=("aero.air_density",))
    monkeypatch.setattr(vehicle_model, "load", load)
    out = tmp_path / "res"
    assert main(["solve", "acceleration", "--intervals", "10", "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "mintime: warning: cla = 9 m^2 is unusual" in err
    assert "defaulted (not in the vehicle file): aero.air_density" in err
    info = json.loads((out / "summary.json").read_text())
    assert info["vehicle_warnings"] == ["cla = 9 m^2 is unusual (soft range 0-5)"]
    assert info["vehicle_defaulted"] == ["aero.air_density"]
    assert isinstance(info["tyre_overrides"], dict)
