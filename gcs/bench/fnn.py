"""Fuzzy inference speed: the Table 7-1 (7 x 7, 49-rule) system through the vectorised numpy
path (Mamdani and Sugeno) and through scikit-fuzzy's control API, measured side by side in one
process.  Each figure is the median of per-call timings (``perf_counter`` measures the benchmark
only; it is not a simulation clock).  The inputs cycle through a fixed set of points drawn from a
seeded Generator, the same for every method, and no point is timed twice: skfuzzy's simulation
keeps its default result cache (``cache=True``), which returns stored results for repeated
inputs -- cycling through a few points would time cache hits, not inference.

``"hierarchy"``: one 50 Hz step of the whole fuzzy-neural controller (``bench_hierarchy``; the
compiled whole-step path, ``fnn.kernels._fused_step``), the same steps on its Python reference
path (``python_reference``), and its seven networks alone (``networks_only``, three batched
compiled calls).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from fnn.fuzzy_infer import FuzzyAdjuster, skfuzzy_compute


def _per_call_us(fn, points, calls: int) -> dict:
    fn(*points[-1])  # warm-up (a point not timed)
    times = []
    for k in range(calls):
        e, d = points[k]
        t0 = time.perf_counter()
        fn(e, d)
        times.append((time.perf_counter() - t0) * 1e6)
    times.sort()
    return {"median_us": statistics.median(times), "p99_us": times[int(0.99 * (len(times) - 1))],
            "calls": calls}


def bench_fnn(calls: int = 2000, skfuzzy_calls: int = 100, n_points: int = 201,
              seed: int = 0) -> dict:
    adj = FuzzyAdjuster.from_table()
    rng = np.random.default_rng(seed)
    n = max(calls, skfuzzy_calls) + 1
    points = list(zip(rng.uniform(-1, 1, n), rng.uniform(-3, 3, n), strict=True))
    sim = adj.skfuzzy_simulation(n_points=n_points)
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # skfuzzy's numpy deprecation warnings, per call
        sk = _per_call_us(lambda e, d: skfuzzy_compute(sim, e, d), points, skfuzzy_calls)
    mam = _per_call_us(lambda e, d: adj.mamdani(e, d, n_points=n_points), points, calls)
    sug = _per_call_us(adj.sugeno, points, calls)
    # batched: many (e, ė) pairs in one call (e.g. a training set, or many vehicles)
    big_e, big_d = rng.uniform(-1, 1, 10_000), rng.uniform(-3, 3, 10_000)
    batch = {}
    for name, fn in (("mamdani", lambda: adj.mamdani(big_e, big_d, n_points=n_points)),
                     ("sugeno", lambda: adj.sugeno(big_e, big_d))):
        fn()
        reps = []
        for _ in range(3):
            t0 = time.perf_counter()
            fn()
            reps.append((time.perf_counter() - t0) * 1e6 / len(big_e))
        batch[name] = statistics.median(reps)
    return {
        "system": "table_7_1: 2 inputs x 7 terms, 49 rules, Mamdani min/max/centroid",
        "universe_points": n_points,
        "single_call": {"numpy_mamdani": mam, "numpy_sugeno": sug, "skfuzzy_control": sk},
        "ratio_skfuzzy_over_numpy_mamdani": sk["median_us"] / mam["median_us"],
        "ratio_skfuzzy_over_numpy_sugeno": sk["median_us"] / sug["median_us"],
        "batched_10000_us_per_point": batch,
        "hierarchy": bench_hierarchy(calls=calls, seed=seed),
    }


def _step_times(ctrl, states, target, calls: int) -> list[float]:
    """Sorted per-step timings (µs) of ``ctrl.update`` over ``states`` (the last one warms up)."""
    ctrl.update(0.0, states[-1], target)
    times = []
    for k in range(calls):
        t0 = time.perf_counter()
        ctrl.update(0.02 * (k + 1), states[k], target)
        times.append((time.perf_counter() - t0) * 1e6)
    times.sort()
    return times


def bench_hierarchy(calls: int = 2000, seed: int = 0) -> dict:
    """One 50 Hz step of the whole fuzzy-neural hierarchy (``offboard-motors``: position ->
    throttle -> roll/pitch/yaw networks -> mixer -> lead, with the Table 7-1 adaptation), on
    the shipped weights, over states drawn from a seeded Generator."""
    from core.estimate import StateEstimate
    from core.setpoints import PositionTarget
    from core.vehicle import load_vehicle
    from fnn.flight import make_fnn_controller
    from sitl_plant.plant import make_model

    ctrl = make_fnn_controller(make_model("full"), load_vehicle(), "offboard-motors", adapt=True)
    rng = np.random.default_rng(seed)
    target = PositionTarget(np.array([0.0, 0.0, -1.0]), np.array([3.5, 0.0, 0.0]), 0.0,
                            np.zeros(3))
    states = [StateEstimate(0.0, position_ned_m=rng.normal(0, 0.2, 3) + [0, 0, -1],
                            velocity_ned_mps=rng.normal(0, 0.3, 3) + [3.5, 0, 0],
                            rates_frd_rad_s=rng.normal(0, 0.2, 3)) for _ in range(calls + 1)]
    times = _step_times(ctrl, states, target, calls)
    # the same steps on the Python path (the compiled path's reference), for comparison
    ref = make_fnn_controller(make_model("full"), load_vehicle(), "offboard-motors", adapt=True)
    ref.fast_path = False
    ref_times = _step_times(ref, states, target, calls)
    laws = ctrl.laws
    xs = rng.normal(0, 0.5, (calls, 7, 3))
    net_times = []
    for k in range(calls):
        x = xs[k]
        t0 = time.perf_counter()
        laws.position(x[:3])
        laws.throttle(x[3:4])
        laws.rotation(x[4:])
        net_times.append((time.perf_counter() - t0) * 1e6)
    net_times.sort()
    n_rules = sum(g.rule_index.shape[0] * g.centres.shape[0] for g in ctrl.groups.values())
    return {"median_us": statistics.median(times), "p99_us": times[int(0.99 * (calls - 1))],
            "networks_only": {"median_us": statistics.median(net_times),
                              "p99_us": net_times[int(0.99 * (calls - 1))]},
            "python_reference": {"median_us": statistics.median(ref_times),
                                 "p99_us": ref_times[int(0.99 * (calls - 1))]},
            "calls": calls, "sub_controllers": 7, "rules_total": int(n_rules),
            "target_median_us": 50.0}
