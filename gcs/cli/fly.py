"""``gcs fly MISSION``: fly a scripted mission (embedded SITL + link, or an external vehicle)."""

from __future__ import annotations

from pathlib import Path

import typer

from core.modes import ControllerName, ControlMode, OnboardName, PlantModel
from gcs.cli.fly_swarm import fly_swarm_command
from gcs.errors import BadInputError
from gcs.flight.options import PlotMode


def fly_command(
    mission: str = typer.Argument(..., help="a mission file or a name in configs/missions/"),
    controller: ControllerName = typer.Option(ControllerName.PID, "--controller"),
    mode: ControlMode = typer.Option(ControlMode.OFFBOARD_MOTORS, "--mode",
                                     help="what the ground commands over the link"),
    plant: PlantModel = typer.Option(PlantModel.FULL, "--plant"),
    link: str | None = typer.Option(None, "--link", help="link profile (default: the mission's; "
                                    "with --connect: also emulate it on the real link)"),
    lockstep: bool = typer.Option(True, "--lockstep/--realtime",
                                  help="simulated time (default) or the wall clock"),
    seed: int = typer.Option(0, "--seed"),
    connect: str | None = typer.Option(None, "--connect",
                                       help="fly an external vehicle at this MAVLink URL"),
    out: Path | None = typer.Option(None, "--out", help="run directory (default runs/...)"),
    as_json: bool = typer.Option(False, "--json", help="last line of stdout: the metrics"),
    quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
    predict: bool = typer.Option(True, "--predict/--no-predict",
                                 help="forward-predict the estimate by the link latency"),
    latency_ms: float | None = typer.Option(None, "--latency-ms",
                                            help="override the round-trip link latency"),
    sensor_noise: bool = typer.Option(True, "--sensor-noise/--no-sensor-noise"),
    onboard: OnboardName = typer.Option(OnboardName.AUTO, "--onboard",
                                        help="the vehicle's on-board loops (auto: fnn with the "
                                        "fnn controllers, else pid)"),
    compensated: bool = typer.Option(False, "--compensated",
                                     help="full plant: thrust corrected by the chapter 6 network"),
    controller_file: Path | None = typer.Option(None, "--controller-file"),
    mass_scale: float = typer.Option(1.0, "--mass-scale",
                                     help="the plant's mass x this (the controller is not told)"),
    motor_factor: str | None = typer.Option(None, "--motor-factor",
                                            help="a,b,c,d: the plant's four motors' thrust "
                                                 "factors (the controller is not told)"),
    save_adapted: Path | None = typer.Option(None, "--save-adapted"),
    zenoh: bool = typer.Option(True, "--zenoh/--no-zenoh", help="publish telemetry on zenoh"),
    zenoh_config: Path | None = typer.Option(None, "--zenoh-config"),
    zenoh_connect: list[str] | None = typer.Option(None, "--zenoh-connect"),
    zenoh_listen: list[str] | None = typer.Option(None, "--zenoh-listen"),
    count: int | None = typer.Option(None, "--count", min=1,
                                     help="fly N vehicles at once (sysids 1..N, see fly-swarm)"),
    spacing_m: float = typer.Option(2.0, "--spacing-m", help="east offset between vehicles"),
    signing_key: str | None = typer.Option(None, "--signing-key",
                                           help="the vehicle's MAVLink 2 key, 64 hex digits"),
    plots: PlotMode = typer.Option(PlotMode.BACKGROUND, "--plots",
                                   help="draw the run's plots: in a detached child after the "
                                   "flight (background), before returning (inline), or not"),
    autopilot: str = typer.Option("px4", "--autopilot", help="the embedded vehicle's "
                                  "personality: px4 or ardupilot (Copter)"),
    gps_telemetry: bool = typer.Option(False, "--gps-telemetry/--no-gps-telemetry",
                                       help="the embedded vehicle also sends GPS_RAW_INT, "
                                       "VFR_HUD, SYSTEM_TIME, ... (for pymavlink's tools)"),
    # gcs.viz (docs/VIEW.md): the replay and Rerun
    replay: bool = typer.Option(True, "--replay/--no-replay",
                                help="write DIR/replay.gif (+ .mp4) in a child process"),
    replay_wait: bool = typer.Option(False, "--replay-wait",
                                     help="wait until the replay is written"),
    rerun: str | None = typer.Option(None, "--rerun",
                                     help="log to Rerun: save:FILE.rrd, spawn or serve"),
) -> None:
    """Fly MISSION and print its metrics (with --json, one JSON object on the last line).

    With --count N, or a swarm mission file (a vehicles: list), N vehicles fly at once in one
    embedded world, as ``gcs fly-swarm`` does."""
    from gcs.flight.swarm import is_swarm_file

    if (count is not None and count > 1) or is_swarm_file(mission):
        if connect is not None:
            raise BadInputError("--count: many vehicles fly on the embedded SITL, not --connect")
        if rerun is not None:  # gcs.viz
            raise BadInputError("--rerun: for a swarm use gcs monitor --rerun on its telemetry")
        fly_swarm_command(mission=mission, count=count, spacing_m=spacing_m,
                          controller=controller, mode=mode, plant=plant, link=link,
                          lockstep=lockstep, seed=seed, out=out, records=True,
                          sensor_noise=sensor_noise, as_json=as_json, zenoh=zenoh,
                          zenoh_config=zenoh_config, zenoh_connect=zenoh_connect,
                          zenoh_listen=zenoh_listen, fleet_proc=False)
        return
    from gcs.flight.sitl import parse_signing_key

    key = parse_signing_key(signing_key)
    if controller_file is not None and not controller_file.is_file():
        raise BadInputError(f"--controller-file: no such file {controller_file}")
    factors = parse_motor_factor(motor_factor)
    from gcs.flight.options import FlyOptions
    from gcs.flight.run import fly
    from gcs.viz.cli import FlyViz, after_fly  # gcs.viz: Rerun sink (no-op without --rerun)

    viz = FlyViz(rerun, mission)
    telemetry = None
    if zenoh:  # zenoh itself is imported only when it is asked for
        from gcs.telemetry.publisher import open_telemetry

        telemetry = open_telemetry(True, zenoh_config, zenoh_connect, zenoh_listen,
                                   lockstep=lockstep and connect is None)
    progress = None
    try:
        on_tick = None
        if not quiet and not as_json:
            from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

            progress = Progress(TextColumn("[bold]{task.description}"), BarColumn(),
                                TextColumn("{task.fields[phase]}"), TimeRemainingColumn())
            progress.start()
            task = progress.add_task(mission, total=1.0, phase="")

            def on_tick(station, t_s):
                if station.ticks % 25 == 0:
                    progress.update(task, completed=t_s / station.mission.duration_s,
                                    phase=station.phase.name)

        opts = FlyOptions(
            mission=mission, controller=controller, mode=mode, plant=plant, link=link,
            lockstep=lockstep and connect is None, seed=seed, connect=connect, out_dir=out,
            predict=predict, latency_ms=latency_ms, sensor_noise=sensor_noise,
            compensated=compensated, onboard=onboard, mass_scale=mass_scale,
            motor_thrust_factor=factors,
            controller_file=controller_file, save_adapted=save_adapted,
            telemetry=viz.telemetry(telemetry),  # gcs.viz: tee to Rerun with --rerun
            on_tick=viz.on_tick(on_tick),         # gcs.viz: + the set-point with --rerun
            plots=plots, signing_key=key, autopilot=autopilot, gps_telemetry=gps_telemetry,
        )
        result = fly(opts)
    finally:
        if progress is not None:
            progress.stop()
        if telemetry is not None:
            telemetry.close()
        viz.close()  # gcs.viz
    after_fly(result.out_dir, mission, replay, replay_wait)  # gcs.viz: replay.gif in a child
    m = result.metrics
    if as_json:
        from core.outputs import dumps

        print(dumps(m, default=_json_default))
        return
    from rich.console import Console

    c = Console()
    status = "[green]completed[/]" if m["completed"] else "[yellow]not completed[/]"
    if m["crashed"]:
        status = "[red]crashed[/]"
    c.print(f"{m['mission']}: {status} ({m['controller']}, {m['mode']}, {m['plant']}, "
            f"{m['link_profile']}, seed {m['seed']})")
    for key in ("arrival_error_m", "arrival_time_s", "cross_track_rms_m", "cross_track_max_m",
                "altitude_rms_m", "altitude_max_dev_m", "speed_rms_error_mps", "max_tilt_deg",
                "sim_time_s", "wall_time_s", "realtime_factor", "failsafe_events"):
        v = m.get(key)
        c.print(f"  {key:22s} {v:.4f}" if isinstance(v, float) else f"  {key:22s} {v}")
    if result.out_dir is not None:
        c.print(f"  records in {result.out_dir}")


def parse_motor_factor(text: str | None) -> tuple[float, float, float, float]:
    """``--motor-factor a,b,c,d`` -> four thrust factors in (0, 2]; one-line error if not."""
    if text is None:
        return (1.0, 1.0, 1.0, 1.0)
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 4 or not all(0.0 < v <= 2.0 for v in vals):
        raise BadInputError(f"--motor-factor: expected four factors in (0, 2] as a,b,c,d, got "
                            f"{text!r}")
    return vals  # type: ignore[return-value]


def _json_default(o):
    import numpy as np

    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)
