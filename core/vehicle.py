"""The vehicle's parameters: a frozen dataclass loaded from ``configs/vehicles/*.yaml``.

The YAML field names carry their units; so do the dataclass fields.  Derived constants of the
seed's equations (thrust per volt squared, steady motor speed, hover voltage) are properties.
The file is validated by :class:`VehicleFile` (pydantic, ``core.config``): a bad file raises
:class:`VehicleFileError` naming ``file:line: field: problem``.  Keys starting ``x_`` are kept
(``VehicleParams.extra``) and ignored.

Two fields describe the plant the vehicle flies in rather than the vehicle file:
``has_motor_lag`` and ``yaw_sign`` (``VehicleParams.for_plant(model)`` sets them from a plant
model), so controllers read them from the parameters instead of asking which model runs.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, StrictBool

from core.config import FiniteFloat, PositiveFloat, read_yaml, validate
from core.errors import BadInput
from core.resources import config_path, resolve

THRUST_LAWS = ("seed-static", "kf-omega2")
DEFAULT_VEHICLE = config_path("vehicles", "poyi2014.yaml")


class VehicleFileError(BadInput):
    """A vehicle file (or mapping) is invalid; ``field`` names the offending field."""


class PlantTraits(Protocol):
    """What ``VehicleParams.for_plant`` reads of a plant model."""

    has_motor_lag: bool
    yaw_sign: float


@dataclass(frozen=True)
class VehicleParams:
    """Physical parameters of the quad-rotor (Table 4-1 of the seed and the full model's extras)."""

    name: str
    mass_kg: float
    arm_length_m: float
    inertia_xx_kg_m2: float
    inertia_yy_kg_m2: float
    inertia_zz_kg_m2: float
    propeller_radius_m: float
    figure_of_merit: float
    rotor_inertia_kg_m2: float
    motor_resistance_ohm: float
    motor_speed_constant_v_s_per_rad: float
    motor_torque_constant_n_m_per_a: float
    motor_efficiency: float
    thrust_torque_constant_n_s2: float
    gravity_mps2: float
    rotor_drag_coefficient_n_m_s2: float
    air_density_kg_m3: float
    max_motor_speed_rad_s: float = 380.0
    max_motor_voltage_v: float = 12.6
    rotor_spin_ccw: tuple[bool, bool, bool, bool] = (True, False, True, False)
    drag_area_horizontal_m2: float = 0.021873
    drag_area_vertical_m2: float = 0.021873
    thrust_law: str = "seed-static"
    axial_inflow: bool = True
    # Per-motor thrust factors (1.0 = nominal); a degraded motor is e.g. 0.9.
    motor_thrust_factor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    ground_down_m: float = 0.0
    # An additive correction of each rotor's static thrust: values at CORRECTION_KNOTS evenly
    # spaced rotor speeds over thrust_correction_range_rad_s = (lo, hi), linear in between,
    # held at the end values outside; (0, 0) = off.  The chapter 6 neural compensation
    # (``gcs fly --compensated``) fills it from the network's curve.
    thrust_correction_n: tuple[float, ...] = (0.0,) * 16
    thrust_correction_range_rad_s: tuple[float, float] = (0.0, 0.0)
    # ---- how the plant this vehicle flies in behaves (not read from the vehicle file) --------
    #: rotor thrust follows the rotor speed, which lags the voltage (a real vehicle and the
    #: ``full`` model); False where thrust follows V^2 instantly (the seed's ``thesis`` model).
    #: Controllers enable their motor-lag lead only where it is True.
    has_motor_lag: bool = True
    #: the sign relating a positive FRD yaw torque demand to the 1-3 minus 2-4 rotor pair
    #: difference: +1 physically (rotors 1 and 3 counter-clockwise), -1 for the seed's mirrored
    #: (3-82) of the ``thesis`` model
    yaw_sign: float = 1.0
    extra: dict = field(default_factory=dict, compare=False, hash=False)

    # ---- derived constants of the seed's equations -------------------------------------------
    @property
    def disc_area_m2(self) -> float:
        return math.pi * self.propeller_radius_m**2

    @property
    def thrust_per_volt2_n(self) -> float:
        """k_V of (3-73): F = 2 rho A (f eta k_t / k_q)^2 V^2."""
        ratio = (
            self.figure_of_merit
            * self.motor_efficiency
            * self.thrust_torque_constant_n_s2
            / self.motor_torque_constant_n_m_per_a
        )
        return 2.0 * self.air_density_kg_m3 * self.disc_area_m2 * ratio**2

    @property
    def motor_quad_v_s2(self) -> float:
        """R D / k_q: the Omega^2 coefficient of the steady voltage of (3-65)."""
        return (
            self.motor_resistance_ohm
            * self.rotor_drag_coefficient_n_m_s2
            / self.motor_torque_constant_n_m_per_a
        )

    @property
    def motor_gain(self) -> float:
        """k_q / (R J): Omega_dot = gain * (V - k_e Omega - (R D/k_q) Omega^2), from (3-65)."""
        return self.motor_torque_constant_n_m_per_a / (
            self.motor_resistance_ohm * self.rotor_inertia_kg_m2
        )

    def steady_voltage_v(self, omega_rad_s):
        """V_ss(Omega) = (R D / k_q) Omega^2 + k_e Omega, the steady voltage of (3-65)."""
        return self.motor_quad_v_s2 * omega_rad_s**2 + (
            self.motor_speed_constant_v_s_per_rad * omega_rad_s
        )

    def steady_speed_rad_s(self, volts):
        """The positive root of V = (R D/k_q) Omega^2 + k_e Omega (the seed's eq. 4-11)."""
        a = self.motor_quad_v_s2
        b = self.motor_speed_constant_v_s_per_rad
        v = np.maximum(np.asarray(volts, dtype=float), 0.0)
        return (-b + np.sqrt(b * b + 4 * a * v)) / (2 * a)

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_mps2

    @property
    def hover_voltage_v(self) -> float:
        """All four motors equal, thrust = weight (the seed's eq. 4-10, 4.48 V)."""
        return math.sqrt(self.weight_n / (4.0 * self.thrust_per_volt2_n))

    @property
    def hover_speed_rad_s(self) -> float:
        return float(self.steady_speed_rad_s(self.hover_voltage_v))

    @property
    def kf_n_s2(self) -> float:
        """k_F of the optional F = k_F Omega^2 law, matched to the seed's curve at hover."""
        return (self.weight_n / 4.0) / self.hover_speed_rad_s**2

    @property
    def spin_sign(self) -> tuple[float, float, float, float]:
        """+1 for a rotor turning counter-clockwise seen from above (its reaction yaws the body
        clockwise, i.e. a positive FRD yaw torque), -1 for clockwise."""
        return tuple(1.0 if c else -1.0 for c in self.rotor_spin_ccw)

    def thrust_correction_at(self, omega_rad_s):
        """The additive per-rotor thrust correction at ``omega_rad_s`` (0 when off)."""
        lo, hi = self.thrust_correction_range_rad_s
        w = np.asarray(omega_rad_s, dtype=float)
        if hi <= lo:
            return np.zeros_like(w)
        knots = np.linspace(lo, hi, len(self.thrust_correction_n))
        return np.interp(w, knots, np.asarray(self.thrust_correction_n, dtype=float))

    def replace(self, **changes) -> VehicleParams:
        return dataclasses.replace(self, **changes)

    def for_plant(self, plant: PlantTraits) -> VehicleParams:
        """These parameters as flown in ``plant`` (anything with ``has_motor_lag`` and
        ``yaw_sign``, e.g. a ``sitl_plant`` model): what a controller is built with."""
        return dataclasses.replace(self, has_motor_lag=bool(plant.has_motor_lag),
                                   yaw_sign=float(plant.yaw_sign))


_D = {f.name: f.default for f in dataclasses.fields(VehicleParams)}


class VehicleFile(BaseModel):
    """The schema of ``configs/vehicles/*.yaml`` (every physical constant finite and > 0)."""

    model_config = ConfigDict(extra="forbid")

    name: Annotated[str, Field(min_length=1)]
    mass_kg: PositiveFloat
    arm_length_m: PositiveFloat
    inertia_xx_kg_m2: PositiveFloat
    inertia_yy_kg_m2: PositiveFloat
    inertia_zz_kg_m2: PositiveFloat
    propeller_radius_m: PositiveFloat
    figure_of_merit: PositiveFloat
    rotor_inertia_kg_m2: PositiveFloat
    motor_resistance_ohm: PositiveFloat
    motor_speed_constant_v_s_per_rad: PositiveFloat
    motor_torque_constant_n_m_per_a: PositiveFloat
    motor_efficiency: PositiveFloat
    thrust_torque_constant_n_s2: PositiveFloat
    gravity_mps2: PositiveFloat
    rotor_drag_coefficient_n_m_s2: PositiveFloat
    air_density_kg_m3: PositiveFloat
    max_motor_speed_rad_s: PositiveFloat = _D["max_motor_speed_rad_s"]
    max_motor_voltage_v: PositiveFloat = _D["max_motor_voltage_v"]
    rotor_spin_ccw: tuple[bool, bool, bool, bool] = _D["rotor_spin_ccw"]
    drag_area_horizontal_m2: FiniteFloat = _D["drag_area_horizontal_m2"]
    drag_area_vertical_m2: FiniteFloat = _D["drag_area_vertical_m2"]
    thrust_law: Literal["seed-static", "kf-omega2"] = _D["thrust_law"]
    axial_inflow: StrictBool = _D["axial_inflow"]
    motor_thrust_factor: tuple[FiniteFloat, FiniteFloat, FiniteFloat, FiniteFloat] = \
        _D["motor_thrust_factor"]
    ground_down_m: FiniteFloat = _D["ground_down_m"]
    thrust_correction_n: tuple[(FiniteFloat,) * 16] = _D["thrust_correction_n"]  # type: ignore[valid-type]
    thrust_correction_range_rad_s: tuple[FiniteFloat, FiniteFloat] = \
        _D["thrust_correction_range_rad_s"]


def params_from_dict(data, source: str = "<dict>", lines=None,
                     error: type[BadInput] = VehicleFileError) -> VehicleParams:
    """Validate a mapping of vehicle-file fields into ``VehicleParams``; errors (``error``)
    name the field (and its line when ``lines`` has it)."""
    extra = {}
    if isinstance(data, dict):
        extra = {k: v for k, v in data.items() if isinstance(k, str) and k.startswith("x_")}
        data = {k: v for k, v in data.items() if k not in extra}
    model = validate(VehicleFile, data, source, lines, error, "vehicle file")
    return VehicleParams(**dict(model), extra=extra)


def load_vehicle(path: str | Path | None = None,
                 error: type[BadInput] = VehicleFileError) -> VehicleParams:
    """Load a vehicle file (default: the seed's vehicle, ``configs/vehicles/poyi2014.yaml``)."""
    data, lines, source = read_yaml(resolve(path) if path is not None else DEFAULT_VEHICLE,
                                    error, "vehicle file")
    return params_from_dict(data, source, lines, error)


__all__ = ["DEFAULT_VEHICLE", "THRUST_LAWS", "PlantTraits", "VehicleFile", "VehicleFileError",
           "VehicleParams", "load_vehicle", "params_from_dict"]
