"""`gcs plant open-loop`: the JSON contract and bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from gcs.cli import main


def _run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_that_open_loop_json_reports_the_roll_experiment(capsys):
    code, out, _ = _run(capsys, "plant", "open-loop", "--model", "thesis",
                        "--volts", "4.52,4.5198,4.52,4.5202", "--duration", "4", "--json")
    assert code == 0
    res = json.loads(out.strip().splitlines()[-1])
    for key in ("t_s", "position_ned_m", "velocity_ned_mps", "euler_deg", "motor_speed_rad_s"):
        assert key in res
    assert res["t_s"] == pytest.approx(4.0)
    assert res["euler_deg"][0] == pytest.approx(-3.33, abs=0.02)
    assert len(res["motor_speed_rad_s"]) == 4


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--volts", "4.5,4.5,4.5", "--duration", "1"], "--volts"),
        (["--volts", "4.5,4.5,4.5,x", "--duration", "1"], "--volts"),
        (["--volts", "4.5,4.5,4.5,4.5", "--duration", "-1"], "--duration"),
        (["--volts", "4.5,4.5,4.5,4.5", "--duration", "1", "--model", "foo"], "--model"),
        (["--volts", "4.5,4.5,4.5,99", "--duration", "1"], "volts"),
        (["--volts", "4.5,4.5,4.5,4.5", "--duration", "1", "--dt", "0"], "dt"),
    ],
)
def test_that_bad_input_exits_2_with_one_line_naming_the_field(capsys, argv, needle):
    code, out, err = _run(capsys, "plant", "open-loop", *argv)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]


def test_that_the_console_script_exits_2_on_bad_input():
    proc = subprocess.run(
        [sys.executable, "-m", "gcs.cli", "plant", "open-loop", "--volts", "1", "--duration", "1"],
        capture_output=True, text=True, check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
