"""A minimal scripted ground station for the lockstep SITL (used by a test and the benchmark).

    python -m tools.lockstep_client --port 14570 [--throttle-pwm 1700]

Listens on 127.0.0.1:PORT (start the SITL with ``--lockstep --out udpout:127.0.0.1:PORT``),
arms the vehicle on the first state, then answers every ATTITUDE with one
RC_CHANNELS_OVERRIDE (constant throttle), until the SITL stops publishing. Blocking socket,
no asyncio, pymavlink's bare parser: the point is to measure the SITL, not the client.
"""

from __future__ import annotations

import argparse
import json
import socket
import sys
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

IGN = 65535


def run_client(
    port: int,
    *,
    throttle_pwm: int = 1700,
    idle_timeout: float = 3.0,
    max_steps: int = 10**7,
    ready: Callable[[], object] | None = None,
) -> dict[str, Any]:
    """Serve one lockstep run; return the states seen and the timing.

    ``ready`` is called once the socket is bound (start the SITL there, so that no state is
    sent before anybody listens).
    """
    # pymavlink's own parser and packer, no counters: the point is to measure the SITL
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    mav.robust_parsing = True

    def pack(msg: Any) -> bytes:
        buf: bytes = msg.pack(mav)
        mav.seq = (mav.seq + 1) % 256
        return buf

    override = mavlink.MAVLink_rc_channels_override_message(
        1, 1, IGN, IGN, throttle_pwm, IGN, IGN, IGN, IGN, IGN
    )
    arm = mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
    )
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.bind(("127.0.0.1", port))
    sock.settimeout(idle_timeout)
    if ready is not None:
        ready()
    peer = None
    armed = False
    states: list[tuple[int, float, float, float, float]] = []
    last_lp: Any = None
    t_first = t_last = 0.0
    lp_id = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
    att_id = mavlink.MAVLINK_MSG_ID_ATTITUDE
    try:
        while len(states) < max_steps:
            try:
                data, peer = sock.recvfrom(65536)
            except TimeoutError:
                break
            for m in mav.parse_buffer(data) or ():
                mid = m.get_msgId()
                if mid == lp_id:
                    last_lp = m
                elif mid == att_id and last_lp is not None:
                    if not states:
                        t_first = time.perf_counter()
                    t_last = time.perf_counter()
                    states.append((m.time_boot_ms, last_lp.x, last_lp.y, m.yaw, last_lp.vx))
                    if not armed:
                        sock.sendto(pack(arm), peer)
                        armed = True
                    sock.sendto(pack(override), peer)
    finally:
        sock.close()
    wall = t_last - t_first
    sim = (states[-1][0] - states[0][0]) / 1000.0 if len(states) > 1 else 0.0
    return {
        "steps": len(states),
        "sim_s": sim,
        "wall_s": wall,
        "speedup": sim / wall if wall > 0 else None,
        "final": states[-1] if states else None,
        "states": states,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--port", type=int, required=True)
    ap.add_argument("--throttle-pwm", type=int, default=1700)
    args = ap.parse_args(argv)
    res = run_client(args.port, throttle_pwm=args.throttle_pwm)
    res.pop("states")
    print(json.dumps(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
