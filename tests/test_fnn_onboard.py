"""The fuzzy-neural attitude loop on board the vehicle (``fnn.flight.FnnOnboard``): its own
networks (trained on the ``onboard:`` teacher), its closed-loop response against the on-board
PID's measured the same way, and the offboard-attitude latency target it exists for."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from fnnutil import pitch_response, torch_net

from core.vehicle import load_vehicle
from fnn.flight import DEFAULT_WEIGHTS, FnnOnboard, WeightsFileError, load_weights
from fnn.hierarchy import (
    GROUPS,
    LOOPS,
    ONBOARD_GROUP,
    ONBOARD_LOOPS,
    HierarchyConfigError,
    config_from_dict,
    load_config,
    teacher_output,
)
from fnn.pid import OnboardPid
from fnn.train import save_weights
from gcs.cli import main
from gcs.flight import FlyOptions, fly
from sitl_plant.plant import make_model

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")
PARAMS = load_vehicle()
MODEL = make_model("full")


def test_that_the_shipped_onboard_networks_equal_torch_and_reproduce_their_teacher():
    import torch

    groups, _ = load_weights(DEFAULT_WEIGHTS)
    g = groups[ONBOARD_GROUP]
    specs = [load_config().onboard_loops[n] for n in ONBOARD_LOOPS]
    rng = np.random.default_rng(3)
    z = rng.uniform(-6, 6, (300, 3, 3))
    ours = np.array([g(row) for row in z * g.input_scale[None]])
    for j in range(3):
        ref = torch_net(g, j)(torch.tensor(z[:, j, :])).detach().numpy()
        np.testing.assert_allclose(ours[:, j], ref, atol=1e-6, rtol=0)
    scale = np.array([[s.e_scale, s.e_dot_scale, s.i_scale] for s in specs])
    x = rng.uniform(-1, 1, (300, 3, 3)) * scale
    got = np.array([g(row) for row in x])
    lim = np.array([s.out_max for s in specs])
    want = teacher_output(np.array([[s.kp, s.kd, s.ki] for s in specs])[None], lim[None], x)
    assert np.max(np.abs(got - want) / lim) < 1e-3


def test_that_the_onboard_fnn_attitude_loop_lags_no_more_than_the_onboard_pid():
    """Where the ground position loop crosses over (3-6 rad/s) the on-board FNN loop's phase
    lag must not exceed the on-board PID's, measured the same way (the ground-rate networks
    on board lagged 45 deg at 3 rad/s against the PID's 20)."""
    fnn, pid = FnnOnboard(MODEL, PARAMS), OnboardPid.for_model(MODEL, PARAMS)
    for w in (3.0, 6.0):
        t_fnn = pitch_response(fnn, w, MODEL, PARAMS)
        t_pid = pitch_response(pid, w, MODEL, PARAMS)
        assert abs(abs(t_fnn) - 1.0) < 0.1, (w, abs(t_fnn))
        assert np.angle(t_fnn) >= np.angle(t_pid), (w, np.degrees(np.angle(t_fnn)),
                                                    np.degrees(np.angle(t_pid)))


def test_that_fnn_offboard_attitude_flies_the_constant_crosswind_at_200_ms_round_trip():
    """Issue target: offboard-attitude (FNN position loop on the ground, FNN attitude loop on
    board) completes thesis-constant-crosswind with 200 ms of round-trip link latency."""
    m = fly(FlyOptions(mission="thesis-constant-crosswind", controller="fnn",
                       mode="offboard-attitude", latency_ms=200.0, write_records=False)).metrics
    assert m["completed"] and not m["crashed"]
    assert m["cross_track_max_m"] <= 0.10


def test_that_a_weights_file_without_onboard_networks_is_refused_on_board(tmp_path, capsys):
    groups, _ = load_weights(DEFAULT_WEIGHTS)
    old = save_weights({g: groups[g] for g in GROUPS}, tmp_path / "old.npz")
    assert ONBOARD_GROUP not in load_weights(old)[0]  # still a valid ground controller
    with pytest.raises(WeightsFileError, match=ONBOARD_GROUP):
        FnnOnboard(MODEL, PARAMS, weights_file=old)
    code = main(["fly", SHORT, "--controller", "fnn", "--mode",
                 "offboard-attitude", "--controller-file", str(old), "--no-zenoh", "--json"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and ONBOARD_GROUP in err[0]


@pytest.mark.parametrize(("change", "field"), [
    (lambda d: d["onboard"]["loops"].pop("yaw"), "onboard.loops.yaw: required field missing"),
    (lambda d: d["onboard"]["loops"].update(throttle={}), "onboard.loops.throttle"),
    (lambda d: d["onboard"].update(rate_hz=0), "onboard.rate_hz"),
    (lambda d: d["onboard"]["loops"]["roll"].update(kp=-1), "onboard.loops.roll.kp"),
    (lambda d: d["onboard"].update(gain=1), "onboard.gain"),
])
def test_that_a_bad_onboard_section_names_its_field(change, field):
    import copy

    import yaml

    from fnn.hierarchy import DEFAULT_CONFIG

    data = copy.deepcopy(yaml.safe_load(DEFAULT_CONFIG.read_text()))
    change(data)
    with pytest.raises(HierarchyConfigError, match=field.replace(".", r"\.")):
        config_from_dict(data, "x.yaml")


def test_that_the_onboard_config_replaces_only_the_attitude_loops_and_the_rate():
    cfg = load_config()
    ob = cfg.onboard_config()
    assert ob.rate_hz == cfg.onboard_rate_hz == 250.0
    for n in LOOPS:
        want = cfg.onboard_loops[n] if n in ONBOARD_LOOPS else cfg.loops[n]
        assert ob.loops[n] == want

