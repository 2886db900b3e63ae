"""Transports: URL parsing and its errors, UDP in/out, a pty serial pair, the in-process pair."""

from __future__ import annotations

import os
import select
import struct

import pytest

from links.errors import LinkClosedError, LinkConfigError, LinkOpenError
from links.transport import (
    SerialTransport,
    Transport,
    UdpInTransport,
    UdpOutTransport,
    _StreamSplitter,
    frame_length,
    open_transport,
    parse_transport_url,
    transport_pair,
)


def v2_frame(payload: bytes, signed: bool = False, seq: int = 0) -> bytes:
    """A MAVLink v2 frame laid out by hand from the spec (CRC bytes are arbitrary here)."""
    header = bytes([0xFD, len(payload), 0x01 if signed else 0x00, 0, seq, 1, 1, 30, 0, 0])
    return header + payload + b"\xaa\xbb" + (bytes(range(13)) if signed else b"")


def v1_frame(payload: bytes, seq: int = 0) -> bytes:
    return bytes([0xFE, len(payload), seq, 1, 1, 30]) + payload + b"\xcc\xdd"


def receive_n(t: Transport, n: int, timeout_s: float = 2.0) -> list[bytes]:
    """Receive until n frames arrived; select() bounds the wait (no sleeps)."""
    got: list[bytes] = []
    while len(got) < n:
        ready, _, _ = select.select([t.fileno()], [], [], timeout_s)
        if not ready:
            break
        got += t.receive()
    return got


@pytest.mark.parametrize(("url", "kind", "host", "port"), [
    ("udpin:0.0.0.0:14550", "udpin", "0.0.0.0", 14550),
    ("udp:127.0.0.1:14550", "udpin", "127.0.0.1", 14550),
    ("udpin://127.0.0.1:14540", "udpin", "127.0.0.1", 14540),
    ("udpout:localhost:14560", "udpout", "localhost", 14560),
    ("udpin:127.0.0.1:0", "udpin", "127.0.0.1", 0),
])
def test_that_udp_urls_parse(url, kind, host, port):
    spec = parse_transport_url(url)
    assert (spec.kind, spec.host, spec.port) == (kind, host, port)


@pytest.mark.parametrize(("url", "device", "baud"), [
    ("/dev/ttyUSB0:57600", "/dev/ttyUSB0", 57600),
    ("/dev/ttyACM0,921600", "/dev/ttyACM0", 921600),
    ("serial:/dev/pts/3:115200", "/dev/pts/3", 115200),
])
def test_that_serial_urls_parse(url, device, baud):
    spec = parse_transport_url(url)
    assert (spec.kind, spec.device, spec.baud) == ("serial", device, baud)


@pytest.mark.parametrize(("url", "why"), [
    ("", "empty"),
    ("ftp:127.0.0.1:5760", "unknown scheme"),
    ("udpin:127.0.0.1:5760?accept=any", "only udpout takes"),
    ("udpout:127.0.0.1:5760?x=1", "unknown option"),
    ("tcp:127.0.0.1:0", "out of range"),
    ("udpin:127.0.0.1", "missing port"),
    ("udpin::14550", "missing host"),
    ("udpout:127.0.0.1:abc", "not an integer"),
    ("udpout:127.0.0.1:0", "out of range"),
    ("udpin:127.0.0.1:70000", "out of range"),
    ("/dev/ttyUSB0", "missing baud"),
    ("/dev/ttyUSB0:fast", "not an integer"),
    ("/dev/ttyUSB0:12345", "unsupported baud"),
    ("serial:ttyUSB0:57600", "absolute path"),
    ("localhost", "expected udpin"),
])
def test_that_bad_urls_raise_a_config_error_naming_the_url(url, why):
    with pytest.raises(LinkConfigError) as info:
        open_transport(url)
    assert isinstance(info.value, ValueError)
    assert why in str(info.value)
    assert repr(url) in str(info.value)
    assert info.value.url == url


def test_that_unopenable_resources_raise_an_open_error(tmp_path):
    with UdpInTransport("127.0.0.1", 0) as taken:
        port = taken.local_address[1]
        with pytest.raises(LinkOpenError, match="cannot bind"):
            # no SO_REUSEADDR: a second relay on the same port fails instead of sharing it
            open_transport(f"udpin:127.0.0.1:{port}")
    with pytest.raises(LinkOpenError, match="cannot open"):
        open_transport(f"{tmp_path}/no-such-tty:57600")
    regular = tmp_path / "file"
    regular.write_bytes(b"")
    with pytest.raises(LinkOpenError, match="not a serial device"):
        open_transport(f"{regular}:57600")
    with pytest.raises(LinkOpenError, match="cannot resolve"):
        open_transport("udpout:no-such-host.invalid:14550")


def test_that_frame_length_follows_the_mavlink_framing():
    assert frame_length(v2_frame(bytes(28))) == 40  # ATTITUDE: 28-byte payload, 40 on the wire
    assert frame_length(v2_frame(bytes(28), signed=True)) == 53
    assert frame_length(v1_frame(bytes(9))) == 17  # v1 HEARTBEAT
    assert frame_length(b"\xfd\x05") is None
    with pytest.raises(ValueError, match="not a MAVLink STX"):
        frame_length(b"\x00\x01\x02")


def test_that_the_splitter_reassembles_frames_fed_byte_by_byte_and_skips_garbage():
    frames = [v2_frame(bytes(range(28)), seq=1), v1_frame(b"abcdefghi", seq=2),
              v2_frame(b"xyz", signed=True, seq=3)]
    stream = b"\x00\x11garbage" + b"".join(frames)
    splitter = _StreamSplitter()
    got = []
    for i in range(len(stream)):
        got += splitter.feed(stream[i:i + 1])
    assert got == frames
    assert splitter.skipped_bytes == 9


def test_that_the_splitter_passes_a_frame_with_a_bad_crc():
    frame = bytearray(v2_frame(bytes(28)))
    frame[-1] ^= 0xFF  # the CRC is wrong: the receiver's parser, not the splitter, drops it
    assert _StreamSplitter().feed(bytes(frame)) == [bytes(frame)]


@pytest.mark.realtime
def test_that_udpin_and_udpout_round_trip_on_loopback():
    with open_transport("udpin:127.0.0.1:0") as server:
        assert isinstance(server, UdpInTransport) and isinstance(server, Transport)
        server.send(b"lost")  # nobody has spoken yet: no peer to reply to
        assert server.dropped_no_peer == 1
        port = server.local_address[1]
        with open_transport(f"udpout:127.0.0.1:{port}") as client:
            assert isinstance(client, UdpOutTransport)
            sent = [v2_frame(bytes([i]) * 28, seq=i) for i in range(5)]
            for f in sent:
                client.send(f)
            assert receive_n(server, 5) == sent
            assert server.peer == ("127.0.0.1", client.local_address[1])
            replies = [v1_frame(bytes([i]) * 9, seq=i) for i in range(3)]
            for f in replies:
                server.send(f)
            assert receive_n(client, 3) == replies
            assert client.receive() == []
    assert server.fileno() is None
    with pytest.raises(LinkClosedError):
        server.send(b"x")


@pytest.mark.realtime
def test_that_a_pty_pair_carries_frames_both_ways():
    master, slave = os.openpty()
    try:
        path = os.ttyname(slave)
        with open_transport(f"{path}:57600") as port:
            assert isinstance(port, SerialTransport)
            frames = [v2_frame(struct.pack("<7f", *range(7)), seq=i) for i in range(4)]
            stream = b"".join(frames)
            os.write(master, stream[:25])  # a frame split across writes
            os.write(master, stream[25:])
            assert receive_n(port, 4) == frames
            reply = v2_frame(bytes(39))  # SET_ATTITUDE_TARGET-sized
            port.send(reply)
            got = b""
            while len(got) < len(reply):
                ready, _, _ = select.select([master], [], [], 2.0)
                assert ready
                got += os.read(master, 1024)
            assert got == reply
    finally:
        os.close(master)
        os.close(slave)


def test_that_the_in_process_pair_delivers_in_order_both_ways():
    a, b = transport_pair()
    with a, b:
        assert isinstance(a, Transport)
        for i in range(3):
            a.send(bytes([i]))
        b.send(b"back")
        assert b.receive() == [b"\x00", b"\x01", b"\x02"]
        assert b.receive() == []
        assert a.receive() == [b"back"]
        assert a.fileno() is None
    with pytest.raises(LinkClosedError):
        a.send(b"x")
