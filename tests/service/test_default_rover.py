"""Issue 21, must show: the bundled SITL with its defaults (it behaves like a default ArduPilot
Rover: SCHED_LOOP_RATE 50, so SET_MESSAGE_INTERVAL above 40 Hz is DENIED; ~1 Hz default
streams; a 15 s pre-arm period with "PreArm:" STATUSTEXT; 11 s before the EKF origin and
LOCAL_POSITION_NED; boot text on the link) and the service with the shipped config, run as the
README's recipe runs them: one tracking segment of 60 s, converged, the refused rate and the
control loop's 40 Hz reported in the service's output.

No ``--param`` is passed to the SITL (``fast_boot=False``): every boot delay is the default
one, so the run takes ~15 s of pre-arm plus the 60 s of tracking.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ..sitl.helpers import ROOT, free_udp_port, sitl

pytestmark = [pytest.mark.sitl, pytest.mark.slow]


def test_shipped_config_against_the_default_sitl_tracks_60_s_in_one_converged_segment(
    tmp_path: Path,
) -> None:
    port = free_udp_port()
    with sitl(["--out", f"udpout:127.0.0.1:{port}"], fast_boot=False):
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
            timeout=300,
            check=False,
        )
    out = proc.stdout
    assert proc.returncode == 0, out[-3000:] + proc.stderr[-2000:]
    # the refused rate, once per stream, and the loop's rate, once, in the service's output
    assert out.count("stream LOCAL_POSITION_NED: 40 Hz (asked 50 Hz; 50 Hz DENIED)") == 1
    assert out.count("stream ATTITUDE: 40 Hz (asked 50 Hz; 50 Hz DENIED)") == 1
    assert out.count("control loop at 40 Hz, the pose rate (control.rate_hz 50)") == 1
    assert "PreArm:" in out  # the autopilot's reasons while it refused to arm
    (run,) = list((tmp_path / "run").iterdir())
    metrics = json.loads((run / "metrics.json").read_text())
    m = metrics["nn"]  # the shipped controller's name
    why = [(t["t"], t["to"], t["reason"]) for t in m["service"]["transitions"]]
    said = [line for line in out.splitlines() if not line.startswith(("asvpilot ", "  "))]
    assert m["service"]["segments"] == 1, (why, said[-40:])
    assert m["converged"] is True and m["duration_s"] >= 59.0
    assert "segment 1 of 1, controller nn: converged after" in out
    assert "tracking -> failsafe" not in out
