"""The SITL vehicle's firmware as small services, composed by ``sitl_plant.vehicle.Vehicle``.

Each service holds one MAVLink micro-service (MAVSDK's ``param_server`` /
``mission_raw_server`` / ``telemetry_server`` split) or one on-board function, and talks to the
others through explicit callables handed in at construction, never through the whole vehicle:

* ``link.Link``: frame decode (``links.mavlink.MavlinkCodec``, signing included), target
  filtering, dispatch by message name to the handlers services register, PING / TIMESYNC, and
  the outbound side: ``emit(name, **fields)`` (the sink every service writes to),
  ``status(severity, text)``, ``outgoing()``.
* ``commands.CommandServer``: COMMAND_LONG / COMMAND_INT -> the handler a service registered for
  the command id -> COMMAND_ACK (and an optional reply after the ACK).
* ``commander.Commander``: arming, flight modes (PX4's encoding, ``FlightMode``), supervision
  (setpoint-loss failsafe, takeoff / land ramps, touchdown, AUTO progress), the landed state,
  the active target of the on-board controller.
* ``offboard.Offboard``: SET_ACTUATOR_CONTROL_TARGET / SET_ATTITUDE_TARGET /
  SET_POSITION_TARGET_LOCAL_NED -> checked, clipped setpoints (``MotorTarget``,
  ``AttitudeTarget``, ``PositionTarget``) and their age.
* ``params.ParamServer``: the parameter table (``sitl_plant.firmware_params.ParamTable``),
  PARAM_REQUEST_LIST / READ / SET -> PARAM_VALUE; side effects through one ``on_change``
  callback.
* ``missions.MissionServer``: the mission protocol (upload with retries, download, clear,
  set-current) and the AUTO MISSION progress as a ``MissionStep`` the commander acts on.
* ``telemetry.TelemetryServer``: the stream table and its schedule (rates from the ``SR_*``
  parameters, SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM, REQUEST_MESSAGE) and the messages'
  content, read from a ``TelemetrySource``.
* ``sensing.SensorSuite``: the sensors fed once per on-board tick from the truth.
* ``estimation.OnboardEstimator``: the complementary filter the on-board loops fly on (IMU +
  motion capture, gyro-bias estimate), and its health.
* ``gps``: the GPS receivers and the GPS-shaped messages (GPS_RAW_INT, GPS2_RAW, VFR_HUD,
  SYSTEM_TIME, ALTITUDE, ESTIMATOR_STATUS / EKF_STATUS_REPORT).
* ``personality.Personality``: PX4 or ArduPilot Copter (HEARTBEAT autopilot and modes,
  takeoff altitude, seq 0 = home, parameter names, AUTOPILOT_VERSION fields).
* ``guided.Guided``: goto (DO_REPOSITION, GUIDED MISSION_ITEM, SET_POSITION_TARGET_GLOBAL_INT),
  return, orbit, land start, speed, reboot.
* ``ftp.FtpServer``: read-only MAVFTP serving ``@PARAM/param.pck``; PARAM_EXT refused.

Time is always passed in (``t_s`` arguments or a ``now_s`` callable); nothing here reads a clock.
Counters live in one ``dict[str, int]`` shared by the services (each increments its own names),
which ``Vehicle.counters`` exposes.
"""
