"""The project installs and flies outside its checkout (issue 10).

A wheel is built from a copy of the source tree and installed with ``--no-deps`` in a fresh
venv in a temporary folder.  So as not to download numpy, numba and the rest again, the fresh
venv sees the test environment's site-packages through a ``.pth`` file; the project itself then
comes from the wheel, which each test asserts (``gcs.__file__`` is inside the fresh venv).  The
commands run from another temporary folder, without ``PYTHONPATH``: nothing of the checkout is
reachable.  References: the flight's metrics are the behaviour pin's (flown from the checkout
before the restructuring), the shipped files are the checkout's ``configs/`` and ``data/``
byte for byte.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import fpu
import pytest

REPO = Path(__file__).resolve().parent.parent
PIN = json.loads((Path(__file__).parent / "golden" / "behaviour_pin.json").read_text())
WALL_CLOCK = ("wall_time_s", "realtime_factor")
NOT_SOURCE = (".git", ".venv", "build", "dist", "*.egg-info", "runs", "__pycache__",
              ".pytest_cache", ".ruff_cache", ".hypothesis")
NOTICE = "compiling the plant kernels (first run"

pytestmark = pytest.mark.slow


def _env() -> dict[str, str]:
    """The environment less everything that would lead back to the checkout or its venv."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "PYTHONHOME", "PYTHONSTARTUP", "VIRTUAL_ENV",
                        "NUMBA_CACHE_DIR")}
    env["PYTHONNOUSERSITE"] = "1"
    return env


def _run(args, cwd: Path, check: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run([str(a) for a in args], cwd=cwd, env=_env(), capture_output=True,
                          text=True, timeout=900)
    if check and proc.returncode != 0:
        raise AssertionError(f"{' '.join(map(str, args))} exited {proc.returncode}:\n"
                             f"{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}")
    return proc


def _source_copy(dest: Path) -> Path:
    """The working tree without build products: a build in the checkout would reuse its
    ``build/`` folder, whose stale files would go into the wheel."""
    shutil.copytree(REPO, dest, symlinks=True, ignore=shutil.ignore_patterns(*NOT_SOURCE))
    return dest


def _fresh_venv(root: Path) -> Path:
    """A venv without pip that sees this environment's third-party packages; its python."""
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True,
                   env=_env(), timeout=300)
    python = root / "bin" / "python"
    site = Path(_run([python, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=root).stdout.strip())
    ours = sorted({sysconfig.get_paths()["purelib"], sysconfig.get_paths()["platlib"]})
    (site / "test-environment.pth").write_text("\n".join(ours) + "\n")
    return python


def _pip_install(python: Path, *args, cwd: Path) -> None:
    _run([sys.executable, "-m", "pip", "--python", python, "install", "--quiet", "--no-deps",
          "--no-index", "--no-build-isolation", *args], cwd=cwd)


def _assert_from_venv(python: Path, venv: Path, cwd: Path) -> None:
    where = _run([python, "-c", "import core, fnn, gcs, links, sitl_plant as s\n"
                  "for m in (core, fnn, gcs, links, s): print(m.__file__)"], cwd=cwd).stdout
    files = [Path(line) for line in where.split()]
    assert len(files) == 5
    for f in files:
        assert f.is_relative_to(venv), f"{f} is not from the fresh venv {venv}"


def _metrics(out_dir: Path) -> dict:
    metrics = json.loads((out_dir / "metrics.json").read_text())["metrics"]
    return {k: v for k, v in metrics.items() if k not in WALL_CLOCK}


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("wheel")
    src = _source_copy(root / "src")
    _run([sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-index",
          "--no-build-isolation", "--wheel-dir", root / "dist", src], cwd=root)
    (whl,) = (root / "dist").glob("fnn_gcs-*.whl")
    return whl


def test_that_the_wheel_ships_configs_and_data_byte_for_byte(wheel):
    with zipfile.ZipFile(wheel) as z:
        shipped = {n.removeprefix("core/"): z.read(n) for n in z.namelist()
                   if n.startswith(("core/configs/", "core/data/"))}
    expected = {str(p.relative_to(REPO)): p.read_bytes()
                for folder in ("configs", "data") for p in sorted((REPO / folder).rglob("*"))
                if p.is_file()}
    assert sorted(shipped) == sorted(expected)
    assert shipped == expected


def test_that_the_installed_wheel_flies_thesis_no_wind_from_another_folder(wheel, tmp_path):
    venv = tmp_path / "venv"
    python = _fresh_venv(venv)
    _pip_install(python, wheel, cwd=tmp_path)
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    _assert_from_venv(python, venv, cwd)
    gcs = venv / "bin" / "gcs"

    first = _run([gcs, "fly", "thesis-no-wind", "--no-zenoh", "--out", tmp_path / "a"], cwd=cwd)
    assert _metrics(tmp_path / "a") == fpu.as_pinned(PIN["thesis-no-wind/pid/offboard-motors"])
    assert json.loads((tmp_path / "a" / "metrics.json").read_text())["metrics"]["completed"]
    # a fresh install compiles the plant kernels and says so, once; the next run loads them
    assert first.stderr.count(NOTICE) == 1, first.stderr
    second = _run([gcs, "fly", "thesis-no-wind", "--no-zenoh", "--out", tmp_path / "b"], cwd=cwd)
    assert NOTICE not in second.stderr
    assert _metrics(tmp_path / "b") == _metrics(tmp_path / "a")
    assert not (cwd / "runs").exists() and sorted(cwd.iterdir()) == []


def test_that_a_non_editable_pip_install_finds_the_shipped_missions(tmp_path):
    src = _source_copy(tmp_path / "src")
    venv = tmp_path / "venv"
    python = _fresh_venv(venv)
    _pip_install(python, src, cwd=tmp_path)  # `pip install .`: a wheel built in the tree
    shutil.rmtree(src)  # nothing may point back at the source tree
    cwd = tmp_path / "elsewhere"
    cwd.mkdir()
    _assert_from_venv(python, venv, cwd)

    # the symptom was "no such mission file or name (known: )"
    bad = _run([venv / "bin" / "gcs", "fly", "no-such-mission", "--no-zenoh"], cwd=cwd,
               check=False)
    assert bad.returncode == 2
    known = re.search(r"\(known: (.*)\)", bad.stderr)
    assert known, bad.stderr
    assert known.group(1).split(", ") == sorted(p.stem for p in
                                                (REPO / "configs" / "missions").glob("*.yaml"))
    # a mission by name, its vehicle (``configs/vehicles/...`` in the file) and its link profile
    probe = ("import json\nfrom gcs.ground.mission import load_mission\n"
             "from links.profiles import load_profile\nfrom sitl_plant.params import load_vehicle\n"
             "m = load_mission('thesis-no-wind')\n"
             "print(json.dumps([str(m.vehicle_path()), load_vehicle(m.vehicle_path()).mass_kg, "
             "load_profile(m.link).name]))")
    vehicle, mass_kg, link = json.loads(_run([python, "-c", probe], cwd=cwd).stdout)
    assert Path(vehicle).is_relative_to(venv)
    assert Path(vehicle).read_bytes() == (REPO / "configs/vehicles/poyi2014.yaml").read_bytes()
    assert mass_kg == 0.65  # Table 4-1
    assert link == "usb-radio-20ms"
