"""Forward simulation of a model in time: a CasADi integrator over its DAE, algebraics included.

``x' = f(x, u, z, p)``, ``0 = g(x, u, z, p)`` is integrated with IDAS (variable-order BDF, index-1
DAE) over a time grid on which the controls are piecewise constant.  :func:`add_planar_pose`
adds the position and heading of a body in the ground plane, so a simulated run can be compared
with a track.  Nothing here knows about cars.
"""

from __future__ import annotations

import contextlib
import os
import re

import casadi as ca
import numpy as np

from ocp.model import Model, ModelBuilder


class SimulationError(RuntimeError):
    """The integrator could not continue; ``t`` is where it stopped, ``reason`` the integrator's
    status, ``partial`` the channels up to there (as :func:`simulate` returns them)."""

    def __init__(self, t: float, reason: str, partial: dict | None = None):
        super().__init__(f"the integrator failed at t = {t:.4f} s: {reason}")
        self.t, self.reason, self.partial = t, reason, partial


@contextlib.contextmanager
def quiet_stderr():
    """Silence the C library's own messages on file descriptor 2 (SUNDIALS prints its errors
    there); the failure is reported as a :class:`SimulationError` instead."""
    try:
        saved, null = os.dup(2), os.open(os.devnull, os.O_WRONLY)
    except OSError:
        yield
        return
    try:
        os.dup2(null, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(null)


def add_planar_pose(model: Model, v_x: str = "v_x", v_y: str = "v_y",
                    yaw_rate: str = "psi_dot") -> Model:
    """``model`` with states ``x_pos``, ``y_pos`` [m] and ``psi`` [rad] (ISO 8855 ground axes):
    ``x' = v_x cos psi - v_y sin psi``, ``y' = v_x sin psi + v_y cos psi``, ``psi' = r``."""
    b = ModelBuilder(model.name + "_pose", model.independent)
    x = [b.state(v.name, v.unit, v.scale, v.lb, v.ub, v.doc) for v in model.states]
    pos = [b.state("x_pos", "m", 10.0, doc="position, ground x"),
           b.state("y_pos", "m", 10.0, doc="position, ground y"),
           b.state("psi", "rad", 1.0, doc="heading, ground axes")]
    u = [b.control(v.name, v.unit, v.scale, v.lb, v.ub, v.doc) for v in model.controls]
    z = [b.algebraic(v.name, v.unit, v.scale, v.lb, v.ub, v.doc) for v in model.algebraics]
    p = [b.parameter(v.name, v.unit, v.value, v.scale, v.doc) for v in model.parameters]
    args = [ca.vertcat(*a) for a in (x, u, z, p)]
    out = dict(zip(model.outputs.name_out(), model.outputs(*args)))
    states = dict(zip(model.names("states"), x))
    vx, vy, r = (out[k] if k in out else states[k] for k in (v_x, v_y, yaw_rate))
    xdot = model.f(*args)
    for i, xs in enumerate(x):
        b.set_der(xs, xdot[i])
    b.set_der(pos[0], vx * ca.cos(pos[2]) - vy * ca.sin(pos[2]))
    b.set_der(pos[1], vx * ca.sin(pos[2]) + vy * ca.cos(pos[2]))
    b.set_der(pos[2], r)
    res = model.g(*args)
    for i, c in enumerate(model.residuals):
        b.subject_to_eq(c.name, res[i], c.unit, c.scale)
    for c, e in zip(model.output_channels, model.outputs(*args)):
        b.output(c.name, e, c.unit, c.doc)
    b.meta.update(model.meta)
    return b.build()


def consistent_algebraics(model: Model, x, u, p, z_guess) -> np.ndarray:
    """Algebraic values solving ``g(x, u, z, p) = 0`` for given states (Newton from a guess)."""
    z = ca.SX.sym("z", len(model.algebraics))
    rf = ca.rootfinder("z0", "newton", ca.Function("g0", [z], [model.g(x, u, z, p)]))
    return np.array(rf(z_guess)).ravel()


def simulate(model: Model, x0: np.ndarray, z0: np.ndarray, p: np.ndarray, t: np.ndarray,
             u: np.ndarray, stop=None) -> dict[str, np.ndarray]:
    """Integrate from ``x0`` over the grid ``t`` with controls ``u[:, k]`` held on [t_k, t_k+1].

    Parameters
    ----------
    stop : callable, optional
        ``stop(t_k, states_k) -> bool`` (states by name) checked after each step, e.g. a lap
        completed.

    Returns
    -------
    dict
        ``t`` and every state, algebraic and output channel at the reached grid points.
    """
    nx, nu, nz = len(model.states), len(model.controls), len(model.algebraics)
    xs, us, zs = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("z", nz)
    ps = ca.SX.sym("p", len(model.parameters))
    dae = {"x": xs, "z": zs, "p": ca.vertcat(us, ps),
           "ode": model.f(xs, us, zs, ps), "alg": model.g(xs, us, zs, ps)}
    X, Z = [np.asarray(x0, float)], [consistent_algebraics(model, x0, u[:, 0], p, z0)]
    done, steps = 1, {}
    for k in range(len(t) - 1):
        dt = round(float(t[k + 1] - t[k]), 12)
        if dt not in steps:                 # one integrator per step length (usually one)
            steps[dt] = ca.integrator("step", "idas", dae, 0.0, dt,
                                      {"abstol": 1e-8, "reltol": 1e-8,
                                       "disable_internal_warnings": True})
        step = steps[dt]
        try:
            with quiet_stderr():
                res = step(x0=X[-1], z0=Z[-1], p=np.concatenate([u[:, k], p]))
        except RuntimeError as exc:
            msg = str(exc).strip().splitlines()[-1]
            status = re.search(r"IDA_[A-Z_]+", msg)
            raise SimulationError(float(t[k]), status.group(0) if status else msg,
                                  _channels(model, t[:done], X, Z, u, p)) from None
        X.append(np.array(res["xf"]).ravel())
        Z.append(np.array(res["zf"]).ravel())
        done = k + 2
        if stop is not None and stop(t[k + 1], dict(zip(model.names("states"), X[-1]))):
            break
    return _channels(model, t[:done], X, Z, u, p)


def _channels(model: Model, t, X, Z, u, p) -> dict[str, np.ndarray]:
    X, Z = np.array(X).T, np.array(Z).T
    U = u[:, :X.shape[1]] if u.shape[1] >= X.shape[1] else \
        np.hstack([u, u[:, -1:]])[:, :X.shape[1]]
    ch = {"t": np.asarray(t)}
    ch.update({v.name: X[i] for i, v in enumerate(model.states)})
    ch.update({v.name: Z[i] for i, v in enumerate(model.algebraics)})
    outs = model.outputs.map(X.shape[1])(X, U, Z, np.repeat(np.asarray(p)[:, None], X.shape[1], 1))
    outs = outs if isinstance(outs, (list, tuple)) else [outs]
    for name, val in zip(model.outputs.name_out(), outs):
        ch.setdefault(name, np.array(val).ravel())
    return ch
