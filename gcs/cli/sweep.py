"""``gcs sweep SPEC.yaml``: fly a grid of lockstep runs in parallel into one Parquet table."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from gcs.errors import GcsError


def sweep_command(
    spec_file: Path = typer.Argument(..., help="a sweep spec (configs/sweeps/*.yaml)"),
    executor: str = typer.Option("local", "--executor",
                                 help="local (a process pool) or dask://HOST:PORT"),
    workers: int | None = typer.Option(None, "--workers",
                                       help="local pool size (default: all cores)"),
    out: Path | None = typer.Option(None, "--out", help="output directory "
                                    "(default runs/sweeps/<spec name>)"),
    resume: bool = typer.Option(False, "--resume", help="skip the runs already in --out"),
    only: list[str] | None = typer.Option(None, "--only", help="restrict the grid: "
                                          "KEY=VALUE[,VALUE…] (repeatable), e.g. "
                                          "controller=pid seed=0"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress output"),
) -> None:
    """Run SPEC_FILE's grid; results in OUT/results/*.parquet (see docs/SWEEPS.md)."""
    from gcs.extras import require_extra
    from gcs.studies.sweep import (
        check_controllers,
        load_spec,
        parse_executor,
        parse_filters,
        run_sweep,
    )

    if parse_executor(executor)[0] == "dask":  # before anything is written
        require_extra("distributed", "dask", "--executor dask://")
    spec = load_spec(spec_file)
    filters = parse_filters(only or [])
    base_dir = spec_file.resolve().parent
    # check only the controllers the (filtered) grid flies
    wanted = filters.get("controller")
    sub = spec if not wanted else spec.model_copy(update={"controllers": tuple(
        c for c in spec.controllers if c in wanted) or spec.controllers})
    check_controllers(sub, str(spec_file), base_dir)
    out_dir = out if out is not None else Path("runs") / "sweeps" / spec.name
    progress = _Progress(quiet)
    try:
        summary = run_sweep(spec, out_dir, executor=executor, workers=workers, resume=resume,
                            filters=filters, source=str(spec_file), base_dir=base_dir,
                            on_start=progress.start, on_result=progress.update)
    finally:
        progress.stop()
    if not quiet:
        print(f"{summary.out_dir}: {summary.ran} run(s) flown, {summary.skipped} already "
              f"there, {summary.errors} error(s); {summary.total} in the grid")
    if summary.errors:
        raise GcsError(f"{summary.errors} run(s) raised; see the error column of "
                       f"{summary.out_dir}/results")


class _Progress:
    """A rich progress bar with the ETA on a terminal; one plain line per run otherwise."""

    def __init__(self, quiet: bool) -> None:
        self.quiet = quiet
        self._bar = None
        self._task = None
        self._total = 0

    def start(self, pending: int, total: int) -> None:
        self._total = pending
        if self.quiet:
            return
        from rich.console import Console

        console = Console(file=sys.stdout)
        if total > pending:
            print(f"resuming: {total - pending} of {total} run(s) already done", flush=True)
        if not console.is_terminal:
            return
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        self._bar = Progress(TextColumn("[bold]sweep"), BarColumn(), MofNCompleteColumn(),
                             TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                             console=console)
        self._bar.start()
        self._task = self._bar.add_task("sweep", total=pending)

    def update(self, row: dict, done: int, pending: int) -> None:
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(self._task, completed=done)
            return
        status = "error" if row.get("error") else (
            "completed" if row.get("completed") else
            "crashed" if row.get("crashed") else "not completed")
        print(f"[{done}/{pending}] {row['run_id']} {row['controller']} {row['mode']} "
              f"{row['mission']} latency_ms={row['latency_ms']} seed={row['seed']}: {status}",
              flush=True)

    def stop(self) -> None:
        if self._bar is not None:
            self._bar.stop()
            self._bar = None
