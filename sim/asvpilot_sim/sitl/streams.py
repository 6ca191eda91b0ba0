"""Message streams per link: default rates, SET_MESSAGE_INTERVAL / REQUEST_DATA_STREAM with
ArduPilot's answers, and which streams are due.

ArduPilot (``GCS_MAVLINK::set_message_interval``) answers a SET_MESSAGE_INTERVAL faster than
0.8 x ``SCHED_LOOP_RATE`` with MAV_RESULT_DENIED (Rover's default loop, 50 Hz: 40 Hz is the
fastest accepted), an interval below -1 with DENIED, clamps intervals above 60 s, and caps
REQUEST_DATA_STREAM rates silently (that message has no ACK). The SITL gives the same
answers, and never more than :data:`MAX_STREAM_HZ` whatever the loop rate: a real
autopilot's UART also bounds its streams, our UDP/TCP links do not, so one 40-byte request
must not be able to draw hundreds of messages per second (issue 10). Without an accepted
request the streams run at their defaults (``sitl.streams``: ~1 Hz, as the firmware's).
"""

from __future__ import annotations

from collections.abc import Iterator

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot_sim.sitl.config import StreamRates
from asvpilot_sim.sitl.link import SitlLink

__all__ = [
    "DATA_STREAM_GROUPS",
    "LOOP_RATE_SHARE",
    "MAX_STREAM_HZ",
    "MAX_STREAM_INTERVAL_S",
    "STATE_IDS",
    "STREAMED",
    "due_streams",
    "max_stream_hz",
    "request_data_stream",
    "reset_streams",
    "set_message_interval",
]

MAX_STREAM_HZ = 100.0
"""Our bandwidth bound per message per link (twice the service's 50 Hz state rate)."""
MAX_STREAM_INTERVAL_S = 60.0
LOOP_RATE_SHARE = 0.8
"""ArduPilot: a stream may run at most at this share of SCHED_LOOP_RATE."""

# Stream ids we serve (and the StreamRates field of their default rate).
STREAMED = {
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: "local_position_ned",
    mavlink.MAVLINK_MSG_ID_ATTITUDE: "attitude",
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: "sys_status",
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: "system_time",
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: "global_position_int",
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: "home_position",
    mavlink.MAVLINK_MSG_ID_RC_CHANNELS: "rc_channels",
    mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW: "servo_output_raw",
}
STATE_IDS = (mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED, mavlink.MAVLINK_MSG_ID_ATTITUDE)
"""What the lockstep clock sends itself, once per step."""
DATA_STREAM_GROUPS = {
    mavlink.MAV_DATA_STREAM_EXTENDED_STATUS: (mavlink.MAVLINK_MSG_ID_SYS_STATUS,),
    mavlink.MAV_DATA_STREAM_POSITION: (
        mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
        mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    ),
    mavlink.MAV_DATA_STREAM_EXTRA1: (mavlink.MAVLINK_MSG_ID_ATTITUDE,),
    mavlink.MAV_DATA_STREAM_EXTRA3: (mavlink.MAVLINK_MSG_ID_SYSTEM_TIME,),
    # ArduPilot's STREAM_RC_CHANNELS group (SRn_RC_CHAN)
    mavlink.MAV_DATA_STREAM_RC_CHANNELS: (
        mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW,
        mavlink.MAVLINK_MSG_ID_RC_CHANNELS,
    ),
}


def max_stream_hz(sched_loop_rate_hz: float) -> float:
    """The fastest rate a stream request gets: 0.8 x SCHED_LOOP_RATE, at most MAX_STREAM_HZ."""
    return min(LOOP_RATE_SHARE * sched_loop_rate_hz, MAX_STREAM_HZ)


def _default_interval(rates: StreamRates, msgid: int) -> float:
    hz = float(getattr(rates, STREAMED[msgid]))
    return 1.0 / hz if hz > 0 else 0.0


def reset_streams(link: SitlLink, rates: StreamRates) -> None:
    """Every stream of ``link`` at its default rate."""
    link.intervals.clear()
    for msgid in STREAMED:
        iv = _default_interval(rates, msgid)
        if iv > 0:
            link.intervals[msgid] = iv


def set_message_interval(
    link: SitlLink,
    msgid: int,
    interval_us: int,
    t: float,
    *,
    rates: StreamRates,
    limit_hz: float,
) -> tuple[int, bool]:
    """MAV_CMD_SET_MESSAGE_INTERVAL: (MAV_RESULT, refused for being too fast).

    ``interval_us``: -1 off, 0 default, else the interval (ArduPilot: ``(int32_t)param2``).
    A refused request leaves the old rate in place.
    """
    if msgid not in STREAMED or interval_us < -1:
        return mavlink.MAV_RESULT_DENIED, False
    if 0 < interval_us < 1e6 / limit_hz:
        return mavlink.MAV_RESULT_DENIED, True
    if interval_us == -1:
        link.intervals[msgid] = 0.0
    elif interval_us == 0:
        link.intervals[msgid] = _default_interval(rates, msgid)
    else:
        link.intervals[msgid] = min(interval_us * 1e-6, MAX_STREAM_INTERVAL_S)
    link.due[msgid] = t
    return mavlink.MAV_RESULT_ACCEPTED, False


def request_data_stream(
    link: SitlLink, stream_id: int, rate_hz: float, start: bool, t: float, *, limit_hz: float
) -> bool:
    """REQUEST_DATA_STREAM for a group (or all); returns whether the rate was capped."""
    ids: tuple[int, ...]
    if stream_id == mavlink.MAV_DATA_STREAM_ALL:
        ids = tuple(i for g in DATA_STREAM_GROUPS.values() for i in g)
    else:
        ids = DATA_STREAM_GROUPS.get(stream_id, ())
    capped = bool(ids) and start and rate_hz > limit_hz
    hz = limit_hz if capped else rate_hz
    for msgid in ids:
        link.intervals[msgid] = 1.0 / hz if start and hz > 0 else 0.0
        link.due[msgid] = t
    return capped


def due_streams(link: SitlLink, t: float, *, skip_state: bool) -> Iterator[int]:
    """The message ids due on ``link`` at sim time ``t`` (their next time is advanced on the
    interval grid, without bursts after a stall)."""
    due_at = link.due
    for msgid, interval in link.intervals.items():
        if interval <= 0 or (skip_state and msgid in STATE_IDS):
            continue
        due = due_at.get(msgid, 0.0)
        if t + 1e-9 >= due:
            due_at[msgid] = max(due + interval, t + 0.5 * interval)
            yield msgid
