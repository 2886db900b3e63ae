"""Shared set-up of the client interoperability tests (dronekit, MAVSDK, MAVProxy): a SITL
vehicle with a personality, running in real time on a thread on 127.0.0.1."""

from __future__ import annotations

import contextlib
import time

import numpy as np

from gcs.flight.sitl import make_onboard_controller
from links.clock import RealTimeClock
from links.transport import open_transport
from sitl_plant.params import load_vehicle
from sitl_plant.vehicle import Vehicle, VehicleConfig
from sitl_plant.vehicle_runner import VehicleThread


def make_vehicle(autopilot: str, seed: int = 0) -> Vehicle:
    """The vehicle ``gcs sitl --autopilot AUTOPILOT`` runs (PID on-board loops, noisy sensors,
    SYSTEM_TIME from the wall clock)."""
    params = load_vehicle(None)
    clock = RealTimeClock()
    config = VehicleConfig(autopilot=autopilot, gps_streams=True)
    return Vehicle(params, make_onboard_controller("full", params), config,
                   rng=np.random.default_rng(seed), unix_time_s=clock.wall_time_s)


@contextlib.contextmanager
def running(vehicle: Vehicle, url: str):
    """The vehicle on a real-time thread, speaking on ``url``; yields the runner."""
    transport = open_transport(url)
    try:
        with VehicleThread(vehicle, [transport], RealTimeClock()) as runner:
            yield runner
    finally:
        transport.close()


def wait_for(predicate, timeout_s: float, period_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return bool(predicate())


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]
