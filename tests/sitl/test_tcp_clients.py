"""TCP clients of the SITL's ``tcpin`` come and go while a service tracks (issue 17).

On main (6487e83) a client that connected, sent a HEARTBEAT and left stayed in the router
while the vehicle dropped its link: forwarding indexed links by list position and ran before
the handler, so every later setpoint raised IndexError (591 in 10 s), was never applied, and
the SITL's "no setpoint" failsafe held the boat while the service kept tracking.
"""

from __future__ import annotations

import contextlib
import socket
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec

from ..service.helpers import ServiceProc, service_config
from .helpers import ROOT, free_tcp_port, free_udp_port, sitl

pytestmark = pytest.mark.sitl

SCENARIO = ROOT / "config" / "scenarios" / "realistic-circle.yaml"


def _visit(port: int, sysid: int) -> None:
    """Connect, say HEARTBEAT as a GCS would, read a little, leave."""
    codec = MavCodec(sysid=sysid, compid=190)
    with socket.create_connection(("127.0.0.1", port), timeout=2.0) as s:
        s.sendall(codec.pack(mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3)))
        s.settimeout(0.3)
        with contextlib.suppress(TimeoutError):
            s.recv(4096)


def test_tcp_clients_leaving_do_not_break_manual_control_tracking(tmp_path: Path) -> None:
    port, tcp_port = free_udp_port(), free_tcp_port()
    duration = 12.0
    cfg = service_config(
        tmp_path,
        encoder={"type": "manual_control", "force_max": [8.0, 4.0, 2.5]},
        safety={"arm": True, "set_manual": True},
        log={"run_dir": str(tmp_path / "runs"), "tlog": False},
    )
    svc = ServiceProc(
        ["--connect", f"udp:127.0.0.1:{port}", "--config", str(cfg), "--duration", str(duration)]
    )
    svc.wait_ready()
    args = ["--config", str(SCENARIO), "--out", f"udpout:127.0.0.1:{port}"]
    args += ["--out", f"tcpin:127.0.0.1:{tcp_port}"]
    with sitl(args) as proc:
        time.sleep(3.0)  # tracking by now
        for k in range(5):
            _visit(tcp_port, 240 + k)
            time.sleep(0.5)
        assert svc.wait(timeout=duration + 60) == 0, svc.errors + svc.output
    out = proc.output
    assert "handler error" not in out, out[-3000:]
    assert "Failsafe" not in out, out[-3000:]  # the SITL applied every setpoint in time
    last = [ln for ln in out.splitlines() if ln.startswith("sitl t=")][-1]
    setpoints = int(last.split(" sp=")[1].split()[0])
    assert setpoints > 40 * (duration - 3.0), last  # ~50 Hz MANUAL_CONTROL all along


def _acks(s: socket.socket, rx: MavCodec, seconds: float) -> list[int]:
    """COMMAND_ACK results for ARM_DISARM read from ``s`` over ``seconds``."""
    out: list[int] = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        s.settimeout(max(0.01, end - time.monotonic()))
        try:
            data = s.recv(65536)
        except TimeoutError:
            break
        out += [
            m.result
            for m in rx.feed(data)
            if m.get_type() == "COMMAND_ACK" and m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        ]
    return out


def test_each_tcp_client_has_its_own_parser() -> None:
    """A frame split across two clients is no frame: the half from one client and the rest
    from another never make a command (the splice of issue 17); the client's own rest does."""
    tcp_port = free_tcp_port()
    arm = MavCodec(sysid=255, compid=190).pack(
        mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    )
    head, tail = arm[:20], arm[20:]
    with (
        sitl(["--out", f"tcpin:127.0.0.1:{tcp_port}"]) as proc,
        socket.create_connection(("127.0.0.1", tcp_port), timeout=2.0) as a,
        socket.create_connection(("127.0.0.1", tcp_port), timeout=2.0) as b,
    ):
        rx_a, rx_b = MavCodec(sysid=255, compid=190), MavCodec(sysid=255, compid=190)
        time.sleep(0.3)
        a.sendall(head)
        time.sleep(0.2)
        b.sendall(tail)
        assert _acks(a, rx_a, 1.0) == [] and _acks(b, rx_b, 0.1) == []
        a.sendall(tail)  # the rest on the client's own stream: a whole command
        assert _acks(a, rx_a, 2.0) == [mavlink.MAV_RESULT_ACCEPTED]
    assert "Armed (command from 255)" in proc.output
    assert proc.output.count("Armed (") == 1
