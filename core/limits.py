"""The documented ranges every number from a config file or the command line must lie in
(docs/MISSIONS.md "Limits").  Finite always; beyond these the models stop meaning anything (a
1e308 m/s wind) or the run cannot end (a 1e308 s mission, a gust redrawn every 1e-12 s).

* ``MAX_DURATION_S`` (one day): mission ``duration_s``, ``--duration``, ``--timeout-s``,
  ``--outage-at`` and every other time on the command line.
* ``MAX_WIND_MPS`` (100 m/s, a category-5 hurricane is ~70): each steady wind component and
  every gust sigma.
* ``MIN_PERIOD_S`` (1 ms, the physics step): the shortest gust period; ``MAX_RATE_HZ``
  (1 kHz, the physics rate): the largest turbulence sample rate.
* ``MAX_DISTANCE_M`` (100 km): positions and lengths.
* ``MAX_SEED`` (2^63 - 1): seeds are integers 0..MAX_SEED.

The ``Annotated`` types below carry them into the pydantic schemas (``core.config``).
"""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field

from core.errors import BadInput

MAX_DURATION_S = 86_400.0
MAX_WIND_MPS = 100.0
MIN_PERIOD_S = 1e-3
MAX_RATE_HZ = 1000.0
MAX_DISTANCE_M = 1e5
MAX_SEED = 2**63 - 1

Duration = Annotated[float, Field(gt=0, le=MAX_DURATION_S, allow_inf_nan=False)]
WindComponent = Annotated[float, Field(ge=-MAX_WIND_MPS, le=MAX_WIND_MPS, allow_inf_nan=False)]
WindSigma = Annotated[float, Field(ge=0, le=MAX_WIND_MPS, allow_inf_nan=False)]
Period = Annotated[float, Field(ge=MIN_PERIOD_S, le=MAX_DURATION_S, allow_inf_nan=False)]
Rate = Annotated[float, Field(gt=0, le=MAX_RATE_HZ, allow_inf_nan=False)]
Distance = Annotated[float, Field(ge=-MAX_DISTANCE_M, le=MAX_DISTANCE_M, allow_inf_nan=False)]


class LimitError(BadInput):
    """A number outside its documented range (one line naming the option)."""


def check_number(name: str, value: float | None, lo: float, hi: float, *,
                 lo_open: bool = False) -> float | None:
    """``value`` if finite and in ``lo..hi`` (``lo`` excluded with ``lo_open``), else
    ``LimitError`` naming ``name``; None passes through."""
    if value is None:
        return None
    v = float(value)
    low_ok = v > lo if lo_open else v >= lo
    if not (math.isfinite(v) and low_ok and v <= hi):
        bracket = "(" if lo_open else "["
        raise LimitError(f"{name}: must be in {bracket}{lo:g}, {hi:g}], got {value}", name)
    return v


def check_duration(name: str, value: float | None) -> float | None:
    """A time on the command line: finite, > 0 and at most ``MAX_DURATION_S``."""
    return check_number(name, value, 0.0, MAX_DURATION_S, lo_open=True)


def check_seed(name: str, value: int | None) -> int | None:
    if value is None:
        return None
    if not 0 <= int(value) <= MAX_SEED:
        raise LimitError(f"{name}: must be an integer in 0..{MAX_SEED}, got {value}", name)
    return int(value)
