"""Record a calibration excitation run on the SITL vehicle, in process and in lockstep.

    python -m tools.excite config/scenarios/realistic-circle-thrusters.yaml --out excite.tlog \
        [--duration 300] [--hold 3] [--amplitude 0.6] [--seed 1] [--param NAME=VALUE ...]

The :class:`asvpilot_sim.sitl.vehicle.SitlVehicle` of the scenario (its ArduPilot mixer and
thrusters) is armed and driven with :func:`asvpilot.calibrate.excitation_sequence` as
RC_CHANNELS_OVERRIDE from sysid 255, one per state at the control rate. Every packet either
side sends is written to the tlog, as the service's traffic.tlog would hold it (no
disturbance: it is removed from the scenario, a calibration is done in calm water).
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import replace
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.calibrate import excitation_sequence
from asvpilot.link.codec import MavCodec
from asvpilot.link.setpoint import pwm_from_norm
from asvpilot.runlog import TlogWriter
from asvpilot_sim.scenario import build_plant
from asvpilot_sim.sitl.params import FAST_BOOT
from asvpilot_sim.sitl.plantfile import load_sitl_file
from asvpilot_sim.sitl.vehicle import COMPID, SitlLink, SitlVehicle

IGN = 65535


def record(
    scenario: str | Path,
    out: Path,
    *,
    duration_s: float = 300.0,
    hold_s: float = 3.0,
    amplitude: float = 0.6,
    seed: int = 1,
    params: dict[str, float] | None = None,
) -> int:
    """Write the excitation tlog; return the number of packets."""
    cfg = load_sitl_file(scenario)
    cfg = replace(cfg, disturbance=(), current=None)
    tlog = TlogWriter(out)
    t_now = [0.0]

    def sink(data: bytes) -> bool:
        tlog.write(data, 1.7e9 + t_now[0])
        return True

    vehicle = SitlVehicle(
        build_plant(cfg, actuator_input="channels"),
        cfg.sitl,
        cfg.sitl.force_max or (8.0, 4.0, 2.5),
        log=lambda _s: None,
        params={**FAST_BOOT, **(params or {})},
    )
    vlink = SitlLink("tlog", MavCodec(sysid=cfg.sitl.sysid, compid=COMPID), sink)
    vehicle.add_link(vlink)
    gcs = MavCodec(sysid=255, compid=191)
    rx = MavCodec(sysid=cfg.sitl.sysid, compid=COMPID)

    def to_vehicle(msg: object, t: float) -> None:
        data = gcs.pack(msg)
        sink(data)
        for m in rx.feed(data, datagram=True):
            vehicle.on_message(vlink, m, t)

    to_vehicle(
        mavlink.MAVLink_command_long_message(
            cfg.sitl.sysid, COMPID, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        ),
        0.0,
    )
    ch = cfg.sitl.rc_channels
    seq = list(excitation_sequence(duration_s, hold_s, amplitude, seed))
    dt = 1.0 / cfg.control_rate_hz
    steps = round(duration_s / dt)
    j = 0
    for k in range(steps):
        t = k * dt
        t_now[0] = t
        lp, att = vehicle.state_messages(t)
        vlink.send(lp)
        vlink.send(att)
        while j + 1 < len(seq) and seq[j + 1][0] <= t + 1e-9:
            j += 1
        c = seq[j][1]
        chans = [IGN] * 8 + [0] * 10
        chans[ch.surge - 1] = pwm_from_norm(c[0])
        chans[ch.sway - 1] = pwm_from_norm(c[1])
        chans[ch.yaw - 1] = pwm_from_norm(c[2])
        to_vehicle(mavlink.MAVLink_rc_channels_override_message(cfg.sitl.sysid, COMPID, *chans), t)
        vehicle.plant.advance(vehicle.tau(), dt)
    tlog.close()
    return tlog.packets


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenario")
    ap.add_argument("--out", required=True)
    ap.add_argument("--duration", type=float, default=300.0)
    ap.add_argument("--hold", type=float, default=3.0)
    ap.add_argument("--amplitude", type=float, default=0.6)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--param", action="append", default=[], help="NAME=VALUE (SITL parameter)")
    args = ap.parse_args(argv)
    params = {}
    for item in args.param:
        name, _, value = item.partition("=")
        params[name] = float(value)
    n = record(
        args.scenario,
        Path(args.out),
        duration_s=args.duration,
        hold_s=args.hold,
        amplitude=args.amplitude,
        seed=args.seed,
        params=params,
    )
    print(f"wrote {args.out}: {n} packets")
    return 0


if __name__ == "__main__":
    sys.exit(main())
