"""``gcs bench fly``: how fast ``gcs fly MISSION --lockstep`` runs, as a whole process.

Each repeat starts ``gcs fly MISSION --lockstep --json --quiet --out TMP --no-replay --plots
none`` as a child process (zenoh on, listening on a free loopback port, and again with
``--no-zenoh``) and records two
figures: the flight's own ``realtime_factor`` (simulated time over the loop's wall time) and a
stopwatch around the whole process (simulated time over the process's wall time: interpreter
start, imports, set-up, the flight, the records, exit).  Reported: the medians, the ratio of
the two configurations, and the machine load (``os.getloadavg``) before and after.
``gcs --help`` is timed the same way.

``kernels`` chooses the plant kernels the children run (``sitl_plant.native``): ``"as-built"``
whatever the tree has (the ahead-of-time module when it is built from these sources, numba's
JIT otherwise; ``kernels_run`` says which), ``"jit"`` numba's JIT (``FNN_GCS_NATIVE=0``), or
``"both"``: the two side by side, run by run, each set with its own medians, and the ratio.

The records (CSV, Parquet, tlog, metrics) are written as in any ``gcs fly --out``; the plots and
the 3-D replay are left out because ``gcs fly`` draws them in detached children after it has
exited: they are not part of the process the stopwatch times, and on two cores they would
still be drawing while the next repeat runs (measured: the same tree at x7.2 and x12.7 five
minutes apart when they were left on).
"""

from __future__ import annotations

import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _gcs(*args: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from gcs.cli import main; sys.exit(main())", *args]


def time_fly(mission: str, zenoh: bool, out_dir: Path, jit: bool = False,
             controller: str = "pid") -> dict:
    """One ``gcs fly`` child: its realtime factor and the stopwatch factor (``jit``: numba's
    JIT kernels even where the ahead-of-time module is built)."""
    cmd = _gcs("fly", mission, "--controller", controller, "--lockstep", "--json", "--quiet",
               "--out", str(out_dir),
               "--no-replay", "--plots", "none",
               *(("--zenoh-listen", "tcp/127.0.0.1:0") if zenoh else ("--no-zenoh",)))
    t0 = time.perf_counter()
    env = {**os.environ, "FNN_GCS_NATIVE": "0"} if jit else None
    done = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
    wall = time.perf_counter() - t0
    if done.returncode != 0 or (zenoh and "telemetry off" in done.stderr):
        raise RuntimeError(f"gcs fly exited {done.returncode}: {done.stderr[-400:]}")
    m = json.loads(done.stdout.strip().splitlines()[-1])
    return {"realtime_factor": m["realtime_factor"], "process_s": wall,
            "stopwatch_factor": m["sim_time_s"] / wall, "sim_time_s": m["sim_time_s"]}


def time_help() -> float:
    t0 = time.perf_counter()
    subprocess.run(_gcs("--help"), capture_output=True, check=True)
    return time.perf_counter() - t0


KERNELS = ("as-built", "jit", "both")


def bench_fly(mission: str = "thesis-no-wind", repeats: int = 5, kernels: str = "as-built",
              controller: str = "pid") -> dict:
    """Medians over ``repeats`` alternating runs with and without zenoh (see the docstring)."""
    if kernels not in KERNELS:
        raise ValueError(f"kernels must be one of {', '.join(KERNELS)}, got {kernels!r}")
    from fnn import native as fnn_native
    from sitl_plant import native

    uses_fnn = controller in ("fnn", "fnn-static")  # the controllers of fnn.native's step
    built = native.using_aot() and (not uses_fnn or fnn_native.using_aot())
    configs = [("zenoh", True, kernels == "jit"), ("no_zenoh", False, kernels == "jit")]
    if kernels == "both":
        configs += [("zenoh_jit", True, True), ("no_zenoh_jit", False, True)]
    load_before = os.getloadavg()
    runs: dict[str, list[dict]] = {name: [] for name, _, _ in configs}
    with tempfile.TemporaryDirectory(prefix="bench-fly-") as tmp:
        for k in range(repeats):
            for name, zenoh, jit in configs:
                runs[name].append(time_fly(mission, zenoh, Path(tmp) / f"{name}-{k}", jit,
                                           controller))
    helps = [time_help() for _ in range(repeats)]
    out: dict = {"mission": mission, "controller": controller, "repeats": repeats,
                 "kernels_run": ("ahead-of-time" if built and kernels != "jit" else "jit")}
    if kernels == "both":
        out["kernels_run"] = "ahead-of-time and jit" if built else "jit (twice: not built)"
    for name, rs in runs.items():
        out[name] = {key: statistics.median(r[key] for r in rs)
                     for key in ("realtime_factor", "stopwatch_factor", "process_s")}
    out["zenoh_over_no_zenoh_realtime_factor"] = (out["zenoh"]["realtime_factor"]
                                                  / out["no_zenoh"]["realtime_factor"])
    if kernels == "both":
        out["process_s_ahead_of_time_over_jit"] = {
            z: statistics.median(a["process_s"] / j["process_s"]
                                 for a, j in zip(runs[z], runs[f"{z}_jit"], strict=True))
            for z in ("zenoh", "no_zenoh")}
    out["help_s"] = statistics.median(helps)
    out["load_avg_before"] = load_before
    out["load_avg_after"] = os.getloadavg()
    return out
