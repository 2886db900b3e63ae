"""A held MotorTarget's clipped volts are computed once per setpoint (sitl_plant.vehicle
``_motor_command``): the cached array is the reference computation's, bit for bit, and a new
setpoint (or a new vmax) is clipped afresh."""

from __future__ import annotations

import numpy as np
from vehicle_client import make_vehicle

from core.setpoints import MotorTarget
from sitl_plant.vehicle import FlightMode


def _reference(volts, vmax: float) -> np.ndarray:
    return np.array([min(max(v, 0.0), vmax)
                     for v in np.asarray(volts, dtype=float).tolist()])


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def test_that_a_held_motor_target_gives_the_reference_volts_bit_for_bit():
    v = make_vehicle(controller=False)
    c = v.commander
    c.armed, c.mode = True, FlightMode.OFFBOARD
    rng = np.random.default_rng(5)
    vmax = v.plant.params.max_motor_voltage_v
    specials = [-0.0, 0.0, vmax, vmax * 1.5, -1.0, 5e-324]
    for k in range(300):
        volts = rng.uniform(-0.5 * vmax, 1.5 * vmax, 4)
        if k % 3 == 0:
            volts[rng.integers(0, 4)] = specials[k % len(specials)]
        target = MotorTarget(volts)
        v.offboard.setpoint = target
        for _ in range(3):  # held over several ticks
            assert _same_bits(v._motor_command(0.0), _reference(volts, vmax))
    # the same array under another vmax: clipped afresh
    v.plant.params = v.plant.params.replace(max_motor_voltage_v=vmax / 2)
    assert _same_bits(v._motor_command(0.0), _reference(volts, vmax / 2))
