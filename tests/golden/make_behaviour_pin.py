"""Write ``tests/golden/behaviour_pin.json``: the metrics of the seed's 11 missions.

Run from the repository root: ``.venv/bin/python tests/golden/make_behaviour_pin.py``.
The file pins behaviour across refactors (issue 10): ``tests/test_behaviour_pin.py`` flies the
same runs and demands bit-identical metrics.  Re-pin only in a commit that changes behaviour on
purpose, and say why in that commit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from behaviour_cases import CASES, fly_case  # noqa: E402


def main() -> None:
    out = {}
    for case in CASES:
        out[case.key] = fly_case(case)
        print(case.key, flush=True)
    (HERE / "behaviour_pin.json").write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
