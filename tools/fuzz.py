"""Fuzz the receive paths of the service and of the SITL vehicle (no sockets).

    python -m tools.fuzz [--n 1000000] [--seed 1]

Inputs are a mix of (1) structure-aware messages: every message type the two sides handle,
packed with a valid CRC but random field values (NaN, inf, huge, negative, out-of-range ids),
from the right and from wrong sysids; (2) byte-level mutations of valid packets (bit flips,
byte changes, truncation, splicing, repetition); (3) random garbage. Each input goes through
the same code as a received datagram (codec -> dispatch / vehicle handlers); the control step,
failsafe logic and SITL tick run in between. Passes when no exception escapes and every
setpoint the service emitted, and every force the SITL applied, is finite.
"""

from __future__ import annotations

import argparse
import json
import math
import random
import struct
import sys
import time
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot.service.config import ServiceConfig
from asvpilot.service.runner import Service

SPECIAL = (math.nan, math.inf, -math.inf, 0.0, -0.0, 1e38, -1e38, 3.4e38, 1e-45)


def _float(r: random.Random) -> float:
    k = r.random()
    if k < 0.3:
        return r.choice(SPECIAL)
    if k < 0.6:
        return r.uniform(-20, 20)
    return float(struct.unpack("<f", struct.pack("<I", r.getrandbits(32)))[0])


def _int(r: random.Random, bits: int, signed: bool = False) -> int:
    if r.random() < 0.3:
        if signed:
            return r.choice([0, 1, -1, (1 << (bits - 1)) - 1, -(1 << (bits - 1))])
        return r.choice([0, 1, (1 << bits) - 1, 65535 & ((1 << bits) - 1)])
    v = r.getrandbits(bits)
    return v - (1 << bits) if signed and v >= 1 << (bits - 1) else v


def random_message(r: random.Random) -> Any:
    """A message of a handled type with random field values."""
    f, i = _float, _int
    kind = r.randrange(12)
    ms = i(r, 32)
    if kind == 0:
        return mavlink.MAVLink_local_position_ned_message(ms, f(r), f(r), f(r), f(r), f(r), f(r))
    if kind == 1:
        return mavlink.MAVLink_attitude_message(ms, f(r), f(r), f(r), f(r), f(r), f(r))
    if kind == 2:
        return mavlink.MAVLink_heartbeat_message(i(r, 8), i(r, 8), i(r, 8), i(r, 32), i(r, 8), 3)
    if kind == 3:
        return mavlink.MAVLink_rc_channels_override_message(
            r.choice([1, 0, 255]), r.choice([1, 0]), *[i(r, 16) for _ in range(18)]
        )
    if kind == 4:
        return mavlink.MAVLink_manual_control_message(
            r.choice([1, 0]),
            i(r, 16, True),
            i(r, 16, True),
            i(r, 16, True),
            i(r, 16, True),
            i(r, 16),
        )
    if kind == 5:
        return mavlink.MAVLink_set_actuator_control_target_message(
            i(r, 64), i(r, 8), 1, 1, [f(r) for _ in range(8)]
        )
    if kind == 6:
        return mavlink.MAVLink_command_long_message(
            r.choice([1, 0, 9]),
            r.choice([1, 0]),
            r.choice([400, 176, 511, 512, 510, 520, i(r, 16)]),
            0,
            *[f(r) for _ in range(7)],
        )
    if kind == 7:
        return mavlink.MAVLink_command_ack_message(
            r.choice([400, 176, 511, i(r, 16)]), i(r, 8), 0, 0, 255, 191
        )
    if kind == 8:
        name = bytes(r.randrange(32, 127) for _ in range(r.randrange(0, 17)))
        return mavlink.MAVLink_param_set_message(1, 1, name, f(r), i(r, 8))
    if kind == 9:
        return mavlink.MAVLink_param_request_read_message(1, 1, b"RC_OVERRIDE_TIME", i(r, 16, True))
    if kind == 10:
        return mavlink.MAVLink_request_data_stream_message(1, 1, i(r, 8), i(r, 16), i(r, 8))
    return mavlink.MAVLink_file_transfer_protocol_message(
        0, 1, 1, [r.randrange(256) for _ in range(251)]
    )


def mutate(r: random.Random, data: bytes, corpus: list[bytes]) -> bytes:
    b = bytearray(data)
    for _ in range(r.randrange(1, 4)):
        op = r.randrange(6)
        if op == 0 and b:
            k = r.randrange(len(b))
            b[k] ^= 1 << r.randrange(8)
        elif op == 1 and b:
            b[r.randrange(len(b))] = r.randrange(256)
        elif op == 2 and len(b) > 1:
            del b[r.randrange(1, len(b)) :]
        elif op == 3:
            other = r.choice(corpus)
            cut = r.randrange(len(other) + 1)
            b += other[cut:]
        elif op == 4:
            b = b * r.randrange(2, 4)
        else:
            pos = r.randrange(len(b) + 1)
            b[pos:pos] = bytes(r.randrange(256) for _ in range(r.randrange(1, 8)))
    return bytes(b)


def fuzz(n: int, seed: int = 1) -> dict[str, Any]:
    r = random.Random(seed)
    # The service, its link never opened: captured sends instead.
    # A virtual clock, advanced with the SITL's time: what the service judges (staleness,
    # rates, the tick) does not depend on how fast this machine runs the loop.
    clock = [1000.0]
    svc = Service(ServiceConfig(), log=lambda text: None, clock=lambda: clock[0])
    sent: list[bytes] = []

    def capture(data: bytes) -> bool:
        sent.append(data)
        return True

    svc.transport.send = capture  # type: ignore[method-assign]
    svc.core.vehicle.armed = True
    # The SITL vehicle with a capturing link.
    from asvpilot_sim.scenario import build_plant
    from asvpilot_sim.sitl.params import FAST_BOOT
    from asvpilot_sim.sitl.plantfile import load_sitl_file
    from asvpilot_sim.sitl.vehicle import SitlLink, SitlVehicle

    scfg = load_sitl_file(None)
    vehicle = SitlVehicle(
        build_plant(scfg), scfg.sitl, (8.0, 4.0, 2.5), log=lambda s: None, params=FAST_BOOT
    )
    vlink = SitlLink("fuzz", MavCodec(sysid=1, compid=1), lambda data: True)
    vehicle.add_link(vlink)
    identities = [
        MavCodec(sysid=1, compid=1),
        MavCodec(sysid=255, compid=190),
        MavCodec(sysid=42, compid=1),
    ]
    corpus = [identities[0].pack(random_message(r)) for _ in range(64)]
    t_sim = 0.0
    checked = 0
    rx = MavCodec(sysid=1, compid=1)
    t0 = time.perf_counter()
    for k in range(n):
        p = r.random()
        if p < 0.5:
            data = r.choice(identities).pack(random_message(r))
        elif p < 0.9:
            data = mutate(r, r.choice(corpus), corpus)
        else:
            data = bytes(r.randrange(256) for _ in range(r.randrange(1, 300)))
        svc.endpoint._on_data(data, ("127.0.0.1", 14555))
        for m in vlink.codec.feed(data, datagram=True):
            vehicle.on_message(vlink, m, t_sim)
        if k % 50 == 0:
            clock[0] += 0.02
            now = clock[0]
            # Keep the service able to command (the random identities and clocks look like a
            # spoofing attack, which rightly blocks tracking): the output path gets fuzzed too.
            core = svc.core
            v = core.vehicle
            v.heartbeat_t, v.armed, v.mode = now, True, 0
            core.conflict.t = core.state.conflict_t = -math.inf
            svc._tick(now, 0)
            t_sim += 0.02
            tau = vehicle.tau()
            if not all(math.isfinite(x) for x in tau):
                raise AssertionError(f"SITL force not finite: {tau}")
            vehicle.plant.advance(tau, 0.02)
            vehicle.tick(t_sim)
        if sent:
            for m in rx.feed(b"".join(sent)):
                if m.get_type() == "RC_CHANNELS_OVERRIDE":
                    for c in (m.chan1_raw, m.chan3_raw, m.chan4_raw):
                        if not 1000 <= c <= 2000:
                            raise AssertionError(f"setpoint out of range: {m}")
                    checked += 1
            sent.clear()
    wall = time.perf_counter() - t0
    return {
        "inputs": n,
        "seconds": wall,
        "service": {
            "rx_packets": svc.codec.counters.rx_packets,
            "malformed": svc.codec.counters.rx_malformed,
            "rejected": sum(svc.snapshot().link.rejected.values()),
            "handler_errors": svc.core.fault.count,
        },
        "sitl": {
            "rx_packets": vlink.codec.counters.rx_packets,
            "malformed": vlink.codec.counters.rx_malformed,
            "rejected": sum(vehicle.counters.rejected.values()),
        },
        "setpoints_checked": checked,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--n", type=int, default=1_000_000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    print(json.dumps(fuzz(args.n, args.seed), indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
