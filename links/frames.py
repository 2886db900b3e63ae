"""Frame conventions: the one place where the seed's frames meet MAVLink's.

Conventions
-----------
* Seed (thesis) earth frame: x north, y **west**, z **up** ("NWU").
* Seed body frame: x forward, y left, z up ("FLU").
* Everything the project shows or accepts: earth **NED** (north, east, down) and body **FRD**
  (forward, right, down), as MAVLink does.

The two are related by the reflection F = diag(1, -1, -1) applied to both frames, so a thesis
rotation R (body FLU -> earth NWU) becomes F R F (body FRD -> earth NED).  For the seed's
Z-Y-X Euler sequence, R = Rz(psi) Ry(theta) Rx(phi) and F Rz(psi) F = Rz(-psi),
F Ry(theta) F = Ry(-theta), F Rx(phi) F = Rx(phi), hence exactly:

    roll_frd = phi,   pitch_frd = -theta,   yaw_ned = -psi
    north = x,        east = -y,            down = -z

Quaternions are scalar-first ``[w, x, y, z]`` and rotate body FRD vectors into earth NED.
All functions accept a trailing axis of size 3 (or 4) and broadcast over leading axes.
"""

from __future__ import annotations

import numpy as np

_FLIP = np.array([1.0, -1.0, -1.0])


def thesis_to_ned(vec_nwu: np.ndarray) -> np.ndarray:
    """Earth vector, seed NWU (x north, y west, z up) -> NED."""
    return np.asarray(vec_nwu, dtype=float) * _FLIP


def ned_to_thesis(vec_ned: np.ndarray) -> np.ndarray:
    """Earth vector, NED -> seed NWU (x north, y west, z up)."""
    return np.asarray(vec_ned, dtype=float) * _FLIP


def flu_to_frd(vec_flu: np.ndarray) -> np.ndarray:
    """Body vector, seed FLU (x forward, y left, z up) -> FRD (forward, right, down)."""
    return np.asarray(vec_flu, dtype=float) * _FLIP


def frd_to_flu(vec_frd: np.ndarray) -> np.ndarray:
    """Body vector, FRD -> seed FLU."""
    return np.asarray(vec_frd, dtype=float) * _FLIP


def thesis_euler_to_ned(euler_thesis_rad: np.ndarray) -> np.ndarray:
    """Seed Euler angles [phi, theta, psi] (NWU/FLU) -> [roll, pitch, yaw] (NED/FRD), radians."""
    return np.asarray(euler_thesis_rad, dtype=float) * _FLIP


def ned_euler_to_thesis(euler_ned_rad: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] (NED/FRD) -> seed [phi, theta, psi] (NWU/FLU), radians."""
    return np.asarray(euler_ned_rad, dtype=float) * _FLIP


def euler_to_quat(euler_rad: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler [roll, pitch, yaw] (radians) -> quaternion [w, x, y, z], body -> earth."""
    e = np.asarray(euler_rad, dtype=float)
    hr, hp, hy = e[..., 0] / 2, e[..., 1] / 2, e[..., 2] / 2
    cr, sr, cp, sp, cy, sy = np.cos(hr), np.sin(hr), np.cos(hp), np.sin(hp), np.cos(hy), np.sin(hy)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """Quaternion [w, x, y, z] (body -> earth) -> Z-Y-X Euler [roll, pitch, yaw] in radians."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """Quaternion [w, x, y, z] -> rotation matrix (..., 3, 3) taking body vectors to earth."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
        ],
        axis=-2,
    )


def euler_to_dcm(euler_rad: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler [roll, pitch, yaw] -> body-to-earth matrix Rz(yaw) Ry(pitch) Rx(roll)."""
    e = np.asarray(euler_rad, dtype=float)
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, sp = np.cos(e[..., 1]), np.sin(e[..., 1])
    cy, sy = np.cos(e[..., 2]), np.sin(e[..., 2])
    return np.stack(
        [
            np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], -1),
            np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], -1),
            np.stack([-sp, cp * sr, cp * cr], -1),
        ],
        axis=-2,
    )


def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a * b of scalar-first quaternions."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    aw, ax, ay, az = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    bw, bx, by, bz = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """Conjugate (inverse for unit quaternions)."""
    return np.asarray(q, dtype=float) * np.array([1.0, -1.0, -1.0, -1.0])


def quat_angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (radians, 0..pi) of a^-1 * b: a sign-safe comparison of attitudes."""
    d = quat_multiply(quat_conjugate(a), b)
    return 2 * np.arccos(np.clip(np.abs(d[..., 0]), 0.0, 1.0))


def euler_rates_to_body_rates(euler_rad: np.ndarray, euler_rates: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angle rates -> body angular velocity [p, q, r] (same frame family)."""
    e = np.asarray(euler_rad, dtype=float)
    d = np.asarray(euler_rates, dtype=float)
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, sp = np.cos(e[..., 1]), np.sin(e[..., 1])
    p = d[..., 0] - sp * d[..., 2]
    q = cr * d[..., 1] + sr * cp * d[..., 2]
    r = -sr * d[..., 1] + cr * cp * d[..., 2]
    return np.stack([p, q, r], axis=-1)


def wrap_pi(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi
