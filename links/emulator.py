"""The link emulator: per-direction impairments, time-driven and clock-agnostic.

A :class:`DirectionEmulator` takes frames with ``submit(frame, now_s)`` and hands them out with
``pop_due(now_s)``; ``next_due_s()`` says when the next one is due.  It never reads a clock, so
the same code runs in lockstep under ``SimClock`` (bit-for-bit deterministic for a seed) and in
real time under ``RealTimeClock`` (:func:`run_relay`).  Every random draw comes from the
injected ``numpy.random.Generator`` of its direction.

What happens to a frame submitted at ``t`` (in this order; see ``docs/LINKS.md``):

1. **Queue** (only with ``bandwidth_bps``): the direction's frames still occupying the channel
   at ``t`` (transmitting or waiting) are counted; if there are ``queue_frames`` of them the
   frame is dropped (``dropped_queue``) and uses no airtime.
2. **Serialization**: transmission starts at ``max(t, channel busy until)`` and lasts
   ``(bytes + frame_overhead_bytes) * bits_per_byte / bandwidth_bps``; frames queue behind
   each other.  With ``duplex: half`` both directions share one channel.  ``tx_end`` is when
   the last bit is on the air (``= t`` without a bandwidth limit).
3. **Delay**: ``due = tx_end + latency_ms + U(0, jitter_ms)``.  Without reordering a frame is
   never due before the previous one (``due = max(due, previous due)``): jitter alone never
   reorders.  With probability ``reorder`` a frame is instead held back an extra
   ``reorder_delay_ms`` outside that FIFO rule, so later frames overtake it.
4. **Outage**: a frame whose lifetime ``[t, due]`` meets an outage window ``[start, end)`` is
   dropped (``dropped_outage``): nothing is delivered inside a window, and nothing sent in one
   arrives.
5. **Loss**: the Gilbert-Elliott chain (if any) is stepped and draws with its state's loss
   probability, then independent loss with ``loss`` (``dropped_loss``).  Lost frames used
   their airtime.
6. **Corruption**: each bit flips independently with ``bit_error_rate`` (``corrupted`` counts
   frames with at least one flip); the frame is still delivered, the receiver's CRC drops it.
7. **Duplication**: with probability ``duplicate`` a second copy is delivered right after it
   (same due time; no extra airtime).

Latency samples are ``pop time - submit time`` of each delivered frame.
"""

from __future__ import annotations

import heapq
import logging
import math
import os
import select
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from links.clock import Clock
from links.errors import LinkClosedError, LinkConfigError
from links.profiles import DirectionProfile, LinkProfile
from links.transport import Transport

log = logging.getLogger(__name__)

UPLINK = "uplink"
DOWNLINK = "downlink"


class Channel:
    """A serializer: frames occupy it one after another; half duplex shares one."""

    def __init__(self) -> None:
        self.busy_until_s = -math.inf

    def reserve(self, now_s: float, duration_s: float) -> float:
        """Occupy the channel for ``duration_s`` from ``max(now_s, busy until)``; return the end."""
        end = max(now_s, self.busy_until_s) + duration_s
        self.busy_until_s = end
        return end


class DirectionEmulator:
    """Impairments of one direction of the link (see the module docstring for the semantics)."""

    def __init__(self, profile: DirectionProfile, rng: np.random.Generator,
                 channel: Channel | None = None, name: str = "") -> None:
        self.profile = profile
        self.name = name
        self._rng = rng
        self._channel = channel if channel is not None else Channel()
        self._latency_s = profile.latency_ms / 1e3
        self._jitter_s = profile.jitter_ms / 1e3
        self._reorder_delay_s = profile.reorder_delay_ms / 1e3
        self._burst_bad = False
        self._fifo_floor_s = -math.inf
        self._tx_ends: deque[float] = deque()  # end of transmission of frames in the channel
        self._heap: list[tuple[float, int, int, float, bytes]] = []  # due, seq, idx, t_sub, frame
        self._seq = 0
        self._max_delivered_idx = -1
        self._latency_s_samples: list[float] = []
        self._last_now_s = -math.inf
        self.sent = 0
        self.delivered = 0
        self.dropped_loss = 0
        self.dropped_queue = 0
        self.dropped_outage = 0
        self.corrupted = 0
        self.duplicated = 0
        self.reordered = 0
        self.queued_peak = 0
        self.bytes_sent = 0
        self.bytes_delivered = 0

    # ---- input -----------------------------------------------------------------------------
    def submit(self, frame: bytes, now_s: float) -> None:
        """Hand a frame to the link at time ``now_s``."""
        p = self.profile
        rng = self._rng
        idx = self.sent
        self.sent += 1
        self.bytes_sent += len(frame)
        if now_s > self._last_now_s:  # max(last, now), without its call
            self._last_now_s = now_s

        if p.bandwidth_bps is not None:
            # _purge_tx, Channel.reserve and DirectionProfile.serialization_s inlined (a
            # submit per frame); max(a, b) spelled as b if b > a else a, the same float
            tx_ends = self._tx_ends
            while tx_ends and tx_ends[0] <= now_s:
                tx_ends.popleft()
            if p.queue_frames is not None and len(tx_ends) >= p.queue_frames:
                self.dropped_queue += 1
                return
            channel = self._channel
            busy = channel.busy_until_s
            tx_end = ((busy if busy > now_s else now_s)
                      + (len(frame) + p.frame_overhead_bytes) * p.bits_per_byte
                      / p.bandwidth_bps)
            channel.busy_until_s = tx_end
            tx_ends.append(tx_end)
            if len(tx_ends) > self.queued_peak:
                self.queued_peak = len(tx_ends)
        else:
            tx_end = now_s

        due = tx_end + self._latency_s
        if self._jitter_s > 0.0:
            due += self._jitter_s * rng.random()
        held = p.reorder > 0.0 and rng.random() < p.reorder
        if held:
            due += self._reorder_delay_s
        elif self._fifo_floor_s > due:  # max(due, floor)
            due = self._fifo_floor_s

        for outage in p.outages:
            if now_s < outage.end_s and due >= outage.start_s:
                self.dropped_outage += 1
                return

        lost = False
        if p.burst is not None:
            b = p.burst
            lost = rng.random() < (b.loss_bad if self._burst_bad else b.loss_good)
            flip = b.p_bad_to_good if self._burst_bad else b.p_good_to_bad
            if rng.random() < flip:
                self._burst_bad = not self._burst_bad
        if p.loss > 0.0 and rng.random() < p.loss:
            lost = True
        if lost:
            self.dropped_loss += 1
            return

        if p.bit_error_rate > 0.0:
            n_bits = 8 * len(frame)
            k = int(rng.binomial(n_bits, p.bit_error_rate))
            if k:
                frame = _flip_bits(frame, rng.choice(n_bits, size=k, replace=False))
                self.corrupted += 1

        copies = 1
        if p.duplicate > 0.0 and rng.random() < p.duplicate:
            copies = 2
            self.duplicated += 1

        if not held:
            self._fifo_floor_s = due
        for _ in range(copies):
            heapq.heappush(self._heap, (due, self._seq, idx, now_s, bytes(frame)))
            self._seq += 1

    # ---- output ----------------------------------------------------------------------------
    def pop_due(self, now_s: float) -> list[bytes]:
        """Frames due at or before ``now_s``, in delivery order."""
        if now_s > self._last_now_s:  # max(last, now), without its call
            self._last_now_s = now_s
        heap = self._heap
        if not heap or not heap[0][0] <= now_s:  # nothing due: most calls
            return []
        out: list[bytes] = []
        while heap and heap[0][0] <= now_s:
            _, _, idx, t_sub, frame = heapq.heappop(heap)
            if idx < self._max_delivered_idx:
                self.reordered += 1
            else:
                self._max_delivered_idx = idx
            self.delivered += 1
            self.bytes_delivered += len(frame)
            self._latency_s_samples.append(now_s - t_sub)
            out.append(frame)
        return out

    def next_due_s(self) -> float | None:
        """When the next frame is due, or None when nothing is in flight."""
        return self._heap[0][0] if self._heap else None

    # ---- state -----------------------------------------------------------------------------
    def _purge_tx(self, now_s: float) -> None:
        while self._tx_ends and self._tx_ends[0] <= now_s:
            self._tx_ends.popleft()

    def queued(self, now_s: float | None = None) -> int:
        """Frames of this direction occupying the channel (transmitting or waiting) at ``now_s``
        (default: the latest time seen)."""
        self._purge_tx(self._last_now_s if now_s is None else now_s)
        return len(self._tx_ends)

    @property
    def in_flight(self) -> int:
        """Frames accepted and not yet delivered."""
        return len(self._heap)

    @property
    def latency_s_samples(self) -> np.ndarray:
        """Delivery − submit time of every delivered frame, seconds."""
        return np.asarray(self._latency_s_samples, dtype=float)

    def counters(self, now_s: float | None = None) -> dict[str, Any]:
        """Counters as a plain JSON-able dict."""
        lat = self.latency_s_samples * 1e3
        if lat.size:
            p50, p99 = np.percentile(lat, [50.0, 99.0])
            latency = {"count": int(lat.size), "mean": float(lat.mean()), "p50": float(p50),
                       "p99": float(p99), "max": float(lat.max())}
        else:
            latency = {"count": 0, "mean": None, "p50": None, "p99": None, "max": None}
        return {
            "sent": self.sent, "delivered": self.delivered,
            "dropped_loss": self.dropped_loss, "dropped_queue": self.dropped_queue,
            "dropped_outage": self.dropped_outage, "corrupted": self.corrupted,
            "duplicated": self.duplicated, "reordered": self.reordered,
            "queued": self.queued(now_s), "queued_peak": self.queued_peak,
            "in_flight": self.in_flight,
            "bytes_sent": self.bytes_sent, "bytes_delivered": self.bytes_delivered,
            "latency_ms": latency,
        }


def _flip_bits(frame: bytes, positions: np.ndarray) -> bytes:
    buf = bytearray(frame)
    for pos in positions.tolist():
        buf[pos >> 3] ^= 1 << (pos & 7)
    return bytes(buf)


class LinkEmulator:
    """Both directions of an emulated link: ``uplink`` gcs→vehicle, ``downlink`` vehicle→gcs."""

    def __init__(self, profile: LinkProfile, uplink_rng: np.random.Generator,
                 downlink_rng: np.random.Generator) -> None:
        self.profile = profile
        up_channel = Channel()
        down_channel = up_channel if profile.duplex == "half" else Channel()
        self.uplink = DirectionEmulator(profile.uplink, uplink_rng, up_channel, UPLINK)
        self.downlink = DirectionEmulator(profile.downlink, downlink_rng, down_channel, DOWNLINK)

    @classmethod
    def from_seed(cls, profile: LinkProfile, seed: int | None = 0) -> LinkEmulator:
        """One generator per direction, spawned from one seed (None: fresh entropy)."""
        up_ss, down_ss = np.random.SeedSequence(seed).spawn(2)
        return cls(profile, np.random.default_rng(up_ss), np.random.default_rng(down_ss))

    def next_due_s(self) -> float | None:
        """The earliest due time over both directions, or None."""
        # called at every event of a lockstep flight: the two heaps' heads read directly
        up, down = self.uplink._heap, self.downlink._heap
        if up:
            u = up[0][0]
            return min(u, down[0][0]) if down else u
        return down[0][0] if down else None

    def counters(self, now_s: float | None = None) -> dict[str, Any]:
        """``{"profile": name, "uplink": {...}, "downlink": {...}}``, JSON-able."""
        return {"profile": self.profile.name, "duplex": self.profile.duplex,
                "uplink": self.uplink.counters(now_s), "downlink": self.downlink.counters(now_s)}


# ---- the emulator as a pair of transports (lockstep or real time) -------------------------------
class EmulatedEnd:
    """One end of an emulated link as a :class:`~links.transport.Transport` on a clock."""

    def __init__(self, tx: DirectionEmulator, rx: DirectionEmulator, clock: Clock,
                 url: str) -> None:
        self._tx, self._rx, self._clock, self.url = tx, rx, clock, url
        self._closed = False

    def send(self, frame: bytes) -> None:
        if self._closed:
            raise LinkClosedError(f"{self.url}: send on a closed transport")
        self._tx.submit(frame, self._clock.now())

    def receive(self) -> list[bytes]:
        return [] if self._closed else self._rx.pop_due(self._clock.now())

    def fileno(self) -> int | None:
        return None

    def close(self) -> None:
        self._closed = True

    def __enter__(self) -> EmulatedEnd:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def emulated_pair(emulator: LinkEmulator, clock: Clock) -> tuple[EmulatedEnd, EmulatedEnd]:
    """``(gcs_end, vehicle_end)``: the GCS end sends on the uplink and receives the downlink."""
    gcs_end = EmulatedEnd(emulator.uplink, emulator.downlink, clock, "emulated:gcs")
    vehicle_end = EmulatedEnd(emulator.downlink, emulator.uplink, clock, "emulated:vehicle")
    return gcs_end, vehicle_end


# ---- real-time relay ----------------------------------------------------------------------------
def run_relay(emulator: LinkEmulator, vehicle: Transport, gcs: Transport, clock: Clock,
              should_stop: Callable[[], bool], wake_fds: Sequence[int] = (),
              on_deliver: Callable[[str, bytes], None] | None = None,
              on_tick: Callable[[float], None] | None = None,
              max_wait_s: float = 1.0) -> None:
    """Relay frames between two transports through the emulator until ``should_stop()``.

    Frames read from ``vehicle`` enter the downlink, frames from ``gcs`` the uplink, each at
    ``clock.now()``.  The loop blocks in ``select`` on the transports' descriptors (and
    ``wake_fds``, e.g. a signal wake-up fd, which are drained) with a timeout up to the next
    due delivery, capped at ``max_wait_s``; it never sleeps a period or busy-waits.
    ``on_deliver(direction, frame)`` sees every delivered frame, ``on_tick(now_s)`` runs once
    per loop (e.g. to flush a tlog).
    """
    ends = {UPLINK: vehicle, DOWNLINK: gcs}
    sources: dict[int, tuple[Transport, DirectionEmulator]] = {}
    for t, direction in ((vehicle, emulator.downlink), (gcs, emulator.uplink)):
        fd = t.fileno()
        if fd is None:
            raise LinkConfigError(f"relay needs transports with a file descriptor, "
                                  f"{t!r} has none")
        sources[fd] = (t, direction)
    wake = list(wake_fds)
    watch = list(sources) + wake
    while not should_stop():
        now = clock.now()
        for direction in (emulator.uplink, emulator.downlink):
            for frame in direction.pop_due(now):
                ends[direction.name].send(frame)
                if on_deliver is not None:
                    on_deliver(direction.name, frame)
        if on_tick is not None:
            on_tick(now)
        due = emulator.next_due_s()
        timeout = max_wait_s if due is None else min(max_wait_s, max(0.0, due - clock.now()))
        readable, _, _ = select.select(watch, [], [], timeout)
        now = clock.now()
        for fd in readable:
            if fd in sources:
                transport, direction = sources[fd]
                for frame in transport.receive():
                    direction.submit(frame, now)
            else:
                _drain(fd)


def _drain(fd: int) -> None:
    try:
        while os.read(fd, 512):
            pass
    except (BlockingIOError, InterruptedError):
        pass
