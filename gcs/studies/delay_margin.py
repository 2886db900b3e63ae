"""Delay margins: predicted from the linearised model, measured from a latency sweep.

*Predicted* (the seed's appendix F linearisation at hover, as built by
:func:`fnn.pid.loop_open_responses`: motor lag or the lead's closed-loop lag, inertia, the
zero-order hold of each loop's rate): for every loop that closes across the link, the delay
margin ``DM = PM / w_c`` with no link delay in the model.  A pure delay leaves ``|L(jw)|`` and so
``w_c`` unchanged and costs ``w_c tau`` of phase, so the round trip the loop tolerates is that
DM; the controller's limit is the smallest DM over its link loops.  In ``offboard-motors``
every loop (rate, attitude, velocity, position) crosses the link; in ``offboard-attitude`` only
the ground's velocity and position loops do (the on-board attitude/rate loops run at 250 Hz on
the vehicle).  The fuzzy-neural hierarchy gets the same treatment on its own loop structure,
linearised from its trained networks (``fnn.linear``; :func:`fnn_predicted_limit`).

*Measured* (a sweep over ``latency_ms``, the round trip): for each combination of the other
parameters (controller, mode, mission, jitter, prediction, …) the largest grid latency up to
which every run at every latency, and every seed, completed its mission without crashing; the
true limit lies between it and the next grid point (``first_failing_latency_ms``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from core.modes import ControllerName, ControlMode, PlantModel
from core.vehicle import VehicleParams, load_vehicle
from fnn.pid import (
    _W,
    LoopMargins,
    PidConfig,
    _margins,
    load_pid_config,
    loop_margins,
    loop_open_responses,
)

#: parameters that are not part of a "combination" of the measured table
_NOT_GROUPING = ("run_id", "latency_ms", "seed")


def link_loop_margins(mode: str, config: PidConfig | None = None,
                      params: VehicleParams | None = None, delay_s: float = 0.0,
                      motor_lag: bool = True) -> dict[str, LoopMargins]:
    """Margins of the PID loops of ``mode`` that close across the link (``delay_s`` of round
    trip in the model; 0 gives the full delay budget of each loop)."""
    config = config if config is not None else load_pid_config()
    params = params if params is not None else load_vehicle()
    if mode == ControlMode.OFFBOARD_MOTORS:
        return loop_margins(config.offboard_motors, params, delay_s, motor_lag)
    if mode == ControlMode.OFFBOARD_ATTITUDE:
        all_loops = loop_margins(config.offboard_attitude, params, delay_s, motor_lag,
                                 inner=config.onboard)
        return {k: v for k, v in all_loops.items() if not k.startswith("onboard_")}
    raise ValueError(f"unknown mode {mode!r}")


@dataclass(frozen=True)
class PredictedLimit:
    """The round-trip latency the linear model says a mode's PID cascade tolerates."""

    mode: str
    limiting_loop: str  # the loop whose phase margin runs out first
    crossover_rad_s: float  # of that loop, at zero link delay
    phase_margin_deg: float  # of that loop, at zero link delay
    delay_margin_ms: float  # PM / w_c of that loop at zero link delay
    max_round_trip_ms: float  # the link delay at which the first loop's margin reaches zero


def link_loop_responses(mode: str, config: PidConfig, params: VehicleParams, delay_s: float,
                        motor_lag: bool = True, predict: bool = False) -> dict:
    """Open-loop responses L(jw) of ``mode``'s link loops (``fnn.pid.loop_open_responses``).

    ``predict``: the ground estimator's forward prediction (``gcs/ground/estimator.py``): the
    position fed back is the delayed one plus the delayed velocity times the round trip, i.e. the
    position loops' feedback gains the lead ``1 + s delay_s`` (velocity is not predicted)."""
    if mode == ControlMode.OFFBOARD_MOTORS:
        gains = config.offboard_motors
        r = loop_open_responses(gains, params, delay_s, motor_lag)
    else:
        gains = config.offboard_attitude
        r = loop_open_responses(gains, params, delay_s, motor_lag, inner=config.onboard)
        r = {k: v for k, v in r.items() if not k.startswith("onboard_")}
    if predict and delay_s > 0:
        s = 1j * _W
        lead = 1.0 + s * delay_s
        pg = gains.position
        for pos, vel, kp in (("position_horizontal", "velocity_horizontal", pg.kp_horizontal_1_s),
                             ("position_vertical", "velocity_vertical", pg.kp_vertical_1_s)):
            t_vel = r[vel] / (1.0 + r[vel])
            r[pos] = kp * lead * t_vel / s
    return r


def _windings(responses: dict) -> dict[str, int]:
    """How many times ``1 + L(jw)`` turns about the origin for w over the model's grid.

    As the delay grows continuously from a stable cascade, a closed loop goes unstable exactly
    when ``1 + L`` passes through zero, which changes this count: unlike the phase margin at
    one crossover it also sees a loop lost through a resonance (several crossovers)."""
    out = {}
    for name, L in responses.items():
        ph = np.unwrap(np.angle(1.0 + L))
        out[name] = int(round((ph[-1] - ph[0]) / (2 * np.pi)))
    return out


def limit_from_responses(mode: str, responses: Callable[[float], dict], tol_ms: float = 0.05,
                         max_ms: float = 5000.0) -> PredictedLimit:
    """The first loop of ``responses(delay_s)`` (the link loops' L(jw) with ``delay_s`` of
    round trip in the model) to go unstable as the delay grows: bisection on the delay for a
    change of :func:`_windings`."""
    ref = _windings(responses(0.0))
    zero = {k: _margins(v) for k, v in responses(0.0).items()}
    if any(not (m.phase_margin_deg > 0) for m in zero.values()):
        raise ValueError(f"{mode}: the linear model has no phase margin even without delay")

    def changed(delay_s: float) -> str | None:
        w = _windings(responses(delay_s))
        return next((k for k in ref if w[k] != ref[k]), None)

    lo, hi = 0.0, max_ms / 1e3
    first = changed(hi)
    if first is None:
        lo = hi
    while hi - lo > tol_ms / 1e3:
        mid = 0.5 * (lo + hi)
        name = changed(mid)
        if name is None:
            lo = mid
        else:
            hi, first = mid, name
    if first is None:
        first = min(zero, key=lambda k: zero[k].delay_margin_s)
    m = zero[first]
    return PredictedLimit(mode, first, m.crossover_rad_s, m.phase_margin_deg,
                          m.delay_margin_s * 1e3, 0.5 * (lo + hi) * 1e3)


def predicted_limit(mode: str, config: PidConfig | None = None,
                    params: VehicleParams | None = None, motor_lag: bool = True,
                    tol_ms: float = 0.05, max_ms: float = 5000.0,
                    predict: bool = False) -> PredictedLimit:
    """The first link loop of ``mode``'s PID cascade to lose its phase margin as the round
    trip grows.

    In ``offboard-motors`` the link delay sits inside the rate loop and so inside every outer
    loop too: an outer loop's own ``PM / w_c`` (with no delay in its inner loops) is not its
    limit.  The delay is therefore raised in the whole model (bisection on ``delay_s``)
    until some loop's phase margin reaches zero.  For the innermost link loop that point is
    exactly its zero-delay ``PM / w_c``.  A loop counts as lost when ``1 + L`` crosses the
    origin (:func:`_windings`).  ``predict``: with the estimator's forward prediction in the
    model (:func:`link_loop_responses`)."""
    config = config if config is not None else load_pid_config()
    params = params if params is not None else load_vehicle()
    return limit_from_responses(
        mode, lambda d: link_loop_responses(mode, config, params, d, motor_lag, predict),
        tol_ms, max_ms)


def fnn_predicted_limit(mode: str, weights_file=None, params: VehicleParams | None = None,
                        motor_lag: bool = True, predict: bool = False) -> PredictedLimit:
    """The same for the fuzzy-neural hierarchy linearised at hover (``fnn.linear``: the trained
    networks' own gains; adaptation not modelled; ``predict``: the forward prediction's lead on
    the position errors)."""
    from fnn.flight import DEFAULT_WEIGHTS, load_weights
    from fnn.hierarchy import load_config
    from fnn.linear import fnn_loop_open_responses, hierarchy_gains

    params = params if params is not None else load_vehicle()
    cfg = load_config()
    gains = hierarchy_gains(load_weights(weights_file or DEFAULT_WEIGHTS)[0])

    def responses(delay_s: float) -> dict:
        r = fnn_loop_open_responses(mode, gains, cfg, params, delay_s, motor_lag,
                                    predict=predict)
        return {k: v for k, v in r.items() if not k.startswith("onboard_")}

    return limit_from_responses(mode, responses)


def delay_margin_table(modes: Sequence[str] = tuple(ControlMode),
                       config: PidConfig | None = None, params: VehicleParams | None = None,
                       motor_lag: bool = True) -> list[dict]:
    """One row per (mode, link loop): crossover, PM, GM, DM at zero link delay."""
    rows = []
    for mode in modes:
        for loop, m in link_loop_margins(mode, config, params, 0.0, motor_lag).items():
            rows.append({"mode": mode, "loop": loop, "crossover_rad_s": m.crossover_rad_s,
                         "phase_margin_deg": m.phase_margin_deg,
                         "gain_margin_db": m.gain_margin_db,
                         "delay_margin_ms": m.delay_margin_s * 1e3})
    return rows


@dataclass(frozen=True)
class MeasuredLimit:
    """The largest latency of the grid a combination still flies."""

    combination: dict  # every grouping parameter (controller, mode, mission, jitter_ms, …)
    max_flying_latency_ms: float | None  # None: fails even at the smallest latency
    first_failing_latency_ms: float | None  # None: flies at every latency of the grid
    latencies_ms: tuple[float, ...]
    runs: int


def _flies(row: dict) -> bool:
    return bool(row.get("completed")) and not bool(row.get("crashed")) \
        and row.get("error") is None


def measured_limits(rows: Iterable[dict], group_by: Sequence[str] | None = None
                    ) -> list[MeasuredLimit]:
    """Measured limits from result rows (``pyarrow.Table.to_pylist()`` of a sweep).

    ``group_by`` defaults to every parameter column that varies in ``rows`` except latency and
    seed (and the run id)."""
    rows = [r for r in rows if r.get("latency_ms") is not None]
    if not rows:
        return []
    if group_by is None:
        from gcs.studies.sweep import PARAM_NAMES

        cols = [c for c in rows[0] if c in PARAM_NAMES or c.startswith("motor_thrust_factor_")]
        group_by = [c for c in cols if c not in _NOT_GROUPING
                    and len({_key(r.get(c)) for r in rows}) > 1]
        for must in ("controller", "mode"):
            if must not in group_by:
                group_by.insert(0 if must == "controller" else 1, must)
    groups: dict[tuple, list[dict]] = {}
    for r in rows:
        groups.setdefault(tuple(_key(r.get(c)) for c in group_by), []).append(r)
    out = []
    for key in sorted(groups, key=lambda k: tuple(str(x) for x in k)):
        grp = groups[key]
        lats = sorted({float(r["latency_ms"]) for r in grp})
        ok_at = {lat: all(_flies(r) for r in grp if float(r["latency_ms"]) == lat)
                 for lat in lats}
        best = None
        first_bad = None
        for lat in lats:
            if not ok_at[lat]:
                first_bad = lat
                break
            best = lat
        out.append(MeasuredLimit(dict(zip(group_by, key, strict=True)), best, first_bad,
                                 tuple(lats), len(grp)))
    return out


def _key(v):
    return tuple(v) if isinstance(v, list) else v


def study_table(rows: Iterable[dict], config: PidConfig | None = None,
                params: VehicleParams | None = None) -> list[dict]:
    """Measured limits beside the linear model's prediction (the PID cascade's, or the
    fuzzy-neural hierarchy's linearised networks for fnn / fnn-static), one row per
    combination."""
    out = []
    cache: dict[tuple, PredictedLimit] = {}
    for m in measured_limits(rows):
        c = m.combination
        row = {**c, "max_flying_latency_ms": m.max_flying_latency_ms,
               "first_failing_latency_ms": m.first_failing_latency_ms, "runs": m.runs,
               "predicted_delay_margin_ms": None, "limiting_loop": None}
        ctrl = c.get("controller")
        if ctrl in tuple(ControllerName) and c.get("mode") is not None:
            plant = c.get("plant", PlantModel.FULL)
            # adaptation is not in the linear model
            model = "pid" if ctrl == ControllerName.PID else "fnn"
            pred = c.get("predict")
            pred = True if pred is None else bool(pred)  # the sweep's default
            k = (model, c["mode"], plant, pred)
            if k not in cache:
                lag = plant in (None, PlantModel.FULL)
                cache[k] = (predicted_limit(c["mode"], config, params, motor_lag=lag,
                                            predict=pred)
                            if model == "pid" else
                            fnn_predicted_limit(c["mode"], params=params, motor_lag=lag,
                                                predict=pred))
            p = cache[k]
            row["predicted_delay_margin_ms"] = p.max_round_trip_ms
            row["limiting_loop"] = p.limiting_loop
        out.append(row)
    return out


def _fmt(v, decimals: int = 0) -> str:
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float):
        return f"{v:.{decimals}f}" if math.isfinite(v) else "–"
    return str(v)


def study_table_markdown(table: Sequence[dict]) -> str:
    """The measured-vs-predicted table as Markdown."""
    if not table:
        return "(no latency sweep in these results)\n"
    fixed = ("max_flying_latency_ms", "first_failing_latency_ms", "runs",
             "predicted_delay_margin_ms", "limiting_loop")
    group = [k for k in table[0] if k not in fixed]
    head = group + ["flies up to (ms RTT)", "first failure (ms)", "predicted DM (ms)",
                    "limiting loop", "runs"]
    lines = ["| " + " | ".join(head) + " |", "|" + "|".join(
        ["---"] * len(group) + ["---:"] * 3 + ["---", "---:"]) + "|"]
    for r in table:
        cells = [_fmt(r[k], 1) for k in group] + [
            _fmt(r["max_flying_latency_ms"]), _fmt(r["first_failing_latency_ms"]),
            _fmt(r["predicted_delay_margin_ms"]), _fmt(r["limiting_loop"]), str(r["runs"])]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def delay_margin_markdown(rows: Sequence[dict]) -> str:
    """:func:`delay_margin_table` as Markdown."""
    lines = ["| mode | loop | w_c rad/s | PM deg | GM dB | DM ms |",
             "|---|---|---:|---:|---:|---:|"]
    for r in rows:
        lines.append(f"| {r['mode']} | {r['loop']} | {r['crossover_rad_s']:.2f} | "
                     f"{r['phase_margin_deg']:.1f} | {r['gain_margin_db']:.1f} | "
                     f"{r['delay_margin_ms']:.1f} |")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":  # pragma: no cover - a design aid
    print(delay_margin_markdown(delay_margin_table()))
    for mode in ControlMode:
        print(predicted_limit(mode))
