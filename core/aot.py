"""numba kernels compiled ahead of time: a package's C extension module and its sources' hash.

A numba ``@njit`` kernel costs a process numba's import (~0.25 s), a cache load (or, on a first
run, a compile) and numba's argument typing at every call.  ``numba.pycc`` compiles the same
Python functions ahead of time into a C extension that imports in well under a millisecond and
needs no numba at run time.  :class:`AotModule` is one such module of a package
(``sitl_plant._native``, ``fnn._native``):

* :meth:`AotModule.build` compiles the package's exports into the package's folder and writes
  ``<name>.key`` beside it, the sha256 of the source files the kernels are made of (key last,
  each file moved into place whole: an interrupted build leaves no module, or the old one);
* :meth:`AotModule.load` returns the module when it is built from the sources as they are now
  (the key matches), and None otherwise -- not built (a wheel install carries no compiled
  module), built from other sources (edited since), another interpreter's build, or
  ``FNN_GCS_NATIVE=0`` in the environment.  The package then runs numba's JIT kernels: the
  same functions, the same results.

The machine code is for the platform's baseline CPU (no ``-march=native``): a built tree runs on
any machine of its platform.  No fastmath, so the IEEE operations are the JIT's, in its order
(each package's ``tests/test_native*.py`` compares the two bit for bit).  This module imports no
numba; :meth:`AotModule.build` does.
"""

from __future__ import annotations

import hashlib
import importlib
import logging
import os
import shutil
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from types import ModuleType

log = logging.getLogger(__name__)

#: ``FNN_GCS_NATIVE=0``: every package runs numba's JIT kernels even where a module is built
ENV = "FNN_GCS_NATIVE"


class AotModule:
    """The ahead-of-time module ``package.name`` in folder ``folder``, made of ``sources``."""

    def __init__(self, package: str, folder: Path, name: str, sources: Sequence[Path]) -> None:
        self.package = package
        self.folder = Path(folder)
        self.name = name
        self.sources = tuple(Path(s) for s in sources)
        self._module: ModuleType | None = None
        self._chosen = False
        self._jit: dict[str, ModuleType] = {}

    @property
    def key_path(self) -> Path:
        return self.folder / f"{self.name}.key"

    def source_key(self) -> str:
        """sha256 over the sources (name and text of each, in order): what the key file holds."""
        h = hashlib.sha256()
        for path in self.sources:
            h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
        return h.hexdigest()

    def built_key(self) -> str | None:
        try:
            return self.key_path.read_text().strip()
        except OSError:
            return None

    def _load(self) -> ModuleType | None:
        if os.environ.get(ENV, "").strip() == "0":
            return None
        built = self.built_key()
        if built is None:
            return None
        if built != self.source_key():
            log.info("%s.%s was built from other sources: numba's JIT kernels run "
                     "(python -m %s.native_build rebuilds it)", self.package, self.name,
                     self.package)
            return None
        try:
            return importlib.import_module(f"{self.package}.{self.name}")
        except ImportError as exc:  # another platform's or interpreter's build
            log.info("%s.%s does not load here (%s): numba's JIT kernels run", self.package,
                     self.name, exc)
            return None

    def load(self) -> ModuleType | None:
        """The module, or None when this process runs the JIT kernels (decided once)."""
        if not self._chosen:
            self._module, self._chosen = self._load(), True
        return self._module

    def jit(self, module: str) -> ModuleType:
        """The module of numba's JIT kernels ``module`` (imported on first use: numba, and a
        compile on a first run), for what runs without the ahead-of-time module."""
        m = self._jit.get(module)
        if m is None:
            m = self._jit[module] = importlib.import_module(module)
        return m

    def reset(self) -> None:
        """Decide again at the next :meth:`load` (tests)."""
        self._module, self._chosen = None, False

    def build(self, exports: dict[str, tuple[Callable[[], object], object]],
              out_dir: Path | None = None) -> Path:
        """Compile ``exports`` (exported name -> (a function returning the numba dispatcher or
        Python function, its numba signature)) into ``out_dir`` (the package's folder); returns
        the module's path."""
        from numba.pycc import CC

        out_dir = self.folder if out_dir is None else Path(out_dir)
        key = self.source_key()  # of the sources as they are now, before compiling them
        with tempfile.TemporaryDirectory(prefix="aot-build-") as tmp:
            cc = CC(self.name)
            cc.output_dir = tmp
            cc.verbose = False
            for exported, (get, sig) in exports.items():
                fn = get()
                cc.export(exported, sig)(getattr(fn, "py_func", fn))
            cc.compile()
            (built,) = Path(tmp).glob(f"{self.name}.*")
            for stale in out_dir.glob(f"{self.name}.*"):  # another ABI's build, the old key
                stale.unlink()
            target = out_dir / built.name
            _move_into_place(built, target)
            key_tmp = Path(tmp) / self.key_path.name
            key_tmp.write_text(key + "\n")
            _move_into_place(key_tmp, out_dir / self.key_path.name)
        self.reset()
        return target


def _move_into_place(src: Path, dst: Path) -> None:
    tmp = dst.with_name(dst.name + ".tmp")
    shutil.move(str(src), str(tmp))
    os.replace(tmp, dst)


def build_main(aot: AotModule, exports: dict, argv: list[str] | None = None) -> int:
    """``python -m <package>.native_build [--out-dir DIR]``: build, say so on stderr; 1 (the
    JIT kernels stay in use) when numba or the C compiler cannot build it."""
    import argparse
    import sys
    import time

    prog = f"python -m {aot.package}.native_build"

    class _OneLine(argparse.ArgumentParser):
        def error(self, message: str):  # a bad argument: one line, exit 2
            self.exit(2, f"{prog}: error: {message}\n")

    parser = _OneLine(prog=prog, description=f"compile {aot.package}'s kernels ahead of "
                                             f"time into {aot.package}/{aot.name}")
    parser.add_argument("--out-dir", type=Path, default=None,
                        help=f"where to write the module (default: the {aot.package} package)")
    args = parser.parse_args(argv)
    if args.out_dir is not None and not args.out_dir.is_dir():
        parser.error(f"--out-dir {args.out_dir}: no such directory")
    t0 = time.perf_counter()  # wall time of a build, not a simulation clock
    try:
        path = aot.build(exports, args.out_dir)
    except Exception as exc:  # a failed build leaves the JIT kernels in use, and says why
        print(f"{aot.package}.native_build: not built ({type(exc).__name__}: {exc}); "
              "numba's JIT kernels run instead", file=sys.stderr)
        return 1
    print(f"{aot.package}.native_build: {path.name} in {time.perf_counter() - t0:.0f} s",
          file=sys.stderr)
    return 0
