"""The vehicle's MAVLink endpoint: decode, target filtering, dispatch, PING / TIMESYNC, emit.

Services register a handler per message name (``register``); ``handle_frame`` decodes a datagram
(or several whole frames) with the codec, drops messages addressed to another system or component
(``not_for_us``), and calls the handler.  Bad input never raises out of ``handle_frame``: a handler
that raises is counted in ``handler_errors``.  The outbound side is ``emit(name, **fields)``, the
sink every service writes to; frames wait in order until ``outgoing()``.  With a
``rate_limit`` (``sitl_plant.firmware.ratelimit.RateLimiter``) a message over its sender's and
kind's rate is dropped before its handler runs (``rate_limited``).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Protocol

from links import mavlink as mv

log = logging.getLogger(__name__)

Handler = Callable[[object], None]


class Emit(Protocol):
    """The sink every service writes its messages to (``Link.emit``)."""

    def __call__(self, name: str, /, **fields) -> None: ...


class Status(Protocol):
    """STATUSTEXT out (``Link.status``)."""

    def __call__(self, severity: int, text: str, /) -> None: ...


#: messages handled whatever their target fields say
UNTARGETED = frozenset({"PING", "TIMESYNC", "HEARTBEAT"})


class Link:
    """One MAVLink endpoint (``codec``'s sysid / compid) with a handler table and an outbox."""

    def __init__(self, codec: mv.MavlinkCodec, counters: dict[str, int],
                 now_s: Callable[[], float], name: str = "vehicle",
                 rate_limit=None) -> None:
        self.codec = codec
        self.rate_limit = rate_limit
        #: ``gate(message) -> bool``: False drops a message before its handler (who controls
        #: the vehicle, ``sitl_plant.firmware.control``); None lets everything through
        self.gate: Callable[[object], bool] | None = None
        self.system_id = codec.system_id
        self.component_id = codec.component_id
        self.counters = counters
        self._now_s = now_s
        self._name = name
        self._handlers: dict[str, Handler] = {}
        self._out: list[bytes] = []
        #: every STATUSTEXT sent, oldest first
        self.statustexts: list[str] = []
        self.register("HEARTBEAT", self._on_heartbeat)
        self.register("PING", self._on_ping)
        self.register("TIMESYNC", self._on_timesync)

    # ---- inbound ---------------------------------------------------------------------------
    def register(self, name: str, handler: Handler) -> None:
        """Route messages named ``name`` to ``handler`` (one handler per name)."""
        if name in self._handlers and name not in UNTARGETED:
            raise ValueError(f"a handler for {name} is already registered")
        self._handlers[name] = handler

    def handle_frame(self, data: bytes) -> None:
        """Decode and act on one datagram / frame(s).  Never raises."""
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
        if ts not in (0, self.system_id) or tc not in (0, self.component_id):
            self.counters["not_for_us"] += 1
            return False
        return True

    def _dispatch(self, m) -> None:
        name = m.get_type()
        handler = self._handlers.get(name)
        if handler is None:
            self.counters["ignored_messages"] += 1
            return
        if name not in UNTARGETED and not self._for_us(m):
            return
        rl = self.rate_limit
        if rl is not None and not rl.allow(
                (m.get_srcSystem(), m.get_srcComponent(), m.get_msgId()), self._now_s()):
            self.counters["rate_limited"] = self.counters.get("rate_limited", 0) + 1
            return
        if self.gate is not None and not self.gate(m):
            return
        self.counters["messages_handled"] += 1
        handler(m)

    def _on_heartbeat(self, m) -> None:
        pass

    def _on_ping(self, m) -> None:
        if m.target_system != 0:  # a reply to someone's ping, not a request
            return
        self.emit("PING", time_usec=m.time_usec, seq=m.seq,
                  target_system=m.get_srcSystem(), target_component=m.get_srcComponent())

    def _on_timesync(self, m) -> None:
        if m.tc1 != 0:
            return
        self.emit("TIMESYNC", tc1=int(self._now_s() * 1e9), ts1=m.ts1)

    # ---- outbound --------------------------------------------------------------------------
    def emit(self, name: str, **fields) -> None:
        """Queue one message; a message that cannot be encoded is counted, never raised."""
        try:
            self._out.append(self.codec.pack_fields(name, fields))
        except Exception:
            self.codec.counters["encode_errors"] += 1
            log.debug("could not encode %s", name, exc_info=True)

    def status(self, severity: int, text: str) -> None:
        """A STATUSTEXT (the text cut to 50 bytes), kept in ``statustexts`` and logged."""
        self.statustexts.append(text)
        log.info("%s %d: %s", self._name, self.system_id, text)
        self.emit("STATUSTEXT", severity=severity, text=text.encode()[:50], id=0, chunk_seq=0)

    def outgoing(self) -> list[bytes]:
        """Frames produced since the last call, oldest first."""
        out, self._out = self._out, []
        return out
