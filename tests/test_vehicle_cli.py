"""``gcs sitl``: argument errors, a flat-out run, and a real process answering over UDP."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import pytest
from netutil import free_udp_port
from pymavlink.dialects.v20 import common as ref

from gcs.cli import main


@pytest.mark.parametrize("args", [
    ["--signing-key", "zz"],
    ["--signing-key", "ab" * 16],
    ["--sysid", "0"],
    ["--duration", "-1"],
    ["--no-realtime"],
    ["--mavlink", "bogus:1"],
    ["--home", "91,0,0"],
    ["--vehicle", "/no/such/file.yaml"],
])
def test_that_bad_arguments_exit_2_with_one_line(args, capsys):
    assert main(["sitl", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gcs: error:")


def test_that_a_flat_out_run_stops_at_its_duration(capsys):
    port = free_udp_port()
    assert main(["sitl", "--no-realtime", "--duration", "1.0", "--model", "thesis",
                 "--mavlink", f"udpin:127.0.0.1:{port}"]) == 0
    assert "stopped at t = 1.00 s" in capsys.readouterr().err


class _Sink:
    def write(self, data) -> None:
        pass


@pytest.mark.realtime
def test_that_the_process_answers_whoever_replies_and_exits_on_sigterm():
    port = free_udp_port()
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(0.5)
    proc = subprocess.Popen([sys.executable, "-m", "gcs.cli", "sitl", "--sysid", "3",
                             "--mavlink", f"udpout:127.0.0.1:{port}"],
                            stderr=subprocess.PIPE, text=True)
    mav = ref.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    mav.robust_parsing = True
    try:
        peer, got = None, {}
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and "PING" not in got:
            try:
                data, peer = sock.recvfrom(65535)
            except TimeoutError:
                continue
            for m in mav.parse_buffer(data) or []:
                got.setdefault(m.get_type(), m)
            if "HEARTBEAT" in got and peer is not None:
                sock.sendto(mav.ping_encode(42, 5, 0, 0).pack(mav), peer)
        hb = got["HEARTBEAT"]
        assert hb.get_srcSystem() == 3 and hb.autopilot == ref.MAV_AUTOPILOT_PX4
        assert got["PING"].time_usec == 42 and got["PING"].target_system == 255
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
        assert "stopped at" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        sock.close()
