"""A correlation's result (:class:`Correlation`) and the error of a fit that did not converge."""

from __future__ import annotations

from dataclasses import dataclass, field

from ocp.errors import SolveError
from mintime.fit.options import Options
from ocp.estimation_result import FitResult


@dataclass
class Correlation:
    """A fit of the model to logs and what it says: figures per log and channel, the stretches
    where the model fails, residuals over the operating envelope."""

    fit: FitResult
    logs: list
    options: Options
    mesh: dict
    channels: dict = field(default_factory=dict)
    per_log: dict = field(default_factory=dict)
    stretches: list = field(default_factory=list)
    envelope: dict = field(default_factory=dict)
    findings: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    candidates: list = field(default_factory=list)
    verdict: dict = field(default_factory=dict)
    added: dict = field(default_factory=dict)
    catalogue: list = field(default_factory=list)


class FitNotConverged(SolveError):
    """IPOPT did not converge on a fit: the message names the logs that failed, their status
    and the stretches where the last iterate misfits; ``corr`` is the analysis of that last
    iterate (not a result: no file is written from it)."""

    def __init__(self, message: str, corr: "Correlation"):
        super().__init__(message)
        self.corr = corr
