"""The declaration of an estimation problem: its segments (one per log or moving stretch: node
times, data, sigmas, guesses) and the shared and per-segment free parameters."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ocp.model import Model


@dataclass
class Segment:
    """One data set on its own time grid.

    Parameters
    ----------
    name : str
        Identifier (a log's name).
    mesh : numpy.ndarray
        Node times, strictly increasing (N + 1 values): measurements sit on ``mesh[1:]``.
    data : dict
        Measured quantity name -> N values at ``mesh[1:]`` (NaN where missing).
    sigma : dict
        Measured quantity name -> noise standard deviation (its unit).
    parameters : dict
        Fixed parameter values of this segment (override the model's defaults by name).
    guess : callable, optional
        Function of an array of times returning physical values of states, controls and
        algebraics by name (missing names start at zero).
    local_guess : dict
        First guess of this segment's local free parameters (physical).
    """

    name: str
    mesh: np.ndarray
    data: dict[str, np.ndarray]
    sigma: dict[str, float]
    parameters: dict[str, float] = field(default_factory=dict)
    guess: Callable[[np.ndarray], dict[str, np.ndarray]] | None = None
    local_guess: dict[str, float] = field(default_factory=dict)

    @property
    def n_intervals(self) -> int:
        """Number of mesh intervals N."""
        return len(self.mesh) - 1


@dataclass
class FitProblem:
    """Least-squares fit of ``model`` to ``segments``.

    Parameters
    ----------
    model : Model
        Time-domain model.
    segments : list of Segment
        The data sets.
    measured : tuple of str
        Model quantities (states, controls, algebraics or outputs) compared with the data, in
        this order; a segment may lack some (they are then not fitted there).
    free : dict
        Shared free parameter -> (lb, ub) physical bounds.
    local : dict
        Per-segment free parameter -> (lb, ub) physical bounds.
    regularisation : dict
        Control name -> weight ``w``: adds ``w * integral((u / scale)^2 dt)``.
    bounds : dict
        Variable name -> (lb, ub) overriding the declared bounds.
    hessian : str
        ``'exact'`` or ``'gauss-newton'``.
    degree : int
        Radau collocation degree.
    rates : tuple of str
        Those of ``measured`` whose data are the quantity's time derivative (its unit per second).
    priors : dict
        Free parameter (shared or local) -> (mean, sigma): a Gaussian prior, the term
        ``1/2 ((theta - mean) / sigma)^2`` in the objective (per segment for a local one); it
        enters the covariance as information ``1 / sigma^2`` and is not part of ``chi2``.
    """

    model: Model
    segments: list[Segment]
    measured: tuple[str, ...]
    free: dict[str, tuple[float, float]] = field(default_factory=dict)
    local: dict[str, tuple[float, float]] = field(default_factory=dict)
    regularisation: dict[str, float] = field(default_factory=dict)
    bounds: dict[str, tuple[float, float]] = field(default_factory=dict)
    hessian: str = "exact"
    degree: int = 3
    rates: tuple[str, ...] = ()
    priors: dict[str, tuple[float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        stray = [n for n in self.rates if n not in self.measured]
        if stray:
            raise ValueError(f"rates {stray} are not among the measured quantities")
        stray = [n for n in self.priors if n not in self.free and n not in self.local]
        if stray:
            raise ValueError(f"priors {stray} are not free parameters of the fit")
        bad = [n for n, (_, s) in self.priors.items() if not s > 0]
        if bad:
            raise ValueError(f"priors {bad} need a positive sigma")
