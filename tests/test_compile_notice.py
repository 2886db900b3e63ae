"""The first-run notice: one line per group when numba compiles, nothing when it does not.

The reference is numba's own count of compiles (``dispatcher.stats.cache_misses``).
"""

from __future__ import annotations

import io

from numba import njit
from numba.core import event

from core.compile_notice import CompileNotice

GROUP = __name__.split(".")[0]


def _kernels():
    # fresh functions (not cached): each first call compiles
    @njit
    def inner(x):
        return x * 2.0

    @njit
    def outer(x):
        return inner(x) + 1.0

    @njit
    def other(x):
        return x - 1.0

    return inner, outer, other


def test_that_a_compile_is_announced_once_per_group_and_a_compiled_call_is_not():
    inner, outer, other = _kernels()
    out = io.StringIO()
    notice = CompileNotice(out, groups={GROUP: ("the test kernels", 1.0, 3.0)})
    with event.install_listener("numba:compile", notice):
        assert outer(1.0) == 3.0  # compiles outer, and inner while compiling it
        assert other(1.0) == 0.0  # a second compile of the same group: no second line
        assert outer(2.0) == 5.0  # compiled already: numba compiles nothing
    assert sum(sum(f.stats.cache_misses.values()) for f in (inner, outer, other)) == 3
    assert out.getvalue() == ("compiling the test kernels (first run, ~1-3 s; cached for the "
                              "next runs)...\n")


def test_that_kernels_of_other_packages_are_not_announced():
    _, outer, _ = _kernels()
    out = io.StringIO()
    with event.install_listener("numba:compile", CompileNotice(out, groups={})):
        outer(1.0)
    assert sum(outer.stats.cache_misses.values()) == 1
    assert out.getvalue() == ""
