"""Typed exceptions of the ground station, and the set of errors that mean "bad input"."""

from __future__ import annotations

from sitl_plant.errors import PlantConfigError


class GcsError(Exception):
    """Base of the ground station's errors."""


class BadInputError(GcsError, ValueError):
    """A CLI argument, mission or spec is invalid: exit status 2."""


# Every exception type that means the user's input was wrong (exit 2, one line).
BAD_INPUT_ERRORS: tuple[type[BaseException], ...] = (BadInputError, PlantConfigError)


def register_bad_input(*types: type[BaseException]) -> None:
    """Let another domain declare its configuration errors as bad input."""
    global BAD_INPUT_ERRORS
    BAD_INPUT_ERRORS = tuple(dict.fromkeys(BAD_INPUT_ERRORS + types))
