"""The state guard: after every on-board tick's physics, the state must be finite and inside the
model's envelope; otherwise the vehicle faults (motors cut, disarmed, reset to rest).

The envelope (``Envelope``) is where the model's formulas stay defined and the integrator
accurate: the ISA pressure formula of HIGHRES_IMU needs an altitude below 44 km; at the physics
step of 1 ms a body rate of 500 rad/s turns the body 0.5 rad per step (RK4 still resolves it);
a quaternion far from unit norm means the attitude was lost.  ``check`` returns why a state is
out (or None); it reads the named slices of the model's layout, so it serves both models.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from links import mavlink as mv

FAULT_TEXT = "State fault: motors cut, reset to rest"
#: SYS_STATUS bits reported unhealthy after a fault (until the next arming)
FAULT_SENSORS = (mv.MAV_SYS_STATUS_SENSOR_3D_GYRO | mv.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                 | mv.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS)


@dataclass(frozen=True)
class Envelope:
    position_m: float = 1e5
    speed_mps: float = 1000.0
    rate_rad_s: float = 500.0
    #: rotor speeds up to this multiple of max_motor_speed_rad_s
    rotor_speed_factor: float = 2.0
    quaternion_norm: tuple[float, float] = (0.5, 1.5)


def check(x: np.ndarray, slices: dict[str, slice], max_motor_speed_rad_s: float,
          envelope: Envelope = Envelope()) -> str | None:
    """Why the state ``x`` is out of the envelope (non-finite first), or None."""
    if not np.all(np.isfinite(x)):
        return "non-finite state"
    e = envelope
    if "position_ned_m" in slices and np.max(np.abs(x[slices["position_ned_m"]])) > e.position_m:
        return "position outside the envelope"
    if "velocity_ned_mps" in slices and np.max(
            np.abs(x[slices["velocity_ned_mps"]])) > e.speed_mps:
        return "speed outside the envelope"
    if "rates_frd_rad_s" in slices and np.max(
            np.abs(x[slices["rates_frd_rad_s"]])) > e.rate_rad_s:
        return "body rate outside the envelope"
    if "quaternion" in slices:
        n = math.sqrt(float(np.dot(x[slices["quaternion"]], x[slices["quaternion"]])))
        if not e.quaternion_norm[0] <= n <= e.quaternion_norm[1]:
            return "attitude lost (quaternion norm)"
    if "motor_speed_rad_s" in slices and np.max(np.abs(
            x[slices["motor_speed_rad_s"]])) > e.rotor_speed_factor * max_motor_speed_rad_s:
        return "rotor speed outside the envelope"
    return None


def resting_position(last_good_ned_m: np.ndarray | None, ground_down_m: float,
                     envelope: Envelope = Envelope()) -> tuple[float, float, float]:
    """Where a faulted vehicle is put down: the last good north / east (inside the envelope,
    else home), on the ground."""
    if last_good_ned_m is None or not np.all(np.isfinite(last_good_ned_m[:2])) or np.max(
            np.abs(last_good_ned_m[:2])) > envelope.position_m:
        return 0.0, 0.0, float(ground_down_m)
    return float(last_good_ned_m[0]), float(last_good_ned_m[1]), float(ground_down_m)
