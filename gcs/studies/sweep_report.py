"""The report of a sweep directory (``gcs report OUT`` on a ``gcs sweep`` output).

For every swept parameter ``x`` (other than ``seed``, ``controller`` and ``mode``) and every
metric of :data:`SWEEP_METRICS`, one PNG (matplotlib, Agg) of the metric against ``x``: one
panel per combination of the other swept parameters, one line per controller x mode, the mean
over seeds with the seeds' min..max as a band.  Boolean metrics (``completed``, ``crashed``)
are plotted as the fraction of runs.  ``OUT/report.md`` links them, with a summary table, and,
when ``latency_ms`` is swept, the measured-vs-predicted latency limits of
:mod:`gcs.studies.delay_margin`.
"""

from __future__ import annotations

import itertools
import logging
import math
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from gcs.errors import BadInputError
from gcs.studies.sweep import RESULTS_DIR, read_marker, read_results

log = logging.getLogger(__name__)

REPORT_MD = "report.md"
PLOT_DIR = "plots"
#: (column, label) of the metrics drawn against each swept parameter
SWEEP_METRICS: tuple[tuple[str, str], ...] = (
    ("completed", "completed (fraction of runs)"),
    ("crashed", "crashed (fraction of runs)"),
    ("cross_track_rms_m", "cross-track RMS (m)"),
    ("cross_track_max_m", "cross-track max (m)"),
    ("altitude_rms_m", "altitude RMS (m)"),
    ("arrival_time_s", "arrival time (s)"),
    ("arrival_error_m", "arrival error (m)"),
    ("speed_rms_error_mps", "speed RMS error (m/s)"),
    ("max_tilt_deg", "max tilt (deg)"),
    ("failsafe_events", "failsafe events"),
    ("link.uplink.latency_p50_ms", "uplink latency p50 (ms)"),
    ("link.downlink.latency_p50_ms", "downlink latency p50 (ms)"),
    ("link.uplink.dropped", "uplink frames dropped"),
    ("link.downlink.dropped", "downlink frames dropped"),
)
_LINES = ("controller", "mode")
_NEVER_X = ("seed", "controller", "mode", "sensor_noise")


def _num(v) -> float:
    if v is None:
        return math.nan
    if isinstance(v, bool):
        return float(v)
    try:
        return float(v)
    except (TypeError, ValueError):
        return math.nan


def _label(v) -> str:
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _x_columns(marker: dict, rows: list[dict]) -> list[str]:
    """Swept parameters, as table columns (the motor factor vector becomes its 4 columns)."""
    out = []
    for name in marker.get("swept", []):
        if name in _NEVER_X:
            continue
        if name == "motor_thrust_factor":
            out += [c for c in (f"motor_thrust_factor_{i}" for i in range(1, 5))
                    if len({r.get(c) for r in rows}) > 1]
        elif len({str(r.get(name)) for r in rows}) > 1:  # a filtered sweep may fix an axis
            out.append(name)
    return out


def _x_values(values: Sequence) -> tuple[np.ndarray, list[str] | None]:
    """Numeric positions of x values, and tick labels when they are categorical."""
    uniq = sorted(set(values), key=lambda v: (isinstance(v, str), _num(v), str(v)))
    if all(isinstance(v, int | float) and not isinstance(v, bool) for v in uniq):
        return np.array([float(v) for v in uniq]), None
    return np.arange(len(uniq), dtype=float), [_label(v) for v in uniq]


def _log_axis(values: Sequence[float]) -> bool:
    """A metric over more than two decades, all positive (mm while a vehicle flies, metres
    once it diverges), is drawn on a log axis."""
    vals = np.asarray(values, float)
    vals = vals[np.isfinite(vals)]
    return bool(vals.size and vals.min() > 0 and vals.max() / vals.min() > 100)


def plot_metric(rows: list[dict], x: str, metric: str, label: str, facets: Sequence[str],
                path: Path, title: str = "") -> Path:
    """One PNG: ``metric`` against ``x``, a panel per facet combination, a line per
    controller x mode, the seed spread as a band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    facet_values = [sorted({r.get(f) for r in rows}, key=str) for f in facets]
    combos = list(itertools.product(*facet_values)) or [()]
    n = len(combos)
    ncols = min(n, 2 if n <= 4 else 3)
    nrows = math.ceil(n / ncols)
    fig, axes = plt.subplots(nrows, ncols, figsize=(5.2 * ncols, 3.4 * nrows), squeeze=False,
                             sharex=True)
    xs_all = [r.get(x) for r in rows]
    positions, ticks = _x_values(xs_all)
    uniq = sorted(set(xs_all), key=lambda v: (isinstance(v, str), _num(v), str(v)))
    pos_of = {_label(v): p for v, p in zip(uniq, positions, strict=True)}
    lines = sorted({tuple(r.get(c) for c in _LINES) for r in rows}, key=str)
    log_y = _log_axis([_num(r.get(metric)) for r in rows])
    for k, combo in enumerate(combos):
        ax = axes[k // ncols][k % ncols]
        sub = [r for r in rows if all(r.get(f) == v for f, v in zip(facets, combo, strict=True))]
        for line in lines:
            pts = [r for r in sub if tuple(r.get(c) for c in _LINES) == line]
            if not pts:
                continue
            xv, mean, lo, hi = [], [], [], []
            for v in uniq:
                ys = np.array([_num(r.get(metric)) for r in pts if r.get(x) == v], float)
                ys = ys[np.isfinite(ys)]
                if ys.size == 0:
                    continue
                xv.append(pos_of[_label(v)])
                mean.append(ys.mean())
                lo.append(ys.min())
                hi.append(ys.max())
            if not xv:
                continue
            (h,) = ax.plot(xv, mean, marker="o", ms=3, label=" / ".join(map(str, line)))
            ax.fill_between(xv, lo, hi, color=h.get_color(), alpha=0.2, linewidth=0)
        ax.set_title(", ".join(f"{f}={_label(v)}" for f, v in zip(facets, combo, strict=True))
                     or title, fontsize=9)
        ax.grid(True, alpha=0.3)
        if log_y:
            ax.set_yscale("log")
        if ticks is not None:
            ax.set_xticks(positions, ticks)
        if k % ncols == 0:
            ax.set_ylabel(label)
        if k // ncols == nrows - 1:
            ax.set_xlabel(x)
    for k in range(n, nrows * ncols):
        axes[k // ncols][k % ncols].set_visible(False)
    handles, labels = axes[0][0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper center", ncol=min(len(labels), 4), fontsize=8,
                   bbox_to_anchor=(0.5, 1.0))
    fig.suptitle(title, y=1.04 if handles else 1.0, fontsize=10)
    fig.tight_layout(rect=(0, 0, 1, 0.93 if handles else 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90, bbox_inches="tight")
    plt.close(fig)
    return path


def _summary_table(rows: list[dict], group: Sequence[str]) -> list[str]:
    head = list(group) + ["runs", "completed", "crashed", "errors", "cross-track RMS m (mean)"]
    lines = ["| " + " | ".join(head) + " |",
             "|" + "|".join(["---"] * len(group) + ["---:"] * 5) + "|"]
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(r.get(g) for g in group), []).append(r)
    for key in sorted(groups, key=str):
        g = groups[key]
        ct = np.array([_num(r.get("cross_track_rms_m")) for r in g])
        ct = ct[np.isfinite(ct)]
        cells = [_label(v) for v in key] + [
            str(len(g)), str(sum(bool(r.get("completed")) for r in g)),
            str(sum(bool(r.get("crashed")) for r in g)),
            str(sum(r.get("error") is not None for r in g)),
            f"{ct.mean():.3f}" if ct.size else "–"]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def render_sweep_report(out_dir: str | Path, report_path: str | Path | None = None
                        ) -> tuple[str, list[Path]]:
    """Draw the plots of a sweep; return the Markdown text and the PNGs written."""
    from gcs.studies.delay_margin import study_table, study_table_markdown

    out = Path(out_dir)
    marker = read_marker(out)
    rows = read_results(out).to_pylist()
    if not rows:
        raise BadInputError(f"{out}: the sweep has no finished runs yet")
    report_path = Path(report_path) if report_path else out / REPORT_MD
    base = report_path.resolve().parent
    xs = _x_columns(marker, rows)
    spec = marker.get("spec", {})
    lines = [f"# Sweep `{spec.get('name', out.name)}`", "",
             spec.get("description", ""), "",
             f"{len(rows)} of {marker.get('runs', '?')} runs in the table "
             f"(`{RESULTS_DIR}/`); swept: "
             f"{', '.join(marker.get('swept', [])) or 'nothing'}. Lines: controller / mode; "
             "band: min..max over seeds (and anything else not on the axes).", ""]
    group = ["controller", "mode"] + [c for c in xs if c != "latency_ms"]
    lines += ["## Summary", ""] + _summary_table(rows, group) + [""]
    if "latency_ms" in marker.get("swept", []):
        lines += ["## Latency limits: measured and predicted", "",
                  "Measured: the largest round-trip latency of the grid up to which every run "
                  "(every seed) completed without crashing. Predicted: the round trip at which "
                  "the first of the mode's link loops loses stability in the linearised model "
                  "at hover (`gcs/studies/delay_margin.py`): the PID cascade for pid, the "
                  "hierarchy "
                  "with its trained networks' gains for fnn / fnn-static (`fnn/linear.py`), "
                  "each with the estimator's forward prediction when the runs had it "
                  "(adaptation is not modelled).", "",
                  study_table_markdown(study_table(rows)), ""]
    written: list[Path] = []
    plot_root = out / PLOT_DIR
    for x in xs:
        facets = [f for f in xs if f != x]
        lines += [f"## Against `{x}`", ""]
        for metric, label in SWEEP_METRICS:
            if not any(r.get(metric) is not None for r in rows):
                continue
            name = f"{metric.replace('.', '_')}_vs_{x}.png"
            p = plot_metric(rows, x, metric, label, facets, plot_root / name,
                            title=f"{label} vs {x}")
            written.append(p)
            rel = Path(os.path.relpath(p.resolve(), base)).as_posix()
            lines += [f"![{metric} vs {x}]({rel})", ""]
    return "\n".join(lines), written


def write_sweep_report(out_dir: str | Path, out: str | Path | None = None) -> Path:
    """Render the report of sweep ``out_dir`` to ``out`` (default ``OUT/report.md``)."""
    path = Path(out) if out is not None else Path(out_dir) / REPORT_MD
    from gcs.records.report import write_markdown

    text, _ = render_sweep_report(out_dir, path)
    return write_markdown(path, text)
