"""Thruster-level actuators through the real loop: service (with its allocation) + lockstep
SITL (ArduPilot omni mixer + propellers) over UDP == the offline chain, step by step."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from asvpilot.runlog import COLUMNS, SEGMENT_COLUMNS
from asvpilot_sim.equivalence import mavlink_measure
from asvpilot_sim.scenario import load_scenario, run_controller

from ..sitl.helpers import ROOT, free_udp_port, sitl
from .helpers import ServiceProc, nn_entry, service_config

pytestmark = pytest.mark.sitl

SCENARIO = ROOT / "config" / "scenarios" / "realistic-circle-thrusters.yaml"


@pytest.mark.slow
def test_lockstep_thrusters_service_matches_offline_chain(tmp_path: Path) -> None:
    duration = 30.0
    scen = load_scenario(SCENARIO)
    nn = next(c for c in scen.controllers if c.name == "nn_antiwindup")
    alloc = scen.actuators.allocation
    assert alloc is not None
    port = free_udp_port()
    cfg = service_config(
        tmp_path,
        control={
            "schedule": "on_state",
            "rate_hz": scen.control_rate_hz,
            "controller": nn_entry(nn, "freeze"),
        },
        encoder={
            "type": "actuator_control",
            "force_max": [8.0, 4.0, 2.5],
            "allocation": {
                "frame_type": alloc.frame_type,
                "thst_expo": alloc.thst_expo,
                "force_max": list(alloc.force_max),
                "curve_quadratic": alloc.curve_quadratic,
                "reverse_ratio": alloc.reverse_ratio,
            },
        },
        safety={"arm": True, "set_manual": True},
        log={"run_dir": str(tmp_path / "runs"), "tlog": False},
    )
    svc = ServiceProc(
        ["--connect", f"udp:127.0.0.1:{port}", "--config", str(cfg), "--duration", str(duration)]
    )
    svc.wait_ready()
    with sitl(["--config", str(SCENARIO), "--lockstep", "--out", f"udpout:127.0.0.1:{port}"]):
        assert svc.wait(timeout=180) == 0, svc.errors + svc.output
    (d,) = list((tmp_path / "runs").iterdir())
    live = np.loadtxt(d / "service.csv", delimiter=",", skiprows=1).reshape(
        -1, len(SEGMENT_COLUMNS)
    )
    off = run_controller(replace(scen, duration=duration), nn, measure=mavlink_measure)
    n = min(len(live), len(off.data))
    assert n >= int(duration * scen.control_rate_hz)
    cmd = [COLUMNS.index(c) for c in ("tau_cmd_u", "tau_cmd_v", "tau_cmd_r")]
    pose = [COLUMNS.index(c) for c in ("x", "y", "psi")]
    # Only the float32 of the channels in SET_ACTUATOR_CONTROL_TARGET differs.
    diff_cmd = np.abs(live[:n, cmd] - off.data[:n, cmd]).max()
    diff_pose = np.abs(live[:n, pose] - off.data[:n, pose]).max()
    assert diff_pose < 1e-3, diff_pose
    assert diff_cmd < 5e-2, diff_cmd
    # the service logs the tau its allocation model says is delivered: within its full scale
    deliv = [COLUMNS.index(c) for c in ("tau_u", "tau_v", "tau_r")]
    assert np.all(np.abs(live[:n, deliv]) <= np.array([8.2, 8.2, 4.4]))
    # the first 15 s agree to float32 rounding; later the setpoints at the mixer's saturation
    # boundary (the allocation the limits computed is what is sent, one per tick) let the
    # float32 rounding change the mixer's scaling now and then, and learning amplifies it
    early = int(15.0 * scen.control_rate_hz)
    assert np.abs(live[:early, cmd] - off.data[:early, cmd]).max() < 1e-5
    print(f"thrusters lockstep over {n} steps: commands {diff_cmd:.2e}, pose {diff_pose:.2e}")
