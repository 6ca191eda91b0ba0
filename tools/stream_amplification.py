"""What a stranger's stream requests cost the SITL's link (virtual time, no sockets).

    python -m tools.stream_amplification [--interval-us 1000]

An unsigned sender (sysid 66) sends one SET_MESSAGE_INTERVAL per streamed message with the
given interval; the vehicle then ticks every 2 ms (the runner's frame) for one second of
virtual time. Prints JSON: the request bytes, and the stream messages and bytes per second
the link then carries (HEARTBEAT excluded), plus how many requests were ACCEPTED.
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot_sim.scenario import build_plant
from asvpilot_sim.sitl.params import FAST_BOOT
from asvpilot_sim.sitl.plantfile import load_sitl_file
from asvpilot_sim.sitl.streams import MAX_STREAM_HZ, STREAMED
from asvpilot_sim.sitl.vehicle import SitlLink, SitlVehicle

FRAME_S = 0.002


def measure(interval_us: float) -> dict[str, Any]:
    """Run the requests and one second of ticks; return the figures."""
    cfg = load_sitl_file(None)
    v = SitlVehicle(
        build_plant(cfg), cfg.sitl, (8.0, 4.0, 2.5), log=lambda s: None, params=FAST_BOOT
    )
    sent: list[bytes] = []

    def capture(data: bytes) -> bool:
        sent.append(data)
        return True

    link = SitlLink("measured", MavCodec(sysid=1, compid=1), capture)
    v.add_link(link)
    stranger = MavCodec(sysid=66, compid=1)
    request_bytes = 0
    for msgid in STREAMED:
        data = stranger.pack(
            mavlink.MAVLink_command_long_message(
                1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msgid, interval_us, 0, 0, 0, 0, 0
            )
        )
        request_bytes += len(data)
        for m in link.codec.feed(data, datagram=True):
            v.on_message(link, m, 0.0)
    rx = MavCodec(sysid=66, compid=1)
    acks = [m for d in sent for m in rx.feed(d, datagram=True) if m.get_type() == "COMMAND_ACK"]
    sent.clear()
    for k in range(round(1.0 / FRAME_S)):
        v.tick(k * FRAME_S)
    stream = [m for d in sent for m in rx.feed(d, datagram=True) if m.get_type() != "HEARTBEAT"]
    return {
        "interval_us": interval_us,
        "max_stream_hz": MAX_STREAM_HZ,
        "requests": len(STREAMED),
        "request_bytes": request_bytes,
        "accepted": sum(1 for a in acks if a.result == mavlink.MAV_RESULT_ACCEPTED),
        "stream_msgs_per_s": len(stream),
        "stream_bytes_per_s": sum(len(m.get_msgbuf()) for m in stream),
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--interval-us", type=float, default=1000.0, help="requested interval")
    args = ap.parse_args(argv)
    print(json.dumps(measure(args.interval_us)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
