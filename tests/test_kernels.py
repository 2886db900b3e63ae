"""The compiled kernels against the numpy reference models (``integrate.rk4_step``), and the
batched kernel against the single-vehicle one."""

from __future__ import annotations

import numpy as np
import pytest

from core.rotations import euler_to_quat
from core.vehicle import load_vehicle
from sitl_plant import kernels
from sitl_plant.full import FullModel
from sitl_plant.integrate import rk4_step
from sitl_plant.thesis import ThesisModel

P = load_vehicle()
DT = 1e-3
N_STEPS = 300


def _random_full_state(rng, on_ground=False):
    x = np.zeros(17)
    x[0:3] = rng.normal(0, 2, 3)
    x[2] = 0.0 if on_ground else -abs(x[2]) - 0.5
    x[3:6] = rng.normal(0, 2, 3) * (0.0 if on_ground else 1.0)
    x[6:10] = euler_to_quat(rng.uniform([-0.8, -0.8, -3], [0.8, 0.8, 3]))
    x[10:13] = rng.normal(0, 1.5, 3) * (0.0 if on_ground else 1.0)
    x[13:17] = rng.uniform(0, 100, 4) if on_ground else rng.uniform(150, 370, 4)
    return x


def _random_thesis_state(rng, on_ground=False):
    x = np.zeros(16)
    x[0:3] = rng.normal(0, 2, 3)
    x[2] = 0.0 if on_ground else abs(x[2]) + 0.5
    x[3:6] = rng.normal(0, 2, 3) * (0.0 if on_ground else 1.0)
    x[6:9] = rng.uniform([-0.8, -0.8, -3], [0.8, 0.8, 3])
    x[9:12] = rng.normal(0, 1.5, 3) * (0.0 if on_ground else 1.0)
    x[12:16] = rng.uniform(150, 370, 4)
    return x


def _close(a, b):
    np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-9)


CASES = [
    # (params overrides, on_ground, volts scale, wind sigma)
    ({}, False, 1.0, 0.0),
    ({}, False, 1.0, 3.0),
    ({"axial_inflow": False}, False, 1.0, 3.0),
    ({"thrust_law": "kf-omega2"}, False, 1.0, 3.0),
    ({"thrust_law": "kf-omega2", "axial_inflow": False}, False, 1.0, 0.0),
    ({"motor_thrust_factor": (1.0, 0.9, 1.0, 0.95)}, False, 1.0, 1.0),
    ({}, True, 0.3, 1.0),  # resting on the ground, too little thrust to lift off
    ({}, True, 2.5, 0.0),  # taking off from the ground, saturating volts and speeds
]


@pytest.mark.parametrize(("overrides", "on_ground", "vscale", "wind_sigma"), CASES)
def test_that_the_full_kernel_follows_the_numpy_full_model(overrides, on_ground, vscale,
                                                           wind_sigma):
    rng = np.random.default_rng(len(str(overrides)) + int(on_ground))
    p = P.replace(**overrides)
    packed = kernels.pack_params(p)
    model = FullModel()
    for _ in range(2):
        x = _random_full_state(rng, on_ground)
        u = P.hover_voltage_v * vscale * rng.uniform(0.8, 1.2, 4)
        wind = rng.normal(0, wind_sigma, 3)
        xr = x.copy()
        xk = x.copy()
        for k in range(N_STEPS):
            xr = rk4_step(model, k * DT, xr, u, DT, p, wind)
            kernels.step_n(xk, u, wind, packed, DT, 1, True)
            _close(xk, xr)
    if on_ground and vscale < 1:
        assert xr[2] == 0.0  # it stayed on the ground


def test_that_a_falling_vehicle_lands_the_same_in_both():
    model = FullModel()
    x = model.initial_state(P, position_ned_m=(0, 0, -0.05), velocity_ned_mps=(0.3, 0, 1.0),
                            euler_rad=(0.1, 0.05, 0.3))
    u = np.zeros(4)
    packed = kernels.pack_params(P)
    xr, xk = x.copy(), x.copy()
    for k in range(N_STEPS):
        xr = rk4_step(model, k * DT, xr, u, DT, P, None)
        kernels.step_n(xk, u, np.zeros(3), packed, DT, 1, True)
        _close(xk, xr)
    assert xr[2] == 0.0


@pytest.mark.parametrize("with_drag", [False, True])
@pytest.mark.parametrize("on_ground", [False, True])
def test_that_the_thesis_kernel_follows_the_numpy_thesis_model(with_drag, on_ground):
    rng = np.random.default_rng(7 + with_drag)
    model = ThesisModel(with_drag=with_drag)
    packed = kernels.pack_params(P, thesis_drag=with_drag)
    for _ in range(2):
        x = _random_thesis_state(rng, on_ground)
        u = P.hover_voltage_v * (0.4 if on_ground else 1.0) * rng.uniform(0.8, 1.2, 4)
        wind = rng.normal(0, 2.0, 3)
        xr, xk = x.copy(), x.copy()
        for k in range(N_STEPS):
            xr = rk4_step(model, k * DT, xr, u, DT, P, wind)
            kernels.step_n(xk, u, wind, packed, DT, 1, False)
            _close(xk, xr)


@pytest.mark.parametrize("is_full", [True, False])
def test_that_the_batched_kernel_equals_the_single_one_per_vehicle(is_full):
    rng = np.random.default_rng(11)
    n = 150  # two full blocks of kernels.BLOCK and a partial one
    variants = [P, P.replace(axial_inflow=False), P.replace(thrust_law="kf-omega2"),
                P.replace(motor_thrust_factor=(0.9, 1.0, 1.0, 1.0))]
    params = [variants[j % len(variants)] for j in range(n)]
    drag = [j % 2 == 0 for j in range(n)]
    packed = np.stack([kernels.pack_params(p, thesis_drag=d) for p, d in zip(params, drag,
                                                                              strict=True)])
    make = _random_full_state if is_full else _random_thesis_state
    X = np.stack([make(rng, on_ground=(j % 5 == 0)) for j in range(n)])
    U = P.hover_voltage_v * rng.uniform(0.5, 1.5, (n, 4))
    W = rng.normal(0, 2, (n, 3))
    Xb = X.copy()
    kernels.step_batch(Xb, U, W, packed, DT, 250, is_full)
    for j in range(n):
        xs = X[j].copy()
        kernels.step_n(xs, U[j], W[j], packed[j], DT, 250, is_full)
        _close(Xb[j], xs)
    assert not np.allclose(Xb, X)  # they moved
