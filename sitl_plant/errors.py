"""Typed exceptions of the plant domain."""

from __future__ import annotations

from core.errors import BadInput


class PlantError(Exception):
    """Base of the plant's errors."""


class PlantConfigError(PlantError, BadInput):
    """A vehicle, wind or sensor configuration is invalid.  ``field`` names what is wrong."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message, field)
