"""Formula Student events as reference lines with timed segments.

Geometry from the FSAE Rules 2024 (section D, summarised in ``fs-events.md``):

* :func:`skidpad` -- D.10 skid-pad: figure of eight, centre-line radius 9.125 m, 3.0 m lanes;
  entry, two right laps, two left laps, exit; the score is the mean of the second (timed) laps
  (D.10.2.3, D.10.4.1).
* :func:`acceleration` -- D.9 acceleration: 75 m straight, at least 4.9 m wide, standing start with
  the front of the car 0.30 m behind the start line (D.9.1, D.9.2.3).
* :func:`get_event` -- either of the above by name, or a track file (:func:`tracks.loaders.load_track`).

Frame: ISO 8855 (x forward, y left), curvature positive turning left.
"""

from __future__ import annotations

import inspect
import math
import numbers
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ocp.errors import InputError
from tracks.loaders import CSV_EXTENSIONS, YAML_EXTENSIONS, load_track
from tracks.reference import ReferenceLine, Segment

__all__ = ["TimedSegment", "Event", "skidpad", "acceleration", "get_event",
           "SKIDPAD_INNER_DIAMETER", "SKIDPAD_LANE_WIDTH", "SKIDPAD_RADIUS",
           "ACCEL_LENGTH", "ACCEL_STAGING", "ACCEL_WIDTH"]

SKIDPAD_INNER_DIAMETER = 15.25   # [m] D.10.1.1 inner circles
SKIDPAD_LANE_WIDTH = 3.0         # [m] D.10.1.1 driving path between inner and outer circles
SKIDPAD_RADIUS = SKIDPAD_INNER_DIAMETER / 2 + SKIDPAD_LANE_WIDTH / 2   # [m] centre line, 9.125
SKIDPAD_ENTRY_WIDTH = 3.0        # [m] D.10.1.3 entry and exit path width
ACCEL_LENGTH = 75.0              # [m] D.9.1 start line to finish line
ACCEL_STAGING = 0.30             # [m] D.9.2.3 front of the car behind the start line
ACCEL_WIDTH = 4.9                # [m] D.9.1 minimum track width

_SCORES = ("mean", "sum")
_STARTS = ("standing", "periodic", "flying")


@dataclass(frozen=True)
class TimedSegment:
    """A stretch of the reference line whose time counts for the score.

    Parameters
    ----------
    name : str
        Label, e.g. ``'right lap'``.
    s_start, s_end : float
        [m] arc length where timing starts / stops, ``s_start < s_end``.
    """

    name: str
    s_start: float
    s_end: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.s_start) and math.isfinite(self.s_end) and self.s_start < self.s_end):
            raise InputError(f"timed segment {self.name!r}: need finite s_start < s_end, got "
                             f"[{self.s_start}, {self.s_end}] m")

    @property
    def length(self) -> float:
        """[m] length of the timed stretch."""
        return self.s_end - self.s_start


@dataclass(frozen=True, eq=False)
class Event:
    """A manoeuvre to solve: a reference line, what is timed, how it is scored and started.

    Parameters
    ----------
    name : str
        Event name (``'skidpad'``, ``'acceleration'`` or a track file stem).
    line : ReferenceLine
        The line the car follows (lateral offset ``n`` within its widths).
    timed : tuple of TimedSegment
        Stretches whose times make the score, within ``[0, line.length]``.
    score : str
        ``'mean'`` of the timed segments' times (skid-pad, D.10.4.1) or their ``'sum'``.
    start : str
        ``'standing'`` (v = 0 at s = 0), ``'periodic'`` (closed lap: end state = start state) or
        ``'flying'`` (given ``v_start``).
    breakpoints : tuple of float
        [m] interior s values where the curvature jumps or timing starts/stops; the mesh puts
        interval boundaries there.
    description : str
        One line for the user, citing the rule.
    v_start : float or None
        [m/s] initial speed of a ``'flying'`` start (None otherwise).
    mirror : tuple or None
        ``(segment_a, segment_b, run_up)``: two timed segments that are mirror images of each
        other (y -> -y), each preceded by a run-up of ``run_up`` [m] that is also mirrored (the
        skid-pad's right and left laps, each after an untimed lap on the same circle).
    mesh_grading : float
        Exponent ``q`` of the mesh's node density, proportional to ``v(s)^-q`` with ``v`` a
        nominal car's point-mass speed on the line (``mintime.events.run.mesh_density``): 0 spaces
        the
        nodes evenly in ``s``, 1 evenly in time.  Track files use :data:`TRACK_MESH_GRADING`;
        the skid-pad (nearly constant speed) and the acceleration (graded at its start) 0.
    """

    name: str
    line: ReferenceLine
    timed: tuple[TimedSegment, ...]
    score: str
    start: str
    breakpoints: tuple[float, ...]
    description: str
    v_start: float | None = None
    mirror: tuple[str, str, float] | None = None
    mesh_grading: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "timed", tuple(self.timed))
        object.__setattr__(self, "breakpoints", tuple(float(b) for b in self.breakpoints))
        where = f"event {self.name!r}"
        if self.score not in _SCORES:
            raise InputError(f"{where}: score {self.score!r} unknown; use one of {', '.join(_SCORES)}")
        if self.start not in _STARTS:
            raise InputError(f"{where}: start {self.start!r} unknown; use one of {', '.join(_STARTS)}")
        if not self.timed:
            raise InputError(f"{where}: needs at least one timed segment")
        self._check_ranges(where)
        if (self.start == "flying") != (self.v_start is not None):
            raise InputError(f"{where}: give v_start (m/s) exactly when start is 'flying' "
                             f"(start {self.start!r}, v_start {self.v_start})")
        if self.mirror is not None:
            self._check_mirror(where)
        if not 0.0 <= self.mesh_grading <= 1.0:
            raise InputError(f"{where}: mesh_grading {self.mesh_grading!r} must lie in [0, 1] "
                             "(0: nodes even in distance, 1: even in time)")

    def timed_mask(self, s) -> np.ndarray:
        """Whether each distance ``s`` [m] lies in a timed segment (ends included)."""
        s = np.asarray(s, float)
        return np.any([(s >= seg.s_start) & (s <= seg.s_end) for seg in self.timed], axis=0)

    def _check_mirror(self, where: str) -> None:
        """Mirror segments must be timed, of equal length, with their run-ups on the line."""
        a, b, run_up = self.mirror
        seg = {s.name: s for s in self.timed}
        if a not in seg or b not in seg or a == b:
            raise InputError(f"{where}: mirror names {a!r} and {b!r} must be two different timed "
                             f"segments ({', '.join(seg)})")
        la, lb = (seg[k].s_end - seg[k].s_start for k in (a, b))
        if abs(la - lb) > 1e-9 * max(la, lb) or not 0.0 <= run_up <= min(seg[a].s_start,
                                                                           seg[b].s_start):
            raise InputError(f"{where}: mirror segments need equal lengths ({la:g}, {lb:g} m) "
                             f"and a run-up of 0 m up to their start ({run_up:g} m given)")

    def _check_ranges(self, where: str) -> None:
        """Timed segments and breakpoints must lie on the line."""
        tol = 1e-9 * max(1.0, self.line.length)
        for seg in self.timed:
            if seg.s_start < -tol or seg.s_end > self.line.length + tol:
                raise InputError(f"{where}: timed segment {seg.name!r} [{seg.s_start}, {seg.s_end}] m "
                                 f"is outside the line [0, {self.line.length}] m")
        if any(not 0.0 < b < self.line.length for b in self.breakpoints):
            raise InputError(f"{where}: breakpoints {self.breakpoints} must lie strictly inside "
                             f"(0, {self.line.length}) m")

    @property
    def timed_length(self) -> float:
        """[m] total length of the timed segments."""
        return sum(seg.length for seg in self.timed)


# ------------------------------------------------------------------------------------ skid-pad
def _check_positive(event: str, **values: float) -> None:
    """InputError unless every value is a finite number > 0."""
    for key, value in values.items():
        if not (isinstance(value, numbers.Real) and math.isfinite(value) and value > 0):
            raise InputError(f"{event}: {key} = {value!r} must be a number > 0 (metres)")


def _skidpad_segments(entry_length: float, exit_length: float) -> list[Segment]:
    """Entry, two right laps, two left laps, exit (D.10.2.3)."""
    r, half = SKIDPAD_RADIUS, SKIDPAD_LANE_WIDTH / 2
    lap = 2.0 * math.pi * r
    entry = SKIDPAD_ENTRY_WIDTH / 2
    return [Segment(entry_length, 0.0, entry, entry, "entry"),
            Segment(lap, -1.0 / r, half, half, "right lap 1"),
            Segment(lap, -1.0 / r, half, half, "right lap 2 (timed)"),
            Segment(lap, 1.0 / r, half, half, "left lap 1"),
            Segment(lap, 1.0 / r, half, half, "left lap 2 (timed)"),
            Segment(exit_length, 0.0, entry, entry, "exit")]


def skidpad(entry_length: float = 15.0, exit_length: float = 15.0) -> Event:
    """FSAE skid-pad (D.10) along the centre line of the lanes.

    The crossing point of the figure of eight (on the start/stop line between the circle centres,
    D.10.1.3) is at the origin with heading +x.  The car starts standing at ``(-entry_length, 0)``,
    drives the entry straight, two laps of the right circle (clockwise, ``kappa = -1/R``, centre
    ``(0, -R)``), two laps of the left circle (``kappa = +1/R``, centre ``(0, +R)``) and the exit
    straight along +x (D.10.2.3).  R = 15.25/2 + 3.0/2 = 9.125 m (D.10.1.1: inner circles 15.25 m
    diameter, 3.0 m driving path), so the inner limit has radius 7.625 m; lanes and the entry/exit
    paths are 3.0 m wide (D.10.1.1, D.10.1.3): 1.5 m either side of the line.

    Parameters
    ----------
    entry_length, exit_length : float
        [m] length of the entry and exit straights (> 0).

    Returns
    -------
    Event
        Timed: ``'right lap'`` = [Le + 2 pi R, Le + 4 pi R] and ``'left lap'`` = [Le + 6 pi R,
        Le + 8 pi R], score ``'mean'`` (D.10.4.1), standing start, breakpoints at the curvature
        jumps and lap boundaries Le + k 2 pi R, k = 0..4.
    """
    _check_positive("skidpad", entry_length=entry_length, exit_length=exit_length)
    segments = _skidpad_segments(float(entry_length), float(exit_length))
    line = ReferenceLine.from_segments("skidpad", segments, x0=-float(entry_length))
    lap, le = 2.0 * math.pi * SKIDPAD_RADIUS, float(entry_length)
    timed = (TimedSegment("right lap", le + lap, le + 2 * lap),
             TimedSegment("left lap", le + 3 * lap, le + 4 * lap))
    return Event("skidpad", line, timed, "mean", "standing",
                 tuple(le + k * lap for k in range(5)),
                 f"FSAE D.10 skid-pad: R = {SKIDPAD_RADIUS} m centre line, 2 right + 2 left laps, "
                 "score = mean of the second right and second left lap",
                 mirror=("right lap", "left lap", lap))


# ------------------------------------------------------------------------------- acceleration
def acceleration(length: float = ACCEL_LENGTH, staging: float = ACCEL_STAGING) -> Event:
    """FSAE acceleration (D.9): a straight along +x from a standing start.

    s = 0 is where the front of the car stands, ``staging`` = 0.30 m behind the start line
    (D.9.2.3); timing runs from the start line to the finish line ``length`` = 75 m further
    (D.9.1), where the line ends.  Width 4.9 m, the minimum of D.9.1: 2.45 m either side.

    Parameters
    ----------
    length : float
        [m] start line to finish line (> 0).
    staging : float
        [m] distance of the car's front behind the start line (> 0).

    Returns
    -------
    Event
        Timed ``'run'`` = [staging, staging + length], score ``'sum'``, standing start,
        breakpoint at the start line (s = staging).
    """
    _check_positive("acceleration", length=length, staging=staging)
    half = ACCEL_WIDTH / 2
    total = float(staging) + float(length)
    line = ReferenceLine.from_segments("acceleration", [Segment(total, 0.0, half, half, "straight")])
    return Event("acceleration", line, (TimedSegment("run", float(staging), total),), "sum",
                 "standing", (float(staging),),
                 f"FSAE D.9 acceleration: {length:g} m from the start line, standing start "
                 f"{staging:g} m behind it")


# ----------------------------------------------------------------------------- track files
# Mesh grading of track files: node density ~ v^-1/2, between even in distance and even in time.
# On FSG the lap time over 15 meshes of 80-308 intervals spread 0.132 % with even nodes, 0.040 %
# with these, 0.099 % with nodes even in time (q = 1) (bench/bench_mesh.py, degree 2,
# 2026-12-23): the slow corners, where most of the lap's time is spent and the inputs change
# fastest, get up to twice the nodes of the straights.
TRACK_MESH_GRADING = 0.5


def track_event(path: str | Path, closed: bool | None = None, name: str | None = None) -> Event:
    """Event of a track file: the whole line timed, score 'sum', periodic when closed.

    Parameters
    ----------
    path, closed, name
        As :func:`tracks.loaders.load_track`.
    """
    line = load_track(path, closed=closed, name=name)
    start = "periodic" if line.closed else "standing"
    kind = "closed lap" if line.closed else "open line"
    return Event(line.name, line, (TimedSegment("lap" if line.closed else "run", 0.0, line.length),),
                 "sum", start, (), f"track file {Path(path).name}: {kind} of {line.length:.1f} m",
                 mesh_grading=TRACK_MESH_GRADING)


_EVENTS: dict[str, Callable[..., Event]] = {
    "skidpad": skidpad, "skid-pad": skidpad, "skid_pad": skidpad,
    "acceleration": acceleration, "accel": acceleration,
}


def _call(builder: Callable[..., Event], label: str, options: dict) -> Event:
    """Call an event builder, turning unknown options into one InputError."""
    allowed = list(inspect.signature(builder).parameters)
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        raise InputError(f"event {label!r}: unknown option(s) {', '.join(unknown)}; "
                         f"allowed: {', '.join(allowed) or 'none'}")
    return builder(**options)


def get_event(name_or_path: str, **options: object) -> Event:
    """Event by name (``skidpad``/``skid-pad``, ``acceleration``/``accel``) or track file path.

    Parameters
    ----------
    name_or_path : str
        Event name (case-insensitive) or the path of a ``.csv`` centreline or ``.yaml`` cone map.
    **options
        Passed on: ``entry_length``, ``exit_length`` (skid-pad), ``length``, ``staging``
        (acceleration), ``closed``, ``name`` (track file).

    Raises
    ------
    InputError
        Unknown name that is not an existing file, unknown option, or a bad track file.
    """
    key = str(name_or_path).strip()
    if key.lower() in _EVENTS:
        return _call(_EVENTS[key.lower()], key.lower(), options)
    path = Path(key)
    try:
        is_file = path.is_file()
    except (OSError, ValueError):   # a name too long, a NUL: load_track says what is wrong
        is_file = True
    if is_file or path.suffix.lower() in CSV_EXTENSIONS + YAML_EXTENSIONS:
        return _call(track_event, key, {"path": path, **options})
    raise InputError(f"unknown event '{key}': use skidpad, acceleration or the path of a track file "
                     "(.csv centreline or .yaml cone lists)")
