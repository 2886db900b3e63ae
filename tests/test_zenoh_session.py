"""zenoh session defaults, overrides and errors (links/zenoh_session.py).

References: the safe configuration written down in FIELD_NOTES (peer, loopback listener, no
multicast, no gossip) and zenoh's own parser (``zenoh.Config.get_json``) reading back what we
built.  Sessions use ephemeral loopback ports, never multicast.
"""

from __future__ import annotations

import json
import socket

import pytest
import zenoh

from gcs.telemetry.publisher import collect, wait_for_subscriber
from links.zenoh_session import (
    DEFAULT_ENDPOINT,
    Role,
    ZenohConfigError,
    ZenohEndpointBusyError,
    ZenohOptions,
    build_config,
    free_loopback_endpoint,
    open_session,
    resolve,
)


def _zenoh_view(options: ZenohOptions, path: str):
    return json.loads(build_config(options).get_json(path))


def test_that_the_default_publisher_listens_on_loopback_only_and_never_scouts():
    opts = ZenohOptions(role=Role.PUBLISHER)
    assert _zenoh_view(opts, "mode") == "peer"
    assert _zenoh_view(opts, "listen/endpoints") == ["tcp/127.0.0.1:7447"]
    assert _zenoh_view(opts, "connect/endpoints") == []
    assert _zenoh_view(opts, "scouting/multicast/enabled") is False
    assert _zenoh_view(opts, "scouting/gossip/enabled") is False
    # zenoh's own default is the opposite on both counts (what we protect against)
    assert json.loads(zenoh.Config().get_json("scouting/multicast/enabled")) in (None, True)


def test_that_a_monitor_connects_to_the_publisher_default_and_listens_nowhere():
    opts = ZenohOptions(role=Role.MONITOR)
    assert _zenoh_view(opts, "connect/endpoints") == [DEFAULT_ENDPOINT]
    assert _zenoh_view(opts, "listen/endpoints") == []
    assert _zenoh_view(ZenohOptions(role=Role.PUBLISHER), "listen/endpoints") == [DEFAULT_ENDPOINT]


def test_that_a_router_role_is_router_mode():
    assert _zenoh_view(ZenohOptions(role=Role.ROUTER), "mode") == "router"


def test_that_naming_any_endpoint_drops_the_role_default():
    opts = ZenohOptions(role=Role.PUBLISHER, connect=("tcp/10.0.0.2:7447",))
    assert _zenoh_view(opts, "connect/endpoints") == ["tcp/10.0.0.2:7447"]
    assert _zenoh_view(opts, "listen/endpoints") == []
    opts = ZenohOptions(role=Role.MONITOR, listen=("tcp/127.0.0.1:7500", "tcp/127.0.0.1:7501"))
    assert _zenoh_view(opts, "listen/endpoints") == ["tcp/127.0.0.1:7500", "tcp/127.0.0.1:7501"]
    assert _zenoh_view(opts, "connect/endpoints") == []


def test_that_a_config_file_is_merged_over_the_safe_defaults(tmp_path):
    f = tmp_path / "z.json5"
    f.write_text('// a deployment\n'
                 '{mode: "client", connect: {endpoints: ["tcp/10.1.2.3:7447"],},}\n')
    opts = ZenohOptions.from_cli(Role.PUBLISHER, config_file=f)
    assert _zenoh_view(opts, "mode") == "client"
    assert _zenoh_view(opts, "connect/endpoints") == ["tcp/10.1.2.3:7447"]
    assert _zenoh_view(opts, "listen/endpoints") == []  # the file named endpoints: no default
    assert _zenoh_view(opts, "scouting/multicast/enabled") is False  # not mentioned: stays safe
    # an explicit setting in the file wins over the safe default
    f.write_text('{scouting: {multicast: {enabled: true}}}')
    assert _zenoh_view(opts, "scouting/multicast/enabled") is True
    assert _zenoh_view(opts, "listen/endpoints") == [DEFAULT_ENDPOINT]


def test_that_cli_endpoints_and_mode_override_the_file(tmp_path):
    f = tmp_path / "z.json5"
    f.write_text('{mode: "client", listen: {endpoints: ["tcp/127.0.0.1:9000"]}}')
    opts = ZenohOptions.from_cli(Role.PUBLISHER, config_file=f, listen=["tcp/127.0.0.1:9001"],
                                 mode="peer")
    cfg = resolve(opts)
    assert cfg["mode"] == "peer"
    assert cfg["listen"]["endpoints"] == ["tcp/127.0.0.1:9001"]


@pytest.mark.parametrize(
    "text, fragment",
    [("{mode: ", "not valid JSON5"), ("[1, 2]", "top level must be an object"),
     ('{mode: "sideways"}', "rejected by zenoh")],
)
def test_that_a_bad_config_file_is_named_in_the_error(tmp_path, text, fragment):
    f = tmp_path / "broken.json5"
    f.write_text(text)
    with pytest.raises(ZenohConfigError) as info:
        build_config(ZenohOptions.from_cli(Role.MONITOR, config_file=f))
    assert str(f) in str(info.value) and fragment in str(info.value)
    assert info.value.path == str(f)


def test_that_a_missing_config_file_is_named(tmp_path):
    f = tmp_path / "absent.json5"
    with pytest.raises(ZenohConfigError, match="absent.json5"):
        build_config(ZenohOptions(config_file=f))


@pytest.mark.parametrize("endpoint", ["localhost", "/127.0.0.1:7447", "udp"])
def test_that_a_malformed_endpoint_is_named(endpoint):
    with pytest.raises(ZenohConfigError) as info:
        build_config(ZenohOptions(connect=(endpoint,)))
    assert repr(endpoint) in str(info.value)
    assert info.value.endpoint == endpoint


def test_that_an_unknown_mode_is_rejected():
    with pytest.raises(ZenohConfigError, match="'sideways'"):
        build_config(ZenohOptions(mode="sideways"))


def test_that_a_busy_listen_port_fails_naming_the_endpoint():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        endpoint = f"tcp/127.0.0.1:{s.getsockname()[1]}"
        with pytest.raises(ZenohEndpointBusyError) as info, open_session(
            ZenohOptions(listen=(endpoint,))
        ):
            pass
    assert endpoint in str(info.value) and info.value.endpoint == endpoint


def test_that_a_client_with_nobody_to_connect_to_fails_clearly():
    endpoint = free_loopback_endpoint()
    with pytest.raises(ZenohConfigError, match="cannot open zenoh session"), open_session(
        ZenohOptions(role=Role.MONITOR, mode="client", connect=(endpoint,))
    ):
        pass


def test_that_a_peer_and_a_monitor_find_each_other_without_multicast():
    endpoint = free_loopback_endpoint()
    with open_session(ZenohOptions(listen=(endpoint,))) as pub_side, open_session(
        ZenohOptions(role=Role.MONITOR, connect=(endpoint,))
    ) as sub_side:
        def send():
            assert wait_for_subscriber(pub_side, "t/x", 10.0)
            pub_side.put("t/x", b"hello")

        got = collect(sub_side, "t/**", count=1, timeout_s=10.0, on_ready=send)
    assert [(r.key, r.payload) for r in got] == [("t/x", b"hello")]
    assert pub_side.is_closed() and sub_side.is_closed()


def test_that_a_router_session_relays_between_two_clients():
    endpoint = free_loopback_endpoint()
    client = ZenohOptions(role=Role.MONITOR, mode="client", connect=(endpoint,))
    with open_session(ZenohOptions(role=Role.ROUTER, listen=(endpoint,))) as router, \
            open_session(client) as a, open_session(client) as b:
        assert router.info.zid() not in (a.info.zid(), b.info.zid())
        assert list(a.info.peers_zid()) == []  # clients talk only through the router
        assert list(a.info.routers_zid()) == [router.info.zid()]

        def send():
            assert wait_for_subscriber(a, "relay/k", 10.0)
            a.put("relay/k", b"through the router")

        got = collect(b, "relay/*", count=1, timeout_s=10.0, on_ready=send)
    assert [r.payload for r in got] == [b"through the router"]
