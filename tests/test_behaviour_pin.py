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


#: the pin was written where numpy sums small products as the compiled tick does; there the
#: metrics are bit-identical to it.  Elsewhere (tests/fpu.py) they carry the ulp differences
#: of numpy's other BLAS/SIMD order: ~1e-12 relative seen, so 1e-9 still tells a changed
#: behaviour (any real change moves the metrics by far more) from rounding.
EXACT = fpu.kernel_sums_are_numpys()


def _approx(pinned):
    return {k: pytest.approx(v, rel=1e-9, abs=1e-12)
            if isinstance(v, float) and not isinstance(v, bool) else v
            for k, v in pinned.items()}


@pytest.mark.slow
@pytest.mark.parametrize("case", CASES, ids=lambda c: c.key)
def test_that_metrics_are_bit_identical_to_the_pin(case):
    got = fly_case(case)
    assert got == (PIN[case.key] if EXACT else _approx(PIN[case.key]))
