"""Write ``tests/golden/behaviour_pin.json``: the metrics of the seed's 11 missions.

Run from the repository root: ``.venv/bin/python tests/golden/make_behaviour_pin.py
[CONTROLLER ...]`` (all cases, or only those of the controllers named).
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


def main(controllers: list[str] | None = None) -> None:
    """Pin every case, or (``controllers``) only those cases, keeping the others' pinned values
    (a deliberate change to one controller leaves the other's pin, written where the pin was
    first made, as it is: tests/fpu.py)."""
    path = HERE / "behaviour_pin.json"
    out = json.loads(path.read_text()) if controllers and path.is_file() else {}
    for case in CASES:
        if controllers and case.controller not in controllers:
            continue
        out[case.key] = fly_case(case)
        print(case.key, flush=True)
    path.write_text(json.dumps(out, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:] or None)
