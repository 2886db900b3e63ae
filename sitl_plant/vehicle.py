"""The SITL "firmware": a quad-rotor plant behind a MAVLink 2 endpoint, driven by any clock.

Time is owned by the caller: ``step_until(t_s)`` / ``advance(dt_s)`` run the on-board loop in
ticks of ``1 / onboard_rate_hz`` (default 250 Hz), each tick integrating the physics at
``physics_rate_hz`` (default 1 kHz) with the motor voltages held.  Frames come in through
``handle_frame(bytes)`` and go out through ``outgoing()``; ``sitl_plant.vehicle_runner`` pairs
them with transports and a real-time clock.  Nothing here reads the wall clock.

Modes are reported as PX4 does (autopilot MAV_AUTOPILOT_PX4, custom_mode = main << 16 | sub << 24)
so that MAVSDK decodes them, or as ArduPilot Copter (``autopilot="ardupilot"``); setpoints
drive the vehicle in OFFBOARD mode.  The on-board
controller (``core.protocols.OnboardController``) is injected; without one only motor
setpoints (and disarmed idling) are possible.  See docs/VEHICLE.md for the full interface.

Sensors (``sitl_plant.sensors``) stand between the plant and the telemetry: LOCAL_POSITION_NED,
GLOBAL_POSITION_INT and ATTITUDE(_QUATERNION) report the motion-capture sensor, HIGHRES_IMU and
ATTITUDE's body rates the IMU (noise + bias, specific force), ACTUATOR_OUTPUT_STATUS the motor
speed sensor, SYS_STATUS / BATTERY_STATUS the battery model.  Each sensor has its own Generator
spawned from the injected one; ``VehicleConfig.sensor_noise=False`` zeroes every noise and bias,
so the telemetry equals the truth at each sensor's sample instant.  The injected controller
flies on the on-board estimator (``sitl_plant.firmware.estimation``: IMU + motion capture,
never the truth); supervision (touchdown, waypoint acceptance) still reads the truth.
``VehicleConfig.autopilot`` picks the personality (PX4 or ArduPilot Copter).

The firmware is a set of services (``sitl_plant.firmware``: link, commands, commander, offboard,
params, missions, telemetry, sensing) that this class composes with the physics step and the
on-board loops; ``Vehicle`` keeps the public interface (and views of the services' state:
``armed``, ``mode``, ``failsafe``, ``mission``, the sensor readings, ...).

The on-board tick has two halves, ``before_physics()`` (supervision, controller -> volts,
wind) and ``after_physics()`` (truth, sensors, telemetry), so that ``sitl_plant.fleet.Fleet``
can step many vehicles' physics in one batched kernel call between them.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from core.estimate import StateEstimate
from core.protocols import OnboardController
from core.rotations import quat_to_euler_scalar
from core.setpoints import MotorTarget
from core.vehicle import VehicleParams
from links import mavlink as mv
from links.signing_state import SigningState
from sitl_plant import kernel_layout, tick_layout
from sitl_plant.errors import PlantConfigError
from sitl_plant.firmware import guard
from sitl_plant.firmware.commander import (
    FORCE_DISARM_MAGIC,
    GROUND_TOLERANCE_M,
    TOUCHDOWN_HOLD_S,
    Commander,
    FlightMode,
)
from sitl_plant.firmware.commands import CommandServer
from sitl_plant.firmware.compiled import CompiledSensing
from sitl_plant.firmware.control import ControlOwner
from sitl_plant.firmware.estimation import EstimatorConfig, OnboardEstimator
from sitl_plant.firmware.ftp import FtpServer
from sitl_plant.firmware.geo import EARTH_RADIUS_M, Home
from sitl_plant.firmware.gps import (
    ESTIMATOR_HEALTHY_FLAGS,
    ESTIMATOR_NO_POSITION_FLAGS,
    GpsConfig,
    GpsReceiver,
    GpsTelemetry,
)
from sitl_plant.firmware.guided import Guided
from sitl_plant.firmware.limits import SetpointLimits
from sitl_plant.firmware.link import Link
from sitl_plant.firmware.mission_check import item_problem
from sitl_plant.firmware.missions import MISSION_MAX_RETRIES, MISSION_RETRY_S, MissionServer
from sitl_plant.firmware.offboard import Offboard
from sitl_plant.firmware.params import ParamServer
from sitl_plant.firmware.personality import PERSONALITIES, make_personality
from sitl_plant.firmware.ranges import field_problem, vehicle_problem
from sitl_plant.firmware.ratelimit import RateLimiter
from sitl_plant.firmware.sensing import SENSOR_STREAMS, SensorSuite
from sitl_plant.firmware.telemetry import (
    CAPABILITIES,
    DATA_STREAM_GROUPS,
    FLIGHT_SW_VERSION,
    MAG_FIELD_NED_GAUSS,
    TelemetryServer,
)
from sitl_plant.firmware_params import ParamTable, build_specs
from sitl_plant.model import Truth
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
)

log = logging.getLogger(__name__)

__all__ = [
    "CAPABILITIES", "DATA_STREAM_GROUPS", "EARTH_RADIUS_M", "FLIGHT_SW_VERSION",
    "FORCE_DISARM_MAGIC", "GROUND_TOLERANCE_M", "MAG_FIELD_NED_GAUSS", "MISSION_MAX_RETRIES",
    "MISSION_RETRY_S", "SENSOR_STREAMS", "TOUCHDOWN_HOLD_S", "VEHICLE_COUNTERS", "FlightMode",
    "ParamWind", "Vehicle", "VehicleConfig", "WindFactory", "WindModel",
]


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
    #: with a key: the file keeping the signing timestamps across restarts
    #: (``links.signing_state``); None keeps them in memory only
    signing_state_path: str | None = None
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
    #: "px4" or "ardupilot" (Copter): see sitl_plant.firmware.personality
    autopilot: str = "px4"
    gps: GpsConfig = GpsConfig()
    gps2: GpsConfig = GpsConfig(sigma_h_m=0.5, sigma_v_m=0.9, satellites=10)
    #: False (the default, as the embedded ``gcs fly`` vehicle flies): the GPS-shaped streams
    #: (GPS_RAW_INT, VFR_HUD, SYSTEM_TIME, ALTITUDE, the estimator status) start off, their
    #: SR_* rates 0, so the link's byte budget is as before; ``gcs sitl`` turns them on
    gps_streams: bool = False
    #: the on-board estimator the vehicle's own loops fly on (sitl_plant.firmware.estimation)
    estimator: EstimatorConfig = EstimatorConfig()
    #: SYSTEM_TIME's Unix time at boot when no wall clock is injected
    boot_unix_s: float = 1_767_225_600.0
    #: the full model's after-physics half of a tick (state guard, truth, sensors, on-board
    #: estimator) as one numba call (``sitl_plant.tick_kernel``); False, or the thesis model:
    #: the Python reference path (``SensorSuite``, ``OnboardEstimator``, ``guard.check``)
    compiled_tick: bool = True

    def __post_init__(self) -> None:
        if self.autopilot not in PERSONALITIES:
            raise PlantConfigError(f"autopilot must be one of {', '.join(PERSONALITIES)}",
                                   "autopilot")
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


#: the streams ``VehicleConfig.gps_streams = False`` starts off
GPS_STREAMS = ["SR_GPS_RAW", "SR_GPS2_RAW", "SR_VFR_HUD", "SR_SYS_TIME", "SR_ALTITUDE",
               "SR_ESTIMATOR", "SR_EKF_STATUS"]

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
    "state_faults",
    "mission_items_refused",
    "rate_limited",
    "rx_budget_dropped",
    "foreign_control",
)


class Vehicle:
    """A SITL quad-rotor with a MAVLink endpoint: the physics step, the on-board loops and the
    firmware services (``sitl_plant.firmware``) composed.  See the module docstring and
    docs/VEHICLE.md."""

    def __init__(
        self,
        params: VehicleParams,
        controller: OnboardController | None = None,
        config: VehicleConfig | None = None,
        rng: np.random.Generator | None = None,
        wind_factory: WindFactory | None = None,
        signing_time_s: Callable[[], float] | None = None,
        unix_time_s: Callable[[], float] | None = None,
    ) -> None:
        self.config = config or VehicleConfig()
        c = self.config
        self.base_params = params
        self.controller = controller
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self._wind_factory: WindFactory = wind_factory or ParamWind
        self.model = make_model(c.model)
        ratio = c.physics_rate_hz / c.onboard_rate_hz
        self._substeps = max(1, int(round(ratio)))
        self.physics_dt_s = 1.0 / c.physics_rate_hz
        self.tick_s = self._substeps * self.physics_dt_s
        why = field_problem(params) or vehicle_problem(params, self.physics_dt_s, self.tick_s)
        if why is not None:  # the model would not stay well-defined (sitl_plant.firmware.ranges)
            raise PlantConfigError(f"vehicle {params.name}: {why}", "vehicle")
        x0 = self.model.initial_state(params, position_ned_m=(
            c.start_north_m, c.start_east_m, params.ground_down_m))
        self.plant = Plant(self.model, params, x0, dt_s=self.physics_dt_s)
        self._ticks = 0
        self.counters: dict[str, int] = dict.fromkeys(VEHICLE_COUNTERS, 0)
        #: SYS_STATUS sensor bits reported unhealthy (set by a state fault until re-armed)
        self.unhealthy_sensors = 0
        self.volts = np.zeros(4)
        #: the last MotorTarget volts array, its vmax and its clipped volts (_motor_command)
        self._motor_src: object = None
        self._motor_vmax = math.nan
        self._motor_out = self.volts
        self._packed_plant: Plant | None = None
        self._packed = np.zeros(0)
        sl = self.model.layout.slices
        self._fast_truth_slices = (
            tuple(sl[n] for n in ("position_ned_m", "velocity_ned_mps", "quaternion",
                                  "rates_frd_rad_s", "motor_speed_rad_s"))
            if self.model.name == "full" else None)
        self._truth = self._plant_truth()
        home = Home(c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
        now = self._now_s

        # ---- the services ------------------------------------------------------------------
        state = None
        if c.signing_key is not None and c.signing_state_path is not None:
            state = SigningState(c.signing_state_path)
        self.codec = mv.MavlinkCodec(c.system_id, c.component_id, c.signing_key,
                                     signing_time_s=signing_time_s, signing_state=state)
        if state is not None:
            state.check_writable()
        self.link = Link(self.codec, self.counters, now, rate_limit=RateLimiter())
        emit, status = self.link.emit, self.link.status
        self.personality = make_personality(c.autopilot)
        # the configuration's boot values are the parameters' defaults (streams off, ids)
        boot = dict.fromkeys(
            ["SR_EKF_STATUS" if self.personality.name == "px4" else "SR_ESTIMATOR"]
            + ([] if c.gps_streams else GPS_STREAMS), 0.0)
        boot.update(SYSID_THISMAV=float(c.system_id),
                    MPC_THR_HOVER=params.hover_voltage_v / params.max_motor_voltage_v)
        specs = tuple(dataclasses.replace(sp, default=min(max(boot[sp.name], sp.min_value),
                                                          sp.max_value))
                      if sp.name in boot else sp
                      for sp in build_specs(params) + self.personality.param_specs())
        self.param_server = ParamServer(
            ParamTable(specs), emit,
            self.counters, self._on_param_changed, self._param_problem, status)
        self.params = self.param_server.table
        self.commands = CommandServer(emit, self.counters, now)
        self.offboard = Offboard(self.counters, now, self.truth,
                                 lambda: self.plant.params.max_motor_voltage_v,
                                 lambda: self.controller is not None,
                                 lambda target, t: self.commander.on_setpoint(target, t),
                                 limits=lambda: SetpointLimits.from_params(self.params.get))
        self.missions = MissionServer(
            emit, status, self.counters, now, home, lambda: self.params.get("NAV_ACC_RAD"),
            is_active=lambda: self.commander.mission_active,
            on_cleared=lambda: self.commander.on_mission_cleared(),
            check_item=lambda item: item_problem(item, home, self.params.get("GF_MAX_HOR_DIST"),
                                                 self.params.get("GF_MAX_VER_DIST")))
        self.commander = Commander(
            self.counters, now, status, self.params.get, self.truth,
            lambda: self.plant.params.ground_down_m, c.home_alt_m, self.offboard,
            self.missions, on_arm=self._on_arm, offboard_on_setpoint=c.offboard_on_setpoint,
            hold_ned_m=x0[:3], personality=self.personality)
        self.missions.request_message = self.personality.request_message
        self.missions.home_is_seq0 = self.personality.home_is_seq0
        self.guided = Guided(self.commander, self.missions, self.personality, self.counters, now,
                             self.set_param, self.reboot)
        self.missions.on_guided_item = self.guided.on_guided_item
        self.ftp = FtpServer(emit, lambda: list(self.params.as_dict().items()), self.counters)
        imu, mocap, motor, battery = c.sensor_configs()
        battery = dataclasses.replace(battery, capacity_mah=self.params.get("BAT_CAPACITY"))
        self._compiled = c.compiled_tick and self.model.name == "full"
        if self._compiled:
            self.sensors = CompiledSensing(imu, mocap, motor, battery, params, self.rng,
                                           self._truth.velocity_ned_mps, c.estimator,
                                           self.tick_s)
            self.estimator = self.sensors.estimator
            # every reading exists from t = 0, the estimator starts on them
            _, self._truth = self.sensors.run(self.plant.x, self.volts, self.t_s,
                                              tick_layout.MODE_NO_GUARD)
        else:
            self.sensors = SensorSuite(imu, mocap, motor, battery, params, self.rng,
                                       self._truth.velocity_ned_mps)
            self._sample_sensors()  # every reading exists from t = 0
            self.estimator = OnboardEstimator(c.estimator, params.gravity_mps2)
            self._update_estimator()
        self.telemetry = TelemetryServer(
            emit, self.param_server, self.commander, self.sensors, self, self.codec.counters,
            home, c.system_id, c.heartbeat_rate_hz, self.tick_s, self.missions.emit_current)
        self.control = ControlOwner(c.system_id, lambda: self.commander.armed, now, status,
                                    self.counters)
        self.link.gate = self.control.gate
        self.commands.authorize = self.control.authorize
        self._register()
        self._rebuild_wind()
        # after the wind (whose file part spawns from the Generator first)
        gps_rng, gps2_rng = self.rng.spawn(2)
        self._unix_time_s = unix_time_s or (lambda: c.boot_unix_s + self.t_s)
        self.gps_telemetry = GpsTelemetry(
            emit, home, GpsReceiver(c.gps, gps_rng, c.sensor_noise),
            GpsReceiver(c.gps2, gps2_rng, c.sensor_noise), self.truth,
            lambda: self.sensors.mocap_reading.position_ned_m,
            lambda: self.sensors.mocap_velocity_ned_mps,
            lambda: float(self.sensors.mocap_reading.euler_rad[2]),
            lambda: 100.0 * float(np.mean(self.volts)) / self.plant.params.max_motor_voltage_v,
            self._unix_time_s, self.estimator_health, lambda: self.plant.params.ground_down_m)
        self.telemetry.personality = self.personality
        self.telemetry.extra = self.gps_telemetry
        self.telemetry.position_ok = self.position_ok
        self.telemetry.update_stream_rates()

    def _register(self) -> None:
        """The message and command tables: each service's handlers."""
        link = self.link
        link.register("COMMAND_LONG", self.commands.on_command_long)
        link.register("COMMAND_INT", self.commands.on_command_int)
        for service in (self.offboard, self.param_server, self.telemetry, self.missions):
            for name, method in service.HANDLERS.items():
                link.register(name, getattr(service, method))
        self.commander.register_commands(self.commands)
        self.guided.register_commands(self.commands)
        for service in (self.guided, self.ftp):
            for name, method in service.HANDLERS.items():
                link.register(name, getattr(service, method))
        self.commands.register(mv.MAV_CMD_DO_SET_MISSION_CURRENT,
                               self.missions.cmd_set_mission_current)
        self.telemetry.register_commands(self.commands)

    def _now_s(self) -> float:
        return self._ticks * self.tick_s

    # ---- estimator health, reboot -------------------------------------------------------------
    def position_ok(self) -> bool:
        """Whether the on-board estimate has an absolute position (a GPS 3D fix)."""
        r = self.gps_telemetry.gps.reading
        return r is not None and r.fix_type >= 3 and self.estimator.health()[0]

    def estimator_health(self) -> tuple[int, float, float]:
        """ESTIMATOR_STATUS / EKF_STATUS_REPORT: (flags, horizontal and vertical accuracy m)."""
        if not self.position_ok():
            return ESTIMATOR_NO_POSITION_FLAGS, 99.0, 99.0
        m = self.config.mocap
        return ESTIMATOR_HEALTHY_FLAGS, m.position_noise_m, m.position_noise_m

    def reboot(self) -> None:
        """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN: the firmware restarts (disarmed, position hold,
        streams from their parameters again; parameters and mission kept, as in flash)."""
        self.commander.reboot()
        self.volts = np.zeros(4)
        self.telemetry._next_due.clear()
        self.telemetry.update_stream_rates()
        self.link.status(mv.MAV_SEVERITY_INFO, "Rebooted")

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

    def handle_frame(self, data: bytes) -> None:
        """Decode and act on one datagram / frame(s).  Never raises; see ``all_counters()``."""
        self.link.handle_frame(data)

    def outgoing(self) -> list[bytes]:
        """Frames produced since the last call (telemetry, replies), oldest first."""
        return self.link.outgoing()

    def truth(self) -> Truth:
        """Ground truth (NED / FRD), separate from what MAVLink reports."""
        return self._truth

    def all_counters(self) -> dict[str, int]:
        """Vehicle counters and the codec's (prefixed ``mavlink_``)."""
        d = dict(self.counters)
        d.update({f"mavlink_{k}": v for k, v in self.codec.counters.items()})
        return d

    def set_param(self, name: str, value: float) -> float | None:
        """Set a parameter as PARAM_SET would (None if refused: unknown, non-finite, out of
        range, or outside the model's well-defined region)."""
        return self.param_server.set(name, value)

    # ---- state views (the services own it) ---------------------------------------------------
    @property
    def vehicle_params(self) -> VehicleParams:
        return self.plant.params

    @property
    def wind_ned_mps(self) -> np.ndarray:
        return np.array(self._wind_now, dtype=float)

    @property
    def armed(self) -> bool:
        return self.commander.armed

    @property
    def mode(self) -> FlightMode:
        return self.commander.mode

    @property
    def failsafe(self) -> bool:
        return self.commander.failsafe

    @property
    def reported_mode(self) -> FlightMode:
        """The mode in HEARTBEAT: AUTO_LAND while a failsafe descent is active."""
        return self.commander.reported_mode

    @property
    def landed(self) -> bool:
        return self.commander.landed

    def base_mode(self) -> int:
        return self.commander.base_mode()

    def landed_state(self) -> int:
        return self.commander.landed_state(self.volts, self.plant.params.hover_voltage_v)

    @property
    def mission(self) -> list[dict]:
        return self.missions.mission

    @property
    def mission_current(self) -> int:
        return self.missions.current

    @property
    def statustexts(self) -> list[str]:
        return self.link.statustexts

    @property
    def imu(self) -> Imu:
        return self.sensors.imu

    @property
    def mocap(self) -> Mocap:
        return self.sensors.mocap

    @property
    def motor_speed_sensor(self) -> MotorSpeedSensor:
        return self.sensors.motor_speed_sensor

    @property
    def battery(self) -> Battery:
        return self.sensors.battery

    @property
    def imu_reading(self) -> ImuReading:
        return self.sensors.imu_reading

    @property
    def mocap_reading(self) -> MocapReading:
        return self.sensors.mocap_reading

    @property
    def mocap_velocity_ned_mps(self) -> np.ndarray:
        return self.sensors.mocap_velocity_ned_mps

    @property
    def mocap_velocity_noise_mps(self) -> float:
        return self.sensors.mocap_velocity_noise_mps

    @property
    def motor_speed_reading(self) -> MotorSpeedReading:
        return self.sensors.motor_speed_reading

    @property
    def battery_reading(self) -> BatteryReading:
        return self.sensors.battery_reading

    @property
    def battery_current_a(self) -> float:
        return self.sensors.battery_reading.current_a

    @property
    def battery_consumed_mah(self) -> float:
        return self.sensors.battery.drawn_mah

    def _plant_truth(self) -> Truth:
        """``plant.truth()``; for the full model the same quantities in scalar code (the
        numpy version costs ~35 us a tick; tests/test_vehicle_sensors.py compares them)."""
        if self._fast_truth_slices is None:
            return self.plant.truth()
        x = self.plant.x
        sp, sv, sq, sr, sw = self._fast_truth_slices
        q = x[sq].copy()
        w, qx, qy, qz = q.tolist()
        euler = np.array(quat_to_euler_scalar(w, qx, qy, qz))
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
            self._packed = kernel_layout.pack_params(self.plant.params, thesis_drag=drag)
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
        self.missions.tick(t)
        self.param_server.tick(t)
        self.commander.supervise(t)
        self.volts = self._motor_command(t)
        self._wind_now = np.asarray(self._wind.velocity_ned_mps(t), dtype=float)
        return self.volts, self._wind_now

    def after_physics(self) -> None:
        """Second half of a tick, once ``self.plant`` holds the state at the tick's end."""
        self._ticks += 1
        if self._compiled:
            t = self._ticks * self.tick_s  # self.t_s, read once
            volts = self.volts
            if volts.dtype != np.float64:
                self.volts = volts.astype(np.float64)
            code, truth = self.sensors.run(self.plant.x, self.volts, t, tick_layout.MODE_TICK)
            if code:
                self._state_fault(tick_layout.GUARD_REASONS[code])
                _, truth = self.sensors.run(self.plant.x, self.volts, t,
                                            tick_layout.MODE_NO_GUARD)
            self._truth = truth
            self.gps_telemetry.sample(t, truth)
            self.telemetry.tick(t)
            return
        why = guard.check(self.plant.x, self.model.layout.slices,
                          self.plant.params.max_motor_speed_rad_s)
        if why is not None:
            self._state_fault(why)
        self._truth = self._plant_truth()
        self._sample_sensors()
        self._update_estimator()
        self.gps_telemetry.sample(self.t_s, self._truth)
        self.telemetry.tick(self.t_s)

    def _sample_sensors(self) -> None:
        self.sensors.sample(self.t_s, self._truth, self.volts, self.tick_s,
                            self.plant.params.gravity_mps2)

    def _update_estimator(self) -> None:
        s = self.sensors
        self.estimator.update(self.t_s, s.imu_reading, s.mocap_reading,
                              s.motor_speed_reading.motor_speed_rad_s)

    def _estimate(self, t: float) -> StateEstimate:
        """What the on-board loops fly on: the on-board estimator's state (from the sensors)."""
        return self.estimator.estimate(t)

    def _motor_command(self, t: float) -> np.ndarray:
        vmax = self.plant.params.max_motor_voltage_v
        if not self.commander.armed:
            return np.zeros(4)
        target = self.commander.active_target(t)
        if isinstance(target, MotorTarget):
            # a setpoint is held over several ticks: its clipped volts are computed once per
            # (setpoint, vmax); the array is never written in place (the fleet copies it)
            src = target.volts
            if src is self._motor_src and vmax == self._motor_vmax:
                return self._motor_out
            # min(max(...)) is np.clip's result, -0.0 and NaN included, without its call
            out = np.array([min(max(v, 0.0), vmax)
                            for v in np.asarray(src, dtype=float).tolist()])
            self._motor_src, self._motor_vmax, self._motor_out = src, vmax, out
            return out
        if target is None or self.controller is None:
            if self.commander.failsafe or self.commander.mode is FlightMode.AUTO_LAND:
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

    def _state_fault(self, why: str) -> None:
        """The state left the model's envelope: cut the motors, disarm, put the vehicle down at
        rest (last good north / east, on the ground), report it (STATUSTEXT, SYS_STATUS health
        without the gyro / accelerometer / motor-output bits until the next arming)."""
        self.counters["state_faults"] += 1
        log.warning("vehicle %d: state fault (%s)", self.config.system_id, why)
        p = self.plant.params
        pos = guard.resting_position(self._truth.position_ned_m, p.ground_down_m)
        self.plant.x[:] = self.model.initial_state(p, position_ned_m=pos)
        self.volts = np.zeros(4)
        self.commander.armed = False
        self.commander.failsafe = False
        self.unhealthy_sensors = guard.FAULT_SENSORS
        self._truth = self._plant_truth()
        self.commander.hold_ned_m = np.array(pos, dtype=float)
        self.commander.mode = FlightMode.POSCTL
        self.link.status(mv.MAV_SEVERITY_CRITICAL, guard.FAULT_TEXT)
        if self.controller is not None:
            self.controller.reset()

    def _on_arm(self) -> None:
        self.unhealthy_sensors = 0
        self.control.on_arm()
        if self.controller is not None:
            self.controller.reset()

    # ---- parameter side effects ---------------------------------------------------------------
    def _param_problem(self, name: str, value: float) -> str | None:
        """A ``VEH_*`` value that would take the model out of its well-defined region
        (``sitl_plant.firmware.ranges``), or None."""
        spec = self.params.spec(name)
        if spec.vehicle_field is None:
            return None
        candidate = self.params.vehicle_params(self.base_params).replace(
            **{spec.vehicle_field: float(value)})
        return vehicle_problem(candidate, self.physics_dt_s, self.tick_s)

    def _on_param_changed(self, name: str, value: float) -> None:
        if name.startswith("SIM_WIND_"):
            self._rebuild_wind()
        elif name.startswith("VEH_"):
            new = self.params.vehicle_params(self.base_params)
            self.plant = Plant(self.model, new, self.plant.x, dt_s=self.physics_dt_s,
                               t_s=self.plant.t_s)
            self.sensors.battery.params = new
        elif name == "BAT_CAPACITY":
            b = self.sensors.battery
            b.config = dataclasses.replace(b.config, capacity_mah=value)
        elif name.startswith("SR_"):
            self.telemetry.on_rate_changed(name)

    def _rebuild_wind(self) -> None:
        p = self.params
        self._wind = self._wind_factory(p.get("SIM_WIND_SPD"), p.get("SIM_WIND_DIR"),
                                        p.get("SIM_WIND_TURB"), p.get("SIM_WIND_TC_S"), self.rng)
        self._wind_now = np.asarray(self._wind.velocity_ned_mps(self.t_s), dtype=float)
