"""The link emulator under simulated time, and the link profiles.

References: exact arithmetic of the documented semantics (latency, serialization), binomial
statistics for loss / duplication / bit errors, the Gilbert-Elliott chain's analytical
stationary loss and mean burst length, the field notes' radio budgets, pymavlink's CRC.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct

import numpy as np
import pytest

from links.clock import SimClock
from links.emulator import DirectionEmulator, LinkEmulator, emulated_pair
from links.errors import LinkConfigError, LinkProfileError
from links.profiles import (
    DEFAULT_PROFILE,
    PROFILE_DIR,
    DirectionProfile,
    GilbertElliott,
    LinkProfile,
    Outage,
    list_profiles,
    load_profile,
    profile_from_dict,
)


def frame(i: int, size: int = 40) -> bytes:
    """A numbered frame of ``size`` bytes (the number is in the first 4 bytes)."""
    return struct.pack("<I", i) + bytes(size - 4)


def number(f: bytes) -> int:
    return struct.unpack_from("<I", f)[0]


def direction(rng_seed: int = 1, **kw) -> DirectionEmulator:
    return DirectionEmulator(DirectionProfile(**kw), np.random.default_rng(rng_seed))


def drive(d: DirectionEmulator, submits: list[tuple[float, bytes]]) -> list[tuple[float, bytes]]:
    """Event-driven lockstep run: every delivery is popped exactly at its due time."""
    out: list[tuple[float, bytes]] = []

    def drain(until: float) -> None:
        while (due := d.next_due_s()) is not None and due <= until:
            out.extend((due, f) for f in d.pop_due(due))

    for t, f in submits:
        drain(t)
        d.submit(f, t)
    drain(math.inf)
    return out


def periodic(n: int, period_s: float, size: int = 40) -> list[tuple[float, bytes]]:
    return [(k * period_s, frame(k, size)) for k in range(n)]


# ---- latency, jitter, reordering ---------------------------------------------------------------
def test_that_latency_is_exact_under_sim_time():
    emu = LinkEmulator.from_seed(LinkProfile("t", uplink=DirectionProfile(latency_ms=8.0),
                                             downlink=DirectionProfile(latency_ms=3.0)))
    clock = SimClock()
    gcs, vehicle = emulated_pair(emu, clock)
    for k in range(5):
        t = k * 0.02
        clock.sleep_until(t)
        gcs.send(frame(k))
        vehicle.send(frame(100 + k))
        clock.sleep_until(t + 0.0029)
        assert vehicle.receive() == [] and gcs.receive() == []
        clock.sleep_until(t + 0.003)
        assert gcs.receive() == [frame(100 + k)]
        clock.sleep_until(t + 0.0079)
        assert vehicle.receive() == []
        clock.sleep_until(t + 0.008)
        assert vehicle.receive() == [frame(k)]
    lat_up = emu.uplink.latency_s_samples
    np.testing.assert_allclose(lat_up, 0.008, rtol=0, atol=1e-12)
    np.testing.assert_allclose(emu.downlink.latency_s_samples, 0.003, rtol=0, atol=1e-12)


def test_that_jitter_never_reorders_unless_asked():
    d = direction(latency_ms=5.0, jitter_ms=20.0)
    out = drive(d, periodic(3000, 0.001))
    assert [number(f) for _, f in out] == list(range(3000))
    lat_ms = d.latency_s_samples * 1e3
    assert lat_ms.min() >= 5.0 - 1e-9
    assert np.percentile(lat_ms, 99) > 20.0  # the jitter is really there
    assert d.counters()["reordered"] == 0


def test_that_reordering_holds_frames_back_when_asked():
    d = direction(latency_ms=5.0, jitter_ms=2.0, reorder=0.1, reorder_delay_ms=10.0)
    n = 5000
    out = drive(d, periodic(n, 0.001))
    got = [number(f) for _, f in out]
    assert sorted(got) == list(range(n))
    # independent count: deliveries of a number lower than one already delivered
    highest, inversions = -1, 0
    for g in got:
        if g < highest:
            inversions += 1
        highest = max(highest, g)
    assert inversions == d.counters()["reordered"]
    sigma = math.sqrt(n * 0.1 * 0.9)
    assert abs(inversions - 0.1 * n) < 4 * sigma


# ---- loss --------------------------------------------------------------------------------------
def test_that_random_loss_delivers_the_configured_fraction():
    n = 10000
    d = direction(loss=0.1)
    out = drive(d, periodic(n, 0.001))
    c = d.counters()
    assert c["delivered"] == len(out) and c["dropped_loss"] == n - len(out)
    assert abs(len(out) / n - 0.9) < 0.02


@pytest.mark.parametrize(("p", "r", "loss_good", "loss_bad"), [
    (0.01, 0.25, 0.0, 1.0),
    (0.02, 0.10, 0.01, 0.6),
])
def test_that_burst_loss_matches_the_gilbert_elliott_chain(p, r, loss_good, loss_bad):
    n = 100_000
    ge = GilbertElliott(p, r, loss_good, loss_bad)
    d = direction(rng_seed=7, burst=ge)
    delivered = {number(f) for _, f in drive(d, periodic(n, 0.001, size=8))}
    lost = np.array([i not in delivered for i in range(n)])
    # analytical: stationary P(bad) = p / (p + r); loss = (1 - P(bad)) k + P(bad) h
    pi_bad = p / (p + r)
    expected_loss = (1 - pi_bad) * loss_good + pi_bad * loss_bad
    assert lost.mean() == pytest.approx(expected_loss, rel=0.12)
    if loss_good == 0.0 and loss_bad == 1.0:
        # losses are exactly the bad-state sojourns: geometric with mean 1 / r
        edges = np.flatnonzero(np.diff(np.concatenate([[0], lost.astype(int), [0]])))
        runs = edges[1::2] - edges[0::2]
        assert runs.mean() == pytest.approx(1.0 / r, rel=0.12)
        assert len(runs) == pytest.approx(n * pi_bad * r, rel=0.15)  # bursts per frame


# ---- corruption and duplication ----------------------------------------------------------------
def test_that_bit_errors_corrupt_the_expected_fraction_and_crc_drops_them():
    from pymavlink.dialects.v20 import common as mavlink2

    sender = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    frames = [mavlink2.MAVLink_attitude_message(k, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03).pack(sender)
              for k in range(20000)]
    bits = 8 * len(frames[0])
    assert bits == 320  # ATTITUDE is 40 bytes (field notes)
    ber = 2e-4
    d = direction(rng_seed=3, bit_error_rate=ber)
    out = drive(d, [(k * 1e-3, f) for k, f in enumerate(frames)])
    assert len(out) == len(frames)
    n_bad = sum(f != g for (_, f), g in zip(out, frames, strict=True))
    flipped = sum(bin(int.from_bytes(f, "big") ^ int.from_bytes(g, "big")).count("1")
                  for (_, f), g in zip(out, frames, strict=True))
    assert d.counters()["corrupted"] == n_bad
    p_frame = 1 - (1 - ber) ** bits
    n = len(frames)
    assert abs(n_bad - n * p_frame) < 4 * math.sqrt(n * p_frame * (1 - p_frame))
    assert flipped == pytest.approx(n * bits * ber, rel=0.1)
    good = 0
    for _, f in out:
        receiver = mavlink2.MAVLink(None)
        receiver.robust_parsing = True
        msgs = receiver.parse_buffer(f) or []
        good += sum(m.get_type() == "ATTITUDE" for m in msgs)
    assert good == n - n_bad


def test_that_duplication_delivers_extra_copies_next_to_the_original():
    n = 10000
    d = direction(duplicate=0.05, latency_ms=1.0)
    got = [number(f) for _, f in drive(d, periodic(n, 0.001))]
    dup = d.counters()["duplicated"]
    assert len(got) == n + dup
    assert got == sorted(got)  # copies are adjacent, order kept
    assert len(got) - len(set(got)) == dup
    assert abs(dup - 0.05 * n) < 4 * math.sqrt(n * 0.05 * 0.95)


# ---- bandwidth and queueing --------------------------------------------------------------------
def test_that_serialization_delay_is_exact_and_frames_queue_behind_each_other():
    bps, bits_per_byte, latency_s, size = 64000.0, 10, 0.002, 40
    d = direction(bandwidth_bps=bps, bits_per_byte=bits_per_byte, latency_ms=2.0)
    out = drive(d, [(0.0, frame(0)), (0.0, frame(1)), (0.0, frame(2)), (1.0, frame(3))])
    tx_s = size * bits_per_byte / bps  # 6.25 ms per frame
    expected = [(k + 1) * tx_s + latency_s for k in range(3)] + [1.0 + tx_s + latency_s]
    assert [t for t, _ in out] == pytest.approx(expected, abs=1e-12)
    assert d.counters()["queued_peak"] == 3


def test_that_queue_overflow_drops_and_counts():
    # 1000 B/s: a 100-byte frame holds the channel 0.1 s; at most 3 frames in the channel
    d = direction(bandwidth_bps=8000.0, queue_frames=3)
    for k in range(10):
        d.submit(frame(k, 100), 0.0)
    assert d.queued(0.0) == 3
    assert d.counters()["dropped_queue"] == 7
    assert d.queued(0.1) == 2  # the first has left the channel
    d.submit(frame(10, 100), 0.1)
    assert d.counters()["dropped_queue"] == 7
    d.submit(frame(11, 100), 0.1)
    assert d.counters()["dropped_queue"] == 8
    delivered = [number(f) for f in d.pop_due(10.0)]
    assert delivered == [0, 1, 2, 10]
    c = d.counters()
    assert (c["sent"], c["delivered"], c["queued_peak"]) == (12, 4, 3)


def fifty_hz_two_way(profile: LinkProfile, duration_s: float = 10.0):
    """ATTITUDE + LOCAL_POSITION_NED (40 B each) down and SET_ATTITUDE_TARGET (51 B) up at 50 Hz,
    the command sent 10 ms after the telemetry.  Returns the emulator and the uplink+downlink
    queue occupancy sampled each tick."""
    emu = LinkEmulator.from_seed(profile, 0)
    events = []
    for k in range(int(duration_s * 50)):
        t = k * 0.02
        events += [(t, 0, emu.downlink, frame(2 * k)), (t, 1, emu.downlink, frame(2 * k + 1)),
                   (t + 0.01, 2, emu.uplink, frame(k, 51))]
    events.sort(key=lambda e: (e[0], e[1]))
    occupancy = []
    for t, _, d, f in events:
        for dd in (emu.uplink, emu.downlink):
            while (due := dd.next_due_s()) is not None and due <= t:
                dd.pop_due(due)
        d.submit(f, t)
        occupancy.append(emu.uplink.queued(t) + emu.downlink.queued(t))
    for dd in (emu.uplink, emu.downlink):
        while (due := dd.next_due_s()) is not None:
            dd.pop_due(due)
    return emu, np.array(occupancy)


def test_that_sik_57600_cannot_carry_a_50_hz_loop():
    profile = load_profile("sik-57600")
    assert profile.uplink.bytes_per_s == 5760.0  # 57600 baud 8N1 (field notes)
    duration_s = 10.0
    emu, occupancy = fifty_hz_two_way(profile, duration_s)
    c = emu.counters()
    drops = c["uplink"]["dropped_queue"] + c["downlink"]["dropped_queue"]
    # offered 6550 B/s into a shared 5760 B/s: about 790 B/s must be dropped
    offered_bytes = (2 * 40 + 51) * 50 * duration_s
    carried = c["uplink"]["bytes_delivered"] + c["downlink"]["bytes_delivered"]
    assert carried <= 5760 * duration_s + 2 * 32 * 51
    assert carried >= 0.95 * 5760 * duration_s
    assert offered_bytes - carried == c["uplink"]["dropped_queue"] * 51 + \
        c["downlink"]["dropped_queue"] * 40
    assert drops > 0
    assert max(c["uplink"]["queued_peak"], c["downlink"]["queued_peak"]) == 32
    n = len(occupancy)
    assert occupancy[: n // 10].mean() < occupancy[-n // 10:].mean()  # the queue grows
    assert c["downlink"]["latency_ms"]["p99"] > 100.0


def test_that_usb_radio_20ms_carries_a_50_hz_loop_inside_the_period():
    profile = load_profile(DEFAULT_PROFILE)
    assert DEFAULT_PROFILE == "usb-radio-20ms"
    emu, occupancy = fifty_hz_two_way(profile)
    c = emu.counters()
    for d in ("uplink", "downlink"):
        assert c[d]["delivered"] == c[d]["sent"]
        assert c[d]["dropped_queue"] == c[d]["dropped_loss"] == c[d]["dropped_outage"] == 0
    assert c["downlink"]["queued_peak"] <= 2 and c["uplink"]["queued_peak"] <= 1
    # the seed's section 8.6: sensors -> radio -> USB -> controller -> back within 20 ms
    assert c["downlink"]["latency_ms"]["max"] + c["uplink"]["latency_ms"]["max"] < 20.0


# ---- outages -----------------------------------------------------------------------------------
def test_that_an_outage_drops_exactly_the_frames_in_flight_during_the_window():
    start_s, duration_s, latency_s = 1.0, 0.5, 0.008
    d = direction(latency_ms=8.0, outages=(Outage(start_s, duration_s),))
    submits = periodic(300, 0.01)
    out = drive(d, submits)
    expected_lost = {number(f) for t, f in submits
                     if t < start_s + duration_s and t + latency_s >= start_s}
    got = {number(f) for _, f in out}
    assert got == {number(f) for _, f in submits} - expected_lost
    assert d.counters()["dropped_outage"] == len(expected_lost) == 50
    assert not any(start_s <= t < start_s + duration_s for t, _ in out)


def test_that_the_outage_profile_is_500_ms_at_5_s_and_can_be_moved():
    p = load_profile("outage-500ms")
    assert [(o.start_s, o.duration_s) for o in p.uplink.outages] == [(5.0, 0.5)]
    assert p.downlink.outages == p.uplink.outages
    moved = p.with_outage_start(2.0)
    assert [(o.start_s, o.duration_s) for o in moved.downlink.outages] == [(2.0, 0.5)]
    with pytest.raises(LinkProfileError, match="no outages"):
        load_profile("ideal").with_outage_start(1.0)


# ---- determinism -------------------------------------------------------------------------------
EVERYTHING = DirectionProfile(latency_ms=3.0, jitter_ms=4.0, loss=0.05,
                              burst=GilbertElliott(0.02, 0.3), duplicate=0.02, reorder=0.05,
                              reorder_delay_ms=6.0, bit_error_rate=1e-4, bandwidth_bps=200000.0,
                              queue_frames=8)


def run_everything(seed: int, use_downlink: bool = True):
    emu = LinkEmulator.from_seed(LinkProfile("all", uplink=EVERYTHING, downlink=EVERYTHING),
                                 seed)
    up = drive(emu.uplink, periodic(2000, 0.002))
    down = drive(emu.downlink, periodic(2000, 0.002)) if use_downlink else None
    return up, down, emu.counters()


def test_that_the_same_seed_gives_the_same_deliveries_and_another_seed_does_not():
    a_up, a_down, a_c = run_everything(11)
    b_up, b_down, b_c = run_everything(11)
    assert a_up == b_up and a_down == b_down and a_c == b_c
    c_up, c_down, _ = run_everything(12)
    assert c_up != a_up and c_down != a_down
    assert a_up != a_down  # the directions draw from different generators
    solo_up, _, _ = run_everything(11, use_downlink=False)
    assert solo_up == a_up  # one direction's draws do not depend on the other's traffic


def test_that_counters_are_a_json_able_dict_with_every_count():
    _, _, c = run_everything(5)
    assert json.loads(json.dumps(c)) == c
    keys = {"sent", "delivered", "dropped_loss", "dropped_queue", "dropped_outage", "corrupted",
            "duplicated", "reordered", "queued", "queued_peak", "in_flight", "bytes_sent",
            "bytes_delivered", "latency_ms"}
    for d in ("uplink", "downlink"):
        assert keys <= set(c[d])
        assert c[d]["sent"] == (c[d]["delivered"] - c[d]["duplicated"] + c[d]["dropped_loss"]
                                + c[d]["dropped_queue"] + c[d]["dropped_outage"])
        assert c[d]["corrupted"] > 0 and c[d]["reordered"] > 0 and c[d]["dropped_loss"] > 0
    assert set(c["uplink"]["latency_ms"]) == {"count", "mean", "p50", "p99", "max"}


def test_that_half_duplex_directions_share_one_channel():
    d = DirectionProfile(bandwidth_bps=8000.0)  # 100 bytes = 0.1 s
    for duplex, expected_down_s in (("full", 0.1), ("half", 0.2)):
        emu = LinkEmulator.from_seed(LinkProfile("x", uplink=d, downlink=d, duplex=duplex))
        emu.uplink.submit(frame(0, 100), 0.0)
        emu.downlink.submit(frame(1, 100), 0.0)
        assert emu.uplink.next_due_s() == pytest.approx(0.1)
        assert emu.downlink.next_due_s() == pytest.approx(expected_down_s)


# ---- profiles ----------------------------------------------------------------------------------
def test_that_every_required_profile_loads_and_is_documented():
    names = set(list_profiles())
    assert {"ideal", "usb-radio-20ms", "xbee-250k", "sik-57600", "lossy-10pct",
            "outage-500ms"} <= names
    for name in names:
        p = load_profile(name)
        assert p.name == name and p.description
        assert (PROFILE_DIR / f"{name}.yaml").read_text().startswith(f"# {name}")
    assert load_profile("ideal").uplink == DirectionProfile()
    assert load_profile("lossy-10pct").uplink.loss == load_profile("lossy-10pct").downlink.loss \
        == 0.10
    with pytest.raises(dataclasses.FrozenInstanceError):
        load_profile("ideal").uplink.loss = 0.5  # type: ignore[misc]


def test_that_a_profile_loads_from_a_path(tmp_path):
    path = tmp_path / "mine.yaml"
    path.write_text("name: mine\nboth: {latency_ms: 4}\ndownlink: {latency_ms: 9}\n")
    p = load_profile(path)
    assert (p.uplink.latency_ms, p.downlink.latency_ms) == (4.0, 9.0)


@pytest.mark.parametrize(("raw", "field"), [
    ({"both": {"loss": 0.1}}, "name"),
    ({"name": "x", "both": {"loss": 1.5}}, "both.loss"),
    ({"name": "x", "uplink": {"latency_s": 1}}, "uplink.latency_s"),
    ({"name": "x", "downlink": {"jitter_ms": -1}}, "downlink.jitter_ms"),
    ({"name": "x", "uplink": {"bandwidth_bps": 0}}, "uplink.bandwidth_bps"),
    ({"name": "x", "uplink": {"queue_frames": 4}}, "uplink.queue_frames"),
    ({"name": "x", "uplink": {"reorder": 0.1}}, "uplink.reorder_delay_ms"),
    ({"name": "x", "uplink": {"burst": {"p_good_to_bad": 0.1}}}, "uplink.burst.p_bad_to_good"),
    ({"name": "x", "both": {"outages": [{"start_s": 1}]}}, "both.outages[0].duration_s"),
    ({"name": "x", "duplex": "simplex"}, "duplex"),
    ({"name": "x", "duplex": "half", "uplink": {"bandwidth_bps": 1000}}, "uplink.bandwidth_bps"),
    ({"name": "x", "speed": 3}, "speed"),
    ({"name": "x", "uplink": {"queue_frames": True, "bandwidth_bps": 10}}, "uplink.queue_frames"),
])
def test_that_profile_validation_names_the_field(raw, field):
    with pytest.raises(LinkProfileError) as info:
        profile_from_dict(raw, source="test")
    assert info.value.field == field
    assert f"test: {field}: " in str(info.value)


def test_that_an_unknown_profile_name_lists_the_known_ones():
    with pytest.raises(LinkConfigError, match="unknown link profile 'nope'.*usb-radio-20ms"):
        load_profile("nope")
