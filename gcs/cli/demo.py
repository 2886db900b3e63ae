"""``gcs demo``: the seed's chapter 8 missions on the embedded SITL, and their report."""

from __future__ import annotations

from pathlib import Path

import typer


def demo(
    out: str = typer.Option("runs/demo", "--out", help="where the runs and report.md go"),
    controller: str | None = typer.Option(None, "--controller",
                                          help="default: the best available"),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Fly the seed's seven chapter 8 missions on the embedded SITL and write a report."""
    from gcs.studies.demo import run_demo

    run_demo(Path(out), controller, quiet)
