"""``gcs status`` and ``gcs params list|get|set`` against a running vehicle."""

from __future__ import annotations

import json
import math

import typer

from gcs.errors import BadInputError

params_app = typer.Typer(rich_markup_mode=None, help="Read and set a running vehicle's parameters.",
                         no_args_is_help=True)

CONNECT_HELP = "the vehicle's MAVLink URL, e.g. udpin:127.0.0.1:14550"
KEY_HELP = "the vehicle's MAVLink 2 signing key, 64 hex digits"
#: the longest --timeout-s
MAX_TIMEOUT_S = 3600.0


def _key(text: str | None) -> bytes | None:
    from gcs.flight.sitl import parse_signing_key

    return parse_signing_key(text)


def _timeout(timeout_s: float) -> float:
    if not (math.isfinite(timeout_s) and 0 < timeout_s <= MAX_TIMEOUT_S):
        raise BadInputError(f"--timeout-s: must be in (0, {MAX_TIMEOUT_S:g}], got {timeout_s}")
    return timeout_s


def _client(connect: str, timeout_s: float, signing_key: str | None):
    """The checked ``--connect`` / ``--timeout-s`` / ``--signing-key`` as a VehicleClient."""
    from gcs.ground.client import VehicleClient

    return VehicleClient(connect, timeout_s=_timeout(timeout_s), signing_key=_key(signing_key))


def status(
    connect: str = typer.Option(..., "--connect", help=CONNECT_HELP),
    timeout_s: float = typer.Option(5.0, "--timeout-s"),
    signing_key: str = typer.Option(None, "--signing-key", help=KEY_HELP),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """Heartbeat, arming, mode and message rates of a running vehicle."""
    with _client(connect, timeout_s, signing_key) as c:
        s = c.status()
    d = {"system_id": s.system_id, "component_id": s.component_id, "armed": s.armed,
         "custom_mode": s.custom_mode, "px4_main_mode": (s.custom_mode >> 16) & 0xFF,
         "autopilot": s.autopilot, "type": s.vehicle_type, "system_status": s.system_status,
         "message_rates_hz": s.messages}
    if as_json:
        print(json.dumps(d))
        return
    print(f"vehicle {s.system_id}/{s.component_id}: {'ARMED' if s.armed else 'disarmed'}, "
          f"PX4 main mode {d['px4_main_mode']}, status {s.system_status}")
    for k, v in s.messages.items():
        print(f"  {k:24s} {v:6.1f} Hz")


@params_app.command("list")
def params_list(
    connect: str = typer.Option(..., "--connect", help=CONNECT_HELP),
    timeout_s: float = typer.Option(5.0, "--timeout-s"),
    signing_key: str = typer.Option(None, "--signing-key", help=KEY_HELP),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """Every parameter of the vehicle."""
    with _client(connect, timeout_s, signing_key) as c:
        values = c.params()
    if as_json:
        print(json.dumps(values))
    else:
        for k in sorted(values):
            print(f"{k:16s} {values[k]:g}")


@params_app.command("get")
def params_get(
    name: str = typer.Argument(...),
    connect: str = typer.Option(..., "--connect", help=CONNECT_HELP),
    timeout_s: float = typer.Option(5.0, "--timeout-s"),
    signing_key: str = typer.Option(None, "--signing-key", help=KEY_HELP),
) -> None:
    """One parameter's value."""
    _check_name(name)
    with _client(connect, timeout_s, signing_key) as c:
        print(f"{name} {c.get(name):g}")


@params_app.command("set")
def params_set(
    name: str = typer.Argument(...),
    value: float = typer.Argument(...),
    connect: str = typer.Option(..., "--connect", help=CONNECT_HELP),
    timeout_s: float = typer.Option(5.0, "--timeout-s"),
    signing_key: str = typer.Option(None, "--signing-key", help=KEY_HELP),
) -> None:
    """Set a parameter; prints the value the vehicle confirms."""
    _check_name(name)
    if not math.isfinite(value):
        raise BadInputError(f"value: must be a finite number, got {value}")
    with _client(connect, timeout_s, signing_key) as c:
        print(f"{name} {c.set(name, value):g}")


def _check_name(name: str) -> None:
    if not name or len(name) > 16 or not name.isascii():
        raise BadInputError(f"parameter name: 1..16 ASCII characters, got {name!r}")
