"""Closed-loop frequency response of an on-board attitude loop, measured on the plant.

``pitch_response(ctl, w)``: the on-board controller ``ctl`` (``OnboardController``: the
cascaded PID or ``fnn.flight.FnnOnboard``) at 250 Hz on the full model (1 kHz physics), hovering,
with a sinusoidal pitch demand of ``amp_rad`` at ``w_rad_s`` (the collective keeping the weight
up); after the first third of the run, the fundamental of pitch over that of the demand by
projection.  ``python -m fnn.frequency_response`` prints the table of docs/FNN.md "On board"
(the on-board PID, the FNN's ground attitude networks flown on board, and its on-board
networks).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from core.estimate import StateEstimate
from core.modes import ControlMode, PlantModel
from core.protocols import OnboardController
from core.rotations import euler_to_quat
from core.setpoints import AttitudeTarget
from core.vehicle import VehicleParams, load_vehicle
from fnn.mixer import thrust_norm_from_newtons
from sitl_plant.plant import Plant

RATE_HZ = 250


def pitch_response(ctl: OnboardController, w_rad_s: float, model, params: VehicleParams,
                   amp_rad: float = math.radians(3.0)) -> complex:
    """Pitch / pitch demand at ``w_rad_s`` (complex: gain and phase); see the module doc."""
    x0 = model.initial_state(params, position_ned_m=(0, 0, -10),
                             motor_speed_rad_s=(params.hover_speed_rad_s,) * 4)
    plant = Plant(model, params, x0, dt_s=1e-3)
    ctl.reset()
    t_end = max(6.0, 5 * 2 * math.pi / w_rad_s)
    n = int(t_end * RATE_HZ)
    ts = np.arange(n) / RATE_HZ
    ref = amp_rad * np.sin(w_rad_s * ts)
    quats = euler_to_quat(np.stack([np.zeros(n), ref, np.zeros(n)], axis=-1))
    out = np.empty(n)
    substeps = round(1.0 / (RATE_HZ * plant.dt_s))
    for k in range(n):
        tr = plant.truth()
        est = StateEstimate(t_s=float(ts[k]), position_ned_m=tr.position_ned_m,
                            velocity_ned_mps=tr.velocity_ned_mps, quaternion=tr.quaternion,
                            euler_rad=tr.euler_rad, rates_frd_rad_s=tr.rates_frd_rad_s,
                            motor_speed_rad_s=tr.motor_speed_rad_s)
        thrust = thrust_norm_from_newtons(params.weight_n / math.cos(ref[k]), params)
        plant.step(ctl.update(float(ts[k]), est, AttitudeTarget(quaternion=quats[k],
                                                                thrust_norm=thrust)),
                   None, substeps)
        out[k] = tr.euler_rad[1]
    keep = ts > t_end / 3
    basis = np.exp(-1j * w_rad_s * ts[keep])
    return complex((out[keep] @ basis) / (ref[keep] @ basis))


def main(freqs_rad_s=(1.0, 3.0, 6.0, 12.0, 16.0, 24.0)) -> str:
    from fnn.flight import DEFAULT_WEIGHTS, FnnOnboard, load_weights
    from fnn.hierarchy import FnnHierarchy, NetworkBank, load_config
    from fnn.pid import OnboardPid
    from sitl_plant.plant import make_model

    model, params = make_model(PlantModel.FULL), load_vehicle()
    # the ground's attitude networks and rate-50 teacher on board (what FnnOnboard ran before it
    # had networks of its own): the ground config at the vehicle's rate
    ground = FnnOnboard(model, params)
    cfg = load_config()
    cfg = dataclasses.replace(cfg, rate_hz=cfg.onboard_rate_hz)
    ground.hierarchy = FnnHierarchy(NetworkBank(load_weights(DEFAULT_WEIGHTS)[0]), cfg,
                                    params.for_plant(model), ControlMode.OFFBOARD_MOTORS,
                                    name="fnn-onboard-ground-networks")
    ctls = {"on-board PID": OnboardPid.for_model(model, params),
            "FNN, ground networks on board (before)": ground,
            "FNN, on-board networks": FnnOnboard(model, params)}
    lines = ["| ω (rad/s) | " + " | ".join(f"{w:g}" for w in freqs_rad_s) + " |",
             "|---|" + "---|" * len(freqs_rad_s)]
    for name, ctl in ctls.items():
        cells = []
        for w in freqs_rad_s:
            t = pitch_response(ctl, w, model, params)
            cells.append(f"{abs(t):.2f} / {math.degrees(np.angle(t)):.0f}°")
        lines.append(f"| {name} |T| / phase | " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover - a design aid
    print(main())
