"""Delay margins: the table agrees with fnn.pid.loop_margins, the predicted limit is where a
loop's Nyquist curve reaches -1, and the measured limit follows its definition."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fnn.pid import load_pid_config, loop_margins, loop_open_responses
from gcs.studies.delay_margin import (
    delay_margin_table,
    link_loop_responses,
    measured_limits,
    predicted_limit,
    study_table,
)


@pytest.fixture(scope="module")
def config():
    return load_pid_config()


def test_that_the_table_is_fnn_pid_loop_margins_of_the_link_loops(config, params):
    rows = delay_margin_table(config=config, params=params)
    motors = loop_margins(config.offboard_motors, params, 0.0)
    attitude = loop_margins(config.offboard_attitude, params, 0.0, inner=config.onboard)
    expected = [("offboard-motors", k, m) for k, m in motors.items()] + [
        ("offboard-attitude", k, m) for k, m in attitude.items() if not k.startswith("onboard_")]
    assert [(r["mode"], r["loop"]) for r in rows] == [(mode, k) for mode, k, _ in expected]
    for r, (_, _, m) in zip(rows, expected, strict=True):
        assert r["crossover_rad_s"] == m.crossover_rad_s
        assert r["phase_margin_deg"] == m.phase_margin_deg
        assert r["delay_margin_ms"] == pytest.approx(m.delay_margin_s * 1e3)
        # the delay margin is the phase margin over the crossover frequency
        assert r["delay_margin_ms"] == pytest.approx(
            math.radians(m.phase_margin_deg) / m.crossover_rad_s * 1e3)
    # offboard-attitude's rate and attitude loops are on board: not link loops
    assert not any(r["loop"].startswith(("rate", "attitude", "onboard"))
                   for r in rows if r["mode"] == "offboard-attitude")


def test_that_the_rate_loop_delay_margin_puts_its_nyquist_curve_on_minus_one(config, params):
    """Independent check of DM = PM / w_c: adding that delay to the rate loop's open loop
    makes L(j w_c) = -1."""
    m = loop_margins(config.offboard_motors, params, 0.0)["rate_roll_pitch"]
    w = np.array([m.crossover_rad_s])
    L = loop_open_responses(config.offboard_motors, params, 0.0, w=w)["rate_roll_pitch"][0]
    shifted = L * np.exp(-1j * m.crossover_rad_s * m.delay_margin_s)
    assert abs(shifted - (-1.0)) < 1e-3


@pytest.mark.parametrize("mode", ["offboard-motors", "offboard-attitude"])
def test_that_the_predicted_limit_is_where_a_link_loop_reaches_minus_one(config, params, mode):
    lim = predicted_limit(mode, config, params)
    w = np.logspace(-2, 2.5, 20000)

    def min_distance(delay_ms):
        if mode == "offboard-motors":
            r = loop_open_responses(config.offboard_motors, params, delay_ms / 1e3, w=w)
        else:
            r = loop_open_responses(config.offboard_attitude, params, delay_ms / 1e3,
                                    inner=config.onboard, w=w)
        return {k: float(np.min(np.abs(1 + v))) for k, v in r.items()
                if not k.startswith("onboard_")}

    at = min_distance(lim.max_round_trip_ms)
    assert at[lim.limiting_loop] < 0.05  # |1 + L| ~ 0: the stability boundary
    before = min_distance(lim.max_round_trip_ms * 0.8)
    assert min(before.values()) > 0.1  # comfortably stable 20 % before it
    # the rate loop sees the whole delay alone first: its own DM bounds the limit from above
    if mode == "offboard-motors":
        dm_rate = loop_margins(config.offboard_motors, params)["rate_roll_pitch"].delay_margin_s
        assert lim.max_round_trip_ms <= dm_rate * 1e3 + 0.1
    assert set(link_loop_responses(mode, config, params, 0.0)) >= {lim.limiting_loop}


def _row(mode, latency, seed, completed, crashed=False, predict=True):
    return {"run_id": f"{mode}{latency}{seed}{predict}", "controller": "pid", "mode": mode,
            "latency_ms": float(latency), "seed": seed, "predict": predict,
            "completed": completed, "crashed": crashed, "error": None}


def test_that_the_measured_limit_is_the_last_latency_before_the_first_failure():
    rows = []
    for lat in (0, 50, 100, 150, 200):
        for seed in (0, 1):
            # motors: seed 1 fails from 100 ms; a later success does not count
            ok = lat < 100 or seed == 0 or lat == 200
            rows.append(_row("offboard-motors", lat, seed, ok))
            # attitude: crashes at 200 ms (completed but crashed does not fly)
            rows.append(_row("offboard-attitude", lat, seed, True, crashed=lat >= 200))
    limits = {m.combination["mode"]: m for m in measured_limits(rows)}
    assert limits["offboard-motors"].max_flying_latency_ms == 50.0
    assert limits["offboard-motors"].first_failing_latency_ms == 100.0
    assert limits["offboard-attitude"].max_flying_latency_ms == 150.0
    assert limits["offboard-attitude"].first_failing_latency_ms == 200.0
    assert limits["offboard-attitude"].runs == 10
    table = study_table(rows)
    assert {r["mode"] for r in table} == {"offboard-motors", "offboard-attitude"}
    for r in table:  # the rows flew with prediction on: the model has it too
        assert r["predicted_delay_margin_ms"] == pytest.approx(
            predicted_limit(r["mode"], predict=True).max_round_trip_ms)


def test_that_a_varying_parameter_splits_the_measured_combinations():
    rows = [_row("offboard-motors", lat, 0, lat <= 50 or predict, predict=predict)
            for lat in (0, 50, 100) for predict in (True, False)]
    limits = {m.combination["predict"]: m.max_flying_latency_ms for m in measured_limits(rows)}
    assert limits == {True: 100.0, False: 50.0}


def test_that_prediction_puts_its_lead_on_the_position_loops_only(config, params):
    """With prediction the position feedback is p(t - d) + v(t - d) d: its loop gains the lead
    1 + s d over the closed velocity loop; every other loop is unchanged."""
    from fnn.pid import _W

    d = 0.1
    plain = link_loop_responses("offboard-attitude", config, params, d)
    pred = link_loop_responses("offboard-attitude", config, params, d, predict=True)
    s = 1j * _W
    t_vv = plain["velocity_vertical"] / (1 + plain["velocity_vertical"])
    want = config.offboard_attitude.position.kp_vertical_1_s * (1 + s * d) * t_vv / s
    np.testing.assert_allclose(pred["position_vertical"], want, rtol=1e-12)
    np.testing.assert_allclose(pred["position_vertical"] / plain["position_vertical"],
                               1 + s * d, rtol=1e-9)
    for k in plain:
        if not k.startswith("position"):
            np.testing.assert_array_equal(pred[k], plain[k])
    # the lead lowers the tolerable round trip where a position loop limits (measured: one
    # 25 ms grid step, docs/RESULTS.md), and changes nothing where an inner loop does
    att = [predicted_limit("offboard-attitude", config, params, predict=p).max_round_trip_ms
           for p in (False, True)]
    assert att[1] < att[0] - 5
    mot = [predicted_limit("offboard-motors", config, params, predict=p).max_round_trip_ms
           for p in (False, True)]
    assert abs(mot[1] - mot[0]) < 1.0
