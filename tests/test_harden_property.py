"""Issue 12 property test: the mission and config loaders take any input -- random bytes,
random YAML documents built from the schemas' own keys with hostile values (NaN, inf, huge
and 64-bit-overflowing numbers, deep nesting, aliases, duplicate keys, non-UTF-8) -- and either
load it or raise ``core.errors.BadInput`` (the CLI's exit 2), never anything else, and never
take more than a few seconds (hypothesis' deadline)."""

from __future__ import annotations

import math
import time

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from core.errors import BadInput
from gcs.ground.mission import load_mission
from gcs.studies.sweep import load_spec
from links.profiles import load_profile
from sitl_plant.params import load_vehicle

MISSION_KEYS = ["name", "duration_s", "start_ned_m", "takeoff_alt_m", "takeoff_speed_mps",
                "hover_settle_s", "yaw_deg", "waypoints", "wind", "link", "vehicle",
                "max_tilt_deg", "max_speed_mps", "ground_down_m", "ned_m", "speed_mps",
                "tolerance_m", "hold_s", "steady_ned_mps", "events", "gust", "at_s", "model",
                "sigma_mps", "period_s", "sample_rate_hz", "airspeed_mps", "seed", "axis_ned"]
SWEEP_KEYS = ["name", "missions", "controllers", "modes", "plants", "links", "latency_ms",
              "jitter_ms", "predict", "seeds", "loss", "mass_scale", "start", "stop", "num"]
LINK_KEYS = ["name", "uplink", "downlink", "latency_ms", "jitter_ms", "loss", "bandwidth_bps",
             "outages", "start_s", "duration_s", "mtu_bytes"]
VEHICLE_KEYS = ["name", "mass_kg", "arm_length_m", "inertia_xx_kg_m2", "inertia_yy_kg_m2",
                "inertia_zz_kg_m2", "propeller_radius_m", "figure_of_merit",
                "rotor_inertia_kg_m2", "motor_resistance_ohm", "max_motor_speed_rad_s"]

NUMBERS = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([1e308, -1e308, 1e-300, 0.0, -0.0, 1e-12, 1e12, 86400.0, 86401.0]),
    st.integers(min_value=-(2**70), max_value=2**70),
)
SCALARS = st.one_of(NUMBERS, st.booleans(), st.none(),
                    st.text(max_size=12), st.sampled_from(["short-hop", "gaussian", "dryden"]))


def documents(keys: list[str]):
    values = st.recursive(SCALARS, lambda inner: st.one_of(
        st.lists(inner, max_size=4),
        st.dictionaries(st.sampled_from(keys), inner, max_size=5)), max_leaves=25)
    return st.dictionaries(st.sampled_from(keys), values, max_size=len(keys))


def _render(doc: dict, trick: int) -> bytes:
    text = yaml.safe_dump(doc, allow_unicode=True, default_flow_style=None)
    if trick == 1:  # an alias
        text = "a: &a [1, 2]\nb: *a\n" + text
    elif trick == 2:  # a duplicate key
        text = text + (text.splitlines()[0] + "\n" if text.strip() else "")
    elif trick == 3:  # deep nesting
        text = text + "deep: " + "[" * 200 + "]" * 200 + "\n"
    elif trick == 4:  # not UTF-8
        return text.encode() + b"# \xff\xfe\n"
    return text.encode()


def _loads_or_bad_input(load, path) -> None:
    t0 = time.monotonic()
    try:
        load(path)
    except BadInput as exc:
        assert str(exc) and "\n" not in str(exc).strip()
    assert time.monotonic() - t0 < 5.0


SETTINGS = settings(max_examples=60, deadline=5000, database=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large,
                                           HealthCheck.function_scoped_fixture])


@SETTINGS
@given(doc=documents(MISSION_KEYS), trick=st.integers(0, 4))
def test_the_mission_loader_loads_or_refuses_any_document(tmp_path, doc, trick):
    p = tmp_path / "m.yaml"
    p.write_bytes(_render(doc, trick))
    _loads_or_bad_input(load_mission, p)


@SETTINGS
@given(doc=documents(SWEEP_KEYS), trick=st.integers(0, 4))
def test_the_sweep_loader_loads_or_refuses_any_document(tmp_path, doc, trick):
    p = tmp_path / "s.yaml"
    p.write_bytes(_render(doc, trick))
    _loads_or_bad_input(load_spec, p)


@SETTINGS
@given(doc=documents(LINK_KEYS), trick=st.integers(0, 4))
def test_the_link_profile_loader_loads_or_refuses_any_document(tmp_path, doc, trick):
    p = tmp_path / "l.yaml"
    p.write_bytes(_render(doc, trick))
    _loads_or_bad_input(load_profile, p)


@SETTINGS
@given(doc=documents(VEHICLE_KEYS), trick=st.integers(0, 4))
def test_the_vehicle_loader_loads_or_refuses_any_document(tmp_path, doc, trick):
    p = tmp_path / "v.yaml"
    p.write_bytes(_render(doc, trick))
    _loads_or_bad_input(load_vehicle, p)


@settings(max_examples=100, deadline=5000, database=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(blob=st.binary(max_size=600))
def test_the_loaders_load_or_refuse_any_bytes(tmp_path, blob):
    p = tmp_path / "x.yaml"
    p.write_bytes(blob)
    for load in (load_mission, load_spec, load_profile, load_vehicle):
        _loads_or_bad_input(load, p)


def test_a_loaded_mission_is_finite_and_bounded(tmp_path):
    """The reference case: the shipped mission loads, every number finite."""
    m = load_mission("thesis-gusty-crosswind")
    assert math.isfinite(m.duration_s) and m.duration_s <= 86400
