"""Issue 12 rows 16 and 18 at the ground station: our own ``gcs`` flies, reads and sets a signed
vehicle (``--signing-key``), and ``gcs fly`` stops with exit 2 and "vehicle 1 is controlled by
system X" when another ground station controls the vehicle.  The vehicle runs on a thread behind
a real loopback UDP socket."""

from __future__ import annotations

import contextlib
import threading
from pathlib import Path

import pytest
from netutil import free_udp_port

from gcs.cli import main
from gcs.errors import VehicleControlledError
from gcs.flight import FlyOptions, fly
from links import mavlink as mv

pytestmark = pytest.mark.realtime

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")
KEY_HEX = "3c" * 32
KEY = bytes.fromhex(KEY_HEX)


@contextlib.contextmanager
def running_vehicle(port: int, key: bytes | None = None, before=None):
    """A ``gcs sitl``-like vehicle (udpout to ``port``, signed with ``key``) on a thread."""
    from gcs.flight.sitl import build_vehicle
    from links.clock import RealTimeClock
    from links.transport import open_transport
    from sitl_plant.vehicle_runner import run_vehicle

    vehicle = build_vehicle(signing_key=key)
    if before is not None:
        before(vehicle)
    transport = open_transport(f"udpout:127.0.0.1:{port}")
    stop = threading.Event()
    thread = threading.Thread(target=run_vehicle, args=(vehicle, [transport], RealTimeClock()),
                              kwargs={"should_stop": stop.is_set}, daemon=True)
    thread.start()
    try:
        yield vehicle
    finally:
        stop.set()
        thread.join(5.0)
        transport.close()


# ---- row 18 -----------------------------------------------------------------------------------
@pytest.mark.parametrize("key", [KEY, None])
def test_row18_gcs_fly_flies_a_signed_vehicle_with_its_key(key):
    port = free_udp_port()
    with running_vehicle(port, KEY) as vehicle:
        opts = FlyOptions(mission=SHORT, connect=f"udpin:127.0.0.1:{port}", stop_after_s=2.5,
                          write_records=False, signing_key=key)
        result = fly(opts)
        if key is None:  # without the key: it hears the vehicle, but its commands are refused
            assert result.station.heartbeat_seen and not result.station.armed
            assert vehicle.codec.counters["unsigned_rejected"] > 50 and not vehicle.armed
            return
    assert result.station.heartbeat_seen and result.station.armed
    assert vehicle.codec.counters["unsigned_rejected"] == 0
    assert vehicle.codec.counters["frames_received"] > 50


def test_row18_gcs_status_and_params_take_the_signing_key(capsys):
    port = free_udp_port()
    url = f"udpin:127.0.0.1:{port}"
    with running_vehicle(port, KEY):
        assert main(["status", "--connect", url, "--signing-key", KEY_HEX, "--json"]) == 0
        assert '"system_id": 1' in capsys.readouterr().out
        assert main(["params", "get", "NAV_ACC_RAD", "--connect", url,
                     "--signing-key", KEY_HEX]) == 0
        assert capsys.readouterr().out.split() == ["NAV_ACC_RAD", "0.5"]
        assert main(["params", "set", "NAV_ACC_RAD", "0.8", "--connect", url,
                     "--signing-key", KEY_HEX]) == 0
        # a value outside the range: refused by the vehicle, one line, exit 2
        assert main(["params", "set", "VEH_ROTOR_J", "1e-8", "--connect", url,
                     "--signing-key", KEY_HEX]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "VEH_ROTOR_J" in err[0] and "motor time constant" in err[0]
        assert main(["status", "--connect", url, "--signing-key", "12", "--json"]) == 2


# ---- row 16 -----------------------------------------------------------------------------------
def _armed_by_system_42(vehicle) -> None:
    """Another ground station (system 42) arms the vehicle and flies it."""
    other = mv.MavlinkCodec(42, 190)
    vehicle.handle_frame(other.pack(
        "COMMAND_LONG", target_system=1, target_component=1,
        command=mv.MAV_CMD_COMPONENT_ARM_DISARM, confirmation=0, param1=1.0, param2=0.0,
        param3=0.0, param4=0.0, param5=0.0, param6=0.0, param7=0.0))
    assert vehicle.armed and vehicle.control.owner == (42, 190)


def test_row16_gcs_fly_on_a_vehicle_another_station_controls_exits_2_naming_it(capsys):
    port = free_udp_port()
    with running_vehicle(port, before=_armed_by_system_42), pytest.raises(
            VehicleControlledError, match="vehicle 1 is controlled by system 42"):
        fly(FlyOptions(mission=SHORT, connect=f"udpin:127.0.0.1:{port}", stop_after_s=5.0,
                       write_records=False))
    port = free_udp_port()
    with running_vehicle(port, before=_armed_by_system_42):
        code = main(["fly", SHORT, "--connect", f"udpin:127.0.0.1:{port}", "--no-zenoh",
                     "--quiet", "--plots", "none"])
    assert code == 2
    assert "vehicle 1 is controlled by system 42" in capsys.readouterr().err
