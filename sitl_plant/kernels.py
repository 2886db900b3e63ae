"""Compiled (numba) RK4 steps of both models, for one vehicle and for batches.

These are the fast path of ``sitl_plant.integrate.rk4_step``: the same equations written as
scalar loops that numba compiles, single-vehicle (``step_n``) and batched over vehicles in
parallel (``step_batch``).  ``tests/test_kernels.py`` checks them against the numpy reference
models to 1e-9.  Parameters travel as a packed float array (``pack_params``) whose layout is
named below.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sitl_plant.params import VehicleParams

# Packed parameter layout (indices are module constants, which numba folds in).
_PARAM_NAMES = (
    "mass",
    "arm",
    "ixx",
    "iyy",
    "izz",
    "jr",
    "gain",
    "ke",
    "aquad",
    "kv",
    "kf",
    "law_kf",
    "inflow",
    "rho",
    "disc_area",
    "drag_h",
    "drag_v",
    "g",
    "d_rotor",
    "max_speed",
    "max_volts",
    "ground",
    "s1",
    "s2",
    "s3",
    "s4",
    "tf1",
    "tf2",
    "tf3",
    "tf4",
    "thesis_drag",
)
(
    MASS,
    ARM,
    IXX,
    IYY,
    IZZ,
    JR,
    GAIN,
    KE,
    AQUAD,
    KV,
    KF,
    LAW_KF,
    INFLOW,
    RHO,
    DISC,
    DRAG_H,
    DRAG_V,
    G,
    DROT,
    MAXW,
    MAXV,
    GROUND,
    S1,
    S2,
    S3,
    S4,
    TF1,
    TF2,
    TF3,
    TF4,
    THESIS_DRAG,
) = range(len(_PARAM_NAMES))
GROUND_DAMPING = 50.0
FULL_SIZE = 17
THESIS_SIZE = 16


def pack_params(p: VehicleParams, thesis_drag: bool = False) -> np.ndarray:
    """Flatten ``VehicleParams`` into the array the kernels read."""
    values = {
        "mass": p.mass_kg,
        "arm": p.arm_length_m,
        "ixx": p.inertia_xx_kg_m2,
        "iyy": p.inertia_yy_kg_m2,
        "izz": p.inertia_zz_kg_m2,
        "jr": p.rotor_inertia_kg_m2,
        "gain": p.motor_gain,
        "ke": p.motor_speed_constant_v_s_per_rad,
        "aquad": p.motor_quad_v_s2,
        "kv": p.thrust_per_volt2_n,
        "kf": p.kf_n_s2,
        "law_kf": 1.0 if p.thrust_law == "kf-omega2" else 0.0,
        "inflow": 1.0 if p.axial_inflow else 0.0,
        "rho": p.air_density_kg_m3,
        "disc_area": p.disc_area_m2,
        "drag_h": p.drag_area_horizontal_m2,
        "drag_v": p.drag_area_vertical_m2,
        "g": p.gravity_mps2,
        "d_rotor": p.rotor_drag_coefficient_n_m_s2,
        "max_speed": p.max_motor_speed_rad_s,
        "max_volts": p.max_motor_voltage_v,
        "ground": p.ground_down_m,
        "thesis_drag": 1.0 if thesis_drag else 0.0,
    }
    for i, s in enumerate(p.spin_sign):
        values[f"s{i + 1}"] = s
    for i, f in enumerate(p.motor_thrust_factor):
        values[f"tf{i + 1}"] = f
    return np.array([values[n] for n in _PARAM_NAMES], dtype=np.float64)


@njit(cache=True, fastmath=False)
def _motor_wdot(omega, volts, P):
    v = min(max(volts, 0.0), P[MAXV])
    wd = P[GAIN] * (v - P[KE] * omega - P[AQUAD] * omega * omega)
    if omega >= P[MAXW] and wd > 0.0:
        wd = 0.0
    if omega <= 0.0 and wd < 0.0:
        wd = 0.0
    return wd


@njit(cache=True, fastmath=False)
def full_rhs(x, u, wind, P, out, scratch):
    """Right-hand side of ``sitl_plant.full.FullModel`` for one vehicle, into ``out``."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    wx, wy, wz = x[10], x[11], x[12]
    # body -> NED rotation
    r00 = 1 - 2 * (qy * qy + qz * qz)
    r01 = 2 * (qx * qy - qw * qz)
    r02 = 2 * (qx * qz + qw * qy)
    r10 = 2 * (qx * qy + qw * qz)
    r11 = 1 - 2 * (qx * qx + qz * qz)
    r12 = 2 * (qy * qz - qw * qx)
    r20 = 2 * (qx * qz - qw * qy)
    r21 = 2 * (qy * qz + qw * qx)
    r22 = 1 - 2 * (qx * qx + qy * qy)
    relx = x[3] - wind[0]
    rely = x[4] - wind[1]
    relz = x[5] - wind[2]
    climb = -(r02 * relx + r12 * rely + r22 * relz)
    thrust = 0.0
    f = scratch[0:4]
    wdot = scratch[4:8]
    tz = 0.0
    hz = 0.0
    for i in range(4):
        om = x[13 + i]
        wdot[i] = _motor_wdot(om, u[i], P)
        if P[LAW_KF] > 0.5:
            f0 = P[KF] * om * om
        else:
            vss = P[AQUAD] * om * om + P[KE] * om
            f0 = P[KV] * vss * vss
        f0 *= P[TF1 + i]
        if P[INFLOW] > 0.5:
            vh = math.sqrt(max(f0, 1e-9) / (2.0 * P[RHO] * P[DISC]))
            k = 1.0 - climb / (3.0 * vh)
            k = min(max(k, 0.0), 2.0)
            f0 *= k
        f[i] = f0
        thrust += f0
        s = P[S1 + i]
        tz += s * (P[DROT] * om * om + P[JR] * wdot[i])
        hz -= P[JR] * s * om
    m = P[MASS]
    half_rho = 0.5 * P[RHO]
    ax = -r02 * thrust / m - half_rho * P[DRAG_H] * abs(relx) * relx / m
    ay = -r12 * thrust / m - half_rho * P[DRAG_H] * abs(rely) * rely / m
    az = -r22 * thrust / m + P[G] - half_rho * P[DRAG_V] * abs(relz) * relz / m
    tx = P[ARM] * (f[1] - f[3])
    ty = P[ARM] * (f[0] - f[2])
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
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    out[3] = ax
    out[4] = ay
    out[5] = az
    out[6] = 0.5 * (-qx * wx - qy * wy - qz * wz)
    out[7] = 0.5 * (qw * wx + qy * wz - qz * wy)
    out[8] = 0.5 * (qw * wy - qx * wz + qz * wx)
    out[9] = 0.5 * (qw * wz + qx * wy - qy * wx)
    out[10] = dwx
    out[11] = dwy
    out[12] = dwz
    for i in range(4):
        out[13 + i] = wdot[i]


@njit(cache=True, fastmath=False)
def thesis_rhs(x, u, wind, P, out, scratch):
    """Right-hand side of ``sitl_plant.thesis.ThesisModel`` (3-90) for one vehicle."""
    phi, th, psi = x[6], x[7], x[8]
    v2 = scratch[0:4]
    wdot = scratch[4:8]
    sum_v2 = 0.0
    for i in range(4):
        v = min(max(u[i], 0.0), P[MAXV])
        v2[i] = v * v * P[TF1 + i]
        sum_v2 += v2[i]
        wdot[i] = _motor_wdot(x[12 + i], u[i], P)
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
    dphi = lkv / P[IXX] * (v2[1] - v2[3])
    dth = lkv / P[IYY] * (v2[2] - v2[0])
    dpsi = P[JR] / P[IZZ] * (wdot[0] - wdot[1] + wdot[2] - wdot[3]) + P[DROT] / P[IZZ] * (
        w1 * w1 - w2 * w2 + w3 * w3 - w4 * w4
    )
    if x[2] <= -P[GROUND] and az <= 0.0:
        ax = -GROUND_DAMPING * x[3]
        ay = -GROUND_DAMPING * x[4]
        az = -GROUND_DAMPING * x[5]
        dphi = -GROUND_DAMPING * x[9]
        dth = -GROUND_DAMPING * x[10]
        dpsi = -GROUND_DAMPING * x[11]
    out[0] = x[3]
    out[1] = x[4]
    out[2] = x[5]
    out[3] = ax
    out[4] = ay
    out[5] = az
    out[6] = x[9]
    out[7] = x[10]
    out[8] = x[11]
    out[9] = dphi
    out[10] = dth
    out[11] = dpsi
    for i in range(4):
        out[12 + i] = wdot[i]


@njit(cache=True, fastmath=False)
def _project(x, P, is_full):
    if is_full:
        if x[2] > P[GROUND]:
            x[2] = P[GROUND]
            if x[5] > 0.0:
                x[5] = 0.0
        n = math.sqrt(x[6] * x[6] + x[7] * x[7] + x[8] * x[8] + x[9] * x[9])
        for i in range(6, 10):
            x[i] /= n
        w0 = 13
    else:
        if x[2] < -P[GROUND]:
            x[2] = -P[GROUND]
            if x[5] < 0.0:
                x[5] = 0.0
        w0 = 12
    for i in range(w0, w0 + 4):
        x[i] = min(max(x[i], 0.0), P[MAXW])


@njit(cache=True, fastmath=False)
def _rk4_inplace(x, u, wind, P, dt, is_full, k1, k2, k3, k4, tmp, scratch):
    n = x.shape[0]
    if is_full:
        full_rhs(x, u, wind, P, k1, scratch)
    else:
        thesis_rhs(x, u, wind, P, k1, scratch)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k1[i]
    if is_full:
        full_rhs(tmp, u, wind, P, k2, scratch)
    else:
        thesis_rhs(tmp, u, wind, P, k2, scratch)
    for i in range(n):
        tmp[i] = x[i] + 0.5 * dt * k2[i]
    if is_full:
        full_rhs(tmp, u, wind, P, k3, scratch)
    else:
        thesis_rhs(tmp, u, wind, P, k3, scratch)
    for i in range(n):
        tmp[i] = x[i] + dt * k3[i]
    if is_full:
        full_rhs(tmp, u, wind, P, k4, scratch)
    else:
        thesis_rhs(tmp, u, wind, P, k4, scratch)
    for i in range(n):
        x[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    _project(x, P, is_full)


@njit(cache=True, fastmath=False)
def step_n(x, u, wind, P, dt, n_steps, is_full):
    """Advance one vehicle ``n_steps`` RK4 steps in place, inputs held."""
    n = x.shape[0]
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    tmp = np.empty(n)
    scratch = np.empty(8)
    for _ in range(n_steps):
        _rk4_inplace(x, u, wind, P, dt, is_full, k1, k2, k3, k4, tmp, scratch)


@njit(cache=True, parallel=True, fastmath=False)
def step_batch(X, U, W, P, dt, n_steps, is_full):
    """Advance ``N`` vehicles (rows of ``X``) ``n_steps`` RK4 steps in place, in parallel.

    ``U`` is (N, 4) volts, ``W`` (N, 3) wind NED, ``P`` (N, n_params) packed parameters."""
    N, n = X.shape
    for j in prange(N):
        k1 = np.empty(n)
        k2 = np.empty(n)
        k3 = np.empty(n)
        k4 = np.empty(n)
        tmp = np.empty(n)
        scratch = np.empty(8)
        x = X[j]
        for _ in range(n_steps):
            _rk4_inplace(x, U[j], W[j], P[j], dt, is_full, k1, k2, k3, k4, tmp, scratch)
