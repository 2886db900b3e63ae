"""The fuzzy-neural controller hierarchy of the seed's figures 7-9 / 7-10, run-time (pure numpy).

Two levels, seven sub-controllers, each a map of three inputs ``(e, ė, ∫e)`` to one output:

* **position controller** (figure 7-16) -- one sub-controller per NED axis on the position
  error ``e_p``, the velocity error ``e_v`` and ``∫e_p``.  North and east give horizontal
  acceleration demands, turned into the desired roll and pitch (heading held at its target, the
  thrust vector tilted at most 28 deg); down gives the vertical-velocity demand (added to the
  reference's).  The velocity demand is the reference's, clipped to 18 m/s.
* **attitude controller** (figure 7-10) -- throttle on the vertical-velocity error, roll, pitch
  and yaw on the attitude error (body rotation vector), each with its rate and integral: the
  seed's twelve inputs.  Throttle gives the upward acceleration (-> collective thrust), roll /
  pitch / yaw angular accelerations (-> FRD torques through the inertia); equation 7-2
  (``fnn.mixer.Mixer``, in thrust space) turns them into four rotor thrusts, the motor-lag lead
  (``fnn.mixer.MotorLead``) into four voltages (rotor speed <= 380 rad/s).

What each sub-controller computes is a :class:`LawBank`: either the **teacher**
(:class:`TeacherLaws`, a saturated PID ``y = A tanh((k_p e + k_d ė + k_i ∫e) / A)`` per loop,
the model-based design the networks are trained to imitate, see ``docs/FNN.md``) or the trained
**networks** (:class:`NetworkBank`, seven ANFIS of ``fnn/anfis.py``'s form evaluated in numpy,
three batched calls per step).  Each loop's integral input node accumulates ``w_k e`` with an
adaptive weight ``integral_weights[k]`` (1 as trained) that ``fnn.adaptation`` updates on line.

Everything here is numpy: no torch import (the run-time path).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from fnn.mixer import Mixer, MotorLead, max_collective_thrust_n, thrust_norm_from_newtons
from fnn.pid import attitude_error_frd, attitude_from_thrust_vector
from sitl_plant.control_types import AttitudeTarget, PositionTarget, StateEstimate
from sitl_plant.params import VehicleParams

REPO_ROOT = Path(__file__).resolve().parent.parent
DEFAULT_CONFIG = REPO_ROOT / "configs" / "fnn" / "controller.yaml"

#: sub-controller names, in the order of every array in this module
POSITION_LOOPS = ("north", "east", "down")
ATTITUDE_LOOPS = ("throttle", "roll", "pitch", "yaw")
LOOPS = POSITION_LOOPS + ATTITUDE_LOOPS
#: the networks are evaluated in three batched groups (slices of LOOPS)
GROUPS = {"position": slice(0, 3), "throttle": slice(3, 4), "rotation": slice(4, 7)}


class HierarchyConfigError(ValueError):
    """``configs/fnn/controller.yaml`` is invalid (the message names the field)."""


@dataclass(frozen=True)
class LoopSpec:
    """One sub-controller: teacher gains on (e, ė, ∫e), its output limit, input scales (the
    ranges the networks' terms are spread over) and the integrator's clamp."""

    kp: float
    kd: float
    ki: float
    out_max: float
    e_scale: float
    e_dot_scale: float
    i_scale: float
    i_max: float
    #: errors beyond this are not integrated (transients are the proportional term's job)
    i_error_max: float


@dataclass(frozen=True)
class HierarchyConfig:
    loops: dict[str, LoopSpec]
    rate_hz: float = 50.0
    max_tilt_deg: float = 28.0
    max_speed_mps: float = 18.0
    max_position_error_m: float = 3.0
    motor_tau_c_s: float = 0.04
    drag_feedforward: float = 1.0
    rate_derivative_filter_s: float = 0.02
    min_thrust_fraction_of_weight: float = 0.2
    max_thrust_fraction_of_max: float = 0.9
    training: dict = field(default_factory=dict)
    adaptation: dict = field(default_factory=dict)


def _positive(v, name: str, allow_zero: bool = True) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise HierarchyConfigError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(x) or x < 0 or (x == 0 and not allow_zero):
        raise HierarchyConfigError(f"{name} must be finite and {'>=' if allow_zero else '>'} 0")
    return x


def config_from_dict(data: dict, source: str = "<dict>") -> HierarchyConfig:
    if not isinstance(data, dict):
        raise HierarchyConfigError(f"{source}: must be a mapping")
    loops_data = data.get("loops")
    if not isinstance(loops_data, dict):
        raise HierarchyConfigError(f"{source}: loops must be a mapping of sub-controllers")
    missing = [n for n in LOOPS if n not in loops_data]
    if missing:
        raise HierarchyConfigError(f"{source}: loops.{missing[0]} is missing")
    fields = [f for f in LoopSpec.__dataclass_fields__]
    loops = {}
    for name in LOOPS:
        d = loops_data[name]
        if not isinstance(d, dict):
            raise HierarchyConfigError(f"{source}: loops.{name} must be a mapping")
        unknown = [k for k in d if k not in fields]
        if unknown:
            raise HierarchyConfigError(f"{source}: unknown field loops.{name}.{unknown[0]}")
        kw = {}
        for f in fields:
            if f not in d:
                raise HierarchyConfigError(f"{source}: loops.{name}.{f} is missing")
            strict = f in ("out_max", "e_scale", "e_dot_scale", "i_scale")
            kw[f] = _positive(d[f], f"{source}: loops.{name}.{f}", allow_zero=not strict)
        loops[name] = LoopSpec(**kw)
    top = {}
    for f in ("rate_hz", "max_tilt_deg", "max_speed_mps", "max_position_error_m",
              "motor_tau_c_s", "drag_feedforward", "rate_derivative_filter_s",
              "min_thrust_fraction_of_weight", "max_thrust_fraction_of_max"):
        if f in data:
            top[f] = _positive(data[f], f"{source}: {f}", allow_zero=f in (
                "drag_feedforward", "rate_derivative_filter_s", "min_thrust_fraction_of_weight"))
    known = set(top) | {"loops", "training", "adaptation"}
    unknown = [k for k in data if k not in known and k not in HierarchyConfig.__dataclass_fields__]
    if unknown:
        raise HierarchyConfigError(f"{source}: unknown field {unknown[0]}")
    if top.get("max_tilt_deg", 28.0) >= 89:
        raise HierarchyConfigError(f"{source}: max_tilt_deg must be < 89")
    return HierarchyConfig(loops=loops, training=dict(data.get("training") or {}),
                           adaptation=dict(data.get("adaptation") or {}), **top)


def load_config(path: str | Path | None = None) -> HierarchyConfig:
    p = Path(path) if path is not None else DEFAULT_CONFIG
    if not p.is_file():
        raise HierarchyConfigError(f"FNN controller config not found: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise HierarchyConfigError(f"{p}: not valid YAML ({exc})".replace("\n", " ")) from None
    return config_from_dict(data, str(p))


# ---- the laws ------------------------------------------------------------------------------------
class LawBank:
    """Base of the two law banks: ``position(x)`` maps (3, 3) inputs (rows north/east/down,
    columns e, ė, ∫e) to 3 outputs, ``throttle(x)`` (1, 3) to (1,), ``rotation(x)`` (3, 3)
    (roll, pitch, yaw) to 3."""

    def position(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def throttle(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def rotation(self, x: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def all_loops(self, x: np.ndarray) -> np.ndarray:
        """(7, 3) inputs in ``LOOPS`` order -> (7,) outputs."""
        return np.concatenate([self.position(x[:3]), self.throttle(x[3:4]),
                               self.rotation(x[4:])])


def teacher_output(spec_gains: np.ndarray, out_max: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The teacher's saturated PID, batched: ``x`` (..., 3) -> ``A tanh(k . x / A)``."""
    return out_max * np.tanh(np.sum(spec_gains * x, axis=-1) / out_max)


class TeacherLaws(LawBank):
    """The model-based design the networks imitate (see the module docstring)."""

    name = "teacher"

    def __init__(self, config: HierarchyConfig) -> None:
        g = np.array([[config.loops[n].kp, config.loops[n].kd, config.loops[n].ki]
                      for n in LOOPS])
        a = np.array([config.loops[n].out_max for n in LOOPS])
        self.gains, self.out_max = g, a

    def _eval(self, sl: slice, x):
        return teacher_output(self.gains[sl], self.out_max[sl], x)

    def position(self, x):
        return self._eval(slice(0, 3), x)

    def throttle(self, x):
        return self._eval(slice(3, 4), x)

    def rotation(self, x):
        return self._eval(slice(4, 7), x)


@dataclass
class AnfisGroup:
    """Several 3-input first-order TSK networks of equal shape, evaluated in one numpy call.

    ``centres``/``sigmas`` (K, n_in, M), ``rule_index`` (R, n_in) shared, ``consequents``
    (K, R, n_in + 1), ``output_range`` (K, 2), ``input_scale`` (K, n_in): inputs are divided by
    it before the membership layer (the networks work on normalised inputs)."""

    centres: np.ndarray
    sigmas: np.ndarray
    rule_index: np.ndarray
    consequents: np.ndarray
    output_range: np.ndarray
    input_scale: np.ndarray

    def __post_init__(self) -> None:
        k, n_in, _ = self.centres.shape
        self._neg_inv_2s2 = -0.5 / self.sigmas**2
        self._mid = self.output_range.mean(axis=1)
        self._half = 0.5 * (self.output_range[:, 1] - self.output_range[:, 0])
        self._k = np.arange(k)[:, None, None]
        self._i = np.arange(n_in)[None, None, :]
        self._r = self.rule_index[None, :, :]
        self._inv_scale = 1.0 / self.input_scale

    def pre_activation(self, x: np.ndarray) -> np.ndarray:
        """``x`` (K, n_in) raw inputs -> (K,) pre-tanh outputs."""
        z = x * self._inv_scale
        d = z[:, :, None] - self.centres
        log_mu = d * d * self._neg_inv_2s2  # (K, n_in, M)
        log_w = log_mu[self._k, self._i, self._r].sum(axis=2)  # (K, R)
        log_w -= log_w.max(axis=1, keepdims=True)
        w = np.exp(log_w)
        c = self.consequents
        lin = np.einsum("kri,ki->kr", c[:, :, :-1], z) + c[:, :, -1]
        return (w * lin).sum(axis=1) / w.sum(axis=1)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return self._mid + self._half * np.tanh(self.pre_activation(x))

    def to_arrays(self, prefix: str) -> dict[str, np.ndarray]:
        return {f"{prefix}__{k}": getattr(self, k) for k in
                ("centres", "sigmas", "rule_index", "consequents", "output_range", "input_scale")}

    @classmethod
    def from_arrays(cls, data, prefix: str) -> AnfisGroup:
        return cls(**{k: np.asarray(data[f"{prefix}__{k}"]) for k in
                      ("centres", "sigmas", "rule_index", "consequents", "output_range",
                       "input_scale")})


class NetworkBank(LawBank):
    """The seven trained sub-controllers, in three batched :class:`AnfisGroup` (``GROUPS``)."""

    name = "networks"

    def __init__(self, groups: dict[str, AnfisGroup]) -> None:
        missing = [g for g in GROUPS if g not in groups]
        if missing:
            raise ValueError(f"network group {missing[0]!r} is missing")
        self.groups = groups

    def _eval(self, name: str, x):
        return self.groups[name](x)

    def position(self, x):
        return self._eval("position", x)

    def throttle(self, x):
        return self._eval("throttle", x)

    def rotation(self, x):
        return self._eval("rotation", x)


# ---- the controller ------------------------------------------------------------------------------
def _clip_norm(v: np.ndarray, limit: float) -> np.ndarray:
    n = math.hypot(*v)
    return v * (limit / n) if n > limit else v


class FnnHierarchy:
    """Position controller over the four-part attitude controller (``fnn.controller.Controller``).

    ``mode="offboard-motors"`` returns four volts; ``"offboard-attitude"`` runs the position part
    and throttle on the ground and returns an ``AttitudeTarget`` (the vehicle's on-board loops
    track it).  ``adapter`` (``fnn.adaptation.FuzzyAdaptation`` or None) updates
    ``integral_weights`` (the integral input nodes' weights) every step from each loop's
    normalised (e, ė)."""

    def __init__(self, laws: LawBank, config: HierarchyConfig, params: VehicleParams,
                 mode: str = "offboard-motors", yaw_sign: float = 1.0, motor_lag: bool = True,
                 adapter=None, name: str = "fnn") -> None:
        self.laws = laws
        self.config = config
        self.params = params
        self.mode = mode
        self.name = name
        self.adapter = adapter
        self.mixer = Mixer(params=params, yaw_sign=yaw_sign)
        self.lead = MotorLead(params, config.motor_tau_c_s, self.mixer.max_volts_v,
                              enabled=motor_lag)
        self.inertia = np.array([params.inertia_xx_kg_m2, params.inertia_yy_kg_m2,
                                 params.inertia_zz_kg_m2])
        sp = [config.loops[n] for n in LOOPS]
        self._i_max = np.array([s.i_max for s in sp])
        self._i_err_max = np.array([s.i_error_max for s in sp])
        self._e_scale = np.array([s.e_scale for s in sp])
        self._e_dot_scale = np.array([s.e_dot_scale for s in sp])
        self._tan_tilt = math.tan(math.radians(config.max_tilt_deg))
        self._max_thrust_n = max_collective_thrust_n(params) * config.max_thrust_fraction_of_max
        self._min_thrust_n = config.min_thrust_fraction_of_weight * params.weight_n
        area = params.drag_area_horizontal_m2
        self._drag_k = config.drag_feedforward * 0.5 * params.air_density_kg_m3 * area \
            / params.mass_kg
        self.period_s = 1.0 / config.rate_hz
        #: the integral input weights a flight starts from without adaptation (1 = as trained)
        self.base_integral_weights = np.ones(len(LOOPS))
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(len(LOOPS))
        self.integral_weights = self.base_integral_weights.copy()
        self._last_t: float | None = None
        self._last_vz_err: float | None = None
        self._vz_err_rate = 0.0
        self._seeded = False
        self._saturated = np.zeros(len(LOOPS), dtype=bool)
        self.last_inputs = np.zeros((len(LOOPS), 3))
        self.last_outputs = np.zeros(len(LOOPS))
        if self.adapter is not None:
            self.adapter.reset()
            self.integral_weights = self.adapter.weights.copy()
        self.lead.reset()

    # -- helpers ----------------------------------------------------------------------------
    def _dt(self, t_s: float) -> float:
        last, self._last_t = self._last_t, float(t_s)
        if last is None:
            return self.period_s
        return min(max(float(t_s) - last, 0.0), 5.0 * self.period_s)

    def _integrate(self, idx: slice, err: np.ndarray, dt: float) -> None:
        lim = self._i_err_max[idx]
        e = np.minimum(np.maximum(err, -lim), lim)
        # conditional integration: frozen while the loop's output is saturated the same way
        frozen = self._saturated[idx] & (e * self.integral[idx] > 0)
        step = np.where(frozen, 0.0, self.integral_weights[idx] * e * dt)
        im = self._i_max[idx]
        self.integral[idx] = np.minimum(np.maximum(self.integral[idx] + step, -im), im)

    # -- the step ---------------------------------------------------------------------------
    def update(self, t_s: float, estimate: StateEstimate, target: PositionTarget):
        cfg, p = self.config, self.params
        dt = self._dt(t_s)
        pos = np.asarray(estimate.position_ned_m, float)
        vel = np.asarray(estimate.velocity_ned_mps, float)
        v_ref = np.array(target.velocity_ned_mps, dtype=float)
        v_ref[:2] = _clip_norm(v_ref[:2], cfg.max_speed_mps)
        e_p = np.zeros(3) if target.position_ned_m is None else \
            np.asarray(target.position_ned_m, float) - pos
        e_p[:2] = _clip_norm(e_p[:2], cfg.max_position_error_m)
        e_p[2] = min(max(e_p[2], -cfg.max_position_error_m), cfg.max_position_error_m)
        e_v = v_ref - vel
        self._integrate(slice(0, 3), e_p, dt)
        x_pos = np.column_stack([e_p, e_v, self.integral[:3]])
        u_pos = self.laws.position(x_pos)
        # horizontal: acceleration demand (+ reference feed-forward + body drag at the demand)
        acc = np.zeros(3)
        acc[:2] = u_pos[:2] + self._drag_k * np.abs(v_ref[:2]) * v_ref[:2]
        if target.acceleration_ned_mps2 is not None:
            acc[:2] += np.asarray(target.acceleration_ned_mps2, float)[:2]
        # vertical: the down loop's output is a vertical-velocity demand
        vz_dem = v_ref[2] + u_pos[2]
        vz_err = vz_dem - vel[2]
        if self._last_vz_err is not None and dt > 0:
            raw = (vz_err - self._last_vz_err) / dt
            k = cfg.rate_derivative_filter_s
            a = dt / (k + dt) if k > 0 else 1.0
            self._vz_err_rate += a * (raw - self._vz_err_rate)
        self._last_vz_err = vz_err
        # throttle: upward acceleration from (e, ė, ∫e) of the vertical velocity (NED down ->
        # the loop works on up = -down)
        self._integrate(slice(3, 4), np.array([-vz_err]), dt)
        x_thr = np.array([-vz_err, -self._vz_err_rate, self.integral[3]])
        # desired attitude from the thrust vector (vertical first, horizontal cut to 28 deg)
        q = np.asarray(estimate.quaternion, float)
        yaw = float(target.yaw_rad)
        # roll / pitch / yaw need the desired attitude, which needs the collective: the
        # throttle first
        u_up = float(self.laws.throttle(x_thr[None, :])[0])
        acc[2] = -u_up
        if target.acceleration_ned_mps2 is not None:
            acc[2] += float(target.acceleration_ned_mps2[2])
        m = p.mass_kg
        f_up = m * (p.gravity_mps2 - acc[2])
        f_up_c = min(max(f_up, self._min_thrust_n), self._max_thrust_n)
        f_h = m * acc[:2]
        f_h_c = _clip_norm(f_h, f_up_c * self._tan_tilt)
        self._saturated[3] = f_up_c != f_up
        sat_h = bool(np.any(f_h_c != f_h))
        self._saturated[0:2] = sat_h
        thrust_vec = np.array([f_h_c[0], f_h_c[1], -f_up_c])
        q_des = attitude_from_thrust_vector(thrust_vec, yaw)
        # collective: the vertical component divided by the present tilt's cosine
        r22 = 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)
        thrust_n = min(f_up_c / max(r22, 0.5), self._max_thrust_n)
        if self.mode == "offboard-attitude":
            self.last_inputs[:3] = x_pos
            self.last_inputs[3] = x_thr
            self._adapt(dt)
            return AttitudeTarget(quaternion=q_des,
                                  thrust_norm=thrust_norm_from_newtons(thrust_n, p))
        err_att = attitude_error_frd(q, q_des)
        rates = np.asarray(estimate.rates_frd_rad_s, float)
        self._integrate(slice(4, 7), err_att, dt)
        x_rot = np.column_stack([err_att, -rates, self.integral[4:]])
        alpha = self.laws.rotation(x_rot)
        volts = self._motors(dt, estimate, thrust_n, alpha, rates, measured_speed=False)
        self.last_inputs[:3] = x_pos
        self.last_inputs[3] = x_thr
        self.last_inputs[4:] = x_rot
        self.last_outputs[:3] = u_pos
        self.last_outputs[3] = u_up
        self.last_outputs[4:] = alpha
        self._adapt(dt)
        return volts

    def attitude_step(self, t_s: float, estimate: StateEstimate, target: AttitudeTarget,
                      measured_speed: bool = True) -> np.ndarray:
        """The attitude part alone (on board): roll / pitch / yaw networks on the error to
        ``target.quaternion``, collective from ``target.thrust_norm``, mixer, lead."""
        from fnn.mixer import thrust_newtons_from_norm

        dt = self._dt(t_s)
        p = self.params
        q = np.asarray(estimate.quaternion, float)
        err_att = attitude_error_frd(q, np.asarray(target.quaternion, float))
        rates = np.asarray(estimate.rates_frd_rad_s, float)
        self._integrate(slice(4, 7), err_att, dt)
        x_rot = np.column_stack([err_att, -rates, self.integral[4:]])
        alpha = self.laws.rotation(x_rot)
        thrust_n = thrust_newtons_from_norm(target.thrust_norm, p)
        return self._motors(dt, estimate, thrust_n, alpha, rates, measured_speed)

    def _motors(self, dt, estimate, thrust_n, alpha, rates, measured_speed: bool):
        p = self.params
        w = rates
        ix, iy, iz = self.inertia
        gyro = np.array([(iz - iy) * w[1] * w[2], (ix - iz) * w[2] * w[0],
                         (iy - ix) * w[0] * w[1]])
        torque = self.inertia * alpha + gyro
        f = self.mixer.rotor_thrusts(thrust_n, torque)
        _, achieved = self.mixer.wrench(f)
        self._saturated[4:] = np.abs(achieved - torque) > 1e-6 * (1.0 + np.abs(torque))
        vss = self.mixer.thrusts_to_volts(f)
        measured = estimate.motor_speed_rad_s
        if not self._seeded:
            if measured is not None:
                self.lead.reset(p.steady_voltage_v(np.asarray(measured, float)))
            else:
                self.lead.reset(np.full(4, p.hover_voltage_v))
            self._seeded = True
        return self.lead.command(dt, vss, measured if measured_speed else None)

    def _adapt(self, dt: float) -> None:
        if self.adapter is None:
            return
        x = self.last_inputs
        n = 3 if self.mode == "offboard-attitude" else len(LOOPS)
        e = x[:n, 0] / self._e_scale[:n]
        e_dot = x[:n, 1] / self._e_dot_scale[:n]
        self.integral_weights[:n] = self.adapter.update(dt, e, e_dot)[:n]
