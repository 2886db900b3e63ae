"""Who a socket listens to (issue 12, rows 4 and 5) and the TCP transports (issue 13).

References: the kernel's own view of the socket (getsockname) and datagrams sent by an
independent raw socket standing in for a stranger on the same machine.
"""

from __future__ import annotations

import select
import socket

import pytest

from links.errors import LinkOpenError
from links.transport import (
    TcpClientTransport,
    TcpServerTransport,
    Transport,
    UdpInTransport,
    UdpOutTransport,
    open_transport,
    parse_transport_url,
)

pytestmark = pytest.mark.realtime


def frame(seq: int, payload: bytes = bytes(9)) -> bytes:
    return bytes([0xFD, len(payload), 0, 0, seq, 1, 1, 0, 0, 0]) + payload + b"\x01\x02"


def receive_n(t: Transport, n: int, timeout_s: float = 2.0) -> list[bytes]:
    got: list[bytes] = []
    while len(got) < n:
        ready, _, _ = select.select([t.fileno()], [], [], timeout_s)
        if not ready:
            break
        got += t.receive()
    return got


def stranger() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def test_that_udpout_binds_the_route_address_not_every_interface():
    with UdpInTransport("127.0.0.1", 0) as server, \
            open_transport(f"udpout:127.0.0.1:{server.local_address[1]}") as client:
        assert client.local_address[0] == "127.0.0.1"


def test_that_udpout_takes_datagrams_from_its_target_only():
    with UdpInTransport("127.0.0.1", 0) as target, \
            open_transport(f"udpout:127.0.0.1:{target.local_address[1]}") as client:
        client.send(frame(0))
        assert receive_n(target, 1) == [frame(0)]
        s = stranger()
        try:
            s.sendto(frame(9), client.local_address)  # an unsigned ARM from a stranger
            target.send(frame(1))
            assert receive_n(client, 1) == [frame(1)]
            assert client.receive() == []
        finally:
            s.close()


def test_that_udpout_accept_any_takes_a_stranger_when_told():
    assert parse_transport_url("udpout:127.0.0.1:9?accept=any").accept_any
    with UdpInTransport("127.0.0.1", 0) as target, \
            open_transport(f"udpout:127.0.0.1:{target.local_address[1]}?accept=any") as client:
        assert isinstance(client, UdpOutTransport) and client.accept_any
        client.send(frame(0))
        s = stranger()
        try:
            s.sendto(frame(7), client.local_address)
            assert receive_n(client, 1) == [frame(7)]
        finally:
            s.close()


def test_that_an_unauthenticated_stranger_cannot_move_the_reply_address():
    authenticated = {frame(1), frame(2)}
    with UdpInTransport("127.0.0.1", 0, peer_filter=lambda f: f in authenticated) as vehicle:
        gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        gcs.bind(("127.0.0.1", 0))
        junk = stranger()
        try:
            gcs.sendto(frame(1), vehicle.local_address)
            assert receive_n(vehicle, 1) == [frame(1)]
            assert vehicle.peer == gcs.getsockname()
            for _ in range(3):
                junk.sendto(b"\x00", vehicle.local_address)  # one junk byte, repeatedly
            assert receive_n(vehicle, 3) == [b"\x00"] * 3  # handed on for the parser to drop
            assert vehicle.peer == gcs.getsockname()
            assert vehicle.unauthenticated_datagrams == 3
            vehicle.send(frame(5))  # telemetry still reaches the legitimate ground station
            gcs.settimeout(2.0)
            assert gcs.recvfrom(100)[0] == frame(5)
            gcs2 = stranger()  # the GCS moves port: an authenticated frame moves the replies
            try:
                gcs2.sendto(frame(2), vehicle.local_address)
                receive_n(vehicle, 1)
                assert vehicle.peer == gcs2.getsockname()
            finally:
                gcs2.close()
        finally:
            gcs.close()
            junk.close()


def test_that_without_a_filter_the_last_sender_gets_the_replies():
    with UdpInTransport("127.0.0.1", 0) as vehicle:
        s = stranger()
        try:
            s.sendto(frame(1), vehicle.local_address)
            receive_n(vehicle, 1)
            assert vehicle.peer == s.getsockname()
        finally:
            s.close()


def test_that_tcpin_serves_several_clients_and_tcp_connects_to_it():
    with open_transport("tcpin:127.0.0.1:0") as server:
        assert isinstance(server, TcpServerTransport) and isinstance(server, Transport)
        server.send(frame(0))  # nobody connected yet
        assert server.dropped_no_peer == 1
        port = server.local_address[1]
        with open_transport(f"tcp:127.0.0.1:{port}") as a, \
                open_transport(f"tcpout:127.0.0.1:{port}") as b:
            assert isinstance(a, TcpClientTransport)
            sent = [frame(i, bytes(range(i + 1))) for i in range(6)]
            for f in sent[:3]:
                a.send(f)
            for f in sent[3:]:
                b.send(f)
            got = receive_n(server, 6)
            assert sorted(got) == sorted(sent)
            assert server.client_count == 2
            server.send(frame(42))
            assert receive_n(a, 1) == [frame(42)]
            assert receive_n(b, 1) == [frame(42)]
        # both clients gone: the server notices and drops them
        ready, _, _ = select.select([server.fileno()], [], [], 2.0)
        server.receive()
        assert server.client_count == 0


def test_that_a_tcp_byte_stream_is_split_into_frames():
    with open_transport("tcpin:127.0.0.1:0") as server:
        raw = socket.create_connection(server.local_address, timeout=2.0)
        try:
            stream = b"".join(frame(i, bytes(28)) for i in range(4))
            raw.sendall(stream[:17])
            raw.sendall(stream[17:])
            assert receive_n(server, 4) == [frame(i, bytes(28)) for i in range(4)]
        finally:
            raw.close()


def test_that_a_tcp_client_to_nobody_is_an_open_error():
    with TcpServerTransport("127.0.0.1", 0) as probe:
        port = probe.local_address[1]
    with pytest.raises(LinkOpenError, match="cannot connect"):
        open_transport(f"tcp:127.0.0.1:{port}")


def test_that_a_closed_tcp_peer_drops_sends_instead_of_raising():
    with open_transport("tcpin:127.0.0.1:0") as server:
        client = open_transport(f"tcp:127.0.0.1:{server.local_address[1]}")
        receive_n(server, 0)
        select.select([server.fileno()], [], [], 1.0)
        server.receive()
        server.close()
        select.select([client.fileno()], [], [], 2.0)
        assert client.receive() == []
        assert not client.connected
        client.send(frame(1))
        assert client.dropped_closed == 1
        client.close()
