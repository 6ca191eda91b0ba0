"""The README's demo command runs the whole loop and ends by itself with a summary."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from ..sitl.helpers import ROOT

pytestmark = pytest.mark.sitl


def test_demo_runs_and_summarises(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "asvpilot_sim.cli",
            "demo",
            "--duration",
            "6",
            "--no-dashboard",
            "--run-dir",
            str(tmp_path),
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr + proc.stdout
    out = proc.stdout
    assert "state ready -> tracking" in out and "duration 6 s of tracking reached" in out
    # the demo started the SITL itself: it does not ask whether one is running (issue 21)
    assert "sitl` running?" not in out
    assert "asvpilot summary:" in out and "segment 1 of 1, controller nn:" in out
    # 6 s from 17.8 m off is convergence only: said so, no steady-state figure pretended
    assert "not converged in 6.0 s" in out and "steady state" not in out
    (run,) = list(tmp_path.iterdir())
    assert {p.name for p in run.iterdir()} == {"service.csv", "traffic.tlog", "metrics.json"}
    rows = (run / "service.csv").read_text().splitlines()
    # the demo's SITL is a default Rover (docs/sitl.md): 40 Hz streams, the loop follows
    assert "control loop at 40 Hz, the pose rate (control.rate_hz 50)" in out
    assert "autopilot refuses to arm: PreArm:" in out
    assert 6 * 40 * 0.9 < len(rows) < 6 * 50 * 0.9  # ~40 Hz for 6 s
