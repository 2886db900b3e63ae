"""The plant kernels a flight calls: ahead of time when built, numba's JIT otherwise.

``sitl_plant.kernels`` and ``sitl_plant.tick_kernel`` are numba ``@njit`` kernels; a process
that calls them imports numba (~0.25 s), loads their machine code from numba's cache (or
compiles it, a first run) and pays numba's argument typing at every call.
``python -m sitl_plant.native_build`` (run by ``make``) compiles the same functions ahead of
time into ``sitl_plant._native`` with the hash of their sources beside it (``core.aot``).  The
functions here run that module when it is there and its hash is the one of the sources as they
are now, and the JIT kernels otherwise -- a source tree edited since its build, a wheel install
(the wheel carries no compiled module), or ``FNN_GCS_NATIVE=0`` in the environment.  Both
paths are the same arithmetic (``tests/test_native.py``: bit for bit, kernel by kernel and over
flights).

Only the calls a flight makes on one thread go ahead of time: a batch of ``SERIAL_BELOW`` or
more vehicles runs the JIT's parallel kernels (``sitl_plant.kernels.step_batch``).
"""

from __future__ import annotations

from pathlib import Path

from core.aot import ENV, AotModule
from sitl_plant.kernel_layout import SERIAL_BELOW

__all__ = ["AOT", "ENV", "after_physics_kernel", "step_batch", "step_n", "using_aot"]

_HERE = Path(__file__).parent
#: the module, made of these sources (this package's kernels, their layouts and the build)
AOT = AotModule("sitl_plant", _HERE, "_native", [_HERE / n for n in (
    "kernels.py", "kernel_layout.py", "tick_kernel.py", "tick_layout.py", "native_build.py")])
KERNELS, TICK = "sitl_plant.kernels", "sitl_plant.tick_kernel"  # the JIT kernels' modules


def using_aot() -> bool:
    return AOT.load() is not None


def step_batch(X, U, W, P, dt, n_steps, is_full) -> None:
    """``sitl_plant.kernels.step_batch``: ``N`` vehicles (rows of C-contiguous float64 ``X``,
    ``U``, ``W``, ``P``) ``n_steps`` RK4 steps in place."""
    m = AOT.load()
    if m is not None and X.shape[0] < SERIAL_BELOW:
        (m.batch_full if is_full else m.batch_thesis)(X, U, W, P, dt, n_steps)
    else:
        AOT.jit(KERNELS).step_batch(X, U, W, P, dt, n_steps, is_full)


def step_n(x, u, wind, P, dt, n_steps, is_full) -> None:
    """``sitl_plant.kernels.step_n``: one vehicle's state ``n_steps`` RK4 steps in place."""
    m = AOT.load()
    if m is not None:
        m.step_n(x, u, wind, P, dt, n_steps, bool(is_full))
    else:
        AOT.jit(KERNELS).step_n(x, u, wind, P, dt, n_steps, is_full)


def after_physics_kernel():
    """``sitl_plant.tick_kernel.after_physics`` as this process runs it (a callable with the
    kernel's arguments: ``x, volts, t, S, P, NB, T, mode`` -> code)."""
    m = AOT.load()
    return m.after_physics if m is not None else AOT.jit(TICK).after_physics
