"""The service against a scripted vehicle: tracking, failsafes (stale pose, disarm) with
neutral setpoints, foreign sysid ignored, SIGTERM sends neutral before exiting."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pytest

from ..sitl.helpers import free_udp_port
from .fake_vehicle import FakeVehicle, finite_pwm, neutral
from .helpers import ServiceProc, service_config

pytestmark = pytest.mark.sitl


def _wait_for(pred, timeout: float) -> bool:  # type: ignore[no-untyped-def]
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_failsafes_and_sigterm(tmp_path: Path) -> None:
    port = free_udp_port()
    cfg = service_config(
        tmp_path,
        safety={"stale_timeout_s": 0.3},
        log={"run_dir": str(tmp_path / "runs"), "tlog": True},
    )
    svc = ServiceProc(["--connect", f"udp:127.0.0.1:{port}", "--config", str(cfg)])
    svc.wait_ready()
    veh = FakeVehicle(port)
    veh.start()
    try:
        # tracking: a 17 m error saturates the commands (not neutral)
        assert _wait_for(lambda: any(not neutral(m) for _, m in veh.overrides()), 5.0)

        # stale pose: stop the state stream; neutral within stale_timeout + one tick
        t_stop = time.monotonic()
        veh.send_state = False
        assert _wait_for(lambda: any(neutral(m) for _, m in veh.overrides(t_stop)), 2.0)
        # (the timing itself is a virtual-time test: tests/service/test_core.py::
        # test_tracking_then_stale_pose_failsafe_exactly_one_tick_after_timeout)
        t_neutral = min(t for t, m in veh.overrides(t_stop) if neutral(m))
        latency = t_neutral - t_stop
        time.sleep(0.5)
        assert all(neutral(m) for _, m in veh.overrides(t_neutral))  # stays neutral

        # pose back: tracking resumes
        t_back = time.monotonic()
        veh.send_state = True
        assert _wait_for(lambda: any(not neutral(m) for _, m in veh.overrides(t_back)), 2.0)

        # a foreign system's state is ignored (its wild pose does not change the commands)
        from pymavlink.dialects.v20 import ardupilotmega as mavlink

        from asvpilot.link.codec import MavCodec

        foreign = MavCodec(sysid=7, compid=1)
        for i in range(20):
            veh.extra.append(
                foreign.pack(
                    mavlink.MAVLink_local_position_ned_message(10**6 + i, 500.0, -500.0, 0, 0, 0, 0)
                )
            )

        # disarm: neutral again
        time.sleep(0.3)
        t_dis = time.monotonic()
        veh.armed = False
        assert _wait_for(lambda: any(neutral(m) for _, m in veh.overrides(t_dis)), 2.0)
        t_arm = time.monotonic()
        veh.armed = True
        assert _wait_for(lambda: any(not neutral(m) for _, m in veh.overrides(t_arm)), 3.0)

        # SIGTERM: the last thing the vehicle hears is a neutral setpoint
        assert svc.stop() == 0, svc.errors
        time.sleep(0.3)
        ovr = veh.overrides()
        assert neutral(ovr[-1][1])
        assert all(finite_pwm(m) for _, m in ovr)
    finally:
        veh.stop()
        if svc.proc.poll() is None:
            svc.stop()
    out = svc.output
    assert "tracking -> failsafe: pose stale" in out
    assert "tracking -> failsafe: vehicle disarmed" in out
    assert "failsafe -> tracking: cause cleared" in out
    (run,) = list((tmp_path / "runs").iterdir())
    m = json.loads((run / "metrics.json").read_text())["nn"]["service"]
    assert m["rejected"].get("foreign sysid/compid", 0) == 20
    assert (run / "traffic.tlog").stat().st_size > 1000
    print(f"stale-pose failsafe entry latency {latency * 1e3:.0f} ms")


def test_no_vehicle_and_bad_inputs_exit_codes(tmp_path: Path) -> None:
    port = free_udp_port()
    cfg = service_config(tmp_path, safety={"vehicle_timeout_s": 1.0}, log={"run_dir": None})
    svc = ServiceProc(["--connect", f"udp:127.0.0.1:{port}", "--config", str(cfg)])
    assert svc.wait(timeout=30) == 3
    assert "no HEARTBEAT from sysid 1" in svc.output and "no vehicle after 1 s" in svc.output
    bad = ServiceProc(["--connect", "udp:127.0.0.1:99999"])
    assert bad.wait(timeout=30) == 2
    assert "--connect" in bad.errors and "outside 1-65535" in bad.errors
    missing = ServiceProc(["--config", str(tmp_path / "nope.yaml")])
    assert missing.wait(timeout=30) == 2 and "file not found" in missing.errors
    for text, key, expected in (
        ("link:\n  conect: udp:127.0.0.1:1\n", "link.conect", "unknown key"),
        ("control:\n  rate_hz: fast\n", "control.rate_hz", "a number"),
        ("control:\n  controller: {type: nn, K_c: -3}\n", "control.controller.K_c[0]", "> 0"),
        ("link:\n  connect: bogus:1:2\n", "link.connect", "unknown scheme"),
    ):
        f = tmp_path / "bad.yaml"
        f.write_text(text)
        p = ServiceProc(["--config", str(f), "--no-log"])
        assert p.wait(timeout=30) == 2
        err = " ".join(p.errors.split())
        assert f"{f}: {key}: expected" in err and expected in err, err
        assert "asvpilot: link" not in p.output  # nothing was started
    busy_port = free_udp_port()
    import socket

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", busy_port))
        busy = ServiceProc(["--connect", f"udp:127.0.0.1:{busy_port}", "--no-log"])
        assert busy.wait(timeout=30) == 4 and "address already in use" in busy.output


def test_help_documents_every_option() -> None:
    import subprocess
    import sys

    out = subprocess.run(
        [sys.executable, "-m", "asvpilot.cli", "--help"], capture_output=True, text=True, check=True
    ).stdout
    for opt in (
        "--connect",
        "--config",
        "--duration",
        "--schedule",
        "--rate",
        "--encoder",
        "--arm",
        "--set-manual",
        "--sysid",
        "--signing-key",
        "--run-dir",
        "--no-log",
        "--no-dashboard",
    ):
        assert opt in out
    assert "Exit 0 ok, 2 bad config/option, 3 no vehicle" in " ".join(out.split())


def test_closed_stdout_still_records_transitions_and_sends_neutral_on_sigterm(
    tmp_path: Path,
) -> None:
    """``asvpilot ... | head -1``: stdout goes away; control, transitions and the neutral
    setpoint at SIGTERM must not depend on it."""
    import signal
    import subprocess
    import sys

    from ..sitl.helpers import ROOT

    port = free_udp_port()
    cfg = service_config(tmp_path, log={"run_dir": str(tmp_path / "runs"), "tlog": False})
    proc = subprocess.Popen(
        [sys.executable, "-m", "asvpilot.cli", "--no-dashboard", "--connect",
         f"udp:127.0.0.1:{port}", "--config", str(cfg)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    proc.stdout.readline()  # started
    proc.stdout.close()  # the reader is gone: every later print is EPIPE
    veh = FakeVehicle(port)
    veh.start()
    try:
        assert _wait_for(lambda: any(not neutral(m) for _, m in veh.overrides()), 5.0)
        t_stop = time.monotonic()
        veh.send_state = False  # a transition while stdout is gone
        assert _wait_for(lambda: any(neutral(m) for _, m in veh.overrides(t_stop)), 2.0)
        veh.send_state = True
        time.sleep(1.0)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=15) == 0
        time.sleep(0.2)
    finally:
        veh.stop()
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        assert proc.stderr is not None
        err = proc.stderr.read()
        proc.stderr.close()
    assert err.count("log output disabled") == 1, err
    assert "Traceback" not in err
    assert neutral(veh.overrides()[-1][1])
    (run,) = list((tmp_path / "runs").iterdir())
    m = json.loads((run / "metrics.json").read_text())["nn"]["service"]
    kinds = [(t["from"], t["to"]) for t in m["transitions"]]
    assert ("tracking", "failsafe") in kinds and ("failsafe", "tracking") in kinds
    assert kinds[-1] == ("tracking", "stopped")
