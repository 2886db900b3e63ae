"""The SITL vehicle in lockstep (sim time, no sockets): flight, modes, setpoints, failsafe,
parameters, missions, signing.  The ground side is pymavlink (tests/vehicle_client.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle, px4_mode

from core.rotations import quat_to_euler

KEY = bytes.fromhex("a1" * 32)
TAKEOFF = ref.MAV_CMD_NAV_TAKEOFF
NAN = float("nan")


def airborne(model="full", **config):
    v = make_vehicle(model, **config)
    g = LockstepGcs(v)
    g.run(0.2)
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_ACCEPTED
    g.run(6.0)
    return v, g


@pytest.mark.parametrize("model", ["full", "thesis"])
def test_that_it_goes_up_on_takeoff_and_hovers_level_in_lockstep(model):
    v, g = airborne(model)
    takeoff_alt_m = v.params.spec("MIS_TAKEOFF_ALT").default
    g.run(2.0)
    tr = v.truth()
    assert tr.position_ned_m[2] == pytest.approx(-takeoff_alt_m, abs=0.1)
    assert np.hypot(*tr.position_ned_m[:2]) < 0.05
    assert np.max(np.abs(np.degrees(tr.euler_rad[:2]))) < 1.0
    assert abs(tr.velocity_ned_mps[2]) < 0.05
    # telemetry reports the same state as the truth (float32 on the wire)
    lp = g.of_type("LOCAL_POSITION_NED")[-1]
    assert lp.z == pytest.approx(tr.position_ned_m[2], abs=0.02)
    gp = g.of_type("GLOBAL_POSITION_INT")[-1]
    assert gp.relative_alt == pytest.approx(takeoff_alt_m * 1000, abs=100)
    assert gp.alt - gp.relative_alt == pytest.approx(v.config.home_alt_m * 1000, abs=1)
    hb = g.last_heartbeat()
    assert hb.type == ref.MAV_TYPE_QUADROTOR and hb.autopilot == ref.MAV_AUTOPILOT_PX4
    assert hb.base_mode & ref.MAV_MODE_FLAG_SAFETY_ARMED
    assert px4_mode(hb.custom_mode) == (4, 3)  # AUTO LOITER after takeoff
    ext = g.of_type("EXTENDED_SYS_STATE")[-1]
    assert ext.landed_state == ref.MAV_LANDED_STATE_IN_AIR


def test_that_land_descends_and_disarms_on_touchdown():
    v, g = airborne()
    assert g.command(ref.MAV_CMD_NAV_LAND) == ref.MAV_RESULT_ACCEPTED
    g.run(1.0)
    assert px4_mode(g.last_heartbeat().custom_mode) == (4, 6)
    land_speed = v.params.spec("MPC_LAND_SPEED").default
    assert v.truth().velocity_ned_mps[2] == pytest.approx(land_speed, abs=0.15)
    g.run(6.0)
    assert not v.armed
    assert abs(v.truth().position_ned_m[2]) < 0.02
    assert any("Landed" in s.text for s in g.of_type("STATUSTEXT"))
    assert not g.last_heartbeat().base_mode & ref.MAV_MODE_FLAG_SAFETY_ARMED
    assert g.of_type("EXTENDED_SYS_STATE")[-1].landed_state == ref.MAV_LANDED_STATE_ON_GROUND


def test_that_offboard_needs_a_fresh_setpoint_and_then_flies_position_setpoints():
    v = make_vehicle()
    g = LockstepGcs(v)
    g.run(0.1)
    assert g.set_mode(6) == ref.MAV_RESULT_DENIED  # no setpoint yet (as PX4)
    target = (2.0, 1.0, -2.0)
    g.position_setpoint(*target)
    assert g.set_mode(6) == ref.MAV_RESULT_ACCEPTED
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    g.run(10.0, step_s=0.05, each=lambda t: g.position_setpoint(*target))
    np.testing.assert_allclose(v.truth().position_ned_m, target, atol=0.15)
    assert px4_mode(g.last_heartbeat().custom_mode) == (6, 0)
    assert v.counters["failsafe_events"] == 0


def test_that_the_failsafe_triggers_after_the_loss_timeout_and_recovers():
    v = make_vehicle()
    g = LockstepGcs(v)
    hold = (0.0, 0.0, -3.0)
    g.position_setpoint(*hold)
    g.set_mode(6)
    g.arm()
    g.run(6.0, step_s=0.05, each=lambda t: g.position_setpoint(*hold))
    assert v.truth().position_ned_m[2] == pytest.approx(-3.0, abs=0.1)
    g.position_setpoint(*hold)  # the last one
    t_last = v.t_s
    timeout_s = 0.5  # COM_OF_LOSS_T default
    g.run(timeout_s - 0.02, step_s=0.004)
    assert not v.failsafe
    g.run(0.03, step_s=0.004)
    assert v.failsafe
    texts = [s for s in g.of_type("STATUSTEXT") if s.severity == ref.MAV_SEVERITY_CRITICAL]
    assert texts and "setpoints lost" in texts[-1].text
    g.run(1.5)
    assert px4_mode(g.last_heartbeat().custom_mode) == (4, 6)  # reported as AUTO LAND
    assert v.truth().velocity_ned_mps[2] > 0.3  # descending
    assert v.truth().position_ned_m[2] > -3.0 + 0.3
    assert v.t_s - t_last > timeout_s
    g.run(6.0, step_s=0.05, each=lambda t: g.position_setpoint(*hold))
    assert not v.failsafe and v.armed
    assert v.truth().position_ned_m[2] == pytest.approx(-3.0, abs=0.15)
    assert px4_mode(g.last_heartbeat().custom_mode) == (6, 0)
    assert v.counters["failsafe_events"] == 1
    assert any("regained" in s.text for s in g.of_type("STATUSTEXT"))


def test_that_the_failsafe_lands_and_disarms_when_setpoints_never_return():
    v = make_vehicle()
    g = LockstepGcs(v)
    g.position_setpoint(0, 0, -1.5)
    g.set_mode(6)
    g.arm()
    g.run(4.0, step_s=0.05, each=lambda t: g.position_setpoint(0, 0, -1.5))
    g.run(8.0)
    assert not v.armed and abs(v.truth().position_ned_m[2]) < 0.02


def actuator(g, controls):
    g.send(g.mav.set_actuator_control_target_encode(0, 0, 1, 1, list(controls) + [0.0] * 4))


def test_that_motor_setpoints_are_scaled_to_the_maximum_voltage_and_clamped():
    v = make_vehicle(controller=False)
    g = LockstepGcs(v)
    vmax = v.vehicle_params.max_motor_voltage_v
    actuator(g, [0.1, 0.2, 0.3, 0.4])
    assert g.set_mode(6) == ref.MAV_RESULT_ACCEPTED and g.arm() == ref.MAV_RESULT_ACCEPTED
    g.run(0.02)
    np.testing.assert_allclose(v.volts, [0.1 * vmax, 0.2 * vmax, 0.3 * vmax, 0.4 * vmax])
    actuator(g, [1.7, -0.2, 0.5, 0.5])
    g.run(0.02)
    np.testing.assert_allclose(v.volts, [vmax, 0.0, 0.5 * vmax, 0.5 * vmax])
    assert v.counters["clamped_setpoint"] == 1
    actuator(g, [NAN, 0.5, 0.5, 0.5])
    g.run(0.02)
    np.testing.assert_allclose(v.volts, [vmax, 0.0, 0.5 * vmax, 0.5 * vmax])
    assert v.counters["invalid_setpoint"] == 1
    # SERVO_OUTPUT_RAW: 1000 + 1000 * V / Vmax us; ACTUATOR_OUTPUT_STATUS: volts then rad/s
    g.run(0.2)
    servo = g.of_type("SERVO_OUTPUT_RAW")[-1]
    assert (servo.servo1_raw, servo.servo2_raw, servo.servo3_raw) == (2000, 1000, 1500)
    act = g.of_type("ACTUATOR_OUTPUT_STATUS")[-1]
    assert act.actuator[0] == pytest.approx(vmax) and act.actuator[1] == 0.0
    assert act.actuator[4] > act.actuator[6] > act.actuator[5] >= 0.0
    # the motors' steady speed at 0.5 Vmax is the positive root of (3-65)
    g.run(3.0, each=lambda t: actuator(g, [0.5] * 4))
    omega_ss = float(v.vehicle_params.steady_speed_rad_s(0.5 * vmax))
    np.testing.assert_allclose(v.truth().motor_speed_rad_s, omega_ss, rtol=1e-3)


def test_that_attitude_setpoints_are_tracked_by_the_onboard_controller():
    v, g = airborne()
    hover_norm = v.controller.last_attitude_demand.thrust_norm
    roll = math.radians(5.0)
    q = [math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0]

    def send(t):
        g.send(g.mav.set_attitude_target_encode(0, 1, 1, 0b0000_0111, q, 0, 0, 0, hover_norm))

    send(0)
    g.set_mode(6)
    g.run(1.0, step_s=0.02, each=send)
    att = quat_to_euler(v.truth().quaternion)
    assert math.degrees(att[0]) == pytest.approx(5.0, abs=0.5)
    assert v.truth().velocity_ned_mps[1] > 0.3  # rolled right: accelerating east
    mark = v.counters["invalid_setpoint"]
    g.send(g.mav.set_attitude_target_encode(0, 1, 1, 0b0000_0111, [NAN, 0, 0, 0], 0, 0, 0, 0.5))
    g.send(g.mav.set_attitude_target_encode(0, 1, 1, 0b0000_0111, [0, 0, 0, 0], 0, 0, 0, 0.5))
    assert v.counters["invalid_setpoint"] == mark + 2


def test_that_setting_sim_wind_changes_the_wind_and_the_vehicle_leans_into_it():
    v, g = airborne()
    speed, from_deg = 6.0, 90.0  # from the east: blows towards the west
    assert g.set_param("SIM_WIND_SPD", speed)[-1].param_value == pytest.approx(speed)
    assert g.set_param("SIM_WIND_DIR", from_deg)[-1].param_value == pytest.approx(from_deg)
    np.testing.assert_allclose(v.wind_ned_mps, [0.0, -speed, 0.0], atol=1e-9)
    g.run(8.0)
    p = v.vehicle_params
    drag_n = 0.5 * p.air_density_kg_m3 * p.drag_area_horizontal_m2 * speed**2
    lean_deg = math.degrees(math.atan2(drag_n, p.mass_kg * p.gravity_mps2))
    roll_deg = math.degrees(v.truth().euler_rad[0])
    assert roll_deg == pytest.approx(lean_deg, abs=0.6)  # right wing down, pushing east
    assert np.hypot(*v.truth().position_ned_m[:2]) < 0.3


def test_that_parameters_list_read_and_set_follow_the_protocol():
    v = make_vehicle()
    g = LockstepGcs(v)
    g.send(g.mav.param_request_list_encode(1, 1))
    g.run(0.5)  # the list is streamed a few values per tick
    values = g.of_type("PARAM_VALUE")
    n = values[0].param_count
    assert sorted(p.param_index for p in values) == list(range(n))
    assert all(len(p.param_id) <= 16 and p.param_type == ref.MAV_PARAM_TYPE_REAL32
               for p in values)
    by_name = {p.param_id: p.param_value for p in values}
    assert by_name["VEH_MASS_KG"] == pytest.approx(v.vehicle_params.mass_kg)
    assert by_name["COM_OF_LOSS_T"] == pytest.approx(0.5)
    one = g.read_param("SIM_WIND_DIR")[0]
    assert one.param_value == 180.0 and 0 <= one.param_index < n
    mark = len(g.received)
    g.send(g.mav.param_request_read_encode(1, 1, b"", one.param_index))
    assert g.of_type("PARAM_VALUE", mark)[0].param_id == "SIM_WIND_DIR"
    mark = len(g.received)
    assert g.set_param("COM_OF_LOSS_T", 1e6)[-1].param_value == 0.5  # out of range: refused
    assert any("COM_OF_LOSS_T" in t.text and "outside" in t.text
               for t in g.of_type("STATUSTEXT", mark))
    assert g.set_param("COM_OF_LOSS_T", NAN)[-1].param_value == 0.5  # refused, unchanged
    assert g.set_param("NO_SUCH_PARAM", 1.0) == []
    assert v.counters["unknown_param"] == 1 and v.counters["param_rejected"] == 2
    # a physical parameter reaches the plant
    g.set_param("VEH_MASS_KG", 0.8)
    assert v.vehicle_params.mass_kg == pytest.approx(0.8)


def test_that_stream_rates_follow_set_message_interval_and_request_data_stream():
    v = make_vehicle()
    g = LockstepGcs(v)
    assert g.command(ref.MAV_CMD_SET_MESSAGE_INTERVAL, ref.MAVLINK_MSG_ID_ATTITUDE,
                     1e6 / 10) == ref.MAV_RESULT_ACCEPTED
    assert g.command(ref.MAV_CMD_SET_MESSAGE_INTERVAL, ref.MAVLINK_MSG_ID_HIGHRES_IMU,
                     -1) == ref.MAV_RESULT_ACCEPTED
    mark = len(g.received)
    g.run(2.0)
    assert len(g.of_type("ATTITUDE", mark)) == pytest.approx(20, abs=1)
    assert g.of_type("HIGHRES_IMU", mark) == []
    assert len(g.of_type("HEARTBEAT", mark)) == pytest.approx(2, abs=1)
    g.send(g.mav.request_data_stream_encode(1, 1, 0, 4, 1))  # MAVProxy's request
    mark = len(g.received)
    g.run(2.0)
    for name in ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU"):
        assert len(g.of_type(name, mark)) == pytest.approx(8, abs=1)
    assert g.command(ref.MAV_CMD_SET_MESSAGE_INTERVAL, 9999, 1000) == ref.MAV_RESULT_DENIED


def test_that_the_default_downlink_fits_a_250_kbps_radio_with_margin():
    v = make_vehicle()
    g = LockstepGcs(v)
    g.run(5.0)
    rate_bps = 8 * sum(len(f) for f in g.raw_frames) / 5.0
    assert rate_bps < 0.5 * 250_000
    assert len(g.of_type("ATTITUDE")) == pytest.approx(250, abs=2)  # 50 Hz
    assert len(g.of_type("SYS_STATUS")) <= 6 and len(g.of_type("BATTERY_STATUS")) <= 6


def test_that_ping_timesync_and_requests_are_answered():
    v = make_vehicle()
    g = LockstepGcs(v)
    g.run(1.0)
    (pong,) = g.ping(9)
    assert pong.time_usec == 123456 + 9 and pong.target_system == 255
    assert pong.target_component == 190
    mark = len(g.received)
    g.send(g.mav.timesync_encode(0, 777))
    (ts,) = g.of_type("TIMESYNC", mark)
    assert ts.ts1 == 777 and ts.tc1 == int(round(v.t_s * 1e9))
    mark = len(g.received)
    assert g.command(ref.MAV_CMD_REQUEST_MESSAGE,
                     ref.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == ref.MAV_RESULT_ACCEPTED
    (ver,) = g.of_type("AUTOPILOT_VERSION", mark)
    for bit in (ref.MAV_PROTOCOL_CAPABILITY_MISSION_INT,
                ref.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
                ref.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
                ref.MAV_PROTOCOL_CAPABILITY_MAVLINK2, ref.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT):
        assert ver.capabilities & bit
    assert g.command(ref.MAV_CMD_REQUEST_MESSAGE,
                     ref.MAVLINK_MSG_ID_HOME_POSITION) == ref.MAV_RESULT_ACCEPTED
    home = g.of_type("HOME_POSITION")[-1]
    assert home.latitude == round(v.config.home_lat_deg * 1e7)
    assert g.command(ref.MAV_CMD_DO_FENCE_ENABLE, 1) == ref.MAV_RESULT_UNSUPPORTED
    assert g.command(ref.MAV_CMD_NAV_TAKEOFF) == ref.MAV_RESULT_TEMPORARILY_REJECTED  # disarmed


def test_that_a_vehicle_with_another_system_id_ignores_commands_for_system_1():
    v = make_vehicle(system_id=2)
    g = LockstepGcs(v, target=1)
    assert g.arm() is None and not v.armed
    assert v.counters["not_for_us"] == 1
    g.target = 2
    assert g.arm() == ref.MAV_RESULT_ACCEPTED and v.armed
    g.run(1.0)
    assert g.last_heartbeat().get_srcSystem() == 2


def test_that_with_a_key_unsigned_commands_are_rejected_and_signed_ones_accepted():
    v = make_vehicle(signing_key=KEY)
    unsigned = LockstepGcs(v)
    signed = LockstepGcs(v, key=KEY)
    assert unsigned.arm() is None and not v.armed
    assert v.codec.counters["unsigned_rejected"] == 1
    wrong = LockstepGcs(v, key=bytes(32))
    assert wrong.arm() is None and not v.armed
    assert v.codec.counters["bad_signature"] == 1
    arm_frame = signed.frame(signed.mav.command_long_encode(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    v.handle_frame(arm_frame)
    acks = [a for a in signed.collect() if a.get_type() == "COMMAND_ACK"]
    assert v.armed and acks and acks[0].result == ref.MAV_RESULT_ACCEPTED
    assert acks[0]._signed  # verified by pymavlink with the key
    assert signed.command(400, 0) == ref.MAV_RESULT_ACCEPTED and not v.armed
    v.handle_frame(arm_frame)  # replayed
    assert not v.armed and v.codec.counters["replayed"] == 1
    # setpoints too
    mark = v.counters["messages_handled"]
    unsigned.position_setpoint(0, 0, -1)
    assert v.counters["messages_handled"] == mark


def test_that_with_no_controller_attitude_and_position_setpoints_are_refused():
    v = make_vehicle(controller=False)
    g = LockstepGcs(v)
    g.position_setpoint(0, 0, -1)
    g.send(g.mav.set_attitude_target_encode(0, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5))
    assert v.counters["rejected_no_controller"] == 2
    assert g.set_mode(6) == ref.MAV_RESULT_DENIED


def _upload(g, items):
    """The MAVLink mission upload, driven by the vehicle's requests (pymavlink messages)."""
    mark = len(g.received)
    g.send(g.mav.mission_count_encode(1, 1, len(items), 0))
    served = 0
    while True:
        reqs = g.of_type("MISSION_REQUEST_INT", mark)
        acks = g.of_type("MISSION_ACK", mark)
        if acks:
            return acks[-1].type, served
        assert reqs, "vehicle asked for nothing"
        seq = reqs[-1].seq
        mark = len(g.received)
        g.send(g.mav.mission_item_int_encode(1, 1, seq, *items[seq], 0))
        served += 1


def _download(g):
    mark = len(g.received)
    g.send(g.mav.mission_request_list_encode(1, 1, 0))
    (count,) = g.of_type("MISSION_COUNT", mark)
    out = []
    for seq in range(count.count):
        mark = len(g.received)
        g.send(g.mav.mission_request_int_encode(1, 1, seq, 0))
        (item,) = g.of_type("MISSION_ITEM_INT", mark)
        out.append(item)
    g.send(g.mav.mission_ack_encode(1, 1, ref.MAV_MISSION_ACCEPTED, 0))
    return out


def _items(v):
    lat0, lon0 = round(v.config.home_lat_deg * 1e7), round(v.config.home_lon_deg * 1e7)
    rel = ref.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    wp = ref.MAV_CMD_NAV_WAYPOINT
    # ~1.1 m north, then ~0.75 m east of that, 2 m up; the last lands
    return [
        (rel, ref.MAV_CMD_NAV_TAKEOFF, 1, 1, 0.0, 0.0, 0.0, NAN, lat0, lon0, 2.0),
        (rel, wp, 0, 1, 0.0, 0.3, 0.0, NAN, lat0 + 100, lon0, 2.0),
        (rel, wp, 0, 1, 0.0, 0.3, 0.0, NAN, lat0 + 100, lon0 + 100, 2.0),
        (rel, ref.MAV_CMD_NAV_LAND, 0, 1, 0.0, 0.0, 0.0, NAN, lat0 + 100, lon0 + 100, 0.0),
    ]


def test_that_a_mission_uploads_reads_back_and_clears():
    v = make_vehicle()
    g = LockstepGcs(v)
    items = _items(v)
    result, served = _upload(g, items)
    assert result == ref.MAV_MISSION_ACCEPTED and served == len(items)
    back = _download(g)
    assert [(b.frame, b.command, b.x, b.y, b.z) for b in back] == [
        (i[0], i[1], i[8], i[9], i[10]) for i in items]
    assert [b.seq for b in back] == list(range(len(items)))
    assert back[1].param2 == pytest.approx(0.3)
    mark = len(g.received)
    g.send(g.mav.mission_clear_all_encode(1, 1, 0))
    assert g.of_type("MISSION_ACK", mark)[-1].type == ref.MAV_MISSION_ACCEPTED
    assert _download(g) == []


def test_that_a_lost_item_request_is_repeated():
    v = make_vehicle()
    g = LockstepGcs(v)
    g.send(g.mav.mission_count_encode(1, 1, 2, 0))
    mark = len(g.received)
    g.run(1.5)  # ignore the request: the vehicle asks again after 1 s
    assert [r.seq for r in g.of_type("MISSION_REQUEST_INT", mark)] == [0]


def test_that_auto_mission_flies_the_items_and_reports_them_reached():
    v = make_vehicle()
    g = LockstepGcs(v)
    items = _items(v)
    assert _upload(g, items)[0] == ref.MAV_MISSION_ACCEPTED
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.set_mode(4, 4) == ref.MAV_RESULT_ACCEPTED
    g.run(25.0, step_s=0.05)
    reached = [r.seq for r in g.of_type("MISSION_ITEM_REACHED")]
    assert reached == [0, 1, 2, 3]
    north = (100e-7 * math.pi / 180) * 6378137.0  # 100e-7 deg of latitude, flat earth
    np.testing.assert_allclose(v.truth().position_ned_m[:1], [north], atol=0.35)
    assert not v.armed  # landed at the end
