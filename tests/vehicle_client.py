"""A minimal ground station for the vehicle tests, built on pymavlink directly (the independent
reference for ``links.mavlink``), driving a ``Vehicle`` in lockstep (no sockets, no sleeps)."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as ref

from core.vehicle import load_vehicle
from sitl_plant.plant import make_model
from sitl_plant.vehicle import Vehicle, VehicleConfig


class _Sink:
    def write(self, data) -> None:
        pass


def onboard_pid(model_name: str, params):
    from fnn.pid import OnboardPid

    return OnboardPid.for_model(make_model(model_name), params)


def make_vehicle(model: str = "full", controller: bool = True, **config) -> Vehicle:
    params = load_vehicle()
    ctrl = onboard_pid(model, params) if controller else None
    return Vehicle(params, ctrl, VehicleConfig(model=model, **config),
                   rng=np.random.default_rng(1))


class LockstepGcs:
    """Sends pymavlink-packed frames to a vehicle and collects its replies, in sim time."""

    def __init__(self, vehicle: Vehicle, sysid: int = 255, compid: int = 190,
                 key: bytes | None = None, target: int = 1) -> None:
        self.v = vehicle
        self.target = target
        self.mav = ref.MAVLink(_Sink(), srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        self.rx = ref.MAVLink(_Sink(), srcSystem=sysid, srcComponent=compid)
        self.rx.robust_parsing = True
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = 1000
            self.rx.signing.secret_key = key
        self.received: list = []
        self.raw_frames: list[bytes] = []

    def frame(self, msg) -> bytes:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        return buf

    def send(self, msg) -> None:
        self.v.handle_frame(self.frame(msg))
        self.collect()

    def collect(self) -> list:
        new = []
        for f in self.v.outgoing():
            self.raw_frames.append(f)
            for m in self.rx.parse_buffer(f) or []:
                if not isinstance(m, ref.MAVLink_bad_data):
                    new.append(m)
        self.received.extend(new)
        return new

    def run(self, dt_s: float, step_s: float = 0.02, each=None) -> None:
        """Advance the vehicle by ``dt_s`` in steps, calling ``each(t)`` before each step."""
        t_end = self.v.t_s + dt_s
        while self.v.t_s + self.v.tick_s <= t_end + 1e-9:
            if each is not None:
                each(self.v.t_s)
            self.v.step_until(min(t_end, self.v.t_s + step_s))
            self.collect()

    def of_type(self, name: str, since: int = 0) -> list:
        return [m for m in self.received[since:] if m.get_type() == name]

    def command(self, command: int, *params: float) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        mark = len(self.received)
        self.send(self.mav.command_long_encode(self.target, 1, command, 0, *p))
        acks = [a for a in self.of_type("COMMAND_ACK", mark) if a.command == command]
        return acks[-1].result if acks else None

    def arm(self) -> int | None:
        return self.command(ref.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def set_mode(self, main: int, sub: int = 0) -> int | None:
        return self.command(ref.MAV_CMD_DO_SET_MODE, ref.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                            main, sub)

    def position_setpoint(self, north: float, east: float, down: float,
                          yaw: float = 0.0) -> None:
        self.send(self.mav.set_position_target_local_ned_encode(
            0, self.target, 1, ref.MAV_FRAME_LOCAL_NED, 0b0000_1001_1111_1000,
            north, east, down, 0, 0, 0, 0, 0, 0, yaw, 0))

    def ping(self, seq: int) -> list:
        mark = len(self.received)
        self.send(self.mav.ping_encode(123456 + seq, seq, 0, 0))
        return [p for p in self.of_type("PING", mark) if p.seq == seq]

    def read_param(self, name: str) -> list:
        mark = len(self.received)
        self.send(self.mav.param_request_read_encode(self.target, 1, name.encode(), -1))
        return [p for p in self.of_type("PARAM_VALUE", mark) if p.param_id == name]

    def set_param(self, name: str, value: float) -> list:
        mark = len(self.received)
        self.send(self.mav.param_set_encode(self.target, 1, name.encode(), value,
                                            ref.MAV_PARAM_TYPE_REAL32))
        return [p for p in self.of_type("PARAM_VALUE", mark) if p.param_id == name]

    def last_heartbeat(self):
        hb = self.of_type("HEARTBEAT")
        return hb[-1] if hb else None


def px4_mode(custom_mode: int) -> tuple[int, int]:
    """(main, sub) of a PX4 custom_mode, decoded independently of the vehicle's enum."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def wrap_deg(a: float) -> float:
    return (a + 180.0) % 360.0 - 180.0


def isclose(a, b, tol) -> bool:
    return math.isclose(a, b, abs_tol=tol)
