"""Clocks: one interface, two implementations.

``SimClock`` is simulated (lockstep) time, advanced explicitly by whoever owns the loop;
``RealTimeClock`` is the wall clock, and the only place in the project that calls
``time.monotonic()`` / ``time.sleep()``.  Every other module receives a clock.
"""

from __future__ import annotations

import time
from typing import Protocol, runtime_checkable


@runtime_checkable
class Clock(Protocol):
    """Monotonic time source in seconds."""

    def now(self) -> float:
        """Current time in seconds."""
        ...

    def sleep_until(self, t_s: float) -> None:
        """Block (real time) or advance (simulated time) until ``t_s``."""
        ...

    @property
    def is_realtime(self) -> bool:
        """True when the clock follows the wall clock."""
        ...


class SimClock:
    """Simulated time.  ``sleep_until`` advances time; it never blocks."""

    def __init__(self, start_s: float = 0.0) -> None:
        self._t = float(start_s)

    def now(self) -> float:
        return self._t

    def sleep_until(self, t_s: float) -> None:
        if t_s > self._t:
            self._t = float(t_s)

    def advance(self, dt_s: float) -> float:
        """Move time forward by ``dt_s`` and return the new time."""
        if dt_s < 0:
            raise ValueError(f"dt_s must be >= 0, got {dt_s}")
        self._t += dt_s
        return self._t

    @property
    def is_realtime(self) -> bool:
        return False


class RealTimeClock:
    """Wall-clock time from ``time.monotonic``, zeroed at construction."""

    def __init__(self) -> None:
        self._t0 = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._t0

    def sleep_until(self, t_s: float) -> None:
        delay = t_s - self.now()
        if delay > 0:
            time.sleep(delay)

    def wall_time_s(self) -> float:
        """Seconds since the epoch, for timestamps in records (tlog)."""
        return time.time()

    @property
    def is_realtime(self) -> bool:
        return True
