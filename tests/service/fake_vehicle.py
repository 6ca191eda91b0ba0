"""A scripted vehicle for service tests: sends HEARTBEAT / LOCAL_POSITION_NED / ATTITUDE to
the service over loopback UDP from a background thread, records what comes back."""

from __future__ import annotations

import math
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec


@dataclass
class FakeVehicle:
    port: int
    sysid: int = 1
    armed: bool = True
    mode: int = 0
    send_state: bool = True
    rate_hz: float = 50.0
    pose: tuple[float, float, float] = (-5.0, -7.0, 0.78)
    received: list[tuple[float, Any]] = field(default_factory=list)
    extra: list[bytes] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.codec = MavCodec(sysid=self.sysid, compid=1)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(0.005)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.boot = time.monotonic()

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5)
        self.sock.close()

    def _send(self, msg: Any) -> None:
        self.sock.sendto(self.codec.pack(msg), ("127.0.0.1", self.port))

    def _run(self) -> None:
        next_state = next_hb = time.monotonic()
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                next_hb = now + 0.5
                base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if self.armed else 0)
                self._send(mavlink.MAVLink_heartbeat_message(11, 3, base, self.mode, 4, 3))
            if now >= next_state:
                next_state += 1.0 / self.rate_hz
                if self.send_state:
                    ms = int((now - self.boot) * 1000)
                    x, y, psi = self.pose
                    self._send(mavlink.MAVLink_local_position_ned_message(ms, x, y, 0, 0, 0, 0))
                    self._send(mavlink.MAVLink_attitude_message(ms, 0, 0, psi, 0, 0, 0))
            while self.extra:
                self.sock.sendto(self.extra.pop(0), ("127.0.0.1", self.port))
            try:
                data = self.sock.recv(65536)
            except (TimeoutError, OSError):
                continue
            t = time.monotonic()
            for m in self.codec.feed(data, datagram=True):
                self.received.append((t, m))

    def overrides(self, since: float = 0.0) -> list[tuple[float, Any]]:
        return [
            (t, m)
            for t, m in list(self.received)
            if m.get_type() == "RC_CHANNELS_OVERRIDE" and t >= since
        ]


def neutral(m: Any) -> bool:
    return (m.chan1_raw, m.chan3_raw, m.chan4_raw) == (1500, 1500, 1500)


def finite_pwm(m: Any) -> bool:
    return all(1000 <= v <= 2000 for v in (m.chan1_raw, m.chan3_raw, m.chan4_raw)) and not any(
        math.isnan(float(v)) for v in (m.chan1_raw, m.chan3_raw, m.chan4_raw)
    )
