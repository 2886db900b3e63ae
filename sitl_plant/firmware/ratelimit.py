"""Bounded work for inbound traffic: a token bucket per sender and message kind.

``RateLimiter.allow(key, t_s)`` takes one token from ``key``'s bucket (``key`` = (sysid, compid,
msgid)), refilled at ``rate_hz`` up to ``burst``; a message finding the bucket empty is dropped
by the link (``rate_limited``).  Time is the vehicle's (``t_s`` passed in).  At most
``max_keys`` buckets are kept (the oldest is forgotten first), so spoofed source ids cannot grow
memory.  The defaults (1000 messages/s, burst 1000, per sender and kind) are far above what a
ground station sends (setpoints at <= 250 Hz, mission items on request) and far below a flood.
"""

from __future__ import annotations

from collections.abc import Hashable

DEFAULT_RATE_HZ = 1000.0
DEFAULT_BURST = 1000.0
DEFAULT_MAX_KEYS = 4096


class RateLimiter:
    def __init__(self, rate_hz: float = DEFAULT_RATE_HZ, burst: float = DEFAULT_BURST,
                 max_keys: int = DEFAULT_MAX_KEYS) -> None:
        if not (rate_hz > 0 and burst >= 1 and max_keys >= 1):
            raise ValueError("rate_hz > 0, burst >= 1 and max_keys >= 1 are required")
        self.rate_hz = float(rate_hz)
        self.burst = float(burst)
        self.max_keys = int(max_keys)
        self._buckets: dict[Hashable, list[float]] = {}  # key -> [tokens, last t]

    def allow(self, key: Hashable, t_s: float) -> bool:
        b = self._buckets.get(key)
        if b is None:
            if len(self._buckets) >= self.max_keys:
                self._buckets.pop(next(iter(self._buckets)))
            b = self._buckets[key] = [self.burst, t_s]
        else:
            dt = t_s - b[1]
            if dt > 0:
                b[0] = min(self.burst, b[0] + dt * self.rate_hz)
                b[1] = t_s
        if b[0] >= 1.0:
            b[0] -= 1.0
            return True
        return False

    def __len__(self) -> int:
        return len(self._buckets)
