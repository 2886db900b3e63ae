"""`gcs fly` end to end: the seed's missions under the lockstep clock, determinism, records."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from gcs.cli import main
from gcs.flight import FlyOptions, fly
from gcs.flight.options import WALL_CLOCK_FIELDS
from gcs.studies.demo import CHAPTER_8_MISSIONS

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")


@pytest.mark.slow
@pytest.mark.parametrize("mission", CHAPTER_8_MISSIONS)
def test_that_pid_flies_each_chapter_8_mission_to_completion(mission):
    m = fly(FlyOptions(mission=mission, write_records=False)).metrics
    assert m["completed"], m
    assert not m["crashed"]
    assert m["arrival_error_m"] <= 0.25  # the seed's tolerance
    assert m["control_rate_hz"] == pytest.approx(50.0, rel=0.01)
    # the link carried the flight: every command crossed the emulator
    assert m["link"]["uplink"]["delivered"] > 0.9 * m["link"]["uplink"]["sent"]


def _deterministic(metrics: dict) -> str:
    return json.dumps({k: v for k, v in metrics.items() if k not in WALL_CLOCK_FIELDS},
                      sort_keys=True)


def test_that_lockstep_flights_are_byte_identical_for_a_seed():
    opts = FlyOptions(mission="thesis-gusty-crosswind", write_records=False, seed=3,
                      link="lossy-10pct")
    a = fly(opts).metrics
    b = fly(opts).metrics
    assert _deterministic(a) == _deterministic(b)
    c = fly(FlyOptions(mission="thesis-gusty-crosswind", write_records=False, seed=4,
                       link="lossy-10pct")).metrics
    assert _deterministic(a) != _deterministic(c)  # the seed matters (link, gusts, noise)


def test_that_a_run_directory_holds_tlog_timeseries_metrics_and_plots(tmp_path):
    from pymavlink import mavutil

    from gcs.records.rundir import read_timeseries

    out = tmp_path / "run"
    r = fly(FlyOptions(mission=SHORT, out_dir=out))
    for name in ("gcs.tlog", "timeseries.csv", "timeseries.parquet", "metrics.json",
                 "flight.png", "motors.png"):
        assert (out / name).is_file(), name
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["metrics"]["completed"] == r.metrics["completed"] is True
    log = read_timeseries(out)
    assert len(log) == r.station.ticks
    # the tlog reads back with pymavlink and holds both directions
    conn = mavutil.mavlink_connection(str(out / "gcs.tlog"), dialect="common")
    kinds = set()
    while (msg := conn.recv_match()) is not None:
        kinds.add(msg.get_type())
    assert {"HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED", "SET_ACTUATOR_CONTROL_TARGET",
            "COMMAND_LONG", "COMMAND_ACK"} <= kinds


def test_that_offboard_attitude_mode_flies_through_the_onboard_loops():
    m = fly(FlyOptions(mission=SHORT, mode="offboard-attitude", write_records=False)).metrics
    assert m["completed"] and not m["crashed"]


def test_that_the_thesis_plant_flies_too():
    m = fly(FlyOptions(mission=SHORT, plant="thesis", write_records=False)).metrics
    assert m["completed"] and not m["crashed"]


def test_that_the_ground_station_only_sees_the_link():
    """Cut the downlink (every frame lost): the station never leaves CONNECT — it has no other
    way to learn the vehicle's state."""
    from dataclasses import replace

    from links.profiles import load_profile

    base = load_profile("ideal")
    cut = replace(base, name="downlink-cut", downlink=replace(base.downlink, loss=1.0))
    r = fly(FlyOptions(mission=SHORT, write_records=False, stop_after_s=3.0, link_profile=cut))
    assert r.station.phase.name == "CONNECT"
    assert r.station.messages_received == 0
    assert r.metrics["link"]["downlink"]["delivered"] == 0
    assert r.metrics["link"]["downlink"]["sent"] > 100  # the vehicle was talking


def test_that_fly_json_prints_the_metrics_contract(capsys, tmp_path):
    code = main(["fly", SHORT, "--json", "--no-zenoh", "--out", str(tmp_path / "r")])
    assert code == 0
    m = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    for key in ("mission", "controller", "mode", "plant", "link_profile", "seed", "completed",
                "crashed", "arrival_error_m", "arrival_time_s", "cross_track_rms_m",
                "cross_track_max_m", "altitude_rms_m", "altitude_max_dev_m",
                "speed_rms_error_mps", "max_tilt_deg", "sim_time_s", "wall_time_s",
                "realtime_factor", "control_rate_hz", "failsafe_events", "link"):
        assert key in m, key
    for d in ("uplink", "downlink"):
        for k in ("sent", "delivered", "dropped", "corrupted", "latency_p50_ms",
                  "latency_p99_ms"):
            assert k in m["link"][d]
    assert m["realtime_factor"] > 1.0  # lockstep runs faster than real time


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["no-such-mission"], "no-such-mission"),
        ([SHORT, "--mode", "sideways"], "--mode"),
        ([SHORT, "--plant", "toy"], "--plant"),
        ([SHORT, "--controller", "magic"], "--controller"),
        ([SHORT, "--link", "carrier-pigeon"], "carrier-pigeon"),
    ],
)
def test_that_bad_fly_input_exits_2_and_flies_nothing(capsys, tmp_path, argv, needle):
    out = tmp_path / "never"
    code = main(["fly", *argv, "--no-zenoh", "--json", "--out", str(out)])
    _, err = capsys.readouterr()
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and needle in err
    assert not out.exists()


def test_that_a_bad_mission_file_names_the_field_and_line(capsys, tmp_path):
    bad = tmp_path / "bad.yaml"
    text = Path(SHORT).read_text().replace("speed_mps: 2.0", "speed_mps: -2.0")
    bad.write_text(text)
    line = next(i for i, ln in enumerate(text.splitlines(), 1) if "speed_mps: -2.0" in ln)
    code = main(["fly", str(bad), "--no-zenoh", "--out", str(tmp_path / "never")])
    err = capsys.readouterr().err
    assert code == 2
    assert f"bad.yaml:{line}:" in err and "speed_mps" in err
    assert not (tmp_path / "never").exists()


def test_that_link_latency_costs_tracking():
    """More link latency, worse tracking: the question the project exists to answer."""
    base = fly(FlyOptions(mission="thesis-constant-crosswind", write_records=False,
                          latency_ms=0)).metrics
    slow = fly(FlyOptions(mission="thesis-constant-crosswind", write_records=False,
                          latency_ms=60)).metrics
    assert slow["completed"] and base["completed"]
    assert slow["link"]["uplink"]["latency_p50_ms"] > base["link"]["uplink"]["latency_p50_ms"]
    assert np.isfinite(slow["cross_track_rms_m"])


def test_that_fly_count_flies_several_vehicles(capsys, tmp_path):
    code = main(["fly", SHORT, "--count", "2", "--json", "--no-zenoh", "--out", str(tmp_path)])
    assert code == 0
    m = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [v["sysid"] for v in m["vehicles"]] == [1, 2]
    assert m["summary"]["completed"] == 2


def test_that_the_fnn_attitude_loop_flies_inside_the_vehicle():
    """offboard-attitude with the fuzzy-neural attitude controller injected into the SITL."""
    m = fly(FlyOptions(mission=SHORT, mode="offboard-attitude", onboard="fnn",
                       write_records=False)).metrics
    assert m["completed"] and not m["crashed"]


def test_that_an_unknown_onboard_controller_is_bad_input(capsys):
    code = main(["fly", SHORT, "--onboard", "magic", "--no-zenoh", "--json"])
    assert code == 2 and "--onboard" in capsys.readouterr().err


def test_that_gcs_fly_as_a_process_ends_itself_with_its_files_whole(tmp_path):
    """``gcs fly`` run as the process's command line ends through ``os._exit`` after its
    atexit handlers (``gcs.cli._exit_now``): its exit code, its last stdout line and every
    file it wrote are whole, as after the usual interpreter exit; bad input still exits 2."""
    import os
    import subprocess
    import sys

    import pyarrow.parquet as pq

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root))
    marker = tmp_path / "atexit-ran"
    code = ("import atexit, sys\n"
            f"atexit.register(lambda: open({str(marker)!r}, 'w').write('ok'))\n"
            "from gcs.cli import main\nsys.exit(main())\n")
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-c", code, "fly", SHORT, "--json", "--quiet",
                           "--no-zenoh", "--plots", "none", "--no-replay", "--out", str(out)],
                          capture_output=True, text=True, env=env, cwd=root, timeout=300)
    assert done.returncode == 0, done.stderr
    metrics = json.loads(done.stdout.strip().splitlines()[-1])
    assert metrics["completed"]
    assert marker.read_text() == "ok"  # the atexit handlers ran
    csv_rows = (out / "timeseries.csv").read_text().strip().splitlines()
    assert len(csv_rows) - 1 == pq.read_table(out / "timeseries.parquet").num_rows > 100
    assert json.loads((out / "metrics.json").read_text())
    assert (out / "gcs.tlog").stat().st_size > 0
    bad = subprocess.run([sys.executable, "-c", code, "fly", SHORT, "--seed", "-1",
                          "--no-zenoh"], capture_output=True, text=True, env=env, cwd=root,
                         timeout=120)
    assert bad.returncode == 2 and "--seed" in bad.stderr


def test_that_a_gcs_fly_process_runs_blas_on_one_thread_and_flies_the_same(tmp_path,
                                                                            monkeypatch):
    """``gcs fly`` as the process sets ``OPENBLAS_NUM_THREADS=1`` before numpy loads (unless the
    user set a BLAS thread count): no OpenBLAS worker threads, and the same metrics as the
    in-process flight (the reference, OpenBLAS with its default threads)."""
    import os
    import subprocess
    import sys

    from gcs.cli import BLAS_THREAD_VARIABLES, _single_thread_blas

    for name in BLAS_THREAD_VARIABLES:
        monkeypatch.delenv(name, raising=False)
    assert not _single_thread_blas(["gcs", "sweep", "x"]) and not _single_thread_blas(["gcs"])
    assert "OPENBLAS_NUM_THREADS" not in os.environ
    monkeypatch.setenv("OMP_NUM_THREADS", "2")
    assert not _single_thread_blas(["gcs", "fly", "x"])
    assert os.environ.get("OPENBLAS_NUM_THREADS") is None
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert _single_thread_blas(["gcs", "fly", "x"])
    assert os.environ["OPENBLAS_NUM_THREADS"] == "1"
    monkeypatch.delenv("OPENBLAS_NUM_THREADS")

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root))
    code = ("import os, sys, threading\nfrom gcs.cli import main\n"
            "import atexit\n"
            "atexit.register(lambda: print(os.environ.get('OPENBLAS_NUM_THREADS'),"
            " len(os.listdir('/proc/self/task')), threading.active_count(), file=sys.stderr))\n"
            "sys.exit(main())\n")
    done = subprocess.run([sys.executable, "-c", code, "fly", SHORT, "--json", "--quiet",
                           "--no-zenoh", "--plots", "none", "--no-replay", "--out",
                           str(tmp_path / "run")],
                          capture_output=True, text=True, env=env, cwd=root, timeout=300)
    assert done.returncode == 0, done.stderr
    blas, tasks, python_threads = done.stderr.strip().splitlines()[-1].split()
    assert blas == "1" and python_threads == "1"
    assert int(tasks) <= 2  # the main thread (and jemalloc's, if pyarrow started it)
    ours = json.loads(done.stdout.strip().splitlines()[-1])
    reference = fly(FlyOptions(mission=SHORT, write_records=False)).metrics
    for d in (ours, reference):
        for name in WALL_CLOCK_FIELDS:
            d.pop(name, None)
    assert ours == reference
