"""The ground station's estimate (``gcs.ground.estimator``): its quaternion, built from the
Euler angles on floats, is ``core.rotations.euler_to_quat``'s bit for bit (the behaviour pin,
tests/test_behaviour_pin.py, depends on it)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from core.rotations import euler_to_quat
from gcs.ground.estimator import EstimatorConfig, StateEstimator


def _same(a, b) -> bool:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _attitude(t_s: float, euler) -> SimpleNamespace:
    roll, pitch, yaw = euler
    return SimpleNamespace(time_boot_ms=int(t_s * 1000), roll=roll, pitch=pitch, yaw=yaw,
                           rollspeed=0.1, pitchspeed=-0.2, yawspeed=0.05)


def test_the_estimate_quaternion_is_euler_to_quat_bit_for_bit():
    rng = np.random.default_rng(11)
    for predict_attitude in (False, True):
        est = StateEstimator(EstimatorConfig(predict_attitude=predict_attitude,
                                             uplink_delay_s=0.02))
        for k in range(20000):
            euler = rng.normal(size=3) * 10 ** rng.uniform(-6, 0.7)
            if k % 97 == 0:
                euler[rng.integers(3)] = rng.choice([0.0, -0.0, math.pi, -math.pi, math.nan])
            est.on_attitude(_attitude(0.004 * k, euler.tolist()))
            e = est.estimate(0.004 * k)
            assert _same(e.quaternion, euler_to_quat(e.euler_rad))


def test_an_infinite_angle_falls_back_to_numpy():
    est = StateEstimator()
    est.on_attitude(_attitude(0.0, [math.inf, 0.1, -0.2]))
    with np.errstate(invalid="ignore"):
        q = est.estimate(0.0).quaternion
        assert _same(q, euler_to_quat(np.array([math.inf, 0.1, -0.2])))
