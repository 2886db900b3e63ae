"""``python -m gcs.records.plot_run RUN_DIR``, the mission's JSON on stdin: a finished run's
chapter 8 plots (``gcs.records.plots``) from its records.  ``gcs fly`` starts it as a detached
child when a flight ends (``--plots background``), so the plots cost the command nothing."""

from __future__ import annotations

import sys
from pathlib import Path

from gcs.ground.mission import Mission
from gcs.records.plots import plot_flight
from gcs.records.rundir import read_timeseries


def main(argv: list[str] | None = None) -> int:
    """Draw the plots of ``RUN_DIR`` (see the module docstring); exit status."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m gcs.records.plot_run RUN_DIR  (mission JSON on stdin)",
              file=sys.stderr)
        return 2
    run_dir = Path(args[0])
    mission = Mission.model_validate_json(sys.stdin.buffer.read())
    plot_flight(read_timeseries(run_dir, mission.ground_down_m), mission, run_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main())
