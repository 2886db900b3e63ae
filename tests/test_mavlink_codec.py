"""links/mavlink.py against pymavlink used directly as the independent reference."""

from __future__ import annotations

import hashlib
import json
import math
import subprocess
import sys

import numpy as np
from pymavlink.dialects.v20 import common as ref

from links import mavlink as mv

KEY = bytes(range(1, 33))


class _Sink:
    def write(self, data) -> None:
        pass


def ref_mav(sysid=255, compid=190, key=None, timestamp=1000):
    m = ref.MAVLink(_Sink(), srcSystem=sysid, srcComponent=compid)
    m.robust_parsing = True
    if key is not None:
        m.signing.secret_key = key
        m.signing.sign_outgoing = True
        m.signing.timestamp = timestamp
    return m


def ref_parse(m, data: bytes):
    return [x for x in (m.parse_buffer(data) or []) if not isinstance(x, ref.MAVLink_bad_data)]


def test_that_encoded_frames_carry_the_explicit_source_ids_and_parse_in_pymavlink():
    codec = mv.MavlinkCodec(7, 42)
    frames = [codec.pack("ATTITUDE", time_boot_ms=1234, roll=0.1, pitch=-0.2, yaw=3.0,
                         rollspeed=0.01, pitchspeed=0.02, yawspeed=-0.03) for _ in range(3)]
    assert len(frames[0]) == 40  # MAVLink 2 ATTITUDE, FIELD_NOTES table
    parsed = [ref_parse(ref_mav(), f)[0] for f in frames]
    assert [p.get_seq() for p in parsed] == [0, 1, 2]
    for p in parsed:
        assert (p.get_srcSystem(), p.get_srcComponent()) == (7, 42)
        assert p.get_type() == "ATTITUDE"
        assert math.isclose(p.pitch, -0.2, rel_tol=1e-6) and p.time_boot_ms == 1234


def test_that_frames_packed_by_pymavlink_decode_to_the_same_fields():
    m = ref_mav(sysid=3, compid=1)
    data = b"".join([
        m.heartbeat_encode(2, 12, 129, 6 << 16, 4, 3).pack(m),
        m.param_value_encode(b"SIM_WIND_SPD", 4.5, 9, 40, 7).pack(m),
        m.set_position_target_local_ned_encode(10, 1, 1, 1, 0xDF8, 1.0, -2.0, -3.0, 0, 0, 0,
                                               0, 0, 0, 0.5, 0).pack(m),
    ])
    codec = mv.MavlinkCodec(1, 1)
    msgs = codec.decode(data)
    assert [x.get_type() for x in msgs] == ["HEARTBEAT", "PARAM_VALUE",
                                            "SET_POSITION_TARGET_LOCAL_NED"]
    assert msgs[0].custom_mode == 6 << 16 and msgs[0].get_srcSystem() == 3
    assert msgs[1].param_id == "SIM_WIND_SPD" and math.isclose(msgs[1].param_value, 4.5)
    assert (msgs[2].x, msgs[2].y, msgs[2].z) == (1.0, -2.0, -3.0)
    assert codec.counters["frames_received"] == 3


def test_that_bad_crc_truncated_unknown_and_junk_are_counted_never_raised():
    codec = mv.MavlinkCodec(1, 1)
    good = ref_mav().ping_encode(1, 2, 0, 0).pack(ref_mav())
    bad = bytearray(good)
    bad[-1] ^= 0xFF
    assert codec.decode(bytes(bad)) == []
    assert codec.counters["bad_crc"] == 1
    assert codec.decode(good[:-3]) == []
    assert codec.counters["truncated"] == 1
    # a v2 frame with a message id common.xml does not have (0xABCDEF)
    unknown = bytes([0xFD, 2, 0, 0, 0, 9, 9, 0xEF, 0xCD, 0xAB, 1, 2, 0, 0])
    assert codec.decode(unknown) == []
    assert codec.counters["unknown_id"] == 1
    msgs = codec.decode(b"\x00junk\x11" + good)
    assert len(msgs) == 1 and codec.counters["junk_bytes"] >= 1
    for blob in (b"", b"\xfd", b"\xfe\xff", bytes(300)):
        assert codec.decode(blob) == []


def test_that_outgoing_frames_are_signed_with_the_key():
    codec = mv.MavlinkCodec(1, 1, KEY, link_id=5)
    frame = codec.pack("PING", time_usec=9, seq=1, target_system=0, target_component=0)
    assert frame[2] & 1  # incompat flag SIGNED
    assert frame[-13] == 5
    assert hashlib.sha256(KEY + frame[:-6]).digest()[:6] == frame[-6:]
    receiver = ref_mav(key=KEY)
    assert [x.get_type() for x in ref_parse(receiver, frame)] == ["PING"]


def test_that_unsigned_badly_signed_and_replayed_frames_are_rejected_with_a_key():
    codec = mv.MavlinkCodec(1, 1, KEY)
    unsigned = ref_mav().ping_encode(1, 0, 0, 0).pack(ref_mav())
    assert codec.decode(unsigned) == []
    assert codec.counters["unsigned_rejected"] == 1
    wrong = ref_mav(key=bytes(32))
    assert codec.decode(wrong.ping_encode(1, 0, 0, 0).pack(wrong)) == []
    assert codec.counters["bad_signature"] == 1
    signer = ref_mav(key=KEY)
    f1 = signer.ping_encode(1, 0, 0, 0).pack(signer)
    f2 = signer.ping_encode(2, 1, 0, 0).pack(signer)
    assert len(codec.decode(f1)) == 1
    assert len(codec.decode(f2)) == 1
    assert codec.decode(f1) == []  # replay: timestamp not increasing on that stream
    assert codec.counters["replayed"] == 1
    # a forged frame with a far-future timestamp must not lock the stream out
    forged = bytearray(signer.ping_encode(3, 2, 0, 0).pack(signer))
    forged[-12:-6] = (2**47).to_bytes(6, "little")
    assert codec.decode(bytes(forged)) == []
    assert len(codec.decode(signer.ping_encode(4, 3, 0, 0).pack(signer))) == 1


def test_that_the_splitter_recovers_frames_from_an_arbitrarily_chunked_stream():
    rng = np.random.default_rng(3)
    m = ref_mav(key=KEY)
    plain = ref_mav()
    frames = []
    for i in range(60):
        src = m if i % 3 == 0 else plain
        frames.append(src.attitude_encode(i, 0.1, 0.2, 0.3, 0, 0, 0).pack(src))
        frames.append(plain.heartbeat_encode(2, 12, 0, 0, 3, 3).pack(plain, force_mavlink1=True))
    stream = b"\x01\x02" + b"".join(frames)
    cuts = np.sort(rng.choice(len(stream), 80, replace=False))
    splitter = mv.FrameSplitter()
    got = []
    for chunk in np.split(np.frombuffer(stream, dtype=np.uint8), cuts):
        got.extend(splitter.feed(chunk.tobytes()))
    assert got == frames
    assert splitter.skipped_bytes == 2 and splitter.pending_bytes == 0


def test_that_message_dicts_are_json_serialisable():
    codec = mv.MavlinkCodec(1, 1)
    msg = codec.decode(codec.pack(
        "AUTOPILOT_VERSION", capabilities=4, flight_sw_version=1, middleware_sw_version=0,
        os_sw_version=0, board_version=0, flight_custom_version=b"abc\x00\x00\x00\x00\x00",
        middleware_custom_version=bytes(8), os_custom_version=bytes(8), vendor_id=0,
        product_id=0, uid=5, uid2=bytes(range(18))))[0]
    d = mv.message_to_dict(msg)
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["mavpackettype"] == "AUTOPILOT_VERSION" and back["uid2"] == list(range(18))
    assert back["sysid"] == 1 and back["compid"] == 1
    nan_msg = codec.decode(codec.pack("ATTITUDE", time_boot_ms=0, roll=float("nan"), pitch=0.0,
                                      yaw=0.0, rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0))[0]
    assert mv.message_to_dict(nan_msg)["roll"] is None


def test_that_importing_the_codec_sets_no_environment_and_skips_mavutil():
    code = ("import os, sys; import links.mavlink as m; "
            "print('pymavlink.mavutil' in sys.modules, 'MAVLINK_DIALECT' in os.environ, "
            "'MAVLINK20' in os.environ, m.MAV_CMD_NAV_TAKEOFF, m.MAV_RESULT_ACCEPTED)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PATH": "/usr/bin:/bin"}).stdout.split()
    assert out == ["False", "False", "False", str(ref.MAV_CMD_NAV_TAKEOFF),
                   str(ref.MAV_RESULT_ACCEPTED)]
