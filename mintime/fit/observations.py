"""What a log's channels measure: each channel as an output of the model (``meas_<channel>``),
with its sensor offset and the offset's prior; the sensors added to a model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.errors import InputError
from ocp.model import Model, Var, extend
from ocp.simulate import add_planar_pose


WHEELS = ("fl", "fr", "rl", "rr")


@dataclass(frozen=True)
class Observation:
    """A log channel and the model quantity it measures (``offset``: the name of a constant
    sensor-offset parameter fitted per log, or None); ``floor``: the smallest sigma [SI] (the
    channel's resolution), ``lateral``: its sign follows the turn's direction; ``rate``: the
    channel is the time derivative of the quantity (a gyro on an angle the model computes)."""

    channel: str
    quantity: str
    unit: str
    floor: float
    offset: str | None = None
    lateral: bool = False
    rate: bool = False


OBSERVATIONS: tuple[Observation, ...] = (
    Observation("speed", "speed", "m/s", 0.005),
    Observation("ax", "a_x", "m/s^2", 0.005, "offset_ax"),
    Observation("ay", "a_y", "m/s^2", 0.005, "offset_ay", lateral=True),
    Observation("yaw_rate", "psi_dot", "rad/s", 1e-4, "offset_yaw_rate", lateral=True),
    Observation("steering_wheel_angle", "delta_sw", "rad", 2e-4, "offset_steering",
                lateral=True),
    Observation("throttle", "throttle", "-", 1e-3),
    Observation("brake_pedal_force", "f_brake_pedal", "N", 0.5),
    *(Observation(f"wheel_speed_{w}", f"omega_{w}", "rad/s", 0.01) for w in WHEELS),
    Observation("x", "x_pos", "m", 0.005),
    Observation("y", "y_pos", "m", 0.005),
    Observation("motor_torque", "t_motor", "N m", 0.1),
    Observation("brake_pressure_front", "p_brake_front", "Pa", 1e3),
    Observation("brake_pressure_rear", "p_brake_rear", "Pa", 1e3),
    *(Observation(f"suspension_travel_{w}", f"z_{w}", "m", 1e-5) for w in WHEELS),
    Observation("sideslip", "beta", "rad", 1e-4, lateral=True),
    # The rates of the quasi-static roll and pitch angles (vehicle.load_transfer): right for
    # inputs slower than the roll and pitch modes; a fast transient shows as a failing stretch.
    Observation("roll_rate", "phi", "rad/s", 1e-4, lateral=True, rate=True),
    Observation("pitch_rate", "theta", "rad/s", 1e-4, rate=True),
)
BY_CHANNEL = {o.channel: o for o in OBSERVATIONS}
# Gaussian priors of the sensor offsets (standard deviation, SI, by log channel): the size a
# real offset has.  An IMU mounted within 1 deg of level sees 0.17 m/s^2 of gravity on a_x or
# a_y, plus a MEMS bias of ~0.05 m/s^2: 0.3 m/s^2; an automotive MEMS gyro's bias is within
# ~1 deg/s: 0.03 rad/s; a steering encoder is zeroed on the car within 1-2 deg: 2 deg.  The
# offsets' bounds are OFFSET_BOUND of these, so that no offset can absorb a manoeuvre (a
# circle's a_y of 3 m/s^2 or more); one that ends on its bound is reported as a finding.
OFFSET_PRIOR = {"ax": 0.3, "ay": 0.3, "yaw_rate": 0.03, "steering_wheel_angle": np.radians(2.0)}
OFFSET_BOUND = 5.0


def measurement_model(model: Model, channels: set[str], offsets: bool = True) -> Model:
    """The time-domain vehicle model with the sensors of ``channels``: outputs ``meas_<channel>``
    (the measured quantity plus, where the sensor has one, its offset parameter
    ``offset_<...>``, default 0), and the ground pose (``x_pos``, ``y_pos``, ``psi``) when the
    log has a position."""
    if channels & {"x", "y"}:
        model = add_planar_pose(model)
    obs = [BY_CHANNEL[c] for c in sorted(channels, key=list(BY_CHANNEL).index)]

    params = tuple(Var(o.offset, o.unit, 1.0, doc=f"sensor offset of {o.channel}", value=0.0)
                   for o in obs if o.offset and offsets)

    def outputs(q):
        out = {}
        for o in obs:
            if o.quantity not in q:
                raise InputError(f"the log has {o.channel}, but this car's model has no "
                                 f"{o.quantity}; remove the channel or switch on the effect "
                                 "that provides it")
            expr = q[o.quantity] + (q[o.offset] if o.offset and offsets else 0)
            out[f"meas_{o.channel}"] = (expr, o.unit.removesuffix("/s") if o.rate else o.unit)
        return out
    return _extend(model, params, outputs)


def _extend(model, params, outputs):
    return extend(model, params, outputs, name=model.name + "_sensors")


OFFSET_OF = {o.offset: o for o in OBSERVATIONS if o.offset}
