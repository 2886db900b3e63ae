"""The SITL vehicle as a process (``gcs sitl``, ``gcs.cli.sitl``): its composition.

``gcs sitl`` speaks MAVLink 2 on one or more transports.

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

import logging
import re
from pathlib import Path

import numpy as np

from core.modes import OnboardName
from core.outputs import dumps as strict_dumps
from core.vehicle import load_vehicle
from core.yamlsafe import YamlError, read_yaml
from gcs.errors import BadInputError
from links.clock import RealTimeClock
from sitl_plant.plant import make_model
from sitl_plant.vehicle import ParamWind, Vehicle, VehicleConfig, WindFactory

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
        data, _ = read_yaml(path)
    except YamlError as exc:
        raise BadInputError(f"--wind: {exc}") from None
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


def default_signing_state(sysid: int) -> Path:
    """Where ``gcs sitl`` keeps a signed vehicle's signing timestamps across restarts:
    ``$XDG_STATE_HOME/fnn-gcs/signing-sysid<N>.json`` (default ``~/.local/state``)."""
    import os

    base = os.environ.get("XDG_STATE_HOME") or os.path.join(os.path.expanduser("~"),
                                                            ".local", "state")
    return Path(base) / "fnn-gcs" / f"signing-sysid{sysid}.json"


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


def make_onboard_controller(model_name: str, params, onboard: OnboardName | str = "pid",
                            controller_file: Path | None = None):
    """The vehicle's on-board loops: the cascaded PID (``fnn.pid.OnboardPid``) or the
    fuzzy-neural attitude controller (``fnn.flight.FnnOnboard``, from ``controller_file`` or the
    shipped weights) -- the same choice as ``gcs fly --onboard``."""
    from gcs.flight.compose import onboard_controller

    return onboard_controller(onboard, make_model(model_name), params, controller_file)


def build_vehicle(model: str = "full", vehicle_file: Path | None = None, sysid: int = 1,
                  compid: int = 1, signing_key: bytes | None = None,
                  home: tuple[float, float, float] | None = None, seed: int = 0,
                  realtime_signing: bool = True, offboard_on_setpoint: bool = False,
                  sensor_noise: bool = True, wind: dict | None = None,
                  start_east_m: float = 0.0, onboard: OnboardName | str = "pid",
                  controller_file: Path | None = None,
                  signing_state: Path | None = None, autopilot: str = "px4",
                  gps_streams: bool = True) -> Vehicle:
    """The vehicle ``gcs sitl`` runs (also used by tests and other commands): by default a
    drop-in PX4 SITL with its GPS-shaped streams on and SYSTEM_TIME from the wall clock."""
    from sitl_plant.firmware.personality import PERSONALITIES

    if autopilot not in PERSONALITIES:
        raise BadInputError(f"--autopilot: unknown autopilot {autopilot!r}; choose "
                            f"{', '.join(PERSONALITIES)}")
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
                           sensor_noise=sensor_noise, start_east_m=start_east_m,
                           signing_state_path=None if signing_state is None else str(
                               signing_state), autopilot=autopilot, gps_streams=gps_streams,
                           **kw)
    clock_for_signing = RealTimeClock().wall_time_s if realtime_signing else None
    # a vehicle's streams depend on the seed and its sysid only (not on how many run)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(sysid,)))
    return Vehicle(params, make_onboard_controller(model, params, onboard, controller_file),
                   config, rng=rng,
                   signing_time_s=clock_for_signing, wind_factory=wind_factory_with(wind),
                   unix_time_s=clock_for_signing)


def write_loop_report(path: Path, count: int, t_end_s: float, loop_s: float,
                      lags_s: list[tuple[float, float]]) -> None:
    """The ``--report-json`` file (see the module docstring)."""
    lag = np.asarray([x for _, x in lags_s] or [0.0])
    Path(path).write_text(strict_dumps({
        "count": count, "t_end_s": t_end_s, "loop_s": loop_s, "exchanges": len(lags_s),
        "lag_p50_ms": float(np.percentile(lag, 50) * 1e3),
        "lag_p99_ms": float(np.percentile(lag, 99) * 1e3),
        "lag_max_ms": float(lag.max() * 1e3),
        "lag_samples_s": [[round(t, 6), round(x, 6)] for t, x in lags_s],
    }), encoding="utf-8")
