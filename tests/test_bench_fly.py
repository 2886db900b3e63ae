"""``gcs bench fly``: its children fly what was asked (controller, kernels), and its figures
hold together (a process is longer than its flight's loop, so the stopwatch factor is below the
flight's own); a bad argument is one line and exit 2."""

from __future__ import annotations

import subprocess
import sys

from fnn import native as fnn_native
from gcs.bench.fly import bench_fly
from sitl_plant import native


def test_that_both_kernel_paths_fly_side_by_side_and_the_figures_hold_together():
    out = bench_fly("thesis-no-wind", repeats=1, kernels="both", controller="fnn")
    assert out["controller"] == "fnn"
    built = native.using_aot() and fnn_native.using_aot()
    assert out["kernels_run"] == ("ahead-of-time and jit" if built else "jit (twice: not built)")
    for name in ("zenoh", "no_zenoh", "zenoh_jit", "no_zenoh_jit"):
        r = out[name]
        assert 0 < r["stopwatch_factor"] < r["realtime_factor"]
        assert abs(r["stopwatch_factor"] * r["process_s"] - 33.94) < 0.05  # the flight's length
    for ratio in out["process_s_ahead_of_time_over_jit"].values():
        assert ratio > 0


def test_that_a_bad_controller_is_one_line_and_exit_2():
    done = subprocess.run([sys.executable, "-c", "import sys; from gcs.cli import main; "
                           "sys.exit(main())", "bench", "fly", "--controller", "bogus"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "--controller" in lines[0] and "bogus" in lines[0]
