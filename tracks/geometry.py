"""Plane polyline geometry for the track loaders (numpy only, vectorised).

A polyline is given by its vertices ``(m, 2)``; a closed one has an implicit last segment from the
last vertex back to the first.  Arc-length parameters ``t`` are measured from vertex 0.
"""

from __future__ import annotations

import numpy as np

__all__ = ["vertex_params", "nearest_on_polyline", "distance_near_index", "catmull_rom",
           "self_crossing"]

_CHUNK = 2_000_000   # [-] largest number of point-segment pairs evaluated at once


def _segments(vertices: np.ndarray, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Start points ``(k, 2)`` and vectors ``(k, 2)`` of the polyline segments."""
    ends = np.roll(vertices, -1, axis=0) if closed else vertices[1:]
    starts = vertices if closed else vertices[:-1]
    return starts, ends - starts


def vertex_params(vertices: np.ndarray, closed: bool) -> np.ndarray:
    """[m] arc length at every vertex, with the total length appended as the last entry."""
    _, vec = _segments(vertices, closed)
    return np.concatenate(([0.0], np.cumsum(np.hypot(vec[:, 0], vec[:, 1]))))


def _nearest_chunk(points: np.ndarray, starts: np.ndarray, vec: np.ndarray,
                   t0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distance, nearest point and its parameter for a chunk of points (brute force)."""
    rel = points[:, None, :] - starts[None, :, :]
    len2 = np.maximum(np.einsum("kj,kj->k", vec, vec), 1e-300)
    frac = np.clip(np.einsum("nkj,kj->nk", rel, vec) / len2, 0.0, 1.0)
    foot = starts[None, :, :] + frac[:, :, None] * vec[None, :, :]
    dist2 = np.sum((points[:, None, :] - foot) ** 2, axis=2)
    best = np.argmin(dist2, axis=1)
    rows = np.arange(points.shape[0])
    param = t0[best] + frac[rows, best] * np.sqrt(len2[best])
    return np.sqrt(dist2[rows, best]), foot[rows, best], param


def nearest_on_polyline(points: np.ndarray, vertices: np.ndarray,
                        closed: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest point of a polyline to each of ``points`` (brute force over all segments).

    Parameters
    ----------
    points : numpy.ndarray
        ``(n, 2)`` [m] query points.
    vertices : numpy.ndarray
        ``(m, 2)`` [m] polyline vertices.
    closed : bool
        Whether the polyline closes back to vertex 0.

    Returns
    -------
    distance : numpy.ndarray
        ``(n,)`` [m] distance to the polyline.
    foot : numpy.ndarray
        ``(n, 2)`` [m] nearest point on the polyline.
    param : numpy.ndarray
        ``(n,)`` [m] arc length of ``foot`` along the polyline from vertex 0.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    starts, vec = _segments(np.asarray(vertices, dtype=float), closed)
    t0 = vertex_params(np.asarray(vertices, dtype=float), closed)[:-1]
    step = max(1, _CHUNK // max(1, starts.shape[0]))
    parts = [_nearest_chunk(points[i:i + step], starts, vec, t0) for i in range(0, points.shape[0], step)]
    return tuple(np.concatenate([p[k] for p in parts]) for k in range(3))


def distance_near_index(points: np.ndarray, guess: np.ndarray, vertices: np.ndarray,
                        closed: bool, half_window: int) -> np.ndarray:
    """[m] distance of each point to the polyline, searching only segments near a guessed index.

    For points known to lie close to a given stretch of a long polyline (a raw centreline and its
    smoothed version): segment ``guess[i] - half_window ... guess[i] + half_window`` (wrapped when
    closed, clipped when open) are searched, O(n * window) instead of O(n * m).
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    starts, vec = _segments(np.asarray(vertices, dtype=float), closed)
    k = starts.shape[0]
    idx = np.asarray(guess, dtype=int)[:, None] + np.arange(-half_window, half_window + 1)[None, :]
    idx = np.mod(idx, k) if closed else np.clip(idx, 0, k - 1)
    p0, v = starts[idx], vec[idx]
    len2 = np.maximum(np.sum(v * v, axis=2), 1e-300)
    frac = np.clip(np.sum((points[:, None, :] - p0) * v, axis=2) / len2, 0.0, 1.0)
    foot = p0 + frac[:, :, None] * v
    return np.sqrt(np.min(np.sum((points[:, None, :] - foot) ** 2, axis=2), axis=1))


def _control_points(vertices: np.ndarray, closed: bool) -> np.ndarray:
    """Vertices with one extra point each side: wrapped when closed, mirrored when open."""
    if closed:
        return np.vstack([vertices[-1:], vertices, vertices[:2]])
    return np.vstack([2 * vertices[0] - vertices[1], vertices, 2 * vertices[-1] - vertices[-2]])


def _lerp(pa: np.ndarray, pb: np.ndarray, ta: np.ndarray, tb: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Linear blend of points ``pa`` (at ``ta``) and ``pb`` (at ``tb``) at parameter ``t``."""
    w = ((t - ta) / (tb - ta))[..., None]
    return (1.0 - w) * pa + w * pb


def catmull_rom(vertices: np.ndarray, closed: bool, spacing: float) -> np.ndarray:
    """Centripetal Catmull-Rom curve through the vertices, sampled about ``spacing`` apart.

    The centripetal variant (knot steps ``|P_{i+1} - P_i|^0.5``, Yuksel et al. 2011) passes through
    every vertex with no cusps or loops and little overshoot: a smooth stand-in for the line of cones.
    Returns ``(m, 2)`` points (vertex 0 first; the closing vertex is not repeated when closed).
    """
    cp = _control_points(np.asarray(vertices, dtype=float), closed)
    knots = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(cp, axis=0).T) ** 0.5)))
    out = []
    for i in range(1, cp.shape[0] - 2):
        count = max(1, int(np.ceil(np.hypot(*(cp[i + 1] - cp[i])) / spacing)))
        t0, t1, t2, t3 = knots[i - 1:i + 3]
        t = t1 + (t2 - t1) * np.arange(count)[:, None][:, 0] / count
        p0, p1, p2, p3 = (np.broadcast_to(cp[j], (count, 2)) for j in range(i - 1, i + 3))
        a1, a2, a3 = _lerp(p0, p1, t0, t1, t), _lerp(p1, p2, t1, t2, t), _lerp(p2, p3, t2, t3, t)
        b1, b2 = _lerp(a1, a2, t0, t2, t), _lerp(a2, a3, t1, t3, t)
        out.append(_lerp(b1, b2, t1, t2, t))
    if not closed:
        out.append(cp[-2:-1])
    return np.concatenate(out)


MAX_PASSES = 64   # a polyline passing one grid cell more often than this overlaps itself


def _cell_pairs(mid: np.ndarray, cell: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Index pairs ``(i, j)``, ``i < j``, of segments whose midpoints lie in neighbouring cells
    of a square grid of side ``cell``, and the largest number of midpoints in one cell."""
    ij = np.floor((mid - mid.min(axis=0)) / cell).astype(np.int64)
    ny = int(ij[:, 1].max()) + 3
    ids = (ij[:, 0] + 1) * ny + (ij[:, 1] + 1)
    order = np.argsort(ids, kind="stable")
    sorted_ids = ids[order]
    counts = np.unique(sorted_ids, return_counts=True)[1]
    most = int(counts.max())
    if most > MAX_PASSES:
        return np.empty(0, int), np.empty(0, int), most
    first, second = [], []
    for dx in (-1, 0, 1):
        for dy in (-1, 0, 1):
            target = ids + dx * ny + dy
            lo = np.searchsorted(sorted_ids, target, side="left")
            hi = np.searchsorted(sorted_ids, target, side="right")
            for k in range(most):
                has = lo + k < hi
                i = np.flatnonzero(has)
                j = order[lo[has] + k]
                keep = j > i
                first.append(i[keep])
                second.append(j[keep])
    return np.concatenate(first), np.concatenate(second), most


def self_crossing(vertices: np.ndarray, closed: bool) -> tuple[int, int] | None:
    """First pair of non-adjacent segments of a polyline that cross, or None.

    Two segments cross when each one's end points lie strictly on opposite sides of the other
    (orientation test, the signs of two cross products each).  Crossing segments have midpoints
    at most one segment length apart, so only segments in neighbouring cells of a grid as large
    as the longest segment are compared: O(n) for a line that does not pile up on itself.  A
    line passing one cell more than :data:`MAX_PASSES` times is reported as crossing there.
    """
    starts, vec = _segments(np.asarray(vertices, dtype=float), closed)
    k = starts.shape[0]
    if k < 3:
        return None
    mid = starts + 0.5 * vec
    cell = float(np.hypot(*vec.T).max()) * 1.001 + 1e-12
    i, j, most = _cell_pairs(mid, cell)
    if most > MAX_PASSES:
        ids = np.floor((mid - mid.min(axis=0)) / cell)
        _, inverse, counts = np.unique(ids, axis=0, return_inverse=True, return_counts=True)
        busy = np.flatnonzero(counts[inverse.reshape(-1)] == counts.max())
        return int(busy[0]), int(busy[-1])
    adjacent = (j - i == 1) | (closed & (i == 0) & (j == k - 1))
    i, j = i[~adjacent], j[~adjacent]

    def side(p0, v, q):
        return v[:, 0] * (q[:, 1] - p0[:, 1]) - v[:, 1] * (q[:, 0] - p0[:, 0])
    a, u, c, w = starts[i], vec[i], starts[j], vec[j]
    cross = (side(a, u, c) * side(a, u, c + w) < 0) & (side(c, w, a) * side(c, w, a + u) < 0)
    if not cross.any():
        return None
    hits = np.flatnonzero(cross)
    best = hits[np.argmin(i[hits])]
    return int(i[best]), int(j[best])
