"""Missions: schema, line-numbered errors, the shipped chapter 8 / appendix E studies."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from gcs.errors import BadInputError
from gcs.ground.mission import (
    MISSION_DIR,
    Mission,
    MissionError,
    dump_mission,
    list_missions,
    load_mission,
    load_mission_text,
)

GOOD = textwrap.dedent("""\
    name: test-mission
    duration_s: 40
    start_ned_m: [0, 0, 0]
    takeoff_alt_m: 1.0
    hover_settle_s: 3.0
    waypoints:
      - {ned_m: [20, 0, -1.0], speed_mps: 3.5, tolerance_m: 0.25, hold_s: 1}
      - ned_m: [20, 10, -2.0]
        speed_mps: 2.0
        tolerance_m: 0.5
        hold_s: 3
    wind:
      steady_ned_mps: [0, 0, 0]
      events:
        - {at_s: 4.0, steady_ned_mps: [-1.5, 0, 0]}
      gust: {model: gaussian, sigma_mps: 0.5, period_s: 0.5, axis_ned: [1, 0, 0], seed: 7}
    link: usb-radio-20ms
    vehicle: configs/vehicles/poyi2014.yaml
    max_tilt_deg: 28
    """)

CHAPTER_8 = ("thesis-no-wind", "thesis-constant-headwind", "thesis-gusty-headwind",
             "thesis-constant-tailwind", "thesis-gusty-tailwind", "thesis-constant-crosswind",
             "thesis-gusty-crosswind")
APPENDIX_E = ("thesis-15mps-no-wind", "thesis-15mps-headwind", "thesis-15mps-tailwind",
              "thesis-15mps-crosswind")


def _replace(text: str, old: str, new: str) -> str:
    assert old in text
    return text.replace(old, new, 1)


def _error(text: str) -> MissionError:
    with pytest.raises(MissionError) as info:
        load_mission_text(text, "m.yaml")
    assert isinstance(info.value, BadInputError)
    assert "\n" not in str(info.value)
    return info.value


def test_that_a_good_mission_gives_its_legs_and_takeoff_point():
    m = load_mission_text(GOOD)
    assert np.allclose(m.takeoff_ned_m, [0, 0, -1.0])
    legs = m.legs()
    assert len(legs) == 2
    (a0, b0, v0), (a1, b1, v1) = legs
    assert np.allclose(a0, [0, 0, -1]) and np.allclose(b0, [20, 0, -1]) and v0 == 3.5
    assert np.allclose(a1, b0) and np.allclose(b1, [20, 10, -2]) and v1 == 2.0
    assert legs[1].length_m == pytest.approx(math.sqrt(10**2 + 1**2))
    # climb 1 m at 0.5 m/s, settle 3 s, 20/3.5 s + hold 1 s, sqrt(101)/2 s + hold 3 s
    assert m.nominal_time_s() == pytest.approx(2 + 3 + 20 / 3.5 + 1 + math.sqrt(101) / 2 + 3)


def test_round_trip_load_dump_load_is_equal():
    m = load_mission_text(GOOD)
    again = load_mission_text(dump_mission(m))
    assert again == m
    assert again.wind_config() == m.wind_config()


def test_that_the_wind_section_passes_through_as_plain_data():
    cfg = load_mission_text(GOOD).wind_config()
    assert cfg == {
        "steady_ned_mps": [0.0, 0.0, 0.0],
        "events": [{"at_s": 4.0, "steady_ned_mps": [-1.5, 0.0, 0.0]}],
        "gust": {"model": "gaussian", "sigma_mps": 0.5, "period_s": 0.5,
                 "axis_ned": [1.0, 0.0, 0.0], "seed": 7},
    }


def test_that_a_mission_is_frozen():
    m = load_mission_text(GOOD)
    with pytest.raises(ValueError):
        m.duration_s = 3  # type: ignore[misc]


@pytest.mark.parametrize(("old", "new", "field", "line", "why"), [
    ("speed_mps: 3.5", "speed_mps: -3.5", "waypoints[0].speed_mps", 7, "greater than 0"),
    ("speed_mps: 2.0", "speed_mps: fast", "waypoints[1].speed_mps", 9, "number"),
    ("tolerance_m: 0.5", "tolerance_m: 0.5\n    tolerence_m: 1", "waypoints[1].tolerence_m",
     11, "unknown field"),
    ("max_tilt_deg: 28", "max_tilt_deg: 95", "max_tilt_deg", 19, "less than 90"),
    ("model: gaussian", "model: karman", "wind.gust.model", 16, "gaussian"),
    ("{at_s: 4.0, steady_ned_mps: [-1.5, 0, 0]}", "{at_s: 4.0, steady_ned_mps: [-1.5, 0]}",
     "wind.events[0].steady_ned_mps", 15, "too few values"),
    ("duration_s: 40", "duration_s: 10", "duration_s", 2, "nominal mission time"),
    ("[20, 10, -2.0]", "[20, 10, 0.5]", "waypoints[1].ned_m", 8, "below the ground"),
    ("link: usb-radio-20ms", "link: carrier-pigeon", "link", 17, "unknown link profile"),
    ("vehicle: configs/vehicles/poyi2014.yaml", "vehicle: nowhere.yaml", "vehicle", 18,
     "no such vehicle"),
    ("hover_settle_s: 3.0", "hover_settle_s: 3.0\nwaypoint: []", "waypoint", 6,
     "unknown field"),
])
def test_that_each_validation_error_names_field_and_line(old, new, field, line, why):
    err = _error(_replace(GOOD, old, new))
    assert err.field == field
    assert err.line == line
    assert why in err.why
    assert str(err).startswith(f"m.yaml:{line}: {field}: ")


def test_that_unsorted_wind_events_are_refused():
    text = _replace(GOOD, "    - {at_s: 4.0, steady_ned_mps: [-1.5, 0, 0]}\n",
                    "    - {at_s: 4.0, steady_ned_mps: [-1.5, 0, 0]}\n"
                    "    - {at_s: 2.0, steady_ned_mps: [0, 0, 0]}\n")
    err = _error(text)
    assert err.field == "wind.events" and err.line == 14 and "increasing" in err.why


def test_that_a_missing_required_field_is_named():
    err = _error(_replace(GOOD, "takeoff_alt_m: 1.0\n", ""))
    assert err.field == "takeoff_alt_m" and "missing" in err.why


def test_that_a_yaml_syntax_error_names_its_line():
    err = _error(_replace(GOOD, "hover_settle_s: 3.0", "hover_settle_s: [3.0"))
    assert err.line is not None and 5 <= err.line <= 7
    assert "invalid YAML" in err.why


def test_that_a_non_mapping_is_refused():
    assert "mapping" in _error("- 1\n- 2\n").why


def test_that_an_unknown_mission_name_is_bad_input():
    with pytest.raises(MissionError, match="no such mission"):
        load_mission("no-such-mission-anywhere")


def test_that_gust_fields_must_belong_to_the_gust_model():
    err = _error(_replace(GOOD, "seed: 7}", "seed: 7, altitude_m: 10}"))
    assert (err.field, err.line) == ("wind.gust.altitude_m", 16)
    assert "dryden field" in err.why
    err = _error(_replace(GOOD, "model: gaussian, sigma_mps: 0.5, period_s: 0.5,",
                          "model: dryden, sigma_mps: 0.5, period_s: 0.5,"))
    assert err.field == "wind.gust.period_s" and "gaussian field" in err.why
    dryden = _replace(GOOD, "model: gaussian, sigma_mps: 0.5, period_s: 0.5,",
                      "model: dryden, sigma_mps: [1, 1, 0.5], altitude_m: 10,")
    assert load_mission_text(dryden).wind.gust.sigma_mps == (1, 1, 0.5)


def test_that_every_shipped_wind_builds_in_the_plant():
    from sitl_plant.wind import wind_from_config

    for name in list_missions():
        m = load_mission(name)
        wind = wind_from_config(m.wind_config(), np.random.default_rng(0))
        before = wind.velocity_ned_mps(0.0)
        assert np.allclose(before, 0.0, atol=0.51)      # calm (gusts aside) until the event


def test_that_the_gusty_headwind_gusts_between_half_and_one_and_a_half():
    from sitl_plant.wind import wind_from_config

    m = load_mission("thesis-gusty-headwind")
    wind = wind_from_config(m.wind_config(), np.random.default_rng(0))
    v = np.array([wind.velocity_ned_mps(t) for t in np.arange(4.0, 30.0, 0.01)])
    assert np.allclose(v[:, 1:], 0.0)
    assert v[:, 0].min() >= -1.5 - 1e-9 and v[:, 0].max() <= -0.5 + 1e-9
    assert v[:, 0].max() - v[:, 0].min() > 0.5     # it does gust


def test_that_load_mission_accepts_a_path(tmp_path):
    p = tmp_path / "mine.yaml"
    p.write_text(GOOD)
    assert load_mission(p) == load_mission_text(GOOD)
    bad = tmp_path / "bad.yaml"
    bad.write_text(_replace(GOOD, "speed_mps: 3.5", "speed_mps: 0"))
    with pytest.raises(MissionError) as info:
        load_mission(bad)
    assert str(info.value).startswith(f"{bad}:7: waypoints[0].speed_mps")


@pytest.mark.parametrize("name", CHAPTER_8 + APPENDIX_E)
def test_that_every_thesis_study_ships_and_loads(name):
    m = load_mission(name)
    assert m.name == name
    assert (MISSION_DIR / f"{name}.yaml").is_file()
    assert load_mission_text(dump_mission(m)) == m
    assert m.duration_s >= 1.3 * m.nominal_time_s()   # room to finish
    assert m.max_tilt_deg == 28


def test_that_every_shipped_mission_loads():
    names = list_missions()
    assert set(CHAPTER_8 + APPENDIX_E) <= set(names)
    for name in names:
        assert isinstance(load_mission(name), Mission)


def _steady_after_events(m: Mission) -> np.ndarray:
    w = m.wind_config()
    return np.array(w["events"][-1]["steady_ned_mps"] if w.get("events") else
                    w["steady_ned_mps"], float)


@pytest.mark.parametrize("name", CHAPTER_8)
def test_chapter_8_geometry_is_the_seeds(name):
    # seed 8.0: hover at (0, 0, 1), fly to (66.15, 0, 1) at 3.5 m/s, tolerance 0.25 m (8.5)
    m = load_mission(name)
    assert np.allclose(m.takeoff_ned_m, [0, 0, -1])
    assert len(m.waypoints) == 1
    wp = m.waypoints[0]
    assert np.allclose(wp.ned_m, [66.15, 0, -1]) and wp.speed_mps == 3.5
    assert wp.tolerance_m == 0.25
    # the wind arrives after ~2 s to reach 3.5 m/s and ~2 s of steady cruise
    for e in m.wind.events:
        assert e.at_s >= 4.0


@pytest.mark.parametrize(("name", "direction"), [
    ("thesis-constant-headwind", [-1, 0, 0]), ("thesis-constant-tailwind", [1, 0, 0]),
    ("thesis-constant-crosswind", [0, 1, 0]), ("thesis-gusty-headwind", [-1, 0, 0]),
    ("thesis-gusty-tailwind", [1, 0, 0]), ("thesis-gusty-crosswind", [0, 1, 0]),
])
def test_chapter_8_winds_blow_the_seeds_way(name, direction):
    m = load_mission(name)
    steady = _steady_after_events(m)
    assert np.allclose(steady / np.linalg.norm(steady), direction)
    g = m.wind.gust
    if name.startswith("thesis-constant"):
        assert np.linalg.norm(steady) == pytest.approx(1.5) and g is None
    else:
        # "variance of 0.5 m/s", "varying between 0.5 m/s and 1.5 m/s" (seed 8.2.2)
        assert g is not None and g.model == "gaussian" and g.sigma_mps == 0.5
        lo = np.linalg.norm(steady) - g.clip_sigma * g.sigma_mps
        hi = np.linalg.norm(steady) + g.clip_sigma * g.sigma_mps
        assert (lo, hi) == pytest.approx((0.5, 1.5))
        assert np.allclose(np.abs(g.axis_ned), np.abs(direction))


def test_no_wind_mission_has_no_wind():
    w = load_mission("thesis-no-wind").wind
    assert w.events == () and w.gust is None and not any(w.steady_ned_mps)


@pytest.mark.parametrize("name", APPENDIX_E)
def test_appendix_e_flies_15_mps_with_about_20_s_of_cruise(name):
    m = load_mission(name)
    (a, b, v), = m.legs()
    assert v == 15
    assert 18 <= np.linalg.norm(b - a) / v <= 26
    steady = _steady_after_events(m)
    assert np.linalg.norm(steady) == pytest.approx(0 if "no-wind" in name else 5)


def test_that_a_bad_mission_exits_2_through_the_cli_naming_field_and_line(tmp_path, capsys):
    from gcs.cli import main

    bad = tmp_path / "bad.yaml"
    bad.write_text(_replace(GOOD, "max_tilt_deg: 28", "max_tilt_deg: 95"))
    assert main(["fly", str(bad), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"gcs: error: {bad}:19: max_tilt_deg: ") and "\n" not in err
