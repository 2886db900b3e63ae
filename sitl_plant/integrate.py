"""Fixed-step integration, kept apart from the models.

``rk4_step`` is the reference: classic Runge-Kutta 4 over any model's pure ``derivative``,
followed by the model's ``project`` (ground, quaternion norm, motor limits).  Inputs (voltages,
wind) are held constant across a step (zero-order hold), as a 1 kHz firmware loop would.
``sitl_plant.kernels`` holds compiled versions of the same step for speed; tests check that the
two agree.
"""

from __future__ import annotations

import numpy as np

from core.vehicle import VehicleParams
from sitl_plant.model import PlantModel

DEFAULT_DT_S = 1e-3  # 1 kHz


def rk4_step(
    model: PlantModel,
    t: float,
    x: np.ndarray,
    u: np.ndarray,
    dt: float,
    params: VehicleParams,
    wind_ned_mps: np.ndarray | None = None,
) -> np.ndarray:
    """One RK4 step of ``model`` from ``(t, x)`` with ``u`` and wind held over ``dt``."""
    f = model.derivative
    k1 = f(t, x, u, params, wind_ned_mps)
    k2 = f(t + dt / 2, x + dt / 2 * k1, u, params, wind_ned_mps)
    k3 = f(t + dt / 2, x + dt / 2 * k2, u, params, wind_ned_mps)
    k4 = f(t + dt, x + dt * k3, u, params, wind_ned_mps)
    return model.project(x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4), params)


def simulate(
    model: PlantModel,
    x0: np.ndarray,
    u: np.ndarray,
    duration_s: float,
    params: VehicleParams,
    dt: float = DEFAULT_DT_S,
    wind_ned_mps: np.ndarray | None = None,
) -> np.ndarray:
    """Integrate with constant inputs for ``duration_s``; returns the final state."""
    if duration_s < 0:
        raise ValueError(f"duration_s must be >= 0, got {duration_s}")
    if dt <= 0:
        raise ValueError(f"dt must be > 0, got {dt}")
    n = int(round(duration_s / dt))
    x = np.asarray(x0, dtype=float)
    for k in range(n):
        x = rk4_step(model, k * dt, x, u, dt, params, wind_ned_mps)
    return x
