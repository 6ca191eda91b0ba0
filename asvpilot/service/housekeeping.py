"""What the core does on every tick besides the policy and the control step: our
HEARTBEAT and NAMED_VALUE_FLOAT telemetry (:class:`Periodic`), the GCS-sysid parameter reads,
the stream requests and the loop rate that follows them, command expiry (:class:`Housekeeping`).
Pure: time passed in, messages and notices returned."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from asvpilot.service import messages
from asvpilot.service.config import ServiceConfig
from asvpilot.service.diagnosis import Diagnosis
from asvpilot.service.streams import Commands, PoseRate, StreamRequests

__all__ = ["Chores", "Housekeeping", "Periodic"]


class Periodic:
    """Our HEARTBEAT at ``link.heartbeat_hz``; NAMED_VALUE_FLOAT telemetry while tracking."""

    def __init__(self, cfg: ServiceConfig, started: float) -> None:
        self.heartbeat_period = 1.0 / cfg.link.heartbeat_hz
        self.telemetry_hz = cfg.log.telemetry_hz
        self.started = started
        self.next_heartbeat = started
        self.next_telemetry = started

    def heartbeat(self, now: float) -> list[Any]:
        if now < self.next_heartbeat:
            return []
        self.next_heartbeat = now + self.heartbeat_period
        return [messages.heartbeat()]

    def telemetry(self, now: float, tracking: bool, rep: Any) -> list[Any]:
        """trk_err (error norm (41)) and W_norm at ``log.telemetry_hz``, from ``rep``."""
        hz = self.telemetry_hz
        if hz <= 0 or now < self.next_telemetry or not tracking:
            return []
        self.next_telemetry = now + 1.0 / hz
        if rep is None:
            return []
        e = rep.e_eta
        ms = int((now - self.started) * 1000)
        err = math.sqrt(e[0] ** 2 + e[1] ** 2 + e[2] ** 2)
        return [
            messages.named_value_float(ms, b"trk_err", err),
            messages.named_value_float(ms, b"W_norm", rep.w_norm),
        ]


@dataclass
class Chores:
    """What one round of housekeeping produced."""

    messages: list[Any] = field(default_factory=list)
    notices: list[str] = field(default_factory=list)
    """For the operator, each once (a refused rate, a slow stream, the loop's new rate)."""
    rate_hz: float | None = None
    """The control loop's new rate (:meth:`PoseRate.follow`), or None."""


class Housekeeping:
    """One round per tick (see the module docstring)."""

    def __init__(
        self,
        cfg: ServiceConfig,
        *,
        started: float,
        streams: StreamRequests,
        pose_rate: PoseRate,
        commands: Commands,
        diagnosis: Diagnosis,
    ) -> None:
        self.target = (cfg.link.vehicle_sysid, cfg.link.vehicle_compid)
        self.periodic = Periodic(cfg, started)
        self.streams = streams
        self.pose_rate = pose_rate
        self.commands = commands
        self.diagnosis = diagnosis

    def run(self, now: float, *, vehicle_seen: bool, control_hz: float) -> Chores:
        out = Chores(self.periodic.heartbeat(now))
        if vehicle_seen:
            out.messages += self.diagnosis.requests(now, self.target)
            request, out.notices = self.streams.request(now, self.commands)
            # fixed schedule: the loop runs at the pose streams' settled rate, told once
            out.rate_hz, text = self.pose_rate.follow(self.streams.settled_hz(), control_hz)
            if text:
                out.notices.append(text)
            if request is not None:
                out.messages.append(request)
        self.commands.expire(now)
        return out
