"""The vehicle's own loops fly on its on-board estimator (``sitl_plant.firmware.estimation``),
fed by the noisy, biased sensors, never on the truth (issue 13, item 5).  References: the
plant's truth (what the estimate must track, within the sensors' noise) and the configured
biases (what the bias estimate must find)."""

from __future__ import annotations

import numpy as np

from gcs.flight.sitl import make_onboard_controller
from sitl_plant.params import load_vehicle
from sitl_plant.sensors import ImuConfig
from sitl_plant.vehicle import Vehicle, VehicleConfig

GYRO_BIAS = (0.02, -0.015, 0.01)


def _hovering(config: VehicleConfig, seconds: float = 20.0) -> tuple[Vehicle, np.ndarray]:
    params = load_vehicle(None)
    v = Vehicle(params, make_onboard_controller("full", params), config,
                rng=np.random.default_rng(3))
    v.commander.cmd_arm_disarm([1.0, 0, 0, 0, 0, 0, 0], v.t_s)
    v.commander.cmd_takeoff([0, 0, 0, 0, 0, 0, config.home_alt_m + 3.0], v.t_s)
    errors = []
    while v.t_s < seconds:
        v.advance(0.05)
        est = v._estimate(v.t_s)
        tr = v.truth()
        errors.append(np.concatenate([est.position_ned_m - tr.position_ned_m,
                                      est.velocity_ned_mps - tr.velocity_ned_mps,
                                      est.rates_frd_rad_s - tr.rates_frd_rad_s]))
    return v, np.array(errors)


def test_that_the_estimate_tracks_the_truth_and_finds_the_gyro_bias():
    config = VehicleConfig(imu=ImuConfig(gyro_bias_rad_s=GYRO_BIAS, gyro_noise_rad_s=0.01,
                                         accel_bias_mps2=(0.05, -0.05, 0.1)))
    v, err = _hovering(config)
    assert abs(v.truth().position_ned_m[2] + 3.0) < 0.05  # it hovers on the estimate
    late = err[len(err) // 2:]
    assert np.abs(late[:, 0:3]).max() < 0.01  # position: motion capture, mm noise
    assert np.abs(late[:, 3:6]).max() < 0.1
    # the rates are the gyro less the estimated bias: noise only, no bias, once converged
    assert np.abs(late[:, 6:9].mean(axis=0)).max() < 0.004
    np.testing.assert_allclose(v.estimator.gyro_bias, GYRO_BIAS, atol=0.004)
    assert np.abs(err[:, 6:9]).max() > 0  # not the truth
    assert v.estimator.health()[0] and v.position_ok()


def test_that_the_health_fails_without_motion_capture_samples():
    v, _ = _hovering(VehicleConfig(), seconds=2.0)
    assert v.estimator.health()[0]
    v.estimator._mocap_t = v.t_s - 1.0  # the last sample a second ago: past the timeout
    assert not v.estimator.health()[0]
    assert not v.position_ok()
    flags, _, _ = v.estimator_health()
    assert not flags & 16  # no absolute horizontal position
