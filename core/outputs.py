"""Output paths checked before any work, and strict JSON out.

``check_output_dir(path, option)`` / ``check_output_file(path, option)`` raise
``OutputPathError`` (one line naming the option, exit status 2) unless the directory / file can
be created or written: a path that is an existing file where a directory is wanted (or the
reverse), a path under a file, a read-only place (``/proc``, a directory without write
permission).  The check creates and removes a probe file in the nearest existing directory, so
it leaves nothing behind and answers what the kernel would (root's ``os.access`` says yes to
``/proc``).

``dumps(obj)`` is ``json.dumps`` with every non-finite float (NaN, +-inf, numpy's too) turned
into ``null``, and ``allow_nan=False``: what it writes is strict JSON.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from core.errors import BadInput


class OutputPathError(BadInput):
    """An output path cannot be written."""


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists():
        if p.parent == p:
            break
        p = p.parent
    return p


def _probe(directory: Path, option: str, target: Path) -> None:
    try:
        fd, name = tempfile.mkstemp(prefix=".fnn-gcs-probe-", dir=directory)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise OutputPathError(f"{option}: cannot write {target}: {exc.strerror or exc}",
                              option) from None


def check_output_dir(path: str | os.PathLike | None, option: str) -> Path | None:
    """A directory that exists or can be created, and is writable."""
    if path is None:
        return None
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise OutputPathError(f"{option}: {p} is a file, not a directory", option)
    base = _nearest_existing(p)
    if not base.is_dir():
        raise OutputPathError(f"{option}: {p} is under {base}, which is a file", option)
    _probe(base, option, p)
    return p


def check_output_file(path: str | os.PathLike | None, option: str) -> Path | None:
    """A file that can be created (or overwritten) where it is named."""
    if path is None:
        return None
    p = Path(path)
    if p.is_dir():
        raise OutputPathError(f"{option}: {p} is a directory, not a file", option)
    if p.exists() and not os.access(p, os.W_OK):
        raise OutputPathError(f"{option}: {p} is not writable", option)
    base = _nearest_existing(p.parent)
    if not base.is_dir():
        raise OutputPathError(f"{option}: {p} is under {base}, which is a file", option)
    _probe(base, option, p)
    return p


def finite_or_none(obj: Any) -> Any:
    """``obj`` with every non-finite float replaced by None (dicts, lists, tuples, numpy)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite_or_none(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_none(v) for v in obj]
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return finite_or_none(obj.item())
        if isinstance(obj, np.ndarray):
            return finite_or_none(obj.tolist())
    except ImportError:  # pragma: no cover - numpy is a dependency
        pass
    return obj


def dumps(obj: Any, **kw) -> str:
    """Strict JSON: ``null`` for NaN / inf, never a bare ``NaN``."""
    return json.dumps(finite_or_none(obj), allow_nan=False, **kw)
