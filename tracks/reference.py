"""Reference line of a track: a curve in the plane with the track limits either side of it.

Axes follow ISO 8855 in the ground plane: x forward/east, y left, z up; headings ``psi`` are
counter-clockwise from +x and curvatures ``kappa`` are positive when the line turns left.

A :class:`ReferenceLine` carries its values at nodes (the dataclass fields).  Lines built from
straights and circular arcs (the FS events, :meth:`ReferenceLine.from_segments`) also keep their
:class:`Segment` list, and then :meth:`~ReferenceLine.curvature`, :meth:`~ReferenceLine.pose` and the
widths are evaluated exactly from the segments at any ``s``: the curvature is piecewise constant and
the pose follows the arcs to round-off.  Lines given only by nodes (track files, already smoothed)
interpolate: linearly for curvature, widths and heading, cubic Hermite (using the heading as
tangent) for the position.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ocp.errors import InputError

__all__ = ["Segment", "ReferenceLine"]


@dataclass(frozen=True)
class Segment:
    """A piece of constant curvature (a straight when ``kappa == 0``, else a circular arc).

    Parameters
    ----------
    length : float
        [m] arc length of the piece, > 0.
    kappa : float
        [1/m] curvature, positive turning left (counter-clockwise).
    w_left, w_right : float
        [m] distance from the line to the left / right track limit, > 0.
    name : str
        Label for the user (e.g. ``'right lap 1'``).
    """

    length: float
    kappa: float
    w_left: float
    w_right: float
    name: str = ""


def _frozen_array(values: object, name: str) -> np.ndarray:
    """Return ``values`` as a read-only 1-D float array (raise InputError if impossible)."""
    try:
        array = np.array(values, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise InputError(f"ReferenceLine: field {name!r} is not an array of numbers ({exc})") from None
    array.setflags(write=False)
    return array


def _arc_step(psi0: np.ndarray, kappa: np.ndarray, ds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacement (dx, dy) after ``ds`` along a piece of curvature ``kappa`` started at heading ``psi0``.

    Exact for straights and circular arcs: for ``kappa != 0`` the point moves on the circle of radius
    ``1/|kappa|`` (dx = (sin(psi0 + kappa ds) - sin psi0)/kappa, dy = (cos psi0 - cos(psi0 + kappa ds))/kappa).
    """
    straight = kappa == 0.0
    k = np.where(straight, 1.0, kappa)
    dx = np.where(straight, ds * np.cos(psi0), (np.sin(psi0 + k * ds) - np.sin(psi0)) / k)
    dy = np.where(straight, ds * np.sin(psi0), (np.cos(psi0) - np.cos(psi0 + k * ds)) / k)
    return dx, dy


@dataclass(frozen=True, eq=False)
class ReferenceLine:
    """Reference line of a track in the plane, ISO 8855 axes (x forward/east, y left, z up).

    Parameters
    ----------
    name : str
        Name shown to the user.
    s : numpy.ndarray
        [m] arc length at the nodes, ``s[0] = 0``, strictly increasing.
    x, y : numpy.ndarray
        [m] position of the nodes.
    psi : numpy.ndarray
        [rad] heading of the line at the nodes, unwrapped (continuous).
    kappa : numpy.ndarray
        [1/m] curvature at the nodes, positive turning left (counter-clockwise).
    w_left, w_right : numpy.ndarray
        [m] distance from the line to the left / right track limit at the nodes (> 0).
    closed : bool
        True for a closed circuit: the last node joins the first and ``s[-1] < length``.
    length : float
        [m] total length (for a closed line: the lap length; for an open line ``s[-1]``).
    segments : tuple of Segment, optional
        Addition to the shared interface: the exact constant-curvature pieces of an analytic line,
        starting at the pose of node 0.  Empty for lines known only at their nodes.
    smoothing_deviation : float, optional
        Addition: [m] largest distance the curvature smoothing of a track file moved the line
        (0 for analytic lines).

    Notes
    -----
    Equality is identity (``eq=False``): the fields are arrays.  The arrays are made read-only.
    """

    name: str
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    kappa: np.ndarray
    w_left: np.ndarray
    w_right: np.ndarray
    closed: bool
    length: float
    segments: tuple[Segment, ...] = field(default=(), repr=False)
    smoothing_deviation: float = 0.0

    # ------------------------------------------------------------------ construction
    def __post_init__(self) -> None:
        for key in ("s", "x", "y", "psi", "kappa", "w_left", "w_right"):
            object.__setattr__(self, key, _frozen_array(getattr(self, key), key))
        object.__setattr__(self, "length", float(self.length))
        object.__setattr__(self, "closed", bool(self.closed))
        object.__setattr__(self, "segments", tuple(self.segments))
        self._check_nodes()
        if self.segments:
            self._build_segment_table()

    def _check_nodes(self) -> None:
        """Raise InputError unless the node arrays describe a valid line."""
        where = f"ReferenceLine {self.name!r}"
        n = self.s.size
        arrays = (self.x, self.y, self.psi, self.kappa, self.w_left, self.w_right)
        if n < 2 or any(a.size != n for a in arrays):
            raise InputError(f"{where}: need >= 2 nodes and arrays of one length, got sizes "
                             f"{[n] + [a.size for a in arrays]}")
        if not all(np.all(np.isfinite(a)) for a in (self.s,) + arrays):
            raise InputError(f"{where}: node values must be finite numbers")
        if self.s[0] != 0.0 or np.any(np.diff(self.s) <= 0.0):
            raise InputError(f"{where}: s must start at 0 and increase strictly")
        if np.any(self.w_left <= 0.0) or np.any(self.w_right <= 0.0):
            raise InputError(f"{where}: track widths must be > 0 at every node (min left "
                             f"{self.w_left.min():.3g} m, min right {self.w_right.min():.3g} m)")
        end_ok = self.length > self.s[-1] if self.closed else np.isclose(self.length, self.s[-1], 0.0, 1e-9)
        if not end_ok:
            raise InputError(f"{where}: length {self.length} m does not fit s[-1] = {self.s[-1]} m "
                             f"({'closed: need length > s[-1]' if self.closed else 'open: need length = s[-1]'})")

    def _build_segment_table(self) -> None:
        """Start arc length and start pose of every segment, chained exactly from node 0."""
        lengths = np.array([g.length for g in self.segments], dtype=float)
        kappas = np.array([g.kappa for g in self.segments], dtype=float)
        if np.any(lengths <= 0.0) or not np.isclose(lengths.sum(), self.length, 0.0, 1e-9):
            raise InputError(f"ReferenceLine {self.name!r}: segment lengths must be > 0 and sum to "
                             f"the line length {self.length} m (they sum to {lengths.sum()} m)")
        s0 = np.concatenate(([0.0], np.cumsum(lengths)[:-1]))
        psi0 = self.psi[0] + np.concatenate(([0.0], np.cumsum(kappas * lengths)[:-1]))
        dx, dy = _arc_step(psi0, kappas, lengths)
        x0 = self.x[0] + np.concatenate(([0.0], np.cumsum(dx)[:-1]))
        y0 = self.y[0] + np.concatenate(([0.0], np.cumsum(dy)[:-1]))
        table = {"s0": s0, "x0": x0, "y0": y0, "psi0": psi0, "kappa": kappas,
                 "w_left": np.array([g.w_left for g in self.segments], dtype=float),
                 "w_right": np.array([g.w_right for g in self.segments], dtype=float)}
        object.__setattr__(self, "_table", table)

    @classmethod
    def from_segments(cls, name: str, segments: list[Segment] | tuple[Segment, ...], *,
                      x0: float = 0.0, y0: float = 0.0, psi0: float = 0.0,
                      closed: bool = False, spacing: float = 0.25) -> ReferenceLine:
        """Build an analytic line from constant-curvature pieces (addition to the shared interface).

        Parameters
        ----------
        name : str
            Name of the line.
        segments : sequence of Segment
            The pieces in driving order.
        x0, y0, psi0 : float
            [m, m, rad] pose at ``s = 0``.
        closed : bool
            Whether the end joins the start (the caller makes the geometry close).
        spacing : float
            [m] largest node spacing of the dense node arrays (pose and curvature stay exact at any s).
        """
        segments = tuple(segments)
        seeds = [np.array([0.0])]
        start = 0.0
        for seg in segments:
            count = max(1, int(np.ceil(seg.length / spacing)))
            seeds.append(start + seg.length * np.arange(1, count + 1) / count)
            start += seg.length
        s_all = np.concatenate(seeds)
        s_nodes = s_all[:-1] if closed else s_all
        proto = cls(name, np.array([0.0, start]), [x0, x0], [y0, y0], [psi0, psi0], [0.0, 0.0],
                    [1.0, 1.0], [1.0, 1.0], False, start, segments)
        x, y, psi = proto.pose(s_nodes)
        return cls(name, s_nodes, x, y, psi, proto.curvature(s_nodes), proto.width_left(s_nodes),
                   proto.width_right(s_nodes), closed, start, segments)

    # ------------------------------------------------------------------ evaluation helpers
    def _wrap(self, s: object) -> tuple[np.ndarray, np.ndarray]:
        """Return (s reduced to one lap, number of laps) for a closed line; (s, 0) for an open one."""
        s = np.asarray(s, dtype=float)
        if not self.closed:
            return s, np.zeros_like(s)
        laps = np.floor(s / self.length)
        return s - laps * self.length, laps

    def _lap_turn(self) -> float:
        """[rad] heading gained over one lap of a closed line (a multiple of 2 pi)."""
        if self.segments:
            gain = float(np.dot([g.kappa for g in self.segments], [g.length for g in self.segments]))
        else:
            step = np.angle(np.exp(1j * (self.psi[0] - self.psi[-1])))
            gain = self.psi[-1] + step - self.psi[0]
        return 2.0 * np.pi * round(gain / (2.0 * np.pi))

    def _segment_index(self, s: np.ndarray) -> np.ndarray:
        """Index of the segment holding ``s`` (right-continuous at a jump; end pieces extend outwards)."""
        idx = np.searchsorted(self._table["s0"], s, side="right") - 1
        return np.clip(idx, 0, len(self.segments) - 1)

    def _node_arrays(self, values: np.ndarray, wrap_value: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Node abscissae and values, with the closing node at s = length appended for a closed line."""
        if not self.closed:
            return self.s, values
        end = values[0] if wrap_value is None else wrap_value
        return np.append(self.s, self.length), np.append(values, end)

    def _interp(self, s: object, values: np.ndarray) -> np.ndarray:
        """Linear interpolation of node values (periodic when closed, held beyond the ends when open)."""
        s_red, _ = self._wrap(s)
        xp, fp = self._node_arrays(values)
        return np.interp(s_red, xp, fp)

    # ------------------------------------------------------------------ public evaluation
    def curvature(self, s: object) -> np.ndarray:
        """[1/m] curvature at arc length ``s`` (periodic when closed).

        Exact for a segment line (piecewise constant, right-continuous at a jump); linear
        interpolation between the nodes otherwise.
        """
        if self.segments:
            s_red, _ = self._wrap(s)
            return self._table["kappa"][self._segment_index(s_red)]
        return self._interp(s, self.kappa)

    def width_left(self, s: object) -> np.ndarray:
        """[m] distance from the line to the left track limit at ``s``."""
        if self.segments:
            return self._table["w_left"][self._segment_index(self._wrap(s)[0])]
        return self._interp(s, self.w_left)

    def width_right(self, s: object) -> np.ndarray:
        """[m] distance from the line to the right track limit at ``s``."""
        if self.segments:
            return self._table["w_right"][self._segment_index(self._wrap(s)[0])]
        return self._interp(s, self.w_right)

    def pose(self, s: object) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position ``x, y`` [m] and unwrapped heading ``psi`` [rad] of the line at ``s``.

        A closed line is periodic in position; its heading gains one lap's turning per lap.
        An open line is continued beyond its ends along its end pieces (node lines: end tangents).
        """
        s_red, laps = self._wrap(s)
        if self.segments:
            t = self._table
            idx = self._segment_index(s_red)
            ds = s_red - t["s0"][idx]
            dx, dy = _arc_step(t["psi0"][idx], t["kappa"][idx], ds)
            x, y, psi = t["x0"][idx] + dx, t["y0"][idx] + dy, t["psi0"][idx] + t["kappa"][idx] * ds
        else:
            x, y, psi = self._node_pose(s_red)
        if self.closed:
            psi = psi + laps * self._lap_turn()
        return x, y, psi

    def _node_pose(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Cubic Hermite position (tangent = heading) and linear heading between the nodes."""
        psi_end = self.psi[0] + self._lap_turn() if self.closed else None
        sp, psi_n = self._node_arrays(self.psi, psi_end)
        _, xn = self._node_arrays(self.x)
        _, yn = self._node_arrays(self.y)
        s_in = np.clip(s, sp[0], sp[-1])
        i = np.clip(np.searchsorted(sp, s_in, side="right") - 1, 0, sp.size - 2)
        h = sp[i + 1] - sp[i]
        t = (s_in - sp[i]) / h
        h00, h10, h01, h11 = 2 * t**3 - 3 * t**2 + 1, t**3 - 2 * t**2 + t, -2 * t**3 + 3 * t**2, t**3 - t**2
        x = h00 * xn[i] + h10 * h * np.cos(psi_n[i]) + h01 * xn[i + 1] + h11 * h * np.cos(psi_n[i + 1])
        y = h00 * yn[i] + h10 * h * np.sin(psi_n[i]) + h01 * yn[i + 1] + h11 * h * np.sin(psi_n[i + 1])
        psi = psi_n[i] + t * (psi_n[i + 1] - psi_n[i])
        beyond = s - s_in   # non-zero only beyond the ends of an open line: straight continuation
        return x + beyond * np.cos(psi), y + beyond * np.sin(psi), psi

    def to_xy(self, s: object, n: object) -> tuple[np.ndarray, np.ndarray]:
        """Point ``x, y`` [m] at lateral offset ``n`` [m] (positive left) from the line at ``s``."""
        x, y, psi = self.pose(s)
        n = np.asarray(n, dtype=float)
        return x - n * np.sin(psi), y + n * np.cos(psi)

    def fold_factor(self) -> tuple[float, int]:
        """Smallest ``1 - n kappa`` over the whole width at the nodes, and the node where it is.

        ``1 - n kappa`` is the ratio of the arc length at lateral offset ``n`` to the line's own
        (Frenet frame; the spatial transformation ``dt/ds = (1 - n kappa) / (v cos xi)``, seed
        thesis §3): the curvilinear coordinates fold where it is <= 0.  ``n`` runs over
        ``[-w_right, w_left]``; the factor is linear in ``n``, so its ends suffice.
        """
        factor = np.minimum(1.0 - self.w_left * self.kappa, 1.0 + self.w_right * self.kappa)
        worst = int(np.argmin(factor))
        return float(factor[worst]), worst

    def boundaries(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Track limits at the nodes: ``x_left, y_left, x_right, y_right`` [m]."""
        x_left, y_left = self.to_xy(self.s, self.w_left)
        x_right, y_right = self.to_xy(self.s, -self.w_right)
        return x_left, y_left, x_right, y_right
