"""core: config errors name file:line: field, the vehicle file carries Table 4-1, every domain's
bad-input error is a BadInput, and the run-time controllers import no simulator code."""

from __future__ import annotations

import csv
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from core.config import ConfigError, load_model
from core.errors import BAD_INPUT_ERRORS, BadInput
from core.vehicle import DEFAULT_VEHICLE, VehicleFileError, VehicleParams, load_vehicle

REPO_ROOT = Path(__file__).resolve().parent.parent

TABLE_4_1 = {
    "m": "mass_kg", "l": "arm_length_m", "Ixx": "inertia_xx_kg_m2",
    "Iyy": "inertia_yy_kg_m2", "Izz": "inertia_zz_kg_m2", "Rp": "propeller_radius_m",
    "f": "figure_of_merit", "Jr": "rotor_inertia_kg_m2", "R": "motor_resistance_ohm",
    "ke": "motor_speed_constant_v_s_per_rad", "kq": "motor_torque_constant_n_m_per_a",
    "eta": "motor_efficiency", "kt": "thrust_torque_constant_n_s2", "g": "gravity_mps2",
    "D": "rotor_drag_coefficient_n_m_s2", "rho": "air_density_kg_m3",
}


def _line_of(text: str, needle: str) -> int:
    """1-based line of the first line containing ``needle`` (the test's own reading)."""
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


# ---- the vehicle ------------------------------------------------------------------------------
def test_that_the_vehicle_file_loads_to_table_4_1():
    rows = list(csv.DictReader((REPO_ROOT / "data" / "table_4_1_parameters.csv").open()))
    assert {r["symbol"] for r in rows} == set(TABLE_4_1)
    p = load_vehicle()
    for r in rows:
        assert getattr(p, TABLE_4_1[r["symbol"]]) == float(r["value"]), r["symbol"]


def test_that_the_vehicle_file_schema_has_every_field_of_the_params():
    from core.vehicle import VehicleFile

    fields = {f.name for f in dataclasses.fields(VehicleParams)}
    assert set(VehicleFile.model_fields) == fields - {"extra", "has_motor_lag", "yaw_sign"}


def test_that_vehicle_params_round_trip_through_a_file(tmp_path: Path):
    p = load_vehicle().replace(mass_kg=0.7, motor_thrust_factor=(1.0, 0.9, 1.0, 1.0))
    data = {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(p).items()
            if k not in ("extra", "has_motor_lag", "yaw_sign")}
    f = tmp_path / "v.yaml"
    f.write_text(yaml.safe_dump(data))
    assert load_vehicle(f) == p


def test_that_the_plant_decides_motor_lag_and_yaw_sign():
    from sitl_plant.plant import make_model

    p = load_vehicle()
    assert p.has_motor_lag and p.yaw_sign == 1.0  # a real vehicle's
    thesis = p.for_plant(make_model("thesis"))
    assert not thesis.has_motor_lag and thesis.yaw_sign == -1.0
    full = p.for_plant(make_model("full"))
    assert full.has_motor_lag and full.yaw_sign == 1.0
    assert thesis.replace(has_motor_lag=True, yaw_sign=1.0) == p


@pytest.mark.parametrize(("needle", "replacement", "field", "why"), [
    ("mass_kg: 0.65", "mass_kg: -0.65", "mass_kg", "greater than 0"),
    ("mass_kg: 0.65", "mass_kg: heavy", "mass_kg", "valid number"),
    ("axial_inflow: true", "axial_inflow: 1", "axial_inflow", "valid boolean"),
    ("thrust_law: seed-static", "thrust_law: magic", "thrust_law", "seed-static"),
    ("rotor_spin_ccw: [true, false, true, false]", "rotor_spin_ccw: [true, false]",
     "rotor_spin_ccw", "too few values"),
    ("mass_kg: 0.65", "mass_kg: 0.65\nwingspan_m: 2", "wingspan_m", "unknown field"),
])
def test_that_a_bad_vehicle_file_names_file_line_and_field(tmp_path, needle, replacement,
                                                           field, why):
    text = DEFAULT_VEHICLE.read_text().replace(needle, replacement)
    f = tmp_path / "v.yaml"
    f.write_text(text)
    with pytest.raises(VehicleFileError) as info:
        load_vehicle(f)
    err = info.value
    line = _line_of(text, replacement.splitlines()[-1])
    assert str(err).startswith(f"{f}:{line}: {field}: ")
    assert why in str(err)
    assert "\n" not in str(err)
    assert (err.field, err.line, err.source) == (field, line, str(f))


def test_that_a_missing_field_and_broken_yaml_are_named(tmp_path):
    text = "\n".join(x for x in DEFAULT_VEHICLE.read_text().splitlines()
                     if not x.startswith("mass_kg"))
    f = tmp_path / "v.yaml"
    f.write_text(text)
    with pytest.raises(VehicleFileError, match=r"mass_kg: required field missing"):
        load_vehicle(f)
    f.write_text("name: x\nmass_kg: [1,\n")
    with pytest.raises(VehicleFileError, match=rf"^{f}:3: invalid YAML"):
        load_vehicle(f)
    with pytest.raises(VehicleFileError, match="vehicle file not found"):
        load_vehicle(tmp_path / "nope.yaml")


def test_that_x_prefixed_keys_are_kept_aside(tmp_path):
    f = tmp_path / "v.yaml"
    f.write_text(DEFAULT_VEHICLE.read_text() + "\nx_note: hello\n")
    p = load_vehicle(f)
    assert p.extra == {"x_note": "hello"}
    assert p == load_vehicle()


# ---- the controllers' files -------------------------------------------------------------------
def test_that_a_bad_pid_gain_names_its_line(tmp_path):
    from fnn.pid import DEFAULT_PID_CONFIG, PidConfigError, load_pid_config

    text = DEFAULT_PID_CONFIG.read_text()
    text = text.replace("    kp_yaw_1_s: 10.0", "    kp_yaw_1_s: 0.0", 1)
    f = tmp_path / "pid.yaml"
    f.write_text(text)
    with pytest.raises(PidConfigError) as info:
        load_pid_config(f)
    line = _line_of(text, "kp_yaw_1_s: 0.0")
    assert str(info.value) == (f"{f}:{line}: onboard.rate.kp_yaw_1_s: "
                               "Input should be greater than 0")


def test_that_a_bad_fnn_loop_names_its_line(tmp_path):
    from fnn.hierarchy import DEFAULT_CONFIG, HierarchyConfigError, load_config

    text = DEFAULT_CONFIG.read_text().replace("  down:     {kp: 1.2,", "  down:     {kp: -1.2,")
    f = tmp_path / "c.yaml"
    f.write_text(text)
    with pytest.raises(HierarchyConfigError) as info:
        load_config(f)
    assert str(info.value).startswith(f"{f}:{_line_of(text, 'kp: -1.2')}: loops.down.kp: ")


def test_that_the_fnn_config_reads_as_before():
    """The pydantic reader gives the values of the file (checked against a plain YAML read)."""
    from fnn.hierarchy import DEFAULT_CONFIG, load_config

    raw = yaml.safe_load(DEFAULT_CONFIG.read_text())
    cfg = load_config()
    assert cfg.rate_hz == raw["rate_hz"] and cfg.max_tilt_deg == raw["max_tilt_deg"]
    for name, spec in raw["loops"].items():
        assert vars(cfg.loops[name]) == spec
    for name, spec in raw["onboard"]["loops"].items():
        assert vars(cfg.onboard_loops[name]) == spec
    assert cfg.onboard_motor_tau_c_s == raw["onboard"]["motor_tau_c_s"]
    assert cfg.adaptation == raw["adaptation"]


def test_that_a_bad_link_profile_names_its_line(tmp_path):
    from links.errors import LinkProfileError
    from links.profiles import load_profile

    f = tmp_path / "p.yaml"
    f.write_text("name: p\nboth:\n  latency_ms: 5\n  loss: 1.5\n")
    with pytest.raises(LinkProfileError) as info:
        load_profile(f)
    assert str(info.value) == f"{f}:4: both.loss: Input should be less than or equal to 1"
    # a direction inherits both's fields; a check across them names the direction's field
    f.write_text("name: p\nboth:\n  reorder: 0.1\nuplink:\n  reorder_delay_ms: 5\n")
    with pytest.raises(LinkProfileError, match=rf"^{f}:2: both.reorder_delay_ms: must be > 0"):
        load_profile(f)


def test_that_a_bad_rule_table_cell_names_its_line(tmp_path):
    from fnn.rules import DEFAULT_TABLE, RuleTableError, load_rule_table

    text = DEFAULT_TABLE.read_text().replace("  SN: [ VB,   B,   S,", "  SN: [ VB,   B,   HUGE,")
    f = tmp_path / "t.yaml"
    f.write_text(text)
    with pytest.raises(RuleTableError) as info:
        load_rule_table(f)
    line = _line_of(text, "HUGE")
    assert str(info.value) == (f"{f}:{line}: table.SN[2]: column 'SN': unknown output term "
                               "'HUGE'")


def test_that_load_model_works_on_any_pydantic_model(tmp_path):
    from pydantic import BaseModel

    class Thing(BaseModel):
        size_m: float

    f = tmp_path / "t.yaml"
    f.write_text("# comment\nsize_m: big\n")
    with pytest.raises(ConfigError, match=rf"^{f}:2: size_m: "):
        load_model(f, Thing)
    f.write_text("- 1\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_model(f, Thing)


# ---- errors -----------------------------------------------------------------------------------
def test_that_every_domains_bad_input_error_is_bad_input():
    from fnn.flight import WeightsFileError
    from fnn.hierarchy import HierarchyConfigError
    from fnn.memberships import MembershipError
    from fnn.pid import PidConfigError
    from fnn.rules import RuleTableError
    from gcs.errors import BAD_INPUT_ERRORS as GCS_BAD_INPUT
    from gcs.errors import BadInputError
    from gcs.ground.mission import MissionError
    from links.errors import LinkConfigError, LinkProfileError, TlogFormatError
    from links.zenoh_session import ZenohConfigError
    from sitl_plant.errors import PlantConfigError

    assert GCS_BAD_INPUT == BAD_INPUT_ERRORS == (BadInput,)
    for cls in (WeightsFileError, HierarchyConfigError, MembershipError, PidConfigError,
                RuleTableError, BadInputError, MissionError, LinkConfigError, LinkProfileError,
                TlogFormatError, ZenohConfigError, PlantConfigError, VehicleFileError):
        assert issubclass(cls, BadInput), cls
        assert issubclass(cls, ValueError), cls


# ---- layers -----------------------------------------------------------------------------------
def test_that_the_run_time_controllers_import_no_simulator_code():
    code = (
        "import sys, json\n"
        "import fnn.flight, fnn.pid, fnn.hierarchy, fnn.mixer, fnn.adaptation\n"
        "import fnn.memberships, fnn.rules, fnn.fuzzy_infer, fnn.export, fnn.loops\n"
        "print(json.dumps(sorted(m for m in sys.modules\n"
        "                        if m.split('.')[0] in ('sitl_plant', 'gcs', 'links', 'torch'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO_ROOT)
    assert json.loads(out.stdout) == []


def test_that_core_imports_nothing_of_the_project():
    code = (
        "import sys, json, pkgutil, importlib, core\n"
        "for m in pkgutil.iter_modules(core.__path__):\n"
        "    importlib.import_module('core.' + m.name)\n"
        "print(json.dumps(sorted(m for m in sys.modules\n"
        "                        if m.split('.')[0] in ('sitl_plant', 'gcs', 'links', 'fnn'))))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=REPO_ROOT)
    assert json.loads(out.stdout) == []


def test_that_vehicle_params_are_frozen():
    p = load_vehicle()
    with pytest.raises(AttributeError):
        p.mass_kg = 1.0  # type: ignore[misc]
    assert isinstance(p, VehicleParams)
