"""Flight metrics on hand-built logs whose answers are known in closed form."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gcs.ground.mission import load_mission_text
from gcs.records.metrics import (
    FlightLog,
    FlightMetrics,
    Phase,
    compute_metrics,
    ground_contact_speed_mps,
    phases_from,
    tilt_rad,
)

DT = 0.02
# 20 m north at 2 m/s from the hover point (0, 0, -1); tolerance 0.25 m, hold 1 s
MISSION = load_mission_text(textwrap.dedent("""\
    name: metrics-test
    duration_s: 30
    takeoff_alt_m: 1.0
    hover_settle_s: 1.0
    waypoints:
      - {ned_m: [20, 0, -1.0], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 1.0}
    """))
T0 = 3.0            # first leg starts here
LEG_S = 10.0        # 20 m at 2 m/s
GOAL = np.array([20.0, 0.0, -1.0])


def make_log(t_end=T0 + LEG_S + 3.0, east=None, down=None, north=None, speed=None,
             euler=None, impact=0.0):
    """A nominal flight; callables of t (seconds from first-leg start) perturb it."""
    t = np.round(np.arange(0.0, t_end + DT / 2, DT), 10)
    tl = t - T0
    n = len(t)
    north_m = np.clip(2.0 * tl, 0.0, 20.0) if north is None else north(tl)
    pos = np.column_stack([north_m, np.zeros(n), np.full(n, -1.0)])
    if east is not None:
        pos[:, 1] += np.where(tl >= 0, east(tl), 0.0)
    if down is not None:
        pos[:, 2] += np.where(tl >= 0, down(tl), 0.0)
    vel = np.zeros((n, 3))
    vel[:, 0] = np.where((tl >= 0) & (tl < LEG_S), 2.0, 0.0) if speed is None else speed(tl)
    phase = np.where(tl < 0, int(Phase.HOVER_SETTLE),
                     np.where(north_m < 20.0 - 1e-9, int(Phase.LEG), int(Phase.HOLD)))
    leg = np.where(tl >= 0, 0, -1)
    e = np.zeros((n, 3)) if euler is None else euler(tl)
    return FlightLog(t, pos, vel, e, phase, leg, T0, impact)


def test_a_perfect_flight_completes_on_time():
    m = compute_metrics(make_log(), MISSION)
    assert m.completed and not m.crashed
    # first tick with 20 - 2 t <= 0.25: t >= 9.875 -> 9.88 on the 50 Hz grid
    assert m.arrival_time_s == pytest.approx(9.88, abs=1e-9)
    assert m.arrival_error_m == pytest.approx(0.0, abs=1e-12)
    assert m.cross_track_rms_m == pytest.approx(0.0, abs=1e-12)
    assert m.altitude_rms_m == pytest.approx(0.0, abs=1e-12)
    assert m.speed_rms_error_mps == pytest.approx(0.0, abs=1e-12)
    assert m.max_tilt_deg == 0.0


def test_a_constant_east_offset_is_the_cross_track_error():
    m = compute_metrics(make_log(east=lambda t: np.full_like(t, 0.1)), MISSION)
    assert m.cross_track_rms_m == pytest.approx(0.1, rel=1e-9)
    assert m.cross_track_max_m == pytest.approx(0.1, rel=1e-9)
    # the 0.1 m offset is still there at the end of the hold (3-D distance)
    assert m.arrival_error_m == pytest.approx(0.1, rel=1e-9)
    assert m.completed


def test_a_sinusoidal_weave_has_rms_a_over_root_2():
    A, period = 0.2, 9.88 / 4          # four whole periods between first-leg start and arrival
    m = compute_metrics(make_log(east=lambda t: A * np.sin(2 * np.pi * t / period)), MISSION)
    assert m.cross_track_rms_m == pytest.approx(A / math.sqrt(2), rel=5e-3)
    assert m.cross_track_max_m == pytest.approx(A, rel=1e-3)


def test_an_altitude_sinusoid_is_measured_against_the_legs_altitude():
    A, period = 0.05, 9.88 / 2
    m = compute_metrics(make_log(down=lambda t: A * np.sin(2 * np.pi * t / period)), MISSION)
    assert m.altitude_rms_m == pytest.approx(A / math.sqrt(2), rel=5e-3)
    assert m.altitude_max_dev_m == pytest.approx(A, rel=1e-3)
    assert m.cross_track_rms_m == pytest.approx(0.0, abs=1e-12)


def test_the_speed_error_counts_only_the_cruise():
    # 0.3 m/s too fast in the cruise window (2 s after the start to 5 m before the end,
    # i.e. t in [2, 7.5] s), wildly off outside it: only the 0.3 counts.
    def speed(t):
        cruise = (t >= 2.0) & (t <= 7.5)
        return np.where(cruise, 2.3, np.where(t >= 0, 9.0, 0.0))
    m = compute_metrics(make_log(speed=speed), MISSION)
    assert m.speed_rms_error_mps == pytest.approx(0.3, rel=1e-9)
    assert m.cruise_speed_mean_mps == pytest.approx(2.3, rel=1e-9)


def test_a_hard_landing_is_a_crash_and_a_soft_one_is_not():
    assert compute_metrics(make_log(impact=3.0), MISSION).crashed
    assert not compute_metrics(make_log(impact=0.5), MISSION).crashed


def test_flipping_over_is_a_crash():
    def euler(t):
        e = np.zeros((len(t), 3))
        e[t > 5.0, 0] = math.radians(120)
        return e
    m = compute_metrics(make_log(euler=euler), MISSION)
    assert m.crashed and m.max_tilt_deg == pytest.approx(120.0)


def test_a_flight_that_never_arrives():
    log = make_log(north=lambda t: np.clip(2.0 * t, 0.0, 18.0))   # stops 2 m short
    m = compute_metrics(log, MISSION)
    assert not m.completed
    assert m.arrival_time_s is None
    assert m.arrival_error_m == pytest.approx(2.0)
    # the tracking span runs to the log's end and the track was perfect
    assert m.cross_track_max_m == pytest.approx(0.0, abs=1e-12)


def test_arriving_but_not_holding_is_not_completed():
    # reaches the waypoint at 9.88 s but drifts 1 m past it 0.5 s later
    def north(t):
        return np.where(t < 10.4, np.clip(2.0 * t, 0.0, 20.0), 21.0)
    m = compute_metrics(make_log(north=north), MISSION)
    assert m.arrival_time_s == pytest.approx(9.88)
    assert not m.completed
    assert m.arrival_error_m == pytest.approx(1.0)     # at arrival + hold_s


def test_an_overshoot_then_a_hold_completes_with_the_first_arrival():
    # passes through the tolerance sphere at 9.88 s, overshoots to 21 m, returns at 12 s
    def north(t):
        return np.where(t < 10.5, 2.0 * np.clip(t, 0, None),
                        np.where(t < 12.0, 21.0, 20.05))
    m = compute_metrics(make_log(north=north, t_end=T0 + 14.0), MISSION)
    assert m.arrival_time_s == pytest.approx(9.88)
    assert m.completed
    assert m.arrival_error_m == pytest.approx(0.05)


def test_a_flight_that_never_leaves_the_hover():
    log = make_log(north=lambda t: np.zeros_like(t))
    log = FlightLog(log.t_s, log.truth_position_ned_m, log.truth_velocity_ned_mps,
                    log.truth_euler_rad, np.full(len(log), int(Phase.HOVER_SETTLE)),
                    np.full(len(log), -1), math.nan, 0.0)
    m = compute_metrics(log, MISSION)
    assert not m.completed and m.arrival_time_s is None
    assert m.cross_track_rms_m is None and m.speed_rms_error_mps is None
    assert m.arrival_error_m == pytest.approx(20.0)


def test_tilt_matches_the_rotation_matrix():
    rng = np.random.default_rng(3)
    e = rng.uniform([-1.5, -1.5, -3], [1.5, 1.5, 3], size=(50, 3))
    R = Rotation.from_euler("ZYX", e[:, ::-1]).as_matrix()   # yaw, pitch, roll
    expected = np.arccos(R[:, 2, 2])       # body z against the world's vertical
    assert np.allclose(tilt_rad(e), expected, atol=1e-12)


def test_ground_contact_speed_reads_the_touchdown():
    t = np.arange(0, 2, DT)
    down = np.minimum(-1.0 + 1.5 * t, 0.0)        # falls at 1.5 m/s and hits at 0.667 s
    vel = np.column_stack([0 * t, 0 * t, np.where(down < 0, 1.5, 0.0)])
    pos = np.column_stack([0 * t, 0 * t, down])
    assert ground_contact_speed_mps(pos, vel) == pytest.approx(1.5)
    assert ground_contact_speed_mps(pos[:10], vel[:10]) == 0.0   # still in the air


def test_phases_parse_from_names_and_numbers():
    assert list(phases_from(["LEG", "hold", 0, "7", Phase.LAND])) == [4, 5, 0, 7, 6]
    with pytest.raises(KeyError):
        phases_from(["CRUISE"])


def test_metrics_round_trip_through_a_dict():
    m = compute_metrics(make_log(), MISSION)
    assert FlightMetrics.from_dict(m.to_dict()) == m


def test_a_log_with_mismatched_shapes_is_refused():
    log = make_log()
    with pytest.raises(ValueError, match="truth_euler_rad"):
        FlightLog(log.t_s, log.truth_position_ned_m, log.truth_velocity_ned_mps,
                  log.truth_euler_rad[:-1], log.phase, log.leg_index, T0, 0.0)


def test_string_phases_give_the_same_metrics():
    log = make_log(east=lambda t: np.full_like(t, 0.1))
    named = FlightLog(log.t_s, log.truth_position_ned_m, log.truth_velocity_ned_mps,
                      log.truth_euler_rad, np.array([Phase(p).name for p in log.phase]),
                      log.leg_index, log.first_leg_start_s, 0.0)
    assert compute_metrics(named, MISSION) == compute_metrics(log, MISSION)


OUT_AND_BACK = load_mission_text(textwrap.dedent("""\
    name: out-and-back
    duration_s: 40
    takeoff_alt_m: 1.0
    hover_settle_s: 1.0
    waypoints:
      - {ned_m: [10, 0, -1.0], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 0}
      - {ned_m: [10, 10, -1.0], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 0}
      - {ned_m: [0, 0, -1.0], speed_mps: 2.0, tolerance_m: 0.25, hold_s: 1}
    """))


def test_a_multi_leg_flight_is_measured_leg_by_leg():
    # north 10 m, east 10 m, back diagonally to the start (14.14 m), 2 m/s, 0.1 m to the left
    # of each leg (west, north, then south-west of the diagonal's direction).
    legs = OUT_AND_BACK.legs()
    t = np.round(np.arange(0.0, 20.0, DT), 10)
    pos, leg_idx = [], []
    for ti in t:
        s, k = 2.0 * ti, 0
        while k < 2 and s > legs[k].length_m:
            s -= legs[k].length_m
            k += 1
        a, b, _ = legs[k]
        d = (b - a) / legs[k].length_m
        s = min(s, legs[k].length_m)
        left = np.array([-d[1], d[0], 0.0])        # 90 deg to the left, horizontal
        pos.append(a + s * d + 0.1 * left)
        leg_idx.append(k)
    pos = np.array(pos)
    n = len(t)
    log = FlightLog(t, pos, np.zeros((n, 3)), np.zeros((n, 3)), np.full(n, int(Phase.LEG)),
                    np.array(leg_idx), 0.0, 0.0)
    m = compute_metrics(log, OUT_AND_BACK)
    # the last waypoint is the start: arrival is only counted on the last leg, 0.1 m off the
    # point means the first tick within 0.25 m of it, sqrt(0.25^2 - 0.1^2) m before the end
    total = 20.0 + math.hypot(10, 10)
    before = math.sqrt(0.25**2 - 0.1**2)
    assert m.arrival_time_s == pytest.approx((total - before) / 2.0, abs=DT)
    assert m.cross_track_rms_m == pytest.approx(0.1, abs=1e-9)
    assert m.cross_track_max_m == pytest.approx(0.1, abs=1e-9)


def _with_reference(log: FlightLog, lag_m: float = 0.0) -> FlightLog:
    """The log with a reference point ``lag_m`` ahead of the vehicle along the leg (north)."""
    import dataclasses

    ref = np.array(log.truth_position_ned_m, float)
    ref[:, 0] += lag_m
    return dataclasses.replace(log, reference_position_ned_m=ref)


def test_along_track_error_is_the_lag_behind_the_reference_over_the_cruise():
    m = compute_metrics(_with_reference(make_log(), lag_m=0.3), MISSION)
    assert m.along_track_rms_m == pytest.approx(0.3, rel=1e-12)
    # a sideways offset is cross-track, not along-track
    m = compute_metrics(_with_reference(make_log(east=lambda t: np.full_like(t, 0.2))),
                        MISSION)
    assert m.along_track_rms_m == pytest.approx(0.0, abs=1e-12)
    assert m.cross_track_rms_m == pytest.approx(0.2, rel=1e-9)


def test_along_track_error_counts_only_the_cruise_samples():
    """A surge of 0.5 m ahead during the first 2 s of the leg (the ramp) is outside the cruise
    window: only the 0.1 m held over the cruise (t in [2 s, leg end - 5 m]) counts."""
    log = make_log()
    tl = log.t_s - T0
    ref = np.array(log.truth_position_ned_m, float)
    ref[:, 0] += np.where(tl < 2.0, -0.5, 0.1)
    import dataclasses

    m = compute_metrics(dataclasses.replace(log, reference_position_ned_m=ref), MISSION)
    assert m.along_track_rms_m == pytest.approx(0.1, rel=1e-12)


def test_without_a_reference_there_is_no_along_track_error():
    assert compute_metrics(make_log(), MISSION).along_track_rms_m is None
