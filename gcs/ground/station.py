"""The ground station: MAVLink in, state estimate, mission phases, controller, MAVLink out.

``GroundStation`` is clock-agnostic and transport-agnostic: the loop that owns time feeds it
received frames (``on_frames(frames, now_s)``) and calls ``tick(now_s)`` at the control rate
(50 Hz); ``tick`` returns the frames to send.  It only ever sees what arrives over the link —
never the plant's state.

Phases (``gcs.records.metrics.Phase``): CONNECT (a HEARTBEAT from the target), ARM (ARM_DISARM, then
DO_SET_MODE to PX4 OFFBOARD while streaming setpoints), TAKEOFF (a climb to the take-off point
at ``takeoff_speed_mps``), HOVER_SETTLE (``hover_settle_s``), LEG (each straight leg on a
trapezoidal speed profile), HOLD (``hold_s`` at each waypoint once within its tolerance), LAND
(descend, disarm on touch-down), DONE.  The run stops at ``duration_s`` whatever the phase.

Commands: ``offboard-motors`` sends SET_ACTUATOR_CONTROL_TARGET (group 0, controls[0..3] = motor
voltage / max_motor_voltage_v, motors 1 front, 2 left, 3 rear, 4 right); ``offboard-attitude``
sends SET_ATTITUDE_TARGET (quaternion + normalised collective thrust, body rates ignored).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.modes import ControlMode, Phase
from core.protocols import Controller
from core.setpoints import AttitudeTarget, PositionTarget
from core.vehicle import VehicleParams
from gcs.ground.estimator import StateEstimator
from gcs.ground.mission import Mission
from gcs.ground.trajectory import LegProfile, vertical_leg
from links import mavlink as mv

log = logging.getLogger(__name__)

#: PX4 custom mode of OFFBOARD (main mode 6 in bits 16-23), as the SITL vehicle reports it
PX4_OFFBOARD_MAIN = 6
#: ArduPilot Copter's GUIDED (mode 4): where it takes setpoints, as PX4 does in OFFBOARD
ARDUPILOT_GUIDED = 4
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
COMMAND_RETRY_S = 0.5
TOUCHDOWN_ALT_M = 0.05
GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = 190  # MAV_COMP_ID_MISSIONPLANNER


@dataclass(frozen=True)
class StationConfig:
    mode: ControlMode = ControlMode.OFFBOARD_MOTORS
    rate_hz: float = 50.0
    accel_mps2: float = 1.75  # the seed's legs reach 3.5 m/s "in about 2 s"
    target_system: int = 1
    target_component: int = 1
    land_at_end: bool = True
    takeoff_tolerance_m: float = 0.15
    #: the acceleration feed-forward is read this far ahead on the reference, so the tilt it
    #: asks for arrives in time through the attitude loop's lag and the link (see docs/PID.md)
    feedforward_lead_s: float = 0.3


class GroundStation:
    """See the module docstring."""

    def __init__(
        self,
        mission: Mission,
        controller: Controller,
        params: VehicleParams,
        config: StationConfig | None = None,
        codec: mv.MavlinkCodec | None = None,
        estimator: StateEstimator | None = None,
        on_frame_in: Callable[[bytes, float], None] | None = None,
        on_frame_out: Callable[[bytes, float], None] | None = None,
        on_message: Callable[[object, bytes, float], None] | None = None,
        on_phase: Callable[[Phase, float], None] | None = None,
    ) -> None:
        self.mission = mission
        self.controller = controller
        self.params = params
        self.config = config or StationConfig()
        self.codec = codec or mv.MavlinkCodec(GCS_SYSTEM_ID, GCS_COMPONENT_ID)
        self.estimator = estimator or StateEstimator()
        self._on_frame_in = on_frame_in
        self._on_frame_out = on_frame_out
        self._on_message = on_message
        self._on_phase = on_phase
        self.phase = Phase.CONNECT
        self.leg_index = -1
        self.first_leg_start_s: float | None = None
        self.finished = False
        self.heartbeat_seen = False
        self.armed = False
        self.autopilot: int | None = None
        self.offboard = False
        self.failsafe_events = 0
        self.statustexts: list[str] = []
        #: why this station may not fly the vehicle (another ground station controls it)
        self.control_denied: str | None = None
        self.acks: dict[int, int] = {}
        self.messages_received = 0
        self.ticks = 0
        self._phase_t0 = 0.0
        self._profile: LegProfile | None = None
        self._next_heartbeat_s = 0.0
        self._next_command_s = 0.0
        self._timesync_sent: dict[int, float] = {}
        self._touchdown_since: float | None = None
        self._arm_requested = False
        self._armed_on_connect = False
        self.setpoint_position_ned_m = np.asarray(mission.start_ned_m, float)
        self.setpoint_velocity_ned_mps = np.zeros(3)
        self.setpoint_acceleration_ned_mps2 = np.zeros(3)
        self.last_command: np.ndarray | AttitudeTarget | None = None
        self.last_estimate = None

    # ---- inputs ------------------------------------------------------------------------------
    def on_frames(self, frames: list[bytes], now_s: float) -> None:
        for frame in frames:
            if self._on_frame_in is not None:
                self._on_frame_in(frame, now_s)
            for msg in self.codec.decode(frame):
                self._handle(msg, now_s)
                if self._on_message is not None:
                    self._on_message(msg, frame, now_s)

    def _from_target(self, msg) -> bool:
        return msg.get_srcSystem() == self.config.target_system

    def _handle(self, msg, now_s: float) -> None:
        if not self._from_target(msg):
            return
        self.messages_received += 1
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.get_srcComponent() == self.config.target_component:
                self.heartbeat_seen = True
                self.armed = bool(msg.base_mode & mv.MAV_MODE_FLAG_SAFETY_ARMED)
                self.autopilot = int(msg.autopilot)
                self.offboard = (msg.custom_mode == ARDUPILOT_GUIDED
                                 if self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
                                 else ((msg.custom_mode >> 16) & 0xFF) == PX4_OFFBOARD_MAIN)
        elif kind == "COMMAND_ACK":
            self.acks[int(msg.command)] = int(msg.result)
            if (msg.command == mv.MAV_CMD_COMPONENT_ARM_DISARM and self._armed_on_connect
                    and self.control_denied is None):
                self.control_denied = (f"vehicle {self.config.target_system} is controlled by "
                                       "another ground station (armed before we connected)")
            if msg.result == mv.MAV_RESULT_ACCEPTED:
                if msg.command == mv.MAV_CMD_COMPONENT_ARM_DISARM:
                    self.armed = self._arm_requested
                elif msg.command == mv.MAV_CMD_DO_SET_MODE:
                    self.offboard = True
        elif kind == "TIMESYNC":
            sent = self._timesync_sent.pop(int(msg.ts1), None)
            if msg.tc1 != 0 and sent is not None:
                self.estimator.on_timesync(sent, msg.tc1 * 1e-9, now_s)
        elif kind == "STATUSTEXT":
            text = msg.text if isinstance(msg.text, str) else bytes(msg.text).decode(
                "utf-8", "replace")
            text = text.rstrip("\x00")
            self.statustexts.append(text)
            if "is controlled by system" in text and self.control_denied is None:
                self.control_denied = text
            if "failsafe" in text.lower() and "recover" not in text.lower():
                self.failsafe_events += 1
        else:
            self.estimator.handle(msg)

    # ---- the 50 Hz tick -----------------------------------------------------------------------
    def _enter(self, phase: Phase, now_s: float) -> None:
        self.phase = phase
        self._phase_t0 = now_s
        log.debug("t=%.3f phase %s", now_s, phase.name)
        if self._on_phase is not None:
            self._on_phase(phase, now_s)

    def _send(self, out: list[bytes], name: str, now_s: float, **fields) -> None:
        frame = self.codec.pack_fields(name, fields)
        out.append(frame)
        if self._on_frame_out is not None:
            self._on_frame_out(frame, now_s)

    def _command_long(self, out, now_s, command: int, *p: float) -> None:
        if command == mv.MAV_CMD_COMPONENT_ARM_DISARM:
            self._arm_requested = bool(p and p[0] > 0.5)
        params = list(p) + [0.0] * (7 - len(p))
        self._send(out, "COMMAND_LONG", now_s, target_system=self.config.target_system,
                   target_component=self.config.target_component, command=command,
                   confirmation=0, param1=params[0], param2=params[1], param3=params[2],
                   param4=params[3], param5=params[4], param6=params[5], param7=params[6])

    def tick(self, now_s: float) -> list[bytes]:
        """One control period: phases, estimate, controller, commands.  Returns frames to send."""
        out: list[bytes] = []
        self.ticks += 1
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = now_s + 1.0
            self._send(out, "HEARTBEAT", now_s, type=mv.MAV_TYPE_GCS,
                       autopilot=mv.MAV_AUTOPILOT_INVALID, base_mode=0, custom_mode=0,
                       system_status=mv.MAV_STATE_ACTIVE, mavlink_version=3)
            ts = int(round(now_s * 1e9))
            self._timesync_sent[ts] = now_s
            self._send(out, "TIMESYNC", now_s, tc1=0, ts1=ts)
        if self.finished:
            return out
        if now_s >= self.mission.duration_s:
            self._finish(now_s)
            return out
        m = self.mission
        if self.phase == Phase.CONNECT:
            if self.heartbeat_seen and self.estimator.ready:
                self._enter(Phase.ARM, now_s)
            else:
                return out
        est = self.estimator.estimate(now_s)
        self.last_estimate = est
        pos = est.position_ned_m
        if self.phase == Phase.ARM:
            if self.armed and not self._arm_requested and not self._armed_on_connect:
                # armed by someone else: ask anyway, so that the vehicle names its controller
                self._armed_on_connect = True
                self._command_long(out, now_s, mv.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
            self._hold(np.asarray(m.start_ned_m, float))
            if now_s >= self._next_command_s:
                self._next_command_s = now_s + COMMAND_RETRY_S
                if not self.armed:
                    self._command_long(out, now_s, mv.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
                elif not self.offboard:
                    ardupilot = self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
                    self._command_long(out, now_s, mv.MAV_CMD_DO_SET_MODE,
                                       float(mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                       float(ARDUPILOT_GUIDED if ardupilot
                                             else PX4_OFFBOARD_MAIN), 0.0)
            if self.armed and self.offboard:
                start = np.array([pos[0], pos[1], m.start_ned_m[2]])
                self._profile = LegProfile(
                    vertical_leg(start, m.takeoff_ned_m, m.takeoff_speed_mps),
                    accel_mps2=m.takeoff_speed_mps,
                )
                self.controller.reset()
                self._enter(Phase.TAKEOFF, now_s)
        elif self.phase == Phase.TAKEOFF:
            self._follow(now_s)
            if (now_s - self._phase_t0 >= self._profile.duration_s
                    and np.linalg.norm(pos - m.takeoff_ned_m) < self.config.takeoff_tolerance_m):
                self._hold(m.takeoff_ned_m)
                self._enter(Phase.HOVER_SETTLE, now_s)
        elif self.phase == Phase.HOVER_SETTLE:
            if now_s - self._phase_t0 >= m.hover_settle_s:
                self.first_leg_start_s = now_s
                self._start_leg(0, now_s)
        elif self.phase == Phase.LEG:
            self._follow(now_s)
            wp = m.waypoints[self.leg_index]
            if (now_s - self._phase_t0 >= self._profile.duration_s
                    and np.linalg.norm(pos - np.asarray(wp.ned_m, float)) <= wp.tolerance_m):
                self._hold(np.asarray(wp.ned_m, float))
                self._enter(Phase.HOLD, now_s)
        elif self.phase == Phase.HOLD:
            wp = m.waypoints[self.leg_index]
            if now_s - self._phase_t0 >= wp.hold_s:
                if self.leg_index + 1 < len(m.waypoints):
                    self._start_leg(self.leg_index + 1, now_s)
                elif self.config.land_at_end:
                    here = np.asarray(wp.ned_m, float)
                    ground = np.array([here[0], here[1], m.ground_down_m])
                    self._profile = LegProfile(vertical_leg(here, ground, m.takeoff_speed_mps),
                                               accel_mps2=m.takeoff_speed_mps)
                    self._enter(Phase.LAND, now_s)
                else:
                    self._finish(now_s)
                    return out
        elif self.phase == Phase.LAND:
            self._follow(now_s)
            if pos[2] >= m.ground_down_m - TOUCHDOWN_ALT_M and abs(est.velocity_ned_mps[2]) < 0.2:
                self._touchdown_since = self._touchdown_since or now_s
                if now_s - self._touchdown_since >= 0.5:
                    self._command_long(out, now_s, mv.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
                    self._finish(now_s)
                    return out
            else:
                self._touchdown_since = None
        self._control(out, now_s, est)
        return out

    def _hold(self, point: np.ndarray) -> None:
        self._profile = None
        self.setpoint_position_ned_m = np.asarray(point, float).copy()
        self.setpoint_velocity_ned_mps = np.zeros(3)
        self.setpoint_acceleration_ned_mps2 = np.zeros(3)

    def _follow(self, now_s: float) -> None:
        tau = now_s - self._phase_t0
        p, v, _ = self._profile.reference(tau)
        _, _, a = self._profile.reference(tau + self.config.feedforward_lead_s)
        self.setpoint_position_ned_m, self.setpoint_velocity_ned_mps = p, v
        self.setpoint_acceleration_ned_mps2 = a

    def _start_leg(self, index: int, now_s: float) -> None:
        self.leg_index = index
        leg = self.mission.legs()[index]
        self._profile = LegProfile(leg, self._accel_for(leg.speed_mps))
        self._enter(Phase.LEG, now_s)
        self._follow(now_s)

    def _accel_for(self, speed_mps: float) -> float:
        """The leg's ramp: the seed's ~2 s to cruise speed, capped by the tilt limit."""
        cap = 0.6 * self.params.gravity_mps2 * math.tan(math.radians(self.mission.max_tilt_deg))
        return min(max(self.config.accel_mps2, speed_mps / 2.0), cap)

    def _finish(self, now_s: float) -> None:
        self.finished = True
        if self.phase != Phase.DONE:
            self._enter(Phase.DONE, now_s)

    def _control(self, out: list[bytes], now_s: float, est) -> None:
        target = PositionTarget(self.setpoint_position_ned_m.copy(),
                                self.setpoint_velocity_ned_mps.copy(),
                                math.radians(self.mission.yaw_deg),
                                self.setpoint_acceleration_ned_mps2.copy())
        cmd = self.controller.update(now_s, est, target)
        self.last_command = cmd
        c = self.config
        if isinstance(cmd, AttitudeTarget):
            q = np.asarray(cmd.quaternion, float)
            self._send(out, "SET_ATTITUDE_TARGET", now_s,
                       time_boot_ms=int(now_s * 1000) & 0xFFFFFFFF,
                       target_system=c.target_system, target_component=c.target_component,
                       type_mask=0b00000111, q=[float(a) for a in q], body_roll_rate=0.0,
                       body_pitch_rate=0.0, body_yaw_rate=0.0,
                       thrust=float(min(max(float(cmd.thrust_norm), 0.0), 1.0)))
        else:
            vmax = self.params.max_motor_voltage_v
            # min(max(...)) is np.clip's result, -0.0 and NaN included, without its call
            controls = [float(min(max(v / vmax, 0.0), 1.0))
                        for v in np.asarray(cmd, float).tolist()]
            self._send(out, "SET_ACTUATOR_CONTROL_TARGET", now_s,
                       time_usec=int(now_s * 1e6), group_mlx=0,
                       target_system=c.target_system, target_component=c.target_component,
                       controls=controls + [0.0] * 4)
