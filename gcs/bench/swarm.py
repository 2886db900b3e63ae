"""``gcs bench swarm``: how many vehicles fly in real time on this machine, and zenoh's latency.

Layout ``processes`` (the default, the issue's architecture): the fleet runs in a child
process, ``gcs sitl --count N`` (one batched plant, sysids 1..N, vehicle k on UDP port
base + k of 127.0.0.1), and this process runs the N ground stations (``gcs.flight.run.fly_remote``:
one ``GroundStation`` and one link emulator of the mission's profile per vehicle, on the wall
clock) with one ``TelemetryPublisher`` (every vehicle's telemetry, as ``gcs fly`` publishes it).
Each vehicle flies the short-hop mission, 3 m apart.  Layout ``embedded`` is the former
benchmark: vehicles, links and stations in one thread (``gcs.flight.run.fly_swarm``,
``RealTimeClock``).  In both, the zenoh monitor is a third process (``monitor_main``, as
``gcs monitor`` would be), subscribed to ``fnn-gcs/*/state`` over loopback TCP.

N "holds" when, after the first 0.5 s, the 99th percentile of the ground loop's lag behind its
50 Hz deadline (measured after all N stations ticked) is under one period (20 ms) and the
vehicles kept the wall's time: embedded, the loop's simulated time >= 98 % of the wall; with
processes, the fleet's time behind the clock after each of its exchanges during the flight
(``gcs sitl --report-json``, first 0.5 s out) has p99 under 20 ms and never reached 0.5 s
(where ``gcs sitl`` would re-anchor its schedule).  N is searched by doubling, then bisection
between the last N that held and the first that did not.  Each N is flown ``REPEATS`` times:
it holds when most runs held, and every figure is the median over the runs.

Reported per N: CPU use (1.0 = one core: this process's ``time.process_time`` plus, with
processes, the child's utime + stime from ``/proc``, both over the flight), the tick lag
p50/p99, and the zenoh publish-to-monitor latency p50/p99 of the ``fnn-gcs/{sysid}/state``
samples (publish time: ``perf_counter`` just before the station's tick calls ``publish_state``,
which puts the sample on the loop's thread, ``TelemetryPublisher.state_inline``; receive time:
``perf_counter`` in the monitor process's callback: CLOCK_MONOTONIC, one clock for the machine;
it includes the publisher's coalescing wait, ``TelemetryPublisher.coalesce_s``: ``COALESCE_MS``
in the search, the publisher's 2 ms default in the ``compare`` runs).  Benchmarks may use
``perf_counter``; nothing here is a test.
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from core.resources import config_path
from gcs.flight.fleet import fleet_process
from gcs.flight.options import FlyOptions
from gcs.flight.run import fly_remote, fly_swarm
from gcs.flight.swarm import swarm_from_mission
from gcs.ground.mission import load_mission
from gcs.telemetry.publisher import TelemetryPublisher, wait_for_subscriber
from links.zenoh_session import Role, ZenohOptions, free_loopback_endpoint, open_session

MISSION = config_path("bench", "short-hop.yaml")
PERIOD_S = 0.02


LAYOUTS = ("processes", "embedded")
#: the publisher's coalescing wait in the benchmark's runs: none.  ``TelemetryPublisher``'s 2 ms
#: default keeps a one-thread loop's burst of ``publish_*`` calls from interleaving with the
#: encoding; with the fleet in its own process the ground process has the headroom, and the 2 ms
#: would be most of a 5 ms budget.  ``bench_swarm(compare=True)`` also measures the default.
COALESCE_MS = 0.0
#: runs per N: the machine is shared, and one run's stall should not decide an N
REPEATS = 3
#: --duration of the child ``gcs sitl`` (a safety net: it is stopped with SIGTERM)
CHILD_MAX_S = 120.0


class _Latency:
    """Publish times of the state samples (this process), matched with the receive times the
    monitor process reports.  Both are ``perf_counter``: CLOCK_MONOTONIC on Linux, one clock
    for every process of the machine."""

    def __init__(self) -> None:
        self.published: dict[tuple[int, float], float] = {}
        self.latencies: list[float] = []
        self.seen: set[int] = set()

    def stamp(self, sysid: int, t_s: float) -> None:
        self.published[(int(sysid), round(float(t_s), 6))] = time.perf_counter()

    def match(self, received: list[list[float]]) -> None:
        for sysid, t_s, t_recv in received:
            self.seen.add(int(sysid))
            t_pub = self.published.pop((int(sysid), round(float(t_s), 6)), None)
            if t_pub is not None:
                self.latencies.append(t_recv - t_pub)


class _StampedPublisher:
    """The ``TelemetryPublisher`` with each ``publish_state`` call's time recorded just before
    the call: the publish time of the state sample, whether the publisher queues it for its
    thread or puts it on the caller's thread (``state_inline``)."""

    def __init__(self, inner: TelemetryPublisher, lat: _Latency) -> None:
        self._inner, self._lat = inner, lat

    def publish_state(self, sysid, estimate, **kw) -> None:
        self._lat.stamp(sysid, estimate.t_s)
        self._inner.publish_state(sysid, estimate, **kw)

    def publish_state_values(self, sysid, *, t_s, **kw) -> None:
        self._lat.stamp(sysid, t_s)
        self._inner.publish_state_values(sysid, t_s=t_s, **kw)

    def __getattr__(self, name: str):
        return getattr(self._inner, name)


def monitor_main(endpoint: str, out_path: str) -> None:
    """The monitor process: subscribe to ``fnn-gcs/*/state`` on ``endpoint``, print "ready",
    record ``[sysid, t_s, perf_counter]`` per sample until stdin closes, write them as JSON."""
    received: list[list[float]] = []

    def on_state(sample) -> None:
        t_recv = time.perf_counter()
        try:
            sysid = int(str(sample.key_expr).split("/")[1])
            t_s = float(json.loads(sample.payload.to_bytes())["t_s"])
        except (ValueError, KeyError, IndexError):
            return
        received.append([sysid, t_s, t_recv])  # list.append: atomic under the GIL

    with open_session(ZenohOptions(role=Role.MONITOR, connect=(endpoint,))) as session:
        sub = session.declare_subscriber("fnn-gcs/*/state", on_state)
        print("ready", flush=True)
        sys.stdin.read()  # until the benchmark closes it
        sub.undeclare()
    Path(out_path).write_text(json.dumps(received), encoding="utf-8")


class _MonitorProcess:
    """``monitor_main`` in a child process (a context manager); ``received`` after exit."""

    def __init__(self, endpoint: str, out_path: Path) -> None:
        self.out_path = out_path
        code = ("import sys; from gcs.bench.swarm import monitor_main; "
                "monitor_main(sys.argv[1], sys.argv[2])")
        self.proc = subprocess.Popen([sys.executable, "-c", code, endpoint, str(out_path)],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        self.received: list[list[float]] = []

    def __enter__(self) -> _MonitorProcess:
        line = self.proc.stdout.readline() if self.proc.stdout else b""
        if line.strip() != b"ready":
            self.proc.kill()
            raise RuntimeError("the monitor process did not start")
        return self

    def __exit__(self, *exc: object) -> None:
        if self.proc.stdin is not None:
            self.proc.stdin.close()
        try:
            self.proc.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        if self.out_path.is_file():
            self.received = json.loads(self.out_path.read_text(encoding="utf-8"))


def _proc_cpu_s(pid: int) -> float | None:
    """utime + stime of process ``pid`` (Linux ``/proc``), or None."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def run_once(n: int, seconds: float = 4.0, mission: str | Path = MISSION,
             layout: str = "processes", coalesce_ms: float | None = None,
             state_inline: bool = True) -> dict:
    """Fly ``n`` vehicles in real time for ``seconds``; the figures of that run.
    ``coalesce_ms``: the publisher's ``coalesce_s`` (ms; None: its default); ``state_inline``:
    its ``state_inline`` (False: the state is queued for its thread like the rest)."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    entries = swarm_from_mission(load_mission(mission), n, 3.0)
    endpoint = free_loopback_endpoint()
    lat = _Latency()
    window: dict[str, float | None] = {}
    child: dict = {}

    def on_tick(station, t_s: float) -> None:
        if not window:  # the flight's first tick: the CPU window starts
            window.update(cpu=time.process_time(), wall=time.perf_counter(),
                          child=_proc_cpu_s(child["proc"].pid) if child else None)

    pub_opts = ZenohOptions(role=Role.PUBLISHER, listen=(endpoint,))
    pub_kw: dict = {"state_inline": bool(state_inline)}
    if coalesce_ms is not None:
        pub_kw["coalesce_s"] = coalesce_ms / 1000.0
    with (tempfile.TemporaryDirectory(prefix="bench-swarm-mon-") as tmp,
          TelemetryPublisher(options=pub_opts, **pub_kw) as telemetry,
          _MonitorProcess(endpoint, Path(tmp) / "received.json") as monitor):
        wait_for_subscriber(telemetry.session, "fnn-gcs/1/state", timeout_s=5.0)
        opts = FlyOptions(mission=str(mission), lockstep=False, write_records=False,
                          stop_after_s=seconds, telemetry=_StampedPublisher(telemetry, lat),
                          on_tick=on_tick)
        gc.collect()
        gc.freeze()  # the set-up's objects out of the collector's way (long gen-2 pauses)
        try:
            if layout == "embedded":
                stats = fly_swarm(entries, opts).stats
            else:
                stats = _fly_processes(entries, opts, child)
        finally:
            cpu = time.process_time() - (window.get("cpu") or 0.0)
            wall = time.perf_counter() - (window.get("wall") or 0.0)
            child_cpu = child.get("cpu_s")
            gc.unfreeze()
        telemetry.flush(2.0)
        time.sleep(0.05)  # the last samples in flight (a benchmark may sleep)
    lat.match(monitor.received)
    lag = np.asarray(stats.tick_lag_s[25:] or [0.0])  # after the first 0.5 s (start-up)
    lats = np.asarray(lat.latencies) if lat.latencies else np.asarray([np.nan])
    lag_ok = bool(np.percentile(lag, 99) < PERIOD_S)
    out = {"count": n, "layout": layout, "seconds": seconds}
    if layout == "embedded":
        kept_up = stats.sim_time_s / stats.wall_time_s if stats.wall_time_s > 0 else 0.0
        out.update(holds=lag_ok and kept_up >= 0.98, sim_over_wall=kept_up)
        cores = {"cpu_cores": cpu / wall if wall > 0 else None}
    else:
        rep = child["report"]
        # the child's exchanges during the flight (it is stopped right after), first 0.5 s out
        first = rep["loop_s"] - stats.wall_time_s + 0.5
        flag = np.asarray([x for t, x in rep["lag_samples_s"] if t >= first] or [np.inf])
        fleet_p50, fleet_p99 = (float(np.percentile(flag, q) * 1e3) for q in (50, 99))
        fleet_max = float(flag.max() * 1e3)
        fleet_ok = fleet_p99 < PERIOD_S * 1e3 and fleet_max < 500.0  # 0.5 s: it re-anchors
        start_cpu = window.get("child")
        fleet_cpu = (child_cpu - start_cpu if child_cpu is not None and start_cpu is not None
                     else None)
        ground = cpu / wall if wall > 0 else None
        fleet = fleet_cpu / wall if fleet_cpu is not None and wall > 0 else None
        out.update(holds=lag_ok and fleet_ok, fleet_lag_p50_ms=fleet_p50,
                   fleet_lag_p99_ms=fleet_p99, fleet_lag_max_ms=fleet_max)
        cores = {"cpu_cores": (ground + fleet) if ground is not None and fleet is not None
                 else None, "cpu_cores_ground": ground, "cpu_cores_fleet": fleet}
    out.update({
        "tick_lag_p50_ms": float(np.percentile(lag, 50) * 1e3),
        "tick_lag_p99_ms": float(np.percentile(lag, 99) * 1e3),
        **cores,
        "zenoh_latency_p50_ms": float(np.nanpercentile(lats, 50) * 1e3),
        "zenoh_latency_p99_ms": float(np.nanpercentile(lats, 99) * 1e3),
        "zenoh_samples": len(lat.latencies),
        "sysids_seen": sorted(lat.seen),
        "telemetry_dropped": telemetry.stats["dropped"],
        "coalesce_ms": telemetry.coalesce_s * 1e3,
        "state_inline": telemetry.state_inline,
    })
    return out


def _fly_processes(entries, opts: FlyOptions, child: dict):
    """``gcs sitl --count N`` as a child process (``fleet_process``), the stations here
    (``fly_remote``).  Fills ``child`` with the process, its CPU seconds at the flight's end and
    its loop report."""
    with fleet_process(entries, opts, 3.0, max_s=CHILD_MAX_S) as fleet:
        child["proc"] = fleet.proc
        _, stats = fly_remote(entries, opts, fleet.urls, ready_timeout_s=60.0)
        child["cpu_s"] = _proc_cpu_s(fleet.proc.pid)
    child["report"] = fleet.report
    return stats


def run_repeated(n: int, seconds: float = 4.0, repeats: int = 3, **kw) -> dict:
    """``run_once`` ``repeats`` times: N holds when most runs held; every figure is the median
    over the runs (``tries``: each run's holds, tick lag p99 and zenoh p99)."""
    runs = [run_once(n, seconds, **kw) for _ in range(repeats)]
    out = dict(runs[0])
    for key, value in runs[0].items():
        if isinstance(value, float):
            vals = [r[key] for r in runs if isinstance(r.get(key), float)]
            out[key] = float(np.median(vals)) if vals else None
    out["zenoh_samples"] = int(np.median([r["zenoh_samples"] for r in runs]))
    out["telemetry_dropped"] = sum(r["telemetry_dropped"] for r in runs)
    out["holds"] = sum(r["holds"] for r in runs) * 2 > repeats
    out["repeats"] = repeats
    out["tries"] = [{"holds": r["holds"], "tick_lag_p99_ms": r["tick_lag_p99_ms"],
                     "zenoh_latency_p99_ms": r["zenoh_latency_p99_ms"]} for r in runs]
    return out


def search(seconds: float = 4.0, max_count: int = 64, start: int = 1,
           layout: str = "processes", coalesce_ms: float | None = None,
           repeats: int = 1) -> dict:
    """Largest N that holds: doubling from ``start``, then bisection.  Every N is listed."""
    runs: dict[int, dict] = {}

    def holds(n: int) -> bool:
        runs[n] = run_repeated(n, seconds, repeats, layout=layout, coalesce_ms=coalesce_ms)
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
                switch_interval_ms: float | None = None, layout: str = "processes",
                coalesce_ms: float | None = COALESCE_MS, compare: bool = True,
                repeats: int = REPEATS) -> dict:
    """The ``gcs bench swarm`` result (``count``: just that N, no search).

    ``switch_interval_ms``: the interpreter's thread switch interval during the runs (Python's
    default is 5 ms: the zenoh sending thread then waits up to that long for the GIL while the
    flight loop computes); None keeps the default.  ``coalesce_ms``: the publisher's coalescing
    wait (None: its default, 2 ms).  ``compare``: also fly the largest N (or ``count``) with the
    publisher's state queued for its thread (``state_inline=False``), with its default
    coalescing and, with ``processes``, in the embedded layout, side by side in the same run
    (``compare``).  ``repeats``: runs per N (majority vote, medians)."""
    if layout not in LAYOUTS:
        raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
    previous = sys.getswitchinterval()
    if switch_interval_ms is not None:
        sys.setswitchinterval(switch_interval_ms / 1000.0)
    try:
        out = _bench(seconds, max_count, count, layout, coalesce_ms, compare, repeats)
    finally:
        sys.setswitchinterval(previous)
    out["switch_interval_ms"] = (switch_interval_ms if switch_interval_ms is not None
                                 else previous * 1000.0)
    return out


def _bench(seconds: float, max_count: int, count: int | None, layout: str,
           coalesce_ms: float | None, compare: bool, repeats: int) -> dict:
    # warm up (numba caches, lazy imports, first zenoh declarations) outside the figures
    fly_swarm(swarm_from_mission(load_mission(MISSION), 2, 3.0),
              FlyOptions(mission=str(MISSION), write_records=False, stop_after_s=4.0))
    run_once(1, 1.0, layout=layout)
    load_before = os.getloadavg()
    out = ({"largest_count": None,
            "runs": [run_repeated(count, seconds, repeats, layout=layout,
                                  coalesce_ms=coalesce_ms)]}
           if count is not None else search(seconds, max_count, layout=layout,
                                            coalesce_ms=coalesce_ms, repeats=repeats))
    out["layout"] = layout
    n_cmp = count if count is not None else out["largest_count"]
    if compare and n_cmp:
        out["compare"] = {}
        out["compare"][f"{layout}_state_queued"] = run_repeated(
            n_cmp, seconds, repeats, layout=layout, coalesce_ms=coalesce_ms, state_inline=False)
        if coalesce_ms is not None:
            out["compare"][f"{layout}_default_coalesce"] = run_repeated(
                n_cmp, seconds, repeats, layout=layout)
        if layout == "processes":
            out["compare"]["embedded_default_coalesce"] = run_repeated(
                n_cmp, seconds, repeats, layout="embedded")
    out["load_average_before"] = [round(x, 2) for x in load_before]
    out["load_average_after"] = [round(x, 2) for x in os.getloadavg()]
    out["cpu_count"] = os.cpu_count()
    return out
