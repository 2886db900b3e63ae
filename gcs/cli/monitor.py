"""``gcs monitor`` and ``gcs zenoh-router``: the telemetry seen from another zenoh session
(``gcs.telemetry.monitor``)."""

from __future__ import annotations

import sys
from pathlib import Path

import typer


def _zenoh_options(role, config: Path | None, connect: list[str] | None,
                   listen: list[str] | None, mode: str | None = None):
    from links.zenoh_session import ZenohOptions

    return ZenohOptions.from_cli(role, config_file=config, connect=connect, listen=listen,
                                 mode=mode)


def monitor(
    key: list[str] | None = typer.Option(
        None, "--key", help="key expression to subscribe to (repeatable); default "
        "fnn-gcs/** and mavlink/*/*/*"),
    zenoh_connect: list[str] | None = typer.Option(
        None, "--zenoh-connect", help="endpoint to connect to (repeatable; default "
        "the loopback endpoint of links.zenoh_session unless --zenoh-listen/--zenoh-config "
        "name endpoints)"),
    zenoh_listen: list[str] | None = typer.Option(
        None, "--zenoh-listen", help="endpoint to listen on (repeatable; default none)"),
    zenoh_config: Path | None = typer.Option(
        None, "--zenoh-config", help="zenoh JSON5 config file (merged over the safe defaults)"),
    zenoh_mode: str | None = typer.Option(None, "--zenoh-mode", help="peer, client or router"),
    count: int | None = typer.Option(None, "--count", min=1, help="exit after N samples"),
    as_json: bool = typer.Option(False, "--json", help="print samples as JSON lines"),
    timeout_s: float | None = typer.Option(
        None, "--timeout-s", help="give up after this many seconds (exit 1 if --count unmet)"),
    window_s: float = typer.Option(2.0, "--window-s", help="message-rate window, seconds"),
    rerun: str | None = typer.Option(None, "--rerun", help="bridge every vehicle's state, link "
                                     "and mission to Rerun: spawn, serve or save:FILE.rrd"),
) -> None:
    """Live view of the ground station's telemetry on zenoh (or JSON lines with --json)."""
    from core.limits import check_duration
    from gcs.telemetry.monitor import DEFAULT_KEYS, run_monitor
    from links.zenoh_session import Role

    check_duration("--window-s", window_s)
    check_duration("--timeout-s", timeout_s)
    options = _zenoh_options(Role.MONITOR, zenoh_config, zenoh_connect, zenoh_listen, zenoh_mode)
    if rerun is not None:  # gcs.viz: zenoh -> Rerun (docs/VIEW.md)
        from gcs.viz.monitor_bridge import monitor_rerun

        monitor_rerun(options, rerun, count=count, timeout_s=timeout_s)
        return
    keys = tuple(key) if key else DEFAULT_KEYS
    handled = run_monitor(options, keys, count=count, as_json=as_json, timeout_s=timeout_s,
                          window_s=window_s)
    if count is not None and handled < count:
        print(f"gcs monitor: {handled} of {count} samples received", file=sys.stderr)
        raise typer.Exit(1)


def zenoh_router(
    zenoh_listen: list[str] | None = typer.Option(
        None, "--listen", "--zenoh-listen",
        help="endpoint to listen on (repeatable; default the loopback endpoint of "
        "links.zenoh_session)"),
    zenoh_connect: list[str] | None = typer.Option(
        None, "--connect", "--zenoh-connect", help="other routers to connect to (repeatable)"),
    zenoh_config: Path | None = typer.Option(
        None, "--zenoh-config", help="zenoh JSON5 config file (merged over the safe defaults)"),
    duration_s: float | None = typer.Option(
        None, "--duration-s", help="exit after this many seconds (default: until Ctrl-C)"),
) -> None:
    """A zenoh router (a Python session in router mode) linking ground stations and monitors."""
    from core.limits import check_duration
    from gcs.telemetry.monitor import stop_on_sigterm
    from links.clock import RealTimeClock
    from links.zenoh_session import Role, open_session

    check_duration("--duration-s", duration_s)
    options = _zenoh_options(Role.ROUTER, zenoh_config, zenoh_connect, zenoh_listen, "router")
    clock = RealTimeClock()
    with stop_on_sigterm() as stop, open_session(options) as session:
        from links.zenoh_session import resolve

        listen = resolve(options)["listen"]["endpoints"]
        print(f"gcs zenoh-router {session.zid()} listening on {', '.join(listen) or '-'}",
              file=sys.stderr, flush=True)
        end = None if duration_s is None else clock.now() + duration_s
        try:
            while not stop.is_set():
                if end is not None:
                    remaining = end - clock.now()
                    if remaining <= 0:
                        break
                    stop.wait(min(remaining, 1.0))
                else:
                    stop.wait(1.0)
        except KeyboardInterrupt:
            pass
