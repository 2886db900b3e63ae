"""dronekit2 (PyPI, ArduPilot habits) against the SITL vehicle's ArduPilot personality over TCP
(``tcpin:`` on the vehicle, ArduPilot SITL's usual ``tcp:127.0.0.1:PORT`` in the client).

The flow is that of dronekit's standard examples (``simple_goto.py``, ``mission_basic.py``),
unmodified: ``connect(wait_ready=True)``, wait for ``is_armable``, GUIDED, arm,
``simple_takeoff(10)``, ``simple_goto`` there and back, RTL to land and disarm; then the
mission: download, clear, add, upload, download again, AUTO, flown to its landing.  The only
additions are two parameter sets that shorten the test (return at the current altitude, land
at 2 m/s).  References: the vehicle's truth, and the home / targets the test chose."""

from __future__ import annotations

import math

import pytest
from dronekit import Command, LocationGlobalRelative, VehicleMode, connect  # noqa: E402
from interop_util import free_tcp_port, make_vehicle, running, wait_for
from pymavlink import mavutil  # noqa: E402

pytestmark = pytest.mark.realtime


def _horizontal_m(truth_ned, north_m: float, east_m: float) -> float:
    return math.hypot(truth_ned[0] - north_m, truth_ned[1] - east_m)


def test_that_dronekit_examples_fly_the_ardupilot_personality_over_tcp():
    port = free_tcp_port()
    vehicle = make_vehicle("ardupilot")
    home = vehicle.missions.home
    with running(vehicle, f"tcpin:127.0.0.1:{port}") as runner:
        dk = connect(f"tcp:127.0.0.1:{port}", wait_ready=True, timeout=20,
                     heartbeat_timeout=10)
        try:
            # what wait_ready waited for, and the usual attributes
            assert dk.gps_0.fix_type == 3 and dk.gps_0.satellites_visible >= 8
            assert dk.mode.name == "STABILIZE"
            assert wait_for(lambda: dk.heading is not None and dk.groundspeed is not None, 3.0)
            assert wait_for(lambda: dk.is_armable, 5.0)
            assert dk.parameters["RTL_ALT"] == pytest.approx(1500.0)
            dk.parameters["RTL_ALT"] = 0.0
            dk.parameters["MPC_LAND_SPEED"] = 2.0

            # arm_and_takeoff(10)
            dk.mode = VehicleMode("GUIDED")
            assert wait_for(lambda: dk.mode.name == "GUIDED", 5.0)
            dk.armed = True
            assert wait_for(lambda: dk.armed, 5.0)
            dk.simple_takeoff(10)
            assert wait_for(lambda: dk.location.global_relative_frame.alt >= 9.5, 30.0)
            assert abs(vehicle.truth().position_ned_m[2] + 10.0) < 0.6
            assert dk.mode.name == "GUIDED"

            # simple_goto there (15 m north, 10 m east) and back
            dk.airspeed = 5
            lat, lon = home.ne_to_latlon(15.0, 10.0)
            dk.simple_goto(LocationGlobalRelative(lat, lon, 10))
            assert wait_for(lambda: _horizontal_m(vehicle.truth().position_ned_m, 15, 10) < 1.0,
                            30.0)
            dk.simple_goto(LocationGlobalRelative(home.lat_deg, home.lon_deg, 10))
            assert wait_for(lambda: _horizontal_m(vehicle.truth().position_ned_m, 0, 0) < 1.0,
                            30.0)
            assert dk.groundspeed is not None and dk.heading is not None

            # RTL: lands and disarms
            dk.mode = VehicleMode("RTL")
            assert wait_for(lambda: dk.mode.name == "RTL", 3.0)
            assert wait_for(lambda: not dk.armed, 40.0)
            assert _horizontal_m(vehicle.truth().position_ned_m, 0, 0) < 1.0
            assert vehicle.landed

            # the mission: download (home only), clear, add, upload, download, AUTO
            cmds = dk.commands
            cmds.download()
            cmds.wait_ready(timeout=10)
            assert cmds.count == 0
            assert dk.home_location is not None
            # from HOME_POSITION (1e-7 deg) or the float32 MISSION_ITEM seq 0, whichever came last
            assert dk.home_location.lat == pytest.approx(home.lat_deg, abs=4e-6)
            cmds.clear()
            rel = mavutil.mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
            wps = [home.ne_to_latlon(8.0, 0.0), home.ne_to_latlon(8.0, 8.0)]
            cmds.add(Command(0, 0, 0, rel, mavutil.mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0,
                             0, 0, 4))
            for la, lo in wps:
                cmds.add(Command(0, 0, 0, rel, mavutil.mavlink.MAV_CMD_NAV_WAYPOINT, 0, 0, 0, 0,
                                 0, 0, la, lo, 4))
            cmds.add(Command(0, 0, 0, rel, mavutil.mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0,
                             0, 0, 0))
            cmds.upload(timeout=10)
            assert len(vehicle.mission) == 5  # home + 4
            cmds.download()
            cmds.wait_ready(timeout=10)
            assert cmds.count == 4
            assert [c.command for c in cmds] == [22, 16, 16, 21]
            assert cmds[1].x == pytest.approx(wps[0][0], abs=4e-6)  # float32 MISSION_ITEM

            dk.mode = VehicleMode("GUIDED")
            dk.armed = True
            assert wait_for(lambda: dk.armed, 5.0)
            cmds.next = 0
            dk.mode = VehicleMode("AUTO")
            assert wait_for(lambda: dk.mode.name == "AUTO", 3.0)
            assert wait_for(lambda: cmds.next >= 3, 45.0)
            assert wait_for(lambda: not dk.armed, 45.0)
            assert _horizontal_m(vehicle.truth().position_ned_m, 8.0, 8.0) < 1.0
            assert vehicle.mission_current == 5
            assert runner.error is None
            assert vehicle.counters["handler_errors"] == 0
        finally:
            dk.close()
