"""Setpoint limits: the vehicle's configured angle, rate, speed and thrust limits (PX4's
``MC_*RATE_MAX``, ``MPC_TILTMAX_AIR``, ``MPC_XY_VEL_MAX``, ``MPC_Z_VEL_MAX_UP`` / ``_DN``,
``MPC_THR_MAX`` parameters) and the clipping of offboard setpoints to them.

The tilt of an attitude quaternion (body FRD -> NED) is the angle between the body's z axis and
the vertical; a quaternion tilted further is split into its tilt and its heading
(``q = q_tilt * q_yaw``) and the tilt rotation's angle reduced to the limit, keeping its axis and
the heading.  Horizontal speed is limited by its norm (direction kept), vertical speed by the
climb and descent limits separately.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SetpointLimits:
    roll_rate_rad_s: float = math.radians(220.0)
    pitch_rate_rad_s: float = math.radians(220.0)
    yaw_rate_rad_s: float = math.radians(200.0)
    tilt_rad: float = math.radians(45.0)
    horizontal_speed_mps: float = 12.0
    climb_speed_mps: float = 3.0
    descent_speed_mps: float = 1.5
    thrust_max: float = 1.0

    @classmethod
    def from_params(cls, param: Callable[[str], float]) -> SetpointLimits:
        return cls(math.radians(param("MC_ROLLRATE_MAX")), math.radians(param("MC_PITCHRATE_MAX")),
                   math.radians(param("MC_YAWRATE_MAX")), math.radians(param("MPC_TILTMAX_AIR")),
                   param("MPC_XY_VEL_MAX"), param("MPC_Z_VEL_MAX_UP"), param("MPC_Z_VEL_MAX_DN"),
                   param("MPC_THR_MAX"))


def tilt_rad(q: np.ndarray) -> float:
    """Angle between the body z axis and the NED down axis of a unit quaternion [w, x, y, z]."""
    w, x, y, z = (float(v) for v in q)
    c = 1.0 - 2.0 * (x * x + y * y)
    return math.acos(min(max(c, -1.0), 1.0))


def _mul(a, b) -> np.ndarray:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return np.array([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw])


def clip_tilt(q: np.ndarray, max_tilt_rad: float) -> tuple[np.ndarray, bool]:
    """``q`` with its tilt reduced to ``max_tilt_rad`` (heading kept), and whether it changed."""
    theta = tilt_rad(q)
    if theta <= max_tilt_rad:
        return q, False
    w, x, y, z = (float(v) for v in q)
    # body z axis in NED: third column of R(q)
    zb = np.array([2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)])
    axis = np.cross([0.0, 0.0, 1.0], zb)
    n = float(np.linalg.norm(axis))
    axis = np.array([1.0, 0.0, 0.0]) if n < 1e-12 else axis / n
    half = 0.5 * theta
    q_tilt = np.concatenate([[math.cos(half)], math.sin(half) * axis])
    q_tilt_inv = q_tilt * np.array([1.0, -1.0, -1.0, -1.0])
    q_yaw = _mul(q_tilt_inv, q)
    half = 0.5 * max_tilt_rad
    q_new = _mul(np.concatenate([[math.cos(half)], math.sin(half) * axis]), q_yaw)
    return q_new / np.linalg.norm(q_new), True


def clip_rates(rates: np.ndarray, lim: SetpointLimits) -> tuple[np.ndarray, bool]:
    top = np.array([lim.roll_rate_rad_s, lim.pitch_rate_rad_s, lim.yaw_rate_rad_s])
    out = np.clip(rates, -top, top)
    return out, bool(np.any(out != rates))


def clip_velocity(vel: np.ndarray, lim: SetpointLimits) -> tuple[np.ndarray, bool]:
    """NED velocity with the horizontal norm and the climb / descent speeds limited."""
    out = np.array(vel, dtype=float)
    h = math.hypot(out[0], out[1])
    changed = False
    if h > lim.horizontal_speed_mps:
        out[:2] *= lim.horizontal_speed_mps / h
        changed = True
    vz = min(max(out[2], -lim.climb_speed_mps), lim.descent_speed_mps)
    if vz != out[2]:
        out[2] = vz
        changed = True
    return out, changed
