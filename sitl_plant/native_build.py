"""Build ``sitl_plant._native``: the flight's plant kernels compiled ahead of time.

``python -m sitl_plant.native_build`` (``make`` runs it) compiles, with numba's ahead-of-time
compiler (``numba.pycc``), the same Python functions numba's JIT compiles at run time
(``sitl_plant.kernels``' serial batch steps and single-vehicle step, ``sitl_plant.tick_kernel``'s
``after_physics``) into one C extension module beside this file, and writes
``_native.key``: the hash of the sources it was built from (``sitl_plant.native.source_key``).
A process that finds both, and a key equal to its sources' hash, runs that module and never
imports numba (~0.3 s of a ``gcs fly`` process, and numba's per-call argument typing);
otherwise it runs the JIT kernels as before (``sitl_plant.native``).

The machine code is for a generic x86-64 (or the platform's baseline) CPU, so a built tree
runs on any machine of its platform; no fastmath, the same IEEE operations in the same order
as the JIT's (``tests/test_native.py`` compares the two bit for bit).  The module and the key
are written to a temporary directory first and moved into place, key last: an interrupted
build leaves the previous module or none, never a module with a wrong key.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

log = logging.getLogger(__name__)

#: exported name -> (module, function attribute, numba signature)
C1 = "f8[::1]"
C2 = "f8[:,::1]"
EXPORTS: dict[str, tuple[str, str, str]] = {
    "batch_full": ("sitl_plant.kernels", "_step_batch_full_serial",
                   f"void({C2},{C2},{C2},{C2},f8,i8)"),
    "batch_thesis": ("sitl_plant.kernels", "_step_batch_thesis_serial",
                     f"void({C2},{C2},{C2},{C2},f8,i8)"),
    "step_n": ("sitl_plant.kernels", "step_n", f"void({C1},{C1},{C1},{C1},f8,i8,b1)"),
    "after_physics": ("sitl_plant.tick_kernel", "after_physics",
                      f"i8({C1},{C1},f8,{C1},{C1},{C2},{C1},i8)"),
}


def build(out_dir: Path | None = None) -> Path:
    """Compile the module into ``out_dir`` (this package's folder); returns the module's path."""
    import importlib

    from numba.pycc import CC

    from sitl_plant import native

    out_dir = Path(__file__).parent if out_dir is None else Path(out_dir)
    key = native.source_key()  # of the sources as they are now, before compiling them
    with tempfile.TemporaryDirectory(prefix="native-build-") as tmp:
        cc = CC(native.MODULE)
        cc.output_dir = tmp
        cc.verbose = False
        for name, (module, attr, sig) in EXPORTS.items():
            dispatcher = getattr(importlib.import_module(module), attr)
            cc.export(name, sig)(dispatcher.py_func)
        cc.compile()
        (built,) = Path(tmp).glob(f"{native.MODULE}.*")
        target = out_dir / built.name
        for stale in out_dir.glob(f"{native.MODULE}.*"):  # another ABI's build, an old key
            stale.unlink()
        shutil.move(str(built), str(target.with_name(target.name + ".tmp")))
        os.replace(target.with_name(target.name + ".tmp"), target)
        key_tmp = Path(tmp) / native.KEY_FILE
        key_tmp.write_text(key + "\n")
        shutil.move(str(key_tmp), str(out_dir / (native.KEY_FILE + ".tmp")))
        os.replace(out_dir / (native.KEY_FILE + ".tmp"), out_dir / native.KEY_FILE)
    return target


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sitl_plant.native_build",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", type=Path, default=None,
                        help="where to write the module (default: the sitl_plant package)")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()  # wall time of a build, not a simulation clock
    try:
        path = build(args.out_dir)
    except Exception as exc:  # a build that fails leaves the JIT path, and says why
        print(f"sitl_plant.native_build: not built ({type(exc).__name__}: {exc}); flights "
              "use numba's JIT kernels", file=sys.stderr)
        return 1
    print(f"sitl_plant.native_build: {path.name} in {time.perf_counter() - t0:.0f} s",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
