"""The seed's chapter 6.2 neural error compensation: a 2-30-1 log-sigmoid network that takes
the two models' total vertical thrust (Matlab/Simulink and SolidWorks CFD) and outputs the
corrected value, trained on the flight experiments of Table 6-1.

From section 6.2.1: "It takes its inputs from the two models (Matlab/Simulink and Solidworks)
... The input nodes receive directly the output data from the two models, the hidden nodes
process the data while the output node gives out the corrected value", "two input neurons, 30
neurons in the hidden layer with a log-sigmoid activation function, and a single output
neuron", "trained with data obtained from actual flight experiments".  So the inputs are
``thrust_simulink_N`` and ``thrust_cfd_N`` and the target is ``thrust_experiment_N``
(``data/table_6_1_vertical_thrust.csv``).  The table's "total vertical thrust" is the *net*
vertical force (rotor thrust minus weight: it is 0 at 226.9 rad/s, the hover speed of the
model's curve ``4 k_V V_ss(Omega)^2 = m g`` at 227.0 rad/s).

Network (as MATLAB's fitting networks): inputs and target mapped to [-1, 1] by the table's
min/max (``mapminmax``), ``h = logsig(W1 u + b1)``, ``y = w2 . h + b2`` (linear output).  The
seed trained with ``trainlm``; here ``scipy.optimize.least_squares(method="lm")`` on the ten
residuals plus ``sqrt(ridge) * theta`` (Levenberg-Marquardt needs at least as many residuals as
the 121 parameters; the small ridge is weight decay), from a seeded ``numpy.random.Generator``.

At any rotor speed (:class:`ThrustCompensator`) the inputs are formed as:

* Simulink input: the model's own static curve ``4 k_V V_ss(Omega)^2 - m g``
  (``params.thrust_per_volt2_n``, ``params.steady_voltage_v``);
* CFD input: a monotone (PCHIP) interpolation of the ten CFD points, evaluated in numpy from
  stored knots and slopes (scipy builds it, only numpy runs it);
* outside the table's speed range [226.9, 306.3] rad/s neither the CFD input nor the network
  is defined, so the compensated force is the model curve plus the correction at the nearest
  edge of the range, ``F_sim(Omega) + (F_net(edge) - F_sim(edge))`` -- continuous at the edges.

Run ``python -m fnn.compensation`` to retrain and rewrite ``configs/fnn/compensation_2_30_1.npz``
and print the comparison (see docs/FNN.md for the figures).
"""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from core.errors import BadInput
from core.resources import config_path, data_path
from core.vehicle import VehicleParams, load_vehicle

log = logging.getLogger(__name__)

TABLE_6_1 = data_path("table_6_1_vertical_thrust.csv")
DEFAULT_WEIGHTS = config_path("fnn", "compensation_2_30_1.npz")
N_HIDDEN = 30
FORMAT = "fnn-gcs/compensation-2-30-1-v1"
# The seed's figures (section 6.2.1), N.  Not derivable from the ten rows (see docs/FNN.md).
SEED_MAX_AVERAGE_ERROR_BEFORE_N = 0.11936
SEED_MAX_AVERAGE_ERROR_AFTER_N = 0.01879


class CompensationError(BadInput):
    """Missing or malformed compensation data or weights."""


@dataclass(frozen=True)
class Table61:
    omega_rad_s: np.ndarray
    experiment_n: np.ndarray
    simulink_n: np.ndarray
    cfd_n: np.ndarray

    @property
    def inputs(self) -> np.ndarray:
        return np.column_stack([self.simulink_n, self.cfd_n])


def load_table_6_1(path: str | Path = TABLE_6_1) -> Table61:
    """Read Table 6-1; checks the error columns equal experiment minus model."""
    p = Path(path)
    if not p.is_file():
        raise CompensationError(f"Table 6-1 file not found: {p}")
    d = np.genfromtxt(p, delimiter=",", names=True)
    need = ("motor_speed_rad_s", "thrust_experiment_N", "thrust_simulink_N", "thrust_cfd_N")
    missing = [k for k in need if k not in (d.dtype.names or ())]
    if missing:
        raise CompensationError(f"{p}: missing column {missing[0]!r}")
    t = Table61(*(np.asarray(d[k], dtype=float) for k in need))
    if not np.all(np.diff(t.omega_rad_s) > 0):
        raise CompensationError(f"{p}: motor speeds must increase")
    for col, model in (("error_simulink_N", t.simulink_n), ("error_cfd_N", t.cfd_n)):
        if col in d.dtype.names and not np.allclose(d[col], t.experiment_n - model, atol=1e-9):
            raise CompensationError(f"{p}: {col} is not experiment minus model")
    return t


# ---- the 2-30-1 network ---------------------------------------------------------------------
def _mapminmax(v, vmin, vmax):
    return 2.0 * (v - vmin) / (vmax - vmin) - 1.0


def _logsig(a):
    return 0.5 * (1.0 + np.tanh(0.5 * a))  # = 1 / (1 + exp(-a)), without overflow


@dataclass(frozen=True)
class CompensationNet:
    """2-30-1 network with min/max normalisation of inputs and target (pure numpy)."""

    w1: np.ndarray  # (30, 2)
    b1: np.ndarray  # (30,)
    w2: np.ndarray  # (30,)
    b2: float
    in_min: np.ndarray  # (2,)
    in_max: np.ndarray
    out_min: float
    out_max: float

    def __call__(self, inputs) -> np.ndarray:
        """``inputs``: (..., 2) of (Simulink, CFD) thrust in N -> corrected thrust, N."""
        u = _mapminmax(np.asarray(inputs, dtype=float), self.in_min, self.in_max)
        h = _logsig(u @ self.w1.T + self.b1)
        y = h @ self.w2 + self.b2
        return 0.5 * (y + 1.0) * (self.out_max - self.out_min) + self.out_min

    def theta(self) -> np.ndarray:
        return np.concatenate([self.w1.ravel(), self.b1, self.w2, [self.b2]])

    def with_theta(self, theta: np.ndarray) -> CompensationNet:
        n = N_HIDDEN
        return CompensationNet(
            w1=theta[: 2 * n].reshape(n, 2), b1=theta[2 * n: 3 * n], w2=theta[3 * n: 4 * n],
            b2=float(theta[4 * n]), in_min=self.in_min, in_max=self.in_max,
            out_min=self.out_min, out_max=self.out_max,
        )


def train_compensation(inputs, target, seed: int = 0, ridge: float = 1e-6,
                       rng: np.random.Generator | None = None) -> CompensationNet:
    """Levenberg-Marquardt fit of the 2-30-1 network (deterministic for a seed)."""
    from scipy.optimize import least_squares

    inputs = np.asarray(inputs, dtype=float)
    target = np.asarray(target, dtype=float)
    rng = rng if rng is not None else np.random.default_rng(seed)
    n = N_HIDDEN
    # Nguyen-Widrow-like start: hidden units spread over the normalised input square
    w1 = rng.uniform(-1.0, 1.0, (n, 2))
    w1 *= 0.7 * n ** 0.5 / np.linalg.norm(w1, axis=1, keepdims=True)
    b1 = rng.uniform(-1.0, 1.0, n) * np.abs(w1).sum(axis=1)
    w2 = rng.uniform(-0.5, 0.5, n)
    net0 = CompensationNet(
        w1=w1, b1=b1, w2=w2, b2=0.0,
        in_min=inputs.min(axis=0), in_max=inputs.max(axis=0),
        out_min=float(target.min()), out_max=float(target.max()),
    )
    scale = net0.out_max - net0.out_min
    sr = np.sqrt(ridge)

    def residuals(theta):
        net = net0.with_theta(theta)
        return np.concatenate([(net(inputs) - target) / scale, sr * theta])

    u = _mapminmax(inputs, net0.in_min, net0.in_max)  # (m, 2)
    reg = sr * np.eye(4 * n + 1)

    def jacobian(theta):
        net = net0.with_theta(theta)
        h = _logsig(u @ net.w1.T + net.b1)  # (m, n)
        g = net.w2 * h * (1.0 - h)  # d yhat / d b1
        dw1 = (g[:, :, None] * u[:, None, :]).reshape(len(u), 2 * n)
        j = np.hstack([dw1, g, h, np.ones((len(u), 1))])
        return np.vstack([0.5 * j, reg])  # d y / d yhat = scale / 2, residuals are / scale

    sol = least_squares(residuals, net0.theta(), jac=jacobian, method="lm", xtol=1e-9,
                        ftol=1e-9, gtol=1e-9, max_nfev=5_000)
    return net0.with_theta(sol.x)


def error_metrics(pred, target) -> dict[str, float]:
    e = np.asarray(target, dtype=float) - np.asarray(pred, dtype=float)
    return {
        "mean_abs_n": float(np.mean(np.abs(e))),
        "rms_n": float(np.sqrt(np.mean(e**2))),
        "mean_n": float(np.mean(e)),
        "max_abs_n": float(np.max(np.abs(e))),
    }


def leave_one_out(table: Table61, seed: int = 0, ridge: float = 1e-6) -> np.ndarray:
    """Prediction at each row from a network trained on the other nine rows."""
    x, y = table.inputs, table.experiment_n
    out = np.empty_like(y)
    for k in range(len(y)):
        keep = np.arange(len(y)) != k
        net = train_compensation(x[keep], y[keep], seed=seed, ridge=ridge)
        out[k] = net(x[k])
    return out


def comparison(table: Table61, net: CompensationNet, loo_pred: np.ndarray | None) -> dict:
    """Errors against the experiment: each model before, the network after (fit and LOO)."""
    y = table.experiment_n
    res = {
        "before": {"simulink": error_metrics(table.simulink_n, y),
                   "cfd": error_metrics(table.cfd_n, y)},
        "after_training_fit": error_metrics(net(table.inputs), y),
        "seed": {"max_average_error_before_n": SEED_MAX_AVERAGE_ERROR_BEFORE_N,
                 "max_average_error_after_n": SEED_MAX_AVERAGE_ERROR_AFTER_N},
    }
    if loo_pred is not None:
        res["after_leave_one_out"] = error_metrics(loo_pred, y)
    return res


# ---- PCHIP evaluated in numpy ---------------------------------------------------------------
def _hermite(x, knots, values, slopes):
    x = np.clip(np.asarray(x, dtype=float), knots[0], knots[-1])
    k = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, len(knots) - 2)
    h = knots[k + 1] - knots[k]
    t = (x - knots[k]) / h
    t2, t3 = t * t, t * t * t
    return ((2 * t3 - 3 * t2 + 1) * values[k] + (t3 - 2 * t2 + t) * h * slopes[k]
            + (-2 * t3 + 3 * t2) * values[k + 1] + (t3 - t2) * h * slopes[k + 1])


# ---- run-time compensator -------------------------------------------------------------------
@dataclass(frozen=True)
class ThrustCompensator:
    """Compensated thrust at any rotor speed (pure numpy; see the module docstring)."""

    net: CompensationNet
    cfd_knots_rad_s: np.ndarray
    cfd_values_n: np.ndarray
    cfd_slopes_n_s_per_rad: np.ndarray
    thrust_per_volt2_n: float
    motor_quad_v_s2: float
    motor_speed_constant_v_s_per_rad: float
    weight_n: float

    def simulink_net_force_n(self, omega_rad_s) -> np.ndarray:
        """The model's static curve: 4 k_V V_ss(Omega)^2 - m g (all four rotors at Omega)."""
        w = np.asarray(omega_rad_s, dtype=float)
        v = self.motor_quad_v_s2 * w**2 + self.motor_speed_constant_v_s_per_rad * w
        return 4.0 * self.thrust_per_volt2_n * v**2 - self.weight_n

    def cfd_net_force_n(self, omega_rad_s) -> np.ndarray:
        """Monotone (PCHIP) interpolation of the ten CFD points (clamped at the ends)."""
        return _hermite(omega_rad_s, self.cfd_knots_rad_s, self.cfd_values_n,
                        self.cfd_slopes_n_s_per_rad)

    @property
    def speed_range_rad_s(self) -> tuple[float, float]:
        return float(self.cfd_knots_rad_s[0]), float(self.cfd_knots_rad_s[-1])

    def net_vertical_force_n(self, omega_rad_s) -> np.ndarray:
        """Compensated total vertical force minus weight (N, up positive), all rotors at Omega."""
        w = np.asarray(omega_rad_s, dtype=float)
        lo, hi = self.speed_range_rad_s
        edge = np.clip(w, lo, hi)
        x = np.stack([self.simulink_net_force_n(edge), self.cfd_net_force_n(edge)], axis=-1)
        correction = self.net(x) - self.simulink_net_force_n(edge)
        return self.simulink_net_force_n(w) + correction

    def rotor_thrust_n(self, omega_rad_s) -> np.ndarray:
        """Compensated thrust of one rotor at Omega: (net force + weight) / 4."""
        return (self.net_vertical_force_n(omega_rad_s) + self.weight_n) / 4.0

    # ---- persistence --------------------------------------------------------------------
    def save(self, path: str | Path, seed: int | None = None) -> Path:
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        n = self.net
        np.savez(p, format=np.array(FORMAT), w1=n.w1, b1=n.b1, w2=n.w2, b2=np.array(n.b2),
                 in_min=n.in_min, in_max=n.in_max, out_min=np.array(n.out_min),
                 out_max=np.array(n.out_max), cfd_knots_rad_s=self.cfd_knots_rad_s,
                 cfd_values_n=self.cfd_values_n,
                 cfd_slopes_n_s_per_rad=self.cfd_slopes_n_s_per_rad,
                 seed=np.array(-1 if seed is None else seed))
        return p

    @classmethod
    def load(cls, path: str | Path = DEFAULT_WEIGHTS,
             params: VehicleParams | None = None) -> ThrustCompensator:
        p = Path(path)
        if not p.is_file():
            raise CompensationError(f"compensation weights not found: {p}")
        with np.load(p, allow_pickle=False) as d:
            if "format" not in d or str(d["format"]) != FORMAT:
                raise CompensationError(f"{p}: not a {FORMAT} file")
            net = CompensationNet(w1=d["w1"], b1=d["b1"], w2=d["w2"], b2=float(d["b2"]),
                                  in_min=d["in_min"], in_max=d["in_max"],
                                  out_min=float(d["out_min"]), out_max=float(d["out_max"]))
            knots, values, slopes = (d["cfd_knots_rad_s"], d["cfd_values_n"],
                                     d["cfd_slopes_n_s_per_rad"])
        return cls.build(net, knots, values, slopes, params)

    @classmethod
    def build(cls, net, knots, values, slopes=None, params: VehicleParams | None = None):
        params = params if params is not None else load_vehicle()
        if slopes is None:
            from scipy.interpolate import PchipInterpolator

            slopes = PchipInterpolator(knots, values).derivative()(knots)
        return cls(net=net, cfd_knots_rad_s=np.asarray(knots, float),
                   cfd_values_n=np.asarray(values, float),
                   cfd_slopes_n_s_per_rad=np.asarray(slopes, float),
                   thrust_per_volt2_n=params.thrust_per_volt2_n,
                   motor_quad_v_s2=params.motor_quad_v_s2,
                   motor_speed_constant_v_s_per_rad=params.motor_speed_constant_v_s_per_rad,
                   weight_n=params.weight_n)


@lru_cache(maxsize=1)
def default_compensator() -> ThrustCompensator:
    """The committed network (``configs/fnn/compensation_2_30_1.npz``) on the seed's vehicle."""
    return ThrustCompensator.load(DEFAULT_WEIGHTS)


def compensated_thrust_n(omega_rad_s, compensator: ThrustCompensator | None = None):
    """Per-rotor compensated thrust (N) at rotor speed(s) ``omega_rad_s``."""
    return (compensator or default_compensator()).rotor_thrust_n(omega_rad_s)


def compensated_net_force_n(omega_rad_s, compensator: ThrustCompensator | None = None):
    """Compensated net vertical force (total thrust minus weight, N) with all rotors at Omega."""
    return (compensator or default_compensator()).net_vertical_force_n(omega_rad_s)


def build_default(seed: int = 0, with_loo: bool = True) -> tuple[ThrustCompensator, dict]:
    """Train on Table 6-1 and return the compensator and the comparison figures."""
    table = load_table_6_1()
    net = train_compensation(table.inputs, table.experiment_n, seed=seed)
    comp = ThrustCompensator.build(net, table.omega_rad_s, table.cfd_n)
    loo = leave_one_out(table, seed=seed) if with_loo else None
    return comp, comparison(table, net, loo)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Train the chapter 6.2 compensation network.")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=DEFAULT_WEIGHTS)
    args = ap.parse_args(argv)
    comp, figures = build_default(seed=args.seed)
    comp.save(args.out, seed=args.seed)
    print(json.dumps(figures, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())


def plant_correction(params: VehicleParams | None = None,
                     compensator: ThrustCompensator | None = None, knots: int = 16,
                     check_points: int = 2001) -> tuple[tuple[float, ...], tuple[float, float],
                                                        float]:
    """The network's per-rotor thrust correction as the plant's knot table
    (``VehicleParams.thrust_correction_n`` over ``thrust_correction_range_rad_s``).

    Outside the table's speeds the correction is held at the nearest edge (as
    ``net_vertical_force_n`` does), which is what the plant's table does too.  Returns
    ``(values, (lo, hi), max_error_n)``; the error of the linear interpolation against the
    network itself, on a fine grid over the range."""
    params = params if params is not None else load_vehicle()
    comp = compensator or default_compensator()
    lo, hi = comp.speed_range_rad_s

    def correction(w):
        vss = params.steady_voltage_v(w)
        return comp.rotor_thrust_n(w) - params.thrust_per_volt2_n * vss * vss

    k = np.linspace(lo, hi, knots)
    values = correction(k)
    w = np.linspace(lo, hi, check_points)
    err = float(np.max(np.abs(np.interp(w, k, values) - correction(w))))
    return tuple(float(v) for v in values), (float(lo), float(hi)), err
