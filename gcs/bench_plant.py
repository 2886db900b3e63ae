"""Plant throughput: single-vehicle RK4 steps/s for both models, batched vehicle-steps/s.

Measured on a hovering vehicle with a small differential input (a steady, representative
state).  Each figure is the median of ``repeats`` timed runs taken side by side in one process.
``perf_counter`` here measures the benchmark; it is not a simulation clock.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from sitl_plant.params import VehicleParams, load_vehicle
from sitl_plant.plant import Plant, make_model


def _hover_plant(model_name: str, params: VehicleParams, n: int | None) -> tuple[Plant, np.ndarray]:
    model = make_model(model_name)
    v = np.full(4, params.hover_voltage_v) + np.array([0.001, 0.0, -0.001, 0.0])
    x0 = model.initial_state(params, position_ned_m=(0.0, 0.0, -1.0),
                             motor_speed_rad_s=params.steady_speed_rad_s(v))
    x = x0 if n is None else np.tile(x0, (n, 1))
    return Plant(model, params, x), v


def _median_rate(fn, work: int, repeats: int) -> float:
    fn()  # warm-up (compilation, caches)
    rates = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        rates.append(work / (time.perf_counter() - t0))
    return statistics.median(rates)


def bench_plant(repeats: int = 5, sizes=(1, 100, 10_000)) -> dict:
    params = load_vehicle()
    out: dict = {"single_steps_per_s": {}, "batched_vehicle_steps_per_s": {}, "repeats": repeats}
    for name in ("thesis", "full"):
        plant, v = _hover_plant(name, params, None)
        n_steps = 20_000
        out["single_steps_per_s"][name] = _median_rate(
            lambda plant=plant, v=v, n_steps=n_steps: plant.step(v, None, n_steps), n_steps, repeats
        )
        # the same, one Python call per step (what a 1 kHz firmware loop pays)
        calls = 5_000

        def per_call(plant=plant, v=v, calls=calls):
            for _ in range(calls):
                plant.step(v, None, 1)

        out["single_steps_per_s"][name + "_one_call_per_step"] = _median_rate(
            per_call, calls, repeats
        )
    for name in ("full",):
        out["batched_vehicle_steps_per_s"][name] = {}
        for n in sizes:
            plant, v = _hover_plant(name, params, n)
            steps = max(2, 200_000 // n)
            out["batched_vehicle_steps_per_s"][name][str(n)] = _median_rate(
                lambda plant=plant, v=v, steps=steps: plant.step(v, None, steps), n * steps, repeats
            )
    out["targets"] = {
        "single_full_steps_per_s": 100_000,
        "batched_full_vehicle_steps_per_s_at_10000": 5_000_000,
    }
    return out
