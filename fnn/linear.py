"""The fuzzy-neural hierarchy linearised at hover: its loops' open-loop responses L(jw).

The same linear plant as the PID's design model (``fnn.pid.loop_open_responses``, the seed's
appendix F linearisation at hover: thrust lag -- the lead's closed-loop ``tau_c`` -- inertia,
``g tilt``, the zero-order hold ``exp(-s T/2)`` of each loop's rate, the link's round trip
``exp(-s tau)`` in every loop that crosses it), with the hierarchy's own loop structure:

* **attitude** (roll / pitch; ground or on board): the network's angular acceleration demand
  ``k_p e + k_d ė + k_i ∫e`` (ė = -body rate) through the thrust lag onto ``1/s²``;
* **position_horizontal**: the north / east network's acceleration demand ``k_p e + k_d ė +
  k_i ∫e`` (e, ė: position and velocity error) as a tilt ``a/g`` through the closed attitude
  loop (reference -> attitude) onto ``g/s²``: one loop, no velocity stage;
* **velocity_vertical**: the throttle network's upward acceleration on the vertical-velocity
  error (``k_d`` on its rate through the first-order filter ``rate_derivative_filter_s``)
  through the thrust lag onto ``1/s``;
* **position_vertical**: the down network's vertical-velocity demand through the closed
  vertical-velocity loop onto ``1/s``.

The gains are **the trained networks' own**: each network's Jacobian at the operating point
``(e, ė, ∫e) = 0`` by central differences (:func:`network_gains`), not the teacher's numbers (the
two agree because the networks reproduce their teacher; ``tests/test_fnn_linear.py`` checks
it).  The on-line adaptation is not in the model (integral weights at their trained 1), nor
the estimator's forward prediction -- as in the PID's model.

In ``offboard-motors`` every loop crosses the link (the delay sits inside the attitude loop and
so inside every outer loop); in ``offboard-attitude`` the attitude loop runs on board at the
vehicle's rate (its own networks, ``onboard_rotation``) and only the position loops and the
vertical-velocity loop (the collective is computed on the ground) see the link.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from core.modes import ControlMode
from core.vehicle import VehicleParams
from fnn.hierarchy import AnfisGroup, HierarchyConfig
from fnn.loops import GROUPS, LOOPS, ONBOARD_GROUP
from fnn.pid import _W

#: central-difference step, in units of each input's scale (the networks are smooth)
_STEP = 1e-4


def network_gains(group: AnfisGroup, names: tuple[str, ...]) -> dict[str, np.ndarray]:
    """``{loop: (k_p, k_d, k_i)}``: the Jacobian of each network of ``group`` at zero input."""
    k = len(names)
    out = {}
    for j in range(3):
        h = _STEP * group.input_scale[:, j]
        x_plus = np.zeros((k, 3))
        x_minus = np.zeros((k, 3))
        x_plus[:, j], x_minus[:, j] = h, -h
        d = (group(x_plus) - group(x_minus)) / (2.0 * h)
        for i, name in enumerate(names):
            out.setdefault(name, np.zeros(3))[j] = d[i]
    return out


def hierarchy_gains(groups: Mapping[str, AnfisGroup]) -> dict[str, np.ndarray]:
    """Every loop's linear gains: the seven ground networks, and ``onboard_roll|pitch|yaw``
    when the weights hold the on-board group."""
    out: dict[str, np.ndarray] = {}
    for g, sl in GROUPS.items():
        out.update(network_gains(groups[g], LOOPS[sl]))
    if ONBOARD_GROUP in groups:
        ob = network_gains(groups[ONBOARD_GROUP], ("roll", "pitch", "yaw"))
        out.update({f"onboard_{k}": v for k, v in ob.items()})
    return out


def _pid(g: np.ndarray, s: np.ndarray, derivative_filter_s: float = 0.0) -> np.ndarray:
    kp, kd, ki = g
    return kp + kd * s / (derivative_filter_s * s + 1.0) + ki / s


def fnn_loop_open_responses(mode: str, gains: Mapping[str, np.ndarray], config: HierarchyConfig,
                            params: VehicleParams, delay_s: float = 0.0, motor_lag: bool = True,
                            w: np.ndarray = _W, predict: bool = False) -> dict[str, np.ndarray]:
    """Open-loop responses of the hierarchy's loops in ``mode`` (see the module docstring);
    ``attitude`` is in the result for ``offboard-motors`` (a link loop there) and as
    ``onboard_attitude`` for ``offboard-attitude``.  ``predict``: the ground estimator's forward
    prediction, the position (not the velocity) propagated by the round trip with the delayed
    velocity: the position error's terms (``k_p``, ``k_i``) gain the lead ``1 + s delay_s``."""
    if mode not in tuple(ControlMode):
        raise ValueError(f"unknown mode {mode!r}")
    s = 1j * w
    g = params.gravity_mps2
    # the lead's closed-loop thrust lag: the ground's in offboard-motors, the vehicle's on board
    tau = config.motor_tau_c_s if mode == ControlMode.OFFBOARD_MOTORS \
        else config.onboard_config().motor_tau_c_s
    lag = 1.0 / (tau * s + 1.0) if motor_lag else np.ones_like(s)
    d_ground = np.exp(-s * (delay_s + 0.5 / config.rate_hz))
    if mode == ControlMode.OFFBOARD_MOTORS:
        att_gains, d_att, d_outer = gains["roll"], d_ground, np.ones_like(s)
        d_vert = d_ground
    else:
        att_gains = gains["onboard_roll"]
        d_att = np.exp(-s * 0.5 / config.onboard_rate_hz)
        d_outer = d_ground
        d_vert = d_ground * d_att
    plant_att = lag * d_att / s**2
    l_att = _pid(att_gains, s) * plant_att
    kp, _, ki = att_gains
    t_att = (kp + ki / s) * plant_att / (1.0 + l_att)  # attitude reference -> attitude
    lead = 1.0 + s * delay_s if predict else np.ones_like(s)

    def position_law(g3: np.ndarray) -> np.ndarray:
        kp_, kd_, ki_ = g3
        return (kp_ + ki_ / s) * lead + kd_ * s

    l_ph = position_law(gains["north"]) * (t_att / g) * d_outer * g / s**2
    l_vv = _pid(gains["throttle"], s, config.rate_derivative_filter_s) * lag * d_vert / s
    t_vv = l_vv / (1.0 + l_vv)
    l_pv = position_law(gains["down"]) * t_vv / s
    out = {"attitude" if mode == ControlMode.OFFBOARD_MOTORS else "onboard_attitude": l_att,
           "position_horizontal": l_ph, "velocity_vertical": l_vv, "position_vertical": l_pv}
    return out


def fnn_actuator_open_responses(mode: str, gains: Mapping[str, np.ndarray],
                                config: HierarchyConfig, params: VehicleParams,
                                delay_s: float = 0.0, motor_lag: bool = True, w: np.ndarray = _W,
                                stages: Mapping[str, np.ndarray] | None = None
                                ) -> dict[str, np.ndarray]:
    """``{"link_lateral", "link_vertical"}``: the hierarchy broken at the link's input with
    every other loop closed -- the break points the margin constraint shares with the PID
    cascade (``fnn.pid.ACTUATOR_LOOPS``, ``fnn.pid.actuator_open_responses``), on the model of
    ``fnn_loop_open_responses`` (no forward prediction).

    offboard-motors, lateral (torque demand u, attitude theta = lag delay u / s^2, x = g theta
    / s^2; the attitude network's ė is -body rate, the north network's e, ė the position and
    velocity errors: ``P = k_p + k_d s + k_i / s`` on -x)::

        L = [(k_pa + k_ia / s) (1 + P / s^2) + k_da s] lag delay / s^2

    offboard-attitude, lateral (the attitude set-point, the on-board attitude loop closed):
    the north network's loop itself, ``P T_att delay / s^2``.  Vertical (the collective,
    throttle ``C_t`` on the up-velocity error, the down network ``P_d`` on the altitude error):
    ``L = C_t (1 + P_d / s) lag delay / s``.  ``stages``: ``fnn_loop_open_responses`` of the
    same arguments when the caller has them already (offboard-attitude's lateral loop is one).
    """
    s = 1j * w
    tau = config.motor_tau_c_s if mode == ControlMode.OFFBOARD_MOTORS \
        else config.onboard_config().motor_tau_c_s
    lag = 1.0 / (tau * s + 1.0) if motor_lag else np.ones_like(s)
    d_ground = np.exp(-s * (delay_s + 0.5 / config.rate_hz))
    kp, kd, ki = gains["north"]
    p_h = kp + kd * s + ki / s
    if mode == ControlMode.OFFBOARD_MOTORS:
        kpa, kda, kia = gains["roll"]
        lateral = ((kpa + kia / s) * (1.0 + p_h / s**2) + kda * s) * lag * d_ground / s**2
        d_vert = d_ground
    else:
        if stages is None:
            stages = fnn_loop_open_responses(mode, gains, config, params, delay_s, motor_lag, w)
        lateral = stages["position_horizontal"]
        d_vert = d_ground * np.exp(-s * 0.5 / config.onboard_rate_hz)
    kpd, kdd, kid = gains["down"]
    vertical = _pid(gains["throttle"], s, config.rate_derivative_filter_s) \
        * (1.0 + (kpd + kdd * s + kid / s) / s) * lag * d_vert / s
    return {"link_lateral": lateral, "link_vertical": vertical}


def margins_report(weights_file=None) -> str:
    """A text table of every loop's margins in both modes at zero link delay."""
    from core.vehicle import load_vehicle
    from fnn.flight import DEFAULT_WEIGHTS, load_weights
    from fnn.hierarchy import load_config
    from fnn.pid import _margins

    gains = hierarchy_gains(load_weights(weights_file or DEFAULT_WEIGHTS)[0])
    cfg, params = load_config(), load_vehicle()
    lines = []
    for mode in ControlMode:
        lines.append(f"{mode} (no link delay)")
        lines.append(f"  {'loop':22s} {'w_c rad/s':>10s} {'PM deg':>8s} {'GM dB':>8s} "
                     f"{'DM ms':>8s}")
        for name, L in fnn_loop_open_responses(mode, gains, cfg, params).items():
            m = _margins(L)
            lines.append(f"  {name:22s} {m.crossover_rad_s:10.2f} {m.phase_margin_deg:8.1f} "
                         f"{m.gain_margin_db:8.1f} {m.delay_margin_s * 1e3:8.1f}")
    return "\n".join(lines)


__all__ = ["fnn_actuator_open_responses", "fnn_loop_open_responses", "hierarchy_gains",
           "margins_report", "network_gains"]

if __name__ == "__main__":  # pragma: no cover - a design aid
    print(margins_report())
