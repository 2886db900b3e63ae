"""The flight loop's column recorder (gcs/records/columns.py) against the row writer
(``RecordWriter``, an independent path: per-row dicts, per-value formatting): the same rows
must read back the same from both, CSV and Parquet; and its crash-safety promise."""

from __future__ import annotations

import numpy as np
import pytest

from core.modes import Phase
from gcs.flight.loop import record_layout
from gcs.records.columns import FlightRecorder
from gcs.records.rundir import RecordWriter, read_columns, read_timeseries
from links.clock import SimClock


def _rows(n: int, rng: np.random.Generator) -> list[dict]:
    rows = []
    for i in range(n):
        row = {"t_s": 0.02 * (i + 1), "phase": Phase(min(i // 5, 7)).name, "leg_index": i // 7}
        if i >= 3:  # no estimate before the link is up
            row["estimate_position_ned_m"] = rng.normal(size=3)
            row["estimate_velocity_ned_mps"] = rng.normal(size=3)
            row["estimate_euler_rad"] = rng.normal(size=3) * 1e-7
        row["setpoint_position_ned_m"] = rng.normal(size=3) * 1e5
        row["setpoint_velocity_ned_mps"] = rng.normal(size=3)
        for g in ("truth_position_ned_m", "truth_velocity_ned_mps", "truth_euler_rad",
                  "truth_rates_frd_rad_s", "wind_ned_mps"):
            row[g] = rng.normal(size=3)
        row["motor_speed_rad_s"] = rng.uniform(300, 400, 4)
        row["motor_voltage_v"] = rng.uniform(4, 5, 4)
        row.update({"link_up_sent": i, "link_up_delivered": i - 1, "link_down_sent": 3 * i,
                    "link_down_delivered": 3 * i - 2, "failsafe_active": int(i % 11 == 0)})
        if i >= 4:
            row["command_voltage_v"] = float(rng.uniform(4, 5))
        rows.append(row)
    return rows


def _fill(rec: FlightRecorder, row: dict) -> None:
    r = rec.new_row()
    for key, value in row.items():
        s = rec.layout.slices[key]
        r[s] = int(Phase[value]) if key == "phase" else value
    rec.row_done()


def _same(a: dict, b: dict) -> None:
    assert set(a) == set(b)
    for k in a:
        if k == "phase":
            assert list(a[k]) == list(b[k])
        else:
            np.testing.assert_array_equal(np.asarray(a[k], float), np.asarray(b[k], float),
                                          err_msg=k)


@pytest.mark.parametrize("flush_period_s", [None, 0.5])
def test_that_the_column_recorder_writes_what_the_row_writer_writes(tmp_path, flush_period_s):
    rows = _rows(60, np.random.default_rng(4))
    clock = SimClock()
    with RecordWriter(tmp_path / "rows", clock) as w:
        for row in rows:
            clock.sleep_until(row["t_s"])
            w.write_row(row)
    clock = SimClock()
    rec = FlightRecorder(record_layout(True, "offboard-motors"), tmp_path / "cols",
                         clock=clock.now, flush_period_s=flush_period_s, capacity=16)
    rec.open()
    for row in rows:
        clock.sleep_until(row["t_s"])
        _fill(rec, row)
    rec.close()
    for name in ("timeseries.csv", "timeseries.parquet"):
        _same(read_columns(tmp_path / "rows" / name), read_columns(tmp_path / "cols" / name))
    _same(read_columns(tmp_path / "rows"), rec.column_dict())  # what the plots read
    a, b = read_timeseries(tmp_path / "rows"), rec.flight_log(0.02 * 21, 0.0)
    np.testing.assert_array_equal(a.truth_position_ned_m, b.truth_position_ned_m)
    np.testing.assert_array_equal(a.phase, b.phase)
    assert a.ground_impact_speed_mps == b.ground_impact_speed_mps


def test_that_a_realtime_recorder_has_its_rows_on_disk_within_the_flush_period(tmp_path):
    now = [0.0]
    rec = FlightRecorder(record_layout(True, "offboard-attitude"), tmp_path, clock=lambda: now[0],
                         flush_period_s=0.5)
    rec.open()
    rows = _rows(100, np.random.default_rng(1))
    for row in rows:
        now[0] = row["t_s"]
        row.pop("command_voltage_v", None)
        _fill(rec, row)
        on_disk = len(read_columns(tmp_path / "timeseries.csv")["t_s"])
        assert rec.rows - on_disk <= 0.5 / 0.02 + 1  # never more than a flush period behind
    # killed: the file stays as it is, no Parquet
    assert not (tmp_path / "timeseries.parquet").exists()
    assert len(read_timeseries(tmp_path)) >= 100 - 26


def test_that_a_lockstep_recorder_writes_once_at_a_clean_end_and_csv_only_when_it_dies(tmp_path):
    rows = _rows(30, np.random.default_rng(2))
    for clean in (True, False):
        out = tmp_path / str(clean)
        rec = FlightRecorder(record_layout(True, "offboard-motors"), out)
        rec.open()
        for row in rows:
            _fill(rec, row)
        assert not out.exists()  # nothing written while flying
        rec.close(clean=clean)
        assert len(read_timeseries(out)) == 30
        assert (out / "timeseries.parquet").exists() is clean
