"""``gcs fly --connect URL``: the one flight loop against an external vehicle over a real UDP
socket (``SocketSource``), directly and through an emulated link.  The reference is the vehicle
itself: what the station estimated from the socket must be the vehicle's own truth."""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pytest
from netutil import free_udp_port

from gcs.flight import FlyOptions, fly
from gcs.flight.sources import ConnectError
from gcs.records.rundir import read_timeseries

pytestmark = pytest.mark.realtime

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")


def _fly_against_a_vehicle(opts_kw: dict, port: int):
    from gcs.flight.sitl import build_vehicle
    from links.clock import RealTimeClock
    from links.transport import open_transport
    from sitl_plant.vehicle_runner import run_vehicle

    vehicle = build_vehicle(realtime_signing=False)
    transport = open_transport(f"udpout:127.0.0.1:{port}")
    stop = threading.Event()
    thread = threading.Thread(target=run_vehicle, args=(vehicle, [transport], RealTimeClock()),
                              kwargs={"should_stop": stop.is_set}, daemon=True)
    truth_at_tick: list[np.ndarray] = []

    def on_tick(station, t_s: float) -> None:
        truth_at_tick.append(vehicle.truth().position_ned_m.copy())

    thread.start()
    try:
        result = fly(FlyOptions(mission=SHORT, connect=f"udpin:127.0.0.1:{port}",
                                stop_after_s=2.5, on_tick=on_tick, **opts_kw))
    finally:
        stop.set()
        thread.join(5.0)
        transport.close()
    return result, truth_at_tick[-1]


@pytest.mark.parametrize("link", [None, "usb-radio-20ms"])
def test_that_fly_connect_flies_an_external_vehicle_whose_truth_its_estimate_tracks(
        tmp_path, link):
    out = tmp_path / "run"
    result, truth = _fly_against_a_vehicle({"out_dir": out, "link": link}, free_udp_port())
    m = result.metrics
    assert result.station.heartbeat_seen and result.station.ticks == pytest.approx(125, abs=3)
    # the estimate, from what crossed the socket, against the vehicle's truth at the last tick
    np.testing.assert_allclose(result.station.last_estimate.position_ned_m, truth, atol=0.15)
    assert m["plant"] == "external" and m["metrics_source"] == "telemetry"
    if link is None:
        assert m["link"] == {}  # the real link: nothing emulated, nothing counted
    else:
        assert m["link_profile"] == link and m["link"]["downlink"]["delivered"] > 100
    # the records hold what the vehicle reported, one row per tick once it reported
    log = read_timeseries(out)
    assert 0 < len(log) <= result.station.ticks
    assert (out / "metrics.json").is_file() and (out / "gcs.tlog").stat().st_size > 1000


def test_that_a_silent_vehicle_is_a_connect_error():
    from gcs.flight.run import fly_crafts, ground_parts
    from gcs.flight.sources import SocketSource
    from gcs.ground.mission import load_mission

    url = f"udpin:127.0.0.1:{free_udp_port()}"
    opts = FlyOptions(mission=SHORT, connect=url, write_records=False)
    parts = ground_parts([(1, load_mission(SHORT))], opts)
    with SocketSource([url], [1], opts, connect_timeout_s=0.3) as source, pytest.raises(
            ConnectError, match=f"no HEARTBEAT from {url} within 0.3 s"):
        fly_crafts(source, parts, opts, [None])
