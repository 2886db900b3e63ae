"""The optional dependencies (pyproject's extras) and the one-line error when one is missing.

``gcs fly``, ``gcs sitl`` and ``gcs demo`` need only the core dependencies.  A command that needs
an extra checks for it first with :func:`require_extra`, so a plain ``pip install fnn-gcs``
says what to install (exit 2) instead of failing with an import traceback.
"""

from __future__ import annotations

from importlib import import_module

from gcs.errors import BadInputError


class MissingExtraError(BadInputError):
    """A command needs a package of an extra that is not installed: exit status 2."""


def require_extra(module: str, extra: str, what: str) -> None:
    """Import ``module`` (the command is about to), or raise :class:`MissingExtraError`."""
    try:
        import_module(module)
    except ImportError:
        raise MissingExtraError(f"{what} needs {module}, which is not installed: "
                                f"pip install 'fnn-gcs[{extra}]'") from None
