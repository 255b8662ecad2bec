"""Tests of the command line (``mintime solve``) and the results it writes.

One real acceleration solve on a coarse mesh (``--intervals 30``, about 10 s) is shared by the
module; the other tests either fail before solving or replace :func:`mintime.events.run.run` by a
fake.
Every check on the written files is recomputed here from the files themselves (CSV columns,
the summary) rather than from the code that wrote them.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import mintime.events.run
import ocp.solve
from mintime import __version__
from mintime.cli import main
from ocp.errors import MintimeError, SolveError
from mintime.events import report
from vehicle.parameters import DEFAULT_VEHICLE

G = 9.81
PNGS = ("track.png", "channels.png", "gg.png")
SUMMARY_KEYS = {
    "event", "description", "elapsed_time_s", "lap_times_s", "score", "max_lateral_accel_g",
    "max_longitudinal_accel_g", "max_speed_kmh", "solver_status", "iterations", "solve_time_s",
    "build_time_s", "total_time_s", "intervals", "vehicle_file", "vehicle_sha256",
    "mintime_version", "created", "units"}


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """One real ``mintime solve acceleration --intervals 30``: out dir, stdout, RunResult."""
    out = tmp_path_factory.mktemp("solve") / "accel"
    captured = {}
    real_run = mintime.events.run.run

    def spy(*args, **kwargs):
        captured["result"] = real_run(*args, **kwargs)
        return captured["result"]
    stdout, stderr = io.StringIO(), io.StringIO()
    with pytest.MonkeyPatch.context() as mp, contextlib.redirect_stdout(stdout), \
            contextlib.redirect_stderr(stderr):
        mp.setattr(mintime.events.run, "run", spy)
        code = main(["solve", "acceleration", "--intervals", "30", "--out", str(out), "--quiet"])
    assert code == 0, stderr.getvalue()
    return {"out": out, "stdout": stdout.getvalue(), "stderr": stderr.getvalue(),
            "result": captured["result"]}


def _read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


def _column(header: list[str], data: np.ndarray, cell: str) -> np.ndarray:
    return data[:, header.index(cell)]


def _no_run(*args, **kwargs):
    raise AssertionError("mintime.events.run.run must not be called")


# ------------------------------------------------------------------------ input errors
def test_unknown_event_exits_2_without_traceback(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(mintime.events.run, "run", _no_run)
    code = main(["solve", "monaco", "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("mintime: error: ") and "unknown event" in err
    assert "Traceback" not in err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("value", ["3", "abc", "5001", "12.5"])
def test_bad_intervals_exit_2_naming_the_option(capsys, monkeypatch, value):
    monkeypatch.setattr(mintime.events.run, "run", _no_run)
    code = main(["solve", "acceleration", "--intervals", value])
    err = capsys.readouterr().err
    assert code == 2
    assert "--intervals" in err and value in err
    assert "Traceback" not in err


@pytest.mark.parametrize("command", ["solve", "compare"])
@pytest.mark.parametrize("value", ["0", "-0.1", "1.5", "nan", "w"])
def test_bad_untimed_weight_exit_2_naming_the_option(capsys, monkeypatch, command, value):
    monkeypatch.setattr(mintime.events.run, "run", _no_run)
    code = main([command, "skidpad", "--untimed-weight", value])
    err = capsys.readouterr().err
    assert code == 2
    assert "--untimed-weight" in err and "(0, 1]" in err and repr(value) in err
    assert "Traceback" not in err


def test_missing_vehicle_file_exits_2_naming_it(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(mintime.events.run, "run", _no_run)
    missing = tmp_path / "no_such_car.toml"
    code = main(["solve", "acceleration", "--vehicle", str(missing), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert str(missing) in err and "Traceback" not in err


def test_vehicle_file_missing_key_exits_2_naming_the_key(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(mintime.events.run, "run", _no_run)
    tir = (DEFAULT_VEHICLE.parent / "fs_10in.tir").resolve()
    lines = []
    for line in DEFAULT_VEHICLE.read_text().splitlines():
        key = line.split("=")[0].strip()
        if key == "mass":
            continue
        lines.append(f'tyre_file = "{tir}"' if key == "tyre_file" else line)
    assert len(lines) == len(DEFAULT_VEHICLE.read_text().splitlines()) - 1
    car = tmp_path / "car.toml"
    car.write_text("\n".join(lines) + "\n")
    code = main(["solve", "acceleration", "--vehicle", str(car), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2
    assert "chassis.mass" in err and str(car) in err and "Traceback" not in err


def test_vehicle_file_defaulted_keys_are_filled_in_with_a_note(capsys, monkeypatch, tmp_path):
    """The README's --vehicle promise: a key with a documented neutral default left out
    (steering.ackermann, aero.air_density) is filled in, the run goes on, a note names it on
    stderr and summary.json lists it in vehicle_defaulted (with the two the shipped file leaves
    out); the required chassis.mass left out stops (the test above).  One acceleration solve on
    10 intervals without compiling (MINTIME_JIT=0, ~1 s)."""
    monkeypatch.setenv("MINTIME_JIT", "0")
    tir = (DEFAULT_VEHICLE.parent / "fs_10in.tir").resolve()
    lines = [f'tyre_file = "{tir}"' if line.startswith("tyre_file") else line
             for line in DEFAULT_VEHICLE.read_text().splitlines()
             if line.split("=")[0].strip() not in ("ackermann", "air_density")]
    assert len(lines) == len(DEFAULT_VEHICLE.read_text().splitlines()) - 2
    car = tmp_path / "car.toml"
    car.write_text("\n".join(lines) + "\n")
    out = tmp_path / "o"
    assert main(["solve", "acceleration", "--vehicle", str(car), "--intervals", "10", "--out",
                 str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    note = [line for line in err.splitlines() if line.startswith("mintime: note: defaulted")]
    assert len(note) == 1 and "steering.ackermann" in note[0] and "aero.air_density" in note[0]
    assert "mintime: error" not in err
    defaulted = json.loads((out / "summary.json").read_text())["vehicle_defaulted"]
    assert set(defaulted) == {"steering.ackermann", "aero.air_density", "chassis.speed_max",
                              "powertrain.locking_coefficient"}


def test_out_dir_with_foreign_files_is_refused_before_solving(capsys, monkeypatch, tmp_path):
    monkeypatch.setattr(mintime.events.run, "run", _no_run)
    (tmp_path / "thesis.tex").write_text("precious")
    code = main(["solve", "acceleration", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and "thesis.tex" in err
    assert (tmp_path / "thesis.tex").read_text() == "precious"


def test_usage_errors_and_version(capsys):
    assert main([]) == 2
    assert main(["solve"]) == 2
    assert main(["--version"]) == 0
    assert __version__ in capsys.readouterr().out


def test_console_script_help():
    script = Path(sys.executable).with_name("mintime")
    command = [str(script)] if script.exists() else [shutil.which("mintime") or "mintime"]
    done = subprocess.run(command + ["--help"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert "solve" in done.stdout


# ------------------------------------------------------------------------ solve errors
def test_non_converging_solve_exits_3_and_writes_nothing(capsys, monkeypatch, tmp_path):
    monkeypatch.setitem(ocp.solve.DEFAULT_IPOPT, "max_iter", 1)
    out = tmp_path / "results" / "accel"
    code = main(["solve", "acceleration", "--intervals", "10", "--out", str(out), "--quiet"])
    captured = capsys.readouterr()
    assert code == 3
    assert "mintime: error: " in captured.err and "Maximum_Iterations_Exceeded" in captured.err
    assert "Traceback" not in captured.err and captured.out == ""
    assert list(tmp_path.iterdir()) == []          # not even the parent directory


def test_failed_solve_leaves_previous_results_untouched(capsys, monkeypatch, solved, tmp_path):
    out = tmp_path / "accel"
    shutil.copytree(solved["out"], out)
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    def fail(*args, **kwargs):
        raise SolveError("IPOPT did not converge on 'acceleration': Infeasible_Problem_Detected")
    monkeypatch.setattr(mintime.events.run, "run", fail)
    code = main(["solve", "acceleration", "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 3 and "Infeasible_Problem_Detected" in err
    assert "earlier run" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["accel"]


# ------------------------------------------------------------------------ a real solve
def test_success_prints_the_table(solved):
    text, result = solved["stdout"], solved["result"]
    assert text.startswith("mintime solve acceleration  (vehicle: ")
    assert str(DEFAULT_VEHICLE) in text.splitlines()[0]
    for label in ("elapsed time (sum of timed segments)", "run", "max lateral acceleration",
                  "max longitudinal acceleration", "solver", "solve time (IPOPT)", "total time",
                  "results"):
        assert label in text
    assert f"{result.elapsed_time:.3f} s" in text
    assert "Solve_Succeeded" in text and str(solved["out"]) in text


def test_summary_has_the_required_keys(solved):
    info = json.loads((solved["out"] / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(info)
    assert info["event"] == "acceleration" and info["score"] == "sum"
    assert info["solver_status"] == "Solve_Succeeded" and info["iterations"] > 0
    assert info["vehicle_file"] == str(DEFAULT_VEHICLE)
    assert info["vehicle_sha256"] == solved["result"].spec.sha256
    assert info["intervals"] == len(solved["result"].solution.mesh) - 1
    assert info["untimed_weight"] == 1.0
    assert info["mintime_version"] == __version__
    assert math.isclose(info["elapsed_time_s"], sum(info["lap_times_s"].values()))
    assert 3.0 < info["elapsed_time_s"] < 6.0      # FS acceleration runs: about 3.5-5 s


def test_summary_agrees_with_the_csv(solved):
    info = json.loads((solved["out"] / "summary.json").read_text())
    header, data = _read_csv(solved["out"] / "channels.csv")
    s, t = _column(header, data, "s [m]"), _column(header, data, "t [s]")
    assert np.all(np.diff(s) > 0)
    start, end = 0.30, 75.30                        # FSAE D.9: staging 0.30 m, 75 m timed
    elapsed = np.interp(end, s, t) - np.interp(start, s, t)
    assert abs(info["elapsed_time_s"] - elapsed) < 1e-3
    speed = _column(header, data, "speed_kmh [km/h]")
    assert math.isclose(info["max_speed_kmh"], speed.max(), rel_tol=1e-6)
    a_x = _column(header, data, "a_x [m/s^2]")
    assert math.isclose(info["max_longitudinal_accel_g"], np.abs(a_x).max() / G, rel_tol=1e-6)
    a_y = _column(header, data, "a_y [m/s^2]")
    assert math.isclose(info["max_lateral_accel_g"], np.abs(a_y).max() / G, abs_tol=1e-9)


def test_csv_header_units_and_driver_inputs(solved):
    header, data = _read_csv(solved["out"] / "channels.csv")
    assert header[:2] == ["s [m]", "t [s]"]
    assert all(cell.count("[") == 1 and cell.endswith("]") for cell in header)
    assert len(set(header)) == len(header)
    assert data.shape == (solved["result"].solution.s.size, len(header))
    assert np.all(np.isfinite(data))
    col = lambda cell: _column(header, data, cell)  # noqa: E731
    np.testing.assert_allclose(col("delta_sw_deg [deg]"), np.degrees(col("delta_sw [rad]")),
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(col("throttle_pct [%]"), 100 * col("throttle [-]"), rtol=1e-9)
    np.testing.assert_allclose(col("f_brake_pedal_kg [kg]"), col("f_brake_pedal [N]") / G,
                               rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(col("speed_kmh [km/h]"),
                               3.6 * np.hypot(col("v_x [m/s]"), col("v_y [m/s]")), rtol=1e-6)
    for cell in ("f_z_fl [N]", "f_z_rr [N]", "a_y [m/s^2]", "n [m]"):
        assert cell in header


def test_csv_reads_with_genfromtxt(solved):
    table = np.genfromtxt(solved["out"] / "channels.csv", delimiter=",", names=True)
    header, data = _read_csv(solved["out"] / "channels.csv")
    assert len(table.dtype.names) == len(header) and table.shape == (data.shape[0],)
    np.testing.assert_allclose(table[table.dtype.names[1]], data[:, 1])


def test_plots_exist(solved):
    for name in PNGS:
        path = solved["out"] / name
        assert path.stat().st_size > 5000
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert sorted(p.name for p in solved["out"].iterdir()) == sorted(report.RESULT_FILES)


def test_progress_goes_to_stderr_unless_quiet(capsys, monkeypatch, solved, tmp_path):
    seen = []

    def fake(event, spec, intervals=None, progress=None, ipopt=None, untimed_weight=1.0,
             **options):
        seen.append((intervals, progress))
        return solved["result"]
    monkeypatch.setattr(mintime.events.run, "run", fake)
    assert main(["solve", "accel", "--intervals", "40", "--out", str(tmp_path / "a")]) == 0
    assert main(["solve", "accel", "--out", str(tmp_path / "b"), "--quiet"]) == 0
    assert seen[0][0] == 40 and seen[0][1] is sys.stderr
    assert seen[1] == (None, None)
    assert "results" in capsys.readouterr().out


def test_default_out_dir_is_results_event(capsys, monkeypatch, solved, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(mintime.events.run, "run", lambda *a, **k: solved["result"])
    assert main(["solve", "acceleration", "--quiet"]) == 0
    assert (tmp_path / "results" / "acceleration" / "summary.json").is_file()
    assert "results/acceleration/" in capsys.readouterr().out


# ------------------------------------------------------------------ atomic writing
def test_rewrite_replaces_previous_results_as_a_whole(solved, tmp_path):
    out = tmp_path / "accel"
    shutil.copytree(solved["out"], out)
    (out / "gg.png").write_bytes(b"stale")
    (out / "track.png").unlink()
    info = report.write_results(solved["result"], out)
    assert json.loads((out / "summary.json").read_text()) == info
    assert (out / "gg.png").read_bytes()[:4] == b"\x89PNG" and (out / "track.png").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["accel"]   # no temporary left


@pytest.mark.parametrize("existing", [False, True])
def test_failed_write_leaves_nothing_half_written(monkeypatch, solved, tmp_path, existing):
    out = tmp_path / "accel"
    if existing:
        shutil.copytree(solved["out"], out)
    before = {p.name: p.read_bytes() for p in out.iterdir()} if existing else None

    def broken(result, path):
        path.write_bytes(b"half")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(report, "plot_gg", broken)
    with pytest.raises(MintimeError, match="No space left"):
        report.write_results(solved["result"], out)
    if existing:
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before
        assert sorted(p.name for p in tmp_path.iterdir()) == ["accel"]
    else:
        assert list(tmp_path.iterdir()) == []


def test_compare_writes_both_cases(tmp_path, capsys):
    """`mintime compare --out` writes rigid/ and compliant/ (each a full result), comparison.json
    whose differences are the compliant-minus-rigid values of the two summaries (1e-12), and the
    plot; the table names both cases and the thesis' figures."""
    import json

    out = tmp_path / "cmp"
    assert main(["compare", "skidpad", "--intervals", "30", "--quiet", "--out", str(out)]) == 0
    table = capsys.readouterr().out
    assert "rigid" in table and "compliant" in table and "seed thesis" in table
    info = json.loads((out / "comparison.json").read_text())
    rigid = json.loads((out / "rigid" / "summary.json").read_text())
    compliant = json.loads((out / "compliant" / "summary.json").read_text())
    change = info["difference"]["elapsed_time_s"]["change"]
    assert change == pytest.approx(compliant["elapsed_time_s"] - rigid["elapsed_time_s"],
                                   abs=1e-12)
    assert (out / "compare.png").stat().st_size > 10_000


def test_compare_straight_line_event(tmp_path, capsys):
    """On the acceleration run the radial acceleration is ~0: its change is printed in g (a
    percentage of almost nothing would be noise), the longitudinal acceleration's in %, and the
    thesis' skid-pad figures are not quoted; comparison.json carries ``change_pct`` null."""
    from mintime.events.report import MIN_ACCEL_FOR_PCT_G

    import json

    out = tmp_path / "cmp"
    assert main(["compare", "acceleration", "--intervals", "15", "--quiet", "--out",
                 str(out)]) == 0
    diff = json.loads((out / "comparison.json").read_text())["difference"]
    assert diff["max_radial_accel_g"]["change_pct"] is None
    assert diff["max_longitudinal_accel_g"]["change_pct"] is not None
    lines = {line[:36].strip(): line[36:] for line in capsys.readouterr().out.splitlines()}
    assert lines["max radial acceleration [g]"].endswith(" g")
    assert lines["max longitudinal acceleration [g]"].endswith("%")
    assert float(lines["max longitudinal acceleration [g]"].split()[0]) > MIN_ACCEL_FOR_PCT_G
    assert not any("seed thesis" in k for k in lines)


def test_solve_compliant_flag(tmp_path, capsys):
    """`mintime solve --compliant` solves the compliant model: its channels include the link
    deflection algebraics."""
    out = tmp_path / "c"
    assert main(["solve", "skidpad", "--compliant", "--intervals", "30", "--quiet",
                 "--out", str(out)]) == 0
    header = (out / "channels.csv").read_text().splitlines()[0]
    assert "theta_z_fl [rad]" in header and "e_fl_tie_rod [m]" in header


def test_an_error_is_one_line_whatever_the_input_holds(capsys):
    """An argument holding a carriage return or a newline (found by the property tests: an
    event named '0\\r0'): the error stays one line, the control characters written as escapes,
    exit code 2."""
    assert main(["solve", "0\r0\n1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert "'0\\r0\\n1'" in err and err.startswith("mintime: error: unknown event")
