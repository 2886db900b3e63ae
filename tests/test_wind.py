"""Wind models against theory: clipped-Gaussian gust statistics, Dryden variance and
autocorrelation, event timing, determinism, config validation, and the full model in wind."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import norm

from core.vehicle import load_vehicle
from sitl_plant.errors import PlantConfigError
from sitl_plant.plant import Plant, make_model
from sitl_plant.wind import (
    DrydenConfig,
    DrydenTurbulence,
    GaussianGust,
    GaussianGustConfig,
    ScheduledWind,
    ScheduledWindConfig,
    WindEvent,
    WindModel,
    wind_from_config,
)

MISSION_WIND = {
    "steady_ned_mps": [0, 0, 0],
    "events": [{"at_s": 4.0, "steady_ned_mps": [-1.5, 0, 0]}],
    "gust": {"model": "gaussian", "sigma_mps": 0.5, "period_s": 0.5, "axis_ned": [1, 0, 0],
             "seed": 7},
}


def clipped_normal_variance(sigma: float, c: float) -> float:
    """Variance of N(0, sigma) clipped (not truncated) at +-c sigma."""
    inside = (2 * norm.cdf(c) - 1) - 2 * c * norm.pdf(c)
    return sigma**2 * (inside + 2 * c * c * norm.sf(c))


def test_that_gaussian_gust_draws_have_the_clipped_normal_statistics():
    gust = GaussianGust(GaussianGustConfig(sigma_mps=0.5, clip_sigma=1.0),
                        np.random.default_rng(3))
    d = gust.draws_mps(40_000)
    assert abs(d.mean()) < 0.01
    assert d.std() == pytest.approx(math.sqrt(clipped_normal_variance(0.5, 1.0)), rel=0.02)
    assert d.min() >= -0.5 and d.max() <= 0.5
    # a clipped normal piles 2 (1 - Phi(1)) = 31.7 % of its mass onto the bounds
    assert np.mean(np.abs(d) == 0.5) == pytest.approx(2 * norm.sf(1.0), abs=0.01)


def test_that_an_unclipped_gust_has_the_configured_sigma():
    gust = GaussianGust(GaussianGustConfig(sigma_mps=0.5, clip_sigma=10.0),
                        np.random.default_rng(4))
    assert gust.draws_mps(40_000).std() == pytest.approx(0.5, rel=0.02)


def test_that_the_gust_is_linear_between_draws_and_continuous():
    gust = GaussianGust(GaussianGustConfig(period_s=0.5, axis_ned=(0, 2, 0)),
                        np.random.default_rng(5))
    d = gust.draws_mps(10)
    for k in range(8):
        for frac in (0.0, 0.25, 0.5):
            v = gust.velocity_ned_mps((k + frac) * 0.5)
            assert v[1] == pytest.approx(d[k] + frac * (d[k + 1] - d[k]), abs=1e-12)
            assert v[0] == 0.0 and v[2] == 0.0  # the axis is normalised to east
    # sampled at 1 kHz the steps are small: no jumps
    v = np.array([gust.velocity_ned_mps(t)[1] for t in np.arange(0, 4, 1e-3)])
    assert np.abs(np.diff(v)).max() <= 2 * 0.5 * 1e-3 / 0.5 + 1e-12
    # time-averaged variance of linear interpolation between iid draws: 2/3 of theirs
    t = np.arange(0, 20_000 * 0.5, 0.0731)
    vals = np.array([gust.velocity_ned_mps(x)[1] for x in t])
    assert vals.var() == pytest.approx(2 / 3 * clipped_normal_variance(0.5, 1.0), rel=0.05)


def test_that_the_seeds_gusty_headwind_varies_between_half_and_one_and_a_half():
    wind = wind_from_config(
        {"steady_ned_mps": [-1.0, 0, 0],
         "gust": {"model": "gaussian", "sigma_mps": 0.5, "period_s": 0.5,
                  "axis_ned": [1, 0, 0], "seed": 1}},
        np.random.default_rng(0),
    )
    speed = np.array([np.linalg.norm(wind.velocity_ned_mps(t)) for t in np.arange(0, 200, 0.01)])
    assert speed.min() >= 0.5 - 1e-12 and speed.max() <= 1.5 + 1e-12
    assert speed.min() < 0.55 and speed.max() > 1.45
    assert speed.mean() == pytest.approx(1.0, abs=0.05)


def test_that_a_step_event_happens_at_its_time_after_the_origin():
    wind = ScheduledWind(ScheduledWindConfig(
        steady_ned_mps=(0.0, 1.0, 0.0),
        events=(WindEvent(6.0, (0.0, 0.0, 0.5)), WindEvent(4.0, (-1.5, 0.0, 0.0))),
    ))
    assert np.array_equal(wind.velocity_ned_mps(3.999), [0.0, 1.0, 0.0])
    assert np.array_equal(wind.velocity_ned_mps(4.0), [-1.5, 0.0, 0.0])
    assert np.array_equal(wind.velocity_ned_mps(6.5), [0.0, 0.0, 0.5])
    wind.set_time_origin(10.0)  # e.g. the start of the first leg
    assert np.array_equal(wind.velocity_ned_mps(13.9), [0.0, 1.0, 0.0])
    assert np.array_equal(wind.velocity_ned_mps(14.0), [-1.5, 0.0, 0.0])
    wind.reset()
    assert np.array_equal(wind.velocity_ned_mps(4.0), [-1.5, 0.0, 0.0])


def test_that_the_mission_shape_builds_and_the_origin_moves_its_events():
    wind = wind_from_config(MISSION_WIND, np.random.default_rng(0))
    assert isinstance(wind, WindModel)
    gust_only = wind.components[1]
    g = gust_only.velocity_ned_mps(3.9)
    assert wind.velocity_ned_mps(3.9) == pytest.approx(g)
    assert wind.velocity_ned_mps(4.1) == pytest.approx(gust_only.velocity_ned_mps(4.1)
                                                       + [-1.5, 0, 0])
    wind.set_time_origin(2.0)
    assert wind.velocity_ned_mps(5.9) == pytest.approx(gust_only.velocity_ned_mps(5.9))
    assert wind.velocity_ned_mps(6.0)[0] == pytest.approx(gust_only.velocity_ned_mps(6.0)[0]
                                                          - 1.5)


def _series(wind, t):
    return np.array([wind.velocity_ned_mps(x) for x in t])


def test_that_a_seed_gives_the_same_wind_and_reset_replays_it():
    t = np.arange(0, 30, 0.013)
    for gust in (MISSION_WIND["gust"],
                 {"model": "dryden", "mean_wind_speed_6m_mps": 8, "altitude_m": 5}):
        a = wind_from_config({"gust": dict(gust, seed=11)}, np.random.default_rng(0))
        b = wind_from_config({"gust": dict(gust, seed=11)}, np.random.default_rng(99))
        c = wind_from_config({"gust": dict(gust, seed=12)}, np.random.default_rng(0))
        sa = _series(a, t)
        assert np.array_equal(sa, _series(b, t))
        assert not np.allclose(sa, _series(c, t))
        a.reset()
        assert np.array_equal(sa, _series(a, t[::-1])[::-1])  # any query order, same wind
        # without a seed the injected Generator decides
        d = wind_from_config({"gust": {k: v for k, v in gust.items()}},
                             np.random.default_rng(5))
        e = wind_from_config({"gust": {k: v for k, v in gust.items()}},
                             np.random.default_rng(5))
        assert np.array_equal(_series(d, t), _series(e, t))


def test_that_dryden_has_the_configured_variance_and_autocorrelation():
    cfg = DrydenConfig(airspeed_mps=10.0, sigma_mps=(1.0, 0.8, 0.5),
                       length_scale_m=(5.0, 4.0, 3.0), axis_ned=(1.0, 1.0, 0.0),
                       sample_rate_hz=100.0)
    turb = DrydenTurbulence(cfg, np.random.default_rng(21))
    n = 150_000  # 1500 s, thousands of correlation times
    uvw = turb.samples_uvw(n)
    dt = 1.0 / cfg.sample_rate_hz
    assert np.abs(uvw.mean(axis=0)).max() < 0.03
    assert uvw.std(axis=0) == pytest.approx([1.0, 0.8, 0.5], rel=0.05)
    for axis, (L, first_order) in enumerate([(5.0, True), (4.0, False), (3.0, False)]):
        big_t = L / 10.0
        x = uvw[:, axis] - uvw[:, axis].mean()
        for tau_over_t in (0.2, 0.5, 1.0, 2.0):
            lag = int(round(tau_over_t * big_t / dt))
            r = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
            tau = lag * dt
            if first_order:
                expected = math.exp(-tau / big_t)
            else:
                expected = (1 - tau / (2 * big_t)) * math.exp(-tau / big_t)
            assert r == pytest.approx(expected, abs=0.04), (axis, tau_over_t)
    # u along the (normalised) axis, w down: the NED series is the rotated uvw
    ned = turb.samples(n)
    s = 1 / math.sqrt(2)
    np.testing.assert_allclose(ned[:, 0], s * uvw[:, 0] - s * uvw[:, 1], atol=1e-12)
    np.testing.assert_allclose(ned[:, 2], uvw[:, 2], atol=1e-12)


def test_that_dryden_low_altitude_forms_meet_the_medium_altitude_model_at_1000_ft():
    # At h = 1000 ft the low-altitude forms give L_u = L_v = L_w = 1000 ft and equal sigmas
    # 0.1 W20 (where MIL-F-8785C hands over to its isotropic medium-altitude model).
    turb = DrydenTurbulence(DrydenConfig(mean_wind_speed_6m_mps=15.0, altitude_m=304.8),
                            np.random.default_rng(0))
    assert turb.length_scale_m == pytest.approx([304.8] * 3, rel=1e-6)
    assert turb.sigma_mps == pytest.approx([1.5] * 3, rel=1e-6)
    assert turb.time_constant_s == pytest.approx([304.8 / 15.0] * 3, rel=1e-6)


def test_that_a_hovering_vehicle_drifts_downwind_at_the_drag_limited_rate():
    p = load_vehicle()
    model = make_model("full")
    wind_ned = np.array([0.0, 2.0, 0.0])  # air moving east at 2 m/s
    volts = np.full(4, p.hover_voltage_v)
    x0 = model.initial_state(p, position_ned_m=(0.0, 0.0, -50.0),
                             motor_speed_rad_s=p.steady_speed_rad_s(volts))
    plant = Plant(model, p, x0)
    # quadratic drag on the relative velocity: dv_rel/dt = -k v_rel^2, k = rho CdA / (2 m)
    k = p.air_density_kg_m3 * p.drag_area_horizontal_m2 / (2 * p.mass_kg)
    t_done = 0.0
    for t in (10.0, 60.0, 1000.0):
        plant.step(volts, wind_ned, int(round((t - t_done) / plant.dt_s)))
        t_done = t
        tr = plant.truth()
        v_rel = 2.0 / (1 + k * 2.0 * t)
        assert tr.velocity_ned_mps[1] == pytest.approx(2.0 - v_rel, rel=1e-3)
        assert abs(tr.velocity_ned_mps[0]) < 1e-9
        assert tr.position_ned_m[2] == pytest.approx(-50.0, abs=1e-3)  # level, holds height
        assert np.abs(tr.euler_rad).max() < 1e-9
    assert tr.position_ned_m[1] == pytest.approx(2.0 * 1000 - math.log1p(k * 2 * 1000) / k,
                                                 rel=1e-3)
    assert tr.velocity_ned_mps[1] == pytest.approx(2.0, abs=0.06)  # terminal drift = wind


@pytest.mark.parametrize(
    ("config", "field"),
    [
        ({"steady_ned_mps": [0, 0]}, "steady_ned_mps"),
        ({"steady": [0, 0, 0]}, "steady"),
        ({"events": [{"at_s": "soon", "steady_ned_mps": [0, 0, 0]}]}, "events[0].at_s"),
        ({"events": [{"steady_ned_mps": [0, 0, 0]}]}, "events[0].at_s"),
        ({"gust": {"model": "gaussian", "sigma_mps": -1}}, "gust.sigma_mps"),
        ({"gust": {"model": "gaussian", "period_s": 0}}, "gust.period_s"),
        ({"gust": {"model": "gaussian", "axis_ned": [0, 0, 0]}}, "gust.axis_ned"),
        ({"gust": {"model": "gaussian", "seed": 1.5}}, "gust.seed"),
        ({"gust": {"model": "gaussian", "sigma": 0.5}}, "gust.sigma"),
        ({"gust": {"model": "karman"}}, "gust.model"),
        ({"gust": {"model": "dryden", "mean_wind_speed_6m_mps": 0}}, "gust.airspeed_mps"),
        ({"gust": {"model": "dryden", "length_scale_m": [1, 0, 1]}}, "gust.length_scale_m[1]"),
        ({"gust": {"model": "dryden", "axis_ned": [0, 0, 1]}}, "gust.axis_ned"),
    ],
)
def test_that_bad_wind_fields_are_named(config, field):
    with pytest.raises(PlantConfigError) as exc:
        wind_from_config(config, np.random.default_rng(0))
    assert exc.value.field == field
    assert str(exc.value).startswith(f"wind: {field}: ")
