"""``gcs link``: bad input exits 2 with one line; the relay between two UDP sockets."""

from __future__ import annotations

import json
import os
import select
import signal
import socket
import struct
import subprocess
import sys
from pathlib import Path

import pytest
from netutil import free_udp_port

from gcs.cli import main
from links.clock import RealTimeClock
from links.tlog import read_tlog

REPO = Path(__file__).resolve().parent.parent


def test_that_a_bad_profile_name_exits_2_with_one_line(capsys):
    rc = main(["link", "--profile", "no-such-link", "--vehicle", "udpin:127.0.0.1:0",
               "--gcs", "udpout:127.0.0.1:14550"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and "no-such-link" in err and "usb-radio-20ms" in err


@pytest.mark.parametrize(("args", "what"), [
    (["--vehicle", "udpin:127.0.0.1", "--gcs", "udpout:127.0.0.1:14550"], "udpin:127.0.0.1"),
    (["--vehicle", "udpin:127.0.0.1:0", "--gcs", "ftp:127.0.0.1:5"], "ftp:127.0.0.1:5"),
    (["--profile", "ideal", "--outage-at", "3", "--vehicle", "udpin:127.0.0.1:0",
      "--gcs", "udpout:127.0.0.1:14550"], "no outages"),
])
def test_that_bad_link_arguments_exit_2_naming_them(capsys, args, what):
    rc = main(["link", *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and what in err




def recv_frames(sock: socket.socket, n: int, timeout_s: float,
                clock: RealTimeClock | None = None) -> list[tuple[float, bytes, tuple]]:
    """Up to ``n`` datagrams, each with its arrival time on ``clock`` (pass the clock the
    caller's send times come from: two ``RealTimeClock``s have different zeros)."""
    clock = clock if clock is not None else RealTimeClock()
    got = []
    while len(got) < n:
        ready, _, _ = select.select([sock], [], [], timeout_s)
        if not ready:
            break
        data, addr = sock.recvfrom(2048)
        got.append((clock.now(), data, addr))
    return got


def numbered(i: int, size: int) -> bytes:
    return bytes([0xFD, size - 12, 0, 0, i & 0xFF, 1, 1, 30, 0, 0]) + struct.pack(
        "<I", i) + bytes(size - 14)


@pytest.mark.realtime
def test_that_the_relay_carries_frames_both_ways_and_prints_counters_on_sigterm(tmp_path):
    vehicle_port = free_udp_port()
    gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs_sock.bind(("127.0.0.1", 0))
    vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle_sock.bind(("127.0.0.1", 0))
    tlog = tmp_path / "relay.tlog"
    proc = subprocess.Popen(
        [sys.executable, "-m", "gcs.cli", "link", "--profile", "usb-radio-20ms",
         "--vehicle", f"udpin:127.0.0.1:{vehicle_port}",
         "--gcs", f"udpout:127.0.0.1:{gcs_sock.getsockname()[1]}",
         "--json", "--seed", "3", "--tlog", str(tlog)],
        cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    try:
        ready, _, _ = select.select([proc.stderr], [], [], 10.0)
        assert ready, "relay did not start"
        assert "ready" in proc.stderr.readline()
        clock = RealTimeClock()
        down = [numbered(i, 40) for i in range(20)]
        sent_at = clock.now()
        for f in down:
            vehicle_sock.sendto(f, ("127.0.0.1", vehicle_port))
        got = recv_frames(gcs_sock, len(down), 3.0, clock)
        assert [f for _, f, _ in got] == down
        # latency_ms 5 + 59 B of air at 250 kbps: the first frame cannot arrive sooner
        assert got[0][0] - sent_at >= 0.005 + 59 * 8 / 250e3
        relay_addr = got[0][2]
        up = [numbered(100 + i, 51) for i in range(5)]
        for f in up:
            gcs_sock.sendto(f, relay_addr)
        back = recv_frames(vehicle_sock, len(up), 3.0)
        assert [f for _, f, _ in back] == up
        proc.send_signal(signal.SIGTERM)
        out, err = proc.communicate(timeout=5.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        gcs_sock.close()
        vehicle_sock.close()
    assert proc.returncode == 0, err
    counters = json.loads(out.strip().splitlines()[-1])
    assert counters["profile"] == "usb-radio-20ms" and counters["seed"] == 3
    assert (counters["downlink"]["sent"], counters["downlink"]["delivered"]) == (20, 20)
    assert (counters["uplink"]["sent"], counters["uplink"]["delivered"]) == (5, 5)
    assert counters["downlink"]["bytes_delivered"] == 20 * 40
    assert counters["downlink"]["latency_ms"]["p50"] >= 5.0
    assert sorted(r.frame for r in read_tlog(tlog)) == sorted(down + up)
