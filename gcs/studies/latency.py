"""Measuring the loop through the (emulated or real) link: TIMESYNC round trip and
command-to-effect (``gcs latency``, see ``docs/BENCHMARKS.md`` "Link latency").

Two measurements, one after the other, by a sans-IO :class:`LatencyProbe` (it never reads a
clock: every call gets ``now_s``; drivers feed it frames and send what it produces):

1. **TIMESYNC round trip.**  The probe sends ``TIMESYNC(tc1=0, ts1=now_ns)``; the vehicle
   answers ``tc1 = its time, ts1 echoed``; ``RTT = receive time - ts1``.  A request without an
   answer within ``timeout_s`` is lost.
2. **Command to effect.**  The probe arms the vehicle on the ground in OFFBOARD with small
   motor setpoints (``SET_ACTUATOR_CONTROL_TARGET``, all four motors equal, 0.03..0.09 of
   ``V_max``: well below hover, it stays on the ground), calibrates ``V_max`` from the first
   ``ACTUATOR_OUTPUT_STATUS`` that shows its keep-alive value, then sends each request once
   with a new value and times it to the first ``ACTUATOR_OUTPUT_STATUS`` whose
   ``actuator[0]`` shows that value.  That is the uplink, the wait for the next status frame
   of the vehicle's 10 Hz ``SR_ACT_STATUS`` stream (uniform over ``0 .. 1 / stream rate``:
   telemetry quantisation, 50 ms on average) and the downlink of that frame.  The vehicle
   runs an on-board tick (4 ms) when the tick's end is reached, using the frames received by
   then (as ``sitl_plant.vehicle_runner.run_vehicle`` does), so a setpoint shows in the status
   frame emitted at the end of the tick it arrived in, or later.
   Afterwards it disarms and returns to POSCTL.

Requests go out at ``rate_hz`` with gaps drawn uniformly in ``[0.8, 1.2] / rate_hz`` from an
injected generator (so the requests' phase against the vehicle's telemetry schedule is
sampled rather than fixed; consecutive setpoints stay within the vehicle's 0.5 s
``COM_OF_LOSS_T`` for ``rate_hz >= 2.5``).

Drivers: :func:`run_embedded` (an in-process vehicle behind :class:`links.emulator
.LinkEmulator`, one event loop on a ``SimClock`` (lockstep, exact) or a ``RealTimeClock``) and
:func:`run_connect` (a transport URL, real time).  In the embedded loop a frame reaches the
vehicle at its due time and the vehicle's reply leaves at once, so under lockstep the TIMESYNC
round trip is exactly what the profile's semantics give (docs/LINKS.md).
"""

from __future__ import annotations

import dataclasses
import logging
import math
import select
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gcs.errors import BadInputError, GcsError
from gcs.ground.station import GCS_COMPONENT_ID, GCS_SYSTEM_ID
from links import mavlink as mv
from links.clock import Clock, RealTimeClock, SimClock
from links.emulator import LinkEmulator, emulated_pair
from links.profiles import LinkProfile
from links.transport import open_transport

log = logging.getLogger(__name__)

UPLINK = "uplink"
DOWNLINK = "downlink"
#: motor setpoints as fractions of V_max: keep-alive / calibration value, then request values
KEEPALIVE_FRACTION = 0.03
REQUEST_FRACTION_BASE = 0.04
REQUEST_FRACTION_STEP = 0.001
REQUEST_VALUES = 50  # distinct values, cycled (a value repeats every 50 requests)
MATCH_RELATIVE_TOLERANCE = 1e-4  # float32 telemetry is good to 6e-8; values differ by >= 1.1 %
MIN_COMMAND_RATE_HZ = 2.5  # 1.2 / rate < COM_OF_LOSS_T = 0.5 s
COMMAND_RETRY_S = 0.5
KEEPALIVE_PERIOD_S = 0.1
HEARTBEAT_PERIOD_S = 1.0
TEARDOWN_TIMEOUT_S = 3.0
PX4_MAIN_MODE_POSCTL = 3
PX4_MAIN_MODE_OFFBOARD = 6
FORCE_DISARM_MAGIC = 21196


class LatencyError(GcsError):
    """The latency measurement could not proceed (no vehicle, arming refused, ...)."""


@dataclass(frozen=True)
class LatencyConfig:
    """What to measure.  ``command=False`` measures TIMESYNC only (safe on a flying vehicle)."""

    count: int = 50
    rate_hz: float = 5.0
    timeout_s: float = 1.0
    command: bool = True
    setup_timeout_s: float = 10.0
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count <= 0:
            raise BadInputError(f"--count: must be a positive integer, got {self.count!r}")
        if not (math.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise BadInputError(f"--rate-hz: must be > 0, got {self.rate_hz}")
        if self.command and self.rate_hz < MIN_COMMAND_RATE_HZ:
            raise BadInputError(
                f"--rate-hz: must be >= {MIN_COMMAND_RATE_HZ} Hz for the command-to-effect "
                f"test (setpoints must keep the vehicle's 0.5 s COM_OF_LOSS_T), got "
                f"{self.rate_hz} (or use --timesync-only)")
        if not (math.isfinite(self.timeout_s) and self.timeout_s > 0):
            raise BadInputError(f"--timeout-s: must be > 0, got {self.timeout_s}")
        if not (math.isfinite(self.setup_timeout_s) and self.setup_timeout_s > 0):
            raise BadInputError(f"--setup-timeout-s: must be > 0, got {self.setup_timeout_s}")


def with_fixed_latency(profile: LinkProfile, rtt_ms: float) -> LinkProfile:
    """``profile`` with ``latency_ms = rtt_ms / 2`` and no jitter in each direction (its other
    impairments kept: with ``ideal`` the round trip is exactly ``rtt_ms``)."""
    if not (math.isfinite(rtt_ms) and rtt_ms >= 0):
        raise BadInputError(f"--latency-ms: must be a finite number >= 0, got {rtt_ms}")

    def fixed(d):
        return dataclasses.replace(d, latency_ms=rtt_ms / 2.0, jitter_ms=0.0)

    return dataclasses.replace(profile, name=f"{profile.name}+latency-{rtt_ms:g}ms",
                               uplink=fixed(profile.uplink), downlink=fixed(profile.downlink))


def expected_round_trip_ms(profile: LinkProfile, up_bytes: int, down_bytes: int
                           ) -> dict[str, float]:
    """What the profile predicts for one request/answer pair on an idle channel (no queueing
    behind other frames, no loss, no reordering): ``min`` (no jitter), ``p50`` (the median of
    the two uniform jitters' sum is the sum of their means) and ``max``."""
    up, down = profile.uplink, profile.downlink
    base = (up.latency_ms + down.latency_ms
            + 1e3 * (up.serialization_s(up_bytes) + down.serialization_s(down_bytes)))
    spread = up.jitter_ms + down.jitter_ms
    return {"min": base, "p50": base + spread / 2.0, "max": base + spread,
            "up_bytes": int(up_bytes), "down_bytes": int(down_bytes)}


def summarize(samples_ms: list[float | None]) -> dict[str, Any]:
    """``sent``, ``answered``, ``lost``, ``loss`` and percentiles (ms) of the answered ones."""
    got = np.asarray([s for s in samples_ms if s is not None], dtype=float)
    sent = len(samples_ms)
    out: dict[str, Any] = {"sent": sent, "answered": int(got.size),
                           "lost": sent - int(got.size),
                           "loss": (sent - int(got.size)) / sent if sent else None}
    if got.size:
        p50, p90, p99 = np.percentile(got, [50.0, 90.0, 99.0])
        out.update(min=float(got.min()), mean=float(got.mean()), p50=float(p50),
                   p90=float(p90), p99=float(p99), max=float(got.max()))
    else:
        out.update(dict.fromkeys(("min", "mean", "p50", "p90", "p99", "max")))
    return out


def _ns(t_s: float) -> int:
    return int(round(t_s * 1e9))


class LatencyProbe:
    """The ground side of the measurement, without I/O or a clock.

    ``step(now_s)`` runs the script up to its next wait and returns when it wants to run again
    (or None when done); ``on_frame(frame, now_s)`` takes a received frame; ``take_outbox()``
    returns the frames to send now.  Call ``step`` after ``on_frame`` and whenever the time it
    asked for has come.
    """

    def __init__(self, config: LatencyConfig, rng: np.random.Generator | None = None,
                 signing_key: bytes | None = None) -> None:
        self.config = config
        self.rng = rng if rng is not None else np.random.default_rng(config.seed)
        self.codec = mv.MavlinkCodec(
            GCS_SYSTEM_ID, GCS_COMPONENT_ID, signing_key,
            signing_time_s=RealTimeClock().wall_time_s if signing_key is not None else None)
        self.now_s = 0.0
        self.done = False
        self.target: tuple[int, int] | None = None
        self.target_armed = False
        self._outbox: list[bytes] = []
        self._next_heartbeat_s = -math.inf
        self._gen: Generator[float, None, None] | None = None
        # TIMESYNC
        self.timesync_send_ns: list[int] = []
        self.timesync_rtt_ns: list[int | None] = []
        self.timesync_request_bytes: list[int] = []
        self.timesync_reply_bytes: list[int] = []
        self._ts_pending: dict[int, int] = {}
        # command to effect
        self.command_send_s: list[float] = []
        self.command_fraction: list[float] = []
        self.command_effect_s: list[float | None] = []
        self._cmd_pending: set[int] = set()
        self.vmax_estimate_v: float | None = None
        self._calibrating = False
        self.status_receive_s: list[float] = []
        self.acks: dict[int, int] = {}
        self.last_ack_result: dict[int, int] = {}
        self.teardown_ok: bool | None = None

    # ---- driver interface ----------------------------------------------------------------------
    def step(self, now_s: float) -> float | None:
        """Run until the script waits; returns the time it wants to be woken (None: done)."""
        self.now_s = now_s
        if self.done:
            return None
        if now_s >= self._next_heartbeat_s:
            self._send("HEARTBEAT", type=mv.MAV_TYPE_GCS, autopilot=mv.MAV_AUTOPILOT_INVALID,
                       base_mode=0, custom_mode=0, system_status=mv.MAV_STATE_ACTIVE,
                       mavlink_version=3)
            self._next_heartbeat_s = now_s + HEARTBEAT_PERIOD_S
        if self._gen is None:
            self._gen = self._script()
        try:
            wake = next(self._gen)
        except StopIteration:
            self.done = True
            return None
        return min(wake, self._next_heartbeat_s)

    def take_outbox(self) -> list[bytes]:
        out, self._outbox = self._outbox, []
        return out

    def on_frame(self, frame: bytes, now_s: float) -> None:
        """Decode one received frame and record what it answers (never raises)."""
        for msg in self.codec.decode(frame):
            kind = msg.get_type()
            src = (msg.get_srcSystem(), msg.get_srcComponent())
            if kind == "HEARTBEAT":
                if self.target is None and msg.type != mv.MAV_TYPE_GCS:
                    self.target = src
                if src == self.target:
                    self.target_armed = bool(msg.base_mode & mv.MAV_MODE_FLAG_SAFETY_ARMED)
                continue
            if self.target is not None and src != self.target:
                continue
            if kind == "TIMESYNC":
                self._on_timesync(msg, frame, now_s)
            elif kind == "ACTUATOR_OUTPUT_STATUS":
                self._on_actuator_status(msg, now_s)
            elif kind == "COMMAND_ACK" and msg.target_system in (0, GCS_SYSTEM_ID) \
                    and msg.target_component in (0, GCS_COMPONENT_ID):
                self.acks[int(msg.command)] = int(msg.result)
                self.last_ack_result[int(msg.command)] = int(msg.result)

    # ---- results ---------------------------------------------------------------------------------
    def timesync_rtt_ms(self) -> list[float | None]:
        return [None if r is None else r / 1e6 for r in self.timesync_rtt_ns]

    def command_effect_ms(self) -> list[float | None]:
        return [None if e is None else 1e3 * (e - s)
                for s, e in zip(self.command_send_s, self.command_effect_s, strict=True)]

    # ---- receive handlers --------------------------------------------------------------------
    def _on_timesync(self, msg, frame: bytes, now_s: float) -> None:
        if msg.tc1 == 0:  # a request from the other side, not an answer
            return
        k = self._ts_pending.get(int(msg.ts1))
        if k is None:
            return
        rtt_ns = _ns(now_s) - int(msg.ts1)
        del self._ts_pending[int(msg.ts1)]
        if rtt_ns > self.config.timeout_s * 1e9:
            return  # too late: counted as lost
        self.timesync_rtt_ns[k] = rtt_ns
        self.timesync_reply_bytes.append(len(frame))

    def _on_actuator_status(self, msg, now_s: float) -> None:
        self.status_receive_s.append(now_s)
        a0 = float(msg.actuator[0])
        if self._calibrating and self.vmax_estimate_v is None:
            if a0 > 0 and all(abs(float(a) - a0) <= 1e-6 * a0 for a in msg.actuator[1:4]):
                self.vmax_estimate_v = a0 / KEEPALIVE_FRACTION
            return
        if self.vmax_estimate_v is None or not self._cmd_pending:
            return
        for k in sorted(self._cmd_pending, reverse=True):  # newest first
            expected = self.vmax_estimate_v * self.command_fraction[k]
            if abs(a0 - expected) <= MATCH_RELATIVE_TOLERANCE * expected:
                self._cmd_pending.discard(k)
                if now_s - self.command_send_s[k] <= self.config.timeout_s:
                    self.command_effect_s[k] = now_s
                return

    # ---- sending -----------------------------------------------------------------------------
    def _send(self, name: str, **fields) -> bytes:
        frame = self.codec.pack(name, **fields)
        self._outbox.append(frame)
        return frame

    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        sysid, compid = self.target if self.target is not None else (1, 1)
        self.acks.pop(command, None)
        self._send("COMMAND_LONG", target_system=sysid, target_component=compid,
                   command=command, confirmation=0, param1=p[0], param2=p[1], param3=p[2],
                   param4=p[3], param5=p[4], param6=p[5], param7=p[6])

    def _setpoint(self, fraction: float) -> None:
        sysid, compid = self.target if self.target is not None else (1, 1)
        self._send("SET_ACTUATOR_CONTROL_TARGET", time_usec=_ns(self.now_s) // 1000,
                   group_mlx=0, target_system=sysid, target_component=compid,
                   controls=[fraction] * 4 + [0.0] * 4)

    # ---- the script ----------------------------------------------------------------------------
    def _schedule(self, start_s: float) -> list[float]:
        period = 1.0 / self.config.rate_hz
        gaps = period * self.rng.uniform(0.8, 1.2, self.config.count)
        return list(start_s + np.concatenate(([0.0], np.cumsum(gaps[1:]))))

    def _wait_until(self, t_s: float) -> Generator[float, None, None]:
        while self.now_s < t_s:
            yield t_s

    def _script(self) -> Generator[float, None, None]:
        cfg = self.config
        deadline = self.now_s + cfg.setup_timeout_s
        while self.target is None:
            if self.now_s >= deadline:
                raise LatencyError(f"no vehicle HEARTBEAT within {cfg.setup_timeout_s:g} s")
            yield deadline
        if cfg.command and self.target_armed:
            raise LatencyError("the vehicle is armed: the command-to-effect test drives its "
                               "motors on the ground; use --timesync-only")
        yield from self._timesync_phase()
        if cfg.command:
            yield from self._setup_phase()
            yield from self._command_phase()
            yield from self._teardown_phase()

    def _timesync_phase(self) -> Generator[float, None, None]:
        cfg = self.config
        for k, t in enumerate(self._schedule(self.now_s + 1.0 / cfg.rate_hz)):
            yield from self._wait_until(t)
            ts1 = _ns(self.now_s)
            while ts1 in self._ts_pending:  # two requests in the same ns: keep ts1 unique
                ts1 += 1
            self._ts_pending[ts1] = k
            self.timesync_send_ns.append(ts1)
            self.timesync_rtt_ns.append(None)
            frame = self._send("TIMESYNC", tc1=0, ts1=ts1)
            self.timesync_request_bytes.append(len(frame))
        end = self.now_s + cfg.timeout_s
        while self._ts_pending and self.now_s < end:
            yield end
        self._ts_pending.clear()

    def _run_command(self, command: int, params: tuple[float, ...], deadline: float,
                     keepalive: bool, what: str) -> Generator[float, None, bool]:
        """Send ``command`` until ACCEPTED (retry every 0.5 s), keeping the setpoint alive."""
        next_try = self.now_s
        next_keep = self.now_s
        while True:
            if self.acks.get(command) == mv.MAV_RESULT_ACCEPTED:
                return True
            if self.now_s >= deadline:
                return False
            if keepalive and self.now_s >= next_keep:
                self._setpoint(KEEPALIVE_FRACTION)
                next_keep = self.now_s + KEEPALIVE_PERIOD_S
            if self.now_s >= next_try:
                self._command(command, *params)
                next_try = self.now_s + COMMAND_RETRY_S
            yield min(deadline, next_try, next_keep if keepalive else math.inf)

    def _setup_phase(self) -> Generator[float, None, None]:
        cfg = self.config
        deadline = self.now_s + cfg.setup_timeout_s
        steps = ((mv.MAV_CMD_DO_SET_MODE, (float(mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                           float(PX4_MAIN_MODE_OFFBOARD), 0.0), "set OFFBOARD"),
                 (mv.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,), "arm"))
        for command, params, what in steps:
            ok = yield from self._run_command(command, params, deadline, True, what)
            if not ok:
                last = self.last_ack_result.get(command)
                raise LatencyError(f"could not {what} within {cfg.setup_timeout_s:g} s "
                                   f"(last COMMAND_ACK result: {last})")
        self._calibrating = True
        next_keep = self.now_s
        while self.vmax_estimate_v is None:
            if self.now_s >= deadline:
                raise LatencyError("armed, but no ACTUATOR_OUTPUT_STATUS showed the setpoint "
                                   f"within {cfg.setup_timeout_s:g} s")
            if self.now_s >= next_keep:
                self._setpoint(KEEPALIVE_FRACTION)
                next_keep = self.now_s + KEEPALIVE_PERIOD_S
            yield min(deadline, next_keep)
        self._calibrating = False

    def _command_phase(self) -> Generator[float, None, None]:
        cfg = self.config
        for k, t in enumerate(self._schedule(self.now_s + 1.0 / cfg.rate_hz)):
            yield from self._wait_until(t)
            fraction = REQUEST_FRACTION_BASE + REQUEST_FRACTION_STEP * (k % REQUEST_VALUES)
            self.command_send_s.append(self.now_s)
            self.command_fraction.append(fraction)
            self.command_effect_s.append(None)
            self._cmd_pending.add(k)
            self._setpoint(fraction)
            # requests older than the timeout can no longer be answered
            self._cmd_pending = {j for j in self._cmd_pending
                                 if self.now_s - self.command_send_s[j] <= cfg.timeout_s}
        end = self.now_s + cfg.timeout_s
        while self._cmd_pending and self.now_s < end:
            yield end
        self._cmd_pending.clear()

    def _teardown_phase(self) -> Generator[float, None, None]:
        deadline = self.now_s + TEARDOWN_TIMEOUT_S
        disarmed = yield from self._run_command(mv.MAV_CMD_COMPONENT_ARM_DISARM, (0.0,),
                                                deadline, False, "disarm")
        posctl = yield from self._run_command(
            mv.MAV_CMD_DO_SET_MODE, (float(mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED),
                                     float(PX4_MAIN_MODE_POSCTL), 0.0),
            self.now_s + TEARDOWN_TIMEOUT_S, False, "set POSCTL")
        self.teardown_ok = bool(disarmed and posctl)
        if not self.teardown_ok:
            log.warning("teardown not confirmed (disarmed %s, POSCTL %s)", disarmed, posctl)


# ---- results ----------------------------------------------------------------------------------
@dataclass
class LatencyResult:
    """A finished measurement.  ``submissions`` (embedded runs only) lists every frame handed
    to the link as ``(time_s, direction, frame)``, in submission order."""

    mode: str
    profile: LinkProfile | None
    config: LatencyConfig
    probe: LatencyProbe
    link_counters: dict[str, Any] | None = None
    submissions: list[tuple[float, str, bytes]] = field(default_factory=list)
    vehicle_tick_s: float | None = None
    url: str | None = None
    duration_s: float = 0.0

    def timesync(self) -> dict[str, Any]:
        return summarize(self.probe.timesync_rtt_ms())

    def command(self) -> dict[str, Any] | None:
        if not self.config.command:
            return None
        return summarize(self.probe.command_effect_ms())

    def expected(self) -> dict[str, float] | None:
        if self.profile is None or not self.probe.timesync_request_bytes:
            return None
        up = int(np.median(self.probe.timesync_request_bytes))
        replies = self.probe.timesync_reply_bytes
        down = int(np.median(replies)) if replies else up
        return expected_round_trip_ms(self.profile, up, down)

    def status_rate_hz(self) -> float | None:
        """Observed ACTUATOR_OUTPUT_STATUS rate during the command phase."""
        p = self.probe
        if not p.command_send_s:
            return None
        t0, t1 = p.command_send_s[0], p.command_send_s[-1]
        n = sum(1 for t in p.status_receive_s if t0 <= t <= t1)
        return n / (t1 - t0) if t1 > t0 else None

    def to_dict(self) -> dict[str, Any]:
        ts = self.timesync()
        exp = self.expected()
        d: dict[str, Any] = {
            "mode": self.mode, "url": self.url,
            "profile": None if self.profile is None else self.profile.name,
            "count": self.config.count, "rate_hz": self.config.rate_hz,
            "timeout_s": self.config.timeout_s, "seed": self.config.seed,
            "timesync_rtt_ms": ts, "timesync_expected_idle_ms": exp,
            "timesync_p50_minus_expected_ms": (None if exp is None or ts["p50"] is None
                                               else ts["p50"] - exp["p50"]),
            "command_effect_ms": self.command(),
            "status_rate_hz": self.status_rate_hz(),
            "vmax_estimate_v": self.probe.vmax_estimate_v,
            "teardown_ok": self.probe.teardown_ok,
            "duration_s": self.duration_s,
        }
        if self.link_counters is not None:
            d["link"] = self.link_counters
        return d


# ---- drivers ----------------------------------------------------------------------------------
def run_embedded(profile: LinkProfile, config: LatencyConfig, clock: Clock | None = None,
                 vehicle=None, vehicle_factory: Callable[[], Any] | None = None) -> LatencyResult:
    """Measure an in-process vehicle behind the link emulator.

    One event loop drives the vehicle's on-board ticks, the link's deliveries and the probe,
    waking at the earliest of them with ``clock.sleep_until`` (a ``SimClock`` jumps: lockstep;
    a ``RealTimeClock`` waits).  A frame due at ``t`` reaches the vehicle at ``t`` and its
    reply is submitted at ``t``.  ``vehicle`` defaults to ``gcs sitl``'s (``OnboardPid``).
    """
    clock = clock if clock is not None else SimClock()
    if vehicle is None:
        if vehicle_factory is None:
            from gcs.flight.sitl import build_vehicle

            def vehicle_factory():
                return build_vehicle(seed=config.seed, realtime_signing=clock.is_realtime)
        vehicle = vehicle_factory()
    emulator = LinkEmulator.from_seed(profile, config.seed)
    gcs_end, vehicle_end = emulated_pair(emulator, clock)
    submissions: list[tuple[float, str, bytes]] = []
    probe = LatencyProbe(config, np.random.default_rng(np.random.SeedSequence(config.seed)
                                                       .spawn(3)[2]))
    offset_s = clock.now() - vehicle.t_s  # vehicle time = clock time - offset
    start_s = clock.now()

    def vehicle_out(now: float) -> None:
        for f in vehicle.outgoing():
            submissions.append((now, DOWNLINK, f))
            vehicle_end.send(f)

    wake: float | None = start_s
    while not probe.done:
        now = clock.now()
        vehicle.step_until(now - offset_s)
        vehicle_out(now)
        for f in vehicle_end.receive():
            vehicle.handle_frame(f)
        vehicle_out(now)
        frames = gcs_end.receive()
        for f in frames:
            probe.on_frame(f, now)
        if frames or (wake is not None and now >= wake):
            wake = probe.step(now)
        for f in probe.take_outbox():
            submissions.append((now, UPLINK, f))
            gcs_end.send(f)
        if probe.done:
            break
        events = [offset_s + vehicle.t_s + vehicle.tick_s]
        due = emulator.next_due_s()
        if due is not None:
            events.append(due)
        if wake is not None:
            events.append(wake)
        nxt = min(events)
        if nxt > clock.now():
            clock.sleep_until(nxt)
    return LatencyResult(mode="realtime" if clock.is_realtime else "lockstep", profile=profile,
                         config=config, probe=probe,
                         link_counters=emulator.counters(clock.now()),
                         submissions=submissions, vehicle_tick_s=vehicle.tick_s,
                         duration_s=clock.now() - start_s)


def run_connect(url: str, config: LatencyConfig, profile: LinkProfile | None = None,
                clock: Clock | None = None, signing_key: bytes | None = None) -> LatencyResult:
    """Measure a vehicle reached through a transport URL, in real time.  ``profile`` (the
    relay's, if known) only gives the expected round trip; ``signing_key``: the vehicle's."""
    clock = clock if clock is not None else RealTimeClock()
    probe = LatencyProbe(config, np.random.default_rng(np.random.SeedSequence(config.seed)
                                                       .spawn(3)[2]), signing_key=signing_key)
    start_s = clock.now()
    with open_transport(url) as transport:
        fd = transport.fileno()
        wake: float | None = probe.step(clock.now())
        for f in probe.take_outbox():
            transport.send(f)
        while not probe.done:
            timeout = max(0.0, (wake if wake is not None else clock.now()) - clock.now())
            if fd is not None:
                select.select([fd], [], [], timeout)
            else:
                clock.sleep_until(clock.now() + min(timeout, 0.001))
            now = clock.now()
            frames = transport.receive()
            for f in frames:
                probe.on_frame(f, now)
            if frames or (wake is not None and now >= wake):
                wake = probe.step(now)
            for f in probe.take_outbox():
                transport.send(f)
    return LatencyResult(mode="connect", profile=profile, config=config, probe=probe, url=url,
                         duration_s=clock.now() - start_s)
