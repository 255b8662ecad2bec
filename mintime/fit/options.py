"""The settings of a correlation (:class:`Options`), all recorded in ``correlate.json``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ocp.errors import InputError
from mintime.fit.observations import BY_CHANNEL, OFFSET_PRIOR
from vehicle.candidates import catalogue
from vehicle.context import suggest


REFIT_TOP = 3            # candidates refitted after the ranking
MAX_JOBS = 256           # worker processes of the independent solves
VISIBLE = 1.0            # noise sigmas a finding must move some fitted channel by


@dataclass
class Options:
    """Settings of a correlation (see the module docstring)."""

    mesh_rate: float = 25.0
    degree: int = 3
    min_speed: float = 5.0
    threshold: float = 3.0
    min_duration: float = 0.3
    sigma: dict[str, float] = field(default_factory=dict)
    free: tuple[str, ...] = ()
    offsets: bool = True
    offset_prior: dict[str, float] = field(default_factory=dict)
    hessian: str = "exact"
    candidates: bool = False
    alpha: float = 0.01
    refit: int = REFIT_TOP
    add: str | None = None
    separate: bool = True
    own: tuple[str, ...] = ()
    jobs: int | None = None             # worker processes (None: ocp.parallel.jobs())

    def check_own(self) -> None:
        """InputError for an ``own`` (or ``add``) name that is no candidate, or for ``own``
        naming a candidate of the shared build."""
        cands = {c.name: c for c in catalogue()}
        for name in (*self.own, *([self.add] if self.add else [])):
            if name not in cands:
                raise InputError(f"unknown candidate effect {name!r}; candidates: "
                                 f"{', '.join(cands)}{suggest(name, cands)}")
        shared = [n for n in self.own if not cands[n].own_build]
        if shared:
            own = [n for n, c in cands.items() if c.own_build]
            raise InputError(f"--own {shared[0]}: this candidate is in the shared build and "
                             f"ranked anyway; --own takes the effects that add states "
                             f"({', '.join(own)})")

    def prior(self, channel: str) -> float:
        """The prior standard deviation of ``channel``'s sensor offset (SI)."""
        return float(self.offset_prior.get(channel, OFFSET_PRIOR[channel]))

    def check(self) -> None:
        """InputError for an option out of range."""
        for ch, val in self.offset_prior.items():
            if ch not in OFFSET_PRIOR:
                raise InputError(f"--offset-prior names {ch!r}; sensor offsets are fitted for "
                                 f"{', '.join(OFFSET_PRIOR)}")
            if isinstance(val, bool) or not isinstance(val, (int, float)) or \
                    not (np.isfinite(val) and val > 0):
                raise InputError(f"--offset-prior {ch}={val!r} must be a positive number "
                                 f"[{BY_CHANNEL[ch].unit}] (default {OFFSET_PRIOR[ch]:.3g})")
        if self.jobs is not None and (isinstance(self.jobs, bool) or
                                      not isinstance(self.jobs, int) or
                                      not 1 <= self.jobs <= MAX_JOBS):
            raise InputError(f"--jobs {self.jobs!r} is out of range; give 1 to {MAX_JOBS} "
                             "worker processes (default: the cores)")
        if not 2.0 <= self.mesh_rate <= 200.0:
            raise InputError(f"--mesh-rate {self.mesh_rate:g} Hz is out of range; give 2 to "
                             "200 Hz (default 25)")
        if self.degree not in (2, 3, 4, 5):
            raise InputError(f"collocation degree {self.degree!r} must be 2, 3, 4 or 5")
        if not 0.5 <= self.min_speed <= 30.0:
            raise InputError(f"--min-speed {self.min_speed:g} m/s is out of range; give 0.5 "
                             "to 30 m/s (default 5)")
        if not 1.0 <= self.threshold <= 20.0:
            raise InputError(f"--threshold {self.threshold:g} is out of range; give 1 to 20 "
                             "(in noise standard deviations, default 3)")
        if not 0.0 < self.min_duration <= 60.0:
            raise InputError(f"--min-duration {self.min_duration:g} s is out of range; give "
                             "(0, 60] s (default 0.3)")
        for ch, val in self.sigma.items():
            if ch not in BY_CHANNEL:
                raise InputError(f"--sigma names {ch!r}, which is not a fitted channel; "
                                 f"channels: {', '.join(BY_CHANNEL)}")
            if not (np.isfinite(val) and val > 0):
                raise InputError(f"--sigma {ch}={val!r} must be a positive number [SI unit of "
                                 f"{ch}: {BY_CHANNEL[ch].unit}]")
