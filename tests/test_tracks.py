"""Tests of the tracks package: FS events (FSAE D.9, D.10), track files, errors.

Every check uses a reference computed independently of the code under test (rule figures from
fs-events.md, closed-form circle geometry, brute-force polyline distances written here) with its
own tolerance.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from ocp.errors import InputError
from tracks import Event, ReferenceLine, TimedSegment, acceleration, get_event, load_track, skidpad
from tracks import loaders
from tracks.geometry import self_crossing
from tracks.reference import Segment
from tracks.smoothing import whittaker

FSG = Path("/work/shared/data/tracks/fssim/FSG.yaml")
R = 15.25 / 2 + 3.0 / 2          # D.10.1.1: inner diameter 15.25 m + half the 3.0 m lane
LAP = 2 * math.pi * R


# ------------------------------------------------------------------------------ helpers
def _nearest_distance(points: np.ndarray, vertices: np.ndarray, closed: bool) -> np.ndarray:
    """Brute-force distance of each point to a polyline (test's own implementation)."""
    a = vertices
    b = np.roll(vertices, -1, axis=0) if closed else vertices[1:]
    a = a if closed else a[:-1]
    out = np.empty(len(points))
    for i, p in enumerate(points):
        ab = b - a
        t = np.clip(np.sum((p - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0, 1)
        out[i] = np.min(np.hypot(*(a + t[:, None] * ab - p).T))
    return out


def _nearest_point(p: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Nearest point to ``p`` on a closed polyline."""
    a, b = vertices, np.roll(vertices, -1, axis=0)
    ab = b - a
    t = np.clip(np.sum((p - a) * ab, axis=1) / np.sum(ab * ab, axis=1), 0, 1)
    feet = a + t[:, None] * ab
    return feet[np.argmin(np.hypot(*(feet - p).T))]


def _fsg_cones() -> tuple[np.ndarray, np.ndarray]:
    """Left / right cones of FSG.yaml without the repeated closing cone."""
    import yaml

    data = yaml.safe_load(FSG.read_text())
    left, right = np.array(data["cones_left"], float), np.array(data["cones_right"], float)
    return left[:-1], right[:-1]


def _write_circle(path: Path, n: int = 200, radius: float = 20.0, header: str = "",
                  cols: tuple[float, float] = (2.0, 2.0), arc: float = 2 * math.pi) -> Path:
    """CSV with ``n`` points of a counter-clockwise circle (closed if arc = 2 pi, no repeat)."""
    th = np.linspace(0.0, arc, n, endpoint=arc < 2 * math.pi)
    rows = [f"{radius * math.cos(t):.9f},{radius * math.sin(t):.9f},{cols[0]},{cols[1]}" for t in th]
    path.write_text((header + "\n" if header else "") + "\n".join(rows) + "\n")
    return path


# ------------------------------------------------------------------------------ skid-pad (D.10)
@pytest.fixture(scope="module")
def skid() -> Event:
    return skidpad(entry_length=15.0, exit_length=12.0)


def test_skidpad_length(skid: Event) -> None:
    assert skid.line.length == pytest.approx(15.0 + 8 * math.pi * R + 12.0, abs=1e-12)
    assert R == pytest.approx(9.125, abs=1e-15)
    assert 4 * LAP / 4 == pytest.approx(57.3, abs=0.05)   # fs-events.md: centreline lap about 57.3 m


def test_skidpad_curvature_per_lap(skid: Event) -> None:
    mids = 15.0 + LAP * (np.arange(4) + 0.5)
    np.testing.assert_allclose(skid.line.curvature(mids), [-1 / R, -1 / R, 1 / R, 1 / R], rtol=0, atol=1e-15)
    assert skid.line.curvature(np.array([7.5, skid.line.length - 1.0])).tolist() == [0.0, 0.0]


def test_skidpad_crossing_point_and_heading(skid: Event) -> None:
    for s in (15.0, 15.0 + 2 * LAP, 15.0 + 4 * LAP):   # entry end, after the right laps, after the left laps
        x, y, psi = skid.line.pose(np.array(s))
        assert abs(x) < 1e-9 and abs(y) < 1e-9
        assert math.cos(psi) == pytest.approx(1.0, abs=1e-12) and abs(math.sin(psi)) < 1e-9
    x0, y0, psi0 = skid.line.pose(np.array(0.0))
    assert (x0, y0, psi0) == pytest.approx((-15.0, 0.0, 0.0), abs=1e-12)


def test_skidpad_circle_centres(skid: Event) -> None:
    s_right = np.linspace(15.0, 15.0 + 2 * LAP, 301)
    s_left = np.linspace(15.0 + 2 * LAP, 15.0 + 4 * LAP, 301)
    xr, yr, _ = skid.line.pose(s_right)
    xl, yl, _ = skid.line.pose(s_left)
    np.testing.assert_allclose(np.hypot(xr, yr + R), R, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.hypot(xl, yl - R), R, rtol=0, atol=1e-9)
    assert 2 * R == pytest.approx(18.25, abs=1e-12)   # D.10.1.1: centres 18.25 m apart


def test_skidpad_boundaries(skid: Event) -> None:
    line = skid.line
    xl, yl, xr, yr = line.boundaries()
    on_right = (line.s > 15.0 + 1e-9) & (line.s < 15.0 + 2 * LAP - 1e-9)
    on_left = (line.s > 15.0 + 2 * LAP + 1e-9) & (line.s < 15.0 + 4 * LAP - 1e-9)
    # D.10.1.1: inner circles 15.25 m, outer circles 21.25 m diameter
    np.testing.assert_allclose(np.hypot(xr[on_right], yr[on_right] + R), 15.25 / 2, atol=1e-9)
    np.testing.assert_allclose(np.hypot(xl[on_right], yl[on_right] + R), 21.25 / 2, atol=1e-9)
    np.testing.assert_allclose(np.hypot(xl[on_left], yl[on_left] - R), 15.25 / 2, atol=1e-9)
    np.testing.assert_allclose(np.hypot(xr[on_left], yr[on_left] - R), 21.25 / 2, atol=1e-9)
    # D.10.1.3: 3.0 m entry / exit path
    np.testing.assert_allclose(line.width_left(np.array([1.0, line.length - 1])) +
                               line.width_right(np.array([1.0, line.length - 1])), 3.0, atol=0)


def test_skidpad_timing(skid: Event) -> None:
    assert [t.name for t in skid.timed] == ["right lap", "left lap"]
    assert skid.timed[0].s_start == pytest.approx(15.0 + LAP, abs=1e-12)
    assert skid.timed[1].s_end == pytest.approx(15.0 + 4 * LAP, abs=1e-12)
    for seg in skid.timed:
        assert seg.s_end - seg.s_start == pytest.approx(LAP, abs=1e-12)
    assert (skid.score, skid.start, skid.v_start) == ("mean", "standing", None)
    np.testing.assert_allclose(skid.breakpoints, 15.0 + LAP * np.arange(5), atol=1e-12)


# ------------------------------------------------------------------------------ acceleration (D.9)
def test_acceleration() -> None:
    acc = acceleration()
    (run,) = acc.timed
    assert (run.s_start, run.s_end - run.s_start) == pytest.approx((0.30, 75.0), abs=1e-12)
    assert acc.line.length == pytest.approx(75.30, abs=1e-12)
    assert (acc.start, acc.line.closed) == ("standing", False)
    assert np.all(acc.line.w_left + acc.line.w_right >= 4.9 - 1e-12)   # D.9.1
    assert np.all(acc.line.kappa == 0.0)
    x, y, psi = acc.line.pose(np.array([0.0, 75.3]))
    np.testing.assert_allclose(np.c_[x, y, psi], [[0, 0, 0], [75.3, 0, 0]], atol=1e-12)


# ------------------------------------------------------------------------------ FSG cone map
@pytest.fixture(scope="module")
def fsg() -> ReferenceLine:
    return load_track(FSG)


def _fsg_raw_midpoints() -> np.ndarray:
    """Midpoints of each cone and the nearest point of the opposite cone polygon, in left-cone order."""
    left, right = _fsg_cones()
    mid_l = np.array([(c + _nearest_point(c, right)) / 2 for c in left])
    mid_r = np.array([(c + _nearest_point(c, left)) / 2 for c in right])
    return mid_l, mid_r


def test_fsg_closed_and_length(fsg: ReferenceLine) -> None:
    assert fsg.closed and fsg.name == "FSG"
    mid_l, _ = _fsg_raw_midpoints()
    raw_length = np.sum(np.hypot(*np.diff(np.vstack([mid_l, mid_l[:1]]), axis=0).T))
    assert fsg.length == pytest.approx(raw_length, rel=0.02)
    assert 250.0 < fsg.length < 400.0


def test_fsg_widths_and_curvature(fsg: ReferenceLine) -> None:
    assert np.all(fsg.w_left > 0) and np.all(fsg.w_right > 0)
    assert np.all(fsg.w_left + fsg.w_right > 2.5)          # cone lanes are about 3 m or wider
    # D.11.1.1 hairpins: >= 9 m outside diameter -> centre-line radius >= 4.5 - 3.5 / 2 m
    assert np.max(np.abs(fsg.kappa)) < 1 / (4.5 - 1.75)


def test_fsg_smoothing_stays_near_raw_midpoints(fsg: ReferenceLine) -> None:
    mid_l, mid_r = _fsg_raw_midpoints()
    smooth = np.column_stack([fsg.x, fsg.y])
    dist = _nearest_distance(np.vstack([mid_l, mid_r]), smooth, closed=True)
    assert dist.max() < 0.3
    assert fsg.smoothing_deviation < 0.25


def test_fsg_turning_number(fsg: ReferenceLine) -> None:
    s = np.append(fsg.s, fsg.length)
    k = np.append(fsg.kappa, fsg.kappa[0])
    total = float(np.sum(0.5 * (k[1:] + k[:-1]) * np.diff(s)))
    assert abs(total) == pytest.approx(2 * math.pi, rel=0.01)
    # heading after one lap = start heading - 2 pi (clockwise circuit)
    assert fsg.pose(np.array(fsg.length))[2] - fsg.psi[0] == pytest.approx(np.sign(total) * 2 * math.pi)


def test_fsg_periodic_evaluation(fsg: ReferenceLine) -> None:
    s = np.linspace(0.0, fsg.length, 37)
    x0, y0, _ = fsg.pose(s)
    x1, y1, _ = fsg.pose(s + fsg.length)
    np.testing.assert_allclose(np.c_[x1, y1], np.c_[x0, y0], atol=1e-9)
    np.testing.assert_allclose(fsg.curvature(s + fsg.length), fsg.curvature(s), atol=1e-12)


# ------------------------------------------------------------------------------ CSV centrelines
def test_csv_circle(tmp_path: Path) -> None:
    line = load_track(_write_circle(tmp_path / "circle.csv", header="x,y,w_left,w_right"))
    assert line.closed and line.name == "circle"
    np.testing.assert_allclose(line.kappa, 1 / 20.0, rtol=0.01)
    assert line.length == pytest.approx(2 * math.pi * 20.0, rel=1e-3)
    assert line.smoothing_deviation < 0.01


def test_csv_open_arc_no_header(tmp_path: Path) -> None:
    line = load_track(_write_circle(tmp_path / "arc.csv", n=100, arc=math.pi))
    assert not line.closed
    # free ends of the open smoother bias the curvature within about one cutoff (12 m) of the ends
    inner = (line.s > 12.0) & (line.s < line.length - 12.0)
    np.testing.assert_allclose(line.kappa[inner], 1 / 20.0, rtol=0.01)
    assert line.length == pytest.approx(math.pi * 20.0, rel=2e-3)


def test_csv_tumftm_header_order(tmp_path: Path) -> None:
    path = _write_circle(tmp_path / "tum.csv", header="# x_m,y_m,w_tr_right_m,w_tr_left_m", cols=(1.0, 3.0))
    line = load_track(path)
    # tolerance: the 0.63 m chords of the 200-gon lie up to c^2 / (8 R) = 2.5 mm inside the circle
    np.testing.assert_allclose(line.w_right, 1.0, atol=5e-3)
    np.testing.assert_allclose(line.w_left, 3.0, atol=5e-3)


def test_closed_override(tmp_path: Path) -> None:
    line = load_track(_write_circle(tmp_path / "c.csv"), closed=False, name="open circle")
    assert not line.closed and line.name == "open circle"


# ------------------------------------------------------------------------------ get_event
@pytest.mark.parametrize("name, expected", [("skidpad", "skidpad"), ("skid-pad", "skidpad"),
                                            ("Accel", "acceleration"), ("acceleration", "acceleration")])
def test_get_event_names(name: str, expected: str) -> None:
    assert get_event(name).name == expected


def test_get_event_options() -> None:
    assert get_event("skidpad", entry_length=10.0).line.length == pytest.approx(10 + 8 * math.pi * R + 15)
    with pytest.raises(InputError, match="unknown option.*speed"):
        get_event("accel", speed=3)


def test_get_event_track_file(tmp_path: Path) -> None:
    event = get_event(str(FSG))
    assert (event.name, event.score, event.start, event.breakpoints) == ("FSG", "sum", "periodic", ())
    assert event.timed == (TimedSegment(event.timed[0].name, 0.0, event.line.length),)
    open_event = get_event(str(_write_circle(tmp_path / "arc.csv", n=60, arc=1.0)))
    assert open_event.start == "standing"


def test_get_event_unknown() -> None:
    with pytest.raises(InputError, match=r"unknown event 'xyz': use skidpad, acceleration or the path "
                                         r"of a track file \(\.csv centreline or \.yaml cone lists\)"):
        get_event("xyz")


# ------------------------------------------------------------------------------ errors
def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_error_missing_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"nope\.csv': file not found"):
        load_track(tmp_path / "nope.csv")


def test_error_extension(tmp_path: Path) -> None:
    with pytest.raises(InputError, match=r"unknown extension '\.txt': use \.csv"):
        load_track(_write(tmp_path / "t.txt", "0,0,1,1\n"))


def test_error_too_few_points(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="3 distinct point.*at least 4"):
        load_track(_write(tmp_path / "few.csv", "0,0,1,1\n1,0,1,1\n2,0,1,1\n"))


def test_error_non_numeric(tmp_path: Path) -> None:
    text = "# x,y,w_left,w_right\n0,0,1,1\n1,0,abc,1\n2,0,1,1\n3,0,1,1\n"
    with pytest.raises(InputError, match="line 3: non-numeric entry"):
        load_track(_write(tmp_path / "bad.csv", text))


@pytest.mark.parametrize("width", ["0", "-1.5"])
def test_error_width(tmp_path: Path, width: str) -> None:
    text = f"0,0,1,1\n1,0,1,1\n2,0,1,{width}\n3,0,1,1\n"
    with pytest.raises(InputError, match="line 3: track widths must be > 0"):
        load_track(_write(tmp_path / "w.csv", text))


def test_error_duplicate_points(tmp_path: Path) -> None:
    text = "0,0,1,1\n1,0,1,1\n1,0,1,1\n2,0,1,1\n3,0,1,1\n"
    with pytest.raises(InputError, match="line 2 and line 3 are the same point"):
        load_track(_write(tmp_path / "dup.csv", text))


def test_error_header(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="line 1: header .* does not name the columns"):
        load_track(_write(tmp_path / "h.csv", "a,b,c,d\n0,0,1,1\n"))


def test_error_field_count(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="line 2: 3 fields, expected 4"):
        load_track(_write(tmp_path / "n.csv", "0,0,1,1\n1,0,1\n"))


def test_error_yaml_missing_key(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="missing key.*cones_right"):
        load_track(_write(tmp_path / "m.yaml", "cones_left:\n- [0, 1]\n- [1, 1]\n"))


def test_error_yaml_too_few_cones(tmp_path: Path) -> None:
    text = "cones_left: []\ncones_right:\n- [0, -1]\n- [1, -1]\n- [2, -1]\n- [3, -1]\n"
    with pytest.raises(InputError, match="cones_left: 0 distinct point.*at least 4"):
        load_track(_write(tmp_path / "e.yaml", text))


def test_error_yaml_bad_cone(tmp_path: Path) -> None:
    text = "cones_left:\n- [0, 1]\n- [1, x]\ncones_right:\n- [0, -1]\n"
    with pytest.raises(InputError, match=r"cones_left\[1\] .* not a numeric \[x, y\] pair"):
        load_track(_write(tmp_path / "c.yaml", text))


def test_error_yaml_syntax(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not valid YAML at line"):
        load_track(_write(tmp_path / "s.yaml", "cones_left: [0, 1\n"))


def test_error_event_arguments() -> None:
    with pytest.raises(InputError, match="entry_length = -1 must be a number > 0"):
        skidpad(entry_length=-1)
    assert issubclass(InputError, ValueError)


# ------------------------------------------------------------------------------ smoother
def test_whittaker_matches_dense_solve() -> None:
    rng = np.random.default_rng(1)
    n, lam = 40, 13.9
    values, weights = rng.normal(size=(n, 2)), rng.uniform(0.5, 3.0, n)
    d2 = np.diff(np.eye(n), 2, axis=0)
    expected = np.linalg.solve(np.diag(weights) + lam * d2.T @ d2, weights[:, None] * values)
    np.testing.assert_allclose(whittaker(values, lam, False, weights), expected, atol=1e-12)
    c2 = np.eye(n) - 2 * np.roll(np.eye(n), 1, axis=1) + np.roll(np.eye(n), 2, axis=1)
    expected = np.linalg.solve(np.diag(weights) + lam * c2.T @ c2, weights[:, None] * values)
    np.testing.assert_allclose(whittaker(values, lam, True, weights), expected, atol=1e-12)
    expected = np.linalg.solve(np.eye(n) + lam * c2.T @ c2, values)
    np.testing.assert_allclose(whittaker(values, lam, True), expected, atol=1e-12)


def test_error_yaml_swapped_sides(tmp_path: Path) -> None:
    import yaml

    left, right = _fsg_cones()
    text = yaml.safe_dump({"cones_left": right.tolist(), "cones_right": left.tolist()})
    with pytest.raises(InputError, match="'cones_left' lie on the wrong side"):
        load_track(_write(tmp_path / "swapped.yaml", text))


# ------------------------------------------------------------------ issue 11: refused tracks
def _write_xy(path: Path, x: np.ndarray, y: np.ndarray, w_left: float = 1.5,
              w_right: float = 1.5) -> Path:
    rows = [f"{float(a)!r},{float(b)!r},{w_left!r},{w_right!r}" for a, b in zip(x, y)]
    path.write_text("x,y,w_left,w_right\n" + "\n".join(rows) + "\n")
    return path


def test_fold_factor_is_one_minus_n_kappa_of_an_arc() -> None:
    """On an analytic arc of radius 10 m with 3 m to the inside (left) and 1 m outside,
    min(1 - w_left kappa, 1 + w_right kappa) = 1 - 3/10 = 0.7 exactly (closed form, round-off)."""
    line = ReferenceLine.from_segments("arc", [Segment(20.0, 0.1, 3.0, 1.0)])
    factor, _ = line.fold_factor()
    assert factor == pytest.approx(0.7, abs=1e-12)
    right = ReferenceLine.from_segments("arc", [Segment(20.0, -0.1, 1.0, 4.0)])
    assert right.fold_factor()[0] == pytest.approx(0.6, abs=1e-12)


@pytest.mark.parametrize("inside, ok", [(16.0, True), (19.0, False)])
def test_fold_limit_on_a_circle(tmp_path: Path, inside: float, ok: bool) -> None:
    """A 20 m circle, counter-clockwise: 1 - w_left / R is 0.2 with 16 m to the inside (loaded)
    and 0.05 with 19 m (refused, < MIN_FOLD 0.1).  The smoothing keeps a 20 m radius within
    1 % (module notes), far from moving either case across 0.1."""
    th = np.linspace(0.0, 2 * math.pi, 300, endpoint=False)
    path = _write_xy(tmp_path / "c.csv", 20 * np.cos(th), 20 * np.sin(th), inside, 1.5)
    if ok:
        assert load_track(path).fold_factor()[0] == pytest.approx(1 - inside / 20, abs=0.01)
    else:
        with pytest.raises(InputError, match=r"curves too tightly for its width at s = .* "
                                             r"1 - n kappa = 0\.0\d \(must be >= 0\.1"):
            load_track(path)


def test_error_tight_hairpin(tmp_path: Path) -> None:
    """A 2 m circle with 2.5 m to the inside folds (1 - 2.5/2 < 0): refused, naming s, x, y."""
    th = np.linspace(0.0, 2 * math.pi, 60, endpoint=False)
    with pytest.raises(InputError, match=r"at s = [\d.]+ m \(x = .* m, y = .* m\): radius"):
        load_track(_write_xy(tmp_path / "h.csv", 2 * np.cos(th), 2 * np.sin(th), 2.5, 1.0))


def test_error_bow_tie(tmp_path: Path) -> None:
    """A figure-of-eight centreline (x = 40 sin t, y = 20 sin 2t) crosses itself at the origin."""
    th = np.linspace(0.0, 2 * math.pi, 400, endpoint=False)
    with pytest.raises(InputError, match=r"crosses itself: near s = [\d.]+ m \(x = .*\) and again"):
        load_track(_write_xy(tmp_path / "b.csv", 40 * np.sin(th), 20 * np.sin(2 * th)))


def test_error_coarse_four_points(tmp_path: Path) -> None:
    """A 50 m square of four points turns 90 deg at each: too coarse, naming the line."""
    with pytest.raises(InputError, match=r"too coarse at line 2 .* turns by 90 deg"):
        load_track(_write_xy(tmp_path / "s.csv", [0, 50, 50, 0], [0, 0, 50, 50]))


@pytest.mark.parametrize("scale, width, match", [
    (1000.0, 1.5, r"longer than 50 km: .*millimetres"),
    (1000.0, 1500.0, r"width of 1500 m is over 50 m.*millimetres"),
    (1e-3, 0.0015, r"shorter than 10 m: .*in km"),
    (1e300, 1.5, r"beyond 1e\+08 m"),
])
def test_error_absurd_scale(tmp_path: Path, scale: float, width: float, match: str) -> None:
    """A 30 m circle given in mm, km or scaled to 1e300 m is refused with the likely unit
    (before any resampling: 1e300 m once meant a 151 GiB allocation)."""
    th = np.linspace(0.0, 2 * math.pi, 200, endpoint=False)
    with pytest.raises(InputError, match=match):
        load_track(_write_xy(tmp_path / "u.csv", 30 * scale * np.cos(th), 30 * scale * np.sin(th),
                             width, width))


def test_error_yaml_mixed_closure(tmp_path: Path) -> None:
    """FSG with the last 8 right cones removed: the left line closes, the right does not."""
    import yaml

    data = yaml.safe_load(FSG.read_text())
    data["cones_right"] = data["cones_right"][:-8]
    path = _write(tmp_path / "m.yaml", yaml.safe_dump(data))
    with pytest.raises(InputError, match=r"'cones_left' closes .* but 'cones_right' does not"):
        load_track(path)


def test_error_yaml_coordinates(tmp_path: Path) -> None:
    """A cone at 1e9 m and a 400-digit integer (OverflowError in float) are input errors."""
    with pytest.raises(InputError, match=r"cones_left\[0\]: \|x\| or \|y\| = 1e\+09 m"):
        load_track(_write(tmp_path / "a.yaml", "cones_left: [[1.0e9, 0]]\ncones_right: [[0, 0]]\n"))
    with pytest.raises(InputError, match=r"cones_left\[0\] = \[1000.*\.\.\. is not a numeric"):
        load_track(_write(tmp_path / "b.yaml", "cones_left: [[1" + "0" * 400 + ", 0]]\n"
                                               "cones_right: [[0, 0]]\n"))


def test_error_yaml_nested_too_deeply(tmp_path: Path) -> None:
    """1 200 nested lists exhaust the YAML composer's recursion (limit 1 000 frames)."""
    with pytest.raises(InputError, match="nested too deeply"):
        load_track(_write(tmp_path / "d.yaml", "cones_left: " + "[" * 1200 + "]" * 1200 + "\n"))


def test_error_files_that_are_no_text(tmp_path: Path, monkeypatch) -> None:
    """A directory, a pipe, a binary file, non-UTF-8 text, a file over the size limit and a
    file the system refuses to open: one InputError each, naming the file."""
    (tmp_path / "dir.csv").mkdir()
    with pytest.raises(InputError, match=r"dir\.csv': is a directory"):
        load_track(tmp_path / "dir.csv")
    os.mkfifo(tmp_path / "pipe.csv")
    with pytest.raises(InputError, match=r"not a regular file"):
        load_track(tmp_path / "pipe.csv")
    (tmp_path / "bin.csv").write_bytes(b"0,0,1,1\n\x00\x01\x02")
    with pytest.raises(InputError, match=r"binary file \(NUL byte at offset 8\)"):
        load_track(tmp_path / "bin.csv")
    (tmp_path / "latin.csv").write_bytes(b"# caf\xe9\n0,0,1,1\n")
    with pytest.raises(InputError, match=r"line 1 is not UTF-8"):
        load_track(tmp_path / "latin.csv")
    monkeypatch.setattr(loaders, "MAX_BYTES", 10)
    with pytest.raises(InputError, match=r"larger than any such file"):
        load_track(_write_circle(tmp_path / "big.csv"))
    monkeypatch.undo()

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(loaders, "open", refuse, raising=False)
    with pytest.raises(InputError, match=r"cannot be read \(Permission denied\)"):
        load_track(_write_circle(tmp_path / "locked.csv"))


def test_self_crossing_against_brute_force() -> None:
    """The grid search finds a crossing exactly when the all-pairs orientation test does, on
    random walks (seeded) with steps of 0.2 to 1 m; closed and open."""
    rng = np.random.default_rng(3)

    def brute(v: np.ndarray, closed: bool) -> bool:
        a = v if closed else v[:-1]
        u = (np.roll(v, -1, axis=0) if closed else v[1:]) - a
        k = len(a)
        i, j = np.triu_indices(k, 2)
        keep = ~(closed & (i == 0) & (j == k - 1))
        i, j = i[keep], j[keep]

        def side(p, d, q):   # z of the cross product d x (q - p)
            return d[:, 0] * (q[:, 1] - p[:, 1]) - d[:, 1] * (q[:, 0] - p[:, 0])
        d1 = side(a[i], u[i], a[j]) * side(a[i], u[i], a[j] + u[j])
        d2 = side(a[j], u[j], a[i]) * side(a[j], u[j], a[i] + u[i])
        return bool(np.any((d1 < 0) & (d2 < 0)))
    seen = set()
    for _ in range(40):
        n = int(rng.integers(5, 40))
        heading = np.cumsum(rng.normal(0, 0.6, n))
        step = rng.uniform(0.2, 1.0, n)
        v = np.column_stack([np.cumsum(step * np.cos(heading)), np.cumsum(step * np.sin(heading))])
        for closed in (False, True):
            expected = brute(v, closed)
            assert (self_crossing(v, closed) is not None) == expected
            seen.add(expected)
    assert seen == {True, False}        # both outcomes exercised


def test_error_yaml_cones_out_of_order(tmp_path: Path) -> None:
    """Cones of one side shuffled (seeded): the midpoints zigzag across the track, their line
    ~35 times the cone lines' length; refused before smoothing tens of km of zigzag."""
    import yaml

    th = np.linspace(0, 2 * np.pi, 40, endpoint=False)
    inner = (18 * np.column_stack([np.cos(th), np.sin(th)])).tolist()
    outer = 22 * np.column_stack([np.cos(th), np.sin(th)])
    outer = outer[np.random.default_rng(1).permutation(40)].tolist()
    path = _write(tmp_path / "z.yaml", yaml.safe_dump({"cones_left": inner, "cones_right": outer}))
    with pytest.raises(InputError, match=r"cone lines do not pair up: the line between them is "
                                         r"\d+ m long against \d+ m of cones"):
        load_track(path, closed=True)


def test_banded_solver_on_a_long_line() -> None:
    """The LDL^T solve of (W + lam D2^T D2) z = W p on 20 000 points: residual <= 1e-9 of the
    right-hand side (round-off of a well-conditioned SPD system, lam = 13.9)."""
    from tracks.smoothing import _banded_solve

    rng = np.random.default_rng(0)
    n, lam = 20_000, 13.9
    p, w = rng.standard_normal((n, 2)), rng.uniform(0.5, 2.0, n)
    z = _banded_solve(lam, p, w)
    d2 = z[:-2] - 2 * z[1:-1] + z[2:]
    penalty = np.zeros_like(z)
    penalty[:-2] += d2
    penalty[1:-1] -= 2 * d2
    penalty[2:] += d2
    assert np.abs(w[:, None] * z + lam * penalty - w[:, None] * p).max() <= 1e-9
