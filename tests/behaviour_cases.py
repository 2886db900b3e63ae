"""The runs whose metrics are pinned in ``tests/golden/behaviour_pin.json`` (issue 10).

The seed's 11 missions, flown lockstep on the full plant with each mission's own link, seed 0,
by ``pid`` and ``fnn-static`` in both modes.  Metrics that measure the machine (wall time, the
real-time factor) are left out; everything else must stay bit-identical.
"""

from __future__ import annotations

from dataclasses import dataclass

MISSIONS = (
    "thesis-no-wind",
    "thesis-constant-headwind",
    "thesis-constant-tailwind",
    "thesis-constant-crosswind",
    "thesis-gusty-headwind",
    "thesis-gusty-tailwind",
    "thesis-gusty-crosswind",
    "thesis-15mps-no-wind",
    "thesis-15mps-headwind",
    "thesis-15mps-tailwind",
    "thesis-15mps-crosswind",
)
CONTROLLERS = ("pid", "fnn-static")
MODES = ("offboard-motors", "offboard-attitude")
WALL_CLOCK = ("wall_time_s", "realtime_factor")


@dataclass(frozen=True)
class Case:
    mission: str
    controller: str
    mode: str

    @property
    def key(self) -> str:
        return f"{self.mission}/{self.controller}/{self.mode}"


CASES = tuple(Case(m, c, mode) for m in MISSIONS for c in CONTROLLERS for mode in MODES)


def fly_case(case: Case) -> dict:
    from gcs.flight import FlyOptions, fly

    result = fly(FlyOptions(mission=case.mission, controller=case.controller, mode=case.mode,
                            seed=0, write_records=False))
    return {k: v for k, v in result.metrics.items() if k not in WALL_CLOCK}
