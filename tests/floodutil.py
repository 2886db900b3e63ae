"""A real-time vehicle in a child process and a bounded loopback flooder, for the flood tests
(127.0.0.1 only; every flood stops by itself after its duration or frame count)."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
import time

from pymavlink.dialects.v20 import common as ref

VEHICLE_SCRIPT = """
import sys
from links.clock import RealTimeClock
from links.transport import open_transport
from sitl_plant.params import load_vehicle
from sitl_plant.vehicle import Vehicle, VehicleConfig
from sitl_plant.vehicle_runner import run_vehicle
import numpy as np
url, duration = sys.argv[1], float(sys.argv[2])
v = Vehicle(load_vehicle(), None, VehicleConfig(), rng=np.random.default_rng(0))
with open_transport(url) as tr:
    print("ready", flush=True)
    run_vehicle(v, [tr], RealTimeClock(), duration)
print("counters", v.all_counters(), flush=True)
"""


class _Sink:
    def write(self, data) -> None:
        pass


def start_vehicle(port: int, duration_s: float) -> subprocess.Popen:
    env = dict(os.environ)
    p = subprocess.Popen([sys.executable, "-c", VEHICLE_SCRIPT, f"udpin:127.0.0.1:{port}",
                          str(duration_s)], stdout=subprocess.PIPE, text=True, env=env)
    assert p.stdout.readline().strip() == "ready"
    return p


def flood_frame(kind: str) -> bytes:
    mav = ref.MAVLink(_Sink(), srcSystem=200, srcComponent=1)
    msgs = {
        "PARAM_REQUEST_LIST": lambda: mav.param_request_list_encode(1, 1),
        "REQUEST_MESSAGE": lambda: mav.command_long_encode(
            1, 1, ref.MAV_CMD_REQUEST_MESSAGE, 0, ref.MAVLINK_MSG_ID_AUTOPILOT_VERSION,
            0, 0, 0, 0, 0, 0),
        "MISSION_REQUEST_LIST": lambda: mav.mission_request_list_encode(1, 1, 0),
        "PING": lambda: mav.ping_encode(1, 0, 0, 0),
    }
    if kind == "junk":
        return b"\x55" * 14
    return msgs[kind]().pack(mav)


def flood(port: int, frame: bytes, duration_s: float, max_frames: int = 5_000_000):
    """Send ``frame`` to 127.0.0.1:port as fast as possible for ``duration_s`` (at most
    ``max_frames``), reading what comes back; returns (frames sent, [(wall t, message)])."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    sock.bind(("127.0.0.1", 0))
    rx = ref.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    rx.robust_parsing = True
    got: list[tuple[float, object]] = []
    sent = 0
    t0 = time.monotonic()
    end = t0 + duration_s
    try:
        while sent < max_frames:
            now = time.monotonic()
            if now >= end:
                break
            for _ in range(64):
                try:
                    sock.sendto(frame, ("127.0.0.1", port))
                    sent += 1
                except (BlockingIOError, ConnectionRefusedError):
                    break
            while True:
                try:
                    data = sock.recv(65535)
                except (BlockingIOError, ConnectionRefusedError):
                    break
                for m in rx.parse_buffer(data) or []:
                    if m.get_type() in ("HEARTBEAT", "ATTITUDE"):
                        got.append((now - t0, m))
    finally:
        sock.close()
    return sent, got


def progress(got) -> tuple[float, float]:
    """(vehicle time / wall time over the flood, largest gap between heartbeats in s)."""
    att = [(t, m.time_boot_ms * 1e-3) for t, m in got if m.get_type() == "ATTITUDE"]
    hb = [t for t, m in got if m.get_type() == "HEARTBEAT"]
    (w0, v0), (w1, v1) = att[0], att[-1]
    gaps = [b - a for a, b in zip(hb, hb[1:], strict=False)]
    return (v1 - v0) / (w1 - w0), max(gaps) if gaps else float("inf")
