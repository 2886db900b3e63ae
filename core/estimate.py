"""What a controller knows of the vehicle: the state estimate (NED / FRD)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _vec(n: int):
    return field(default_factory=lambda: np.zeros(n))


@dataclass(frozen=True)
class StateEstimate:
    """What a controller knows of the vehicle (from sensors or telemetry), NED / FRD.

    ``quaternion`` is ``[w, x, y, z]`` body FRD -> earth NED, ``euler_rad`` the same attitude
    as Z-Y-X ``[roll, pitch, yaw]`` (``core.rotations``); ``motor_speed_rad_s`` is None where
    the rotor speeds are not measured (most telemetry)."""

    t_s: float
    position_ned_m: np.ndarray = _vec(3)
    velocity_ned_mps: np.ndarray = _vec(3)
    quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    euler_rad: np.ndarray = _vec(3)  # roll, pitch, yaw
    rates_frd_rad_s: np.ndarray = _vec(3)
    motor_speed_rad_s: np.ndarray | None = None


__all__ = ["StateEstimate"]
