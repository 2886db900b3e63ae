"""Rerun (rerun-sdk, the optional extra ``[viz]``) for a flight: 3-D you can scrub, live.

:class:`RerunLogger` writes one vehicle's (or a swarm's) flight into a Rerun recording, under

==========================================  =====================================================
entity                                      what
==========================================  =====================================================
``world``                                   static view coordinates: NED, right-handed, z down
``world/mission/{plan,waypoints,tolerance}``  static: the legs, the waypoints, tolerance spheres
``world/vehicle/{sysid}``                   the pose: ``Transform3D`` (translation NED, rotation
                                            body FRD → NED as a quaternion), one per state
``world/vehicle/{sysid}/{body,rotors}``     static: arms as boxes, rotor discs as cylinders
                                            (motor 1, front, red), at the vehicle's true size
``world/path/{sysid}``                      the path so far (a line strip, each
                                            ``path_period_s``)
``world/setpoint/{sysid}``                  the commanded position (``gcs fly`` only)
``world/wind/{sysid}``                      the wind at the vehicle (an arrow, m/s drawn as m)
``plots/attitude_deg/{sysid}``              Euler angles [roll, pitch, yaw] (one entity,
                                            several series: ``SERIES``)
``plots/speed_mps/{sysid}``                 ground speed
``plots/position_error_m/{sysid}``          commanded − estimated [north, east, down, norm]
                                            (``gcs fly`` only)
``plots/motor_voltage_v/{sysid}``           motors [1..4], from ACTUATOR_OUTPUT_STATUS
``plots/motor_speed_rad_s/{sysid}``         idem
``plots/link_latency_ms/{sysid}/{uplink,downlink}``  the link's p50 latency
``plots/link_loss/{sysid}/{uplink,downlink}``  lost fraction (``sum(dropped_*)/sent``)
``events/{sysid}``                          mission phases (a text log)
==========================================  =====================================================

A default blueprint lays it out: the 3-D scene beside tabs of time series (one per quantity,
every vehicle in each), on the ``sim_time`` timeline.

Two timelines: ``sim_time`` (the flight's own clock, seconds: simulated under lockstep) and
``wall_time`` (the wall clock when the logger saw it, from an injected clock).

Two adapters feed it: :class:`RerunSink` has the interface of
:class:`gcs.telemetry.TelemetryPublisher` (``gcs fly --rerun`` passes it as, or beside, the
telemetry publisher, plus an ``on_tick`` for the set-point), and
:mod:`gcs.viz.monitor_bridge` turns zenoh samples into the same calls.

Sinks (``--rerun``): ``save:FILE.rrd``, ``spawn`` (a native viewer), ``serve`` (Rerun's gRPC
server and web viewer on 127.0.0.1; a browser is the monitor).
"""

from __future__ import annotations

import logging
import math
import subprocess
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gcs.errors import BadInputError

log = logging.getLogger(__name__)

APP_ID = "fnn-gcs"
SIM_TIME = "sim_time"
WALL_TIME = "wall_time"
DEFAULT_WEB_PORT = 9090
DEFAULT_GRPC_PORT = 9876
#: the motors' arm directions in FRD (1 front, 2 left, 3 rear, 4 right)
ARMS_FRD = ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 1.0, 0.0))


class RerunSpecError(BadInputError):
    """A bad ``--rerun`` value, or rerun-sdk missing: exit 2."""


def import_rerun():
    """``rerun`` or a one-line error saying how to get it."""
    try:
        import rerun as rr
    except ImportError:
        raise RerunSpecError("--rerun needs rerun-sdk: pip install 'fnn-gcs[viz]'") from None
    return rr


@dataclass(frozen=True)
class RerunSpec:
    """Where a recording goes: ``save`` (a file), ``spawn`` or ``serve``."""

    kind: str
    path: Path | None = None
    web_port: int = DEFAULT_WEB_PORT
    grpc_port: int = DEFAULT_GRPC_PORT

    @classmethod
    def parse(cls, text: str, web_port: int = DEFAULT_WEB_PORT,
              grpc_port: int = DEFAULT_GRPC_PORT) -> RerunSpec:
        if text.startswith("save:"):
            path = Path(text[len("save:"):])
            if not path.name:
                raise RerunSpecError(f"--rerun {text!r}: give a file, save:FILE.rrd")
            if path.suffix != ".rrd":
                raise RerunSpecError(f"--rerun {text!r}: the file must end in .rrd")
            if not path.parent.is_dir() and str(path.parent) not in ("", "."):
                raise RerunSpecError(f"--rerun {text!r}: no such directory {path.parent}")
            return cls("save", path)
        if text in ("spawn", "serve"):
            return cls(text, None, web_port, grpc_port)
        if text.startswith("serve:"):  # serve:WEB_PORT:GRPC_PORT
            ports = text.split(":")[1:]
            if len(ports) == 2 and all(p.isdigit() and 0 < int(p) < 65536 for p in ports):
                return cls("serve", None, int(ports[0]), int(ports[1]))
        raise RerunSpecError(f"--rerun {text!r}: expected save:FILE.rrd, spawn, serve or "
                             "serve:WEB_PORT:GRPC_PORT")


class RerunOutput:
    """A recording and where it goes; ``close()`` ends it (the file's footer for ``save``,
    the web viewer's process for ``serve``)."""

    def __init__(self, rec, spec: RerunSpec, server: subprocess.Popen | None = None) -> None:
        self.rec, self.spec, self.server = rec, spec, server

    def close(self) -> None:
        try:
            self.rec.flush()
            self.rec.disconnect()
        finally:
            if self.server is not None and self.server.poll() is None:
                self.server.terminate()
                try:
                    self.server.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    self.server.kill()
                    self.server.wait()
            self.server = None


def start_web_viewer(spec: RerunSpec, timeout_s: float = 30.0) -> subprocess.Popen:
    """Rerun's own viewer server (``rerun --serve-web``) bound to 127.0.0.1: the web viewer
    on ``spec.web_port`` and the gRPC proxy the recording connects to on ``spec.grpc_port``.
    (The SDK's ``serve_grpc``/``serve_web_viewer`` bind every interface.)"""
    import socket

    import rerun_cli

    from links.clock import RealTimeClock

    for port in (spec.grpc_port, spec.web_port):
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                raise RerunSpecError(f"--rerun serve: port {port} on 127.0.0.1 is in use; "
                                     "choose others with serve:WEB_PORT:GRPC_PORT")
    exe = str(Path(rerun_cli.__file__).with_name("rerun"))  # the binary, not its wrapper
    cmd = [exe, "--serve-web", "--bind", "127.0.0.1",
           "--port", str(spec.grpc_port), "--web-viewer-port", str(spec.web_port),
           "--server-memory-limit", "1GiB"]
    proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    clock = RealTimeClock()
    end = clock.now() + timeout_s
    ready = set()
    while clock.now() < end and proc.poll() is None:
        for port in (spec.grpc_port, spec.web_port):
            with socket.socket() as s:
                s.settimeout(0.2)
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    ready.add(port)
        if len(ready) == 2:
            return proc
        clock.sleep_until(clock.now() + 0.1)
    err = b""
    if proc.poll() is None:
        proc.kill()
    else:
        err = proc.stderr.read() if proc.stderr else b""
    proc.wait()
    last = err.decode(errors="replace").strip().splitlines()[-1:] or ["not listening"]
    raise RerunSpecError(f"--rerun serve: the Rerun web viewer did not start on 127.0.0.1:"
                         f"{spec.web_port}/{spec.grpc_port}: {last[0]}")


#: the series of each multi-series plot entity ``plots/{entity}/{sysid}``
SERIES = {"attitude_deg": ("roll", "pitch", "yaw"),
          "position_error_m": ("north", "east", "down", "norm"),
          "motor_voltage_v": ("1", "2", "3", "4"), "motor_speed_rad_s": ("1", "2", "3", "4")}
PLOTS = (("attitude_deg", "attitude, deg"), ("position_error_m", "position error, m"),
         ("speed_mps", "speed, m/s"), ("motor_voltage_v", "motor voltages, V"),
         ("motor_speed_rad_s", "motor speeds, rad/s"), ("link_latency_ms", "link latency, ms"),
         ("link_loss", "link loss"))


def _eye(mission):
    """A camera behind and to the right of the mission's main direction, above it, up = −z."""
    import rerun.blueprint as rrb

    if mission is None:
        return None
    a = np.asarray(mission.takeoff_ned_m, float)
    b = np.asarray(mission.waypoints[-1].ned_m, float)
    d = b - a
    length = max(float(np.linalg.norm(d)), 4.0)
    fwd = d / np.linalg.norm(d) if np.linalg.norm(d) > 1e-6 else np.array([1.0, 0.0, 0.0])
    right = np.cross([0.0, 0.0, -1.0], fwd)  # NED: up × forward points right of the travel
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-6 else np.array(
        [0.0, 1.0, 0.0])
    c = 0.5 * (a + b)
    eye = c - 0.55 * length * fwd + 0.45 * length * right + np.array([0, 0, -0.35 * length])
    return rrb.EyeControls3D(position=eye.tolist(), look_target=c.tolist(),
                             eye_up=[0.0, 0.0, -1.0])


def blueprint(mission=None):
    """The default layout: the 3-D scene beside tabs of time series, on ``sim_time``."""
    import rerun.blueprint as rrb

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="3-D (NED, z down)",
                              eye_controls=_eye(mission)),
            rrb.Vertical(
                rrb.Tabs(*[rrb.TimeSeriesView(origin=f"plots/{k}", name=n)
                           for k, n in PLOTS[:3]]),
                rrb.Tabs(*[rrb.TimeSeriesView(origin=f"plots/{k}", name=n)
                           for k, n in PLOTS[3:]]),
                row_shares=[1, 1]),
            column_shares=[3, 2]),
        rrb.TimePanel(timeline=SIM_TIME),
        collapse_panels=True)


def open_recording(spec: RerunSpec, recording_id: str | None = None,
                   mission=None) -> RerunOutput:
    """A recording sending to ``spec``; for ``serve`` Rerun's web viewer on 127.0.0.1
    (``spec.web_port``), whose page shows what the recording sends to ``spec.grpc_port``."""
    rr = import_rerun()
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    server = None
    if spec.kind == "save":
        rec.save(spec.path, default_blueprint=blueprint(mission))
    elif spec.kind == "spawn":
        rec.spawn(port=spec.grpc_port, default_blueprint=blueprint(mission))
    else:
        server = start_web_viewer(spec)
        rec.connect_grpc(f"rerun+http://127.0.0.1:{spec.grpc_port}/proxy",
                         default_blueprint=blueprint(mission))
        log.info("rerun: web viewer at %s", web_viewer_url(spec))
    return RerunOutput(rec, spec, server)


def web_viewer_url(spec: RerunSpec) -> str:
    """The page a browser opens for ``serve`` (the viewer, told where the data is)."""
    return (f"http://127.0.0.1:{spec.web_port}/?url=rerun%2Bhttp://127.0.0.1:"
            f"{spec.grpc_port}/proxy")


# ---- geometry -----------------------------------------------------------------------------
def quaternion_xyzw(euler_rad: Sequence[float]) -> list[float]:
    """Body FRD → NED rotation of ZYX Euler angles (roll, pitch, yaw) as [x, y, z, w]."""
    r, p, y = (0.5 * float(a) for a in euler_rad)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), \
        math.cos(y), math.sin(y)
    return [sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy]


def _finite3(v) -> list[float] | None:
    if v is None:
        return None
    try:
        out = [float(x) for x in v]
    except (TypeError, ValueError):
        return None
    return out if len(out) == 3 and all(math.isfinite(x) for x in out) else None


# ---- the logger ---------------------------------------------------------------------------
class RerunLogger:
    """Logs flights into a ``rerun.RecordingStream`` (see the module's entity table).

    ``wall_time_s`` is the injected wall clock (``links.clock.RealTimeClock().wall_time_s``).
    """

    def __init__(self, output: RerunOutput, wall_time_s: Callable[[], float],
                 path_period_s: float = 0.5, arm_length_m: float = 0.19,
                 rotor_radius_m: float = 0.16) -> None:
        self.rr = import_rerun()
        self.output = output
        self.rec = rec = output.rec
        self._wall = wall_time_s
        self.path_period_s = float(path_period_s)
        self.arm_length_m, self.rotor_radius_m = float(arm_length_m), float(rotor_radius_m)
        self._paths: dict[int, list[list[float]]] = {}
        self._next_path_s: dict[int, float] = {}
        self._known: set[int] = set()
        self._last_t: dict[int, float] = {}
        self.poses = 0
        self._t_set: float | None = None
        rec.log("world", self.rr.ViewCoordinates.RIGHT_HAND_Z_DOWN, static=True)

    # -- time
    def _at(self, t_s: float) -> None:
        if t_s == self._t_set:  # the same tick (state, then set-point): already set
            return
        self._t_set = t_s
        self.rec.set_time(SIM_TIME, duration=float(t_s))
        self.rec.set_time(WALL_TIME, timestamp=self._wall())

    def last_t(self, sysid: int) -> float:
        return self._last_t.get(int(sysid), 0.0)

    # -- static
    def log_mission(self, mission) -> None:
        """The plan: take-off point → waypoints, waypoints, tolerance spheres (static)."""
        rr = self.rr
        wps = [list(map(float, w.ned_m)) for w in mission.waypoints]
        plan = [list(map(float, mission.takeoff_ned_m))] + wps
        self.rec.log("world/mission/plan", rr.LineStrips3D(
            [plan], colors=[[140, 140, 140]], radii=[rr.Radius.ui_points(1.0)]), static=True)
        self.rec.log("world/mission/waypoints",
                     rr.Points3D(wps, colors=[[148, 103, 189]], radii=[rr.Radius.ui_points(4.0)],
                                 labels=[f"wp{i}" for i in range(len(wps))]), static=True)
        r = [float(w.tolerance_m) for w in mission.waypoints]
        self.rec.log("world/mission/tolerance",
                     rr.Ellipsoids3D(centers=wps, half_sizes=[[x, x, x] for x in r],
                                     colors=[[148, 103, 189, 60]],
                                     fill_mode=rr.components.FillMode.MajorWireframe), static=True)

    def _vehicle(self, sysid: int) -> None:
        """The body at true size under the vehicle's transform (static, once per vehicle)."""
        if sysid in self._known:
            return
        self._known.add(sysid)
        rr, arm, rad = self.rr, self.arm_length_m, self.rotor_radius_m
        for entity, names in SERIES.items():  # the names of each multi-series plot
            self.rec.log(f"plots/{entity}/{sysid}",
                         rr.SeriesLines(names=[f"{sysid} {n}" for n in names]), static=True)
        # styles once (static); each tick logs only the positions (latest-at joins them)
        self.rec.log(f"world/wind/{sysid}", rr.Arrows3D.from_fields(colors=[[23, 190, 207]]),
                     static=True)
        self.rec.log(f"world/path/{sysid}", rr.LineStrips3D.from_fields(
            colors=[[31, 119, 180]], radii=[rr.Radius.ui_points(1.5)]), static=True)
        self.rec.log(f"world/setpoint/{sysid}", rr.Points3D.from_fields(
            colors=[[255, 127, 14]], radii=[rr.Radius.ui_points(3.0)]), static=True)
        base = f"world/vehicle/{sysid}"
        self.rec.log(f"{base}/body", rr.Boxes3D(
            centers=[[0, 0, 0], [0, 0, 0]], half_sizes=[[arm, 0.012, 0.008], [0.012, arm, 0.008]],
            colors=[[40, 40, 40], [40, 40, 40]], fill_mode="solid"), static=True)
        self.rec.log(f"{base}/marker", rr.Points3D(
            [[0, 0, 0]], radii=[rr.Radius.ui_points(5.0)], colors=[[31, 119, 180]],
            labels=[f"sysid {sysid}"]), static=True)  # visible at any zoom
        tips = [[arm * a for a in d] for d in ARMS_FRD]
        self.rec.log(f"{base}/rotors", rr.Cylinders3D(
            centers=[[x, y, -0.02] for x, y, _ in tips], lengths=[0.005] * 4,
            radii=[rad] * 4, colors=[[214, 39, 40, 140]] + [[90, 90, 90, 140]] * 3,
            fill_mode="solid"), static=True)

    # -- per tick
    def log_state(self, sysid: int, t_s: float, position_ned_m, euler_rad, velocity_ned_mps=None,
                  wind_ned_mps=None) -> None:
        rr, sysid = self.rr, int(sysid)
        pos = _finite3(position_ned_m)
        euler = _finite3(euler_rad)
        if pos is None or euler is None:
            return
        self._vehicle(sysid)
        self._last_t[sysid] = float(t_s)
        self._at(t_s)
        self.rec.log(f"world/vehicle/{sysid}", rr.Transform3D(
            translation=pos, quaternion=rr.Quaternion(xyzw=quaternion_xyzw(euler))))
        self.poses += 1
        self.rec.log(f"plots/attitude_deg/{sysid}", rr.Scalars([math.degrees(a) for a in euler]))
        vel = _finite3(velocity_ned_mps)
        if vel is not None:
            self.rec.log(f"plots/speed_mps/{sysid}", rr.Scalars(math.sqrt(sum(x * x
                                                                             for x in vel))))
        wind = _finite3(wind_ned_mps)
        if wind is not None:
            self.rec.log(f"world/wind/{sysid}", rr.Arrows3D.from_fields(
                origins=[[pos[0], pos[1], pos[2] - 0.4]], vectors=[wind]))
        path = self._paths.setdefault(sysid, [])
        path.append(pos)
        if t_s >= self._next_path_s.get(sysid, -math.inf):
            self._next_path_s[sysid] = t_s + self.path_period_s
            self._log_path(sysid)

    def _log_path(self, sysid: int) -> None:
        pts = self._paths.get(sysid)
        if pts and len(pts) >= 2:
            self.rec.log(f"world/path/{sysid}", self.rr.LineStrips3D.from_fields(strips=[pts]))

    def log_setpoint(self, sysid: int, t_s: float, setpoint_ned_m, position_ned_m=None) -> None:
        rr, sysid = self.rr, int(sysid)
        sp = _finite3(setpoint_ned_m)
        if sp is None:
            return
        self._at(t_s)
        self.rec.log(f"world/setpoint/{sysid}", rr.Points3D.from_fields(positions=[sp]))
        pos = _finite3(position_ned_m)
        if pos is not None:
            err = [s - p for s, p in zip(sp, pos, strict=True)]
            self.rec.log(f"plots/position_error_m/{sysid}",
                         rr.Scalars(err + [math.sqrt(sum(x * x for x in err))]))

    def log_actuators(self, sysid: int, t_s: float, volts: Sequence[float],
                      speeds_rad_s: Sequence[float] | None = None) -> None:
        rr = self.rr
        self._at(t_s)
        if len(volts) >= 4:
            self.rec.log(f"plots/motor_voltage_v/{sysid}", rr.Scalars([float(v)
                                                                      for v in volts[:4]]))
        if speeds_rad_s is not None and len(speeds_rad_s) >= 4:
            self.rec.log(f"plots/motor_speed_rad_s/{sysid}",
                         rr.Scalars([float(w) for w in speeds_rad_s[:4]]))

    def log_link(self, sysid: int, t_s: float, counters: Mapping) -> None:
        from gcs.telemetry.publisher import link_loss

        rr = self.rr
        self._at(t_s)
        c = counters.get("counters", counters) if isinstance(counters, Mapping) else {}
        for d in ("uplink", "downlink"):
            x = c.get(d) if isinstance(c, Mapping) else None
            lat = x.get("latency_ms") if isinstance(x, Mapping) else None
            if isinstance(lat, Mapping) and isinstance(lat.get("p50"), int | float) \
                    and math.isfinite(lat["p50"]):
                self.rec.log(f"plots/link_latency_ms/{sysid}/{d}", rr.Scalars(float(lat["p50"])))
        for d, f in link_loss({"counters": c}).items():
            self.rec.log(f"plots/link_loss/{sysid}/{d}", rr.Scalars(float(f)))

    def log_event(self, sysid: int, t_s: float, text: str) -> None:
        self._at(t_s)
        self.rec.log(f"events/{sysid}", self.rr.TextLog(text))

    def finish(self) -> None:
        """The whole path of every vehicle, then flush."""
        for sysid in list(self._paths):
            if sysid in self._last_t:
                self._at(self._last_t[sysid])
            self._log_path(sysid)
        self.rec.flush()

    def close(self) -> None:
        """:meth:`finish`, then end the output (a file's footer, the web viewer's process)."""
        self.finish()
        self.output.close()


# ---- gcs fly: the telemetry-publisher interface ----------------------------------------------
def actuator_values(msg: Any) -> tuple[int, list[float]] | None:
    """(sysid, actuator[0..7]) of an ACTUATOR_OUTPUT_STATUS (pymavlink message or dict)."""
    if isinstance(msg, Mapping):
        m = msg.get("message", msg)
        if m.get("type", m.get("mavpackettype")) != "ACTUATOR_OUTPUT_STATUS":
            return None
        sysid = (msg.get("header") or {}).get("system_id", 1)
        return int(sysid), [float(x) for x in m.get("actuator", [])]
    get_type = getattr(msg, "get_type", None)
    if get_type is None or get_type() != "ACTUATOR_OUTPUT_STATUS":
        return None
    return int(msg.get_srcSystem()), [float(x) for x in msg.actuator]


class RerunSink:
    """A :class:`RerunLogger` behind the ``TelemetryPublisher`` calls the flight loop makes
    (``publish_state``, ``publish_link``, ``publish_mission``, ``publish_message``), plus
    :meth:`on_tick` (``FlyOptions.on_tick``) for the commanded position.  Link counters are
    logged at most every ``link_period_s`` of the flight's time."""

    def __init__(self, logger: RerunLogger, link_period_s: float = 0.5) -> None:
        self.logger = logger
        self.link_period_s = float(link_period_s)
        self._next_link: dict[int, float] = {}

    # the TelemetryPublisher interface
    def publish_state(self, sysid: int, estimate, *, wind_ned_mps=None, phase=None) -> None:
        e = estimate
        self.logger.log_state(sysid, float(e.t_s), e.position_ned_m, e.euler_rad,
                              e.velocity_ned_mps, wind_ned_mps)

    def publish_state_values(self, sysid: int, *, t_s, position_ned_m, velocity_ned_mps,
                             euler_rad, rates_frd_rad_s, wind_ned_mps=None, phase=None) -> None:
        self.logger.log_state(sysid, float(t_s), position_ned_m, euler_rad, velocity_ned_mps,
                              wind_ned_mps)

    def publish_link(self, sysid: int, counters, *, force: bool = False) -> bool:
        sysid = int(sysid)
        t = self.logger.last_t(sysid)
        if not force and t < self._next_link.get(sysid, -math.inf):
            return False
        self._next_link[sysid] = t + self.link_period_s
        self.logger.log_link(sysid, t, counters() if callable(counters) else counters)
        return True

    def publish_mission(self, sysid: int, phase: str, progress=None, metrics=None,
                        **extra) -> None:
        t = extra.get("t_s", self.logger.last_t(sysid))
        self.logger.log_event(sysid, float(t), f"phase {phase}"
                              + (f" leg {extra['leg_index']}" if "leg_index" in extra else ""))

    def publish_message(self, msg) -> None:
        act = actuator_values(msg)
        if act is not None:
            sysid, values = act
            self.logger.log_actuators(sysid, self.logger.last_t(sysid), values[:4], values[4:8])

    def publish_frame(self, frame: bytes) -> None:
        pass

    def set_params(self, sysid: int, params) -> None:
        pass

    def add_vehicle(self, sysid: int) -> None:
        pass

    def flush(self, timeout_s: float = 2.0) -> bool:
        self.logger.rec.flush()
        return True

    def close(self, timeout_s: float = 2.0) -> None:
        """Called by the flight's end (the telemetry's close): flush, keep the output open
        (``FlyRerun.close`` ends it)."""
        self.logger.finish()

    # FlyOptions.on_tick
    def on_tick(self, station, t_s: float) -> None:
        est = station.last_estimate
        self.logger.log_setpoint(station.config.target_system, t_s,
                                 station.setpoint_position_ned_m,
                                 None if est is None else est.position_ned_m)


class TeePublisher:
    """Each publisher call to both ``first`` (e.g. the zenoh publisher) and ``second``."""

    def __init__(self, first, second) -> None:
        self.first, self.second = first, second

    def _both(name: str):  # noqa: N805 - a method factory
        def call(self, *args, **kwargs):
            out = getattr(self.first, name)(*args, **kwargs)
            getattr(self.second, name)(*args, **kwargs)
            return out
        call.__name__ = name
        return call

    publish_state = _both("publish_state")
    publish_state_values = _both("publish_state_values")
    publish_link = _both("publish_link")
    publish_mission = _both("publish_mission")
    publish_message = _both("publish_message")
    publish_frame = _both("publish_frame")
    set_params = _both("set_params")
    add_vehicle = _both("add_vehicle")
    flush = _both("flush")
    close = _both("close")


@dataclass
class FlyRerun:
    """What ``gcs fly --rerun`` composes: the sink, and how to chain it into the flight."""

    sink: RerunSink
    spec: RerunSpec

    def telemetry(self, publisher):
        """The publisher to give ``FlyOptions.telemetry``: the sink, or both."""
        return self.sink if publisher is None else TeePublisher(publisher, self.sink)

    def on_tick(self, other: Callable | None) -> Callable:
        """``FlyOptions.on_tick`` calling ``other`` (the progress bar) and the sink."""
        sink = self.sink

        def tick(station, t_s: float) -> None:
            if other is not None:
                other(station, t_s)
            sink.on_tick(station, t_s)
        return tick

    def finish(self) -> None:
        """The flight is over: the whole path, flushed (a served viewer stays up)."""
        self.sink.logger.finish()

    def close(self) -> None:
        self.sink.logger.close()


def fly_rerun(spec_text: str, mission_ref) -> FlyRerun:
    """Open the recording of a ``gcs fly --rerun SPEC`` and log the mission's plan."""
    from gcs.ground.mission import load_mission
    from links.clock import RealTimeClock

    spec = RerunSpec.parse(spec_text)
    mission = load_mission(mission_ref)
    size = {}
    try:
        from core.vehicle import load_vehicle

        v = load_vehicle(mission.vehicle_path())
        size = {"arm_length_m": v.arm_length_m, "rotor_radius_m": v.propeller_radius_m}
    except (OSError, ValueError, BadInputError) as exc:
        log.warning("rerun: vehicle size unknown (%s)", exc)
    logger = RerunLogger(open_recording(spec, mission=mission), RealTimeClock().wall_time_s,
                         **size)
    if spec.kind == "serve":
        import sys

        print(f"rerun: web viewer at {web_viewer_url(spec)}", file=sys.stderr, flush=True)
    logger.log_mission(mission)
    return FlyRerun(RerunSink(logger), spec)


# ---- reading a recording back (tests, checks) ----------------------------------------------
def rrd_entity_rows(path: str | Path) -> dict[str, dict[str, int]]:
    """``{entity: {component: rows}}`` of an ``.rrd`` file (entities without the leading
    ``/``), read by Rerun's own reader (``rerun.chunk.RrdReader``); static rows count under
    ``"static:" + component``."""
    rr = import_rerun()
    out: dict[str, dict[str, int]] = {}
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        batch = chunk.to_record_batch()
        comps = [n for n in batch.schema.names
                 if ":" in n and not n.startswith("rerun.") and "RowId" not in n]
        per = out.setdefault(chunk.entity_path.lstrip("/"), {})
        for c in comps:
            col = batch.column(c)
            key = ("static:" if chunk.is_static else "") + c
            per[key] = per.get(key, 0) + (len(col) - col.null_count)
    return out


def rrd_timeline_values(path: str | Path, entity: str, timeline: str = SIM_TIME
                        ) -> np.ndarray:
    """The ``timeline`` values (seconds) of every row of ``entity`` in an ``.rrd``."""
    rr = import_rerun()
    vals: list[float] = []
    for chunk in rr.chunk.RrdReader(str(path)).stream():
        if chunk.entity_path.lstrip("/") != entity.lstrip("/") or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if timeline not in batch.schema.names:
            continue
        import pyarrow as pa

        ns = batch.column(timeline).cast(pa.int64()).to_numpy(zero_copy_only=False)
        vals += (ns / 1e9).tolist()  # durations and timestamps are in nanoseconds
    return np.sort(np.array(vals, float))
