"""The async shell's best-effort outputs and bounded logs, driven synchronously over the
in-memory link (virtual time: the shell's tick and the endpoint get the time we give)."""

from __future__ import annotations

import math
import random
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot.link.memory import MemoryTransport, memory_link
from asvpilot.runlog import (
    COLUMNS,
    SEGMENT_COLUMNS,
    CsvLog,
    RunningMetrics,
    TlogWriter,
    summary_metrics,
)
from asvpilot.service.core import CoreOutput
from asvpilot.service.runner import Service
from asvpilot.service.safety import ServiceState
from asvpilot.service.scheduler import DeadlineGrid, DeadlineScheduler

from .virtual import Script, config


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


class Loop:
    """Service <-memory-> scripted vehicle, stepped by hand."""

    def __init__(self, cfg: Any = None, log: Any = None) -> None:
        self.clock = Clock()
        self.vehicle_codec = MavCodec(sysid=1, compid=1)
        self.rx = MavCodec(sysid=1, compid=1)
        self.received: list[Any] = []
        self.pair: dict[str, MemoryTransport] = {}

        def on_vehicle(data: bytes, _src: Any) -> None:
            self.received += self.rx.feed(data, datagram=True)

        def factory(on_service: Any) -> MemoryTransport:
            a, b = memory_link(on_service, on_vehicle, clock=self.clock)
            a.open = b.open = True
            self.pair["service"], self.pair["vehicle"] = a, b
            return a

        self.svc = Service(
            cfg or config(log={"run_dir": None}),
            log=log or (lambda s: None),
            transport_factory=factory,
            clock=self.clock,
        )
        self.script = Script()
        self.script.next_hb = self.script.next_pose = self.clock.t
        self.script.boot = self.clock.t

    def run(self, seconds: float) -> None:
        period = self.svc.core.period
        n = round(seconds / 0.002)
        next_tick = self.clock.t
        for _ in range(n):
            for m in self.script.due(self.clock.t):
                self.pair["vehicle"].send(self.vehicle_codec.pack(m))
            if self.clock.t + 1e-9 >= next_tick:
                next_tick += period
                self.svc._tick(self.clock.t, 0)
            self.clock.t += 0.002

    def overrides(self) -> list[Any]:
        return [m for m in self.received if m.get_type() == "RC_CHANNELS_OVERRIDE"]


def test_a_log_sink_that_raises_never_stops_control(capsys: pytest.CaptureFixture[str]) -> None:
    def broken(_text: str) -> None:
        raise BrokenPipeError(32, "Broken pipe")

    loop = Loop(log=broken)
    loop.run(1.0)
    assert loop.svc.core.safety.state is ServiceState.TRACKING
    n = len(loop.overrides())
    assert n >= 45  # ~50 setpoints per second went on
    assert [t.new for t in loop.svc.core.safety.history] == [
        ServiceState.READY,
        ServiceState.TRACKING,
    ]  # transitions recorded although the log raised
    loop.script.poses = False
    loop.run(1.0)
    assert loop.svc.core.safety.state is ServiceState.FAILSAFE
    err = capsys.readouterr().err
    assert err.count("log output disabled") == 1


def test_disk_full_disables_the_logs_with_one_warning_and_control_goes_on() -> None:
    logs: list[str] = []
    loop = Loop(log=logs.append)
    svc = loop.svc
    svc.outputs.csv = CsvLog(Path("/dev/full"), flush_s=0.0, columns=SEGMENT_COLUMNS)
    svc.outputs.csv.on_error = svc._warn_once
    svc.outputs.tlog = TlogWriter(Path("/dev/full"), on_error=svc._warn_once)
    loop.run(4.0)
    assert len(loop.overrides()) >= 190  # 50/s, not 0/s
    assert svc.core.safety.state is ServiceState.TRACKING
    warnings = [line for line in logs if line.startswith("warning:")]
    assert len(warnings) == 2, warnings  # one for the CSV, one for the tlog
    assert all("No space left on device" in w and "control continues" in w for w in warnings)
    s = svc.summary()["service"]["logging"]
    assert "No space left" in s["csv"] and "No space left" in s["tlog"]


def test_an_unwritable_run_dir_is_a_warning_not_a_traceback(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    logs: list[str] = []
    svc = Service(config(log={"run_dir": str(blocker / "runs")}), log=logs.append)
    svc._open_run_dir()
    assert svc.run_dir is None and svc.csv is None
    assert len(logs) == 1 and "cannot create run directory" in logs[0]


def test_tlog_holds_only_accepted_and_sent_traffic(tmp_path: Path) -> None:
    loop = Loop()
    svc = loop.svc
    svc.outputs.tlog = TlogWriter(tmp_path / "t.tlog")
    stranger = MavCodec(sysid=42, compid=1)
    r = random.Random(1)
    loop.run(0.5)
    for _ in range(200):  # garbage and foreign packets from the vehicle's own address
        loop.pair["vehicle"].send(bytes(r.randrange(256) for _ in range(200)))
        hb = mavlink.MAVLink_heartbeat_message(1, 3, 0, 0, 4, 3)
        loop.pair["vehicle"].send(stranger.pack(hb))
    loop.run(0.5)
    svc.tlog.close()
    data = (tmp_path / "t.tlog").read_bytes()
    parser = MavCodec(sysid=9, compid=9)
    n_packets, i = 0, 0
    while i < len(data):
        i += 8  # timestamp
        length = data[i + 1]
        frame = data[i : i + 12 + length + (13 if data[i + 2] & 1 else 0)]
        (m,) = parser.feed(frame)
        assert m.get_srcSystem() in (1, 255)  # the vehicle's or ours, never the stranger's
        n_packets += 1
        i += len(frame)
    assert n_packets == svc.tlog.packets
    assert parser.counters.rx_malformed == 0
    c = svc.codec.counters
    assert c.rx_malformed > 100 and c.rejected["foreign sysid/compid"] >= 200
    accepted = c.rx_packets - sum(v for k, v in c.rejected.items() if k != "over parse budget")
    assert n_packets == accepted + c.tx_packets - c.tx_dropped


def test_csv_is_streamed_not_kept(tmp_path: Path) -> None:
    log = CsvLog(tmp_path / "s.csv", flush_s=0.0, columns=SEGMENT_COLUMNS)
    row = tuple(float(i) for i in range(len(SEGMENT_COLUMNS)))
    for _ in range(1000):
        log.append(row)
    assert not hasattr(log, "rows")
    log.close()
    data = np.loadtxt(tmp_path / "s.csv", delimiter=",", skiprows=1)
    assert data.shape == (1000, len(SEGMENT_COLUMNS))


def test_running_metrics_equal_the_offline_metrics_on_the_same_window() -> None:
    rng = np.random.default_rng(3)
    n, dt = 600, 0.02
    t = np.arange(n) * dt
    data = np.zeros((n, len(COLUMNS)))
    data[:, 0] = t
    decay = 5.0 * np.exp(-t / 1.5)
    for c, s in (("e_x", 1.0), ("e_y", 0.7), ("e_psi", 0.1)):
        data[:, COLUMNS.index(c)] = s * decay + 0.01 * rng.standard_normal(n)
    for c in ("tau_u", "tau_v", "tau_r"):
        data[:, COLUMNS.index(c)] = rng.uniform(-8, 8, n)
    rm = RunningMetrics(dt, converged_m=0.1, hold_s=2.0)
    for row in data:
        rm.add(tuple(row))
    res = rm.result()
    t_conv = res["time_to_converge_s"]
    en = np.sqrt(sum(data[:, COLUMNS.index(c)] ** 2 for c in ("e_x", "e_y", "e_psi")))
    hold_n = round(2.0 / dt)  # the first row from which 2 s of rows all lie in the band
    first = next(i for i in range(n - hold_n) if (en[i : i + hold_n + 1] <= 0.1).all())
    assert t_conv == pytest.approx(t[first])
    off = summary_metrics(data, dt, (t_conv, t[-1]))
    for key in ("rms_error_norm_ss", "max_error_norm_ss", "peak_error_norm", "iae"):
        assert res[key] == pytest.approx(off[key], rel=1e-12)
    assert res["max_abs_tau"] == pytest.approx(off["max_abs_tau"])
    for key in ("tau_tv", "tau_rms"):  # control effort over the same window
        assert res[key] == pytest.approx(off[key], rel=1e-9)
    # the default window excludes the transient; "last two thirds" would not
    old = summary_metrics(data, dt, (t[-1] / 3.0, t[-1]))
    assert res["rms_error_norm_ss"] < 0.5 * old["rms_error_norm_ss"]
    fixed = RunningMetrics(dt, ss_start_s=6.0)
    for row in data:
        fixed.add(tuple(row))
    assert fixed.result()["ss_window"][0] == pytest.approx(6.0)
    never = RunningMetrics(dt, converged_m=1e-6)
    never.add(tuple(data[0]))
    assert never.result()["rms_error_norm_ss"] is None and not never.result()["converged"]


def test_tlog_record_format(tmp_path: Path) -> None:
    w = TlogWriter(tmp_path / "x.tlog")
    w.write(b"\xfdabc", t_unix=1.5)
    w.close()
    raw = (tmp_path / "x.tlog").read_bytes()
    assert struct.unpack(">Q", raw[:8])[0] == 1_500_000 and raw[8:] == b"\xfdabc"
    assert math.isfinite(w.packets)


def test_a_tick_whose_pose_is_late_waits_for_it_and_steps_on_arrival() -> None:
    import asyncio

    async def main() -> tuple[int, int, int, float]:
        loop = Loop()
        svc = loop.svc
        svc.scheduler = None
        veh = loop.pair["vehicle"]
        next_tick = loop.clock.t
        for _ in range(500):  # 1 s warm-up, memory deliveries on this event loop
            for m in loop.script.due(loop.clock.t):
                veh.send(loop.vehicle_codec.pack(m))
            await asyncio.sleep(0)
            if loop.clock.t + 1e-9 >= next_tick:
                next_tick += svc.core.period
                svc._tick(loop.clock.t, 0)
            loop.clock.t += 0.002
        assert svc.core.safety.tracking and svc._deferred is None
        n0 = len(loop.overrides())
        loop.clock.t += 0.02
        svc._tick(loop.clock.t, 0)  # no new pose since the last step: deferred
        await asyncio.sleep(0)
        deferred = svc._deferred is not None
        n1 = len(loop.overrides())
        ms = round((loop.clock.t - loop.script.boot) * 1000) + 1
        for m in (lp_msg(ms), att_msg(ms)):
            veh.send(loop.vehicle_codec.pack(m))
        await asyncio.sleep(0.001)
        n2 = len(loop.overrides())
        return int(deferred), n1 - n0, n2 - n1, svc.core.tracker.pose_age.samples[-1]

    deferred, before, after, age = asyncio.run(main())
    assert deferred == 1 and before == 0  # nothing sent while waiting
    assert after == 1 and age < 1e-3  # one step, on the pose that just arrived


def lp_msg(ms: int) -> Any:
    return mavlink.MAVLink_local_position_ned_message(ms, 1.0, -2.0, 0, 0, 0, 0)


def att_msg(ms: int) -> Any:
    return mavlink.MAVLink_attitude_message(ms, 0, 0, 0.3, 0, 0, 0)


def test_a_parse_flood_is_bounded_and_warned_about_and_control_goes_on() -> None:
    logs: list[str] = []
    loop = Loop(log=logs.append)
    loop.run(1.0)
    flood = (b"\xfd\x09" + bytes(30)) * 2000  # 64 KB of bad-CRC frames
    for _ in range(200):
        loop.svc.endpoint.transport.inject(flood, ("10.0.0.66", 9))  # type: ignore[attr-defined]
    loop.run(11.0)
    warn = [line for line in logs if "loop overloaded" in line]
    assert len(warn) == 1 and "reads over the parse budget" in warn[0]
    assert loop.svc.core.safety.state is ServiceState.TRACKING
    assert loop.svc.codec.counters.rx_bytes < 200 * 4096 + 200_000


def test_a_lost_link_stops_the_service_with_exit_code_4() -> None:
    logs: list[str] = []
    loop = Loop(log=logs.append)
    loop.run(0.5)
    lost = loop.svc.endpoint.transport.on_lost
    assert lost is not None
    lost("/dev/ttyUSB0: read failed: Input/output error")
    assert loop.svc.exit_code == 4 and loop.svc.stop_event.is_set()
    assert any("link lost" in line and "exit 4" in line for line in logs)


def test_the_tick_grid_follows_the_rate_the_core_settles_on() -> None:
    loop = Loop(cfg=config(log={"run_dir": None}, control={"phase_lock": True}))
    svc = loop.svc
    svc.scheduler = DeadlineScheduler(50.0, lambda _now, _missed: None, method="sleep")
    svc.scheduler.grid.start(0.0)
    svc._act(CoreOutput(rate_hz=40.0))  # what the core says when it follows a 40 Hz pose
    svc.scheduler._apply_shift()  # after the tick that said it
    assert svc.scheduler.period == pytest.approx(0.025)
    assert svc.scheduler.grid.period == pytest.approx(0.025)
    assert svc.phase_locked and svc.monitor.phase_locked  # control rate = pose rate again


def test_a_new_period_starts_one_new_period_after_now_never_a_double_tick() -> None:
    grid = DeadlineGrid(0.02)
    grid.start(0.0)
    for _ in range(10):
        grid.advance()
    grid.rephase(0.005)
    grid.set_period(0.025, 0.2013)
    assert grid.deadline() == pytest.approx(0.2263) and grid.pending_shift == 0.0
    grid.advance()
    assert grid.deadline() - 0.2263 == pytest.approx(0.025)
