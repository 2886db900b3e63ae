"""The fuzzy-neural flight controller (fnn/flight.py, fnn/hierarchy.py, fnn/adaptation.py):
run-time numpy networks against torch, the adaptation's bounds, weights files, and flights
against the PID baseline flown the same way."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fnnutil import torch_net

from fnn.adaptation import AdaptationConfig, FuzzyAdaptation
from fnn.flight import (
    DEFAULT_WEIGHTS,
    WeightsFileError,
    default_weights_available,
    load_weights,
    make_fnn_controller,
)
from fnn.hierarchy import GROUPS, LOOPS, load_config
from gcs.cli import main
from gcs.flight import FlyOptions, fly

SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")


def test_that_the_shipped_weights_load_and_numpy_agrees_with_torch_within_1e6():
    import torch

    assert default_weights_available()
    groups, adapted = load_weights(DEFAULT_WEIGHTS)
    assert adapted is None
    rng = np.random.default_rng(1)
    for name, sl in GROUPS.items():
        g = groups[name]
        k = len(LOOPS[sl])
        # inside the working range and far outside it (normalised inputs up to +-6)
        z = rng.uniform(-6, 6, (400, k, 3))
        x = z * g.input_scale[None]
        ours = np.array([g(row) for row in x])  # (400, k)
        for j in range(k):
            ref = torch_net(g, j)(torch.tensor(z[:, j, :])).detach().numpy()
            np.testing.assert_allclose(ours[:, j], ref, atol=1e-6, rtol=0)


def test_that_the_trained_networks_reproduce_the_surfaces_they_were_fitted_to():
    """The shipped networks against the laws they realise: the closed-loop-tuned surfaces the
    weights file keeps (or the teacher, for an imitation file)."""
    from fnn.flight import shipped_surfaces
    from fnn.hierarchy import loop_law_output

    cfg = shipped_surfaces()
    groups, _ = load_weights(DEFAULT_WEIGHTS)
    rng = np.random.default_rng(2)
    for name, sl in GROUPS.items():
        names = LOOPS[sl]
        s = [cfg.loops[n] for n in names]
        scale = np.array([[a.e_scale, a.e_dot_scale, a.i_scale] for a in s])
        x = rng.uniform(-1, 1, (300, len(names), 3)) * scale
        got = np.array([groups[name](row) for row in x])
        want = np.stack([loop_law_output(a, x[:, j]) for j, a in enumerate(s)], axis=1)
        lim = np.array([a.out_max for a in s])
        # least-squares consequents on fixed premises: ~1 % of the range at worst
        assert np.max(np.abs(got - want) / lim) < 2e-2


def test_that_the_run_time_path_never_imports_torch():
    code = ("import sys, numpy as np\n"
            "from fnn.flight import make_fnn_controller\n"
            "from core.vehicle import load_vehicle\n"
            "from sitl_plant.plant import make_model\n"
            "from core.estimate import StateEstimate\n"
            "from core.setpoints import PositionTarget\n"
            "c = make_fnn_controller(make_model('full'), load_vehicle(), 'offboard-motors')\n"
            "v = c.update(0.0, StateEstimate(0.0, position_ned_m=np.array([0, 0, -1.0])),\n"
            "             PositionTarget(np.array([0, 0, -1.0])))\n"
            "assert v.shape == (4,)\n"
            "print('torch' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "False"


def test_that_adapted_weights_stay_in_their_box_under_an_adversarial_error_sequence():
    cfg = AdaptationConfig(gamma_1_s=5.0, leak_1_s=0.1, w_min=1.0, w_max=3.0,
                           loops=tuple(range(len(LOOPS))))
    ad = FuzzyAdaptation(cfg, len(LOOPS))
    rng = np.random.default_rng(3)
    lo, hi = np.inf, -np.inf
    for k in range(5000):  # 100 s at 50 Hz: big, growing, sign-flipping errors
        e = rng.choice([-50.0, 50.0], len(LOOPS)) * (1 + (k % 7))
        e_dot = np.sign(e) * rng.uniform(0, 1e3, len(LOOPS))
        w = ad.update(0.02 if k % 100 else 1.0, e, e_dot)  # with some huge steps too
        lo, hi = min(lo, w.min()), max(hi, w.max())
    assert lo >= cfg.w_min and hi <= cfg.w_max
    assert hi > 2.5  # it did adapt: the box was reached, not trivially satisfied


def test_that_at_rest_the_weights_leak_back_to_the_trained_ones_exponentially():
    cfg = AdaptationConfig(gamma_1_s=2.0, leak_1_s=0.5, w_min=1.0, w_max=4.0,
                           loops=tuple(range(len(LOOPS))))
    ad = FuzzyAdaptation(cfg, len(LOOPS), initial=np.full(len(LOOPS), 3.0))
    zero = np.zeros(len(LOOPS))
    for _ in range(100):
        w = ad.update(0.02, zero, zero)
    # Table 7-1 at (ZO, ZO) is VVS = 0: pure leakage, w - 1 = 2 (1 - leak dt)^n
    np.testing.assert_allclose(w, 1.0 + 2.0 * (1.0 - 0.5 * 0.02) ** 100, rtol=1e-9)


def test_that_a_bad_controller_file_is_a_one_line_bad_input_error(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not an npz at all")
    with pytest.raises(WeightsFileError):
        load_weights(bad)
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(WeightsFileError, match="format"):
        load_weights(tmp_path / "other.npz")
    rc = main(["fly", SHORT, "--controller", "fnn", "--controller-file", str(bad), "--lockstep",
               "--json"])
    err = capsys.readouterr().err.strip()
    assert rc == 2
    assert len(err.splitlines()) == 1 and "bad.npz" in err


def test_that_saved_adapted_weights_start_the_next_flight(tmp_path):
    saved = tmp_path / "adapted.npz"
    r = fly(FlyOptions(mission=SHORT, controller="fnn", write_records=False,
                       save_adapted=saved))
    assert r.metrics["completed"] and not r.metrics["crashed"]
    flown = r.station.controller.integral_weights
    groups, adapted = load_weights(saved)
    np.testing.assert_array_equal(adapted, flown)
    assert np.any(adapted > 1.0)  # the flight adapted something
    nxt = make_fnn_controller(_model(), _params(), adapt=True,
                              weights_file=saved)
    np.testing.assert_array_equal(nxt.integral_weights, np.clip(flown, 1.0, None))
    base, _ = load_weights(DEFAULT_WEIGHTS)
    for g in GROUPS:  # the networks themselves are carried over unchanged
        np.testing.assert_array_equal(groups[g].consequents, base[g].consequents)


def _model():
    from sitl_plant.plant import make_model

    return make_model("full")


def _params():
    from core.vehicle import load_vehicle

    return load_vehicle()


def test_that_fnn_beats_pid_in_the_constant_crosswind():
    pid = fly(FlyOptions(mission="thesis-constant-crosswind", controller="pid",
                         write_records=False)).metrics
    fnn = fly(FlyOptions(mission="thesis-constant-crosswind", controller="fnn",
                         write_records=False)).metrics
    assert fnn["completed"] and not fnn["crashed"]
    assert fnn["cross_track_rms_m"] <= 0.8 * pid["cross_track_rms_m"]
    assert fnn["cross_track_max_m"] <= 0.10 and fnn["cross_track_rms_m"] <= 0.03
    assert fnn["altitude_max_dev_m"] <= 0.10 and fnn["arrival_error_m"] <= 0.10
    assert fnn["speed_rms_error_mps"] <= 0.15


@pytest.mark.slow
def test_that_the_imitation_fnn_holds_the_track_in_an_8_5_mps_crosswind_without_retraining():
    """The imitation networks (``fnn-imitation``, 19 deg of margin) hold an 8.5 m/s crosswind
    they were not trained for; the shipped closed-loop networks, held to 30 deg, do not
    complete it, and neither does pid-tuned (docs/RESULTS.md, robustness): a measured
    limit, not asserted here."""
    from fnn.flight import IMITATION_WEIGHTS

    m = fly(FlyOptions(mission="thesis-no-wind", controller="fnn", write_records=False,
                       controller_file=IMITATION_WEIGHTS,
                       extra_wind_ned_mps=(0.0, 8.5, 0.0))).metrics
    assert m["completed"] and not m["crashed"]
    assert m["cross_track_rms_m"] <= 0.085


def _hierarchy_at_rest():
    from fnn.hierarchy import FnnHierarchy, TeacherLaws

    cfg = load_config()
    return FnnHierarchy(TeacherLaws(cfg), cfg, _params(), "offboard-motors"), cfg


def _step_n(h, target, n=50):
    from core.estimate import StateEstimate

    est = StateEstimate(0.0, position_ned_m=np.array([0.0, 0.0, -1.0]))
    for k in range(n):
        h.update(0.02 * k, est, target)


def test_that_a_far_set_point_does_not_wind_the_position_integral_up():
    from core.setpoints import PositionTarget

    h, cfg = _hierarchy_at_rest()
    lim = cfg.loops["north"].i_error_max
    # beyond twice i_error_max nothing is integrated (the vehicle is chasing, not disturbed)
    _step_n(h, PositionTarget(np.array([2.5 * lim, 0.0, -1.0])))
    assert h.integral[0] == 0.0
    # a small steady error is integrated at w e per second (w = 1, static): 50 steps of 20 ms
    # (the first step counts one period)
    h.reset()
    _step_n(h, PositionTarget(np.array([0.5 * lim, 0.0, -1.0])))
    np.testing.assert_allclose(h.integral[0], 0.5 * lim * 0.02 * 50, rtol=1e-9)


def test_that_the_position_integral_holds_while_the_reference_accelerates():
    from core.setpoints import PositionTarget

    h, cfg = _hierarchy_at_rest()
    assert cfg.integral_accel_gate_mps2 > 0
    a = np.array([2.0 * cfg.integral_accel_gate_mps2, 0.0, 0.0])
    _step_n(h, PositionTarget(np.array([0.1, 0.0, -1.0]), np.zeros(3), 0.0, a))
    assert h.integral[0] == 0.0


def test_that_the_adapters_error_gain_is_a_scaling_of_its_normalised_errors():
    loops = tuple(range(len(LOOPS)))
    gained = FuzzyAdaptation(AdaptationConfig(error_gain=20.0, loops=loops), len(LOOPS))
    plain = FuzzyAdaptation(AdaptationConfig(error_gain=1.0, loops=loops), len(LOOPS))
    rng = np.random.default_rng(4)
    for _ in range(200):
        e, e_dot = rng.normal(0, 0.03, len(LOOPS)), rng.normal(0, 0.1, len(LOOPS))
        w = gained.update(0.02, e, e_dot)
        ref = plain.update(0.02, np.clip(20 * e, -1, 1), np.clip(20 * e_dot, -3, 3))
    np.testing.assert_allclose(w, ref, rtol=1e-12)
    assert w.max() > 1.05  # small errors now adapt (with gain 1 they stay in the ZO cell)


def test_that_the_compiled_adaptation_step_equals_the_numpy_law_on_table_7_1():
    cfg = AdaptationConfig(error_gain=20.0, loops=(0, 1, 2, 3))
    fast, ref = FuzzyAdaptation(cfg, len(LOOPS)), FuzzyAdaptation(cfg, len(LOOPS))
    rng = np.random.default_rng(5)
    for k in range(400):
        e, e_dot = rng.normal(0, 0.05, len(LOOPS)), rng.normal(0, 0.2, len(LOOPS))
        if k % 40 == 0:
            e *= 100.0  # beyond the universes too
        w = fast.update(0.02, e, e_dot)
        # the reference goes through fnn.fuzzy_infer.FuzzyAdjuster.sugeno in numpy
        w_ref = ref.update_numpy(0.02, e, e_dot)
        np.testing.assert_allclose(w, w_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(fast.last_adjustment, ref.last_adjustment, rtol=0, atol=1e-12)


def _random_step(rng, k):
    """A state and a target for step ``k``: mostly near a hover at 3.5 m/s, with far
    set-points, steep attitudes, fast rates (the allocation leaves [0, F_max]) and missing
    position / acceleration references mixed in."""
    from core.estimate import StateEstimate
    from core.setpoints import PositionTarget

    wild = rng.random() < 0.2
    q = np.array([1.0, 0.0, 0.0, 0.0]) + rng.normal(0, 0.6 if wild else 0.05, 4)
    est = StateEstimate(
        0.0, position_ned_m=rng.normal(0, 4.0 if wild else 0.3, 3) + [0, 0, -1],
        velocity_ned_mps=rng.normal(0, 3.0 if wild else 0.3, 3) + [3.5, 0, 0],
        quaternion=q / np.linalg.norm(q),
        rates_frd_rad_s=rng.normal(0, 3.0 if wild else 0.2, 3),
        motor_speed_rad_s=rng.uniform(200, 380, 4) if rng.random() < 0.5 else None)
    target = PositionTarget(
        None if rng.random() < 0.1 else rng.normal(0, 1.0, 3) + [0, 0, -1],
        rng.normal(0, 8.0 if wild else 0.5, 3) + [3.5, 0, 0], float(rng.uniform(-3, 3)),
        None if rng.random() < 0.3 else rng.normal(0, 2.0, 3) * (k % 50 < 10))
    return est, target


@pytest.mark.parametrize("mode", ["offboard-motors", "offboard-attitude"])
def test_that_the_compiled_step_equals_the_python_reference_over_evolving_sequences(mode):
    from core.vehicle import load_vehicle
    from fnn.hierarchy import _ST_DESATURATE
    from sitl_plant.plant import make_model

    params = load_vehicle()
    rng = np.random.default_rng(7)
    statuses = set()
    n_steps = 0
    for model_name, adapt in (("full", True), ("full", False), ("thesis", True)):
        model = make_model(model_name)
        fast, ref = (make_fnn_controller(model, params, mode, adapt=adapt) for _ in range(2))
        ref.fast_path = False
        assert fast.fast_path
        t = 0.0
        for k in range(1000):
            t += 0.02 if rng.random() < 0.9 else float(rng.choice([0.0, 0.005, 0.2]))
            est, target = _random_step(rng, k)
            a, b = fast.update(t, est, target), ref.update(t, est, target)
            statuses.add(float(fast._fast_out[4]))
            if mode == "offboard-attitude":
                np.testing.assert_allclose(a.quaternion, b.quaternion, rtol=0, atol=1e-9)
                assert abs(a.thrust_norm - b.thrust_norm) <= 1e-9
            else:
                np.testing.assert_allclose(a, b, rtol=0, atol=1e-9)
                np.testing.assert_allclose(fast.lead.predicted_vss_v, ref.lead.predicted_vss_v,
                                           rtol=0, atol=1e-9)
            for name in ("integral", "integral_weights", "last_inputs", "last_outputs"):
                np.testing.assert_allclose(getattr(fast, name), getattr(ref, name), rtol=0,
                                           atol=1e-9, err_msg=name)
            np.testing.assert_array_equal(fast._saturated, ref._saturated)
            n_steps += 1
        assert fast.integral_weights.max() > 1.0 or not adapt  # the adaptation was exercised
        assert np.abs(fast.integral).max() > 0
    assert n_steps >= 2000
    if mode == "offboard-motors":
        assert _ST_DESATURATE in statuses  # the mixer's desaturation branch was exercised


def test_that_adapting_beats_static_along_track_in_the_gusty_headwind():
    """Issue target (fnn beats fnn-static on the gusty missions), on the gusts' axis: the
    headwind's gusts act along the leg, so along-track error against the timed reference."""
    got = {c: fly(FlyOptions(mission="thesis-gusty-headwind", controller=c,
                             write_records=False)).metrics for c in ("fnn", "fnn-static")}
    assert all(m["completed"] and not m["crashed"] for m in got.values())
    assert got["fnn"]["along_track_rms_m"] < 0.95 * got["fnn-static"]["along_track_rms_m"]
