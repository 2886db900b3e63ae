"""Issue 12 row 7: a flood of any message kind on loopback costs the real-time vehicle a bounded
share of each poll period: it keeps >= 0.9 x wall-clock progress and its 1 Hz heartbeat, and a
PARAM_REQUEST_LIST flood buys no more replies than the parameter stream's rate.

Each flood is bounded (3 s, at most 3 million frames, 127.0.0.1 only) and stops by itself; the
vehicle is a child process (its own interpreter, so the flooder does not share its GIL)."""

from __future__ import annotations

import ast

import pytest
from floodutil import flood, flood_frame, progress, start_vehicle
from netutil import free_udp_port

FLOOD_S = 3.0


@pytest.mark.parametrize("kind", ["PARAM_REQUEST_LIST", "REQUEST_MESSAGE", "junk"])
def test_that_the_vehicle_keeps_real_time_and_its_heartbeat_under_a_flood(kind):
    port = free_udp_port()
    proc = start_vehicle(port, FLOOD_S + 2.0)
    try:
        sent, got = flood(port, flood_frame(kind), FLOOD_S, max_frames=3_000_000)
        out = proc.communicate(timeout=30)[0]
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    ratio, gap_s = progress(got)
    assert sent > 10_000  # it was a flood
    assert ratio >= 0.9, ratio
    assert gap_s <= 1.5, gap_s  # the 1 Hz heartbeat kept going
    counters = ast.literal_eval(out.split("counters", 1)[1].strip())
    assert counters["rx_budget_dropped"] + counters["rate_limited"] > 0
    if kind == "PARAM_REQUEST_LIST":
        # served at the parameter stream's rate, not once per request
        assert counters["mavlink_frames_sent"] < 2 * (FLOOD_S + 2.0) * (500 + 400)
