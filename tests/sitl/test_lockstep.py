"""Lockstep: one control period per setpoint, deterministic, and the same physics offline."""

from __future__ import annotations

import math

import pytest

from asvpilot_sim.scenario import build_plant
from asvpilot_sim.sitl.plantfile import load_sitl_file
from tools.lockstep_client import run_client

from .helpers import ROOT, Sitl, free_udp_port

pytestmark = pytest.mark.sitl

PLANT = str(ROOT / "tests" / "sitl" / "plant-at-rest.yaml")


def _run(duration: float) -> tuple[dict, str]:  # type: ignore[type-arg]
    port = free_udp_port()
    procs: list[Sitl] = []

    def start() -> None:
        p = Sitl(
            [
                "--config",
                PLANT,
                "--lockstep",
                "--out",
                f"udpout:127.0.0.1:{port}",
                "--duration",
                str(duration),
            ]
        )
        procs.append(p)

    res = run_client(port, throttle_pwm=1700, ready=start)
    # stops by itself at --duration (a bound, not a measurement: ~17 s idle, 60 s was too
    # short beside three CPU-bound workers in one loaded CI run)
    assert procs[0].proc.wait(timeout=240) == 0
    procs[0].stop()
    return res, procs[0].output


@pytest.mark.slow
def test_lockstep_300_s_matches_offline_plant_and_is_deterministic() -> None:
    res, out = _run(300.0)
    # one state per 20 ms step, t = 0 .. 300 s inclusive, none lost, no lockstep timeout
    assert res["steps"] == 15001
    times = [s[0] for s in res["states"]]
    assert times == [20 * k for k in range(15001)]
    # the same force sequence applied to the plant offline gives the same end state:
    # throttle 1700 us = 0.4 -> 3.2 N surge from step 0 (armed before the first override)
    cfg = load_sitl_file(PLANT)
    plant = build_plant(cfg)
    for _ in range(15000):
        plant.advance((3.2, 0.0, 0.0), 0.02)
    t_ms, x, y, yaw, vx = res["final"]
    assert t_ms == 300_000
    vn = plant.u * math.cos(plant.psi) - plant.v * math.sin(plant.psi)
    assert vx == pytest.approx(vn, abs=1e-5)
    assert x == pytest.approx(plant.x, abs=1e-4 * max(1.0, abs(plant.x)))
    assert y == pytest.approx(plant.y, abs=1e-4 * max(1.0, abs(plant.y)))
    assert yaw == pytest.approx(plant.psi, abs=1e-6)
    assert abs(plant.x - 3.0) > 100.0  # it really moved (~0.6 m/s for 300 s)
    assert "lockstep" in out
    # a second run is bit-identical
    again, _ = _run(20.0)
    assert again["states"] == res["states"][: len(again["states"])]
    print(f"lockstep speed-up: {res['speedup']:.1f}x real time ({res['wall_s']:.2f} s wall)")


def test_lockstep_does_not_wait_for_setpoints_while_nobody_can_arm(tmp_path: object) -> None:
    """During the pre-arm period (0.5 s here) the steps advance at real-time pace without
    waiting; after it every step waits for a setpoint (none comes: each one times out)."""
    from pathlib import Path

    plant = Path(str(tmp_path)) / "plant.yaml"
    plant.write_text(Path(PLANT).read_text() + "sitl: {lockstep_timeout_s: 0.05}\n")
    proc = Sitl(
        [
            "--config",
            str(plant),
            "--lockstep",
            "--out",
            f"udpout:127.0.0.1:{free_udp_port()}",
            "--duration",
            "0.7",
            "--param",
            "ASV_PREARM_S=0.5",
        ]
    )
    assert proc.proc.wait(timeout=60) == 0
    proc.stop()
    final = proc.output.strip().splitlines()[-1]
    assert "lockstep_timeouts=10" in final, final  # steps 25..34 (t = 0.5 .. 0.68 s)
