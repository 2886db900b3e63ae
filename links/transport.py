"""Transports: one small interface for moving MAVLink frames, chosen by URL.

A :class:`Transport` sends one frame at a time and hands back, without blocking, the frames that
have arrived.  :func:`open_transport` picks the implementation from a pymavlink-style URL:

``udpin:HOST:PORT``
    Bind ``HOST:PORT``; replies go to whoever sent the last datagram (nothing is sent before
    the first datagram arrives; such frames are counted in ``dropped_no_peer``).
``udpout:HOST:PORT``
    Send to ``HOST:PORT`` from an ephemeral local port, receive the replies on it.
``/dev/ttyUSB0:BAUD`` (also ``/dev/ttyUSB0,BAUD`` and ``serial:/dev/ttyUSB0:BAUD``)
    A serial device in raw 8N1 mode at ``BAUD`` (os-level ``termios``; a pty works).

:func:`transport_pair` makes two connected in-process ends (no file descriptor).

Wire format: on UDP one datagram is one frame, sent and returned as is.  A serial line is a byte
stream, so the receiving side splits it into frames with the MAVLink framing alone (v2: STX
0xFD, payload length at byte 1, 10-byte header, 2-byte CRC, 13-byte signature when
``incompat_flags & 1``; v1: STX 0xFE, 6-byte header + payload + 2-byte CRC).  The CRC is NOT
checked here: a corrupted frame reaches the receiver, whose MAVLink parser drops it.

No pymavlink import here: only ``links/mavlink.py`` imports pymavlink.
"""

from __future__ import annotations

import collections
import errno
import logging
import os
import select
import socket
import termios
import tty
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from links.errors import LinkClosedError, LinkConfigError, LinkOpenError

log = logging.getLogger(__name__)

MAVLINK_V1_STX = 0xFE
MAVLINK_V2_STX = 0xFD
_V1_HEADER_BYTES = 6
_V2_HEADER_BYTES = 10
_CRC_BYTES = 2
_SIGNATURE_BYTES = 13
_UDP_MAX_DATAGRAM = 65535
_SERIAL_READ_BYTES = 4096
_SERIAL_WRITE_TIMEOUT_S = 0.5

# Baud rates termios knows on this platform.
_BAUD_CONSTANTS: dict[int, int] = {
    rate: getattr(termios, f"B{rate}")
    for rate in (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000,
                 576000, 921600, 1000000, 1500000, 2000000, 3000000)
    if hasattr(termios, f"B{rate}")
}


@runtime_checkable
class Transport(Protocol):
    """Moves whole MAVLink frames.  Use as a context manager; ``close()`` is idempotent."""

    def send(self, frame: bytes) -> None:
        """Send one frame."""
        ...

    def receive(self) -> list[bytes]:
        """Frames that have arrived since the last call; never blocks (may be empty)."""
        ...

    def fileno(self) -> int | None:
        """A descriptor that becomes readable when frames arrive (for ``select``), or None."""
        ...

    def close(self) -> None:
        """Release the resource."""
        ...

    def __enter__(self) -> Transport: ...

    def __exit__(self, *exc: object) -> None: ...


# ---- framing ------------------------------------------------------------------------------------
def frame_length(buf: bytes | bytearray | memoryview, start: int = 0) -> int | None:
    """Total length in bytes of the MAVLink frame whose STX is ``buf[start]``.

    None when fewer header bytes are available than the length needs (v1: 2, v2: 3).
    Raises ValueError if ``buf[start]`` is not a MAVLink STX byte.
    """
    avail = len(buf) - start
    if avail < 1:
        return None
    stx = buf[start]
    if stx == MAVLINK_V2_STX:
        if avail < 3:
            return None
        signed = buf[start + 2] & 0x01
        return _V2_HEADER_BYTES + buf[start + 1] + _CRC_BYTES + (_SIGNATURE_BYTES if signed else 0)
    if stx == MAVLINK_V1_STX:
        if avail < 2:
            return None
        return _V1_HEADER_BYTES + buf[start + 1] + _CRC_BYTES
    raise ValueError(f"byte 0x{stx:02x} at offset {start} is not a MAVLink STX")


class _StreamSplitter:
    """Splits a byte stream into MAVLink v1/v2 frames by length alone (no CRC check).

    Bytes before an STX are discarded (counted in ``skipped_bytes``).
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.skipped_bytes = 0

    def feed(self, data: bytes) -> list[bytes]:
        self._buf += data
        frames: list[bytes] = []
        buf = self._buf
        while buf:
            if buf[0] not in (MAVLINK_V1_STX, MAVLINK_V2_STX):
                starts = [i for i in (buf.find(MAVLINK_V2_STX), buf.find(MAVLINK_V1_STX)) if i >= 0]
                cut = min(starts) if starts else len(buf)
                self.skipped_bytes += cut
                del buf[:cut]
                continue
            n = frame_length(buf)
            if n is None or len(buf) < n:
                break
            frames.append(bytes(buf[:n]))
            del buf[:n]
        return frames


# ---- URL parsing --------------------------------------------------------------------------------
@dataclass(frozen=True)
class TransportUrl:
    """A parsed transport URL.  ``kind`` is ``udpin``, ``udpout`` or ``serial``."""

    url: str
    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0


def _bad(url: str, why: str) -> LinkConfigError:
    return LinkConfigError(f"transport URL {url!r}: {why}", url=url)


def parse_transport_url(url: str) -> TransportUrl:
    """Parse ``udpin:HOST:PORT``, ``udpout:HOST:PORT`` or ``/dev/DEVICE:BAUD``.

    ``udp:`` is pymavlink's alias of ``udpin:``; ``udpin://HOST:PORT`` (MAVSDK spelling) is
    accepted too.  Raises :class:`LinkConfigError` naming the URL.
    """
    if not isinstance(url, str) or not url.strip():
        raise _bad(str(url), "empty URL")
    text = url.strip()
    scheme, sep, rest = text.partition(":")
    if text.startswith("/") or scheme == "serial":
        device_spec = rest if scheme == "serial" else text
        return _parse_serial(url, device_spec)
    if not sep:
        raise _bad(url, "expected udpin:HOST:PORT, udpout:HOST:PORT or /dev/DEVICE:BAUD")
    kinds = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout"}
    if scheme not in kinds:
        raise _bad(url, f"unknown scheme {scheme!r} (expected udpin, udpout or a /dev/ path)")
    rest = rest.removeprefix("//")
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise _bad(url, "missing port (expected HOST:PORT)")
    if not host:
        raise _bad(url, "missing host (expected HOST:PORT)")
    try:
        port = int(port_text)
    except ValueError:
        raise _bad(url, f"port {port_text!r} is not an integer") from None
    low = 0 if kinds[scheme] == "udpin" else 1  # udpin:HOST:0 binds an ephemeral port
    if not low <= port < 65536:
        raise _bad(url, f"port {port} out of range {low}..65535")
    return TransportUrl(url=url, kind=kinds[scheme], host=host, port=port)


def _parse_serial(url: str, spec: str) -> TransportUrl:
    sep_at = max(spec.rfind(":"), spec.rfind(","))
    if sep_at < 0:
        raise _bad(url, "missing baud rate (expected /dev/DEVICE:BAUD)")
    device, baud_text = spec[:sep_at], spec[sep_at + 1:]
    if not device.startswith("/"):
        raise _bad(url, f"serial device {device!r} must be an absolute path")
    try:
        baud = int(baud_text)
    except ValueError:
        raise _bad(url, f"baud rate {baud_text!r} is not an integer") from None
    if baud not in _BAUD_CONSTANTS:
        raise _bad(url, f"unsupported baud rate {baud} (supported: "
                        f"{', '.join(str(b) for b in sorted(_BAUD_CONSTANTS))})")
    return TransportUrl(url=url, kind="serial", device=device, baud=baud)


def open_transport(url: str) -> Transport:
    """Open the transport a URL names (see the module docstring).

    Raises :class:`LinkConfigError` for a malformed URL and :class:`LinkOpenError` (a subclass)
    when the resource cannot be opened; both name the URL.
    """
    spec = parse_transport_url(url)
    if spec.kind == "udpin":
        return UdpInTransport(spec.host, spec.port, url=url)
    if spec.kind == "udpout":
        return UdpOutTransport(spec.host, spec.port, url=url)
    return SerialTransport(spec.device, spec.baud, url=url)


# ---- implementations ----------------------------------------------------------------------------
class _TransportBase:
    url: str = ""

    def __enter__(self):
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.url!r})"


def _resolve(url: str, host: str, port: int) -> tuple[str, int]:
    try:
        return socket.gethostbyname(host), port
    except OSError as exc:
        raise LinkOpenError(f"transport URL {url!r}: cannot resolve host {host!r}: {exc}",
                            url=url) from None


class _UdpTransport(_TransportBase):
    def __init__(self, url: str) -> None:
        self.url = url
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setblocking(False)
        self._peer: tuple[str, int] | None = None
        self._closed = False
        self.send_errors = 0
        self.dropped_no_peer = 0

    @property
    def local_address(self) -> tuple[str, int]:
        """The bound (host, port) of this socket."""
        return self._sock.getsockname()

    def send(self, frame: bytes) -> None:
        if self._closed:
            raise LinkClosedError(f"{self.url}: send on a closed transport")
        if self._peer is None:
            self.dropped_no_peer += 1
            return
        try:
            self._sock.sendto(frame, self._peer)
        except OSError as exc:  # no route, buffer full, ICMP error reported late
            self.send_errors += 1
            log.debug("%s: sendto %s failed: %s", self.url, self._peer, exc)

    def receive(self) -> list[bytes]:
        if self._closed:
            return []
        frames: list[bytes] = []
        while True:
            try:
                data, addr = self._sock.recvfrom(_UDP_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                continue
            self._on_datagram(addr)
            if data:
                frames.append(data)
        return frames

    def _on_datagram(self, addr: tuple[str, int]) -> None:
        pass

    def fileno(self) -> int | None:
        return None if self._closed else self._sock.fileno()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()


class UdpInTransport(_UdpTransport):
    """Bound UDP socket; replies go to the sender of the most recent datagram."""

    def __init__(self, host: str, port: int, url: str | None = None) -> None:
        url = url or f"udpin:{host}:{port}"
        addr = _resolve(url, host, port)
        super().__init__(url)
        try:
            self._sock.bind(addr)
        except OSError as exc:
            self._sock.close()
            raise LinkOpenError(f"transport URL {url!r}: cannot bind: {exc.strerror or exc}",
                                url=url) from None

    @property
    def peer(self) -> tuple[str, int] | None:
        """Who sent the last datagram (where replies go), or None before the first."""
        return self._peer

    def _on_datagram(self, addr: tuple[str, int]) -> None:
        self._peer = addr


class UdpOutTransport(_UdpTransport):
    """UDP socket sending to a fixed address, receiving replies on its ephemeral port."""

    def __init__(self, host: str, port: int, url: str | None = None) -> None:
        url = url or f"udpout:{host}:{port}"
        addr = _resolve(url, host, port)
        super().__init__(url)
        self._peer = addr
        try:
            self._sock.bind(("0.0.0.0", 0))
        except OSError as exc:  # pragma: no cover - ephemeral bind does not fail in practice
            self._sock.close()
            raise LinkOpenError(f"transport URL {url!r}: cannot bind: {exc}", url=url) from None


class SerialTransport(_TransportBase):
    """A serial device in raw 8N1 mode via termios; a pty slave works the same way."""

    def __init__(self, device: str, baud: int, url: str | None = None) -> None:
        self.url = url or f"{device}:{baud}"
        if baud not in _BAUD_CONSTANTS:
            raise LinkConfigError(f"transport URL {self.url!r}: unsupported baud rate {baud}",
                                  url=self.url)
        try:
            fd = os.open(device, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
        except OSError as exc:
            raise LinkOpenError(f"transport URL {self.url!r}: cannot open {device}: "
                                f"{exc.strerror or exc}", url=self.url) from None
        try:
            tty.setraw(fd, termios.TCSANOW)
            attrs = termios.tcgetattr(fd)
            speed = _BAUD_CONSTANTS[baud]
            attrs[2] = (attrs[2] & ~(termios.CSTOPB | termios.PARENB | termios.CSIZE)) | (
                termios.CS8 | termios.CLOCAL | termios.CREAD)
            attrs[4] = attrs[5] = speed
            termios.tcsetattr(fd, termios.TCSANOW, attrs)
        except termios.error as exc:
            os.close(fd)
            raise LinkOpenError(f"transport URL {self.url!r}: {device} is not a serial "
                                f"device: {exc}", url=self.url) from None
        self._fd: int | None = fd
        self.baud = baud
        self._splitter = _StreamSplitter()

    @property
    def skipped_bytes(self) -> int:
        """Bytes discarded while hunting for an STX."""
        return self._splitter.skipped_bytes

    def send(self, frame: bytes) -> None:
        if self._fd is None:
            raise LinkClosedError(f"{self.url}: send on a closed transport")
        view = memoryview(frame)
        while view:
            try:
                n = os.write(self._fd, view)
            except BlockingIOError:
                _, ready, _ = select.select([], [self._fd], [], _SERIAL_WRITE_TIMEOUT_S)
                if not ready:
                    log.warning("%s: output blocked, dropping %d bytes", self.url, len(view))
                    return
                continue
            view = view[n:]

    def receive(self) -> list[bytes]:
        if self._fd is None:
            return []
        chunks: list[bytes] = []
        while True:
            try:
                data = os.read(self._fd, _SERIAL_READ_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:
                if exc.errno == errno.EIO:  # pty: the other side is closed
                    break
                raise
            if not data:
                break
            chunks.append(data)
        return self._splitter.feed(b"".join(chunks)) if chunks else []

    def fileno(self) -> int | None:
        return self._fd

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


class InProcessTransport(_TransportBase):
    """One end of an in-process pair (see :func:`transport_pair`).  Has no file descriptor."""

    def __init__(self, inbox: collections.deque, outbox: collections.deque, url: str) -> None:
        self.url = url
        self._inbox = inbox
        self._outbox = outbox
        self._closed = False

    def send(self, frame: bytes) -> None:
        if self._closed:
            raise LinkClosedError(f"{self.url}: send on a closed transport")
        self._outbox.append(bytes(frame))

    def receive(self) -> list[bytes]:
        frames = list(self._inbox)
        self._inbox.clear()
        return frames

    def fileno(self) -> int | None:
        return None

    def close(self) -> None:
        self._closed = True


def transport_pair(name: str = "inproc") -> tuple[InProcessTransport, InProcessTransport]:
    """Two connected in-process ends: what one sends, the other receives, in order."""
    a_to_b: collections.deque = collections.deque()
    b_to_a: collections.deque = collections.deque()
    return (InProcessTransport(b_to_a, a_to_b, f"{name}:a"),
            InProcessTransport(a_to_b, b_to_a, f"{name}:b"))
