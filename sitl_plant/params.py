"""Vehicle parameters: moved to :mod:`core.vehicle` (this module re-exports them until the
issue-10 merge).  ``load_vehicle`` / ``params_from_dict`` here raise ``PlantConfigError``."""

from __future__ import annotations

from pathlib import Path

from core import vehicle as _vehicle
from core.vehicle import DEFAULT_VEHICLE, THRUST_LAWS, VehicleParams
from sitl_plant.errors import PlantConfigError


def params_from_dict(data, source: str = "<dict>", lines=None) -> VehicleParams:
    """``core.vehicle.params_from_dict`` raising ``PlantConfigError``."""
    return _vehicle.params_from_dict(data, source, lines, error=PlantConfigError)


def load_vehicle(path: str | Path | None = None) -> VehicleParams:
    """``core.vehicle.load_vehicle`` raising ``PlantConfigError``."""
    return _vehicle.load_vehicle(path, error=PlantConfigError)


__all__ = ["DEFAULT_VEHICLE", "THRUST_LAWS", "VehicleParams", "load_vehicle",
           "params_from_dict"]
