"""Every MAVLink message the service core sends, built in one place.

The setpoint itself (RC_CHANNELS_OVERRIDE, MANUAL_CONTROL, SET_ACTUATOR_CONTROL_TARGET) is the
encoder's (:mod:`asvpilot.service.encoder`): its bytes depend on the configured mapping. This
module builds the rest: our HEARTBEAT, the commands we send the vehicle, the operator's
STATUSTEXT and the NAMED_VALUE_FLOAT telemetry.
"""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

__all__ = [
    "STATUSTEXT_LEN",
    "command_long",
    "heartbeat",
    "named_value_float",
    "statustext",
]

STATUSTEXT_LEN = 50
"""STATUSTEXT.text holds 50 characters (longer text goes in chunks: :func:`statustext`)."""


def heartbeat() -> Any:
    """Our HEARTBEAT: an onboard controller, not an autopilot (docs/service.md)."""
    return mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_ONBOARD_CONTROLLER,
        mavlink.MAV_AUTOPILOT_INVALID,
        0,
        0,
        mavlink.MAV_STATE_ACTIVE,
        3,
    )


def command_long(target_sysid: int, target_compid: int, command: int, *params: float) -> Any:
    """COMMAND_LONG with up to seven parameters (the rest 0), confirmation 0."""
    if len(params) > 7:
        raise ValueError("COMMAND_LONG takes at most 7 parameters")
    p = list(params) + [0.0] * (7 - len(params))
    return mavlink.MAVLink_command_long_message(target_sysid, target_compid, command, 0, *p)


#: At most this many chunks per text (400 characters; a longer reason is cut).
STATUSTEXT_MAX_CHUNKS = 8


def statustext(severity: int, text: str, text_id: int = 0) -> list[Any]:
    """STATUSTEXT messages for ``text`` (ASCII): one when it fits in
    :data:`STATUSTEXT_LEN` characters, else MAVLink 2 chunks with ``id = text_id`` (1-65535)
    and ``chunk_seq`` 0, 1, ..., which MAVProxy and QGroundControl reassemble. A chunk
    shorter than 50 characters ends the text; a full last chunk is followed by an empty one."""
    data = text.encode("ascii", "replace")[: STATUSTEXT_LEN * STATUSTEXT_MAX_CHUNKS]
    if len(data) <= STATUSTEXT_LEN:
        return [mavlink.MAVLink_statustext_message(severity, data)]
    parts = [data[i : i + STATUSTEXT_LEN] for i in range(0, len(data), STATUSTEXT_LEN)]
    if len(parts[-1]) == STATUSTEXT_LEN:
        parts.append(b"")
    tid = (text_id - 1) % 65535 + 1  # 0 means "not chunked"
    return [
        mavlink.MAVLink_statustext_message(severity, p, tid, seq) for seq, p in enumerate(parts)
    ]


def named_value_float(time_boot_ms: int, name: bytes, value: float) -> Any:
    """NAMED_VALUE_FLOAT ``name`` (at most 10 bytes) = ``value`` at our ``time_boot_ms``."""
    return mavlink.MAVLink_named_value_float_message(time_boot_ms % (1 << 32), name, float(value))
