"""The ``gcs`` command line: the composition root of the project.

One module per command (``gcs/cli/<command>.py``), registered here.  A command module imports
only typer, the standard library and ``core`` at its top; what a command needs (the plant, the
controllers, zenoh, matplotlib...) it imports inside its function, so ``gcs --help`` and a
command's ``--help`` load none of it.

Errors that mean bad input (``gcs.errors.BAD_INPUT_ERRORS``, and the domains' configuration
errors of :data:`DOMAIN_BAD_INPUT`) print one line and exit 2; anything else unexpected exits 1.
"""

from __future__ import annotations

import logging
import sys

import typer

from gcs import errors as gcs_errors
from gcs.cli import (
    bench,
    demo,
    evaluate,
    fly,
    fly_swarm,
    latency,
    link,
    monitor,
    plant,
    report,
    sitl,
    sweep,
    train,
    vehicle,
)

#: (module, exception) pairs of the domains' bad-input errors.  A module that was never
#: imported cannot have raised its error, so ``main`` looks them up in ``sys.modules`` only and
#: imports nothing for them.
DOMAIN_BAD_INPUT: tuple[tuple[str, str], ...] = (
    ("fnn.pid", "PidConfigError"),
    ("fnn.flight", "WeightsFileError"),
    ("fnn.hierarchy", "HierarchyConfigError"),
    ("fnn.memberships", "MembershipError"),
    ("fnn.rules", "RuleTableError"),
    ("links.errors", "LinkConfigError"),
    ("links.errors", "TlogFormatError"),
    ("links.zenoh_session", "ZenohConfigError"),
)

app = typer.Typer(
    name="gcs",
    help="fnn-gcs: ground station, SITL quad-rotor and emulated link.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode=None,  # click's plain help: rendering it with rich costs ~0.13 s
)
app.add_typer(plant.app, name="plant")
app.add_typer(bench.app, name="bench")
app.command("fly")(fly.fly_command)
app.command("fly-swarm")(fly_swarm.fly_swarm_command)
app.command("link")(link.link)
app.command("latency")(latency.latency)
app.command("status")(vehicle.status)
app.add_typer(vehicle.params_app, name="params")
app.command("report")(report.report)
app.command("sitl")(sitl.sitl)
app.command("monitor")(monitor.monitor)
app.command("zenoh-router")(monitor.zenoh_router)
app.command("train")(train.train)
app.command("eval")(evaluate.eval_command)
app.command("sweep")(sweep.sweep_command)
app.command("demo")(demo.demo)


def bad_input_types() -> tuple[type[BaseException], ...]:
    """Every exception type that currently means bad input (exit 2)."""
    types = list(gcs_errors.BAD_INPUT_ERRORS)
    for module, name in DOMAIN_BAD_INPUT:
        mod = sys.modules.get(module)
        if mod is not None and isinstance(getattr(mod, name, None), type):
            types.append(getattr(mod, name))
    return tuple(types)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``gcs`` console script."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        app(args=argv, standalone_mode=False)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("gcs: aborted", file=sys.stderr)
        return 1
    except Exception as exc:
        if isinstance(exc, bad_input_types()):
            print(f"gcs: error: {exc}", file=sys.stderr)
            return 2
        if isinstance(exc, gcs_errors.GcsError):
            print(f"gcs: error: {exc}", file=sys.stderr)
            return 1
        # typer's (vendored click) usage errors carry their own message and exit code (2)
        if hasattr(exc, "format_message") and isinstance(getattr(exc, "exit_code", None), int):
            print(f"gcs: error: {exc.format_message()}".splitlines()[0], file=sys.stderr)
            return exc.exit_code
        raise
    return 0


__all__ = ["app", "bad_input_types", "main"]
