"""``gcs report``: Markdown over fake run directories, plots, and exit 2 on bad input."""

from __future__ import annotations

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.ground.mission import load_mission
from gcs.records.metrics import Phase, compute_metrics
from gcs.records.plots import FLIGHT_PNG, MOTORS_PNG, planned_position_ned_m, plot_flight
from gcs.records.report import default_report_path, load_runs, render_report
from gcs.records.rundir import RecordWriter, RunInfo, read_timeseries, write_metrics_json
from links.clock import SimClock

MISSION_YAML = textwrap.dedent("""\
    name: report-test
    duration_s: 20
    takeoff_alt_m: 1.0
    hover_settle_s: 1.0
    waypoints:
      - {ned_m: [10, 0, -1.0], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 1.0}
    wind:
      events: [{at_s: 1.0, steady_ned_mps: [0, 1.5, 0]}]
    """)


def fake_run(run_dir: Path, mission_path: Path, controller: str, east_m: float) -> None:
    """A 50 Hz flight along the plan, offset ``east_m`` east once the leg starts."""
    mission = load_mission(mission_path)
    clock = SimClock()
    t0, leg_s = 3.0, 5.0
    with RecordWriter(run_dir, clock) as w:
        for k in range(int((t0 + leg_s + 2.0) / 0.02)):
            t = round(k * 0.02, 10)
            tl = t - t0
            north = float(np.clip(2.0 * tl, 0.0, 10.0))
            ph = Phase.HOVER_SETTLE if tl < 0 else Phase.LEG if north < 10 else Phase.HOLD
            w.write_row({
                "t_s": t, "phase": ph, "leg_index": -1 if tl < 0 else 0,
                "truth_position_ned_m": [north, east_m if tl >= 0 else 0.0, -1.0],
                "truth_velocity_ned_mps": [2.0 if ph == Phase.LEG else 0.0, 0.0, 0.0],
                "truth_euler_rad": [0.02 * np.sin(t), -0.1 if ph == Phase.LEG else 0.0, 0.0],
                "motor_speed_rad_s": [215.0, 210.0, 205.0, 210.0],
                "wind_ned_mps": [0.0, 1.5 if tl >= 1.0 else 0.0, 0.0],
            })
            clock.advance(0.02)
    metrics = compute_metrics(read_timeseries(run_dir), mission)
    write_metrics_json(run_dir, metrics, RunInfo(
        mission=mission.name, controller=controller, mode="sitl", plant="full",
        link="ideal", seed=1, extra={"mission_path": str(mission_path)}))


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    mission_path = root / "report-test.yaml"
    mission_path.write_text(MISSION_YAML)
    a, b = root / "sweep" / "fnn-run", root / "sweep" / "pid-run"
    fake_run(a, mission_path, "fnn", 0.0)
    fake_run(b, mission_path, "pid", 0.2)
    return a, b


def test_that_the_report_has_one_row_per_run_with_its_metrics(runs):
    a, b = runs
    out = a.parent / "report.md"
    text = render_report(load_runs([a, b]), out, draw_missing_plots=False)
    rows = [ln for ln in text.splitlines() if ln.startswith("| [")]
    assert len(rows) == 2
    cells = [[c.strip() for c in r.strip("|").split("|")] for r in rows]
    head = [c.strip() for c in next(ln for ln in text.splitlines()
                                    if ln.startswith("| run")).strip("|").split("|")]
    by = [dict(zip(head, c, strict=True)) for c in cells]
    assert by[0]["run"] == "[fnn-run](fnn-run)" and by[1]["controller"] == "pid"
    assert by[0]["mission"] == "report-test" and by[0]["seed"] == "1"
    assert by[0]["completed"] == "yes" and by[0]["crashed"] == "no"
    # offsets 0 and 0.2 m east after the leg starts: cross-track RMS 0 and 0.2
    assert float(by[0]["cross-track RMS m"]) == pytest.approx(0.0, abs=1e-3)
    assert float(by[1]["cross-track RMS m"]) == pytest.approx(0.2, abs=1e-3)
    # 10 m at 2 m/s, arrival within 0.25 m: first 50 Hz tick with 10 - 2 t <= 0.25 is 4.88 s
    assert float(by[0]["arrival s"]) == pytest.approx(4.88)


def test_that_the_cli_writes_the_report_with_plots_linked(runs, capsys):
    a, b = runs
    assert main(["report", str(a), str(b)]) == 0
    report = a.parent / "report.md"
    assert Path(capsys.readouterr().out.strip()) == report
    text = report.read_text()
    for run in (a, b):
        for png in (FLIGHT_PNG, MOTORS_PNG):
            assert f"]({run.name}/{png})" in text
            assert (run / png).stat().st_size > 10_000     # drawn from the time series
    out = a.parent / "elsewhere" / "cmp.md"
    assert main(["report", str(a), "--out", str(out), "--no-plots"]) == 0
    assert f"](../fnn-run/{FLIGHT_PNG})" in out.read_text()


def test_default_report_paths(runs):
    a, b = runs
    assert default_report_path([a]) == a.resolve() / "report.md"
    assert default_report_path([a, b]) == a.parent.resolve() / "report.md"


@pytest.mark.parametrize("make", ["missing", "no-metrics", "bad-json"])
def test_that_bad_run_dirs_exit_2_with_one_line(tmp_path, capsys, make):
    d = tmp_path / "run"
    if make != "missing":
        d.mkdir()
    if make == "bad-json":
        (d / "metrics.json").write_text(json.dumps([1, 2]))
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("gcs: error: ") and str(d) in err and "\n" not in err


def test_that_a_plot_reads_the_planned_path_of_the_mission(tmp_path, runs):
    a, _ = runs
    mission = load_mission(json.loads((a / "metrics.json").read_text())["run"]["mission_path"])
    plan = planned_position_ned_m(mission, np.array([-1.0, 0.0, 2.5, 5.0, 9.0]))
    assert np.allclose(plan[:, 0], [0.0, 0.0, 5.0, 10.0, 10.0])
    assert np.allclose(plan[:, 2], -1.0)
    files = plot_flight(read_timeseries(a), mission, tmp_path)
    assert [f.name for f in files] == [FLIGHT_PNG, MOTORS_PNG]
    assert all(f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for f in files)
