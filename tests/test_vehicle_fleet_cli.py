"""``gcs sitl --count N`` (one fleet, ports + k) and ``--wind FILE`` (added to SIM_WIND_*)."""

from __future__ import annotations

import socket

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref

from gcs.cli import main
from gcs.flight.sitl import build_vehicle, load_wind_file, offset_port


def _bound_pair():
    socks = []
    for _ in range(20):
        a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        a.bind(("127.0.0.1", 0))
        port = a.getsockname()[1]
        b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            b.bind(("127.0.0.1", port + 1))
        except OSError:
            a.close()
            b.close()
            continue
        socks = [a, b]
        break
    assert socks
    return socks, socks[0].getsockname()[1]


def test_that_sitl_count_runs_each_vehicle_on_its_own_port_and_sysid(capsys):
    socks, port = _bound_pair()
    try:
        for s in socks:
            s.settimeout(0.0)
        code = main(["sitl", "--no-realtime", "--duration", "1.0", "--count", "2",
                     "--mavlink", f"udpout:127.0.0.1:{port}"])
        assert code == 0
        for k, s in enumerate(socks):
            mav = ref.MAVLink(None)
            mav.robust_parsing = True
            ids = set()
            while True:
                try:
                    data = s.recv(65536)
                except BlockingIOError:
                    break
                for m in mav.parse_buffer(data) or []:
                    ids.add(m.get_srcSystem())
            assert ids == {k + 1}
    finally:
        for s in socks:
            s.close()
    err = capsys.readouterr().err
    assert "sysids 1..2" in err and "sysid 2 stopped at t = 1.00 s" in err


def test_that_ports_are_offset_per_vehicle_and_bad_urls_are_refused():
    assert offset_port("udpin:0.0.0.0:14560", 2) == "udpin:0.0.0.0:14562"
    assert offset_port("udpout:127.0.0.1:14540", 0) == "udpout:127.0.0.1:14540"
    assert main(["sitl", "--no-realtime", "--duration", "0.1", "--count", "2",
                 "--mavlink", "udpout:127.0.0.1:65535"]) == 2


def test_that_a_wind_file_adds_to_the_parameter_wind(tmp_path):
    path = tmp_path / "wind.yaml"
    path.write_text("wind:\n  steady_ned_mps: [1.0, -0.5, 0.0]\n")
    v = build_vehicle(wind=load_wind_file(path), realtime_signing=False)
    v.advance(0.1)
    np.testing.assert_allclose(v.wind_ned_mps, [1.0, -0.5, 0.0], atol=1e-12)
    v.set_param("SIM_WIND_SPD", 2.0)  # from 180 deg by default: blows north
    v.set_param("SIM_WIND_DIR", 180.0)
    v.advance(0.1)
    np.testing.assert_allclose(v.wind_ned_mps, [3.0, -0.5, 0.0], atol=1e-9)


def test_that_a_bad_wind_file_exits_2(tmp_path, capsys):
    path = tmp_path / "wind.yaml"
    path.write_text("wind:\n  steady_ned_mps: [1.0]\n")
    assert main(["sitl", "--no-realtime", "--duration", "0.1", "--wind", str(path)]) == 2
    assert "steady_ned_mps" in capsys.readouterr().err


@pytest.mark.parametrize("argv", [["--count", "0"], ["--count", "2", "--sysid", "255"]])
def test_that_a_bad_count_exits_2(argv):
    assert main(["sitl", "--no-realtime", "--duration", "0.1", *argv]) == 2
