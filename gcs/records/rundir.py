"""Flight records: the run directory, its time series, and ``metrics.json``.

A run directory (``--out DIR``; default ``runs/<mission>-<YYYYmmdd-HHMMSS>/``) holds

* ``gcs.tlog`` — the ground side's MAVLink log, written by ``links.tlog.TlogWriter``;
* ``timeseries.csv`` — one row per ground-loop tick, units in the column names (see
  :data:`VECTOR_GROUPS`), appended and flushed at least once per ``flush_period_s`` of the
  injected clock, so a killed run keeps all but its last second;
* ``timeseries.parquet`` — the same table, written by :class:`RecordWriter` at a clean end;
* ``metrics.json`` — ``{"run": {mission, controller, mode, plant, link, seed, …},
  "metrics": {…}}`` (:func:`write_metrics_json`);
* the plots of :mod:`gcs.records.plots` (``flight.png``, ``motors.png``).

:class:`RecordWriter` takes rows as dicts.  A vector may be given under its group name (e.g.
``"truth_position_ned_m": [n, e, d]``) and is spread over the group's columns; scalars pass
through under their own names (link counters, anything else).  Unless the columns are declared
up front, a column first seen in a later row widens the file (earlier rows get empty cells).
Any other vector ``key`` becomes columns ``key_0``, ``key_1``, ….  ``phase`` may be a
:class:`gcs.records.metrics.Phase` or its name and is written as the name.
"""

from __future__ import annotations

import csv
import io
import json
import logging
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from core.outputs import dumps as strict_dumps
from gcs.errors import BadInputError, GcsError
from gcs.records.metrics import (
    FlightLog,
    FlightMetrics,
    Phase,
    ground_contact_speed_mps,
    phases_from,
)

log = logging.getLogger(__name__)

TIMESERIES_CSV = "timeseries.csv"
TIMESERIES_PARQUET = "timeseries.parquet"
METRICS_JSON = "metrics.json"
TLOG_NAME = "gcs.tlog"


def _ned(prefix: str, unit: str) -> tuple[str, str, str]:
    return (f"{prefix}_north_{unit}", f"{prefix}_east_{unit}", f"{prefix}_down_{unit}")


def _euler(prefix: str) -> tuple[str, str, str]:
    return (f"{prefix}_roll_rad", f"{prefix}_pitch_rad", f"{prefix}_yaw_rad")


#: group name (a key ``write_row`` accepts with a vector value) → its columns
VECTOR_GROUPS: dict[str, tuple[str, ...]] = {
    "truth_position_ned_m": _ned("truth", "m"),
    "truth_velocity_ned_mps": _ned("truth_vel", "mps"),
    "truth_euler_rad": _euler("truth"),
    "truth_rates_frd_rad_s": ("truth_p_rad_s", "truth_q_rad_s", "truth_r_rad_s"),
    "estimate_position_ned_m": _ned("est", "m"),
    "estimate_velocity_ned_mps": _ned("est_vel", "mps"),
    "estimate_euler_rad": _euler("est"),
    "motor_speed_rad_s": tuple(f"motor{i}_speed_rad_s" for i in range(1, 5)),
    "motor_voltage_v": tuple(f"motor{i}_voltage_v" for i in range(1, 5)),
    "wind_ned_mps": _ned("wind", "mps"),
    "setpoint_position_ned_m": _ned("sp", "m"),
    "setpoint_velocity_ned_mps": _ned("sp_vel", "mps"),
    "setpoint_euler_rad": _euler("sp"),
}
LEADING_COLUMNS = ("t_s", "phase", "leg_index")


class RecordError(GcsError):
    """Misuse of a record writer (unknown column, write after close, bad vector)."""


class RunDirError(BadInputError):
    """A run directory (or time-series file) is missing or unreadable: exit 2."""


@dataclass(frozen=True)
class RunInfo:
    """What was flown, for the report's table."""

    mission: str
    controller: str = ""
    mode: str = ""
    plant: str = ""
    link: str = ""
    seed: int | None = None
    extra: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        d = asdict(self)
        extra = d.pop("extra")
        return {**d, **extra}


def default_run_dir(mission_name: str, wall_time_s: float, root: str | Path = "runs") -> Path:
    """``runs/<mission>-<YYYYmmdd-HHMMSS>`` for a wall time (seconds since the epoch, UTC)."""
    import datetime as _dt

    stamp = _dt.datetime.fromtimestamp(wall_time_s, tz=_dt.UTC).strftime("%Y%m%d-%H%M%S")
    return Path(root) / f"{mission_name}-{stamp}"


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, Phase):
        return value.name
    if isinstance(value, bool | np.bool_):
        return "1" if value else "0"
    if isinstance(value, int | np.integer):
        return str(int(value))
    if isinstance(value, float | np.floating):
        v = float(value)
        return "" if math.isnan(v) else repr(v)
    return str(value)


class RecordWriter:
    """Writes ``timeseries.csv`` row by row (and ``timeseries.parquet`` at a clean end).

    ``clock`` is a :class:`links.clock.Clock` (or any zero-argument callable returning
    seconds); the file is flushed when ``flush_period_s`` of its time has passed since the last
    flush, so a killed run loses at most that much.  ``columns`` fixes the column set; by
    default it is taken from the first row.
    """

    def __init__(self, out_dir: str | Path, clock: Any, flush_period_s: float = 0.5,
                 columns: Sequence[str] | None = None, parquet: bool = True) -> None:
        if flush_period_s < 0:
            raise RecordError(f"flush_period_s must be >= 0, got {flush_period_s}")
        self.out_dir = Path(out_dir)
        self._now: Callable[[], float] = clock.now if hasattr(clock, "now") else clock
        self._flush_period_s = float(flush_period_s)
        self._parquet = parquet
        self._columns: tuple[str, ...] | None = tuple(columns) if columns is not None else None
        self._declared = columns is not None
        self._file: TextIO | None = None
        self._writer: Any = None
        self._last_flush_s = 0.0
        self.rows = 0
        self.closed = False

    @property
    def csv_path(self) -> Path:
        return self.out_dir / TIMESERIES_CSV

    @property
    def parquet_path(self) -> Path:
        return self.out_dir / TIMESERIES_PARQUET

    @property
    def columns(self) -> tuple[str, ...] | None:
        return self._columns

    def __enter__(self) -> RecordWriter:
        self.open()
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(clean=exc_type is None)

    def open(self) -> None:
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self._file = open(self.csv_path, "w", newline="", encoding="utf-8")  # noqa: SIM115
        except OSError as exc:
            raise RunDirError(f"{self.out_dir}: cannot write records: {exc.strerror or exc}"
                              ) from None
        self._writer = csv.writer(self._file, lineterminator="\n")
        self._last_flush_s = self._now()
        if self._columns is not None:
            self._writer.writerow(self._columns)

    @staticmethod
    def flatten(row: Mapping[str, Any]) -> dict[str, Any]:
        """Spread group vectors over their columns; scalars pass through."""
        flat: dict[str, Any] = {}
        for key, value in row.items():
            if key in VECTOR_GROUPS:
                cols = VECTOR_GROUPS[key]
                vec = np.asarray(value, float).ravel()
                if vec.shape != (len(cols),):
                    raise RecordError(f"{key}: expected {len(cols)} values, got {vec.size}")
                flat.update(zip(cols, vec.tolist(), strict=True))
            elif isinstance(value, np.ndarray | list | tuple):
                vec = np.asarray(value).ravel()
                flat.update((f"{key}_{i}", v) for i, v in enumerate(vec.tolist()))
            else:
                flat[key] = value
        return flat

    def write_row(self, row: Mapping[str, Any]) -> None:
        """Append one tick; flush if ``flush_period_s`` has passed on the clock."""
        if self._file is None:
            if self.closed:
                raise RecordError(f"{self.csv_path}: write after close")
            self.open()
        flat = self.flatten(row)
        if self._columns is None:
            rest = [k for k in flat if k not in LEADING_COLUMNS]
            self._columns = tuple(k for k in LEADING_COLUMNS if k in flat) + tuple(rest)
            self._writer.writerow(self._columns)
        unknown = [k for k in flat if k not in self._columns]
        if unknown:
            if self._declared:
                raise RecordError(f"{self.csv_path}: unknown column(s) {unknown} "
                                  f"(not among the declared columns)")
            self._add_columns(unknown)
        self._writer.writerow([_format(flat.get(c)) for c in self._columns])
        self.rows += 1
        self.flush_if_due()

    def _add_columns(self, names: list[str]) -> None:
        """A column first seen after the first row: rewrite the file with a wider header
        (older rows get empty cells).  Rare: a value that appears once the link is up."""
        assert self._file is not None and self._columns is not None
        self._file.close()
        old_cols = self._columns
        self._columns = old_cols + tuple(names)
        text = self.csv_path.read_text(encoding="utf-8")
        body = text.split("\n", 1)[1] if "\n" in text else ""
        pad = "," * len(names)
        tmp = self.csv_path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="", encoding="utf-8") as f:
            csv.writer(f, lineterminator="\n").writerow(self._columns)
            for line in body.splitlines():
                f.write(line + pad + "\n")
        os.replace(tmp, self.csv_path)
        self._file = open(self.csv_path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        self._writer = csv.writer(self._file, lineterminator="\n")
        log.debug("%s: columns %s added after row %d", self.csv_path, names, self.rows)

    def flush_if_due(self) -> None:
        now = self._now()
        if self._file is not None and now - self._last_flush_s >= self._flush_period_s:
            self.flush(now)

    def flush(self, now_s: float | None = None) -> None:
        if self._file is not None:
            self._file.flush()
            self._last_flush_s = self._now() if now_s is None else now_s

    def close(self, clean: bool = True) -> None:
        """Close the CSV; at a clean end also write ``timeseries.parquet``."""
        if self._file is None:
            self.closed = True
            return
        self._file.close()
        self._file = None
        self.closed = True
        if clean and self._parquet and self.rows:
            write_parquet(self.csv_path, self.parquet_path)


def write_parquet(csv_path: str | Path, parquet_path: str | Path) -> None:
    """Convert a time-series CSV to Parquet (phase as text, every other column numeric)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    data = _read_csv_columns(Path(csv_path))
    arrays = {k: pa.array(v) for k, v in data.items()}
    table = pa.table(arrays)
    pq.write_table(table, parquet_path)


def write_metrics_json(out_dir: str | Path, metrics: FlightMetrics | Mapping,
                       run: RunInfo | Mapping) -> Path:
    """Write ``metrics.json`` = ``{"run": …, "metrics": …}``; returns its path."""
    path = Path(out_dir) / METRICS_JSON
    m = metrics.to_dict() if isinstance(metrics, FlightMetrics) else dict(metrics)
    r = run.to_dict() if isinstance(run, RunInfo) else dict(run)
    path.write_text(strict_dumps({"run": r, "metrics": m}, indent=2, default=_json_default) + "\n",
                    encoding="utf-8")
    return path


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def read_metrics_json(run_dir: str | Path) -> dict:
    """``metrics.json`` of a run directory; :class:`RunDirError` when missing or invalid."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise RunDirError(f"{run_dir}: not a run directory")
    path = run_dir / METRICS_JSON
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RunDirError(f"{run_dir}: no {METRICS_JSON} (not a finished run directory)"
                          ) from None
    except (OSError, ValueError) as exc:
        raise RunDirError(f"{path}: invalid JSON: {str(exc).splitlines()[0]}") from None
    if not (isinstance(data, dict) and isinstance(data.get("run"), dict)
            and isinstance(data.get("metrics"), dict)):
        raise RunDirError(f"{path}: expected an object with 'run' and 'metrics' objects")
    return data


# ---- reading ------------------------------------------------------------------------------

def _read_csv_columns(path: Path) -> dict[str, np.ndarray | list]:
    """Columns of a time-series CSV; a truncated (or malformed) last line is dropped."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError as exc:
        raise RunDirError(f"{path}: cannot read: {exc.strerror or exc}") from None
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    elif lines:
        lines.pop()   # no final newline: the writer was killed mid-line
    if not lines:
        raise RunDirError(f"{path}: empty time series (no header)")
    reader = csv.reader(io.StringIO("\n".join(lines) + "\n"))
    header = next(reader)
    rows = list(reader)
    cols: dict[str, list] = {h: [] for h in header}
    for i, r in enumerate(rows):
        if len(r) != len(header):
            if i == len(rows) - 1:
                log.warning("%s: dropping a truncated last row", path)
                break
            raise RunDirError(f"{path}:{i + 2}: {len(r)} fields, expected {len(header)}")
        for h, v in zip(header, r, strict=True):
            cols[h].append(v)
    out: dict[str, np.ndarray | list] = {}
    for h, vals in cols.items():
        if h == "phase":
            out[h] = vals
            continue
        try:
            out[h] = np.array([float(v) if v != "" else np.nan for v in vals], float)
        except ValueError:
            out[h] = vals
    return out


def _read_parquet_columns(path: Path) -> dict[str, np.ndarray | list]:
    import pyarrow.parquet as pq

    try:
        table = pq.read_table(path)
    except Exception as exc:  # pyarrow raises several types for a damaged file
        raise RunDirError(f"{path}: cannot read Parquet: {str(exc).splitlines()[0]}") from None
    out: dict[str, np.ndarray | list] = {}
    for name in table.column_names:
        col = table.column(name).to_pylist()
        out[name] = col if name == "phase" else np.array(
            [np.nan if v is None else v for v in col], float)
    return out


def read_columns(path: str | Path) -> dict[str, np.ndarray | list]:
    """Raw columns from a run directory, ``timeseries.csv`` or ``timeseries.parquet``.

    A directory is read from its CSV (which survives a killed run), else its Parquet.
    """
    p = Path(path)
    if p.is_dir():
        if (p / TIMESERIES_CSV).is_file():
            p = p / TIMESERIES_CSV
        elif (p / TIMESERIES_PARQUET).is_file():
            p = p / TIMESERIES_PARQUET
        else:
            raise RunDirError(f"{path}: no {TIMESERIES_CSV} or {TIMESERIES_PARQUET}")
    if not p.is_file():
        raise RunDirError(f"{path}: no such file")
    return _read_parquet_columns(p) if p.suffix == ".parquet" else _read_csv_columns(p)


def _group(cols: Mapping[str, Any], group: str, n: int) -> np.ndarray | None:
    names = VECTOR_GROUPS[group]
    if not all(c in cols for c in names):
        return None
    return np.column_stack([np.asarray(cols[c], float) for c in names]) if n else np.zeros(
        (0, len(names)))


def log_from_columns(cols: Mapping[str, Any], ground_down_m: float = 0.0,
                     source: str = "<columns>") -> FlightLog:
    """A :class:`FlightLog` from recorded columns (see :data:`VECTOR_GROUPS`)."""
    for need in ("t_s", "phase"):
        if need not in cols:
            raise RunDirError(f"{source}: no {need!r} column")
    n = len(cols["t_s"])
    arrays = {g: _group(cols, g, n) for g in
              ("truth_position_ned_m", "truth_velocity_ned_mps", "truth_euler_rad")}
    missing = [g for g, a in arrays.items() if a is None]
    if missing:
        raise RunDirError(f"{source}: missing the columns of {', '.join(missing)}")
    try:
        phase = phases_from(cols["phase"])
    except (KeyError, ValueError) as exc:
        raise RunDirError(f"{source}: bad phase value {exc}") from None
    t = np.asarray(cols["t_s"], float)
    leg = (np.nan_to_num(np.asarray(cols["leg_index"], float), nan=-1).astype(np.int64)
           if "leg_index" in cols else np.full(n, -1, np.int64))
    on_leg = np.flatnonzero(phase == Phase.LEG)
    t0 = float(t[on_leg[0]]) if len(on_leg) else math.nan
    extra = {k: v for k, v in cols.items() if k not in LEADING_COLUMNS}
    for g in VECTOR_GROUPS:
        a = _group(cols, g, n)
        if a is not None:
            extra.setdefault(g, a)
    pos, vel = arrays["truth_position_ned_m"], arrays["truth_velocity_ned_mps"]
    return FlightLog(
        t_s=t, truth_position_ned_m=pos, truth_velocity_ned_mps=vel,
        truth_euler_rad=arrays["truth_euler_rad"], phase=phase, leg_index=leg,
        first_leg_start_s=t0,
        ground_impact_speed_mps=ground_contact_speed_mps(pos, vel, ground_down_m),
        wind_ned_mps=_group(cols, "wind_ned_mps", n),
        motor_speed_rad_s=_group(cols, "motor_speed_rad_s", n),
        columns=extra,
        reference_position_ned_m=_reference(cols, n),
    )


def _reference(cols, n: int) -> np.ndarray | None:
    """The set-point columns as (N, 3), or None when absent or incomplete (a row without)."""
    a = _group(cols, "setpoint_position_ned_m", n)
    return a if a is not None and np.isfinite(a).all() else None


def read_timeseries(path: str | Path, ground_down_m: float = 0.0) -> FlightLog:
    """A :class:`FlightLog` from a run directory or its time-series file.

    Tolerates a truncated last line (a killed run).  The ground impact speed is recomputed
    from the 50 Hz truth (:func:`gcs.records.metrics.ground_contact_speed_mps`).
    """
    return log_from_columns(read_columns(path), ground_down_m, str(path))


def finish_run(out_dir: str | Path, mission: Any, run: RunInfo | Mapping,
               ground_impact_speed_mps: float | None = None, plots: bool = True
               ) -> FlightMetrics:
    """End of a flight: read the time series back, compute the metrics, write
    ``metrics.json`` and (``plots``) the PNGs.  ``ground_impact_speed_mps`` is the plant-rate
    figure when the loop has it (else it is recomputed from the 50 Hz truth)."""
    import dataclasses

    from gcs.records.metrics import compute_metrics

    flight = read_timeseries(out_dir, mission.ground_down_m)
    if ground_impact_speed_mps is not None:
        flight = dataclasses.replace(flight, ground_impact_speed_mps=float(
            max(ground_impact_speed_mps, flight.ground_impact_speed_mps)))
    metrics = compute_metrics(flight, mission)
    write_metrics_json(out_dir, metrics, run)
    if plots:
        from gcs.records.plots import plot_flight

        plot_flight(flight, mission, out_dir)
    return metrics
