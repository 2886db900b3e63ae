"""Transports: one small interface for moving MAVLink frames, chosen by URL.

A :class:`Transport` sends one frame at a time and hands back, without blocking, the frames that
have arrived.  :func:`open_transport` picks the implementation from a pymavlink-style URL:

``udpin:HOST:PORT``
    Bind ``HOST:PORT``; replies go to whoever sent the last datagram (nothing is sent before
    the first datagram arrives; such frames are counted in ``dropped_no_peer``).
``udpout:HOST:PORT``
    Send to ``HOST:PORT`` from an ephemeral local port, receive the replies on it.  The socket
    is *connected*: the kernel binds it to the address of the interface that routes to the
    target (127.0.0.1 for a loopback target, never 0.0.0.0) and delivers only datagrams from
    ``HOST:PORT``.  ``udpout:HOST:PORT?accept=any`` keeps the route's address but takes replies
    from any source.
``tcpin:HOST:PORT``
    A TCP server (as ArduPilot SITL's 5760): accepts any number of clients; a frame sent goes to
    every connected client, frames from all clients are received.
``tcp:HOST:PORT`` (also ``tcpout:``)
    A TCP client connected to ``HOST:PORT`` (the connect waits at most 2 s).
``/dev/ttyUSB0:BAUD`` (also ``/dev/ttyUSB0,BAUD`` and ``serial:/dev/ttyUSB0:BAUD``)
    A serial device in raw 8N1 mode at ``BAUD`` (os-level ``termios``; a pty works).

:func:`transport_pair` makes two connected in-process ends (no file descriptor).

Wire format: on UDP one datagram is one frame, sent and returned as is.  A serial line or a TCP
connection is a byte stream, so the receiving side splits it into frames with the MAVLink
framing alone (v2: STX 0xFD, payload length at byte 1, 10-byte header, 2-byte CRC, 13-byte
signature when ``incompat_flags & 1``; v1: STX 0xFE, 6-byte header + payload + 2-byte CRC).
The CRC is NOT checked here: a corrupted frame reaches the receiver, whose MAVLink parser drops
it.

Authenticated peers: a ``udpin`` socket moves its reply address to a datagram's source only
when its ``peer_filter`` (a callable on the frame; the vehicle passes a MAVLink signature check
when it has a signing key) accepts the frame, so a stranger's junk cannot steal the telemetry.

No pymavlink import here: only ``links/mavlink.py`` imports pymavlink.
"""

from __future__ import annotations

import collections
import contextlib
import errno
import logging
import os
import select
import socket
import termios
import tty
from collections.abc import Callable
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
#: datagrams read by one ``receive`` call at most (the rest wait for the next call)
_UDP_MAX_PER_RECEIVE = 1024
_SERIAL_READ_BYTES = 4096
_SERIAL_WRITE_TIMEOUT_S = 0.5

# Baud rates termios knows on this platform.
_BAUD_CONSTANTS: dict[int, int] = {
    rate: getattr(termios, f"B{rate}")
    for rate in (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000,
                 576000, 921600, 1000000, 1500000, 2000000, 3000000)
    if hasattr(termios, f"B{rate}")
}


#: decides whether a frame may move a ``udpin`` socket's reply address (an authenticated frame)
PeerFilter = Callable[[bytes], bool]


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
    """A parsed transport URL.  ``kind`` is ``udpin``, ``udpout``, ``tcpin``, ``tcp`` or
    ``serial``; ``accept_any`` is the ``?accept=any`` option of ``udpout``."""

    url: str
    kind: str
    host: str = ""
    port: int = 0
    device: str = ""
    baud: int = 0
    accept_any: bool = False


def _bad(url: str, why: str) -> LinkConfigError:
    return LinkConfigError(f"transport URL {url!r}: {why}", url=url)


def parse_transport_url(url: str) -> TransportUrl:
    """Parse ``udpin:HOST:PORT``, ``udpout:HOST:PORT[?accept=any]``, ``tcpin:HOST:PORT``,
    ``tcp:HOST:PORT`` or ``/dev/DEVICE:BAUD``.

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
        raise _bad(url, "expected udpin:HOST:PORT, udpout:HOST:PORT, tcpin:HOST:PORT, "
                        "tcp:HOST:PORT or /dev/DEVICE:BAUD")
    kinds = {"udpin": "udpin", "udp": "udpin", "udpout": "udpout", "tcpin": "tcpin",
             "tcp": "tcp", "tcpout": "tcp"}
    if scheme not in kinds:
        raise _bad(url, f"unknown scheme {scheme!r} (expected udpin, udpout, tcpin, tcp or a "
                        "/dev/ path)")
    rest = rest.removeprefix("//")
    rest, _, query = rest.partition("?")
    accept_any = False
    if query:
        if kinds[scheme] != "udpout" or query != "accept=any":
            raise _bad(url, f"unknown option {query!r} (only udpout takes ?accept=any)")
        accept_any = True
    host, sep, port_text = rest.rpartition(":")
    if not sep:
        raise _bad(url, "missing port (expected HOST:PORT)")
    if not host:
        raise _bad(url, "missing host (expected HOST:PORT)")
    try:
        port = int(port_text)
    except ValueError:
        raise _bad(url, f"port {port_text!r} is not an integer") from None
    # udpin:HOST:0 / tcpin:HOST:0 bind an ephemeral port
    low = 0 if kinds[scheme] in ("udpin", "tcpin") else 1
    if not low <= port < 65536:
        raise _bad(url, f"port {port} out of range {low}..65535")
    return TransportUrl(url=url, kind=kinds[scheme], host=host, port=port, accept_any=accept_any)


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


def open_transport(url: str, *, peer_filter: PeerFilter | None = None) -> Transport:
    """Open the transport a URL names (see the module docstring).

    ``peer_filter`` applies to ``udpin`` (see :class:`UdpInTransport`); other kinds have a fixed
    peer and ignore it.  Raises :class:`LinkConfigError` for a malformed URL and
    :class:`LinkOpenError` (a subclass) when the resource cannot be opened; both name the URL.
    """
    spec = parse_transport_url(url)
    if spec.kind == "udpin":
        return UdpInTransport(spec.host, spec.port, url=url, peer_filter=peer_filter)
    if spec.kind == "udpout":
        return UdpOutTransport(spec.host, spec.port, url=url, accept_any=spec.accept_any)
    if spec.kind == "tcpin":
        return TcpServerTransport(spec.host, spec.port, url=url)
    if spec.kind == "tcp":
        return TcpClientTransport(spec.host, spec.port, url=url)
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
        self._connected = False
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
            if self._connected:
                self._sock.send(frame)
            else:
                self._sock.sendto(frame, self._peer)
        except OSError as exc:  # no route, buffer full, ICMP error reported late
            self.send_errors += 1
            log.debug("%s: sendto %s failed: %s", self.url, self._peer, exc)

    def receive(self) -> list[bytes]:
        if self._closed:
            return []
        frames: list[bytes] = []
        for _ in range(_UDP_MAX_PER_RECEIVE):  # bounded: a flood cannot hold the caller here
            try:
                data, addr = self._sock.recvfrom(_UDP_MAX_DATAGRAM)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # ICMP port unreachable from an earlier send
                continue
            if not self._accept(addr, data):
                continue
            if data:
                frames.append(data)
        return frames

    def _accept(self, addr: tuple[str, int], data: bytes) -> bool:
        """Whether a datagram from ``addr`` is handed on (and what it does to the peer)."""
        return True

    def fileno(self) -> int | None:
        return None if self._closed else self._sock.fileno()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._sock.close()


class UdpInTransport(_UdpTransport):
    """Bound UDP socket; replies go to the sender of the most recent datagram.

    With a ``peer_filter``, the reply address moves only to the source of a datagram the filter
    accepts (an authenticated frame); datagrams it refuses are still handed on, for the
    receiver's own checks to count and drop, but they never redirect the replies
    (``unauthenticated_datagrams`` counts them)."""

    def __init__(self, host: str, port: int, url: str | None = None,
                 peer_filter: PeerFilter | None = None) -> None:
        url = url or f"udpin:{host}:{port}"
        addr = _resolve(url, host, port)
        super().__init__(url)
        self.peer_filter = peer_filter
        self.unauthenticated_datagrams = 0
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

    def _accept(self, addr: tuple[str, int], data: bytes) -> bool:
        if addr != self._peer:
            if self.peer_filter is not None and not self.peer_filter(data):
                self.unauthenticated_datagrams += 1
                return True
            self._peer = addr
        return True


class UdpOutTransport(_UdpTransport):
    """UDP socket sending to a fixed address, receiving replies on its ephemeral port.

    Connected to the target (see the module docstring): bound to the routing interface's
    address, and only the target's datagrams arrive; ``accept_any`` binds the same address
    but takes datagrams from anyone (``foreign_datagrams`` counts the ones dropped otherwise,
    which the kernel filters for a connected socket)."""

    def __init__(self, host: str, port: int, url: str | None = None,
                 accept_any: bool = False) -> None:
        url = url or f"udpout:{host}:{port}"
        addr = _resolve(url, host, port)
        super().__init__(url)
        self._peer = addr
        self.accept_any = accept_any
        try:
            local = _route_address(addr)
            if accept_any:
                self._sock.bind((local, 0))
            else:
                self._sock.bind((local, 0))
                self._sock.connect(addr)
                self._connected = True
        except OSError as exc:
            self._sock.close()
            raise LinkOpenError(f"transport URL {url!r}: cannot bind or connect: "
                                f"{exc.strerror or exc}", url=url) from None


def _route_address(target: tuple[str, int]) -> str:
    """The local address of the interface that routes to ``target`` (no datagram is sent)."""
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        probe.connect(target)
        return probe.getsockname()[0]
    finally:
        probe.close()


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


#: bytes queued for a slow TCP peer before whole frames are dropped
_TCP_MAX_PENDING_BYTES = 1 << 20
_TCP_CONNECT_TIMEOUT_S = 2.0


class _TcpStream:
    """One TCP connection: a non-blocking socket, its frame splitter and its unsent bytes."""

    def __init__(self, sock: socket.socket, addr) -> None:
        sock.setblocking(False)
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        self.sock, self.addr = sock, addr
        self.splitter = _StreamSplitter()
        self.pending = bytearray()
        self.dropped_frames = 0
        self.open = True

    def send(self, frame: bytes) -> None:
        if not self.open:
            return
        if len(self.pending) + len(frame) > _TCP_MAX_PENDING_BYTES:
            self.dropped_frames += 1  # a peer that does not read: drop, never block the loop
            return
        self.pending += frame
        self.flush()

    def flush(self) -> None:
        while self.pending and self.open:
            try:
                n = self.sock.send(self.pending)
            except (BlockingIOError, InterruptedError):
                return
            except OSError:
                self.open = False
                return
            del self.pending[:n]

    def receive(self) -> list[bytes]:
        chunks: list[bytes] = []
        while self.open:
            try:
                data = self.sock.recv(_SERIAL_READ_BYTES)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.open = False
                break
            if not data:  # orderly close by the peer
                self.open = False
                break
            chunks.append(data)
        return self.splitter.feed(b"".join(chunks)) if chunks else []

    def close(self) -> None:
        self.open = False
        self.sock.close()


class TcpServerTransport(_TransportBase):
    """``tcpin:HOST:PORT``: a listening socket; every connected client gets every frame sent.

    ``fileno()`` is an epoll descriptor over the listener and the clients, so one ``select``
    wakes on a new client or on data from any of them."""

    def __init__(self, host: str, port: int, url: str | None = None) -> None:
        self.url = url or f"tcpin:{host}:{port}"
        addr = _resolve(self.url, host, port)
        self._listener = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._listener.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._listener.bind(addr)
            self._listener.listen(8)
        except OSError as exc:
            self._listener.close()
            raise LinkOpenError(f"transport URL {self.url!r}: cannot listen: "
                                f"{exc.strerror or exc}", url=self.url) from None
        self._listener.setblocking(False)
        self._poll = select.epoll()
        self._poll.register(self._listener.fileno(), select.EPOLLIN)
        self._clients: list[_TcpStream] = []
        self._closed = False
        self.dropped_no_peer = 0
        self.clients_accepted = 0

    @property
    def local_address(self) -> tuple[str, int]:
        return self._listener.getsockname()

    @property
    def client_count(self) -> int:
        return sum(1 for c in self._clients if c.open)

    def _accept(self) -> None:
        while True:
            try:
                sock, addr = self._listener.accept()
            except (BlockingIOError, InterruptedError):
                return
            except OSError as exc:
                log.debug("%s: accept failed: %s", self.url, exc)
                return
            client = _TcpStream(sock, addr)
            self._clients.append(client)
            self._poll.register(sock.fileno(), select.EPOLLIN)
            self.clients_accepted += 1
            log.info("%s: client %s:%s connected", self.url, *addr)

    def _reap(self) -> None:
        for c in [c for c in self._clients if not c.open]:
            with contextlib.suppress(OSError, ValueError):
                self._poll.unregister(c.sock.fileno())
            c.close()
            self._clients.remove(c)
            log.info("%s: client %s:%s disconnected", self.url, *c.addr)

    def send(self, frame: bytes) -> None:
        if self._closed:
            raise LinkClosedError(f"{self.url}: send on a closed transport")
        if not self._clients:
            self.dropped_no_peer += 1
            return
        for c in self._clients:
            c.send(frame)
        self._reap()

    def receive(self) -> list[bytes]:
        if self._closed:
            return []
        self._poll.poll(0)  # drain the epoll readiness so select() on it re-arms
        self._accept()
        frames: list[bytes] = []
        for c in self._clients:
            c.flush()
            frames += c.receive()
        self._reap()
        return frames

    def fileno(self) -> int | None:
        return None if self._closed else self._poll.fileno()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            for c in self._clients:
                c.close()
            self._clients.clear()
            self._listener.close()
            self._poll.close()


class TcpClientTransport(_TransportBase):
    """``tcp:HOST:PORT``: one connection to a TCP server (no reconnect: a closed connection
    receives nothing and drops what is sent, counted in ``dropped_closed``)."""

    def __init__(self, host: str, port: int, url: str | None = None) -> None:
        self.url = url or f"tcp:{host}:{port}"
        addr = _resolve(self.url, host, port)
        try:
            sock = socket.create_connection(addr, timeout=_TCP_CONNECT_TIMEOUT_S)
        except OSError as exc:
            raise LinkOpenError(f"transport URL {self.url!r}: cannot connect: "
                                f"{exc.strerror or exc}", url=self.url) from None
        self._stream = _TcpStream(sock, addr)
        self._closed = False
        self.dropped_closed = 0

    @property
    def connected(self) -> bool:
        return self._stream.open

    @property
    def local_address(self) -> tuple[str, int]:
        return self._stream.sock.getsockname()

    def send(self, frame: bytes) -> None:
        if self._closed:
            raise LinkClosedError(f"{self.url}: send on a closed transport")
        if not self._stream.open:
            self.dropped_closed += 1
            return
        self._stream.send(frame)

    def receive(self) -> list[bytes]:
        if self._closed:
            return []
        self._stream.flush()
        return self._stream.receive()

    def fileno(self) -> int | None:
        return None if self._closed or not self._stream.open else self._stream.sock.fileno()

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            self._stream.close()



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
