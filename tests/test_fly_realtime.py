"""`gcs fly --realtime` as a process: zenoh telemetry to a separate session, and a killed run
that keeps its records.  Wall-clock tests: short, with generous deadlines."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.realtime

DATA = Path(__file__).parent / "data"


def _gcs(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "gcs.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.kill()
    proc.communicate(timeout=10)


def test_that_a_separate_zenoh_session_sees_attitude_at_50_hz_and_the_link_at_1_hz(tmp_path):
    from gcs.telemetry.publisher import collect
    from links.zenoh_session import Role, ZenohOptions, free_loopback_endpoint, open_session

    endpoint = free_loopback_endpoint()
    proc = _gcs("fly", str(DATA / "hover.yaml"), "--realtime", "--quiet", "--json",
                "--zenoh-listen", endpoint, "--out", str(tmp_path / "run"))
    try:
        with open_session(ZenohOptions(role=Role.MONITOR, connect=(endpoint,))) as session:
            # wait for the flight to be up (the first ATTITUDE), then measure over 3 s
            first = collect(session, "mavlink/1/1/ATTITUDE", count=1, timeout_s=40)
            assert first, "no ATTITUDE on zenoh within 40 s"
            got = collect(session, ["mavlink/1/1/ATTITUDE", "fnn-gcs/1/link"], duration_s=3.0)
    finally:
        _stop(proc)
    att = [r for r in got if r.key == "mavlink/1/1/ATTITUDE"]
    link = [r for r in got if r.key == "fnn-gcs/1/link"]
    assert len(att) / 3.0 >= 45.0
    body = att[-1].json()
    assert body["message"]["type"] == "ATTITUDE"
    assert 2 <= len(link) <= 4  # 1 Hz over 3 s
    assert "uplink" in link[-1].json()["counters"]


def test_that_a_killed_realtime_flight_keeps_its_records_up_to_the_last_second(tmp_path):
    from pymavlink import mavutil

    from gcs.records.rundir import read_timeseries

    out = tmp_path / "killed"
    proc = _gcs("fly", str(DATA / "hover.yaml"), "--realtime", "--quiet", "--no-zenoh",
                "--out", str(out))
    try:
        csv = out / "timeseries.csv"
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not (csv.exists() and csv.stat().st_size > 2000):
            time.sleep(0.1)
        assert csv.exists(), "the flight never started recording"
        started = time.monotonic()
        time.sleep(4.0)
        proc.send_signal(signal.SIGKILL)
        killed_after = time.monotonic() - started
    finally:
        _stop(proc)
    log = read_timeseries(out)
    assert len(log) > 0
    # the rows cover the flight up to (about) the last second before the kill
    span = log.t_s[-1] - log.t_s[0]
    assert span >= killed_after - 1.5
    assert np.all(np.isfinite(log.truth_position_ned_m))
    conn = mavutil.mavlink_connection(str(out / "gcs.tlog"), dialect="common")
    n, last_ts = 0, None
    while (msg := conn.recv_match()) is not None:
        n += 1
        last_ts = msg._timestamp
    assert n > 100 and last_ts is not None
    assert not (out / "metrics.json").exists()  # it never finished
