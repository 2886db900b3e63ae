"""``gcs fly``: compose the vehicle, the link and the ground station, fly a mission, record it.

Embedded (no ``--connect``): the SITL vehicle and the link emulator run in this process.
Under ``lockstep`` (the default) time is simulated: an event loop advances a ``SimClock`` to the
next thing that happens (a vehicle on-board tick, a frame falling due on the link, a ground
control tick), so a run is deterministic for a seed and runs as fast as the CPU allows.  With
``realtime`` the same loop sleeps until each event on the wall clock.  The ground station only
sees MAVLink frames that crossed the link; the vehicle's ground truth is read by this module
for the records and metrics only.

With ``connect`` the ground station talks to an external vehicle over a real transport in real
time; the metrics are then computed from what the vehicle reported (no truth is available).
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from core.protocols import Controller, OnboardController
from gcs.errors import BadInputError
from gcs.estimator import EstimatorConfig, StateEstimator
from gcs.metrics import FlightLog, Phase, compute_metrics, ground_contact_speed_mps
from gcs.mission import Mission, load_mission
from gcs.records import TLOG_NAME, RecordWriter, RunInfo, default_run_dir, write_metrics_json
from gcs.station import GroundStation, StationConfig
from links.clock import Clock, RealTimeClock, SimClock
from links.emulator import LinkEmulator
from links.profiles import LinkProfile, load_profile
from links.tlog import TlogWriter
from sitl_plant.params import VehicleParams, load_vehicle
from sitl_plant.plant import MODEL_NAMES, make_model

log = logging.getLogger(__name__)

MODES = ("offboard-motors", "offboard-attitude")
#: a fixed epoch for lockstep tlog timestamps (2026-01-01T00:00:00Z), so records are reproducible
LOCKSTEP_EPOCH_S = 1767225600.0
#: metrics that measure the machine, not the flight (excluded from the determinism promise)
WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor")


@dataclass(frozen=True)
class FlyOptions:
    mission: str | Path
    controller: str = "pid"
    mode: str = "offboard-motors"
    plant: str = "full"
    link: str | None = None  # default: the mission's
    link_profile: LinkProfile | None = None  # a built profile (sweeps); overrides ``link``
    lockstep: bool = True
    seed: int = 0
    connect: str | None = None
    out_dir: Path | None = None
    write_records: bool = True
    predict: bool = True
    sensor_noise: bool = True
    mass_scale: float = 1.0
    motor_thrust_factor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    latency_ms: float | None = None  # override both directions' one-way latency
    extra_wind_ned_mps: tuple[float, float, float] | None = None
    controller_file: Path | None = None
    save_adapted: Path | None = None
    telemetry: object | None = None  # a gcs.telemetry.TelemetryPublisher, or None
    on_tick: Callable[[GroundStation, float], None] | None = None
    stop_after_s: float | None = None  # stop the loop early (tests of killed runs)
    compensated: bool = False  # the full model's thrust corrected by the chapter 6 network
    #: the vehicle's on-board loops: "pid", "fnn" (FnnOnboard), or "auto": the fuzzy-neural
    #: attitude loop when the ground flies fnn / fnn-static, else the cascaded PID
    onboard: str = "auto"
    #: build the ground controller instead of ``make_controller`` (the tuner's candidates):
    #: ``factory(model, nominal_params, mode) -> Controller``
    controller_factory: Callable | None = None


@dataclass
class FlightResult:
    metrics: dict
    out_dir: Path | None
    station: GroundStation = field(repr=False)


def _validate(opts: FlyOptions) -> None:
    if opts.mode not in MODES:
        raise BadInputError(f"--mode: unknown mode {opts.mode!r}; choose one of {', '.join(MODES)}")
    if opts.plant not in MODEL_NAMES:
        raise BadInputError(
            f"--plant: unknown plant {opts.plant!r}; choose one of {', '.join(MODEL_NAMES)}")
    if not (0.1 <= opts.mass_scale <= 10):
        raise BadInputError(f"mass_scale must be within 0.1..10, got {opts.mass_scale}")
    if len(opts.motor_thrust_factor) != 4 or not all(
            0.0 < f <= 2.0 for f in opts.motor_thrust_factor):
        raise BadInputError("motor_thrust_factor must be four factors in (0, 2], got "
                            f"{opts.motor_thrust_factor}")
    if opts.onboard not in ONBOARD:
        raise BadInputError(f"--onboard: unknown on-board controller {opts.onboard!r}; choose "
                            f"{' or '.join(ONBOARD)}")
    if opts.compensated and opts.plant != "full":
        raise BadInputError(
            "--compensated corrects the full model's thrust curve: use --plant full")
    if opts.latency_ms is not None and not (0 <= opts.latency_ms <= 5000):
        raise BadInputError(f"latency_ms must be within 0..5000, got {opts.latency_ms}")


def nominal_vehicle_for(mission: Mission, opts: FlyOptions) -> VehicleParams:
    """What the ground station and its controller know of the vehicle: the mission's vehicle
    file as it is (nominal mass, every motor nominal; the chapter 6 correction when flown).
    A scaled mass or a weak motor belongs to the plant alone (``vehicle_for``)."""
    params = load_vehicle(mission.vehicle_path()).replace(ground_down_m=mission.ground_down_m)
    return compensate(params) if opts.compensated else params


def vehicle_for(mission: Mission, opts: FlyOptions) -> VehicleParams:
    """The plant's vehicle: the mission's with the run's variations (mass, motor thrust
    factors), which the controllers are not told (they get ``nominal_vehicle_for``)."""
    params = load_vehicle(mission.vehicle_path())
    params = params.replace(
        mass_kg=params.mass_kg * opts.mass_scale,
        motor_thrust_factor=tuple(float(f) for f in opts.motor_thrust_factor),
        ground_down_m=mission.ground_down_m,
    )
    return compensate(params) if opts.compensated else params


def compensate(params: VehicleParams) -> VehicleParams:
    """The plant's thrust curve corrected toward the flight experiment by the chapter 6 network
    (``fnn.compensation``), as the plant's 16-knot correction table."""
    from fnn.compensation import plant_correction

    values, speed_range, _ = plant_correction(params)
    return params.replace(thrust_correction_n=values, thrust_correction_range_rad_s=speed_range)


def link_for(mission: Mission, opts: FlyOptions) -> LinkProfile:
    profile = opts.link_profile or load_profile(opts.link or mission.link)
    if opts.latency_ms is not None:
        half = opts.latency_ms / 2.0
        profile = replace(profile, name=f"{profile.name}@{opts.latency_ms:g}ms",
                          uplink=replace(profile.uplink, latency_ms=half),
                          downlink=replace(profile.downlink, latency_ms=half))
    return profile


ONBOARD = ("auto", "pid", "fnn")


def _onboard_name(opts: FlyOptions) -> str:
    if opts.onboard != "auto":
        return opts.onboard
    return "fnn" if opts.controller in ("fnn", "fnn-static") else "pid"


def onboard_controller(name: str, model, params: VehicleParams,
                       controller_file: Path | None = None) -> OnboardController:
    """The vehicle's on-board loops (``OnboardController``): the cascaded PID, or the
    fuzzy-neural attitude controller (``fnn.flight.FnnOnboard``) injected into the SITL."""
    if name == "pid":
        from fnn.pid import OnboardPid

        return OnboardPid.for_model(model, params)
    if name == "fnn":
        from fnn.flight import FnnOnboard

        return FnnOnboard(model, params, weights_file=controller_file)
    raise BadInputError(f"--onboard: unknown on-board controller {name!r}; choose "
                        f"{' or '.join(ONBOARD)}")


CONTROLLERS = ("pid", "pid-tuned", "teacher", "fnn", "fnn-static")


def make_controller(name: str, model, params: VehicleParams, mode: str,
                    controller_file: Path | None = None) -> Controller:
    """The ground controller by name (the ``core.protocols.Controller`` Protocol)."""
    if name in ("pid", "pid-tuned"):
        from fnn.pid import DEFAULT_TUNED_PID_CONFIG, PidController, load_pid_config

        config = None
        if name == "pid-tuned":
            config = load_pid_config(DEFAULT_TUNED_PID_CONFIG)
        ctrl = PidController.for_model(model, params, mode, config)
        ctrl.name = name
        return ctrl
    if name == "teacher":
        from fnn.flight import make_teacher_controller

        return make_teacher_controller(model, params, mode)
    if name in ("fnn", "fnn-static"):
        try:
            from fnn.flight import make_fnn_controller
        except ImportError:
            raise BadInputError(f"--controller: {name!r} is not available in this build"
                                ) from None
        return make_fnn_controller(model, params, mode, adapt=name == "fnn",
                                   weights_file=controller_file)
    raise BadInputError(f"--controller: unknown controller {name!r}; choose "
                        f"{', '.join(CONTROLLERS)}")


class MissionWind:
    """The mission's wind as the simulation applies it.

    The scheduled part (steady vector and its events) counts time from the start of the first
    leg, which only the flight knows: until ``set_time_origin`` is called the steady vector
    alone blows.  Gusts arrive with the wind: they start at the first event (or at the origin
    when there is none).  The gust draws come from the mission's gust ``seed`` combined with
    the run's seed, so ``--seed`` varies the gust realisation too."""

    def __init__(self, cfg: dict, run_seed: int) -> None:
        from sitl_plant.wind import (
            ScheduledWind,
            gust_config_from_dict,
            make_gust,
            scheduled_config_from_dict,
        )

        sched_cfg = {k: v for k, v in cfg.items() if k != "gust"}
        self.scheduled = ScheduledWind(scheduled_config_from_dict(sched_cfg))
        self.scheduled.set_time_origin(math.inf)
        self.gust = None
        self._gust_delay_s = min((e["at_s"] for e in cfg.get("events", [])), default=0.0)
        self._gust_start_s = math.inf
        if cfg.get("gust") is not None:
            gcfg = gust_config_from_dict(cfg["gust"])
            gust_seed = gcfg.seed if gcfg.seed is not None else 0
            rng = np.random.default_rng(np.random.SeedSequence([int(gust_seed), int(run_seed)]))
            self.gust = make_gust(replace(gcfg, seed=None), rng)

    def set_time_origin(self, t_s: float) -> None:
        self.scheduled.set_time_origin(t_s)
        self._gust_start_s = t_s + self._gust_delay_s

    def velocity_ned_mps(self, t_s: float) -> np.ndarray:
        w = self.scheduled.velocity_ned_mps(t_s)
        if self.gust is not None and t_s >= self._gust_start_s:
            w = w + self.gust.velocity_ned_mps(t_s - self._gust_start_s)
        return w


def _wind_for(mission: Mission, seed: int, opts: FlyOptions) -> MissionWind:
    from sitl_plant.wind import wind_from_config

    cfg = mission.wind_config()
    if opts.extra_wind_ned_mps is not None:
        cfg = dict(cfg)
        cfg["steady_ned_mps"] = list(np.asarray(cfg.get("steady_ned_mps", [0, 0, 0]), float)
                                     + np.asarray(opts.extra_wind_ned_mps, float))
    wind_from_config(cfg, np.random.default_rng(0))  # validates every field, names the bad one
    return MissionWind(cfg, seed)


class _World:
    """The embedded SITL vehicles (one ``sitl_plant.fleet.Fleet``, physics batched) and one
    link emulator per vehicle, advanced event by event.  A vehicle's random streams (sensors,
    link, wind) come from the run seed and its sysid only (``vehicle_seeds``), so a vehicle
    flies the same whether alone or among others."""

    def __init__(self, entries: list[tuple[int, Mission, VehicleParams]], opts: FlyOptions,
                 profile: LinkProfile, clock: Clock) -> None:
        from sitl_plant.fleet import Fleet
        from sitl_plant.vehicle import Vehicle, VehicleConfig

        model = make_model(opts.plant, thesis_drag=True)
        self.model = model
        self.winds: list[MissionWind] = []
        vehicles, self.links = [], []
        for sysid, mission, params in entries:
            vehicle_seed, link_seed = vehicle_seeds(opts.seed, sysid)
            wind = _wind_for(mission, opts.seed, opts)
            self.winds.append(wind)
            onboard = onboard_controller(_onboard_name(opts), model, params,
                                         opts.controller_file)
            start = mission.start_ned_m
            config = VehicleConfig(model=opts.plant, system_id=sysid,
                                   sensor_noise=opts.sensor_noise,
                                   start_north_m=float(start[0]), start_east_m=float(start[1]))
            vehicles.append(Vehicle(params, onboard, config,
                                    rng=np.random.default_rng(vehicle_seed),
                                    wind_factory=lambda *args, w=wind: w))
            self.links.append(LinkEmulator.from_seed(profile,
                                                     int(link_seed.generate_state(1)[0])))
        self.fleet = Fleet(vehicles)
        self.vehicles = self.fleet.vehicles
        self.clock = clock

    # the single-vehicle view (``gcs fly`` without a swarm)
    @property
    def vehicle(self):
        return self.vehicles[0]

    @property
    def link(self) -> LinkEmulator:
        return self.links[0]

    @property
    def wind(self) -> MissionWind:
        return self.winds[0]

    def set_wind_origin(self, t_s: float, index: int = 0) -> None:
        self.winds[index].set_time_origin(t_s)

    def next_event_s(self, next_tick_s: float) -> float:
        nxt = min(self.fleet.next_tick_end_s, next_tick_s)  # the end of the next on-board tick
        for link in self.links:
            due = link.next_due_s()
            if due is not None and due < nxt:
                nxt = due
        return nxt

    def advance_to(self, t_s: float) -> list[list[bytes]]:
        """Run the vehicles to ``t_s``, exchange frames; return, per vehicle, the frames due
        at its ground station."""
        self.fleet.step_until(t_s)
        out = []
        for v, link in zip(self.vehicles, self.links, strict=True):
            for f in v.outgoing():
                link.downlink.submit(f, t_s)
            for f in link.uplink.pop_due(t_s):
                v.handle_frame(f)
            for f in v.outgoing():  # immediate replies (acks, param values)
                link.downlink.submit(f, t_s)
            out.append(link.downlink.pop_due(t_s))
        return out


def vehicle_seeds(run_seed: int, sysid: int) -> tuple[np.random.SeedSequence, ...]:
    """(vehicle, link) seed sequences of vehicle ``sysid`` in run ``run_seed``: independent of
    how many vehicles fly (the gusts come from the mission's gust seed and the run seed)."""
    return tuple(np.random.SeedSequence(int(run_seed), spawn_key=(int(sysid),)).spawn(2))


def _row(station: GroundStation, world: _World | None, t_s: float, index: int = 0) -> dict:
    row: dict = {"t_s": t_s, "phase": station.phase.name, "leg_index": station.leg_index}
    est = station.last_estimate
    if est is not None:
        row["estimate_position_ned_m"] = est.position_ned_m
        row["estimate_velocity_ned_mps"] = est.velocity_ned_mps
        row["estimate_euler_rad"] = est.euler_rad
    row["setpoint_position_ned_m"] = station.setpoint_position_ned_m
    row["setpoint_velocity_ned_mps"] = station.setpoint_velocity_ned_mps
    cmd = station.last_command
    if world is not None:
        v = world.vehicles[index]
        tr = v.truth()
        row["truth_position_ned_m"] = tr.position_ned_m
        row["truth_velocity_ned_mps"] = tr.velocity_ned_mps
        row["truth_euler_rad"] = tr.euler_rad
        row["truth_rates_frd_rad_s"] = tr.rates_frd_rad_s
        row["motor_speed_rad_s"] = tr.motor_speed_rad_s
        row["motor_voltage_v"] = v.volts
        row["wind_ned_mps"] = v.wind_ned_mps
        up, down = world.links[index].uplink, world.links[index].downlink
        row.update({"link_up_sent": up.sent, "link_up_delivered": up.delivered,
                    "link_down_sent": down.sent, "link_down_delivered": down.delivered,
                    "failsafe_active": int(v.failsafe)})
    elif est is not None:  # an external vehicle: what it reported is all there is
        row["truth_position_ned_m"] = est.position_ned_m
        row["truth_velocity_ned_mps"] = est.velocity_ned_mps
        row["truth_euler_rad"] = est.euler_rad
    if cmd is not None and not hasattr(cmd, "quaternion"):
        row["command_voltage_v"] = float(np.mean(cmd))
    return row


def _link_summary(link: LinkEmulator | None, now_s: float) -> dict:
    if link is None:
        return {}
    c = link.counters(now_s)
    out = {"profile": c["profile"]}
    for d in ("uplink", "downlink"):
        x = c[d]
        lat = x["latency_ms"]
        out[d] = {
            "sent": x["sent"], "delivered": x["delivered"],
            "dropped": x["dropped_loss"] + x["dropped_queue"] + x["dropped_outage"],
            "dropped_queue": x["dropped_queue"], "corrupted": x["corrupted"],
            "queued_peak": x["queued_peak"],
            "latency_p50_ms": lat["p50"], "latency_p99_ms": lat["p99"],
        }
    return out


def fly(opts: FlyOptions) -> FlightResult:
    """Fly ``opts.mission``; returns the metrics (the ``--json`` object) and the run directory."""
    _validate(opts)
    mission = load_mission(opts.mission)
    if opts.connect is not None:
        from gcs.fly_connect import fly_connected

        return fly_connected(mission, opts)
    out_dir = None
    if opts.write_records:
        out_dir = (Path(opts.out_dir) if opts.out_dir
                   else default_run_dir(mission.name, RealTimeClock().wall_time_s()))
    (craft,), _ = fly_embedded([(1, mission)], opts, [out_dir])
    return FlightResult(metrics=craft.metrics, out_dir=craft.out_dir, station=craft.station)


@dataclass
class Craft:
    """One vehicle's side of an embedded flight: its ground station and what it records."""

    index: int
    sysid: int
    mission: Mission
    params: VehicleParams
    controller: Controller
    station: GroundStation
    out_dir: Path | None
    tlog: TlogWriter | None
    records: RecordWriter | None
    rows: list[dict] = field(default_factory=list)
    end_s: float = 0.0
    #: what the flight's JSON reports, filled in when the craft's flight ends
    snapshot: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)


@dataclass
class LoopStats:
    """How the embedded loop kept time: per ground tick, the lag behind its deadline (s,
    ``clock.now()`` after every station's tick minus the tick's time; ~0 under lockstep)."""

    wall_time_s: float
    sim_time_s: float
    tick_lag_s: list[float]


def fly_embedded(entries: list[tuple[int, Mission]], opts: FlyOptions,
                 out_dirs: list[Path | None]) -> tuple[list[Craft], LoopStats]:
    """Fly ``(sysid, mission)`` pairs at once in one embedded world (one vehicle, link and
    ground station each); ``gcs fly`` is the one-vehicle case, ``gcs.fly_swarm`` the others."""
    _validate(opts)
    profile = link_for(entries[0][1], opts)
    model = make_model(opts.plant, thesis_drag=True)
    world_entries = [(sysid, mission, vehicle_for(mission, opts)) for sysid, mission in entries]
    controllers = [build_controller(opts, model, nominal_vehicle_for(mission, opts))
                   for _, mission, _ in world_entries]
    clock: Clock = SimClock() if opts.lockstep else RealTimeClock()
    world = _World(world_entries, opts, profile, clock)
    epoch = LOCKSTEP_EPOCH_S if opts.lockstep else RealTimeClock().wall_time_s()
    crafts = [_make_craft(i, sysid, mission, params, controller, opts, profile, clock, world,
                          epoch, out_dir)
              for i, ((sysid, mission, params), controller, out_dir)
              in enumerate(zip(world_entries, controllers, out_dirs, strict=True))]
    stats = _run_embedded(world, crafts, opts, clock)
    for craft in crafts:
        craft.metrics = _craft_metrics(craft, opts, profile, stats)
        _write_outputs(craft, opts, profile)
    return crafts, stats


def build_controller(opts: FlyOptions, model, nominal: VehicleParams) -> Controller:
    """The run's ground controller on the vehicle's nominal parameters."""
    if opts.controller_factory is not None:
        return opts.controller_factory(model, nominal, opts.mode)
    return make_controller(opts.controller, model, nominal, opts.mode, opts.controller_file)


def _make_craft(index: int, sysid: int, mission: Mission, params: VehicleParams, controller,
                opts: FlyOptions, profile: LinkProfile, clock: Clock, world: _World,
                epoch: float, out_dir: Path | None) -> Craft:
    uplink_delay = profile.uplink.latency_ms / 1000.0 if opts.predict else 0.0
    estimator = StateEstimator(EstimatorConfig(predict=opts.predict, uplink_delay_s=uplink_delay))
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    tlog = TlogWriter(out_dir / TLOG_NAME, lambda: epoch + clock.now()) if out_dir else None
    telemetry = opts.telemetry

    def on_in(frame: bytes, t: float) -> None:
        if tlog is not None:
            tlog.write(frame)

    def on_message(msg, frame: bytes, t: float) -> None:
        if telemetry is not None:
            telemetry.publish_message(msg)

    def on_phase(phase: Phase, t: float) -> None:
        if phase == Phase.LEG and station.first_leg_start_s == t:
            world.set_wind_origin(t, index)
        if telemetry is not None:
            telemetry.publish_mission(sysid, phase.name, leg_index=station.leg_index, t_s=t)

    # the station knows the nominal vehicle (``nominal_vehicle_for``), as its controller does
    station = GroundStation(mission, controller, nominal_vehicle_for(mission, opts),
                            StationConfig(mode=opts.mode, target_system=sysid),
                            estimator=estimator, on_frame_in=on_in,
                            on_frame_out=on_in, on_message=on_message, on_phase=on_phase)
    records = RecordWriter(out_dir, clock, flush_period_s=0.5) if out_dir else None
    return Craft(index, sysid, mission, params, controller, station, out_dir, tlog, records)


def _run_embedded(world: _World, crafts: list[Craft], opts: FlyOptions,
                  clock: Clock) -> LoopStats:
    """The event loop: vehicles, links and every ground station's 50 Hz tick."""
    telemetry = opts.telemetry
    wall0 = time.perf_counter()
    period = 1.0 / crafts[0].station.config.rate_hz
    next_tick = period
    stop_at = (max(c.mission.duration_s for c in crafts) if opts.stop_after_s is None
               else opts.stop_after_s)
    flying = list(crafts)
    lags: list[float] = []
    t = 0.0
    t0 = clock.now()  # real time: the flight's t = 0 is now, after the set-up
    try:
        for c in crafts:
            if c.records is not None:
                c.records.open()
        while flying and t < stop_at + 1e-9:
            t = world.next_event_s(next_tick)
            clock.sleep_until(t0 + t)
            per_vehicle = world.advance_to(t)
            for c in flying:
                frames = per_vehicle[c.index]
                if frames:
                    c.station.on_frames(frames, t)
            if t >= next_tick - 1e-12:
                for c in flying:
                    _ground_tick(c, world, t, telemetry, opts)
                next_tick += period
                lags.append(clock.now() - t0 - t)
                done = [c for c in flying if c.station.finished]
                for c in done:
                    _end_craft(c, world, t)
                flying = [c for c in flying if not c.station.finished]
        for c in flying:
            _end_craft(c, world, t)
    finally:
        for c in crafts:
            if c.tlog is not None:
                c.tlog.close()
            if c.records is not None:
                c.records.close(clean=True)
    return LoopStats(time.perf_counter() - wall0, t, lags)


def _ground_tick(c: Craft, world: _World, t: float, telemetry, opts: FlyOptions) -> None:
    link = world.links[c.index]
    for f in c.station.tick(t):
        link.uplink.submit(f, t)
    row = _row(c.station, world, t, c.index)
    c.rows.append(row)
    if c.records is not None:
        c.records.write_row(row)
    if telemetry is not None:
        _publish_state(telemetry, c.station, world, t, c.index, c.sysid)
    if opts.on_tick is not None:
        opts.on_tick(c.station, t)


def _end_craft(c: Craft, world: _World, t: float) -> None:
    """The craft's flight is over at ``t``: freeze what its metrics report about the world."""
    c.end_s = t
    v = world.vehicles[c.index]
    c.snapshot = {"link": _link_summary(world.links[c.index], t),
                  "vehicle_counters": {k: n for k, n in v.counters.items() if n}}


def _craft_metrics(c: Craft, opts: FlyOptions, profile: LinkProfile, stats: LoopStats) -> dict:
    station, sim_t, wall = c.station, c.end_s, stats.wall_time_s
    flog = _flight_log(c.rows, station, c.params)
    m = compute_metrics(flog, c.mission).to_dict()
    return {
        "mission": c.mission.name, "controller": opts.controller, "mode": opts.mode,
        "plant": opts.plant, "link_profile": profile.name, "seed": opts.seed,
        **m,
        "sim_time_s": round(sim_t, 6),
        "wall_time_s": wall,
        "realtime_factor": stats.sim_time_s / wall if wall > 0 else None,
        "control_rate_hz": station.ticks / sim_t if sim_t > 0 else 0.0,
        "failsafe_events": station.failsafe_events,
        **c.snapshot,
    }


def _write_outputs(c: Craft, opts: FlyOptions, profile: LinkProfile) -> None:
    metrics = c.metrics
    if c.out_dir is not None:
        run = RunInfo(mission=c.mission.name, controller=opts.controller, mode=opts.mode,
                      plant=opts.plant, link=profile.name, seed=opts.seed)
        write_metrics_json(c.out_dir, {k: v for k, v in metrics.items()
                                       if k not in WALL_CLOCK_FIELDS}, run=run)
        (c.out_dir / "timing.json").write_text(json.dumps(
            {k: metrics[k] for k in WALL_CLOCK_FIELDS}, indent=2))
        _plots(c.out_dir, _flight_log(c.rows, c.station, c.params), c.mission)
    if opts.save_adapted is not None and hasattr(c.controller, "save_adapted"):
        path = Path(opts.save_adapted)
        if c.index > 0:  # one file per vehicle of a swarm: name.sysidK.ext
            path = path.with_name(f"{path.stem}.sysid{c.sysid}{path.suffix}")
        c.controller.save_adapted(path)


def _publish_state(telemetry, station: GroundStation, world: _World, t: float,
                   index: int = 0, sysid: int = 1) -> None:
    est = station.last_estimate
    if est is not None:
        telemetry.publish_state(sysid, est, wind_ned_mps=world.vehicles[index].wind_ned_mps,
                                phase=station.phase.name)
    telemetry.publish_link(sysid, lambda: world.links[index].counters(t))


def _flight_log(rows: list[dict], station: GroundStation, params: VehicleParams) -> FlightLog:
    rows = [r for r in rows if "truth_position_ned_m" in r]
    n = len(rows)

    def stack(key, width):
        return np.array([r[key] for r in rows], float).reshape(n, width)

    pos = stack("truth_position_ned_m", 3)
    vel = stack("truth_velocity_ned_mps", 3)
    return FlightLog(
        t_s=np.array([r["t_s"] for r in rows], float),
        truth_position_ned_m=pos,
        truth_velocity_ned_mps=vel,
        truth_euler_rad=stack("truth_euler_rad", 3),
        phase=np.array([int(Phase[r["phase"]]) for r in rows], np.int64),
        leg_index=np.array([r["leg_index"] for r in rows], np.int64),
        first_leg_start_s=(station.first_leg_start_s
                           if station.first_leg_start_s is not None else math.nan),
        ground_impact_speed_mps=ground_contact_speed_mps(pos, vel, params.ground_down_m),
        wind_ned_mps=stack("wind_ned_mps", 3) if rows and "wind_ned_mps" in rows[0] else None,
        motor_speed_rad_s=(stack("motor_speed_rad_s", 4)
                           if rows and "motor_speed_rad_s" in rows[0] else None),
        reference_position_ned_m=(stack("setpoint_position_ned_m", 3) if rows and all(
            r.get("setpoint_position_ned_m") is not None for r in rows) else None),
    )


def _plots(out_dir: Path, flog: FlightLog, mission: Mission) -> None:
    """The chapter 8 plots, from the records on disk (they carry the set-points)."""
    from gcs.plots import plot_flight
    from gcs.records import read_timeseries

    plot_flight(read_timeseries(out_dir, mission.ground_down_m), mission, out_dir)
