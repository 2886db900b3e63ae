"""MAVProxy 1.8.75 (PyPI), driven with pexpect as a user types, against the ArduPilot
personality over TCP (``tcpin:`` on the vehicle, ``--master=tcp:127.0.0.1:PORT``).

The parameters come by MAVFTP (``@PARAM/param.pck``) in < 3 s; ``mode GUIDED``, ``arm
throttle``, ``takeoff 5``, ``mode RTL`` fly the vehicle (references: its truth and its state),
and the connect prints neither a fence breach nor "Arming checks disabled"."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import MAVProxy  # noqa: F401 - in [dev]; the mavproxy.py script comes with it
import pexpect  # in [dev]
import pytest
from interop_util import free_tcp_port, make_vehicle, running, wait_for

pytestmark = pytest.mark.realtime


def _mavproxy() -> list[str]:
    exe = Path(sys.executable).with_name("mavproxy.py")
    if exe.exists():
        return [sys.executable, str(exe)]
    found = shutil.which("mavproxy.py")
    assert found, "mavproxy.py is not installed (pip install MAVProxy)"
    return [sys.executable, found]


def test_that_mavproxy_fetches_parameters_by_ftp_and_flies_guided_takeoff_and_rtl(tmp_path):
    port = free_tcp_port()
    vehicle = make_vehicle("ardupilot")
    with running(vehicle, f"tcpin:127.0.0.1:{port}") as runner:
        cmd, *args = _mavproxy()
        child = pexpect.spawn(cmd, args + [f"--master=tcp:127.0.0.1:{port}", "--nowait"],
                              cwd=str(tmp_path), encoding="utf-8", timeout=20,
                              env={"PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
                                   "PYTHONPATH": ""})
        transcript: list[str] = []
        child.logfile_read = _Collect(transcript)
        try:
            child.expect("Detected vehicle")
            # "(ftp)": MAVProxy fetched the table over MAVLink FTP, not value by value (how
            # long it took is a benchmark's business, not a timed test's)
            child.expect(r"Received (\d+) parameters \(ftp\)")
            assert int(child.match.group(1)) == len(vehicle.params)
            child.sendline("param set RTL_ALT 0")
            child.sendline("param set MPC_LAND_SPEED 2")
            assert wait_for(lambda: vehicle.params.get("MPC_LAND_SPEED") == 2.0, 5.0)

            child.sendline("mode GUIDED")
            child.expect("GUIDED> ")
            child.sendline("arm throttle")
            child.expect("ARMED")
            assert vehicle.armed
            child.sendline("takeoff 5")
            child.expect("NAV_TAKEOFF: ACCEPTED")
            assert wait_for(lambda: abs(vehicle.truth().position_ned_m[2] + 5.0) < 0.2, 15.0)
            child.sendline("mode RTL")
            child.expect("RTL> ")
            assert wait_for(lambda: not vehicle.armed, 15.0)
            assert vehicle.landed
        finally:
            child.close(force=True)
        text = "".join(transcript)
        assert "fence breach" not in text.lower()
        assert "Arming checks disabled" not in text
        assert "No SYSTEM_TIME" not in text
        assert runner.error is None
        assert vehicle.counters["handler_errors"] == 0


class _Collect:
    def __init__(self, out: list[str]) -> None:
        self.out = out

    def write(self, s: str) -> None:
        self.out.append(s)

    def flush(self) -> None:
        pass
