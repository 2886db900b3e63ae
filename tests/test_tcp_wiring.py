"""TCP through every entry point: the vehicle as a TCP server (``tcpin:``, ArduPilot SITL's
5760 habit), ``gcs fly --connect tcp:`` against it, and ``gcs sitl --mavlink tcpin:`` behind
``gcs link --vehicle tcp: --gcs tcpin:`` with a pymavlink client on ``tcp:``.  References: the
vehicle's truth (in-process) and the vehicle's own parameter table / sysid (across
processes)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from interop_util import free_tcp_port, make_vehicle, running

from gcs.flight import FlyOptions, fly

pytestmark = pytest.mark.realtime

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")
ROOT = Path(__file__).resolve().parents[1]


def test_that_fly_connect_flies_a_vehicle_over_tcp():
    port = free_tcp_port()
    vehicle = make_vehicle("px4")
    truth: list[np.ndarray] = []
    with running(vehicle, f"tcpin:127.0.0.1:{port}") as runner:
        result = fly(FlyOptions(mission=SHORT, connect=f"tcp:127.0.0.1:{port}",
                                stop_after_s=2.5, write_records=False,
                                on_tick=lambda st, t: truth.append(
                                    vehicle.truth().position_ned_m.copy())))
    assert result.station.heartbeat_seen and result.station.ticks == pytest.approx(125, abs=3)
    np.testing.assert_allclose(result.station.last_estimate.position_ned_m, truth[-1], atol=0.15)
    assert result.station.armed
    assert runner.error is None


def _cli(*args: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-c", "from gcs.cli import main; main()", *args],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_that_gcs_sitl_and_gcs_link_speak_tcp():
    from pymavlink import mavutil

    v_port, g_port = free_tcp_port(), free_tcp_port()
    sitl = _cli("sitl", "--mavlink", f"tcpin:127.0.0.1:{v_port}", "--duration", "20",
                "--autopilot", "ardupilot", "--sysid", "7")
    link = None
    conn = None
    try:
        time.sleep(2.0)
        link = _cli("link", "--profile", "ideal", "--vehicle", f"tcp:127.0.0.1:{v_port}",
                    "--gcs", f"tcpin:127.0.0.1:{g_port}")
        deadline = time.monotonic() + 10
        while conn is None and time.monotonic() < deadline:
            try:
                conn = mavutil.mavlink_connection(f"tcp:127.0.0.1:{g_port}", source_system=255,
                                                  autoreconnect=False)
            except OSError:
                time.sleep(0.3)
        assert conn is not None, "gcs link did not listen"
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        assert hb is not None and hb.get_srcSystem() == 7
        assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        conn.mav.param_request_read_send(7, 1, b"SYSID_THISMAV", -1)
        pv = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=5)
        assert pv is not None and pv.param_value == 7.0
    finally:
        if conn is not None:
            conn.close()
        for p in (link, sitl):
            if p is not None:
                p.terminate()
                p.wait(10)
