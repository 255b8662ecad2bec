"""Property-based tests of the command line's inputs (issue 11): ``mintime solve``, ``compare``
and ``simulate`` with drawn events (names, text, mutated track files from
``tests/test_tracks_properties.py``, paths that are no file), ``--intervals``,
``--untimed-weight``, ``--out`` (new, nested, under a file, too long, the working directory, a
directory of other files, a previous result), ``--vehicle`` (missing, a directory, text,
binary) and ``--inputs`` files.

No solve runs here: ``mintime.events.run.run``, ``mintime.events.compare.solve_both`` and
``mintime.events.simulate.both_cases`` are replaced by a stub that records it was reached and
raises
``SolveError`` (exit 3).  The invariant (:func:`check_exit`):

- the exit code is 2 (bad input: ``mintime: error: <one line>`` on stderr, or argparse's usage
  message) or 3 (the stub was reached), never another code, and no traceback;
- exit 3 only once every input was checked: ``--out`` can then really be written (a file is
  created in it here), so no ``--out`` problem is found after a solve;
- exit 2 means the stub was not reached, and a refused run leaves the workspace as it was (no
  lock file, no directories it created, no hidden siblings);
- no example runs past :data:`TIME_LIMIT`.

``bench/fuzz_tracks.py`` runs the same kind of command lines with real solves.
"""

from __future__ import annotations

import contextlib
import io
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest
from hypothesis import HealthCheck, event, given
from hypothesis import strategies as st

import mintime.events.compare
import mintime.events.run
import mintime.events.simulate
from mintime.cli import main
from ocp.errors import SolveError

import test_tracks_properties as tp
from _properties import TIME_LIMIT, profile_settings, time_limit

EXAMPLES = {"ci": 30, "fuzz": 1500}
DEADLINE_MS = 10_000  # per example (no solve: the argument checks and the file system)


class Reached(SolveError):
    """Raised by the stub solve: every input check passed."""


def _stub(*args, **kwargs):
    raise Reached("stub solve reached (no solve in the property tests)")


@dataclass
class Command:
    """A command line to run in a fresh folder: argv with ``{tmp}`` for the folder, and files
    to create there first (name -> bytes; a name ending in '/' is a directory)."""

    argv: list[str]
    files: dict[str, bytes] = field(default_factory=dict)
    details: list[str] = field(default_factory=list)

    def setup(self, folder: Path) -> list[str]:
        for name, data in self.files.items():
            path = folder / name.rstrip("/")
            path.parent.mkdir(parents=True, exist_ok=True)
            if name.endswith("/"):
                path.mkdir(exist_ok=True)
            else:
                path.write_bytes(data)
        return [a.replace("{tmp}", str(folder)) for a in self.argv]


INTERVALS = ["10", "30", "5000", "9", "5001", "0", "-3", "ten", "1e3", "10.5", "", "1" * 400]
WEIGHTS = ["1", "0.02", "0", "-1", "1.5", "nan", "inf", "1e-300", "x", ""]
PREVIOUS = {"res/summary.json": b"{}", "res/channels.csv": b"s [m]\n"}


@st.composite
def outs(draw) -> tuple[list[str], dict[str, bytes], str]:
    """An ``--out`` option, the files it needs, and a label."""
    kind = draw(st.sampled_from(["none", "new", "nested", "under file", "too long", "cwd",
                                 "foreign", "previous", "nul-free text"]))
    if kind == "none":
        return [], {}, kind
    if kind == "new":
        return ["--out", "{tmp}/res"], {}, kind
    if kind == "nested":
        return ["--out", "{tmp}/a/b/c/res"], {}, kind
    if kind == "under file":
        return ["--out", "{tmp}/plain/res"], {"plain": b"x"}, kind
    if kind == "too long":
        return ["--out", "{tmp}/" + "r" * draw(st.integers(230, 400))], {}, kind
    if kind == "cwd":
        return ["--out", "."], {}, kind
    if kind == "foreign":
        return ["--out", "{tmp}/res"], {"res/notes.txt": b"mine"}, kind
    if kind == "previous":
        return ["--out", "{tmp}/res"], dict(PREVIOUS), kind
    name = draw(st.text(st.characters(blacklist_categories=("Cs",), blacklist_characters="\0/"),
                        min_size=1, max_size=30))
    return ["--out", "{tmp}/" + name], {}, kind


@st.composite
def events(draw) -> tuple[str, dict[str, bytes], str]:
    """An EVENT argument, the files it needs, and a label."""
    kind = draw(st.sampled_from(["skidpad", "acceleration", "text", "track", "track", "missing",
                                 "dir"]))
    if kind in ("skidpad", "acceleration"):
        return draw(st.sampled_from([kind, kind.upper(), f" {kind} "])), {}, kind
    if kind == "text":
        return draw(st.text(st.characters(blacklist_categories=("Cs",),
                                          blacklist_characters="\0"), max_size=20)), {}, kind
    if kind == "missing":
        return "{tmp}/none.csv", {}, kind
    if kind == "dir":
        return "{tmp}/d.csv", {"d.csv/": b""}, kind
    case = draw(st.one_of(tp.csv_cases(), tp.yaml_cases()))
    return "{tmp}/" + case.name, {case.name: case.data}, "track " + case.label


@st.composite
def vehicles(draw) -> tuple[list[str], dict[str, bytes], str]:
    kind = draw(st.sampled_from(["default", "default", "missing", "dir", "text", "binary",
                                 "toml"]))
    files = {"missing": {}, "dir": {"car/": b""}, "text": {"car": b"mass = \n"},
             "binary": {"car": b"\x00\x01\x02"}, "toml": {"car": b"[chassis]\nmass = 250.0\n"},
             "default": {}}[kind]
    return ([] if kind == "default" else ["--vehicle", "{tmp}/car"]), files, kind


@st.composite
def commands(draw) -> Command:
    """A ``solve``, ``compare`` or ``simulate`` command line."""
    command = draw(st.sampled_from(["solve", "solve", "compare", "simulate"]))
    event_arg, files, ev_kind = draw(events())
    argv = [command, event_arg]
    out, out_files, out_kind = draw(outs())
    veh, veh_files, veh_kind = draw(vehicles())
    files.update(out_files)
    files.update(veh_files)
    argv += out + veh
    if command != "simulate":
        if draw(st.booleans()):
            argv += ["--intervals", draw(st.sampled_from(INTERVALS))]
        if draw(st.booleans()):
            argv += ["--untimed-weight", draw(st.sampled_from(WEIGHTS))]
        if command == "solve" and draw(st.booleans()):
            argv.append("--compliant")
    else:
        inputs = draw(st.sampled_from(["constant", "file", "bad file", "missing"]))
        text = {"file": b"t [s],delta_sw [rad],throttle [-],f_brake_pedal [N]\n0,0,0.5,0\n"
                        b"1,0.1,0.5,0\n",
                "bad file": b"t [s],delta_sw [rad],throttle [-],f_brake_pedal [N]\n0,0,0.5,0\n"
                            b"1e9,0,0.5,0\n"}.get(inputs)
        if text is not None:
            files["inputs.csv"] = text
        argv += ["--inputs", "constant" if inputs == "constant" else "{tmp}/inputs.csv"]
    argv.append("--quiet")
    if draw(st.integers(0, 9)) == 0:
        argv.append(draw(st.sampled_from(["--bogus", "--intervals", "extra"])))
    return Command(argv, files, [command, ev_kind, out_kind, veh_kind])


def _snapshot(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def check_exit(command: Command, monkeypatch) -> int:
    """Run ``command`` in a fresh folder under the invariant (module docstring); the exit."""
    reached = []

    def stub(*args, **kwargs):
        reached.append(True)
        _stub()
    for target, name in ((mintime.events.run, "run"), (mintime.events.compare, "solve_both"),
                         (mintime.events.simulate, "both_cases")):
        monkeypatch.setattr(target, name, stub)
    with tempfile.TemporaryDirectory() as folder:
        folder = Path(folder)
        argv = command.setup(folder)
        before = _snapshot(folder)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()), \
                time_limit(TIME_LIMIT), contextlib.chdir(folder):
            code = main(argv)
        text = err.getvalue()
        assert "Traceback" not in text, text
        assert code in (2, 3), f"exit {code}: {text}"
        if code == 3:
            assert reached, f"exit 3 without reaching the solve: {text}"
            out = _out_arg(argv, folder)
            if out is not None:        # every --out problem was found before: it is writable
                out.mkdir(parents=True, exist_ok=True)
                (out / "probe").write_bytes(b"")
        else:
            assert not reached, "the solve was reached, but the run exited 2"
            assert "error:" in text, text
            if text.startswith("mintime: error: "):
                assert len(text.strip().splitlines()) == 1, text
            assert _snapshot(folder) == before, "a refused run left files behind"
    return code


def _out_arg(argv: list[str], folder: Path) -> Path | None:
    if "--out" not in argv:
        return None
    value = Path(argv[argv.index("--out") + 1])
    return value if value.is_absolute() else folder / value


# monkeypatch is function-scoped, not reset between examples: check_exit sets its stubs anew
@profile_settings(EXAMPLES, deadline_ms=DEADLINE_MS,
                  suppress=[HealthCheck.function_scoped_fixture])
@given(command=commands())
def test_command_lines(command: Command, monkeypatch) -> None:
    code = check_exit(command, monkeypatch)
    event(f"{command.details[0]} exit {code}")


@pytest.mark.parametrize("out", ["plain/res", "r" * 300])
def test_out_problems_exit_2_for_every_command(out, monkeypatch, tmp_path):
    """The explicit cases: an --out under a file and one too long are exit 2 for solve,
    compare and simulate alike, before the (stubbed) solve."""
    for command in (["solve", "acceleration"], ["compare", "acceleration"],
                    ["simulate", "skidpad", "--inputs", "constant"]):
        cmd = Command(command + ["--out", "{tmp}/" + out, "--quiet"], {"plain": b"x"})
        assert check_exit(cmd, monkeypatch) == 2
