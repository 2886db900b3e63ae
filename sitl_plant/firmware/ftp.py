"""A small read-only MAVFTP server (FILE_TRANSFER_PROTOCOL) that serves the parameter file.

Files: ``@PARAM/param.pck`` (ArduPilot's packed parameter format, which MAVProxy and
QGroundControl fetch at connect instead of PARAM_REQUEST_LIST; every parameter REAL32), listed
in the directory ``@PARAM``.  Operations: OpenFileRO, ReadFile, BurstReadFile, ListDirectory,
TerminateSession, ResetSessions, CalcFileCRC32 (NAK: unsupported).  Everything else (writes,
creates, removes) is answered at once with a NAK, so no client waits on a timeout.

Payload (MAVLink FTP): seq u16, session u8, opcode u8, size u8, req_opcode u8, burst_complete
u8, padding u8, offset u32, data[239].  A reply has seq + 1, opcode ACK (128) or NAK (129),
the request's opcode in req_opcode, and for a NAK the error code in data[0].
"""

from __future__ import annotations

import struct
from collections.abc import Callable

from sitl_plant.firmware.link import Emit

OP_TERMINATE = 1
OP_RESET = 2
OP_LIST = 3
OP_OPEN_RO = 4
OP_READ = 5
OP_BURST_READ = 15
OP_ACK = 128
OP_NAK = 129
ERR_FAIL = 1
ERR_INVALID_SESSION = 4
ERR_EOF = 6
ERR_UNKNOWN_COMMAND = 7
ERR_FILE_NOT_FOUND = 10
DATA_MAX = 239
PARAM_FILE = "@PARAM/param.pck"
PARAM_PCK_MAGIC = 0x671B
#: chunks sent per BurstReadFile request at most (the client asks again from where it stops)
BURST_CHUNKS = 16
_HEADER = struct.Struct("<HBBBBBBI")


def pack_params(params: list[tuple[str, float]]) -> bytes:
    """ArduPilot's ``param.pck``: magic, count, total, then per parameter type (4: float) |
    flags << 4, (name length - 1) << 4 | shared prefix length, the name's new part, the value."""
    out = bytearray(struct.pack("<HHH", PARAM_PCK_MAGIC, len(params), len(params)))
    last = b""
    for name, value in sorted(params):
        raw = name.encode("ascii")
        common = 0
        while common < min(len(raw), len(last), 15) and raw[common] == last[common]:
            common += 1
        if common == len(raw):  # the name must add at least one byte
            common -= 1
        tail = raw[common:]
        out += bytes((4, ((len(tail) - 1) << 4) | common)) + tail + struct.pack("<f", value)
        last = raw
    return bytes(out)


class FtpServer:
    def __init__(self, emit: Emit, params: Callable[[], list[tuple[str, float]]],
                 counters: dict[str, int]) -> None:
        self._emit = emit
        self._params = params
        self.counters = counters
        #: open files by session id (the client picks it; replies echo it, as ArduPilot's do)
        self._sessions: dict[int, bytes] = {}

    def _files(self) -> dict[str, bytes]:
        return {PARAM_FILE: pack_params(self._params())}

    def _reply(self, m, req: tuple, opcode: int, data: bytes = b"", offset: int | None = None,
               burst_complete: int = 0) -> None:
        seq, sess, req_op, _size, _, _, _, req_offset = req
        payload = _HEADER.pack((seq + 1) & 0xFFFF, sess, opcode,
                               len(data), req_op, burst_complete, 0,
                               req_offset if offset is None else offset) + data
        self._emit("FILE_TRANSFER_PROTOCOL", target_network=0,
                   target_system=m.get_srcSystem(), target_component=m.get_srcComponent(),
                   payload=list(payload.ljust(251, b"\x00")))

    def _nak(self, m, req: tuple, error: int) -> None:
        self._reply(m, req, OP_NAK, bytes((error,)))

    def on_file_transfer_protocol(self, m) -> None:
        raw = bytes(m.payload)
        req = _HEADER.unpack(raw[:_HEADER.size])
        _seq, session, op, size, _, _, _, offset = req
        data = raw[_HEADER.size:_HEADER.size + min(size, DATA_MAX)]
        if op == OP_OPEN_RO:
            path = data.split(b"\x00", 1)[0].decode("ascii", "replace").split("?", 1)[0]
            content = self._files().get(path.lstrip("/"))
            if content is None:
                self._nak(m, req, ERR_FILE_NOT_FOUND)
                return
            self._sessions[session] = content
            self._reply(m, req, OP_ACK, struct.pack("<I", len(content)), offset=0)
        elif op in (OP_READ, OP_BURST_READ):
            f = self._sessions.get(session)
            if f is None:
                self._nak(m, req, ERR_INVALID_SESSION)
                return
            if offset >= len(f):
                self._nak(m, req, ERR_EOF)
                return
            chunks = 1 if op == OP_READ else BURST_CHUNKS
            for k in range(chunks):
                start = offset + k * DATA_MAX
                chunk = f[start:start + DATA_MAX]
                last = start + DATA_MAX >= len(f) or k == chunks - 1
                self._reply(m, req, OP_ACK, chunk, offset=start,
                            burst_complete=1 if last and op == OP_BURST_READ else 0)
                if last:
                    break
        elif op == OP_LIST:
            path = data.split(b"\x00", 1)[0].decode("ascii", "replace").strip("/")
            entries = {"": ["D@PARAM"],
                       "@PARAM": [f"Fparam.pck\t{len(self._files()[PARAM_FILE])}"]}.get(path)
            if entries is None:
                self._nak(m, req, ERR_FILE_NOT_FOUND)
            elif offset >= len(entries):
                self._nak(m, req, ERR_EOF)
            else:
                body = b"".join(e.encode() + b"\x00" for e in entries[offset:])[:DATA_MAX]
                self._reply(m, req, OP_ACK, body)
        elif op == OP_TERMINATE:
            self._sessions.pop(session, None)
            self._reply(m, req, OP_ACK)
        elif op == OP_RESET:
            self._sessions.clear()
            self._reply(m, req, OP_ACK)
        else:
            self._nak(m, req, ERR_UNKNOWN_COMMAND if op not in range(6, 16) else ERR_FAIL)

    def on_param_ext(self, m) -> None:
        """PARAM_EXT_*: refused (the capabilities do not offer it); a set gets PARAM_EXT_ACK
        FAILED, the requests are counted as ignored."""
        if m.get_type() == "PARAM_EXT_SET":
            def raw(v):
                return v.encode() if isinstance(v, str) else bytes(v)

            self._emit("PARAM_EXT_ACK", param_id=raw(m.param_id), param_value=raw(m.param_value),
                       param_type=m.param_type, param_result=2)
        else:
            self.counters["ignored_messages"] += 1

    HANDLERS = {
        "FILE_TRANSFER_PROTOCOL": "on_file_transfer_protocol",
        "PARAM_EXT_SET": "on_param_ext",
        "PARAM_EXT_REQUEST_LIST": "on_param_ext",
        "PARAM_EXT_REQUEST_READ": "on_param_ext",
    }
