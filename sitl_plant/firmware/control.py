"""Who controls the vehicle: the ground station (sysid, compid) that armed it.

While the vehicle is armed, commands and messages that change what it does (``CONTROL_MESSAGES``
and every command except the read-only ``READ_ONLY_COMMANDS``) are taken from the controller
only.  Another sender's command is acknowledged DENIED, its setpoints and mission or parameter
changes are dropped (``foreign_control``), and it gets a STATUSTEXT "vehicle N is controlled by
system X" (at most once a second).  Control is released on disarm, or when the controller has
been silent for ``CONTROL_TIMEOUT_S`` (a ground station that died does not lock the vehicle).
"""

from __future__ import annotations

from collections.abc import Callable

from links import mavlink as mv
from sitl_plant.firmware.link import Status

CONTROL_TIMEOUT_S = 5.0
STATUS_PERIOD_S = 1.0
CONTROL_MESSAGES = frozenset({
    "SET_ACTUATOR_CONTROL_TARGET", "SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED",
    "MISSION_COUNT", "MISSION_CLEAR_ALL", "MISSION_SET_CURRENT", "PARAM_SET",
})
READ_ONLY_COMMANDS = frozenset({
    mv.MAV_CMD_REQUEST_MESSAGE, mv.MAV_CMD_SET_MESSAGE_INTERVAL,
    mv.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, mv.MAV_CMD_GET_HOME_POSITION,
})

Sender = tuple[int, int]


class ControlOwner:
    def __init__(self, system_id: int, armed: Callable[[], bool], now_s: Callable[[], float],
                 status: Status, counters: dict[str, int]) -> None:
        self.system_id = system_id
        self._armed = armed
        self._now_s = now_s
        self._status = status
        self.counters = counters
        #: the controller, or None
        self.owner: Sender | None = None
        self._owner_seen_t = 0.0
        self._last_sender: Sender | None = None
        self._last_status_t = -float("inf")

    def on_arm(self) -> None:
        """The vehicle was armed: the sender of the command that armed it takes control."""
        self.owner = self._last_sender
        self._owner_seen_t = self._now_s()

    def _current_owner(self) -> Sender | None:
        silent = self.owner is not None and (
            self._now_s() - self._owner_seen_t > CONTROL_TIMEOUT_S)
        if silent or not self._armed():
            self.owner = None
        return self.owner

    def _refuse(self, sender: Sender) -> str:
        self.counters["foreign_control"] = self.counters.get("foreign_control", 0) + 1
        text = f"vehicle {self.system_id} is controlled by system {self.owner[0]}"
        t = self._now_s()
        if t - self._last_status_t >= STATUS_PERIOD_S:
            self._last_status_t = t
            self._status(mv.MAV_SEVERITY_WARNING, text)
        return text

    def allows(self, sender: Sender, control: bool) -> bool:
        """Whether ``sender`` may do a ``control`` action now (it is noted either way)."""
        owner = self._current_owner()
        if owner is None:
            if self._armed() and control:  # armed with no controller (timed out): take it
                self.owner = sender
                self._owner_seen_t = self._now_s()
            self._last_sender = sender
            return True
        if sender == owner:
            self._owner_seen_t = self._now_s()
            self._last_sender = sender
            return True
        if not control:
            return True
        self._refuse(sender)
        return False

    # ---- the hooks the link and the command server call ----------------------------------------
    def gate(self, m) -> bool:
        """``Link`` gate: False drops the message."""
        name = m.get_type()
        if name in ("COMMAND_LONG", "COMMAND_INT"):
            return True  # decided by ``authorize``, which acknowledges
        return self.allows((m.get_srcSystem(), m.get_srcComponent()), name in CONTROL_MESSAGES)

    def authorize(self, sender: Sender, command: int) -> bool:
        """``CommandServer`` hook: False answers the command DENIED."""
        return self.allows(sender, command not in READ_ONLY_COMMANDS)
