"""The bundled SITL as shipped behaves like a default ArduPilot Rover where the service
depends on it (issue 21), checked with pymavlink's parser on loopback: boot text, ~1 Hz
streams, SET_MESSAGE_INTERVAL above 0.8 x SCHED_LOOP_RATE denied, ARM refused with a PreArm
reason during the pre-arm period, both GCS-sysid parameter names, LOCAL_POSITION_NED only
after the EKF origin. The periods are shortened (3 s, 2 s) to keep the test short; their
defaults are checked in tests/unit/test_sitl_vehicle.py.
"""

from __future__ import annotations

import socket
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .helpers import Sitl, free_udp_port

pytestmark = pytest.mark.sitl

PREARM_S, ORIGIN_S = 3.0, 2.0


class Peer:
    """A raw UDP socket with pymavlink's own parser (so plain text shows as bad data)."""

    def __init__(self, port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", port))
        self.mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
        self.mav.robust_parsing = True
        self.raw: list[bytes] = []
        self.msgs: list[Any] = []
        self.arrivals: list[tuple[float, str]] = []
        """(monotonic time, message type) of everything received."""
        self.addr: Any = None

    def pump(self, seconds: float) -> list[Any]:
        got: list[Any] = []
        end = time.monotonic() + seconds
        while (left := end - time.monotonic()) > 0:
            self.sock.settimeout(left)
            try:
                data, self.addr = self.sock.recvfrom(65536)
            except TimeoutError:
                break
            self.raw.append(data)
            now = time.monotonic()
            for m in self.mav.parse_buffer(data) or []:
                got.append(m)
                self.arrivals.append((now, m.get_type()))
        self.msgs += got
        return got

    def send(self, msg: Any) -> None:
        buf = msg.pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sock.sendto(buf, self.addr)

    def command(self, cmd: int, p1: float, p2: float = 0.0) -> Any:
        self.send(mavlink.MAVLink_command_long_message(1, 1, cmd, 0, p1, p2, 0, 0, 0, 0, 0))
        end = time.monotonic() + 3.0
        while time.monotonic() < end:
            for m in self.pump(0.2):
                if m.get_type() == "COMMAND_ACK" and m.command == cmd:
                    return m
        return None

    def param(self, name: bytes) -> float | None:
        self.send(mavlink.MAVLink_param_request_read_message(1, 1, name, -1))
        end = time.monotonic() + 2.0
        while time.monotonic() < end:
            for m in self.pump(0.05):
                if m.get_type() == "PARAM_VALUE" and m.param_id == name.decode():
                    return float(m.param_value)
        return None


def test_the_shipped_sitl_boots_like_ardupilot() -> None:
    port = free_udp_port()
    peer = Peer(port)
    proc = Sitl(
        [
            "--out",
            f"udpout:127.0.0.1:{port}",
            "--param",
            f"ASV_PREARM_S={PREARM_S}",
            "--param",
            f"ASV_EKF_ORIGIN_S={ORIGIN_S}",
        ],
        fast_boot=False,
    )
    try:
        proc.wait_ready()
        t0 = time.monotonic()
        peer.pump(1.2)
        assert peer.raw[0] == b"Init Gyro**\n"  # plain text first, then MAVLink
        assert any(m.get_type() == "BAD_DATA" for m in peer.msgs)
        assert not any(m.get_type() == "LOCAL_POSITION_NED" for m in peer.msgs)

        # the default loop rate: 50 Hz denied, 40 Hz accepted
        ack = peer.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 20_000)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_DENIED
        ack = peer.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 30, 25_000)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED

        # pre-arm: refused with its reason
        peer.msgs.clear()
        ack = peer.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_FAILED
        assert time.monotonic() - t0 < PREARM_S
        peer.pump(0.3)
        texts = [m.text for m in peer.msgs if m.get_type() == "STATUSTEXT"]
        assert any(t.startswith("PreArm: ") for t in texts), texts

        # both names of the GCS sysid, one value
        assert peer.param(b"MAV_GCS_SYSID") == 255 and peer.param(b"SYSID_MYGCS") == 255
        peer.send(mavlink.MAVLink_param_set_message(1, 1, b"SYSID_MYGCS", 254, 6))
        peer.pump(0.3)
        assert peer.param(b"MAV_GCS_SYSID") == 254
        peer.send(mavlink.MAVLink_param_set_message(1, 1, b"MAV_GCS_SYSID", 255, 6))
        peer.pump(0.3)

        # after the periods: a pose, and ARM accepted
        peer.pump(max(0.0, PREARM_S + 0.3 - (time.monotonic() - t0)))
        poses = [t - t0 for t, kind in peer.arrivals if kind == "LOCAL_POSITION_NED"]
        assert poses and min(poses) > ORIGIN_S - 0.5, poses  # none before the origin
        rate = sum(m.get_type() == "ATTITUDE" for m in peer.pump(1.0))
        assert 30 <= rate <= 45  # the accepted 40 Hz
        ack = peer.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack is not None and ack.result == mavlink.MAV_RESULT_ACCEPTED
    finally:
        peer.sock.close()
        assert proc.stop() == 0, proc.errors
    assert "PreArm: " in proc.output
