"""The monitor behind ``gcs monitor`` (a live view of the telemetry on zenoh) and the helpers of
``gcs zenoh-router`` (the commands are in ``gcs.cli.monitor``).

By default the monitor connects to ``tcp/127.0.0.1:7447``, where a ground station listens, and
subscribes to ``fnn-gcs/**`` and ``mavlink/*/*/*``.  ``--count N --json`` prints N samples as
JSON lines (``{"key", "payload", "recv_unix_s"}``; a payload that is not JSON is given as
``payload_hex``) and exits, for scripts and tests.

zenoh callbacks run on zenoh's threads: they only stamp the sample and append it to a bounded
drop-oldest queue that the main thread drains.
"""

from __future__ import annotations

import contextlib
import json
import signal
import sys
import threading
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from gcs.telemetry.publisher import DropOldestQueue, Received, format_live_line, link_loss
from links.clock import RealTimeClock
from links.zenoh_session import ZenohOptions, open_session

DEFAULT_KEYS = ("fnn-gcs/**", "mavlink/*/*/*")
ALIVE_KEY = "fnn-gcs/*/alive"
_SHORT = {"uplink": "up", "downlink": "dn"}


# ---- the model behind the live view (pure; fed with receive times) ----------------------------
@dataclass
class VehicleView:
    sysid: int
    state: dict | None = None
    link: dict | None = None
    mission: dict | None = None
    alive: bool | None = None
    last_seen_s: float | None = None


@dataclass
class MonitorModel:
    """What the monitor knows: vehicles by sysid and message receive times per stream."""

    window_s: float = 2.0
    vehicles: dict[int, VehicleView] = field(default_factory=dict)
    msg_times: dict[tuple[int, int, str], deque] = field(default_factory=dict)
    first_seen_s: dict[tuple[int, int, str], float] = field(default_factory=dict)
    samples: int = 0

    def vehicle(self, sysid: int) -> VehicleView:
        v = self.vehicles.get(sysid)
        if v is None:
            v = self.vehicles[sysid] = VehicleView(sysid)
        return v

    def update(self, key: str, payload: Any, t_s: float) -> None:
        """One sample (``payload`` already decoded from JSON, or None) received at ``t_s``."""
        self.samples += 1
        parts = key.split("/")
        if parts[0] == "mavlink" and len(parts) == 4 and parts[1].isdigit() and parts[2].isdigit():
            stream = (int(parts[1]), int(parts[2]), parts[3])
            times = self.msg_times.get(stream)
            if times is None:
                times = self.msg_times[stream] = deque()
                self.first_seen_s[stream] = t_s
            times.append(t_s)
            self._prune(times, t_s)
            self.vehicle(stream[0]).last_seen_s = t_s
        elif parts[0] == "fnn-gcs" and len(parts) == 3 and parts[1].isdigit():
            v = self.vehicle(int(parts[1]))
            v.last_seen_s = t_s
            if parts[2] in ("state", "link", "mission") and isinstance(payload, dict):
                setattr(v, parts[2], payload)

    def set_alive(self, sysid: int, alive: bool) -> None:
        self.vehicle(sysid).alive = alive

    def _prune(self, times: deque, now_s: float) -> None:
        horizon = now_s - self.window_s
        while times and times[0] <= horizon:
            times.popleft()

    def rates_hz(self, now_s: float) -> dict[tuple[int, int, str], float]:
        """Messages per second of each (sysid, compid, MSGNAME) over the sliding window."""
        out = {}
        for stream, times in self.msg_times.items():
            self._prune(times, now_s)
            span = min(self.window_s, now_s - self.first_seen_s[stream])
            out[stream] = len(times) / span if span > 0 else 0.0
        return out


def _fmt_vec(v, fmt: str = "{:+.2f}") -> str:
    if not isinstance(v, list) or not all(isinstance(x, int | float) for x in v):
        return "-"
    return " ".join(fmt.format(x) for x in v)


def render(model: MonitorModel, now_s: float):
    """The live view: a table of vehicles and one of message rates."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    vt = Table(title="vehicles", expand=False)
    for col in ("sys", "alive", "phase", "t s", "pos NED m", "att rpy deg", "speed m/s",
                "wind NED m/s", "link loss", "link"):
        vt.add_column(col)
    for sysid in sorted(model.vehicles):
        v = model.vehicles[sysid]
        s, m = v.state or {}, v.mission or {}
        phase = m.get("phase") or s.get("phase") or "-"
        if isinstance(m.get("progress"), int | float):
            phase = f"{phase} {100 * m['progress']:.0f}%"
        loss = link_loss(v.link)
        counters = (v.link or {}).get("counters") or {}
        link_txt = " ".join(
            f"{_SHORT.get(d, d)} {c.get('delivered', '-')}/{c.get('sent', '-')}"
            for d, c in counters.items() if isinstance(c, dict) and "sent" in c
        ) or "-"
        t = s.get("t_s")
        speed = s.get("speed_mps")
        vt.add_row(
            str(sysid),
            {True: "yes", False: "LOST", None: "?"}[v.alive],
            str(phase),
            f"{t:.2f}" if isinstance(t, int | float) else "-",
            _fmt_vec(s.get("position_ned_m")),
            _fmt_vec(s.get("euler_deg"), "{:+.1f}"),
            f"{speed:.2f}" if isinstance(speed, int | float) else "-",
            _fmt_vec(s.get("wind_ned_mps"), "{:+.1f}"),
            " ".join(f"{_SHORT.get(k, k)} {100 * f:.1f}%" for k, f in loss.items()) or "-",
            link_txt,
        )
    rt = Table(title=f"messages/s ({model.window_s:g} s window)", expand=False)
    for col in ("sys", "comp", "message", "msgs/s"):
        rt.add_column(col)
    for (sysid, compid, name), hz in sorted(model.rates_hz(now_s).items()):
        rt.add_row(str(sysid), str(compid), name, f"{hz:.1f}")
    lines = [Text(format_live_line(v.state, v.link)) for _, v in sorted(model.vehicles.items())
             if v.state]  # Text: "[phase]" is not rich markup
    return Group(vt, rt, *lines)


# ---- subscribing -------------------------------------------------------------------------------
def decode_payload(rec: Received) -> tuple[Any, bool]:
    """(JSON value, True) or (None, False) when the payload is not JSON."""
    if rec.payload[:1] in (b"{", b"[") or rec.is_json():
        try:
            return json.loads(rec.payload), True
        except ValueError:
            pass
    return None, False


def json_line(rec: Received, recv_unix_s: float) -> str:
    payload, ok = decode_payload(rec)
    d: dict[str, Any] = {"key": rec.key}
    if ok:
        d["payload"] = payload
    else:
        d["payload_hex"] = rec.payload.hex()
    d["recv_unix_s"] = recv_unix_s
    return json.dumps(d, separators=(",", ":"))


@contextlib.contextmanager
def stop_on_sigterm() -> Iterator[threading.Event]:
    stop = threading.Event()
    if threading.current_thread() is not threading.main_thread():
        yield stop
        return
    previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        yield stop
    finally:
        signal.signal(signal.SIGTERM, previous)


def run_monitor(
    options: ZenohOptions,
    keys: tuple[str, ...] = DEFAULT_KEYS,
    *,
    count: int | None = None,
    as_json: bool = False,
    timeout_s: float | None = None,
    window_s: float = 2.0,
    queue_size: int = 65536,
    out=None,
) -> int:
    """Subscribe and show / print samples; returns the number of data samples handled."""
    out = out or sys.stdout
    clock = RealTimeClock()
    queue = DropOldestQueue(queue_size)
    model = MonitorModel(window_s=window_s)

    def on_sample(sample) -> None:
        queue.put(("data", str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding),
                   clock.now(), clock.wall_time_s()))

    def on_alive(sample) -> None:
        queue.put(("alive", str(sample.key_expr), str(sample.kind), clock.now()))

    handled = 0
    deadline = None if timeout_s is None else clock.now() + timeout_s
    with stop_on_sigterm() as stop, open_session(options) as session:
        subs = [session.declare_subscriber(k, on_sample) for k in keys]
        subs.append(session.liveliness().declare_subscriber(ALIVE_KEY, on_alive, history=True))
        live = None
        if not as_json:
            from rich.live import Live

            live = Live(render(model, clock.now()), refresh_per_second=4, transient=False)
            live.start()
        try:
            while not stop.is_set() and (count is None or handled < count):
                if deadline is not None and clock.now() >= deadline:
                    break
                wait = 0.25 if deadline is None else max(0.0, min(0.25, deadline - clock.now()))
                queue.wait(wait)
                for item in queue.drain():
                    if item[0] == "alive":
                        sysid = item[1].split("/")[1]
                        if sysid.isdigit():
                            model.set_alive(int(sysid), not item[2].endswith("DELETE"))
                        continue
                    if count is not None and handled >= count:
                        break
                    _, key, payload, encoding, t_s, unix_s = item
                    rec = Received(key, payload, t_s, encoding)
                    handled += 1
                    if as_json:
                        out.write(json_line(rec, unix_s) + "\n")
                    else:
                        model.update(key, decode_payload(rec)[0], t_s)
                if as_json:
                    out.flush()
                elif live is not None:
                    live.update(render(model, clock.now()))
        except KeyboardInterrupt:
            pass
        finally:
            if live is not None:
                live.stop()
            for s in subs:
                s.undeclare()
    if queue.dropped:
        print(f"gcs monitor: {queue.dropped} samples dropped (display too slow)", file=sys.stderr)
    return handled
