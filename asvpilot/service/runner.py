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
import resource
import signal
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from asvpilot.control.factory import resolved_json
from asvpilot.link.codec import MavCodec, load_signing_key
from asvpilot.link.endpoint import UNSIGNED, LinkEndpoint, PeerFilter
from asvpilot.link.transport import LinkError, OnData, Transport, open_transport
from asvpilot.link.url import LinkUrl, parse_link_url
from asvpilot.runlog import CsvLog, TlogWriter
from asvpilot.service import report
from asvpilot.service.config import ServiceConfig
from asvpilot.service.core import EXIT_NO_VEHICLE, BridgeCore, CoreOutput
from asvpilot.service.monitor import LoopMonitor
from asvpilot.service.report import Snapshot
from asvpilot.service.rundir import RunOutputs
from asvpilot.service.scheduler import DeadlineScheduler, LatencyStats

__all__ = ["EXIT_LINK", "EXIT_NO_VEHICLE", "EXIT_OK", "Service", "Snapshot"]

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_LINK = 4

Vec3 = tuple[float, float, float]
POSE_GRACE = 0.25
"""Phase-locked: how long (fraction of a period) a tick may wait for a late pose pair."""


class Service:
    """The bridge between one autopilot link and the tracking controller.

    ``transport_factory(on_data) -> Transport`` replaces the socket / serial port given by
    ``link.connect`` (e.g. :func:`asvpilot.link.memory.memory_link` for in-process tests).
    ``clock`` is the one clock of the shell (monotonic seconds; virtual in tests): the
    endpoint's receive times, the core's ``now`` and every measurement come from it.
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
        self.clock = clock
        self.started = clock()
        self.core = BridgeCore(
            cfg, log=self.log, started=self.started, link_name=str(self.url), on_row=self._row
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
        counters = codec.counters
        self.core.diagnosis.unsigned_rejected = lambda: counters.rejected.get(UNSIGNED, 0)
        self.stop_event = asyncio.Event()
        self.exit_code = EXIT_OK
        self.scheduler: DeadlineScheduler | None = None
        self.latency = LatencyStats()
        """Receive of the pose used -> setpoint handed to the transport [s]."""
        self.outputs = RunOutputs(self._warn_once)
        self._tasks: list[asyncio.Task[None]] = []
        self.cpu_start = 0.0
        self.final_summary: dict[str, Any] | None = None
        self.phase_locked = cfg.control.phase_lock and (
            abs(cfg.link.stream_hz - cfg.control.rate_hz) < 1e-9
        )
        """Ticks follow the pose arrivals' phase: when the control rate is the pose rate."""
        self.monitor = LoopMonitor(
            phase_locked=self.phase_locked,
            margin_s=cfg.control.phase_margin_ms / 1000.0,
            log=self.log,
        )
        self.link_lost = ""
        self.opened = False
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
        return self.core.tracker.steps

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
        self.outputs.row(row)

    def _tlog(self, data: bytes) -> None:
        self.outputs.packet(data)

    @property
    def run_dir(self) -> Path | None:
        return self.outputs.run_dir

    @property
    def csv(self) -> CsvLog | None:
        return self.outputs.csv

    @property
    def tlog(self) -> TlogWriter | None:
        return self.outputs.tlog

    # ------------------------------------------------------------------ link
    def _send_all(self, msgs: list[Any]) -> None:
        for m in msgs:
            try:
                self.endpoint.send(m)
            except Exception as exc:  # a send error is counted, never fatal
                self.codec.counters.tx_dropped += 1
                self.log(f"send failed: {type(exc).__name__}")

    def _act(self, out: CoreOutput) -> None:
        """Do what the core's output says: send, measure, forget, stop."""
        if out.rebooted:  # its sequence numbers start again
            self.codec.forget_peer(self.cfg.link.vehicle_sysid, self.cfg.link.vehicle_compid)
        self._send_all(out.messages)
        if out.stepped_rx is not None:
            self.latency.record(self.clock() - out.stepped_rx)
        if out.rate_hz is not None:
            self._follow_rate(out.rate_hz)
        if out.stop is not None and not self.stop_event.is_set():
            self.exit_code = out.stop
            self.stop_event.set()

    def _follow_rate(self, hz: float) -> None:
        """The core runs the loop at the pose streams' negotiated rate now: so do the ticks,
        phase-locked to the poses (the control rate and the pose rate are the same again)."""
        if self.scheduler is not None:
            self.scheduler.set_rate(hz)
        self.phase_locked = self.monitor.phase_locked = self.cfg.control.phase_lock

    def _on_message(self, msg: Any, now: float) -> None:
        out = self.core.on_message(msg, now)
        self._act(out)
        d = self._deferred
        if d is not None and out.new_pose:
            d.cancel()  # the late pose is here: the deferred tick runs now
            self._deferred = None
            self._run_tick(now)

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
            self.phase_locked
            and core.safety.tracking
            and not core.tracker.has_unused_pose(core.state)
            and self._deferred is None
        ):
            with contextlib.suppress(RuntimeError):
                grace = POSE_GRACE * core.period
                self._deferred = asyncio.get_running_loop().call_later(grace, self._late_tick)
                return
        self._run_tick(now)

    def _late_tick(self) -> None:
        self._deferred = None
        self._run_tick(self.clock())

    def _run_tick(self, now: float) -> None:
        self._act(self.core.tick(now))
        self._after_tick(now)

    def _after_tick(self, now: float) -> None:
        """Phase lock and the overload warning (they may never break a tick)."""
        self.monitor.after_tick(now, self.scheduler, self.core.phase, self.endpoint.overloads)

    async def _on_state_housekeeping(self) -> None:
        """In on_state mode nothing ticks at a fixed rate: safety and streams at 20 Hz."""
        while True:
            now = self.clock()
            self._act(self.core.tick(now))
            self._after_tick(now)
            await asyncio.sleep(0.05)

    # ------------------------------------------------------------------ reporting
    def snapshot(self) -> Snapshot:
        """What the dashboard and the status line show, now."""
        return report.snapshot(self, self.clock())

    def rejected(self) -> dict[str, int]:
        """All rejection counters (each from a bounded set of keys)."""
        return report.rejected(self)

    def status_line(self) -> str:
        return report.status_line(self.snapshot())

    def summary(self) -> dict[str, Any]:
        """Metrics per tracking segment and of the last one (offline keys at the top level),
        and the service's counters (:func:`asvpilot.service.report.summary`)."""
        return report.summary(self, self._cpu() - self.cpu_start)

    @staticmethod
    def _cpu() -> float:
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    # ------------------------------------------------------------------ lifecycle
    def _open_run_dir(self) -> None:
        self.outputs.open(self.cfg.log.run_dir, tlog=self.cfg.log.tlog)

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
        with contextlib.suppress(NotImplementedError, RuntimeError):
            # the operator's local action: clear the disarm latch (docs/operator.md)
            loop.add_signal_handler(signal.SIGUSR1, self.core.operator_resume)
        fixed = self.cfg.control.schedule == "fixed"
        self.log(
            f"asvpilot: link {self.url}, {self.cfg.control.schedule} schedule"
            + (f" at {self.cfg.control.rate_hz:g} Hz" if fixed else "")
            + f", encoder {self.core.tracker.encoder.kind}"
            + (f", run dir {self.run_dir}" if self.run_dir else "")
        )
        try:
            if fixed:
                # the scheduler keeps the deadlines; the time of each tick is our clock's
                self.scheduler = DeadlineScheduler(
                    self.cfg.control.rate_hz, lambda _now, missed: self._tick(self.clock(), missed)
                )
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
        seen = self.core.vehicle.seen
        self._send_all(self.core.finish(self.clock(), reason).messages)
        for _ in range(2 if seen else 0):  # UDP may drop one: neutral again
            await asyncio.sleep(0.02)
            self._send_all([self.core.neutral()])
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGUSR1):
            with contextlib.suppress(Exception):
                loop.remove_signal_handler(sig)
        summary = self.summary()
        ctl = self.cfg.control.controller
        summary["controller_config"] = resolved_json(ctl)  # every key and its source
        self.outputs.close(ctl.name, summary)
        with contextlib.suppress(Exception):
            await self.endpoint.close()
        self.final_summary = summary
