"""Issue 17's attacks on a shared source, each against the whole service (shell, endpoint,
codec, core) over the in-memory link in virtual time, or real loopback TCP where the socket is
the point (tcpin frame splicing). Each also runs on a signed link, where the attacker's packets
are rejected before the core sees them.

On a shared source (a radio, a serial link, a router, ``tcpin``) the attacker's packets arrive
from the vehicle's own source: here they are injected with the vehicle's source address.
"""

from __future__ import annotations

import asyncio
import os
import time
from pathlib import Path
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot.link.endpoint import LinkEndpoint, PeerFilter
from asvpilot.link.memory import MemoryTransport, memory_link
from asvpilot.link.transport import open_transport
from asvpilot.link.url import parse_link_url
from asvpilot.service.config import ServiceConfig
from asvpilot.service.runner import Service
from asvpilot.service.safety import ServiceState

from ..sitl.helpers import free_tcp_port
from .virtual import ARMED, Script, config

KEY = bytes(range(32))


def _arms(msgs: list[tuple[float, Any]], since: float) -> list[float]:
    return [
        t
        for t, m in msgs
        if t >= since
        and m.get_type() == "COMMAND_LONG"
        and m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM
        and m.param1 == 1
    ]


def _overrides(msgs: list[tuple[float, Any]], since: float) -> list[Any]:
    return [m for t, m in msgs if t >= since and m.get_type() == "RC_CHANNELS_OVERRIDE"]


def _neutral(m: Any) -> bool:
    return (m.chan1_raw, m.chan3_raw, m.chan4_raw) == (1500, 1500, 1500)


class Loop:
    """Service <-memory-> scripted vehicle in virtual time; the attacker shares the source."""

    def __init__(self, cfg: ServiceConfig, tmp: Path, *, signed: bool) -> None:
        self.t = 100.0
        if signed:
            (tmp / "key.bin").write_bytes(KEY)
            os.chmod(tmp / "key.bin", 0o600)
            link = cfg.link.__class__(
                **{**cfg.link.__dict__, "signing_key_file": str(tmp / "key.bin")}
            )
            cfg = ServiceConfig(**{**cfg.__dict__, "link": link})
        self.vehicle = MavCodec(sysid=1, compid=1, key=KEY if signed else None)
        self.attacker = MavCodec(sysid=1, compid=1)  # the vehicle's ids, no key
        self.rx = MavCodec(sysid=1, compid=1)
        self.received: list[tuple[float, Any]] = []
        self.pair: dict[str, MemoryTransport] = {}
        self.logs: list[str] = []

        def on_vehicle(data: bytes, _src: Any) -> None:
            self.received += [(self.t, m) for m in self.rx.feed(data, datagram=True)]

        def factory(on_service: Any) -> MemoryTransport:
            a, b = memory_link(on_service, on_vehicle, clock=lambda: self.t)
            a.open = b.open = True
            self.pair["service"], self.pair["vehicle"] = a, b
            return a

        self.svc = Service(
            cfg, log=self.logs.append, transport_factory=factory, clock=lambda: self.t
        )
        self.script = Script()
        self.script.next_hb = self.script.next_pose = self.script.boot = self.t
        self.after_pose: Any = None
        """``after_pose(msg) -> [messages]``: what the attacker sends right after a pose."""

    def inject(self, msg: Any, *, seq: int | None = None) -> None:
        """The attacker's packet, from the vehicle's own source."""
        if seq is not None:
            self.attacker.mav.seq = seq
        self.svc.endpoint.transport.inject(self.attacker.pack(msg), "b")  # type: ignore[attr-defined]

    def run(self, seconds: float, every: Any = None) -> None:
        period = self.svc.core.period
        next_tick = self.t
        for _ in range(round(seconds / 0.002)):
            for m in self.script.due(self.t):
                self.pair["vehicle"].send(self.vehicle.pack(m))
                if self.after_pose is not None and m.get_type() == "LOCAL_POSITION_NED":
                    for f in self.after_pose(m):
                        self.inject(f, seq=self.vehicle.mav.seq)  # the vehicle's own numbers
            if every is not None:
                every(self.t)
            if self.t + 1e-9 >= next_tick:
                next_tick += period
                self.svc._tick(self.t, 0)
            self.t += 0.002

    @property
    def state(self) -> ServiceState:
        return self.svc.core.safety.state

    def rejected_unsigned(self) -> int:
        return self.svc.codec.counters.rejected.get("unsigned or bad signature", 0)


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_rearm_with_a_forged_clock_and_armed_heartbeats_after_the_operator_disarmed(
    tmp_path: Path, signed: bool
) -> None:
    """The operator disarms; every 1.3 s an attacker sends a LOCAL_POSITION_NED 2^31-1 ms
    ahead and an "armed" HEARTBEAT (main: 10 ARM commands, the vehicle pushed at full force)."""
    loop = Loop(config(safety={"arm": True, "set_manual": True}), tmp_path, signed=signed)
    loop.run(2.0)
    assert loop.state is ServiceState.TRACKING
    loop.script.armed = False  # the operator disarms from the GCS
    loop.script.next_hb = loop.t
    t_disarm = loop.t
    loop.run(1.0)
    sent = {"n": 0, "next": loop.t}

    def attack(t: float) -> None:
        if t < sent["next"]:
            return
        sent["next"] = t + 1.3
        sent["n"] += 2
        ms = round((t - loop.script.boot) * 1000) + (1 << 31) - 1
        loop.inject(mavlink.MAVLink_local_position_ned_message(ms % (1 << 32), 1, -2, 0, 0, 0, 0))
        loop.inject(mavlink.MAVLink_heartbeat_message(11, 3, ARMED, 0, 4, 3))

    loop.run(20.0, every=attack)
    assert _arms(loop.received, t_disarm) == []
    after = _overrides(loop.received, t_disarm + 0.1)
    assert after and all(_neutral(m) for m in after)  # never pushed again
    assert loop.state is not ServiceState.TRACKING
    if signed:  # nothing of the attack reached the core
        assert loop.rejected_unsigned() == sent["n"]


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_a_pose_400_ms_ahead_after_each_genuine_one_is_a_failsafe(
    tmp_path: Path, signed: bool
) -> None:
    """After each genuine pose, a forged one 5 m off, time_boot_ms + 400 ms, with the
    vehicle's own sequence numbers (main: tracks the fake pose, 5 m off, 0 failsafes)."""
    loop = Loop(config(), tmp_path, signed=signed)
    loop.run(2.0)
    assert loop.state is ServiceState.TRACKING
    forged: list[Any] = []

    def fake(m: Any) -> list[Any]:
        f = mavlink.MAVLink_local_position_ned_message(
            m.time_boot_ms + 400, m.x + 5.0, m.y, 0, m.vx, m.vy, 0
        )
        forged.append(f)
        return [f]

    loop.after_pose = fake
    t0 = loop.t
    loop.run(2.0)
    tr = loop.svc.core.safety.history
    if signed:
        assert loop.state is ServiceState.TRACKING and tr[-1].new is ServiceState.TRACKING
        assert loop.rejected_unsigned() == len(forged) > 50
        return
    fs = [x for x in tr if x.new is ServiceState.FAILSAFE]
    assert fs and fs[0].t - t0 <= loop.svc.cfg.safety.stale_timeout_s
    assert "conflicting pose sources" in fs[0].reason
    assert loop.state is ServiceState.FAILSAFE
    assert all(_neutral(m) for m in _overrides(loop.received, fs[0].t + 0.01))
    # the pose the service holds is the genuine one, never the forged 5 m off
    assert abs(loop.svc.core.state.eta_nu()[0][0] - 1.0) < 0.5


def _spliceable(sysid: int) -> bytes:
    """A forged LOCAL_POSITION_NED (50 m off) whose last byte, the CRC's high byte, is 0xFD:
    sent without it, the vehicle's next frame (which starts with 0xFD) completes it."""
    codec = MavCodec(sysid=sysid, compid=1)
    for k in range(100_000):
        codec.mav.seq = 7
        data = codec.pack(mavlink.MAVLink_local_position_ned_message(k, 50.0, 0, 0, 0, 0, 0))
        if data[-1] == 0xFD:
            return data
    raise AssertionError("no spliceable frame found")


@pytest.mark.parametrize("signed", [False, True], ids=["unsigned", "signed"])
def test_tcpin_frames_cannot_be_spliced_across_clients(signed: bool) -> None:
    """A stranger on the service's tcpin sends a forged frame minus its last byte; the
    vehicle's next frame would complete it in a shared parser (main: the forged pose is
    credited to the vehicle, 5 m off). Loopback TCP: one parser per client."""
    port = free_tcp_port()
    key = KEY if signed else None

    async def main() -> tuple[list[Any], int]:
        got: list[Any] = []
        ep = LinkEndpoint(
            lambda on: open_transport(parse_link_url(f"tcpin:127.0.0.1:{port}"), on),
            MavCodec(sysid=255, compid=191, key=key),
            accept=PeerFilter(1, 1, require_signed=signed),
            on_message=lambda m, now: got.append(m),
        )
        await ep.start()
        _vr, vw = await asyncio.open_connection("127.0.0.1", port)
        _sr, sw = await asyncio.open_connection("127.0.0.1", port)
        vehicle = MavCodec(sysid=1, compid=1, key=key)
        vw.write(vehicle.pack(mavlink.MAVLink_heartbeat_message(11, 3, ARMED, 0, 4, 3)))
        end = time.monotonic() + 10
        while not got and time.monotonic() < end:
            await asyncio.sleep(0.005)
        forged = _spliceable(1)
        sw.write(forged[:-1])
        await sw.drain()
        before = ep.counters.rx_bytes
        while ep.counters.rx_bytes < before + len(forged) - 1 and time.monotonic() < end:
            await asyncio.sleep(0.005)
        for k in range(20):
            vw.write(vehicle.pack(mavlink.MAVLink_local_position_ned_message(k, 1, -2, 0, 0, 0, 0)))
        while len(got) < 21 and time.monotonic() < end:
            await asyncio.sleep(0.005)
        await asyncio.sleep(0.05)
        vw.close()
        sw.close()
        await ep.close()
        return got, ep.counters.rx_malformed

    got, _malformed = asyncio.run(main())
    poses = [m for m in got if m.get_type() == "LOCAL_POSITION_NED"]
    assert [m.x for m in poses] == [1.0] * 20  # every genuine pose, no forged one


def _sitl_loop(tmp: Path, encoder: str, gcs_sysid_after_3s: int, seconds: float) -> tuple[Any, Any]:
    """The service (``encoder``, sysid 255) and the bundled SITL vehicle over the memory link,
    in virtual time; 3 s in (tracking), the vehicle's MAV_GCS_SYSID becomes
    ``gcs_sysid_after_3s`` (an autopilot reconfigured under the service: the start-up check of
    MAV_GCS_SYSID passed, so only the setpoint feedback can tell)."""
    from asvpilot_sim.scenario import build_plant
    from asvpilot_sim.sitl.clock import ManualClock
    from asvpilot_sim.sitl.params import FAST_BOOT
    from asvpilot_sim.sitl.plantfile import load_sitl_file
    from asvpilot_sim.sitl.vehicle import SitlLink, SitlVehicle

    cfg = config(
        link={"sysid": 255},
        encoder={"type": encoder},
        safety={"arm": True, "set_manual": True},
        log={"run_dir": None},
    )
    scfg = load_sitl_file(None)
    wall = ManualClock(0.0)  # the vehicle's wall clock (HEARTBEAT) follows the virtual time
    vehicle = SitlVehicle(
        build_plant(scfg),
        scfg.sitl,
        (8.0, 4.0, 2.5),
        log=lambda s: None,
        clock=wall,
        params=FAST_BOOT,
    )
    clock = {"t": 0.0}
    pair: dict[str, MemoryTransport] = {}
    vlink = SitlLink("memory", MavCodec(sysid=1, compid=1), lambda d: pair["v"].send(d))

    def on_vehicle(data: bytes, _src: Any) -> None:
        for m in vlink.codec.feed(data, datagram=True):
            vehicle.on_message(vlink, m, clock["t"])

    def factory(on_service: Any) -> MemoryTransport:
        a, b = memory_link(on_service, on_vehicle, clock=lambda: clock["t"])
        a.open = b.open = True
        pair["s"], pair["v"] = a, b
        return a

    svc = Service(cfg, log=lambda s: None, transport_factory=factory, clock=lambda: clock["t"])
    vehicle.add_link(vlink)
    dt = 0.02
    for k in range(round(seconds / dt)):
        t = k * dt
        clock["t"] = wall.now = t
        if k == round(3.0 / dt):
            assert vehicle.params.set("MAV_GCS_SYSID", gcs_sysid_after_3s) is None
        vehicle.tick(t)
        svc._tick(t, 0)
        vehicle.plant.advance(vehicle.tau(), dt)
    return svc, vehicle


@pytest.mark.parametrize("encoder", ["manual_control", "actuator_control"])
def test_a_vehicle_that_ignores_manual_control_or_actuator_setpoints_is_a_failsafe(
    tmp_path: Path, encoder: str
) -> None:
    """The SITL's MAV_GCS_SYSID moves to 254 while the service (255) tracks: main stays
    TRACKING while nothing is applied."""
    svc, vehicle = _sitl_loop(tmp_path, encoder, 254, 8.0)
    assert vehicle.counters.rejected.get(f"{encoder}: not from MAV_GCS_SYSID", 0) > 50
    tr = [x for x in svc.core.safety.history if x.new is ServiceState.FAILSAFE]
    assert tr and "vehicle ignores setpoints (SERVO_OUTPUT_RAW" in tr[0].reason
    entered = next(x for x in svc.core.safety.history if x.new is ServiceState.TRACKING).t
    assert entered < 3.0  # it was tracking when the vehicle stopped obeying
    timeout = svc.cfg.safety.ignored_timeout_s
    assert timeout < tr[0].t - 3.0 <= timeout + 1.5  # + one SERVO_OUTPUT_RAW period
    # and where the vehicle does apply them, the check stays quiet
    ok, vehicle = _sitl_loop(tmp_path, encoder, 255, 8.0)
    assert ok.core.safety.state is ServiceState.TRACKING
    assert [x.new for x in ok.core.safety.history] == [ServiceState.READY, ServiceState.TRACKING]
