"""``gcs sitl``: the SITL vehicle as a process, speaking MAVLink 2 on one or more transports.

Without ``--mavlink`` it sends, as PX4's SITL does, to ``udpout:127.0.0.1:14550`` (QGroundControl,
MAVProxy) and ``udpout:127.0.0.1:14540`` (MAVSDK / offboard API), answering whoever replies on
each.  The vehicle's on-board loops are the cascaded PID of ``fnn.pid`` (injected here: the
vehicle package does not import ``fnn``).  SIGINT / SIGTERM stop it cleanly.

``--count N`` runs N vehicles, sysids ``--sysid`` .. ``--sysid + N - 1``, in one
``sitl_plant.fleet.Fleet`` (their physics stepped in one batched call per on-board tick).
Vehicle k (k = 0 .. N-1) speaks on every ``--mavlink`` URL with the port + k; without
``--mavlink`` and N > 1 that is PX4's multi-vehicle convention, ``udpout:127.0.0.1:14540 + k``.
Vehicle k boots ``--spacing-m`` * k east of home.

``--report-json FILE`` writes, at exit, how the loop kept time: the vehicles' time at the end,
the clock time the loop ran, the p50 / p99 / max of how far the vehicles' time was behind the
clock after each exchange and those samples, ``[t, lag]`` in s since the loop started
(``sitl_plant.vehicle_runner``: ``lag_s``); ``gcs bench swarm`` reads it.

Wind: the SIM_WIND_* parameters (ArduPilot's) always; ``--wind FILE`` adds a wind from a YAML
file (a ``wind:`` mapping as in a mission, or a mission file whose ``wind:`` is used), built by
``sitl_plant.wind.wind_from_config`` with the vehicle's Generator.
"""

from __future__ import annotations

import contextlib
import json
import logging
import re
import signal
from enum import Enum
from pathlib import Path

import numpy as np
import typer
import yaml

from gcs.errors import BadInputError
from links.clock import RealTimeClock, SimClock
from links.transport import open_transport
from sitl_plant.fleet import Fleet
from sitl_plant.params import load_vehicle
from sitl_plant.plant import make_model
from sitl_plant.vehicle import ParamWind, Vehicle, VehicleConfig, WindFactory
from sitl_plant.vehicle_runner import run_fleet, run_vehicle

log = logging.getLogger(__name__)

DEFAULT_URLS = ("udpout:127.0.0.1:14550", "udpout:127.0.0.1:14540")
#: with --count N > 1 and no --mavlink: vehicle k on 14540 + k (PX4's multi-vehicle SITL)
DEFAULT_FLEET_URLS = ("udpout:127.0.0.1:14540",)
MAX_COUNT = 255
_PORT = re.compile(r"^(.*:)(\d+)$")


def offset_port(url: str, k: int) -> str:
    """``url`` with its port + ``k`` (``udpin:0.0.0.0:14560`` -> ``...:14562`` for k = 2)."""
    if k == 0:
        return url
    m = _PORT.match(url)
    if m is None or m.group(1).startswith(("serial:", "/dev")):
        raise BadInputError(f"--mavlink: {url!r} has no port to offset for --count > 1")
    port = int(m.group(2)) + k
    if port > 65535:
        raise BadInputError(f"--mavlink: {url!r} + {k} is beyond port 65535")
    return f"{m.group(1)}{port}"


def load_wind_file(path: Path) -> dict:
    """The wind mapping of a wind YAML file (or of a mission file's ``wind:``)."""
    try:
        data = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise BadInputError(f"--wind: cannot read {path}: {exc}".splitlines()[0]) from None
    if isinstance(data, dict) and isinstance(data.get("wind"), dict):
        data = data["wind"]
    if not isinstance(data, dict):
        raise BadInputError(f"--wind: {path} must hold a wind mapping (or a mission's wind:)")
    from sitl_plant.wind import wind_from_config

    wind_from_config(data, np.random.default_rng(0))  # validates: names the bad field
    return data


def wind_factory_with(wind_cfg: dict | None) -> WindFactory | None:
    """The SIM_WIND_* wind plus, if given, the file's wind (one instance per vehicle, kept
    when a SIM_WIND_* parameter rebuilds the parameter part)."""
    if wind_cfg is None:
        return None
    from sitl_plant.wind import SumWind, wind_from_config

    extra = {}

    def factory(speed, from_deg, turb, tc, rng):
        if "wind" not in extra:
            extra["wind"] = wind_from_config(wind_cfg, rng.spawn(1)[0])
        return SumWind([ParamWind(speed, from_deg, turb, tc, rng), extra["wind"]])

    return factory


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


def make_onboard_controller(model_name: str, params, onboard: str = "pid",
                            controller_file: Path | None = None):
    """The vehicle's on-board loops: the cascaded PID (``fnn.pid.OnboardPid``) or the
    fuzzy-neural attitude controller (``fnn.flight.FnnOnboard``, from ``controller_file`` or the
    shipped weights) -- the same choice as ``gcs fly --onboard``."""
    from gcs.fly import onboard_controller

    return onboard_controller(onboard, make_model(model_name), params, controller_file)


def build_vehicle(model: str = "full", vehicle_file: Path | None = None, sysid: int = 1,
                  compid: int = 1, signing_key: bytes | None = None,
                  home: tuple[float, float, float] | None = None, seed: int = 0,
                  realtime_signing: bool = True, offboard_on_setpoint: bool = False,
                  sensor_noise: bool = True, wind: dict | None = None,
                  start_east_m: float = 0.0, onboard: str = "pid",
                  controller_file: Path | None = None) -> Vehicle:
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
                           sensor_noise=sensor_noise, start_east_m=start_east_m, **kw)
    clock_for_signing = RealTimeClock().wall_time_s if realtime_signing else None
    # a vehicle's streams depend on the seed and its sysid only (not on how many run)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(sysid,)))
    return Vehicle(params, make_onboard_controller(model, params, onboard, controller_file),
                   config, rng=rng,
                   signing_time_s=clock_for_signing, wind_factory=wind_factory_with(wind))


def write_loop_report(path: Path, count: int, t_end_s: float, loop_s: float,
                      lags_s: list[tuple[float, float]]) -> None:
    """The ``--report-json`` file (see the module docstring)."""
    lag = np.asarray([x for _, x in lags_s] or [0.0])
    Path(path).write_text(json.dumps({
        "count": count, "t_end_s": t_end_s, "loop_s": loop_s, "exchanges": len(lags_s),
        "lag_p50_ms": float(np.percentile(lag, 50) * 1e3),
        "lag_p99_ms": float(np.percentile(lag, 99) * 1e3),
        "lag_max_ms": float(lag.max() * 1e3),
        "lag_samples_s": [[round(t, 6), round(x, 6)] for t, x in lags_s],
    }), encoding="utf-8")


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
    count: int = typer.Option(1, "--count", help="vehicles: sysids SYSID..SYSID+N-1, "
                              "ports + k (see docs/VEHICLE.md)"),
    spacing_m: float = typer.Option(3.0, "--spacing-m", help="east spacing at boot, --count"),
    wind: Path = typer.Option(None, "--wind", help="wind YAML (or a mission's wind:) added "
                              "to the SIM_WIND_* wind"),
    sensor_noise: bool = typer.Option(True, "--sensor-noise/--no-sensor-noise",
                                      help="sensor noise and bias in the telemetry"),
    report_json: Path = typer.Option(None, "--report-json",
                                     help="write how the loop kept time here at exit"),
    onboard: str = typer.Option("pid", "--onboard", help="the on-board loops: pid (cascaded "
                                "PID) or fnn (the fuzzy-neural attitude controller)"),
    controller_file: Path = typer.Option(None, "--controller-file",
                                         help="with --onboard fnn: a weights file"),
) -> None:
    """Run the SITL quad-rotor with its MAVLink endpoint (PX4-style modes, see docs/VEHICLE.md)."""
    if duration is not None and not duration > 0:
        raise BadInputError(f"--duration: must be > 0, got {duration}")
    if not realtime and duration is None:
        raise BadInputError("--no-realtime needs --duration")
    if not 1 <= count <= MAX_COUNT or sysid + count - 1 > 255:
        raise BadInputError(f"--count: need 1..{MAX_COUNT} vehicles with sysids up to 255, got "
                            f"{count} from sysid {sysid}")
    if not (np.isfinite(spacing_m) and spacing_m >= 0):
        raise BadInputError(f"--spacing-m: must be >= 0, got {spacing_m}")
    if onboard not in ("pid", "fnn"):
        raise BadInputError(f"--onboard: choose pid or fnn, got {onboard!r}")
    if controller_file is not None and onboard != "fnn":
        raise BadInputError("--controller-file: only with --onboard fnn")
    key = parse_signing_key(signing_key)
    wind_cfg = load_wind_file(wind) if wind is not None else None
    fleet = [build_vehicle(model.value, vehicle, sysid + k, compid, key, parse_home(home), seed,
                           offboard_on_setpoint=offboard_on_setpoint, sensor_noise=sensor_noise,
                           wind=wind_cfg, start_east_m=k * spacing_m, onboard=onboard,
                           controller_file=controller_file)
             for k in range(count)]
    base_urls = list(mavlink) if mavlink else list(
        DEFAULT_URLS if count == 1 else DEFAULT_FLEET_URLS)
    url_sets = [[offset_port(u, k) for u in base_urls] for k in range(count)]
    urls = [u for us in url_sets for u in us]
    stop = {"flag": False}

    def _on_signal(signum, frame) -> None:
        stop["flag"] = True

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with contextlib.ExitStack() as stack:
        transports = [[stack.enter_context(open_transport(u)) for u in us] for us in url_sets]
        for s in previous:
            signal.signal(s, _on_signal)
        lags: list[tuple[float, float]] = []
        try:
            clock = RealTimeClock() if realtime else SimClock()
            c0 = clock.now()
            ids = f"sysid {sysid}" if count == 1 else f"sysids {sysid}..{sysid + count - 1}"
            typer.echo(f"gcs sitl: {model.value} model, {ids}, on {', '.join(urls)}"
                       + (" (signed)" if key else ""), err=True)
            if count == 1:
                t_end = run_vehicle(fleet[0], transports[0], clock, duration,
                                    lambda: stop["flag"], lag_s=lags)
            else:
                t_end = run_fleet(Fleet(fleet), transports, clock, duration,
                                  lambda: stop["flag"], lag_s=lags)
            loop_s = clock.now() - c0
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
    if report_json is not None:
        write_loop_report(report_json, count, t_end, loop_s, lags)
    for v in fleet:
        c = v.all_counters()
        rejected = (c["mavlink_unsigned_rejected"] + c["mavlink_bad_signature"]
                    + c["mavlink_replayed"])
        typer.echo(f"gcs sitl: sysid {v.config.system_id} stopped at t = {t_end:.2f} s; frames "
                   f"in {c['mavlink_frames_received']}, out {c['mavlink_frames_sent']}, "
                   f"rejected {rejected}", err=True)
