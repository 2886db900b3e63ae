"""Each firmware service (sitl_plant.firmware) alone, without a Vehicle.

Messages go in as pymavlink builds them and come out through a real ``MavlinkCodec``; what the
services emit is decoded by pymavlink's own parser (the independent reference), and checked
against the MAVLink micro-service sequences and PX4's mode encoding (px4_custom_mode.h).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref

from core.setpoints import MotorTarget, PositionTarget
from core.vehicle import load_vehicle
from links import mavlink as mv
from sitl_plant.firmware.commander import Commander, FlightMode
from sitl_plant.firmware.commands import ACCEPTED, CommandResult, CommandServer
from sitl_plant.firmware.geo import Home
from sitl_plant.firmware.link import Link
from sitl_plant.firmware.missions import MissionServer, StepKind
from sitl_plant.firmware.offboard import Offboard
from sitl_plant.firmware.params import ParamServer
from sitl_plant.firmware.sensing import SensorSuite
from sitl_plant.firmware.telemetry import TelemetryServer
from sitl_plant.firmware_params import ParamTable, build_specs
from sitl_plant.model import Truth
from sitl_plant.sensors import BatteryConfig, ImuConfig, MocapConfig, MotorSpeedConfig
from sitl_plant.vehicle import VEHICLE_COUNTERS


class _Sink:
    def write(self, data) -> None:
        pass


class Wire:
    """A ground station's view: builds messages with a header (sysid 255 / compid 190) and
    decodes what the service under test emitted with pymavlink."""

    def __init__(self) -> None:
        self.tx = ref.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
        self.rx = ref.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
        self.codec = mv.MavlinkCodec(1, 1)
        self.frames: list[bytes] = []

    def msg(self, m):
        """``m`` (a pymavlink message) as the vehicle's decoder hands it to a handler."""
        buf = m.pack(self.tx)
        (decoded,) = self.codec.decode(buf)
        return decoded

    def emit(self, name: str, **fields) -> None:
        self.frames.append(self.codec.pack(name, **fields))

    def received(self, name: str | None = None) -> list:
        out = []
        for f in self.frames:
            for m in self.rx.parse_buffer(f) or []:
                if name is None or m.get_type() == name:
                    out.append(m)
        self.frames = []
        return out


def _counters() -> dict[str, int]:
    return dict.fromkeys(VEHICLE_COUNTERS, 0)


def _truth(pos=(0.0, 0.0, -1.0), yaw_rad=0.0, vel=(0.0, 0.0, 0.0)) -> Truth:
    q = np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])
    return Truth(position_ned_m=np.array(pos, float), velocity_ned_mps=np.array(vel, float),
                 quaternion=q, euler_rad=np.array([0.0, 0.0, yaw_rad]),
                 rates_frd_rad_s=np.zeros(3), motor_speed_rad_s=np.zeros(4))


# ---- link -------------------------------------------------------------------------------------
def test_that_the_link_answers_ping_and_timesync_and_filters_targets():
    w = Wire()
    counters = _counters()
    codec = mv.MavlinkCodec(3, 1)
    link = Link(codec, counters, now_s=lambda: 2.5)
    link.handle_frame(w.tx.ping_encode(4242, 7, 0, 0).pack(w.tx))
    link.handle_frame(w.tx.timesync_encode(0, 99).pack(w.tx))
    seen = []
    link.register("PARAM_SET", seen.append)
    link.handle_frame(w.tx.param_set_encode(1, 1, b"X", 1.0, 9).pack(w.tx))  # sysid 1: not us
    link.handle_frame(w.tx.param_set_encode(3, 1, b"X", 1.0, 9).pack(w.tx))
    link.handle_frame(w.tx.mission_ack_encode(3, 1, 0).pack(w.tx))  # no handler registered
    w.frames = link.outgoing()
    pong, ts = w.received()
    assert (pong.get_type(), pong.time_usec, pong.seq) == ("PING", 4242, 7)
    assert (pong.target_system, pong.target_component, pong.get_srcSystem()) == (255, 190, 3)
    assert (ts.tc1, ts.ts1) == (2_500_000_000, 99)
    assert len(seen) == 1 and counters["not_for_us"] == 1 and counters["ignored_messages"] == 1
    assert counters["messages_handled"] == 3


def test_that_a_handler_that_raises_is_counted_not_raised():
    w = Wire()
    counters = _counters()
    link = Link(mv.MavlinkCodec(1, 1), counters, now_s=lambda: 0.0)

    def broken(m):
        raise RuntimeError("boom")

    link.register("PARAM_SET", broken)
    link.handle_frame(w.tx.param_set_encode(1, 1, b"X", 1.0, 9).pack(w.tx))
    link.handle_frame(b"\xfd\x09garbage")
    assert counters["handler_errors"] == 1
    link.status(ref.MAV_SEVERITY_INFO, "x" * 80)
    w.frames = link.outgoing()
    (text,) = w.received("STATUSTEXT")
    assert text.text == "x" * 50 and link.statustexts == ["x" * 80]


# ---- commands ---------------------------------------------------------------------------------
def test_that_commands_are_acknowledged_and_a_reply_follows_the_ack():
    w = Wire()
    counters = _counters()
    server = CommandServer(w.emit, counters, now_s=lambda: 1.0)
    calls = []
    server.register(ref.MAV_CMD_REQUEST_MESSAGE, lambda p, t: CommandResult(
        ACCEPTED.result, lambda: w.emit("HEARTBEAT", type=2, autopilot=12, base_mode=0,
                                        custom_mode=0, system_status=3, mavlink_version=3)))
    server.register(ref.MAV_CMD_NAV_LAND, lambda p, t: calls.append((p, t)) or ACCEPTED)
    server.on_command_long(w.msg(w.tx.command_long_encode(1, 1, ref.MAV_CMD_REQUEST_MESSAGE,
                                                          0, 0, 0, 0, 0, 0, 0, 0)))
    server.on_command_int(w.msg(w.tx.command_int_encode(1, 1, 0, ref.MAV_CMD_NAV_LAND, 0, 0,
                                                        1, 2, 3, 4, 473977420, 85455940, 5.5)))
    server.on_command_long(w.msg(w.tx.command_long_encode(1, 1, 31337, 0, 0, 0, 0, 0, 0, 0, 0)))
    ack1, hb, ack2, ack3 = w.received()
    assert (ack1.get_type(), ack1.command, ack1.result) == (
        "COMMAND_ACK", ref.MAV_CMD_REQUEST_MESSAGE, ref.MAV_RESULT_ACCEPTED)
    assert hb.get_type() == "HEARTBEAT"  # after its ACK
    assert (ack1.target_system, ack1.target_component) == (255, 190)
    assert ack3.result == ref.MAV_RESULT_UNSUPPORTED and ack2.result == ref.MAV_RESULT_ACCEPTED
    (p, t), = calls
    assert p[:4] == [1, 2, 3, 4] and t == 1.0 and p[6] == pytest.approx(5.5)
    assert p[4] == pytest.approx(47.397742) and p[5] == pytest.approx(8.545594)
    assert counters["commands_accepted"] == 2 and counters["unsupported_command"] == 1


# ---- parameters -------------------------------------------------------------------------------
def test_that_the_param_server_lists_reads_sets_and_reports_changes():
    w = Wire()
    counters = _counters()
    changes = []
    table = ParamTable(build_specs(load_vehicle()))
    server = ParamServer(table, w.emit, counters, lambda n, v: changes.append((n, v)))
    server.on_param_request_list(w.msg(w.tx.param_request_list_encode(1, 1)))
    server.on_param_request_list(w.msg(w.tx.param_request_list_encode(1, 1)))  # no extra work
    for k in range(len(table)):  # streamed incrementally, a few per tick
        server.tick(k * 0.004)
    values = w.received("PARAM_VALUE")
    assert [v.param_index for v in values] == list(range(len(table)))
    assert {v.param_count for v in values} == {len(table)}
    assert {v.param_id for v in values} == set(table.names())
    server.on_param_request_read(w.msg(w.tx.param_request_read_encode(1, 1, b"NAV_ACC_RAD",
                                                                      -1)))
    (v,) = w.received("PARAM_VALUE")
    assert (v.param_id, v.param_value, v.param_type) == ("NAV_ACC_RAD", 0.5,
                                                        ref.MAV_PARAM_TYPE_REAL32)
    server.on_param_set(w.msg(w.tx.param_set_encode(1, 1, b"COM_OF_LOSS_T", 1e6, 9)))
    server.on_param_set(w.msg(w.tx.param_set_encode(1, 1, b"COM_OF_LOSS_T", math.nan, 9)))
    server.on_param_set(w.msg(w.tx.param_set_encode(1, 1, b"NOPE", 1.0, 9)))
    server.on_param_set(w.msg(w.tx.param_set_encode(1, 1, b"COM_OF_LOSS_T", 60.0, 9)))
    a, b, c = w.received("PARAM_VALUE")
    assert a.param_value == 0.5 and b.param_value == 0.5  # out of range, non-finite: refused
    assert c.param_value == 60.0  # the range's end is inside
    assert changes == [("COM_OF_LOSS_T", 60.0)]
    assert counters["param_rejected"] == 2 and counters["unknown_param"] == 1


# ---- offboard ---------------------------------------------------------------------------------
def _offboard(counters, truth=None, controller=True):
    accepted = []
    ob = Offboard(counters, now_s=lambda: 3.0, truth=lambda: truth or _truth(),
                  max_motor_voltage_v=lambda: 12.0, has_controller=lambda: controller,
                  on_accept=lambda target, t: accepted.append((target, t)))
    return ob, accepted


def test_that_offboard_clips_motor_setpoints_and_rejects_non_finite_ones():
    w = Wire()
    counters = _counters()
    ob, accepted = _offboard(counters)
    ob.on_set_actuator_control_target(w.msg(w.tx.set_actuator_control_target_encode(
        0, 0, 1, 1, [0.5, 1.5, -0.2, 0.25, 0, 0, 0, 0])))
    ob.on_set_actuator_control_target(w.msg(w.tx.set_actuator_control_target_encode(
        0, 0, 1, 1, [math.nan, 0, 0, 0, 0, 0, 0, 0])))
    ((target, t),) = accepted
    assert isinstance(target, MotorTarget) and t == 3.0
    np.testing.assert_allclose(target.volts, [6.0, 12.0, 0.0, 3.0])
    assert counters["clamped_setpoint"] == 1 and counters["invalid_setpoint"] == 1
    assert ob.fresh(3.4, 0.5) and not ob.fresh(3.6, 0.5)


def test_that_a_body_frame_velocity_is_turned_by_the_yaw():
    w = Wire()
    counters = _counters()
    ob, accepted = _offboard(counters, truth=_truth(yaw_rad=math.pi / 2))
    mask = 0b111 | (0b111 << 6) | 1024  # velocity only, yaw ignored
    ob.on_set_position_target_local_ned(w.msg(w.tx.set_position_target_local_ned_encode(
        0, 1, 1, ref.MAV_FRAME_BODY_NED, mask, 0, 0, 0, 1.0, 0.0, 0.0, 0, 0, 0, 0, 0)))
    ((target, _),) = accepted
    assert isinstance(target, PositionTarget) and target.position_ned_m is None
    np.testing.assert_allclose(target.velocity_ned_mps, [0.0, 1.0, 0.0], atol=1e-12)  # east
    ob2, acc2 = _offboard(_counters(), controller=False)
    ob2.on_set_position_target_local_ned(w.msg(w.tx.set_position_target_local_ned_encode(
        0, 1, 1, ref.MAV_FRAME_LOCAL_NED, 0, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0)))
    assert acc2 == [] and ob2.counters["rejected_no_controller"] == 1


# ---- commander --------------------------------------------------------------------------------
class _Rig:
    """Commander + offboard + missions wired as the vehicle wires them, around a settable truth
    and clock."""

    def __init__(self) -> None:
        self.t = 0.0
        self.tr = _truth(pos=(0.0, 0.0, 0.0))
        self.w = Wire()
        self.counters = _counters()
        self.table = ParamTable(build_specs(load_vehicle()))
        self.texts: list[str] = []
        now = lambda: self.t  # noqa: E731
        self.offboard = Offboard(self.counters, now, lambda: self.tr, lambda: 12.0,
                                 lambda: True, lambda target, t: self.commander.on_setpoint(
                                     target, t))
        self.missions = MissionServer(self.w.emit, lambda s, x: self.texts.append(x),
                                      self.counters, now, Home(47.0, 8.0, 400.0),
                                      lambda: 0.5, lambda: self.commander.mission_active,
                                      lambda: self.commander.on_mission_cleared())
        self.commander = Commander(self.counters, now, lambda s, x: self.texts.append(x),
                                   self.table.get, lambda: self.tr, lambda: 0.0, 400.0,
                                   self.offboard, self.missions)

    def setpoint(self) -> None:
        self.offboard.accept(MotorTarget(np.full(4, 6.0)))


def test_that_modes_are_encoded_as_px4_encodes_them():
    # px4_custom_mode.h: custom_mode = main_mode << 16 | sub_mode << 24
    assert FlightMode.OFFBOARD.custom_mode == 0x00060000
    assert FlightMode.POSCTL.custom_mode == 0x00030000
    assert FlightMode.AUTO_MISSION.custom_mode == 0x04040000
    assert FlightMode.AUTO_LOITER.custom_mode == 0x03040000
    assert FlightMode.AUTO_LAND.custom_mode == 0x06040000
    assert FlightMode.AUTO_TAKEOFF.custom_mode == 0x02040000
    assert FlightMode.from_px4(4, 0) is FlightMode.AUTO_LOITER
    assert FlightMode.from_px4(7, 0) is None


def test_that_offboard_arming_needs_a_fresh_setpoint_and_loss_triggers_the_failsafe():
    r = _Rig()
    c = r.commander
    flags = ref.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    assert c.cmd_set_mode([flags, 6, 0, 0, 0, 0, 0], r.t).result == ref.MAV_RESULT_DENIED
    r.setpoint()
    assert c.cmd_set_mode([flags, 6, 0, 0, 0, 0, 0], r.t) == ACCEPTED
    r.t = 1.0  # the setpoint is now 1 s old (COM_OF_LOSS_T 0.5 s)
    assert c.cmd_arm_disarm([1, 0, 0, 0, 0, 0, 0], r.t).result == ref.MAV_RESULT_DENIED
    r.setpoint()
    assert c.cmd_arm_disarm([1, 0, 0, 0, 0, 0, 0], r.t) == ACCEPTED and c.armed
    assert c.base_mode() & ref.MAV_MODE_FLAG_SAFETY_ARMED
    r.tr = _truth(pos=(0.0, 0.0, -2.0))
    r.t = 1.4
    c.supervise(r.t)
    assert not c.failsafe
    r.t = 1.6
    c.supervise(r.t)
    assert c.failsafe and c.reported_mode is FlightMode.AUTO_LAND
    assert c.system_status() == ref.MAV_STATE_CRITICAL and r.counters["failsafe_events"] == 1
    target = c.active_target(r.t)
    assert target.position_ned_m is None and target.velocity_ned_mps[2] == 0.5  # COM_OBL_DESC
    r.setpoint()
    assert not c.failsafe and c.mode is FlightMode.OFFBOARD
    assert r.texts == ["Armed", "Failsafe: setpoints lost, descending",
                       "Setpoints regained, failsafe cleared"]


def test_that_takeoff_ramps_up_and_completes_into_loiter():
    r = _Rig()
    c = r.commander
    assert c.cmd_takeoff([0] * 6 + [math.nan], 0.0).result == ref.MAV_RESULT_TEMPORARILY_REJECTED
    c.cmd_arm_disarm([1, 0, 0, 0, 0, 0, 0], 0.0)
    assert c.cmd_takeoff([0] * 6 + [math.nan], 0.0) == ACCEPTED  # MIS_TAKEOFF_ALT 2.5 m
    assert c.active_target(1.0).position_ned_m[2] == pytest.approx(-1.0)  # 1 m/s
    assert c.active_target(9.0).position_ned_m[2] == pytest.approx(-2.5)
    r.tr = _truth(pos=(0.0, 0.0, -2.45))
    c.supervise(3.0)
    assert c.mode is FlightMode.AUTO_LOITER and r.texts[-1] == "Takeoff complete"


# ---- missions ---------------------------------------------------------------------------------
def _item(w: Wire, seq: int, frame: int, cmd: int, x: int, y: int, z: float, p2: float = 0.0):
    return w.msg(w.tx.mission_item_int_encode(1, 1, seq, frame, cmd, 0, 1, 0, p2, 0, 0, x, y, z,
                                              0))


def test_that_a_mission_uploads_as_the_protocol_says_and_requests_are_repeated():
    r = _Rig()
    ms, w = r.missions, r.w
    ms.on_mission_count(w.msg(w.tx.mission_count_encode(1, 1, 2, 0)))
    assert [(m.get_type(), m.seq) for m in w.received()] == [("MISSION_REQUEST_INT", 0)]
    for k in range(1, 7):  # retried every 1 s, five times, then cancelled
        ms.tick(k * 1.01)
    got = w.received()
    assert [m.get_type() for m in got] == ["MISSION_REQUEST_INT"] * 5 + ["MISSION_ACK"]
    assert got[-1].type == ref.MAV_MISSION_OPERATION_CANCELLED
    ms.on_mission_count(w.msg(w.tx.mission_count_encode(1, 1, 2, 0)))
    ms.on_mission_item_int(_item(w, 0, ref.MAV_FRAME_LOCAL_NED, ref.MAV_CMD_NAV_WAYPOINT,
                                 10_000, 0, -2.0))
    ms.on_mission_item_int(_item(w, 1, ref.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 ref.MAV_CMD_NAV_LAND, 0, 0, 0.0))
    got = w.received()  # (the STATUSTEXT goes through the status sink, not emit)
    assert [(m.get_type(), getattr(m, "seq", None)) for m in got] == [
        ("MISSION_REQUEST_INT", 0), ("MISSION_REQUEST_INT", 1), ("MISSION_ACK", None),
        ("MISSION_CURRENT", 0)]
    assert got[2].type == ref.MAV_MISSION_ACCEPTED
    assert r.texts == ["Mission accepted: 2 items"] and len(ms.mission) == 2
    assert got[-1].mission_state == ref.MISSION_STATE_NOT_STARTED


def test_that_mission_progress_flies_reaches_and_lands():
    r = _Rig()
    ms, w = r.missions, r.w
    home = ms.home
    ms.on_mission_count(w.msg(w.tx.mission_count_encode(1, 1, 3, 0)))
    # 1e-5 deg of latitude north of home is 1.1132 m (WGS-84 equatorial radius, 111 319.49 m/deg)
    ms.on_mission_item_int(_item(w, 0, ref.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 ref.MAV_CMD_NAV_WAYPOINT, int(round((home.lat_deg + 1e-5) * 1e7)),
                                 int(round(home.lon_deg * 1e7)), 3.0))
    ms.on_mission_item_int(_item(w, 1, ref.MAV_FRAME_LOCAL_NED, ref.MAV_CMD_DO_CHANGE_SPEED,
                                 0, 0, 0.0))
    ms.on_mission_item_int(_item(w, 2, ref.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                                 ref.MAV_CMD_NAV_LAND, 0, 0, 0.0))
    w.received()
    step = ms.progress(np.array([0.0, 0.0, 0.0]))
    assert step.kind is StepKind.GOTO
    np.testing.assert_allclose(step.target_ned_m, [1.1131949, 0.0, -3.0], atol=1e-6)
    assert w.received() == []
    step = ms.progress(np.array([1.0, 0.0, -3.0]))  # within NAV_ACC_RAD
    assert [(m.get_type(), m.seq) for m in w.received()] == [("MISSION_ITEM_REACHED", 0),
                                                            ("MISSION_CURRENT", 1)]
    assert ms.progress(np.zeros(3)).kind is StepKind.NONE  # not a NAV item: skipped
    assert [m.seq for m in w.received("MISSION_CURRENT")] == [2]
    assert ms.progress(np.zeros(3)).kind is StepKind.LAND
    assert [m.seq for m in w.received("MISSION_ITEM_REACHED")] == [2]


# ---- telemetry --------------------------------------------------------------------------------
class _State:
    t_s = 0.0
    volts = np.full(4, 6.0)

    def __init__(self) -> None:
        self.vehicle_params = load_vehicle()
        self._truth = _truth(pos=(1.0, 2.0, -3.0), yaw_rad=0.3)

    def truth(self) -> Truth:
        return self._truth


def _telemetry():
    r = _Rig()
    state = _State()
    params = ParamServer(r.table, r.w.emit, r.counters)
    sensors = SensorSuite(ImuConfig(), MocapConfig(), MotorSpeedConfig(), BatteryConfig(),
                          state.vehicle_params, np.random.default_rng(0), np.zeros(3))
    sensors.sample(0.0, state.truth(), state.volts, 0.004, 9.81)
    tel = TelemetryServer(r.w.emit, params, r.commander, sensors, state, r.w.codec.counters,
                          Home(47.0, 8.0, 400.0), 1, 1.0, 0.004, r.missions.emit_current)
    params.on_change = lambda name, v: name.startswith("SR_") and tel.on_rate_changed(name)
    return tel, r.w, params


def _counts(w: Wire) -> dict[str, int]:
    counts: dict[str, int] = {}
    for m in w.received():
        counts[m.get_type()] = counts.get(m.get_type(), 0) + 1
    return counts


def test_that_streams_go_out_at_their_rates_and_follow_rate_requests():
    tel, w, params = _telemetry()
    for k in range(1, 501):  # 2 s of 250 Hz ticks
        tel.tick(k * 0.004)
    counts = _counts(w)
    for stream, (msg, rate) in {"SR_ATTITUDE": ("ATTITUDE", 50), "SR_ATT_QUAT": (
            "ATTITUDE_QUATERNION", 10), "SR_GLOBAL_POS": ("GLOBAL_POSITION_INT", 5),
            "SR_SYS_STATUS": ("SYS_STATUS", 1)}.items():
        assert params.get(stream) == rate
        assert counts[msg] == pytest.approx(2 * rate, abs=1)
    assert counts["HEARTBEAT"] == 3  # at 0.004 s (the first tick), 1 s and 2 s
    assert tel.cmd_message_interval([ref.MAVLINK_MSG_ID_ATTITUDE, 1e5, 0, 0, 0, 0, 0], 2.0) \
        == ACCEPTED
    # (ALTITUDE is a stream since issue 13; ODOMETRY is not sent)
    assert tel.cmd_message_interval([ref.MAVLINK_MSG_ID_ODOMETRY, 1e5, 0, 0, 0, 0, 0],
                                    2.0).result == ref.MAV_RESULT_DENIED
    tel.on_request_data_stream(w.msg(w.tx.request_data_stream_encode(1, 1, 1, 4, 0)))  # off
    for k in range(501, 1001):
        tel.tick(k * 0.004)
    counts = _counts(w)
    assert params.get("SR_ATTITUDE") == 10.0 and counts["ATTITUDE"] == pytest.approx(20, abs=1)
    assert "HIGHRES_IMU" not in counts and params.get("SR_HIGHRES_IMU") == 0.0


def test_that_stream_content_reports_the_sensors_and_the_flat_earth_position():
    tel, w, _ = _telemetry()
    s = tel.sensors
    tel.emit_stream("GLOBAL_POSITION_INT", 0.0)
    tel.emit_stream("LOCAL_POSITION_NED", 0.0)
    tel.emit_stream("SERVO_OUTPUT_RAW", 0.0)
    gp, lp, servo = w.received()
    n, e, d = s.mocap_reading.position_ned_m
    assert (lp.x, lp.y, lp.z) == pytest.approx((n, e, d), abs=1e-6)
    # 1 m north is 1 / 111 319.49 deg of latitude (flat earth on the WGS-84 equatorial radius)
    assert gp.lat == round((47.0 + n / 111319.4908) * 1e7)
    assert gp.lon == round((8.0 + e / (111319.4908 * math.cos(math.radians(47.0)))) * 1e7)
    assert gp.relative_alt == round(-d * 1000) and gp.alt == round((400.0 - d) * 1000)
    assert servo.servo1_raw == round(1000 + 1000 * 6.0 / tel.state.vehicle_params.
                                     max_motor_voltage_v)


def test_that_the_motor_setpoint_clip_is_numpys_bit_for_bit():
    from sitl_plant.firmware.offboard import _clip01

    rng = np.random.default_rng(0)
    specials = [0.0, -0.0, 1.0, -1e-300, 1e-300, 1.0 + 2**-52, 1.0 - 2**-53, -5.0, 7.0]
    rows = rng.normal(0.5, 0.7, (5000, 4))
    rows[:200] = rng.choice(specials, (200, 4))
    for row in rows:
        ref_row = np.clip(row, 0.0, 1.0)
        mine = np.array([_clip01(float(c)) for c in row])
        assert ref_row.tobytes() == mine.tobytes(), row  # signs of zeros included
