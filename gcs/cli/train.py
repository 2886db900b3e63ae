"""``gcs train``: closed-loop tuning of ``pid-tuned`` and the fuzzy-neural controller on the
training scenarios (``gcs.studies.tune``, the default), or ``--imitation``: the networks imitate the
teacher (``fnn.train``)."""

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
    quick: bool = typer.Option(False, "--quick", help="a tiny budget (tests, <= 3 min)"),
    imitation: bool = typer.Option(False, "--imitation",
                                   help="only imitate the teacher (the networks' start)"),
    controllers: str = typer.Option("pid-tuned,fnn", "--controllers",
                                    help="what to tune in closed loop: pid-tuned, fnn"),
    scenarios: Path | None = typer.Option(None, "--scenarios",
                                          help="scenario distribution (default "
                                               "configs/train/scenarios.yaml)"),
    workers: int | None = typer.Option(None, "--workers", min=1, max=64,
                                       help="processes flying the roll-outs (default: the "
                                            "machine's cores, at most 4; the result does not "
                                            "depend on it)"),
) -> None:
    """Tune pid-tuned and the fuzzy-neural controller in closed loop on the training scenarios
    (same optimiser, budget, scenarios and margin constraint); writes pid-tuned.yaml,
    controller.npz, learning curves and reports.  --imitation: the old teacher imitation."""
    from core.limits import check_seed
    from core.outputs import check_output_dir

    check_seed("--seed", seed)
    check_output_dir(out, "--out")  # before any training, not after it
    if not imitation:
        _closed_loop(out, seed, quick, quiet, controllers, scenarios, workers)
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from fnn.hierarchy import load_config
    from gcs.extras import require_extra

    require_extra("torch", "train", "gcs train")
    from fnn.train import TrainOptions, train_controller, trained_loops, write_training_outputs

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


def _closed_loop(out: Path, seed: int, quick: bool, quiet: bool, controllers: str,
                 scenarios: Path | None, workers: int | None) -> None:
    import os
    from dataclasses import replace

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from fnn.scenarios import load_scenario_spec
    from gcs.errors import BadInputError
    from gcs.studies.tune import CONTROLLERS, FULL, QUICK, tune, write_outputs

    kinds = [k.strip() for k in controllers.split(",") if k.strip()]
    bad = [k for k in kinds if k not in CONTROLLERS]
    if bad or not kinds:
        raise BadInputError(f"--controllers: unknown {bad[0] if bad else '(none)'!r}; choose "
                            f"{', '.join(CONTROLLERS)}")
    spec = load_scenario_spec(scenarios)
    if seed != 0:
        spec = replace(spec, seed=seed)
    budget = QUICK if quick else FULL
    if workers is None:
        workers = max(1, min(4, len(os.sched_getaffinity(0))))
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/"
                  "{task.total}"), TimeElapsedColumn(), disable=quiet) as bar:
        tasks = {k: bar.add_task(f"{k}: tuning", total=budget.generations) for k in kinds}

        def progress(kind, g, n, rec):
            bar.update(tasks[kind], completed=g,
                       description=f"{kind}: cost {rec['mean_cost']:.4f} "
                                   f"({rec['rollouts']} roll-outs)")

        results = [tune(k, budget, spec, progress, workers) for k in kinds]
    for r in results:
        held = r["held_out_cost"]
        write_outputs(r, out)
        if not quiet:
            print(f"{r['controller']}: {r['rollouts']} roll-outs in {r['seconds']:.0f} s; "
                  f"min ground-loop phase margin {r['margin_deg']:.1f} deg at 40 ms; "
                  f"held-out cost {held['start']:.4f} -> {held['tuned']:.4f}")
    if not quiet:
        print(f"wrote {out}")
