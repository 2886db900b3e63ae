"""Run a ``Vehicle`` against transports, paced by a clock.

``run_vehicle`` is the loop of ``gcs sitl``: every ``poll_period_s`` (deadline-scheduled,
``next = start + k * period``) it reads every transport, hands the frames to the vehicle, steps
the vehicle up to the clock's time and sends what the vehicle produced to every transport.
Between deadlines it waits in ``select`` on the transports, so frames that arrive are handled
and answered at once rather than at the next period.
With a ``RealTimeClock`` that is real time; with a ``SimClock`` it runs as fast as it can.
``VehicleThread`` runs the same loop on a thread (for in-process real-time tests).
``run_fleet`` is the same loop over a ``sitl_plant.fleet.Fleet`` (``gcs sitl --count N``), each
vehicle with its own transports.  Both take an optional ``lag_s`` list: after every exchange it
gets ``(t, lag)``: the clock's time since the loop started and how far the vehicles' time is
behind the loop's schedule (s; they run whole on-board ticks, so 0 .. one tick when the loop
keeps up; a re-anchored schedule, after a stall of more than 0.5 s, starts again from 0), which
is how ``gcs bench swarm`` checks that the fleet kept real time.

On a real-time clock the work per poll period is bounded: each vehicle handles at most
``MAX_FRAMES_PER_POLL`` inbound frames per period (the rest are dropped and counted in
``rx_budget_dropped``), and once a vehicle's budget is spent the wait between deadlines stops
reading for it.  So a flood of any message kind costs the vehicle a bounded share of each
period and it keeps real time and its heartbeat (``tests/test_harden_flood.py``).  A
simulated clock has no budget (lockstep runs see every frame).
"""

from __future__ import annotations

import logging
import select
import threading
from collections.abc import Callable, Sequence
from typing import Protocol

from links import mavlink as mv
from links.clock import Clock
from sitl_plant.fleet import Fleet
from sitl_plant.vehicle import Vehicle

log = logging.getLogger(__name__)

#: inbound frames one vehicle handles per poll period (4 ms) on a real-time clock at most
MAX_FRAMES_PER_POLL = 48


class FrameTransport(Protocol):
    def send(self, frame: bytes) -> None: ...

    def receive(self) -> list[bytes]: ...

    def close(self) -> None: ...


def vehicle_peer_filter(signing_key: bytes | None) -> mv.SignedPeerFilter | None:
    """The ``peer_filter`` of a signed vehicle's ``udpin`` transports (``open_transport(url,
    peer_filter=...)``): the reply address moves only on a frame signed with the vehicle's key
    and newer than the last one, so a stranger without the key cannot take the telemetry."""
    return None if signing_key is None else mv.SignedPeerFilter(signing_key)


def _receive(vehicle: Vehicle, transports: Sequence[FrameTransport],
             budget: dict[int, int] | None = None) -> None:
    """Hand every transport's frames to ``vehicle``; with a ``budget`` (frames left per
    vehicle id, spent here) frames beyond it are dropped and counted."""
    for tr in transports:
        try:
            frames = tr.receive()
        except Exception:
            log.warning("receive failed on %r", tr, exc_info=True)
            continue
        if budget is not None:
            left = budget.get(id(vehicle), MAX_FRAMES_PER_POLL)
            if len(frames) > left:
                vehicle.counters["rx_budget_dropped"] += len(frames) - left
                frames = frames[:left]
            budget[id(vehicle)] = left - len(frames)
        for f in frames:
            vehicle.handle_frame(f)


def _send(vehicle: Vehicle, transports: Sequence[FrameTransport]) -> int:
    out = vehicle.outgoing()
    for tr in transports:
        for f in out:
            try:
                tr.send(f)
            except Exception:
                log.debug("send failed on %r", tr, exc_info=True)
    return len(out)


def pump_many(step_until: Callable[[float], None],
              endpoints: Sequence[tuple[Vehicle, Sequence[FrameTransport]]], t_s: float,
              budget: dict[int, int] | None = None) -> int:
    """One exchange for vehicles stepped together by ``step_until`` (a fleet's): inbound
    frames -> each vehicle, step to ``t_s``, each vehicle's frames -> its transports."""
    for vehicle, transports in endpoints:
        _receive(vehicle, transports, budget)
    step_until(t_s)
    return sum(_send(vehicle, transports) for vehicle, transports in endpoints)


def pump(vehicle: Vehicle, transports: Sequence[FrameTransport], t_s: float) -> int:
    """One exchange: inbound frames -> vehicle, step to ``t_s``, outbound frames -> all
    transports.  Returns the number of frames sent.  Transport errors are logged, not raised."""
    return pump_many(vehicle.step_until, [(vehicle, transports)], t_s)


def _run(step_until: Callable[[float], None], t0_s: float,
         endpoints: Sequence[tuple[Vehicle, Sequence[FrameTransport]]], clock: Clock,
         duration_s: float | None, should_stop: Callable[[], bool], poll_period_s: float,
         lag_s: list[tuple[float, float]] | None = None,
         t_now: Callable[[], float] | None = None) -> None:
    start = origin = clock.now()
    k = 0
    while not should_stop():
        now = clock.now() - start
        if duration_s is not None and now >= duration_s:
            break
        budget: dict[int, int] | None = {} if clock.is_realtime else None
        pump_many(step_until, endpoints, t0_s + now, budget)
        if lag_s is not None and t_now is not None:
            done = clock.now()
            lag_s.append((done - origin, done - start - (t_now() - t0_s)))
        k += 1
        nxt = start + k * poll_period_s
        if clock.now() > nxt + 0.5:  # far behind (suspended?): re-anchor instead of bursting
            start = clock.now() - k * poll_period_s
            nxt = start + k * poll_period_s
        _wait(endpoints, clock, nxt, budget)


def _wait(endpoints: Sequence[tuple[Vehicle, Sequence[FrameTransport]]], clock: Clock,
          until_s: float, budget: dict[int, int] | None = None) -> None:
    """Sleep until ``until_s``; on the wall clock, wake for every frame that arrives and answer
    it at once (a TIMESYNC or PING reply need not wait for the next poll period), as long as
    the vehicles' ``budget`` lasts."""
    fds = [tr.fileno() for _, trs in endpoints for tr in trs
           if callable(getattr(tr, "fileno", None))]
    if not clock.is_realtime or not fds or any(fd is None for fd in fds):
        clock.sleep_until(until_s)
        return
    while (wait := until_s - clock.now()) > 0:
        live = [(v, trs) for v, trs in endpoints
                if budget is None or budget.get(id(v), MAX_FRAMES_PER_POLL) > 0]
        if not live:
            clock.sleep_until(until_s)
            return
        fds = [tr.fileno() for _, trs in live for tr in trs]
        ready, _, _ = select.select(fds, [], [], wait)
        if not ready:
            break
        for vehicle, transports in live:
            _receive(vehicle, transports, budget)
            _send(vehicle, transports)


def run_vehicle(
    vehicle: Vehicle,
    transports: Sequence[FrameTransport],
    clock: Clock,
    duration_s: float | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    poll_period_s: float = 0.004,
    lag_s: list[tuple[float, float]] | None = None,
) -> float:
    """Run until ``duration_s`` of clock time has passed or ``should_stop()``; returns the
    vehicle's time at the end.  ``lag_s``: see the module docstring."""
    _run(vehicle.step_until, vehicle.t_s, [(vehicle, transports)], clock, duration_s,
         should_stop, poll_period_s, lag_s, lambda: vehicle.t_s)
    return vehicle.t_s


def run_fleet(
    fleet: Fleet,
    transports: Sequence[Sequence[FrameTransport]],
    clock: Clock,
    duration_s: float | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    poll_period_s: float = 0.004,
    lag_s: list[tuple[float, float]] | None = None,
) -> float:
    """``run_vehicle`` for a fleet: ``transports[i]`` are vehicle i's; one batched physics
    step per on-board tick for all.  Returns the fleet's time at the end."""
    if len(transports) != len(fleet):
        raise ValueError(f"{len(fleet)} vehicles but {len(transports)} transport lists")
    _run(fleet.step_until, fleet.t_s, list(zip(fleet.vehicles, transports, strict=True)),
         clock, duration_s, should_stop, poll_period_s, lag_s, lambda: fleet.t_s)
    return fleet.t_s


class VehicleThread:
    """``run_vehicle`` on a daemon thread; a context manager that stops and joins on exit."""

    def __init__(self, vehicle: Vehicle, transports: Sequence[FrameTransport], clock: Clock,
                 poll_period_s: float = 0.004) -> None:
        self.vehicle = vehicle
        self.transports = list(transports)
        self.clock = clock
        self.poll_period_s = poll_period_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sitl-vehicle", daemon=True)
        self.error: BaseException | None = None

    def _run(self) -> None:
        try:
            run_vehicle(self.vehicle, self.transports, self.clock, None, self._stop.is_set,
                        self.poll_period_s)
        except BaseException as exc:  # reported to the owner through .error
            self.error = exc
            log.exception("vehicle thread failed")

    def __enter__(self) -> VehicleThread:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def __exit__(self, *exc: object) -> None:
        self.stop()
