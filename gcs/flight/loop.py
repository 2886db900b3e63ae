"""The flight loop: N ground stations (crafts) against one frame source.

This is the only flight loop of the project (RotorPy's ``simulate`` is the model): every
``gcs fly`` / ``fly-swarm`` variant (embedded lockstep, embedded real time, ``--connect``,
``--fleet-process``) builds a :class:`gcs.flight.sources.FrameSource` and its crafts and calls
:func:`run_loop`.  Per iteration::

    t = source.wait(next_tick)        # next event (on-board tick, frame due, ground tick)
    frames = source.exchange(t)       # what fell due at each station
    station.on_frames(frames, t)      # for every craft still flying
    if t is a ground tick:            # 50 Hz, next = start + k * period
        source.send(i, station.tick(t), t); record; publish; on_tick

The records go into a :class:`gcs.records.columns.FlightRecorder` per craft (columns in memory;
the CSV flushed every 0.5 s of a real-time clock, written once in lockstep); the telemetry
publisher only enqueues (``gcs.telemetry.publisher``).  A run ends with each craft's metrics
(:func:`craft_metrics`) and its run directory's files (:func:`write_outputs`).
"""

from __future__ import annotations

import gc
import logging
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from core.modes import ControlMode, Phase
from core.outputs import dumps as strict_dumps
from core.protocols import Controller
from core.vehicle import VehicleParams
from gcs.errors import VehicleControlledError
from gcs.flight.options import WALL_CLOCK_FIELDS, FlyOptions, PlotMode
from gcs.flight.sources import ConnectError, FrameSource, TruthSample
from gcs.ground.estimator import EstimatorConfig, StateEstimator
from gcs.ground.mission import Mission
from gcs.ground.station import GroundStation, StationConfig
from gcs.records.columns import FlightRecorder, RecordLayout
from gcs.records.metrics import compute_metrics
from gcs.records.rundir import TLOG_NAME, RunInfo, write_metrics_json
from links import mavlink as mv
from links.clock import RealTimeClock
from links.tlog import TlogWriter

log = logging.getLogger(__name__)

#: how often a real-time run's CSV reaches the disk (s of its clock): a killed run keeps the rest
REALTIME_FLUSH_PERIOD_S = 0.5

#: what every recorded row holds, then what a source with ground truth adds
GROUND_FIELDS = ("estimate_position_ned_m", "estimate_velocity_ned_mps", "estimate_euler_rad",
                 "setpoint_position_ned_m", "setpoint_velocity_ned_mps",
                 "truth_position_ned_m", "truth_velocity_ned_mps", "truth_euler_rad")
TRUTH_FIELDS = ("truth_rates_frd_rad_s", "motor_speed_rad_s", "motor_voltage_v", "wind_ned_mps",
                "link_up_sent", "link_up_delivered", "link_down_sent", "link_down_delivered",
                "failsafe_active")


def record_layout(has_truth: bool, mode: ControlMode) -> RecordLayout:
    """The columns of a craft's records: the estimate, set-points and truth (an external
    vehicle's reported state stands in for it), what only an embedded world knows, and the
    mean commanded voltage when the ground commands the motors."""
    fields = GROUND_FIELDS + (TRUTH_FIELDS if has_truth else ())
    if mode == ControlMode.OFFBOARD_MOTORS:
        fields += ("command_voltage_v",)
    return RecordLayout.of(fields)


@dataclass
class Craft:
    """One vehicle's ground side: its station, controller and what it records."""

    index: int
    sysid: int
    mission: Mission
    params: VehicleParams
    controller: Controller
    station: GroundStation
    out_dir: Path | None
    tlog: TlogWriter | None
    recorder: FlightRecorder
    end_s: float = 0.0
    #: what the flight's JSON reports of the world, frozen when the craft's flight ends
    snapshot: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)


@dataclass
class LoopStats:
    """How the loop kept time: per ground tick, the lag behind its deadline (s, the flight
    time after every station's tick minus the tick's time; 0 under lockstep)."""

    wall_time_s: float
    sim_time_s: float
    tick_lag_s: list[float]


def make_craft(index: int, sysid: int, mission: Mission, params: VehicleParams, controller,
               opts: FlyOptions, source: FrameSource, out_dir: Path | None) -> Craft:
    """A station for vehicle ``sysid`` with its estimator, tlog and recorder."""
    uplink_delay = source.uplink_delay_s if opts.predict else 0.0
    estimator = StateEstimator(EstimatorConfig(predict=opts.predict, uplink_delay_s=uplink_delay))
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    tlog = TlogWriter(out_dir / TLOG_NAME, source.wall_time_s) if out_dir else None
    telemetry = opts.telemetry

    def on_frame(frame: bytes, t: float) -> None:
        if tlog is not None:
            tlog.write(frame)

    def on_message(msg, frame: bytes, t: float) -> None:
        if telemetry is not None:
            telemetry.publish_message(msg)

    def on_phase(phase: Phase, t: float) -> None:
        if phase == Phase.LEG and station.first_leg_start_s == t:
            source.set_wind_origin(index, t)
        if telemetry is not None:
            telemetry.publish_mission(sysid, phase.name, leg_index=station.leg_index, t_s=t)

    codec = None
    if opts.signing_key is not None:  # MAVLink 2 signing with the vehicle's key
        from gcs.ground.station import GCS_COMPONENT_ID, GCS_SYSTEM_ID

        codec = mv.MavlinkCodec(GCS_SYSTEM_ID, GCS_COMPONENT_ID, opts.signing_key,
                                signing_time_s=RealTimeClock().wall_time_s)
    station = GroundStation(mission, controller, params,
                            StationConfig(mode=opts.mode, target_system=sysid), codec=codec,
                            estimator=estimator, on_frame_in=on_frame, on_frame_out=on_frame,
                            on_message=on_message, on_phase=on_phase)
    realtime = source.clock.is_realtime
    recorder = FlightRecorder(
        record_layout(source.has_truth, opts.mode), out_dir, clock=source.clock.now,
        flush_period_s=REALTIME_FLUSH_PERIOD_S if realtime else None,
        capacity=int(mission.duration_s * station.config.rate_hz) + 16)
    return Craft(index, sysid, mission, params, controller, station, out_dir, tlog, recorder)


def run_loop(source: FrameSource, crafts: Sequence[Craft], opts: FlyOptions) -> LoopStats:
    """Fly ``crafts`` against ``source`` until every station has finished (or the longest
    mission's ``duration_s``, or ``opts.stop_after_s``); see the module docstring."""
    telemetry = opts.telemetry
    period = 1.0 / crafts[0].station.config.rate_hz
    next_tick = period
    stop_at = (max(c.mission.duration_s for c in crafts) if opts.stop_after_s is None
               else opts.stop_after_s)
    flying = list(crafts)
    lags: list[float] = []
    t = 0.0
    clean = False
    wall0 = time.perf_counter()
    try:
        source.start()
        wall0 = time.perf_counter()
        for c in crafts:
            c.recorder.open()
        # the heap of the set-up (modules, numba, configs, the world) out of the cyclic
        # collector's way while flying: a full collection took ~80 ms per flight; unfrozen
        # after the flight, so an in-process caller's garbage is collected as before
        gc.freeze()
        stop_s = stop_at + 1e-9
        wait, exchange = source.wait, source.exchange  # looked up once, not per event
        while flying and t < stop_s:
            t = wait(next_tick)
            inbound = exchange(t)
            for c in flying:
                frames = inbound[c.index]
                if frames:
                    c.station.on_frames(frames, t)
                if c.station.control_denied is not None:
                    raise VehicleControlledError(c.station.control_denied)
            if t >= next_tick - 1e-12:
                for c in flying:
                    source.send(c.index, c.station.tick(t), t)
                    sample = record_tick(c, source, t)
                    if telemetry is not None:
                        publish_tick(telemetry, c, source, sample, t)
                    if opts.on_tick is not None:
                        opts.on_tick(c.station, t)
                lags.append(source.now() - next_tick)
                next_tick += period
                timeout = source.connect_timeout_s
                if timeout is not None and t > timeout:
                    silent = [c for c in flying if not c.station.heartbeat_seen]
                    if silent:
                        raise ConnectError(
                            f"--connect: no HEARTBEAT from "
                            f"{', '.join(source.vehicle_name(c.index) for c in silent)} "
                            f"within {timeout:g} s")
                for c in flying:
                    if c.station.finished:
                        end_craft(c, source, t)
                flying = [c for c in flying if not c.station.finished]
        for c in flying:
            end_craft(c, source, t)
        clean = True
    finally:
        for c in crafts:
            if c.tlog is not None:
                c.tlog.close()
            c.recorder.close(clean=clean)
        gc.unfreeze()
    return LoopStats(time.perf_counter() - wall0, t, lags)


def record_tick(c: Craft, source: FrameSource, t: float) -> TruthSample | None:
    """Append craft ``c``'s row for the tick at ``t``; returns the world's truth (if any)."""
    st = c.station
    est = st.last_estimate
    sample = source.truth_sample(c.index) if source.has_truth else None
    if sample is None and est is None:
        return None  # an external vehicle that has not reported yet: nothing to record
    rec = c.recorder
    sl = rec.layout.slices
    row = rec.new_row()
    row[0] = t
    row[1] = int(st.phase)
    row[2] = st.leg_index
    if est is not None:
        row[sl["estimate_position_ned_m"]] = est.position_ned_m
        row[sl["estimate_velocity_ned_mps"]] = est.velocity_ned_mps
        row[sl["estimate_euler_rad"]] = est.euler_rad
    row[sl["setpoint_position_ned_m"]] = st.setpoint_position_ned_m
    row[sl["setpoint_velocity_ned_mps"]] = st.setpoint_velocity_ned_mps
    if sample is not None:
        tr = sample.truth
        row[sl["truth_position_ned_m"]] = tr.position_ned_m
        row[sl["truth_velocity_ned_mps"]] = tr.velocity_ned_mps
        row[sl["truth_euler_rad"]] = tr.euler_rad
        row[sl["truth_rates_frd_rad_s"]] = tr.rates_frd_rad_s
        row[sl["motor_speed_rad_s"]] = tr.motor_speed_rad_s
        row[sl["motor_voltage_v"]] = sample.motor_voltage_v
        row[sl["wind_ned_mps"]] = sample.wind_ned_mps
        row[sl["link_up_sent"].start:sl["failsafe_active"].stop] = (*sample.link,
                                                                   int(sample.failsafe))
    else:  # an external vehicle: what it reported is all there is
        row[sl["truth_position_ned_m"]] = est.position_ned_m
        row[sl["truth_velocity_ned_mps"]] = est.velocity_ned_mps
        row[sl["truth_euler_rad"]] = est.euler_rad
    if "command_voltage_v" in sl:
        cmd = st.last_command
        if cmd is not None and not hasattr(cmd, "quaternion"):
            row[sl["command_voltage_v"].start] = mean_volts(cmd)
    rec.row_done()
    return sample


def mean_volts(command) -> float:
    """``float(np.mean(command))``, bit for bit: four voltages summed in order onto 0.0 (numpy
    sums fewer than eight values one after the other from its identity: an all -0.0 command
    means 0.0), then / 4, ~10x cheaper; numpy's for any other length
    (tests/test_record_row.py)."""
    if isinstance(command, np.ndarray) and command.shape == (4,):
        a, b, c, d = command.tolist()
        return (0.0 + a + b + c + d) / 4
    return float(np.mean(command))


def publish_tick(telemetry, c: Craft, source: FrameSource, sample: TruthSample | None,
                 t: float) -> None:
    """The station's estimate and (at the publisher's rate) the link counters."""
    est = c.station.last_estimate
    if est is not None:
        telemetry.publish_state(c.sysid, est,
                                wind_ned_mps=sample.wind_ned_mps if sample is not None else None,
                                phase=c.station.phase.name)
    telemetry.publish_link(c.sysid, lambda: source.link_counters(c.index, t))


def end_craft(c: Craft, source: FrameSource, t: float) -> None:
    """The craft's flight is over at ``t``: freeze what its metrics report about the world."""
    c.end_s = t
    c.snapshot = source.end_snapshot(c.index, t)


def craft_metrics(c: Craft, opts: FlyOptions, source: FrameSource, stats: LoopStats) -> dict:
    """The ``--json`` object of one craft."""
    station, sim_t, wall = c.station, c.end_s, stats.wall_time_s
    flog = c.recorder.flight_log(station.first_leg_start_s, c.params.ground_down_m)
    desc = source.description
    out = {
        "mission": c.mission.name, "controller": str(opts.controller), "mode": str(opts.mode),
        "plant": desc["plant"], "link_profile": desc["link_profile"], "seed": opts.seed,
        **compute_metrics(flog, c.mission).to_dict(),
        "sim_time_s": round(sim_t, 6),
        "wall_time_s": wall,
        "realtime_factor": stats.sim_time_s / wall if wall > 0 else None,
        "control_rate_hz": station.ticks / sim_t if sim_t > 0 else 0.0,
        "failsafe_events": station.failsafe_events,
        **c.snapshot,
    }
    if "metrics_source" in desc:
        out["metrics_source"] = desc["metrics_source"]
    return out


def write_outputs(c: Craft, opts: FlyOptions, source: FrameSource) -> None:
    """``metrics.json``, ``timing.json`` and the plots into the craft's run directory; the
    adapted FNN weights to ``opts.save_adapted``."""
    metrics = c.metrics
    if c.out_dir is not None:
        desc = source.description
        run = RunInfo(mission=c.mission.name, controller=str(opts.controller),
                      mode=str(opts.mode), plant=desc["plant"], link=desc["link_profile"],
                      seed=opts.seed)
        write_metrics_json(c.out_dir, {k: v for k, v in metrics.items()
                                       if k not in WALL_CLOCK_FIELDS}, run=run)
        (c.out_dir / "timing.json").write_text(strict_dumps(
            {k: metrics[k] for k in WALL_CLOCK_FIELDS}, indent=2))
        draw_plots(c, opts.plots)
    if opts.save_adapted is not None and hasattr(c.controller, "save_adapted"):
        path = Path(opts.save_adapted)
        if c.index > 0:  # one file per vehicle of a swarm: name.sysidK.ext
            path = path.with_name(f"{path.stem}.sysid{c.sysid}{path.suffix}")
        c.controller.save_adapted(path)


def draw_plots(c: Craft, mode: PlotMode) -> None:
    """The chapter 8 plots of the craft's run directory (see ``PlotMode``)."""
    if c.out_dir is None or mode == PlotMode.NONE:
        return
    if mode == PlotMode.BACKGROUND:
        # the child reads the records back; the mission goes on its stdin (a swarm's
        # vehicles fly shifted copies that exist in no file)
        proc = subprocess.Popen(
            [sys.executable, "-m", "gcs.records.plot_run", str(Path(c.out_dir).resolve())],
            stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            start_new_session=True)
        try:
            proc.stdin.write(c.mission.model_dump_json().encode())
        finally:
            proc.stdin.close()
        return
    from gcs.records.plots import plot_flight
    from gcs.records.rundir import log_from_columns

    flight = log_from_columns(c.recorder.column_dict(), c.mission.ground_down_m,
                              str(c.out_dir))
    plot_flight(flight, c.mission, c.out_dir)
