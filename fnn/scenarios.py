"""Training scenarios kept apart from evaluation (issue 11): ``configs/train/scenarios.yaml``.

A :class:`ScenarioSpec` is the distribution; :func:`draw_scenarios` draws ``count`` of them
from a ``numpy.random.Generator`` (so a seed fixes the pool).  A :class:`Scenario` is plain data:
the mission as the mapping a ``configs/missions`` file holds (take-off, settle, one straight leg
of random direction, speed and climb, hold; steady wind from any direction arriving during the
leg, Gaussian or Dryden gusts or none) and the run's variations the controller is not told
about (the link's round trip, mass scale, one weak motor, sensor noise).  ``gcs train`` tunes
``pid-tuned`` and the fuzzy-neural controller on the pool drawn from ``seed``; the test missions
``configs/missions/test-*.yaml`` are drawn once from ``test_seed`` (``python -m fnn.scenarios``
writes them) and, like the seed thesis's 11 missions, are only ever evaluated.

Pure data and numpy: nothing of ``gcs`` is imported (the missions are validated where they are
flown).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from pydantic import ConfigDict, Field

from core.config import NonNegativeFloat as NonNeg
from core.config import PositiveFloat as Pos
from core.config import read_yaml, validate
from core.errors import BadInput
from core.resources import config_path

DEFAULT_SCENARIOS = config_path("train", "scenarios.yaml")

Range = tuple[float, float]
Fraction = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]


class ScenarioSpecError(BadInput):
    """``configs/train/scenarios.yaml`` is invalid."""


@dataclass(frozen=True)
class ScenarioSpec:
    """The distribution (see ``configs/train/scenarios.yaml`` for each field's meaning)."""

    __pydantic_config__ = ConfigDict(extra="forbid")

    seed: Annotated[int, Field(ge=0)] = 0
    count: Annotated[int, Field(ge=1, le=10000)] = 16
    test_seed: Annotated[int, Field(ge=0)] = 1
    test_count: Annotated[int, Field(ge=0, le=100)] = 6
    takeoff_alt_m: Range = (1.0, 2.0)
    takeoff_speed_mps: Pos = 1.0
    hover_settle_s: NonNeg = 1.0
    leg_speed_mps: Range = (1.0, 15.0)
    leg_cruise_s: Range = (3.0, 5.0)
    climb_m: Range = (-1.0, 1.5)
    hold_s: NonNeg = 2.0
    steady_wind_mps: Range = (0.0, 8.0)
    wind_delay_s: Range = (0.0, 2.0)
    gust_none_fraction: Fraction = 0.2
    gust_gaussian_fraction: Fraction = 0.4
    gaussian_sigma_mps: Range = (0.2, 1.5)
    dryden_mean_wind_6m_mps: Range = (2.0, 10.0)
    round_trip_latency_ms: Range = (0.0, 60.0)
    mass_scale: Range = (0.8, 1.3)
    weak_motor_probability: Fraction = 0.5
    weak_motor_factor: Range = (0.8, 1.0)
    sensor_noise: bool = True

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if isinstance(value, tuple) and not (value[0] <= value[1]):
                raise ScenarioSpecError(f"scenarios: {name}: low {value[0]} above high "
                                        f"{value[1]}")
        if self.gust_none_fraction + self.gust_gaussian_fraction > 1.0:
            raise ScenarioSpecError("scenarios: gust_none_fraction + gust_gaussian_fraction "
                                    "exceed 1")
        if self.leg_speed_mps[0] <= 0 or self.takeoff_alt_m[0] <= 0:
            raise ScenarioSpecError("scenarios: leg_speed_mps and takeoff_alt_m must be > 0")


def load_scenario_spec(path: str | Path | None = None) -> ScenarioSpec:
    data, lines, source = read_yaml(path if path is not None else DEFAULT_SCENARIOS,
                                    ScenarioSpecError, "training scenarios")
    return validate(ScenarioSpec, data, source, lines, ScenarioSpecError, "training scenarios")


@dataclass(frozen=True)
class Scenario:
    """One drawn scenario: the mission mapping and the run's hidden variations."""

    name: str
    mission: dict
    latency_ms: float
    mass_scale: float
    motor_thrust_factor: tuple[float, float, float, float]
    sensor_noise: bool
    seed: int
    #: what was drawn, for the report (wind speed, gust model, leg speed ...)
    summary: dict = field(default_factory=dict)


def _u(rng, r: Range) -> float:
    return float(rng.uniform(r[0], r[1])) if r[1] > r[0] else float(r[0])


def draw_mission(spec: ScenarioSpec, rng, name: str) -> tuple[dict, dict]:
    """One mission mapping (a ``configs/missions`` file's content) and what was drawn."""
    alt = round(_u(rng, spec.takeoff_alt_m), 3)
    heading = _u(rng, (-math.pi, math.pi))
    speed = round(_u(rng, spec.leg_speed_mps), 3)
    length = speed * _u(rng, spec.leg_cruise_s)
    climb = _u(rng, spec.climb_m)
    end_down = -max(alt + climb, 0.5)
    end = [round(length * math.cos(heading), 3), round(length * math.sin(heading), 3),
           round(end_down, 3)]
    w_speed = _u(rng, spec.steady_wind_mps)
    w_dir = _u(rng, (-math.pi, math.pi))
    steady = [round(w_speed * math.cos(w_dir), 3), round(w_speed * math.sin(w_dir), 3), 0.0]
    delay = round(_u(rng, spec.wind_delay_s), 3)
    pick = float(rng.random())
    gust_seed = int(rng.integers(0, 2**31 - 1))
    axis_dir = _u(rng, (-math.pi, math.pi))
    axis = [round(math.cos(axis_dir), 4), round(math.sin(axis_dir), 4), 0.0]
    gust: dict | None
    if pick < spec.gust_none_fraction:
        gust, model = None, "none"
    elif pick < spec.gust_none_fraction + spec.gust_gaussian_fraction:
        model = "gaussian"
        gust = {"model": "gaussian", "sigma_mps": round(_u(rng, spec.gaussian_sigma_mps), 3),
                "period_s": 0.5, "axis_ned": axis, "clip_sigma": 2.0, "seed": gust_seed}
    else:
        model = "dryden"
        gust = {"model": "dryden",
                "mean_wind_speed_6m_mps": round(_u(rng, spec.dryden_mean_wind_6m_mps), 3),
                "altitude_m": 10.0, "axis_ned": axis, "seed": gust_seed}
    nominal = alt / spec.takeoff_speed_mps + spec.hover_settle_s \
        + math.dist([0.0, 0.0, -alt], end) / speed + spec.hold_s
    wind: dict = {"steady_ned_mps": [0.0, 0.0, 0.0],
                  "events": [{"at_s": delay, "steady_ned_mps": steady}]}
    if gust is not None:
        wind["gust"] = gust
    mission = {
        "name": name,
        "description": (f"drawn scenario: {speed:g} m/s leg heading "
                        f"{math.degrees(heading):.0f} deg, climb {climb:+.2f} m, wind "
                        f"{w_speed:.1f} m/s towards {math.degrees(w_dir):.0f} deg, gusts {model}"),
        "duration_s": round(nominal + 10.0, 1),
        "start_ned_m": [0.0, 0.0, 0.0],
        "takeoff_alt_m": alt,
        "takeoff_speed_mps": spec.takeoff_speed_mps,
        "hover_settle_s": spec.hover_settle_s,
        "yaw_deg": 0.0,
        "waypoints": [{"ned_m": end, "speed_mps": speed, "tolerance_m": 0.25,
                       "hold_s": spec.hold_s}],
        "wind": wind,
        "link": "usb-radio-20ms",
        "vehicle": "configs/vehicles/poyi2014.yaml",
        "max_tilt_deg": 28,
        "max_speed_mps": 18,
    }
    summary = {"leg_speed_mps": speed, "heading_deg": round(math.degrees(heading), 1),
               "climb_m": round(climb, 3), "wind_mps": round(w_speed, 3),
               "wind_to_deg": round(math.degrees(w_dir), 1), "gust": model}
    return mission, summary


def draw_scenarios(spec: ScenarioSpec, rng, count: int | None = None,
                   prefix: str = "train") -> list[Scenario]:
    """``count`` (default ``spec.count``) scenarios from ``rng``: missions and variations."""
    out = []
    for k in range(spec.count if count is None else count):
        name = f"{prefix}-{k + 1:02d}"
        mission, summary = draw_mission(spec, rng, name)
        latency = round(_u(rng, spec.round_trip_latency_ms), 2)
        mass = round(_u(rng, spec.mass_scale), 4)
        factors = [1.0, 1.0, 1.0, 1.0]
        if float(rng.random()) < spec.weak_motor_probability:
            factors[int(rng.integers(0, 4))] = round(_u(rng, spec.weak_motor_factor), 4)
        seed = int(rng.integers(0, 2**31 - 1))
        summary.update(latency_ms=latency, mass_scale=mass, motor_thrust_factor=factors)
        out.append(Scenario(name, mission, latency, mass, tuple(factors), spec.sensor_noise,
                            seed, summary))
    return out


def training_scenarios(spec: ScenarioSpec | None = None) -> list[Scenario]:
    """The training pool: ``spec.count`` scenarios from ``spec.seed``."""
    import numpy as np

    spec = spec if spec is not None else load_scenario_spec()
    return draw_scenarios(spec, np.random.default_rng(spec.seed))


def test_missions(spec: ScenarioSpec | None = None) -> list[dict]:
    """The test missions (``configs/missions/test-NN.yaml``): drawn once from ``test_seed``,
    a seed the training pool never uses.  Missions only: they are flown at the nominal link,
    mass and motors (the robustness cases vary those)."""
    import numpy as np

    spec = spec if spec is not None else load_scenario_spec()
    if spec.test_seed == spec.seed:
        raise ScenarioSpecError("scenarios: test_seed must differ from seed")
    rng = np.random.default_rng(spec.test_seed)
    return [draw_mission(spec, rng, f"test-{k + 1:02d}")[0] for k in range(spec.test_count)]


def write_test_missions(directory: str | Path, spec: ScenarioSpec | None = None) -> list[Path]:
    """Write the test missions as YAML files (``python -m fnn.scenarios``)."""
    import yaml

    spec = spec if spec is not None else load_scenario_spec()
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for m in test_missions(spec):
        p = d / f"{m['name']}.yaml"
        head = (f"# Test mission drawn by `python -m fnn.scenarios` from configs/train/"
                f"scenarios.yaml, test_seed {spec.test_seed} (never tuned on).\n")
        p.write_text(head + yaml.safe_dump(m, sort_keys=False, default_flow_style=None))
        paths.append(p)
    return paths


__all__ = ["DEFAULT_SCENARIOS", "Scenario", "ScenarioSpec", "ScenarioSpecError",
           "draw_scenarios", "load_scenario_spec", "test_missions", "training_scenarios",
           "write_test_missions"]

if __name__ == "__main__":  # pragma: no cover - writes the shipped test missions
    for path in write_test_missions(config_path("missions")):
        print(path)
