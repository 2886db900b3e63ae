"""``gcs monitor`` and ``gcs zenoh-router`` (gcs/cli/monitor.py).

The model is fed synthetic receive times (rates are known by construction); the command is run
in-process and as a separate process against a TelemetryPublisher on an ephemeral loopback port.
"""

from __future__ import annotations

import io
import json
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest
from rich.console import Console

from gcs.telemetry.monitor import MonitorModel, json_line, render, run_monitor
from gcs.telemetry.publisher import Received, TelemetryPublisher, wait_for_subscriber
from links.mavlink import MavlinkCodec
from links.zenoh_session import Role, ZenohOptions, free_loopback_endpoint

GCS = [sys.executable, "-m", "gcs.cli"]


def attitude_msgs(n: int, sysid: int = 1):
    tx, rx = MavlinkCodec(sysid, 1), MavlinkCodec(255, 190)
    frames = [tx.pack("ATTITUDE", time_boot_ms=100 + i, roll=0.0, pitch=0.0, yaw=0.0,
                      rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0) for i in range(n)]
    return [rx.decode(f)[0] for f in frames]


def test_that_message_rates_follow_a_sliding_window():
    model = MonitorModel(window_s=2.0)
    for t in np.arange(0.0, 3.0, 0.02):  # 50 Hz for 3 s
        model.update("mavlink/1/1/ATTITUDE", None, float(t))
    for t in np.arange(0.0, 3.0, 1.0):  # 1 Hz
        model.update("mavlink/1/1/HEARTBEAT", None, float(t))
    rates = model.rates_hz(3.0)
    assert rates[(1, 1, "ATTITUDE")] == pytest.approx(50.0, abs=0.5 + 1e-9)
    assert rates[(1, 1, "HEARTBEAT")] == pytest.approx(1.0, abs=0.5)
    # a stream that stopped decays to zero once its samples leave the window
    assert model.rates_hz(5.1)[(1, 1, "ATTITUDE")] == 0.0
    # a young stream is rated over its own age, not the whole window
    young = MonitorModel(window_s=2.0)
    for t in np.arange(0.0, 0.5, 0.1):
        young.update("mavlink/2/1/ATTITUDE", None, float(t))
    assert young.rates_hz(0.5)[(2, 1, "ATTITUDE")] == pytest.approx(10.0)


def test_that_the_view_shows_each_vehicle():
    model = MonitorModel()
    model.update("fnn-gcs/3/state", {"t_s": 4.0, "phase": "hover", "position_ned_m": [1, 2, -3],
                                     "euler_deg": [1.0, 2.0, 3.0], "speed_mps": 0.25,
                                     "wind_ned_mps": [1.5, 0, 0]}, 1.0)
    model.update("fnn-gcs/3/mission", {"phase": "cruise", "progress": 0.5}, 1.0)
    model.update("fnn-gcs/3/link", {"counters": {"uplink": {"sent": 100, "delivered": 90,
                                                            "dropped_loss": 10}}}, 1.0)
    model.update("mavlink/3/1/ATTITUDE", None, 1.0)
    model.set_alive(3, True)
    console = Console(file=io.StringIO(), width=220)
    console.print(render(model, 1.5))
    text = console.file.getvalue()
    assert "cruise 50%" in text and "+1.00 +2.00 -3.00" in text and "+1.5 +0.0 +0.0" in text
    assert "up 10.0%" in text and "ATTITUDE" in text and "yes" in text
    assert "[hover" in text  # the live line is shown verbatim, not read as rich markup


def test_that_json_lines_carry_key_payload_and_receive_time():
    line = json.loads(json_line(Received("fnn-gcs/1/state", b'{"t_s":1}', 0.0,
                                         "application/json"), 1700000000.5))
    assert line == {"key": "fnn-gcs/1/state", "payload": {"t_s": 1}, "recv_unix_s": 1700000000.5}
    raw = json.loads(json_line(Received("mavlink/out", b"\xfd\x09", 0.0), 1.0))
    assert raw["payload_hex"] == "fd09" and "payload" not in raw


def test_that_the_monitor_prints_what_the_publisher_sends():
    endpoint = free_loopback_endpoint()
    msgs = attitude_msgs(4)
    out = io.StringIO()
    with TelemetryPublisher(options=ZenohOptions(listen=(endpoint,))) as tp:
        def send():
            assert wait_for_subscriber(tp.session, "mavlink/1/1/ATTITUDE", 10.0)
            for m in msgs:
                tp.publish_message(m)

        threading.Thread(target=send, daemon=True).start()
        n = run_monitor(ZenohOptions(role=Role.MONITOR, connect=(endpoint,)),
                        ("mavlink/1/1/ATTITUDE",), count=4, as_json=True, timeout_s=20.0, out=out)
    lines = [json.loads(s) for s in out.getvalue().splitlines()]
    assert n == 4 and len(lines) == 4
    assert [d["payload"]["message"]["time_boot_ms"] for d in lines] == [100, 101, 102, 103]
    assert all(d["key"] == "mavlink/1/1/ATTITUDE" for d in lines)


@pytest.mark.realtime
def test_that_gcs_monitor_in_another_process_receives_decoded_messages():
    endpoint = free_loopback_endpoint()
    msgs = attitude_msgs(5, sysid=2)
    with TelemetryPublisher(options=ZenohOptions(listen=(endpoint,))) as tp:
        proc = subprocess.Popen(
            [*GCS, "monitor", "--zenoh-connect", endpoint, "--key", "mavlink/2/**",
             "--key", "fnn-gcs/2/state", "--count", "6", "--json", "--timeout-s", "30"],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )
        try:
            assert wait_for_subscriber(tp.session, "mavlink/2/1/ATTITUDE", 30.0)
            assert wait_for_subscriber(tp.session, "fnn-gcs/2/state", 30.0)
            for m in msgs:
                tp.publish_message(m)
            tp.publish_state_values(2, t_s=1.0, position_ned_m=(1, 2, 3),
                                    velocity_ned_mps=(0, 0, 0), euler_rad=(0, 0, 0),
                                    rates_frd_rad_s=(0, 0, 0))
            stdout, stderr = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.communicate()
    assert proc.returncode == 0, stderr
    lines = [json.loads(s) for s in stdout.splitlines()]
    assert sorted(d["key"] for d in lines) == ["fnn-gcs/2/state"] + ["mavlink/2/1/ATTITUDE"] * 5
    att = [d["payload"] for d in lines if d["key"].endswith("ATTITUDE")]
    assert [a["message"]["time_boot_ms"] for a in att] == [100, 101, 102, 103, 104]
    assert all(a["header"]["system_id"] == 2 for a in att)
    state = next(d["payload"] for d in lines if d["key"].endswith("state"))
    assert state["position_ned_m"] == [1.0, 2.0, 3.0]
    assert all(isinstance(d["recv_unix_s"], float) for d in lines)


@pytest.mark.realtime
def test_that_gcs_zenoh_router_links_a_ground_station_and_a_client_monitor():
    endpoint = free_loopback_endpoint()
    router = subprocess.Popen([*GCS, "zenoh-router", "--listen", endpoint, "--duration-s", "60"],
                              stderr=subprocess.PIPE, text=True)
    try:
        banner = ""
        for _ in range(50):  # the banner comes once the router listens (after any warnings)
            banner = router.stderr.readline()
            if "listening on" in banner or not banner:
                break
        assert endpoint in banner, banner
        out = io.StringIO()
        # the ground station is a peer connected to the router; the monitor a client
        with TelemetryPublisher(options=ZenohOptions(connect=(endpoint,))) as tp:
            def send():
                assert wait_for_subscriber(tp.session, "fnn-gcs/1/mission", 20.0)
                tp.publish_mission(1, "takeoff", 0.1)

            threading.Thread(target=send, daemon=True).start()
            n = run_monitor(ZenohOptions(role=Role.MONITOR, mode="client", connect=(endpoint,)),
                            ("fnn-gcs/**",), count=1, as_json=True, timeout_s=20.0, out=out)
        assert n == 1
        line = json.loads(out.getvalue())
        assert line["key"] == "fnn-gcs/1/mission" and line["payload"]["phase"] == "takeoff"
    finally:
        router.send_signal(signal.SIGTERM)
        rc = router.wait(timeout=20)
    assert rc == 0

