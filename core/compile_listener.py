"""The numba event listener behind ``core.compile_notice`` (this module imports numba)."""

from __future__ import annotations

import logging
import sys
import time
from typing import TextIO

from numba.core import event

log = logging.getLogger("core.compile_notice")

#: top-level package of a kernel -> (what to call the group, measured cold compile: fastest and
#: slowest seconds)
GROUPS: dict[str, tuple[str, float, float]] = {
    "sitl_plant": ("the plant kernels", 15.0, 45.0),
    "fnn": ("the controller kernels", 5.0, 20.0),
}


class CompileNotice(event.Listener):
    """Says once per group when numba starts compiling the project's kernels."""

    def __init__(self, stream: TextIO | None = None, groups=None) -> None:
        self.stream = stream
        self.groups = GROUPS if groups is None else groups
        self.announced: set[str] = set()
        self._depth = 0
        self._started_s = 0.0
        self._group: str | None = None

    def _group_of(self, ev: event.Event) -> str | None:
        dispatcher = (ev.data or {}).get("dispatcher")
        module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
        top = module.split(".")[0]
        return top if top in self.groups else None

    def on_start(self, ev: event.Event) -> None:
        self._depth += 1
        if self._depth != 1:  # a kernel compiled while compiling its caller
            return
        self._group = self._group_of(ev)
        self._started_s = time.perf_counter()  # wall time of a compile, not a simulation clock
        if self._group is None or self._group in self.announced:
            return
        self.announced.add(self._group)
        label, low_s, high_s = self.groups[self._group]
        print(f"compiling {label} (first run, ~{low_s:.0f}-{high_s:.0f} s; cached for the next "
              "runs)...", file=self.stream or sys.stderr, flush=True)

    def on_end(self, ev: event.Event) -> None:
        self._depth -= 1
        if self._depth == 0 and self._group is not None:
            log.debug("numba compiled %s in %.1f s", self._group,
                      time.perf_counter() - self._started_s)
