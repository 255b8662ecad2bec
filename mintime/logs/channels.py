"""The channels of a log: names and SI units, the units a file may give and their factors,
the names loggers use, plausible magnitudes; the :class:`Log` a file is read into."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ocp.errors import InputError
from vehicle.context import G


WHEELS = ("fl", "fr", "rl", "rr")
CHANNELS: dict[str, tuple[str, str]] = {
    "time": ("s", "time"),
    "speed": ("m/s", "speed over ground"),
    "ax": ("m/s^2", "longitudinal acceleration, body axes at the CG, gravity removed"),
    "ay": ("m/s^2", "lateral acceleration, body axes at the CG, gravity removed (left +)"),
    "yaw_rate": ("rad/s", "yaw rate (left +)"),
    "steering_wheel_angle": ("rad", "steering wheel angle (left +)"),
    "throttle": ("1", "throttle pedal, 0..1"),
    "brake_pedal_force": ("N", "brake pedal force"),
    **{f"wheel_speed_{w}": ("rad/s", f"wheel spin rate {w}") for w in WHEELS},
    "x": ("m", "position x, ground frame"),
    "y": ("m", "position y, ground frame"),
    "motor_torque": ("N m", "torque at the motor shaft"),
    "brake_pressure_front": ("Pa", "front brake line pressure"),
    "brake_pressure_rear": ("Pa", "rear brake line pressure"),
    **{f"suspension_travel_{w}": ("m", f"suspension travel {w} (bump +)") for w in WHEELS},
    "roll_rate": ("rad/s", "roll rate about x"),
    "pitch_rate": ("rad/s", "pitch rate about y"),
    "sideslip": ("rad", "side-slip angle of the CG"),
}
REQUIRED: tuple[str, ...] = ("time", "speed", "steering_wheel_angle")
REQUIRED_ONE_OF: tuple[str, ...] = ("ay", "yaw_rate")  # at least one of these
MIN_RATE = 10.0  # Hz
SOURCE_FORMATS = ("mintime", "motec", "aim", "mdf")
_KIND = {"time": "time", "speed": "speed", "ax": "acceleration", "ay": "acceleration",
         "yaw_rate": "rate", "roll_rate": "rate", "pitch_rate": "rate",
         "steering_wheel_angle": "angle", "sideslip": "angle", "throttle": "fraction",
         "brake_pedal_force": "force", "x": "length", "y": "length", "motor_torque": "torque",
         "brake_pressure_front": "pressure", "brake_pressure_rear": "pressure",
         **{f"wheel_speed_{w}": "rate" for w in WHEELS},
         **{f"suspension_travel_{w}": "length" for w in WHEELS}}
UNITS: dict[str, dict[str, float]] = {  # kind of channel -> {unit: factor to SI}
    "time": {"s": 1.0, "ms": 1e-3},
    "speed": {"m/s": 1.0, "km/h": 1 / 3.6, "mph": 0.44704},
    "acceleration": {"m/s^2": 1.0, "g": G},
    "angle": {"rad": 1.0, "deg": math.pi / 180},
    "rate": {"rad/s": 1.0, "deg/s": math.pi / 180, "rpm": 2 * math.pi / 60},
    "fraction": {"1": 1.0, "%": 0.01},
    "force": {"N": 1.0, "kN": 1e3, "kg": G, "lbf": 4.4482216152605},
    "pressure": {"Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "mbar": 1e2,
                 "psi": 6894.757293168},
    "length": {"m": 1.0, "cm": 1e-2, "mm": 1e-3},
    "torque": {"N m": 1.0, "kN m": 1e3},
}
_SPELLINGS = {  # other spellings (compared lower-case without spaces, dots, '*', '·') -> unit
    "sec": "s", "msec": "ms", "kph": "km/h", "kmh": "km/h", "km/hr": "km/h", "kmph": "km/h",
    "mps": "m/s", "m/s/s": "m/s^2", "m/s2": "m/s^2", "ms^-2": "m/s^2", "ms-2": "m/s^2",
    "degrees": "deg", "degree": "deg", "radians": "rad", "deg/sec": "deg/s", "dps": "deg/s",
    "rad/sec": "rad/s", "rev/min": "rpm", "1/min": "rpm", "-": "1", "ratio": "1",
    "kgf": "kg", "nm": "N m", "knm": "kN m", "n": "N", "kn": "kN",
}
_EXTRA_LINEAR_SPEED = "a linear speed (km/h, mph, m/s) with tyre_radius"


def _unit_key(unit: str) -> str:
    """A unit as compared: lower case, no spaces, dots, '*' or '·', '²' as '^2', '°' as 'deg'."""
    key = unit.strip().lower().replace("²", "^2").replace("°", "deg").replace("º", "deg")
    return re.sub(r"[\s.*·]", "", key)


_UNIT_LOOKUP = {_unit_key(u): u for table in UNITS.values() for u in table}
_UNIT_LOOKUP.update({_unit_key(k): v for k, v in _SPELLINGS.items()})
ALIASES: dict[str, tuple[str, ...]] = {  # earlier names win when a file has several
    "time": ("Time", "Elapsed Time", "Session Time", "t"),
    "speed": ("Ground Speed", "Corr Speed", "GPS Speed", "Vehicle Speed", "Speed"),
    "ax": ("G Force Long", "G Long", "Longitudinal Acceleration", "Accel Long", "Long Accel",
           "InlineAcc", "Accel Longitudinal", "a_x"),
    "ay": ("G Force Lat", "G Lat", "Lateral Acceleration", "Accel Lat", "Lat Accel",
           "LateralAcc", "Accel Lateral", "a_y"),
    "yaw_rate": ("Yaw Rate", "Gyro Z", "Yaw Velocity", "psi_dot"),
    "roll_rate": ("Roll Rate", "Gyro X"),
    "pitch_rate": ("Pitch Rate", "Gyro Y"),
    "steering_wheel_angle": ("Steering Wheel Angle", "Steered Angle", "Steering Angle",
                             "Steer Angle", "Steering", "delta_sw"),
    "throttle": ("Throttle Pos", "Throttle Pedal", "TPS", "Throttle Position", "Throttle",
                 "Accel Pedal Pos", "APPS", "Throttle pct"),
    "brake_pedal_force": ("Brake Pedal Force", "Brake Force", "Pedal Force", "f_brake_pedal"),
    "motor_torque": ("Motor Torque", "Motor Trq", "t_motor"),
    "brake_pressure_front": ("Brake Pres Front", "Brake Pressure Front", "Brake Pres F",
                             "Brake Pressure F", "Brake Press Front", "p_brake_front"),
    "brake_pressure_rear": ("Brake Pres Rear", "Brake Pressure Rear", "Brake Pres R",
                            "Brake Pressure R", "Brake Press Rear", "p_brake_rear"),
    "x": ("Position X", "Pos X"),
    "y": ("Position Y", "Pos Y"),
    "sideslip": ("Sideslip", "Side Slip", "Sideslip Angle", "Body Slip Angle",
                 "Vehicle Slip Angle", "beta"),
}
_CORNER_WORDS = {"fl": ("FL", "Front Left", "LF"), "fr": ("FR", "Front Right", "RF"),
                 "rl": ("RL", "Rear Left", "LR"), "rr": ("RR", "Rear Right")}
for _w, _words in _CORNER_WORDS.items():
    ALIASES[f"wheel_speed_{_w}"] = tuple(f"{base} {c}" for c in _words for base in (
        "Wheel Speed", "Wheel Spd", "WheelSpeed")) + (f"Speed {_words[0]}", f"omega_{_w}")
    ALIASES[f"suspension_travel_{_w}"] = tuple(f"{base} {c}" for c in _words for base in (
        "Damper Pos", "Damper Position", "Susp Pos", "Suspension Travel", "Damper Travel")) + (
        f"z_{_w}",)


def _name_key(name: str) -> str:
    """A column or channel name as compared: lower case without spaces, '_' or '-'."""
    return re.sub(r"[\s_\-]", "", name.strip().lower())


_ALIAS_LOOKUP: dict[str, tuple[str, int]] = {}
for _ch, _names in ALIASES.items():
    for _rank, _alias in enumerate(_names):
        _ALIAS_LOOKUP.setdefault(_name_key(_alias), (_ch, _rank))
_CHANNEL_KEYS = {_name_key(c): c for c in CHANNELS}


class LogWarning(UserWarning):
    """Something in a log that was repaired or left out: it is also kept in :attr:`Log.warnings`."""


@dataclass
class Log:
    """One uninterrupted piece of a measured log, uniformly sampled, in SI units.

    Attributes
    ----------
    name : str
        The file's stem, with ``_partK`` (K from 1) when the file was split into pieces.
    path : Path or None
        The file it came from.
    t : numpy.ndarray
        Uniform sample times in s, starting at the first kept sample's time (not shifted to 0).
    channels : dict
        mintime channel name -> SI values on ``t`` (``time`` itself is not included).
    units : dict
        SI unit of each channel in ``channels``.
    source_format : str
        ``'mintime'``, ``'motec'``, ``'aim'`` or ``'mdf'``.
    sample_rate : float
        Hz, ``1 / (t[1] - t[0])``.
    warnings : list of str
        Every warning about the file and about this piece.
    excluded : dict
        Channel -> why it was left out (constant, saturated, mostly missing).
    comments : list of str
        The ``#`` lines before the header of a mintime CSV, without the ``#``.
    column_names : dict
        mintime channel (``time`` included) -> the column (or MDF channel) it came from.
    meta : dict
        A logger export's header block (``Venue``, ``Driver``, ``Session`` ...), as text.
    """

    name: str
    path: Path | None
    t: np.ndarray
    channels: dict[str, np.ndarray]
    units: dict[str, str]
    source_format: str
    sample_rate: float
    warnings: list[str] = field(default_factory=list)
    excluded: dict[str, str] = field(default_factory=dict)
    comments: list[str] = field(default_factory=list)
    column_names: dict[str, str] = field(default_factory=dict)
    meta: dict[str, str] = field(default_factory=dict)


def _accepted_units(channel: str) -> list[str]:
    accepted = list(UNITS[_KIND[channel]])
    return accepted + [_EXTRA_LINEAR_SPEED] if channel.startswith("wheel_speed_") else accepted


def _canonical_unit(channel: str, unit: str) -> str | None:
    """The unit of :data:`UNITS` a spelling stands for, if it is one this channel accepts."""
    canon = _UNIT_LOOKUP.get(_unit_key(unit))
    if canon in UNITS[_KIND[channel]]:
        return canon
    if channel.startswith("wheel_speed_") and canon in UNITS["speed"]:
        return canon
    return None


def _si_factor(channel: str, unit: str, tyre_radius: float | None, where: str) -> float:
    """Factor from ``unit`` to the channel's SI unit; ``where`` names the file and column."""
    if not unit.strip():
        return 1.0
    canon = _canonical_unit(channel, unit)
    if canon is None:
        raise InputError(f"{where} ({channel}): unknown unit {_shown(unit)}; units accepted for "
                         f"{channel}: {', '.join(_accepted_units(channel))}. Fix the header or "
                         f"give the unit in a channel map")
    if canon in UNITS[_KIND[channel]]:
        return UNITS[_KIND[channel]][canon]
    if tyre_radius is None:
        raise InputError(f"{where} ({channel}): a linear wheel speed in {_shown(unit)}; converting "
                         f"it to rad/s needs the tyre radius: pass tyre_radius (m) to the reader")
    return UNITS["speed"][canon] / tyre_radius


def _cut(text: str, limit: int = 60) -> str:
    """``text`` cut to ``limit`` characters, '...' marking the cut."""
    return text if len(text) <= limit else text[:limit] + "..."


def _shown(value: Any, limit: int = 60) -> str:
    """``repr(value)``, cut to ``limit`` characters (a message stays one readable line)."""
    return _cut(repr(value), limit)
