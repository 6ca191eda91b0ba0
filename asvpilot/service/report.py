"""What the service reports: the dashboard / status-line snapshot and the run summary
(metrics.json's ``service`` block). Pure reads of the shell's and the core's state."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Any

from asvpilot.service.vehicle_link import Latch

if TYPE_CHECKING:
    from asvpilot.service.runner import Service

__all__ = [
    "ControlView",
    "LinkView",
    "LoopView",
    "Snapshot",
    "VehicleView",
    "rejected",
    "snapshot",
    "status_line",
    "summary",
]

Vec3 = tuple[float, float, float]
_SHOWN = ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT")


@dataclass
class LinkView:
    """The link: rates and ages of the streams, packet counters, rejections."""

    url: str
    rates: dict[str, float]
    ages: dict[str, float]
    rx_packets: int
    rx_malformed: int
    rx_lost: int
    rejected: dict[str, int]
    rx_text: int = 0
    """Plain-text runs on the link (an autopilot's boot messages), apart from malformed."""
    last_text: str = ""


@dataclass
class VehicleView:
    armed: bool
    mode: int | None
    disarm_latched: bool = False


@dataclass
class ControlView:
    """The control step: pose, reference, errors, commands, ||W||, segment progress."""

    eta: Vec3 | None
    ref: Vec3 | None
    err: Vec3 | None
    tau_cmd: Vec3
    tau_norm: Vec3
    tau_sat: tuple[bool, bool, bool]
    w_norm: float
    tracking_s: float
    steps: int
    segment: int = 0


@dataclass
class LoopView:
    """The loop's timing [Hz, ms]."""

    loop_hz: float
    late_p50_ms: float
    late_p99_ms: float
    missed: int
    latency_p50_ms: float
    latency_p99_ms: float
    pose_age_p90_ms: float = math.nan


@dataclass
class Snapshot:
    """Everything the dashboard and the status line show, copied once per refresh: the
    state and its reason, and one record each for the link, the vehicle, the control step
    and the loop's timing."""

    state: str
    reason: str
    link: LinkView
    vehicle: VehicleView
    control: ControlView
    loop: LoopView

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Snapshot:
        """From :func:`dataclasses.asdict` output (the dashboard's wire format); unknown keys
        are ignored, a missing or mistyped record raises TypeError."""
        parts: dict[str, Any] = {}
        for name, kind in (
            ("link", LinkView),
            ("vehicle", VehicleView),
            ("control", ControlView),
            ("loop", LoopView),
        ):
            raw = d.get(name)
            if not isinstance(raw, dict):
                raise TypeError(f"{name}: not a record")
            names = {f.name for f in fields(kind)}
            parts[name] = kind(**{k: v for k, v in raw.items() if k in names})
        return cls(state=str(d["state"]), reason=str(d.get("reason", "")), **parts)


def snapshot(svc: Service, now: float) -> Snapshot:
    """What the dashboard and the status line show at ``now``."""
    core = svc.core
    tr = core.tracker
    rep = tr.last_report
    ref = tr.last_ref
    eta = core.state.eta_nu()[0] if core.state.complete else None
    sched = svc.scheduler
    c = svc.codec.counters
    return Snapshot(
        state=core.safety.state.value,
        reason=core.safety.reason,
        link=LinkView(
            url=str(svc.url),
            rates={m: core.streams.rates.rate(m, now) for m in _SHOWN},
            ages={m: now - t for m, t in core.streams.rates.last_seen.items() if m in _SHOWN},
            rx_packets=c.rx_packets,
            rx_malformed=c.rx_malformed,
            rx_lost=c.rx_lost,
            rejected=svc.rejected(),
            rx_text=c.rx_text,
            last_text=c.last_text,
        ),
        vehicle=VehicleView(
            armed=core.vehicle.armed,
            mode=core.vehicle.mode,
            disarm_latched=core.vehicle.latch is not Latch.NONE,
        ),
        control=ControlView(
            eta=eta,
            ref=(ref.x_d, ref.y_d, ref.psi_d) if ref is not None else None,
            err=rep.e_eta if rep is not None else None,
            tau_cmd=rep.tau_cmd if rep is not None else (0.0, 0.0, 0.0),
            tau_norm=tr.last_tau_norm,
            tau_sat=rep.saturated if rep is not None else (False, False, False),
            w_norm=rep.w_norm if rep is not None else 0.0,
            tracking_s=tr.tracking_time,
            steps=tr.steps,
            segment=tr.segments.number,
        ),
        loop=LoopView(
            loop_hz=(sched.ticks / max(1e-9, now - svc.started)) if sched else 0.0,
            late_p50_ms=sched.lateness.p50 * 1e3 if sched else math.nan,
            late_p99_ms=sched.lateness.p99 * 1e3 if sched else math.nan,
            missed=sched.missed if sched else 0,
            latency_p50_ms=svc.latency.p50 * 1e3,
            latency_p99_ms=svc.latency.p99 * 1e3,
            pose_age_p90_ms=tr.pose_age.percentile(90) * 1e3,
        ),
    )


def rejected(svc: Service) -> dict[str, int]:
    """All rejection counters (each from a bounded set of keys)."""
    out = dict(svc.codec.counters.rejected)
    for src in (svc.core.rejected, svc.core.state.counters.rejected):
        for k, v in src.items():
            out[k] = out.get(k, 0) + v
    return out


def status_line(s: Snapshot) -> str:
    """The plain status line (no terminal: every ``log.status_interval_s``)."""
    eta = (
        "-"
        if s.control.eta is None
        else f"({s.control.eta[0]:.2f}, {s.control.eta[1]:.2f}, {s.control.eta[2]:.2f})"
    )
    err = (
        "-"
        if s.control.err is None
        else f"({s.control.err[0]:.3f}, {s.control.err[1]:.3f}, {s.control.err[2]:.3f})"
    )
    rej = sum(s.link.rejected.values())
    u = s.control.tau_norm
    return (
        f"asvpilot {s.state} ({s.reason}) pose={eta} err={err} "
        f"u=({u[0]:.2f}, {u[1]:.2f}, {u[2]:.2f}) "
        f"|W|={s.control.w_norm:.2f} lpn={s.link.rates['LOCAL_POSITION_NED']:.0f}Hz "
        f"att={s.link.rates['ATTITUDE']:.0f}Hz rx={s.link.rx_packets} bad={s.link.rx_malformed} "
        f"text={s.link.rx_text} "
        f"lost={s.link.rx_lost} rej={rej} late p50/p99={s.loop.late_p50_ms:.2f}/"
        f"{s.loop.late_p99_ms:.2f} ms missed={s.loop.missed}"
    )


def summary(svc: Service, cpu_s: float) -> dict[str, Any]:
    """Metrics per tracking segment and of the last one (offline keys at the top level),
    and the service's counters."""
    out = svc.core.metrics()
    sched = svc.scheduler
    tr = svc.core.tracker
    pa = tr.pose_age
    out["service"] = {
        "steps": tr.steps,
        "segments": tr.segments.number,
        "controller_gaps": tr.gaps,
        "faults": svc.core.fault.count,
        "rx_packets": svc.codec.counters.rx_packets,
        "rx_malformed": svc.codec.counters.rx_malformed,
        "rx_text": svc.codec.counters.rx_text,
        "last_text": svc.codec.counters.last_text,
        "rx_lost": svc.codec.counters.rx_lost,
        "tx_dropped": svc.codec.counters.tx_dropped,
        "rejected": svc.rejected(),
        "repins": svc.endpoint.repins,
        "parse_overloads": svc.endpoint.overloads,
        "disarm_latched": svc.core.vehicle.latch is not Latch.NONE,
        "transitions": [
            {
                "t": round(tr.t - svc.started, 4),
                "t_monotonic": tr.t,
                "from": tr.old.value,
                "to": tr.new.value,
                "reason": tr.reason,
            }
            for tr in svc.core.safety.history
        ],
        "lateness_ms": None
        if sched is None
        else {
            "p50": sched.lateness.p50 * 1e3,
            "p99": sched.lateness.p99 * 1e3,
            "max": sched.lateness.max * 1e3,
            "missed": sched.missed,
            "ticks": sched.ticks,
            "rephases": sched.rephases,
        },
        "state_to_setpoint_ms": {
            "p50": svc.latency.p50 * 1e3,
            "p90": svc.latency.percentile(90) * 1e3,
            "p99": svc.latency.p99 * 1e3,
        },
        "pose_age_ms": {
            "p50": pa.p50 * 1e3,
            "p90": pa.percentile(90) * 1e3,
            "p99": pa.p99 * 1e3,
        },
        "logging": svc.outputs.status(),
        "cpu_s": cpu_s,
    }
    return out
