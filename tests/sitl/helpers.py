"""Helpers for tests that start the SITL as a real process on loopback."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")  # before pymavlink.mavutil is imported

from pymavlink import mavutil

from asvpilot_sim.sitl.params import FAST_BOOT_ARGS as SITL_FAST_BOOT_ARGS
from asvpilot_sim.sitl.params import SPECS

ROOT = Path(__file__).resolve().parents[2]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def wait_for_line(proc: subprocess.Popen[str], prefix: str, timeout: float) -> str:
    """Read the process's stdout until a line starts with ``prefix``; return what was read."""
    import selectors

    assert proc.stdout is not None
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    seen = ""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            err = proc.stderr.read() if proc.stderr else ""
            raise RuntimeError(f"process exited {proc.returncode}: {err}")
        if sel.select(timeout=0.2):
            line = proc.stdout.readline()
            seen += line
            if line.startswith(prefix):
                return seen
    raise TimeoutError(f"no line starting with {prefix!r} within {timeout} s")


FAST_BOOT_ARGS = list(SITL_FAST_BOOT_ARGS)
N_PARAMS = len(SPECS)
"""Parameters of the ideal-plant SITL (the omni mixer adds its own)."""
"""The SITL as an autopilot configured for a companion, without boot delays
(:data:`asvpilot_sim.sitl.params.FAST_BOOT`): what the tests written before the SITL
behaved like a default ArduPilot (issue 21) expect. ``Sitl(..., fast_boot=False)`` runs the
default, ArduPilot-like vehicle (50 Hz loop: streams up to 40 Hz, 15 s pre-arm, 11 s to the
EKF origin, boot text)."""


class Sitl:
    """A running ``asvpilot-sim sitl`` process; stop() sends SIGTERM and waits."""

    def __init__(self, args: list[str], *, quiet: bool = False, fast_boot: bool = True) -> None:
        # the test's own --param values come later and win
        boot = FAST_BOOT_ARGS if fast_boot else []
        cmd = [sys.executable, "-m", "asvpilot_sim.cli", "sitl", *boot, *args]
        if quiet:
            cmd.append("--quiet")
        self.proc = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.output = ""
        self.errors = ""

    def wait_ready(self, timeout: float = 20.0) -> None:
        """Block until the SITL printed its start line (its links are open)."""
        self.output += wait_for_line(self.proc, "sitl: ", timeout)

    def stop(self, timeout: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            out, err = self.proc.communicate()
        self.output += out
        self.errors += err
        return int(self.proc.returncode)


@contextlib.contextmanager
def sitl(args: list[str], **kw: Any) -> Iterator[Sitl]:
    proc = Sitl(args, **kw)
    try:
        proc.wait_ready()
        yield proc
    finally:
        rc = proc.stop()
        assert rc == 0, f"sitl exit {rc}: {proc.errors[-2000:]}"


def gcs(url: str, sysid: int = 255, compid: int = 190, **kw: Any) -> Any:
    """A pymavlink connection acting as a ground station."""
    conn = mavutil.mavlink_connection(url, source_system=sysid, source_component=compid, **kw)
    conn.WIRE_PROTOCOL_VERSION = "2.0"
    return conn


def wait_msg(conn: Any, mtype: str | list[str], timeout: float = 5.0, cond: Any = None) -> Any:
    """Next message of a type (optionally satisfying ``cond``), or None after ``timeout``."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        m = conn.recv_match(type=mtype, blocking=True, timeout=max(0.01, end - time.monotonic()))
        if m is not None and (cond is None or cond(m)):
            return m
    return None


def drain(conn: Any) -> int:
    """Discard everything already received (so that the next message is fresh)."""
    n = 0
    while conn.recv_match(blocking=False) is not None:
        n += 1
    return n


def latest(conn: Any, mtype: str, timeout: float = 2.0) -> Any:
    """The first message of ``mtype`` received after everything queued was discarded."""
    drain(conn)
    return wait_msg(conn, mtype, timeout)


def command(conn: Any, cmd: int, *params: float, timeout: float = 3.0) -> Any:
    """COMMAND_LONG to sysid 1 / compid 1; return the matching COMMAND_ACK (or None)."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    return wait_msg(conn, "COMMAND_ACK", timeout, cond=lambda m: m.command == cmd)


def rate_of(conn: Any, mtype: str, seconds: float) -> float:
    """Messages per second of one type received over ``seconds``."""
    n = 0
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        m = conn.recv_match(type=mtype, blocking=True, timeout=max(0.01, end - time.monotonic()))
        if m is not None:
            n += 1
    return n / seconds


def missing_peer(what: str) -> Any:
    """A real MAVLink peer is not installed: skip locally, fail in CI (which installs them and
    sets ASVPILOT_REQUIRE_PEERS), so a real-peer test can never pass by not running."""
    import pytest

    if os.environ.get("ASVPILOT_REQUIRE_PEERS"):
        pytest.fail(f"{what} not installed but ASVPILOT_REQUIRE_PEERS is set")
    pytest.skip(f"{what} not installed (extras: test, gcs)", allow_module_level=True)


def mavproxy_exe() -> str:
    """Path of mavproxy.py (the gcs extra), or skip/fail as :func:`missing_peer`."""
    import shutil

    exe = shutil.which("mavproxy.py") or str(Path(sys.executable).parent / "mavproxy.py")
    if not Path(exe).exists():
        missing_peer("MAVProxy")
    return exe
