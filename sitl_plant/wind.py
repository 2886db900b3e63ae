"""Wind models, NED earth frame: steady wind with scheduled changes, Gaussian gusts, Dryden.

A ``WindModel`` gives the air's velocity ``velocity_ned_mps(t_s) -> (3,)`` (sampled once per
physics step by the caller and held over it) and ``reset()`` (back to its state at
construction: the same seed gives the same wind again).  Components add up (``SumWind``).

* ``ScheduledWind``: a steady vector plus events, each a step to a new steady vector at
  ``time_origin_s + at_s``; the origin is settable after construction (``set_time_origin``),
  e.g. to "the start of the first leg".
* ``GaussianGust``: the seed's chapter 8 gusts ("a Gaussian random displacement, with a variance
  of 0.5 m/s", "a maximum of 1.5 m/s" on a 1 m/s headwind): along ``axis_ned`` a new draw
  N(0, sigma_mps) every ``period_s``, clipped to +-clip_sigma*sigma (default 1: a 1.0 m/s
  mean wind gusts between 0.5 and 1.5 m/s), interpolated linearly between draws (continuous).
* ``DrydenTurbulence``: MIL-F-8785C low-altitude Dryden forms, frozen turbulence carried past
  the vehicle at ``airspeed_mps`` (default: the mean wind speed at 6 m, W20)::

      Phi_u(W) = s_u^2 (2 L_u / pi) / (1 + (L_u W)^2)                (W: spatial frequency)
      Phi_v(W) = s_v^2 (L_v / pi) (1 + 3 (L_v W)^2) / (1 + (L_v W)^2)^2,  same for w
      h in ft, 10 <= h <= 1000:  L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
      s_w = 0.1 W20,  s_u = s_v = s_w / (0.177 + 0.000823 h)^0.4

  Each axis is a shaping filter (first order for u, (1 + sqrt3 T s) / (1 + T s)^2 with
  T = L / V for v and w) discretised exactly at the sampling step (matrix exponential, Van
  Loan's method for the noise covariance), started in its stationary distribution and
  driven by white noise from the Generator.  u lies along ``axis_ned`` (horizontal), v to its
  right, w down.  Autocorrelations: R_u = s^2 e^{-tau/T}, R_v = s^2 (1 - tau/(2T)) e^{-tau/T}.

All randomness comes from an injected ``numpy.random.Generator``; a config's ``seed`` makes a
component its own ``default_rng(seed)``.  Random components sample at their own rate and are
interpolated, so a call at 1 kHz costs a few microseconds.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from typing import Annotated, Literal, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from core.config import FieldError, FiniteFloat, NonNegativeFloat, PositiveFloat, validate
from core.limits import Period, Rate, WindComponent, WindSigma
from sitl_plant.errors import PlantConfigError

FT_PER_M = 1.0 / 0.3048
_CHUNK = 1024  # random draws generated at a time (fixed, so a seed gives one sequence)


@runtime_checkable
class WindModel(Protocol):
    """Air velocity over the earth, NED (m/s), as a function of simulation time."""

    def velocity_ned_mps(self, t_s: float) -> np.ndarray: ...

    def reset(self) -> None: ...


# ---- configs ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class WindEvent:
    """At ``time_origin + at_s`` the steady wind becomes ``steady_ned_mps``."""

    at_s: float
    steady_ned_mps: tuple[float, float, float]


@dataclass(frozen=True)
class ScheduledWindConfig:
    steady_ned_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)
    events: tuple[WindEvent, ...] = ()
    time_origin_s: float = 0.0


@dataclass(frozen=True)
class GaussianGustConfig:
    """The seed's gusts: sigma 0.5 m/s, clipped at 1 sigma, a new value every period."""

    sigma_mps: float = 0.5
    period_s: float = 0.5
    axis_ned: tuple[float, float, float] = (1.0, 0.0, 0.0)
    clip_sigma: float = 1.0
    seed: int | None = None


@dataclass(frozen=True)
class DrydenConfig:
    """MIL-F-8785C low-altitude Dryden turbulence.  ``sigma_mps`` / ``length_scale_m`` (u, v, w)
    override the values derived from ``mean_wind_speed_6m_mps`` and ``altitude_m``."""

    mean_wind_speed_6m_mps: float = 5.0
    altitude_m: float = 10.0
    airspeed_mps: float | None = None
    sigma_mps: tuple[float, float, float] | None = None
    length_scale_m: tuple[float, float, float] | None = None
    axis_ned: tuple[float, float, float] = (1.0, 0.0, 0.0)
    sample_rate_hz: float = 100.0
    seed: int | None = None

    def altitude_ft(self) -> float:
        """Altitude in ft, held within the low-altitude model's 10 .. 1000 ft."""
        return min(max(self.altitude_m * FT_PER_M, 10.0), 1000.0)

    def sigmas_mps(self) -> np.ndarray:
        if self.sigma_mps is not None:
            return np.asarray(self.sigma_mps, dtype=float)
        h = self.altitude_ft()
        sw = 0.1 * self.mean_wind_speed_6m_mps
        su = sw / (0.177 + 0.000823 * h) ** 0.4
        return np.array([su, su, sw])

    def length_scales_m(self) -> np.ndarray:
        if self.length_scale_m is not None:
            return np.asarray(self.length_scale_m, dtype=float)
        h = self.altitude_ft()
        lu = h / (0.177 + 0.000823 * h) ** 1.2
        return np.array([lu, lu, h]) / FT_PER_M

    def speed_mps(self) -> float:
        return self.mean_wind_speed_6m_mps if self.airspeed_mps is None else self.airspeed_mps


# ---- components ------------------------------------------------------------------------------
class ScheduledWind:
    """A steady wind that steps to new vectors at scheduled times."""

    def __init__(self, config: ScheduledWindConfig) -> None:
        self.config = config
        self._origin_s = config.time_origin_s
        order = sorted(range(len(config.events)), key=lambda i: config.events[i].at_s)
        self._at_s = [float(config.events[i].at_s) for i in order]
        self._values = [np.asarray(config.steady_ned_mps, dtype=float)] + [
            np.asarray(config.events[i].steady_ned_mps, dtype=float) for i in order
        ]

    def set_time_origin(self, t_s: float) -> None:
        """Event times count from ``t_s`` from now on."""
        self._origin_s = float(t_s)

    @property
    def time_origin_s(self) -> float:
        return self._origin_s

    def velocity_ned_mps(self, t_s: float) -> np.ndarray:
        return self._values[bisect.bisect_right(self._at_s, t_s - self._origin_s)].copy()

    def reset(self) -> None:
        self._origin_s = self.config.time_origin_s


class _SampledProcess:
    """A random sequence at a fixed rate, generated in chunks, read by linear interpolation."""

    def __init__(self, rng: np.random.Generator, period_s: float, dim: int) -> None:
        self._rng = rng
        self._rng_state = rng.bit_generator.state
        self._period_s = period_s
        self._dim = dim
        self._samples = np.zeros((0, dim))

    def _generate(self, rng: np.random.Generator, n: int) -> np.ndarray:
        raise NotImplementedError

    def _restart(self) -> None:
        """Called on reset, before any sample is generated again."""

    def reset(self) -> None:
        self._rng.bit_generator.state = self._rng_state
        self._samples = np.zeros((0, self._dim))
        self._restart()

    def samples(self, n: int) -> np.ndarray:
        """The first ``n`` samples (generating more as needed)."""
        while self._samples.shape[0] < n:
            self._samples = np.concatenate([self._samples, self._generate(self._rng, _CHUNK)])
        return self._samples[:n]

    def value(self, t_s: float) -> np.ndarray:
        s = max(t_s, 0.0) / self._period_s
        k = int(s)
        frac = s - k
        if self._samples.shape[0] < k + 2:
            self.samples(k + 2)
        a = self._samples[k]
        return a + frac * (self._samples[k + 1] - a)


def _unit(v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(v))
    if not n > 0:
        raise PlantConfigError(f"{name} must be a non-zero vector", name)
    return v / n


class GaussianGust(_SampledProcess):
    """The seed's Gaussian gust along an axis, continuous (linear between draws)."""

    def __init__(self, config: GaussianGustConfig, rng: np.random.Generator) -> None:
        super().__init__(rng, config.period_s, 1)
        self.config = config
        self._axis = _unit(config.axis_ned, "axis_ned")

    def _generate(self, rng, n):
        c = self.config
        d = rng.normal(0.0, c.sigma_mps, n)
        lim = c.clip_sigma * c.sigma_mps
        return np.clip(d, -lim, lim)[:, None]

    def draws_mps(self, n: int) -> np.ndarray:
        """The first ``n`` gust values (at t = k * period_s)."""
        return self.samples(n)[:, 0].copy()

    def velocity_ned_mps(self, t_s: float) -> np.ndarray:
        return self.value(t_s)[0] * self._axis


def _shaping_filter(order: int, t_s: float):
    """Continuous (A, B, C, P) of the Dryden shaping filter scaled to unit output variance;
    P is the stationary state covariance."""
    if order == 1:
        a = np.array([[-1.0 / t_s]])
        b = np.array([[1.0]])
        c = np.array([[1.0]])
    else:
        # (1 + sqrt3 T s) / (1 + T s)^2 = (sqrt3/T s + 1/T^2) / (s^2 + 2/T s + 1/T^2)
        a = np.array([[0.0, 1.0], [-1.0 / t_s**2, -2.0 / t_s]])
        b = np.array([[0.0], [1.0]])
        c = np.array([[1.0 / t_s**2, math.sqrt(3.0) / t_s]])
    from scipy.linalg import solve_continuous_lyapunov

    p = solve_continuous_lyapunov(a, -b @ b.T)
    c = c / math.sqrt(float((c @ p @ c.T)[0, 0]))
    return a, b, c, p


def _discretise(a: np.ndarray, b: np.ndarray, dt: float):
    """Exact zero-mean discretisation: x+ = Phi x + w, cov(w) = Qd (Van Loan)."""
    from scipy.linalg import expm

    n = a.shape[0]
    m = np.zeros((2 * n, 2 * n))
    m[:n, :n] = -a
    m[:n, n:] = b @ b.T
    m[n:, n:] = a.T
    e = expm(m * dt)
    phi = e[n:, n:].T
    qd = phi @ e[:n, n:]
    return phi, 0.5 * (qd + qd.T)


class DrydenTurbulence(_SampledProcess):
    """Dryden turbulence (u along ``axis_ned``, v to its right, w down), zero mean."""

    def __init__(self, config: DrydenConfig, rng: np.random.Generator) -> None:
        super().__init__(rng, 1.0 / config.sample_rate_hz, 3)
        self.config = config
        speed = config.speed_mps()
        if not speed > 0:
            raise PlantConfigError(
                "dryden needs airspeed_mps > 0 (or mean_wind_speed_6m_mps > 0)", "airspeed_mps"
            )
        self.sigma_mps = config.sigmas_mps()
        self.length_scale_m = config.length_scales_m()
        self.time_constant_s = self.length_scale_m / speed
        u = np.asarray(config.axis_ned, dtype=float).copy()
        u[2] = 0.0
        u = _unit(u, "axis_ned")
        down = np.array([0.0, 0.0, 1.0])
        self._basis = np.stack([u, np.cross(down, u), down], axis=1)  # columns u, v, w in NED
        self._filters = []
        for i, order in enumerate((1, 2, 2)):
            a, b, c, p = _shaping_filter(order, float(self.time_constant_s[i]))
            phi, qd = _discretise(a, b, self._period_s)
            self._filters.append((phi, _chol(qd), _chol(p), c[0] * self.sigma_mps[i]))
        self._restart()

    def _restart(self) -> None:
        self._x = None

    def _generate(self, rng, n):
        if self._x is None:  # start in the stationary distribution
            self._x = [lp @ rng.standard_normal(lp.shape[0]) for _, _, lp, _ in self._filters]
        out = np.empty((n, 3))
        noise = [rng.standard_normal((n, f[0].shape[0])) for f in self._filters]
        for i, (phi, lq, _, c) in enumerate(self._filters):
            drive = (noise[i] @ lq.T).tolist()
            col = [0.0] * n
            if phi.shape[0] == 1:
                (p00,), (c0,) = phi[0].tolist(), c.tolist()
                x0 = float(self._x[i][0])
                for k in range(n):
                    col[k] = c0 * x0
                    x0 = p00 * x0 + drive[k][0]
                self._x[i] = np.array([x0])
            else:
                (p00, p01), (p10, p11) = phi.tolist()
                c0, c1 = c.tolist()
                x0, x1 = (float(v) for v in self._x[i])
                for k in range(n):
                    col[k] = c0 * x0 + c1 * x1
                    dk = drive[k]
                    x0, x1 = p00 * x0 + p01 * x1 + dk[0], p10 * x0 + p11 * x1 + dk[1]
                self._x[i] = np.array([x0, x1])
            out[:, i] = col
        return out @ self._basis.T

    def velocity_ned_mps(self, t_s: float) -> np.ndarray:
        return self.value(t_s).copy()

    def samples_uvw(self, n: int) -> np.ndarray:
        """The first ``n`` samples in the turbulence axes (u, v, w), at k / sample_rate_hz."""
        return self.samples(n) @ self._basis


def _chol(m: np.ndarray) -> np.ndarray:
    w, v = np.linalg.eigh(0.5 * (m + m.T))
    return v * np.sqrt(np.maximum(w, 0.0))


class SumWind:
    """The sum of wind components; ``set_time_origin`` goes to those that have one."""

    def __init__(self, components) -> None:
        self.components = list(components)

    def velocity_ned_mps(self, t_s: float) -> np.ndarray:
        v = np.zeros(3)
        for c in self.components:
            v += c.velocity_ned_mps(t_s)
        return v

    def set_time_origin(self, t_s: float) -> None:
        for c in self.components:
            if hasattr(c, "set_time_origin"):
                c.set_time_origin(t_s)

    def reset(self) -> None:
        for c in self.components:
            c.reset()


# ---- building from a mapping (pydantic, ``core.config``: errors name the field path) --------
_FORBID = ConfigDict(extra="forbid")
Vec3 = tuple[FiniteFloat, FiniteFloat, FiniteFloat]
WindVec3 = tuple[WindComponent, WindComponent, WindComponent]
Seed = Annotated[int, Field(ge=0, strict=True)]


class _Event(BaseModel):
    model_config = _FORBID

    at_s: FiniteFloat
    steady_ned_mps: WindVec3


class _GaussianGust(BaseModel):
    model_config = _FORBID

    model: Literal["gaussian"] = "gaussian"
    sigma_mps: WindSigma = GaussianGustConfig.sigma_mps
    period_s: Period = GaussianGustConfig.period_s
    axis_ned: Vec3 = GaussianGustConfig.axis_ned
    clip_sigma: PositiveFloat = GaussianGustConfig.clip_sigma
    seed: Seed | None = None

    @model_validator(mode="after")
    def _axis(self) -> _GaussianGust:
        if not float(np.linalg.norm(self.axis_ned)) > 0:
            raise FieldError("axis_ned", "must be a non-zero vector")
        return self

    def to_config(self) -> GaussianGustConfig:
        return GaussianGustConfig(sigma_mps=self.sigma_mps, period_s=self.period_s,
                                  axis_ned=tuple(_unit(self.axis_ned, "axis_ned")),
                                  clip_sigma=self.clip_sigma, seed=self.seed)


class _DrydenGust(BaseModel):
    model_config = _FORBID

    model: Literal["dryden"]
    mean_wind_speed_6m_mps: NonNegativeFloat = DrydenConfig.mean_wind_speed_6m_mps
    altitude_m: NonNegativeFloat = DrydenConfig.altitude_m
    airspeed_mps: PositiveFloat | None = None
    #: one value for the three axes, or (u, v, w)
    sigma_mps: WindSigma | tuple[WindSigma, WindSigma, WindSigma] | None = None
    length_scale_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat] | None = None
    axis_ned: Vec3 = DrydenConfig.axis_ned
    sample_rate_hz: Rate = DrydenConfig.sample_rate_hz
    seed: Seed | None = None

    @model_validator(mode="after")
    def _consistent(self) -> _DrydenGust:
        if not math.hypot(self.axis_ned[0], self.axis_ned[1]) > 0:
            raise FieldError("axis_ned", "must have a horizontal part")
        if not (self.mean_wind_speed_6m_mps if self.airspeed_mps is None
                else self.airspeed_mps) > 0:
            raise FieldError("airspeed_mps", "dryden needs airspeed_mps > 0 (or "
                             "mean_wind_speed_6m_mps > 0)")
        return self

    def to_config(self) -> DrydenConfig:
        sig = self.sigma_mps
        return DrydenConfig(
            mean_wind_speed_6m_mps=self.mean_wind_speed_6m_mps, altitude_m=self.altitude_m,
            airspeed_mps=self.airspeed_mps,
            sigma_mps=(sig,) * 3 if isinstance(sig, float) else sig,
            length_scale_m=self.length_scale_m, axis_ned=self.axis_ned,
            sample_rate_hz=self.sample_rate_hz, seed=self.seed)


class _Scheduled(BaseModel):
    model_config = _FORBID

    steady_ned_mps: WindVec3 = (0.0, 0.0, 0.0)
    events: list[_Event] = []
    time_origin_s: FiniteFloat = 0.0

    def to_config(self) -> ScheduledWindConfig:
        return ScheduledWindConfig(
            steady_ned_mps=self.steady_ned_mps,
            events=tuple(WindEvent(e.at_s, e.steady_ned_mps) for e in self.events),
            time_origin_s=self.time_origin_s)


class WindFile(_Scheduled):
    """A mission's ``wind:`` mapping (see :func:`wind_from_config`); ``gust`` is validated by
    :func:`gust_config_from_dict` (its ``model`` picks the schema)."""

    gust: dict | None = None


_GUSTS = {"gaussian": _GaussianGust, "dryden": _DrydenGust}


def gust_config_from_dict(d: dict) -> GaussianGustConfig | DrydenConfig:
    """``{model: gaussian, sigma_mps, period_s, axis_ned, clip_sigma, seed}`` or
    ``{model: dryden, mean_wind_speed_6m_mps, altitude_m, ...}``; errors name ``gust.FIELD``."""
    model = d.get("model", "gaussian") if isinstance(d, dict) else None
    if isinstance(d, dict) and model not in _GUSTS:
        raise PlantConfigError.at("wind", "gust.model", "gust model must be 'gaussian' or "
                                  f"'dryden', got {model!r}")
    return validate(_GUSTS.get(model, _GaussianGust), d, "wind", error=PlantConfigError,
                    what="wind mapping", prefix=("gust",)).to_config()


def scheduled_config_from_dict(d: dict) -> ScheduledWindConfig:
    """The steady part of a ``wind:`` mapping (``steady_ned_mps``, ``events``,
    ``time_origin_s``)."""
    return validate(_Scheduled, d, "wind", error=PlantConfigError, what="wind mapping").to_config()


def make_gust(config: GaussianGustConfig | DrydenConfig, rng: np.random.Generator):
    """The gust component of a config (its own ``default_rng(seed)`` if the config has one)."""
    if config.seed is not None:
        rng = np.random.default_rng(config.seed)
    if isinstance(config, GaussianGustConfig):
        return GaussianGust(config, rng)
    return DrydenTurbulence(config, rng)


def wind_from_config(d: dict | None, rng: np.random.Generator) -> SumWind:
    """Build a wind from a mission's ``wind:`` mapping::

        {steady_ned_mps: [0, 0, 0], events: [{at_s: 4.0, steady_ned_mps: [-1.5, 0, 0]}],
         gust: {model: gaussian, sigma_mps: 0.5, period_s: 0.5, axis_ned: [1, 0, 0], seed: 7}}

    Bad fields raise ``PlantConfigError`` naming the field path (``wind: gust.sigma_mps: ...``).
    """
    w = validate(WindFile, {} if d is None else d, "wind", error=PlantConfigError,
                 what="wind mapping")
    parts: list = [ScheduledWind(w.to_config())]
    if w.gust is not None:
        parts.append(make_gust(gust_config_from_dict(w.gust), rng))
    return SumWind(parts)
