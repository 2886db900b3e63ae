"""Vehicle parameters: the config carries Table 4-1, validation names the field."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from sitl_plant.errors import PlantConfigError
from sitl_plant.params import load_vehicle, params_from_dict

REPO_ROOT = Path(__file__).resolve().parent.parent

TABLE_4_1 = {
    "m": "mass_kg",
    "l": "arm_length_m",
    "Ixx": "inertia_xx_kg_m2",
    "Iyy": "inertia_yy_kg_m2",
    "Izz": "inertia_zz_kg_m2",
    "Rp": "propeller_radius_m",
    "f": "figure_of_merit",
    "Jr": "rotor_inertia_kg_m2",
    "R": "motor_resistance_ohm",
    "ke": "motor_speed_constant_v_s_per_rad",
    "kq": "motor_torque_constant_n_m_per_a",
    "eta": "motor_efficiency",
    "kt": "thrust_torque_constant_n_s2",
    "g": "gravity_mps2",
    "D": "rotor_drag_coefficient_n_m_s2",
    "rho": "air_density_kg_m3",
}


def test_that_the_vehicle_config_carries_table_4_1(params):
    rows = list(csv.DictReader((REPO_ROOT / "data" / "table_4_1_parameters.csv").open()))
    assert {r["symbol"] for r in rows} == set(TABLE_4_1)
    for r in rows:
        assert getattr(params, TABLE_4_1[r["symbol"]]) == pytest.approx(float(r["value"]))


def test_that_the_derived_constants_match_the_seed_calculation(params):
    # Section 4.2.1.2: 2 rho A / m (f eta kt/kq)^2 = 0.27219 * 0.44842 = 0.12206
    assert params.thrust_per_volt2_n / params.mass_kg == pytest.approx(0.12206, rel=2e-4)
    assert params.motor_quad_v_s2 == pytest.approx(0.0000804, rel=1e-3)
    assert params.hover_voltage_v == pytest.approx(4.4824, abs=1e-4)


def _base():
    import yaml

    return yaml.safe_load((REPO_ROOT / "configs" / "vehicles" / "poyi2014.yaml").read_text())


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"mass_kg": -1}, "mass_kg"),
        ({"mass_kg": "heavy"}, "mass_kg"),
        ({"rotor_spin_ccw": [True, False]}, "rotor_spin_ccw"),
        ({"thrust_law": "magic"}, "thrust_law"),
        ({"wingspan_m": 2.0}, "wingspan_m"),
    ],
)
def test_that_a_bad_field_is_named(change, field):
    data = _base() | change
    with pytest.raises(PlantConfigError) as err:
        params_from_dict(data)
    assert err.value.field == field
    assert field in str(err.value)


def test_that_a_missing_field_is_named():
    data = _base()
    del data["mass_kg"]
    with pytest.raises(PlantConfigError, match="mass_kg"):
        params_from_dict(data)


def test_that_a_missing_file_is_a_config_error(tmp_path: Path):
    with pytest.raises(PlantConfigError, match="not found"):
        load_vehicle(tmp_path / "nope.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("mass_kg: [1,\n")
    with pytest.raises(PlantConfigError, match="YAML"):
        load_vehicle(bad)
