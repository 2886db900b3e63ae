"""The full 6-DOF model of the same vehicle, in NED / FRD.

State: ``position_ned_m, velocity_ned_mps, quaternion (w,x,y,z body FRD -> NED),
rates_frd_rad_s, motor_speed_rad_s`` (17).  Inputs: four motor voltages (1 front, 2 left,
3 rear, 4 right).

* Motors: (3-65) solved for Omega_dot, speed saturating at ``max_motor_speed_rad_s`` (380 rad/s,
  section 8.0).
* Thrust: the seed's static curve through rotor speed, F(Omega) = k_V V_ss(Omega)^2 with
  V_ss(Omega) = (R D / k_q) Omega^2 + k_e Omega (Table 6-1's Simulink column), or, with
  ``thrust_law: kf-omega2``, F = k_F Omega^2 matched at hover.  Axial inflow (momentum theory at
  constant power): F = F0 (1 - V_c / (3 v_h)), V_c the vertical air-relative speed (a climb,
  or a downward wind) projected on the thrust axis, v_h = sqrt(F0 / (2 rho A)).  The edgewise
  flow of forward flight is left out: axial momentum theory would read a tilted disc's
  forward speed as a climb and take thrust away, where a real rotor gains translational lift.
* Torques: roll l (F2 - F4), pitch l (F1 - F3) from the rotor positions; yaw from the rotors'
  reaction torques s_i (D Omega_i^2 + J Omega_dot_i), s_i = +1 for a rotor turning
  counter-clockwise seen from above (1 and 3, as in the seed), whose reaction turns the body
  clockwise: speeding up 1 and 3 yaws the nose right (positive FRD yaw).
* Rigid body (3-24 and 3-34 with the terms the seed drops): I w_dot = tau - w x (I w) - w x h,
  h = the rotors' angular momentum; m v_dot = R F_body + m g + drag.
* Drag (3-38): -1/2 rho (C_D A)_i |v_rel,i| v_rel,i per NED axis on the air-relative velocity.
* Ground at down = ``ground_down_m``: resting on it the vehicle is held (normal force and
  viscous friction); it cannot sink through it (``project``).
"""

from __future__ import annotations

import numpy as np

from core.rotations import quat_to_euler, quat_to_matrix
from core.vehicle import VehicleParams
from sitl_plant.model import StateLayout, Truth, clip_volts, motor_speed_derivative

LAYOUT = StateLayout(
    ("position_ned_m", 3),
    ("velocity_ned_mps", 3),
    ("quaternion", 4),
    ("rates_frd_rad_s", 3),
    ("motor_speed_rad_s", 4),
)
_P, _V, _Q, _R, _W = (LAYOUT[n] for n in LAYOUT.names)
GROUND_DAMPING_1_S = 50.0


def rotor_thrust_n(omega: np.ndarray, p: VehicleParams) -> np.ndarray:
    """Static thrust per rotor (no inflow) from rotor speed, by the configured law."""
    if p.thrust_law == "kf-omega2":
        f0 = p.kf_n_s2 * omega * omega
    else:
        vss = p.steady_voltage_v(omega)
        f0 = p.thrust_per_volt2_n * vss * vss
    f0 = f0 + p.thrust_correction_at(omega)
    return f0 * np.asarray(p.motor_thrust_factor)


def inflow_factor(f0: np.ndarray, climb_through_disc_mps: np.ndarray, p: VehicleParams):
    """Momentum-theory thrust factor 1 - V_c / (3 v_h), kept within [0, 2]."""
    vh = np.sqrt(np.maximum(f0, 1e-9) / (2.0 * p.air_density_kg_m3 * p.disc_area_m2))
    return np.clip(1.0 - climb_through_disc_mps[..., None] / (3.0 * vh), 0.0, 2.0)


class FullModel:
    """Rigid-body Newton-Euler quad-rotor with motor dynamics, drag, inflow and ground."""

    name = "full"
    layout = LAYOUT
    yaw_sign = 1.0
    #: thrust follows the rotor speeds, which lag their voltages (3-65)
    has_motor_lag = True

    def derivative(self, t, x, u, params: VehicleParams, wind_ned_mps=None):
        p = params
        x = np.asarray(x, dtype=float)
        volts = clip_volts(u, p)
        q = x[..., _Q]
        w = x[..., _R]
        omega = x[..., _W]
        vel = x[..., _V]
        wdot = motor_speed_derivative(omega, volts, p)
        rot = quat_to_matrix(q)  # body -> NED
        wind = np.zeros(3) if wind_ned_mps is None else np.asarray(wind_ned_mps, dtype=float)
        rel = vel - wind
        f0 = rotor_thrust_n(omega, p)
        # inflow: the vertical air-relative speed projected on the thrust axis (a climb or a
        # downward wind); forward flight's edgewise flow is left out (see the docstring)
        f = f0 * inflow_factor(f0, -rot[..., 2, 2] * rel[..., 2], p) if p.axial_inflow else f0
        thrust = f.sum(axis=-1)
        # Force in NED: thrust along body -z, gravity, drag.
        acc = -rot[..., :, 2] * (thrust / p.mass_kg)[..., None]
        acc = acc + np.array([0.0, 0.0, p.gravity_mps2])
        area = np.array(
            [p.drag_area_horizontal_m2, p.drag_area_horizontal_m2, p.drag_area_vertical_m2]
        )
        acc = acc - 0.5 * p.air_density_kg_m3 * area * np.abs(rel) * rel / p.mass_kg
        # Torques (FRD).
        l = p.arm_length_m
        s = np.asarray(p.spin_sign)
        jr = p.rotor_inertia_kg_m2
        tau = np.stack(
            [
                l * (f[..., 1] - f[..., 3]),
                l * (f[..., 0] - f[..., 2]),
                (s * (p.rotor_drag_coefficient_n_m_s2 * omega * omega + jr * wdot)).sum(axis=-1),
            ],
            axis=-1,
        )
        inertia = np.array([p.inertia_xx_kg_m2, p.inertia_yy_kg_m2, p.inertia_zz_kg_m2])
        h_rotor_z = -jr * (s * omega).sum(axis=-1)
        iw = inertia * w
        gyro = np.stack(
            [w[..., 1] * h_rotor_z, -w[..., 0] * h_rotor_z, np.zeros_like(h_rotor_z)], axis=-1
        )
        wdot_body = (tau - np.cross(w, iw) - gyro) / inertia
        # Quaternion kinematics q_dot = 1/2 q * (0, w).
        qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
        qdot = 0.5 * np.stack(
            [
                -qx * wx - qy * wy - qz * wz,
                qw * wx + qy * wz - qz * wy,
                qw * wy - qx * wz + qz * wx,
                qw * wz + qx * wy - qy * wx,
            ],
            axis=-1,
        )
        on_ground = x[..., _P.start + 2] >= p.ground_down_m
        resting = on_ground & (acc[..., 2] >= 0.0)
        acc = np.where(resting[..., None], -GROUND_DAMPING_1_S * vel, acc)
        wdot_body = np.where(resting[..., None], -GROUND_DAMPING_1_S * w, wdot_body)
        return np.concatenate([vel, acc, qdot, wdot_body, wdot], axis=-1)

    def project(self, x, params: VehicleParams):
        x = np.array(x, dtype=float, copy=True)
        d = x[..., _P.start + 2]
        below = d > params.ground_down_m
        x[..., _P.start + 2] = np.where(below, params.ground_down_m, d)
        vd = x[..., _V.start + 2]
        x[..., _V.start + 2] = np.where(below & (vd > 0), 0.0, vd)
        q = x[..., _Q]
        x[..., _Q] = q / np.linalg.norm(q, axis=-1, keepdims=True)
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
        from core.rotations import euler_to_quat

        x = np.zeros(LAYOUT.size)
        x[_P] = position_ned_m
        x[_V] = velocity_ned_mps
        x[_Q] = euler_to_quat(np.asarray(euler_rad, dtype=float))
        x[_W] = motor_speed_rad_s
        return x

    def truth(self, x) -> Truth:
        x = np.asarray(x, dtype=float)
        q = x[..., _Q]
        return Truth(
            position_ned_m=x[..., _P].copy(),
            velocity_ned_mps=x[..., _V].copy(),
            quaternion=q.copy(),
            euler_rad=quat_to_euler(q),
            rates_frd_rad_s=x[..., _R].copy(),
            motor_speed_rad_s=x[..., _W].copy(),
        )
