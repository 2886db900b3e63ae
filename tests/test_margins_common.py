"""The margin constraint's shared break points (``fnn.pid.ACTUATOR_LOOPS``): the loop broken at
the link's input with every other loop closed, for the PID cascade and the fuzzy-neural
hierarchy.

Reference: for a cascade, the return difference at the actuator is the product of the stages'
return differences, each stage broken at its own input with its inner loops closed and its outer
loops open (``1 + L_act = (1 + L_1)(1 + L_2)...``).  ``loop_open_responses`` /
``fnn_loop_open_responses`` build those stage loops by successive closure; the link break
points are written out directly (``actuator_open_responses``); the two must agree.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from core.modes import ControlMode
from core.resources import config_path
from core.vehicle import load_vehicle
from fnn.flight import DEFAULT_WEIGHTS, load_weights
from fnn.hierarchy import load_config
from fnn.linear import fnn_actuator_open_responses, fnn_loop_open_responses, hierarchy_gains
from fnn.pid import (
    ACTUATOR_LOOPS,
    DEFAULT_TUNED_PID_CONFIG,
    _margins,
    actuator_open_responses,
    load_pid_config,
    loop_open_responses,
)
from fnn.tuning import fnn_margins, pid_margins

PARAMS = load_vehicle()
W = np.logspace(-2, 3, 4000)
DELAY_S = 0.040


def _close(a, b):
    return np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b)))


@pytest.mark.parametrize("file", ["pid.yaml", "pid-tuned.yaml"])
@pytest.mark.parametrize("mode", list(ControlMode))
def test_that_the_cascades_link_loops_are_the_product_of_its_stages(file, mode):
    cfg = load_pid_config(config_path("controllers", file))
    if mode == ControlMode.OFFBOARD_MOTORS:
        gains, inner = cfg.offboard_motors, None
    else:
        gains, inner = cfg.offboard_attitude, cfg.onboard
    stages = loop_open_responses(gains, PARAMS, DELAY_S, inner=inner, w=W)
    link = actuator_open_responses(gains, PARAMS, DELAY_S, inner=inner, w=W)
    assert tuple(link) == ACTUATOR_LOOPS
    if inner is None:
        lateral = ((1 + stages["rate_roll_pitch"]) * (1 + stages["attitude_roll_pitch"])
                   * (1 + stages["velocity_horizontal"]) * (1 + stages["position_horizontal"]))
    else:  # the attitude and rate stages are the vehicle's, closed inside T_att
        lateral = (1 + stages["velocity_horizontal"]) * (1 + stages["position_horizontal"])
    vertical = (1 + stages["velocity_vertical"]) * (1 + stages["position_vertical"])
    assert _close(1 + link["link_lateral"], lateral) < 1e-9
    assert _close(1 + link["link_vertical"], vertical) < 1e-9


@pytest.mark.parametrize("file", ["default_controller.npz", "imitation_controller.npz"])
@pytest.mark.parametrize("mode", list(ControlMode))
def test_that_the_hierarchys_link_loops_are_the_product_of_its_stages(file, mode):
    gains = hierarchy_gains(load_weights(config_path("fnn", file))[0])
    cfg = load_config()
    stages = fnn_loop_open_responses(mode, gains, cfg, PARAMS, DELAY_S, w=W)
    link = fnn_actuator_open_responses(mode, gains, cfg, PARAMS, DELAY_S, w=W)
    if mode == ControlMode.OFFBOARD_MOTORS:
        lateral = (1 + stages["attitude"]) * (1 + stages["position_horizontal"])
    else:
        lateral = 1 + stages["position_horizontal"]
    vertical = (1 + stages["velocity_vertical"]) * (1 + stages["position_vertical"])
    assert _close(1 + link["link_lateral"], lateral) < 1e-9
    assert _close(1 + link["link_vertical"], vertical) < 1e-9


def test_that_a_margin_one_turn_up_is_referred_to_the_nearest_critical_line():
    # L = k e^{-s tau} / s^5 * (1 + s/z)^4 with z well below k: four zeros lift the phase by
    # 360 deg over the five integrators' -450 (-> -90 before the delay) at crossover; the
    # margin is measured from -180 deg, not from -540
    w = np.logspace(-3, 3, 200000)
    s = 1j * w
    z, k, tau = 0.01, 5.0, 0.04
    # (1 + s/z)^4 / s^5 ~ s^-1 z^-4 for w >> z: scale so that the crossover is at k
    L = k * z**4 * (1 + s / z) ** 4 * np.exp(-s * tau) / s**5
    m = _margins(L, w)
    assert m.crossover_rad_s == pytest.approx(k, rel=1e-3)
    # the four zeros give 4 atan(k/z) ~ 360 - 4 z/k rad short of a full turn
    expected = 90 - math.degrees(k * tau) - math.degrees(4 * math.atan(z / k))
    assert m.phase_margin_deg == pytest.approx(expected, abs=0.05)
    # an unstable loop keeps its negative margin (it is never lifted by a turn)
    bad = _margins(5.0 * np.exp(-s * 0.5) / s, w)
    assert bad.phase_margin_deg == pytest.approx(90 - math.degrees(5.0 * 0.5), abs=0.05)


def test_that_the_constraint_sees_the_link_break_points_of_both_families():
    """Both families' margins carry the shared link loops, in both modes."""
    pm = pid_margins(load_pid_config(DEFAULT_TUNED_PID_CONFIG), PARAMS)
    fm = fnn_margins(load_weights(DEFAULT_WEIGHTS)[0], load_config(), PARAMS)
    for m in (pm, fm):
        for mode in ControlMode:
            assert set(ACTUATOR_LOOPS) <= set(m[str(mode)])


def test_that_four_adaptation_settings_bound_the_margins_of_every_corner_of_the_box():
    """``adaptation_corners`` against brute force: every one of the 2^4 corners of the four
    adapting loops' box, each loop's smallest margin, on a coarse grid."""
    import itertools
    from dataclasses import replace

    from fnn.adaptation import AdaptationConfig
    from fnn.loops import LOOPS
    from fnn.tuning import surface_margins

    cfg = load_config()
    gains = hierarchy_gains(load_weights(config_path("fnn", "default_controller.npz"))[0])
    ad = replace(AdaptationConfig.from_dict(cfg.adaptation), w_max=3.0)
    names = [LOOPS[i] for i in ad.loops]
    assert set(names) == {"north", "east", "down", "throttle"}
    w = np.logspace(-2, 3, 3000)
    got = surface_margins(gains, cfg, PARAMS, w=w, ground_only=True, adaptation=ad)
    want: dict = {}
    for corner in itertools.product((ad.w_min, ad.w_max), repeat=len(names)):
        g = dict(gains)
        for n, wk in zip(names, corner, strict=True):
            g[n] = np.array([g[n][0], g[n][1], g[n][2] * wk])
        for mode, m in surface_margins(g, cfg, PARAMS, w=w, ground_only=True).items():
            for k, v in m.items():
                want.setdefault(mode, {})[k] = min(v, want.get(mode, {}).get(k, np.inf))
    assert got.keys() == want.keys()
    for mode in want:
        assert got[mode] == pytest.approx(want[mode], abs=1e-9)
    # and the box costs margin: never more than at the trained weights
    static = surface_margins(gains, cfg, PARAMS, w=w, ground_only=True)
    for mode in static:
        for k, v in static[mode].items():
            assert got[mode][k] <= v + 1e-9
