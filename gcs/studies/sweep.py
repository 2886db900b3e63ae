"""Experiment sweeps: a grid of lockstep flights run in parallel into one Parquet table.

A sweep spec (``configs/sweeps/*.yaml``, schema in ``docs/SWEEPS.md``) is the product of its
axes: missions x controllers x modes x plants x link profiles x round-trip latency x jitter x
loss x mass scale x motor thrust factors x forward prediction x seeds.  Every axis takes a
scalar, a list, or a range ``{start, stop, num}`` (inclusive, evenly spaced) or
``{start, stop, step}``.  A bad spec raises :class:`SweepSpecError` (exit 2) whose one line
names the file, the YAML line and the field, with the line-number machinery of
:mod:`gcs.ground.mission`.

Each grid point is one :class:`RunParams`; its ``run_id`` is a stable hash of the parameters.
A run is exactly ``gcs fly``'s lockstep flight (:func:`gcs.flight.fly` with ``write_records=False``
and no telemetry), so the metrics are the same.  The round-trip ``latency_ms`` is split evenly
over both directions (``FlyOptions.latency_ms``); ``jitter_ms`` and ``loss`` replace the base
profile's per-direction values.

Runs go to an executor (:func:`open_executor`): a local process pool over all cores
(``forkserver``; each worker imports the flight code once), or a Dask distributed scheduler
(``dask://HOST:PORT``; its ``Client.get_executor()`` is a ``concurrent.futures.Executor``).  As
each run finishes its row is written to ``OUT/results/part-<run_id>.parquet`` through a
temporary file and an atomic rename, so a sweep killed at any instant (even ``kill -9``) leaves
only whole files; ``resume`` skips the run ids already there.  ``OUT/sweep.json`` marks the
directory as a sweep (``gcs report`` keys on it) and records the spec and its axes.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import dataclasses
import hashlib
import itertools
import json
import logging
import math
import multiprocessing
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from core.modes import ControllerName, ControlMode, PlantModel
from core.outputs import check_output_dir
from gcs.errors import BadInputError, GcsError
from gcs.ground.mission import (
    FieldError,
    MissionError,
    compose_with_lines,
    dotted_path,
    line_of,
    resolve_mission_path,
    validation_field,
)

log = logging.getLogger(__name__)

MARKER = "sweep.json"
RESULTS_DIR = "results"
PART_PREFIX = "part-"
MARKER_KIND = "gcs-sweep"
#: columns that measure the machine, not the flight (differ between executors and runs)
WALL_CLOCK_COLUMNS = ("wall_time_s", "realtime_factor")
CONTROLLERS = tuple(c.value for c in ControllerName)
MODE_NAMES = tuple(m.value for m in ControlMode)
PLANT_NAMES = (PlantModel.FULL.value, PlantModel.THESIS.value)
#: parameter columns, in table order (``motor_thrust_factor`` is spread over ``_1`` … ``_4``)
PARAM_NAMES = ("mission", "controller", "mode", "plant", "link", "latency_ms", "jitter_ms",
               "loss", "mass_scale", "motor_thrust_factor", "predict", "seed", "sensor_noise")


class SweepSpecError(MissionError):
    """A sweep spec is invalid.  ``str()`` is one line: ``file:line: field: why``."""


class SweepError(GcsError):
    """A sweep could not run (executor unreachable, output directory in use)."""


# ---- the schema ----------------------------------------------------------------------------

def _expand_range(raw: dict, integer: bool) -> list[float]:
    known = {"start", "stop", "num", "step"}
    for key in raw:
        if key not in known:
            raise FieldError(str(key), "unknown field (a range has start, stop and num or step)")
    for key in ("start", "stop"):
        if key not in raw:
            raise FieldError(key, "required field missing")
        v = raw[key]
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise FieldError(key, f"expected a finite number, got {v!r}")
    start, stop = float(raw["start"]), float(raw["stop"])
    if ("num" in raw) == ("step" in raw):
        raise FieldError("num", "give exactly one of num or step")
    if stop < start:
        raise FieldError("stop", f"must be >= start ({start:g})")
    if "num" in raw:
        num = raw["num"]
        if isinstance(num, bool) or not isinstance(num, int) or num < 1:
            raise FieldError("num", f"expected an integer >= 1, got {num!r}")
        if num == 1 and stop != start:
            raise FieldError("num", "num 1 needs stop == start")
        values = np.linspace(start, stop, num)
    else:
        step = raw["step"]
        if isinstance(step, bool) or not isinstance(step, int | float) or not step > 0:
            raise FieldError("step", f"expected a number > 0, got {step!r}")
        values = start + step * np.arange(int(math.floor((stop - start) / step + 1e-9)) + 1)
    out = [round(float(v), 9) for v in values]
    if integer:
        if any(v != int(v) for v in out):
            raise FieldError("step" if "step" in raw else "num", "this range must give integers")
        return [int(v) for v in out]
    return out


def _as_list(value: Any, integer: bool = False) -> list:
    """A scalar, a list, or a range mapping, as a list of values."""
    if isinstance(value, dict):
        return _expand_range(value, integer)
    if isinstance(value, list | tuple):
        return list(value)
    return [value]


def _no_duplicates(values: Sequence) -> None:
    seen = set()
    for i, v in enumerate(values):
        key = json.dumps(v, sort_keys=True, default=str)
        if key in seen:
            raise FieldError(f"[{i}]", f"duplicate value {v!r}")
        seen.add(key)


NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Probability = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
LatencyMs = Annotated[float, Field(ge=0, le=5000, allow_inf_nan=False)]
MassScale = Annotated[float, Field(ge=0.1, le=10, allow_inf_nan=False)]
ThrustFactor = Annotated[float, Field(gt=0, le=2, allow_inf_nan=False)]
Seed = Annotated[int, Field(ge=0, lt=2**32)]


class SweepSpec(BaseModel):
    """A validated sweep spec (frozen).  Every axis is a tuple of the values it takes;
    ``None`` in ``links`` means the mission's own profile, an empty link-parameter axis
    (``latency_ms``, ``jitter_ms``, ``loss``) means "as the profile has it"."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")]
    description: str = ""
    missions: Annotated[tuple[Annotated[str, Field(min_length=1)], ...], Field(min_length=1)]
    controllers: Annotated[tuple[Literal[CONTROLLERS], ...], Field(min_length=1)] = ("pid",)
    modes: Annotated[tuple[Literal[MODE_NAMES], ...], Field(min_length=1)] = (
        "offboard-motors",)
    plants: Annotated[tuple[Literal[PLANT_NAMES], ...], Field(min_length=1)] = ("full",)
    links: Annotated[tuple[str | None, ...], Field(min_length=1)] = (None,)
    latency_ms: tuple[LatencyMs, ...] = ()
    jitter_ms: tuple[Annotated[float, Field(ge=0, le=1000, allow_inf_nan=False)], ...] = ()
    loss: tuple[Probability, ...] = ()
    mass_scale: Annotated[tuple[MassScale, ...], Field(min_length=1)] = (1.0,)
    motor_thrust_factor: Annotated[
        tuple[tuple[ThrustFactor, ThrustFactor, ThrustFactor, ThrustFactor], ...],
        Field(min_length=1)] = ((1.0, 1.0, 1.0, 1.0),)
    predict: Annotated[tuple[bool, ...], Field(min_length=1)] = (True,)
    seeds: Annotated[tuple[Seed, ...], Field(min_length=1)] = (0,)
    sensor_noise: bool = True

    @field_validator("missions", "controllers", "modes", "plants", "links", "latency_ms",
                     "jitter_ms", "loss", "mass_scale", "predict", mode="before")
    @classmethod
    def _listify(cls, value: Any) -> list:
        if value is None:
            return []
        values = _as_list(value)
        _no_duplicates(values)
        return values

    @field_validator("seeds", mode="before")
    @classmethod
    def _listify_seeds(cls, value: Any) -> list:
        values = _as_list(value, integer=True)
        _no_duplicates(values)
        return values

    @field_validator("motor_thrust_factor", mode="before")
    @classmethod
    def _listify_factors(cls, value: Any) -> list:
        if isinstance(value, list | tuple) and value and not isinstance(value[0], list | tuple):
            value = [value]  # one 4-vector
        values = _as_list(value)
        _no_duplicates(values)
        return values

    # ---- the grid ----------------------------------------------------------------------------
    def axes(self) -> dict[str, list]:
        """Every parameter and the values it takes (``[None]`` for an axis left unset)."""
        return {
            "mission": list(self.missions), "controller": list(self.controllers),
            "mode": list(self.modes), "plant": list(self.plants), "link": list(self.links),
            "latency_ms": list(self.latency_ms) or [None],
            "jitter_ms": list(self.jitter_ms) or [None], "loss": list(self.loss) or [None],
            "mass_scale": list(self.mass_scale),
            "motor_thrust_factor": [list(f) for f in self.motor_thrust_factor],
            "predict": list(self.predict), "seed": list(self.seeds),
            "sensor_noise": [self.sensor_noise],
        }

    def swept(self) -> list[str]:
        """The parameters that take more than one value."""
        return [k for k, v in self.axes().items() if len(v) > 1]

    def runs(self) -> list[RunParams]:
        """The grid, in a fixed order (the last axis, ``seed``, varies fastest)."""
        axes = self.axes()
        out = []
        for combo in itertools.product(*(axes[k] for k in PARAM_NAMES)):
            kw = dict(zip(PARAM_NAMES, combo, strict=True))
            kw["motor_thrust_factor"] = tuple(float(x) for x in kw["motor_thrust_factor"])
            out.append(RunParams(**kw))
        return out


@dataclass(frozen=True)
class RunParams:
    """One grid point: everything that makes a run what it is (and nothing else)."""

    mission: str
    controller: str = "pid"
    mode: str = "offboard-motors"
    plant: str = "full"
    link: str | None = None
    latency_ms: float | None = None  # round trip, split evenly over both directions
    jitter_ms: float | None = None  # per direction: U(0, jitter_ms) added
    loss: float | None = None  # per direction, independent per frame
    mass_scale: float = 1.0
    motor_thrust_factor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    predict: bool = True
    seed: int = 0
    sensor_noise: bool = True

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["motor_thrust_factor"] = [float(x) for x in self.motor_thrust_factor]
        for k in ("latency_ms", "jitter_ms", "loss", "mass_scale"):
            if d[k] is not None:
                d[k] = float(d[k])
        return d

    @property
    def run_id(self) -> str:
        """A stable hash of the parameters (16 hex digits of SHA-256 over canonical JSON)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def columns(self) -> dict:
        """The parameter columns of the results table."""
        d = self.to_dict()
        factors = d.pop("motor_thrust_factor")
        for i, f in enumerate(factors, start=1):
            d[f"motor_thrust_factor_{i}"] = f
        return d


# ---- loading ---------------------------------------------------------------------------------

def spec_from_data(data: Any, source: str = "<dict>", lines: dict[tuple, int] | None = None,
                   base_dir: Path | None = None, check_references: bool = True) -> SweepSpec:
    """Validate plain data into a :class:`SweepSpec`; errors name the field (and line).

    With ``check_references`` every mission must load and every link profile must exist
    (missions are looked up as given, then relative to ``base_dir``)."""
    lines = lines or {}
    if not isinstance(data, dict):
        raise SweepSpecError(source, "", "a sweep spec must be a YAML mapping",
                             1 if lines else None)
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as exc:
        loc, why = validation_field(exc)
        loc = tuple(p for p in loc if p != "")
        raise SweepSpecError(source, dotted_path(loc).replace(".[", "["), why,
                             line_of(loc, lines)) from None
    if check_references:
        _check_references(spec, source, lines, base_dir)
    return spec


def _check_references(spec: SweepSpec, source: str, lines: dict, base_dir: Path | None) -> None:
    from gcs.ground.mission import load_mission
    from links.errors import LinkProfileError
    from links.profiles import load_profile

    for i, ref in enumerate(spec.missions):
        try:
            load_mission(mission_path(ref, base_dir))
        except BadInputError as exc:
            raise SweepSpecError(source, f"missions[{i}]", str(exc),
                                 lines.get(("missions", i), lines.get(("missions",)))) from None
    for i, ref in enumerate(spec.links):
        if ref is None:
            continue
        try:
            load_profile(ref)
        except LinkProfileError as exc:
            raise SweepSpecError(source, f"links[{i}]", str(exc),
                                 lines.get(("links", i), lines.get(("links",)))) from None


def mission_path(ref: str, base_dir: Path | None = None) -> Path:
    """A mission reference as written in a spec: a file, a name in ``configs/missions/``, or
    a file relative to the spec's directory."""
    try:
        return resolve_mission_path(ref)
    except MissionError:
        if base_dir is not None and (Path(base_dir) / ref).is_file():
            return Path(base_dir) / ref
        raise


def load_spec_text(text: str, source: str = "<string>", base_dir: Path | None = None,
                   check_references: bool = True) -> SweepSpec:
    try:
        data, lines = compose_with_lines(text, source)
    except SweepSpecError:
        raise
    except MissionError as exc:
        raise SweepSpecError(exc.source, exc.field, exc.why, exc.line) from None
    return spec_from_data(data, source, lines, base_dir, check_references)


def load_spec(path: str | Path, check_references: bool = True) -> SweepSpec:
    """Load and validate a sweep spec file."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepSpecError(str(p), "", f"cannot read: {exc}") from None
    return load_spec_text(text, str(p), p.resolve().parent, check_references)


def check_controllers(spec: SweepSpec, source: str = "<spec>",
                      base_dir: Path | None = None) -> None:
    """Every controller of the spec must build in every mode (``fnn`` may be absent)."""
    from core.vehicle import load_vehicle
    from gcs.flight.compose import make_controller
    from gcs.ground.mission import load_mission
    from sitl_plant.plant import make_model

    mission = load_mission(mission_path(spec.missions[0], base_dir))
    params = load_vehicle(mission.vehicle_path())
    for i, name in enumerate(spec.controllers):
        for plant in spec.plants:
            for mode in spec.modes:
                try:
                    make_controller(name, make_model(plant, thesis_drag=True), params, mode)
                except BadInputError as exc:
                    why = str(exc).removeprefix("--controller: ")
                    raise SweepSpecError(source, f"controllers[{i}]", why) from None


# ---- one run ---------------------------------------------------------------------------------

def flatten(d: dict, prefix: str = "") -> dict:
    """Nested dicts to one level, keys joined by dots (``link.uplink.sent``)."""
    out: dict = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        elif isinstance(v, list | tuple):
            out[key] = json.dumps(v)
        elif isinstance(v, np.generic):
            out[key] = v.item()
        else:
            out[key] = v
    return out


def link_profile_for(params: RunParams, mission) -> Any:
    """The run's :class:`links.profiles.LinkProfile`: the base profile, the round-trip latency
    split evenly, then ``jitter_ms`` / ``loss`` in both directions."""
    from gcs.flight.compose import link_for
    from gcs.flight.options import FlyOptions

    profile = link_for(mission, FlyOptions(mission=params.mission, link=params.link,
                                           latency_ms=params.latency_ms))
    changes: dict = {}
    tags = []
    if params.jitter_ms is not None:
        changes["jitter_ms"] = float(params.jitter_ms)
        tags.append(f"j{params.jitter_ms:g}ms")
    if params.loss is not None:
        changes["loss"] = float(params.loss)
        tags.append(f"loss{params.loss:g}")
    if not changes:
        return profile
    return dataclasses.replace(
        profile, name=f"{profile.name}+{'+'.join(tags)}",
        uplink=dataclasses.replace(profile.uplink, **changes),
        downlink=dataclasses.replace(profile.downlink, **changes))


def _fly_options(params: RunParams, mission_file: Path):
    """``FlyOptions`` for a run; jitter and loss build a modified ``FlyOptions.link_profile``."""
    from gcs.flight.options import FlyOptions
    from gcs.ground.mission import load_mission

    kw: dict = dict(mission=mission_file, controller=params.controller, mode=params.mode,
                    plant=params.plant, link=params.link, lockstep=True, seed=params.seed,
                    write_records=False, telemetry=None, predict=params.predict,
                    sensor_noise=params.sensor_noise, mass_scale=params.mass_scale,
                    motor_thrust_factor=tuple(params.motor_thrust_factor),
                    latency_ms=params.latency_ms)
    if params.jitter_ms is not None or params.loss is not None:
        kw["link_profile"] = link_profile_for(params, load_mission(mission_file))
        kw["latency_ms"] = None  # already in the profile
    return FlyOptions(**kw)


def run_one(task: dict) -> dict:
    """Fly one run (``task``: ``{"params": RunParams.to_dict(), "mission_file": str}``) and
    return its table row: ``run_id``, the parameter columns, every metric flattened, ``error``.

    This is what the executors call: top level, plain data in and out."""
    from gcs.flight.run import fly

    raw = dict(task["params"])
    raw["motor_thrust_factor"] = tuple(raw["motor_thrust_factor"])
    params = RunParams(**raw)
    row: dict = {"run_id": params.run_id, **params.columns()}
    try:
        metrics = dict(fly(_fly_options(params, Path(task["mission_file"]))).metrics)
    except BadInputError as exc:  # a run the grid cannot fly: record why, do not retry
        row["error"] = f"{type(exc).__name__}: {exc}"
        return row
    except Exception as exc:  # a bug in a run must not take the sweep down with it
        log.exception("run %s failed", params.run_id)
        row["error"] = f"{type(exc).__name__}: {exc}".splitlines()[0]
        return row
    metrics["mission_name"] = metrics.pop("mission")
    for k in ("controller", "mode", "plant", "seed"):
        metrics.pop(k, None)  # already columns
    row.update(flatten(metrics))
    row["error"] = None
    return row


# ---- the results table -------------------------------------------------------------------

class ResultStore:
    """``OUT/results/part-<run_id>.parquet``: one whole file per finished run.

    A part is written to a hidden temporary name, fsynced, then renamed into place
    (``os.replace`` is atomic), so readers and a resumed sweep only ever see whole parts."""

    def __init__(self, out_dir: str | Path) -> None:
        self.out_dir = Path(out_dir)
        self.dir = self.out_dir / RESULTS_DIR

    def part_path(self, run_id: str) -> Path:
        return self.dir / f"{PART_PREFIX}{run_id}.parquet"

    def done_ids(self) -> set[str]:
        if not self.dir.is_dir():
            return set()
        return {p.name[len(PART_PREFIX):-len(".parquet")]
                for p in self.dir.glob(f"{PART_PREFIX}*.parquet")}

    def failed_ids(self) -> set[str]:
        """Run ids whose part records an ``error`` (a resumed sweep flies them again)."""
        import pyarrow.parquet as pq

        out = set()
        if self.dir.is_dir():
            for p in self.dir.glob(f"{PART_PREFIX}*.parquet"):
                t = pq.read_table(p, columns=["run_id", "error"])
                if t.column("error")[0].as_py() is not None:
                    out.add(t.column("run_id")[0].as_py())
        return out

    def clean_partial(self) -> int:
        """Remove temporary files a killed sweep left behind; returns how many."""
        n = 0
        if self.dir.is_dir():
            for p in self.dir.glob(".tmp-*"):
                p.unlink(missing_ok=True)
                n += 1
        return n

    def write(self, row: dict) -> Path:
        import pyarrow as pa
        import pyarrow.parquet as pq

        self.dir.mkdir(parents=True, exist_ok=True)
        final = self.part_path(row["run_id"])
        tmp = self.dir / f".tmp-{row['run_id']}-{os.getpid()}.parquet"
        table = pa.Table.from_pylist([row])
        with open(tmp, "wb") as fh:
            pq.write_table(table, fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, final)
        with contextlib.suppress(OSError):  # make the rename itself durable
            fd = os.open(self.dir, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
        return final

    def read(self):
        """All parts as one ``pyarrow.Table`` (schemas unified), sorted by ``run_id``."""
        return read_results(self.out_dir)


def read_results(out_dir: str | Path):
    """The results table of a sweep directory, sorted by ``run_id``."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = sorted((Path(out_dir) / RESULTS_DIR).glob(f"{PART_PREFIX}*.parquet"))
    if not parts:
        return pa.table({"run_id": pa.array([], pa.string())})
    tables = [pq.read_table(p) for p in parts]
    table = pa.concat_tables(tables, promote_options="permissive")
    return table.sort_by("run_id")


# ---- executors -------------------------------------------------------------------------------

#: how often a pool worker checks that the sweep's process is still alive
PARENT_POLL_S = 0.5


def _watch_parent(parent_pid: int, poll_s: float = PARENT_POLL_S) -> None:
    """End this worker as soon as ``parent_pid`` (the sweep) is gone: a worker's parent is the
    forkserver, so the kernel's parent-death signal cannot tell it (issue 12, row 17).  The
    forkserver and the resource tracker end by themselves once their last client is gone."""
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            try:
                os.kill(parent_pid, 0)
            except ProcessLookupError:
                os._exit(3)
            except PermissionError:  # pid reused by another user's process: ours is gone
                os._exit(3)

    threading.Thread(target=watch, name="sweep-parent-watch", daemon=True).start()


def _init_worker(parent_pid: int | None = None) -> None:
    """A pool worker imports the flight code once (and keeps its maths single-threaded), and
    watches the sweep's process."""
    if parent_pid is not None:
        _watch_parent(parent_pid)
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    import fnn.pid  # noqa: F401
    import gcs.flight.run  # noqa: F401


_DASK_URL = re.compile(r"^dask://(?P<host>[^:/]+|\[[0-9a-fA-F:]+\]):(?P<port>\d{1,5})/?$")


def parse_executor(spec: str) -> tuple[str, str | None]:
    """``local`` → ("local", None); ``dask://HOST:PORT`` → ("dask", "tcp://HOST:PORT")."""
    if spec == "local":
        return "local", None
    m = _DASK_URL.match(spec)
    if not m or not 0 < int(m["port"]) < 65536:
        raise BadInputError(f"--executor: expected local or dask://HOST:PORT, got {spec!r}")
    return "dask", f"tcp://{m['host']}:{m['port']}"


@contextlib.contextmanager
def open_executor(spec: str = "local", workers: int | None = None) -> Iterator[cf.Executor]:
    """A ``concurrent.futures.Executor`` for ``spec`` (see :func:`parse_executor`)."""
    kind, address = parse_executor(spec)
    if workers is not None and workers < 1:
        raise BadInputError(f"--workers: must be >= 1, got {workers}")
    if kind == "local":
        ctx = multiprocessing.get_context("forkserver")
        with cf.ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1,
                                    mp_context=ctx, initializer=_init_worker,
                                    initargs=(os.getpid(),)) as pool:
            yield pool
        return
    from distributed import Client

    if workers is not None:
        log.warning("--workers is ignored with a Dask scheduler (it has its own workers)")
    try:
        client = Client(address, timeout="10s")
    except (OSError, TimeoutError) as exc:
        raise SweepError(f"--executor: cannot reach the Dask scheduler at {address}: {exc}"
                         ) from None
    try:
        yield client.get_executor(pure=False)
    finally:
        client.close()


# ---- the sweep -------------------------------------------------------------------------------

@dataclass(frozen=True)
class SweepSummary:
    out_dir: Path
    total: int  # runs in the (filtered) grid
    skipped: int  # already in the table (resume)
    ran: int
    errors: int  # runs that raised (recorded with an ``error`` column)


def parse_filters(items: Sequence[str]) -> dict[str, list[str]]:
    """``KEY=VALUE[,VALUE…]`` restrictions of the grid (``--only``)."""
    out: dict[str, list[str]] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or key not in PARAM_NAMES or not value:
            raise BadInputError(f"--only: expected KEY=VALUE with KEY one of "
                                f"{', '.join(PARAM_NAMES)}, got {item!r}")
        out.setdefault(key, []).extend(v.strip() for v in value.split(","))
    return out


def _matches(value: Any, wanted: list[str]) -> bool:
    for w in wanted:
        if isinstance(value, bool) or value is None:
            if str(value).lower() == w.lower():
                return True
        elif isinstance(value, int | float):
            with contextlib.suppress(ValueError):
                if math.isclose(float(value), float(w), abs_tol=1e-9):
                    return True
        elif isinstance(value, tuple):
            if ",".join(f"{x:g}" for x in value) == w:
                return True
        elif str(value) == w:
            return True
    return False


def select_runs(runs: Sequence[RunParams], filters: dict[str, list[str]]) -> list[RunParams]:
    """The runs whose parameters match every filter (values compared numerically)."""
    if not filters:
        return list(runs)
    out = [r for r in runs if all(_matches(getattr(r, k), v) for k, v in filters.items())]
    if not out:
        raise BadInputError(f"--only: no run of the grid matches {filters}")
    return out


def write_marker(out_dir: Path, spec: SweepSpec, source: str) -> None:
    marker = {"kind": MARKER_KIND, "version": 1, "spec_source": source,
              "spec": spec.model_dump(mode="json"), "axes": spec.axes(),
              "swept": spec.swept(), "runs": len(spec.runs())}
    tmp = out_dir / f".{MARKER}.tmp"
    tmp.write_text(json.dumps(marker, indent=2))
    os.replace(tmp, out_dir / MARKER)


def read_marker(out_dir: str | Path) -> dict:
    p = Path(out_dir) / MARKER
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise BadInputError(f"{out_dir}: not a sweep directory (no readable {MARKER}: {exc})"
                            ) from None
    if data.get("kind") != MARKER_KIND:
        raise BadInputError(f"{p}: not a gcs sweep marker")
    return data


def is_sweep_dir(path: str | Path) -> bool:
    p = Path(path)
    return (p / MARKER).is_file() or (p / RESULTS_DIR).is_dir()


def run_sweep(spec: SweepSpec, out_dir: str | Path, executor: str = "local",
              workers: int | None = None, resume: bool = False,
              filters: dict[str, list[str]] | None = None, source: str = "<spec>",
              base_dir: Path | None = None,
              on_result: Callable[[dict, int, int], None] | None = None,
              on_start: Callable[[int, int], None] | None = None) -> SweepSummary:
    """Run every (filtered) grid point not yet in ``out_dir``'s table; write rows as runs end.

    ``on_start(pending, total)`` is called once before the first run, ``on_result(row, done,
    pending)`` after each row is on disk."""
    out = Path(out_dir)
    store = ResultStore(out)
    if store.done_ids() and not resume:
        raise BadInputError(f"--out {out}: already holds sweep results; pass --resume to "
                            "continue it, or choose another directory")
    kind, _ = parse_executor(executor)  # validate before touching the disk
    if workers is not None and workers < 1:
        raise BadInputError(f"--workers: must be >= 1, got {workers}")
    select_runs(spec.runs(), filters or {})
    check_output_dir(out, "--out")
    out.mkdir(parents=True, exist_ok=True)
    if store.clean_partial():
        log.info("removed partial result files of an interrupted sweep")
    write_marker(out, spec, source)
    runs = select_runs(spec.runs(), filters or {})
    done = store.done_ids() - store.failed_ids()
    pending = [r for r in runs if r.run_id not in done]
    skipped = len(runs) - len(pending)
    if on_start is not None:
        on_start(len(pending), len(runs))
    errors = 0
    n = 0
    if pending:
        with open_executor(executor, workers) as pool:
            futures = [pool.submit(run_one, {
                "params": r.to_dict(),
                "mission_file": str(mission_path(r.mission, base_dir).resolve())})
                for r in pending]
            try:
                for fut in cf.as_completed(futures):
                    row = fut.result()
                    store.write(row)
                    n += 1
                    errors += row.get("error") is not None
                    if on_result is not None:
                        on_result(row, n, len(pending))
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
    log.info("sweep %s: %d run(s), %d skipped, %d error(s) (%s executor)", spec.name, n,
             skipped, errors, kind)
    return SweepSummary(out, len(runs), skipped, n, errors)
