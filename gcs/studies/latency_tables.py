"""The link-latency study's tables in docs/RESULTS.md, from a sweep's results.

``python -m gcs.studies.latency_tables runs/sweeps/latency-study`` prints, as Markdown: the largest
round trip flown per controller x mode x mission x jitter (prediction on) beside the linear
models' limits (``gcs.studies.delay_margin``); the same with prediction on and off; and the
cross-track RMS against latency (gusty crosswind, jitter 0, prediction on, median over
seeds).  The limits are ``gcs.studies.delay_margin.measured_limits`` (what ``gcs report``
tabulates), regrouped.
"""

from __future__ import annotations

import sys

import numpy as np

from core.modes import ControllerName, ControlMode
from gcs.studies.delay_margin import fnn_predicted_limit, measured_limits, predicted_limit
from gcs.studies.sweep import read_results

CONTROLLERS = (ControllerName.PID, ControllerName.FNN_STATIC, ControllerName.FNN)
MODES = tuple(ControlMode)
MISSIONS = ("thesis-constant-crosswind", "thesis-gusty-crosswind")
JITTERS = (0.0, 5.0)
CROSS_TRACK_LATENCIES_MS = (0, 25, 50, 75, 100, 125, 150, 200, 250)


def _f(v) -> str:
    return "–" if v is None else f"{v:.0f}"


def tables(out_dir: str) -> str:
    rows = read_results(out_dir).to_pylist()
    pred = {}
    for mode in MODES:
        for on in (True, False):
            pred[("pid", mode, on)] = predicted_limit(mode, predict=on)
            pred[("fnn", mode, on)] = fnn_predicted_limit(mode, predict=on)
    lim = {}
    for m in measured_limits(rows):
        c = m.combination
        lim[(c["controller"], c["mode"], c["mission"], c["jitter_ms"], c["predict"])] = m
    errors = sum(r.get("error") is not None for r in rows)
    out = [f"{len(rows)} runs, {errors} raised.", "",
           "| controller | mode | predicted, with the predictor (ms) · limiting loop | "
           "constant, jitter 0 | constant, jitter 5 | gusty, jitter 0 | gusty, jitter 5 |",
           "|---|---|---|---|---|---|---|"]
    for ctrl in CONTROLLERS:
        model = "pid" if ctrl == "pid" else "fnn"
        for mode in MODES:
            p = pred[(model, mode, True)]
            cells = []
            for mis in MISSIONS:
                for j in JITTERS:
                    a = lim.get((ctrl, mode, mis, j, True))
                    cells.append("–" if a is None else
                                 f"{_f(a.max_flying_latency_ms)} / "
                                 f"{_f(a.first_failing_latency_ms)}")
            out.append(f"| {ctrl} | {mode} | {p.max_round_trip_ms:.0f} · {p.limiting_loop} | "
                       + " | ".join(cells) + " |")
    out += ["", "| controller | mode | mission | jitter | on | off | predicted on / off |",
            "|---|---|---|---|---|---|---|"]
    for ctrl in CONTROLLERS:
        model = "pid" if ctrl == "pid" else "fnn"
        for mode in MODES:
            for mis in MISSIONS:
                for j in JITTERS:
                    on = lim.get((ctrl, mode, mis, j, True))
                    off = lim.get((ctrl, mode, mis, j, False))
                    if on is None or off is None:
                        continue
                    pp = (f"{pred[(model, mode, True)].max_round_trip_ms:.0f} / "
                          f"{pred[(model, mode, False)].max_round_trip_ms:.0f}")
                    out.append(f"| {ctrl} | {mode} | {mis.replace('thesis-', '')} | {j:g} | "
                               f"{_f(on.max_flying_latency_ms)} | "
                               f"{_f(off.max_flying_latency_ms)} | {pp} |")
    out += ["", "| controller | mode | " + " | ".join(f"{x:g} ms" for x in
                                                     CROSS_TRACK_LATENCIES_MS) + " |",
            "|---|---|" + "---|" * len(CROSS_TRACK_LATENCIES_MS)]
    for ctrl in CONTROLLERS:
        for mode in MODES:
            cells = []
            for lat in CROSS_TRACK_LATENCIES_MS:
                sel = [r for r in rows if r["controller"] == ctrl and r["mode"] == mode
                       and r["mission"] == "thesis-gusty-crosswind" and r["jitter_ms"] == 0
                       and r["predict"] and abs(r["latency_ms"] - lat) < 1e-6]
                vals = [r["cross_track_rms_m"] for r in sel
                        if r.get("cross_track_rms_m") is not None]
                if not vals:
                    cells.append("–")
                    continue
                ok = all(r["completed"] and not r["crashed"] for r in sel)
                cells.append(f"{np.median(vals) * 1e3:.1f}" + ("" if ok else " x"))
            out.append(f"| {ctrl} | {mode} | " + " | ".join(cells) + " |")
    return "\n".join(out)


if __name__ == "__main__":  # pragma: no cover - a documentation aid
    print(tables(sys.argv[1] if len(sys.argv) > 1 else "runs/sweeps/latency-study"))
