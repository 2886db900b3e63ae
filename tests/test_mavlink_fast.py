"""The codec's fast path (links.mavlink.WireLayout, x25_crc) against pymavlink, byte for byte.

Every message of ``common`` that the fast path covers is packed with random field values by
both paths (the same sequence numbers), and decoded by both; hostile datagrams must leave the
same counters and messages either way.  pymavlink's pure-Python X.25 (``x25crc_slow``) is the
reference of the checksum.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from pymavlink.generator.mavcrc import x25crc_slow

from links import mavlink as mv

_INT_RANGES = {
    "uint8_t": (0, 2**8 - 1), "int8_t": (-2**7, 2**7 - 1), "uint16_t": (0, 2**16 - 1),
    "int16_t": (-2**15, 2**15 - 1), "uint32_t": (0, 2**32 - 1), "int32_t": (-2**31, 2**31 - 1),
    "uint64_t": (0, 2**64 - 1), "int64_t": (-2**63, 2**63 - 1),
    "uint8_t_mavlink_version": (0, 255),
}
FAST = sorted(name for name in (c.msgname for c in ref.mavlink_map.values())
              if mv.wire_layout(name) is not None)


def _value(rng: np.random.Generator, ftype: str):
    if ftype in ("float", "double"):
        r = rng.random()
        if r < 0.05:
            return math.nan
        if r < 0.08:
            return -math.inf
        return float(rng.normal() * 10.0 ** int(rng.integers(-3, 6)))
    lo, hi = _INT_RANGES[ftype]
    r = rng.random()
    if r < 0.1:
        return lo
    if r < 0.2:
        return hi
    if r < 0.4:
        return 0  # trailing zeros are cut from MAVLink 2 payloads
    return int(rng.integers(lo, hi, endpoint=True, dtype=np.uint64 if lo == 0 else np.int64))


def _fields(cls, rng: np.random.Generator, drop_extensions: bool = False) -> dict:
    out = {}
    for i, name in enumerate(cls.fieldnames):
        n = cls.array_lengths[cls.orders[i]]
        ftype = cls.fieldtypes[i]
        out[name] = [_value(rng, ftype) for _ in range(n)] if n else _value(rng, ftype)
    if drop_extensions:
        import inspect

        sig = inspect.signature(cls.__init__)
        for k, p in sig.parameters.items():
            if p.default is not inspect.Parameter.empty and rng.random() < 0.5:
                out.pop(k, None)
    return out


def test_that_the_checksum_is_pymavlinks_x25():
    rng = np.random.default_rng(1)
    for n in list(range(0, 40)) + [255, 280]:
        data = rng.integers(0, 256, n, dtype=np.uint8).tobytes()
        assert mv.x25_crc(data) == x25crc_slow(data).crc
        assert mv.x25_crc(data[n // 2:], x25crc_slow(data[:n // 2]).crc) == x25crc_slow(data).crc


def test_that_the_fast_path_covers_the_hot_messages():
    for name in ("HEARTBEAT", "ATTITUDE", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
                 "GLOBAL_POSITION_INT", "HIGHRES_IMU", "SERVO_OUTPUT_RAW",
                 "ACTUATOR_OUTPUT_STATUS", "SYS_STATUS", "BATTERY_STATUS", "COMMAND_LONG",
                 "COMMAND_ACK", "SET_ACTUATOR_CONTROL_TARGET", "SET_ATTITUDE_TARGET",
                 "SET_POSITION_TARGET_LOCAL_NED", "TIMESYNC", "PING", "MISSION_ITEM_INT"):
        assert name in FAST
    assert "STATUSTEXT" not in FAST and "PARAM_VALUE" not in FAST  # char arrays: pymavlink
    assert len(FAST) > 150


@pytest.mark.parametrize("seed", [0, 1])
def test_that_every_fast_message_packs_to_pymavlinks_bytes(seed):
    rng = np.random.default_rng(seed)
    fast, slow = mv.MavlinkCodec(7, 42), mv.MavlinkCodec(7, 42)
    for name in FAST:
        cls = mv.message_class(name)
        for k in range(8):
            fields = _fields(cls, rng, drop_extensions=k % 2 == 1)
            assert fast.pack(name, **fields) == slow.pack_pymavlink(name, **fields), name
    assert fast.counters == slow.counters


def test_that_bad_fields_fail_on_both_paths_and_leave_the_sequence_alone():
    fast, slow = mv.MavlinkCodec(1, 1), mv.MavlinkCodec(1, 1)
    ok = dict(time_boot_ms=1, roll=0.0, pitch=0.0, yaw=0.0, rollspeed=0.0, pitchspeed=0.0,
              yawspeed=0.0)
    for bad in (dict(ok, time_boot_ms=-1), dict(ok, roll="x"), dict(ok, nonsense=1),
                {k: v for k, v in ok.items() if k != "yaw"}):
        for pack in (fast.pack, slow.pack_pymavlink):
            with pytest.raises(Exception):  # noqa: B017 - pymavlink raises several types
                pack("ATTITUDE", **bad)
    assert fast.pack("ATTITUDE", **ok) == slow.pack_pymavlink("ATTITUDE", **ok)
    assert fast.counters == slow.counters and fast.counters["frames_sent"] == 1


def _same_message(a, b) -> None:
    assert a.get_type() == b.get_type()
    assert (a.get_srcSystem(), a.get_srcComponent(), a.get_seq()) == (
        b.get_srcSystem(), b.get_srcComponent(), b.get_seq())
    assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
    for name in a.get_fieldnames():
        va, vb = getattr(a, name), getattr(b, name)
        np.testing.assert_array_equal(np.asarray(va, dtype=object if isinstance(va, list)
                                                 and not va else None), np.asarray(vb))


def test_that_every_fast_message_decodes_as_pymavlink_decodes_it():
    rng = np.random.default_rng(2)
    tx = mv.MavlinkCodec(9, 8)
    fast, slow = mv.MavlinkCodec(1, 1), mv.MavlinkCodec(1, 1)
    for name in FAST:
        cls = mv.message_class(name)
        frames = [tx.pack_pymavlink(name, **_fields(cls, rng)) for _ in range(3)]
        for datagram in (frames[0], b"".join(frames)):  # one frame, and several in a datagram
            a, b = fast.decode(datagram), slow.decode_pymavlink(datagram)
            assert len(a) == len(b) >= 1
            for ma, mb in zip(a, b, strict=True):
                _same_message(ma, mb)
    assert fast.counters == slow.counters


def test_that_hostile_datagrams_count_the_same_on_both_paths():
    rng = np.random.default_rng(3)
    tx = mv.MavlinkCodec(9, 8)
    fast, slow = mv.MavlinkCodec(1, 1), mv.MavlinkCodec(1, 1)
    good = [tx.pack_pymavlink(n, **_fields(mv.message_class(n), rng))
            for n in ("ATTITUDE", "SET_ATTITUDE_TARGET", "COMMAND_LONG", "HEARTBEAT")]
    for k in range(3000):
        f = bytearray(good[k % len(good)])
        how = k % 6
        if how == 0:
            f[rng.integers(0, len(f))] ^= 1 << int(rng.integers(0, 8))  # a flipped bit
        elif how == 1:
            f = f[: rng.integers(1, len(f))]  # truncated
        elif how == 2:
            f = bytearray(rng.integers(0, 256, rng.integers(1, 60), dtype=np.uint8).tobytes())
        elif how == 3:
            f += good[0][:5]  # a good frame then a partial one
        elif how == 4:
            f[7] = 0xEE  # an id the dialect does not know (CRC no longer matches either)
        a, b = fast.decode(bytes(f)), slow.decode_pymavlink(bytes(f))
        assert [m.get_type() for m in a] == [m.get_type() for m in b]
        for ma, mb in zip(a, b, strict=True):
            _same_message(ma, mb)
    assert fast.counters == slow.counters


def test_that_pack_fields_is_pack_of_the_same_dict_and_leaves_it_alone():
    a, b = mv.MavlinkCodec(1, 1), mv.MavlinkCodec(1, 1)
    fields = {"time_boot_ms": 7, "roll": 0.1, "pitch": -0.2, "yaw": 3.0, "rollspeed": 0.0,
              "pitchspeed": -0.0, "yawspeed": 1e-9}
    before = dict(fields)
    for _ in range(3):
        assert a.pack_fields("ATTITUDE", fields) == b.pack("ATTITUDE", **fields)
    assert fields == before
    # the pymavlink path (a char-array message) through pack_fields too
    st = {"severity": 2, "text": b"hello", "id": 0, "chunk_seq": 0}
    assert a.pack_fields("STATUSTEXT", st) == b.pack("STATUSTEXT", **st)
