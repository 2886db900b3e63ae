"""The mixer of (7-2) in thrust space, checked against the seed's hover voltage and the plant."""

from __future__ import annotations

import numpy as np
import pytest

from core.vehicle import load_vehicle
from fnn.mixer import (
    Mixer,
    MotorLead,
    max_collective_thrust_n,
    thrust_newtons_from_norm,
    thrust_norm_from_newtons,
)
from sitl_plant.full import rotor_thrust_n
from sitl_plant.plant import Plant, make_model

PARAMS = load_vehicle()


def test_that_zero_torque_at_the_weight_gives_the_seeds_hover_voltage():
    volts = Mixer(PARAMS).volts(PARAMS.weight_n, np.zeros(3))
    # the seed's eq. 4-10: 4.4824 V on every motor
    np.testing.assert_allclose(volts, 4.4824, atol=5e-5)


def test_that_volts_to_wrench_to_volts_round_trips():
    rng = np.random.default_rng(7)
    mixer = Mixer(PARAMS)
    for _ in range(200):
        volts = rng.uniform(1.0, 11.0, size=4)
        thrust, torque = mixer.inverse(volts)
        np.testing.assert_allclose(mixer.volts(thrust, torque), volts, rtol=1e-9, atol=1e-9)


def _steady_torques_of_full_model(volts):
    """FRD torques the full model produces with its rotors at the volts' steady speeds."""
    model = make_model("full")
    omega = PARAMS.steady_speed_rad_s(volts)
    x = model.initial_state(PARAMS, position_ned_m=(0, 0, -10.0), motor_speed_rad_s=omega)
    params = PARAMS.replace(axial_inflow=False)
    xdot = model.derivative(0.0, x, np.asarray(volts), params)
    inertia = np.array([PARAMS.inertia_xx_kg_m2, PARAMS.inertia_yy_kg_m2, PARAMS.inertia_zz_kg_m2])
    thrust = float(rotor_thrust_n(omega, params).sum())
    return thrust, xdot[model.layout["rates_frd_rad_s"]] * inertia


def test_that_the_inverse_agrees_with_the_full_models_forces_and_torques():
    mixer = Mixer.for_model(make_model("full"), PARAMS)
    hover = PARAMS.hover_voltage_v
    for dv in ([0.3, 0.0, -0.3, 0.0], [0.0, 0.2, 0.0, -0.2], [0.2, 0.1, -0.15, 0.05]):
        volts = hover + np.array(dv)
        thrust_ref, torque_ref = _steady_torques_of_full_model(volts)
        thrust, torque = mixer.inverse(volts)
        assert thrust == pytest.approx(thrust_ref, rel=1e-9)
        np.testing.assert_allclose(torque[:2], torque_ref[:2], rtol=1e-9, atol=1e-12)
    # yaw: c_y is D Omega^2 linearised at hover through the thrust curve, exact to first order
    for dv in (0.02, 0.1, -0.2):
        volts = hover + dv * np.array([1.0, -1.0, 1.0, -1.0])
        _, torque_ref = _steady_torques_of_full_model(volts)
        _, torque = mixer.inverse(volts)
        assert torque[2] == pytest.approx(torque_ref[2], rel=0.02 + 0.05 * abs(dv))
        np.testing.assert_allclose(torque[:2], 0.0, atol=1e-15)


@pytest.mark.parametrize("model_name", ["full", "thesis"])
@pytest.mark.parametrize(
    "axis, name", [(0, "rolls right"), (1, "pitches nose up"), (2, "yaws nose right")]
)
def test_that_a_positive_torque_demand_turns_the_plant_the_positive_frd_way(model_name, axis, name):
    model = make_model(model_name)
    mixer = Mixer.for_model(model, PARAMS)
    hover_speed = [PARAMS.hover_speed_rad_s] * 4
    x = model.initial_state(PARAMS, position_ned_m=(0, 0, -5.0), motor_speed_rad_s=hover_speed)
    plant = Plant(model, PARAMS, x, 1e-3)
    torque = np.zeros(3)
    torque[axis] = 0.01
    plant.step(mixer.volts(PARAMS.weight_n, torque), None, 300)
    euler = plant.truth().euler_rad
    assert euler[axis] > np.radians(0.5), f"{model_name}: it should have {name}"
    others = [i for i in range(3) if i != axis]
    assert np.all(np.abs(euler[others]) < 0.1 * euler[axis])


def test_that_desaturation_keeps_thrust_roll_and_pitch_before_yaw():
    mixer = Mixer(PARAMS)
    fmax = mixer.max_rotor_thrust_n
    # a yaw demand far beyond what fits next to a strong roll demand
    thrust, torque = 2.0 * PARAMS.weight_n, np.array([0.5, 0.0, 1.0])
    f = mixer.rotor_thrusts(thrust, torque)
    assert np.all(f >= 0.0) and np.all(f <= fmax + 1e-12)
    got_thrust, got_torque = mixer.wrench(f)
    assert got_thrust == pytest.approx(thrust, rel=1e-9)
    assert got_torque[0] == pytest.approx(0.5, rel=1e-9)
    assert 0.0 <= got_torque[2] < 1.0
    # nothing fits beyond the 380 rad/s thrust: volts never above that rotor speed's voltage
    volts = mixer.volts(10 * max_collective_thrust_n(PARAMS), np.array([2.0, -2.0, 1.0]))
    assert np.all(PARAMS.steady_speed_rad_s(volts) <= PARAMS.max_motor_speed_rad_s + 1e-6)


def test_that_thrust_norm_is_a_fraction_of_four_rotors_at_380_rad_s():
    f380 = float(rotor_thrust_n(np.array([380.0]), PARAMS)[0])
    assert thrust_norm_from_newtons(PARAMS.weight_n, PARAMS) == pytest.approx(
        PARAMS.weight_n / (4 * f380), rel=1e-12
    )
    assert thrust_newtons_from_norm(0.25, PARAMS) == pytest.approx(f380, rel=1e-12)
    assert thrust_newtons_from_norm(1.7, PARAMS) == pytest.approx(4 * f380, rel=1e-12)


def test_that_the_lead_makes_the_real_motor_reach_its_demand_within_tau_c():
    model = make_model("full")
    mixer = Mixer(PARAMS)
    hover = PARAMS.hover_speed_rad_s
    x = model.initial_state(PARAMS, position_ned_m=(0, 0, -50.0), motor_speed_rad_s=[hover] * 4)
    plant = Plant(model, PARAMS, x, 1e-3)
    tau_c = 0.03
    lead = MotorLead(PARAMS, tau_c, mixer.max_volts_v)
    v0 = PARAMS.hover_voltage_v
    demand = np.full(4, v0 + 0.5)
    target_speed = float(PARAMS.steady_speed_rad_s(v0 + 0.5))
    t, reached = 0.0, None
    while t < 0.5:
        omega = plant.truth().motor_speed_rad_s
        if reached is None and omega[0] >= hover + 0.632 * (target_speed - hover):
            reached = t
        plant.step(lead.command(0.001, demand, omega), None, 1)
        t += 0.001
    tau_motor = 1.0 / (PARAMS.motor_gain * (PARAMS.motor_speed_constant_v_s_per_rad
                                            + 2 * PARAMS.motor_quad_v_s2 * hover))
    assert tau_motor > 0.15  # the uncompensated lag the lead removes
    assert reached == pytest.approx(tau_c, abs=0.006)
    assert plant.truth().motor_speed_rad_s[0] == pytest.approx(target_speed, rel=1e-3)
