"""Telemetry logs (.tlog): the format MAVProxy, QGroundControl and pymavlink read.

A .tlog is a sequence of records, each an 8-byte big-endian timestamp in microseconds since
the Unix epoch followed by one raw MAVLink frame (v1 or v2, its length read from its header).
:class:`TlogWriter` takes its timestamps from an injected time source (``time_s()``, seconds;
e.g. ``RealTimeClock().wall_time_s``, or a ``SimClock``'s ``now`` for sim-time logs) and
flushes at least once per ``flush_interval_s`` (1 s) when written to or ticked.
:func:`read_tlog` yields the records back.
"""

from __future__ import annotations

import struct
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from links.errors import LinkClosedError, LinkConfigError, TlogFormatError
from links.transport import frame_length

_TIMESTAMP = struct.Struct(">Q")


@dataclass(frozen=True)
class TlogRecord:
    """One record: when it was logged (µs since the epoch) and the raw frame."""

    timestamp_us: int
    frame: bytes


class TlogWriter:
    """Appends records to a .tlog.  Use as a context manager."""

    def __init__(self, path: str | Path, time_s: Callable[[], float],
                 flush_interval_s: float = 1.0, append: bool = False) -> None:
        if flush_interval_s < 0:
            raise LinkConfigError(f"tlog: flush_interval_s must be >= 0, got {flush_interval_s}",
                                  field="flush_interval_s")
        self.path = Path(path)
        self._time_s = time_s
        self._flush_interval_s = flush_interval_s
        try:
            self._file: BinaryIO | None = open(self.path, "ab" if append else "wb")  # noqa: SIM115
        except OSError as exc:
            raise LinkConfigError(f"tlog: cannot open {self.path}: {exc.strerror or exc}",
                                  field="tlog") from None
        self._last_flush_s = time_s()
        self.records = 0

    def write(self, frame: bytes, timestamp_s: float | None = None) -> None:
        """Log one frame at ``timestamp_s`` (default: now from the time source)."""
        if self._file is None:
            raise LinkClosedError(f"tlog {self.path}: write after close")
        now = self._time_s()
        t = now if timestamp_s is None else timestamp_s
        self._file.write(_TIMESTAMP.pack(int(round(t * 1e6))) + bytes(frame))
        self.records += 1
        if now - self._last_flush_s >= self._flush_interval_s:  # flush_if_due, inlined
            self.flush(now)

    def flush_if_due(self, now_s: float | None = None) -> None:
        """Flush when ``flush_interval_s`` has passed since the last flush."""
        if self._file is None:
            return
        now = self._time_s() if now_s is None else now_s
        if now - self._last_flush_s >= self._flush_interval_s:
            self.flush(now)

    def flush(self, now_s: float | None = None) -> None:
        if self._file is not None:
            self._file.flush()
            self._last_flush_s = self._time_s() if now_s is None else now_s

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> TlogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_tlog(path: str | Path) -> Iterator[TlogRecord]:
    """Yield the records of a .tlog; raise :class:`TlogFormatError` naming the offset if broken."""
    data = Path(path).read_bytes()
    pos = 0
    while pos < len(data):
        if len(data) - pos < _TIMESTAMP.size + 1:
            raise TlogFormatError(f"tlog {path}: truncated record at offset {pos}")
        (ts,) = _TIMESTAMP.unpack_from(data, pos)
        start = pos + _TIMESTAMP.size
        try:
            n = frame_length(data, start)
        except ValueError:
            raise TlogFormatError(f"tlog {path}: no MAVLink STX at offset {start} "
                                  f"(got 0x{data[start]:02x})") from None
        if n is None or start + n > len(data):
            raise TlogFormatError(f"tlog {path}: truncated frame at offset {start}")
        yield TlogRecord(ts, data[start:start + n])
        pos = start + n
