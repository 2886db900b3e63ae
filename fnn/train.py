"""Training of the seven fuzzy-neural sub-controllers (seed section 7.4.1.1), from the plant.

What the networks learn from (docs/FNN.md, "Training"): **imitation of a model-based teacher**
(``fnn.hierarchy.TeacherLaws``: per loop a saturated PID ``A tanh((k_p e + k_d ė + k_i ∫e)/A)``
whose gains were designed on the linearised model -- motor lag with the lead, link delay and
the estimator's forward prediction -- and then tuned in closed loop on the full plant across the
link, see docs/RESULTS.md).  The sub-controllers' inputs are generated from the plant:

* plant states ``(N, 17)`` drawn over the flight envelope -- roll and pitch in ±π/4, yaw in ±π,
  body rates, rotor speeds about hover, positions and velocities about a moving reference (up to
  18 m/s) -- with, for the *outdoor* set, a wind of up to 15 m/s in any direction (the *indoor*
  set is still air) (7.4.1.1);
* the inputs each sub-controller would see in that state: position / velocity errors, attitude
  errors (body rotation vector to a desired attitude within ±π/4 of level), ``-rates``, and the
  vertical-velocity error rate ``ė`` from the **plant's own acceleration** (the batched torch
  twin ``sitl_plant.torch_model.TorchFullModel.derivative`` at that state, wind and motor
  voltages); integrals over their working range;
* the target: the teacher's output for those inputs.

Each network (``fnn.anfis.Anfis``: 3 inputs x 3 Gaussian terms = 27 product rules, first-order
TSK, tanh output scaled to the loop's range) is trained by ``fnn.anfis.train_anfis``: hybrid
(least squares for the consequents, Adam for the memberships), 70/15/15 train/test/validation
split, early stopping on the test set.  Deterministic for a seed.
"""

from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.rotations import attitude_error, euler_to_quat
from core.vehicle import VehicleParams, load_vehicle
from fnn.hierarchy import (
    AnfisGroup,
    HierarchyConfig,
    LoopSpec,
    load_config,
    loop_law_output,
)
from fnn.loops import ATTITUDE_LOOPS, GROUPS, LOOPS, ONBOARD_GROUP, ONBOARD_LOOPS

log = logging.getLogger(__name__)

WEIGHTS_FORMAT = "fnn-gcs/fnn-hierarchy-v1"


@dataclass(frozen=True)
class TrainOptions:
    samples_per_set: int = 6000  # indoor + outdoor: 12000 per sub-controller
    n_mfs: int = 3
    max_epochs: int = 30
    gd_steps_per_epoch: int = 5
    learning_rate: float = 0.01
    patience: int = 6
    max_wind_mps: float = 15.0
    seed: int = 0

    @classmethod
    def from_config(cls, cfg: HierarchyConfig, **overrides) -> TrainOptions:
        kw = {k: v for k, v in cfg.training.items() if k in cls.__dataclass_fields__}
        kw.update({k: v for k, v in overrides.items() if v is not None})
        return cls(**kw)


# ---- data from the plant -----------------------------------------------------------------------
def plant_samples(n: int, outdoor: bool, cfg: HierarchyConfig, params: VehicleParams,
                  rng: np.random.Generator, max_wind_mps: float = 15.0) -> dict[str, np.ndarray]:
    """Sub-controller inputs (N, 3) per loop, from ``n`` plant states (see the module doc)."""
    import torch

    from sitl_plant.torch_model import TorchFullModel

    loops = cfg.loops
    # the moving reference: speed up to 18 m/s along a random horizontal heading
    heading = rng.uniform(-math.pi, math.pi, n)
    speed = rng.uniform(0.0, cfg.max_speed_mps, n) * (rng.random(n) < 0.7)
    v_ref = np.stack([speed * np.cos(heading), speed * np.sin(heading),
                      rng.uniform(-1.0, 1.0, n)], axis=1)
    e_p = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n),
                           rng.uniform(-1.5, 1.5, n)])
    vel = v_ref + np.column_stack([rng.uniform(-4, 4, n), rng.uniform(-4, 4, n),
                                   rng.uniform(-2, 2, n)])
    roll = rng.uniform(-math.pi / 4, math.pi / 4, n)
    pitch = rng.uniform(-math.pi / 4, math.pi / 4, n)
    yaw = rng.uniform(-math.pi, math.pi, n)
    q = euler_to_quat(np.stack([roll, pitch, yaw], axis=-1))
    rates = np.column_stack([rng.uniform(-3, 3, n), rng.uniform(-3, 3, n),
                             rng.uniform(-1.5, 1.5, n)])
    omega = params.hover_speed_rad_s + rng.uniform(-60, 60, (n, 4))
    volts = params.steady_voltage_v(omega) + rng.uniform(-1.0, 1.0, (n, 4))
    if outdoor:
        w_dir = rng.uniform(-math.pi, math.pi, n)
        w_speed = rng.uniform(0.0, max_wind_mps, n)
        wind = np.column_stack([w_speed * np.cos(w_dir), w_speed * np.sin(w_dir),
                                rng.uniform(-1.0, 1.0, n)])
    else:
        wind = np.zeros((n, 3))
    x = np.concatenate([np.zeros((n, 3)), vel, q, rates, omega], axis=1)
    model = TorchFullModel(params)
    with torch.no_grad():
        xdot = model.derivative(torch.tensor(x), torch.tensor(volts),
                                torch.tensor(wind)).numpy()
    acc_down = xdot[:, 5]
    # desired attitudes within pi/4 of level, heading near the present one
    q_des = euler_to_quat(np.stack([rng.uniform(-math.pi / 4, math.pi / 4, n),
                                    rng.uniform(-math.pi / 4, math.pi / 4, n),
                                    yaw + rng.uniform(-math.pi / 2, math.pi / 2, n)], axis=-1))
    e_att = attitude_error(q, q_des)

    def integral(name: str) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, n) * loops[name].i_max

    e_v = v_ref - vel
    vz_err = rng.uniform(-2.0, 2.0, n)  # vertical-velocity demand minus velocity
    out = {
        "north": np.column_stack([e_p[:, 0], e_v[:, 0], integral("north")]),
        "east": np.column_stack([e_p[:, 1], e_v[:, 1], integral("east")]),
        "down": np.column_stack([e_p[:, 2], e_v[:, 2], integral("down")]),
        # up-velocity error and its rate (= the plant's downward acceleration, demand held)
        "throttle": np.column_stack([-vz_err, acc_down, integral("throttle")]),
    }
    for k, name in enumerate(("roll", "pitch", "yaw")):
        out[name] = np.column_stack([e_att[:, k], -rates[:, k], integral(name)])
    if cfg.onboard_loops:
        # the on-board attitude loop (drawn last: the ground sets above do not change): the
        # same attitude errors, body rates twice as wide (a loop three times as fast swings
        # faster), the on-board loops' integral ranges
        rates_ob = np.column_stack([rng.uniform(-6, 6, n), rng.uniform(-6, 6, n),
                                    rng.uniform(-3, 3, n)])
        for k, name in enumerate(ONBOARD_LOOPS):
            i_ob = rng.uniform(-1.0, 1.0, n) * cfg.onboard_loops[name].i_max
            out[ONBOARD_PREFIX + name] = np.column_stack([e_att[:, k], -rates_ob[:, k], i_ob])
    return out


ONBOARD_PREFIX = "onboard_"


def trained_loops(cfg: HierarchyConfig) -> tuple[str, ...]:
    """The networks ``train_controller`` trains: the seven of ``LOOPS``, then the on-board
    roll / pitch / yaw (``onboard_roll`` ...) when the config has an ``onboard:`` section."""
    extra = tuple(ONBOARD_PREFIX + n for n in ONBOARD_LOOPS) if cfg.onboard_loops else ()
    return LOOPS + extra


def _spec(cfg: HierarchyConfig, name: str) -> LoopSpec:
    if name.startswith(ONBOARD_PREFIX):
        return cfg.onboard_loops[name[len(ONBOARD_PREFIX):]]
    return cfg.loops[name]


def _targets(cfg: HierarchyConfig, name: str, x: np.ndarray) -> np.ndarray:
    return loop_law_output(_spec(cfg, name), x)


# ---- training ------------------------------------------------------------------------------------
@dataclass
class TrainedController:
    groups: dict[str, AnfisGroup]
    report: dict
    results: dict  # loop -> fnn.anfis.TrainResult


def _input_scale(cfg: HierarchyConfig, name: str) -> np.ndarray:
    s = _spec(cfg, name)
    return np.array([s.e_scale, s.e_dot_scale, s.i_scale])


def train_controller(cfg: HierarchyConfig | None = None, opts: TrainOptions | None = None,
                     params: VehicleParams | None = None, progress=None) -> TrainedController:
    """Generate the data sets and train the seven sub-controllers.  ``progress(name, k, n)``
    is called after each network (for the CLI's progress bar)."""
    from fnn.anfis import AnfisSpec, TrainConfig, torch_threads, train_anfis

    cfg = cfg if cfg is not None else load_config()
    opts = opts if opts is not None else TrainOptions.from_config(cfg)
    params = params if params is not None else load_vehicle()
    seeds = np.random.SeedSequence(opts.seed).spawn(3)
    t0 = time.perf_counter()
    with torch_threads(1):
        indoor = plant_samples(opts.samples_per_set, False, cfg, params,
                               np.random.default_rng(seeds[0]), opts.max_wind_mps)
        outdoor = plant_samples(opts.samples_per_set, True, cfg, params,
                                np.random.default_rng(seeds[1]), opts.max_wind_mps)
    t_data = time.perf_counter() - t0
    split_rng = np.random.default_rng(seeds[2])
    results, per_loop = {}, {}
    names = trained_loops(cfg)
    for k, name in enumerate(names):
        x = np.concatenate([indoor[name], outdoor[name]])
        y = _targets(cfg, name, x)
        scale = _input_scale(cfg, name)
        z = x / scale
        lim = _spec(cfg, name).out_max
        # input ranges spanning the bulk of the data (the terms' initial spread)
        ranges = tuple((float(np.percentile(z[:, i], 2)), float(np.percentile(z[:, i], 98)))
                       for i in range(3))
        spec = AnfisSpec(input_ranges=ranges, n_mfs=opts.n_mfs, output_range=(-lim, lim))
        tc = TrainConfig(max_epochs=opts.max_epochs, gd_steps_per_epoch=opts.gd_steps_per_epoch,
                         learning_rate=opts.learning_rate, patience=opts.patience,
                         seed=opts.seed + k)
        t1 = time.perf_counter()
        res = train_anfis(z, y, spec, tc, rng=np.random.default_rng(split_rng.integers(2**63)))
        results[name] = res
        per_loop[name] = {
            "samples": int(len(y)), "indoor": int(len(indoor[name])),
            "outdoor": int(len(outdoor[name])), "rules": res.net.n_rules,
            "epochs": len(res.curves["train"]), "best_epoch": res.best_epoch,
            "mse": res.mse, "rms_over_range": math.sqrt(res.mse["validation"]) / lim,
            "seconds": round(time.perf_counter() - t1, 3),
        }
        if progress is not None:
            progress(name, k + 1, len(names))
    members = {g: LOOPS[sl] for g, sl in GROUPS.items()}
    if cfg.onboard_loops:
        members[ONBOARD_GROUP] = tuple(ONBOARD_PREFIX + n for n in ONBOARD_LOOPS)
    groups = {}
    for gname, names in members.items():
        ps = [results[n].net.numpy_params() for n in names]
        groups[gname] = AnfisGroup(
            centres=np.stack([p["centres"] for p in ps]),
            sigmas=np.stack([p["sigmas"] for p in ps]),
            rule_index=ps[0]["rule_index"],
            consequents=np.stack([p["consequents"] for p in ps]),
            output_range=np.stack([p["output_range"] for p in ps]),
            input_scale=np.stack([_input_scale(cfg, n) for n in names]),
        )
    report = {
        "what": "imitation of the model-based teacher (fnn.hierarchy.TeacherLaws) on inputs "
                "generated from plant states (indoor: still air; outdoor: wind <= "
                f"{opts.max_wind_mps:g} m/s, any direction)",
        "options": {k: getattr(opts, k) for k in TrainOptions.__dataclass_fields__},
        "data_seconds": round(t_data, 3),
        "total_seconds": round(time.perf_counter() - t0, 3),
        "loops": per_loop,
        "attitude_loops": list(ATTITUDE_LOOPS),
        "onboard_loops": [n for n in names if n.startswith(ONBOARD_PREFIX)],
    }
    return TrainedController(groups=groups, report=report, results=results)


def save_weights(groups: dict[str, AnfisGroup], path: str | Path, extra: dict | None = None
                 ) -> Path:
    """The run-time weights file (npz, no pickles): every group's arrays + a format tag."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"format": np.array(WEIGHTS_FORMAT), "loops": np.array(LOOPS)}
    for name, g in groups.items():
        arrays.update(g.to_arrays(name))
    for k, v in (extra or {}).items():
        arrays[k] = np.asarray(v)
    with p.open("wb") as fh:
        np.savez(fh, **arrays)
    return p


def write_training_outputs(trained: TrainedController, out_dir: str | Path) -> dict[str, Path]:
    """controller.npz, learning curves (JSON + PNG per loop) and report.json in ``out_dir``."""
    from fnn.anfis import save_learning_curves

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"weights": save_weights(trained.groups, out / "controller.npz")}
    for name, res in trained.results.items():
        save_learning_curves(res, out / f"curves_{name}.json", out / f"curves_{name}.png",
                             title=name.capitalize())
    paths["report"] = out / "report.json"
    paths["report"].write_text(json.dumps(trained.report, indent=1))
    return paths
