"""``gcs eval``: the FNN targets (``gcs.studies.eval_fnn``) -> docs/RESULTS.md."""

from __future__ import annotations

from pathlib import Path

import typer


def eval_command(
    out: Path = typer.Option(Path("docs/RESULTS.md"), "--out", help="results file (markdown)"),
    quick: bool = typer.Option(False, "--quick", help="chapter 8 crosswinds and no-wind only"),
    quiet: bool = typer.Option(False, "--quiet"),
) -> None:
    """Evaluate fnn / fnn-static / pid on every mission, robustness and latency cases."""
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
    command = "gcs eval" + (" --quick" if quick else "")
    write_results(results, out, command)
    out.with_suffix(".fnn.json").write_text(json.dumps(results, indent=1, default=str))
    if not quiet:
        for what, ok, detail in verdicts(results):
            print(f"{'MET ' if ok else 'MISS'} {what}: {detail}")
        print(f"wrote {out}")
