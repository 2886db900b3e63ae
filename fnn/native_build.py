"""``python -m fnn.native_build``: the fuzzy-neural controller's step compiled ahead of time.

``make`` runs it: ``fnn.kernels._fused_step`` (with the kernels it calls) into
``fnn/_native.<abi>.so`` and ``_native.key`` (``core.aot``, ``fnn.native``).
"""

from __future__ import annotations

import sys

from fnn.native import AOT


def _signature():
    """``_fused_step``'s argument types, as ``FnnHierarchy`` passes them (C-contiguous
    float64 / int64 / bool arrays, a network group as a tuple of seven arrays)."""
    from numba import types as t

    c1, c2, c3 = (t.Array(t.float64, n, "C") for n in (1, 2, 3))
    b1, i2 = t.Array(t.boolean, 1, "C"), t.Array(t.int64, 2, "C")
    group = t.Tuple((c2, c3, c3, i2, c3, c1, c1))
    return t.void(t.float64, c1, c1, c1, c1, c1, b1, c1, c1, group, group, group, t.boolean,
                  c1, c2, c2, c1, b1, c1, c1, c1, c1, c1, c2, c1, c1)


def _exports():
    from fnn import kernels

    return {"fused_step": (lambda: kernels._fused_step, _signature())}


def main(argv: list[str] | None = None) -> int:
    from core.aot import build_main

    return build_main(AOT, _exports(), argv)


if __name__ == "__main__":
    sys.exit(main())
