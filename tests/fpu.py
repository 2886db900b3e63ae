"""Whether this machine's numpy sums small products in the order the compiled tick does.

``sitl_plant.tick_kernel`` sums its norms and 3 x 3 products in the order (and with the FMA)
of the OpenBLAS kernels numpy used on the machine the behaviour pin was written on; there the
compiled tick and the Python reference, and today's flights and the pin, agree bit for bit.
numpy's BLAS and SIMD paths depend on the CPU (seen: an AMD EPYC without AVX-512 sums the
same 3-vectors in another order, ~1 ulp apart), so on other machines the comparisons that
are exact on the pinning machine hold to a few ulp grown over a flight instead (measured
there: flight metrics ~1e-12 relative, the tick's state over a 20 s flight < 3e-8).
"""

from __future__ import annotations

import functools

import numpy as np


def kernel_sums(a: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """The kernel's norms and products of ``a`` (3), ``q`` (4) and ``r`` (3 x 3), compiled."""
    return _sums_kernel()(a, q, r)


@functools.cache
def _sums_kernel():
    from numba import njit

    from sitl_plant import tick_kernel as tk

    @njit
    def sums(a, q, r):
        out = np.empty(8)
        out[0] = tk._norm3(a[0], a[1], a[2])
        out[1] = tk._norm4(q[0], q[1], q[2], q[3])
        for i in range(3):
            out[2 + i] = tk._dot3(r[0, i], r[1, i], r[2, i], a[0], a[1], a[2])
            out[5 + i] = tk._row3(r[i, 0], r[i, 1], r[i, 2], a[0], a[1], a[2])
        return out

    return sums


def sample(n: int = 2000, seed: int = 11):
    """``n`` random ``(a, q, r)`` over six decades of scale."""
    from core.rotations import quat_to_matrix_normalised

    rng = np.random.default_rng(seed)
    for _ in range(n):
        a = rng.standard_normal(3) * 10.0 ** rng.uniform(-3, 3)
        q = rng.standard_normal(4)
        yield a, q, quat_to_matrix_normalised(q)


def numpy_sums(a, q, r) -> np.ndarray:
    return np.r_[np.linalg.norm(a), np.linalg.norm(q), r.T @ a, r @ a]


@functools.cache
def kernel_sums_are_numpys() -> bool:
    """True on a machine whose numpy sums as the kernel does (the behaviour pin's)."""
    return all(np.array_equal(kernel_sums(a, q, r), numpy_sums(a, q, r))
               for a, q, r in sample(500))


def as_pinned(pinned: dict) -> dict:
    """What a flight's metrics must equal: ``pinned`` itself where numpy sums as the kernel does
    (bit for bit), else ``pinned`` with its floats to 1e-9 relative (the ulp differences of
    another BLAS order; ~1e-12 seen)."""
    if kernel_sums_are_numpys():
        return pinned
    import pytest

    return {k: pytest.approx(v, rel=1e-9, abs=1e-12)
            if isinstance(v, float) and not isinstance(v, bool) else v
            for k, v in pinned.items()}
