"""Stream rates a link may ask for (SET_MESSAGE_INTERVAL, REQUEST_DATA_STREAM), virtual time.

Issue 10: any unsigned sender could set a link's streams to 1 kHz per message. ArduPilot
denies an interval faster than its loop allows (MAV_RESULT_DENIED) and caps
REQUEST_DATA_STREAM rates silently; the SITL does the same at MAX_STREAM_HZ.
"""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot.link.codec import MavCodec
from asvpilot_sim.scenario import build_plant
from asvpilot_sim.sitl.params import FAST_BOOT
from asvpilot_sim.sitl.plantfile import load_sitl_file
from asvpilot_sim.sitl.streams import MAX_STREAM_HZ
from asvpilot_sim.sitl.vehicle import SitlLink, SitlVehicle

ATT = mavlink.MAVLINK_MSG_ID_ATTITUDE


class Capture:
    def __init__(self) -> None:
        self.sent: list[bytes] = []
        self.rx = MavCodec(sysid=255, compid=190)

    def __call__(self, data: bytes) -> bool:
        self.sent.append(data)
        return True

    def messages(self) -> list[Any]:
        out = [m for d in self.sent for m in self.rx.feed(d, datagram=True)]
        self.sent.clear()
        return out


def _vehicle() -> tuple[SitlVehicle, SitlLink, Capture]:
    cfg = load_sitl_file(None)
    v = SitlVehicle(
        build_plant(cfg), cfg.sitl, (8.0, 4.0, 2.5), log=lambda s: None, params=FAST_BOOT
    )
    cap = Capture()
    link = SitlLink("test", MavCodec(sysid=1, compid=1), cap)
    v.add_link(link)
    return v, link, cap


def _send(v: SitlVehicle, link: SitlLink, cap: Capture, msg: Any, t: float = 0.0) -> list[Any]:
    """Deliver ``msg`` from a stranger (unsigned, not SYSID_MYGCS); return the ACKs."""
    stranger = MavCodec(sysid=66, compid=1)
    for m in link.codec.feed(stranger.pack(msg), datagram=True):
        v.on_message(link, m, t)
    return [m for m in cap.messages() if m.get_type() == "COMMAND_ACK"]


def _interval(msgid: int, interval_us: float) -> Any:
    return mavlink.MAVLink_command_long_message(
        1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msgid, interval_us, 0, 0, 0, 0, 0
    )


def _rate_hz(v: SitlVehicle, cap: Capture, mtype: str, t0: float, seconds: float) -> float:
    """Messages of ``mtype`` per second over ``seconds`` of 1 ms ticks (faster than any cap)."""
    cap.messages()
    n = round(seconds * 1000)
    for k in range(n):
        v.tick(t0 + k * 0.001)
    return sum(1 for m in cap.messages() if m.get_type() == mtype) / seconds


@pytest.mark.parametrize("interval_us", [1000, 1, 9999])
def test_too_fast_an_interval_is_denied_and_the_rate_stays(interval_us: int) -> None:
    v, link, cap = _vehicle()
    (ack,) = _send(v, link, cap, _interval(ATT, interval_us))
    assert ack.command == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert ack.target_system == 66  # answered to the sender
    assert link.intervals[ATT] == pytest.approx(1.0)  # the default (1 Hz) stays
    assert _rate_hz(v, cap, "ATTITUDE", 0.0, 1.0) == pytest.approx(1, abs=1)
    assert v.counters.rejected["stream: faster than the loop rate allows"] == 1


def test_the_maximum_itself_is_accepted_and_served() -> None:
    v, link, cap = _vehicle()
    (ack,) = _send(v, link, cap, _interval(ATT, 1e6 / MAX_STREAM_HZ))
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert _rate_hz(v, cap, "ATTITUDE", 0.0, 1.0) == pytest.approx(MAX_STREAM_HZ, abs=1)


def test_interval_edge_values_follow_ardupilot() -> None:
    v, link, cap = _vehicle()
    (ack,) = _send(v, link, cap, _interval(ATT, -2))  # below -1: invalid
    assert ack.result == mavlink.MAV_RESULT_DENIED and link.intervals[ATT] > 0
    (ack,) = _send(v, link, cap, _interval(ATT, -1))  # -1: stop
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED and link.intervals[ATT] == 0
    (ack,) = _send(v, link, cap, _interval(ATT, 0))  # 0: default
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert link.intervals[ATT] == pytest.approx(1.0)
    (ack,) = _send(v, link, cap, _interval(ATT, 1e9))  # longer than a minute: one minute
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED and link.intervals[ATT] == 60.0


def test_request_data_stream_is_capped_not_obeyed() -> None:
    v, link, cap = _vehicle()
    req = mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_ALL, 1000, 1)
    assert _send(v, link, cap, req) == []  # no ACK exists for this message
    assert v.counters.rejected["stream: faster than the loop rate allows"] == 1
    assert _rate_hz(v, cap, "ATTITUDE", 0.0, 1.0) == pytest.approx(MAX_STREAM_HZ, abs=1)
    assert all(iv >= 1 / MAX_STREAM_HZ - 1e-12 for iv in link.intervals.values())
    # a rate within the limit is obeyed as before
    req = mavlink.MAVLink_request_data_stream_message(1, 1, mavlink.MAV_DATA_STREAM_EXTRA1, 20, 1)
    _send(v, link, cap, req, t=1.0)
    assert _rate_hz(v, cap, "ATTITUDE", 1.0, 1.0) == pytest.approx(20, abs=1)


def test_a_stranger_cannot_make_a_link_exceed_the_cap() -> None:
    """Every streamed message at its fastest: the link carries at most 8 x MAX_STREAM_HZ."""
    v, link, cap = _vehicle()
    for msgid in list(link.intervals):  # every streamed message
        for interval_us in (1, 100, 1000, 5000, 1e6 / MAX_STREAM_HZ):
            _send(v, link, cap, _interval(msgid, interval_us))
    cap.messages()
    for k in range(1000):
        v.tick(k * 0.001, streams=True)
    sent = [m for m in cap.messages() if m.get_type() != "HEARTBEAT"]
    assert len(link.intervals) == 8
    assert 7 * MAX_STREAM_HZ <= len(sent) <= 8 * MAX_STREAM_HZ + 8  # was ~8 x 1000


def test_amplification_tool_reports_the_cap() -> None:
    from tools.stream_amplification import measure

    fast = measure(1000.0)  # 1 kHz per message: all refused, the defaults stay
    assert fast["accepted"] == 0 and fast["stream_msgs_per_s"] <= 115
    worst = measure(1e6 / MAX_STREAM_HZ)  # the fastest allowed, for all 8 streams
    assert worst["accepted"] == 8
    assert worst["stream_msgs_per_s"] <= 8 * MAX_STREAM_HZ + 8
