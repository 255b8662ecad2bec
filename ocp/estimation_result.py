"""What an estimation returns: the fit of each segment and the :class:`FitResult` (estimates,
covariance, chi^2 and the effective number of fitted values)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class SegmentFit:
    """The fitted run of one segment, at its measurement times (``mesh[1:]``).

    ``model`` and ``data`` hold the measured quantities (model value and measurement, NaN where
    not measured), ``residual`` the normalised residuals ``(model - data) / sigma``, ``channels``
    every state, control, algebraic and output of the fitted run, ``parameters`` the parameter
    vector the segment ran with (free ones at their estimates), by name.
    """

    name: str
    t: np.ndarray
    model: dict[str, np.ndarray]
    data: dict[str, np.ndarray]
    residual: dict[str, np.ndarray]
    sigma: dict[str, float]
    channels: dict[str, np.ndarray]
    parameters: dict[str, float]
    initial: dict[str, float]


@dataclass
class FitResult:
    """Estimates, their covariance, the fitted runs and the fit statistics.

    ``covariance`` is over ``names`` (shared free parameters by name, then each segment's local
    ones as ``'segment:parameter'``), physical units, for residuals of unit variance (the data's
    sigmas taken as true).  ``chi2`` is the sum of squared normalised residuals; ``n_free`` the
    effective number of fitted parameters (the trace of the hat matrix of the linearised fit:
    every input value, initial state and free parameter the data determine); ``dof`` the
    number of residuals less ``n_free``.
    """

    estimates: dict[str, float]
    names: list[str]
    covariance: np.ndarray
    segments: list[SegmentFit]
    chi2: float
    n_residuals: int
    n_free: float
    stats: dict
    warm: dict = field(default_factory=dict, repr=False)
    bounds: tuple | None = field(default=None, repr=False)   # (lbx, ubx) scaled, of the solve

    @property
    def dof(self) -> float:
        """Degrees of freedom of the residual."""
        return max(self.n_residuals - self.n_free, 1.0)

    @property
    def chi2_per_dof(self) -> float:
        """chi^2 per degree of freedom (about 1 when the model explains the data to its noise)."""
        return self.chi2 / self.dof

    def stderr(self, name: str) -> float:
        """Standard error of an estimate (``name`` or ``'segment:name'``)."""
        i = self.names.index(name)
        return float(np.sqrt(max(self.covariance[i, i], 0.0)))
