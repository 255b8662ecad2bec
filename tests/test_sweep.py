"""mintime sweep: case keys, a tiny sweep against independent cold solves, resume after kill -9,
failed cases, and every input error.

Kept small (CI budget): the acceleration run at 16 intervals (about 1 s a solve), 4 cases solved
once per module; the sweep that is killed and resumed is the one the other tests read.
"""

from __future__ import annotations

import json
import re
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mintime import cli
from ocp.errors import InputError, SolveError
from mintime.events.run import run
from mintime.studies import sweep_worker
from mintime.studies import sweep as sw
from mintime.studies.sweep_case import Axis, make_cases, parse_param, snake
from mintime.studies.sweep_store import FILE, Store
from tracks.events import get_event
from vehicle.model import load
from vehicle.parameters import DEFAULT_VEHICLE

MASSES = [260.0, 270.0, 280.0, 290.0]
N = 12


@pytest.fixture(scope="module")
def spec():
    return load(None)


def _base(spec, path=None, intervals=N):
    """The shared fields of the cases of ``path`` (default: the default car, ``spec``)."""
    ev = get_event("acceleration")
    car = spec if path is None else load(path)
    return sw._base("acceleration", ev, Path(car.path), car, False, intervals, 1.0)


def _rows(out: Path) -> list[tuple]:
    try:
        with sqlite3.connect(out / FILE, timeout=5) as db:
            return db.execute("SELECT key, finished, worker FROM cases ORDER BY rowid").fetchall()
    except sqlite3.OperationalError:          # not created yet
        return []


@pytest.fixture(scope="module")
def killed(tmp_path_factory):
    """A 4-case sweep in a subprocess, killed with SIGKILL after its first recorded case, then
    the same sweep again in this process: (rows before the kill, the resumed result)."""
    out = tmp_path_factory.mktemp("sweep") / "mass"
    code = ("from mintime.studies.sweep import sweep; "
            f"sweep('acceleration', None, {{'mass': {MASSES}}}, {str(out)!r}, workers=1, "
            f"intervals={N})")
    log = out.parent / "subprocess.log"
    with open(log, "w") as err:
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                                stderr=err)
        t0 = time.monotonic()       # the first case may compile the derivatives (~30 s on CI)
        while not _rows(out) and proc.poll() is None and time.monotonic() - t0 < 300:
            time.sleep(0.05)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    before = _rows(out)
    assert before, f"the sweep subprocess recorded nothing: {log.read_text()[-2000:]}"
    result = sw.sweep("acceleration", None, {"mass": MASSES}, out, workers=1, intervals=N)
    return before, result


# ------------------------------------------------------------------------------ keys
def test_case_key_is_stable_and_names_the_car(spec, tmp_path):
    """Same file content + overrides + options -> same key, wherever the file is; edited
    content, another override or another mesh -> another key (the key is a hash of exactly
    these; a collision of 80-bit prefixes is not a concern here)."""
    axes = [Axis("mass", (270.0, 280.0))]
    a = make_cases(axes, _base(spec))
    copy = tmp_path / "car.toml"
    text = DEFAULT_VEHICLE.read_text().replace("fs_10in.tir", str(DEFAULT_VEHICLE.parent /
                                                                    "fs_10in.tir"))
    copy.write_text(text)
    moved = make_cases(axes, _base(spec, copy))
    assert [c.key for c in a] == [c.key for c in make_cases(axes, _base(spec))]
    assert a[0].key != a[1].key                                   # another override
    assert moved[0].key != a[0].key                               # other bytes in the file
    copy2 = tmp_path / "same.toml"
    copy2.write_text(text)
    assert make_cases(axes, _base(spec, copy2))[0].key == moved[0].key   # moved only
    edited = tmp_path / "edited.toml"
    edited.write_text(text + "\n# any edit: the key hashes the file's bytes\n")
    assert make_cases(axes, _base(spec, edited))[0].key != moved[0].key
    assert make_cases(axes, _base(spec, intervals=N + 1))[0].key != a[0].key


def test_snake_order_steps_one_axis_at_a_time():
    """Every grid index once, consecutive ones one step apart (so a neighbour is solved)."""
    order = snake((3, 4, 2))
    assert sorted(order) == sorted({(i, j, k) for i in range(3) for j in range(4)
                                    for k in range(2)})
    assert all(sum(abs(x - y) for x, y in zip(p, q)) == 1 for p, q in zip(order, order[1:]))


# ----------------------------------------------------------------- the sweep and resume
def test_resume_after_kill_solves_only_missing_cases(killed):
    """kill -9 after the first recorded case: the rows committed before it are kept as they
    were (same time stamp and worker), every case is recorded exactly once, and the second
    run solved only the ones that were missing."""
    before, result = killed
    assert 1 <= len(before) < len(MASSES), "the subprocess finished before it was killed"
    after = {k: (f, w) for k, f, w in _rows(result.out_dir)}
    assert len(after) == len(MASSES) == len(result.rows)
    assert all(after[k] == (f, w) for k, f, w in before)
    assert result.already == len(before)
    assert result.solved_now == len(MASSES) - len(before)
    assert (result.out_dir / "sweep.png").is_file() and (result.out_dir / "sweep.csv").is_file()


def test_resumed_sweep_starts_from_the_killed_runs_solutions(killed):
    """The cases solved after the kill all started warm, and the first of them from a case the
    killed process had solved (read from its ``warm.npz``): nothing is solved cold twice."""
    before, result = killed
    old = {k for k, _, _ in before}
    new = [r for r in result.rows.values() if r["key"] not in old]
    assert new and all(r["warm_from"] for r in new)
    assert any(r["warm_from"] in old for r in new)
    assert all(r["attempts"][0]["start"] == "warm" for r in new)


def test_nearest_neighbour_prefers_this_run_and_reads_files_lazily(spec, tmp_path,
                                                                     monkeypatch):
    """Neighbours on a 1-D grid of 6 cases: a case of this run next to the new one is taken
    without reading any file; else the nearest on disk is read (ties: this run's); an
    unreadable file is passed over for the next nearest; another structure never counts."""
    cases = make_cases([Axis("mass", (250.0, 260.0, 270.0, 280.0, 290.0, 300.0))], _base(spec))
    reads = []

    def read(path, key):
        reads.append(key)
        return None if path.name == "bad" else {"from": key}
    monkeypatch.setattr(sw, "_read_warm", read)
    near = sw._Neighbours({c.key: (c, tmp_path / ("bad" if i == 5 else "ok"))
                           for i, c in enumerate(cases) if i in (0, 5)})
    near._keep(cases[2], {"from": cases[2].key})
    assert near.nearest(cases[3])["from"] == cases[2].key and reads == []   # next to it
    assert near.nearest(cases[4])["from"] == cases[2].key      # file at 5 nearer, unreadable
    assert reads == [cases[5].key]
    near.items.clear()
    near._keep(cases[4], {"from": cases[4].key})
    assert near.nearest(cases[2])["from"] == cases[4].key      # tie with the file at 0
    assert reads == [cases[5].key]
    near.items.clear()
    assert near.nearest(cases[3])["from"] == cases[0].key and reads[-1] == cases[0].key
    other = make_cases([Axis("mass", (250.0,))], {**_base(spec), "compliant": True})[0]
    assert near.nearest(other) is None


def test_bad_warm_files_are_skipped_or_refused(killed, tmp_path):
    """Extending a copy of the sweep by one mass at a time: an unreadable ``warm.npz`` of the
    nearest case is skipped for the next nearest one; one of the wrong size is refused by the
    worker, and the case is solved cold.  Each new case is solved (no traceback, no time from
    bad numbers)."""
    _, result = killed
    out = tmp_path / "copy"
    shutil.copytree(result.out_dir, out)
    keys = {m: r["key"] for (m,), r in result.rows.items()}
    (out / "cases" / keys[MASSES[-1]] / "warm.npz").write_bytes(b"not a zip file")
    heavier = [*MASSES, MASSES[-1] + 10.0]
    res = sw.sweep("acceleration", None, {"mass": heavier}, out, workers=1, intervals=N)
    row = res.rows[(heavier[-1],)]
    assert row["status"] == "solved" and row["warm_from"] == keys[MASSES[-2]]
    path = out / "cases" / row["key"] / "warm.npz"
    with np.load(path) as f:
        arrays = {k: f[k] for k in f.files}
    np.savez(path, **{**arrays, "x": arrays["x"][:-1]})
    res = sw.sweep("acceleration", None, {"mass": [*heavier, heavier[-1] + 10.0]}, out,
                   workers=1, intervals=N)
    row = res.rows[(heavier[-1] + 10.0,)]
    assert row["status"] == "solved" and row["warm_from"] is None
    assert [a["start"] for a in row["attempts"]] == ["cold"]


def test_sweep_times_equal_independent_cold_solves(killed, spec):
    """Warm-started cases on one built problem give the times of separate cold ``run()``
    solves of the changed car (relative 1e-5: both converge to IPOPT tol 1e-8 on the same
    mesh, so only the optimum's conditioning separates them); the time grows with mass."""
    _, result = killed
    times = result.times()
    ev = get_event("acceleration")
    warm = [m for (m,), r in result.rows.items() if r["warm_from"]]
    assert warm, "no case was warm-started"
    for m in warm[:2]:
        cold = run(ev, spec.with_values(mass=m), intervals=N).elapsed_time
        assert result.rows[(m,)]["elapsed_time_s"] == pytest.approx(cold, rel=1e-5)
    assert all(times[1:] > times[:-1])
    assert len({r["structure"] for r in result.rows.values()}) == 1     # one built problem


def test_summary_records_overrides_and_effective_values(killed, spec):
    """summary.json traces the case to the car: its overrides, every effective value (those of
    the file with the override applied) and the file hashes that make its key."""
    _, result = killed
    row = result.rows[(MASSES[2],)]
    info = json.loads((result.out_dir / "cases" / row["key"] / "summary.json").read_text())
    assert info["overrides"] == {"mass": MASSES[2]}
    expected = spec.with_values(mass=MASSES[2]).values
    assert info["effective_values"] == json.loads(json.dumps(expected))
    assert info["case_key"] == row["key"] and info["vehicle_sha256"] == spec.sha256
    assert info["elapsed_time_s"] == pytest.approx(row["elapsed_time_s"], rel=1e-12)


def test_failed_case_is_recorded_with_status_not_dropped(tmp_path, monkeypatch):
    """IPOPT stopped after 3 iterations: each case is tried twice (cold, then the cautious
    guess), recorded as failed with IPOPT's status and no time, and not solved again on
    resume."""
    real = sweep_worker.Solver
    monkeypatch.setattr(sweep_worker, "_GROUPS", type(sweep_worker._GROUPS)())
    monkeypatch.setattr(sweep_worker, "Solver",
                        lambda tr, ipopt=None, *a: real(tr, {**(ipopt or {}), "max_iter": 3}))
    out = tmp_path / "fail"
    res = sw.sweep("acceleration", None, {"mass": [280.0]}, out, workers=1, intervals=N)
    row = res.rows[(280.0,)]
    assert row["status"] == "failed" and row["elapsed_time_s"] is None
    assert row["ipopt_status"] == "Maximum_Iterations_Exceeded"
    assert [a["start"] for a in row["attempts"]] == ["cold", "cautious"]
    assert res.best() is None and res.failed() == [(280.0,)]
    again = sw.sweep("acceleration", None, {"mass": [280.0]}, out, workers=1, intervals=N)
    assert again.solved_now == again.failed_now == 0 and again.already == 1
    args = cli.build_parser().parse_args(["sweep", "acceleration", "--param", "mass=280",
                                          "--intervals", str(N), "--out", str(out),
                                          "--workers", "1", "--quiet"])
    with pytest.raises(SolveError, match=r"no case of the sweep converged \(IPOPT: "
                                         r"Maximum_Iterations_Exceeded\)"):
        sw.run(args, sys.stdout, sys.stderr)


# ------------------------------------------------------------------------------ errors
@pytest.mark.parametrize("text, match", [
    ("arb_front", r"write NAME=from:to:count"),
    ("arb_frnt=1:2:3", r"no value 'arb_frnt'; did you mean 'arb_front'"),
    ("arb_front=8000:20000", r"a range is from:to:count"),
    ("arb_front=8000:20000:x", r"count must be an integer"),
    ("arb_front=8000:abc:3", r"'abc' is not a number"),
    ("differential=open:locked:2", r"from:to:count needs a numeric value"),
    ("hp_front_lower_outer=1,2", r"is a point \[x, y, z\]"),
    ("aero=yes,no", r"aero is a switch; give true,false"),
    ("cla=2.5,2.5", r"a value is given twice"),
])
def test_param_errors(spec, text, match):
    with pytest.raises(InputError, match=match):
        parse_param(spec, text)


def test_grid_and_value_errors(spec, tmp_path):
    with pytest.raises(InputError, match=r"--param cla is given twice"):
        make_cases([Axis("cla", (2.0,)), Axis("cla", (3.0,))], _base(spec))
    with pytest.raises(InputError, match=r"no --param given"):
        make_cases([], _base(spec))
    with pytest.raises(InputError, match=r"sweep case mass=-1.0: .*mass"):
        sw.sweep("acceleration", None, {"mass": [-1.0]}, tmp_path / "x", workers=1)
    with pytest.raises(InputError, match=r"--workers 0: give at least 1"):
        sw.sweep("acceleration", None, {"mass": [280.0]}, tmp_path / "z", workers=0)
    with pytest.raises(InputError, match=r"changed after loading it"):
        sw.sweep("acceleration", spec.with_values(mass=300.0), {"cla": [2.0]}, tmp_path / "y")


def test_directory_errors(spec, tmp_path):
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match=r"holds files that are not a sweep's \(notes.txt\)"):
        sw.sweep("acceleration", None, {"mass": [280.0]}, tmp_path / "foreign", workers=1)
    other = tmp_path / "other"
    other.mkdir()
    store = Store(other)
    store.set_study("0" * 20, {"event": "skidpad", "vehicle_file": "car.toml",
                               "vehicle_sha256": "ab" * 32, "intervals": 60, "compliant": False})
    store.close()
    with pytest.raises(InputError, match=r"holds a sweep of another car, event or options"):
        sw.sweep("acceleration", None, {"mass": [280.0]}, other, workers=1, intervals=N)
    with pytest.raises(InputError, match=r"holds no sweep table"):
        sw._report(tmp_path / "foreign", sys.stdout)


def test_changed_vehicle_file_is_refused(spec):
    """A worker refuses a case whose vehicle file no longer has the hash in its key."""
    case = make_cases([Axis("mass", (280.0,))], _base(spec))[0]
    bad = type(case)(**{**case.__dict__, "vehicle_sha256": "0" * 64})
    sweep_worker._SPECS.clear()
    with pytest.raises(InputError, match=r"changed since the sweep started"):
        sweep_worker.case_spec(bad)


def test_study_file_errors(tmp_path):
    study = tmp_path / "s.toml"
    study.write_text('event = "skidpad"\nbogus = 1\n[params]\ncla = [2.0]\n')
    with pytest.raises(InputError, match=r"unknown key 'bogus'"):
        sw._study(study)
    study.write_text('event = "skidpad"\n')
    with pytest.raises(InputError, match=r"needs event = .* and a \[params\] table"):
        sw._study(study)
    study.write_text('event = "skidpad"\n[params\n')
    with pytest.raises(InputError, match=r"is not valid TOML"):
        sw._study(study)
    with pytest.raises(InputError, match=r"cannot be read"):
        sw._study(tmp_path / "missing.toml")


def test_command_line_errors(tmp_path, capsys, monkeypatch):
    """Usage errors are one line and exit 2 (no traceback)."""
    cases = [
        (["sweep", "skidpad", "--out", str(tmp_path / "a")], r"needs EVENT and at least one"),
        (["sweep", "skidpad", "--param", "cla=2,3"], r"needs --out DIR"),
        (["sweep", "skidpad", "--study", str(tmp_path / "s.toml")], r"either --study FILE"),
        (["sweep", "skidpad", "--report", str(tmp_path)], r"--report DIR only re-plots"),
    ]
    for argv, match in cases:
        assert cli.main(argv) == 2
        err = capsys.readouterr().err
        assert re.search(match, err) and "Traceback" not in err
    monkeypatch.setattr(sw, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(InputError, match=r"cannot reach a Dask scheduler there"):
        sw._Dask(1, "tcp://127.0.0.1:9")


def test_study_file_and_report_read_the_same_table(killed, capsys):
    """The same sweep as a study file resumes the table (nothing left to solve) and prints
    every case; --report re-plots from the table alone with the same times."""
    _, result = killed
    study = result.out_dir.parent / "study.toml"
    study.write_text(f'event = "acceleration"\nintervals = {N}\nworkers = 1\n'
                     f'out = "{result.out_dir.name}"\n[params]\nmass = {MASSES}\n')
    assert cli.main(["sweep", "--study", str(study), "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "0 solved and 0 failed now, 4 already" in text
    best = min(r["elapsed_time_s"] for r in result.rows.values())
    assert f"optimum: mass=260: {best:.4f} s" in text
    (result.out_dir / "sweep.png").unlink()
    assert cli.main(["sweep", "--report", str(result.out_dir)]) == 0
    assert f"optimum: mass=260: {best:.4f} s" in capsys.readouterr().out
    assert (result.out_dir / "sweep.png").is_file()


def test_parameter_vector_and_signature_from_the_car(spec):
    """The worker solves a car on a built problem with the car's own values of the model's
    parameters, so it relies on every vehicle parameter being declared with the car's value of
    the same name (``Context.p``): checked against the built model of changed cars, derived
    link stiffnesses included (exact: the same floats).  A float change keeps the signature;
    a string key or a magnitude moved off its null value changes it (another build)."""
    from vehicle.model import build_spatial
    case = make_cases([Axis("mass", (280.0,))], _base(spec))[0]
    base = spec.with_values(compliance=True)
    names = tuple(n for n in build_spatial(base).names("parameters") if n in base.values)
    for changes in ({"mass": 300.0, "arb_front": 9000.0}, {"link_compliance_scale": 2.0}):
        car = base.with_values(**changes)
        model = build_spatial(car)
        assert all(v.value == float(car.values[v.name]) for v in model.parameters
                   if v.name in car.values)
    sig = sweep_worker._signature(base, names, case)
    assert sweep_worker._signature(base.with_values(mass=300.0), names, case) == sig
    assert sweep_worker._signature(base.with_values(differential="locked"), names, case) != sig
    assert sweep_worker._signature(base.with_values(link_compliance_scale=2.0), names,
                                   case) != sig


def _children(pid: int) -> set[int]:
    """Pids of the processes whose parent is ``pid`` (Linux /proc)."""
    kids = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            kids.add(int(stat.parent.name))
    return kids


def _running(pid: int) -> bool:
    """Whether ``pid`` exists and is not a zombie (an ended process not yet reaped)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs Linux /proc")
def test_forked_workers_end_with_a_killed_sweep(tmp_path):
    """kill -9 of a sweep with 2 forked workers: the workers end by themselves within a few
    polls (sweep.PARENT_POLL_S) instead of waiting on the task queue for ever."""
    out = tmp_path / "mass"
    code = ("from mintime.studies.sweep import sweep; "
            f"sweep('acceleration', None, {{'mass': {MASSES}}}, {str(out)!r}, workers=2, "
            f"intervals={N})")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    t0 = time.monotonic()
    while len(_children(proc.pid)) < 2 and proc.poll() is None and time.monotonic() - t0 < 300:
        time.sleep(0.05)
    kids = _children(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert len(kids) >= 2, "the sweep did not start its 2 workers"
    t0 = time.monotonic()
    while any(map(_running, kids)) and time.monotonic() - t0 < 20:
        time.sleep(0.1)
    alive = [k for k in kids if _running(k)]
    assert not alive, f"workers {alive} outlived their killed sweep"


@pytest.mark.parametrize("scheduler", [None, "local"])
def test_parallel_pools_give_the_serial_times(killed, tmp_path, scheduler):
    """Two cases on 2 worker processes -- forked from this one (the default) or a Dask
    LocalCluster (``--scheduler local``) -- each cold from its own guess, give the times of the
    serial sweep (warm, in this process) within 1e-5 relative (both converged to tol 1e-8 on
    the same mesh), solved in two other processes than this one."""
    _, serial = killed
    res = sw.sweep("acceleration", None, {"mass": MASSES[1:3]}, tmp_path / "pool", workers=2,
                   intervals=N, scheduler=scheduler)
    assert len({r["worker"] for r in res.rows.values()}) == 2
    assert len(res.rows) == 2
    assert all(not r["worker"].endswith(f":{os.getpid()}") for r in res.rows.values())
    for values, row in res.rows.items():
        assert row["elapsed_time_s"] == pytest.approx(serial.rows[values]["elapsed_time_s"],
                                                      rel=1e-5)
