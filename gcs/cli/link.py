"""``gcs link``: the link emulator as a real-time UDP (or serial) relay process.

``--vehicle`` is the relay's transport facing the vehicle, ``--gcs`` the one facing the ground
station, in pymavlink URL spelling.  For example::

    gcs sitl --mavlink udpout:127.0.0.1:14560
    gcs link --vehicle udpin:127.0.0.1:14560 --gcs udpout:127.0.0.1:14550

puts the link between the SITL and a GCS listening on 14550; replies travel back.  On SIGINT or
SIGTERM the relay prints its counters (one JSON object with ``--json``) and exits 0.
"""

from __future__ import annotations

import contextlib
import json
import signal
import socket
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import typer

#: the profile ``gcs link`` and ``gcs latency`` use without ``--profile`` (the value of
#: ``links.profiles.DEFAULT_PROFILE``, spelled here so ``--help`` loads no link code)
DEFAULT_PROFILE = "usb-radio-20ms"


def build_profile(name_or_path: str, outage_at_s: float | None = None):
    """Load a profile (``links.profiles.LinkProfile``) and apply ``--outage-at``."""
    from core.limits import MAX_DURATION_S, check_number
    from links.profiles import load_profile

    check_number("--outage-at", outage_at_s, 0.0, MAX_DURATION_S)
    profile = load_profile(name_or_path)
    if outage_at_s is not None:
        profile = profile.with_outage_start(outage_at_s)
    return profile


def relay(profile, vehicle_url: str, gcs_url: str, seed: int | None,
          should_stop: Callable[[], bool], wake_fds: Sequence[int] = (),
          tlog_path: Path | None = None,
          on_ready: Callable[[], None] | None = None) -> dict[str, Any]:
    """Run the relay until ``should_stop()``; return the counters."""
    from links.clock import RealTimeClock
    from links.emulator import LinkEmulator, run_relay
    from links.tlog import TlogWriter
    from links.transport import open_transport

    clock = RealTimeClock()
    emulator = LinkEmulator.from_seed(profile, seed)
    with contextlib.ExitStack() as stack:
        vehicle = stack.enter_context(open_transport(vehicle_url))
        gcs = stack.enter_context(open_transport(gcs_url))
        on_deliver = on_tick = None
        if tlog_path is not None:
            tlog = stack.enter_context(TlogWriter(tlog_path, clock.wall_time_s))

            def on_deliver(direction: str, frame: bytes) -> None:
                tlog.write(frame)

            def on_tick(now_s: float) -> None:
                tlog.flush_if_due()

        if on_ready is not None:
            on_ready()
        run_relay(emulator, vehicle, gcs, clock, should_stop, wake_fds=wake_fds,
                  on_deliver=on_deliver, on_tick=on_tick)
        counters = emulator.counters(clock.now())
        counters["vehicle"] = vehicle_url
        counters["gcs"] = gcs_url
        counters["seed"] = seed
        counters["transports"] = {
            name: {k: getattr(t, k) for k in ("dropped_no_peer", "send_errors") if hasattr(t, k)}
            for name, t in (("vehicle", vehicle), ("gcs", gcs))}
        counters["duration_s"] = clock.now()
    return counters


def format_counters(c: dict[str, Any]) -> str:
    """Human-readable summary of the relay's counters."""
    lines = [f"link {c['profile']} ({c['duplex']} duplex), {c['duration_s']:.1f} s, "
             f"vehicle {c['vehicle']} <-> gcs {c['gcs']}"]
    keys = ("sent", "delivered", "dropped_loss", "dropped_queue", "dropped_outage", "corrupted",
            "duplicated", "reordered", "queued_peak", "bytes_sent", "bytes_delivered")
    lines.append(f"{'':16s}{'uplink':>12s}{'downlink':>12s}")
    for k in keys:
        lines.append(f"{k:16s}{c['uplink'][k]:>12}{c['downlink'][k]:>12}")
    for q in ("p50", "p99"):
        vals = [c[d]["latency_ms"][q] for d in ("uplink", "downlink")]
        txt = ["-" if v is None else f"{v:.2f}" for v in vals]
        lines.append(f"{'latency ' + q + ' ms':16s}{txt[0]:>12s}{txt[1]:>12s}")
    return "\n".join(lines)


def link(
    profile: str = typer.Option(DEFAULT_PROFILE, "--profile",
                                help="profile name in configs/links/ or a YAML path"),
    vehicle: str = typer.Option(..., "--vehicle", help="transport facing the vehicle, "
                                "e.g. udpin:127.0.0.1:14560"),
    gcs: str = typer.Option(..., "--gcs", help="transport facing the ground station, "
                            "e.g. udpout:127.0.0.1:14550"),
    as_json: bool = typer.Option(False, "--json", help="print the counters as one JSON object"),
    seed: int = typer.Option(0, "--seed", help="seed of the link's random draws"),
    tlog: Path = typer.Option(None, "--tlog", help="record delivered frames to this .tlog"),
    outage_at: float = typer.Option(None, "--outage-at",
                                    help="move the profile's outages to start at SECONDS"),
) -> None:
    """Relay MAVLink between a vehicle and a GCS through the emulated link until SIGINT/SIGTERM."""

    from core.limits import check_seed
    from core.outputs import check_output_file

    check_seed("--seed", seed)
    check_output_file(tlog, "--tlog")
    link_profile = build_profile(profile, outage_at)
    stop = {"flag": False}

    def on_signal(signum: int, frame: object) -> None:
        stop["flag"] = True

    wake_r, wake_w = socket.socketpair()
    wake_r.setblocking(False)
    wake_w.setblocking(False)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    old_wakeup = signal.set_wakeup_fd(wake_w.fileno(), warn_on_full_buffer=False)
    try:
        counters = relay(
            link_profile, vehicle, gcs, seed, lambda: stop["flag"], wake_fds=[wake_r.fileno()],
            tlog_path=tlog,
            on_ready=lambda: print(f"gcs link: profile {link_profile.name}, vehicle {vehicle} "
                                   f"<-> gcs {gcs}, ready", file=sys.stderr, flush=True))
    finally:
        signal.set_wakeup_fd(old_wakeup)
        for s, handler in old.items():
            signal.signal(s, handler)
        wake_r.close()
        wake_w.close()
    if as_json:
        print(json.dumps(counters), flush=True)
    else:
        print(format_counters(counters), flush=True)
