"""``gcs monitor --rerun spawn|serve|save:FILE``: what zenoh carries, as a live Rerun view.

Subscribes to ``fnn-gcs/*/state``, ``fnn-gcs/*/link``, ``fnn-gcs/*/mission`` and
``mavlink/*/*/ACTUATOR_OUTPUT_STATUS`` (docs/TELEMETRY.md) of every vehicle on the session, so
a swarm shows N vehicles, and logs them with :class:`gcs.viz.rerun_log.RerunLogger`: the pose,
the path, the wind, attitude, speed, motor voltages and speeds, link latency and loss, phases.
The flight code is unchanged: this is a zenoh subscriber like ``gcs monitor``.

Times: a state's ``sim_time`` is its ``t_s`` (the ground station's flight clock); link, mission
and actuator samples are placed at their vehicle's latest state time (their own ``t_s`` is on
the publisher's wall clock).  ``wall_time`` is when the sample arrived here.

zenoh callbacks only stamp the sample and queue it (bounded, drop-oldest); the main thread
decodes and logs.
"""

from __future__ import annotations

import json
import logging
import math
import sys
from collections.abc import Mapping
from typing import Any

from gcs.telemetry.publisher import DropOldestQueue
from gcs.viz.rerun_log import RerunLogger, RerunSpec, actuator_values, open_recording
from links.clock import RealTimeClock
from links.zenoh_session import ZenohOptions, open_session

log = logging.getLogger(__name__)

BRIDGE_KEYS = ("fnn-gcs/*/state", "fnn-gcs/*/link", "fnn-gcs/*/mission",
               "mavlink/*/*/ACTUATOR_OUTPUT_STATUS")


class BridgeModel:
    """zenoh samples → :class:`RerunLogger` calls (pure of zenoh: fed key, payload, time)."""

    def __init__(self, logger: RerunLogger) -> None:
        self.logger = logger
        self.samples = 0
        self.vehicles: set[int] = set()

    def handle(self, key: str, payload: Any, wall_s: float) -> None:
        self.samples += 1
        parts = key.split("/")
        lg = self.logger
        if parts[0] == "fnn-gcs" and len(parts) == 3 and parts[1].isdigit():
            sysid = int(parts[1])
            if not isinstance(payload, Mapping):
                return
            if parts[2] == "state":
                t = payload.get("t_s")
                euler = payload.get("euler_deg")
                if not isinstance(t, int | float) or not isinstance(euler, list):
                    return
                self.vehicles.add(sysid)
                lg.log_state(sysid, float(t), payload.get("position_ned_m"),
                             [math.radians(float(x)) for x in euler if x is not None],
                             payload.get("velocity_ned_mps"), payload.get("wind_ned_mps"))
            elif parts[2] == "link":
                lg.log_link(sysid, lg.last_t(sysid), payload)
            elif parts[2] == "mission":
                text = f"phase {payload.get('phase')}"
                if isinstance(payload.get("progress"), int | float):
                    text += f" {100 * payload['progress']:.0f}%"
                lg.log_event(sysid, lg.last_t(sysid), text)
        elif parts[0] == "mavlink" and len(parts) == 4 and parts[3] == "ACTUATOR_OUTPUT_STATUS":
            act = actuator_values(payload) if isinstance(payload, Mapping) else None
            if act is not None:
                sysid, values = act
                lg.log_actuators(sysid, lg.last_t(sysid), values[:4], values[4:8])


def run_bridge(options: ZenohOptions, spec: RerunSpec, *, count: int | None = None,
               timeout_s: float | None = None, queue_size: int = 65536,
               mission=None) -> BridgeModel:
    """Bridge until SIGTERM / Ctrl-C, ``count`` samples or ``timeout_s``; returns the model."""
    from gcs.telemetry.monitor import stop_on_sigterm

    clock = RealTimeClock()
    queue = DropOldestQueue(queue_size)
    logger = RerunLogger(open_recording(spec, mission=mission), clock.wall_time_s)
    if mission is not None:
        logger.log_mission(mission)
    model = BridgeModel(logger)

    def on_sample(sample) -> None:
        queue.put((str(sample.key_expr), sample.payload.to_bytes(), clock.wall_time_s()))

    deadline = None if timeout_s is None else clock.now() + timeout_s
    with stop_on_sigterm() as stop, open_session(options) as session:
        subs = [session.declare_subscriber(k, on_sample) for k in BRIDGE_KEYS]
        print(f"gcs monitor: bridging zenoh to Rerun ({spec.kind})", file=sys.stderr, flush=True)
        try:
            while not stop.is_set() and (count is None or model.samples < count):
                if deadline is not None and clock.now() >= deadline:
                    break
                queue.wait(0.25)
                for key, raw, wall_s in queue.drain():
                    try:
                        payload = json.loads(raw)
                    except ValueError:
                        continue
                    model.handle(key, payload, wall_s)
                    if count is not None and model.samples >= count:
                        break
        except KeyboardInterrupt:
            pass
        finally:
            for s in subs:
                s.undeclare()
            logger.close()
    if queue.dropped:
        print(f"gcs monitor: {queue.dropped} samples dropped (Rerun too slow)", file=sys.stderr)
    return model


def monitor_rerun(options: ZenohOptions, rerun: str, *, count: int | None = None,
                  timeout_s: float | None = None) -> None:
    """``gcs monitor --rerun SPEC`` (the hook in gcs/cmd_monitor.py)."""
    from gcs.viz.rerun_log import web_viewer_url

    spec = RerunSpec.parse(rerun)
    if spec.kind == "serve":
        print(f"gcs monitor: Rerun web viewer at {web_viewer_url(spec)}", file=sys.stderr,
              flush=True)
    model = run_bridge(options, spec, count=count, timeout_s=timeout_s)
    print(f"gcs monitor: {model.samples} samples, vehicles {sorted(model.vehicles)}",
          file=sys.stderr)
