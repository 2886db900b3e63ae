"""The cascaded PID flying the real plant in lockstep: physics at 1 kHz, the controller at its
rate, truth as the estimate; the ground cases through a delay of one control period each way."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np
import pytest
import yaml

from core.estimate import StateEstimate
from core.protocols import Controller, OnboardController
from core.setpoints import AttitudeTarget, MotorTarget, PositionTarget
from core.vehicle import load_vehicle
from fnn.mixer import Mixer
from fnn.pid import (
    DEFAULT_PID_CONFIG,
    LoopMargins,
    OnboardPid,
    PidConfigError,
    PidController,
    PositionLoop,
    _margins,
    load_pid_config,
    loop_margins,
    tilt_rad,
)
from sitl_plant.plant import Plant, make_model

PARAMS = load_vehicle()
CONFIG = load_pid_config()
PHYSICS_HZ = 1000
ONBOARD_HZ = 250  # the slowest rate the vehicle promises
GROUND_HZ = 50
MAX_VOLTS = float(PARAMS.steady_voltage_v(PARAMS.max_motor_speed_rad_s))


def _estimate(t_s, truth) -> StateEstimate:
    return StateEstimate(
        t_s=t_s,
        position_ned_m=truth.position_ned_m,
        velocity_ned_mps=truth.velocity_ned_mps,
        quaternion=truth.quaternion,
        euler_rad=truth.euler_rad,
        rates_frd_rad_s=truth.rates_frd_rad_s,
        motor_speed_rad_s=truth.motor_speed_rad_s,
    )


@dataclass
class Flight:
    t_s: list = field(default_factory=list)
    position_ned_m: list = field(default_factory=list)
    velocity_ned_mps: list = field(default_factory=list)
    tilt_rad: list = field(default_factory=list)
    volts: list = field(default_factory=list)
    speed_demand_mps: list = field(default_factory=list)

    def arrays(self) -> Flight:
        return Flight(*(np.array(v) for v in vars(self).values()))


def _hovering(model_name="full", altitude_m=1.0):
    model = make_model(model_name)
    hover = [PARAMS.hover_speed_rad_s] * 4
    return model.initial_state(PARAMS, position_ned_m=(0, 0, -altitude_m), motor_speed_rad_s=hover)


def fly(target_fn, t_end_s, mode="onboard", model_name="full", x0=None, wind_ned_mps=None):
    """Lockstep loop.  ``mode``: ``onboard`` (OnboardPid at 250 Hz), ``offboard-motors`` (ground
    cascade at 50 Hz through one period of delay down and one up) or ``offboard-attitude``
    (ground position loop at 50 Hz through the same delays, on-board attitude loop at 250 Hz)."""
    model = make_model(model_name)
    x = model.initial_state(PARAMS) if x0 is None else x0
    plant = Plant(model, PARAMS, x, 1.0 / PHYSICS_HZ)
    onboard = OnboardPid.for_model(model, PARAMS, CONFIG)
    ground = None
    if mode != "onboard":
        ground = PidController.for_model(model, PARAMS, mode, CONFIG)
    rate = GROUND_HZ if mode == "offboard-motors" else ONBOARD_HZ
    n_steps = PHYSICS_HZ // rate
    ground_every = rate // GROUND_HZ
    hovering = x0 is not None
    # the link: what was sent one ground period ago arrives now
    down: deque = deque([None])
    up: deque = deque([None])
    volts = np.full(4, PARAMS.hover_voltage_v) if hovering else np.zeros(4)
    attitude = None
    log = Flight()
    k = 0
    while k * n_steps < t_end_s * PHYSICS_HZ - 1e-9:
        t = k * n_steps / PHYSICS_HZ
        estimate = _estimate(t, plant.truth())
        target = target_fn(t)
        if mode == "onboard":
            volts = onboard.update(t, estimate, target)
            demand = onboard.last_velocity_demand
        else:
            if k % ground_every == 0:
                down.append(estimate)
                delayed = down.popleft()
                up.append(None if delayed is None else ground.update(t, delayed, target))
                command = up.popleft()
                if command is not None:
                    if mode == "offboard-motors":
                        volts = command
                    else:
                        attitude = command
            if mode == "offboard-attitude":
                volts = onboard.update(t, estimate, attitude if attitude is not None else target)
            demand = ground.last_velocity_demand
        log.t_s.append(t)
        log.position_ned_m.append(estimate.position_ned_m)
        log.velocity_ned_mps.append(estimate.velocity_ned_mps)
        log.tilt_rad.append(tilt_rad(estimate.quaternion))
        log.volts.append(np.array(volts, dtype=float))
        log.speed_demand_mps.append(float(np.linalg.norm(demand[:2])))
        plant.step(volts, wind_ned_mps, n_steps)
        k += 1
    return log.arrays(), onboard, ground


def hold(position_ned_m):
    target = PositionTarget(position_ned_m=np.array(position_ned_m, dtype=float))
    return lambda t: target


def leg(length_m, speed_mps, t0_s=1.0, accel_mps2=1.5, altitude_m=1.0):
    """The chapter 8 leg: from hover at ``altitude_m``, north at ``speed_mps`` (trapezoidal speed,
    feed-forward velocity), then hold at the end.  Returns (target_fn, end time)."""
    ta = speed_mps / accel_mps2
    da = 0.5 * accel_mps2 * ta * ta
    tc = (length_m - 2 * da) / speed_mps
    total = 2 * ta + tc

    def target(t):
        u = t - t0_s
        if u <= 0:
            s, v = 0.0, 0.0
        elif u < ta:
            s, v = 0.5 * accel_mps2 * u * u, accel_mps2 * u
        elif u < ta + tc:
            s, v = da + speed_mps * (u - ta), speed_mps
        elif u < total:
            r = total - u
            s, v = length_m - 0.5 * accel_mps2 * r * r, accel_mps2 * r
        else:
            s, v = length_m, 0.0
        return PositionTarget(position_ned_m=np.array([s, 0.0, -altitude_m]),
                              velocity_ned_mps=np.array([v, 0.0, 0.0]))

    return target, t0_s + total


# ---- interfaces and configuration ---------------------------------------------------------------
def test_that_both_pids_implement_their_protocols():
    assert isinstance(OnboardPid(PARAMS, CONFIG), OnboardController)
    for mode in ("offboard-motors", "offboard-attitude"):
        assert isinstance(PidController(PARAMS, mode, CONFIG), Controller)
    with pytest.raises(PidConfigError, match="mode"):
        PidController(PARAMS, "rate", CONFIG)


def _bad_config(tmp_path, edit):
    data = yaml.safe_load(DEFAULT_PID_CONFIG.read_text())
    edit(data)
    path = tmp_path / "pid.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize(
    "edit, field_name",
    [
        (lambda d: d["onboard"]["rate"].pop("kp_roll_pitch_1_s"), "onboard.rate.kp_roll_pitch_1_s"),
        (lambda d: d["offboard_motors"]["velocity"].update(kp_vertical_1_s="fast"),
         "offboard_motors.velocity.kp_vertical_1_s"),
        (lambda d: d["onboard"]["position"].update(kp_horizontal_1_s=-1.0),
         "onboard.position.kp_horizontal_1_s"),
        (lambda d: d["onboard"]["attitude"].update(kp_rol_1_s=1.0), "onboard.attitude.kp_rol_1_s"),
        (lambda d: d["onboard"]["motor"].update(lag_compensation="yes"),
         "onboard.motor.lag_compensation"),
        (lambda d: d["offboard_motors"].pop("rate"), "offboard_motors.rate"),
        (lambda d: d["onboard"].update(rate_hz=0), "onboard.rate_hz"),
    ],
)
def test_that_a_bad_gains_file_raises_an_error_naming_the_field(tmp_path, edit, field_name):
    with pytest.raises(PidConfigError) as info:
        load_pid_config(_bad_config(tmp_path, edit))
    assert info.value.field == field_name
    assert field_name in str(info.value)


def test_that_a_missing_or_broken_file_is_a_config_error(tmp_path):
    with pytest.raises(PidConfigError, match="not found"):
        load_pid_config(tmp_path / "nope.yaml")
    broken = tmp_path / "broken.yaml"
    broken.write_text("onboard: [1, 2\n")
    with pytest.raises(PidConfigError, match="YAML"):
        load_pid_config(broken)


# ---- linear design ------------------------------------------------------------------------------
def test_that_margins_match_the_closed_form_of_an_integrator_with_delay():
    # L = k e^{-s tau} / s: crossover k, PM = 90 deg - k tau, GM at w = pi / (2 tau)
    k, tau = 5.0, 0.04
    w = np.logspace(-2, 3, 200000)
    m = _margins(k * np.exp(-1j * w * tau) / (1j * w), w)
    assert m.crossover_rad_s == pytest.approx(k, rel=1e-4)
    assert m.phase_margin_deg == pytest.approx(90 - math.degrees(k * tau), abs=0.01)
    assert m.gain_margin_db == pytest.approx(-20 * math.log10(k / (math.pi / (2 * tau))), abs=0.01)
    assert m.delay_margin_s == pytest.approx((math.pi / 2 - k * tau) / k, rel=1e-3)


@pytest.mark.parametrize(
    "case", ["onboard", "offboard-motors", "offboard-attitude"]
)
def test_that_every_loop_has_good_margins_with_the_link_delay(case):
    if case == "onboard":
        margins = loop_margins(CONFIG.onboard, PARAMS)
    elif case == "offboard-motors":
        margins = loop_margins(CONFIG.offboard_motors, PARAMS, delay_s=0.040)
    else:
        margins = loop_margins(CONFIG.offboard_attitude, PARAMS, delay_s=0.040,
                               inner=CONFIG.onboard)
    for name, m in margins.items():
        assert isinstance(m, LoopMargins)
        assert m.phase_margin_deg >= 45.0, name
        assert m.gain_margin_db >= 6.0, name
    if case == "offboard-motors":
        # FIELD_NOTES: an attitude loop across the link must stay slow
        assert margins["attitude_roll_pitch"].crossover_rad_s <= 10.0
        assert margins["rate_roll_pitch"].delay_margin_s >= 2 * 0.050


# ---- closed loop on the plant -------------------------------------------------------------------
@pytest.mark.parametrize("mode", ["onboard", "offboard-motors"])
def test_that_it_takes_off_to_1_m_and_holds_within_2_cm(mode):
    log, _, _ = fly(hold([0.0, 0.0, -1.0]), 12.0, mode)
    late = log.t_s >= 8.0
    assert log.position_ned_m[:, 2].min() < -0.5  # it left the ground
    assert np.abs(log.position_ned_m[late, 2] + 1.0).max() < 0.02
    assert np.abs(log.position_ned_m[late, :2]).max() < 0.02
    assert log.volts.max() <= MAX_VOLTS + 1e-9


def test_that_it_takes_off_on_the_thesis_model_too():
    log, _, _ = fly(hold([0.0, 0.0, -1.0]), 8.0, "onboard", model_name="thesis")
    late = log.t_s >= 5.0
    assert np.abs(log.position_ned_m[late, 2] + 1.0).max() < 0.02


@pytest.mark.parametrize("mode", ["onboard", "offboard-motors", "offboard-attitude"])
def test_that_a_5_m_step_north_settles_with_less_than_10_percent_overshoot(mode):
    def target(t):
        return PositionTarget(position_ned_m=np.array([5.0 if t >= 0.5 else 0.0, 0.0, -1.0]))

    log, _, _ = fly(target, 14.0, mode, x0=_hovering())
    north = log.position_ned_m[:, 0]
    assert north.max() < 5.5
    assert abs(north[-1] - 5.0) < 0.05
    assert np.abs(log.position_ned_m[:, 1]).max() < 0.01


@pytest.mark.parametrize("mode", ["onboard", "offboard-attitude"])
def test_that_it_tracks_the_3_5_mps_leg_within_5_cm(mode):
    target, t_end = leg(30.0, 3.5)
    log, _, _ = fly(target, t_end + 2.0, mode, x0=_hovering())
    on_leg = (log.t_s > 1.0) & (log.t_s < t_end)
    cross_track = np.abs(log.position_ned_m[on_leg, 1]).max()
    altitude_error = np.abs(log.position_ned_m[on_leg, 2] + 1.0).max()
    assert cross_track < 0.05
    assert altitude_error < 0.05
    # the cruise, once the along-track lag of the speed-up (no acceleration feed-forward)
    # has been caught up
    cruise = (log.t_s > 6.5) & (log.t_s < t_end - 3.0)
    assert np.abs(log.velocity_ned_mps[cruise, 0] - 3.5).max() < 0.1
    assert log.position_ned_m[-1, 0] == pytest.approx(30.0, abs=0.1)


@pytest.mark.parametrize("mode", ["onboard", "offboard-attitude"])
def test_that_a_1_5_mps_crosswind_pushes_the_leg_less_than_the_seeds_0_2_m(mode):
    target, t_end = leg(30.0, 3.5)
    log, _, _ = fly(target, t_end, mode, x0=_hovering(), wind_ned_mps=np.array([0.0, 1.5, 0.0]))
    on_leg = log.t_s > 1.0
    cross_track = np.abs(log.position_ned_m[on_leg, 1]).max()
    # the seed's chapter 8: 0.2 m deviation in a constant 1.5 m/s crosswind
    assert cross_track < 0.2
    assert np.abs(log.position_ned_m[on_leg, 2] + 1.0).max() < 0.05


def test_that_saturations_hold_and_the_integrators_stay_bounded_when_flying_flat_out():
    """A target 1 km north: speed demand capped at 18 m/s, tilt at 28 deg; at 28 deg the body
    drag (3-38) balances the tilt at v = sqrt(2 m g tan 28 / (rho C_D A)), below 18 m/s, so the
    velocity loop stays saturated for the whole run."""
    log, onboard, _ = fly(hold([1000.0, 0.0, -1.0]), 16.0, "onboard", x0=_hovering())
    assert log.speed_demand_mps.max() <= 18.0 + 1e-9
    assert np.degrees(log.tilt_rad.max()) < 28.0 + 1.5
    assert log.volts.max() <= MAX_VOLTS + 1e-9
    assert np.all(PARAMS.steady_speed_rad_s(log.volts) <= PARAMS.max_motor_speed_rad_s + 1e-6)
    p = PARAMS
    v_cap = math.sqrt(
        2 * p.weight_n * math.tan(math.radians(28.0))
        / (p.air_density_kg_m3 * p.drag_area_horizontal_m2)
    )
    assert v_cap < 18.0
    assert log.velocity_ned_mps[-1, 0] == pytest.approx(v_cap, rel=0.05)
    # conditional integration: saturated for ~14 s, the horizontal integrator did not wind up
    g = CONFIG.onboard.velocity
    assert np.linalg.norm(onboard.velocity.integral_mps2[:2]) < 0.1 * g.max_integral_horizontal_mps2
    assert np.all(np.abs(onboard.inner.rate.integral_rad_s2)
                  <= CONFIG.onboard.rate.max_integral_rad_s2 + 1e-12)


def test_that_a_target_underground_does_not_wind_up_the_climb():
    """Sitting on the ground with a target below it, thrust saturated at its minimum: the
    vertical integrator stays where it was; asked for 1 m afterwards it climbs cleanly."""

    def target(t):
        return PositionTarget(position_ned_m=np.array([0.0, 0.0, 0.5 if t < 4.0 else -1.0]))

    log, onboard, _ = fly(target, 4.0, "onboard")
    assert np.abs(log.position_ned_m[:, 2]).max() < 1e-6  # stayed on the ground
    limit = CONFIG.onboard.velocity.max_integral_vertical_mps2
    assert abs(onboard.velocity.integral_mps2[2]) < 0.01 * limit
    log, _, _ = fly(target, 11.0, "onboard")
    after = log.t_s >= 4.0
    assert log.position_ned_m[after, 2].min() > -1.15
    assert abs(log.position_ned_m[-1, 2] + 1.0) < 0.03


def test_that_attitude_and_motor_targets_are_tracked_on_board():
    model = make_model("full")
    pid = OnboardPid.for_model(model, PARAMS, CONFIG)
    plant = Plant(model, PARAMS, _hovering(), 1.0 / PHYSICS_HZ)
    roll = math.radians(10.0)
    q = np.array([math.cos(roll / 2), math.sin(roll / 2), 0.0, 0.0])
    hover_norm = PARAMS.weight_n / Mixer(PARAMS).max_rotor_thrust_n / 4
    target = AttitudeTarget(quaternion=q, thrust_norm=hover_norm / math.cos(roll))
    n = PHYSICS_HZ // ONBOARD_HZ
    for k in range(ONBOARD_HZ):  # 1 s
        plant.step(pid.update(k / ONBOARD_HZ, _estimate(k / ONBOARD_HZ, plant.truth()), target),
                   None, n)
    assert math.degrees(plant.truth().euler_rad[0]) == pytest.approx(10.0, abs=0.3)
    volts = pid.update(1.0, _estimate(1.0, plant.truth()), MotorTarget(np.array([1, 2, 3, 20.0])))
    np.testing.assert_allclose(volts, [1, 2, 3, MAX_VOLTS])


def test_that_a_velocity_only_target_is_capped_at_18_mps_and_the_climb_limits():
    loop = PositionLoop(CONFIG.onboard.position)
    demand = loop.update(np.zeros(3), PositionTarget(velocity_ned_mps=np.array([30.0, 40.0, -9.0])))
    np.testing.assert_allclose(demand[:2], [18.0 * 0.6, 18.0 * 0.8])
    assert demand[2] == -CONFIG.onboard.position.max_climb_mps
