"""Significance of a candidate effect that survives a misfitting model.

The score statistic and the refit's chi^2 drop of :mod:`mintime.fit.correlate` are chi^2 with one
degree of freedom when the residuals are white noise of the estimated sigmas.  A model that
misfits one channel -- a throttle channel with no noise, a motor torque read 2 % high --
leaves that channel's residuals several times their sigma.  Taken at face value, any candidate
that lets the fit trade that channel against the others looks like a large chi^2 drop (a
brake balance of 0.5983 against 0.6, "significant" at a drop of 82 with chi^2/dof at 7).

The remedy is quasi-likelihood with a dispersion per channel (McCullagh & Nelder, *Generalized
Linear Models*, 2nd ed., §9.2; the "residual variance ratio" of weighted least squares): each
channel ``c`` gets ``phi_c = max(1, chi^2_c / (n_c (dof / n)))``, its residual variance over the
one the fit's degrees of freedom leave (``dof / n`` the share of the ``n`` residuals not used by
fitted values), and its residuals count with weight ``1 / phi_c``:

* the score statistic becomes ``(sum_c s_c / phi_c)^2 / sum_c (S_c / phi_c)``, with ``s_c`` and
  ``S_c`` the channel's share of the score ``sum s_i r_i`` and of the information
  ``sum s_i^2`` (``s_i`` the candidate's signature: the change of normalised residual ``i`` per
  unit change of its magnitude, everything else re-optimised);
* a refit's chi^2 drop becomes ``sum_c (chi^2_c(base) - chi^2_c(refit)) / phi_c``, the dispersion
  from the refit's residuals (with the effect fitted, a channel that only carried the effect is
  back at its noise and keeps its full weight);
* the interval widens by the square root of the information ratio.

``phi_c >= 1``, so neither statistic is ever larger than the white-noise one: on logs whose
residuals are white the false-alarm rate stays at most alpha.  A channel that misfits keeps
its say only in proportion to how well it fits.

A second, practical rule (:func:`largest_change`): an effect that moves no fitted channel by
more than its noise anywhere -- the largest mean over :data:`WINDOW` seconds of
``|refit - base| / sigma`` is below 1 -- changes no prediction a test could check, and is not
reported as a finding however significant.
"""

from __future__ import annotations

import numpy as np

WINDOW = 0.2    # s: window of the moving mean in :func:`largest_change`


def residual_vector(segments: list, measured: tuple[str, ...]) -> np.ndarray:
    """The normalised residuals of fitted ``segments`` (``SegmentFit``) in the row order of the
    fit's residual Jacobian: segment by segment, node by node, measured quantity by quantity;
    NaN where a quantity is not measured."""
    parts = []
    for sf in segments:
        block = np.full((len(sf.t), len(measured)), np.nan)
        for j, name in enumerate(measured):
            if name in sf.residual:
                block[:, j] = sf.residual[name]
        parts.append(block.ravel())
    return np.concatenate(parts) if parts else np.zeros(0)


def channel_dispersion(residual: np.ndarray, n_channels: int, dof_share: float) -> np.ndarray:
    """``phi_c`` of every channel (module docstring) from a :func:`residual_vector`;
    ``dof_share``: the fit's degrees of freedom per residual.  1 for a channel not fitted."""
    r = residual.reshape(-1, n_channels)
    ok = np.isfinite(r)
    n = ok.sum(axis=0)
    chi2 = np.where(ok, r, 0.0) ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = chi2.sum(axis=0) / (n * max(dof_share, 1e-9))
    return np.where(n > 0, np.maximum(np.nan_to_num(phi, nan=1.0), 1.0), 1.0)


def _by_channel(values: np.ndarray, n_channels: int) -> np.ndarray:
    return np.nansum(values.reshape(-1, n_channels), axis=0)


def scaled_statistic(signature: np.ndarray, residual: np.ndarray, phi: np.ndarray
                     ) -> tuple[float, float]:
    """The score statistic with channel dispersions ``phi`` and the ratio of the white
    information to the scaled one (the factor on the variance of the magnitude)."""
    sig = np.nan_to_num(np.asarray(signature, float))
    r = np.nan_to_num(residual)
    s_c, S_c = _by_channel(sig * r, len(phi)), _by_channel(sig**2, len(phi))
    info = float(np.sum(S_c / phi))
    if not info > 0:
        return 0.0, 1.0
    return float(np.sum(s_c / phi) ** 2 / info), float(np.sum(S_c) / info)


def scaled_drop(base: np.ndarray, refit: np.ndarray, phi: np.ndarray) -> float:
    """A refit's chi^2 drop with channel dispersions ``phi`` (residual vectors of both fits)."""
    d = _by_channel(np.nan_to_num(base) ** 2 - np.nan_to_num(refit) ** 2, len(phi))
    return float(np.sum(d / phi))


def largest_change(base: list, refit: list, window: float = WINDOW) -> dict:
    """The largest change of a fitted channel between two fits (``base``, ``refit``: their
    ``SegmentFit`` lists), in noise sigmas: ``value``, the peak of ``|refit - base| / sigma``
    averaged over ``window`` seconds (a single node's change is not a prediction), with the
    channel, log and time where it is."""
    best = {"value": 0.0, "channel": None, "log": None, "t": None}
    for a, b in zip(base, refit):
        t = np.asarray(a.t, float)
        if len(t) < 2:
            continue
        n = max(1, int(round(window / float(np.median(np.diff(t))))))
        for name in a.model:
            if name not in b.model:
                continue
            d = np.abs(b.model[name] - a.model[name]) / a.sigma[name]
            d = np.where(np.isfinite(a.data[name]), d, 0.0)
            ms = np.convolve(d, np.ones(n) / n, mode="same")
            i = int(np.argmax(ms))
            if ms[i] > best["value"]:
                best = {"value": float(ms[i]), "channel": name.removeprefix("meas_"),
                        "log": a.name, "t": float(t[i])}
    return best
