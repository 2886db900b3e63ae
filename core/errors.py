"""The one base of every "bad input" error, and the fixed tuple the CLI catches.

Every domain keeps its own typed errors (``links.errors.LinkConfigError``,
``sitl_plant.errors.PlantConfigError``, ``fnn.pid.PidConfigError``, ``gcs.errors.BadInputError``
...); each one that means "the user's input is wrong" subclasses :class:`BadInput`, so the CLI
catches ``BAD_INPUT_ERRORS`` (one line, exit status 2) without anybody registering anything at
import time.  Like python-control's ``exception.py``: one small module, every error a builtin's
subclass (``BadInput`` is a ``ValueError``).
"""

from __future__ import annotations

from typing import Self


class BadInput(ValueError):  # noqa: N818 - the lead's name
    """The user's input (a CLI argument, a config file, a URL) is invalid.

    ``str()`` is one line naming what is wrong.  ``field`` names the offending field (a dotted
    path such as ``offboard_motors.rate.kp_yaw_1_s``) when known; errors raised from a config
    file (``core.config``) also carry ``source`` (the file), ``line`` (1-based, or None) and
    ``why`` (the message without the location)."""

    field: str | None = None
    source: str | None = None
    line: int | None = None
    why: str | None = None

    def __init__(self, message: str = "", field: str | None = None) -> None:
        super().__init__(message)
        self.field = field

    @classmethod
    def at(cls, source: str, field: str, why: str, line: int | None = None) -> Self:
        """The error ``source:line: field: why`` (``source: why`` without a field or line).

        Subclasses whose constructor takes other arguments override this (``core.config``
        raises every file error through it)."""
        where = f"{source}:{line}" if line is not None else source
        err = cls(f"{where}: {field}: {why}" if field else f"{where}: {why}", field=field or None)
        err.source, err.line, err.why = source, line, why
        return err


#: every exception type that means bad input: the CLI prints ``str(exc)`` and exits 2
BAD_INPUT_ERRORS: tuple[type[BaseException], ...] = (BadInput,)
