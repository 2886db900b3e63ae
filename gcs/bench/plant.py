"""Plant throughput: single-vehicle RK4 steps/s for both models, batched vehicle-steps/s.

Every timed run starts from the same representative state: a vehicle hovering at 1 m with a
small differential input, reset before each run (a long run would drift away from hover and
eventually rest on the ground, where the ground damping drives velocities into subnormal
numbers and the arithmetic slows ~10x: not what a flying vehicle costs).  Runs are kept short
enough (<= 2 s of simulated time) that the vehicle stays near hover.  Each figure is the
median of ``repeats`` timed runs taken side by side in one process, after a warm-up run
(compilation).  ``perf_counter`` here measures the benchmark; it is not a simulation clock.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from core.vehicle import VehicleParams, load_vehicle
from sitl_plant.plant import Plant, make_model

MAX_STEPS_PER_RUN = 2000  # 2 s of simulated time at 1 kHz: still near hover


def _hover_plant(model_name: str, params: VehicleParams, n: int | None) -> tuple[Plant, np.ndarray]:
    model = make_model(model_name)
    v = np.full(4, params.hover_voltage_v) + np.array([0.001, 0.0, -0.001, 0.0])
    x0 = model.initial_state(params, position_ned_m=(0.0, 0.0, -1.0),
                             motor_speed_rad_s=params.steady_speed_rad_s(v))
    x = x0 if n is None else np.tile(x0, (n, 1))
    return Plant(model, params, x), v


def _median_rate(plant: Plant, fn, work: int, repeats: int) -> float:
    """Median of ``work / seconds`` over ``repeats`` runs of ``fn``, each from ``plant``'s
    initial state."""
    x0 = plant.x.copy()
    fn()  # warm-up (compilation, caches)
    rates = []
    for _ in range(repeats):
        plant.x[...] = x0
        t0 = time.perf_counter()
        fn()
        rates.append(work / (time.perf_counter() - t0))
    plant.x[...] = x0
    return statistics.median(rates)


def bench_plant(repeats: int = 5, sizes=(1, 100, 10_000)) -> dict:
    import numba

    params = load_vehicle()
    out: dict = {
        "single_steps_per_s": {},
        "batched_vehicle_steps_per_s": {},
        "repeats": repeats,
        "threads": numba.get_num_threads(),
        "state": "hover at 1 m, reset before each run",
    }
    for name in ("thesis", "full"):
        plant, v = _hover_plant(name, params, None)
        n_steps = MAX_STEPS_PER_RUN
        out["single_steps_per_s"][name] = _median_rate(
            plant, lambda plant=plant, v=v, n=n_steps: plant.step(v, None, n), n_steps, repeats
        )
        # the same, one Python call per step (what a 1 kHz firmware loop pays)
        calls = MAX_STEPS_PER_RUN

        def per_call(plant=plant, v=v, calls=calls):
            for _ in range(calls):
                plant.step(v, None, 1)

        out["single_steps_per_s"][name + "_one_call_per_step"] = _median_rate(
            plant, per_call, calls, repeats
        )
    for name in ("full", "thesis"):
        out["batched_vehicle_steps_per_s"][name] = {}
        for n in sizes:
            plant, v = _hover_plant(name, params, n)
            steps = max(20, min(MAX_STEPS_PER_RUN, 1_000_000 // n))
            out["batched_vehicle_steps_per_s"][name][str(n)] = _median_rate(
                plant, lambda plant=plant, v=v, steps=steps: plant.step(v, None, steps),
                n * steps, repeats,
            )
    out["targets"] = {
        "single_full_steps_per_s": 100_000,
        "batched_full_vehicle_steps_per_s_at_10000": 5_000_000,
    }
    return out
