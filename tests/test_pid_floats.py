"""The PID stages' per-step arithmetic on Python floats (``fnn.pid``) against the numpy array
code it replaced, kept here as the reference: bit for bit over many random inputs, including
saturated ones (the behaviour pin, tests/test_behaviour_pin.py, depends on it)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.rotations import attitude_error_scalar, thrust_attitude_scalar
from core.setpoints import PositionTarget
from core.vehicle import load_vehicle
from fnn.pid import AttitudeLoop, PositionLoop, RateLoop, VelocityLoop, load_pid_config


# ---- the reference: the array code of fnn.pid before it moved to floats ------------------------
def _clip_norm(v, limit):
    n = float(np.linalg.norm(v))
    if n > limit:
        return v * (limit / n), True
    return v, False


def position_ref(g, position_ned_m, target):
    v = np.array(target.velocity_ned_mps, dtype=float)
    if target.position_ned_m is not None:
        err = np.asarray(target.position_ned_m, dtype=float) - np.asarray(position_ned_m)
        v[:2] += g.kp_horizontal_1_s * err[:2]
        v[2] += g.kp_vertical_1_s * err[2]
    v[:2], _ = _clip_norm(v[:2], g.max_horizontal_speed_mps)
    v[2] = min(max(v[2], -g.max_climb_mps), g.max_descent_mps)
    return v


def velocity_ref(loop, integral, dt_s, velocity_ned_mps, velocity_demand_ned_mps, yaw_rad,
                 acceleration_ff_ned_mps2=None):
    g, p = loop.gains, loop.params
    err = np.asarray(velocity_demand_ned_mps, dtype=float) - np.asarray(velocity_ned_mps)
    kp = np.array([g.kp_horizontal_1_s, g.kp_horizontal_1_s, g.kp_vertical_1_s])
    v = np.asarray(velocity_demand_ned_mps, dtype=float)
    area = np.array([p.drag_area_horizontal_m2, p.drag_area_horizontal_m2, 0.0])
    drag = (g.drag_feedforward * 0.5 * p.air_density_kg_m3 / p.mass_kg) * area * np.abs(v) * v
    acc = kp * err + integral + drag
    if acceleration_ff_ned_mps2 is not None:
        acc = acc + np.asarray(acceleration_ff_ned_mps2, dtype=float)
    m = p.mass_kg
    f_up_raw = m * (p.gravity_mps2 - acc[2])
    f_up = min(max(f_up_raw, g.min_thrust_fraction_of_weight * p.weight_n),
               loop._max_thrust_n * math.cos(math.radians(g.max_tilt_deg)))
    vert_sat = f_up != f_up_raw
    f_h, tilt_sat = _clip_norm(m * acc[:2], f_up * math.tan(math.radians(g.max_tilt_deg)))
    thrust_vec = np.array([f_h[0], f_h[1], -f_up])
    ki = np.array([g.ki_horizontal_1_s2, g.ki_horizontal_1_s2, g.ki_vertical_1_s2])
    lim = np.array([g.max_integrated_error_horizontal_mps] * 2
                   + [g.max_integrated_error_vertical_mps])
    step = ki * np.minimum(np.maximum(err, -lim), lim) * dt_s
    if tilt_sat and float(np.dot(err[:2], acc[:2])) > 0:
        step[:2] = 0.0
    if vert_sat and (f_up_raw - f_up) * (-err[2]) > 0:
        step[2] = 0.0
    integral = integral + step
    integral[:2], _ = _clip_norm(integral[:2], g.max_integral_horizontal_mps2)
    integral[2] = min(max(integral[2], -g.max_integral_vertical_mps2),
                      g.max_integral_vertical_mps2)
    fx, fy, fz = (float(x) for x in thrust_vec)
    quat = np.array(thrust_attitude_scalar(fx, fy, fz, float(yaw_rad)))
    return quat, float(np.linalg.norm(thrust_vec)), tilt_sat, integral


def attitude_ref(g, quaternion, quaternion_demand, rates_ff=None):
    err = np.array(attitude_error_scalar([float(v) for v in quaternion],
                                         [float(v) for v in quaternion_demand]))
    kp = np.array([g.kp_roll_pitch_1_s, g.kp_roll_pitch_1_s, g.kp_yaw_1_s])
    rate = kp * err
    if rates_ff is not None:
        rate = rate + np.asarray(rates_ff, dtype=float)
    rp = math.radians(g.max_rate_roll_pitch_deg_s)
    ry = math.radians(g.max_rate_yaw_deg_s)
    lim = np.array([rp, rp, ry])
    return np.minimum(np.maximum(rate, -lim), lim)


class RateRef:
    def __init__(self, loop: RateLoop) -> None:
        self.loop = loop
        self.integral = np.zeros(3)
        self.last = None
        self.filt = np.zeros(3)

    def update(self, dt_s, rates, demand, saturated=None):
        L = self.loop
        w = np.asarray(rates, dtype=float)
        err = np.asarray(demand, dtype=float) - w
        if self.last is not None and dt_s > 0:
            raw = (w - self.last) / dt_s
            a = 1.0 - math.exp(-2 * math.pi * L.gains.derivative_cutoff_hz * dt_s)
            self.filt = self.filt + a * (raw - self.filt)
        self.last = w
        alpha = L.kp * err + self.integral - L.kd * self.filt
        step = L.ki * err * dt_s
        if saturated is not None:
            step = np.where(np.asarray(saturated) & (err * alpha > 0), 0.0, step)
        lim = L.gains.max_integral_rad_s2
        self.integral = np.minimum(np.maximum(self.integral + step, -lim), lim)
        ix, iy, iz = L.inertia
        gyro = np.array([(iz - iy) * w[1] * w[2], (ix - iz) * w[2] * w[0],
                         (iy - ix) * w[0] * w[1]])
        return L.inertia * alpha + gyro


# ---- the comparisons ------------------------------------------------------------------------
CONFIG = load_pid_config()
PARAMS = load_vehicle()
CASCADES = ("onboard", "offboard_motors", "offboard_attitude")
N = 3000


def _same(a, b) -> bool:
    """Bit for bit (NaN equal to NaN, -0.0 unlike 0.0)."""
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _vec(rng, scale):
    """A 3-vector on a log-uniform scale, sometimes with exact zeros (signed)."""
    v = rng.normal(size=3) * 10 ** rng.uniform(-3, math.log10(scale))
    if rng.random() < 0.1:
        v[rng.integers(3)] = -0.0 if rng.random() < 0.5 else 0.0
    return v


def _quat(rng):
    q = rng.normal(size=4)
    return q / np.linalg.norm(q)


@pytest.mark.parametrize("cascade", CASCADES)
def test_position_loop_is_bit_identical(cascade):
    rng = np.random.default_rng(1)
    g = getattr(CONFIG, cascade).position
    loop = PositionLoop(g)
    for _ in range(N):
        target = PositionTarget(None if rng.random() < 0.1 else _vec(rng, 50.0),
                                _vec(rng, 30.0), float(rng.uniform(-3, 3)))
        pos = _vec(rng, 50.0)
        assert _same(loop.update(pos, target), position_ref(g, pos, target))


@pytest.mark.parametrize("cascade", CASCADES)
def test_velocity_loop_is_bit_identical(cascade):
    rng = np.random.default_rng(2)
    loop = VelocityLoop(getattr(CONFIG, cascade).velocity, PARAMS)
    integral = np.zeros(3)
    for k in range(N):
        if k % 200 == 0:
            loop.reset()
            integral = np.zeros(3)
        args = (float(rng.choice([0.02, 0.004, 0.0, rng.uniform(0, 0.1)])), _vec(rng, 20.0),
                _vec(rng, 25.0), float(rng.uniform(-4, 4)),
                None if rng.random() < 0.3 else _vec(rng, 15.0))
        got = loop.update(*args)
        quat, thrust, sat, integral = velocity_ref(loop, integral, *args)
        assert _same(got.quaternion, quat) and _same(got.thrust_n, thrust)
        assert got.tilt_saturated == sat and _same(loop.integral_mps2, integral)


@pytest.mark.parametrize("cascade", ("onboard", "offboard_motors"))
def test_attitude_loop_is_bit_identical(cascade):
    rng = np.random.default_rng(3)
    g = getattr(CONFIG, cascade).attitude
    loop = AttitudeLoop(g)
    for _ in range(N):
        q, qd = _quat(rng), _quat(rng)
        ff = None if rng.random() < 0.5 else _vec(rng, 10.0)
        assert _same(loop.update(q, qd, ff), attitude_ref(g, q, qd, ff))


@pytest.mark.parametrize("cascade", ("onboard", "offboard_motors"))
def test_rate_loop_is_bit_identical(cascade):
    rng = np.random.default_rng(4)
    loop = RateLoop(getattr(CONFIG, cascade).rate, PARAMS)
    ref = RateRef(loop)
    for k in range(N):
        if k % 300 == 0:
            loop.reset()
            ref = RateRef(loop)
        dt = float(rng.choice([0.02, 0.004, 0.0, rng.uniform(0, 0.1)]))
        w, dem = _vec(rng, 20.0), _vec(rng, 20.0)
        sat = None if rng.random() < 0.3 else rng.random(3) < 0.5
        assert _same(loop.update(dt, w, dem, sat), ref.update(dt, w, dem, sat))
        assert _same(loop.integral_rad_s2, ref.integral)
