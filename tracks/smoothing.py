"""Uniform resampling and curvature smoothing of measured track centrelines (numpy only).

Noisy curvature is the first cause of failed minimum-time solves: the curvature enters the
equations of motion directly, and the second difference of points measured to a centimetre at a
1 m spacing already has a curvature noise of about 0.02 1/m (a 50 m radius).  Track files are
therefore

1. resampled at a uniform spacing of :data:`SPACING` = 1.0 m along the polyline (fine enough for a
   3 m hairpin radius, i.e. 3 nodes per radian, and coarser than cone-placement noise),
2. smoothed with a Whittaker smoother (penalised second differences, Eilers 2003,
   doi:10.1021/ac034173t): minimise ``sum |z - p|^2 + lam * sum |D2 z|^2`` for x and y, periodic for
   a closed track (solved exactly by FFT: the system is circulant), free ends for an open one
   (banded LDL^T),
3. given heading by unwrapped ``atan2`` of the derivatives and curvature
   ``(x' y'' - y' x'') / (x'^2 + y'^2)^1.5`` from central differences of the smoothed points.

The smoothing parameter is a physical length, the half-gain wavelength :data:`CUTOFF` = 12 m:
shapes shorter than 12 m (noise, the corners of a cone polygon) are damped, a steady corner is
kept.  The smoother's gain at wavelength ``L`` is ``1/(1 + lam (4 sin^2(pi h/L))^2)``, so
``lam = 1/(4 sin^2(pi h/CUTOFF))^2`` (about 13.9 for h = 1 m).  12 m is chosen against the D.11
hairpin (>= 9 m outside diameter): a 180 deg hairpin of 4.5 m radius has 14 m of arc and keeps most
of its curvature, while 1 cm point noise at 1 m spacing leaves about 5e-4 1/m rms curvature noise
(1.6e-3 1/m peak, measured on a 400 m circle).

The smoothed line must stay close to the data: the fit is iteratively reweighted (more weight on
the points it misses) until no resampled point and no original vertex is more than
:data:`MAX_DEVIATION` = 0.2 m from it.  On the FSG cone map this moves the line at most 0.2 m and
keeps the curvature smooth; the widths are corrected by the lateral displacement so the track
limits stay where they were.

An open line has free ends (no penalty beyond them): within about one cutoff of either end the
smoother pulls the line towards a straight, so the curvature there is biased (a 20 m radius arc
reads about 4 % off 5 m from the end, within 1 % beyond 12 m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SPACING", "CUTOFF", "MAX_DEVIATION", "SmoothedLine", "resample", "whittaker", "smoothing_weight",
           "heading_curvature", "smooth_centreline"]

SPACING = 1.0   # [m] nominal node spacing of resampled track files
CUTOFF = 12.0   # [m] half-gain wavelength of the Whittaker smoother
MAX_DEVIATION = 0.2   # [m] largest move of a resampled point by the smoothing
MAX_ITERATIONS = 30   # reweighting rounds of the deviation bound


@dataclass(frozen=True)
class SmoothedLine:
    """Result of :func:`smooth_centreline` (arrays at the nodes, ``s[0] = 0``)."""

    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    psi: np.ndarray
    kappa: np.ndarray
    w_left: np.ndarray
    w_right: np.ndarray
    length: float
    deviation: float   # [m] largest distance of a resampled point or an input vertex from its smoothed position


def _chord_lengths(x: np.ndarray, y: np.ndarray, closed: bool) -> np.ndarray:
    """Cumulative chord length at the points, with the closing chord appended when closed."""
    if closed:
        x, y = np.append(x, x[0]), np.append(y, y[0])
    return np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))))


def resample(columns: list[np.ndarray], closed: bool, spacing: float = SPACING) -> tuple[list[np.ndarray], float]:
    """Resample a polyline (``columns[0:2]`` = x, y; further columns interpolated too) uniformly.

    Returns the resampled columns and the spacing used (the nearest to ``spacing`` that divides the
    polyline length; a closed line does not repeat its first point).
    """
    t = _chord_lengths(columns[0], columns[1], closed)
    count = max(4, int(round(t[-1] / spacing)))
    h = t[-1] / count
    t_new = h * np.arange(count if closed else count + 1)
    out = []
    for col in columns:
        values = np.append(col, col[0]) if closed else col
        out.append(np.interp(t_new, t, values))
    return out, h


def _penalty_bands(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Diagonal, first and second super-diagonal of ``D2^T D2`` (free ends, ``n >= 3`` points).

    ``D2`` is the ``(n-2, n)`` second-difference matrix with rows ``(1, -2, 1)``; the bands are
    lengths ``n``, ``n-1`` and ``n-2``.
    """
    rows = np.arange(n - 2)
    main, first, second = np.zeros(n), np.zeros(n - 1), np.zeros(n - 2)
    for k, c in enumerate((1.0, -2.0, 1.0)):
        np.add.at(main, rows + k, c * c)
    np.add.at(first, rows, 1.0 * -2.0)
    np.add.at(first, rows + 1, -2.0 * 1.0)
    second += 1.0
    return main, first, second


def _banded_solve(lam: float, rhs: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Solve ``(W + lam D2^T D2) z = W rhs`` for an open line (free ends) by banded LDL^T.

    ``W = diag(weights)`` (default identity).  The matrix is symmetric positive definite and
    pentadiagonal, so the factorisation is O(n) and needs no pivoting; ``rhs`` may have columns.
    """
    rhs = np.asarray(rhs, dtype=float)
    n = rhs.shape[0]
    w = np.ones(n) if weights is None else np.asarray(weights, dtype=float)
    if n < 3:
        return rhs.copy()
    main, first, second = _penalty_bands(n)
    # Python floats, not numpy scalars: the recurrences are sequential, and scalar numpy
    # arithmetic made a 50 km line (50 000 nodes, up to 30 reweighted solves) take minutes.
    a0, a1, a2 = (w + lam * main).tolist(), (lam * first).tolist(), (lam * second).tolist()
    d, l1, l2 = [0.0] * n, [0.0] * n, [0.0] * n   # L[i, i-1] = l1[i], L[i, i-2] = l2[i]
    d[0] = a0[0]
    l1[1] = a1[0] / d[0]
    d[1] = a0[1] - l1[1] ** 2 * d[0]
    for i in range(2, n):
        l2[i] = a2[i - 2] / d[i - 2]
        l1[i] = (a1[i - 1] - l2[i] * l1[i - 1] * d[i - 2]) / d[i - 1]
        d[i] = a0[i] - l1[i] ** 2 * d[i - 1] - l2[i] ** 2 * d[i - 2]
    z = rhs * (w[:, None] if rhs.ndim == 2 else w)
    columns = [z[:, k].tolist() for k in range(z.shape[1])] if z.ndim == 2 else [z.tolist()]
    for y in columns:
        y[1] -= l1[1] * y[0]
        for i in range(2, n):   # forward: L y = W rhs
            y[i] -= l1[i] * y[i - 1] + l2[i] * y[i - 2]
        for i in range(n):
            y[i] /= d[i]
        y[n - 2] -= l1[n - 1] * y[n - 1]
        for i in range(n - 3, -1, -1):   # backward: L^T z = y / d
            y[i] -= l1[i + 1] * y[i + 1] + l2[i + 2] * y[i + 2]
    return np.column_stack(columns) if z.ndim == 2 else np.array(columns[0])


def _periodic_weighted(values: np.ndarray, lam: float, weights: np.ndarray) -> np.ndarray:
    """Weighted periodic Whittaker smoother: open solve on the data wrapped by PAD points each side.

    The smoother's impulse response decays like ``exp(-k / lam**0.25)`` (k in points), so PAD =
    ``ceil(40 lam**0.25)`` wrapped points make the seam error far below round-off.
    """
    n = values.shape[0]
    pad = int(np.ceil(40.0 * lam ** 0.25))
    idx = np.mod(np.arange(-pad, n + pad), n)
    return _banded_solve(lam, values[idx], weights[idx])[pad:pad + n]


def whittaker(values: np.ndarray, lam: float, closed: bool, weights: np.ndarray | None = None) -> np.ndarray:
    """Whittaker smoother with a second-difference penalty of weight ``lam`` along axis 0.

    Minimises ``sum w_i |z_i - p_i|^2 + lam sum |D2 z|^2``.  Closed and unweighted: the periodic
    system is circulant and solved exactly in the Fourier domain, gain ``1/(1 + lam (2 - 2 cos w)^2)``;
    closed and weighted: wrapped open solve (:func:`_periodic_weighted`).  Open: free ends, banded LDL^T.
    """
    values = np.asarray(values, dtype=float)
    if not closed:
        return _banded_solve(lam, values, weights)
    if weights is not None:
        return _periodic_weighted(values, lam, np.asarray(weights, dtype=float))
    omega = 2.0 * np.pi * np.fft.rfftfreq(values.shape[0])
    gain = 1.0 / (1.0 + lam * (2.0 - 2.0 * np.cos(omega)) ** 2)
    shape = (-1,) + (1,) * (values.ndim - 1)
    return np.fft.irfft(np.fft.rfft(values, axis=0) * gain.reshape(shape), n=values.shape[0], axis=0)


def smoothing_weight(spacing: float, cutoff: float = CUTOFF) -> float:
    """Whittaker weight ``lam`` whose gain is 1/2 at wavelength ``cutoff`` for points ``spacing`` apart."""
    return 1.0 / (4.0 * np.sin(np.pi * spacing / cutoff) ** 2) ** 2


def _derivatives(z: np.ndarray, h: float, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """First and second derivative by central differences (periodic when closed, one-sided ends)."""
    if closed:
        ahead, behind = np.roll(z, -1), np.roll(z, 1)
        return (ahead - behind) / (2 * h), (ahead - 2 * z + behind) / h**2
    first = np.gradient(z, h, edge_order=2)
    return first, np.gradient(first, h, edge_order=2)


def heading_curvature(x: np.ndarray, y: np.ndarray, h: float, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    """Unwrapped heading [rad] and curvature [1/m] of points sampled at a uniform parameter step h."""
    dx, ddx = _derivatives(x, h, closed)
    dy, ddy = _derivatives(y, h, closed)
    psi = np.unwrap(np.arctan2(dy, dx))
    kappa = (dx * ddy - dy * ddx) / np.hypot(dx, dy) ** 3
    return psi, kappa


def _at_index(fit: np.ndarray, u: np.ndarray, closed: bool) -> np.ndarray:
    """Fitted polyline evaluated at fractional node indices ``u`` (linear, wrapped when closed)."""
    nodes = np.vstack([fit, fit[:1]]) if closed else fit
    grid = np.arange(nodes.shape[0])
    return np.column_stack([np.interp(u, grid, nodes[:, k]) for k in range(2)])


def _node_deviation(points: np.ndarray, fit: np.ndarray, raw: np.ndarray, u: np.ndarray,
                    closed: bool) -> np.ndarray:
    """Per node: the larger of its own deviation and that of the raw vertices nearest to it."""
    dev = np.hypot(*(points - fit).T)
    raw_dev = np.hypot(*(raw - _at_index(fit, u, closed)).T)
    nearest = np.rint(u).astype(int)
    nearest = np.mod(nearest, fit.shape[0]) if closed else np.clip(nearest, 0, fit.shape[0] - 1)
    np.maximum.at(dev, nearest, raw_dev)
    return dev


def _bounded_fit(points: np.ndarray, lam: float, closed: bool, max_deviation: float,
                 raw: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Whittaker fit of ``(n, 2)`` points that stays within ``max_deviation`` of the data.

    The data are the resampled ``points`` and the original vertices ``raw`` at fractional node
    index ``u`` (a polygon corner falls between resampled points).  Iteratively reweighted: where
    the fit is more than ``max_deviation`` from the data, the node weight is multiplied by
    ``(deviation / max_deviation)^2`` and spread to the neighbours (so the curvature stays
    smooth); at most :data:`MAX_ITERATIONS` rounds.
    """
    weights = np.ones(points.shape[0])
    fit = whittaker(points, lam, closed)
    for _ in range(MAX_ITERATIONS):
        dev = _node_deviation(points, fit, raw, u, closed)
        if dev.max() <= max_deviation:
            break
        weights = _spread(weights * np.maximum(1.0, dev / max_deviation) ** 2, closed)
        fit = whittaker(points, lam, closed, weights)
    return fit


def _spread(weights: np.ndarray, closed: bool, reach: int = 2) -> np.ndarray:
    """Running maximum of the weights over ``+-reach`` points (wrapped when closed)."""
    n = weights.size
    shifts = np.arange(-reach, reach + 1)
    idx = np.arange(n)[:, None] + shifts[None, :]
    idx = np.mod(idx, n) if closed else np.clip(idx, 0, n - 1)
    return weights[idx].max(axis=1)


def smooth_centreline(x: np.ndarray, y: np.ndarray, w_left: np.ndarray, w_right: np.ndarray,
                      closed: bool, spacing: float = SPACING, cutoff: float = CUTOFF,
                      max_deviation: float = MAX_DEVIATION) -> SmoothedLine:
    """Resample, smooth and differentiate a centreline; correct the widths by the displacement.

    Parameters
    ----------
    x, y, w_left, w_right : numpy.ndarray
        [m] centreline points and the distances to the left / right limits (validated by the caller).
    closed : bool
        Closed circuit (periodic smoothing) or open line (free ends).
    spacing, cutoff : float
        [m] resampling step and half-gain wavelength of the smoother (see the module notes).
    max_deviation : float
        [m] bound on the distance between a resampled point and its smoothed position
        (enforced by reweighting, see :func:`_bounded_fit`).

    Returns
    -------
    SmoothedLine
        Widths are ``w + n`` (left) and ``w - n`` (right), ``n`` the lateral offset of the data from
        the smoothed line, so the track limits stay where they were (to first order).
    """
    (xr, yr, wl, wr), h = resample([x, y, w_left, w_right], closed, spacing)
    raw = np.column_stack([x, y])
    u = _chord_lengths(x, y, closed)[: raw.shape[0]] / h
    fit = _bounded_fit(np.column_stack([xr, yr]), smoothing_weight(h, cutoff), closed, max_deviation, raw, u)
    xs, ys = fit.T
    psi, kappa = heading_curvature(xs, ys, h, closed)
    offset = -(xr - xs) * np.sin(psi) + (yr - ys) * np.cos(psi)
    deviation = float(np.max(_node_deviation(np.column_stack([xr, yr]), fit, raw, u, closed)))
    s_all = _chord_lengths(xs, ys, closed)
    s, length = s_all[: xs.size], float(s_all[-1])
    return SmoothedLine(s, xs, ys, psi, kappa, wl + offset, wr - offset, length, deviation)
