"""The service as a ground station shows it (issue 21): identity sysid = the vehicle's,
compid 191 (MAV_COMP_ID_ONBOARD_COMPUTER), with the autopilot's GCS sysid set to it.

- Real MAVProxy 1.8.75, headless, started with ``--target-system 1`` (so that it follows every
  component of system 1 instead of locking on 1:1): it prints the service's STATUSTEXT, long
  ones whole (MAVLink 2 chunks), with no command typed.
- QGroundControl's rule, checked with pymavlink on the GCS link: it shows STATUSTEXT of the
  active vehicle only, i.e. messages whose sysid is that of the autopilot's HEARTBEAT. The
  service's messages pass it with the GCS identity, and fail it with the bench default
  (sysid 255), which is why the operator never saw them there.
"""

from __future__ import annotations

import io
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from .helpers import ROOT, free_udp_port, gcs, mavproxy_exe, sitl, wait_for_line

pytestmark = pytest.mark.sitl


def _service(port: int, sysid: int, seconds: float) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "asvpilot.cli",
            "--connect",
            f"udp:127.0.0.1:{port}",
            "--sysid",
            str(sysid),
            "--arm",
            "--set-manual",
            "--duration",
            str(seconds),
            "--no-dashboard",
            "--no-log",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def test_mavproxy_prints_the_services_statustext_with_no_command_typed(tmp_path: Path) -> None:
    pexpect = pytest.importorskip("pexpect")
    exe = mavproxy_exe()
    svc_port, gcs_port = free_udp_port(), free_udp_port()
    outs = ["--out", f"udpout:127.0.0.1:{svc_port}", "--out", f"udpout:127.0.0.1:{gcs_port}"]
    with sitl([*outs, "--param", "SYSID_MYGCS=1"]):
        child = pexpect.spawn(
            sys.executable,
            [
                exe,
                f"--master=udpin:127.0.0.1:{gcs_port}",
                "--target-system",
                "1",
                "--default-modules=cmdlong,param,mode,arm",
            ],
            cwd=str(tmp_path),  # MAVProxy writes mav.tlog / mav.parm where it runs
            encoding="utf-8",
            timeout=40,
        )
        seen = io.StringIO()
        child.logfile_read = seen
        child.expect(r"Detected vehicle 1:1")  # MAVProxy listens: nothing of ours is lost
        svc = _service(svc_port, 1, 6.0)
        try:
            # a text longer than 50 characters arrives whole (chunks reassembled)
            child.expect(r"AP: asvpilot ready: vehicle heartbeat and pose received; \w")
            child.expect(r"AP: asvpilot tracking: vehicle armed and ready")
        finally:
            out = svc.communicate(timeout=60)[0]
            child.sendline("exit")
            child.close(force=True)
    assert svc.returncode == 0, out[-2000:]
    assert "state ready -> tracking" in out


def test_a_default_mavproxy_locks_on_the_autopilot_component_and_drops_the_services_text(
    tmp_path: Path,
) -> None:
    """Why no identity works with a plain ``mavproxy.py --master=...`` (MAVProxy 1.8.75):
    its first autopilot HEARTBEAT sets *both* target_system and target_component (1:1), and
    it handles (and prints) only messages from exactly that system and component. The
    service's STATUSTEXT from 1:191 is dropped until the component lock is lifted
    (``set target_component 0``, or ``--target-system 1`` at start, which skips the lock);
    the very next one is printed then."""
    pexpect = pytest.importorskip("pexpect")
    exe = mavproxy_exe()
    svc_port, gcs_port = free_udp_port(), free_udp_port()
    outs = ["--out", f"udpout:127.0.0.1:{svc_port}", "--out", f"udpout:127.0.0.1:{gcs_port}"]
    with sitl([*outs, "--param", "SYSID_MYGCS=1"]):
        child = pexpect.spawn(
            sys.executable,
            [exe, f"--master=udpin:127.0.0.1:{gcs_port}", "--default-modules=cmdlong,param"],
            cwd=str(tmp_path),
            encoding="utf-8",
            timeout=40,
        )
        seen = io.StringIO()
        child.logfile_read = seen
        child.expect(r"online system 1")  # locked on 1:1 before the service says anything
        svc = _service(svc_port, 1, 8.0)
        try:
            wait_for_line(svc, "state ready -> tracking", 30.0)
            child.expect(pexpect.TIMEOUT, timeout=1.0)  # what MAVProxy printed so far
            before = seen.getvalue()
            child.sendline("set target_component 0")
            child.expect(r"AP: asvpilot stopped")  # the service's last STATUSTEXT
        finally:
            out = svc.communicate(timeout=60)[0]
            child.sendline("exit")
            child.close(force=True)
    assert svc.returncode == 0, out[-2000:]
    assert "AP: asvpilot" not in before, before[-2000:]


def _statustexts(conn: Any, seconds: float) -> tuple[int | None, list[Any]]:
    """The autopilot's sysid (from its HEARTBEAT) and every STATUSTEXT seen."""
    vehicle = None
    texts = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = conn.recv_match(type=["HEARTBEAT", "STATUSTEXT"], blocking=True, timeout=0.2)
        if m is None:
            continue
        if m.get_type() == "HEARTBEAT" and m.autopilot != 8 and m.type != 6:  # a vehicle
            vehicle = m.get_srcSystem() if vehicle is None else vehicle
        elif m.get_type() == "STATUSTEXT":
            texts.append(m)
    return vehicle, texts


@pytest.mark.parametrize(("sysid", "shown"), [(1, True), (255, False)])
def test_qgroundcontrol_rule_shows_the_active_vehicles_messages_only(
    sysid: int, shown: bool
) -> None:
    svc_port, gcs_port = free_udp_port(), free_udp_port()
    outs = ["--out", f"udpout:127.0.0.1:{svc_port}", "--out", f"udpin:127.0.0.1:{gcs_port}"]
    with sitl([*outs, "--param", f"SYSID_MYGCS={sysid}"]):
        conn = gcs(f"udpout:127.0.0.1:{gcs_port}", sysid=254)  # a GCS that is not the service
        conn.mav.heartbeat_send(6, 8, 0, 0, 0)
        svc = _service(svc_port, sysid, 4.0)
        try:
            vehicle, texts = _statustexts(conn, 10.0)
        finally:
            out = svc.communicate(timeout=60)[0]
            conn.close()
    assert "state ready -> tracking" in out, out[-2000:]
    ours = [m for m in texts if m.text.startswith("asvpilot tracking")]
    assert ours, [m.text for m in texts]  # routed to the GCS link either way
    active = [m for m in ours if m.get_srcSystem() == vehicle]  # what QGroundControl shows
    assert vehicle == 1 and bool(active) is shown
    assert all(m.get_srcComponent() == 191 for m in ours)
