"""The fuzzy-neural controller's step compiled ahead of time (``fnn._native``) against numba's
JIT compile of the same function (``fnn.kernels._fused_step``, the reference), bit for bit at
every control tick of flights; and an ``fnn`` flight process that runs it without numba."""

from __future__ import annotations

import numpy as np
import pytest
from test_native import _fly

from fnn import native
from gcs.flight.options import FlyOptions
from gcs.flight.run import fly


@pytest.fixture(scope="module")
def aot():
    module = native.AOT.load()
    if module is None:
        pytest.fail("fnn._native is not built from these sources: run `make native` "
                    "(python -m fnn.native_build)")
    return module


def test_that_the_built_key_is_the_hash_of_the_sources(aot):
    assert native.AOT.built_key() == native.AOT.source_key()


def _copy(a):
    if isinstance(a, np.ndarray):
        return a.copy()
    if isinstance(a, tuple):
        return tuple(_copy(x) for x in a)
    return a


def _arrays(args):
    for a in args:
        if isinstance(a, tuple):
            yield from _arrays(a)
        elif isinstance(a, np.ndarray):
            yield a


@pytest.mark.parametrize(("controller", "mission"), [
    ("fnn", "thesis-gusty-crosswind"),        # adaptation on
    ("fnn-static", "thesis-constant-headwind"),
])
def test_that_every_step_of_a_flight_equals_the_jits_bit_for_bit(aot, monkeypatch, controller,
                                                                  mission):
    jit = native.jit()._fused_step
    calls = []

    def both(*args):
        ref = tuple(_copy(a) for a in args)
        jit(*ref)
        aot.fused_step(*args)
        for k, (a, b) in enumerate(zip(_arrays(args), _arrays(ref), strict=True)):
            np.testing.assert_array_equal(a, b, err_msg=f"array {k} at step {len(calls)}")
        calls.append(1)

    monkeypatch.setattr(native, "fused_step", lambda: both)
    r = fly(FlyOptions(mission=mission, controller=controller, lockstep=True,
                       write_records=False, stop_after_s=12.0))
    assert r.metrics["sim_time_s"] > 11.9 and len(calls) > 500


def test_that_an_fnn_flight_process_runs_the_module_without_numba_and_flies_as_the_jit(
        aot, tmp_path):
    args = ("--controller", "fnn")
    metrics, loaded = _fly({}, tmp_path / "aot", *args, mission="thesis-gusty-crosswind")
    assert loaded == []
    jit_metrics, jit_loaded = _fly({native.ENV: "0"}, tmp_path / "jit", *args,
                                   mission="thesis-gusty-crosswind")
    assert "numba" in jit_loaded
    wall = {"wall_time_s", "realtime_factor"}
    assert {k: v for k, v in metrics.items() if k not in wall} == \
        {k: v for k, v in jit_metrics.items() if k not in wall}
    assert (tmp_path / "aot" / "timeseries.csv").read_bytes() == \
        (tmp_path / "jit" / "timeseries.csv").read_bytes()
