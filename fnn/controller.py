"""The ground station's controller interface, now :class:`core.protocols.Controller` (the PID
baseline and the fuzzy-neural controller both implement it); re-exported here with the modes.
"""

from __future__ import annotations

from core.modes import ControlMode
from core.protocols import Command, Controller

#: the ground controller's output modes
MODES = tuple(ControlMode)

__all__ = ["MODES", "Command", "ControlMode", "Controller"]
