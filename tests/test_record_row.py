"""A recorded row's mean commanded voltage (``gcs.flight.loop.mean_volts``) is
``np.mean``'s bit for bit (the records' content and the behaviour pin depend on it)."""

from __future__ import annotations

import math

import numpy as np

from gcs.flight.loop import mean_volts


def _same(a: float, b: float) -> bool:
    return np.float64(a).tobytes() == np.float64(b).tobytes()


def test_mean_volts_is_np_mean_bit_for_bit():
    rng = np.random.default_rng(12)
    for k in range(100000):
        v = rng.normal(size=4) * 10 ** rng.uniform(-6, 3, size=4)
        if k % 3 == 0:
            v = np.abs(v)
        if k % 101 == 0:
            v[rng.integers(4)] = rng.choice([0.0, -0.0, math.inf, -math.inf, math.nan])
        assert _same(mean_volts(v), float(np.mean(v)))
    for v in ([-0.0] * 4, [0.0, -0.0, -0.0, -0.0], [math.inf, -math.inf, 1.0, 2.0]):
        with np.errstate(invalid="ignore"):
            assert _same(mean_volts(np.array(v)), float(np.mean(np.array(v))))


def test_other_commands_take_numpy():
    assert _same(mean_volts(np.arange(6.0)), float(np.mean(np.arange(6.0))))
    assert _same(mean_volts([1.0, 2.0, 4.0, 8.0]), 3.75)
