"""The 3-D replay of a flight (the seed's appendix G display) from a run directory's records.

The scene is NED drawn the way people look at it: the plot's axes are east (x), north (y) and
up = −down (z), a right-handed set, so the picture is not mirrored and up is up.  It shows

* the body (arms to the four motors, 1 front in red) and its rotor discs at the flown attitude
  (``truth_roll/pitch/yaw_rad``), and a short thrust axis (body −z);
* the waypoints with their tolerance spheres, the take-off point, the planned legs;
* the path flown so far (``truth_*_m``) and the commanded position (``sp_*_m``);
* the wind (``wind_*_mps``) as an arrow at the vehicle, pointing where the air goes;
* an inset with the time, phase, speed, tilt and the link's loss over the last seconds
  (from the ``link_*_sent/delivered`` counters: ``LOSS_WINDOW_S``).

The axes keep their true metres (the ticks), but a long mission's box is not to scale: each
axis gets at least ``MIN_BOX_FRACTION`` of the longest one, so a 66 m leg at 1 m altitude is
still a 3-D scene.  The body is drawn undistorted on screen and enlarged (the factor is in the
legend: at true size a 0.19 m arm is a pixel in a 66 m scene).  The tolerance spheres are at
true size.

Speed: the camera and the axes do not move, so the static scene is drawn once and every frame
restores it and draws only the moving artists (blitting on the Agg canvas), ~10 frames per
simulated second.  Frames go to a GIF (pillow, one shared palette) and, where ``ffmpeg`` is on
the path, to an MP4 through a pipe.
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from gcs.errors import BadInputError
from gcs.records.rundir import RunDirError, read_columns, read_metrics_json

log = logging.getLogger(__name__)

REPLAY_GIF = "replay.gif"
REPLAY_MP4 = "replay.mp4"
DEFAULT_FPS = 10.0
#: the figure, in pixels (even, for yuv420p video)
DEFAULT_SIZE_PX = (560, 420)
#: each axis of the box is at least this fraction of the longest
MIN_BOX_FRACTION = 0.25
#: the body's arm as drawn, as a fraction of the longest box side
BODY_FRACTION = 0.045
#: the loss shown is over this window of the records: frames still in flight at its two ends
#: (a few, varying) make the figure noisy by about (in-flight spread) / (frames sent in it)
LOSS_WINDOW_S = 3.0
#: motor i's arm direction in FRD (1 front, 2 left, 3 rear, 4 right, as the seed numbers them)
ARMS_FRD = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


class ReplayError(BadInputError):
    """A replay cannot be made from what was given (no records, bad fps, bad output): exit 2."""


# ---- what is drawn, as data -----------------------------------------------------------------
@dataclass(frozen=True)
class WaypointMark:
    ned_m: tuple[float, float, float]
    tolerance_m: float


@dataclass(frozen=True)
class ReplayScene:
    """The static part: the plan and the vehicle's size."""

    title: str
    waypoints: tuple[WaypointMark, ...] = ()
    takeoff_ned_m: tuple[float, float, float] | None = None
    arm_length_m: float = 0.19
    rotor_radius_m: float = 0.16


@dataclass(frozen=True)
class ReplayTrack:
    """The records sampled at the frame times (``t_s``: one frame each)."""

    t_s: np.ndarray                 # (F,)
    position_ned_m: np.ndarray      # (F, 3)
    velocity_ned_mps: np.ndarray    # (F, 3)
    euler_rad: np.ndarray           # (F, 3)
    setpoint_ned_m: np.ndarray      # (F, 3), NaN where none
    wind_ned_mps: np.ndarray        # (F, 3), zeros where none
    phase: tuple[str, ...]          # (F,)
    loss_up: np.ndarray             # (F,) fraction, NaN where unknown
    loss_down: np.ndarray           # (F,)
    path_ned_m: np.ndarray          # (N, 3): every recorded tick
    path_end: np.ndarray            # (F,) int: frame k draws path_ned_m[:path_end[k]]

    @property
    def frames(self) -> int:
        return len(self.t_s)


def _col(cols: Mapping, names: Sequence[str], n: int, fill: float = np.nan) -> np.ndarray:
    out = np.full((n, len(names)), fill, float)
    for i, c in enumerate(names):
        if c in cols:
            out[:, i] = np.asarray(cols[c], float)
    return out


def _ned(prefix: str, unit: str) -> tuple[str, str, str]:
    return (f"{prefix}_north_{unit}", f"{prefix}_east_{unit}", f"{prefix}_down_{unit}")


def frame_times(t_first_s: float, t_last_s: float, fps: float) -> np.ndarray:
    """One frame every ``1/fps`` s of simulated time from the first record to the last."""
    n = int(math.floor((t_last_s - t_first_s) * fps + 1e-9)) + 1
    return t_first_s + np.arange(max(n, 1)) / fps


def _window_loss(sent: np.ndarray, delivered: np.ndarray, t: np.ndarray, at: np.ndarray,
                 k: np.ndarray) -> np.ndarray:
    """Lost fraction of the frames sent in the last ``LOSS_WINDOW_S`` before each frame
    (frames in flight at both ends of the window cancel out on average)."""
    j = np.searchsorted(t, at - LOSS_WINDOW_S, side="left")
    ds = sent[k] - sent[j]
    dd = delivered[k] - delivered[j]
    with np.errstate(invalid="ignore", divide="ignore"):
        loss = np.where(ds > 0, 1.0 - dd / ds, np.nan)
    return np.clip(loss, 0.0, 1.0)


def track_from_columns(cols: Mapping, fps: float = DEFAULT_FPS) -> ReplayTrack:
    """Sample recorded columns (:func:`gcs.records.read_columns`) at ``fps`` frames per s."""
    if not (0 < fps <= 100):
        raise ReplayError(f"--fps must be within (0, 100], got {fps}")
    if "t_s" not in cols or not len(cols["t_s"]):
        raise ReplayError("no records to replay (empty time series)")
    missing = [c for c in (*_ned("truth", "m"), "truth_roll_rad") if c not in cols]
    if missing:
        raise ReplayError(f"the time series has no {', '.join(missing)} column(s)")
    t = np.asarray(cols["t_s"], float)
    n = len(t)
    pos = _col(cols, _ned("truth", "m"), n)
    ok = np.isfinite(pos).all(axis=1)
    at = frame_times(float(t[0]), float(t[-1]), fps)
    # the last record at or before each frame's time
    k = np.clip(np.searchsorted(t, at + 1e-9, side="right") - 1, 0, n - 1)
    wind = np.nan_to_num(_col(cols, _ned("wind", "mps"), n), nan=0.0)
    euler = np.nan_to_num(_col(cols, ("truth_roll_rad", "truth_pitch_rad", "truth_yaw_rad"), n))
    phase = cols.get("phase") or [""] * n
    loss = {}
    for d in ("up", "down"):
        s, dl = f"link_{d}_sent", f"link_{d}_delivered"
        if s in cols and dl in cols:
            loss[d] = _window_loss(np.nan_to_num(np.asarray(cols[s], float)),
                                   np.nan_to_num(np.asarray(cols[dl], float)), t, at, k)
        else:
            loss[d] = np.full(len(at), np.nan)
    return ReplayTrack(
        t_s=at, position_ned_m=np.nan_to_num(pos[k]),
        velocity_ned_mps=np.nan_to_num(_col(cols, _ned("truth_vel", "mps"), n)[k]),
        euler_rad=euler[k], setpoint_ned_m=_col(cols, _ned("sp", "m"), n)[k],
        wind_ned_mps=wind[k], phase=tuple(str(phase[i]) for i in k),
        loss_up=loss["up"], loss_down=loss["down"],
        path_ned_m=np.where(ok[:, None], pos, np.nan), path_end=k + 1,
    )


def scene_for(mission=None, run: Mapping | None = None, vehicle=None) -> ReplayScene:
    """The static scene from a :class:`gcs.mission.Mission` (or none: the path alone) and the
    vehicle's :class:`VehicleParams` (arm length and rotor radius; default the mission's)."""
    run = run or {}
    bits = [str(run.get(k)) for k in ("mission", "controller", "mode", "link")
            if run.get(k) not in (None, "")]
    title = " · ".join(bits) or (mission.name if mission is not None else "flight")
    if mission is None:
        return ReplayScene(title=title)
    if vehicle is None:
        from core.vehicle import load_vehicle

        try:
            vehicle = load_vehicle(mission.vehicle_path())
        except (OSError, ValueError, BadInputError) as exc:
            log.warning("replay: vehicle %s unreadable (%s); default size", mission.vehicle, exc)
    wps = tuple(WaypointMark(tuple(float(x) for x in w.ned_m), float(w.tolerance_m))
                for w in mission.waypoints)
    size = {} if vehicle is None else {"arm_length_m": float(vehicle.arm_length_m),
                                       "rotor_radius_m": float(vehicle.propeller_radius_m)}
    return ReplayScene(title=title, waypoints=wps,
                       takeoff_ned_m=tuple(float(x) for x in mission.takeoff_ned_m), **size)


def load_replay(run_dir: str | Path, fps: float = DEFAULT_FPS, mission=None
                ) -> tuple[ReplayScene, ReplayTrack]:
    """Scene and track of a run directory; the mission is the one ``metrics.json`` names
    (or ``mission``, a Mission or a name/path); without one, the path is drawn alone."""
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise ReplayError(f"{run_dir}: not a run directory")
    try:
        run = read_metrics_json(run_dir)["run"]
    except RunDirError:
        run = {}
    track = track_from_columns(read_columns(run_dir), fps)
    from gcs.ground.mission import Mission, load_mission

    ref = mission if mission is not None else (run.get("mission_path") or run.get("mission"))
    if ref is not None and not isinstance(ref, Mission):
        try:
            ref = load_mission(ref)
        except BadInputError as exc:
            if mission is not None:
                raise
            log.info("replay %s: mission %r not found (%s); path only", run_dir, ref, exc)
            ref = None
    return scene_for(ref, run), track


# ---- geometry -------------------------------------------------------------------------------
def body_to_ned(euler_rad: np.ndarray) -> np.ndarray:
    """Rotation matrices (…, 3, 3) body FRD → earth NED of ZYX Euler angles (roll, pitch, yaw)."""
    e = np.asarray(euler_rad, float)
    cr, sr = np.cos(e[..., 0]), np.sin(e[..., 0])
    cp, sp = np.cos(e[..., 1]), np.sin(e[..., 1])
    cy, sy = np.cos(e[..., 2]), np.sin(e[..., 2])
    r = np.empty(e.shape[:-1] + (3, 3))
    r[..., 0, 0] = cp * cy
    r[..., 0, 1] = sr * sp * cy - cr * sy
    r[..., 0, 2] = cr * sp * cy + sr * sy
    r[..., 1, 0] = cp * sy
    r[..., 1, 1] = sr * sp * sy + cr * cy
    r[..., 1, 2] = cr * sp * sy - sr * cy
    r[..., 2, 0] = -sp
    r[..., 2, 1] = sr * cp
    r[..., 2, 2] = cr * cp
    return r


def ned_to_plot(ned: np.ndarray) -> np.ndarray:
    """NED (…, 3) → the plot's (east, north, up) (…, 3)."""
    ned = np.asarray(ned, float)
    return np.stack([ned[..., 1], ned[..., 0], -ned[..., 2]], axis=-1)


def tilt_deg(euler_rad: np.ndarray) -> np.ndarray:
    """Angle between the body's z axis and the vertical, degrees."""
    e = np.asarray(euler_rad, float)
    return np.degrees(np.arccos(np.clip(np.cos(e[..., 0]) * np.cos(e[..., 1]), -1.0, 1.0)))


def _set3d(line, pts: np.ndarray) -> None:
    """A Line3D's data from (N, 3) points (arrays: matplotlib masks NaNs only in arrays)."""
    pts = np.asarray(pts, float).reshape(-1, 3)
    line.set_data_3d(pts[:, 0].copy(), pts[:, 1].copy(), pts[:, 2].copy())


def _inset_font(size_px: int):
    """matplotlib's own DejaVu Sans Mono (always installed with it) for pillow."""
    from matplotlib import font_manager
    from PIL import ImageFont

    try:
        return ImageFont.truetype(font_manager.findfont("DejaVu Sans Mono"), size_px)
    except OSError:
        return ImageFont.load_default()


def _disc(n: int = 14) -> np.ndarray:
    a = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([np.cos(a), np.sin(a), np.zeros(n)], axis=1)


@dataclass(frozen=True)
class _Box:
    lo: np.ndarray      # (3,) plot coordinates
    span: np.ndarray    # (3,)
    aspect: np.ndarray  # (3,) box sides

    @property
    def per_unit(self) -> np.ndarray:
        """Data metres per box unit, per axis (to draw undistorted shapes)."""
        return self.span / self.aspect


def _box(points_plot: np.ndarray, min_span_m: float) -> _Box:
    p = points_plot[np.isfinite(points_plot).all(axis=1)]
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = np.maximum(hi - lo, min_span_m)
    mid = 0.5 * (lo + hi)
    span = span * 1.12
    lo = mid - span / 2
    aspect = np.maximum(span, MIN_BOX_FRACTION * span.max())
    return _Box(lo, span, aspect / aspect.max())


# ---- drawing --------------------------------------------------------------------------------
class _Renderer:
    """The figure with its static scene drawn once and the moving artists updated per frame."""

    def __init__(self, scene: ReplayScene, track: ReplayTrack, size_px=DEFAULT_SIZE_PX,
                 dpi: int = 80, figure=None) -> None:
        from matplotlib.figure import Figure
        from mpl_toolkits.mplot3d.art3d import Poly3DCollection

        self.scene, self.track = scene, track
        w, h = size_px
        self.fig = figure if figure is not None else Figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        if figure is None:
            from matplotlib.backends.backend_agg import FigureCanvasAgg

            FigureCanvasAgg(self.fig)
        fig = self.fig
        ax = self.ax = fig.add_axes((0.0, 0.0, 1.0, 0.93), projection="3d")
        pts = [ned_to_plot(track.path_ned_m), ned_to_plot(track.setpoint_ned_m)]
        pts += [ned_to_plot(np.array([w.ned_m])) for w in scene.waypoints]
        if scene.takeoff_ned_m is not None:
            pts.append(ned_to_plot(np.array([scene.takeoff_ned_m])))
        box = self.box = _box(np.vstack(pts), min_span_m=2.0)
        ax.set_xlim(box.lo[0], box.lo[0] + box.span[0])
        ax.set_ylim(box.lo[1], box.lo[1] + box.span[1])
        ax.set_zlim(box.lo[2], box.lo[2] + box.span[2])
        ax.set_box_aspect(tuple(box.aspect), zoom=0.95)
        ax.set_xlabel("east m", labelpad=-4, fontsize=8)
        ax.set_ylabel("north m", labelpad=-4, fontsize=8)
        ax.set_zlabel("up m (−down)", labelpad=-4, fontsize=8)
        ax.tick_params(labelsize=7, pad=-2)
        from matplotlib.ticker import MaxNLocator

        for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
            axis.set_major_locator(MaxNLocator(4))
        ax.view_init(elev=34, azim=self._azimuth())
        # static: the plan (take-off → waypoints), waypoints, tolerance spheres, the ground
        plan = [scene.takeoff_ned_m] if scene.takeoff_ned_m is not None else []
        plan += [w.ned_m for w in scene.waypoints]
        if len(plan) >= 2:
            p = ned_to_plot(np.array(plan))
            ax.plot(p[:, 0], p[:, 1], p[:, 2], color="0.55", ls="--", lw=0.8, label="plan")
        if scene.waypoints:
            p = ned_to_plot(np.array([w.ned_m for w in scene.waypoints]))
            ax.scatter(p[:, 0], p[:, 1], p[:, 2], color="tab:purple", marker="D", s=18,
                       depthshade=False, label="waypoints (tolerance spheres)")
            u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 13), np.linspace(0, np.pi, 7))
            for w in scene.waypoints:
                c = ned_to_plot(np.array(w.ned_m))
                r = w.tolerance_m
                ax.plot_wireframe(c[0] + r * np.cos(u) * np.sin(v),
                                  c[1] + r * np.sin(u) * np.sin(v), c[2] + r * np.cos(v),
                                  color="tab:purple", lw=0.4, alpha=0.6)
        self._enlarge = BODY_FRACTION * box.span.max() / max(scene.arm_length_m, 1e-3)
        # moving artists (animated: left out of the static draw)
        kw = {"animated": True}
        (self.path,) = ax.plot([], [], [], color="tab:blue", lw=1.2, label="path flown", **kw)
        (self.setpoint,) = ax.plot([], [], [], color="tab:orange", marker="+", ms=9, mew=1.8,
                                   ls="none", label="commanded position", **kw)
        (self.arms,) = ax.plot([], [], [], color="k", lw=1.6,
                               label=f"body (×{self._enlarge:.0f})", **kw)
        (self.front,) = ax.plot([], [], [], color="tab:red", lw=2.0, **kw)
        (self.thrust,) = ax.plot([], [], [], color="tab:green", lw=1.0, **kw)
        (self.wind,) = ax.plot([], [], [], color="tab:cyan", lw=1.6, label="wind", **kw)
        self.rotors = Poly3DCollection([np.zeros((3, 3))] * 4, animated=True,
                                       facecolors=["tab:red", "0.35", "0.35", "0.35"],
                                       edgecolors="k", linewidths=0.4, alpha=0.45)
        ax.add_collection3d(self.rotors)
        fig.legend(loc="upper right", fontsize=7, frameon=True, framealpha=0.8,
                   bbox_to_anchor=(0.995, 0.93))
        fig.text(0.01, 0.985, scene.title, fontsize=9, va="top", weight="bold")
        self.inset_text = ""
        self._font = _inset_font(11)
        self.moving = [self.path, self.setpoint, self.rotors, self.arms, self.front,
                       self.thrust, self.wind]
        # precomputed per frame: body axes and the wind's scale
        self._rot = body_to_ned(track.euler_rad)
        self._tilt = tilt_deg(track.euler_rad)
        self._speed = np.linalg.norm(track.velocity_ned_mps, axis=1)
        wmax = float(np.linalg.norm(track.wind_ned_mps, axis=1).max()) if track.frames else 0.0
        # the longest wind arrow is 12 % of the box's longest side
        self._wind_scale = 0.12 / wmax if wmax > 0 else 0.0
        self._wind_max = wmax
        self._disc = _disc()
        self._background = None
        self._cell = None

    def _azimuth(self) -> float:
        """Look along the mission's main direction from behind and to its right."""
        pts = [self.scene.takeoff_ned_m] + [w.ned_m for w in self.scene.waypoints] \
            if self.scene.takeoff_ned_m is not None else []
        if len(pts) < 2:
            p = self.track.path_ned_m[np.isfinite(self.track.path_ned_m).all(axis=1)]
            pts = [p[0], p[-1]] if len(p) else []
        if len(pts) < 2:
            return -60.0
        d = np.asarray(pts[-1], float) - np.asarray(pts[0], float)
        if math.hypot(d[0], d[1]) < 1e-6:
            return -60.0
        # plot x = east, y = north; the camera sits behind the direction of travel
        behind = math.degrees(math.atan2(-d[0], -d[1]))
        return behind + 35.0

    def _iso(self, vec_plot: np.ndarray, box_units: float) -> np.ndarray:
        """Plot-frame vectors of length ``box_units`` on screen (undistorted by the box)."""
        return vec_plot * box_units * self.box.per_unit

    def update(self, k: int) -> None:
        tr = self.track
        p_ned = tr.position_ned_m[k]
        c = ned_to_plot(p_ned)
        path = ned_to_plot(tr.path_ned_m[: tr.path_end[k]])
        _set3d(self.path, path)
        _set3d(self.setpoint, ned_to_plot(tr.setpoint_ned_m[k])[None, :])
        rot = self._rot[k]
        arm_units = BODY_FRACTION * self.box.aspect.max()
        arms = ned_to_plot(ARMS_FRD @ rot.T)   # the four arm directions in the plot frame
        tips = c + self._iso(arms, arm_units)
        nan = np.full(3, np.nan)
        seg = np.array([c, tips[1], nan, c, tips[2], nan, c, tips[3]])
        _set3d(self.arms, seg)
        _set3d(self.front, np.array([c, tips[0]]))
        up = ned_to_plot(rot @ np.array([0.0, 0.0, -1.0]))
        top = c + self._iso(up, 0.6 * arm_units)
        _set3d(self.thrust, np.array([c, top]))
        radius_units = arm_units * self.scene.rotor_radius_m / max(self.scene.arm_length_m, 1e-3)
        disc = ned_to_plot((self._disc * radius_units) @ rot.T)  # rotor discs in the body plane
        self.rotors.set_verts([tips[i] + disc * self.box.per_unit for i in range(4)])
        w = ned_to_plot(tr.wind_ned_mps[k])
        wn = float(np.linalg.norm(w))
        if wn > 1e-9 and self._wind_scale > 0:
            start = c + self._iso(np.array([0.0, 0.0, 1.0]), 1.3 * arm_units)
            dvec = self._iso(w / wn, wn * self._wind_scale * self.box.aspect.max())
            end = start + dvec
            back = -dvec * 0.3
            side = np.cross(w / wn, [0.0, 0.0, 1.0])
            side = side if np.linalg.norm(side) > 1e-6 else np.array([1.0, 0.0, 0.0])
            side = self._iso(side / np.linalg.norm(side), 0.3 * np.linalg.norm(dvec
                             / self.box.per_unit))
            h1, h2 = end + back + 0.5 * side, end + back - 0.5 * side
            a = np.array([start, end, nan, h1, end, h2])
            _set3d(self.wind, a)
        else:
            _set3d(self.wind, np.zeros((0, 3)))
        lu, ld = tr.loss_up[k], tr.loss_down[k]
        up = f"{100 * lu:4.1f}%" if np.isfinite(lu) else "  - "
        dn = f"{100 * ld:4.1f}%" if np.isfinite(ld) else "  - "
        loss = f"loss ({LOSS_WINDOW_S:g} s) up {up}  dn {dn}"
        self.inset_text = (
            f"t {tr.t_s[k]:6.2f} s   {tr.phase[k]}\n"
            f"speed {self._speed[k]:5.2f} m/s   tilt {self._tilt[k]:4.1f}°\n"
            f"wind {float(np.linalg.norm(tr.wind_ned_mps[k])):4.1f} m/s\n{loss}")

    def draw_static(self) -> None:
        canvas = self.fig.canvas
        canvas.draw()
        self._background = canvas.copy_from_bbox(self.fig.bbox)

    def draw_frame(self, k: int):
        """Frame ``k`` as a pillow RGB image."""
        from PIL import Image

        canvas = self.fig.canvas
        if self._background is None:
            self.draw_static()
        canvas.restore_region(self._background)
        self.update(k)
        renderer = canvas.get_renderer()
        self.rotors.do_3d_projection()
        for a in self.moving:
            a.draw(renderer)
        w, h = canvas.get_width_height()
        img = Image.frombuffer("RGBA", (w, h), canvas.buffer_rgba(), "raw", "RGBA", 0, 1)
        img = img.convert("RGB")
        self._draw_inset(img)
        return img

    def _draw_inset(self, img) -> None:
        """The inset drawn with pillow (matplotlib's text layout costs 15 ms a frame; this a
        fraction of one).  Monospace: the box is sized from the character cell."""
        from PIL import ImageDraw

        draw = ImageDraw.Draw(img)
        lines = self.inset_text.split("\n")
        if self._cell is None:
            left, top, right, bottom = self._font.getbbox("M")
            self._cell = (self._font.getlength("M"), bottom + 3)
        cw, ch = self._cell
        x0, y0 = 6, int(0.075 * img.height)
        draw.rectangle((x0, y0, x0 + 10 + cw * max(map(len, lines)), y0 + 8 + ch * len(lines)),
                       fill=(255, 255, 255), outline=(170, 170, 170))
        for i, line in enumerate(lines):
            draw.text((x0 + 5, y0 + 4 + i * ch), line, font=self._font, fill=(0, 0, 0))


# ---- writing --------------------------------------------------------------------------------
@dataclass(frozen=True)
class ReplayResult:
    frames: int
    paths: tuple[Path, ...]
    render_s: float       # drawing the frames (wall clock)
    encode_s: float       # GIF quantising and writing (the MP4 encodes in ffmpeg alongside)
    total_s: float


def ffmpeg_path() -> str | None:
    return shutil.which("ffmpeg")


#: the moving artists' colours, and their blends with white (anti-aliasing), in every palette
_ARTIST_COLOURS = ("tab:blue", "tab:orange", "tab:red", "tab:green", "tab:cyan", "k",
                   "tab:purple")


def _gif_palette(rgb0: np.ndarray):
    """One palette for every frame: the moving artists' colours (and their blends with white
    and grey), then the first frame's most used colours."""
    from matplotlib.colors import to_rgb
    from PIL import Image

    fixed = []
    for c in _ARTIST_COLOURS:
        rgb = np.array(to_rgb(c))
        for f in (1.0, 0.75, 0.5, 0.25):
            fixed.append(f * rgb + (1 - f) * 1.0)
        fixed.append(0.5 * rgb + 0.5 * 0.35)  # over a rotor disc
    fixed = (np.array(fixed) * 255).round().astype(np.uint8)
    first = Image.fromarray(rgb0).quantize(colors=256 - len(fixed),
                                           method=Image.Quantize.MEDIANCUT,
                                           dither=Image.Dither.NONE)
    rest = np.array(first.getpalette()[: 3 * (256 - len(fixed))], np.uint8).reshape(-1, 3)
    pal = np.vstack([fixed, rest])[:256]
    img = Image.new("P", (1, 1))
    img.putpalette(pal.ravel().tolist())
    return img


def render_replay(scene: ReplayScene, track: ReplayTrack, gif: str | Path | None,
                  mp4: str | Path | None = None, fps: float = DEFAULT_FPS,
                  size_px: tuple[int, int] = DEFAULT_SIZE_PX) -> ReplayResult:
    """Draw every frame of ``track``; write the GIF (and the MP4 when asked and ffmpeg is
    present).  Files are written beside their target and renamed at the end, so a reader
    never sees half a replay."""
    from PIL import Image

    t_start = time.perf_counter()
    if gif is None and mp4 is None:
        raise ReplayError("replay: nothing to write (no GIF and no MP4 path)")
    r = _Renderer(scene, track, size_px)
    w, h = (int(round(v)) for v in r.fig.canvas.get_width_height())
    enc = None
    mp4_tmp = None
    if mp4 is not None:
        exe = ffmpeg_path()
        if exe is None:
            log.info("replay: no ffmpeg on the path; %s not written", mp4)
            mp4 = None
        else:
            mp4 = Path(mp4)
            mp4_tmp = mp4.with_name(mp4.name + ".part")
            enc = subprocess.Popen(
                [exe, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24",
                 "-s", f"{w}x{h}", "-r", f"{fps:g}", "-i", "-", "-an", "-c:v", "libx264",
                 "-preset", "veryfast", "-pix_fmt", "yuv420p", "-f", "mp4", str(mp4_tmp)],
                stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    images = []
    palette = None
    render_s = encode_s = 0.0
    try:
        for k in range(track.frames):
            t0 = time.perf_counter()
            img = r.draw_frame(k)
            t1 = time.perf_counter()
            render_s += t1 - t0
            if enc is not None:
                enc.stdin.write(img.tobytes())
            if gif is not None:
                if palette is None:
                    palette = _gif_palette(np.asarray(img))
                images.append(img.quantize(palette=palette, dither=Image.Dither.NONE))
            encode_s += time.perf_counter() - t1
        paths = []
        if gif is not None:
            t0 = time.perf_counter()
            gif = Path(gif)
            tmp = gif.with_name(gif.name + ".part")
            images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:],
                           duration=int(round(1000 / fps)), loop=0, optimize=False)
            os.replace(tmp, gif)
            paths.append(gif)
            encode_s += time.perf_counter() - t0
        if enc is not None:
            enc.stdin.close()
            err = enc.stderr.read().decode(errors="replace").strip()
            if enc.wait() != 0:
                raise ReplayError(f"ffmpeg failed writing {mp4}: {err.splitlines()[-1:]}")
            os.replace(mp4_tmp, mp4)
            paths.append(mp4)
            enc = None
    except OSError as exc:
        raise ReplayError(f"replay: cannot write: {exc.strerror or exc}") from None
    finally:
        if enc is not None:  # an error on the way: stop ffmpeg, leave no partial file
            enc.kill()
            enc.wait()
            if mp4_tmp is not None and mp4_tmp.exists():
                mp4_tmp.unlink()
    return ReplayResult(track.frames, tuple(paths), render_s, encode_s,
                        time.perf_counter() - t_start)


def write_replay(run_dir: str | Path, out: str | Path | None = None, fps: float = DEFAULT_FPS,
                 mp4: bool = True, mission=None) -> ReplayResult:
    """``DIR/replay.gif`` (and ``DIR/replay.mp4`` with ffmpeg) from a run directory.

    ``out`` names the file instead: ``X.gif`` or ``X.mp4`` (the MP4 needs ffmpeg)."""
    run_dir = Path(run_dir)
    scene, track = load_replay(run_dir, fps, mission)
    if out is None:
        return render_replay(scene, track, run_dir / REPLAY_GIF,
                             run_dir / REPLAY_MP4 if mp4 else None, fps)
    out = Path(out)
    if out.suffix.lower() == ".gif":
        return render_replay(scene, track, out, None, fps)
    if out.suffix.lower() == ".mp4":
        if ffmpeg_path() is None:
            raise ReplayError(f"--out {out}: an MP4 needs ffmpeg, which is not on the path")
        return render_replay(scene, track, None, out, fps)
    raise ReplayError(f"--out {out}: give a .gif or .mp4 file")


def read_gif_frames(path: str | Path) -> list[np.ndarray]:
    """Every frame of a GIF as an (H, W, 3) array (for tests and checks)."""
    from PIL import Image, ImageSequence

    with Image.open(path) as im:
        return [np.asarray(f.convert("RGB")) for f in ImageSequence.Iterator(im)]


# ---- a detached child for ``gcs fly`` -------------------------------------------------------
def start_replay_process(run_dir: str | Path, fps: float = DEFAULT_FPS,
                         mission_path: str | Path | None = None) -> subprocess.Popen:
    """Render ``run_dir``'s replay in a child process (``python -m gcs.viz.cli``), so the
    flight's process need not wait for it; ``.wait()`` on the result to wait."""
    import sys

    cmd = [sys.executable, "-m", "gcs.viz.cli", str(run_dir), "--fps", f"{fps:g}"]
    if mission_path is not None:
        cmd += ["--mission", str(mission_path)]
    log_path = Path(run_dir) / "replay.log"
    with open(log_path, "wb") as log_file:
        return subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=log_file,
                                stderr=subprocess.STDOUT, start_new_session=True)


# ---- benchmark ------------------------------------------------------------------------------
def bench_replay(run_dir: str | Path, repeats: int = 3, out_dir: str | Path | None = None
                 ) -> dict:
    """Medians over ``repeats`` of writing a run's replay: GIF alone, GIF + MP4, and the
    child process ``gcs fly`` starts (interpreter start-up and imports included); seconds.
    docs/VIEW.md has the command and the figures."""
    import statistics
    import sys
    import tempfile

    run_dir = Path(run_dir)
    out = Path(out_dir) if out_dir is not None else Path(tempfile.mkdtemp(prefix="replay-"))
    scene, track = load_replay(run_dir)
    res: dict[str, list[float]] = {k: [] for k in (
        "gif_render_s", "gif_encode_s", "gif_total_s", "gif_mp4_total_s", "child_process_s")}
    for _ in range(repeats):
        r = render_replay(scene, track, out / REPLAY_GIF)
        res["gif_render_s"].append(r.render_s)
        res["gif_encode_s"].append(r.encode_s)
        res["gif_total_s"].append(r.total_s)
        if ffmpeg_path() is not None:
            res["gif_mp4_total_s"].append(
                render_replay(scene, track, out / REPLAY_GIF, out / REPLAY_MP4).total_s)
        copy = out / "run"
        copy.mkdir(exist_ok=True)
        for name in ("timeseries.csv", "metrics.json"):
            if (run_dir / name).is_file():
                shutil.copy(run_dir / name, copy / name)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "gcs.viz.cli", str(copy)], check=True,
                       stdout=subprocess.DEVNULL)
        res["child_process_s"].append(time.perf_counter() - t0)
    summary = {k: statistics.median(v) for k, v in res.items() if v}
    summary.update(frames=track.frames, sim_time_s=float(track.t_s[-1] - track.t_s[0]),
                   size_px=list(DEFAULT_SIZE_PX), repeats=repeats)
    return summary
