"""A torch twin of ``sitl_plant.full.FullModel``: derivative and RK4 step over batches.

The same equations as the numpy model (see ``sitl_plant/full.py``), written with out-of-place
torch operations so gradients flow through the plant (to train controllers by
back-propagation through simulated flight).  float64 by default, float32 optional.  State
layout as the full model's (17): position_ned_m 3, velocity_ned_mps 3, quaternion wxyz 4,
rates_frd_rad_s 3, motor_speed_rad_s 4; inputs: four motor voltages; wind NED.  Shapes
``(..., 17)``, ``(..., 4)``, ``(..., 3)`` broadcast.

Saturations (voltage, rotor speed, inflow factor, ground) are clamps and selects: their
gradients are those of the branch taken (zero across a saturated limit).  Only this module of
``sitl_plant`` imports torch.
"""

from __future__ import annotations

import torch

from core.vehicle import VehicleParams
from sitl_plant.full import GROUND_DAMPING_1_S, LAYOUT

_P, _V, _Q, _R, _W = (LAYOUT[n] for n in LAYOUT.names)


class TorchFullModel:
    """``derivative(x, u, wind)`` and ``rk4_step(x, u, dt_s, wind)`` of the full model."""

    def __init__(self, params: VehicleParams, dtype: torch.dtype = torch.float64,
                 device: torch.device | str | None = None) -> None:
        self.params = params
        self.dtype = dtype
        self.device = device
        p = params

        def t(v):
            return torch.as_tensor(v, dtype=dtype, device=device)

        self._spin = t(p.spin_sign)
        self._thrust_factor = t(p.motor_thrust_factor)
        self._inertia = t([p.inertia_xx_kg_m2, p.inertia_yy_kg_m2, p.inertia_zz_kg_m2])
        self._drag_area = t(
            [p.drag_area_horizontal_m2, p.drag_area_horizontal_m2, p.drag_area_vertical_m2]
        )
        self._gravity = t([0.0, 0.0, p.gravity_mps2])

    def _tensor(self, v) -> torch.Tensor:
        return torch.as_tensor(v, dtype=self.dtype, device=self.device)

    def motor_speed_derivative(self, omega: torch.Tensor, volts: torch.Tensor) -> torch.Tensor:
        p = self.params
        wdot = p.motor_gain * (
            volts - p.motor_speed_constant_v_s_per_rad * omega - p.motor_quad_v_s2 * omega * omega
        )
        zero = torch.zeros_like(wdot)
        wdot = torch.where((omega >= p.max_motor_speed_rad_s) & (wdot > 0), zero, wdot)
        return torch.where((omega <= 0.0) & (wdot < 0), zero, wdot)

    def rotor_thrust_n(self, omega: torch.Tensor) -> torch.Tensor:
        p = self.params
        if p.thrust_law == "kf-omega2":
            f0 = p.kf_n_s2 * omega * omega
        else:
            vss = p.motor_quad_v_s2 * omega * omega + p.motor_speed_constant_v_s_per_rad * omega
            f0 = p.thrust_per_volt2_n * vss * vss
        lo, hi = p.thrust_correction_range_rad_s
        if hi > lo:  # linear interpolation between the knots (VehicleParams.thrust_correction_at)
            values = torch.tensor(p.thrust_correction_n, dtype=omega.dtype, device=omega.device)
            n = values.shape[0]
            x = (torch.clamp(omega, lo, hi) - lo) / (hi - lo) * (n - 1)
            i = torch.clamp(torch.floor(x).long(), 0, n - 2)
            frac = x - i.to(omega.dtype)
            f0 = f0 + values[i] + frac * (values[i + 1] - values[i])
        return f0 * self._thrust_factor

    def derivative(self, x: torch.Tensor, u: torch.Tensor,
                   wind_ned_mps: torch.Tensor | None = None) -> torch.Tensor:
        p = self.params
        x = self._tensor(x)
        volts = torch.clamp(self._tensor(u), 0.0, p.max_motor_voltage_v)
        vel = x[..., _V]
        q = x[..., _Q]
        w = x[..., _R]
        omega = x[..., _W]
        wdot = self.motor_speed_derivative(omega, volts)
        qw, qx, qy, qz = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
        # third column of body -> NED: the thrust axis is its negative
        r02 = 2 * (qx * qz + qw * qy)
        r12 = 2 * (qy * qz - qw * qx)
        r22 = 1 - 2 * (qx * qx + qy * qy)
        zcol = torch.stack([r02, r12, r22], dim=-1)
        wind = torch.zeros(3, dtype=self.dtype, device=self.device) if wind_ned_mps is None \
            else self._tensor(wind_ned_mps)
        rel = vel - wind
        f0 = self.rotor_thrust_n(omega)
        if p.axial_inflow:
            climb = -r22 * rel[..., 2]  # vertical air-relative speed along the thrust axis
            rho2a = 2.0 * p.air_density_kg_m3 * p.disc_area_m2
            vh = torch.sqrt(torch.clamp(f0, min=1e-9) / rho2a)
            f = f0 * torch.clamp(1.0 - climb[..., None] / (3.0 * vh), 0.0, 2.0)
        else:
            f = f0
        thrust = f.sum(dim=-1)
        acc = -zcol * (thrust / p.mass_kg)[..., None] + self._gravity
        acc = acc - 0.5 * p.air_density_kg_m3 * self._drag_area * torch.abs(rel) * rel / p.mass_kg
        arm = p.arm_length_m
        jr = p.rotor_inertia_kg_m2
        tau = torch.stack(
            [
                arm * (f[..., 1] - f[..., 3]),
                arm * (f[..., 0] - f[..., 2]),
                (self._spin * (p.rotor_drag_coefficient_n_m_s2 * omega * omega + jr * wdot)).sum(
                    dim=-1
                ),
            ],
            dim=-1,
        )
        h_z = -jr * (self._spin * omega).sum(dim=-1)
        iw = self._inertia * w
        gyro = torch.stack([w[..., 1] * h_z, -w[..., 0] * h_z, torch.zeros_like(h_z)], dim=-1)
        wdot_body = (tau - torch.linalg.cross(w, iw, dim=-1) - gyro) / self._inertia
        wx, wy, wz = w[..., 0], w[..., 1], w[..., 2]
        qdot = 0.5 * torch.stack(
            [
                -qx * wx - qy * wy - qz * wz,
                qw * wx + qy * wz - qz * wy,
                qw * wy - qx * wz + qz * wx,
                qw * wz + qx * wy - qy * wx,
            ],
            dim=-1,
        )
        resting = (x[..., _P.start + 2] >= p.ground_down_m) & (acc[..., 2] >= 0.0)
        acc = torch.where(resting[..., None], -GROUND_DAMPING_1_S * vel, acc)
        wdot_body = torch.where(resting[..., None], -GROUND_DAMPING_1_S * w, wdot_body)
        return torch.cat([vel, acc, qdot, wdot_body, wdot], dim=-1)

    def project(self, x: torch.Tensor) -> torch.Tensor:
        """Ground, quaternion norm and rotor-speed limits, out of place."""
        p = self.params
        pos, vel = x[..., _P], x[..., _V]
        q, w, omega = x[..., _Q], x[..., _R], x[..., _W]
        d = pos[..., 2:3]
        below = d > p.ground_down_m
        d = torch.where(below, torch.full_like(d, p.ground_down_m), d)
        vd = vel[..., 2:3]
        vd = torch.where(below & (vd > 0), torch.zeros_like(vd), vd)
        q = q / torch.linalg.vector_norm(q, dim=-1, keepdim=True)
        omega = torch.clamp(omega, 0.0, p.max_motor_speed_rad_s)
        return torch.cat([pos[..., :2], d, vel[..., :2], vd, q, w, omega], dim=-1)

    def rk4_step(self, x: torch.Tensor, u: torch.Tensor, dt_s: float,
                 wind_ned_mps: torch.Tensor | None = None) -> torch.Tensor:
        """One RK4 step with ``u`` and wind held, then ``project`` (as ``integrate.rk4_step``)."""
        x = self._tensor(x)
        f = self.derivative
        k1 = f(x, u, wind_ned_mps)
        k2 = f(x + dt_s / 2 * k1, u, wind_ned_mps)
        k3 = f(x + dt_s / 2 * k2, u, wind_ned_mps)
        k4 = f(x + dt_s * k3, u, wind_ned_mps)
        return self.project(x + dt_s / 6 * (k1 + 2 * k2 + 2 * k3 + k4))
