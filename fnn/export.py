"""Export of a trained fuzzy-neural network to ``.npz`` and its pure-numpy inference.

This module never imports torch: the run-time controller loads a network trained off-line
(:mod:`fnn.anfis`) and evaluates it with numpy only.  The file holds ``centres`` and ``sigmas``
(n_inputs, n_mfs), ``rule_index`` (n_rules, n_inputs), ``consequents`` (n_rules, n_inputs + 1)
and ``output_range`` (2,), plus a ``format`` tag.  Inference is the same computation as
``Anfis.forward``: Gaussian log-memberships summed per rule, softmax (= product t-norm then
normalisation), first-order TSK consequents, ``mid + half * tanh``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

FORMAT = "fnn-gcs/anfis-v1"
_KEYS = ("centres", "sigmas", "rule_index", "consequents", "output_range")


class ExportError(ValueError):
    """A network file is missing, of another format or inconsistent."""


def save_npz(params: dict[str, np.ndarray], path: str | Path) -> Path:
    """Write the arrays of ``Anfis.numpy_params()`` to ``path`` (``.npz``)."""
    missing = [k for k in _KEYS if k not in params]
    if missing:
        raise ExportError(f"network parameters lack {missing[0]!r}")
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    np.savez(p, format=np.array(FORMAT), **{k: np.asarray(params[k]) for k in _KEYS})
    return p


@dataclass(frozen=True)
class NumpyAnfis:
    """Pure-numpy first-order TSK network (see the module docstring)."""

    centres: np.ndarray
    sigmas: np.ndarray
    rule_index: np.ndarray
    consequents: np.ndarray
    output_range: tuple[float, float]

    def __post_init__(self) -> None:
        n_in, n_mf = self.centres.shape
        if self.sigmas.shape != (n_in, n_mf) or (self.sigmas <= 0).any():
            raise ExportError("sigmas must match centres and be > 0")
        if self.rule_index.ndim != 2 or self.rule_index.shape[1] != n_in:
            raise ExportError("rule_index must be (n_rules, n_inputs)")
        if self.rule_index.min() < 0 or self.rule_index.max() >= n_mf:
            raise ExportError("rule_index out of range")
        if self.consequents.shape != (self.rule_index.shape[0], n_in + 1):
            raise ExportError("consequents must be (n_rules, n_inputs + 1)")

    @classmethod
    def from_params(cls, params: dict[str, np.ndarray]) -> NumpyAnfis:
        lo, hi = (float(v) for v in np.asarray(params["output_range"]).ravel())
        return cls(
            centres=np.asarray(params["centres"], dtype=float),
            sigmas=np.asarray(params["sigmas"], dtype=float),
            rule_index=np.asarray(params["rule_index"], dtype=np.int64),
            consequents=np.asarray(params["consequents"], dtype=float),
            output_range=(lo, hi),
        )

    @classmethod
    def load(cls, path: str | Path) -> NumpyAnfis:
        p = Path(path)
        if not p.is_file():
            raise ExportError(f"network file not found: {p}")
        with np.load(p, allow_pickle=False) as data:
            fmt = str(data["format"]) if "format" in data else "?"
            if fmt != FORMAT:
                raise ExportError(f"{p}: format {fmt!r}, expected {FORMAT!r}")
            return cls.from_params({k: data[k] for k in _KEYS})

    @property
    def n_inputs(self) -> int:
        return int(self.centres.shape[0])

    def predict(self, x) -> np.ndarray:
        """``x``: (N, n_inputs) or (n_inputs,) -> (N,) or a scalar array."""
        x = np.asarray(x, dtype=float)
        single = x.ndim == 1
        x2 = np.atleast_2d(x)
        log_mu = -((x2[:, :, None] - self.centres[None]) ** 2) / (2.0 * self.sigmas[None] ** 2)
        k = np.arange(self.n_inputs)
        log_w = log_mu[:, k[None, :], self.rule_index].sum(axis=2)
        log_w -= log_w.max(axis=1, keepdims=True)
        w = np.exp(log_w)
        nbar = w / w.sum(axis=1, keepdims=True)
        lin = x2 @ self.consequents[:, :-1].T + self.consequents[:, -1]  # (N, R)
        f = np.sum(nbar * lin, axis=1)
        lo, hi = self.output_range
        y = 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.tanh(f)
        return y[0] if single else y
