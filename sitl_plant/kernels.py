"""Compiled (numba) RK4 steps of both models, for one vehicle and for batches.

These are the fast path of ``sitl_plant.integrate.rk4_step``: the same equations written as
scalar code that numba compiles, single-vehicle (``step_n``) and batched over vehicles in
parallel (``step_batch``).  ``tests/test_kernels.py`` checks them against the numpy reference
models to 1e-9.  Parameters travel as a packed float array (``pack_params``) whose layout is
named below.

Performance notes (docs/BENCHMARKS.md, "Plant"): a vehicle's state, the four RK4 stages and the
intermediate states live in tuples of scalars, i.e. in registers, not in scratch arrays; each
right-hand side is inlined into the step.  ``error_model="numpy"`` drops the ZeroDivisionError
checks on every division (IEEE semantics instead; no division here can be by zero for valid
parameters).  No ``fastmath``: results are bit-identical to the earlier array-based kernels.
A batch is parallel over blocks of vehicles: the full model's blocks are copied into a
structure-of-arrays scratch so the step vectorises across vehicles (``BLOCK``); the thesis
model (sin/cos) runs one vehicle at a time in registers.
"""

from __future__ import annotations

import math
import types

import numpy as np
from numba import njit, prange

from core import compile_notice
from sitl_plant import blas_probe
from sitl_plant.kernel_layout import (  # noqa: F401 - the layout, re-exported
    _NP,
    _OFF_P,
    _OFF_U,
    _OFF_W,
    _PARAM_NAMES,
    _ROWS,
    AQUAD,
    ARM,
    BLOCK,
    CORR0,
    CORR_HI,
    CORR_LO,
    DISC,
    DRAG_H,
    DRAG_V,
    DROT,
    FULL_SIZE,
    GAIN,
    GROUND,
    GROUND_DAMPING,
    INFLOW,
    IXX,
    IYY,
    IZZ,
    JR,
    KE,
    KF,
    KV,
    LAW_KF,
    MASS,
    MAXV,
    MAXW,
    N_CORR,
    RHO,
    S1,
    S2,
    S3,
    S4,
    SERIAL_BELOW,
    TF1,
    TF2,
    TF3,
    TF4,
    THESIS_DRAG,
    THESIS_SIZE,
    G,
    pack_params,
)

blas_probe.preload()  # before numba's first dispatch (sitl_plant/blas_probe.py)
compile_notice.kernels_imported()  # a first run's compile says so (core/compile_notice.py)



_OPTS = dict(cache=True, fastmath=False, error_model="numpy", boundscheck=False)


@njit(inline="always", **_OPTS)
def _correction(omega, P):
    """``VehicleParams.thrust_correction_at``: linear between 16 knots, held outside."""
    lo, hi = P[CORR_LO], P[CORR_HI]
    x = (min(max(omega, lo), hi) - lo) / (hi - lo) * (N_CORR - 1)
    i = min(int(x), N_CORR - 2)
    a = P[CORR0 + i]
    return a + (x - i) * (P[CORR0 + i + 1] - a)


@njit(inline="always", **_OPTS)
def _full_rhs(x, u, wind, P):
    """Right-hand side of ``sitl_plant.full.FullModel``: 17-tuple state -> 17-tuple xdot."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    o1, o2, o3, o4 = x[13], x[14], x[15], x[16]
    # third column of body -> NED rotation (thrust direction is -column 2)
    r02 = 2 * (qx * qz + qw * qy)
    r12 = 2 * (qy * qz - qw * qx)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    relx = x[3] - wind[0]
    rely = x[4] - wind[1]
    relz = x[5] - wind[2]
    climb = -r22 * relz  # vertical air-relative speed along the thrust axis
    # motors: (3-65) solved for Omega_dot, speed saturating at 0 .. max; volts 0 .. supply
    gain, ke, aq, maxw, maxv = P[GAIN], P[KE], P[AQUAD], P[MAXW], P[MAXV]
    v1 = min(max(u[0], 0.0), maxv)
    v2 = min(max(u[1], 0.0), maxv)
    v3 = min(max(u[2], 0.0), maxv)
    v4 = min(max(u[3], 0.0), maxv)
    d1 = gain * (v1 - ke * o1 - aq * o1 * o1)
    d2 = gain * (v2 - ke * o2 - aq * o2 * o2)
    d3 = gain * (v3 - ke * o3 - aq * o3 * o3)
    d4 = gain * (v4 - ke * o4 - aq * o4 * o4)
    d1 = 0.0 if (o1 >= maxw and d1 > 0.0) or (o1 <= 0.0 and d1 < 0.0) else d1
    d2 = 0.0 if (o2 >= maxw and d2 > 0.0) or (o2 <= 0.0 and d2 < 0.0) else d2
    d3 = 0.0 if (o3 >= maxw and d3 > 0.0) or (o3 <= 0.0 and d3 < 0.0) else d3
    d4 = 0.0 if (o4 >= maxw and d4 > 0.0) or (o4 <= 0.0 and d4 < 0.0) else d4
    # thrust by the configured law, then axial inflow (momentum theory)
    if P[LAW_KF] > 0.5:
        f1 = P[KF] * o1 * o1
        f2 = P[KF] * o2 * o2
        f3 = P[KF] * o3 * o3
        f4 = P[KF] * o4 * o4
    else:
        s1 = aq * o1 * o1 + ke * o1
        s2 = aq * o2 * o2 + ke * o2
        s3 = aq * o3 * o3 + ke * o3
        s4 = aq * o4 * o4 + ke * o4
        f1 = P[KV] * s1 * s1
        f2 = P[KV] * s2 * s2
        f3 = P[KV] * s3 * s3
        f4 = P[KV] * s4 * s4
    if P[CORR_HI] > P[CORR_LO]:
        f1 += _correction(o1, P)
        f2 += _correction(o2, P)
        f3 += _correction(o3, P)
        f4 += _correction(o4, P)
    f1 *= P[TF1]
    f2 *= P[TF2]
    f3 *= P[TF3]
    f4 *= P[TF4]
    if P[INFLOW] > 0.5:
        rho2a = 2.0 * P[RHO] * P[DISC]
        f1 *= min(max(1.0 - climb / (3.0 * math.sqrt(max(f1, 1e-9) / rho2a)), 0.0), 2.0)
        f2 *= min(max(1.0 - climb / (3.0 * math.sqrt(max(f2, 1e-9) / rho2a)), 0.0), 2.0)
        f3 *= min(max(1.0 - climb / (3.0 * math.sqrt(max(f3, 1e-9) / rho2a)), 0.0), 2.0)
        f4 *= min(max(1.0 - climb / (3.0 * math.sqrt(max(f4, 1e-9) / rho2a)), 0.0), 2.0)
    thrust = 0.0 + f1
    thrust += f2
    thrust += f3
    thrust += f4
    jr, drot = P[JR], P[DROT]
    tz = 0.0 + P[S1] * (drot * o1 * o1 + jr * d1)
    tz += P[S2] * (drot * o2 * o2 + jr * d2)
    tz += P[S3] * (drot * o3 * o3 + jr * d3)
    tz += P[S4] * (drot * o4 * o4 + jr * d4)
    hz = 0.0 - jr * P[S1] * o1
    hz -= jr * P[S2] * o2
    hz -= jr * P[S3] * o3
    hz -= jr * P[S4] * o4
    m = P[MASS]
    half_rho = 0.5 * P[RHO]
    ax = -r02 * thrust / m - half_rho * P[DRAG_H] * abs(relx) * relx / m
    ay = -r12 * thrust / m - half_rho * P[DRAG_H] * abs(rely) * rely / m
    az = -r22 * thrust / m + P[G] - half_rho * P[DRAG_V] * abs(relz) * relz / m
    tx = P[ARM] * (f2 - f4)
    ty = P[ARM] * (f1 - f3)
    ixx, iyy, izz = P[IXX], P[IYY], P[IZZ]
    # tau - w x (I w) - w x h, h = (0, 0, hz)
    dwx = (tx - (wy * izz * wz - wz * iyy * wy) - wy * hz) / ixx
    dwy = (ty - (wz * ixx * wx - wx * izz * wz) + wx * hz) / iyy
    dwz = (tz - (wx * iyy * wy - wy * ixx * wx)) / izz
    if x[2] >= P[GROUND] and az >= 0.0:
        ax = -GROUND_DAMPING * x[3]
        ay = -GROUND_DAMPING * x[4]
        az = -GROUND_DAMPING * x[5]
        dwx = -GROUND_DAMPING * wx
        dwy = -GROUND_DAMPING * wy
        dwz = -GROUND_DAMPING * wz
    return (
        x[3], x[4], x[5], ax, ay, az,
        0.5 * (-qx * wx - qy * wy - qz * wz),
        0.5 * (qw * wx + qy * wz - qz * wy),
        0.5 * (qw * wy - qx * wz + qz * wx),
        0.5 * (qw * wz + qx * wy - qy * wx),
        dwx, dwy, dwz, d1, d2, d3, d4,
    )  # fmt: skip


@njit(inline="always", **_OPTS)
def _thesis_rhs(x, u, wind, P):
    """Right-hand side of ``sitl_plant.thesis.ThesisModel`` (3-90): 16-tuple -> 16-tuple."""
    phi, th, psi = x[6], x[7], x[8]
    maxv = P[MAXV]
    v1 = min(max(u[0], 0.0), maxv)
    v2 = min(max(u[1], 0.0), maxv)
    v3 = min(max(u[2], 0.0), maxv)
    v4 = min(max(u[3], 0.0), maxv)
    q1 = v1 * v1 * P[TF1]
    q2 = v2 * v2 * P[TF2]
    q3 = v3 * v3 * P[TF3]
    q4 = v4 * v4 * P[TF4]
    sum_v2 = 0.0 + q1
    sum_v2 += q2
    sum_v2 += q3
    sum_v2 += q4
    o1, o2, o3, o4 = x[12], x[13], x[14], x[15]
    gain, ke, aq, maxw = P[GAIN], P[KE], P[AQUAD], P[MAXW]
    d1 = gain * (v1 - ke * o1 - aq * o1 * o1)
    d2 = gain * (v2 - ke * o2 - aq * o2 * o2)
    d3 = gain * (v3 - ke * o3 - aq * o3 * o3)
    d4 = gain * (v4 - ke * o4 - aq * o4 * o4)
    d1 = 0.0 if (o1 >= maxw and d1 > 0.0) or (o1 <= 0.0 and d1 < 0.0) else d1
    d2 = 0.0 if (o2 >= maxw and d2 > 0.0) or (o2 <= 0.0 and d2 < 0.0) else d2
    d3 = 0.0 if (o3 >= maxw and d3 > 0.0) or (o3 <= 0.0 and d3 < 0.0) else d3
    d4 = 0.0 if (o4 >= maxw and d4 > 0.0) or (o4 <= 0.0 and d4 < 0.0) else d4
    a = P[KV] * sum_v2 / P[MASS]
    cphi, sphi = math.cos(phi), math.sin(phi)
    cth, sth = math.cos(th), math.sin(th)
    cpsi, spsi = math.cos(psi), math.sin(psi)
    ax = a * (cphi * sth * cpsi + sphi * spsi)
    ay = a * (spsi * sth * cphi - cpsi * sphi)
    az = a * cphi * cth - P[G]
    if P[THESIS_DRAG] > 0.5:
        # wind arrives in NED; the thesis frame is north, west, up
        relx = x[3] - wind[0]
        rely = x[4] + wind[1]
        relz = x[5] + wind[2]
        hr = 0.5 * P[RHO] / P[MASS]
        ax -= hr * P[DRAG_H] * abs(relx) * relx
        ay -= hr * P[DRAG_H] * abs(rely) * rely
        az -= hr * P[DRAG_V] * abs(relz) * relz
    lkv = P[ARM] * P[KV]
    w1, w2, w3, w4 = x[12], x[13], x[14], x[15]
    dphi = lkv / P[IXX] * (q2 - q4)
    dth = lkv / P[IYY] * (q3 - q1)
    dpsi = P[JR] / P[IZZ] * (d1 - d2 + d3 - d4) + P[DROT] / P[IZZ] * (
        w1 * w1 - w2 * w2 + w3 * w3 - w4 * w4
    )
    if x[2] <= -P[GROUND] and az <= 0.0:
        ax = -GROUND_DAMPING * x[3]
        ay = -GROUND_DAMPING * x[4]
        az = -GROUND_DAMPING * x[5]
        dphi = -GROUND_DAMPING * x[9]
        dth = -GROUND_DAMPING * x[10]
        dpsi = -GROUND_DAMPING * x[11]
    return (
        x[3], x[4], x[5], ax, ay, az, x[9], x[10], x[11], dphi, dth, dpsi, d1, d2, d3, d4,
    )  # fmt: skip


@njit(inline="always", **_OPTS)
def _axpy17(x, h, a):
    """x + h a over 17-tuples."""
    return (
        x[0] + h * a[0], x[1] + h * a[1], x[2] + h * a[2], x[3] + h * a[3], x[4] + h * a[4],
        x[5] + h * a[5], x[6] + h * a[6], x[7] + h * a[7], x[8] + h * a[8], x[9] + h * a[9],
        x[10] + h * a[10], x[11] + h * a[11], x[12] + h * a[12], x[13] + h * a[13],
        x[14] + h * a[14], x[15] + h * a[15], x[16] + h * a[16],
    )  # fmt: skip


@njit(inline="always", **_OPTS)
def _axpy16(x, h, a):
    """x + h a over 16-tuples."""
    return (
        x[0] + h * a[0], x[1] + h * a[1], x[2] + h * a[2], x[3] + h * a[3], x[4] + h * a[4],
        x[5] + h * a[5], x[6] + h * a[6], x[7] + h * a[7], x[8] + h * a[8], x[9] + h * a[9],
        x[10] + h * a[10], x[11] + h * a[11], x[12] + h * a[12], x[13] + h * a[13],
        x[14] + h * a[14], x[15] + h * a[15],
    )  # fmt: skip


@njit(inline="always", **_OPTS)
def _rk4_sum17(a, b, c, d):
    """k1 + 2 k2 + 2 k3 + k4 over 17-tuples."""
    return (
        a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0], a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1],
        a[2] + 2.0 * b[2] + 2.0 * c[2] + d[2], a[3] + 2.0 * b[3] + 2.0 * c[3] + d[3],
        a[4] + 2.0 * b[4] + 2.0 * c[4] + d[4], a[5] + 2.0 * b[5] + 2.0 * c[5] + d[5],
        a[6] + 2.0 * b[6] + 2.0 * c[6] + d[6], a[7] + 2.0 * b[7] + 2.0 * c[7] + d[7],
        a[8] + 2.0 * b[8] + 2.0 * c[8] + d[8], a[9] + 2.0 * b[9] + 2.0 * c[9] + d[9],
        a[10] + 2.0 * b[10] + 2.0 * c[10] + d[10], a[11] + 2.0 * b[11] + 2.0 * c[11] + d[11],
        a[12] + 2.0 * b[12] + 2.0 * c[12] + d[12], a[13] + 2.0 * b[13] + 2.0 * c[13] + d[13],
        a[14] + 2.0 * b[14] + 2.0 * c[14] + d[14], a[15] + 2.0 * b[15] + 2.0 * c[15] + d[15],
        a[16] + 2.0 * b[16] + 2.0 * c[16] + d[16],
    )  # fmt: skip


@njit(inline="always", **_OPTS)
def _rk4_sum16(a, b, c, d):
    """k1 + 2 k2 + 2 k3 + k4 over 16-tuples."""
    return (
        a[0] + 2.0 * b[0] + 2.0 * c[0] + d[0], a[1] + 2.0 * b[1] + 2.0 * c[1] + d[1],
        a[2] + 2.0 * b[2] + 2.0 * c[2] + d[2], a[3] + 2.0 * b[3] + 2.0 * c[3] + d[3],
        a[4] + 2.0 * b[4] + 2.0 * c[4] + d[4], a[5] + 2.0 * b[5] + 2.0 * c[5] + d[5],
        a[6] + 2.0 * b[6] + 2.0 * c[6] + d[6], a[7] + 2.0 * b[7] + 2.0 * c[7] + d[7],
        a[8] + 2.0 * b[8] + 2.0 * c[8] + d[8], a[9] + 2.0 * b[9] + 2.0 * c[9] + d[9],
        a[10] + 2.0 * b[10] + 2.0 * c[10] + d[10], a[11] + 2.0 * b[11] + 2.0 * c[11] + d[11],
        a[12] + 2.0 * b[12] + 2.0 * c[12] + d[12], a[13] + 2.0 * b[13] + 2.0 * c[13] + d[13],
        a[14] + 2.0 * b[14] + 2.0 * c[14] + d[14], a[15] + 2.0 * b[15] + 2.0 * c[15] + d[15],
    )  # fmt: skip


@njit(inline="always", **_OPTS)
def _full_step(x, u, wind, P, dt):
    """One RK4 step of the full model followed by its ``project``."""
    h = 0.5 * dt
    k1 = _full_rhs(x, u, wind, P)
    k2 = _full_rhs(_axpy17(x, h, k1), u, wind, P)
    k3 = _full_rhs(_axpy17(x, h, k2), u, wind, P)
    k4 = _full_rhs(_axpy17(x, dt, k3), u, wind, P)
    y = _axpy17(x, dt / 6.0, _rk4_sum17(k1, k2, k3, k4))
    d, vd = y[2], y[5]
    if d > P[GROUND]:
        d = P[GROUND]
        if vd > 0.0:
            vd = 0.0
    n = math.sqrt(y[6] * y[6] + y[7] * y[7] + y[8] * y[8] + y[9] * y[9])
    mw = P[MAXW]
    return (
        y[0], y[1], d, y[3], y[4], vd, y[6] / n, y[7] / n, y[8] / n, y[9] / n,
        y[10], y[11], y[12],
        min(max(y[13], 0.0), mw), min(max(y[14], 0.0), mw), min(max(y[15], 0.0), mw),
        min(max(y[16], 0.0), mw),
    )  # fmt: skip


@njit(inline="always", **_OPTS)
def _thesis_step(x, u, wind, P, dt):
    """One RK4 step of the thesis model followed by its ``project``."""
    h = 0.5 * dt
    k1 = _thesis_rhs(x, u, wind, P)
    k2 = _thesis_rhs(_axpy16(x, h, k1), u, wind, P)
    k3 = _thesis_rhs(_axpy16(x, h, k2), u, wind, P)
    k4 = _thesis_rhs(_axpy16(x, dt, k3), u, wind, P)
    y = _axpy16(x, dt / 6.0, _rk4_sum16(k1, k2, k3, k4))
    z, vz = y[2], y[5]
    if z < -P[GROUND]:
        z = -P[GROUND]
        if vz < 0.0:
            vz = 0.0
    mw = P[MAXW]
    return (
        y[0], y[1], z, y[3], y[4], vz, y[6], y[7], y[8], y[9], y[10], y[11],
        min(max(y[12], 0.0), mw), min(max(y[13], 0.0), mw), min(max(y[14], 0.0), mw),
        min(max(y[15], 0.0), mw),
    )  # fmt: skip


@njit(**_OPTS)
def _advance_full(x, u, wind, P, dt, n_steps):
    s = (
        x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12],
        x[13], x[14], x[15], x[16],
    )  # fmt: skip
    uu = (u[0], u[1], u[2], u[3])
    ww = (wind[0], wind[1], wind[2])
    for _ in range(n_steps):
        s = _full_step(s, uu, ww, P, dt)
    for i in range(FULL_SIZE):
        x[i] = s[i]


@njit(**_OPTS)
def _advance_thesis(x, u, wind, P, dt, n_steps):
    s = (
        x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12],
        x[13], x[14], x[15],
    )  # fmt: skip
    uu = (u[0], u[1], u[2], u[3])
    ww = (wind[0], wind[1], wind[2])
    for _ in range(n_steps):
        s = _thesis_step(s, uu, ww, P, dt)
    for i in range(THESIS_SIZE):
        x[i] = s[i]


@njit(**_OPTS)
def step_n(x, u, wind, P, dt, n_steps, is_full):
    """Advance one vehicle ``n_steps`` RK4 steps in place, inputs held."""
    if is_full:
        _advance_full(x, u, wind, P, dt, n_steps)
    else:
        _advance_thesis(x, u, wind, P, dt, n_steps)


# ---- batched full model: blocks of vehicles in structure-of-arrays form ---------------------
# A block of BLOCK vehicles is copied into one flat scratch array laid out by rows
# (state 17, volts 4, wind 3, parameters), each row BLOCK long, so that lane k of every
# quantity is buf[row * BLOCK + k]: unit stride over vehicles and row offsets that are
# compile-time constants.  The loop over lanes then has no aliasing the compiler cannot see
# through, and LLVM vectorises the whole RK4 step across vehicles (4 per AVX2 register).


@njit(inline="always", **_OPTS)
def _load_params_soa(buf, k):
    o = _OFF_P * BLOCK + k
    return (
        buf[o], buf[o + 1 * BLOCK], buf[o + 2 * BLOCK], buf[o + 3 * BLOCK],
        buf[o + 4 * BLOCK], buf[o + 5 * BLOCK], buf[o + 6 * BLOCK], buf[o + 7 * BLOCK],
        buf[o + 8 * BLOCK], buf[o + 9 * BLOCK], buf[o + 10 * BLOCK], buf[o + 11 * BLOCK],
        buf[o + 12 * BLOCK], buf[o + 13 * BLOCK], buf[o + 14 * BLOCK], buf[o + 15 * BLOCK],
        buf[o + 16 * BLOCK], buf[o + 17 * BLOCK], buf[o + 18 * BLOCK], buf[o + 19 * BLOCK],
        buf[o + 20 * BLOCK], buf[o + 21 * BLOCK], buf[o + 22 * BLOCK], buf[o + 23 * BLOCK],
        buf[o + 24 * BLOCK], buf[o + 25 * BLOCK], buf[o + 26 * BLOCK], buf[o + 27 * BLOCK],
        buf[o + 28 * BLOCK], buf[o + 29 * BLOCK], buf[o + 30 * BLOCK], buf[o + 31 * BLOCK],
        buf[o + 32 * BLOCK], buf[o + 33 * BLOCK], buf[o + 34 * BLOCK], buf[o + 35 * BLOCK],
        buf[o + 36 * BLOCK], buf[o + 37 * BLOCK], buf[o + 38 * BLOCK], buf[o + 39 * BLOCK],
        buf[o + 40 * BLOCK], buf[o + 41 * BLOCK], buf[o + 42 * BLOCK], buf[o + 43 * BLOCK],
        buf[o + 44 * BLOCK], buf[o + 45 * BLOCK], buf[o + 46 * BLOCK], buf[o + 47 * BLOCK],
        buf[o + 48 * BLOCK],
    )  # fmt: skip


@njit(**_OPTS)
def _advance_full_block(buf, dt, n_steps, m):
    """``n_steps`` RK4 steps of the ``m`` vehicles of a block (see ``BLOCK``), in place."""
    for _ in range(n_steps):
        for k in range(m):
            x = (
                buf[k], buf[k + 1 * BLOCK], buf[k + 2 * BLOCK], buf[k + 3 * BLOCK],
                buf[k + 4 * BLOCK], buf[k + 5 * BLOCK], buf[k + 6 * BLOCK], buf[k + 7 * BLOCK],
                buf[k + 8 * BLOCK], buf[k + 9 * BLOCK], buf[k + 10 * BLOCK], buf[k + 11 * BLOCK],
                buf[k + 12 * BLOCK], buf[k + 13 * BLOCK], buf[k + 14 * BLOCK], buf[k + 15 * BLOCK],
                buf[k + 16 * BLOCK],
            )  # fmt: skip
            ou = _OFF_U * BLOCK + k
            u = (buf[ou], buf[ou + BLOCK], buf[ou + 2 * BLOCK], buf[ou + 3 * BLOCK])
            ow = _OFF_W * BLOCK + k
            w = (buf[ow], buf[ow + BLOCK], buf[ow + 2 * BLOCK])
            y = _full_step(x, u, w, _load_params_soa(buf, k), dt)
            # explicit stores: indexing the tuple with a loop variable would stop vectorisation
            buf[k] = y[0]
            buf[1 * BLOCK + k] = y[1]
            buf[2 * BLOCK + k] = y[2]
            buf[3 * BLOCK + k] = y[3]
            buf[4 * BLOCK + k] = y[4]
            buf[5 * BLOCK + k] = y[5]
            buf[6 * BLOCK + k] = y[6]
            buf[7 * BLOCK + k] = y[7]
            buf[8 * BLOCK + k] = y[8]
            buf[9 * BLOCK + k] = y[9]
            buf[10 * BLOCK + k] = y[10]
            buf[11 * BLOCK + k] = y[11]
            buf[12 * BLOCK + k] = y[12]
            buf[13 * BLOCK + k] = y[13]
            buf[14 * BLOCK + k] = y[14]
            buf[15 * BLOCK + k] = y[15]
            buf[16 * BLOCK + k] = y[16]


def _batch_full(X, U, W, P, dt, n_steps):
    N = X.shape[0]
    for b in prange((N + BLOCK - 1) // BLOCK):
        j0 = b * BLOCK
        m = min(N, j0 + BLOCK) - j0
        buf = np.zeros(_ROWS * BLOCK)
        for k in range(m):
            for i in range(FULL_SIZE):
                buf[i * BLOCK + k] = X[j0 + k, i]
            for i in range(4):
                buf[(_OFF_U + i) * BLOCK + k] = U[j0 + k, i]
            for i in range(3):
                buf[(_OFF_W + i) * BLOCK + k] = W[j0 + k, i]
            for i in range(_NP):
                buf[(_OFF_P + i) * BLOCK + k] = P[j0 + k, i]
        _advance_full_block(buf, dt, n_steps, m)
        for k in range(m):
            for i in range(FULL_SIZE):
                X[j0 + k, i] = buf[i * BLOCK + k]


def _batch_thesis(X, U, W, P, dt, n_steps):
    # sin/cos do not vectorise without a vector math library: one vehicle per row, in registers
    for j in prange(X.shape[0]):
        _advance_thesis(X[j], U[j], W[j], P[j], dt, n_steps)


def _named(fn, suffix: str):
    """``fn`` under its own name.  numba's on-disk cache keys a function by module, qualified
    name, line and bytecode, not by its flags: the parallel and the serial compile of one Python
    function would share one cache entry, and whichever was compiled first would be loaded for
    both (a fleet stepped on one thread after a single-vehicle run had filled the cache)."""
    named = types.FunctionType(fn.__code__, fn.__globals__, fn.__name__ + suffix,
                               fn.__defaults__, fn.__closure__)
    named.__qualname__ = fn.__qualname__ + suffix
    return named


# the same loops compiled twice: parallel over blocks / rows, and on the calling thread
_step_batch_full = njit(parallel=True, **_OPTS)(_named(_batch_full, "_parallel"))
_step_batch_full_serial = njit(**_OPTS)(_named(_batch_full, "_serial"))
_step_batch_thesis = njit(parallel=True, **_OPTS)(_named(_batch_thesis, "_parallel"))
_step_batch_thesis_serial = njit(**_OPTS)(_named(_batch_thesis, "_serial"))


def step_batch(X, U, W, P, dt, n_steps, is_full):
    """Advance ``N`` vehicles (rows of ``X``) ``n_steps`` RK4 steps in place, in parallel.

    ``X`` is (N, n) float64 C-contiguous, ``U`` (N, 4) volts, ``W`` (N, 3) wind NED, ``P``
    (N, n_params) packed parameters (``pack_params``)."""
    serial = X.shape[0] < SERIAL_BELOW
    if is_full:
        (_step_batch_full_serial if serial else _step_batch_full)(X, U, W, P, dt, n_steps)
    else:
        (_step_batch_thesis_serial if serial else _step_batch_thesis)(X, U, W, P, dt, n_steps)
