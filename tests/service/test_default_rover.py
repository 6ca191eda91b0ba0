"""Issue 21, must show: a vehicle that refuses 50 Hz streams like a default ArduPilot Rover
(SCHED_LOOP_RATE 50: SET_MESSAGE_INTERVAL above 40 Hz DENIED, ~1 Hz default streams) and
the service with the shipped config: one tracking segment of 60 s, converged, the refused
rate reported in the service's output.

The bundled SITL refuses like the firmware once it has SCHED_LOOP_RATE (then it runs with
``--param SCHED_LOOP_RATE=50``); before that, :mod:`tests.service.denying_relay` stands in
for the limit between a SITL with ~1 Hz default streams and the service.
"""

from __future__ import annotations

import contextlib
import json
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from asvpilot_sim.sitl.params import SPECS

from ..sitl.helpers import ROOT, free_udp_port, sitl
from .denying_relay import DenyingRelay

pytestmark = [pytest.mark.sitl, pytest.mark.slow]

NAMES = {s.name for s in SPECS}


@contextlib.contextmanager
def default_rover(tmp: Path, service_port: int) -> Iterator[DenyingRelay | None]:
    """A vehicle that refuses the service's 50 Hz request, streaming to ``service_port``."""
    if "SCHED_LOOP_RATE" in NAMES:  # the SITL does it itself
        args = ["--config", "demo-circle", "--param", "SCHED_LOOP_RATE=50"]
        for fast in ("ASV_PREARM_S", "ASV_EKF_ORIGIN_S"):  # boot delays: not what this shows
            if fast in NAMES:
                args += ["--param", f"{fast}=0"]
        with sitl([*args, "--out", f"udpout:127.0.0.1:{service_port}"]):
            yield None
        return
    scen = yaml.safe_load((ROOT / "config/scenarios/demo-circle.yaml").read_text())
    scen.setdefault("sitl", {})["streams"] = {"local_position_ned": 1.0, "attitude": 1.0}
    path = tmp / "slow-default-streams.yaml"
    path.write_text(yaml.safe_dump(scen))
    vehicle_port = free_udp_port()
    with (
        DenyingRelay(vehicle_port, service_port, limit_hz=40.0) as relay,
        sitl(["--config", str(path), "--out", f"udpout:127.0.0.1:{vehicle_port}"]),
    ):
        yield relay


def test_shipped_config_against_a_default_rover_tracks_60_s_in_one_converged_segment(
    tmp_path: Path,
) -> None:
    port = free_udp_port()
    with default_rover(tmp_path, port) as relay:
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "asvpilot.cli",
                "--connect",
                f"udp:127.0.0.1:{port}",
                "--config",
                str(ROOT / "config/service.yaml"),
                "--arm",
                "--set-manual",
                "--duration",
                "60",
                "--no-dashboard",
                "--run-dir",
                str(tmp_path / "run"),
            ],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=240,
            check=False,
        )
    out = proc.stdout
    assert proc.returncode == 0, out[-3000:] + proc.stderr[-2000:]
    # the refused rate, once per stream, in the service's own output
    assert out.count("stream LOCAL_POSITION_NED: 40 Hz (asked 50 Hz; 50 Hz DENIED)") == 1
    assert out.count("stream ATTITUDE: 40 Hz (asked 50 Hz; 50 Hz DENIED)") == 1
    if relay is not None:
        assert relay.denied and all(hz > 40.0 for hz in relay.denied)
        assert len(relay.denied) <= 4  # a refusal per stream, not one every second
    (run,) = list((tmp_path / "run").iterdir())
    metrics = json.loads((run / "metrics.json").read_text())
    m = metrics["nn"]  # the shipped controller's name
    assert m["service"]["segments"] == 1, m["service"]["transitions"]
    assert m["converged"] is True and m["duration_s"] >= 59.0
    assert "segment 1 of 1, controller nn: converged after" in out
    assert "tracking -> failsafe" not in out
