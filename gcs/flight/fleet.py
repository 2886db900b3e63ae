"""A fleet in its own process: ``gcs sitl --count N`` as a child, its vehicles reached over
UDP (``fleet_process``), so the vehicles compute on another core while this process runs the
ground stations (``gcs.flight.run.fly_swarm_process``, ``gcs bench swarm``).
"""

from __future__ import annotations

import contextlib
import json
import signal
import socket
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import yaml

from core.modes import OnboardName
from gcs.errors import BadInputError, GcsError
from gcs.flight.options import FlyOptions, onboard_name
from gcs.flight.swarm import DEFAULT_SPACING_M, swarm_from_mission
from gcs.ground.mission import Mission


@dataclass
class FleetProcess:
    """A running ``gcs sitl --count N`` child: its process, the URLs its vehicles are reached
    on (this side's ``udpin``), and, once it has stopped, its ``--report-json``."""

    proc: subprocess.Popen
    urls: list[str]
    report: dict | None = None


def gcs_command(*args: str) -> list[str]:
    return [sys.executable, "-c", "import sys; from gcs.cli import main; sys.exit(main())",
            *args]


def consecutive_udp_ports(n: int, attempts: int = 50) -> list[int]:
    """``n`` consecutive UDP ports of 127.0.0.1 that were free a moment ago."""
    for _ in range(attempts):
        socks: list[socket.socket] = []
        try:
            first = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            socks.append(first)
            first.bind(("127.0.0.1", 0))
            base = first.getsockname()[1]
            if base + n - 1 > 65535:
                continue
            for k in range(1, n):
                sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
                socks.append(sock)
                sock.bind(("127.0.0.1", base + k))
            return list(range(base, base + n))
        except OSError:
            continue
        finally:
            for sock in socks:
                sock.close()
    raise GcsError(f"no {n} consecutive free UDP ports on 127.0.0.1")


@contextlib.contextmanager
def fleet_process(entries: list[tuple[int, Mission]], opts: FlyOptions,
                  spacing_m: float = DEFAULT_SPACING_M,
                  max_s: float = 3600.0) -> Iterator[FleetProcess]:
    """``gcs sitl --count N`` for ``entries`` (from ``swarm_from_mission``: sysids 1..N, vehicle
    k ``spacing_m`` east of vehicle k - 1, the mission's vehicle file, plant and wind) as a child
    process, stopped with SIGTERM on exit.  Refuses what ``gcs sitl`` cannot reproduce of the
    embedded world (other starts or sysids, run variations); the on-board loops are the ones
    ``gcs fly`` would inject (``--onboard``: the FNN attitude loop for fnn controllers)."""
    from core.vehicle import load_vehicle

    mission = entries[0][1]
    expected = swarm_from_mission(mission, len(entries), spacing_m)
    if (tuple(mission.start_ned_m[:2]) != (0.0, 0.0)
            or [s for s, _ in entries] != [s for s, _ in expected]
            or any(m.model_dump() != e.model_dump()
                   for (_, m), (_, e) in zip(entries, expected, strict=True))):
        raise BadInputError("--fleet-process: needs --count N of one mission starting at "
                            "north = east = 0 (gcs sitl places vehicle k spacing * k east)")
    if (opts.mass_scale != 1.0 or opts.compensated or opts.extra_wind_ned_mps is not None
            or tuple(opts.motor_thrust_factor) != (1.0, 1.0, 1.0, 1.0)):
        raise BadInputError("--fleet-process: gcs sitl flies the vehicle file as it is (no mass "
                            "scale, motor factors, compensation or extra wind)")
    onboard = onboard_name(opts)
    onboard_args = ["--onboard", str(onboard)]
    if onboard == OnboardName.FNN and opts.controller_file is not None:
        onboard_args += ["--controller-file", str(opts.controller_file)]
    if load_vehicle(mission.vehicle_path()).ground_down_m != mission.ground_down_m:
        raise BadInputError("--fleet-process: the mission's ground_down_m differs from its "
                            "vehicle file's")
    n = len(entries)
    ports = consecutive_udp_ports(n)
    with tempfile.TemporaryDirectory(prefix="fleet-process-") as tmp:
        report = Path(tmp) / "sitl.json"
        wind = Path(tmp) / "wind.yaml"
        wind.write_text(yaml.safe_dump({"wind": mission.wind_config()}), encoding="utf-8")
        cmd = gcs_command(
            "sitl", "--count", str(n), "--mavlink", f"udpout:127.0.0.1:{ports[0]}",
            "--spacing-m", repr(float(spacing_m)), "--seed", str(opts.seed), "--duration",
            repr(float(max_s)), "--report-json", str(report), "--model", str(opts.plant),
            "--vehicle", str(mission.vehicle_path()), "--wind", str(wind),
            "--sensor-noise" if opts.sensor_noise else "--no-sensor-noise", *onboard_args)
        with open(Path(tmp) / "stderr.txt", "w+b") as err:
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
            child = FleetProcess(proc, [f"udpin:127.0.0.1:{p}" for p in ports])
            try:
                yield child
            finally:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(timeout=30.0)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                err.seek(0)
                text = err.read().decode(errors="replace")
            if proc.returncode != 0 or not report.is_file():
                raise GcsError(f"gcs sitl exited with {proc.returncode}: {text[-500:]}")
            child.report = json.loads(report.read_text(encoding="utf-8"))
