"""``gcs plant …``: the plant on its own (open-loop experiments)."""

from __future__ import annotations

from pathlib import Path

import typer

from core.modes import PlantModel
from gcs.errors import BadInputError

app = typer.Typer(help="The plant on its own: the seed's open-loop experiments.",
                  no_args_is_help=True, rich_markup_mode=None)


def parse_volts(text: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise BadInputError(
            f"--volts: expected four numbers like 4.52,4.52,4.52,4.52, got {text!r}"
        ) from None
    if len(values) != 4:
        raise BadInputError(f"--volts: expected 4 values, got {len(values)}")
    return values


@app.command("open-loop")
def open_loop(
    model: PlantModel = typer.Option(PlantModel.THESIS, "--model"),
    volts: str = typer.Option(
        ..., "--volts", help="V1,V2,V3,V4 (1 front, 2 left, 3 rear, 4 right)"
    ),
    duration: float = typer.Option(..., "--duration", help="seconds"),
    dt: float = typer.Option(1e-3, "--dt", help="integration step, seconds"),
    vehicle: Path = typer.Option(None, "--vehicle", help="vehicle YAML (default poyi2014)"),
    as_json: bool = typer.Option(False, "--json", help="last line of stdout is one JSON object"),
) -> None:
    """Constant voltages from rest at the origin, motors at their steady speeds."""
    from rich.console import Console

    from core.limits import MAX_DURATION_S, check_number
    from core.outputs import dumps
    from core.vehicle import load_vehicle
    from sitl_plant.openloop import run_open_loop

    check_number("--duration", duration, 0.0, MAX_DURATION_S)
    check_number("--dt", dt, 1e-6, 0.1)
    params = load_vehicle(vehicle)
    res = run_open_loop(model.value, parse_volts(volts), duration, params, dt_s=dt)
    if as_json:
        print(dumps(res.to_dict()))
        return
    c = Console()
    c.print(f"[bold]{res.model}[/] model, volts {res.volts}, t = {res.t_s:.3f} s")
    c.print(f"position NED m   {[round(v, 4) for v in res.position_ned_m]}")
    c.print(f"velocity NED m/s {[round(v, 4) for v in res.velocity_ned_mps]}")
    c.print(f"roll/pitch/yaw   {[round(v, 4) for v in res.euler_deg]} deg")
    c.print(f"motor speeds     {[round(v, 3) for v in res.motor_speed_rad_s]} rad/s")


def experiments_table(duration_s: float = 4.0):
    """The seed's four chapter 4 experiments on both models, as a ``rich.table.Table``."""
    from rich.table import Table

    from core.vehicle import load_vehicle
    from sitl_plant.openloop import THESIS_EXPERIMENTS, run_open_loop

    params = load_vehicle()
    t = Table(title=f"Open-loop experiments of the seed's chapter 4 ({duration_s:g} s, NED/FRD)")
    for col in ("experiment", "model", "north m", "east m", "down m", "roll deg", "pitch deg",
                "yaw deg", "seed reports"):
        t.add_column(col)
    for name, (volts, seed) in THESIS_EXPERIMENTS.items():
        for m in (PlantModel.THESIS, PlantModel.FULL):
            r = run_open_loop(m, volts, duration_s, params)
            t.add_row(name, m, *(f"{v:+.4f}" for v in r.position_ned_m),
                      *(f"{v:+.3f}" for v in r.euler_deg), seed)
    return t


@app.command("experiments")
def experiments(duration: float = typer.Option(4.0, "--duration")) -> None:
    """Run the seed's hover, roll, pitch and yaw experiments on both models."""
    from rich.console import Console

    Console().print(experiments_table(duration))
