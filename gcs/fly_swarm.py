"""``gcs fly-swarm``: N vehicles at once in one embedded world (``--count N`` or a swarm file).

The flight loop is ``gcs.fly.fly_embedded`` (the one ``gcs fly`` uses): one batched plant
(``sitl_plant.fleet.Fleet``), one link emulator and one ``GroundStation`` per vehicle, lockstep
by default.  A vehicle's random streams depend on the run seed and its sysid only, so vehicle k
of a swarm flies exactly as it would alone with the same mission (``tests/test_swarm.py``).

Two ways to say what each vehicle flies:

* ``swarm_from_mission(mission, count, spacing_m)``: the same mission for sysids 1..N, vehicle k
  shifted ``(k - 1) * spacing_m`` east (start, take-off and waypoints);
* a swarm mission file (``configs/swarms/*.yaml``): a mission's fields plus
  ``vehicles: [{sysid, start_ned_m, waypoints}]``, each vehicle's entry overriding those fields.

The JSON result is ``{"vehicles": [metrics per vehicle, each with its "sysid"], "summary":
{...}}``.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import typer
import yaml

from gcs.errors import BadInputError
from gcs.fly import WALL_CLOCK_FIELDS, Craft, FlyOptions, LoopStats, fly_embedded
from gcs.mission import (
    REPO_ROOT,
    Mission,
    MissionError,
    mission_from_data,
    resolve_mission_path,
)
from gcs.records import default_run_dir
from links.clock import RealTimeClock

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


SWARM_DIR = REPO_ROOT / "configs" / "swarms"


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
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (MissionError, OSError, UnicodeDecodeError, yaml.YAMLError):
        return False  # load_mission reports it properly
    return isinstance(data, dict) and "vehicles" in data


def load_swarm(path_or_name: str | Path) -> list[tuple[int, Mission]]:
    """A swarm mission file -> ``(sysid, Mission)`` per vehicle (see the module docstring)."""
    path = resolve_swarm_path(path_or_name)
    source = str(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise MissionError(source, "", f"cannot read: {exc}") from None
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


def fly_swarm(entries: list[tuple[int, Mission]], opts: FlyOptions) -> SwarmResult:
    """Fly every ``(sysid, mission)`` at once.  Records (if ``opts.write_records``) go to
    ``out_dir/sysid-K/`` per vehicle."""
    if opts.connect is not None:
        raise BadInputError("--connect flies one external vehicle; not with --count or a swarm")
    if not entries:
        raise BadInputError("a swarm needs at least one vehicle")
    out_dir = None
    dirs: list[Path | None] = [None] * len(entries)
    if opts.write_records:
        name = entries[0][1].name.split(".sysid")[0]
        out_dir = (Path(opts.out_dir) if opts.out_dir
                   else default_run_dir(f"{name}-x{len(entries)}", RealTimeClock().wall_time_s()))
        dirs = [out_dir / f"sysid-{sysid}" for sysid, _ in entries]
    crafts, stats = fly_embedded(entries, opts, dirs)
    return SwarmResult(crafts, stats, out_dir)


def _percentile_ms(values: list[float], q: float) -> float | None:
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
        "tick_lag_p50_ms": _percentile_ms(stats.tick_lag_s, 50),
        "tick_lag_p99_ms": _percentile_ms(stats.tick_lag_s, 99),
    }
    return {"vehicles": vehicles, "summary": summary}


def without_wall_clock(metrics: dict) -> dict:
    """A vehicle's metrics without the fields that measure the machine."""
    return {k: v for k, v in metrics.items() if k not in WALL_CLOCK_FIELDS}


# ---- the command ----------------------------------------------------------------------------
def fly_swarm_command(
    mission: str = typer.Argument(..., help="a mission (flown by every vehicle, shifted east) "
                                  "or a swarm mission file with a vehicles: list"),
    count: int | None = typer.Option(None, "--count", help="vehicles (sysids 1..N); "
                                     "not with a swarm file"),
    spacing_m: float = typer.Option(DEFAULT_SPACING_M, "--spacing-m",
                                    help="east offset between vehicles with --count"),
    controller: str = typer.Option("pid", "--controller", help="pid, fnn or fnn-static"),
    mode: str = typer.Option("offboard-motors", "--mode"),
    plant: str = typer.Option("full", "--plant", help="full or thesis"),
    link: str | None = typer.Option(None, "--link", help="link profile (default: the mission's)"),
    lockstep: bool = typer.Option(True, "--lockstep/--realtime"),
    seed: int = typer.Option(0, "--seed"),
    out: Path | None = typer.Option(None, "--out", help="run directory (sysid-K/ inside)"),
    records: bool = typer.Option(True, "--records/--no-records"),
    sensor_noise: bool = typer.Option(True, "--sensor-noise/--no-sensor-noise"),
    as_json: bool = typer.Option(False, "--json", help="last line of stdout: the metrics"),
    zenoh: bool = typer.Option(True, "--zenoh/--no-zenoh", help="publish telemetry on zenoh"),
    zenoh_config: Path | None = typer.Option(None, "--zenoh-config"),
    zenoh_connect: list[str] | None = typer.Option(None, "--zenoh-connect"),
    zenoh_listen: list[str] | None = typer.Option(None, "--zenoh-listen"),
) -> None:
    """Fly N vehicles at once (one embedded lockstep world; one link and ground station each)."""
    from gcs.cmd_fly import _telemetry
    from gcs.mission import load_mission

    if is_swarm_file(mission):
        if count is not None:
            raise BadInputError("--count: not with a swarm mission file (it lists the vehicles)")
        entries = load_swarm(mission)
    else:
        entries = swarm_from_mission(load_mission(mission), 1 if count is None else count,
                                     spacing_m)
    telemetry = _telemetry(zenoh, not lockstep, zenoh_config, zenoh_connect, zenoh_listen)
    try:
        opts = FlyOptions(mission=mission, controller=controller, mode=mode, plant=plant,
                          link=link, lockstep=lockstep, seed=seed, out_dir=out,
                          write_records=records, sensor_noise=sensor_noise, telemetry=telemetry)
        result = fly_swarm(entries, opts)
    finally:
        if telemetry is not None:
            telemetry.close()
    m = result.metrics
    if as_json:
        print(json.dumps(m, default=float))
        return
    for v in m["vehicles"]:
        typer.echo(f"sysid {v['sysid']}: completed {v['completed']}, crashed {v['crashed']}, "
                   f"arrival error {v['arrival_error_m']:.3f} m, cross-track rms "
                   f"{v['cross_track_rms_m']:.3f} m")
    s = m["summary"]
    typer.echo(f"{s['completed']}/{s['count']} completed; {s['sim_time_s']:.1f} s simulated in "
               f"{s['wall_time_s']:.1f} s" + (f"; records in {result.out_dir}"
                                               if result.out_dir else ""))
