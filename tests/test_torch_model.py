"""The torch twin of the full model against the numpy FullModel, and its gradients."""

from __future__ import annotations

import numpy as np
import pytest
import torch  # noqa: E402 - in [dev] ([train])

from core.rotations import euler_to_quat  # noqa: E402
from core.vehicle import load_vehicle  # noqa: E402
from sitl_plant.full import FullModel  # noqa: E402
from sitl_plant.integrate import rk4_step  # noqa: E402
from sitl_plant.torch_model import TorchFullModel  # noqa: E402

P = load_vehicle()


def _batch(rng, n, ground_every=0):
    x = np.zeros((n, 17))
    x[:, 0:3] = rng.normal(0, 2, (n, 3))
    x[:, 2] = -np.abs(x[:, 2]) - 0.5
    x[:, 3:6] = rng.normal(0, 2, (n, 3))
    x[:, 6:10] = euler_to_quat(rng.uniform([-0.8, -0.8, -3], [0.8, 0.8, 3], (n, 3)))
    x[:, 10:13] = rng.normal(0, 1.5, (n, 3))
    x[:, 13:17] = rng.uniform(150, 370, (n, 4))
    if ground_every:
        g = np.arange(n) % ground_every == 0
        x[g, 2] = 0.0
        x[g, 3:6] = 0.0
        x[g, 13:17] = rng.uniform(0, 100, (g.sum(), 4))
    u = P.hover_voltage_v * rng.uniform(0.5, 1.6, (n, 4))
    wind = rng.normal(0, 2, (n, 3))
    return x, u, wind


@pytest.mark.parametrize(
    "overrides",
    [{}, {"axial_inflow": False}, {"thrust_law": "kf-omega2"},
     {"motor_thrust_factor": (1.0, 0.9, 1.0, 0.95)}],
)
def test_that_the_torch_twin_matches_the_numpy_full_model(overrides):
    p = P.replace(**overrides)
    rng = np.random.default_rng(3)
    x, u, wind = _batch(rng, 64, ground_every=7)
    ref = FullModel().derivative(0.0, x, u, p, wind)
    twin = TorchFullModel(p)
    got = twin.derivative(torch.from_numpy(x), torch.from_numpy(u), torch.from_numpy(wind))
    assert got.dtype == torch.float64
    np.testing.assert_allclose(got.numpy(), ref, rtol=1e-9, atol=1e-9)
    xr, xt = x.copy(), torch.from_numpy(x)
    for k in range(20):
        xr = rk4_step(FullModel(), k * 1e-3, xr, u, 1e-3, p, wind)
        xt = twin.rk4_step(xt, torch.from_numpy(u), 1e-3, torch.from_numpy(wind))
    np.testing.assert_allclose(xt.numpy(), xr, rtol=1e-9, atol=1e-9)


def test_that_float32_is_available_and_close():
    rng = np.random.default_rng(4)
    x, u, wind = _batch(rng, 16)
    twin = TorchFullModel(P, dtype=torch.float32)
    got = twin.rk4_step(torch.from_numpy(x).float(), torch.from_numpy(u).float(), 1e-3,
                        torch.from_numpy(wind).float())
    assert got.dtype == torch.float32
    ref = rk4_step(FullModel(), 0.0, x, u, 1e-3, P, wind)
    np.testing.assert_allclose(got.double().numpy(), ref, rtol=1e-4, atol=1e-4)


def test_that_gradients_through_rk4_steps_are_finite_and_correct():
    rng = np.random.default_rng(5)
    x, u, wind = _batch(rng, 1)
    twin = TorchFullModel(P)
    xt = torch.from_numpy(x)
    ut = torch.from_numpy(u).requires_grad_(True)
    wt = torch.from_numpy(wind).requires_grad_(True)

    def rollout(x0, volts, w):
        s = x0
        for _ in range(2):
            s = twin.rk4_step(s, volts, 1e-3, w)
        return s

    x0 = xt.clone().requires_grad_(True)
    assert torch.autograd.gradcheck(rollout, (x0, ut, wt), eps=1e-6, atol=1e-5, rtol=1e-4,
                                    fast_mode=True)
    out = rollout(x0, ut, wt)
    out[..., 0:6].square().sum().backward()
    for g in (x0.grad, ut.grad, wt.grad):
        assert g is not None and torch.isfinite(g).all() and g.abs().sum() > 0
