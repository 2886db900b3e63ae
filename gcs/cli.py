"""The ``gcs`` command line: the composition root of the project.

Each command group lives in its own ``gcs/cmd_*.py`` module and is registered here.  Errors
that mean bad input (``gcs.errors.BAD_INPUT_ERRORS``) print one line and exit 2; anything else
unexpected exits 1.
"""

from __future__ import annotations

import logging
import sys

import typer

from fnn.pid import PidConfigError
from gcs import (
    cmd_bench,
    cmd_fly,
    cmd_latency,
    cmd_link,
    cmd_monitor,
    cmd_plant,
    cmd_report,
    cmd_sitl,
    cmd_sweep,
    cmd_train,
    cmd_vehicle,
    eval_fnn,
    fly_swarm,
)
from gcs import errors as gcs_errors
from gcs.viz import cli as viz_cli

gcs_errors.register_bad_input(PidConfigError)

app = typer.Typer(
    name="gcs",
    help="fnn-gcs: ground station, SITL quad-rotor and emulated link.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)
app.add_typer(cmd_plant.app, name="plant")
app.add_typer(cmd_bench.app, name="bench")
app.command("fly")(cmd_fly.fly_command)
app.command("fly-swarm")(fly_swarm.fly_swarm_command)
app.command("link")(cmd_link.link)
app.command("latency")(cmd_latency.latency)
app.command("status")(cmd_vehicle.status)
app.add_typer(cmd_vehicle.params_app, name="params")
app.command("report")(cmd_report.report)
app.command("sitl")(cmd_sitl.sitl)
app.command("monitor")(cmd_monitor.monitor)
app.command("zenoh-router")(cmd_monitor.zenoh_router)
app.command("train")(cmd_train.train)
app.command("eval")(eval_fnn.eval_command)
app.command("sweep")(cmd_sweep.sweep_command)
app.command("replay")(viz_cli.replay_command)  # gcs.viz


@app.command("demo")
def demo(
    out: str = typer.Option("runs/demo", "--out", help="where the runs and report.md go"),
    controller: str | None = typer.Option(None, "--controller",
                                          help="default: the best available"),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Fly the seed's seven chapter 8 missions on the embedded SITL and write a report."""
    from pathlib import Path

    from gcs.demo import run_demo

    run_demo(Path(out), controller, quiet)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``gcs`` console script."""
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        app(args=argv, standalone_mode=False)
    except gcs_errors.BAD_INPUT_ERRORS as exc:
        print(f"gcs: error: {exc}", file=sys.stderr)
        return 2
    except gcs_errors.GcsError as exc:
        print(f"gcs: error: {exc}", file=sys.stderr)
        return 1
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("gcs: aborted", file=sys.stderr)
        return 1
    except Exception as exc:
        # typer's (vendored click) usage errors carry their own message and exit code (2)
        if hasattr(exc, "format_message") and isinstance(getattr(exc, "exit_code", None), int):
            print(f"gcs: error: {exc.format_message()}".splitlines()[0], file=sys.stderr)
            return exc.exit_code
        raise
    return 0


if __name__ == "__main__":
    sys.exit(main())
