"""The project's small interfaces, written down in one place (like RotorPy's
``controllers/controller_template.py``).

* :class:`Controller` -- a ground-station flight controller (``fnn.pid.PidController``,
  ``fnn.flight.FnnFlightController``).  Every ``update`` call receives:

  - ``t_s``: the controller's clock (s).  Steps are expected at ``1 / rate`` apart; a controller
    derives its ``dt`` from successive ``t_s`` (the first step, or a stall, takes its period).
  - ``estimate``: :class:`core.estimate.StateEstimate`, NED / FRD (from telemetry).
  - ``target``: :class:`core.setpoints.PositionTarget` (position, feed-forward velocity and
    acceleration, heading).

  and returns a :data:`Command`: four motor voltages (``np.ndarray`` of shape (4,), motors 1
  front, 2 left, 3 rear, 4 right; sent as actuator commands) in ``ControlMode.OFFBOARD_MOTORS``,
  or an :class:`core.setpoints.AttitudeTarget` (sent as SET_ATTITUDE_TARGET, tracked by the
  vehicle's on-board loops) in ``ControlMode.OFFBOARD_ATTITUDE``.  ``reset()`` forgets
  integrators, filters and timing before a new flight.  A controller is built from
  ``core.vehicle.VehicleParams`` (``params.for_plant(model)`` in simulation) and its gains; it
  never imports the simulator.

* :class:`OnboardController` -- the vehicle's own loops, called at the on-board rate
  (>= 250 Hz) with any :data:`core.setpoints.Target`; returns four motor voltages.

* :class:`Clock` -- a monotonic time source (``links.clock`` has the simulated and the
  real-time implementations).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from core.estimate import StateEstimate
from core.setpoints import AttitudeTarget, PositionTarget, Target

#: what a ground controller returns: four volts, or an attitude target
Command = np.ndarray | AttitudeTarget


@runtime_checkable
class Controller(Protocol):
    """What the ground station flies with (see the module docstring)."""

    name: str

    def reset(self) -> None:
        """Forget integrators, filters and timing (before a new flight)."""
        ...

    def update(self, t_s: float, estimate: StateEstimate, target: PositionTarget) -> Command:
        """One control step at time ``t_s`` (s, the controller's clock)."""
        ...


@runtime_checkable
class OnboardController(Protocol):
    """The vehicle's on-board loops, injected into the SITL firmware.

    ``update`` is called at the on-board rate (>= 250 Hz) and returns four motor voltages."""

    def reset(self) -> None: ...

    def update(self, t_s: float, estimate: StateEstimate, target: Target) -> np.ndarray: ...


@runtime_checkable
class Clock(Protocol):
    """Monotonic time source in seconds."""

    def now(self) -> float:
        """Current time in seconds."""
        ...

    def sleep_until(self, t_s: float) -> None:
        """Block (real time) or advance (simulated time) until ``t_s``."""
        ...

    @property
    def is_realtime(self) -> bool:
        """True when the clock follows the wall clock."""
        ...


__all__ = ["Clock", "Command", "Controller", "OnboardController"]
