"""Telemetry over zenoh: what the ground station receives, published for monitors and scripts.

Keys (``{sysid}`` / ``{compid}`` are decimal; docs/TELEMETRY.md lists every payload field):

* ``mavlink/{sysid}/{compid}/{MSGNAME}`` - each decoded MAVLink message as JSON
  ``{"header": {"system_id", "component_id", "sequence"}, "message": {"type": MSGNAME, ...}}``
  (the layout of Blue Robotics' mavlink-server);
* ``mavlink/out`` - the raw MAVLink frames received from the vehicles (bytes);
* ``fnn-gcs/{sysid}/state`` - the ground station's estimate (JSON);
* ``fnn-gcs/{sysid}/link`` - the link counters (JSON, at most once per ``link_period_s``);
* ``fnn-gcs/{sysid}/mission`` - phase, progress and, at the end, metrics (JSON);
* ``fnn-gcs/{sysid}/alive`` - a liveliness token per vehicle, held while the publisher is open;
* ``fnn-gcs/{sysid}/params`` - a queryable answering with the vehicle's parameters (JSON object;
  ``?name=X`` selects one).

The flight loop must never wait on the network: every ``publish_*`` only snapshots its
arguments and appends them to a bounded queue (``DropOldestQueue``; when full the oldest item is
dropped and counted).  A background thread does the JSON encoding and the zenoh ``put`` on
publishers declared once per key (congestion control DROP, so a slow subscriber cannot stall the
thread either).  The one exception is the state (``state_inline``, default on): a monitor wants
the freshest estimate first, and the queue's thread must wait for the loop's GIL (up to the
interpreter's 5 ms switch interval while the loop computes), so ``publish_state`` encodes the
small state sample and hands it to zenoh on the caller's thread (~30-60 us; zenoh's own threads
send it, and DROP congestion control never waits on the network).
"""

from __future__ import annotations

import json
import logging
import math
import threading
from collections import deque
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import zenoh

from links import mavlink as mav
from links.clock import Clock, RealTimeClock
from links.zenoh_session import (
    Role,
    ZenohConfigError,
    ZenohOptions,
    open_session_raw,
)

log = logging.getLogger(__name__)


KEY_MAVLINK = "mavlink/{sysid}/{compid}/{name}"
KEY_RAW = "mavlink/out"
KEY_STATE = "fnn-gcs/{sysid}/state"
KEY_LINK = "fnn-gcs/{sysid}/link"
KEY_MISSION = "fnn-gcs/{sysid}/mission"
KEY_ALIVE = "fnn-gcs/{sysid}/alive"
KEY_PARAMS = "fnn-gcs/{sysid}/params"

JSON = zenoh.Encoding.APPLICATION_JSON
OCTETS = zenoh.Encoding.APPLICATION_OCTET_STREAM


# ---- the bounded queue -------------------------------------------------------------------------
class DropOldestQueue:
    """A bounded FIFO for one or more producers and one consumer: ``put`` never blocks; when the
    queue is full it drops the oldest item and counts it in ``dropped``."""

    def __init__(self, maxsize: int) -> None:
        if maxsize < 1:
            raise ValueError(f"queue size must be >= 1, got {maxsize}")
        self.maxsize = int(maxsize)
        self._items: deque = deque(maxlen=self.maxsize)
        self._lock = threading.Lock()
        self._ready = threading.Event()
        self.put_count = 0
        self.dropped = 0
        self.high_water = 0

    def put(self, item: Any) -> bool:
        """Append ``item``; True if an older item was dropped to make room."""
        with self._lock:
            items = self._items
            full = len(items) == self.maxsize
            items.append(item)  # deque(maxlen) discards the oldest
            self.put_count += 1
            if full:
                self.dropped += 1
            elif len(items) > self.high_water:
                self.high_water = len(items)
        if not self._ready.is_set():
            self._ready.set()
        return full

    def drain(self) -> list:
        """Take every queued item (oldest first)."""
        with self._lock:
            self._ready.clear()
            out = list(self._items)
            self._items.clear()
        return out

    def wait(self, timeout_s: float | None) -> bool:
        """Block until an item may be queued (or ``timeout_s``); True if woken by a put."""
        return self._ready.wait(timeout_s)

    def wake(self) -> None:
        self._ready.set()

    def __len__(self) -> int:
        return len(self._items)


# ---- what the ground station hands us ---------------------------------------------------------
class StateLike(Protocol):
    """What ``publish_state`` reads (``core.estimate.StateEstimate`` fits)."""

    t_s: float
    position_ned_m: Sequence[float]
    velocity_ned_mps: Sequence[float]
    euler_rad: Sequence[float]
    rates_frd_rad_s: Sequence[float]


def _snap(v) -> Any:
    """An immutable snapshot of a vector (numpy array / list / tuple) or scalar, cheaply."""
    if v is None:
        return None
    tolist = getattr(v, "tolist", None)
    if tolist is not None:
        return tolist()
    if isinstance(v, list | tuple):
        return tuple(v)
    return v


def _finite(v):
    """JSON-safe floats (NaN / inf -> None) through nested lists and dicts."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {str(k): _finite(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_finite(x) for x in v]
    if hasattr(v, "tolist"):
        return _finite(v.tolist())
    return v


def dumps(payload) -> bytes:
    return json.dumps(_finite(payload), separators=(",", ":"), allow_nan=False).encode()


def _dumps_str_keys(payload) -> bytes:
    """``dumps`` of a payload whose dict keys are all str (a decoded message's envelope, the
    state), without walking it first: ``json.dumps`` alone gives the same bytes when every
    float is finite and every value is a JSON type (tuples are lists to it, as to
    ``_finite``); otherwise it raises and ``dumps`` does it.  (Only for str keys: ``_finite``
    makes a key ``True`` "True" where JSON would write "true".)"""
    try:
        return json.dumps(payload, separators=(",", ":"), allow_nan=False).encode()
    except (ValueError, TypeError):
        return dumps(payload)


def mavlink_envelope(msg_or_dict) -> tuple[int, int, str, dict, bytes | None]:
    """(sysid, compid, MSGNAME, JSON envelope, raw frame or None) of a decoded message.

    Accepts a pymavlink message, a ``links.mavlink.message_to_dict`` dict (``mavpackettype``,
    fields, ``sysid``/``compid``/``seq``), or an envelope ``{"header": ..., "message": ...}``."""
    raw = None
    if isinstance(msg_or_dict, Mapping):
        d = dict(msg_or_dict)
    else:
        d = mav.message_to_dict(msg_or_dict, with_header=True)
        get_buf = getattr(msg_or_dict, "get_msgbuf", None)
        if get_buf is not None:
            buf = get_buf()
            raw = bytes(buf) if buf else None
    if "header" in d and "message" in d:
        header, body = dict(d["header"]), dict(d["message"])
        name = str(body.get("type"))
        sysid, compid = int(header.get("system_id", 0)), int(header.get("component_id", 0))
        return sysid, compid, name, {"header": header, "message": body}, raw
    name = str(d.pop("mavpackettype", d.pop("type", "UNKNOWN")))
    sysid = int(d.pop("sysid", 0) or 0)
    compid = int(d.pop("compid", 0) or 0)
    seq = int(d.pop("seq", 0) or 0)
    envelope = {
        "header": {"system_id": sysid, "component_id": compid, "sequence": seq},
        "message": {"type": name, **d},
    }
    return sysid, compid, name, envelope, raw


def state_payload(
    t_s, position_ned_m, velocity_ned_mps, euler_rad, rates_frd_rad_s, wind_ned_mps=None,
    phase=None, extra: Mapping | None = None,
) -> dict:
    """The ``fnn-gcs/{sysid}/state`` JSON (angles in degrees; see docs/TELEMETRY.md)."""
    vel = [float(x) for x in velocity_ned_mps]
    out = {
        "t_s": float(t_s),
        "position_ned_m": [float(x) for x in position_ned_m],
        "velocity_ned_mps": vel,
        "speed_mps": math.sqrt(sum(x * x for x in vel)),
        "euler_deg": [math.degrees(float(x)) for x in euler_rad],
        "rates_frd_deg_s": [math.degrees(float(x)) for x in rates_frd_rad_s],
    }
    if wind_ned_mps is not None:
        out["wind_ned_mps"] = [float(x) for x in wind_ned_mps]
    if phase is not None:
        out["phase"] = str(phase)
    if extra:
        out.update(extra)
    return out


# ---- the publisher ----------------------------------------------------------------------------
_MSG, _RAW, _STATE, _LINK, _MISSION, _VEHICLE = range(6)


class TelemetryPublisher:
    """Publish what the ground station receives and estimates, without ever blocking its loop.

    ``session``: an open zenoh session (not closed here); or None to open one from ``options``
    (default: ``Role.PUBLISHER``, listening on ``tcp/127.0.0.1:7447``), closed on ``close()``.
    ``clock`` paces the link counters (``link_period_s``) and stamps mission payloads.
    ``start=False`` leaves the sending thread unstarted (``start()`` later).
    ``raw_frames``: also publish each message's frame on ``mavlink/out``.
    ``coalesce_s``: once woken, the thread waits this long before sending, so that a loop's
    burst of ``publish_*`` calls is not interleaved with JSON encoding (telemetry latency +2 ms).
    ``state_inline``: ``publish_state`` puts on the caller's thread (see the module docstring);
    False queues it like everything else.
    ``sample_period_s``: publish in batches at most once per this many seconds of the wall
    clock, each with only the newest sample of every key (the mission events all of them), the
    older ones counted in ``stats["superseded"]``.  The loop's side keeps only what it is handed
    during the first ``sample_window_s`` of ``clock`` of each period (a cheap clock check per
    call; the rest is counted in ``stats["sampled_out"]``), so it neither queues nor snapshots
    the rest.  For a lockstep flight, whose simulated 50 Hz streams run at many times real
    time: a monitor still gets every key at up to ``1 / sample_period_s`` Hz, and the encoding
    no longer competes with the loop for the GIL.  None (default): every sample, as soon as
    the thread gets to it.
    ``inline_batches`` (needs ``sample_period_s``): no sending thread at all; the caller's
    thread sends each window's batch (the same newest-per-key selection) on its first
    ``publish_*`` call after the window has closed, and what is left at ``flush`` / ``close``.
    For lockstep, whose loop never sleeps: a thread of its own made the loop wait for the GIL
    after each of the thread's wake-ups and zenoh ``put``s (numpy's BLAS calls release it, the
    thread takes it), which cost the loop more than the batches' encoding itself."""

    def __init__(
        self,
        session: zenoh.Session | None = None,
        *,
        options: ZenohOptions | None = None,
        clock: Clock | None = None,
        queue_size: int = 4096,
        link_period_s: float = 1.0,
        raw_frames: bool = True,
        coalesce_s: float = 0.002,
        state_inline: bool = True,
        sample_period_s: float | None = None,
        sample_window_s: float = 0.002,
        inline_batches: bool = False,
        start: bool = True,
    ) -> None:
        if queue_size < 1 or not link_period_s > 0 or not coalesce_s >= 0:
            raise ValueError(f"need queue_size >= 1, link_period_s > 0, coalesce_s >= 0; got "
                             f"{queue_size}, {link_period_s}, {coalesce_s}")
        self._owns_session = session is None
        self.session = (
            open_session_raw(options or ZenohOptions(role=Role.PUBLISHER))
            if session is None else session
        )
        self.clock = clock or RealTimeClock()
        self.queue = DropOldestQueue(queue_size)
        self.link_period_s = float(link_period_s)
        self.raw_frames = bool(raw_frames)
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._tokens: dict[int, zenoh.LivelinessToken] = {}
        self._queryables: dict[int, zenoh.Queryable] = {}
        self._params: dict[int, dict] = {}
        self._next_link_s: dict[int, float] = {}
        self._decl_lock = threading.Lock()
        self._idle = threading.Condition()
        self._busy = False
        self._stop = False
        self._closing = threading.Event()
        self.coalesce_s = float(coalesce_s)
        self._abort = False
        self._closed = False
        self.discarded = 0
        self.published = 0
        self.errors = 0
        self.state_inline = bool(state_inline)
        if sample_period_s is not None and not sample_period_s > 0:
            raise ValueError(f"need sample_period_s > 0 or None, got {sample_period_s}")
        self.sample_period_s = sample_period_s
        self.sample_window_s = float(sample_window_s)
        if inline_batches and sample_period_s is None:
            raise ValueError("inline_batches needs sample_period_s")
        self.inline_batches = bool(inline_batches)
        self.superseded = 0
        self.sampled_out = 0
        self._window_end_s = -math.inf
        self._next_window_s = -math.inf
        #: puts made on the caller's thread (the inline states) and their errors; kept apart
        #: from the thread's counters (each is written by one thread only)
        self._inline_published = 0
        self._inline_errors = 0
        self._thread: threading.Thread | None = None
        if start:
            self.start()

    # ---- lifecycle ----------------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is None and not self.inline_batches:
            self._thread = threading.Thread(
                target=self._run, name="telemetry-publisher", daemon=True
            )
            self._thread.start()

    def __enter__(self) -> TelemetryPublisher:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self, timeout_s: float = 2.0) -> None:
        """Send what is queued, stop the thread, undeclare everything, close an owned session."""
        if self._closed:
            return
        if self.inline_batches:
            self._send_inline_batch()
        self._closed = True
        self._stop = True
        self._closing.set()
        self.queue.wake()
        if self._thread is not None:
            self._thread.join(timeout_s)
            if self._thread.is_alive():
                # still sending a backlog: discard the rest, then wait for the item in hand
                # (undeclaring a publisher the thread is using is not allowed)
                self._abort = True
                self._thread.join()
                log.warning("telemetry: %d queued items discarded at close (not sent within "
                            "%.1f s)", self.discarded, timeout_s)
        with self._decl_lock:
            entities = [*self._publishers.values(), *self._queryables.values(),
                        *self._tokens.values()]
            self._publishers.clear()
            self._queryables.clear()
            self._tokens.clear()
        for entity in entities:
            try:
                entity.undeclare()
            except zenoh.ZError as exc:  # the session may already be closing
                log.debug("undeclare failed: %s", exc)
        if self._owns_session:
            self.session.close()

    @property
    def stats(self) -> dict[str, int]:
        """Counters: enqueued, dropped (queue full), published (puts), errors, queued,
        high_water (queue), discarded (still queued when ``close`` gave up)."""
        q = self.queue
        return {"enqueued": q.put_count, "dropped": q.dropped,
                "published": self.published + self._inline_published,
                "errors": self.errors + self._inline_errors, "queued": len(q),
                "high_water": q.high_water, "discarded": self.discarded,
                "superseded": self.superseded, "sampled_out": self.sampled_out}

    def flush(self, timeout_s: float = 2.0) -> bool:
        """Wait until everything queued so far has been sent (True) or ``timeout_s`` passes."""
        if self.inline_batches and not self._closed:
            self._send_inline_batch()
        if self._thread is None:
            return len(self.queue) == 0
        with self._idle:
            return self._idle.wait_for(lambda: len(self.queue) == 0 and not self._busy, timeout_s)

    # ---- the loop's side: enqueue only ---------------------------------------------------------
    def _admitted(self) -> bool:
        """With ``sample_period_s``: whether now (``clock``) is inside a sampling window."""
        if self.sample_period_s is None:
            return True
        now = self.clock.now()
        if now < self._window_end_s:
            return True
        if now >= self._next_window_s:
            self._window_end_s = now + self.sample_window_s
            self._next_window_s = now + self.sample_period_s
            return True
        self.sampled_out += 1
        if self.inline_batches and self.queue._items:
            self._send_inline_batch()
        return False

    def _send_inline_batch(self) -> None:
        """``inline_batches``: what is queued, sent now on the caller's thread."""
        self._send_batch(self._newest_per_key(self.queue.drain()))

    def publish_message(self, msg) -> None:
        """A decoded MAVLink message (pymavlink message or ``message_to_dict`` dict)."""
        if self._admitted():
            self.queue.put((_MSG, msg))

    def publish_frame(self, frame: bytes) -> None:
        """A raw frame on ``mavlink/out`` (e.g. one that did not decode)."""
        if self._admitted():
            self.queue.put((_RAW, bytes(frame)))

    def publish_state(
        self,
        sysid: int,
        estimate: StateLike,
        *,
        wind_ned_mps: Sequence[float] | None = None,
        phase: str | None = None,
    ) -> None:
        """The estimate (anything with ``t_s``, ``position_ned_m``, ``velocity_ned_mps``,
        ``euler_rad``, ``rates_frd_rad_s``).  Vectors are snapshotted here, converted later."""
        if not self._admitted():
            return
        e = estimate
        self._state((
            _STATE, int(sysid), float(e.t_s), _snap(e.position_ned_m), _snap(e.velocity_ned_mps),
            _snap(e.euler_rad), _snap(e.rates_frd_rad_s), _snap(wind_ned_mps), phase,
        ))

    def publish_state_values(
        self,
        sysid: int,
        *,
        t_s: float,
        position_ned_m: Sequence[float],
        velocity_ned_mps: Sequence[float],
        euler_rad: Sequence[float],
        rates_frd_rad_s: Sequence[float],
        wind_ned_mps: Sequence[float] | None = None,
        phase: str | None = None,
    ) -> None:
        """``publish_state`` from loose values."""
        if not self._admitted():
            return
        self._state((
            _STATE, int(sysid), float(t_s), _snap(position_ned_m), _snap(velocity_ned_mps),
            _snap(euler_rad), _snap(rates_frd_rad_s), _snap(wind_ned_mps), phase,
        ))

    def _state(self, item: tuple) -> None:
        if not self.state_inline or self._closed or self._stop:
            self.queue.put(item)
            return
        try:
            self._send(item, inline=True)
        except Exception as exc:  # never into the flight loop; counted as the thread counts
            self._inline_errors += 1
            log.log(logging.WARNING if self._inline_errors == 1 else logging.DEBUG,
                    "telemetry state not published: %s", exc)

    def publish_link(
        self,
        sysid: int,
        counters: Mapping | Callable[[], Mapping],
        *,
        force: bool = False,
    ) -> bool:
        """Link counters, at most once per ``link_period_s`` of ``clock`` (``force``: now).

        ``counters`` may be a callable, called only when due (counters can be costly to build).
        Returns True when the counters were queued."""
        sysid = int(sysid)
        now = self.clock.now()
        due = self._next_link_s.get(sysid)
        if not force and due is not None and now < due:
            return False
        nxt = (now if due is None or force else due) + self.link_period_s
        self._next_link_s[sysid] = nxt if nxt > now else now + self.link_period_s  # re-anchor
        data = counters() if callable(counters) else counters
        self.queue.put((_LINK, sysid, now, _deep_copy(data)))
        return True

    def publish_mission(
        self,
        sysid: int,
        phase: str,
        progress: float | None = None,
        metrics: Mapping | None = None,
        **extra,
    ) -> None:
        """Mission phase, progress (0..1) and, at the end, metrics."""
        self.queue.put((_MISSION, int(sysid), self.clock.now(), str(phase), progress,
                        _deep_copy(metrics), _deep_copy(extra)))

    def set_params(self, sysid: int, params: Mapping[str, Any]) -> None:
        """Supply / replace the vehicle's parameters served on ``fnn-gcs/{sysid}/params``."""
        sysid = int(sysid)
        self._params[sysid] = dict(params)  # replaced whole: the queryable reads one reference
        with self._decl_lock:
            if sysid not in self._queryables and not self._closed:
                key = KEY_PARAMS.format(sysid=sysid)
                self._queryables[sysid] = self.session.declare_queryable(
                    key, lambda query, s=sysid: self._answer_params(s, query), complete=True
                )
        self.add_vehicle(sysid)

    def add_vehicle(self, sysid: int) -> None:
        """Declare the vehicle's liveliness token now (otherwise on its first publication)."""
        sysid = int(sysid)
        if sysid in self._tokens:
            return
        with self._decl_lock:
            if sysid not in self._tokens and not self._closed:
                token = self.session.liveliness().declare_token(KEY_ALIVE.format(sysid=sysid))
                self._tokens[sysid] = token

    # ---- the thread's side --------------------------------------------------------------------
    def _answer_params(self, sysid: int, query: zenoh.Query) -> None:
        params = self._params.get(sysid, {})
        name = query.parameters.get("name") if query.parameters else None
        try:
            if name:
                if name not in params:
                    query.reply_err(dumps({"error": f"no parameter {name!r}"}))
                    return
                params = {name: params[name]}
            query.reply(KEY_PARAMS.format(sysid=sysid), dumps(params), encoding=JSON)
        except zenoh.ZError as exc:  # querier gone
            log.debug("params reply failed: %s", exc)

    def _put(self, key: str, payload: bytes, encoding: zenoh.Encoding,
             inline: bool = False) -> None:
        pub = self._publishers.get(key)
        if pub is None:
            with self._decl_lock:
                pub = self._publishers.get(key)
                if pub is None:
                    pub = self.session.declare_publisher(
                        key, encoding=encoding, congestion_control=zenoh.CongestionControl.DROP
                    )
                    self._publishers[key] = pub
        pub.put(payload)
        if inline:
            self._inline_published += 1
        else:
            self.published += 1

    def _send(self, item: tuple, inline: bool = False) -> None:
        kind = item[0]
        if kind == _MSG:
            msg = item[1]
            sysid, compid, name, envelope, raw = mavlink_envelope(msg)
            if sysid not in self._tokens:
                self.add_vehicle(sysid)
            # a message object's envelope has str keys only (a dict handed in may not)
            payload = dumps(envelope) if isinstance(msg, Mapping) else _dumps_str_keys(envelope)
            self._put(KEY_MAVLINK.format(sysid=sysid, compid=compid, name=name), payload, JSON)
            if raw is not None and self.raw_frames:
                self._put(KEY_RAW, raw, OCTETS)
        elif kind == _RAW:
            self._put(KEY_RAW, item[1], OCTETS)
        elif kind == _STATE:
            _, sysid, t_s, pos, vel, euler, rates, wind, phase = item
            if sysid not in self._tokens:
                self.add_vehicle(sysid)
            payload = state_payload(t_s, pos, vel, euler, rates, wind, phase)
            self._put(KEY_STATE.format(sysid=sysid), _dumps_str_keys(payload), JSON, inline)
        elif kind == _LINK:
            _, sysid, t_s, counters = item
            if sysid not in self._tokens:
                self.add_vehicle(sysid)
            payload = {"t_s": t_s, "counters": counters}
            self._put(KEY_LINK.format(sysid=sysid), dumps(payload), JSON)
        elif kind == _MISSION:
            _, sysid, t_s, phase, progress, metrics, extra = item
            if sysid not in self._tokens:
                self.add_vehicle(sysid)
            payload = {"t_s": t_s, "phase": phase,
                       "progress": None if progress is None else float(progress),
                       "metrics": metrics, **(extra or {})}
            self._put(KEY_MISSION.format(sysid=sysid), dumps(payload), JSON)

    def _newest_per_key(self, batch: list) -> list:
        """``batch`` without the samples a newer one of the same key supersedes."""
        seen: set = set()
        keep = []
        for item in reversed(batch):
            key = _sample_key(item)
            if key is not None:
                if key in seen:
                    continue
                seen.add(key)
            keep.append(item)
        self.superseded += len(batch) - len(keep)
        keep.reverse()
        return keep

    def _send_batch(self, batch: list) -> None:
        for i, item in enumerate(batch):
            if self._abort:
                self.discarded += len(batch) - i + len(self.queue.drain())
                break
            try:
                self._send(item)
            except Exception as exc:  # a bad item must not kill the thread / loop; count it
                self.errors += 1
                log.log(logging.WARNING if self.errors == 1 else logging.DEBUG,
                        "telemetry item %r not published: %s", item[0], exc)

    def _run(self) -> None:
        wall = RealTimeClock()
        last_batch_s = -math.inf
        while True:
            woke = self.queue.wait(0.5)
            if woke and self.coalesce_s > 0 and not self._stop:
                # let the loop finish its burst of publish_* calls (and, usually, go to sleep)
                # before taking the GIL for the encoding; close() cuts this short
                self._closing.wait(self.coalesce_s)
            if woke and self.sample_period_s is not None and not self._stop:
                wait_s = last_batch_s + self.sample_period_s - wall.now()
                if wait_s > 0:
                    self._closing.wait(wait_s)
            last_batch_s = wall.now()
            with self._idle:
                self._busy = True
            batch = self.queue.drain()
            if self.sample_period_s is not None:
                batch = self._newest_per_key(batch)
            self._send_batch(batch)
            with self._idle:
                self._busy = False
                self._idle.notify_all()
            if self._abort or (self._stop and len(self.queue) == 0):
                return


def _sample_key(item: tuple):
    """The stream an item belongs to (None: never superseded)."""
    kind = item[0]
    if kind == _MSG:
        msg = item[1]
        get_type = getattr(msg, "get_type", None)
        if get_type is None:
            return None
        return (_MSG, msg.get_srcSystem(), msg.get_srcComponent(), get_type())
    if kind in (_STATE, _LINK):
        return (kind, item[1])
    return None


def _deep_copy(v):
    if v is None:
        return None
    if isinstance(v, Mapping):
        return {k: _deep_copy(x) for k, x in v.items()}
    if isinstance(v, list | tuple):
        return [_deep_copy(x) for x in v]
    if hasattr(v, "tolist"):
        return v.tolist()
    return v


# ---- the receiving side (monitor, tests) ------------------------------------------------------
@dataclass(frozen=True)
class Received:
    """One sample: key, payload bytes, receive time (``clock.now()``, s) and encoding."""

    key: str
    payload: bytes
    t_s: float
    encoding: str = ""

    def json(self):
        return json.loads(self.payload)

    def is_json(self) -> bool:
        return "json" in self.encoding


def sample_to_received(sample: zenoh.Sample, t_s: float) -> Received:
    return Received(str(sample.key_expr), sample.payload.to_bytes(), t_s, str(sample.encoding))


def collect(
    session: zenoh.Session,
    key_expr: str | Iterable[str],
    *,
    duration_s: float | None = None,
    count: int | None = None,
    timeout_s: float = 10.0,
    clock: Clock | None = None,
    on_ready: Callable[[], None] | None = None,
) -> list[Received]:
    """Subscribe to ``key_expr`` (one or several), gather samples, undeclare and return them.

    Stops after ``duration_s`` of ``clock`` (wall clock by default), or when ``count`` samples
    arrived (or ``timeout_s`` passed).  ``on_ready`` is called once the subscribers exist (e.g.
    to start publishing).  For tests and scripts."""
    if duration_s is None and count is None:
        raise ValueError("collect needs duration_s or count")
    clock = clock or RealTimeClock()
    keys = [key_expr] if isinstance(key_expr, str) else list(key_expr)
    got: list[Received] = []
    lock = threading.Lock()
    enough = threading.Event()

    def on_sample(sample: zenoh.Sample) -> None:
        rec = sample_to_received(sample, clock.now())
        with lock:
            if count is not None and len(got) >= count:
                return
            got.append(rec)
            if count is not None and len(got) >= count:
                enough.set()

    subs = [session.declare_subscriber(k, on_sample) for k in keys]
    try:
        if on_ready is not None:
            on_ready()
        if duration_s is not None:
            clock.sleep_until(clock.now() + duration_s)
        else:
            enough.wait(timeout_s)
    finally:
        for s in subs:
            s.undeclare()
    with lock:
        return list(got)


def _wait_matching(entity, timeout_s: float) -> bool:
    matched = threading.Event()
    listener = entity.declare_matching_listener(
        lambda status: matched.set() if status.matching else None
    )
    try:
        return bool(entity.matching_status.matching) or matched.wait(timeout_s)
    finally:
        listener.undeclare()


def wait_for_subscriber(session: zenoh.Session, key_expr: str, timeout_s: float = 5.0) -> bool:
    """Block until some subscriber (in any connected session) matches ``key_expr``."""
    pub = session.declare_publisher(key_expr)
    try:
        return _wait_matching(pub, timeout_s)
    finally:
        pub.undeclare()


def wait_for_queryable(session: zenoh.Session, key_expr: str, timeout_s: float = 5.0) -> bool:
    """Block until some queryable (in any connected session) answers ``key_expr``.

    Give a concrete key (``fnn-gcs/1/params``): a wildcard matches only queryables declared
    complete for the whole set."""
    querier = session.declare_querier(key_expr)
    try:
        return _wait_matching(querier, timeout_s)
    finally:
        querier.undeclare()


# ---- one-line summary for the demo ------------------------------------------------------------
def _loss_fraction(direction: Mapping) -> float | None:
    sent = direction.get("sent")
    if not isinstance(sent, int | float) or sent <= 0:
        return None
    dropped = sum(v for k, v in direction.items()
                  if k.startswith("dropped") and isinstance(v, int | float))
    return dropped / sent


def link_loss(link_payload: Mapping | None) -> dict[str, float]:
    """Loss fraction per direction found in a link payload (``counters`` of the emulator:
    ``{"uplink": {"sent", "dropped_*"...}, "downlink": {...}}``, or one flat direction)."""
    if not link_payload:
        return {}
    counters = link_payload.get("counters", link_payload)
    if not isinstance(counters, Mapping):
        return {}
    out = {}
    for name in ("uplink", "downlink"):
        d = counters.get(name)
        if isinstance(d, Mapping):
            f = _loss_fraction(d)
            if f is not None:
                out[name] = f
    if not out:
        f = _loss_fraction(counters)
        if f is not None:
            out["link"] = f
    return out


def format_live_line(state_payload: Mapping | None, link_payload: Mapping | None = None) -> str:
    """``[phase] t=  12.34 s  NED +1.23 -0.45 -2.00 m  |v| 1.52 m/s  loss up 0.0% dn 1.2%``."""
    s = state_payload or {}
    phase = str(s.get("phase") or "-")
    parts = [f"[{phase:<9}]"]
    t = s.get("t_s")
    parts.append(f"t={t:8.2f} s" if isinstance(t, int | float) else "t=     -   ")
    pos = s.get("position_ned_m")
    if isinstance(pos, Sequence) and len(pos) == 3 and all(isinstance(x, int | float) for x in pos):
        parts.append("NED " + " ".join(f"{x:+7.2f}" for x in pos) + " m")
    else:
        parts.append("NED       -       -       - m")
    speed = s.get("speed_mps")
    if not isinstance(speed, int | float):
        vel = s.get("velocity_ned_mps")
        if isinstance(vel, Sequence) and all(isinstance(x, int | float) for x in vel):
            speed = math.sqrt(sum(x * x for x in vel))
    parts.append(f"|v| {speed:5.2f} m/s" if isinstance(speed, int | float) else "|v|     - m/s")
    loss = link_loss(link_payload)
    if loss:
        short = {"uplink": "up", "downlink": "dn", "link": "link"}
        parts.append("loss " + " ".join(f"{short[k]} {100 * v:.1f}%" for k, v in loss.items()))
    return "  ".join(parts)


# ---- benchmark -------------------------------------------------------------------------------
def bench_enqueue(n: int = 20_000, *, start_worker: bool = True,
                  state_inline: bool = True) -> dict[str, float]:
    """Per-call cost (µs: median, p99) of ``publish_message`` and ``publish_state`` on a
    publisher listening on a free loopback port, with its sending thread running (so the cost
    includes contention for the GIL) or not; ``state_inline``: the publisher's (True: the state
    call includes its encoding and zenoh put).  For ``gcs bench``; not a test."""
    import time

    import numpy as np

    from core.estimate import StateEstimate
    from links.zenoh_session import free_loopback_endpoint

    tx, rx = mav.MavlinkCodec(1, 1), mav.MavlinkCodec(255, 190)
    (msg,) = rx.decode(tx.pack("ATTITUDE", time_boot_ms=1, roll=0.1, pitch=0.2, yaw=0.3,
                               rollspeed=0.0, pitchspeed=0.0, yawspeed=0.0))
    vec = np.array([1.0, 2.0, 3.0])

    est = StateEstimate(t_s=1.0, position_ned_m=vec, velocity_ned_mps=vec, euler_rad=vec,
                        rates_frd_rad_s=vec)
    out: dict[str, float] = {}
    opts = ZenohOptions(role=Role.PUBLISHER, listen=(free_loopback_endpoint(),))
    with TelemetryPublisher(options=opts, queue_size=max(1024, n), start=start_worker,
                            state_inline=state_inline) as tp:
        for name, call in (("publish_message", lambda: tp.publish_message(msg)),
                           ("publish_state", lambda: tp.publish_state(1, est))):
            samples = np.empty(n)
            perf = time.perf_counter
            for i in range(n):
                t0 = perf()
                call()
                samples[i] = perf() - t0
            out[f"{name}_median_us"] = float(np.median(samples) * 1e6)
            out[f"{name}_p99_us"] = float(np.percentile(samples, 99) * 1e6)
        out["dropped"] = float(tp.stats["dropped"])
    return out


#: a lockstep flight's telemetry: every key at up to 50 Hz of the wall clock
LOCKSTEP_SAMPLE_PERIOD_S = 0.02


def open_telemetry(enabled: bool, config_file=None, connect=None, listen=None,
                   lockstep: bool = False) -> TelemetryPublisher | None:
    """``gcs fly``'s publisher: the safe defaults (peer, loopback, no multicast) with the
    command line's overrides, or None when ``enabled`` is false or the default session cannot
    open (logged).  A session the user configured that cannot open is bad input (raised).
    ``lockstep``: the flight runs faster than real time; publish sampled batches
    (``sample_period_s``, states queued like the rest) instead of every sample, sent by the
    loop's thread (``inline_batches``: no sending thread to wait on for the GIL)."""
    if not enabled:
        return None
    options = ZenohOptions.from_cli(Role.PUBLISHER, config_file=config_file, connect=connect,
                                    listen=listen)
    try:
        if lockstep:
            return TelemetryPublisher(options=options, state_inline=False,
                                      sample_period_s=LOCKSTEP_SAMPLE_PERIOD_S,
                                      inline_batches=True)
        return TelemetryPublisher(options=options)
    except ZenohConfigError as exc:
        if config_file or connect or listen:
            raise  # the user asked for this session: bad input
        log.warning("zenoh telemetry off: %s", exc)
        return None
