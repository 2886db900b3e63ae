"""The parameter server: PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE.

It serves a ``sitl_plant.firmware_params.ParamTable`` (names, float values, ranges; a set is
clamped, a non-finite value refused).  Every accepted set, by PARAM_SET or by another service
(``set``: SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM), is reported to the one ``on_change(name,
value)`` callback, where the vehicle applies its side effects (wind, plant, battery, streams).
Range and type checks beyond the table's clamping belong here (later).
"""

from __future__ import annotations

from collections.abc import Callable

from links import mavlink as mv
from sitl_plant.firmware.link import Emit
from sitl_plant.firmware_params import ParamTable


def param_name(raw) -> str:
    """A PARAM_* message's param_id as a str (NUL-terminated, at most 16 characters)."""
    if isinstance(raw, bytes | bytearray):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0]


class ParamServer:
    def __init__(self, table: ParamTable, emit: Emit, counters: dict[str, int],
                 on_change: Callable[[str, float], None] = lambda name, value: None) -> None:
        self.table = table
        self._emit = emit
        self.counters = counters
        self.on_change = on_change

    def get(self, name: str) -> float:
        return self.table.get(name)

    def set(self, name: str, value: float) -> float | None:
        """Set as PARAM_SET would: the stored (clamped) value, or None (unknown, non-finite)."""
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
        for i in range(len(self.table)):
            self.emit_value(i)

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
        if self.set(name, m.param_value) is None:
            self.counters["param_rejected"] += 1
        self.emit_value(self.table.index(name))

    HANDLERS = {
        "PARAM_REQUEST_LIST": "on_param_request_list",
        "PARAM_REQUEST_READ": "on_param_request_read",
        "PARAM_SET": "on_param_set",
    }
