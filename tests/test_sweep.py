"""gcs sweep: spec validation, the grid, the link parameters, the results table, executors
(local pool and Dask LocalCluster give the same table), and resuming a sweep killed by SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.ground.mission import load_mission
from gcs.studies.sweep import (
    WALL_CLOCK_COLUMNS,
    ResultStore,
    RunParams,
    SweepSpecError,
    link_profile_for,
    load_spec_text,
    read_results,
    run_sweep,
    select_runs,
)
from links.profiles import load_profile

REPO = Path(__file__).resolve().parent.parent

# a hop shorter than tests/data/short-hop.yaml: ~7 s of simulated flight
MICRO_HOP = """\
name: micro-hop
duration_s: 9
takeoff_alt_m: 0.5
takeoff_speed_mps: 0.5
hover_settle_s: 0.5
waypoints:
  - {ned_m: [1.5, 0, -0.5], speed_mps: 1.5, tolerance_m: 0.25, hold_s: 0.5}
link: usb-radio-20ms
"""


def _spec_text(mission: Path, **extra) -> str:
    lines = ["name: t8", f"missions: [{mission}]", "modes: [offboard-motors, offboard-attitude]",
             "latency_ms: [0, 60]", "seeds: {start: 0, stop: 1, num: 2}"]
    lines += [f"{k}: {v}" for k, v in extra.items()]
    return "\n".join(lines) + "\n"


@pytest.fixture()
def micro(tmp_path) -> Path:
    p = tmp_path / "micro-hop.yaml"
    p.write_text(MICRO_HOP)
    return p


# ---- validation ------------------------------------------------------------------------------

@pytest.mark.parametrize(("text", "field", "line"), [
    ("name: x\nmissions: [short-hop]\nmodes: [offboard-motors, hover]\n", "modes[1]", 3),
    ("name: x\nmissions: [thesis-no-wind]\nlatency_ms: {start: 0, stop: -5, num: 3}\n",
     "latency_ms.stop", 3),
    ("name: x\nmissions: [thesis-no-wind]\nlatency_ms: {start: 0, stop: 9000, num: 3}\n",
     "latency_ms[2]", 3),
    ("name: x\nmissions: [thesis-no-wind]\n\nloss: [0, 1.5]\n", "loss[1]", 4),
    ("name: x\nmissions: [thesis-no-wind]\nseeds: [0, 1, 1]\n", "seeds[2]", 3),
    ("name: x\nmissions: [thesis-no-wind]\nlatncy_ms: [0]\n", "latncy_ms", 3),
    ("name: x\nmissions: [thesis-no-wind, no-such-mission]\n", "missions[1]", 2),
    ("name: x\nmissions: [thesis-no-wind]\nlinks: [no-such-link]\n", "links[0]", 3),
    ("name: x\nmissions: [thesis-no-wind]\nmotor_thrust_factor: [1, 1, 1]\n",
     "motor_thrust_factor[0]", 3),
    ("missions: [thesis-no-wind]\n", "name", 1),
])
def test_that_a_bad_spec_names_the_field_and_line(text, field, line):
    with pytest.raises(SweepSpecError) as err:
        load_spec_text(text, "spec.yaml")
    assert err.value.field == field
    assert err.value.line == line
    assert "\n" not in str(err.value)
    assert str(err.value).startswith(f"spec.yaml:{line}: {field}:")


def test_that_the_cli_exits_2_on_a_bad_spec_with_one_line(tmp_path, capsys):
    spec = tmp_path / "bad.yaml"
    spec.write_text("name: x\nmissions: [thesis-no-wind]\njitter_ms: [-1]\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert f"{spec}:3: jitter_ms[0]:" in err
    assert not (tmp_path / "o").exists()


def test_that_an_unknown_executor_url_exits_2(tmp_path, micro, capsys):
    spec = tmp_path / "s.yaml"
    spec.write_text(_spec_text(micro))
    assert main(["sweep", str(spec), "--executor", "ray://x", "--quiet",
                 "--out", str(tmp_path / "o")]) == 2
    assert "--executor" in capsys.readouterr().err


# ---- the grid --------------------------------------------------------------------------------

def test_that_the_grid_is_the_product_of_the_axes():
    spec = load_spec_text(
        "name: x\nmissions: [thesis-no-wind, thesis-constant-crosswind]\n"
        "modes: [offboard-motors, offboard-attitude]\n"
        "latency_ms: {start: 0, stop: 300, num: 13}\njitter_ms: [0, 5]\nseeds: [0, 1, 2]\n"
        "mass_scale: 1.1\n", "s")
    runs = spec.runs()
    assert len(runs) == 2 * 2 * 13 * 2 * 3
    assert sorted({r.latency_ms for r in runs}) == [25.0 * k for k in range(13)]
    assert {r.mass_scale for r in runs} == {1.1}
    assert len({r.run_id for r in runs}) == len(runs)
    assert spec.swept() == ["mission", "mode", "latency_ms", "jitter_ms", "seed"]
    step = load_spec_text("name: x\nmissions: [thesis-no-wind]\n"
                          "latency_ms: {start: 0, stop: 100, step: 40}\n", "s")
    assert list(step.latency_ms) == [0.0, 40.0, 80.0]


def test_that_the_run_id_depends_on_the_parameters_only():
    a = RunParams(mission="m", latency_ms=100, seed=3)
    b = RunParams(mission="m", latency_ms=100.0, seed=3)
    assert a.run_id == b.run_id and len(a.run_id) == 16
    assert RunParams(mission="m", latency_ms=100, seed=4).run_id != a.run_id
    assert RunParams(mission="m", latency_ms=100, seed=3, predict=False).run_id != a.run_id


def test_that_only_filters_select_a_subset_of_the_grid():
    spec = load_spec_text("name: x\nmissions: [thesis-no-wind]\n"
                          "latency_ms: [0, 12.5, 25]\npredict: [true, false]\n", "s")
    runs = select_runs(spec.runs(), {"latency_ms": ["12.5", "25"], "predict": ["false"]})
    assert [(r.latency_ms, r.predict) for r in runs] == [(12.5, False), (25.0, False)]


def test_that_latency_is_split_and_jitter_and_loss_replace_both_directions():
    mission = load_mission("thesis-no-wind")
    base = load_profile("usb-radio-20ms")
    p = link_profile_for(RunParams(mission="thesis-no-wind", latency_ms=120, jitter_ms=5,
                                   loss=0.02), mission)
    for d, b in ((p.uplink, base.uplink), (p.downlink, base.downlink)):
        assert (d.latency_ms, d.jitter_ms, d.loss) == (60.0, 5.0, 0.02)
        assert d.bandwidth_bps == b.bandwidth_bps and d.queue_frames == b.queue_frames
    same = link_profile_for(RunParams(mission="thesis-no-wind"), mission)
    assert same == base


# ---- the table ------------------------------------------------------------------------------

def test_that_the_store_reads_whole_parts_only_and_cleans_partial_files(tmp_path):
    store = ResultStore(tmp_path)
    store.write({"run_id": "b", "x": 1.0, "error": None})
    store.write({"run_id": "a", "x": None, "y": "s", "error": None})
    (store.dir / ".tmp-c-123.parquet").write_bytes(b"PAR1 half a file")
    assert store.done_ids() == {"a", "b"}
    t = read_results(tmp_path)
    assert t.column("run_id").to_pylist() == ["a", "b"]
    assert t.column("x").to_pylist() == [None, 1.0]
    assert store.clean_partial() == 1
    assert not list(store.dir.glob(".tmp-*"))
    store.write({"run_id": "a", "x": 2.0, "error": "boom"})  # a retried run replaces its part
    assert store.failed_ids() == {"a"}
    assert read_results(tmp_path).num_rows == 2


# ---- executors and resume ---------------------------------------------------------------------

def _comparable(table):
    cols = [c for c in table.column_names if c not in WALL_CLOCK_COLUMNS]
    return table.select(cols).sort_by("run_id").to_pylist()


@pytest.mark.slow
def test_that_local_and_dask_executors_give_the_same_table(tmp_path, micro):
    from distributed import LocalCluster

    spec = load_spec_text(_spec_text(micro), "s")
    local = run_sweep(spec, tmp_path / "local", executor="local", workers=2)
    assert (local.total, local.ran, local.errors) == (8, 8, 0)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        host, port = cluster.scheduler_address.removeprefix("tcp://").rsplit(":", 1)
        dask = run_sweep(spec, tmp_path / "dask", executor=f"dask://{host}:{port}")
    assert (dask.ran, dask.errors) == (8, 0)
    a, b = read_results(tmp_path / "local"), read_results(tmp_path / "dask")
    assert a.num_rows == b.num_rows == 8
    assert _comparable(a) == _comparable(b)
    rows = a.to_pylist()
    assert {r["run_id"] for r in rows} == {r.run_id for r in spec.runs()}
    assert all(r["error"] is None and r["completed"] for r in rows)
    # the metrics are gcs fly's: the link's own counters, flattened
    assert {r["link.uplink.latency_p50_ms"] > 25 for r in rows if r["latency_ms"] == 60} == {
        True}


@pytest.mark.slow
def test_that_resume_after_a_sigkill_finishes_every_run_exactly_once(tmp_path, micro):
    spec_file = tmp_path / "s.yaml"
    spec_file.write_text(_spec_text(micro))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "gcs.cli", "sweep", str(spec_file), "--out", str(out),
           "--workers", "2"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            cwd=REPO, start_new_session=True)
    finished = 0
    try:
        for line in proc.stdout:  # one line per finished run (stdout is not a terminal)
            if line.startswith("["):
                finished += 1
            if finished == 3:
                break
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its pool workers
        proc.wait()
        proc.stdout.close()
    assert proc.returncode == -signal.SIGKILL
    store = ResultStore(out)
    before = store.done_ids()
    assert 3 <= len(before) < 8
    spec = load_spec_text(spec_file.read_text(), str(spec_file))
    with pytest.raises(Exception, match="--resume"):
        run_sweep(spec, out, workers=2)
    summary = run_sweep(spec, out, workers=2, resume=True)
    assert summary.skipped == len(before) and summary.ran == 8 - len(before)
    table = read_results(out)
    ids = table.column("run_id").to_pylist()
    assert sorted(ids) == sorted(r.run_id for r in spec.runs())  # each exactly once
    assert not list(store.dir.glob(".tmp-*"))
    assert all(e is None for e in table.column("error").to_pylist())
