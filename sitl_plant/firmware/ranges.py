"""Where the vehicle model stays well-defined: the checks a set of ``VehicleParams`` must pass
before the running simulation takes it (PARAM_SET of a ``VEH_*`` parameter).

Each parameter has its own range (``sitl_plant.firmware_params.VEHICLE_PARAM_FIELDS``); these
are the constraints that involve several parameters, derived from the model
(``sitl_plant.kernels._full_rhs``; docs/VEHICLE.md "Parameter ranges"):

* **Motor stiffness.**  The motor ODE ``dOmega/dt = g (V - k_e Omega - a Omega^2)`` with
  ``g = k_q / (R J)`` and ``a = R D / k_q`` has the local eigenvalue
  ``lambda = -g (k_e + 2 a Omega)``, largest at ``Omega_max``.  Classic RK4 is stable on the real
  axis for ``h |lambda| < 2.785``; the physics step ``h`` must keep ``h |lambda| <= 2``
  (margin 28 %).  The seed's vehicle has ``h |lambda| = 0.0097``.
* **Thrust authority.**  The largest thrust of the four rotors, ``4 F(V_max)``, at most
  ``MAX_THRUST_TO_WEIGHT`` (100; the seed's vehicle 7.4, at a tenth of its mass 74) times the
  weight: beyond it one rotor's thrust step moves the vehicle by more than the on-board loop
  can correct in a tick.
* **Angular acceleration per on-board tick.**  The largest roll / pitch acceleration
  ``l F(V_max) / I`` and yaw acceleration ``4 (D Omega_max^2 + J g V_max) / I_zz`` may change
  the body rate by at most ``MAX_RATE_STEP_RAD_S`` (2 pi rad/s, one turn per second) in one
  on-board tick: faster than that, the 250 Hz loop cannot see the rate it must correct before
  it has changed by a turn per second.  The seed's vehicle: 1.3 rad/s per tick.
* **A rigid body.**  Principal inertias obey the triangle inequalities (``I_xx + I_yy >= I_zz``
  and the permutations).
"""

from __future__ import annotations

import math

from core.vehicle import VehicleParams

#: RK4's real-axis stability bound is 2.785; keep a margin
MAX_MOTOR_STIFFNESS = 2.0
MAX_THRUST_TO_WEIGHT = 100.0
MAX_RATE_STEP_RAD_S = 2.0 * math.pi


def max_rotor_thrust_n(p: VehicleParams) -> float:
    """Static thrust of one rotor at ``max_motor_voltage_v`` (the seed's law or k_F Omega^2)."""
    omega = min(float(p.steady_speed_rad_s(p.max_motor_voltage_v)), p.max_motor_speed_rad_s)
    if p.thrust_law == "kf-omega2":
        return p.kf_n_s2 * omega * omega
    return p.thrust_per_volt2_n * float(p.steady_voltage_v(omega)) ** 2


def motor_stiffness(p: VehicleParams, physics_dt_s: float) -> float:
    """``h |lambda|`` of the motor ODE at the largest rotor speed (see the module docstring)."""
    lam = p.motor_gain * (p.motor_speed_constant_v_s_per_rad
                          + 2.0 * p.motor_quad_v_s2 * p.max_motor_speed_rad_s)
    return physics_dt_s * lam


def field_problem(p: VehicleParams) -> str | None:
    """The first ``VehicleParams`` field outside its parameter's range
    (``VEHICLE_PARAM_FIELDS``), or None."""
    from sitl_plant.firmware_params import VEHICLE_PARAM_FIELDS

    for name, (fld, lo, hi) in VEHICLE_PARAM_FIELDS.items():
        v = getattr(p, fld)
        if not (math.isfinite(v) and lo * (1 - 1e-9) <= v <= hi * (1 + 1e-9)):
            return f"{fld} = {v:g} outside {lo:g}..{hi:g} ({name})"
    return None


def vehicle_problem(p: VehicleParams, physics_dt_s: float, tick_s: float) -> str | None:
    """Why ``p`` leaves the model's well-defined region, or None when it is inside."""
    try:
        stiff = motor_stiffness(p, physics_dt_s)
        if not stiff <= MAX_MOTOR_STIFFNESS:
            return (f"motor time constant too short for the {physics_dt_s * 1e3:g} ms physics "
                    f"step (h*lambda {stiff:.3g} > {MAX_MOTOR_STIFFNESS:g})")
        f_max = max_rotor_thrust_n(p)
        ttw = 4.0 * f_max / p.weight_n
        if not ttw <= MAX_THRUST_TO_WEIGHT:
            return f"thrust/weight {ttw:.3g} > {MAX_THRUST_TO_WEIGHT:g}"
        ixx, iyy, izz = p.inertia_xx_kg_m2, p.inertia_yy_kg_m2, p.inertia_zz_kg_m2
        if not (ixx + iyy >= izz and iyy + izz >= ixx and izz + ixx >= iyy):
            return "inertias violate the triangle inequality (not a rigid body)"
        alpha_xy = p.arm_length_m * f_max / min(ixx, iyy)
        w = p.max_motor_speed_rad_s
        alpha_z = 4.0 * (p.rotor_drag_coefficient_n_m_s2 * w * w
                         + p.rotor_inertia_kg_m2 * p.motor_gain * p.max_motor_voltage_v) / izz
        step = max(alpha_xy, alpha_z) * tick_s
        if not step <= MAX_RATE_STEP_RAD_S:
            return (f"angular acceleration {max(alpha_xy, alpha_z):.3g} rad/s^2 changes the rate "
                    f"by {step:.3g} rad/s per on-board tick (> {MAX_RATE_STEP_RAD_S:.3g})")
    except (ArithmeticError, ValueError):
        return "the model's derived constants are not defined"
    return None
