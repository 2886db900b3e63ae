"""The fuzzy-neural hierarchy linearised at hover (fnn/linear.py): its gains against the teacher
the networks imitate, its on-board attitude loop against the nonlinear loop simulated on the
full plant, and its predicted latency limit against the stability boundary."""

from __future__ import annotations

import numpy as np
import pytest
from fnnutil import pitch_response

from core.vehicle import load_vehicle
from fnn.flight import DEFAULT_WEIGHTS, FnnOnboard, load_weights
from fnn.hierarchy import LOOPS, load_config
from fnn.linear import fnn_loop_open_responses, hierarchy_gains
from gcs.studies.delay_margin import fnn_predicted_limit
from sitl_plant.plant import make_model

PARAMS = load_vehicle()
CFG = load_config()


@pytest.fixture(scope="module")
def gains():
    return hierarchy_gains(load_weights(DEFAULT_WEIGHTS)[0])


def test_that_the_networks_jacobians_are_their_teachers_gains(gains):
    """d/dx of A tanh(k.x / A) at 0 is k (the error-dependent gains are 1 at rest): the
    networks' central-difference Jacobian must give the gains of the laws they were fitted to
    (the closed-loop-tuned surfaces the weights keep, or the config's teacher)."""
    from fnn.flight import shipped_surfaces

    surf = shipped_surfaces()
    for name in LOOPS:
        s = surf.loops[name]
        # the consequents are least squares over +-2 input scales, not a fit of the slope at
        # 0: the shipped closed-loop file's smallest gain (north ki 0.22) comes out 6 % low
        np.testing.assert_allclose(gains[name], [s.kp, s.kd, s.ki], rtol=8e-2, atol=2e-3)
    for name, s in CFG.onboard_loops.items():
        np.testing.assert_allclose(gains[f"onboard_{name}"], [s.kp, s.kd, s.ki],
                                   rtol=1e-4, atol=1e-3)


def test_that_the_linear_onboard_attitude_loop_matches_the_simulated_one(gains):
    """Reference -> attitude of the linear model against the nonlinear on-board FNN loop flown
    on the full plant with a small (3 deg) sinusoidal demand."""
    model = make_model("full")
    onboard = FnnOnboard(model, PARAMS)
    w = np.array([3.0, 6.0])
    s = 1j * w
    lag = 1.0 / (CFG.onboard_config().motor_tau_c_s * s + 1.0)
    plant = lag * np.exp(-s * 0.5 / CFG.onboard_rate_hz) / s**2
    l_att = fnn_loop_open_responses("offboard-attitude", gains, CFG, PARAMS, w=w)[
        "onboard_attitude"]
    np.testing.assert_allclose(l_att, (gains["onboard_pitch"] @ [1, 0, 0] + gains[
        "onboard_pitch"][1] * s + gains["onboard_pitch"][2] / s) * plant, rtol=1e-9)
    kp, _, ki = gains["onboard_pitch"]
    t_model = (kp + ki / s) * plant / (1.0 + l_att)
    for k, wk in enumerate(w):
        t_sim = pitch_response(onboard, float(wk), model, PARAMS)
        assert abs(abs(t_sim) - abs(t_model[k])) < 0.03, (wk, abs(t_sim), abs(t_model[k]))
        assert abs(np.degrees(np.angle(t_sim / t_model[k]))) < 3.0, wk  # lead, ZOH: ~2 deg


@pytest.mark.parametrize("mode", ["offboard-motors", "offboard-attitude"])
def test_that_the_fnn_predicted_limit_is_where_a_link_loop_reaches_minus_one(gains, mode):
    lim = fnn_predicted_limit(mode)
    w = np.logspace(-2, 2.5, 20000)

    def min_distance(delay_ms):
        r = fnn_loop_open_responses(mode, gains, CFG, PARAMS, delay_ms / 1e3, w=w)
        return {k: float(np.min(np.abs(1 + v))) for k, v in r.items()
                if not k.startswith("onboard_")}

    assert min_distance(lim.max_round_trip_ms)[lim.limiting_loop] < 0.05
    assert min(min_distance(lim.max_round_trip_ms * 0.8).values()) > 0.1
    if mode == "offboard-motors":
        # the attitude loop crosses the link and sees the whole delay alone: it goes first
        assert lim.limiting_loop == "attitude"
        assert lim.max_round_trip_ms == pytest.approx(lim.delay_margin_ms, abs=0.2)
