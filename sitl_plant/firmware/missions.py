"""The mission server (mission type 0) and the AUTO MISSION progress.

Protocol, as MAVLink's mission micro-service: MISSION_COUNT -> MISSION_REQUEST_INT per item
(repeated every ``MISSION_RETRY_S`` up to ``MISSION_MAX_RETRIES`` times, then MISSION_ACK
OPERATION_CANCELLED) -> MISSION_ITEM_INT (or MISSION_ITEM, converted) -> MISSION_ACK ACCEPTED;
MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT / MISSION_REQUEST -> MISSION_ITEM_INT
/ MISSION_ITEM; MISSION_CLEAR_ALL; MISSION_SET_CURRENT -> MISSION_CURRENT.  Items are stored with
integer x / y (degrees x 10^7, or 10^-4 m in LOCAL_NED).

``progress(position_ned_m)`` advances the mission flown in AUTO MISSION and returns a
``MissionStep`` for the commander (fly to a target, land, or finished).  Each item received is
checked by ``check_item`` (the vehicle's: ``sitl_plant.firmware.mission_check``); a bad one is
answered with MISSION_ACK of the matching error and a STATUSTEXT, the upload ends and the
mission flown before stays intact.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from links import mavlink as mv
from sitl_plant.firmware.commands import ACCEPTED, DENIED, CommandResult, finite
from sitl_plant.firmware.geo import Home
from sitl_plant.firmware.link import Emit, Status

MISSION_RETRY_S = 1.0
MISSION_MAX_RETRIES = 5
MAX_MISSION_ITEMS = 1000
NAV_COMMANDS = (mv.MAV_CMD_NAV_WAYPOINT, mv.MAV_CMD_NAV_TAKEOFF, mv.MAV_CMD_NAV_LOITER_UNLIM)
GLOBAL_FRAMES = (mv.MAV_FRAME_GLOBAL, mv.MAV_FRAME_GLOBAL_INT, mv.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                 mv.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)
RELATIVE_FRAMES = (mv.MAV_FRAME_GLOBAL_RELATIVE_ALT, mv.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT)


def clamp_int(value: float, lo: int, hi: int) -> int:
    """``round(value)`` clipped to lo..hi (non-finite: the nearer end)."""
    if not math.isfinite(value):
        return lo if value < 0 else hi
    return int(min(max(round(value), lo), hi))


@dataclass
class _Upload:
    count: int
    sysid: int
    compid: int
    items: list = field(default_factory=list)
    last_request_t: float = 0.0
    retries: int = 0
    request: str = "MISSION_REQUEST_INT"


class StepKind(Enum):
    FINISHED = "finished"  # no item left: hold where it is
    LAND = "land"  # a NAV_LAND item
    GOTO = "goto"  # fly to ``target_ned_m``
    NONE = "none"  # an item skipped: nothing to change this tick


@dataclass(frozen=True)
class MissionStep:
    kind: StepKind
    target_ned_m: np.ndarray | None = None


class MissionServer:
    def __init__(self, emit: Emit, status: Status,
                 counters: dict[str, int], now_s: Callable[[], float], home: Home,
                 acceptance_radius_m: Callable[[], float], is_active: Callable[[], bool],
                 on_cleared: Callable[[], None],
                 check_item: Callable[[dict], tuple[int, str] | None] | None = None) -> None:
        self._emit = emit
        self._status = status
        self.counters = counters
        self._now_s = now_s
        self.home = home
        self._acceptance_radius_m = acceptance_radius_m
        self._is_active = is_active
        self._on_cleared = on_cleared
        self._check_item = check_item
        self.mission: list[dict] = []
        self.current = 0
        self._upload: _Upload | None = None
        #: the item request sent first (MISSION_REQUEST after a float MISSION_ITEM)
        self.request_message = "MISSION_REQUEST_INT"
        #: ArduPilot: seq 0 is home (replaced by it on upload, never flown, always downloaded)
        self.home_is_seq0 = False
        #: MISSION_ITEM(_INT) with current = 2 (a GUIDED goto) goes here: (message, x/y scale)
        self.on_guided_item: Callable[[object, float], None] | None = None

    # ---- timing: upload retries --------------------------------------------------------------
    def tick(self, t_s: float) -> None:
        """Repeat an unanswered item request, or give the upload up."""
        up = self._upload
        if up is not None and t_s - up.last_request_t > MISSION_RETRY_S:
            if up.retries >= MISSION_MAX_RETRIES:
                self._emit("MISSION_ACK", target_system=up.sysid, target_component=up.compid,
                           type=mv.MAV_MISSION_OPERATION_CANCELLED, mission_type=0)
                self._upload = None
            else:
                up.retries += 1
                self._request_item(t_s)

    # ---- outbound ----------------------------------------------------------------------------
    def emit_current(self) -> None:
        active = self._is_active()
        state = (mv.MISSION_STATE_NO_MISSION if not self.mission else
                 mv.MISSION_STATE_ACTIVE if active else
                 mv.MISSION_STATE_COMPLETE if self.current >= len(self.mission) else
                 mv.MISSION_STATE_NOT_STARTED)
        self._emit("MISSION_CURRENT", seq=min(self.current, 65535),
                   total=min(len(self.mission), 65535), mission_state=state,
                   mission_mode=1 if active else 0)

    def _ack(self, m, result: int, mission_type: int = 0) -> None:
        self._emit("MISSION_ACK", target_system=m.get_srcSystem(),
                   target_component=m.get_srcComponent(), type=result, mission_type=mission_type)

    def _request_item(self, t: float) -> None:
        up = self._upload
        up.last_request_t = t
        self._emit(up.request, target_system=up.sysid, target_component=up.compid,
                   seq=len(up.items), mission_type=0)

    # ---- upload ------------------------------------------------------------------------------
    def on_mission_count(self, m) -> None:
        mtype = int(getattr(m, "mission_type", 0))
        if mtype != mv.MAV_MISSION_TYPE_MISSION:
            self._ack(m, mv.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if m.count == 0:
            self.clear()
            self._ack(m, mv.MAV_MISSION_ACCEPTED)
            return
        if m.count > MAX_MISSION_ITEMS:
            self._ack(m, mv.MAV_MISSION_NO_SPACE)
            return
        self._upload = _Upload(int(m.count), m.get_srcSystem(), m.get_srcComponent(),
                               request=self.request_message)
        self._request_item(self._now_s())

    def on_mission_item_int(self, m, scale_float: bool = False) -> None:
        if int(m.current) == 2 and self.on_guided_item is not None:
            self.on_guided_item(m, 1.0 if scale_float else 1e-7)
            return
        up = self._upload
        if up is None or int(getattr(m, "mission_type", 0)) != 0:
            self.counters["ignored_messages"] += 1
            return
        if scale_float:
            up.request = "MISSION_REQUEST"
        if m.seq != len(up.items):
            if m.seq > len(up.items):
                self._request_item(self._now_s())
            return
        x, y = (m.x, m.y)
        if scale_float and not finite(x, y):
            self._refuse(m, (mv.MAV_MISSION_INVALID_PARAM5_X if not finite(x)
                             else mv.MAV_MISSION_INVALID_PARAM6_Y, "x / y not finite"))
            return
        if scale_float:
            local = m.frame in (mv.MAV_FRAME_LOCAL_NED,)
            f = 1e4 if local else 1e7
            x = clamp_int(x * f, -2**31, 2**31 - 1) if math.isfinite(x) else 0
            y = clamp_int(y * f, -2**31, 2**31 - 1) if math.isfinite(y) else 0
        item = {
            "seq": m.seq, "frame": int(m.frame), "command": int(m.command),
            "current": int(m.current), "autocontinue": int(m.autocontinue),
            "param1": float(m.param1), "param2": float(m.param2), "param3": float(m.param3),
            "param4": float(m.param4), "x": int(x), "y": int(y), "z": float(m.z),
        }
        bad = self._check_item(item) if self._check_item is not None else None
        if bad is not None:
            self._refuse(m, bad)
            return
        up.items.append(item)
        up.retries = 0
        self.counters["mission_items_received"] += 1
        if len(up.items) < up.count:
            self._request_item(self._now_s())
            return
        self.mission = up.items
        self._upload = None
        if self.home_is_seq0:
            self.mission[0] = self.home_item()
        self.current = 1 if self.home_is_seq0 and len(self.mission) > 1 else 0
        self._ack(m, mv.MAV_MISSION_ACCEPTED)
        self._status(mv.MAV_SEVERITY_INFO, f"Mission accepted: {len(self.mission)} items")
        self.emit_current()

    def _refuse(self, m, bad: tuple[int, str]) -> None:
        """End the upload on a bad item (the earlier mission stays)."""
        result, why = bad
        self._upload = None
        self.counters["mission_items_refused"] = self.counters.get("mission_items_refused", 0) + 1
        self._ack(m, result)
        self._status(mv.MAV_SEVERITY_WARNING, f"Mission item {m.seq} refused: {why}")

    def on_mission_item(self, m) -> None:
        self.on_mission_item_int(m, scale_float=True)

    def on_mission_ack(self, m) -> None:
        pass

    # ---- download, clear, set current ----------------------------------------------------------
    def home_item(self) -> dict:
        """Seq 0 of an ArduPilot mission: home, as a NAV_WAYPOINT in the global frame (AMSL)."""
        return {"seq": 0, "frame": mv.MAV_FRAME_GLOBAL, "command": mv.MAV_CMD_NAV_WAYPOINT,
                "current": 0, "autocontinue": 1, "param1": 0.0, "param2": 0.0, "param3": 0.0,
                "param4": 0.0, "x": int(round(self.home.lat_deg * 1e7)),
                "y": int(round(self.home.lon_deg * 1e7)), "z": float(self.home.alt_m)}

    def download_items(self) -> list[dict]:
        """What a download returns: the mission (ArduPilot: home at seq 0, even when empty)."""
        if self.home_is_seq0 and not self.mission:
            return [self.home_item()]
        return self.mission

    def on_mission_request_list(self, m) -> None:
        mtype = int(getattr(m, "mission_type", 0))
        count = len(self.download_items()) if mtype == mv.MAV_MISSION_TYPE_MISSION else 0
        self._emit("MISSION_COUNT", target_system=m.get_srcSystem(),
                   target_component=m.get_srcComponent(), count=count, mission_type=mtype)

    def on_mission_request_int(self, m, as_float: bool = False) -> None:
        items = self.download_items()
        if int(getattr(m, "mission_type", 0)) != 0 or not 0 <= m.seq < len(items):
            self._ack(m, mv.MAV_MISSION_INVALID_SEQUENCE, int(getattr(m, "mission_type", 0)))
            return
        it = items[m.seq]
        common = dict(target_system=m.get_srcSystem(), target_component=m.get_srcComponent(),
                      seq=m.seq, frame=it["frame"], command=it["command"],
                      current=1 if m.seq == self.current else 0,
                      autocontinue=it["autocontinue"], param1=it["param1"],
                      param2=it["param2"], param3=it["param3"], param4=it["param4"],
                      z=it["z"], mission_type=0)
        if as_float:
            f = 1e-4 if it["frame"] == mv.MAV_FRAME_LOCAL_NED else 1e-7
            self._emit("MISSION_ITEM", x=it["x"] * f, y=it["y"] * f, **common)
        else:
            self._emit("MISSION_ITEM_INT", x=it["x"], y=it["y"], **common)

    def on_mission_request(self, m) -> None:
        self.on_mission_request_int(m, as_float=True)

    def clear(self) -> None:
        self.mission = []
        self.current = 0
        self._upload = None
        self._on_cleared()

    def on_mission_clear_all(self, m) -> None:
        mtype = int(getattr(m, "mission_type", 0))
        if mtype in (mv.MAV_MISSION_TYPE_MISSION, mv.MAV_MISSION_TYPE_ALL):
            self.clear()
        self._ack(m, mv.MAV_MISSION_ACCEPTED, mtype)

    def on_mission_set_current(self, m) -> None:
        if 0 <= m.seq < len(self.mission):
            self.current = int(m.seq)
        self.emit_current()

    def cmd_set_mission_current(self, p: list[float], t_s: float) -> CommandResult:
        """MAV_CMD_DO_SET_MISSION_CURRENT: select the current item (MISSION_CURRENT after)."""
        seq = int(p[0]) if finite(p[0]) else -1
        if not 0 <= seq < max(1, len(self.mission)):
            return DENIED
        self.current = seq
        return CommandResult(ACCEPTED.result, self.emit_current)

    HANDLERS = {
        "MISSION_COUNT": "on_mission_count",
        "MISSION_ITEM_INT": "on_mission_item_int",
        "MISSION_ITEM": "on_mission_item",
        "MISSION_REQUEST_LIST": "on_mission_request_list",
        "MISSION_REQUEST_INT": "on_mission_request_int",
        "MISSION_REQUEST": "on_mission_request",
        "MISSION_ACK": "on_mission_ack",
        "MISSION_CLEAR_ALL": "on_mission_clear_all",
        "MISSION_SET_CURRENT": "on_mission_set_current",
    }

    # ---- AUTO MISSION ------------------------------------------------------------------------
    def progress(self, position_ned_m: np.ndarray) -> MissionStep:
        """One tick of AUTO MISSION at ``position_ned_m``: MISSION_ITEM_REACHED /
        MISSION_CURRENT as items are reached or skipped, and what to fly now."""
        if self.home_is_seq0 and self.current == 0:
            self._advance()
        if not self.mission or self.current >= len(self.mission):
            return MissionStep(StepKind.FINISHED)
        item = self.mission[self.current]
        cmd = item["command"]
        if cmd == mv.MAV_CMD_NAV_LAND:
            self._emit("MISSION_ITEM_REACHED", seq=self.current)
            self._advance()  # the last leg: the mission is complete once it lands
            return MissionStep(StepKind.LAND)
        target = self.item_ned(item, position_ned_m)
        if target is None or cmd not in NAV_COMMANDS:
            self._emit("MISSION_ITEM_REACHED", seq=self.current)  # done (or skipped): next
            self._advance()
            return MissionStep(StepKind.NONE)
        if cmd != mv.MAV_CMD_NAV_LOITER_UNLIM:
            radius = item["param2"] if cmd == mv.MAV_CMD_NAV_WAYPOINT and item["param2"] > 0 \
                else self._acceptance_radius_m()
            if np.linalg.norm(position_ned_m - target) <= radius:
                self._emit("MISSION_ITEM_REACHED", seq=self.current)
                self._advance()
        return MissionStep(StepKind.GOTO, target)

    def _advance(self) -> None:
        self.current += 1
        self.emit_current()

    def item_ned(self, item: dict, position_ned_m: np.ndarray) -> np.ndarray | None:
        """NED target of a mission item (lat = lon = 0: the current horizontal position)."""
        frame = item["frame"]
        z = float(item["z"])
        if frame in (mv.MAV_FRAME_LOCAL_NED,):
            n, e = item["x"] * 1e-4, item["y"] * 1e-4
            return np.array([n, e, z])
        if frame not in GLOBAL_FRAMES:
            return None
        if item["x"] == 0 and item["y"] == 0:
            n, e = position_ned_m[0], position_ned_m[1]
        else:
            n, e = self.home.latlon_to_ne(item["x"] * 1e-7, item["y"] * 1e-7)
        down = -z if frame in RELATIVE_FRAMES else -(z - self.home.alt_m)
        if not finite(n, e, down):
            return None
        return np.array([n, e, down])
