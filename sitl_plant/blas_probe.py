"""Start-up: numba's BLAS probe without ``scipy.linalg``'s package import.

On the first call of any jitted function (cached or not) numba initialises its CPU target,
which imports ``numba.np.arraymath``, whose ``_check_blas`` runs ``import
scipy.linalg.cython_blas`` to see whether ``np.dot`` & co. can be compiled.  Importing that one
extension module runs ``scipy/linalg/__init__.py`` first, i.e. all of ``scipy.linalg`` and,
through scipy's array-API shim, ``numpy.f2py``: ~0.4 s of a ``gcs fly`` process on this
machine, whatever the kernels contain (a trivial ``@njit`` function pays it too; the plant's
kernels use no ``np.dot``, ``@`` or ``linalg``, so hand-written products do not avoid it).

``preload()`` loads the extension module on its own, under a bare stand-in for its package
that is removed again at once, so a later ``import scipy.linalg`` runs the real package (and
finds the module in ``sys.modules``; a one-shot import hook then sets the package's
``cython_blas`` attribute, as a normal import would have).  Any failure leaves things as they
were: numba then imports the package itself, as before.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import types

PACKAGE = "scipy.linalg"
NAME = "scipy.linalg.cython_blas"


class _SetAttributeAfterImport(importlib.abc.MetaPathFinder):
    """When ``scipy.linalg`` is imported for real, set its ``cython_blas`` attribute after it
    ran (then leave ``sys.meta_path``)."""

    def find_spec(self, fullname, path, target=None):
        if fullname != PACKAGE:
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(PACKAGE)
        if spec is None or spec.loader is None:
            return spec
        exec_module = spec.loader.exec_module

        def exec_then_attach(module):
            exec_module(module)
            if NAME in sys.modules and "cython_blas" not in vars(module):
                module.cython_blas = sys.modules[NAME]

        spec.loader = _Loader(spec.loader, exec_then_attach)
        return spec


class _Loader(importlib.abc.Loader):
    """The package's own loader, with ``exec_module`` wrapped (everything else delegated:
    ``get_filename``, ``get_resource_reader``, ...)."""

    def __init__(self, inner, exec_module) -> None:
        self._inner = inner
        self._exec = exec_module

    def __getattr__(self, name):
        return getattr(self._inner, name)

    def create_module(self, spec):
        return self._inner.create_module(spec)

    def exec_module(self, module) -> None:
        self._exec(module)


def preload() -> bool:
    """Load ``scipy.linalg.cython_blas`` without ``scipy.linalg``; False if it was not done
    (already loaded, ``scipy.linalg`` already imported, or any failure).

    Also installs :mod:`sitl_plant.cache_load` (cached kernels loaded without numba's registry
    refresh), which must be in place before the same first dispatch: called from here,
    ``sitl_plant/kernels.py`` (whose source stamps numba's cache) stays as it was."""
    from sitl_plant import cache_load

    cache_load.install()
    if NAME in sys.modules or PACKAGE in sys.modules:
        return False
    try:
        spec = importlib.util.find_spec(PACKAGE)
    except ImportError:
        return False
    if spec is None or not spec.submodule_search_locations:
        return False
    stand_in = types.ModuleType(PACKAGE)
    stand_in.__path__ = list(spec.submodule_search_locations)
    sys.modules[PACKAGE] = stand_in
    ok = False
    try:
        importlib.import_module(NAME)
        ok = True
    except Exception:
        sys.modules.pop(NAME, None)
    finally:
        if sys.modules.get(PACKAGE) is stand_in:
            del sys.modules[PACKAGE]
        scipy = sys.modules.get("scipy")  # (scipy's module __getattr__ would import linalg)
        if scipy is not None and vars(scipy).get("linalg") is stand_in:
            del scipy.linalg
    if ok:
        sys.meta_path.insert(0, _SetAttributeAfterImport())
    return ok
