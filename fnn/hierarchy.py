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
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from core.config import NonNegativeFloat as NonNeg
from core.config import PositiveFloat as Pos
from core.config import read_yaml, validate
from core.errors import BadInput
from core.estimate import StateEstimate
from core.modes import ControllerName, ControlMode
from core.resources import config_path
from core.rotations import (
    attitude_error_scalar,
    thrust_attitude_scalar,
)
from core.setpoints import AttitudeTarget, PositionTarget
from core.vehicle import VehicleParams
from fnn import native
from fnn.adaptation import FuzzyAdaptation
from fnn.kernel_layout import IN_SIZE as _IN_SIZE
from fnn.kernel_layout import ST_ATTITUDE as _ST_ATTITUDE
from fnn.kernel_layout import ST_DESATURATE as _ST_DESATURATE  # noqa: F401 - tests read it
from fnn.kernel_layout import ST_VOLTS as _ST_VOLTS
from fnn.loops import (
    ATTITUDE_LOOPS,
    GROUPS,
    LOOPS,
    ONBOARD_GROUP,
    ONBOARD_LOOPS,
    POSITION_LOOPS,
)
from fnn.mixer import (
    Mixer,
    MotorLead,
    max_collective_thrust_n,
    thrust_newtons_from_norm,
    thrust_norm_from_newtons,
)

DEFAULT_CONFIG = config_path("fnn", "controller.yaml")

__all__ = ["ATTITUDE_LOOPS", "GROUPS", "LOOPS", "ONBOARD_GROUP", "ONBOARD_LOOPS",
           "POSITION_LOOPS", "AnfisGroup", "FnnHierarchy", "HierarchyConfig",
           "HierarchyConfigError", "LawBank", "LoopSpec", "NetworkBank", "TeacherLaws",
           "config_from_dict", "load_config", "loop_law_output", "teacher_output"]


class HierarchyConfigError(BadInput):
    """``configs/fnn/controller.yaml`` is invalid (the message names the file, line, field)."""


@dataclass(frozen=True)
class LoopSpec:
    """One sub-controller: teacher gains on (e, ė, ∫e), its output limit, input scales (the
    ranges the networks' terms are spread over) and the integrator's clamp."""

    __pydantic_config__ = ConfigDict(extra="forbid")

    kp: NonNeg
    kd: NonNeg
    ki: NonNeg
    out_max: Pos
    e_scale: Pos
    e_dot_scale: Pos
    i_scale: Pos
    i_max: NonNeg
    #: errors beyond this are not integrated (transients are the proportional term's job)
    i_error_max: NonNeg
    #: error-dependent gains of the law (0: the linear teacher): ``k_p`` is multiplied by
    #: ``1 + kp_shape phi(e / e_scale)`` and ``k_d`` by ``1 + kd_shape phi(ė / e_dot_scale)``,
    #: ``phi(z) = z² / (1 + z²)`` (0 at rest, 1 for large inputs: the gains at rest are
    #: ``k_p``, ``k_d``, what the linear model sees); found by the closed-loop tuner
    kp_shape: float = 0.0
    kd_shape: float = 0.0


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
    #: the position integrators integrate fully while the reference's acceleration along their
    #: axis is 0 and not at all above this (linear in between; 0 = no gating): the integral is
    #: for steady disturbances, the ramps' transients are the feed-forward's and kp's job
    integral_accel_gate_mps2: float = 0.0
    #: the gate's memory of the reference's acceleration decays with this time constant
    integral_gate_decay_s: float = 1.0
    min_thrust_fraction_of_weight: float = 0.2
    max_thrust_fraction_of_max: float = 0.9
    training: dict = field(default_factory=dict)
    adaptation: dict = field(default_factory=dict)
    #: the on-board attitude loop (``onboard:`` in the file): its rate and its roll / pitch /
    #: yaw sub-controllers (teacher gains, scales), designed for the vehicle's own rate with no
    #: link delay inside it; empty when the file has none
    onboard_rate_hz: float = 250.0
    onboard_loops: dict[str, LoopSpec] = field(default_factory=dict)
    #: the motor-lag lead's closed-loop time constant on board (rotor speeds measured there);
    #: None: the ground's ``motor_tau_c_s``
    onboard_motor_tau_c_s: float | None = None

    def onboard_config(self) -> HierarchyConfig:
        """This config with the on-board roll / pitch / yaw loops and rate in place of the
        ground's (what ``FnnOnboard`` runs)."""
        if not self.onboard_loops:
            raise HierarchyConfigError("the FNN config has no onboard: section (on-board "
                                       "attitude loops)")
        loops = dict(self.loops)
        loops.update(self.onboard_loops)
        tau = self.onboard_motor_tau_c_s
        return replace(self, loops=loops, rate_hz=self.onboard_rate_hz,
                       motor_tau_c_s=self.motor_tau_c_s if tau is None else tau)


# ---- the file's schema (``core.config``: errors name file:line: field) ------------------------
_FORBID = ConfigDict(extra="forbid")


class _GroundLoops(BaseModel):
    model_config = _FORBID

    north: LoopSpec
    east: LoopSpec
    down: LoopSpec
    throttle: LoopSpec
    roll: LoopSpec
    pitch: LoopSpec
    yaw: LoopSpec


class _OnboardLoops(BaseModel):
    model_config = _FORBID

    roll: LoopSpec
    pitch: LoopSpec
    yaw: LoopSpec


class _OnboardSection(BaseModel):
    model_config = _FORBID

    rate_hz: Pos = 250.0
    loops: _OnboardLoops
    motor_tau_c_s: Pos | None = None


class _AdaptationSection(BaseModel):
    """``fnn.adaptation.AdaptationConfig``'s fields (checked again by it)."""

    model_config = _FORBID

    gamma_1_s: NonNeg | None = None
    leak_1_s: NonNeg | None = None
    w_min: Pos | None = None
    w_max: Pos | None = None
    error_gain: Pos | None = None
    loops: list[Literal[LOOPS]] | None = None  # type: ignore[valid-type]


class ControllerFile(BaseModel):
    """The schema of ``configs/fnn/controller.yaml``."""

    model_config = _FORBID

    loops: _GroundLoops
    rate_hz: Pos = 50.0
    max_tilt_deg: Annotated[float, Field(gt=0, lt=89, allow_inf_nan=False, strict=True)] = 28.0
    max_speed_mps: Pos = 18.0
    max_position_error_m: Pos = 3.0
    motor_tau_c_s: Pos = 0.04
    drag_feedforward: NonNeg = 1.0
    rate_derivative_filter_s: NonNeg = 0.02
    integral_accel_gate_mps2: NonNeg = 0.0
    integral_gate_decay_s: NonNeg = 1.0
    min_thrust_fraction_of_weight: NonNeg = 0.2
    max_thrust_fraction_of_max: Pos = 0.9
    training: dict | None = None
    adaptation: _AdaptationSection | None = None
    onboard: _OnboardSection | None = None

    def to_config(self) -> HierarchyConfig:
        top = {k: getattr(self, k) for k in self.model_fields_set
               if k not in ("loops", "training", "adaptation", "onboard")}
        ob = self.onboard
        adaptation = {} if self.adaptation is None else \
            self.adaptation.model_dump(exclude_none=True)
        return HierarchyConfig(
            loops={n: getattr(self.loops, n) for n in LOOPS},
            training=dict(self.training or {}), adaptation=adaptation,
            onboard_rate_hz=250.0 if ob is None else ob.rate_hz,
            onboard_loops={} if ob is None else {n: getattr(ob.loops, n)
                                                 for n in ONBOARD_LOOPS},
            onboard_motor_tau_c_s=None if ob is None else ob.motor_tau_c_s, **top)


def config_from_dict(data: dict, source: str = "<dict>", lines=None) -> HierarchyConfig:
    """Validate a mapping (the YAML document) into a :class:`HierarchyConfig`."""
    return validate(ControllerFile, data, source, lines, HierarchyConfigError,
                    "FNN controller config").to_config()


def load_config(path: str | Path | None = None) -> HierarchyConfig:
    """Load the FNN controller config (default ``configs/fnn/controller.yaml``)."""
    data, lines, source = read_yaml(path if path is not None else DEFAULT_CONFIG,
                                    HierarchyConfigError, "FNN controller config")
    return config_from_dict(data, source, lines)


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


def teacher_output(spec_gains: np.ndarray, out_max: np.ndarray, x: np.ndarray,
                   shapes: np.ndarray | None = None, scales: np.ndarray | None = None
                   ) -> np.ndarray:
    """The teacher's saturated PID, batched: ``x`` (..., 3) -> ``A tanh(k . x / A)``; with
    ``shapes`` (..., 2: kp_shape, kd_shape) and ``scales`` (..., 2: e_scale, e_dot_scale) the
    gains on e and ė are error-dependent (``LoopSpec.kp_shape``)."""
    if shapes is None:
        return out_max * np.tanh(np.sum(spec_gains * x, axis=-1) / out_max)
    z_e = x[..., 0] / scales[..., 0]
    z_d = x[..., 1] / scales[..., 1]
    ge = 1.0 + shapes[..., 0] * z_e**2 / (1.0 + z_e**2)
    gd = 1.0 + shapes[..., 1] * z_d**2 / (1.0 + z_d**2)
    f = spec_gains[..., 0] * ge * x[..., 0] + spec_gains[..., 1] * gd * x[..., 1] \
        + spec_gains[..., 2] * x[..., 2]
    return out_max * np.tanh(f / out_max)


def loop_law_output(spec: LoopSpec, x: np.ndarray) -> np.ndarray:
    """One loop's law (``teacher_output`` with its shapes), ``x`` (..., 3) -> (...)."""
    return teacher_output(np.array([spec.kp, spec.kd, spec.ki]), np.array(spec.out_max), x,
                          np.array([spec.kp_shape, spec.kd_shape]),
                          np.array([spec.e_scale, spec.e_dot_scale]))


class TeacherLaws(LawBank):
    """The model-based design the networks imitate (see the module docstring)."""

    name = "teacher"

    def __init__(self, config: HierarchyConfig) -> None:
        g = np.array([[config.loops[n].kp, config.loops[n].kd, config.loops[n].ki]
                      for n in LOOPS])
        a = np.array([config.loops[n].out_max for n in LOOPS])
        self.gains, self.out_max = g, a
        self.shapes = np.array([[config.loops[n].kp_shape, config.loops[n].kd_shape]
                                for n in LOOPS])
        self.scales = np.array([[config.loops[n].e_scale, config.loops[n].e_dot_scale]
                                for n in LOOPS])
        self._shaped = bool(np.any(self.shapes != 0))

    def _eval(self, sl: slice, x):
        if not self._shaped:
            return teacher_output(self.gains[sl], self.out_max[sl], x)
        return teacher_output(self.gains[sl], self.out_max[sl], x, self.shapes[sl],
                              self.scales[sl])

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
        self._c_args = tuple(np.ascontiguousarray(a, dtype=np.float64) for a in (
            self._inv_scale, self.centres, self._neg_inv_2s2)) + (
            np.ascontiguousarray(self.rule_index, dtype=np.int64),
            np.ascontiguousarray(self.consequents, dtype=np.float64),
            np.ascontiguousarray(self._mid, dtype=np.float64),
            np.ascontiguousarray(self._half, dtype=np.float64))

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
        """``x`` (K, n_in) raw inputs -> (K,) outputs (compiled; ``evaluate_numpy`` is the
        same in vectorised numpy)."""
        out = np.empty(self.centres.shape[0])
        native.jit()._anfis_group_kernel(np.ascontiguousarray(x, dtype=np.float64),
                                         *self._c_args, out)
        return out

    def evaluate_numpy(self, x: np.ndarray) -> np.ndarray:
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
def _floats(v) -> list[float]:
    """A vector as a list of Python floats (cheap scalar arithmetic)."""
    return v.tolist() if isinstance(v, np.ndarray) else [float(x) for x in v]



class FnnHierarchy:
    """Position controller over the four-part attitude controller (``fnn.controller.Controller``).

    ``ControlMode.OFFBOARD_MOTORS`` returns four volts; ``OFFBOARD_ATTITUDE`` runs the position part
    and throttle on the ground and returns an ``AttitudeTarget`` (the vehicle's on-board loops
    track it).  ``adapter`` (``fnn.adaptation.FuzzyAdaptation`` or None) updates
    ``integral_weights`` (the integral input nodes' weights) every step from each loop's
    normalised (e, ė)."""

    def __init__(self, laws: LawBank, config: HierarchyConfig, params: VehicleParams,
                 mode: ControlMode | str = ControlMode.OFFBOARD_MOTORS,
                 adapter: FuzzyAdaptation | None = None,
                 name: str = ControllerName.FNN) -> None:
        self.laws = laws
        self.config = config
        self.params = params
        try:
            self.mode = ControlMode(mode)
        except ValueError:
            raise HierarchyConfigError(f"unknown mode {mode!r}", "mode") from None
        self.name = name
        self.adapter = adapter
        self.mixer = Mixer(params=params)
        # the motor-lag lead only where thrust lags the voltage (``VehicleParams.for_plant``)
        self.lead = MotorLead(params, config.motor_tau_c_s, self.mixer.max_volts_v,
                              enabled=params.has_motor_lag)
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
        self._accel_gate = config.integral_accel_gate_mps2
        self._inertia_t = tuple(float(v) for v in self.inertia)
        self._two_l = 2.0 * params.arm_length_m
        self._yaw_gain = 4.0 * self.mixer.yaw_sign * self.mixer.yaw_coefficient_m
        self._fmax = float(self.mixer.max_rotor_thrust_n)
        self._seed_static = params.thrust_law != "kf-omega2"
        self._thrust_per_volt2 = float(params.thrust_per_volt2_n)
        self._max_volts = float(self.mixer.max_volts_v)
        self._lead_consts = (float(params.motor_quad_v_s2),
                             float(params.motor_speed_constant_v_s_per_rad),
                             float(params.motor_gain), float(config.motor_tau_c_s))
        self._ones3 = np.ones(3)
        self._gate_tau = config.integral_gate_decay_s
        self.period_s = 1.0 / config.rate_hz
        #: the integral input weights a flight starts from without adaptation (1 = as trained)
        self.base_integral_weights = np.ones(len(LOOPS))
        #: the whole step in one compiled call (``_fused_step``) where it applies: the trained
        #: networks and the seed's static thrust law; ``update_reference`` is the Python path
        #: (set False to fly on it)
        self.fast_path = isinstance(laws, NetworkBank) and self._seed_static
        self._fast_attitude = self.mode == ControlMode.OFFBOARD_ATTITUDE
        if isinstance(laws, NetworkBank):
            self._fast_nets = tuple(laws.groups[g]._c_args for g in GROUPS)
        self._fast_consts = np.array([
            config.max_speed_mps, config.max_position_error_m, self._accel_gate, self._gate_tau,
            self._drag_k, config.rate_derivative_filter_s, params.mass_kg, params.gravity_mps2,
            self._min_thrust_n, self._max_thrust_n, self._tan_tilt, *self._inertia_t,
            self._two_l, self._yaw_gain, self._fmax, self._thrust_per_volt2, self._max_volts,
            *self._lead_consts, float(self.lead.enabled), float(self._fast_attitude)],
            dtype=np.float64)
        self._fast_in = np.zeros(_IN_SIZE)
        #: ahead of time where fnn._native is built, numba's JIT otherwise (fnn.native)
        self._fused_step = native.fused_step() if self.fast_path else None  # or at first use
        self._fast_out = np.zeros(10)
        self._no_adapter = (False, np.zeros(10), np.zeros((4, 7)), np.zeros((4, 7)),
                            np.zeros(49), np.zeros(len(LOOPS), dtype=bool),
                            np.zeros(len(LOOPS)), np.zeros(len(LOOPS)))
        self.reset()

    def reset(self) -> None:
        self.integral = np.zeros(len(LOOPS))
        self.integral_weights = self.base_integral_weights.copy()
        self._last_t: float | None = None
        self._last_vz_err: float | None = None
        self._vz_err_rate = 0.0
        self._gate_acc = [0.0, 0.0, 0.0]
        #: the compiled path's copy of the four above (``_fused_step``'s ``st``)
        self._fast_state = np.zeros(6)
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

    def _integrate(self, idx: slice, err: np.ndarray, dt: float, gate=None) -> None:
        """Conditional integration (compiled, ``_integrate_kernel``): errors up to
        i_error_max are integrated, beyond it the rate tapers to 0 at twice it (a large error
        is a transient, not a steady disturbance: a vehicle chasing a far set-point must not
        wind the integral up), scaled by ``gate``; frozen while the loop's output is saturated
        the same way (tilt / thrust / torque); clamped to i_max."""
        err = np.ascontiguousarray(err, dtype=np.float64)
        g = self._ones3[:len(err)] if gate is None else np.ascontiguousarray(gate, np.float64)
        native.jit()._integrate_kernel(self.integral, self.integral_weights, self._saturated,
                                       self._i_err_max, self._i_max, err, g, float(dt),
                                       idx.start)

    # -- the step ---------------------------------------------------------------------------
    def update(self, t_s: float, estimate: StateEstimate, target: PositionTarget):
        if self.fast_path:
            return self._update_fast(t_s, estimate, target)
        return self.update_reference(t_s, estimate, target)

    def _update_fast(self, t_s: float, estimate: StateEstimate, target: PositionTarget):
        """``update_reference`` through ``_fused_step`` (inputs packed into one buffer)."""
        dt = self._dt(t_s)
        s = self._fast_in
        s[0:3] = estimate.position_ned_m
        s[3:6] = estimate.velocity_ned_mps
        s[6:9] = target.velocity_ned_mps
        pos, acc = target.position_ned_m, target.acceleration_ned_mps2
        if pos is None:
            s[9] = 0.0
        else:
            s[9] = 1.0
            s[10:13] = pos
        if acc is None:
            s[13] = 0.0
        else:
            s[13] = 1.0
            s[14:17] = acc
        s[17] = target.yaw_rad
        s[18:22] = estimate.quaternion
        s[22:25] = estimate.rates_frd_rad_s
        if not self._fast_attitude and not self._seeded:
            self._seed_lead(estimate.motor_speed_rad_s)
        ad = self.adapter
        ad_args = self._no_adapter if ad is None else (True, *ad.kernel_args())
        out = self._fast_out
        gp, gt, gr = self._fast_nets
        step = self._fused_step
        if step is None:  # fast_path set after the construction
            step = self._fused_step = native.fused_step()
        step(dt, s, self._fast_consts, self._fast_state, self.integral, self.integral_weights,
             self._saturated, self._i_err_max, self._i_max, gp, gt, gr, *ad_args,
             self._e_scale, self._e_dot_scale, self.lead._vss_hat, self.last_inputs,
             self.last_outputs, out)
        status = out[4]
        if status == _ST_VOLTS:
            return out[:4].copy()
        if status == _ST_ATTITUDE:
            return AttitudeTarget(quaternion=out[6:10].copy(),
                                  thrust_norm=thrust_norm_from_newtons(float(out[5]),
                                                                       self.params))
        # the allocation left [0, F_max]: the mixer desaturates (the adaptation, independent
        # of the motors, has run)
        return self._motors(dt, estimate, float(out[5]), self.last_outputs[4:].copy(),
                            _floats(estimate.rates_frd_rad_s), measured_speed=False)

    def update_reference(self, t_s: float, estimate: StateEstimate, target: PositionTarget):
        """One step in Python (the reference of the compiled path)."""
        # scalar float arithmetic on the 3-vectors (numpy calls on 3-element arrays cost ~1 us
        # each; the networks, integrators and adaptation are compiled kernels)
        cfg, p = self.config, self.params
        dt = self._dt(t_s)
        px, py, pz = _floats(estimate.position_ned_m)
        vx, vy, vz = _floats(estimate.velocity_ned_mps)
        rx, ry, rz = _floats(target.velocity_ned_mps)
        n = math.hypot(rx, ry)
        if n > cfg.max_speed_mps:
            rx, ry = rx * (cfg.max_speed_mps / n), ry * (cfg.max_speed_mps / n)
        if target.position_ned_m is None:
            ex = ey = ez = 0.0
        else:
            tx, ty, tz = _floats(target.position_ned_m)
            ex, ey, ez = tx - px, ty - py, tz - pz
        lim = cfg.max_position_error_m
        n = math.hypot(ex, ey)
        if n > lim:
            ex, ey = ex * (lim / n), ey * (lim / n)
        ez = min(max(ez, -lim), lim)
        evx, evy, evz = rx - vx, ry - vy, rz - vz
        if target.acceleration_ned_mps2 is None:
            ax_ref = ay_ref = az_ref = 0.0
        else:
            ax_ref, ay_ref, az_ref = _floats(target.acceleration_ned_mps2)
        gate = None
        if self._accel_gate > 0:
            # peak-hold with exponential decay: the gate reopens gradually after a ramp, once
            # the vehicle has caught up with the reference
            decay = math.exp(-dt / self._gate_tau) if self._gate_tau > 0 else 0.0
            ga = self._gate_acc
            ga[0] = max(abs(ax_ref), ga[0] * decay)
            ga[1] = max(abs(ay_ref), ga[1] * decay)
            ga[2] = max(abs(az_ref), ga[2] * decay)
            g = self._accel_gate
            gate = np.array([max(1.0 - ga[0] / g, 0.0), max(1.0 - ga[1] / g, 0.0),
                             max(1.0 - ga[2] / g, 0.0)])
        self._integrate(slice(0, 3), np.array([ex, ey, ez]), dt, gate)
        i_n, i_e, i_d, i_t, *_ = self.integral.tolist()
        x_pos = np.array([[ex, evx, i_n], [ey, evy, i_e], [ez, evz, i_d]])
        u_pos = self.laws.position(x_pos)
        un, ue, ud = u_pos.tolist()
        # horizontal: acceleration demand (+ reference feed-forward + body drag at the demand)
        dk = self._drag_k
        acc_x = un + dk * abs(rx) * rx + ax_ref
        acc_y = ue + dk * abs(ry) * ry + ay_ref
        # vertical: the down loop's output is a vertical-velocity demand
        vz_err = rz + ud - vz
        if self._last_vz_err is not None and dt > 0:
            raw = (vz_err - self._last_vz_err) / dt
            k = cfg.rate_derivative_filter_s
            a = dt / (k + dt) if k > 0 else 1.0
            self._vz_err_rate += a * (raw - self._vz_err_rate)
        self._last_vz_err = vz_err
        # throttle: upward acceleration from (e, ė, ∫e) of the vertical velocity (NED down ->
        # the loop works on up = -down); roll / pitch / yaw need the desired attitude, which
        # needs the collective: the throttle first
        self._integrate(slice(3, 4), np.array([-vz_err]), dt)
        x_thr = np.array([-vz_err, -self._vz_err_rate, float(self.integral[3])])
        u_up = float(self.laws.throttle(x_thr[None, :])[0])
        acc_z = -u_up + az_ref
        # desired attitude from the thrust vector (vertical first, horizontal cut to 28 deg)
        m = p.mass_kg
        f_up = m * (p.gravity_mps2 - acc_z)
        f_up_c = min(max(f_up, self._min_thrust_n), self._max_thrust_n)
        fx, fy = m * acc_x, m * acc_y
        h_lim = f_up_c * self._tan_tilt
        n = math.hypot(fx, fy)
        sat_h = n > h_lim
        if sat_h:
            fx, fy = fx * (h_lim / n), fy * (h_lim / n)
        sat = self._saturated
        sat[0] = sat[1] = sat_h
        sat[3] = f_up_c != f_up
        q = _floats(estimate.quaternion)
        q_des_t = thrust_attitude_scalar(fx, fy, -f_up_c, float(target.yaw_rad))
        # collective: the vertical component divided by the present tilt's cosine
        r22 = 1.0 - 2.0 * (q[1] ** 2 + q[2] ** 2)
        thrust_n = min(f_up_c / max(r22, 0.5), self._max_thrust_n)
        li, lo = self.last_inputs, self.last_outputs
        li[:3] = x_pos
        li[3] = x_thr
        if self.mode == ControlMode.OFFBOARD_ATTITUDE:
            self._adapt(dt)
            return AttitudeTarget(quaternion=np.array(q_des_t),
                                  thrust_norm=thrust_norm_from_newtons(thrust_n, p))
        err_att = attitude_error_scalar(q, q_des_t)
        rates = _floats(estimate.rates_frd_rad_s)
        self._integrate(slice(4, 7), np.array(err_att), dt)
        i_r, i_p, i_y = self.integral[4:].tolist()
        x_rot = np.array([[err_att[0], -rates[0], i_r], [err_att[1], -rates[1], i_p],
                          [err_att[2], -rates[2], i_y]])
        alpha = self.laws.rotation(x_rot)
        volts = self._motors(dt, estimate, thrust_n, alpha, rates, measured_speed=False)
        li[4:] = x_rot
        lo[:3] = u_pos
        lo[3] = u_up
        lo[4:] = alpha
        self._adapt(dt)
        return volts

    def motor_passthrough(self, t_s: float, volts) -> np.ndarray:
        """Four voltages passed through (clipped to the supply), the lead's model kept in
        step with them (a ``MotorTarget`` on board)."""
        dt = self._dt(t_s)
        v = np.clip(np.asarray(volts, float), 0.0, self.mixer.max_volts_v)
        self.lead.observe(dt, v)
        return v

    def attitude_step(self, t_s: float, estimate: StateEstimate, target: AttitudeTarget,
                      measured_speed: bool = True) -> np.ndarray:
        """The attitude part alone (on board): roll / pitch / yaw networks on the error to
        ``target.quaternion``, collective from ``target.thrust_norm``, mixer, lead."""
        dt = self._dt(t_s)
        p = self.params
        q = np.asarray(estimate.quaternion, float)
        err_att = np.array(attitude_error_scalar(
            q.tolist(), np.asarray(target.quaternion, float).tolist()))
        rates = np.asarray(estimate.rates_frd_rad_s, float)
        self._integrate(slice(4, 7), err_att, dt)
        x_rot = np.empty((3, 3))
        x_rot[:, 0], x_rot[:, 1], x_rot[:, 2] = err_att, -rates, self.integral[4:]
        alpha = self.laws.rotation(x_rot)
        thrust_n = thrust_newtons_from_norm(target.thrust_norm, p)
        return self._motors(dt, estimate, thrust_n, alpha, rates, measured_speed)

    def _motors(self, dt, estimate, thrust_n, alpha, rates, measured_speed: bool):
        """Torques (inertia x alpha + gyroscopic) -> rotor thrusts (7-2) -> steady volts ->
        the motor lead.  The common case (the exact allocation fits in [0, F_max], the seed's
        static thrust law) is scalar arithmetic; otherwise ``fnn.mixer.Mixer`` desaturates."""
        w0, w1, w2 = rates.tolist() if isinstance(rates, np.ndarray) else rates
        a0, a1, a2 = alpha.tolist()
        ix, iy, iz = self._inertia_t
        tx = ix * a0 + (iz - iy) * w1 * w2
        ty = iy * a1 + (ix - iz) * w2 * w0
        tz = iz * a2 + (iy - ix) * w0 * w1
        # the exact allocation (fnn.mixer.Mixer.allocate): rotors 1 front, 2 left, 3 rear, 4 right
        r, pc, y, b = tx / self._two_l, ty / self._two_l, tz / self._yaw_gain, thrust_n / 4.0
        f = (b + pc + y, b + r - y, b - pc + y, b - r - y)
        sat = self._saturated
        if min(f) >= 0.0 and max(f) <= self._fmax:
            sat[4] = sat[5] = sat[6] = False
        else:
            torque = np.array([tx, ty, tz])
            f_arr = self.mixer.rotor_thrusts(thrust_n, torque)
            _, achieved = self.mixer.wrench(f_arr)
            sat[4:] = np.abs(achieved - torque) > 1e-6 * (1.0 + np.abs(torque))
            f = f_arr.tolist()
        vmax = self._max_volts
        if self._seed_static:
            k, fmax = self._thrust_per_volt2, self._fmax
            vss = [min(math.sqrt(min(max(fi, 0.0), fmax) / k), vmax) for fi in f]
        else:
            vss = self.mixer.thrusts_to_volts(np.asarray(f, float)).tolist()
        measured = estimate.motor_speed_rad_s
        if not self._seeded:
            self._seed_lead(measured)
        if measured_speed and measured is not None or not self.lead.enabled:
            return self.lead.command(dt, np.array(vss), measured if measured_speed else None)
        # fnn.mixer.MotorLead.command on its internal model, in scalars (same formulas): the
        # present V_ss, its rotor speed and lag, the lead, then the model over the coming hold
        qa, kb, gain, tau_c = self._lead_consts
        hat = self.lead.predicted_vss_v.tolist()
        volts, nxt = [0.0] * 4, [0.0] * 4
        for i in range(4):
            v0 = hat[i]
            omega = (-kb + math.sqrt(kb * kb + 4.0 * qa * max(v0, 0.0))) / (2.0 * qa)
            tau_m = 1.0 / (gain * (kb + 2.0 * qa * max(omega, 0.0)))
            u = min(max(v0 + (tau_m / tau_c) * (vss[i] - v0), 0.0), vmax)
            volts[i] = u
            nxt[i] = u + (v0 - u) * math.exp(-max(dt, 0.0) / tau_m)
        self.lead.reset(nxt)
        return np.array(volts)

    def _seed_lead(self, measured) -> None:
        """The lead's model starts at the measured rotor speeds' V_ss (hover if none)."""
        p = self.params
        if measured is not None:
            self.lead.reset(p.steady_voltage_v(np.asarray(measured, float)))
        else:
            self.lead.reset(np.full(4, p.hover_voltage_v))
        self._seeded = True

    def _adapt(self, dt: float) -> None:
        if self.adapter is None:
            return
        x = self.last_inputs
        n = 3 if self.mode == ControlMode.OFFBOARD_ATTITUDE else len(LOOPS)
        e = x[:n, 0] / self._e_scale[:n]
        e_dot = x[:n, 1] / self._e_dot_scale[:n]
        self.integral_weights[:n] = self.adapter.update(dt, e, e_dot)[:n]
