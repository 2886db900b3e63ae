"""``gcs latency``: TIMESYNC round trip and command-to-effect through the emulated link.

The references are independent computations from the link's documented semantics
(docs/LINKS.md) applied to the log of frames handed to the link: a channel that serializes
frames one after another (shared in half duplex) plus a fixed latency, and the vehicle's
documented timing (setpoint applied from the next on-board tick; ACTUATOR_OUTPUT_STATUS at its
stream's ticks).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import select
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from netutil import free_udp_port

from gcs.cli import main
from gcs.studies.latency import LatencyConfig, run_connect, run_embedded, with_fixed_latency
from links import mavlink as mv
from links.profiles import load_profile

REPO = Path(__file__).resolve().parent.parent
NS_MS = 1e-6  # the protocol's resolution (ts1 in ns), in ms


def decode(frame: bytes):
    return mv.MavlinkCodec(1, 1).decode(frame)[0]


def reference_dues(submissions, profile) -> list[tuple[float, float]]:
    """(earliest, latest) due time of each submitted frame: serialization behind the frames
    already in the channel, then latency plus a jitter in [0, jitter_ms]."""
    busy = {"uplink": -math.inf, "downlink": -math.inf}
    out = []
    for t, direction, frame in submissions:
        d = profile.uplink if direction == "uplink" else profile.downlink
        channel = "uplink" if profile.duplex == "half" else direction
        if d.bandwidth_bps is None:
            end = t
        else:
            end = (max(t, busy[channel])
                   + (len(frame) + d.frame_overhead_bytes) * d.bits_per_byte / d.bandwidth_bps)
            busy[channel] = end
        out.append((end + d.latency_ms / 1e3, end + (d.latency_ms + d.jitter_ms) / 1e3))
    return out


def timesync_references(result, profile) -> list[tuple[float, float]]:
    """Per answered request, the (min, max) round trip in ms the channel model predicts."""
    dues = reference_dues(result.submissions, profile)
    sent, replies = {}, {}
    for (t, direction, frame), due in zip(result.submissions, dues, strict=True):
        msg = decode(frame)
        if msg.get_type() != "TIMESYNC":
            continue
        if direction == "uplink":
            sent[msg.ts1] = (t, due)
        else:
            replies[msg.ts1] = (t, due)
    out = []
    for ts1 in result.probe.timesync_send_ns:
        t_req, (req_lo, req_hi) = sent[ts1]
        t_rep, (rep_lo, rep_hi) = replies[ts1]
        # the vehicle answers the moment the request is delivered
        assert req_lo - 1e-12 <= t_rep <= req_hi + 1e-12
        out.append((1e3 * (rep_lo - t_req), 1e3 * (rep_hi - t_req)))
    return out


def timesync_only(count: int = 20, rate_hz: float = 20.0, seed: int = 0) -> LatencyConfig:
    return LatencyConfig(count=count, rate_hz=rate_hz, command=False, seed=seed)


def test_that_the_ideal_link_has_a_zero_round_trip_in_lockstep():
    r = run_embedded(load_profile("ideal"), timesync_only())
    rtt = r.probe.timesync_rtt_ms()
    assert len(rtt) == 20 and None not in rtt
    assert max(abs(x) for x in rtt) <= NS_MS
    assert r.timesync()["loss"] == 0.0


def test_that_a_fixed_latency_override_gives_exactly_that_round_trip(capsys):
    profile = with_fixed_latency(load_profile("ideal"), 37.5)
    assert profile.uplink.latency_ms == profile.downlink.latency_ms == 18.75
    r = run_embedded(profile, timesync_only(seed=4))
    rtt = np.array(r.probe.timesync_rtt_ms())
    assert np.all(np.abs(rtt - 37.5) <= NS_MS)
    rc = main(["latency", "--profile", "ideal", "--latency-ms", "37.5", "--timesync-only",
               "--count", "10", "--rate-hz", "20", "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for q in ("min", "p50", "p90", "p99", "max"):
        assert abs(d["timesync_rtt_ms"][q] - 37.5) <= NS_MS
    assert d["timesync_p50_minus_expected_ms"] == pytest.approx(0.0, abs=NS_MS)


def test_that_usb_radio_round_trips_are_what_the_channel_model_predicts_exactly_without_jitter():
    radio = load_profile("usb-radio-20ms")
    no_jitter = dataclasses.replace(
        radio, uplink=dataclasses.replace(radio.uplink, jitter_ms=0.0),
        downlink=dataclasses.replace(radio.downlink, jitter_ms=0.0))
    r = run_embedded(no_jitter, timesync_only(count=40, rate_hz=10.0, seed=1))
    assert r.link_counters["uplink"]["dropped_queue"] == 0
    refs = timesync_references(r, no_jitter)
    measured = r.probe.timesync_rtt_ms()
    for (lo, hi), m in zip(refs, measured, strict=True):
        assert lo == pytest.approx(hi)
        assert abs(m - lo) <= 2 * NS_MS
    # the idle-channel figure is the floor; the telemetry sharing the half-duplex channel
    # delays some requests or answers
    idle = r.expected()["min"]
    assert idle == pytest.approx(10.0 + 1e3 * 2 * (24 + 19) * 8 / 250e3, abs=0.1)
    assert min(measured) >= idle - 2 * NS_MS and max(measured) > idle + 1.0


def test_that_usb_radio_round_trips_stay_inside_the_jitter_bounds_of_the_model():
    radio = load_profile("usb-radio-20ms")
    r = run_embedded(radio, timesync_only(count=40, rate_hz=10.0, seed=2))
    refs = timesync_references(r, radio)
    measured = r.probe.timesync_rtt_ms()
    for (lo, hi), m in zip(refs, measured, strict=True):
        assert lo - 2 * NS_MS <= m <= hi + 2 * NS_MS
    # the request's jitter is pinned by the logged time of the answer; the answer's own
    # jitter (up to 1 ms) is what is left
    assert hi - lo == pytest.approx(1.0)


def test_that_lossy_10pct_loses_about_19_percent_of_round_trips():
    r = run_embedded(load_profile("lossy-10pct"), timesync_only(count=300, rate_hz=50.0, seed=5))
    s = r.timesync()
    assert s["sent"] == 300 and s["lost"] == 300 - s["answered"]
    # 1 - 0.9^2 = 0.19, binomial sigma over 300 = 0.023
    assert abs(s["loss"] - 0.19) < 0.07
    # the uplink alone loses ~10 %: the vehicle answered ~90 % of the requests
    answered_by_vehicle = sum(1 for _, d, f in r.submissions
                              if d == "downlink" and decode(f).get_type() == "TIMESYNC")
    assert abs(answered_by_vehicle / 300 - 0.9) < 0.06
    assert s["answered"] <= answered_by_vehicle


def test_that_command_to_effect_is_the_link_plus_the_wait_for_the_next_status_frame():
    """With a fixed 10 ms each way: effect = 10 ms up, then the wait for the first
    ACTUATOR_OUTPUT_STATUS emitted after the arrival (the vehicle runs a tick when its end is
    reached, with the frames received by then, as ``run_vehicle`` does), then 10 ms down."""
    profile = with_fixed_latency(load_profile("ideal"), 20.0)
    r = run_embedded(profile, LatencyConfig(count=20, rate_hz=5.0, seed=3))
    tick = r.vehicle_tick_s
    status_times = [t for t, d, f in r.submissions
                    if d == "downlink" and decode(f).get_type() == "ACTUATOR_OUTPUT_STATUS"]
    period = np.median(np.diff(status_times))
    assert period == pytest.approx(0.1, abs=1e-6)  # SR_ACT_STATUS default 10 Hz
    effects = r.probe.command_effect_ms()
    assert None not in effects
    for sent, effect in zip(r.probe.command_send_s, effects, strict=True):
        shown = min(t for t in status_times if t > sent + 0.010)
        assert effect == pytest.approx(1e3 * (shown + 0.010 - sent), abs=1e-6)
        assert 20.0 <= effect <= 20.0 + 1e3 * (period + tick) + 1e-6
    # the quantisation is sampled, not fixed: effects spread over most of a status period
    assert max(effects) - min(effects) > 50.0
    assert r.probe.teardown_ok is True
    assert r.probe.vmax_estimate_v == pytest.approx(12.6, rel=1e-6)


def test_that_command_to_effect_exceeds_the_round_trip_on_the_default_link(capsys):
    rc = main(["latency", "--count", "20", "--json", "--seed", "7"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    ts, cmd = d["timesync_rtt_ms"], d["command_effect_ms"]
    assert d["profile"] == "usb-radio-20ms" and d["mode"] == "lockstep"
    assert ts["loss"] == 0.0 and cmd["loss"] == 0.0
    assert cmd["min"] >= ts["min"] and cmd["p50"] > ts["p50"]
    # at most: the slowest round trip, one status period and one tick of waiting, and the
    # larger frames' extra air time (55 B up, 56 B down vs 24 B)
    extra_air_ms = 1e3 * (31 + 32) * 8 / 250e3
    assert cmd["max"] <= ts["max"] + 100.0 + 4.0 + extra_air_ms + 25.0
    assert d["status_rate_hz"] == pytest.approx(10.0, abs=1.5)


@pytest.mark.parametrize(("args", "what"), [
    (["--profile", "no-such-link"], "no-such-link"),
    (["--count", "0"], "--count"),
    (["--count", "-5"], "--count"),
    (["--rate-hz", "1"], "--rate-hz"),
    (["--rate-hz", "0", "--timesync-only"], "--rate-hz"),
    (["--latency-ms", "-1"], "--latency-ms"),
    (["--timeout-s", "0"], "--timeout-s"),
    (["--connect", "ftp:127.0.0.1:5"], "ftp:127.0.0.1:5"),
])
def test_that_bad_latency_arguments_exit_2_with_one_line(capsys, args, what):
    rc = main(["latency", *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and what in err




@pytest.mark.realtime
def test_that_a_real_relay_and_sitl_give_the_profiles_round_trip():
    p_vehicle, p_gcs = free_udp_port(), free_udp_port()
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    sitl = subprocess.Popen([sys.executable, "-m", "gcs.cli", "sitl", "--mavlink",
                             f"udpout:127.0.0.1:{p_vehicle}"], cwd=REPO, env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    relay = subprocess.Popen([sys.executable, "-m", "gcs.cli", "link", "--profile",
                              "usb-radio-20ms", "--vehicle", f"udpin:127.0.0.1:{p_vehicle}",
                              "--gcs", f"udpout:127.0.0.1:{p_gcs}"], cwd=REPO, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        ready, _, _ = select.select([relay.stderr], [], [], 20.0)
        assert ready and "ready" in relay.stderr.readline()
        profile = load_profile("usb-radio-20ms")
        r = run_connect(f"udpin:127.0.0.1:{p_gcs}",
                        LatencyConfig(count=15, rate_hz=5.0, timeout_s=2.0,
                                      setup_timeout_s=30.0), profile)
    finally:
        for p in (sitl, relay):
            p.terminate()
        for p in (sitl, relay):
            try:
                p.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
    ts, cmd = r.timesync(), r.command()
    exp = r.expected()
    assert ts["loss"] == 0.0
    # the floor is physical; above it a generous allowance for a shared, loaded machine
    # (telemetry queueing on the half-duplex channel, the vehicle's 4 ms poll, scheduling)
    assert exp["min"] - 0.5 <= ts["p50"] <= exp["p50"] + 15.0
    assert cmd["answered"] >= 12 and cmd["min"] >= ts["min"]
