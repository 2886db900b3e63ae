"""Training of the fuzzy-neural sub-controllers (fnn/train.py) on a tiny configuration."""

from __future__ import annotations

import json
import math

import numpy as np

from fnn.flight import load_weights
from fnn.hierarchy import GROUPS, LOOPS, load_config, teacher_output
from fnn.train import TrainOptions, train_controller, write_training_outputs

TINY = TrainOptions(samples_per_set=250, max_epochs=2, gd_steps_per_epoch=2, patience=2)


def test_that_training_is_deterministic_for_a_seed_and_depends_on_it():
    cfg = load_config()
    a = train_controller(cfg, TINY)
    b = train_controller(cfg, TINY)
    c = train_controller(cfg, TrainOptions(**{**TINY.__dict__, "seed": 1}))
    for g in GROUPS:
        for k in ("centres", "sigmas", "consequents"):
            np.testing.assert_allclose(getattr(a.groups[g], k), getattr(b.groups[g], k),
                                       rtol=0, atol=1e-12)
    assert not np.allclose(a.groups["position"].centres, c.groups["position"].centres)


def test_that_trained_networks_match_the_teacher_on_held_out_plant_samples(tmp_path):
    cfg = load_config()
    t = train_controller(cfg, TINY)
    for name in LOOPS:
        d = t.report["loops"][name]
        assert d["samples"] == 500 and d["indoor"] == d["outdoor"] == 250
        assert d["rules"] == 27
        # validation error (held out, never trained on) below 1 % of the output range
        assert math.sqrt(d["mse"]["validation"]) < 0.01 * cfg.loops[name].out_max
    paths = write_training_outputs(t, tmp_path)
    groups, adapted = load_weights(paths["weights"])
    assert adapted is None
    rng = np.random.default_rng(5)
    s = cfg.loops["east"]
    x = rng.uniform(-1, 1, (50, 3)) * np.array([s.e_scale, s.e_dot_scale, s.i_scale])
    got = np.array([groups["position"](np.stack([r, r, r]))[1] for r in x])
    want = teacher_output(np.array([s.kp, s.kd, s.ki]), np.array(s.out_max), x)
    assert np.max(np.abs(got - want)) < 0.01 * s.out_max
    curves = json.loads((tmp_path / "curves_roll.json").read_text())
    assert set(curves["curves"]) == {"train", "test", "validation"}
    assert (tmp_path / "curves_roll.png").stat().st_size > 1000
    assert json.loads((tmp_path / "report.json").read_text())["loops"]["yaw"]["rules"] == 27
