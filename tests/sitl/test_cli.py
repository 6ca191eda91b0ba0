"""``asvpilot-sim sitl`` refuses every bad argument with one line and exit code 2."""

from __future__ import annotations

import socket
import subprocess
import sys

import pytest

from .helpers import ROOT, free_udp_port

pytestmark = pytest.mark.sitl

OUT = ["--out", "udpout:127.0.0.1:9"]  # never reached: every case fails before sending


@pytest.mark.parametrize(
    "args, says",
    [
        (["--duration", "-1"], "--duration"),
        (["--duration", "0"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--duration", "inf"], "--duration"),
        (["--duration", "soon"], "--duration"),
        (["--sysid", "0"], "--sysid"),
        (["--sysid", "256"], "--sysid"),
        (["--sysid", "one"], "--sysid"),
        (["--param", "RC_OVERRIDE_TIME"], "--param"),
        (["--param", "RC_OVERRIDE_TIME=fast"], "--param"),
        (["--param", "RC_OVERRIDE_TIME=nan"], "--param"),
        (["--param", "RC_OVERRIDE_TIME=-1"], "--param"),
        (["--param", "NO_SUCH_PARAM=1"], "NO_SUCH_PARAM"),
        (["--param", "SCHED_LOOP_RATE=10"], "SCHED_LOOP_RATE"),
        (["--config", "no-such-file.yaml"], "no-such-file"),
        (["--signing-key", "no-such-key.bin"], "no-such-key"),
        (["--out", "udpout:127.0.0.1:70000"], "70000"),
        (["--out", "carrier-pigeon:here"], "carrier-pigeon"),
    ],
)
def test_a_bad_argument_is_one_line_and_exit_2(args: list[str], says: str) -> None:
    cmd = [sys.executable, "-m", "asvpilot_sim.cli", "sitl", "--quiet", *OUT, *args]
    r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith("error") and says in lines[0], lines[0]


def test_a_port_in_use_is_one_line_and_exit_2() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        cmd = [sys.executable, "-m", "asvpilot_sim.cli", "sitl", "--quiet"]
        cmd += ["--out", f"udpout:127.0.0.1:{free_udp_port()}", "--out", f"tcpin:127.0.0.1:{port}"]
        r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=60)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
