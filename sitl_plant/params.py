"""Vehicle parameters: a frozen dataclass loaded from ``configs/vehicles/*.yaml``.

The YAML field names carry their units; so do the dataclass fields.  Derived constants of the
seed's equations (thrust per volt squared, steady motor speed, hover voltage) are properties.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from core.resources import config_path
from sitl_plant.errors import PlantConfigError

THRUST_LAWS = ("seed-static", "kf-omega2")
DEFAULT_VEHICLE = config_path("vehicles", "poyi2014.yaml")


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
        import numpy as np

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
        import numpy as np

        lo, hi = self.thrust_correction_range_rad_s
        w = np.asarray(omega_rad_s, dtype=float)
        if hi <= lo:
            return np.zeros_like(w)
        knots = np.linspace(lo, hi, len(self.thrust_correction_n))
        return np.interp(w, knots, np.asarray(self.thrust_correction_n, dtype=float))

    def replace(self, **changes) -> VehicleParams:
        return dataclasses.replace(self, **changes)


_FIELDS = {f.name: f for f in dataclasses.fields(VehicleParams) if f.name != "extra"}
#: tuple fields: name -> (length, element type)
_TUPLES = {
    "rotor_spin_ccw": (4, bool),
    "motor_thrust_factor": (4, float),
    "thrust_correction_n": (16, float),
    "thrust_correction_range_rad_s": (2, float),
}
_POSITIVE = (
    "mass_kg",
    "arm_length_m",
    "inertia_xx_kg_m2",
    "inertia_yy_kg_m2",
    "inertia_zz_kg_m2",
    "propeller_radius_m",
    "figure_of_merit",
    "rotor_inertia_kg_m2",
    "motor_resistance_ohm",
    "motor_speed_constant_v_s_per_rad",
    "motor_torque_constant_n_m_per_a",
    "motor_efficiency",
    "thrust_torque_constant_n_s2",
    "gravity_mps2",
    "rotor_drag_coefficient_n_m_s2",
    "air_density_kg_m3",
    "max_motor_speed_rad_s",
    "max_motor_voltage_v",
)


def params_from_dict(data: dict, source: str = "<dict>") -> VehicleParams:
    """Validate a mapping of YAML fields into ``VehicleParams``; errors name the field."""
    if not isinstance(data, dict):
        raise PlantConfigError(f"{source}: a vehicle file must be a mapping of fields")
    kwargs: dict = {}
    extra: dict = {}
    for key, value in data.items():
        if key not in _FIELDS:
            extra[key] = value
            continue
        if key in _TUPLES:
            size, kind = _TUPLES[key]
            if not isinstance(value, list | tuple) or len(value) != size:
                raise PlantConfigError(f"{source}: {key} must be a list of {size} values", key)
            try:
                kwargs[key] = tuple(kind(v) for v in value)
            except (TypeError, ValueError):
                raise PlantConfigError(f"{source}: {key} must hold numbers", key) from None
        elif key in ("name", "thrust_law"):
            kwargs[key] = str(value)
        elif key == "axial_inflow":
            if not isinstance(value, bool):
                raise PlantConfigError(f"{source}: {key} must be true or false", key)
            kwargs[key] = value
        else:
            try:
                kwargs[key] = float(value)
            except (TypeError, ValueError):
                raise PlantConfigError(
                    f"{source}: {key} must be a number, got {value!r}", key
                ) from None
            if not math.isfinite(kwargs[key]):
                raise PlantConfigError(f"{source}: {key} must be finite", key)
    unknown = [k for k in extra if not k.startswith("x_")]
    if unknown:
        raise PlantConfigError(f"{source}: unknown field {unknown[0]!r}", unknown[0])
    missing = [
        n
        for n, f in _FIELDS.items()
        if n not in kwargs
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        raise PlantConfigError(f"{source}: missing field {missing[0]!r}", missing[0])
    for key in _POSITIVE:
        if key in kwargs and kwargs[key] <= 0:
            raise PlantConfigError(f"{source}: {key} must be > 0, got {kwargs[key]}", key)
    if kwargs.get("thrust_law", "seed-static") not in THRUST_LAWS:
        raise PlantConfigError(
            f"{source}: thrust_law must be one of {', '.join(THRUST_LAWS)}", "thrust_law"
        )
    return VehicleParams(**kwargs, extra=extra)


def load_vehicle(path: str | Path | None = None) -> VehicleParams:
    """Load a vehicle file (default: the seed's vehicle, ``configs/vehicles/poyi2014.yaml``)."""
    p = Path(path) if path is not None else DEFAULT_VEHICLE
    if not p.is_file():
        raise PlantConfigError(f"vehicle file not found: {p}", "vehicle")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        msg = f"{p}: not valid YAML ({exc})".replace("\n", " ")
        raise PlantConfigError(msg, "vehicle") from None
    return params_from_dict(data, source=str(p))
