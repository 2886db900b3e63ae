"""Flight metrics: pure functions over a :class:`FlightLog` and the :class:`Mission` flown.

A :class:`FlightLog` has one row per 50 Hz ground-loop tick, all from the plant's truth (NED
metres, m/s, radians):

=========================  ======  ============================================================
field                      shape   meaning
=========================  ======  ============================================================
``t_s``                    (N,)    loop time, seconds, increasing
``truth_position_ned_m``   (N,3)   true position
``truth_velocity_ned_mps`` (N,3)   true ground velocity
``truth_euler_rad``        (N,3)   true roll, pitch, yaw (ZYX, NED → FRD)
``phase``                  (N,)    :class:`Phase` values (ints)
``leg_index``              (N,)    index of the active leg (−1 before the first leg)
``first_leg_start_s``      scalar  time the first leg began (NaN if it never did)
``ground_impact_speed_mps`` scalar max downward speed at ground contact (truth, any rate)
``wind_ned_mps``           (N,3)   air velocity at the vehicle, optional (plots)
``motor_speed_rad_s``      (N,4)   rotor speeds 1 front, 2 left, 3 rear, 4 right, optional
``reference_position_ned_m`` (N,3) the station's reference point (its timed trajectory along
                                   the legs), optional (``along_track_rms_m``)
``columns``                dict    every recorded column by name, and each vector group of
                                   ``gcs.records.rundir.VECTOR_GROUPS`` as an (N, k) array
=========================  ======  ============================================================

Definitions (``docs/MISSIONS.md`` repeats them):

* *arrival*: the first sample at or after ``first_leg_start_s`` within ``tolerance_m`` (3-D) of
  the last waypoint (on the last leg, when there are several); ``arrival_time_s`` counts from
  ``first_leg_start_s`` (None if never).
* ``completed``: some run of consecutive samples within tolerance of the last waypoint lasts at
  least its ``hold_s`` (its *hold*).
* ``arrival_error_m``: 3-D distance to the last waypoint at the end of that hold; when not
  completed, at ``arrival + hold_s`` (or the log's end if sooner), or at the log's end if the
  vehicle never arrived.
* ``crashed``: ``ground_impact_speed_mps`` > 1 m/s, or tilt (angle of the body z axis from the
  vertical, ``acos(cos roll · cos pitch)``) ever above 90°.
* ``cross_track_rms_m`` / ``_max_m``: horizontal distance to the active planned leg (segment,
  chosen by ``leg_index``), from ``first_leg_start_s`` to arrival (to the log's end if never).
* ``altitude_rms_m`` / ``_max_dev_m``: vertical deviation from the planned leg's altitude at the
  sample's along-track position, over the same span.
* ``speed_rms_error_mps``: 3-D ground speed minus the leg's ``speed_mps``, over each leg's
  cruise: samples in phase LEG of that leg from 2 s after it starts until 5 m (along track)
  before its end.  ``cruise_speed_mean_mps`` is the mean speed over the same samples.
* ``along_track_rms_m``: the along-track component (the leg's direction) of the true position
  minus the station's reference point, over the same cruise samples: how far ahead of or
  behind its timed trajectory the vehicle flies, the error a head- or tailwind gust makes
  (None without a reference).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from core.modes import Phase
from gcs.ground.mission import Leg, Mission

CRASH_IMPACT_SPEED_MPS = 1.0
CRASH_TILT_DEG = 90.0
CRUISE_SKIP_START_S = 2.0
CRUISE_SKIP_END_M = 5.0


def phases_from(values) -> np.ndarray:
    """An int array of Phase values from names, ints or Phase members."""
    return np.array([int(Phase.parse(v)) for v in values], dtype=np.int64)


@dataclass(frozen=True, eq=False)
class FlightLog:
    """One flight's truth, one row per ground-loop tick (see the module docstring)."""

    t_s: np.ndarray
    truth_position_ned_m: np.ndarray
    truth_velocity_ned_mps: np.ndarray
    truth_euler_rad: np.ndarray
    phase: np.ndarray
    leg_index: np.ndarray
    first_leg_start_s: float
    ground_impact_speed_mps: float
    wind_ned_mps: np.ndarray | None = None
    motor_speed_rad_s: np.ndarray | None = None
    columns: Mapping[str, np.ndarray] = field(default_factory=dict)
    reference_position_ned_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name in ("truth_position_ned_m", "truth_velocity_ned_mps", "truth_euler_rad",
                     "wind_ned_mps", "reference_position_ned_m"):
            a = getattr(self, name)
            if a is not None and np.shape(a) != (n, 3):
                raise ValueError(f"FlightLog.{name}: shape {np.shape(a)}, expected ({n}, 3)")
        if self.motor_speed_rad_s is not None and np.shape(self.motor_speed_rad_s) != (n, 4):
            raise ValueError(f"FlightLog.motor_speed_rad_s: shape "
                             f"{np.shape(self.motor_speed_rad_s)}, expected ({n}, 4)")
        for name in ("phase", "leg_index"):
            if np.shape(getattr(self, name)) != (n,):
                raise ValueError(f"FlightLog.{name}: shape {np.shape(getattr(self, name))}, "
                                 f"expected ({n},)")

    def __len__(self) -> int:
        return len(self.t_s)


@dataclass(frozen=True)
class FlightMetrics:
    """The metrics of one flight (see the module docstring for exact definitions)."""

    completed: bool
    crashed: bool
    arrival_error_m: float | None
    arrival_time_s: float | None
    cross_track_rms_m: float | None
    cross_track_max_m: float | None
    altitude_rms_m: float | None
    altitude_max_dev_m: float | None
    speed_rms_error_mps: float | None
    cruise_speed_mean_mps: float | None
    along_track_rms_m: float | None
    max_tilt_deg: float
    ground_impact_speed_mps: float
    flight_time_s: float

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping) -> FlightMetrics:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


# ---- geometry -------------------------------------------------------------------------

def tilt_rad(euler_rad: np.ndarray) -> np.ndarray:
    """Angle between body z and the vertical for ZYX Euler angles: acos(cos φ cos θ)."""
    e = np.asarray(euler_rad, float)
    return np.arccos(np.clip(np.cos(e[..., 0]) * np.cos(e[..., 1]), -1.0, 1.0))


def _leg_frame(leg: Leg, pos: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(horizontal distance to the segment, planned down at the projection, along-track to go).

    The projection is horizontal (north, east); a vertical leg projects to its start.
    """
    a, b = np.asarray(leg.start_ned_m, float), np.asarray(leg.end_ned_m, float)
    d_h = b[:2] - a[:2]
    L2 = float(d_h @ d_h)
    rel = pos[:, :2] - a[:2]
    s = np.clip(rel @ d_h / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(pos))
    closest = a[:2] + s[:, None] * d_h
    cross = np.linalg.norm(pos[:, :2] - closest, axis=1)
    planned_down = a[2] + s * (b[2] - a[2])
    L = math.sqrt(L2)
    to_go = (1.0 - (rel @ d_h / L2 if L2 > 0 else np.ones(len(pos)))) * L
    return cross, planned_down, to_go


def _leg_direction(leg: Leg) -> np.ndarray:
    """Unit vector from the leg's start to its end (3-D; a vertical leg points up or down)."""
    d = np.asarray(leg.end_ned_m, float) - np.asarray(leg.start_ned_m, float)
    n = float(np.linalg.norm(d))
    return d / n if n > 0 else np.zeros(3)


def _rms(x: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else None


def _max_abs(x: np.ndarray) -> float | None:
    return float(np.max(np.abs(x))) if len(x) else None


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) indices of each run of True in ``mask``."""
    m = np.concatenate([[False], mask.astype(bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(s), int(e) - 1) for s, e in zip(edges[::2], edges[1::2], strict=True)]


def ground_contact_speed_mps(position_ned_m: np.ndarray, velocity_ned_mps: np.ndarray,
                             ground_down_m: float = 0.0, margin_m: float = 0.02) -> float:
    """Max downward speed at samples on or within ``margin_m`` of the ground (0 if none).

    The flight loop should pass the plant-rate figure in ``FlightLog.ground_impact_speed_mps``;
    this is the fallback from a 50 Hz log (a reader of ``timeseries.csv`` uses it).
    """
    pos = np.asarray(position_ned_m, float)
    vel = np.asarray(velocity_ned_mps, float)
    if len(pos) == 0:
        return 0.0
    near = pos[:, 2] >= ground_down_m - margin_m
    # a sample just before contact carries the impact speed at 50 Hz
    touching = near.copy()
    touching[:-1] |= near[1:] & ~near[:-1]
    down = vel[touching, 2]
    return float(max(0.0, down.max())) if len(down) else 0.0


# ---- the metrics ------------------------------------------------------------------------

def compute_metrics(log: FlightLog, mission: Mission) -> FlightMetrics:
    """Every metric of ``log`` against ``mission`` (definitions in the module docstring)."""
    t = np.asarray(log.t_s, float)
    pos = np.asarray(log.truth_position_ned_m, float)
    vel = np.asarray(log.truth_velocity_ned_mps, float)
    phase = np.asarray(log.phase)
    phase = phases_from(phase) if phase.dtype.kind in "USO" else phase.astype(np.int64)
    leg_idx = np.asarray(log.leg_index).astype(np.int64)
    legs = mission.legs()
    last = mission.last_waypoint
    goal = np.asarray(last.ned_m, float)
    eps_s = 1e-6

    tilt_deg = np.degrees(tilt_rad(log.truth_euler_rad)) if len(t) else np.zeros(0)
    max_tilt_deg = float(tilt_deg.max()) if len(t) else 0.0
    impact = float(log.ground_impact_speed_mps)
    crashed = bool(impact > CRASH_IMPACT_SPEED_MPS or max_tilt_deg > CRASH_TILT_DEG)
    flight_time_s = float(t[-1] - t[0]) if len(t) else 0.0

    t0 = float(log.first_leg_start_s)
    started = math.isfinite(t0) and len(t) > 0
    after = t >= t0 - eps_s if started else np.zeros(len(t), bool)
    dist = np.linalg.norm(pos - goal, axis=1) if len(t) else np.zeros(0)
    inside = (dist <= last.tolerance_m) & after
    if len(legs) > 1 and (leg_idx >= 0).any():
        inside &= leg_idx >= len(legs) - 1      # passing the last point on an earlier leg

    arrival_i = int(np.argmax(inside)) if inside.any() else None
    arrival_time_s = float(t[arrival_i] - t0) if arrival_i is not None else None

    completed = False
    hold_end_t: float | None = None
    for first, lst in _runs(inside):
        # a run's time inside extends to the next sample (or ends at the log's last sample)
        end_t = t[lst + 1] if lst + 1 < len(t) else t[lst]
        if end_t - t[first] >= last.hold_s - eps_s:
            completed = True
            hold_end_t = t[first] + last.hold_s
            break
    if hold_end_t is None and arrival_i is not None:
        hold_end_t = min(t[arrival_i] + last.hold_s, t[-1])
    if hold_end_t is None and len(t):
        hold_end_t = t[-1]
    if hold_end_t is not None:
        k = min(int(np.searchsorted(t, hold_end_t - eps_s)), len(t) - 1)
        arrival_error_m: float | None = float(dist[k])
    else:
        arrival_error_m = None

    # tracking span: first-leg start .. arrival (or the log's end)
    if started:
        stop_i = arrival_i if arrival_i is not None else len(t) - 1
        span = after & (np.arange(len(t)) <= stop_i)
    else:
        span = np.zeros(len(t), bool)
    cross = np.zeros(len(t))
    alt_dev = np.zeros(len(t))
    to_go = np.full(len(t), np.inf)
    valid = np.zeros(len(t), bool)
    for k, leg in enumerate(legs):
        sel = leg_idx == k
        if k == len(legs) - 1:
            sel |= leg_idx >= len(legs)   # holding past the last leg
        if k == 0:
            sel |= span & (leg_idx < 0)
        if not sel.any():
            continue
        c, d_plan, g = _leg_frame(leg, pos[sel])
        cross[sel], alt_dev[sel], to_go[sel] = c, pos[sel, 2] - d_plan, g
        valid |= sel
    span &= valid

    # cruise samples for the speed error
    speed = np.linalg.norm(vel, axis=1) if len(t) else np.zeros(0)
    cruise_err: list[np.ndarray] = []
    cruise_speed: list[np.ndarray] = []
    along_err: list[np.ndarray] = []
    ref = log.reference_position_ned_m
    for k, leg in enumerate(legs):
        on_leg = (leg_idx == k) & (phase == Phase.LEG)
        if not on_leg.any():
            continue
        t_start = t0 if (k == 0 and started) else float(t[np.argmax(on_leg)])
        sel = on_leg & (t >= t_start + CRUISE_SKIP_START_S - eps_s) & (to_go >= CRUISE_SKIP_END_M)
        cruise_err.append(speed[sel] - leg.speed_mps)
        cruise_speed.append(speed[sel])
        if ref is not None:
            direction = _leg_direction(leg)
            along_err.append((pos[sel] - np.asarray(ref, float)[sel]) @ direction)
    err = np.concatenate(cruise_err) if cruise_err else np.zeros(0)
    spd = np.concatenate(cruise_speed) if cruise_speed else np.zeros(0)

    return FlightMetrics(
        completed=completed,
        crashed=crashed,
        arrival_error_m=arrival_error_m,
        arrival_time_s=arrival_time_s,
        cross_track_rms_m=_rms(cross[span]),
        cross_track_max_m=_max_abs(cross[span]),
        altitude_rms_m=_rms(alt_dev[span]),
        altitude_max_dev_m=_max_abs(alt_dev[span]),
        speed_rms_error_mps=_rms(err),
        cruise_speed_mean_mps=float(spd.mean()) if len(spd) else None,
        along_track_rms_m=(_rms(np.concatenate(along_err)) if along_err else None),
        max_tilt_deg=max_tilt_deg,
        ground_impact_speed_mps=impact,
        flight_time_s=flight_time_s,
    )
