"""COMMAND_LONG / COMMAND_INT -> a registered handler -> COMMAND_ACK.

A handler takes the seven float params (COMMAND_INT's x and y already read as degrees x 10^7,
params 5 and 6) and the on-board time, and returns ``CommandResult``: the MAV_RESULT and,
optionally, a reply to send after the ACK (e.g. the message a REQUEST_MESSAGE asked for).
Unregistered commands are acknowledged UNSUPPORTED.  This is the seam for who may command the
vehicle: ``authorize((sysid, compid), command) -> bool`` (``sitl_plant.firmware.control``) is
asked first, and a command it refuses is acknowledged DENIED.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

from links import mavlink as mv
from sitl_plant.firmware.link import Emit


class CommandResult(NamedTuple):
    result: int
    after: Callable[[], None] | None = None


CommandHandler = Callable[[list[float], float], CommandResult]

ACCEPTED = CommandResult(mv.MAV_RESULT_ACCEPTED)
DENIED = CommandResult(mv.MAV_RESULT_DENIED)
UNSUPPORTED = CommandResult(mv.MAV_RESULT_UNSUPPORTED)


def finite(*values) -> bool:
    return all(math.isfinite(float(v)) for v in values)


class CommandServer:
    """The command table; ``on_command_long`` / ``on_command_int`` are the link's handlers."""

    def __init__(self, emit: Emit, counters: dict[str, int],
                 now_s: Callable[[], float]) -> None:
        self._emit = emit
        self.counters = counters
        self._now_s = now_s
        self._handlers: dict[int, CommandHandler] = {}
        self.authorize: Callable[[tuple[int, int], int], bool] | None = None

    def register(self, command: int, handler: CommandHandler) -> None:
        if command in self._handlers:
            raise ValueError(f"a handler for command {command} is already registered")
        self._handlers[int(command)] = handler

    def run(self, command: int, p: list[float]) -> CommandResult:
        handler = self._handlers.get(command)
        if handler is None:
            return UNSUPPORTED
        return handler(p, self._now_s())

    def on_command_long(self, m) -> None:
        p = [m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7]
        self._command(m, int(m.command), p)

    def on_command_int(self, m) -> None:
        p = [m.param1, m.param2, m.param3, m.param4, m.x * 1e-7, m.y * 1e-7, m.z]
        self._command(m, int(m.command), p)

    def _command(self, m, command: int, p: list[float]) -> None:
        if self.authorize is not None and not self.authorize(
                (m.get_srcSystem(), m.get_srcComponent()), command):
            result, after = DENIED
        else:
            result, after = self.run(command, p)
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
