"""Frame sources: what the one flight loop (``gcs.flight.loop``) flies its ground stations
against.  A source holds N vehicles, vehicle ``i`` behind its own link, and speaks in flight
time (seconds since the flight's t = 0):

* :class:`EmbeddedWorld`: the SITL vehicles (one batched ``sitl_plant.fleet.Fleet``) and one
  link emulator each, in this process, advanced event by event.  With a ``SimClock``
  (lockstep) the loop jumps to the next thing that happens (an on-board tick, a frame falling
  due, a ground tick) and runs as fast as the CPU allows, deterministically for a seed; with a
  ``RealTimeClock`` it sleeps until each of those events.  It knows the vehicles' ground truth,
  for the records and metrics only (the stations see frames that crossed the links).
* :class:`SocketSource`: external vehicles over real transports (``gcs fly --connect URL``, a
  ``gcs sitl --count N`` fleet process), in real time: the loop waits in ``select`` on the
  sockets until the next deadline.  With ``profile`` every frame also crosses a link emulator
  of that profile between the socket and the station, both ways (seeded as the embedded world
  seeds it); without, frames go straight through.  No truth crosses a socket: the records'
  "truth" and the metrics come from what the vehicles reported.

The loop's contract (``FrameSource``): ``start`` (t = 0), then repeatedly ``wait(next_tick_s)``
(until the next event, at most the next ground tick; returns the flight time), ``exchange(t)``
(frames due at each station) and ``send(i, frames, t)`` after each station's tick.
"""

from __future__ import annotations

import select
from collections.abc import Sequence
from typing import NamedTuple, Protocol

import numpy as np

from core.vehicle import VehicleParams
from gcs.errors import GcsError
from gcs.flight.compose import MissionWind, mission_wind, onboard_controller, vehicle_seeds
from gcs.flight.options import LOCKSTEP_EPOCH_S, FlyOptions, onboard_name
from gcs.ground.mission import Mission
from links.clock import Clock, RealTimeClock
from links.emulator import LinkEmulator
from links.profiles import LinkProfile
from links.transport import Transport, open_transport

#: how long ``gcs fly --connect`` waits for the vehicle's first HEARTBEAT
CONNECT_TIMEOUT_S = 15.0


class ConnectError(GcsError):
    """An external vehicle did not answer."""


class Truth(Protocol):
    """What a source knows of vehicle ``i`` beyond its frames (``EmbeddedWorld`` only)."""

    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    euler_rad: np.ndarray
    rates_frd_rad_s: np.ndarray
    motor_speed_rad_s: np.ndarray


class TruthSample(NamedTuple):
    """What an embedded world knows of a vehicle at a tick, for its records."""

    truth: Truth
    motor_voltage_v: np.ndarray
    wind_ned_mps: np.ndarray
    #: uplink sent, uplink delivered, downlink sent, downlink delivered
    link: tuple[int, int, int, int]
    failsafe: bool


class FrameSource(Protocol):
    """N vehicles behind their links, as the flight loop sees them (flight time, seconds)."""

    clock: Clock
    #: True when the source knows the vehicles' ground truth (``truth``, ``volts``, ...)
    has_truth: bool
    #: ``plant``/``link_profile`` (and ``metrics_source``) of the metrics
    description: dict
    #: stations that have seen no HEARTBEAT this long after t = 0: ``ConnectError`` (None: never)
    connect_timeout_s: float | None
    #: the one-way uplink latency the estimator predicts across (s)
    uplink_delay_s: float

    def start(self) -> None:
        """Wait until the vehicles are up (if it must); the flight's t = 0 is now."""

    def now(self) -> float:
        """Flight time."""

    def wall_time_s(self) -> float:
        """Seconds since the epoch, for the tlog (fixed epoch in lockstep)."""

    def wait(self, next_tick_s: float) -> float:
        """Wait (or advance) until the next event, at most ``next_tick_s``; the flight time."""

    def exchange(self, t_s: float) -> list[list[bytes]]:
        """Move the vehicles and links to ``t_s``; per vehicle, the frames due at its station."""

    def send(self, index: int, frames: Sequence[bytes], t_s: float) -> None:
        """Vehicle ``index``'s station sent ``frames`` at ``t_s``."""

    def truth_sample(self, index: int) -> TruthSample | None:
        """Vehicle ``index``'s truth now (None without ``has_truth``)."""

    def vehicle_name(self, index: int) -> str:
        """Vehicle ``index`` in messages (its URL, or its sysid)."""

    def link_counters(self, index: int, t_s: float) -> dict:
        """The emulated link's counters (``LinkEmulator.counters``; {} without one)."""

    def link_summary(self, index: int, t_s: float) -> dict:
        """What the metrics report of the link (:func:`link_summary`)."""

    def end_snapshot(self, index: int, t_s: float) -> dict:
        """What the metrics report of vehicle ``index`` when its flight ends at ``t_s``."""

    def set_wind_origin(self, index: int, t_s: float) -> None:
        """The mission's first leg started: its scheduled wind counts from ``t_s``."""

    def close(self) -> None:
        """Release the vehicles' transports (idempotent)."""


def link_summary(link: LinkEmulator | None, now_s: float) -> dict:
    """The metrics' ``link`` object of one emulated link ({} without one)."""
    if link is None:
        return {}
    c = link.counters(now_s)
    out = {"profile": c["profile"]}
    for d in ("uplink", "downlink"):
        x = c[d]
        lat = x["latency_ms"]
        out[d] = {
            "sent": x["sent"], "delivered": x["delivered"],
            "dropped": x["dropped_loss"] + x["dropped_queue"] + x["dropped_outage"],
            "dropped_queue": x["dropped_queue"], "corrupted": x["corrupted"],
            "queued_peak": x["queued_peak"],
            "latency_p50_ms": lat["p50"], "latency_p99_ms": lat["p99"],
        }
    return out


def seeded_link(profile: LinkProfile, run_seed: int, sysid: int) -> LinkEmulator:
    """Vehicle ``sysid``'s link emulator in run ``run_seed`` (the same wherever it flies)."""
    link_seed = vehicle_seeds(run_seed, sysid)[1]
    return LinkEmulator.from_seed(profile, int(link_seed.generate_state(1)[0]))


class EmbeddedWorld:
    """The embedded SITL vehicles and their link emulators (see the module docstring).

    A vehicle's random streams (sensors, link, wind) come from the run seed and its sysid only
    (``vehicle_seeds``), so a vehicle flies the same whether alone or among others."""

    has_truth = True
    connect_timeout_s = None

    def __init__(self, entries: Sequence[tuple[int, Mission, VehicleParams]], opts: FlyOptions,
                 profile: LinkProfile, clock: Clock) -> None:
        from sitl_plant.fleet import Fleet
        from sitl_plant.plant import make_model
        from sitl_plant.vehicle import Vehicle, VehicleConfig

        model = make_model(opts.plant, thesis_drag=True)
        self.model = model
        self.clock = clock
        self.winds: list[MissionWind] = []
        vehicles, self.links = [], []
        for sysid, mission, params in entries:
            vehicle_seed, _ = vehicle_seeds(opts.seed, sysid)
            wind = mission_wind(mission, opts.seed, opts)
            self.winds.append(wind)
            onboard = onboard_controller(onboard_name(opts), model, params,
                                         opts.controller_file)
            start = mission.start_ned_m
            config = VehicleConfig(model=opts.plant, system_id=sysid,
                                   sensor_noise=opts.sensor_noise,
                                   start_north_m=float(start[0]), start_east_m=float(start[1]),
                                   autopilot=getattr(opts, "autopilot", "px4"),
                                   gps_streams=getattr(opts, "gps_telemetry", False))
            vehicles.append(Vehicle(params, onboard, config,
                                    rng=np.random.default_rng(vehicle_seed),
                                    wind_factory=lambda *args, w=wind: w))
            self.links.append(seeded_link(profile, opts.seed, sysid))
        self.fleet = Fleet(vehicles)
        self.vehicles = self.fleet.vehicles
        self._wires = [(v.outgoing, v.handle_frame, link.uplink.pop_due, link.downlink.submit,
                        link.downlink.pop_due)
                       for v, link in zip(self.vehicles, self.links, strict=True)]
        self.description = {"plant": str(opts.plant), "link_profile": profile.name}
        self.uplink_delay_s = profile.uplink.latency_ms / 1000.0
        self._epoch_s = (LOCKSTEP_EPOCH_S if not clock.is_realtime
                         else RealTimeClock().wall_time_s() - clock.now())
        self._t0 = 0.0

    def start(self) -> None:
        self._t0 = self.clock.now()  # real time: the flight's t = 0 is now, after the set-up

    def now(self) -> float:
        return self.clock.now() - self._t0

    def wall_time_s(self) -> float:
        return self._epoch_s + self.clock.now()

    def wait(self, next_tick_s: float) -> float:
        nxt = self.fleet.next_tick_end_s  # the end of the next on-board tick
        if next_tick_s < nxt:  # min(tick end, next_tick_s), without its call
            nxt = next_tick_s
        for link in self.links:
            due = link.next_due_s()
            if due is not None and due < nxt:
                nxt = due
        self.clock.sleep_until(self._t0 + nxt)
        return nxt

    def exchange(self, t_s: float) -> list[list[bytes]]:
        # called at every event of a flight (~17 000 in a 20 s one): the bound methods of the
        # vehicles and their links are looked up once (_wires)
        self.fleet.step_until(t_s)
        out = []
        for outgoing, handle_frame, up_pop_due, down_submit, down_pop_due in self._wires:
            for f in outgoing():
                down_submit(f, t_s)
            inbound = up_pop_due(t_s)
            if inbound:  # no frame handled: no immediate reply either
                for f in inbound:
                    handle_frame(f)
                for f in outgoing():  # immediate replies (acks, param values)
                    down_submit(f, t_s)
            out.append(down_pop_due(t_s))
        return out

    def send(self, index: int, frames: Sequence[bytes], t_s: float) -> None:
        submit = self.links[index].uplink.submit
        for f in frames:
            submit(f, t_s)

    def link_counters(self, index: int, t_s: float) -> dict:
        return self.links[index].counters(t_s)

    def link_summary(self, index: int, t_s: float) -> dict:
        return link_summary(self.links[index], t_s)

    def end_snapshot(self, index: int, t_s: float) -> dict:
        v = self.vehicles[index]
        return {"link": link_summary(self.links[index], t_s),
                "vehicle_counters": {k: n for k, n in v.counters.items() if n}}

    def set_wind_origin(self, index: int, t_s: float) -> None:
        self.winds[index].set_time_origin(t_s)

    def truth_sample(self, index: int) -> TruthSample:
        v = self.vehicles[index]
        up, down = self.links[index].uplink, self.links[index].downlink
        return TruthSample(v.truth(), v.volts, v.wind_ned_mps,
                           (up.sent, up.delivered, down.sent, down.delivered), v.failsafe)

    def vehicle_name(self, index: int) -> str:
        return f"sysid {self.vehicles[index].config.system_id}"

    def close(self) -> None:
        pass


class SocketSource:
    """External vehicles over transports, in real time (see the module docstring).

    ``urls[i]`` reaches vehicle ``sysids[i]``.  ``ready_timeout_s``: ``start`` first waits (that
    long at most) until every vehicle has sent a frame, so a vehicle process's start-up is not
    flown (None: no wait; the loop's ``connect_timeout_s`` catches a silent vehicle instead).
    Frames that arrived while waiting cross the links at t = 0."""

    has_truth = False

    def __init__(self, urls: Sequence[str], sysids: Sequence[int], opts: FlyOptions,
                 profile: LinkProfile | None = None, ready_timeout_s: float | None = None,
                 connect_timeout_s: float | None = CONNECT_TIMEOUT_S,
                 clock: Clock | None = None) -> None:
        self.clock = clock if clock is not None else RealTimeClock()
        self.urls = list(urls)
        self.links: list[LinkEmulator] | None = (
            [seeded_link(profile, opts.seed, s) for s in sysids] if profile is not None else None)
        self.description = {"plant": "external",
                            "link_profile": profile.name if profile is not None
                            else ", ".join(self.urls),
                            "metrics_source": "telemetry"}
        self.uplink_delay_s = profile.uplink.latency_ms / 1000.0 if profile is not None else 0.0
        self.ready_timeout_s = ready_timeout_s
        self.connect_timeout_s = connect_timeout_s
        self._epoch_s = RealTimeClock().wall_time_s() - self.clock.now()
        self._t0 = 0.0
        self.transports: list[Transport] = []
        try:
            for u in self.urls:
                self.transports.append(open_transport(u))
        except BaseException:
            self.close()
            raise
        self._fds = {tr.fileno(): i for i, tr in enumerate(self.transports)
                     if tr.fileno() is not None}
        self._ready: list[int] = list(range(len(self.transports)))
        self._early: list[list[bytes]] = [[] for _ in self.transports]

    def start(self) -> None:
        if self.ready_timeout_s is not None:
            deadline = self.clock.now() + self.ready_timeout_s
            while not all(self._early):
                wait = deadline - self.clock.now()
                if wait <= 0:
                    silent = [u for u, got in zip(self.urls, self._early, strict=True)
                              if not got]
                    raise ConnectError(f"no frame within {self.ready_timeout_s:g} s from "
                                       f"{', '.join(silent)}")
                for i in self._select(wait):
                    self._early[i].extend(self.transports[i].receive())
        self._t0 = self.clock.now()
        self._ready = []

    def now(self) -> float:
        return self.clock.now() - self._t0

    def wall_time_s(self) -> float:
        return self._epoch_s + self.clock.now()

    def _select(self, wait_s: float) -> list[int]:
        if not self._fds:  # in-process transports: no descriptor to wait on
            self.clock.sleep_until(self.clock.now() + wait_s)
            return list(range(len(self.transports)))
        ready, _, _ = select.select(list(self._fds), [], [], wait_s)
        return [self._fds[fd] for fd in ready]

    def wait(self, next_tick_s: float) -> float:
        nxt = next_tick_s
        if self.links is not None:
            for link in self.links:
                due = link.next_due_s()
                if due is not None and due < nxt:
                    nxt = due
        wait = self._t0 + nxt - self.clock.now()
        self._ready = self._select(wait) if wait > 0 else list(range(len(self.transports)))
        return self.now()

    def exchange(self, t_s: float) -> list[list[bytes]]:
        arrived: list[list[bytes]] = [[] for _ in self.transports]
        if any(self._early):
            arrived, self._early = self._early, arrived
            arrived = [list(a) for a in arrived]
            self._early = [[] for _ in self.transports]
        for i in self._ready:
            arrived[i].extend(self.transports[i].receive())
        self._ready = []
        if self.links is None:
            return arrived
        out = []
        for i, link in enumerate(self.links):
            for f in arrived[i]:
                link.downlink.submit(f, t_s)
            due = link.next_due_s()
            if due is None or due > t_s:
                out.append([])
                continue  # nothing falls due on this link yet
            for f in link.uplink.pop_due(t_s):
                self.transports[i].send(f)
            out.append(link.downlink.pop_due(t_s))
        return out

    def send(self, index: int, frames: Sequence[bytes], t_s: float) -> None:
        if self.links is None:
            for f in frames:
                self.transports[index].send(f)
        else:
            submit = self.links[index].uplink.submit
            for f in frames:
                submit(f, t_s)

    def truth_sample(self, index: int) -> None:
        return None

    def vehicle_name(self, index: int) -> str:
        return self.urls[index]

    def link_counters(self, index: int, t_s: float) -> dict:
        return self.links[index].counters(t_s) if self.links is not None else {}

    def link_summary(self, index: int, t_s: float) -> dict:
        return link_summary(self.links[index] if self.links is not None else None, t_s)

    def end_snapshot(self, index: int, t_s: float) -> dict:
        return {"link": self.link_summary(index, t_s)}

    def set_wind_origin(self, index: int, t_s: float) -> None:
        pass  # an external vehicle's wind is its own

    def close(self) -> None:
        for tr in self.transports:
            tr.close()
        self.transports = []
        self._fds = {}

    def __enter__(self) -> SocketSource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
