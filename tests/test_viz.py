"""The views of a flight (gcs/viz): the 3-D replay, Rerun logging, the zenoh → Rerun bridge and
Rerun's web viewer in headless Chromium.

References: frame counts from the run's own ``timeseries.csv`` (read with ``csv``) and from
``ffprobe``; rotations from scipy; a recording read back with Rerun's own ``RrdReader``; the
served viewer's listening address from ``/proc/net/tcp``; the page from Chromium itself.
"""

from __future__ import annotations

import csv
import math
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gcs.cli import main
from gcs.viz.cli import PENDING
from gcs.viz.replay import body_to_ned, read_gif_frames, tilt_deg
from gcs.viz.rerun_log import quaternion_xyzw, rrd_entity_rows, rrd_timeline_values
from links.zenoh_session import free_loopback_endpoint

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")
GCS = [sys.executable, "-m", "gcs.cli"]


def _times(run_dir: Path, need: str = "truth_north_m") -> list[float]:
    with open(run_dir / "timeseries.csv", newline="") as f:
        return [float(r["t_s"]) for r in csv.DictReader(f) if r.get(need, "") != ""]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def flown(tmp_path_factory) -> Path:
    """``gcs fly short-hop --out DIR --replay-wait``: the records and the replay."""
    out = tmp_path_factory.mktemp("viz") / "run"
    assert main(["fly", SHORT, "--json", "--no-zenoh", "--out", str(out), "--replay-wait"]) == 0
    return out


# ---- the replay ---------------------------------------------------------------------------
def test_that_the_replay_has_a_frame_per_tenth_of_a_simulated_second(flown):
    t = _times(flown)
    expected = math.floor((t[-1] - t[0]) * 10 + 1e-9) + 1
    frames = read_gif_frames(flown / "replay.gif")
    assert len(frames) == expected
    # the first frame (on the ground) and the last (at the waypoint) differ
    first, last = frames[0].astype(int), frames[-1].astype(int)
    assert first.shape == last.shape
    assert np.mean(np.abs(first - last)) > 1.0
    assert not (flown / PENDING).exists()  # the child finished and cleaned up


def test_that_the_mp4_holds_the_same_frames(flown):
    out = subprocess.run(
        ["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
         "stream=nb_read_frames,r_frame_rate", "-of", "csv=p=0", str(flown / "replay.mp4")],
        capture_output=True, text=True, check=True).stdout.strip()
    rate, frames = out.split(",")
    assert rate == "10/1"
    assert int(frames) == len(read_gif_frames(flown / "replay.gif"))


def test_that_the_report_embeds_the_replay(flown, tmp_path):
    report = tmp_path / "report.md"
    assert main(["report", str(flown), "--out", str(report)]) == 0
    text = report.read_text()
    assert "replay.gif)" in text and "replay.mp4)" in text


def test_that_gcs_replay_writes_it_again_at_another_rate(flown, tmp_path):
    out = tmp_path / "again.gif"
    assert main(["replay", str(flown), "--out", str(out), "--fps", "4"]) == 0
    t = _times(flown)
    assert len(read_gif_frames(out)) == math.floor((t[-1] - t[0]) * 4 + 1e-9) + 1


def test_that_bad_replay_input_is_one_line_and_exit_2(flown, tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["replay", str(tmp_path / "nothing")]) == 2
    assert main(["replay", str(flown), "--out", str(tmp_path / "x.txt")]) == 2
    assert main(["replay", str(flown), "--out", str(tmp_path / "x.gif"), "--fps", "0"]) == 2
    assert main(["replay", str(flown)]) == 2  # no display for a window
    assert not list(tmp_path.glob("x.*"))
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 4 and all(e.startswith("gcs: error: ") for e in err)


def test_that_no_replay_skips_it(tmp_path):
    out = tmp_path / "r"
    assert main(["fly", SHORT, "--json", "--no-zenoh", "--out", str(out), "--no-replay"]) == 0
    assert not (out / "replay.gif").exists() and not (out / PENDING).exists()


@pytest.mark.parametrize("euler", [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-0.5, 0.4, -2.9)])
def test_that_the_body_is_drawn_at_the_flown_attitude(euler):
    roll, pitch, yaw = euler
    ref = Rotation.from_euler("ZYX", [yaw, pitch, roll])  # body FRD -> NED
    np.testing.assert_allclose(body_to_ned(np.array(euler)), ref.as_matrix(), atol=1e-12)
    q = quaternion_xyzw(euler)
    assert abs(abs(np.dot(q, ref.as_quat())) - 1.0) < 1e-12  # the same rotation (sign-safe)
    body_z_ned = ref.apply([0.0, 0.0, 1.0])
    assert tilt_deg(np.array(euler)) == pytest.approx(math.degrees(math.acos(body_z_ned[2])))


# ---- Rerun --------------------------------------------------------------------------------
def test_that_a_rerun_recording_reads_back_with_one_pose_per_tick(tmp_path):
    out, rrd = tmp_path / "r", tmp_path / "flight.rrd"
    assert main(["fly", SHORT, "--json", "--no-zenoh", "--no-replay", "--out", str(out),
                 "--rerun", f"save:{rrd}"]) == 0
    rows = rrd_entity_rows(rrd)
    for entity in ("world/mission/waypoints", "world/mission/tolerance",
                   "world/vehicle/1/body", "world/vehicle/1/rotors"):
        assert any(k.startswith("static:") for k in rows[entity]), entity
    for entity in ("world/vehicle/1", "world/path/1", "world/setpoint/1", "world/wind/1",
                   "plots/attitude_deg/1", "plots/position_error_m/1",
                   "plots/motor_voltage_v/1", "plots/motor_speed_rad_s/1",
                   "plots/link_latency_ms/1/uplink", "plots/link_loss/1/downlink"):
        assert entity in rows and sum(rows[entity].values()) > 0, entity
    # the attitude: one row per tick, three series in it (roll, pitch, yaw)
    assert rows["plots/attitude_deg/1"]["Scalars:scalars"] == len(_times(out, "est_north_m"))
    # one pose per ground tick that had an estimate, at that tick's time
    ticks = _times(out, need="est_north_m")
    assert rows["world/vehicle/1"]["Transform3D:translation"] == len(ticks)
    np.testing.assert_allclose(rrd_timeline_values(rrd, "world/vehicle/1"), ticks, atol=1e-9)
    # the wall clock is a timeline too
    assert len(rrd_timeline_values(rrd, "world/vehicle/1", "wall_time")) == len(ticks)


def test_that_a_bad_rerun_target_is_exit_2(tmp_path):
    assert main(["fly", SHORT, "--no-zenoh", "--rerun", "bogus", "--out", str(tmp_path / "x")]
                ) == 2
    assert main(["fly", SHORT, "--no-zenoh", "--rerun", "save:/no/such/dir/f.rrd"]) == 2
    assert not (tmp_path / "x").exists()
    # bad input found by the flight itself: no recording is left behind
    rrd = tmp_path / "f.rrd"
    assert main(["fly", SHORT, "--no-zenoh", "--mode", "bogus", "--rerun", f"save:{rrd}",
                 "--out", str(tmp_path / "y")]) == 2
    assert not rrd.exists()


@pytest.mark.realtime
def test_that_gcs_monitor_bridges_a_two_vehicle_swarm_into_rerun(tmp_path):
    # The monitor listens and the swarm connects to it, so the session (and the monitor's
    # subscriptions) exist before the first tick.  A lockstep swarm publishes sampled batches
    # every 20 ms of the *wall* clock, so how many poses arrive depends on how fast this machine
    # flies it (~1.7 s here): assert a floor and that the poses span the flight, not a count.
    endpoint = free_loopback_endpoint()
    rrd = tmp_path / "swarm.rrd"
    mon = subprocess.Popen([*GCS, "monitor", "--zenoh-listen", endpoint, "--rerun",
                            f"save:{rrd}", "--timeout-s", "120"],
                           stderr=subprocess.PIPE, text=True)
    try:
        assert "bridging" in mon.stderr.readline()
        assert main(["fly-swarm", SHORT, "--count", "2", "--zenoh-connect", endpoint, "--json",
                     "--out", str(tmp_path / "swarm")]) == 0
    finally:
        mon.send_signal(signal.SIGTERM)
        err = mon.communicate(timeout=60)[1]
    assert mon.returncode == 0, err
    rows = rrd_entity_rows(rrd)
    for sysid in (1, 2):
        poses = rows.get(f"world/vehicle/{sysid}", {}).get("Transform3D:translation", 0)
        assert poses >= 10, (sysid, err)
        t_s = rrd_timeline_values(rrd, f"world/vehicle/{sysid}")
        assert max(t_s) - min(t_s) > 0.5 * 13.7, (sysid, min(t_s), max(t_s))  # the hop: 13.7 s
        assert f"world/vehicle/{sysid}/body" in rows
        assert sum(rows.get(f"plots/motor_speed_rad_s/{sysid}", {}).values()) > 0


def _listen_addresses(port: int) -> set[str]:
    """Local addresses listening on ``port`` (/proc/net/tcp, tcp6; state 0A = LISTEN)."""
    out = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(name).read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.split(":")
            if state == "0A" and int(p, 16) == port:
                out.add(addr)
    return out


@pytest.mark.realtime
def test_that_the_served_web_viewer_loads_in_headless_chromium(tmp_path):
    from browser import Browser  # tests/browser.py

    web, grpc = _free_port(), _free_port()
    endpoint = free_loopback_endpoint()
    mon = subprocess.Popen([*GCS, "monitor", "--zenoh-connect", endpoint, "--rerun",
                            f"serve:{web}:{grpc}", "--timeout-s", "170"],
                           stderr=subprocess.PIPE, text=True)
    try:
        url = ""
        for _ in range(20):
            line = mon.stderr.readline()
            if "web viewer at" in line:
                url = line.split("web viewer at", 1)[1].strip()
            if "bridging" in line or not line:
                break
        assert url.startswith(f"http://127.0.0.1:{web}/"), url
        # only loopback: 127.0.0.1 is 0100007F in /proc/net/tcp
        assert _listen_addresses(web) == {"0100007F"}
        assert _listen_addresses(grpc) == {"0100007F"}
        with Browser() as browser:
            page = browser.open(url)
            assert page.wait_for("document.title", 30) == "Rerun Viewer"
            # the Wasm viewer started: it shows its canvas (WebGL through SwiftShader here)
            shown = page.wait_for(
                "document.getElementById('the_canvas_id').classList.contains('visible')", 120)
            assert shown, page.evaluate("document.getElementById('center_text').innerText")
            size = page.evaluate("[document.getElementById('the_canvas_id').width,"
                                 " document.getElementById('the_canvas_id').height]")
            assert size[0] > 0 and size[1] > 0
            assert page.evaluate("document.getElementById('center_text').innerText") == ""
            # the page's data connection: the viewer asked the gRPC proxy for the recording
            proxy = [u for u in page.requested_urls() if f"127.0.0.1:{grpc}/" in u]
            assert proxy, page.requested_urls()
    finally:
        mon.send_signal(signal.SIGTERM)
        mon.communicate(timeout=60)
    assert mon.returncode == 0
    assert not _listen_addresses(web) and not _listen_addresses(grpc)  # the viewer is gone


@pytest.mark.realtime
def test_that_gcs_replay_opens_a_window_on_a_display(flown, tmp_path):
    """Under Xvfb (Debian's ``xvfb``): the window appears (``xwininfo``, x11-utils) and shows
    the animation (a screenshot of the display changes between two moments)."""
    import time

    from PIL import ImageChops, ImageGrab

    display = f":{90 + _free_port() % 400}"
    xvfb = subprocess.Popen(["Xvfb", display, "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    env = {**os.environ, "DISPLAY": display}
    proc = None
    try:
        proc = subprocess.Popen([*GCS, "replay", str(flown)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        tree = ""
        for _ in range(150):
            tree = subprocess.run(["xwininfo", "-root", "-tree"], env=env,
                                  capture_output=True, text=True).stdout
            if "Figure 1" in tree or proc.poll() is not None:
                break
            time.sleep(0.2)
        assert "Figure 1" in tree, (tree, proc.poll())
        time.sleep(1.0)
        a = ImageGrab.grab(xdisplay=display)
        time.sleep(1.0)
        b = ImageGrab.grab(xdisplay=display)
        assert ImageChops.difference(a.convert("RGB"), b.convert("RGB")).getbbox() is not None
        assert proc.poll() is None  # still playing
    finally:
        if proc is not None and proc.poll() is None:
            proc.terminate()
            proc.communicate(timeout=20)
        xvfb.terminate()
        xvfb.wait(timeout=20)
