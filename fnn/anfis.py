"""The fuzzy-neural network of the seed's section 7.3 (figure 7-7) in torch, and its hybrid
training (section 7.4.1.1).

Layers (ANFIS-style, first-order Takagi-Sugeno):

1. **membership** -- every input ``k`` has ``M`` Gaussian terms with learnable centres
   ``c[k, m]`` and widths ``sigma[k, m]`` (clamped to ``>= sigma_min``, so never zero or
   negative);
2. **rule** -- each rule picks one term per input (the full grid, or a reduced list of index
   tuples); its firing strength is the product of its terms' memberships;
3. **normalisation** -- firing strengths divided by their sum.  Layers 2 and 3 are computed
   together as a softmax over the log-memberships' sums, which is the same quantity but cannot
   underflow to 0/0 far from every centre (a NaN source of naive ANFIS code);
4. **consequent** -- rule ``r`` outputs ``p_r . x + q_r``; the network's pre-activation is
   ``f = sum_r nbar_r (p_r . x + q_r)``;
5. **output** -- ``y = mid + half * tanh(f)``, scaled to the actuator range ``[lo, hi]``
   (the seed: "a hyperbolic tangent was used as the activation function to give activated
   nodes values between -1 and 1").

Hybrid training, one epoch = (a) least squares for the consequents with the memberships fixed,
(b) back-propagation (Adam) for the membership parameters with the consequents fixed.  ``f`` is
linear in the consequents but ``y`` is not, so (a) fits in the **pre-tanh domain**: the target
is ``atanh(clip((y - mid) / half, -1 + delta, 1 - delta))`` and ``torch.linalg.lstsq`` solves
the ridge-augmented system ``[A; sqrt(lambda) I] theta = [z; 0]``.  (b) then minimises the MSE in
the output domain, which is what is reported.  The data are split into training, test and
validation sets (the seed's usage: training tunes the model, the *test* set decides when to
stop -- early stopping with patience, best-test-epoch parameters restored -- and the validation
set reports performance).  Learning curves (MSE per epoch of all three) can be saved as JSON and
as a PNG like figure 7-14.

Deterministic for a seed: the split comes from a ``numpy.random.Generator``, initial membership
parameters from the input ranges, ``torch.manual_seed`` is set, and torch runs with a fixed
thread count inside :func:`train_anfis` (restored afterwards).  Non-finite losses restore the
last good parameters and halve the learning rate.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import logging
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import nn

log = logging.getLogger(__name__)


class AnfisError(ValueError):
    """Bad network specification or training data."""


@dataclass(frozen=True)
class AnfisSpec:
    """Shape of the network: input ranges (for initialising the terms), terms per input, rule
    set (``None`` = full grid, else tuples of one term index per input), output range."""

    input_ranges: tuple[tuple[float, float], ...]
    n_mfs: int = 7
    output_range: tuple[float, float] = (-1.0, 1.0)
    rules: tuple[tuple[int, ...], ...] | None = None
    sigma_min: float = 1e-3

    def __post_init__(self) -> None:
        if not self.input_ranges:
            raise AnfisError("at least one input is needed")
        if any(not hi > lo for lo, hi in self.input_ranges):
            raise AnfisError("every input range needs hi > lo")
        if self.n_mfs < 2:
            raise AnfisError("at least two membership functions per input are needed")
        lo, hi = self.output_range
        if not hi > lo:
            raise AnfisError("output_range needs hi > lo")
        if self.rules is not None:
            for r in self.rules:
                if len(r) != self.n_inputs or any(not 0 <= m < self.n_mfs for m in r):
                    raise AnfisError(f"rule {r} must pick one term index per input")

    @property
    def n_inputs(self) -> int:
        return len(self.input_ranges)

    def rule_index(self) -> np.ndarray:
        if self.rules is not None:
            return np.asarray(self.rules, dtype=np.int64).reshape(-1, self.n_inputs)
        grid = itertools.product(range(self.n_mfs), repeat=self.n_inputs)
        return np.asarray(list(grid), dtype=np.int64)


class Anfis(nn.Module):
    """First-order TSK fuzzy-neural network with a tanh output (float64)."""

    def __init__(self, spec: AnfisSpec):
        super().__init__()
        self.spec = spec
        m = spec.n_mfs
        centres, sigmas = [], []
        for lo, hi in spec.input_ranges:
            c = np.linspace(lo, hi, m)
            h = (hi - lo) / (m - 1)
            centres.append(c)
            sigmas.append(np.full(m, h / (2.0 * math.sqrt(2.0 * math.log(2.0)))))
        dt = torch.float64
        self.centres = nn.Parameter(torch.tensor(np.array(centres), dtype=dt))
        self.sigmas = nn.Parameter(torch.tensor(np.array(sigmas), dtype=dt))
        idx = torch.tensor(spec.rule_index())
        self.register_buffer("rule_index", idx)
        n_rules = idx.shape[0]
        self.register_buffer("consequents", torch.zeros(n_rules, spec.n_inputs + 1, dtype=dt))
        lo, hi = spec.output_range
        self.out_mid = 0.5 * (lo + hi)
        self.out_half = 0.5 * (hi - lo)

    @property
    def n_rules(self) -> int:
        return int(self.rule_index.shape[0])

    def normalised_firing(self, x: torch.Tensor) -> torch.Tensor:
        """Layers 1-3: (N, n_inputs) -> (N, n_rules), rows summing to 1."""
        sig = self.sigmas.clamp(min=self.spec.sigma_min)
        log_mu = -((x[:, :, None] - self.centres[None]) ** 2) / (2.0 * sig[None] ** 2)
        k = torch.arange(self.spec.n_inputs)
        log_w = log_mu[:, k[None, :], self.rule_index].sum(dim=2)  # (N, R)
        return torch.softmax(log_w, dim=1)

    def design_matrix(self, x: torch.Tensor) -> torch.Tensor:
        """The consequents' regressors: f = design_matrix(x) @ consequents.ravel()."""
        nbar = self.normalised_firing(x)
        xe = torch.cat([x, torch.ones(x.shape[0], 1, dtype=x.dtype)], dim=1)  # (N, n+1)
        return (nbar[:, :, None] * xe[:, None, :]).reshape(x.shape[0], -1)

    def pre_activation(self, x: torch.Tensor) -> torch.Tensor:
        return self.design_matrix(x) @ self.consequents.reshape(-1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.out_mid + self.out_half * torch.tanh(self.pre_activation(x))

    def numpy_params(self) -> dict[str, np.ndarray]:
        """Everything :class:`fnn.export.NumpyAnfis` needs (plain numpy arrays)."""
        return {
            "centres": self.centres.detach().cpu().numpy().copy(),
            "sigmas": self.sigmas.detach().clamp(min=self.spec.sigma_min).cpu().numpy().copy(),
            "rule_index": self.rule_index.cpu().numpy().copy(),
            "consequents": self.consequents.cpu().numpy().copy(),
            "output_range": np.asarray(self.spec.output_range, dtype=float),
        }


@dataclass(frozen=True)
class TrainConfig:
    max_epochs: int = 60
    gd_steps_per_epoch: int = 10
    learning_rate: float = 0.01
    ridge: float = 1e-8
    atanh_margin: float = 1e-6
    patience: int = 10
    split: tuple[float, float, float] = (0.7, 0.15, 0.15)  # train, test, validation
    seed: int = 0
    torch_threads: int = 1


@dataclass
class TrainResult:
    net: Anfis
    curves: dict[str, list[float]]
    best_epoch: int
    mse: dict[str, float]
    nan_recoveries: int = 0
    splits: dict[str, np.ndarray] = field(default_factory=dict)


@contextlib.contextmanager
def torch_threads(n: int):
    """Run torch with ``n`` intra-op threads, restoring the previous setting afterwards."""
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def split_indices(n: int, fractions, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Random train/test/validation index sets (sizes from ``fractions``)."""
    f = np.asarray(fractions, dtype=float)
    if f.shape != (3,) or (f <= 0).any():
        raise AnfisError("split must be three positive fractions (train, test, validation)")
    f = f / f.sum()
    perm = rng.permutation(n)
    n_test = max(1, int(round(f[1] * n)))
    n_val = max(1, int(round(f[2] * n)))
    n_train = n - n_test - n_val
    if n_train < 1:
        raise AnfisError(f"too few samples ({n}) to split")
    return {
        "train": np.sort(perm[:n_train]),
        "test": np.sort(perm[n_train:n_train + n_test]),
        "validation": np.sort(perm[n_train + n_test:]),
    }


def fit_consequents(net: Anfis, x: torch.Tensor, y: torch.Tensor, ridge: float,
                    margin: float) -> None:
    """Least squares for the consequents in the pre-tanh domain (memberships fixed)."""
    with torch.no_grad():
        a = net.design_matrix(x)
        u = ((y - net.out_mid) / net.out_half).clamp(-1.0 + margin, 1.0 - margin)
        z = torch.atanh(u)
        p = a.shape[1]
        a_aug = torch.cat([a, math.sqrt(ridge) * torch.eye(p, dtype=a.dtype)], dim=0)
        z_aug = torch.cat([z, torch.zeros(p, dtype=z.dtype)])
        theta = torch.linalg.lstsq(a_aug, z_aug[:, None]).solution[:, 0]
        if torch.isfinite(theta).all():
            net.consequents.copy_(theta.reshape(net.consequents.shape))
        else:
            log.warning("least-squares consequents not finite; kept the previous ones")


def _mse(net: Anfis, x: torch.Tensor, y: torch.Tensor) -> float:
    with torch.no_grad():
        return float(torch.mean((net(x) - y) ** 2))


def train_anfis(x, y, spec: AnfisSpec, config: TrainConfig = TrainConfig(),
                rng: np.random.Generator | None = None) -> TrainResult:
    """Hybrid training (least squares + back-propagation) with early stopping on the test set.

    ``x`` is (N, n_inputs), ``y`` is (N,) inside ``spec.output_range``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float).ravel()
    if x.ndim != 2 or x.shape[1] != spec.n_inputs or x.shape[0] != y.shape[0]:
        raise AnfisError(f"x must be (N, {spec.n_inputs}) and y (N,), got {x.shape}, {y.shape}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise AnfisError("training data must be finite")
    rng = rng if rng is not None else np.random.default_rng(config.seed)
    splits = split_indices(len(y), config.split, rng)
    with torch_threads(config.torch_threads):
        torch.manual_seed(config.seed)
        net = Anfis(spec)
        t = {k: (torch.tensor(x[v]), torch.tensor(y[v])) for k, v in splits.items()}
        xt, yt = t["train"]
        opt = torch.optim.Adam([net.centres, net.sigmas], lr=config.learning_rate)
        curves: dict[str, list[float]] = {"train": [], "test": [], "validation": []}
        best = (math.inf, -1, {k: v.clone() for k, v in net.state_dict().items()})
        good_state = best[2]
        lr = config.learning_rate
        recoveries = 0
        stale = 0
        for epoch in range(config.max_epochs):
            fit_consequents(net, xt, yt, config.ridge, config.atanh_margin)
            for _ in range(config.gd_steps_per_epoch):
                opt.zero_grad()
                loss = torch.mean((net(xt) - yt) ** 2)
                if not torch.isfinite(loss):
                    break
                loss.backward()
                opt.step()
                with torch.no_grad():
                    net.sigmas.clamp_(min=spec.sigma_min)
            finite = all(torch.isfinite(p).all() for p in net.parameters())
            losses = {k: _mse(net, *t[k]) for k in curves}
            if not finite or not all(math.isfinite(v) for v in losses.values()):
                recoveries += 1
                lr *= 0.5
                net.load_state_dict(good_state)
                opt = torch.optim.Adam([net.centres, net.sigmas], lr=lr)
                log.warning("non-finite training state at epoch %d; restored, lr=%g", epoch, lr)
                if recoveries > 5:
                    break
                continue
            good_state = {k: v.clone() for k, v in net.state_dict().items()}
            for k, v in losses.items():
                curves[k].append(v)
            if losses["test"] < best[0]:
                best = (losses["test"], epoch, good_state)
                stale = 0
            else:
                stale += 1
                if stale >= config.patience:
                    break
        net.load_state_dict(best[2])
        mse = {k: _mse(net, *t[k]) for k in curves}
    return TrainResult(net=net, curves=curves, best_epoch=best[1], mse=mse,
                       nan_recoveries=recoveries, splits=splits)


def save_learning_curves(result: TrainResult, json_path: str | Path,
                         png_path: str | Path | None = None, title: str = "FNN") -> None:
    """Learning curves as JSON and (optionally) a PNG in the manner of figure 7-14."""
    json_path = Path(json_path)
    json_path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"curves": result.curves, "best_epoch": result.best_epoch, "mse": result.mse,
           "nan_recoveries": result.nan_recoveries}
    json_path.write_text(json.dumps(doc, indent=1))
    if png_path is None:
        return
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(6.4, 4.0))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    for name, style in (("train", "b-"), ("validation", "g-"), ("test", "r-")):
        ax.semilogy(result.curves[name], style, label=name.capitalize())
    if result.best_epoch >= 0:
        best = result.curves["test"][result.best_epoch]
        ax.semilogy([result.best_epoch], [best], "ko", mfc="none", label="Best")
        ax.set_title(f"{title}: best test performance {best:.4g} at epoch {result.best_epoch}")
    ax.set_xlabel(f"{len(result.curves['train'])} epochs")
    ax.set_ylabel("Mean squared error (mse)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(str(png_path), dpi=100)
