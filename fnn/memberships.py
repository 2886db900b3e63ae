"""Linguistic terms of the seed's section 7.4 (figure 7-11) and their membership functions.

The seed's weight-adjustment system takes the error ``e`` normalised to (-1, +1) and the error
rate ``ė`` normalised to (-3, +3), each described by seven terms BN, MN, SN, ZO, SP, MP, BP, and
produces an adjustment described by VVS, VS, S, M, B, VB, VVB.  "Identical membership functions
made up of the triangular and Gaussian members were chosen for all the inputs and outputs"
(figure 7-11, an image in the seed).  Our reading of that figure, the same on every universe:

* seven centres evenly spaced over the universe ``[lo, hi]`` (step ``h = (hi - lo) / 6``);
* the five inner terms are Gaussians ``exp(-(x - c)^2 / (2 sigma^2))`` with
  ``sigma = h / (2 sqrt(2 ln 2))``, so neighbours cross at membership 0.5;
* the two end terms are triangular shoulders: 1 from the edge of the universe outwards, falling
  linearly to 0 one step inside (``trapmf([lo - H, lo - H, lo, lo + h])`` and its mirror, where
  ``H`` is the universe span, so the shoulder is flat beyond the edge).

The terms are *defined* with scikit-fuzzy's generators (:func:`skfuzzy_memberships` builds them
with ``skfuzzy.trapmf`` / ``skfuzzy.gaussmf``), and evaluated at run time by the closed-form,
vectorised numpy path :func:`memberships` (skfuzzy's generators take 1-d arrays only and its
control API is slow, see ``docs/FNN.md``).  ``tests/test_memberships.py`` checks the two agree.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import BadInput

INPUT_TERMS: tuple[str, ...] = ("BN", "MN", "SN", "ZO", "SP", "MP", "BP")
OUTPUT_TERMS: tuple[str, ...] = ("VVS", "VS", "S", "M", "B", "VB", "VVB")

GAUSS = "gauss"
SHOULDER_LEFT = "shoulder-left"
SHOULDER_RIGHT = "shoulder-right"


class MembershipError(BadInput):
    """A term set was specified inconsistently (universe, names, shapes)."""


@dataclass(frozen=True)
class TermSet:
    """Seven (or more) linguistic terms on a universe ``[lo, hi]``.

    ``kinds[k]`` is one of ``"gauss"``, ``"shoulder-left"``, ``"shoulder-right"``; ``centres``
    and ``sigmas`` hold each term's parameters (``sigma`` of a shoulder is its linear half-width:
    the distance from the edge at which it reaches 0).
    """

    name: str
    lo: float
    hi: float
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    centres: tuple[float, ...]
    sigmas: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.names)
        if not (self.hi > self.lo):
            raise MembershipError(
                f"{self.name}: universe needs hi > lo, got [{self.lo}, {self.hi}]"
            )
        if n < 2 or not (len(self.kinds) == len(self.centres) == len(self.sigmas) == n):
            raise MembershipError(f"{self.name}: names, kinds, centres and sigmas differ in length")
        if any(s <= 0 for s in self.sigmas):
            raise MembershipError(f"{self.name}: every width must be > 0")
        bad = [k for k in self.kinds if k not in (GAUSS, SHOULDER_LEFT, SHOULDER_RIGHT)]
        if bad:
            raise MembershipError(f"{self.name}: unknown membership kind {bad[0]!r}")
        c = np.asarray(self.centres, dtype=float)
        s = np.asarray(self.sigmas, dtype=float)
        kinds = np.asarray(self.kinds)
        slope = np.where(kinds == SHOULDER_LEFT, -1.0 / s,
                         np.where(kinds == SHOULDER_RIGHT, 1.0 / s, 0.0))
        # constants of the closed forms of memberships(); not a field (no eq/hash/repr)
        object.__setattr__(self, "_consts", (c, -1.0 / (2.0 * s**2), slope, kinds == GAUSS))

    @property
    def span(self) -> float:
        return self.hi - self.lo

    def index(self, term: str) -> int:
        try:
            return self.names.index(term)
        except ValueError:
            raise MembershipError(
                f"{self.name}: no term {term!r} (terms: {', '.join(self.names)})"
            ) from None

    def universe(self, n_points: int = 201) -> np.ndarray:
        """The sampled universe used by Mamdani defuzzification and by skfuzzy."""
        return np.linspace(self.lo, self.hi, n_points)


def seven_terms(name: str, lo: float, hi: float, names: tuple[str, ...] = INPUT_TERMS) -> TermSet:
    """The figure 7-11 term set on ``[lo, hi]``: Gaussian inner terms, triangular shoulders."""
    if len(names) != 7:
        raise MembershipError(f"{name}: seven term names expected, got {len(names)}")
    h = (hi - lo) / 6.0
    sigma = h / (2.0 * math.sqrt(2.0 * math.log(2.0)))
    centres = tuple(lo + k * h for k in range(7))
    kinds = (SHOULDER_LEFT,) + (GAUSS,) * 5 + (SHOULDER_RIGHT,)
    sigmas = (h,) + (sigma,) * 5 + (h,)
    return TermSet(name, float(lo), float(hi), tuple(names), kinds, centres, sigmas)


def error_terms() -> TermSet:
    """e normalised to (-1, +1)."""
    return seven_terms("e", -1.0, 1.0, INPUT_TERMS)


def error_rate_terms() -> TermSet:
    """ė normalised to (-3, +3)."""
    return seven_terms("e_dot", -3.0, 3.0, INPUT_TERMS)


def adjustment_terms() -> TermSet:
    """The weight adjustment, on the unit universe [0, 1] (VVS at 0 ... VVB at 1)."""
    return seven_terms("adjustment", 0.0, 1.0, OUTPUT_TERMS)


def memberships(terms: TermSet, x) -> np.ndarray:
    """Closed-form memberships of every term: shape ``x.shape + (n_terms,)``.

    Vectorised numpy; the same shapes as :func:`skfuzzy_memberships`.  Values outside the
    universe follow the formulas (shoulders stay at 1, Gaussians decay).
    """
    x = np.asarray(x, dtype=float)[..., None]
    c, neg_inv_2s2, slope, is_gauss = _arrays(terms)
    d = x - c
    gauss = np.exp(d * d * neg_inv_2s2)
    # shoulders: 1 - d/s (left) or 1 + d/s (right), clipped to [0, 1]
    lin = np.minimum(np.maximum(1.0 + slope * d, 0.0), 1.0)
    return np.where(is_gauss, gauss, lin)


def _arrays(terms: TermSet) -> tuple[np.ndarray, ...]:
    """Per-term constants of the closed forms, computed once per (frozen) TermSet."""
    return terms._consts  # set in TermSet.__post_init__


def skfuzzy_memberships(terms: TermSet, x) -> np.ndarray:
    """The same memberships through scikit-fuzzy's generators (1-d ``x``): shape (len, n_terms).

    This is the definition the run-time path is tested against.
    """
    import skfuzzy as fuzz

    x = np.atleast_1d(np.asarray(x, dtype=float))
    cols = []
    for kind, c, s in zip(terms.kinds, terms.centres, terms.sigmas, strict=True):
        if kind == GAUSS:
            cols.append(fuzz.gaussmf(x, c, s))
        elif kind == SHOULDER_LEFT:
            far = c - terms.span
            cols.append(fuzz.trapmf(x, [far, far, c, c + s]))
        else:
            far = c + terms.span
            cols.append(fuzz.trapmf(x, [c - s, c, far, far]))
    return np.stack(cols, axis=-1)
