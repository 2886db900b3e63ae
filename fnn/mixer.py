"""The motor mixer of the seed's equation (7-2), done in thrust space, and the motor-lag lead.

Seed (7-2), motors 1 front, 2 left, 3 rear, 4 right::

    V1 = a_t + a_p + a_y      V2 = a_t - a_r - a_y
    V3 = a_t - a_p + a_y      V4 = a_t + a_r - a_y

The same pattern is applied here to rotor *thrusts* and then converted to voltages, because the
torques are linear in thrust, not in voltage.  With collective thrust ``T`` and FRD torques
``tau`` (N m)::

    F1 = T/4 + tau_y/(2 l) + tau_z/(4 s c_y)       (front: a_p > 0 pitches nose up)
    F2 = T/4 + tau_x/(2 l) - tau_z/(4 s c_y)       (left:  a_r > 0 rolls right)
    F3 = T/4 - tau_y/(2 l) + tau_z/(4 s c_y)
    F4 = T/4 - tau_x/(2 l) - tau_z/(4 s c_y)

so that ``tau_x = l (F2 - F4)``, ``tau_y = l (F1 - F3)``, ``tau_z = s c_y (F1 - F2 + F3 - F4)``,
exactly the full model's torques (``sitl_plant/full.py``).  Reading it against (7-2):
``a_t = T/4``, ``a_p = tau_y / (2 l)`` (FRD pitch up), ``a_r = -tau_x / (2 l)`` (the seed's roll
sign is the opposite of FRD roll: its ``-a_r`` on motor 2 raises the left rotor for a negative
``a_r``), ``a_y = tau_z / (4 s c_y)``, all in newtons.  ``s`` is the model's ``yaw_sign`` (+1
full model, -1 thesis model: (3-82) turns the body the mirror way) and ``c_y`` the yaw torque per
newton of rotor thrust, ``d(D Omega^2)/dF`` linearised at hover through the thrust curve.

Thrust to voltage: at steady state ``F = k_V V^2`` (``params.thrust_per_volt2_n``, (3-73)) for
both models, so ``V = sqrt(F / k_V)``; with the full model's optional ``kf-omega2`` law,
``V = V_ss(sqrt(F / k_F))``.  Rotor thrusts are kept within ``[0, F(max_motor_speed_rad_s)]``
(section 8.0: 380 rad/s) with priority to thrust, roll and pitch over yaw.

The motors lag (3-65): ``V_ss = (R D/k_q) Omega^2 + k_e Omega`` obeys exactly
``dV_ss/dt = (V - V_ss) / tau_m(Omega)``, ``tau_m = 1 / (gain (k_e + 2 (R D/k_q) Omega))``
(0.169 s at hover).  ``MotorLead`` inverts that lag: it commands
``V = V_ss + (tau_m / tau_c) (V_ss,des - V_ss)`` so ``V_ss`` (hence thrust) follows its demand
with the faster time constant ``tau_c``; ``V_ss`` is measured (rotor speeds) or predicted by an
internal model of the motor fed with the commands actually sent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from core.vehicle import VehicleParams


def _clip(a, lo, hi):
    """np.clip without its overhead on 4-vectors."""
    return np.minimum(np.maximum(a, lo), hi)


def _clip_float(x: float, lo: float, hi: float) -> float:
    """``_clip`` of one float, bit for bit: ``np.maximum(x, lo)`` is ``x`` if ``x > lo`` or
    NaN, else ``lo`` (so ``-0.0`` against ``0.0`` gives ``0.0``, unlike ``max``); then
    ``np.minimum`` the same way."""
    x = lo if x <= lo else x
    return hi if x >= hi else x


# Rotor pattern of the thrust-space (7-2): columns T, tau_x, tau_y, tau_z (before scaling).
_ROLL = np.array([0.0, 1.0, 0.0, -1.0])
_PITCH = np.array([1.0, 0.0, -1.0, 0.0])
_YAW = np.array([1.0, -1.0, 1.0, -1.0])


def rotor_thrust_from_speed_n(omega_rad_s, params: VehicleParams) -> np.ndarray:
    """Steady static thrust per rotor from rotor speed, by the vehicle's thrust law."""
    omega = np.asarray(omega_rad_s, dtype=float)
    if params.thrust_law == "kf-omega2":
        return params.kf_n_s2 * omega * omega
    vss = params.steady_voltage_v(omega)
    return params.thrust_per_volt2_n * vss * vss


def max_rotor_thrust_n(params: VehicleParams) -> float:
    """Thrust of one rotor at ``max_motor_speed_rad_s`` (section 8.0)."""
    return float(rotor_thrust_from_speed_n(params.max_motor_speed_rad_s, params))


def max_collective_thrust_n(params: VehicleParams) -> float:
    """Four rotors at ``max_motor_speed_rad_s``: the unit of ``AttitudeTarget.thrust_norm``."""
    return 4.0 * max_rotor_thrust_n(params)


def thrust_norm_from_newtons(thrust_n: float, params: VehicleParams) -> float:
    """Collective thrust (N) -> SET_ATTITUDE_TARGET's normalised thrust in [0, 1]."""
    return float(min(max(thrust_n / max_collective_thrust_n(params), 0.0), 1.0))


def thrust_newtons_from_norm(thrust_norm: float, params: VehicleParams) -> float:
    """SET_ATTITUDE_TARGET's normalised thrust (clipped to [0, 1]) -> collective thrust (N)."""
    return float(min(max(thrust_norm, 0.0), 1.0)) * max_collective_thrust_n(params)


def motor_time_constant_s(omega_rad_s, params: VehicleParams):
    """First-order time constant of (3-65) linearised at rotor speed ``omega``."""
    slope = params.motor_speed_constant_v_s_per_rad + 2.0 * params.motor_quad_v_s2 * np.maximum(
        np.asarray(omega_rad_s, dtype=float), 0.0
    )
    return 1.0 / (params.motor_gain * slope)


def yaw_torque_per_thrust_m(params: VehicleParams) -> float:
    """c_y = d(D Omega^2)/dF at hover (N m of yaw reaction per N of rotor thrust)."""
    w = params.hover_speed_rad_s
    if params.thrust_law == "kf-omega2":
        dfdw = 2.0 * params.kf_n_s2 * w
    else:
        vss = float(params.steady_voltage_v(w))
        slope = params.motor_speed_constant_v_s_per_rad + 2.0 * params.motor_quad_v_s2 * w
        dfdw = 2.0 * params.thrust_per_volt2_n * vss * slope
    return 2.0 * params.rotor_drag_coefficient_n_m_s2 * w / dfdw


@dataclass(frozen=True)
class Mixer:
    """Collective thrust + FRD torques <-> four rotor thrusts <-> four steady voltages."""

    params: VehicleParams

    @classmethod
    def for_model(cls, model, params: VehicleParams) -> Mixer:
        """A mixer for ``params`` as flown in ``model`` (``VehicleParams.for_plant``)."""
        return cls(params=params.for_plant(model))

    @property
    def yaw_sign(self) -> float:
        """The plant's yaw sign (``VehicleParams.yaw_sign``)."""
        return self.params.yaw_sign

    # ---- constants ---------------------------------------------------------------------------
    @cached_property
    def max_rotor_thrust_n(self) -> float:
        return max_rotor_thrust_n(self.params)

    @cached_property
    def max_volts_v(self) -> float:
        """The voltage whose steady rotor speed is ``max_motor_speed_rad_s`` (never exceeded)."""
        return float(
            min(
                self.params.steady_voltage_v(self.params.max_motor_speed_rad_s),
                self.params.max_motor_voltage_v,
            )
        )

    @cached_property
    def yaw_coefficient_m(self) -> float:
        return yaw_torque_per_thrust_m(self.params)

    @cached_property
    def _yaw_gain(self) -> float:
        """``4 s c_y``: the yaw term of the allocation is ``tau_z / _yaw_gain`` per rotor."""
        return 4.0 * self.yaw_sign * self.yaw_coefficient_m

    # ---- thrust space ------------------------------------------------------------------------
    # The per-step work is on Python floats in the order of operations of the numpy array code
    # it replaced (bit-identical, kept as the reference in tests/test_mixer_floats.py): numpy
    # calls on 4-element arrays cost ~1 us each.
    def allocate(self, thrust_n: float, torque_frd_n_m) -> np.ndarray:
        """Rotor thrusts (N) giving exactly ``thrust_n`` and ``torque_frd_n_m``, unclipped."""
        tx, ty, tz = (float(v) for v in torque_frd_n_m)
        return np.array(self.allocate_floats(thrust_n, tx, ty, tz))

    def allocate_floats(self, thrust_n: float, tx_n_m: float, ty_n_m: float,
                        tz_n_m: float) -> tuple[float, float, float, float]:
        """``allocate`` on floats: ``thrust_n / 4 + roll/pitch pattern + yaw pattern``."""
        two_l = 2.0 * self.params.arm_length_m
        r, p = tx_n_m / two_l, ty_n_m / two_l
        y = tz_n_m / self._yaw_gain
        b = thrust_n / 4.0
        # the patterns' zero entries multiply too (0.0 * r): the sign of a zero, NaN
        return (b + (0.0 * r + p) + y, b + (r + 0.0 * p) - y,
                b + (0.0 * r - p) + y, b + (0.0 * p - r) - y)

    def rotor_thrusts(self, thrust_n: float, torque_frd_n_m) -> np.ndarray:
        """Rotor thrusts within ``[0, F_max]``: the exact allocation when it fits; otherwise
        roll/pitch kept (scaled only if they alone do not fit), collective shifted as little as
        needed, then as much of the yaw as fits."""
        tx, ty, tz = (float(v) for v in torque_frd_n_m)
        return np.array(self.rotor_thrusts_floats(thrust_n, tx, ty, tz)[0])

    def rotor_thrusts_floats(self, thrust_n: float, tx_n_m: float, ty_n_m: float,
                             tz_n_m: float) -> tuple[tuple[float, ...], bool]:
        """``rotor_thrusts`` on floats; also whether the exact allocation fitted (then the
        achieved wrench is the demanded one: nothing was saturated)."""
        fmax = self.max_rotor_thrust_n
        f0, f1, f2, f3 = f = self.allocate_floats(thrust_n, tx_n_m, ty_n_m, tz_n_m)
        # each comparison (np.min/np.max of the array: any NaN fails them all)
        if (f0 >= 0.0 and f1 >= 0.0 and f2 >= 0.0 and f3 >= 0.0
                and f0 <= fmax and f1 <= fmax and f2 <= fmax and f3 <= fmax):
            return f, True
        return self._desaturate(thrust_n, tx_n_m, ty_n_m, tz_n_m), False

    def _desaturate(self, thrust_n, tx, ty, tz) -> tuple[float, ...]:
        fmax = self.max_rotor_thrust_n
        two_l = 2.0 * self.params.arm_length_m
        r, p = tx / two_l, ty / two_l
        rp = [p, r, -p, -r]
        spread = 2.0 * max(abs(r), abs(p))
        if spread > fmax:
            rp = [v * (fmax / spread) for v in rp]
        lo, hi = min(rp), max(rp)
        base = min(max(float(thrust_n) / 4.0, -lo), fmax - hi)
        f = [base + v for v in rp]
        y = tz / (4.0 * self.yaw_sign * self.yaw_coefficient_m)
        k = 1.0
        if abs(y) > 1e-12:
            for fi, si in zip(f, (1.0, -1.0, 1.0, -1.0), strict=True):
                yi = si * y
                k = min(k, (fmax - fi) / yi if yi > 0 else fi / -yi)
        k = max(k, 0.0)
        return tuple(min(max(fi + k * si * y, 0.0), fmax)
                     for fi, si in zip(f, (1.0, -1.0, 1.0, -1.0), strict=True))

    def wrench(self, rotor_thrust_n) -> tuple[float, np.ndarray]:
        """Rotor thrusts -> (collective thrust N, FRD torques N m), the model's torque law."""
        f = np.asarray(rotor_thrust_n, dtype=float)
        l = self.params.arm_length_m
        tau = np.array(
            [
                l * (f[1] - f[3]),
                l * (f[0] - f[2]),
                self.yaw_sign * self.yaw_coefficient_m * float(_YAW @ f),
            ]
        )
        return float(f.sum()), tau

    # ---- voltage -----------------------------------------------------------------------------
    def thrusts_to_volts(self, rotor_thrust_n) -> np.ndarray:
        """Steady voltage giving each rotor thrust (clipped to ``[0, max_volts_v]``)."""
        return np.array(self.thrusts_to_volts_floats([float(v) for v in rotor_thrust_n]))

    def thrusts_to_volts_floats(self, rotor_thrust_n) -> list[float]:
        """``thrusts_to_volts`` on floats (each clip as ``np.minimum(np.maximum(x, lo), hi)``:
        ``_clip_float``)."""
        fmax, vmax, p = self.max_rotor_thrust_n, self.max_volts_v, self.params
        out = []
        if p.thrust_law == "kf-omega2":
            kf, a, b = p.kf_n_s2, p.motor_quad_v_s2, p.motor_speed_constant_v_s_per_rad
            for f in rotor_thrust_n:
                w = math.sqrt(_clip_float(f, 0.0, fmax) / kf)
                out.append(_clip_float(a * (w * w) + b * w, 0.0, vmax))  # steady_voltage_v
        else:
            k = p.thrust_per_volt2_n
            for f in rotor_thrust_n:
                out.append(_clip_float(math.sqrt(_clip_float(f, 0.0, fmax) / k), 0.0, vmax))
        return out

    def volts_to_thrusts(self, volts) -> np.ndarray:
        """Steady rotor thrust of each voltage (the inverse of ``thrusts_to_volts``)."""
        v = _clip(np.asarray(volts, dtype=float), 0.0, self.params.max_motor_voltage_v)
        p = self.params
        if p.thrust_law == "kf-omega2":
            return rotor_thrust_from_speed_n(p.steady_speed_rad_s(v), p)
        return p.thrust_per_volt2_n * v * v

    def volts(self, thrust_n: float, torque_frd_n_m) -> np.ndarray:
        """Collective thrust and FRD torques -> four steady motor voltages (desaturated)."""
        return self.thrusts_to_volts(self.rotor_thrusts(thrust_n, torque_frd_n_m))

    def inverse(self, volts) -> tuple[float, np.ndarray]:
        """Four steady motor voltages -> (collective thrust N, FRD torques N m)."""
        return self.wrench(self.volts_to_thrusts(volts))


class MotorLead:
    """Inverts the motors' first-order lag so thrust follows its demand with ``tau_c``.

    ``command(dt_s, vss_demand_v, omega_rad_s)`` returns the four voltages to send.  With
    ``omega_rad_s`` (measured rotor speeds) the present ``V_ss`` is computed from them;
    otherwise an internal model of (3-65) predicts it from the voltages sent.  ``tau_c_s <= 0``
    (or ``enabled=False``) passes the demand through."""

    def __init__(self, params: VehicleParams, tau_c_s: float, max_volts_v: float,
                 enabled: bool = True) -> None:
        self.params = params
        self.tau_c_s = float(tau_c_s)
        self.max_volts_v = float(max_volts_v)
        self.enabled = bool(enabled) and self.tau_c_s > 0.0
        self._vss_hat = np.zeros(4)

    def reset(self, vss_v=None) -> None:
        self._vss_hat = np.zeros(4) if vss_v is None else np.array(vss_v, dtype=float)

    @property
    def predicted_vss_v(self) -> np.ndarray:
        return self._vss_hat.copy()

    def command(self, dt_s: float, vss_demand_v, omega_rad_s=None) -> np.ndarray:
        return np.array(self.command_floats(dt_s, vss_demand_v, omega_rad_s))

    def command_floats(self, dt_s: float, vss_demand_v, omega_rad_s=None) -> list[float]:
        """``command`` on Python floats, in the order of operations of the array code it
        replaced (bit-identical, tests/test_mixer_floats.py); the exponential of the coming
        hold stays numpy's (``np.exp`` differs from ``math.exp`` in the last bit)."""
        vmax = self.max_volts_v
        demand = [_clip_float(float(v), 0.0, vmax) for v in vss_demand_v]
        if not self.enabled:
            return demand
        p = self.params
        a, b = p.motor_quad_v_s2, p.motor_speed_constant_v_s_per_rad
        if omega_rad_s is not None:
            wmax = p.max_motor_speed_rad_s
            omega = [_clip_float(float(w), 0.0, wmax) for w in omega_rad_s]
            vss = [a * (w * w) + b * w for w in omega]  # steady_voltage_v
        else:
            vss = self._vss_hat.tolist()
            omega = _steady_speeds(vss, a, b)
        tau_m = _time_constants(omega, p)
        tau_c = self.tau_c_s
        volts = [_clip_float(v + (t / tau_c) * (d - v), 0.0, vmax)
                 for v, t, d in zip(vss, tau_m, demand, strict=True)]
        self._advance_floats(dt_s, vss, volts, tau_m)
        return volts

    def observe(self, dt_s: float, volts) -> None:
        """Advance the internal model by voltages sent by someone else (pass-through)."""
        p = self.params
        vss = self._vss_hat.tolist()
        tau_m = _time_constants(
            _steady_speeds(vss, p.motor_quad_v_s2, p.motor_speed_constant_v_s_per_rad), p)
        self._advance_floats(dt_s, vss, [float(v) for v in volts], tau_m)

    def _advance_floats(self, dt_s, vss, volts, tau_m) -> None:
        # the coming hold, exact for a first-order lag: volts + (vss - volts) exp(-dt / tau_m)
        # (the state stays an array: the FNN's compiled step updates it in place)
        # (the division too: numpy's -inf/NaN, with its warning, for a zero time constant)
        decay = np.exp(-max(dt_s, 0.0) / np.array(tau_m)).tolist()
        self._vss_hat = np.array([u + (v - u) * e
                                  for u, v, e in zip(volts, vss, decay, strict=True)])


def _steady_speeds(volts, a: float, b: float) -> list[float]:
    """``VehicleParams.steady_speed_rad_s`` on floats: ``(-b + sqrt(b^2 + 4 a max(v, 0)))
    / (2 a)`` (``np.maximum``'s ``-0.0`` -> ``0.0``)."""
    bb, a4, a2 = b * b, 4 * a, 2 * a
    return [(-b + math.sqrt(bb + a4 * (0.0 if v <= 0.0 else v))) / a2 for v in volts]


def _time_constants(omega, p: VehicleParams) -> list[float]:
    """``motor_time_constant_s`` on floats."""
    ke, a2, gain = p.motor_speed_constant_v_s_per_rad, 2.0 * p.motor_quad_v_s2, p.motor_gain
    return [1.0 / (gain * (ke + a2 * (0.0 if w <= 0.0 else w))) for w in omega]


__all__ = [
    "Mixer",
    "MotorLead",
    "max_collective_thrust_n",
    "max_rotor_thrust_n",
    "motor_time_constant_s",
    "rotor_thrust_from_speed_n",
    "thrust_newtons_from_norm",
    "thrust_norm_from_newtons",
    "yaw_torque_per_thrust_m",
]
