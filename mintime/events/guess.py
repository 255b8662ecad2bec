"""A first guess for the solver: the quasi-steady speed profile of a point mass on the line.

Forward-backward integration of a friction-circle point mass (the classic quasi-steady lap
simulation, course notes "lap-time simulation"): the speed is capped by ``v^2 |kappa| <= mu g`` in
corners, raised from the start with the longitudinal grip left over and lowered before corners
the same way.  Only a starting point for IPOPT: the optimum does not depend on it.
"""

from __future__ import annotations

import numpy as np

from vehicle.context import G


def speed_profile(s: np.ndarray, kappa: np.ndarray, mu: float, v_start: float | None,
                  v_max: float, closed: bool, drive=None) -> np.ndarray:
    """Point-mass speed [m/s] at ``s`` (``v_start`` None: free, e.g. a closed lap).

    ``drive(v)`` is the largest forward acceleration the powertrain gives [m/s^2] (default: the
    friction limit only); braking is friction-limited.
    """
    v_lim = np.minimum(np.sqrt(mu * G / np.maximum(np.abs(kappa), 1e-6)), v_max)
    ds = np.diff(s)
    laps = 2 if closed else 1
    v = v_lim.copy()
    for _ in range(laps):
        if v_start is not None:
            v[0] = min(v_start, v[0])
        for i in range(len(ds)):
            v[i + 1] = min(v[i + 1], _step(v[i], kappa[i], mu, ds[i], drive))
        for i in range(len(ds) - 1, -1, -1):
            v[i] = min(v[i], _step(v[i + 1], kappa[i], mu, ds[i], None))
        if closed:
            v[0] = v[-1] = min(v[0], v[-1])
    return v


def _step(v: float, kappa: float, mu: float, ds: float, drive) -> float:
    """Speed after ``ds`` of acceleration with the grip the cornering leaves."""
    lat = min((v * v * abs(kappa)) / (mu * G), 1.0)
    a = mu * G * np.sqrt(1.0 - lat * lat)
    if drive is not None:
        a = min(a, drive(v))
    return float(np.sqrt(v * v + 2.0 * a * ds))


def mirrored(sol, source, target, run_up: float, mirror):
    """Guess from a solution with the stretch ``[target.s_start - run_up, target.s_end]``
    replaced by the mirror image of the same stretch before ``source`` (the skid-pad's left
    circle driven as its right one, reflected).

    ``sol``: a :class:`ocp.solution.Solution` of the event; ``source``, ``target``: timed
    segments (``s_start``, ``s_end``) of equal length; ``mirror(name) -> (name', sign)``: the
    reflection of a variable (``vehicle.symmetry.mirror``).  The time ``t`` is shifted so that it
    stays continuous: inside the stretch it runs as the source's, after it the original's plus
    the difference of the two stretches' durations.
    """
    offset = target.s_start - source.s_start
    lo, hi = target.s_start - run_up, target.s_end

    def at(name, s):
        return np.interp(s, sol.s, sol.channels[name])

    def guess(s):
        s = np.asarray(s, float)
        inside = (s >= lo) & (s <= hi)
        out = {}
        for name in sol.channels:
            other, sign = mirror(name)
            if name == "t" or other not in sol.channels:
                out[name] = at(name, s)
                continue
            out[name] = np.where(inside, sign * at(other, s - offset), at(name, s))
        if "t" in sol.channels:
            t_src = at("t", s - offset) - at("t", lo - offset)
            gain = (at("t", hi - offset) - at("t", lo - offset)) - (at("t", hi) - at("t", lo))
            out["t"] = np.where(s < lo, at("t", s),
                                np.where(inside, at("t", lo) + t_src, at("t", s) + gain))
        return out
    return guess
