"""``gcs latency``: TIMESYNC round trip and command-to-effect through the link
(gcs/studies/latency.py).

Without ``--connect`` an embedded vehicle (``gcs sitl``'s, with ``OnboardPid``) runs behind the
link emulator with ``--profile``, in lockstep on a ``SimClock`` (exact and fast) or with
``--realtime`` on the wall clock.  With ``--connect URL`` the vehicle is elsewhere (e.g. ``gcs
sitl`` behind a ``gcs link`` relay); ``--profile`` then only gives the expected round trip.
"""

from __future__ import annotations

import json

import typer

from gcs.cli.link import DEFAULT_PROFILE
from gcs.errors import BadInputError


def _row(label: str, s: dict | None) -> list[str]:
    if s is None:
        return [label] + ["-"] * 7

    def f(v):
        return "-" if v is None else f"{v:.2f}"

    return [label, f"{s['answered']}/{s['sent']}", f"{100 * s['loss']:.1f} %", f(s["min"]),
            f(s["p50"]), f(s["p90"]), f(s["p99"]), f(s["max"])]


def print_table(result) -> None:
    from rich.console import Console
    from rich.table import Table

    d = result.to_dict()
    where = d["url"] or f"embedded vehicle, {d['mode']}"
    table = Table(title=f"gcs latency: {where}, profile {d['profile']}, "
                        f"{d['count']} requests at {d['rate_hz']:g} Hz")
    for col in ("measurement", "answered", "loss", "min ms", "p50 ms", "p90 ms", "p99 ms",
                "max ms"):
        table.add_column(col, justify="left" if col == "measurement" else "right")
    table.add_row(*_row("TIMESYNC RTT", d["timesync_rtt_ms"]))
    if d["command_effect_ms"] is not None:
        table.add_row(*_row("setpoint->effect", d["command_effect_ms"]))
    console = Console()
    console.print(table)
    exp = d["timesync_expected_idle_ms"]
    if exp is not None:
        console.print(f"profile's round trip on an idle channel ({exp['up_bytes']} B up, "
                      f"{exp['down_bytes']} B down): {exp['min']:.2f} .. {exp['max']:.2f} ms, "
                      f"median {exp['p50']:.2f} ms (measured p50 - that: "
                      f"{d['timesync_p50_minus_expected_ms']:+.2f} ms)")
    if d["status_rate_hz"] is not None:
        console.print(f"ACTUATOR_OUTPUT_STATUS seen at {d['status_rate_hz']:.1f} Hz: "
                      "command-to-effect includes up to one status period of waiting")


def latency(
    profile: str = typer.Option(DEFAULT_PROFILE, "--profile",
                                help="link profile (configs/links/ name or YAML path); with "
                                     "--connect only for the expected figures"),
    count: int = typer.Option(50, "--count", help="requests per measurement"),
    connect: str = typer.Option(None, "--connect",
                                help="vehicle transport URL (real time), e.g. "
                                     "udpin:127.0.0.1:14550; default: embedded vehicle"),
    rate_hz: float = typer.Option(5.0, "--rate-hz", help="request rate (gaps 0.8..1.2 / rate)"),
    seed: int = typer.Option(0, "--seed", help="seed of the link, vehicle and request timing"),
    as_json: bool = typer.Option(False, "--json", help="one JSON object on the last line"),
    realtime: bool = typer.Option(False, "--realtime",
                                  help="embedded vehicle on the wall clock instead of lockstep"),
    latency_ms: float = typer.Option(None, "--latency-ms",
                                     help="override: round trip X ms split evenly, no jitter "
                                          "(exactly X with --profile ideal)"),
    timeout_s: float = typer.Option(1.0, "--timeout-s",
                                    help="a request unanswered after this is lost"),
    timesync_only: bool = typer.Option(False, "--timesync-only",
                                       help="skip the command-to-effect test (no arming)"),
    setup_timeout_s: float = typer.Option(10.0, "--setup-timeout-s",
                                          help="wait for the vehicle / arming this long"),
    signing_key: str = typer.Option(None, "--signing-key",
                                    help="with --connect: the vehicle's MAVLink 2 key, 64 hex "
                                         "digits"),
) -> None:
    """Measure the TIMESYNC round trip and the setpoint-to-telemetry loop through the link."""
    from gcs.studies.latency import LatencyConfig, run_connect, run_embedded, with_fixed_latency
    from links.clock import RealTimeClock, SimClock
    from links.profiles import load_profile

    config = LatencyConfig(count=count, rate_hz=rate_hz, timeout_s=timeout_s,
                           command=not timesync_only, setup_timeout_s=setup_timeout_s,
                           seed=seed)
    link_profile = load_profile(profile)
    if latency_ms is not None:
        link_profile = with_fixed_latency(link_profile, latency_ms)
    from gcs.flight.sitl import parse_signing_key

    key = parse_signing_key(signing_key)
    if key is not None and connect is None:
        raise BadInputError("--signing-key: only with --connect")
    if connect is not None:
        result = run_connect(connect, config, link_profile, signing_key=key)
    else:
        clock = RealTimeClock() if realtime else SimClock()
        result = run_embedded(link_profile, config, clock)
    if as_json:
        print(json.dumps(result.to_dict()), flush=True)
    else:
        print_table(result)
