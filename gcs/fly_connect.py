"""``gcs fly --connect URL``: fly an external vehicle (a ``gcs sitl`` process, or anything that
speaks MAVLink) over a real transport, in real time.

The loop waits on the transport's socket until the next 50 Hz deadline (next = start + k *
period, never ``sleep(period)``), feeds what arrived to the ground station and sends what it
returns.  No ground truth exists here: the records' "truth" columns and the metrics come from
what the vehicle reported (LOCAL_POSITION_NED, ATTITUDE).
"""

from __future__ import annotations

import json
import select
import time
from pathlib import Path

from gcs.errors import GcsError
from gcs.estimator import EstimatorConfig, StateEstimator
from gcs.metrics import compute_metrics
from gcs.mission import Mission
from gcs.records import TLOG_NAME, RecordWriter, RunInfo, default_run_dir, write_metrics_json
from gcs.station import GroundStation, StationConfig
from links.clock import RealTimeClock
from links.tlog import TlogWriter
from links.transport import open_transport
from sitl_plant.plant import make_model

CONNECT_TIMEOUT_S = 15.0


class ConnectError(GcsError):
    """The external vehicle did not answer."""


def fly_connected(mission: Mission, opts):
    from gcs.fly import (
        WALL_CLOCK_FIELDS,
        FlightResult,
        _flight_log,
        _plots,
        _row,
        make_controller,
        nominal_vehicle_for,
    )

    params = nominal_vehicle_for(mission, opts)  # what the ground knows of it
    model = make_model(opts.plant, thesis_drag=True)
    controller = make_controller(opts.controller, model, params, opts.mode, opts.controller_file)
    clock = RealTimeClock()
    estimator = StateEstimator(EstimatorConfig(predict=opts.predict))
    out_dir = None
    if opts.write_records:
        out_dir = (Path(opts.out_dir) if opts.out_dir
                   else default_run_dir(mission.name, clock.wall_time_s()))
        out_dir.mkdir(parents=True, exist_ok=True)
    tlog = TlogWriter(out_dir / TLOG_NAME, clock.wall_time_s) if out_dir else None
    telemetry = opts.telemetry

    def on_frame(frame: bytes, t: float) -> None:
        if tlog is not None:
            tlog.write(frame)

    def on_message(msg, frame, t):
        if telemetry is not None:
            telemetry.publish_message(msg)

    station = GroundStation(mission, controller, params, StationConfig(mode=opts.mode),
                            estimator=estimator, on_frame_in=on_frame, on_frame_out=on_frame,
                            on_message=on_message)
    rows: list[dict] = []
    records = RecordWriter(out_dir, clock, flush_period_s=0.5) if out_dir else None
    period = 1.0 / station.config.rate_hz
    transport = open_transport(opts.connect)
    wall0 = time.perf_counter()
    try:
        if records is not None:
            records.open()
        start = clock.now()
        k = 1
        while not station.finished:
            deadline = start + k * period
            fd = transport.fileno()
            while True:
                wait = deadline - clock.now()
                if wait <= 0:
                    break
                if fd is not None:
                    ready, _, _ = select.select([fd], [], [], wait)
                    if ready:
                        station.on_frames(transport.receive(), clock.now() - start)
                else:
                    clock.sleep_until(deadline)
            station.on_frames(transport.receive(), clock.now() - start)
            t = clock.now() - start
            if not station.heartbeat_seen and t > CONNECT_TIMEOUT_S:
                raise ConnectError(f"--connect: no HEARTBEAT from {opts.connect} within "
                                   f"{CONNECT_TIMEOUT_S:g} s")
            for f in station.tick(t):
                transport.send(f)
            row = _row(station, None, t)
            if "truth_position_ned_m" in row:
                rows.append(row)
                if records is not None:
                    records.write_row(row)
            if opts.on_tick is not None:
                opts.on_tick(station, t)
            k += 1
    finally:
        transport.close()
        if tlog is not None:
            tlog.close()
        if records is not None:
            records.close(clean=True)
    wall = time.perf_counter() - wall0
    flog = _flight_log(rows, station, params)
    metrics = {
        "mission": mission.name, "controller": opts.controller, "mode": opts.mode,
        "plant": "external", "link_profile": opts.connect, "seed": opts.seed,
        **compute_metrics(flog, mission).to_dict(),
        "sim_time_s": wall, "wall_time_s": wall, "realtime_factor": 1.0,
        "control_rate_hz": station.ticks / wall if wall > 0 else 0.0,
        "failsafe_events": station.failsafe_events, "link": {},
        "metrics_source": "telemetry",
    }
    if out_dir is not None:
        run = RunInfo(mission=mission.name, controller=opts.controller, mode=opts.mode,
                      plant="external", link=str(opts.connect), seed=opts.seed)
        write_metrics_json(out_dir, {k: v for k, v in metrics.items()
                                     if k not in WALL_CLOCK_FIELDS}, run=run)
        (out_dir / "timing.json").write_text(json.dumps(
            {k: metrics[k] for k in WALL_CLOCK_FIELDS}, indent=2))
        _plots(out_dir, flog, mission)
    return FlightResult(metrics=metrics, out_dir=out_dir, station=station)
