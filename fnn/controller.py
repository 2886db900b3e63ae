"""The ground station's controller interface: the PID baseline and the fuzzy-neural controller
both sit behind it.

A controller turns a state estimate (NED / FRD, from telemetry) and a position target into a
command for the vehicle: four motor voltages (``np.ndarray`` of shape (4,), motors 1 front,
2 left, 3 rear, 4 right; sent as actuator commands) or an ``AttitudeTarget`` (sent as
SET_ATTITUDE_TARGET, tracked by the vehicle's on-board attitude loops).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from sitl_plant.control_types import AttitudeTarget, PositionTarget, StateEstimate

Command = np.ndarray | AttitudeTarget

#: the ground controller's output modes
MODES = ("offboard-motors", "offboard-attitude")


@runtime_checkable
class Controller(Protocol):
    """What the ground station flies with."""

    name: str

    def reset(self) -> None:
        """Forget integrators, filters and timing (before a new flight)."""
        ...

    def update(self, t_s: float, estimate: StateEstimate, target: PositionTarget) -> Command:
        """One control step at time ``t_s`` (s, the controller's clock)."""
        ...
