"""N vehicles in one embedded lockstep world: each vehicle flies exactly as it does alone."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from gcs.cli import main
from gcs.flight import FlyOptions, fly, fly_swarm
from gcs.flight.swarm import (
    load_swarm,
    shifted,
    swarm_from_mission,
    without_wall_clock,
)
from gcs.ground.mission import MissionError, load_mission

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")
SWARM = "configs/swarms/three-hops.yaml"


def test_that_each_vehicle_of_a_three_vehicle_swarm_flies_as_it_does_alone():
    mission = load_mission(SHORT)
    opts = FlyOptions(mission=SHORT, write_records=False, seed=5, stop_after_s=5.0)
    entries = swarm_from_mission(mission, 3, spacing_m=3.0)
    swarm = fly_swarm(entries, opts)
    for craft, entry in zip(swarm.crafts, entries, strict=True):
        (solo,) = fly_swarm([entry], opts).crafts
        assert without_wall_clock(craft.metrics) == without_wall_clock(solo.metrics)
        assert craft.recorder.field("truth_position_ned_m")[-1].tolist() == (
            solo.recorder.field("truth_position_ned_m")[-1].tolist())
    # the vehicles flew: airborne, 3 m apart, and with different noise (own seeds)
    east = [c.recorder.field("truth_position_ned_m")[-1][1] for c in swarm.crafts]
    assert east == pytest.approx([0.0, 3.0, 6.0], abs=0.3)
    assert all(c.recorder.field("truth_position_ned_m")[-1][2] < -0.5 for c in swarm.crafts)
    est = [c.recorder.field("estimate_position_ned_m")[-1][0] for c in swarm.crafts]
    assert len(set(est)) == 3
    # vehicle 1 of a swarm is the vehicle ``gcs fly`` flies
    one = fly(FlyOptions(mission=SHORT, write_records=False, seed=5, stop_after_s=5.0))
    assert without_wall_clock(one.metrics) == without_wall_clock(swarm.crafts[0].metrics)


def test_that_a_swarm_file_gives_each_vehicle_its_start_and_waypoints():
    entries = load_swarm(SWARM)
    assert [s for s, _ in entries] == [1, 2, 3]
    _, m3 = entries[2]
    assert m3.start_ned_m == (0.0, 6.0, 0.0)
    assert m3.waypoints[0].ned_m == (4.0, 9.0, -1.0)
    assert entries[1][1].waypoints[0].ned_m[2] == -1.5
    assert shifted(entries[0][1], 6.0).start_ned_m == (0.0, 6.0, 0.0)


@pytest.mark.parametrize(("vehicles", "needle"), [
    ("[]", "vehicles"),
    ("[{sysid: 1, colour: red}]", "colour"),
    ("[{sysid: 300}]", "sysid"),
    ("[{sysid: 2}, {sysid: 2}]", "twice"),
    ("[{sysid: 1, waypoints: []}]", "waypoints"),
])
def test_that_a_bad_swarm_file_names_the_field(tmp_path, vehicles, needle):
    base = Path(SWARM).read_text().split("\nvehicles:")[0]
    path = tmp_path / "bad.yaml"
    path.write_text(base + f"\nvehicles: {vehicles}\n")
    with pytest.raises(MissionError) as err:
        load_swarm(path)
    assert needle in str(err.value)


def test_that_fly_swarm_json_has_one_metrics_object_per_vehicle_and_a_summary(capsys):
    code = main(["fly-swarm", SHORT, "--count", "2", "--json", "--no-zenoh", "--no-records",
                 "--seed", "1"])
    assert code == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert [v["sysid"] for v in out["vehicles"]] == [1, 2]
    assert out["summary"]["count"] == 2
    assert out["summary"]["completed"] == sum(v["completed"] for v in out["vehicles"])
    for v in out["vehicles"]:
        assert v["completed"] and not v["crashed"]


@pytest.mark.parametrize("argv", [["--count", "0"], ["--count", "2", "--spacing-m", "-1"]])
def test_that_bad_swarm_arguments_exit_2(capsys, argv):
    assert main(["fly-swarm", SHORT, "--no-zenoh", "--no-records", *argv]) == 2
    assert "error" in capsys.readouterr().err


@pytest.mark.realtime
@pytest.mark.parametrize("layout", ["embedded", "processes"])
def test_that_the_swarm_benchmark_flies_two_vehicles_in_real_time_for_a_second(layout):
    from gcs.bench.swarm import run_once

    r = run_once(2, seconds=1.0, layout=layout)
    assert r["count"] == 2 and r["zenoh_samples"] > 20  # ~50 per vehicle-second
    assert r["sysids_seen"] == [1, 2]  # one publisher, keys per sysid
    assert r["cpu_cores"] > 0
    if layout == "embedded":
        assert r["sim_over_wall"] > 0.5
    else:  # the fleet process reported its exchanges during the flight
        assert r["cpu_cores_fleet"] > 0 and 0 <= r["fleet_lag_p50_ms"] < 1000
