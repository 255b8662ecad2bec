"""Significance of a candidate effect that survives a misfitting model.

The score statistic and the refit's chi^2 drop of :mod:`mintime.correlate` are chi^2 with one
degree of freedom when the residuals are white noise of the estimated sigmas.  A model that
misfits one channel -- a throttle channel with no noise, a torque constant off by 2 % -- leaves
residuals that are neither white nor of unit variance: they run in long stretches of one sign.
Taken as white, a tiny change of a candidate that leans on such a stretch looks like a huge
chi^2 drop (a brake balance of 0.5983 against 0.6, "significant" at a drop of 82).

The remedy here is the robust (sandwich) variance of the score, estimated from the residuals in
blocks of time (White 1982; a block-jackknife estimate in the manner of Kuensch 1989): with
``s_i`` the candidate's *signature* -- the change of normalised residual ``i`` per unit change of
its magnitude, every other free value re-optimised -- the score is ``sum s_i r_i`` and its
variance under white unit residuals is ``S = sum s_i^2``.  Its variance from the data is
``V = sum_b (sum_{i in b} s_i r_i')^2`` over blocks ``b`` of :data:`BLOCK` seconds of each log,
with ``r'`` the residuals after the candidate is fitted (for the ranking, the one-step estimate
``r + s * step``; for a refit, its own residuals), so that the candidate's own signal is not
counted as noise.  The dispersion ``phi = V / S`` is about 1 when the residuals are white; the
statistic, the chi^2 drop and the squared width of the interval are divided by, respectively
multiplied by, ``max(1, phi)``.  Dividing by at least 1 never makes a statistic larger than the
white-noise one, so the false-alarm rate stays at most alpha when the residuals are white; when
they are not, ``phi`` estimates how much the misfit inflates the score's variance.

A second, practical rule (:func:`largest_change`): an effect that moves no fitted channel by
more than its noise anywhere -- the largest RMS over :data:`WINDOW` seconds of
``(refit - base) / sigma`` is below 1 -- changes no prediction a test could check, and is not
reported as a finding however significant.
"""

from __future__ import annotations

import numpy as np

BLOCK = 2.0     # s: block length of the robust variance (longer than a misfit's runs of sign
                # at the 3-sigma, 0.3 s scale of the failing stretches; short enough that a
                # 20 s log has ten blocks)
WINDOW = 1.0    # s: window of the moving RMS in :func:`largest_change`


def residual_vector(segments: list, measured: tuple[str, ...]) -> np.ndarray:
    """The normalised residuals of fitted ``segments`` (``SegmentFit``) in the row order of the
    fit's residual Jacobian: segment by segment, node by node, measured quantity by quantity;
    0 where a quantity is not measured."""
    parts = []
    for sf in segments:
        n = len(sf.t)
        block = np.zeros((n, len(measured)))
        for j, name in enumerate(measured):
            if name in sf.residual:
                block[:, j] = np.nan_to_num(sf.residual[name])
        parts.append(block.ravel())
    return np.concatenate(parts) if parts else np.zeros(0)


def block_ids(segments: list, measured: tuple[str, ...], length: float = BLOCK) -> np.ndarray:
    """The block of every residual of :func:`residual_vector`: ``length`` seconds of one
    segment each (the last block of a segment holds its rest)."""
    ids, base = [], 0
    for sf in segments:
        t = np.asarray(sf.t, float)
        k = np.floor((t - t[0]) / length).astype(int) if len(t) else np.zeros(0, int)
        n_blocks = max(int(k.max()) if len(k) else 0, 0)
        if n_blocks > 0 and (t[-1] - t[0]) - n_blocks * length < 0.5 * length:
            k = np.minimum(k, n_blocks - 1)         # a short rest joins the block before
        ids.append(np.repeat(base + k, len(measured)))
        base += int(k.max()) + 1 if len(k) else 0
    return np.concatenate(ids) if ids else np.zeros(0, int)


def dispersion(signature: np.ndarray, residual: np.ndarray, blocks: np.ndarray) -> float:
    """``phi = V / S`` (module docstring): the block variance of the score over its white-noise
    variance, for residuals ``residual`` with the candidate fitted."""
    sig = np.nan_to_num(np.asarray(signature, float))
    S = float(sig @ sig)
    if not S > 0:
        return 1.0
    c = np.bincount(blocks, weights=sig * residual)
    return float(np.sum(c**2) / S)


def largest_change(base: list, refit: list, window: float = WINDOW) -> dict:
    """The largest moving RMS over ``window`` seconds of ``(refit - base) / sigma`` of every
    fitted channel (``base``, ``refit``: the two fits' ``SegmentFit`` lists), and where:
    channel, log and time."""
    best = {"value": 0.0, "channel": None, "log": None, "t": None}
    for a, b in zip(base, refit):
        t = np.asarray(a.t, float)
        if len(t) < 2:
            continue
        n = max(1, int(round(window / float(np.median(np.diff(t))))))
        for name in a.model:
            if name not in b.model:
                continue
            d = (b.model[name] - a.model[name]) / a.sigma[name]
            d = np.where(np.isfinite(a.data[name]), d, 0.0)
            ms = np.convolve(d**2, np.ones(n) / n, mode="same")
            i = int(np.argmax(ms))
            if np.sqrt(ms[i]) > best["value"]:
                best = {"value": float(np.sqrt(ms[i])), "channel": name.removeprefix("meas_"),
                        "log": a.name, "t": float(t[i])}
    return best
