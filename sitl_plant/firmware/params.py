"""The parameter server: PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE.

It serves a ``sitl_plant.firmware_params.ParamTable`` (names, float values, ranges; a value
outside the range or not finite is refused).  Every accepted set, by PARAM_SET or by another service
(``set``: SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM), is reported to the one ``on_change(name,
value)`` callback, where the vehicle applies its side effects (wind, plant, battery, streams).
A ``validate(name, value)`` callback (the vehicle: ``sitl_plant.firmware.ranges`` on the
``VEH_*`` combination) may refuse a value the table would take.  A refused PARAM_SET is answered
with PARAM_VALUE holding the old value and a STATUSTEXT saying why.  Stream rates set by
SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM (``set`` of an ``SR_*``) are clipped to the range.
PARAM_REQUEST_LIST is served incrementally, ``PARAMS_PER_TICK`` values per on-board tick
(``tick``), so a flood of requests costs no more than one.
"""

from __future__ import annotations

from collections.abc import Callable

from links import mavlink as mv
from sitl_plant.firmware.link import Emit, Status
from sitl_plant.firmware_params import ParamTable

#: PARAM_VALUE messages per on-board tick while a list is streamed (250 Hz: 500 per second)
PARAMS_PER_TICK = 2


def param_name(raw) -> str:
    """A PARAM_* message's param_id as a str (NUL-terminated, at most 16 characters)."""
    if isinstance(raw, bytes | bytearray):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


class ParamServer:
    def __init__(self, table: ParamTable, emit: Emit, counters: dict[str, int],
                 on_change: Callable[[str, float], None] = lambda name, value: None,
                 validate: Callable[[str, float], str | None] = lambda name, value: None,
                 status: Status | None = None) -> None:
        self.table = table
        self._emit = emit
        self.counters = counters
        self.on_change = on_change
        self.validate = validate
        self._status = status
        #: the next index of a PARAM_REQUEST_LIST being streamed, or None
        self._list_next: int | None = None

    def get(self, name: str) -> float:
        return self.table.get(name)

    def problem(self, name: str, value: float) -> str | None:
        """Why a set of ``name`` to ``value`` is refused (range, model), or None."""
        why = self.table.problem(name, value)
        return why if why is not None else self.validate(name, float(value))

    def set(self, name: str, value: float) -> float | None:
        """Set as PARAM_SET would: the stored value, or None (unknown, non-finite, out of range,
        refused by ``validate``).  A stream rate (``SR_*``) is clipped to its range instead."""
        if name.startswith("SR_") and name in self.table:
            try:
                s = self.table.spec(name)
                value = min(max(float(value), s.min_value), s.max_value)
            except (TypeError, ValueError):
                return None
        if self.problem(name, value) is not None:
            return None
        v = self.table.set(name, value)
        if v is not None:
            self.on_change(name, v)
        return v

    def emit_value(self, index: int) -> None:
        entry = self.table.at(index)
        if entry is None:
            return
        name, value = entry
        self._emit("PARAM_VALUE", param_id=name.encode(), param_value=value,
                   param_type=mv.MAV_PARAM_TYPE_REAL32, param_count=len(self.table),
                   param_index=index)

    # ---- handlers ----------------------------------------------------------------------------
    def on_param_request_list(self, m) -> None:
        if self._list_next is None:
            self._list_next = 0

    def tick(self, t_s: float) -> None:
        """Stream the next values of a requested list."""
        i = self._list_next
        if i is None:
            return
        end = min(i + PARAMS_PER_TICK, len(self.table))
        for k in range(i, end):
            self.emit_value(k)
        self._list_next = end if end < len(self.table) else None

    def on_param_request_read(self, m) -> None:
        if m.param_index >= 0:
            if self.table.at(m.param_index) is None:
                self.counters["unknown_param"] += 1
                return
            self.emit_value(m.param_index)
            return
        idx = self.table.index(param_name(m.param_id))
        if idx is None:
            self.counters["unknown_param"] += 1
            return
        self.emit_value(idx)

    def on_param_set(self, m) -> None:
        name = param_name(m.param_id)
        if name not in self.table:
            self.counters["unknown_param"] += 1
            return
        why = self.problem(name, m.param_value)
        if why is not None or self.set(name, m.param_value) is None:
            self.counters["param_rejected"] += 1
            if self._status is not None:
                text = why if why and why.startswith(name) else f"{name}: {why}"
                self._status(mv.MAV_SEVERITY_WARNING, text)
        self.emit_value(self.table.index(name))

    HANDLERS = {
        "PARAM_REQUEST_LIST": "on_param_request_list",
        "PARAM_REQUEST_READ": "on_param_request_read",
        "PARAM_SET": "on_param_set",
    }
