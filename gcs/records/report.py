"""Markdown reports over run directories (``gcs report DIR…``).

One table row per run (what was flown, then the metrics of :mod:`gcs.records.metrics`),
then a section per run linking its plots.  Runs without plots but with a time series and a
mission that :func:`gcs.ground.mission.load_mission` can find get their plots drawn on the way.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from gcs.errors import BadInputError
from gcs.records.rundir import RunDirError, read_metrics_json

log = logging.getLogger(__name__)

REPORT_MD = "report.md"

#: (metrics.json key, column header, decimals)
RUN_COLUMNS: tuple[tuple[str, str], ...] = (
    ("mission", "mission"), ("controller", "controller"), ("mode", "mode"),
    ("plant", "plant"), ("link", "link"), ("seed", "seed"),
)
METRIC_COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("completed", "completed", 0),
    ("crashed", "crashed", 0),
    ("arrival_time_s", "arrival s", 2),
    ("arrival_error_m", "arrival error m", 3),
    ("cross_track_rms_m", "cross-track RMS m", 3),
    ("cross_track_max_m", "cross-track max m", 3),
    ("altitude_rms_m", "altitude RMS m", 3),
    ("altitude_max_dev_m", "altitude max dev m", 3),
    ("speed_rms_error_mps", "speed RMS error m/s", 3),
    ("cruise_speed_mean_mps", "cruise speed m/s", 2),
    ("max_tilt_deg", "max tilt deg", 1),
)


@dataclass(frozen=True)
class RunSummary:
    path: Path
    run: dict
    metrics: dict

    @property
    def name(self) -> str:
        return self.path.name


def load_runs(dirs: Sequence[str | Path]) -> list[RunSummary]:
    """Read every run directory; :class:`RunDirError` (exit 2) names the first bad one."""
    if not dirs:
        raise BadInputError("report: give at least one run directory")
    runs = []
    for d in dirs:
        p = Path(d)
        data = read_metrics_json(p)
        runs.append(RunSummary(p, data["run"], data["metrics"]))
    return runs


def default_report_path(dirs: Sequence[str | Path]) -> Path:
    """``DIR/report.md`` for one run, else ``report.md`` in the runs' common parent."""
    paths = [Path(d).resolve() for d in dirs]
    if len(paths) == 1:
        return paths[0] / REPORT_MD
    return Path(os.path.commonpath(paths)) / REPORT_MD


def _cell(value, decimals: int) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int | float):
        if isinstance(value, float) and not math.isfinite(value):
            return "–"
        return f"{value:.{decimals}f}" if isinstance(value, float) else str(value)
    return str(value).replace("|", "\\|")


def ensure_plots(run: RunSummary) -> list[Path]:
    """The run's plot files, drawing them first when missing and possible."""
    from gcs.records.plots import PLOT_FILES

    files = [run.path / f for f in PLOT_FILES]
    if all(f.is_file() for f in files):
        return files
    mission_ref = run.run.get("mission_path") or run.run.get("mission")
    has_series = any((run.path / n).is_file() for n in ("timeseries.csv", "timeseries.parquet"))
    if mission_ref and has_series:
        try:
            from gcs.ground.mission import load_mission
            from gcs.records.plots import plot_flight
            from gcs.records.rundir import read_timeseries

            mission = load_mission(mission_ref)
            plot_flight(read_timeseries(run.path, mission.ground_down_m), mission, run.path,
                        title=f"{run.name}")
        except (BadInputError, RunDirError, OSError, ValueError) as exc:
            log.warning("%s: no plots drawn: %s", run.path, exc)
    return [f for f in files if f.is_file()]


def render_report(runs: Sequence[RunSummary], report_path: str | Path,
                  draw_missing_plots: bool = True) -> str:
    """The Markdown text of the report that will live at ``report_path``."""
    base = Path(report_path).resolve().parent
    head = ["run"] + [h for _, h in RUN_COLUMNS] + [h for _, h, _ in METRIC_COLUMNS]
    lines = ["# Flight report", "",
             f"{len(runs)} run{'s' if len(runs) != 1 else ''}. Metrics as defined in "
             "`gcs/records/metrics.py` (docs/MISSIONS.md); times from the first leg's start.", "",
             "| " + " | ".join(head) + " |",
             "|" + "|".join("---" if i < 1 + len(RUN_COLUMNS) else "---:"
                            for i in range(len(head))) + "|"]

    def rel(p: Path) -> str:
        return Path(os.path.relpath(p.resolve(), base)).as_posix()

    for r in runs:
        cells = [f"[{r.name}]({rel(r.path)})"]
        cells += [_cell(r.run.get(k), 0) for k, _ in RUN_COLUMNS]
        cells += [_cell(r.metrics.get(k), dec) for k, _, dec in METRIC_COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    for r in runs:
        lines += [f"## {r.name}", ""]
        desc = ", ".join(f"{k} {r.run[k]}" for k, _ in RUN_COLUMNS
                         if r.run.get(k) not in (None, ""))
        if desc:
            lines += [desc, ""]
        plots = ensure_plots(r) if draw_missing_plots else [
            p for p in (r.path / "flight.png", r.path / "motors.png") if p.is_file()]
        if not plots:
            lines += ["(no plots)", ""]
        for p in plots:
            lines += [f"![{r.name} {p.stem}]({rel(p)})", ""]
        from gcs.viz.cli import report_lines  # gcs.viz: the 3-D replay

        lines += report_lines(r.path, rel, draw_missing_plots)
    return "\n".join(lines)


def write_report(dirs: Sequence[str | Path], out: str | Path | None = None,
                 draw_missing_plots: bool = True) -> Path:
    """Render the report of ``dirs`` to ``out`` (default :func:`default_report_path`)."""
    runs = load_runs(dirs)
    path = Path(out) if out is not None else default_report_path(dirs)
    return write_markdown(path, render_report(runs, path, draw_missing_plots))


def write_markdown(path: Path, text: str) -> Path:
    """Write a report page (parents created); a path that cannot be written is bad input
    naming ``--out``."""
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise BadInputError(f"--out {path}: cannot write: {exc.strerror or exc}") from None
    return path
