"""The ``gcs`` command line: the composition root of the project.

One module per command (``gcs/cli/<command>.py``), registered here (``full_app``, built on first
use: ``gcs fly`` parses with its command alone, ``_app_for``).  A command module imports
only typer, the standard library and ``core`` at its top; what a command needs (the plant, the
controllers, zenoh, matplotlib...) it imports inside its function, so ``gcs --help`` and a
command's ``--help`` load none of it.

Errors that mean bad input (``core.errors.BAD_INPUT_ERRORS``: every domain's bad-input error
subclasses ``core.errors.BadInput``) print one line and exit 2; anything else unexpected exits 1.
"""

from __future__ import annotations

import atexit
import gc
import logging
import os
import sys
import threading

#: the variables OpenBLAS reads for its thread count (in this order)
BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "GOTO_NUM_THREADS", "OMP_NUM_THREADS")


def _single_thread_blas(argv: list[str]) -> bool:
    """A ``gcs fly`` process (``argv[1] == "fly"``) loads numpy's and scipy's OpenBLAS with one
    thread (``OPENBLAS_NUM_THREADS=1``) unless the user set one of
    ``BLAS_THREAD_VARIABLES``.  Each library otherwise starts a worker thread per extra core
    when it is loaded, which spins ~0.1 s of CPU waiting for work that never comes: the
    flight's BLAS calls are 3- and 4-vectors, which OpenBLAS runs on the calling thread
    whatever the count (``ddot`` below 10 000 elements, ``dgemv`` below 9 216), so the numbers
    are the same; on two cores those threads took 0.17-0.26 s of CPU from the process
    (docs/BENCHMARKS.md, "Issue 10, item 5: session 5").  Must run before numpy is imported;
    the process's children (the plots, the replay) inherit the variable."""
    if argv[1:2] != ["fly"] or any(v in os.environ for v in BLAS_THREAD_VARIABLES):
        return False
    os.environ["OPENBLAS_NUM_THREADS"] = "1"
    return True


_single_thread_blas(sys.argv)  # before the imports below bring numpy in

import typer  # noqa: E402

from core.errors import BAD_INPUT_ERRORS  # noqa: E402
from gcs import errors as gcs_errors  # noqa: E402
from gcs.cli import fly  # noqa: E402

_APP_SETTINGS = dict(
    name="gcs",
    help="fnn-gcs: ground station, SITL quad-rotor and emulated link.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    rich_markup_mode=None,  # click's plain help: rendering it with rich costs ~0.13 s
)
_APP: typer.Typer | None = None


def full_app() -> typer.Typer:
    """The ``gcs`` app with every command (``gcs.cli.app``), built on first use: its command
    modules are imported then, not by ``gcs fly`` (which parses with ``_app_for``)."""
    global _APP
    if _APP is not None:
        return _APP
    from gcs.cli import (
        bench,
        demo,
        evaluate,
        fly_swarm,
        latency,
        link,
        monitor,
        plant,
        replay,
        report,
        sitl,
        sweep,
        train,
        vehicle,
    )

    app = typer.Typer(**_APP_SETTINGS)
    app.add_typer(plant.app, name="plant")
    app.add_typer(bench.app, name="bench")
    app.command("fly")(fly.fly_command)
    app.command("fly-swarm")(fly_swarm.fly_swarm_command)
    app.command("link")(link.link)
    app.command("latency")(latency.latency)
    app.command("status")(vehicle.status)
    app.add_typer(vehicle.params_app, name="params")
    app.command("report")(report.report)
    app.command("replay")(replay.replay)
    app.command("sitl")(sitl.sitl)
    app.command("monitor")(monitor.monitor)
    app.command("zenoh-router")(monitor.zenoh_router)
    app.command("train")(train.train)
    app.command("eval")(evaluate.eval_command)
    app.command("sweep")(sweep.sweep_command)
    app.command("demo")(demo.demo)
    _APP = app
    return app


def __getattr__(name: str):
    if name == "app":
        return full_app()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: commands parsed by a group that holds them alone (``_app_for``)
ALONE_COMMANDS = {"fly": fly.fly_command}


def _app_for(args: list[str]) -> typer.Typer:
    """The app that parses ``args``: for a command of ``ALONE_COMMANDS`` a group with that
    command alone (the same parameters, usage line, help and errors), so typer does not build
    the click commands of all the others first (~27 ms of every ``gcs fly`` process), nor
    imports their modules (``full_app``)."""
    callback = ALONE_COMMANDS.get(args[0]) if args else None
    if callback is None:
        return full_app()
    alone = typer.Typer(**_APP_SETTINGS)
    alone.callback()(_no_options)  # a group, as ``app`` is: ``gcs fly ...`` parses the same
    alone.command(args[0])(callback)
    return alone


def _no_options() -> None:
    """fnn-gcs: ground station, SITL quad-rotor and emulated link."""


def _freeze_heap_at_exit() -> None:
    """Collect the garbage once, then freeze what is left: the interpreter's own collections
    while it tears the modules down then skip the heap (numba, pydantic, numpy, the flight's
    objects), which took ~0.7 s of every ``gcs fly`` process (docs/BENCHMARKS.md).  The
    collection first finalizes unreachable objects as a normal exit would."""
    gc.collect()
    gc.freeze()


#: the commands whose process ends through ``_exit_now`` (every file they write is closed
#: before they return: the records, the tlog, metrics.json; the plots and replay children are
#: detached processes)
FAST_EXIT_COMMANDS = frozenset({"fly"})


def _exit_now(code: int) -> None:
    """End the process with ``code`` without tearing the interpreter down: stdout and stderr
    flushed, the ``atexit`` handlers run (logging's, numba's finalizers, a library's flush),
    then ``os._exit``.  The teardown it skips (a full collection of the heap, then every
    module's objects freed one by one) took ~0.2 s of every ``gcs fly`` process under load
    (docs/BENCHMARKS.md); nothing of it reaches a file the command wrote.  Returns (and the
    process ends as usual) when another Python thread is still running or a flush fails."""
    run_exitfuncs = getattr(atexit, "_run_exitfuncs", None)
    if run_exitfuncs is None or threading.active_count() > 1:
        return
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):  # e.g. a closed pipe: let the usual exit report it
        return
    atexit.unregister(_freeze_heap_at_exit)  # no teardown follows: nothing to spare it
    run_exitfuncs()
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    finally:
        os._exit(code)


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``gcs`` console script.  Run as the process's command line (no
    ``argv``), a ``FAST_EXIT_COMMANDS`` command ends the process itself (``_exit_now``)."""
    code = _main(argv)
    if argv is None and sys.argv[1:2] and sys.argv[1] in FAST_EXIT_COMMANDS:
        _exit_now(code)
    return code


def _main(argv: list[str] | None) -> int:
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    # registered on every call, it runs at interpreter exit, before the atexit handlers that
    # were registered earlier (a library's, e.g. logging.shutdown); once is enough
    atexit.unregister(_freeze_heap_at_exit)
    atexit.register(_freeze_heap_at_exit)
    args = sys.argv[1:] if argv is None else list(argv)
    if args and not {"--help", "-h"} & set(args):
        # a first run's numba compile says so on stderr (help needs no numba: not loaded then)
        from core import compile_notice

        compile_notice.install()
    try:
        _app_for(args)(args=args, standalone_mode=False)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("gcs: aborted", file=sys.stderr)
        return 1
    except Exception as exc:
        if isinstance(exc, BAD_INPUT_ERRORS):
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


__all__ = ["app", "main"]
