"""``gcs eval``: the ablation of issue 11 (``gcs.studies.ablation``) -> docs/RESULTS.md;
``--legacy``: the earlier fnn / fnn-static / pid suite (``gcs.studies.eval_fnn``)."""

from __future__ import annotations

from pathlib import Path

import typer


def eval_command(
    out: Path = typer.Option(Path("docs/RESULTS.md"), "--out", help="results file (markdown)"),
    quick: bool = typer.Option(False, "--quick", help="one seed, offboard-motors, the "
                               "chapter 8 crosswinds and no-wind, no sweeps"),
    seeds: int = typer.Option(5, "--seeds", min=1, help="run seeds per flight (0..N-1)"),
    workers: int = typer.Option(1, "--workers", min=1, help="flights in parallel processes"),
    modes: str = typer.Option("offboard-motors,offboard-attitude", "--modes"),
    latency_modes: str | None = typer.Option(None, "--latency-modes",
                                             help="modes of the latency sweep (default: --modes)"),
    controllers: str | None = typer.Option(None, "--controllers",
                                           help="a subset of the ablation's rows"),
    merge: bool = typer.Option(False, "--merge", help="fly only --controllers again and merge "
                               "them into the saved run (RESULTS.ablation.json)"),
    legacy: bool = typer.Option(False, "--legacy",
                                help="the earlier fnn / fnn-static / pid suite instead"),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """The ablation (pid, pid-tuned, teacher, fnn-static, fnn; both modes; every evaluation
    mission; seeds; margins, latency limits, robustness) -> docs/RESULTS.md."""
    if legacy:
        _legacy(out, quick, quiet)
        return
    from gcs.errors import BadInputError
    from gcs.studies.ablation import (
        CONTROLLERS,
        MODES,
        load_saved,
        merge_results,
        run_ablation,
        verdicts,
        write_results,
    )

    mode_list = [m.strip() for m in modes.split(",") if m.strip()]
    lat_list = mode_list if latency_modes is None else \
        [m.strip() for m in latency_modes.split(",") if m.strip()]
    if not mode_list or any(m not in MODES for m in mode_list + lat_list):
        raise BadInputError(f"--modes / --latency-modes: choose from {', '.join(MODES)}")
    rows = CONTROLLERS if controllers is None else \
        tuple(c.strip() for c in controllers.split(",") if c.strip())
    if not rows or any(c not in CONTROLLERS for c in rows):
        raise BadInputError(f"--controllers: choose from {', '.join(CONTROLLERS)}")
    if merge and not out.with_suffix(".ablation.json").is_file():
        raise BadInputError(f"--merge: no saved run {out.with_suffix('.ablation.json')}")
    missions = ("thesis-no-wind", "thesis-constant-crosswind", "thesis-gusty-crosswind") \
        if quick else None
    n = [0]

    def progress(job):
        n[0] += 1
        if not quiet:
            print(f"[{n[0]}] {job}", flush=True)

    res = run_ablation(seeds=1 if quick else seeds, controllers=rows,
                       modes=("offboard-motors",) if quick else tuple(mode_list),
                       missions=missions, workers=workers,
                       robustness=not quick, latency=not quick, progress=progress,
                       latency_modes=tuple(lat_list))
    command = "gcs eval" + (" --quick" if quick else "") + \
        (f" --seeds {seeds}" if seeds != 5 and not quick else "") + \
        (f" --modes {modes}" if modes != "offboard-motors,offboard-attitude" else "") + \
        (f" --latency-modes {latency_modes}" if latency_modes else "") + \
        (f" --workers {workers}" if workers != 1 else "")
    if merge:
        res = merge_results(load_saved(out), res)
        command += f"; then {command} --controllers {controllers} --merge"
    write_results(res, out, command)
    if not quiet:
        for what, ok, detail in verdicts(res):
            print(f"{'MET ' if ok else 'MISS'} {what}: {detail}")
        print(f"wrote {out}")


def _legacy(out: Path, quick: bool, quiet: bool) -> None:
    import json

    from gcs.studies.eval_fnn import (
        APPENDIX_E,
        CHAPTER_8,
        EXTRA_CASES,
        run_suite,
        verdicts,
        write_results,
    )

    missions = ("thesis-no-wind", "thesis-constant-crosswind", "thesis-gusty-crosswind") \
        if quick else CHAPTER_8 + APPENDIX_E
    results = run_suite(missions=missions, extra=() if quick else EXTRA_CASES,
                        progress=None if quiet else (lambda s: print("flying", s, flush=True)))
    command = "gcs eval --legacy" + (" --quick" if quick else "")
    write_results(results, out, command)
    out.with_suffix(".fnn.json").write_text(json.dumps(results, indent=1, default=str))
    if not quiet:
        for what, ok, detail in verdicts(results):
            print(f"{'MET ' if ok else 'MISS'} {what}: {detail}")
        print(f"wrote {out}")
