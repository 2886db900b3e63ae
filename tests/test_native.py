"""The plant kernels compiled ahead of time (``sitl_plant._native``) against numba's JIT
compile of the same functions (the reference path), bit for bit; the choice between the two
(``sitl_plant.native``); and a flight process that runs the module without importing numba.

``make`` builds the module (``python -m sitl_plant.native_build``); a tree without it, or with
one built from other sources, fails here rather than silently testing the JIT twice.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as ref
from test_kernels import _random_full_state, _random_thesis_state
from vehicle_client import LockstepGcs, onboard_pid

from core.vehicle import load_vehicle
from sitl_plant import kernel_layout, kernels, native, tick_kernel
from sitl_plant.vehicle import Vehicle, VehicleConfig

ROOT = Path(__file__).resolve().parent.parent
NAN = float("nan")


@pytest.fixture(scope="module")
def aot():
    module = native.AOT.load()
    if module is None:
        pytest.fail("sitl_plant._native is not built from these sources: run `make native` "
                    "(python -m sitl_plant.native_build)")
    return module


def test_that_the_built_key_is_the_hash_of_the_sources(aot):
    key = native.AOT.key_path.read_text().strip()
    assert key == native.AOT.source_key()
    assert len(key) == 64


@pytest.mark.parametrize("full", [True, False])
@pytest.mark.parametrize("overrides", [{}, {"thrust_law": "kf-omega2", "axial_inflow": False},
                                       {"motor_thrust_factor": (1.0, 0.9, 1.0, 0.95)}])
def test_that_the_batch_steps_equal_the_jits_bit_for_bit(aot, full, overrides):
    rng = np.random.default_rng(11)
    params = load_vehicle().replace(**overrides)
    n = 7
    state = _random_full_state if full else _random_thesis_state
    X = np.ascontiguousarray([state(rng, on_ground=(i == 0)) for i in range(n)])
    U = np.ascontiguousarray(rng.uniform(0.0, 1.2, (n, 4)) * params.max_motor_voltage_v)
    W = np.ascontiguousarray(rng.normal(0, 3, (n, 3)))
    P = np.ascontiguousarray(np.tile(kernel_layout.pack_params(params, thesis_drag=not full),
                                     (n, 1)))
    a, b = X.copy(), X.copy()
    (aot.batch_full if full else aot.batch_thesis)(a, U, W, P, 1e-3, 40)
    (kernels._step_batch_full_serial if full else kernels._step_batch_thesis_serial)(
        b, U, W, P, 1e-3, 40)
    assert not np.array_equal(a, X)  # it stepped
    np.testing.assert_array_equal(a, b)
    for i in range(n):  # and the single-vehicle step
        c, d = X[i].copy(), X[i].copy()
        aot.step_n(c, U[i].copy(), W[i].copy(), P[i].copy(), 1e-3, 40, full)
        kernels.step_n(d, U[i].copy(), W[i].copy(), P[i].copy(), 1e-3, 40, full)
        np.testing.assert_array_equal(c, d)


def test_that_the_compiled_tick_equals_the_jits_bit_for_bit_over_a_flight(aot):
    """Every ``after_physics`` call of a noisy 8 s flight (take-off, offboard setpoints, a state
    fault) is made by both: the module on the vehicle's arrays, the JIT on copies."""
    params = load_vehicle()
    v = Vehicle(params, onboard_pid("full", params), VehicleConfig(model="full"),
                rng=np.random.default_rng(5))
    sensing = v.sensors
    assert sensing._kernel is aot.after_physics
    calls = []

    def both(x, volts, t, S, P, NB, T, mode):
        S2, P2, NB2, T2 = S.copy(), P.copy(), NB.copy(), np.empty_like(T)
        code2 = tick_kernel.after_physics(x.copy(), volts.copy(), t, S2, P2, NB2, T2, mode)
        code = aot.after_physics(x, volts, t, S, P, NB, T, mode)
        assert code == code2, t
        np.testing.assert_array_equal(S, S2, err_msg=f"S at {t}")
        if not code:  # a fault code returns before the truth is written
            np.testing.assert_array_equal(T, T2, err_msg=f"T at {t}")
        calls.append(code)
        return code

    sensing._kernel = both
    g = LockstepGcs(v)

    def run(seconds: float) -> None:
        for _ in range(int(round(seconds / v.tick_s))):
            v.step_until(v.t_s + v.tick_s)
            g.collect()

    run(0.3)
    assert g.arm() == ref.MAV_RESULT_ACCEPTED
    assert g.command(ref.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, NAN) == ref.MAV_RESULT_ACCEPTED
    run(3.0)
    g.position_setpoint(1.0, -1.0, -2.0)
    assert g.set_mode(6) == ref.MAV_RESULT_ACCEPTED  # OFFBOARD
    run(4.0)
    assert v.truth().position_ned_m[2] < -0.5  # it flew
    v.plant.x[0] = 2e5  # a state fault: the guard's code from both
    run(0.2)
    assert v.counters["state_faults"] == 1
    assert len(calls) > 1500 and any(c & ~tick_kernel.REFILL for c in calls)


def test_that_the_jit_runs_without_the_module_or_with_another_sources_key(monkeypatch, aot):
    monkeypatch.setattr(native.AOT, "source_key", lambda: "0" * 64)
    assert native.AOT._load() is None  # built from other sources: not run
    monkeypatch.undo()
    monkeypatch.setenv(native.ENV, "0")
    assert native.AOT._load() is None
    monkeypatch.delenv(native.ENV)
    assert native.AOT._load() is aot


def _fly(env_extra: dict, out: Path, *args: str,
         mission: str = "thesis-no-wind") -> tuple[dict, list[str]]:
    """A ``gcs fly MISSION --lockstep`` process: its metrics and the numba / llvmlite modules
    it imported."""
    code = ("import json, sys\n"
            "from gcs.cli import main\n"
            "rc = main(sys.argv[1:])\n"
            "print(json.dumps(sorted(m for m in sys.modules if m.split('.')[0] in "
            "('numba', 'llvmlite'))), file=sys.stderr)\n"
            "sys.exit(rc)\n")
    env = {**os.environ, **env_extra}
    env.pop("NUMBA_DISABLE_JIT", None)
    proc = subprocess.run(
        [sys.executable, "-c", code, "fly", mission, "--lockstep", "--json", "--quiet",
         "--no-zenoh", "--plots", "none", "--no-replay", "--out", str(out), *args],
        cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout), json.loads(proc.stderr.strip().splitlines()[-1])


def test_that_a_flight_process_runs_the_module_without_numba_and_flies_as_the_jit(aot, tmp_path):
    metrics, loaded = _fly({}, tmp_path / "aot")
    assert loaded == []  # neither numba nor llvmlite imported
    jit_metrics, jit_loaded = _fly({native.ENV: "0"}, tmp_path / "jit")
    assert "numba" in jit_loaded
    assert native.AOT.built_key() == native.AOT.source_key()  # nothing rebuilt it meanwhile
    wall = {"wall_time_s", "realtime_factor"}
    assert {k: v for k, v in metrics.items() if k not in wall} == \
        {k: v for k, v in jit_metrics.items() if k not in wall}
    assert (tmp_path / "aot" / "timeseries.csv").read_bytes() == \
        (tmp_path / "jit" / "timeseries.csv").read_bytes()


@pytest.mark.parametrize(("argv", "why"), [(["--bogus"], "unrecognized arguments: --bogus"),
                                           (["--out-dir", "/no/dir"], "no such directory")])
def test_that_a_bad_build_argument_is_one_line_and_exit_2(capsys, argv, why):
    from sitl_plant import native_build

    key = native.AOT.built_key()
    with pytest.raises(SystemExit) as exc:
        native_build.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0] and err[0].startswith("python -m sitl_plant")
    assert native.AOT.built_key() == key  # nothing built, nothing removed
