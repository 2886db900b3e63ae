"""The ground station's state estimate, built only from what arrives over the link.

Inputs are decoded MAVLink messages (read by attribute, as pymavlink delivers them):
LOCAL_POSITION_NED (the motion-capture position), ATTITUDE / ATTITUDE_QUATERNION (attitude and
rates), HIGHRES_IMU (gyro).  Velocity is differentiated from the position stream on the vehicle's
sample timestamps (not arrival times, so link jitter does not enter it) and lightly low-pass
filtered.  With ``predict`` on, the position is propagated forward by its age (time since the
vehicle sampled it, through the TIMESYNC clock offset) plus the uplink delay, so the command is
computed for the state it will meet on arrival (the attitude only with ``predict_attitude``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.estimate import StateEstimate
from core.rotations import euler_to_quat, euler_to_quat_scalar, quat_to_euler


@dataclass(frozen=True)
class EstimatorConfig:
    velocity_filter_s: float = 0.01  # first-order smoothing of the differentiated position
    predict: bool = True
    #: also extrapolate the attitude by the rates.  Off by default: measured on the constant
    #: crosswind (docs/RESULTS.md), extrapolating attitude with delayed rates acts as a lead
    #: with high-frequency gain and halved the PID's flyable latency in offboard-motors
    #: (75 ms instead of 125 ms); predicting position and velocity only keeps 125 ms.
    predict_attitude: bool = False
    uplink_delay_s: float = 0.0  # added to the measured age when predicting
    velocity_source: str = "position"  # or "vehicle" (LOCAL_POSITION_NED vx, vy, vz)


class StateEstimator:
    """Keeps the latest position, velocity, attitude and rates in the vehicle's time base."""

    def __init__(self, config: EstimatorConfig | None = None) -> None:
        self.config = config or EstimatorConfig()
        self.reset()

    def reset(self) -> None:
        self._pos = None
        self._pos_t = None
        self._vel = np.zeros(3)
        self._vehicle_vel = np.zeros(3)
        self._euler = np.zeros(3)
        self._rates = np.zeros(3)
        self._att_t = None
        self.samples = 0
        #: vehicle time minus ground time (s), from TIMESYNC; None until measured
        self.clock_offset_s: float | None = None
        self._best_rtt_s = math.inf

    # ---- inputs ---------------------------------------------------------------------------
    def on_local_position(self, msg) -> None:
        t = msg.time_boot_ms * 1e-3
        x, y, z = float(msg.x), float(msg.y), float(msg.z)
        p = np.array([x, y, z])
        self._vehicle_vel = np.array([msg.vx, msg.vy, msg.vz], dtype=float)
        if self._pos is not None and self._pos_t is not None and t > self._pos_t:
            # the filtered difference per axis on floats, in the array code's order
            # (bit-identical, tests/test_estimator.py)
            dt = t - self._pos_t
            k = self.config.velocity_filter_s
            alpha = dt / (k + dt) if k > 0 else 1.0
            (x0, y0, z0), (u, v, w) = self._pos.tolist(), self._vel.tolist()
            self._vel = np.array([u + alpha * ((x - x0) / dt - u),
                                  v + alpha * ((y - y0) / dt - v),
                                  w + alpha * ((z - z0) / dt - w)])
        if self._pos_t is None or t >= self._pos_t:
            self._pos, self._pos_t = p, t
            self.samples += 1

    def on_attitude(self, msg) -> None:
        t = msg.time_boot_ms * 1e-3
        if self._att_t is not None and t < self._att_t:
            return  # older than what we have (reordered)
        self._euler = np.array([msg.roll, msg.pitch, msg.yaw], dtype=float)
        self._rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)
        self._att_t = t

    def on_attitude_quaternion(self, msg) -> None:
        t = msg.time_boot_ms * 1e-3
        if self._att_t is not None and t < self._att_t:
            return
        self._euler = quat_to_euler(np.array([msg.q1, msg.q2, msg.q3, msg.q4], dtype=float))
        self._rates = np.array([msg.rollspeed, msg.pitchspeed, msg.yawspeed], dtype=float)
        self._att_t = t

    def on_timesync(self, ground_sent_s: float, vehicle_s: float, ground_now_s: float) -> None:
        """A TIMESYNC reply: keep the offset of the exchange with the smallest round trip."""
        rtt = ground_now_s - ground_sent_s
        if rtt < 0:
            return
        if rtt <= self._best_rtt_s:
            self._best_rtt_s = rtt
            self.clock_offset_s = vehicle_s - (ground_sent_s + rtt / 2)

    def handle(self, msg) -> None:
        """Dispatch a decoded message by type name."""
        kind = msg.get_type()
        if kind == "LOCAL_POSITION_NED":
            self.on_local_position(msg)
        elif kind == "ATTITUDE":
            self.on_attitude(msg)
        elif kind == "ATTITUDE_QUATERNION":
            self.on_attitude_quaternion(msg)

    # ---- output -----------------------------------------------------------------------------
    @property
    def ready(self) -> bool:
        return self._pos is not None and self._att_t is not None

    def age_s(self, ground_now_s: float) -> float:
        """How old the position sample is, in seconds (0 if clocks are not yet synchronised)."""
        if self.clock_offset_s is None or self._pos_t is None:
            return 0.0
        return max(0.0, ground_now_s + self.clock_offset_s - self._pos_t)

    def estimate(self, ground_now_s: float) -> StateEstimate:
        vel = self._vehicle_vel if self.config.velocity_source == "vehicle" else self._vel
        pos = np.zeros(3) if self._pos is None else self._pos
        euler = self._euler
        if self.config.predict:
            h = self.age_s(ground_now_s) + self.config.uplink_delay_s
            pos = pos + vel * h
            if self.config.predict_attitude:
                euler = euler + self._rates * h  # small-angle propagation of the attitude
        return StateEstimate(
            t_s=ground_now_s,
            position_ned_m=pos,
            velocity_ned_mps=vel.copy(),
            quaternion=_quaternion(euler),
            euler_rad=euler,
            rates_frd_rad_s=self._rates.copy(),
        )


def _quaternion(euler_rad: np.ndarray) -> np.ndarray:
    """``euler_to_quat`` of one attitude through its float form (``euler_to_quat_scalar``, the
    same formulas: bit-identical, numpy's float64 sin and cos being the C library's,
    tests/test_estimator.py), ~15x cheaper; numpy's for what ``math`` refuses (infinities)."""
    try:
        return np.array(euler_to_quat_scalar(*euler_rad.tolist()))
    except ValueError:
        return euler_to_quat(euler_rad)
