"""The thin async shell around :class:`asvpilot.service.core.BridgeCore`.

The shell owns what needs an event loop or the operating system, and nothing else: the link
endpoint (:class:`asvpilot.link.endpoint.LinkEndpoint`), the deadline scheduler (phase-locked
to the vehicle's pose stream), signals, the run directory (CSV, .tlog, metrics.json) and the
status line / dashboard snapshot. Every decision is the core's.

Best-effort rule: logging and display can never delay or stop a tick. A log line that cannot
be written (closed pipe), a run directory that cannot be created or a disk that fills up
disables that output with one warning; control goes on, and every exit path (signal, duration,
fatal error, serial hang-up) still sends neutral setpoints and writes what it can.
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import resource
import signal
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from asvpilot.link.codec import MavCodec, load_signing_key
from asvpilot.link.endpoint import LinkEndpoint, PeerFilter
from asvpilot.link.transport import LinkError, OnData, Transport, open_transport
from asvpilot.link.url import LinkUrl, parse_link_url
from asvpilot.runlog import SEGMENT_COLUMNS, CsvLog, TlogWriter, write_metrics
from asvpilot.service.config import ServiceConfig
from asvpilot.service.core import EXIT_NO_VEHICLE, BridgeCore
from asvpilot.service.scheduler import DeadlineScheduler, LatencyStats

__all__ = ["EXIT_LINK", "EXIT_NO_VEHICLE", "EXIT_OK", "Service", "Snapshot"]

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_LINK = 4

Vec3 = tuple[float, float, float]
PHASE_CHECK_S = 1.0
PHASE_TOLERANCE_S = 0.0005
OVERLOAD_WARN_S = 10.0
POSE_GRACE = 0.25
"""Phase-locked: how long (fraction of a period) a tick may wait for a late pose pair."""


@dataclass
class Snapshot:
    """Everything the dashboard and the status line show, copied once per refresh."""

    state: str
    reason: str
    link: str
    rates: dict[str, float]
    ages: dict[str, float]
    rx_packets: int
    rx_malformed: int
    rx_lost: int
    rejected: dict[str, int]
    armed: bool
    mode: int | None
    eta: Vec3 | None
    ref: Vec3 | None
    err: Vec3 | None
    tau_cmd: Vec3
    tau_norm: Vec3
    tau_sat: tuple[bool, bool, bool]
    w_norm: float
    loop_hz: float
    late_p50_ms: float
    late_p99_ms: float
    missed: int
    latency_p50_ms: float
    latency_p99_ms: float
    tracking_s: float
    steps: int
    segment: int = 0
    pose_age_p90_ms: float = math.nan
    disarm_latched: bool = False
    rx_text: int = 0
    """Plain-text runs on the link (an autopilot's boot messages), apart from malformed."""
    last_text: str = ""


class Service:
    """The bridge between one autopilot link and the tracking controller.

    ``transport_factory(on_data) -> Transport`` replaces the socket / serial port given by
    ``link.connect`` (e.g. :func:`asvpilot.link.memory.memory_link` for in-process tests).
    """

    def __init__(
        self,
        cfg: ServiceConfig,
        *,
        log: Callable[[str], None] = print,
        transport_factory: Callable[[OnData], Transport] | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.cfg = cfg
        self._user_log = log
        self._log_broken = False
        self.url: LinkUrl = parse_link_url(cfg.link.connect)
        key = load_signing_key(cfg.link.signing_key_file) if cfg.link.signing_key_file else None
        codec = MavCodec(sysid=cfg.link.sysid, compid=cfg.link.compid, key=key)
        self.started = clock()
        self.core = BridgeCore(
            cfg,
            log=self.log,
            started=self.started,
            link_name=str(self.url),
            on_row=self._row,
            on_reboot=self._forget_vehicle_seq,
        )
        url = self.url
        self.endpoint = LinkEndpoint(
            transport_factory or (lambda on_data: open_transport(url, on_data)),
            codec,
            accept=PeerFilter(
                cfg.link.vehicle_sysid, cfg.link.vehicle_compid, require_signed=key is not None
            ),
            on_message=self._on_message,
            tlog=self._tlog,
            single_source=True,
            repin_after_s=cfg.safety.stale_timeout_s,
            on_conflict=self.core.on_conflict,
            clock=clock,
        )
        self.endpoint.transport.on_lost = self._on_link_lost
        self.stop_event = asyncio.Event()
        self.exit_code = EXIT_OK
        self.scheduler: DeadlineScheduler | None = None
        self.latency = LatencyStats()
        """Receive of the pose used -> setpoint handed to the transport [s]."""
        self.run_dir: Path | None = None
        self.csv: CsvLog | None = None
        self.tlog: TlogWriter | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self.cpu_start = 0.0
        self.final_summary: dict[str, Any] | None = None
        self._next_phase_check = 0.0
        self._warn_at = 0.0
        self._warned_missed = 0
        self._warned_overloads = 0
        self.overload_warnings = 0
        self.link_lost = ""
        self.opened = False
        self._after_tick_failed = False
        self._deferred: asyncio.TimerHandle | None = None

    # ------------------------------------------------------------------ compatibility views
    @property
    def codec(self) -> MavCodec:
        return self.endpoint.codec

    @property
    def transport(self) -> Transport:
        return self.endpoint.transport

    @property
    def state(self) -> Any:
        return self.core.state

    @property
    def safety(self) -> Any:
        return self.core.safety

    @property
    def steps(self) -> int:
        return self.core.steps

    # ------------------------------------------------------------------ best-effort output
    def log(self, text: str) -> None:
        """One log line; a broken sink (EPIPE, closed stdout) is dropped after one warning."""
        if self._log_broken:
            return
        try:
            self._user_log(text)
        except Exception as exc:  # logging never stops control
            self._log_broken = True
            with contextlib.suppress(Exception):
                sys.stderr.write(f"asvpilot: warning: log output disabled ({exc!r})\n")

    def _warn_once(self, text: str) -> None:
        self.log(f"warning: {text}; control continues")

    def _row(self, row: tuple[float, ...]) -> None:
        if self.csv is not None:
            self.csv.append(row)

    def _tlog(self, data: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(data)

    def _forget_vehicle_seq(self) -> None:
        self.codec.forget_peer(self.cfg.link.vehicle_sysid, self.cfg.link.vehicle_compid)

    # ------------------------------------------------------------------ link
    def _send_all(self, msgs: list[Any], now: float) -> None:
        for m in msgs:
            try:
                self.endpoint.send(m)
            except Exception as exc:  # a send error is counted, never fatal
                self.codec.counters.tx_dropped += 1
                self.log(f"send failed: {type(exc).__name__}")
        if self.core.stop_requested and not self.stop_event.is_set():
            self.exit_code = self.core.exit_code
            self.stop_event.set()

    def _on_message(self, msg: Any, now: float) -> None:
        before = self.core.steps
        out = self.core.on_message(msg, now)
        self._send_all(out, now)
        if self.core.steps != before:
            self._record_latency()
        d = self._deferred
        if d is not None and self.core.state.version != self.core.used_version:
            d.cancel()  # the late pose is here: the deferred tick runs now
            self._deferred = None
            self._run_tick(now)

    def _record_latency(self) -> None:
        st = self.core.state
        self.latency.record(time.monotonic() - max(st.lp_rx, st.att_rx))

    def _on_link_lost(self, why: str) -> None:
        self.link_lost = why
        self.log(f"error: link lost: {why}; exiting (exit {EXIT_LINK}) so that it can be reopened")
        self.exit_code = EXIT_LINK
        self.stop_event.set()

    # ------------------------------------------------------------------ ticks
    def _tick(self, now: float, missed: int) -> None:
        """Fixed-rate tick from the scheduler.

        Phase-locked: when the pose pair of this period has not arrived yet (the vehicle's
        send jittered past the tick), the step waits for it up to ``POSE_GRACE`` of a
        period, and runs the moment it arrives (one step per period either way)."""
        core = self.core
        if (
            self._phase_locked()
            and core.safety.tracking
            and core.state.version == core.used_version
            and self._deferred is None
        ):
            with contextlib.suppress(RuntimeError):
                grace = POSE_GRACE * core.period
                self._deferred = asyncio.get_running_loop().call_later(grace, self._late_tick)
                return
        self._run_tick(now)

    def _late_tick(self) -> None:
        self._deferred = None
        self._run_tick(time.monotonic())

    def _phase_locked(self) -> bool:
        return self.cfg.control.phase_lock and (
            abs(self.cfg.link.stream_hz - self.cfg.control.rate_hz) < 1e-9
        )

    def _run_tick(self, now: float) -> None:
        before = self.core.steps
        out = self.core.tick(now)
        self._send_all(out, now)
        if self.core.steps != before:
            self._record_latency()
        self._after_tick(now)

    def _after_tick(self, now: float) -> None:
        """Phase lock and the overload warning: bookkeeping that may never break a tick."""
        try:
            self._phase_and_overload(now)
        except Exception as exc:  # the tick itself is done; never let this stop the next
            if not self._after_tick_failed:
                self._after_tick_failed = True
                self.log(f"warning: phase lock / overload check disabled ({exc!r})")

    def _phase_and_overload(self, now: float) -> None:
        if self._after_tick_failed:
            return
        sched = self.scheduler
        if sched is not None and self._phase_locked() and now >= self._next_phase_check:
            self._next_phase_check = now + PHASE_CHECK_S
            target = self.core.phase.target(
                sched.anchor, sched.period, self.cfg.control.phase_margin_ms / 1000.0
            )
            if target is not None:
                off = min(target, sched.period - target)
                if off > PHASE_TOLERANCE_S:
                    sched.rephase(target)
        if now >= self._warn_at:
            self._warn_at = now + OVERLOAD_WARN_S
            missed = sched.missed if sched is not None else 0
            over = self.endpoint.overloads
            if missed > self._warned_missed or over > self._warned_overloads:
                self.overload_warnings += 1
                self.log(
                    f"warning: loop overloaded: {missed - self._warned_missed} missed ticks, "
                    f"{over - self._warned_overloads} reads over the parse budget in the last "
                    f"{OVERLOAD_WARN_S:g} s"
                )
            self._warned_missed, self._warned_overloads = missed, over

    async def _on_state_housekeeping(self) -> None:
        """In on_state mode nothing ticks at a fixed rate: safety and streams at 20 Hz."""
        while True:
            now = time.monotonic()
            self._send_all(self.core.tick(now), now)
            self._after_tick(now)
            await asyncio.sleep(0.05)

    # ------------------------------------------------------------------ reporting
    def snapshot(self) -> Snapshot:
        now = time.monotonic()
        core = self.core
        rep = core.last_report
        ref = core.last_ref
        eta = core.state.eta_nu()[0] if core.state.complete else None
        sched = self.scheduler
        c = self.codec.counters
        return Snapshot(
            state=core.safety.state.value,
            reason=core.safety.reason,
            link=str(self.url),
            rates={
                m: core.rates.rate(m, now) for m in ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT")
            },
            ages={
                m: now - t
                for m, t in core.rates.last_seen.items()
                if m in ("LOCAL_POSITION_NED", "ATTITUDE", "HEARTBEAT")
            },
            rx_packets=c.rx_packets,
            rx_malformed=c.rx_malformed,
            rx_text=c.rx_text,
            last_text=c.last_text,
            rx_lost=c.rx_lost,
            rejected=self.rejected(),
            armed=core.armed,
            mode=core.mode,
            eta=eta,
            ref=(ref.x_d, ref.y_d, ref.psi_d) if ref is not None else None,
            err=rep.e_eta if rep is not None else None,
            tau_cmd=rep.tau_cmd if rep is not None else (0.0, 0.0, 0.0),
            tau_norm=core.last_tau_norm,
            tau_sat=rep.saturated if rep is not None else (False, False, False),
            w_norm=rep.w_norm if rep is not None else 0.0,
            loop_hz=(sched.ticks / max(1e-9, now - self.started)) if sched else 0.0,
            late_p50_ms=sched.lateness.p50 * 1e3 if sched else math.nan,
            late_p99_ms=sched.lateness.p99 * 1e3 if sched else math.nan,
            missed=sched.missed if sched else 0,
            latency_p50_ms=self.latency.p50 * 1e3,
            latency_p99_ms=self.latency.p99 * 1e3,
            tracking_s=core.tracking_time,
            steps=core.steps,
            segment=core.segment,
            pose_age_p90_ms=core.pose_age.percentile(90) * 1e3,
            disarm_latched=bool(core.disarm_latch),
        )

    def rejected(self) -> dict[str, int]:
        """All rejection counters (each from a bounded set of keys)."""
        out = dict(self.codec.counters.rejected)
        for src in (self.core.rejected, self.core.state.counters.rejected):
            for k, v in src.items():
                out[k] = out.get(k, 0) + v
        return out

    def status_line(self) -> str:
        s = self.snapshot()
        eta = "-" if s.eta is None else f"({s.eta[0]:.2f}, {s.eta[1]:.2f}, {s.eta[2]:.2f})"
        err = "-" if s.err is None else f"({s.err[0]:.3f}, {s.err[1]:.3f}, {s.err[2]:.3f})"
        rej = sum(s.rejected.values())
        return (
            f"asvpilot {s.state} ({s.reason}) pose={eta} err={err} "
            f"u=({s.tau_norm[0]:.2f}, {s.tau_norm[1]:.2f}, {s.tau_norm[2]:.2f}) "
            f"|W|={s.w_norm:.2f} lpn={s.rates['LOCAL_POSITION_NED']:.0f}Hz "
            f"att={s.rates['ATTITUDE']:.0f}Hz rx={s.rx_packets} bad={s.rx_malformed} "
            f"text={s.rx_text} lost={s.rx_lost} rej={rej} late p50/p99={s.late_p50_ms:.2f}/"
            f"{s.late_p99_ms:.2f} ms missed={s.missed}"
        )

    def summary(self) -> dict[str, Any]:
        """Metrics per tracking segment and of the last one (offline keys at the top level),
        and the service's counters."""
        out = self.core.metrics()
        sched = self.scheduler
        pa = self.core.pose_age
        out["service"] = {
            "steps": self.core.steps,
            "segments": self.core.segment,
            "controller_gaps": self.core.gaps,
            "faults": self.core.faults,
            "rx_packets": self.codec.counters.rx_packets,
            "rx_malformed": self.codec.counters.rx_malformed,
            "rx_text": self.codec.counters.rx_text,
            "last_text": self.codec.counters.last_text,
            "rx_lost": self.codec.counters.rx_lost,
            "tx_dropped": self.codec.counters.tx_dropped,
            "rejected": self.rejected(),
            "repins": self.endpoint.repins,
            "parse_overloads": self.endpoint.overloads,
            "disarm_latched": bool(self.core.disarm_latch),
            "transitions": [
                {
                    "t": round(tr.t - self.started, 4),
                    "t_monotonic": tr.t,
                    "from": tr.old.value,
                    "to": tr.new.value,
                    "reason": tr.reason,
                }
                for tr in self.core.safety.history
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
                "p50": self.latency.p50 * 1e3,
                "p90": self.latency.percentile(90) * 1e3,
                "p99": self.latency.p99 * 1e3,
            },
            "pose_age_ms": {
                "p50": pa.p50 * 1e3,
                "p90": pa.percentile(90) * 1e3,
                "p99": pa.p99 * 1e3,
            },
            "logging": {
                "csv": None if self.csv is None else (self.csv.failed or "ok"),
                "tlog": None if self.tlog is None else (self.tlog.failed or "ok"),
                "tlog_packets": 0 if self.tlog is None else self.tlog.packets,
            },
            "cpu_s": self._cpu() - self.cpu_start,
        }
        return out

    @staticmethod
    def _cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    # ------------------------------------------------------------------ lifecycle
    def _open_run_dir(self) -> None:
        base = self.cfg.log.run_dir
        if base is None:
            return
        stamp = time.strftime("%Y%m%d-%H%M%S")
        d = Path(base) / stamp
        n = 1
        while d.exists():
            n += 1
            d = Path(base) / f"{stamp}-{n}"
        try:
            d.mkdir(parents=True)
        except OSError as exc:
            self._warn_once(f"cannot create run directory {d} ({exc.strerror}): no run log")
            return
        self.run_dir = d
        self.csv = CsvLog(d / "service.csv", columns=SEGMENT_COLUMNS, on_error=self._warn_once)
        if self.cfg.log.tlog:
            self.tlog = TlogWriter(d / "traffic.tlog", on_error=self._warn_once)

    async def run(self, *, on_started: Callable[[], None] | None = None) -> int:
        """Run until a signal, the configured duration, or a fatal condition; exit code."""
        loop = asyncio.get_running_loop()
        try:
            await self.endpoint.start()
        except LinkError as exc:
            self.log(f"error: {exc.strerror}")
            return EXIT_LINK
        self.opened = True
        self._open_run_dir()
        self.cpu_start = self._cpu()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(NotImplementedError, RuntimeError):
                loop.add_signal_handler(sig, self.stop_event.set)
        fixed = self.cfg.control.schedule == "fixed"
        self.log(
            f"asvpilot: link {self.url}, {self.cfg.control.schedule} schedule"
            + (f" at {self.cfg.control.rate_hz:g} Hz" if fixed else "")
            + f", encoder {self.core.encoder.kind}"
            + (f", run dir {self.run_dir}" if self.run_dir else "")
        )
        try:
            if fixed:
                self.scheduler = DeadlineScheduler(self.cfg.control.rate_hz, self._tick)
                self.scheduler.start()
            else:
                self._tasks.append(asyncio.create_task(self._on_state_housekeeping()))
            if on_started is not None:
                on_started()
            await self.stop_event.wait()
        finally:
            await self.shutdown()
        return self.exit_code

    async def shutdown(self) -> None:
        """Neutral setpoints out (and DISARM if configured), tasks stopped, logs flushed."""
        if self.scheduler is not None:
            with contextlib.suppress(Exception):
                await self.scheduler.stop()
        if self._deferred is not None:
            self._deferred.cancel()
            self._deferred = None
        for t in self._tasks:
            t.cancel()
        for t in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, Exception):
                await t
        self._tasks.clear()
        reason = self.link_lost or ("no vehicle" if self.exit_code else "shutdown")
        seen = self.core.vehicle_hb is not None
        self._send_all(self.core.finish(time.monotonic(), reason), 0.0)
        for _ in range(2 if seen else 0):  # UDP may drop one: neutral again
            await asyncio.sleep(0.02)
            self._send_all([self.core.neutral()], 0.0)
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            with contextlib.suppress(Exception):
                loop.remove_signal_handler(sig)
        summary = self.summary()
        if self.run_dir is not None:
            try:
                write_metrics(
                    self.run_dir / "metrics.json", {self.cfg.control.controller.name: summary}
                )
            except OSError as exc:
                self._warn_once(f"cannot write metrics.json ({exc.strerror})")
        if self.csv is not None:
            self.csv.close()
        if self.tlog is not None:
            self.tlog.close()
        with contextlib.suppress(Exception):
            await self.endpoint.close()
        self.final_summary = summary
