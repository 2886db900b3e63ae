"""The seed's chapter 4 open-loop experiments: constant voltages from rest at the origin."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from core.vehicle import VehicleParams
from sitl_plant.errors import PlantConfigError
from sitl_plant.plant import Plant, make_model


@dataclass(frozen=True)
class OpenLoopResult:
    model: str
    volts: tuple[float, float, float, float]
    t_s: float
    position_ned_m: list[float]
    velocity_ned_mps: list[float]
    euler_deg: list[float]
    motor_speed_rad_s: list[float]

    def to_dict(self) -> dict:
        return asdict(self)


# The seed's experiments (section 4.2): name -> (volts, what the seed reports after 4 s)
THESIS_EXPERIMENTS: dict[str, tuple[tuple[float, float, float, float], str]] = {
    "hover": ((4.4824, 4.4824, 4.4824, 4.4824), "holds still (4.48 V, 226.94 rad/s)"),
    "roll": ((4.52, 4.5198, 4.52, 4.5202), "roll -3.33 deg, 0.77 m west"),
    "pitch": ((4.5199, 4.52, 4.5201, 4.52), "theta +1.67 deg (nose down), 0.39 m north"),
    "yaw": ((4.525, 4.515, 4.525, 4.515), "yaw 6.72 deg"),
}


def run_open_loop(
    model_name: str,
    volts: tuple[float, ...] | list[float],
    duration_s: float,
    params: VehicleParams,
    dt_s: float = 1e-3,
) -> OpenLoopResult:
    """Start at rest at the origin with each motor at the steady speed of its voltage (as the
    seed's chapter 4 does) and integrate with the voltages held for ``duration_s``."""
    if len(volts) != 4:
        raise PlantConfigError(f"volts: expected 4 values, got {len(volts)}", "volts")
    v = np.asarray(volts, dtype=float)
    if not np.all(np.isfinite(v)) or np.any(v < 0) or np.any(v > params.max_motor_voltage_v):
        raise PlantConfigError(
            f"volts: each must be within 0..{params.max_motor_voltage_v} V", "volts"
        )
    if not np.isfinite(duration_s) or duration_s < 0:
        raise PlantConfigError(f"duration: must be >= 0 seconds, got {duration_s}", "duration")
    if not np.isfinite(dt_s) or dt_s <= 0 or dt_s > 0.05:
        raise PlantConfigError(f"dt: must be within (0, 0.05] seconds, got {dt_s}", "dt")
    model = make_model(model_name)
    x0 = model.initial_state(params, motor_speed_rad_s=params.steady_speed_rad_s(v))
    plant = Plant(model, params, x0, dt_s=dt_s)
    n = int(round(duration_s / dt_s))
    plant.step(v, None, n)
    tr = plant.truth()
    return OpenLoopResult(
        model=model_name,
        volts=tuple(float(a) for a in v),
        t_s=n * dt_s,
        position_ned_m=[float(a) for a in tr.position_ned_m],
        velocity_ned_mps=[float(a) for a in tr.velocity_ned_mps],
        euler_deg=[float(a) for a in tr.euler_deg],
        motor_speed_rad_s=[float(a) for a in tr.motor_speed_rad_s],
    )
