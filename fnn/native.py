"""The fuzzy-neural controller's kernels as this process runs them: the whole step ahead of
time when built, numba's JIT otherwise (``core.aot``).

``python -m fnn.native_build`` (run by ``make``) compiles ``fnn.kernels._fused_step`` -- the
controller's step a flight makes at every control tick -- into ``fnn._native`` with the hash
of its sources (``fnn/kernels.py``, ``fnn/kernel_layout.py``, ``fnn/native_build.py`` and
``core/rotations.py``, whose scalar rotations it compiles in) beside it.  :func:`fused_step`
returns it when the hash matches, the JIT kernel otherwise; the other kernels (the networks
alone, the integration, the adaptation: training and the reference paths) are always the
JIT's (:func:`jit`).  ``tests/test_native_fnn.py`` compares the two paths bit for bit.
"""

from __future__ import annotations

from pathlib import Path
from types import ModuleType

from core.aot import ENV, AotModule

__all__ = ["AOT", "ENV", "fused_step", "jit", "using_aot"]

_HERE = Path(__file__).parent
AOT = AotModule("fnn", _HERE, "_native", [
    _HERE / "kernels.py", _HERE / "kernel_layout.py", _HERE / "native_build.py",
    _HERE.parent / "core" / "rotations.py"])


def jit() -> ModuleType:
    """``fnn.kernels`` (imports numba; compiles on a first run)."""
    return AOT.jit("fnn.kernels")


def using_aot() -> bool:
    return AOT.load() is not None


def fused_step():
    """``fnn.kernels._fused_step`` as this process runs it (same arguments)."""
    m = AOT.load()
    return m.fused_step if m is not None else jit()._fused_step
