"""The ground station's estimate (``gcs.ground.estimator``) on floats against the numpy code it
replaced: its quaternion, built from the Euler angles, is ``core.rotations.euler_to_quat``'s
and its velocity, differentiated from the position stream, the array code's, bit for bit (the
behaviour pin, tests/test_behaviour_pin.py, depends on it)."""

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


class VelocityRef:
    """``StateEstimator.on_local_position``'s velocity as the array code computed it."""

    def __init__(self, k: float) -> None:
        self.k, self.pos, self.t, self.vel = k, None, None, np.zeros(3)

    def on(self, msg) -> None:
        t = msg.time_boot_ms * 1e-3
        p = np.array([msg.x, msg.y, msg.z], dtype=float)
        if self.pos is not None and self.t is not None and t > self.t:
            raw = (p - self.pos) / (t - self.t)
            alpha = (t - self.t) / (self.k + (t - self.t)) if self.k > 0 else 1.0
            self.vel = self.vel + alpha * (raw - self.vel)
        if self.t is None or t >= self.t:
            self.pos, self.t = p, t


def test_the_velocity_is_the_array_codes_bit_for_bit():
    rng = np.random.default_rng(13)
    for k in (0.01, 0.0, 0.2):
        est, ref = StateEstimator(EstimatorConfig(velocity_filter_s=k)), VelocityRef(k)
        t_ms = 0
        for i in range(20000):
            t_ms += int(rng.choice([4, 4, 20, 0, -4, 1]))  # repeats and reordered samples too
            xyz = (rng.normal(size=3) * 10 ** rng.uniform(-3, 2)).tolist()
            if i % 89 == 0:
                xyz[rng.integers(3)] = float(rng.choice([0.0, -0.0, math.nan]))
            if i % 250 == 0:
                xyz = [float(rng.integers(-5, 5)) for _ in range(3)]  # exact values, ints
            msg = SimpleNamespace(time_boot_ms=max(t_ms, 0), x=xyz[0], y=xyz[1], z=xyz[2],
                                  vx=0.1, vy=0.2, vz=-0.3)
            est.on_local_position(msg)
            ref.on(msg)
            assert _same(est._vel, ref.vel) and _same(est._pos, ref.pos)
