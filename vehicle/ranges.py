"""Plausibility ranges of the vehicle file's numbers: hard (refuse) and soft (run, but warn).

The rule (``doc/develop.md``, issue 11): every numeric key of the vehicle file has

* a **hard** range -- what no Formula Student car can have, by physics or by orders of magnitude
  beyond every published FS figure.  A value outside it is an InputError naming the key, the
  value, the range and where the range comes from; it never reaches the solver (``mass = 1e30``
  made IPOPT run for minutes, ``cg_height = 1e-30`` solved into a car that cannot roll).
* a **soft** range -- the span of published FS cars.  A value outside it loads, and
  :func:`vehicle.parameters.load_vehicle` records a warning in ``VehicleSpec.warnings`` (printed
  by the run and written to summary.json).

A key's ``Param.lo``/``hi`` (declared by its effect module) still hold; the hard range here is
applied on top (the narrower wins).  Hardpoints are checked per coordinate.

Sources, quoted as tags in :data:`RANGES`:

* ``[figs]`` shared/reference/fs-vehicle-figures.md (TUM template, AMZ gotthard, UConn CT-16EV,
  Imperial IRG-EVX) and the cited lines of vehicle/data/default_car.toml;
* ``[FSAE]`` Formula SAE rules 2024: wheelbase >= 1525 mm (V.1.2), 80 kW EV power (EV.3.3),
  brake pedal designed for 2000 N (T.3.2);
* ``[phys]`` physics: a mass, a length, a stiffness, an efficiency is positive, an efficiency
  <= 1, a track fits inside the car's width; magnitudes 10-100 times outside every figure above
  are taken as a unit error (mm for m, g for kg, rpm for rad/s);
* ``[handbook]`` engineering handbooks (shear moduli of metals, brake pad friction,
  hydraulic bores); ``[Pacejka]`` Tyre and Vehicle Dynamics, 3rd ed. 2012 (tyre radii,
  stiffnesses, relaxation lengths ch. 7); ``[ISO 28580]`` rolling resistance coefficients.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Range", "RANGES", "HARDPOINT_RANGE", "range_of"]


@dataclass(frozen=True)
class Range:
    """Hard and soft plausibility range of one vehicle key (SI, closed intervals).

    Parameters
    ----------
    hard : (float, float)
        Refused outside.
    soft : (float, float)
        Warned outside (inside ``hard``).
    source : str
        Where the bounds come from (tags of the module docstring).
    """

    hard: tuple[float, float]
    soft: tuple[float, float]
    source: str

    def __post_init__(self) -> None:
        (hl, hh), (sl, sh) = self.hard, self.soft
        if not hl <= sl <= sh <= hh:
            raise ValueError(f"soft range {self.soft} must lie inside hard range {self.hard}")


def _axles(base: dict[str, Range]) -> dict[str, Range]:
    """``{'spring': r}`` -> ``{'spring_front': r, 'spring_rear': r}``."""
    return {f"{k}_{axle}": r for k, r in base.items() for axle in ("front", "rear")}


_LINKS = ("lower_front", "lower_rear", "upper_front", "upper_rear", "tie_rod", "push_rod")

RANGES: dict[str, Range] = {
    # chassis
    "mass": Range((50.0, 1000.0), (150.0, 450.0),
                  "[figs] 190 kg without to 347 kg with driver; [phys] 50 kg / 1 t no FS car"),
    "yaw_inertia": Range((5.0, 2000.0), (50.0, 400.0), "[figs] Iz 110-200 kg m^2"),
    "wheelbase": Range((1.0, 3.5), (1.525, 2.0), "[FSAE] V.1.2 >= 1525 mm; [figs] 1.525-1.60 m"),
    "cg_to_front_axle": Range((0.0, 3.5), (0.4, 1.2),
                              "[figs] 48-50 % front of a 1.53-1.60 m wheelbase"),
    "cg_height": Range((0.05, 1.0), (0.15, 0.4),
                       "[figs] 0.245-0.27 m; [phys] below 5 cm the car cannot hold its tyres"),
    "track_front": Range((0.5, 2.5), (1.0, 1.4), "[figs] 1.168-1.24 m"),
    "track_rear": Range((0.5, 2.5), (1.0, 1.4), "[figs] 1.15-1.194 m"),
    "width": Range((0.5, 3.0), (1.2, 1.7), "[figs] track + a 0.19 m tyre; [phys] >= track"),
    "speed_max": Range((5.0, 150.0), (20.0, 60.0), "[figs] FS cars top out at 30-40 m/s"),
    # driver
    "steering_wheel_max": Range((0.1, 6.3), (0.8, 3.2), "[figs] 90 deg (TUM); [phys] one turn"),
    "steering_rate_max": Range((0.1, 100.0), (2.0, 30.0), "[phys] 6-1700 deg/s a human hand"),
    "throttle_rate_max": Range((0.1, 1000.0), (2.0, 100.0), "[phys] 0-100 % in 10 ms .. 10 s"),
    "brake_force_max": Range((10.0, 10000.0), (300.0, 2500.0),
                             "[FSAE] T.3.2 pedal designed for 2000 N"),
    "brake_rate_max": Range((10.0, 1e6), (1000.0, 1e5), "[phys] full pedal in 1 ms .. 100 s"),
    "wheel_inertia": Range((0.01, 10.0), (0.1, 1.0), "[figs] Iyy 0.26 kg m^2 (TUM)"),
    # aero
    "air_density": Range((0.5, 1.5), (1.0, 1.3), "ISA 1.225 kg/m^3; 1.0 is ~2000 m altitude"),
    "cda": Range((0.1, 5.0), (0.8, 2.0), "[figs] CdA 1.36-1.56 m^2"),
    "cla": Range((-2.0, 10.0), (0.0, 5.0), "[figs] ClA 2.18-3.6 m^2 (negative: lift)"),
    "x_aero": Range((-1.0, 3.5), (0.0, 1.6), "[figs] 0.8 m behind the front axle (IRG)"),
    "h_aero": Range((0.0, 2.0), (0.0, 1.0), "[phys] a point on or above the car"),
    # brakes
    "pedal_ratio": Range((1.0, 15.0), (3.0, 7.0), "[handbook] FS pedal boxes 3-7"),
    "brake_balance_front": Range((0.0, 1.0), (0.5, 0.8), "[phys] a fraction; FS 0.55-0.7"),
    "pad_friction": Range((0.05, 1.0), (0.25, 0.6), "[figs] 0.35 (TUM); [handbook] 0.3-0.5"),
    **_axles({
        "master_cylinder_area": Range((1e-5, 5e-3), (1e-4, 8e-4),
                                      "[handbook] bores 11-32 mm (hard 3.6-80 mm)"),
        "caliper_piston_area": Range((1e-5, 1e-2), (2e-4, 2e-3),
                                     "[figs] 0.0005-0.0008 m^2 one side (TUM)"),
        "disc_radius": Range((0.02, 0.3), (0.06, 0.13), "[figs] 0.090-0.094 m inside 10 in rims"),
    }),
    # powertrain
    "motor_torque_max": Range((1.0, 5000.0), (10.0, 400.0),
                              "[figs] 21 N m hub motors (TUM) .. 230 N m EMRAX 228"),
    "motor_power_max": Range((1e3, 1e6), (1e4, 2.5e5), "[figs] 35 kW per hub .. 100 kW"),
    "motor_speed_max": Range((10.0, 5000.0), (300.0, 2500.0),
                             "[figs] 5500 rpm (EMRAX) .. 20 000 rpm (TUM hub motor)"),
    "motor_efficiency": Range((0.1, 1.0), (0.8, 0.99), "[figs] 0.90-0.95; [phys] <= 1"),
    "motor_inertia": Range((1e-5, 1.0), (1e-4, 0.1), "[figs] EMRAX 228 rotor 0.0383 kg m^2"),
    "gear_ratio": Range((0.5, 50.0), (2.0, 20.0), "[figs] 3.6-15.1"),
    "drivetrain_efficiency": Range((0.1, 1.0), (0.8, 0.99), "[figs] 0.92-0.95; [phys] <= 1"),
    "electric_power_limit": Range((1e3, 1e6), (1e4, 8e4), "[FSAE] EV.3.3 80 kW"),
    "locking_coefficient": Range((0.0, 1e5), (1.0, 1e4),
                                 "[phys] N m s/rad of a viscous lock; 1e5 is rigid"),
    # suspension
    **_axles({
        "unsprung_mass": Range((1.0, 200.0), (10.0, 60.0), "[figs] 2 x (4 + 3 + 3) kg per axle"),
        "roll_centre": Range((-0.5, 1.0), (-0.05, 0.15), "[figs] 63.5-88.9 mm (UConn)"),
        "spring": Range((100.0, 1e7), (1e4, 2e5), "[figs] 30-158 kN/m at the spring"),
        "motion_ratio": Range((0.05, 5.0), (0.4, 1.5), "[figs] 0.7-1.08"),
        "arb": Range((0.0, 1e7), (0.0, 2e5), "[figs] none (TUM) .. 12 kN/m; [phys] >= 0"),
        "arb_motion_ratio": Range((0.0, 5.0), (0.0, 1.5), "[chosen] as motion ratios, 0.6"),
        "ic_angle": Range((-0.7, 0.7), (-0.3, 0.3), "[phys] 0-17 deg ~ 0-100 % anti"),
        "camber": Range((-0.15, 0.15), (-0.07, 0.02), "[figs] -1.0 .. -1.25 deg"),
        "camber_gain": Range((-5.0, 5.0), (-2.0, 1.0), "[chosen] -0.35 rad/m; [phys] 5 rad/m "
                             "tilts the wheel 11 deg in 40 mm bump"),
        "toe": Range((-0.1, 0.1), (-0.03, 0.03), "[figs] -0.2 .. +0.5 deg"),
    }),
    "camber_scale": Range((0.0, 2.0), (0.5, 1.5), "[chosen] candidate, null 0: 1 the file"),
    "ic_angle_rear_drive": Range((-0.7, 0.7), (-0.3, 0.3), "[phys] as ic_angle_rear"),
    "unsprung_cg_height": Range((0.05, 0.6), (0.15, 0.3), "[Pacejka] about the wheel centre"),
    # compliance
    **{f"k_{axle}_{link}": Range((1e3, 1e10), (1e5, 1e9),
                                 "[phys] CFRP/steel links of 0.1-0.6 m: 1e6-1e8 N/m")
       for axle in ("front", "rear") for link in _LINKS},
    "shaft_shear_modulus": Range((1e8, 5e11), (2e10, 1e11),
                                 "[handbook] Al 26, Ti 44, steel 79 GPa"),
    "shaft_outer_diameter": Range((1e-3, 0.1), (0.01, 0.04), "[chosen] 20 mm steering shaft"),
    "shaft_inner_diameter": Range((0.0, 0.1), (0.0, 0.035), "[phys] < outer diameter"),
    "shaft_length": Range((0.01, 2.0), (0.2, 1.0), "[chosen] 0.5 m; [phys] inside the car"),
    "link_compliance_scale": Range((0.0, 10.0), (0.0, 3.0), "[chosen] candidate, null 1"),
    "steering_compliance_scale": Range((0.0, 10.0), (0.0, 3.0), "[chosen] candidate, null 1"),
    # steering
    "c_factor": Range((1e-3, 0.5), (0.01, 0.06), "[figs] 0.04 m rack per 90 deg (TUM)"),
    "steering_arm": Range((1e-3, 1.0), (0.03, 0.2), "[figs] 0.04 m rack per 30 deg (TUM)"),
    "ackermann": Range((-2.0, 2.0), (-0.5, 1.5), "[phys] fraction of full Ackermann"),
    # tyres
    "lambda_mu_x": Range((1e-3, 3.0), (0.5, 1.5), "[Pacejka] 4.3.2 scaling, 1: the file"),
    "lambda_mu_y": Range((1e-3, 3.0), (0.5, 1.5), "[Pacejka] 4.3.2 scaling, 1: the file"),
    "tyre_vertical_stiffness": Range((1e4, 1e7), (5e4, 5e5), "[Pacejka] FS 10-13 in: ~1e5 N/m"),
    "tyre_radius": Range((0.05, 0.6), (0.18, 0.28), "[figs] 0.196-0.231 m"),
    "lambda_load_sensitivity": Range((0.0, 3.0), (0.3, 2.0), "[chosen] candidate, null 1"),
    "relaxation_length_lateral": Range((0.01, 2.0), (0.05, 0.6), "[Pacejka] ch. 7: ~ radius"),
    "relaxation_length_longitudinal": Range((0.01, 2.0), (0.02, 0.6),
                                            "[Pacejka] ch. 7: ~ half the radius"),
    "rolling_resistance_coefficient": Range((0.0, 0.1), (0.0, 0.03),
                                            "[ISO 28580] 0.015-0.02 (course notes)"),
}

HARDPOINT_RANGE = Range((-2.0, 2.0), (-1.0, 1.0),
                        "[phys] a coordinate from the axle centre inside a car of <= 4 m; "
                        "[figs] TUM points within 0.62 m")


def range_of(name: str, kind: type = float) -> Range | None:
    """The range of parameter ``name`` (hardpoints ``hp_*``: per coordinate), None if none."""
    if name.startswith("hp_") and kind is list:
        return HARDPOINT_RANGE
    return RANGES.get(name)
