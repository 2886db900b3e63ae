"""Issue 12, bad input never gets past the door (rows 5, 9-15, 17): every case ends in one line
naming what is wrong and exit status 2 -- no traceback, no hang, no file left behind -- and what
the CLI writes as JSON is strict JSON.  In-process through ``gcs.cli.main`` unless a process of
its own is the point (a daemon, a killed sweep)."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as ref

from core.outputs import dumps
from gcs.cli import main
from gcs.records.rundir import write_metrics_json

REPO = Path(__file__).resolve().parent.parent
SHORT = REPO / "tests" / "data" / "short-hop.yaml"
VEHICLE = REPO / "configs" / "vehicles" / "poyi2014.yaml"
FLY = ["--no-zenoh", "--quiet", "--plots", "none"]


def mission_text(**replace: str) -> str:
    text = SHORT.read_text().replace("vehicle: configs/vehicles/poyi2014.yaml",
                                     f"vehicle: {VEHICLE}")
    for old, new in replace.items():
        text = text.replace(old, new)
    return text


def bad_input(capsys, argv: list[str], match: str, timeout_s: float = 20.0) -> None:
    """``gcs ARGV`` exits 2 within ``timeout_s`` with one stderr line matching ``match``."""
    t0 = time.monotonic()
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert time.monotonic() - t0 < timeout_s
    assert code == 2, err
    assert len(err) == 1 and "Traceback" not in err[0], err
    assert re.search(match, err[0]), err[0]


GUST = "steady_ned_mps: [0, 0, 0]\n  gust: {%s}"


@pytest.mark.parametrize("row,text,match", [
    # row 9: nested aliases (a "billion laughs")
    (9, 'a: &a ["x","x","x"]\nb: [*a,*a,*a]\n' + mission_text(), "anchor"),
    # row 10: deep nesting
    (10, mission_text() + "x: " + "[" * 3000 + "]" * 3000 + "\n", "nested deeper"),
    # row 13: absurd wind and gusts
    (13, mission_text(**{"steady_ned_mps: [0, 0, 0]": "steady_ned_mps: [1.0e308, 0, 0]"}),
     r"steady_ned_mps\[0\].*100"),
    (13, mission_text(**{"steady_ned_mps: [0, 0, 0]": GUST % (
        "model: gaussian, sigma_mps: 1.0e300, period_s: 0.5, seed: 7")}), "sigma_mps"),
    # row 14: tiny periods, huge sample rates
    (14, mission_text(**{"steady_ned_mps: [0, 0, 0]": GUST % (
        "model: gaussian, sigma_mps: 0.5, period_s: 1.0e-12, seed: 7")}), "period_s.*0.001"),
    (14, mission_text(**{"steady_ned_mps: [0, 0, 0]": GUST % (
        "model: dryden, airspeed_mps: 5, sample_rate_hz: 1.0e12, seed: 7")}),
     "sample_rate_hz.*1000"),
    # row 15: unbounded durations, duplicate keys
    (15, mission_text(**{"duration_s: 20": "duration_s: 1.0e308"}), "duration_s.*86400"),
    (15, mission_text() + "duration_s: 30\n", "duplicate key"),
])
def test_rows_9_10_13_14_15_bad_mission_files_exit_2_in_one_line(tmp_path, capsys, row, text,
                                                                 match):
    f = tmp_path / "m.yaml"
    f.write_text(text)
    out = tmp_path / "run"
    bad_input(capsys, ["fly", str(f), "--out", str(out), *FLY], match)
    assert not out.exists()


def test_row10_non_utf8_files_huge_integers_and_bad_vehicles_exit_2(tmp_path, capsys):
    f = tmp_path / "latin1.yaml"
    f.write_bytes(mission_text().encode() + b"# caf\xe9\n")
    bad_input(capsys, ["fly", str(f), *FLY, "--out", str(tmp_path / "a")], "not UTF-8")
    veh = tmp_path / "veh.yaml"
    veh.write_text(re.sub(r"mass_kg: *[0-9.e-]+", "mass_kg: 123456789012345678901234567890",
                          VEHICLE.read_text()))
    m = tmp_path / "m.yaml"
    m.write_text(mission_text(**{str(VEHICLE): str(veh)}))
    bad_input(capsys, ["fly", str(m), *FLY, "--out", str(tmp_path / "b")], "veh.yaml:.*64 bits")
    # row 13: vehicle inertia 1e-300 -> outside the model's region, refused before flying
    veh.write_text(re.sub(r"inertia_xx_kg_m2: *[0-9.e-]+", "inertia_xx_kg_m2: 1.0e-300",
                          VEHICLE.read_text()))
    bad_input(capsys, ["fly", str(m), *FLY, "--out", str(tmp_path / "c")], "inertia_xx")
    prof = tmp_path / "link.yaml"
    prof.write_text("name: big\nuplink: {latency_ms: 99999999999999999999999}\n")
    bad_input(capsys, ["fly", str(SHORT), "--link", str(prof), *FLY, "--out",
                       str(tmp_path / "d")], "link.yaml")
    assert not any((tmp_path / d).exists() for d in "abcd")


def test_row10_bad_seeds_and_output_paths_exit_2_before_any_work(tmp_path, capsys):
    a_file = tmp_path / "afile"
    a_file.write_text("x")
    bad_input(capsys, ["fly", str(SHORT), "--seed", "-1", *FLY], "--seed")
    bad_input(capsys, ["fly", str(SHORT), "--out", str(a_file), *FLY], "is a file")
    bad_input(capsys, ["fly", str(SHORT), "--out", str(a_file / "x"), *FLY], "under")
    bad_input(capsys, ["fly", str(SHORT), "--out", "/proc/fnn-gcs-x", *FLY], "cannot write")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        if not os.access(ro, os.W_OK) or os.geteuid() != 0:
            bad_input(capsys, ["fly", str(SHORT), "--out", str(ro / "run"), *FLY],
                      "cannot write")
    finally:
        ro.chmod(0o700)
    bad_input(capsys, ["sitl", "--seed", "-1", "--duration", "1"], "--seed")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "ro"]


def test_row11_bad_output_files_are_refused_before_the_work(tmp_path, capsys):
    t0 = time.monotonic()
    bad_input(capsys, ["fly", str(SHORT), "--controller", "fnn", "--save-adapted",
                       "/proc/fnn-gcs-x/w.npz", "--out", str(tmp_path / "r"), *FLY],
              "--save-adapted")
    bad_input(capsys, ["sitl", "--duration", "1", "--report-json", "/proc/fnn-gcs-x/r.json"],
              "--report-json")
    bad_input(capsys, ["train", "--out", "/proc/fnn-gcs-x", "--quiet"], "--out")
    assert time.monotonic() - t0 < 30  # nothing was flown or trained first
    assert not (tmp_path / "r").exists()


def test_row12_a_bad_connect_url_or_worker_count_leaves_no_files(tmp_path, capsys):
    out = tmp_path / "run"
    bad_input(capsys, ["fly", str(SHORT), "--connect", "bogus:x", "--out", str(out), *FLY],
              "bogus")
    assert not out.exists()
    spec = tmp_path / "s.yaml"
    spec.write_text(f"name: t\nmissions: [{SHORT}]\n")
    sweep_out = tmp_path / "sw"
    bad_input(capsys, ["sweep", str(spec), "--workers", "0", "--out", str(sweep_out)],
              "--workers")
    assert not sweep_out.exists()


@pytest.mark.parametrize("argv,match", [
    (["sitl", "--duration", "inf"], "--duration"),
    (["monitor", "--timeout-s", "nan"], "--timeout-s"),
    (["plant", "open-loop", "--volts", "4,4,4,4", "--duration", "1e12"], "--duration"),
    (["link", "--profile", "outage-500ms", "--outage-at", "nan", "--vehicle",
      "udpin:127.0.0.1:0", "--gcs", "udpin:127.0.0.1:0"], "--outage-at"),
    (["status", "--connect", "udpin:127.0.0.1:0", "--timeout-s", "inf"], "--timeout-s"),
])
def test_row15_unbounded_command_line_numbers_exit_2_at_once(capsys, argv, match):
    bad_input(capsys, argv, match, timeout_s=5.0)


def test_row13_json_output_is_strict_null_never_nan(tmp_path):
    text = dumps({"a": math.nan, "b": [1.0, math.inf], "c": {"d": -math.inf}, "e": 2})
    assert json.loads(text) == {"a": None, "b": [1.0, None], "c": {"d": None}, "e": 2}
    path = write_metrics_json(tmp_path, {"arrival_error_m": math.nan}, run={"seed": 0})
    raw = path.read_text()
    assert "NaN" not in raw
    assert json.loads(raw)["metrics"]["arrival_error_m"] is None


# ---- row 5 ------------------------------------------------------------------------------------
class _Sink:
    def write(self, data) -> None:
        pass


@pytest.mark.realtime
def test_row5_gcs_sitl_udpout_listens_only_to_its_target(tmp_path):
    """``gcs sitl``'s udpout is bound to loopback and connected to its target: a stranger's
    unsigned ARM to the vehicle's port does not arm it; the target's does."""
    gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    gcs.bind(("127.0.0.1", 0))
    gcs.settimeout(30.0)  # the first datagram waits for the process's start (slow under load)
    port = gcs.getsockname()[1]
    env = dict(os.environ, PYTHONPATH=str(REPO))
    # --duration: an upper bound only (the test ends it); 8 s could run out under load
    proc = subprocess.Popen([sys.executable, "-m", "gcs.cli", "sitl", "--mavlink",
                             f"udpout:127.0.0.1:{port}", "--duration", "60"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    mav = ref.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    rx = ref.MAVLink(_Sink(), srcSystem=255, srcComponent=190)
    rx.robust_parsing = True
    stranger = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    stranger.bind(("127.0.0.1", 0))
    arm = mav.command_long_encode(1, 1, ref.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0,
                                  0).pack(mav)

    def armed_after(sender: socket.socket, to) -> bool:
        sender.sendto(arm, to)
        deadline = time.monotonic() + 4.0  # >= 3 heartbeats at 1 Hz; armed ends it early
        state = None
        while time.monotonic() < deadline and not state:
            data, _ = gcs.recvfrom(65535)
            for m in rx.parse_buffer(data) or []:
                if m.get_type() == "HEARTBEAT":
                    state = bool(m.base_mode & ref.MAV_MODE_FLAG_SAFETY_ARMED)
        return bool(state)

    try:
        data, vehicle_addr = gcs.recvfrom(65535)  # the vehicle's socket
        assert vehicle_addr[0] == "127.0.0.1"  # bound to loopback, not 0.0.0.0
        assert not armed_after(stranger, vehicle_addr)
        assert armed_after(gcs, vehicle_addr)
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(10)
        gcs.close()
        stranger.close()


# ---- row 17 -----------------------------------------------------------------------------------
MICRO = """\
name: micro-hop
duration_s: 9
takeoff_alt_m: 0.5
takeoff_speed_mps: 0.5
hover_settle_s: 0.5
waypoints:
  - {ned_m: [1.5, 0, -0.5], speed_mps: 1.5, tolerance_m: 0.25, hold_s: 0.5}
link: usb-radio-20ms
"""


@pytest.mark.slow
def test_row17_killing_a_sweeps_parent_ends_its_workers(tmp_path):
    import psutil  # in [dev] (the sweep workers test)
    mission = tmp_path / "micro.yaml"
    mission.write_text(MICRO)
    spec = tmp_path / "s.yaml"
    # 80 flights: the sweep must still be running when it is killed (6 micro flights ended
    # before the workers were counted once the loop got faster)
    spec.write_text(f"name: t17\nmissions: [{mission}]\nseeds: {{start: 0, stop: 79, num: 80}}\n")
    proc = subprocess.Popen([sys.executable, "-m", "gcs.cli", "sweep", str(spec), "--out",
                             str(tmp_path / "out"), "--workers", "2"], cwd=REPO,
                            env=dict(os.environ, PYTHONPATH=str(REPO)),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    parent = psutil.Process(proc.pid)
    deadline = time.monotonic() + 60
    children: list = []
    while time.monotonic() < deadline and proc.poll() is None:
        children = parent.children(recursive=True)
        if len(children) >= 3:  # the forkserver, its workers, the resource tracker
            break
        time.sleep(0.2)
    time.sleep(1.0)
    children = parent.children(recursive=True)
    assert proc.poll() is None, "the sweep ended before it could be killed"
    proc.kill()  # only the parent
    proc.wait(10)
    assert len(children) >= 3, children
    gone, alive = psutil.wait_procs(children, timeout=15)
    for c in alive:  # the test's own cleanup of what the fix failed to end
        c.kill()
    assert not alive, alive
