"""Test helpers for the fuzzy-neural networks."""

from __future__ import annotations

import math

import numpy as np

from fnn.mixer import thrust_norm_from_newtons
from sitl_plant.control_types import AttitudeTarget, StateEstimate
from sitl_plant.plant import Plant


def torch_net(group, k):
    """The torch ``fnn.anfis.Anfis`` holding network ``k`` of a numpy group."""
    import torch

    from fnn.anfis import Anfis, AnfisSpec

    n_mfs = group.centres.shape[2]
    spec = AnfisSpec(input_ranges=((-1.0, 1.0),) * 3, n_mfs=n_mfs,
                     output_range=tuple(group.output_range[k]),
                     rules=tuple(map(tuple, group.rule_index)))
    net = Anfis(spec)
    with torch.no_grad():
        net.centres.copy_(torch.tensor(group.centres[k]))
        net.sigmas.copy_(torch.tensor(group.sigmas[k]))
        net.consequents.copy_(torch.tensor(group.consequents[k]))
    return net


def quat_roll_pitch(roll: float, pitch: float) -> np.ndarray:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    return np.array([cr * cp, sr * cp, cr * sp, -sr * sp])


def pitch_response(ctl, w_rad_s: float, model, params,
                   amp_rad: float = math.radians(3.0)) -> complex:
    """Closed-loop pitch / pitch-demand at ``w_rad_s``: the on-board controller ``ctl`` at
    250 Hz on ``model`` (the full plant at 1 kHz physics), a sinusoidal demand, the first third
    of the run discarded, the fundamental by projection."""
    x0 = model.initial_state(params, position_ned_m=(0, 0, -10),
                             motor_speed_rad_s=(params.hover_speed_rad_s,) * 4)
    plant = Plant(model, params, x0, dt_s=1e-3)
    ctl.reset()
    t_end = max(6.0, 5 * 2 * math.pi / w_rad_s)
    ts, ref, out = [], [], []
    for k in range(int(t_end * 250)):
        t = k / 250
        tr = plant.truth()
        est = StateEstimate(t_s=t, position_ned_m=tr.position_ned_m,
                            velocity_ned_mps=tr.velocity_ned_mps, quaternion=tr.quaternion,
                            euler_rad=tr.euler_rad, rates_frd_rad_s=tr.rates_frd_rad_s,
                            motor_speed_rad_s=tr.motor_speed_rad_s)
        a = amp_rad * math.sin(w_rad_s * t)
        thrust = thrust_norm_from_newtons(params.weight_n / math.cos(a), params)
        plant.step(ctl.update(t, est, AttitudeTarget(quaternion=quat_roll_pitch(0.0, a),
                                                     thrust_norm=thrust)), None, 4)
        ts.append(t)
        ref.append(a)
        out.append(tr.euler_rad[1])
    ts, ref, out = map(np.asarray, (ts, ref, out))
    keep = ts > t_end / 3
    basis = np.exp(-1j * w_rad_s * ts[keep])
    return complex((out[keep] @ basis) / (ref[keep] @ basis))
