"""The plant kernels a flight calls: ahead of time when built, numba's JIT otherwise.

``sitl_plant.kernels`` and ``sitl_plant.tick_kernel`` are numba ``@njit`` kernels; a process
that calls them imports numba (~0.25 s), loads their machine code from numba's cache (or
compiles it, a first run) and pays numba's argument typing at every call.
``python -m sitl_plant.native_build`` (run by ``make``) compiles the same functions ahead of
time into ``sitl_plant._native`` with the hash of their sources beside it.  The functions here
run that module when it is there and its hash is the one of the sources as they are now, and
the JIT kernels otherwise -- a source tree edited since its build, a wheel install (the wheel
carries no compiled module), or ``FNN_GCS_NATIVE=0`` in the environment.  Both paths are the
same arithmetic (``tests/test_native.py``: bit for bit, kernel by kernel and over flights).

Only the calls a flight makes on one thread go ahead of time: a batch of ``SERIAL_BELOW`` or
more vehicles runs the JIT's parallel kernels (``sitl_plant.kernels.step_batch``).
"""

from __future__ import annotations

import hashlib
import importlib
import logging
import os
from pathlib import Path
from types import ModuleType

from sitl_plant.kernel_layout import SERIAL_BELOW

log = logging.getLogger(__name__)

#: the compiled module's name (``sitl_plant._native``) and the file holding its sources' hash
MODULE = "_native"
KEY_FILE = "_native.key"
#: ``FNN_GCS_NATIVE=0`` makes a process use the JIT kernels even where the module is built
ENV = "FNN_GCS_NATIVE"
#: the files whose text the compiled module is made of (this package's), hashed into its key
SOURCES = ("kernels.py", "kernel_layout.py", "tick_kernel.py", "tick_layout.py",
           "native_build.py")

_HERE = Path(__file__).parent
_aot: ModuleType | None = None
_jit_kernels: ModuleType | None = None
_jit_tick: ModuleType | None = None
_chosen = False


def source_key() -> str:
    """sha256 over the kernel sources, in ``SOURCES`` order (what ``_native.key`` holds)."""
    h = hashlib.sha256()
    for name in SOURCES:
        h.update(name.encode() + b"\0" + (_HERE / name).read_bytes() + b"\0")
    return h.hexdigest()


def _load_aot() -> ModuleType | None:
    if os.environ.get(ENV, "").strip() == "0":
        return None
    try:
        built_key = (_HERE / KEY_FILE).read_text().strip()
    except OSError:
        return None  # not built: the JIT kernels
    if built_key != source_key():
        log.info("sitl_plant/%s was built from other kernel sources: numba's JIT kernels run "
                 "(python -m sitl_plant.native_build rebuilds it)", MODULE)
        return None
    try:
        return importlib.import_module(f"sitl_plant.{MODULE}")
    except ImportError as exc:  # another platform's or interpreter's build
        log.info("sitl_plant.%s does not load here (%s): numba's JIT kernels run", MODULE, exc)
        return None


def aot() -> ModuleType | None:
    """The ahead-of-time module, or None when this process runs the JIT kernels."""
    global _aot, _chosen
    if not _chosen:
        _aot, _chosen = _load_aot(), True
    return _aot


def using_aot() -> bool:
    return aot() is not None


def _kernels() -> ModuleType:
    global _jit_kernels
    if _jit_kernels is None:
        from sitl_plant import kernels

        _jit_kernels = kernels
    return _jit_kernels


def _tick() -> ModuleType:
    global _jit_tick
    if _jit_tick is None:
        from sitl_plant import tick_kernel

        _jit_tick = tick_kernel
    return _jit_tick


def step_batch(X, U, W, P, dt, n_steps, is_full) -> None:
    """``sitl_plant.kernels.step_batch``: ``N`` vehicles (rows of C-contiguous float64 ``X``,
    ``U``, ``W``, ``P``) ``n_steps`` RK4 steps in place."""
    m = aot()
    if m is not None and X.shape[0] < SERIAL_BELOW:
        (m.batch_full if is_full else m.batch_thesis)(X, U, W, P, dt, n_steps)
    else:
        _kernels().step_batch(X, U, W, P, dt, n_steps, is_full)


def step_n(x, u, wind, P, dt, n_steps, is_full) -> None:
    """``sitl_plant.kernels.step_n``: one vehicle's state ``n_steps`` RK4 steps in place."""
    m = aot()
    if m is not None:
        m.step_n(x, u, wind, P, dt, n_steps, bool(is_full))
    else:
        _kernels().step_n(x, u, wind, P, dt, n_steps, is_full)


def after_physics_kernel():
    """``sitl_plant.tick_kernel.after_physics`` as this process runs it (a callable with the
    kernel's arguments: ``x, volts, t, S, P, NB, T, mode`` -> code)."""
    m = aot()
    return m.after_physics if m is not None else _tick().after_physics
