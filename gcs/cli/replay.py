"""``gcs replay DIR``: a run's 3-D replay in a window, or written again (``gcs.viz``)."""

from __future__ import annotations

from pathlib import Path

import typer

#: frames per simulated second (``gcs.viz.replay.DEFAULT_FPS``, spelled here so ``--help``
#: loads no plotting code)
DEFAULT_FPS = 10.0


def replay(
    run_dir: Path = typer.Argument(..., help="a run directory (gcs fly --out DIR)"),
    out: Path | None = typer.Option(None, "--out", help="write FILE.gif or FILE.mp4 instead of "
                                    "opening a window"),
    fps: float = typer.Option(DEFAULT_FPS, "--fps", help="frames per simulated second"),
    mission: str | None = typer.Option(None, "--mission", help="the mission flown (default: "
                                       "the one metrics.json names)"),
) -> None:
    """Replay a flight in 3-D: the body at its attitude, waypoints, path, set-point, wind."""
    from gcs.viz.cli import replay_command

    replay_command(run_dir=run_dir, out=out, fps=fps, mission=mission)
