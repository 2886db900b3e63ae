"""``sitl_plant.cache_load``: the plant's cached kernels load without numba's registry refresh,
and fly the same flight as with it (the reference: numba's own ``load_overload``, i.e.
``install`` not called); a jitted function compiled afterwards still compiles and runs.  Each
run is a fresh interpreter: the refresh happens once per process, and runs the JIT kernels
(``FNN_GCS_NATIVE=0``: a built ``sitl_plant._native`` would load no numba cache at all)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap

import pytest

FLIGHT = """
    import json, sys
    {setup}
    from gcs.flight.options import FlyOptions
    from gcs.flight.run import fly
    r = fly(FlyOptions(mission="thesis-no-wind", lockstep=True, write_records=False,
                       stop_after_s=4.0))
    m = {{k: v for k, v in r.metrics.items() if k not in ("realtime_factor", "wall_time_s")}}
    print(json.dumps({{"metrics": m, "refreshed": "numba.cpython.listobj" in sys.modules}}))
"""


def _run(code: str) -> str:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True,
                          text=True, check=False, timeout=600,
                          env={**os.environ, "FNN_GCS_NATIVE": "0"})
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.strip().splitlines()[-1]


@pytest.fixture(scope="module", autouse=True)
def _warm_cache():
    """The kernels in numba's cache first: these tests are about loading them.  (A checkout
    built with ``make`` flies on ``sitl_plant._native`` and leaves numba's cache cold.)"""
    _run(FLIGHT.format(setup=""))


def test_that_a_flight_on_cache_loaded_kernels_matches_numbas_own_load():
    ours = json.loads(_run(FLIGHT.format(setup="")))
    reference = json.loads(_run(FLIGHT.format(setup=(
        "import sitl_plant.cache_load as c; c.install = lambda: False"))))
    assert reference["refreshed"] is True  # numba's load imports every registry first
    assert ours["refreshed"] is False      # ours does not (the kernels were cached)
    assert ours["metrics"] == reference["metrics"]
    assert ours["metrics"]["sim_time_s"] > 3.9


def test_that_a_new_jitted_function_compiles_after_a_cache_loaded_kernel():
    out = _run("""
        import numpy as np
        from numba import njit
        from core.vehicle import load_vehicle
        from sitl_plant import kernels
        p = kernels.pack_params(load_vehicle())
        x = np.zeros((1, kernels.FULL_SIZE)); x[0, 6] = 1.0
        kernels.step_batch(x, np.zeros((1, 4)), np.zeros((1, 3)), p[None, :].copy(), 1e-3, 1,
                           True)

        @njit
        def f(a, n):
            out = [0.0] * n          # lists, strings, np.dot: registries the load skipped
            for i in range(n):
                out[i] = np.dot(a, a) * i
            return sum(out), str(n)

        print(f(np.arange(3.0), 4))
    """)
    assert out == "(30.0, '4')"


def test_that_a_fleet_loads_the_batch_kernel_its_flight_calls():
    """``Fleet()`` makes the batch kernel's first call (no step, on copies): the flight then
    calls the same overload (one signature, no cache miss) and the state is untouched."""
    out = _run("""
        import numpy as np
        from core.vehicle import load_vehicle
        from sitl_plant import kernels
        from sitl_plant.fleet import Fleet
        from sitl_plant.vehicle import Vehicle
        k = kernels._step_batch_full_serial
        v = Vehicle(load_vehicle())
        x0 = v.plant.x.copy()
        fleet = Fleet([v])
        made = len(k.signatures)
        assert np.array_equal(v.plant.x, x0) and not fleet._x.any()
        fleet.advance(0.1)
        print(made, len(k.signatures), sum(k.stats.cache_misses.values()))
    """)
    assert out == "1 1 0"
