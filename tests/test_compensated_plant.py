"""`--plant full --compensated`: the chapter 6 network's correction inside the plant."""

from __future__ import annotations

import numpy as np
import pytest

from fnn.compensation import compensated_net_force_n, plant_correction
from gcs.flight.compose import compensate
from sitl_plant.full import FullModel
from sitl_plant.integrate import rk4_step
from sitl_plant.plant import Plant


def test_that_the_knot_table_follows_the_network(params):
    values, (lo, hi), err = plant_correction(params)
    assert len(values) == 16 and (lo, hi) == pytest.approx((226.9, 306.3))
    assert err < 0.01  # N per rotor, linear interpolation vs the network


def test_that_the_compensated_plant_produces_the_networks_vertical_force(params):
    p = compensate(params).replace(axial_inflow=False)
    model = FullModel()
    for omega in (230.0, 252.4, 280.0, 300.0):
        x = model.initial_state(p, position_ned_m=(0, 0, -5.0), motor_speed_rad_s=[omega] * 4)
        v = np.full(4, float(p.steady_voltage_v(omega)))
        a_down = model.derivative(0.0, x, v, p)[model.layout["velocity_ned_mps"]][2]
        net_up = -a_down * p.mass_kg
        # within the table's interpolation error (4 rotors x 0.0055 N)
        assert net_up == pytest.approx(float(compensated_net_force_n(omega)), abs=0.025)


def test_that_compiled_and_reference_steps_agree_with_the_correction(params):
    p = compensate(params)
    model = FullModel()
    rng = np.random.default_rng(5)
    for _ in range(5):
        omega = rng.uniform(200, 330, 4)  # inside and outside the table's speeds
        x = model.initial_state(p, position_ned_m=(0, 0, -3.0),
                                euler_rad=rng.uniform(-0.3, 0.3, 3), motor_speed_rad_s=omega)
        volts = p.steady_voltage_v(omega) + rng.uniform(-0.1, 0.1, 4)
        wind = rng.uniform(-2, 2, 3)
        plant = Plant(model, p, x)
        plant.step(volts, wind, 50)
        ref = x
        for _ in range(50):
            ref = rk4_step(model, 0.0, ref, volts, 1e-3, p, wind)
        np.testing.assert_allclose(plant.x, ref, atol=1e-9, rtol=0)
        batch = Plant(model, p, np.array([x, x]))
        batch.step(np.array([volts, volts]), np.array([wind, wind]), 50)
        np.testing.assert_allclose(batch.x[1], plant.x, atol=1e-12, rtol=0)


def test_that_the_correction_moves_the_hover_speed_toward_the_experiment(params):
    """Table 6-1: the flight experiment's net force is zero at 226.9 rad/s (hover); the plain
    model hovers at 227.03 rad/s; the compensated one must land closer to the experiment."""
    from scipy.optimize import brentq

    model = FullModel()

    def hover_speed(p):
        def net(omega):
            x = model.initial_state(p, position_ned_m=(0, 0, -5.0),
                                    motor_speed_rad_s=[omega] * 4)
            v = np.full(4, float(p.steady_voltage_v(omega)))
            return model.derivative(0.0, x, v, p)[model.layout["velocity_ned_mps"]][2]
        return brentq(net, 200.0, 300.0)

    plain = hover_speed(params.replace(axial_inflow=False))
    comp = hover_speed(compensate(params).replace(axial_inflow=False))
    assert abs(comp - 226.9) < abs(plain - 226.9)
