"""Swarms: what each of N vehicles flies, and the swarm's JSON.

Two ways to say what each vehicle flies:

* ``swarm_from_mission(mission, count, spacing_m)``: the same mission for sysids 1..N, vehicle k
  shifted ``(k - 1) * spacing_m`` east (start, take-off and waypoints);
* a swarm mission file (``configs/swarms/*.yaml``): a mission's fields plus
  ``vehicles: [{sysid, start_ned_m, waypoints}]``, each vehicle's entry overriding those fields.

The JSON result (``swarm_metrics``) is ``{"vehicles": [metrics per vehicle, each with its
"sysid"], "summary": {...}}``.  The swarm flies in the one flight loop (``gcs.flight.run``:
``fly_swarm`` embedded, ``fly_remote`` / ``fly_swarm_process`` against external vehicles).
A vehicle's random streams depend on the run seed and its sysid only, so vehicle k of a swarm
flies exactly as it would alone with the same mission (``tests/test_swarm.py``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.resources import config_path
from core.yamlsafe import YamlError, read_yaml
from gcs.errors import BadInputError
from gcs.flight.loop import Craft, LoopStats
from gcs.flight.options import WALL_CLOCK_FIELDS
from gcs.ground.mission import (
    Mission,
    MissionError,
    mission_from_data,
    resolve_mission_path,
)

DEFAULT_SPACING_M = 3.0
MAX_VEHICLES = 255
#: fields a swarm file's vehicle entry may set
VEHICLE_FIELDS = ("sysid", "start_ned_m", "waypoints", "takeoff_alt_m", "yaw_deg")


@dataclass
class SwarmResult:
    crafts: list[Craft]
    stats: LoopStats
    out_dir: Path | None

    @property
    def metrics(self) -> dict:
        return swarm_metrics(self.crafts, self.stats)


def shifted(mission: Mission, east_m: float, north_m: float = 0.0) -> Mission:
    """The mission moved by (north, east): start, take-off point and waypoints."""
    data = mission.model_dump(mode="json", exclude_none=True)
    off = np.array([north_m, east_m, 0.0])
    data["start_ned_m"] = [float(x) for x in np.asarray(data["start_ned_m"], float) + off]
    for wp in data["waypoints"]:
        wp["ned_m"] = [float(x) for x in np.asarray(wp["ned_m"], float) + off]
    return Mission.model_validate(data)


def swarm_from_mission(mission: Mission, count: int,
                       spacing_m: float = DEFAULT_SPACING_M) -> list[tuple[int, Mission]]:
    """Sysids 1..count, vehicle k flying ``mission`` shifted ``(k - 1) * spacing_m`` east."""
    if not 1 <= count <= MAX_VEHICLES:
        raise BadInputError(f"--count: must be 1..{MAX_VEHICLES}, got {count}")
    if not (math.isfinite(spacing_m) and spacing_m >= 0):
        raise BadInputError(f"--spacing-m: must be >= 0, got {spacing_m}")
    return [(k, shifted(mission, (k - 1) * spacing_m)) for k in range(1, count + 1)]


SWARM_DIR = config_path("swarms")


def resolve_swarm_path(path_or_name: str | Path) -> Path:
    """A path, a swarm name in ``configs/swarms/``, or a mission name in ``configs/missions/``."""
    cand = SWARM_DIR / f"{path_or_name}.yaml"
    if not Path(path_or_name).is_file() and cand.is_file():
        return cand
    return resolve_mission_path(path_or_name)


def is_swarm_file(path_or_name: str | Path) -> bool:
    """True when the mission file has a ``vehicles:`` list (a swarm mission)."""
    try:
        path = resolve_swarm_path(path_or_name)
        data, _ = read_yaml(path)
    except (MissionError, YamlError):
        return False  # load_mission reports it properly
    return isinstance(data, dict) and "vehicles" in data


def load_swarm(path_or_name: str | Path) -> list[tuple[int, Mission]]:
    """A swarm mission file -> ``(sysid, Mission)`` per vehicle (see the module docstring)."""
    path = resolve_swarm_path(path_or_name)
    source = str(path)
    try:
        data, _ = read_yaml(path)
    except YamlError as exc:
        raise MissionError(source, "", exc.why, exc.line) from None
    if not isinstance(data, dict) or not isinstance(data.get("vehicles"), list) or not (
            data["vehicles"]):
        raise MissionError(source, "vehicles", "must be a non-empty list of vehicles")
    base = {k: v for k, v in data.items() if k != "vehicles"}
    sysids: list[int] = []
    for i, entry in enumerate(data["vehicles"]):
        where = f"vehicles.{i}"
        if not isinstance(entry, dict):
            raise MissionError(source, where, "must be a mapping")
        unknown = sorted(set(entry) - set(VEHICLE_FIELDS))
        if unknown:
            raise MissionError(source, f"{where}.{unknown[0]}", "unknown field (allowed: "
                               + ", ".join(VEHICLE_FIELDS) + ")")
        sysid = entry.get("sysid", i + 1)
        if isinstance(sysid, bool) or not isinstance(sysid, int) or not 1 <= sysid <= 255:
            raise MissionError(source, f"{where}.sysid", f"must be an integer 1..255, got "
                               f"{sysid!r}")
        if sysid in sysids:
            raise MissionError(source, f"{where}.sysid", f"sysid {sysid} appears twice")
        sysids.append(sysid)
    out: list[tuple[int, Mission]] = []
    for i, (sysid, entry) in enumerate(zip(sysids, data["vehicles"], strict=True)):
        merged = {**base, **{k: v for k, v in entry.items() if k != "sysid"}}
        merged["name"] = f"{base.get('name', 'swarm')}.sysid{sysid}"
        out.append((sysid, mission_from_data(merged, f"{source} (vehicles.{i})")))
    return out


def percentile_ms(values: list[float], q: float) -> float | None:
    return float(np.percentile(values, q) * 1000) if values else None


def swarm_metrics(crafts: list[Craft], stats: LoopStats) -> dict:
    """``{"vehicles": [...], "summary": {...}}`` (each vehicle's metrics with its sysid)."""
    vehicles = [{"sysid": c.sysid, **c.metrics} for c in crafts]

    def worst(key: str) -> float | None:
        vals = [v[key] for v in vehicles if isinstance(v.get(key), int | float)
                and math.isfinite(v[key])]
        return max(vals) if vals else None

    summary = {
        "count": len(vehicles),
        "completed": sum(1 for v in vehicles if v.get("completed")),
        "crashed": sum(1 for v in vehicles if v.get("crashed")),
        "failsafe_events": sum(v.get("failsafe_events", 0) for v in vehicles),
        "worst_arrival_error_m": worst("arrival_error_m"),
        "worst_cross_track_rms_m": worst("cross_track_rms_m"),
        "worst_altitude_rms_m": worst("altitude_rms_m"),
        "sim_time_s": round(stats.sim_time_s, 6),
        "wall_time_s": stats.wall_time_s,
        "realtime_factor": (stats.sim_time_s / stats.wall_time_s
                            if stats.wall_time_s > 0 else None),
        "tick_lag_p50_ms": percentile_ms(stats.tick_lag_s, 50),
        "tick_lag_p99_ms": percentile_ms(stats.tick_lag_s, 99),
    }
    return {"vehicles": vehicles, "summary": summary}


def without_wall_clock(metrics: dict) -> dict:
    """A vehicle's metrics without the fields that measure the machine."""
    return {k: v for k, v in metrics.items() if k not in WALL_CLOCK_FIELDS}


