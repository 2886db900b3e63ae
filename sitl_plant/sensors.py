"""Sensors over the plant's ground truth: IMU, motion capture, motor speed, battery.

Each sensor has its own rate and its own injected ``numpy.random.Generator``.  The caller
builds a ``PlantSample`` once per physics step (``plant_sample``: ground truth, the specific
force and the applied motor voltages) and hands it to every sensor's ``update``; a sensor
returns a reading when one of its sample instants ``k / rate_hz`` has been reached, else
``None``.  Ground truth stays available separately (``PlantSample.truth``).  Frames: NED earth,
FRD body.

* IMU: gyro = body rates + bias + white noise; accelerometer = specific force + bias + white
  noise, where the specific force is the non-gravitational force per unit mass in body axes,
  f = R^T (a_ned - g_ned): at rest, or hovering level, it reads (0, 0, -9.81) m/s^2.  Bias =
  a constant vector + an optional random walk (density in units/sqrt(s)).
* Motion capture (VICON-like): position and attitude with white noise.  The default position
  noise, 3.8e-5 m per axis, is estimated from the seed's appendix D flight data
  (``data/appendix_d_flight_sample.csv``, ~62 Hz: the first differences of x, y and height,
  pooled, over sqrt 2, which removes the slow drift; tests/test_sensors.py re-estimates it);
  the default attitude noise (1 mrad) is an assumption, the seed gives no figure.
* Motor speed: the rotor speeds with white noise.
* Battery: a 3S LiPo pack.  Open-circuit voltage per cell from state of charge (a typical LiPo
  curve, 4.20 V full, 3.27 V empty), pack terminal voltage = n_cells * OCV(soc) - R_int * I,
  I = sum of the motors' currents i = (V - k_e Omega) / R (the motors' electrical equation,
  no regeneration), charge drawn integrated over the physics steps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Protocol, runtime_checkable

import numpy as np
from pydantic import ConfigDict, Field

from core.config import FiniteFloat, validate
from core.config import NonNegativeFloat as NonNeg
from core.config import PositiveFloat as Pos
from core.rotations import quat_to_matrix as quat_to_dcm
from core.vehicle import VehicleParams
from links.frames import thesis_to_ned
from sitl_plant.errors import PlantConfigError
from sitl_plant.model import PlantModel, Truth

# Motion-capture position noise estimated from appendix D (see the module docstring).
APPENDIX_D_POSITION_SIGMA_M = 3.8e-5

# A typical LiPo cell: open-circuit voltage against state of charge.
LIPO_SOC = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
LIPO_OCV_V = (3.27, 3.61, 3.69, 3.73, 3.77, 3.79, 3.82, 3.87, 3.92, 4.00, 4.10, 4.20)


@dataclass(frozen=True)
class PlantSample:
    """What sensors read at one physics step: truth, specific force (FRD) and motor volts."""

    t_s: float
    truth: Truth
    specific_force_frd_mps2: np.ndarray
    volts: np.ndarray


def specific_force_frd_mps2(model: PlantModel, params: VehicleParams, x, u, wind_ned_mps=None):
    """(total non-gravitational force) / m in body FRD, from the model's derivative:
    R^T (a_ned - g_ned)."""
    xdot = model.derivative(0.0, x, u, params, wind_ned_mps)
    sl = model.layout.slices.get("velocity_ned_mps")
    if sl is not None:
        a_ned = xdot[..., sl]
    else:
        a_ned = thesis_to_ned(xdot[..., model.layout["velocity_nwu_mps"]])
    f_ned = a_ned - np.array([0.0, 0.0, params.gravity_mps2])
    rot = quat_to_dcm(model.truth(x).quaternion)  # body -> NED
    return np.einsum("...ji,...j->...i", rot, f_ned)


def plant_sample(model: PlantModel, params: VehicleParams, x, u, t_s: float, wind_ned_mps=None):
    """A ``PlantSample`` of state ``x`` under voltages ``u`` and wind at time ``t_s``."""
    return PlantSample(
        t_s=float(t_s),
        truth=model.truth(x),
        specific_force_frd_mps2=specific_force_frd_mps2(model, params, x, u, wind_ned_mps),
        volts=np.asarray(u, dtype=float).copy(),
    )


@runtime_checkable
class Sensor(Protocol):
    """A sensor: ``update`` on every physics step, a reading when one is due."""

    rate_hz: float

    def update(self, sample: PlantSample): ...

    def reset(self) -> None: ...


class _RateGate:
    """Sample instants k / rate_hz (k = 0, 1, ...): due at the first step at or after each."""

    def __init__(self, rate_hz: float) -> None:
        self.rate_hz = rate_hz
        self._k = 0

    def due(self, t_s: float) -> bool:
        if t_s + 1e-9 < self._k / self.rate_hz:
            return False
        self._k = math.floor((t_s + 1e-9) * self.rate_hz) + 1
        return True

    def reset(self) -> None:
        self._k = 0


# ---- configs ---------------------------------------------------------------------------------
# Field types carry the constraints (``Pos``: a finite number > 0, ``NonNeg``: >= 0); the
# mappings are validated by ``config_from_dict`` (pydantic, ``core.config``).
_FORBID = ConfigDict(extra="forbid")
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]


@dataclass(frozen=True)
class ImuConfig:
    __pydantic_config__ = _FORBID

    rate_hz: Pos = 1000.0
    gyro_noise_rad_s: NonNeg = 0.005
    gyro_bias_rad_s: Vec3 = (0.0, 0.0, 0.0)
    gyro_bias_walk_rad_s_per_sqrt_s: NonNeg = 0.0
    accel_noise_mps2: NonNeg = 0.05
    accel_bias_mps2: Vec3 = (0.0, 0.0, 0.0)
    accel_bias_walk_mps2_per_sqrt_s: NonNeg = 0.0


@dataclass(frozen=True)
class MocapConfig:
    __pydantic_config__ = _FORBID

    rate_hz: Pos = 100.0
    position_noise_m: NonNeg = APPENDIX_D_POSITION_SIGMA_M
    attitude_noise_rad: NonNeg = 1e-3


@dataclass(frozen=True)
class MotorSpeedConfig:
    __pydantic_config__ = _FORBID

    rate_hz: Pos = 1000.0
    noise_rad_s: NonNeg = 0.5


@dataclass(frozen=True)
class BatteryConfig:
    __pydantic_config__ = _FORBID

    rate_hz: Pos = 10.0
    n_cells: Annotated[int, Field(gt=0)] = 3
    #: a 3S 6000 mAh pack: hovers 13 min to empty (10 min leave 23 %), docs/VEHICLE.md
    capacity_mah: Pos = 6000.0
    internal_resistance_ohm: NonNeg = 0.045
    initial_charge_fraction: Annotated[float, Field(ge=0, le=1, allow_inf_nan=False,
                                                    strict=True)] = 1.0
    voltage_noise_v: NonNeg = 0.0


def config_from_dict(cls, d: dict | None, section: str):
    """A sensor config dataclass from a mapping; bad fields raise ``PlantConfigError``
    (``section: field: why``)."""
    return validate(cls, {} if d is None else d, section, error=PlantConfigError,
                    what=f"{section} section")


# ---- readings --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ImuReading:
    t_s: float
    gyro_frd_rad_s: np.ndarray
    accel_frd_mps2: np.ndarray


@dataclass(frozen=True)
class MocapReading:
    t_s: float
    position_ned_m: np.ndarray
    quaternion: np.ndarray  # [w, x, y, z] body FRD -> NED
    euler_rad: np.ndarray


@dataclass(frozen=True)
class MotorSpeedReading:
    t_s: float
    motor_speed_rad_s: np.ndarray


@dataclass(frozen=True)
class BatteryReading:
    t_s: float
    voltage_v: float
    current_a: float
    remaining_pct: float


# ---- sensors ---------------------------------------------------------------------------------
class BlockNormals:
    """Standard normal draws from a Generator taken ``take(n)`` at a time but drawn in blocks.

    A ``numpy.random.Generator`` draws normals one after another, so the values of successive
    ``take(n1)``, ``take(n2)``, ... are those of successive ``rng.normal(size=n1)``,
    ``rng.normal(size=n2)``, ... (``tests/test_sensors.py`` checks it); only the Generator's
    own state runs ahead, by up to one block.  Use it only on a Generator nothing else draws
    from."""

    BLOCK = 1024

    def __init__(self, rng: np.random.Generator) -> None:
        self._rng = rng
        self._buf = np.empty(0)
        self._i = 0

    def take(self, n: int) -> np.ndarray:
        i = self._i
        if i + n > self._buf.shape[0]:
            self._buf = np.concatenate([self._buf[i:], self._rng.normal(size=self.BLOCK)])
            i = 0
        self._i = i + n
        return self._buf[i:i + n]

    def reset(self) -> None:
        self._buf = np.empty(0)
        self._i = 0


class _RandomWalk:
    """A bias: constant + random walk of density ``walk`` per sqrt(s), advanced by elapsed time."""

    def __init__(self, constant, walk: float, rng: np.random.Generator,
                 normals: BlockNormals | None = None) -> None:
        self._constant = np.asarray(constant, dtype=float)
        self._walk = walk
        self._rng = rng
        self._normals = normals
        self.value = self._constant.copy()
        self._t = None

    def advance(self, t_s: float) -> np.ndarray:
        if self._walk > 0 and self._t is not None and t_s > self._t:
            z = self._rng.normal(size=3) if self._normals is None else self._normals.take(3)
            self.value = self.value + self._walk * math.sqrt(t_s - self._t) * z
        self._t = t_s
        return self.value

    def reset(self) -> None:
        self.value = self._constant.copy()
        self._t = None


class _Seeded:
    """Keeps the Generator's initial state so ``reset`` replays the same noise.  With
    ``block_draws`` (a Generator this sensor alone draws from) the normals come from a
    ``BlockNormals``: the same values, fewer Generator calls."""

    def __init__(self, rng: np.random.Generator, block_draws: bool = False) -> None:
        self._rng = rng
        self._rng_state = rng.bit_generator.state
        self._normals = BlockNormals(rng) if block_draws else None

    def _normal(self, n: int) -> np.ndarray:
        """What ``rng.normal(size=n)`` gives."""
        return self._rng.normal(size=n) if self._normals is None else self._normals.take(n)

    def _reset_rng(self) -> None:
        self._rng.bit_generator.state = self._rng_state
        if self._normals is not None:
            self._normals.reset()


class Imu(_Seeded):
    """Gyro and accelerometer in FRD."""

    def __init__(self, config: ImuConfig, rng: np.random.Generator,
                 block_draws: bool = False) -> None:
        super().__init__(rng, block_draws)
        self.config = config
        self.rate_hz = config.rate_hz
        self._gate = _RateGate(config.rate_hz)
        self._gyro_bias = _RandomWalk(
            config.gyro_bias_rad_s, config.gyro_bias_walk_rad_s_per_sqrt_s, rng, self._normals
        )
        self._accel_bias = _RandomWalk(
            config.accel_bias_mps2, config.accel_bias_walk_mps2_per_sqrt_s, rng, self._normals
        )

    def update(self, sample: PlantSample) -> ImuReading | None:
        if not self._gate.due(sample.t_s):
            return None
        c = self.config
        gb = self._gyro_bias.advance(sample.t_s)
        ab = self._accel_bias.advance(sample.t_s)
        gyro = sample.truth.rates_frd_rad_s + gb + c.gyro_noise_rad_s * self._normal(3)
        acc = sample.specific_force_frd_mps2 + ab + c.accel_noise_mps2 * self._normal(3)
        return ImuReading(sample.t_s, gyro, acc)

    @property
    def gyro_bias_rad_s(self) -> np.ndarray:
        return self._gyro_bias.value.copy()

    @property
    def accel_bias_mps2(self) -> np.ndarray:
        return self._accel_bias.value.copy()

    def reset(self) -> None:
        self._reset_rng()
        self._gate.reset()
        self._gyro_bias.reset()
        self._accel_bias.reset()


class Mocap(_Seeded):
    """Motion capture: noisy position (NED) and attitude (a small random rotation)."""

    def __init__(self, config: MocapConfig, rng: np.random.Generator,
                 block_draws: bool = False) -> None:
        super().__init__(rng, block_draws)
        self.config = config
        self.rate_hz = config.rate_hz
        self._gate = _RateGate(config.rate_hz)

    def update(self, sample: PlantSample) -> MocapReading | None:
        if not self._gate.due(sample.t_s):
            return None
        c = self.config
        pos = sample.truth.position_ned_m + c.position_noise_m * self._normal(3)
        e = c.attitude_noise_rad * self._normal(3)  # rotation vector, body axes
        q, euler = noisy_attitude(sample.truth.quaternion, e)
        return MocapReading(sample.t_s, pos, q, euler)

    def reset(self) -> None:
        self._reset_rng()
        self._gate.reset()


def _floats(v) -> list[float]:
    """The elements of a vector as Python floats (``tolist`` for an array: the same values)."""
    return v.tolist() if isinstance(v, np.ndarray) and v.dtype == np.float64 else [
        float(x) for x in v]


def noisy_attitude(quaternion, rotation_vector_rad) -> tuple[np.ndarray, np.ndarray]:
    """``quaternion`` (body FRD -> NED, [w, x, y, z]) turned by the small body-axes rotation
    ``rotation_vector_rad``: (q * dq normalised, its Z-Y-X Euler angles), in scalar code (the
    ``links.frames`` helpers cost ~60-85 us a sample; tests/test_fleet.py compares the two)."""
    ex, ey, ez = _floats(rotation_vector_rad)
    angle = math.sqrt(ex * ex + ey * ey + ez * ez)
    if angle > 0:
        k = math.sin(angle / 2) / angle
        bw, bx, by, bz = math.cos(angle / 2), k * ex, k * ey, k * ez
    else:
        bw, bx, by, bz = 1.0, 0.0, 0.0, 0.0
    aw, ax, ay, az = _floats(quaternion)
    w = aw * bw - ax * bx - ay * by - az * bz
    x = aw * bx + ax * bw + ay * bz - az * by
    y = aw * by - ax * bz + ay * bw + az * bx
    z = aw * bz + ax * by - ay * bx + az * bw
    n = math.sqrt(w * w + x * x + y * y + z * z)
    w, x, y, z = w / n, x / n, y / n, z / n
    euler = np.array([
        math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)),
        math.asin(min(max(2 * (w * y - z * x), -1.0), 1.0)),
        math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)),
    ])
    return np.array([w, x, y, z]), euler


class MotorSpeedSensor(_Seeded):
    def __init__(self, config: MotorSpeedConfig, rng: np.random.Generator,
                 block_draws: bool = False) -> None:
        super().__init__(rng, block_draws)
        self.config = config
        self.rate_hz = config.rate_hz
        self._gate = _RateGate(config.rate_hz)

    def update(self, sample: PlantSample) -> MotorSpeedReading | None:
        if not self._gate.due(sample.t_s):
            return None
        w = sample.truth.motor_speed_rad_s + self.config.noise_rad_s * self._normal(4)
        return MotorSpeedReading(sample.t_s, w)

    def reset(self) -> None:
        self._reset_rng()
        self._gate.reset()


_LIPO_SOC = np.array(LIPO_SOC)
_LIPO_OCV_V = np.array(LIPO_OCV_V)


def lipo_cell_ocv_v(soc) -> np.ndarray | float:
    """Open-circuit voltage of one LiPo cell at state of charge ``soc`` (0..1)."""
    return np.interp(np.clip(soc, 0.0, 1.0), _LIPO_SOC, _LIPO_OCV_V)


def motor_currents_a(volts, motor_speed_rad_s, params: VehicleParams) -> np.ndarray:
    """i = (V - k_e Omega) / R per motor, no regeneration (i >= 0)."""
    v = np.clip(np.asarray(volts, dtype=float), 0.0, params.max_motor_voltage_v)
    back_emf = params.motor_speed_constant_v_s_per_rad * np.asarray(motor_speed_rad_s, float)
    return np.maximum((v - back_emf) / params.motor_resistance_ohm, 0.0)


class Battery(_Seeded):
    """A LiPo pack drained by the motors; integrates on every ``update``, reads at its rate."""

    def __init__(self, config: BatteryConfig, params: VehicleParams,
                 rng: np.random.Generator, block_draws: bool = False) -> None:
        super().__init__(rng, block_draws)
        self.config = config
        self.params = params
        self.rate_hz = config.rate_hz
        self._gate = _RateGate(config.rate_hz)
        self.reset()

    def reset(self) -> None:
        self._reset_rng()
        self._gate.reset()
        self.drawn_mah = (1.0 - self.config.initial_charge_fraction) * self.config.capacity_mah
        self.current_a = 0.0
        self._t = None

    def _current_a(self, volts, motor_speed_rad_s) -> float:
        """``motor_currents_a(...).sum()`` in scalar code (same operations, motor by motor)."""
        p = self.params
        vmax, ke, r = (p.max_motor_voltage_v, p.motor_speed_constant_v_s_per_rad,
                       p.motor_resistance_ohm)
        total = 0.0
        for v, w in zip(np.asarray(volts, dtype=float).tolist(),
                        np.asarray(motor_speed_rad_s, dtype=float).tolist(), strict=True):
            v = min(max(v, 0.0), vmax)
            total += max((v - ke * w) / r, 0.0)
        return total

    @property
    def state_of_charge(self) -> float:
        return max(0.0, 1.0 - self.drawn_mah / self.config.capacity_mah)

    @property
    def open_circuit_voltage_v(self) -> float:
        return float(self.config.n_cells * lipo_cell_ocv_v(self.state_of_charge))

    @property
    def voltage_v(self) -> float:
        """Terminal voltage under the present load."""
        return self.open_circuit_voltage_v - self.config.internal_resistance_ohm * self.current_a

    def update(self, sample: PlantSample) -> BatteryReading | None:
        if self._t is not None and sample.t_s > self._t:
            # the current of the step that just ended (held over it)
            self.drawn_mah += self.current_a * (sample.t_s - self._t) / 3.6
        self._t = sample.t_s
        self.current_a = self._current_a(sample.volts, sample.truth.motor_speed_rad_s)
        if not self._gate.due(sample.t_s):
            return None
        v = self.voltage_v
        if self.config.voltage_noise_v > 0:
            z = self._rng.normal() if self._normals is None else self._normals.take(1)[0]
            v += self.config.voltage_noise_v * float(z)
        return BatteryReading(sample.t_s, v, self.current_a, 100.0 * self.state_of_charge)
