"""Start-up: numba's cached kernels loaded without its full target refresh.

Before loading a cached overload, numba's ``Cache.load_overload`` calls
``target_context.refresh()``: that imports and installs every lowering and typing registry numba
has (``numba.cpython.*``, ``numba.np.*``, ``numba.typed``, jitclass, the third-party extension
entry points, ...), which a compilation needs and loading machine code from the cache does not:
~0.25 s of a ``gcs fly`` process on this machine (load ~1.4), for the plant's two kernels.

What the loading itself needs is already there or done here: the target context's own
``init()`` (the code generator, numba's C helpers and the C math functions in LLVM's symbol
table) runs when the context is made; the NRT's symbols (kernels that allocate arrays) are
registered by ``rtsys.initialize``, which :func:`install`'s ``load_overload`` calls first.
``sitl_plant.blas_probe.preload()`` (the kernels' import) installs it.
Everything that compiles refreshes the context itself (numba's ``CompilerBase.__init__``, and
``BaseContext.get_function`` on a first miss), so a cache miss, a new signature or any other
jitted function compiles exactly as before.  The registries only add implementations for the
compiler; machine code loaded from the cache runs the same either way
(``tests/test_cache_load.py`` flies with and without it).
"""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)

_installed = False


def install() -> bool:
    """Make numba's cache loads skip the registry refresh (once per process); False if numba's
    internals are not the expected ones (then nothing is changed)."""
    global _installed
    if _installed:
        return True
    try:
        from numba.core import caching
        from numba.core.runtime import rtsys
    except ImportError:  # pragma: no cover - numba without these internals
        return False
    cache_cls = getattr(caching, "Cache", None)
    needed = ("load_overload", "_load_overload", "_guard_against_spurious_io_errors")
    if cache_cls is None or not all(hasattr(cache_cls, n) for n in needed):
        log.debug("numba's Cache is not the expected one: cache loads refresh as before")
        return False
    if not callable(getattr(rtsys, "initialize", None)):
        return False

    def load_overload(self, sig, target_context):
        """``Cache.load_overload`` less ``target_context.refresh()`` (see the module)."""
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)
        # None returned if the `with` block swallows an exception

    load_overload.__wrapped__ = cache_cls.load_overload
    cache_cls.load_overload = load_overload
    _installed = True
    return True
