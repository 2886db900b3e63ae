"""A flight's time series held in columns while it flies, written as whole blocks.

:class:`FlightRecorder` is what the flight loop records into: one preallocated float64 block
(rows grow by doubling), one row per ground tick, each vector group (``VECTOR_GROUPS`` of
``gcs.records.rundir``) a slice of the row, so a tick costs a few slice assignments and no
per-value formatting.  The files are the run directory's ``timeseries.csv`` and
``timeseries.parquet`` (same columns and readers as :class:`gcs.records.rundir.RecordWriter`'s):

* ``flush_period_s=None`` (lockstep): nothing is written while flying; ``close`` writes the CSV
  and (at a clean end) the Parquet file once, through Arrow (``pyarrow.csv``: shortest
  round-trip floats, empty cells for missing values);
* ``flush_period_s=0.5`` (real time): the CSV is opened at the start and the rows recorded since
  the last flush are appended (and the file flushed) once that much of the clock has passed, so
  a killed run keeps all but its last half second; the Parquet file is written at a clean end.

The metrics and the plots read the columns in memory (:meth:`FlightRecorder.flight_log`,
:meth:`FlightRecorder.column_dict`), never the files back.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from core.modes import Phase
from gcs.records.metrics import FlightLog, ground_contact_speed_mps
from gcs.records.rundir import (
    TIMESERIES_CSV,
    TIMESERIES_PARQUET,
    VECTOR_GROUPS,
    RecordError,
    RunDirError,
)

#: columns stored as integers (everything else but ``phase`` is float64)
INTEGER_COLUMNS = frozenset({"leg_index", "link_up_sent", "link_up_delivered", "link_down_sent",
                             "link_down_delivered", "failsafe_active"})
_PHASE_NAMES = np.array([p.name for p in Phase], dtype=object)


@dataclass(frozen=True)
class RecordLayout:
    """The columns of a recorder: ``t_s``, ``phase``, ``leg_index``, then ``fields`` (vector
    groups of ``VECTOR_GROUPS`` spread over their columns, or scalar column names), in order.
    ``slices[name]`` is where a field lives in a row."""

    fields: tuple[str, ...]
    names: tuple[str, ...]
    slices: dict[str, slice]

    @classmethod
    def of(cls, fields: Sequence[str]) -> RecordLayout:
        names: list[str] = []
        slices: dict[str, slice] = {}
        for f in ("t_s", "phase", "leg_index", *fields):
            cols = VECTOR_GROUPS.get(f, (f,))
            slices[f] = slice(len(names), len(names) + len(cols))
            names.extend(cols)
        return cls(tuple(fields), tuple(names), slices)

    def __contains__(self, field: str) -> bool:
        return field in self.slices

    def index(self, field: str) -> int:
        """The column of a scalar field."""
        return self.slices[field].start


class FlightRecorder:
    """One craft's time series (see the module docstring).  ``out_dir=None``: memory only."""

    def __init__(self, layout: RecordLayout, out_dir: str | Path | None = None,
                 clock: Callable[[], float] | None = None,
                 flush_period_s: float | None = None, capacity: int = 1024) -> None:
        if flush_period_s is not None and (flush_period_s < 0 or clock is None):
            raise RecordError("a flushing recorder needs a clock and flush_period_s >= 0")
        self.layout = layout
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self._now = clock
        self._flush_period_s = flush_period_s
        self._data = np.full((max(int(capacity), 16), len(layout.names)), np.nan)
        self.rows = 0
        self._flushed = 0
        self._last_flush_s = 0.0
        self._file: Any = None
        self._csv_writer: Any = None
        self.closed = False
        if self.out_dir is not None:
            # pyarrow (~50 ms to import) in the set-up, not in the flight: at the first flush
            # of a real-time flight it stalled the loop, and a lockstep flight's close (its
            # whole CSV and Parquet) runs inside the loop's timed window
            import pyarrow.csv
            import pyarrow.parquet  # noqa: F401

    @property
    def csv_path(self) -> Path | None:
        return self.out_dir / TIMESERIES_CSV if self.out_dir is not None else None

    @property
    def parquet_path(self) -> Path | None:
        return self.out_dir / TIMESERIES_PARQUET if self.out_dir is not None else None

    # ---- recording ---------------------------------------------------------------------------
    def open(self) -> None:
        """Start the CSV now (a flushing recorder); a lockstep one writes at ``close``."""
        if self.out_dir is None or self._flush_period_s is None:
            return
        self._file = self._create_csv()
        self._file.flush()  # the header is on disk from the start
        self._last_flush_s = self._now()

    def new_row(self) -> np.ndarray:
        """The next row (a view, all NaN), to be filled by slice: ``row[layout.slices[f]] = v``."""
        if self.closed:
            raise RecordError(f"{self.csv_path}: write after close")
        if self.rows == len(self._data):
            grown = np.full((2 * len(self._data), self._data.shape[1]), np.nan)
            grown[: self.rows] = self._data
            self._data = grown
        row = self._data[self.rows]
        self.rows += 1
        return row

    def row_done(self) -> None:
        """After a row is filled: flush the CSV if ``flush_period_s`` of the clock has passed."""
        if self._file is not None:
            now = self._now()
            if now - self._last_flush_s >= self._flush_period_s:
                self.flush(now)

    def flush(self, now_s: float | None = None) -> None:
        """Append the rows recorded since the last flush to the open CSV and flush it."""
        if self._file is None:
            return
        if self.rows > self._flushed:
            self._write_csv_rows(self._file, self._flushed, self.rows)
            self._flushed = self.rows
        self._file.flush()
        if now_s is None and self._now is not None:
            now_s = self._now()
        self._last_flush_s = now_s if now_s is not None else self._last_flush_s

    def close(self, clean: bool = True) -> None:
        """Finish the files: the CSV (whole, or its last rows) and, at a clean end, Parquet."""
        if self.closed:
            return
        self.closed = True
        if self.out_dir is None:
            return
        if self._file is None:  # lockstep: the whole CSV now (also after a failure: the rows
            self._file = self._create_csv()  # so far, for a look at what went wrong)
        if self._file is not None:
            self.flush()
            self._file.close()
            self._file = None
        if clean and self.rows:
            import pyarrow.parquet as pq

            pq.write_table(self.arrow_table(), self.parquet_path)

    # ---- reading back (memory) ---------------------------------------------------------------
    def _col(self, name: str) -> np.ndarray:
        return self._data[: self.rows, self.layout.names.index(name)]

    def field(self, field: str) -> np.ndarray:
        """(rows, width) of a vector group, (rows,) of a scalar field."""
        s = self.layout.slices[field]
        block = self._data[: self.rows, s]
        return block if field in VECTOR_GROUPS else block[:, 0]

    def phase_names(self) -> list[str]:
        return list(_PHASE_NAMES[self.field("phase").astype(np.int64)])

    def column_dict(self) -> dict[str, np.ndarray | list]:
        """Columns by name as ``gcs.records.rundir.read_columns`` returns them from the files."""
        out: dict[str, np.ndarray | list] = {}
        for i, name in enumerate(self.layout.names):
            out[name] = self.phase_names() if name == "phase" else self._data[: self.rows, i]
        return out

    def flight_log(self, first_leg_start_s: float | None, ground_down_m: float) -> FlightLog:
        """The :class:`FlightLog` the metrics are computed from."""
        n = self.rows
        has = self.layout.__contains__
        pos = self.field("truth_position_ned_m").copy()
        vel = self.field("truth_velocity_ned_mps").copy()
        ref = self.field("setpoint_position_ned_m").copy() if n else None
        return FlightLog(
            t_s=self.field("t_s").copy(),
            truth_position_ned_m=pos,
            truth_velocity_ned_mps=vel,
            truth_euler_rad=self.field("truth_euler_rad").copy(),
            phase=self.field("phase").astype(np.int64),
            leg_index=self.field("leg_index").astype(np.int64),
            first_leg_start_s=(first_leg_start_s if first_leg_start_s is not None
                               else math.nan),
            ground_impact_speed_mps=ground_contact_speed_mps(pos, vel, ground_down_m),
            wind_ned_mps=self.field("wind_ned_mps").copy() if n and has("wind_ned_mps")
            else None,
            motor_speed_rad_s=(self.field("motor_speed_rad_s").copy()
                               if n and has("motor_speed_rad_s") else None),
            reference_position_ned_m=ref,
        )

    # ---- Arrow -------------------------------------------------------------------------------
    def arrow_table(self, start: int = 0, stop: int | None = None):
        """Rows ``start:stop`` as a ``pyarrow.Table`` (NaN -> null, integers as int64)."""
        import pyarrow as pa

        stop = self.rows if stop is None else stop
        block = self._data[start:stop]
        arrays = []
        for i, name in enumerate(self.layout.names):
            col = block[:, i]
            if name == "phase":
                arrays.append(pa.array(_PHASE_NAMES[col.astype(np.int64)].tolist(), pa.string()))
            elif name in INTEGER_COLUMNS:
                arrays.append(pa.array(col.astype(np.int64)))
            else:
                arrays.append(pa.array(col, from_pandas=True))
        return pa.Table.from_arrays(arrays, names=list(self.layout.names))

    def _create_csv(self):
        try:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            f = open(self.csv_path, "wb")  # noqa: SIM115 (closed in close())
        except OSError as exc:
            raise RunDirError(f"{self.out_dir}: cannot write records: {exc.strerror or exc}"
                              ) from None
        f.write((",".join(self.layout.names) + "\n").encode())
        return f

    def _write_csv_rows(self, f, start: int, stop: int) -> None:
        import pyarrow.csv as pc

        pc.write_csv(self.arrow_table(start, stop), f,
                     pc.WriteOptions(include_header=False, quoting_style="none"))
