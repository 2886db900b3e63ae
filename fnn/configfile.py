"""Reading the controllers' YAML files (``configs/controllers``, ``configs/fnn``): one place for
the file-not-found and not-valid-YAML errors, each raised as the caller's typed error."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml


def read_yaml(path: Path, error: Callable[[str], Exception], what: str) -> Any:
    """The parsed contents of ``path``; ``error(message)`` (one line) when the file is missing
    (``"{what} not found: {path}"``) or is not valid YAML."""
    if not path.is_file():
        raise error(f"{what} not found: {path}")
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise error(f"{path}: not valid YAML ({exc})".replace("\n", " ")) from None
