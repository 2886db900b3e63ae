"""The protocol gaps of issue 13, in-process against the vehicle (no client process):
param.pck decoded by MAVProxy's own decoder, FTP NAKs, PARAM_EXT refused, REQUEST_MESSAGE for
every streamed message, MISSION_REQUEST and MISSION_REQUEST_INT both completing an upload,
ArduPilot's seq 0 = home, reboot, and the personalities' HEARTBEAT / mode encoding."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from MAVProxy.modules.lib import param_ftp  # in [dev]

from links import mavlink as mv
from sitl_plant.firmware.ftp import OP_ACK, OP_NAK
from sitl_plant.firmware_params import STREAM_PARAMS
from sitl_plant.params import load_vehicle
from sitl_plant.vehicle import Vehicle, VehicleConfig

_HDR = struct.Struct("<HBBBBBBI")


class Ground:
    def __init__(self, autopilot: str = "px4") -> None:
        params = load_vehicle(None)
        self.v = Vehicle(params, None, VehicleConfig(autopilot=autopilot, gps_streams=True),
                         rng=np.random.default_rng(0))
        self.codec = mv.MavlinkCodec(255, 190)

    def send(self, name: str, **fields) -> list:
        self.v.outgoing()
        self.v.handle_frame(self.codec.pack(name, **fields))
        return [m for f in self.v.outgoing() for m in self.codec.decode(f)]

    def command(self, cmd: int, *p: float) -> tuple[int, list]:
        p = list(p) + [0.0] * (7 - len(p))
        msgs = self.send("COMMAND_LONG", target_system=1, target_component=1, command=cmd,
                         confirmation=0, param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                         param5=p[4], param6=p[5], param7=p[6])
        acks = [m for m in msgs if m.get_type() == "COMMAND_ACK" and m.command == cmd]
        assert len(acks) == 1
        return acks[0].result, msgs

    def ftp(self, session: int, opcode: int, data: bytes = b"", offset: int = 0) -> list:
        payload = _HDR.pack(7, session, opcode, len(data), 0, 0, 0, offset) + data
        msgs = self.send("FILE_TRANSFER_PROTOCOL", target_network=0, target_system=1,
                         target_component=1, payload=list(payload.ljust(251, b"\x00")))
        return [_HDR.unpack(bytes(m.payload)[:12]) + (bytes(m.payload)[12:],)
                for m in msgs if m.get_type() == "FILE_TRANSFER_PROTOCOL"]


def test_that_param_pck_decodes_with_mavproxys_decoder_to_the_parameter_table():
    g = Ground("ardupilot")
    path = b"@PARAM/param.pck?withdefaults=1"
    (open_reply,) = g.ftp(42, 4, path)
    assert open_reply[1] == 42 and open_reply[2] == OP_ACK  # the client's session echoed
    size = struct.unpack("<I", open_reply[8][:4])[0]
    data = b""
    while len(data) < size:
        replies = g.ftp(42, 15, offset=len(data))
        assert all(r[2] == OP_ACK and r[1] == 42 for r in replies)
        for r in replies:
            data += r[8][:r[3]]
    assert g.ftp(42, 5, offset=size)[0][2] == OP_NAK  # EOF
    decoded = param_ftp.ftp_param_decode(data)
    got = {name.decode(): value for name, value, _ in decoded.params}
    want = g.v.params.as_dict()
    assert got.keys() == want.keys()
    for k, val in want.items():
        assert got[k] == pytest.approx(val, rel=1e-6)
    assert g.ftp(42, 1)[0][2] == OP_ACK  # terminate


def test_that_other_ftp_operations_and_param_ext_are_refused_at_once():
    g = Ground()
    for op in (6, 7, 8, 9, 10, 11, 12, 13):  # create, write, remove, mkdir, ... : read-only
        (r,) = g.ftp(3, op, b"/x")
        assert r[2] == OP_NAK
    assert g.ftp(3, 4, b"/no/such/file")[0][2] == OP_NAK
    assert g.ftp(3, 3, b"/nowhere")[0][2] == OP_NAK
    msgs = g.send("PARAM_EXT_SET", target_system=1, target_component=1, param_id=b"RTL_ALT",
                  param_value=b"1", param_type=9)
    (ack,) = [m for m in msgs if m.get_type() == "PARAM_EXT_ACK"]
    assert ack.param_result == 2  # PARAM_ACK_FAILED


def test_that_request_message_answers_every_streamed_message():
    g = Ground()
    g.v.advance(0.1)  # the GPS has sampled once
    for msg, _ in STREAM_PARAMS.values():
        if msg == "EKF_STATUS_REPORT":  # ArduPilot's; the PX4 personality sends ESTIMATOR_STATUS
            continue
        result, msgs = g.command(mv.MAV_CMD_REQUEST_MESSAGE, float(mv.message_id(msg)))
        assert result == mv.MAV_RESULT_ACCEPTED, msg
        assert msg in [m.get_type() for m in msgs], msg


@pytest.mark.parametrize("request_name", ["MISSION_REQUEST", "MISSION_REQUEST_INT"])
def test_that_an_upload_completes_with_either_item_request(request_name):
    g = Ground("ardupilot" if request_name == "MISSION_REQUEST" else "px4")
    home = g.v.missions.home
    msgs = g.send("MISSION_COUNT", target_system=1, target_component=1, count=3,
                  mission_type=0)
    for seq in range(3):
        (req,) = [m for m in msgs if m.get_type().startswith("MISSION_REQUEST")]
        assert req.get_type() == request_name and req.seq == seq
        lat, lon = home.ne_to_latlon(5.0 * seq, 0.0)
        if request_name == "MISSION_REQUEST":
            msgs = g.send("MISSION_ITEM", target_system=1, target_component=1, seq=seq,
                          frame=3, command=16, current=0, autocontinue=1, param1=0,
                          param2=0, param3=0, param4=0, x=lat, y=lon, z=4.0, mission_type=0)
        else:
            msgs = g.send("MISSION_ITEM_INT", target_system=1, target_component=1, seq=seq,
                          frame=6, command=16, current=0, autocontinue=1, param1=0,
                          param2=0, param3=0, param4=0, x=round(lat * 1e7),
                          y=round(lon * 1e7), z=4.0, mission_type=0)
    (ack,) = [m for m in msgs if m.get_type() == "MISSION_ACK"]
    assert ack.type == mv.MAV_MISSION_ACCEPTED
    first = g.v.mission[0]
    if request_name == "MISSION_REQUEST":  # ArduPilot: seq 0 is home, the mission starts at 1
        assert (first["x"], first["y"], first["z"]) == (
            round(home.lat_deg * 1e7), round(home.lon_deg * 1e7), home.alt_m)
        assert g.v.mission_current == 1
    else:
        assert first["z"] == 4.0 and g.v.mission_current == 0


def test_that_an_empty_ardupilot_mission_downloads_as_home():
    g = Ground("ardupilot")
    (count,) = [m for m in g.send("MISSION_REQUEST_LIST", target_system=1,
                                  target_component=1, mission_type=0)
                if m.get_type() == "MISSION_COUNT"]
    assert count.count == 1
    (item,) = [m for m in g.send("MISSION_REQUEST", target_system=1, target_component=1,
                                 seq=0, mission_type=0) if m.get_type() == "MISSION_ITEM"]
    assert item.x == pytest.approx(g.v.missions.home.lat_deg, abs=1e-5)


def test_that_reboot_restarts_the_firmware_and_is_denied_armed():
    g = Ground("ardupilot")
    assert g.command(mv.MAV_CMD_DO_SET_MODE, 1.0, 4.0)[0] == mv.MAV_RESULT_ACCEPTED  # GUIDED
    assert g.v.personality.mode_name(g.v.mode) == "GUIDED"
    assert g.command(mv.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)[0] == mv.MAV_RESULT_ACCEPTED
    assert g.command(246, 1.0)[0] == mv.MAV_RESULT_DENIED  # armed
    assert g.command(mv.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)[0] == mv.MAV_RESULT_ACCEPTED
    result, _ = g.command(246, 1.0)
    assert result == mv.MAV_RESULT_ACCEPTED
    assert "Rebooted" in g.v.statustexts
    assert g.v.personality.mode_name(g.v.mode) == "STABILIZE" and not g.v.armed


@pytest.mark.parametrize("autopilot, ap_id, boot_custom", [
    ("px4", mv.MAV_AUTOPILOT_PX4, 3 << 16), ("ardupilot", 3, 0)])
def test_that_the_heartbeat_says_which_autopilot(autopilot, ap_id, boot_custom):
    g = Ground(autopilot)
    g.v.advance(0.01)
    hb = [m for f in g.v.outgoing() for m in g.codec.decode(f) if m.get_type() == "HEARTBEAT"]
    assert hb and hb[0].autopilot == ap_id and hb[0].custom_mode == boot_custom


def test_that_orbit_and_global_setpoints_fly_where_they_say():
    """DO_ORBIT flies its circle; SET_POSITION_TARGET_GLOBAL_INT is a goto (ArduPilot GUIDED).
    References: the commanded centre / radius / target, against the truth."""
    from interop_util import make_vehicle

    g = Ground("ardupilot")
    g.v = make_vehicle("ardupilot")
    home = g.v.missions.home
    g.command(mv.MAV_CMD_DO_SET_MODE, 1.0, 4.0)
    g.command(mv.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert g.command(mv.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 4.0)[0] == mv.MAV_RESULT_ACCEPTED
    g.v.advance(8.0)
    assert abs(g.v.truth().position_ned_m[2] + 4.0) < 0.1
    lat, lon = home.ne_to_latlon(0.0, 0.0)
    result, _ = g.command(34, 3.0, 1.0, 0, float("nan"), lat, lon, home.alt_m + 4.0)
    assert result == mv.MAV_RESULT_ACCEPTED
    g.v.advance(5.0)
    radii = []
    for _ in range(40):
        g.v.advance(0.25)
        p = g.v.truth().position_ned_m
        radii.append(np.hypot(p[0], p[1]))
    assert np.abs(np.array(radii) - 3.0).max() < 0.3
    lat, lon = home.ne_to_latlon(-6.0, 4.0)
    g.send("SET_POSITION_TARGET_GLOBAL_INT", time_boot_ms=0, target_system=1, target_component=1,
           coordinate_frame=6, type_mask=0b0000111111111000, lat_int=round(lat * 1e7),
           lon_int=round(lon * 1e7), alt=5.0, vx=0, vy=0, vz=0, afx=0, afy=0, afz=0, yaw=0,
           yaw_rate=0)
    g.v.advance(8.0)
    np.testing.assert_allclose(g.v.truth().position_ned_m, [-6.0, 4.0, -5.0], atol=0.2)
    assert g.v.personality.mode_name(g.v.mode) == "GUIDED"
