"""``gcs report DIR... [--out FILE]``: a Markdown report over run directories."""

from __future__ import annotations

from pathlib import Path

import typer


def report(
    dirs: list[Path] = typer.Argument(..., help="run directories (each with metrics.json)"),
    out: Path = typer.Option(None, "--out", help="report file (default DIR/report.md, or "
                             "report.md in the runs' common parent)"),
    plots: bool = typer.Option(True, "--plots/--no-plots",
                               help="draw missing plots from each run's time series"),
) -> None:
    """Render a metrics table across runs, with their plots linked (or, given one ``gcs
    sweep`` output directory, the sweep's curves)."""
    from gcs.records.report import write_report
    from gcs.studies.sweep import is_sweep_dir

    if len(dirs) == 1 and is_sweep_dir(dirs[0]):
        from gcs.studies.sweep_report import write_sweep_report

        print(write_sweep_report(dirs[0], out))
        return
    path = write_report(dirs, out, draw_missing_plots=plots)
    print(path)
