"""The configs and data the project ships, found through :mod:`importlib.resources`.

The repository's ``configs/`` and ``data/`` are where users read and edit them (the README and
the docs name them there).  ``core/configs`` and ``core/data`` are symbolic links to them, so
``importlib.resources.files("core")`` reaches the same files in every way the code is run:

* from a checkout (``PYTHONPATH=.``) or an editable install: ``core/`` is the repository's, and
  the links lead to the repository's folders, so an edit there is what the next run reads;
* from a wheel or a non-editable ``pip install .``: setuptools follows the links when it builds
  and copies the files into the package (``[tool.setuptools.package-data]`` in pyproject.toml),
  so they are found wherever the command runs from.

A path a user gives (on the command line, or in a mission's ``vehicle:``) is read as given,
relative to the current folder.  :func:`resolve` adds one fallback: a relative path that starts
with ``configs/`` or ``data/`` and does not exist there names the shipped file, so the shipped
missions' ``vehicle: configs/vehicles/poyi2014.yaml`` works from any folder.

Everything here returns :class:`pathlib.Path`: the package is installed as files (wheels are
unpacked), and the callers open, glob and ``numpy.load`` them as paths.
"""

from __future__ import annotations

from importlib.resources import files
from pathlib import Path

#: the shipped folders, by the name they have in the repository and inside ``core/``
CONFIGS = "configs"
DATA = "data"
SHIPPED = (CONFIGS, DATA)


def _package_root() -> Path:
    root = files("core")
    if not isinstance(root, Path):  # a zip import: nothing in the project reads from one
        raise RuntimeError(f"core is not installed as files ({root!r}); install fnn-gcs as a "
                           "wheel or from a checkout")
    return root


def shipped_dir(kind: str) -> Path:
    """The folder ``configs`` or ``data`` as the running code sees it (not resolved)."""
    if kind not in SHIPPED:
        raise ValueError(f"unknown shipped folder {kind!r} (known: {', '.join(SHIPPED)})")
    return _package_root() / kind


def config_path(*parts: str) -> Path:
    """A file or folder under the shipped ``configs/``: ``config_path("missions", "x.yaml")``."""
    return shipped_dir(CONFIGS).joinpath(*parts)


def data_path(*parts: str) -> Path:
    """A file under the shipped ``data/``: ``data_path("table_6_1_vertical_thrust.csv")``."""
    return shipped_dir(DATA).joinpath(*parts)


def config_names(folder: str, suffix: str = ".yaml") -> list[str]:
    """The sorted stems of ``configs/FOLDER/*SUFFIX``: the names a command accepts."""
    return sorted(p.stem for p in config_path(folder).glob(f"*{suffix}"))


def resolve(path: str | Path) -> Path:
    """A user-given or file-given path: as given, else the shipped file it names.

    Absolute paths and relative paths that exist from the current folder come back unchanged;
    a relative ``configs/...`` or ``data/...`` that does not exist there is the shipped file
    (which may not exist either: the caller reports that).
    """
    p = Path(path)
    if p.is_absolute() or p.exists() or not p.parts or p.parts[0] not in SHIPPED:
        return p
    return shipped_dir(p.parts[0]).joinpath(*p.parts[1:])


def display(path: str | Path) -> str:
    """How to name ``path`` in a message: ``configs/...``/``data/...`` for a shipped file."""
    p = Path(path)
    if not p.is_absolute():
        return str(p)
    for kind in SHIPPED:
        root = shipped_dir(kind)
        for cand_root, cand in ((root, p), (root.resolve(), p.resolve())):
            try:
                return str(Path(kind) / cand.relative_to(cand_root))
            except ValueError:
                continue
    return str(p)
