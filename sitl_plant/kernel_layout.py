"""The packed layouts the plant kernels read, without numba: the parameter array
(``pack_params``) and the batch kernels' block constants.

``sitl_plant.kernels`` (numba's JIT) and ``sitl_plant._native`` (the same kernels compiled ahead of
time, ``sitl_plant.native``) both read these; a flight that runs the ahead-of-time module imports
this and never numba.
"""

from __future__ import annotations

import numpy as np

from core.vehicle import VehicleParams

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
    "corr_lo",
    "corr_hi",
) + tuple(f"corr_{i}" for i in range(16))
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
    CORR_LO,
    CORR_HI,
) = range(len(_PARAM_NAMES) - 16)
CORR0 = CORR_HI + 1  # the 16 correction knots follow
N_CORR = 16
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
    if len(p.thrust_correction_n) != N_CORR:
        raise ValueError(f"thrust_correction_n must hold {N_CORR} values")
    for i, c in enumerate(p.thrust_correction_n):
        values[f"corr_{i}"] = c
    values["corr_lo"], values["corr_hi"] = p.thrust_correction_range_rad_s
    return np.array([values[n] for n in _PARAM_NAMES], dtype=np.float64)


# ---- batched full model (sitl_plant.kernels' block scratch) ----------------------------------
BLOCK = 128  # measured best of 32, 64, 128, 256
#: below this many vehicles a batch runs on one thread: a parallel region's start and join cost
#: more than they save, and on a loaded machine the join waits for a descheduled thread
SERIAL_BELOW = 2 * BLOCK
_NP = len(_PARAM_NAMES)
_OFF_U = FULL_SIZE
_OFF_W = _OFF_U + 4
_OFF_P = _OFF_W + 3
_ROWS = _OFF_P + _NP
assert _NP == 49, "update _load_params_soa when the packed parameter layout changes"
