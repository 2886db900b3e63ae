"""The telemetry publisher (gcs/telemetry/publisher.py) seen from a second, independent zenoh
session.

References: the values put into the MAVLink encoder (what a vehicle sends), the encoder's own
frame bytes, numpy's rad2deg / norm, and counts of what was published.  Ephemeral loopback ports.
"""

from __future__ import annotations

import json
import math
import threading

import numpy as np
import pytest

from core.estimate import StateEstimate
from gcs import errors as gcs_errors
from gcs.cli import main
from gcs.telemetry.publisher import (
    KEY_RAW,
    DropOldestQueue,
    TelemetryPublisher,
    collect,
    format_live_line,
    link_loss,
    mavlink_envelope,
    wait_for_queryable,
    wait_for_subscriber,
)
from links.clock import RealTimeClock, SimClock
from links.mavlink import MavlinkCodec, message_to_dict
from links.zenoh_session import (
    Role,
    ZenohConfigError,
    ZenohOptions,
    free_loopback_endpoint,
    open_session,
)

ATTITUDE = dict(time_boot_ms=1234, roll=0.1, pitch=-0.2, yaw=1.5, rollspeed=0.01,
                pitchspeed=-0.02, yawspeed=0.03)


def vehicle_frames(n: int, sysid: int = 1) -> list[bytes]:
    """ATTITUDE frames as a vehicle (sysid, compid 1) would send them."""
    codec = MavlinkCodec(sysid, 1)
    return [codec.pack("ATTITUDE", **{**ATTITUDE, "time_boot_ms": 1000 + i}) for i in range(n)]


def decoded(frames: list[bytes]):
    gcs = MavlinkCodec(255, 190)
    return [m for f in frames for m in gcs.decode(f)]


@pytest.fixture()
def endpoint():
    return free_loopback_endpoint()


@pytest.fixture()
def monitor_session(endpoint):
    with open_session(ZenohOptions(role=Role.MONITOR, connect=(endpoint,))) as s:
        yield s


def publisher(endpoint, **kw) -> TelemetryPublisher:
    return TelemetryPublisher(options=ZenohOptions(listen=(endpoint,)), **kw)


def test_that_decoded_messages_arrive_as_json_on_the_mavlink_server_keys(endpoint, monitor_session):
    frames = vehicle_frames(3, sysid=7)
    msgs = decoded(frames)
    with publisher(endpoint) as tp:
        def send():
            assert wait_for_subscriber(tp.session, "mavlink/7/1/ATTITUDE", 10.0)
            assert wait_for_subscriber(tp.session, KEY_RAW, 10.0)
            for m in msgs:
                tp.publish_message(m)

        got = collect(monitor_session, ["mavlink/*/*/*", KEY_RAW], count=6, timeout_s=10.0,
                      on_ready=send)
    decoded_samples = [r for r in got if r.key != KEY_RAW]
    raw_samples = [r.payload for r in got if r.key == KEY_RAW]
    assert [r.key for r in decoded_samples] == ["mavlink/7/1/ATTITUDE"] * 3
    for i, r in enumerate(decoded_samples):
        d = r.json()
        assert d["header"] == {"system_id": 7, "component_id": 1, "sequence": i}
        body = d["message"]
        assert body["type"] == "ATTITUDE" and body["time_boot_ms"] == 1000 + i
        for name in ("roll", "pitch", "yaw", "rollspeed", "pitchspeed", "yawspeed"):
            assert body[name] == pytest.approx(ATTITUDE[name], rel=1e-6)  # float32 on the wire
    assert raw_samples == frames  # the vehicle's frames, byte for byte


def test_that_a_message_dict_and_a_message_give_the_same_envelope():
    (msg,) = decoded(vehicle_frames(1, sysid=3))
    a = mavlink_envelope(msg)
    b = mavlink_envelope(message_to_dict(msg))
    assert a[:4] == b[:4]
    assert a[2] == "ATTITUDE" and (a[0], a[1]) == (3, 1)
    c = mavlink_envelope(a[3])  # an envelope passes through
    assert c[:4] == a[:4]


def test_that_state_link_and_mission_payloads_carry_their_units(endpoint, monitor_session):
    est = StateEstimate(
        t_s=12.5, position_ned_m=np.array([1.0, -2.0, -3.0]),
        velocity_ned_mps=np.array([3.0, 4.0, 0.0]), euler_rad=np.array([0.1, -0.2, 3.0]),
        rates_frd_rad_s=np.array([0.5, 0.0, -0.5]),
    )
    link = {"uplink": {"sent": 200, "delivered": 190, "dropped_loss": 8, "dropped_queue": 2},
            "downlink": {"sent": 400, "delivered": 400}}
    with publisher(endpoint, clock=SimClock(3.0)) as tp:
        def send():
            assert wait_for_subscriber(tp.session, "fnn-gcs/4/mission", 10.0)
            tp.publish_state(4, est, wind_ned_mps=(1.5, 0.0, 0.0), phase="cruise")
            assert tp.publish_link(4, link)
            tp.publish_mission(4, "done", 1.0, metrics={"rms_m": 0.12})

        got = {r.key: r.json() for r in collect(
            monitor_session, "fnn-gcs/4/*", count=3, timeout_s=10.0, on_ready=send)}
    state = got["fnn-gcs/4/state"]
    assert state["t_s"] == 12.5 and state["phase"] == "cruise"
    assert state["position_ned_m"] == [1.0, -2.0, -3.0]
    assert state["velocity_ned_mps"] == [3.0, 4.0, 0.0]
    assert state["speed_mps"] == pytest.approx(np.linalg.norm([3.0, 4.0, 0.0]))
    np.testing.assert_allclose(state["euler_deg"], np.rad2deg([0.1, -0.2, 3.0]))
    np.testing.assert_allclose(state["rates_frd_deg_s"], np.rad2deg([0.5, 0.0, -0.5]))
    assert state["wind_ned_mps"] == [1.5, 0.0, 0.0]
    assert got["fnn-gcs/4/link"] == {"t_s": 3.0, "counters": link}
    assert got["fnn-gcs/4/mission"] == {"t_s": 3.0, "phase": "done", "progress": 1.0,
                                        "metrics": {"rms_m": 0.12}}


def test_that_non_finite_values_become_null(endpoint, monitor_session):
    with publisher(endpoint) as tp:
        def send():
            assert wait_for_subscriber(tp.session, "fnn-gcs/1/state", 10.0)
            tp.publish_state_values(1, t_s=0.0, position_ned_m=[math.nan, 0, 0],
                                    velocity_ned_mps=[0, 0, 0], euler_rad=[0, math.inf, 0],
                                    rates_frd_rad_s=[0, 0, 0])

        (r,) = collect(monitor_session, "fnn-gcs/1/state", count=1, timeout_s=10, on_ready=send)
    state = json.loads(r.payload)  # strict JSON: no NaN tokens
    assert state["position_ned_m"][0] is None and state["euler_deg"][1] is None


def test_that_link_counters_go_out_once_per_period_of_the_clock(endpoint):
    clock = SimClock()
    calls = []

    def counters():
        calls.append(clock.now())
        return {"sent": len(calls)}

    with publisher(endpoint, clock=clock, start=False) as tp:
        sent_at = []
        for _ in range(250):  # 5 s of a 50 Hz loop
            if tp.publish_link(1, counters):
                sent_at.append(clock.now())
            clock.advance(0.02)
        assert tp.stats["enqueued"] == len(sent_at) == len(calls)
    assert len(sent_at) == 5
    assert np.all(np.diff(sent_at) >= 1.0 - 1e-9) and np.all(np.diff(sent_at) < 1.0 + 0.02 + 1e-9)


def test_that_the_params_queryable_answers_with_the_supplied_dict(endpoint, monitor_session):
    with publisher(endpoint) as tp:
        tp.set_params(2, {"FNN_KP": 1.5, "ATT_MAX_DEG": 28.0})

        assert wait_for_queryable(monitor_session, "fnn-gcs/2/params", 10.0)

        def ask(selector):
            return list(monitor_session.get(selector, timeout=5.0))

        (reply,) = ask("fnn-gcs/*/params")
        assert str(reply.ok.key_expr) == "fnn-gcs/2/params"
        assert json.loads(reply.ok.payload.to_bytes()) == {"FNN_KP": 1.5, "ATT_MAX_DEG": 28.0}
        (one,) = ask("fnn-gcs/2/params?name=ATT_MAX_DEG")
        assert json.loads(one.ok.payload.to_bytes()) == {"ATT_MAX_DEG": 28.0}
        (missing,) = ask("fnn-gcs/2/params?name=NOPE")
        assert missing.ok is None and b"NOPE" in missing.err.payload.to_bytes()
        tp.set_params(2, {"FNN_KP": 2.0})
        (updated,) = ask("fnn-gcs/2/params")
        assert json.loads(updated.ok.payload.to_bytes()) == {"FNN_KP": 2.0}


def test_that_each_vehicle_has_a_liveliness_token_until_close(endpoint, monitor_session):
    events = []
    both_alive, gone = threading.Event(), threading.Event()

    def on_alive(sample):
        events.append((str(sample.key_expr), str(sample.kind).rsplit(".", 1)[-1]))
        if sum(kind == "PUT" for _, kind in events) == 2:
            both_alive.set()
        if events[-1][1] == "DELETE":
            gone.set()

    sub = monitor_session.liveliness().declare_subscriber("fnn-gcs/*/alive", on_alive,
                                                          history=True)
    tp = publisher(endpoint)
    tp.add_vehicle(1)
    tp.publish_message(decoded(vehicle_frames(1, sysid=9))[0])  # sysid 9 appears on its own
    assert both_alive.wait(10.0), events
    alive = sorted(str(r.ok.key_expr)
                   for r in monitor_session.liveliness().get("fnn-gcs/*/alive", timeout=5.0))
    assert alive == ["fnn-gcs/1/alive", "fnn-gcs/9/alive"]
    tp.close()
    assert gone.wait(10.0), events
    sub.undeclare()
    assert ("fnn-gcs/1/alive", "DELETE") in events


def test_that_the_queue_drops_the_oldest_when_nothing_drains(endpoint, monitor_session):
    tp = publisher(endpoint, queue_size=8, start=False, state_inline=False)
    try:
        for i in range(20):
            tp.publish_state_values(5, t_s=float(i), position_ned_m=(0, 0, 0),
                                    velocity_ned_mps=(0, 0, 0), euler_rad=(0, 0, 0),
                                    rates_frd_rad_s=(0, 0, 0))
        assert tp.stats["dropped"] == 12 and tp.stats["queued"] == 8

        def send():
            assert wait_for_subscriber(tp.session, "fnn-gcs/5/state", 10.0)
            tp.start()

        got = collect(monitor_session, "fnn-gcs/5/state", count=8, timeout_s=10, on_ready=send)
    finally:
        tp.close()
    assert [r.json()["t_s"] for r in got] == [float(i) for i in range(12, 20)]
    assert tp.stats["published"] == 8


def test_that_publishing_never_blocks_with_no_thread_and_no_subscriber(endpoint):
    tp = publisher(endpoint, queue_size=64, start=False)
    (msg,) = decoded(vehicle_frames(1))
    done = threading.Event()

    def flood():
        for _ in range(20_000):
            tp.publish_message(msg)
        done.set()

    worker = threading.Thread(target=flood, daemon=True)
    worker.start()
    worker.join(30.0)
    try:
        assert done.is_set(), "publish_message blocked"
        assert tp.stats["dropped"] == 20_000 - 64
    finally:
        tp.close()


def test_that_an_inline_state_goes_out_without_the_thread(endpoint, monitor_session):
    """The state is put on the caller's thread: it arrives with the sending thread never
    started (a queued item could not), and nothing is queued for it."""
    tp = publisher(endpoint, start=False)

    def send():
        assert wait_for_subscriber(tp.session, "fnn-gcs/4/state", 10.0)
        for i in range(5):
            tp.publish_state_values(4, t_s=float(i), position_ned_m=(1, 2, -3),
                                    velocity_ned_mps=(3, 4, 0), euler_rad=(0, 0, 0),
                                    rates_frd_rad_s=(0, 0, 0))

    try:
        got = collect(monitor_session, "fnn-gcs/4/state", count=5, timeout_s=10, on_ready=send)
        assert tp.stats["queued"] == 0 and tp.stats["enqueued"] == 0
        assert tp.stats["published"] == 5
    finally:
        tp.close()
    assert [r.json()["t_s"] for r in got] == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert got[0].json()["speed_mps"] == 5.0


def test_drop_oldest_queue_counts():
    q = DropOldestQueue(3)
    assert [q.put(i) for i in range(5)] == [False, False, False, True, True]
    assert q.dropped == 2 and q.high_water == 3 and q.drain() == [2, 3, 4] and len(q) == 0
    with pytest.raises(ValueError):
        DropOldestQueue(0)


def test_that_close_joins_the_thread_and_closes_an_owned_session(endpoint):
    tp = publisher(endpoint)
    tp.publish_frame(b"\xfd\x00")
    session, thread = tp.session, tp._thread
    tp.close()
    tp.close()  # idempotent
    assert not thread.is_alive() and session.is_closed()
    assert tp.stats["published"] == 1  # what was queued went out before stopping


def test_that_a_borrowed_session_is_left_open(endpoint):
    with open_session(ZenohOptions(listen=(endpoint,))) as s:
        with TelemetryPublisher(s) as tp:
            tp.publish_frame(b"\xfd")
        assert not s.is_closed()


def test_that_a_bad_zenoh_config_is_bad_input_exit_2(tmp_path, capsys):
    assert issubclass(ZenohConfigError, gcs_errors.BAD_INPUT_ERRORS)
    f = tmp_path / "nope.json5"
    f.write_text("{listen: ")
    assert main(["monitor", "--zenoh-config", str(f), "--count", "1"]) == 2
    err = capsys.readouterr().err
    assert "nope.json5" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ZenohConfigError, match="nope.json5"):
        TelemetryPublisher(options=ZenohOptions(config_file=f))


def test_the_live_line():
    state = {"t_s": 12.345, "phase": "cruise", "position_ned_m": [1.0, -2.5, -3.0],
             "velocity_ned_mps": [3.0, 4.0, 0.0]}
    link = {"t_s": 1.0, "counters": {"uplink": {"sent": 200, "dropped_loss": 3,
                                                "dropped_queue": 1},
                                     "downlink": {"sent": 0}}}
    line = format_live_line(state, link)
    assert line.startswith("[cruise")
    assert "t=   12.35 s" in line and "+1.00   -2.50   -3.00 m" in line
    assert f"|v| {np.hypot(3.0, 4.0):5.2f} m/s" in line
    assert f"loss up {100 * 4 / 200:.1f}%" in line and "dn" not in line  # nothing sent down
    assert link_loss({"sent": 10, "dropped_outage": 5}) == {"link": 0.5}
    assert "NED       -" in format_live_line(None, None)


@pytest.mark.realtime
def test_that_a_50_hz_stream_and_1_hz_link_reach_a_subscriber(endpoint, monitor_session):
    (msg,) = decoded(vehicle_frames(1))
    clock = RealTimeClock()
    stop = threading.Event()
    with publisher(endpoint, clock=clock) as tp:
        def loop():
            start = clock.now()
            k = 0
            while not stop.is_set():
                tp.publish_message(msg)
                tp.publish_link(1, lambda k=k: {"sent": k, "delivered": k})
                k += 1
                clock.sleep_until(start + k * 0.02)  # deadlines, not sleep(period)

        def go():
            assert wait_for_subscriber(tp.session, "mavlink/1/1/ATTITUDE", 10.0)
            assert wait_for_subscriber(tp.session, "fnn-gcs/1/link", 10.0)
            threading.Thread(target=loop, daemon=True).start()

        got = collect(monitor_session, ["mavlink/1/1/ATTITUDE", "fnn-gcs/1/link"],
                      duration_s=2.2, on_ready=go)
        stop.set()
    att = [r.t_s for r in got if r.key.endswith("ATTITUDE")]
    link = [r.t_s for r in got if r.key.endswith("link")]
    rate_hz = (len(att) - 1) / (att[-1] - att[0])
    assert rate_hz >= 45.0, rate_hz
    assert 2 <= len(link) <= 3
    assert all(0.7 <= d <= 1.3 for d in np.diff(link)), np.diff(link)
    assert tp.stats["dropped"] == 0 and tp.stats["errors"] == 0


def test_that_a_sampled_publisher_sends_each_keys_newest_sample_per_window_and_every_event(
        endpoint, monitor_session):
    """Lockstep telemetry (``sample_period_s``): against what was handed in, by the clock."""
    clock = SimClock()
    tp = publisher(endpoint, clock=clock, start=False, state_inline=False,
                   sample_period_s=0.02, sample_window_s=0.002)
    msgs = decoded(vehicle_frames(30, sysid=3))
    try:
        for i, m in enumerate(msgs):  # 30 messages 1 ms apart: windows open at 0 and 20 ms
            clock.sleep_until(0.001 * i)
            tp.publish_message(m)
            tp.publish_mission(3, f"P{i}")  # events are never sampled out
        admitted = [i for i in range(30) if 0.001 * i < 0.002 or 0.020 <= 0.001 * i < 0.022]
        assert tp.stats["sampled_out"] == 30 - len(admitted)
        assert tp.stats["enqueued"] == len(admitted) + 30

        def send():
            assert wait_for_subscriber(tp.session, "mavlink/3/1/ATTITUDE", 10.0)
            assert wait_for_subscriber(tp.session, "fnn-gcs/3/mission", 10.0)
            tp.start()

        got = collect(monitor_session, ["mavlink/3/1/ATTITUDE", "fnn-gcs/3/mission"],
                      count=31, timeout_s=10, on_ready=send)
    finally:
        tp.close()
    att = [r.json()["message"]["time_boot_ms"] for r in got if "ATTITUDE" in r.key]
    assert att == [1000 + admitted[-1]]  # one batch: the newest admitted sample of the key
    assert [r.json()["phase"] for r in got if "mission" in r.key] == [f"P{i}" for i in range(30)]
    assert tp.stats["superseded"] == len(admitted) - 1



def test_that_inline_batches_send_the_sampled_selection_on_the_callers_thread(
        endpoint, monitor_session):
    """``inline_batches`` (lockstep's publisher): no thread; a window's batch leaves on the first
    call after the window, with the same newest-per-key selection and every event, by the
    clock; what is left goes at ``flush``."""
    clock = SimClock()
    tp = publisher(endpoint, clock=clock, state_inline=False, sample_period_s=0.02,
                   sample_window_s=0.002, inline_batches=True)
    msgs = decoded(vehicle_frames(30, sysid=4))
    try:
        assert tp._thread is None
        got: list = []

        def send():
            assert wait_for_subscriber(tp.session, "mavlink/4/1/ATTITUDE", 10.0)
            assert wait_for_subscriber(tp.session, "fnn-gcs/4/mission", 10.0)
            for i, m in enumerate(msgs):  # 1 ms apart: windows open at 0 and 20 ms
                clock.sleep_until(0.001 * i)
                tp.publish_message(m)
                tp.publish_mission(4, f"P{i}")
                if i == 2:  # the first call after the first window sent its batch
                    assert tp.stats["published"] == 2 + 2  # ATTITUDE, its raw frame, P0, P1
            assert tp.flush()
            assert len(tp.queue) == 0

        got = collect(monitor_session, ["mavlink/4/1/ATTITUDE", "fnn-gcs/4/mission"],
                      count=32, timeout_s=10, on_ready=send)
    finally:
        tp.close()
    admitted = [i for i in range(30) if 0.001 * i < 0.002 or 0.020 <= 0.001 * i < 0.022]
    assert tp.stats["sampled_out"] == 30 - len(admitted)
    att = [r.json()["message"]["time_boot_ms"] for r in got if "ATTITUDE" in r.key]
    assert att == [1000 + 1, 1000 + 21]  # each window's newest admitted sample of the key
    assert [r.json()["phase"] for r in got if "mission" in r.key] == [f"P{i}" for i in range(30)]
    assert tp.stats["superseded"] == len(admitted) - 2
    assert tp.stats["errors"] == 0


def test_that_inline_batches_need_a_sample_period(endpoint):
    with pytest.raises(ValueError, match="inline_batches"):
        publisher(endpoint, inline_batches=True)


def test_that_the_str_key_encoding_gives_dumps_bytes_for_every_message_of_a_flight(tmp_path):
    """``_dumps_str_keys`` (the envelope and state encoding) against ``dumps`` (the reference:
    ``_finite`` first): every message a short lockstep flight's vehicle sent, and payloads that
    must take the reference's path (NaN, inf, numpy values, tuples)."""
    from gcs.flight.options import FlyOptions
    from gcs.flight.run import fly
    from gcs.telemetry.publisher import _dumps_str_keys, dumps, state_payload
    from links.tlog import read_tlog

    fly(FlyOptions(mission="thesis-no-wind", lockstep=True, out_dir=tmp_path / "run",
                   plots="none", stop_after_s=3.0))
    (tlog,) = (tmp_path / "run").glob("*.tlog")
    gcs = MavlinkCodec(255, 190)
    names = set()
    n = 0
    for rec in read_tlog(tlog):
        for msg in gcs.decode(rec.frame):
            envelope = mavlink_envelope(msg)[3]
            assert _dumps_str_keys(envelope) == dumps(envelope), msg.get_type()
            names.add(msg.get_type())
            n += 1
    assert n > 500 and len(names) >= 8, (n, names)
    nan, inf = float("nan"), float("inf")
    for payload in (
        state_payload(1.0, [1.0, nan, 3.0], (inf, -inf, 0.0), np.array([0.1, 0.2, 0.3]),
                      np.float32([1, 2, 3]), np.array([nan, 1.0, 2.0]), "LEG"),
        {"t_s": np.float64(2.5), "v": (1.0, (2.0, -0.0)), "w": np.arange(3), "n": None},
        {"a": np.float32(0.1), "b": np.int64(7), "c": [np.bool_(True), True, 1e308 * 10]},
        {"header": {"system_id": 1}, "message": {"type": "X", "x": [nan], "y": "é"}},
    ):
        assert _dumps_str_keys(payload) == dumps(payload), payload
