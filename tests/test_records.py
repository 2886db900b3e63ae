"""Flight records: flush cadence on an injected clock, truncated reads, Parquet, metrics.json."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from gcs.records.metrics import Phase
from gcs.records.rundir import (
    METRICS_JSON,
    TIMESERIES_CSV,
    VECTOR_GROUPS,
    RecordError,
    RecordWriter,
    RunDirError,
    RunInfo,
    default_run_dir,
    read_columns,
    read_metrics_json,
    read_timeseries,
    write_metrics_json,
)
from links.clock import SimClock

DT = 0.02


def row(k: int) -> dict:
    t = k * DT
    return {
        "t_s": t,
        "phase": Phase.LEG if t >= 1.0 else Phase.HOVER_SETTLE,
        "leg_index": 0 if t >= 1.0 else -1,
        "truth_position_ned_m": [0.5 * t, 0.01 * k, -1.0],
        "truth_velocity_ned_mps": [0.5, 0.0, 0.0],
        "truth_euler_rad": [0.0, -0.05, 0.0],
        "motor_speed_rad_s": [200.0 + k, 201.0, 202.0, 203.0],
        "link_down_lost": k // 10,
    }


def on_disk_rows(path: Path) -> int:
    """Complete data lines in the file as another process would see it now."""
    text = path.read_bytes().decode()
    return max(0, text.count("\n") - 1)   # minus the header


def test_that_rows_reach_the_disk_within_a_second_of_clock_time(tmp_path):
    clock = SimClock()
    w = RecordWriter(tmp_path, clock, flush_period_s=1.0)
    w.open()
    k = 0
    while clock.now() < 1.0 - 1e-9:
        w.write_row(row(k))
        k += 1
        clock.advance(DT)
    w.write_row(row(k))     # the row at t = 1.0 s: a second has passed since opening
    # each row is ~120 bytes, 51 rows fit in the write buffer: only a flush puts them on disk
    assert on_disk_rows(w.csv_path) == k + 1
    cols = read_columns(w.csv_path)
    assert cols["t_s"][-1] == pytest.approx(1.0)
    w.close()


def test_that_the_flush_cadence_follows_the_injected_clock_not_the_row_count(tmp_path):
    clock = SimClock()
    with RecordWriter(tmp_path, clock, flush_period_s=1.0) as w:
        for k in range(200):          # 200 rows in 0.2 s of clock: no flush due yet
            w.write_row(row(k))
            clock.advance(0.001)
        before = on_disk_rows(w.csv_path)
        clock.advance(1.0)
        w.write_row(row(200))
        assert on_disk_rows(w.csv_path) == 201
    assert before < 200


def test_that_a_plain_callable_can_be_the_clock(tmp_path):
    now = [0.0]
    with RecordWriter(tmp_path, lambda: now[0], flush_period_s=0.5) as w:
        w.write_row(row(0))
        now[0] = 0.6
        w.write_row(row(1))
        assert on_disk_rows(w.csv_path) == 2


def test_that_vectors_spread_over_their_unit_named_columns(tmp_path):
    with RecordWriter(tmp_path, SimClock()) as w:
        w.write_row(row(3))
    header = (tmp_path / TIMESERIES_CSV).read_text().splitlines()[0].split(",")
    assert header[:3] == ["t_s", "phase", "leg_index"]
    for group in ("truth_position_ned_m", "truth_velocity_ned_mps", "truth_euler_rad",
                  "motor_speed_rad_s"):
        assert list(VECTOR_GROUPS[group]) == [h for h in header if h in VECTOR_GROUPS[group]]
    assert "truth_north_m" in header and "motor4_speed_rad_s" in header
    line = (tmp_path / TIMESERIES_CSV).read_text().splitlines()[1].split(",")
    assert line[1] == "HOVER_SETTLE"


def test_read_back_equals_what_was_written(tmp_path):
    clock = SimClock()
    with RecordWriter(tmp_path, clock) as w:
        for k in range(100):
            w.write_row(row(k))
            clock.advance(DT)
    log = read_timeseries(tmp_path)
    assert len(log) == 100
    assert np.allclose(log.t_s, np.arange(100) * DT)
    assert np.allclose(log.truth_position_ned_m[:, 1], 0.01 * np.arange(100))
    assert np.allclose(log.motor_speed_rad_s[:, 0], 200.0 + np.arange(100))
    assert log.first_leg_start_s == pytest.approx(1.0)
    assert list(log.phase[49:52]) == [Phase.HOVER_SETTLE, Phase.LEG, Phase.LEG]
    assert np.allclose(log.columns["link_down_lost"], np.arange(100) // 10)
    assert log.wind_ned_mps is None


def test_a_truncated_last_line_is_dropped(tmp_path):
    clock = SimClock()
    with RecordWriter(tmp_path, clock, parquet=False) as w:
        for k in range(60):
            w.write_row(row(k))
            clock.advance(DT)
    path = tmp_path / TIMESERIES_CSV
    data = path.read_bytes()
    path.write_bytes(data[:-25])          # killed mid-line
    log = read_timeseries(path)
    assert len(log) == 59
    assert np.allclose(log.t_s, np.arange(59) * DT)
    # cut exactly after a comma: a short row that still ends the file
    path.write_bytes(data[: data.rfind(b",")] + b"\n")
    assert len(read_timeseries(path)) == 59


def test_a_malformed_middle_row_is_an_error(tmp_path):
    with RecordWriter(tmp_path, SimClock(), parquet=False) as w:
        for k in range(5):
            w.write_row(row(k))
    path = tmp_path / TIMESERIES_CSV
    lines = path.read_text().splitlines(keepends=True)
    lines[2] = "1,2\n"
    path.write_text("".join(lines))
    with pytest.raises(RunDirError, match=":3:"):
        read_timeseries(path)


def test_parquet_is_written_at_a_clean_end_and_reads_the_same(tmp_path):
    clock = SimClock()
    with RecordWriter(tmp_path / "run", clock) as w:
        for k in range(80):
            w.write_row(row(k))
            clock.advance(DT)
    pq = tmp_path / "run" / "timeseries.parquet"
    assert pq.is_file()
    a, b = read_timeseries(tmp_path / "run" / TIMESERIES_CSV), read_timeseries(pq)
    assert np.array_equal(a.t_s, b.t_s)
    assert np.array_equal(a.truth_position_ned_m, b.truth_position_ned_m)
    assert np.array_equal(a.phase, b.phase)


def test_no_parquet_when_the_run_dies(tmp_path):
    with pytest.raises(RuntimeError), RecordWriter(tmp_path, SimClock()) as w:
        w.write_row(row(0))
        raise RuntimeError("flight loop died")
    assert (tmp_path / TIMESERIES_CSV).is_file()
    assert not (tmp_path / "timeseries.parquet").exists()
    assert len(read_timeseries(tmp_path)) == 1


def test_a_column_that_appears_later_widens_the_file(tmp_path):
    clock = SimClock()
    with RecordWriter(tmp_path, clock) as w:
        for k in range(30):
            r = row(k)
            if k >= 10:     # the estimate arrives once the link is up
                r["estimate_position_ned_m"] = [1.0, 2.0, float(k)]
            if k >= 20:
                r["command_voltage_v"] = 4.5
                r["thrust_n"] = (1.0, 2.0)
            w.write_row(r)
            clock.advance(DT)
    log = read_timeseries(tmp_path)
    est = log.columns["estimate_position_ned_m"]
    assert len(log) == 30 and np.isnan(est[:10]).all()
    assert np.allclose(est[10:, 2], np.arange(10, 30))
    assert np.isnan(log.columns["command_voltage_v"][:20]).all()
    assert np.allclose(log.columns["command_voltage_v"][20:], 4.5)
    assert np.allclose(log.columns["thrust_n_1"][20:], 2.0)
    assert np.allclose(log.motor_speed_rad_s[:, 0], 200.0 + np.arange(30))


def test_misuse_raises_record_errors(tmp_path):
    w = RecordWriter(tmp_path, SimClock(), columns=list(RecordWriter.flatten(row(0))))
    with w:
        w.write_row(row(0))
        with pytest.raises(RecordError, match="unknown column"):
            w.write_row({**row(1), "surprise": 1.0})
        with pytest.raises(RecordError, match="expected 3 values"):
            w.write_row({**row(1), "truth_euler_rad": [0, 0]})
    with pytest.raises(RecordError, match="after close"):
        w.write_row(row(2))


def test_missing_values_read_as_nan(tmp_path):
    with RecordWriter(tmp_path, SimClock(), columns=["t_s", "phase", "leg_index",
                                                      *VECTOR_GROUPS["truth_position_ned_m"],
                                                      *VECTOR_GROUPS["truth_velocity_ned_mps"],
                                                      *VECTOR_GROUPS["truth_euler_rad"],
                                                      "est_north_m"]) as w:
        r = row(0)
        del r["motor_speed_rad_s"], r["link_down_lost"]
        w.write_row(r)
    log = read_timeseries(tmp_path)
    assert math.isnan(log.columns["est_north_m"][0])


def test_metrics_json_round_trip_and_errors(tmp_path):
    run = RunInfo(mission="thesis-no-wind", controller="fnn", mode="sitl", plant="full",
                  link="ideal", seed=3, extra={"note": "x"})
    write_metrics_json(tmp_path, {"completed": True, "arrival_time_s": np.float64(19.5)}, run)
    data = read_metrics_json(tmp_path)
    assert data["run"] == {"mission": "thesis-no-wind", "controller": "fnn", "mode": "sitl",
                           "plant": "full", "link": "ideal", "seed": 3, "note": "x"}
    assert data["metrics"] == {"completed": True, "arrival_time_s": 19.5}
    with pytest.raises(RunDirError, match="not a run directory"):
        read_metrics_json(tmp_path / "absent")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(RunDirError, match="no metrics.json"):
        read_metrics_json(empty)
    (empty / METRICS_JSON).write_text("{not json")
    with pytest.raises(RunDirError, match="invalid JSON"):
        read_metrics_json(empty)
    (empty / METRICS_JSON).write_text(json.dumps({"run": {}}))
    with pytest.raises(RunDirError, match="'run' and 'metrics'"):
        read_metrics_json(empty)


def test_default_run_dir_is_named_after_mission_and_time():
    # 2024-03-01 12:34:56 UTC
    assert default_run_dir("thesis-no-wind", 1709296496.0) == Path(
        "runs/thesis-no-wind-20240301-123456")


def test_finish_run_writes_the_metrics_of_the_recorded_flight(tmp_path):
    from gcs.ground.mission import load_mission_text
    from gcs.records.rundir import finish_run

    mission = load_mission_text(
        "name: t\nduration_s: 30\ntakeoff_alt_m: 1\nhover_settle_s: 1\n"
        "waypoints: [{ned_m: [5, 0, -1], speed_mps: 0.5, tolerance_m: 0.25, hold_s: 0.5}]\n")
    clock = SimClock()
    with RecordWriter(tmp_path, clock) as w:
        for k in range(50 + 50 * 12):        # 1 s of hover, then 10 s of leg and 2 s held
            r = row(k)
            t = k * DT - 1.0
            r["truth_position_ned_m"] = [min(0.5 * max(t, 0.0), 5.0), 0.1, -1.0]
            w.write_row(r)
            clock.advance(DT)
    m = finish_run(tmp_path, mission, RunInfo(mission="t"), ground_impact_speed_mps=2.0,
                   plots=False)
    data = read_metrics_json(tmp_path)["metrics"]
    assert data == m.to_dict()
    assert data["cross_track_rms_m"] == pytest.approx(0.1)
    assert data["completed"] and data["crashed"]          # the 2 m/s impact was passed in
    assert data["arrival_time_s"] == pytest.approx((5.0 - math.sqrt(0.25**2 - 0.1**2)) / 0.5,
                                                   abs=DT)
