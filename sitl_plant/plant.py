"""Model selection and a stepping plant over one vehicle or a batch.

``make_model(name)`` maps a model name to its implementation; ``Plant`` holds a state and steps
it with the compiled kernels (``sitl_plant.kernels``), the numpy reference being
``sitl_plant.integrate.rk4_step``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.modes import PlantModel as PlantModelName
from core.vehicle import VehicleParams
from sitl_plant import kernel_layout, native
from sitl_plant.errors import PlantConfigError
from sitl_plant.full import FullModel
from sitl_plant.model import PlantModel, Truth
from sitl_plant.thesis import ThesisModel

MODEL_NAMES = tuple(m.value for m in PlantModelName)


def make_model(name: str, thesis_drag: bool = False) -> PlantModel:
    """``thesis`` (the seed's 3-90) or ``full`` (6-DOF Newton-Euler)."""
    if name == PlantModelName.THESIS:
        return ThesisModel(with_drag=thesis_drag)
    if name == PlantModelName.FULL:
        return FullModel()
    raise PlantConfigError(
        f"unknown model {name!r}: choose one of {', '.join(MODEL_NAMES)}", "model"
    )


@dataclass
class Plant:
    """A vehicle (or a batch of vehicles) stepped at a fixed ``dt_s`` with RK4.

    ``x`` is ``(n,)`` or ``(N, n)``.  ``step(volts, wind, n_steps)`` holds inputs over the steps.
    """

    model: PlantModel
    params: VehicleParams
    x: np.ndarray
    dt_s: float = 1e-3
    t_s: float = 0.0

    def __post_init__(self) -> None:
        if self.dt_s <= 0:
            raise PlantConfigError(f"dt_s must be > 0, got {self.dt_s}", "dt_s")
        thesis_drag = bool(getattr(self.model, "with_drag", False))
        self._packed = kernel_layout.pack_params(self.params, thesis_drag=thesis_drag)
        self._is_full = self.model.name == PlantModelName.FULL
        self.x = np.array(self.x, dtype=np.float64, order="C", copy=True)  # never alias
        if self.x.ndim == 2:
            self._packed_batch = np.ascontiguousarray(np.tile(self._packed, (self.x.shape[0], 1)))

    @property
    def batched(self) -> bool:
        return self.x.ndim == 2

    def step(self, volts, wind_ned_mps=None, n_steps: int = 1) -> None:
        """Advance ``n_steps`` steps with voltages and wind held constant."""
        u = np.ascontiguousarray(volts, dtype=np.float64)
        if self.batched:
            n = self.x.shape[0]
            u = np.ascontiguousarray(np.broadcast_to(u, (n, 4)))
            w = np.zeros((n, 3)) if wind_ned_mps is None else wind_ned_mps
            w = np.ascontiguousarray(np.broadcast_to(np.asarray(w, dtype=np.float64), (n, 3)))
            native.step_batch(
                self.x, u, w, self._packed_batch, self.dt_s, n_steps, self._is_full
            )
        else:
            w = np.zeros(3) if wind_ned_mps is None else np.asarray(wind_ned_mps, np.float64)
            native.step_n(self.x, u, np.ascontiguousarray(w), self._packed, self.dt_s,
                           n_steps, self._is_full)
        self.t_s += n_steps * self.dt_s

    def truth(self) -> Truth:
        return self.model.truth(self.x)
