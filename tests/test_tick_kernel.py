"""The compiled after-physics tick (``sitl_plant.tick_kernel``, ``VehicleConfig.compiled_tick``)
against its reference, the Python path (``SensorSuite`` and its sensors, ``OnboardEstimator``,
``guard.check``, ``Vehicle._plant_truth``).

Two vehicles from one seed, one each way, fly the same long random sequence (take-off, random
offboard position setpoints, parameter changes that reach the sensors, a state fault and a
re-arm) with every noise on (bias random walks and battery voltage noise included, so every
normals stream is drawn and refilled many times); after every tick the truth, every sensor
reading, the battery and the estimator's state must agree.  On this project's machine they
agree bit for bit: the kernel sums the small dot and matrix-vector products in the order of
numpy's OpenBLAS, with FMA (``sitl_plant.tick_kernel._dot3``), which the behaviour pin needs
anyway.  The assertions allow 1e-12; a BLAS that sums otherwise gives ulp differences that
the closed loop can grow past that over the flight (then the pin fails too), and the first
failing quantity and time say where.
"""

from __future__ import annotations

import math

import fpu
import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, onboard_pid

from core.vehicle import load_vehicle
from sitl_plant.sensors import BatteryConfig, ImuConfig
from sitl_plant.vehicle import Vehicle, VehicleConfig

NAN = float("nan")
#: bit for bit where numpy sums as the kernel does; elsewhere the ulp differences a 20 s flight
#: grows (tests/fpu.py: < 3e-8 relative seen)
TOL = dict(rtol=1e-12, atol=1e-12) if fpu.kernel_sums_are_numpys() else \
    dict(rtol=1e-6, atol=1e-9)
NOISY = dict(imu=ImuConfig(gyro_bias_rad_s=(0.01, -0.02, 0.005),
                           gyro_bias_walk_rad_s_per_sqrt_s=1e-3,
                           accel_bias_walk_mps2_per_sqrt_s=1e-2),
             battery=BatteryConfig(voltage_noise_v=0.02))


def _vehicle(compiled: bool, **config) -> Vehicle:
    params = load_vehicle()
    return Vehicle(params, onboard_pid("full", params),
                   VehicleConfig(model="full", compiled_tick=compiled, **config),
                   rng=np.random.default_rng(7))


def _state(v: Vehicle) -> dict[str, np.ndarray]:
    s, e, tr = v.sensors, v.estimator, v.truth()
    imu, mc, ms, bat = s.imu_reading, s.mocap_reading, s.motor_speed_reading, s.battery_reading
    return {
        "x": v.plant.x, "volts": v.volts,
        **{f"truth.{n}": getattr(tr, n) for n in (
            "position_ned_m", "velocity_ned_mps", "quaternion", "euler_rad",
            "rates_frd_rad_s", "motor_speed_rad_s")},
        "imu": np.r_[imu.t_s, imu.gyro_frd_rad_s, imu.accel_frd_mps2],
        "imu.bias": np.r_[s.imu.gyro_bias_rad_s, s.imu.accel_bias_mps2],
        "mocap": np.r_[mc.t_s, mc.position_ned_m, mc.quaternion, mc.euler_rad],
        "mocap.velocity": s.mocap_velocity_ned_mps,
        "motor_speed": np.r_[ms.t_s, ms.motor_speed_rad_s],
        "battery": np.r_[bat.t_s, bat.voltage_v, bat.current_a, bat.remaining_pct,
                         s.battery.drawn_mah, s.battery.current_a],
        "rotation": s.rotation_for(tr.quaternion),
        "estimator": np.r_[e.q, e.p, e.v, e.gyro_bias, e.rates, e.motor_speed,
                           e.position_innovation_m, e.attitude_innovation_rad, e.t_s],
        "health": np.r_[e.health()],
    }


def _assert_same(a: Vehicle, b: Vehicle) -> None:
    sa, sb = _state(a), _state(b)
    for name in sa:
        np.testing.assert_allclose(sa[name], sb[name], err_msg=f"{name} at t={a.t_s}", **TOL)


def test_that_the_compiled_tick_is_taken_for_the_full_model_only():
    assert _vehicle(True)._compiled and not _vehicle(False)._compiled
    params = load_vehicle()
    thesis = Vehicle(params, onboard_pid("thesis", params), VehicleConfig(model="thesis"))
    assert not thesis._compiled


def test_that_the_compiled_tick_agrees_with_the_python_reference_over_a_long_flight():
    a, b = _vehicle(True, **NOISY), _vehicle(False, **NOISY)
    ga, gb = LockstepGcs(a), LockstepGcs(b)
    _assert_same(a, b)
    rng = np.random.default_rng(3)
    both = (ga, gb)

    def run(seconds: float) -> None:
        for _ in range(int(round(seconds / a.tick_s))):
            for g in both:
                g.v.step_until(g.v.t_s + g.v.tick_s)
                g.collect()
            _assert_same(a, b)

    run(0.3)
    for g in both:
        assert g.arm() == ref.MAV_RESULT_ACCEPTED
        assert g.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == \
            ref.MAV_RESULT_ACCEPTED
    run(3.0)
    for g in both:
        g.position_setpoint(0.0, 0.0, -2.0)
        assert g.set_mode(6) == ref.MAV_RESULT_ACCEPTED  # OFFBOARD
    for k in range(30):  # 15 s of random position setpoints
        north, east, down = rng.uniform(-3, 3), rng.uniform(-3, 3), rng.uniform(-4, -1)
        for g in both:
            g.position_setpoint(north, east, down)
        run(0.5)
        if k == 10:  # the sensors see new plant parameters (battery current, gravity)
            for g in both:
                g.set_param("VEH_MOT_R_OHM", 1.1 * g.v.vehicle_params.motor_resistance_ohm)
                g.set_param("VEH_GRAVITY", 9.7)
                g.set_param("BAT_CAPACITY", 2000.0)
    assert a.truth().position_ned_m[2] < -0.5  # it flew
    # a state fault: both cut, reset and report it alike, and fly on after re-arming
    for g in both:
        g.v.plant.x[0] = 2e5
    run(0.2)
    assert a.counters["state_faults"] == b.counters["state_faults"] == 1
    assert not a.armed and not b.armed
    for g in both:
        assert g.arm() == ref.MAV_RESULT_ACCEPTED
        assert g.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == \
            ref.MAV_RESULT_ACCEPTED
    run(2.0)
    assert [m.get_type() for m in ga.received] == [m.get_type() for m in gb.received]
    assert a.all_counters() == b.all_counters()
    assert a.statustexts == b.statustexts


@pytest.mark.parametrize("noise", [True, False])
def test_that_the_compiled_tick_draws_each_sensors_normals_as_block_normals_does(noise):
    """Without noise the compiled tick still consumes the draws the Python sensors take (they
    draw and multiply by zero), so both stay in step when a noisy stream follows."""
    a, b = _vehicle(True, sensor_noise=noise), _vehicle(False, sensor_noise=noise)
    for _ in range(600):  # > 1024 draws on the IMU's stream: refilled
        a.step_until(a.t_s + a.tick_s)
        b.step_until(b.t_s + b.tick_s)
    _assert_same(a, b)


def test_that_the_kernels_small_sums_are_within_an_ulp_of_exact_arithmetic():
    """The kernel's norms and 3 x 3 products against exact rational arithmetic (the reference
    on every machine): within 1.5 ulp of the exact value, as numpy's own are."""
    from fractions import Fraction

    def exact(a, q, r):
        def dot(x, y):
            return float(sum(Fraction(float(u)) * Fraction(float(v))
                             for u, v in zip(x, y, strict=True)))

        def norm(x):
            return math.sqrt(sum(Fraction(float(u)) ** 2 for u in x))

        return np.r_[norm(a), norm(q), [dot(r[:, i], a) for i in range(3)],
                     [dot(r[i], a) for i in range(3)]]

    for a, q, r in fpu.sample(400):
        want = exact(a, q, r)
        # the products' own size bounds the rounding of their sum (cancellation)
        scale = np.r_[np.linalg.norm(a), np.linalg.norm(q),
                      [np.abs(r[:, i]) @ np.abs(a) for i in range(3)],
                      [np.abs(r[i]) @ np.abs(a) for i in range(3)]]
        for got in (fpu.kernel_sums(a, q, r), fpu.numpy_sums(a, q, r)):
            assert np.all(np.abs(got - want) <= 1.5 * np.spacing(scale) + 1e-300)


@pytest.mark.skipif(not fpu.kernel_sums_are_numpys(),
                    reason="this machine's numpy sums small products in another order")
def test_that_the_kernels_small_sums_are_numpys():
    """The assumption behind the bit-identity: the kernel's norms and 3 x 3 products equal
    numpy's (``np.linalg.norm``, ``R.T @ a``, ``R @ a``) on this machine's BLAS (the behaviour
    pin's machine; tests/fpu.py says where it does not hold)."""
    for a, q, r in fpu.sample():
        np.testing.assert_array_equal(fpu.kernel_sums(a, q, r), fpu.numpy_sums(a, q, r))
