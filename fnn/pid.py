"""The cascaded PID baseline: position -> velocity -> attitude -> rate -> mixer (-> motor lead).

Each stage is a small class that can be used alone, so the same code flies three ways:

* ``OnboardPid`` -- the SITL vehicle's own loops (``core.protocols.OnboardController``,
  called at >= 250 Hz): a ``PositionTarget`` runs the whole cascade, an ``AttitudeTarget`` the
  attitude -> rate -> mixer part, a ``MotorTarget`` passes its voltages through (clipped).
* ``PidController(mode=ControlMode.OFFBOARD_MOTORS)`` -- the ground station's cascade at
  50 Hz across the link, sending four voltages.
* ``PidController(mode=ControlMode.OFFBOARD_ATTITUDE)`` -- the ground runs position
  -> velocity and sends an ``AttitudeTarget``; the vehicle's ``OnboardPid`` tracks it.

Saturations of the seed: speed demand <= 18 m/s (horizontal), tilt (so roll and pitch) demand
<= 28 deg, rotor speed <= 380 rad/s (no voltage above the one whose steady speed is 380 rad/s).
Integrators are clamped and frozen while their loop's output is saturated in the direction of
the error (conditional integration); derivative action acts on the measurement only.

Gains live in ``configs/controllers/pid.yaml`` (``load_pid_config``); ``loop_margins`` computes
each loop's crossover, phase margin, gain margin and delay margin from the linearised model
(motor lag + inertia + sample hold + transport delay), see ``docs/PID.md``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydantic import ConfigDict, StrictBool

from core.config import NonNegativeFloat as NonNeg
from core.config import PositiveFloat as Pos
from core.config import line_of
from core.errors import BadInput
from core.estimate import StateEstimate
from core.modes import ControllerName, ControlMode, choices
from core.protocols import Command
from core.resources import config_path
from core.rotations import attitude_error_scalar, thrust_attitude_scalar
from core.rotations import tilt_rad as tilt_rad
from core.setpoints import AttitudeTarget, MotorTarget, PositionTarget, Target
from core.vehicle import VehicleParams
from fnn.mixer import (
    Mixer,
    MotorLead,
    max_collective_thrust_n,
    motor_time_constant_s,
)

log = logging.getLogger(__name__)

DEFAULT_PID_CONFIG = config_path("controllers", "pid.yaml")
#: ``pid-tuned``: the same cascade, gains found by the closed-loop tuner (``gcs train``)
DEFAULT_TUNED_PID_CONFIG = config_path("controllers", "pid-tuned.yaml")


class PidConfigError(BadInput):
    """A PID gains file is invalid.  ``field`` names the offending entry (dotted path)."""


# ---- gains --------------------------------------------------------------------------------------
# The gains are frozen dataclasses whose field types carry their constraints (``Pos``: a
# finite number > 0, ``NonNeg``: >= 0); ``core.config`` validates the file into them.
_STRICT = ConfigDict(extra="forbid")


@dataclass(frozen=True)
class PositionGains:
    """Position error (m) -> velocity demand (m/s)."""

    __pydantic_config__ = _STRICT

    kp_horizontal_1_s: Pos
    kp_vertical_1_s: Pos
    max_horizontal_speed_mps: Pos = 18.0
    max_climb_mps: Pos = 3.0
    max_descent_mps: Pos = 2.0


@dataclass(frozen=True)
class VelocityGains:
    """Velocity error (m/s) -> acceleration demand (m/s^2) -> tilt and collective thrust."""

    __pydantic_config__ = _STRICT

    kp_horizontal_1_s: Pos
    ki_horizontal_1_s2: NonNeg
    kp_vertical_1_s: Pos
    ki_vertical_1_s2: NonNeg
    max_integral_horizontal_mps2: Pos = 3.0
    max_integral_vertical_mps2: Pos = 4.0
    # errors beyond these are not integrated (transients are the proportional term's job)
    max_integrated_error_horizontal_mps: Pos = 0.5
    max_integrated_error_vertical_mps: Pos = 0.5
    max_tilt_deg: Pos = 28.0
    drag_feedforward: NonNeg = 1.0  # fraction of the modelled body drag fed forward (0: none)
    min_thrust_fraction_of_weight: NonNeg = 0.2
    max_thrust_fraction_of_max: Pos = 0.9


@dataclass(frozen=True)
class AttitudeGains:
    """Attitude error (rad) -> body rate demand (rad/s)."""

    __pydantic_config__ = _STRICT

    kp_roll_pitch_1_s: Pos
    kp_yaw_1_s: Pos
    max_rate_roll_pitch_deg_s: Pos = 220.0
    max_rate_yaw_deg_s: Pos = 90.0


@dataclass(frozen=True)
class RateGains:
    """Body rate error (rad/s) -> angular acceleration demand (rad/s^2) -> torque (x inertia).

    ``kd_*`` multiplies the filtered measured angular acceleration (derivative on measurement)."""

    __pydantic_config__ = _STRICT

    kp_roll_pitch_1_s: Pos
    ki_roll_pitch_1_s2: NonNeg
    kd_roll_pitch: NonNeg
    kp_yaw_1_s: Pos
    ki_yaw_1_s2: NonNeg
    kd_yaw: NonNeg
    max_integral_rad_s2: Pos = 20.0
    derivative_cutoff_hz: Pos = 20.0


@dataclass(frozen=True)
class MotorGains:
    """The motor-lag lead (``fnn.mixer.MotorLead``)."""

    __pydantic_config__ = _STRICT

    lag_compensation: StrictBool
    closed_loop_time_constant_s: Pos
    use_measured_speed: StrictBool = True


@dataclass(frozen=True)
class CascadeGains:
    """One cascade: its rate and its stages (inner stages absent for a position-only cascade)."""

    __pydantic_config__ = _STRICT

    rate_hz: Pos
    position: PositionGains
    velocity: VelocityGains
    attitude: AttitudeGains | None = None
    rate: RateGains | None = None
    motor: MotorGains | None = None


@dataclass(frozen=True)
class PidConfig:
    """``configs/controllers/pid.yaml``: the on-board loops and the two ground cascades."""

    __pydantic_config__ = _STRICT

    onboard: CascadeGains
    offboard_motors: CascadeGains
    offboard_attitude: CascadeGains


def _check_config(cfg: PidConfig, source: str, lines=None) -> PidConfig:
    """What the field types cannot say: the full cascades have their inner stages, tilt < 90."""
    lines = lines or {}
    for section in ("onboard", "offboard_motors"):
        cascade = getattr(cfg, section)
        for stage in ("attitude", "rate", "motor"):
            if getattr(cascade, stage) is None:
                raise PidConfigError.at(source, f"{section}.{stage}", "required field missing",
                                        line_of((section,), lines))
    for section in ("onboard", "offboard_motors", "offboard_attitude"):
        if getattr(cfg, section).velocity.max_tilt_deg >= 90:
            loc = (section, "velocity", "max_tilt_deg")
            raise PidConfigError.at(source, ".".join(loc), "must be < 90", line_of(loc, lines))
    return cfg


def pid_config_from_dict(data: dict, source: str = "<dict>") -> PidConfig:
    """Validate a mapping into ``PidConfig``; errors name the field by its dotted path."""
    from core.config import validate

    return _check_config(validate(PidConfig, data, source, None, PidConfigError,
                                  "PID gains file"), source)


def load_pid_config(path: str | Path | None = None) -> PidConfig:
    """Load the PID gains (default ``configs/controllers/pid.yaml``); a bad file raises
    ``PidConfigError`` naming ``file:line: field: problem``."""
    from core.config import read_yaml, validate

    data, lines, source = read_yaml(path if path is not None else DEFAULT_PID_CONFIG,
                                    PidConfigError, "PID gains file")
    cfg = validate(PidConfig, data, source, lines, PidConfigError, "PID gains file")
    return _check_config(cfg, source, lines)


# ---- helpers ------------------------------------------------------------------------------------
def attitude_from_thrust_vector(thrust_ned_n: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Quaternion (body FRD -> NED) whose body -z axis is along ``thrust_ned_n``, heading
    ``yaw_rad`` (``core.rotations.thrust_attitude_scalar``)."""
    fx, fy, fz = (float(v) for v in thrust_ned_n)
    return np.array(thrust_attitude_scalar(fx, fy, fz, float(yaw_rad)))


def attitude_error_frd(quaternion, quaternion_demand) -> np.ndarray:
    """Rotation vector (small-angle, 2 x the vector part of q^-1 q_d, shortest way) taking the
    present attitude to the demanded one, in body FRD (``core.rotations.attitude_error``)."""
    return np.array(attitude_error_scalar([float(v) for v in quaternion],
                                          [float(v) for v in quaternion_demand]))


def _floats(v) -> list[float]:
    """The values of a vector as Python floats: ``tolist()`` of a float64 array (~0.2 us),
    else ``float`` of each (~1 us for three)."""
    if type(v) is np.ndarray and v.dtype == np.float64:
        return v.tolist()
    return [float(x) for x in v]


def _clip_norm(v: np.ndarray, limit: float) -> tuple[np.ndarray, bool]:
    n = float(np.linalg.norm(v))
    if n > limit:
        return v * (limit / n), True
    return v, False


def _norm2(x: float, y: float) -> float:
    """``np.linalg.norm`` of ``[x, y]``, bit for bit (its BLAS dot, not ``x*x + y*y``)."""
    a = np.array((x, y))
    return math.sqrt(a.dot(a))


def _clip_norm2(x: float, y: float, limit: float) -> tuple[float, float, bool]:
    """``_clip_norm`` of the 2-vector ``[x, y]`` on floats (bit-identical)."""
    n = _norm2(x, y)
    if n > limit:
        s = limit / n
        return x * s, y * s, True
    return x, y, False


class _ThrustScale:
    """``fnn.mixer.thrust_norm_from_newtons`` / ``thrust_newtons_from_norm`` with the
    parameters' maximum collective thrust computed once (the same expressions: ~9 us a call
    each, most of it that maximum through numpy)."""

    def __init__(self, params: VehicleParams) -> None:
        self.max_collective_n = max_collective_thrust_n(params)

    def norm_from_newtons(self, thrust_n: float) -> float:
        return float(min(max(thrust_n / self.max_collective_n, 0.0), 1.0))

    def newtons_from_norm(self, thrust_norm: float) -> float:
        return float(min(max(thrust_norm, 0.0), 1.0)) * self.max_collective_n


# ---- stages -------------------------------------------------------------------------------------
class PositionLoop:
    """Position error -> velocity demand (NED), horizontal speed <= ``max_horizontal_speed``."""

    def __init__(self, gains: PositionGains) -> None:
        self.gains = gains

    def reset(self) -> None:
        pass

    def update(self, position_ned_m: np.ndarray, target: PositionTarget) -> np.ndarray:
        # Python floats in numpy's order of operations (bit-identical); the norm stays numpy's
        g = self.gains
        v0, v1, v2 = _floats(target.velocity_ned_mps)
        if target.position_ned_m is not None:
            t0, t1, t2 = _floats(target.position_ned_m)
            p0, p1, p2 = _floats(position_ned_m)
            kh = g.kp_horizontal_1_s
            v0 += kh * (t0 - p0)
            v1 += kh * (t1 - p1)
            v2 += g.kp_vertical_1_s * (t2 - p2)
        v0, v1, _ = _clip_norm2(v0, v1, g.max_horizontal_speed_mps)
        return np.array([v0, v1, min(max(v2, -g.max_climb_mps), g.max_descent_mps)])


@dataclass(frozen=True)
class ThrustDemand:
    """What the velocity loop asks of the attitude loop."""

    quaternion: np.ndarray
    thrust_n: float
    tilt_saturated: bool


class VelocityLoop:
    """Velocity error -> acceleration -> tilt (<= ``max_tilt_deg``) and collective thrust.

    The thrust vector is ``m (a - g e_down)``; its vertical part has priority: the horizontal
    part is cut to ``f_up tan(max_tilt)``."""

    def __init__(self, gains: VelocityGains, params: VehicleParams) -> None:
        self.gains = gains
        self.params = params
        self._max_thrust_n = max_collective_thrust_n(params) * gains.max_thrust_fraction_of_max
        self.integral_mps2 = np.zeros(3)

    def reset(self) -> None:
        self.integral_mps2 = np.zeros(3)

    def _drag_feedforward(self, velocity_demand_ned_mps) -> np.ndarray:
        """The body drag (3-38) at the demanded velocity in still air, as an acceleration."""
        p = self.params
        v = np.asarray(velocity_demand_ned_mps, dtype=float)
        area = np.array([p.drag_area_horizontal_m2, p.drag_area_horizontal_m2, 0.0])
        return (self.gains.drag_feedforward * 0.5 * p.air_density_kg_m3 / p.mass_kg) * area \
            * np.abs(v) * v

    def update(self, dt_s, velocity_ned_mps, velocity_demand_ned_mps, yaw_rad,
               acceleration_ff_ned_mps2=None) -> ThrustDemand:
        # Python floats in numpy's order of operations (bit-identical to the array code this
        # replaced, tests/test_pid_floats.py); norms and dots stay numpy's (BLAS)
        g, p = self.gains, self.params
        d0, d1, d2 = _floats(velocity_demand_ned_mps)
        m0, m1, m2 = _floats(velocity_ned_mps)
        e0, e1, e2 = d0 - m0, d1 - m1, d2 - m2
        i0, i1, i2 = _floats(self.integral_mps2)
        kh, kv = g.kp_horizontal_1_s, g.kp_vertical_1_s
        # _drag_feedforward: (c * area) * |v| * v, area (A_h, A_h, 0)
        c = g.drag_feedforward * 0.5 * p.air_density_kg_m3 / p.mass_kg
        ca = c * p.drag_area_horizontal_m2
        cz = c * 0.0
        a0 = kh * e0 + i0 + ca * abs(d0) * d0
        a1 = kh * e1 + i1 + ca * abs(d1) * d1
        a2 = kv * e2 + i2 + cz * abs(d2) * d2
        if acceleration_ff_ned_mps2 is not None:
            f0, f1, f2 = _floats(acceleration_ff_ned_mps2)
            a0, a1, a2 = a0 + f0, a1 + f1, a2 + f2
        m = p.mass_kg
        f_up_raw = m * (p.gravity_mps2 - a2)
        f_up = min(max(f_up_raw, g.min_thrust_fraction_of_weight * p.weight_n),
                   self._max_thrust_n * math.cos(math.radians(g.max_tilt_deg)))
        vert_sat = f_up != f_up_raw
        h0, h1, tilt_sat = _clip_norm2(m * a0, m * a1,
                                       f_up * math.tan(math.radians(g.max_tilt_deg)))
        # conditional integration: freeze an axis whose output is saturated the same way
        kih, kiv = g.ki_horizontal_1_s2, g.ki_vertical_1_s2
        lh, lv = g.max_integrated_error_horizontal_mps, g.max_integrated_error_vertical_mps
        s0 = kih * min(max(e0, -lh), lh) * dt_s
        s1 = kih * min(max(e1, -lh), lh) * dt_s
        s2 = kiv * min(max(e2, -lv), lv) * dt_s
        if tilt_sat:
            ea = np.array((e0, e1))
            if float(ea.dot(np.array((a0, a1)))) > 0:
                s0 = s1 = 0.0
        if vert_sat and (f_up_raw - f_up) * (-e2) > 0:
            s2 = 0.0
        i0, i1, _ = _clip_norm2(i0 + s0, i1 + s1, g.max_integral_horizontal_mps2)
        lz = g.max_integral_vertical_mps2
        self.integral_mps2 = np.array([i0, i1, min(max(i2 + s2, -lz), lz)])
        thrust_vec = np.array((h0, h1, -f_up))
        return ThrustDemand(
            quaternion=np.array(thrust_attitude_scalar(h0, h1, -f_up, float(yaw_rad))),
            thrust_n=math.sqrt(thrust_vec.dot(thrust_vec)),
            tilt_saturated=tilt_sat,
        )


class AttitudeLoop:
    """Attitude error (quaternion, body frame) -> body rate demand, rates clipped."""

    def __init__(self, gains: AttitudeGains) -> None:
        self.gains = gains

    def reset(self) -> None:
        pass

    def update(self, quaternion, quaternion_demand, rates_ff_frd_rad_s=None) -> np.ndarray:
        g = self.gains
        x, y, z = attitude_error_scalar(_floats(quaternion), _floats(quaternion_demand))
        kr = g.kp_roll_pitch_1_s
        r0, r1, r2 = kr * x, kr * y, g.kp_yaw_1_s * z
        if rates_ff_frd_rad_s is not None:
            f0, f1, f2 = _floats(rates_ff_frd_rad_s)
            r0, r1, r2 = r0 + f0, r1 + f1, r2 + f2
        rp = math.radians(g.max_rate_roll_pitch_deg_s)
        ry = math.radians(g.max_rate_yaw_deg_s)
        return np.array([min(max(r0, -rp), rp), min(max(r1, -rp), rp), min(max(r2, -ry), ry)])


class RateLoop:
    """Body rate error -> FRD torque demand: PI on the error, D on the measured rate
    (filtered), times the inertia, plus the gyroscopic term w x I w."""

    def __init__(self, gains: RateGains, params: VehicleParams) -> None:
        self.gains = gains
        self.inertia = np.array(
            [params.inertia_xx_kg_m2, params.inertia_yy_kg_m2, params.inertia_zz_kg_m2]
        )
        self.kp = np.array([gains.kp_roll_pitch_1_s, gains.kp_roll_pitch_1_s, gains.kp_yaw_1_s])
        self.ki = np.array([gains.ki_roll_pitch_1_s2, gains.ki_roll_pitch_1_s2, gains.ki_yaw_1_s2])
        self.kd = np.array([gains.kd_roll_pitch, gains.kd_roll_pitch, gains.kd_yaw])
        self._inertia = tuple(float(v) for v in self.inertia)
        self._kp = tuple(float(v) for v in self.kp)
        self._ki = tuple(float(v) for v in self.ki)
        self._kd = tuple(float(v) for v in self.kd)
        self.reset()

    def reset(self) -> None:
        self.integral_rad_s2 = np.zeros(3)
        self._last_rates: np.ndarray | None = None
        self._accel_filtered = np.zeros(3)

    def update(self, dt_s, rates_frd_rad_s, rate_demand_frd_rad_s, saturated=None) -> np.ndarray:
        # per axis on Python floats, in the order of the array code this replaced
        # (bit-identical, tests/test_pid_floats.py)
        w = _floats(rates_frd_rad_s)
        err = [d - wi for d, wi in zip(_floats(rate_demand_frd_rad_s), w,
                                       strict=True)]
        filt = _floats(self._accel_filtered)
        if self._last_rates is not None and dt_s > 0:
            a = 1.0 - math.exp(-2 * math.pi * self.gains.derivative_cutoff_hz * dt_s)
            filt = [f + a * ((wi - li) / dt_s - f)
                    for f, wi, li in zip(filt, w, self._last_rates, strict=True)]
            self._accel_filtered = filt
        self._last_rates = w
        kp, ki, kd = self._kp, self._ki, self._kd
        integral = _floats(self.integral_rad_s2)
        alpha = [kp[i] * err[i] + integral[i] - kd[i] * filt[i] for i in range(3)]
        step = [ki[i] * err[i] * dt_s for i in range(3)]
        if saturated is not None:
            # freeze an axis the mixer could not deliver, while the error pushes the same way
            for i, sat in enumerate(saturated):
                if sat and err[i] * alpha[i] > 0:
                    step[i] = 0.0
        lim = self.gains.max_integral_rad_s2
        self.integral_rad_s2 = np.array([min(max(integral[i] + step[i], -lim), lim)
                                         for i in range(3)])
        ix, iy, iz = self._inertia
        w0, w1, w2 = w
        return np.array([ix * alpha[0] + (iz - iy) * w1 * w2,  # I alpha + w x (I w)
                         iy * alpha[1] + (ix - iz) * w2 * w0,
                         iz * alpha[2] + (iy - ix) * w0 * w1])


# ---- cascades -----------------------------------------------------------------------------------
class _Clocked:
    """dt from successive ``t_s`` (the first step, or a stall, falls back to the period)."""

    def __init__(self, rate_hz: float) -> None:
        self.period_s = 1.0 / rate_hz
        self._last_t: float | None = None

    def reset(self) -> None:
        self._last_t = None

    def dt(self, t_s: float) -> float:
        last, self._last_t = self._last_t, float(t_s)
        if last is None:
            return self.period_s
        return min(max(float(t_s) - last, 0.0), 5.0 * self.period_s)


class _InnerCascade:
    """attitude -> rate -> mixer -> motor lead, shared by the on-board and ground cascades."""

    def __init__(self, gains: CascadeGains, params: VehicleParams) -> None:
        assert gains.attitude is not None and gains.rate is not None and gains.motor is not None
        self.params = params
        self.attitude = AttitudeLoop(gains.attitude)
        self.rate = RateLoop(gains.rate, params)
        self.mixer = Mixer(params=params)
        m = gains.motor
        self.use_measured_speed = m.use_measured_speed
        self.lead = MotorLead(params, m.closed_loop_time_constant_s, self.mixer.max_volts_v,
                              enabled=m.lag_compensation and params.has_motor_lag)
        self._saturated = (False, False, False)
        self._seeded = False
        self.last_rate_demand = np.zeros(3)

    def reset(self) -> None:
        self.rate.reset()
        self.lead.reset()
        self._saturated = (False, False, False)
        self._seeded = False

    def update(self, dt_s, estimate: StateEstimate, quaternion_demand, thrust_n,
               rates_ff=None) -> np.ndarray:
        rate_demand = self.attitude.update(estimate.quaternion, quaternion_demand, rates_ff)
        self.last_rate_demand = rate_demand
        torque = self.rate.update(dt_s, estimate.rates_frd_rad_s, rate_demand, self._saturated)
        # the mixer and the lead on floats (bit-identical, tests/test_mixer_floats.py)
        mixer = self.mixer
        f, exact = mixer.rotor_thrusts_floats(thrust_n, *torque.tolist())
        if exact:  # the allocation fitted: the achieved wrench is the demand, up to rounding
            self._saturated = (False, False, False)
        else:
            _, achieved = mixer.wrench(np.array(f))
            self._saturated = tuple(
                (np.abs(achieved - torque) > 1e-6 * (1.0 + np.abs(torque))).tolist())
        vss = mixer.thrusts_to_volts_floats(f)
        measured = estimate.motor_speed_rad_s
        if not self._seeded:
            # start the lead's motor model from the rotor speeds when telemetry has them
            if measured is not None:
                self.lead.reset(self.params.steady_voltage_v(np.asarray(measured, dtype=float)))
            self._seeded = True
        return self.lead.command(dt_s, vss, measured if self.use_measured_speed else None)

    def passthrough(self, dt_s, volts) -> np.ndarray:
        v = np.clip(np.asarray(volts, dtype=float), 0.0, self.mixer.max_volts_v)
        self.lead.observe(dt_s, v)
        return v


class OnboardPid:
    """The vehicle's on-board loops (implements ``core.protocols.OnboardController``)."""

    name = "pid-onboard"

    def __init__(self, params: VehicleParams, config: PidConfig | None = None) -> None:
        self.config = config if config is not None else load_pid_config()
        g = self.config.onboard
        self.params = params
        self._thrust = _ThrustScale(params)
        self.clock = _Clocked(g.rate_hz)
        self.position = PositionLoop(g.position)
        self.velocity = VelocityLoop(g.velocity, params)
        self.inner = _InnerCascade(g, params)
        self.last_velocity_demand = np.zeros(3)
        self.last_attitude_demand = AttitudeTarget()

    @classmethod
    def for_model(cls, model, params: VehicleParams, config: PidConfig | None = None):
        """``params`` as flown in ``model`` (``VehicleParams.for_plant``: its yaw sign, and the
        motor-lag lead only where thrust lags -- the thesis model's follows V^2 instantly)."""
        return cls(params.for_plant(model), config)

    def reset(self) -> None:
        self.clock.reset()
        self.velocity.reset()
        self.inner.reset()

    def update(self, t_s: float, estimate: StateEstimate, target: Target) -> np.ndarray:
        dt = self.clock.dt(t_s)
        if isinstance(target, MotorTarget):
            return self.inner.passthrough(dt, target.volts)
        if isinstance(target, AttitudeTarget):
            thrust = self._thrust.newtons_from_norm(target.thrust_norm)
            self.last_attitude_demand = target
            return self.inner.update(dt, estimate, target.quaternion, thrust,
                                     target.body_rates_frd_rad_s)
        v_dem = self.position.update(estimate.position_ned_m, target)
        self.last_velocity_demand = v_dem
        demand = self.velocity.update(dt, estimate.velocity_ned_mps, v_dem, target.yaw_rad,
                                      target.acceleration_ned_mps2)
        self.last_attitude_demand = AttitudeTarget(
            quaternion=demand.quaternion,
            thrust_norm=self._thrust.norm_from_newtons(demand.thrust_n),
        )
        return self.inner.update(dt, estimate, demand.quaternion, demand.thrust_n)


class PidController:
    """The ground station's PID baseline (``core.protocols.Controller``).

    ``ControlMode.OFFBOARD_MOTORS``: the whole cascade (``config.offboard_motors``) -> four
    volts.  ``ControlMode.OFFBOARD_ATTITUDE``: position -> velocity
    (``config.offboard_attitude``) -> an
    ``AttitudeTarget`` for the vehicle's on-board loops."""

    name = ControllerName.PID

    def __init__(self, params: VehicleParams,
                 mode: ControlMode | str = ControlMode.OFFBOARD_MOTORS,
                 config: PidConfig | None = None) -> None:
        try:
            self.mode = ControlMode(mode)
        except ValueError:
            raise PidConfigError(f"unknown mode {mode!r}: choose one of {choices(ControlMode)}",
                                 "mode") from None
        self.config = config if config is not None else load_pid_config()
        g = self.config.offboard_motors if self.mode == ControlMode.OFFBOARD_MOTORS else \
            self.config.offboard_attitude
        self.gains = g
        self.params = params
        self._thrust = _ThrustScale(params)
        self.clock = _Clocked(g.rate_hz)
        self.position = PositionLoop(g.position)
        self.velocity = VelocityLoop(g.velocity, params)
        self.inner = _InnerCascade(g, params) if g.attitude else None
        self.last_velocity_demand = np.zeros(3)
        self.last_attitude_demand = AttitudeTarget()

    @classmethod
    def for_model(cls, model, params: VehicleParams,
                  mode: ControlMode | str = ControlMode.OFFBOARD_MOTORS,
                  config: PidConfig | None = None) -> PidController:
        """``params`` as flown in ``model`` (``VehicleParams.for_plant``)."""
        return cls(params.for_plant(model), mode, config)

    def reset(self) -> None:
        self.clock.reset()
        self.velocity.reset()
        if self.inner is not None:
            self.inner.reset()

    def update(self, t_s: float, estimate: StateEstimate, target: PositionTarget) -> Command:
        dt = self.clock.dt(t_s)
        v_dem = self.position.update(estimate.position_ned_m, target)
        self.last_velocity_demand = v_dem
        demand = self.velocity.update(dt, estimate.velocity_ned_mps, v_dem, target.yaw_rad,
                                      target.acceleration_ned_mps2)
        att = AttitudeTarget(
            quaternion=demand.quaternion,
            thrust_norm=self._thrust.norm_from_newtons(demand.thrust_n),
        )
        self.last_attitude_demand = att
        if self.mode == ControlMode.OFFBOARD_ATTITUDE:
            return att
        return self.inner.update(dt, estimate, demand.quaternion, demand.thrust_n)


# ---- linear design model and margins ------------------------------------------------------------
@dataclass(frozen=True)
class LoopMargins:
    """Open-loop figures of one loop (broken at its plant input), from the linear model."""

    crossover_rad_s: float
    phase_margin_deg: float
    gain_margin_db: float  # inf when the phase never reaches -180 deg above crossover
    delay_margin_s: float


_W = np.logspace(-3, 3.5, 40000)


def _margins(open_loop: np.ndarray, w: np.ndarray = _W) -> LoopMargins:
    mag = np.abs(open_loop)
    phase = np.unwrap(np.angle(open_loop))
    # bring the low-frequency phase into (-360, 0]
    phase -= 2 * np.pi * np.ceil(phase[0] / (2 * np.pi))
    above = mag >= 1.0
    idx = np.nonzero(above[:-1] & ~above[1:])[0]
    if idx.size == 0:
        return LoopMargins(float("nan"), float("nan"), float("inf"), float("nan"))
    i = idx[-1]
    # interpolate in log-magnitude
    f = np.log(mag[i]) / (np.log(mag[i]) - np.log(mag[i + 1]))
    wc = float(np.exp(np.log(w[i]) + f * (np.log(w[i + 1]) - np.log(w[i]))))
    ph = float(phase[i] + f * (phase[i + 1] - phase[i]))
    pm = math.degrees(ph) + 180.0
    # the distance to the nearest -180 deg + k 360 line: a loop with several integrators (an
    # actuator break point with every loop closed, ``actuator_open_responses``) can cross over
    # one turn above the low-frequency branch that the line above is referred to (only ever
    # moved down: a margin below -180 deg stays the unstable figure it is)
    turns = math.floor((pm + 180.0) / 360.0)
    if turns > 0:
        pm -= 360.0 * turns
        phase = phase - 2 * np.pi * turns
        ph -= 2 * np.pi * turns
    gm = float("inf")
    cross = np.nonzero((phase[:-1] > -np.pi) & (phase[1:] <= -np.pi) & (w[:-1] >= wc))[0]
    if cross.size:
        gm = float(-20 * np.log10(mag[cross[0]]))
    return LoopMargins(wc, pm, gm, math.radians(pm) / wc if pm > 0 else 0.0)


def _thrust_lag(s, gains: CascadeGains, params: VehicleParams, motor_lag: bool):
    """Thrust (or differential thrust) response to its demand: the motors' first-order lag at
    hover, or the lead's closed-loop ``tau_c``; 1 for a model whose thrust follows V^2."""
    if not motor_lag:
        return np.ones_like(s)
    m = gains.motor
    if m is not None and m.lag_compensation:
        tau = m.closed_loop_time_constant_s
    else:
        tau = float(motor_time_constant_s(params.hover_speed_rad_s, params))
    return 1.0 / (tau * s + 1.0)


def _inner_closed_loops(s, gains: CascadeGains, params, delay, motor_lag):
    """Open and closed loops of the rate and attitude stages: dict of arrays."""
    rg, ag = gains.rate, gains.attitude
    lag = _thrust_lag(s, gains, params, motor_lag)
    out = {}
    for axis, kp, ki, kd, ka in (
        ("roll_pitch", rg.kp_roll_pitch_1_s, rg.ki_roll_pitch_1_s2, rg.kd_roll_pitch,
         ag.kp_roll_pitch_1_s),
        ("yaw", rg.kp_yaw_1_s, rg.ki_yaw_1_s2, rg.kd_yaw, ag.kp_yaw_1_s),
    ):
        plant = lag * delay / s  # angular acceleration demand -> measured body rate
        wf = 2 * np.pi * rg.derivative_cutoff_hz
        c = kp + ki / s
        dterm = kd * s / (s / wf + 1.0)
        l_rate = (c + dterm) * plant
        t_rate = c * plant / (1.0 + l_rate)
        l_att = ka * t_rate / s
        out[f"rate_{axis}"] = l_rate
        out[f"attitude_{axis}"] = l_att
        out[f"t_attitude_{axis}"] = l_att / (1.0 + l_att)
    out["thrust_lag"] = lag
    return out


def loop_open_responses(gains: CascadeGains, params: VehicleParams, delay_s: float = 0.0,
                        motor_lag: bool = True, inner: CascadeGains | None = None,
                        w: np.ndarray = _W) -> dict[str, np.ndarray]:
    """Open-loop frequency responses L(jw) of every loop of a cascade.

    Linear model at hover: thrust differences lag their demand (``_thrust_lag``), the rate
    loop's plant is that lag over ``s`` (torque = inertia x demanded angular acceleration), small
    tilts give a horizontal acceleration ``g tilt``, so the velocity loop's plant is the closed
    attitude loop over ``s``; the vertical one is the thrust lag over ``s``.  Every loop that runs
    in ``gains`` sees ``exp(-s (delay_s + T/2))`` (the link round trip plus the zero-order hold).
    With ``inner`` (offboard-attitude) the attitude and rate stages are ``inner``'s, on the
    vehicle at its own rate without the link delay, and only the ground loops see ``delay_s``.
    """
    s = 1j * w
    d_outer = np.exp(-s * (delay_s + 0.5 / gains.rate_hz))
    if inner is None:
        loops = _inner_closed_loops(s, gains, params, d_outer, motor_lag)
        d_vel = np.ones_like(s)  # the delay is already inside the closed inner loops
        lag_v = loops["thrust_lag"] * d_outer
    else:
        d_in = np.exp(-s * 0.5 / inner.rate_hz)
        loops = _inner_closed_loops(s, inner, params, d_in, motor_lag)
        d_vel = d_outer
        lag_v = loops["thrust_lag"] * d_in * d_outer
    vg, pg = gains.velocity, gains.position
    l_vh = (vg.kp_horizontal_1_s + vg.ki_horizontal_1_s2 / s) * loops["t_attitude_roll_pitch"] \
        * d_vel / s
    l_vv = (vg.kp_vertical_1_s + vg.ki_vertical_1_s2 / s) * lag_v / s
    l_ph = pg.kp_horizontal_1_s * (l_vh / (1.0 + l_vh)) / s
    l_pv = pg.kp_vertical_1_s * (l_vv / (1.0 + l_vv)) / s
    result = {k: v for k, v in loops.items() if not k.startswith(("t_", "thrust_lag"))}
    if inner is not None:
        result = {f"onboard_{k}": v for k, v in result.items()}
    result.update(velocity_horizontal=l_vh, velocity_vertical=l_vv,
                  position_horizontal=l_ph, position_vertical=l_pv)
    return result


#: the break points the margin constraint of every tuned controller shares (``gcs train``):
#: the loop broken at the link's input -- the torque (roll/pitch) and collective commands in
#: offboard-motors, the attitude set-point and collective in offboard-attitude -- with every
#: other loop closed.  Each controller family's own loops (``loop_open_responses``,
#: ``fnn.linear.fnn_loop_open_responses``) are broken at its own inner points, which differ
#: between a P-attitude/PI-rate cascade and the hierarchy's PID-on-attitude: the cascade's
#: "attitude" margin is taken at the rate command with the rate loop closed, the hierarchy's
#: at the torque.  The link break points are where both are the same physical signal.
ACTUATOR_LOOPS = ("link_lateral", "link_vertical")


def actuator_open_responses(gains: CascadeGains, params: VehicleParams, delay_s: float = 0.0,
                            motor_lag: bool = True, inner: CascadeGains | None = None,
                            w: np.ndarray = _W) -> dict[str, np.ndarray]:
    """``{"link_lateral", "link_vertical"}``: the cascade broken at the link's input with every
    other loop closed (loop-at-a-time at the actuator), on the linear model of
    ``loop_open_responses``.

    offboard-motors, lateral (torque demand u as angular acceleration, attitude theta = lag
    delay u / s^2, position x = g theta / s^2; the rate stage's derivative on the
    measurement)::

        u = C_r (k_a (theta_ref - theta) - s theta) - D s theta,
        theta_ref = a / g = -C_v (k_pp + s) x / g = -C_v (k_pp + s) theta / s^2
        L = [C_r k_a (1 + C_v (k_pp + s) / s^2) + (C_r + D) s] lag delay / s^2

    offboard-attitude, lateral (broken at the attitude set-point, the vehicle's attitude loop
    closed, ``T_att`` from its reference): ``L = C_v (k_pp + s) T_att delay / s^2``.
    Vertical (both; collective as upward acceleration, ``v_z = lag delay u / s``):
    ``L = C_vv (1 + k_pv / s) lag delay / s``.  For a cascade, ``1 + L`` at the actuator is the
    product of the stages' return differences (each broken at its own input, inner loops
    closed, outer open): tests/test_margins_common.py checks these formulas against that.
    """
    s = 1j * w
    d_outer = np.exp(-s * (delay_s + 0.5 / gains.rate_hz))
    vg, pg = gains.velocity, gains.position
    c_v = vg.kp_horizontal_1_s + vg.ki_horizontal_1_s2 / s
    c_vv = vg.kp_vertical_1_s + vg.ki_vertical_1_s2 / s
    if inner is None:
        lag = _thrust_lag(s, gains, params, motor_lag)
        rg, ag = gains.rate, gains.attitude
        wf = 2 * np.pi * rg.derivative_cutoff_hz
        c_r = rg.kp_roll_pitch_1_s + rg.ki_roll_pitch_1_s2 / s
        dterm = rg.kd_roll_pitch * s / (s / wf + 1.0)
        ka = ag.kp_roll_pitch_1_s
        lateral = (c_r * ka * (1.0 + c_v * (pg.kp_horizontal_1_s + s) / s**2)
                   + (c_r + dterm) * s) * lag * d_outer / s**2
        vertical = c_vv * (1.0 + pg.kp_vertical_1_s / s) * lag * d_outer / s
    else:
        d_in = np.exp(-s * 0.5 / inner.rate_hz)
        loops = _inner_closed_loops(s, inner, params, d_in, motor_lag)
        lateral = c_v * (pg.kp_horizontal_1_s + s) * loops["t_attitude_roll_pitch"] \
            * d_outer / s**2
        vertical = c_vv * (1.0 + pg.kp_vertical_1_s / s) * loops["thrust_lag"] * d_in \
            * d_outer / s
    return {"link_lateral": lateral, "link_vertical": vertical}


def loop_margins(gains: CascadeGains, params: VehicleParams, delay_s: float = 0.0,
                 motor_lag: bool = True, inner: CascadeGains | None = None
                 ) -> dict[str, LoopMargins]:
    """Crossover, phase, gain and delay margins of every loop (see ``loop_open_responses``)."""
    return {k: _margins(v) for k, v in
            loop_open_responses(gains, params, delay_s, motor_lag, inner).items()}


def margins_report(config: PidConfig, params: VehicleParams, link_delay_s: float = 0.040
                   ) -> str:
    """A text table of the margins of the three configurations (``python -m fnn.pid``)."""
    cases = (
        ("onboard (no link)", loop_margins(config.onboard, params)),
        (f"offboard-motors ({link_delay_s * 1e3:.0f} ms round trip)",
         loop_margins(config.offboard_motors, params, link_delay_s)),
        (f"offboard-attitude ({link_delay_s * 1e3:.0f} ms round trip)",
         loop_margins(config.offboard_attitude, params, link_delay_s, inner=config.onboard)),
    )
    lines = []
    for title, margins in cases:
        lines.append(title)
        lines.append(f"  {'loop':28s} {'w_c rad/s':>10s} {'PM deg':>8s} {'GM dB':>8s} "
                     f"{'DM ms':>8s}")
        for name, m in margins.items():
            lines.append(f"  {name:28s} {m.crossover_rad_s:10.2f} {m.phase_margin_deg:8.1f} "
                         f"{m.gain_margin_db:8.1f} {m.delay_margin_s * 1e3:8.1f}")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - a design aid
    from core.vehicle import load_vehicle

    print(margins_report(load_pid_config(), load_vehicle()))
