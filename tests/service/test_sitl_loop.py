"""The whole loop with real processes on loopback: SITL + asvpilot service."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from asvpilot.runlog import COLUMNS, SEGMENT_COLUMNS
from asvpilot_sim.equivalence import mavlink_actuate_for, mavlink_measure
from asvpilot_sim.scenario import load_scenario, run_controller

from ..sitl.helpers import ROOT, free_udp_port, sitl
from .helpers import ServiceProc, nn_entry, service_config

pytestmark = pytest.mark.sitl

SCENARIO = ROOT / "config" / "scenarios" / "realistic-circle.yaml"


def _run_dir_csv(run_dir: Path) -> tuple[np.ndarray, dict]:  # type: ignore[type-arg]
    (d,) = list(run_dir.iterdir())
    data = np.loadtxt(d / "service.csv", delimiter=",", skiprows=1).reshape(
        -1, len(SEGMENT_COLUMNS)
    )
    return data, json.loads((d / "metrics.json").read_text())


def test_lockstep_service_computes_what_the_core_computes(tmp_path: Path) -> None:
    """SITL --lockstep + service on_state over UDP == the offline runner with the MAVLink
    round trip (float32 state and commands) applied, step by step."""
    duration = 60.0
    scen = load_scenario(SCENARIO)
    nn = scen.controllers[0]
    port = free_udp_port()
    cfg = service_config(
        tmp_path,
        control={
            "schedule": "on_state",
            "rate_hz": scen.control_rate_hz,
            "controller": nn_entry(nn, "off"),
        },
        encoder={"type": "actuator_control", "force_max": [8.0, 4.0, 2.5]},
        safety={"arm": True, "set_manual": True},
        log={"run_dir": str(tmp_path / "runs"), "tlog": False},
    )
    svc = ServiceProc(
        ["--connect", f"udp:127.0.0.1:{port}", "--config", str(cfg), "--duration", str(duration)]
    )
    svc.wait_ready()  # listening before the SITL publishes its first state
    with sitl(["--config", str(SCENARIO), "--lockstep", "--out", f"udpout:127.0.0.1:{port}"]):
        assert svc.wait(timeout=120) == 0, svc.errors + svc.output
    live, summary = _run_dir_csv(tmp_path / "runs")
    # metrics.json records the resolved controller: every key, its value and its source
    resolved = summary["nn"]["controller_config"]
    assert resolved["type"] == {"value": "nn_as_specified", "source": "file"}
    assert resolved["anti_windup"] == {"value": "off", "source": "file"}
    assert resolved["box"] == {"value": "none", "source": "default"}
    off = run_controller(
        scen.__class__(**{**scen.__dict__, "duration": duration}),
        nn,
        measure=mavlink_measure,
        actuate=mavlink_actuate_for((8.0, 4.0, 2.5)),
    )
    n = min(len(live), len(off.data))
    assert n >= int(duration * scen.control_rate_hz)  # every step is there
    cols = [COLUMNS.index(c) for c in ("t", "tau_cmd_u", "tau_cmd_v", "tau_cmd_r", "w_norm")]
    # The service logs the pose it was sent (float32); the offline log has the true pose.
    pose = [COLUMNS.index(c) for c in ("x", "y", "psi")]
    diff_cmd = np.abs(live[:n, cols] - off.data[:n, cols]).max()
    diff_pose = np.abs(live[:n, pose] - off.data[:n, pose]).max()
    assert diff_cmd < 1e-9, diff_cmd
    assert diff_pose < 1e-5, diff_pose  # float32 of a ~10 m position: ulp ~1e-6
    print(f"lockstep equivalence over {n} steps: commands {diff_cmd:.2e}, pose {diff_pose:.2e}")


def _rms(data: np.ndarray, t0: float, t1: float) -> float:
    t = data[:, 0]
    sel = (t >= t0) & (t <= t1)
    e = data[sel][:, [COLUMNS.index(c) for c in ("e_x", "e_y", "e_psi")]]
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


@pytest.mark.slow
def test_realtime_loop_tracks_like_the_offline_runner(tmp_path: Path) -> None:
    """SITL in real time + service at 50 Hz on realistic-circle for 100 s: steady-state RMS
    (60-100 s, after the ~50 s approach) within 2x of the offline runner's."""
    duration, window = 100.0, (60.0, 100.0)
    port = free_udp_port()
    cfg = service_config(
        tmp_path,
        safety={"arm": True, "set_manual": True},
        log={"run_dir": str(tmp_path / "runs"), "tlog": True},
    )
    svc = ServiceProc(
        ["--connect", f"udp:127.0.0.1:{port}", "--config", str(cfg), "--duration", str(duration)]
    )
    svc.wait_ready()
    with sitl(["--config", str(SCENARIO), "--out", f"udpout:127.0.0.1:{port}"]):
        assert svc.wait(timeout=duration + 60) == 0, svc.errors + svc.output
    data, m = _run_dir_csv(tmp_path / "runs")
    live = m["nn"]
    scen = load_scenario(SCENARIO)
    off_cfg = scen.__class__(**{**scen.__dict__, "duration": duration, "control_rate_hz": 50.0})
    ctl = next(c for c in scen.controllers if c.name == "nn_default")  # as config/service.yaml
    off = run_controller(off_cfg, ctl)
    rms_live, rms_off = _rms(data, *window), _rms(off.data, *window)
    assert rms_live <= 2.0 * rms_off, (rms_live, rms_off)
    assert max(live["max_abs_tau"]) <= 8.0 + 1e-9
    assert live["service"]["lateness_ms"]["missed"] <= 0.01 * live["service"]["steps"]
    assert live["service"]["rx_malformed"] == 0 and live["service"]["rx_lost"] == 0
    print(
        f"real-time loop: RMS {rms_live:.4f} m vs offline {rms_off:.4f} m over {window} s; "
        f"lateness {live['service']['lateness_ms']}"
    )
