"""The project's one rotations module: Euler angles, quaternions, matrices, attitude errors.

Conventions (every function here, no exceptions)
------------------------------------------------
* Frames: earth **NED** (north, east, down), body **FRD** (forward, right, down).  The seed's
  own NWU / FLU frames are converted in ``links.frames`` (a reflection, before or after these).
* Euler angles: ``[roll, pitch, yaw]`` in radians, the aerospace Z-Y-X sequence: body-to-earth
  ``R = Rz(yaw) Ry(pitch) Rx(roll)``; pitch in [-pi/2, pi/2], roll and yaw in (-pi, pi].  In
  scipy's words: ``Rotation.from_euler("ZYX", [yaw, pitch, roll])`` (intrinsic, yaw first).
* Quaternions: **scalar first** ``[w, x, y, z]``, Hamilton product, rotating body FRD vectors
  into earth NED: ``v_ned = q * v_frd * q^-1``.  (scipy is scalar *last*: ``[x, y, z, w]``.)
  ``q`` and ``-q`` are the same attitude: compare attitudes with :func:`quat_angle_between`
  (the angle of ``a^-1 b``), never element by element.
* Matrices: ``(..., 3, 3)``, body FRD -> earth NED (``v_ned = R @ v_frd``); their transpose
  takes earth vectors into the body.
* Body rates ``[p, q, r]``: the body's angular velocity relative to the earth, in body axes.

Three variants
--------------
* **numpy** (no suffix): array arguments with a trailing axis of 3 or 4 (or ``(3, 3)``), which
  broadcast over any leading (batch) axes.
* **scalar** (``_scalar``): Python floats in, tuples of floats out -- for the per-step
  controller paths, where a numpy call on a 4-vector costs more than the arithmetic.
* **compiled** (``_nb``): the scalar functions compiled with numba (``cache=True``, no
  fastmath: the same IEEE operations in the same order) for ``@njit`` kernels such as
  ``fnn.kernels._fused_step``.

The formulas are written once, in the scalar functions, where the compiled variants need them,
and the numpy ones follow the same operation order: arithmetic-only functions (the attitude
error, quaternion products) agree to the bit; where sin / cos / atan2 enter, numpy's, libm's
and LLVM's implementations may differ in the last bit.  ``tests/test_rotations.py`` checks all of
them against ``scipy.spatial.transform.Rotation`` (the independent reference).
"""

from __future__ import annotations

import math

import numpy as np

_CONJ = np.array([1.0, -1.0, -1.0, -1.0])


# ---- angles -----------------------------------------------------------------------------------
def wrap_pi(angle_rad: np.ndarray | float) -> np.ndarray | float:
    """Wrap angles to [-pi, pi) (radians; arrays element-wise)."""
    return (np.asarray(angle_rad) + np.pi) % (2 * np.pi) - np.pi


def wrap_pi_scalar(angle_rad: float) -> float:
    """:func:`wrap_pi` of one float, as a float."""
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


# ---- Euler <-> quaternion ---------------------------------------------------------------------
def euler_to_quat(euler_rad: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler ``[roll, pitch, yaw]`` (rad, NED/FRD) -> quaternion ``[w, x, y, z]``
    (scalar first, body FRD -> earth NED).  Trailing axis 3 -> 4, leading axes broadcast."""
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


def euler_to_quat_scalar(roll: float, pitch: float, yaw: float) -> tuple[float, float, float,
                                                                          float]:
    """:func:`euler_to_quat` of three floats (rad) -> ``(w, x, y, z)``."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """Quaternion ``[w, x, y, z]`` (scalar first, body FRD -> earth NED; unit norm assumed)
    -> Z-Y-X Euler ``[roll, pitch, yaw]`` in radians.  At pitch = +-90 deg (gimbal lock) roll
    and yaw are not separable; the split returned is then arbitrary but consistent."""
    q = np.asarray(q, dtype=float)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)


def quat_to_euler_scalar(w: float, x: float, y: float, z: float) -> tuple[float, float, float]:
    """:func:`quat_to_euler` of four floats -> ``(roll, pitch, yaw)`` (rad)."""
    return (math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
            math.asin(min(max(2 * (w * y - z * x), -1.0), 1.0)),
            math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


# ---- quaternion <-> matrix, Euler -> matrix ---------------------------------------------------
def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Quaternion ``[w, x, y, z]`` (unit, body FRD -> earth NED) -> rotation matrix
    ``(..., 3, 3)`` taking body vectors to earth ones."""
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


def quat_to_matrix_normalised(q) -> np.ndarray:
    """:func:`quat_to_matrix` of one quaternion, normalised first (scalar arithmetic, a
    ``(3, 3)`` array out): for a quaternion read from a sensor or a link."""
    w, x, y, z = q.tolist() if isinstance(q, np.ndarray) else (float(c) for c in q)
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def euler_to_matrix(euler_rad: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler ``[roll, pitch, yaw]`` (rad) -> body-to-earth ``Rz(yaw) Ry(pitch) Rx(roll)``,
    ``(..., 3, 3)``."""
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


def matrix_to_quat(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrix ``(..., 3, 3)`` (body -> earth) -> unit quaternion ``[w, x, y, z]``
    with ``w >= 0`` (Shepperd's method: the largest of w, x, y, z is computed from the
    diagonal, the others from the off-diagonal sums, so no branch loses precision)."""
    m = np.asarray(matrix, dtype=float)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    # 4 w^2, 4 x^2, 4 y^2, 4 z^2 (each = 1 + the signed diagonal sum)
    cand = np.stack([1 + trace, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22,
                     1 - m00 - m11 + m22], axis=-1)
    k = np.argmax(cand, axis=-1)
    s = 2.0 * np.sqrt(np.maximum(np.take_along_axis(cand, k[..., None], -1)[..., 0], 1e-300))
    d21, d02, d10 = m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], \
        m[..., 1, 0] - m[..., 0, 1]
    s01, s02, s12 = m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], \
        m[..., 1, 2] + m[..., 2, 1]
    q = np.stack([
        np.choose(k, [s / 4, d21 / s, d02 / s, d10 / s]),
        np.choose(k, [d21 / s, s / 4, s01 / s, s02 / s]),
        np.choose(k, [d02 / s, s01 / s, s / 4, s12 / s]),
        np.choose(k, [d10 / s, s02 / s, s12 / s, s / 4]),
    ], axis=-1)
    q = np.where(q[..., :1] < 0, -q, q)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def matrix_to_euler(matrix: np.ndarray) -> np.ndarray:
    """Rotation matrix ``(..., 3, 3)`` (body -> earth) -> Z-Y-X Euler ``[roll, pitch, yaw]``."""
    m = np.asarray(matrix, dtype=float)
    roll = np.arctan2(m[..., 2, 1], m[..., 2, 2])
    pitch = np.arcsin(np.clip(-m[..., 2, 0], -1.0, 1.0))
    yaw = np.arctan2(m[..., 1, 0], m[..., 0, 0])
    return np.stack([roll, pitch, yaw], axis=-1)


# ---- quaternion algebra -----------------------------------------------------------------------
def quat_multiply(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product ``a * b`` of scalar-first quaternions (``a`` after ``b``: the rotation
    ``b`` first, then ``a``, for body -> earth quaternions composed as earth <- a <- b)."""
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
    """Conjugate ``[w, -x, -y, -z]`` (the inverse of a unit quaternion)."""
    return np.asarray(q, dtype=float) * _CONJ


def quat_angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, 0..pi) of ``a^-1 * b``: a sign-safe comparison of attitudes
    (``q`` and ``-q`` are 0 apart)."""
    d = quat_multiply(quat_conjugate(a), b)
    return 2 * np.arccos(np.clip(np.abs(d[..., 0]), 0.0, 1.0))


# ---- attitude error ---------------------------------------------------------------------------
def attitude_error(q: np.ndarray, q_demand: np.ndarray) -> np.ndarray:
    """Body-frame (FRD) attitude error taking ``q`` to ``q_demand``: ``2 x`` the vector part of
    ``q^-1 * q_demand``, sign chosen for the shorter way (``w >= 0``).  For small errors it is
    the rotation vector (rad); it is exactly ``2 sin(angle / 2) * axis``.  Trailing axis 4 ->
    3, leading axes broadcast."""
    q = np.asarray(q, dtype=float)
    qd = np.asarray(q_demand, dtype=float)
    aw, ax, ay, az = q[..., 0], -q[..., 1], -q[..., 2], -q[..., 3]
    bw, bx, by, bz = qd[..., 0], qd[..., 1], qd[..., 2], qd[..., 3]
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    k = np.where(w >= 0, 2.0, -2.0)
    return np.stack([k * x, k * y, k * z], axis=-1)


def attitude_error_scalar(q, q_demand) -> tuple[float, float, float]:
    """:func:`attitude_error` of two 4-sequences of floats -> ``(ex, ey, ez)``."""
    aw, ax, ay, az = q
    bw, bx, by, bz = q_demand
    ax, ay, az = -ax, -ay, -az
    w = aw * bw - ax * bx - ay * by - az * bz
    k = 2.0 if w >= 0 else -2.0
    return (k * (aw * bx + ax * bw + ay * bz - az * by),
            k * (aw * by - ax * bz + ay * bw + az * bx),
            k * (aw * bz + ax * by - ay * bx + az * bw))


def thrust_attitude_scalar(fx: float, fy: float, fz: float, yaw: float
                           ) -> tuple[float, float, float, float]:
    """The attitude ``(w, x, y, z)`` whose body -z axis points along the thrust vector
    ``(fx, fy, fz)`` (NED, N) with heading ``yaw`` (rad): Z-Y-X Euler with the body z axis
    ``R e3 = (c psi s th c ph + s psi s ph, s psi s th c ph - c psi s ph, c th c ph)`` = minus
    the thrust direction.  (A zero thrust vector is taken as 1e-9 N long.)"""
    n = max(math.sqrt(fx * fx + fy * fy + fz * fz), 1e-9)
    b0, b1, b2 = -fx / n, -fy / n, -fz / n
    c, s = math.cos(yaw), math.sin(yaw)
    roll = math.asin(min(max(s * b0 - c * b1, -1.0), 1.0))
    pitch = math.atan2(c * b0 + s * b1, b2)
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def tilt_rad(q) -> float:
    """Angle (rad) between the body z axis and the vertical, of quaternion ``q``."""
    q1, q2 = float(q[1]), float(q[2])
    return math.acos(min(max(1.0 - 2.0 * (q1 ** 2 + q2 ** 2), -1.0), 1.0))


# ---- Euler rates <-> body rates ---------------------------------------------------------------
def euler_rates_to_body_rates(euler_rad: np.ndarray, euler_rates: np.ndarray) -> np.ndarray:
    """Z-Y-X Euler angle rates ``[roll', pitch', yaw']`` at attitude ``euler_rad`` -> body
    angular velocity ``[p, q, r]`` (the same frame family: NED/FRD in, FRD out; the seed's
    NWU/FLU in, FLU out)."""
    e = np.asarray(euler_rad, dtype=float)
    d = np.asarray(euler_rates, dtype=float)
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, sp = np.cos(e[..., 1]), np.sin(e[..., 1])
    p = d[..., 0] - sp * d[..., 2]
    q = cr * d[..., 1] + sr * cp * d[..., 2]
    r = -sr * d[..., 1] + cr * cp * d[..., 2]
    return np.stack([p, q, r], axis=-1)


def body_rates_to_euler_rates(euler_rad: np.ndarray, body_rates: np.ndarray) -> np.ndarray:
    """The inverse of :func:`euler_rates_to_body_rates` (singular at pitch = +-90 deg)."""
    e = np.asarray(euler_rad, dtype=float)
    w = np.asarray(body_rates, dtype=float)
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, tp = np.cos(e[..., 1]), np.tan(e[..., 1])
    p, q, r = w[..., 0], w[..., 1], w[..., 2]
    roll_dot = p + sr * tp * q + cr * tp * r
    pitch_dot = cr * q - sr * r
    yaw_dot = (sr * q + cr * r) / cp
    return np.stack([roll_dot, pitch_dot, yaw_dot], axis=-1)


# ---- compiled variants ------------------------------------------------------------------------
#: ``<name>_nb`` -> the scalar function numba compiles; made on first access (PEP 562), so a
#: process that uses none of them never imports numba (sitl_plant.native)
_COMPILED = {
    "euler_to_quat_nb": euler_to_quat_scalar,
    "quat_to_euler_nb": quat_to_euler_scalar,
    "attitude_error_nb": attitude_error_scalar,
    "thrust_attitude_nb": thrust_attitude_scalar,
    "wrap_pi_nb": wrap_pi_scalar,
}


def __getattr__(name: str):
    scalar = _COMPILED.get(name)
    if scalar is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    from numba import njit

    from core import compile_notice

    compile_notice.kernels_imported()
    compiled = globals()[name] = njit(cache=True)(scalar)
    return compiled

#: the ``_nb`` variants are not in ``__all__``: a star import would compile them
__all__ = [
    "attitude_error", "attitude_error_scalar", "body_rates_to_euler_rates",
    "euler_rates_to_body_rates", "euler_to_matrix", "euler_to_quat", "euler_to_quat_scalar",
    "matrix_to_euler", "matrix_to_quat", "quat_angle_between", "quat_conjugate",
    "quat_multiply", "quat_to_euler", "quat_to_euler_scalar", "quat_to_matrix",
    "quat_to_matrix_normalised", "thrust_attitude_scalar", "tilt_rad", "wrap_pi",
    "wrap_pi_scalar",
]
