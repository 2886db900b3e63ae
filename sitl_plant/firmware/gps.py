"""GPS-shaped telemetry: a simulated GPS receiver and the messages the standard clients expect
of a GPS vehicle (GPS_RAW_INT, GPS2_RAW, VFR_HUD, SYSTEM_TIME, ALTITUDE, ESTIMATOR_STATUS /
EKF_STATUS_REPORT).

``GpsReceiver`` samples the truth at ``rate_hz`` with a first-order Gauss-Markov position error
(``sigma_h_m`` per horizontal axis, ``sigma_v_m`` vertically, correlation ``tc_s``) and white
velocity noise, from its own Generator; with ``noise=False`` it reports the truth.  It reports a
3D fix with ``satellites`` satellites (MAVSDK wants >= 8 and fix >= 3 for a good global
position; dronekit wants fix > 1).  The position is relative to the configured home (lat, lon,
alt AMSL): the NED origin.

``GpsTelemetry.emit_stream(name, t)`` builds those messages (True if it knows the name); the
telemetry server hands it every stream it does not build itself.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sitl_plant.firmware.geo import Home
from sitl_plant.firmware.link import Emit
from sitl_plant.firmware.missions import clamp_int
from sitl_plant.model import Truth

GPS_FIX_TYPE_3D = 3
#: estimator flags (ESTIMATOR_STATUS_FLAGS / EKF_STATUS_FLAGS share the bits): attitude,
#: horizontal / vertical velocity, relative and absolute horizontal position, absolute vertical
#: position, predicted relative and absolute horizontal position
ESTIMATOR_HEALTHY_FLAGS = 1 | 2 | 4 | 8 | 16 | 32 | 256 | 512
#: flags with no position: attitude and velocity only (constant-position mode)
ESTIMATOR_NO_POSITION_FLAGS = 1 | 2 | 4 | 128
_I32 = (-2**31, 2**31 - 1)


@dataclass(frozen=True)
class GpsConfig:
    rate_hz: float = 5.0
    sigma_h_m: float = 0.3
    sigma_v_m: float = 0.6
    tc_s: float = 30.0
    velocity_noise_mps: float = 0.05
    satellites: int = 12
    hdop: float = 0.8
    vdop: float = 1.2


@dataclass(frozen=True)
class GpsReading:
    t_s: float
    position_ned_m: np.ndarray
    velocity_ned_mps: np.ndarray
    fix_type: int
    satellites: int


class GpsReceiver:
    def __init__(self, config: GpsConfig, rng: np.random.Generator, noise: bool = True) -> None:
        self.config = config
        self._rng = rng
        self.noise = noise
        self._error = np.zeros(3)
        self._next_t = 0.0
        self._last_t: float | None = None
        self.reading: GpsReading | None = None

    def update(self, t_s: float, truth: Truth) -> GpsReading | None:
        if t_s + 1e-9 < self._next_t:
            return None
        c = self.config
        self._next_t = max(self._next_t + 1.0 / c.rate_hz, t_s)
        vel = np.array(truth.velocity_ned_mps, dtype=float)
        if self.noise:
            dt = 0.0 if self._last_t is None else t_s - self._last_t
            a = math.exp(-dt / c.tc_s)
            sig = np.array([c.sigma_h_m, c.sigma_h_m, c.sigma_v_m])
            if self._last_t is None:
                self._error = sig * self._rng.standard_normal(3)
            else:
                self._error = a * self._error + sig * math.sqrt(1 - a * a) * \
                    self._rng.standard_normal(3)
            vel = vel + c.velocity_noise_mps * self._rng.standard_normal(3)
        self._last_t = t_s
        pos = np.array(truth.position_ned_m, dtype=float) + self._error
        self.reading = GpsReading(t_s, pos, vel, GPS_FIX_TYPE_3D, c.satellites)
        return self.reading


class GpsTelemetry:
    """The GPS-shaped messages, read from the receivers, the truth-derived state and the clock.

    ``estimator_health()`` returns (flags, horizontal and vertical position accuracy m)."""

    def __init__(self, emit: Emit, home: Home, gps: GpsReceiver, gps2: GpsReceiver,
                 truth: Callable[[], Truth], position_ned_m: Callable[[], np.ndarray],
                 velocity_ned_mps: Callable[[], np.ndarray], heading_rad: Callable[[], float],
                 throttle_pct: Callable[[], float], unix_time_s: Callable[[], float],
                 estimator_health: Callable[[], tuple[int, float, float]],
                 ground_down_m: Callable[[], float]) -> None:
        self._emit = emit
        self.home = home
        self.gps = gps
        self.gps2 = gps2
        self._truth = truth
        self._position = position_ned_m
        self._velocity = velocity_ned_mps
        self._heading = heading_rad
        self._throttle = throttle_pct
        self._unix_time_s = unix_time_s
        self._estimator_health = estimator_health
        self._ground_down_m = ground_down_m

    def sample(self, t_s: float, truth: Truth) -> None:
        self.gps.update(t_s, truth)
        self.gps2.update(t_s, truth)

    def _gps_fields(self, r: GpsReading) -> dict:
        n, e, d = r.position_ned_m.tolist()
        lat, lon = self.home.ne_to_latlon(n, e)
        vn, ve, vd = r.velocity_ned_mps.tolist()
        vel = math.hypot(vn, ve)
        cog = math.degrees(math.atan2(ve, vn)) % 360.0 if vel > 0.2 else 0.0
        c = self.gps.config
        return dict(time_usec=int(round(r.t_s * 1e6)), fix_type=r.fix_type,
                    lat=clamp_int(lat * 1e7, *_I32), lon=clamp_int(lon * 1e7, *_I32),
                    alt=clamp_int((self.home.alt_m - d) * 1000, *_I32),
                    eph=clamp_int(c.hdop * 100, 0, 65535), epv=clamp_int(c.vdop * 100, 0, 65535),
                    vel=clamp_int(vel * 100, 0, 65534), cog=clamp_int(cog * 100, 0, 35999),
                    satellites_visible=r.satellites)

    def emit_stream(self, msg: str, t: float) -> bool:
        if msg == "GPS_RAW_INT":
            if self.gps.reading is None:
                return True
            f = self._gps_fields(self.gps.reading)
            f["alt_ellipsoid"] = f["alt"]
            self._emit(msg, **f, h_acc=clamp_int(self.gps.config.sigma_h_m * 1000, 0, 2**31),
                       v_acc=clamp_int(self.gps.config.sigma_v_m * 1000, 0, 2**31),
                       vel_acc=clamp_int(self.gps.config.velocity_noise_mps * 1000, 0, 2**31),
                       hdg_acc=0, yaw=0)
        elif msg == "GPS2_RAW":
            if self.gps2.reading is None:
                return True
            self._emit(msg, **self._gps_fields(self.gps2.reading), dgps_numch=0, dgps_age=0)
        elif msg == "VFR_HUD":
            vn, ve, vd = self._velocity().tolist()
            d = float(self._position()[2])
            speed = math.hypot(vn, ve)
            self._emit(msg, airspeed=speed, groundspeed=speed,
                       heading=clamp_int(math.degrees(self._heading()) % 360.0, 0, 359),
                       throttle=clamp_int(self._throttle(), 0, 100),
                       alt=float(self.home.alt_m - d), climb=float(-vd))
        elif msg == "SYSTEM_TIME":
            self._emit(msg, time_unix_usec=int(self._unix_time_s() * 1e6),
                       time_boot_ms=int(t * 1000) & 0xFFFFFFFF)
        elif msg == "ALTITUDE":
            d = float(self._position()[2])
            rel = -d
            self._emit(msg, time_usec=int(t * 1e6), altitude_monotonic=float(self.home.alt_m + rel),
                       altitude_amsl=float(self.home.alt_m + rel), altitude_local=float(rel),
                       altitude_relative=float(rel), altitude_terrain=-1000.0,  # unknown
                       bottom_clearance=float(self._ground_down_m() - d))
        elif msg == "ESTIMATOR_STATUS":
            flags, acc_h, acc_v = self._estimator_health()
            self._emit(msg, time_usec=int(t * 1e6), flags=flags, vel_ratio=0.1,
                       pos_horiz_ratio=0.1, pos_vert_ratio=0.1, mag_ratio=0.1, hagl_ratio=0.0,
                       tas_ratio=0.0, pos_horiz_accuracy=acc_h, pos_vert_accuracy=acc_v)
        elif msg == "EKF_STATUS_REPORT":
            flags, acc_h, acc_v = self._estimator_health()
            self._emit(msg, flags=flags, velocity_variance=0.1, pos_horiz_variance=0.1,
                       pos_vert_variance=0.1, compass_variance=0.1, terrain_alt_variance=0.0,
                       airspeed_variance=0.0)
        else:
            return False
        return True
