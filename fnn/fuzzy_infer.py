"""Vectorised numpy inference over the Table 7-1 rule base (the run-time path), and the same
system built with scikit-fuzzy's control API (the golden reference, and the benchmark's rival).

Two inferences:

* :meth:`FuzzyAdjuster.mamdani` -- min t-norm for the AND, min implication (clipping), max
  aggregation, centroid over the sampled output universe (``n_points``, default 201).  This is
  what ``skfuzzy.control`` computes; the centroid is the exact centroid of the piecewise-linear
  aggregated set (the formula of ``skfuzzy.defuzz.centroid``).  skfuzzy additionally inserts the
  points where each clipped set crosses its cut, and fuzzifies inputs by interpolating the
  sampled input sets: the two differ by a few 1e-3 at 201 points (tested within 1e-2).
* :meth:`FuzzyAdjuster.sugeno` -- product t-norm, singleton consequents at the output terms'
  centres, weighted average.  Smooth and cheaper; the variant used at run time.

Inputs outside their universes are clipped to the universe (as skfuzzy's interpolation does).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fnn.memberships import TermSet, memberships, seven_terms
from fnn.rules import RuleTable, load_rule_table


@dataclass(frozen=True)
class FuzzyAdjuster:
    """The 2-input, 7 x 7 weight-adjustment system of section 7.4."""

    e_terms: TermSet
    e_dot_terms: TermSet
    out_terms: TermSet
    table: RuleTable

    @classmethod
    def from_table(cls, table: RuleTable | None = None) -> FuzzyAdjuster:
        t = table if table is not None else load_rule_table()
        return cls(
            e_terms=seven_terms("e", *t.e_universe, names=t.terms_in),
            e_dot_terms=seven_terms("e_dot", *t.e_dot_universe, names=t.terms_in),
            out_terms=seven_terms("adjustment", *t.output_universe, names=t.terms_out),
            table=t,
        )

    def __post_init__(self) -> None:
        idx = self.table.out_index.ravel()  # rule r = j * 7 + i (row e_dot j, column e i)
        n_out = len(self.out_terms.names)
        object.__setattr__(self, "_onehot", idx[:, None] == np.arange(n_out)[None, :])
        # rules grouped by their output term, for one maximum.reduceat per call
        counts = np.bincount(idx, minlength=n_out)
        object.__setattr__(self, "_by_output", np.argsort(idx, kind="stable"))
        object.__setattr__(self, "_group_starts", np.concatenate([[0], np.cumsum(counts)[:-1]]))
        object.__setattr__(self, "_every_output_used", bool((counts > 0).all()))
        object.__setattr__(self, "_singletons", np.asarray(self.out_terms.centres)[idx])
        object.__setattr__(self, "_out_mf", {})

    def _output_sets(self, n_points: int) -> tuple[np.ndarray, ...]:
        """Sampled output universe, the output terms on it (K, P) and the centroid's weights
        (cached per n_points)."""
        got = self._out_mf.get(n_points)
        if got is None:
            x = self.out_terms.universe(n_points)
            got = (x, np.ascontiguousarray(memberships(self.out_terms, x).T),
                   *_centroid_weights(x))
            self._out_mf[n_points] = got
        return got

    # ---- shared pieces --------------------------------------------------------------------
    def _fuzzify(self, e, e_dot) -> tuple[np.ndarray, np.ndarray, tuple[int, ...]]:
        e = np.asarray(e, dtype=float)
        e_dot = np.asarray(e_dot, dtype=float)
        shape = np.broadcast_shapes(e.shape, e_dot.shape)
        if e.shape != shape or e_dot.shape != shape:
            e, e_dot = np.broadcast_arrays(e, e_dot)
        # np.minimum/np.maximum: several times cheaper than np.clip on tiny arrays
        e = np.minimum(np.maximum(e.reshape(-1), self.e_terms.lo), self.e_terms.hi)
        e_dot = np.minimum(np.maximum(e_dot.reshape(-1), self.e_dot_terms.lo), self.e_dot_terms.hi)
        return memberships(self.e_terms, e), memberships(self.e_dot_terms, e_dot), shape

    # ---- Mamdani (min / max / centroid) ---------------------------------------------------
    def mamdani(self, e, e_dot, n_points: int = 201) -> np.ndarray:
        """Crisp adjustment, same shape as the broadcast inputs."""
        mu_e, mu_d, shape = self._fuzzify(e, e_dot)
        # firing[n, j * 7 + i] = min(mu_e_dot[j], mu_e[i])
        firing = np.minimum(mu_d[:, :, None], mu_e[:, None, :]).reshape(len(mu_e), -1)
        # activation of each output term: max over the rules that conclude it
        if self._every_output_used:
            act = np.maximum.reduceat(firing[:, self._by_output], self._group_starts, axis=1)
        else:
            act = np.where(self._onehot[None], firing[:, :, None], 0.0).max(axis=1)
        x, out_mf_t, w_area, w_moment = self._output_sets(n_points)
        agg = np.minimum(act[:, :, None], out_mf_t[None, :, :]).max(axis=1)  # (N, P)
        area = agg @ w_area
        safe = np.where(area > 0.0, area, 1.0)
        crisp = np.where(area > 0.0, (agg @ w_moment) / safe, 0.5 * (x[0] + x[-1]))
        return crisp.reshape(shape)

    # ---- Sugeno (product / singletons) ----------------------------------------------------
    def sugeno(self, e, e_dot) -> np.ndarray:
        """Product t-norm and singleton consequents at the output terms' centres."""
        mu_e, mu_d, shape = self._fuzzify(e, e_dot)
        w = (mu_d[:, :, None] * mu_e[:, None, :]).reshape(len(mu_e), -1)
        return ((w @ self._singletons) / w.sum(axis=1)).reshape(shape)

    # ---- scikit-fuzzy reference -----------------------------------------------------------
    def skfuzzy_simulation(self, n_points: int = 201, cache: bool = True):
        """The same Mamdani system through ``skfuzzy.control`` (slow: ~20 ms per compute()).

        ``cache`` is skfuzzy's own option (default True): compute() returns a stored result
        for inputs seen before; with False it is about twice as slow again, measured here."""
        from skfuzzy import control as ctrl

        from fnn.memberships import skfuzzy_memberships

        def variable(kind, terms: TermSet, label: str):
            universe = terms.universe(n_points)
            var = kind(universe, label)
            mfs = skfuzzy_memberships(terms, universe)
            for k, name in enumerate(terms.names):
                var[name] = mfs[:, k]
            return var

        e = variable(ctrl.Antecedent, self.e_terms, "e")
        e_dot = variable(ctrl.Antecedent, self.e_dot_terms, "e_dot")
        out = variable(ctrl.Consequent, self.out_terms, "adjustment")
        out.defuzzify_method = "centroid"
        rules = [
            ctrl.Rule(e[a] & e_dot[b], out[c]) for a, b, c in self.table.rules()
        ]
        return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules), cache=cache)


def skfuzzy_compute(sim, e: float, e_dot: float) -> float:
    """One crisp inference through a ``skfuzzy`` simulation from :meth:`skfuzzy_simulation`."""
    sim.input["e"] = float(e)
    sim.input["e_dot"] = float(e_dot)
    sim.compute()
    return float(sim.output["adjustment"])


def _centroid_weights(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weights ``w_area, w_moment`` with ``area = mf @ w_area`` and ``moment = mf @ w_moment``
    for the piecewise-linear set through (x, mf): the exact centroid is their ratio (the
    formula of ``skfuzzy.defuzz.centroid``, which is linear in the samples)."""
    x1, x2 = x[:-1], x[1:]
    dx = x2 - x1
    w_area = np.zeros_like(x)
    w_moment = np.zeros_like(x)
    w_area[:-1] += 0.5 * dx
    w_area[1:] += 0.5 * dx
    w_moment[:-1] += dx / 6.0 * (2.0 * x1 + x2)
    w_moment[1:] += dx / 6.0 * (x1 + 2.0 * x2)
    return w_area, w_moment


def write_skfuzzy_golden(path, n_grid: int = 25, n_points: int = 201) -> None:
    """Compute skfuzzy's Mamdani outputs on an n_grid x n_grid grid of (e, ė) and save them,
    with the rule matrix they were computed from, as the golden file of tests/test_rules.py."""
    from pathlib import Path

    adj = FuzzyAdjuster.from_table()
    sim = adj.skfuzzy_simulation(n_points=n_points)
    e = np.linspace(adj.e_terms.lo, adj.e_terms.hi, n_grid)
    e_dot = np.linspace(adj.e_dot_terms.lo, adj.e_dot_terms.hi, n_grid)
    E, D = np.meshgrid(e, e_dot)
    ref = np.array([skfuzzy_compute(sim, a, b) for a, b in zip(E.ravel(), D.ravel(), strict=True)])
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    np.savez(p, e=E, e_dot=D, adjustment=ref.reshape(E.shape), n_points=np.array(n_points),
             out_index=adj.table.out_index)


if __name__ == "__main__":
    import sys

    write_skfuzzy_golden(sys.argv[1] if len(sys.argv) > 1 else "tests/data/skfuzzy_table_7_1.npz")
