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

``fly_remote`` is the ground half alone, on the wall clock: the same stations and per-vehicle link
emulators, but the vehicles are external (one transport each, e.g. a ``gcs sitl --count N``
process), so the fleet computes on the other core.  Its metrics come from what the vehicles
reported (no truth crosses the sockets), as ``gcs fly --connect``'s do.  ``fleet_process``
starts that ``gcs sitl --count N`` child; ``gcs fly-swarm --count N --realtime --fleet-process``
(``fly_swarm_process``) and ``gcs bench swarm`` fly that way.
"""

from __future__ import annotations

import contextlib
import json
import math
import select
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import typer
import yaml

from core.resources import config_path
from gcs.errors import BadInputError, GcsError
from gcs.fly import WALL_CLOCK_FIELDS, Craft, FlyOptions, LoopStats, fly_embedded
from gcs.mission import (
    Mission,
    MissionError,
    mission_from_data,
    resolve_mission_path,
)
from gcs.records import default_run_dir
from links.clock import RealTimeClock
from links.emulator import LinkEmulator
from links.transport import open_transport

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


def _record_dirs(entries: list[tuple[int, Mission]], opts: FlyOptions
                 ) -> tuple[Path | None, list[Path | None]]:
    """The swarm's run directory and ``sysid-K/`` per vehicle (None when not recording)."""
    if not opts.write_records:
        return None, [None] * len(entries)
    name = entries[0][1].name.split(".sysid")[0]
    out_dir = (Path(opts.out_dir) if opts.out_dir
               else default_run_dir(f"{name}-x{len(entries)}", RealTimeClock().wall_time_s()))
    return out_dir, [out_dir / f"sysid-{sysid}" for sysid, _ in entries]


def fly_swarm(entries: list[tuple[int, Mission]], opts: FlyOptions) -> SwarmResult:
    """Fly every ``(sysid, mission)`` at once.  Records (if ``opts.write_records``) go to
    ``out_dir/sysid-K/`` per vehicle."""
    if opts.connect is not None:
        raise BadInputError("--connect flies one external vehicle; not with --count or a swarm")
    if not entries:
        raise BadInputError("a swarm needs at least one vehicle")
    out_dir, dirs = _record_dirs(entries, opts)
    crafts, stats = fly_embedded(entries, opts, dirs)
    return SwarmResult(crafts, stats, out_dir)


class _NoWorld:
    """``gcs.fly._make_craft``'s world when the vehicles are external: their wind is their own."""

    def set_wind_origin(self, t_s: float, index: int = 0) -> None:
        pass


def fly_remote(entries: list[tuple[int, Mission]], opts: FlyOptions, urls: list[str],
               ready_timeout_s: float = 15.0,
               out_dirs: list[Path | None] | None = None) -> tuple[list[Craft], LoopStats]:
    """The ground stations of ``entries`` against external vehicles, in real time.

    ``urls[i]`` is the transport of vehicle ``entries[i]`` (its sysid must match).  Each frame
    crosses a ``LinkEmulator`` of the mission's profile (seeded as the embedded world seeds
    it) between the socket and the station, both ways.  The loop first waits (up to
    ``ready_timeout_s``) until every vehicle has sent a frame, so a vehicle process's start-up
    is not flown; then t = 0 and it runs as ``gcs.fly._run_embedded`` does: every 50 Hz
    deadline (next = start + k * period) each station ticks, and ``LoopStats.tick_lag_s`` gets
    how late the last one finished.  Between deadlines it waits in ``select`` on the sockets
    and on the links' next due frame.  ``out_dirs[i]``: vehicle i's records (None: none)."""
    from gcs.fly import (
        _craft_metrics,
        _link_summary,
        _make_craft,
        _row,
        _validate,
        _write_outputs,
        link_for,
        make_controller,
        nominal_vehicle_for,
        vehicle_seeds,
    )
    from gcs.fly_connect import ConnectError
    from sitl_plant.plant import make_model

    _validate(opts)
    if len(urls) != len(entries):
        raise BadInputError(f"{len(entries)} vehicles but {len(urls)} transport URLs")
    dirs = out_dirs if out_dirs is not None else [None] * len(entries)
    profile = link_for(entries[0][1], opts)
    model = make_model(opts.plant, thesis_drag=True)
    clock = RealTimeClock()
    epoch = clock.wall_time_s()
    crafts: list[Craft] = []
    links: list[LinkEmulator] = []
    for i, (sysid, mission) in enumerate(entries):
        params = nominal_vehicle_for(mission, opts)  # an external vehicle: only nominal known
        controller = make_controller(opts.controller, model, params, opts.mode,
                                     opts.controller_file)
        crafts.append(_make_craft(i, sysid, mission, params, controller, opts, profile, clock,
                                  _NoWorld(), epoch, dirs[i]))
        link_seed = vehicle_seeds(opts.seed, sysid)[1]
        links.append(LinkEmulator.from_seed(profile, int(link_seed.generate_state(1)[0])))
    telemetry = opts.telemetry
    with contextlib.ExitStack() as stack:
        for c in crafts:
            if c.tlog is not None:
                stack.callback(c.tlog.close)
            if c.records is not None:
                stack.callback(c.records.close, clean=True)
        transports = [stack.enter_context(open_transport(u)) for u in urls]
        fds = {tr.fileno(): i for i, tr in enumerate(transports)}
        # the vehicles' first frames (handed to the links at t = 0)
        early: list[list[bytes]] = [[] for _ in transports]
        deadline = clock.now() + ready_timeout_s
        while not all(early):
            wait = deadline - clock.now()
            if wait <= 0:
                silent = [u for u, got in zip(urls, early, strict=True) if not got]
                raise ConnectError(f"no frame within {ready_timeout_s:g} s from "
                                   f"{', '.join(silent)}")
            ready, _, _ = select.select(list(fds), [], [], wait)
            for fd in ready:
                early[fds[fd]].extend(transports[fds[fd]].receive())
        period = 1.0 / crafts[0].station.config.rate_hz
        stop_at = (max(c.mission.duration_s for c in crafts) if opts.stop_after_s is None
                   else opts.stop_after_s)
        flying = list(crafts)
        lags: list[float] = []
        wall0 = time.perf_counter()
        t0 = clock.now()
        t = 0.0
        for c in crafts:
            if c.records is not None:
                c.records.open()
        for link, frames in zip(links, early, strict=True):
            for f in frames:
                link.downlink.submit(f, 0.0)
        next_tick = period
        ready = list(fds)
        while flying and t < stop_at + 1e-9:
            t = clock.now() - t0
            for fd in ready:
                i = fds[fd]
                for f in transports[i].receive():
                    links[i].downlink.submit(f, t)
            for c in flying:
                link = links[c.index]
                due = link.next_due_s()
                if due is None or due > t:
                    continue  # nothing falls due on this link yet
                for f in link.uplink.pop_due(t):
                    transports[c.index].send(f)
                frames = link.downlink.pop_due(t)
                if frames:
                    c.station.on_frames(frames, t)
            if t >= next_tick - 1e-12:
                for c in flying:
                    _remote_tick(c, links[c.index], t, telemetry, opts, _row, _link_summary)
                lags.append(clock.now() - t0 - next_tick)
                next_tick += period
                flying = [c for c in flying if not c.station.finished]
            nxt = next_tick
            for c in flying:
                due = links[c.index].next_due_s()
                if due is not None and due < nxt:
                    nxt = due
            wait = t0 + nxt - clock.now()
            ready = select.select(list(fds), [], [], wait)[0] if wait > 0 else list(fds)
        for c in flying:
            c.end_s = t
            c.snapshot = {"link": _link_summary(links[c.index], t)}
    stats = LoopStats(time.perf_counter() - wall0, t, lags)
    for c in crafts:
        c.metrics = {**_craft_metrics(c, opts, profile, stats), "plant": "external",
                     "metrics_source": "telemetry"}
        _write_outputs(c, opts, profile)
    return crafts, stats


@dataclass
class FleetProcess:
    """A running ``gcs sitl --count N`` child: its process, the URLs its vehicles are reached
    on (this side's ``udpin``), and, once it has stopped, its ``--report-json``."""

    proc: subprocess.Popen
    urls: list[str]
    report: dict | None = None


def _gcs_command(*args: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from gcs.cli import main; sys.exit(main())",
            *args]


def _consecutive_udp_ports(n: int, attempts: int = 50) -> list[int]:
    """``n`` consecutive UDP ports of 127.0.0.1 that were free a moment ago."""
    for _ in range(attempts):
        socks: list[socket.socket] = []
        try:
            first = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(first)
            first.bind(("127.0.0.1", 0))
            base = first.getsockname()[1]
            if base + n - 1 > 65535:
                continue
            for k in range(1, n):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sock)
                sock.bind(("127.0.0.1", base + k))
            return list(range(base, base + n))
        except OSError:
            continue
        finally:
            for sock in socks:
                sock.close()
    raise GcsError(f"no {n} consecutive free UDP ports on 127.0.0.1")


@contextlib.contextmanager
def fleet_process(entries: list[tuple[int, Mission]], opts: FlyOptions,
                  spacing_m: float = DEFAULT_SPACING_M,
                  max_s: float = 3600.0) -> Iterator[FleetProcess]:
    """``gcs sitl --count N`` for ``entries`` (from ``swarm_from_mission``: sysids 1..N, vehicle
    k ``spacing_m`` east of vehicle k - 1, the mission's vehicle file, plant and wind) as a child
    process, stopped with SIGTERM on exit.  Refuses what ``gcs sitl`` cannot reproduce of the
    embedded world (other starts or sysids, run variations); the on-board loops are the ones
    ``gcs fly`` would inject (``--onboard``: the FNN attitude loop for fnn controllers)."""
    from gcs.fly import _onboard_name
    from sitl_plant.params import load_vehicle

    mission = entries[0][1]
    expected = swarm_from_mission(mission, len(entries), spacing_m)
    if (tuple(mission.start_ned_m[:2]) != (0.0, 0.0)
            or [s for s, _ in entries] != [s for s, _ in expected]
            or any(m.model_dump() != e.model_dump()
                   for (_, m), (_, e) in zip(entries, expected, strict=True))):
        raise BadInputError("--fleet-process: needs --count N of one mission starting at "
                            "north = east = 0 (gcs sitl places vehicle k spacing * k east)")
    if (opts.mass_scale != 1.0 or opts.compensated or opts.extra_wind_ned_mps is not None
            or tuple(opts.motor_thrust_factor) != (1.0, 1.0, 1.0, 1.0)):
        raise BadInputError("--fleet-process: gcs sitl flies the vehicle file as it is (no mass "
                            "scale, motor factors, compensation or extra wind)")
    onboard = _onboard_name(opts)
    onboard_args = ["--onboard", onboard]
    if onboard == "fnn" and opts.controller_file is not None:
        onboard_args += ["--controller-file", str(opts.controller_file)]
    if load_vehicle(mission.vehicle_path()).ground_down_m != mission.ground_down_m:
        raise BadInputError("--fleet-process: the mission's ground_down_m differs from its "
                            "vehicle file's")
    n = len(entries)
    ports = _consecutive_udp_ports(n)
    with tempfile.TemporaryDirectory(prefix="fleet-process-") as tmp:
        report = Path(tmp) / "sitl.json"
        wind = Path(tmp) / "wind.yaml"
        wind.write_text(yaml.safe_dump({"wind": mission.wind_config()}), encoding="utf-8")
        cmd = _gcs_command(
            "sitl", "--count", str(n), "--mavlink", f"udpout:127.0.0.1:{ports[0]}",
            "--spacing-m", repr(float(spacing_m)), "--seed", str(opts.seed), "--duration",
            repr(float(max_s)), "--report-json", str(report), "--model", opts.plant,
            "--vehicle", str(mission.vehicle_path()), "--wind", str(wind),
            "--sensor-noise" if opts.sensor_noise else "--no-sensor-noise", *onboard_args)
        with open(Path(tmp) / "stderr.txt", "w+b") as err:
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
            child = FleetProcess(proc, [f"udpin:127.0.0.1:{p}" for p in ports])
            try:
                yield child
            finally:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=30.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                err.seek(0)
                text = err.read().decode(errors="replace")
            if proc.returncode != 0 or not report.is_file():
                raise GcsError(f"gcs sitl exited with {proc.returncode}: {text[-500:]}")
            child.report = json.loads(report.read_text(encoding="utf-8"))


def _remote_tick(c: Craft, link: LinkEmulator, t: float, telemetry, opts: FlyOptions,
                 row_of, link_summary) -> None:
    for f in c.station.tick(t):
        link.uplink.submit(f, t)
    row = row_of(c.station, None, t)
    if "truth_position_ned_m" in row:  # what the vehicle reported stands in for the truth
        c.rows.append(row)
        if c.records is not None:
            c.records.write_row(row)
    est = c.station.last_estimate
    if telemetry is not None:
        if est is not None:
            telemetry.publish_state(c.sysid, est, phase=c.station.phase.name)
        telemetry.publish_link(c.sysid, lambda: link.counters(t))
    if opts.on_tick is not None:
        opts.on_tick(c.station, t)
    if c.station.finished:
        c.end_s = t
        c.snapshot = {"link": link_summary(link, t)}


def fly_swarm_process(entries: list[tuple[int, Mission]], opts: FlyOptions,
                      spacing_m: float = DEFAULT_SPACING_M) -> SwarmResult:
    """``fly_swarm`` with the vehicles in a ``gcs sitl --count N`` child process
    (``fleet_process``) and the stations here (``fly_remote``), on the wall clock."""
    if opts.lockstep:
        raise BadInputError("--fleet-process: runs on the wall clock; use --realtime")
    out_dir, dirs = _record_dirs(entries, opts)
    with fleet_process(entries, opts, spacing_m) as fleet:
        crafts, stats = fly_remote(entries, opts, fleet.urls, ready_timeout_s=60.0,
                                   out_dirs=dirs)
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
    fleet_proc: bool = typer.Option(False, "--fleet-process", help="with --realtime --count N: "
                                    "the vehicles in a gcs sitl --count N child process"),
) -> None:
    """Fly N vehicles at once (one embedded lockstep world; one link and ground station each).

    ``--realtime --fleet-process``: the vehicles run in a ``gcs sitl --count N`` child process
    (the second core), the ground stations and their link emulators here (``fly_remote``); the
    metrics then come from what the vehicles reported."""
    from gcs.cmd_fly import _telemetry
    from gcs.mission import load_mission

    if is_swarm_file(mission):
        if count is not None:
            raise BadInputError("--count: not with a swarm mission file (it lists the vehicles)")
        entries = load_swarm(mission)
    else:
        entries = swarm_from_mission(load_mission(mission), 1 if count is None else count,
                                     spacing_m)
    if fleet_proc and (lockstep or count is None):
        raise BadInputError("--fleet-process: needs --realtime and --count N")
    telemetry = _telemetry(zenoh, not lockstep, zenoh_config, zenoh_connect, zenoh_listen)
    try:
        opts = FlyOptions(mission=mission, controller=controller, mode=mode, plant=plant,
                          link=link, lockstep=lockstep, seed=seed, out_dir=out,
                          write_records=records, sensor_noise=sensor_noise, telemetry=telemetry)
        result = (fly_swarm_process(entries, opts, spacing_m) if fleet_proc
                  else fly_swarm(entries, opts))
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
