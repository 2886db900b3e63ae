"""The core install is enough for flying; a command that needs an extra says which (exit 2).

Each case runs the CLI in a subprocess in which the extras' packages cannot be imported
(``sys.modules[name] = None`` makes ``import name`` raise ImportError, as a missing package
does).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from gcs.flight import FlyOptions, fly

REPO = Path(__file__).resolve().parent.parent
SHORT = str(Path(__file__).parent / "data" / "short-hop.yaml")
#: the packages of the extras train, dask, mavsdk and bench
EXTRAS = ("torch", "dask", "distributed", "mavsdk", "skfuzzy", "networkx")
WALL_CLOCK = ("wall_time_s", "realtime_factor")


def gcs_without_extras(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    code = ("import sys\n"
            f"for name in {EXTRAS!r}:\n"
            "    sys.modules[name] = None\n"
            "from gcs.cli import main\n"
            "sys.exit(main(sys.argv[1:]))\n")
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(REPO)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


@pytest.mark.parametrize(("args", "line"), [
    (["train", "--out", "OUT", "--quiet"],
     "gcs: error: gcs train needs torch, which is not installed: pip install 'fnn-gcs[train]'"),
    (["sweep", str(REPO / "configs" / "sweeps" / "latency-study.yaml"), "--out", "OUT",
      "--executor", "dask://127.0.0.1:9", "--quiet"],
     "gcs: error: --executor dask:// needs distributed, which is not installed: "
     "pip install 'fnn-gcs[dask]'"),
    (["bench", "fnn", "--json"],
     "gcs: error: gcs bench fnn needs skfuzzy, which is not installed: "
     "pip install 'fnn-gcs[bench]'"),
], ids=["train", "sweep-dask", "bench-fnn"])
def test_that_a_command_missing_its_extra_says_which_and_writes_nothing(args, line, tmp_path):
    proc = gcs_without_extras(args, tmp_path)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [line]
    assert proc.stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_that_flying_the_fuzzy_neural_controller_needs_no_extra(tmp_path):
    proc = gcs_without_extras(["fly", SHORT, "--controller", "fnn", "--no-zenoh", "--out",
                               str(tmp_path / "run")], tmp_path)
    assert proc.returncode == 0, proc.stderr
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())["metrics"]
    # the reference: the same flight in this process, where every extra is installed
    ref = fly(FlyOptions(mission=SHORT, controller="fnn", seed=0, write_records=False)).metrics
    assert metrics["completed"]
    assert ({k: v for k, v in metrics.items() if k not in WALL_CLOCK}
            == {k: v for k, v in ref.items() if k not in WALL_CLOCK})
