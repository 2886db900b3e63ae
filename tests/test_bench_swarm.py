"""The two-process swarm: ``gcs sitl --count N`` reports how it kept time, and the ground half
(``gcs.flight.run.fly_remote``) flies external vehicles through its own link emulators."""

from __future__ import annotations

import json
import threading
from pathlib import Path

import numpy as np
import pytest
from netutil import free_udp_port

from gcs.cli import main
from gcs.errors import BadInputError
from gcs.flight.options import FlyOptions
from gcs.flight.run import fly_remote
from gcs.flight.swarm import swarm_from_mission
from gcs.ground.mission import load_mission

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")


def test_that_gcs_sitl_writes_its_loop_report(tmp_path):
    report = tmp_path / "sitl.json"
    port = free_udp_port()
    assert main(["sitl", "--count", "2", "--no-realtime", "--duration", "0.3", "--mavlink",
                 f"udpout:127.0.0.1:{port}", "--report-json", str(report)]) == 0
    rep = json.loads(report.read_text())
    samples = np.asarray(rep["lag_samples_s"])
    assert rep["count"] == 2 and rep["exchanges"] == len(samples) == 75  # 0.3 s / 4 ms
    # under the simulated clock the fleet is behind by the part of a 4 ms tick not yet run
    tick = 0.004
    np.testing.assert_allclose(samples[:, 1], samples[:, 0] - tick * np.floor(
        samples[:, 0] / tick + 1e-9), atol=2e-6)
    assert rep["lag_p99_ms"] == pytest.approx(np.percentile(samples[:, 1], 99) * 1e3, abs=1e-3)
    assert rep["t_end_s"] == pytest.approx(samples[-1, 0] - samples[-1, 1], abs=1e-6)
    assert 0.3 - 2 * tick < rep["t_end_s"] <= 0.3


def test_that_fly_remote_needs_one_url_per_vehicle():
    entries = swarm_from_mission(load_mission(SHORT), 2)
    with pytest.raises(BadInputError, match="2 vehicles but 1"):
        fly_remote(entries, FlyOptions(mission=SHORT, write_records=False), ["udpin:x:1"])


@pytest.mark.realtime
def test_that_fly_remote_flies_an_external_fleet_whose_truth_its_estimates_track():
    from gcs.flight.sitl import build_vehicle
    from links.clock import RealTimeClock
    from links.transport import open_transport
    from sitl_plant.fleet import Fleet
    from sitl_plant.vehicle_runner import run_fleet

    ports = [free_udp_port(), free_udp_port()]
    vehicles = [build_vehicle(sysid=k + 1, start_east_m=3.0 * k, realtime_signing=False)
                for k in range(2)]
    fleet = Fleet(vehicles)
    transports = [[open_transport(f"udpout:127.0.0.1:{p}")] for p in ports]
    stop = threading.Event()
    thread = threading.Thread(target=run_fleet, args=(fleet, transports, RealTimeClock()),
                              kwargs={"should_stop": stop.is_set}, daemon=True)
    entries = swarm_from_mission(load_mission(SHORT), 2, 3.0)
    opts = FlyOptions(mission=SHORT, write_records=False, stop_after_s=2.5)
    thread.start()
    try:
        crafts, stats = fly_remote(entries, opts, [f"udpin:127.0.0.1:{p}" for p in ports])
    finally:
        stop.set()
        thread.join(5.0)
        for trs in transports:
            trs[0].close()
    assert len(stats.tick_lag_s) == pytest.approx(125, abs=2)  # 2.5 s at 50 Hz
    for craft, v in zip(crafts, vehicles, strict=True):
        assert craft.station.heartbeat_seen and craft.sysid == v.config.system_id
        est = craft.station.last_estimate
        # what crossed the sockets and the emulated link is the vehicle's own state
        np.testing.assert_allclose(est.position_ned_m, v.truth().position_ned_m, atol=0.15)
        assert craft.metrics["metrics_source"] == "telemetry"
        assert craft.metrics["link"]["downlink"]["delivered"] > 100
    assert crafts[1].station.last_estimate.position_ned_m[1] == pytest.approx(3.0, abs=0.2)


@pytest.mark.parametrize("argv", [
    ["--count", "2", "--fleet-process"],  # lockstep: the child runs on the wall clock
    ["--realtime", "--fleet-process"],  # no --count
])
def test_that_fleet_process_without_realtime_and_count_exits_2(capsys, argv):
    assert main(["fly-swarm", SHORT, "--no-zenoh", "--no-records", *argv]) == 2
    assert "--fleet-process" in capsys.readouterr().err


@pytest.mark.parametrize(("change", "needle"), [
    ({"mass_scale": 1.5}, "mass scale"),
    ({"compensated": True}, "compensation"),
])
def test_that_fleet_process_refuses_what_gcs_sitl_cannot_reproduce(change, needle):
    from gcs.flight.fleet import fleet_process

    entries = swarm_from_mission(load_mission(SHORT), 2)
    opts = FlyOptions(mission=SHORT, lockstep=False, write_records=False, **change)
    with pytest.raises(BadInputError, match=needle), fleet_process(entries, opts):
        pass


def test_that_fleet_process_refuses_vehicles_placed_otherwise():
    from gcs.flight.fleet import fleet_process
    from gcs.flight.swarm import shifted

    mission = load_mission(SHORT)
    opts = FlyOptions(mission=SHORT, lockstep=False, write_records=False)
    for entries in ([(1, mission), (2, shifted(mission, 5.0))],  # not 3 m apart
                    [(2, mission), (3, shifted(mission, 3.0))]):  # not sysids 1..N
        with pytest.raises(BadInputError, match="--count N"), fleet_process(entries, opts):
            pass


def test_that_a_repeated_benchmark_n_holds_by_majority_with_median_figures(monkeypatch):
    import gcs.bench.swarm as bench

    scripted = iter([
        {"count": 5, "holds": True, "tick_lag_p99_ms": 9.0, "zenoh_latency_p99_ms": 4.0,
         "zenoh_samples": 1000, "telemetry_dropped": 0},
        {"count": 5, "holds": False, "tick_lag_p99_ms": 40.0, "zenoh_latency_p99_ms": 30.0,
         "zenoh_samples": 990, "telemetry_dropped": 2},
        {"count": 5, "holds": True, "tick_lag_p99_ms": 12.0, "zenoh_latency_p99_ms": 6.0,
         "zenoh_samples": 1000, "telemetry_dropped": 0},
    ])
    monkeypatch.setattr(bench, "run_once", lambda n, seconds, **kw: next(scripted))
    r = bench.run_repeated(5, 4.0, 3)
    assert r["holds"] and r["repeats"] == 3 and [t["holds"] for t in r["tries"]] == [
        True, False, True]
    assert r["tick_lag_p99_ms"] == np.median([9.0, 40.0, 12.0])
    assert r["zenoh_latency_p99_ms"] == np.median([4.0, 30.0, 6.0])
    assert r["telemetry_dropped"] == 2


def test_that_gcs_sitl_flies_the_fnn_attitude_loop_on_board(tmp_path, capsys):
    from fnn.flight import FnnOnboard
    from fnn.pid import OnboardPid
    from gcs.flight.sitl import build_vehicle

    assert isinstance(build_vehicle(onboard="fnn", realtime_signing=False).controller, FnnOnboard)
    assert isinstance(build_vehicle(realtime_signing=False).controller, OnboardPid)
    port = free_udp_port()
    assert main(["sitl", "--onboard", "fnn", "--no-realtime", "--duration", "0.2", "--mavlink",
                 f"udpout:127.0.0.1:{port}"]) == 0
    assert main(["sitl", "--onboard", "magic", "--no-realtime", "--duration", "0.2"]) == 2
    assert "--onboard" in capsys.readouterr().err
