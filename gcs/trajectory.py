"""Reference trajectories along a mission's straight legs (``gcs.mission.Leg``).

Each leg is flown with a trapezoidal speed profile: accelerate at ``accel_mps2`` to the leg's
``speed_mps``, cruise, and decelerate to stop on the waypoint.  The reference gives the position
and velocity the controller tracks (a moving set-point with velocity feed-forward), so the
vehicle stays on the planned straight line the metrics measure against.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gcs.mission import Leg


@dataclass(frozen=True)
class LegProfile:
    """A trapezoidal speed profile over one leg."""

    leg: Leg
    accel_mps2: float

    @property
    def direction(self) -> np.ndarray:
        d = np.asarray(self.leg.end_ned_m, float) - np.asarray(self.leg.start_ned_m, float)
        n = np.linalg.norm(d)
        return d / n if n > 0 else np.zeros(3)

    def _shape(self) -> tuple[float, float, float]:
        """(peak speed, ramp time, cruise time); a triangle if the leg is too short to cruise."""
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

    def reference(self, tau_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity (NED) ``tau_s`` seconds after the leg starts."""
        v, t_ramp, t_cruise = self._shape()
        a = self.accel_mps2
        tau = min(max(tau_s, 0.0), 2 * t_ramp + t_cruise)
        if tau < t_ramp:
            s, sd = 0.5 * a * tau * tau, a * tau
        elif tau < t_ramp + t_cruise:
            s, sd = 0.5 * v * t_ramp + v * (tau - t_ramp), v
        else:
            r = 2 * t_ramp + t_cruise - tau
            s, sd = self.leg.length_m - 0.5 * a * r * r, a * r
        s = min(s, self.leg.length_m)
        start = np.asarray(self.leg.start_ned_m, float)
        return start + self.direction * s, self.direction * sd


def vertical_leg(start_ned_m, end_ned_m, speed_mps: float) -> Leg:
    """A climb or descent between two points as a plan leg."""
    return Leg(np.asarray(start_ned_m, float), np.asarray(end_ned_m, float), float(speed_mps))
