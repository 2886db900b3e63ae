"""Issue 12, the vehicle no frame can break (rows 1, 2, 3, 8): parameter ranges derived from the
model, the state guard, mission item checks and setpoint limits, all through MAVLink frames
packed by pymavlink (``vehicle_client.LockstepGcs``), in lockstep."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from vehicle_client import LockstepGcs, make_vehicle

from fnn.mixer import thrust_norm_from_newtons
from sitl_plant.firmware import ranges
from sitl_plant.full import FullModel
from sitl_plant.params import load_vehicle
from sitl_plant.plant import Plant, make_model

NAN = math.nan
TAKEOFF = ref.MAV_CMD_NAV_TAKEOFF


def airborne():
    v = make_vehicle("full")
    g = LockstepGcs(v)
    g.run(0.2)
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_ACCEPTED
    g.run(5.0)
    assert v.truth().position_ned_m[2] < -2.0
    return v, g


def telemetry_finite(g: LockstepGcs, since: int = 0) -> bool:
    for m in g.received[since:]:
        if m.get_type() in ("ATTITUDE", "LOCAL_POSITION_NED", "HIGHRES_IMU"):
            d = m.to_dict()
            if not all(math.isfinite(x) for x in d.values() if isinstance(x, float)):
                return False
    return True


def texts(g: LockstepGcs, since: int = 0) -> list[str]:
    return [m.text for m in g.of_type("STATUSTEXT", since)]


# ---- row 1 / row 2: parameter ranges ------------------------------------------------------------
@pytest.mark.parametrize("name,value", [("VEH_ROTOR_J", 1e-8), ("VEH_MOT_KQ", 1e-5),
                                        ("VEH_ROTOR_D", 0.01)])
def test_row1_row2_a_parameter_outside_the_models_region_is_refused_in_flight(name, value):
    v, g = airborne()
    old = v.params.get(name)
    mark = len(g.received)
    (pv,) = g.set_param(name, value)
    assert pv.param_value == pytest.approx(old)  # PARAM_VALUE with the old value
    assert any(t.startswith(name) for t in texts(g, mark))  # and a STATUSTEXT saying why
    assert v.counters["param_rejected"] == 1
    g.run(3.0)
    assert v.armed and v.counters["state_faults"] == 0 and telemetry_finite(g, mark)
    assert v.truth().position_ned_m[2] < -2.0  # still flying


def _motor_lambda_fd(p, omega):
    """d(Omega_dot)/d(Omega) of the full model's derivative at ``omega`` (finite difference), an
    independent path to the eigenvalue the range is derived from."""
    model = FullModel()
    x = model.initial_state(p, position_ned_m=(0, 0, -10.0), motor_speed_rad_s=(omega,) * 4)
    u = np.zeros(4)
    h = 1e-3 * omega
    xp = x.copy()
    xp[13] += h
    d0 = model.derivative(0.0, x, u, p)[13]
    d1 = model.derivative(0.0, xp, u, p)[13]
    return (d1 - d0) / h


def test_row1_the_rotor_inertia_bound_matches_the_models_eigenvalue_and_rk4():
    p = load_vehicle()
    dt = 1e-3
    # the bound: h |lambda(Omega_max)| = 2 -> J_min
    lam_default = -_motor_lambda_fd(p, 0.999 * p.max_motor_speed_rad_s)
    j_min = p.rotor_inertia_kg_m2 * dt * lam_default / ranges.MAX_MOTOR_STIFFNESS
    assert ranges.motor_stiffness(p, dt) == pytest.approx(dt * lam_default, rel=1e-3)
    inside, outside = p.replace(rotor_inertia_kg_m2=1.02 * j_min), \
        p.replace(rotor_inertia_kg_m2=0.98 * j_min)
    assert ranges.vehicle_problem(inside, dt, 4e-3) is None
    assert "motor time constant" in ranges.vehicle_problem(outside, dt, 4e-3)
    # just inside, the integrated rotor speed settles on the closed-form steady speed of (3-65)
    # at a constant voltage; far outside (RK4's real-axis limit 2.785 passed) it does not
    volts = 10.0
    for params, right in ((inside, True), (p.replace(rotor_inertia_kg_m2=0.3 * j_min), False)):
        model = make_model("full")
        plant = Plant(model, params, model.initial_state(params, position_ned_m=(0, 0, -50.0)),
                      dt_s=dt)
        with np.errstate(all="ignore"):
            plant.step(np.full(4, volts), np.zeros(3), 500)
        omega_ss = float(params.steady_speed_rad_s(volts))
        err = np.abs(plant.x[13:] - omega_ss) / omega_ss
        assert bool(np.all(np.isfinite(err)) and np.all(err < 0.01)) is right, err


def test_row1_a_value_just_inside_is_taken_and_flies_finite():
    v, g = airborne()
    p = v.vehicle_params
    j_min = p.rotor_inertia_kg_m2 * ranges.motor_stiffness(p, v.physics_dt_s) / \
        ranges.MAX_MOTOR_STIFFNESS
    (pv,) = g.set_param("VEH_ROTOR_J", 1.05 * j_min)
    assert pv.param_value == pytest.approx(1.05 * j_min, rel=1e-6)
    mark = len(g.received)
    g.run(3.0)
    assert v.counters["state_faults"] == 0 and telemetry_finite(g, mark)
    assert v.truth().position_ned_m[2] < -2.0


def test_row1_every_parameter_range_end_is_refused_just_outside():
    v = make_vehicle()
    g = LockstepGcs(v)
    for spec in v.params.specs:
        span = spec.max_value - spec.min_value
        for bad in (spec.max_value + 0.01 * span + 1e-9, spec.min_value - 0.01 * span - 1e-9):
            (pv,) = g.set_param(spec.name, bad)
            assert pv.param_value == pytest.approx(v.params.get(spec.name)), spec.name
            assert v.params.get(spec.name) == pytest.approx(spec.default), spec.name


# ---- row 2: the state guard -------------------------------------------------------------------
def test_row2_a_non_finite_state_faults_cuts_the_motors_and_resets_to_rest():
    v, g = airborne()
    v.plant.x[3:6] = NAN  # what an integrator blow-up leaves behind
    mark = len(g.received)
    g.run(1.5)
    assert v.counters["state_faults"] == 1
    assert not v.armed and np.all(v.volts == 0.0)
    assert np.all(np.isfinite(v.plant.x))
    assert v.truth().position_ned_m[2] == pytest.approx(v.vehicle_params.ground_down_m)
    assert any(t.startswith("State fault") for t in texts(g, mark))
    sys_status = g.of_type("SYS_STATUS", mark)[-1]
    assert not sys_status.onboard_control_sensors_health & ref.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert sys_status.onboard_control_sensors_present & ref.MAV_SYS_STATUS_SENSOR_3D_GYRO
    assert telemetry_finite(g, mark)
    assert g.ping(7)  # still answering
    # it flies again after re-arming
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_ACCEPTED
    g.run(5.0)
    assert v.truth().position_ned_m[2] < -2.0 and telemetry_finite(g, mark)


# ---- row 3: mission items -----------------------------------------------------------------------
def _upload(g, items):
    mark = len(g.received)
    g.send(g.mav.mission_count_encode(1, 1, len(items), 0))
    for seq, (frame, cmd, x, y, z) in enumerate(items):
        g.send(g.mav.mission_item_int_encode(1, 1, seq, frame, cmd, 0, 1, 0, 0, 0, 0, x, y, z, 0))
        acks = g.of_type("MISSION_ACK", mark)
        if acks:
            return acks[-1].type
    return None


LOCAL = ref.MAV_FRAME_LOCAL_NED
REL = ref.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
WP = ref.MAV_CMD_NAV_WAYPOINT
GOOD = [(LOCAL, WP, 20_000, 0, -3.0), (LOCAL, WP, 0, 0, -3.0)]


@pytest.mark.parametrize("item,result", [
    ((LOCAL, WP, 0, 0, NAN), ref.MAV_MISSION_INVALID_PARAM7),
    ((LOCAL, WP, 0, 0, math.inf), ref.MAV_MISSION_INVALID_PARAM7),
    ((LOCAL, WP, 0, 0, 5.0), ref.MAV_MISSION_INVALID_PARAM7),  # under the ground
    ((LOCAL, WP, 0, 0, -600.0), ref.MAV_MISSION_INVALID_PARAM7),  # above the volume
    ((LOCAL, WP, 2**31 - 1, 0, -3.0), ref.MAV_MISSION_INVALID_PARAM5_X),  # 214 km
    ((REL, WP, 2_147_000_000, 85_455_940, 3.0), ref.MAV_MISSION_INVALID_PARAM5_X),  # 214.7 deg
    ((REL, WP, 473_977_420, 1_800_000_001, 3.0), ref.MAV_MISSION_INVALID_PARAM6_Y),
    ((ref.MAV_FRAME_BODY_FRD, WP, 0, 0, -3.0), ref.MAV_MISSION_UNSUPPORTED_FRAME),
    ((LOCAL, ref.MAV_CMD_DO_SET_SERVO, 0, 0, -3.0), ref.MAV_MISSION_UNSUPPORTED),
])
def test_row3_a_bad_mission_item_is_refused_and_the_earlier_mission_stays(item, result):
    v = make_vehicle()
    g = LockstepGcs(v)
    assert _upload(g, GOOD) == ref.MAV_MISSION_ACCEPTED
    before = [dict(i) for i in v.mission]
    assert _upload(g, [GOOD[0], item]) == result
    assert v.mission == before
    assert v.counters["mission_items_refused"] == 1
    # and the mission flies
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(ref.MAV_CMD_MISSION_START) == ref.MAV_RESULT_ACCEPTED
    mark = len(g.received)
    g.run(10.0)
    assert {m.seq for m in g.of_type("MISSION_ITEM_REACHED", mark)} == {0, 1}


def test_row3_items_inside_the_configured_volume_are_accepted_and_the_volume_is_a_parameter():
    v = make_vehicle()
    g = LockstepGcs(v)
    far = [(LOCAL, WP, 9_000_000, 0, -3.0)]  # 900 m
    assert _upload(g, far) == ref.MAV_MISSION_ACCEPTED
    g.set_param("GF_MAX_HOR_DIST", 500.0)
    assert _upload(g, far) == ref.MAV_MISSION_INVALID_PARAM5_X


# ---- row 8: setpoint limits ---------------------------------------------------------------------
def _offboard(v, g):
    g.send(g.mav.set_attitude_target_encode(0, 1, 1, 0b0000_0111, [1, 0, 0, 0], 0, 0, 0, 0.5))
    assert g.set_mode(6) == ref.MAV_RESULT_ACCEPTED


@pytest.mark.parametrize("mask,q", [(0b1000_0000, [1, 0, 0, 0]),  # rate only
                                    (0, [1, 0, 0, 0])])  # level attitude + rates
def test_row8_huge_body_rates_are_clipped_and_the_vehicle_does_not_flip(mask, q):
    v, g = airborne()
    hover = thrust_norm_from_newtons(v.vehicle_params.weight_n, v.vehicle_params)
    _offboard(v, g)
    worst_tilt = 0.0
    fastest_down = 0.0

    def send(t):
        nonlocal worst_tilt, fastest_down
        g.send(g.mav.set_attitude_target_encode(0, 1, 1, mask, q, 3.4e38, 3.4e38, 0.0, hover))
        st = v.offboard.setpoint
        assert np.all(np.abs(st.body_rates_frd_rad_s) <= math.radians(220.0) + 1e-9)
        r, p, _ = v.truth().euler_rad
        worst_tilt = max(worst_tilt, math.degrees(math.acos(math.cos(r) * math.cos(p))))
        fastest_down = max(fastest_down, float(v.truth().velocity_ned_mps[2]))

    g.run(3.0, step_s=0.02, each=send)
    assert v.counters["clamped_setpoint"] > 0
    assert worst_tilt < 80.0, worst_tilt  # no flip (the tilt limit is 45 deg)
    assert fastest_down < 6.0, fastest_down  # (unclipped: 17 m/s into the ground)
    assert v.counters["state_faults"] == 0


def test_row8_attitude_speed_and_thrust_setpoints_are_clipped_to_the_limits():
    v, g = airborne()
    tilt = math.radians(80.0)
    g.send(g.mav.set_attitude_target_encode(0, 1, 1, 0b111, [math.cos(tilt / 2),
                                                             math.sin(tilt / 2), 0, 0],
                                            0, 0, 0, 0.5))
    qs = v.offboard.setpoint.quaternion
    assert math.degrees(math.acos(1 - 2 * (qs[1] ** 2 + qs[2] ** 2))) == pytest.approx(45.0)
    g.set_param("MPC_THR_MAX", 0.6)
    g.send(g.mav.set_attitude_target_encode(0, 1, 1, 0b111, [1, 0, 0, 0], 0, 0, 0, 0.9))
    assert v.offboard.setpoint.thrust_norm == pytest.approx(0.6)
    g.send(g.mav.set_position_target_local_ned_encode(
        0, 1, 1, LOCAL, 0b0000_1111_1100_0111, 0, 0, 0, 30.0, 40.0, -20.0, 0, 0, 0, 0, 0))
    vel = v.offboard.setpoint.velocity_ned_mps
    assert math.hypot(vel[0], vel[1]) == pytest.approx(12.0) and vel[2] == pytest.approx(-3.0)
    assert vel[0] / vel[1] == pytest.approx(30.0 / 40.0)


# ---- row 16: two ground stations --------------------------------------------------------------
def test_row16_a_second_ground_station_is_denied_while_the_first_controls_the_vehicle():
    v, a = airborne()  # system 255 armed it
    b = LockstepGcs(v, sysid=42)
    mark = len(b.received)
    assert b.command(ref.MAV_CMD_NAV_LAND) == ref.MAV_RESULT_DENIED
    assert b.command(ref.MAV_CMD_COMPONENT_ARM_DISARM, 0, 21196) == ref.MAV_RESULT_DENIED
    assert "vehicle 1 is controlled by system 255" in texts(b, mark)
    assert v.armed and v.mode.name == "AUTO_LOITER"
    before = v.offboard.setpoint
    b.position_setpoint(50.0, 0.0, -3.0)
    assert v.offboard.setpoint is before and v.counters["foreign_control"] == 3
    # read-only requests are still answered
    assert b.command(ref.MAV_CMD_REQUEST_MESSAGE, ref.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == \
        ref.MAV_RESULT_ACCEPTED
    # the controller keeps full control; after it lands and disarms, the other may arm
    assert a.command(ref.MAV_CMD_NAV_LAND) == ref.MAV_RESULT_ACCEPTED
    a.run(8.0)
    assert not v.armed
    assert b.arm() == ref.MAV_RESULT_ACCEPTED
    assert a.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_DENIED
