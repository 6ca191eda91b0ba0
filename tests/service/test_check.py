"""``asvpilot --check``: the rules on parameter sets, and the command against the SITL."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import pytest

from asvpilot.check import evaluate, signing_findings
from asvpilot.service.config import ServiceConfig

from ..sitl.helpers import ROOT, free_udp_port, sitl

#: A Rover boat set up as docs/ardupilot.md says (config/ardupilot-rover-boat.parm).
GOOD = {
    "FRAME_CLASS": 2,
    "FRAME_TYPE": 2,
    "SCHED_LOOP_RATE": 100,
    "MAV_GCS_SYSID": 255,
    "RC_OVERRIDE_TIME": 1.0,
    "RCMAP_THROTTLE": 3,
    "RCMAP_ROLL": 1,
    "RCMAP_YAW": 4,
    "PILOT_STEER_TYPE": 3,
    "FS_GCS_ENABLE": 1,
    "FS_ACTION": 2,
}


def _levels(params: dict[str, float], cfg: ServiceConfig | None = None) -> dict[str, str]:
    return {f.name: f.level for f in evaluate(params, cfg or ServiceConfig())}


def test_a_boat_set_up_as_documented_passes() -> None:
    assert set(_levels(GOOD).values()) == {"ok"}


def test_the_parm_file_is_the_documented_set() -> None:
    """config/ardupilot-rover-boat.parm sets what the check wants (MAVProxy's format)."""
    values = {}
    for line in (ROOT / "config/ardupilot-rover-boat.parm").read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            name, value = line.replace(",", " ").split()
            values[name] = float(value)
    for name, want in GOOD.items():
        assert values[name] == want, name
    assert set(_levels(values).values()) == {"ok"}


@pytest.mark.parametrize(
    ("change", "name", "level"),
    [
        ({"SCHED_LOOP_RATE": 50}, "SCHED_LOOP_RATE", "error"),  # Rover's default: 50 Hz denied
        ({"FRAME_CLASS": 1}, "FRAME_CLASS", "error"),
        ({"FRAME_TYPE": 0}, "FRAME_TYPE", "error"),
        ({"MAV_GCS_SYSID": 254}, "MAV_GCS_SYSID", "error"),
        ({"RC_OVERRIDE_TIME": 0}, "RC_OVERRIDE_TIME", "error"),
        ({"RC_OVERRIDE_TIME": -1}, "RC_OVERRIDE_TIME", "error"),
        ({"RC_OVERRIDE_TIME": 10}, "RC_OVERRIDE_TIME", "warning"),
        ({"RC_OPTIONS": 2}, "RC_OPTIONS", "error"),
        ({"RCMAP_YAW": 2}, "RCMAP_YAW", "error"),
        ({"PILOT_STEER_TYPE": 0}, "PILOT_STEER_TYPE", "warning"),
        ({"FS_GCS_ENABLE": 0}, "FS_GCS_ENABLE", "warning"),
        ({"FS_ACTION": 0}, "FS_ACTION", "warning"),
    ],
)
def test_each_wrong_setting_is_named(change: dict[str, float], name: str, level: str) -> None:
    assert _levels({**GOOD, **change})[name] == level


def test_older_firmware_is_checked_under_sysid_mygcs() -> None:
    old = {k: v for k, v in GOOD.items() if k != "MAV_GCS_SYSID"}
    assert _levels({**old, "SYSID_MYGCS": 255})["SYSID_MYGCS"] == "ok"
    assert _levels({**old, "SYSID_MYGCS": 200})["SYSID_MYGCS"] == "error"
    assert _levels(old)["MAV_GCS_SYSID"] == "error"  # neither name: cannot tell


def test_the_stream_rule_follows_the_configured_rate() -> None:
    cfg = ServiceConfig()
    slow = dataclasses.replace(cfg, link=dataclasses.replace(cfg.link, stream_hz=40.0))
    assert _levels({**GOOD, "SCHED_LOOP_RATE": 50}, slow)["SCHED_LOOP_RATE"] == "ok"
    text = " ".join(f.text for f in evaluate({**GOOD, "SCHED_LOOP_RATE": 50}, cfg))
    assert "above 40 Hz are DENIED" in text and "SCHED_LOOP_RATE >= 63" in text


def test_signing_mismatch_says_which_side() -> None:
    (f,) = signing_findings(we_sign=False, vehicle_signed=5, vehicle_unsigned=0)
    assert f.level == "error" and "has no key" in f.text
    (f,) = signing_findings(we_sign=True, vehicle_signed=0, vehicle_unsigned=5)
    assert f.level == "warning" and "vehicle's packets are unsigned" in f.text


@pytest.mark.sitl
def test_check_against_the_sitl_names_a_wrong_gcs_sysid() -> None:
    port = free_udp_port()
    with sitl(["--out", f"udpout:127.0.0.1:{port}", "--param", "SYSID_MYGCS=42"]):
        proc = subprocess.run(
            [sys.executable, "-m", "asvpilot.cli", "--check", "--connect", f"udp:127.0.0.1:{port}"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
            check=False,
        )
    assert proc.returncode == 1, proc.stdout + proc.stderr
    # the SITL reports both names (as one value); the current one is named
    assert "error: MAV_GCS_SYSID: is 42, the service sends as sysid 255" in proc.stdout
    assert "ok: RCMAP_THROTTLE" in proc.stdout and "Traceback" not in proc.stderr


@pytest.mark.sitl
def test_check_without_a_vehicle_exits_3() -> None:
    port = free_udp_port()
    proc = subprocess.run(
        [sys.executable, "-m", "asvpilot.cli", "--check", "--connect", f"udp:127.0.0.1:{port}"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
        env=None,
    )
    assert proc.returncode == 3 and "no HEARTBEAT from sysid 1" in proc.stdout
