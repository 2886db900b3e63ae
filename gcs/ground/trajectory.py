"""Reference trajectories along a mission's straight legs (``gcs.ground.mission.Leg``).

Each leg is flown with a smooth speed profile: the speed ramps up to the leg's ``speed_mps``
over ``t_ramp = speed / accel_mps2`` with a sin² acceleration pulse (zero jerk at both ends,
peak acceleration 2 x ``accel_mps2``), cruises, and ramps down the same way to stop on the
waypoint.  A step in demanded acceleration would ask for a step in tilt, which a loop closed
across the radio link cannot follow; the smooth pulse keeps the demanded attitude reachable.
The reference gives the position, velocity and acceleration the controller tracks (a moving
set-point with feed-forward), so the vehicle stays on the planned straight line the metrics
measure against.  The distance covered by a ramp is ``speed * t_ramp / 2``, as for a
constant-acceleration ramp, so mission timing is unchanged by the shape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from gcs.ground.mission import Leg


def _ramp(t: float, t_ramp: float, v: float) -> tuple[float, float, float]:
    """Distance, speed and acceleration ``t`` into a sin² ramp from 0 to ``v``."""
    if t_ramp <= 0:
        return 0.0, v, 0.0
    a_peak = 2.0 * v / t_ramp
    w = 2.0 * math.pi / t_ramp
    acc = a_peak * math.sin(math.pi * t / t_ramp) ** 2
    vel = a_peak * (t / 2.0 - math.sin(w * t) / (2.0 * w))
    dist = a_peak * (t * t / 4.0 + (math.cos(w * t) - 1.0) / (2.0 * w * w))
    return dist, vel, acc


@dataclass(frozen=True)
class LegProfile:
    """A smooth speed profile over one leg."""

    leg: Leg
    accel_mps2: float

    @cached_property
    def direction(self) -> np.ndarray:
        d = np.asarray(self.leg.end_ned_m, float) - np.asarray(self.leg.start_ned_m, float)
        n = np.linalg.norm(d)
        return d / n if n > 0 else np.zeros(3)

    @cached_property
    def _start_ned_m(self) -> np.ndarray:
        return np.asarray(self.leg.start_ned_m, float)

    @cached_property
    def _length_m(self) -> float:
        return self.leg.length_m

    def _shape(self) -> tuple[float, float, float]:
        """(peak speed, ramp time, cruise time); no cruise if the leg is too short."""
        return self._shape_values

    @cached_property
    def _shape_values(self) -> tuple[float, float, float]:
        v, a, length = self.leg.speed_mps, self.accel_mps2, self.leg.length_m
        if v * v / a > length:
            v = math.sqrt(a * length)
        t_ramp = v / a
        t_cruise = max(0.0, (length - v * t_ramp) / v) if v > 0 else 0.0
        return v, t_ramp, t_cruise

    @property
    def duration_s(self) -> float:
        _, t_ramp, t_cruise = self._shape()
        return 2 * t_ramp + t_cruise

    def reference(self, tau_s: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration (NED) ``tau_s`` seconds after the leg starts."""
        v, t_ramp, t_cruise = self._shape()
        end = 2 * t_ramp + t_cruise
        tau = min(max(tau_s, 0.0), end)
        length = self._length_m
        if tau < t_ramp:
            s, sd, sdd = _ramp(tau, t_ramp, v)
        elif tau < t_ramp + t_cruise:
            s, sd, sdd = 0.5 * v * t_ramp + v * (tau - t_ramp), v, 0.0
        else:
            ds, dv, da = _ramp(end - tau, t_ramp, v)
            s, sd, sdd = length - ds, dv, -da
        s = min(max(s, 0.0), length)
        d = self.direction
        return self._start_ned_m + d * s, d * sd, d * sdd


def vertical_leg(start_ned_m, end_ned_m, speed_mps: float) -> Leg:
    """A climb or descent between two points as a plan leg."""
    return Leg(np.asarray(start_ned_m, float), np.asarray(end_ned_m, float), float(speed_mps))
