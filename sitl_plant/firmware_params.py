"""The SITL firmware's parameter table: names of at most 16 characters, float values, ranges.

Every parameter is a MAVLink ``MAV_PARAM_TYPE_REAL32``.  The table holds four groups:

* ``VEH_*``: the vehicle's physical parameters (``sitl_plant.params.VehicleParams`` fields); a set
  rebuilds the plant's parameters in the running simulation.
* ``SIM_WIND_*``: wind, named as ArduPilot's SITL names it.  ``SIM_WIND_DIR`` is the direction the
  wind comes FROM, degrees clockwise from north (a 0 deg wind blows towards the south).
* ``COM_*`` / ``MPC_*`` / ``MIS_*`` / ``NAV_*``: failsafe and flight-mode settings (PX4 names).
* ``SR_*``: telemetry stream rates in Hz (0 = off), also changed by SET_MESSAGE_INTERVAL and
  REQUEST_DATA_STREAM.

A set outside the range, or a non-finite value, is refused (the value is unchanged); ``problem``
says why.  Combinations of ``VEH_*`` values are checked by ``sitl_plant.firmware.ranges``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from core.vehicle import VehicleParams

MAX_PARAM_ID_LEN = 16


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    min_value: float
    max_value: float
    description: str
    #: VehicleParams field this parameter mirrors, if any
    vehicle_field: str | None = None


# name -> (VehicleParams field, min, max)
VEHICLE_PARAM_FIELDS: dict[str, tuple[str, float, float]] = {
    "VEH_MASS_KG": ("mass_kg", 0.05, 50.0),
    "VEH_ARM_M": ("arm_length_m", 0.02, 5.0),
    "VEH_IXX": ("inertia_xx_kg_m2", 1e-6, 10.0),
    "VEH_IYY": ("inertia_yy_kg_m2", 1e-6, 10.0),
    "VEH_IZZ": ("inertia_zz_kg_m2", 1e-6, 10.0),
    "VEH_PROP_R_M": ("propeller_radius_m", 0.01, 2.0),
    "VEH_FOM": ("figure_of_merit", 0.05, 1.0),
    "VEH_ROTOR_J": ("rotor_inertia_kg_m2", 1e-8, 1.0),
    "VEH_MOT_R_OHM": ("motor_resistance_ohm", 1e-3, 100.0),
    "VEH_MOT_KE": ("motor_speed_constant_v_s_per_rad", 1e-5, 1.0),
    "VEH_MOT_KQ": ("motor_torque_constant_n_m_per_a", 1e-5, 1.0),
    "VEH_MOT_ETA": ("motor_efficiency", 0.05, 1.0),
    "VEH_KT": ("thrust_torque_constant_n_s2", 1e-5, 1.0),
    "VEH_GRAVITY": ("gravity_mps2", 0.1, 30.0),
    "VEH_ROTOR_D": ("rotor_drag_coefficient_n_m_s2", 1e-10, 1e-2),
    "VEH_RHO": ("air_density_kg_m3", 0.1, 2.0),
    "VEH_MOT_WMAX": ("max_motor_speed_rad_s", 10.0, 5000.0),
    "VEH_MOT_VMAX": ("max_motor_voltage_v", 1.0, 60.0),
    "VEH_CDA_H_M2": ("drag_area_horizontal_m2", 0.0, 5.0),
    "VEH_CDA_V_M2": ("drag_area_vertical_m2", 0.0, 5.0),
}

# Telemetry streams: parameter name -> (message name, default rate Hz)
STREAM_PARAMS: dict[str, tuple[str, float]] = {
    "SR_ATTITUDE": ("ATTITUDE", 50.0),
    "SR_ATT_QUAT": ("ATTITUDE_QUATERNION", 10.0),
    "SR_LOCAL_POS": ("LOCAL_POSITION_NED", 50.0),
    "SR_GLOBAL_POS": ("GLOBAL_POSITION_INT", 5.0),
    "SR_HIGHRES_IMU": ("HIGHRES_IMU", 50.0),
    "SR_SERVO_OUT": ("SERVO_OUTPUT_RAW", 10.0),
    "SR_ACT_STATUS": ("ACTUATOR_OUTPUT_STATUS", 10.0),
    "SR_SYS_STATUS": ("SYS_STATUS", 1.0),
    "SR_BATTERY": ("BATTERY_STATUS", 1.0),
    "SR_EXT_STATE": ("EXTENDED_SYS_STATE", 1.0),
    "SR_HOME": ("HOME_POSITION", 0.5),
    "SR_MIS_CURRENT": ("MISSION_CURRENT", 1.0),
    # GPS-shaped telemetry (sitl_plant.firmware.gps); the estimator stream of the other
    # personality is switched off at boot
    "SR_GPS_RAW": ("GPS_RAW_INT", 5.0),
    "SR_GPS2_RAW": ("GPS2_RAW", 0.0),
    "SR_VFR_HUD": ("VFR_HUD", 4.0),
    "SR_SYS_TIME": ("SYSTEM_TIME", 1.0),
    "SR_ALTITUDE": ("ALTITUDE", 1.0),
    "SR_ESTIMATOR": ("ESTIMATOR_STATUS", 1.0),
    "SR_EKF_STATUS": ("EKF_STATUS_REPORT", 1.0),
}

OTHER_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("SIM_WIND_SPD", 0.0, 0.0, 50.0, "mean wind speed, m/s"),
    ParamSpec("SIM_WIND_DIR", 180.0, -360.0, 360.0,
              "direction the wind comes FROM, deg clockwise from north"),
    ParamSpec("SIM_WIND_TURB", 0.0, 0.0, 20.0, "turbulence, standard deviation per axis, m/s"),
    ParamSpec("SIM_WIND_TC_S", 1.0, 0.01, 100.0, "turbulence correlation time, s"),
    ParamSpec("COM_OF_LOSS_T", 0.5, 0.05, 60.0, "setpoint loss timeout (failsafe), s"),
    ParamSpec("COM_OBL_DESC", 0.5, 0.1, 5.0, "failsafe descent speed, m/s"),
    ParamSpec("MPC_LAND_SPEED", 0.7, 0.1, 5.0, "landing descent speed, m/s"),
    ParamSpec("MIS_TAKEOFF_ALT", 2.5, 0.2, 100.0, "default takeoff altitude above home, m"),
    ParamSpec("NAV_ACC_RAD", 0.5, 0.05, 50.0, "mission waypoint acceptance radius, m"),
    ParamSpec("BAT_CAPACITY", 6000.0, 10.0, 100000.0, "battery capacity, mAh"),
    # setpoint limits (PX4 names and defaults; sitl_plant.firmware.limits)
    ParamSpec("MC_ROLLRATE_MAX", 220.0, 10.0, 1800.0, "roll rate setpoint limit, deg/s"),
    ParamSpec("MC_PITCHRATE_MAX", 220.0, 10.0, 1800.0, "pitch rate setpoint limit, deg/s"),
    ParamSpec("MC_YAWRATE_MAX", 200.0, 10.0, 1800.0, "yaw rate setpoint limit, deg/s"),
    ParamSpec("MPC_TILTMAX_AIR", 45.0, 5.0, 89.0, "tilt setpoint limit, deg"),
    ParamSpec("MPC_XY_VEL_MAX", 12.0, 0.5, 100.0, "horizontal speed setpoint limit, m/s"),
    ParamSpec("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 50.0, "climb speed setpoint limit, m/s"),
    ParamSpec("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 50.0, "descent speed setpoint limit, m/s"),
    ParamSpec("MPC_THR_MAX", 1.0, 0.1, 1.0, "collective thrust setpoint limit, fraction"),
    # the operating volume missions must stay in (sitl_plant.firmware.mission_check)
    ParamSpec("GF_MAX_HOR_DIST", 1000.0, 10.0, 100000.0,
              "mission items: largest horizontal distance from home, m"),
    ParamSpec("GF_MAX_VER_DIST", 500.0, 2.0, 10000.0,
              "mission items: largest altitude above home, m"),
)


def build_specs(params: VehicleParams) -> tuple[ParamSpec, ...]:
    specs: list[ParamSpec] = []
    for name, (fld, lo, hi) in VEHICLE_PARAM_FIELDS.items():
        specs.append(ParamSpec(name, float(getattr(params, fld)), lo, hi, f"VehicleParams.{fld}",
                               vehicle_field=fld))
    specs.extend(OTHER_PARAMS)
    for name, (msg, rate) in STREAM_PARAMS.items():
        specs.append(ParamSpec(name, rate, 0.0, 500.0, f"{msg} rate, Hz"))
    for s in specs:
        assert len(s.name) <= MAX_PARAM_ID_LEN, s.name
    return tuple(specs)


#: PARAM_SET carries a float32: a value this close (relative) to a range end is that end
FLOAT32_TOLERANCE = 1e-6


def _at_end(v: float, s: ParamSpec) -> float:
    """``v``, or the range end it equals within float32 rounding."""
    for end in (s.min_value, s.max_value):
        if abs(v - end) <= FLOAT32_TOLERANCE * abs(end):
            return end
    return v


class ParamTable:
    """Ordered float parameters with ranges.  ``set`` returns the stored value, or None
    when the name is unknown, the value not finite or outside the range (``problem``)."""

    def __init__(self, specs: tuple[ParamSpec, ...]) -> None:
        self.specs = specs
        self._index = {s.name: i for i, s in enumerate(specs)}
        self._values = [float(s.default) for s in specs]

    def __len__(self) -> int:
        return len(self.specs)

    def __contains__(self, name: str) -> bool:
        return name in self._index

    def names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.specs)

    def index(self, name: str) -> int | None:
        return self._index.get(name)

    def get(self, name: str) -> float:
        return self._values[self._index[name]]

    def at(self, index: int) -> tuple[str, float] | None:
        if 0 <= index < len(self.specs):
            return self.specs[index].name, self._values[index]
        return None

    def spec(self, name: str) -> ParamSpec:
        return self.specs[self._index[name]]

    def problem(self, name: str, value: float) -> str | None:
        """Why ``value`` cannot be stored in ``name`` (unknown, not a number, out of range)."""
        i = self._index.get(name)
        if i is None:
            return f"unknown parameter {name}"
        try:
            v = float(value)
        except (TypeError, ValueError):
            return f"{name}: not a number"
        if not math.isfinite(v):
            return f"{name}: {v} is not finite"
        s = self.specs[i]
        if not s.min_value <= _at_end(v, s) <= s.max_value:
            return f"{name}={v:g} outside {s.min_value:g}..{s.max_value:g}"
        return None

    def set(self, name: str, value: float) -> float | None:
        """Store ``value``; None (nothing changed) when ``problem`` finds one."""
        if self.problem(name, value) is not None:
            return None
        i = self._index[name]
        v = _at_end(float(value), self.specs[i])
        self._values[i] = v
        return v

    def as_dict(self) -> dict[str, float]:
        return {s.name: v for s, v in zip(self.specs, self._values, strict=True)}

    def vehicle_params(self, base: VehicleParams) -> VehicleParams:
        """``base`` with every VEH_* value applied."""
        changes = {
            s.vehicle_field: v
            for s, v in zip(self.specs, self._values, strict=True)
            if s.vehicle_field is not None
        }
        return base.replace(**changes)
