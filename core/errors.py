"""The one base class of every bad-input error (placeholder until the core branch merges)."""


class BadInput(ValueError):  # noqa: N818 - the base of the *Error classes
    """Input the user can fix: a config, a mission, a MAVLink frame field, a CLI argument."""
