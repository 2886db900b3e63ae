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

Rotations (Euler angles, quaternions, matrices, attitude errors) are ``core.rotations``'s:
apply them after converting here.  All functions accept a trailing axis of size 3 and
broadcast over leading axes.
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
