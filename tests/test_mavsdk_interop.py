"""MAVSDK (the ctypes binding, PyPI ``mavsdk`` 4.x) against the SITL vehicle over real UDP.

The vehicle runs in real time on a thread (``VehicleThread``), sending to MAVSDK as PX4's SITL
does (``udpout`` to the port MAVSDK listens on).  The on-board loops are ``fnn.pid``."""

from __future__ import annotations

import contextlib
import math
import time

import pytest
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw  # noqa: E402
from mavsdk.plugins.offboard import Offboard, PositionNedYaw  # noqa: E402
from mavsdk.plugins.param import Param  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode, Telemetry  # noqa: E402
from netutil import free_udp_port  # noqa: E402

from gcs.flight.sitl import build_vehicle  # noqa: E402
from links.clock import RealTimeClock  # noqa: E402
from links.transport import open_transport  # noqa: E402
from sitl_plant.vehicle_runner import VehicleThread  # noqa: E402

pytestmark = pytest.mark.realtime




def _wait_for(predicate, timeout_s: float, period_s: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period_s)
    return predicate()


def test_that_mavsdk_connects_reads_telemetry_params_uploads_a_mission_and_flies_offboard():
    port = free_udp_port()
    vehicle = build_vehicle("full")
    transport = open_transport(f"udpout:127.0.0.1:{port}")
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    plugins = []
    try:
        assert int(sdk.add_any_connection(f"udpin://127.0.0.1:{port}")) == 0  # SUCCESS
        with VehicleThread(vehicle, [transport], RealTimeClock()) as runner:
            system = sdk.first_autopilot(timeout_s=10)
            assert system is not None, "MAVSDK did not discover the vehicle"
            telemetry, param = Telemetry(system), Param(system)
            action, mission, offboard = Action(system), MissionRaw(system), Offboard(system)
            plugins += [telemetry, param, action, mission, offboard]

            # telemetry: attitude and NED position match the vehicle's truth
            assert _wait_for(lambda: telemetry.attitude_euler().timestamp_us > 0, 5.0)
            att = telemetry.attitude_euler()
            assert abs(att.roll_deg) < 0.5 and abs(att.pitch_deg) < 0.5
            pos = telemetry.position_velocity_ned().position
            assert abs(pos.down_m - vehicle.truth().position_ned_m[2]) < 0.05
            assert _wait_for(lambda: telemetry.flight_mode() == FlightMode.POSCTL, 3.0)

            # parameters
            assert param.get_param_float("SIM_WIND_DIR") == pytest.approx(180.0)
            param.set_param_float("SIM_WIND_SPD", 1.5)
            assert vehicle.params.get("SIM_WIND_SPD") == pytest.approx(1.5)
            assert vehicle.wind_ned_mps[0] == pytest.approx(1.5)  # from the south: to north

            # arm
            action.arm()
            assert _wait_for(lambda: telemetry.armed(), 3.0)

            # a two-item mission, read back as uploaded
            home = vehicle.config
            items = [
                MissionItem(i, 6, 16, int(i == 0), 1, 0.0, 0.5, 0.0, float("nan"),
                            round((home.home_lat_deg + 1e-5 * (i + 1)) * 1e7),
                            round(home.home_lon_deg * 1e7), 3.0 + i, 0)
                for i in range(2)
            ]
            mission.upload_mission(items)
            back = mission.download_mission()
            assert [(b.seq, b.command, b.x, b.y, b.z) for b in back] == [
                (i.seq, i.command, i.x, i.y, i.z) for i in items]
            assert len(vehicle.mission) == 2

            # offboard position hop: up to 1.5 m, then 1 m north
            offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -1.5, 0.0))
            offboard.start()
            assert _wait_for(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD, 3.0)
            assert _wait_for(
                lambda: abs(telemetry.position_velocity_ned().position.down_m + 1.5) < 0.15, 10.0)
            offboard.set_position_ned(PositionNedYaw(1.0, 0.0, -1.5, 0.0))
            assert _wait_for(
                lambda: abs(telemetry.position_velocity_ned().position.north_m - 1.0) < 0.15,
                10.0)
            truth = vehicle.truth().position_ned_m
            assert math.hypot(truth[0] - 1.0, truth[2] + 1.5) < 0.3
            offboard.stop()
            assert vehicle.counters["failsafe_events"] == 0
            assert vehicle.counters["handler_errors"] == 0
            assert runner.error is None
    finally:
        for p in plugins:
            with contextlib.suppress(Exception):
                p.destroy()
        sdk.destroy()
        transport.close()


def test_that_mavsdk_waits_for_global_position_goes_to_returns_and_finishes_a_mission():
    """The PX4 personality as MAVSDK's examples use it: the "wait for global position" loop
    exits, goto_location, return_to_launch (at RTL_RETURN_ALT), a mission flown to
    ``is_mission_finished()``, an FTP call answered within 1 s, AUTOPILOT_VERSION's fields."""
    from interop_util import make_vehicle
    from mavsdk.plugins.ftp import Ftp
    from mavsdk.plugins.info import Info
    from mavsdk.plugins.mission import Mission, MissionItem, MissionPlan

    port = free_udp_port()
    vehicle = make_vehicle("px4")
    home = vehicle.missions.home
    transport = open_transport(f"udpout:127.0.0.1:{port}")
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    plugins = []

    def near(north_m, east_m, tol_m=1.0):
        p = vehicle.truth().position_ned_m
        return math.hypot(p[0] - north_m, p[1] - east_m) < tol_m

    try:
        assert int(sdk.add_any_connection(f"udpin://127.0.0.1:{port}")) == 0
        with VehicleThread(vehicle, [transport], RealTimeClock()) as runner:
            system = sdk.first_autopilot(timeout_s=10)
            assert system is not None
            telemetry, action, info = Telemetry(system), Action(system), Info(system)
            mission, ftp = Mission(system), Ftp(system)
            plugins += [telemetry, action, info, mission, ftp]

            # the standard loop: wait for a global position and a home position
            def position_ok():
                h = telemetry.health()
                return h.is_global_position_ok and h.is_home_position_ok and h.is_armable
            assert _wait_for(position_ok, 10.0)
            version = info.get_version()
            assert (version.flight_sw_major, version.flight_sw_minor) == (1, 14)
            ident = info.get_product()
            assert ident.vendor_id != 0 and ident.product_id != 0

            # FTP answers (here: the directory listing)
            listing = ftp.list_directory("@PARAM")
            assert any("param.pck" in str(d) for d in listing.entries), listing.entries

            action.arm()
            action.takeoff()  # MIS_TAKEOFF_ALT, 2.5 m
            assert _wait_for(lambda: abs(vehicle.truth().position_ned_m[2] + 2.5) < 0.2, 10.0)
            lat, lon = home.ne_to_latlon(10.0, 0.0)
            action.goto_location(lat, lon, home.alt_m + 4.0, 0.0)
            assert _wait_for(lambda: near(10.0, 0.0)
                             and abs(vehicle.truth().position_ned_m[2] + 4.0) < 0.3, 15.0)
            vehicle.set_param("MPC_LAND_SPEED", 2.0)
            action.set_return_to_launch_altitude(5.0)
            assert vehicle.params.get("RTL_RETURN_ALT") == pytest.approx(5.0)
            action.return_to_launch()
            assert _wait_for(lambda: vehicle.truth().position_ned_m[2] < -4.7, 5.0)
            assert _wait_for(lambda: not telemetry.armed(), 25.0)
            assert near(0.0, 0.0)

            # a mission to is_mission_finished()
            items = [MissionItem(*home.ne_to_latlon(n, e), 3.0, float("nan"), True,
                                 float("nan"), float("nan"), MissionItem.CameraAction.NONE,
                                 float("nan"), float("nan"), 0.5, float("nan"), float("nan"),
                                 MissionItem.VehicleAction.NONE)
                     for n, e in ((6.0, 0.0), (6.0, 6.0))]
            mission.upload_mission(MissionPlan(items))
            action.arm()
            mission.start_mission()
            assert _wait_for(mission.is_mission_finished, 30.0)
            assert near(6.0, 6.0)
            assert runner.error is None
            assert vehicle.counters["handler_errors"] == 0
    finally:
        for p in plugins:
            with contextlib.suppress(Exception):
                p.destroy()
        sdk.destroy()
        transport.close()
