"""The SITL "firmware": a quad-rotor plant behind a MAVLink 2 endpoint, driven by any clock.

Time is owned by the caller: ``step_until(t_s)`` / ``advance(dt_s)`` run the on-board loop in
ticks of ``1 / onboard_rate_hz`` (default 250 Hz), each tick integrating the physics at
``physics_rate_hz`` (default 1 kHz) with the motor voltages held.  Frames come in through
``handle_frame(bytes)`` and go out through ``outgoing()``; ``sitl_plant.vehicle_runner`` pairs
them with transports and a real-time clock.  Nothing here reads the wall clock.

Modes are reported as PX4 does (autopilot MAV_AUTOPILOT_PX4, custom_mode = main << 16 | sub << 24)
so that MAVSDK decodes them; setpoints drive the vehicle in OFFBOARD mode.  The on-board
controller (``sitl_plant.control_types.OnboardController``) is injected; without one only motor
setpoints (and disarmed idling) are possible.  See docs/VEHICLE.md for the full interface.

Sensors (``sitl_plant.sensors``) stand between the plant and the telemetry: LOCAL_POSITION_NED,
GLOBAL_POSITION_INT and ATTITUDE(_QUATERNION) report the motion-capture sensor, HIGHRES_IMU and
ATTITUDE's body rates the IMU (noise + bias, specific force), ACTUATOR_OUTPUT_STATUS the motor
speed sensor, SYS_STATUS / BATTERY_STATUS the battery model.  Each sensor has its own Generator
spawned from the injected one; ``VehicleConfig.sensor_noise=False`` zeroes every noise and bias,
so the telemetry equals the truth at each sensor's sample instant.  The on-board loops (the
injected controller, supervision, missions) read the ground truth, not the sensors: a SITL
short-cut for the estimator a real autopilot would run, documented in docs/VEHICLE.md.

The on-board tick has two halves, ``before_physics()`` (supervision, controller -> volts,
wind) and ``after_physics()`` (truth, sensors, telemetry), so that ``sitl_plant.fleet.Fleet``
can step many vehicles' physics in one batched kernel call between them.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum
from typing import Protocol

import numpy as np

from links import mavlink as mv
from sitl_plant import kernels
from sitl_plant.control_types import (
    AttitudeTarget,
    MotorTarget,
    OnboardController,
    PositionTarget,
    StateEstimate,
    Target,
)
from sitl_plant.errors import PlantConfigError
from sitl_plant.firmware_params import STREAM_PARAMS, ParamTable, build_specs
from sitl_plant.model import Truth
from sitl_plant.params import VehicleParams
from sitl_plant.plant import Plant, make_model
from sitl_plant.sensors import (
    Battery,
    BatteryConfig,
    BatteryReading,
    Imu,
    ImuConfig,
    ImuReading,
    Mocap,
    MocapConfig,
    MocapReading,
    MotorSpeedConfig,
    MotorSpeedReading,
    MotorSpeedSensor,
    PlantSample,
)

log = logging.getLogger(__name__)

EARTH_RADIUS_M = 6378137.0
FORCE_DISARM_MAGIC = 21196.0
GROUND_TOLERANCE_M = 0.05
TOUCHDOWN_HOLD_S = 0.5
MISSION_RETRY_S = 1.0
MISSION_MAX_RETRIES = 5
#: PX4 v1.14.0 release, encoded as PX4 does (major << 24 | minor << 16 | patch << 8 | type)
FLIGHT_SW_VERSION = (1 << 24) | (14 << 16) | (0 << 8) | 0xFF
#: Earth's magnetic field (gauss, NED) used for HIGHRES_IMU's magnetometer (mid latitudes)
MAG_FIELD_NED_GAUSS = np.array([0.21, 0.01, 0.43])
CAPABILITIES = (
    mv.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mv.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mv.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mv.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mv.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mv.MAV_PROTOCOL_CAPABILITY_MAVLINK2
)


class FlightMode(Enum):
    """The vehicle's modes and their PX4 encoding (main mode, sub mode)."""

    POSCTL = (3, 0)
    OFFBOARD = (6, 0)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)
    AUTO_MISSION = (4, 4)
    AUTO_LAND = (4, 6)

    @property
    def custom_mode(self) -> int:
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @classmethod
    def from_px4(cls, main: int, sub: int) -> FlightMode | None:
        for m in cls:
            if m.value == (main, sub):
                return m
        if main == 4 and sub == 0:
            return cls.AUTO_LOITER
        return None


class WindModel(Protocol):
    def velocity_ned_mps(self, t_s: float) -> np.ndarray: ...


WindFactory = Callable[[float, float, float, float, np.random.Generator], WindModel]


class ParamWind:
    """Wind from the SIM_WIND_* parameters: a mean from ``from_deg`` plus first-order
    Gauss-Markov turbulence (std ``turbulence_mps`` per horizontal axis, correlation ``tc_s``),
    advanced on each call from the injected generator."""

    def __init__(self, speed_mps: float, from_deg: float, turbulence_mps: float, tc_s: float,
                 rng: np.random.Generator) -> None:
        to = math.radians(from_deg) + math.pi
        self.mean_ned_mps = np.array([speed_mps * math.cos(to), speed_mps * math.sin(to), 0.0])
        self.turbulence_mps = float(turbulence_mps)
        self.tc_s = float(tc_s)
        self._rng = rng
        self._gust = np.zeros(3)
        self._t: float | None = None

    def velocity_ned_mps(self, t_s: float) -> np.ndarray:
        if self.turbulence_mps > 0.0:
            dt = 0.0 if self._t is None else max(0.0, t_s - self._t)
            a = math.exp(-dt / self.tc_s)
            self._gust = a * self._gust + self.turbulence_mps * math.sqrt(1 - a * a) * (
                self._rng.standard_normal(3) * np.array([1.0, 1.0, 0.5])
            )
        self._t = t_s
        return self.mean_ned_mps + self._gust


@dataclass(frozen=True)
class VehicleConfig:
    """Firmware settings that are not MAVLink parameters."""

    model: str = "full"
    system_id: int = 1
    component_id: int = 1
    physics_rate_hz: float = 1000.0
    onboard_rate_hz: float = 250.0
    home_lat_deg: float = 47.397742
    home_lon_deg: float = 8.545594
    home_alt_m: float = 488.0
    signing_key: bytes | None = None
    #: armed in POSCTL / LOITER, a fresh setpoint switches to OFFBOARD (for simple GCS loops)
    offboard_on_setpoint: bool = False
    heartbeat_rate_hz: float = 1.0
    #: False: every sensor's noise and bias are zero (telemetry = truth at the sample instants)
    sensor_noise: bool = True
    imu: ImuConfig = ImuConfig()
    mocap: MocapConfig = MocapConfig()
    motor_speed: MotorSpeedConfig = MotorSpeedConfig()
    battery: BatteryConfig = BatteryConfig()
    #: where the vehicle stands at boot, on the ground (NED from home, m)
    start_north_m: float = 0.0
    start_east_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("physics_rate_hz", "onboard_rate_hz", "heartbeat_rate_hz"):
            if not getattr(self, name) > 0:
                raise PlantConfigError(f"{name} must be > 0", name)
        if self.onboard_rate_hz > self.physics_rate_hz:
            raise PlantConfigError("onboard_rate_hz must not exceed physics_rate_hz",
                                   "onboard_rate_hz")
        for name in ("system_id", "component_id"):
            if not 1 <= getattr(self, name) <= 255:
                raise PlantConfigError(f"{name} must be 1..255", name)
        for name in ("start_north_m", "start_east_m"):
            if not math.isfinite(getattr(self, name)):
                raise PlantConfigError(f"{name} must be finite", name)

    def sensor_configs(self) -> tuple[ImuConfig, MocapConfig, MotorSpeedConfig, BatteryConfig]:
        """The sensors' configs as flown: with ``sensor_noise`` off, noise and bias zeroed."""
        if self.sensor_noise:
            return self.imu, self.mocap, self.motor_speed, self.battery
        zero3 = (0.0, 0.0, 0.0)
        return (
            dataclasses.replace(self.imu, gyro_noise_rad_s=0.0, gyro_bias_rad_s=zero3,
                                gyro_bias_walk_rad_s_per_sqrt_s=0.0, accel_noise_mps2=0.0,
                                accel_bias_mps2=zero3, accel_bias_walk_mps2_per_sqrt_s=0.0),
            dataclasses.replace(self.mocap, position_noise_m=0.0, attitude_noise_rad=0.0),
            dataclasses.replace(self.motor_speed, noise_rad_s=0.0),
            dataclasses.replace(self.battery, voltage_noise_v=0.0),
        )


#: the order in which the sensors' Generators are spawned from the vehicle's (fixed: a
#: vehicle's noise depends on its seed only)
SENSOR_STREAMS = ("imu", "mocap", "mocap_velocity", "motor_speed", "battery")


@dataclass
class _Upload:
    count: int
    sysid: int
    compid: int
    items: list = field(default_factory=list)
    last_request_t: float = 0.0
    retries: int = 0


VEHICLE_COUNTERS = (
    "messages_handled",
    "not_for_us",
    "ignored_messages",
    "handler_errors",
    "invalid_setpoint",
    "clamped_setpoint",
    "rejected_no_controller",
    "unknown_param",
    "param_rejected",
    "unsupported_command",
    "commands_accepted",
    "commands_denied",
    "controller_fault",
    "failsafe_events",
    "mission_items_received",
)

# REQUEST_DATA_STREAM groups (MAV_DATA_STREAM_*), as ArduPilot groups its streams.
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    1: ("SR_HIGHRES_IMU",),
    2: ("SR_SYS_STATUS", "SR_EXT_STATE", "SR_MIS_CURRENT"),
    3: ("SR_SERVO_OUT",),
    4: ("SR_ACT_STATUS",),
    6: ("SR_LOCAL_POS", "SR_GLOBAL_POS"),
    10: ("SR_ATTITUDE", "SR_ATT_QUAT"),
    12: ("SR_BATTERY", "SR_HOME"),
}
_MSG_TO_STREAM = {msg: name for name, (msg, _) in STREAM_PARAMS.items()}


def _finite(*values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


def _clamp_int(value: float, lo: int, hi: int) -> int:
    if not math.isfinite(value):
        return lo if value < 0 else hi
    return int(min(max(round(value), lo), hi))


class Vehicle:
    """A SITL quad-rotor with a MAVLink endpoint.  See the module docstring and docs/VEHICLE.md."""

    def __init__(
        self,
        params: VehicleParams,
        controller: OnboardController | None = None,
        config: VehicleConfig | None = None,
        rng: np.random.Generator | None = None,
        wind_factory: WindFactory | None = None,
        signing_time_s: Callable[[], float] | None = None,
    ) -> None:
        self.config = config or VehicleConfig()
        self.base_params = params
        self.controller = controller
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._wind_factory: WindFactory = wind_factory or ParamWind
        self.codec = mv.MavlinkCodec(
            self.config.system_id, self.config.component_id, self.config.signing_key,
            signing_time_s=signing_time_s,
        )
        self.params = ParamTable(build_specs(params))
        self.model = make_model(self.config.model)
        ratio = self.config.physics_rate_hz / self.config.onboard_rate_hz
        self._substeps = max(1, int(round(ratio)))
        self.physics_dt_s = 1.0 / self.config.physics_rate_hz
        self.tick_s = self._substeps * self.physics_dt_s
        x0 = self.model.initial_state(params, position_ned_m=(
            self.config.start_north_m, self.config.start_east_m, params.ground_down_m))
        self.plant = Plant(self.model, params, x0, dt_s=self.physics_dt_s)
        self._ticks = 0
        self.counters: dict[str, int] = dict.fromkeys(VEHICLE_COUNTERS, 0)
        self._out: list[bytes] = []
        self.statustexts: list[str] = []
        # flight state
        self.armed = False
        self.mode = FlightMode.POSCTL
        self.failsafe = False
        self._hold_ned_m = np.array(x0[:3], dtype=float)
        self._hold_yaw_rad = 0.0
        self._ramp_start_t = 0.0
        self._ramp_start_down_m = 0.0
        self._goal_down_m = 0.0
        self._touchdown_since: float | None = None
        self._setpoint: Target | None = None
        self._setpoint_t = -math.inf
        self.volts = np.zeros(4)
        self._packed_plant: Plant | None = None
        self._packed = np.zeros(0)
        sl = self.model.layout.slices
        self._fast_truth_slices = (
            tuple(sl[n] for n in ("position_ned_m", "velocity_ned_mps", "quaternion",
                                  "rates_frd_rad_s", "motor_speed_rad_s"))
            if self.model.name == "full" else None)
        # sensors, battery
        self._truth = self._plant_truth()
        self._prev_vel = np.array(self._truth.velocity_ned_mps, dtype=float)
        self._build_sensors()
        # mission
        self.mission: list[dict] = []
        self.mission_current = 0
        self._upload: _Upload | None = None
        # telemetry schedule
        self._next_due: dict[str, float] = {}
        self._next_heartbeat = 0.0
        self._update_stream_rates()
        self._rebuild_wind()

    # ---- public time interface ---------------------------------------------------------------
    @property
    def t_s(self) -> float:
        return self._ticks * self.tick_s

    def step_until(self, t_s: float) -> None:
        """Run whole on-board ticks while they end at or before ``t_s``."""
        while (self._ticks + 1) * self.tick_s <= t_s + 1e-9:
            self._tick()

    def advance(self, dt_s: float) -> None:
        self.step_until(self.t_s + dt_s)

    def outgoing(self) -> list[bytes]:
        """Frames produced since the last call (telemetry, replies), oldest first."""
        out, self._out = self._out, []
        return out

    def truth(self) -> Truth:
        """Ground truth (NED / FRD), separate from what MAVLink reports."""
        return self._truth

    def all_counters(self) -> dict[str, int]:
        """Vehicle counters and the codec's (prefixed ``mavlink_``)."""
        d = dict(self.counters)
        d.update({f"mavlink_{k}": v for k, v in self.codec.counters.items()})
        return d

    @property
    def vehicle_params(self) -> VehicleParams:
        return self.plant.params

    @property
    def wind_ned_mps(self) -> np.ndarray:
        return np.array(self._wind_now, dtype=float)

    @property
    def landed(self) -> bool:
        t = self._truth
        return bool(t.position_ned_m[2] >= self.plant.params.ground_down_m - GROUND_TOLERANCE_M
                    and abs(t.velocity_ned_mps[2]) < 0.3)

    def _plant_truth(self) -> Truth:
        """``plant.truth()``; for the full model the same quantities in scalar code (the
        numpy version costs ~35 us a tick; tests/test_vehicle_sensors.py compares them)."""
        if self._fast_truth_slices is None:
            return self.plant.truth()
        x = self.plant.x
        sp, sv, sq, sr, sw = self._fast_truth_slices
        q = x[sq].copy()
        w, qx, qy, qz = q.tolist()
        euler = np.array([
            math.atan2(2 * (w * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy)),
            math.asin(min(max(2 * (w * qy - qz * qx), -1.0), 1.0)),
            math.atan2(2 * (w * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz)),
        ])
        return Truth(position_ned_m=x[sp].copy(), velocity_ned_mps=x[sv].copy(), quaternion=q,
                     euler_rad=euler, rates_frd_rad_s=x[sr].copy(),
                     motor_speed_rad_s=x[sw].copy())

    @property
    def substeps(self) -> int:
        """Physics steps per on-board tick."""
        return self._substeps

    @property
    def next_tick_end_s(self) -> float:
        return (self._ticks + 1) * self.tick_s

    @property
    def packed_params(self) -> np.ndarray:
        """The plant's parameters packed for ``sitl_plant.kernels`` (rebuilt with the plant)."""
        if self._packed_plant is not self.plant:
            drag = bool(getattr(self.plant.model, "with_drag", False))
            self._packed = kernels.pack_params(self.plant.params, thesis_drag=drag)
            self._packed_plant = self.plant
        return self._packed

    # ---- the on-board tick --------------------------------------------------------------------
    def _tick(self) -> None:
        volts, wind = self.before_physics()
        self.plant.step(volts, wind, self._substeps)
        self.after_physics()

    def before_physics(self) -> tuple[np.ndarray, np.ndarray]:
        """First half of a tick: supervision, on-board controller; returns (volts, wind NED)
        to hold over the tick's ``substeps`` physics steps of ``physics_dt_s``."""
        t = self.t_s
        self._supervise(t)
        self.volts = self._motor_command(t)
        self._wind_now = np.asarray(self._wind.velocity_ned_mps(t), dtype=float)
        return self.volts, self._wind_now

    def after_physics(self) -> None:
        """Second half of a tick, once ``self.plant`` holds the state at the tick's end."""
        self._ticks += 1
        self._truth = self._plant_truth()
        self._sample_sensors()
        self._telemetry(self.t_s)

    def _estimate(self, t: float) -> StateEstimate:
        tr = self._truth  # fresh arrays every tick (Plant.truth builds them)
        return StateEstimate(
            t_s=t,
            position_ned_m=tr.position_ned_m,
            velocity_ned_mps=tr.velocity_ned_mps,
            quaternion=tr.quaternion,
            euler_rad=tr.euler_rad,
            rates_frd_rad_s=tr.rates_frd_rad_s,
            motor_speed_rad_s=tr.motor_speed_rad_s,
        )

    def _active_target(self, t: float) -> Target | None:
        p = self.params
        if self.failsafe:
            return PositionTarget(None, np.array([0.0, 0.0, p.get("COM_OBL_DESC")]),
                                  self._hold_yaw_rad)
        if self.mode is FlightMode.OFFBOARD:
            return self._setpoint
        if self.mode in (FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_LAND):
            speed = 1.0 if self.mode is FlightMode.AUTO_TAKEOFF else p.get("MPC_LAND_SPEED")
            sign = -1.0 if self.mode is FlightMode.AUTO_TAKEOFF else 1.0
            down = self._ramp_start_down_m + sign * speed * (t - self._ramp_start_t)
            down = max(down, self._goal_down_m) if sign < 0 else min(down, self._goal_down_m)
            vel = 0.0 if down == self._goal_down_m else sign * speed
            pos = np.array([self._hold_ned_m[0], self._hold_ned_m[1], down])
            return PositionTarget(pos, np.array([0.0, 0.0, vel]), self._hold_yaw_rad)
        return PositionTarget(self._hold_ned_m.copy(), np.zeros(3), self._hold_yaw_rad)

    def _motor_command(self, t: float) -> np.ndarray:
        vmax = self.plant.params.max_motor_voltage_v
        if not self.armed:
            return np.zeros(4)
        target = self._active_target(t)
        if isinstance(target, MotorTarget):
            return np.clip(target.volts, 0.0, vmax)
        if target is None or self.controller is None:
            if self.failsafe or self.mode is FlightMode.AUTO_LAND:
                # no on-board controller: level, slightly below hover thrust
                return np.full(4, 0.95 * self.plant.params.hover_voltage_v)
            return self.volts if target is None else np.zeros(4)
        try:
            volts = np.asarray(self.controller.update(t, self._estimate(t), target), dtype=float)
            if volts.shape != (4,) or not np.all(np.isfinite(volts)):
                raise ValueError("controller returned a non-finite or mis-shaped output")
        except Exception:
            self.counters["controller_fault"] += 1
            log.exception("on-board controller failed")
            return np.zeros(4)
        return np.clip(volts, 0.0, vmax)

    def _build_sensors(self) -> None:
        imu, mocap, motor, battery = self.config.sensor_configs()
        battery = dataclasses.replace(battery, capacity_mah=self.params.get("BAT_CAPACITY"))
        rngs = dict(zip(SENSOR_STREAMS, self.rng.spawn(len(SENSOR_STREAMS)), strict=True))
        self.imu = Imu(imu, rngs["imu"])
        self.mocap = Mocap(mocap, rngs["mocap"])
        self._mocap_velocity_rng = rngs["mocap_velocity"]
        #: velocity noise of a motion-capture system that differentiates its positions
        self.mocap_velocity_noise_mps = math.sqrt(2.0) * mocap.position_noise_m * mocap.rate_hz
        self.motor_speed_sensor = MotorSpeedSensor(motor, rngs["motor_speed"])
        self.battery = Battery(battery, self.plant.params, rngs["battery"])
        self.imu_reading: ImuReading
        self.mocap_reading: MocapReading
        self.mocap_velocity_ned_mps = np.zeros(3)
        self.motor_speed_reading: MotorSpeedReading
        self.battery_reading: BatteryReading
        self._sample_sensors()  # every reading exists from t = 0

    def _sample_sensors(self) -> None:
        """Feed the sensors the state at the end of the tick.  The specific force is the mean
        over the tick (delta-v / dt - g, in body axes at the tick's end), as an IMU's
        delta-velocity output gives it.  Sensors faster than the on-board rate sample once per
        tick."""
        tr = self._truth
        p = self.plant.params
        vel = np.asarray(tr.velocity_ned_mps, dtype=float)
        acc_ned = (vel - self._prev_vel) / self.tick_s
        acc_ned[2] -= p.gravity_mps2
        self._prev_vel = vel
        f_frd = _quat_to_rot(tr.quaternion).T @ acc_ned
        sample = PlantSample(self.t_s, tr, f_frd, self.volts)
        r = self.imu.update(sample)
        if r is not None:
            self.imu_reading = r
        r = self.mocap.update(sample)
        if r is not None:
            self.mocap_reading = r
            self.mocap_velocity_ned_mps = vel.copy()
            if self.mocap_velocity_noise_mps > 0:
                self.mocap_velocity_ned_mps += (self.mocap_velocity_noise_mps
                                                * self._mocap_velocity_rng.normal(size=3))
        r = self.motor_speed_sensor.update(sample)
        if r is not None:
            self.motor_speed_reading = r
        r = self.battery.update(sample)
        if r is not None:
            self.battery_reading = r

    @property
    def battery_current_a(self) -> float:
        return self.battery_reading.current_a

    @property
    def battery_consumed_mah(self) -> float:
        return self.battery.drawn_mah

    # ---- supervision: failsafe, takeoff / land / mission progress -----------------------------
    def _supervise(self, t: float) -> None:
        p = self.params
        if self._upload is not None and t - self._upload.last_request_t > MISSION_RETRY_S:
            up = self._upload
            if up.retries >= MISSION_MAX_RETRIES:
                self._emit("MISSION_ACK", target_system=up.sysid, target_component=up.compid,
                           type=mv.MAV_MISSION_OPERATION_CANCELLED, mission_type=0)
                self._upload = None
            else:
                up.retries += 1
                self._request_item(t)
        if not self.armed:
            self.failsafe = False
            return
        if (self.mode is FlightMode.OFFBOARD and not self.failsafe
                and t - self._setpoint_t > p.get("COM_OF_LOSS_T")):
            self.failsafe = True
            self.counters["failsafe_events"] += 1
            self._hold_yaw_rad = float(self._truth.euler_rad[2])
            self._status(mv.MAV_SEVERITY_CRITICAL, "Failsafe: setpoints lost, descending")
        if self.mode is FlightMode.AUTO_TAKEOFF:
            if abs(self._truth.position_ned_m[2] - self._goal_down_m) < 0.15:
                self._hold_ned_m = np.array([self._hold_ned_m[0], self._hold_ned_m[1],
                                             self._goal_down_m])
                self._set_mode(FlightMode.AUTO_LOITER, t, keep_hold=True)
                self._status(mv.MAV_SEVERITY_INFO, "Takeoff complete")
        elif self.mode is FlightMode.AUTO_MISSION:
            self._mission_progress(t)
        if self.mode is FlightMode.AUTO_LAND or self.failsafe:
            if self.landed:
                if self._touchdown_since is None:
                    self._touchdown_since = t
                elif t - self._touchdown_since >= TOUCHDOWN_HOLD_S:
                    self._disarm("Landed, disarmed")
            else:
                self._touchdown_since = None

    def _disarm(self, why: str) -> None:
        self.armed = False
        self.failsafe = False
        self._touchdown_since = None
        if self.mode in (FlightMode.AUTO_LAND, FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_MISSION):
            self.mode = FlightMode.AUTO_LOITER
        self._status(mv.MAV_SEVERITY_INFO, why)

    def _set_mode(self, mode: FlightMode, t: float, keep_hold: bool = False) -> None:
        if not keep_hold:
            self._hold_ned_m = np.array(self._truth.position_ned_m, dtype=float)
            self._hold_yaw_rad = float(self._truth.euler_rad[2])
        self._touchdown_since = None
        if mode is FlightMode.AUTO_LAND:
            self._start_ramp(t, self.plant.params.ground_down_m + 1.0)
        self.mode = mode
        self.failsafe = False

    def _start_ramp(self, t: float, goal_down_m: float) -> None:
        self._ramp_start_t = t
        self._ramp_start_down_m = float(self._truth.position_ned_m[2])
        self._goal_down_m = float(goal_down_m)

    def _mission_progress(self, t: float) -> None:
        if not self.mission or self.mission_current >= len(self.mission):
            self._set_mode(FlightMode.AUTO_LOITER, t)
            return
        item = self.mission[self.mission_current]
        cmd = item["command"]
        if cmd == mv.MAV_CMD_NAV_LAND:
            self._emit("MISSION_ITEM_REACHED", seq=self.mission_current)
            self._set_mode(FlightMode.AUTO_LAND, t)
            return
        target = self._item_ned(item)
        if target is None or cmd not in (mv.MAV_CMD_NAV_WAYPOINT, mv.MAV_CMD_NAV_TAKEOFF,
                                         mv.MAV_CMD_NAV_LOITER_UNLIM):
            self._advance_mission()
            return
        self._hold_ned_m = target
        if cmd == mv.MAV_CMD_NAV_LOITER_UNLIM:
            return
        radius = item["param2"] if cmd == mv.MAV_CMD_NAV_WAYPOINT and item["param2"] > 0 else (
            self.params.get("NAV_ACC_RAD"))
        if np.linalg.norm(self._truth.position_ned_m - target) <= radius:
            self._emit("MISSION_ITEM_REACHED", seq=self.mission_current)
            self._advance_mission()

    def _advance_mission(self) -> None:
        self.mission_current += 1
        self._emit_mission_current()

    def _item_ned(self, item: dict) -> np.ndarray | None:
        """NED target of a mission item (NaN lat/lon: current horizontal position)."""
        frame = item["frame"]
        cur = self._truth.position_ned_m
        z = float(item["z"])
        if frame in (mv.MAV_FRAME_LOCAL_NED,):
            n, e = item["x"] * 1e-4, item["y"] * 1e-4
            return np.array([n, e, z])
        if frame not in (mv.MAV_FRAME_GLOBAL, mv.MAV_FRAME_GLOBAL_INT,
                         mv.MAV_FRAME_GLOBAL_RELATIVE_ALT, mv.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT):
            return None
        if item["x"] == 0 and item["y"] == 0:
            n, e = cur[0], cur[1]
        else:
            n, e = self._latlon_to_ne(item["x"] * 1e-7, item["y"] * 1e-7)
        rel = frame in (mv.MAV_FRAME_GLOBAL_RELATIVE_ALT, mv.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
        down = -z if rel else -(z - self.config.home_alt_m)
        if not _finite(n, e, down):
            return None
        return np.array([n, e, down])

    def _latlon_to_ne(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        c = self.config
        n = math.radians(lat_deg - c.home_lat_deg) * EARTH_RADIUS_M
        e = math.radians(lon_deg - c.home_lon_deg) * EARTH_RADIUS_M * math.cos(
            math.radians(c.home_lat_deg))
        return n, e

    def _ne_to_latlon(self, n: float, e: float) -> tuple[float, float]:
        c = self.config
        lat = c.home_lat_deg + math.degrees(n / EARTH_RADIUS_M)
        lon = c.home_lon_deg + math.degrees(
            e / (EARTH_RADIUS_M * math.cos(math.radians(c.home_lat_deg))))
        return lat, lon

    # ---- incoming -----------------------------------------------------------------------------
    def handle_frame(self, data: bytes) -> None:
        """Decode and act on one datagram / frame(s).  Never raises; see ``all_counters()``."""
        try:
            msgs = self.codec.decode(data)
        except Exception:  # the codec never raises; belt and braces
            self.counters["handler_errors"] += 1
            return
        for m in msgs:
            try:
                self._dispatch(m)
            except Exception:
                self.counters["handler_errors"] += 1
                log.debug("error handling %s", m.get_type(), exc_info=True)

    def _for_us(self, m) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        if ts not in (0, self.config.system_id) or tc not in (0, self.config.component_id):
            self.counters["not_for_us"] += 1
            return False
        return True

    def _dispatch(self, m) -> None:
        name = m.get_type()
        handler = _HANDLERS.get(name)
        if handler is None:
            self.counters["ignored_messages"] += 1
            return
        if name not in ("PING", "TIMESYNC", "HEARTBEAT") and not self._for_us(m):
            return
        self.counters["messages_handled"] += 1
        handler(self, m)

    def _on_heartbeat(self, m) -> None:
        pass

    def _on_ping(self, m) -> None:
        if m.target_system != 0:  # a reply to someone's ping, not a request
            return
        self._emit("PING", time_usec=m.time_usec, seq=m.seq,
                   target_system=m.get_srcSystem(), target_component=m.get_srcComponent())

    def _on_timesync(self, m) -> None:
        if m.tc1 != 0:
            return
        self._emit("TIMESYNC", tc1=int(self.t_s * 1e9), ts1=m.ts1)

    # ---- commands ------------------------------------------------------------------------------
    def _on_command_long(self, m) -> None:
        p = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
        self._command(m, int(m.command), p)

    def _on_command_int(self, m) -> None:
        p = [m.param1, m.param2, m.param3, m.param4, m.x * 1e-7, m.y * 1e-7, m.z]
        self._command(m, int(m.command), p)

    def _command(self, m, command: int, p: list[float]) -> None:
        result, after = self._run_command(command, p, m.get_srcSystem(), m.get_srcComponent())
        if result == mv.MAV_RESULT_ACCEPTED:
            self.counters["commands_accepted"] += 1
        elif result == mv.MAV_RESULT_UNSUPPORTED:
            self.counters["unsupported_command"] += 1
        else:
            self.counters["commands_denied"] += 1
        self._emit("COMMAND_ACK", command=command, result=result, progress=0, result_param2=0,
                   target_system=m.get_srcSystem(), target_component=m.get_srcComponent())
        if after is not None:
            after()

    def _run_command(self, cmd: int, p: list[float], sysid: int, compid: int):
        t = self.t_s
        ok, denied = mv.MAV_RESULT_ACCEPTED, mv.MAV_RESULT_DENIED
        if cmd == mv.MAV_CMD_COMPONENT_ARM_DISARM:
            if not _finite(p[0]):
                return denied, None
            if p[0] >= 0.5:
                if not self.armed:
                    if self.mode is FlightMode.OFFBOARD and (
                            t - self._setpoint_t > self.params.get("COM_OF_LOSS_T")):
                        return denied, None
                    self.armed = True
                    if self.controller is not None:
                        self.controller.reset()
                    if self.mode is FlightMode.OFFBOARD:
                        self._hold_ned_m = np.array(self._truth.position_ned_m, dtype=float)
                    else:
                        self._set_mode(self.mode if self.mode is not FlightMode.AUTO_LAND
                                       else FlightMode.AUTO_LOITER, t)
                    self._status(mv.MAV_SEVERITY_INFO, "Armed")
                return ok, None
            if self.armed and not self.landed and p[1] != FORCE_DISARM_MAGIC:
                return denied, None
            if self.armed:
                self._disarm("Disarmed")
            return ok, None
        if cmd == mv.MAV_CMD_NAV_TAKEOFF:
            if not self.armed:
                return mv.MAV_RESULT_TEMPORARILY_REJECTED, None
            alt = p[6]
            rel = (alt - self.config.home_alt_m) if _finite(alt) else (
                self.params.get("MIS_TAKEOFF_ALT"))
            if not (0.1 <= rel <= 1000.0):
                return denied, None
            self._set_mode(FlightMode.AUTO_TAKEOFF, t)
            self._start_ramp(t, -rel)
            return ok, None
        if cmd == mv.MAV_CMD_NAV_LAND:
            if not self.armed:
                return denied, None
            self._set_mode(FlightMode.AUTO_LAND, t)
            return ok, None
        if cmd == mv.MAV_CMD_DO_SET_MODE:
            return self._cmd_set_mode(p, t), None
        if cmd == mv.MAV_CMD_MISSION_START:
            if not self.mission or not self.armed:
                return denied, None
            self._set_mode(FlightMode.AUTO_MISSION, t)
            return ok, None
        if cmd == mv.MAV_CMD_DO_SET_MISSION_CURRENT:
            seq = int(p[0]) if _finite(p[0]) else -1
            if not 0 <= seq < max(1, len(self.mission)):
                return denied, None
            self.mission_current = seq
            return ok, self._emit_mission_current
        if cmd == mv.MAV_CMD_SET_MESSAGE_INTERVAL:
            return self._cmd_message_interval(p), None
        if cmd == mv.MAV_CMD_REQUEST_MESSAGE:
            msg_id = int(p[0]) if _finite(p[0]) else -1
            sender = self._message_sender(msg_id)
            return (ok, sender) if sender is not None else (denied, None)
        if cmd == mv.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return ok, self._emit_autopilot_version
        if cmd == mv.MAV_CMD_GET_HOME_POSITION:
            return ok, self._emit_home
        return mv.MAV_RESULT_UNSUPPORTED, None

    def _cmd_set_mode(self, p: list[float], t: float) -> int:
        if not _finite(p[0], p[1], p[2]) or not int(p[0]) & mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return mv.MAV_RESULT_DENIED
        mode = FlightMode.from_px4(int(p[1]), int(p[2]))
        if mode is None or mode is FlightMode.AUTO_TAKEOFF and not self.armed:
            return mv.MAV_RESULT_DENIED
        if mode is self.mode and not self.failsafe:
            return mv.MAV_RESULT_ACCEPTED
        if mode is FlightMode.OFFBOARD and (
            self._setpoint is None or t - self._setpoint_t > self.params.get("COM_OF_LOSS_T")
        ):
            return mv.MAV_RESULT_DENIED
        if mode is FlightMode.AUTO_MISSION and not self.mission:
            return mv.MAV_RESULT_DENIED
        if mode is FlightMode.AUTO_TAKEOFF:
            self._set_mode(mode, t)
            self._start_ramp(t, -self.params.get("MIS_TAKEOFF_ALT"))
            return mv.MAV_RESULT_ACCEPTED
        self._set_mode(mode, t)
        return mv.MAV_RESULT_ACCEPTED

    def _cmd_message_interval(self, p: list[float]) -> int:
        if not _finite(p[0], p[1]):
            return mv.MAV_RESULT_DENIED
        name = mv.message_name(int(p[0]))
        if name == "HEARTBEAT":
            return mv.MAV_RESULT_ACCEPTED if p[1] in (0, 1e6) else mv.MAV_RESULT_DENIED
        stream = _MSG_TO_STREAM.get(name or "")
        if stream is None:
            return mv.MAV_RESULT_DENIED
        interval_us = p[1]
        if interval_us < 0:
            rate = 0.0
        elif interval_us == 0:
            rate = self.params.spec(stream).default
        else:
            rate = 1e6 / interval_us
        self._set_param(stream, rate)
        return mv.MAV_RESULT_ACCEPTED

    def _message_sender(self, msg_id: int):
        name = mv.message_name(msg_id) if msg_id >= 0 else None
        special = {
            "AUTOPILOT_VERSION": self._emit_autopilot_version,
            "HOME_POSITION": self._emit_home,
            "HEARTBEAT": self._emit_heartbeat,
            "MISSION_CURRENT": self._emit_mission_current,
        }
        if name in special:
            return special[name]
        if name in _MSG_TO_STREAM:
            return lambda: self._emit_stream(name, self.t_s)
        return None

    # ---- setpoints ------------------------------------------------------------------------------
    def _accept_setpoint(self, target: Target) -> None:
        t = self.t_s
        self._setpoint = target
        self._setpoint_t = t
        if self.failsafe and self.mode is FlightMode.OFFBOARD:
            self.failsafe = False
            self._touchdown_since = None
            self._status(mv.MAV_SEVERITY_INFO, "Setpoints regained, failsafe cleared")
        if (self.config.offboard_on_setpoint and self.armed
                and self.mode in (FlightMode.POSCTL, FlightMode.AUTO_LOITER)):
            self._set_mode(FlightMode.OFFBOARD, t)

    def _on_set_actuator_control_target(self, m) -> None:
        controls = [float(c) for c in m.controls[:4]]
        if m.group_mlx != 0 or not _finite(*controls):
            self.counters["invalid_setpoint"] += 1
            return
        norm = np.clip(controls, 0.0, 1.0)
        if np.any(norm != np.asarray(controls)):
            self.counters["clamped_setpoint"] += 1
        self._accept_setpoint(MotorTarget(norm * self.plant.params.max_motor_voltage_v))

    def _on_set_attitude_target(self, m) -> None:
        if self.controller is None:
            self.counters["rejected_no_controller"] += 1
            return
        mask = int(m.type_mask)
        q = np.array([float(v) for v in m.q])
        rates = np.array([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate], dtype=float)
        thrust = float(m.thrust)
        ignore_rates = (mask & 0b111) == 0b111
        ignore_att = bool(mask & 128)
        ignore_thrust = bool(mask & 64)
        if ignore_thrust:
            prev = self._setpoint
            if not isinstance(prev, AttitudeTarget):
                self.counters["invalid_setpoint"] += 1
                return
            thrust = prev.thrust_norm
        if not math.isfinite(thrust) or (not ignore_att and not np.all(np.isfinite(q))) or (
                not ignore_rates and not np.all(np.isfinite(rates[[(mask >> i) & 1 == 0
                                                                    for i in range(3)]]))):
            self.counters["invalid_setpoint"] += 1
            return
        if ignore_att:
            q = np.array(self._truth.quaternion, dtype=float)
        else:
            norm = float(np.linalg.norm(q))
            if not 0.5 < norm < 1.5:
                self.counters["invalid_setpoint"] += 1
                return
            q = q / norm
        if not 0.0 <= thrust <= 1.0:
            self.counters["clamped_setpoint"] += 1
            thrust = min(max(thrust, 0.0), 1.0)
        body_rates = None
        if not ignore_rates:
            body_rates = np.where([(mask >> i) & 1 == 0 for i in range(3)], rates, 0.0)
            body_rates = np.nan_to_num(body_rates)
        self._accept_setpoint(AttitudeTarget(q, body_rates, thrust))

    def _on_set_position_target_local_ned(self, m) -> None:
        if self.controller is None:
            self.counters["rejected_no_controller"] += 1
            return
        mask = int(m.type_mask)
        frame = int(m.coordinate_frame)
        pos = np.array([m.x, m.y, m.z], dtype=float)
        vel = np.array([m.vx, m.vy, m.vz], dtype=float)
        use_pos = (mask & 0b111) == 0
        vel_used = np.array([(mask >> (3 + i)) & 1 == 0 for i in range(3)])
        yaw_used = not mask & 1024
        if frame not in (mv.MAV_FRAME_LOCAL_NED, mv.MAV_FRAME_BODY_NED) or (
                frame == mv.MAV_FRAME_BODY_NED and use_pos) or (
                not use_pos and not vel_used.any()):
            self.counters["invalid_setpoint"] += 1
            return
        if (use_pos and not np.all(np.isfinite(pos))) or not np.all(np.isfinite(vel[vel_used])) or (
                yaw_used and not math.isfinite(m.yaw)):
            self.counters["invalid_setpoint"] += 1
            return
        vel = np.where(vel_used, vel, 0.0)
        yaw = float(m.yaw) if yaw_used else float(self._truth.euler_rad[2])
        if frame == mv.MAV_FRAME_BODY_NED:
            psi = float(self._truth.euler_rad[2])
            c, s = math.cos(psi), math.sin(psi)
            vel = np.array([c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2]])
        limit = 1e4
        if use_pos and np.any(np.abs(pos) > limit) or np.any(np.abs(vel) > 100.0):
            self.counters["clamped_setpoint"] += 1
            pos = np.clip(pos, -limit, limit)
            vel = np.clip(vel, -100.0, 100.0)
        self._accept_setpoint(PositionTarget(pos if use_pos else None, vel, yaw))

    # ---- parameters ------------------------------------------------------------------------------
    def _emit_param(self, index: int) -> None:
        entry = self.params.at(index)
        if entry is None:
            return
        name, value = entry
        self._emit("PARAM_VALUE", param_id=name.encode(), param_value=value,
                   param_type=mv.MAV_PARAM_TYPE_REAL32, param_count=len(self.params),
                   param_index=index)

    def _on_param_request_list(self, m) -> None:
        for i in range(len(self.params)):
            self._emit_param(i)

    def _on_param_request_read(self, m) -> None:
        if m.param_index >= 0:
            if self.params.at(m.param_index) is None:
                self.counters["unknown_param"] += 1
                return
            self._emit_param(m.param_index)
            return
        name = _param_name(m.param_id)
        idx = self.params.index(name)
        if idx is None:
            self.counters["unknown_param"] += 1
            return
        self._emit_param(idx)

    def _on_param_set(self, m) -> None:
        name = _param_name(m.param_id)
        if name not in self.params:
            self.counters["unknown_param"] += 1
            return
        if self._set_param(name, m.param_value) is None:
            self.counters["param_rejected"] += 1
        self._emit_param(self.params.index(name))

    def set_param(self, name: str, value: float) -> float | None:
        """Set a parameter as PARAM_SET would (clamped; None if unknown or non-finite)."""
        return self._set_param(name, value)

    def _set_param(self, name: str, value: float) -> float | None:
        v = self.params.set(name, value)
        if v is None:
            return None
        if name.startswith("SIM_WIND_"):
            self._rebuild_wind()
        elif name.startswith("VEH_"):
            new = self.params.vehicle_params(self.base_params)
            self.plant = Plant(self.model, new, self.plant.x, dt_s=self.physics_dt_s,
                               t_s=self.plant.t_s)
            self.battery.params = new
        elif name == "BAT_CAPACITY":
            self.battery.config = dataclasses.replace(self.battery.config, capacity_mah=v)
        elif name.startswith("SR_"):
            self._next_due.pop(name, None)
            self._update_stream_rates()
        return v

    def _rebuild_wind(self) -> None:
        p = self.params
        self._wind = self._wind_factory(p.get("SIM_WIND_SPD"), p.get("SIM_WIND_DIR"),
                                        p.get("SIM_WIND_TURB"), p.get("SIM_WIND_TC_S"), self.rng)
        self._wind_now = np.asarray(self._wind.velocity_ned_mps(self.t_s), dtype=float)

    def _on_request_data_stream(self, m) -> None:
        rate = float(m.req_message_rate) if m.start_stop else 0.0
        groups = DATA_STREAM_GROUPS.keys() if m.req_stream_id == 0 else (
            [m.req_stream_id] if m.req_stream_id in DATA_STREAM_GROUPS else [])
        for g in groups:
            for stream in DATA_STREAM_GROUPS[g]:
                self._set_param(stream, rate)

    # ---- mission protocol ------------------------------------------------------------
    def _mission_ack(self, m, result: int, mission_type: int = 0) -> None:
        self._emit("MISSION_ACK", target_system=m.get_srcSystem(),
                   target_component=m.get_srcComponent(), type=result, mission_type=mission_type)

    def _on_mission_count(self, m) -> None:
        mtype = int(getattr(m, "mission_type", 0))
        if mtype != mv.MAV_MISSION_TYPE_MISSION:
            self._mission_ack(m, mv.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if m.count == 0:
            self._clear_mission()
            self._mission_ack(m, mv.MAV_MISSION_ACCEPTED)
            return
        if m.count > 1000:
            self._mission_ack(m, mv.MAV_MISSION_NO_SPACE)
            return
        self._upload = _Upload(int(m.count), m.get_srcSystem(), m.get_srcComponent())
        self._request_item(self.t_s)

    def _request_item(self, t: float) -> None:
        up = self._upload
        up.last_request_t = t
        self._emit("MISSION_REQUEST_INT", target_system=up.sysid, target_component=up.compid,
                   seq=len(up.items), mission_type=0)

    def _on_mission_item_int(self, m, scale_float: bool = False) -> None:
        up = self._upload
        if up is None or int(getattr(m, "mission_type", 0)) != 0:
            self.counters["ignored_messages"] += 1
            return
        if m.seq != len(up.items):
            if m.seq > len(up.items):
                self._request_item(self.t_s)
            return
        x, y = (m.x, m.y)
        if scale_float:
            local = m.frame in (mv.MAV_FRAME_LOCAL_NED,)
            f = 1e4 if local else 1e7
            x = _clamp_int(x * f, -2**31, 2**31 - 1) if math.isfinite(x) else 0
            y = _clamp_int(y * f, -2**31, 2**31 - 1) if math.isfinite(y) else 0
        item = {
            "seq": m.seq, "frame": int(m.frame), "command": int(m.command),
            "current": int(m.current), "autocontinue": int(m.autocontinue),
            "param1": float(m.param1), "param2": float(m.param2), "param3": float(m.param3),
            "param4": float(m.param4), "x": int(x), "y": int(y), "z": float(m.z),
        }
        up.items.append(item)
        up.retries = 0
        self.counters["mission_items_received"] += 1
        if len(up.items) < up.count:
            self._request_item(self.t_s)
            return
        self.mission = up.items
        self._upload = None
        self.mission_current = 0
        self._mission_ack(m, mv.MAV_MISSION_ACCEPTED)
        self._status(mv.MAV_SEVERITY_INFO, f"Mission accepted: {len(self.mission)} items")
        self._emit_mission_current()

    def _on_mission_item(self, m) -> None:
        self._on_mission_item_int(m, scale_float=True)

    def _on_mission_request_list(self, m) -> None:
        mtype = int(getattr(m, "mission_type", 0))
        count = len(self.mission) if mtype == mv.MAV_MISSION_TYPE_MISSION else 0
        self._emit("MISSION_COUNT", target_system=m.get_srcSystem(),
                   target_component=m.get_srcComponent(), count=count, mission_type=mtype)

    def _on_mission_request_int(self, m, as_float: bool = False) -> None:
        if int(getattr(m, "mission_type", 0)) != 0 or not 0 <= m.seq < len(self.mission):
            self._mission_ack(m, mv.MAV_MISSION_INVALID_SEQUENCE,
                              int(getattr(m, "mission_type", 0)))
            return
        it = self.mission[m.seq]
        common = dict(target_system=m.get_srcSystem(), target_component=m.get_srcComponent(),
                      seq=m.seq, frame=it["frame"], command=it["command"],
                      current=1 if m.seq == self.mission_current else 0,
                      autocontinue=it["autocontinue"], param1=it["param1"],
                      param2=it["param2"], param3=it["param3"], param4=it["param4"],
                      z=it["z"], mission_type=0)
        if as_float:
            f = 1e-4 if it["frame"] == mv.MAV_FRAME_LOCAL_NED else 1e-7
            self._emit("MISSION_ITEM", x=it["x"] * f, y=it["y"] * f, **common)
        else:
            self._emit("MISSION_ITEM_INT", x=it["x"], y=it["y"], **common)

    def _on_mission_request(self, m) -> None:
        self._on_mission_request_int(m, as_float=True)

    def _on_mission_ack(self, m) -> None:
        pass

    def _clear_mission(self) -> None:
        self.mission = []
        self.mission_current = 0
        self._upload = None
        if self.mode is FlightMode.AUTO_MISSION:
            self._set_mode(FlightMode.AUTO_LOITER, self.t_s)

    def _on_mission_clear_all(self, m) -> None:
        mtype = int(getattr(m, "mission_type", 0))
        if mtype in (mv.MAV_MISSION_TYPE_MISSION, mv.MAV_MISSION_TYPE_ALL):
            self._clear_mission()
        self._mission_ack(m, mv.MAV_MISSION_ACCEPTED, mtype)

    def _on_mission_set_current(self, m) -> None:
        if 0 <= m.seq < len(self.mission):
            self.mission_current = int(m.seq)
        self._emit_mission_current()

    # ---- outgoing --------------------------------------------------------------------
    def _emit(self, name: str, **fields) -> None:
        try:
            self._out.append(self.codec.encode(self.codec.build(name, **fields)))
        except Exception:
            self.codec.counters["encode_errors"] += 1
            log.debug("could not encode %s", name, exc_info=True)

    def _status(self, severity: int, text: str) -> None:
        self.statustexts.append(text)
        log.info("vehicle %d: %s", self.config.system_id, text)
        self._emit("STATUSTEXT", severity=severity, text=text.encode()[:50], id=0, chunk_seq=0)

    def _telemetry(self, t: float) -> None:
        if t + 1e-9 >= self._next_heartbeat:
            self._emit_heartbeat()
            period = 1.0 / self.config.heartbeat_rate_hz
            self._next_heartbeat = max(self._next_heartbeat + period, t)
        for stream, msg, rate in self._stream_rates:
            due = self._next_due.get(stream, t)
            if t + 1e-9 >= due:
                self._emit_stream(msg, t)
                period = max(1.0 / rate, self.tick_s)
                nxt = due + period
                self._next_due[stream] = nxt if nxt > t else t + period

    def _update_stream_rates(self) -> None:
        self._stream_rates = [(name, msg, self.params.get(name))
                              for name, (msg, _) in STREAM_PARAMS.items()
                              if self.params.get(name) > 0]

    def _system_status(self) -> int:
        if self.failsafe:
            return mv.MAV_STATE_CRITICAL
        return mv.MAV_STATE_ACTIVE if self.armed else mv.MAV_STATE_STANDBY

    def base_mode(self) -> int:
        bm = mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mv.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.armed:
            bm |= mv.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode is FlightMode.OFFBOARD or self.mode.value[0] == 4:
            bm |= mv.MAV_MODE_FLAG_GUIDED_ENABLED | (
                mv.MAV_MODE_FLAG_AUTO_ENABLED if self.mode.value[0] == 4 else 0)
        return bm

    @property
    def reported_mode(self) -> FlightMode:
        """The mode in HEARTBEAT: AUTO_LAND while a failsafe descent is active."""
        return FlightMode.AUTO_LAND if self.failsafe else self.mode

    def _emit_heartbeat(self) -> None:
        self._emit("HEARTBEAT", type=mv.MAV_TYPE_QUADROTOR, autopilot=mv.MAV_AUTOPILOT_PX4,
                   base_mode=self.base_mode(), custom_mode=self.reported_mode.custom_mode,
                   system_status=self._system_status(), mavlink_version=3)

    def _emit_autopilot_version(self) -> None:
        self._emit("AUTOPILOT_VERSION", capabilities=CAPABILITIES,
                   flight_sw_version=FLIGHT_SW_VERSION, middleware_sw_version=0,
                   os_sw_version=0, board_version=0, flight_custom_version=b"fnnsitl\x00",
                   middleware_custom_version=bytes(8), os_custom_version=bytes(8),
                   vendor_id=0, product_id=0, uid=self.config.system_id, uid2=bytes(18))

    def _emit_home(self) -> None:
        c = self.config
        self._emit("HOME_POSITION", latitude=int(round(c.home_lat_deg * 1e7)),
                   longitude=int(round(c.home_lon_deg * 1e7)),
                   altitude=int(round(c.home_alt_m * 1000)), x=0.0, y=0.0,
                   z=float(self.plant.params.ground_down_m), q=[1.0, 0.0, 0.0, 0.0],
                   approach_x=0.0, approach_y=0.0, approach_z=0.0,
                   time_usec=int(self.t_s * 1e6))

    def _emit_mission_current(self) -> None:
        state = (mv.MISSION_STATE_NO_MISSION if not self.mission else
                 mv.MISSION_STATE_ACTIVE if self.mode is FlightMode.AUTO_MISSION else
                 mv.MISSION_STATE_COMPLETE if self.mission_current >= len(self.mission) else
                 mv.MISSION_STATE_NOT_STARTED)
        self._emit("MISSION_CURRENT", seq=min(self.mission_current, 65535),
                   total=min(len(self.mission), 65535), mission_state=state,
                   mission_mode=1 if self.mode is FlightMode.AUTO_MISSION else 0)

    def landed_state(self) -> int:
        if self.mode is FlightMode.AUTO_TAKEOFF and self.armed:
            return mv.MAV_LANDED_STATE_TAKEOFF
        if self.landed and (not self.armed or self.volts.sum() < 4 * 0.8 * (
                self.plant.params.hover_voltage_v)):
            return mv.MAV_LANDED_STATE_ON_GROUND
        if self.armed and (self.mode is FlightMode.AUTO_LAND or self.failsafe):
            return mv.MAV_LANDED_STATE_LANDING
        return mv.MAV_LANDED_STATE_ON_GROUND if self.landed else mv.MAV_LANDED_STATE_IN_AIR

    def _emit_stream(self, msg: str, t: float) -> None:
        tr = self._truth
        us = int(t * 1e6)
        p = self.plant.params
        mc = self.mocap_reading
        mc_ms = int(round(mc.t_s * 1000)) & 0xFFFFFFFF
        if msg == "ATTITUDE":
            r, pi, y = (float(v) for v in mc.euler_rad)
            pr, qr, rr = (float(v) for v in self.imu_reading.gyro_frd_rad_s)
            self._emit(msg, time_boot_ms=mc_ms, roll=r, pitch=pi, yaw=y, rollspeed=pr,
                       pitchspeed=qr, yawspeed=rr)
        elif msg == "ATTITUDE_QUATERNION":
            q = [float(v) for v in mc.quaternion]
            pr, qr, rr = (float(v) for v in self.imu_reading.gyro_frd_rad_s)
            self._emit(msg, time_boot_ms=mc_ms, q1=q[0], q2=q[1], q3=q[2], q4=q[3],
                       rollspeed=pr, pitchspeed=qr, yawspeed=rr,
                       repr_offset_q=[0.0, 0.0, 0.0, 0.0])
        elif msg == "LOCAL_POSITION_NED":
            n, e, d = (float(v) for v in mc.position_ned_m)
            vn, ve, vd = (float(v) for v in self.mocap_velocity_ned_mps)
            self._emit(msg, time_boot_ms=mc_ms, x=n, y=e, z=d, vx=vn, vy=ve, vz=vd)
        elif msg == "GLOBAL_POSITION_INT":
            n, e, d = (float(v) for v in mc.position_ned_m)
            lat, lon = self._ne_to_latlon(n, e)
            vn, ve, vd = (float(v) for v in self.mocap_velocity_ned_mps)
            hdg = math.degrees(float(mc.euler_rad[2])) % 360.0
            i32 = (-2**31, 2**31 - 1)
            i16 = (-2**15, 2**15 - 1)
            self._emit(msg, time_boot_ms=mc_ms, lat=_clamp_int(lat * 1e7, *i32),
                       lon=_clamp_int(lon * 1e7, *i32),
                       alt=_clamp_int((self.config.home_alt_m - d) * 1000, *i32),
                       relative_alt=_clamp_int(-d * 1000, *i32),
                       vx=_clamp_int(vn * 100, *i16), vy=_clamp_int(ve * 100, *i16),
                       vz=_clamp_int(vd * 100, *i16), hdg=_clamp_int(hdg * 100, 0, 35999))
        elif msg == "HIGHRES_IMU":
            imu = self.imu_reading
            a, g = imu.accel_frd_mps2, imu.gyro_frd_rad_s
            mag = _quat_to_rot(np.asarray(tr.quaternion, dtype=float)).T @ MAG_FIELD_NED_GAUSS
            alt = self.config.home_alt_m - float(tr.position_ned_m[2])
            pressure_hpa = 1013.25 * (1.0 - 2.25577e-5 * alt) ** 5.25588
            self._emit(msg, time_usec=int(round(imu.t_s * 1e6)), xacc=float(a[0]),
                       yacc=float(a[1]), zacc=float(a[2]),
                       xgyro=float(g[0]), ygyro=float(g[1]), zgyro=float(g[2]),
                       xmag=float(mag[0]), ymag=float(mag[1]), zmag=float(mag[2]),
                       abs_pressure=float(pressure_hpa), diff_pressure=0.0, pressure_alt=alt,
                       temperature=20.0, fields_updated=0x1FFF, id=0)
        elif msg == "SERVO_OUTPUT_RAW":
            pwm = [_clamp_int(1000 + 1000 * v / p.max_motor_voltage_v, 0, 65535)
                   for v in self.volts]
            self._emit(msg, time_usec=us & 0xFFFFFFFF, port=0, servo1_raw=pwm[0],
                       servo2_raw=pwm[1], servo3_raw=pwm[2], servo4_raw=pwm[3], servo5_raw=0,
                       servo6_raw=0, servo7_raw=0, servo8_raw=0)
        elif msg == "ACTUATOR_OUTPUT_STATUS":
            act = [0.0] * 32
            act[0:4] = [float(v) for v in self.volts]
            act[4:8] = [float(w) for w in self.motor_speed_reading.motor_speed_rad_s]
            self._emit(msg, time_usec=us, active=8, actuator=act)
        elif msg == "SYS_STATUS":
            sensors = (mv.MAV_SYS_STATUS_SENSOR_3D_GYRO | mv.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                       | mv.MAV_SYS_STATUS_SENSOR_3D_MAG
                       | mv.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                       | mv.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mv.MAV_SYS_STATUS_SENSOR_BATTERY)
            cc = self.codec.counters
            errors = cc["bad_crc"] + cc["truncated"] + cc["bad_frame"] + cc["unknown_id"]
            rejected = cc["unsigned_rejected"] + cc["bad_signature"] + cc["replayed"]
            total = max(1, cc["frames_received"] + errors + rejected)
            self._emit(msg, onboard_control_sensors_present=sensors,
                       onboard_control_sensors_enabled=sensors,
                       onboard_control_sensors_health=sensors, load=0,
                       voltage_battery=_clamp_int(self.battery_reading.voltage_v * 1000, 0,
                                                  65534),
                       current_battery=_clamp_int(self.battery_current_a * 100, -1, 32767),
                       battery_remaining=self._battery_remaining_pct(),
                       drop_rate_comm=_clamp_int(10000 * (errors + rejected) / total, 0, 10000),
                       errors_comm=_clamp_int(errors, 0, 65535), errors_count1=0,
                       errors_count2=0, errors_count3=0, errors_count4=0)
        elif msg == "BATTERY_STATUS":
            cells = self.battery.config.n_cells
            cell_mv = _clamp_int(self.battery_reading.voltage_v * 1000 / cells, 0, 65534)
            self._emit(msg, id=0, battery_function=mv.MAV_BATTERY_FUNCTION_ALL,
                       type=mv.MAV_BATTERY_TYPE_LIPO, temperature=32767,
                       voltages=([cell_mv] * cells + [65535] * 10)[:10],
                       current_battery=_clamp_int(self.battery_current_a * 100, -1, 32767),
                       current_consumed=_clamp_int(self.battery_consumed_mah, 0, 2**31 - 1),
                       energy_consumed=-1, battery_remaining=self._battery_remaining_pct())
        elif msg == "EXTENDED_SYS_STATE":
            self._emit(msg, vtol_state=0, landed_state=self.landed_state())
        elif msg == "HOME_POSITION":
            self._emit_home()
        elif msg == "MISSION_CURRENT":
            self._emit_mission_current()

    def _battery_remaining_pct(self) -> int:
        return _clamp_int(self.battery_reading.remaining_pct, 0, 100)


def _param_name(raw) -> str:
    if isinstance(raw, bytes | bytearray):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


def _quat_to_rot(q: np.ndarray) -> np.ndarray:
    """Rotation matrix (body FRD -> earth NED) of a quaternion [w, x, y, z] (normalised here)."""
    w, x, y, z = (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


_HANDLERS: dict[str, Callable] = {
    "HEARTBEAT": Vehicle._on_heartbeat,
    "PING": Vehicle._on_ping,
    "TIMESYNC": Vehicle._on_timesync,
    "COMMAND_LONG": Vehicle._on_command_long,
    "COMMAND_INT": Vehicle._on_command_int,
    "SET_ACTUATOR_CONTROL_TARGET": Vehicle._on_set_actuator_control_target,
    "SET_ATTITUDE_TARGET": Vehicle._on_set_attitude_target,
    "SET_POSITION_TARGET_LOCAL_NED": Vehicle._on_set_position_target_local_ned,
    "PARAM_REQUEST_LIST": Vehicle._on_param_request_list,
    "PARAM_REQUEST_READ": Vehicle._on_param_request_read,
    "PARAM_SET": Vehicle._on_param_set,
    "REQUEST_DATA_STREAM": Vehicle._on_request_data_stream,
    "MISSION_COUNT": Vehicle._on_mission_count,
    "MISSION_ITEM_INT": Vehicle._on_mission_item_int,
    "MISSION_ITEM": Vehicle._on_mission_item,
    "MISSION_REQUEST_LIST": Vehicle._on_mission_request_list,
    "MISSION_REQUEST_INT": Vehicle._on_mission_request_int,
    "MISSION_REQUEST": Vehicle._on_mission_request,
    "MISSION_ACK": Vehicle._on_mission_ack,
    "MISSION_CLEAR_ALL": Vehicle._on_mission_clear_all,
    "MISSION_SET_CURRENT": Vehicle._on_mission_set_current,
}
