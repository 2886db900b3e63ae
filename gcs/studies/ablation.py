"""``gcs eval``: the ablation of issue 11 -- does the fuzzy-neural controller earn its place?

Controllers ``pid`` (designed by rule), ``pid-tuned`` (the same cascade, tuned in closed loop by
``gcs train``), ``teacher`` (the networks' imitation target, ``configs/fnn/controller.yaml``,
flown directly), ``fnn-static`` (the shipped networks, no adaptation) and ``fnn`` (with the
Table 7-1 adaptation), in both modes, on every evaluation mission (the seed thesis's 11 and the
test missions ``configs/missions/test-*.yaml``, none of them tuned on), over ``seeds`` run
seeds; the robustness cases (unknown mass x1.3, motor 1 at 80 %, an 8.5 m/s crosswind, gusts
sigma 1.5 m/s) for every controller; each controller's linear margins at the nominal 40 ms round
trip and its measured latency limit (the largest round trip of a grid at which
thesis-constant-crosswind completes without a crash, the grid walked upwards until the first
failure).  Every flight is ``gcs.flight.run.fly(FlyOptions(...))``: lockstep, full plant,
sensor noise, the mission's link (``usb-radio-20ms``).  Writes a section of
``docs/RESULTS.md`` and the raw numbers next to it (``RESULTS.ablation.json``).
"""

from __future__ import annotations

import json
import math
import tempfile
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from gcs.studies.eval_fnn import APPENDIX_E, CHAPTER_8, replace_section

CONTROLLERS = ("pid", "pid-tuned", "teacher", "fnn-static", "fnn", "fnn-imitation-static",
               "fnn-imitation")
#: ``fnn`` / ``fnn-static`` fly the shipped default, the closed-loop-trained networks
#: (``gcs train``); ``fnn-imitation*`` the networks imitating the teacher (the training's
#: start, the default before session 5), flown from their weights file


def controller_options(label: str) -> tuple[str, dict]:
    """A row of the ablation -> (``--controller``, FlyOptions overrides)."""
    if label.startswith("fnn-imitation"):
        from fnn.flight import IMITATION_WEIGHTS

        return label.replace("-imitation", ""), {"controller_file": IMITATION_WEIGHTS}
    return label, {}
MODES = ("offboard-motors", "offboard-attitude")
BASELINE = "pid-tuned"
KEEP = ("completed", "crashed", "cross_track_rms_m", "along_track_rms_m", "altitude_rms_m",
        "cross_track_max_m", "max_tilt_deg")
#: the round trips (ms) walked upwards for the latency limit, per mode
LATENCY_GRID_MS = {"offboard-motors": (40, 60, 75, 90, 110, 130, 160),
                   "offboard-attitude": (100, 150, 200, 250, 300, 350)}
ROBUSTNESS = (
    ("unknown mass x1.3", "thesis-constant-crosswind", {"mass_scale": 1.3}),
    ("motor 1 at 80 %", "thesis-constant-crosswind",
     {"motor_thrust_factor": (0.8, 1.0, 1.0, 1.0)}),
    ("8.5 m/s crosswind", "thesis-no-wind", {"extra_wind_ned_mps": (0.0, 8.5, 0.0)}),
    ("gusts sigma 1.5 m/s", "gusty-sigma-1.5", {}),
)


def test_mission_names() -> list[str]:
    from core.resources import config_names

    return sorted(n for n in config_names("missions") if n.startswith("test-"))


def evaluation_missions() -> list[str]:
    return list(CHAPTER_8 + APPENDIX_E) + test_mission_names()


def windy(mission: str) -> bool:
    from gcs.ground.mission import load_mission

    m = load_mission(mission)
    w = m.wind
    return bool(any(w.steady_ned_mps) or any(any(e.steady_ned_mps) for e in w.events)
                or w.gust is not None)


def _gusty_mission(directory: Path) -> Path:
    """thesis-gusty-crosswind with gusts of sigma 1.5 m/s (clipped at 1 sigma) about its 1 m/s."""
    import yaml

    from core.resources import config_path

    data = yaml.safe_load(config_path("missions", "thesis-gusty-crosswind.yaml").read_text())
    data["name"] = "gusty-sigma-1.5"
    data["wind"]["gust"]["sigma_mps"] = 1.5
    p = directory / "gusty-sigma-1.5.yaml"
    p.write_text(yaml.safe_dump(data, sort_keys=False))
    return p


def _fly(job: tuple) -> tuple[tuple, dict]:
    mission, label, mode, seed, overrides = job
    from gcs.flight.options import FlyOptions
    from gcs.flight.run import fly

    controller, kw = controller_options(label)
    kw.update(dict(overrides))
    m = fly(FlyOptions(mission=mission, controller=controller, mode=mode, seed=seed,
                       write_records=False, **kw)).metrics
    return job, {k: m.get(k) for k in KEEP}


def _latency_limit(job: tuple) -> tuple[tuple, dict]:
    controller, mode = job
    limit, flown = None, {}
    for ms in LATENCY_GRID_MS[mode]:
        _, r = _fly(("thesis-constant-crosswind", controller, mode, 0, (("latency_ms", ms),)))
        flown[ms] = r
        if not r["completed"] or r["crashed"]:
            break
        limit = ms
    return job, {"limit_ms": limit, "flown": flown}


def _map(fn, jobs, workers: int, progress):
    if workers <= 1:
        for j in jobs:
            out = fn(j)
            if progress:
                progress(out[0])
            yield out
        return
    with ProcessPoolExecutor(max_workers=workers) as ex:
        for out in ex.map(fn, jobs, chunksize=1):
            if progress:
                progress(out[0])
            yield out


def controller_margins() -> dict[str, dict[str, dict[str, float]]]:
    """``{controller: {mode: {loop: PM deg}}}`` at the nominal 40 ms round trip."""
    from core.vehicle import load_vehicle
    from fnn.adaptation import AdaptationConfig
    from fnn.flight import DEFAULT_WEIGHTS, IMITATION_WEIGHTS, load_weights
    from fnn.hierarchy import load_config
    from fnn.pid import DEFAULT_TUNED_PID_CONFIG, load_pid_config
    from fnn.tuning import fnn_margins, pid_margins, surface_gains, surface_margins

    params = load_vehicle()
    cfg = load_config()
    out = {"pid": pid_margins(load_pid_config(), params)}
    if DEFAULT_TUNED_PID_CONFIG.is_file():
        out["pid-tuned"] = pid_margins(load_pid_config(DEFAULT_TUNED_PID_CONFIG), params)
    out["teacher"] = surface_margins(surface_gains(cfg), cfg, params)
    # the adaptive rows over the integral weights' box (what the adaptation can reach)
    adaptation = AdaptationConfig.from_dict(cfg.adaptation)
    groups, _ = load_weights(DEFAULT_WEIGHTS)
    out["fnn-static"] = fnn_margins(groups, cfg, params)
    out["fnn"] = fnn_margins(groups, cfg, params, adaptation=adaptation)
    groups = load_weights(IMITATION_WEIGHTS)[0]
    out["fnn-imitation-static"] = fnn_margins(groups, cfg, params)
    out["fnn-imitation"] = fnn_margins(groups, cfg, params, adaptation=adaptation)
    return out


def run_ablation(seeds: int = 5, controllers=CONTROLLERS, modes=MODES, missions=None,
                 workers: int = 1, robustness: bool = True, latency: bool = True,
                 progress: Callable[[tuple], None] | None = None,
                 latency_modes=None) -> dict:
    missions = list(missions) if missions is not None else evaluation_missions()
    with tempfile.TemporaryDirectory() as tmp:
        gusty = str(_gusty_mission(Path(tmp)))
        jobs = [(m, c, mode, s, ()) for mode in modes for m in missions for c in controllers
                for s in range(seeds)]
        flights: dict = {}
        for (m, c, mode, s, _), r in _map(_fly, jobs, workers, progress):
            flights.setdefault(mode, {}).setdefault(m, {}).setdefault(c, {})[s] = r
        robust: dict = {}
        if robustness:
            rjobs = [(gusty if m == "gusty-sigma-1.5" else m, c, "offboard-motors", 0,
                      tuple(kw.items())) for _, m, kw in ROBUSTNESS for c in controllers]
            names = {(gusty if m == "gusty-sigma-1.5" else m, tuple(kw.items())): n
                     for n, m, kw in ROBUSTNESS}
            for (m, c, _, _, kw), r in _map(_fly, rjobs, workers, progress):
                robust.setdefault(names[(m, kw)], {})[c] = r
    limits: dict = {}
    if latency:
        ljobs = [(c, mode) for mode in (modes if latency_modes is None else latency_modes)
                 for c in controllers]
        for (c, mode), r in _map(_latency_limit, ljobs, workers, progress):
            limits.setdefault(mode, {})[c] = r
    return {"seeds": seeds, "controllers": list(controllers), "modes": list(modes),
            "missions": missions, "windy": [m for m in missions if windy(m)],
            "flights": flights, "robustness": robust, "latency": limits,
            "margins": controller_margins()}


def merge_results(old: dict, new: dict) -> dict:
    """``old`` with ``new``'s controllers flown again (their flights, robustness cases, latency
    limits and margins replace ``old``'s; the missions, seeds and modes must match)."""
    if (old["missions"], old["seeds"], old["modes"]) != (new["missions"], new["seeds"],
                                                          new["modes"]):
        raise ValueError("--merge: the missions, seeds and modes differ from the saved run")
    out = _int_keys(json.loads(json.dumps(old)))  # the copy's seeds stay ints, as new's
    for mode, per_m in new["flights"].items():
        for m, per_c in per_m.items():
            out["flights"].setdefault(mode, {}).setdefault(m, {}).update(per_c)
    for case, per_c in new.get("robustness", {}).items():
        out["robustness"].setdefault(case, {}).update(per_c)
    for mode, per_c in new.get("latency", {}).items():
        out["latency"].setdefault(mode, {}).update(per_c)
    out["margins"] = new["margins"]
    out["controllers"] = [c for c in CONTROLLERS if c in set(old["controllers"])
                          | set(new["controllers"])]
    return out


def relabel_rows(res: dict, mapping: dict[str, str]) -> dict:
    """``res`` with rows renamed (``{old: new}``, applied at once, so rows may swap names):
    the flights, robustness cases and latency limits move with their label; the margins are
    recomputed for the present files.  For a change of what a label flies whose flights were
    already made under another label (session 5: the closed-loop networks became the default,
    ``fnn-cl`` -> ``fnn``, the old ``fnn`` -> ``fnn-imitation``); unknown labels are refused."""
    bad = [n for n in mapping.values() if n not in CONTROLLERS]
    if bad:
        raise ValueError(f"relabel: {bad[0]!r} is not a row of the ablation")

    def rename(per_c: dict) -> dict:
        return {mapping.get(c, c): v for c, v in per_c.items()}

    out = _int_keys(json.loads(json.dumps(res)))
    for per_m in out["flights"].values():
        for m in per_m:
            per_m[m] = rename(per_m[m])
    out["robustness"] = {case: rename(per_c) for case, per_c in out.get("robustness", {}).items()}
    out["latency"] = {mode: rename(per_c) for mode, per_c in out.get("latency", {}).items()}
    present = {mapping.get(c, c) for c in out["controllers"]}
    out["controllers"] = [c for c in CONTROLLERS if c in present]
    out["margins"] = controller_margins()
    return out


def _int_keys(res: dict) -> dict:
    """JSON turned the seeds' and latencies' keys into strings: back to ints."""
    for per_m in res["flights"].values():
        for per_c in per_m.values():
            for c in list(per_c):
                per_c[c] = {int(k): v for k, v in per_c[c].items()}
    for per_c in res.get("latency", {}).values():
        for r in per_c.values():
            r["flown"] = {int(k): v for k, v in r["flown"].items()}
    return res


def load_saved(path: Path) -> dict:
    return _int_keys(json.loads(path.with_suffix(".ablation.json").read_text()))


# ---- statistics ----------------------------------------------------------------------------------
def mean_ci(x) -> tuple[float, float]:
    """Mean and the half-width of its 95 % confidence interval (Student t; 0 for one value)."""
    from scipy import stats

    a = np.asarray([v for v in x if v is not None and math.isfinite(v)], float)
    if len(a) == 0:
        return float("nan"), float("nan")
    if len(a) == 1:
        return float(a[0]), 0.0
    half = float(stats.t.ppf(0.975, len(a) - 1) * a.std(ddof=1) / math.sqrt(len(a)))
    return float(a.mean()), half


def _values(res: dict, mode: str, missions, controller: str, key: str) -> list:
    """Per (mission, seed) values, in a fixed order (for pairing)."""
    out = []
    for m in missions:
        per = res["flights"].get(mode, {}).get(m, {}).get(controller, {})
        for s in sorted(per):
            v = per[s].get(key)
            out.append(None if v is None else float(v))
    return out


def paired(res: dict, mode: str, missions, controller: str, key: str,
           base: str | None = None) -> tuple[float, float]:
    a = _values(res, mode, missions, controller, key)
    b = _values(res, mode, missions, BASELINE if base is None else base, key)
    if len(a) != len(b):  # the baseline was not flown
        return float("nan"), float("nan")
    return mean_ci([x - y for x, y in zip(a, b, strict=True)
                    if x is not None and y is not None])


def tracking(r: dict) -> float | None:
    ct, alt = r.get("cross_track_rms_m"), r.get("altitude_rms_m")
    return None if ct is None or alt is None else ct + alt


def verdicts(res: dict) -> list[tuple[str, bool, str]]:
    """The issue's targets, for the shipped (closed-loop-trained) networks (``fnn``) and, for
    comparison, the imitation ones (``fnn-imitation``), each (what, met, measured)."""
    out = []
    windy_m = res["windy"]
    cs = res["controllers"]
    lat = res.get("latency", {})
    rob = res.get("robustness", {})
    for fnn, static in (("fnn", "fnn-static"), ("fnn-imitation", "fnn-imitation-static")):
        if fnn not in cs:
            continue
        for mode in res["modes"]:
            if BASELINE in cs:
                f, _ = mean_ci(_values(res, mode, windy_m, fnn, "cross_track_rms_m"))
                p, _ = mean_ci(_values(res, mode, windy_m, BASELINE, "cross_track_rms_m"))
                out.append((f"{mode}: {fnn} mean cross_track_rms_m on the windy missions <= "
                            "0.8 x pid-tuned", f <= 0.8 * p,
                            f"{fnn} {f * 1e3:.2f} mm, pid-tuned {p * 1e3:.2f} mm, "
                            f"ratio {f / p:.2f}"))
        if "offboard-attitude" in lat and {fnn, BASELINE} <= set(lat["offboard-attitude"]):
            a, b = (lat["offboard-attitude"][c]["limit_ms"] for c in (fnn, BASELINE))
            out.append((f"offboard-attitude: {fnn} latency limit >= pid-tuned's",
                        a is not None and (b is None or a >= b),
                        f"{fnn} {a} ms, pid-tuned {b} ms"))
        if "offboard-motors" in lat and fnn in lat["offboard-motors"]:
            a = lat["offboard-motors"][fnn]["limit_ms"]
            out.append((f"offboard-motors: {fnn} latency limit >= 75 ms",
                        a is not None and a >= 75, f"{fnn} {a} ms"))
        for case in ("unknown mass x1.3", "motor 1 at 80 %"):
            if case in rob and {fnn, static} <= set(rob[case]):
                a, b = tracking(rob[case][fnn]), tracking(rob[case][static])
                ok = a is not None and b is not None and a <= 0.8 * b
                out.append((f"{case}: {fnn} tracking (cross_track_rms_m + altitude_rms_m) <= "
                            f"0.8 x {static}", ok,
                            f"{fnn} {_mm(a)}, {static} {_mm(b)}"
                            + (f", ratio {a / b:.2f}" if a and b else "")))
    crashes = []
    for mode, per_m in res["flights"].items():
        for m, per_c in per_m.items():
            for c, per_s in per_c.items():
                crashes += [f"{mode}/{m}/{c}/seed {s}" for s, r in per_s.items() if r["crashed"]]
    for case, per_c in rob.items():
        crashes += [f"{case}/{c}" for c, r in per_c.items() if r["crashed"]]
    out.append(("no crash on any evaluation mission or robustness case", not crashes,
                "none" if not crashes else ", ".join(crashes[:8])
                + (f" (+{len(crashes) - 8})" if len(crashes) > 8 else "")))
    return out


def _mm(v) -> str:
    return "—" if v is None or not math.isfinite(v) else f"{v * 1e3:.2f} mm"


def _ci(mc) -> str:
    m, h = mc
    return "—" if not math.isfinite(m) else f"{m * 1e3:.2f} ± {h * 1e3:.2f}"


HEAD = "## Ablation (issue 11): pid, pid-tuned, teacher, fnn-static, fnn"


def results_markdown(res: dict, command: str) -> str:
    cs, modes = res["controllers"], res["modes"]
    windy_m = res["windy"]
    lines = [HEAD, "",
             f"Produced by `{command}` (`gcs.studies.ablation.run_ablation`): lockstep, full "
             "plant, sensor noise on, each mission's link (`usb-radio-20ms`), run seeds 0.."
             f"{res['seeds'] - 1}; every flight is `gcs fly MISSION --controller C --mode M "
             "--seed S --json`. None of these missions was flown while tuning (`gcs train` "
             "flies the scenario pool of `configs/train/scenarios.yaml`, seed 0; the test "
             "missions were drawn from test_seed 1). Figures in mm: mean ± 95 % CI (Student t "
             "over the (mission, seed) values); paired differences against `pid-tuned` over the "
             "same (mission, seed) pairs (negative: better than pid-tuned).", ""]
    groups = (("windy missions", windy_m),
              ("thesis missions (11)", [m for m in res["missions"] if m.startswith("thesis")]),
              ("test missions", [m for m in res["missions"] if m.startswith("test-")]))
    for mode in modes:
        lines += [f"### {mode}", "",
                  "| controller | missions | cross-track RMS | Δ vs pid-tuned | along-track RMS "
                  "| Δ vs pid-tuned | altitude RMS | completed | crashed |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for gname, ms in groups:
            for c in cs:
                vals = _values(res, mode, ms, c, "cross_track_rms_m")
                if not vals:
                    continue
                comp = sum(bool(res["flights"][mode][m][c][s]["completed"]) for m in ms
                           for s in res["flights"][mode][m][c])
                crash = sum(bool(res["flights"][mode][m][c][s]["crashed"]) for m in ms
                            for s in res["flights"][mode][m][c])
                n = sum(len(res["flights"][mode][m][c]) for m in ms)
                d_ct = "—" if c == BASELINE else _ci(paired(res, mode, ms, c,
                                                             "cross_track_rms_m"))
                d_at = "—" if c == BASELINE else _ci(paired(res, mode, ms, c,
                                                             "along_track_rms_m"))
                lines.append(
                    f"| {c} | {gname} | {_ci(mean_ci(vals))} | {d_ct} | "
                    f"{_ci(mean_ci(_values(res, mode, ms, c, 'along_track_rms_m')))} | {d_at} | "
                    f"{_ci(mean_ci(_values(res, mode, ms, c, 'altitude_rms_m')))} | "
                    f"{comp}/{n} | {crash} |")
        lines += _seed_level(res, mode, windy_m, cs)
        lines += ["", f"Per mission ({mode}), cross-track RMS mm, mean over seeds:", "",
                  "| mission | " + " | ".join(cs) + " |", "|---|" + "---|" * len(cs)]
        for m in res["missions"]:
            row = [_ci(mean_ci(_values(res, mode, [m], c, "cross_track_rms_m"))) for c in cs]
            lines.append(f"| {m} | " + " | ".join(row) + " |")
        lines.append("")
    lat_modes = [m for m in MODES if m in res.get("latency", {})]
    lines += ["### Margins (linear models, nominal 40 ms round trip) and latency limits", "",
              "Smallest phase margin of the ground loops (the constraint: ≥ 30° for every tuned "
              "controller; the vehicle's on-board loops are not tuned and shown apart), and the "
              "largest round trip of the grid at which thesis-constant-crosswind completes "
              "without a crash (grid "
              + ", ".join(f"{k}: {list(v)} ms" for k, v in LATENCY_GRID_MS.items()) + ").", "",
              "| controller | " + " | ".join(f"{m} min PM (ground)" for m in MODES)
              + " | on-board PM (attitude mode) | "
              + " | ".join(f"{m} latency limit" for m in lat_modes) + " |",
              "|---|" + "---|" * (len(MODES) + 1 + len(lat_modes))]
    mg = res["margins"]
    for c in cs:
        row = []
        for mode in MODES:
            loops = {k: v for k, v in mg.get(c, {}).get(mode, {}).items()
                     if not k.startswith("onboard")}
            if loops:
                worst = min(loops, key=loops.get)
                row.append(f"{loops[worst]:.1f}° ({worst})")
            else:
                row.append("—")
        ob = [v for k, v in mg.get(c, {}).get("offboard-attitude", {}).items()
              if k.startswith("onboard")]
        row.append(f"{min(ob):.1f}°" if ob else "—")
        for mode in lat_modes:
            r = res["latency"][mode].get(c)
            row.append("—" if r is None else (f"{r['limit_ms']} ms" if r["limit_ms"] is not None
                                               else "< grid"))
        lines.append(f"| {c} | " + " | ".join(row) + " |")
    if res.get("robustness"):
        lines += ["", "### Robustness (offboard-motors, seed 0; the controllers are told nothing)",
                  "", "| case | controller | cross-track RMS | altitude RMS | cross-track + "
                  "altitude | completed | crashed |", "|---|---|---|---|---|---|---|"]
        for case, per in res["robustness"].items():
            for c in cs:
                r = per.get(c)
                if r is None:
                    continue
                lines.append(f"| {case} | {c} | {_mm(r['cross_track_rms_m'])} | "
                             f"{_mm(r['altitude_rms_m'])} | {_mm(tracking(r))} | "
                             f"{'yes' if r['completed'] else 'no'} | "
                             f"{'**yes**' if r['crashed'] else 'no'} |")
    lines += ["", "### Targets (benchmarks, not timed tests)", "", "| target | met | measured |",
              "|---|---|---|"]
    for what, ok, detail in verdicts(res):
        lines.append(f"| {what} | {'yes' if ok else '**no**'} | {detail} |")
    return "\n".join(lines) + "\n"


def seed_means(res: dict, mode: str, missions, controller: str, key: str) -> dict[int, float]:
    """``{seed: mean of key over missions}`` for the seeds every mission was flown with (a
    missing figure: that seed is left out)."""
    out = {}
    per = [res["flights"].get(mode, {}).get(m, {}).get(controller, {}) for m in missions]
    seeds = set.intersection(*(set(p) for p in per)) if per and all(per) else set()
    for s in sorted(seeds):
        v = [per_m[s].get(key) for per_m in per]
        if all(x is not None and math.isfinite(x) for x in v):
            out[s] = float(np.mean(v))
    return out


def _seed_level(res: dict, mode: str, missions, cs) -> list[str]:
    """The windy missions' mean cross-track per run seed, its mean ± 95 % CI over the seeds
    (the run-to-run spread of the headline figure, not the missions' spread) and the ratio to
    pid-tuned per seed."""
    if res["seeds"] < 2:
        return []
    base = seed_means(res, mode, missions, BASELINE, "cross_track_rms_m")
    lines = ["", f"Windy missions' mean cross-track RMS per run seed ({mode}, mm; CI over the "
             f"{res['seeds']} seeds, Student t):", "",
             "| controller | " + " | ".join(f"seed {s}" for s in range(res["seeds"]))
             + " | mean ± CI over seeds | ratio to pid-tuned, mean ± CI over seeds |",
             "|---|" + "---|" * (res["seeds"] + 2)]
    for c in cs:
        sm = seed_means(res, mode, missions, c, "cross_track_rms_m")
        if not sm:
            continue
        cells = [f"{sm[s] * 1e3:.2f}" if s in sm else "—" for s in range(res["seeds"])]
        ratio = "—" if c == BASELINE or not base else _ratio_ci(
            [sm[s] / base[s] for s in sm if s in base])
        lines.append(f"| {c} | " + " | ".join(cells) + f" | {_ci(mean_ci(sm.values()))} | "
                     f"{ratio} |")
    return lines


def _ratio_ci(x) -> str:
    m, h = mean_ci(x)
    return "—" if not math.isfinite(m) else f"{m:.3f} ± {h:.3f}"


def write_results(res: dict, path: Path, command: str) -> None:
    """Replace (or insert at the top) the ablation section of ``path``, keeping the others."""
    text = path.read_text() if path.is_file() else "# Results\n\n"
    text = replace_section(text, HEAD, results_markdown(res, command), new_at_top=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    path.with_suffix(".ablation.json").write_text(json.dumps(res, indent=1, default=str))


__all__ = ["CONTROLLERS", "ROBUSTNESS", "evaluation_missions", "mean_ci", "paired",
           "relabel_rows", "results_markdown", "run_ablation", "verdicts", "write_results"]


def surface_figure(path: Path, weights_file: Path | None = None) -> Path:
    """Each ground network's output over its input plane (e, ė at ∫e = 0) against the linear
    teacher it started from (``configs/fnn/controller.yaml``): the output along e (ė = 0) and
    along ė (e = 0), ±3 input scales, and the network's output minus the teacher's over the
    plane.  The difference shows where the learnt surface is nonlinear (saturation,
    error-dependent gains)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from fnn.flight import DEFAULT_WEIGHTS, load_weights
    from fnn.hierarchy import GROUPS, LOOPS, load_config, teacher_output

    cfg = load_config()
    groups, _ = load_weights(weights_file or DEFAULT_WEIGHTS)
    loops = ("north", "down", "throttle", "roll", "yaw")
    fig = Figure(figsize=(11, 2.6 * len(loops)))
    FigureCanvasAgg(fig)
    for row, name in enumerate(loops):
        k = LOOPS.index(name)
        gname = next(g for g, sl in GROUPS.items() if sl.start <= k < sl.stop)
        grp, j = groups[gname], k - GROUPS[gname].start
        s = cfg.loops[name]
        gains, a = np.array([s.kp, s.kd, s.ki]), np.array(s.out_max)

        def net(x, grp=grp, j=j):
            n_k = grp.centres.shape[0]
            out = np.empty(len(x))
            for i, xi in enumerate(x):
                xx = np.zeros((n_k, 3))
                xx[j] = xi
                out[i] = grp(xx)[j]
            return out

        for col, (idx, scale, label) in enumerate(((0, s.e_scale, "e"),
                                                   (1, s.e_dot_scale, "ė"))):
            ax = fig.add_subplot(len(loops), 3, 3 * row + col + 1)
            v = np.linspace(-3 * scale, 3 * scale, 121)
            x = np.zeros((len(v), 3))
            x[:, idx] = v
            ax.plot(v, net(x), label="network (the weights file)")
            ax.plot(v, teacher_output(gains, a, x), "--", label="linear teacher")
            ax.set_title(f"{name}: output vs {label}", fontsize=9)
            ax.tick_params(labelsize=7)
            if row == 0 and col == 0:
                ax.legend(fontsize=7)
        ax = fig.add_subplot(len(loops), 3, 3 * row + 3)
        e = np.linspace(-3 * s.e_scale, 3 * s.e_scale, 41)
        d = np.linspace(-3 * s.e_dot_scale, 3 * s.e_dot_scale, 41)
        ee, dd = np.meshgrid(e, d)
        x = np.stack([ee.ravel(), dd.ravel(), np.zeros(ee.size)], axis=1)
        diff = (net(x) - teacher_output(gains, a, x)).reshape(ee.shape)
        im = ax.pcolormesh(ee, dd, diff, shading="auto", cmap="RdBu_r")
        fig.colorbar(im, ax=ax)
        ax.set_title(f"{name}: network − teacher over (e, ė)", fontsize=9)
        ax.tick_params(labelsize=7)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path
