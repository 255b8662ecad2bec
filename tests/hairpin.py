"""A closed test track with a hairpin of radius 4.5 m (the tightest FS corners, FSAE D.8 allows
outside radii down to 9 m: a centreline radius of about 4.5 m on a 3 m wide track).

Built exactly from straights and circular arcs (:meth:`tracks.reference.ReferenceLine.from_segments`),
its layout closes by construction (see :func:`hairpin_segments`).  Used by the mesh-sweep tests of
issue 10 and by ``bench/bench_mesh.py``.
"""

from __future__ import annotations

import numpy as np

from tracks.events import TRACK_MESH_GRADING, Event, TimedSegment
from tracks.reference import ReferenceLine, Segment

HAIRPIN_RADIUS = 4.5   # m, centreline
HALF_WIDTH = 1.5       # m, FSAE D.8.1: track width at least 3 m


def hairpin_segments(radius: float = HAIRPIN_RADIUS, half_width: float = HALF_WIDTH) -> list[Segment]:
    """The pieces in driving order (counter-clockwise lap, turning +360 deg in all).

    Straight east ``a``, left 90 deg R 10, straight north ``c``, left 180 deg hairpin R ``radius``,
    straight south ``d``, right 90 deg R 6, straight west ``e``, left 180 deg R 8.  Closure: in x,
    ``a + 10 - 2 radius - 6 - e = 0``; in y, ``10 + c - d - 6 - 16 = 0``.
    """
    a, c = 40.0, 30.0
    e = a + 10.0 - 2.0 * radius - 6.0
    d = c + 10.0 - 6.0 - 16.0
    w = half_width
    pieces = [(a, 0.0), (np.pi / 2 * 10, 1 / 10), (c, 0.0), (np.pi * radius, 1 / radius),
              (d, 0.0), (np.pi / 2 * 6, -1 / 6), (e, 0.0), (np.pi * 8, 1 / 8)]
    return [Segment(length, kappa, w, w, f"piece {i}") for i, (length, kappa) in enumerate(pieces)]


def hairpin_event(radius: float = HAIRPIN_RADIUS) -> Event:
    """The closed lap as an :class:`~tracks.events.Event` (periodic, whole lap timed)."""
    segs = hairpin_segments(radius)
    line = ReferenceLine.from_segments("hairpin", segs, closed=True)
    joins = np.cumsum([s.length for s in segs])[:-1]
    return Event("hairpin", line, (TimedSegment("lap", 0.0, line.length),), "sum", "periodic",
                 tuple(joins), f"closed test track with a R {radius:g} m hairpin "
                 f"({line.length:.1f} m)", mesh_grading=TRACK_MESH_GRADING)
