"""Mission item checks: every uploaded item must be finite, of a known frame and command, and
inside the operating volume, a cylinder around home of radius ``GF_MAX_HOR_DIST`` (default
1000 m) from the ground (home's altitude) up to ``GF_MAX_VER_DIST`` (default 500 m) above home.

``item_problem`` returns the MISSION_ACK result (``MAV_MISSION_*``) and a short reason, or None
for a good item.  The mission server answers a bad item with that MISSION_ACK and drops the
upload; the mission flown before stays intact.
"""

from __future__ import annotations

import math

from links import mavlink as mv
from sitl_plant.firmware.geo import Home

#: commands a mission may hold (the ones the vehicle flies)
MISSION_COMMANDS = frozenset({mv.MAV_CMD_NAV_WAYPOINT, mv.MAV_CMD_NAV_TAKEOFF,
                              mv.MAV_CMD_NAV_LOITER_UNLIM, mv.MAV_CMD_NAV_LAND})
LOCAL_FRAMES = frozenset({mv.MAV_FRAME_LOCAL_NED})
GLOBAL_FRAMES = frozenset({mv.MAV_FRAME_GLOBAL, mv.MAV_FRAME_GLOBAL_INT,
                           mv.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                           mv.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
RELATIVE_FRAMES = frozenset({mv.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                             mv.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
#: a waypoint may lie this far below home (ground clearance of the volume's floor), m
FLOOR_TOLERANCE_M = 0.5

_PARAM_ERRORS = (mv.MAV_MISSION_INVALID_PARAM1, mv.MAV_MISSION_INVALID_PARAM2,
                 mv.MAV_MISSION_INVALID_PARAM3, mv.MAV_MISSION_INVALID_PARAM4)


def item_problem(item: dict, home: Home, max_horizontal_m: float,
                 max_altitude_m: float) -> tuple[int, str] | None:
    """(MAV_MISSION_* result, reason) for a bad stored item (x / y as integers: degrees x 10^7,
    or 10^-4 m in LOCAL_NED), or None."""
    frame, cmd = item["frame"], item["command"]
    if frame not in LOCAL_FRAMES and frame not in GLOBAL_FRAMES:
        return mv.MAV_MISSION_UNSUPPORTED_FRAME, f"frame {frame} not supported"
    if cmd not in MISSION_COMMANDS:
        return mv.MAV_MISSION_UNSUPPORTED, f"command {cmd} not supported"
    for k, err in enumerate(_PARAM_ERRORS, start=1):
        v = item[f"param{k}"]
        if not (math.isfinite(v) or (k == 4 and math.isnan(v))):  # param4 (yaw) NaN = unset
            return err, f"param{k} not finite"
    if item["param2"] < 0:
        return mv.MAV_MISSION_INVALID_PARAM2, "acceptance radius < 0"
    z = item["z"]
    land = cmd == mv.MAV_CMD_NAV_LAND
    if not math.isfinite(z) and not (land and math.isnan(z)):
        return mv.MAV_MISSION_INVALID_PARAM7, "z not finite"
    if frame in LOCAL_FRAMES:
        north, east = item["x"] * 1e-4, item["y"] * 1e-4
        altitude = -z
    else:
        lat, lon = item["x"] * 1e-7, item["y"] * 1e-7
        if not -90.0 <= lat <= 90.0:
            return mv.MAV_MISSION_INVALID_PARAM5_X, f"latitude {lat:g} outside -90..90"
        if not -180.0 <= lon <= 180.0:
            return mv.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {lon:g} outside -180..180"
        if item["x"] == 0 and item["y"] == 0:  # "here"
            north = east = 0.0
        else:
            north, east = home.latlon_to_ne(lat, lon)
        altitude = z if frame in RELATIVE_FRAMES else z - home.alt_m
    dist = math.hypot(north, east)
    if not dist <= max_horizontal_m:
        err = mv.MAV_MISSION_INVALID_PARAM5_X if abs(north) >= abs(east) else \
            mv.MAV_MISSION_INVALID_PARAM6_Y
        return err, f"{dist:.0f} m from home > {max_horizontal_m:g} m"
    if not land and not -FLOOR_TOLERANCE_M <= altitude <= max_altitude_m:
        return mv.MAV_MISSION_INVALID_PARAM7, (
            f"altitude {altitude:.1f} m outside 0..{max_altitude_m:g} m")
    return None
