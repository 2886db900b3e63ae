"""``gcs eval``: the fuzzy-neural controller's evaluation suite (``make eval``).

Flies, under the lockstep clock with the full plant, sensor noise on and each mission's link
(``usb-radio-20ms``), ``offboard-motors`` unless stated: the seven chapter 8 missions and the
four appendix E missions with ``fnn``, ``fnn-static`` and ``pid``; the robustness cases (20 %
heavier, one motor at 90 % thrust, an 8.5 m/s steady crosswind) and the latency cases (60 ms
round trip offboard-motors, 200 ms offboard-attitude) with ``fnn``.  Each flight is
``gcs.flight.fly(FlyOptions(...))`` -- the same function ``gcs fly --lockstep --json`` calls.
Writes the table and the targets' verdicts to ``docs/RESULTS.md`` (the FNN section) and the raw
metrics to a JSON file next to it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

from core.modes import ControllerName

CHAPTER_8 = ("thesis-no-wind", "thesis-constant-headwind", "thesis-constant-tailwind",
             "thesis-constant-crosswind", "thesis-gusty-headwind", "thesis-gusty-tailwind",
             "thesis-gusty-crosswind")
APPENDIX_E = ("thesis-15mps-no-wind", "thesis-15mps-headwind", "thesis-15mps-tailwind",
              "thesis-15mps-crosswind")
CONTROLLERS = (ControllerName.FNN, ControllerName.FNN_STATIC, ControllerName.PID)
FIELDS = ("cross_track_rms_m", "cross_track_max_m", "along_track_rms_m", "altitude_max_dev_m",
          "speed_rms_error_mps", "arrival_error_m", "arrival_time_s")
#: the gusty missions and the error on the axis their gusts act along (``axis_ned`` of the
#: mission's gust against its leg, north): along-track for head- and tailwind gusts, cross-track
#: for the crosswind's
GUSTY = (("thesis-gusty-headwind", "along_track_rms_m"),
         ("thesis-gusty-tailwind", "along_track_rms_m"),
         ("thesis-gusty-crosswind", "cross_track_rms_m"))
#: (name, FlyOptions overrides)
EXTRA_CASES = (
    ("mass x1.2, thesis-constant-crosswind", "thesis-constant-crosswind", {"mass_scale": 1.2}),
    ("motor 1 at 90 %, thesis-constant-crosswind", "thesis-constant-crosswind",
     {"motor_thrust_factor": (0.9, 1.0, 1.0, 1.0)}),
    ("8.5 m/s steady crosswind, thesis-no-wind", "thesis-no-wind",
     {"extra_wind_ned_mps": (0.0, 8.5, 0.0)}),
    ("60 ms round trip, offboard-motors, thesis-constant-crosswind",
     "thesis-constant-crosswind", {"latency_ms": 60.0}),
    ("200 ms round trip, offboard-attitude (FNN attitude loop on board), "
     "thesis-constant-crosswind",
     "thesis-constant-crosswind", {"latency_ms": 200.0, "mode": "offboard-attitude",
                                   "onboard": "fnn"}),
    ("100 ms round trip, offboard-attitude (FNN attitude loop on board), "
     "thesis-constant-crosswind",
     "thesis-constant-crosswind", {"latency_ms": 100.0, "mode": "offboard-attitude",
                                   "onboard": "fnn"}),
    ("200 ms round trip, offboard-attitude (PID attitude loop on board), "
     "thesis-constant-crosswind",
     "thesis-constant-crosswind", {"latency_ms": 200.0, "mode": "offboard-attitude",
                                   "onboard": "pid"}),
)


def fly_metrics(mission: str, controller: str, **overrides) -> dict:
    from gcs.flight import FlyOptions, fly

    return fly(FlyOptions(mission=mission, controller=controller, write_records=False,
                          **overrides)).metrics


def run_suite(controllers=CONTROLLERS, missions=CHAPTER_8 + APPENDIX_E, extra=EXTRA_CASES,
              progress: Callable[[str], None] | None = None) -> dict:
    results: dict = {"missions": {}, "extra": {}}
    for m in missions:
        for c in controllers:
            if progress:
                progress(f"{m} / {c}")
            results["missions"].setdefault(m, {})[c] = fly_metrics(m, c)
    for name, m, kw in extra:
        if progress:
            progress(name)
        results["extra"][name] = {"mission": m, "options": {k: list(v) if isinstance(v, tuple)
                                                            else v for k, v in kw.items()},
                                  "fnn": fly_metrics(m, "fnn", **kw)}
    return results


def _f(v, nd=4) -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def verdicts(results: dict) -> list[tuple[str, bool, str]]:
    """The brief's targets, each (what, met, measured)."""
    out = []
    ms = results["missions"]
    base_time = ms.get("thesis-no-wind", {}).get("fnn", {}).get("arrival_time_s")
    for m in CHAPTER_8 + APPENDIX_E:
        if m not in ms:
            continue
        r = ms[m]["fnn"]
        ok = bool(r["completed"]) and not r["crashed"]
        out.append((f"{m}: fnn completed, not crashed", ok,
                    f"completed={r['completed']} crashed={r['crashed']}"))
    limits = {"cross_track_max_m": 0.10, "cross_track_rms_m": 0.03, "altitude_max_dev_m": 0.10,
              "speed_rms_error_mps": 0.15, "arrival_error_m": 0.10}
    for m in CHAPTER_8:
        if m not in ms:
            continue
        r = ms[m]["fnn"]
        bad = [f"{k}={_f(r.get(k))}" for k, lim in limits.items()
               if r.get(k) is None or r[k] > lim]
        if base_time is not None and (r.get("arrival_time_s") is None
                                      or r["arrival_time_s"] > base_time + 0.5):
            bad.append(f"arrival_time_s={_f(r.get('arrival_time_s'))}")
        out.append((f"{m}: chapter 8 accuracy targets", not bad,
                    "all within" if not bad else ", ".join(bad)))
    windy = [m for m in CHAPTER_8 if m != "thesis-no-wind" and m in ms]
    if windy:
        f = sum(ms[m]["fnn"]["cross_track_rms_m"] for m in windy) / len(windy)
        p = sum(ms[m]["pid"]["cross_track_rms_m"] for m in windy) / len(windy)
        out.append(("mean cross_track_rms_m over the six windy missions: fnn <= 0.8 x pid",
                    f <= 0.8 * p, f"fnn {f:.4f} m, pid {p:.4f} m, ratio {f / p:.2f}"))
    for m in CHAPTER_8 + APPENDIX_E:
        if m not in ms:
            continue
        worse = []
        for k in ("cross_track_rms_m", "cross_track_max_m", "altitude_max_dev_m",
                  "speed_rms_error_mps", "arrival_error_m"):
            fv, pv = ms[m]["fnn"].get(k), ms[m]["pid"].get(k)
            # 1 mm / 1 mm/s floor: both at numerical noise is not "worse"
            if fv is not None and pv is not None and fv > 1.1 * pv + 1e-3:
                worse.append(f"{k} {fv:.4f} vs {pv:.4f}")
        out.append((f"{m}: fnn not more than 10 % worse than pid (1 mm floor)", not worse,
                    "none worse" if not worse else "; ".join(worse)))
    for m, key in GUSTY:
        if m in ms:
            a, s = ms[m]["fnn"].get(key), ms[m]["fnn-static"].get(key)
            ok = a is not None and s is not None and a < s
            out.append((f"{m}: fnn (adapting) beats fnn-static on {key} (the gusts' axis)", ok,
                        f"fnn {_f(a, 5)} vs fnn-static {_f(s, 5)}"))
    for name, e in results["extra"].items():
        r = e["fnn"]
        ok = bool(r["completed"]) and not r["crashed"]
        detail = f"completed={r['completed']} crashed={r['crashed']} " \
                 f"cross_track_rms_m={_f(r.get('cross_track_rms_m'))}"
        if name.startswith("8.5 m/s"):
            ok = ok and r.get("cross_track_rms_m") is not None and r["cross_track_rms_m"] <= 0.085
            name = name + " (rms <= 0.085)"
        out.append((f"{name}: completes", ok, detail))
    return out


def results_markdown(results: dict, command: str) -> str:
    lines = ["## Fuzzy-neural controller (FNN) vs PID", "",
             "**Superseded by the Ablation section above (issue 11)**: here `pid` is the "
             "rule-designed cascade (phase margins ≥ 45°) against a teacher tuned on these very "
             "missions (attitude phase margin 19.8° at 40 ms), and the robustness cases below "
             "told the controllers the scaled mass (fixed since: controllers get the nominal "
             "vehicle). "
             "Produced by `" + command + "` (`gcs.studies.eval_fnn.run_suite`): lockstep, "
             "full plant, "
             "sensor noise on, each mission's link (`usb-radio-20ms`), `offboard-motors`, seed 0; "
             "every flight is `gcs.flight.fly(FlyOptions(mission, controller, "
             "write_records=False))`, i.e. `gcs fly MISSION --controller C --lockstep --json`.",
             "", "### Missions", "",
             "| mission | controller | done | crashed | " + " | ".join(FIELDS) + " |",
             "|---|---|---|---|" + "---|" * len(FIELDS)]
    for m, per in results["missions"].items():
        for c, r in per.items():
            lines.append(f"| {m} | {c} | {_f(r['completed'])} | {_f(r['crashed'])} | "
                         + " | ".join(_f(r.get(k)) for k in FIELDS) + " |")
    lines += ["", "### Robustness and latency (fnn, no retraining)", "",
              "| case | done | crashed | " + " | ".join(FIELDS) + " |",
              "|---|---|---|" + "---|" * len(FIELDS)]
    for name, e in results["extra"].items():
        r = e["fnn"]
        lines.append(f"| {name} | {_f(r['completed'])} | {_f(r['crashed'])} | "
                     + " | ".join(_f(r.get(k)) for k in FIELDS) + " |")
    lines += ["", "### Targets", "", "| target | met | measured |", "|---|---|---|"]
    for what, ok, detail in verdicts(results):
        lines.append(f"| {what} | {'yes' if ok else '**no**'} | {detail} |")
    return "\n".join(lines) + "\n"


def replace_section(text: str, head: str, section: str, *, new_at_top: bool = False) -> str:
    """``text`` (a Markdown document) with its ``head`` section (up to the next ``## ``)
    replaced by ``section``; a document without one gets it after the title
    (``new_at_top``) or at the end."""
    if head in text:
        before, rest = text.split(head, 1)
        nxt = rest.find("\n## ")
        after = rest[nxt + 1:] if nxt >= 0 else ""
        return before + section + ("\n" + after if after else "")
    if new_at_top:
        title, sep, rest = text.partition("\n## ")
        return title.rstrip("\n") + "\n\n" + section + ("\n## " + rest if sep else "")
    return text.rstrip("\n") + "\n\n" + section


def write_results(results: dict, path: Path, command: str) -> None:
    """Replace (or append) the FNN section of ``path``, keeping other sections."""
    text = path.read_text() if path.is_file() else "# Results\n\n"
    text = replace_section(text, "## Fuzzy-neural controller (FNN) vs PID",
                           results_markdown(results, command))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
