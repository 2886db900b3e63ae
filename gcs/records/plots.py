"""Plots of one flight in the seed's chapter 8 layout (matplotlib, Agg backend).

``flight.png`` has the four panels of figures 8-2, 8-5, …: (a) vehicle and wind speeds,
(b) roll and pitch angles, (c) north (x) and (d) east (y) displacement against the planned path.
``motors.png`` shows the four rotor speeds (figures 8-3, 8-6, …), over the whole flight and
zoomed from the first leg on, where the differences between motors 1 and 3 (pitch) and 2 and
4 (roll) are a few rad/s.  Time is seconds from the
start of the first leg (negative during take-off and hover), like the seed's flight time.

The planned path is the recorded set-point (``sp_north_m`` …) when the log has one, and the
mission's straight legs flown at constant ``speed_mps`` from the first leg's start otherwise.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gcs.ground.mission import Mission  # noqa: E402
from gcs.records.metrics import FlightLog  # noqa: E402

FLIGHT_PNG = "flight.png"
MOTORS_PNG = "motors.png"
PLOT_FILES = (FLIGHT_PNG, MOTORS_PNG)


def planned_position_ned_m(mission: Mission, t_leg_s: np.ndarray) -> np.ndarray:
    """The plan at constant speed: hover point before the first leg, then each leg at its
    ``speed_mps`` followed by its waypoint's ``hold_s``, staying at the last waypoint."""
    t_leg_s = np.asarray(t_leg_s, float)
    out = np.tile(mission.takeoff_ned_m, (len(t_leg_s), 1))
    t_start = 0.0
    for leg, wp in zip(mission.legs(), mission.waypoints, strict=True):
        dur = leg.length_m / leg.speed_mps
        frac = np.clip((t_leg_s - t_start) / dur, 0.0, 1.0)[:, None]
        sel = t_leg_s >= t_start
        out[sel] = (leg.start_ned_m + frac * (leg.end_ned_m - leg.start_ned_m))[sel]
        t_start += dur + wp.hold_s
    return out


def _planned(log: FlightLog, mission: Mission, t_rel: np.ndarray) -> tuple[np.ndarray, str]:
    sp = log.columns.get("setpoint_position_ned_m") if log.columns else None
    if sp is not None and np.isfinite(np.asarray(sp, float)).any():
        return np.asarray(sp, float), "commanded (set-point)"
    return planned_position_ned_m(mission, t_rel), "planned"


def plot_flight(log: FlightLog, mission: Mission, out_dir: str | Path,
                title: str | None = None) -> list[Path]:
    """Write ``flight.png`` and ``motors.png`` into ``out_dir``; returns their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    t0 = log.first_leg_start_s if math.isfinite(log.first_leg_start_s) else 0.0
    t = np.asarray(log.t_s, float) - t0
    title = title or mission.name
    vel = np.asarray(log.truth_velocity_ned_mps, float)
    speed = np.linalg.norm(vel, axis=1)
    euler_deg = np.degrees(np.asarray(log.truth_euler_rad, float))
    pos = np.asarray(log.truth_position_ned_m, float)
    plan, plan_label = _planned(log, mission, t)

    fig, axes = plt.subplots(2, 2, figsize=(12, 8))
    # fixed margins: constrained_layout costs more than the drawing
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.07, top=0.92, wspace=0.2, hspace=0.32)
    (ax_a, ax_b), (ax_c, ax_d) = axes
    ax_a.plot(t, speed, label="quad-rotor speed", color="tab:blue")
    if log.wind_ned_mps is not None:
        wind = np.asarray(log.wind_ned_mps, float)
        ax_a.plot(t, np.linalg.norm(wind, axis=1), label="wind speed", color="tab:orange")
    for i, speed_mps in enumerate(sorted({wp.speed_mps for wp in mission.waypoints})):
        ax_a.axhline(speed_mps, color="grey", lw=0.8, ls="--",
                     label="commanded speed" if i == 0 else None)
    ax_a.set(title="(a) Quad-rotor and wind speeds", xlabel="time from first leg, s",
             ylabel="speed, m/s")
    ax_b.plot(t, euler_deg[:, 0], label="roll", color="tab:green")
    ax_b.plot(t, euler_deg[:, 1], label="pitch", color="tab:red")
    ax_b.axhline(mission.max_tilt_deg, color="grey", lw=0.8, ls=":")
    ax_b.axhline(-mission.max_tilt_deg, color="grey", lw=0.8, ls=":", label="tilt limit")
    ax_b.set(title="(b) Roll and pitch angles", xlabel="time from first leg, s",
             ylabel="angle, deg")
    ax_c.plot(t, plan[:, 0], label=plan_label, color="grey", ls="--")
    ax_c.plot(t, pos[:, 0], label="actual", color="tab:blue")
    ax_c.set(title="(c) X (north) displacement", xlabel="time from first leg, s",
             ylabel="north, m")
    ax_d.plot(t, plan[:, 1], label=plan_label, color="grey", ls="--")
    ax_d.plot(t, pos[:, 1], label="actual", color="tab:blue")
    span = max(0.05, float(np.nanmax(np.abs(pos[:, 1] - plan[:, 1]))) * 1.3) if len(t) else 1
    mid = float(np.nanmean(plan[:, 1])) if len(t) else 0.0
    ax_d.set_ylim(mid - span, mid + span)
    ax_d.set(title="(d) Y (east) displacement", xlabel="time from first leg, s",
             ylabel="east, m")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
        ax.axvline(0.0, color="k", lw=0.6, alpha=0.5)
        ax.legend(loc="best", fontsize=8)
    fig.suptitle(title)
    flight = out_dir / FLIGHT_PNG
    _save(fig, flight)

    fig, (ax, zoom) = plt.subplots(2, 1, figsize=(10, 7.5))
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.07, top=0.95, hspace=0.3)
    styles = ("-", "--", "-.", ":")
    names = ("1 front", "2 left", "3 rear", "4 right")
    if log.motor_speed_rad_s is not None and len(t):
        w = np.asarray(log.motor_speed_rad_s, float)
        legs = t >= 0.0
        for i, name in enumerate(names):
            ax.plot(t, w[:, i], ls=styles[i], label=f"motor {name}")
            zoom.plot(t[legs], w[legs, i], ls=styles[i], label=f"motor {name}")
        if legs.any():
            lo, hi = np.nanmin(w[legs]), np.nanmax(w[legs])
            pad = max(0.5, 0.1 * (hi - lo))
            zoom.set_ylim(lo - pad, hi + pad)
    else:
        for a in (ax, zoom):
            a.text(0.5, 0.5, "no motor speeds recorded", ha="center", transform=a.transAxes)
    ax.set(title=f"Speeds of the four motors — {title}", xlabel="time from first leg, s",
           ylabel="rotor speed, rad/s")
    zoom.set(title="from the first leg on (zoomed)", xlabel="time from first leg, s",
             ylabel="rotor speed, rad/s")
    for a in (ax, zoom):
        a.grid(True, alpha=0.3)
        a.axvline(0.0, color="k", lw=0.6, alpha=0.5)
        if a.get_legend_handles_labels()[0]:  # no motor speeds (an external vehicle): none
            a.legend(loc="best", fontsize=8)
    motors = out_dir / MOTORS_PNG
    _save(fig, motors)
    return [flight, motors]


def _save(fig, path: Path) -> None:
    """Write the PNG whole or not at all (a reader never sees half a file)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fig.savefig(tmp, dpi=100, format="png")
        os.replace(tmp, path)
    finally:
        plt.close(fig)
        tmp.unlink(missing_ok=True)
