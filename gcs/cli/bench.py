"""``gcs bench …``: benchmarks (speed targets live here, never in timed tests)."""

from __future__ import annotations

import json
from enum import Enum

import typer

from core.modes import ControllerName

app = typer.Typer(help="Benchmarks; figures are recorded in docs/BENCHMARKS.md.",
                  no_args_is_help=True, rich_markup_mode=None)


class BenchKernels(str, Enum):
    """``gcs bench fly --kernels``: which plant kernels the children run (gcs.bench.fly)."""

    AS_BUILT = "as-built"
    JIT = "jit"
    BOTH = "both"


def _emit(result: dict, as_json: bool) -> None:
    if as_json:
        print(json.dumps(result))
    else:
        from rich.console import Console

        Console().print_json(json.dumps(result))


@app.command("plant")
def plant(
    repeats: int = typer.Option(5, "--repeats", min=1),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """Single-vehicle RK4 steps/s (both models) and batched vehicle-steps/s at N=1,100,10000."""
    from gcs.bench.plant import bench_plant

    _emit(bench_plant(repeats=repeats), as_json)


@app.command("fnn")
def fnn(
    calls: int = typer.Option(2000, "--calls", min=10, help="numpy calls per method"),
    skfuzzy_calls: int = typer.Option(100, "--skfuzzy-calls", min=5),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """Table 7-1 inference: vectorised numpy (Mamdani, Sugeno) vs scikit-fuzzy's control API."""
    from gcs.bench.fnn import bench_fnn
    from gcs.extras import require_extra

    for module in ("skfuzzy", "networkx"):  # the reference the numpy inference is timed against
        require_extra(module, "bench", "gcs bench fnn")
    _emit(bench_fnn(calls=calls, skfuzzy_calls=skfuzzy_calls), as_json)


@app.command("swarm")
def swarm(
    seconds: float = typer.Option(4.0, "--seconds", min=1.0, help="real-time run per N"),
    max_count: int = typer.Option(64, "--max-count", min=1),
    count: int | None = typer.Option(None, "--count", min=1, help="only this N (no search)"),
    switch_interval_ms: float = typer.Option(
        0.0, "--switch-interval-ms", min=0.0,
        help="Python's thread switch interval during the runs (0: keep the 5 ms default)"),
    layout: str = typer.Option("processes", "--layout",
                               help="processes (fleet in a gcs sitl child) or embedded"),
    repeats: int = typer.Option(3, "--repeats", min=1, help="runs per N (majority, medians)"),
    compare: bool = typer.Option(True, "--compare/--no-compare",
                                 help="also fly the largest N queued / coalesced / embedded"),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """Largest N whose 50 Hz ground loops all hold real time; CPU and zenoh latency at that N."""
    from gcs.bench.swarm import LAYOUTS, bench_swarm
    from gcs.errors import BadInputError

    if layout not in LAYOUTS:
        raise BadInputError(f"--layout: choose one of {', '.join(LAYOUTS)}, got {layout!r}")
    _emit(bench_swarm(seconds=seconds, max_count=max_count, count=count,
                      switch_interval_ms=switch_interval_ms or None, layout=layout,
                      compare=compare, repeats=repeats), as_json)


@app.command("vehicle")
def vehicle(
    repeats: int = typer.Option(5, "--repeats", min=1),
    ticks: int = typer.Option(500, "--ticks", min=10, help="on-board ticks per run"),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """The SITL vehicle's per-tick cost by phase, and the codec's hot messages vs pymavlink."""
    from gcs.bench.vehicle import bench_codec, bench_vehicle

    _emit({"vehicle": bench_vehicle(repeats=repeats, ticks=ticks),
           "codec": bench_codec(repeats=repeats)}, as_json)

@app.command("fly")
def fly(
    mission: str = typer.Option("thesis-no-wind", "--mission"),
    repeats: int = typer.Option(5, "--repeats", min=1),
    kernels: BenchKernels = typer.Option(BenchKernels.AS_BUILT, "--kernels",
                                         help="the plant kernels of the children: as built "
                                              "(ahead of time when built), numba's jit, or both "
                                              "side by side"),
    controller: ControllerName = typer.Option(ControllerName.PID, "--controller",
                                              help="the ground controller the children fly"),
    as_json: bool = typer.Option(False, "--json"),
) -> None:
    """``gcs fly MISSION --lockstep`` as a process, zenoh on and off: realtime factor and a
    stopwatch; ``gcs --help``'s start-up time."""
    from gcs.bench.fly import bench_fly

    _emit(bench_fly(mission, repeats, kernels.value, str(controller)), as_json)

