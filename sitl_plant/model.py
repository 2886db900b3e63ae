"""The plant interface shared by both fidelity levels, and ground truth in NED/FRD.

A model is a pure right-hand side ``derivative(t, x, u, params, wind_ned_mps) -> xdot`` over a
state vector whose layout the model describes with named slices (``StateLayout``), plus
conversions between that vector and ``Truth`` (always NED/FRD).  ``x`` may be one vehicle, shape
``(n,)``, or a batch, shape ``(N, n)``.  Integration lives in ``sitl_plant.integrate``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from core.vehicle import VehicleParams


class StateLayout:
    """Named slices of a state vector, derived from the field sizes (no magic indices)."""

    def __init__(self, *fields: tuple[str, int]) -> None:
        self.slices: dict[str, slice] = {}
        start = 0
        for name, size in fields:
            self.slices[name] = slice(start, start + size)
            start += size
        self.size = start
        self.names = tuple(n for n, _ in fields)

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def start(self, name: str) -> int:
        return self.slices[name].start


@dataclass(frozen=True)
class Truth:
    """Ground truth of one vehicle, NED earth / FRD body.  Arrays may carry a leading batch axis."""

    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    quaternion: np.ndarray  # [w, x, y, z], body FRD -> earth NED
    euler_rad: np.ndarray  # [roll, pitch, yaw]
    rates_frd_rad_s: np.ndarray
    motor_speed_rad_s: np.ndarray

    @property
    def euler_deg(self) -> np.ndarray:
        return np.degrees(self.euler_rad)


class PlantModel(Protocol):
    """What a fidelity level provides."""

    name: str
    layout: StateLayout
    #: sign relating a positive FRD yaw torque demand to the 1-3 minus 2-4 rotor pair difference
    yaw_sign: float
    #: whether thrust lags the motor voltage (rotor speed dynamics between them); controllers
    #: learn both through ``VehicleParams.for_plant(model)``
    has_motor_lag: bool

    def derivative(
        self,
        t: float,
        x: np.ndarray,
        u: np.ndarray,
        params: VehicleParams,
        wind_ned_mps: np.ndarray | None = None,
    ) -> np.ndarray: ...

    def project(self, x: np.ndarray, params: VehicleParams) -> np.ndarray:
        """Constraints after an integration step (ground, quaternion norm, motor limits)."""
        ...

    def initial_state(
        self,
        params: VehicleParams,
        position_ned_m=(0.0, 0.0, 0.0),
        euler_rad=(0.0, 0.0, 0.0),
        motor_speed_rad_s=(0.0, 0.0, 0.0, 0.0),
        velocity_ned_mps=(0.0, 0.0, 0.0),
    ) -> np.ndarray: ...

    def truth(self, x: np.ndarray) -> Truth: ...


def motor_speed_derivative(omega: np.ndarray, volts: np.ndarray, p: VehicleParams) -> np.ndarray:
    """(3-65) solved for Omega_dot, with the section 8.0 speed saturation (0 .. max)."""
    wdot = p.motor_gain * (
        volts - p.motor_speed_constant_v_s_per_rad * omega - p.motor_quad_v_s2 * omega * omega
    )
    wdot = np.where((omega >= p.max_motor_speed_rad_s) & (wdot > 0), 0.0, wdot)
    return np.where((omega <= 0.0) & (wdot < 0), 0.0, wdot)


def clip_volts(u: np.ndarray, p: VehicleParams) -> np.ndarray:
    """Motor voltages saturate at the supply: 0 .. max_motor_voltage_v."""
    return np.clip(np.asarray(u, dtype=float), 0.0, p.max_motor_voltage_v)
