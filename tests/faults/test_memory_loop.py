"""Fast in-process loop tests: service + SITL vehicle over the in-memory lossy transport pair
(no sockets, no subprocesses)."""

from __future__ import annotations

import asyncio
import dataclasses
import math
import time
from typing import Any

from asvpilot.link.codec import MavCodec
from asvpilot.service.config import ServiceConfig
from asvpilot.service.runner import Service
from asvpilot_sim.faults import FaultConfig, dropped, memory_pair
from asvpilot_sim.scenario import build_plant
from asvpilot_sim.sitl.params import FAST_BOOT
from asvpilot_sim.sitl.plantfile import load_sitl_file
from asvpilot_sim.sitl.vehicle import SitlLink, SitlVehicle

from .harness import SCENARIO


async def _loop(
    duration: float,
    up: FaultConfig,
    down: FaultConfig,
    stop_after: float | None = None,
    at: tuple[float, Any] | None = None,
) -> dict[str, Any]:
    """Service + SITL vehicle in-process; ``at=(t, fn)`` calls ``fn(vehicle)`` at wall time t."""
    base = ServiceConfig()
    cfg = dataclasses.replace(
        base,
        duration=duration,
        log=dataclasses.replace(base.log, run_dir=None),
        safety=dataclasses.replace(base.safety, arm=True, set_manual=True),
    )
    scfg = load_sitl_file(SCENARIO)
    vehicle = SitlVehicle(
        build_plant(scfg), scfg.sitl, (8.0, 4.0, 2.5), log=lambda s: None, params=FAST_BOOT
    )
    vlink = SitlLink("memory", MavCodec(sysid=1, compid=1), lambda data: False)
    forces: list[tuple[float, float, float]] = []
    clock = {"t": 0.0}

    def on_vehicle(data: bytes, _source: Any) -> None:
        for m in vlink.codec.feed(data, datagram=True):
            vehicle.on_message(vlink, m, clock["t"])

    pair: dict[str, Any] = {}

    def factory(on_service: Any) -> Any:
        a, b = memory_pair(on_service, on_vehicle, a_to_b=up, b_to_a=down, seed=5)
        pair["service"], pair["vehicle"] = a, b
        return a

    svc = Service(cfg, log=lambda s: None, transport_factory=factory)
    vt = pair["vehicle"]
    await vt.start()
    vlink.send_bytes = vt.send
    vehicle.add_link(vlink)

    async def sim() -> None:
        t0 = time.monotonic()
        while True:
            await asyncio.sleep(0.005)
            dt = time.monotonic() - t0 - clock["t"]
            tau = vehicle.tau()
            forces.append(tau)
            vehicle.plant.advance(tau, dt)
            clock["t"] += dt
            vehicle.tick(clock["t"])

    task = asyncio.create_task(sim())
    if stop_after is not None:
        asyncio.get_running_loop().call_later(stop_after, svc.stop_event.set)
    if at is not None:
        asyncio.get_running_loop().call_later(at[0], at[1], vehicle)
    code = await svc.run()
    task.cancel()
    return {
        "code": code,
        "svc": svc,
        "vehicle": vehicle,
        "vlink": vlink,
        "pair": pair,
        "forces": forces,
    }


def test_lossy_memory_loop_tracks_and_counts_loss() -> None:
    r = asyncio.run(
        _loop(
            6.0,
            FaultConfig(loss=0.2, jitter_ms=20, duplicate=0.02),
            FaultConfig(loss=0.2, jitter_ms=20),
        )
    )
    assert r["code"] == 0
    svc = r["svc"]
    assert svc.steps >= 0.9 * 6.0 * 50
    # loss counted from sequence numbers equals what the memory link dropped (both ways)
    assert abs(svc.codec.counters.rx_lost - dropped(r["pair"]["vehicle"])) <= 3
    assert abs(r["vlink"].codec.counters.rx_lost - dropped(r["pair"]["service"])) <= 3
    assert all(all(math.isfinite(x) and abs(x) <= 8.0 for x in f) for f in r["forces"])
    assert any(f != (0.0, 0.0, 0.0) for f in r["forces"])  # the vehicle was driven


def test_position_without_attitude_is_not_a_state() -> None:
    """Dropping every ATTITUDE: the service never tracks and never commands."""
    drop_att = FaultConfig(drop_if=lambda i, data: len(data) > 7 and data[7] == 30)
    r = asyncio.run(_loop(60.0, FaultConfig(), drop_att, stop_after=3.0))
    svc = r["svc"]
    assert svc.state.counters.positions > 100 and svc.state.counters.attitudes == 0
    assert svc.steps == 0
    assert "tracking" not in [t.new.value for t in svc.safety.history]
    assert all(f == (0.0, 0.0, 0.0) for f in r["forces"])


def test_a_vehicle_that_stops_obeying_is_a_failsafe() -> None:
    """The real SITL vehicle, not a script: SYSID_MYGCS changed mid-run (the operator's GCS
    took over), so it rejects the service's RC overrides; the RC_CHANNELS it streams show
    what it applies, which disagrees with what was sent: FAILSAFE within about one second."""
    t_change = 2.5

    def take_over(vehicle: SitlVehicle) -> None:
        assert vehicle.params.set("SYSID_MYGCS", 42.0) is None

    r = asyncio.run(
        _loop(60.0, FaultConfig(), FaultConfig(), stop_after=6.0, at=(t_change, take_over))
    )
    svc, vehicle = r["svc"], r["vehicle"]
    states = [(t.new.value, t.reason) for t in svc.safety.history]
    assert ("tracking", "vehicle armed and ready") in states or any(
        s == "tracking" for s, _ in states
    )
    assert vehicle.counters.rejected.get("rc_override: not from MAV_GCS_SYSID", 0) > 50
    fails = [reason for s, reason in states if s == "failsafe"]
    assert fails and any("vehicle ignores setpoints" in why for why in fails), states
