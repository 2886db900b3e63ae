"""Sensors: accelerometer physics, noise statistics and biases, rates under a sim clock, the
motion-capture noise estimated from the seed's appendix D, and the battery pack."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from core.rotations import quat_angle_between
from core.vehicle import load_vehicle
from links.clock import SimClock
from sitl_plant.errors import PlantConfigError
from sitl_plant.plant import make_model
from sitl_plant.sensors import (
    APPENDIX_D_POSITION_SIGMA_M,
    Battery,
    BatteryConfig,
    Imu,
    ImuConfig,
    Mocap,
    MocapConfig,
    MotorSpeedConfig,
    MotorSpeedSensor,
    config_from_dict,
    plant_sample,
    specific_force_frd_mps2,
)

P = load_vehicle()
G = P.gravity_mps2
APPENDIX_D = Path(__file__).resolve().parent.parent / "data" / "appendix_d_flight_sample.csv"


def _hover(model_name="full", euler=(0.0, 0.0, 0.0), down_m=-2.0, volts=None):
    model = make_model(model_name)
    v = np.full(4, P.hover_voltage_v) if volts is None else np.asarray(volts, float)
    x = model.initial_state(P, position_ned_m=(0.0, 0.0, down_m), euler_rad=euler,
                            motor_speed_rad_s=P.steady_speed_rad_s(v))
    return model, x, v


@pytest.mark.parametrize("model_name", ["full", "thesis"])
def test_that_the_accelerometer_reads_minus_g_at_rest_and_hovering_level(model_name):
    model, x, v = _hover(model_name, down_m=0.0, volts=np.zeros(4))  # on the ground, motors off
    np.testing.assert_allclose(specific_force_frd_mps2(model, P, x, v), [0, 0, -G], atol=1e-9)
    model, x, v = _hover(model_name)  # hovering level in the air
    np.testing.assert_allclose(specific_force_frd_mps2(model, P, x, v), [0, 0, -G], atol=1e-6)


def test_that_the_accelerometer_reads_the_tilted_gravity_at_rest_and_zero_in_free_fall():
    roll, pitch = math.radians(20.0), math.radians(-35.0)
    model, x, v = _hover(euler=(roll, pitch, 0.7), down_m=0.0, volts=np.zeros(4))
    x[13:] = 0.0
    # textbook accelerometer of a body at rest: (g s0, -g sphi c0, -g cphi c0)
    expected = [G * math.sin(pitch), -G * math.sin(roll) * math.cos(pitch),
                -G * math.cos(roll) * math.cos(pitch)]
    np.testing.assert_allclose(specific_force_frd_mps2(model, P, x, v), expected, atol=1e-9)
    model, x, v = _hover(euler=(roll, pitch, 0.7), down_m=-10.0, volts=np.zeros(4))
    x[13:] = 0.0  # rotors stopped, still air, at rest: falling freely
    np.testing.assert_allclose(specific_force_frd_mps2(model, P, x, v), [0, 0, 0], atol=1e-12)


def _stream(sensor, sample, rate_hz, n):
    """``n`` physics steps at ``rate_hz`` from a sim clock; returns the readings."""
    clock = SimClock()
    out = []
    for _ in range(n):
        r = sensor.update(dataclasses.replace(sample, t_s=clock.now()))
        if r is not None:
            out.append(r)
        clock.advance(1.0 / rate_hz)
    return out


def test_that_imu_noise_and_constant_bias_match_the_config():
    model, x, v = _hover()
    sample = plant_sample(model, P, x, v, 0.0)
    cfg = ImuConfig(gyro_noise_rad_s=0.01, gyro_bias_rad_s=(0.02, -0.01, 0.005),
                    accel_noise_mps2=0.2, accel_bias_mps2=(0.1, 0.0, -0.3))
    readings = _stream(Imu(cfg, np.random.default_rng(1)), sample, 1000.0, 20_000)
    gyro = np.array([r.gyro_frd_rad_s for r in readings])
    acc = np.array([r.accel_frd_mps2 for r in readings])
    np.testing.assert_allclose(gyro.mean(axis=0), cfg.gyro_bias_rad_s, atol=4 * 0.01 / 141)
    np.testing.assert_allclose(gyro.std(axis=0), 0.01, rtol=0.03)
    np.testing.assert_allclose(acc.mean(axis=0), np.add([0, 0, -G], cfg.accel_bias_mps2),
                               atol=4 * 0.2 / 141)
    np.testing.assert_allclose(acc.std(axis=0), 0.2, rtol=0.03)


def test_that_the_bias_random_walk_grows_with_the_square_root_of_time():
    model, x, v = _hover()
    sample = plant_sample(model, P, x, v, 0.0)
    walk = 0.003
    cfg = ImuConfig(rate_hz=100.0, gyro_noise_rad_s=0.0, gyro_bias_walk_rad_s_per_sqrt_s=walk)
    imu = Imu(cfg, np.random.default_rng(2))
    gyro = np.array([r.gyro_frd_rad_s for r in _stream(imu, sample, 100.0, 20_000)])
    steps = np.diff(gyro, axis=0)  # bias increments over 0.01 s
    np.testing.assert_allclose(steps.std(axis=0), walk * math.sqrt(0.01), rtol=0.05)
    assert np.abs(steps.mean(axis=0)).max() < 4 * walk * math.sqrt(0.01) / math.sqrt(20_000)


@pytest.mark.parametrize("rate_hz", [1000.0, 250.0, 100.0, 64.0, 10.0])
def test_that_each_sensor_samples_at_its_own_rate_under_a_sim_clock(rate_hz):
    model, x, v = _hover()
    sample = plant_sample(model, P, x, v, 0.0)
    rng = np.random.default_rng(0)
    sensors = [
        Imu(ImuConfig(rate_hz=rate_hz), rng),
        Mocap(MocapConfig(rate_hz=rate_hz), rng),
        MotorSpeedSensor(MotorSpeedConfig(rate_hz=rate_hz), rng),
        Battery(BatteryConfig(rate_hz=rate_hz), P, rng),
    ]
    for s in sensors:
        readings = _stream(s, sample, 1000.0, 3000)  # 3 s of 1 kHz physics
        assert len(readings) == round(3 * rate_hz)
        t = np.array([r.t_s for r in readings])
        # each reading at the first physics step at or after k / rate
        k = np.arange(len(t))
        assert np.all(t >= k / rate_hz - 1e-9) and np.all(t < k / rate_hz + 1e-3)


def appendix_d_position_sigma_m() -> float:
    """Per-axis VICON position noise of the seed's appendix D sample: first differences of x,
    y and height (removing the slow drift of the hover), pooled, over sqrt 2."""
    d = np.genfromtxt(APPENDIX_D, delimiter=",", names=True)
    var = [np.var(np.diff(d[k])) / 2 for k in ("x_mm", "y_mm", "height_mm")]
    return math.sqrt(np.mean(var)) * 1e-3


def test_that_the_mocap_default_noise_is_the_appendix_d_estimate_and_is_honoured():
    assert MocapConfig().position_noise_m == pytest.approx(appendix_d_position_sigma_m(),
                                                           rel=0.05)
    assert MocapConfig().position_noise_m == APPENDIX_D_POSITION_SIGMA_M
    model, x, v = _hover(euler=(0.1, -0.2, 1.0))
    sample = plant_sample(model, P, x, v, 0.0)
    cfg = MocapConfig(position_noise_m=0.002, attitude_noise_rad=0.01)
    readings = _stream(Mocap(cfg, np.random.default_rng(3)), sample, 1000.0, 20_000)
    pos = np.array([r.position_ned_m for r in readings])
    np.testing.assert_allclose(pos.std(axis=0), 0.002, rtol=0.06)
    np.testing.assert_allclose(pos.mean(axis=0), sample.truth.position_ned_m,
                               atol=4 * 0.002 / math.sqrt(len(readings)))
    ang = np.array([float(quat_angle_between(r.quaternion, sample.truth.quaternion))
                    for r in readings])
    # rotation vector ~ N(0, s^2 I3): rms angle sqrt(3) s
    assert math.sqrt(np.mean(ang**2)) == pytest.approx(math.sqrt(3) * 0.01, rel=0.06)


def test_that_motor_speed_noise_matches_the_config():
    model, x, v = _hover()
    sample = plant_sample(model, P, x, v, 0.0)
    readings = _stream(MotorSpeedSensor(MotorSpeedConfig(noise_rad_s=2.0),
                                        np.random.default_rng(4)), sample, 1000.0, 10_000)
    w = np.array([r.motor_speed_rad_s for r in readings])
    np.testing.assert_allclose(w.std(axis=0), 2.0, rtol=0.05)
    np.testing.assert_allclose(w.mean(axis=0), sample.truth.motor_speed_rad_s, atol=0.1)


def test_that_battery_voltage_falls_with_draw_and_charge_is_counted():
    model, x, v = _hover()
    sample = plant_sample(model, P, x, v, 0.0)
    cfg = BatteryConfig(capacity_mah=2200.0, internal_resistance_ohm=0.045, rate_hz=1.0)
    bat = Battery(cfg, P, np.random.default_rng(0))
    # independent current: four motors, (V - k_e Omega) / R each
    omega = P.steady_speed_rad_s(P.hover_voltage_v)
    i_hover = 4 * (P.hover_voltage_v - P.motor_speed_constant_v_s_per_rad * omega) / (
        P.motor_resistance_ohm)
    readings = _stream(bat, sample, 100.0, 6_001)  # 60 s at hover
    first, last = readings[0], readings[-1]
    assert first.current_a == pytest.approx(i_hover, rel=1e-9)
    assert first.voltage_v == pytest.approx(12.6 - 0.045 * i_hover, rel=1e-9)
    drawn_mah = i_hover * 60.0 / 3.6
    assert last.remaining_pct == pytest.approx(100 * (1 - drawn_mah / 2200.0), rel=1e-6)
    assert last.voltage_v < first.voltage_v
    idle = dataclasses.replace(sample, volts=np.zeros(4), t_s=60.01)
    bat.update(idle)
    assert bat.voltage_v > last.voltage_v  # load removed: the drop across R_int goes away
    assert bat.voltage_v == pytest.approx(bat.open_circuit_voltage_v)
    assert bat.open_circuit_voltage_v < 12.6


def test_that_readings_are_reproducible_for_a_seed_and_reset_replays_them():
    model, x, v = _hover()
    sample = plant_sample(model, P, x, v, 0.0)
    cfg = ImuConfig(gyro_bias_walk_rad_s_per_sqrt_s=0.01)
    a = Imu(cfg, np.random.default_rng(9))
    ra = [r.gyro_frd_rad_s for r in _stream(a, sample, 1000.0, 500)]
    rb = [r.gyro_frd_rad_s for r in _stream(Imu(cfg, np.random.default_rng(9)), sample,
                                             1000.0, 500)]
    assert np.array_equal(ra, rb)
    a.reset()
    assert np.array_equal(ra, [r.gyro_frd_rad_s for r in _stream(a, sample, 1000.0, 500)])


@pytest.mark.parametrize(
    ("cls", "data", "field"),
    [
        (ImuConfig, {"rate_hz": 0}, "rate_hz"),
        (ImuConfig, {"gyro_noise_rad_s": -1}, "gyro_noise_rad_s"),
        (ImuConfig, {"gyro_bias_rad_s": [0, 0]}, "gyro_bias_rad_s"),
        (ImuConfig, {"gyro_noise": 0.1}, "gyro_noise"),
        (MocapConfig, {"position_noise_m": "small"}, "position_noise_m"),
        (BatteryConfig, {"n_cells": 2.5}, "n_cells"),
        (BatteryConfig, {"initial_charge_fraction": 1.5}, "initial_charge_fraction"),
        (MotorSpeedConfig, {"noise_rad_s": float("nan")}, "noise_rad_s"),
    ],
)
def test_that_bad_sensor_fields_are_named(cls, data, field):
    with pytest.raises(PlantConfigError) as exc:
        config_from_dict(cls, data, "sensors")
    assert exc.value.field == field
    assert field in str(exc.value)


def test_that_good_sensor_fields_are_taken():
    cfg = config_from_dict(BatteryConfig, {"n_cells": 4, "capacity_mah": 5000}, "battery")
    assert cfg.n_cells == 4 and isinstance(cfg.n_cells, int) and cfg.capacity_mah == 5000.0
    assert config_from_dict(ImuConfig, None, "imu") == ImuConfig()


def test_that_block_draws_give_the_values_of_separate_generator_calls():
    from sitl_plant.sensors import BlockNormals

    sizes = [3, 3, 1, 4, 3] * 700  # more than one block
    ref_rng, rng = np.random.default_rng(11), np.random.default_rng(11)
    expected = np.concatenate([ref_rng.normal(size=n) if n > 1 else [ref_rng.normal()]
                               for n in sizes])
    blocks = BlockNormals(rng)
    got = np.concatenate([blocks.take(n) for n in sizes])
    assert expected.tobytes() == got.tobytes()


def test_that_sensors_read_the_same_with_and_without_block_draws():
    from sitl_plant.model import Truth
    from sitl_plant.sensors import (
        Battery,
        BatteryConfig,
        Imu,
        ImuConfig,
        Mocap,
        MocapConfig,
        MotorSpeedConfig,
        MotorSpeedSensor,
        PlantSample,
    )

    params = load_vehicle()
    imu_cfg = ImuConfig(gyro_bias_walk_rad_s_per_sqrt_s=0.01, accel_bias_walk_mps2_per_sqrt_s=0.1)
    bat_cfg = BatteryConfig(voltage_noise_v=0.01)

    def suite(block: bool):
        return (Imu(imu_cfg, np.random.default_rng(1), block_draws=block),
                Mocap(MocapConfig(), np.random.default_rng(2), block_draws=block),
                MotorSpeedSensor(MotorSpeedConfig(), np.random.default_rng(3), block_draws=block),
                Battery(bat_cfg, params, np.random.default_rng(4), block_draws=block))

    plain, blocked = suite(False), suite(True)
    q = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2])
    for run in range(2):  # the second run after reset(): the same noise again
        for k in range(1500):
            t = k * 0.004
            tr = Truth(np.array([1.0, 2.0, -3.0]), np.zeros(3), q, np.zeros(3),
                       np.array([0.1, 0.2, 0.3]), np.full(4, 400.0))
            s = PlantSample(t, tr, np.array([0.0, 0.0, -9.81]), np.full(4, 6.0))
            for a, b in zip(plain, blocked, strict=True):
                ra, rb = a.update(s), b.update(s)
                assert (ra is None) == (rb is None)
                if ra is not None:
                    for f in ra.__dataclass_fields__:
                        assert np.asarray(getattr(ra, f)).tobytes() == \
                            np.asarray(getattr(rb, f)).tobytes(), (run, k, f)
        for a, b in zip(plain, blocked, strict=True):
            a.reset()
            b.reset()
