"""The ways to fly, each one composition over the one loop (``gcs.flight.loop.run_loop``):

* :func:`fly` — ``gcs fly``: one vehicle, embedded (lockstep or real time) or ``--connect``;
* :func:`fly_embedded` — ``(sysid, mission)`` pairs in one embedded world (``EmbeddedWorld``);
* :func:`fly_connected` — one external vehicle over ``opts.connect`` (``SocketSource``, no
  emulator: the link is the real one);
* :func:`fly_swarm` — a swarm, embedded, records in ``out_dir/sysid-K/``;
* :func:`fly_remote` — stations here, external vehicles over sockets, each frame through a link
  emulator of the mission's profile (``SocketSource`` with a profile);
* :func:`fly_swarm_process` — ``fly_remote`` against a ``gcs sitl --count N`` child
  (``gcs.flight.fleet.fleet_process``).
"""

from __future__ import annotations

import contextlib
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from core.errors import BadInput
from core.protocols import Controller
from core.vehicle import VehicleParams
from gcs.errors import BadInputError
from gcs.flight.compose import link_for, make_controller, vehicle_for
from gcs.flight.loop import (
    Craft,
    LoopStats,
    craft_metrics,
    make_craft,
    run_loop,
    write_outputs,
)
from gcs.flight.options import FlyOptions, validate_options
from gcs.flight.sources import EmbeddedWorld, FrameSource, SocketSource
from gcs.flight.swarm import DEFAULT_SPACING_M, SwarmResult
from gcs.ground.mission import Mission, load_mission
from gcs.ground.station import GroundStation
from gcs.records.rundir import default_run_dir
from links.clock import Clock, RealTimeClock, SimClock


@dataclass
class FlightResult:
    metrics: dict
    out_dir: Path | None
    station: GroundStation = field(repr=False)


def fly(opts: FlyOptions) -> FlightResult:
    """Fly ``opts.mission``; returns the metrics (the ``--json`` object) and the run directory."""
    opts = validate_options(opts)
    mission = load_mission(opts.mission)
    out = run_dir(mission, opts)
    with _removed_on_bad_input(out):
        if opts.connect is not None:
            return fly_connected(mission, opts)
        (craft,), _ = fly_embedded([(1, mission)], opts, [out])
        return FlightResult(metrics=craft.metrics, out_dir=craft.out_dir, station=craft.station)


@contextlib.contextmanager
def _removed_on_bad_input(out_dir: Path | None):
    """A run directory this flight created is removed again when the flight stops on bad input
    (a transport that cannot open, a vehicle another station controls): no half-written run."""
    fresh = out_dir is not None and not out_dir.exists()
    try:
        yield
    except BadInput:
        if fresh and out_dir.exists():
            shutil.rmtree(out_dir, ignore_errors=True)
        raise


def run_dir(mission: Mission, opts: FlyOptions) -> Path | None:
    """``opts.out_dir``, else ``runs/<mission>-<stamp>`` (None when not recording)."""
    if not opts.write_records:
        return None
    return (Path(opts.out_dir) if opts.out_dir
            else default_run_dir(mission.name, RealTimeClock().wall_time_s()))


@dataclass(frozen=True)
class GroundPart:
    """What one station flies: its vehicle's sysid, mission, parameters and controller."""

    sysid: int
    mission: Mission
    params: VehicleParams
    controller: Controller


def ground_parts(entries: Sequence[tuple[int, Mission]], opts: FlyOptions) -> list[GroundPart]:
    """Each ``(sysid, mission)``'s vehicle parameters (``vehicle_for``) and ground controller."""
    from sitl_plant.plant import make_model

    model = make_model(opts.plant, thesis_drag=True)
    parts = []
    for sysid, mission in entries:
        params = vehicle_for(mission, opts)
        parts.append(GroundPart(sysid, mission, params, make_controller(
            opts.controller, model, params, opts.mode, opts.controller_file)))
    return parts


def fly_crafts(source: FrameSource, parts: Sequence[GroundPart], opts: FlyOptions,
               out_dirs: Sequence[Path | None]) -> tuple[list[Craft], LoopStats]:
    """One station per part against ``source`` (vehicle i = parts[i]): build them, run the
    loop, compute every craft's metrics, write its run directory."""
    crafts = [make_craft(i, p.sysid, p.mission, p.params, p.controller, opts, source, out_dir)
              for i, (p, out_dir) in enumerate(zip(parts, out_dirs, strict=True))]
    stats = run_loop(source, crafts, opts)
    for c in crafts:
        c.metrics = craft_metrics(c, opts, source, stats)
        write_outputs(c, opts, source)
    return crafts, stats


def fly_embedded(entries: Sequence[tuple[int, Mission]], opts: FlyOptions,
                 out_dirs: Sequence[Path | None]) -> tuple[list[Craft], LoopStats]:
    """Fly ``(sysid, mission)`` pairs at once in one embedded world (one vehicle, link and
    ground station each); ``gcs fly`` is the one-vehicle case."""
    opts = validate_options(opts)
    profile = link_for(entries[0][1], opts)
    clock: Clock = SimClock() if opts.lockstep else RealTimeClock()
    parts = ground_parts(entries, opts)
    world = EmbeddedWorld([(p.sysid, p.mission, p.params) for p in parts], opts, profile, clock)
    return fly_crafts(world, parts, opts, out_dirs)


def fly_connected(mission: Mission, opts: FlyOptions) -> FlightResult:
    """One external vehicle at ``opts.connect`` (``gcs fly --connect URL``), in real time; the
    metrics come from what it reported.  The link is the real one, unless ``opts.link``,
    ``opts.link_profile`` or ``opts.latency_ms`` name a profile: then every frame also crosses
    a link emulator of it (``--connect URL --link PROFILE``)."""
    opts = validate_options(opts)
    parts = ground_parts([(1, mission)], opts)
    out_dir = run_dir(mission, opts)
    emulate = (opts.link is not None or opts.link_profile is not None
               or opts.latency_ms is not None)
    profile = link_for(mission, opts) if emulate else None
    with SocketSource([opts.connect], [1], opts, profile=profile) as source:
        (craft,), _ = fly_crafts(source, parts, opts, [out_dir])
    return FlightResult(metrics=craft.metrics, out_dir=craft.out_dir, station=craft.station)


def swarm_dirs(entries: Sequence[tuple[int, Mission]], opts: FlyOptions
               ) -> tuple[Path | None, list[Path | None]]:
    """The swarm's run directory and ``sysid-K/`` per vehicle (None when not recording)."""
    if not opts.write_records:
        return None, [None] * len(entries)
    name = entries[0][1].name.split(".sysid")[0]
    out_dir = (Path(opts.out_dir) if opts.out_dir
               else default_run_dir(f"{name}-x{len(entries)}", RealTimeClock().wall_time_s()))
    return out_dir, [out_dir / f"sysid-{sysid}" for sysid, _ in entries]


def fly_swarm(entries: Sequence[tuple[int, Mission]], opts: FlyOptions) -> SwarmResult:
    """Fly every ``(sysid, mission)`` at once, embedded.  Records (if ``opts.write_records``)
    go to ``out_dir/sysid-K/`` per vehicle."""
    if opts.connect is not None:
        raise BadInputError("--connect flies one external vehicle; not with --count or a swarm")
    if not entries:
        raise BadInputError("a swarm needs at least one vehicle")
    out_dir, dirs = swarm_dirs(entries, opts)
    crafts, stats = fly_embedded(entries, opts, dirs)
    return SwarmResult(crafts, stats, out_dir)


def fly_remote(entries: Sequence[tuple[int, Mission]], opts: FlyOptions, urls: Sequence[str],
               ready_timeout_s: float = 15.0,
               out_dirs: Sequence[Path | None] | None = None) -> tuple[list[Craft], LoopStats]:
    """The ground stations of ``entries`` against external vehicles, in real time.

    ``urls[i]`` is the transport of vehicle ``entries[i]`` (its sysid must match).  Each frame
    crosses a ``LinkEmulator`` of the mission's profile (seeded as the embedded world seeds
    it) between the socket and the station, both ways.  The loop first waits (up to
    ``ready_timeout_s``) until every vehicle has sent a frame, so a vehicle process's start-up
    is not flown; ``LoopStats.tick_lag_s`` gets how late each tick finished.
    ``out_dirs[i]``: vehicle i's records (None: none)."""
    opts = validate_options(opts)
    if len(urls) != len(entries):
        raise BadInputError(f"{len(entries)} vehicles but {len(urls)} transport URLs")
    dirs = list(out_dirs) if out_dirs is not None else [None] * len(entries)
    profile = link_for(entries[0][1], opts)
    parts = ground_parts(entries, opts)
    with SocketSource(urls, [p.sysid for p in parts], opts, profile=profile,
                      ready_timeout_s=ready_timeout_s, connect_timeout_s=None) as source:
        return fly_crafts(source, parts, opts, dirs)


def fly_swarm_process(entries: Sequence[tuple[int, Mission]], opts: FlyOptions,
                      spacing_m: float = DEFAULT_SPACING_M) -> SwarmResult:
    """``fly_swarm`` with the vehicles in a ``gcs sitl --count N`` child process
    (``fleet_process``) and the stations here (``fly_remote``), on the wall clock."""
    from gcs.flight.fleet import fleet_process

    if opts.lockstep:
        raise BadInputError("--fleet-process: runs on the wall clock; use --realtime")
    out_dir, dirs = swarm_dirs(entries, opts)
    with fleet_process(list(entries), opts, spacing_m) as fleet:
        crafts, stats = fly_remote(entries, opts, fleet.urls, ready_timeout_s=60.0,
                                   out_dirs=dirs)
    return SwarmResult(crafts, stats, out_dir)
