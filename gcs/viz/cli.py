"""``gcs replay DIR`` and what ``gcs fly`` / ``gcs report`` call into (one line each).

``gcs replay DIR`` opens the run's replay in a window (the 3-D axes can be turned with the
mouse); ``--out FILE.gif|FILE.mp4`` writes it instead, ``--fps`` sets the frames per simulated
second (playback at simulated speed).

``gcs fly --out DIR`` starts :func:`after_fly`: the replay is rendered by a child process
(``python -m gcs.viz.cli DIR``) that ``gcs fly`` does not wait for unless ``--replay-wait``;
while it runs, ``DIR/replay.pending`` holds its pid, and :func:`ensure_replay` (``gcs report``)
waits for it.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import threading
from pathlib import Path

from gcs.viz.replay import (
    DEFAULT_FPS,
    REPLAY_GIF,
    REPLAY_MP4,
    ReplayError,
    load_replay,
    start_replay_process,
    write_replay,
)

log = logging.getLogger(__name__)

PENDING = "replay.pending"


# ---- gcs replay ----------------------------------------------------------------------------
def replay_command(run_dir: Path, out: Path | None = None, fps: float = DEFAULT_FPS,
                   mission: str | None = None) -> None:
    """Replay a flight in 3-D: the body at its attitude, waypoints, path, set-point, wind."""
    if out is not None:
        if out.parent and not out.parent.is_dir():
            raise ReplayError(f"--out {out}: no such directory {out.parent}")
        result = write_replay(run_dir, out, fps, mission=mission)
        print(f"{', '.join(map(str, result.paths))}: {result.frames} frames in "
              f"{result.total_s:.1f} s")
        return
    show_window(run_dir, fps, mission)


def show_window(run_dir: Path, fps: float = DEFAULT_FPS, mission: str | None = None) -> None:
    """The replay in a matplotlib window (TkAgg), looping until the window is closed."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise ReplayError("gcs replay: no display to open a window on; write the replay with "
                          "--out FILE.gif")
    scene, track = load_replay(run_dir, fps, mission)
    import matplotlib

    matplotlib.use("TkAgg", force=True)
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation

    from gcs.viz.replay import DEFAULT_SIZE_PX, _Renderer

    w, h = DEFAULT_SIZE_PX
    fig = plt.figure(figsize=(w / 60, h / 60), dpi=100)
    r = _Renderer(scene, track, figure=fig)
    for a in r.moving:
        a.set_animated(False)
    text = fig.text(0.01, 0.925, "", fontsize=9, va="top", family="monospace",
                    bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "0.7"})

    def frame(k: int):
        r.update(k)
        text.set_text(r.inset_text)
        return []

    anim = FuncAnimation(fig, frame, frames=track.frames, interval=1000.0 / fps, blit=False)
    plt.show()
    del anim


# ---- gcs fly's hooks -----------------------------------------------------------------------
class FlyViz:
    """What ``gcs fly --rerun`` adds to a flight (nothing when ``rerun`` is None)."""

    def __init__(self, rerun: str | None, mission_ref) -> None:
        self.rerun = None
        if rerun is not None:
            from gcs.viz.rerun_log import fly_rerun

            self.rerun = fly_rerun(rerun, mission_ref)

    def telemetry(self, publisher):
        return publisher if self.rerun is None else self.rerun.telemetry(publisher)

    def on_tick(self, other):
        return other if self.rerun is None else self.rerun.on_tick(other)

    def close(self) -> None:
        """End the recording.  Called from ``gcs fly``'s ``finally``: when the flight failed
        before its first state (bad input), a ``save:`` file is removed, not left half-made."""
        if self.rerun is None:
            return
        failed_early = sys.exc_info()[0] is not None and self.rerun.sink.logger.poses == 0
        if failed_early:
            self.rerun.close()
            if self.rerun.spec.kind == "save":
                self.rerun.spec.path.unlink(missing_ok=True)
            return
        try:
            self.rerun.finish()
            if self.rerun.spec.kind == "serve":
                from gcs.viz.rerun_log import web_viewer_url

                print(f"rerun: the flight is over; still serving "
                      f"{web_viewer_url(self.rerun.spec)} (Ctrl-C to stop)", file=sys.stderr,
                      flush=True)
                wait_for_interrupt()
        finally:
            self.rerun.close()


def wait_for_interrupt() -> None:
    """Block until Ctrl-C or SIGTERM."""
    stop = threading.Event()
    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, lambda *_: stop.set())
    try:
        while not stop.wait(0.5):
            pass
    except KeyboardInterrupt:
        pass
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def after_fly(out_dir: Path | None, mission_ref, replay: bool, wait: bool) -> None:
    """``gcs fly``'s last step: start the replay's child process (wait for it if asked)."""
    if out_dir is None or not replay:
        return
    from gcs.ground.mission import resolve_mission_path

    try:
        mission_path = resolve_mission_path(mission_ref)
    except Exception:  # the flight found it; a stray error here must not fail the flight
        mission_path = None
    proc = start_replay_process(out_dir, DEFAULT_FPS, mission_path)
    (Path(out_dir) / PENDING).write_text(f"{proc.pid}\n", encoding="utf-8")
    if wait:
        code = proc.wait()
        if code != 0:
            log_text = (Path(out_dir) / "replay.log").read_text(errors="replace").strip()
            print(f"gcs fly: replay not written: {log_text.splitlines()[-1:]}", file=sys.stderr)


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a child of ours that has exited but not been reaped is a zombie: not alive
        with open(f"/proc/{pid}/stat", encoding="ascii") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return True


def wait_pending(run_dir: Path, timeout_s: float = 120.0) -> bool:
    """Wait while a replay child of ``run_dir`` runs; True when none is left running."""
    from links.clock import RealTimeClock

    clock = RealTimeClock()
    pending = Path(run_dir) / PENDING
    end = clock.now() + timeout_s
    while pending.is_file():
        try:
            pid = int(pending.read_text().strip() or 0)
        except (OSError, ValueError):
            pid = 0
        if not pid or not _pid_alive(pid):
            pending.unlink(missing_ok=True)
            return True
        if clock.now() >= end:
            return False
        clock.sleep_until(clock.now() + 0.1)
    return True


def ensure_replay(run_dir: Path, draw_missing: bool = True) -> tuple[Path | None, Path | None]:
    """(GIF, MP4) of a run directory, either None when absent: waits for ``gcs fly``'s child,
    and draws a missing GIF from the records when ``draw_missing``."""
    run_dir = Path(run_dir)
    wait_pending(run_dir)
    gif, mp4 = run_dir / REPLAY_GIF, run_dir / REPLAY_MP4
    has_series = any((run_dir / n).is_file() for n in ("timeseries.csv", "timeseries.parquet"))
    if not gif.is_file() and draw_missing and has_series:
        try:
            write_replay(run_dir, mp4=False)
        except (ReplayError, OSError, ValueError) as exc:
            log.warning("%s: no replay drawn: %s", run_dir, exc)
    return (gif if gif.is_file() else None), (mp4 if mp4.is_file() else None)


def report_lines(run_dir: Path, rel, draw_missing: bool = True) -> list[str]:
    """The report's Markdown for a run's replay (``rel``: path → link text)."""
    gif, mp4 = ensure_replay(run_dir, draw_missing)
    if gif is None:
        return []
    out = [f"![{Path(run_dir).name} replay]({rel(gif)})", ""]
    if mp4 is not None:
        out += [f"Replay as video: [{mp4.name}]({rel(mp4)})", ""]
    return out


# ---- the child process -----------------------------------------------------------------------
def child_main(argv: list[str] | None = None) -> int:
    """``python -m gcs.viz.cli DIR [--fps F] [--mission PATH]``: write DIR's replay, then
    remove ``DIR/replay.pending``."""
    p = argparse.ArgumentParser(prog="python -m gcs.viz.cli")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--fps", type=float, default=DEFAULT_FPS)
    p.add_argument("--mission", default=None)
    a = p.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    try:
        r = write_replay(a.run_dir, fps=a.fps, mission=a.mission)
        print(f"{', '.join(map(str, r.paths))}: {r.frames} frames, render {r.render_s:.2f} s, "
              f"encode {r.encode_s:.2f} s, total {r.total_s:.2f} s")
        return 0
    except ReplayError as exc:
        print(f"replay: error: {exc}", file=sys.stderr)
        return 2
    finally:
        pending = a.run_dir / PENDING
        try:
            if pending.is_file() and pending.read_text().strip() == str(os.getpid()):
                pending.unlink()
        except OSError:
            pass


if __name__ == "__main__":
    sys.exit(child_main())
