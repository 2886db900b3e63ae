"""Chapter 6.2: the 2-30-1 log-sigmoid compensation network on Table 6-1, and its use at any
rotor speed."""

import csv
import subprocess
import sys

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from core.vehicle import load_vehicle
from fnn.compensation import (
    DEFAULT_WEIGHTS,
    SEED_MAX_AVERAGE_ERROR_AFTER_N,
    TABLE_6_1,
    CompensationError,
    ThrustCompensator,
    comparison,
    compensated_net_force_n,
    compensated_thrust_n,
    default_compensator,
    load_table_6_1,
    train_compensation,
)

TABLE = load_table_6_1()
PARAMS = load_vehicle()


def read_rows():
    with open(TABLE_6_1, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def fresh():
    return train_compensation(TABLE.inputs, TABLE.experiment_n, seed=0)


def test_that_the_before_errors_are_the_tables_error_columns():
    rows = read_rows()
    got = comparison(TABLE, default_compensator().net, None)["before"]
    assert got["simulink"]["mean_abs_n"] == pytest.approx(
        sum(abs(r["error_simulink_N"]) for r in rows) / len(rows), abs=1e-12)
    assert got["cfd"]["mean_abs_n"] == pytest.approx(
        sum(abs(r["error_cfd_N"]) for r in rows) / len(rows), abs=1e-12)
    assert got["simulink"]["max_abs_n"] == pytest.approx(0.4630, abs=1e-9)  # the 286.0 row


def test_that_training_reproduces_the_committed_weights(fresh):
    committed = default_compensator().net
    np.testing.assert_allclose(fresh(TABLE.inputs), committed(TABLE.inputs), atol=1e-6)
    grid = np.column_stack([np.linspace(-0.1, 14, 50), np.linspace(0, 13.3, 50)])
    np.testing.assert_allclose(fresh(grid), committed(grid), atol=1e-6)


def test_that_compensation_beats_the_seeds_after_figure_on_its_training_rows(fresh):
    e = np.abs(fresh(TABLE.inputs) - TABLE.experiment_n)
    before = np.abs(TABLE.experiment_n - TABLE.simulink_n).mean()
    assert e.mean() < SEED_MAX_AVERAGE_ERROR_AFTER_N
    assert e.mean() < 0.1 * before


def test_that_a_held_out_row_is_predicted_worse_than_a_trained_one(fresh):
    # leave-one-out at two interior rows: an honest error is far larger than the fit's
    for k in (4, 7):
        keep = np.arange(10) != k
        net = train_compensation(TABLE.inputs[keep], TABLE.experiment_n[keep], seed=0)
        loo = abs(float(net(TABLE.inputs[k])) - TABLE.experiment_n[k])
        fit = abs(float(fresh(TABLE.inputs[k])) - TABLE.experiment_n[k])
        assert loo > fit


def test_that_the_network_has_the_seeds_2_30_1_shape():
    net = default_compensator().net
    assert net.w1.shape == (30, 2) and net.b1.shape == (30,) and net.w2.shape == (30,)


def test_that_the_simulink_input_is_the_models_static_curve():
    comp = default_compensator()
    w = TABLE.omega_rad_s
    independent = 4 * PARAMS.thrust_per_volt2_n * PARAMS.steady_voltage_v(w) ** 2 - PARAMS.weight_n
    np.testing.assert_allclose(comp.simulink_net_force_n(w), independent, atol=1e-12)
    # and that curve is the seed's Simulink column to within the table's rounding of constants
    np.testing.assert_allclose(independent, TABLE.simulink_n, atol=0.05)


def test_that_the_cfd_input_is_scipys_pchip_of_the_ten_points():
    comp = default_compensator()
    w = np.linspace(TABLE.omega_rad_s[0], TABLE.omega_rad_s[-1], 777)
    ref = PchipInterpolator(TABLE.omega_rad_s, TABLE.cfd_n)(w)
    np.testing.assert_allclose(comp.cfd_net_force_n(w), ref, atol=1e-10)


def test_that_compensated_force_is_continuous_and_falls_back_outside_the_table():
    comp = default_compensator()
    lo, hi = comp.speed_range_rad_s
    for edge, step in ((lo, -1e-6), (hi, 1e-6)):
        assert comp.net_vertical_force_n(edge + step) == pytest.approx(
            comp.net_vertical_force_n(edge), abs=1e-4)
    # outside: the model curve shifted by the edge correction
    edge_offset = comp.net_vertical_force_n(hi) - comp.simulink_net_force_n(hi)
    for w in (320.0, 380.0):
        assert comp.net_vertical_force_n(w) == pytest.approx(
            comp.simulink_net_force_n(w) + edge_offset, abs=1e-12)
    f = comp.net_vertical_force_n(np.linspace(150.0, 380.0, 2000))
    assert np.all(np.diff(f) > 0)


def test_that_per_rotor_thrust_balances_the_weight_near_the_tables_zero_row():
    # the experiment's net force is 0 at 226.9 rad/s: each rotor then carries a quarter weight
    assert float(compensated_net_force_n(226.9)) == pytest.approx(0.0, abs=0.02)
    assert float(compensated_thrust_n(226.9)) == pytest.approx(PARAMS.weight_n / 4, abs=0.005)
    w = np.array([230.0, 250.0, 300.0])
    np.testing.assert_allclose(
        compensated_thrust_n(w), (compensated_net_force_n(w) + PARAMS.weight_n) / 4, atol=1e-12)


def test_that_run_time_compensation_needs_neither_torch_nor_scipy_optimize():
    code = ("import sys; from fnn.compensation import compensated_thrust_n; "
            "compensated_thrust_n([230.0, 300.0]); "
            "print('torch' in sys.modules, 'scipy.optimize' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_that_bad_files_are_clear_errors(tmp_path):
    with pytest.raises(CompensationError, match="not found"):
        ThrustCompensator.load(tmp_path / "x.npz")
    bad = tmp_path / "t.csv"
    text = TABLE_6_1.read_text().replace("0.3063,0.2205,-0.0163", "0.3063,0.2205,-0.5")
    bad.write_text(text)
    with pytest.raises(CompensationError, match="error_simulink_N"):
        load_table_6_1(bad)
    assert DEFAULT_WEIGHTS.is_file()
