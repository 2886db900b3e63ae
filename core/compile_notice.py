"""One line on the terminal when numba compiles the project's kernels (a first run).

Every kernel is ``@njit(cache=True)``: numba compiles it on its first call and stores the machine
code beside the source (``__pycache__``, or ``NUMBA_CACHE_DIR``), so later runs load it in
milliseconds.  The first run after an install (or after a kernel's source changed) compiles for
a while, which looked like a hang.  :func:`install` registers a listener on numba's
``numba:compile`` event, which numba raises only on a cache miss (a cache hit loads without it),
and says once per group and process what it is doing, how long it takes, and that it will not
happen again::

    compiling the plant kernels (first run, ~15-45 s; cached for the next runs)...

The ranges are measured on the project's 2-core machine, idle (load ~1.5) to shared (load ~5):
``NUMBA_CACHE_DIR=$(mktemp -d) gcs fly thesis-no-wind --no-zenoh`` compiles the plant kernels,
``--controller fnn`` the controller's too (docs/BENCHMARKS.md, "First run"); the listener logs
each compile's duration at DEBUG level.
"""

from __future__ import annotations

import sys
from typing import TextIO

_requested: tuple[TextIO | None] | None = None
_installed = None


def install(stream: TextIO | None = None) -> None:
    """Ask for the notice (once per process): registered now if numba is loaded, else when a
    kernel module loads it (:func:`kernels_imported`)."""
    global _requested
    if _requested is None:
        _requested = (stream,)
    if "numba" in sys.modules:
        _register()


def kernels_imported() -> None:
    """Called by every module that defines numba kernels, after importing numba: registers the
    notice if :func:`install` asked for it."""
    if _requested is not None:
        _register()


def _register() -> None:
    global _installed
    if _installed is None:
        from numba.core import event

        from core.compile_listener import CompileNotice

        _installed = CompileNotice(_requested[0])
        event.register("numba:compile", _installed)


def __getattr__(name: str):
    if name == "CompileNotice":  # the listener class, from the module that imports numba
        from core.compile_listener import CompileNotice

        return CompileNotice
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
