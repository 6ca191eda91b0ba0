"""What the vehicle does with each received message: a dispatch table, message id -> handler.

Setpoints go to :class:`asvpilot_sim.sitl.setpoints.Setpoints`, commands to
:mod:`asvpilot_sim.sitl.commands`; the parameter protocol, SET_MODE, REQUEST_DATA_STREAM,
TIMESYNC and MAVLink FTP are answered here. PARAM_REQUEST_LIST draws at most one full list
per link per :data:`PARAM_LIST_INTERVAL_S` (wall clock): requests in between are counted and
answered by one more list when the interval is over, so a flood of 14-byte requests cannot
amplify. FILE_TRANSFER_PROTOCOL gets a NAK so that MAVProxy falls back to the parameter
protocol at once.
"""

from __future__ import annotations

import struct
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from asvpilot_sim.sitl.commands import handle_command
from asvpilot_sim.sitl.link import SitlLink
from asvpilot_sim.sitl.streams import max_stream_hz, request_data_stream

if TYPE_CHECKING:
    from asvpilot_sim.sitl.vehicle import SitlVehicle

__all__ = ["HANDLERS", "PARAM_LIST_INTERVAL_S", "send_pending_param_lists"]

PARAM_LIST_INTERVAL_S = 1.0

# MAVLink FTP opcodes / errors used for the fast NAK
FTP_NAK = 129
FTP_ERR_UNKNOWN_COMMAND = 7

Handler = Callable[["SitlVehicle", SitlLink, Any, float], None]


def _for_us(v: SitlVehicle, msg: Any) -> bool:
    ts = getattr(msg, "target_system", 0)
    tc = getattr(msg, "target_component", 0)
    return ts in (0, v.status.sysid) and tc in (0, v.compid)


def _param_name(msg: Any) -> str:
    """PARAM_* param_id as text (pymavlink gives str or bytes, NUL padded)."""
    pid = msg.param_id
    text = pid if isinstance(pid, str) else pid.decode(errors="replace")
    return str(text).rstrip("\x00")


def _rc_override(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    v.setpoints.rc_override(msg, t, v.clock.monotonic())


def _manual_control(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    v.setpoints.manual_control(msg, t, v.clock.monotonic())


def _actuator_control(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    v.setpoints.actuator_control(msg, t, v.clock.monotonic())


def _command(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if _for_us(v, msg):
        handle_command(v, link, msg, t)


def _set_mode_msg(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if msg.target_system == v.status.sysid and not v.set_mode(
        int(msg.custom_mode), f"SET_MODE from {msg.get_srcSystem()}"
    ):
        v.counters.reject("set_mode: unknown mode")


def _request_data_stream(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if not _for_us(v, msg):
        return
    capped = request_data_stream(
        link,
        msg.req_stream_id,
        float(msg.req_message_rate),
        bool(msg.start_stop),
        t,
        limit_hz=max_stream_hz(v.params["SCHED_LOOP_RATE"]),
    )
    if capped:  # capped silently, as ArduPilot does (no ACK for this message)
        v.counters.reject("stream: faster than the loop rate allows")


def _send_param_list(v: SitlVehicle, link: SitlLink) -> None:
    link.param_list_wall = v.clock.monotonic()
    link.param_list_pending = False
    for name in v.params.order:
        link.send(v.params.value_message(name))


def send_pending_param_lists(v: SitlVehicle) -> None:
    """The one more list each rate-limited link is owed, once its interval is over."""
    now = v.clock.monotonic()
    for link in v.links:
        last = link.param_list_wall
        if link.param_list_pending and last is not None and now - last >= PARAM_LIST_INTERVAL_S:
            _send_param_list(v, link)


def _param_request_list(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if not _for_us(v, msg):
        return
    last = link.param_list_wall
    if last is not None and v.clock.monotonic() - last < PARAM_LIST_INTERVAL_S:
        link.param_list_pending = True  # answered once when the interval is over
        v.counters.reject("param_request_list: rate limited")
        return
    _send_param_list(v, link)


def _param_request_read(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if not _for_us(v, msg):
        return
    name = _param_name(msg)
    if msg.param_index >= 0:
        if msg.param_index < len(v.params):
            link.send(v.params.value_message(v.params.order[msg.param_index]))
    elif name in v.params:
        link.send(v.params.value_message(name))


def _param_set(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if not _for_us(v, msg):
        return
    name = _param_name(msg)
    if name not in v.params:
        v.counters.reject("param_set: unknown parameter")  # bounded key set
        return
    why = v.params.set(name, float(msg.param_value))
    if why is not None:
        v.counters.reject("param_set: refused")
        v.statustext(f"Param refused: {why}"[:50], mavlink.MAV_SEVERITY_WARNING)
    link.send(v.params.value_message(name))


def _timesync(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if msg.tc1 == 0:
        link.send(mavlink.MAVLink_timesync_message(round(v.clock.monotonic() * 1e9), msg.ts1))


def _ftp(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if msg.target_system not in (0, v.status.sysid):
        return
    payload = bytes(msg.payload)
    if len(payload) < 12:
        return
    seq, session, opcode = struct.unpack_from("<HBB", payload, 0)
    reply = bytearray(251)
    struct.pack_into(
        "<HBBBBBBI", reply, 0, (seq + 1) & 0xFFFF, session, FTP_NAK, 1, opcode, 0, 0, 0
    )
    reply[12] = FTP_ERR_UNKNOWN_COMMAND
    link.send(
        mavlink.MAVLink_file_transfer_protocol_message(
            0, msg.get_srcSystem(), msg.get_srcComponent(), list(reply)
        )
    )


def _heartbeat(v: SitlVehicle, link: SitlLink, msg: Any, t: float) -> None:
    if msg.get_srcSystem() == v.params["MAV_GCS_SYSID"]:
        v.setpoints.gcs_heartbeat(v.clock.monotonic())


HANDLERS: dict[int, Handler] = {
    mavlink.MAVLINK_MSG_ID_RC_CHANNELS_OVERRIDE: _rc_override,
    mavlink.MAVLINK_MSG_ID_MANUAL_CONTROL: _manual_control,
    mavlink.MAVLINK_MSG_ID_SET_ACTUATOR_CONTROL_TARGET: _actuator_control,
    mavlink.MAVLINK_MSG_ID_COMMAND_LONG: _command,
    mavlink.MAVLINK_MSG_ID_COMMAND_INT: _command,
    mavlink.MAVLINK_MSG_ID_SET_MODE: _set_mode_msg,
    mavlink.MAVLINK_MSG_ID_REQUEST_DATA_STREAM: _request_data_stream,
    mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST: _param_request_list,
    mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_READ: _param_request_read,
    mavlink.MAVLINK_MSG_ID_PARAM_SET: _param_set,
    mavlink.MAVLINK_MSG_ID_TIMESYNC: _timesync,
    mavlink.MAVLINK_MSG_ID_FILE_TRANSFER_PROTOCOL: _ftp,
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: _heartbeat,
}
