"""Property-based tests of the track files: mutated centreline CSVs and cone-map YAMLs through
``load_track`` (issue 11).

The strategies start from valid tracks -- circles, ellipses, stadiums, smooth random closed
curves (a few Fourier terms) and open arcs, 5-200 m in size, 8-400 points, widths 0.5-8 m,
either direction, with centimetre noise -- written as a CSV centreline (any header the reader
knows or none, any separator, line end, comments, a BOM) or as an fssim cone map (cones along
both limits, 2-6 m apart).  They mutate them: rows deleted, duplicated, swapped, reversed,
shuffled; cells replaced by NaN, inf, 0, negative numbers, 1e400, 400-digit integers, text or
nothing; the whole file scaled to mm, km, 1e300 or 1e-300 m or moved by 1e9 m; widths made
huge; files cut at a byte, with NUL or non-UTF-8 bytes; YAML keys dropped, given the wrong
type, nested, swapped, one cone line shortened (mixed closure) or reversed, cones that are no
pairs; paths that are missing, directories, pipes, too long, of an unknown extension.

The invariant (:func:`check_outcome`): ``load_track`` either returns a
:class:`~tracks.reference.ReferenceLine` that is fit to solve on -- finite node values, ``s``
from 0 strictly increasing, widths > 0, a length within the loader's limits, no self-crossing
(checked here by an all-pairs segment test, independent of the loader's grid search) and
``1 - n kappa >= MIN_FOLD`` over the whole width at every node (computed here from the arrays)
-- or raises :class:`~ocp.errors.InputError` whose message is at most three lines and
names the file.  Nothing else: any other exception, a numpy RuntimeWarning or an example past
:data:`TIME_LIMIT` (SIGALRM) fails.

Profiles: the default (CI) runs about 85 examples in ~8 s (shared machine);
``HYPOTHESIS_PROFILE=fuzz`` (or ``pytest -m fuzz``) about 35 times more.
``bench/fuzz_tracks.py`` draws its cases from :func:`cases` and also runs them through
``mintime solve``.
"""

from __future__ import annotations

import math
import os
import tempfile
import warnings
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from hypothesis import event, given
from hypothesis import strategies as st

from ocp.errors import InputError
from tracks import load_track
from tracks import loaders

import _properties
from _properties import TIME_LIMIT, property_settings, skip_unless_fuzz, time_limit

EXAMPLES = {"ci": {"csv": 50, "yaml": 20, "path": 15},
            "fuzz": {"csv": 3000, "yaml": 1500, "path": 300}}
DEADLINE_MS = 10_000  # hypothesis' deadline per example (the CI machine is shared and slow)
# profile_settings(test, profile=None): one property's settings in a profile
profile_settings = partial(_properties.profile_settings, EXAMPLES, deadline_ms=DEADLINE_MS)


# ----------------------------------------------------------------------------- the invariant
def crosses_itself(x: np.ndarray, y: np.ndarray, closed: bool) -> bool:
    """All-pairs proper crossing test of non-adjacent segments (O(n^2), chunked)."""
    v = np.column_stack([x, y])
    a = v if closed else v[:-1]
    u = (np.roll(v, -1, axis=0) if closed else v[1:]) - a
    k = len(a)

    def side(p, d, q):
        return d[..., 0] * (q[..., 1] - p[..., 1]) - d[..., 1] * (q[..., 0] - p[..., 0])
    for start in range(0, k, 256):
        i = np.arange(start, min(k, start + 256))[:, None]
        j = np.arange(k)[None, :]
        pair = (j > i + 1) & ~(closed & (i == 0) & (j == k - 1))
        d1 = side(a[i], u[i], a[j]) * side(a[i], u[i], a[j] + u[j])
        d2 = side(a[j], u[j], a[i]) * side(a[j], u[j], a[i] + u[i])
        if np.any(pair & (d1 < 0) & (d2 < 0)):
            return True
    return False


def check_line(line: Any) -> None:
    """Assert that a loaded line is fit to solve on (see the module docstring)."""
    arrays = (line.s, line.x, line.y, line.psi, line.kappa, line.w_left, line.w_right)
    assert all(np.all(np.isfinite(a)) for a in arrays), "non-finite node values"
    assert line.s[0] == 0.0 and np.all(np.diff(line.s) > 0), "s not strictly increasing"
    assert np.all(line.w_left > 0) and np.all(line.w_right > 0), "a width <= 0"
    assert loaders.MIN_LENGTH <= line.length <= loaders.MAX_LENGTH, f"length {line.length}"
    fold = np.minimum(1 - line.w_left * line.kappa, 1 + line.w_right * line.kappa)
    assert fold.min() >= loaders.MIN_FOLD, f"1 - n kappa = {fold.min():.3f} at s = " \
        f"{line.s[np.argmin(fold)]:.1f} m: the coordinates fold"
    assert not crosses_itself(line.x, line.y, line.closed), "the line crosses itself"


def check_outcome(load, path: Path, limit: float = TIME_LIMIT) -> str:
    """Run ``load()`` under the invariant; return 'result' or 'input error' (or raise)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        try:
            with time_limit(limit):
                line = load()
        except InputError as exc:
            text = str(exc)
            assert text and len(text.splitlines()) <= 3 and len(text) <= 4000, text
            assert str(path) in text or path.name in text, f"message names no file: {text}"
            return "input error"
    check_line(line)
    return "result"


# ----------------------------------------------------------------------------- valid tracks
@dataclass
class Track:
    """Centreline points ``(n, 2)`` [m], widths ``(n,)`` either side, closed or open."""

    xy: np.ndarray
    w_left: np.ndarray
    w_right: np.ndarray
    closed: bool
    kind: str
    min_radius: float = math.inf   # [m] of the curve before noise (circumcircles of triples)
    noise: float = 0.0


def _min_radius(xy: np.ndarray, closed: bool) -> float:
    """Smallest circumradius of consecutive point triples (the discrete radius of curvature)."""
    a = np.roll(xy, 1, axis=0) if closed else xy[:-2]
    b = xy if closed else xy[1:-1]
    c = np.roll(xy, -1, axis=0) if closed else xy[2:]
    ab, bc, ca = (np.hypot(*(q - p).T) for p, q in ((a, b), (b, c), (c, a)))
    area2 = np.abs((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        radius = np.where(area2 > 1e-12, ab * bc * ca / (2 * area2), np.inf)
    return float(radius.min())


@st.composite
def tracks(draw, max_size: float = 80.0) -> Track:
    """A valid track: closed circle, ellipse, stadium, Fourier curve, or an open arc of
    12 m to ``max_size`` (small: the cone-map reader's nearest-point search is O(n^2))."""
    kind = draw(st.sampled_from(["circle", "ellipse", "stadium", "fourier", "arc"]))
    size = draw(st.floats(12.0, max_size))
    n = draw(st.integers(8, 400)) if kind != "fourier" else draw(st.integers(60, 400))
    closed = kind != "arc"
    th = np.linspace(0.0, 2 * np.pi if closed else draw(st.floats(15.0 / size, 4.0)), n,
                     endpoint=not closed)
    if kind in ("circle", "arc"):
        xy = size * np.column_stack([np.cos(th), np.sin(th)])
    elif kind == "ellipse":
        xy = np.column_stack([size * np.cos(th), size * draw(st.floats(0.3, 1.0)) * np.sin(th)])
    elif kind == "stadium":
        xy = np.column_stack([size * np.cos(th) + np.sign(np.cos(th)) * size,
                              size * np.sin(th)])
    else:
        r = size * (1 + sum(draw(st.floats(-0.15, 0.15)) * np.cos(k * th + draw(
            st.floats(0, 6.3))) for k in (2, 3)))
        xy = r[:, None] * np.column_stack([np.cos(th), np.sin(th)])
    if draw(st.booleans()):
        xy = xy[::-1].copy()
    radius = _min_radius(xy, closed)
    noise = draw(st.sampled_from([0.0, 0.0, 0.01, 0.05]))
    xy = xy + noise * np.random.default_rng(draw(st.integers(0, 2**16))).standard_normal(xy.shape)
    width = draw(st.floats(0.5, 8.0))
    w_left = np.full(n, width)
    w_right = np.full(n, draw(st.floats(0.5, 8.0)))
    return Track(xy, w_left, w_right, closed, kind, radius, noise)


# ----------------------------------------------------------------------------- cases
@dataclass
class Case:
    """A track file to write: its name, bytes (or a special path) and what was done to it."""

    name: str
    data: bytes = b""
    special: str = ""          # "", "dir", "fifo", "missing", "long"
    details: list[str] = field(default_factory=list)
    closed: bool | None = None

    @property
    def label(self) -> str:
        return ("yaml" if self.name.endswith((".yaml", ".yml")) else "csv") if not \
            self.special else f"path {self.special}"

    def write(self, folder: Path) -> Path:
        """Create the case's file in ``folder``; return its path."""
        path = folder / self.name
        if self.special == "dir":
            path.mkdir()
        elif self.special == "fifo":
            os.mkfifo(path)
        elif self.special == "long":
            path = folder / ("t" * 300 + ".csv")
        elif self.special != "missing":
            path.write_bytes(self.data)
        return path


BAD_CELLS = ["nan", "inf", "-inf", "0", "-1", "1e400", "1" + "0" * 400, "abc", "", "1,5",
             "0x10", "1e-400", "--1", "1e308"]
SCALES = [1.0] * 6 + [1e-3, 1e3, 1e6, 1e300, 1e-300]


def _mutate_rows(draw, table: np.ndarray) -> tuple[list[list[str]], list[str]]:
    """Rows of text cells after structural and numeric mutations."""
    details = []
    scale = draw(st.sampled_from(SCALES))
    if scale != 1.0:
        table = table * scale
        details.append(f"scale {scale:g}")
    if draw(st.sampled_from([False] * 9 + [True])):
        table[:, :2] += 1e9
        details.append("offset 1e9")
    rows = [[repr(float(v)) for v in row] for row in table]
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 1, 2, 3]))):
        if not rows:
            break
        op = draw(st.sampled_from(["delete", "duplicate", "swap", "cell", "cell", "width",
                                   "reverse", "shuffle", "truncate", "extra"]))
        i = draw(st.integers(0, len(rows) - 1))
        details.append(op)
        if op == "delete":
            del rows[i]
        elif op == "duplicate":
            rows.insert(i, list(rows[i]))
        elif op == "swap":
            j = draw(st.integers(0, len(rows) - 1))
            rows[i], rows[j] = rows[j], rows[i]
        elif op == "cell":
            rows[i][draw(st.integers(0, 3))] = draw(st.sampled_from(BAD_CELLS))
        elif op == "width":
            rows[i][draw(st.integers(2, 3))] = draw(st.sampled_from(["60", "1e6", "-2", "0"]))
        elif op == "reverse":
            rows.reverse()
        elif op == "shuffle":
            order = draw(st.permutations(range(len(rows))))
            rows = [rows[k] for k in order]
        elif op == "truncate":
            rows = rows[:draw(st.integers(0, 6))]
        else:
            rows[i].append(draw(st.sampled_from(["0", "x", ""])))
    return rows, details


HEADERS = ["x,y,w_left,w_right", "", "# x_m,y_m,w_tr_right_m,w_tr_left_m", "x,y,left,right",
           "x,y,w_left,w_right", "", "# just a comment", "a,b,c,d", "x,y"]


@st.composite
def csv_cases(draw) -> Case:
    """A centreline CSV from :func:`tracks`, mutated."""
    track = draw(tracks())
    header = draw(st.sampled_from(HEADERS))
    table = np.column_stack([track.xy, track.w_left, track.w_right])
    if header.startswith("# x_m"):          # TUMFTM: right before left
        table = table[:, [0, 1, 3, 2]]
    rows, details = _mutate_rows(draw, table)
    sep = draw(st.sampled_from([",", ";", " ", "\t", ", "]))
    end = draw(st.sampled_from(["\n", "\r\n", "\r"]))
    lines = ([header] if header else []) + [sep.join(r) for r in rows]
    if draw(st.booleans()):
        lines.insert(draw(st.integers(0, len(lines))), "# comment " + draw(st.text(max_size=20)))
    text = end.join(lines) + end
    data = (b"\xef\xbb\xbf" if draw(st.sampled_from([False] * 9 + [True])) else b"") + \
        text.encode("utf-8", errors="surrogatepass")
    data = _mutate_bytes(draw, data, details)
    closed = draw(st.sampled_from([None, None, None, True, False]))
    return Case("track.csv", data, details=[track.kind, *details], closed=closed)


def _mutate_bytes(draw, data: bytes, details: list[str]) -> bytes:
    """Sometimes cut the file at a byte or insert NUL / non-UTF-8 bytes."""
    op = draw(st.sampled_from(["none"] * 16 + ["cut", "nul", "latin", "garbage"]))
    if op == "none" or not data:
        return data
    details.append(op)
    i = draw(st.integers(0, len(data)))
    if op == "cut":
        return data[:i]
    insert = {"nul": b"\x00", "latin": b"\xe9", "garbage": draw(st.binary(min_size=1,
                                                                           max_size=8))}[op]
    return data[:i] + insert + data[i:]


def _cone_lines(track: Track, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """Cones on the left and right limits of ``track`` about ``spacing`` apart."""
    xy = track.xy
    d = np.gradient(xy, axis=0)
    normal = np.column_stack([-d[:, 1], d[:, 0]]) / np.hypot(*d.T)[:, None]
    left, right = xy + track.w_left[:, None] * normal, xy - track.w_right[:, None] * normal
    step = np.hypot(*np.diff(xy, axis=0).T).mean()
    every = max(1, int(round(spacing / max(step, 1e-9))))
    return left[::every], right[::every]


BAD_CONES = [None, "a", [1.0], [1.0, 2.0, 3.0], {"x": 1}, [float("nan"), 0.0], [1e400, 0.0],
             [10**400, 0], [True, False], [[1, 2]], [1e9, 0.0]]


@st.composite
def yaml_cases(draw) -> Case:
    """An fssim cone map built from :func:`tracks` (up to 40 m), mutated."""
    track = draw(tracks(40.0))
    left, right = _cone_lines(track, draw(st.floats(2.0, 6.0)))
    scale = draw(st.sampled_from(SCALES))
    doc: dict[str, Any] = {"cones_left": (left * scale).tolist(),
                           "cones_right": (right * scale).tolist(),
                           "cones_orange_big": [[0.0, 0.0]]}
    details = [track.kind] + ([f"scale {scale:g}"] if scale != 1.0 else [])
    for _ in range(draw(st.sampled_from([0, 0, 0, 1, 1, 2, 3]))):
        op = draw(st.sampled_from(["drop key", "wrong type", "swap", "shorten", "reverse",
                                   "bad cone", "bad cone", "nest", "empty"]))
        key = draw(st.sampled_from(["cones_left", "cones_right"]))
        details.append(f"{op} {key}")
        cones = doc.get(key)
        if op == "drop key":
            doc.pop(key, None)
        elif op == "wrong type":
            doc[key] = draw(st.sampled_from(["text", 3, {"a": 1}, None, 1.5]))
        elif op == "swap":
            doc["cones_left"], doc["cones_right"] = doc.get("cones_right"), doc.get("cones_left")
        elif not isinstance(cones, list):
            continue
        elif op == "shorten":
            doc[key] = cones[:len(cones) - draw(st.integers(1, max(1, len(cones))))]
        elif op == "reverse":
            doc[key] = cones[::-1]
        elif op == "bad cone" and cones:
            cones[draw(st.integers(0, len(cones) - 1))] = draw(st.sampled_from(BAD_CONES))
        elif op == "nest":
            doc[key] = [cones]
        elif op == "empty":
            doc[key] = []
    if draw(st.sampled_from([False] * 15 + [True])):
        doc = draw(st.sampled_from([[doc], "text", None, 42]))
        details.append("not a mapping")
    try:
        text = yaml.safe_dump(doc, default_flow_style=True, width=200)
    except (yaml.YAMLError, OverflowError):
        text = repr(doc)
    data = _mutate_bytes(draw, text.encode(), details)
    return Case(draw(st.sampled_from(["track.yaml", "track.yml"])), data, details=details)


@st.composite
def path_cases(draw) -> Case:
    """Paths that are no track file."""
    special = draw(st.sampled_from(["dir", "fifo", "missing", "long", "extension", "empty"]))
    if special == "extension":
        return Case(draw(st.sampled_from(["t.txt", "t", "t.csv.bak", "t.json"])), b"0,0,1,1\n",
                    details=["extension"])
    if special == "empty":
        return Case(draw(st.sampled_from(["t.csv", "t.yaml"])), b"", details=["empty"])
    return Case(draw(st.sampled_from(["t.csv", "t.yaml"])), special=special, details=[special])


def cases() -> st.SearchStrategy[Case]:
    """Every kind of case, in the proportions the bench uses."""
    return st.one_of(csv_cases(), csv_cases(), yaml_cases(), path_cases())


def run_case(case: Case, limit: float = TIME_LIMIT) -> str:
    """Write a case into a temporary folder and check load_track's outcome on it."""
    with tempfile.TemporaryDirectory() as folder:
        path = case.write(Path(folder))
        return check_outcome(lambda: load_track(path, closed=case.closed), path, limit)


# ----------------------------------------------------------------------------- properties
@profile_settings("csv")
@given(case=csv_cases())
def test_mutated_centreline_csv(case: Case) -> None:
    event(run_case(case))


@profile_settings("yaml")
@given(case=yaml_cases())
def test_mutated_cone_map(case: Case) -> None:
    event(run_case(case))


@profile_settings("path")
@given(case=path_cases())
def test_paths_that_are_no_track(case: Case) -> None:
    assert run_case(case) == "input error"


@property_settings(25, DEADLINE_MS)
@given(track=tracks())
def test_valid_tracks_load(track: Track) -> None:
    """Unmutated, finely sampled tracks (< 20 deg per point, noise <= 1 cm) with widths below
    0.4 of the smallest radius (so 1 - n kappa >= 0.6 before smoothing, which moves the
    curvature by far less) load, closed or open as made, and pass the invariant."""
    step = np.hypot(*np.diff(track.xy, axis=0).T).max()
    if step / track.min_radius > np.radians(20) or track.noise > 0.01:
        return      # coarse or noisy: the mutated properties cover these
    width = min(track.w_left[0], track.w_right[0], 0.4 * track.min_radius)
    table = np.column_stack([track.xy, np.full(len(track.xy), width),
                             np.full(len(track.xy), width)])
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "t.csv"
        path.write_text("\n".join(",".join(repr(float(v)) for v in row) for row in table))
        line = load_track(path, closed=track.closed)
    check_line(line)
    assert line.closed == track.closed


@pytest.mark.fuzz
def test_fuzz_profile_of_the_csv_property(request):
    """The CSV property with the fuzz profile's examples (``pytest -m fuzz``; skipped otherwise)."""
    skip_unless_fuzz(request)

    @profile_settings("csv", "fuzz")
    @given(case=csv_cases())
    def run(case: Case) -> None:
        run_case(case)
    run()
