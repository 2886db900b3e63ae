"""Autopilot personalities: what the vehicle says it is (PX4 or ArduPilot Copter).

The vehicle's behaviours (``commander.FlightMode``: hold, takeoff, mission, land, return,
offboard) are the same under both; a ``Personality`` is how they are named and encoded on the
wire, and the few habits clients rely on:

* HEARTBEAT ``autopilot`` and ``custom_mode`` (PX4: main << 16 | sub << 24; ArduPilot Copter:
  the mode number), and MAV_CMD_DO_SET_MODE decoded the same way;
* NAV_TAKEOFF param7: PX4 reads it as AMSL, ArduPilot as metres above home;
* the mission: ArduPilot's seq 0 is home (stored, never flown; a download always has it), PX4
  flies from seq 0;
* the item request it sends first (MISSION_REQUEST_INT / MISSION_REQUEST);
* the parameter names a client reads (``param_specs``: PX4's RTL_RETURN_ALT, MPC_THR_HOVER,
  MPC_XY_CRUISE; ArduPilot's RTL_ALT (cm), WPNAV_SPEED (cm/s), SR0_* stream rates, ...);
* AUTOPILOT_VERSION's vendor / product / version fields.

ArduPilot Copter's modes are mapped onto the vehicle's behaviours: STABILIZE, ALT_HOLD, LOITER
and BRAKE hold position (POSCTL), GUIDED holds and takes goto targets (AUTO_LOITER), AUTO flies
the mission, RTL returns, LAND lands.  The name last asked for is reported while the behaviour
is still the one it maps to (so LOITER and ALT_HOLD stay apart).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from links import mavlink as mv
from sitl_plant.firmware.commander import FlightMode
from sitl_plant.firmware_params import ParamSpec

MAV_AUTOPILOT_ARDUPILOTMEGA = 3

#: ArduPilot Copter mode numbers (ArduCopter/mode.h) and the behaviour each maps onto
COPTER_MODES: dict[str, tuple[int, FlightMode]] = {
    "STABILIZE": (0, FlightMode.POSCTL),
    "ALT_HOLD": (2, FlightMode.POSCTL),
    "AUTO": (3, FlightMode.AUTO_MISSION),
    "GUIDED": (4, FlightMode.AUTO_LOITER),
    "LOITER": (5, FlightMode.POSCTL),
    "RTL": (6, FlightMode.AUTO_RTL),
    "LAND": (9, FlightMode.AUTO_LAND),
    "BRAKE": (17, FlightMode.POSCTL),
}
_COPTER_BY_NUMBER = {num: name for name, (num, _) in COPTER_MODES.items()}
#: what each behaviour is reported as when the last requested name does not map onto it
_COPTER_DEFAULT_NAME = {
    FlightMode.POSCTL: "LOITER",
    FlightMode.AUTO_LOITER: "GUIDED",
    FlightMode.AUTO_TAKEOFF: "GUIDED",
    FlightMode.OFFBOARD: "GUIDED",
    FlightMode.AUTO_MISSION: "AUTO",
    FlightMode.AUTO_RTL: "RTL",
    FlightMode.AUTO_LAND: "LAND",
    FlightMode.AUTO_ORBIT: "GUIDED",
}
#: names a behaviour may keep reporting (GUIDED through its takeoff; RTL through its landing)
_COPTER_KEEPS = {
    "GUIDED": (FlightMode.AUTO_LOITER, FlightMode.AUTO_TAKEOFF, FlightMode.OFFBOARD,
               FlightMode.AUTO_ORBIT),
    "RTL": (FlightMode.AUTO_RTL, FlightMode.AUTO_LAND),
}

# vendor / product ids: the USB ids the real boards report (3D Robotics, Pixhawk 1)
PX4_VENDOR_ID = 0x26AC
PX4_PRODUCT_ID = 0x0011
ARDUPILOT_VENDOR_ID = 0x1209
ARDUPILOT_PRODUCT_ID = 0x5740


def _version(major: int, minor: int, patch: int, kind: int = 0xFF) -> int:
    """major << 24 | minor << 16 | patch << 8 | type (0xFF: official release)."""
    return (major << 24) | (minor << 16) | (patch << 8) | kind


@dataclass
class Personality:
    """One autopilot's wire conventions.  ``requested`` is the last ArduPilot mode name asked
    for (mutable: it follows the commands the vehicle accepts)."""

    name: str
    autopilot: int
    takeoff_alt_is_amsl: bool
    home_is_seq0: bool
    request_message: str
    flight_sw_version: int
    vendor_id: int
    product_id: int
    requested: str | None = None

    # ---- modes ---------------------------------------------------------------------------------
    def custom_mode(self, mode: FlightMode) -> int:
        if self.autopilot == mv.MAV_AUTOPILOT_PX4:
            return mode.custom_mode
        return COPTER_MODES[self.mode_name(mode)][0]

    def mode_name(self, mode: FlightMode) -> str:
        """The name this personality reports ``mode`` as."""
        if self.autopilot == mv.MAV_AUTOPILOT_PX4:
            return mode.name
        req = self.requested
        if req is not None and (COPTER_MODES[req][1] is mode or mode in _COPTER_KEEPS.get(req, ())):
            return req
        return _COPTER_DEFAULT_NAME[mode]

    def decode_set_mode(self, p: list[float]) -> FlightMode | None:
        """MAV_CMD_DO_SET_MODE's params (mode flags, custom mode, custom sub mode) -> a
        behaviour, or None.  ``accepted`` must follow when the vehicle takes it."""
        if self.autopilot == mv.MAV_AUTOPILOT_PX4:
            return FlightMode.from_px4(int(p[1]), int(p[2]))
        name = _COPTER_BY_NUMBER.get(int(p[1]))
        return None if name is None else COPTER_MODES[name][1]

    def accepted(self, p: list[float]) -> None:
        """A DO_SET_MODE was accepted: remember the name asked for."""
        if self.autopilot != mv.MAV_AUTOPILOT_PX4:
            self.requested = _COPTER_BY_NUMBER.get(int(p[1]))

    def reset(self) -> None:
        """At boot: ArduPilot Copter starts in STABILIZE."""
        if self.autopilot != mv.MAV_AUTOPILOT_PX4:
            self.requested = "STABILIZE"

    def set_requested(self, name: str | None) -> None:
        """A command changed the mode (RTL, LAND, a goto): the name it implies."""
        if self.autopilot != mv.MAV_AUTOPILOT_PX4:
            self.requested = name

    # ---- other habits --------------------------------------------------------------------------
    def takeoff_relative_m(self, param7: float, home_alt_m: float) -> float | None:
        """NAV_TAKEOFF param7 as metres above home (None: not given, use the default)."""
        if not math.isfinite(param7):
            return None
        return param7 - home_alt_m if self.takeoff_alt_is_amsl else param7

    def param_specs(self) -> tuple[ParamSpec, ...]:
        return PX4_PARAMS if self.autopilot == mv.MAV_AUTOPILOT_PX4 else ARDUPILOT_PARAMS

    def rtl_alt_m(self, param) -> float:
        """The return altitude above home (m) from the parameters."""
        if self.autopilot == mv.MAV_AUTOPILOT_PX4:
            return param("RTL_RETURN_ALT")
        return param("RTL_ALT") / 100.0

    def cruise_speed_mps(self, param) -> float:
        if self.autopilot == mv.MAV_AUTOPILOT_PX4:
            return param("MPC_XY_CRUISE")
        return param("WPNAV_SPEED") / 100.0


PX4_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("RTL_RETURN_ALT", 10.0, 0.0, 150.0, "return altitude above home, m"),
    ParamSpec("MPC_THR_HOVER", 0.5, 0.1, 0.8, "hover thrust, normalised (reported)"),
    ParamSpec("MPC_XY_CRUISE", 5.0, 0.5, 20.0, "goto / return horizontal speed, m/s"),
    ParamSpec("SYS_AUTOSTART", 4001.0, 0.0, 1e6, "airframe (4001: generic quadcopter)"),
)
ARDUPILOT_PARAMS: tuple[ParamSpec, ...] = (
    ParamSpec("RTL_ALT", 1500.0, 0.0, 30000.0, "return altitude above home, cm"),
    ParamSpec("WPNAV_SPEED", 500.0, 20.0, 2000.0, "goto / return horizontal speed, cm/s"),
    ParamSpec("ARMING_CHECK", 1.0, 0.0, 1.0, "pre-arm checks (1: all; reported)"),
    ParamSpec("FRAME_CLASS", 1.0, 0.0, 20.0, "frame class (1: quad)"),
    ParamSpec("FENCE_ENABLE", 0.0, 0.0, 1.0, "geofence (not simulated: 0)"),
    ParamSpec("SYSID_THISMAV", 1.0, 1.0, 255.0, "system id (reported)"),
) + tuple(
    ParamSpec(f"SR0_{g}", 0.0, 0.0, 50.0, f"telemetry group {g} rate, Hz (reported)")
    for g in ("RAW_SENS", "EXT_STAT", "RC_CHAN", "POSITION", "EXTRA1", "EXTRA2", "EXTRA3")
)


def make_personality(name: str) -> Personality:
    """``px4`` or ``ardupilot`` (ArduPilot Copter)."""
    if name == "px4":
        return Personality("px4", mv.MAV_AUTOPILOT_PX4, takeoff_alt_is_amsl=True,
                           home_is_seq0=False, request_message="MISSION_REQUEST_INT",
                           flight_sw_version=_version(1, 14, 0), vendor_id=PX4_VENDOR_ID,
                           product_id=PX4_PRODUCT_ID)
    if name == "ardupilot":
        return Personality("ardupilot", MAV_AUTOPILOT_ARDUPILOTMEGA, takeoff_alt_is_amsl=False,
                           home_is_seq0=True, request_message="MISSION_REQUEST",
                           flight_sw_version=_version(4, 5, 7), vendor_id=ARDUPILOT_VENDOR_ID,
                           product_id=ARDUPILOT_PRODUCT_ID, requested="STABILIZE")
    raise ValueError(f"unknown autopilot personality {name!r} (expected px4 or ardupilot)")


PERSONALITIES = ("px4", "ardupilot")
