"""The arrays of the compiled on-board tick (``sitl_plant.tick_kernel.after_physics``), without
numba: the offsets of its state ``S``, its parameters ``P`` and its truth ``T``, its modes and
codes.  ``sitl_plant.firmware.compiled`` builds and reads the arrays through these names; the
kernel (numba's JIT, or the same code compiled ahead of time, ``sitl_plant.native``) indexes
them with the same constants.
"""

from __future__ import annotations

import numpy as np


def _layout(*fields: tuple[str, int]) -> tuple[dict[str, int], int]:
    out, k = {}, 0
    for name, size in fields:
        out[name] = k
        k += size
    return out, k


_S, S_SIZE = _layout(
    ("prev_vel", 3), ("rot", 9),
    ("imu_k", 1), ("gb", 3), ("gb_t", 1), ("gb_has_t", 1), ("ab", 3), ("ab_t", 1),
    ("ab_has_t", 1), ("imu_seq", 1), ("imu_t", 1), ("imu_gyro", 3), ("imu_acc", 3),
    ("mc_k", 1), ("mc_seq", 1), ("mc_t", 1), ("mc_pos", 3), ("mc_q", 4), ("mc_eul", 3),
    ("mc_vel", 3),
    ("ms_k", 1), ("ms_seq", 1), ("ms_t", 1), ("ms_w", 4),
    ("bat_k", 1), ("bat_seq", 1), ("bat_drawn", 1), ("bat_i", 1), ("bat_t", 1),
    ("bat_has_t", 1), ("bat_rt", 1), ("bat_v", 1), ("bat_ri", 1), ("bat_pct", 1),
    ("e_init", 1), ("e_t", 1), ("e_mt", 1), ("e_has_mt", 1), ("e_q", 4), ("e_p", 3),
    ("e_v", 3), ("e_b", 3), ("e_r", 3), ("e_w", 4), ("e_pi", 1), ("e_ai", 1), ("e_ts", 1),
    ("nb_i", 5), ("nb_n", 5),
)
S_OFFSETS = _S
(PREV_VEL, ROT, IMU_K, GB, GB_T, GB_HAS_T, AB, AB_T, AB_HAS_T, IMU_SEQ, IMU_T, IMU_GYRO,
 IMU_ACC, MC_K, MC_SEQ, MC_T, MC_POS, MC_Q, MC_EUL, MC_VEL, MS_K, MS_SEQ, MS_T, MS_W, BAT_K,
 BAT_SEQ, BAT_DRAWN, BAT_I, BAT_T, BAT_HAS_T, BAT_RT, BAT_V, BAT_RI, BAT_PCT, E_INIT, E_T, E_MT,
 E_HAS_MT, E_Q, E_P, E_V, E_B, E_R, E_W, E_PI, E_AI, E_TS, NB_I, NB_N) = _S.values()

_P, P_SIZE = _layout(
    ("tick_s", 1), ("g_sensors", 1), ("g_est", 1),
    ("imu_rate", 1), ("gyro_noise", 1), ("gyro_walk", 1), ("acc_noise", 1), ("acc_walk", 1),
    ("mc_rate", 1), ("mc_pos_noise", 1), ("mc_att_noise", 1), ("mc_vel_noise", 1),
    ("ms_rate", 1), ("ms_noise", 1),
    ("bat_rate", 1), ("bat_cells", 1), ("bat_capacity", 1), ("bat_r_int", 1), ("bat_noise", 1),
    ("vmax", 1), ("ke", 1), ("r_motor", 1),
    ("e_att_gain", 1), ("e_bias_gain", 1), ("e_wn", 1), ("e_zeta", 1),
    ("env_pos", 1), ("env_speed", 1), ("env_rate", 1), ("env_rotor", 1), ("env_qlo", 1),
    ("env_qhi", 1), ("max_w", 1),
    ("soc", 12), ("ocv", 12),
)
P_OFFSETS = _P
(TICK_S, G_SENS, G_EST, IMU_RATE, GYRO_NOISE, GYRO_WALK, ACC_NOISE, ACC_WALK, MC_RATE,
 MC_POS_NOISE, MC_ATT_NOISE, MC_VEL_NOISE, MS_RATE, MS_NOISE, BAT_RATE, BAT_CELLS, BAT_CAP,
 BAT_RINT, BAT_NOISE, VMAX, KE, RMOT, E_ATT_GAIN, E_BIAS_GAIN, E_WN, E_ZETA, ENV_POS, ENV_SPEED,
 ENV_RATE, ENV_ROTOR, ENV_QLO, ENV_QHI, MAX_W, SOC0, OCV0) = _P.values()
N_LIPO = 12

#: the normal streams (rows of NB), SENSOR_STREAMS' order
IMU_ROW, MC_ROW, MCV_ROW, MS_ROW, BAT_ROW = range(5)
#: a row is refilled when fewer than this many draws are left (a tick draws at most 12)
LOW_WATER = 16
NB_BLOCK = 1024
NB_CAP = NB_BLOCK + LOW_WATER

#: the state layout of the full model (sitl_plant.full.LAYOUT)
XP, XV, XQ, XR, XW = 0, 3, 6, 10, 13
#: the truth array: position, velocity, quaternion, Euler angles, rates, rotor speeds
T_SIZE = 20
TP, TV, TQ, TE, TR, TW = 0, 3, 6, 10, 13, 16

#: what ``after_physics`` does
MODE_TICK = 0        # guard first; a fault returns its code and does nothing else
MODE_NO_GUARD = 1    # truth, sensors, estimator (after a fault, and at boot)
REFILL = 256         # returned bit: a normals row is low
#: guard codes (sitl_plant.firmware.guard.check's reasons, in its order)
GUARD_REASONS = (None, "non-finite state", "position outside the envelope",
                 "speed outside the envelope", "body rate outside the envelope",
                 "attitude lost (quaternion norm)", "rotor speed outside the envelope")


def lipo_table() -> tuple[np.ndarray, np.ndarray]:
    from sitl_plant.sensors import LIPO_OCV_V, LIPO_SOC
    return np.array(LIPO_SOC, dtype=float), np.array(LIPO_OCV_V, dtype=float)
