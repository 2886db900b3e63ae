"""The second half of a full-model vehicle's on-board tick, compiled: guard, truth, sensors and
the on-board estimator in one numba call (``after_physics``).

The reference is the Python path (``sitl_plant.firmware.guard.check``, ``Vehicle._plant_truth``,
``sitl_plant.firmware.sensing.SensorSuite.sample``, ``sitl_plant.sensors``' sensors and
``sitl_plant.firmware.estimation.OnboardEstimator.update``); this kernel is the same arithmetic
in the same order on scalars, except that the norms and the 3 x 3 products are summed left to
right where numpy's go through BLAS (FMA), so the two agree to a few ulp, not bit for bit
(``tests/test_tick_kernel.py`` flies both side by side).  ``sitl_plant.firmware.compiled``
owns the arrays and gives them the Python objects' interface.

Everything the tick changes lives in one float64 array ``S`` (offsets below), everything it
only reads in ``P``.  The normals come from ``NB``: one row per sensor stream
(``SENSOR_STREAMS``' order), each the stream's Generator's draws in order, consumed from
``S[NB_I + j]`` up to ``S[NB_N + j]``; the kernel flags ``REFILL`` when a row runs low and the
caller appends a block from that stream's Generator (the values are what ``BlockNormals``
gives: the same draws in the same order).
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

from sitl_plant.kernels import _OPTS
from sitl_plant.tick_layout import (  # noqa: F401 - the layout, re-exported
    _P,
    _S,
    AB,
    AB_HAS_T,
    AB_T,
    ACC_NOISE,
    ACC_WALK,
    BAT_CAP,
    BAT_CELLS,
    BAT_DRAWN,
    BAT_HAS_T,
    BAT_I,
    BAT_K,
    BAT_NOISE,
    BAT_PCT,
    BAT_RATE,
    BAT_RI,
    BAT_RINT,
    BAT_ROW,
    BAT_RT,
    BAT_SEQ,
    BAT_T,
    BAT_V,
    E_AI,
    E_ATT_GAIN,
    E_B,
    E_BIAS_GAIN,
    E_HAS_MT,
    E_INIT,
    E_MT,
    E_P,
    E_PI,
    E_Q,
    E_R,
    E_T,
    E_TS,
    E_V,
    E_W,
    E_WN,
    E_ZETA,
    ENV_POS,
    ENV_QHI,
    ENV_QLO,
    ENV_RATE,
    ENV_ROTOR,
    ENV_SPEED,
    G_EST,
    G_SENS,
    GB,
    GB_HAS_T,
    GB_T,
    GUARD_REASONS,
    GYRO_NOISE,
    GYRO_WALK,
    IMU_ACC,
    IMU_GYRO,
    IMU_K,
    IMU_RATE,
    IMU_ROW,
    IMU_SEQ,
    IMU_T,
    KE,
    LOW_WATER,
    MAX_W,
    MC_ATT_NOISE,
    MC_EUL,
    MC_K,
    MC_POS,
    MC_POS_NOISE,
    MC_Q,
    MC_RATE,
    MC_ROW,
    MC_SEQ,
    MC_T,
    MC_VEL,
    MC_VEL_NOISE,
    MCV_ROW,
    MODE_NO_GUARD,
    MODE_TICK,
    MS_K,
    MS_NOISE,
    MS_RATE,
    MS_ROW,
    MS_SEQ,
    MS_T,
    MS_W,
    N_LIPO,
    NB_BLOCK,
    NB_CAP,
    NB_I,
    NB_N,
    OCV0,
    P_OFFSETS,
    P_SIZE,
    PREV_VEL,
    REFILL,
    RMOT,
    ROT,
    S_OFFSETS,
    S_SIZE,
    SOC0,
    T_SIZE,
    TE,
    TICK_S,
    TP,
    TQ,
    TR,
    TV,
    TW,
    VMAX,
    XP,
    XQ,
    XR,
    XV,
    XW,
    _layout,
    lipo_table,
)


@intrinsic
def _fma(typingctx, a, b, c):
    """``a * b + c`` rounded once (LLVM's ``llvm.fma.f64``): how numpy's BLAS (OpenBLAS)
    accumulates the small dot products and matrix-vector products the reference path takes."""
    sig = types.float64(types.float64, types.float64, types.float64)

    def codegen(context, builder, signature, args):
        d = ir.DoubleType()
        fn = builder.module.declare_intrinsic("llvm.fma", [d], ir.FunctionType(d, [d, d, d]))
        return builder.call(fn, args)

    return sig, codegen


@njit(inline="always", **_OPTS)
def _dot3(a0, a1, a2, b0, b1, b2):
    """``np.dot`` of two 3-vectors as OpenBLAS sums it (an FMA chain from the first term); also
    ``M.T @ a`` row by row (a column of M dotted with a)."""
    return _fma(a2, b2, _fma(a1, b1, a0 * b0))


@njit(inline="always", **_OPTS)
def _norm3(a0, a1, a2):
    """``np.linalg.norm`` of a 3-vector (sqrt of ``np.dot(a, a)``)."""
    return math.sqrt(_dot3(a0, a1, a2, a0, a1, a2))


@njit(inline="always", **_OPTS)
def _norm4(a0, a1, a2, a3):
    return math.sqrt(_fma(a3, a3, _fma(a2, a2, _fma(a1, a1, a0 * a0))))


@njit(inline="always", **_OPTS)
def _row3(r0, r1, r2, a0, a1, a2):
    """A row of ``M @ a`` (M C-contiguous 3 x 3) as numpy's matmul computes it through
    OpenBLAS's gemv: the middle term first."""
    return _fma(r2, a2, _fma(r0, a0, r1 * a1))


@njit(inline="always", **_OPTS)
def _gate(S, k_at, t, rate):
    """``_RateGate.due``: the sample instants k / rate."""
    if t + 1e-9 < S[k_at] / rate:
        return False
    S[k_at] = math.floor((t + 1e-9) * rate) + 1
    return True


@njit(inline="always", **_OPTS)
def _take(S, NB, row):
    """The next draw of row ``row``."""
    i = int(S[NB_I + row])
    S[NB_I + row] = i + 1
    return NB[row, i]


@njit(inline="always", **_OPTS)
def _walk(S, NB, at, t_at, has_at, walk, t):
    """``_RandomWalk.advance``."""
    if walk > 0 and S[has_at] != 0.0 and t > S[t_at]:
        k = walk * math.sqrt(t - S[t_at])
        z0 = _take(S, NB, IMU_ROW)
        z1 = _take(S, NB, IMU_ROW)
        z2 = _take(S, NB, IMU_ROW)
        S[at] = S[at] + k * z0
        S[at + 1] = S[at + 1] + k * z1
        S[at + 2] = S[at + 2] + k * z2
    S[t_at] = t
    S[has_at] = 1.0


@njit(inline="always", **_OPTS)
def _qmul(aw, ax, ay, az, bw, bx, by, bz):
    return (aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw)


@njit(inline="always", **_OPTS)
def _small_rotation(vx, vy, vz):
    angle = _norm3(vx, vy, vz)
    if angle < 1e-12:
        return 1.0, 0.0, 0.0, 0.0
    s = math.sin(angle / 2) / angle
    return math.cos(angle / 2), vx * s, vy * s, vz * s


@njit(inline="always", **_OPTS)
def _interp(x, P):
    """``np.interp(x, soc, ocv)`` over the LiPo table (x already in [0, 1])."""
    if x <= P[SOC0]:
        return P[OCV0]
    if x >= P[SOC0 + N_LIPO - 1]:
        return P[OCV0 + N_LIPO - 1]
    j = 0
    while P[SOC0 + j + 1] <= x:
        j += 1
    slope = (P[OCV0 + j + 1] - P[OCV0 + j]) / (P[SOC0 + j + 1] - P[SOC0 + j])
    return slope * (x - P[SOC0 + j]) + P[OCV0 + j]


@njit(inline="always", **_OPTS)
def _guard(x, P):
    for i in range(17):
        if not math.isfinite(x[i]):
            return 1
    m = 0.0
    for i in range(3):
        m = max(m, abs(x[XP + i]))
    if m > P[ENV_POS]:
        return 2
    m = 0.0
    for i in range(3):
        m = max(m, abs(x[XV + i]))
    if m > P[ENV_SPEED]:
        return 3
    m = 0.0
    for i in range(3):
        m = max(m, abs(x[XR + i]))
    if m > P[ENV_RATE]:
        return 4
    n = _norm4(x[XQ], x[XQ + 1], x[XQ + 2], x[XQ + 3])
    if not P[ENV_QLO] <= n <= P[ENV_QHI]:
        return 5
    m = 0.0
    for i in range(4):
        m = max(m, abs(x[XW + i]))
    if m > P[ENV_ROTOR] * P[MAX_W]:
        return 6
    return 0


@njit(**_OPTS)
def after_physics(x, volts, t, S, P, NB, T, mode):
    """Guard (``MODE_TICK``), truth into ``T``, sensors and estimator into ``S``, for the tick
    ending at ``t`` with the full model's state ``x`` and the tick's motor ``volts``.  Returns
    the guard's code (nonzero: nothing else was done) | ``REFILL`` if a normals row is low."""
    if mode == MODE_TICK:
        code = _guard(x, P)
        if code != 0:
            return code
    # ---- truth (Vehicle._plant_truth) --------------------------------------------------------
    for i in range(3):
        T[TP + i] = x[XP + i]
        T[TV + i] = x[XV + i]
        T[TR + i] = x[XR + i]
    for i in range(4):
        T[TQ + i] = x[XQ + i]
        T[TW + i] = x[XW + i]
    qw, qx, qy, qz = x[XQ], x[XQ + 1], x[XQ + 2], x[XQ + 3]
    T[TE] = math.atan2(2 * (qw * qx + qy * qz), 1 - 2 * (qx * qx + qy * qy))
    T[TE + 1] = math.asin(min(max(2 * (qw * qy - qz * qx), -1.0), 1.0))
    T[TE + 2] = math.atan2(2 * (qw * qz + qx * qy), 1 - 2 * (qy * qy + qz * qz))
    # ---- SensorSuite.sample: specific force over the tick, body axes at its end ---------------
    tick = P[TICK_S]
    a0 = (x[XV] - S[PREV_VEL]) / tick
    a1 = (x[XV + 1] - S[PREV_VEL + 1]) / tick
    a2 = (x[XV + 2] - S[PREV_VEL + 2]) / tick
    a2 -= P[G_SENS]
    for i in range(3):
        S[PREV_VEL + i] = x[XV + i]
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    w, u, v, z = qw / n, qx / n, qy / n, qz / n
    r00 = 1 - 2 * (v * v + z * z)
    r01 = 2 * (u * v - w * z)
    r02 = 2 * (u * z + w * v)
    r10 = 2 * (u * v + w * z)
    r11 = 1 - 2 * (u * u + z * z)
    r12 = 2 * (v * z - w * u)
    r20 = 2 * (u * z - w * v)
    r21 = 2 * (v * z + w * u)
    r22 = 1 - 2 * (u * u + v * v)
    S[ROT], S[ROT + 1], S[ROT + 2] = r00, r01, r02
    S[ROT + 3], S[ROT + 4], S[ROT + 5] = r10, r11, r12
    S[ROT + 6], S[ROT + 7], S[ROT + 8] = r20, r21, r22
    f0 = _dot3(r00, r10, r20, a0, a1, a2)  # rot.T @ acc_ned
    f1 = _dot3(r01, r11, r21, a0, a1, a2)
    f2 = _dot3(r02, r12, r22, a0, a1, a2)
    # IMU
    if _gate(S, IMU_K, t, P[IMU_RATE]):
        _walk(S, NB, GB, GB_T, GB_HAS_T, P[GYRO_WALK], t)
        _walk(S, NB, AB, AB_T, AB_HAS_T, P[ACC_WALK], t)
        sg = P[GYRO_NOISE]
        for i in range(3):
            S[IMU_GYRO + i] = x[XR + i] + S[GB + i] + sg * _take(S, NB, IMU_ROW)
        sa = P[ACC_NOISE]
        S[IMU_ACC] = f0 + S[AB] + sa * _take(S, NB, IMU_ROW)
        S[IMU_ACC + 1] = f1 + S[AB + 1] + sa * _take(S, NB, IMU_ROW)
        S[IMU_ACC + 2] = f2 + S[AB + 2] + sa * _take(S, NB, IMU_ROW)
        S[IMU_T] = t
        S[IMU_SEQ] += 1
    # motion capture (sensors.Mocap + noisy_attitude), its velocity
    if _gate(S, MC_K, t, P[MC_RATE]):
        sp = P[MC_POS_NOISE]
        for i in range(3):
            S[MC_POS + i] = x[XP + i] + sp * _take(S, NB, MC_ROW)
        sq = P[MC_ATT_NOISE]
        ex = sq * _take(S, NB, MC_ROW)
        ey = sq * _take(S, NB, MC_ROW)
        ez = sq * _take(S, NB, MC_ROW)
        angle = math.sqrt(ex * ex + ey * ey + ez * ez)
        if angle > 0:
            k = math.sin(angle / 2) / angle
            bw, bx, by, bz = math.cos(angle / 2), k * ex, k * ey, k * ez
        else:
            bw, bx, by, bz = 1.0, 0.0, 0.0, 0.0
        mw, mx, my, mz = _qmul(qw, qx, qy, qz, bw, bx, by, bz)
        n = math.sqrt(mw * mw + mx * mx + my * my + mz * mz)
        mw, mx, my, mz = mw / n, mx / n, my / n, mz / n
        S[MC_Q], S[MC_Q + 1], S[MC_Q + 2], S[MC_Q + 3] = mw, mx, my, mz
        S[MC_EUL] = math.atan2(2 * (mw * mx + my * mz), 1 - 2 * (mx * mx + my * my))
        S[MC_EUL + 1] = math.asin(min(max(2 * (mw * my - mz * mx), -1.0), 1.0))
        S[MC_EUL + 2] = math.atan2(2 * (mw * mz + mx * my), 1 - 2 * (my * my + mz * mz))
        S[MC_T] = t
        S[MC_SEQ] += 1
        sv = P[MC_VEL_NOISE]
        for i in range(3):
            S[MC_VEL + i] = x[XV + i]
        if sv > 0:
            for i in range(3):
                S[MC_VEL + i] = S[MC_VEL + i] + sv * _take(S, NB, MCV_ROW)
    # motor speed
    if _gate(S, MS_K, t, P[MS_RATE]):
        sm = P[MS_NOISE]
        for i in range(4):
            S[MS_W + i] = x[XW + i] + sm * _take(S, NB, MS_ROW)
        S[MS_T] = t
        S[MS_SEQ] += 1
    # battery: the last tick's current integrated, this tick's current, a reading when due
    if S[BAT_HAS_T] != 0.0 and t > S[BAT_T]:
        S[BAT_DRAWN] += S[BAT_I] * (t - S[BAT_T]) / 3.6
    S[BAT_T] = t
    S[BAT_HAS_T] = 1.0
    vmax, ke, rm = P[VMAX], P[KE], P[RMOT]
    total = 0.0
    for i in range(4):
        vi = min(max(volts[i], 0.0), vmax)
        total += max((vi - ke * x[XW + i]) / rm, 0.0)
    S[BAT_I] = total
    if _gate(S, BAT_K, t, P[BAT_RATE]):
        soc = max(0.0, 1.0 - S[BAT_DRAWN] / P[BAT_CAP])
        ocv = P[BAT_CELLS] * _interp(min(max(soc, 0.0), 1.0), P)
        vb = ocv - P[BAT_RINT] * S[BAT_I]
        if P[BAT_NOISE] > 0:
            vb += P[BAT_NOISE] * _take(S, NB, BAT_ROW)
        S[BAT_RT] = t
        S[BAT_V] = vb
        S[BAT_RI] = S[BAT_I]
        S[BAT_PCT] = 100.0 * soc
        S[BAT_SEQ] += 1
    # ---- OnboardEstimator.update -------------------------------------------------------------
    if S[E_INIT] == 0.0:
        for i in range(4):
            S[E_Q + i] = S[MC_Q + i]
        for i in range(3):
            S[E_P + i] = S[MC_POS + i]
            S[E_V + i] = 0.0
        S[E_T] = t
        S[E_MT] = S[MC_T]
        S[E_HAS_MT] = 1.0
        S[E_TS] = t
        S[E_INIT] = 1.0
    dt = t - S[E_T]
    S[E_T] = t
    S[E_TS] = t
    wx = S[IMU_GYRO] - S[E_B]
    wy = S[IMU_GYRO + 1] - S[E_B + 1]
    wz = S[IMU_GYRO + 2] - S[E_B + 2]
    S[E_R], S[E_R + 1], S[E_R + 2] = wx, wy, wz
    ew, ex, ey, ez = S[E_Q], S[E_Q + 1], S[E_Q + 2], S[E_Q + 3]
    if dt > 0:
        bw, bx, by, bz = _small_rotation(wx * dt, wy * dt, wz * dt)
        ew, ex, ey, ez = _qmul(ew, ex, ey, ez, bw, bx, by, bz)
        n = _norm4(ew, ex, ey, ez)
        ew, ex, ey, ez = ew / n, ex / n, ey / n, ez / n
        # quat_to_matrix_normalised (scalar: its own sum) @ accel
        n = math.sqrt(ew * ew + ex * ex + ey * ey + ez * ez)
        w, u, v, z = ew / n, ex / n, ey / n, ez / n
        g0, g1, g2 = S[IMU_ACC], S[IMU_ACC + 1], S[IMU_ACC + 2]
        c0 = _row3(1 - 2 * (v * v + z * z), 2 * (u * v - w * z), 2 * (u * z + w * v), g0, g1, g2)
        c1 = _row3(2 * (u * v + w * z), 1 - 2 * (u * u + z * z), 2 * (v * z - w * u), g0, g1, g2)
        c2 = _row3(2 * (u * z - w * v), 2 * (v * z + w * u), 1 - 2 * (u * u + v * v), g0, g1, g2)
        c2 += P[G_EST]
        p0, p1, p2 = S[E_P], S[E_P + 1], S[E_P + 2]
        v0, v1, v2 = S[E_V], S[E_V + 1], S[E_V + 2]
        S[E_P] = p0 + v0 * dt + 0.5 * c0 * dt * dt
        S[E_P + 1] = p1 + v1 * dt + 0.5 * c1 * dt * dt
        S[E_P + 2] = p2 + v2 * dt + 0.5 * c2 * dt * dt
        S[E_V] = v0 + c0 * dt
        S[E_V + 1] = v1 + c1 * dt
        S[E_V + 2] = v2 + c2 * dt
    for i in range(4):
        S[E_W + i] = S[MS_W + i]
    mt = S[MC_T]
    if S[E_HAS_MT] == 0.0 or mt != S[E_MT]:
        dt_m = mt - S[E_MT] if S[E_HAS_MT] != 0.0 else 0.0
        S[E_MT] = mt
        S[E_HAS_MT] = 1.0
        rw, rx, ry, rz = _qmul(ew, -ex, -ey, -ez, S[MC_Q], S[MC_Q + 1], S[MC_Q + 2],
                               S[MC_Q + 3])
        if rw < 0:
            rx, ry, rz = -rx, -ry, -rz
        e0, e1, e2 = 2.0 * rx, 2.0 * ry, 2.0 * rz
        S[E_AI] = _norm3(e0, e1, e2)
        gain = P[E_ATT_GAIN]
        bw, bx, by, bz = _small_rotation(gain * e0, gain * e1, gain * e2)
        ew, ex, ey, ez = _qmul(ew, ex, ey, ez, bw, bx, by, bz)
        n = _norm4(ew, ex, ey, ez)
        ew, ex, ey, ez = ew / n, ex / n, ey / n, ez / n
        if dt_m > 0:
            bg = P[E_BIAS_GAIN]
            S[E_B] = S[E_B] - bg * e0 / dt_m
            S[E_B + 1] = S[E_B + 1] - bg * e1 / dt_m
            S[E_B + 2] = S[E_B + 2] - bg * e2 / dt_m
        d0 = S[MC_POS] - S[E_P]
        d1 = S[MC_POS + 1] - S[E_P + 1]
        d2 = S[MC_POS + 2] - S[E_P + 2]
        S[E_PI] = _norm3(d0, d1, d2)
        if dt_m > 0:
            wn, zeta = P[E_WN], P[E_ZETA]
            kp = 2 * zeta * wn * dt_m
            kv = wn * wn * dt_m
            S[E_P] = S[E_P] + kp * d0
            S[E_P + 1] = S[E_P + 1] + kp * d1
            S[E_P + 2] = S[E_P + 2] + kp * d2
            S[E_V] = S[E_V] + kv * d0
            S[E_V + 1] = S[E_V + 1] + kv * d1
            S[E_V + 2] = S[E_V + 2] + kv * d2
    S[E_Q], S[E_Q + 1], S[E_Q + 2], S[E_Q + 3] = ew, ex, ey, ez
    low = 0
    for row in range(5):
        if S[NB_N + row] - S[NB_I + row] < LOW_WATER:
            low = REFILL
    return low
