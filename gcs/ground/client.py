"""A small synchronous MAVLink client for one-shot commands (``gcs status``, ``gcs params``).

It opens a transport by URL, identifies itself with a GCS HEARTBEAT (so ``udpout`` vehicles
learn where to answer), and waits for answers against deadlines on an injected clock.
"""

from __future__ import annotations

import math
import select
from dataclasses import dataclass

from core.errors import BadInput
from gcs.errors import GcsError
from gcs.ground.station import GCS_COMPONENT_ID, GCS_SYSTEM_ID
from links import mavlink as mv
from links.clock import Clock, RealTimeClock
from links.transport import open_transport


class VehicleTimeoutError(GcsError):
    """The vehicle did not answer in time."""


class ParamRefusedError(GcsError, BadInput):
    """The vehicle refused a parameter value (out of its range): exit status 2."""


@dataclass
class VehicleStatus:
    system_id: int
    component_id: int
    armed: bool
    custom_mode: int
    autopilot: int
    vehicle_type: int
    system_status: int
    messages: dict


class VehicleClient:
    """``with VehicleClient("udpout:127.0.0.1:14550") as c: c.params()``"""

    def __init__(self, url: str, clock: Clock | None = None, target_system: int | None = None,
                 timeout_s: float = 5.0, signing_key: bytes | None = None) -> None:
        self.url = url
        self.clock = clock or RealTimeClock()
        self.timeout_s = timeout_s
        self.codec = mv.MavlinkCodec(
            GCS_SYSTEM_ID, GCS_COMPONENT_ID, signing_key,
            signing_time_s=RealTimeClock().wall_time_s if signing_key is not None else None)
        self.transport = open_transport(url)
        self.target_system = target_system
        self.target_component = 1
        self.last: dict[str, object] = {}
        self.statustexts: list[str] = []

    def __enter__(self) -> VehicleClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        self.transport.close()

    def _heartbeat(self) -> None:
        self.transport.send(self.codec.pack(
            "HEARTBEAT", type=mv.MAV_TYPE_GCS, autopilot=mv.MAV_AUTOPILOT_INVALID, base_mode=0,
            custom_mode=0, system_status=mv.MAV_STATE_ACTIVE, mavlink_version=3))

    def _poll(self, until_s: float):
        """Yield decoded messages from the target until ``until_s``."""
        fd = self.transport.fileno()
        next_hb = self.clock.now()
        while True:
            now = self.clock.now()
            if now >= until_s:
                return
            if now >= next_hb:
                self._heartbeat()
                next_hb = now + 1.0
            wait = min(until_s, next_hb) - now
            if fd is not None:
                select.select([fd], [], [], max(0.0, wait))
            else:
                self.clock.sleep_until(self.clock.now() + min(wait, 0.01))
            for frame in self.transport.receive():
                for msg in self.codec.decode(frame):
                    if self.target_system is None and msg.get_type() == "HEARTBEAT" \
                            and msg.type != mv.MAV_TYPE_GCS:
                        self.target_system = msg.get_srcSystem()
                        self.target_component = msg.get_srcComponent()
                    if msg.get_srcSystem() == self.target_system:
                        self.last[msg.get_type()] = msg
                        if msg.get_type() == "STATUSTEXT":
                            self.statustexts.append(_text(msg))
                        yield msg

    def wait_for(self, kind: str, predicate=None, timeout_s: float | None = None):
        deadline = self.clock.now() + (timeout_s or self.timeout_s)
        for msg in self._poll(deadline):
            if msg.get_type() == kind and (predicate is None or predicate(msg)):
                return msg
        raise VehicleTimeoutError(f"{self.url}: no {kind} within {timeout_s or self.timeout_s:g} s")

    def status(self, listen_s: float = 1.5) -> VehicleStatus:
        hb = self.wait_for("HEARTBEAT", lambda m: m.type != mv.MAV_TYPE_GCS)
        counts: dict[str, int] = {}
        for msg in self._poll(self.clock.now() + listen_s):
            counts[msg.get_type()] = counts.get(msg.get_type(), 0) + 1
        return VehicleStatus(hb.get_srcSystem(), hb.get_srcComponent(),
                             bool(hb.base_mode & mv.MAV_MODE_FLAG_SAFETY_ARMED), hb.custom_mode,
                             hb.autopilot, hb.type, hb.system_status,
                             {k: round(v / listen_s, 1) for k, v in sorted(counts.items())})

    def params(self) -> dict[str, float]:
        self.wait_for("HEARTBEAT", lambda m: m.type != mv.MAV_TYPE_GCS)
        self.transport.send(self.codec.pack("PARAM_REQUEST_LIST", target_system=self.target_system,
                                            target_component=self.target_component))
        got: dict[str, float] = {}
        total = None
        deadline = self.clock.now() + self.timeout_s
        for msg in self._poll(deadline):
            if msg.get_type() == "PARAM_VALUE":
                got[_name(msg.param_id)] = float(msg.param_value)
                total = msg.param_count
                if total is not None and len(got) >= total:
                    break
        if total is None or len(got) < total:
            raise VehicleTimeoutError(f"{self.url}: got {len(got)} of {total} parameters")
        return got

    def get(self, name: str) -> float:
        self.wait_for("HEARTBEAT", lambda m: m.type != mv.MAV_TYPE_GCS)
        self.transport.send(self.codec.pack(
            "PARAM_REQUEST_READ", target_system=self.target_system,
            target_component=self.target_component, param_id=name.encode()[:16],
            param_index=-1))
        msg = self.wait_for("PARAM_VALUE", lambda m: _name(m.param_id) == name)
        return float(msg.param_value)

    def set(self, name: str, value: float) -> float:
        self.wait_for("HEARTBEAT", lambda m: m.type != mv.MAV_TYPE_GCS)
        self.transport.send(self.codec.pack(
            "PARAM_SET", target_system=self.target_system,
            target_component=self.target_component, param_id=name.encode()[:16],
            param_value=float(value), param_type=mv.MAV_PARAM_TYPE_REAL32))
        mark = len(self.statustexts)
        msg = self.wait_for("PARAM_VALUE", lambda m: _name(m.param_id) == name)
        confirmed = float(msg.param_value)
        if not math.isclose(confirmed, float(value), rel_tol=1e-6, abs_tol=1e-30):
            why = next((t for t in self.statustexts[mark:] if t.startswith(name)), None)
            if why is None:  # the STATUSTEXT may follow the PARAM_VALUE
                try:
                    why = _text(self.wait_for("STATUSTEXT", lambda m: _text(m).startswith(name),
                                              timeout_s=0.5))
                except VehicleTimeoutError:
                    why = f"{name}: kept {confirmed:g}"
            raise ParamRefusedError(f"the vehicle refused {name}={value:g}: {why}")
        return confirmed


def _text(msg) -> str:
    raw = msg.text
    if isinstance(raw, bytes | bytearray):
        raw = bytes(raw).decode("utf-8", "replace")
    return str(raw).rstrip("\x00")


def _name(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).rstrip("\x00")
