"""Types shared by the vehicle's on-board loops and the ground station's controllers.

They live in ``sitl_plant`` so the vehicle can define the on-board controller Protocol without
importing ``fnn`` or ``gcs``; ``fnn`` implements it, ``gcs`` composes it.  NED / FRD throughout.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


def _vec(n: int):
    return field(default_factory=lambda: np.zeros(n))


@dataclass(frozen=True)
class StateEstimate:
    """What a controller knows of the vehicle (from sensors or telemetry), NED / FRD."""

    t_s: float
    position_ned_m: np.ndarray = _vec(3)
    velocity_ned_mps: np.ndarray = _vec(3)
    quaternion: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0, 0.0]))
    euler_rad: np.ndarray = _vec(3)  # roll, pitch, yaw
    rates_frd_rad_s: np.ndarray = _vec(3)
    motor_speed_rad_s: np.ndarray | None = None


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
    """Attitude (quaternion body FRD -> NED), optional body rates, and normalised thrust.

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


@runtime_checkable
class OnboardController(Protocol):
    """The vehicle's on-board loops, injected into the SITL firmware.

    ``update`` is called at the on-board rate (>= 250 Hz) and returns four motor voltages."""

    def reset(self) -> None: ...

    def update(self, t_s: float, estimate: StateEstimate, target: Target) -> np.ndarray: ...
