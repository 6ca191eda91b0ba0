"""The tools under tools/ run and produce what they promise."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import ROOT, SCENARIOS


def test_bench_quick_emits_json(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, "-m", "tools.bench", "--quick", "--json", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    data = json.loads(out.read_text())
    assert json.loads(proc.stdout) == data
    step = data["controller_step_us"]
    for key in ("step_median_us", "default_median_us", "numpy_median_us"):
        assert step[key] > 0.0
    assert step["speedup_vs_numpy"] == pytest.approx(
        step["numpy_median_us"] / step["step_median_us"]
    )
    assert data["rk4_step_us"]["rk4_step_median_us"] > 0.0
    # one allocation per control tick, offline and in the service core, no forward model
    counts = data["allocations_per_tick"]
    assert set(counts) == {
        "offline_realistic-circle-thrusters",
        "offline_realistic-circle-cybership2",
        "service_core_omni",
    }
    for part in counts.values():
        assert part["ticks"] > 100
        assert part["allocate_per_tick"] == 1.0
        assert part["forward_per_tick"] == 0.0


def test_plot_writes_the_figures(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    run = tmp_path / "run"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "asvpilot_sim.cli",
            "run",
            str(SCENARIOS / "realistic-lawnmower.yaml"),
            "--duration",
            "10",
            "--quiet",
            "--out",
            str(run),
        ],
        check=True,
        capture_output=True,
        timeout=120,
    )
    proc = subprocess.run(
        [sys.executable, "-m", "asvpilot_sim.cli", "plot", str(run)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    )
    figs = sorted((run / "figures").glob("*.png"))
    names = {p.name for p in figs}
    for ctl in ("nn", "pid", "smc"):
        for kind in ("trajectory", "errors", "velocities", "forces"):
            assert f"{ctl}-{kind}.png" in names
    assert "error-norm.png" in names
    assert all(p.stat().st_size > 10_000 for p in figs)  # real pictures, not empty files
    assert len(proc.stdout.splitlines()) == len(figs)


def test_plot_reports_missing_input(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    proc = subprocess.run(
        [sys.executable, "-m", "asvpilot_sim.cli", "plot", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert proc.returncode == 2 and "no <controller>.csv" in proc.stderr
