"""One optimiser, one budget, one stability constraint for every tuned controller (issue 11).

``gcs train`` tunes ``pid-tuned`` (the PID cascade's gains) and the fuzzy-neural hierarchy (its
sub-controllers' surfaces) through the *same* pieces, all here:

* a :class:`Parametrisation` maps a vector ``u`` (normalised: 0 is the starting design, one unit
  is a factor ``exp(step)`` on a gain, or ``step`` on a shape coefficient) to a controller
  design; :class:`PidParametrisation` to a ``fnn.pid.PidConfig``, :class:`FnnParametrisation`
  to a ``fnn.hierarchy.HierarchyConfig`` whose loops carry gains, saturations and
  error-dependent gains (``LoopSpec.kp_shape``/``kd_shape``: the learnt surface may be
  nonlinear) and to the networks that realise it (:func:`fit_networks`);
* :func:`stability_margins`: every loop's phase margin at the nominal 40 ms round trip from the
  linear models (``fnn.pid.loop_margins`` / ``fnn.linear.fnn_loop_open_responses`` on the
  networks' own Jacobians), in both modes; the constraint is ``min >= MIN_PHASE_MARGIN_DEG``;
* :func:`es_minimise`: an antithetic evolution strategy with centred-rank weights (common random
  numbers: every candidate of a generation flies the same scenarios), a candidate breaking the
  constraint is not flown and costs ``INFEASIBLE_COST`` plus its shortfall.

The roll-outs themselves (``gcs.flight.run.fly`` on the scenario pool) are the caller's
(``gcs`` side); this module is numpy only.

Networks of the fuzzy-neural candidates: 7 Gaussian terms per input (BN ... BP, evenly spread,
neighbours crossing at 0.5: the thesis's structure), 343 first-order TSK rules per network; the
consequents are the least-squares solution for the candidate's surface (the hybrid rule's
first half, in the pre-tanh domain, on a fixed sample of each loop's input box), computed as a
fixed projection, so a candidate costs a matrix product.  The final networks are trained by
the full hybrid rule (least squares + gradient on the premises, ``fnn.train``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from core.modes import ControlMode
from core.vehicle import VehicleParams
from fnn.flight import SURFACE_FIELDS, SURFACE_KEY, surfaces_from_file
from fnn.hierarchy import AnfisGroup, HierarchyConfig, LoopSpec, loop_law_output
from fnn.loops import GROUPS, LOOPS

#: the constraint every tuned controller meets: every loop's phase margin at the nominal round
#: trip, both modes
MIN_PHASE_MARGIN_DEG = 30.0
NOMINAL_ROUND_TRIP_S = 0.040
INFEASIBLE_COST = 100.0
#: terms per input of the controller networks (the thesis's BN ... BP)
N_MFS = 7



@dataclass(frozen=True)
class Param:
    """One tuned number: where it lives, its start, its step and bounds; ``log``: a gain
    (multiplied by ``exp(step u)``), else additive (``start + step u``)."""

    name: str
    start: float
    step: float
    lo: float
    hi: float
    log: bool = True

    def value(self, u: float) -> float:
        v = self.start * math.exp(self.step * u) if self.log else self.start + self.step * u
        return min(max(v, self.lo), self.hi)


class Parametrisation:
    params: tuple[Param, ...]

    @property
    def dim(self) -> int:
        return len(self.params)

    def values(self, u: np.ndarray) -> dict[str, float]:
        return {p.name: p.value(float(x)) for p, x in zip(self.params, u, strict=True)}


# ---- the PID ---------------------------------------------------------------------------------
#: (dotted field of the offboard_motors cascade, step, lo, hi)
_PID_FIELDS = (
    ("position.kp_horizontal_1_s", 0.3, 0.1, 5.0),
    ("position.kp_vertical_1_s", 0.3, 0.2, 5.0),
    ("velocity.kp_horizontal_1_s", 0.3, 0.2, 10.0),
    ("velocity.ki_horizontal_1_s2", 0.4, 0.01, 5.0),
    ("velocity.max_integrated_error_horizontal_mps", 0.4, 0.02, 3.0),
    ("velocity.kp_vertical_1_s", 0.3, 0.5, 20.0),
    ("velocity.ki_vertical_1_s2", 0.4, 0.05, 20.0),
    ("attitude.kp_roll_pitch_1_s", 0.3, 0.5, 20.0),
    ("rate.kp_roll_pitch_1_s", 0.3, 1.0, 40.0),
    ("rate.ki_roll_pitch_1_s2", 0.4, 0.1, 40.0),
)


def _get(obj, dotted: str):
    for part in dotted.split("."):
        obj = getattr(obj, part)
    return obj


def _set(obj, dotted: str, value):
    head, _, rest = dotted.partition(".")
    if not rest:
        return replace(obj, **{head: value})
    return replace(obj, **{head: _set(getattr(obj, head), rest, value)})


class PidParametrisation(Parametrisation):
    """The ground PID cascade of ``offboard-motors``; the tuned position and velocity stages
    also fly ``offboard-attitude`` (as the fuzzy-neural hierarchy's ground loops do in both
    modes; the vehicle's on-board loops are not tuned)."""

    kind = "pid"

    def __init__(self, base) -> None:
        self.base = base
        self.params = tuple(Param(f, float(_get(base.offboard_motors, f)), s, lo, hi)
                            for f, s, lo, hi in _PID_FIELDS)

    #: a field's exponent under a bandwidth scaling by lambda: every stage of the cascade is a
    #: first-order loop around its inner ones (crossover ~ its kp), so kp x lambda, the PI
    #: zero ki / kp x lambda (ki x lambda²); the integral's error clip is not a bandwidth
    BANDWIDTH_EXPONENTS = {"kp": 1, "ki": 2, "max": 0}

    def bandwidth_scaled(self, lam: float) -> np.ndarray:
        """The ``u`` step that scales every tuned loop's bandwidth by ``lam``."""
        u = np.zeros(self.dim)
        for i, p in enumerate(self.params):
            e = self.BANDWIDTH_EXPONENTS[p.name.rsplit(".", 1)[1].split("_")[0]]
            u[i] = e * math.log(lam) / p.step
        return u

    def design(self, u: np.ndarray):
        cascade = self.base.offboard_motors
        for name, v in self.values(u).items():
            cascade = _set(cascade, name, v)
        att = self.base.offboard_attitude
        att = replace(att, position=cascade.position,
                      velocity=replace(cascade.velocity,
                                       max_tilt_deg=att.velocity.max_tilt_deg))
        return replace(self.base, offboard_motors=cascade, offboard_attitude=att)


def pid_margins(config, params: VehicleParams, delay_s: float = NOMINAL_ROUND_TRIP_S,
                w: np.ndarray | None = None) -> dict[str, dict[str, float]]:
    """``{mode: {loop: phase margin deg}}`` of a PID design: its own loops
    (``fnn.pid.loop_open_responses``, as ``fnn.pid.loop_margins``) and the link break points
    every tuned controller shares (``fnn.pid.actuator_open_responses``), on the frequency grid
    ``w`` (default the full one)."""
    from fnn.pid import _W, _margins, actuator_open_responses, loop_open_responses

    w = _W if w is None else w
    out = {}
    for mode, gains, inner in ((ControlMode.OFFBOARD_MOTORS, config.offboard_motors, None),
                               (ControlMode.OFFBOARD_ATTITUDE, config.offboard_attitude,
                                config.onboard)):
        resp = dict(loop_open_responses(gains, params, delay_s, inner=inner, w=w))
        resp.update(actuator_open_responses(gains, params, delay_s, inner=inner, w=w))
        out[str(mode)] = {k: _margins(v, w).phase_margin_deg for k, v in resp.items()}
    return out


# ---- the fuzzy-neural hierarchy -----------------------------------------------------------------
#: (loops sharing the numbers, field, step, lo, hi, log)
_FNN_FIELDS = (
    (("north", "east"), "kp", 0.3, 0.2, 10.0, True),
    (("north", "east"), "kd", 0.3, 0.2, 10.0, True),
    (("north", "east"), "ki", 0.4, 0.01, 5.0, True),
    (("north", "east"), "out_max", 0.2, 2.0, 8.0, True),
    (("north", "east"), "kp_shape", 0.5, -0.8, 3.0, False),
    (("north", "east"), "kd_shape", 0.5, -0.8, 3.0, False),
    (("down",), "kp", 0.3, 0.2, 5.0, True),
    (("down",), "ki", 0.4, 0.01, 5.0, True),
    (("throttle",), "kp", 0.3, 0.5, 20.0, True),
    (("throttle",), "ki", 0.4, 0.05, 20.0, True),
    (("roll", "pitch"), "kp", 0.3, 2.0, 100.0, True),
    (("roll", "pitch"), "kd", 0.3, 1.0, 30.0, True),
    (("roll", "pitch"), "ki", 0.4, 0.1, 50.0, True),
    (("roll", "pitch"), "kp_shape", 0.5, -0.8, 3.0, False),
)


class FnnParametrisation(Parametrisation):
    """The ground sub-controllers' surfaces (gains, output saturation, error-dependent gains);
    north/east and roll/pitch share their numbers (the vehicle is symmetric), yaw is not
    tuned.  Starts from ``base`` (the imitation teacher of ``configs/fnn/controller.yaml``)."""

    kind = "fnn"

    def __init__(self, base: HierarchyConfig) -> None:
        self.base = base
        self.fields = _FNN_FIELDS
        self.params = tuple(
            Param(f"{'/'.join(loops)}.{f}", float(getattr(base.loops[loops[0]], f)), s, lo, hi,
                  lg) for loops, f, s, lo, hi, lg in _FNN_FIELDS)

    #: a loop's gains under a bandwidth scaling by lambda: (kp, kd, ki) exponents -- the
    #: second-order loops (position on 1/s², attitude on 1/s²) keep their damping and
    #: integral ratio with kp x lambda², kd x lambda, ki x lambda³; the first-order ones (down,
    #: throttle on 1/s) kp x lambda, ki x lambda²
    BANDWIDTH_EXPONENTS = {"north/east": (2, 1, 3), "roll/pitch": (2, 1, 3), "down": (1, 0, 2),
                           "throttle": (1, 0, 2)}

    def bandwidth_scaled(self, lam: float) -> np.ndarray:
        """The ``u`` of the start with every tuned loop's bandwidth scaled by ``lam`` (gains as
        ``BANDWIDTH_EXPONENTS``; saturations and shapes unchanged)."""
        u = np.zeros(self.dim)
        for i, p in enumerate(self.params):
            loop, f = p.name.rsplit(".", 1)
            if f in ("kp", "kd", "ki") and p.log:
                e = self.BANDWIDTH_EXPONENTS[loop][("kp", "kd", "ki").index(f)]
                u[i] = e * math.log(lam) / p.step
        return u

    def design(self, u: np.ndarray) -> HierarchyConfig:
        loops = dict(self.base.loops)
        for (names, f, *_), v in zip(self.fields, self.values(u).values(), strict=True):
            for n in names:
                loops[n] = replace(loops[n], **{f: v})
        return replace(self.base, loops=loops)


def _grid_premises(n_mfs: int = N_MFS, lo: float = -2.0, hi: float = 2.0):
    c = np.linspace(lo, hi, n_mfs)
    h = (hi - lo) / (n_mfs - 1)
    sig = np.full(n_mfs, h / (2.0 * math.sqrt(2.0 * math.log(2.0))))
    return c, sig


@dataclass
class NetworkFitter:
    """Least-squares consequents for a surface on fixed premises (7 terms per input over
    ±2 input scales), one projection per loop computed once (``fit``: a matrix product)."""

    n_samples: int = 2000
    seed: int = 0
    ridge: float = 1e-6
    _proj: dict = field(default_factory=dict)
    _samples: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        c, sig = _grid_premises()
        self.centres = np.tile(c, (3, 1))
        self.sigmas = np.tile(sig, (3, 1))
        m = N_MFS
        self.rule_index = np.array([(i, j, k) for i in range(m) for j in range(m)
                                    for k in range(m)], dtype=np.int64)
        rng = np.random.default_rng(self.seed)
        # normalised inputs: the bulk inside the terms' span, a tail beyond it
        z = rng.uniform(-2.0, 2.0, (self.n_samples, 3))
        tail = rng.random(self.n_samples) < 0.15
        z[tail] *= rng.uniform(1.0, 3.0, (int(tail.sum()), 1))
        self.z = z
        self.design = self._design(z)
        a = self.design
        reg = a.T @ a + self.ridge * np.eye(a.shape[1])
        self.pinv = np.linalg.solve(reg, a.T)  # (R*4, N)

    def _design(self, z: np.ndarray) -> np.ndarray:
        d = z[:, :, None] - self.centres[None]
        log_mu = -d * d / (2.0 * self.sigmas[None] ** 2)
        log_w = log_mu[:, np.arange(3)[None, :], self.rule_index].sum(axis=2)
        log_w -= log_w.max(axis=1, keepdims=True)
        w = np.exp(log_w)
        w /= w.sum(axis=1, keepdims=True)
        xe = np.concatenate([z, np.ones((len(z), 1))], axis=1)
        return (w[:, :, None] * xe[:, None, :]).reshape(len(z), -1)

    def consequents(self, spec: LoopSpec) -> np.ndarray:
        scale = np.array([spec.e_scale, spec.e_dot_scale, spec.i_scale])
        y = loop_law_output(spec, self.z * scale)
        t = np.arctanh(np.clip(y / spec.out_max, -1 + 1e-6, 1 - 1e-6))
        return (self.pinv @ t).reshape(len(self.rule_index), 4)

    def group(self, cfg: HierarchyConfig, names: Sequence[str]) -> AnfisGroup:
        specs = [cfg.loops[n] for n in names]
        k = len(specs)
        return AnfisGroup(
            centres=np.tile(self.centres, (k, 1, 1)), sigmas=np.tile(self.sigmas, (k, 1, 1)),
            rule_index=self.rule_index,
            consequents=np.stack([self.consequents(s) for s in specs]),
            output_range=np.array([[-s.out_max, s.out_max] for s in specs]),
            input_scale=np.array([[s.e_scale, s.e_dot_scale, s.i_scale] for s in specs]))


def fit_networks(cfg: HierarchyConfig, fitter: NetworkFitter,
                 keep: dict[str, AnfisGroup] | None = None) -> dict[str, AnfisGroup]:
    """The three ground network groups for ``cfg``'s surfaces (``keep``: further groups, e.g.
    the on-board attitude networks, carried over)."""
    groups = {g: fitter.group(cfg, LOOPS[sl]) for g, sl in GROUPS.items()}
    for g, grp in (keep or {}).items():
        groups.setdefault(g, grp)
    return groups


def fnn_margins(groups: dict[str, AnfisGroup], cfg: HierarchyConfig, params: VehicleParams,
                delay_s: float = NOMINAL_ROUND_TRIP_S, adaptation=None
                ) -> dict[str, dict[str, float]]:
    """``{mode: {loop: phase margin deg}}`` of the hierarchy on ``groups`` (the networks' own
    Jacobians at rest, ``fnn.linear``): its own loops and the link break points every tuned
    controller shares (``fnn.linear.fnn_actuator_open_responses``); with ``adaptation`` (an
    ``fnn.adaptation.AdaptationConfig``) the smallest over the integral weights' box
    (``surface_margins``)."""
    from fnn.linear import hierarchy_gains

    return surface_margins(hierarchy_gains(groups), cfg, params, delay_s,
                           adaptation=adaptation)


def adaptation_corners(adaptation) -> list[dict[str, float]]:
    """The integral weights' settings whose margins bound the adaptive controller's: the
    corners of the box ``[w_min, w_max]`` of the loops that adapt.  The linear model couples
    no loops across axes, so the horizontal loops' two corners and the vertical pair's (down,
    throttle) four are covered by these four settings (north and east move together: the
    model has one horizontal axis)."""
    from fnn.loops import LOOPS

    names = [LOOPS[i] for i in adaptation.loops]
    lo, hi = adaptation.w_min, adaptation.w_max
    horizontal = [n for n in names if n in ("north", "east")]
    vertical = [n for n in names if n in ("down", "throttle")]
    other = [n for n in names if n not in horizontal + vertical]
    out = []
    for h, v in ((lo, (lo, lo)), (hi, (hi, hi)), (lo, (hi, lo)), (hi, (lo, hi))):
        c = {n: h for n in horizontal + other}
        c.update({n: v[i] for i, n in enumerate(("down", "throttle")) if n in vertical})
        out.append(c)
    return out


def surface_gains(cfg: HierarchyConfig) -> dict[str, np.ndarray]:
    """``{loop: (k_p, k_d, k_i)}`` of a configuration's laws at rest (the teacher's, or a
    tuned surface's), the on-board ones as ``onboard_<loop>``: what ``surface_margins`` takes
    (the networks fitted to them reproduce these as their Jacobians, ``fnn.linear``)."""
    gains = {n: np.array([s.kp, s.kd, s.ki]) for n, s in cfg.loops.items()}
    gains.update({f"onboard_{n}": np.array([s.kp, s.kd, s.ki])
                  for n, s in cfg.onboard_loops.items()})
    return gains


def surface_margins(gains: dict[str, np.ndarray], cfg: HierarchyConfig, params: VehicleParams,
                    delay_s: float = NOMINAL_ROUND_TRIP_S, w: np.ndarray | None = None,
                    ground_only: bool = False, adaptation=None) -> dict[str, dict[str, float]]:
    """``fnn_margins`` from loop gains ``{loop: (k_p, k_d, k_i)}`` (a network's Jacobian or a
    surface's own numbers), on the frequency grid ``w`` (default the full one);
    ``ground_only`` skips the vehicle's on-board loops (not constrained).  ``adaptation``:
    the on-line adaptation scales each adapting loop's ``k_i`` by its integral weight in
    ``[w_min, w_max]``; every loop's figure is then its smallest over
    ``adaptation_corners`` (what the adaptive controller can reach in flight)."""
    from fnn.linear import fnn_actuator_open_responses, fnn_loop_open_responses
    from fnn.pid import _W, _margins

    w = _W if w is None else w
    settings = [{}] if adaptation is None else adaptation_corners(adaptation)
    out: dict[str, dict[str, float]] = {}
    for weights in settings:
        g = dict(gains)
        for n, wk in weights.items():
            if n in g:
                g[n] = np.array([g[n][0], g[n][1], g[n][2] * wk])
        for mode in ControlMode:
            if mode == ControlMode.OFFBOARD_ATTITUDE and "onboard_roll" not in g:
                continue
            resp = dict(fnn_loop_open_responses(mode, g, cfg, params, delay_s, w=w))
            resp.update(fnn_actuator_open_responses(mode, g, cfg, params, delay_s, w=w,
                                                    stages=resp))
            m = out.setdefault(str(mode), {})
            for k, v in resp.items():
                if ground_only and k.startswith("onboard"):
                    continue
                pm = _margins(v, w).phase_margin_deg
                m[k] = pm if k not in m else min(m[k], pm)
    return out


def min_margin(margins: dict[str, dict[str, float]]) -> float:
    """The constraint's figure: the smallest phase margin of the ground loops (those tuned,
    the ones the link's round trip is in); the vehicle's own on-board loops (``onboard_*``: not
    tuned, no link inside) are reported but not constrained."""
    vals = [v for m in margins.values() for k, v in m.items() if not k.startswith("onboard")]
    return min((v if math.isfinite(v) else -180.0) for v in vals)


# ---- the optimiser -------------------------------------------------------------------------------
@dataclass(frozen=True)
class EsOptions:
    generations: int = 12
    pairs: int = 3              # antithetic pairs per generation (+ the mean itself)
    sigma: float = 0.6          # in normalised units
    learning_rate: float = 0.6  # mean step per generation, in units of sigma
    seed: int = 0


@dataclass
class EsResult:
    mean: np.ndarray
    history: list[dict]


def centred_ranks(x: np.ndarray) -> np.ndarray:
    r = np.empty(len(x))
    r[np.argsort(x, kind="stable")] = np.arange(len(x))
    return r / max(len(x) - 1, 1) - 0.5


def es_minimise(evaluate: Callable[[list[np.ndarray], int], list[float]], dim: int,
                opts: EsOptions, progress: Callable[[int, dict], None] | None = None
                ) -> EsResult:
    """Minimise ``evaluate(candidates, generation) -> costs`` (one call per generation: the
    mean first, then ``pairs`` antithetic pairs).  The mean moves along the centred-rank
    estimate of the descent direction; the returned mean is the last generation's."""
    rng = np.random.default_rng(opts.seed)
    mean = np.zeros(dim)
    history = []
    for g in range(opts.generations):
        eps = rng.standard_normal((opts.pairs, dim))
        cands = [mean.copy()]
        for e in eps:
            cands += [mean + opts.sigma * e, mean - opts.sigma * e]
        costs = np.asarray(evaluate(cands, g), float)
        r = centred_ranks(costs[1:])
        step = np.zeros(dim)
        for i, e in enumerate(eps):
            step += (r[2 * i] - r[2 * i + 1]) * e
        step /= opts.pairs
        rec = {"generation": g, "mean_cost": float(costs[0]),
               "best_cost": float(costs.min()), "candidates": len(cands),
               "mean_u": mean.round(4).tolist()}
        history.append(rec)
        if progress is not None:
            progress(g, rec)
        mean = mean - opts.learning_rate * opts.sigma * step
    return EsResult(mean=mean, history=history)


def dump_design(par: Parametrisation, u: np.ndarray) -> dict:
    """The tuned numbers, plain data (for the report)."""
    return {k: round(v, 6) for k, v in par.values(u).items()}


def asdict_loops(cfg: HierarchyConfig) -> dict:
    return {n: dataclasses.asdict(s) for n, s in cfg.loops.items()}


__all__ = ["SURFACE_FIELDS", "SURFACE_KEY", "surfaces_from_file", "EsOptions", "EsResult",
           "FnnParametrisation", "INFEASIBLE_COST",
           "MIN_PHASE_MARGIN_DEG", "NOMINAL_ROUND_TRIP_S", "NetworkFitter", "Param",
           "Parametrisation", "PidParametrisation", "asdict_loops", "centred_ranks",
           "dump_design", "es_minimise", "fit_networks", "fnn_margins", "min_margin",
           "pid_margins"]
