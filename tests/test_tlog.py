"""tlog: records written by TlogWriter read back by our reader and by pymavlink's mavutil."""

from __future__ import annotations

import pytest

from links.clock import SimClock
from links.errors import LinkClosedError, TlogFormatError
from links.tlog import TlogWriter, read_tlog

EPOCH_S = 1_700_000_000.0


def pymavlink_frames():
    from pymavlink.dialects.v20 import common as mavlink2

    mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
    msgs = [
        mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3),
        mavlink2.MAVLink_attitude_message(1000, 0.1, -0.2, 0.3, 0.01, 0.02, 0.03),
        mavlink2.MAVLink_local_position_ned_message(1020, 1.0, 2.0, -3.0, 0.1, 0.2, -0.3),
        mavlink2.MAVLink_set_attitude_target_message(1040, 1, 1, 7, [1, 0, 0, 0], 0, 0, 0, 0.5),
    ]
    return msgs, [m.pack(mav) for m in msgs]


def test_that_pymavlink_reads_back_what_the_writer_logged(tmp_path, monkeypatch):
    msgs, frames = pymavlink_frames()
    assert [len(f) for f in frames] == [21, 40, 40, 51]  # field-notes sizes
    clock = SimClock()
    path = tmp_path / "flight.tlog"
    with TlogWriter(path, lambda: EPOCH_S + clock.now()) as log:
        for k, f in enumerate(frames):
            clock.sleep_until(0.02 * k)
            log.write(f)
    assert path.read_bytes()[:8] == int(EPOCH_S * 1e6).to_bytes(8, "big")

    records = list(read_tlog(path))
    assert [r.frame for r in records] == frames
    assert [r.timestamp_us for r in records] == [round((EPOCH_S + 0.02 * k) * 1e6)
                                                for k in range(4)]

    monkeypatch.setenv("MAVLINK20", "1")
    monkeypatch.setenv("MAVLINK_DIALECT", "common")
    from pymavlink import mavutil

    conn = mavutil.mavlink_connection(str(path), dialect="common")
    got = []
    while (m := conn.recv_msg()) is not None:
        got.append(m)
    conn.close()
    assert [m.get_type() for m in got] == [m.get_type() for m in msgs]
    assert got[1].roll == pytest.approx(0.1) and got[2].z == pytest.approx(-3.0)
    assert got[3].thrust == pytest.approx(0.5)
    assert [m._timestamp for m in got] == pytest.approx([EPOCH_S + 0.02 * k for k in range(4)],
                                                        abs=1e-6)


def test_that_the_writer_flushes_at_least_once_a_second(tmp_path):
    _, frames = pymavlink_frames()
    clock = SimClock()
    path = tmp_path / "f.tlog"
    with TlogWriter(path, clock.now) as log:
        log.write(frames[0])
        clock.sleep_until(0.5)
        log.write(frames[1])
        assert path.stat().st_size == 0  # still buffered
        clock.sleep_until(1.0)
        log.write(frames[2])
        assert path.stat().st_size == 3 * 8 + 21 + 40 + 40  # flushed after a second
        log.write(frames[3])
        clock.sleep_until(2.5)
        log.flush_if_due()  # the relay ticks this even when no frame arrives
        assert path.stat().st_size == 4 * 8 + 21 + 40 + 40 + 51
    with pytest.raises(LinkClosedError):
        log.write(frames[0])


def test_that_a_broken_tlog_raises_a_format_error_naming_the_offset(tmp_path):
    _, frames = pymavlink_frames()
    good = (1).to_bytes(8, "big") + frames[1]
    truncated = tmp_path / "t.tlog"
    truncated.write_bytes(good + (2).to_bytes(8, "big") + frames[1][:20])
    with pytest.raises(TlogFormatError, match="truncated frame at offset 56"):
        list(read_tlog(truncated))
    not_mavlink = tmp_path / "n.tlog"
    not_mavlink.write_bytes(good + (2).to_bytes(8, "big") + b"\x00" * 30)
    with pytest.raises(TlogFormatError, match="no MAVLink STX at offset 56"):
        list(read_tlog(not_mavlink))
