"""Closed-loop tuning on the training scenarios: ``pid-tuned`` and the fuzzy-neural hierarchy
through one harness (issue 11; the pieces are ``fnn.tuning``'s, the roll-outs
``gcs.flight.run.fly``).

Every candidate flies real roll-outs: the full plant with the chapter 6 thrust compensation,
the emulated link at the scenario's round trip, the ground estimator, sensor noise, the
scenario's unknown mass and weak motor (``fnn.scenarios``), lockstep.  The cost of a roll-out:

    J = cross_track_rms_m + 0.5 along_track_rms_m + altitude_rms_m
        + 0.02 effort_v + 0.002 max_tilt_deg + 5 crashed + 1 (not completed)

(``effort_v``: RMS of the tick-to-tick change of the four commanded voltages, V; a missing
figure counts 1 m).  A candidate's cost is the mean over the generation's scenarios, drawn from
the pool by the generation number (the same draws for every controller and candidate: common
random numbers).  A candidate whose linear model breaks the margin constraint is not flown.
Held-out check: the start and the result fly ``held_out`` scenarios drawn from another seed of
the same distribution (not the evaluation missions).
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fnn.scenarios import Scenario, ScenarioSpec, draw_scenarios, load_scenario_spec
from fnn.tuning import (
    INFEASIBLE_COST,
    MIN_PHASE_MARGIN_DEG,
    EsOptions,
    FnnParametrisation,
    NetworkFitter,
    PidParametrisation,
    dump_design,
    es_minimise,
    fit_networks,
    fnn_margins,
    min_margin,
    pid_margins,
    surface_gains,
    surface_margins,
)

CONTROLLERS = ("pid-tuned", "fnn")


def _search_grid() -> np.ndarray:
    from fnn.pid import _W

    return _W[::8]


#: the frequency grid of the feasibility search's margins (``FnnCandidates.margin``, 3 600
#: calls in ``restore_feasibility``): every 8th point of the constraint's 40 000-point grid
#: (``fnn.pid._W``), 7x cheaper; the figure differs by < 1e-3 deg and the restored start of
#: the shipped teacher is the same to the last bit (tests/test_closed_loop_training.py).  A
#: candidate's constraint is always checked on the full grid (``build``).
SEARCH_W = _search_grid()


@dataclass(frozen=True)
class Budget:
    """The optimiser's budget, the same for every controller."""

    generations: int = 20
    pairs: int = 4
    batch: int = 4          # scenarios per candidate per generation
    held_out: int = 4
    sigma: float = 0.4
    learning_rate: float = 0.6

    def rollouts(self) -> int:
        return self.generations * (2 * self.pairs + 1) * self.batch


FULL = Budget()
QUICK = Budget(generations=2, pairs=1, batch=2, held_out=2)


def rollout_cost(metrics: dict, effort_v: float) -> float:
    def g(k):
        v = metrics.get(k)
        return 1.0 if v is None or not math.isfinite(v) else float(v)

    return (g("cross_track_rms_m") + 0.5 * g("along_track_rms_m") + g("altitude_rms_m")
            + 0.02 * effort_v + 0.002 * float(metrics.get("max_tilt_deg") or 0.0)
            + 5.0 * bool(metrics.get("crashed")) + 1.0 * (not metrics.get("completed")))


@dataclass
class Harness:
    """Flies candidates on scenarios (mission files written once into a temporary folder)."""

    scenarios: list[Scenario]
    mode: str = "offboard-motors"
    compensated: bool = True
    _dir: tempfile.TemporaryDirectory = field(default_factory=tempfile.TemporaryDirectory)
    rollouts: int = 0

    def __post_init__(self) -> None:
        import yaml

        self.paths = {}
        for s in self.scenarios:
            p = Path(self._dir.name) / f"{s.name}.yaml"
            p.write_text(yaml.safe_dump(s.mission, sort_keys=False))
            self.paths[s.name] = p

    def fly(self, scenario: Scenario, factory: Callable, label: str = "pid-tuned"
            ) -> tuple[float, dict]:
        from gcs.flight.options import FlyOptions
        from gcs.flight.run import fly

        last: list = [None]
        steps: list[float] = []

        def on_tick(station, t_s):
            cmd = station.last_command
            if cmd is None or hasattr(cmd, "quaternion"):
                return
            v = np.asarray(cmd, float)
            if last[0] is not None:
                steps.append(float(np.sum((v - last[0]) ** 2)))
            last[0] = v

        opts = FlyOptions(mission=self.paths[scenario.name], controller=label,
                          controller_factory=factory, mode=self.mode, write_records=False,
                          seed=scenario.seed, latency_ms=scenario.latency_ms,
                          mass_scale=scenario.mass_scale,
                          motor_thrust_factor=scenario.motor_thrust_factor,
                          sensor_noise=scenario.sensor_noise, compensated=self.compensated,
                          on_tick=on_tick)
        m = fly(opts).metrics
        self.rollouts += 1
        effort = math.sqrt(sum(steps) / len(steps)) if steps else 0.0
        return rollout_cost(m, effort), m

    def close(self) -> None:
        """Remove the mission files."""
        self._dir.cleanup()

    def mean_cost(self, scenarios: list[Scenario], factory: Callable,
                  label: str = "pid-tuned") -> float:
        return float(np.mean([self.fly(s, factory, label)[0] for s in scenarios]))


# ---- the two controllers' candidates --------------------------------------------------------
def _cached_build(cands, u):
    """``cands._build(u)``, the last few designs remembered (the repair judges a design, then
    the ES flies the same one)."""
    key = np.asarray(u, float).tobytes()
    cache = cands.__dict__.setdefault("_builds", {})
    if key not in cache:
        if len(cache) >= 4:
            cache.pop(next(iter(cache)))
        cache[key] = cands._build(u)
    return cache[key]


class PidCandidates:
    name = "pid-tuned"
    label = "pid-tuned"

    def __init__(self, params) -> None:
        from fnn.pid import load_pid_config

        self.par = PidParametrisation(load_pid_config())
        self.params = params

    def build(self, u):
        return _cached_build(self, u)

    def _build(self, u):
        from fnn.pid import PidController

        cfg = self.par.design(u)
        margin = min_margin(pid_margins(cfg, self.params))

        def factory(model, nominal, mode):
            return PidController.for_model(model, nominal, mode, cfg)

        return factory, margin, cfg

    def margin(self, u, w: np.ndarray | None = None) -> float:
        """The constraint's figure on the frequency grid ``w`` (default ``SEARCH_W``)."""
        return min_margin(pid_margins(self.par.design(u), self.params,
                                      w=SEARCH_W if w is None else w))


class FnnCandidates:
    """The hierarchy as it ships (``--controller fnn``): its candidates fly **with the
    on-line adaptation**, and the constraint holds over the adaptation's reach (every loop's
    margin at the corners of the integral weights' box, ``fnn.tuning.adaptation_corners``) --
    a design stable at the trained weights whose integrators the adaptation can drive four
    times faster is not a stable controller."""

    name = "fnn"
    #: what the flights are labelled (the on-board loops follow it: ``--onboard auto``)
    label = "fnn"

    def __init__(self, params) -> None:
        from fnn.adaptation import AdaptationConfig
        from fnn.flight import DEFAULT_WEIGHTS, load_weights
        from fnn.hierarchy import load_config

        self.base = load_config()
        self.par = FnnParametrisation(self.base)
        self.params = params
        self.fitter = NetworkFitter()
        self.adaptation = AdaptationConfig.from_dict(self.base.adaptation)
        groups, _ = load_weights(DEFAULT_WEIGHTS)
        self.keep = {k: v for k, v in groups.items() if k.startswith("onboard")}

    def build(self, u):
        return _cached_build(self, u)

    def _build(self, u):
        from fnn.adaptation import FuzzyAdaptation
        from fnn.flight import FnnFlightController
        from fnn.loops import LOOPS

        cfg = self.par.design(u)
        groups = fit_networks(cfg, self.fitter, self.keep)
        margin = min_margin(fnn_margins(groups, cfg, self.params, adaptation=self.adaptation))
        adaptation = self.adaptation

        def factory(model, nominal, mode):
            return FnnFlightController(groups, cfg, nominal.for_plant(model), mode,
                                       FuzzyAdaptation(adaptation, len(LOOPS)), "fnn")

        return factory, margin, (cfg, groups)

    def margin(self, u, w: np.ndarray | None = None) -> float:
        """The constraint's figure from the surfaces' gains at rest (what the networks'
        Jacobians reproduce, to ~1e-3), without fitting networks; on the frequency grid ``w``
        (default ``SEARCH_W``; the vehicle's on-board loops, not constrained, are skipped)."""
        w = SEARCH_W if w is None else w
        cfg = self.par.design(u)
        return min_margin(surface_margins(surface_gains(cfg), cfg, self.params, w=w,
                                          ground_only=True,
                                          adaptation=self.adaptation))


def restore_feasibility(cands, margin_deg: float = MIN_PHASE_MARGIN_DEG + 5.0,
                        max_generations: int = 200, bandwidth_margin_deg: float | None = None
                        ) -> np.ndarray:
    """The nearest start meeting the margin constraint (no flights: the linear model only):
    a greedy random search on ``max(0, margin_deg - min margin) + 0.2 |u|²``; 0 when the
    design already meets it (the shipped PID).  The shipped teacher does not (attitude loop
    ~20 deg at 40 ms)."""
    def shortfall(u):
        return max(0.0, margin_deg - cands.margin(u))

    if shortfall(np.zeros(cands.par.dim)) == 0.0:
        return np.zeros(cands.par.dim)
    scale = getattr(cands.par, "bandwidth_scaled", None)
    if scale is not None and bandwidth_margin_deg is not None:
        # the whole hierarchy slowed by one factor (loops keep their damping and ratios): the
        # largest lambda <= 1 in steps of 0.01 that meets ``bandwidth_margin_deg``
        for lam in np.arange(1.0, 0.3, -0.01):
            u = scale(float(lam))
            if cands.margin(u) >= bandwidth_margin_deg:
                return u
    u = np.zeros(cands.par.dim)
    rng = np.random.default_rng(0)
    for _ in range(max_generations):
        eps = rng.standard_normal((8, cands.par.dim)) * 0.15
        trial = [u] + [u + e for e in eps] + [u - e for e in eps]
        costs = [shortfall(t) + 0.2 * float(t @ t) for t in trial]
        u = trial[int(np.argmin(costs))]
        if shortfall(u) == 0.0:
            break
    return u


#: the repair's target on the search figure (``margin``: the surfaces' own gains, every 8th
#: frequency): a little above the constraint.  The judged figure (``build``: the full grid, for
#: the hierarchy its fitted networks' Jacobians) can differ -- < 1e-3 deg for the PID, up to
#: ~2 deg for the networks -- so ``repair`` checks it last
REPAIR_MARGIN_DEG = MIN_PHASE_MARGIN_DEG + 0.1


def repair(cands, u: np.ndarray, margin_deg: float = REPAIR_MARGIN_DEG,
           lam_min: float = 0.2, coarse: float = 0.05, iterations: int = 5
           ) -> tuple[np.ndarray, float]:
    """A candidate made feasible by the same operator for every controller: every tuned
    loop's bandwidth scaled by one factor ``lam <= 1`` (``par.bandwidth_scaled``: ratios,
    damping, saturations and shapes kept).  ``lam`` walks down from 1 in steps of ``coarse``
    to the first design meeting ``margin_deg`` (the margin need not grow monotonically as the
    loops slow: the gains' bounds clip), then bisects between it and the step above.
    Returns ``(u', lam)``: ``lam`` 1 when ``u`` already meets it; ``(u, 0.0)`` when no ``lam``
    down to ``lam_min`` does (the candidate is then refused as infeasible).  The ES ranks a
    candidate by the cost of its repaired design."""
    if cands.margin(u) >= margin_deg:
        return u, 1.0
    scale = cands.par.bandwidth_scaled
    hi = 1.0
    for k in range(1, int(round((1.0 - lam_min) / coarse)) + 1):
        lo = 1.0 - k * coarse
        if cands.margin(u + scale(lo)) >= margin_deg:
            break
        hi = lo
    else:
        return u, 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        if cands.margin(u + scale(mid)) >= margin_deg:
            lo = mid
        else:
            hi = mid
    # the figure the candidate is judged by (``build``: the full grid; for the networks their
    # fitted Jacobians, within ~2 deg of the surfaces' own gains): a few more small steps
    for _ in range(10):
        if cands.build(u + scale(lo))[1] >= MIN_PHASE_MARGIN_DEG or lo - 0.01 < lam_min:
            break
        lo -= 0.01
    return u + scale(lo), lo


#: how an infeasible start is made feasible: "search" (a greedy random search on the linear
#: model to the constraint + 5 deg, ~2 min for the hierarchy with the adaptation's box),
#: "repair" (``repair``: the operator every candidate goes through, one bandwidth factor; the
#: hierarchy's start then flies a held-out cost of 3.52 against the search's 2.18 at the quick
#: budget: every loop slowed by ~0.6 where the attitude loop alone lacks margin) or
#: "bandwidth" (one factor, to the constraint + 3 deg)
RESTORE = "search"


def _candidates(kind: str, params):
    return PidCandidates(params) if kind == "pid-tuned" else FnnCandidates(params)


class _Rollouts:
    """The roll-outs of candidate designs ``u`` on scenarios, in this process (``workers``
    1) or spread over a pool of worker processes, each with its own candidates and harness
    (a flight is a pure function of its design and scenario, so the costs are the same to the
    last bit either way: tests/test_closed_loop_training.py)."""

    def __init__(self, kind: str, scenarios: list[Scenario], workers: int = 1) -> None:
        from core.vehicle import load_vehicle

        self.kind, self.workers, self.count = kind, max(1, int(workers)), 0
        self.cands = _candidates(kind, load_vehicle())
        self.by_name = {s.name: s for s in scenarios}
        self.harness = Harness(scenarios) if self.workers == 1 else None
        self._pool = None
        if self.workers > 1:
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(self.workers, initializer=_worker_init,
                                             initargs=(kind, scenarios))

    def costs(self, jobs: list[tuple[np.ndarray, Scenario]]) -> list[float]:
        """The cost of each ``(u, scenario)`` roll-out, in order."""
        self.count += len(jobs)
        if self._pool is None:
            built: dict[bytes, Callable] = {}
            out = []
            for u, s in jobs:
                key = np.asarray(u, float).tobytes()
                if key not in built:
                    built[key] = self.cands.build(u)[0]
                out.append(self.harness.fly(s, built[key], self.cands.label)[0])
            return out
        return list(self._pool.map(_worker_fly, [(np.asarray(u, float), s.name)
                                                 for u, s in jobs]))

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
        if self.harness is not None:
            self.harness.close()

    def __enter__(self) -> _Rollouts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


_WORKER: dict = {}


def _worker_init(kind: str, scenarios: list[Scenario]) -> None:
    from core.vehicle import load_vehicle

    _WORKER.update(cands=_candidates(kind, load_vehicle()), harness=Harness(scenarios),
                   scenarios={s.name: s for s in scenarios}, built={})


def _worker_fly(job: tuple[np.ndarray, str]) -> float:
    u, name = job
    cands, built = _WORKER["cands"], _WORKER["built"]
    key = u.tobytes()
    if key not in built:
        built.clear()  # one candidate's scenarios arrive together
        built[key] = cands.build(u)[0]
    return _WORKER["harness"].fly(_WORKER["scenarios"][name], built[key], cands.label)[0]


def tune(kind: str, budget: Budget, spec: ScenarioSpec | None = None,
         progress: Callable[[str, int, int, dict], None] | None = None,
         workers: int = 1) -> dict:
    """Tune ``kind`` (``pid-tuned`` or ``fnn``) on the scenario pool; returns the result
    (design, margins, learning curve, held-out costs).  ``workers``: processes flying the
    roll-outs (the result does not depend on it)."""
    spec = spec if spec is not None else load_scenario_spec()
    pool = draw_scenarios(spec, np.random.default_rng(spec.seed))
    held = draw_scenarios(spec, np.random.default_rng([spec.seed, 1000]), budget.held_out,
                          prefix="heldout")
    with _Rollouts(kind, pool + held, workers) as rollouts:
        return _tune(kind, budget, spec, progress, pool, held, rollouts)


def _tune(kind, budget, spec, progress, pool, held, rollouts: _Rollouts) -> dict:
    from core.vehicle import load_vehicle

    params = load_vehicle()
    cands = rollouts.cands
    t0 = time.perf_counter()

    def batch_for(generation: int) -> list[Scenario]:
        rng = np.random.default_rng([spec.seed, 7, generation])
        idx = rng.choice(len(pool), size=min(budget.batch, len(pool)), replace=False)
        return [pool[i] for i in idx]

    def mean_costs(us, scenarios) -> list[float]:
        c = rollouts.costs([(u, s) for u in us for s in scenarios])
        n = len(scenarios)
        return [float(np.mean(c[i * n:(i + 1) * n])) for i in range(len(us))]

    repaired_count = [0, 0]  # candidates repaired, candidates in all

    last_feasible_mean = [None]

    def evaluate(us, generation):
        batch = batch_for(generation)
        costs: list[float | None] = []
        feasible = []
        for i, u in enumerate(us):
            r, lam = repair(cands, u)
            repaired_count[0] += lam < 1.0
            repaired_count[1] += 1
            margin = cands.build(r)[1]
            if margin < MIN_PHASE_MARGIN_DEG:
                costs.append(INFEASIBLE_COST + (MIN_PHASE_MARGIN_DEG - margin))
            else:
                costs.append(None)
                feasible.append(r)
                if i == 0:  # the ES's mean comes first
                    last_feasible_mean[0] = r
        flown = iter(mean_costs(feasible, batch))
        return [next(flown) if c is None else c for c in costs]

    def on_gen(g, rec):
        rec["rollouts"] = rollouts.count
        rec["seconds"] = round(time.perf_counter() - t0, 1)
        if progress is not None:
            progress(kind, g + 1, budget.generations, rec)

    if RESTORE == "repair":
        start = repair(cands, np.zeros(cands.par.dim))[0]
    else:
        start = restore_feasibility(cands, bandwidth_margin_deg=MIN_PHASE_MARGIN_DEG + 3.0
                                    if RESTORE == "bandwidth" else None)
    if progress is not None:
        progress(kind, 0, budget.generations, {"mean_cost": float("nan"), "rollouts": 0})

    def shifted(us, generation):
        return evaluate([u + start for u in us], generation)

    es = es_minimise(shifted, cands.par.dim,
                     EsOptions(generations=budget.generations, pairs=budget.pairs,
                               sigma=budget.sigma, learning_rate=budget.learning_rate,
                               seed=spec.seed), on_gen)
    # the result: the final mean, repaired; if no bandwidth factor makes it feasible, the last
    # generation's mean that was (never an infeasible design)
    es.mean, final_lam = repair(cands, es.mean + start)
    if cands.build(es.mean)[1] < MIN_PHASE_MARGIN_DEG:
        es.mean = last_feasible_mean[0] if last_feasible_mean[0] is not None else start
        final_lam = None
    u0 = np.zeros(cands.par.dim)
    _, m0, _ = cands.build(u0)
    _, m1, d1 = cands.build(es.mean)
    _, ms_, _ = cands.build(start)
    designs = [u0, es.mean] + ([start] if start.any() else [])
    held_costs = mean_costs(designs, held)
    held_start, held_end = held_costs[0], held_costs[1]
    held_feasible = held_costs[2] if start.any() else held_start
    margins = (pid_margins(d1, params) if kind == "pid-tuned"
               else fnn_margins(d1[1], d1[0], params, adaptation=cands.adaptation))
    return {"controller": kind, "budget": budget.__dict__, "rollouts": rollouts.count,
            "seconds": round(time.perf_counter() - t0, 1), "history": es.history,
            "start_margin_deg": m0, "margin_deg": m1, "margins_deg": margins,
            "feasible": m1 >= MIN_PHASE_MARGIN_DEG,
            "held_out_cost": {"start": held_start, "feasible_start": held_feasible,
                              "tuned": held_end},
            "feasible_start_margin_deg": ms_,
            "repaired": {"candidates": repaired_count[0], "of": repaired_count[1],
                         "result_bandwidth_factor": final_lam},
            "design": dump_design(cands.par, es.mean), "u": es.mean.tolist(),
            "feasible_start_u": start.tolist(),
            "scenario_seed": spec.seed, "_design": d1}


def write_outputs(result: dict, out: Path) -> dict[str, Path]:
    """``pid-tuned.yaml`` (a PID gains file) or ``controller.npz`` (+ ``surfaces.json``), the
    learning curve (JSON + PNG) and ``report_<controller>.json``."""
    import dataclasses

    import yaml

    out.mkdir(parents=True, exist_ok=True)
    kind = result["controller"]
    design = result.pop("_design")
    paths: dict[str, Path] = {}
    if kind == "pid-tuned":
        p = out / "pid-tuned.yaml"
        head = ("# pid-tuned: the PID cascade's gains found by `gcs train` (gcs/tune.py: the "
                "ES over the\n# training scenarios of configs/train/scenarios.yaml, "
                f"seed {result['scenario_seed']}, the same budget and margin\n# constraint as "
                "the fuzzy-neural controller). Regenerate with `gcs train`.\n")
        p.write_text(head + yaml.safe_dump(dataclasses.asdict(design), sort_keys=False))
        paths["config"] = p
    else:
        from fnn.train import save_weights

        cfg, groups = design
        from fnn.flight import SURFACE_FIELDS, SURFACE_KEY
        from fnn.loops import LOOPS

        surf = np.array([[getattr(cfg.loops[n], f) for f in SURFACE_FIELDS] for n in LOOPS])
        paths["weights"] = save_weights(groups, out / "controller.npz", {SURFACE_KEY: surf})
        (out / "surfaces.json").write_text(json.dumps(
            {n: dataclasses.asdict(s) for n, s in cfg.loops.items()}, indent=1))
        paths["surfaces"] = out / "surfaces.json"
    name = kind.replace("-", "_")
    (out / f"curve_{name}.json").write_text(json.dumps(result["history"], indent=1))
    _plot_curve(result["history"], out / f"curve_{name}.png", kind)
    (out / f"report_{name}.json").write_text(json.dumps(result, indent=1, default=str))
    paths["report"] = out / f"report_{name}.json"
    return paths


def _plot_curve(history: list[dict], path: Path, title: str) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5, 3.2))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    g = [h["generation"] for h in history]
    ax.semilogy(g, [h["mean_cost"] for h in history], "o-", label="mean (its batch)")
    ax.semilogy(g, [h["best_cost"] for h in history], "s--", label="best candidate")
    ax.set_xlabel("generation")
    ax.set_ylabel("cost")
    ax.set_title(f"closed-loop tuning: {title}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def held_out_costs(files: dict[str, Path], count: int = FULL.held_out,
                   spec: ScenarioSpec | None = None) -> dict[str, dict]:
    """A shipped design's cost on the held-out scenarios (``count`` drawn as ``tune`` draws
    them: seed ``[spec.seed, 1000]``; the first ``FULL.held_out`` are ``tune``'s own): ``files``
    maps a label to a PID gains file (``.yaml``: flown as ``pid-tuned``) or a weights file
    (``.npz``: flown as ``fnn-static``, as the tuner flies its candidates).  Returns
    ``{label: {"mean": cost, "costs": [...]}}``."""
    from fnn.flight import make_fnn_controller
    from fnn.pid import PidController, load_pid_config

    spec = spec if spec is not None else load_scenario_spec()
    held = draw_scenarios(spec, np.random.default_rng([spec.seed, 1000]), count,
                          prefix="heldout")
    harness = Harness(held)
    out = {}
    for label, path in files.items():
        path = Path(path)
        if path.suffix == ".npz":
            def factory(model, nominal, mode, _p=path):
                return make_fnn_controller(model, nominal, mode, adapt=False, weights_file=_p)
            fly_label = "fnn-static"
        else:
            cfg = load_pid_config(path)

            def factory(model, nominal, mode, _c=cfg):
                return PidController.for_model(model, nominal, mode, _c)
            fly_label = "pid-tuned"
        costs = [harness.fly(s, factory, fly_label)[0] for s in held]
        out[label] = {"mean": float(np.mean(costs)), "costs": costs}
    return out


__all__ = ["FULL", "QUICK", "Budget", "Harness", "held_out_costs", "rollout_cost", "tune",
           "write_outputs"]

if __name__ == "__main__":  # pragma: no cover - a comparison aid (docs/FNN.md)
    import argparse

    ap = argparse.ArgumentParser(description="held-out cost of shipped designs "
                                 "(label=file.yaml|file.npz ...)")
    ap.add_argument("designs", nargs="+")
    ap.add_argument("--count", type=int, default=FULL.held_out)
    a = ap.parse_args()
    res = held_out_costs(dict(d.split("=", 1) for d in a.designs), a.count)
    print(json.dumps(res, indent=1))
