"""Typed exceptions of the ground station, and the set of errors that mean "bad input"."""

from __future__ import annotations

from core.errors import BAD_INPUT_ERRORS, BadInput


class GcsError(Exception):
    """Base of the ground station's errors."""


class BadInputError(GcsError, BadInput):
    """A CLI argument, mission or spec is invalid: exit status 2."""


class VehicleControlledError(GcsError, BadInput):
    """The vehicle is controlled by another ground station: exit status 2."""


__all__ = ["BAD_INPUT_ERRORS", "BadInputError", "GcsError", "VehicleControlledError"]
