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
    if opts.latency_ms is not None and not (0 <= opts.latency_ms <= 5000):
        raise BadInputError(f"latency_ms must be within 0..5000, got {opts.latency_ms}")


def vehicle_for(mission: Mission, opts: FlyOptions) -> VehicleParams:
    """The mission's vehicle with the run's variations (mass, motor thrust factors)."""
    params = load_vehicle(mission.vehicle_path())
    return params.replace(
        mass_kg=params.mass_kg * opts.mass_scale,
        motor_thrust_factor=tuple(float(f) for f in opts.motor_thrust_factor),
        ground_down_m=mission.ground_down_m,
    )


def link_for(mission: Mission, opts: FlyOptions) -> LinkProfile:
    profile = load_profile(opts.link or mission.link)
    if opts.latency_ms is not None:
        half = opts.latency_ms / 2.0
        profile = replace(profile, name=f"{profile.name}@{opts.latency_ms:g}ms",
                          uplink=replace(profile.uplink, latency_ms=half),
                          downlink=replace(profile.downlink, latency_ms=half))
    return profile


def make_controller(name: str, model, params: VehicleParams, mode: str,
                    controller_file: Path | None = None):
    """The ground controller by name (the ``Controller`` Protocol of ``fnn.controller``)."""
    if name == "pid":
        from fnn.pid import PidController

        return PidController.for_model(model, params, mode)
    if name in ("fnn", "fnn-static"):
        try:
            from fnn.flight import make_fnn_controller
        except ImportError:
            raise BadInputError(f"--controller: {name!r} is not available in this build"
                                ) from None
        return make_fnn_controller(model, params, mode, adapt=name == "fnn",
                                   weights_file=controller_file)
    raise BadInputError(f"--controller: unknown controller {name!r}; choose pid, fnn or "
                        "fnn-static")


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
    """The embedded SITL vehicle and the link, advanced event by event."""

    def __init__(self, mission: Mission, opts: FlyOptions, params: VehicleParams,
                 profile: LinkProfile, clock: Clock) -> None:
        from fnn.pid import OnboardPid
        from sitl_plant.vehicle import Vehicle, VehicleConfig

        seeds = np.random.SeedSequence(opts.seed).spawn(3)
        self.wind = _wind_for(mission, opts.seed, opts)
        model = make_model(opts.plant, thesis_drag=True)
        self.model = model
        onboard = OnboardPid.for_model(model, params)
        config = VehicleConfig(model=opts.plant, **_noise_config(opts.sensor_noise))
        self.vehicle = Vehicle(params, onboard, config, rng=np.random.default_rng(seeds[0]),
                               wind_factory=lambda *args: self.wind)
        self.link = LinkEmulator.from_seed(profile, int(seeds[1].generate_state(1)[0]))
        self.clock = clock

    def set_wind_origin(self, t_s: float) -> None:
        if hasattr(self.wind, "set_time_origin"):
            self.wind.set_time_origin(t_s)

    def next_event_s(self, next_tick_s: float) -> float:
        v = self.vehicle
        nxt = (v._ticks + 1) * v.tick_s  # the end of the next on-board tick
        due = self.link.next_due_s()
        return min(nxt, next_tick_s, due if due is not None else math.inf)

    def advance_to(self, t_s: float) -> list[bytes]:
        """Run the vehicle to ``t_s``, exchange frames; return frames due at the ground."""
        v = self.vehicle
        v.step_until(t_s)
        for f in v.outgoing():
            self.link.downlink.submit(f, t_s)
        for f in self.link.uplink.pop_due(t_s):
            v.handle_frame(f)
        for f in v.outgoing():  # immediate replies (acks, param values)
            self.link.downlink.submit(f, t_s)
        return self.link.downlink.pop_due(t_s)


def _noise_config(on: bool) -> dict:
    return {"gyro_noise_rad_s": 0.003, "accel_noise_mps2": 0.02} if on else {}


def _row(station: GroundStation, world: _World | None, t_s: float) -> dict:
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
        v = world.vehicle
        tr = v.truth()
        row["truth_position_ned_m"] = tr.position_ned_m
        row["truth_velocity_ned_mps"] = tr.velocity_ned_mps
        row["truth_euler_rad"] = tr.euler_rad
        row["truth_rates_frd_rad_s"] = tr.rates_frd_rad_s
        row["motor_speed_rad_s"] = tr.motor_speed_rad_s
        row["motor_voltage_v"] = v.volts
        row["wind_ned_mps"] = v.wind_ned_mps
        up, down = world.link.uplink, world.link.downlink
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
    params = vehicle_for(mission, opts)
    profile = link_for(mission, opts)
    clock: Clock = SimClock() if opts.lockstep else RealTimeClock()
    model = make_model(opts.plant, thesis_drag=True)
    controller = make_controller(opts.controller, model, params, opts.mode, opts.controller_file)
    world = _World(mission, opts, params, profile, clock)
    uplink_delay = profile.uplink.latency_ms / 1000.0 if opts.predict else 0.0
    estimator = StateEstimator(EstimatorConfig(predict=opts.predict, uplink_delay_s=uplink_delay))
    out_dir = None
    if opts.write_records:
        out_dir = (Path(opts.out_dir) if opts.out_dir
                   else default_run_dir(mission.name, RealTimeClock().wall_time_s()))
        out_dir.mkdir(parents=True, exist_ok=True)
    epoch = LOCKSTEP_EPOCH_S if opts.lockstep else RealTimeClock().wall_time_s()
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
            world.set_wind_origin(t)
        if telemetry is not None:
            telemetry.publish_mission(1, phase.name, leg_index=station.leg_index, t_s=t)

    station = GroundStation(mission, controller, params, StationConfig(mode=opts.mode),
                            estimator=estimator, on_frame_in=on_in,
                            on_frame_out=on_in, on_message=on_message, on_phase=on_phase)
    rows: list[dict] = []
    records = RecordWriter(out_dir, clock, flush_period_s=0.5) if out_dir else None
    wall0 = time.perf_counter()
    period = 1.0 / station.config.rate_hz
    next_tick = period
    stop_at = mission.duration_s if opts.stop_after_s is None else opts.stop_after_s
    try:
        if records is not None:
            records.open()
        t = 0.0
        while not station.finished and t < stop_at + 1e-9:
            t = world.next_event_s(next_tick)
            clock.sleep_until(t)
            frames = world.advance_to(t)
            if frames:
                station.on_frames(frames, t)
            if t >= next_tick - 1e-12:
                for f in station.tick(t):
                    world.link.uplink.submit(f, t)
                next_tick += period
                row = _row(station, world, t)
                rows.append(row)
                if records is not None:
                    records.write_row(row)
                if telemetry is not None:
                    _publish_state(telemetry, station, world, t)
                if opts.on_tick is not None:
                    opts.on_tick(station, t)
    finally:
        if tlog is not None:
            tlog.close()
        if records is not None:
            records.close(clean=True)
    wall = time.perf_counter() - wall0
    sim_t = t
    flog = _flight_log(rows, station, params)
    m = compute_metrics(flog, mission).to_dict()
    metrics = {
        "mission": mission.name, "controller": opts.controller, "mode": opts.mode,
        "plant": opts.plant, "link_profile": profile.name, "seed": opts.seed,
        **m,
        "sim_time_s": round(sim_t, 6),
        "wall_time_s": wall,
        "realtime_factor": sim_t / wall if wall > 0 else None,
        "control_rate_hz": station.ticks / sim_t if sim_t > 0 else 0.0,
        "failsafe_events": station.failsafe_events,
        "link": _link_summary(world.link, t),
        "vehicle_counters": {k: v for k, v in world.vehicle.counters.items() if v},
    }
    if out_dir is not None:
        run = RunInfo(mission=mission.name, controller=opts.controller, mode=opts.mode,
                      plant=opts.plant, link=profile.name, seed=opts.seed)
        write_metrics_json(out_dir, {k: v for k, v in metrics.items()
                                     if k not in WALL_CLOCK_FIELDS}, run=run)
        (out_dir / "timing.json").write_text(json.dumps(
            {k: metrics[k] for k in WALL_CLOCK_FIELDS}, indent=2))
        _plots(out_dir, flog, mission)
    if opts.save_adapted is not None and hasattr(controller, "save_adapted"):
        controller.save_adapted(opts.save_adapted)
    return FlightResult(metrics=metrics, out_dir=out_dir, station=station)


def _publish_state(telemetry, station: GroundStation, world: _World, t: float) -> None:
    est = station.last_estimate
    if est is not None:
        telemetry.publish_state(1, est, wind_ned_mps=world.vehicle.wind_ned_mps,
                                phase=station.phase.name)
    telemetry.publish_link(1, lambda: world.link.counters(t))  # built only when due (1 Hz)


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
    )


def _plots(out_dir: Path, flog: FlightLog, mission: Mission) -> None:
    """The chapter 8 plots, from the records on disk (they carry the set-points)."""
    from gcs.plots import plot_flight
    from gcs.records import read_timeseries

    plot_flight(read_timeseries(out_dir, mission.ground_down_m), mission, out_dir)
