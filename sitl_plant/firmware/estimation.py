"""The on-board estimator: what the vehicle's own loops (rate, attitude, position hold) fly on.

A complementary filter over the simulated sensors, never the truth:

* attitude: the gyro (less its estimated bias) integrated every on-board tick, pulled towards
  each new motion-capture attitude by ``attitude_gain`` of the error rotation, the error also
  driving the gyro-bias estimate (``bias_gain``), a Mahony-style observer;
* position and velocity: the specific force rotated to NED plus gravity, integrated every tick,
  corrected at each motion-capture sample by a second-order observer of natural frequency
  ``position_wn_rad_s`` (``p += 2 zeta wn dt e``, ``v += wn^2 dt e``);
* rates: gyro less bias; motor speeds: the motor-speed sensor.

Health (``health()``): the last innovations against gates (``position_gate_m``,
``attitude_gate_rad``) as ESTIMATOR_STATUS's ratios; the position is good while the
position ratio is < 1 and a motion-capture sample came within ``timeout_s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.estimate import StateEstimate
from core.rotations import quat_to_euler_scalar, quat_to_matrix_normalised
from sitl_plant.sensors import ImuReading, MocapReading


@dataclass(frozen=True)
class EstimatorConfig:
    attitude_gain: float = 0.1
    bias_gain: float = 0.002
    position_wn_rad_s: float = 12.0
    position_zeta: float = 0.8
    position_gate_m: float = 0.5
    attitude_gate_rad: float = 0.1
    timeout_s: float = 0.5


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def _small_rotation(v: np.ndarray) -> np.ndarray:
    """The unit quaternion of the rotation vector ``v`` (rad)."""
    angle = float(np.linalg.norm(v))
    if angle < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    s = math.sin(angle / 2) / angle
    return np.array([math.cos(angle / 2), v[0] * s, v[1] * s, v[2] * s])


class OnboardEstimator:
    def __init__(self, config: EstimatorConfig, gravity_mps2: float) -> None:
        self.config = config
        self.gravity_mps2 = float(gravity_mps2)
        self.q = np.array([1.0, 0.0, 0.0, 0.0])
        self.p = np.zeros(3)
        self.v = np.zeros(3)
        self.gyro_bias = np.zeros(3)
        self.rates = np.zeros(3)
        self.motor_speed = np.zeros(4)
        self._t: float | None = None
        self._mocap_t: float | None = None
        self.position_innovation_m = 0.0
        self.attitude_innovation_rad = 0.0
        self.t_s = 0.0

    def initialise(self, t_s: float, mocap: MocapReading) -> None:
        self.q = np.array(mocap.quaternion, dtype=float)
        self.p = np.array(mocap.position_ned_m, dtype=float)
        self.v = np.zeros(3)
        self._t = t_s
        self._mocap_t = mocap.t_s
        self.t_s = t_s

    def update(self, t_s: float, imu: ImuReading, mocap: MocapReading,
               motor_speed_rad_s: np.ndarray) -> None:
        """One on-board tick ending at ``t_s`` with the sensors' latest readings."""
        if self._t is None:
            self.initialise(t_s, mocap)
        dt = t_s - self._t
        self._t = t_s
        self.t_s = t_s
        c = self.config
        # predict
        w = np.asarray(imu.gyro_frd_rad_s, dtype=float) - self.gyro_bias
        self.rates = w
        if dt > 0:
            self.q = _qmul(self.q, _small_rotation(w * dt))
            self.q /= np.linalg.norm(self.q)
            rot = quat_to_matrix_normalised(self.q)
            acc = rot @ np.asarray(imu.accel_frd_mps2, dtype=float)
            acc[2] += self.gravity_mps2
            self.p = self.p + self.v * dt + 0.5 * acc * dt * dt
            self.v = self.v + acc * dt
        self.motor_speed = np.asarray(motor_speed_rad_s, dtype=float)
        # correct on a new motion-capture sample
        if mocap.t_s != self._mocap_t:
            dt_m = mocap.t_s - self._mocap_t if self._mocap_t is not None else 0.0
            self._mocap_t = mocap.t_s
            qm = np.asarray(mocap.quaternion, dtype=float)
            qe = _qmul(np.array([self.q[0], -self.q[1], -self.q[2], -self.q[3]]), qm)
            if qe[0] < 0:
                qe = -qe
            e_att = 2.0 * qe[1:]  # body-frame error rotation (small angle)
            self.attitude_innovation_rad = float(np.linalg.norm(e_att))
            self.q = _qmul(self.q, _small_rotation(c.attitude_gain * e_att))
            self.q /= np.linalg.norm(self.q)
            if dt_m > 0:
                self.gyro_bias = self.gyro_bias - c.bias_gain * e_att / dt_m
            e_pos = np.asarray(mocap.position_ned_m, dtype=float) - self.p
            self.position_innovation_m = float(np.linalg.norm(e_pos))
            if dt_m > 0:
                wn, z = c.position_wn_rad_s, c.position_zeta
                self.p = self.p + 2 * z * wn * dt_m * e_pos
                self.v = self.v + wn * wn * dt_m * e_pos

    def estimate(self, t_s: float) -> StateEstimate:
        w, x, y, z = self.q.tolist()
        return StateEstimate(t_s=t_s, position_ned_m=self.p.copy(),
                             velocity_ned_mps=self.v.copy(), quaternion=self.q.copy(),
                             euler_rad=np.array(quat_to_euler_scalar(w, x, y, z)),
                             rates_frd_rad_s=self.rates.copy(),
                             motor_speed_rad_s=self.motor_speed.copy())

    def health(self) -> tuple[bool, float, float]:
        """(position good, position ratio, attitude ratio)."""
        c = self.config
        pos_ratio = self.position_innovation_m / c.position_gate_m
        att_ratio = self.attitude_innovation_rad / c.attitude_gate_rad
        fresh = self._mocap_t is not None and self.t_s - self._mocap_t <= c.timeout_s
        return fresh and pos_ratio < 1.0 and att_ratio < 1.0, pos_ratio, att_ratio
