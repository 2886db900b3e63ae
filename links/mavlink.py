"""MAVLink 2 encoding and decoding: the project's only door to pymavlink.

The dialect is fixed and explicit: ``pymavlink.dialects.v20.common`` (MAVLink 2, ``common.xml``).
``mavutil`` is never imported here (it sets ``os.environ['MAVLINK_DIALECT']`` on import), and no
environment variable is read.

* ``MavlinkCodec(system_id, component_id, signing_key=None)`` packs messages with explicit source
  ids (pymavlink's default 255/0 makes MAVSDK ignore a vehicle) and a per-codec sequence number,
  and decodes byte strings (one datagram or several whole frames) into messages without ever
  raising: bad CRC, truncated frames, unknown message ids and junk bytes are counted in
  ``codec.counters``.
* Signing (MAVLink 2, ``sha256(key + frame)[:6]``): with a key every outgoing frame is signed and
  every incoming frame must be signed with that key and carry a timestamp that increases per
  stream ``(link_id, sysid, compid)``; unsigned, badly signed and replayed frames are rejected and
  counted (``unsigned_rejected``, ``bad_signature``, ``replayed``).  The timestamp is in units of
  10 us since 2015-01-01; give ``signing_time_s`` (a function returning seconds since the Unix
  epoch, e.g. ``RealTimeClock.wall_time_s``) so it follows the wall clock as the spec asks.
  Verification is done here rather than by pymavlink, whose check records a stream's timestamp
  before checking the signature (so one forged frame could lock a stream out).  With a
  ``signing_state`` (``links.signing_state.SigningState``, a file) the last timestamps survive
  a restart, so a frame captured before it cannot be replayed after it.
  ``SignedPeerFilter(key)`` is the same check on a raw datagram, for a ``udpin`` transport's
  ``peer_filter``: only an authenticated, fresh frame moves the reply address.
* A fast path (``WireLayout``): ``pack`` and ``decode`` pack / unpack the payload with one
  precompiled ``struct.Struct`` per message (pymavlink's own wire format and CRC extra), build
  the MAVLink 2 header and the X.25 CRC here (``x25_crc``: stdlib ``binascii``), and skip
  pymavlink's per-byte parser.  It covers unsigned frames of messages without char arrays; the
  rest (signing, MAVLink 1, char arrays, anything malformed) takes pymavlink's path, so the
  bytes and the counters are the same either way (``tests/test_mavlink_fast.py`` compares them
  over random field values).  ``pack_pymavlink`` / ``decode_pymavlink`` are the reference
  paths (``gcs bench vehicle`` times both).
* ``FrameSplitter`` cuts a byte stream (serial) into whole v1/v2 frames by their length fields,
  without checking CRCs.
* ``message_to_dict`` gives a JSON-able dict (bytes -> list of ints, non-finite floats -> None).
* Constants (``MAV_CMD_*``, ``MAV_RESULT_*``, ``MAV_MODE_FLAG_*``, ``MAVLINK_MSG_ID_*``, ...)
  are re-exported: ``from links import mavlink as mav; mav.MAV_CMD_COMPONENT_ARM_DISARM``.
"""

from __future__ import annotations

import binascii
import hashlib
import inspect
import math
import operator
import struct
from collections.abc import Callable, Iterable
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as _common

# Types ---------------------------------------------------------------------------------------
MavlinkMessage = _common.MAVLink_message
MAVLinkMessage = MavlinkMessage

PROTOCOL_MARKER_V1 = 0xFE
PROTOCOL_MARKER_V2 = 0xFD
HEADER_LEN_V1 = 6
HEADER_LEN_V2 = 10
CRC_LEN = 2
SIGNATURE_LEN = 13
IFLAG_SIGNED = 0x01
#: 2015-01-01T00:00:00Z in Unix seconds: the epoch of MAVLink signing timestamps.
SIGNING_EPOCH_UNIX_S = 1420070400
#: a new stream may start at most one minute behind our own signing time (the spec's rule)
NEW_STREAM_WINDOW_TICKS = 60 * 100_000

# Counter names of MavlinkCodec.counters (all start at 0).
COUNTER_NAMES = (
    "frames_sent",
    "bytes_sent",
    "frames_received",
    "bytes_received",
    "bad_crc",
    "truncated",
    "unknown_id",
    "junk_bytes",
    "bad_frame",
    "unsigned_rejected",
    "bad_signature",
    "replayed",
    "encode_errors",
)


def __getattr__(name: str):
    """Re-export the dialect's upper-case constants (MAV_CMD_*, MAV_RESULT_*, MAVLINK_MSG_ID_*)."""
    if name.isupper() and hasattr(_common, name):
        return getattr(_common, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# Explicit re-exports of the constants the project uses most (the rest via __getattr__).
MAV_TYPE_QUADROTOR = _common.MAV_TYPE_QUADROTOR
MAV_TYPE_GCS = _common.MAV_TYPE_GCS
MAV_AUTOPILOT_PX4 = _common.MAV_AUTOPILOT_PX4
MAV_AUTOPILOT_INVALID = _common.MAV_AUTOPILOT_INVALID
MAV_STATE_STANDBY = _common.MAV_STATE_STANDBY
MAV_STATE_ACTIVE = _common.MAV_STATE_ACTIVE
MAV_STATE_CRITICAL = _common.MAV_STATE_CRITICAL
MAV_MODE_FLAG_SAFETY_ARMED = _common.MAV_MODE_FLAG_SAFETY_ARMED
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = _common.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
MAV_MODE_FLAG_STABILIZE_ENABLED = _common.MAV_MODE_FLAG_STABILIZE_ENABLED
MAV_MODE_FLAG_GUIDED_ENABLED = _common.MAV_MODE_FLAG_GUIDED_ENABLED
MAV_MODE_FLAG_AUTO_ENABLED = _common.MAV_MODE_FLAG_AUTO_ENABLED
MAV_RESULT_ACCEPTED = _common.MAV_RESULT_ACCEPTED
MAV_RESULT_TEMPORARILY_REJECTED = _common.MAV_RESULT_TEMPORARILY_REJECTED
MAV_RESULT_DENIED = _common.MAV_RESULT_DENIED
MAV_RESULT_UNSUPPORTED = _common.MAV_RESULT_UNSUPPORTED
MAV_RESULT_FAILED = _common.MAV_RESULT_FAILED
MAV_CMD_COMPONENT_ARM_DISARM = _common.MAV_CMD_COMPONENT_ARM_DISARM
MAV_CMD_NAV_TAKEOFF = _common.MAV_CMD_NAV_TAKEOFF
MAV_CMD_NAV_LAND = _common.MAV_CMD_NAV_LAND
MAV_CMD_NAV_WAYPOINT = _common.MAV_CMD_NAV_WAYPOINT
MAV_CMD_DO_SET_MODE = _common.MAV_CMD_DO_SET_MODE
MAV_CMD_SET_MESSAGE_INTERVAL = _common.MAV_CMD_SET_MESSAGE_INTERVAL
MAV_CMD_REQUEST_MESSAGE = _common.MAV_CMD_REQUEST_MESSAGE
MAV_PARAM_TYPE_REAL32 = _common.MAV_PARAM_TYPE_REAL32
MAV_FRAME_LOCAL_NED = _common.MAV_FRAME_LOCAL_NED
MAV_FRAME_BODY_NED = _common.MAV_FRAME_BODY_NED
MAV_FRAME_GLOBAL_RELATIVE_ALT_INT = _common.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MAV_MISSION_TYPE_MISSION = _common.MAV_MISSION_TYPE_MISSION
MAV_MISSION_ACCEPTED = _common.MAV_MISSION_ACCEPTED
MAV_SEVERITY_INFO = _common.MAV_SEVERITY_INFO
MAV_SEVERITY_WARNING = _common.MAV_SEVERITY_WARNING
MAV_SEVERITY_CRITICAL = _common.MAV_SEVERITY_CRITICAL


#: ArduPilot-dialect messages the SITL's ArduPilot personality sends (not in ``common``); they
#: are encoded and decoded like common ones, every other ardupilotmega message stays unknown
ARDUPILOT_MESSAGES = {193: "EKF_STATUS_REPORT"}


def _ardupilotmega():
    """pymavlink's ardupilotmega dialect, imported on first use (~30 ms, for one message)."""
    from pymavlink.dialects.v20 import ardupilotmega

    return ardupilotmega


def message_class(name_or_id: str | int):
    """The pymavlink class of a message by name (``"HEARTBEAT"``) or id, or None."""
    if isinstance(name_or_id, int):
        cls = _common.mavlink_map.get(name_or_id)
        if cls is None and name_or_id in ARDUPILOT_MESSAGES:
            cls = _ardupilotmega().mavlink_map.get(name_or_id)
        return cls
    cls = getattr(_common, f"MAVLink_{name_or_id.lower()}_message", None)
    if cls is None and name_or_id in ARDUPILOT_MESSAGES.values():
        cls = getattr(_ardupilotmega(), f"MAVLink_{name_or_id.lower()}_message", None)
    return cls


def message_id(name: str) -> int | None:
    """Numeric id of a message name, or None if ``common`` has no such message."""
    cls = message_class(name)
    return None if cls is None else int(cls.id)


def message_name(msg_id: int) -> str | None:
    cls = message_class(msg_id)
    return None if cls is None else str(cls.msgname)


def signing_timestamp(unix_time_s: float) -> int:
    """MAVLink signing timestamp (10 us ticks since 2015-01-01) of a Unix time."""
    return max(0, int((unix_time_s - SIGNING_EPOCH_UNIX_S) * 100_000))


def frame_is_signed(frame: bytes) -> bool:
    return len(frame) > 2 and frame[0] == PROTOCOL_MARKER_V2 and bool(frame[2] & IFLAG_SIGNED)


def frame_source(frame: bytes) -> tuple[int, int] | None:
    """(sysid, compid) from a frame header, or None if too short."""
    if len(frame) >= HEADER_LEN_V2 and frame[0] == PROTOCOL_MARKER_V2:
        return frame[5], frame[6]
    if len(frame) >= HEADER_LEN_V1 and frame[0] == PROTOCOL_MARKER_V1:
        return frame[3], frame[4]
    return None


def frame_length(header: bytes) -> int | None:
    """Total length of the frame whose first 3 bytes are given (None: not a frame start)."""
    if len(header) < 3:
        return None
    if header[0] == PROTOCOL_MARKER_V2:
        n = HEADER_LEN_V2 + header[1] + CRC_LEN
        return n + SIGNATURE_LEN if header[2] & IFLAG_SIGNED else n
    if header[0] == PROTOCOL_MARKER_V1:
        return HEADER_LEN_V1 + header[1] + CRC_LEN
    return None


def _jsonable(value):
    if isinstance(value, bytes | bytearray):
        return list(value)
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


def message_to_dict(msg: MavlinkMessage, with_header: bool = True) -> dict:
    """A JSON-able dict of a message: ``mavpackettype``, its fields, and (optionally) the
    header's ``sysid``/``compid``/``seq``.  Char arrays become str, byte arrays lists of ints,
    NaN / inf become None."""
    d: dict = {"mavpackettype": msg.get_type()}
    for name in msg.get_fieldnames():
        d[name] = _jsonable(msg.format_attr(name))
    if with_header:
        try:
            d["sysid"] = int(msg.get_srcSystem())
            d["compid"] = int(msg.get_srcComponent())
            d["seq"] = int(msg.get_seq())
        except (AttributeError, TypeError):
            pass
    return d


# ---- the fast path ---------------------------------------------------------------------------
_REV8 = bytes(int(f"{i:08b}"[::-1], 2) for i in range(256))
_HEADER_V2 = struct.Struct("<BBBBBBBHB")
_CRC = struct.Struct("<H")


def x25_crc(data: bytes, crc: int = 0xFFFF) -> int:
    """MAVLink's X.25 checksum (CRC-16/MCRF4XX: the CCITT polynomial, reflected, init 0xFFFF)
    of ``data``.  ``binascii.crc_hqx`` computes the unreflected CCITT CRC in C; the reflected
    CRC of a message is the bit-reversed unreflected CRC of its bit-reversed bytes."""
    r = binascii.crc_hqx(data.translate(_REV8), (_REV8[crc & 0xFF] << 8) | _REV8[crc >> 8])
    return (_REV8[r & 0xFF] << 8) | _REV8[r >> 8]


@dataclass(frozen=True)
class WireLayout:
    """How one message class goes on the wire (from the dialect: field order, types, arrays,
    CRC extra), for packing and unpacking without building pymavlink objects on the way out."""

    cls: type
    msg_id: int
    crc_extra: bytes
    struct: struct.Struct
    #: declared-order field names; wire order as (name, array length or 0)
    names: frozenset
    wire: tuple
    defaults: dict
    #: for decoding: per declared field, (first wire value, array length or 0)
    unpack_plan: tuple
    id_tail: bytes
    #: the wire-order values of a complete field dict, in C
    getter: Callable
    #: wire-order positions of the array fields, with their lengths
    arrays: tuple
    #: for decoding a message without arrays: the declared-order values of the unpacked
    #: tuple, in C (None: the message has arrays, ``unpack_plan`` builds its arguments)
    args_getter: Callable | None = None

    @classmethod
    def of(cls, msg_cls) -> WireLayout | None:
        """The layout of ``msg_cls``, or None when it has char arrays (pymavlink's path)."""
        if "s" in msg_cls.unpacker.format or "c" in msg_cls.unpacker.format:
            return None
        lengths = list(msg_cls.array_lengths)
        wire = tuple((n, lengths[i]) for i, n in enumerate(msg_cls.ordered_fieldnames))
        sig = inspect.signature(msg_cls.__init__)
        defaults = {k: p.default for k, p in sig.parameters.items()
                    if p.default is not inspect.Parameter.empty}
        len_map = [max(1, n) for n in lengths]
        plan = []
        for order in msg_cls.orders:
            tip = sum(len_map[:order])
            plan.append((tip, lengths[order]))
        mid = int(msg_cls.id)
        names = [n for n, _ in wire]
        getter = operator.itemgetter(*names) if len(names) > 1 else (
            lambda d, k=names[0]: (d[k],))
        arrays = tuple((i, n) for i, (_, n) in enumerate(wire) if n)
        args_getter = None
        if not arrays:
            tips = [tip for tip, _ in plan]
            args_getter = operator.itemgetter(*tips) if len(tips) > 1 else (
                lambda t, k=tips[0]: (t[k],))
        return cls(msg_cls, mid, bytes([msg_cls.crc_extra]), msg_cls.unpacker,
                   frozenset(msg_cls.fieldnames), wire, defaults, tuple(plan),
                   struct.pack("<HB", mid & 0xFFFF, mid >> 16), getter, arrays, args_getter)

    def payload(self, fields: dict) -> bytes:
        """The payload of a message with ``fields`` (raises as pymavlink would: KeyError for
        a missing field, struct.error / TypeError / IndexError for a bad value)."""
        try:
            values = self.getter(fields)
        except KeyError:  # extension fields left out: their defaults
            values = tuple(fields[n] if n in fields else self.defaults[n] for n, _ in self.wire)
        if not self.arrays:
            return self.struct.pack(*values)
        flat: list = []
        start = 0
        for i, n in self.arrays:
            flat.extend(values[start:i])
            v = values[i]
            flat.extend([v[k] for k in range(n)])
            start = i + 1
        flat.extend(values[start:])
        return self.struct.pack(*flat)

    def message(self, payload: bytes):
        """A pymavlink message object of the payload (zero-padded / cut to the full size)."""
        size = self.struct.size
        if len(payload) < size:
            payload = payload + bytes(size - len(payload))
        t = self.struct.unpack(payload[:size])
        if self.args_getter is not None:
            return self.cls(*self.args_getter(t))
        args = [t[tip] if n == 0 else list(t[tip:tip + n]) for tip, n in self.unpack_plan]
        return self.cls(*args)


_LAYOUTS_BY_NAME: dict[str, WireLayout | None] = {}
_LAYOUTS_BY_ID: dict[int, WireLayout | None] = {}


def wire_layout(name_or_id: str | int) -> WireLayout | None:
    """The cached fast-path layout of a message (None: unknown, or pymavlink's path)."""
    table = _LAYOUTS_BY_NAME if isinstance(name_or_id, str) else _LAYOUTS_BY_ID
    try:
        return table[name_or_id]
    except KeyError:
        pass
    cls = message_class(name_or_id)
    lay = None if cls is None else WireLayout.of(cls)
    table[name_or_id] = lay
    return lay


class _NullFile:
    def write(self, data) -> None:  # pragma: no cover - never called (we pack, not send)
        pass


@dataclass(frozen=True)
class Decoded:
    """One decoded message with what the codec knows of its frame."""

    msg: MavlinkMessage
    signed: bool
    link_id: int | None


class MavlinkCodec:
    """Encode and decode MAVLink 2 ``common`` messages for one endpoint (sysid, compid).

    ``accept_unsigned`` lists message ids accepted unsigned even when a key is set (default none;
    the spec suggests RADIO_STATUS as a candidate).  Signing ``link_id`` is ours on outgoing
    frames.  Never raises on input; see ``counters``."""

    def __init__(
        self,
        system_id: int,
        component_id: int,
        signing_key: bytes | None = None,
        *,
        link_id: int = 0,
        signing_time_s: Callable[[], float] | None = None,
        accept_unsigned: Iterable[int] = (),
        signing_state=None,
    ) -> None:
        if not (0 <= system_id <= 255 and 0 <= component_id <= 255):
            raise ValueError(f"system/component ids must be 0..255, got {system_id}/{component_id}")
        if signing_key is not None and len(signing_key) != 32:
            raise ValueError(f"signing key must be 32 bytes, got {len(signing_key)}")
        self.system_id = int(system_id)
        self.component_id = int(component_id)
        self.signing_key = None if signing_key is None else bytes(signing_key)
        self._signing_time_s = signing_time_s
        self.accept_unsigned = frozenset(int(i) for i in accept_unsigned)
        self._tx = _common.MAVLink(_NullFile(), srcSystem=self.system_id,
                                   srcComponent=self.component_id)
        self._rx = _common.MAVLink(_NullFile(), srcSystem=self.system_id,
                                   srcComponent=self.component_id)
        self._rx.robust_parsing = True
        if self.signing_key is not None:
            self._tx.signing.secret_key = self.signing_key
            self._tx.signing.sign_outgoing = True
            self._tx.signing.link_id = int(link_id) & 0xFF
        self._streams: dict[tuple[int, int, int], int] = {}
        self.counters: dict[str, int] = dict.fromkeys(COUNTER_NAMES, 0)
        #: ``links.signing_state.SigningState`` or None: timestamps kept across restarts
        self.signing_state = signing_state
        if signing_state is not None and self.signing_key is not None:
            own, streams = signing_state.load()
            self._streams.update(streams)
            self._tx.signing.timestamp = max(int(self._tx.signing.timestamp), own)

    # ---- building and encoding ----------------------------------------------------------------
    @property
    def mav(self):
        """The pymavlink ``MAVLink`` object, for its ``*_encode`` message constructors."""
        return self._tx

    def build(self, name: str, **fields) -> MavlinkMessage:
        """A message by name and keyword fields, e.g. ``build("PING", time_usec=1, seq=0, ...)``."""
        cls = message_class(name)
        if cls is None:
            raise ValueError(f"unknown MAVLink message {name!r}")
        return cls(**fields)

    def encode(self, msg: MavlinkMessage) -> bytes:
        """Pack one message as a MAVLink 2 frame from (system_id, component_id), signed if a key
        is set."""
        if self.signing_key is not None and self._signing_time_s is not None:
            now = signing_timestamp(self._signing_time_s())
            self._tx.signing.timestamp = max(self._tx.signing.timestamp, now)
        buf = msg.pack(self._tx)
        self._tx.seq = (self._tx.seq + 1) % 256
        self.counters["frames_sent"] += 1
        self.counters["bytes_sent"] += len(buf)
        return buf

    def pack(self, name: str, **fields) -> bytes:
        """``encode(build(name, **fields))``, the same bytes, through the fast path when the
        message has one (see the module docstring)."""
        return self.pack_fields(name, fields)

    def pack_fields(self, name: str, fields: dict) -> bytes:
        """``pack(name, **fields)`` of a field dict the caller already has (a relay of
        ``**fields``: one dict fewer per message).  ``fields`` is not kept or changed."""
        lay = None if self.signing_key is not None else wire_layout(name)
        if lay is None or not fields.keys() <= lay.names:
            return self.encode(self.build(name, **fields))
        payload = lay.payload(fields).rstrip(b"\x00") or b"\x00"
        tx = self._tx
        body = bytes((len(payload), 0, 0, tx.seq, self.system_id, self.component_id)) \
            + lay.id_tail + payload
        frame = b"\xfd" + body + _CRC.pack(x25_crc(body + lay.crc_extra))
        tx.seq = (tx.seq + 1) % 256
        c = self.counters
        c["frames_sent"] += 1
        c["bytes_sent"] += len(frame)
        return frame

    def pack_pymavlink(self, name: str, **fields) -> bytes:
        """``pack`` through pymavlink only (the reference the fast path is checked against)."""
        return self.encode(self.build(name, **fields))

    @property
    def signing_timestamp(self) -> int:
        return int(self._tx.signing.timestamp)

    # ---- decoding -----------------------------------------------------------------------------
    def decode(self, data: bytes) -> list[MavlinkMessage]:
        """Decode whole frames in ``data`` (a datagram, or frames cut by ``FrameSplitter``)."""
        got = self._fast_messages(data)
        if got is not None:
            return got
        return [d.msg for d in self.decode_detailed(data, fast=False)]

    def decode_pymavlink(self, data: bytes) -> list[MavlinkMessage]:
        """``decode`` through pymavlink's parser only (the reference of the fast path)."""
        return [d.msg for d in self.decode_detailed(data, fast=False)]

    def _fast_messages(self, data) -> list[MavlinkMessage] | None:
        """The fast path of ``decode_detailed`` (its counters), messages only; None where it
        does not apply (then ``decode_detailed(data, fast=False)`` parses and counts)."""
        if self.signing_key is not None:
            return None
        try:
            data = bytes(data)
        except (TypeError, ValueError):
            return None
        if not data:
            return None
        try:
            got = self._decode_fast(data)
        except Exception:  # a payload pymavlink would refuse: let it say why
            return None
        if got is not None:
            c = self.counters
            c["bytes_received"] += len(data)
            c["frames_received"] += len(got)
        return got

    def _decode_fast(self, data: bytes) -> list[MavlinkMessage] | None:
        """Whole, unsigned, CRC-good MAVLink 2 frames of fast-path messages, or None (then
        pymavlink parses the datagram, and counts whatever is wrong with it)."""
        n = len(data)
        i = 0
        out: list[Decoded] = []
        while i < n:
            if n - i < HEADER_LEN_V2 + CRC_LEN or data[i] != PROTOCOL_MARKER_V2 or data[i + 2]:
                return None
            plen = data[i + 1]
            end = i + HEADER_LEN_V2 + plen + CRC_LEN
            if end > n:
                return None
            lay = wire_layout(data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16))
            if lay is None:
                return None
            body = data[i + 1:end - CRC_LEN]
            crc = data[end - 2] | (data[end - 1] << 8)
            if x25_crc(body + lay.crc_extra) != crc:
                return None
            m = lay.message(data[i + HEADER_LEN_V2:end - CRC_LEN])
            m._signed = False
            m._msgbuf = bytearray(data[i:end])
            m._payload = m._msgbuf[6:-2]
            m._crc = crc
            m._header = _common.MAVLink_header(lay.msg_id, 0, data[i + 3], plen, data[i + 4],
                                               data[i + 5], data[i + 6])
            out.append(m)
            i = end
        return out

    def decode_detailed(self, data: bytes, fast: bool = True) -> list[Decoded]:
        out: list[Decoded] = []
        try:
            data = bytes(data)
        except (TypeError, ValueError):
            self.counters["bad_frame"] += 1
            return out
        if fast:
            got = self._fast_messages(data)
            if got is not None:
                return [Decoded(m, False, None) for m in got]
        self.counters["bytes_received"] += len(data)
        rx = self._rx
        rx.buf = bytearray()
        rx.buf_index = 0
        rx.expected_length = HEADER_LEN_V1 + 2
        try:
            msgs = rx.parse_buffer(data) or []
        except Exception:  # pymavlink should not raise in robust mode; count, never propagate
            self.counters["bad_frame"] += 1
            msgs = []
        leftover = rx.buf_len()
        rx.buf = bytearray()
        rx.buf_index = 0
        rx.expected_length = HEADER_LEN_V1 + 2
        if leftover > 0:
            self.counters["truncated"] += 1
        for m in msgs:
            d = self._accept(m)
            if d is not None:
                out.append(d)
        return out

    def _accept(self, m: MavlinkMessage) -> Decoded | None:
        if isinstance(m, _common.MAVLink_bad_data):
            reason = str(getattr(m, "reason", ""))
            if "prefix" in reason.lower():
                self.counters["junk_bytes"] += len(getattr(m, "data", b"")) or 1
            elif "crc" in reason.lower():
                self.counters["bad_crc"] += 1
            else:
                self.counters["bad_frame"] += 1
            return None
        if isinstance(m, _common.MAVLink_unknown):
            self.counters["unknown_id"] += 1
            return None
        frame = bytes(m.get_msgbuf())
        signed = frame_is_signed(frame)
        link_id = frame[-SIGNATURE_LEN] if signed else None
        if self.signing_key is not None and not self._signature_ok(m, frame, signed):
            return None
        self.counters["frames_received"] += 1
        return Decoded(m, signed, link_id)

    def _signature_ok(self, m: MavlinkMessage, frame: bytes, signed: bool) -> bool:
        if not signed:
            if m.get_msgId() in self.accept_unsigned:
                return True
            self.counters["unsigned_rejected"] += 1
            return False
        digest = hashlib.sha256(self.signing_key + frame[:-6]).digest()[:6]
        if digest != frame[-6:]:
            self.counters["bad_signature"] += 1
            return False
        link_id = frame[-SIGNATURE_LEN]
        tlow, thigh = struct.unpack("<IH", frame[-12:-6])
        timestamp = tlow + (thigh << 32)
        key = (link_id, m.get_srcSystem(), m.get_srcComponent())
        last = self._streams.get(key)
        own = self._tx.signing.timestamp
        if last is not None and timestamp <= last:
            self.counters["replayed"] += 1
            return False
        if last is None and own > NEW_STREAM_WINDOW_TICKS and (
            timestamp + NEW_STREAM_WINDOW_TICKS < own
        ):
            self.counters["replayed"] += 1
            return False
        self._streams[key] = timestamp
        self._tx.signing.timestamp = max(own, timestamp)
        if self.signing_state is not None:
            self.signing_state.note(key, timestamp, int(self._tx.signing.timestamp))
        return True


def signed_frame_parts(data: bytes) -> tuple[bytes, int, tuple[int, int, int]] | None:
    """(frame, timestamp, (link_id, sysid, compid)) of the signed MAVLink 2 frame that opens
    ``data``, or None when it does not open with one."""
    if len(data) < HEADER_LEN_V2 + CRC_LEN + SIGNATURE_LEN or data[0] != PROTOCOL_MARKER_V2 \
            or not data[2] & IFLAG_SIGNED:
        return None
    end = HEADER_LEN_V2 + data[1] + CRC_LEN + SIGNATURE_LEN
    if len(data) < end:
        return None
    frame = bytes(data[:end])
    tlow, thigh = struct.unpack("<IH", frame[-12:-6])
    return frame, tlow + (thigh << 32), (frame[-SIGNATURE_LEN], frame[5], frame[6])


def signature_valid(frame: bytes, key: bytes) -> bool:
    """Whether a whole signed MAVLink 2 ``frame`` carries ``key``'s signature."""
    return hashlib.sha256(key + frame[:-6]).digest()[:6] == frame[-6:]


class SignedPeerFilter:
    """A ``udpin`` ``peer_filter``: True only for a datagram opening with a frame signed with
    ``key`` whose timestamp is newer than any this filter accepted for its stream (so a
    replayed frame from elsewhere does not move the reply address either)."""

    def __init__(self, key: bytes) -> None:
        if len(key) != 32:
            raise ValueError(f"signing key must be 32 bytes, got {len(key)}")
        self.key = bytes(key)
        self._last: dict[tuple[int, int, int], int] = {}

    def __call__(self, data: bytes) -> bool:
        parts = signed_frame_parts(data)
        if parts is None:
            return False
        frame, ts, stream = parts
        if not signature_valid(frame, self.key) or ts <= self._last.get(stream, -1):
            return False
        self._last[stream] = ts
        return True


class FrameSplitter:
    """Split a byte stream into whole MAVLink v1/v2 frames by their length fields (no CRC check).

    Bytes before a start marker are skipped and counted in ``skipped_bytes``; a partial frame at
    the end waits for more bytes."""

    def __init__(self, max_buffer_bytes: int = 1 << 16) -> None:
        self._buf = bytearray()
        self.max_buffer_bytes = int(max_buffer_bytes)
        self.skipped_bytes = 0
        self.frames = 0

    def feed(self, data: bytes) -> list[bytes]:
        self._buf.extend(data)
        out: list[bytes] = []
        buf = self._buf
        i = 0
        n = len(buf)
        while i < n:
            b = buf[i]
            if b != PROTOCOL_MARKER_V2 and b != PROTOCOL_MARKER_V1:
                j = i + 1
                while j < n and buf[j] != PROTOCOL_MARKER_V2 and buf[j] != PROTOCOL_MARKER_V1:
                    j += 1
                self.skipped_bytes += j - i
                i = j
                continue
            if n - i < 3:
                break
            length = frame_length(buf[i : i + 3])
            if length is None or n - i < length:
                break
            out.append(bytes(buf[i : i + length]))
            self.frames += 1
            i += length
        del buf[:i]
        if len(buf) > self.max_buffer_bytes:  # cannot happen with valid lengths; stay bounded
            self.skipped_bytes += len(buf)
            buf.clear()
        return out

    @property
    def pending_bytes(self) -> int:
        return len(self._buf)

    def reset(self) -> None:
        self._buf.clear()
