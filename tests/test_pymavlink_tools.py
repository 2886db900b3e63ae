"""pymavlink's log tools on a ``gcs fly`` tlog (the embedded vehicle with ``--gps-telemetry``):
``mavflighttime`` reports the time in the air, ``mavtogpx`` writes the track.

References: the flight's own records (``timeseries.csv``: the truth's altitude above the ground
and its ground speed) and the mission's home and end point (through ``Home``), not the tools'
output read back."""

from __future__ import annotations

import csv
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from gcs.flight.options import FlyOptions, PlotMode
from gcs.flight.run import fly
from sitl_plant.firmware.geo import Home
from sitl_plant.vehicle import VehicleConfig

THRESHOLD_MPS = 0.5


def _tool(name: str) -> str:
    exe = Path(sys.executable).with_name(name)
    assert exe.exists(), f"{name} is not installed next to {sys.executable} (pymavlink)"
    return str(exe)


@pytest.fixture(scope="module")
def flight(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    result = fly(FlyOptions(mission="thesis-no-wind", gps_telemetry=True, out_dir=out,
                            plots=PlotMode.NONE))
    return result, out


def _columns(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    names = ("t_s", "truth_north_m", "truth_east_m", "truth_vel_north_mps",
             "truth_vel_east_mps")
    return {k: np.array([float(r[k]) for r in rows]) for k in names}


def test_that_mavflighttime_reports_the_time_in_the_air(flight):
    result, out = flight
    done = subprocess.run([sys.executable, _tool("mavflighttime.py"), "--groundspeed",
                           str(THRESHOLD_MPS), str(out / "gcs.tlog")],
                          capture_output=True, text=True, timeout=120, check=True)
    m = re.search(r"Total time in air: (\d+):(\d\d)", done.stdout)
    assert m, done.stdout
    reported_s = 60 * int(m.group(1)) + int(m.group(2))
    ts = _columns(out / "timeseries.csv")
    speed = np.hypot(ts["truth_vel_north_mps"], ts["truth_vel_east_mps"])
    dt = np.diff(ts["t_s"], append=ts["t_s"][-1])
    expected_s = float(dt[speed > THRESHOLD_MPS].sum())
    assert reported_s > 5
    assert abs(reported_s - expected_s) <= 2.0, (reported_s, expected_s)


def test_that_mavtogpx_writes_the_track(flight):
    result, out = flight
    tlog = out / "gcs.tlog"
    done = subprocess.run([sys.executable, _tool("mavtogpx.py"), str(tlog)],
                          capture_output=True, text=True, timeout=120, check=True)
    n = int(re.search(r"with (\d+) points", done.stdout).group(1))
    points = ET.parse(f"{tlog}.gpx").getroot().iter("{http://www.topografix.com/GPX/1/0}trkpt")
    latlon = np.array([(float(p.get("lat")), float(p.get("lon"))) for p in points])
    assert len(latlon) == n > 50
    c = VehicleConfig()
    home = Home(c.home_lat_deg, c.home_lon_deg, c.home_alt_m)
    ts = _columns(out / "timeseries.csv")
    start = home.ne_to_latlon(ts["truth_north_m"][0], ts["truth_east_m"][0])
    end = home.ne_to_latlon(ts["truth_north_m"][-1], ts["truth_east_m"][-1])
    # within the GPS error (Gauss-Markov, 0.3 m) plus a sample period of flight
    tol_deg = 2.0 / 111_000
    assert np.abs(latlon[0] - start).max() < tol_deg
    assert np.abs(latlon[-1] - end).max() < tol_deg
