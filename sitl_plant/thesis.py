"""The seed's analytical model, equation (3-90), in its own frame.

State (thesis frame: x north, y west, z up; Euler angles phi, theta, psi of the seed):
``position_nwu_m, velocity_nwu_mps, euler_rad, euler_rate_rad_s, motor_speed_rad_s`` (16).
Inputs: the four motor voltages, motors numbered as the seed's (1 front, 2 left, 3 rear, 4 right).

    Omega_dot_i = (k_q / (R J)) (V_i - k_e Omega_i - (R D / k_q) Omega_i^2)            (3-65)
    phi_ddot    = (l k_V / I_xx) (V_2^2 - V_4^2)                                       (3-75)
    theta_ddot  = (l k_V / I_yy) (V_3^2 - V_1^2)                                       (3-77)
    psi_ddot    = (J / I_zz)(W1' - W2' + W3' - W4') + (D / I_zz)(W1^2 - W2^2 + W3^2 - W4^2) (3-82)
    x_ddot      = (k_V / m) sum V^2 (c phi s theta c psi + s phi s psi)                (3-84)
    y_ddot      = (k_V / m) sum V^2 (s psi s theta c phi - c psi s phi)                (3-86)
    z_ddot      = (k_V / m) sum V^2 c phi c theta - g                                  (3-89)

with k_V = 2 rho A (f eta k_t / k_q)^2 from (3-73).  The seed drops drag (section 3.0.7.3); with
``with_drag=True`` the seed's own (3-38) drag acts on the air-relative velocity, so that wind
can push this model too.  Ground contact: the vehicle cannot sink below z = 0.

Sign note: read in the seed's frame (z up), (3-82) turns the body the same way as a faster pair
1-3 spins if that pair turns clockwise seen from above.  The seed states 1 and 3 turn
counter-clockwise, so this model's yaw response is the mirror of the physical one; the full
model uses the physical reaction torque.  ``yaw_sign`` tells mixers which way round it is.
"""

from __future__ import annotations

import numpy as np

from core.rotations import euler_rates_to_body_rates, euler_to_quat
from core.vehicle import VehicleParams
from links.frames import (
    ned_euler_to_thesis,
    ned_to_thesis,
    thesis_euler_to_ned,
    thesis_to_ned,
)
from sitl_plant.model import StateLayout, Truth, clip_volts, motor_speed_derivative

LAYOUT = StateLayout(
    ("position_nwu_m", 3),
    ("velocity_nwu_mps", 3),
    ("euler_rad", 3),
    ("euler_rate_rad_s", 3),
    ("motor_speed_rad_s", 4),
)
_P, _V, _E, _ED, _W = (LAYOUT[n] for n in LAYOUT.names)


class ThesisModel:
    """Equation (3-90) as a pure function."""

    name = "thesis"
    layout = LAYOUT
    # A faster 1-3 pair gives psi_ddot > 0 (counter-clockwise from above) = negative FRD yaw.
    yaw_sign = -1.0
    #: (3-75)..(3-89) take thrust from V^2 directly: no motor lag reaches the body
    has_motor_lag = False

    def __init__(self, with_drag: bool = False) -> None:
        self.with_drag = with_drag

    def derivative(self, t, x, u, params: VehicleParams, wind_ned_mps=None):
        p = params
        x = np.asarray(x, dtype=float)
        v = clip_volts(u, p)
        v2 = v * v * np.asarray(p.motor_thrust_factor)  # thrust per motor ~ V^2 (3-73)
        phi, theta, psi = x[..., _E.start], x[..., _E.start + 1], x[..., _E.start + 2]
        omega = x[..., _W]
        wdot = motor_speed_derivative(omega, v, p)
        kv = p.thrust_per_volt2_n
        sum_v2 = v2.sum(axis=-1)
        a_thrust = kv * sum_v2 / p.mass_kg
        cphi, sphi = np.cos(phi), np.sin(phi)
        cth, sth = np.cos(theta), np.sin(theta)
        cpsi, spsi = np.cos(psi), np.sin(psi)
        acc = np.stack(
            [
                a_thrust * (cphi * sth * cpsi + sphi * spsi),
                a_thrust * (spsi * sth * cphi - cpsi * sphi),
                a_thrust * cphi * cth - p.gravity_mps2,
            ],
            axis=-1,
        )
        vel = x[..., _V]
        if self.with_drag:
            wind = np.zeros(3) if wind_ned_mps is None else ned_to_thesis(wind_ned_mps)
            rel = vel - wind
            area = np.array(
                [p.drag_area_horizontal_m2, p.drag_area_horizontal_m2, p.drag_area_vertical_m2]
            )
            acc = acc - 0.5 * p.air_density_kg_m3 * area * np.abs(rel) * rel / p.mass_kg
        l_kv = p.arm_length_m * kv
        j, d, izz = p.rotor_inertia_kg_m2, p.rotor_drag_coefficient_n_m_s2, p.inertia_zz_kg_m2
        w2 = omega * omega
        ang = np.stack(
            [
                l_kv / p.inertia_xx_kg_m2 * (v2[..., 1] - v2[..., 3]),
                l_kv / p.inertia_yy_kg_m2 * (v2[..., 2] - v2[..., 0]),
                j / izz * (wdot[..., 0] - wdot[..., 1] + wdot[..., 2] - wdot[..., 3])
                + d / izz * (w2[..., 0] - w2[..., 1] + w2[..., 2] - w2[..., 3]),
            ],
            axis=-1,
        )
        # Ground contact: resting on z = 0, nothing pushes it through the ground.
        on_ground = x[..., _P.start + 2] <= -p.ground_down_m
        resting = on_ground & (acc[..., 2] <= 0.0)
        acc = np.where(resting[..., None], -_GROUND_DAMPING_1_S * vel, acc)
        ang = np.where(resting[..., None], -_GROUND_DAMPING_1_S * x[..., _ED], ang)
        return np.concatenate([vel, acc, x[..., _ED], ang, wdot], axis=-1)

    def project(self, x, params: VehicleParams):
        x = np.array(x, dtype=float, copy=True)
        z = x[..., _P.start + 2]
        below = z < -params.ground_down_m
        x[..., _P.start + 2] = np.where(below, -params.ground_down_m, z)
        vz = x[..., _V.start + 2]
        x[..., _V.start + 2] = np.where(below & (vz < 0), 0.0, vz)
        x[..., _W] = np.clip(x[..., _W], 0.0, params.max_motor_speed_rad_s)
        return x

    def initial_state(
        self,
        params,
        position_ned_m=(0.0, 0.0, 0.0),
        euler_rad=(0.0, 0.0, 0.0),
        motor_speed_rad_s=(0.0, 0.0, 0.0, 0.0),
        velocity_ned_mps=(0.0, 0.0, 0.0),
    ):
        x = np.zeros(LAYOUT.size)
        x[_P] = ned_to_thesis(position_ned_m)
        x[_V] = ned_to_thesis(velocity_ned_mps)
        x[_E] = ned_euler_to_thesis(euler_rad)
        x[_W] = motor_speed_rad_s
        return x

    def truth(self, x) -> Truth:
        x = np.asarray(x, dtype=float)
        euler_ned = thesis_euler_to_ned(x[..., _E])
        rates_flu = euler_rates_to_body_rates(x[..., _E], x[..., _ED])
        return Truth(
            position_ned_m=thesis_to_ned(x[..., _P]),
            velocity_ned_mps=thesis_to_ned(x[..., _V]),
            quaternion=euler_to_quat(euler_ned),
            euler_rad=euler_ned,
            rates_frd_rad_s=rates_flu * np.array([1.0, -1.0, -1.0]),
            motor_speed_rad_s=x[..., _W].copy(),
        )


# Viscous damping of motion while resting on the ground (1/s); stable for RK4 at dt << 1/50 s.
_GROUND_DAMPING_1_S = 50.0
