"""A Fleet steps N vehicles' physics in one batched kernel call per tick; each vehicle evolves
exactly as it does alone (same config, same seed), whatever N."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle

from sitl_plant.errors import PlantConfigError
from sitl_plant.fleet import Fleet

NAN = float("nan")


def _fly(vehicles, step):
    """Arm each vehicle, take off, and advance with ``step`` (a fleet's or a vehicle's)."""
    gcs = [LockstepGcs(v, target=v.config.system_id) for v in vehicles]
    for g in gcs:
        g.run(0.0)
    step(0.2)
    for g in gcs:
        g.send(g.mav.command_long_encode(g.target, 1, ref.MAV_CMD_COMPONENT_ARM_DISARM, 0,
                                         1, 0, 0, 0, 0, 0, 0))
    step(0.1)
    for g in gcs:  # a take-off altitude of its own: 0.5 m + sysid
        alt = 0.5 + g.target + vehicles[0].config.home_alt_m
        g.send(g.mav.command_long_encode(g.target, 1, ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0,
                                         0, 0, alt))
    step(3.0)
    for g in gcs:
        g.collect()
    return gcs


def test_that_fleet_vehicles_evolve_bit_for_bit_as_they_do_alone():
    kw = [dict(system_id=1), dict(system_id=2, start_east_m=3.0),
          dict(system_id=3, start_north_m=-2.0, model="full")]
    fleet = Fleet([make_vehicle(**k) for k in kw])
    _fly(fleet.vehicles, fleet.advance)
    for k, fv in zip(kw, fleet, strict=True):
        solo = make_vehicle(**k)
        _fly([solo], solo.advance)
        assert solo.t_s == fv.t_s
        np.testing.assert_array_equal(fv.plant.x, solo.plant.x)
        np.testing.assert_array_equal(fv.imu_reading.gyro_frd_rad_s,
                                      solo.imu_reading.gyro_frd_rad_s)
        assert fv.armed and fv.truth().position_ned_m[2] < -1.0  # it did fly
    # they flew different flights (different take-off altitudes and starts)
    assert fleet[0].truth().position_ned_m[2] != fleet[1].truth().position_ned_m[2]
    assert fleet[1].truth().position_ned_m[1] == pytest.approx(3.0, abs=0.1)


def test_that_each_fleet_vehicle_answers_as_its_own_sysid():
    fleet = Fleet([make_vehicle(system_id=s) for s in (4, 7)])
    fleet.advance(1.0)
    for v in fleet:
        hb = [m for m in LockstepGcs(v).mav.parse_buffer(b"".join(v.outgoing())) or []
              if m.get_type() == "HEARTBEAT"]
        assert hb and {m.get_srcSystem() for m in hb} == {v.config.system_id}
    assert fleet.by_sysid(7) is fleet[1]


@pytest.mark.parametrize(("kw", "field"), [
    ([dict(system_id=1), dict(system_id=1)], "system_id"),
    ([dict(system_id=1), dict(system_id=2, model="thesis")], "model"),
    ([dict(system_id=1), dict(system_id=2, onboard_rate_hz=100.0)], "physics_rate_hz"),
])
def test_that_a_fleet_refuses_vehicles_it_cannot_batch(kw, field):
    with pytest.raises(PlantConfigError) as err:
        Fleet([make_vehicle(**k) for k in kw])
    assert err.value.args and field in str(err.value) + str(getattr(err.value, "field", ""))


# ---- the per-vehicle hot path in scalar code, against the vectorised helpers it replaced ------
def _noisy_attitude_reference(q, e):
    """The former ``Mocap.update`` attitude: links.frames helpers on numpy arrays."""
    from core.rotations import quat_multiply, quat_to_euler

    angle = float(np.linalg.norm(e))
    if angle > 0:
        dq = np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * e / angle])
    else:
        dq = np.array([1.0, 0.0, 0.0, 0.0])
    q = quat_multiply(q, dq)
    q = q / np.linalg.norm(q)
    return q, quat_to_euler(q)


def test_that_the_scalar_mocap_attitude_matches_the_frames_helpers():
    from sitl_plant.sensors import noisy_attitude

    rng = np.random.default_rng(11)
    for k in range(300):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        e = (np.zeros(3) if k == 0 else rng.normal(size=3) * (1e-3 if k % 2 else 0.5))
        got_q, got_euler = noisy_attitude(q, e)
        ref_q, ref_euler = _noisy_attitude_reference(q, e)
        np.testing.assert_allclose(got_q, ref_q, rtol=0, atol=1e-12)
        np.testing.assert_allclose(got_euler, ref_euler, rtol=0, atol=1e-12)


def test_that_the_scalar_battery_current_matches_motor_currents_a():
    from core.vehicle import load_vehicle
    from sitl_plant.sensors import Battery, BatteryConfig, motor_currents_a

    params = load_vehicle(None)
    battery = Battery(BatteryConfig(), params, np.random.default_rng(0))
    rng = np.random.default_rng(12)
    for _ in range(300):  # below zero, above the limit, and back-EMF above the supply
        volts = rng.uniform(-2.0, 1.5 * params.max_motor_voltage_v, size=4)
        speed = rng.uniform(0.0, 1.2 * params.max_motor_voltage_v
                            / params.motor_speed_constant_v_s_per_rad, size=4)
        want = float(motor_currents_a(volts, speed, params).sum())
        assert battery._current_a(volts, speed) == pytest.approx(want, rel=0, abs=1e-12)


def test_that_run_fleet_reports_how_far_the_vehicles_are_behind_the_clock():
    from links.clock import SimClock
    from sitl_plant.vehicle_runner import run_fleet

    fleet = Fleet([make_vehicle(system_id=s) for s in (1, 2)])
    lags: list[tuple[float, float]] = []
    t_end = run_fleet(fleet, [[], []], SimClock(), duration_s=0.2, lag_s=lags,
                      poll_period_s=0.003)
    times = [t for t, _ in lags]
    assert len(lags) == 67 and times == sorted(times)  # one sample per 3 ms exchange
    # the vehicles run whole on-board ticks up to the clock: behind by less than one tick
    for t, lag in lags:
        assert lag == pytest.approx(t - fleet.tick_s * np.floor(t / fleet.tick_s + 1e-9),
                                    abs=1e-9)
        assert 0.0 <= lag < fleet.tick_s
    assert t_end == fleet.t_s
