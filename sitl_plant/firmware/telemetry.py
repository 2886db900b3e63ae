"""Telemetry: the stream table, its schedule and the messages' content.

Streams (``sitl_plant.firmware_params.STREAM_PARAMS``: an ``SR_*`` rate parameter per message)
are emitted on the on-board tick at or after each due time; HEARTBEAT at
``heartbeat_rate_hz``.  Rates change through the ``SR_*`` parameters, MAV_CMD_SET_MESSAGE_INTERVAL
(param2 us; -1 off, 0 default) and REQUEST_DATA_STREAM (ArduPilot's groups,
``DATA_STREAM_GROUPS``); MAV_CMD_REQUEST_MESSAGE sends one message after the ACK.  Message
content is read from the commander (modes, landed state), the sensors (``SensorSuite``: what a
ground station sees) and a ``VehicleState`` (truth for the magnetometer / barometer, volts,
the plant's parameters).  A flood budget (later) belongs in ``tick``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Protocol

import numpy as np

from core.vehicle import VehicleParams
from links import mavlink as mv
from sitl_plant.firmware.commander import Commander
from sitl_plant.firmware.commands import (
    ACCEPTED,
    DENIED,
    CommandResult,
    CommandServer,
    finite,
)
from sitl_plant.firmware.geo import Home
from sitl_plant.firmware.link import Emit
from sitl_plant.firmware.missions import clamp_int
from sitl_plant.firmware.params import ParamServer
from sitl_plant.firmware.sensing import SensorSuite
from sitl_plant.firmware_params import STREAM_PARAMS
from sitl_plant.model import Truth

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
    | mv.MAV_PROTOCOL_CAPABILITY_FTP
    | mv.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
)
SYS_STATUS_SENSORS = (mv.MAV_SYS_STATUS_SENSOR_3D_GYRO | mv.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                      | mv.MAV_SYS_STATUS_SENSOR_3D_MAG
                      | mv.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                      | mv.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS | mv.MAV_SYS_STATUS_SENSOR_BATTERY
                      | mv.MAV_SYS_STATUS_SENSOR_GPS | mv.MAV_SYS_STATUS_AHRS
                      | mv.MAV_SYS_STATUS_PREARM_CHECK)
#: the bits that fail when the estimator has no position (GPS, AHRS, pre-arm checks)
SYS_STATUS_NEED_POSITION = (mv.MAV_SYS_STATUS_SENSOR_GPS | mv.MAV_SYS_STATUS_AHRS
                            | mv.MAV_SYS_STATUS_PREARM_CHECK)

# REQUEST_DATA_STREAM groups (MAV_DATA_STREAM_*), as ArduPilot groups its streams.
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    1: ("SR_HIGHRES_IMU",),
    2: ("SR_SYS_STATUS", "SR_EXT_STATE", "SR_MIS_CURRENT", "SR_GPS_RAW"),
    3: ("SR_SERVO_OUT",),
    4: ("SR_ACT_STATUS",),
    6: ("SR_LOCAL_POS", "SR_GLOBAL_POS"),
    10: ("SR_ATTITUDE", "SR_ATT_QUAT"),
    11: ("SR_VFR_HUD",),
    12: ("SR_BATTERY", "SR_HOME", "SR_SYS_TIME", "SR_EKF_STATUS", "SR_ALTITUDE"),
}
MSG_TO_STREAM = {msg: name for name, (msg, _) in STREAM_PARAMS.items()}
_I32 = (-2**31, 2**31 - 1)
_I16 = (-2**15, 2**15 - 1)


class VehicleState(Protocol):
    """What the telemetry reads of the vehicle besides its sensors and commander."""

    @property
    def t_s(self) -> float: ...

    @property
    def volts(self) -> np.ndarray: ...

    @property
    def vehicle_params(self) -> VehicleParams: ...

    def truth(self) -> Truth: ...


class TelemetryServer:
    def __init__(self, emit: Emit, params: ParamServer, commander: Commander,
                 sensors: SensorSuite, state: VehicleState, codec_counters: dict[str, int],
                 home: Home, system_id: int, heartbeat_rate_hz: float, tick_s: float,
                 emit_mission_current: Callable[[], None]) -> None:
        self._emit = emit
        self.params = params
        self.commander = commander
        self.sensors = sensors
        self.state = state
        self._codec_counters = codec_counters
        self.home = home
        self.system_id = system_id
        self.heartbeat_rate_hz = heartbeat_rate_hz
        self.tick_s = tick_s
        self.emit_mission_current = emit_mission_current
        self._next_due: dict[str, float] = {}
        self._next_heartbeat = 0.0
        self._stream_rates: list[tuple[str, str, float]] = []
        self.update_stream_rates()
        #: set by the vehicle: the personality (HEARTBEAT, AUTOPILOT_VERSION), the GPS-shaped
        #: streams (``gps.GpsTelemetry``) and whether the estimator has a position
        self.personality = None
        self.extra = None
        self.position_ok: Callable[[], bool] = lambda: True

    def register_commands(self, commands: CommandServer) -> None:
        commands.register(mv.MAV_CMD_SET_MESSAGE_INTERVAL, self.cmd_message_interval)
        commands.register(mv.MAV_CMD_REQUEST_MESSAGE, self.cmd_request_message)
        commands.register(mv.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                          lambda p, t: CommandResult(ACCEPTED.result,
                                                     self.emit_autopilot_version))
        commands.register(mv.MAV_CMD_GET_HOME_POSITION,
                          lambda p, t: CommandResult(ACCEPTED.result, self.emit_home))

    # ---- schedule ------------------------------------------------------------------------------
    def tick(self, t: float) -> None:
        """Emit what is due at ``t`` (the end of an on-board tick)."""
        if t + 1e-9 >= self._next_heartbeat:
            self.emit_heartbeat()
            period = 1.0 / self.heartbeat_rate_hz
            self._next_heartbeat = max(self._next_heartbeat + period, t)
        if t + 1e-9 < self._earliest_due:  # no stream is due: most ticks
            return
        next_due = self._next_due
        earliest = math.inf  # the streams' earliest due time, taken in the same pass
        for stream, msg, rate in self._stream_rates:
            due = next_due.get(stream, t)
            if t + 1e-9 >= due:
                self.emit_stream(msg, t)
                period = max(1.0 / rate, self.tick_s)
                nxt = due + period
                due = next_due[stream] = nxt if nxt > t else t + period
            if due < earliest:
                earliest = due
        self._earliest_due = earliest

    def update_stream_rates(self) -> None:
        get = self.params.get
        self._stream_rates = [(name, msg, get(name)) for name, (msg, _) in STREAM_PARAMS.items()
                              if get(name) > 0]
        #: the earliest due time of the streams (-inf: one is due now, or the table changed)
        self._earliest_due = -math.inf

    def on_rate_changed(self, stream: str) -> None:
        """An ``SR_*`` parameter changed: its stream restarts at the next tick."""
        self._next_due.pop(stream, None)
        self.update_stream_rates()

    # ---- rate requests -------------------------------------------------------------------------
    def cmd_message_interval(self, p: list[float], t: float) -> CommandResult:
        if not finite(p[0], p[1]):
            return DENIED
        name = mv.message_name(int(p[0]))
        if name == "HEARTBEAT":
            return ACCEPTED if p[1] in (0, 1e6) else DENIED
        stream = MSG_TO_STREAM.get(name or "")
        if stream is None:
            return DENIED
        interval_us = p[1]
        if interval_us < 0:
            rate = 0.0
        elif interval_us == 0:
            rate = self.params.table.spec(stream).default
        else:
            rate = 1e6 / interval_us
        self.params.set(stream, rate)
        return ACCEPTED

    def cmd_request_message(self, p: list[float], t: float) -> CommandResult:
        msg_id = int(p[0]) if finite(p[0]) else -1
        sender = self.message_sender(msg_id)
        return CommandResult(ACCEPTED.result, sender) if sender is not None else DENIED

    def message_sender(self, msg_id: int) -> Callable[[], None] | None:
        name = mv.message_name(msg_id) if msg_id >= 0 else None
        special = {
            "AUTOPILOT_VERSION": self.emit_autopilot_version,
            "HOME_POSITION": self.emit_home,
            "HEARTBEAT": self.emit_heartbeat,
            "MISSION_CURRENT": self.emit_mission_current,
        }
        if name in special:
            return special[name]
        if name in MSG_TO_STREAM or name in ("SYSTEM_TIME", "VFR_HUD", "GPS_RAW_INT", "ALTITUDE"):
            return lambda: self.emit_stream(name, self.state.t_s)
        return None

    def on_request_data_stream(self, m) -> None:
        rate = float(m.req_message_rate) if m.start_stop else 0.0
        groups = DATA_STREAM_GROUPS.keys() if m.req_stream_id == 0 else (
            [m.req_stream_id] if m.req_stream_id in DATA_STREAM_GROUPS else [])
        for g in groups:
            for stream in DATA_STREAM_GROUPS[g]:
                self.params.set(stream, rate)

    HANDLERS = {"REQUEST_DATA_STREAM": "on_request_data_stream"}

    # ---- messages ------------------------------------------------------------------------------
    def emit_heartbeat(self) -> None:
        c = self.commander
        pers = self.personality
        autopilot = mv.MAV_AUTOPILOT_PX4 if pers is None else pers.autopilot
        custom = (c.reported_mode.custom_mode if pers is None
                  else pers.custom_mode(c.reported_mode))
        self._emit("HEARTBEAT", type=mv.MAV_TYPE_QUADROTOR, autopilot=autopilot,
                   base_mode=c.base_mode(), custom_mode=custom,
                   system_status=c.system_status(), mavlink_version=3)

    def emit_autopilot_version(self) -> None:
        pers = self.personality
        version = FLIGHT_SW_VERSION if pers is None else pers.flight_sw_version
        vendor, product = (0, 0) if pers is None else (pers.vendor_id, pers.product_id)
        self._emit("AUTOPILOT_VERSION", capabilities=CAPABILITIES,
                   flight_sw_version=version, middleware_sw_version=version,
                   os_sw_version=0, board_version=product << 16,
                   flight_custom_version=b"fnnsitl\x00",
                   middleware_custom_version=bytes(8), os_custom_version=bytes(8),
                   vendor_id=vendor, product_id=product,
                   uid=0x464E4E0000000000 | self.system_id, uid2=bytes(18))

    def emit_home(self) -> None:
        h = self.home
        self._emit("HOME_POSITION", latitude=int(round(h.lat_deg * 1e7)),
                   longitude=int(round(h.lon_deg * 1e7)),
                   altitude=int(round(h.alt_m * 1000)), x=0.0, y=0.0,
                   z=float(self.state.vehicle_params.ground_down_m), q=[1.0, 0.0, 0.0, 0.0],
                   approach_x=0.0, approach_y=0.0, approach_z=0.0,
                   time_usec=int(self.state.t_s * 1e6))

    def battery_remaining_pct(self) -> int:
        return clamp_int(self.sensors.battery_reading.remaining_pct, 0, 100)

    def emit_stream(self, msg: str, t: float) -> None:
        s = self.sensors
        st = self.state
        us = int(t * 1e6)
        mc = s.mocap_reading
        mc_ms = int(round(mc.t_s * 1000)) & 0xFFFFFFFF
        if msg == "ATTITUDE":
            r, pi, y = mc.euler_rad.tolist()
            pr, qr, rr = s.imu_reading.gyro_frd_rad_s.tolist()
            self._emit(msg, time_boot_ms=mc_ms, roll=r, pitch=pi, yaw=y, rollspeed=pr,
                       pitchspeed=qr, yawspeed=rr)
        elif msg == "ATTITUDE_QUATERNION":
            q = mc.quaternion.tolist()
            pr, qr, rr = s.imu_reading.gyro_frd_rad_s.tolist()
            self._emit(msg, time_boot_ms=mc_ms, q1=q[0], q2=q[1], q3=q[2], q4=q[3],
                       rollspeed=pr, pitchspeed=qr, yawspeed=rr,
                       repr_offset_q=[0.0, 0.0, 0.0, 0.0])
        elif msg == "LOCAL_POSITION_NED":
            n, e, d = mc.position_ned_m.tolist()
            vn, ve, vd = s.mocap_velocity_ned_mps.tolist()
            self._emit(msg, time_boot_ms=mc_ms, x=n, y=e, z=d, vx=vn, vy=ve, vz=vd)
        elif msg == "GLOBAL_POSITION_INT":
            n, e, d = mc.position_ned_m.tolist()
            lat, lon = self.home.ne_to_latlon(n, e)
            vn, ve, vd = s.mocap_velocity_ned_mps.tolist()
            hdg = math.degrees(float(mc.euler_rad[2])) % 360.0
            self._emit(msg, time_boot_ms=mc_ms, lat=clamp_int(lat * 1e7, *_I32),
                       lon=clamp_int(lon * 1e7, *_I32),
                       alt=clamp_int((self.home.alt_m - d) * 1000, *_I32),
                       relative_alt=clamp_int(-d * 1000, *_I32),
                       vx=clamp_int(vn * 100, *_I16), vy=clamp_int(ve * 100, *_I16),
                       vz=clamp_int(vd * 100, *_I16), hdg=clamp_int(hdg * 100, 0, 35999))
        elif msg == "HIGHRES_IMU":
            tr = st.truth()
            imu = s.imu_reading
            a, g = imu.accel_frd_mps2.tolist(), imu.gyro_frd_rad_s.tolist()
            mag = (s.rotation_for(tr.quaternion).T @ MAG_FIELD_NED_GAUSS).tolist()
            alt = self.home.alt_m - float(tr.position_ned_m[2])
            pressure_hpa = 1013.25 * max(0.0, 1.0 - 2.25577e-5 * alt) ** 5.25588
            self._emit(msg, time_usec=int(round(imu.t_s * 1e6)), xacc=a[0],
                       yacc=a[1], zacc=a[2],
                       xgyro=g[0], ygyro=g[1], zgyro=g[2],
                       xmag=mag[0], ymag=mag[1], zmag=mag[2],
                       abs_pressure=float(pressure_hpa), diff_pressure=0.0, pressure_alt=alt,
                       temperature=20.0, fields_updated=0x1FFF, id=0)
        elif msg == "SERVO_OUTPUT_RAW":
            vmax = st.vehicle_params.max_motor_voltage_v
            pwm = [clamp_int(1000 + 1000 * v / vmax, 0, 65535) for v in st.volts.tolist()]
            self._emit(msg, time_usec=us & 0xFFFFFFFF, port=0, servo1_raw=pwm[0],
                       servo2_raw=pwm[1], servo3_raw=pwm[2], servo4_raw=pwm[3], servo5_raw=0,
                       servo6_raw=0, servo7_raw=0, servo8_raw=0)
        elif msg == "ACTUATOR_OUTPUT_STATUS":
            act = [0.0] * 32
            act[0:4] = st.volts.tolist()
            act[4:8] = s.motor_speed_reading.motor_speed_rad_s.tolist()
            self._emit(msg, time_usec=us, active=8, actuator=act)
        elif msg == "SYS_STATUS":
            cc = self._codec_counters
            errors = cc["bad_crc"] + cc["truncated"] + cc["bad_frame"] + cc["unknown_id"]
            rejected = cc["unsigned_rejected"] + cc["bad_signature"] + cc["replayed"]
            total = max(1, cc["frames_received"] + errors + rejected)
            sensors = SYS_STATUS_SENSORS
            health = sensors if self.position_ok() else sensors & ~SYS_STATUS_NEED_POSITION
            # no fence, so never breached: healthy, as ArduPilot reports an absent fence
            health |= mv.MAV_SYS_STATUS_GEOFENCE
            self._emit(msg, onboard_control_sensors_present=sensors,
                       onboard_control_sensors_enabled=sensors,
                       onboard_control_sensors_health=health & ~getattr(
                           st, "unhealthy_sensors", 0), load=0,
                       voltage_battery=clamp_int(s.battery_reading.voltage_v * 1000, 0, 65534),
                       current_battery=clamp_int(s.battery_reading.current_a * 100, -1, 32767),
                       battery_remaining=self.battery_remaining_pct(),
                       drop_rate_comm=clamp_int(10000 * (errors + rejected) / total, 0, 10000),
                       errors_comm=clamp_int(errors, 0, 65535), errors_count1=0,
                       errors_count2=0, errors_count3=0, errors_count4=0)
        elif msg == "BATTERY_STATUS":
            cells = s.battery.config.n_cells
            cell_mv = clamp_int(s.battery_reading.voltage_v * 1000 / cells, 0, 65534)
            self._emit(msg, id=0, battery_function=mv.MAV_BATTERY_FUNCTION_ALL,
                       type=mv.MAV_BATTERY_TYPE_LIPO, temperature=32767,
                       voltages=([cell_mv] * cells + [65535] * 10)[:10],
                       current_battery=clamp_int(s.battery_reading.current_a * 100, -1, 32767),
                       current_consumed=clamp_int(s.battery.drawn_mah, 0, 2**31 - 1),
                       energy_consumed=-1, battery_remaining=self.battery_remaining_pct())
        elif msg == "EXTENDED_SYS_STATE":
            self._emit(msg, vtol_state=0, landed_state=self.commander.landed_state(
                st.volts, st.vehicle_params.hover_voltage_v))
        elif msg == "HOME_POSITION":
            self.emit_home()
        elif msg == "MISSION_CURRENT":
            self.emit_mission_current()
        elif self.extra is not None:
            self.extra.emit_stream(msg, t)
