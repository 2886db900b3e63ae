"""Flat-earth conversions between NED metres from home and latitude / longitude (degrees)."""

from __future__ import annotations

import math
from dataclasses import dataclass

EARTH_RADIUS_M = 6378137.0


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float

    def latlon_to_ne(self, lat_deg: float, lon_deg: float) -> tuple[float, float]:
        n = math.radians(lat_deg - self.lat_deg) * EARTH_RADIUS_M
        e = math.radians(lon_deg - self.lon_deg) * EARTH_RADIUS_M * math.cos(
            math.radians(self.lat_deg))
        return n, e

    def ne_to_latlon(self, n: float, e: float) -> tuple[float, float]:
        lat = self.lat_deg + math.degrees(n / EARTH_RADIUS_M)
        lon = self.lon_deg + math.degrees(
            e / (EARTH_RADIUS_M * math.cos(math.radians(self.lat_deg))))
        return lat, lon
