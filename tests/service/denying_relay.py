"""A stand-in for a default ArduPilot Rover's stream limit, between the SITL and the service.

ArduPilot answers SET_MESSAGE_INTERVAL faster than 0.8 x SCHED_LOOP_RATE (50 by default:
40 Hz) with MAV_RESULT_DENIED (docs/ardupilot.md). The bundled SITL does the same once its
SCHED_LOOP_RATE parameter exists; until then this relay does it: it forwards UDP both ways
between a SITL (``--out udpout:127.0.0.1:<vehicle_port>``) and a listening service, and
answers a too-fast SET_MESSAGE_INTERVAL itself with DENIED (as sysid 1 / compid 1) instead
of forwarding it. Used with a SITL whose default streams are slow (``sitl.streams``), so that
an unanswered request leaves the service at ~1 Hz, as on the firmware.
"""

from __future__ import annotations

import socket
import threading
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec

HOST = "127.0.0.1"


class DenyingRelay:
    def __init__(self, vehicle_port: int, service_port: int, limit_hz: float = 40.0) -> None:
        self.limit_hz = limit_hz
        self.service = (HOST, service_port)
        self.vehicle_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.vehicle_sock.bind((HOST, vehicle_port))
        self.vehicle_sock.settimeout(0.2)
        self.service_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.service_sock.bind((HOST, 0))
        self.service_sock.settimeout(0.2)
        self.vehicle_addr: Any = None
        self.parser = MavCodec(sysid=200, compid=1)
        self.acker = MavCodec(sysid=1, compid=1)
        self.denied: list[float] = []
        self.forwarded: list[float] = []
        self._stop = threading.Event()
        self._threads = [
            threading.Thread(target=self._from_vehicle, daemon=True),
            threading.Thread(target=self._from_service, daemon=True),
        ]

    def __enter__(self) -> DenyingRelay:
        for t in self._threads:
            t.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        for t in self._threads:
            t.join(timeout=2)
        self.vehicle_sock.close()
        self.service_sock.close()

    def _from_vehicle(self) -> None:
        while not self._stop.is_set():
            try:
                data, addr = self.vehicle_sock.recvfrom(65535)
            except OSError:
                continue
            self.vehicle_addr = addr
            self.service_sock.sendto(data, self.service)

    def _from_service(self) -> None:
        while not self._stop.is_set():
            try:
                data, _ = self.service_sock.recvfrom(65535)
            except OSError:
                continue
            deny = False
            for m in self.parser.feed(data, datagram=True):
                if (
                    m.get_type() == "COMMAND_LONG"
                    and m.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
                    and m.param2 > 0
                ):
                    hz = 1e6 / m.param2
                    if hz > self.limit_hz + 1e-6:
                        deny = True
                        self.denied.append(hz)
                        ack = mavlink.MAVLink_command_ack_message(
                            m.command, mavlink.MAV_RESULT_DENIED, 0, 0,
                            m.get_srcSystem(), m.get_srcComponent(),
                        )  # fmt: skip
                        self.service_sock.sendto(self.acker.pack(ack), self.service)
                    else:
                        self.forwarded.append(hz)
            if not deny and self.vehicle_addr is not None:
                self.vehicle_sock.sendto(data, self.vehicle_addr)
