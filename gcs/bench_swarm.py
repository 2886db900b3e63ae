"""``gcs bench swarm``: how many vehicles the embedded swarm flies in real time on this machine.

For a vehicle count N, ``gcs.fly_swarm.fly_swarm`` runs N vehicles (the short-hop mission,
3 m apart) on the wall clock (``RealTimeClock``: the one place a flight uses it) for
``seconds``, publishing every vehicle's telemetry on zenoh (one ``TelemetryPublisher``) to an
in-process monitor session on loopback.  N "holds" when the 99th percentile of the ground
tick's lag behind its deadline (after all N stations' 50 Hz ticks) stays under one period
(20 ms) and the loop's simulated time kept up with the wall (>= 98 %).  N is searched by
doubling, then bisection between the last N that held and the first that did not.

Reported at the largest N that held: CPU use (``time.process_time`` over wall, all threads;
1.0 = one core), the tick lag p50/p99, and the zenoh publish-to-monitor latency p50/p99 of the
``fnn-gcs/{sysid}/state`` samples (publish time: ``perf_counter`` when the station's tick
queued the state; receive time: ``perf_counter`` in the subscriber's callback).  Benchmarks may
use ``perf_counter``; nothing here is a test.
"""

from __future__ import annotations

import gc
import json
import os
import threading
import time
from pathlib import Path

import numpy as np

from gcs.fly import FlyOptions
from gcs.fly_swarm import fly_swarm, swarm_from_mission
from gcs.mission import load_mission
from gcs.telemetry import TelemetryPublisher, wait_for_subscriber
from links.zenoh_session import Role, ZenohOptions, free_loopback_endpoint, open_session

MISSION = Path(__file__).resolve().parent.parent / "tests" / "data" / "short-hop.yaml"
PERIOD_S = 0.02


def run_once(n: int, seconds: float = 4.0, mission: str | Path = MISSION) -> dict:
    """Fly ``n`` vehicles in real time for ``seconds``; the figures of that run."""
    entries = swarm_from_mission(load_mission(mission), n, 3.0)
    endpoint = free_loopback_endpoint()
    published: dict[tuple[int, float], float] = {}
    latencies: list[float] = []
    seen: set[int] = set()
    lock = threading.Lock()

    def on_state(sample) -> None:
        t_recv = time.perf_counter()
        try:
            sysid = int(str(sample.key_expr).split("/")[1])
            t_s = json.loads(sample.payload.to_bytes())["t_s"]
        except (ValueError, KeyError, IndexError):
            return
        with lock:
            seen.add(sysid)
            t_pub = published.pop((sysid, round(float(t_s), 6)), None)
            if t_pub is not None:
                latencies.append(t_recv - t_pub)

    def on_tick(station, t_s: float) -> None:
        est = station.last_estimate
        if est is not None:
            with lock:
                published[(station.config.target_system, round(float(est.t_s), 6))] = (
                    time.perf_counter())

    pub_opts = ZenohOptions(role=Role.PUBLISHER, listen=(endpoint,))
    mon_opts = ZenohOptions(role=Role.MONITOR, connect=(endpoint,))
    with TelemetryPublisher(options=pub_opts) as telemetry, open_session(mon_opts) as session:
        sub = session.declare_subscriber("fnn-gcs/*/state", on_state)
        try:
            wait_for_subscriber(telemetry.session, "fnn-gcs/1/state", timeout_s=5.0)
            opts = FlyOptions(mission=str(mission), lockstep=False, write_records=False,
                              stop_after_s=seconds, telemetry=telemetry, on_tick=on_tick)
            gc.collect()
            gc.freeze()  # the set-up's objects out of the collector's way (long gen-2 pauses)
            cpu0, wall0 = time.process_time(), time.perf_counter()
            try:
                result = fly_swarm(entries, opts)
            finally:
                cpu, wall = time.process_time() - cpu0, time.perf_counter() - wall0
                gc.unfreeze()
            telemetry.flush(2.0)
            time.sleep(0.05)  # the last samples in flight (a benchmark may sleep)
        finally:
            sub.undeclare()
    stats = result.stats
    lag = np.asarray(stats.tick_lag_s[25:] or [0.0])  # after the first 0.5 s (start-up)
    lat = np.asarray(latencies) if latencies else np.asarray([np.nan])
    kept_up = stats.sim_time_s / stats.wall_time_s if stats.wall_time_s > 0 else 0.0
    holds = bool(np.percentile(lag, 99) < PERIOD_S and kept_up >= 0.98)
    return {
        "count": n,
        "holds": holds,
        "seconds": seconds,
        "sim_over_wall": kept_up,
        "tick_lag_p50_ms": float(np.percentile(lag, 50) * 1e3),
        "tick_lag_p99_ms": float(np.percentile(lag, 99) * 1e3),
        "cpu_cores": cpu / wall if wall > 0 else None,
        "zenoh_latency_p50_ms": float(np.nanpercentile(lat, 50) * 1e3),
        "zenoh_latency_p99_ms": float(np.nanpercentile(lat, 99) * 1e3),
        "zenoh_samples": len(latencies),
        "sysids_seen": sorted(seen),
        "telemetry_dropped": telemetry.stats["dropped"],
    }


def search(seconds: float = 4.0, max_count: int = 64, start: int = 1) -> dict:
    """Largest N that holds: doubling from ``start``, then bisection.  Every run is listed."""
    runs: dict[int, dict] = {}

    def holds(n: int) -> bool:
        runs[n] = run_once(n, seconds)
        return runs[n]["holds"]

    good, bad = 0, None
    n = start
    while n <= max_count:
        if holds(n):
            good = n
            n *= 2
        else:
            bad = n
            break
    if bad is None:
        bad = max_count + 1
    while bad - good > 1:
        mid = (good + bad) // 2
        if holds(mid):
            good = mid
        else:
            bad = mid
    return {"largest_count": good, "at_largest": runs.get(good), "runs": [runs[k] for k in
                                                                         sorted(runs)]}


def bench_swarm(seconds: float = 4.0, max_count: int = 64, count: int | None = None,
                switch_interval_ms: float | None = None) -> dict:
    """The ``gcs bench swarm`` result (``count``: just that N, no search).

    ``switch_interval_ms``: the interpreter's thread switch interval during the runs (Python's
    default is 5 ms: the zenoh sending thread then waits up to that long for the GIL while the
    flight loop computes); None keeps the default."""
    import sys

    previous = sys.getswitchinterval()
    if switch_interval_ms is not None:
        sys.setswitchinterval(switch_interval_ms / 1000.0)
    try:
        out = _bench(seconds, max_count, count)
    finally:
        sys.setswitchinterval(previous)
    out["switch_interval_ms"] = (switch_interval_ms if switch_interval_ms is not None
                                 else previous * 1000.0)
    return out


def _bench(seconds: float, max_count: int, count: int | None) -> dict:
    # warm up (numba caches, lazy imports, first zenoh declarations) outside the figures
    fly_swarm(swarm_from_mission(load_mission(MISSION), 2, 3.0),
              FlyOptions(mission=str(MISSION), write_records=False, stop_after_s=4.0))
    run_once(1, 1.0)
    load_before = os.getloadavg()
    out = ({"largest_count": None, "runs": [run_once(count, seconds)]} if count is not None
           else search(seconds, max_count))
    out["load_average_before"] = [round(x, 2) for x in load_before]
    out["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    out["cpu_count"] = os.cpu_count()
    return out
