"""The mixer's and the motor lead's per-step arithmetic on Python floats (``fnn.mixer``) against
the numpy array code it replaced, kept here as the reference: bit for bit over many random
inputs, saturated, zero (signed) and non-finite ones included (the behaviour pin,
tests/test_behaviour_pin.py, depends on it; tests/test_pid_floats.py does the same for the
PID's stages)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from core.vehicle import load_vehicle
from fnn.mixer import Mixer, MotorLead, motor_time_constant_s
from fnn.pid import PidController, load_pid_config


# ---- the reference: the array code of fnn.mixer before it moved to floats ----------------------
def _clip(a, lo, hi):
    return np.minimum(np.maximum(a, lo), hi)


_ROLL = np.array([0.0, 1.0, 0.0, -1.0])
_PITCH = np.array([1.0, 0.0, -1.0, 0.0])
_YAW = np.array([1.0, -1.0, 1.0, -1.0])


def allocate_ref(mixer: Mixer, thrust_n, torque):
    tx, ty, tz = (float(v) for v in torque)
    two_l = 2.0 * mixer.params.arm_length_m
    yaw_gain = 4.0 * mixer.yaw_sign * mixer.yaw_coefficient_m
    with np.errstate(invalid="ignore"):  # the random torques include infinities on purpose
        rp = _ROLL * (tx / two_l) + _PITCH * (ty / two_l)
        return thrust_n / 4.0 + rp + _YAW * (tz / yaw_gain)


def rotor_thrusts_ref(mixer: Mixer, thrust_n, torque):
    fmax = mixer.max_rotor_thrust_n
    exact = allocate_ref(mixer, thrust_n, torque)
    if exact.min() >= 0.0 and exact.max() <= fmax:
        return exact
    tx, ty, tz = (float(v) for v in torque)
    two_l = 2.0 * mixer.params.arm_length_m
    r, p = tx / two_l, ty / two_l
    rp = [p, r, -p, -r]
    spread = 2.0 * max(abs(r), abs(p))
    if spread > fmax:
        rp = [v * (fmax / spread) for v in rp]
    lo, hi = min(rp), max(rp)
    base = min(max(float(thrust_n) / 4.0, -lo), fmax - hi)
    f = [base + v for v in rp]
    y = tz / (4.0 * mixer.yaw_sign * mixer.yaw_coefficient_m)
    k = 1.0
    if abs(y) > 1e-12:
        for fi, si in zip(f, (1.0, -1.0, 1.0, -1.0), strict=True):
            yi = si * y
            k = min(k, (fmax - fi) / yi if yi > 0 else fi / -yi)
    k = max(k, 0.0)
    return np.array([min(max(fi + k * si * y, 0.0), fmax)
                     for fi, si in zip(f, (1.0, -1.0, 1.0, -1.0), strict=True)])


def thrusts_to_volts_ref(mixer: Mixer, rotor_thrust_n):
    f = _clip(np.asarray(rotor_thrust_n, dtype=float), 0.0, mixer.max_rotor_thrust_n)
    p = mixer.params
    if p.thrust_law == "kf-omega2":
        v = p.steady_voltage_v(np.sqrt(f / p.kf_n_s2))
    else:
        v = np.sqrt(f / p.thrust_per_volt2_n)
    return _clip(v, 0.0, mixer.max_volts_v)


class LeadRef:
    """``MotorLead`` as it was (numpy on 4-vectors)."""

    def __init__(self, lead: MotorLead) -> None:
        self.params, self.tau_c_s = lead.params, lead.tau_c_s
        self.max_volts_v, self.enabled = lead.max_volts_v, lead.enabled
        self._vss_hat = np.zeros(4)

    def reset(self, vss_v=None) -> None:
        self._vss_hat = np.zeros(4) if vss_v is None else np.array(vss_v, dtype=float)

    def command(self, dt_s, vss_demand_v, omega_rad_s=None):
        demand = _clip(np.asarray(vss_demand_v, dtype=float), 0.0, self.max_volts_v)
        if not self.enabled:
            return demand
        p = self.params
        if omega_rad_s is not None:
            omega = _clip(np.asarray(omega_rad_s, dtype=float), 0.0, p.max_motor_speed_rad_s)
            vss = p.steady_voltage_v(omega)
        else:
            vss = self._vss_hat
            omega = p.steady_speed_rad_s(vss)
        tau_m = motor_time_constant_s(omega, p)
        volts = _clip(vss + (tau_m / self.tau_c_s) * (demand - vss), 0.0, self.max_volts_v)
        self._advance(dt_s, vss, volts, tau_m)
        return volts

    def observe(self, dt_s, volts) -> None:
        vss = self._vss_hat
        tau_m = motor_time_constant_s(self.params.steady_speed_rad_s(vss), self.params)
        self._advance(dt_s, vss, np.asarray(volts, dtype=float), tau_m)

    def _advance(self, dt_s, vss, volts, tau_m) -> None:
        self._vss_hat = volts + (vss - volts) * np.exp(-max(dt_s, 0.0) / tau_m)


def saturated_ref(mixer: Mixer, thrust_n, torque):
    """``_InnerCascade``'s flags as they were: the achieved wrench against the demand."""
    torque = np.asarray(torque, dtype=float)
    _, achieved = mixer.wrench(rotor_thrusts_ref(mixer, thrust_n, torque))
    return np.abs(achieved - torque) > 1e-6 * (1.0 + np.abs(torque))


# ---- the comparisons ------------------------------------------------------------------------
BASE = load_vehicle()
PARAMS = {
    "thesis": dataclasses.replace(BASE, has_motor_lag=False, yaw_sign=-1.0),
    "full": dataclasses.replace(BASE, has_motor_lag=True, yaw_sign=1.0),
    "kf-omega2": dataclasses.replace(BASE, has_motor_lag=True, yaw_sign=1.0,
                                     thrust_law="kf-omega2"),
}
N = 4000


def _same(a, b) -> bool:
    """Bit for bit (-0.0 unlike 0.0; NaN equal to NaN of the same bits)."""
    a, b = np.atleast_1d(np.asarray(a, float)), np.atleast_1d(np.asarray(b, float))
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _scalar(rng, scale: float) -> float:
    """Log-uniform magnitude, either sign; sometimes a signed zero, rarely inf or NaN."""
    u = rng.random()
    if u < 0.04:
        return -0.0 if rng.random() < 0.5 else 0.0
    if u < 0.05:
        return float(rng.choice([math.inf, -math.inf, math.nan]))
    return float(rng.choice([-1.0, 1.0]) * 10 ** rng.uniform(-6, math.log10(scale)))


def _thrust(rng, mixer: Mixer) -> float:
    """Mostly around hover (the exact allocation), sometimes beyond the rotors' range."""
    if rng.random() < 0.7:
        return float(rng.uniform(0.2, 1.2) * mixer.params.weight_n)
    return _scalar(rng, 8.0 * mixer.max_rotor_thrust_n)


def _torque(rng, mixer: Mixer) -> np.ndarray:
    scale = mixer.params.arm_length_m * mixer.max_rotor_thrust_n
    return np.array([_scalar(rng, s) for s in (scale, scale, 0.05 * scale)])


@pytest.mark.parametrize("law", sorted(PARAMS))
def test_allocation_and_volts_are_bit_identical(law):
    rng = np.random.default_rng(5)
    mixer = Mixer(PARAMS[law])
    exact_seen = desaturated_seen = 0
    for _ in range(N):
        thrust, torque = _thrust(rng, mixer), _torque(rng, mixer)
        assert _same(mixer.allocate(thrust, torque), allocate_ref(mixer, thrust, torque))
        ref = rotor_thrusts_ref(mixer, thrust, torque)
        assert _same(mixer.rotor_thrusts(thrust, torque), ref)
        f, exact = mixer.rotor_thrusts_floats(thrust, *torque.tolist())
        assert _same(f, ref)
        # an exact allocation saturates nothing (the flags _InnerCascade skips computing)
        if exact:
            assert not saturated_ref(mixer, thrust, torque).any()
        exact_seen += exact
        desaturated_seen += not exact
        assert _same(mixer.thrusts_to_volts(ref), thrusts_to_volts_ref(mixer, ref))
        assert _same(mixer.thrusts_to_volts_floats(f), thrusts_to_volts_ref(mixer, ref))
        # thrusts outside [0, F_max] and non-finite ones through the volts' clip
        raw = np.array([_scalar(rng, 3.0 * mixer.max_rotor_thrust_n) for _ in range(4)])
        assert _same(mixer.thrusts_to_volts(raw), thrusts_to_volts_ref(mixer, raw))
    assert exact_seen > N // 4 and desaturated_seen > N // 10


@pytest.mark.parametrize("law", sorted(PARAMS))
@pytest.mark.parametrize("measured", [False, True])
def test_motor_lead_is_bit_identical(law, measured):
    rng = np.random.default_rng(6 + measured)
    p = PARAMS[law]
    mixer = Mixer(p)
    hover_w = p.hover_speed_rad_s
    for tau_c, enabled in ((0.05, True), (0.02, True), (0.05, False), (0.0, True)):
        lead = MotorLead(p, tau_c, mixer.max_volts_v, enabled=enabled)
        ref = LeadRef(lead)
        for k in range(N // 4):
            if k % 250 == 0:
                seed = None if rng.random() < 0.3 else rng.uniform(0, 1.2, 4) * mixer.max_volts_v
                lead.reset(seed)
                ref.reset(seed)
            dt = float(rng.choice([0.02, 0.004, 0.0, -0.01, rng.uniform(0, 0.1)]))
            demand = rng.uniform(-0.2, 1.3, 4) * mixer.max_volts_v
            if rng.random() < 0.05:
                demand[rng.integers(4)] = rng.choice([-0.0, 0.0, math.nan])
            omega = None
            if measured:
                omega = hover_w * rng.uniform(-0.3, 1.6, 4)
                if rng.random() < 0.05:
                    omega[rng.integers(4)] = rng.choice([-0.0, 0.0, math.nan, math.inf])
            if rng.random() < 0.05:  # a pass-through step the lead only observes
                lead.observe(dt, demand)
                ref.observe(dt, demand)
            else:
                assert _same(lead.command(dt, demand, omega), ref.command(dt, demand, omega))
            assert _same(lead.predicted_vss_v, ref._vss_hat)


@pytest.mark.parametrize("cascade", ["onboard", "offboard_motors"])
def test_inner_cascade_matches_the_array_mixer(cascade):
    """The cascade's mixer step (``_InnerCascade.update``): its volts and saturation flags as
    the array code computed them, over random attitudes, rates and thrusts."""
    rng = np.random.default_rng(7)
    cfg = load_pid_config()
    params = PARAMS["full"]
    inner = PidController(params, config=cfg).inner if cascade == "offboard_motors" else None
    if inner is None:
        from fnn.pid import OnboardPid

        inner = OnboardPid(params, cfg).inner
    ref_lead = LeadRef(inner.lead)
    from core.estimate import StateEstimate

    for k in range(N // 2):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        qd = q + rng.normal(size=4) * 10 ** rng.uniform(-3, 0)
        qd /= np.linalg.norm(qd)
        est = StateEstimate(t_s=0.02 * k, quaternion=q,
                            rates_frd_rad_s=rng.normal(size=3) * 10 ** rng.uniform(-3, 1))
        thrust = _thrust(rng, inner.mixer)
        sat_before = inner._saturated
        # what the stages ahead of the mixer give (their own floats test: test_pid_floats)
        rate_state = (inner.rate.integral_rad_s2.copy(), inner.rate._last_rates,
                      inner.rate._accel_filtered)
        volts = inner.update(0.02, est, qd, thrust)
        inner.rate.integral_rad_s2, inner.rate._last_rates, inner.rate._accel_filtered = \
            rate_state
        rd = inner.attitude.update(est.quaternion, qd)
        torque = inner.rate.update(0.02, est.rates_frd_rad_s, rd, sat_before)
        if k == 0:
            ref_lead.reset()  # as _InnerCascade seeds it with no measured speeds: untouched
        vss = thrusts_to_volts_ref(inner.mixer, rotor_thrusts_ref(inner.mixer, thrust, torque))
        assert _same(volts, ref_lead.command(0.02, vss, None))
        assert tuple(saturated_ref(inner.mixer, thrust, torque).tolist()) == inner._saturated
        assert _same(inner.lead.predicted_vss_v, ref_lead._vss_hat)
