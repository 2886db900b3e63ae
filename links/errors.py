"""Typed exceptions of the links domain (transports, link emulator, profiles, tlog)."""

from __future__ import annotations

from core.errors import BadInput


class LinkError(Exception):
    """Base of the links domain's errors."""


class LinkConfigError(LinkError, BadInput):
    """A transport URL, link profile or link option is invalid.

    ``url`` is the offending transport URL and ``field`` the offending profile field, when known.
    """

    def __init__(self, message: str, *, url: str | None = None, field: str | None = None) -> None:
        super().__init__(message, field)
        self.url = url


class LinkOpenError(LinkConfigError):
    """A well-formed transport URL names a resource that cannot be opened (port in use...)."""


class LinkProfileError(LinkConfigError):
    """A link profile is missing or invalid; ``field`` names the offending field."""


class TlogFormatError(LinkError, BadInput):
    """A telemetry log is truncated or does not hold MAVLink frames where it should."""


class LinkClosedError(LinkError):
    """A frame was sent on a transport that has been closed."""
