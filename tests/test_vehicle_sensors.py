"""The vehicle's telemetry comes from its sensors (sitl_plant.sensors): noise statistics match
the sensor configs; with ``sensor_noise`` off the telemetry equals the truth at each sample."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle

from sitl_plant.sensors import BatteryConfig, ImuConfig, MocapConfig, lipo_cell_ocv_v

NAN = float("nan")


def _ticks_with_truth(v, g, seconds):
    """Run tick by tick, keeping the truth at the end of every tick (key: tick index)."""
    truth = {}
    for _ in range(int(round(seconds / v.tick_s))):
        v.advance(v.tick_s)
        truth[int(round(v.t_s / v.tick_s))] = v.truth()
        g.collect()
    return truth


def test_that_without_sensor_noise_the_telemetry_equals_the_truth_at_each_sample():
    v = make_vehicle(sensor_noise=False)
    g = LockstepGcs(v)
    g.run(0.2)
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_ACCEPTED
    mark = len(g.received)
    truth = _ticks_with_truth(v, g, 3.0)  # climbing: the state changes every tick
    hz = 1.0 / v.tick_s
    lps, atts, imus = (g.of_type(n, mark) for n in ("LOCAL_POSITION_NED", "ATTITUDE",
                                                     "HIGHRES_IMU"))
    assert len(lps) > 100 and len(atts) > 100 and len(imus) > 100
    lps = [m for m in lps if int(round(m.time_boot_ms / 1000 * hz)) in truth]
    atts = [m for m in atts if int(round(m.time_boot_ms / 1000 * hz)) in truth]
    imus = [m for m in imus if int(round(m.time_usec / 1e6 * hz)) in truth]
    assert len(lps) > 100 and len(atts) > 100 and len(imus) > 100
    for m in lps:
        tr = truth[int(round(m.time_boot_ms / 1000 * hz))]
        np.testing.assert_allclose([m.x, m.y, m.z], tr.position_ned_m, atol=1e-6)
        np.testing.assert_allclose([m.vx, m.vy, m.vz], tr.velocity_ned_mps, atol=1e-6)
    for m in atts:
        tr = truth[int(round(m.time_boot_ms / 1000 * hz))]
        np.testing.assert_allclose([m.roll, m.pitch, m.yaw], tr.euler_rad, atol=1e-6)
    prev = None
    for m in imus:
        k = int(round(m.time_usec / 1e6 * hz))
        tr = truth[k]
        np.testing.assert_allclose([m.xgyro, m.ygyro, m.zgyro], tr.rates_frd_rad_s, atol=1e-6)
        if k - 1 in truth:  # specific force = (dv/dt - g) in body axes, computed here anew
            a_ned = (truth[k].velocity_ned_mps - truth[k - 1].velocity_ned_mps) / v.tick_s
            a_ned[2] -= v.vehicle_params.gravity_mps2
            w, x, y, z = tr.quaternion
            r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                          [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                          [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
            np.testing.assert_allclose([m.xacc, m.yacc, m.zacc], r.T @ a_ned, atol=1e-4)
            prev = m
    assert prev is not None


def test_that_telemetry_noise_and_bias_match_the_sensor_configs():
    imu = ImuConfig(gyro_noise_rad_s=0.01, gyro_bias_rad_s=(0.02, -0.01, 0.005),
                    accel_noise_mps2=0.2, accel_bias_mps2=(0.1, 0.0, -0.3))
    mocap = MocapConfig(rate_hz=50.0, position_noise_m=0.01, attitude_noise_rad=0.004)
    v = make_vehicle(imu=imu, mocap=mocap)
    g = LockstepGcs(v)
    g.run(12.0)  # disarmed on the ground: the truth is constant
    tr = v.truth()
    g_mps2 = v.vehicle_params.gravity_mps2
    hi = g.of_type("HIGHRES_IMU")[5:]
    lp = g.of_type("LOCAL_POSITION_NED")[5:]
    att = g.of_type("ATTITUDE")[5:]
    assert min(len(hi), len(lp), len(att)) > 500
    gyro = np.array([[m.xgyro, m.ygyro, m.zgyro] for m in hi])
    acc = np.array([[m.xacc, m.yacc, m.zacc] for m in hi])
    pos = np.array([[m.x, m.y, m.z] for m in lp])
    vel = np.array([[m.vx, m.vy, m.vz] for m in lp])
    ang = np.array([[m.roll, m.pitch] for m in att])

    def check(samples, mean, std):
        n = len(samples)
        np.testing.assert_allclose(samples.mean(axis=0), mean, atol=5 * std / np.sqrt(n))
        np.testing.assert_allclose(samples.std(axis=0, ddof=1), std, rtol=0.15)

    check(gyro, imu.gyro_bias_rad_s, imu.gyro_noise_rad_s)
    check(acc, np.array(imu.accel_bias_mps2) + [0, 0, -g_mps2], imu.accel_noise_mps2)
    check(pos, tr.position_ned_m, mocap.position_noise_m)
    # a motion-capture velocity is a difference of two noisy positions
    check(vel, np.zeros(3), np.sqrt(2) * mocap.position_noise_m * mocap.rate_hz)
    check(ang, np.zeros(2), mocap.attitude_noise_rad)
    rates = np.array([[m.rollspeed, m.pitchspeed, m.yawspeed] for m in att])
    check(rates, imu.gyro_bias_rad_s, imu.gyro_noise_rad_s)  # ATTITUDE rates are the gyro's


def test_that_two_vehicles_with_one_seed_report_the_same_noise_and_other_seeds_differ():
    a, b = make_vehicle(), make_vehicle()
    for v in (a, b):
        v.advance(0.5)
    np.testing.assert_array_equal(a.imu_reading.gyro_frd_rad_s, b.imu_reading.gyro_frd_rad_s)
    from core.vehicle import load_vehicle
    from sitl_plant.vehicle import Vehicle

    c = Vehicle(load_vehicle(), None, rng=np.random.default_rng(2))
    c.advance(0.5)
    assert not np.array_equal(a.imu_reading.gyro_frd_rad_s, c.imu_reading.gyro_frd_rad_s)


def test_that_battery_voltage_sags_with_the_motors_draw():
    bat = BatteryConfig(rate_hz=10.0, internal_resistance_ohm=0.05)
    v = make_vehicle(sensor_noise=False, battery=bat)
    g = LockstepGcs(v)
    g.run(1.0)
    idle = g.of_type("SYS_STATUS")[-1]
    cells = bat.n_cells
    assert idle.voltage_battery == pytest.approx(cells * 4.2 * 1000, abs=2)  # full, no load
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_ACCEPTED
    g.run(8.0)
    ss = g.of_type("SYS_STATUS")[-1]
    bs = g.of_type("BATTERY_STATUS")[-1]
    p = v.vehicle_params
    # independent: motor currents from the truth, i = (V - k_e w) / R, at the last reading
    volts, w = v.volts, v.truth().motor_speed_rad_s
    i_total = float(np.sum(np.maximum((volts - p.motor_speed_constant_v_s_per_rad * w)
                                      / p.motor_resistance_ohm, 0.0)))
    assert i_total > 1.0
    soc = 1.0 - v.battery.drawn_mah / bat.capacity_mah
    expected_v = cells * float(lipo_cell_ocv_v(soc)) - bat.internal_resistance_ohm * i_total
    assert ss.voltage_battery / 1000 == pytest.approx(expected_v, abs=0.05)
    assert ss.voltage_battery < idle.voltage_battery - 20  # sags under load
    assert ss.current_battery / 100 == pytest.approx(i_total, rel=0.05)
    assert bs.voltages[0] * cells / 1000 == pytest.approx(ss.voltage_battery / 1000, abs=0.01)
    assert 0 < bs.current_consumed <= v.battery.drawn_mah  # sent at 1 Hz: up to 1 s ago


@pytest.mark.parametrize("model", ["full", "thesis"])
def test_that_the_vehicles_truth_is_the_models_truth(model):
    v = make_vehicle(model)
    g = LockstepGcs(v)
    g.run(0.2)
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_ACCEPTED
    g.run(2.0)
    v.plant.x[6:10] = np.array([0.9, 0.1, -0.3, 0.2]) / np.linalg.norm([0.9, 0.1, -0.3, 0.2]) \
        if model == "full" else v.plant.x[6:10]  # a tilted, yawed attitude
    mine, ref_truth = v._plant_truth(), v.model.truth(v.plant.x)
    for name in ("position_ned_m", "velocity_ned_mps", "quaternion", "euler_rad",
                 "rates_frd_rad_s", "motor_speed_rad_s"):
        np.testing.assert_allclose(getattr(mine, name), getattr(ref_truth, name), atol=1e-12,
                                   err_msg=name)
