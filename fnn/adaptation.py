"""On-line weight adaptation of the fuzzy-neural controller (seed section 7.4, Table 7-1).

Each sub-controller's integral input node ``∫e`` is fed through a weight ``w_k`` (the
connection ``e -> ∫`` of the input layer: the integrator accumulates ``w_k e``); as trained,
``w_k = 1``.  During flight the Table 7-1 system (``fnn.fuzzy_infer.FuzzyAdjuster``, the Sugeno
path) turns each loop's normalised error ``e_k`` (its ``e_scale``, clipped to (-1, 1)) and error
rate ``ė_k`` (``e_dot_scale``, clipped to (-3, 3)) into an adjustment in [0, 1]: large and
growing errors give a large adjustment, an error at rest or closing by itself a small one.
``a_k`` is that adjustment above its value at rest (``sugeno(0, 0)`` = 0.052: the VVS cell
blended with its neighbours' overlap), rescaled to [0, 1], so a loop at rest only leaks.
The update law, per control step ``dt``::

    dw_k/dt = gamma * a_k * (w_max - w_k)  -  leak * (w_k - 1)

then ``w_k`` is projected onto the box ``[w_min, w_max]`` (around the trained ``1``).  The first
term drives the weight up, at most to ``w_max``, while the error is large or growing (a wind
onset: the integral then builds up ``w`` times faster); the leakage pulls it back to the trained
weight when the loop is at rest.  With ``w_min <= 1 <= w_max`` the box is invariant under the
law (the rise term vanishes at ``w_max``, leakage is toward 1), so the projection only guards
against a bad starting file and rounding: the weights stay bounded whatever the error sequence
(``tests/test_fnn_flight.py`` drives it with a long adversarial sequence).

Integrating ``w e`` instead of scaling the integral's output means a change of weight never
makes the command jump: it changes how fast the integral builds up, not what has been built.
``--controller fnn-static`` flies without this module (``w = 1``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fnn import native
from fnn.fuzzy_infer import FuzzyAdjuster
from fnn.loops import LOOPS


@dataclass(frozen=True)
class AdaptationConfig:
    gamma_1_s: float = 2.0
    leak_1_s: float = 0.2
    w_min: float = 1.0
    w_max: float = 4.0
    #: the loops' normalised (e, ė) are multiplied by this before the Table 7-1 inference (the
    #: universes are (-1, 1) and (-3, 3); a well-tracking loop's normalised errors are ~1e-2,
    #: which without a gain never leave the ZO cell)
    error_gain: float = 1.0
    #: loops (LOOPS indices) that adapt; the others stay at 1
    loops: tuple[int, ...] = (0, 1, 2, 3)

    def __post_init__(self) -> None:
        if not (0 < self.w_min <= 1.0 <= self.w_max):
            raise ValueError("adaptation needs 0 < w_min <= 1 <= w_max")
        if self.gamma_1_s < 0 or self.leak_1_s < 0:
            raise ValueError("adaptation gains must be >= 0")
        if not self.error_gain > 0:
            raise ValueError("adaptation.error_gain must be > 0")

    @classmethod
    def from_dict(cls, d: dict) -> AdaptationConfig:
        kw = {k: d[k] for k in ("gamma_1_s", "leak_1_s", "w_min", "w_max", "error_gain") if k in d}
        kw = {k: float(v) for k, v in kw.items()}
        if "loops" in d:
            names = list(d["loops"])
            bad = [n for n in names if n not in LOOPS]
            if bad:
                raise ValueError(f"adaptation.loops: unknown loop {bad[0]!r}")
            kw["loops"] = tuple(LOOPS.index(n) for n in names)
        return cls(**kw)


class FuzzyAdaptation:
    """The update law of the module docstring for ``n_loops`` loops."""

    def __init__(self, config: AdaptationConfig, n_loops: int,
                 adjuster: FuzzyAdjuster | None = None, initial=None) -> None:
        self.config = config
        self.n_loops = n_loops
        self.adjuster = adjuster if adjuster is not None else FuzzyAdjuster.from_table()
        mask = np.zeros(n_loops, dtype=bool)
        mask[list(config.loops)] = True
        self.mask = mask
        #: the adjustment at rest (e = ė = 0): Table 7-1's VVS cell blended with its
        #: neighbours' overlap; only what exceeds it drives the weights up
        self.rest_adjustment = float(self.adjuster.sugeno(0.0, 0.0))
        et, dt_ = self.adjuster.e_terms, self.adjuster.e_dot_terms
        self._k = np.array([config.error_gain, et.lo, et.hi, dt_.lo, dt_.hi,
                            self.rest_adjustment, config.gamma_1_s, config.leak_1_s,
                            config.w_min, config.w_max], dtype=np.float64)
        self._te = np.array([np.asarray(v, float) for v in et._consts])
        self._td = np.array([np.asarray(v, float) for v in dt_._consts])
        self._singletons = np.ascontiguousarray(self.adjuster._singletons, dtype=np.float64)
        self.initial = np.ones(n_loops) if initial is None else \
            np.clip(np.asarray(initial, float), config.w_min, config.w_max)
        self.reset()

    def reset(self) -> None:
        self.weights = self.initial.copy()
        self.last_adjustment = np.zeros(self.n_loops)

    def update(self, dt_s: float, e_norm, e_dot_norm) -> np.ndarray:
        """One step: normalised (e, ė) per loop -> the weights (n_loops,) (compiled;
        :meth:`update_numpy` is the same law through ``FuzzyAdjuster.sugeno``)."""
        e = np.ascontiguousarray(e_norm, dtype=np.float64)
        n = len(e)
        w = self.weights[:n].copy()
        adj = np.empty(n)
        native.jit().update_kernel(float(dt_s), e,
                                   np.ascontiguousarray(e_dot_norm, dtype=np.float64),
                                   self._k, self._te, self._td, self._singletons, self.mask, w,
                                   adj)
        self.weights[:n] = w
        self.last_adjustment[:n] = adj
        return self.weights

    def kernel_args(self) -> tuple:
        """The arguments of :func:`update_kernel` after ``(dt, e, e_dot)``, for compiled
        callers (``fnn.kernels._fused_step``): constants, term sets, singletons, mask, then
        the weights and last adjustments, which the kernel updates in place."""
        return (self._k, self._te, self._td, self._singletons, self.mask, self.weights,
                self.last_adjustment)

    def update_numpy(self, dt_s: float, e_norm, e_dot_norm) -> np.ndarray:
        """The update law in numpy on ``FuzzyAdjuster.sugeno`` (the reference of ``update``)."""
        c = self.config
        n = len(e_norm)
        g = c.error_gain
        a = self.adjuster.sugeno(np.clip(g * np.asarray(e_norm, float), -1.0, 1.0),
                                 np.clip(g * np.asarray(e_dot_norm, float), -3.0, 3.0))
        a0 = self.rest_adjustment
        a = np.maximum(a - a0, 0.0) / (1.0 - a0)
        self.last_adjustment[:n] = a
        w = self.weights[:n]
        dw = c.gamma_1_s * a * (c.w_max - w) - c.leak_1_s * (w - 1.0)
        w = np.where(self.mask[:n], w + dt_s * dw, w)
        self.weights[:n] = np.minimum(np.maximum(w, c.w_min), c.w_max)
        return self.weights
