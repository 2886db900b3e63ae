"""Missions: ``configs/missions/*.yaml`` validated with pydantic into a frozen :class:`Mission`.

A mission is a take-off from ``start_ned_m`` to ``takeoff_alt_m`` above it, a hover-settle, then
straight legs between waypoints flown at each waypoint's ``speed_mps``, stopping at the last
one.  Everything is NED (north, east, down; metres); ``at_s`` of wind events counts from the
start of the first leg.  The schema is documented in ``docs/MISSIONS.md``.

A bad file raises :class:`MissionError` (a :class:`gcs.errors.BadInputError`, exit 2) whose one
line names the file, the YAML line and the field path, e.g.
``configs/missions/x.yaml:12: waypoints[0].speed_mps: Input should be greater than 0``.
Line numbers come from a SafeLoader that keeps the composed node tree (``start_mark.line``).

The ``wind:`` mapping is validated for shape only and handed on as a plain dict
(:meth:`Mission.wind_config`) to ``sitl_plant.wind.wind_from_config``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Any, Literal, NamedTuple

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from core.config import (
    FieldError,
    dotted,
    line_of,
    parse_dotted,
    validation_field,
)
from core.config import compose_with_lines as _compose_strict
from core.limits import Duration, Period, Rate, WindComponent, WindSigma
from core.resources import config_path, display, resolve
from gcs.errors import BadInputError

MISSION_DIR = config_path("missions")
LINK_DIR = config_path("links")

Vec3 = tuple[float, float, float]
FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class MissionError(BadInputError):
    """A mission file is invalid.  ``str()`` is one line: ``file:line: field: why``."""

    def __init__(self, source: str, field: str, why: str, line: int | None = None) -> None:
        self.source = source
        self.field = field
        self.why = why
        self.line = line
        where = f"{source}:{line}" if line is not None else source
        super().__init__(f"{where}: {field}: {why}" if field else f"{where}: {why}", field)

    @classmethod
    def at(cls, source: str, field: str, why: str, line: int | None = None) -> MissionError:
        return cls(source, field, why, line)




# ---- the schema ----------------------------------------------------------------------------

class _Strict(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class Waypoint(_Strict):
    """A leg's end point: fly there at ``speed_mps``; arrived within ``tolerance_m``; hold."""

    ned_m: tuple[FiniteFloat, FiniteFloat, FiniteFloat]
    speed_mps: Positive
    tolerance_m: Positive = 0.25
    hold_s: NonNegative = 0.0


class WindEvent(_Strict):
    """From ``at_s`` (seconds after the first leg starts) the steady wind becomes this."""

    at_s: NonNegative
    steady_ned_mps: tuple[WindComponent, WindComponent, WindComponent]


class Gust(_Strict):
    """Turbulence added to the steady wind (``sitl_plant.wind`` turns it into a model).

    ``gaussian`` (the seed's gusts): every ``period_s`` a new draw ~ N(0, ``sigma_mps``) along
    ``axis_ned``, clipped to ``clip_sigma`` standard deviations.  ``dryden``: MIL-F-8785C
    low-altitude turbulence from ``mean_wind_speed_6m_mps`` and ``altitude_m`` (or explicit
    ``sigma_mps`` / ``length_scale_m`` per u, v, w axis).  Unset fields take
    ``sitl_plant.wind``'s defaults; ``seed`` gives the gust its own generator.
    """

    model: Literal["gaussian", "dryden"] = "gaussian"
    seed: Annotated[int, Field(ge=0)] | None = None
    axis_ned: tuple[FiniteFloat, FiniteFloat, FiniteFloat] | None = None
    sigma_mps: WindSigma | tuple[WindSigma, WindSigma, WindSigma] | None = None
    # gaussian only
    period_s: Period | None = None
    clip_sigma: Positive | None = None
    # dryden only
    mean_wind_speed_6m_mps: NonNegative | None = None
    altitude_m: NonNegative | None = None
    airspeed_mps: Positive | None = None
    length_scale_m: tuple[Positive, Positive, Positive] | None = None
    sample_rate_hz: Rate | None = None

    @model_validator(mode="after")
    def _check(self) -> Gust:
        if self.model == "gaussian":
            for name in ("mean_wind_speed_6m_mps", "altitude_m", "airspeed_mps",
                         "length_scale_m", "sample_rate_hz"):
                if getattr(self, name) is not None:
                    raise FieldError(name, "a dryden field in a gaussian gust")
            if isinstance(self.sigma_mps, tuple):
                raise FieldError("sigma_mps", "a gaussian gust has one sigma (along axis_ned)")
            if self.axis_ned is not None and not any(self.axis_ned):
                raise FieldError("axis_ned", "must not be the zero vector")
        else:
            for name in ("period_s", "clip_sigma"):
                if getattr(self, name) is not None:
                    raise FieldError(name, "a gaussian field in a dryden gust")
            if self.axis_ned is not None and not math.hypot(*self.axis_ned[:2]) > 0:
                raise FieldError("axis_ned", "a dryden axis must have a horizontal part")
        return self


class Wind(_Strict):
    """Steady wind (air velocity: the direction the air moves), timed changes, and gusts."""

    steady_ned_mps: tuple[WindComponent, WindComponent, WindComponent] = (0.0, 0.0, 0.0)
    events: tuple[WindEvent, ...] = ()
    gust: Gust | None = None

    @field_validator("events")
    @classmethod
    def _sorted(cls, events: tuple[WindEvent, ...]) -> tuple[WindEvent, ...]:
        times = [e.at_s for e in events]
        if times != sorted(times):
            raise ValueError("events must be in increasing at_s order")
        return events


class Leg(NamedTuple):
    """A straight leg of the plan (unpacks as ``(start_ned_m, end_ned_m, speed_mps)``)."""

    start_ned_m: np.ndarray
    end_ned_m: np.ndarray
    speed_mps: float

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.end_ned_m - self.start_ned_m))


class Mission(_Strict):
    """A validated mission (frozen).  Vectors are NED tuples in metres or m/s."""

    name: Annotated[str, Field(min_length=1, pattern=r"^[A-Za-z0-9_.\-]+$")]
    description: str = ""
    duration_s: Duration
    start_ned_m: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = (0.0, 0.0, 0.0)
    takeoff_alt_m: Positive
    takeoff_speed_mps: Positive = 0.5
    hover_settle_s: NonNegative = 3.0
    yaw_deg: Annotated[float, Field(ge=-180, le=180)] = 0.0
    waypoints: Annotated[tuple[Waypoint, ...], Field(min_length=1)]
    wind: Wind = Wind()
    link: Annotated[str, Field(min_length=1)] = "usb-radio-20ms"
    vehicle: Annotated[str, Field(min_length=1)] = "configs/vehicles/poyi2014.yaml"
    max_tilt_deg: Annotated[float, Field(gt=0, lt=90)] = 28.0
    max_speed_mps: Positive = 18.0
    ground_down_m: FiniteFloat = 0.0

    @model_validator(mode="after")
    def _check_plan(self) -> Mission:
        if self.start_ned_m[2] > self.ground_down_m + 1e-9:
            raise FieldError("start_ned_m", "starts below the ground (down > ground_down_m)")
        for i, wp in enumerate(self.waypoints):
            if wp.ned_m[2] >= self.ground_down_m:
                raise FieldError(f"waypoints[{i}].ned_m",
                                  "waypoint at or below the ground (NED down must be < ground)")
            if wp.speed_mps > self.max_speed_mps:
                raise FieldError(f"waypoints[{i}].speed_mps",
                                  f"exceeds max_speed_mps ({self.max_speed_mps:g})")
        for i, leg in enumerate(self.legs()):
            if leg.length_m <= self.waypoints[i].tolerance_m:
                raise FieldError(f"waypoints[{i}].ned_m",
                                  "leg shorter than its tolerance (waypoint repeats its start)")
        nominal = self.nominal_time_s()
        if self.duration_s < nominal:
            raise FieldError("duration_s", f"{self.duration_s:g} s is shorter than the "
                              f"nominal mission time {nominal:.1f} s")
        return self

    # ---- helpers ---------------------------------------------------------------------------
    @property
    def takeoff_ned_m(self) -> np.ndarray:
        """The hover point: start + [0, 0, -takeoff_alt_m]."""
        return np.asarray(self.start_ned_m, float) + np.array([0.0, 0.0, -self.takeoff_alt_m])

    @property
    def last_waypoint(self) -> Waypoint:
        return self.waypoints[-1]

    def legs(self) -> list[Leg]:
        """The straight legs: takeoff point → waypoint 0 → waypoint 1 → …"""
        points = [self.takeoff_ned_m] + [np.asarray(w.ned_m, float) for w in self.waypoints]
        return [Leg(points[i], points[i + 1], float(w.speed_mps))
                for i, w in enumerate(self.waypoints)]

    def nominal_time_s(self) -> float:
        """Climb + settle + legs at constant speed + holds (no acceleration): a lower bound."""
        t = self.takeoff_alt_m / self.takeoff_speed_mps + self.hover_settle_s
        for leg, wp in zip(self.legs(), self.waypoints, strict=True):
            t += leg.length_m / leg.speed_mps + wp.hold_s
        return t

    def wind_config(self) -> dict[str, Any]:
        """The ``wind:`` mapping as plain data for ``sitl_plant.wind.wind_from_config``."""
        return self.wind.model_dump(mode="json", exclude_none=True)

    def vehicle_path(self) -> Path:
        return resolve(self.vehicle)

    def to_yaml(self) -> str:
        return dump_mission(self)


# ---- YAML with line numbers and pydantic errors: ``core.config`` ------------------------------
def compose_with_lines(text: str | bytes, source: str) -> tuple[Any, dict[tuple, int]]:
    """Parse YAML; return (data, {path tuple: 1-based line}) for every key and item."""
    return _compose_strict(text, source, MissionError)


dotted_path = dotted
_parse_dotted = parse_dotted


def mission_from_data(data: Any, source: str = "<dict>",
                      lines: dict[tuple, int] | None = None) -> Mission:
    """Validate plain data into a :class:`Mission`; errors name the field (and line)."""
    lines = lines or {}
    if not isinstance(data, dict):
        raise MissionError(source, "", "a mission file must be a YAML mapping",
                           1 if lines else None)
    try:
        mission = Mission.model_validate(data)
    except ValidationError as exc:
        loc, why = validation_field(exc)
        raise MissionError(source, dotted_path(loc), why, line_of(loc, lines)) from None
    _check_references(mission, source, lines)
    return mission


def _check_references(mission: Mission, source: str, lines: dict[tuple, int]) -> None:
    """The vehicle file must exist; the link must be a profile in ``configs/links/``."""
    if not mission.vehicle_path().is_file():
        raise MissionError(source, "vehicle", f"no such vehicle file {mission.vehicle!r}",
                           lines.get(("vehicle",)))
    link_path = Path(mission.link)
    known = sorted(p.stem for p in LINK_DIR.glob("*.yaml"))
    if not (link_path.suffix in (".yaml", ".yml") and resolve(link_path).is_file()
            or link_path.is_file() or mission.link in known):
        raise MissionError(source, "link", f"unknown link profile {mission.link!r} "
                           f"(known: {', '.join(known) or 'none'})", lines.get(("link",)))


def load_mission_text(text: str | bytes, source: str = "<string>") -> Mission:
    data, lines = compose_with_lines(text, source)
    return mission_from_data(data, source, lines)


def resolve_mission_path(path_or_name: str | Path) -> Path:
    """A path to a YAML file, or a mission name found in ``configs/missions/``."""
    p = Path(path_or_name)
    if p.is_file():
        return p
    for cand in (MISSION_DIR / f"{path_or_name}.yaml", MISSION_DIR / f"{path_or_name}.yml",
                 MISSION_DIR / str(path_or_name)):
        if cand.is_file():
            return cand
    known = ", ".join(list_missions())
    raise MissionError(str(path_or_name), "", f"no such mission file or name (known: {known})")


def load_mission(path_or_name: str | Path) -> Mission:
    """Load and validate a mission by file path or by name in ``configs/missions/``."""
    path = resolve_mission_path(path_or_name)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise MissionError(str(path), "", f"cannot read: {exc.strerror or exc}") from None
    source = display(path)
    return load_mission_text(text, source)


def list_missions() -> list[str]:
    return sorted(p.stem for p in MISSION_DIR.glob("*.yaml"))


def dump_mission(mission: Mission) -> str:
    """YAML text that :func:`load_mission_text` reads back to an equal mission."""
    data = mission.model_dump(mode="json", exclude_none=True)
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=None)


def tilt_limit_rad(mission: Mission) -> float:
    return math.radians(mission.max_tilt_deg)
