"""The plant against the seed's own numbers (chapters 3, 4 and 6) and physics sanity."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from core.rotations import euler_to_quat
from sitl_plant.full import FullModel
from sitl_plant.integrate import rk4_step
from sitl_plant.openloop import run_open_loop
from sitl_plant.plant import Plant, make_model
from sitl_plant.thesis import ThesisModel

REPO_ROOT = Path(__file__).resolve().parent.parent

ROLL_VOLTS = (4.52, 4.5198, 4.52, 4.5202)
PITCH_VOLTS = (4.5199, 4.52, 4.5201, 4.52)
YAW_VOLTS = (4.525, 4.515, 4.525, 4.515)


def _accel_at_rest(model, params, volts):
    """Translational and angular acceleration at the origin, motors at their steady speed."""
    v = np.asarray(volts, dtype=float)
    x = model.initial_state(params, position_ned_m=(0, 0, -1.0),
                            motor_speed_rad_s=params.steady_speed_rad_s(v))
    xdot = model.derivative(0.0, x, v, params)
    lay = model.layout
    vel_name, rate_name = lay.names[1], lay.names[3]
    return xdot[lay[vel_name]], xdot[lay[rate_name]], xdot[lay["motor_speed_rad_s"]]


@pytest.mark.parametrize("model", [ThesisModel(), FullModel()], ids=["thesis", "full"])
def test_that_four_motors_at_4_4824_volts_hold_the_vehicle_still(model, params):
    acc, ang, wdot = _accel_at_rest(model, params, [4.4824] * 4)
    assert np.linalg.norm(acc) < 1e-3
    assert np.linalg.norm(ang) < 1e-9
    assert np.abs(wdot).max() < 1e-9


def test_that_the_steady_motor_speed_at_4_48_volts_is_226_94(params):
    # Section 4.2.1.2, equation 4-12
    assert float(params.steady_speed_rad_s(4.48)) == pytest.approx(226.94, abs=0.1)
    # and the motor dynamics (3-65) settle there from rest
    model = ThesisModel()
    x = model.initial_state(params)
    plant = Plant(model, params, x)
    plant.step(np.full(4, 4.48), None, 3000)
    np.testing.assert_allclose(plant.truth().motor_speed_rad_s, 226.94, atol=0.1)


def test_the_roll_experiment_of_figure_4_15(params):
    r = run_open_loop("thesis", ROLL_VOLTS, 4.0, params)
    assert r.euler_deg[0] == pytest.approx(-3.33, abs=0.02)
    assert r.position_ned_m[1] == pytest.approx(-0.77, abs=0.01)  # 0.77 m toward the west
    assert abs(r.position_ned_m[0]) < 1e-6


def test_the_pitch_experiment_of_figure_4_20(params):
    r = run_open_loop("thesis", PITCH_VOLTS, 4.0, params)
    # the seed's theta = +1.67 deg is nose down: pitch_frd = -1.67 deg, moving north
    assert r.euler_deg[1] == pytest.approx(-1.67, abs=0.02)
    assert r.position_ned_m[0] == pytest.approx(0.39, abs=0.01)


def test_the_yaw_experiment_of_figure_4_25(params):
    r = run_open_loop("thesis", YAW_VOLTS, 4.0, params)
    # faster 1-3 pair: psi grows (counter-clockwise about the seed's z up), yaw_ned = -psi
    assert r.euler_deg[2] < 0
    assert abs(r.euler_deg[2]) == pytest.approx(6.72, abs=0.5)


def test_that_the_full_model_yaws_by_the_rotors_reaction_torque(params):
    """1 and 3 turn counter-clockwise seen from above: their reaction turns the body clockwise,
    the mirror of the seed's (3-82) sign, with the same magnitude."""
    thesis = run_open_loop("thesis", YAW_VOLTS, 4.0, params)
    full = run_open_loop("full", YAW_VOLTS, 4.0, params)
    assert full.euler_deg[2] > 0
    assert full.euler_deg[2] == pytest.approx(-thesis.euler_deg[2], rel=0.02)


def test_table_6_1_simulink_column(params):
    rows = list(csv.DictReader((REPO_ROOT / "data" / "table_6_1_vertical_thrust.csv").open()))
    assert len(rows) == 10
    for row in rows:
        omega = float(row["motor_speed_rad_s"])
        v = params.steady_voltage_v(omega)
        net = 4 * params.thrust_per_volt2_n * v * v - params.weight_n
        assert net == pytest.approx(float(row["thrust_simulink_N"]), abs=0.05), omega


def test_that_the_full_model_thrust_curve_is_table_6_1(params):
    """The full model's thrust comes from rotor speed: check its vertical force directly."""
    model = FullModel()
    p = params.replace(axial_inflow=False)
    for omega in (226.9, 252.4, 306.3):
        x = model.initial_state(p, position_ned_m=(0, 0, -5.0), motor_speed_rad_s=[omega] * 4)
        v = np.full(4, float(p.steady_voltage_v(omega)))
        a_down = model.derivative(0.0, x, v, p)[model.layout["velocity_ned_mps"]][2]
        net_up = -a_down * p.mass_kg
        vv = p.steady_voltage_v(omega)
        assert net_up == pytest.approx(4 * p.thrust_per_volt2_n * vv * vv - p.weight_n, abs=1e-9)


def _full_hover_voltage(params):
    model = FullModel()

    def net(v):
        acc, _, _ = _accel_at_rest(model, params, [v] * 4)
        return acc[2]

    return brentq(net, 3.0, 6.0, xtol=1e-10)


def test_that_the_full_model_agrees_with_the_thesis_model(params):
    assert _full_hover_voltage(params) == pytest.approx(params.hover_voltage_v, rel=0.05)
    for volts, axis in ((ROLL_VOLTS, 0), (PITCH_VOLTS, 1)):
        t = run_open_loop("thesis", volts, 4.0, params).euler_deg[axis]
        f = run_open_loop("full", volts, 4.0, params).euler_deg[axis]
        assert f == pytest.approx(t, rel=0.05)


def test_that_kf_omega2_roughly_halves_the_differential_thrust_gain(params):
    """The documented option: dF/dOmega of k_F Omega^2 vs the seed's curve, at hover."""
    from sitl_plant.full import rotor_thrust_n

    w = params.hover_speed_rad_s
    h = 1e-3
    seed = (rotor_thrust_n(np.array([w + h]), params) - rotor_thrust_n(np.array([w - h]), params))
    kf = params.replace(thrust_law="kf-omega2")
    simple = rotor_thrust_n(np.array([w + h]), kf) - rotor_thrust_n(np.array([w - h]), kf)
    assert np.all((simple / seed > 0.4) & (simple / seed < 0.6))


def test_that_a_15_mps_cruise_needs_23_degrees_of_pitch(params):
    """Appendix E calibration of C_D A: at 15 m/s with 23 deg nose-down the forces balance."""
    model = FullModel()
    pitch = -math.radians(23.0)
    q = euler_to_quat(np.array([0.0, pitch, 0.0]))

    def state(omega):
        x = model.initial_state(params, position_ned_m=(0, 0, -10.0),
                                velocity_ned_mps=(15.0, 0, 0), motor_speed_rad_s=[omega] * 4)
        x[model.layout["quaternion"]] = q
        return x

    def acc(omega):
        v = np.full(4, float(params.steady_voltage_v(omega)))
        return model.derivative(0.0, state(omega), v, params)[model.layout["velocity_ned_mps"]]

    omega = brentq(lambda w: acc(w)[2], 150.0, 380.0, xtol=1e-10)
    a = acc(omega)
    assert abs(a[0]) < 0.02  # drag balances the thrust's forward component
    assert abs(a[2]) < 1e-9


def test_that_with_motors_off_the_full_model_falls_at_g_until_the_ground(params):
    model = FullModel()
    x = model.initial_state(params, position_ned_m=(0, 0, -20.0))
    p = params
    x1 = rk4_step(model, 0.0, x, np.zeros(4), 1e-3, p)
    a0 = (x1[model.layout["velocity_ned_mps"]][2]) / 1e-3
    assert a0 == pytest.approx(p.gravity_mps2, rel=1e-3)
    plant = Plant(model, p, x)
    plant.step(np.zeros(4), None, 3000)  # 3 s: it hits the ground after ~2 s
    tr = plant.truth()
    assert tr.position_ned_m[2] == pytest.approx(0.0, abs=1e-9)
    assert abs(tr.velocity_ned_mps[2]) < 0.05  # resting, not sinking
    plant.step(np.zeros(4), None, 1000)
    assert plant.truth().position_ned_m[2] == pytest.approx(0.0, abs=1e-9)


def test_that_drag_gives_a_finite_terminal_velocity(params):
    model = FullModel()
    x = model.initial_state(params, position_ned_m=(0, 0, -1e6))
    plant = Plant(model, params, x)
    plant.step(np.zeros(4), None, 60_000)
    rho_a = params.air_density_kg_m3 * params.drag_area_vertical_m2
    v_term = math.sqrt(2 * params.weight_n / rho_a)
    assert plant.truth().velocity_ned_mps[2] == pytest.approx(v_term, rel=1e-3)


def test_that_a_downward_wind_lowers_the_full_models_thrust(params):
    model = FullModel()
    acc_still, _, _ = _accel_at_rest(model, params, [4.4824] * 4)
    v = np.full(4, 4.4824)
    x = model.initial_state(params, position_ned_m=(0, 0, -1.0),
                            motor_speed_rad_s=params.steady_speed_rad_s(v))
    down_wind = model.derivative(0.0, x, v, params, np.array([0.0, 0.0, 1.0]))
    a = down_wind[model.layout["velocity_ned_mps"]][2]
    # the wind's drag pushes down too; remove it to isolate the thrust loss
    drag = 0.5 * params.air_density_kg_m3 * params.drag_area_vertical_m2 / params.mass_kg
    assert a - drag > acc_still[2] + 0.1


@pytest.mark.parametrize("name", ["thesis", "full"])
def test_that_batched_and_single_stepping_agree(name, params):
    rng = np.random.default_rng(3)
    model = make_model(name)
    n = 16
    volts = params.hover_voltage_v + rng.uniform(-0.05, 0.05, (n, 4))
    wind = rng.uniform(-3, 3, (n, 3))
    xs = []
    for i in range(n):
        e = rng.uniform(-0.3, 0.3, 3)
        xs.append(model.initial_state(params, position_ned_m=(0, 0, -2.0), euler_rad=e,
                                      motor_speed_rad_s=params.steady_speed_rad_s(volts[i])))
    batch = Plant(model, params, np.array(xs))
    batch.step(volts, wind, 200)
    for i in range(n):
        single = Plant(model, params, xs[i])
        single.step(volts[i], wind[i], 200)
        np.testing.assert_allclose(batch.x[i], single.x, atol=1e-9, rtol=0)
        # and the compiled step equals the numpy reference integrator
        ref = xs[i]
        for _ in range(200):
            ref = rk4_step(model, 0.0, ref, volts[i], 1e-3, params, wind[i])
        np.testing.assert_allclose(single.x, ref, atol=1e-9, rtol=0)
