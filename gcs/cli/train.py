"""``gcs train``: train the fuzzy-neural controller from scratch (``fnn.train``)."""

from __future__ import annotations

from pathlib import Path

import typer


def train(
    out: Path = typer.Option(Path("runs/train"), "--out", help="output directory"),
    seed: int = typer.Option(0, "--seed", help="seed of the data sets and the splits"),
    config: Path | None = typer.Option(None, "--config",
                                       help="structure/training config (default "
                                            "configs/fnn/controller.yaml)"),
    samples: int | None = typer.Option(None, "--samples", min=100,
                                       help="plant states per set (indoor and outdoor)"),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Train the seven sub-controllers (and the three on-board attitude networks); writes
    controller.npz, learning curves, report.json."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from fnn.hierarchy import load_config
    from gcs.extras import require_extra

    require_extra("torch", "train", "gcs train")
    from core.limits import check_seed
    from core.outputs import check_output_dir
    from fnn.train import TrainOptions, train_controller, trained_loops, write_training_outputs

    check_seed("--seed", seed)
    check_output_dir(out, "--out")  # before the training, not after it
    cfg = load_config(config)
    opts = TrainOptions.from_config(cfg, seed=seed, samples_per_set=samples)
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total}"), TimeElapsedColumn(), disable=quiet) as bar:
        task = bar.add_task("data from the plant, then networks", total=len(trained_loops(cfg)))

        def progress(name: str, k: int, n: int) -> None:
            bar.update(task, completed=k, description=f"trained {name:14s}")

        trained = train_controller(cfg, opts, progress=progress)
    paths = write_training_outputs(trained, out)
    if not quiet:
        r = trained.report
        print(f"trained {len(r['loops'])} networks in {r['total_seconds']:.1f} s "
              f"(seed {seed}); weights: {paths['weights']}")
        for name, d in r["loops"].items():
            print(f"  {name:14s} samples {d['samples']:6d}  rules {d['rules']:3d}  "
                  f"best epoch {d['best_epoch']:3d}  validation mse {d['mse']['validation']:.3g}")
