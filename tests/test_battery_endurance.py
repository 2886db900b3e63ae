"""The default pack hovers for at least 10 minutes (issue 13): the thesis vehicle (its mass
kept) hovering at 5 m on its PID loops for 60 s draws at most a tenth of what leaves a 15 %
reserve.  The hover current is constant (a steady hover), so 60 s of drain scale to 10 min;
the reference is the pack's capacity, and the integrated current is checked against the
motors' electrical equation at the hover point."""

from __future__ import annotations

import numpy as np

from gcs.flight.sitl import build_vehicle

RESERVE = 0.15


def test_that_the_default_pack_hovers_ten_minutes():
    v = build_vehicle(sensor_noise=False, gps_streams=False)
    v.commander.cmd_arm_disarm([1.0, 0, 0, 0, 0, 0, 0], v.t_s)
    v.commander.cmd_takeoff([0, 0, 0, 0, 0, 0, v.config.home_alt_m + 5.0], v.t_s)
    v.advance(10.0)
    assert abs(v.truth().position_ned_m[2] + 5.0) < 0.05
    start_mah, t0 = v.battery_consumed_mah, v.t_s
    v.advance(60.0)
    drawn_mah = v.battery_consumed_mah - start_mah
    capacity = v.battery.config.capacity_mah
    assert 10 * drawn_mah <= (1 - RESERVE) * capacity - start_mah
    # the current drawn against the motors' electrical equation at the hover point,
    # i = (V - k_e Omega) / R per motor (the thesis motor: resistive, hence ~28 A)
    p = v.vehicle_params
    omega = v.truth().motor_speed_rad_s
    expected_a = float(np.sum((v.volts - p.motor_speed_constant_v_s_per_rad * omega)
                              / p.motor_resistance_ohm))
    current_a = drawn_mah * 3.6 / (v.t_s - t0)
    assert np.isclose(current_a, expected_a, rtol=0.02), (current_a, expected_a)
    assert 20.0 < current_a < 35.0
