"""Refactors change no behaviour: the seed's 11 missions fly to the metrics pinned before them.

The reference is ``tests/golden/behaviour_pin.json``, written by
``tests/golden/make_behaviour_pin.py`` on main before the issue-10 restructuring began.  A
deliberate change of behaviour re-pins it in its own commit, saying why.
"""

from __future__ import annotations

import json
from pathlib import Path

import fpu
import pytest
from behaviour_cases import CASES, fly_case

PIN = json.loads((Path(__file__).parent / "golden" / "behaviour_pin.json").read_text())


def test_that_every_pinned_case_is_flown():
    assert sorted(PIN) == sorted(c.key for c in CASES)


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.key)
def test_that_metrics_are_bit_identical_to_the_pin(case):
    """Bit-identical where numpy sums small products as the compiled tick does (the pin's
    machine); elsewhere (tests/fpu.py) to 1e-9 relative: the ulp differences of numpy's other
    BLAS/SIMD order are ~1e-12, any real change of behaviour moves the metrics by far more."""
    assert fly_case(case) == fpu.as_pinned(PIN[case.key])
