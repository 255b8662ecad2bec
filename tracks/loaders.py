"""Track files -> smoothed :class:`~tracks.reference.ReferenceLine`.

Two formats are read:

``.csv`` centreline
    Columns x, y, w_left, w_right [m] (ISO 8855: w_left is the distance to the limit on the left of
    the driving direction).  A header naming the columns is optional; it may be a comment line, as in
    the TUMFTM race-line files ``# x_m,y_m,w_tr_right_m,w_tr_left_m`` (note: right before left, the
    names decide the order).  Without a header the order is x, y, w_left, w_right.  Fields are
    separated by commas, semicolons or blanks; ``#`` starts a comment.
``.yaml`` / ``.yml`` cone map (fssim format)
    Keys ``cones_left`` and ``cones_right``: lists of ``[x, y]`` [m] in driving order.  Each cone
    line is replaced by a centripetal Catmull-Rom curve through its cones (sampled every 0.5 m: the
    chords of a cone polygon cut a 9 m radius corner by up to 0.3 m); for every sample of either
    side the nearest point of the other side is found, and the midpoints are ordered by the mean of
    the two normalised boundary arc lengths.  After smoothing, each width is the distance from the
    smoothed line to the nearer of the cone polygon and the cone curve (the car's half-width is
    handled elsewhere).  Other keys (``cones_orange_big``, ``starting_pose_front_wing``, ...) are
    ignored; s = 0 is at the midpoint of the first left and first right cone.

Closed circuits are detected when the first and last points are within twice the mean point spacing
(a repeated first point is dropped); for a cone map both cone lines must close.  Every line is
smoothed by :mod:`tracks.smoothing` (1 m resampling, Whittaker smoother with 12 m half-gain
wavelength, deviation bounded to 0.2 m) and the largest distance from the raw centreline points to
the smoothed line is kept in ``ReferenceLine.smoothing_deviation`` (FSG.yaml: 0.20 m; 0.21 m to the
cone-polygon midpoints used by the tests).  Every problem with a file raises one
:class:`ocp.errors.InputError` naming the file, the problem and the fix.

Checks (issue 11), each an InputError saying where (line / cone, or s, x, y) and how to fix it:

- the file: not a regular file (directory, pipe), unreadable, over :data:`MAX_BYTES`, binary (a
  NUL byte), not UTF-8, YAML nested past the parser's recursion;
- the numbers: coordinates beyond :data:`MAX_COORD` (1e8 m, larger than any map projection's
  range; 1e300 m made the 1 m resampling allocate 151 GiB), widths over :data:`MAX_WIDTH`
  (50 m: an FS track is 3-6 m wide, a race circuit 12-20 m; 1 500 m means millimetres);
- the line: shorter than :data:`MIN_LENGTH` (10 m; a line in kilometres) or longer than
  :data:`MAX_LENGTH` (50 km; an FS lap is about 1 km, the Nordschleife 20.8 km: a line in
  millimetres), a cone line longer than :data:`MAX_CONE_LENGTH` (3 km: cone maps are FS tracks,
  and their nearest-point search is quadratic); a centreline CSV turning by more than :data:`MAX_TURN` (60 deg) at one point
  between two steps over :data:`COARSE_STEP` (too coarse: a polygon, not a sampled curve; a 4.5 m
  hairpin at 1 m spacing turns 13 deg per point); a cone map whose one cone line closes and the
  other does not (auto-detection only);
- the smoothed line: it crosses itself (a bow-tie; segment intersection test, O(n) with a grid),
  or the curvilinear coordinates fold: ``1 - n kappa`` (the ratio of the arc length at lateral
  offset ``n`` to the centreline's, Frenet frame, seed thesis §3 / course notes on the spatial
  transformation ``dt/ds = (1 - n kappa) / (v cos xi)``) must stay >= :data:`MIN_FOLD` over the
  whole width ``-w_right <= n <= w_left``.  The car's CG is bounded to ``w - half width`` and its
  body reaches ``w``, so checking the full width covers the car of any width.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path

import numpy as np
import yaml

from ocp.errors import InputError
from tracks.geometry import (catmull_rom, distance_near_index, nearest_on_polyline, self_crossing,
                             vertex_params)
from tracks.reference import ReferenceLine
from tracks.smoothing import SmoothedLine, smooth_centreline

__all__ = ["load_track", "CSV_EXTENSIONS", "YAML_EXTENSIONS"]

CSV_EXTENSIONS = (".csv",)
YAML_EXTENSIONS = (".yaml", ".yml")
MIN_POINTS = 4
DUPLICATE_TOL = 1e-6      # [m] consecutive points closer than this make a zero-length piece
CLOSE_FACTOR = 2.0        # closed if the end gap is <= CLOSE_FACTOR * mean spacing
CONE_DENSIFY = 0.5        # [m] sampling step of the spline through the cones
SEARCH_WINDOW = 25.0      # [m] half window of the raw-to-smoothed distance search
MAX_BYTES = 50_000_000    # a 50 km line at 0.1 m spacing is ~20 MB of CSV
MAX_COORD = 1e8           # [m] |x|, |y| beyond any map projection (UTM northing < 1e7 m)
MAX_WIDTH = 50.0          # [m] track width either side; FS 3-6 m, race circuits 12-20 m in total
MIN_LENGTH = 10.0         # [m] shortest line (the FS acceleration run alone is 75 m)
MAX_LENGTH = 50_000.0     # [m] longest line (the Nordschleife is 20.8 km)
MAX_CONE_LENGTH = 3_000.0  # [m] longest cone line: an FS lap is <= ~1.5 km, and the cone
#                           reader's nearest-point search is O(n^2) in the 0.5 m samples
MAX_TURN = np.radians(60.0)   # [rad] largest change of direction at one centreline point
COARSE_STEP = 0.5         # [m] steps shorter than this are measurement noise, not coarseness
MIN_FOLD = 0.1            # [-] smallest 1 - n kappa over the width (inner limit radius >= 10 %)
_SPLIT = re.compile(r"[,;\s]+")
_COLUMNS = ("x", "y", "w_left", "w_right")


def _fail(path: Path, problem: str) -> InputError:
    """InputError naming the file, the problem and (in ``problem``) the fix."""
    return InputError(f"track file '{path}': {problem}")


def read_text_file(path: Path, where: str, hint: str, max_bytes: int | None = None) -> str:
    """The text of a UTF-8 input file (a BOM dropped); InputError ``where: ...`` otherwise.

    Refused: a missing path, a directory, a pipe or device (reading would block), a path the
    system refuses (too long, a NUL character, no permission), a file over ``max_bytes``
    (default :data:`MAX_BYTES`), a binary file (a NUL byte) and text that is not UTF-8.
    ``hint`` says what the file should be.
    """
    max_bytes = MAX_BYTES if max_bytes is None else max_bytes
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise InputError(f"{where}: file not found; check the path (relative paths start from "
                         f"the working directory {Path.cwd()})") from None
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InputError(f"{where}: cannot be opened ({reason}); give the path of {hint}") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{where}: is a directory; give the path of {hint}")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{where}: not a regular file (a pipe, socket or device); give {hint}")
    if info.st_size > max_bytes:
        raise InputError(f"{where}: {info.st_size / 1e6:.0f} MB is larger than any such file "
                         f"(limit {max_bytes / 1e6:g} MB); give {hint}")
    try:
        with open(path, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except OSError as exc:
        raise InputError(f"{where}: cannot be read ({exc.strerror or exc}); check its "
                         "permissions") from None
    if b"\0" in data:
        raise InputError(f"{where}: is a binary file (NUL byte at offset {data.index(0)}); "
                         f"give {hint}")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputError(f"{where}: line {line} is not UTF-8 text (byte {exc.start}); save the "
                         "file as UTF-8") from None


# ---------------------------------------------------------------------------------------- CSV
def _column_of(name: str) -> str | None:
    """Map a header name to x / y / w_left / w_right (None if not recognised)."""
    key = name.strip().lower()
    if "left" in key:
        return "w_left"
    if "right" in key:
        return "w_right"
    if re.fullmatch(r"x(_m)?", key):
        return "x"
    if re.fullmatch(r"y(_m)?", key):
        return "y"
    return None


def _header_order(tokens: list[str]) -> list[int] | None:
    """Column indices of x, y, w_left, w_right named by a header, or None if incomplete."""
    found = {}
    for index, token in enumerate(tokens):
        column = _column_of(token)
        if column is not None and column not in found:
            found[column] = index
    return [found[c] for c in _COLUMNS] if len(found) == 4 else None


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _csv_rows(path: Path, text: str) -> tuple[list[int], list[list[str]], list[int] | None]:
    """Line numbers and tokens of the data rows, and the column order from a header (or None)."""
    order, numbers, rows = None, [], []
    for number, raw in enumerate(text.splitlines(), start=1):
        body, _, comment = raw.partition("#")
        tokens = [t for t in _SPLIT.split(body.strip()) if t]
        if not tokens:
            named = _header_order([t for t in _SPLIT.split(comment.strip()) if t])
            order = named if (order is None and not rows and named) else order
            continue
        if not rows and order is None and not all(_is_number(t) for t in tokens):
            order = _header_order(tokens)
            if order is None:
                raise _fail(path, f"line {number}: header {raw.strip()!r} does not name the columns "
                                  "x, y, w_left, w_right; use e.g. 'x,y,w_left,w_right' or the TUMFTM "
                                  "'# x_m,y_m,w_tr_right_m,w_tr_left_m', or no header (order x,y,w_left,w_right)")
            continue
        numbers.append(number)
        rows.append(tokens)
    return numbers, rows, order


def _csv_values(path: Path, numbers: list[int], rows: list[list[str]],
                order: list[int] | None) -> np.ndarray:
    """``(n, 4)`` array x, y, w_left, w_right from the tokens (InputError names the line)."""
    width = len(rows[0]) if rows else 4
    order = order if order is not None else [0, 1, 2, 3]
    values = np.empty((len(rows), 4))
    for i, (number, tokens) in enumerate(zip(numbers, rows)):
        if len(tokens) != width or len(tokens) <= max(order):
            raise _fail(path, f"line {number}: {len(tokens)} fields, expected {max(width, max(order) + 1)} "
                              "(x, y, w_left, w_right); fix or remove the line")
        try:
            values[i] = [float(tokens[j]) for j in order]
        except ValueError:
            raise _fail(path, f"line {number}: non-numeric entry in {','.join(tokens)!r}; "
                              "every field must be a number in metres") from None
        if not np.all(np.isfinite(values[i])):
            raise _fail(path, f"line {number}: entry is not a finite number; give every value in metres")
        if np.max(np.abs(values[i, :2])) > MAX_COORD:
            raise _fail(path, f"line {number}: |x| or |y| = {np.max(np.abs(values[i, :2])):.3g} m is "
                              f"beyond {MAX_COORD:g} m; give coordinates in metres (subtract a "
                              "local origin)")
        if max(values[i, 2], values[i, 3]) > MAX_WIDTH:
            raise _fail(path, f"line {number}: a track width of {max(values[i, 2], values[i, 3]):.4g} m "
                              f"is over {MAX_WIDTH:g} m, wider than any track; give widths in "
                              "metres (likely the file is in millimetres)")
        if values[i, 2] <= 0.0 or values[i, 3] <= 0.0:
            raise _fail(path, f"line {number}: track widths must be > 0 (w_left = {values[i, 2]:g} m, "
                              f"w_right = {values[i, 3]:g} m); give the distances from the centreline "
                              "to the left and right track limits")
    return values


def _read_csv(path: Path) -> tuple[np.ndarray, list[str]]:
    """Raw centreline ``(n, 4)`` (x, y, w_left, w_right) and a label of every point for messages."""
    text = read_text_file(path, f"track file '{path}'", "a .csv centreline x, y, w_left, w_right")
    numbers, rows, order = _csv_rows(path, text)
    values = _csv_values(path, numbers, rows, order)
    return values, [f"line {n}" for n in numbers]


# ---------------------------------------------------------------------------------------- YAML
def _read_yaml_document(path: Path) -> dict:
    """Parsed YAML mapping with the two cone lists (InputError on syntax or missing keys)."""
    text = read_text_file(path, f"track file '{path}'", "a .yaml cone map (cones_left, cones_right)")
    try:
        data = yaml.safe_load(text)
    except RecursionError:
        raise _fail(path, "YAML nested too deeply to read; a cone map is two flat lists "
                          "'cones_left', 'cones_right' of [x, y]") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        raise _fail(path, f"not valid YAML{where} ({getattr(exc, 'problem', exc)}); fix the syntax") from None
    missing = [k for k in ("cones_left", "cones_right") if not isinstance(data, dict) or k not in data]
    if missing:
        raise _fail(path, f"missing key(s) {', '.join(missing)}: an fssim cone map needs 'cones_left' and "
                          "'cones_right', lists of [x, y] in metres in driving order")
    return data


def _short(value: object, limit: int = 60) -> str:
    """``repr`` of a value cut to ``limit`` characters for messages."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _cone_array(path: Path, data: dict, key: str) -> np.ndarray:
    """``(n, 2)`` cone positions of one list (InputError names the entry)."""
    cones = data[key]
    if not isinstance(cones, list):
        raise _fail(path, f"'{key}' must be a list of [x, y] positions in metres, got {type(cones).__name__}")
    out = np.empty((len(cones), 2))
    for i, cone in enumerate(cones):
        try:
            out[i] = [float(cone[0]), float(cone[1])]
        except (TypeError, ValueError, IndexError, KeyError, OverflowError):
            raise _fail(path, f"{key}[{i}] = {_short(cone)} is not a numeric [x, y] pair; give each "
                              "cone as [x, y] in metres") from None
        if not np.all(np.isfinite(out[i])):
            raise _fail(path, f"{key}[{i}] = {_short(cone)} is not finite; give each cone as [x, y] "
                              "in metres")
        if np.max(np.abs(out[i])) > MAX_COORD:
            raise _fail(path, f"{key}[{i}]: |x| or |y| = {np.max(np.abs(out[i])):.3g} m is beyond "
                              f"{MAX_COORD:g} m; give cone positions in metres (subtract a local origin)")
    return out


def _cone_centreline(left: np.ndarray, right: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Ordered midpoints between the two (spline-interpolated) cone lines and their half distance."""
    curve_l, curve_r = catmull_rom(left, closed, CONE_DENSIFY), catmull_rom(right, closed, CONE_DENSIFY)
    tl, tr = vertex_params(curve_l, closed), vertex_params(curve_r, closed)
    _, foot_r, t_on_r = nearest_on_polyline(curve_l, curve_r, closed)
    _, foot_l, t_on_l = nearest_on_polyline(curve_r, curve_l, closed)
    side_l, side_r = np.vstack([curve_l, foot_l]), np.vstack([foot_r, curve_r])
    u = np.concatenate([tl[:-1] if closed else tl, t_on_l]) / tl[-1]
    v = np.concatenate([t_on_r, tr[:-1] if closed else tr]) / tr[-1]
    if closed:
        v = u + np.mod(v - u + 0.5, 1.0) - 0.5
        key = np.mod(0.5 * (u + v), 1.0)
    else:
        key = 0.5 * (u + v)
    order = np.argsort(key, kind="stable")
    mid, half = 0.5 * (side_l + side_r)[order], 0.5 * np.hypot(*(side_l - side_r)[order].T)
    keep = np.concatenate(([True], np.hypot(*np.diff(mid, axis=0).T) > 1e-3))
    return mid[keep], half[keep]


# ---------------------------------------------------------------------------------------- checks
def _drop_closing_point(points: np.ndarray) -> tuple[np.ndarray, bool]:
    """Remove a repeated first point at the end; return the points and whether one was removed."""
    if points.shape[0] > 1 and np.hypot(*(points[-1, :2] - points[0, :2])) < DUPLICATE_TOL:
        return points[:-1], True
    return points, False


def _check_points(path: Path, points: np.ndarray, labels: list[str], what: str) -> None:
    """InputError for fewer than MIN_POINTS points or consecutive duplicates."""
    if points.shape[0] < MIN_POINTS:
        raise _fail(path, f"{what}: {points.shape[0]} distinct point(s), need at least {MIN_POINTS} "
                          "to define a line with curvature")
    step = np.hypot(*np.diff(points[:, :2], axis=0).T)
    bad = np.flatnonzero(step < DUPLICATE_TOL)
    if bad.size:
        i = int(bad[0])
        raise _fail(path, f"{what}: {labels[i]} and {labels[i + 1]} are the same point "
                          f"({points[i, 0]:g}, {points[i, 1]:g}), a zero-length piece; remove the duplicate")


def _is_closed(points: np.ndarray, repeated: bool, closed: bool | None) -> bool:
    """Closed if asked, or (auto) if the end gap is within CLOSE_FACTOR mean spacings."""
    if closed is not None:
        return bool(closed)
    if points.shape[0] < MIN_POINTS:
        return False   # too few points: reported by _check_points
    if repeated:
        return True
    steps = np.hypot(*np.diff(points[:, :2], axis=0).T)
    return bool(np.hypot(*(points[-1, :2] - points[0, :2])) <= CLOSE_FACTOR * steps.mean())


def _check_length(path: Path, points: np.ndarray, closed: bool, what: str) -> None:
    """InputError for a line shorter than MIN_LENGTH or longer than MAX_LENGTH (a unit slip)."""
    length = float(vertex_params(points[:, :2], closed)[-1])
    if length < MIN_LENGTH:
        raise _fail(path, f"{what} is {length:.3g} m long, shorter than {MIN_LENGTH:g} m: too short "
                          "for a track; give coordinates in metres (likely the file is in km) or "
                          "the whole line")
    if length > MAX_LENGTH:
        raise _fail(path, f"{what} is {length:.4g} m long, longer than {MAX_LENGTH / 1e3:g} km: give "
                          "coordinates in metres (likely the file is in millimetres)")
    if what.startswith("cones_") and length > MAX_CONE_LENGTH:
        raise _fail(path, f"{what} is {length:.4g} m long, longer than {MAX_CONE_LENGTH / 1e3:g} km "
                          "(an FS track is about 1 km): give coordinates in metres, or give a long "
                          "track as a .csv centreline")


def _check_turns(path: Path, points: np.ndarray, labels: list[str], closed: bool) -> None:
    """InputError where the centreline turns by more than MAX_TURN at one point (too coarse)."""
    xy = np.vstack([points[-1:, :2], points[:, :2], points[:1, :2]]) if closed else points[:, :2]
    step = np.diff(xy, axis=0)
    length = np.hypot(*step.T)
    turn = np.abs(np.angle(np.exp(1j * (np.arctan2(step[1:, 1], step[1:, 0])
                                        - np.arctan2(step[:-1, 1], step[:-1, 0])))))
    bad = np.flatnonzero((turn > MAX_TURN) & (length[1:] > COARSE_STEP) & (length[:-1] > COARSE_STEP))
    if bad.size:
        i = int(bad[0]) if closed else int(bad[0]) + 1      # index of the vertex
        raise _fail(path, f"centreline too coarse at {labels[i]} (x = {points[i, 0]:.6g} m, y = "
                          f"{points[i, 1]:.6g} m): it turns by {np.degrees(turn[bad[0]]):.0f} deg at one "
                          f"point (at most {np.degrees(MAX_TURN):.0f}); give points along the curve, "
                          "about 1 m apart in corners")


def _prepare(path: Path, points: np.ndarray, labels: list[str], what: str,
             closed: bool | None) -> tuple[np.ndarray, bool]:
    """Validated points (closing repeat removed when closed) and the closed flag."""
    trimmed, repeated = _drop_closing_point(points)
    is_closed = _is_closed(trimmed, repeated, closed)
    points = trimmed if (repeated and is_closed) else points
    _check_points(path, points, labels, what)
    _check_length(path, points, is_closed, what)
    return points, is_closed


def _check_pairing(path: Path, mid: np.ndarray, left: np.ndarray, right: np.ndarray,
                   closed: bool) -> None:
    """InputError if the midpoints between the cone lines zigzag: their line is more than twice
    as long as the longer cone line (the sides do not pair up: cones out of order)."""
    longest = max(vertex_params(c, closed)[-1] for c in (left, right))
    length = float(vertex_params(mid, closed)[-1])
    if length > 2.0 * longest + 20.0:
        raise _fail(path, f"the cone lines do not pair up: the line between them is {length:.0f} m "
                          f"long against {longest:.0f} m of cones (cones out of driving order); list "
                          "each side's cones in driving order")


def _check_mixed_closure(path: Path, sides: list, flags: list[bool]) -> None:
    """InputError when one cone line closes (auto-detected) and the other does not."""
    if all(flags) or not any(flags):
        return
    gaps = {key: float(np.hypot(*(cones[-1] - cones[0]))) for key, cones, _ in sides}
    shut = [key for (key, _, _), flag in zip(sides, flags) if flag]
    other = [key for (key, _, _), flag in zip(sides, flags) if not flag]
    raise _fail(path, f"'{shut[0]}' closes (first and last cone {gaps[shut[0]]:.2f} m apart) but "
                      f"'{other[0]}' does not ({gaps[other[0]]:.2f} m apart): a track is a closed "
                      "circuit or an open line; add or remove the closing cones of one side")


def _where(line: SmoothedLine, i: int) -> str:
    """``s = .. m (x = .., y = ..)`` of node ``i`` for messages."""
    return f"s = {line.s[i]:.1f} m (x = {line.x[i]:.6g} m, y = {line.y[i]:.6g} m)"


def _check_crossing(path: Path, line: SmoothedLine, closed: bool) -> None:
    """InputError if the smoothed line crosses itself (a bow-tie)."""
    hit = self_crossing(np.column_stack([line.x, line.y]), closed)
    if hit is not None:
        i, j = hit
        raise _fail(path, f"the line crosses itself: near {_where(line, i)} and again near "
                          f"s = {line.s[j % line.s.size]:.1f} m; a track may not cross itself (a figure "
                          "of eight is two lines): check the point order")


def _check_fold(path: Path, ref: ReferenceLine) -> None:
    """InputError where 1 - n kappa < MIN_FOLD over the width (the coordinates fold)."""
    factor, i = ref.fold_factor()
    if factor >= MIN_FOLD:
        return
    side, width = ("left", ref.w_left[i]) if ref.kappa[i] > 0 else ("right", ref.w_right[i])
    raise _fail(path, f"the line curves too tightly for its width at s = {ref.s[i]:.1f} m (x = "
                      f"{ref.x[i]:.6g} m, y = {ref.y[i]:.6g} m): radius {1 / abs(ref.kappa[i]):.3g} m "
                      f"with the {side} limit {width:.3g} m away on the inside, so 1 - n kappa = "
                      f"{factor:.2f} (must be >= {MIN_FOLD:g}: the curvilinear coordinates fold); "
                      "put the centreline nearer the middle of the track there, give more points "
                      "along the corner, or narrow the width")


# ---------------------------------------------------------------------------------------- assembly
def _deviation(raw: np.ndarray, line: SmoothedLine, closed: bool) -> float:
    """[m] largest distance from the raw centreline points to the smoothed polyline."""
    t_all = vertex_params(raw, closed)
    t_raw = t_all[:raw.shape[0]]
    h = line.length / line.s.size if closed else line.length / max(1, line.s.size - 1)
    guess = np.rint(t_raw / t_all[-1] * line.length / h).astype(int)
    window = int(np.ceil(SEARCH_WINDOW / h))
    nodes = np.column_stack([line.x, line.y])
    return float(distance_near_index(raw, guess, nodes, closed, window).max())


def _side_distance(path: Path, line: SmoothedLine, cones: np.ndarray, closed: bool,
                   sign: float, key: str) -> np.ndarray:
    """Distance from the smoothed nodes to one cone line: the nearer of its polygon and its spline.

    Raises InputError if the cone line lies on the wrong side of the driving direction.
    """
    nodes = np.column_stack([line.x, line.y])
    dist, foot, _ = nearest_on_polyline(nodes, cones, closed)
    lateral = -(foot[:, 0] - line.x) * np.sin(line.psi) + (foot[:, 1] - line.y) * np.cos(line.psi)
    if np.median(sign * lateral) <= 0.0:
        raise _fail(path, f"'{key}' lie on the wrong side of the driving direction given by the list "
                          "order; swap cones_left and cones_right, or list the cones in driving order")
    spline_dist, _, _ = nearest_on_polyline(nodes, catmull_rom(cones, closed, CONE_DENSIFY), closed)
    return np.minimum(dist, spline_dist)


def _boundary_widths(path: Path, line: SmoothedLine, left: np.ndarray, right: np.ndarray,
                     closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Widths left / right of the smoothed nodes from the cone lines (InputError if touching)."""
    w_left = _side_distance(path, line, left, closed, 1.0, "cones_left")
    w_right = _side_distance(path, line, right, closed, -1.0, "cones_right")
    if min(w_left.min(), w_right.min()) <= 0.0:
        raise _fail(path, "the smoothed centreline touches a cone line; check the cone positions")
    return w_left, w_right


def _check_widths(path: Path, line: SmoothedLine) -> None:
    """InputError if the smoothing moved the line outside the track (non-positive width)."""
    bad = np.flatnonzero((line.w_left <= 0.0) | (line.w_right <= 0.0))
    if bad.size:
        raise _fail(path, f"after curvature smoothing the centreline leaves the track near s = "
                          f"{line.s[bad[0]]:.1f} m (widths too small for the centreline's noise); "
                          "check the points there or give wider limits")


def _reference(path: Path, name: str, line: SmoothedLine, closed: bool, w_left: np.ndarray,
               w_right: np.ndarray, deviation: float) -> ReferenceLine:
    """The ReferenceLine, refused where its curvilinear coordinates fold."""
    ref = ReferenceLine(name, line.s, line.x, line.y, line.psi, line.kappa, w_left, w_right,
                        closed, line.length, smoothing_deviation=deviation)
    _check_fold(path, ref)
    return ref


def _load_csv(path: Path, closed: bool | None, name: str) -> ReferenceLine:
    values, labels = _read_csv(path)
    values, is_closed = _prepare(path, values, labels, "centreline", closed)
    _check_turns(path, values, labels, is_closed)
    line = smooth_centreline(*values.T, closed=is_closed)
    _check_crossing(path, line, is_closed)
    _check_widths(path, line)
    return _reference(path, name, line, is_closed, line.w_left, line.w_right,
                      _deviation(values[:, :2], line, is_closed))


def _load_yaml(path: Path, closed: bool | None, name: str) -> ReferenceLine:
    data = _read_yaml_document(path)
    sides = []
    for key in ("cones_left", "cones_right"):
        cones = _cone_array(path, data, key)
        sides.append((key, cones, [f"{key}[{i}]" for i in range(cones.shape[0])]))
    if closed is None:   # auto-detect on both cone lines
        flags = [_prepare(path, cones, labels, key, None)[1] for key, cones, labels in sides]
        _check_mixed_closure(path, sides, flags)
        closed = all(flags)
    (left, _), (right, _) = (_prepare(path, c, lab, k, closed) for k, c, lab in sides)
    mid, half = _cone_centreline(left, right, closed)
    _check_pairing(path, mid, left, right, closed)
    line = smooth_centreline(mid[:, 0], mid[:, 1], half, half, closed=closed)
    _check_crossing(path, line, closed)
    w_left, w_right = _boundary_widths(path, line, left, right, closed)
    return _reference(path, name, line, closed, w_left, w_right, _deviation(mid, line, closed))


def load_track(path: str | Path, closed: bool | None = None, name: str | None = None) -> ReferenceLine:
    """Read a track file and return its smoothed reference line.

    Parameters
    ----------
    path : str or pathlib.Path
        ``.csv`` centreline (x, y, w_left, w_right [m]) or ``.yaml``/``.yml`` fssim cone map
        (``cones_left``, ``cones_right``); see the module notes for the formats.
    closed : bool, optional
        Closed circuit?  None (default): detected, closed when the first and last points are
        within twice the mean spacing.
    name : str, optional
        Name of the line; default the file stem.

    Returns
    -------
    ReferenceLine
        Node line at about 1 m spacing with smoothed heading and curvature, widths > 0 and
        ``smoothing_deviation`` = largest distance [m] of the raw centreline points to the line.

    Raises
    ------
    InputError
        Missing file, unknown extension, unreadable content, fewer than 4 points, non-numeric
        entries, non-positive widths, missing YAML keys, duplicate consecutive points, and every
        check listed in the module notes (scale, length, coarseness, mixed closure, crossing,
        folding coordinates).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    label = name if name is not None else path.stem
    if suffix in CSV_EXTENSIONS:
        return _load_csv(path, closed, label)
    if suffix in YAML_EXTENSIONS:
        return _load_yaml(path, closed, label)
    raise _fail(path, f"unknown extension '{path.suffix}': use .csv (centreline x, y, w_left, w_right) "
                      "or .yaml/.yml (fssim cone lists cones_left, cones_right)")
