"""``python -m sitl_plant.native_build``: the flight's plant kernels compiled ahead of time.

``make`` runs it.  It compiles, with numba's ahead-of-time compiler (``core.aot``), the same
Python functions numba's JIT compiles at run time -- ``sitl_plant.kernels``' serial batch steps
and single-vehicle step, ``sitl_plant.tick_kernel.after_physics`` -- into
``sitl_plant/_native.<abi>.so``, with ``_native.key`` (the hash of their sources) beside it;
``sitl_plant.native`` runs it when the key matches, the JIT kernels otherwise.
"""

from __future__ import annotations

import sys

from sitl_plant.native import AOT

C1 = "f8[::1]"
C2 = "f8[:,::1]"


def _kernels():
    from sitl_plant import kernels

    return kernels


def _tick():
    from sitl_plant import tick_kernel

    return tick_kernel


#: exported name -> (the dispatcher, the numba signature it is compiled for)
EXPORTS = {
    "batch_full": (lambda: _kernels()._step_batch_full_serial,
                   f"void({C2},{C2},{C2},{C2},f8,i8)"),
    "batch_thesis": (lambda: _kernels()._step_batch_thesis_serial,
                     f"void({C2},{C2},{C2},{C2},f8,i8)"),
    "step_n": (lambda: _kernels().step_n, f"void({C1},{C1},{C1},{C1},f8,i8,b1)"),
    "after_physics": (lambda: _tick().after_physics,
                      f"i8({C1},{C1},f8,{C1},{C1},{C2},{C1},i8)"),
}


def main(argv: list[str] | None = None) -> int:
    from core.aot import build_main

    return build_main(AOT, EXPORTS, argv)


if __name__ == "__main__":
    sys.exit(main())
