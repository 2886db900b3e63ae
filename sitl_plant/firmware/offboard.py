"""Offboard setpoints: SET_ACTUATOR_CONTROL_TARGET / SET_ATTITUDE_TARGET /
SET_POSITION_TARGET_LOCAL_NED -> checked, clipped targets for the on-board loop.

A setpoint is stored in any mode and flown in OFFBOARD (``sitl_plant.firmware.commander``).  An
invalid one (non-finite field, bad frame, mask or group) is counted in ``invalid_setpoint`` and
dropped; one out of range is clipped and counted in ``clamped_setpoint``; attitude and position
setpoints need an on-board controller (``rejected_no_controller`` otherwise).  Every accepted
setpoint is reported to ``on_accept(target, t_s)``.  Attitude, rate, speed and thrust are
clipped to the vehicle's limits (``limits()``: ``sitl_plant.firmware.limits.SetpointLimits``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from core.setpoints import AttitudeTarget, MotorTarget, PositionTarget, Target
from links import mavlink as mv
from sitl_plant.firmware.commands import finite
from sitl_plant.firmware.limits import SetpointLimits, clip_rates, clip_tilt, clip_velocity
from sitl_plant.model import Truth

#: positions beyond +-10 km and speeds beyond 100 m/s are clipped
POSITION_LIMIT_M = 1e4
SPEED_LIMIT_MPS = 100.0


def _clip01(c: float) -> float:
    """``numpy.clip(c, 0.0, 1.0)`` of a finite float, bit for bit (a -0.0 stays -0.0;
    tests/test_firmware_services.py compares them)."""
    return min(max(c, 0.0), 1.0)


class Offboard:
    def __init__(self, counters: dict[str, int], now_s: Callable[[], float],
                 truth: Callable[[], Truth], max_motor_voltage_v: Callable[[], float],
                 has_controller: Callable[[], bool],
                 on_accept: Callable[[Target, float], None],
                 limits: Callable[[], SetpointLimits] = SetpointLimits) -> None:
        self.counters = counters
        self._limits = limits
        self._now_s = now_s
        self._truth = truth
        self._vmax = max_motor_voltage_v
        self._has_controller = has_controller
        self.on_accept = on_accept
        #: the latest accepted setpoint and when it arrived (on-board time)
        self.setpoint: Target | None = None
        self.setpoint_t = -math.inf

    def fresh(self, t_s: float, timeout_s: float) -> bool:
        """A setpoint arrived within ``timeout_s`` of ``t_s``."""
        return not t_s - self.setpoint_t > timeout_s

    def accept(self, target: Target) -> None:
        t = self._now_s()
        self.setpoint = target
        self.setpoint_t = t
        self.on_accept(target, t)

    # ---- handlers ----------------------------------------------------------------------------
    def on_set_actuator_control_target(self, m) -> None:
        controls = [float(c) for c in m.controls[:4]]
        if m.group_mlx != 0 or not finite(*controls):
            self.counters["invalid_setpoint"] += 1
            return
        norm = [_clip01(c) for c in controls]
        if norm != controls:
            self.counters["clamped_setpoint"] += 1
        self.accept(MotorTarget(np.array(norm) * self._vmax()))

    def on_set_attitude_target(self, m) -> None:
        if not self._has_controller():
            self.counters["rejected_no_controller"] += 1
            return
        mask = int(m.type_mask)
        q = np.array([float(v) for v in m.q])
        rates = np.array([m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate], dtype=float)
        thrust = float(m.thrust)
        ignore_rates = (mask & 0b111) == 0b111
        ignore_att = bool(mask & 128)
        ignore_thrust = bool(mask & 64)
        if ignore_thrust:
            prev = self.setpoint
            if not isinstance(prev, AttitudeTarget):
                self.counters["invalid_setpoint"] += 1
                return
            thrust = prev.thrust_norm
        if not math.isfinite(thrust) or (not ignore_att and not np.all(np.isfinite(q))) or (
                not ignore_rates and not np.all(np.isfinite(rates[[(mask >> i) & 1 == 0
                                                                    for i in range(3)]]))):
            self.counters["invalid_setpoint"] += 1
            return
        if ignore_att:
            q = np.array(self._truth().quaternion, dtype=float)
        else:
            norm = float(np.linalg.norm(q))
            if not 0.5 < norm < 1.5:
                self.counters["invalid_setpoint"] += 1
                return
            q = q / norm
        lim = self._limits()
        # the tilt limit; in rate-only mode (attitude ignored) a vehicle already beyond it gets
        # its current attitude pulled back to it and no roll / pitch rate feed-forward
        q, tilted = clip_tilt(q, lim.tilt_rad)
        if tilted:
            self.counters["clamped_setpoint"] += 1
            if ignore_att:
                rates = np.array([0.0, 0.0, rates[2]])
        if not 0.0 <= thrust <= lim.thrust_max:
            self.counters["clamped_setpoint"] += 1
            thrust = min(max(thrust, 0.0), lim.thrust_max)
        body_rates = None
        if not ignore_rates:
            body_rates = np.where([(mask >> i) & 1 == 0 for i in range(3)], rates, 0.0)
            body_rates = np.nan_to_num(body_rates)
            body_rates, clipped = clip_rates(body_rates, lim)
            if clipped:
                self.counters["clamped_setpoint"] += 1
        self.accept(AttitudeTarget(q, body_rates, thrust))

    def on_set_position_target_local_ned(self, m) -> None:
        if not self._has_controller():
            self.counters["rejected_no_controller"] += 1
            return
        mask = int(m.type_mask)
        frame = int(m.coordinate_frame)
        pos = np.array([m.x, m.y, m.z], dtype=float)
        vel = np.array([m.vx, m.vy, m.vz], dtype=float)
        use_pos = (mask & 0b111) == 0
        vel_used = np.array([(mask >> (3 + i)) & 1 == 0 for i in range(3)])
        yaw_used = not mask & 1024
        if frame not in (mv.MAV_FRAME_LOCAL_NED, mv.MAV_FRAME_BODY_NED) or (
                frame == mv.MAV_FRAME_BODY_NED and use_pos) or (
                not use_pos and not vel_used.any()):
            self.counters["invalid_setpoint"] += 1
            return
        if (use_pos and not np.all(np.isfinite(pos))) or not np.all(np.isfinite(vel[vel_used])) or (
                yaw_used and not math.isfinite(m.yaw)):
            self.counters["invalid_setpoint"] += 1
            return
        vel = np.where(vel_used, vel, 0.0)
        tr = self._truth()
        yaw = float(m.yaw) if yaw_used else float(tr.euler_rad[2])
        if frame == mv.MAV_FRAME_BODY_NED:
            psi = float(tr.euler_rad[2])
            c, s = math.cos(psi), math.sin(psi)
            vel = np.array([c * vel[0] - s * vel[1], s * vel[0] + c * vel[1], vel[2]])
        limit = POSITION_LIMIT_M
        if use_pos and np.any(np.abs(pos) > limit) or np.any(np.abs(vel) > SPEED_LIMIT_MPS):
            self.counters["clamped_setpoint"] += 1
            pos = np.clip(pos, -limit, limit)
            vel = np.clip(vel, -SPEED_LIMIT_MPS, SPEED_LIMIT_MPS)
        vel, clipped = clip_velocity(vel, self._limits())
        if clipped:
            self.counters["clamped_setpoint"] += 1
        self.accept(PositionTarget(pos if use_pos else None, vel, yaw))

    HANDLERS = {
        "SET_ACTUATOR_CONTROL_TARGET": "on_set_actuator_control_target",
        "SET_ATTITUDE_TARGET": "on_set_attitude_target",
        "SET_POSITION_TARGET_LOCAL_NED": "on_set_position_target_local_ned",
    }
