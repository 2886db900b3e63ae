"""``gcs sitl``: the SITL vehicle as a process, speaking MAVLink 2 on one or more transports.

Without ``--mavlink`` it sends, as PX4's SITL does, to ``udpout:127.0.0.1:14550`` (QGroundControl,
MAVProxy) and ``udpout:127.0.0.1:14540`` (MAVSDK / offboard API), answering whoever replies on
each.  The vehicle's on-board loops are the cascaded PID of ``fnn.pid`` (injected here: the
vehicle package does not import ``fnn``).  SIGINT / SIGTERM stop it cleanly.
"""

from __future__ import annotations

import contextlib
import logging
import signal
from enum import Enum
from pathlib import Path

import numpy as np
import typer

from gcs.errors import BadInputError, register_bad_input
from links.clock import RealTimeClock, SimClock
from links.errors import LinkConfigError
from links.transport import open_transport
from sitl_plant.params import load_vehicle
from sitl_plant.plant import make_model
from sitl_plant.vehicle import Vehicle, VehicleConfig
from sitl_plant.vehicle_runner import run_vehicle

register_bad_input(LinkConfigError)
log = logging.getLogger(__name__)

DEFAULT_URLS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")


class ModelName(str, Enum):
    full = "full"
    thesis = "thesis"


def parse_signing_key(text: str | None) -> bytes | None:
    """64 hex digits -> 32-byte MAVLink 2 signing key."""
    if text is None:
        return None
    try:
        key = bytes.fromhex(text.strip())
    except ValueError:
        raise BadInputError("--signing-key: expected 64 hex digits (32 bytes)") from None
    if len(key) != 32:
        raise BadInputError(f"--signing-key: expected 32 bytes (64 hex digits), got {len(key)}")
    return key


def parse_home(text: str | None) -> tuple[float, float, float] | None:
    if text is None:
        return None
    try:
        lat, lon, alt = (float(v) for v in text.split(","))
    except ValueError:
        raise BadInputError(f"--home: expected LAT,LON,ALT_M, got {text!r}") from None
    if not (-90 <= lat <= 90 and -180 <= lon <= 180 and np.isfinite(alt)):
        raise BadInputError(f"--home: out of range: {text!r}")
    return lat, lon, alt


def make_onboard_controller(model_name: str, params):
    """The on-board cascaded PID (``fnn.pid.OnboardPid``)."""
    from fnn.pid import OnboardPid

    return OnboardPid.for_model(make_model(model_name), params)


def build_vehicle(model: str = "full", vehicle_file: Path | None = None, sysid: int = 1,
                  compid: int = 1, signing_key: bytes | None = None,
                  home: tuple[float, float, float] | None = None, seed: int = 0,
                  realtime_signing: bool = True, offboard_on_setpoint: bool = False) -> Vehicle:
    """The vehicle ``gcs sitl`` runs (also used by tests and other commands)."""
    if not 1 <= sysid <= 255:
        raise BadInputError(f"--sysid: must be 1..255, got {sysid}")
    if not 1 <= compid <= 255:
        raise BadInputError(f"--compid: must be 1..255, got {compid}")
    params = load_vehicle(vehicle_file)
    kw = {}
    if home is not None:
        kw = dict(home_lat_deg=home[0], home_lon_deg=home[1], home_alt_m=home[2])
    config = VehicleConfig(model=model, system_id=sysid, component_id=compid,
                           signing_key=signing_key, offboard_on_setpoint=offboard_on_setpoint,
                           **kw)
    clock_for_signing = RealTimeClock().wall_time_s if realtime_signing else None
    return Vehicle(params, make_onboard_controller(model, params), config,
                   rng=np.random.default_rng(seed), signing_time_s=clock_for_signing)


def sitl(
    model: ModelName = typer.Option(ModelName.full, "--model", help="full or thesis"),
    vehicle: Path = typer.Option(None, "--vehicle", help="vehicle YAML (default poyi2014)"),
    mavlink: list[str] = typer.Option(
        None, "--mavlink",
        help="transport URL, repeatable (default udpout:127.0.0.1:14550 and :14540)"),
    sysid: int = typer.Option(1, "--sysid", help="MAVLink system id (1..255)"),
    compid: int = typer.Option(1, "--compid", help="MAVLink component id (1..255)"),
    signing_key: str = typer.Option(None, "--signing-key", help="MAVLink 2 key, 64 hex digits"),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime",
                                  help="pace on the wall clock (default) or run flat out"),
    duration: float = typer.Option(None, "--duration", help="stop after S seconds"),
    home: str = typer.Option(None, "--home", help="LAT,LON,ALT_M of home (default PX4's)"),
    offboard_on_setpoint: bool = typer.Option(
        False, "--offboard-on-setpoint",
        help="armed, switch to OFFBOARD as soon as setpoints stream"),
    seed: int = typer.Option(0, "--seed", help="seed of the vehicle's random generator"),
) -> None:
    """Run the SITL quad-rotor with its MAVLink endpoint (PX4-style modes, see docs/VEHICLE.md)."""
    if duration is not None and not duration > 0:
        raise BadInputError(f"--duration: must be > 0, got {duration}")
    if not realtime and duration is None:
        raise BadInputError("--no-realtime needs --duration")
    key = parse_signing_key(signing_key)
    v = build_vehicle(model.value, vehicle, sysid, compid, key, parse_home(home), seed,
                      offboard_on_setpoint=offboard_on_setpoint)
    urls = list(mavlink) if mavlink else list(DEFAULT_URLS)
    stop = {"flag": False}

    def _on_signal(signum, frame) -> None:
        stop["flag"] = True

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with contextlib.ExitStack() as stack:
        transports = [stack.enter_context(open_transport(u)) for u in urls]
        for s in previous:
            signal.signal(s, _on_signal)
        try:
            clock = RealTimeClock() if realtime else SimClock()
            typer.echo(f"gcs sitl: {model.value} model, sysid {sysid}, on {', '.join(urls)}"
                       + (" (signed)" if key else ""), err=True)
            t_end = run_vehicle(v, transports, clock, duration, lambda: stop["flag"])
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
    c = v.all_counters()
    rejected = c["mavlink_unsigned_rejected"] + c["mavlink_bad_signature"] + c["mavlink_replayed"]
    typer.echo(f"gcs sitl: stopped at t = {t_end:.2f} s; frames in {c['mavlink_frames_received']}"
               f", out {c['mavlink_frames_sent']}, rejected {rejected}", err=True)
