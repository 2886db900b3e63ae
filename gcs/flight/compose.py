"""Composition of a flight's parts from its options: the vehicle's parameters, the link
profile, the ground and on-board controllers, the mission's wind, the per-vehicle seeds.

Pure construction, no loop: ``gcs.flight.sources`` builds worlds from these and
``gcs.flight.loop`` flies them.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from core.modes import ControllerName, ControlMode, OnboardName, choices
from core.protocols import Controller, OnboardController
from core.vehicle import VehicleParams, load_vehicle
from gcs.errors import BadInputError
from gcs.flight.options import FlyOptions
from gcs.ground.mission import Mission
from links.profiles import LinkProfile, load_profile


def vehicle_for(mission: Mission, opts: FlyOptions) -> VehicleParams:
    """The mission's vehicle with the run's variations (mass, motor thrust factors)."""
    params = load_vehicle(mission.vehicle_path())
    params = params.replace(
        mass_kg=params.mass_kg * opts.mass_scale,
        motor_thrust_factor=tuple(float(f) for f in opts.motor_thrust_factor),
        ground_down_m=mission.ground_down_m,
    )
    return compensate(params) if opts.compensated else params


def compensate(params: VehicleParams) -> VehicleParams:
    """The plant's thrust curve corrected toward the flight experiment by the chapter 6 network
    (``fnn.compensation``), as the plant's 16-knot correction table."""
    from fnn.compensation import plant_correction

    values, speed_range, _ = plant_correction(params)
    return params.replace(thrust_correction_n=values, thrust_correction_range_rad_s=speed_range)


def link_for(mission: Mission, opts: FlyOptions) -> LinkProfile:
    profile = opts.link_profile or load_profile(opts.link or mission.link)
    if opts.latency_ms is not None:
        half = opts.latency_ms / 2.0
        profile = replace(profile, name=f"{profile.name}@{opts.latency_ms:g}ms",
                          uplink=replace(profile.uplink, latency_ms=half),
                          downlink=replace(profile.downlink, latency_ms=half))
    return profile


def onboard_controller(name: OnboardName | str, model, params: VehicleParams,
                       controller_file: Path | None = None) -> OnboardController:
    """The vehicle's on-board loops (``OnboardController``): the cascaded PID, or the
    fuzzy-neural attitude controller (``fnn.flight.FnnOnboard``) injected into the SITL."""
    if name == OnboardName.PID:
        from fnn.pid import OnboardPid

        return OnboardPid.for_model(model, params)
    if name == OnboardName.FNN:
        from fnn.flight import FnnOnboard

        return FnnOnboard(model, params, weights_file=controller_file)
    raise BadInputError(f"--onboard: unknown on-board controller {str(name)!r}; choose "
                        f"{choices(OnboardName)}")


def make_controller(name: ControllerName | str, model, params: VehicleParams,
                    mode: ControlMode | str, controller_file: Path | None = None) -> Controller:
    """The ground controller by name (a ``core.protocols.Controller``)."""
    if name == ControllerName.PID:
        from fnn.pid import PidController

        return PidController.for_model(model, params, mode)
    if name in (ControllerName.FNN, ControllerName.FNN_STATIC):
        try:
            from fnn.flight import make_fnn_controller
        except ImportError:
            raise BadInputError(f"--controller: {name!r} is not available in this build"
                                ) from None
        return make_fnn_controller(model, params, mode, adapt=name == ControllerName.FNN,
                                   weights_file=controller_file)
    raise BadInputError(f"--controller: unknown controller {str(name)!r}; choose "
                        f"{choices(ControllerName)}")


class MissionWind:
    """The mission's wind as the simulation applies it.

    The scheduled part (steady vector and its events) counts time from the start of the first
    leg, which only the flight knows: until ``set_time_origin`` is called the steady vector
    alone blows.  Gusts arrive with the wind: they start at the first event (or at the origin
    when there is none).  The gust draws come from the mission's gust ``seed`` combined with
    the run's seed, so ``--seed`` varies the gust realisation too."""

    def __init__(self, cfg: dict, run_seed: int) -> None:
        from sitl_plant.wind import (
            ScheduledWind,
            gust_config_from_dict,
            make_gust,
            scheduled_config_from_dict,
        )

        sched_cfg = {k: v for k, v in cfg.items() if k != "gust"}
        self.scheduled = ScheduledWind(scheduled_config_from_dict(sched_cfg))
        self.scheduled.set_time_origin(math.inf)
        self.gust = None
        self._gust_delay_s = min((e["at_s"] for e in cfg.get("events", [])), default=0.0)
        self._gust_start_s = math.inf
        if cfg.get("gust") is not None:
            gcfg = gust_config_from_dict(cfg["gust"])
            gust_seed = gcfg.seed if gcfg.seed is not None else 0
            rng = np.random.default_rng(np.random.SeedSequence([int(gust_seed), int(run_seed)]))
            self.gust = make_gust(replace(gcfg, seed=None), rng)

    def set_time_origin(self, t_s: float) -> None:
        self.scheduled.set_time_origin(t_s)
        self._gust_start_s = t_s + self._gust_delay_s

    def velocity_ned_mps(self, t_s: float) -> np.ndarray:
        w = self.scheduled.velocity_ned_mps(t_s)
        if self.gust is not None and t_s >= self._gust_start_s:
            w = w + self.gust.velocity_ned_mps(t_s - self._gust_start_s)
        return w


def mission_wind(mission: Mission, seed: int, opts: FlyOptions) -> MissionWind:
    """The mission's wind (plus ``opts.extra_wind_ned_mps``), every field validated."""
    from sitl_plant.wind import wind_from_config

    cfg = mission.wind_config()
    if opts.extra_wind_ned_mps is not None:
        cfg = dict(cfg)
        cfg["steady_ned_mps"] = list(np.asarray(cfg.get("steady_ned_mps", [0, 0, 0]), float)
                                     + np.asarray(opts.extra_wind_ned_mps, float))
    wind_from_config(cfg, np.random.default_rng(0))  # validates every field, names the bad one
    return MissionWind(cfg, seed)


def vehicle_seeds(run_seed: int, sysid: int) -> tuple[np.random.SeedSequence, ...]:
    """(vehicle, link) seed sequences of vehicle ``sysid`` in run ``run_seed``: independent of
    how many vehicles fly (the gusts come from the mission's gust seed and the run seed)."""
    return tuple(np.random.SeedSequence(int(run_seed), spawn_key=(int(sysid),)).spawn(2))


