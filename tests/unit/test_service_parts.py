"""Service building blocks: encoders (golden bytes), vehicle state, safety machine, config,
and the deadline scheduler's accounting."""

from __future__ import annotations

import asyncio
import itertools
import json
import math
from pathlib import Path
from types import SimpleNamespace

import pytest

from asvpilot.config import ConfigError
from asvpilot.link.codec import MavCodec
from asvpilot.service.config import EncoderConfig, ServiceConfig, load_service_config
from asvpilot.service.encoder import Encoder
from asvpilot.service.safety import SafetyMachine, ServiceState
from asvpilot.service.scheduler import DeadlineGrid, DeadlineScheduler, LatencyStats
from asvpilot.service.vehicle_state import VehicleState

from ..conftest import ROOT

GOLDEN = json.loads((ROOT / "tests" / "golden" / "encoders.json").read_text())


@pytest.mark.parametrize("case", GOLDEN["cases"], ids=lambda c: f"{c['encoder']}{c['tau']}")
def test_encoder_golden_bytes(case: dict) -> None:  # type: ignore[type-arg]
    enc = Encoder(
        EncoderConfig(type=case["encoder"], force_max=(8.0, 4.0, 2.5)),
        target_sysid=1,
        target_compid=1,
        clock_us=lambda: 123456789,
    )
    codec = MavCodec(sysid=255, compid=191)
    assert codec.pack(enc.encode(tuple(case["tau"]))).hex() == case["hex"]


def test_golden_bytes_decode_to_documented_fields() -> None:
    rx = MavCodec(sysid=1, compid=1)
    (rc,) = rx.feed(bytes.fromhex(GOLDEN["cases"][0]["hex"]))
    assert (rc.chan1_raw, rc.chan3_raw, rc.chan4_raw, rc.chan2_raw) == (1750, 1750, 1250, 65535)
    assert rc.get_srcSystem() == 255 and rc.target_system == 1
    (mc,) = rx.feed(bytes.fromhex(GOLDEN["cases"][2]["hex"]))
    assert (mc.x, mc.y, mc.z, mc.r) == (250, 1000, 32767, -1000)


def test_encoder_never_emits_non_finite() -> None:
    enc = Encoder(EncoderConfig(type="actuator_control"), target_sysid=1, target_compid=1)
    msg = enc.encode((math.nan, math.inf, -math.inf))
    assert all(math.isfinite(c) for c in msg.controls)
    assert list(msg.controls[2:5]) == [0.0, 0.0, 0.0]


def _lp(ms: int, x: float = 1.0, y: float = 2.0, vx: float = 0.5, vy: float = 0.0) -> object:
    return SimpleNamespace(time_boot_ms=ms, x=x, y=y, vx=vx, vy=vy)


def _att(ms: int, yaw: float = math.pi / 2, r: float = 0.1) -> object:
    return SimpleNamespace(time_boot_ms=ms, yaw=yaw, yawspeed=r)


def test_vehicle_state_conversion_and_pairs() -> None:
    vs = VehicleState()
    assert vs.on_local_position(_lp(100), 1.0)
    assert vs.version == 0  # a pose alone is not a state
    assert vs.on_attitude(_att(100), 1.001)
    assert vs.version == 1
    eta, nu = vs.eta_nu()
    assert eta == (1.0, 2.0, math.pi / 2)
    # heading east, moving north at 0.5 m/s: that is 0.5 m/s to port (v = -0.5)
    assert nu[0] == pytest.approx(0.0, abs=1e-12) and nu[1] == pytest.approx(-0.5)
    assert nu[2] == 0.1
    assert vs.age(1.5) == pytest.approx(0.5)


@pytest.mark.parametrize(
    ("msg", "reason"),
    [
        (_lp(200, x=math.nan), "local_position: non-finite"),
        (_lp(200, vx=math.inf), "local_position: non-finite"),
        (_lp(200, x=1e9), "local_position: implausible position"),
        (_lp(200, vx=99.0), "local_position: implausible speed"),
        (_lp(50), "local_position: time_boot_ms went backwards"),
        (_lp(100), "local_position: duplicate time_boot_ms"),
    ],
)
def test_vehicle_state_rejects_bad_positions(msg: object, reason: str) -> None:
    vs = VehicleState()
    vs.on_local_position(_lp(100), 0.0)
    assert not vs.on_local_position(msg, 0.1)
    assert vs.counters.rejected == {reason: 1}
    assert vs.lp == (1.0, 2.0, 0.5, 0.0)  # the last good one is kept


def test_vehicle_state_rejects_bad_attitude_and_accepts_reboot() -> None:
    vs = VehicleState()
    assert not vs.on_attitude(_att(100, yaw=4.0), 0.0)
    assert not vs.on_attitude(_att(100, r=math.nan), 0.0)
    assert not vs.on_attitude(_att(100, r=50.0), 0.0)
    assert vs.on_attitude(_att(100_000), 0.0)
    assert vs.on_attitude(_att(10), 1.0)  # back by > 5 s: a reboot, new epoch
    assert vs.counters.reboots == 1 and vs.att_ms == 10


def test_safety_machine_logs_and_refuses_illegal_moves() -> None:
    lines: list[str] = []
    sm = SafetyMachine(log=lines.append)
    assert sm.to(ServiceState.READY, "heartbeat", now=1.0)
    assert sm.to(ServiceState.TRACKING, "armed", now=2.0)
    assert not sm.to(ServiceState.TRACKING, "again")  # no change, not logged
    with pytest.raises(ValueError, match="tracking -> ready"):
        sm.to(ServiceState.READY, "nope")
    assert sm.to(ServiceState.FAILSAFE, "pose stale (0.6 s)", now=3.0)
    assert sm.to(ServiceState.STOPPED, "signal", now=4.0)
    with pytest.raises(ValueError):
        sm.to(ServiceState.TRACKING, "after stop")
    assert [t.new for t in sm.history] == [
        ServiceState.READY,
        ServiceState.TRACKING,
        ServiceState.FAILSAFE,
        ServiceState.STOPPED,
    ]
    assert lines[2] == "state tracking -> failsafe: pose stale (0.6 s)"


def test_service_config_files_load_and_errors_name_key(tmp_path: Path) -> None:
    for name in ("service.yaml", "service-serial.yaml"):
        cfg = load_service_config(ROOT / "config" / name)
        assert isinstance(cfg, ServiceConfig)
    bad = tmp_path / "s.yaml"
    bad.write_text("link:\n  connect: udp:1.2.3.4\n")
    with pytest.raises(ConfigError) as info:
        load_service_config(bad)
    assert info.value.key == "link.connect" and str(bad) in str(info.value)
    bad.write_text("control:\n  rate_hz: 5000\n")
    with pytest.raises(ConfigError, match=r"control.rate_hz: expected a number > 0 and <= 1000"):
        load_service_config(bad)
    bad.write_text("encoder:\n  force_max: [8, 0, 1]\n")
    with pytest.raises(ConfigError, match="force_max must be > 0"):
        load_service_config(bad)


def test_latency_stats() -> None:
    s = LatencyStats(size=100)
    for i in range(1000):
        s.record(i / 1000)
    assert s.count == 1000 and len(s.samples) == 100  # bounded memory
    assert s.p50 == pytest.approx(0.95, abs=0.002) and s.max == 0.999


def _serve(grid: DeadlineGrid, wakes: list[float], work: dict[int, float]) -> list[tuple]:
    """Drive the grid like the sleep scheduler: wake at the next deadline (or when the
    previous call returned, if later); ``work[i]`` is how long call i takes [s]."""
    out = []
    busy_until = -math.inf
    for i in range(len(wakes)):
        now = max(grid.deadline() + wakes[i], busy_until)
        missed = grid.serve_late(now)
        out.append((grid.k, missed, now - grid.deadline()))
        busy_until = now + work.get(i, 0.0)
        grid.advance()
    return out


def test_deadline_grid_counts_missed_ticks_and_keeps_its_grid() -> None:
    """A call that blocks for 3.5 periods: the next call serves the latest deadline that has
    passed and reports the two it skipped; then the grid goes on with no drift (virtual time)."""
    period = 0.02
    g = DeadlineGrid(period)
    g.start(100.0)
    assert g.deadline() == pytest.approx(100.02)
    calls = _serve(g, [1e-4] * 12, {4: 3.5 * period})
    ks = [k for k, _, _ in calls]
    missed = [m for _, m, _ in calls]
    assert missed == [0] * 5 + [2] + [0] * 6
    assert ks == [0, 1, 2, 3, 4, 7, 8, 9, 10, 11, 12, 13]  # deadlines 5 and 6 were skipped
    late = [x for _, _, x in calls]
    assert late[5] == pytest.approx(0.5 * period + 1e-4)  # deadline 7, half a period late
    assert all(x == pytest.approx(1e-4) for i, x in enumerate(late) if i != 5)


def test_deadline_grid_timerfd_expirations_serve_the_latest() -> None:
    g = DeadlineGrid(0.01)
    g.start(0.0)
    assert g.serve_expirations(1) == 0 and g.k == 0
    g.advance()
    assert g.serve_expirations(4) == 3 and g.k == 4  # three deadlines passed unserved
    g.advance()
    assert g.deadline() == pytest.approx(0.06)


def test_rephase_moves_the_grid_later_without_a_double_tick() -> None:
    period = 0.02
    g = DeadlineGrid(period)
    g.start(0.0)
    served = []
    for i in range(30):
        now = g.deadline()
        g.serve_late(now)
        served.append(now)
        g.advance()
        if i == 9:
            g.rephase(0.007 + 3 * period)  # taken modulo the period
            assert g.apply_shift(now)
    gaps = [b - a for a, b in itertools.pairwise(served)]
    assert min(gaps) >= period - 1e-12  # never two ticks in one period
    assert gaps[9] == pytest.approx(period + 0.007)  # one interval grew by the shift
    assert g.rephases == 1 and not g.apply_shift(served[-1])  # applied once
    assert all(((t - 0.007) / period) % 1.0 == pytest.approx(0.0, abs=1e-6) for t in served[10:])


@pytest.mark.parametrize("method", ["timerfd", "hybrid", "sleep"])
def test_scheduler_ticks_and_stops_on_a_real_loop(method: str) -> None:
    """Plumbing only (the grid's logic is tested in virtual time above): each method calls
    the tick, accounts every call, and stops cleanly."""
    calls: list[tuple[float, int]] = []

    async def main() -> DeadlineScheduler:
        s = DeadlineScheduler(100.0, lambda now, missed: calls.append((now, missed)), method=method)  # type: ignore[arg-type]
        s.start()
        while len(calls) < 5:
            await asyncio.sleep(0.01)
        await s.stop()
        return s

    s = asyncio.run(asyncio.wait_for(main(), 30))
    n = len(calls)
    assert s.ticks == n and s.lateness.count == n and s.missed == sum(m for _, m in calls)
    assert all(b[0] > a[0] for a, b in itertools.pairwise(calls))
    asyncio.run(asyncio.sleep(0.05))
    assert len(calls) == n  # stopped: no tick after stop()


@pytest.mark.parametrize("start", ["absolute", "relative"])
def test_trajectory_start_absolute_or_relative(start: str) -> None:
    """relative: the trajectory is moved so that its start is the vehicle's pose."""
    import dataclasses

    from asvpilot.service.core import BridgeCore

    base = ServiceConfig()
    cfg = dataclasses.replace(
        base, control=dataclasses.replace(base.control, trajectory_start=start)
    )
    svc = BridgeCore(cfg, log=lambda s: None)
    svc.state.on_local_position(_lp(10, x=3.0, y=-4.0, vx=0.0), 0.0)
    svc.state.on_attitude(_att(10, yaw=1.0, r=0.0), 0.0)
    svc.safety.to(ServiceState.READY, "test", now=0.0)
    svc._start_tracking(0.0, "test", fresh=True)
    ref = svc.tracker.trajectory.reference(0.0)
    base_ref = svc.tracker.base_trajectory.reference(0.0)
    if start == "relative":
        assert (ref.x_d, ref.y_d, ref.psi_d) == pytest.approx((3.0, -4.0, 1.0))
        # the shape is kept: same speed and turn rate
        assert (ref.u_d, ref.r_d) == pytest.approx((base_ref.u_d, base_ref.r_d))
    else:
        assert (ref.x_d, ref.y_d, ref.psi_d) == (base_ref.x_d, base_ref.y_d, base_ref.psi_d)
