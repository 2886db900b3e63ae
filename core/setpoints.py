"""What a controller is asked to do: position, attitude and motor set-points (NED / FRD).

One vehicle's targets; ``Target`` is any of them.  ``PositionTarget`` is what the ground
station's controllers track (``core.protocols.Controller``); all three reach the vehicle's
on-board loops (``core.protocols.OnboardController``): a position target runs the whole
cascade, an attitude target its attitude part, a motor target passes through.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _vec(n: int):
    return field(default_factory=lambda: np.zeros(n))


@dataclass(frozen=True)
class PositionTarget:
    """Go to / hold ``position_ned_m`` (None: velocity only) with feed-forward velocity."""

    position_ned_m: np.ndarray | None = None
    velocity_ned_mps: np.ndarray = _vec(3)
    yaw_rad: float = 0.0
    #: feed-forward acceleration of the reference trajectory (None: none)
    acceleration_ned_mps2: np.ndarray | None = None


@dataclass(frozen=True)
class AttitudeTarget:
    """Attitude (quaternion ``[w, x, y, z]``, body FRD -> NED), optional body rates, and
    normalised thrust.

    ``thrust_norm`` in [0, 1] is collective thrust as a fraction of the maximum (four rotors at
    ``max_motor_speed_rad_s``), as SET_ATTITUDE_TARGET carries it."""

    quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    body_rates_frd_rad_s: np.ndarray | None = None
    thrust_norm: float = 0.0


@dataclass(frozen=True)
class MotorTarget:
    """Four motor voltages (1 front, 2 left, 3 rear, 4 right)."""

    volts: np.ndarray = _vec(4)


Target = PositionTarget | AttitudeTarget | MotorTarget

__all__ = ["AttitudeTarget", "MotorTarget", "PositionTarget", "Target"]
