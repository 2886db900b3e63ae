"""Guided flight: the goto, return, orbit, land-start, speed and reboot commands, and the
GUIDED goto messages (MISSION_ITEM(_INT) with current = 2, SET_POSITION_TARGET_GLOBAL_INT).

* MAV_CMD_DO_REPOSITION (MAVSDK ``goto_location``): lat / lon (NaN: here), altitude AMSL
  (NaN: this altitude), yaw (NaN: kept) -> hold there (PX4 Hold / ArduPilot GUIDED);
* MAV_CMD_DO_ORBIT: radius, tangential speed, centre (NaN: here), altitude AMSL;
* MAV_CMD_NAV_RETURN_TO_LAUNCH: climb to the return altitude (``RTL_RETURN_ALT`` /
  ``RTL_ALT``), fly home at the cruise speed, land, disarm;
* MAV_CMD_DO_LAND_START: the mission from its DO_LAND_START item if it has one, else land here;
* MAV_CMD_DO_CHANGE_SPEED: the cruise speed (``MPC_XY_CRUISE`` / ``WPNAV_SPEED``);
* MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN (param1 = 1, disarmed only): the firmware restarts after the
  ACK (``on_reboot``).

The targets are converted with the mission server's ``Home`` and frames (relative altitude:
above home; otherwise AMSL).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from links import mavlink as mv
from sitl_plant.firmware.commander import Commander, FlightMode
from sitl_plant.firmware.commands import ACCEPTED, DENIED, CommandResult, CommandServer, finite
from sitl_plant.firmware.missions import RELATIVE_FRAMES, MissionServer
from sitl_plant.firmware.personality import Personality

MAV_CMD_DO_LAND_START = 189
MAV_CMD_DO_CHANGE_SPEED = 178
MAV_CMD_DO_REPOSITION = 192
MAV_CMD_DO_ORBIT = 34
MAV_CMD_NAV_RETURN_TO_LAUNCH = 20
MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN = 246
DEFAULT_ORBIT_SPEED_MPS = 1.0


class Guided:
    def __init__(self, commander: Commander, missions: MissionServer, personality: Personality,
                 counters: dict[str, int], now_s: Callable[[], float],
                 set_param: Callable[[str, float], float | None],
                 on_reboot: Callable[[], None]) -> None:
        self.commander = commander
        self.missions = missions
        self.personality = personality
        self.counters = counters
        self._now_s = now_s
        self._set_param = set_param
        self._on_reboot = on_reboot

    def register_commands(self, commands: CommandServer) -> None:
        commands.register(MAV_CMD_DO_REPOSITION, self.cmd_reposition)
        commands.register(MAV_CMD_DO_ORBIT, self.cmd_orbit)
        commands.register(MAV_CMD_NAV_RETURN_TO_LAUNCH,
                          lambda p, t: self.commander.return_to_launch(t))
        commands.register(MAV_CMD_DO_LAND_START, self.cmd_land_start)
        commands.register(MAV_CMD_DO_CHANGE_SPEED, self.cmd_change_speed)
        commands.register(MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, self.cmd_reboot)

    # ---- conversions ---------------------------------------------------------------------------
    def _here(self) -> np.ndarray:
        return np.array(self.commander._truth().position_ned_m, dtype=float)

    def target_ned(self, lat_deg: float, lon_deg: float, alt_m: float,
                   relative: bool) -> np.ndarray | None:
        here = self._here()
        home = self.missions.home
        if finite(lat_deg, lon_deg) and not (lat_deg == 0 and lon_deg == 0):
            if not (-90 <= lat_deg <= 90 and -180 <= lon_deg <= 180):
                return None
            n, e = home.latlon_to_ne(lat_deg, lon_deg)
        else:
            n, e = here[0], here[1]
        down = (-alt_m if relative else home.alt_m - alt_m) if finite(alt_m) else here[2]
        target = np.array([n, e, down])
        if not np.all(np.isfinite(target)) or np.hypot(n, e) > 100_000.0:
            return None
        return target

    # ---- commands ------------------------------------------------------------------------------
    def cmd_reposition(self, p: list[float], t: float) -> CommandResult:
        target = self.target_ned(p[4], p[5], p[6], relative=False)
        if target is None:
            return DENIED
        if finite(p[0]) and p[0] > 0:
            self.cmd_change_speed([0.0, p[0], -1.0, 0, 0, 0, 0], t)
        yaw = math.radians(p[3]) if finite(p[3]) else None
        return ACCEPTED if self.commander.goto(target, t, yaw) else DENIED

    def cmd_orbit(self, p: list[float], t: float) -> CommandResult:
        if not finite(p[0]):
            return DENIED
        centre = self.target_ned(p[4], p[5], p[6], relative=False)
        if centre is None:
            return DENIED
        speed = p[1] if finite(p[1]) and p[1] != 0 else DEFAULT_ORBIT_SPEED_MPS
        down = centre[2] if finite(p[6]) else None
        return self.commander.orbit((centre[0], centre[1]), float(p[0]), float(speed), down, t)

    def cmd_land_start(self, p: list[float], t: float) -> CommandResult:
        c = self.commander
        if not c.armed:
            return DENIED
        starts = [i for i, it in enumerate(self.missions.mission)
                  if it["command"] == MAV_CMD_DO_LAND_START]
        if starts:
            self.missions.current = starts[0]
            c.set_mode(FlightMode.AUTO_MISSION, t)
            c._named("AUTO")
        else:
            c.set_mode(FlightMode.AUTO_LAND, t)
            c._named("LAND")
        return ACCEPTED

    def cmd_change_speed(self, p: list[float], t: float) -> CommandResult:
        if not finite(p[1]) or p[1] <= 0:
            return ACCEPTED if finite(p[1]) and p[1] == -1 else DENIED
        if self.personality.name == "px4":
            self._set_param("MPC_XY_CRUISE", p[1])
        else:
            self._set_param("WPNAV_SPEED", p[1] * 100.0)
        return ACCEPTED

    def cmd_reboot(self, p: list[float], t: float) -> CommandResult:
        if not finite(p[0]) or int(p[0]) != 1:
            return ACCEPTED if finite(p[0]) and int(p[0]) == 0 else DENIED
        if self.commander.armed:
            return DENIED
        return CommandResult(ACCEPTED.result, self._on_reboot)

    # ---- messages ------------------------------------------------------------------------------
    def on_guided_item(self, m, scale: float) -> None:
        """A MISSION_ITEM(_INT) with current = 2: a GUIDED goto (ArduPilot's habit)."""
        target = self.target_ned(m.x * scale, m.y * scale, m.z, int(m.frame) in RELATIVE_FRAMES)
        ok = target is not None and self.commander.goto(target, self._now_s())
        self.missions._ack(m, mv.MAV_MISSION_ACCEPTED if ok else mv.MAV_MISSION_ERROR)

    def on_set_position_target_global_int(self, m) -> None:
        if int(m.type_mask) & 0b111 == 0b111:  # no position: velocity / acceleration only
            self.counters["ignored_messages"] += 1
            return
        frame = int(m.coordinate_frame)
        relative = frame in RELATIVE_FRAMES or frame == 11  # 11: GLOBAL_TERRAIN_ALT_INT
        target = self.target_ned(m.lat_int * 1e-7, m.lon_int * 1e-7, m.alt, relative)
        yaw = None if int(m.type_mask) & 0x400 else float(m.yaw)
        if target is None or not self.commander.goto(target, self._now_s(), yaw):
            self.counters["invalid_setpoint"] += 1

    HANDLERS = {"SET_POSITION_TARGET_GLOBAL_INT": "on_set_position_target_global_int"}
