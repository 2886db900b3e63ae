"""``gcs fly-swarm MISSION``: N vehicles at once (``--count N`` or a swarm mission file).

The swarm flies in one embedded world (``gcs.flight.run.fly_swarm``), or, with ``--realtime
--fleet-process``, against a ``gcs sitl --count N`` child (``fly_swarm_process``)."""

from __future__ import annotations

from pathlib import Path

import typer

from core.modes import ControllerName, ControlMode, PlantModel
from gcs.errors import BadInputError


def fly_swarm_command(
    mission: str = typer.Argument(..., help="a mission (flown by every vehicle, shifted east) "
                                  "or a swarm mission file with a vehicles: list"),
    count: int | None = typer.Option(None, "--count", help="vehicles (sysids 1..N); "
                                     "not with a swarm file"),
    spacing_m: float | None = typer.Option(None, "--spacing-m",
                                           help="east offset between vehicles with --count "
                                           "(default 3 m)"),
    controller: ControllerName = typer.Option(ControllerName.PID, "--controller"),
    mode: ControlMode = typer.Option(ControlMode.OFFBOARD_MOTORS, "--mode"),
    plant: PlantModel = typer.Option(PlantModel.FULL, "--plant"),
    link: str | None = typer.Option(None, "--link", help="link profile (default: the mission's)"),
    lockstep: bool = typer.Option(True, "--lockstep/--realtime"),
    seed: int = typer.Option(0, "--seed"),
    out: Path | None = typer.Option(None, "--out", help="run directory (sysid-K/ inside)"),
    records: bool = typer.Option(True, "--records/--no-records"),
    sensor_noise: bool = typer.Option(True, "--sensor-noise/--no-sensor-noise"),
    as_json: bool = typer.Option(False, "--json", help="last line of stdout: the metrics"),
    zenoh: bool = typer.Option(True, "--zenoh/--no-zenoh", help="publish telemetry on zenoh"),
    zenoh_config: Path | None = typer.Option(None, "--zenoh-config"),
    zenoh_connect: list[str] | None = typer.Option(None, "--zenoh-connect"),
    zenoh_listen: list[str] | None = typer.Option(None, "--zenoh-listen"),
    fleet_proc: bool = typer.Option(False, "--fleet-process", help="with --realtime --count N: "
                                    "the vehicles in a gcs sitl --count N child process"),
) -> None:
    """Fly N vehicles at once (one embedded lockstep world; one link and ground station each).

    ``--realtime --fleet-process``: the vehicles run in a ``gcs sitl --count N`` child process
    (the second core), the ground stations and their link emulators here (``fly_remote``); the
    metrics then come from what the vehicles reported."""
    from gcs.flight.options import FlyOptions
    from gcs.flight.run import fly_swarm, fly_swarm_process
    from gcs.flight.swarm import (
        DEFAULT_SPACING_M,
        is_swarm_file,
        load_swarm,
        swarm_from_mission,
    )
    from gcs.ground.mission import load_mission

    if spacing_m is None:
        spacing_m = DEFAULT_SPACING_M
    if is_swarm_file(mission):
        if count is not None:
            raise BadInputError("--count: not with a swarm mission file (it lists the vehicles)")
        entries = load_swarm(mission)
    else:
        entries = swarm_from_mission(load_mission(mission), 1 if count is None else count,
                                     spacing_m)
    if fleet_proc and (lockstep or count is None):
        raise BadInputError("--fleet-process: needs --realtime and --count N")
    telemetry = None
    if zenoh:  # zenoh itself is imported only when it is asked for
        from gcs.telemetry.publisher import open_telemetry

        telemetry = open_telemetry(True, zenoh_config, zenoh_connect, zenoh_listen,
                                   lockstep=lockstep)
    try:
        opts = FlyOptions(mission=mission, controller=controller, mode=mode, plant=plant,
                          link=link, lockstep=lockstep, seed=seed, out_dir=out,
                          write_records=records, sensor_noise=sensor_noise, telemetry=telemetry)
        result = (fly_swarm_process(entries, opts, spacing_m) if fleet_proc
                  else fly_swarm(entries, opts))
    finally:
        if telemetry is not None:
            telemetry.close()
    m = result.metrics
    if as_json:
        from core.outputs import dumps

        print(dumps(m, default=float))
        return
    for v in m["vehicles"]:
        typer.echo(f"sysid {v['sysid']}: completed {v['completed']}, crashed {v['crashed']}, "
                   f"arrival error {v['arrival_error_m']:.3f} m, cross-track rms "
                   f"{v['cross_track_rms_m']:.3f} m")
    s = m["summary"]
    typer.echo(f"{s['completed']}/{s['count']} completed; {s['sim_time_s']:.1f} s simulated in "
               f"{s['wall_time_s']:.1f} s" + (f"; records in {result.out_dir}"
                                               if result.out_dir else ""))
