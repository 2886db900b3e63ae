"""The SITL vehicle's per-tick cost, and the MAVLink codec's hot messages against pymavlink.

``bench_vehicle`` flies one embedded vehicle as ``gcs fly`` does in offboard-motors (one
``Fleet`` of one, sensors on, the default streams, a SET_ACTUATOR_CONTROL_TARGET frame every
fifth tick = 50 Hz, its frames drained every tick) and reports what one on-board tick costs:

* ``tick_cpu_us``: this thread's CPU time over a run / ticks (``time.thread_time_ns``: the
  figure that does not grow with the machine's load, which on a shared machine inflates wall
  times), the tick being ``Fleet.step_until`` for one tick plus decoding the uplink frame and
  draining ``outgoing()`` (what the embedded loop pays per tick on the vehicle's side);
  ``tick_wall_median_us`` / ``tick_wall_mean_us`` the same in wall time;
* by phase (CPU us per call): ``before_physics`` (supervision, motor command, wind),
  ``physics`` (RK4, 4 substeps), ``after_physics`` (truth, sensors, telemetry emission),
  ``handle_frame`` (one uplink setpoint decoded and acted on).

Each figure is the median over ``repeats`` runs of ``ticks`` ticks.  Every run starts from the
same state, hovering at 1 m (reset before each run, as ``gcs.bench_plant`` does: a vehicle
resting on the ground slows the arithmetic down).

``bench_codec`` times encoding the hot telemetry messages and decoding the hot uplink messages,
pymavlink (``MavlinkCodec.pack_pymavlink`` / ``decode_pymavlink``) against the codec's fast
path (``MavlinkCodec.pack`` / ``decode``; on a codec without one, ``pack`` / ``decode``
alone), side by side, in CPU us per message (medians).
``perf_counter`` here measures the benchmark; it is not a simulation clock.
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from core.vehicle import load_vehicle
from links import mavlink as mv

RUN_TICKS = 500  # 2 s of flight at 250 Hz: stays near hover on constant volts
SETPOINT_EVERY_TICKS = 5  # 50 Hz uplink


def _hover_vehicle():
    from fnn.pid import OnboardPid
    from sitl_plant.fleet import Fleet
    from sitl_plant.plant import make_model
    from sitl_plant.vehicle import Vehicle, VehicleConfig

    params = load_vehicle()
    onboard = OnboardPid.for_model(make_model("full", thesis_drag=True), params)
    v = Vehicle(params, onboard, VehicleConfig(model="full"), rng=np.random.default_rng(0))
    gcs = mv.MavlinkCodec(255, 190)
    hover = params.hover_voltage_v / params.max_motor_voltage_v
    setpoint = gcs.pack("SET_ACTUATOR_CONTROL_TARGET", time_usec=0, group_mlx=0,
                        target_system=1, target_component=1,
                        controls=[hover, hover, hover, hover, 0.0, 0.0, 0.0, 0.0])
    v.handle_frame(setpoint)
    v.handle_frame(gcs.pack("COMMAND_LONG", target_system=1, target_component=1,
                            command=mv.MAV_CMD_DO_SET_MODE, confirmation=0,
                            param1=mv.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, param2=6, param3=0,
                            param4=0, param5=0, param6=0, param7=0))
    v.handle_frame(gcs.pack("COMMAND_LONG", target_system=1, target_component=1,
                            command=mv.MAV_CMD_COMPONENT_ARM_DISARM, confirmation=0,
                            param1=1, param2=0, param3=0, param4=0, param5=0, param6=0,
                            param7=0))
    if not v.armed:
        raise RuntimeError("bench vehicle did not arm")
    model = v.model
    x0 = model.initial_state(params, position_ned_m=(0.0, 0.0, -1.0),
                             motor_speed_rad_s=params.steady_speed_rad_s(
                                 np.full(4, params.hover_voltage_v)))
    v.plant.x[:] = x0
    v.outgoing()
    return v, Fleet([v]), setpoint, x0


def _median(xs: list[float]) -> float:
    return float(statistics.median(xs))


def bench_vehicle(repeats: int = 5, ticks: int = RUN_TICKS) -> dict:
    v, fleet, setpoint, x0 = _hover_vehicle()
    cpu = time.thread_time_ns  # CPU time of this thread: what the tick costs, not the load

    def run_whole() -> tuple[float, float, float]:
        """(CPU us per tick over the run, wall median us, wall mean us)."""
        v.plant.x[:] = x0
        per: list[float] = []
        c0 = cpu()
        for k in range(ticks):
            t0 = time.perf_counter()
            if k % SETPOINT_EVERY_TICKS == 0:
                v.handle_frame(setpoint)
            fleet.step_until(fleet.next_tick_end_s)
            v.outgoing()
            per.append(time.perf_counter() - t0)
        return (cpu() - c0) / 1e3 / ticks, _median(per) * 1e6, statistics.fmean(per) * 1e6

    def run_phases() -> dict[str, float]:
        """CPU us per call of each phase, over the run."""
        v.plant.x[:] = x0
        total = dict.fromkeys(("handle_frame", "before_physics", "physics", "after_physics"), 0)
        frames = 0
        for k in range(ticks):
            if k % SETPOINT_EVERY_TICKS == 0:
                c0 = cpu()
                v.handle_frame(setpoint)
                total["handle_frame"] += cpu() - c0
                frames += 1
            c0 = cpu()
            volts, wind = v.before_physics()
            c1 = cpu()
            v.plant.step(volts, wind, v.substeps)
            c2 = cpu()
            v.after_physics()
            c3 = cpu()
            v.outgoing()
            total["before_physics"] += c1 - c0
            total["physics"] += c2 - c1
            total["after_physics"] += c3 - c2
        return {k: x / 1e3 / (frames if k == "handle_frame" else ticks)
                for k, x in total.items()}

    run_whole()  # warm-up (numba compilation, caches)
    run_phases()
    whole: list[tuple[float, float, float]] = []
    phases: dict[str, list[float]] = {}
    for _ in range(repeats):
        whole.append(run_whole())
        for name, x in run_phases().items():
            phases.setdefault(name, []).append(x)
    return {
        "tick_cpu_us": _median([w[0] for w in whole]),
        "tick_wall_median_us": _median([w[1] for w in whole]),
        "tick_wall_mean_us": _median([w[2] for w in whole]),
        **{f"{name}_cpu_us": _median(xs) for name, xs in phases.items()},
        "ticks_per_run": ticks,
        "repeats": repeats,
        "state": "offboard-motors hover at 1 m, sensors on, default streams, 50 Hz setpoints",
    }


# ---- the codec --------------------------------------------------------------------------
def _hot_messages(rng: np.random.Generator) -> dict[str, dict]:
    f = lambda: float(rng.normal())  # noqa: E731
    return {
        "HEARTBEAT": dict(type=2, autopilot=12, base_mode=217, custom_mode=6 << 16,
                          system_status=4, mavlink_version=3),
        "ATTITUDE": dict(time_boot_ms=123456, roll=f(), pitch=f(), yaw=f(), rollspeed=f(),
                         pitchspeed=f(), yawspeed=f()),
        "ATTITUDE_QUATERNION": dict(time_boot_ms=123456, q1=f(), q2=f(), q3=f(), q4=f(),
                                    rollspeed=f(), pitchspeed=f(), yawspeed=f(),
                                    repr_offset_q=[0.0, 0.0, 0.0, 0.0]),
        "LOCAL_POSITION_NED": dict(time_boot_ms=123456, x=f(), y=f(), z=f(), vx=f(), vy=f(),
                                   vz=f()),
        "GLOBAL_POSITION_INT": dict(time_boot_ms=123456, lat=473977420, lon=85455940,
                                    alt=488000, relative_alt=1000, vx=12, vy=-3, vz=1,
                                    hdg=9000),
        "HIGHRES_IMU": dict(time_usec=123456789, xacc=f(), yacc=f(), zacc=f(), xgyro=f(),
                            ygyro=f(), zgyro=f(), xmag=f(), ymag=f(), zmag=f(),
                            abs_pressure=950.0, diff_pressure=0.0, pressure_alt=489.0,
                            temperature=20.0, fields_updated=0x1FFF, id=0),
        "SERVO_OUTPUT_RAW": dict(time_usec=123456, port=0, servo1_raw=1500, servo2_raw=1500,
                                 servo3_raw=1500, servo4_raw=1500, servo5_raw=0, servo6_raw=0,
                                 servo7_raw=0, servo8_raw=0),
        "ACTUATOR_OUTPUT_STATUS": dict(time_usec=123456789, active=8,
                                       actuator=[f() for _ in range(8)] + [0.0] * 24),
    }


def _uplink_frames(rng: np.random.Generator) -> dict[str, bytes]:
    c = mv.MavlinkCodec(255, 190)
    f = lambda: float(rng.uniform(0, 1))  # noqa: E731
    return {
        "SET_ACTUATOR_CONTROL_TARGET": c.pack(
            "SET_ACTUATOR_CONTROL_TARGET", time_usec=1, group_mlx=0, target_system=1,
            target_component=1, controls=[f(), f(), f(), f(), 0.0, 0.0, 0.0, 0.0]),
        "SET_ATTITUDE_TARGET": c.pack(
            "SET_ATTITUDE_TARGET", time_boot_ms=1, target_system=1, target_component=1,
            type_mask=7, q=[1.0, 0.0, 0.0, 0.0], body_roll_rate=0.0, body_pitch_rate=0.0,
            body_yaw_rate=0.0, thrust=f()),
        "HEARTBEAT": c.pack("HEARTBEAT", type=6, autopilot=8, base_mode=0, custom_mode=0,
                            system_status=4, mavlink_version=3),
    }


def _time_us(fn, n: int, repeats: int) -> float:
    """CPU us per call of ``fn`` (median over ``repeats`` runs of ``n`` calls)."""
    fn()
    runs = []
    for _ in range(repeats):
        t0 = time.thread_time_ns()
        for _ in range(n):
            fn()
        runs.append((time.thread_time_ns() - t0) / n / 1e3)
    return _median(runs)


def bench_codec(repeats: int = 5, n: int = 2000) -> dict:
    rng = np.random.default_rng(0)
    codec = mv.MavlinkCodec(1, 1)
    slow = getattr(codec, "pack_pymavlink", None)
    encode: dict = {}
    for name, fields in _hot_messages(rng).items():
        if slow is None:  # a codec without a fast path: pack is pymavlink's
            encode[name] = {"pymavlink_us": _time_us(
                lambda n_=name, f_=fields: codec.pack(n_, **f_), n, repeats)}
            continue
        row = {"pymavlink_us": _time_us(lambda n_=name, f_=fields: slow(n_, **f_), n, repeats),
               "fast_us": _time_us(lambda n_=name, f_=fields: codec.pack(n_, **f_), n,
                                   repeats)}
        row["ratio"] = row["pymavlink_us"] / row["fast_us"]
        encode[name] = row
    decode: dict = {}
    ref = mv.MavlinkCodec(1, 1)
    slow_decode = getattr(ref, "decode_pymavlink", ref.decode)
    for name, frame in _uplink_frames(rng).items():
        row = {"pymavlink_us": _time_us(lambda fr=frame: slow_decode(fr), n, repeats)}
        if hasattr(ref, "decode_pymavlink"):
            row["fast_us"] = _time_us(lambda fr=frame: ref.decode(fr), n, repeats)
            row["ratio"] = row["pymavlink_us"] / row["fast_us"]
        decode[name] = row
    return {"encode": encode, "decode": decode, "messages_per_run": n, "repeats": repeats}
