"""Moved to ``core`` (``core.setpoints``, ``core.estimate``, ``core.protocols``); this module
re-exports them until the issue-10 merge removes it."""

from __future__ import annotations

from core.estimate import StateEstimate
from core.protocols import OnboardController
from core.setpoints import AttitudeTarget, MotorTarget, PositionTarget, Target

__all__ = ["AttitudeTarget", "MotorTarget", "OnboardController", "PositionTarget",
           "StateEstimate", "Target"]
