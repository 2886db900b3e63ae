"""``gcs report`` on a sweep directory: rows made by hand (no flights) whose latency limits are
known, through the same marker and part files a sweep writes."""

from __future__ import annotations

import textwrap

import pytest

from gcs.cli import main
from gcs.studies.delay_margin import fnn_predicted_limit, predicted_limit
from gcs.studies.sweep import ResultStore, RunParams, load_spec_text, write_marker
from gcs.studies.sweep_report import _log_axis

SPEC = textwrap.dedent("""\
    name: report-test
    missions: [thesis-constant-crosswind]
    controllers: [pid, fnn]
    modes: [offboard-motors]
    latency_ms: [0, 50, 100, 150]
    seeds: [0, 1]
    """)
#: the largest latency each controller "flies" in these rows
LIMIT_MS = {"pid": 100.0, "fnn": 50.0}


@pytest.fixture()
def sweep_dir(tmp_path):
    spec = load_spec_text(SPEC, "spec.yaml")
    write_marker(tmp_path, spec, "spec.yaml")
    store = ResultStore(tmp_path)
    for p in spec.runs():
        flies = p.latency_ms <= LIMIT_MS[p.controller]
        store.write({"run_id": p.run_id, **p.columns(), "mission_name": p.mission,
                     "completed": flies, "crashed": not flies, "error": None,
                     "cross_track_rms_m": 0.003 + 1e-4 * p.seed if flies else 2.0 + p.seed})
    return tmp_path


def test_that_the_report_draws_the_curves_and_tabulates_limits_beside_the_models(sweep_dir,
                                                                                   capsys):
    assert main(["report", str(sweep_dir)]) == 0
    text = (sweep_dir / "report.md").read_text()
    plots = sweep_dir / "plots"
    for metric in ("completed", "crashed", "cross_track_rms_m"):
        png = plots / f"{metric}_vs_latency_ms.png"
        assert png.is_file() and png.stat().st_size > 1000
        assert f"plots/{metric}_vs_latency_ms.png" in text
    limits = text.split("## Latency limits", 1)[1].split("##", 1)[0]
    rows = {line.split("|")[1].strip(): line for line in limits.splitlines()
            if line.startswith(("| pid |", "| fnn |"))}
    pid_pred = predicted_limit("offboard-motors").max_round_trip_ms
    fnn_pred = fnn_predicted_limit("offboard-motors").max_round_trip_ms
    cells = [c.strip() for c in rows["pid"].split("|")]
    assert "100" in cells and "150" in cells and f"{pid_pred:.0f}" in cells
    cells = [c.strip() for c in rows["fnn"].split("|")]
    assert "50" in cells and "100" in cells and f"{fnn_pred:.0f}" in cells


def test_that_a_metric_over_several_decades_gets_a_log_axis():
    assert _log_axis([0.003, 0.004, 2.0])        # mm while flying, metres once diverged
    assert not _log_axis([0.003, 0.004, 0.1])    # within two decades
    assert not _log_axis([0.0, 1.0, 300.0])      # a zero (e.g. completed) cannot be logged
    assert not _log_axis([])


def test_that_a_run_params_row_has_the_swept_columns():
    p = RunParams(mission="m", latency_ms=50.0)
    assert p.columns()["latency_ms"] == 50.0 and p.columns()["motor_thrust_factor_1"] == 1.0
