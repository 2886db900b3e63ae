"""What a flight is asked to do: ``FlyOptions``, their validation, and the run's constants.

The choices are ``core.modes`` enums (``StrEnum``: a member equals its CLI spelling, so
``FlyOptions(mode="offboard-attitude")`` still works); ``validate_options`` turns a bad spelling
into a one-line :class:`gcs.errors.BadInputError` naming the option.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import StrEnum
from pathlib import Path
from typing import Any

from core.limits import check_duration, check_seed
from core.modes import ControllerName, ControlMode, OnboardName, PlantModel, choices
from core.outputs import check_output_dir, check_output_file
from gcs.errors import BadInputError

#: a fixed epoch for lockstep tlog timestamps (2026-01-01T00:00:00Z), so records are reproducible
LOCKSTEP_EPOCH_S = 1767225600.0
#: metrics that measure the machine, not the flight (excluded from the determinism promise)
WALL_CLOCK_FIELDS = ("wall_time_s", "realtime_factor")


class PlotMode(StrEnum):
    """When a run directory's chapter 8 plots (``gcs.records.plots``) are drawn."""

    #: before ``fly`` returns (the library default: the PNGs are there when it returns)
    INLINE = "inline"
    #: by a detached ``python -m gcs.records.plot_run RUN_DIR`` child started as the flight ends,
    #: reading the records back (``gcs fly``'s default: off the command's critical path)
    BACKGROUND = "background"
    #: not at all (``gcs report`` draws missing plots)
    NONE = "none"


@dataclass(frozen=True)
class FlyOptions:
    mission: str | Path
    controller: ControllerName = ControllerName.PID
    mode: ControlMode = ControlMode.OFFBOARD_MOTORS
    plant: PlantModel = PlantModel.FULL
    link: str | None = None  # default: the mission's
    link_profile: Any | None = None  # a built links.profiles.LinkProfile (sweeps); over ``link``
    lockstep: bool = True
    seed: int = 0
    connect: str | None = None
    out_dir: Path | None = None
    write_records: bool = True
    predict: bool = True
    sensor_noise: bool = True
    mass_scale: float = 1.0
    motor_thrust_factor: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    latency_ms: float | None = None  # override both directions' one-way latency
    extra_wind_ned_mps: tuple[float, float, float] | None = None
    controller_file: Path | None = None
    save_adapted: Path | None = None
    telemetry: object | None = None  # a gcs.telemetry.publisher.TelemetryPublisher, or None
    on_tick: Callable[[Any, float], None] | None = None  # (GroundStation, t_s) per tick
    stop_after_s: float | None = None  # stop the loop early (tests of killed runs)
    compensated: bool = False  # the full model's thrust corrected by the chapter 6 network
    #: the vehicle's on-board loops: pid, fnn (FnnOnboard), or auto: the fuzzy-neural
    #: attitude loop when the ground flies fnn / fnn-static, else the cascaded PID
    onboard: OnboardName = OnboardName.AUTO
    plots: PlotMode = PlotMode.INLINE
    #: build the ground controller instead of ``make_controller`` (the tuner's candidates):
    #: ``factory(model, nominal_params, mode) -> Controller``
    controller_factory: Callable | None = None
    #: MAVLink 2 signing key (32 bytes) of the vehicle, or None (unsigned)
    signing_key: bytes | None = None
    #: the embedded vehicle's personality: px4 or ardupilot (sitl_plant.firmware.personality)
    autopilot: str = "px4"
    #: the embedded vehicle also sends its GPS-shaped streams (GPS_RAW_INT, VFR_HUD, ...): off by
    #: default, so a link profile's byte budget (and the behaviour pin) is as before
    gps_telemetry: bool = False


def _member(enum: type[StrEnum], value: object, option: str, what: str) -> StrEnum:
    try:
        return enum(value)
    except ValueError:
        raise BadInputError(f"{option}: unknown {what} {str(value)!r}; choose {choices(enum)}"
                            ) from None


def validate_options(opts: FlyOptions) -> FlyOptions:
    """``opts`` with its choices as enum members; :class:`BadInputError` names a bad one."""
    from sitl_plant.firmware.personality import PERSONALITIES

    if opts.autopilot not in PERSONALITIES:
        raise BadInputError(f"--autopilot: unknown autopilot {opts.autopilot!r}; choose "
                            f"{', '.join(PERSONALITIES)}")
    opts = replace(
        opts,
        mode=_member(ControlMode, opts.mode, "--mode", "mode"),
        plant=_member(PlantModel, opts.plant, "--plant", "plant"),
        controller=_member(ControllerName, opts.controller, "--controller", "controller"),
        onboard=_member(OnboardName, opts.onboard, "--onboard", "on-board controller"),
        plots=_member(PlotMode, opts.plots, "--plots", "plot mode"),
    )
    if not (0.1 <= opts.mass_scale <= 10):
        raise BadInputError(f"mass_scale must be within 0.1..10, got {opts.mass_scale}")
    if len(opts.motor_thrust_factor) != 4 or not all(
            0.0 < f <= 2.0 for f in opts.motor_thrust_factor):
        raise BadInputError("motor_thrust_factor must be four factors in (0, 2], got "
                            f"{opts.motor_thrust_factor}")
    if opts.compensated and opts.plant != PlantModel.FULL:
        raise BadInputError(
            "--compensated corrects the full model's thrust curve: use --plant full")
    if opts.latency_ms is not None and not (0 <= opts.latency_ms <= 5000):
        raise BadInputError(f"latency_ms must be within 0..5000, got {opts.latency_ms}")
    # numbers in their ranges and outputs writable before any work (core.limits, core.outputs)
    check_seed("--seed", opts.seed)
    if opts.stop_after_s is not None:
        check_duration("stop_after_s", opts.stop_after_s)
    if opts.write_records:
        check_output_dir(opts.out_dir, "--out")
    check_output_file(opts.save_adapted, "--save-adapted")
    return opts


def onboard_name(opts: FlyOptions) -> OnboardName:
    """The on-board loops ``opts`` asks for, ``auto`` resolved."""
    if opts.onboard != OnboardName.AUTO:
        return OnboardName(opts.onboard)
    return (OnboardName.FNN if opts.controller in (ControllerName.FNN, ControllerName.FNN_STATIC)
            else OnboardName.PID)
