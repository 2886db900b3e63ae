"""``gcs sitl``: the SITL vehicle as a process (composed by ``gcs.flight.sitl``), speaking
MAVLink 2 on one or more transports; see ``gcs.flight.sitl`` and docs/VEHICLE.md."""

from __future__ import annotations

from pathlib import Path

import typer

from core.modes import OnboardName, PlantModel
from gcs.errors import BadInputError


def sitl(
    model: PlantModel = typer.Option(PlantModel.FULL, "--model"),
    vehicle: Path = typer.Option(None, "--vehicle", help="vehicle YAML (default poyi2014)"),
    mavlink: list[str] = typer.Option(
        None, "--mavlink",
        help="transport URL, repeatable (default udpout:127.0.0.1:14550 and :14540)"),
    sysid: int = typer.Option(1, "--sysid", help="MAVLink system id (1..255)"),
    compid: int = typer.Option(1, "--compid", help="MAVLink component id (1..255)"),
    signing_key: str = typer.Option(None, "--signing-key", help="MAVLink 2 key, 64 hex digits"),
    signing_state: Path = typer.Option(
        None, "--signing-state", help="with --signing-key: file keeping the signing timestamps "
        "across restarts (default $XDG_STATE_HOME/fnn-gcs/signing-sysid<N>.json)"),
    realtime: bool = typer.Option(True, "--realtime/--no-realtime",
                                  help="pace on the wall clock (default) or run flat out"),
    duration: float = typer.Option(None, "--duration", help="stop after S seconds"),
    home: str = typer.Option(None, "--home", help="LAT,LON,ALT_M of home (default PX4's)"),
    offboard_on_setpoint: bool = typer.Option(
        False, "--offboard-on-setpoint",
        help="armed, switch to OFFBOARD as soon as setpoints stream"),
    seed: int = typer.Option(0, "--seed", help="seed of the vehicle's random generator"),
    count: int = typer.Option(1, "--count", help="vehicles: sysids SYSID..SYSID+N-1, "
                              "ports + k (see docs/VEHICLE.md)"),
    spacing_m: float = typer.Option(3.0, "--spacing-m", help="east spacing at boot, --count"),
    wind: Path = typer.Option(None, "--wind", help="wind YAML (or a mission's wind:) added "
                              "to the SIM_WIND_* wind"),
    sensor_noise: bool = typer.Option(True, "--sensor-noise/--no-sensor-noise",
                                      help="sensor noise and bias in the telemetry"),
    report_json: Path = typer.Option(None, "--report-json",
                                     help="write how the loop kept time here at exit"),
    onboard: OnboardName = typer.Option(OnboardName.PID, "--onboard", help="the on-board "
                                        "loops: pid (cascaded PID) or fnn (the fuzzy-neural "
                                        "attitude controller)"),
    controller_file: Path = typer.Option(None, "--controller-file",
                                         help="with --onboard fnn: a weights file"),
    autopilot: str = typer.Option("px4", "--autopilot", help="personality: px4 or ardupilot "
                                  "(Copter: its modes, seq 0 = home, relative takeoff)"),
) -> None:
    """Run the SITL quad-rotor with its MAVLink endpoint (PX4-style modes, see docs/VEHICLE.md)."""
    import contextlib
    import math
    import signal

    from core.limits import check_duration, check_seed
    from core.outputs import check_output_file
    from gcs.flight.sitl import (
        DEFAULT_FLEET_URLS,
        DEFAULT_URLS,
        MAX_COUNT,
        build_vehicle,
        default_signing_state,
        load_wind_file,
        offset_port,
        parse_home,
        parse_signing_key,
        write_loop_report,
    )
    from links.clock import RealTimeClock, SimClock
    from links.transport import open_transport
    from sitl_plant.fleet import Fleet
    from sitl_plant.vehicle_runner import run_fleet, run_vehicle, vehicle_peer_filter

    check_duration("--duration", duration)
    check_seed("--seed", seed)
    check_output_file(report_json, "--report-json")
    if not realtime and duration is None:
        raise BadInputError("--no-realtime needs --duration")
    if not 1 <= count <= MAX_COUNT or sysid + count - 1 > 255:
        raise BadInputError(f"--count: need 1..{MAX_COUNT} vehicles with sysids up to 255, got "
                            f"{count} from sysid {sysid}")
    if not (math.isfinite(spacing_m) and spacing_m >= 0):
        raise BadInputError(f"--spacing-m: must be >= 0, got {spacing_m}")
    if onboard == OnboardName.AUTO:
        raise BadInputError("--onboard: choose pid or fnn (auto needs a ground controller)")
    if controller_file is not None and onboard != OnboardName.FNN:
        raise BadInputError("--controller-file: only with --onboard fnn")
    key = parse_signing_key(signing_key)
    if signing_state is not None and key is None:
        raise BadInputError("--signing-state: only with --signing-key")
    states = [None] * count
    if key is not None:
        states = [(signing_state.with_name(f"{signing_state.stem}-sysid{sysid + k}"
                                           f"{signing_state.suffix}")
                   if signing_state is not None and count > 1 else signing_state)
                  or default_signing_state(sysid + k) for k in range(count)]
        for s in states:
            try:
                s.parent.mkdir(parents=True, exist_ok=True)
            except OSError as exc:
                raise BadInputError(f"--signing-state: cannot create {s.parent}: "
                                    f"{exc.strerror or exc}") from None
    wind_cfg = load_wind_file(wind) if wind is not None else None
    fleet = [build_vehicle(model.value, vehicle, sysid + k, compid, key, parse_home(home), seed,
                           offboard_on_setpoint=offboard_on_setpoint, sensor_noise=sensor_noise,
                           wind=wind_cfg, start_east_m=k * spacing_m, onboard=onboard,
                           controller_file=controller_file, signing_state=states[k],
                           autopilot=autopilot)
             for k in range(count)]
    base_urls = list(mavlink) if mavlink else list(
        DEFAULT_URLS if count == 1 else DEFAULT_FLEET_URLS)
    url_sets = [[offset_port(u, k) for u in base_urls] for k in range(count)]
    urls = [u for us in url_sets for u in us]
    stop = {"flag": False}

    def _on_signal(signum, frame) -> None:
        stop["flag"] = True

    previous = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with contextlib.ExitStack() as stack:
        # signed: a udpin reply address moves only on an authenticated frame
        transports = [[stack.enter_context(open_transport(
            u, peer_filter=vehicle_peer_filter(key))) for u in us] for us in url_sets]
        for s in previous:
            signal.signal(s, _on_signal)
        lags: list[tuple[float, float]] = []
        try:
            clock = RealTimeClock() if realtime else SimClock()
            c0 = clock.now()
            ids = f"sysid {sysid}" if count == 1 else f"sysids {sysid}..{sysid + count - 1}"
            typer.echo(f"gcs sitl: {model.value} model, {ids}, on {', '.join(urls)}"
                       + (" (signed)" if key else ""), err=True)
            if count == 1:
                t_end = run_vehicle(fleet[0], transports[0], clock, duration,
                                    lambda: stop["flag"], lag_s=lags)
            else:
                t_end = run_fleet(Fleet(fleet), transports, clock, duration,
                                  lambda: stop["flag"], lag_s=lags)
            loop_s = clock.now() - c0
        finally:
            for s, h in previous.items():
                signal.signal(s, h)
    if report_json is not None:
        write_loop_report(report_json, count, t_end, loop_s, lags)
    for v in fleet:
        c = v.all_counters()
        rejected = (c["mavlink_unsigned_rejected"] + c["mavlink_bad_signature"]
                    + c["mavlink_replayed"])
        typer.echo(f"gcs sitl: sysid {v.config.system_id} stopped at t = {t_end:.2f} s; frames "
                   f"in {c['mavlink_frames_received']}, out {c['mavlink_frames_sent']}, "
                   f"rejected {rejected}", err=True)
