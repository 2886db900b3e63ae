"""``gcs demo``: the seed's seven chapter 8 missions on the embedded SITL, end to end.

With nothing else running: each mission is flown under the lockstep clock through the default
link (``usb-radio-20ms``) with the best available controller; telemetry is published on zenoh
(the safe embedded defaults) while a monitor session in this process, connected like any other
monitor, prints a compact live line; ``runs/demo/report.md`` gets the metrics table and plots.
"""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from rich.console import Console
from rich.table import Table

from core.modes import ControllerName
from gcs.flight import FlyOptions, fly
from links.clock import RealTimeClock

log = logging.getLogger(__name__)

CHAPTER_8_MISSIONS = (
    "thesis-no-wind",
    "thesis-constant-headwind",
    "thesis-gusty-headwind",
    "thesis-constant-tailwind",
    "thesis-gusty-tailwind",
    "thesis-constant-crosswind",
    "thesis-gusty-crosswind",
)
LIVE_LINE_PERIOD_S = 1.0


def best_controller() -> str:
    """The fuzzy-neural controller when its trained weights load, else the PID baseline."""
    try:
        from fnn.flight import default_weights_available
    except ImportError:
        return ControllerName.PID
    return ControllerName.FNN if default_weights_available() else ControllerName.PID


class _LiveLine:
    """A monitor: subscribes to the state and link keys, prints one line a second."""

    def __init__(self, session, console: Console) -> None:
        from gcs.telemetry.publisher import format_live_line

        self._format = format_live_line
        self._console = console
        self._lock = threading.Lock()
        self._state = None
        self._link = None
        self.samples = 0
        self._subs = [
            session.declare_subscriber("fnn-gcs/*/state", self._on_state),
            session.declare_subscriber("fnn-gcs/*/link", self._on_link),
        ]
        self._clock = RealTimeClock()
        self._last = -LIVE_LINE_PERIOD_S

    def _on_state(self, sample) -> None:
        import json

        with self._lock:
            self._state = json.loads(sample.payload.to_bytes())
            self.samples += 1

    def _on_link(self, sample) -> None:
        import json

        with self._lock:
            self._link = json.loads(sample.payload.to_bytes())

    def maybe_print(self, prefix: str) -> None:
        now = self._clock.now()
        if now - self._last < LIVE_LINE_PERIOD_S:
            return
        self._last = now
        with self._lock:
            state, link = self._state, self._link
        if state is not None:
            self._console.print(f"  [dim]monitor[/] {prefix:26s} {self._format(state, link)}",
                                highlight=False)

    def close(self) -> None:
        for s in self._subs:
            s.undeclare()


def run_demo(out_root: Path = Path("runs/demo"), controller: str | None = None,
             quiet: bool = False) -> Path:
    from gcs.records.report import write_report
    from gcs.telemetry.publisher import TelemetryPublisher
    from links.zenoh_session import (
        Role,
        ZenohEndpointBusyError,
        ZenohOptions,
        free_loopback_endpoint,
        open_session_raw,
    )

    console = Console(width=160, quiet=quiet)
    controller = controller or best_controller()
    console.print(f"[bold]fnn-gcs demo[/]: the seed's chapter 8 missions, controller "
                  f"[bold]{controller}[/], link usb-radio-20ms, lockstep clock")
    try:
        publisher = TelemetryPublisher(options=ZenohOptions(role=Role.PUBLISHER))
        endpoint = None
    except ZenohEndpointBusyError:  # another ground station holds the default port
        endpoint = free_loopback_endpoint()
        publisher = TelemetryPublisher(
            options=ZenohOptions(role=Role.PUBLISHER, listen=(endpoint,)))
    monitor_opts = ZenohOptions(role=Role.MONITOR, connect=(endpoint,) if endpoint else ())
    monitor_session = open_session_raw(monitor_opts)
    live = _LiveLine(monitor_session, console)
    dirs: list[Path] = []
    results = []
    try:
        for name in CHAPTER_8_MISSIONS:
            out = out_root / name

            def on_tick(station, t_s, name=name):
                live.maybe_print(name)

            r = fly(FlyOptions(mission=name, controller=controller, out_dir=out,
                               telemetry=publisher, on_tick=on_tick))
            dirs.append(out)
            results.append(r.metrics)
            m = r.metrics
            status = "[green]completed[/]" if m["completed"] else "[yellow]incomplete[/]"
            if m["crashed"]:
                status = "[red]crashed[/]"
            console.print(f"{name:28s} {status}  cross-track rms {m['cross_track_rms_m']:.3f} m"
                          f"  max {m['cross_track_max_m']:.3f} m  arrival "
                          f"{m['arrival_error_m']:.3f} m  ({m['wall_time_s']:.1f} s wall)",
                          highlight=False)
        publisher.flush()
    finally:
        live.close()
        monitor_session.close()
        publisher.close()
    report = write_report(dirs, out_root / "report.md")
    table = Table(title="Chapter 8 missions")
    table.add_column("mission", no_wrap=True)
    for col in ("completed", "crashed", "cross-track rms m", "cross-track max m",
                "altitude max dev m", "speed rms err m/s", "arrival err m", "arrival time s"):
        table.add_column(col)
    for m in results:
        table.add_row(m["mission"], str(m["completed"]), str(m["crashed"]),
                      *(_fmt(m[k]) for k in ("cross_track_rms_m", "cross_track_max_m",
                                             "altitude_max_dev_m", "speed_rms_error_mps",
                                             "arrival_error_m", "arrival_time_s")))
    console.print(table)
    console.print(f"monitor received {live.samples} state samples; report: {report}")
    return report


def _fmt(v) -> str:
    return "—" if v is None else f"{v:.3f}"
