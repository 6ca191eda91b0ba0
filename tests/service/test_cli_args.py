"""``asvpilot`` with every bad argument it takes: one line on stderr, its exit code, never a
traceback; a refused TCP connection is reported at once (exit 4); Ctrl-C while starting
exits cleanly (real processes: the imports and argparse are what is tested)."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ..sitl.helpers import ROOT, free_tcp_port

pytestmark = pytest.mark.sitl


def _run(args: list[str], timeout: float = 60.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "asvpilot.cli", "--no-dashboard", "--no-log", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def _bad_args(tmp: Path) -> list[tuple[list[str], str]]:
    key = tmp / "short.key"
    key.write_bytes(b"0123")
    key.chmod(0o600)
    return [
        (["--connect", "bogus:1:2"], "unknown scheme"),
        (["--connect", "udp:127.0.0.1:70000"], "outside 1-65535"),
        (["--connect", "udp:127.0.0.1"], "HOST:PORT"),
        (["--connect", ""], "empty connection string"),
        (["--connect", "/dev/ttyUSB0:fast"], "baud rate"),
        (["--config", str(tmp / "nope.yaml")], "file not found"),
        (["--config", str(tmp)], str(tmp)),
        (["--duration", "-1"], "--duration"),
        (["--duration", "0"], "--duration"),
        (["--duration", "nan"], "--duration"),
        (["--duration", "inf"], "--duration"),
        (["--duration", "soon"], "--duration"),
        (["--rate", "0"], "--rate"),
        (["--rate", "5000"], "--rate"),
        (["--rate", "nan"], "--rate"),
        (["--rate", "fast"], "--rate"),
        (["--schedule", "sometimes"], "--schedule"),
        (["--encoder", "pwm"], "--encoder"),
        (["--sysid", "0"], "--sysid"),
        (["--sysid", "256"], "--sysid"),
        (["--sysid", "one"], "--sysid"),
        (["--signing-key", str(tmp / "missing.key")], "missing.key"),
        (["--signing-key", str(key)], "short.key"),
        (["--signing-key", "/dev/zero"], "/dev/zero"),
        (["--frobnicate"], "unrecognized arguments"),
        (["positional"], "unrecognized arguments"),
        (["--connect"], "--connect"),
    ]


def test_every_bad_argument_is_one_line_and_exit_2(tmp_path: Path) -> None:
    failures = []
    for args, expected in _bad_args(tmp_path):
        p = _run(args)
        lines = p.stderr.strip().splitlines()
        ok = p.returncode == 2 and len(lines) == 1 and expected in lines[0]
        if not ok or "Traceback" in p.stderr + p.stdout or "asvpilot: link" in p.stdout:
            failures.append((args, p.returncode, p.stderr, p.stdout[-300:]))
    assert failures == []


def test_a_refused_tcp_connection_is_reported_at_once_with_exit_4() -> None:
    port = free_tcp_port()  # nobody listens there
    p = _run(["--connect", f"tcp:127.0.0.1:{port}"])
    assert p.returncode == 4, p.stderr + p.stdout
    lines = (p.stdout + p.stderr).strip().splitlines()
    assert [line for line in lines if "connection refused" in line], lines
    assert "Traceback" not in p.stderr
    assert not [line for line in lines if "no HEARTBEAT" in line]  # it did not wait for one


def test_a_busy_udp_port_is_exit_4() -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        p = _run(["--connect", f"udp:127.0.0.1:{s.getsockname()[1]}"])
    assert p.returncode == 4 and "address already in use" in p.stdout
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("after_lines", [0, 1])
def test_ctrl_c_while_starting_exits_cleanly(after_lines: int) -> None:
    """SIGINT as soon as ``main`` runs (its imports take ~1 s: numpy, pymavlink, the
    controller), and right after the start line: no traceback, at most one line on stderr.
    (The console script imports only the standard library before ``main``.)"""
    proc = subprocess.Popen(
        [sys.executable, "-u", "-c", "import sys; from asvpilot.cli import main; "
         "print('go', flush=True); sys.exit(main(['--no-dashboard', '--no-log']))"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert proc.stdout is not None
    for _ in range(1 + after_lines):
        proc.stdout.readline()
    time.sleep(0.05)  # inside main (not between the wrapper's statements)
    proc.send_signal(signal.SIGINT)
    _out, err = proc.communicate(timeout=30)
    assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
    assert proc.returncode in (0, 130), (proc.returncode, err)
    assert len(err.strip().splitlines()) <= 1, err
