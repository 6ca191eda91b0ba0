"""Virtual-time drivers for the bridge core: a scripted vehicle and a clock, no I/O."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.service.config import ServiceConfig
from asvpilot.service.core import BridgeCore, CoreOutput

ARMED = mavlink.MAV_MODE_FLAG_SAFETY_ARMED | mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED


def config(**sections: dict[str, Any]) -> ServiceConfig:
    """ServiceConfig with sections replaced field by field (``control={"rate_hz": 10}``)."""
    cfg = ServiceConfig()
    changes: dict[str, Any] = {}
    for name, values in sections.items():
        if name == "duration":
            changes[name] = values
            continue
        changes[name] = dataclasses.replace(getattr(cfg, name), **values)
    return dataclasses.replace(cfg, **changes)


def heartbeat(armed: bool = True, mode: int = 0, mav_type: int = 11, autopilot: int = 3) -> Any:
    base = ARMED if armed else mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    return mavlink.MAVLink_heartbeat_message(mav_type, autopilot, base, mode, 4, 3)


def lp(ms: int, x: float = 1.0, y: float = -2.0, vx: float = 0.0, vy: float = 0.0) -> Any:
    return mavlink.MAVLink_local_position_ned_message(ms % (1 << 32), x, y, 0.0, vx, vy, 0.0)


def att(ms: int, yaw: float = 0.3, r: float = 0.0) -> Any:
    return mavlink.MAVLink_attitude_message(ms % (1 << 32), 0.0, 0.0, yaw, 0.0, 0.0, r)


@dataclass
class Script:
    """A vehicle in virtual time: HEARTBEAT at 1 Hz, pose pairs at ``rate_hz``.

    ``boot`` is the vehicle's boot time on the virtual clock (time_boot_ms counts from it);
    ``silent(t)`` True means nothing is sent at t; ``armed`` may be changed mid-run.
    """

    rate_hz: float = 50.0
    armed: bool = True
    mode: int = 0
    boot: float = 0.0
    ms_offset: int = 0
    pose: tuple[float, float, float] = (1.0, -2.0, 0.3)
    silent: Callable[[float], bool] = lambda t: False
    poses: bool = True
    lp_from: float = -1.0
    """LOCAL_POSITION_NED only from this time on (an autopilot waiting for its EKF origin)."""
    next_hb: float = 0.0
    next_pose: float = 0.0
    sent: list[tuple[float, Any]] = field(default_factory=list)

    def due(self, t: float) -> list[Any]:
        out: list[Any] = []
        if self.silent(t):
            return out
        if t + 1e-9 >= self.next_hb:
            self.next_hb = t + 1.0
            out.append(heartbeat(self.armed, self.mode))
        if self.poses and t + 1e-9 >= self.next_pose:
            self.next_pose += 1.0 / self.rate_hz
            if self.next_pose < t:
                self.next_pose = t + 1.0 / self.rate_hz
            ms = round((t - self.boot) * 1000) + self.ms_offset
            x, y, psi = self.pose
            out += [lp(ms, x, y), att(ms, psi)] if t >= self.lp_from else [att(ms, psi)]
        return out


@dataclass
class Run:
    core: BridgeCore
    sent: list[tuple[float, Any]] = field(default_factory=list)
    logs: list[str] = field(default_factory=list)
    rows: list[tuple[float, ...]] = field(default_factory=list)

    stops: list[tuple[float, int]] = field(default_factory=list)

    rates: list[tuple[float, float]] = field(default_factory=list)

    def note(self, t: float, res: CoreOutput) -> None:
        """Record what one core call produced."""
        self.sent += [(t, m) for m in res.messages]
        if res.rate_hz is not None:
            self.rates.append((t, res.rate_hz))
        if res.stop is not None:
            self.stops.append((t, res.stop))

    def of(self, mtype: str, since: float = -1.0) -> list[tuple[float, Any]]:
        return [(t, m) for t, m in self.sent if m.get_type() == mtype and t >= since]

    def transitions(self) -> list[tuple[float, str, str, str]]:
        return [(tr.t, tr.old.value, tr.new.value, tr.reason) for tr in self.core.safety.history]

    def arms(self, since: float = -1.0) -> list[float]:
        return [
            t
            for t, m in self.of("COMMAND_LONG", since)
            if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM and m.param1 == 1
        ]


def make(cfg: ServiceConfig | None = None) -> Run:
    run = Run(core=BridgeCore(cfg or config(), log=lambda s: None, started=0.0))
    run.core.log = run.logs.append
    run.core.tracker.on_row = run.rows.append
    return run


def drive(
    run: Run,
    script: Script,
    t0: float,
    t1: float,
    *,
    step: float = 0.001,
    extra: Callable[[float], list[Any]] | None = None,
) -> None:
    """Advance virtual time from t0 to t1: vehicle messages first, then the due ticks.

    The ticks follow the core's rate like the shell's scheduler: when a call says the
    control rate changed (``rate_hz``), the next tick is one new period later."""
    core = run.core
    period = core.period if not core.tracker.clock.on_state else 0.05
    n = round((t1 - t0) / step)
    next_tick = t0
    for k in range(n + 1):
        t = t0 + k * step
        msgs = script.due(t) + (extra(t) if extra else [])
        for m in msgs:
            res = core.on_message(m, t)
            run.note(t, res)
            if res.rate_hz is not None:
                period, next_tick = 1.0 / res.rate_hz, t + 1.0 / res.rate_hz
        if t + 1e-9 >= next_tick:
            next_tick += period
            res = core.tick(t)
            run.note(t, res)
            if res.rate_hz is not None:
                period, next_tick = 1.0 / res.rate_hz, t + 1.0 / res.rate_hz
