"""The commander: arming, flight modes, supervision (failsafe, takeoff / land, touchdown, AUTO
MISSION progress), the landed state and the target the on-board controller flies.

Modes are PX4's (``FlightMode``: custom_mode = main << 16 | sub << 24, autopilot
MAV_AUTOPILOT_PX4) so that MAVSDK decodes them.  The commander reads the vehicle through
callables (``truth``, ``ground_down_m``, the parameters' ``param``), the offboard setpoint
through ``Offboard`` and the mission through ``MissionServer``; it writes through ``status``
(STATUSTEXT).  Pre-arm checks and a state guard (later) belong in ``cmd_arm_disarm`` /
``set_mode``.
"""

from __future__ import annotations

from collections.abc import Callable
from enum import Enum
from typing import Protocol

import numpy as np

from core.setpoints import PositionTarget, Target
from links import mavlink as mv
from sitl_plant.firmware.commands import (
    ACCEPTED,
    DENIED,
    CommandResult,
    CommandServer,
    finite,
)
from sitl_plant.firmware.link import Status
from sitl_plant.firmware.missions import MissionServer, StepKind
from sitl_plant.firmware.offboard import Offboard
from sitl_plant.model import Truth


class Personality(Protocol):
    """How the autopilot names things (``sitl_plant.firmware.personality.Personality``)."""

    requested: str | None

    def decode_set_mode(self, p: list[float]) -> FlightMode | None: ...

    def accepted(self, p: list[float]) -> None: ...

    def set_requested(self, name: str | None) -> None: ...

    def reset(self) -> None: ...

    def takeoff_relative_m(self, param7: float, home_alt_m: float) -> float | None: ...

    def rtl_alt_m(self, param: Callable[[str], float]) -> float: ...

    def cruise_speed_mps(self, param: Callable[[str], float]) -> float: ...

FORCE_DISARM_MAGIC = 21196.0
GROUND_TOLERANCE_M = 0.05
TOUCHDOWN_HOLD_S = 0.5
TAKEOFF_SPEED_MPS = 1.0
#: AUTO LAND descends towards this far below the ground (it disarms on touchdown first)
LAND_GOAL_BELOW_GROUND_M = 1.0
#: a goto / return target moves towards its goal at the cruise speed and at this climb speed
GOTO_CLIMB_SPEED_MPS = 1.5
#: a return is over the home position (and lands) within this horizontal distance
RTL_ARRIVED_M = 0.5


class FlightMode(Enum):
    """The vehicle's modes and their PX4 encoding (main mode, sub mode)."""

    POSCTL = (3, 0)
    OFFBOARD = (6, 0)
    AUTO_TAKEOFF = (4, 2)
    AUTO_LOITER = (4, 3)
    AUTO_MISSION = (4, 4)
    AUTO_LAND = (4, 6)
    AUTO_RTL = (4, 5)
    AUTO_ORBIT = (3, 1)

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


class Commander:
    def __init__(self, counters: dict[str, int], now_s: Callable[[], float],
                 status: Status, param: Callable[[str], float],
                 truth: Callable[[], Truth],
                 ground_down_m: Callable[[], float], home_alt_m: float, offboard: Offboard,
                 missions: MissionServer, on_arm: Callable[[], None] = lambda: None,
                 offboard_on_setpoint: bool = False,
                 hold_ned_m: np.ndarray | None = None,
                 personality: Personality | None = None) -> None:
        self.counters = counters
        self._now_s = now_s
        self._status = status
        self._param = param
        self._truth = truth
        self._ground_down_m = ground_down_m
        self.home_alt_m = float(home_alt_m)
        self.offboard = offboard
        self.missions = missions
        self._on_arm = on_arm
        self.offboard_on_setpoint = offboard_on_setpoint
        self.armed = False
        self.mode = FlightMode.POSCTL
        self.failsafe = False
        self.hold_ned_m = np.zeros(3) if hold_ned_m is None else np.array(hold_ned_m, float)
        self.hold_yaw_rad = 0.0
        self._ramp_start_t = 0.0
        self._ramp_start_down_m = 0.0
        self._goal_down_m = 0.0
        self._touchdown_since: float | None = None
        self.personality = personality
        #: where a goto / return moves the hold target to (None: the target stays put)
        self.goal_ned_m: np.ndarray | None = None
        self._goal_t: float | None = None
        self._rtl_phase = ""
        self._orbit: tuple[float, float, float, float, float] | None = None

    def register_commands(self, commands: CommandServer) -> None:
        commands.register(mv.MAV_CMD_COMPONENT_ARM_DISARM, self.cmd_arm_disarm)
        commands.register(mv.MAV_CMD_NAV_TAKEOFF, self.cmd_takeoff)
        commands.register(mv.MAV_CMD_NAV_LAND, self.cmd_land)
        commands.register(mv.MAV_CMD_DO_SET_MODE, self.cmd_set_mode)
        commands.register(mv.MAV_CMD_MISSION_START, self.cmd_mission_start)

    # ---- state as reported ---------------------------------------------------------------------
    @property
    def landed(self) -> bool:
        t = self._truth()
        return bool(t.position_ned_m[2] >= self._ground_down_m() - GROUND_TOLERANCE_M
                    and abs(t.velocity_ned_mps[2]) < 0.3)

    @property
    def reported_mode(self) -> FlightMode:
        """The mode in HEARTBEAT: AUTO_LAND while a failsafe descent is active."""
        return FlightMode.AUTO_LAND if self.failsafe else self.mode

    @property
    def mission_active(self) -> bool:
        return self.mode is FlightMode.AUTO_MISSION

    def base_mode(self) -> int:
        bm = mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mv.MAV_MODE_FLAG_STABILIZE_ENABLED
        if self.armed:
            bm |= mv.MAV_MODE_FLAG_SAFETY_ARMED
        if self.mode is FlightMode.OFFBOARD or self.mode.value[0] == 4:
            bm |= mv.MAV_MODE_FLAG_GUIDED_ENABLED | (
                mv.MAV_MODE_FLAG_AUTO_ENABLED if self.mode.value[0] == 4 else 0)
        return bm

    def system_status(self) -> int:
        if self.failsafe:
            return mv.MAV_STATE_CRITICAL
        return mv.MAV_STATE_ACTIVE if self.armed else mv.MAV_STATE_STANDBY

    def landed_state(self, volts: np.ndarray, hover_voltage_v: float) -> int:
        if self.mode is FlightMode.AUTO_TAKEOFF and self.armed:
            return mv.MAV_LANDED_STATE_TAKEOFF
        landed = self.landed
        if landed and (not self.armed or volts.sum() < 4 * 0.8 * hover_voltage_v):
            return mv.MAV_LANDED_STATE_ON_GROUND
        if self.armed and (self.mode is FlightMode.AUTO_LAND or self.failsafe):
            return mv.MAV_LANDED_STATE_LANDING
        return mv.MAV_LANDED_STATE_ON_GROUND if landed else mv.MAV_LANDED_STATE_IN_AIR

    # ---- what the on-board controller flies ----------------------------------------------------
    def active_target(self, t: float) -> Target | None:
        if self.failsafe:
            return PositionTarget(None, np.array([0.0, 0.0, self._param("COM_OBL_DESC")]),
                                  self.hold_yaw_rad)
        if self.mode is FlightMode.OFFBOARD:
            return self.offboard.setpoint
        if self.mode in (FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_LAND):
            takeoff = self.mode is FlightMode.AUTO_TAKEOFF
            speed = TAKEOFF_SPEED_MPS if takeoff else self._param("MPC_LAND_SPEED")
            sign = -1.0 if takeoff else 1.0
            down = self._ramp_start_down_m + sign * speed * (t - self._ramp_start_t)
            down = max(down, self._goal_down_m) if sign < 0 else min(down, self._goal_down_m)
            vel = 0.0 if down == self._goal_down_m else sign * speed
            pos = np.array([self.hold_ned_m[0], self.hold_ned_m[1], down])
            return PositionTarget(pos, np.array([0.0, 0.0, vel]), self.hold_yaw_rad)
        return PositionTarget(self.hold_ned_m.copy(), np.zeros(3), self.hold_yaw_rad)

    # ---- supervision -------------------------------------------------------------------------
    def supervise(self, t: float) -> None:
        if not self.armed:
            self.failsafe = False
            return
        tr = self._truth()
        if (self.mode is FlightMode.OFFBOARD and not self.failsafe
                and not self.offboard.fresh(t, self._param("COM_OF_LOSS_T"))):
            self.failsafe = True
            self.counters["failsafe_events"] += 1
            self.hold_yaw_rad = float(tr.euler_rad[2])
            self._status(mv.MAV_SEVERITY_CRITICAL, "Failsafe: setpoints lost, descending")
        if self.mode is FlightMode.AUTO_TAKEOFF:
            if abs(tr.position_ned_m[2] - self._goal_down_m) < 0.15:
                self.hold_ned_m = np.array([self.hold_ned_m[0], self.hold_ned_m[1],
                                            self._goal_down_m])
                self.set_mode(FlightMode.AUTO_LOITER, t, keep_hold=True)
                self._status(mv.MAV_SEVERITY_INFO, "Takeoff complete")
        elif self.mode is FlightMode.AUTO_MISSION:
            step = self.missions.progress(tr.position_ned_m)
            if step.kind is StepKind.FINISHED:
                self.set_mode(FlightMode.AUTO_LOITER, t)
            elif step.kind is StepKind.LAND:
                self.set_mode(FlightMode.AUTO_LAND, t)
            elif step.kind is StepKind.GOTO:
                self.hold_ned_m = step.target_ned_m
        elif self.mode is FlightMode.AUTO_RTL:
            self._supervise_rtl(t, tr)
        elif self.mode is FlightMode.AUTO_ORBIT and self._orbit is not None:
            self._supervise_orbit(t)
        if self.goal_ned_m is not None:
            self._move_to_goal(t)
        if self.mode is FlightMode.AUTO_LAND or self.failsafe:
            if self.landed:
                if self._touchdown_since is None:
                    self._touchdown_since = t
                elif t - self._touchdown_since >= TOUCHDOWN_HOLD_S:
                    self.disarm("Landed, disarmed")
            else:
                self._touchdown_since = None

    def disarm(self, why: str) -> None:
        self.armed = False
        self.failsafe = False
        self._touchdown_since = None
        if self.mode in (FlightMode.AUTO_LAND, FlightMode.AUTO_TAKEOFF, FlightMode.AUTO_MISSION):
            self.mode = FlightMode.AUTO_LOITER
        self._status(mv.MAV_SEVERITY_INFO, why)

    def set_mode(self, mode: FlightMode, t: float, keep_hold: bool = False) -> None:
        if not keep_hold:
            tr = self._truth()
            self.hold_ned_m = np.array(tr.position_ned_m, dtype=float)
            self.hold_yaw_rad = float(tr.euler_rad[2])
        self._touchdown_since = None
        self.goal_ned_m = None
        self._orbit = None
        if mode is FlightMode.AUTO_LAND:
            self._start_ramp(t, self._ground_down_m() + LAND_GOAL_BELOW_GROUND_M)
        if mode is FlightMode.AUTO_RTL:
            self._rtl_phase = "climb"
        self.mode = mode
        self.failsafe = False

    def _start_ramp(self, t: float, goal_down_m: float) -> None:
        self._ramp_start_t = t
        self._ramp_start_down_m = float(self._truth().position_ned_m[2])
        self._goal_down_m = float(goal_down_m)

    # ---- events from the other services --------------------------------------------------------
    def on_setpoint(self, target: Target, t: float) -> None:
        """An offboard setpoint was accepted: it clears a failsafe, and with
        ``offboard_on_setpoint`` switches an armed POSCTL / LOITER vehicle to OFFBOARD."""
        if self.failsafe and self.mode is FlightMode.OFFBOARD:
            self.failsafe = False
            self._touchdown_since = None
            self._status(mv.MAV_SEVERITY_INFO, "Setpoints regained, failsafe cleared")
        guided = self.personality is not None and self.personality.requested == "GUIDED"
        if ((self.offboard_on_setpoint or guided and self.goal_ned_m is None
             and self.mode is FlightMode.AUTO_LOITER) and self.armed
                and self.mode in (FlightMode.POSCTL, FlightMode.AUTO_LOITER)):
            self.set_mode(FlightMode.OFFBOARD, t)

    def on_mission_cleared(self) -> None:
        """The mission was cleared: AUTO MISSION falls back to LOITER."""
        if self.mode is FlightMode.AUTO_MISSION:
            self.set_mode(FlightMode.AUTO_LOITER, self._now_s())

    # ---- commands ----------------------------------------------------------------------------
    def cmd_arm_disarm(self, p: list[float], t: float) -> CommandResult:
        if not finite(p[0]):
            return DENIED
        if p[0] >= 0.5:
            if not self.armed:
                if self.mode is FlightMode.OFFBOARD and not self.offboard.fresh(
                        t, self._param("COM_OF_LOSS_T")):
                    return DENIED
                self.armed = True
                self._on_arm()
                if self.mode is FlightMode.OFFBOARD:
                    self.hold_ned_m = np.array(self._truth().position_ned_m, dtype=float)
                else:
                    self.set_mode(self.mode if self.mode is not FlightMode.AUTO_LAND
                                  else FlightMode.AUTO_LOITER, t)
                self._status(mv.MAV_SEVERITY_INFO, "Armed")
            return ACCEPTED
        if self.armed and not self.landed and p[1] != FORCE_DISARM_MAGIC:
            return DENIED
        if self.armed:
            self.disarm("Disarmed")
        return ACCEPTED

    def cmd_takeoff(self, p: list[float], t: float) -> CommandResult:
        if not self.armed:
            return CommandResult(mv.MAV_RESULT_TEMPORARILY_REJECTED)
        alt = p[6]
        if self.personality is not None:
            rel = self.personality.takeoff_relative_m(alt, self.home_alt_m)
            rel = self._param("MIS_TAKEOFF_ALT") if rel is None else rel
        else:
            rel = (alt - self.home_alt_m) if finite(alt) else self._param("MIS_TAKEOFF_ALT")
        if not (0.1 <= rel <= 1000.0):
            return DENIED
        self.set_mode(FlightMode.AUTO_TAKEOFF, t)
        self._start_ramp(t, -rel)
        return ACCEPTED

    def cmd_land(self, p: list[float], t: float) -> CommandResult:
        if not self.armed:
            return DENIED
        self.set_mode(FlightMode.AUTO_LAND, t)
        return ACCEPTED

    def cmd_mission_start(self, p: list[float], t: float) -> CommandResult:
        if not self.missions.mission or not self.armed:
            return DENIED
        self.set_mode(FlightMode.AUTO_MISSION, t)
        return ACCEPTED

    def cmd_set_mode(self, p: list[float], t: float) -> CommandResult:
        if not finite(p[0], p[1], p[2]) or not int(p[0]) & mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return DENIED
        mode = (self.personality.decode_set_mode(p) if self.personality is not None
                else FlightMode.from_px4(int(p[1]), int(p[2])))
        if mode is FlightMode.AUTO_RTL and not self.armed:
            return DENIED
        if mode is None or mode is FlightMode.AUTO_TAKEOFF and not self.armed:
            return DENIED
        if mode is self.mode and not self.failsafe:
            self._mode_named(p)
            return ACCEPTED
        if mode is FlightMode.OFFBOARD and (
            self.offboard.setpoint is None
            or not self.offboard.fresh(t, self._param("COM_OF_LOSS_T"))
        ):
            return DENIED
        if mode is FlightMode.AUTO_MISSION and not self.missions.mission:
            return DENIED
        self.set_mode(mode, t)
        self._mode_named(p)
        if mode is FlightMode.AUTO_TAKEOFF:
            self._start_ramp(t, -self._param("MIS_TAKEOFF_ALT"))
        return ACCEPTED

    def _mode_named(self, p: list[float]) -> None:
        if self.personality is not None:
            self.personality.accepted(p)

    def _named(self, name: str | None) -> None:
        if self.personality is not None:
            self.personality.set_requested(name)

    # ---- goto, return, orbit (targets that move) -----------------------------------------------
    def goto(self, target_ned_m: np.ndarray, t: float, yaw_rad: float | None = None) -> bool:
        """Fly to ``target_ned_m`` and hold there (PX4 Hold, ArduPilot GUIDED); the hold target
        moves at the cruise speed.  False if not flying."""
        if not self.armed or self.landed and target_ned_m[2] >= self._ground_down_m() - 0.1:
            return False
        if self.mode is not FlightMode.AUTO_LOITER or self.goal_ned_m is None:
            self.set_mode(FlightMode.AUTO_LOITER, t)
        self.goal_ned_m = np.array(target_ned_m, dtype=float)
        self._goal_t = t
        if yaw_rad is not None and np.isfinite(yaw_rad):
            self.hold_yaw_rad = float(yaw_rad)
        if self.personality is not None and self.personality.requested != "GUIDED":
            self._named("GUIDED")
        return True

    def _move_to_goal(self, t: float) -> None:
        dt = 0.0 if self._goal_t is None else max(0.0, t - self._goal_t)
        self._goal_t = t
        cruise = (self.personality.cruise_speed_mps(self._param) if self.personality is not None
                  else 5.0)
        d = self.goal_ned_m - self.hold_ned_m
        h = float(np.hypot(d[0], d[1]))
        step_h = cruise * dt
        if h > step_h:
            d[:2] *= step_h / h
        d[2] = float(np.clip(d[2], -GOTO_CLIMB_SPEED_MPS * dt, GOTO_CLIMB_SPEED_MPS * dt))
        self.hold_ned_m = self.hold_ned_m + d

    def _supervise_rtl(self, t: float, tr: Truth) -> None:
        rtl_alt = (self.personality.rtl_alt_m(self._param) if self.personality is not None
                   else 10.0)
        down = min(float(tr.position_ned_m[2]), self._ground_down_m() - rtl_alt) \
            if self._rtl_phase == "climb" else self.hold_ned_m[2]
        if self._rtl_phase == "climb":
            self.goal_ned_m = np.array([self.hold_ned_m[0], self.hold_ned_m[1], down])
            self._goal_t = t
            self._rtl_phase = "climbing"
        elif self._rtl_phase == "climbing" and abs(tr.position_ned_m[2]
                                                   - self.goal_ned_m[2]) < 0.3:
            self.goal_ned_m = np.array([0.0, 0.0, self.goal_ned_m[2]])
            self._rtl_phase = "return"
        elif self._rtl_phase == "return" and float(np.hypot(
                tr.position_ned_m[0], tr.position_ned_m[1])) < RTL_ARRIVED_M:
            self.set_mode(FlightMode.AUTO_LAND, t)
            self._status(mv.MAV_SEVERITY_INFO, "RTL: home reached, landing")

    def _supervise_orbit(self, t: float) -> None:
        n0, e0, radius, speed, angle = self._orbit
        dt = 0.0 if self._goal_t is None else max(0.0, t - self._goal_t)
        self._goal_t = t
        angle += speed / radius * dt
        self._orbit = (n0, e0, radius, speed, angle)
        self.hold_ned_m = np.array([n0 + radius * np.cos(angle), e0 + radius * np.sin(angle),
                                    self.hold_ned_m[2]])
        self.hold_yaw_rad = float(angle + np.pi) if speed >= 0 else float(angle)

    def return_to_launch(self, t: float) -> CommandResult:
        if not self.armed:
            return DENIED
        if self.landed:
            self.disarm("RTL on the ground: disarmed")
            return ACCEPTED
        self.set_mode(FlightMode.AUTO_RTL, t)
        self._named("RTL")
        return ACCEPTED

    def orbit(self, center_ne_m: tuple[float, float], radius_m: float, speed_mps: float,
              down_m: float | None, t: float) -> CommandResult:
        if not self.armed or self.landed or not 1.0 <= abs(radius_m) <= 1000.0:
            return DENIED
        tr = self._truth()
        n0, e0 = center_ne_m
        dn, de = tr.position_ned_m[0] - n0, tr.position_ned_m[1] - e0
        angle = float(np.arctan2(de, dn)) if np.hypot(dn, de) > 0.1 else 0.0
        hold_down = float(tr.position_ned_m[2]) if down_m is None else float(down_m)
        self.set_mode(FlightMode.AUTO_ORBIT, t)
        self.hold_ned_m = np.array([n0 + radius_m * np.cos(angle),
                                    e0 + radius_m * np.sin(angle), hold_down])
        self._orbit = (n0, e0, float(radius_m), float(speed_mps), angle)
        self._goal_t = t
        self._named("GUIDED")
        return ACCEPTED

    def reboot(self) -> None:
        """The firmware restarts: disarmed, position hold, no failsafe, nothing in flight."""
        self.armed = False
        self.failsafe = False
        self.mode = FlightMode.POSCTL
        self.goal_ned_m = None
        self._orbit = None
        self._touchdown_since = None
        self.hold_ned_m = np.array(self._truth().position_ned_m, dtype=float)
        if self.personality is not None:
            self.personality.reset()
